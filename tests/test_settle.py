import numpy as np
import pytest

from pipeline.data.layout import Layout
from pipeline.data.relations import relation_satisfied
from pipeline.graph.scene_graph import GraphObject, SceneGraph
from pipeline.post.settle import settle_supported_objects, support_edges


def _graph(classes, relations):
    return SceneGraph(tuple(GraphObject(c) for c in classes), tuple(relations))


def test_lamp_beside_its_stand_is_set_on_it():
    graph = _graph(["nightstand", "table_lamp"], [(1, "on", 0)])
    boxes = np.array([[1.0, 1.0, 0.0, 1.5, 1.4, 0.55],      # stand, top at 0.55
                      [1.4, 1.3, 0.62, 1.7, 1.6, 1.12]])   # lamp overhanging, floating 7 cm
    original = boxes.copy()
    out = settle_supported_objects(boxes, np.zeros(2, int), graph)
    np.testing.assert_array_equal(boxes, original)  # caller's data untouched
    np.testing.assert_allclose(out[0], boxes[0])  # the support does not move
    np.testing.assert_allclose(out[1, 3:] - out[1, :3], boxes[1, 3:] - boxes[1, :3])  # size kept
    # Moved by the least amount: right edge to 1.49, back edge to 1.39; bottom on 0.55.
    np.testing.assert_allclose(out[1], [1.19, 1.09, 0.55, 1.49, 1.39, 1.05])
    layout = Layout.from_arrays((3, 3, 2.6), ["nightstand", "table_lamp"], out, [0, 0])
    assert relation_satisfied(layout, graph).all()


def test_too_wide_subject_shrinks_in_plan_only():
    graph = _graph(["nightstand", "television"], [(1, "on", 0)])
    boxes = np.array([[1.0, 1.0, 0.0, 1.5, 1.4, 0.5], [0.9, 1.1, 0.5, 1.7, 1.3, 1.0]])
    out = settle_supported_objects(boxes, np.zeros(2, int), graph)
    size = out[1, 3:] - out[1, :3]
    assert size[0] == pytest.approx(0.48) and size[2] == pytest.approx(0.5)
    layout = Layout.from_arrays((3, 3, 2.6), ["nightstand", "television"], out, [0, 0])
    assert relation_satisfied(layout, graph).all()


def test_rotated_support_and_chain_order():
    # A TV on a stand that stands on a (rotated) cabinet: supports settle first.
    graph = _graph(["television", "tv_stand", "cabinet"], [(0, "on", 1), (1, "on", 2)])
    assert support_edges(graph) == [(1, 2), (0, 1)]
    boxes = np.array([[2.0, 2.0, 1.5, 2.3, 2.1, 1.9],
                      [0.5, 0.5, 0.9, 0.9, 0.8, 1.2],
                      [1.0, 1.0, 0.0, 2.0, 1.5, 0.8]])
    bins = np.array([0, 0, 6])
    out = settle_supported_objects(boxes, bins, graph)
    layout = Layout.from_arrays((4, 4, 2.6), ["television", "tv_stand", "cabinet"], out, bins)
    assert relation_satisfied(layout, graph).all()


def test_objects_without_on_edges_stay_put():
    graph = _graph(["double_bed", "nightstand"], [(1, "left of", 0)])
    boxes = np.array([[1.0, 1.0, 0.0, 2.6, 3.0, 0.6], [0.3, 2.5, 0.0, 0.8, 2.9, 0.5]])
    np.testing.assert_array_equal(settle_supported_objects(boxes, np.zeros(2, int), graph), boxes)
