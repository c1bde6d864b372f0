"""One refinement run (:func:`refine`): attempts from prior samples, each a loop of
decode -> render -> loss -> Adam step; see :mod:`pipeline.refine` for the choices made."""
from __future__ import annotations

import copy
import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import torch

from ..data.layout import Layout, footprint_bounds, yaw_to_bin
from ..errors import InputError
from ..graph import vocab
from ..graph.scene_graph import SceneGraph
from .losses import circular_soft_argmax, refinement_loss, size_l1
from .points import TargetPoints, point_box_terms
from .settings import RefineSettings


# ---------------------------------------------------------------------- decoder -> renderer
def boxes_to_metric(boxes_norm: torch.Tensor, room_size: Sequence[float], min_size_m: float = 0.05
                    ) -> tuple[torch.Tensor, torch.Tensor]:
    """Room-normalized boxes (..., O, 6) [min xyz, max xyz] -> centres, sizes (..., O, 3), metres.

    A box whose max lies below its min is read with its sides swapped (as
    ``pipeline.generator.model.sanitize_boxes`` does for sampling); sides are floored at ``min_size_m``
    (no box ever inverts) and capped at the room's size.
    """
    room = torch.as_tensor(np.asarray(room_size, dtype=np.float64), dtype=boxes_norm.dtype,
                           device=boxes_norm.device)
    lo, hi = boxes_norm[..., :3] * room, boxes_norm[..., 3:] * room
    sizes = torch.minimum((hi - lo).abs().clamp(min=min_size_m), room)  # never beyond the room
    return (lo + hi) / 2, sizes


def decoded_params(generator, graph: SceneGraph, z: torch.Tensor, room_size: Sequence[float],
                   settings: RefineSettings) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Decode latents ``z`` (O, 64) or (A, O, 64) into differentiable renderer inputs: centres
    and sizes (..., O, 3) in metres (:func:`boxes_to_metric`) and the circular soft-argmax yaw
    (..., O)."""
    boxes_norm, logits = generator.decode(graph, z, room_size)
    centers, sizes = boxes_to_metric(boxes_norm.to(torch.float32), room_size, settings.min_size_m)
    return centers, sizes, circular_soft_argmax(logits.to(torch.float32), settings.yaw_temperature)


def object_class_indices(graph: SceneGraph) -> torch.Tensor:
    """(O,) int64 class index of each object of the graph."""
    return torch.tensor([vocab.CLASS_INDEX[o.cls] for o in graph.objects])


def layout_from_tensors(centers, sizes, yaw, graph: SceneGraph, room_size) -> Layout:
    """A validated Layout: yaw snapped to the nearest bin; a box whose rotated footprint is
    wider than the room shrunk (about its centre) until it fits; boxes moved inside the room."""
    c = centers.detach().cpu().to(torch.float64).numpy()
    s = sizes.detach().cpu().to(torch.float64).numpy()
    bins = yaw_to_bin(yaw.detach().cpu().to(torch.float64).numpy())
    room = np.asarray(room_size, dtype=np.float64)
    s = np.minimum(s, room)
    lo, hi = footprint_bounds(np.concatenate([c - s / 2, c + s / 2], 1), bins)  # (O, 2) each
    shrink = np.minimum(1.0, (room[:2] / np.maximum(hi - lo, 1e-9)).min(1))  # (O,)
    s[:, :2] *= shrink[:, None]
    return Layout.from_arrays(
        room_size, [o.cls for o in graph.objects], np.concatenate([c - s / 2, c + s / 2], 1), bins,
        [o.attribute for o in graph.objects], clip_to_room=True,
    )


# -------------------------------------------------------------------------------- the loop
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


def _detached(views, renderer=None, metric_temperature: float | None = None):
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


def initial_latents(generator, graph: SceneGraph, settings: RefineSettings,
                    ground_truth: Layout | None = None) -> torch.Tensor:
    """(attempts, O, 64) starting codes: prior samples given the graph, or (paper protocol)
    samples of the encoder's posterior of ``ground_truth``."""
    if settings.init == "prior":
        z = generator.prior_sample(graph, settings.attempts, settings.seed, prior=settings.prior)
        return torch.as_tensor(z).detach().clone()
    if ground_truth is None:
        raise InputError(
            "refine: init='posterior' (the paper's protocol) needs the ground-truth layout; the "
            "target has none, use init='prior'"
        )
    with torch.no_grad():
        mu, logvar = generator.encode(graph, ground_truth)
    gen = torch.Generator(device="cpu").manual_seed(settings.seed)
    noise = torch.randn((settings.attempts,) + tuple(mu.shape), generator=gen, dtype=mu.dtype)
    return (mu[None] + torch.exp(0.5 * logvar)[None] * noise.to(mu.device)).detach()


def _decoder_copy(generator):
    """A per-attempt deep copy of the generator (so decoder updates never touch the caller's),
    in eval mode (batch-norm running statistics; a single room is no batch)."""
    clone = copy.deepcopy(generator)
    for obj in (clone, getattr(clone, "model", None)):
        if isinstance(obj, torch.nn.Module):
            obj.eval()
    return clone


def point_warmup(generator, graph: SceneGraph, z: torch.Tensor, points: TargetPoints,
                 settings: RefineSettings, room_size: Sequence[float]) -> torch.Tensor:
    """Latent codes ``z`` (A, O, 64) moved by ``settings.point_warmup_steps`` Adam steps on
    ``alpha * size L1 + point term`` (no render), a new (A, O, 64) tensor.

    The decoder is a frozen copy of ``generator``'s (no weight gradients: half the backward
    cost), and all A attempts decode in one batched pass; their losses are summed, and Adam is
    elementwise, so each attempt moves exactly as it would alone.
    """
    frozen = _decoder_copy(generator)
    for p in _decoder_parameters(frozen):
        p.requires_grad_(False)
    object_classes = object_class_indices(graph)
    with torch.no_grad():
        _, start_sizes, _ = decoded_params(frozen, graph, z, room_size, settings)  # (A, O, 3)
    latents = torch.nn.Parameter(z.detach().clone())
    optimizer = _adam([{"params": [latents], "lr": settings.point_warmup_lr}])
    for _ in range(settings.point_warmup_steps):
        centers, sizes, yaw = decoded_params(frozen, graph, latents, room_size, settings)
        loss = sum(settings.alpha * size_l1(s, s0) + point_box_terms(points, c, s, y, object_classes)
                   for c, s, y, s0 in zip(centers, sizes, yaw, start_sizes))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    return latents.detach()


def _adam(groups) -> torch.optim.Optimizer:
    """Adam with the fused kernel (one pass over all 1.4 M decoder weights: 1.5 ms a step on a
    CPU core instead of 6.5 ms for the per-tensor loop)."""
    return torch.optim.Adam(groups, fused=True)


def _decoder_parameters(generator) -> list[torch.nn.Parameter]:
    if hasattr(generator, "decoder_parameters"):
        return list(generator.decoder_parameters())
    if hasattr(generator, "decoder"):
        return list(generator.decoder.parameters())
    if hasattr(generator, "model") and hasattr(generator.model, "decoder"):
        return list(generator.model.decoder.parameters())
    raise TypeError("refine: the generator exposes no decoder parameters")


def refine(generator, graph: SceneGraph, target_depth, target_labels, make_renderer: Callable,
           params_type: Callable, settings: RefineSettings = RefineSettings(), *,
           room_size: Sequence[float], ground_truth: Layout | None = None,
           points: TargetPoints | None = None) -> RefineResult:
    """Refine layouts of ``graph`` until their renders match the target.

    Args:
        generator: a LayoutGenerator (``prior_sample``, ``decode``, ``encode``); never modified.
        graph: the scene graph (O objects).
        target_depth: (H, W) metres; target_labels: (H, W) class indices (0 = room shell).
            H = W = ``settings.resolution`` (the caller resamples).
        make_renderer: ``make_renderer(sizes (O, 3) metres) -> renderer``, called once per
            attempt with its starting box sizes (meshes are retrieved by those proportions, as
            the paper does); ``renderer(params, seed=...) -> RenderedViews`` is a LayoutRenderer
            for this room, these classes and the target's camera; gradients flow to params.
        params_type: builds renderer input: ``params_type(centers=, sizes=, yaw=)`` (LayoutParams).
        room_size: (3,) metres.
        ground_truth: the target's layout; used only by ``init="posterior"``.
        points: the target's object pixels in 3D (:func:`target_points`); needed when
            ``settings.point_weight`` or ``settings.point_warmup_steps`` is non-zero.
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
    z_all = initial_latents(generator, graph, settings, ground_truth)  # (A, O, 64)
    z_start = z_all
    if settings.point_warmup_steps:
        z_start = point_warmup(generator, graph, z_all, points, settings, room_size)
    records, step_seconds, final_views, start_views, renderers = [], [], [], [], []
    bar = tqdm(total=settings.attempts * settings.steps, disable=not settings.progress,
               desc="refine", unit="step", dynamic_ncols=True, mininterval=0.5)

    def forward(gen, z):
        return decoded_params(gen, graph, z, room_size, settings)

    try:
        for a in range(settings.attempts):
            gen = _decoder_copy(generator)  # per attempt: never touch the caller's weights or grads
            z = torch.nn.Parameter(z_start[a].clone())
            groups = [{"params": [z], "lr": settings.lr_latent}]
            if settings.optimize == "latent+decoder":
                groups.append({"params": _decoder_parameters(gen), "lr": settings.lr_decoder})
            else:
                for p in _decoder_parameters(gen):  # gradients only to z
                    p.requires_grad_(False)
            optimizer = _adam(groups)  # once per attempt, kept across its steps
            # Linear warm-up (Adam's first steps move every weight by the full learning rate,
            # which can throw a good start far off), then cosine decay to lr_final_fraction.
            schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda t: min(
                1.0, (t + 1) / (settings.warmup_steps + 1)) * (
                settings.lr_final_fraction + (1 - settings.lr_final_fraction) * 0.5 *
                (1 + math.cos(math.pi * min(t, settings.steps) / max(settings.steps, 1)))))
            with torch.no_grad():  # the attempt's start: the prior sample (before any warm-up)
                c0, s0, y0 = forward(gen, z_all[a])
            initial_sizes = s0.detach().clone()
            renderer = make_renderer(initial_sizes.cpu().numpy().astype(np.float64))
            renderers.append(renderer)
            initial_layout = layout_from_tensors(c0, s0, y0, graph, room_size)
            losses, terms = [], {k: [] for k in ("size", "depth", "semantic", "points")}
            best_state = None  # (loss, step, layout, views) of the best iterate
            for step in range(settings.steps + 1):
                final = step == settings.steps
                t0 = time.perf_counter()
                seed = settings.seed * 1_000_003 + a * 10_007 + step
                with torch.set_grad_enabled(not final):
                    centers, sizes, yaw = forward(gen, z)
                    views = renderer(params_type(centers=centers, sizes=sizes, yaw=yaw), seed=seed)
                    point_term = point_box_terms(points, centers, sizes, yaw, object_classes) \
                        if settings.point_weight > 0 else None
                    lt = refinement_loss(views.depth, views.semantics, sizes, initial_sizes,
                                         tdepth, tlabels, settings,
                                         cand_labels=torch.as_tensor(views.labels),
                                         point_term=point_term)
                values = lt.as_floats()
                if step == 0:
                    start_views.append(
                        _detached(views, renderer, settings.metric_semantic_temperature))
                if (final and not settings.keep_best_step) or (settings.keep_best_step and (
                        best_state is None or values["total"] < best_state[0])):
                    best_state = (values["total"], step,
                                  layout_from_tensors(centers, sizes, yaw, graph, room_size),
                                  _detached(views, renderer, settings.metric_semantic_temperature))
                if not final:
                    optimizer.zero_grad(set_to_none=True)
                    lt.total.backward()  # one render per backward (see module docstring)
                    optimizer.step()
                    schedule.step()
                    step_seconds.append(time.perf_counter() - t0)
                    bar.update(1)
                    bar.set_postfix(attempt=f"{a + 1}/{settings.attempts}", step=step + 1,
                                    loss=f"{values['total']:.4f}")
                losses.append(values["total"])
                for k in terms:
                    terms[k].append(values[k])
            final_views.append(best_state[3])
            records.append(AttemptRecord(initial_layout, best_state[2], np.asarray(losses),
                                         {k: np.asarray(v) for k, v in terms.items()},
                                         best_state[1], best_state[0]))
    finally:
        bar.close()
    best = int(np.argmin([r.best_loss for r in records]))
    refined, refined_views, unrepaired = records[best].refined, final_views[best], None
    if settings.repair_relations:
        from ..render.renderer import LayoutParams
        from ..post.repair import repair_layout

        unrepaired, refined = refined, repair_layout(refined, graph)
        p = LayoutParams.from_layout(refined)
        with torch.no_grad():
            views = renderers[best](params_type(centers=p.centers, sizes=p.sizes, yaw=p.yaw),
                                    seed=settings.seed * 1_000_003 + 999_983)
        refined_views = _detached(views, renderers[best], settings.metric_semantic_temperature)
    return RefineResult(
        initial=records[best].initial, refined=refined, unrepaired=unrepaired,
        initial_views=start_views[best], refined_views=refined_views,
        losses=np.stack([r.losses for r in records]), best_attempt=best,
        attempts=tuple(records), seconds_total=time.perf_counter() - t_start,
        seconds_per_step=float(np.mean(step_seconds)) if step_seconds else 0.0,
        settings=settings,
    )
