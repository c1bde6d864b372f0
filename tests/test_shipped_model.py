"""The shipped 3D-SLN checkpoint makes real rooms: a regression in the model cannot land unseen.

Samples the README's example graph, a sparse graph, a television on its stand and a bed on a
rug with the shipped checkpoint (fixed seeds)
and fails when any object's size leaves its class's training range (raw or delivered), any
object floats (rests on nothing: raw or delivered), or any two objects interpenetrate in a
delivered layout (pairs the graph stacks, and rugs, excepted).
"""
import numpy as np
import pytest

from pipeline.eval import metrics
from pipeline.generator.checkpoint import DEFAULT_CHECKPOINT
from pipeline.generator.sampling import LayoutGenerator
from pipeline.graph.scene_graph import SceneGraph, load_scene_graph
from pipeline.resources import shipped as shipped_file

SPARSE = SceneGraph.from_json({"objects": [{"class": "double_bed"}, {"class": "nightstand"}],
                               "relations": [[1, "right touching", 0]]})
# The decoder now and then sets the television at a quarter turn to its stand (seed 0: two of
# ten samples); settling it onto the stand must turn it, not shrink it to a third.
TELEVISION = SceneGraph.from_json({
    "objects": [{"class": "double_bed"}, {"class": "tv_stand"}, {"class": "television"},
                {"class": "nightstand"}, {"class": "table_lamp"}],
    "relations": [[1, "in front of", 0], [2, "on", 1], [3, "left touching", 0],
                  [4, "on", 3]]})
# A bed "on" a rug (how users put a rug under a bed): the rug must grow under the bed, not the
# bed shrink to the rug (seed 0: one of ten samples was 1.37 x 1.75 m before).
RUG = SceneGraph.from_json({
    "objects": [{"class": "double_bed"}, {"class": "rug"}, {"class": "nightstand"}],
    "relations": [[0, "on", 1], [2, "left touching", 0]]})
# A television on a night stand: at least 0.64 m against a stand of at most 0.66 m; the stand
# grows and the television shrinks within their ranges (it was shrunk to 0.48 m before).
SMALL_SUPPORT = SceneGraph.from_json({
    "objects": [{"class": "double_bed"}, {"class": "nightstand"}, {"class": "television"}],
    "relations": [[1, "left of", 0], [2, "on", 1]]})
GRAPHS = {"sparse": SPARSE, "television": TELEVISION, "rug": RUG}


@pytest.fixture(scope="module")
def shipped():
    gen = LayoutGenerator.load(DEFAULT_CHECKPOINT)
    ranges = gen.meta.get("size_ranges")
    assert ranges, "the shipped checkpoint records no class size ranges; retrain it"
    return gen, ranges


@pytest.mark.parametrize("which", ["readme", "sparse", "television", "rug"])
def test_shipped_samples_are_plausible(shipped, which):
    gen, ranges = shipped
    graph = load_scene_graph(shipped_file("graphs", "bedroom.json")) if which == "readme" \
        else GRAPHS[which]
    classes = [o.cls for o in graph.objects]
    for raw in (True, False):
        for lay in gen.sample(graph, 10, seed=0, raw=raw):
            ok = metrics.sizes_plausible(classes, lay.boxes, ranges)
            bad = [f"{c} {np.round(lay.boxes[k, 3:] - lay.boxes[k, :3], 2).tolist()}"
                   for k, c in enumerate(classes) if not ok[k]]
            assert not bad, f"{'raw' if raw else 'delivered'} sizes outside their range: {bad}"
            floating = metrics.unsupported_objects(lay.boxes, lay.angle_bins, classes,
                                                   ceiling=lay.room_size[2])
            up = [f"{c} at {lay.boxes[k, 2]:.2f} m" for k, c in enumerate(classes) if floating[k]]
            assert not up, f"{'raw' if raw else 'delivered'} objects resting on nothing: {up}"
            if not raw:
                hit = metrics.collisions(lay.boxes, lay.angle_bins,
                                         exempt=metrics.graph_overlap_exempt(graph))
                pairs = [(classes[i], classes[j]) for i, j in hit.pairs]
                assert not pairs, f"delivered layout has interpenetrating pairs {pairs}"


def test_a_television_on_a_night_stand_is_delivered_in_its_range(shipped):
    """Delivered only: the raw decoder floats the television beside the stand at the stand's
    height in some samples (a pairing the training rooms never show)."""
    gen, ranges = shipped
    classes = [o.cls for o in SMALL_SUPPORT.objects]
    for lay in gen.sample(SMALL_SUPPORT, 10, seed=0):
        ok = metrics.sizes_plausible(classes, lay.boxes, ranges)
        assert ok.all(), [np.round(lay.boxes[k, 3:] - lay.boxes[k, :3], 3).tolist()
                          for k in np.flatnonzero(~ok)]
        assert metrics.relations_satisfied(lay.boxes, lay.angle_bins, SMALL_SUPPORT).all()


def test_the_two_hour_checkpoint_is_trained_from_scratch_within_the_budget():
    """scenes/checkpoints/sln_2h.pt: one `sln train` run from scratch (no --init-from, no
    parent), at most 2 hours of wall time, its command and commit recorded; its delivered
    samples of the README graph keep plausible sizes and collide nowhere."""
    path = shipped_file("checkpoints", "sln_2h.pt")
    gen = LayoutGenerator.load(path)
    meta = gen.meta
    assert meta["command"].startswith("sln train ") and "--init-from" not in meta["command"]
    assert meta.get("parent") is None
    assert 0 < meta["wall_time_s"] <= 2 * 3600
    assert meta["git_commit"] and meta["iterations"] > 0
    graph = load_scene_graph(shipped_file("graphs", "bedroom.json"))
    classes = [o.cls for o in graph.objects]
    for lay in gen.sample(graph, 3, seed=0):
        assert metrics.sizes_plausible(classes, lay.boxes, meta["size_ranges"]).all()
        hit = metrics.collisions(lay.boxes, lay.angle_bins,
                                 exempt=metrics.graph_overlap_exempt(graph))
        assert not len(hit.pairs)
