"""The shipped checkpoint on the hand-written development graphs: delivered layouts stay real rooms.

Samples each graph of ``scenes/graphs/handwritten/dev`` ten times (seed 0) with the shipped
checkpoint and its default post-processing, and fails when the pooled layouts fall below floors
set a little under today's numbers (delivered: collision-free 96.7 %, Col_obj 1.3 %, relations
95.1 %; raw relations 82.4 %), or when any object floats. For comparison, the previous
checkpoint with the post-processing before the room draw, the repair candidates and the refit of
crowded layouts gave 82 % collision-free at this seed, and holds 75 % of relations raw.
``python -m bench.handwritten`` prints the full table; the held-out graphs are not used here.
"""
from bench.handwritten import layout_scores, summarize
from pipeline.generator.checkpoint import DEFAULT_CHECKPOINT
from pipeline.generator.sampling import LayoutGenerator
from pipeline.graph.scene_graph import load_scene_graph
from pipeline.resources import shipped


def test_delivered_hand_written_layouts_are_collision_free_and_keep_their_relations():
    gen = LayoutGenerator.load(DEFAULT_CHECKPOINT)
    ranges = gen.meta["size_ranges"]
    rows, raw_rows = [], []
    for path in sorted(shipped("graphs", "handwritten", "dev").glob("*.json")):
        graph = load_scene_graph(path)
        rows += [layout_scores(lay, graph, ranges) for lay in gen.sample(graph, 10, seed=0)]
        raw_rows += [layout_scores(lay, graph, ranges)
                     for lay in gen.sample(graph, 10, seed=0, raw=True)]
    raw = summarize(raw_rows)
    assert raw["accuracy"] >= 0.80, raw  # the model's own relations, before any repair
    s = summarize(rows)
    assert s["layouts"] == 60
    assert s["collision_free"] >= 0.93, s
    assert s["col_obj"] <= 0.03, s
    assert s["accuracy"] >= 0.94, s
    assert s["floating"] == 0, s
    assert s["sizes"] >= 0.99, s
