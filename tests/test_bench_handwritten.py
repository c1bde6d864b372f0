"""bench.handwritten: its per-layout counts and pooled shares on hand-computed cases."""
from __future__ import annotations

import numpy as np
import pytest

from bench.handwritten import (default_graphs, format_predicates, layout_scores,
                               relation_readings, summarize, summarize_predicates)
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
    # (room 5 x 5 m; all three face -Y, so their backs face the wall y = 5: 1.0, 1.0 and
    # 2.4 m away)
    assert s == {"held": 1, "relations": 2, "colliding": 2, "objects": 3, "plausible": 2,
                 "floating": 0, "wall_objects": 3, "at_wall": 0, "collides": True}


def test_relation_readings_name_what_the_rules_read():
    # The layout of test_counts_of_one_layout: the night stand's relation holds; the wardrobe
    # overlaps the bed's left side, so "left of" is read as the touching predicate of a
    # subject on the left ("right touching": its right side against the bed).
    lay = _layout([[1.0, 2.0, 0.0, 2.6, 4.0, 0.5],
                   [2.6, 3.5, 0.0, 3.1, 4.0, 0.55],
                   [0.0, 2.0, 0.0, 1.6, 2.6, 3.0]])
    assert relation_readings(lay, GRAPH) == [("left touching", "left touching"),
                                             ("left of", "right touching")]
    # Moved 20 cm clear of the bed, the wardrobe is "left of" it.
    apart = _layout([[1.0, 2.0, 0.0, 2.6, 4.0, 0.5],
                     [2.6, 3.5, 0.0, 3.1, 4.0, 0.55],
                     [0.0, 2.0, 0.0, 0.8, 2.6, 2.0]])
    assert relation_readings(apart, GRAPH)[1] == ("left of", "left of")


def test_predicate_summary_counts_failures_by_reading():
    readings = [("left of", "left of"), ("left of", "right touching"), ("left of", "in front of"),
                ("left of", "right touching"), ("on", "on")]
    s = summarize_predicates(readings)
    assert s == {"left of": {"relations": 4, "held": 1,
                             "read_as": {"right touching": 2, "in front of": 1}},
                 "on": {"relations": 1, "held": 1, "read_as": {}}}
    assert list(s["left of"]["read_as"]) == ["right touching", "in front of"]  # most first
    table = format_predicates("ck", {"raw": s, "delivered": summarize_predicates(readings[:1])})
    assert "| left of | 4 | 25.0 | right touching 2, in front of 1 | 100.0 | - |" in table
    assert "| on | 1 | 100.0 | - | - | - |" in table


def test_pooled_shares():
    a = {"held": 1, "relations": 2, "colliding": 2, "objects": 3, "plausible": 2, "floating": 0,
         "wall_objects": 2, "at_wall": 1, "collides": True}
    b = {"held": 2, "relations": 2, "colliding": 0, "objects": 3, "plausible": 3, "floating": 1,
         "wall_objects": 2, "at_wall": 2, "collides": False}
    s = summarize([a, b])
    assert s["accuracy"] == pytest.approx(3 / 4)
    assert s["col_obj"] == pytest.approx(2 / 6)
    assert s["collision_free"] == pytest.approx(1 / 2)
    assert s["sizes"] == pytest.approx(5 / 6)
    assert s["floating"] == pytest.approx(1 / 6)
    assert s["at_wall"] == pytest.approx(3 / 4)
    assert s["layouts"] == 2


def test_the_shipped_hand_written_graphs_load():
    folder = default_graphs()
    for split, count in (("held_out", 6), ("dev", 6), ("dev2", 5)):
        paths = sorted((folder.parent / split).glob("*.json"))
        assert len(paths) == count
        sizes = [load_scene_graph(p).num_objects for p in paths]
        assert min(sizes) >= 2 and max(sizes) <= 20
