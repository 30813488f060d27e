"""Simulation worlds: the true workspace ``W`` of Definition 2.1 and the files it is read from.

A :class:`World` holds the free space ``W`` (an open set: ``contains`` is strict), its boundary ``dW`` as
directed wall segments (free space on the left, so the left normal is the surface normal ``n`` of
Definition 2.1 and Section 3.2), and *glass*: thin barriers that stop the robot but are invisible to the
laser (the glass door of Section 7, Figure 17). Worlds carry no map knowledge; the simulated laser
(:mod:`drivers.laser`) and robot (:mod:`drivers.robot`) use them as ground truth.

Loaders (:func:`load_world`, dispatch on the suffix):

* ``.json``: a HouseExpo plan (houseExpo++ or the original layout): the ``verts`` ring is the free space.
* ``.geojson``: a FeatureCollection in local metres; polygons are free space (no role or role ``free``),
  polygons with role ``obstacle`` are subtracted, line strings with role ``glass`` are glass.
* ``.png`` / ``.pgm``: an occupancy image, with a ROS ``map_server`` YAML beside it or an explicit
  ``resolution`` (then the ipa rule: grey >= 250 is free, origin (0, 0)).
* ``.yaml`` / ``.yml``: a ROS ``map_server`` map description pointing at its image.

Every failure to read a world is a :class:`WorldError` naming the file and what is wrong.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString, MultiPolygon, Point, Polygon
from shapely.geometry.polygon import orient
from shapely.ops import polylabel

WORLDS_DIR = Path(__file__).resolve().parent / "worlds"
WORLD_SUFFIXES = (".json", ".geojson", ".png", ".pgm", ".yaml", ".yml")
_BUNDLED_ENTRY_SUFFIXES = (".json", ".geojson", ".yaml")

Geometry = Polygon | MultiPolygon


class WorldError(ValueError):
    """A world file that cannot be used; the message names the file and what is wrong."""

    def __init__(self, source: str | Path, what: str) -> None:
        super().__init__(f"{source}: {what}")
        self.source = str(source)
        self.what = what


# --------------------------------------------------------------------------------------------------
# The world
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class World:
    """The true workspace ``W`` of Definition 2.1, ready for ray casting and collision checks.

    Attributes:
        name: short name (file stem).
        free: the free space (valid ``Polygon`` or ``MultiPolygon``; inside = free).
        walls: (m, 2, 2) boundary segments of ``free``, directed with free space on their LEFT
            (exteriors counter-clockwise, holes clockwise). The laser sees these.
        wall_next: (m,) index of the segment that follows segment ``i`` along its ring.
        glass: (g, 2, 2) segments that block motion but are invisible to the laser.
        source: the path the world was loaded from (or a description).
        info: format-specific metadata (HouseExpo id, rooms, map resolution, ...).
    """

    name: str
    free: Geometry
    walls: np.ndarray
    wall_next: np.ndarray
    glass: np.ndarray
    source: str = ""
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = self.source or self.name
        if not isinstance(self.free, Polygon | MultiPolygon) or self.free.is_empty:
            raise WorldError(where, "free space must be a non-empty Polygon or MultiPolygon")
        if not self.free.is_valid:
            why = shapely.is_valid_reason(self.free)
            raise WorldError(where, f"free space is not a valid polygon: {why}")
        walls = np.array(self.walls, dtype=float).reshape(-1, 2, 2)
        nxt = np.array(self.wall_next, dtype=np.intp).reshape(-1)
        glass = np.array(self.glass, dtype=float).reshape(-1, 2, 2)
        if walls.shape[0] < 3 or nxt.shape != (walls.shape[0],):
            raise WorldError(where, "walls must be (m >= 3, 2, 2) with a (m,) wall_next")
        if nxt.min() < 0 or nxt.max() >= walls.shape[0]:
            raise WorldError(where, "wall_next holds an index out of range")
        if not (np.isfinite(walls).all() and np.isfinite(glass).all()):
            raise WorldError(where, "non-finite wall or glass coordinates")
        for name, arr in (("walls", walls), ("wall_next", nxt), ("glass", glass)):
            object.__setattr__(self, name, _read_only(arr))
        object.__setattr__(self, "info", MappingProxyType(dict(self.info)))
        shapely.prepare(self.free)

    # -- construction -------------------------------------------------------------------------------

    @classmethod
    def from_geometry(
        cls,
        name: str,
        free: Geometry,
        glass: Iterable[Any] | np.ndarray = (),
        source: str = "",
        info: Mapping[str, Any] | None = None,
    ) -> World:
        """Build a world from a free-space polygon: walls are its boundary, directed free-on-the-left."""
        where = source or name
        free = _clean_free(free, where)
        walls, nxt = boundary_segments(free)
        g = np.asarray(list(glass) if not isinstance(glass, np.ndarray) else glass, dtype=float)
        return cls(name, free, walls, nxt, g.reshape(-1, 2, 2), source, dict(info or {}))

    # -- derived arrays and indexes (built once, cached on the instance) ----------------------------

    @cached_property
    def wall_prev(self) -> np.ndarray:
        """(m,) index of the segment before segment ``i`` along its ring."""
        prev = np.empty_like(self.wall_next)
        prev[self.wall_next] = np.arange(self.wall_next.size)
        return _read_only(prev)

    @cached_property
    def wall_lengths(self) -> np.ndarray:
        return _read_only(np.hypot(*(self.walls[:, 1] - self.walls[:, 0]).T))

    @cached_property
    def wall_normals(self) -> np.ndarray:
        """(m, 2) unit LEFT normals: the surface normal of Definition 2.1, pointing into free space."""
        d = self.walls[:, 1] - self.walls[:, 0]
        n = np.column_stack((-d[:, 1], d[:, 0]))
        return _read_only(n / self.wall_lengths[:, None])

    @cached_property
    def corner_normals(self) -> np.ndarray:
        """(m, 2) unit normal at the END vertex of segment ``i``: the average of the normals of ``i`` and
        ``wall_next[i]`` (Section 3.2: a corner is seen if the averaged normal meets the incidence limit)."""
        n = self.wall_normals + self.wall_normals[self.wall_next]
        norm = np.hypot(n[:, 0], n[:, 1])
        # a 180-degree spike (normals opposite): fall back to the segment's own normal
        flat = norm < 1e-12
        n[flat] = self.wall_normals[flat]
        norm[flat] = 1.0
        return _read_only(n / norm[:, None])

    @cached_property
    def wall_tree(self) -> shapely.STRtree:
        """STRtree over the wall segments (what the laser can see)."""
        return shapely.STRtree(shapely.linestrings(self.walls))

    @cached_property
    def barriers(self) -> np.ndarray:
        """(m + g, 2, 2): walls then glass, everything that blocks motion."""
        return _read_only(np.concatenate((self.walls, self.glass), axis=0))

    @cached_property
    def barrier_tree(self) -> shapely.STRtree:
        """STRtree over walls and glass (what blocks motion)."""
        return shapely.STRtree(shapely.linestrings(self.barriers))

    @cached_property
    def components(self) -> list[Polygon]:
        """Connected components of the free space, largest first."""
        polys = list(self.free.geoms) if isinstance(self.free, MultiPolygon) else [self.free]
        return sorted(polys, key=lambda p: -p.area)

    @property
    def area(self) -> float:
        return float(self.free.area)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return tuple(float(v) for v in self.free.bounds)  # type: ignore[return-value]

    # -- queries --------------------------------------------------------------------------------------

    def contains(self, xy: Any) -> np.ndarray:
        """Vectorised: which points ``(..., 2)`` lie strictly inside the free space."""
        xy = np.asarray(xy, dtype=float)
        return shapely.contains_xy(self.free, xy[..., 0], xy[..., 1])

    def clearance(self, xy: Any) -> np.ndarray:
        """Vectorised: distance from points ``(..., 2)`` to the nearest wall or glass segment (unsigned)."""
        xy = np.asarray(xy, dtype=float)
        flat = xy.reshape(-1, 2)
        out = np.empty(flat.shape[0])
        if flat.shape[0]:
            idx, dist = self.barrier_tree.query_nearest(shapely.points(flat), return_distance=True)
            out[idx[0]] = dist
        return out.reshape(xy.shape[:-1])

    def segment_is_free(self, a: Any, b: Any, radius: float = 0.0) -> bool:
        """True when a disc of ``radius`` moving from ``a`` to ``b`` stays in free space and touches no wall
        or glass segment (touching counts as a collision)."""
        a = np.asarray(a, dtype=float)[:2]
        b = np.asarray(b, dtype=float)[:2]
        if not bool(self.contains(a)):
            return False
        geom = Point(a) if np.allclose(a, b, rtol=0.0, atol=1e-12) else LineString([a, b])
        if radius > 0:
            hits = self.barrier_tree.query(geom, predicate="dwithin", distance=radius)
        else:
            hits = self.barrier_tree.query(geom, predicate="intersects")
        return hits.size == 0

    def sweep_fraction(self, a: Any, b: Any, radius: float = 0.0) -> float:
        """Largest ``f`` in [0, 1] such that a disc of ``radius`` moving from ``a`` to ``a + f (b - a)``
        does not come closer than ``radius`` to any wall or glass segment (exact, vectorised).

        Returns 0 when the disc at ``a`` already touches a barrier or ``a`` is not in free space."""
        a = np.asarray(a, dtype=float)[:2]
        b = np.asarray(b, dtype=float)[:2]
        if not bool(self.contains(a)):
            return 0.0
        d = b - a
        dd = float(d @ d)
        if dd < 1e-24:
            return 1.0 if float(self.clearance(a)) > radius else 0.0
        idx = self.barrier_tree.query(LineString([a, b]), predicate="dwithin", distance=max(radius, 1e-12))
        if idx.size == 0:
            return 1.0
        seg = self.barriers[idx]
        return float(min(1.0, _first_contact(a, d, seg, radius)))

    def sample_free_points(
        self,
        rng: Any,
        n: int,
        min_clearance: float = 0.0,
        largest_only: bool = True,
    ) -> np.ndarray:
        """``n`` points drawn uniformly in the free space (the largest component by default) whose clearance
        is at least ``min_clearance``; rejection sampling in batches, reproducible from ``rng``."""
        rng = np.random.default_rng(rng)
        region = self.components[0] if largest_only else self.free
        x0, y0, x1, y1 = region.bounds
        out: list[np.ndarray] = []
        have = 0
        for _ in range(200):
            cand = rng.uniform((x0, y0), (x1, y1), size=(max(4 * n, 256), 2))
            cand = cand[shapely.contains_xy(region, cand[:, 0], cand[:, 1])]
            if min_clearance > 0 and cand.size:
                cand = cand[self.clearance(cand) >= min_clearance]
            out.append(cand)
            have += cand.shape[0]
            if have >= n:
                return np.concatenate(out)[:n]
        raise WorldError(
            self.source or self.name, f"could not sample {n} free points with clearance >= {min_clearance} m"
        )

    def auto_start_pose(self, rng_or_seed: Any = 0, min_clearance: float = 0.5) -> np.ndarray:
        """A start pose ``(x, y, theta)`` in the largest free component, at least ``min_clearance`` from any
        wall or glass: drawn uniformly among such points (reproducible from the seed). If no sampled point
        is that far, the pole of inaccessibility (maximum of the distance to walls) is used; if even that is
        closer, a WorldError says so."""
        rng = np.random.default_rng(rng_or_seed)
        try:
            xy = self.sample_free_points(rng, 1, min_clearance=min_clearance)[0]
        except WorldError:
            pole = polylabel(self.components[0], tolerance=1e-3)
            xy = np.array([pole.x, pole.y])
            best = float(self.clearance(xy))
            if best < min_clearance:
                what = f"no free point with clearance >= {min_clearance} m (best {best:.3f} m)"
                raise WorldError(self.source or self.name, what) from None
        theta = float(rng.uniform(-np.pi, np.pi))
        return np.array([xy[0], xy[1], theta])


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _first_contact(a: np.ndarray, d: np.ndarray, seg: np.ndarray, r: float) -> float:
    """Smallest t >= 0 with dist(a + t d, segment) <= r over segments (k, 2, 2); inf if none."""
    p, q = seg[:, 0], seg[:, 1]
    e = q - p
    L = np.hypot(e[:, 0], e[:, 1])
    ok = L > 1e-15
    u = np.where(ok[:, None], e / np.where(ok, L, 1.0)[:, None], 0.0)
    # already in contact at t = 0?
    w0 = a - p
    s0 = np.clip(np.einsum("ij,ij->i", w0, u), 0.0, L)
    dist0 = np.hypot(*(w0 - s0[:, None] * u).T)
    if (dist0 <= r).any():
        return 0.0
    best = np.full(seg.shape[0], np.inf)
    # (1) endpoint discs: |a + t d - c| = r
    A = float(d @ d)
    for c in (p, q):
        w = a - c
        B = 2.0 * (w @ d)
        C = np.einsum("ij,ij->i", w, w) - r * r
        disc = B * B - 4 * A * C
        with np.errstate(invalid="ignore"):
            t = (-B - np.sqrt(disc)) / (2 * A)
        t = np.where((disc >= 0) & (t >= 0), t, np.inf)
        best = np.minimum(best, t)
    # (2) the two lines parallel to the segment at distance r, within the segment's extent
    n = np.column_stack((-u[:, 1], u[:, 0]))
    h0 = np.einsum("ij,ij->i", w0, n)
    hd = n @ d
    along0 = np.einsum("ij,ij->i", w0, u)
    alongd = u @ d
    for side in (r, -r):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (side - h0) / hd
        s = along0 + t * alongd
        valid = ok & (np.abs(hd) > 1e-15) & (t >= 0) & (s >= 0) & (s <= L)
        best = np.minimum(best, np.where(valid, t, np.inf))
    return float(best.min())


# --------------------------------------------------------------------------------------------------
# Geometry helpers
# --------------------------------------------------------------------------------------------------


def boundary_segments(free: Geometry) -> tuple[np.ndarray, np.ndarray]:
    """Directed boundary segments of a polygon (free on the left) and, for each, the next one on its ring."""
    polys = list(free.geoms) if isinstance(free, MultiPolygon) else [free]
    segs: list[np.ndarray] = []
    nexts: list[np.ndarray] = []
    base = 0
    for poly in polys:
        poly = orient(poly, sign=1.0)  # exterior counter-clockwise, holes clockwise: free on the left
        for ring in (poly.exterior, *poly.interiors):
            c = np.asarray(ring.coords, dtype=float)[:-1]
            keep = np.any(np.abs(c - np.roll(c, 1, axis=0)) > 0, axis=1)
            c = c[keep]
            k = c.shape[0]
            if k < 3:
                continue
            segs.append(np.stack((c, np.roll(c, -1, axis=0)), axis=1))
            nexts.append(base + (np.arange(k) + 1) % k)
            base += k
    if not segs:
        return np.zeros((0, 2, 2)), np.zeros(0, dtype=np.intp)
    return np.concatenate(segs), np.concatenate(nexts)


def _polygonal_part(g: shapely.Geometry) -> Geometry:
    """The polygons of a geometry (drops points and lines that ``make_valid`` may leave)."""
    parts = [p for p in shapely.get_parts(g) if isinstance(p, Polygon | MultiPolygon) and not p.is_empty]
    polys: list[Polygon] = []
    for p in parts:
        polys.extend(p.geoms if isinstance(p, MultiPolygon) else [p])
    if not polys:
        return Polygon()
    return polys[0] if len(polys) == 1 else MultiPolygon(polys)


def _clean_free(free: shapely.Geometry, where: str) -> Geometry:
    if free is None or free.is_empty:
        raise WorldError(where, "the free space is empty")
    free = _polygonal_part(free)
    if not free.is_empty and not free.is_valid:
        free = _polygonal_part(shapely.make_valid(free))
        if not free.is_valid:
            raise WorldError(where, "the free space is not a valid polygon and could not be repaired")
    if free.is_empty or free.area <= 0:
        raise WorldError(where, "the free space has zero area")
    # exteriors counter-clockwise, holes clockwise (free space on the left of every ring)
    if isinstance(free, MultiPolygon):
        return MultiPolygon([orient(g, sign=1.0) for g in free.geoms])
    return orient(free, sign=1.0)


def _repair_ring_polygon(poly: Polygon, where: str, what: str) -> Geometry:
    """Validate a polygon read from a file; repair self-touching rings, refuse real self-intersections.

    A ring whose repaired area differs from its signed (shoelace) area crosses itself: refused."""
    if poly.is_valid:
        return poly
    reason = shapely.is_valid_reason(poly)
    repaired = _polygonal_part(shapely.make_valid(poly))
    if repaired.is_empty or repaired.area <= 1e-12:
        raise WorldError(where, f"{what} encloses zero area ({reason})")
    signed = abs(_shoelace(np.asarray(poly.exterior.coords))) - sum(
        abs(_shoelace(np.asarray(r.coords))) for r in poly.interiors
    )
    if abs(repaired.area - signed) > 1e-6 * max(signed, 1.0):
        raise WorldError(where, f"{what} is self-intersecting beyond repair ({reason})")
    return repaired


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
        raise WorldError(p, f"cannot be read as a world: {type(e).__name__}: {e}") from e
    raise WorldError(p, f"unknown world suffix '{p.suffix}': expected one of {', '.join(WORLD_SUFFIXES)}")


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
    glass: list[np.ndarray] = []
    for i, f in enumerate(feats):
        where = f"feature {i}"
        if not isinstance(f, dict) or not isinstance(f.get("geometry"), dict):
            raise WorldError(p, f"{where} has no geometry object")
        props = f.get("properties") or {}
        if not isinstance(props, dict):
            raise WorldError(p, f"{where}: 'properties' must be an object")
        role = props.get("role", "free")
        gtype = f["geometry"].get("type")
        try:
            geom = shapely.geometry.shape(f["geometry"])
        except (
            ValueError,
            TypeError,
            KeyError,
            IndexError,
            AttributeError,
            shapely.errors.ShapelyError,
        ) as e:
            raise WorldError(p, f"{where}: invalid {gtype} geometry: {e}") from None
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
                c = np.asarray(line.coords, dtype=float)[:, :2]
                if c.shape[0] >= 2:
                    glass.append(np.stack((c[:-1], c[1:]), axis=1))
        else:
            raise WorldError(p, f"{where}: unknown role '{role}' (expected free, obstacle or glass)")
    if not free:
        raise WorldError(p, "no free-space polygon (features with no role or role 'free')")
    space = shapely.union_all(free)
    if holes:
        space = shapely.difference(space, shapely.union_all(holes))
    space = _polygonal_part(space)
    if space.is_empty or space.area <= 0:
        raise WorldError(p, "the free space is empty after subtracting the obstacles")
    space = shapely.simplify(space, 0.0)  # drop collinear vertices left by the boolean operations
    g = np.concatenate(glass) if glass else np.zeros((0, 2, 2))
    info = {"format": "geojson", "obstacles": len(holes), "properties": obj.get("properties", {})}
    return World.from_geometry(name, space, glass=g, source=str(p), info=info)


# -- occupancy images ----------------------------------------------------------------------------------


def _load_image_world(
    p: Path, name: str, resolution: float | None, min_area: float | None, simplify: bool
) -> World:
    if resolution is None:
        for yml in (p.with_suffix(".yaml"), p.with_suffix(".yml")):
            if yml.is_file():
                return _load_map_yaml(yml, name, min_area, simplify)
        raise WorldError(
            p,
            "no resolution: pass resolution= (0.05 for the ipa maps) or put a ROS map_server "
            "YAML with the same stem beside the image",
        )
    if not (isinstance(resolution, int | float) and math.isfinite(resolution) and resolution > 0):
        raise WorldError(p, f"resolution must be a positive number of metres per pixel, got {resolution!r}")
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
        raise WorldError(y, f"'resolution' must be a positive number (m/pixel), got {res!r}")
    origin = meta["origin"]
    if not (
        isinstance(origin, list)
        and len(origin) in (2, 3)
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in origin)
    ):
        raise WorldError(y, f"'origin' must be [x, y, yaw], got {origin!r}")
    ox, oy, yaw = (float(v) for v in (*origin, 0.0)[:3])
    negate = meta.get("negate", 0)
    occ_th = meta.get("occupied_thresh", 0.65)
    free_th = meta.get("free_thresh", 0.196)
    mode = str(meta.get("mode", "trinary"))
    for key, v in (("occupied_thresh", occ_th), ("free_thresh", free_th)):
        if not (isinstance(v, int | float) and 0.0 <= v <= 1.0):
            raise WorldError(y, f"'{key}' must be a number in [0, 1], got {v!r}")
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
    if negate in (1, True, "1", "true", "True"):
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
    out: dict[str, Any] = {}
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
        out[key] = _yaml_scalar_or_list(val.strip(), y, lineno)
    return out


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


def occupancy_to_free_space(
    mask: np.ndarray,
    resolution: float,
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
    source: str = "",
    min_component_area: float | None = None,
    simplify: bool = True,
) -> Geometry:
    """Polygonise a boolean free-space image (row 0 at the top) into world metres.

    The boundary follows pixel edges exactly: OpenCV traces (``findContours``, ``RETR_CCOMP``: exteriors
    and holes) a lattice image with one cell per pixel centre, edge and corner, and the diagonal steps of
    the 8-connected trace are replaced by the two pixel edges they cut. Pixels touching only at a corner
    are repaired with ``buffer(0)``. ``origin`` is the pose of the lower-left pixel's outer corner (ROS
    map_server). The largest free component is kept (and every one of at least ``min_component_area``
    m^2); with ``simplify`` pixel staircases are merged where the boundary moves by at most half a pixel.
    """
    import cv2

    mask = np.asarray(mask, dtype=bool)
    if mask.ndim != 2 or not mask.any():
        raise WorldError(source, "the image has no free pixel")
    h, w = mask.shape
    lattice = np.zeros((2 * h + 1, 2 * w + 1), dtype=np.uint8)
    lattice[1::2, 1::2] = mask
    lattice = cv2.dilate(lattice, np.ones((3, 3), np.uint8))  # closed pixel squares on the lattice
    lattice = np.pad(lattice, 1)  # findContours ignores the outermost image row and column
    contours, hierarchy = cv2.findContours(lattice, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if hierarchy is None:
        raise WorldError(source, "no free region could be traced")
    hier = hierarchy[0]
    ox, oy, yaw = origin
    c, s = math.cos(yaw), math.sin(yaw)

    def to_world(ring: np.ndarray) -> np.ndarray:
        u = (ring[:, 0] - 1) / 2.0  # pixel-corner column
        v = (ring[:, 1] - 1) / 2.0  # pixel-corner row (down)
        x, yy = u * resolution, (h - v) * resolution
        return np.column_stack((ox + c * x - s * yy, oy + s * x + c * yy))

    rings = [to_world(_crack_ring(cn[:, 0, :], lattice)) for cn in contours]
    parts: list[shapely.Geometry] = []
    for i, (_nxt, _prv, child, parent) in enumerate(hier):
        if parent != -1 or rings[i].shape[0] < 3:
            continue
        holes = []
        while child != -1:
            if rings[child].shape[0] >= 3:
                holes.append(rings[child])
            child = hier[child][0]
        poly = Polygon(rings[i], holes)
        if not poly.is_valid:
            poly = poly.buffer(0)
        parts.append(poly)
    free = _polygonal_part(shapely.union_all(parts))
    if free.is_empty:
        raise WorldError(source, "no free region could be traced")
    comps = sorted(free.geoms if isinstance(free, MultiPolygon) else [free], key=lambda g: -g.area)
    keep = [comps[0]]
    if min_component_area is not None:
        keep += [g for g in comps[1:] if g.area >= min_component_area]
    keep = [shapely.simplify(g, 0.0) for g in keep]  # drop the collinear lattice vertices (exact)
    if simplify:
        keep = [simplify_within(g, 0.5 * resolution) for g in keep]
    out = keep[0] if len(keep) == 1 else MultiPolygon(keep)
    if not out.is_valid:
        out = _polygonal_part(shapely.make_valid(out))
    return out


def simplify_within(poly: Polygon, tol: float) -> Polygon:
    """Merge pixel staircases while moving the boundary by at most ``tol`` (Hausdorff distance).

    Douglas-Peucker runs over the boundary sampled every ``tol`` (pixel corners and edge midpoints, so a
    staircase can become the straight line through its step midpoints), topology preserving (no ring
    crosses another). Each ring is cut into two open lines whose ends, true corners, stay fixed; GEOS's
    own ring simplification may drop a ring's first vertex beyond the tolerance. If the result is not
    a valid polygon, ``poly`` is returned unchanged."""
    rings = [np.asarray(r.coords) for r in (poly.exterior, *poly.interiors)]
    pieces: list[np.ndarray] = []
    for c in rings:
        dense = np.asarray(shapely.segmentize(LineString(c), tol).coords)
        mid = (dense.shape[0] - 1) // 2
        pieces += [dense[: mid + 1], dense[mid:]]
    simple = shapely.simplify(shapely.MultiLineString(pieces), tol, preserve_topology=True)
    parts = [np.asarray(g.coords) for g in shapely.get_parts(simple)]
    if len(parts) != len(pieces):
        return poly
    new = [np.concatenate((parts[2 * i], parts[2 * i + 1][1:])) for i in range(len(rings))]
    if any(r.shape[0] < 4 for r in new):
        return poly
    out = Polygon(new[0], new[1:])
    if not out.is_valid or out.is_empty:
        return poly
    return shapely.simplify(out, 0.0)


def _crack_ring(pts: np.ndarray, lattice: np.ndarray) -> np.ndarray:
    """Replace each diagonal step of an 8-connected lattice contour by the two axis-aligned steps through
    the foreground lattice cell, so the ring runs along pixel edges only."""
    nxt = np.roll(pts, -1, axis=0)
    d = nxt - pts
    diag = (np.abs(d[:, 0]) == 1) & (np.abs(d[:, 1]) == 1)
    if not diag.any():
        return pts.astype(float)
    a = np.column_stack((pts[:, 0] + d[:, 0], pts[:, 1]))  # step in x first
    b = np.column_stack((pts[:, 0], pts[:, 1] + d[:, 1]))  # step in y first
    use_a = lattice[a[:, 1], a[:, 0]] > 0
    mid = np.where(use_a[:, None], a, b)
    out = np.empty((pts.shape[0] + int(diag.sum()), 2), dtype=float)
    pos = np.arange(pts.shape[0]) + np.concatenate(([0], np.cumsum(diag)[:-1]))
    out[pos] = pts
    out[pos[diag] + 1] = mid[diag]
    return out
