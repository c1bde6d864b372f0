"""Layouts the translation-only repair cannot free of collisions: furniture shrunk within its
class's range (``size_floor``) or turned by 90 degrees (``post_process_turning``)."""
import math

import numpy as np
import pytest

from pipeline.data.layout import footprint_bounds
from pipeline.graph import vocab
from pipeline.graph.scene_graph import GraphObject, SceneGraph
from pipeline.post.repair import (_Job, _judge, _turned_bins, RepairSettings, post_process_batch,
                                  post_process_turning, repair_relations_batch)


def _graph(classes, relations):
    return SceneGraph(tuple(GraphObject(c) for c in classes), tuple(relations))


def _floor(**sizes):
    """(num_classes, 2) size floor: the given classes' (width, depth), infinite elsewhere."""
    out = np.full((len(vocab.OBJECT_CLASSES), 2), np.inf)
    for cls, wd in sizes.items():
        out[vocab.CLASS_INDEX[cls]] = wd
    return out


def _repaired_with_floor(boxes, bins, graph, room, floor):
    """One layout repaired with a size floor; the caller's boxes stay untouched."""
    original = boxes.copy()
    out = repair_relations_batch([boxes], [bins], [graph], [room], size_floor=floor)[0]
    np.testing.assert_array_equal(boxes, original)
    return out


def _check(boxes, bins, graph, room):
    """(relations held (T,), colliding pairs) as the repair judges them."""
    job = _Job(boxes, bins, graph, room, RepairSettings())
    return _judge([job], [boxes])[0] == job.plan.wanted, job.colliding(boxes).tolist()


# A wardrobe left of a double bed with a night stand on each side, in a room 3.05 m wide: at the
# model's sizes the row is 0.59 + 0.50 + 1.65 + 0.49 = 3.23 m. Numbers from a sampled layout.
NARROW = (3.05, 4.67, 2.88)
ROW_GRAPH = _graph(["double_bed", "nightstand", "nightstand", "wardrobe"],
                   [(1, "right touching", 0), (2, "left touching", 0), (3, "left of", 0)])
ROW_BOXES = np.array([[0.92, 2.02, 0.0, 2.57, 4.10, 0.93],
                      [0.41, 3.00, 0.0, 0.91, 3.43, 0.55],
                      [2.56, 2.96, 0.0, 3.05, 3.39, 0.54],
                      # turned a quarter: local 1.42 x 0.59, in plan 0.59 x 1.42
                      [-0.42, 3.16, 0.0, 1.00, 3.75, 2.19]])
ROW_BINS = np.array([0, 0, 0, 6])
ROW_FLOOR = _floor(double_bed=(1.45, 1.92), nightstand=(0.42, 0.37), wardrobe=(1.0, 0.55))


def test_translation_alone_cannot_free_the_row_but_shrinking_within_the_floor_can():
    held_in, _ = _check(ROW_BOXES, ROW_BINS, ROW_GRAPH, NARROW)
    assert held_in.all()
    moved = repair_relations_batch([ROW_BOXES], [ROW_BINS], [ROW_GRAPH], [NARROW])[0]
    assert _check(moved, ROW_BINS, ROW_GRAPH, NARROW)[1]  # still colliding

    out = _repaired_with_floor(ROW_BOXES, ROW_BINS, ROW_GRAPH, NARROW, ROW_FLOOR)
    held, pairs = _check(out, ROW_BINS, ROW_GRAPH, NARROW)
    assert held.all() and pairs == []
    size, size_in = out[:, 3:] - out[:, :3], ROW_BOXES[:, 3:] - ROW_BOXES[:, :3]
    # Plan sizes only shrink, never below the floor; heights and their levels stay.
    floor = ROW_FLOOR[[vocab.CLASS_INDEX[o.cls] for o in ROW_GRAPH.objects]]
    assert np.all(size[:, :2] <= size_in[:, :2] + 1e-12)
    assert np.all(size[:, :2] >= np.minimum(size_in[:, :2], floor) - 1e-12)
    np.testing.assert_array_equal(out[:, [2, 5]], ROW_BOXES[:, [2, 5]])
    # The objects of the colliding pair and their partners shrank: the 1.65 m bed to 1.45 m.
    assert size[0, 0] == pytest.approx(1.45)
    lo, hi = footprint_bounds(out, ROW_BINS)
    assert lo.min() >= -1e-9 and hi[:, 0].max() <= NARROW[0] + 1e-9  # inside the room


def test_a_layout_the_translation_repair_frees_keeps_its_sizes():
    # The same row in a room 3.6 m wide fits at the model's sizes: nothing shrinks.
    room = (3.6, 4.67, 2.88)
    plain = repair_relations_batch([ROW_BOXES], [ROW_BINS], [ROW_GRAPH], [room])[0]
    assert _check(plain, ROW_BINS, ROW_GRAPH, room)[1] == []
    out = repair_relations_batch([ROW_BOXES], [ROW_BINS], [ROW_GRAPH], [room],
                                 size_floor=ROW_FLOOR)[0]
    np.testing.assert_array_equal(out, plain)


def test_size_floor_of_the_wrong_shape_is_refused():
    with pytest.raises(ValueError, match="size_floor"):
        repair_relations_batch([ROW_BOXES], [ROW_BINS], [ROW_GRAPH], [NARROW],
                               size_floor=np.ones((3, 2)))


# Two single beds laid across a room 3.08 m wide with a night stand between them (4.5 m in a
# row) and seven more objects: a layout sampled for a hand-written graph, as the repair gets it.
KIDS = (3.08, 6.15, 2.93)
TWIN_GRAPH = _graph(
    ["single_bed", "single_bed", "nightstand", "table_lamp", "desk", "chair", "bookshelf",
     "children_cabinet", "rug", "plant"],
    [(2, "left touching", 0), (2, "right touching", 1), (3, "on", 2), (4, "in front of", 0),
     (5, "behind touching", 4), (6, "right of", 4), (7, "left of", 1), (8, "in front of", 2),
     (9, "right of", 6)])
TWIN_BINS = np.array([18, 18, 18, 0, 6, 6, 0, 18, 0, 18])
TWIN_BOXES = np.array([
    [-0.144, 3.386, 0.0, 0.932, 5.414, 0.85], [1.969, 3.681, 0.0, 3.039, 5.695, 0.831],
    [1.19, 4.317, 0.0, 1.706, 4.752, 0.566], [1.322, 4.182, 0.573, 1.601, 4.462, 1.097],
    [-0.234, 2.422, 0.0, 1.025, 3.039, 0.745], [0.317, 1.598, 0.0, 0.826, 2.123, 0.95],
    [1.848, 3.709, 0.0, 2.763, 4.042, 1.701], [-0.279, 5.314, 0.0, 0.641, 5.744, 0.94],
    [0.794, 1.74, 0.0, 2.687, 3.534, 0.015], [2.951, 5.14, 0.0, 3.323, 5.519, 0.94]])


def test_twin_beds_laid_across_a_narrow_room_are_turned_side_by_side():
    # Local (width, depth) 1.08 x 2.03 m: at bin 18 a bed lies 2.03 m along x.
    lo, hi = footprint_bounds(TWIN_BOXES, TWIN_BINS)
    assert hi[0, 0] - lo[0, 0] == pytest.approx(2.028)
    first = post_process_batch(TWIN_BOXES, TWIN_BINS, [TWIN_GRAPH], [KIDS])
    held_first, pairs_first = _check(first, TWIN_BINS, TWIN_GRAPH, KIDS)
    assert len(pairs_first) >= 4  # beds in each other and in the night stand

    original = (TWIN_BOXES.copy(), TWIN_BINS.copy())
    boxes, bins = post_process_turning(TWIN_BOXES, TWIN_BINS, [TWIN_GRAPH], [KIDS])
    np.testing.assert_array_equal(TWIN_BOXES, original[0])  # the caller's data untouched
    np.testing.assert_array_equal(TWIN_BINS, original[1])
    # Both beds turned a quarter with their backs to the nearer wall (y = 6.15: bin 0); the
    # square night stand and the carried lamp keep their bins; every turn is a quarter.
    assert bins[[0, 1]].tolist() == [0, 0] and bins[[2, 3]].tolist() == [18, 0]
    assert set(((bins - TWIN_BINS) % 24).tolist()) <= {0, 6, 18}
    held, pairs = _check(boxes, bins, TWIN_GRAPH, KIDS)
    assert pairs == [] and held.all() and np.all(held | ~held_first)
    np.testing.assert_allclose(boxes[:, 3:] - boxes[:, :3], TWIN_BOXES[:, 3:] - TWIN_BOXES[:, :3])
    lo, hi = footprint_bounds(boxes, bins)
    assert lo.min() >= -1e-9 and np.all(hi <= np.array(KIDS[:2]) + 1e-9)


def test_turning_leaves_collision_free_layouts_as_the_plain_post_processing_makes_them():
    room = (6.0, 6.15, 2.93)  # the row fits lying across
    plain = post_process_batch(TWIN_BOXES, TWIN_BINS, [TWIN_GRAPH], [room])
    assert _check(plain, TWIN_BINS, TWIN_GRAPH, room)[1] == []
    boxes, bins = post_process_turning(TWIN_BOXES, TWIN_BINS, [TWIN_GRAPH], [room])
    np.testing.assert_array_equal(bins, TWIN_BINS)
    np.testing.assert_array_equal(boxes, plain)
    # A graph of one object and an empty batch pass through.
    one = _graph(["double_bed"], [])
    b, a = post_process_turning(TWIN_BOXES[:1], TWIN_BINS[:1], [one], [room])
    assert b.shape == (1, 6) and a.tolist() == [18]
    b, a = post_process_turning(np.zeros((0, 6)), np.zeros(0, int), [], np.zeros((0, 3)))
    assert b.shape == (0, 6) and a.shape == (0,)


@pytest.mark.parametrize("bin_, centre, want", [
    (0, (1.0, 1.0), 6),     # back to x = 0 (1.0 m) rather than x = 4 (3.0 m)
    (0, (3.5, 1.0), 18),    # nearer x = 4
    (6, (2.0, 3.6), 0),     # from bin 6: bin 0 has its back to y = 4, bin 12 to y = 0
    (6, (2.0, 0.3), 12),
    (23, (0.5, 2.0), 5),    # off-axis bins turn by a quarter too
])
def test_each_object_turns_its_back_towards_the_nearer_wall(bin_, centre, want):
    graph = _graph(["double_bed"], [])
    w, d = 1.6, 2.1
    box = np.array([[centre[0] - w / 2, centre[1] - d / 2, 0.0,
                     centre[0] + w / 2, centre[1] + d / 2, 0.9]])
    got = _turned_bins(box, np.array([bin_]), graph, (4.0, 4.0, 2.6), np.array([0]))
    assert got.tolist() == [want]
    # The back of the chosen bin (canonical front -Y, yawed: (sin, -cos)) points at that wall.
    yaw = want * 2 * math.pi / vocab.NUM_ANGLE_BINS
    back = np.array([-math.sin(yaw), math.cos(yaw)])
    other = (want + 12) % 24 * 2 * math.pi / vocab.NUM_ANGLE_BINS
    assert back @ (np.array(centre) - 2.0) > np.array([-math.sin(other), math.cos(other)]) @ (
        np.array(centre) - 2.0)


def test_square_carried_and_rug_objects_are_not_turned():
    graph = _graph(["nightstand", "table_lamp", "rug", "desk"],
                   [(1, "on", 0), (3, "left of", 2)])
    boxes = np.array([[1.0, 1.0, 0.0, 1.5, 1.45, 0.55],     # square enough (1.11)
                      [1.1, 1.1, 0.55, 1.45, 1.3, 1.0],     # carried by the stand
                      [0.5, 0.5, 0.0, 3.0, 2.0, 0.02],      # a rug
                      [2.0, 2.0, 0.0, 3.3, 2.6, 0.75]])     # an elongated desk
    bins = np.zeros(4, int)
    got = _turned_bins(boxes, bins, graph, (4.0, 4.0, 2.6), np.arange(4))
    assert got.tolist() == [0, 0, 0, 18]
    assert _turned_bins(boxes, bins, graph, (4.0, 4.0, 2.6), np.arange(3)) is None


def test_the_generator_floor_lies_between_the_low_end_of_the_range_and_the_median():
    from pipeline.generator.sampling import LayoutGenerator

    gen = LayoutGenerator.load()
    floor = gen.plan_size_floor()  # (C, 2)
    assert floor.shape == (len(vocab.OBJECT_CLASSES), 2)
    typical, ranges = gen.typical_sizes(), gen.size_ranges()
    for cls, (low, _) in ranges.items():
        f = floor[vocab.CLASS_INDEX[cls]]
        assert np.all(f >= np.array(low[:2]) * (1 - 1e-3)), cls
        assert np.all(f <= np.array(typical[cls][:2]) + 1e-9), cls
        # the floor comes from the model's float32 log buffers, size_ranges from the recorded
        # ranges: equal to about 1e-4
        np.testing.assert_allclose(f, np.sqrt(np.array(low[:2]) * typical[cls][:2]), rtol=1e-3)
    unseen = [k for k, c in enumerate(vocab.OBJECT_CLASSES) if c not in ranges]
    assert np.isinf(floor[unseen]).all()


# Another sampled twin-beds layout (room 3.68 x 5.45 m, both beds across): post-processed once
# after the turn it is free of collisions, but the night stand is left short of the second bed,
# a touching relation that held before; the second pass closes it.
TWIN2_ROOM = (3.68, 5.45, 2.58)
TWIN2_BINS = np.array([6, 6, 6, 6, 6, 6, 18, 6, 0, 18])
TWIN2_BOXES = np.array([
    [0.17, 3.311, 0.0, 1.22, 5.304, 0.837], [2.408, 3.102, 0.0, 3.475, 5.105, 0.848],
    [1.55, 3.896, 0.0, 2.078, 4.337, 0.596], [1.561, 3.821, 0.582, 1.838, 4.098, 1.09],
    [0.038, 1.631, 0.0, 1.342, 2.25, 0.756], [0.394, 0.756, 0.0, 0.919, 1.292, 0.985],
    [1.992, 1.619, 0.0, 2.869, 1.941, 1.601], [-0.026, 2.945, 0.0, 0.93, 3.383, 0.945],
    [0.687, 1.699, 0.0, 2.977, 3.561, 0.015], [3.202, 1.359, 0.0, 3.595, 1.742, 0.945]])


def test_a_turned_layout_gets_a_second_pass_that_closes_what_the_first_left_short():
    first = post_process_batch(TWIN2_BOXES, TWIN2_BINS, [TWIN_GRAPH], [TWIN2_ROOM])
    held_first, pairs_first = _check(first, TWIN2_BINS, TWIN_GRAPH, TWIN2_ROOM)
    assert held_first.all() and len(pairs_first) >= 3
    turned = _turned_bins(first, TWIN2_BINS, TWIN_GRAPH, TWIN2_ROOM, np.unique(pairs_first))
    once = post_process_batch(TWIN2_BOXES, turned, [TWIN_GRAPH], [TWIN2_ROOM])
    held_once, pairs_once = _check(once, turned, TWIN_GRAPH, TWIN2_ROOM)
    assert pairs_once == [] and not held_once.all()  # one pass: the stand short of a bed

    boxes, bins = post_process_turning(TWIN2_BOXES, TWIN2_BINS, [TWIN_GRAPH], [TWIN2_ROOM])
    np.testing.assert_array_equal(bins, turned)
    held, pairs = _check(boxes, bins, TWIN_GRAPH, TWIN2_ROOM)
    assert pairs == [] and held.all()


# The sampled layout of the hand-written graph "two single beds, one right of the other" that
# the post-processing could not satisfy: both beds laid across a 3.19 m room (bins 6 and 18),
# 3.9 m of beds in a row; the repair separated them front to back ("left touching").
TWO_BEDS = _graph(["single_bed", "single_bed"], [(1, "right of", 0)])
TWO_BEDS_ROOM = (3.19, 5.56, 2.73)
TWO_BEDS_BINS = np.array([6, 18])
TWO_BEDS_BOXES = np.array([[-0.02, 0.12, 0.0, 1.01, 2.08, 0.8],
                           [1.94, 0.44, 0.0, 2.99, 2.44, 0.81]])


def test_beds_laid_across_are_turned_when_a_relation_fails_without_any_collision():
    first = post_process_batch(TWO_BEDS_BOXES, TWO_BEDS_BINS, [TWO_BEDS], [TWO_BEDS_ROOM])
    held_first, pairs_first = _check(first, TWO_BEDS_BINS, TWO_BEDS, TWO_BEDS_ROOM)
    assert pairs_first == [] and not held_first.any()  # free of collisions, "right of" missed
    boxes, bins = post_process_turning(TWO_BEDS_BOXES, TWO_BEDS_BINS, [TWO_BEDS],
                                       [TWO_BEDS_ROOM])
    assert set(((bins - TWO_BEDS_BINS) % 24).tolist()) == {6, 18}  # both turned a quarter
    held, pairs = _check(boxes, bins, TWO_BEDS, TWO_BEDS_ROOM)
    assert held.all() and pairs == []
    np.testing.assert_allclose(boxes[:, 3:] - boxes[:, :3],
                               TWO_BEDS_BOXES[:, 3:] - TWO_BEDS_BOXES[:, :3])  # sizes kept


def test_plan_floor_allows_shrinking_only_down_to_the_class_floor():
    """What a turn for a relation may shrink objects to: their size where the class's floor is
    larger, the floor where it is smaller, nothing with no floor given."""
    from pipeline.post.repair import _plan_floor

    floor = _floor(single_bed=(0.9, 1.8))
    got = _plan_floor(TWO_BEDS, TWO_BEDS_BOXES, floor)
    np.testing.assert_allclose(got, [[0.9, 1.8], [0.9, 1.8]])  # beds 1.03-1.05 x 1.96-2.0
    small = TWO_BEDS_BOXES.copy()
    small[:, 3:5] = small[:, :2] + [0.8, 1.7]
    np.testing.assert_allclose(_plan_floor(TWO_BEDS, small, floor), [[0.8, 1.7], [0.8, 1.7]])
    np.testing.assert_allclose(_plan_floor(TWO_BEDS, TWO_BEDS_BOXES, None),
                               TWO_BEDS_BOXES[:, 3:5] - TWO_BEDS_BOXES[:, :2])


def test_what_stands_on_a_turned_object_turns_with_it():
    # A television on a stand the turn picks: it keeps facing the way the stand faces (left
    # behind at bin 0 it would lie across the turned stand's depth, and settling would shrink
    # it to a third of its width).
    graph = _graph(["tv_stand", "television"], [(1, "on", 0)])
    boxes = np.array([[0.3, 1.5, 0.0, 1.8, 1.92, 0.5], [0.5, 1.6, 0.5, 1.6, 1.75, 1.15]])
    got = _turned_bins(boxes, np.array([0, 0]), graph, (4.0, 4.0, 2.6), np.array([0]))
    assert got.tolist() == [6, 6]
    got = _turned_bins(boxes, np.array([0, 12]), graph, (4.0, 4.0, 2.6), np.array([0]))
    assert got.tolist() == [6, 18]  # the same quarter turn, facing the other way as before


# A rug in front of a double bed, a TV stand in front of the rug, in a room 4.4 m deep (numbers
# from a delivered sample of the hand-written `master` graph): bed 2.11 m + rug 1.82 m + stand
# 0.42 m leave 5 cm for the two gaps the rules want over 2 cm each, so the translation-only
# repair leaves the stand touching the rug.
CHAIN_ROOM = (4.83, 4.4, 3.1)
CHAIN_GRAPH = _graph(["double_bed", "rug", "tv_stand"], [(1, "in front of", 0),
                                                         (2, "in front of", 1)])
CHAIN_BOXES = np.array([[1.894, 2.289, 0.0, 3.555, 4.4, 0.942],
                        [2.029, 0.442, 0.0, 3.978, 2.259, 0.014],
                        [2.290, 0.0, 0.0, 3.812, 0.423, 0.494]])
CHAIN_BINS = np.array([0, 12, 12])


def test_a_relation_that_no_translation_can_satisfy_is_met_with_smaller_furniture():
    plain = repair_relations_batch([CHAIN_BOXES], [CHAIN_BINS], [CHAIN_GRAPH], [CHAIN_ROOM])[0]
    held, pairs = _check(plain, CHAIN_BINS, CHAIN_GRAPH, CHAIN_ROOM)
    assert held.tolist() == [True, False] and pairs == []
    floor = _floor(rug=(1.6, 1.5), double_bed=(1.45, 1.92), tv_stand=(1.3, 0.38))
    out = _repaired_with_floor(CHAIN_BOXES, CHAIN_BINS, CHAIN_GRAPH, CHAIN_ROOM, floor)
    held, pairs = _check(out, CHAIN_BINS, CHAIN_GRAPH, CHAIN_ROOM)
    assert held.all() and pairs == []
    size, start = out[:, 3:] - out[:, :3], CHAIN_BOXES[:, 3:] - CHAIN_BOXES[:, :3]
    # Only the objects of the missed relation shrink, to at most their floor; heights stay.
    np.testing.assert_allclose(size[0], start[0])
    np.testing.assert_allclose(size[1:, :2], np.minimum(start[1:, :2], [[1.6, 1.5], [1.3, 0.38]]))
    np.testing.assert_allclose(size[:, 2], start[:, 2])
    # A layout whose relations all hold keeps its sizes even with a floor.
    roomy = (4.83, 5.0, 3.1)
    out = repair_relations_batch([CHAIN_BOXES], [CHAIN_BINS], [CHAIN_GRAPH], [roomy],
                                 size_floor=floor)[0]
    assert _check(out, CHAIN_BINS, CHAIN_GRAPH, roomy)[0].all()
    np.testing.assert_allclose(out[:, 3:] - out[:, :3], start)
