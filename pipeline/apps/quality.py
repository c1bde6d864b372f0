"""Generator quality on graphs of every size and density: raw and delivered side by side.

The paper's Table 1 samples its test graphs the way training does (one partner per object, full
rooms). Users write sparse graphs ("a bed and a night stand") and tools emit dense ones (every
pair related), so this evaluation draws, per reference room of a split, one of

* ``paper``: the full room, one random partner per object (the paper's sampling);
* ``sparse``: a random subset of 2..O objects (supports kept), 1-3 partners per object;
* ``dense``: the full room or a subset, every pair related;

or, with :func:`neighbour_test_graphs`, graphs that relate each object to a near neighbour (as
people write them: "a night stand touching the bed");

and scores one sample per graph twice: the **raw** decoder output (denormalized, nothing else)
and the **delivered** layout (after the post-processing of
:meth:`pipeline.generator.sampling.LayoutGenerator.to_layout`). Columns:

* scene-graph accuracy without room edges, overall, for touching and "on" relations, and by
  graph size (2-4, 5-8, 9-14, 15-20 objects);
* ``col_obj`` / ``col_scene``: share of objects in a colliding pair / of layouts with any
  (:func:`pipeline.eval.metrics.objects_in_collision`; pairs the ground truth or the graph stacks,
  and rugs, are exempt);
* ``at_wall``: share of wall furniture whose back is within 5 cm of the wall behind it
  (:func:`pipeline.eval.metrics.backs_to_wall`).
* ``floating``: share of objects resting on nothing (bottom above the floor and over no other
  object's top) or, for hanging lamps, hanging from nothing (top below the ceiling;
  :func:`pipeline.eval.metrics.unsupported_objects`);
* ``size_plausible``: share of objects whose width, depth and height all lie in the class's
  training range (0.5-99.5 percentile widened 10 %, :func:`pipeline.data.sizes.class_size_ranges`);
* ``size_distance``: per-class Wasserstein distance of log sizes to the reference split's;
* ``out_of_room``: share of objects leaving the room by more than 5 cm;
* diversity: position STD (room-normalized, as Table 1) over ``samples`` samples of one graph;
* ``active_dims``: latent dimensions with KL > 0.01 nats (3D-SLN only).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch

from ..data import relations
from ..data.layout import Layout, normalize_boxes
from ..eval import metrics
from ..eval.plausibility import PlausibilityTally
from ..generator.model import collate
from ..graph import vocab
from ..graph.scene_graph import SceneGraph

SIZE_BUCKETS = ((2, 4), (5, 8), (9, 14), (15, 20))
GRAPH_KINDS = ("paper", "sparse", "dense")


@dataclass(frozen=True)
class TestGraph:
    """One evaluation graph with the room it was read from (objects in the same order)."""

    graph: SceneGraph
    reference: Layout
    kind: str


def mixed_test_graphs(layouts: Sequence[Layout], n: int, seed: int, cutoffs=None,
                      kinds=(0.4, 0.4, 0.2)) -> list[TestGraph]:
    """``n`` graphs from the first ``n`` layouts: paper / sparse / dense with probabilities
    ``kinds``; same seed, same graphs."""
    rng = np.random.default_rng([int(seed), 13])
    out = []
    for lay in list(layouts)[:n]:
        kind = GRAPH_KINDS[int(rng.choice(3, p=np.asarray(kinds) / np.sum(kinds)))]
        k = 1
        if kind == "sparse":
            lay = relations.random_sub_layout(lay, rng) if lay.num_objects > 2 else lay
            k = int(rng.integers(1, 4))
        elif kind == "dense":
            if lay.num_objects > 2 and rng.random() < 0.5:
                lay = relations.random_sub_layout(lay, rng)
            k = max(1, lay.num_objects - 1)
        graph = relations.sample_training_graph(lay, rng, partners_per_object=k, cutoffs=cutoffs)
        out.append(TestGraph(graph, lay, kind))
    return out


def neighbour_test_graphs(layouts: Sequence[Layout], n: int, seed: int,
                          cutoffs=None) -> list[TestGraph]:
    """``n`` graphs from the first ``n`` layouts written about neighbours, as people write them
    (:func:`pipeline.data.relations.sample_neighbour_graph`): half of them of the whole room,
    half of a random sub-room of 2..O objects; same seed, same graphs."""
    rng = np.random.default_rng([int(seed), 17])
    out = []
    for lay in list(layouts)[:n]:
        if lay.num_objects > 2 and rng.random() < 0.5:
            lay = relations.random_sub_layout(lay, rng)
        graph = relations.sample_neighbour_graph(lay, rng, cutoffs=cutoffs)
        out.append(TestGraph(graph, lay, "neighbour"))
    return out


def _nan(value):
    return float("nan") if value is None else value


class _Tally:
    """Accuracy (overall, touching, on, by graph kind) and out-of-room on top of the shared
    plausibility tally (collisions, sizes, accuracy by graph size)."""

    def __init__(self):
        self.ok = self.total = 0
        self.touch_ok = self.touch_total = self.on_ok = self.on_total = 0
        self.by_kind: dict[str, list[int]] = {}
        self.outside = 0
        self.physical = PlausibilityTally(SIZE_BUCKETS)

    def add(self, tg: TestGraph, boxes: np.ndarray, bins: np.ndarray, exempt: np.ndarray,
            ranges: dict, tolerance: float) -> None:
        graph, room = tg.graph, tg.reference.room_size
        classes = [o.cls for o in graph.objects]
        if graph.relations:
            m = relations.relation_matrix(boxes, bins)
            rel = graph.relations
            sat = np.array([m[s, o] == vocab.PREDICATE_INDEX[p] for s, p, o in rel])
            self.ok += int(sat.sum())
            self.total += len(sat)
            touch = np.array(["touching" in p for _, p, _ in rel])
            on = np.array([p == "on" for _, p, _ in rel])
            self.touch_ok += int(sat[touch].sum())
            self.touch_total += int(touch.sum())
            self.on_ok += int(sat[on].sum())
            self.on_total += int(on.sum())
            t = self.by_kind.setdefault(tg.kind, [0, 0])
            t[0] += int(sat.sum())
            t[1] += len(sat)
            self.physical.add_accuracy(graph.num_objects, sat)
        self.physical.add(boxes, bins, classes, exempt, ranges,
                          metrics.MetricSettings.collision_fraction, ceiling=room[2],
                          room_size=room)
        inside = metrics.objects_in_room(boxes, bins, room, tolerance)
        self.outside += int((~inside).sum())

    def summary(self, reference_sizes: dict) -> dict:
        frac = lambda a, b: a / b if b else float("nan")  # noqa: E731
        phys = self.physical.summary(reference_sizes, with_sizes=True)
        objects = self.physical.objects
        return {
            "accuracy": frac(self.ok, self.total),
            "touching": frac(self.touch_ok, self.touch_total),
            "on": frac(self.on_ok, self.on_total),
            "by_size": {k: _nan(v) for k, v in phys["accuracy_by_size"].items()},
            "by_kind": {k: frac(*v) for k, v in sorted(self.by_kind.items())},
            "col_obj": _nan(phys["col_obj"]),
            "col_scene": _nan(phys["col_scene"]),
            "collision_free": 1 - _nan(phys["col_scene"]),
            "floating": _nan(phys["floating"]),
            "at_wall": _nan(phys["at_wall"]),
            "size_plausible": _nan(phys["size_plausible"]),
            "out_of_room": frac(self.outside, objects),
            "num_relations": self.total,
            "num_objects": objects,
            "size_distance": _nan(phys["size_distance"]),
        }


@torch.no_grad()
def generator_quality(generator, test_graphs: Sequence[TestGraph], *, ranges: dict, seed: int = 0,
                      prior: str = "fitted", samples: int = 10, diversity_graphs: int = 100,
                      batch_graphs: int = 128, tolerance: float = 0.05) -> dict:
    """Raw and delivered metrics of one sample per graph, diversity over ``samples`` samples
    of the first ``diversity_graphs`` graphs, and the active latent dimensions."""
    raw, delivered = _Tally(), _Tally()
    ref_sizes: dict[str, list] = {}
    for tg in test_graphs:
        lay = tg.reference
        for cls, sz in zip(lay.classes, lay.boxes[:, 3:] - lay.boxes[:, :3]):
            ref_sizes.setdefault(cls, []).append(sz)
    for start in range(0, len(test_graphs), batch_graphs):
        chunk = test_graphs[start:start + batch_graphs]
        graphs = [tg.graph for tg in chunk]
        rooms = [tg.reference.room_size for tg in chunk]
        z = [generator.prior_sample(g, 1, seed * 1_000_003 + start + i, prior=prior)[0]
             for i, g in enumerate(graphs)]
        boxes, logp, batch = generator.decode_batch(graphs, z, rooms)
        bg, lg = batch.split_objects(boxes), batch.split_objects(logp)
        for tg, b, lp, room in zip(chunk, bg, lg, rooms):
            exempt = metrics.overlap_exempt(relations.relation_matrix(
                tg.reference.boxes, tg.reference.angle_bins), tg.reference.classes)
            exempt |= metrics.graph_overlap_exempt(tg.graph)
            bins = lp.argmax(-1).cpu().numpy()
            raw.add(tg, generator.to_raw_layout(tg.graph, b, lp, room).boxes, bins, exempt,
                    ranges, tolerance)
            out = generator.to_layout(tg.graph, b, lp, room)
            delivered.add(tg, out.boxes, out.angle_bins, exempt, ranges, tolerance)
    result = {"raw": raw.summary(ref_sizes), "delivered": delivered.summary(ref_sizes)}
    # Diversity: S samples of each of the first graphs, each in its reference room.
    stds = []
    for g, tg in enumerate(test_graphs[:diversity_graphs]):
        z = generator.prior_sample(tg.graph, samples, seed + 100_000 + g, prior=prior)
        room = tg.reference.room_size
        boxes, logp, batch = generator.decode_batch([tg.graph] * samples, list(z),
                                                    [room] * samples)
        # Per sample, the objects only (the batch also holds each graph's room node).
        raws = [generator.to_raw_layout(tg.graph, bb, lp, room)
                for bb, lp in zip(batch.split_objects(boxes), batch.split_objects(logp))]
        b = np.stack([normalize_boxes(lay.boxes, room) for lay in raws])  # (S, O, 6)
        bins = np.stack([lay.angle_bins for lay in raws])  # (S, O)
        stds.append(metrics.diversity_std(b, bins))
    result["std_position"] = float(np.mean(np.concatenate([d.position for d in stds]))) if stds \
        else float("nan")
    result["std_rotation_bins"] = float(np.mean(np.concatenate([d.rotation_bins for d in stds]))) \
        if stds else float("nan")
    result["active_dims"] = active_dims(generator, test_graphs[:500])
    return result


@torch.no_grad()
def active_dims(generator, test_graphs: Sequence[TestGraph], threshold: float = 0.01) -> int | None:
    """Latent dimensions with mean KL > ``threshold`` over the graphs' posteriors (None: GCN)."""
    model = generator.model
    if not model.has_encoder or not test_graphs:
        return None
    mus, logvars = [], []
    for start in range(0, len(test_graphs), 128):
        chunk = test_graphs[start:start + 128]
        batch = collate([t.graph for t in chunk], [t.reference.room_size for t in chunk],
                        [t.reference for t in chunk], device=generator.device)
        mu, logvar = model.encode(batch)
        mus.append(mu[batch.object_mask].float().cpu().numpy())
        logvars.append(logvar[batch.object_mask].float().cpu().numpy())
    return metrics.active_latent_dims(np.concatenate(mus), np.concatenate(logvars), threshold)


def format_quality(name: str, q: dict) -> str:
    """Markdown rows (raw, delivered) of one generator's quality."""
    def row(kind):
        r = q[kind]
        sizes = " / ".join(f"{100 * r['by_size'].get(f'{lo}-{hi}', float('nan')):.1f}"
                           for lo, hi in SIZE_BUCKETS)
        return (f"| {name} | {kind} | {100 * r['accuracy']:.1f} | {100 * r['touching']:.1f} | "
                f"{100 * r['on']:.1f} | {sizes} | {100 * r['col_obj']:.1f} | "
                f"{100 * r['collision_free']:.1f} | {100 * r['floating']:.1f} | "
                f"{100 * r.get('at_wall', float('nan')):.1f} | "
                f"{100 * r['size_plausible']:.1f} | "
                f"{r.get('size_distance', float('nan')):.3f} | {100 * r['out_of_room']:.1f} |")
    return "\n".join([row("raw"), row("delivered")])


QUALITY_HEADER = (
    "| generator | output | acc. | touching | on | acc. by size 2-4 / 5-8 / 9-14 / 15-20 | "
    "Col_obj % | collision-free % | floating % | at wall % | size plausible % | size dist. | "
    "out of room % |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)
