"""Which iterate becomes an attempt's result (``RefineSettings.keep_best_step`` and
``keep_graph``).

The loss ranks iterates, but matching the images can cost relations of the graph or push
objects into each other even with the physical hinges in the loss. With ``keep_graph`` an
iterate may be the result only when it keeps what the attempt's start had: scene-graph accuracy
at least the start's, and a share of objects in collision (pairs the graph stacks exempt) at
most the start's. The lowest-loss such iterate wins; when none qualifies, the lowest-loss
iterate of all (noted in the record). It is on by default for the fitted start, whose result
should never be a worse room than what the target showed, and off for the prior start, where
it cost IoU (``RefineSettings.keep_graph`` and ``keeps_graph``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..data.layout import Layout
from ..graph.scene_graph import SceneGraph


def graph_and_collisions(layout: Layout, graph: SceneGraph, exempt: np.ndarray) -> tuple[float, float]:
    """(scene-graph accuracy, share of objects in collision) of one layout."""
    from ..eval.metrics import objects_in_collision, scene_graph_accuracy

    acc = scene_graph_accuracy(layout, graph).accuracy
    col = objects_in_collision(layout.boxes, layout.angle_bins, exempt=exempt)
    return (1.0 if acc is None else float(acc)), (float(np.mean(col)) if len(col) else 0.0)


@dataclass
class BestIterate:
    """The running choice of one attempt.

    ``start``: (accuracy, collision share) the iterates must keep (None: no constraint).
    ``offer(loss, step, make)`` with ``make() -> (layout, views)`` called only when needed.
    """

    graph: SceneGraph
    exempt: np.ndarray
    start: tuple[float, float] | None
    best: tuple | None = None  # (loss, step, layout, views) among qualifying iterates
    fallback: tuple | None = None  # the same among all iterates

    def offer(self, loss: float, step: int, make) -> None:
        beats_best = self.best is None or loss < self.best[0]
        beats_fallback = self.fallback is None or loss < self.fallback[0]
        if not (beats_best or beats_fallback):
            return
        layout, views = make()
        entry = (float(loss), step, layout, views)
        if beats_fallback:
            self.fallback = entry
        if beats_best and self.qualifies(layout):
            self.best = entry

    def take(self, loss: float, step: int, make) -> None:
        """Record this iterate whatever its loss (``keep_best_step=False``: the last one)."""
        layout, views = make()
        self.best = self.fallback = (float(loss), step, layout, views)

    def qualifies(self, layout: Layout) -> bool:
        if self.start is None:
            return True
        acc, col = graph_and_collisions(layout, self.graph, self.exempt)
        return acc >= self.start[0] - 1e-9 and col <= self.start[1] + 1e-9

    @property
    def chosen(self) -> tuple | None:
        return self.best if self.best is not None else self.fallback


def iterate_choice(start: Layout, graph: SceneGraph, settings) -> BestIterate:
    """The choice of an attempt that started at ``start`` (its layout as drawn)."""
    from ..eval.metrics import graph_overlap_exempt

    exempt = graph_overlap_exempt(graph)
    keep = graph_and_collisions(start, graph, exempt) if settings.keeps_graph else None
    return BestIterate(graph, exempt, keep)
