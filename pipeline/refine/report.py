"""What a refinement run reports: layout and image metrics before and after (metrics.json),
and the PNG sheet comparing target, initial and refined renders and layouts."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..data.layout import Layout
from ..graph import vocab
from ..graph.scene_graph import SceneGraph
from .loop import RefineResult
from .losses import image_metrics


# --------------------------------------------------------------------------------- metrics
def layout_metrics(layout: Layout, graph: SceneGraph, ground_truth: Layout | None,
                   size_ranges: dict | None = None) -> dict:
    """Scene-graph accuracy (with and without room edges), the share of objects in an
    interpenetrating pair (PhyScene's Col_obj; pairs the graph stacks and rugs exempt), 3D
    IoU against ground truth and, given the generator's ``size_ranges`` (its checkpoint's
    ``meta["size_ranges"]``), the share of objects whose width, depth and height lie in their
    class's range (None without)."""
    from ..eval.metrics import (graph_overlap_exempt, mean_iou_3d, objects_in_collision,
                                scene_graph_accuracy, sizes_plausible)

    acc = scene_graph_accuracy(layout, graph)
    colliding = objects_in_collision(layout.boxes, layout.angle_bins,
                                     exempt=graph_overlap_exempt(graph))
    out = {
        "scene_graph_accuracy": _num(acc.accuracy),
        "scene_graph_accuracy_with_room": _num(acc.accuracy_with_room),
        "objects_in_collision": _num(float(np.mean(colliding)) if len(colliding) else 0.0),
        "iou_3d": None,
        "sizes_plausible": None,
    }
    if size_ranges:
        out["sizes_plausible"] = _num(float(np.mean(sizes_plausible(
            list(layout.classes), layout.boxes, size_ranges))))
    if ground_truth is not None and ground_truth.classes == layout.classes:
        out["iou_3d"] = _num(mean_iou_3d(layout, ground_truth))
    return out


def _num(x: float):
    return None if x is None or not math.isfinite(x) else round(float(x), 6)


def _improvement(before, after, higher_is_better: bool):
    if before is None or after is None or before == 0:
        return None
    change = (after - before) / abs(before)
    return round(100 * (change if higher_is_better else -change), 3)


def run_metrics(result: RefineResult, graph, tdepth, tlabels, ground_truth,
                size_ranges: dict | None = None) -> dict:
    before = {**{k: _num(v) for k, v in image_metrics(result.initial_views, tdepth, tlabels).items()},
              **layout_metrics(result.initial, graph, ground_truth, size_ranges)}
    after = {**{k: _num(v) for k, v in image_metrics(result.refined_views, tdepth, tlabels).items()},
             **layout_metrics(result.refined, graph, ground_truth, size_ranges)}
    higher = {"iou_3d", "scene_graph_accuracy", "scene_graph_accuracy_with_room", "pixel_accuracy",
              "sizes_plausible"}
    extra = {}
    if result.unrepaired is not None:  # --repair-relations: the layout before the repair too
        extra["after_unrepaired_layout"] = layout_metrics(result.unrepaired, graph, ground_truth,
                                                          size_ranges)
    return {
        "before": before,
        "after": after,
        **extra,
        "improvement_percent": {k: _improvement(before[k], after[k], k in higher) for k in before},
        "loss": {"initial": _num(float(result.losses[result.best_attempt, 0])),
                 "final": _num(float(result.attempts[result.best_attempt].best_loss)),
                 "final_step": result.attempts[result.best_attempt].best_step,
                 "last_step": _num(float(result.losses[result.best_attempt, -1])),
                 "per_attempt_final": [_num(float(a.best_loss)) for a in result.attempts]},
        "best_attempt": result.best_attempt,
        "seconds_per_step": _num(result.seconds_per_step),
        "seconds_by_part": {k: _num(v) for k, v in result.seconds_by_part.items()},
        "seconds_refine": _num(result.seconds_total),
    }


# ---------------------------------------------------------------------------------- sheet
def _label_image(labels: np.ndarray) -> np.ndarray:
    """(H, W) class indices -> (H, W, 3) colours (the top-down plots' class colours); 0 (room
    shell) is dark grey."""
    from matplotlib.colors import to_rgb

    from ..render.palette import CLASS_COLOURS

    colours = np.array([(0.25, 0.25, 0.25)] +
                       [to_rgb(CLASS_COLOURS[c]) for c in vocab.OBJECT_CLASSES[1:]])
    return colours[np.clip(labels, 0, len(colours) - 1)]


def _topdown(ax, layout: Layout | None, title: str, camera=None) -> None:
    from ..render.plot import plot_layout

    if layout is None:
        ax.set_title(title, fontsize=9)
        ax.text(0.5, 0.5, "no ground truth\nin the target", ha="center", va="center",
                transform=ax.transAxes, fontsize=8)
        ax.set_axis_off()
        return
    plot_layout(layout, ax, title, legend=False, camera=camera)
    ax.title.set_fontsize(9)


def write_sheet(path: Path, tdepth, tlabels, result: RefineResult, metrics: dict,
                ground_truth: Layout | None, camera=None) -> None:
    """PNG: rows semantics | depth | top-down; columns target | initial | refined. ``camera``
    (the target's) is marked in the top-down plans."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    init, ref = result.initial_views, result.refined_views
    depths = [np.asarray(tdepth), init.depth.numpy(), ref.depth.numpy()]
    labels = [np.asarray(tlabels), np.asarray(init.labels), np.asarray(ref.labels)]
    vmax = float(max(np.percentile(d, 99.5) for d in depths))
    fig = Figure(figsize=(9.5, 9.8), dpi=110)
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 3)
    b, a = metrics["before"], metrics["after"]
    start = {"prior": "prior sample", "fit": "fitted start", "posterior": "posterior sample"}.get(
        getattr(result.settings, "init", "prior"), "start")
    titles = ["target", f"initial ({start})", f"refined (attempt {result.best_attempt + 1})"]
    for j in range(3):
        axes[0, j].imshow(_label_image(labels[j]), interpolation="nearest")
        axes[0, j].set_title(titles[j] + " - semantics", fontsize=9)
        im = axes[1, j].imshow(depths[j], cmap="viridis", vmin=0, vmax=vmax, interpolation="nearest")
        axes[1, j].set_title("depth (m)", fontsize=9)
        for r in (0, 1):
            axes[r, j].set_xticks([])
            axes[r, j].set_yticks([])
    cax = axes[1, 2].inset_axes([1.03, 0.0, 0.05, 1.0])  # beside the last depth panel
    fig.colorbar(im, cax=cax)
    cax.tick_params(labelsize=7)
    fmt = lambda v: "n/a" if v is None else f"{v:.3f}"  # noqa: E731
    _topdown(axes[2, 0], ground_truth, "ground truth (top-down)", camera)
    _topdown(axes[2, 1], result.initial,
             f"initial: IoU {fmt(b['iou_3d'])}, SG acc {fmt(b['scene_graph_accuracy'])}", camera)
    _topdown(axes[2, 2], result.refined,
             f"refined: IoU {fmt(a['iou_3d'])}, SG acc {fmt(a['scene_graph_accuracy'])}", camera)
    present = sorted(set(np.unique(labels[0]).tolist()) | set(np.unique(labels[1]).tolist()) | set(np.unique(labels[2]).tolist()))
    colours = _label_image(np.array(present))
    handles = [Patch(color=colours[i], label=vocab.OBJECT_CLASSES[k] if k else "room shell")
               for i, k in enumerate(present)]
    fig.legend(handles=handles, loc="lower center", ncol=min(7, len(handles)), fontsize=7,
               frameon=False, bbox_to_anchor=(0.5, 0.0))
    fig.suptitle(
        f"depth MSE {fmt(b['depth_mse'])} -> {fmt(a['depth_mse'])}   semantic CE "
        f"{fmt(b['semantic_ce'])} -> {fmt(a['semantic_ce'])}   3D IoU {fmt(b['iou_3d'])} -> "
        f"{fmt(a['iou_3d'])}", fontsize=10)
    fig.subplots_adjust(left=0.06, right=0.92, top=0.93, bottom=0.11, wspace=0.12, hspace=0.25)
    fig.savefig(path)
