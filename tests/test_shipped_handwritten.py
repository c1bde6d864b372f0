"""The shipped checkpoint on the hand-written development graphs: delivered layouts stay real rooms.

Samples each graph of ``scenes/graphs/handwritten/dev`` ten times (seed 0) with the shipped
checkpoint and its default post-processing, and fails when the pooled delivered layouts fall
below floors set under today's numbers (collision-free 93 %, Col_obj 3 %, relations 94 %; the
post-processing before the room draw and the repair candidates gave about 73 %, 16 % and 94 %
over four seeds), or when any object floats. ``python -m bench.handwritten`` prints the full
table; the held-out graphs are not used here.
"""
from bench.handwritten import layout_scores, summarize
from pipeline.generator.checkpoint import DEFAULT_CHECKPOINT
from pipeline.generator.sampling import LayoutGenerator
from pipeline.graph.scene_graph import load_scene_graph
from pipeline.resources import shipped


def test_delivered_hand_written_layouts_are_collision_free_and_keep_their_relations():
    gen = LayoutGenerator.load(DEFAULT_CHECKPOINT)
    ranges = gen.meta["size_ranges"]
    rows = []
    for path in sorted(shipped("graphs", "handwritten", "dev").glob("*.json")):
        graph = load_scene_graph(path)
        rows += [layout_scores(lay, graph, ranges) for lay in gen.sample(graph, 10, seed=0)]
    s = summarize(rows)
    assert s["layouts"] == 60
    assert s["collision_free"] >= 0.88, s  # the old post-processing: 0.82 at this seed
    assert s["col_obj"] <= 0.05, s
    assert s["accuracy"] >= 0.90, s
    assert s["floating"] == 0, s
    assert s["sizes"] >= 0.99, s
