"""3D-SLN: a graph-conditioned VAE that maps a scene graph to a 3D layout, and its GCN ablation.

Architecture (paper section 3.1, sizes from the authors' public code):

* **Encoder** node input (128 per node): class embedding (48) + attribute embedding (16) + box
  ``Linear(6 -> 48)`` of the room-normalized box + angle-bin embedding (16). Predicates get a
  learned 128-d embedding. Five triple graph convolutions (:class:`TripleGraphConv`), then two
  linear heads give the posterior mean and log-variance of a 64-d latent per object.
* **Decoder** node input (128 per node): its own class (48) and attribute (16) embeddings + the
  64-d latent ``z``; its own 128-d predicate embedding; five graph convolutions; a box head
  (6 room-normalized numbers ``min xyz, max xyz``) and a 24-way log-softmax angle head.
* **Triple graph convolution** (sg2im style): for every triple ``(s, p, o)`` an MLP maps
  ``[v_s, v_p, v_o]`` (128 + 128 + 128) through hidden width 256 to a new subject message (128),
  a new predicate vector (128) and a new object message (128); the messages are averaged into
  their nodes and a second MLP (128 -> 256 -> 128) makes the new node vectors. Every linear layer
  is followed by BatchNorm and ReLU.
* **Batching**: graphs are concatenated into one big graph (node indices of graph g shifted by the
  node count of graphs 0..g-1, see :func:`collate`), so one forward pass handles a whole batch.

GCN ablation (``kind="gcn"``): the decoder alone -- graph convolutions then MLP heads, no encoder
and no KL. *GCN+noise*: the paper says only that N(0, 1) noise "perturbs the layout of the GCN
baseline". Our reading: the GCN's per-object 64-d input slot (where the SLN decoder takes ``z``)
is fed N(0, 1) noise during training, so the network learns that the noise carries no
information; the deterministic **GCN** is evaluated with that input at its mean (zero), and
**GCN+noise** with fresh N(0, 1) noise. This matches the paper's tiny GCN+noise spread
(STD position 0.002, rotation 0.18 bins). One trained checkpoint serves both.

Deviations from the authors' code, each deliberate:

1. *Room node conditioning* (a weak spot of the authors' code). The authors predict the room node's box in
   raw units and mix it into the L1 loss, the batch norms and the latent statistics. Here the room
   node never carries a box or a latent: its 64-d box+angle slot (encoder) and latent slot
   (decoder) hold ``Linear(3 -> 64)`` of the room size divided by ``room_scale_m`` (6 m). The room
   node is excluded from the box and angle losses, the KL term and the fitted prior. The room
   size is therefore a conditioning input: sampling can ask for any room size.
2. *Message width*. sg2im's first MLP emits ``2 * hidden + D`` numbers per triple (hidden-width
   messages); ours emits ``3 * 128`` (node-width messages) and the pooling MLP is 128 -> 256 ->
   128. This halves the per-triple cost so a batch of 128 graphs samples fast on a CPU; all
   layers still have hidden width 256.
3. *Duplicates* (weak spot 5) are impossible: :class:`pipeline.scene_graph.SceneGraph` rejects
   duplicate triples and the training graphs come from ``relations.sample_training_graph``, which
   emits each pair once.
4. *KL term*: as in the authors' code, the KL divergence is summed over the 64 latent
   dimensions and averaged over objects (room nodes excluded), then weighted by 0.1.
5. *Box decoding*: a network can emit a box whose max is below its min; :func:`sanitize_boxes`
   sorts each axis pair and enforces a minimum side before a :class:`~pipeline.data.layout.Layout` is
   made (the authors leave such boxes inverted), and :func:`fit_boxes_to_room` shrinks a box
   whose rotated footprint or height exceeds the room, so that the translation-only
   ``clip_to_room`` of :meth:`Layout.from_arrays` can always place it inside.
6. *Mixed precision* (optional, ``precision="bfloat16"``): the graph convolutions may run under
   bfloat16 autocast (about twice as fast on CPUs with AMX / AVX512-BF16); the output heads
   always run in float32 (:class:`Head`).

Shapes: N nodes in a batch (objects plus one room node per graph), T triples, G graphs.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..graph import vocab
from ..errors import InputError
from ..data.layout import Layout
from ..graph.scene_graph import SceneGraph
from .box_coding import (MAX_LOG_SIZE_RATIO, boxes_to_params, fit_boxes_to_room,  # noqa: F401
                         params_to_boxes, sanitize_boxes)
from . import box_losses, inference_ops
from .box_losses import GeometryWeights

MODEL_KINDS = ("sln", "gcn")
BOX_CODINGS = ("room", "metric")


@dataclass
class SLNConfig:
    """Model hyper-parameters (stored in every checkpoint as ``model_kwargs``).

    Members:
        kind: ``"sln"`` (VAE: encoder + decoder) or ``"gcn"`` (decoder only, fed N(0, 1) noise in
            its latent slot during training; see the module docstring).
        num_classes, num_predicates, num_attributes, num_angle_bins: vocabulary sizes
            (:mod:`pipeline.vocab`).
        class_dim: object class embedding width (48).
        attribute_dim: attribute embedding width (16).
        box_dim: width of the encoder's box ``Linear(6 -> box_dim)`` (48).
        angle_dim: encoder angle-bin embedding width (16).
        latent_dim: per-object latent width (64).
        predicate_dim: predicate embedding width (128).
        hidden_dim: hidden width of every graph-convolution MLP (256).
        num_layers: graph convolutions in each of encoder and decoder (5).
        head_hidden_dim: hidden width of the box / angle / posterior heads.
        room_scale_m: the room size (metres) is divided by this before it conditions the room
            node (6 m puts typical rooms near 0.5..1).
        min_box_side: smallest box side (room-normalized) that :func:`sanitize_boxes` lets
            through.
        pair_layers: all-pairs placement layers after the box head (0: none, the paper's
            decoder). The graph convolutions pass messages only along the graph's triples, so
            a decoder cannot see where the objects the graph does not relate are (two thirds
            of raw collisions are such pairs). Each layer (:class:`PairPlacement`) looks at
            every pair of objects of a graph (their features, metric boxes and the relation
            between them, if any) and moves each object's plan centre; its output starts at
            zero, so a layer added to a trained decoder starts as that decoder. Needs the
            metric box coding.
        box_coding: what the box head predicts. ``"room"`` (the paper): the six room-normalized
            numbers ``min xyz, max xyz``, so sizes scale with the room. ``"metric"``: the centre
            in plan as a fraction of the room, the bottom as a fraction of the room height, and
            the three sizes as ``log(size / class median size)`` in metres, so a double bed is
            a double bed in any room (see :func:`params_to_boxes`). Either way
            :meth:`LayoutModel.decode` returns room-normalized boxes.
    """

    kind: str = "sln"
    num_classes: int = len(vocab.OBJECT_CLASSES)
    num_predicates: int = len(vocab.PREDICATES)
    num_attributes: int = len(vocab.ATTRIBUTES)
    num_angle_bins: int = vocab.NUM_ANGLE_BINS
    class_dim: int = 48
    attribute_dim: int = 16
    box_dim: int = 48
    angle_dim: int = 16
    latent_dim: int = 64
    predicate_dim: int = 128
    hidden_dim: int = 256
    num_layers: int = 5
    head_hidden_dim: int = 256
    room_scale_m: float = 6.0
    min_box_side: float = 0.01
    box_coding: str = "room"
    pair_layers: int = 0

    def __post_init__(self):
        if self.box_coding not in BOX_CODINGS:
            raise ValueError(f"SLNConfig.box_coding: unknown {self.box_coding!r}; use one of "
                             f"{BOX_CODINGS}")
        if self.kind not in MODEL_KINDS:
            raise ValueError(f"SLNConfig.kind: unknown model kind {self.kind!r}; use one of {MODEL_KINDS}")
        if self.box_dim + self.angle_dim != self.latent_dim:
            # The room node's box+angle slot and the decoder's latent slot share one width, so
            # encoder and decoder nodes both have class + attribute + latent_dim features.
            raise ValueError(
                f"SLNConfig: box_dim + angle_dim ({self.box_dim} + {self.angle_dim}) must equal "
                f"latent_dim ({self.latent_dim})"
            )
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "pair_layers":
                continue
            if f.type in ("int", int) and (not isinstance(v, int) or v <= 0):
                raise ValueError(f"SLNConfig.{f.name} must be a positive integer, got {v!r}")
        if isinstance(self.pair_layers, bool) or not isinstance(self.pair_layers, int) \
                or self.pair_layers < 0:
            raise ValueError(f"SLNConfig.pair_layers must be an integer >= 0, got "
                             f"{self.pair_layers!r}")
        if self.pair_layers and self.box_coding != "metric":
            raise ValueError("SLNConfig.pair_layers needs box_coding='metric' (the layers "
                             "compare boxes in metres)")

    @property
    def node_dim(self) -> int:
        return self.class_dim + self.attribute_dim + self.latent_dim

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "SLNConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InputError(
                f"model_kwargs: unknown keys {unknown}; the checkpoint was made by another version"
            )
        return cls(**data)


# ------------------------------------------------------------------------------------ batches
@dataclass(frozen=True)
class GraphBatch:
    """Several scene graphs concatenated into one (room node appended to each graph).

    Members:
        classes: (N,) int64 class indices; room nodes are class 0.
        attributes: (N,) int64 attribute indices.
        triples: (T, 3) int64 ``(subject, predicate, object)`` with batch-global node indices.
        node_to_graph: (N,) int64 graph index of every node.
        is_room: (N,) bool, True for the room node of each graph.
        room_size: (G, 3) float32 room sizes in metres.
        boxes: (N, 6) float32 room-normalized ground-truth boxes (zeros on room nodes), or None.
        angles: (N,) int64 ground-truth angle bins (0 on room nodes), or None.
        num_objects: per-graph object counts (room node excluded), length G.
    """

    classes: torch.Tensor
    attributes: torch.Tensor
    triples: torch.Tensor
    node_to_graph: torch.Tensor
    is_room: torch.Tensor
    room_size: torch.Tensor
    boxes: torch.Tensor | None
    angles: torch.Tensor | None
    num_objects: tuple[int, ...]

    @property
    def num_graphs(self) -> int:
        return len(self.num_objects)

    @property
    def object_mask(self) -> torch.Tensor:
        """(N,) bool, True on object nodes."""
        return ~self.is_room

    def to(self, device) -> "GraphBatch":
        mv = lambda t: None if t is None else t.to(device)  # noqa: E731
        return GraphBatch(mv(self.classes), mv(self.attributes), mv(self.triples),
                          mv(self.node_to_graph), mv(self.is_room), mv(self.room_size),
                          mv(self.boxes), mv(self.angles), self.num_objects)

    def split_objects(self, values: torch.Tensor) -> list[torch.Tensor]:
        """Split per-node values (N, ...) into per-graph object rows [(O_g, ...)]."""
        obj = values[self.object_mask]
        return list(torch.split(obj, list(self.num_objects)))


def collate(
    graphs: Sequence[SceneGraph],
    room_sizes: Sequence[Sequence[float]],
    layouts: Sequence[Layout] | None = None,
    device: torch.device | str = "cpu",
) -> GraphBatch:
    """Concatenate graphs (and optionally their ground-truth layouts) into a :class:`GraphBatch`.

    Args:
        graphs: G scene graphs. room_sizes: G room sizes ``(X, Y, Z)`` metres.
        layouts: G layouts whose objects are the graphs' objects in the same order (training),
            or None (sampling).
    """
    if len(graphs) != len(room_sizes):
        raise ValueError(f"collate: {len(graphs)} graphs but {len(room_sizes)} room sizes")
    if layouts is not None and len(layouts) != len(graphs):
        raise ValueError(f"collate: {len(graphs)} graphs but {len(layouts)} layouts")
    classes, attributes, triples, n2g, is_room, boxes, angles, counts = [], [], [], [], [], [], [], []
    offset = 0
    for g, graph in enumerate(graphs):
        c, a, t = graph.to_indices()  # (O+1,), (O+1,), (T+O, 3); room node is last
        n = len(c)
        classes.append(c)
        attributes.append(a)
        t = t.copy()
        t[:, 0] += offset
        t[:, 2] += offset
        triples.append(t)
        n2g.append(np.full(n, g, np.int64))
        room = np.zeros(n, bool)
        room[-1] = True
        is_room.append(room)
        counts.append(n - 1)
        if layouts is not None:
            lay = layouts[g]
            if lay.num_objects != n - 1:
                raise ValueError(
                    f"collate: graph {g} has {n - 1} objects but its layout has {lay.num_objects}"
                )
            b = np.zeros((n, 6), np.float32)
            b[:-1] = lay.normalized_boxes()
            boxes.append(b)
            ang = np.zeros(n, np.int64)
            ang[:-1] = lay.angle_bins
            angles.append(ang)
        offset += n
    as_t = lambda parts, dt: torch.from_numpy(np.concatenate(parts)).to(device=device, dtype=dt)  # noqa: E731
    return GraphBatch(
        classes=as_t(classes, torch.long),
        attributes=as_t(attributes, torch.long),
        triples=as_t(triples, torch.long),
        node_to_graph=as_t(n2g, torch.long),
        is_room=as_t(is_room, torch.bool),
        room_size=torch.as_tensor(np.asarray(room_sizes, np.float32).reshape(-1, 3), device=device),
        boxes=None if layouts is None else as_t(boxes, torch.float32),
        angles=None if layouts is None else as_t(angles, torch.long),
        num_objects=tuple(counts),
    )


# ------------------------------------------------------------------------------ graph conv
def mlp(dims: Sequence[int]) -> nn.Sequential:
    """Linear -> BatchNorm -> ReLU for every consecutive pair of ``dims``."""
    layers: list[nn.Module] = []
    for d_in, d_out in zip(dims[:-1], dims[1:]):
        layers += [nn.Linear(d_in, d_out), nn.BatchNorm1d(d_out), nn.ReLU()]
    return nn.Sequential(*layers)


def _folded_cached(linear: nn.Linear, norm: nn.BatchNorm1d, dtype: torch.dtype):
    """:func:`inference_ops.folded` in ``dtype``, computed once while the layer's tensors are
    unchanged (:func:`inference_ops.cached`)."""
    def build():
        weight, bias = inference_ops.folded(linear, norm)
        return weight.to(dtype).contiguous(), bias.to(dtype)
    return inference_ops.cached(linear, ("folded", dtype), inference_ops.norm_sources(linear, norm),
                                build)


def _inference_dtype(x: torch.Tensor) -> torch.dtype:
    """The dtype the linears of an inference pass compute in: autocast's, else ``x``'s."""
    device = x.device.type
    return torch.get_autocast_dtype(device) if torch.is_autocast_enabled(device) else x.dtype


class TripleGraphConv(nn.Module):
    """One sg2im-style graph convolution over ``(subject, predicate, object)`` triples.

    ``forward(nodes (N, D), preds (T, P), triples (T, 3)) -> (nodes' (N, D), preds' (T, P))``.
    The predicate column of ``triples`` is not used here (the predicate vectors carry it).

    In eval mode without autograd (sampling, evaluation) the same function is computed with
    fewer operations (:meth:`_forward_inference`); ``need_preds=False`` there also skips the
    new predicates (None is returned for them), which the last layer's callers discard.
    """

    def __init__(self, node_dim: int, pred_dim: int, hidden_dim: int):
        super().__init__()
        self.node_dim, self.pred_dim = node_dim, pred_dim
        self.net1 = mlp([2 * node_dim + pred_dim, hidden_dim, 2 * node_dim + pred_dim])
        self.net2 = mlp([node_dim, hidden_dim, node_dim])

    def messages(self, nodes, preds, triples):
        """Per-triple MLP: (T, D) subject messages, (T, P) new predicates, (T, D) object messages."""
        s, o = triples[:, 0], triples[:, 2]
        out = self.net1(torch.cat([nodes[s], preds, nodes[o]], 1))  # (T, 2D + P)
        # split (not slicing): its backward concatenates the three gradients instead of
        # zero-filling a full (T, 2D + P) buffer per slice, which dominated CPU training time.
        return torch.split(out, [self.node_dim, self.pred_dim, self.node_dim], dim=1)

    def forward(self, nodes: torch.Tensor, preds: torch.Tensor, triples: torch.Tensor,
                need_preds: bool = True, shared: dict | None = None):
        """``shared``: an empty dict handed to every layer of one pass over the same triples;
        the inference path keeps its pooling index there (:meth:`_forward_inference`)."""
        if not self.training and not torch.is_grad_enabled():
            if _vmapped(nodes):
                return self._forward_inference_gathered(nodes, preds, triples, need_preds)
            return self._forward_inference(nodes, preds, triples, need_preds,
                                           {} if shared is None else shared)
        new_s, new_p, new_o = self.messages(nodes, preds, triples)
        return self.net2(self._pool(nodes.shape[0], triples, new_s, new_o)), new_p

    def _pool(self, n: int, triples: torch.Tensor, new_s: torch.Tensor, new_o: torch.Tensor):
        """(N, D) mean of the messages each node received as subject or object."""
        s, o = triples[:, 0], triples[:, 2]
        pooled = torch.zeros(n, self.node_dim, dtype=new_s.dtype, device=new_s.device)
        pooled = pooled.index_add(0, s, new_s).index_add(0, o, new_o)  # (N, D)
        counts = torch.bincount(torch.cat([s, o]), minlength=n).clamp(min=1)  # (N,)
        return pooled / counts.to(pooled.dtype)[:, None]

    def _forward_inference(self, nodes, preds, triples, need_preds: bool, shared: dict):
        """:meth:`forward` in eval mode without autograd, with fewer FLOPs and passes over
        memory, the same function to float rounding (tests/test_model.py; timings in
        docs/model.md, "Speed"):

        * the batch norms folded into their linears, once while the weights are unchanged
          (:meth:`_inference_weights`), in the pass's dtype (no per-call autocast copies);
        * the first linear's subject and object thirds applied once per node (N rows) instead
          of once per triple (T, about 2N), in one product, a triple's two rows gathered and
          summed by one ``embedding_bag``;
        * with ``need_preds=False`` the predicate columns of the second linear skipped;
        * bias and ReLU fused into the product (:func:`inference_ops.linear`);
        * the messages averaged into their nodes by an ``embedding_bag`` in mean mode over
          each node's message rows (a gather: index_add's scatter is several times slower on
          the strided bfloat16 message columns).
        """
        d, p = self.node_dim, self.pred_dim
        dtype = _inference_dtype(nodes)
        with torch.autocast(device_type=nodes.device.type, enabled=False):
            nodes, preds = nodes.to(dtype), preds.to(dtype)
            w = self._inference_weights(dtype)
            n = nodes.shape[0]
            # (N, 2 hidden) viewed as (2N, hidden): row 2n is node n's subject product (bias
            # included), row 2n + 1 its object product; triple t sums rows 2 s_t and 2 o_t + 1.
            table = inference_ops.linear(nodes, w["ends"], w["ends_bias"], relu=False)
            if "ends" not in shared:
                shared["ends"] = torch.stack([2 * triples[:, 0], 2 * triples[:, 2] + 1], 1)
            h = F.embedding_bag(shared["ends"], table.view(2 * n, -1), mode="sum")  # (T, hidden)
            h.addmm_(preds, w["pred"].T).relu_()
            if need_preds:
                out = inference_ops.linear(h, w["out"], w["out_bias"], relu=True)  # (T, 2D + P)
                new_p = out[:, d:d + p]
                rows, stride = ((out.view(-1, d), 3) if p == d else
                                (torch.cat([out[:, :d], out[:, d + p:]], 1).view(-1, d), 2))
            else:
                rows = inference_ops.linear(h, w["so"], w["so_bias"], relu=True).view(-1, d)
                stride, new_p = 2, None
            # rows: (stride T, D), triple t's subject message at stride t, its object message
            # at stride t + stride - 1.
            if stride not in shared:
                shared[stride] = _pool_index(n, triples, stride)
            index, offsets = shared[stride]
            pooled = F.embedding_bag(index, rows, offsets, mode="mean")  # (N, D)
            x = inference_ops.linear(pooled, w["node_hidden"], w["node_hidden_bias"], relu=True)
            return inference_ops.linear(x, w["node_out"], w["node_out_bias"], relu=True), new_p

    def _inference_weights(self, dtype: torch.dtype) -> dict:
        """The four folded linears of this layer in ``dtype``, split and contiguous as
        :meth:`_forward_inference` multiplies them, cached per weight version."""
        d, p = self.node_dim, self.pred_dim
        sources = sum((inference_ops.norm_sources(self.net1[k], self.net1[k + 1])
                       + inference_ops.norm_sources(self.net2[k], self.net2[k + 1])
                       for k in (0, 3)), ())

        def build():
            (w1, b1), (w2, b2) = (_folded_cached(self.net1[0], self.net1[1], dtype),
                                  _folded_cached(self.net1[3], self.net1[4], dtype))
            (w3, b3), (w4, b4) = (_folded_cached(self.net2[0], self.net2[1], dtype),
                                  _folded_cached(self.net2[3], self.net2[4], dtype))
            w_so, b_so = _without_predicate_rows(w2, b2, d, p)
            return {"ends": torch.cat([w1[:, :d], w1[:, d + p:]], 0).contiguous(),
                    "ends_bias": torch.cat([b1, torch.zeros_like(b1)]),
                    "pred": w1[:, d:d + p].contiguous(),
                    "out": w2, "out_bias": b2,
                    "so": w_so.contiguous(), "so_bias": b_so,
                    "node_hidden": w3, "node_hidden_bias": b3,
                    "node_out": w4, "node_out_bias": b4}
        return inference_ops.cached(self, ("weights", dtype), sources, build)

    def _forward_inference_gathered(self, nodes, preds, triples, need_preds: bool):
        """:meth:`_forward_inference` under ``torch.func.vmap`` (refinement's attempts), where
        ``embedding_bag`` has no batching rule: the per-node products gathered by
        ``index_select`` and summed."""
        d, p = self.node_dim, self.pred_dim
        (w1, b1), (w2, b2) = (inference_ops.folded(self.net1[0], self.net1[1]),
                              inference_ops.folded(self.net1[3], self.net1[4]))
        s, o = triples[:, 0], triples[:, 2]
        # The first sum is out of place: under vmap over the nodes alone the predicate term is
        # not batched, and an in-place add of a batched tensor into it would fail.
        h = torch.addmm(b1, preds, w1[:, d:d + p].T) \
            + (nodes @ w1[:, :d].T).index_select(0, s)  # (T, hidden)
        h.add_((nodes @ w1[:, d + p:].T).index_select(0, o)).relu_()
        if need_preds:
            new_s, new_p, new_o = torch.addmm(b2, h, w2.T).relu_().split([d, p, d], 1)
        else:
            w_so, b_so = _without_predicate_rows(w2, b2, d, p)
            new_s, new_o = torch.addmm(b_so, h, w_so.T).relu_().split([d, d], 1)
            new_p = None
        (w3, b3), (w4, b4) = (inference_ops.folded(self.net2[0], self.net2[1]),
                              inference_ops.folded(self.net2[3], self.net2[4]))
        x = torch.addmm(b3, self._pool(nodes.shape[0], triples, new_s, new_o), w3.T).relu_()
        return torch.addmm(b4, x, w4.T).relu_(), new_p


def _without_predicate_rows(w2: torch.Tensor, b2: torch.Tensor, d: int, p: int):
    """The second triple linear's weight (2D, hidden) and bias (2D,) without its P predicate
    rows (the layer whose new predicates nobody reads)."""
    return torch.cat([w2[:d], w2[d + p:]], 0), torch.cat([b2[:d], b2[d + p:]])


def _pool_index(n: int, triples: torch.Tensor, stride: int):
    """``embedding_bag`` input and offsets that average, for each of the ``n`` nodes, the
    message rows of the triples it is subject or object of, when triple t's subject message is
    row ``stride * t`` and its object message row ``stride * t + stride - 1``: (2T,), (N,)."""
    t = torch.arange(triples.shape[0], device=triples.device)
    node = torch.cat([triples[:, 0], triples[:, 2]])  # (2T,)
    row = torch.cat([stride * t, stride * t + stride - 1])
    order = torch.argsort(node, stable=True)
    counts = torch.bincount(node, minlength=n)
    return row[order], torch.cumsum(counts, 0) - counts


def _vmapped(x: torch.Tensor) -> bool:
    """Whether ``x`` is batched by ``torch.func.vmap`` (whose fallback for ``embedding_bag``
    loops over the batch)."""
    is_batched = getattr(getattr(torch._C, "_functorch", None), "is_batchedtensor", None)
    return bool(is_batched(x)) if is_batched is not None else True


class GraphConvStack(nn.Module):
    """``num_layers`` :class:`TripleGraphConv` layers applied in sequence."""

    def __init__(self, cfg: SLNConfig):
        super().__init__()
        self.layers = nn.ModuleList(
            TripleGraphConv(cfg.node_dim, cfg.predicate_dim, cfg.hidden_dim)
            for _ in range(cfg.num_layers)
        )

    def forward(self, nodes, preds, triples, need_preds: bool = True):
        """``need_preds=False``: the caller discards the last layer's predicates (then None in
        inference mode, see :class:`TripleGraphConv`)."""
        last = len(self.layers) - 1
        shared: dict = {}
        for i, layer in enumerate(self.layers):
            nodes, preds = layer(nodes, preds, triples, need_preds=need_preds or i < last,
                                 shared=shared)
        return nodes, preds


class Head(nn.Module):
    """Linear -> ReLU -> Linear output head, always evaluated in float32.

    Under ``torch.autocast(dtype=bfloat16)`` (fast CPU training/sampling) the graph convolutions
    run in bfloat16, but the outputs (boxes, angle logits, posterior parameters) would then be
    quantized to ~3 significant digits (about 1.5 cm in a 4 m room); the heads are cheap, so
    they opt out of autocast.
    """

    def __init__(self, d_in: int, d_hidden: int, d_out: int):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(d_in, d_hidden), nn.ReLU(), nn.Linear(d_hidden, d_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        with torch.autocast(device_type=x.device.type, enabled=False):
            x = x.float()
            if self.training or torch.is_grad_enabled() or _vmapped(x):
                return self.net(x)
            first, second = self.net[0], self.net[2]
            hidden = inference_ops.linear(x, first.weight, first.bias, relu=True)
            return inference_ops.linear(hidden, second.weight, second.bias, relu=False)


def head(d_in: int, d_hidden: int, d_out: int) -> Head:
    return Head(d_in, d_hidden, d_out)


# ---------------------------------------------------------------------------- networks
class _NodeEmbedding(nn.Module):
    """Class + attribute embeddings and the room-size projection shared by encoder/decoder."""

    def __init__(self, cfg: SLNConfig):
        super().__init__()
        self.cfg = cfg
        self.cls = nn.Embedding(cfg.num_classes, cfg.class_dim)
        self.attr = nn.Embedding(cfg.num_attributes, cfg.attribute_dim)
        self.room = nn.Linear(3, cfg.latent_dim)  # room size / room_scale_m -> the 64-d slot
        self.pred = nn.Embedding(cfg.num_predicates, cfg.predicate_dim)

    def nodes(self, batch: GraphBatch, slot: torch.Tensor) -> torch.Tensor:
        """(N, node_dim): [class, attribute, slot]; the room node's slot is its room size."""
        room = self.room(batch.room_size[batch.node_to_graph] / self.cfg.room_scale_m)  # (N, 64)
        slot = torch.where(batch.is_room[:, None], room, slot)
        return torch.cat([self.cls(batch.classes), self.attr(batch.attributes), slot], 1)


class Encoder(nn.Module):
    """Posterior ``q(z | graph, layout)``: returns ``mu, logvar`` (N, latent_dim) per node.

    ``box_input``: (N, 6) what the encoder sees of each box (room-normalized boxes, or their
    metric-coding parameters; see :meth:`LayoutModel.box_targets`).
    """

    def __init__(self, cfg: SLNConfig):
        super().__init__()
        self.embed = _NodeEmbedding(cfg)
        self.box = nn.Linear(6, cfg.box_dim)
        self.angle = nn.Embedding(cfg.num_angle_bins, cfg.angle_dim)
        self.gconv = GraphConvStack(cfg)
        self.mu = head(cfg.node_dim, cfg.head_hidden_dim, cfg.latent_dim)
        self.logvar = head(cfg.node_dim, cfg.head_hidden_dim, cfg.latent_dim)

    def forward(self, batch: GraphBatch, box_input: torch.Tensor | None = None):
        if batch.boxes is None or batch.angles is None:
            raise ValueError("Encoder: the batch has no layouts; collate(..., layouts=...) first")
        box_input = batch.boxes if box_input is None else box_input
        slot = torch.cat([self.box(box_input), self.angle(batch.angles)], 1)  # (N, 64)
        nodes = self.embed.nodes(batch, slot)  # (N, 128)
        preds = self.embed.pred(batch.triples[:, 1])  # (T, 128)
        nodes, _ = self.gconv(nodes, preds, batch.triples, need_preds=False)
        return self.mu(nodes), self.logvar(nodes)


def graph_object_pairs(batch: GraphBatch) -> tuple[torch.Tensor, torch.Tensor]:
    """Every ordered pair ``(i, j)``, ``i != j``, of object nodes of one graph: two (P,) int64
    node-index tensors, sorted by ``i`` then ``j`` (P = sum over graphs of O_g (O_g - 1))."""
    device = batch.classes.device
    obj = torch.nonzero(batch.object_mask).squeeze(1)  # (M,) node index of each object
    graph_of = batch.node_to_graph[obj]
    counts = torch.bincount(graph_of, minlength=batch.num_graphs)  # (G,)
    first = torch.cumsum(counts, 0) - counts  # (G,) position of each graph's first object
    per = counts[graph_of]  # (M,) objects in the graph of each object
    i_local = torch.repeat_interleave(torch.arange(len(obj), device=device), per)
    row_start = torch.repeat_interleave(torch.cumsum(per, 0) - per, per)
    j_local = (torch.repeat_interleave(first[graph_of], per)
               + torch.arange(len(i_local), device=device) - row_start)
    keep = i_local != j_local
    return obj[i_local[keep]], obj[j_local[keep]]


def _height_overlap(z_range: torch.Tensor, i: torch.Tensor, j: torch.Tensor) -> torch.Tensor:
    """(P,) overlap in height of the boxes of pairs ``(i, j)``, ``z_range (N, 2)`` bottom and
    top in metres (< 0: one above the other)."""
    return torch.minimum(z_range[i, 1], z_range[j, 1]) - torch.maximum(z_range[i, 0],
                                                                       z_range[j, 0])


class PairPlacement(nn.Module):
    """One all-pairs placement layer: moves each object's plan centre given every other object
    of its graph (see :attr:`SLNConfig.pair_layers`).

    For an ordered pair ``(i, j)`` the message is an MLP of ``i``'s and ``j``'s node features,
    their relation (its predicate and direction, or none) and their metric geometry: the centre
    offset, both rotated footprint half extents, the footprint gap on each axis and the height
    overlap. The messages are summed into ``i`` (a collision is one neighbour among many, an
    average would dilute it), and a zero-initialized linear layer turns the sum into a plan
    move in metres. Runs in float32 (outside autocast).
    """

    GEOMETRY = 9

    def __init__(self, cfg: SLNConfig, hidden: int = 64):
        super().__init__()
        self.num_predicates = cfg.num_predicates
        self.subject = nn.Linear(cfg.node_dim, hidden)
        self.other = nn.Linear(cfg.node_dim, hidden, bias=False)
        self.geometry = nn.Linear(self.GEOMETRY, hidden, bias=False)
        # Predicate p from i to j, p from j to i (offset by P), or no relation (2P).
        self.relation = nn.Embedding(2 * cfg.num_predicates + 1, hidden)
        self.message = nn.Sequential(nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU())
        self.move = nn.Linear(hidden, 2)
        nn.init.zeros_(self.move.weight)
        nn.init.zeros_(self.move.bias)

    def pair_relations(self, batch: GraphBatch, i: torch.Tensor, j: torch.Tensor) -> torch.Tensor:
        """(P,) relation index of each ordered pair (see ``self.relation``)."""
        n = batch.classes.shape[0]
        keys = i * n + j  # sorted (graph_object_pairs)
        rel = torch.full_like(i, 2 * self.num_predicates)
        t = batch.triples[batch.triples[:, 1] != vocab.PREDICATE_INDEX[vocab.IN_ROOM]]
        for a, b, offset in ((t[:, 0], t[:, 2], 0), (t[:, 2], t[:, 0], self.num_predicates)):
            k = a * n + b
            pos = torch.searchsorted(keys, k).clamp(max=max(len(keys) - 1, 0))
            found = keys[pos] == k if len(keys) else torch.zeros_like(k, dtype=torch.bool)
            rel[pos[found]] = t[found, 1] + offset
        return rel

    def forward(self, nodes: torch.Tensor, centre_m: torch.Tensor, half_m: torch.Tensor,
                z_range: torch.Tensor, pairs, relation: torch.Tensor,
                shared: dict | None = None) -> torch.Tensor:
        """(N, 2) plan moves in metres.

        Args:
            nodes: (N, node_dim) decoder node features. centre_m: (N, 2) plan centres;
            half_m: (N, 2) rotated footprint half extents; z_range: (N, 2) bottom and top, all
            metres. pairs: ``(i, j)`` of :func:`graph_object_pairs`; relation: (P,) of
            :meth:`pair_relations`.
            shared: an empty dict handed to every layer of one decode; the inference path keeps
                in it what depends only on ``half_m``, ``z_range`` and the pairs (the layers
                move centres only), so the later layers skip recomputing it.
        """
        i, j = pairs
        if not self.training and not torch.is_grad_enabled() and not _vmapped(nodes):
            return self._moves_inference(nodes, centre_m, half_m, z_range, i, j, relation,
                                         {} if shared is None else shared)
        d = centre_m[i] - centre_m[j]  # (P, 2)
        gap = d.abs() - half_m[i] - half_m[j]  # (P, 2) < 0: overlapping on that axis
        z_overlap = _height_overlap(z_range, i, j)
        geo = torch.cat([d, half_m[i], half_m[j], gap, z_overlap[:, None]], 1)  # (P, 9)
        if not self.training and not torch.is_grad_enabled():
            return self._moves_inference_gathered(nodes, geo, i, j, relation)
        hidden = (self.subject(nodes)[i] + self.other(nodes)[j] + self.geometry(geo)
                  + self.relation(relation))
        # Out of place: refinement decodes its attempts under torch.func.vmap.
        summed = torch.zeros(nodes.shape[0], hidden.shape[1], dtype=hidden.dtype,
                             device=hidden.device).index_add(0, i, self.message(hidden))
        return self.move(summed)

    def _moves_inference(self, nodes, centre_m, half_m, z_range, i, j, relation, shared: dict):
        """:meth:`forward`'s moves in eval mode without autograd (sampling, evaluation): the
        same function with one pass where the plain path makes about ten over the (P, hidden)
        pair tensors, which with 20,000 pairs (128 graphs) are most of a layer's time.

        The geometry columns linear in one box (centre offset, half extents) become per-node
        rows of a table, beside the relation embeddings and one row per non-linear column (the
        two gaps, the height overlap); one weighted ``embedding_bag`` sums each pair's six
        rows: subject, other, relation with weight 1, the three columns' rows weighted by the
        pair's values (tests/test_pair_placement.py checks it against the plain path)."""
        n = nodes.shape[0]
        w = self._inference_weights()
        if not shared:
            rows = 2 * n + self.relation.weight.shape[0]  # first row of the non-linear columns
            column_rows = torch.arange(rows, rows + 3, device=i.device).expand(len(i), 3)
            shared["index"] = torch.cat([torch.stack([2 * i, 2 * j + 1, relation + 2 * n], 1),
                                         column_rows], 1)  # (P, 6)
            shared["half_sum"] = half_m[i] + half_m[j]  # (P, 2)
            shared["z_overlap"] = _height_overlap(z_range, i, j)  # (P,)
            shared["ones"] = torch.ones(len(i), 3, dtype=nodes.dtype, device=nodes.device)
            shared["pair"] = torch.stack([i, j], 1)  # (P, 2)
            shared["plus_minus"] = torch.tensor([1.0, -1.0], dtype=centre_m.dtype,
                                                device=i.device).expand(len(i), 2).contiguous()
            # The pairs of graph_object_pairs come sorted by i: each node's messages are one
            # run of rows, summed by a gather (embedding_bag) rather than index_add's scatter.
            if len(i) and bool((i[1:] >= i[:-1]).all()):
                counts = torch.bincount(i, minlength=n)
                shared["runs"] = (torch.arange(len(i), device=i.device),
                                  torch.cumsum(counts, 0) - counts)
        # (N, 2H) viewed as (2N, H): row 2n is node n's subject row (bias included), row 2n + 1
        # its other row; both hold the geometry columns linear in one box (the centre offset
        # d = centre_i - centre_j and the half extents).
        per_node = inference_ops.linear(torch.cat([nodes, centre_m, half_m], 1), w["ends"],
                                        w["ends_bias"], relu=False).view(2 * n, -1)
        table = torch.cat([per_node, self.relation.weight, w["columns"]])
        # centre_i - centre_j as one weighted gather (indexing twice is slower)
        gap = F.embedding_bag(shared["pair"], centre_m, mode="sum",
                              per_sample_weights=shared["plus_minus"]).abs_().sub_(
                                  shared["half_sum"])  # (P, 2)
        weights = torch.cat([shared["ones"], gap, shared["z_overlap"][:, None]], 1)  # (P, 6)
        hidden = F.embedding_bag(shared["index"], table, mode="sum",
                                 per_sample_weights=weights.to(table.dtype)).relu_()  # (P, H)
        message = inference_ops.linear(hidden, w["message"], self.message[1].bias, relu=True)
        if "runs" in shared:
            summed = F.embedding_bag(shared["runs"][0], message, shared["runs"][1], mode="sum")
        else:
            summed = torch.zeros(n, message.shape[1], dtype=message.dtype,
                                 device=message.device).index_add_(0, i, message)
        return self.move(summed)

    def _inference_weights(self) -> dict:
        """The layer's linears as :meth:`_moves_inference` multiplies them (float32), cached
        per weight version: the subject and other rows of the input ``[node, centre, half
        extents]`` side by side, the non-linear geometry columns' rows, the message weight."""
        w_geo = self.geometry.weight  # (H, 9)
        sources = (self.subject.weight, self.subject.bias, self.other.weight, w_geo,
                   self.message[1].weight)

        def build():
            subject = torch.cat([self.subject.weight, w_geo[:, 0:2], w_geo[:, 2:4]], 1)
            other = torch.cat([self.other.weight, -w_geo[:, 0:2], w_geo[:, 4:6]], 1)
            return {"ends": torch.cat([subject, other], 0).contiguous(),
                    "ends_bias": torch.cat([self.subject.bias, torch.zeros_like(self.subject.bias)]),
                    "columns": w_geo[:, 6:9].T.contiguous(),
                    "message": self.message[1].weight.contiguous()}
        return inference_ops.cached(self, "weights", sources, build)

    def _moves_inference_gathered(self, nodes, geo, i, j, relation):
        """:meth:`_moves_inference` under ``torch.func.vmap`` (refinement's attempts), where
        ``embedding_bag`` has no batching rule: the pair tensors gathered by ``index_select``
        and written in place, five of them instead of the plain path's ten."""
        # Under torch.func.vmap (refinement's attempts) an in-place op needs its target batched
        # whenever its operand is: the node features always are, so they come first, and the
        # sum over pairs stays out of place.
        hidden = self.subject(nodes).index_select(0, i)  # (P, H)
        hidden.add_(self.other(nodes).index_select(0, j))
        hidden.add_(geo @ self.geometry.weight.T)  # (addmm_ has no vmap batching rule)
        hidden.add_(self.relation.weight.index_select(0, relation)).relu_()
        linear = self.message[1]
        message = torch.addmm(linear.bias, hidden, linear.weight.T).relu_()
        summed = torch.zeros(nodes.shape[0], message.shape[1], dtype=message.dtype,
                             device=message.device).index_add(0, i, message)
        return self.move(summed)


class Decoder(nn.Module):
    """``p(layout | graph, z)``: returns box parameters (N, 6) and angle log-probs (N, 24).

    The box parameters are room-normalized boxes (``box_coding="room"``) or the metric coding
    (:func:`params_to_boxes` turns them into boxes).
    """

    def __init__(self, cfg: SLNConfig):
        super().__init__()
        self.embed = _NodeEmbedding(cfg)
        self.gconv = GraphConvStack(cfg)
        self.box = head(cfg.node_dim, cfg.head_hidden_dim, 6)
        self.angle = head(cfg.node_dim, cfg.head_hidden_dim, cfg.num_angle_bins)
        self.pairs = nn.ModuleList(PairPlacement(cfg) for _ in range(cfg.pair_layers))

    def forward(self, batch: GraphBatch, z: torch.Tensor,
                size_log_median: torch.Tensor | None = None):
        """``size_log_median``: (N, 3) log median size of each node's class (metres), needed
        by the pair layers to see metric boxes."""
        nodes = self.embed.nodes(batch, z)  # (N, 128); z rows of room nodes are ignored
        preds = self.embed.pred(batch.triples[:, 1])  # (T, 128)
        nodes, _ = self.gconv(nodes, preds, batch.triples, need_preds=False)
        params, logp = self.box(nodes), F.log_softmax(self.angle(nodes), dim=1)
        if len(self.pairs):
            if size_log_median is None:
                raise ValueError("Decoder: the pair layers need size_log_median (N, 3)")
            params = self._place_pairs(batch, nodes, params, logp, size_log_median)
        return params, logp

    def _place_pairs(self, batch, nodes, params, logp, size_log_median):
        """Box parameters (N, 6) with the plan centres moved by the pair layers."""
        with torch.autocast(device_type=nodes.device.type, enabled=False):
            nodes, params = nodes.float(), params.float()
            pairs = graph_object_pairs(batch)
            relation = self.pairs[0].pair_relations(batch, *pairs)
            room = batch.room_size[batch.node_to_graph]  # (N, 3) metres
            # Sizes are what the box head says: the layers move boxes, they never resize them
            # (so the plausibility hinges cannot shrink furniture through them).
            ratio = params[:, 3:].detach().clamp(-MAX_LOG_SIZE_RATIO, MAX_LOG_SIZE_RATIO)
            size = torch.exp(size_log_median + ratio)  # (N, 3) metres
            # (N, 2) rotated footprint half extents: the upper corner of a box centred at 0
            _, half = box_losses.footprint_bounds(torch.cat([-size / 2, size / 2], 1),
                                                  logp.detach().argmax(1))
            bottom = params[:, 2] * room[:, 2]
            z_range = torch.stack([bottom, bottom + size[:, 2]], 1)
            centre = params[:, :2] * room[:, :2]  # (N, 2) metres
            shared: dict = {}
            for layer in self.pairs:
                centre = centre + layer(nodes, centre, half, z_range, pairs, relation, shared)
            return torch.cat([centre / room[:, :2], params[:, 2:]], 1)


_WALL_CLASS_MASK = torch.tensor([c in vocab.WALL_CLASSES for c in vocab.OBJECT_CLASSES])


def _quarter_turns(bins: torch.Tensor) -> torch.Tensor:
    """(N,) long: each yaw bin rounded to a quarter turn, 0..3 (:func:`box_losses.back_gaps`)."""
    quarter = vocab.NUM_ANGLE_BINS // 4
    return torch.round(bins.float() / quarter).long() % 4


@dataclass(frozen=True)
class LossTerms:
    """Training losses (scalars): ``total = box + angle + kl_weight * KL' + geometry``.

    ``kl`` is the plain KL (summed over latent dimensions, averaged over objects); the total
    uses its free-bits form when free bits are on. ``relation``, ``collision``, ``room``,
    ``size`` and ``floor`` are the (unweighted) plausibility terms (0 when off), summed over
    the posterior and prior decodes, ``ceiling`` and ``wall`` too (None when off); ``diversity`` and
    ``relative`` (posterior decode only) are None when off.
    """

    total: torch.Tensor
    box: torch.Tensor
    angle: torch.Tensor
    kl: torch.Tensor
    relation: torch.Tensor | None = None
    collision: torch.Tensor | None = None
    room: torch.Tensor | None = None
    size: torch.Tensor | None = None
    diversity: torch.Tensor | None = None
    floor: torch.Tensor | None = None
    relative: torch.Tensor | None = None
    ceiling: torch.Tensor | None = None
    wall: torch.Tensor | None = None

    def as_floats(self) -> dict[str, float]:
        names = ("total", "box", "angle", "kl", "relation", "collision", "room", "size",
                 "diversity", "floor", "relative", "ceiling", "wall")
        return {k: float(getattr(self, k).detach()) for k in names if getattr(self, k) is not None}


class LayoutModel(nn.Module):
    """3D-SLN (``cfg.kind == "sln"``) or the GCN ablation (``"gcn"``).

    With ``cfg.box_coding == "metric"`` the model holds per-class size statistics as buffers
    (saved in the state dict): ``size_log_median``, ``size_log_low``, ``size_log_high``, each
    (num_classes, 3), log metres; :meth:`set_size_statistics` fills them from training data.
    """

    def __init__(self, cfg: SLNConfig | None = None, **kwargs):
        super().__init__()
        self.cfg = cfg if cfg is not None else SLNConfig(**kwargs)
        self.encoder = Encoder(self.cfg) if self.cfg.kind == "sln" else None
        self.decoder = Decoder(self.cfg)
        if self.cfg.box_coding == "metric":
            c = self.cfg.num_classes
            self.register_buffer("size_log_median", torch.zeros(c, 3))
            self.register_buffer("size_log_low", torch.full((c, 3), -MAX_LOG_SIZE_RATIO))
            self.register_buffer("size_log_high", torch.full((c, 3), MAX_LOG_SIZE_RATIO))

    @property
    def has_encoder(self) -> bool:
        return self.encoder is not None

    @property
    def metric(self) -> bool:
        return self.cfg.box_coding == "metric"

    def set_size_statistics(self, median: np.ndarray, low: np.ndarray, high: np.ndarray) -> None:
        """Per-class sizes in metres, each (num_classes, 3): median, low and high of the range."""
        if not self.metric:
            raise ValueError("set_size_statistics: only the metric box coding uses them")
        for name, v in (("size_log_median", median), ("size_log_low", low), ("size_log_high", high)):
            t = torch.log(torch.as_tensor(np.asarray(v, np.float64)).clamp(min=1e-3)).float()
            getattr(self, name).copy_(t.to(getattr(self, name).device))

    def _node_rooms(self, batch: GraphBatch) -> torch.Tensor:
        return batch.room_size[batch.node_to_graph]  # (N, 3)

    def params_to_boxes(self, batch: GraphBatch, params: torch.Tensor) -> torch.Tensor:
        """Decoder box parameters (N, 6) -> room-normalized boxes (N, 6)."""
        if not self.metric:
            return params
        return params_to_boxes(params.float(), self._node_rooms(batch),
                               self.size_log_median[batch.classes])

    def box_targets(self, batch: GraphBatch) -> torch.Tensor:
        """(N, 6) ground-truth box parameters (what the box head should predict)."""
        if not self.metric:
            return batch.boxes
        return boxes_to_params(batch.boxes, self._node_rooms(batch),
                               self.size_log_median[batch.classes])

    def encode(self, batch: GraphBatch):
        """(mu, logvar), each (N, latent_dim); rows of room nodes are meaningless."""
        if self.encoder is None:
            raise InputError("encode: a GCN checkpoint has no encoder; use a 3D-SLN checkpoint")
        return self.encoder(batch, self.box_targets(batch))

    def decode_params(self, batch: GraphBatch, z: torch.Tensor):
        """Raw decoder output: box parameters (N, 6) and angle log-probabilities (N, 24)."""
        return self._decoder(batch, z)

    def _decoder(self, batch: GraphBatch, z: torch.Tensor):
        medians = self.size_log_median[batch.classes] if self.metric else None
        return self.decoder(batch, z, medians)

    def decode(self, batch: GraphBatch, z: torch.Tensor):
        """boxes (N, 6) room-normalized, angle log-probabilities (N, 24)."""
        params, logp = self._decoder(batch, z)
        return self.params_to_boxes(batch, params), logp

    def _moving_boxes_m(self, batch: GraphBatch, params: torch.Tensor) -> torch.Tensor:
        """(N, 6) metric boxes of float32 ``params`` (N, 6) whose sizes carry no gradient.

        The hinges and the relative term move boxes, never resize them: shrinking furniture
        would satisfy relations and avoid collisions too, and the network learns that shortcut
        fast."""
        if self.metric:
            boxes_n = self.params_to_boxes(batch, torch.cat([params[:, :3],
                                                             params[:, 3:].detach()], 1))
        else:
            b = self.params_to_boxes(batch, params)
            centre, half = (b[:, :3] + b[:, 3:]) / 2, ((b[:, 3:] - b[:, :3]) / 2).detach()
            boxes_n = torch.cat([centre - half, centre + half], 1)
        room = self._node_rooms(batch)
        return boxes_n * torch.cat([room, room], 1)

    def _geometry(self, batch: GraphBatch, params: torch.Tensor, angle_logp: torch.Tensor,
                  pairs: torch.Tensor, allowed: torch.Tensor, on_floor: torch.Tensor | None,
                  geometry: GeometryWeights):
        """Plausibility terms of decoded parameters: (relation, collision, room, size, floor),
        unweighted; ``geometry`` gives the contact factor and the overlap tolerance."""
        obj = batch.object_mask
        room = self._node_rooms(batch)
        params = params.float()
        boxes_m = self._moving_boxes_m(batch, params)
        sizes = None
        if self.metric:
            c = batch.classes
            sizes = (params[:, 3:] + self.size_log_median[c], self.size_log_low[c],
                     self.size_log_high[c])
        return box_losses.plausibility_terms(boxes_m, angle_logp.detach().argmax(1),
                                             batch.triples, room, pairs, allowed, obj, sizes,
                                             contact_weight=geometry.contact, on_floor=on_floor,
                                             overlap_tolerance=geometry.overlap_tolerance,
                                             unrelated_factor=geometry.unrelated,
                                             unrelated_clearance=geometry.unrelated_clearance)

    @staticmethod
    def _prior_latents(z: torch.Tensor, obj: torch.Tensor, generator: torch.Generator | None,
                       source: str) -> torch.Tensor:
        """(N, 64) latents of a prior decode in training, given the step's posterior latents
        ``z (N, 64)`` and the object mask ``obj (N,)``: fresh N(0, I) noise, or for
        ``"aggregate"`` the objects' rows of ``z``, detached (the terms train the decoder, not
        the encoder) and shuffled among the batch's objects (room nodes keep the noise)."""
        fresh = torch.randn(z.shape, generator=generator, device=z.device)
        if source == "normal":
            return fresh
        rows = obj.nonzero()[:, 0]  # (M,)
        order = torch.randperm(len(rows), generator=generator, device=z.device)
        return fresh.index_put((rows,), z.detach()[rows[order]])

    def loss(self, batch: GraphBatch, kl_weight: float = 0.1,
             generator: torch.Generator | None = None, *, free_bits: float = 0.0,
             geometry: GeometryWeights | None = None) -> LossTerms:
        """L1(box) + NLL(angle) + kl_weight * KL over object nodes (room nodes excluded), plus
        the optional plausibility terms of ``geometry``.

        For ``sln`` z is drawn from the posterior (reparameterized); for ``gcn`` it is N(0, 1)
        noise and the KL term is 0. ``free_bits`` (nats per latent dimension, 0: off): the KL of
        each dimension, averaged over the batch's objects, enters the total as
        ``max(KL_d, free_bits)``, so no dimension is pushed below it (against posterior collapse).
        """
        obj = batch.object_mask
        n = batch.classes.shape[0]
        eps = torch.randn(n, self.cfg.latent_dim, generator=generator,
                          device=batch.classes.device)  # (N, 64)
        if self.encoder is not None:
            mu, logvar = self.encoder(batch, self.box_targets(batch))
            z = mu + torch.exp(0.5 * logvar) * eps
            # Summed over the latent dimensions, averaged over objects (the authors' code).
            kl_d = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())[obj]).mean(0)  # (64,)
            kl = kl_d.sum()
            kl_opt = torch.clamp(kl_d, min=free_bits).sum() if free_bits > 0 else kl
        else:
            z = eps
            kl = kl_opt = torch.zeros((), device=eps.device)
        params, angle_logp = self._decoder(batch, z)
        target = self.box_targets(batch)
        box = F.l1_loss(params[obj].float(), target[obj])
        angle = F.nll_loss(angle_logp[obj], batch.angles[obj])
        total = box + angle + kl_weight * kl_opt
        if geometry is None or not geometry.enabled:
            return LossTerms(total, box, angle, kl)

        pairs = box_losses.same_graph_pairs(batch.num_objects, _graph_offsets(batch),
                                            device=eps.device)
        with torch.no_grad():  # pairs that overlap in the ground truth may overlap
            room = self._node_rooms(batch)
            gt_m = batch.boxes * torch.cat([room, room], 1)
            allowed = box_losses.penetration(gt_m, batch.angles, pairs) > 0.01
            rug = vocab.CLASS_INDEX.get("rug", -1)
            allowed |= (batch.classes[pairs[:, 0]] == rug) | (batch.classes[pairs[:, 1]] == rug)
            # Objects standing on the floor in the ground truth (rugs included) stay there.
            on_floor = obj & (gt_m[:, 2] < 0.01) if geometry.floor > 0 else None
            # Objects hanging from the ceiling in the ground truth (top at the ceiling, bottom
            # off the floor: the training rooms' ceiling and pendant lamps) stay there.
            hanging = (obj & (gt_m[:, 2] >= 0.01) & (gt_m[:, 5] > room[:, 2] - 0.01)
                       if geometry.ceiling > 0 else None)
            # Wall furniture with its back at a wall in the ground truth stays there.
            backed = gt_sides = None
            if geometry.wall > 0:
                gt_sides = _quarter_turns(batch.angles)
                backed = (obj & _WALL_CLASS_MASK.to(obj.device)[batch.classes]
                          & (box_losses.back_gaps(gt_m, room, gt_sides).abs() < 0.03))
        terms = list(self._geometry(batch, params, angle_logp, pairs, allowed, on_floor, geometry))
        ceiling = self._ceiling(batch, params, hanging) if hanging is not None else None
        wall = self._wall(batch, params, gt_sides, backed) if backed is not None else None
        if geometry.prior_samples:
            z_prior = self._prior_latents(z, obj, generator, geometry.prior_latents)
            p_params, p_logp = self._decoder(batch, z_prior)
            terms = [a + b for a, b in zip(terms, self._geometry(batch, p_params, p_logp, pairs,
                                                                 allowed, on_floor, geometry))]
            if ceiling is not None:
                ceiling = ceiling + self._ceiling(batch, p_params, hanging)
            if wall is not None:  # towards the wall the sample's own yaw backs onto
                wall = wall + self._wall(batch, p_params,
                                         _quarter_turns(p_logp.detach().argmax(-1)), backed,
                                         reach=geometry.wall_reach)
        relation, collision, room_t, size, floor = terms
        total = (total + geometry.relation * relation + geometry.collision * collision
                 + geometry.room * room_t + geometry.size * size + geometry.floor * floor)
        if ceiling is not None:
            total = total + geometry.ceiling * ceiling
        if wall is not None:
            total = total + geometry.wall * wall
        relative = None
        if geometry.relative > 0:
            relative = self._relative_gaps(batch, params, angle_logp, gt_m)
            total = total + geometry.relative * relative
        diversity = None
        if geometry.prior_samples and geometry.diversity > 0:
            # A second prior sample of the same graphs; only the pair's distance is trained
            # (the hinges above already reach every prior sample, the two being alike in law).
            z_other = self._prior_latents(z, obj, generator, geometry.prior_latents)
            o_params, _ = self._decoder(batch, z_other)
            first = self.params_to_boxes(batch, p_params.float())
            other = self.params_to_boxes(batch, o_params.float())
            centre = lambda b: (b[obj, :2] + b[obj, 3:5]) / 2  # (M, 2) room-normalized
            diversity = box_losses.diversity_hinge(centre(first), centre(other),
                                                   geometry.diversity_margin)
            total = total + geometry.diversity * diversity
        return LossTerms(total, box, angle, kl, relation, collision, room_t, size, diversity,
                         floor, relative, ceiling, wall)

    def _ceiling(self, batch: GraphBatch, params: torch.Tensor, hanging: torch.Tensor
                 ) -> torch.Tensor:
        """:func:`box_losses.ceiling_gap` of decoded ``params`` (N, 6); sizes detached as in
        the hinges, so the term lifts a lamp, it does not stretch it to the ceiling."""
        boxes_m = self._moving_boxes_m(batch, params.float())
        return box_losses.ceiling_gap(boxes_m, self._node_rooms(batch), hanging,
                                      batch.object_mask)

    def _wall(self, batch: GraphBatch, params: torch.Tensor, sides: torch.Tensor,
              backed: torch.Tensor, reach: float = 0.0) -> torch.Tensor:
        """:func:`box_losses.wall_gap` of decoded ``params`` (N, 6) with the quarter turns
        ``sides`` (N,); sizes detached as in the hinges: the term moves furniture to the wall,
        it does not stretch it there."""
        boxes_m = self._moving_boxes_m(batch, params.float())
        return box_losses.wall_gap(boxes_m, self._node_rooms(batch), sides, backed,
                                   batch.object_mask, reach=reach)

    def _relative_gaps(self, batch: GraphBatch, params: torch.Tensor, angle_logp: torch.Tensor,
                       gt_m: torch.Tensor) -> torch.Tensor:
        """Mean :func:`box_losses.relative_gap_error` of the graph's triples (metres), for the
        posterior decode ``params`` (N, 6) against the ground truth ``gt_m`` (N, 6) metres.
        Sizes are detached like in the hinges: the term moves boxes, it does not resize them."""
        t = batch.triples[batch.triples[:, 1] != vocab.PREDICATE_INDEX[vocab.IN_ROOM]]
        if not len(t):
            return params.sum() * 0
        boxes_m = self._moving_boxes_m(batch, params.float())
        return box_losses.relative_gap_error(boxes_m, angle_logp.detach().argmax(1), gt_m,
                                             batch.angles, t).mean()


def _graph_offsets(batch: GraphBatch) -> list[int]:
    """Index of each graph's first node (each graph: its objects, then its room node)."""
    offsets, start = [], 0
    for n in batch.num_objects:
        offsets.append(start)
        start += n + 1
    return offsets
