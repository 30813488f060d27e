"""GeoJSON (RFC 7946) export of the polygonal layers of the hybrid map.

One FeatureCollection; every feature has ``properties.role``:

- ``safe_region``: Polygon or MultiPolygon (Section 3 safe region; holes are obstacles inside it);
- ``wall``: one LineString per chain of consecutive solid edges (Section 4.1);
- ``frontier``: one LineString per chain of consecutive free edges;
- ``small_obstacle``: Point or LineString, the apex polylines of Section 5.5;
- ``path``: LineString of the path driven (the sensing positions and the tracked poses between them);
- ``view``: Point per sensing position, ``properties.index`` (order), ``properties.yaw_deg`` (map frame,
  counter-clockwise from +x, REP 103) and ``properties.heading_deg``: the same yaw in local output, the
  compass bearing (clockwise from true north) in WGS84 output.

Without a datum the coordinates are local map-frame metres, which RFC 7946 does not allow: the file
says so in the top-level foreign member ``"hybridmap"`` (RFC 7946 section 6.1), and generic GeoJSON
readers will put the map near (0 deg, 0 deg). With a :class:`Datum` the coordinates are WGS84
longitude/latitude (RFC 7946 section 4), computed with an azimuthal equidistant projection centred on
the datum, so distances and azimuths from the datum are exact geodesic ones. Rings are oriented as
RFC 7946 section 3.1.6 asks: exterior counter-clockwise, holes clockwise.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyproj
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from hybridmap.map_layers import MapLayers, chain_edges

LOCAL_DECIMALS = 4
"""Decimals of local coordinates (0.1 mm)."""
WGS84_DECIMALS = 7
"""Decimals of longitude/latitude (about 1 cm)."""


@dataclass(frozen=True)
class Datum:
    """Where the map frame sits on the Earth.

    Attributes:
        lat: WGS84 latitude of the map origin (deg).
        lon: WGS84 longitude of the map origin (deg).
        heading_deg: compass bearing of the map +x axis, degrees clockwise from true north (0: +x
            points north and +y west; 90: +x east and +y north, i.e. map = ENU).
    """

    lat: float
    lon: float
    heading_deg: float = 0.0

    def __post_init__(self) -> None:
        if not (-90 < self.lat < 90 and -180 <= self.lon <= 180 and np.isfinite(self.heading_deg)):
            raise ValueError(f"invalid datum {self}")


class _Projector:
    """Map-frame metres -> output coordinates (local metres, or WGS84 lon/lat through an AEQD projection)."""

    def __init__(self, datum: Datum | None, decimals: int | None) -> None:
        self.datum = datum
        self.decimals = decimals if decimals is not None else (WGS84_DECIMALS if datum else LOCAL_DECIMALS)
        if datum is not None:
            aeqd = pyproj.CRS.from_dict(
                {"proj": "aeqd", "lat_0": datum.lat, "lon_0": datum.lon, "datum": "WGS84", "units": "m"}
            )
            self._to_lonlat = pyproj.Transformer.from_crs(aeqd, "EPSG:4326", always_xy=True)
            self._geod = pyproj.Geod(ellps="WGS84")

    def exact(self, xy: np.ndarray) -> np.ndarray:
        """(n, 2) map points -> (n, 2) output coordinates, unrounded."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        if self.datum is None:
            return xy.copy()
        h = np.deg2rad(self.datum.heading_deg)
        east = xy[:, 0] * np.sin(h) - xy[:, 1] * np.cos(h)
        north = xy[:, 0] * np.cos(h) + xy[:, 1] * np.sin(h)
        lon, lat = self._to_lonlat.transform(east, north)
        return np.column_stack((lon, lat))

    def __call__(self, xy: np.ndarray) -> list:
        return np.round(self.exact(xy), self.decimals).tolist()

    def headings(self, views: np.ndarray) -> np.ndarray:
        """View headings (deg): map yaw CCW from +x (local), or compass bearing from true north (WGS84)."""
        yaw = np.rad2deg(views[:, 2])
        if self.datum is None or len(views) == 0:
            return yaw
        ahead = views[:, :2] + np.column_stack((np.cos(views[:, 2]), np.sin(views[:, 2])))
        a, b = self.exact(views[:, :2]), self.exact(ahead)
        azimuth, _, _ = self._geod.inv(a[:, 0], a[:, 1], b[:, 0], b[:, 1])
        # in [0, 360) at the 3 decimals written: np.mod(-1e-14, 360) is 360.0, as is 359.9996 rounded
        return np.mod(np.round(np.mod(azimuth, 360.0), 3), 360.0)


def _polygon_coords(poly: Polygon, project: _Projector) -> list:
    """RFC 7946 polygon coordinates: projected rings, exterior counter-clockwise, holes clockwise."""
    projected = Polygon(
        project.exact(np.asarray(poly.exterior.coords)),
        [project.exact(np.asarray(r.coords)) for r in poly.interiors],
    )
    projected = orient(projected, 1.0)
    rings = [projected.exterior, *projected.interiors]
    return [np.round(np.asarray(r.coords), project.decimals).tolist() for r in rings]


def _feature(role: str, index: int, geometry: dict, **props) -> dict:
    return {
        "type": "Feature",
        "id": f"{role}/{index}",
        "geometry": geometry,
        "properties": {"role": role, "index": index, **props},
    }


def _line_or_point(pts: np.ndarray, project: _Projector) -> dict:
    if len(pts) == 1:
        return {"type": "Point", "coordinates": project(pts)[0]}
    return {"type": "LineString", "coordinates": project(pts)}


def _edge_features(role: str, edges: np.ndarray, project: _Projector) -> list[dict]:
    feats = []
    for i, chain in enumerate(chain_edges(edges)):
        closed = bool(np.allclose(chain[0], chain[-1]))
        geom = {"type": "LineString", "coordinates": project(chain)}
        feats.append(_feature(role, i, geom, n_edges=len(chain) - 1, closed=closed))
    return feats


def _header(layers: MapLayers, datum: Datum | None) -> dict:
    if datum is None:
        return {
            "coordinates": "local",
            "units": "m",
            "frame": layers.frame,
            "axes": "x right/forward, y up/left (REP 103)",
            "note": "not WGS84; RFC 7946 readers will misplace it",
        }
    return {
        "coordinates": "WGS84 lon/lat",
        "frame": layers.frame,
        "datum": {"lat": datum.lat, "lon": datum.lon, "heading_deg": datum.heading_deg},
        "projection": "azimuthal equidistant centred on the datum, map +x at heading_deg from north",
    }


def to_geojson(layers: MapLayers, datum: Datum | None = None, decimals: int | None = None) -> dict:
    """The map as an RFC 7946 FeatureCollection (a dict ready for ``json.dump``).

    Args:
        layers: the map.
        datum: None for local metres (flagged in the ``"hybridmap"`` foreign member), or the geographic
            placement of the map frame for WGS84 lon/lat output.
        decimals: rounding of coordinates; default 4 (local metres) or 7 (degrees).
    """
    project = _Projector(datum, decimals)
    feats: list[dict] = []
    polys = layers.polygons()
    if polys:
        coords = [_polygon_coords(p, project) for p in polys]
        geom = (
            {"type": "Polygon", "coordinates": coords[0]}
            if len(coords) == 1
            else {"type": "MultiPolygon", "coordinates": coords}
        )
        feats.append(_feature("safe_region", 0, geom, area_m2=float(layers.safe_region.area)))
    feats += _edge_features("wall", layers.walls, project)
    feats += _edge_features("frontier", layers.frontiers, project)
    for i, ob in enumerate(layers.small_obstacles):
        feats.append(_feature("small_obstacle", i, _line_or_point(ob, project), n_points=len(ob)))
    if len(layers.path):
        feats.append(_feature("path", 0, _line_or_point(layers.path, project), n_points=len(layers.path)))
    headings = project.headings(layers.views)
    for i, (view, heading) in enumerate(zip(layers.views, headings, strict=True)):
        geom = {"type": "Point", "coordinates": project(view[None, :2])[0]}
        yaw = round(float(np.rad2deg(view[2])), 3)
        feats.append(_feature("view", i, geom, heading_deg=round(float(heading), 3), yaw_deg=yaw))
    return {"type": "FeatureCollection", "hybridmap": _header(layers, datum), "features": feats}


def write_geojson(
    path: str | Path, layers: MapLayers, datum: Datum | None = None, decimals: int | None = None
) -> Path:
    """Write :func:`to_geojson` to ``path`` (UTF-8 JSON, RFC 7946); returns the path."""
    path = Path(path)
    path.write_text(json.dumps(to_geojson(layers, datum, decimals), separators=(",", ":")), encoding="utf-8")
    return path
