"""What a refinement returns: one :class:`AttemptRecord` per attempt and the
:class:`RefineResult` of the run."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from ..data.layout import Layout
from .settings import RefineSettings


@dataclass(frozen=True)
class AttemptRecord:
    """One attempt.

    Members:
        initial: its start. refined: its result (the best iterate, or the last one when
            ``keep_best_step`` is off). losses: (steps + 1,) total loss before each step and of
            the final layout. terms: name -> (steps + 1,) unweighted loss terms.
        best_step: the iterate ``refined`` is (0 = the start, steps = the final layout).
        best_loss: its loss.
    """

    initial: Layout
    refined: Layout
    losses: np.ndarray
    terms: dict[str, np.ndarray]
    best_step: int
    best_loss: float


@dataclass(frozen=True)
class RefineResult:
    """Output of :func:`refine`, for the best attempt (lowest final loss) unless noted.

    Members:
        initial, refined: the best attempt's start and end layouts.
        initial_views, refined_views: their renders (detached RenderedViews).
        losses: (attempts, steps + 1) total loss of every attempt per step (last = final).
        best_attempt: index of the chosen attempt.
        attempts: every attempt's record.
        seconds_total: wall time of the whole refinement; seconds_per_step: mean over all
            optimizer steps (render forward + backward + update).
        settings: the settings used.
        unrepaired: with ``settings.repair_relations``, the refined layout before the repair
            (``refined`` is the repaired one); else None.
        seconds_by_part: seconds of the run by part, summed over all steps and attempts:
            ``warmup`` (starts and the point warm-up), ``decode``, ``render`` (forward),
            ``loss``, ``backward`` (render gradients included), ``optimizer``, ``bookkeeping``.
    """

    initial: Layout
    refined: Layout
    initial_views: Any
    refined_views: Any
    losses: np.ndarray
    best_attempt: int
    attempts: tuple[AttemptRecord, ...]
    seconds_total: float
    seconds_per_step: float
    settings: RefineSettings
    unrepaired: Layout | None = None
    seconds_by_part: dict = dataclasses.field(default_factory=dict)


def detached_views(views, renderer=None, metric_temperature: float | None = None):
    """A detached copy of a render; with a renderer that has ``soft_semantics``, its
    ``semantics_metric`` is added at ``metric_temperature``."""
    fields = {f.name: getattr(views, f.name) for f in dataclasses.fields(views)}
    for k, v in fields.items():
        if isinstance(v, torch.Tensor):
            fields[k] = v.detach().clone()
    if renderer is not None and hasattr(renderer, "soft_semantics") and "semantics_metric" in fields:
        with torch.no_grad():
            fields["semantics_metric"] = renderer.soft_semantics(fields["radiance"],
                                                                 metric_temperature)
    return type(views)(**fields)
