"""Validation during training: scene-graph accuracy of one decoded sample per fixed graph.

:func:`validation_graphs` fixes the graphs (seeded); :func:`validate` decodes one sample of each
(prior ``"normal"`` during training, the fitted prior at the end) and scores it without and with
the ``__in_room__`` edges, judged on the raw decoded boxes and after the clip into the room.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np
import torch

from ..data.layout import Layout, denormalize_boxes
from .model import GraphBatch, LayoutModel, collate, fit_boxes_to_room, sanitize_boxes
from .prior import autocast, covariance_factor, sample_prior


@dataclass(frozen=True)
class ValidationResult:
    """Scene-graph accuracy of one sample per validation graph.

    Members:
        accuracy: satisfied / total over the graphs' relations, ``__in_room__`` edges excluded.
        accuracy_with_room: the same with the room edges, judged on the raw decoded boxes
            (before they are clipped into the room, which would satisfy them by construction).
        accuracy_with_room_clipped: room edges judged after clipping (always satisfied: the
            number the authors' script reports).
        num_graphs, num_relations: what was counted.
        prior: the latent prior used (``"normal"`` during training, ``"fitted"`` at the end).
    """

    accuracy: float
    accuracy_with_room: float
    accuracy_with_room_clipped: float
    num_graphs: int
    num_relations: int
    prior: str

    def to_dict(self) -> dict:
        return asdict(self)


def validation_graphs(layouts: Sequence[Layout], n: int, seed: int, cutoffs=None,
                      partners_per_object: int = 1):
    """The fixed validation set: one sampled graph for each of the first ``n`` layouts."""
    from ..data import relations

    rng = np.random.default_rng(seed)
    chosen = list(layouts[:n])
    return [relations.sample_training_graph(lay, rng, partners_per_object=partners_per_object,
                                            cutoffs=cutoffs) for lay in chosen], chosen


@torch.no_grad()
def decode_layouts(model: LayoutModel, batch: GraphBatch, graphs, z: torch.Tensor,
                   precision: str = "float32") -> tuple[list[Layout], list[np.ndarray]]:
    """Decode a batch into clipped Layouts, and report which raw boxes lay inside the room.

    Returns:
        layouts: G layouts (boxes sanitized, then clipped into the room).
        inside_raw: G arrays (O_g,) bool: object inside the room *before* clipping.
    """
    from ..eval.metrics import objects_in_room

    was_training = model.training
    model.eval()
    try:
        with autocast(precision, batch.classes.device):
            boxes, angle_logp = model.decode(batch, z)
    finally:
        model.train(was_training)
    boxes_g = batch.split_objects(boxes.float())
    bins_g = batch.split_objects(angle_logp.argmax(1))
    layouts, inside = [], []
    for g, graph in enumerate(graphs):
        room = batch.room_size[g].tolist()
        b = denormalize_boxes(sanitize_boxes(boxes_g[g].cpu().numpy(), model.cfg.min_box_side),
                              room)
        bins = bins_g[g].cpu().numpy()
        inside.append(objects_in_room(b, bins, room))
        layouts.append(Layout.from_arrays(room, [o.cls for o in graph.objects],
                                          fit_boxes_to_room(b, bins, room), bins,
                                          [o.attribute for o in graph.objects],
                                          clip_to_room=True))
    return layouts, inside


def validate(model: LayoutModel, graphs, layouts, *, prior: str = "normal", seed: int = 0,
             prior_mean=None, prior_cov=None, precision: str = "float32", device="cpu",
             batch_size: int = 256) -> ValidationResult:
    """Scene-graph accuracy of one decoded sample per graph (room sizes from ``layouts``)."""
    from ..eval.metrics import scene_graph_accuracy, summarize_accuracy

    gen = torch.Generator().manual_seed(seed)
    factor = covariance_factor(prior_cov) if prior == "fitted" else None
    raw, clipped = [], []
    for start in range(0, len(graphs), batch_size):
        gs, ls = graphs[start:start + batch_size], layouts[start:start + batch_size]
        batch = collate(gs, [lay.room_size for lay in ls], device=device)
        z = sample_prior(batch.classes.shape[0], model.cfg.latent_dim, gen, prior,
                         prior_mean, factor, device)
        outs, inside = decode_layouts(model, batch, gs, z, precision)
        for out, graph, ins in zip(outs, gs, inside):
            raw.append(scene_graph_accuracy(out, graph, room_satisfied=ins))
            clipped.append(scene_graph_accuracy(out, graph))
    s_raw, s_clip = summarize_accuracy(raw), summarize_accuracy(clipped)
    n_rel = sum(len(r.satisfied) for r in raw)
    return ValidationResult(s_raw.accuracy, s_raw.accuracy_with_room, s_clip.accuracy_with_room,
                            len(graphs), n_rel, prior)
