"""Exporters of the hybrid map (:class:`~hybridmap.map_layers.MapLayers`) to standard formats.

- :mod:`.geojson`: RFC 7946 GeoJSON, local metres or WGS84 with a :class:`Datum`;
- :mod:`.svg`: true-scale SVG with one Inkscape layer per role;
- :mod:`.rosmap`: ROS map_server / nav2 map_server PGM + YAML (and a loader with map_server's rules);
- :mod:`.render`: matplotlib PNG (imported lazily: it pulls in matplotlib).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from hybridmap.export.geojson import Datum, to_geojson, write_geojson
from hybridmap.export.rosmap import RosMap, read_ros_map, write_ros_map
from hybridmap.export.svg import to_svg, write_svg

if TYPE_CHECKING:
    from hybridmap.export.render import plot_layers, render_png

__all__ = [
    "Datum",
    "RosMap",
    "plot_layers",
    "read_ros_map",
    "render_png",
    "to_geojson",
    "to_svg",
    "write_geojson",
    "write_ros_map",
    "write_svg",
]


def __getattr__(name: str):
    if name in ("plot_layers", "render_png"):
        from hybridmap.export import render

        return getattr(render, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
