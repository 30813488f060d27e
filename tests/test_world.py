"""Worlds: loaders (HouseExpo, GeoJSON, occupancy images, ROS YAML), geometry queries, bad inputs."""

from __future__ import annotations

import hashlib
import importlib.util
import json
from itertools import pairwise

import cv2
import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from drivers.laser import cast_rays
from drivers.occupancy_polygons import occupancy_to_free_space
from drivers.world import World, WorldError
from drivers.world_files import WORLDS_DIR, bundled_world, bundled_world_names, load_world

# bundled name -> (HouseExpo id, sha256 of the byte-for-byte copy, area from the dataset README)
HOUSEEXPO = {
    "apartment": (
        "05167631c353207de42bc7b3ed0d4e31",
        "d3568060c3ca8bd5e4ab1f936698b390db89eeb9424df789c8184c45f2fa20d9",
        45.37,
    ),
    "house": (
        "9750f3b5b2ccbe873c3afdc0426caf8c",
        "2f141b16910669e99be9481755a5211534e44b871ff3405d18582469b1d1ec1c",
        129.71,
    ),
    "large_house": (
        "fa0a0123225aa4c6b5b78ce8cc83449d",
        "0f811a0d1b3fe9247936b8b7676506c8096a60f49f739306fd2ab5b796203cb9",
        310.75,
    ),
}
ALL_BUNDLED = [
    "apartment",
    "house",
    "large_house",
    "freiburg52",
    "office_small_obstacles",
    "glass_door",
    "loop_lab",
]


def _left_offsets(world: World, eps: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    mid = world.walls.mean(axis=1)
    return mid + eps * world.wall_normals, mid - eps * world.wall_normals


# -- bundled worlds ------------------------------------------------------------------------------------


def test_bundled_names() -> None:
    assert sorted(ALL_BUNDLED) == bundled_world_names()


@pytest.mark.parametrize("name", ALL_BUNDLED)
def test_bundled_world_is_valid_and_directed(name: str) -> None:
    w = bundled_world(name)
    assert w.free.is_valid and w.free.area > 10
    m = w.walls.shape[0]
    assert w.walls.shape == (m, 2, 2) and w.wall_next.shape == (m,)
    # every wall ends where its successor starts, and the walls cover the whole boundary exactly once
    np.testing.assert_allclose(w.walls[:, 1], w.walls[w.wall_next, 0])
    assert np.isclose(w.wall_lengths.sum(), w.free.boundary.length)
    assert (w.wall_lengths > 0).all()
    # free space on the LEFT of every wall, not on its right
    left, right = _left_offsets(w)
    assert w.contains(left).all()
    assert not w.contains(right).any()
    assert w.source.endswith((".json", ".geojson", ".yaml"))


@pytest.mark.parametrize("name", sorted(HOUSEEXPO))
def test_houseexpo_copies_and_area(name: str) -> None:
    hid, sha, readme_area = HOUSEEXPO[name]
    path = WORLDS_DIR / f"{name}.json"
    assert hashlib.sha256(path.read_bytes()).hexdigest() == sha  # byte-for-byte copy of the dataset file
    raw = json.loads(path.read_text())
    w = bundled_world(name)
    assert w.info["id"] == hid == raw["id"]
    assert w.info["room_num"] == raw["room_num"]
    assert len(w.info["rooms"]) >= 1
    assert w.area == pytest.approx(Polygon(raw["verts"]).area, rel=1e-12)
    assert w.area == pytest.approx(readme_area, abs=0.01)
    assert not Polygon(raw["verts"]).exterior.is_ccw  # the dataset's rings are clockwise (y up) ...
    assert w.free.exterior.is_ccw  # ... and the world's exterior walls run counter-clockwise


def test_ipa_map_area_matches_free_pixels() -> None:
    w = bundled_world("freiburg52")
    grey = cv2.imread(str(WORLDS_DIR / "Freiburg52_scan.png"), cv2.IMREAD_GRAYSCALE)
    free_px = int((grey >= 250).sum())
    assert free_px == 142382 and w.info["free_pixels"] == free_px
    assert w.area == pytest.approx(free_px * 0.05**2, rel=0.02)
    assert w.bounds[2] <= grey.shape[1] * 0.05 and w.bounds[3] <= grey.shape[0] * 0.05
    exact = load_world(WORLDS_DIR / "freiburg52.yaml", simplify=False)
    assert exact.area == pytest.approx(free_px * 0.05**2, abs=1e-6)  # pixel-exact before simplification
    # simplification moves the boundary by at most half a pixel
    assert shapely.hausdorff_distance(w.free.boundary, exact.free.boundary, densify=0.05) <= 0.5 * 0.05 + 1e-9
    # the same image read with the ipa rule (resolution argument) gives the same world
    ipa = load_world(WORLDS_DIR / "Freiburg52_scan.png", resolution=0.05)
    assert ipa.area == pytest.approx(w.area, abs=1e-9)


def test_geojson_obstacles_are_holes() -> None:
    w = bundled_world("office_small_obstacles")
    feats = json.loads((WORLDS_DIR / "office_small_obstacles.geojson").read_text())["features"]
    obstacles = [
        shapely.geometry.shape(f["geometry"]) for f in feats if f["properties"]["role"] == "obstacle"
    ]
    assert len(obstacles) == 8  # four chair legs, three tripod legs, one bar
    holes = [Polygon(r) for r in w.free.interiors]
    for ob in obstacles:
        assert not w.contains(np.array(ob.centroid.coords[0]))
        assert any(h.buffer(1e-9).contains(ob) for h in holes)
    legs = [ob for ob in obstacles if ob.area < 0.002]
    assert len(legs) == 7
    for leg in legs:
        assert 0.02 <= leg.bounds[2] - leg.bounds[0] <= 0.04
    assert w.area == pytest.approx(
        shapely.union_all(
            [shapely.geometry.shape(f["geometry"]) for f in feats if f["properties"]["role"] == "free"]
        ).area
        - sum(ob.area for ob in obstacles),
        rel=1e-9,
    )


def test_glass_blocks_motion_not_membership() -> None:
    w = bundled_world("glass_door")
    assert w.glass.shape == (1, 2, 2)
    left, right = np.array([4.0, 2.0]), np.array([6.0, 2.0])
    assert w.contains(np.array([[5.05, 2.0], [5.04, 1.8], [5.06, 2.2]])).all()  # free right at the glass
    assert not w.segment_is_free(left, right)  # crossing the glass
    assert not w.segment_is_free(left, right, radius=0.2)
    assert w.clearance(np.array([5.05, 2.0])) == pytest.approx(0.0)
    # the long way round, through the corridor, is open
    route = np.array([[2.0, 2.0], [1.95, 4.8], [7.95, 4.8], [7.95, 2.0]])
    assert all(w.segment_is_free(a, b, radius=0.2) for a, b in pairwise(route))
    # glass is not part of the walls (the laser does not see it)
    assert not np.any(np.isclose(w.walls[:, :, 0], 5.05).all(axis=1))


def test_loop_lab_has_a_loop_around_a_block() -> None:
    w = bundled_world("loop_lab")
    assert w.bounds == (0.0, 0.0, 25.0, 15.0)
    assert isinstance(w.free, Polygon) and len(w.free.interiors) >= 1
    c = 3.925  # corridors 1.85 m wide: centre lines at 3.925 m from the outer walls
    loop = np.array([[c, c], [21.075, c], [21.075, 11.075], [c, 11.075], [c, c]])
    assert all(w.segment_is_free(a, b, radius=0.3) for a, b in pairwise(loop))
    mids = np.array([[12.5, c], [12.5, 11.075], [c, 5.5], [21.075, 5.5]])
    np.testing.assert_allclose(w.clearance(mids), 0.925)
    # the block of rooms inside the loop: its walls are holes of the free space
    assert not w.contains(np.array([[4.9, 6.0], [12.5, 4.9]])).any()
    # the middle of each long corridor is featureless (Figure 18's drift): all that a 5.5 m laser sees
    # from the corridor's centre are its two parallel walls
    for y in (c, 11.075):
        hits = cast_rays(w, [12.5, y], np.linspace(-np.pi, np.pi, 720, endpoint=False), 5.5)
        segs = w.walls[hits.wall[hits.wall >= 0]]
        assert len(segs) > 0 and np.allclose(segs[:, 0, 1], segs[:, 1, 1])  # horizontal
        assert set(np.round(segs[:, 0, 1], 3)) == {round(y - 0.925, 3), round(y + 0.925, 3)}
    assert w.contains(np.array([[6.8, 7.5], [10.6, 7.5], [14.4, 7.5], [18.2, 7.5]])).all()


# -- geometry queries -----------------------------------------------------------------------------------


def test_square_queries_and_sweep() -> None:
    w = World.from_geometry("sq", box(0, 0, 10, 10))
    assert w.contains(np.array([[5, 5], [0, 5], [10.1, 5]])).tolist() == [True, False, False]
    np.testing.assert_allclose(w.clearance(np.array([[5, 5], [1, 2], [11, 5]])), [5, 1, 1])
    assert w.segment_is_free([5, 5], [9, 5], radius=0.5)
    assert not w.segment_is_free([5, 5], [9.6, 5], radius=0.5)
    assert w.sweep_fraction([5, 5], [15, 5], 0.5) == pytest.approx(0.45)
    assert w.sweep_fraction([5, 5], [5, 6], 0.5) == 1.0
    assert w.sweep_fraction([5, 5], [15, 15], 0.0) == pytest.approx(0.5)
    # a disc hitting a convex corner of an obstacle first touches the corner point
    w2 = World.from_geometry("post", box(0, 0, 10, 10).difference(box(6, 6, 7, 7)))
    f = w2.sweep_fraction([2, 2], [8, 8], 0.5)
    hit = np.array([2, 2]) + f * np.array([6, 6])
    assert np.hypot(*(hit - [6, 6])) == pytest.approx(0.5)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), radius=st.floats(0.0, 0.4))
def test_sweep_fraction_is_exact(seed: int, radius: float) -> None:
    w = bundled_world("apartment")
    rng = np.random.default_rng(seed)
    a = w.sample_free_points(rng, 1, min_clearance=radius + 1e-3)[0]
    b = a + rng.uniform(-4, 4, 2)
    f = w.sweep_fraction(a, b, radius)
    assert 0.0 <= f <= 1.0
    if f > 1e-9:
        assert w.segment_is_free(a, a + (f - 1e-7) * (b - a), radius)
    if f < 1.0:
        assert not w.segment_is_free(a, a + min(1.0, f + 1e-7) * (b - a), radius)


def test_auto_start_pose_reproducible_and_clear() -> None:
    for name in ALL_BUNDLED:
        w = bundled_world(name)
        p1, p2 = w.auto_start_pose(7), w.auto_start_pose(7)
        np.testing.assert_array_equal(p1, p2)
        assert w.clearance(p1[:2]) >= 0.5
        assert shapely.contains_xy(w.components[0], p1[0], p1[1])
        assert -np.pi <= p1[2] < np.pi
    w = bundled_world("house")
    assert not np.array_equal(w.auto_start_pose(1), w.auto_start_pose(2))
    with pytest.raises(WorldError, match="clearance"):
        World.from_geometry("tiny", box(0, 0, 0.5, 0.5)).auto_start_pose(0, min_clearance=0.3)


# -- HouseExpo and GeoJSON formats -------------------------------------------------------------------------


def test_houseexpo_original_layout_and_orientation(tmp_path) -> None:
    verts = [[0.1, 0.1], [0.1, 4.0], [3.0, 4.0], [3.0, 0.1]]  # clockwise, y up
    obj = {
        "verts": verts,
        "id": "0000",
        "room_category": {"Kitchen": [[0.0, 0.0, 3.1, 4.1]]},
        "room_num": 1,
        "bbox": {"max": [3.0, 4.0], "min": [0.1, 0.1]},
    }
    p = tmp_path / "orig.json"
    p.write_text(json.dumps(obj))
    w = load_world(p)
    assert w.area == pytest.approx(2.9 * 3.9)
    assert w.info["rooms"] == [("Kitchen", (0.0, 0.0, 3.1, 4.1))]
    obj["verts"] = verts[::-1]  # counter-clockwise: same world
    p2 = tmp_path / "ccw.json"
    p2.write_text(json.dumps(obj))
    w2 = load_world(p2)
    for world in (w, w2):
        left, right = _left_offsets(world)
        assert world.contains(left).all() and not world.contains(right).any()


def test_geojson_multipolygon_and_repair(tmp_path) -> None:
    fc = {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "properties": {}, "geometry": shapely.geometry.mapping(box(0, 0, 4, 4))},
            {
                "type": "Feature",
                "properties": {"role": "free"},
                "geometry": shapely.geometry.mapping(
                    shapely.MultiPolygon([box(4, 0, 6, 2), box(10, 0, 11, 1)])
                ),
            },
            {
                "type": "Feature",
                "properties": {"role": "obstacle"},
                "geometry": shapely.geometry.mapping(box(1, 1, 2, 2)),
            },
        ],
    }
    p = tmp_path / "w.geojson"
    p.write_text(json.dumps(fc))
    w = load_world(p)
    assert w.area == pytest.approx(16 + 4 + 1 - 1)
    assert len(w.components) == 2
    left, right = _left_offsets(w)
    assert w.contains(left).all() and not w.contains(right).any()


# -- occupancy images ----------------------------------------------------------------------------------------


def _pixel_union(mask: np.ndarray, res: float = 1.0) -> shapely.Geometry:
    h = mask.shape[0]
    return shapely.union_all(
        [
            box(c * res, (h - r - 1) * res, (c + 1) * res, (h - r) * res)
            for r, c in zip(*np.nonzero(mask), strict=True)
        ]
    )


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 12), st.integers(1, 12), st.floats(0.2, 0.9))
def test_polygonise_is_pixel_exact(seed: int, h: int, w: int, density: float) -> None:
    mask = np.random.default_rng(seed).random((h, w)) < density
    if not mask.any():
        return
    g = occupancy_to_free_space(mask, 0.05, simplify=False, min_component_area=0.0)
    ref = _pixel_union(mask, 0.05)
    assert g.is_valid
    assert g.symmetric_difference(ref).area < 1e-12
    largest = occupancy_to_free_space(mask, 0.05, simplify=True)
    exact = occupancy_to_free_space(mask, 0.05, simplify=False)
    assert isinstance(largest, Polygon) and largest.is_valid
    assert exact.area == pytest.approx(max(p.area for p in shapely.get_parts(ref)))
    # simplification moves the boundary by at most half a pixel
    assert shapely.hausdorff_distance(largest.boundary, exact.boundary, densify=0.02) <= 0.025 + 1e-9


def test_largest_component_and_min_area() -> None:
    mask = np.zeros((20, 30), dtype=bool)
    mask[2:12, 2:12] = True  # 100 px
    mask[14:18, 20:28] = True  # 32 px
    mask[1, 25] = True  # a speck
    g = occupancy_to_free_space(mask, 0.1)
    assert g.area == pytest.approx(1.0)
    g2 = occupancy_to_free_space(mask, 0.1, min_component_area=0.2)
    assert g2.area == pytest.approx(1.32)


def test_ros_yaml_origin_negate_and_rows(tmp_path) -> None:
    img = np.full((10, 20), 255, np.uint8)  # negate: 255 = occupied
    img[0:2, 0:3] = 0  # free block in the TOP-LEFT corner (row 0 is the top)
    cv2.imwrite(str(tmp_path / "m.pgm"), img)
    (tmp_path / "m.yaml").write_text(
        "image: m.pgm  # comment\nresolution: 0.5\norigin: [-1.0, 2.0, 0.0]\nnegate: 1\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    w = load_world(tmp_path / "m.yaml")
    np.testing.assert_allclose(w.bounds, (-1.0, 2.0 + 8 * 0.5, -1.0 + 1.5, 2.0 + 5.0))
    # the image alone finds its YAML
    assert load_world(tmp_path / "m.pgm").area == pytest.approx(w.area)
    # a yaw rotates the map about the origin (the lower-left corner)
    (tmp_path / "r.yaml").write_text(
        f"image: m.pgm\nresolution: 0.5\norigin: [1.0, 1.0, {np.pi / 2}]\nnegate: 1\n"
    )
    wr = load_world(tmp_path / "r.yaml")
    np.testing.assert_allclose(wr.bounds, (1.0 - 5.0, 1.0, 1.0 - 4.0, 1.0 + 1.5), atol=1e-9)


def test_ros_trinary_unknown_is_not_free(tmp_path) -> None:
    img = np.zeros((6, 6, 3), np.uint8)
    img[1:5, 1:5] = 254  # free
    img[2, 2] = 128  # unknown
    cv2.imwrite(str(tmp_path / "t.png"), img)
    (tmp_path / "t.yaml").write_text("image: t.png\nresolution: 1\norigin: [0, 0, 0]\nmode: trinary\n")
    assert load_world(tmp_path / "t.yaml", simplify=False).area == pytest.approx(15.0)


# -- bad inputs -------------------------------------------------------------------------------------------


BAD_JSON = {
    "empty.json": ("", "empty file"),
    "blank.json": ("  \n\n", "empty file"),
    "broken.json": ('{\n  "verts": [[0, 0],\n  [1, 0]\n  [1, 1]]\n}', "invalid JSON at line 4"),
    "noverts.json": ('{"id": "x", "room_num": 1}', "missing key 'verts'"),
    "two.json": ('{"verts": [[0, 0], [1, 0], [0, 0]]}', "at least 3"),
    "repeated.json": ('{"verts": [[0, 0], [0, 0], [1, 1], [1, 1]]}', "at least 3"),
    "collinear.json": ('{"verts": [[0, 0], [1, 1], [2, 2]]}', "zero area"),
    "bowtie.json": ('{"verts": [[0, 0], [2, 2], [2, 0], [0, 2]]}', "self-intersecting beyond repair"),
    "notnum.json": ('{"verts": [[0, 0], [1, "a"], [1, 1]]}', "'verts'\\[1\\]"),
    "list.json": ("[1, 2, 3]", "JSON object"),
    "nan.json": ('{"verts": [[0, 0], [1, NaN], [1, 1]]}', "not finite"),
}


@pytest.mark.parametrize("fname", sorted(BAD_JSON))
def test_bad_houseexpo_files(tmp_path, fname: str) -> None:
    text, msg = BAD_JSON[fname]
    p = tmp_path / fname
    p.write_text(text)
    with pytest.raises(WorldError, match=msg) as e:
        load_world(p)
    assert fname in str(e.value) and isinstance(e.value, ValueError)


def _fc(*features: tuple[dict, dict]) -> str:
    """A FeatureCollection text from (properties, geometry) pairs."""
    return json.dumps(
        {
            "type": "FeatureCollection",
            "features": [
                {"type": "Feature", "properties": props, "geometry": geom} for props, geom in features
            ],
        }
    )


def _poly(*ring: tuple[float, float]) -> dict:
    return {"type": "Polygon", "coordinates": [[list(p) for p in ring]]}


TRIANGLE = _poly((0, 0), (1, 0), (1, 1), (0, 0))
BAD_GEOJSON = {
    "notfc.geojson": ('{"type": "Feature"}', "FeatureCollection"),
    "nofeat.geojson": ('{"type": "FeatureCollection", "features": []}', "no 'features'"),
    "role.geojson": (_fc(({"role": "lava"}, TRIANGLE)), "feature 0: unknown role 'lava'"),
    "glasspoly.geojson": (_fc(({"role": "glass"}, TRIANGLE)), "feature 0: role 'glass' needs a LineString"),
    "onlyglass.geojson": (
        _fc(({"role": "glass"}, {"type": "LineString", "coordinates": [[0, 0], [1, 0]]})),
        "no free-space polygon",
    ),
    "covered.geojson": (
        _fc(
            ({}, _poly((0, 0), (1, 0), (1, 1), (0, 1), (0, 0))),
            ({"role": "obstacle"}, _poly((-1, -1), (2, -1), (2, 2), (-1, 2), (-1, -1))),
        ),
        "empty after subtracting",
    ),
    "badcoords.geojson": (_fc(({}, {"type": "Polygon", "coordinates": [[[0, 0], [1]]]})), "feature 0"),
    "point.geojson": (_fc(({}, {"type": "Point", "coordinates": [0, 0]})), "feature 0: role 'free'"),
    "bowtie.geojson": (
        _fc(({}, _poly((0, 0), (2, 2), (2, 0), (0, 2), (0, 0)))),
        "feature 0 is self-intersecting",
    ),
    "nanpoly.geojson": (
        '{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {}, "geometry": '
        '{"type": "Polygon", "coordinates": [[[NaN, 0], [1, 0], [1, 1], [0, 0]]]}}]}',
        "feature 0: Polygon has a coordinate that is not finite: nan",
    ),
    "infglass.geojson": (
        '{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {}, "geometry": '
        '{"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 0]]]}}, {"type": "Feature", '
        '"properties": {"role": "glass"}, "geometry": {"type": "LineString", "coordinates": '
        "[[0.2, 0.1], [Infinity, 0.1]]}}]}",
        "feature 1: LineString has a coordinate that is not finite: inf",
    ),
    "strcoord.geojson": (
        _fc(({}, {"type": "Polygon", "coordinates": [[[0, 0], ["1", 0], [1, 1], [0, 0]]]})),
        "feature 0: Polygon has a coordinate that is not a number: '1'",
    ),
    "second.geojson": (
        _fc(({}, TRIANGLE), ({"role": "obstacle"}, {"type": "LineString", "coordinates": []})),
        "feature 1",
    ),
}


@pytest.mark.parametrize("fname", sorted(BAD_GEOJSON))
def test_bad_geojson_files(tmp_path, fname: str) -> None:
    text, msg = BAD_GEOJSON[fname]
    p = tmp_path / fname
    p.write_text(text)
    with pytest.raises(WorldError, match=msg) as e:
        load_world(p)
    assert fname in str(e.value)


def test_bad_files_and_images(tmp_path) -> None:
    cases = []
    cases.append((tmp_path / "missing.json", "file not found"))
    (tmp_path / "w.txt").write_text("hello")
    cases.append((tmp_path / "w.txt", "unknown world suffix '.txt'"))
    (tmp_path / "noyaml.png").write_bytes(cv2.imencode(".png", np.full((4, 4), 255, np.uint8))[1].tobytes())
    cases.append((tmp_path / "noyaml.png", "an image gives no scale: put a ROS map_server YAML beside it"))
    (tmp_path / "corrupt.yaml").write_text("image: corrupt.png\nresolution: 0.05\norigin: [0, 0, 0]\n")
    (tmp_path / "corrupt.png").write_bytes(b"not a png at all")
    cases.append((tmp_path / "corrupt.yaml", "not a readable PNG/PGM"))
    (tmp_path / "nores.yaml").write_text("image: noyaml.png\norigin: [0, 0, 0]\n")
    cases.append((tmp_path / "nores.yaml", "missing key 'resolution'"))
    (tmp_path / "noimg.yaml").write_text("image: nowhere.png\nresolution: 0.05\norigin: [0, 0, 0]\n")
    cases.append((tmp_path / "noimg.yaml", "image not found"))
    (tmp_path / "neg.yaml").write_text("image: noyaml.png\nresolution: -1\norigin: [0, 0, 0]\n")
    cases.append((tmp_path / "neg.yaml", "'resolution' must be a positive number"))
    (tmp_path / "nested.yaml").write_text("image: noyaml.png\norigin:\n  - 0\n  - 0\n")
    cases.append((tmp_path / "nested.yaml", "line 3"))
    (tmp_path / "empty.yaml").write_text("")
    cases.append((tmp_path / "empty.yaml", "empty file"))
    (tmp_path / "black.yaml").write_text("image: black.png\nresolution: 0.05\norigin: [0, 0, 0]\n")
    (tmp_path / "black.png").write_bytes(cv2.imencode(".png", np.zeros((4, 4), np.uint8))[1].tobytes())
    cases.append((tmp_path / "black.yaml", "no free pixel"))
    (tmp_path / "badmode.yaml").write_text(
        "image: noyaml.png\nresolution: 1\norigin: [0, 0, 0]\nmode: fancy\n"
    )
    cases.append((tmp_path / "badmode.yaml", "'mode'"))
    (tmp_path / "nanorigin.yaml").write_text("image: noyaml.png\nresolution: 1\norigin: [nan, 0, 0]\n")
    cases.append((tmp_path / "nanorigin.yaml", r"'origin' must be \[x, y, yaw\], got \[nan, 0, 0\]"))
    (tmp_path / "negate.yaml").write_text(
        "image: noyaml.png\nresolution: 1\norigin: [0, 0, 0]\nnegate: maybe\n"
    )
    cases.append((tmp_path / "negate.yaml", "'negate' must be 0 or 1, got 'maybe'"))
    (tmp_path / "thresh.yaml").write_text(
        "image: noyaml.png\nresolution: 1\norigin: [0, 0, 0]\nfree_thresh: 0.9\noccupied_thresh: 0.1\n"
    )
    cases.append((tmp_path / "thresh.yaml", "'free_thresh' 0.9 is above 'occupied_thresh' 0.1"))
    for path, msg in cases:
        with pytest.raises(WorldError, match=msg) as e:
            load_world(path)
        assert path.name in str(e.value)
    with pytest.raises(WorldError, match="resolution must be a positive"):
        load_world(tmp_path / "noyaml.png", resolution=0)
    with pytest.raises(WorldError, match="no bundled world named 'atlantis'"):
        bundled_world("atlantis")


def test_world_rejects_invalid_geometry() -> None:
    with pytest.raises(WorldError, match="empty"):
        World.from_geometry("e", Polygon())
    with pytest.raises(WorldError, match=r"walls must be \(m >= 3, 2, 2\)"):
        World("x", box(0, 0, 1, 1), np.zeros((1, 2, 2)), np.zeros(1, int), np.zeros((0, 2, 2)))
    with pytest.raises(WorldError, match="wall_next holds an index out of range"):
        World("x", box(0, 0, 1, 1), np.zeros((3, 2, 2)), np.array([1, 2, 3]), np.zeros((0, 2, 2)))
    with pytest.raises(WorldError, match="not a valid polygon"):
        World("x", Polygon([(0, 0), (2, 2), (2, 0), (0, 2)]), np.zeros((3, 2, 2)), np.arange(3), np.zeros(0))
    bowtie = Polygon([(0, 0), (2, 2), (2, 0), (0, 2)])
    assert not bowtie.is_valid
    w = World.from_geometry("b", bowtie)  # from_geometry repairs (make_valid); files are stricter
    assert w.free.is_valid
    # both triangles of the bow tie are kept (a buffer(0) repair keeps one of them), walls directed
    assert w.area == pytest.approx(2.0) and len(w.components) == 2
    assert w.contains(np.array([[0.5, 1.0], [1.5, 1.0]])).all()
    assert not w.contains(np.array([[1.0, 0.5], [1.0, 1.5]])).any()
    left, right = _left_offsets(w)
    assert w.contains(left).all() and not w.contains(right).any()


def test_generated_worlds_are_reproducible() -> None:
    spec = importlib.util.spec_from_file_location("make_worlds", WORLDS_DIR / "make_worlds.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for fname, make in mod.WORLDS.items():
        assert make() == (WORLDS_DIR / fname).read_text(encoding="utf-8"), fname


# -- bad world files through the command line: one line naming the file and the vertex / key ------------


def _run_world(tmp_path, capsys, world: str) -> tuple[int, list[str]]:
    """Run ``hybridmap run`` on a config whose ``[world] path`` is ``world``; (exit status, stderr lines).
    Warnings are errors here: a library's RuntimeWarning must not reach the user."""
    import warnings

    from hybridmap.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text(f"[run]\nmax_views = 1\n[world]\npath = '{world}'\n", encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code = main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"])
    return code, capsys.readouterr().err.strip().splitlines()


def _room_png(path) -> None:
    img = np.zeros((40, 40), np.uint8)
    img[5:35, 5:35] = 255
    path.write_bytes(cv2.imencode(".png", img)[1].tobytes())


ROOM_YAML = "image: room.png\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\n"
HUGE_SQUARE = [[0, 0], [1e300, 0], [1e300, 1e300], [0, 1e300]]


@pytest.mark.parametrize(
    ("fname", "text", "needle"),
    [
        (
            "huge.json",
            json.dumps({"verts": HUGE_SQUARE}),
            "'verts'[1] = [1e+300, 0] is beyond 1e+06 m from (0, 0)",
        ),
        (
            "far.json",
            json.dumps({"verts": [[1e9, 1e9], [1e9 + 5, 1e9], [1e9 + 5, 1e9 + 5]]}),
            "'verts'[0] = [1e+09, 1e+09] is beyond 1e+06 m",
        ),
        (
            "g_huge.geojson",
            _fc(({}, _poly(*HUGE_SQUARE, (0, 0)))),
            "feature 0: Polygon position coordinates[0][1] = [1e+300, 0] is beyond 1e+06 m",
        ),
        (
            "g_glass_far.geojson",
            _fc(
                ({}, _poly((0, 0), (5, 0), (5, 5), (0, 5), (0, 0))),
                ({"role": "glass"}, {"type": "LineString", "coordinates": [[1, 1], [1, -2e6]]}),
            ),
            "feature 1: LineString position coordinates[1] = [1, -2e+06] is beyond",
        ),
        (
            "g_glass_point.geojson",
            _fc(
                ({}, _poly((0, 0), (5, 0), (5, 5), (0, 5), (0, 0))),
                ({"role": "glass"}, {"type": "LineString", "coordinates": [[1, 1]]}),
            ),
            "feature 1: LineString has 1 position, a line needs at least 2",
        ),
        (
            "g_glass_outside.geojson",
            _fc(
                ({}, _poly((0, 0), (5, 0), (5, 5), (0, 5), (0, 0))),
                ({"role": "glass"}, {"type": "LineString", "coordinates": [[100, 100], [200, 200]]}),
            ),
            "feature 1: glass line from [100, 100] to [200, 200] lies entirely outside the world",
        ),
        (
            "g_nested.geojson",
            _fc(({}, {"type": "Polygon", "coordinates": [0, 1, 2]})),
            "feature 0: Polygon coordinates[0] is 0, expected a list of positions",
        ),
        (
            "g_short.geojson",
            _fc(({}, {"type": "Polygon", "coordinates": [[[0, 0], [1], [1, 1], [0, 0]]]})),
            "feature 0: Polygon coordinates[0][1] is [1], not a position [x, y] or [x, y, z]",
        ),
        ("y_dup.yaml", ROOM_YAML + "resolution: 5\n", "line 6: duplicate key 'resolution' (first at line 2)"),
        (
            "y_reshuge.yaml",
            ROOM_YAML.replace("0.1", "1e300", 1),
            "line 2: 'resolution' 1e+300 m/pixel is outside [0.0001, 100]",
        ),
        (
            "y_restiny.yaml",
            ROOM_YAML.replace("0.1", "1e-300", 1),
            "line 2: 'resolution' 1e-300 m/pixel is outside [0.0001, 100]",
        ),
        (
            "y_origin.yaml",
            ROOM_YAML.replace("[0.0, 0.0, 0.0]", "[1e300, 0, 0]"),
            "line 3: 'origin' [1e+300, 0] is beyond 1e+06 m",
        ),
        (
            "y_yaw.yaml",
            ROOM_YAML.replace("[0.0, 0.0, 0.0]", "[0, 0, 1e300]"),
            "line 3: 'origin' yaw 1e+300 is not an angle",
        ),
        (
            "y_bool.yaml",
            ROOM_YAML + "free_thresh: true\n",
            "line 6: 'free_thresh' must be a number in [0, 1], got True",
        ),
        ("notpng.png", "not an image", "not a readable PNG/PGM image"),
    ],
)
def test_bad_world_through_cli_is_one_line(tmp_path, capsys, fname: str, text: str, needle: str) -> None:
    """Huge coordinates, 1-point glass, glass outside the world, a repeated YAML key, an absurd resolution
    or origin, a boolean threshold: exit 2 and one line naming the file and the vertex / line."""
    _room_png(tmp_path / "room.png")
    (tmp_path / fname).write_text(text, encoding="utf-8")
    code, err = _run_world(tmp_path, capsys, fname)
    assert code == 2 and len(err) == 1, err
    assert str(tmp_path / fname) in err[0] and needle in err[0], err[0]


def test_image_without_yaml_names_what_a_config_can_do(tmp_path, capsys) -> None:
    _room_png(tmp_path / "room.png")
    code, err = _run_world(tmp_path, capsys, "room.png")
    assert code == 2 and len(err) == 1, err
    assert "room.png: an image gives no scale: put a ROS map_server YAML beside it (room.yaml" in err[0]
    assert "[world] path" in err[0] and "pass resolution=" not in err[0]
    (tmp_path / "room.yaml").write_text(ROOM_YAML, encoding="utf-8")  # the fix the message names
    assert load_world(tmp_path / "room.png").area == pytest.approx(9.0)


def test_geojson_3d_positions_and_unclosed_rings_are_read(tmp_path, capsys) -> None:
    """RFC 7946 positions [x, y, z] (z dropped, also mixed with [x, y]) and rings left open (closed, as
    GDAL and shapely read them) give the same world as the plain closed 2-D square."""
    ring = [(0, 0), (5, 0), (5, 5), (0, 5), (0, 0)]
    variants = {
        "plain.geojson": _poly(*ring),
        "z.geojson": _poly(*[(x, y, 1.5) for x, y in ring]),
        "mixed.geojson": _poly((0, 0), (5, 0, 1), (5, 5), (0, 5, 2), (0, 0)),
        "open.geojson": _poly(*ring[:-1]),
    }
    glass = {"type": "LineString", "coordinates": [[1, 2.5, 0.0], [4, 2.5, 3.0]]}
    worlds = {}
    for name, geom in variants.items():
        (tmp_path / name).write_text(_fc(({}, geom), ({"role": "glass"}, glass)), encoding="utf-8")
        worlds[name] = load_world(tmp_path / name)
    for w in worlds.values():
        assert w.area == pytest.approx(25.0)
        assert w.free.equals(worlds["plain.geojson"].free)
        np.testing.assert_array_equal(w.glass, [[[1, 2.5], [4, 2.5]]])
    code, err = _run_world(tmp_path, capsys, "z.geojson")
    assert code == 0, err


def test_glass_drawn_inside_a_wall_is_accepted(tmp_path):
    """A window drawn in a wall between two rooms lies outside the free space but inside the building:
    harmless, and read (only glass off the building is refused)."""
    import json

    rooms = [  # two rooms and the door between them (the wall at x in [4, 4.2], y < 3)
        [[0, 0], [4, 0], [4, 4], [0, 4], [0, 0]],
        [[4.2, 0], [8, 0], [8, 4], [4.2, 4], [4.2, 0]],
        [[3.9, 3.0], [4.3, 3.0], [4.3, 3.8], [3.9, 3.8], [3.9, 3.0]],
    ]
    feats = [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [r]}}
        for r in rooms
    ]
    feats.append(
        {
            "type": "Feature",
            "properties": {"role": "glass"},
            "geometry": {"type": "LineString", "coordinates": [[4.1, 1.0], [4.1, 2.0]]},
        }
    )
    p = tmp_path / "w.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    from drivers.world_files import load_world

    world = load_world(p)
    assert world.free.area == pytest.approx(4 * 4 + 3.8 * 4 + 0.2 * 0.8) and len(world.glass) == 1
