"""A world file for a test's config: a free-space polygon written as the GeoJSON ``hybridmap run`` reads
(``"role": "free"``), and the ``world.path`` value that names it."""

from __future__ import annotations

import json
from pathlib import Path

import shapely


def free_space_world(tmp_path: Path, name: str, free) -> str:
    """Write ``free`` (a shapely polygon, or the exterior ring as a list of points) to
    ``tmp_path / name.geojson``; returns the path quoted for ``--set world.path=...``."""
    geometry = (
        shapely.geometry.mapping(free)
        if hasattr(free, "geom_type")
        else {
            "type": "Polygon",
            "coordinates": [[list(map(float, p)) for p in free]],
        }
    )
    feature = {"type": "Feature", "properties": {"role": "free"}, "geometry": geometry}
    path = tmp_path / f"{name}.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [feature]}))
    return json.dumps(str(path))
