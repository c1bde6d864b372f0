"""The shipped 3D-SLN checkpoint makes real rooms: a regression in the model cannot land unseen.

Samples the README's example graph and a sparse graph with the shipped checkpoint (fixed seeds)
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


@pytest.fixture(scope="module")
def shipped():
    gen = LayoutGenerator.load(DEFAULT_CHECKPOINT)
    ranges = gen.meta.get("size_ranges")
    assert ranges, "the shipped checkpoint records no class size ranges; retrain it"
    return gen, ranges


@pytest.mark.parametrize("which", ["readme", "sparse"])
def test_shipped_samples_are_plausible(shipped, which):
    gen, ranges = shipped
    graph = load_scene_graph(shipped_file("graphs", "bedroom.json")) if which == "readme" else SPARSE
    classes = [o.cls for o in graph.objects]
    for raw in (True, False):
        for lay in gen.sample(graph, 6, seed=0, raw=raw):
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
