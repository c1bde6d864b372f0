"""Top-down pictures of layouts (matplotlib).

Each object is drawn as its rotated footprint (:func:`pipeline.data.layout.footprint_corners`) in its
class colour, with a short tick from the middle of its front edge pointing the way it faces
(canonical front ``-Y``, turned by the yaw), so rotations are visible. Rugs are drawn first,
floor furniture next, supported objects (lamps, TVs) on top, and hanging lamps last as dashed
outlines, so what is under a ceiling lamp stays visible. The room is the black outline; the
default camera stands at the ``y = 0`` wall (bottom of the picture).

No pyplot and no global backend: figures are :class:`matplotlib.figure.Figure` objects rendered
by the Agg canvas inside :func:`save_layout_sheet`, so importing or calling this module never
changes the caller's matplotlib state.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from ..graph import vocab
from ..errors import InputError
from ..io import atomic_file
from .palette import CLASS_COLOURS
from ..data.layout import Layout, footprint_corners


_HANGING = vocab.HANGING_CLASSES


def _draw_rank(layout: Layout, i: int) -> int:
    """Draw order: rug 0, floor objects 1, raised (supported) objects 2, hanging lamps 3."""
    o = layout.objects[i]
    if o.cls == "rug":
        return 0
    if o.cls in _HANGING:
        return 3
    return 2 if o.box[2] > 0.05 else 1


def plot_layout(layout: Layout, ax=None, title: str | None = None, *, legend: bool = True,
                ticks: bool = True, camera=None):
    """Draw one layout top-down on ``ax`` (a new Figure's axes when None); returns the axes.

    ``camera`` (a :class:`pipeline.render.camera.Camera`): mark its eye and view direction;
    None: label the near wall, where the paper's default camera stands."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon, Rectangle

    if not isinstance(layout, Layout):
        raise InputError(f"plot_layout: expected a Layout, got {type(layout).__name__}")
    if ax is None:
        ax = Figure(figsize=(6, 6)).add_subplot(1, 1, 1)
    X, Y, Z = layout.room_size
    corners = footprint_corners(layout.boxes, layout.angle_bins)  # (O, 4, 2)
    ax.add_patch(Rectangle((0, 0), X, Y, fill=True, facecolor="#f7f4ee", edgecolor="black",
                           linewidth=2.0, zorder=0))
    seen: dict[str, object] = {}
    order = sorted(range(layout.num_objects), key=lambda i: (_draw_rank(layout, i), i))
    for i in order:
        o = layout.objects[i]
        rank = _draw_rank(layout, i)
        colour = CLASS_COLOURS[o.cls]
        if rank == 3:
            patch = Polygon(corners[i], closed=True, fill=False, edgecolor=colour,
                            linestyle="--", linewidth=1.6, zorder=10 + rank)
        else:
            patch = Polygon(corners[i], closed=True, facecolor=colour, edgecolor="black",
                            linewidth=0.6, alpha=0.45 if rank == 0 else 0.85, zorder=10 + rank)
        ax.add_patch(patch)
        seen.setdefault(o.cls, patch)
        if ticks and o.cls not in _HANGING and o.cls != "rug":
            # Front edge = the local -Y edge (corners 0 and 1, see footprint_corners).
            mid = (corners[i][0] + corners[i][1]) / 2
            yaw = o.angle_bin * 2 * math.pi / vocab.NUM_ANGLE_BINS
            front = np.array([math.sin(yaw), -math.cos(yaw)])
            length = min(0.18, 0.25 * float(min(o.size[0], o.size[1])) + 0.05)
            tip = mid + front * length
            ax.plot([mid[0], tip[0]], [mid[1], tip[1]], color="black", linewidth=1.2,
                    zorder=20 + rank, solid_capstyle="butt")
    pad = 0.15
    ax.set_xlim(-pad, X + pad)
    ax.set_ylim(-pad - 0.15, Y + pad)
    ax.set_aspect("equal")
    if camera is None:
        ax.text(X / 2, -0.05, "camera wall (y = 0)", ha="center", va="top", fontsize=7,
                color="#555555")
    else:
        eye = np.asarray(camera.origin, np.float64)[:2]
        view = np.asarray(camera.target, np.float64)[:2] - eye
        view = 0.35 * view / max(float(np.linalg.norm(view)), 1e-9)
        ax.annotate("", xy=eye + view, xytext=eye, zorder=30,
                    arrowprops=dict(arrowstyle="-|>", color="#d62728", linewidth=1.4))
        ax.plot(*eye, marker="o", color="#d62728", markersize=4, zorder=30)
        ax.text(X / 2, -0.05, "the dot and arrow: camera", ha="center", va="top",
                fontsize=7, color="#555555")
    ax.set_xlabel("x (m)", fontsize=8)
    ax.set_ylabel("y (m)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title(title if title is not None else
                 f"{X:.2f} x {Y:.2f} x {Z:.2f} m, {layout.num_objects} objects", fontsize=9)
    if legend and seen:
        names = sorted(seen, key=vocab.CLASS_INDEX.__getitem__)
        ax.legend([seen[n] for n in names], names, fontsize=6, loc="upper left",
                  bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)
    return ax


def save_layout_sheet(layouts: Sequence[Layout], path, titles: Sequence[str] | None = None,
                      ncols: int = 2, dpi: int = 110) -> Path:
    """Write a PNG with one top-down panel per layout; returns the path.

    The file appears atomically (written to a temporary file beside it, then renamed).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    layouts = list(layouts)
    if not layouts:
        raise InputError("save_layout_sheet: no layouts given; pass at least one layout")
    if titles is not None and len(titles) != len(layouts):
        raise InputError(f"save_layout_sheet: {len(titles)} titles for {len(layouts)} layouts; "
                         "give one title per layout")
    if not isinstance(ncols, int) or ncols < 1:
        raise InputError(f"save_layout_sheet: ncols must be a positive integer, got {ncols!r}")
    path = Path(path)
    ncols = min(ncols, len(layouts))
    nrows = math.ceil(len(layouts) / ncols)
    fig = Figure(figsize=(5.6 * ncols, 4.4 * nrows))
    FigureCanvasAgg(fig)
    for k, layout in enumerate(layouts):
        ax = fig.add_subplot(nrows, ncols, k + 1)
        plot_layout(layout, ax, None if titles is None else titles[k])
    fig.tight_layout()
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return path


__all__ = ["CLASS_COLOURS", "plot_layout", "save_layout_sheet"]
