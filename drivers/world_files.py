"""The files simulation worlds are read from (:func:`load_world`, dispatch on the suffix).

* ``.json``: a HouseExpo plan (houseExpo++ or the original layout): the ``verts`` ring is the free space.
* ``.geojson``: a FeatureCollection in local metres; polygons are free space (no role or role ``free``),
  polygons with role ``obstacle`` are subtracted, line strings with role ``glass`` are glass. Positions
  may be ``[x, y]`` or ``[x, y, z]`` (z is dropped); a ring that is not closed is closed (as GDAL and
  shapely read it, though RFC 7946 asks for closed rings); glass entirely outside the free space is
  refused (it would block nothing: a glass line in another frame or unit).
* ``.png`` / ``.pgm``: an occupancy image, with a ROS ``map_server`` YAML beside it or an explicit
  ``resolution`` (then the ipa rule: grey >= 250 is free, origin (0, 0)).
* ``.yaml`` / ``.yml``: a ROS ``map_server`` map description pointing at its image.

Every failure to read a world is a :class:`~drivers.world.WorldError` naming the file and what is wrong.
Coordinates beyond :data:`~drivers.world.MAX_COORD` (1e6 m) from the origin are refused, naming the
vertex; a map image's resolution must lie in [1e-4, 100] m per pixel.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from drivers.occupancy_polygons import occupancy_to_free_space
from drivers.scan import MAX_ANGLE
from drivers.world import MAX_COORD, Geometry, World, WorldError, polygonal_part

WORLDS_DIR = Path(__file__).resolve().parent / "worlds"
WORLD_SUFFIXES = (".json", ".geojson", ".png", ".pgm", ".yaml", ".yml")
_BUNDLED_ENTRY_SUFFIXES = (".json", ".geojson", ".yaml")
# metres per pixel a map image may have: 0.1 mm .. 100 m (ROS maps are 0.01 .. 0.1). Outside, the traced
# polygon's coordinates vanish below float resolution or overflow.
RESOLUTION_RANGE = (1e-4, 100.0)


def _repair_ring_polygon(poly: Polygon, where: str, what: str) -> Geometry:
    """Validate a polygon read from a file; repair self-touching rings, refuse real self-intersections.

    A ring whose repaired area differs from its signed (shoelace) area crosses itself: refused."""
    if poly.is_valid:
        return poly
    reason = shapely.is_valid_reason(poly)
    repaired = polygonal_part(shapely.make_valid(poly))
    if repaired.is_empty or repaired.area <= 1e-12:
        raise WorldError(where, f"{what} encloses zero area ({reason})")
    signed = abs(_shoelace(np.asarray(poly.exterior.coords))) - sum(
        abs(_shoelace(np.asarray(r.coords))) for r in poly.interiors
    )
    if abs(repaired.area - signed) > 1e-6 * max(signed, 1.0):
        raise WorldError(where, f"{what} is self-intersecting beyond repair ({reason})")
    return repaired


def _resolution_problem(res: float) -> str | None:
    """What is wrong with a map image's resolution (m/pixel) outside :data:`RESOLUTION_RANGE`, or None."""
    lo, hi = RESOLUTION_RANGE
    return None if lo <= res <= hi else f"{res:g} m/pixel is outside [{lo:g}, {hi:g}]"


def _beyond() -> str:
    """The bound on world coordinates, for error messages."""
    return f"beyond {MAX_COORD:g} m from (0, 0) (worlds are in local metres)"


def _xy(p: Any) -> str:
    return f"[{p[0]:g}, {p[1]:g}]"


def _shoelace(c: np.ndarray) -> float:
    x, y = c[:, 0], c[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _parse_points(value: Any, where: str, key: str, min_points: int) -> np.ndarray:
    """A list of [x, y] numbers -> (n, 2) float array, with errors naming the key and the index."""
    if not isinstance(value, list):
        raise WorldError(where, f"'{key}' must be a list of [x, y] points, got {type(value).__name__}")
    pts = np.empty((len(value), 2))
    for i, v in enumerate(value):
        if not (
            isinstance(v, list | tuple)
            and len(v) >= 2
            and all(isinstance(c, int | float) and not isinstance(c, bool) for c in v[:2])
        ):
            raise WorldError(where, f"'{key}'[{i}] is not an [x, y] pair of numbers: {v!r}")
        pts[i] = v[0], v[1]
    if not np.isfinite(pts).all():
        bad = int(np.flatnonzero(~np.isfinite(pts).all(axis=1))[0])
        raise WorldError(where, f"'{key}'[{bad}] is not finite")
    far = np.abs(pts).max(axis=1) > MAX_COORD if pts.size else np.zeros(0, dtype=bool)
    if far.any():
        bad = int(np.flatnonzero(far)[0])
        raise WorldError(where, f"'{key}'[{bad}] = {_xy(pts[bad])} is {_beyond()}")
    # drop consecutive repeats and an explicit closing vertex
    if pts.shape[0]:
        keep = np.ones(pts.shape[0], dtype=bool)
        keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
        pts = pts[keep]
        if pts.shape[0] > 1 and np.all(pts[0] == pts[-1]):
            pts = pts[:-1]
    if pts.shape[0] < min_points:
        raise WorldError(
            where, f"'{key}' has {pts.shape[0]} distinct vertices, a polygon needs at least {min_points}"
        )
    return pts


# --------------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------------


def load_world(
    path: str | Path,
    *,
    resolution: float | None = None,
    name: str | None = None,
    min_component_area: float | None = None,
    simplify: bool = True,
) -> World:
    """Load a world file, dispatching on its suffix (see the module docstring).

    Args:
        path: the file.
        resolution: metres per pixel for an image without a YAML (the ipa rule: grey >= 250 free, origin 0).
        name: the world's name (default: the file stem).
        min_component_area: images only: keep, besides the largest free component, every component of at
            least this area (m^2). Default: only the largest.
        simplify: images only: merge pixel staircase runs where the boundary moves by at most half a pixel.
    """
    p = Path(path)
    if not p.exists():
        raise WorldError(p, "file not found")
    if not p.is_file():
        raise WorldError(p, "not a file")
    suffix = p.suffix.lower()
    nm = name or p.stem
    try:
        if suffix == ".json":
            return _load_houseexpo(p, nm)
        if suffix == ".geojson":
            return _load_geojson(p, nm)
        if suffix in (".png", ".pgm"):
            return _load_image_world(p, nm, resolution, min_component_area, simplify)
        if suffix in (".yaml", ".yml"):
            return _load_map_yaml(p, nm, min_component_area, simplify)
    except WorldError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, OSError, shapely.errors.ShapelyError) as e:
        raise WorldError(p, f"cannot be read as a world: {type(e).__name__}: {_one_line(e)}") from e
    raise WorldError(p, f"unknown world suffix '{p.suffix}': expected one of {', '.join(WORLD_SUFFIXES)}")


def _one_line(e: BaseException) -> str:
    """A library's exception message on one line (GEOS messages end with a newline)."""
    return " ".join(str(e).split())


def bundled_world_names() -> list[str]:
    """Names of the worlds shipped in ``drivers/worlds/`` (loadable with :func:`bundled_world`)."""
    return sorted({f.stem for f in WORLDS_DIR.iterdir() if f.suffix in _BUNDLED_ENTRY_SUFFIXES})


@lru_cache(maxsize=32)
def bundled_world(name: str) -> World:
    """A bundled world by name, e.g. ``"apartment"`` (see ``drivers/worlds/README.md``); cached."""
    for suffix in _BUNDLED_ENTRY_SUFFIXES:
        f = WORLDS_DIR / f"{name}{suffix}"
        if f.is_file():
            return load_world(f, name=name)
    raise WorldError(
        WORLDS_DIR / name, f"no bundled world named '{name}'; available: {bundled_world_names()}"
    )


def _read_json(p: Path) -> Any:
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise WorldError(p, f"not UTF-8 text (byte {e.start})") from None
    if not text.strip():
        raise WorldError(p, "empty file")
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise WorldError(p, f"invalid JSON at line {e.lineno}, column {e.colno}: {e.msg}") from None


# -- HouseExpo ---------------------------------------------------------------------------------------


def _load_houseexpo(p: Path, name: str) -> World:
    """HouseExpo plan: ``verts`` is the free-space ring in metres (clockwise y-up in the dataset; the
    orientation is tested, not assumed). Both the houseExpo++ and the original layout are accepted."""
    obj = _read_json(p)
    if not isinstance(obj, dict):
        raise WorldError(p, f"a HouseExpo plan is a JSON object, got {type(obj).__name__}")
    if "verts" not in obj:
        raise WorldError(p, "missing key 'verts' (the free-space polygon of a HouseExpo plan)")
    verts = _parse_points(obj["verts"], str(p), "verts", 3)
    poly = _repair_ring_polygon(Polygon(verts), str(p), "'verts'")
    info: dict[str, Any] = {"format": "houseexpo", "rooms": _houseexpo_rooms(obj.get("room_category"))}
    for k in ("id", "room_num"):
        if k in obj:
            info[k] = obj[k]
    return World.from_geometry(name, poly, source=str(p), info=info)


def _houseexpo_rooms(cats: Any) -> list[tuple[str, tuple[float, float, float, float]]]:
    """Room bounding boxes (category, (x1, y1, x2, y2)); metadata only, malformed entries are skipped."""
    rooms: list[tuple[str, tuple[float, float, float, float]]] = []
    if not isinstance(cats, dict):
        return rooms
    for cat, val in cats.items():
        boxes = val.get("bounds") if isinstance(val, dict) else val
        if not isinstance(boxes, list):
            continue
        for b in boxes:
            if isinstance(b, list) and len(b) == 4 and all(isinstance(c, int | float) for c in b):
                rooms.append((str(cat), tuple(float(c) for c in b)))  # type: ignore[arg-type]
    return rooms


# -- GeoJSON -----------------------------------------------------------------------------------------


_POLYGON_TYPES = ("Polygon", "MultiPolygon")
_LINE_TYPES = ("LineString", "MultiLineString")


#: m: glass farther than this from the free space is off the building (a wall is thinner)
GLASS_REACH = 1.0


def _load_geojson(p: Path, name: str) -> World:
    """GeoJSON FeatureCollection in local metres: free polygons minus ``obstacle`` polygons; ``glass``
    line strings block motion only."""
    obj = _read_json(p)
    if not isinstance(obj, dict) or obj.get("type") != "FeatureCollection":
        raise WorldError(p, "a GeoJSON world must be a FeatureCollection")
    feats = obj.get("features")
    if not isinstance(feats, list) or not feats:
        raise WorldError(p, "the FeatureCollection has no 'features'")
    free: list[shapely.Geometry] = []
    holes: list[shapely.Geometry] = []
    glass: list[tuple[int, np.ndarray]] = []  # (feature index, (k, 2) points of one line)
    for i, f in enumerate(feats):
        where = f"feature {i}"
        if not isinstance(f, dict) or not isinstance(f.get("geometry"), dict):
            raise WorldError(p, f"{where} has no geometry object")
        props = f.get("properties") or {}
        if not isinstance(props, dict):
            raise WorldError(p, f"{where}: 'properties' must be an object")
        role = props.get("role", "free")
        gtype = f["geometry"].get("type")
        geometry = f["geometry"]
        if gtype in _DEPTH:
            try:
                coords = _positions_2d(geometry.get("coordinates"), _DEPTH[gtype], "")
            except _CoordError as e:
                raise WorldError(p, f"{where}: {gtype} {e}") from None
            if gtype == "LineString" and len(coords) == 1:
                raise WorldError(p, f"{where}: LineString has 1 position, a line needs at least 2")
            geometry = {"type": gtype, "coordinates": coords}
        try:
            geom = shapely.geometry.shape(geometry)
        except (
            ValueError,
            TypeError,
            KeyError,
            IndexError,
            AttributeError,
            shapely.errors.ShapelyError,
        ) as e:
            raise WorldError(p, f"{where}: invalid {gtype} geometry: {_one_line(e)}") from None
        if role in ("free", "obstacle"):
            if gtype not in _POLYGON_TYPES:
                raise WorldError(p, f"{where}: role '{role}' needs a Polygon or MultiPolygon, got {gtype}")
            if not geom.is_empty and not geom.is_valid:
                polys = geom.geoms if isinstance(geom, MultiPolygon) else [geom]
                geom = shapely.union_all([_repair_ring_polygon(g, str(p), where) for g in polys])
            if geom.is_empty or geom.area <= 0:
                raise WorldError(p, f"{where}: {gtype} has zero area")
            (free if role == "free" else holes).append(geom)
        elif role == "glass":
            if gtype not in _LINE_TYPES:
                raise WorldError(
                    p, f"{where}: role 'glass' needs a LineString or MultiLineString, got {gtype}"
                )
            for line in shapely.get_parts(geom):
                c = np.asarray(line.coords, dtype=float).reshape(-1, 2)
                if c.shape[0] >= 2:
                    glass.append((i, c))
        else:
            raise WorldError(p, f"{where}: unknown role '{role}' (expected free, obstacle or glass)")
    if not free:
        raise WorldError(p, "no free-space polygon (features with no role or role 'free')")
    space = shapely.union_all(free)
    if holes:
        space = shapely.difference(space, shapely.union_all(holes))
    space = polygonal_part(space)
    if space.is_empty or space.area <= 0:
        raise WorldError(p, "the free space is empty after subtracting the obstacles")
    space = shapely.simplify(space, 0.0)  # drop collinear vertices left by the boolean operations
    # glass within a wall (a window drawn in it) is harmless; glass off the building is a mistake
    for i, c in glass:
        if space.distance(shapely.LineString(c)) > GLASS_REACH:
            raise WorldError(
                p,
                f"feature {i}: glass line from {_xy(c[0])} to {_xy(c[-1])} lies entirely outside the world, "
                f"more than {GLASS_REACH:g} m from its free space (bounds "
                f"{', '.join(f'{b:g}' for b in space.bounds)}): it would block nothing",
            )
    segs = [np.stack((c[:-1], c[1:]), axis=1) for _, c in glass]
    g = np.concatenate(segs) if segs else np.zeros((0, 2, 2))
    info = {"format": "geojson", "obstacles": len(holes), "properties": obj.get("properties", {})}
    return World.from_geometry(name, space, glass=g, source=str(p), info=info)


# nesting depth of the positions in a geometry's "coordinates" (0: the member is one position)
_DEPTH = {"Point": 0, "MultiPoint": 1, "LineString": 1, "MultiLineString": 2, "Polygon": 2, "MultiPolygon": 3}


class _CoordError(ValueError):
    """A GeoJSON coordinate list that is not what its geometry type needs (the message says where)."""


def _positions_2d(coords: Any, depth: int, at: str) -> Any:
    """GeoJSON ``coordinates`` of nesting ``depth`` with every position cut to ``[x, y]`` (a z is dropped).

    Raises :class:`_CoordError` naming ``coordinates[i][j]...`` for a member that is not a list, a
    position with fewer than 2 numbers, a value that is not a number (a string, which shapely would
    convert silently), not finite (JSON's NaN, Infinity) or beyond :data:`MAX_COORD`."""
    where = f"coordinates{at}"
    if depth > 0:
        if not isinstance(coords, list):
            raise _CoordError(f"{where} is {_short(coords)}, expected a list of positions")
        return [_positions_2d(c, depth - 1, f"{at}[{k}]") for k, c in enumerate(coords)]
    if not isinstance(coords, list) or len(coords) < 2:
        raise _CoordError(f"{where} is {_short(coords)}, not a position [x, y] or [x, y, z]")
    for c in coords:
        if isinstance(c, bool) or not isinstance(c, int | float):
            raise _CoordError(f"has a coordinate that is not a number: {_short(c)} at {where}")
        if not math.isfinite(c):
            raise _CoordError(f"has a coordinate that is not finite: {c!r} (NaN or Infinity) at {where}")
    if not max(abs(coords[0]), abs(coords[1])) <= MAX_COORD:
        raise _CoordError(f"position {where} = {_xy(coords)} is {_beyond()}")
    return [float(coords[0]), float(coords[1])]


def _short(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 40 else r[:37] + "..."


# -- occupancy images ----------------------------------------------------------------------------------


def _load_image_world(
    p: Path, name: str, resolution: float | None, min_area: float | None, simplify: bool
) -> World:
    if resolution is None:
        for yml in (p.with_suffix(".yaml"), p.with_suffix(".yml")):
            if yml.is_file():
                return _load_map_yaml(yml, name, min_area, simplify)
        _read_image(p, grey=True)  # a file that is no image says so first
        raise WorldError(
            p,
            f"an image gives no scale: put a ROS map_server YAML beside it ({p.stem}.yaml with image: "
            f"{p.name}, resolution in m/pixel, e.g. 0.05 for the ipa maps, and origin: [0, 0, 0]) "
            "and give that YAML or this image as [world] path (resolution= in Python)",
        )
    if not (isinstance(resolution, int | float) and math.isfinite(resolution) and resolution > 0):
        raise WorldError(p, f"resolution must be a positive number of metres per pixel, got {resolution!r}")
    if (problem := _resolution_problem(resolution)) is not None:
        raise WorldError(p, f"resolution {problem}")
    grey = _read_image(p, grey=True)
    mask = grey >= 250  # the ipa rule (ipa_room_segmentation client): grey >= 250 free, else occupied
    free = occupancy_to_free_space(mask, float(resolution), (0.0, 0.0, 0.0), str(p), min_area, simplify)
    info = {
        "format": "image",
        "resolution": float(resolution),
        "origin": (0.0, 0.0, 0.0),
        "free_pixels": int(mask.sum()),
        "image_shape": mask.shape,
    }
    return World.from_geometry(name, free, source=str(p), info=info)


def _read_image(p: Path, grey: bool) -> np.ndarray:
    import cv2

    try:
        data = np.fromfile(p, dtype=np.uint8)
    except OSError as e:
        raise WorldError(p, f"cannot read the image: {e}") from None
    if data.size == 0:
        raise WorldError(p, "empty file")
    img = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE if grey else cv2.IMREAD_UNCHANGED)
    if img is None or img.size == 0:
        raise WorldError(p, "not a readable PNG/PGM image")
    return img


def _load_map_yaml(y: Path, name: str, min_area: float | None, simplify: bool) -> World:
    """ROS map_server map: ``image``, ``resolution``, ``origin`` [x, y, yaw] of the lower-left pixel,
    ``negate``, ``occupied_thresh``, ``free_thresh``, ``mode`` (trinary by default). Only cells below
    ``free_thresh`` are free; unknown and occupied cells are not."""
    meta = parse_map_yaml(y)
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise WorldError(
                y, f"missing key '{key}' (a ROS map_server YAML needs image, resolution and origin)"
            )
    res = meta["resolution"]
    if not (isinstance(res, int | float) and not isinstance(res, bool) and math.isfinite(res) and res > 0):
        raise WorldError(y, f"{_at(meta, 'resolution')} must be a positive number (m/pixel), got {res!r}")
    if (problem := _resolution_problem(res)) is not None:
        raise WorldError(y, f"{_at(meta, 'resolution')} {problem}")
    origin = meta["origin"]
    if not (
        isinstance(origin, list)
        and len(origin) in (2, 3)
        and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in origin)
    ):
        raise WorldError(y, f"{_at(meta, 'origin')} must be [x, y, yaw], got {origin!r}")
    ox, oy, yaw = (float(v) for v in (*origin, 0.0)[:3])
    if not max(abs(ox), abs(oy)) <= MAX_COORD:
        raise WorldError(y, f"{_at(meta, 'origin')} {_xy((ox, oy))} is {_beyond()}")
    if not abs(yaw) <= MAX_ANGLE:
        raise WorldError(y, f"{_at(meta, 'origin')} yaw {yaw:g} is not an angle within a turn (rad)")
    negate = meta.get("negate", 0)
    occ_th = meta.get("occupied_thresh", 0.65)
    free_th = meta.get("free_thresh", 0.196)
    mode = str(meta.get("mode", "trinary"))
    for key, v in (("occupied_thresh", occ_th), ("free_thresh", free_th)):
        if not (isinstance(v, int | float) and not isinstance(v, bool) and 0.0 <= v <= 1.0):
            raise WorldError(y, f"{_at(meta, key)} must be a number in [0, 1], got {v!r}")
    if free_th > occ_th:
        raise WorldError(y, f"'free_thresh' {free_th} is above 'occupied_thresh' {occ_th}")
    if negate not in (0, 1, "0", "1", "true", "false", "True", "False"):  # True == 1, False == 0
        raise WorldError(y, f"'negate' must be 0 or 1, got {negate!r}")
    if mode not in ("trinary", "scale", "raw"):
        raise WorldError(y, f"'mode' must be trinary, scale or raw, got {mode!r}")
    if not isinstance(meta["image"], str) or not meta["image"]:
        raise WorldError(y, "'image' must be a file name")
    img_path = Path(meta["image"])
    if not img_path.is_absolute():
        img_path = y.parent / img_path
    if not img_path.is_file():
        raise WorldError(y, f"image not found: {img_path}")
    try:
        img = _read_image(img_path, grey=False)
    except WorldError as e:
        raise WorldError(y, f"image {img_path}: {e.what}") from None
    if img.dtype == np.uint16:
        img = img / 257.0
    value = img.astype(float) if img.ndim == 2 else img[..., :3].astype(float).mean(axis=2)
    if negate in (1, "1", "true", "True"):
        value = 255.0 - value
    # raw: the value is the occupancy itself (0 free); trinary/scale: free iff occupancy < free_thresh
    mask = np.rint(value) == 0 if mode == "raw" else (255.0 - value) / 255.0 < float(free_th)
    free = occupancy_to_free_space(
        mask, float(res), (ox, oy, yaw), f"{y} (image {img_path.name})", min_area, simplify
    )
    info = {
        "format": "ros_map",
        "resolution": float(res),
        "origin": (ox, oy, yaw),
        "image": str(img_path),
        "free_pixels": int(mask.sum()),
        "image_shape": mask.shape,
    }
    return World.from_geometry(name, free, source=str(y), info=info)


def parse_map_yaml(y: Path) -> dict[str, Any]:
    """Read the flat ``key: value`` YAML of a ROS map_server map (numbers, strings, booleans and flow lists
    such as ``[x, y, yaw]``). Nested YAML is refused with the line number; PyYAML is not needed."""
    try:
        text = Path(y).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise WorldError(y, "not UTF-8 text") from None
    if not text.strip():
        raise WorldError(y, "empty file")
    out: dict[str, Any] = _KeyLines()
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = _strip_yaml_comment(raw).rstrip()
        if not line.strip() or line.strip() in ("---", "..."):
            continue
        if line[0].isspace() or ":" not in line:
            raise WorldError(
                y, f"line {lineno}: expected 'key: value' (flat map_server YAML), got {raw.strip()!r}"
            )
        key, _, val = line.partition(":")
        key = key.strip().strip("'\"")
        if key in out:
            raise WorldError(
                y,
                f"line {lineno}: duplicate key '{key}' (first at line {out.lines[key]}); a map YAML gives "
                "each key once",
            )
        out[key] = _yaml_scalar_or_list(val.strip(), y, lineno)
        out.lines[key] = lineno
    return out


class _KeyLines(dict):
    """The parsed map YAML; ``lines`` maps each key to its 1-based line."""

    def __init__(self) -> None:
        super().__init__()
        self.lines: dict[str, int] = {}


def _at(meta: dict[str, Any], key: str) -> str:
    """``line N: 'key'`` for a key read from a map YAML (``'key'`` alone for a default)."""
    line = getattr(meta, "lines", {}).get(key)
    return f"'{key}'" if line is None else f"line {line}: '{key}'"


def _strip_yaml_comment(s: str) -> str:
    quote = None
    for i, ch in enumerate(s):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or s[i - 1].isspace()):
            return s[:i]
    return s


def _yaml_scalar_or_list(v: str, y: Path, lineno: int) -> Any:
    if v.startswith("["):
        if not v.endswith("]"):
            raise WorldError(y, f"line {lineno}: unterminated list {v!r}")
        inner = v[1:-1].strip()
        return [] if not inner else [_yaml_scalar(t.strip()) for t in inner.split(",")]
    return _yaml_scalar(v)


def _yaml_scalar(v: str) -> Any:
    if len(v) >= 2 and v[0] == v[-1] and v[0] in "'\"":
        return v[1:-1]
    low = v.lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    if low in ("", "~", "null"):
        return None
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        return v
