"""SVG 1.1 export of the hybrid map at true scale, one Inkscape layer per role.

- Scale: ``scale_cm_per_m`` centimetres of paper per metre of map (default 1 cm per m, i.e. 1:100).
  The ``viewBox`` is in metres and ``width``/``height`` in cm, so 1 user unit = 1 m of the map.
- Axes: map frame x right, y up (REP 103). SVG's y points down, so the COORDINATES are flipped,
  ``y' = ymax - y``, and ``x' = x``; no ``transform`` attribute is used anywhere. The viewBox is
  ``xmin 0 width height`` with the map bounds (all layers, occupancy grid included) grown by ``margin``,
  and below them a key band holding the legend and the scale bar, so neither hides part of the map.
- Layers (``<g inkscape:groupmode="layer">``), bottom to top: ``occupancy`` (optional embedded
  greyscale PNG, white free, black occupied), ``safe_region`` (one ``<path fill-rule="evenodd">`` per
  polygon, holes included), ``walls`` (solid edges, Section 4.1), ``frontiers`` (free edges, dashed),
  ``small_obstacles`` (apex polylines in square boxes, Section 5.5 / Figure 11), ``path``, ``views``
  (numbered sensing positions with a heading tick), ``scale_bar``, ``legend``.
- Symbol sizes are fixed lengths on paper (e.g. walls 0.5 mm, text 3 mm at any scale), shrunk for maps
  too small to hold them.
"""

from __future__ import annotations

import base64
import io
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from PIL import Image

from hybridmap.map_layers import MapLayers, chain_edges, views_by_spot
from hybridmap.occupancy import OccupancyGrid

SVG_NS = "http://www.w3.org/2000/svg"
INKSCAPE_NS = "http://www.inkscape.org/namespaces/inkscape"
XLINK_NS = "http://www.w3.org/1999/xlink"

STYLE = {
    "safe_region": {"fill": "#cfe3f7", "stroke": "none"},
    "walls": {"stroke": "#000000"},
    "frontiers": {"stroke": "#d62728"},
    "small_obstacles": {"stroke": "#7b3294"},
    "path": {"stroke": "#1f77b4"},
    "views": {"stroke": "#ff7f0e"},
}
LABELS = {
    "occupancy": "Occupancy grid",
    "safe_region": "Safe region",
    "walls": "Walls (solid edges)",
    "frontiers": "Frontiers (free edges)",
    "small_obstacles": "Small obstacles",
    "path": "Path driven",
    "views": "Sensing positions",
    "scale_bar": "Scale bar",
    "legend": "Legend",
}


def _num(v: float) -> str:
    s = f"{v:.4f}".rstrip("0").rstrip(".")
    return "0" if s in ("", "-0") else s


class _Canvas:
    """Map-frame metres -> SVG user units (metres, y flipped) and paper-size helpers."""

    def __init__(self, layers: MapLayers, scale_cm_per_m: float, margin: float) -> None:
        x0, y0, x1, y1 = layers.bounds()
        self.xmin, self.ymin = x0 - margin, y0 - margin
        self.xmax, self.ymax = x1 + margin, y1 + margin
        if not (self.xmax > self.xmin and self.ymax > self.ymin):
            raise ValueError("the map has no extent: nothing to draw")
        self.width, self.height = self.xmax - self.xmin, self.ymax - self.ymin
        self.scale_cm_per_m = scale_cm_per_m
        self.fit = min(1.0, 0.04 * min(self.width, self.height) / self.paper(3.0))
        self.key = 0.0  # height of the key band below the map (legend, scale bar), set by _key_layout

    @property
    def total_height(self) -> float:
        """The viewBox's height: the map and the key band below it."""
        return self.height + self.key

    def paper(self, mm: float) -> float:
        """Map metres that print as ``mm`` millimetres."""
        return mm / (10.0 * self.scale_cm_per_m)

    def size(self, mm: float) -> float:
        """A symbol size: ``mm`` on paper, shrunk on maps too small for it."""
        return self.paper(mm) * self.fit

    def xy(self, pts: np.ndarray) -> np.ndarray:
        pts = np.asarray(pts, dtype=float).reshape(-1, 2)
        return np.column_stack((pts[:, 0], self.ymax - pts[:, 1]))

    def d(self, pts: np.ndarray, close: bool = False) -> str:
        q = self.xy(pts)
        cmds = [f"M{_num(q[0, 0])},{_num(q[0, 1])}"] + [f"L{_num(x)},{_num(y)}" for x, y in q[1:]]
        return " ".join(cmds) + (" Z" if close else "")


def _el(parent: ET.Element, tag: str, **attrs) -> ET.Element:
    attrs = {k.replace("_", "-"): str(v) for k, v in attrs.items()}  # stroke_width -> stroke-width
    return ET.SubElement(parent, f"{{{SVG_NS}}}{tag}", attrs)


def _layer(root: ET.Element, name: str) -> ET.Element:
    g = ET.SubElement(root, f"{{{SVG_NS}}}g", {"id": name})
    g.set(f"{{{INKSCAPE_NS}}}groupmode", "layer")
    g.set(f"{{{INKSCAPE_NS}}}label", LABELS[name])
    return g


def _png_data_uri(grid: OccupancyGrid) -> str:
    grey = np.round(255.0 * (1.0 - grid.probabilities())).astype(np.uint8)
    buf = io.BytesIO()
    Image.fromarray(np.flipud(grey), mode="L").save(buf, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _draw_occupancy(root: ET.Element, cv: _Canvas, grid: OccupancyGrid) -> None:
    g = _layer(root, "occupancy")
    x0, _, x1, y1 = grid.extent
    img = _el(
        g,
        "image",
        x=_num(x0),
        y=_num(cv.ymax - y1),
        width=_num(x1 - x0),
        height=_num(y1 - grid.extent[1]),
        preserveAspectRatio="none",
        style="image-rendering:pixelated;image-rendering:crisp-edges",
        opacity="0.8",
    )
    img.set(f"{{{XLINK_NS}}}href", _png_data_uri(grid))


def _draw_safe_region(root: ET.Element, cv: _Canvas, layers: MapLayers) -> None:
    g = _layer(root, "safe_region")
    for i, poly in enumerate(layers.polygons()):
        rings = [poly.exterior, *poly.interiors]
        d = " ".join(cv.d(np.asarray(r.coords)[:-1], close=True) for r in rings)
        _el(g, "path", id=f"safe_region_{i}", d=d, fill_rule="evenodd", **STYLE["safe_region"])


def _draw_edges(
    root: ET.Element, cv: _Canvas, name: str, edges: np.ndarray, width_mm: float, dash: str | None = None
) -> None:
    g = _layer(root, name)
    extra = {"stroke_dasharray": dash} if dash else {}
    for i, chain in enumerate(chain_edges(edges)):
        _el(
            g,
            "path",
            id=f"{name}_{i}",
            d=cv.d(chain),
            fill="none",
            stroke_width=_num(cv.size(width_mm)),
            stroke_linecap="round",
            stroke_linejoin="round",
            **STYLE[name],
            **extra,
        )


def _box(parent: ET.Element, cv: _Canvas, pts: np.ndarray, pad: float, **style) -> None:
    q = cv.xy(pts)
    lo, hi = q.min(axis=0) - pad, q.max(axis=0) + pad
    _el(
        parent,
        "rect",
        x=_num(lo[0]),
        y=_num(lo[1]),
        width=_num(hi[0] - lo[0]),
        height=_num(hi[1] - lo[1]),
        fill="none",
        **style,
    )


def _draw_small_obstacles(root: ET.Element, cv: _Canvas, layers: MapLayers) -> None:
    g = _layer(root, "small_obstacles")
    w = _num(cv.size(0.3))
    for i, ob in enumerate(layers.small_obstacles):
        if len(ob) == 1:
            ((x, y),) = cv.xy(ob)
            _el(
                g,
                "circle",
                id=f"small_obstacles_{i}",
                cx=_num(x),
                cy=_num(y),
                r=_num(cv.size(0.5)),
                fill=STYLE["small_obstacles"]["stroke"],
                stroke="none",
            )
        else:
            _el(
                g,
                "path",
                id=f"small_obstacles_{i}",
                d=cv.d(ob),
                fill="none",
                stroke_width=w,
                **STYLE["small_obstacles"],
            )
        _box(g, cv, ob, cv.size(1.5), stroke_width=w, **STYLE["small_obstacles"])


def _draw_path(root: ET.Element, cv: _Canvas, layers: MapLayers) -> None:
    g = _layer(root, "path")
    if len(layers.path) >= 2:
        _el(
            g,
            "path",
            id="path_0",
            d=cv.d(layers.path),
            fill="none",
            stroke_width=_num(cv.size(0.35)),
            stroke_linejoin="round",
            **STYLE["path"],
        )


def _draw_views(root: ET.Element, cv: _Canvas, layers: MapLayers) -> None:
    g = _layer(root, "views")
    r, colour = cv.size(1.2), STYLE["views"]["stroke"]
    # one label per spot, on its first view: "3,4" for the views taken there
    labels = {g[0]: ",".join(map(str, g)) for g in views_by_spot(layers.views[:, :2], r)}
    for i, (x, y, th) in enumerate(layers.views):
        (sx, sy), (hx, hy) = cv.xy([[x, y], [x + 2.2 * r * np.cos(th), y + 2.2 * r * np.sin(th)]])
        v = _el(g, "g", id=f"view_{i}")
        _el(
            v,
            "circle",
            cx=_num(sx),
            cy=_num(sy),
            r=_num(r),
            fill="#ffffff",
            stroke=colour,
            stroke_width=_num(cv.size(0.3)),
        )
        _el(
            v,
            "line",
            x1=_num(sx),
            y1=_num(sy),
            x2=_num(hx),
            y2=_num(hy),
            stroke=colour,
            stroke_width=_num(cv.size(0.3)),
        )
        if i not in labels:
            continue
        t = _el(
            v,
            "text",
            x=_num(sx + 1.2 * r),
            y=_num(sy - 1.2 * r),
            font_size=_num(cv.size(2.5)),
            font_family="sans-serif",
            fill=colour,
        )
        t.text = labels[i]


def _nice_length(span: float) -> float:
    """A round length (1, 2 or 5 x 10^k m) close to a fifth of ``span``."""
    target = max(span / 5.0, 1e-3)
    k = 10.0 ** np.floor(np.log10(target))
    return float(max(m * k for m in (1, 2, 5) if m * k <= target))


def _draw_scale_bar(root: ET.Element, cv: _Canvas, length: float) -> None:
    """The scale bar at the right of the key band, below the map."""
    g = _layer(root, "scale_bar")
    pad = cv.size(2)
    x0, y = cv.xmax - pad - length, cv.total_height - pad
    w = cv.size(0.6)
    _el(
        g,
        "path",
        d=f"M{_num(x0)},{_num(y - w * 3)} V{_num(y)} H{_num(x0 + length)} V{_num(y - w * 3)}",
        fill="none",
        stroke="#000000",
        stroke_width=_num(w),
    )
    t = _el(
        g,
        "text",
        x=_num(x0 + length / 2),
        y=_num(y - w * 4),
        font_size=_num(cv.size(3)),
        font_family="sans-serif",
        text_anchor="middle",
    )
    t.text = f"{length:g} m"


def _legend_entries(layers: MapLayers) -> list[str]:
    """The layers the map has, in drawing order (an empty layer gets no legend entry)."""
    present = {
        "occupancy": layers.occupancy is not None,
        "safe_region": not layers.safe_region.is_empty,
        "walls": len(layers.walls) > 0,
        "frontiers": len(layers.frontiers) > 0,
        "small_obstacles": len(layers.small_obstacles) > 0,
        "path": len(layers.path) >= 2,
        "views": len(layers.views) > 0,
    }
    return [name for name, has in present.items() if has]


def _key_layout(cv: _Canvas, entries: list[str]) -> tuple[list[tuple[str, float, float]], float]:
    """Positions ``(name, x, y)`` of the legend entries in rows across the key band (left of the scale
    bar), and the scale bar's length; sets ``cv.key``, the band's height. Entry widths are estimated
    from their labels (0.6 em per character)."""
    fs, pad = cv.size(3), cv.size(2)
    length = _nice_length(cv.width)
    right = cv.xmax - 2 * pad - length  # the legend's rows end left of the scale bar
    placed, x, row = [], cv.xmin + pad, 0
    for name in entries:
        w = fs * (2.6 + 0.6 * len(LABELS[name])) + pad
        if placed and x + w > right:
            x, row = cv.xmin + pad, row + 1
        placed.append((name, x, row))
        x += w
    rows = row + 1 if placed else 0
    cv.key = max(2 * pad + 1.5 * fs * rows, 2 * pad + fs * 2.5)
    y0 = cv.height + pad
    return [(name, x, y0 + 1.5 * fs * r + 0.75 * fs) for name, x, r in placed], length


def _draw_legend(root: ET.Element, cv: _Canvas, placed: list[tuple[str, float, float]]) -> None:
    g = _layer(root, "legend")
    fs = cv.size(3)
    for name, sx, y in placed:
        if name in ("occupancy", "safe_region"):
            fill = "#888888" if name == "occupancy" else STYLE["safe_region"]["fill"]
            _el(
                g,
                "rect",
                x=_num(sx),
                y=_num(y - 0.4 * fs),
                width=_num(2 * fs),
                height=_num(0.8 * fs),
                fill=fill,
                stroke="none",
            )
        else:
            extra = {"stroke_dasharray": _num(fs * 0.5)} if name == "frontiers" else {}
            _el(
                g,
                "line",
                x1=_num(sx),
                y1=_num(y),
                x2=_num(sx + 2 * fs),
                y2=_num(y),
                stroke_width=_num(fs / 4),
                **STYLE[name],
                **extra,
            )
        t = _el(
            g,
            "text",
            x=_num(sx + 2.6 * fs),
            y=_num(y + 0.35 * fs),
            font_size=_num(fs),
            font_family="sans-serif",
        )
        t.text = LABELS[name]


def to_svg(
    layers: MapLayers, scale_cm_per_m: float = 1.0, margin: float = 0.0, include_occupancy: bool = True
) -> ET.ElementTree:
    """The map as an SVG element tree (see the module docstring for scale, axes and layers)."""
    if not scale_cm_per_m > 0:
        raise ValueError(f"scale_cm_per_m must be > 0, got {scale_cm_per_m}")
    ET.register_namespace("", SVG_NS)
    ET.register_namespace("inkscape", INKSCAPE_NS)
    ET.register_namespace("xlink", XLINK_NS)
    cv = _Canvas(layers, scale_cm_per_m, margin)
    placed, bar = _key_layout(cv, _legend_entries(layers))
    root = ET.Element(
        f"{{{SVG_NS}}}svg",
        {
            "version": "1.1",
            "width": f"{_num(cv.width * scale_cm_per_m)}cm",
            "height": f"{_num(cv.total_height * scale_cm_per_m)}cm",
            "viewBox": f"{_num(cv.xmin)} 0 {_num(cv.width)} {_num(cv.total_height)}",
        },
    )
    _el(root, "title").text = f"hybridmap, frame {layers.frame!r}"
    _el(root, "desc").text = (
        f"Scale 1:{100 / scale_cm_per_m:g} ({scale_cm_per_m:g} cm per m); user units are metres; "
        f"y flipped in the coordinates: y_svg = {cv.ymax:g} - y_map, x_svg = x_map; the legend and "
        f"scale bar lie below the map, y_svg > {_num(cv.height)}."
    )
    if include_occupancy and layers.occupancy is not None:
        _draw_occupancy(root, cv, layers.occupancy)
    _draw_safe_region(root, cv, layers)
    _draw_edges(root, cv, "walls", layers.walls, 0.5)
    _draw_edges(
        root, cv, "frontiers", layers.frontiers, 0.35, dash=f"{_num(cv.size(1.5))},{_num(cv.size(1))}"
    )
    _draw_small_obstacles(root, cv, layers)
    _draw_path(root, cv, layers)
    _draw_views(root, cv, layers)
    _draw_scale_bar(root, cv, bar)
    _draw_legend(root, cv, placed)
    return ET.ElementTree(root)


def write_svg(
    path: str | Path,
    layers: MapLayers,
    scale_cm_per_m: float = 1.0,
    margin: float = 0.0,
    include_occupancy: bool = True,
) -> Path:
    """Write the map as a true-scale SVG (``scale_cm_per_m`` cm per metre; 1:100 by default)."""
    path = Path(path)
    tree = to_svg(layers, scale_cm_per_m, margin, include_occupancy)
    ET.indent(tree)
    tree.write(path, encoding="utf-8", xml_declaration=True)
    return path
