"""Standing objects set down on the floor before the repair (pipeline.post.settle)."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.graph.scene_graph import GraphObject, SceneGraph
from pipeline.post.repair import post_process_boxes
from pipeline.post.settle import ground_standing_objects, height_plan


def _graph():
    objs = [GraphObject("double_bed"), GraphObject("nightstand"), GraphObject("table_lamp"),
            GraphObject("pendant_lamp"), GraphObject("rug"), GraphObject("chair")]
    return SceneGraph(objs, [(2, "on", 1), (1, "left of", 0), (5, "on", 4)])


def test_height_plan_floor_includes_objects_on_a_rug():
    floor, stacked = height_plan(_graph())
    assert floor == (0, 1, 4, 5)
    assert stacked == ((2, 1),)


def test_ground_standing_objects_moves_only_floor_objects_vertically():
    boxes = np.array([[1.0, 0.0, 1.5, 3.0, 2.0, 2.1],   # bed in the air
                      [0.0, 0.0, 0.2, 0.5, 0.5, 0.8],   # night stand 0.2 m up
                      [0.1, 0.1, 1.0, 0.3, 0.3, 1.3],   # lamp: left to settling
                      [2.0, 2.0, 2.2, 2.3, 2.3, 2.6],   # pendant lamp: hangs
                      [0.5, 2.5, 0.0, 2.5, 3.5, 0.01],  # rug
                      [3.0, 3.0, -0.1, 3.5, 3.5, 0.8]])  # chair below the floor
    before = boxes.copy()
    out = ground_standing_objects(boxes, _graph())
    np.testing.assert_array_equal(boxes, before)  # the caller's array is untouched
    np.testing.assert_allclose(out[:, 2], [0.0, 0.0, 1.0, 2.2, 0.0, 0.0])
    np.testing.assert_allclose(out[:, 5] - out[:, 2], before[:, 5] - before[:, 2])
    np.testing.assert_array_equal(out[:, [0, 1, 3, 4]], before[:, [0, 1, 3, 4]])
    with pytest.raises(ValueError, match=r"\(6, 6\)"):
        ground_standing_objects(boxes[:2], _graph())


def test_post_processing_grounds_before_settling():
    g = SceneGraph([GraphObject("nightstand"), GraphObject("table_lamp")], [(1, "on", 0)])
    boxes = np.array([[1.0, 1.0, 0.9, 1.5, 1.5, 1.5], [1.1, 1.1, 2.0, 1.3, 1.3, 2.3]])
    out = post_process_boxes(boxes, np.zeros(2, dtype=int), g, (4.0, 4.0, 2.8))
    assert out[0, 2] == 0.0 and out[0, 5] == pytest.approx(0.6)
    assert out[1, 2] == pytest.approx(0.6)  # the lamp sits on the lowered stand
    raw = post_process_boxes(boxes, np.zeros(2, dtype=int), g, (4.0, 4.0, 2.8), repair=False,
                             settle=False)
    np.testing.assert_array_equal(raw, boxes)


def test_hanging_objects_are_hung_from_the_ceiling_when_it_is_given():
    from pipeline.post.settle import hanging_objects

    graph = _graph()
    assert hanging_objects(graph) == (3,)
    boxes = np.array([[1.0, 0.0, 1.5, 3.0, 2.0, 2.1],
                      [0.0, 0.0, 0.2, 0.5, 0.5, 0.8],
                      [0.1, 0.1, 1.0, 0.3, 0.3, 1.3],
                      [2.0, 2.0, 2.2, 2.3, 2.3, 2.6],   # pendant lamp 0.4 m tall, 0.2 m short
                      [0.5, 2.5, 0.0, 2.5, 3.5, 0.01],
                      [3.0, 3.0, -0.1, 3.5, 3.5, 0.8]])
    out = ground_standing_objects(boxes, graph, ceiling=2.8)
    np.testing.assert_allclose(out[3], [2.0, 2.0, 2.4, 2.3, 2.3, 2.8])
    np.testing.assert_array_equal(out[:3], ground_standing_objects(boxes, graph)[:3])
    # Taller than the room: it spans floor to ceiling.
    tall = ground_standing_objects(boxes, graph, ceiling=0.3)
    np.testing.assert_allclose(tall[3, [2, 5]], [0.0, 0.3])
    with pytest.raises(ValueError, match="ceiling"):
        ground_standing_objects(boxes, graph, ceiling=float("nan"))


def test_a_pendant_lamp_the_graph_puts_on_a_table_is_not_hung():
    from pipeline.post.settle import hanging_objects

    g = SceneGraph([GraphObject("table"), GraphObject("pendant_lamp")], [(1, "on", 0)])
    assert hanging_objects(g) == ()


def test_delivered_layouts_hang_lamps_from_the_ceiling():
    g = SceneGraph([GraphObject("double_bed"), GraphObject("pendant_lamp")],
                   [(1, "behind", 0)])
    boxes = np.array([[1.0, 0.5, 0.0, 2.6, 2.5, 0.9], [1.5, 3.0, 2.0, 1.9, 3.4, 2.4]])
    out = post_process_boxes(boxes, np.zeros(2, dtype=int), g, (4.0, 4.0, 2.8))
    assert out[1, 5] == pytest.approx(2.8) and out[1, 2] == pytest.approx(2.4)
    raw = post_process_boxes(boxes, np.zeros(2, dtype=int), g, (4.0, 4.0, 2.8), repair=False,
                             settle=False)
    np.testing.assert_array_equal(raw, boxes)
