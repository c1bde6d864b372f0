"""Layout methods compared in the evaluation: the paper's baselines and adapters for the models.

Every method turns a scene graph (plus, for the two reference baselines, its ground-truth layout)
into S proposals, returned as :class:`Proposals`: the raw boxes the method proposed (which may
leave the room) and the delivered boxes a user receives (for the baselines the same boxes
translated back into the room, as ``Layout.from_arrays(clip_to_room=True)`` does; for a trained
generator the layouts of its own ``sample``, after its post-processing).
:mod:`pipeline.apps.evaluate` says which metric uses which.

* :class:`RandomLayouts` (paper: "Random"): ground-truth sizes; angle bins uniform in 0..23;
  each box centre uniform on every axis over the positions where the box, at its drawn
  rotation, fits in the room (centred on an axis where it cannot fit, e.g. a long rug turned
  45 degrees in a narrow room).
* :class:`PerturbedLayouts` (paper: "Perturbed"): ground-truth boxes with N(0, 0.1) added to the
  room-normalized centre on all three axes, and the angle bin plus round(N(0, 3)) taken modulo
  24. The paper says "a variance of 0.1" but its STD (position) column reads 0.100, so 0.1 is
  used as the standard deviation. The rotation noise wraps around (bin -1 is bin 23).
* :class:`GeneratorLayouts`: a trained :class:`pipeline.generator.sampling.LayoutGenerator` (3D-SLN with
  its fitted prior; the GCN checkpoint with zero in its noise slot for "GCN" and N(0, 1) noise
  for "GCN+noise", see :mod:`pipeline.generator.model`). The graph and the ground-truth room size are all it
  sees.

All methods are seeded: same graph, same reference, same seed, same proposals.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from ..graph import vocab
from ..data.layout import Layout, clip_boxes_to_room, footprint_bounds, normalize_boxes
from ..graph.scene_graph import SceneGraph


@dataclass(frozen=True)
class Proposals:
    """S proposals of one method for one graph.

    Members:
        room_size: (3,) metres.
        classes, attributes: the O objects (graph order).
        raw_boxes: (S, O, 6) boxes in metres as proposed (possibly partly outside the room).
        angle_bins: (S, O) int64 yaw bins as proposed.
        delivered_boxes: (S, O, 6) what a user receives: for the baselines the raw boxes
            translated into the room (:func:`pipeline.data.layout.clip_boxes_to_room`); for a
            generator the boxes of the layouts its ``sample`` returns (its post-processing:
            shrink to fit, repair near-miss relations, settle objects onto their supports,
            clip). Kept as arrays, not
            :class:`Layout` objects, because a baseline's box whose rotated footprint is larger
            than the room cannot be made valid and must still be scored.
        delivered_bins: (S, O) int64 yaw bins of the delivered boxes: the proposed ones, but a
            generator's post-processing may turn an object a quarter
            (:func:`pipeline.post.repair.post_process_turning`).

    All arrays are read-only private copies.
    """

    room_size: tuple[float, float, float]
    classes: tuple[str, ...]
    attributes: tuple[str, ...]
    raw_boxes: np.ndarray
    angle_bins: np.ndarray
    delivered_boxes: np.ndarray
    delivered_bins: np.ndarray

    @classmethod
    def from_raw(cls, room_size, graph: SceneGraph, raw_boxes: np.ndarray,
                 angle_bins: np.ndarray, delivered_boxes: np.ndarray | None = None,
                 delivered_bins: np.ndarray | None = None) -> "Proposals":
        """Build from raw metre boxes (S, O, 6) and bins (S, O).

        ``delivered_boxes`` (S, O, 6): what the method hands to a user, when it post-processes
        more than the clip into the room (the generator's settling); default: the clip alone.
        ``delivered_bins`` (S, O): their bins when the post-processing turned some; default:
        ``angle_bins``.
        """
        raw = np.array(raw_boxes, dtype=np.float64)  # a private copy
        bins = np.asarray(angle_bins, dtype=np.int64) % vocab.NUM_ANGLE_BINS
        classes = tuple(o.cls for o in graph.objects)
        if raw.ndim != 3 or raw.shape[1:] != (len(classes), 6) or bins.shape != raw.shape[:2]:
            raise ValueError(
                f"expected raw_boxes (S, {len(classes)}, 6) and angle_bins (S, {len(classes)}), "
                f"got {raw.shape} and {bins.shape}"
            )
        if delivered_boxes is None:
            delivered = np.stack([clip_boxes_to_room(b, a, room_size) for b, a in zip(raw, bins)])
        else:
            delivered = np.array(delivered_boxes, dtype=np.float64)
            if delivered.shape != raw.shape:
                raise ValueError(f"delivered_boxes {delivered.shape} must match raw_boxes {raw.shape}")
        turned = bins if delivered_bins is None else (
            np.asarray(delivered_bins, dtype=np.int64) % vocab.NUM_ANGLE_BINS)
        if turned.shape != bins.shape:
            raise ValueError(f"delivered_bins {turned.shape} must match angle_bins {bins.shape}")
        for arr in (raw, bins, delivered, turned):
            arr.setflags(write=False)
        return cls(tuple(float(v) for v in room_size), classes,
                   tuple(o.attribute for o in graph.objects), raw, bins, delivered, turned)

    @classmethod
    def from_layouts(cls, layouts: Sequence[Layout]) -> "Proposals":
        """Proposals of a method that returns valid layouts (raw = delivered)."""
        if not layouts:
            raise ValueError("from_layouts: need at least one layout")
        raw = np.stack([lay.boxes for lay in layouts])  # (S, O, 6)
        bins = np.stack([lay.angle_bins for lay in layouts])  # (S, O)
        raw.setflags(write=False)
        bins.setflags(write=False)
        first = layouts[0]
        return cls(first.room_size, tuple(first.classes),
                   tuple(o.attribute for o in first.objects), raw, bins, raw, bins)

    @property
    def num_samples(self) -> int:
        return len(self.raw_boxes)

    def layout(self, s: int = 0) -> Layout:
        """Delivered proposal ``s`` as a validated :class:`Layout` (InputError when one of its
        boxes cannot fit the room at its rotation)."""
        return Layout.from_arrays(self.room_size, self.classes, self.delivered_boxes[s],
                                  self.delivered_bins[s], self.attributes)

    def normalized(self, delivered: bool = False) -> np.ndarray:
        """(S, O, 6) raw (or delivered) boxes divided by the room size per axis."""
        return normalize_boxes(self.delivered_boxes if delivered else self.raw_boxes,
                               self.room_size)


class LayoutMethod(Protocol):
    """What the evaluation needs from a method."""

    name: str

    def propose(self, graphs: Sequence[SceneGraph], references: Sequence[Layout], n: int,
                seeds: Sequence[int]) -> list[Proposals]:
        """``n`` proposals for each graph; ``references[g]`` is graph g's ground truth (only the
        reference baselines look at more than its room size); ``seeds[g]`` seeds graph g."""
        ...


def _check_batch(graphs, references, seeds) -> None:
    if not (len(graphs) == len(references) == len(seeds)):
        raise ValueError(
            f"propose: {len(graphs)} graphs, {len(references)} references and {len(seeds)} "
            "seeds; give one of each per graph"
        )
    for g, (graph, ref) in enumerate(zip(graphs, references)):
        if [o.cls for o in graph.objects] != ref.classes:
            raise ValueError(f"propose: graph {g}'s objects differ from its reference layout's")


def _check_n(n: int) -> None:
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"number of proposals n must be an integer >= 1, got {n!r}")


# ------------------------------------------------------------------------------ baselines
@dataclass(frozen=True)
class RandomLayouts:
    """The paper's "Random" baseline (see the module docstring)."""

    name: str = "Random"

    def propose_one(self, graph: SceneGraph, reference: Layout, n: int, seed: int) -> Proposals:
        _check_n(n)
        rng = np.random.default_rng(seed)
        boxes = reference.boxes  # (O, 6) a fresh array
        room = np.asarray(reference.room_size)
        o = len(boxes)
        bins = rng.integers(0, vocab.NUM_ANGLE_BINS, size=(n, o))  # (S, O)
        size = boxes[:, 3:] - boxes[:, :3]  # (O, 3)
        # Extent of each rotated box: its rotated footprint's bounds, and its height.
        centred = np.concatenate([-size / 2, size / 2], 1)  # (O, 6) about the origin
        lo, hi = footprint_bounds(np.tile(centred, (n, 1)), bins.reshape(-1))  # (S O, 2)
        extent = np.concatenate([(hi - lo).reshape(n, o, 2), np.broadcast_to(size[:, 2:], (n, o, 1))],
                                -1)  # (S, O, 3)
        free = np.maximum(room - extent, 0.0)  # where the centre may go, minus half the extent
        centre = extent / 2 + rng.random((n, o, 3)) * free  # (S, O, 3); centred if it cannot fit
        centre = np.where(extent > room, room / 2, centre)
        raw = np.concatenate([centre - size / 2, centre + size / 2], axis=-1)  # (S, O, 6)
        return Proposals.from_raw(reference.room_size, graph, raw, bins)

    def propose(self, graphs, references, n, seeds) -> list[Proposals]:
        _check_batch(graphs, references, seeds)
        return [self.propose_one(g, r, n, s) for g, r, s in zip(graphs, references, seeds)]


@dataclass(frozen=True)
class PerturbedLayouts:
    """The paper's "Perturbed" baseline (see the module docstring).

    Members:
        position_std: std of the Gaussian added to the room-normalized centre, per axis.
        rotation_std_bins: std (in bins) of the Gaussian added to the angle bin before rounding.
    """

    position_std: float = 0.1
    rotation_std_bins: float = 3.0
    name: str = "Perturbed"

    def __post_init__(self):
        if not (self.position_std >= 0 and self.rotation_std_bins >= 0):
            raise ValueError(
                f"noise levels must be >= 0, got position_std={self.position_std}, "
                f"rotation_std_bins={self.rotation_std_bins}"
            )

    def propose_one(self, graph: SceneGraph, reference: Layout, n: int, seed: int) -> Proposals:
        _check_n(n)
        rng = np.random.default_rng(seed)
        room = np.asarray(reference.room_size)
        boxes = reference.boxes  # (O, 6)
        shift = rng.normal(0.0, self.position_std, size=(n, len(boxes), 3)) * room  # metres
        raw = boxes[None] + np.concatenate([shift, shift], axis=-1)  # (S, O, 6)
        turn = np.rint(rng.normal(0.0, self.rotation_std_bins, size=(n, len(boxes))))
        bins = (reference.angle_bins[None] + turn.astype(np.int64)) % vocab.NUM_ANGLE_BINS
        return Proposals.from_raw(reference.room_size, graph, raw, bins)

    def propose(self, graphs, references, n, seeds) -> list[Proposals]:
        _check_batch(graphs, references, seeds)
        return [self.propose_one(g, r, n, s) for g, r, s in zip(graphs, references, seeds)]


@dataclass(frozen=True)
class GroundTruthLayouts:
    """The reference layouts themselves, n identical copies: the metrics' sanity row
    (accuracy 100 %, L1 and STD 0; collisions and out-of-room show the data's own rate)."""

    name: str = "Ground truth"

    def propose(self, graphs, references, n, seeds) -> list[Proposals]:
        _check_batch(graphs, references, seeds)
        _check_n(n)
        return [Proposals.from_layouts([r] * n) for r in references]



# --------------------------------------------------------------------------------- models
@dataclass(frozen=True)
class GeneratorLayouts:
    """A trained :class:`pipeline.generator.sampling.LayoutGenerator` as an evaluation method.

    The graphs of a call are decoded together (``n`` latents per graph, one batched forward
    pass), at the reference layouts' room sizes. The raw boxes are the decoder's boxes as
    :meth:`~pipeline.generator.sampling.LayoutGenerator.to_raw_layout` gives them (denormalized;
    for the paper's room coding also sorted corners), before any other post-processing; the delivered boxes are those of ``generator.to_layout``, i.e. of the
    layouts ``generator.sample`` returns for the same seed.

    Members:
        generator: the loaded generator (never modified).
        prior: ``"fitted"`` (3D-SLN: the Gaussian fitted to the encoder means), ``"zero"`` (GCN:
            zero in the noise slot, the deterministic GCN) or ``"normal"`` (GCN+noise: N(0, 1)).
        name: the table row.
    """

    generator: object
    prior: str = "fitted"
    name: str = "3D-SLN"

    @classmethod
    def for_method(cls, name: str, generator) -> "GeneratorLayouts":
        """The paper's model rows: "3D-SLN" (an sln checkpoint), "GCN" and "GCN+noise" (gcn)."""
        expected = {"3D-SLN": ("sln", "fitted"), "GCN": ("gcn", "zero"),
                    "GCN+noise": ("gcn", "normal")}
        if name not in expected:
            raise ValueError(f"unknown model row {name!r}; use one of {sorted(expected)}")
        kind, prior = expected[name]
        if getattr(generator, "kind", kind) != kind:
            raise ValueError(
                f"{name} needs a {kind!r} checkpoint, got a {generator.kind!r} one "
                f"({generator.meta.get('path', '?')})"
            )
        return cls(generator, prior, name)

    def propose(self, graphs, references, n, seeds) -> list[Proposals]:
        import torch  # only the model rows need torch

        _check_batch(graphs, references, seeds)
        _check_n(n)
        gen = self.generator
        flat_graphs, flat_z, flat_rooms = [], [], []
        for graph, ref, seed in zip(graphs, references, seeds):
            z = gen.prior_sample(graph, int(n), int(seed), prior=self.prior)  # (n, O, 64)
            flat_graphs += [graph] * n
            flat_z += list(z)
            flat_rooms += [ref.room_size] * n
        with torch.no_grad():
            boxes, logp, batch = gen.decode_batch(flat_graphs, flat_z, flat_rooms)
        per_boxes = batch.split_objects(boxes)  # [(O_g, 6)] * (G n)
        per_logp = batch.split_objects(logp)
        out = []
        for k, (graph, ref) in enumerate(zip(graphs, references)):
            rows = range(k * n, (k + 1) * n)
            raw = np.stack([
                gen.to_raw_layout(graph, per_boxes[r], per_logp[r], ref.room_size).boxes
                for r in rows
            ])  # (n, O, 6) metres, before any post-processing (what `sln sample --raw` writes)
            # The generator's own post-processing, so "delivered" is what its sample() returns.
            delivered = [gen.to_layout(graph, per_boxes[r], per_logp[r], ref.room_size)
                         for r in rows]
            bins = np.stack([per_logp[r].argmax(-1).cpu().numpy() for r in rows])  # (n, O)
            out.append(Proposals.from_raw(ref.room_size, graph, raw, bins,
                                          np.stack([lay.boxes for lay in delivered]),
                                          np.stack([lay.angle_bins for lay in delivered])))
        return out
