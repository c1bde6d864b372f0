import numpy as np
import pytest

from pipeline.data.layout import Layout
from pipeline.data.relations import relation_satisfied
from pipeline.graph.scene_graph import GraphObject, SceneGraph
from pipeline.post.settle import (align_carried_yaws, align_carried_yaws_batch,
                                  settle_supported_objects, support_edges)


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
    # the inset narrows from 1 cm to 1 mm before the television shrinks: 0.5 - 2 mm wide
    assert size[0] == pytest.approx(0.498) and size[2] == pytest.approx(0.5)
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


def test_television_at_a_quarter_turn_to_its_stand_is_turned_not_shrunk():
    # The decoder's yaws of a 1.1 m television (bin 12) on a stand turned sideways (bin 6):
    # across the stand's 0.42 m depth it would have to shrink to a third of its width.
    graph = _graph(["tv_stand", "television"], [(1, "on", 0)])
    boxes = np.array([[1.0, 1.0, 0.0, 2.5, 1.42, 0.5],     # stand 1.5 x 0.42, bin 6
                      [1.2, 1.1, 0.5, 2.3, 1.25, 1.15]])   # television 1.1 x 0.15, bin 12
    bins = np.array([6, 12])
    original, original_bins = boxes.copy(), bins.copy()
    turned = align_carried_yaws(boxes, bins, graph)
    np.testing.assert_array_equal(boxes, original)  # the caller's data untouched
    np.testing.assert_array_equal(bins, original_bins)
    assert turned.tolist() == [6, 6]  # the stand's own yaw
    out = settle_supported_objects(boxes, turned, graph)
    np.testing.assert_allclose(out[1, 3:] - out[1, :3], boxes[1, 3:] - boxes[1, :3])  # its size
    layout = Layout.from_arrays((4, 4, 2.6), ["tv_stand", "television"], out, turned)
    assert relation_satisfied(layout, graph).all()
    # Without the turn the settle shrinks it: to the stand's 0.42 m depth less 2 mm, the same
    # factor on its depth.
    shrunk = settle_supported_objects(boxes, bins, graph)
    assert shrunk[1, 3] - shrunk[1, 0] == pytest.approx(0.418)
    assert shrunk[1, 4] - shrunk[1, 1] == pytest.approx(0.15 * 0.418 / 1.1)


def test_carried_objects_that_fit_or_fit_no_better_keep_their_yaw():
    graph = _graph(["tv_stand", "television", "nightstand", "table_lamp"],
                   [(1, "on", 0), (3, "on", 2)])
    boxes = np.array([[1.0, 1.0, 0.0, 2.5, 1.42, 0.5],
                      [1.2, 1.1, 0.5, 2.3, 1.25, 1.15],     # parallel, facing the other way
                      [3.0, 3.0, 0.0, 3.4, 3.4, 0.5],       # stand 0.4 x 0.4
                      [2.9, 2.9, 0.5, 3.5, 3.5, 1.0]])      # square lamp wider than its stand
    bins = np.array([0, 12, 0, 6])
    np.testing.assert_array_equal(align_carried_yaws(boxes, bins, graph), bins)


def test_supports_take_their_final_yaw_before_what_stands_on_them():
    # A television on a stand on a cabinet: the stand turns first, then the television follows.
    graph = _graph(["cabinet", "tv_stand", "television"], [(1, "on", 0), (2, "on", 1)])
    boxes = np.array([[0.0, 0.0, 0.0, 2.0, 0.5, 0.6],       # cabinet 2.0 x 0.5, bin 0
                      [0.2, 0.05, 0.6, 1.8, 0.45, 0.9],     # stand 1.6 x 0.4, bin 6: across it
                      [0.4, 0.1, 0.9, 1.5, 0.25, 1.5]])     # television 1.1 x 0.15, bin 6
    assert align_carried_yaws(boxes, np.array([0, 6, 6]), graph).tolist() == [0, 0, 0]


def test_align_carried_yaws_batch_is_per_layout_and_checks_shapes():
    tv = _graph(["tv_stand", "television"], [(1, "on", 0)])
    plain = _graph(["double_bed", "nightstand"], [(1, "left of", 0)])
    a = np.array([[1.0, 1.0, 0.0, 2.5, 1.42, 0.5], [1.2, 1.1, 0.5, 2.3, 1.25, 1.15]])
    b = np.array([[1.0, 1.0, 0.0, 2.6, 3.0, 0.6], [0.3, 2.5, 0.0, 0.8, 2.9, 0.5]])
    out = align_carried_yaws_batch(np.concatenate([b, a]), np.array([3, 9, 6, 12]), [plain, tv])
    assert out.tolist() == [3, 9, 6, 6]
    with pytest.raises(ValueError, match="boxes must be"):
        align_carried_yaws(a[:1], np.array([6]), tv)
    with pytest.raises(ValueError, match="objects but the graphs"):
        align_carried_yaws_batch(a, np.array([6, 12]), [tv, plain])


def test_a_rug_is_laid_under_the_bed_on_it_instead_of_shrinking_the_bed():
    # A double bed "on" a 2.4 x 1.8 m rug: 2.08 m deep, it cannot fit; shrunk to fit it would
    # be 1.37 x 1.75 m. The rug grows to the bed's footprint plus the inset and moves under it.
    graph = _graph(["double_bed", "rug", "nightstand"], [(0, "on", 1), (2, "on", 1)])
    boxes = np.array([[1.0, 1.5, 0.0, 2.65, 3.58, 0.93],      # bed 1.65 x 2.08
                      [0.5, 0.2, 0.0, 2.9, 2.0, 0.015],       # rug 2.4 x 1.8, in front of it
                      [2.66, 3.1, 0.0, 3.16, 3.5, 0.55]])     # night stand beside the bed
    bins = np.zeros(3, int)
    original = boxes.copy()
    out = settle_supported_objects(boxes, bins, graph)
    np.testing.assert_array_equal(boxes, original)
    np.testing.assert_allclose(out[0, :2], boxes[0, :2])  # the bed neither moves nor shrinks
    np.testing.assert_allclose(out[0, 3:5], boxes[0, 3:5])
    np.testing.assert_allclose(out[2, :2], boxes[2, :2])  # nor does the night stand
    np.testing.assert_allclose(out[1, [2, 5]], boxes[1, [2, 5]])  # the rug keeps its height
    rug = out[1]
    # x: already wider than bed and stand together (2.16 + 0.02 < 2.4): moved only;
    # y: grown to the bed's 2.08 m plus 1 cm each side
    assert rug[3] - rug[0] == pytest.approx(2.4)
    assert rug[4] - rug[1] == pytest.approx(2.10, abs=1e-5)
    layout = Layout.from_arrays((5, 5, 2.6), ["double_bed", "rug", "nightstand"], out, bins)
    assert relation_satisfied(layout, graph).all()


def test_a_rug_turned_a_quarter_swaps_its_sides_and_a_large_one_stays():
    graph = _graph(["coffee_table", "rug"], [(0, "on", 1)])
    table = [1.0, 1.0, 0.0, 2.2, 1.6, 0.45]  # 1.2 x 0.6
    small = np.array([table, [1.3, 0.9, 0.0, 1.9, 1.7, 0.015]])  # 0.6 x 0.8 local, bin 6
    out = settle_supported_objects(small, np.array([0, 6]), graph)
    # bin 6: the local width (0.6) runs along y, the depth (0.8) along x. The footprint grows
    # to the table's 1.2 x 0.6 plus 1 cm each side: local width 0.62 (its y), depth 1.22 (x).
    assert out[1, 3] - out[1, 0] == pytest.approx(0.62, abs=1e-5)
    assert out[1, 4] - out[1, 1] == pytest.approx(1.22, abs=1e-5)
    layout = Layout.from_arrays((4, 4, 2.6), ["coffee_table", "rug"], out, [0, 6])
    assert relation_satisfied(layout, graph).all()
    large = np.array([table, [0.5, 0.5, 0.0, 3.0, 2.5, 0.015]])
    np.testing.assert_array_equal(settle_supported_objects(large, np.zeros(2, int), graph), large)


def test_furniture_on_a_rug_keeps_its_yaw():
    graph = _graph(["double_bed", "rug"], [(0, "on", 1)])
    boxes = np.array([[1.0, 1.5, 0.0, 2.65, 3.58, 0.93], [0.5, 0.2, 0.0, 2.9, 2.0, 0.015]])
    assert align_carried_yaws(boxes, np.array([0, 6]), graph).tolist() == [0, 6]


def test_a_support_too_small_for_its_television_grows_and_the_television_shrinks_in_range():
    from pipeline.post.settle import make_room_on_supports, make_room_on_supports_batch

    graph = _graph(["nightstand", "television", "double_bed"], [(1, "on", 0), (0, "left of", 2)])
    ranges = {"nightstand": ((0.36, 0.32, 0.41), (0.66, 0.55, 0.71)),
              "television": ((0.64, 0.06, 0.41), (1.59, 0.27, 1.0))}
    boxes = np.array([[1.0, 1.0, 0.0, 1.5, 1.42, 0.55],       # stand 0.50 x 0.42
                      [0.7, 1.1, 0.55, 1.8, 1.25, 1.2],       # television 1.10 x 0.15
                      [2.0, 1.0, 0.0, 3.6, 3.0, 0.9]])
    bins = np.array([0, 0, 0])
    original = boxes.copy()
    out = make_room_on_supports(boxes, bins, graph, ranges)
    np.testing.assert_array_equal(boxes, original)
    size = out[:, 3:] - out[:, :3]
    assert size[0, 0] == pytest.approx(0.66)  # the stand at the top of its range
    assert size[1, 0] == pytest.approx(0.66 - 0.002 - 1e-6)  # the television as wide as fits
    np.testing.assert_allclose(size[:, 1:], (original[:, 3:] - original[:, :3])[:, 1:])
    np.testing.assert_allclose((out[:, :2] + out[:, 3:5]) / 2,
                               (original[:, :2] + original[:, 3:5]) / 2)  # centres stay
    np.testing.assert_allclose(out[2], original[2])  # the bed, on nothing, untouched
    settled = settle_supported_objects(out, bins, graph)
    np.testing.assert_allclose(settled[1, 3] - settled[1, 0], size[1, 0])  # no more shrinking
    layout = Layout.from_arrays((5, 5, 2.6), ["nightstand", "television", "double_bed"],
                                settled, bins)
    assert relation_satisfied(layout, graph).all()
    # both turned a quarter, with their local sides swapped: the same world footprints, so
    # the television's 1.1 m (its local depth now) lies along the stand's local depth, which
    # grows to the top of its own range (0.55 m); a class without a range is left alone
    turned = make_room_on_supports(boxes[:2][:, [1, 0, 2, 4, 3, 5]], np.array([6, 6]),
                                   _graph(["nightstand", "television"], [(1, "on", 0)]), ranges)
    assert turned[0, 4] - turned[0, 1] == pytest.approx(0.55)
    assert turned[1, 4] - turned[1, 1] == pytest.approx(0.55 - 0.002 - 1e-6)
    np.testing.assert_array_equal(make_room_on_supports(boxes, bins, graph, {}), boxes)
    batch = make_room_on_supports_batch(np.concatenate([boxes, boxes]), np.zeros(6, int),
                                        [graph, graph], ranges)
    np.testing.assert_allclose(batch[3:], out)
