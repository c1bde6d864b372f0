"""The physical and graph terms of the refinement loss: keep the room physical and the graph true.

Image terms only see pixels: nothing in them stops two night stands from sliding into the bed
they stand beside, a wardrobe from leaving the room through a wall the camera does not see, or
a lamp from leaving the night stand it is "on". Three hinges (metres, 0 when satisfied; the same
rules the generator is trained with, :mod:`pipeline.generator.box_losses`) add that:

* ``relation``: mean over the graph's relations of the distance by which each misses its
  predicate's rule (left of, touching, on, ...), from the paper's relation definitions;
* ``penetration``: sum over object pairs the graph does not allow to overlap (not related by
  on / inside / surrounding, no rug; :func:`pipeline.eval.metrics.graph_overlap_exempt`) of the
  smallest move that separates them, divided by the number of objects (a mean over pairs
  would dilute the few that collide among the O^2 / 2);
* ``outside``: mean over objects of how far each box leaves the room.

The yaw is the continuous circular soft-argmax of refinement, so footprints rotate smoothly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch

from ..generator.box_losses import outside_room, penetration, relation_violation
from ..graph import vocab
from ..graph.scene_graph import SceneGraph

_BIN = 2 * math.pi / vocab.NUM_ANGLE_BINS  # radians per angle bin


@dataclass(frozen=True)
class GraphGeometry:
    """What the hinges need of a scene graph, as tensors.

    Members:
        triples: (T, 3) int64 ``(subject, predicate index, object)`` object-index triples.
        pairs: (P, 2) int64 object pairs ``i < j`` that must not interpenetrate.
        room: (3,) float32 room size, metres.
    """

    triples: torch.Tensor
    pairs: torch.Tensor
    room: torch.Tensor


def graph_geometry(graph: SceneGraph, room_size: Sequence[float]) -> GraphGeometry:
    """The relation triples, the pairs that may not overlap and the room of one graph."""
    from ..eval.metrics import graph_overlap_exempt

    triples = [(s, vocab.PREDICATE_INDEX[p], o) for s, p, o in graph.relations]
    exempt = graph_overlap_exempt(graph)  # (O, O)
    n = graph.num_objects
    iu = np.triu_indices(n, 1)
    keep = ~exempt[iu]
    pairs = np.stack([iu[0][keep], iu[1][keep]], 1) if n > 1 else np.zeros((0, 2), np.int64)
    return GraphGeometry(torch.tensor(np.asarray(triples, np.int64).reshape(-1, 3)),
                         torch.tensor(np.asarray(pairs, np.int64).reshape(-1, 2)),
                         torch.tensor(np.asarray(room_size, np.float32)))


def physical_terms(geometry: GraphGeometry, centers: torch.Tensor, sizes: torch.Tensor,
                   yaw: torch.Tensor) -> dict[str, torch.Tensor]:
    """The three hinges for A candidate layouts of one graph.

    Shapes: centers, sizes (A, O, 3) metres; yaw (A, O) radians (or without the A dimension).
    Returns ``{"relation", "penetration", "outside"}``, each (A,) (or scalar) metres.
    """
    single = centers.dim() == 2
    if single:
        centers, sizes, yaw = centers[None], sizes[None], yaw[None]
    a, o = centers.shape[:2]
    boxes = torch.cat([centers - sizes / 2, centers + sizes / 2], -1).reshape(a * o, 6)
    bins = (yaw / _BIN).reshape(a * o)  # fractional bins: footprints turn continuously
    offsets = (torch.arange(a) * o)[:, None, None]  # attempt a's objects are rows a*o .. a*o+o-1
    zero = centers.sum((1, 2)) * 0.0  # (A,), attached: a term with nothing to measure
    out = {}
    t = geometry.triples
    if len(t):
        tt = (t[None] + offsets * torch.tensor([1, 0, 1])).reshape(-1, 3)
        out["relation"] = relation_violation(boxes, bins, tt).reshape(a, -1).mean(1)
    else:
        out["relation"] = zero
    if len(geometry.pairs):
        pp = (geometry.pairs[None] + offsets).reshape(-1, 2)
        # per object, not per pair: O^2 / 2 pairs would dilute the few that collide
        out["penetration"] = penetration(boxes, bins, pp).reshape(a, -1).sum(1) / o
    else:
        out["penetration"] = zero
    out["outside"] = outside_room(boxes, bins, geometry.room.to(boxes)).reshape(a, o).mean(1)
    return {k: v[0] for k, v in out.items()} if single else out
