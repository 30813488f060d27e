"""Generate the hand-made GeoJSON worlds of this folder (local metres, y up).

    .venv/bin/python drivers/worlds/make_worlds.py          # (re)write the files
    .venv/bin/python drivers/worlds/make_worlds.py --check  # exit 1 if a file differs from what it makes

Free space is a union of axis-aligned boxes (rooms, corridors, door openings; walls are the gaps between
them). Small obstacles are ``"role": "obstacle"`` polygons, glass is a ``"role": "glass"`` LineString.
Geometries are normalised (``shapely.normalize``) and rounded to the micrometre so the output is the same
on every run.

* ``office_small_obstacles``: a 12 x 10 m office, three rooms joined by doors, with the small obstacles of
  Section 5.5 of the paper: the four legs of a chair, a camera tripod and a narrow bar.
* ``glass_door``: two rooms joined by a doorway closed by glass (invisible to the laser, blocks the robot,
  as in Figure 17), plus a corridor with open doors so the world stays connected.
* ``loop_lab``: a 25 x 15 m lab whose corridors (1.85 m wide) form a loop around a block of four rooms,
  with rooms and a lounge opening on the corridors near the corners (the tour of Figure 18). Doors along
  the long corridors are closed, so their middle 11 m are two parallel featureless walls: there line
  matching corrects only the cross-corridor error and the along-corridor drift grows (Section 7.2).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import shapely
from shapely.geometry import Polygon, box, mapping
from shapely.geometry.base import BaseGeometry

HERE = Path(__file__).resolve().parent


def ngon(cx: float, cy: float, radius: float, n: int = 16) -> Polygon:
    """Regular n-gon (a round leg)."""
    return Polygon(
        [
            (cx + radius * math.cos(2 * math.pi * k / n), cy + radius * math.sin(2 * math.pi * k / n))
            for k in range(n)
        ]
    )


def bar(cx: float, cy: float, length: float, width: float, angle_deg: float) -> Polygon:
    """A thin rectangle centred at (cx, cy), rotated by angle_deg."""
    a = math.radians(angle_deg)
    c, s = math.cos(a), math.sin(a)
    hl, hw = length / 2, width / 2
    half = [(-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw)]
    return Polygon([(cx + c * x - s * y, cy + s * x + c * y) for x, y in half])


def _round(obj):
    if isinstance(obj, float):
        v = round(obj, 6)
        return 0.0 if v == 0 else v
    if isinstance(obj, list | tuple):
        return [_round(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _round(v) for k, v in obj.items()}
    return obj


def feature(geom: BaseGeometry, role: str, name: str) -> dict:
    return {
        "type": "Feature",
        "properties": {"role": role, "name": name},
        "geometry": _round(mapping(shapely.normalize(geom))),
    }


def collection(name: str, description: str, features: list[dict]) -> str:
    head = {
        "type": "FeatureCollection",
        "properties": {
            "name": name,
            "description": description,
            "units": "m",
            "generator": "drivers/worlds/make_worlds.py",
        },
    }
    lines = [json.dumps(f, separators=(", ", ": ")) for f in features]
    text = json.dumps(head)[:-1] + ', "features": [\n' + ",\n".join(lines) + "\n]}\n"
    json.loads(text)  # well-formed
    return text


# ----------------------------------------------------------------------------------------------------


def office_small_obstacles() -> str:
    rooms = [box(0, 0, 5.95, 5.95), box(6.05, 0, 12, 5.95), box(0, 6.05, 12, 10)]
    doors = [box(5.95, 2.0, 6.05, 2.9), box(2.0, 5.95, 2.9, 6.05), box(9.0, 5.95, 9.9, 6.05)]
    free = shapely.union_all(rooms + doors)
    feats = [feature(free, "free", "office: two rooms and a hall, 0.1 m walls, 0.9 m doors")]
    # chair: four round legs 3.5 cm across, 40 cm apart, centred at (3, 3)
    for i, (dx, dy) in enumerate([(-0.2, -0.2), (0.2, -0.2), (0.2, 0.2), (-0.2, 0.2)]):
        feats.append(feature(ngon(3.0 + dx, 3.0 + dy, 0.0175), "obstacle", f"chair leg {i + 1}"))
    # camera tripod: three legs 2.5 cm across, 0.3 m from its centre (9, 3)
    for i, deg in enumerate((90, 210, 330)):
        a = math.radians(deg)
        feats.append(
            feature(
                ngon(9.0 + 0.3 * math.cos(a), 3.0 + 0.3 * math.sin(a), 0.0125),
                "obstacle",
                f"tripod leg {i + 1}",
            )
        )
    # narrow wooden bar, 1.2 m x 4 cm, in the hall
    feats.append(feature(bar(6.0, 8.0, 1.2, 0.04, 20.0), "obstacle", "narrow bar"))
    return collection(
        "office_small_obstacles",
        "12 x 10 m office with chair legs, a tripod and a narrow bar (Section 5.5)",
        feats,
    )


def glass_door() -> str:
    rooms = [box(0, 0, 5, 4), box(5.1, 0, 10, 4), box(0, 4.1, 10, 5.6)]
    doors = [
        box(5, 1.5, 5.1, 2.5),  # the glass doorway between the two rooms
        box(1.5, 4, 2.4, 4.1),
        box(7.5, 4, 8.4, 4.1),
    ]  # open doors onto the corridor
    free = shapely.union_all(rooms + doors)
    feats = [
        feature(free, "free", "two rooms and a corridor"),
        {
            "type": "Feature",
            "properties": {"role": "glass", "name": "glass door"},
            "geometry": {"type": "LineString", "coordinates": [[5.05, 1.5], [5.05, 2.5]]},
        },
    ]
    return collection(
        "glass_door",
        "two rooms joined by a glass door (invisible to the laser, Figure 17) "
        "and by a corridor with open doors",
        feats,
    )


def loop_lab() -> str:
    corridor = shapely.difference(box(3, 3, 22, 12), box(4.85, 4.85, 20.15, 10.15))  # 1.85 m wide loop
    block = [
        box(5, 5, 8.675, 10),
        box(8.825, 5, 12.425, 10),
        box(12.575, 5, 16.175, 10),
        box(16.325, 5, 20, 10),
    ]
    # the block's rooms open on the short corridors and on one another only (their doors on the long
    # corridors are closed, flush with the wall, so the laser sees a straight wall)
    block_doors = [
        box(4.85, 7.05, 5, 7.95),
        box(8.675, 7.05, 8.825, 7.95),
        box(12.425, 7.05, 12.575, 7.95),
        box(16.175, 7.05, 16.325, 7.95),
        box(20, 7.05, 20.15, 7.95),
    ]
    outer = [
        box(0, 3, 2.85, 12),  # west room
        box(22.15, 0, 25, 15),  # east lounge
        box(3, 0, 9.925, 2.85),
        box(10.075, 0, 22, 2.85),  # south rooms
        box(3, 12.15, 11.925, 15),
        box(12.075, 12.15, 22, 15),
    ]  # north rooms
    # open doors near the corners; the middle 11 m of each long corridor is featureless
    outer_doors = [
        box(2.85, 7.0, 3, 7.9),
        box(22, 6.5, 22.15, 8.5),
        box(4.0, 2.85, 4.9, 3),
        box(20.0, 2.85, 20.9, 3),
        box(4.0, 12, 4.9, 12.15),
        box(20.0, 12, 20.9, 12.15),
    ]
    free = shapely.union_all([corridor, *block, *block_doors, *outer, *outer_doors])
    feats = [feature(free, "free", "corridor loop around a block of rooms, 0.15 m walls")]
    return collection(
        "loop_lab",
        "25 x 15 m lab: 1.85 m corridors loop around a block of four rooms (the tour of Figure 18); "
        "the long corridors are featureless in their middle",
        feats,
    )


WORLDS = {
    "office_small_obstacles.geojson": office_small_obstacles,
    "glass_door.geojson": glass_door,
    "loop_lab.geojson": loop_lab,
}


def main(argv: list[str]) -> int:
    check = "--check" in argv
    stale = []
    for fname, make in WORLDS.items():
        text = make()
        path = HERE / fname
        if check:
            if not path.is_file() or path.read_text(encoding="utf-8") != text:
                stale.append(fname)
        else:
            path.write_text(text, encoding="utf-8")
            print(f"wrote {path}")
    if stale:
        print("out of date: " + ", ".join(stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
