"""All attempts of a refinement in lock step (``RefineSettings.batched``, the default).

Each step decodes every live attempt in one vectorized pass (:class:`AttemptDecoders`: one
decoder copy per attempt), renders them (one renderer per attempt and resolution: meshes are
retrieved by each attempt's starting proportions, as the paper does), evaluates the loss of all
of them as one (A,) tensor, back-propagates once and takes one Adam step over the stacked
latents and decoder copies. Adam is elementwise, so every attempt moves exactly as it would
alone; the sequential path (:func:`pipeline.refine.loop.refine_sequential`) is kept to check
that and to compare speed.

Lock step also lets the run spend its steps where they pay:

* a coarse phase (``coarse_fraction``): the first steps render at ``resolution //
  coarse_factor``, where a render costs about a quarter, against the target resampled to that
  size; the 3D point term and the hinges do not depend on the resolution;
* early dropping (``keep_attempts``, ``drop_fraction``): from that step on only the attempts
  with the lowest loss go on rendering; the stacked latents, offsets, decoder copies and their
  Adam state are cut to those rows (:func:`pipeline.refine.decoding.keep_optimizer_rows`), so
  the stopped attempts cost nothing in the backward pass or the optimizer either, and a single
  survivor decodes without ``vmap``.

An attempt's result is its lowest-loss full-resolution iterate (losses at two resolutions are
not comparable; the start is scored at full resolution too, and ``losses[:, 0]`` holds that
score); the live attempt with the lowest such loss wins.
"""
from __future__ import annotations

import math
import time
from typing import Callable, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from ..graph.scene_graph import SceneGraph
from .decoding import (AttemptDecoders, adam, apply_offsets, box_term, ground_objects,
                       keep_optimizer_rows, layout_from_tensors, refine_height_plan)
from .losses import PHYSICS_TERMS, refinement_loss
from .physics import GraphGeometry, physical_terms
from .points import TargetPoints, point_box_terms
from .records import AttemptRecord, detached_views
from .selection import iterate_choice
from .settings import RefineSettings, render_seed

TERM_NAMES = ("size", "depth", "plain_depth", "semantic", "points", "box") + PHYSICS_TERMS


def resample_target(depth: torch.Tensor, labels: torch.Tensor, resolution: int
                    ) -> tuple[torch.Tensor, torch.Tensor]:
    """Target depth and labels (H, W) at ``resolution`` on the longer side, nearest neighbour
    (labels stay labels), as the renderer's camera at that size sees them."""
    h, w = depth.shape
    scale = resolution / max(h, w)
    size = (max(1, round(h * scale)), max(1, round(w * scale)))
    if size == (h, w):
        return depth, labels
    d = F.interpolate(depth[None, None].double(), size=size, mode="nearest")[0, 0]
    lab = F.interpolate(labels[None, None].double(), size=size, mode="nearest")[0, 0]
    return d.to(depth.dtype), lab.round().to(labels.dtype)


def lr_factor(settings: RefineSettings, t: int) -> float:
    """Learning-rate multiplier at optimizer step ``t``: a linear warm-up over
    ``warmup_steps`` (Adam's first steps move every weight by the full rate, which can throw a
    good start far off), then cosine decay to ``lr_final_fraction``."""
    ramp = min(1.0, (t + 1) / (settings.warmup_steps + 1))
    cos = 0.5 * (1 + math.cos(math.pi * min(t, settings.steps) / max(settings.steps, 1)))
    return ramp * (settings.lr_final_fraction + (1 - settings.lr_final_fraction) * cos)


class StepClock:
    """Seconds spent per part of a step, summed over the run (the benchmark's breakdown)."""

    PARTS = ("decode", "render", "loss", "backward", "optimizer", "bookkeeping")

    def __init__(self):
        self.seconds = {k: 0.0 for k in self.PARTS}
        self._t = time.perf_counter()

    def lap(self, part: str) -> None:
        now = time.perf_counter()
        self.seconds[part] += now - self._t
        self._t = now


def optimizer_step(optimizer, total: torch.Tensor, clock: StepClock) -> None:
    """Back-propagate ``total`` (one render per backward) and take one scheduled Adam step."""
    optimizer.zero_grad(set_to_none=True)
    total.backward()
    clock.lap("backward")
    optimizer.step()  # and the schedule's next learning rates
    clock.lap("optimizer")


def refine_batched(generator, graph: SceneGraph, tdepth: torch.Tensor, tlabels: torch.Tensor,
                   make_renderer: Callable, params_type: Callable, settings: RefineSettings, *,
                   room_size: Sequence[float], z_prior: torch.Tensor, z_start: torch.Tensor,
                   start_offsets: torch.Tensor | None, initial_offsets: torch.Tensor | None,
                   points: TargetPoints | None, object_classes: torch.Tensor, box_targets=None,
                   geometry: GraphGeometry | None, bar=None, size_bounds=None):
    """Run all attempts in lock step.

    Args: as :func:`pipeline.refine.loop.refine`, plus ``z_prior`` (A, O, 64), the attempts'
    starts as drawn (their decode is each attempt's "initial" layout), ``z_start`` (A, O, 64)
    after the point warm-up, ``start_offsets`` (A, O, 7) per-object box offsets to start from
    (None: no offsets, :func:`pipeline.refine.decoding.apply_offsets`), ``initial_offsets``
    (A, O, 7) those of the "initial" layouts (before the warm-up moved them), ``box_targets``
    the box term's targets (:func:`pipeline.refine.decoding.fitted_box_targets`; None: no box
    term), ``object_classes``
    (O,), ``geometry`` (None: no hinges) and ``size_bounds`` (the classes' size ranges,
    :func:`pipeline.refine.decoding.class_size_bounds`; None: unbounded).
    ``make_renderer(sizes, resolution=r)`` is called with ``resolution`` only for the coarse
    phase.

    Returns ``(records, start_views, final_views, renderers, step_seconds, clock)``: per
    attempt its AttemptRecord, its first full-resolution render, the render of its result and
    its full-resolution renderer; the seconds of each optimizer step; the StepClock.
    """
    a_count = settings.attempts
    decoders = AttemptDecoders(generator, a_count, train=settings.trains_decoder)
    z = torch.nn.Parameter(z_start.detach().clone(),
                           requires_grad=settings.refines_latents)  # (A, O, 64)
    groups = [{"params": [z], "lr": settings.lr_latent * settings.lr_scale}] \
        if settings.refines_latents else []
    offsets = None
    if start_offsets is not None:
        offsets = torch.nn.Parameter(start_offsets.detach().clone())  # (A, O, 7)
        groups.append({"params": [offsets], "lr": settings.lr_offsets * settings.lr_scale})
    if decoders.train:
        groups.append({"params": decoders.parameters(),
                       "lr": settings.lr_decoder * settings.lr_scale})
    optimizer = adam(groups, lambda t: lr_factor(settings, t))
    plan = refine_height_plan(graph, room_size) if settings.ground_objects else ((), ())
    frozen_decode = None
    if not settings.refines_latents and not decoders.train:
        with torch.no_grad():  # (A, O, 3), (A, O, 3), (A, O): the same every step
            frozen_decode = tuple(t.detach() for t in decoders(graph, z, room_size, settings))
    with torch.no_grad():  # each attempt's start: its prior sample (before any warm-up)
        c0, s0, y0 = apply_offsets(*decoders(graph, z_prior, room_size, settings),
                                   initial_offsets, size_bounds)  # (A, O, 3), (A, O)
        c0 = ground_objects(c0, s0, plan)
    initial_sizes = s0.detach().clone()
    initial = [layout_from_tensors(c0[a], s0[a], y0[a], graph, room_size) for a in range(a_count)]
    sizes_np = initial_sizes.cpu().numpy().astype(np.float64)

    fine = settings.resolution
    coarse = settings.coarse_resolution if settings.coarse_steps else fine
    renderers = {}  # resolution -> one renderer per attempt; built when first needed
    shared = []  # the one scene of all attempts and both resolutions, when offered
    targets = {fine: (tdepth, tlabels)}
    if coarse != fine:
        targets[coarse] = resample_target(tdepth, tlabels, coarse)

    steps = settings.steps
    losses = np.full((a_count, steps + 1), np.nan)
    terms = {k: np.full((a_count, steps + 1), np.nan) for k in TERM_NAMES}
    choice = [iterate_choice(initial[a], graph, settings) for a in range(a_count)]
    start_views = [None] * a_count
    live = list(range(a_count))
    step_seconds = []
    clock = StepClock()
    drop_step = settings.drop_step
    def keep_rows(rows: list[int]):
        """Cut the latents, offsets, decoder copies, their Adam state and the frozen decode
        to the given rows (the attempts that go on): the stopped ones cost nothing after."""
        replaced = keep_optimizer_rows(optimizer, rows)
        decoders.replace_parameters(replaced)
        new_z = replaced.get(z)
        if new_z is None:  # not optimized: cut it all the same
            new_z = torch.nn.Parameter(z.detach()[rows].clone(), requires_grad=False)
        new_offsets = None if offsets is None else replaced[offsets]
        new_frozen = None if frozen_decode is None else tuple(t[rows] for t in frozen_decode)
        return new_z, new_offsets, new_frozen

    def evaluate(res: int, step: int, grad: bool):
        """Decode the live attempts and render them at ``res``; their (A',) loss terms."""
        if res not in renderers:
            renderers.clear()  # a live scene slows every render (pipeline.render.attempts)
            renderers[res] = _attempt_renderers(make_renderer, sizes_np, res, fine, coarse, shared)
        elif shared:
            shared[0].use_resolution(res)
        # every stacked tensor holds the rows of the live attempts only (keep_rows)
        with torch.set_grad_enabled(grad):
            if frozen_decode is not None:  # only the offsets move: the decode never changes
                decoded = frozen_decode
            else:
                decoded = decoders(graph, z, room_size, settings)
            centers, sizes, yaw = apply_offsets(*decoded, offsets, size_bounds)
            centers = ground_objects(centers, sizes, plan)
            clock.lap("decode")
            views = [renderers[res][a](params_type(centers=centers[k], sizes=sizes[k],
                                                   yaw=yaw[k]),
                                       seed=render_seed(settings.seed, a, step))
                     for k, a in enumerate(live)]
            clock.lap("render")
            point_term = None
            if settings.point_weight > 0:
                point_term = point_box_terms(points, centers, sizes, yaw, object_classes)
            physics = physical_terms(geometry, centers, sizes, yaw) if geometry is not None \
                else None
            box = None if box_targets is None else box_term(
                centers, sizes, yaw, tuple(x[live] for x in box_targets))
            td, tl = targets[res]
            lt = refinement_loss(torch.stack([v.depth for v in views]),
                                 torch.stack([v.semantics for v in views]),
                                 sizes, initial_sizes[live], td, tl, settings,
                                 cand_labels=torch.stack([torch.as_tensor(v.labels)
                                                          for v in views]),
                                 point_term=point_term, physics=physics, box=box)
            clock.lap("loss")
        return centers, sizes, yaw, views, lt

    def consider(step, centers, sizes, yaw, views, values):
        """Offer each attempt's full-resolution iterate to its choice (selection.py)."""
        for k, a in enumerate(live):
            if start_views[a] is None:
                start_views[a] = detached_views(views[k], renderers[fine][a],
                                                settings.metric_semantic_temperature)

            def make(k=k, a=a):
                return (layout_from_tensors(centers[k], sizes[k], yaw[k], graph, room_size),
                        detached_views(views[k], renderers[fine][a],
                                       settings.metric_semantic_temperature))

            if settings.keep_best_step:
                choice[a].offer(values["total"][k], step, make)
            elif step == steps:
                choice[a].take(values["total"][k], step, make)

    def record(step, values):
        for k, a in enumerate(live):
            losses[a, step] = values["total"][k]
            for name in TERM_NAMES:
                terms[name][a, step] = values[name][k]

    start_scored = bool(settings.coarse_steps)
    if start_scored:
        # The start is scored at full resolution too (one forward render per attempt): it
        # competes for the best iterate, and losses[:, 0] is comparable with the last steps'.
        c, sz, y, v, lt = evaluate(fine, 0, grad=False)
        values = lt.per_candidate()
        record(0, values)
        consider(0, c, sz, y, v, values)
    for step in range(steps + 1):
        final = step == steps
        t0 = time.perf_counter()
        res = coarse if step < settings.coarse_steps else fine
        if drop_step is not None and step == drop_step and len(live) > settings.keep_attempts:
            last = losses[live, step - 1]
            rows = sorted(np.argsort(last, kind="stable")[:settings.keep_attempts].tolist())
            live = [live[k] for k in rows]
            z, offsets, frozen_decode = keep_rows(rows)
        centers, sizes, yaw, views, lt = evaluate(res, step, grad=not final)
        values = lt.per_candidate()
        if not (step == 0 and start_scored):  # step 0 keeps the start's full-resolution loss
            record(step, values)
        if res == fine:
            consider(step, centers, sizes, yaw, views, values)
        if drop_step is not None and step + 1 == drop_step and not final:
            for k, a in enumerate(live):  # whoever is dropped next needs a result to record
                if choice[a].chosen is None:
                    choice[a].take(losses[a, step], step, lambda k=k, a=a: (
                        layout_from_tensors(centers[k], sizes[k], yaw[k], graph, room_size),
                        detached_views(views[k], renderers[res][a],
                                       settings.metric_semantic_temperature)))
        clock.lap("bookkeeping")
        if not final:
            # attempts are independent: the sum's gradient is each one's
            optimizer_step(optimizer, lt.total.sum(), clock)
            step_seconds.append(time.perf_counter() - t0)
            if bar is not None:
                bar.update(len(live))
                bar.set_postfix(live=len(live), res=res, step=step + 1,
                                loss=f"{float(np.nanmin(losses[live, step])):.4f}")
    records = []
    for a in range(a_count):
        loss, best_step, layout, views_a = choice[a].chosen
        alive = a in live
        records.append(AttemptRecord(initial[a], layout, losses[a].copy(),
                                     {k: v[a].copy() for k, v in terms.items()}, best_step,
                                     loss if alive else math.inf))
        if start_views[a] is None:  # dropped during the coarse phase: no full-resolution view
            start_views[a] = views_a
    finals = [c.chosen[3] for c in choice]
    return records, start_views, finals, renderers[fine], step_seconds, clock


def _attempt_renderers(make_renderer, sizes: np.ndarray, res: int, fine: int, coarse: int,
                       shared: list) -> list:
    """One renderer per attempt (sizes (A, O, 3)) at resolution ``res``.

    When ``make_renderer`` offers ``for_attempts(sizes, resolutions=)`` (an
    :class:`pipeline.render.attempts.AttemptsRenderer` with a sensor per resolution), they are
    views of that one scene, built once (kept in ``shared``) and switched to ``res``; else one
    ``make_renderer(sizes[a])`` call each (``resolution=res`` below full resolution).
    """
    many = getattr(make_renderer, "for_attempts", None)
    if many is not None:
        if not shared:
            shared.append(many(sizes, resolutions=sorted({fine, coarse}, reverse=True)))
        shared[0].use_resolution(res)
        return [shared[0].attempt(a) for a in range(len(sizes))]
    kw = {} if res == fine else {"resolution": res}
    return [make_renderer(sizes[a], **kw) for a in range(len(sizes))]
