"""Pins for pipeline.eval.metrics beyond tests/test_metrics.py: every user-facing error message
in full, the validation boundaries of MetricSettings, the documented defaults, the "exceeds"
(strict) thresholds, and hand-computed cases for the code paths no other metric test walks:
graphs without relations, empty summaries, zero-volume boxes, the first box of a pair turned,
the plausibility helpers (graph exemptions, size ranges, active latent dimensions, the size
distribution distance)."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from pipeline.data.layout import Layout
from pipeline.eval import metrics
from pipeline.graph import vocab
from pipeline.graph.scene_graph import GraphObject, SceneGraph

BIN = math.radians(15)


def cube(x, y, z, s=1.0):
    """Cube of side s with its min corner at (x, y, z)."""
    return [x, y, z, x + s, y + s, z + s]


def _raises(exc_type, message, fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` raises ``exc_type`` whose text is exactly ``message``."""
    with pytest.raises(exc_type) as info:
        fn(*args, **kwargs)
    assert str(info.value) == message


# ------------------------------------------------------------------------- MetricSettings
def test_metric_settings_documented_defaults():
    """The docstring's defaults: the Layout's 5 cm tolerance, 5 % of the smaller box, the
    population std (ddof 0, as the authors' numbers suggest), rugs never collide."""
    s = metrics.MetricSettings()
    assert s.room_tolerance_m == 0.05
    assert s.collision_fraction == 0.05
    assert s.std_ddof == 0
    assert s.collision_free_classes == ("rug",)


def test_metric_settings_accept_the_edges_of_their_ranges():
    """room_tolerance_m >= 0 and collision_fraction in [0, 1): 0 is allowed for both; std_ddof
    is 0 or 1."""
    assert metrics.MetricSettings(room_tolerance_m=0.0).room_tolerance_m == 0.0
    assert metrics.MetricSettings(collision_fraction=0.0).collision_fraction == 0.0
    assert metrics.MetricSettings(collision_fraction=0.99).collision_fraction == 0.99
    assert metrics.MetricSettings(std_ddof=1).std_ddof == 1


def test_metric_settings_refusals_name_the_value_in_one_line():
    _raises(ValueError, "room_tolerance_m must be >= 0 metres, got -0.01",
            metrics.MetricSettings, room_tolerance_m=-0.01)
    _raises(ValueError, "room_tolerance_m must be >= 0 metres, got nan",
            metrics.MetricSettings, room_tolerance_m=float("nan"))
    _raises(ValueError, "collision_fraction must lie in [0, 1), got 1",
            metrics.MetricSettings, collision_fraction=1)
    _raises(ValueError, "collision_fraction must lie in [0, 1), got -0.01",
            metrics.MetricSettings, collision_fraction=-0.01)
    _raises(ValueError, "std_ddof must be 0 or 1, got 2", metrics.MetricSettings, std_ddof=2)


def test_metric_settings_store_free_classes_as_a_tuple_and_check_them():
    s = metrics.MetricSettings(collision_free_classes=["rug", "double_bed"])
    assert s.collision_free_classes == ("rug", "double_bed")  # a list is stored as a tuple
    allowed = ", ".join(repr(c) for c in vocab.OBJECT_CLASSES[1:])
    _raises(ValueError,
            f"collision_free_classes: unknown object class 'carpet'; use one of {allowed}",
            metrics.MetricSettings, collision_free_classes=("carpet",))


# ------------------------------------------------------------------------------ room edges
def test_objects_in_room_flush_with_every_wall_is_inside_at_zero_tolerance():
    """Touching the floor and the x = 0 / y = 0 walls, or the ceiling and the far walls, is
    inside even with no tolerance (the bounds are inclusive)."""
    room = (4.0, 3.0, 2.5)
    boxes = np.array([[0.0, 0.0, 0.0, 1.0, 1.0, 1.0],
                      [3.0, 2.0, 1.5, 4.0, 3.0, 2.5]])
    got = metrics.objects_in_room(boxes, np.zeros(2, int), room, tolerance_m=0.0)
    assert got.tolist() == [True, True]


# -------------------------------------------------------------------------------- accuracy
def _two_objects():
    return SceneGraph((GraphObject("desk"), GraphObject("chair")))


def test_accuracy_mismatch_messages_say_objects_are_matched_by_index():
    layout = Layout.from_arrays((4, 4, 3), ["desk"], np.array([cube(1, 1, 0)]), [0])
    _raises(ValueError,
            "layout has 1 objects but the graph has 2; objects are matched by index",
            metrics.scene_graph_accuracy, layout, _two_objects())
    _raises(ValueError,
            "1 boxes but the graph has 2 objects; objects are matched by index",
            metrics.relations_satisfied, np.array([cube(1, 1, 0)]), [0], _two_objects())


def test_scene_graph_accuracy_refuses_room_edges_of_the_wrong_length():
    layout = Layout.from_arrays((4, 4, 3), ["desk", "chair"],
                                np.array([cube(0, 0, 0), cube(2, 2, 0)]), [0, 0])
    _raises(ValueError, "room_satisfied must have one entry per object (2), got shape (3,)",
            metrics.scene_graph_accuracy, layout, _two_objects(),
            room_satisfied=np.array([True, True, False]))


def test_a_graph_without_relations_has_no_relation_verdicts():
    """No relations: an empty (0,) verdict, accuracy nan, and the with-room number is the
    share of objects inside the room (1 of 2 here: the first box is through the wall)."""
    boxes = np.array([[-1.0, 1, 0, 0.5, 2, 1], cube(2, 2, 0)])
    got = metrics.relations_satisfied(boxes, [0, 0], _two_objects())
    assert got.shape == (0,) and got.dtype == bool
    r = metrics.raw_scene_graph_accuracy(boxes, [0, 0], (4.0, 4.0, 3.0), _two_objects())
    assert r.predicates == () and r.satisfied.shape == (0,)
    assert math.isnan(r.accuracy) and r.accuracy_with_room == 0.5


def test_summaries_of_nothing_are_nan_not_an_error():
    s = metrics.summarize_accuracy([])
    assert math.isnan(s.accuracy) and math.isnan(s.accuracy_with_room)
    assert math.isnan(s.accuracy_room_assumed) and s.per_predicate == {}
    # a summary built by hand without the authors' number leaves it nan (not measured)
    assert math.isnan(metrics.AccuracySummary(1.0, 1.0, {}).accuracy_room_assumed)


# -------------------------------------------------------------------------------- L1 loss
def test_l1_box_loss_of_two_nonzero_sets_and_its_message():
    a = np.full((1, 6), 0.5)
    b = np.array([[0.25, 0.5, 0.5, 0.5, 0.5, 1.0]])
    assert metrics.l1_box_loss(a, b) == pytest.approx((0.25 + 0.5) / 6)  # |a - b|, not |a + b|
    _raises(ValueError, "box arrays differ in shape: (2, 6) vs (1, 6)",
            metrics.l1_box_loss, np.zeros((2, 6)), b)


# ------------------------------------------------------------------------------ diversity
def test_circular_std_of_identical_samples_is_zero_even_when_r_rounds_above_one():
    """Seven samples at bin 1: the mean unit vector's length rounds to 1 + 2e-16; the clip to
    1 keeps the spread 0 instead of the nan of sqrt(-2 ln R) for R > 1."""
    assert metrics.circular_std_bins(np.full(7, 1)) == 0.0
    d = metrics.diversity_std(np.tile([[[0.1, 0.1, 0.0, 0.2, 0.2, 0.1]]], (7, 1, 1)),
                              np.full((7, 1), 1))
    assert d.rotation_circular.tolist() == [0.0]


def test_circular_std_of_a_balanced_set_is_capped_at_r_1e_12():
    """Bins 0 and 12 cancel (R = 0): the documented cap R = 1e-12 gives sqrt(-2 ln 1e-12)
    = 7.43 rad = 28.4 bins, large and finite."""
    expected = math.sqrt(-2 * math.log(1e-12)) / BIN
    assert metrics.circular_std_bins(np.array([0, 12])) == pytest.approx(expected, rel=1e-9)
    assert expected == pytest.approx(28.39, abs=0.01)


def test_diversity_std_needs_more_samples_than_ddof():
    """One sample: fine for the population std (0), refused for ddof 1; two samples of a single
    object are enough for ddof 1 (the count is of samples S, not objects O)."""
    one = np.array([[[0.0, 0, 0, 0.1, 0.1, 0.1], [0.5, 0.5, 0, 0.6, 0.6, 0.1]]])  # S=1, O=2
    d = metrics.diversity_std(one, np.zeros((1, 2), int))
    assert d.size.tolist() == [0.0, 0.0] and d.rotation_bins.tolist() == [0.0, 0.0]
    _raises(ValueError, "need more than 1 samples for a standard deviation",
            metrics.diversity_std, one, np.zeros((1, 2), int), ddof=1)
    two = np.array([[[0.0, 0, 0, 0.1, 0.1, 0.1]], [[0.2, 0, 0, 0.3, 0.1, 0.1]]])  # S=2, O=1
    d = metrics.diversity_std(two, np.array([[0], [2]]), ddof=1)
    assert d.rotation_bins == pytest.approx([math.sqrt(2)])  # bins 0, 2: sample std sqrt(2)
    _raises(ValueError,
            "expected boxes (S, O, 6) and angle_bins (S, O), got (2, 6) and (2, 2)",
            metrics.diversity_std, np.zeros((2, 6)), np.zeros((2, 2), int))


# -------------------------------------------------------------------------------- 3D IoU
def test_box_iou_3d_is_scale_free_below_one_cubic_unit():
    """Two 0.5 m cubes shifted by a quarter metre: inter 0.0625, union 0.1875, IoU 1/3, the
    same as for unit cubes shifted by half a metre."""
    a, b = np.array(cube(0, 0, 0, 0.5)), np.array(cube(0.25, 0, 0, 0.5))
    assert metrics.box_iou_3d(a, 0.0, b, 0.0) == pytest.approx(1 / 3)


def test_box_iou_3d_of_zero_volume_boxes_is_zero_without_warnings():
    flat = np.array([[0.0, 0.0, 0.0, 1.0, 1.0, 0.0]])  # a zero-height footprint
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert metrics.box_iou_3d(flat, 0.0, flat, 0.0).tolist() == [0.0]


def test_intersection_volume_message_names_both_shapes():
    _raises(ValueError, "box arrays differ in shape: (1, 6) vs (2, 6)",
            metrics.intersection_volume_3d, np.zeros((1, 6)), 0.0, np.zeros((2, 6)), 0.0)


def test_mean_iou_3d_turns_the_first_layout_too():
    """A 2 x 1 box turned 90 deg (bin 6) in the first layout against itself unturned: a 1 x 1
    overlap, union 3, IoU 1/3."""
    room = (5.0, 5.0, 3.0)
    box = np.array([[1.0, 1.0, 0.0, 3.0, 2.0, 1.0]])
    a = Layout.from_arrays(room, ["desk"], box, [6])
    b = Layout.from_arrays(room, ["desk"], box, [0])
    assert metrics.mean_iou_3d(a, b) == pytest.approx(1 / 3)
    two = Layout.from_arrays(room, ["desk", "chair"], np.array([cube(0, 0, 0), cube(2, 2, 0)]),
                             [0, 0])
    _raises(ValueError, "layouts have 2 and 1 objects; they must come from the same graph",
            metrics.mean_iou_3d, two, a)


# ----------------------------------------------------------------------------- collisions
def test_collision_rate_is_zero_when_no_pair_is_eligible():
    single = metrics.collisions(np.array([cube(0, 0, 0)]), [0])
    assert single.num_checked == 0 and single.rate == 0.0
    everything_exempt = metrics.collisions(np.array([cube(0, 0, 0), cube(0.5, 0, 0)]), [0, 0],
                                           exempt=np.ones((2, 2), bool))
    assert everything_exempt.num_checked == 0 and everything_exempt.rate == 0.0


def test_collision_means_strictly_more_than_the_fraction():
    """Unit cubes 0.75 apart overlap by exactly a quarter of either: min_fraction 0.25 is not
    exceeded, 0.24 is."""
    boxes = np.array([cube(0, 0, 0), cube(0.75, 0, 0)])
    assert len(metrics.collisions(boxes, [0, 0], min_fraction=0.25).pairs) == 0
    assert metrics.collisions(boxes, [0, 0], min_fraction=0.24).pairs.tolist() == [[0, 1]]


def test_collision_turns_the_first_box_of_a_pair():
    """A 2 x 0.4 bench turned 90 deg about its centre (1, 1) spans x 0.8..1.2, y 0..2; a box
    at its end (x 0.8..1.2, y 0..0.3) lies wholly inside its footprint: they collide."""
    bench = [0.0, 0.8, 0.0, 2.0, 1.2, 0.5]
    end = [0.8, 0.0, 0.0, 1.2, 0.3, 0.5]
    assert metrics.collisions(np.array([bench, end]), [6, 0]).pairs.tolist() == [[0, 1]]
    assert metrics.objects_in_collision(np.array([bench, end]), [6, 0]).tolist() == [True, True]


def test_collision_and_exemption_shape_messages():
    _raises(ValueError, "exempt must be (3, 3), got (2, 2)", metrics.collisions,
            np.array([cube(0, 0, 0), cube(2, 0, 0), cube(4, 0, 0)]), [0, 0, 0],
            exempt=np.zeros((2, 2), bool))
    _raises(ValueError, "2 classes for a (3, 3) relation matrix", metrics.overlap_exempt,
            np.full((3, 3), -1), ["desk", "chair"])


def test_overlap_exempt_keeps_relation_exemptions_when_classes_are_given():
    on, left = vocab.PREDICATE_INDEX["on"], vocab.PREDICATE_INDEX["left of"]
    rel = np.array([[-1, left, left], [on, -1, left], [left, left, -1]])  # 1 on 0
    ex = metrics.overlap_exempt(rel, ["nightstand", "table_lamp", "chair"])
    np.testing.assert_array_equal(ex, [[0, 1, 0], [1, 0, 0], [0, 0, 0]])


def test_graph_overlap_exempt_hand_computed():
    """Lamp on night stand (either way), a rug with everything (itself included); a left-of
    pair is not exempt; without free classes only the relation remains."""
    g = SceneGraph((GraphObject("nightstand"), GraphObject("table_lamp"), GraphObject("rug"),
                    GraphObject("wardrobe")), ((1, "on", 0), (3, "left of", 0)))
    np.testing.assert_array_equal(metrics.graph_overlap_exempt(g), [[0, 1, 1, 0],
                                                                    [1, 0, 1, 0],
                                                                    [1, 1, 1, 1],
                                                                    [0, 0, 1, 0]])
    np.testing.assert_array_equal(metrics.graph_overlap_exempt(g, free_classes=()),
                                  [[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]])


# ------------------------------------------------------------------ physical plausibility
def test_sizes_plausible_ranges_are_inclusive_on_both_ends():
    """A night stand exactly at the low end, one exactly at the high end, one a centimetre
    over on one axis, one a centimetre under, and a class without a range."""
    ranges = {"nightstand": {"low": [0.5, 0.4, 0.6], "high": [0.75, 0.5, 1.0]}}
    boxes = np.array([[0.0, 0.0, 0.0, 0.5, 0.4, 0.6],
                      [1.0, 1.0, 0.0, 1.75, 1.5, 1.0],
                      [0.0, 0.0, 0.0, 0.5, 0.4, 1.01],
                      [0.0, 0.0, 0.0, 0.5, 0.39, 0.6],
                      [0.0, 0.0, 0.0, 0.5, 0.4, 0.6]])
    ok = metrics.sizes_plausible(["nightstand"] * 4 + ["sofa"], boxes, ranges)
    assert ok.tolist() == [True, True, False, False, False]


def test_active_latent_dims_hand_computed_at_several_thresholds():
    """KL(N(mu, s^2) || N(0, 1)) = (mu^2 + s^2 - 1 - ln s^2) / 2, averaged over the objects:
    dim 0 mu = 1: 0.5; dim 1 mu = +-2: 2.0; dim 2 s^2 = 2: (1 - ln 2) / 2 = 0.153; dim 3: 0.
    A dimension is active when its KL exceeds the threshold (default 0.01 nats)."""
    mu = np.array([[1.0, 2.0, 0.0, 0.0], [1.0, -2.0, 0.0, 0.0]])
    logvar = np.array([[0.0, 0.0, math.log(2), 0.0]] * 2)
    assert metrics.active_latent_dims(mu, logvar) == 3
    counts = {t: metrics.active_latent_dims(mu, logvar, threshold=t)
              for t in (0.2, 0.5, 0.6, 1.9, 2.0)}
    assert counts == {0.2: 2, 0.5: 1, 0.6: 1, 1.9: 1, 2.0: 0}


def test_size_distribution_distance_weights_classes_by_reference_count():
    """Constant sizes, so each axis' Wasserstein distance of log sizes is the log ratio:
    beds e times larger in b (distance 1, 5 in b), chairs e^2 times (distance 2, 10 in b):
    (1 * 5 + 2 * 10) / 15 = 5/3. Skipped: lamps (4 in b), desks (4 in a), sofas (not in a);
    exactly 5 (the default min_count) on both sides is enough."""
    bed, chair = [1.0, 2.0, 0.5], [0.5, 0.5, 0.9]
    a = {"table_lamp": np.tile(bed, (10, 1)), "double_bed": np.tile(bed, (5, 1)),
         "desk": np.tile(bed, (4, 1)), "chair": np.tile(chair, (10, 1))}
    b = {"table_lamp": np.tile(bed, (4, 1)) * 3, "sofa": np.tile(bed, (10, 1)),
         "double_bed": np.tile(bed, (5, 1)) * math.e, "desk": np.tile(bed, (10, 1)) * 3,
         "chair": np.tile(chair, (10, 1)) * math.e ** 2}
    assert metrics.size_distribution_distance(a, b) == pytest.approx(5 / 3)
    assert metrics.size_distribution_distance(a, b, min_count=6) == pytest.approx(2.0)
    assert math.isnan(metrics.size_distribution_distance(a, b, min_count=11))


@pytest.mark.parametrize("changes, message", [
    ({"collision_fraction": "0.1"}, "collision_fraction must be a number, got '0.1'"),
    ({"room_tolerance_m": True}, "room_tolerance_m must be a number, got True"),
    ({"room_tolerance_m": None}, "room_tolerance_m must be a number, got None"),
    ({"std_ddof": True}, "std_ddof must be 0 or 1, got True"),
    ({"std_ddof": 1.0}, "std_ddof must be 0 or 1, got 1.0"),
])
def test_settings_of_the_wrong_type_are_refused_by_name(changes, message):
    """A string, a bool or a float where the type matters gets the settings' own message, not
    a TypeError from a comparison (and True is not taken for ddof 1)."""
    _raises(ValueError, message, metrics.MetricSettings, **changes)
    assert metrics.MetricSettings(room_tolerance_m=np.float64(0.1), std_ddof=1).std_ddof == 1


def test_unsupported_objects_hand_computed():
    """Floating: not hanging, bottom > 5 cm up, no top within 5 cm under >= 10 % of the
    footprint. A lamp on a stand rests; a bed 1.5 m up floats; a lamp whose stand is 0.2 m
    lower floats; a pendant lamp hangs; a lamp 5 % over its stand's edge does not rest."""
    boxes = np.array([
        [0.0, 0.0, 0.0, 0.5, 0.5, 0.6],     # 0 night stand on the floor
        [0.1, 0.1, 0.62, 0.3, 0.3, 0.9],    # 1 lamp on it (2 cm gap: rests)
        [1.0, 0.0, 1.5, 3.0, 1.6, 2.1],     # 2 bed in the air
        [0.1, 0.1, 0.8, 0.3, 0.3, 1.0],     # 3 lamp 0.2 m above the stand's top: floats
        [2.0, 2.0, 2.0, 2.3, 2.3, 2.4],     # 4 pendant lamp: hangs
        [0.49, 0.2, 0.6, 0.69, 0.4, 0.8],   # 5 lamp overlapping the stand by 0.01 x 0.2 of 0.04
    ])
    classes = ["nightstand", "table_lamp", "double_bed", "table_lamp", "pendant_lamp",
               "table_lamp"]
    got = metrics.unsupported_objects(boxes, np.zeros(6, dtype=int), classes)
    assert got.tolist() == [False, False, True, True, False, True]
    # Rotated a quarter turn, a 1 x 0.2 lamp still rests over the middle of its stand.
    stand = [0.0, 0.0, 0.0, 1.0, 1.0, 0.5]
    lamp = [0.0, 0.4, 0.5, 1.0, 0.6, 0.7]
    assert not metrics.unsupported_objects(np.array([stand, lamp]), np.array([0, 6]),
                                           ["nightstand", "table_lamp"]).any()
    with pytest.raises(ValueError, match="classes"):
        metrics.unsupported_objects(boxes, np.zeros(6, dtype=int), classes[:2])


def test_unsupported_objects_judges_hanging_lamps_by_the_ceiling_when_given():
    """With the ceiling: a pendant lamp whose top is within 5 cm of it hangs; 10 cm short of
    it, it floats; one standing on the floor or on a table rests like a table lamp."""
    boxes = np.array([
        [2.0, 2.0, 2.0, 2.3, 2.3, 2.76],    # 0 top 4 cm under a 2.8 m ceiling: hangs
        [1.0, 1.0, 2.0, 1.3, 1.3, 2.7],     # 1 top 10 cm under it: floats
        [3.0, 3.0, 0.0, 3.3, 3.3, 0.4],     # 2 on the floor: rests
        [0.0, 0.0, 0.0, 0.8, 0.8, 0.7],     # 3 table
        [0.2, 0.2, 0.7, 0.5, 0.5, 1.0],     # 4 ceiling lamp set on the table: rests
    ])
    classes = ["pendant_lamp", "pendant_lamp", "pendant_lamp", "table", "ceiling_lamp"]
    bins = np.zeros(5, dtype=int)
    assert metrics.unsupported_objects(boxes, bins, classes, ceiling=2.8).tolist() == [
        False, True, False, False, False]
    assert not metrics.unsupported_objects(boxes, bins, classes).any()  # no ceiling: not judged


def test_backs_to_wall_by_hand():
    """A 4 x 3 m room. A bed facing -Y (bin 0) with its back 2 cm from the wall y = 3: against.
    A wardrobe facing +X (bin 6, back towards x = 0), its footprint x 0.6 .. 1.2: 60 cm off, not.
    A desk facing +Y (bin 12, back towards y = 0) 4 cm into the wall: against (5 cm either
    way). A desk facing -X (bin 18, back towards x = 4), its turned footprint x 3.48 .. 4.08:
    8 cm out of the room, not. A table lamp is not judged."""
    from pipeline.eval.metrics import backs_to_wall

    classes = ["double_bed", "wardrobe", "desk", "desk", "table_lamp"]
    boxes = np.array([[1.0, 0.78, 0.0, 2.6, 2.98, 0.6],
                      [0.3, 1.0, 0.0, 1.5, 1.6, 2.0],
                      [2.0, -0.04, 0.0, 3.2, 0.56, 0.75],
                      [3.18, 1.5, 0.0, 4.38, 2.1, 0.75],
                      [1.5, 1.5, 0.6, 1.8, 1.8, 1.0]])
    judged, against = backs_to_wall(classes, boxes, np.array([0, 6, 12, 18, 0]), (4.0, 3.0, 2.6))
    assert judged.tolist() == [True, True, True, True, False]
    assert against.tolist() == [True, False, True, False, False]
    # the procedural rooms stand every piece of wall furniture against a wall
    from pipeline.data.procedural import generate_split_rooms

    for room in generate_split_rooms(5, range(20)):
        judged, against = backs_to_wall(room.classes, room.boxes, room.angle_bins,
                                        room.room_size)
        assert against[judged].all()
