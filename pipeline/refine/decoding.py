"""From latent codes to renderer inputs, for one attempt or all attempts at once.

:func:`decoded_params` turns a decoder's room-normalized boxes and angle logits into metric
centres, sizes and a differentiable yaw; :class:`AttemptDecoders` holds one decoder copy per
attempt and decodes all of them in one vectorized pass; :func:`initial_latents` draws the
starts (prior, posterior, or the encoding of boxes fitted to the target: ``init="fit"``);
:func:`point_warmup` moves them towards the target's 3D points before any render.
"""
from __future__ import annotations

import copy
from typing import Sequence

import numpy as np
import torch

from ..data.layout import Layout, footprint_bounds, yaw_to_bin
from ..errors import InputError
from ..graph import vocab
from ..graph.scene_graph import SceneGraph
from ..post.settle import hanging_objects, height_plan
from .adam import Adam
from .losses import circular_soft_argmax, size_l1
from .points import TargetPoints, point_box_terms
from .settings import RefineSettings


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


def initial_latents(generator, graph: SceneGraph, settings: RefineSettings,
                    ground_truth: Layout | None = None, fitted=None, *,
                    return_layouts: bool = False) -> torch.Tensor:
    """(attempts, O, 64) starting codes.

    ``init="prior"``: prior samples given the graph only. ``"posterior"`` (the paper's
    protocol; it sees the answer): samples of the encoder's posterior of ``ground_truth``.
    ``"fit"``: boxes fitted to the target's pixels (``fitted``, a
    :class:`pipeline.render.lift.ExemplarFit` of the target) replace the prior sample's boxes of
    the objects they were fitted to (:func:`fitted_start_layouts`), and each attempt starts
    from a sample of the posterior of that layout: the seen objects where the target shows
    them, the unseen ones where the prior put them. ``return_layouts``: return those A start
    layouts instead (``init="fit"`` only).
    """
    if settings.init == "prior" or (settings.init == "fit" and fitted is False):
        z = generator.prior_sample(graph, settings.attempts, settings.seed, prior=settings.prior)
        return torch.as_tensor(z).detach().clone()
    gen = torch.Generator(device="cpu").manual_seed(settings.seed)
    if settings.init == "fit":
        if fitted is None:
            raise InputError("refine: init='fit' needs the boxes fitted to the target "
                             "(fitted=fit_views(...), or False when nothing could be fitted: "
                             "the starts are then prior samples); or use init='prior'")
        z_prior = torch.as_tensor(generator.prior_sample(graph, settings.attempts, settings.seed,
                                                         prior=settings.prior)).detach()
        with torch.no_grad():
            boxes, logits = generator.decode(graph, z_prior, fitted.layout.room_size)
        layouts = fitted_start_layouts(generator, graph, boxes, logits, fitted,
                                       ground=settings.ground_objects,
                                       place_unseen=settings.fit_place_unseen)
        if return_layouts:
            return layouts
        out = []
        for layout in layouts:
            with torch.no_grad():
                mu, logvar = generator.encode(graph, layout)
            noise = torch.randn(tuple(mu.shape), generator=gen, dtype=mu.dtype).to(mu.device)
            out.append(mu + settings.fit_posterior_scale * torch.exp(0.5 * logvar) * noise)
        return torch.stack(out).detach()
    if ground_truth is None:
        raise InputError(
            "refine: init='posterior' (the paper's protocol) needs the ground-truth layout; the "
            "target has none, use init='prior' or init='fit'"
        )
    with torch.no_grad():
        mu, logvar = generator.encode(graph, ground_truth)
    noise = torch.randn((settings.attempts,) + tuple(mu.shape), generator=gen, dtype=mu.dtype)
    return (mu[None] + torch.exp(0.5 * logvar)[None] * noise.to(mu.device)).detach()


def fitted_start_layouts(generator, graph: SceneGraph, boxes_norm: torch.Tensor,
                         angle_logits: torch.Tensor, fitted, *, ground: bool = False,
                         place_unseen: bool = False) -> list[Layout]:
    """One start layout per prior sample: its boxes, with each object the target shows replaced
    by the box fitted to its pixels.

    Args:
        boxes_norm: (A, O, 6) decoded room-normalized boxes; angle_logits: (A, O, 24).
        fitted: the target's :class:`pipeline.render.lift.ExemplarFit`. A fitted object is
            matched to a graph node by its instance id when that node has its class (a target
            rendered from the graph's own layout), else to the nearest unmatched node of its
            class (Hungarian assignment on footprint-centre distance, per class).
        ground: extend each fitted box of a standing object down to what it stands on
            (:func:`~pipeline.post.settle.height_plan`; the camera rarely sees a plant's pot or a
            stand's feet), its top kept, and each fitted hanging lamp up to the ceiling (the
            view's top edge often cuts it), its bottom kept; an unseen hanging lamp keeps its
            height and hangs from the ceiling: as refinement with ``ground_objects`` will
            hold them (:func:`refine_height_plan`).
        place_unseen: move the objects the target does not show so that the graph's relations
            with the shown ones hold and they do not interpenetrate them
            (:func:`pipeline.post.repair.repair_relations` with the fitted objects pinned, then
            an unseen object that stands on another is settled onto it): the prior put them
            beside its own sample of the seen objects, which the fitted boxes replaced. Then
            each unseen support group that stands where the camera saw through (the fit's
            ``free_points``) takes the nearest place out of sight that overlaps nothing
            (:func:`pipeline.render.lift.hidden_shift`).
    """
    classes = [o.cls for o in graph.objects]
    room = fitted.layout.room_size
    space = None
    free = getattr(fitted, "free_points", None)
    if place_unseen and free is not None and len(free):
        from ..render.lift import FreeSpace

        space = FreeSpace(free, room)
    floor, stacked, hung, ceiling = refine_height_plan(graph, room)
    out = []
    for a in range(boxes_norm.shape[0]):
        start = generator.to_layout(graph, boxes_norm[a], angle_logits[a], room)
        boxes, bins, taken = match_fitted(classes, start.boxes, start.angle_bins, fitted)
        if ground:
            bottoms = {i: 0.0 for i in floor}
            for s, o in stacked:
                bottoms[s] = float(boxes[o, 5])  # supports come first: o is already final
            for i, bottom in bottoms.items():
                if taken[i]:
                    # at least 2 cm tall, or as tall as fitted when thinner (a 1.5 cm rug)
                    thickness = min(0.02, boxes[i, 5] - boxes[i, 2])
                    boxes[i, 2] = min(bottom, boxes[i, 5] - thickness)
            for i in hung:
                if taken[i]:
                    boxes[i, 5] = max(ceiling, boxes[i, 2] + 0.02)
                else:
                    boxes[i, 2], boxes[i, 5] = ceiling - (boxes[i, 5] - boxes[i, 2]), ceiling
        if place_unseen and taken.any() and not taken.all():
            boxes = _place_unseen(boxes, bins, graph, room, taken)
            if space is not None:
                boxes = _hide_unseen(boxes, bins, graph, room, taken, space)
            boxes = _centre_on_seen_supports(boxes, bins, graph, taken)
        out.append(Layout.from_arrays(room, classes, boxes, bins,
                                      [o.attribute for o in graph.objects], clip_to_room=True))
    return out


def match_fitted(classes: Sequence[str], boxes: np.ndarray, bins: np.ndarray, fitted
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``boxes (O, 6)`` and ``bins (O,)`` of a layout of the graph's ``classes`` with each
    object the fit (``fitted``, a :class:`pipeline.render.lift.ExemplarFit`) found replaced by
    its fitted box, and ``taken (O,)`` marking those; new arrays.

    A fitted object goes to the node its instance id names when that node has its class (a
    target rendered from the graph's own layout), else to the nearest unmatched node of its
    class (Hungarian assignment on footprint-centre distance, per class)."""
    from scipy.optimize import linear_sum_assignment

    fit_boxes = np.asarray(fitted.layout.boxes, np.float64)  # (F, 6)
    fit_bins = np.asarray(fitted.layout.angle_bins, np.int64)
    boxes = np.array(boxes, np.float64)
    bins = np.array(bins, np.int64)
    taken = np.zeros(len(classes), bool)
    rest = []
    for f, (cls, src) in enumerate(zip(fitted.layout.classes, fitted.source)):
        if 0 <= src < len(classes) and classes[src] == cls and not taken[src]:
            boxes[src], bins[src], taken[src] = fit_boxes[f], fit_bins[f], True
        else:
            rest.append(f)
    for cls in sorted(set(fitted.layout.classes[f] for f in rest)):
        fs = [f for f in rest if fitted.layout.classes[f] == cls]
        nodes = [i for i, c in enumerate(classes) if c == cls and not taken[i]]
        if not nodes:
            continue
        fc = (fit_boxes[fs, :2] + fit_boxes[fs, 3:5]) / 2
        nc = (boxes[nodes, :2] + boxes[nodes, 3:5]) / 2
        rows, cols = linear_sum_assignment(((fc[:, None] - nc[None]) ** 2).sum(-1))
        for r, c in zip(rows, cols):
            i = nodes[c]
            boxes[i], bins[i], taken[i] = fit_boxes[fs[r]], fit_bins[fs[r]], True
    return boxes, bins, taken


def fitted_box_targets(generator, graph: SceneGraph, z: torch.Tensor, fitted,
                       room_size: Sequence[float], settings: RefineSettings
                       ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """What the box term (``RefineSettings.fit_box_weight``) pulls each attempt's decoded
    boxes to: for the latents ``z`` (A, O, 64), the fitted box of every object the fit found
    (:func:`match_fitted`, matched against that attempt's decode): centres and local sizes
    (A, O, 3) metres, yaws (A, O) radians and a mask (A, O) of the matched objects."""
    classes = [o.cls for o in graph.objects]
    with torch.no_grad():
        centers, sizes, _ = decoded_params(generator, graph, z, room_size, settings)
    decoded = torch.cat([centers - sizes / 2, centers + sizes / 2], -1).double().numpy()
    boxes, bins, masks = [], [], []
    for a in range(z.shape[0]):
        b, n, taken = match_fitted(classes, decoded[a], np.zeros(len(classes), np.int64),
                                   fitted)
        boxes.append(b)
        bins.append(n)
        masks.append(taken)
    b = torch.tensor(np.stack(boxes), dtype=torch.float32)  # (A, O, 6)
    yaw = torch.tensor(np.stack(bins), dtype=torch.float32) * (2 * np.pi / vocab.NUM_ANGLE_BINS)
    return ((b[..., :3] + b[..., 3:]) / 2, b[..., 3:] - b[..., :3], yaw,
            torch.tensor(np.stack(masks)))


BOX_TERM_YAW_WEIGHT = 0.1  # m^2 for a box turned 90 degrees from its fit


def box_term(centers: torch.Tensor, sizes: torch.Tensor, yaw: torch.Tensor, targets
             ) -> torch.Tensor:
    """Mean over the matched objects of the squared centre distance plus the squared size
    difference (m^2) to the fitted boxes ``targets`` (:func:`fitted_box_targets`), plus
    ``BOX_TERM_YAW_WEIGHT * (1 - cos 2 dyaw) / 2`` for the turn away from the fitted yaw (a box
    is the same box half a turn round; the sizes are compared in its own frame, so a quarter
    turn is the farthest); (A,)."""
    t_centers, t_sizes, t_yaw, mask = targets
    err = (((centers - t_centers) ** 2).sum(-1) + ((sizes - t_sizes) ** 2).sum(-1)
           + BOX_TERM_YAW_WEIGHT * (1 - torch.cos(2 * (yaw - t_yaw))) / 2)  # (A, O)
    m = mask.to(err.dtype)
    return (err * m).sum(-1) / m.sum(-1).clamp(min=1)


def _place_unseen(boxes: np.ndarray, bins: np.ndarray, graph: SceneGraph, room,
                  seen: np.ndarray) -> np.ndarray:
    """(O, 6) boxes with the unseen objects (``seen`` (O,) False) moved in plan around the seen
    ones, which stay exactly where they are (see :func:`fitted_start_layouts`)."""
    from ..data.layout import clip_boxes_to_room
    from ..post.repair import repair_relations
    from ..post.settle import settle_supported_objects

    clipped = clip_boxes_to_room(boxes, bins, room)
    clipped[seen] = boxes[seen]
    placed = repair_relations(clipped, bins, graph, room, pinned=seen)
    settled = settle_supported_objects(placed, bins, graph)
    return np.where(seen[:, None], boxes, settled)


def _centre_on_seen_supports(boxes: np.ndarray, bins: np.ndarray, graph: SceneGraph,
                             seen: np.ndarray) -> np.ndarray:
    """(O, 6) boxes with each unseen object that the graph puts "on" a seen one moved in plan
    to the centre of that support's footprint (its height kept: it is already settled there).

    Such an object is usually cut off by the view's edge (a lamp on a night stand by the camera
    wall); where on the support it stands the image cannot say, and the middle is the nearest
    guess on average (fit start, validation targets: 3D IoU 0.4944 -> 0.4971)."""
    out = np.array(boxes, np.float64)
    for a, p, b in graph.relations:
        if p != "on" or not seen[b] or seen[a]:
            continue
        lo, hi = footprint_bounds(out[[a, b]], np.asarray(bins)[[a, b]])
        shift = (lo[1] + hi[1]) / 2 - (lo[0] + hi[0]) / 2  # support centre - object centre
        out[a, 0:2] += shift
        out[a, 3:5] += shift
    return out


def _hide_unseen(boxes: np.ndarray, bins: np.ndarray, graph: SceneGraph, room, seen: np.ndarray,
                 space) -> np.ndarray:
    """(O, 6) boxes with every wholly unseen support group moved out of the seen free space
    (``space``, a :class:`pipeline.render.lift.FreeSpace`), nearest place first; a group with
    no hidden place left stays."""
    from ..post.settle import support_roots
    from ..render.lift import hidden_shift

    out = np.array(boxes, np.float64)
    root = support_roots(graph).tolist()
    groups: dict[int, list[int]] = {}
    for i, r in enumerate(root):
        groups.setdefault(r, []).append(i)
    flat = np.array([o.cls == "rug" for o in graph.objects])  # rugs may lie under anything
    for r, members in groups.items():
        if seen[members].any() or flat[members].all():
            continue
        others = [i for i in range(graph.num_objects) if root[i] != r and not flat[i]]
        blockers = np.zeros((0, 6))
        if others:
            lo, hi = footprint_bounds(out[others], bins[others])
            blockers = np.column_stack([lo, out[others, 2], hi, out[others, 5]])
        shift = hidden_shift(out[members], bins[members], space, blockers, room)
        if shift is not None:
            out[members, 0:2] += shift
            out[members, 3:5] += shift
    return out


def apply_offsets(centers: torch.Tensor, sizes: torch.Tensor, yaw: torch.Tensor,
                  offsets: torch.Tensor | None, size_bounds=None):
    """Decoded boxes moved by per-object offsets (``RefineSettings.box_offsets``), their sizes
    kept inside ``size_bounds``.

    Shapes: centers, sizes (..., O, 3) metres; yaw (..., O); offsets (..., O, 7): centre shift
    (metres), log size factor, yaw shift (radians), None: unchanged; size_bounds: ``(low,
    high)``, each (O, 3) metres (:func:`class_size_bounds`), None: no bounds. The bounds clamp
    the sizes in the forward pass only: the gradient passes straight through, so a side held
    at a bound still feels the image terms and comes back when they ask.
    """
    if offsets is not None:
        centers, sizes, yaw = (centers + offsets[..., :3], sizes * torch.exp(offsets[..., 3:6]),
                               yaw + offsets[..., 6])
    if size_bounds is not None:
        low, high = size_bounds
        clamped = torch.minimum(torch.maximum(sizes, low.to(sizes)), high.to(sizes))
        sizes = sizes + (clamped - sizes).detach()
    return centers, sizes, yaw


def class_size_bounds(generator, graph: SceneGraph, settings: RefineSettings):
    """``(low, high)`` (O, 3) metres: each object's class's plausible range
    (``generator.size_ranges()``, a micrometre inside it), for :func:`apply_offsets`; None
    when ``settings.size_range`` is off or the generator records no ranges."""
    ranges = generator.size_ranges() if settings.size_range and \
        hasattr(generator, "size_ranges") else None
    if not ranges or any(o.cls not in ranges for o in graph.objects):
        return None
    from ..render.lift import RANGE_INSET_M

    low = torch.tensor([ranges[o.cls][0] for o in graph.objects],
                       dtype=torch.float32) + RANGE_INSET_M
    high = torch.tensor([ranges[o.cls][1] for o in graph.objects],
                        dtype=torch.float32) - RANGE_INSET_M
    return low, torch.maximum(high, low)


def refine_height_plan(graph: SceneGraph, room_size: Sequence[float]) -> tuple:
    """:func:`~pipeline.post.settle.height_plan`'s ``(floor, stacked)`` plus ``hung`` (the
    objects that hang from the ceiling: every training room hangs its ceiling and pendant
    lamps with their tops at the ceiling) and the ceiling's height, for
    :func:`ground_objects`."""
    floor, stacked = height_plan(graph)
    return floor, stacked, hanging_objects(graph), float(room_size[2])


def ground_objects(centers: torch.Tensor, sizes: torch.Tensor, plan) -> torch.Tensor:
    """Centres (..., O, 3) with every standing object's bottom on what it stands on.

    ``plan`` is :func:`~pipeline.post.settle.height_plan`'s ``(floor, stacked)``, or
    :func:`refine_height_plan`'s ``(floor, stacked, hung, ceiling)``: floor objects get
    ``z = height / 2``, a stacked object ``z = top of its support + height / 2``, a hung one
    ``z = ceiling - height / 2``; the others keep theirs. Differentiable in both
    inputs; heights still change, only the vertical position is implied. Without it
    refinement lifts night stands and TV stands a few centimetres off the floor to match the
    depth at their outlines (30 validation targets from the fit start at 0.3x rates: 3D IoU
    0.404 -> 0.374 with heights free, 0.412 -> 0.386 grounded).
    """
    floor, stacked = plan[0], plan[1]
    hung, ceiling = (plan[2], plan[3]) if len(plan) > 2 else ((), None)
    if not floor and not stacked and not hung:
        return centers
    z = list(centers[..., 2].unbind(-1))
    h = sizes[..., 2]
    for i in floor:
        z[i] = h[..., i] / 2
    for s, o in stacked:
        z[s] = z[o] + (h[..., o] + h[..., s]) / 2
    for i in hung:
        z[i] = ceiling - h[..., i] / 2
    return torch.cat([centers[..., :2], torch.stack(z, -1)[..., None]], -1)


def offsets_to(layouts: Sequence[Layout], centers: torch.Tensor, sizes: torch.Tensor,
               yaw: torch.Tensor) -> torch.Tensor:
    """(A, O, 7) offsets that move decoded boxes (centers, sizes (A, O, 3), yaw (A, O)) exactly
    onto ``layouts`` (A layouts of the same O objects): the inverse of :func:`apply_offsets`."""
    import math

    boxes = torch.tensor(np.stack([lay.boxes for lay in layouts]), dtype=centers.dtype)
    bins = torch.tensor(np.stack([lay.angle_bins for lay in layouts]), dtype=centers.dtype)
    c = (boxes[..., :3] + boxes[..., 3:]) / 2
    s = (boxes[..., 3:] - boxes[..., :3]).clamp(min=1e-3)
    dyaw = torch.remainder(bins * (2 * math.pi / vocab.NUM_ANGLE_BINS) - yaw + math.pi,
                           2 * math.pi) - math.pi  # the short way round
    return torch.cat([c - centers, torch.log(s / sizes), dyaw[..., None]], -1).detach()


class AttemptDecoders:
    """One decoder copy per attempt, all decoded in one vectorized pass.

    The copies start equal to ``generator``'s decoder (which is never modified) and are stacked:
    every decoder weight of shape ``S`` becomes one leaf tensor of shape ``(A, *S)``
    (:meth:`parameters`), and ``torch.func.vmap`` over ``torch.func.functional_call`` decodes
    attempt ``a`` with slice ``a``. Their gradients are therefore exactly those of A separate
    copies, and an elementwise optimizer (Adam) over the stacks moves each slice as it would
    move that attempt's own copy. With ``train=False`` the weights are shared and frozen: one
    plain batched decode.
    """

    def __init__(self, generator, attempts: int, *, train: bool):
        self._gen = decoder_copy(generator)
        self.train = train
        module = _decoder_module(self._gen)
        for p in module.parameters():
            p.requires_grad_(False)
        self._wrapper = _DecodeCall(module, self._gen)
        self._stacked = {}
        if train:
            for name, p in self._wrapper.named_parameters():
                self._stacked[name] = p.detach()[None].repeat(
                    (attempts,) + (1,) * p.dim()).clone().requires_grad_(True)

    def parameters(self) -> list[torch.Tensor]:
        """The stacked (A, ...) decoder weights (empty with ``train=False``)."""
        return list(self._stacked.values())

    def replace_parameters(self, replacements: dict) -> None:
        """Swap stacked weights for others (``{old: new}``, e.g. their rows of the attempts
        still running, :func:`keep_optimizer_rows`)."""
        self._stacked = {k: replacements.get(v, v) for k, v in self._stacked.items()}

    def __call__(self, graph: SceneGraph, z: torch.Tensor, room_size: Sequence[float],
                 settings: RefineSettings):
        """Decode ``z`` (A, O, 64), row a with copy a: centres, sizes (A, O, 3) metres and yaw
        (A, O) (:func:`decoded_params`)."""
        if not self.train:
            return decoded_params(self._gen, graph, z, room_size, settings)
        from torch.func import functional_call, vmap

        params = self._stacked
        self._wrapper.bind(graph, room_size)
        if z.shape[0] == 1:  # one copy: a plain call (vmap's per-op overhead doubles its cost)
            boxes, logits = functional_call(self._wrapper, {k: v[0] for k, v in params.items()},
                                            (z[0],))
            boxes, logits = boxes[None], logits[None]
        else:
            boxes, logits = vmap(lambda p, zz: functional_call(self._wrapper, p, (zz,)))(params, z)
        centers, sizes = boxes_to_metric(boxes.to(torch.float32), room_size, settings.min_size_m)
        return centers, sizes, circular_soft_argmax(logits.to(torch.float32),
                                                    settings.yaw_temperature)


class _DecodeCall(torch.nn.Module):
    """``forward(z (O, 64)) -> generator.decode(graph, z, room_size)``, with the decoder module
    registered as a child so that ``functional_call`` can swap its weights."""

    def __init__(self, decoder: torch.nn.Module, generator):
        super().__init__()
        self.decoder = decoder
        self._generator = [generator]  # a list: not a registered submodule
        self._args = None

    def bind(self, graph, room_size) -> None:
        self._args = (graph, room_size)

    def forward(self, z):
        graph, room_size = self._args
        return self._generator[0].decode(graph, z, room_size)


def _decoder_module(generator) -> torch.nn.Module:
    """The nn.Module that owns the decoder weights of a generator."""
    for owner in (generator, getattr(generator, "model", None)):
        module = getattr(owner, "decoder", None)
        if isinstance(module, torch.nn.Module):
            return module
    raise TypeError("refine: the generator exposes no decoder module")


def decoder_copy(generator):
    """A per-attempt deep copy of the generator (so decoder updates never touch the caller's),
    in eval mode (batch-norm running statistics; a single room is no batch)."""
    clone = copy.deepcopy(generator)
    for obj in (clone, getattr(clone, "model", None)):
        if isinstance(obj, torch.nn.Module):
            obj.eval()
    return clone


def point_warmup(generator, graph: SceneGraph, z: torch.Tensor, points: TargetPoints,
                 settings: RefineSettings, room_size: Sequence[float],
                 offsets: torch.Tensor | None = None, box_targets=None, size_bounds=None
                 ) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Latent codes ``z`` (A, O, 64) moved by ``settings.point_warmup_steps`` Adam steps on
    ``alpha * size L1 + point term`` (no render): new ``(z (A, O, 64), offsets)``.

    With ``box_targets`` (:func:`fitted_box_targets`) the loss adds ``fit_box_weight`` times
    the box term (:func:`box_term`), and the box ``offsets`` (A, O, 7; :func:`apply_offsets`)
    move too, at ``settings.point_warmup_lr_offsets``, with the boxes grounded as refinement
    grounds them; else the offsets are returned as given. The decoder is a frozen copy of
    ``generator``'s (no weight gradients: half the backward cost), and all A attempts decode
    in one batched pass; their losses are summed, and Adam is elementwise, so each attempt
    moves exactly as it would alone.
    """
    frozen = decoder_copy(generator)
    for p in decoder_parameters(frozen):
        p.requires_grad_(False)
    object_classes = object_class_indices(graph)
    with torch.no_grad():
        _, start_sizes, _ = decoded_params(frozen, graph, z, room_size, settings)  # (A, O, 3)
    latents = torch.nn.Parameter(z.detach().clone())
    groups = [{"params": [latents], "lr": settings.point_warmup_lr}]
    moving, plan = None, ((), ())
    if box_targets is not None and offsets is not None and settings.point_warmup_lr_offsets > 0:
        moving = torch.nn.Parameter(offsets.detach().clone())
        groups.append({"params": [moving], "lr": settings.point_warmup_lr_offsets})
        if settings.ground_objects:
            plan = refine_height_plan(graph, room_size)
    optimizer = adam(groups)
    for _ in range(settings.point_warmup_steps):
        centers, sizes, yaw = apply_offsets(
            *decoded_params(frozen, graph, latents, room_size, settings), moving, size_bounds)
        centers = ground_objects(centers, sizes, plan)
        loss = (settings.alpha * size_l1(sizes, start_sizes)  # (A,) each
                + point_box_terms(points, centers, sizes, yaw, object_classes))
        if box_targets is not None:
            loss = loss + settings.fit_box_weight * box_term(centers, sizes, yaw, box_targets)
        optimizer.zero_grad(set_to_none=True)
        loss.sum().backward()
        optimizer.step()
    return latents.detach(), (offsets if moving is None else moving.detach())


def keep_optimizer_rows(optimizer: Adam, rows: Sequence[int]) -> dict:
    """Cut every parameter of ``optimizer`` (each stacked over attempts, (A, ...)) and its
    Adam state to the given attempt rows, in place; returns ``{old parameter: new}``.

    Adam is elementwise, so the kept rows then move exactly as before, while the backward
    pass and the optimizer step no longer touch the rows of attempts that stopped (with them
    kept, every step spent a full-size zero gradient and an Adam update on each)."""
    index = torch.as_tensor(list(rows), dtype=torch.long)
    replaced = {}
    for group in optimizer.param_groups:
        kept = []
        for old in group["params"]:
            new = old.detach()[index].clone().requires_grad_(old.requires_grad)
            if isinstance(old, torch.nn.Parameter):
                new = torch.nn.Parameter(new, requires_grad=old.requires_grad)
            state = optimizer.state.pop(old, None)
            if state:  # per-weight moments are cut too; the scalar step count is shared
                optimizer.state[new] = {k: v[index].clone() if torch.is_tensor(v) and v.dim() else v
                                        for k, v in state.items()}
            replaced[old] = new
            kept.append(new)
        group["params"] = kept
    return replaced


def adam(groups, lr_factor=None) -> Adam:
    """Adam with the fused kernel (one pass over all 1.4 M decoder weights: 1.5 ms a step on a
    CPU core instead of 6.5 ms for the per-tensor loop) and the schedule ``lr_factor(t)``
    (:class:`pipeline.refine.adam.Adam`)."""
    return Adam(groups, lr_factor=lr_factor)


def decoder_parameters(generator) -> list[torch.nn.Parameter]:
    if hasattr(generator, "decoder_parameters"):
        return list(generator.decoder_parameters())
    if hasattr(generator, "decoder"):
        return list(generator.decoder.parameters())
    if hasattr(generator, "model") and hasattr(generator.model, "decoder"):
        return list(generator.model.decoder.parameters())
    raise TypeError("refine: the generator exposes no decoder parameters")


