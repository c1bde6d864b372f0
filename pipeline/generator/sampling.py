"""Sampling layouts from a trained checkpoint: :class:`LayoutGenerator`.

``LayoutGenerator.load(path)`` rebuilds the network from a self-describing checkpoint
(:mod:`.checkpoint`) after checking that its vocabulary is this code's. Then:

* ``sample(graph, n, seed)`` -> n :class:`~pipeline.layout.Layout` (one batched forward pass);
* ``prior_sample(graph, n, seed)`` -> latents ``(n, O, 64)``;
* ``decode(graph, z, room_size)`` -> room-normalized boxes and angle log-probabilities,
  differentiable in ``z`` and the decoder weights (the refinement stage uses it);
* ``encode(graph, layout)`` -> the posterior ``(mu, logvar)`` of a layout (3D-SLN only);
* ``interpolate(graph, z_a, z_b, steps)`` -> layouts along the straight line between two latents.

Priors: ``"fitted"`` (default, as the authors): the Gaussian with the mean and full covariance of
the encoder means over training rooms, stored in the checkpoint; ``"normal"``: N(0, I);
``"zero"``: the latent at zero. For a GCN checkpoint the "fitted" prior is the point mass at zero
noise (the deterministic GCN) and ``"normal"`` is GCN+noise (see :mod:`.model`).

Room size: given (metres, applies to all samples) or, when None, drawn per sample from the
training room sizes stored in the checkpoint, with the same seed, among the rooms big enough for
the graph's furniture (``max_floor_occupancy``: training rooms of twenty objects are large, and
a crowded graph in a small room cannot be laid out without collisions). The network always works in
room-normalized units; layouts come back in metres via
``Layout.from_arrays(..., normalized=True, clip_to_room=True)``.

The generator keeps its network in eval mode (BatchNorm uses its running statistics), so a
single graph decodes the same way as in a batch. It never selects a torch device itself.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from ..data.layout import Layout, clip_boxes_to_room, denormalize_boxes, layouts_from_arrays
from ..errors import InputError, check_device, short_repr
from ..graph import vocab
from ..graph.scene_graph import SceneGraph
from ..post.repair import post_process_batch, post_process_turning
from ..post.settle import align_carried_yaws_batch, make_room_on_supports_batch
from ..post.walls import backs_to_walls_batch
from .checkpoint import DEFAULT_CHECKPOINT, load_checkpoint_file, model_from_checkpoint
from .model import GraphBatch, LayoutModel, collate, fit_boxes_to_room, sanitize_boxes
from .prior import autocast, covariance_factor, sample_prior

PRIORS = ("fitted", "normal", "zero")

# Classes that take no floor area of their own (see LayoutGenerator.floor_footprint_m2).
_OFF_THE_FLOOR = frozenset({"rug"}) | vocab.HANGING_CLASSES

# Default LayoutGenerator.max_floor_occupancy: about the 95th percentile, over training rooms,
# of the share of the floor their standing furniture covers at median class sizes (0.47).
DEFAULT_MAX_FLOOR_OCCUPANCY = 0.45


def _as_graph(graph) -> SceneGraph:
    if isinstance(graph, SceneGraph):
        return graph
    if isinstance(graph, dict):
        return SceneGraph.from_json(graph)
    raise InputError(f"expected a SceneGraph or its JSON dict, got {type(graph).__name__}")


def _check_room_size(room_size) -> tuple[float, float, float]:
    try:
        size = tuple(float(v) for v in room_size)
    except (TypeError, ValueError):
        size = ()
    if len(size) != 3 or not all(math.isfinite(v) and v > 0 for v in size):
        raise InputError(f"room_size must be three positive numbers (X, Y, Z) in metres, got "
                         f"{room_size!r}")
    return size  # type: ignore[return-value]


class LayoutGenerator:
    """A trained 3D-SLN (or GCN) with its prior and data statistics.

    Args:
        model: the network (kept in eval mode).
        prior_mean: (64,) and prior_cov: (64, 64) of the fitted prior.
        room_sizes: (K, 3) training room sizes in metres.
        meta: the checkpoint's other entries (``iterations``, ``validation``, ...).
        precision: ``"float32"`` or ``"bfloat16"`` for the graph convolutions of ``sample``
            (``decode`` always runs float32 so that refinement gradients are exact).
        settle_supports: set objects down in the Layouts that ``sample``/``sample_batch``/
            ``to_layout`` return: standing objects on the floor (before the repair) and
            objects that the graph puts ``on`` another onto it (after it;
            :mod:`pipeline.post.settle`); ``decode`` is never affected.
        repair_relations: before settling, nudge boxes in plan until near-miss relations of
            the graph hold (:mod:`pipeline.post.repair`); ``decode`` is never affected.
        max_floor_occupancy: when ``sample`` draws the room, the largest share of its floor
            that the graph's standing furniture may cover at median class sizes (a room too
            small is drawn again, see :meth:`_room_sizes`); None draws any training room.
        refit_crowded: let the repair turn elongated furniture of a layout it cannot otherwise
            free of collisions by 90 degrees, and make it smaller in plan, down to
            :meth:`plan_size_floor` (inside the class's plausible range; metric box coding
            only); with ``repair_relations`` only
            (:func:`~pipeline.post.repair.post_process_turning`).
        backs_to_walls: last, slide wall furniture (beds, wardrobes, desks...) that stops short
            of the wall behind it back to that wall, with what stands on it and what touches
            it, where the move keeps every relation that held, collides nothing new and stays
            in the room (:mod:`pipeline.post.walls`); with ``repair_relations`` only.
    """

    def __init__(self, model: LayoutModel, *, prior_mean: torch.Tensor, prior_cov: torch.Tensor,
                 room_sizes: torch.Tensor, meta: dict | None = None, precision: str = "float32",
                 settle_supports: bool = True, repair_relations: bool = True,
                 max_floor_occupancy: float | None = DEFAULT_MAX_FLOOR_OCCUPANCY,
                 refit_crowded: bool = True, backs_to_walls: bool = True):
        if precision not in ("float32", "bfloat16"):
            raise InputError(f"precision: use 'float32' or 'bfloat16', got {precision!r}")
        self.model = model.eval()
        self.device = next(model.parameters()).device
        self.prior_mean = prior_mean.to(torch.float64)
        self.prior_cov = prior_cov.to(torch.float64)
        self._prior_factor = covariance_factor(self.prior_cov)
        self.room_sizes = torch.as_tensor(room_sizes, dtype=torch.float32).reshape(-1, 3)
        self.meta = dict(meta or {})
        self.precision = precision
        self.settle_supports = bool(settle_supports)
        self.repair_relations = bool(repair_relations)
        if max_floor_occupancy is not None and not (
                isinstance(max_floor_occupancy, (int, float))
                and not isinstance(max_floor_occupancy, bool) and 0 < max_floor_occupancy <= 1):
            raise InputError(f"max_floor_occupancy: a share of the floor in (0, 1] or None, got "
                             f"{max_floor_occupancy!r}")
        self.max_floor_occupancy = max_floor_occupancy
        self.refit_crowded = bool(refit_crowded)
        self.backs_to_walls = bool(backs_to_walls)

    # -------------------------------------------------------------------------- loading
    @classmethod
    def load(cls, path=DEFAULT_CHECKPOINT, device: str | torch.device = "cpu",
             precision: str = "float32", settle_supports: bool = True,
             repair_relations: bool = True,
             max_floor_occupancy: float | None = DEFAULT_MAX_FLOOR_OCCUPANCY,
             refit_crowded: bool = True, backs_to_walls: bool = True) -> "LayoutGenerator":
        """Load a checkpoint; InputError when it is missing, foreign or of another vocabulary."""
        ckpt = load_checkpoint_file(path)
        model = model_from_checkpoint(ckpt, source=str(path)).to(device)
        prior = ckpt["prior"]
        meta = {k: v for k, v in ckpt.items() if k not in ("state_dict", "prior", "room_sizes")}
        meta["path"] = str(path)
        return cls(model, prior_mean=prior["mean"], prior_cov=prior["cov"],
                   room_sizes=ckpt["room_sizes"], meta=meta, precision=precision,
                   settle_supports=settle_supports, repair_relations=repair_relations,
                   max_floor_occupancy=max_floor_occupancy, refit_crowded=refit_crowded,
                   backs_to_walls=backs_to_walls)

    @property
    def kind(self) -> str:
        return self.model.cfg.kind

    @property
    def latent_dim(self) -> int:
        return self.model.cfg.latent_dim

    def decoder_parameters(self):
        return self.model.decoder.parameters()

    def typical_sizes(self) -> dict[str, tuple[float, float, float]]:
        """Per class, the median training size ``(width, depth, height)`` in metres that the
        metric box coding is relative to; empty for a checkpoint with room-normalized boxes."""
        if not self.model.metric:
            return {}
        median = self.model.size_log_median.detach().double().exp().cpu().numpy()  # (C, 3)
        return {cls: tuple(float(v) for v in median[k])
                for k, cls in enumerate(vocab.OBJECT_CLASSES)}

    def size_ranges(self) -> dict[str, tuple[tuple[float, ...], tuple[float, ...]]]:
        """Per class seen in training, its plausible ``(low, high)`` local (width, depth,
        height) in metres (the training range, :func:`pipeline.data.sizes.class_size_ranges`);
        empty for a checkpoint with room-normalized boxes."""
        if not self.model.metric:
            return {}
        recorded = self.meta.get("size_ranges")
        if recorded:  # the training range itself (the buffers hold it as float32 logs, which
            # put a side clamped to the range's top up to 0.03 % over it)
            return {cls: (tuple(float(v) for v in r["low"]), tuple(float(v) for v in r["high"]))
                    for cls, r in recorded.items()}
        low = self.model.size_log_low.detach().double().exp().cpu().numpy()  # (C, 3)
        high = self.model.size_log_high.detach().double().exp().cpu().numpy()
        return {cls: (tuple(float(v) for v in low[k]), tuple(float(v) for v in high[k]))
                for k, cls in enumerate(vocab.OBJECT_CLASSES) if k > 0 and high[k].max() < 10}

    def plan_size_floor(self) -> np.ndarray | None:
        """``(num_classes, 2)`` the smallest local width and depth (metres) the repair may
        shrink an object of each class to: the geometric mean of the class's median training
        size and the low end of its plausible range (a 0.50 m night stand to 0.42 m, a
        1.65 x 2.08 m double bed to 1.45 x 1.92 m); infinite for classes never seen. None for
        a checkpoint with room-normalized boxes."""
        if not self.model.metric:
            return None
        median = self.model.size_log_median.detach().double().cpu()  # (C, 3) log metres
        low = self.model.size_log_low.detach().double().cpu()
        high = self.model.size_log_high.detach().double().cpu()
        floor = ((median + low) / 2).exp()[:, :2].numpy()  # (C, 2)
        seen = (high.exp() < 10).all(1).numpy()
        seen[0] = False  # the room node's class
        return np.where(seen[:, None], floor, np.inf)

    # ------------------------------------------------------------------------- helpers
    def floor_footprint_m2(self, graph: SceneGraph) -> float:
        """Floor area (m^2) that ``graph``'s standing furniture takes at its classes' median
        training sizes: rugs, hanging lamps and objects the graph puts ``on`` or ``inside``
        another are left out. 0.0 for a checkpoint with room-normalized boxes."""
        typical = self.typical_sizes()
        if not typical:
            return 0.0
        carried = {s for s, p, _ in graph.relations if p in ("on", "inside")}
        return float(sum(typical[o.cls][0] * typical[o.cls][1]
                         for k, o in enumerate(graph.objects)
                         if k not in carried and o.cls not in _OFF_THE_FLOOR))

    def floor_share(self, graph: SceneGraph, room_size) -> float:
        """Share of the floor of a room ``(X, Y, Z)`` that ``graph``'s standing furniture
        takes at median class sizes (:meth:`floor_footprint_m2`); 0.0 for a checkpoint with
        room-normalized boxes."""
        x, y, _ = _check_room_size(room_size)
        return self.floor_footprint_m2(_as_graph(graph)) / (x * y)

    def room_warning(self, graph: SceneGraph, room_size) -> str | None:
        """A one-line warning when a given room is too small for ``graph``: its standing
        furniture would cover more of the floor than :attr:`max_floor_occupancy` (rooms
        ``sample`` draws are kept under it); None otherwise, or without a limit."""
        if self.max_floor_occupancy is None:
            return None
        share = self.floor_share(graph, room_size)
        if share <= self.max_floor_occupancy:
            return None
        x, y, _ = _check_room_size(room_size)
        need = self.floor_footprint_m2(_as_graph(graph)) / self.max_floor_occupancy
        return (f"the room {x:g} x {y:g} m is small for this graph: its standing furniture at "
                f"typical sizes covers {share:.0%} of the floor (drawn rooms keep under "
                f"{self.max_floor_occupancy:.0%}), so expect objects in each other or shrunk; "
                f"give a floor of at least {need:.1f} m^2, or leave the room size out")

    def _room_sizes(self, n: int, seed: int, room_size, graph: SceneGraph | None = None
                    ) -> list[tuple[float, float, float]]:
        """``n`` room sizes: ``room_size`` n times, or drawn from the training rooms.

        With ``graph`` and ``max_floor_occupancy``, a drawn room in which the graph's standing
        furniture (:meth:`floor_footprint_m2`) would cover more than that share of the floor
        is drawn again among the rooms where it does not (the largest rooms when none does),
        so a 20-object graph does not get a 3 x 3 m room; rooms that fit are kept as drawn.
        """
        if room_size is not None:
            return [_check_room_size(room_size)] * n
        rng = np.random.default_rng([int(seed), 7])
        idx = rng.integers(len(self.room_sizes), size=n)
        if graph is not None and self.max_floor_occupancy is not None:
            area = (self.room_sizes[:, 0] * self.room_sizes[:, 1]).double().numpy()  # (K,)
            fits = area * self.max_floor_occupancy >= self.floor_footprint_m2(graph)  # (K,)
            if not fits.all():
                roomy = np.flatnonzero(fits)
                if not len(roomy):  # larger than every training room: the largest ones
                    roomy = np.argsort(area)[-max(1, len(area) // 100):]
                redraw = rng.integers(len(roomy), size=n)
                idx = np.where(fits[idx], idx, roomy[redraw])
        return [tuple(float(v) for v in self.room_sizes[i]) for i in idx]

    def _batch(self, graphs: Sequence[SceneGraph], room_sizes) -> GraphBatch:
        return collate(graphs, room_sizes, device=self.device)

    def _check_prior(self, prior: str) -> None:
        if prior not in PRIORS:
            raise InputError(f"prior: unknown prior {prior!r}; use one of {PRIORS}")

    def _scatter_z(self, batch: GraphBatch, z: torch.Tensor) -> torch.Tensor:
        """Object latents (sum O_g, 64) -> node latents (N, 64) with zero rows on room nodes."""
        full = torch.zeros(batch.classes.shape[0], self.latent_dim, dtype=z.dtype, device=z.device)
        return full.index_put((batch.object_mask.nonzero()[:, 0],), z)

    def to_layout(self, graph: SceneGraph, boxes_norm, angle_logits, room_size) -> Layout:
        """One Layout from decoded ``boxes_norm (O, 6)`` and ``angle_logits (O, 24)``."""
        b = torch.as_tensor(boxes_norm).detach().float().cpu().numpy()
        bins = torch.as_tensor(angle_logits).detach().argmax(-1).cpu().numpy()
        return self._layouts([graph], b, bins, [room_size])[0]

    def _layouts(self, graphs: Sequence[SceneGraph], b: np.ndarray, bins: np.ndarray,
                 sizes) -> list[Layout]:
        """Delivered Layouts of a batch: ``b (M, 6)`` float32 room-normalized boxes and
        ``bins (M,)`` of all graphs' objects, graph after graph; sizes: G rooms.

        Each layout comes out as if processed alone (sanitize, denormalize, carried objects
        turned parallel to their supports where they fit better so, supports too small for
        what stands on them grown and carried objects shrunk within their ranges, shrink to
        fit, repair, settle, clip): every step but repair and settle works row by row, so all run
        once on all M rows, each row with its own room
        (:func:`~pipeline.post.repair.post_process_batch`).
        """
        counts = [g.num_objects for g in graphs]
        room = np.repeat(np.asarray(sizes, dtype=np.float64).reshape(-1, 3), counts, axis=0)
        if self.model.cfg.box_coding == "room":
            # The paper's coding can emit inverted or flat boxes; the metric coding cannot
            # (sizes are exponentials), and a room-relative minimum side would make a 1 cm rug
            # 3 cm thick.
            b = sanitize_boxes(b, self.model.cfg.min_box_side)
        b = np.asarray(b, dtype=np.float64) * np.concatenate([room, room], 1)  # denormalized
        if self.settle_supports:
            # a television at a quarter turn to its stand would otherwise be shrunk to fit it,
            # and one on a night stand shrunk out of its range
            bins = align_carried_yaws_batch(b, bins, graphs)
            ranges = self.size_ranges()
            if ranges:
                b = make_room_on_supports_batch(b, bins, graphs, ranges)
        b = fit_boxes_to_room(b, bins, room)
        if self.repair_relations and self.refit_crowded:
            b, bins = post_process_turning(b, bins, graphs, sizes, settle=self.settle_supports,
                                           size_floor=self.plan_size_floor())
        else:
            b = post_process_batch(b, bins, graphs, sizes, repair=self.repair_relations,
                                   settle=self.settle_supports)
        # Layout.from_arrays(clip_to_room=True) clips first: done here for all rows at once.
        b = clip_boxes_to_room(b, bins, room)
        if self.repair_relations and self.backs_to_walls:
            b = backs_to_walls_batch(b, bins, graphs, sizes)
        return layouts_from_arrays(sizes, [[o.cls for o in g.objects] for g in graphs], b, bins,
                                   [[o.attribute for o in g.objects] for g in graphs])

    def to_raw_layout(self, graph: SceneGraph, boxes_norm, angle_logits, room_size) -> Layout:
        """The decoder's own output as a Layout: denormalized, nothing else (no shrink, clip,
        repair or settle; only a box the paper's coding emits inverted is sorted).

        Such a layout may leave the room or interpenetrate; it is built without validation, so
        read it back with care (commands that load layouts refuse boxes outside the room).
        """
        b = torch.as_tensor(boxes_norm).detach().float().cpu().numpy()
        if self.model.cfg.box_coding == "room":
            b = sanitize_boxes(b, 0.0)
        bins = torch.as_tensor(angle_logits).detach().argmax(-1).cpu().numpy()
        return Layout.unchecked(room_size, [o.cls for o in graph.objects],
                                denormalize_boxes(b, room_size), bins,
                                [o.attribute for o in graph.objects])

    # ---------------------------------------------------------------------------- API
    def prior_sample(self, graph, n: int, seed: int, *, prior: str = "fitted") -> torch.Tensor:
        """Latents ``(n, O, 64)`` from the prior, seeded."""
        graph = _as_graph(graph)
        self._check_prior(prior)
        if not isinstance(n, int) or n < 1:
            raise InputError(f"n: need a positive number of samples, got {n!r}")
        gen = torch.Generator().manual_seed(int(seed))
        z = sample_prior(n * graph.num_objects, self.latent_dim, gen, prior,
                         self.prior_mean, self._prior_factor, self.device)
        return z.reshape(n, graph.num_objects, self.latent_dim)

    def decode(self, graph, z: torch.Tensor, room_size) -> tuple[torch.Tensor, torch.Tensor]:
        """Decode latents; differentiable in ``z`` and the decoder weights.

        Args:
            graph: the scene graph (O objects). z: ``(O, 64)`` or ``(S, O, 64)``.
            room_size: ``(X, Y, Z)`` metres (one for all S).
        Returns:
            boxes_norm: ``(O, 6)`` or ``(S, O, 6)`` room-normalized boxes (raw network output).
            angle_logits: ``(O, 24)`` or ``(S, O, 24)`` angle log-probabilities.
        """
        graph = _as_graph(graph)
        size = _check_room_size(room_size)
        single = z.dim() == 2
        zz = z[None] if single else z
        if zz.dim() != 3 or zz.shape[1:] != (graph.num_objects, self.latent_dim):
            raise InputError(f"decode: z must be (O, {self.latent_dim}) or (S, O, "
                             f"{self.latent_dim}) with O = {graph.num_objects}, got "
                             f"{tuple(z.shape)}")
        s = zz.shape[0]
        zz = zz.to(self.device)
        batch = self._batch([graph] * s, [size] * s)
        self.model.eval()
        boxes, logp = self.model.decode(batch, self._scatter_z(batch, zz.reshape(-1, self.latent_dim)))
        obj = batch.object_mask
        boxes = boxes[obj].reshape(s, graph.num_objects, 6)
        logp = logp[obj].reshape(s, graph.num_objects, -1)
        return (boxes[0], logp[0]) if single else (boxes, logp)

    def encode(self, graph, layout: Layout) -> tuple[torch.Tensor, torch.Tensor]:
        """Posterior ``(mu, logvar)``, each ``(O, 64)``, of ``layout`` under ``graph``."""
        graph = _as_graph(graph)
        if [o.cls for o in layout.objects] != [o.cls for o in graph.objects]:
            raise InputError("encode: the layout's objects must be the graph's objects in the same "
                             f"order; got {layout.classes} vs {[o.cls for o in graph.objects]}")
        batch = collate([graph], [layout.room_size], [layout], device=self.device)
        self.model.eval()
        mu, logvar = self.model.encode(batch)
        obj = batch.object_mask
        return mu[obj], logvar[obj]

    @torch.no_grad()
    def sample(self, graph, n: int, seed: int, *, prior: str = "fitted",
               room_size=None, raw: bool = False) -> list[Layout]:
        """``n`` layouts of ``graph``; same arguments, same layouts.

        ``raw``: the decoder's output only (:meth:`to_raw_layout`), no post-processing.
        """
        graph = _as_graph(graph)
        z = self.prior_sample(graph, n, seed, prior=prior)  # (n, O, 64)
        return self.sample_batch([graph] * n, z, self._room_sizes(n, seed, room_size, graph),
                                 raw=raw)

    @torch.no_grad()
    def sample_batch(self, graphs: Sequence[SceneGraph], z: torch.Tensor | Sequence[torch.Tensor],
                     room_sizes: Sequence[Sequence[float]], *, raw: bool = False) -> list[Layout]:
        """Decode many graphs in one pass: ``z`` is a list of ``(O_g, 64)`` (or stacked)."""
        graphs = [_as_graph(g) for g in graphs]
        sizes = [_check_room_size(r) for r in room_sizes]
        boxes, logp, batch = self.decode_batch(graphs, z, sizes)
        if raw:
            bg, lg = batch.split_objects(boxes), batch.split_objects(logp)
            return [self.to_raw_layout(g, b, a, r) for g, b, a, r in zip(graphs, bg, lg, sizes)]
        # One conversion to numpy for the whole batch rather than a few torch calls per graph
        # (argmax works row by row, so the bins are those of each graph's own rows).
        obj = batch.object_mask
        return self._layouts(graphs, boxes[obj].cpu().numpy(), logp[obj].argmax(-1).cpu().numpy(),
                             sizes)

    @torch.no_grad()
    def decode_batch(self, graphs: Sequence[SceneGraph], z, room_sizes):
        """Raw decoder outputs for many graphs: boxes (N, 6), log-probs (N, 24), the batch."""
        batch = self._batch(graphs, room_sizes)
        zz = torch.cat([t.reshape(-1, self.latent_dim) for t in z]) if isinstance(z, (list, tuple)) \
            else z.reshape(-1, self.latent_dim)
        if zz.shape[0] != int(batch.object_mask.sum()):
            raise InputError(f"z holds {zz.shape[0]} latents but the graphs have "
                             f"{int(batch.object_mask.sum())} objects")
        self.model.eval()
        with autocast(self.precision, self.device):
            boxes, logp = self.model.decode(batch, self._scatter_z(batch, zz.to(self.device)))
        return boxes.float(), logp.float(), batch

    @torch.no_grad()
    def interpolate(self, graph, z_a: torch.Tensor, z_b: torch.Tensor, steps: int, *,
                    room_size=None, seed: int = 0) -> list[Layout]:
        """Layouts decoded at ``steps`` evenly spaced points from ``z_a`` to ``z_b`` (both (O, 64))."""
        graph = _as_graph(graph)
        if not isinstance(steps, int) or steps < 2:
            raise InputError(f"interpolate: steps must be an integer >= 2, got {steps!r}")
        shape = (graph.num_objects, self.latent_dim)
        if tuple(z_a.shape) != shape or tuple(z_b.shape) != shape:
            raise InputError(f"interpolate: z_a and z_b must both be {shape}, got "
                             f"{tuple(z_a.shape)} and {tuple(z_b.shape)}")
        t = torch.linspace(0, 1, steps, dtype=z_a.dtype)[:, None, None]
        z = (1 - t) * z_a[None] + t * z_b[None]  # (steps, O, 64)
        size = self._room_sizes(1, seed, room_size, graph)[0]
        return self.sample_batch([graph] * steps, z, [size] * steps)


def load_generator(checkpoint: str | Path | None = None, device: str | torch.device = "cpu", *,
                   kind: str | None = None) -> LayoutGenerator:
    """:meth:`LayoutGenerator.load` with every failure turned into a one-line InputError.

    Args:
        checkpoint: the checkpoint file (default: the shipped ``scenes/checkpoints/sln.pt``).
        device: torch device of the network.
        kind: ``"sln"`` or ``"gcn"`` to require that model (refinement needs ``"sln"``).
    """
    path = Path(checkpoint) if checkpoint is not None else DEFAULT_CHECKPOINT
    check_device(device, "device")
    try:
        is_file, exists = path.is_file(), path.exists()
    except OSError as exc:  # e.g. a name too long
        raise InputError(f"cannot read checkpoint {short_repr(str(path))}: "
                         f"{exc.strerror or exc}") from None
    if not is_file:
        kind = ("does not exist" if not exists else "is a folder" if path.is_dir()
                else "is not a regular file (a device, pipe or socket)")
        raise InputError(f"checkpoint {str(path)!r} {kind}; pass --checkpoint PATH (the "
                         "shipped one is scenes/checkpoints/sln.pt)")
    try:
        gen = LayoutGenerator.load(path, device=device)
    except InputError as exc:
        if str(path) in str(exc):
            raise
        raise InputError(f"checkpoint {str(path)!r}: {exc}") from None
    except Exception as exc:  # torch.load of a foreign or truncated file raises many kinds
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise InputError(f"cannot load checkpoint {str(path)!r} ({first}); pass a checkpoint "
                         "written by `python -m pipeline train`") from None
    if kind is not None and gen.kind != kind:
        name = {"sln": "3D-SLN", "gcn": "GCN"}.get(kind, kind)
        raise InputError(f"checkpoint {str(path)!r} is a {gen.kind!r} model; this needs a "
                         f"{name} checkpoint (scenes/checkpoints/{kind}.pt)")
    return gen
