"""Hand-computed cases for pipeline.metrics."""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats

from pipeline.eval import metrics
from pipeline.graph import vocab
from pipeline.data.layout import Layout
from pipeline.graph.scene_graph import GraphObject, SceneGraph

BIN = math.radians(15)


def cube(x, y, z, s=1.0, h=None):
    """Box of side s (height h) with its min corner at (x, y, z)."""
    h = s if h is None else h
    return [x, y, z, x + s, y + s, z + h]


# ------------------------------------------------------------------------------- room edges
def test_objects_in_room_checks_floor_and_ceiling_at_the_tolerance():
    """Height counts like the footprint: a box 6 cm below the floor or above the ceiling is
    out, one 4 cm past either is in (tolerance 5 cm); sides: the same both ways."""
    room = (4.0, 3.0, 2.5)
    boxes = np.array([[1.0, 1.0, -0.06, 1.5, 1.5, 0.5],    # below the floor
                      [1.0, 1.0, -0.04, 1.5, 1.5, 0.5],
                      [1.0, 1.0, 2.0, 1.5, 1.5, 2.56],     # through the ceiling
                      [1.0, 1.0, 2.0, 1.5, 1.5, 2.54],
                      [-0.04, 1.0, 0.0, 0.5, 1.5, 0.5],    # the wall at x = 0
                      [3.5, 2.5, 0.0, 4.04, 3.04, 0.5],    # the far corner
                      [3.5, 2.5, 0.0, 4.06, 3.0, 0.5]])
    got = metrics.objects_in_room(boxes, np.zeros(7, int), room)
    assert got.tolist() == [False, True, False, True, True, True, False]
    assert not metrics.objects_in_room(boxes[1:2], np.zeros(1, int), room, tolerance_m=0.03)[0]


def test_objects_in_room_uses_rotated_footprint_and_tolerance():
    room = (10.0, 10.0, 3.0)
    boxes = np.array([
        cube(0.1, 0.1, 0.0),              # inside
        cube(-0.04, 2, 0),                # 4 cm out: within the 5 cm tolerance
        cube(-0.1, 2, 0),                 # 10 cm out
        cube(0.1, 4, 0),                  # inside at bin 0 ...
        cube(0.1, 4, 0),                  # ... but at 45 deg its corner reaches x = 0.6 - 0.707
        cube(5, 5, 2.5),                  # pokes through the ceiling by 0.5 m
    ])
    bins = np.array([0, 0, 0, 0, 3, 0])
    got = metrics.objects_in_room(boxes, bins, room)
    np.testing.assert_array_equal(got, [True, True, False, True, False, False])
    # tolerance 0 rejects the 4 cm overhang too
    assert not metrics.objects_in_room(boxes[1:2], bins[1:2], room, tolerance_m=0.0)[0]


# --------------------------------------------------------------------------------- accuracy
def test_accuracy_counts_room_edges_separately():
    r = metrics.GraphAccuracy(
        predicates=("left of", "on", "left of"),
        satisfied=np.array([True, False, True]),
        room_satisfied=np.array([True, True, False, True]),
    )
    assert r.accuracy == pytest.approx(2 / 3)
    assert r.accuracy_with_room == pytest.approx(5 / 7)
    empty = metrics.GraphAccuracy((), np.zeros(0, bool), np.array([True]))
    assert math.isnan(empty.accuracy) and empty.accuracy_with_room == 1.0


def test_summarize_accuracy_pools_relations_and_counts_per_predicate():
    a = metrics.GraphAccuracy(("left of", "on"), np.array([True, False]), np.array([True, True]))
    b = metrics.GraphAccuracy(("left of",), np.array([False]), np.array([True, False, True]))
    s = metrics.summarize_accuracy([a, b])
    assert s.accuracy == pytest.approx(1 / 3)  # pooled over 3 relations, not mean of 1/2 and 0
    assert s.accuracy_with_room == pytest.approx((1 + 4) / (3 + 5))
    assert s.accuracy_room_assumed == pytest.approx((1 + 5) / (3 + 5))
    assert s.per_predicate == {"__in_room__": (4, 5), "left of": (1, 2), "on": (0, 1)}


def test_scene_graph_accuracy_rejects_mismatched_objects():
    pytest.importorskip("pipeline.data.relations")
    layout = Layout.from_arrays((4, 4, 3), ["double_bed"],
                                np.array([[1, 1, 0, 2, 2, 1.0]]), [0])
    graph = SceneGraph((GraphObject("double_bed"), GraphObject("nightstand")))
    with pytest.raises(ValueError, match="matched by index"):
        metrics.scene_graph_accuracy(layout, graph)


def test_scene_graph_accuracy_against_relation_rules():
    relations = pytest.importorskip("pipeline.data.relations")
    # Two night stands, one on each side of a bed, a lamp on the left one, all at bin 0.
    room = (5.0, 5.0, 3.0)
    boxes = np.array([
        [1.5, 2.0, 0.0, 3.5, 4.0, 0.5],   # 0 bed
        [0.9, 3.5, 0.0, 1.5, 4.0, 0.5],   # 1 night stand flush against the bed's left side
        [3.5, 3.5, 0.0, 4.1, 4.0, 0.5],   # 2 night stand flush against its right side
        [1.0, 3.6, 0.5, 1.4, 3.9, 0.9],   # 3 lamp standing on night stand 1
    ])
    classes = ["double_bed", "nightstand", "nightstand", "table_lamp"]
    layout = Layout.from_arrays(room, classes, boxes, [0, 0, 0, 0])
    full = relations.full_scene_graph(layout)
    # The layout the graph was extracted from satisfies all of it, room edges included.
    r = metrics.scene_graph_accuracy(layout, full)
    assert r.satisfied.all() and r.room_satisfied.all()
    assert r.accuracy == 1.0 and r.accuracy_with_room == 1.0
    # Swap the night stands in x: every relation between them and the bed or the lamp that
    # depends on left/right must now fail, "on" included (the lamp stays at x ~ 1.2).
    swapped = boxes.copy()
    swapped[[1, 2]] = boxes[[2, 1]]
    moved = Layout.from_arrays(room, classes, swapped, [0, 0, 0, 0])
    r2 = metrics.scene_graph_accuracy(moved, full)
    expected = relations.relation_satisfied(moved, full)
    np.testing.assert_array_equal(r2.satisfied, expected)
    assert not r2.satisfied.all()
    on = [t for t, (s, p, o) in enumerate(full.relations) if p == "on"]
    assert on and not r2.satisfied[on].any()
    # Room edges measured on a raw proposal are taken as given.
    r3 = metrics.scene_graph_accuracy(layout, full, room_satisfied=np.array([1, 1, 0, 1], bool))
    assert r3.accuracy == 1.0
    n = len(full.relations)
    assert r3.accuracy_with_room == pytest.approx((n + 3) / (n + 4))


# --------------------------------------------------------------------------------- L1 loss
def test_l1_box_loss():
    a = np.zeros((2, 6))
    b = np.array([[0.1, 0, 0, 0.1, 0, 0], [0, 0, 0, 0, 0, -0.6]])
    assert metrics.l1_box_loss(a, b) == pytest.approx(0.8 / 12)
    with pytest.raises(ValueError, match="shape"):
        metrics.l1_box_loss(a, b[:1])


# ------------------------------------------------------------------------------- diversity
def test_circular_std_treats_bin_23_next_to_bin_0():
    bins = np.array([23, 1])
    expected = math.sqrt(-2 * math.log(math.cos(BIN))) / BIN  # R = cos 15 deg
    assert metrics.circular_std_bins(bins) == pytest.approx(expected)
    assert expected == pytest.approx(1.0, abs=0.02)  # about one bin, not 11
    assert np.std(bins) == 11.0
    # agrees with scipy on random sets, and per column
    rng = np.random.default_rng(0)
    sets = rng.integers(0, 24, size=(10, 7))
    np.testing.assert_allclose(
        metrics.circular_std_bins(sets, axis=0), scipy.stats.circstd(sets, high=24, low=0, axis=0)
    )
    assert metrics.circular_std_bins(np.array([5, 5, 5])) == pytest.approx(0.0, abs=1e-6)
    assert np.isfinite(metrics.circular_std_bins(np.array([0, 12])))  # R = 0


def test_diversity_std_hand_computed():
    # S = 2 samples of O = 2 objects.
    boxes = np.array([
        [[0.0, 0.0, 0.0, 0.2, 0.2, 0.2], [0.5, 0.5, 0.0, 0.6, 0.6, 0.1]],
        [[0.2, 0.0, 0.0, 0.4, 0.2, 0.2], [0.5, 0.5, 0.0, 0.8, 0.6, 0.1]],
    ])
    bins = np.array([[0, 23], [6, 1]])
    d = metrics.diversity_std(boxes, bins)
    # object 0: only x moves by 0.2 -> centre std (0.1, 0, 0) -> mean 0.1/3; size unchanged
    # object 1: width 0.1 -> 0.3 (std 0.1), centre x 0.55 -> 0.65 (std 0.05)
    np.testing.assert_allclose(d.size, [0.0, 0.1 / 3])
    np.testing.assert_allclose(d.position, [0.1 / 3, 0.05 / 3])
    np.testing.assert_allclose(d.rotation_bins, [3.0, 11.0])
    np.testing.assert_allclose(d.rotation_circular[1], metrics.circular_std_bins(np.array([23, 1])))
    assert d.rotation_circular[1] < 1.1
    # ddof=1 scales the population std by sqrt(S / (S - 1))
    np.testing.assert_allclose(metrics.diversity_std(boxes, bins, ddof=1).rotation_bins,
                               np.array([3.0, 11.0]) * math.sqrt(2))
    with pytest.raises(ValueError, match="expected boxes"):
        metrics.diversity_std(boxes[0], bins)


def test_identical_samples_have_zero_spread():
    boxes = np.tile(np.array([[[0.1, 0.2, 0.0, 0.3, 0.4, 0.5]]]), (10, 1, 1))
    d = metrics.diversity_std(boxes, np.full((10, 1), 7))
    for value in (d.size[0], d.position[0], d.rotation_bins[0]):
        assert value == pytest.approx(0.0, abs=1e-12)
    assert d.rotation_circular[0] == pytest.approx(0.0, abs=1e-6)


# ------------------------------------------------------------------------------ 3D IoU
def test_box_iou_3d_hand_computed():
    unit = np.array(cube(0, 0, 0))
    # shifted half a side along x: intersection 0.5, union 1.5
    assert metrics.box_iou_3d(unit, 0.0, np.array(cube(0.5, 0, 0)), 0.0) == pytest.approx(1 / 3)
    # shifted half a side up: same
    assert metrics.box_iou_3d(unit, 0.0, np.array(cube(0, 0, 0.5)), 0.0) == pytest.approx(1 / 3)
    # a unit square and itself turned 45 deg overlap in an octagon of area 2(sqrt2 - 1),
    # so IoU = 2(sqrt2 - 1) / (2 - 2(sqrt2 - 1)) = 1 / sqrt2
    assert metrics.box_iou_3d(unit, 0.0, unit, math.pi / 4) == pytest.approx(1 / math.sqrt(2))
    # a 2 x 1 box and itself turned 90 deg about its centre: a 1 x 1 overlap, union 3
    long = np.array([0, 0, 0, 2, 1, 1.0])
    assert metrics.box_iou_3d(long, 0.0, long, math.pi / 2) == pytest.approx(1 / 3)
    # a half turn maps a box onto itself
    assert metrics.box_iou_3d(long, 0.0, long, math.pi) == pytest.approx(1.0)
    # disjoint, and apart in height only
    assert metrics.box_iou_3d(unit, 0.0, np.array(cube(3, 0, 0)), 0.0) == 0.0
    assert metrics.box_iou_3d(unit, 0.0, np.array(cube(0, 0, 1)), 0.0) == 0.0


def test_box_iou_3d_vectorized_matches_pairwise():
    rng = np.random.default_rng(1)
    lo = rng.uniform(0, 2, (20, 3))
    boxes_a = np.concatenate([lo, lo + rng.uniform(0.2, 1.5, (20, 3))], 1)
    lo = rng.uniform(0, 2, (20, 3))
    boxes_b = np.concatenate([lo, lo + rng.uniform(0.2, 1.5, (20, 3))], 1)
    ya, yb = rng.uniform(0, 2 * math.pi, 20), rng.uniform(0, 2 * math.pi, 20)
    vec = metrics.box_iou_3d(boxes_a, ya, boxes_b, yb)
    one = [metrics.box_iou_3d(boxes_a[k], ya[k], boxes_b[k], yb[k]) for k in range(20)]
    np.testing.assert_allclose(vec, one)
    assert np.all((vec >= 0) & (vec <= 1)) and np.any(vec > 0)
    # symmetric
    np.testing.assert_allclose(metrics.box_iou_3d(boxes_b, yb, boxes_a, ya), vec)


def test_mean_iou_3d_matches_objects_by_index():
    room = (5.0, 5.0, 3.0)
    a = Layout.from_arrays(room, ["desk", "chair"], np.array([cube(0, 0, 0), cube(2, 2, 0)]), [0, 0])
    b = Layout.from_arrays(room, ["desk", "chair"], np.array([cube(0.5, 0, 0), cube(2, 2, 0)]),
                           [0, 6])  # the chair turned 90 deg about its centre is the same cube
    assert metrics.mean_iou_3d(a, b) == pytest.approx((1 / 3 + 1) / 2)
    c = Layout.from_arrays(room, ["desk"], np.array([cube(0, 0, 0)]), [0])
    with pytest.raises(ValueError, match="same graph"):
        metrics.mean_iou_3d(a, c)


# ------------------------------------------------------------------------------ collisions
def test_collisions_threshold_rotation_and_exemptions():
    boxes = np.array([
        cube(0, 0, 0),          # 0
        cube(0.5, 0, 0),        # 1: overlaps 0 by half its volume
        cube(1.0, 0, 0),        # 2: flush against 0 (zero volume), overlaps 1 by half
        cube(5, 5, 0),          # 3: alone ...
        cube(5.96, 5, 0),       # 4: overlaps 3 by 4 % -> below the 5 % threshold
        cube(8, 8, 0),          # 5
        cube(8.94, 8, 0),       # 6: overlaps 5 by 6 %
    ])
    bins = np.zeros(7, int)
    r = metrics.collisions(boxes, bins)
    assert sorted(map(tuple, r.pairs.tolist())) == [(0, 1), (1, 2), (5, 6)]
    assert r.num_checked == 21 and r.rate == pytest.approx(3 / 21)
    # exempting (1, 0) (either order) removes it from the count and the checked pairs
    exempt = np.zeros((7, 7), bool)
    exempt[1, 0] = exempt[0, 1] = True
    r = metrics.collisions(boxes, bins, exempt=exempt)
    assert sorted(map(tuple, r.pairs.tolist())) == [(1, 2), (5, 6)] and r.num_checked == 20
    # a lamp standing on a table touches it only at a face: no collision without exemption
    table_lamp = np.array([[0, 0, 0, 1, 1, 0.7], [0.3, 0.3, 0.7, 0.6, 0.6, 1.0]])
    assert len(metrics.collisions(table_lamp, [0, 0]).pairs) == 0


def test_collision_needs_rotated_footprints():
    # A 2 x 0.4 bench and a cube whose axis-aligned boxes overlap only when the bench is turned:
    # at bin 0 the bench spans y 0.8..1.2 and misses the cube at y 1.5..2.5; turned 90 deg about
    # its centre it spans y 0..2 and x 0.8..1.2 and runs into the cube (x 0.5..1.5).
    bench = [0, 0.8, 0, 2, 1.2, 0.5]
    box = [0.5, 1.5, 0, 1.5, 2.5, 1.0]
    assert len(metrics.collisions(np.array([bench, box]), [0, 0]).pairs) == 0
    assert len(metrics.collisions(np.array([bench, box]), [6, 0]).pairs) == 1


def test_overlap_exempt_from_relation_matrix():
    on, inside, left = (vocab.PREDICATE_INDEX[p] for p in ("on", "inside", "left of"))
    rel = np.array([[-1, on, left], [left, -1, left], [inside, left, -1]])
    ex = metrics.overlap_exempt(rel)
    np.testing.assert_array_equal(ex, [[0, 1, 1], [1, 0, 0], [1, 0, 0]])
    # a rug may lie under anything
    rel = np.array([[-1, left, left], [left, -1, left], [left, left, -1]])
    ex = metrics.overlap_exempt(rel, ["double_bed", "rug", "chair"])
    np.testing.assert_array_equal(ex, [[0, 1, 0], [1, 1, 1], [0, 1, 0]])


def test_settings_validate():
    with pytest.raises(ValueError, match="collision_fraction"):
        metrics.MetricSettings(collision_fraction=1.5)
    with pytest.raises(ValueError, match="room_tolerance_m"):
        metrics.MetricSettings(room_tolerance_m=-1)


def test_raw_accuracy_uses_the_same_rules_as_relation_satisfied():
    relations = pytest.importorskip("pipeline.data.relations")
    rng = np.random.default_rng(5)
    room = (5.0, 4.0, 2.7)
    classes = ["double_bed", "nightstand", "table_lamp", "wardrobe", "desk", "chair"]
    for _ in range(20):
        size = rng.uniform(0.3, 1.5, (6, 3))
        lo = rng.uniform(0, 1, (6, 3)) * (np.asarray(room) - size)
        bins = rng.integers(0, 24, 6)
        layout = Layout.from_arrays(room, classes, np.concatenate([lo, lo + size], 1), bins,
                                    clip_to_room=True)
        graph = relations.full_scene_graph(layout)
        np.testing.assert_array_equal(
            metrics.relations_satisfied(layout.boxes, layout.angle_bins, graph),
            relations.relation_satisfied(layout, graph))
        raw = metrics.raw_scene_graph_accuracy(layout.boxes, layout.angle_bins, room, graph)
        ref = metrics.scene_graph_accuracy(layout, graph)
        np.testing.assert_array_equal(raw.satisfied, ref.satisfied)
        np.testing.assert_array_equal(raw.room_satisfied, ref.room_satisfied)
    # a raw proposal through the wall (no valid Layout exists for it) is still judged
    boxes = np.array([[-1.0, 1, 0, 0.5, 2, 1], [1.0, 1, 0, 2, 2, 1]])
    graph = SceneGraph((GraphObject("desk"), GraphObject("chair")), ((0, "left of", 1),))
    r = metrics.raw_scene_graph_accuracy(boxes, [0, 0], room, graph)
    assert r.satisfied.tolist() == [True] and r.room_satisfied.tolist() == [False, True]
    assert r.accuracy == 1.0 and r.accuracy_with_room == pytest.approx(2 / 3)
