"""Exports of the hybrid map, read back and compared with the model (GeoJSON, SVG, ROS map, PNG)."""

from __future__ import annotations

import base64
import io
import itertools
import json
import re
import xml.etree.ElementTree as ET

import numpy as np
import pyproj
import pytest
from matplotlib.figure import Figure
from PIL import Image
from shapely.geometry import LineString, Polygon, shape

from drivers.laser import scan_of_segments
from drivers.scan import Scan
from hybridmap.export import (
    Datum,
    read_ros_map,
    render_png,
    to_geojson,
    write_geojson,
    write_ros_map,
    write_svg,
)
from hybridmap.export.render import plot_layers
from hybridmap.map_layers import MapLayers, chain_edges
from hybridmap.occupancy import OccupancyParams, build_occupancy

SVG = "{http://www.w3.org/2000/svg}"
INKSCAPE = "{http://www.inkscape.org/namespaces/inkscape}"
XLINK = "{http://www.w3.org/1999/xlink}"

# A 6 m x 4 m room with a door (frontier) in the top wall between x = 2 and x = 4, and a pillar.
PILLAR = [(2.5, 1.5), (3.0, 1.5), (3.0, 2.0), (2.5, 2.0)]
OUTER_WALLS = [((2, 4), (0, 4)), ((0, 4), (0, 0)), ((0, 0), (6, 0)), ((6, 0), (6, 4)), ((6, 4), (4, 4))]
PILLAR_WALLS = [(PILLAR[i], PILLAR[(i + 1) % 4]) for i in range(4)]
FRONTIERS = [((4, 4), (3, 4)), ((3, 4), (2, 4))]
VIEWS = np.array([[1.0, 1.0, 0.0], [4.5, 1.2, np.pi / 2], [5.0, 3.0, np.pi]])


def raycast(segments: np.ndarray, pose, n_beams: int = 720, r_max: float = 8.0) -> Scan:
    """A 360-degree scan of the segments (m, 2, 2) from the sensor pose (x, y, theta)."""
    return scan_of_segments(segments, pose, n_beams, r_max)


@pytest.fixture(scope="module")
def layers() -> MapLayers:
    walls = np.array(PILLAR_WALLS + OUTER_WALLS, dtype=float)
    # walls slightly off the 5 cm lattice so that endpoints never sit on a cell border
    segs = walls + 0.013
    scans = [raycast(segs, v) for v in VIEWS]
    # three views only: a stronger free update so that cells seen by all three are free (p < 0.196)
    grid = build_occupancy(scans, VIEWS, OccupancyParams(resolution=0.05, l_free=-0.7))
    # exterior deliberately clockwise and hole counter-clockwise: the exporters must orient them
    room = Polygon([(0, 0), (0, 4), (6, 4), (6, 0)], [PILLAR])
    return MapLayers(
        safe_region=room,
        walls=walls,
        frontiers=np.array(FRONTIERS, dtype=float),
        small_obstacles=[np.array([[1.0, 3.0], [1.1, 3.05], [1.2, 3.0]]), np.array([[4.5, 2.5]])],
        path=np.array([[1.0, 1.0], [2.0, 1.0], [4.5, 1.2], [5.0, 3.0]]),
        views=VIEWS,
        occupancy=grid,
    )


def by_role(fc: dict, role: str) -> list[dict]:
    return [f for f in fc["features"] if f["properties"]["role"] == role]


def edge_set(lines) -> set[tuple[tuple[float, float], tuple[float, float]]]:
    """Undirected edges of polylines, rounded to 0.1 mm."""
    out = set()
    for line in lines:
        c = np.round(np.asarray(line, dtype=float), 4)
        out |= {tuple(sorted((tuple(a), tuple(b)))) for a, b in itertools.pairwise(c)}
    return out


# ---------------------------------------------------------------- map layers


def test_map_layers_validates_shapes():
    with pytest.raises(ValueError, match="walls"):
        MapLayers(walls=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="views"):
        MapLayers(views=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="small_obstacles"):
        MapLayers(small_obstacles=[np.zeros((2, 3))])
    with pytest.raises(ValueError, match="safe_region"):
        MapLayers(safe_region=LineString([(0, 0), (1, 1)]))
    with pytest.raises(ValueError, match="NaN"):
        MapLayers(path=np.array([[0.0, np.nan]]))
    empty = MapLayers()
    assert empty.walls.shape == (0, 2, 2) and empty.path.shape == (0, 2) and empty.views.shape == (0, 3)
    assert MapLayers(small_obstacles=[[1.0, 2.0]]).small_obstacles[0].shape == (1, 2)


def test_chain_edges_fuses_consecutive_edges_and_wraps_around():
    edges = np.array([[[1, 0], [1, 1]], [[1, 1], [0, 1]], [[5, 5], [6, 5]], [[0, 0], [1, 0]]], float)
    chains = chain_edges(edges)
    assert len(chains) == 2
    assert chains[0].tolist() == [[0, 0], [1, 0], [1, 1], [0, 1]]  # last edge joined to the first chain
    assert chains[1].tolist() == [[5, 5], [6, 5]]
    ring = chain_edges(np.array(PILLAR_WALLS, float))
    assert len(ring) == 1 and ring[0][0].tolist() == ring[0][-1].tolist() and len(ring[0]) == 5
    assert chain_edges(np.zeros((0, 2, 2))) == []
    # the walls of two rings, one after the other: each ring's last run goes on into its first
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    rings = [square, square + 5.0]
    walls = [r[[i, (i + 1) % 4]] for r in rings for i in (0, 2, 3)]  # edge 1 a frontier
    chains = chain_edges(np.array(walls))
    assert [c.tolist() for c in chains] == [
        [[1, 1], [0, 1], [0, 0], [1, 0]],
        [[6, 6], [5, 6], [5, 5], [6, 5]],
    ]


def test_bounds_cover_all_layers(layers):
    x0, y0, x1, y1 = layers.bounds()
    gx0, gy0, gx1, gy1 = layers.occupancy.extent
    assert (x0, y0, x1, y1) == (min(0.0, gx0), min(0.0, gy0), max(6.0, gx1), max(4.0, gy1))
    assert layers.vector_bounds() == (0.0, 0.0, 6.0, 4.0)


# ---------------------------------------------------------------- GeoJSON


def test_geojson_local_reads_back_as_the_model(layers, tmp_path):
    path = write_geojson(tmp_path / "map.geojson", layers)
    fc = json.loads(path.read_text())
    assert fc["type"] == "FeatureCollection"
    meta = fc["hybridmap"]
    assert meta["coordinates"] == "local" and meta["units"] == "m" and meta["frame"] == "map"
    assert "WGS84" in meta["note"] and "crs" not in fc
    roles = {f["properties"]["role"] for f in fc["features"]}
    assert roles == {"safe_region", "wall", "frontier", "small_obstacle", "path", "view"}

    (region,) = by_role(fc, "safe_region")
    poly = shape(region["geometry"])
    assert region["geometry"]["type"] == "Polygon"
    assert poly.area == pytest.approx(layers.safe_region.area) == pytest.approx(23.75)
    assert poly.symmetric_difference(layers.safe_region).area < 1e-9
    assert poly.exterior.is_ccw and all(not ring.is_ccw for ring in poly.interiors)
    assert len(poly.interiors) == 1

    walls = by_role(fc, "wall")
    assert [f["geometry"]["type"] for f in walls] == ["LineString", "LineString"]  # pillar ring, outer chain
    assert [f["properties"]["n_edges"] for f in walls] == [4, 5]
    assert [f["properties"]["closed"] for f in walls] == [True, False]
    lines = [f["geometry"]["coordinates"] for f in walls]
    assert edge_set(lines) == edge_set([e for e in layers.walls])
    total = sum(shape(f["geometry"]).length for f in walls)
    assert total == pytest.approx(np.linalg.norm(layers.walls[:, 1] - layers.walls[:, 0], axis=1).sum())

    (frontier,) = by_role(fc, "frontier")
    assert frontier["geometry"]["coordinates"] == [[4, 4], [3, 4], [2, 4]]

    obstacles = by_role(fc, "small_obstacle")
    assert obstacles[0]["geometry"] == {
        "type": "LineString",
        "coordinates": layers.small_obstacles[0].tolist(),
    }
    assert obstacles[1]["geometry"] == {"type": "Point", "coordinates": [4.5, 2.5]}

    (path,) = by_role(fc, "path")
    assert np.allclose(path["geometry"]["coordinates"], layers.path)

    views = by_role(fc, "view")
    assert [v["properties"]["index"] for v in views] == [0, 1, 2]
    assert np.allclose([v["geometry"]["coordinates"] for v in views], VIEWS[:, :2])
    assert [v["properties"]["heading_deg"] for v in views] == pytest.approx([0.0, 90.0, 180.0])


def test_geojson_multipolygon_orientation():
    a = Polygon([(0, 0), (0, 1), (1, 1), (1, 0)])  # clockwise
    b = Polygon([(3, 0), (5, 0), (5, 2), (3, 2)], [[(3.5, 0.5), (4.5, 0.5), (4.5, 1.5), (3.5, 1.5)]])
    fc = to_geojson(MapLayers(safe_region=a.union(b)))
    (region,) = by_role(fc, "safe_region")
    assert region["geometry"]["type"] == "MultiPolygon"
    geom = shape(region["geometry"])
    assert geom.area == pytest.approx(1 + 4 - 1)
    for part in geom.geoms:
        assert part.exterior.is_ccw and all(not r.is_ccw for r in part.interiors)


GEOD = pyproj.Geod(ellps="WGS84")


def _inverse(datum: Datum, lonlat) -> tuple[float, float]:
    az, _, dist = GEOD.inv(datum.lon, datum.lat, lonlat[0], lonlat[1])
    return az % 360.0, dist


@pytest.mark.parametrize(("lat", "lon"), [(48.8584, 2.2945), (-33.8568, 151.2153), (64.1, -21.9)])
def test_geojson_datum_places_the_map_on_the_earth(lat, lon):
    layers = MapLayers(
        safe_region=Polygon([(0, 0), (0, 20), (120, 20), (120, 0)], [[(50, 5), (60, 5), (60, 10), (50, 10)]]),
        path=np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 100.0]]),
        views=np.array([[100.0, 0.0, 0.0], [0.0, 100.0, np.pi / 2]]),
    )
    east = Datum(lat, lon, heading_deg=90.0)  # +x east, +y north
    fc = to_geojson(layers, east)
    assert "crs" not in fc
    (path,) = by_role(fc, "path")
    origin, p100x, p100y = path["geometry"]["coordinates"]
    assert _inverse(east, origin)[1] < 0.01
    az, dist = _inverse(east, p100x)
    assert dist == pytest.approx(100.0, abs=0.01) and az == pytest.approx(90.0, abs=0.01)
    az, dist = _inverse(east, p100y)
    assert dist == pytest.approx(100.0, abs=0.01) and az == pytest.approx(0.0, abs=0.01)
    assert all(len(str(c).split(".")[-1]) <= 7 for xy in path["geometry"]["coordinates"] for c in xy)
    views = by_role(fc, "view")
    assert [v["properties"]["heading_deg"] for v in views] == pytest.approx([90.0, 0.0], abs=0.01)
    (region,) = by_role(fc, "safe_region")
    poly = shape(region["geometry"])
    assert poly.exterior.is_ccw and all(not r.is_ccw for r in poly.interiors)

    north = Datum(lat, lon, heading_deg=0.0)  # +x north, +y west (REP 103: y to the left of x)
    (path,) = by_role(to_geojson(layers, north), "path")
    _, p100x, p100y = path["geometry"]["coordinates"]
    az, dist = _inverse(north, p100x)
    assert dist == pytest.approx(100.0, abs=0.01) and min(az, 360 - az) < 0.01
    az, dist = _inverse(north, p100y)
    assert dist == pytest.approx(100.0, abs=0.01) and az == pytest.approx(270.0, abs=0.01)


def test_geojson_compass_headings_lie_in_0_to_360():
    """A view facing the datum's north is at bearing 0, not 360 (np.mod(-1e-14, 360) is 360.0); every
    bearing, at the 3 decimals written, lies in [0, 360) and matches the geodesic azimuth ahead."""
    rng = np.random.default_rng(4)
    yaws = np.concatenate(([0.0, 2 * np.pi, -1e-12, 1e-12], rng.uniform(-np.pi, np.pi, 40)))
    xy = rng.uniform(-50.0, 50.0, (len(yaws), 2))
    xy[0] = (1.0, 1.0)
    layers = MapLayers(
        safe_region=Polygon([(-60, -60), (60, -60), (60, 60), (-60, 60)]), views=np.column_stack((xy, yaws))
    )
    datum = Datum(48.0, 11.0, heading_deg=0.0)  # +x north
    headings = [v["properties"]["heading_deg"] for v in by_role(to_geojson(layers, datum), "view")]
    assert all(0.0 <= h < 360.0 for h in headings), max(headings)
    assert headings[0] == 0.0
    for h, yaw in zip(headings, yaws, strict=True):  # north is +x, bearings clockwise: -yaw
        d = abs((h - np.rad2deg(-yaw)) % 360.0)
        assert min(d, 360.0 - d) < 0.01


# ---------------------------------------------------------------- SVG


def _pairs(d: str) -> np.ndarray:
    return np.array([float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", d)]).reshape(-1, 2)


def test_svg_layers_scale_and_flipped_coordinates(layers, tmp_path):
    root = ET.parse(write_svg(tmp_path / "map.svg", layers)).getroot()
    assert root.tag == f"{SVG}svg"
    x0, y0, x1, y1 = layers.bounds()
    vb = [float(v) for v in root.get("viewBox").split()]
    assert vb[:3] == pytest.approx([x0, 0.0, x1 - x0], abs=1e-4)
    assert vb[3] > y1 - y0  # the key band below the map
    assert root.get("width") == f"{x1 - x0:.4f}".rstrip("0").rstrip(".") + "cm"  # 1 cm per metre
    assert float(root.get("height")[:-2]) == pytest.approx(vb[3], abs=1e-4)
    assert all("transform" not in el.attrib for el in root.iter())

    groups = {g.get("id"): g for g in root.iter(f"{SVG}g") if g.get(f"{INKSCAPE}groupmode") == "layer"}
    for name in (
        "occupancy",
        "safe_region",
        "walls",
        "frontiers",
        "small_obstacles",
        "path",
        "views",
        "legend",
    ):
        assert name in groups, name
    legend_text = " ".join(t.text for t in groups["legend"].iter(f"{SVG}text"))
    assert "Walls" in legend_text and "Frontiers" in legend_text and "Safe region" in legend_text

    def flip(pts):
        pts = np.asarray(pts, dtype=float)
        return np.column_stack((pts[:, 0], y1 - pts[:, 1]))

    (region,) = groups["safe_region"].iter(f"{SVG}path")
    assert region.get("fill-rule") == "evenodd" and region.get("d").count("M") == 2
    rings = [np.asarray(r.coords)[:-1] for r in (layers.safe_region.exterior, *layers.safe_region.interiors)]
    assert np.allclose(_pairs(region.get("d")), flip(np.vstack(rings)), atol=1e-4)

    walls = list(groups["walls"].iter(f"{SVG}path"))
    for el, chain in zip(walls, chain_edges(layers.walls), strict=True):
        assert np.allclose(_pairs(el.get("d")), flip(chain), atol=1e-4)
    (path,) = groups["path"].iter(f"{SVG}path")
    assert np.allclose(_pairs(path.get("d")), flip(layers.path), atol=1e-4)
    (frontier,) = groups["frontiers"].iter(f"{SVG}path")
    assert frontier.get("stroke-dasharray")
    assert len(groups["views"].findall(f"{SVG}g")) == 3
    for view, (vx, vy, th) in zip(groups["views"].findall(f"{SVG}g"), layers.views, strict=True):
        (circle,) = view.iter(f"{SVG}circle")
        (tick,) = view.iter(f"{SVG}line")
        centre = [float(circle.get("cx")), float(circle.get("cy"))]
        assert centre == pytest.approx(flip([[vx, vy]])[0], abs=1e-4)
        assert [float(tick.get("x1")), float(tick.get("y1"))] == pytest.approx(centre, abs=1e-4)
        ahead = np.array([float(tick.get("x2")) - centre[0], centre[1] - float(tick.get("y2"))])  # y up
        assert np.arctan2(ahead[1], ahead[0]) == pytest.approx(np.arctan2(np.sin(th), np.cos(th)), abs=1e-3)
    boxes = groups["small_obstacles"].findall(f"{SVG}rect")
    assert len(boxes) == len(layers.small_obstacles) == 2
    for box, ob in zip(boxes, layers.small_obstacles, strict=True):
        x, y, w, h = (float(box.get(k)) for k in ("x", "y", "width", "height"))
        q = flip(ob)
        assert ((q > (x, y)) & (q < (x + w, y + h))).all()
        assert w < np.ptp(q[:, 0]) + 0.5 and h < np.ptp(q[:, 1]) + 0.5  # round the obstacle, not the map

    (image,) = groups["occupancy"].iter(f"{SVG}image")
    grid = layers.occupancy
    gx0, _, _, gy1 = grid.extent
    assert float(image.get("x")) == pytest.approx(gx0, abs=1e-4)
    assert float(image.get("y")) == pytest.approx(y1 - gy1, abs=1e-4)
    png = Image.open(io.BytesIO(base64.b64decode(image.get(f"{XLINK}href").split(",", 1)[1])))
    assert png.size == (grid.shape[1], grid.shape[0])
    pix = np.asarray(png)
    r, c = np.argwhere(grid.occupied_mask())[0]
    assert pix[grid.shape[0] - 1 - r, c] < 60  # first image row = max y


def test_svg_margin_and_scale(layers, tmp_path):
    root = ET.parse(write_svg(tmp_path / "m.svg", layers, scale_cm_per_m=2.0, margin=0.5)).getroot()
    x0, y0, x1, y1 = layers.bounds()
    vb = [float(v) for v in root.get("viewBox").split()]
    assert vb[:3] == pytest.approx([x0 - 0.5, 0.0, x1 - x0 + 1], abs=1e-4) and vb[3] > y1 - y0 + 1
    assert float(root.get("width")[:-2]) == pytest.approx(2 * (x1 - x0 + 1), abs=1e-3)
    root = ET.parse(write_svg(tmp_path / "n.svg", layers, include_occupancy=False)).getroot()
    assert not list(root.iter(f"{SVG}image"))


def test_svg_key_lies_below_the_map(layers, tmp_path):
    """The legend and the scale bar are drawn in a band below the map (they hid walls when drawn over
    it), inside the viewBox, and the legend lists only the layers the map has."""
    root = ET.parse(write_svg(tmp_path / "map.svg", layers)).getroot()
    _, y0, _, y1 = layers.bounds()
    vb = [float(v) for v in root.get("viewBox").split()]
    groups = {g.get("id"): g for g in root.iter(f"{SVG}g") if g.get(f"{INKSCAPE}groupmode") == "layer"}
    ys, xs = [], []
    for name in ("legend", "scale_bar"):
        for el in groups[name].iter():
            ys += [float(el.get(k)) for k in ("y", "y1", "y2") if el.get(k) is not None]
            xs += [float(el.get(k)) for k in ("x", "x1", "x2") if el.get(k) is not None]
    (bar,) = groups["scale_bar"].iter(f"{SVG}path")  # "M x,y V y H x V y"
    m = re.fullmatch(r"M(\S+),(\S+) V(\S+) H(\S+) V(\S+)", bar.get("d"))
    xs += [float(m[1]), float(m[4])]
    ys += [float(m[2]), float(m[3]), float(m[5])]
    assert ys and min(ys) > y1 - y0, (min(ys), y1 - y0)
    assert max(ys) <= vb[3] + 1e-9 and min(xs) >= vb[0] and max(xs) <= vb[0] + vb[2]
    texts = [t.text for t in groups["legend"].iter(f"{SVG}text")]
    assert "Small obstacles" in texts
    bare = MapLayers(safe_region=layers.safe_region, walls=layers.walls)
    root = ET.parse(write_svg(tmp_path / "bare.svg", bare)).getroot()
    texts = [t.text for g in root.iter(f"{SVG}g") if g.get("id") == "legend" for t in g.iter(f"{SVG}text")]
    assert texts == ["Safe region", "Walls (solid edges)"]


def test_svg_views_at_one_spot_share_one_label(tmp_path):
    """Sensing operations taken at one spot (a turn between them) are labelled once, "0,1", not with
    numbers printed over each other; every view keeps its circle."""
    views = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 1.5], [4.0, 1.0, 0.0], [1.0, 1.001, 3.0]])
    layers = MapLayers(safe_region=Polygon([(0, 0), (6, 0), (6, 3), (0, 3)]), views=views)
    root = ET.parse(write_svg(tmp_path / "v.svg", layers)).getroot()
    (g,) = [g for g in root.iter(f"{SVG}g") if g.get("id") == "views"]
    assert sorted(t.text for t in g.iter(f"{SVG}text")) == ["0,1,3", "2"]
    assert len(list(g.iter(f"{SVG}circle"))) == 4


# ---------------------------------------------------------------- ROS map_server


def _read_pgm(data: bytes) -> np.ndarray:
    """Binary PGM (P5, 8 bit) parsed by hand, comments allowed in the header."""
    tokens, pos = [], 0
    while len(tokens) < 4:
        while data[pos : pos + 1].isspace():
            pos += 1
        if data[pos : pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while not data[end : end + 1].isspace():
            end += 1
        tokens.append(data[pos:end].decode())
        pos = end
    assert tokens[0] == "P5" and tokens[3] == "255"
    width, height = int(tokens[1]), int(tokens[2])
    pixels = np.frombuffer(data[pos + 1 :], dtype=np.uint8)
    assert pixels.size == width * height
    return pixels.reshape(height, width)


def test_ros_map_reads_back_with_map_server_rules(layers, tmp_path):
    grid = layers.occupancy
    pgm, yaml = write_ros_map(tmp_path / "floor", grid)
    assert pgm.name == "floor.pgm" and yaml.name == "floor.yaml"
    meta = dict(re.findall(r"^(\w+):\s*(.+)$", yaml.read_text(), flags=re.M))
    assert meta["image"] == "floor.pgm" and meta["mode"] == "trinary" and int(meta["negate"]) == 0
    assert float(meta["occupied_thresh"]) == 0.65 and float(meta["free_thresh"]) == 0.196
    res = float(meta["resolution"])
    ox, oy, yaw = (float(v) for v in meta["origin"].strip("[]").split(","))
    assert res == grid.resolution and (ox, oy, yaw) == (*grid.origin, 0.0)

    pixels = _read_pgm((tmp_path / meta["image"]).read_bytes())
    assert set(np.unique(pixels).tolist()) <= {0, 205, 254}
    occ = (255 - pixels.astype(float)) / 255.0  # map_server, negate 0
    data = np.full(pixels.shape, -1, np.int8)
    data[occ < float(meta["free_thresh"])] = 0
    data[occ > float(meta["occupied_thresh"])] = 100
    data = np.flipud(data)  # image row 0 is the top; map row 0 is the bottom
    assert (data == grid.trinary()).all()
    assert {0, 100, -1} <= set(np.unique(data).tolist())

    # origin is the lower-left pixel: a known occupied cell maps back to the same pixel
    for r, c in np.argwhere(grid.occupied_mask())[[0, -1]]:
        x, y = grid.cell_to_world([r, c])
        col, row_from_bottom = int(np.floor((x - ox) / res)), int(np.floor((y - oy) / res))
        assert (row_from_bottom, col) == (r, c)
        assert pixels[pixels.shape[0] - 1 - row_from_bottom, col] == 0

    loaded = read_ros_map(yaml)
    assert (loaded.data == grid.trinary()).all()
    assert loaded.origin == (*grid.origin, 0.0) and loaded.resolution == grid.resolution
    assert np.allclose(loaded.cell_to_world([3, 4]), grid.cell_to_world([3, 4]))


def test_ros_map_model_thresholds_do_not_leak_into_yaml(layers, tmp_path):
    grid = layers.occupancy
    _, yaml = write_ros_map(tmp_path / "loose.yaml", grid, free_thresh=0.3)
    assert "free_thresh: 0.196" in yaml.read_text()
    loaded = read_ros_map(yaml)
    assert (loaded.data == grid.trinary(free_thresh=0.3)).all()
    assert (loaded.data == -1).any()  # unknown pixels 205 stay unknown


def test_read_ros_map_scale_mode_negate_and_alpha(tmp_path):
    grey = np.array([[0, 100, 200, 255]], np.uint8)
    Image.fromarray(grey, mode="L").save(tmp_path / "g.png")
    (tmp_path / "g.yaml").write_text(
        "image: g.png\nmode: scale\nresolution: 0.5\norigin: [1.0, 2.0, 0.0]\nnegate: 1\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    m = read_ros_map(tmp_path / "g.yaml")
    # negate: avg -> 255 - avg, occ = (255 - avg) / 255 = v / 255: 0 free, 0.392 scaled, 0.784 and 1 occupied
    expected_mid = int(1 + 98 * (100 / 255 - 0.196) / (0.65 - 0.196))
    assert m.data.tolist() == [[0, expected_mid, 100, 100]]
    rgba = np.zeros((1, 2, 4), np.uint8)
    rgba[0, 0] = (128, 128, 128, 0)  # fully transparent mid grey: unknown
    rgba[0, 1] = (254, 254, 254, 255)
    Image.fromarray(rgba, mode="RGBA").save(tmp_path / "a.png")
    (tmp_path / "a.yaml").write_text(
        "image: a.png\nmode: scale\nresolution: 0.5\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    assert read_ros_map(tmp_path / "a.yaml").data.tolist() == [[-1, 0]]


# ---------------------------------------------------------------- PNG


def test_render_png_is_a_real_picture(layers, tmp_path):
    path = render_png(tmp_path / "map.png", layers, dpi=80, figsize=(6, 5), title="test map")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
    with Image.open(path) as im:
        assert im.format == "PNG" and im.size == (480, 400)
        colours = np.unique(np.asarray(im.convert("RGB")).reshape(-1, 3), axis=0)
    assert len(colours) > 20


def test_plot_layers_returns_one_handle_per_layer(layers):
    fig = Figure()
    ax = fig.add_subplot()
    handles = plot_layers(ax, layers)
    labels = [h.get_label() for h in handles]
    assert labels == [
        "occupancy grid",
        "safe region",
        "walls (solid edges)",
        "frontiers (free edges)",
        "small obstacles",
        "path driven",
        "sensing positions",
    ]
    assert ax.get_aspect() == 1.0
    # what is drawn is the layers' own data
    from matplotlib.collections import LineCollection, PathCollection
    from matplotlib.colors import to_rgba

    from hybridmap.export.render import COLOURS

    def collection(colour):
        (c,) = [
            c
            for c in ax.collections
            if isinstance(c, LineCollection) and np.allclose(c.get_edgecolor()[0], to_rgba(colour))
        ]
        return c

    assert np.allclose(np.array(collection(COLOURS["walls"]).get_segments()), layers.walls)
    assert np.allclose(np.array(collection(COLOURS["frontiers"]).get_segments()), layers.frontiers)
    (path,) = [ln for ln in ax.lines if ln.get_color() == COLOURS["path"]]
    assert np.allclose(path.get_xydata(), layers.path)
    (views,) = [c for c in ax.collections if isinstance(c, PathCollection)]
    assert np.allclose(np.asarray(views.get_offsets()), layers.views[:, :2])
    obstacles = [ln for ln in ax.lines if ln.get_color() == COLOURS["small_obstacles"]]
    for ln, ob in zip(obstacles, layers.small_obstacles, strict=True):
        assert np.allclose(ln.get_xydata(), ob)
    legend = ax.get_legend()
    assert legend.get_window_extent().y1 < ax.get_window_extent().y0 + 1  # below the axes, off the map
