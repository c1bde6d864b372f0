"""Picture of the walkable rate (pipeline.eval.peer_metrics) on a hand-made bedroom:

    python -m bench.walkable_picture [OUT.png]     # default docs/img/walkable_rate.png

Left: objects (rug and ceiling lamp do not block); middle: free floor (grey) and what is left
after eroding by the agent radius (green); right: the largest connected region (blue) and the
other regions (orange), with the rate in the title.
"""
from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import ndimage  # noqa: E402

from pipeline.data.layout import Layout, LayoutObject, footprint_corners  # noqa: E402
from pipeline.eval import peer_metrics as pm  # noqa: E402
from pipeline.io import atomic_file  # noqa: E402

ROOM = Layout((4.0, 3.5, 2.8), (
    LayoutObject("double_bed", (1.2, 1.5, 0.0, 2.8, 3.5, 0.55), 0),
    LayoutObject("nightstand", (0.65, 3.0, 0.0, 1.15, 3.45, 0.55), 0),
    LayoutObject("nightstand", (2.85, 3.0, 0.0, 3.35, 3.45, 0.55), 0),
    LayoutObject("wardrobe", (3.1, 0.4, 0.0, 4.3, 1.0, 2.2), 6),
    LayoutObject("desk", (0.05, 0.3, 0.0, 1.25, 0.9, 0.75), 18),
    LayoutObject("chair", (0.7, 0.4, 0.0, 1.2, 0.9, 0.9), 6),
    LayoutObject("rug", (1.0, 0.6, 0.0, 3.0, 2.2, 0.01), 0),
    LayoutObject("ceiling_lamp", (1.8, 1.5, 2.5, 2.2, 1.9, 2.7), 0),
))
# The same room with a cabinet between the bed and the west wall: the corner by the left
# nightstand is cut off.
BLOCKED = Layout(ROOM.room_size, ROOM.objects + (
    LayoutObject("cabinet", (0.0, 1.6, 0.0, 1.2, 2.0, 0.9), 0),))


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = argv[0] if argv else "docs/img/walkable_rate.png"
    fig, rows = plt.subplots(2, 3, figsize=(10, 6.6))
    rates = [_row(axes, lay) for axes, lay in zip(rows, (ROOM, BLOCKED))]
    fig.suptitle(f"walkable rate, {pm.GRID_M} m grid, agent radius {pm.AGENT_RADIUS_M} m "
                 "(+Y up)", fontsize=10)
    fig.tight_layout()
    with atomic_file(out) as tmp:
        fig.savefig(tmp, dpi=72)
    print(f"{out}: rates {[round(r, 3) for r in rates]}")
    return 0


def _row(axes, lay) -> float:
    free = pm.free_floor(lay.boxes, lay.angle_bins, lay.classes, lay.room_size)
    rate, eroded, largest = pm.walkable_rate(free)
    X, Y, _ = lay.room_size
    ext = (0, X, 0, Y)
    for ax in axes:
        ax.set_xlim(0, X), ax.set_ylim(0, Y), ax.set_aspect("equal")
        ax.set_xticks([]), ax.set_yticks([])
    for c, corners in zip(lay.classes, footprint_corners(lay.boxes, lay.angle_bins)):
        style = dict(fill=False, ls="--") if c in pm.WALK_OVER_CLASSES or c == "ceiling_lamp" \
            else dict(fill=True, alpha=0.5)
        axes[0].add_patch(plt.Polygon(corners, **style))
        axes[0].text(*corners.mean(0), c.replace("_", " "), ha="center", va="center", fontsize=7)
    axes[0].set_title("objects (dashed: do not block)", fontsize=9)
    img = np.zeros(free.shape + (3,)) + 0.15
    img[free] = 0.75
    img[eroded] = (0.4, 0.8, 0.4)
    axes[1].imshow(img, origin="lower", extent=ext, interpolation="nearest")
    axes[1].set_title(f"free floor (grey), eroded by {pm.AGENT_RADIUS_M} m (green)", fontsize=9)
    labels, _ = ndimage.label(eroded)
    img = np.zeros(free.shape + (3,)) + 0.15
    img[free] = 0.75
    img[eroded & ~largest] = (0.95, 0.6, 0.2)
    img[largest] = (0.3, 0.5, 0.9)
    axes[2].imshow(img, origin="lower", extent=ext, interpolation="nearest")
    axes[2].set_title(f"largest of {int(labels.max())} regions (blue): rate {rate:.2f}",
                      fontsize=9)
    return rate


if __name__ == "__main__":
    sys.exit(main())
