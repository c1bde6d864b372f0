"""bench.handwritten: its per-layout counts and pooled shares on hand-computed cases."""
from __future__ import annotations

import numpy as np
import pytest

from bench.handwritten import default_graphs, layout_scores, summarize
from pipeline.data.layout import Layout
from pipeline.graph.scene_graph import SceneGraph, load_scene_graph

GRAPH = SceneGraph.from_json({
    "objects": ["double_bed", "nightstand", "wardrobe"],
    "relations": [["nightstand", "left touching", "double_bed"], ["wardrobe", "left of", "double_bed"]]})
RANGES = {"double_bed": {"low": [1.3, 1.9, 0.4], "high": [2.0, 2.3, 1.2]},
          "nightstand": {"low": [0.3, 0.3, 0.3], "high": [0.7, 0.6, 0.8]},
          "wardrobe": {"low": [0.8, 0.5, 1.6], "high": [2.5, 0.8, 2.6]}}


def _layout(boxes):
    return Layout.from_arrays((5.0, 5.0, 3.2), ["double_bed", "nightstand", "wardrobe"],
                              np.array(boxes, float), [0, 0, 0])


def test_counts_of_one_layout():
    # Night stand flush right of the bed (its relation holds); the wardrobe 60 cm inside the
    # bed's left side, so "left of" fails (they touch) and the pair collides; the wardrobe is
    # 3 m tall, over its class's range.
    lay = _layout([[1.0, 2.0, 0.0, 2.6, 4.0, 0.5],
                   [2.6, 3.5, 0.0, 3.1, 4.0, 0.55],
                   [0.0, 2.0, 0.0, 1.6, 2.6, 3.0]])
    s = layout_scores(lay, GRAPH, RANGES)
    assert s == {"held": 1, "relations": 2, "colliding": 2, "objects": 3, "plausible": 2,
                 "floating": 0, "collides": True}


def test_pooled_shares():
    a = {"held": 1, "relations": 2, "colliding": 2, "objects": 3, "plausible": 2, "floating": 0,
         "collides": True}
    b = {"held": 2, "relations": 2, "colliding": 0, "objects": 3, "plausible": 3, "floating": 1,
         "collides": False}
    s = summarize([a, b])
    assert s["accuracy"] == pytest.approx(3 / 4)
    assert s["col_obj"] == pytest.approx(2 / 6)
    assert s["collision_free"] == pytest.approx(1 / 2)
    assert s["sizes"] == pytest.approx(5 / 6)
    assert s["floating"] == pytest.approx(1 / 6)
    assert s["layouts"] == 2


def test_the_shipped_hand_written_graphs_load():
    folder = default_graphs()
    for split, count in (("held_out", 6), ("dev", 6)):
        paths = sorted((folder.parent / split).glob("*.json"))
        assert len(paths) == count
        sizes = [load_scene_graph(p).num_objects for p in paths]
        assert min(sizes) >= 2 and max(sizes) <= 20
