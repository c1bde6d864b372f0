"""One refinement run (:func:`refine`): attempts from starts given the graph, each a loop of
decode -> render -> loss -> Adam step; see :mod:`pipeline.refine` for the choices made.

The attempts run in lock step by default (:mod:`pipeline.refine.batched`);
:func:`refine_sequential` runs them one after another (``RefineSettings(batched=False)``), the
path the benchmark compares against.
"""
from __future__ import annotations

import time
from typing import Callable, Sequence

import numpy as np
import torch

from ..data.layout import Layout
from ..errors import InputError
from ..graph.scene_graph import SceneGraph
from .batched import TERM_NAMES, StepClock, lr_factor, optimizer_step, refine_batched
from .decoding import (  # noqa: F401  (re-exported: the loop's public helpers)
    adam, apply_offsets, box_term, boxes_to_metric, class_size_bounds, decoded_params,
    decoder_copy, decoder_parameters, fitted_box_targets, ground_objects, height_plan,
    initial_latents,
    layout_from_tensors, object_class_indices, offsets_to, point_warmup, refine_height_plan)
from .losses import refinement_loss
from .physics import graph_geometry, physical_terms
from .points import TargetPoints, point_box_terms
from .records import AttemptRecord, RefineResult, detached_views  # noqa: F401
from .selection import iterate_choice
from .settings import RefineSettings, render_seed


def refine(generator, graph: SceneGraph, target_depth, target_labels, make_renderer: Callable,
           params_type: Callable, settings: RefineSettings = RefineSettings(), *,
           room_size: Sequence[float], ground_truth: Layout | None = None,
           points: TargetPoints | None = None, fitted=None) -> RefineResult:
    """Refine layouts of ``graph`` until their renders match the target.

    Args:
        generator: a LayoutGenerator (``prior_sample``, ``decode``, ``encode``); never modified.
        graph: the scene graph (O objects).
        target_depth: (H, W) metres; target_labels: (H, W) class indices (0 = room shell).
            H = W = ``settings.resolution`` (the caller resamples).
        make_renderer: ``make_renderer(sizes (O, 3) metres) -> renderer``, called once per
            attempt with its starting box sizes (meshes are retrieved by those proportions, as
            the paper does), and with ``resolution=r`` for a coarse phase's renderers;
            ``renderer(params, seed=...) -> RenderedViews`` is a LayoutRenderer for this room,
            these classes and the target's camera; gradients flow to params.
        params_type: builds renderer input: ``params_type(centers=, sizes=, yaw=)`` (LayoutParams).
        room_size: (3,) metres.
        ground_truth: the target's layout; used only by ``init="posterior"``.
        points: the target's object pixels in 3D (:func:`target_points`); needed when
            ``settings.point_weight`` or ``settings.point_warmup_steps`` is non-zero.
        fitted: boxes fitted to the target (:func:`pipeline.render.lift.fit_views`); needed by
            ``init="fit"``, and by the box term of another start (``fit_box_weight``).
    """
    from tqdm.auto import tqdm

    t_start = time.perf_counter()
    tdepth = torch.tensor(np.asarray(target_depth), dtype=torch.float32)  # copies: the
    tlabels = torch.tensor(np.asarray(target_labels), dtype=torch.int64)  # caller's stay theirs
    if tdepth.shape != tlabels.shape or tdepth.ndim != 2:
        raise InputError(f"refine: target depth {tuple(tdepth.shape)} and labels "
                         f"{tuple(tlabels.shape)} must be the same (H, W)")
    use_points = settings.point_weight > 0 or settings.point_warmup_steps > 0
    if use_points and points is None:
        raise InputError("refine: point_weight / point_warmup_steps need the target's 3D points "
                         "(points=target_points(depth, labels, camera)); or set both to 0")
    object_classes = object_class_indices(graph)  # (O,)
    geometry = None
    if settings.relation_weight or settings.penetration_weight or settings.outside_weight:
        geometry = graph_geometry(graph, room_size)
    size_bounds = class_size_bounds(generator, graph, settings)  # (O, 3) each, or None
    z_all = initial_latents(generator, graph, settings, ground_truth, fitted)  # (A, O, 64)
    fit_start = settings.init == "fit" and fitted is not None and fitted is not False
    z_start = z_all
    start_offsets = None  # (A, O, 7)
    if settings.box_offsets:
        start_offsets = torch.zeros(settings.attempts, graph.num_objects, 7)
    initial_offsets = start_offsets  # where each attempt's "before" layout stands
    box_targets = None
    if settings.fit_box_weight > 0 and not fit_start and fitted is not None \
            and fitted is not False:
        box_targets = fitted_box_targets(generator, graph, z_all, fitted, room_size, settings)
    if settings.point_warmup_steps and not (fit_start and settings.box_offsets):
        z_start, start_offsets = point_warmup(generator, graph, z_all, points, settings,
                                              room_size, start_offsets, box_targets,
                                              size_bounds)
    if fit_start and settings.box_offsets:
        # the offsets put every attempt's start exactly on its fitted layout
        layouts = initial_latents(generator, graph, settings, ground_truth, fitted,
                                  return_layouts=True)
        with torch.no_grad():
            c, s, y = decoded_params(decoder_copy(generator), graph, z_start, room_size,
                                     settings)
        start_offsets = initial_offsets = offsets_to(layouts, c, s, y)
    t_warm = time.perf_counter() - t_start
    bar = tqdm(total=settings.attempts * settings.steps, disable=not settings.progress,
               desc="refine", unit="step", dynamic_ncols=True, mininterval=0.5)
    common = dict(room_size=room_size, z_prior=z_all, z_start=z_start,
                  start_offsets=start_offsets, initial_offsets=initial_offsets,
                  box_targets=box_targets, points=points,
                  object_classes=object_classes, geometry=geometry, bar=bar,
                  size_bounds=size_bounds)
    try:
        run = refine_batched if settings.batched else refine_sequential
        records, _, final_views, renderers, step_seconds, clock = run(
            generator, graph, tdepth, tlabels, make_renderer, params_type, settings, **common)
    finally:
        bar.close()
    best = int(np.argmin([r.best_loss for r in records]))
    refined, refined_views, unrepaired = records[best].refined, final_views[best], None
    with torch.no_grad():  # "before": the winner's start as drawn, before any warm-up
        start_views = _render_layout(renderers[best], records[best].initial, params_type,
                                     render_seed(settings.seed, best, 999_979), settings)
    if settings.repairs:
        from ..post.repair import repair_layout

        unrepaired, refined = refined, repair_layout(refined, graph)
        refined_views = _render_layout(renderers[best], refined, params_type,
                                       render_seed(settings.seed, 0, 999_983), settings)
    seconds = dict(clock.seconds, warmup=t_warm)
    return RefineResult(
        initial=records[best].initial, refined=refined, unrepaired=unrepaired,
        initial_views=start_views, refined_views=refined_views,
        losses=np.stack([r.losses for r in records]), best_attempt=best,
        attempts=tuple(records), seconds_total=time.perf_counter() - t_start,
        seconds_per_step=float(np.mean(step_seconds)) if step_seconds else 0.0,
        settings=settings, seconds_by_part=seconds,
    )


def _render_layout(renderer, layout: Layout, params_type, seed: int, settings: RefineSettings):
    """A detached render of a layout (metric-temperature semantics included)."""
    from ..render.views import LayoutParams

    p = LayoutParams.from_layout(layout)
    with torch.no_grad():
        views = renderer(params_type(centers=p.centers, sizes=p.sizes, yaw=p.yaw), seed=seed)
    return detached_views(views, renderer, settings.metric_semantic_temperature)


def refine_sequential(generator, graph: SceneGraph, tdepth, tlabels, make_renderer, params_type,
                      settings: RefineSettings, *, room_size, z_prior, z_start, start_offsets,
                      initial_offsets, points, object_classes, geometry, box_targets=None,
                      bar=None, size_bounds=None):
    """The attempts one after another, each with its own decoder copy and optimizer (same
    returns as :func:`pipeline.refine.batched.refine_batched`; no coarse phase or dropping)."""
    records, step_seconds, final_views, start_views, renderers = [], [], [], [], []
    clock = StepClock()
    plan = refine_height_plan(graph, room_size) if settings.ground_objects else ((), ())
    for a in range(settings.attempts):
        gen = decoder_copy(generator)  # per attempt: never touch the caller's weights or grads
        z = torch.nn.Parameter(z_start[a].clone(), requires_grad=settings.refines_latents)
        groups = [{"params": [z], "lr": settings.lr_latent * settings.lr_scale}] \
            if settings.refines_latents else []
        offsets = None
        if start_offsets is not None:
            offsets = torch.nn.Parameter(start_offsets[a].clone())  # (O, 7)
            groups.append({"params": [offsets], "lr": settings.lr_offsets * settings.lr_scale})
        if settings.trains_decoder:
            groups.append({"params": decoder_parameters(gen),
                           "lr": settings.lr_decoder * settings.lr_scale})
        else:
            for p in decoder_parameters(gen):  # gradients only to z
                p.requires_grad_(False)
        optimizer = adam(groups, lambda t: lr_factor(settings, t))  # once per attempt
        with torch.no_grad():  # the attempt's start: the prior sample (before any warm-up)
            c0, s0, y0 = apply_offsets(*decoded_params(gen, graph, z_prior[a], room_size,
                                                       settings),
                                       None if initial_offsets is None else initial_offsets[a],
                                       size_bounds)
            c0 = ground_objects(c0, s0, plan)
        initial_sizes = s0.detach().clone()
        renderer = make_renderer(initial_sizes.cpu().numpy().astype(np.float64))
        renderers.append(renderer)
        initial_layout = layout_from_tensors(c0, s0, y0, graph, room_size)
        losses, terms = [], {k: [] for k in TERM_NAMES}
        choice = iterate_choice(initial_layout, graph, settings)
        for step in range(settings.steps + 1):
            final = step == settings.steps
            t0 = time.perf_counter()
            with torch.set_grad_enabled(not final):
                centers, sizes, yaw = apply_offsets(
                    *decoded_params(gen, graph, z, room_size, settings), offsets, size_bounds)
                centers = ground_objects(centers, sizes, plan)
                clock.lap("decode")
                views = renderer(params_type(centers=centers, sizes=sizes, yaw=yaw),
                                 seed=render_seed(settings.seed, a, step))
                clock.lap("render")
                point_term = point_box_terms(points, centers, sizes, yaw, object_classes) \
                    if settings.point_weight > 0 else None
                physics = physical_terms(geometry, centers, sizes, yaw) if geometry is not None \
                    else None
                box = None if box_targets is None else box_term(
                    centers, sizes, yaw, tuple(x[a] for x in box_targets))
                lt = refinement_loss(views.depth, views.semantics, sizes, initial_sizes,
                                     tdepth, tlabels, settings,
                                     cand_labels=torch.as_tensor(views.labels),
                                     point_term=point_term, physics=physics, box=box)
                clock.lap("loss")
            values = lt.as_floats()
            if step == 0:
                start_views.append(
                    detached_views(views, renderer, settings.metric_semantic_temperature))
            def make():
                return (layout_from_tensors(centers, sizes, yaw, graph, room_size),
                        detached_views(views, renderer, settings.metric_semantic_temperature))

            if settings.keep_best_step:
                choice.offer(values["total"], step, make)
            elif final:
                choice.take(values["total"], step, make)
            clock.lap("bookkeeping")
            if not final:
                optimizer_step(optimizer, lt.total, clock)
                step_seconds.append(time.perf_counter() - t0)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(attempt=f"{a + 1}/{settings.attempts}", step=step + 1,
                                    loss=f"{values['total']:.4f}")
            losses.append(values["total"])
            for k in terms:
                terms[k].append(values[k])
        best_loss, best_step, best_layout, best_views = choice.chosen
        final_views.append(best_views)
        records.append(AttemptRecord(initial_layout, best_layout, np.asarray(losses),
                                     {k: np.asarray(v) for k, v in terms.items()},
                                     best_step, best_loss))
    return records, start_views, final_views, renderers, step_seconds, clock
