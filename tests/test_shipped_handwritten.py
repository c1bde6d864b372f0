"""The shipped checkpoint on the hand-written development graphs: delivered layouts stay real rooms.

Samples each graph of ``scenes/graphs/handwritten/dev`` ten times at each of seeds 0-3 (the
protocol of ``python -m bench.handwritten --seeds 0 1 2 3``: one seed's 60 layouts move Col_obj by
a point or two between checkpoints of equal quality) with the shipped checkpoint and its default
post-processing, and fails when the pooled 240 layouts fall below floors set under today's
numbers (the fifteenth round's p4b5, delivered: collision-free 97.1 %, Col_obj 0.8 %,
relations 98.5 %; raw relations 86.6 %; p4b4 before it: 97.5 %, 1.1 %, 98.0 %, 84.2 %), or when
any object floats. Delivered sizes were 99.75 % plausible until carried objects were turned
parallel to their supports before settling (a television at a quarter turn to its stand was
shrunk to a third); now 100 %, and the floor is 99.5 %. The sixteenth round's refit for missed
relations took delivered relations to 99.2 % (floor 97 %) and collision-free layouts to
97.5 % (floor 95 %). The seventeenth round's p4b7, trained with variety rooms, holds 89.5 %
raw (floor 85 %), 99.0 % delivered, 99.2 % collision-free, Col_obj 0.4 %. For comparison, the previous
checkpoint with the post-processing before the room draw, the repair candidates and the refit of
crowded layouts gave 82 % collision-free at seed 0, and holds 75 % of relations raw.
``python -m bench.handwritten`` prints the full table; the held-out graphs are not used here.
"""
from bench.handwritten import evaluate
from pipeline.generator.checkpoint import DEFAULT_CHECKPOINT
from pipeline.resources import shipped

SEEDS = [0, 1, 2, 3]


def test_delivered_hand_written_layouts_are_collision_free_and_keep_their_relations():
    graphs = sorted(shipped("graphs", "handwritten", "dev").glob("*.json"))
    result = evaluate(DEFAULT_CHECKPOINT, graphs, samples=10, seeds=SEEDS)
    raw = result["raw"]
    assert raw["accuracy"] >= 0.85, raw  # the model's own relations, before any repair
    s = result["delivered"]
    assert s["layouts"] == 60 * len(SEEDS)
    assert s["collision_free"] >= 0.95, s
    assert s["col_obj"] <= 0.03, s
    assert s["accuracy"] >= 0.97, s
    assert s["floating"] == 0, s
    assert s["sizes"] >= 0.995, s
