"""The shipped 3D-SLN checkpoint's raw quality on fixed graphs stays where it was measured.

40 rooms of the test split (rooms 0..39, procedural, no cache needed), one training-style graph
each (seeded), two raw samples per graph (the decoder's own boxes, no post-processing), each in
its reference room. Measured with the shipped ``scenes/checkpoints/sln.pt`` on the
``bedroom-2`` rooms (the values are beside the bounds in BANDS; the bounds leave a wide margin,
since the decoder runs in float32 and another CPU may round differently):

* per class (classes with at least 4 sampled objects), the median over its objects of
  ``volume / volume of the class's median training size`` (the checkpoint's ``size_ranges``,
  :func:`pipeline.data.sizes.class_size_ranges`) lies in [0.6, 1.6];
* the raw collision share (colliding / eligible pairs, :func:`pipeline.eval.metrics.collisions`,
  pairs the reference or the graph stacks and rugs exempt) is below 3 % (measured 0.40 % with
  p4b5, 1.06 % with p4b4);
* the raw out-of-room share (objects leaving the room by more than 5 cm) is below 5 %
  (measured 1.72 %; 0.86 %);
* the raw scene-graph accuracy (room edges left out) is above 88 % (measured 98.2 %; 97.4 %).

A decoder whose boxes are all scaled 1.6x about their centres (volume x4.1) fails every one of
these (measured with the previous checkpoint on the previous rooms: median volume ratios
2.98 .. 4.7, collisions 5.2 %, out of room 70 %, accuracy 73.3 %).
"""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.data import dataset, procedural, relations
from pipeline.eval import metrics
from pipeline.generator.checkpoint import DEFAULT_CHECKPOINT

NUM_GRAPHS = 40
SAMPLES = 2
MIN_CLASS_COUNT = 4  # classes with fewer sampled objects are too noisy for a median
BANDS = {  # measured: shipped checkpoint (p4b5) / every box scaled 1.6x
    "volume_ratio": (0.6, 1.6),  # per class 0.81 (pendant_lamp) .. 1.18 (plant) / 2.98 .. 4.7
    "max_collision": 0.03,  # 0.0040 / 0.052
    "max_out_of_room": 0.05,  # 0.0172 / 0.70
    "min_accuracy": 0.88,  # 0.982 / 0.733
}


def fixed_graphs():
    """(graph, reference layout) of the first NUM_GRAPHS test-split rooms, seeded graphs."""
    seed = dataset.SPLIT_SEEDS["test"]
    rooms = [procedural.generate_room(procedural.room_seed(seed, i)) for i in range(NUM_GRAPHS)]
    return [(relations.sample_training_graph(lay, np.random.default_rng([11, i])), lay)
            for i, lay in enumerate(rooms)]


def raw_quality(gen) -> dict:
    """The measured numbers (see the module docstring) of ``gen`` on :func:`fixed_graphs`."""
    median = {c: np.prod(r["median"]) for c, r in gen.meta["size_ranges"].items()}
    ratios: dict[str, list[float]] = {}
    hit = checked = out = seen = ok = total = 0
    for g, (graph, ref) in enumerate(fixed_graphs()):
        exempt = metrics.overlap_exempt(relations.relation_matrix(ref.boxes, ref.angle_bins),
                                        ref.classes) | metrics.graph_overlap_exempt(graph)
        for lay in gen.sample(graph, SAMPLES, seed=1000 + g, raw=True, room_size=ref.room_size):
            for cls, v in zip(lay.classes, metrics.box_volume(lay.boxes)):
                ratios.setdefault(cls, []).append(v / median[cls])
            col = metrics.collisions(lay.boxes, lay.angle_bins, exempt=exempt)
            hit, checked = hit + len(col.pairs), checked + col.num_checked
            inside = metrics.objects_in_room(lay.boxes, lay.angle_bins, ref.room_size)
            out, seen = out + int((~inside).sum()), seen + len(inside)
            sat = metrics.relations_satisfied(lay.boxes, lay.angle_bins, graph)
            ok, total = ok + int(np.sum(sat)), total + len(sat)
    return {
        "volume_ratio": {c: float(np.median(r)) for c, r in ratios.items()
                         if len(r) >= MIN_CLASS_COUNT},
        "counts": {c: len(r) for c, r in ratios.items()},
        "collision": hit / checked, "out_of_room": out / seen, "accuracy": ok / total,
    }


@pytest.fixture(scope="module")
def quality():
    from pipeline.generator.sampling import LayoutGenerator

    return raw_quality(LayoutGenerator.load(DEFAULT_CHECKPOINT))


def test_raw_sizes_are_near_each_class_typical_size(quality):
    lo, hi = BANDS["volume_ratio"]
    assert len(quality["volume_ratio"]) >= 6  # the common bedroom classes are all measured
    bad = {c: round(v, 3) for c, v in quality["volume_ratio"].items() if not lo <= v <= hi}
    assert not bad, f"median volume / typical volume outside [{lo}, {hi}]: {bad}"


def test_raw_collisions_out_of_room_and_accuracy_within_bounds(quality):
    checks = [("collision share", quality["collision"] < BANDS["max_collision"]),
              ("out-of-room share", quality["out_of_room"] < BANDS["max_out_of_room"]),
              ("relation accuracy", quality["accuracy"] > BANDS["min_accuracy"])]
    bad = [name for name, ok in checks if not ok]
    shown = {k: round(quality[k], 4) for k in ("collision", "out_of_room", "accuracy")}
    assert not bad, f"{bad} out of bounds: {shown} (bounds {BANDS})"
