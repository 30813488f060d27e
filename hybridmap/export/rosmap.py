"""ROS ``map_server`` maps (ROS 1 map_server, ROS 2 nav2_map_server): a PGM image plus a YAML file.

Written in ``trinary`` mode: pixel 254 free, 0 occupied, 205 unknown; the first image row is the top of
the map (max y), the YAML ``origin`` is the pose of the LOWER-LEFT pixel. The YAML thresholds are the
fixed ones of ROS 1 ``map_saver`` (0.65 / 0.196) so that the three pixel values always read back as
written: with ``free_thresh: 0.25`` the unknown pixel 205, ``occ = (255-205)/255 = 0.196``, would load
as free (nav2 fixed the same bug in navigation2 PR #5278). The model's own thresholds are applied
before saving.

:func:`read_ros_map` implements map_server's loading rules (modes trinary, scale, raw; ``negate``;
channel averaging; rows flipped so that cell (0, 0) is the lower-left one).
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from hybridmap.occupancy import FREE_THRESH, OCCUPIED_THRESH, OccupancyGrid

FREE_PIXEL, OCCUPIED_PIXEL, UNKNOWN_PIXEL = 254, 0, 205
YAML_OCCUPIED_THRESH, YAML_FREE_THRESH = 0.65, 0.196


def trinary_image(
    grid: OccupancyGrid, occupied_thresh: float = OCCUPIED_THRESH, free_thresh: float = FREE_THRESH
) -> np.ndarray:
    """uint8 map_server image of ``grid``, first row = max y: 254 free, 0 occupied, 205 unknown."""
    tri = grid.trinary(occupied_thresh, free_thresh)
    img = np.full(tri.shape, UNKNOWN_PIXEL, np.uint8)
    img[tri == 0] = FREE_PIXEL
    img[tri == 100] = OCCUPIED_PIXEL
    return np.flipud(img)


def write_pgm(path: str | Path, image: np.ndarray, comment: str = "") -> Path:
    """Write an 8-bit greyscale image as binary PGM (Netpbm P5, maxval 255)."""
    image = np.ascontiguousarray(image, dtype=np.uint8)
    rows, cols = image.shape
    head = "P5\n" + "".join(f"# {line}\n" for line in comment.splitlines()) + f"{cols} {rows}\n255\n"
    path = Path(path)
    path.write_bytes(head.encode("ascii") + image.tobytes())
    return path


def write_ros_map(
    stem_path: str | Path,
    grid: OccupancyGrid,
    occupied_thresh: float = OCCUPIED_THRESH,
    free_thresh: float = FREE_THRESH,
) -> tuple[Path, Path]:
    """Write ``<stem>.pgm`` and ``<stem>.yaml`` for ROS map_server / nav2 map_server (trinary mode).

    Cells with probability > ``occupied_thresh`` are occupied, < ``free_thresh`` free, others unknown.
    Returns (pgm path, yaml path); the YAML ``image`` is the PGM's file name (relative to the YAML).
    """
    stem = Path(stem_path)
    if stem.suffix in (".pgm", ".yaml"):
        stem = stem.with_suffix("")
    pgm, yaml = stem.with_name(stem.name + ".pgm"), stem.with_name(stem.name + ".yaml")
    ox, oy = grid.origin
    write_pgm(
        pgm,
        trinary_image(grid, occupied_thresh, free_thresh),
        comment=f"hybridmap occupancy, resolution {grid.resolution} m, origin {ox} {oy}",
    )
    yaml.write_text(
        f"image: {pgm.name}\n"
        "mode: trinary\n"
        f"resolution: {grid.resolution!r}\n"
        f"origin: [{ox!r}, {oy!r}, 0.0]\n"
        "negate: 0\n"
        f"occupied_thresh: {YAML_OCCUPIED_THRESH}\n"
        f"free_thresh: {YAML_FREE_THRESH}\n",
        encoding="utf-8",
    )
    return pgm, yaml


@dataclass(frozen=True)
class RosMap:
    """A map as map_server publishes it (``nav_msgs/OccupancyGrid``).

    Attributes:
        data: (rows, cols) int8, row 0 at the bottom (lowest y); 100 occupied, 0 free, -1 unknown
            (other values in scale / raw modes).
        resolution: cell side (m).
        origin: (x, y, yaw) of the lower-left pixel.
        image: path of the image that was loaded.
    """

    data: np.ndarray
    resolution: float
    origin: tuple[float, float, float]
    image: Path

    def cell_to_world(self, rc) -> np.ndarray:
        """(..., 2) (row, col) -> (..., 2) world (x, y) of the cell centres (yaw ignored, as nav2 does)."""
        rc = np.asarray(rc, dtype=float)
        return np.stack(
            (
                self.origin[0] + (rc[..., 1] + 0.5) * self.resolution,
                self.origin[1] + (rc[..., 0] + 0.5) * self.resolution,
            ),
            axis=-1,
        )


def _parse_yaml(text: str) -> dict:
    """The flat ``key: value`` YAML of map_server files (scalars and ``[a, b, c]`` lists)."""
    out: dict = {}
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        m = re.match(r"^([A-Za-z_][\w]*)\s*:\s*(.*)$", line)
        if not m:
            continue
        key, value = m.group(1), m.group(2).strip()
        if value.startswith("["):
            out[key] = [float(v) for v in value.strip("[]").split(",") if v.strip()]
        elif value[:1] in "\"'":
            out[key] = ast.literal_eval(value)
        else:
            try:
                out[key] = float(value) if re.search(r"[.eE]", value) else int(value)
            except ValueError:
                out[key] = value
    return out


def read_ros_map(yaml_path: str | Path) -> RosMap:
    """Load a map_server YAML + image with map_server's rules (ROS 1 ``map_server/image_loader``).

    Per pixel: ``avg`` = mean of the colour channels (alpha included in trinary mode or without alpha);
    ``negate`` flips it (``255 - avg``); ``occ = (255 - avg) / 255``; occupied (100) if
    ``occ > occupied_thresh``, free (0) if ``occ < free_thresh``, else unknown (-1) in trinary mode or
    for a fully transparent pixel, else ``1 + 98 (occ - free) / (occupied - free)`` in scale mode; raw
    mode stores ``avg``. Image rows are flipped so that row 0 of ``data`` is the bottom of the map.
    """
    yaml_path = Path(yaml_path)
    meta = _parse_yaml(yaml_path.read_text(encoding="utf-8"))
    for key in ("image", "resolution", "origin", "occupied_thresh", "free_thresh"):
        if key not in meta:
            raise ValueError(f"{yaml_path}: missing key {key!r}")
    mode = str(meta.get("mode", "trinary"))
    if mode not in ("trinary", "scale", "raw"):
        raise ValueError(f"{yaml_path}: unknown mode {mode!r}")
    image = Path(str(meta["image"]))
    image = image if image.is_absolute() else yaml_path.parent / image
    with Image.open(image) as im:
        if im.mode not in ("L", "LA", "RGB", "RGBA"):
            im = im.convert("RGBA" if "A" in im.getbands() or "transparency" in im.info else "RGB")
        px = np.asarray(im, dtype=np.float64)
    px = px[..., None] if px.ndim == 2 else px
    has_alpha = px.shape[2] in (2, 4)
    avg = px.mean(axis=2) if mode == "trinary" or not has_alpha else px[..., :-1].mean(axis=2)
    alpha = px[..., -1] if has_alpha else np.full(avg.shape, 255.0)
    if int(meta.get("negate", 0)):
        avg = 255.0 - avg
    if mode == "raw":
        data = avg.astype(np.int64).astype(np.int8)
    else:
        occ_th, free_th = float(meta["occupied_thresh"]), float(meta["free_thresh"])
        occ = (255.0 - avg) / 255.0
        scaled = np.trunc(1 + 98 * (occ - free_th) / (occ_th - free_th))
        unknown = (mode == "trinary") | (alpha < 1.0)
        data = np.where(unknown, -1.0, scaled)
        data = np.where(occ < free_th, 0, data)
        data = np.where(occ > occ_th, 100, data).astype(np.int8)
    origin = [float(v) for v in meta["origin"]] + [0.0] * 3
    return RosMap(np.flipud(data).copy(), float(meta["resolution"]), tuple(origin[:3]), image)
