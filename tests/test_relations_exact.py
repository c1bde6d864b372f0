"""Pins for pipeline.data.relations beyond tests/test_relations.py: every user-facing error
message in full, the validation boundaries of RelationSettings, AttributeCutoffs (pairs,
quantiles, JSON) and sample_training_graph, the documented defaults, the exact edges of the
geometry rules (the 1 nm slack, the "on" tolerance), the settings reaching the layout-level
functions, the 0.5 thresholds of the attribute draw, two-object and one-object training graphs,
and random_sub_layout (sizes 2..O, supports of supports kept)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.data.layout import Layout, LayoutObject, footprint_bounds
from pipeline.data.relations import (CUTOFFS_FORMAT, GEOMETRY_EPS_M, AttributeCutoffs,
    RelationSettings, assign_attribute, compute_attribute_cutoffs, full_scene_graph,
    layout_relation_matrix, pair_predicates, random_sub_layout, relation_matrix,
    relation_satisfied, sample_attributes, sample_training_graph)
from pipeline.errors import InputError
from pipeline.graph import vocab
from pipeline.graph.scene_graph import GraphObject, SceneGraph

NAMES = vocab.PREDICATES
EPS = GEOMETRY_EPS_M


def _raises(message, fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` raises an InputError whose text is exactly ``message``."""
    with pytest.raises(InputError) as info:
        fn(*args, **kwargs)
    assert str(info.value) == message


def both_ways(boxes, settings=None):
    """Predicate names of (0, 1) and (1, 0), from relation_matrix and from pair_predicates
    (the two must agree; each is pinned here on its own)."""
    boxes = np.array(boxes, dtype=np.float64)
    bins = np.zeros(len(boxes), int)
    m = relation_matrix(boxes, bins, settings)
    p = pair_predicates(boxes, bins, np.array([0, 1]), np.array([1, 0]), settings)
    assert p.tolist() == [m[0, 1], m[1, 0]]
    return NAMES[m[0, 1]], NAMES[m[1, 0]]


# ------------------------------------------------------------------------ RelationSettings
def test_relation_settings_documented_defaults():
    """5 cm of "on" tolerance and a 2 cm touch margin (the class docstring, README)."""
    s = RelationSettings()
    assert (s.on_tolerance_m, s.touch_margin_m) == (0.05, 0.02)


@pytest.mark.parametrize("name", ["on_tolerance_m", "touch_margin_m"])
@pytest.mark.parametrize("value, shown", [("0.05", "'0.05'"), (None, "None"),
                                          (float("inf"), "inf"), (-1e-12, "-1e-12")])
def test_relation_settings_refuse_non_numbers_and_infinities_in_one_line(name, value, shown):
    _raises(f"relation settings: {name} must be a finite number >= 0 (metres), got {shown}",
            RelationSettings, **{name: value})


def test_relation_settings_accept_integers_and_the_smallest_values():
    assert RelationSettings(on_tolerance_m=0, touch_margin_m=1).touch_margin_m == 1
    assert RelationSettings(on_tolerance_m=5e-324).on_tolerance_m == 5e-324


# ---------------------------------------------------------------- exact edges of the rules
def test_touching_needs_more_than_the_slack_of_overlap_on_the_x_axis():
    """A flush pair (shared edge x = 1) with a margin of exactly GEOMETRY_EPS_M: the grown
    overlap is exactly the slack, which is not "IoU > 0"; twice the slack is."""
    obj = (0.0, 0.0, 0.0, 1.0, 1.0, 1.0)
    right = (1.0, 0.0, 0.0, 2.0, 1.0, 1.0)
    assert both_ways([right, obj], RelationSettings(touch_margin_m=EPS)) == \
        ("right of", "left of")
    assert both_ways([right, obj], RelationSettings(touch_margin_m=2 * EPS)) == \
        ("left touching", "right touching")


def test_touching_needs_more_than_the_slack_of_overlap_on_the_y_axis():
    obj = (0.0, 0.0, 0.0, 1.0, 1.0, 1.0)
    behind = (0.0, 1.0, 0.0, 1.0, 2.0, 1.0)  # shares the y = 1 edge
    assert both_ways([behind, obj], RelationSettings(touch_margin_m=EPS)) == \
        ("behind", "in front of")
    assert both_ways([behind, obj], RelationSettings(touch_margin_m=2 * EPS)) == \
        ("front touching", "behind touching")


# Nested footprints whose x edges differ by exactly the slack: nanometre-wide in x, because only
# there is a difference of exactly 1e-9 representable (the boxes are symmetric or chosen so that
# footprint_bounds reproduces their edges bit for bit; the preconditions check it).
SMALL = (-EPS, 1.0, 5.0, EPS, 2.0, 6.0)         # x -1..1 nm, y 1..2 m, high up
LEFT_EDGE_AT_SLACK = (-2 * EPS, 0.0, 0.0, 3.5 * EPS, 4.0, 1.0)  # min x 1 nm below SMALL's
RIGHT_EDGE_AT_SLACK = (-3.5 * EPS, 0.0, 0.0, 2 * EPS, 4.0, 1.0)  # max x 1 nm above SMALL's


def _x_bounds(box):
    lo, hi = footprint_bounds(np.array([box], dtype=np.float64), np.zeros(1))
    return lo[0, 0], hi[0, 0]


def test_an_edge_exactly_the_slack_inside_is_not_strictly_inside_on_the_low_side():
    (s_lo, s_hi), (b_lo, b_hi) = _x_bounds(SMALL), _x_bounds(LEFT_EDGE_AT_SLACK)
    assert s_lo - b_lo == EPS and b_hi - s_hi > 1.5 * EPS  # precondition
    # Not nested: the footprints overlap, so touching; SMALL's centre is in front (-y).
    assert both_ways([SMALL, LEFT_EDGE_AT_SLACK]) == ("behind touching", "front touching")


def test_an_edge_exactly_the_slack_inside_is_not_strictly_inside_on_the_high_side():
    (s_lo, s_hi), (b_lo, b_hi) = _x_bounds(SMALL), _x_bounds(RIGHT_EDGE_AT_SLACK)
    assert b_hi - s_hi == EPS and s_lo - b_lo > 1.5 * EPS  # precondition
    assert both_ways([SMALL, RIGHT_EDGE_AT_SLACK]) == ("behind touching", "front touching")


def test_an_edge_one_and_a_half_nanometres_inside_is_nested():
    """The documented slack is 1 nm: 1.5 nm clear of both edges is strictly inside."""
    big = (-2.5e-9, 0.0, 0.0, 2.5e-9, 4.0, 1.0)
    assert both_ways([SMALL, big]) == ("inside", "surrounding")


def test_on_holds_up_to_exactly_the_tolerance_plus_the_slack():
    """A box on the floor within a rug's footprint is "on" the rug while the rug is at most
    on_tolerance_m (+ the 1 nm slack) high: |bottom - top| = |0 - top|."""
    top = 0.05 + EPS
    chair = (0.5, 0.5, 0.0, 1.0, 1.0, 0.9)
    rug = (0.0, 0.0, 0.0, 2.0, 2.0, top)
    assert both_ways([chair, rug]) == ("on", "surrounding")
    thicker = (0.0, 0.0, 0.0, 2.0, 2.0, 0.05 + 3 * EPS)
    assert both_ways([chair, thicker]) == ("inside", "surrounding")
    # on_tolerance_m = 0: only the slack is left.
    exact = RelationSettings(on_tolerance_m=0.0)
    assert both_ways([chair, (0.0, 0.0, 0.0, 2.0, 2.0, EPS)], exact) == ("on", "surrounding")
    assert both_ways([chair, (0.0, 0.0, 0.0, 2.0, 2.0, 2 * EPS)], exact) == \
        ("inside", "surrounding")


# ------------------------------------------------------------------- layout-level settings
def flush_pair() -> Layout:
    """A night stand flush against a bed's left side (IoU exactly 0)."""
    return Layout((4.0, 4.0, 2.7), (
        LayoutObject("double_bed", (1.2, 1.5, 0.0, 2.8, 3.6, 0.55)),
        LayoutObject("nightstand", (0.75, 3.15, 0.0, 1.2, 3.6, 0.5)),
    ))


def test_layout_level_functions_use_the_settings_they_are_given():
    layout, paper = flush_pair(), RelationSettings(touch_margin_m=0.0)
    assert NAMES[layout_relation_matrix(layout)[1, 0]] == "right touching"
    assert NAMES[layout_relation_matrix(layout, paper)[1, 0]] == "left of"
    assert full_scene_graph(layout).relations == ((0, "left touching", 1),)
    assert full_scene_graph(layout, paper).relations == ((0, "right of", 1),)
    graph = SceneGraph((GraphObject("double_bed"), GraphObject("nightstand")),
                       ((1, "left of", 0),))
    assert relation_satisfied(layout, graph).tolist() == [False]
    assert relation_satisfied(layout, graph, paper).tolist() == [True]
    g = sample_training_graph(layout, np.random.default_rng(0), settings=paper)
    assert g.relations == ((0, "right of", 1),)


def test_relation_satisfied_of_a_graph_without_relations_is_an_empty_bool_array():
    layout = flush_pair()
    got = relation_satisfied(layout, SceneGraph((GraphObject("double_bed"),
                                                  GraphObject("nightstand"))))
    assert got.shape == (0,) and got.dtype == np.bool_


def test_mismatched_objects_are_refused_with_the_full_message():
    layout = flush_pair()
    _raises("layout has 2 objects but the scene graph has 1; pass the layout made for this graph",
            relation_satisfied, layout, SceneGraph((GraphObject("double_bed"),)))
    swapped = SceneGraph((GraphObject("double_bed"), GraphObject("wardrobe")))
    _raises("layout objects[1] is a 'nightstand' but scene graph objects[1] is a 'wardrobe'; "
            "pass the layout made for this graph", relation_satisfied, layout, swapped)


# ------------------------------------------------------------------------ AttributeCutoffs
def test_attribute_cutoffs_documented_default_quantiles():
    """Symmetric 30 % / 70 % tails (the module docstring's choice over the paper's 70 %)."""
    cut = AttributeCutoffs({}, {}, {})
    assert (cut.low_quantile, cut.high_quantile) == (0.3, 0.7)


def test_an_unknown_class_is_named_with_where_it_was_found():
    with pytest.raises(ValueError) as vocab_error:
        vocab.class_index("spaceship", where="attribute cut-offs: height['spaceship']")
    want = str(vocab_error.value)
    assert want.startswith("attribute cut-offs: height['spaceship']: unknown object class "
                           "'spaceship'; use one of 'armchair', ")
    _raises(want, AttributeCutoffs, {"spaceship": (1, 2)}, {"spaceship": (1, 2)}, {})
    _raises(want.replace("height[", "volume["), AttributeCutoffs, {}, {"spaceship": (1, 2)}, {})


@pytest.mark.parametrize("pair", [
    (True, 2.0),            # a bool is not a number here
    (0.5, False),
    (float("nan"), 1.0),
    (0.5, float("inf")),
    ("0.5", 1.0),
    (0.5, 1.0, 1.5),        # three numbers
    (0.5,),
    [],
    1.5,                    # not a pair at all
    "ab",                   # a two-character string is not a pair either
    {0.5, 1.0},
    (2.0, 1.0),             # low > high
])
def test_bad_cutoff_pairs_are_refused_in_one_line(pair):
    _raises(f"attribute cut-offs: height['sofa'] must be [low, high] finite numbers with "
            f"low <= high, got {pair!r}", AttributeCutoffs, {"sofa": pair}, {"sofa": (1, 2)}, {})
    _raises(f"attribute cut-offs: volume['sofa'] must be [low, high] finite numbers with "
            f"low <= high, got {pair!r}", AttributeCutoffs, {"sofa": (1, 2)}, {"sofa": pair}, {})


def test_cutoff_pairs_accept_lists_integers_and_equal_ends():
    cut = AttributeCutoffs({"sofa": [1, 1]}, {"sofa": (0.5, 2)}, {"sofa": 4})
    assert cut.height["sofa"] == (1.0, 1.0) and type(cut.height["sofa"][0]) is float
    assert cut.volume["sofa"] == (0.5, 2.0)


def test_counts_are_private_read_only_integers():
    counts = {"sofa": 4.0}
    cut = AttributeCutoffs({"sofa": (1, 2)}, {"sofa": (1, 2)}, counts)
    counts["sofa"] = 99
    assert dict(cut.counts) == {"sofa": 4} and type(cut.counts["sofa"]) is int
    with pytest.raises(TypeError):
        cut.counts["sofa"] = 5


def test_height_and_volume_must_list_the_same_classes():
    _raises("attribute cut-offs: 'height' and 'volume' must list the same classes",
            AttributeCutoffs, {"sofa": (1, 2)}, {"desk": (1, 2)}, {})


@pytest.mark.parametrize("low, high", [(0.0, 0.0), (0.0, 1.0), (0.5, 0.5), (1.0, 1.0)])
def test_quantiles_accept_the_closed_range(low, high):
    cut = AttributeCutoffs({}, {}, {}, low, high)
    assert (cut.low_quantile, cut.high_quantile) == (low, high)


@pytest.mark.parametrize("low, high", [(-0.1, 0.7), (0.8, 0.2), (0.3, 1.5), (0.3, 2.5)])
def test_quantiles_outside_the_range_are_refused_in_one_line(low, high):
    _raises(f"attribute cut-offs: need 0 <= low_quantile <= high_quantile <= 1, got {low}, {high}",
            AttributeCutoffs, {}, {}, {}, low, high)


def test_to_json_is_exact_and_in_vocabulary_order():
    """A class without a count writes count 0; the quantiles are written as given."""
    cut = AttributeCutoffs({"sofa": (0.5, 0.9), "armchair": (0.6, 1.0)},
                           {"sofa": (1.0, 2.0), "armchair": (0.3, 0.5)}, {"sofa": 3}, 0.25, 0.75)
    data = cut.to_json()
    assert data == {
        "format": "sln-attribute-cutoffs/1",
        "low_quantile": 0.25,
        "high_quantile": 0.75,
        "classes": {"armchair": {"height": [0.6, 1.0], "volume": [0.3, 0.5], "count": 0},
                    "sofa": {"height": [0.5, 0.9], "volume": [1.0, 2.0], "count": 3}},
    }
    assert list(data["classes"]) == ["armchair", "sofa"]
    back = AttributeCutoffs.from_json(json.loads(json.dumps(data)))
    assert (back.low_quantile, back.high_quantile) == (0.25, 0.75)
    assert dict(back.counts) == {"armchair": 0, "sofa": 3}
    assert dict(back.height) == dict(cut.height) and dict(back.volume) == dict(cut.volume)


def test_from_json_fills_the_documented_defaults():
    """No format: the current one; no quantiles: 0.3 and 0.7; no count: 0."""
    cut = AttributeCutoffs.from_json({"classes": {"sofa": {"height": [0.5, 0.9],
                                                           "volume": [1, 2]}}})
    assert (cut.low_quantile, cut.high_quantile) == (0.3, 0.7)
    assert dict(cut.counts) == {"sofa": 0}
    assert cut.height["sofa"] == (0.5, 0.9) and cut.volume["sofa"] == (1.0, 2.0)
    assert CUTOFFS_FORMAT == "sln-attribute-cutoffs/1"


def test_from_json_refusals_are_one_full_line():
    _raises("attribute cut-offs: expected a JSON object, got list", AttributeCutoffs.from_json, [])
    _raises("attribute cut-offs: unsupported format 'other/1'; expected "
            "'sln-attribute-cutoffs/1'", AttributeCutoffs.from_json, {"format": "other/1"})
    _raises("attribute cut-offs: missing 'classes' object {class: {height, volume, count}}",
            AttributeCutoffs.from_json, {"format": CUTOFFS_FORMAT})
    _raises("attribute cut-offs: missing 'classes' object {class: {height, volume, count}}",
            AttributeCutoffs.from_json, {"classes": [1, 2]})
    for entry in ({"volume": [1, 2]}, {"height": [1, 2]}, ["height", "volume"], "height volume"):
        _raises(f"attribute cut-offs: classes['sofa'] must have 'height' and 'volume' "
                f"[low, high] pairs, got {entry!r}",
                AttributeCutoffs.from_json, {"classes": {"sofa": entry}})


# ---------------------------------------------------------------- computing and assigning
def raised_wardrobes():
    """Wardrobes 2 m from the origin and 0.3 m up (positions must not matter), 1 x 0.5 m,
    heights 1, 2, 3, 4 m; and one sofa."""
    rooms = [Layout((6.0, 6.0, 5.0), (
        LayoutObject("wardrobe", (2.0, 2.0, 0.3, 3.0, 2.5, 0.3 + h)),
        LayoutObject("sofa", (4.0, 4.0, 0.0, 5.0, 5.0, 0.5 * h)),
    )) for h in (4.0, 1.0, 3.0, 2.0)]
    return rooms


def test_compute_attribute_cutoffs_hand_computed_with_custom_quantiles():
    # Wardrobe heights 1..4; quantile 0 -> 1, quantile 1 -> 4; volumes = 0.5 * height.
    # Sofa heights 0.5..2, volumes 0.5..2 (1 x 1 footprint).
    cut = compute_attribute_cutoffs(raised_wardrobes(), low_quantile=0.0, high_quantile=1.0)
    assert (cut.low_quantile, cut.high_quantile) == (0.0, 1.0)
    assert cut.height["wardrobe"] == pytest.approx((1.0, 4.0))
    assert cut.volume["wardrobe"] == pytest.approx((0.5, 2.0))
    assert cut.height["sofa"] == pytest.approx((0.5, 2.0))
    assert cut.volume["sofa"] == pytest.approx((0.5, 2.0))
    assert dict(cut.counts) == {"sofa": 4, "wardrobe": 4}
    # Defaults 0.3 / 0.7: rank 0.9 -> 1.9, rank 2.1 -> 3.1 (sorted 1, 2, 3, 4).
    default = compute_attribute_cutoffs(raised_wardrobes())
    assert (default.low_quantile, default.high_quantile) == (0.3, 0.7)
    assert default.height["wardrobe"] == pytest.approx((1.9, 3.1))


def test_no_layouts_and_unknown_tests_are_refused_in_one_line():
    _raises("attribute cut-offs: no layouts given; pass at least one layout",
            compute_attribute_cutoffs, iter(()))
    cut = compute_attribute_cutoffs(raised_wardrobes())
    _raises("attribute test 'weight' is unknown; use 'height' or 'volume'",
            assign_attribute, cut, "wardrobe", (1, 1, 1), "weight")


class FixedDraws:
    """A stand-in for np.random.Generator whose ``random(shape)`` returns given numbers."""

    def __init__(self, values):
        self.values = list(values)

    def random(self, shape):
        return np.array(self.values, dtype=np.float64).reshape(shape)


def test_sample_attributes_thresholds_at_exactly_one_half():
    """``use < 0.5`` gives none, else ``which < 0.5`` picks the height test, else volume. The
    wardrobe stands 2 m from the origin: its size is max - min."""
    cut = compute_attribute_cutoffs(raised_wardrobes())
    layout = Layout((6.0, 6.0, 5.0), (
        LayoutObject("wardrobe", (2.0, 2.0, 0.3, 3.0, 2.5, 4.3)),   # 4 m tall, 2 m^3: the top
        LayoutObject("wardrobe", (2.0, 2.0, 0.3, 3.0, 2.5, 1.3)),   # 1 m tall, 0.5 m^3
    ))
    assert sample_attributes(layout, FixedDraws([0.5, 0.5, 0.5, 0.5]), cut) == ["large", "small"]
    assert sample_attributes(layout, FixedDraws([0.5, 0.49, 0.99, 0.0]), cut) == \
        ["tall", "short"]
    assert sample_attributes(layout, FixedDraws([0.49, 0.0, 0.0, 0.99]), cut) == \
        ["none", "none"]


# ------------------------------------------------------------------------ training graphs
def test_partners_per_object_refusals_name_the_value():
    layout = flush_pair()
    for bad in (-1, 1.5, "2", None):
        _raises(f"partners_per_object must be an integer >= 0, got {bad!r}",
                sample_training_graph, layout, np.random.default_rng(0), partners_per_object=bad)
    assert sample_training_graph(layout, np.random.default_rng(0),
                                 partners_per_object=0).relations == ()
    assert sample_training_graph(layout, np.random.default_rng(0),
                                 partners_per_object=np.int64(1)).relations == \
        ((0, "left touching", 1),)


def test_two_objects_give_one_partner_relation():
    """Object 0 takes object 1; object 1 has no partner left (the pair is used)."""
    layout = Layout((6.0, 4.0, 3.0), (LayoutObject("sofa", (0.5, 1.0, 0.0, 2.5, 2.0, 0.8)),
                                      LayoutObject("wardrobe", (4.0, 1.0, 0.0, 5.0, 1.6, 2.0))))
    for seed in range(3):
        g = sample_training_graph(layout, np.random.default_rng(seed), partners_per_object=2)
        assert g.relations == ((0, "left of", 1),)


def test_one_partner_per_object_by_default():
    """Three objects in a row, default partners_per_object = 1: each object takes at most one
    partner, and object 0 always has one (two partners each would give object 0 both)."""
    o = LayoutObject
    row = Layout((9.0, 3.0, 3.0), (o("sofa", (0.5, 1.0, 0.0, 2.5, 2.0, 0.8)),
                                   o("desk", (3.5, 1.0, 0.0, 5.0, 1.6, 0.75)),
                                   o("wardrobe", (7.0, 1.0, 0.0, 8.0, 1.6, 2.0))))
    for seed in range(6):
        g = sample_training_graph(row, np.random.default_rng(seed))
        subjects = [s for s, _, _ in g.relations]
        assert subjects[0] == 0 and subjects == sorted(set(subjects)) and len(subjects) >= 2
        assert all(p == ("left of" if s < t else "right of") for s, p, t in g.relations)


def test_one_object_spends_draws_only_on_its_attribute():
    """Nothing to pair: the generator is used exactly as sample_attributes alone uses it."""
    cut = compute_attribute_cutoffs(raised_wardrobes())
    one = Layout((6.0, 6.0, 5.0), (LayoutObject("wardrobe", (2.0, 2.0, 0.3, 3.0, 2.5, 4.3)),))
    for seed in range(4):
        rng, ref = np.random.default_rng(seed), np.random.default_rng(seed)
        g = sample_training_graph(one, rng, cutoffs=cut)
        assert g.relations == ()
        assert [o.attribute for o in g.objects] == sample_attributes(one, ref, cut)
        assert rng.bit_generator.state == ref.bit_generator.state


# ------------------------------------------------------------------------ random sub-layout
def stacked_room() -> Layout:
    """A plant on a shelf on a table on a rug (three levels of support) and three others."""
    o = LayoutObject
    return Layout((6.0, 6.0, 3.0), (
        o("sofa", (4.0, 4.0, 0.0, 5.8, 5.0, 0.8)),
        o("plant", (1.2, 1.2, 1.0, 1.4, 1.4, 1.4)),
        o("rug", (0.5, 0.5, 0.0, 2.5, 2.5, 0.01)),
        o("wardrobe", (4.0, 0.2, 0.0, 5.2, 0.8, 2.0)),
        o("shelf", (1.0, 1.0, 0.75, 1.6, 1.6, 1.0)),
        o("table", (0.8, 0.8, 0.01, 2.0, 2.0, 0.75)),
        o("desk", (3.0, 2.5, 0.0, 4.2, 3.1, 0.75)),
    ))


def test_random_sub_layout_keeps_supports_of_supports_and_the_order():
    layout = stacked_room()
    assert {(s, o) for s, p, o in full_scene_graph(layout).relations if p == "on"} == \
        {(1, 4), (4, 5), (5, 2)}  # precondition: plant on shelf on table on rug
    # 160 seeds: the draw keeps the plant without any of its supports only a few times (k is
    # uniform in 2..7), and those are the draws that need all three rounds of support-keeping.
    sizes, plant_kept = set(), 0
    for seed in range(160):
        sub = random_sub_layout(layout, np.random.default_rng(seed))
        classes = sub.classes
        assert sub.room_size == layout.room_size
        kept = [layout.objects.index(o) for o in sub.objects]
        assert kept == sorted(kept) and len(set(kept)) == len(kept)
        assert 2 <= len(kept) <= 7
        sizes.add(len(kept))
        if "plant" in classes:
            plant_kept += 1
            assert {"shelf", "table", "rug"} <= set(classes), (seed, classes)
        if "shelf" in classes:
            assert {"table", "rug"} <= set(classes)
    assert plant_kept >= 30
    assert {2, 7} <= sizes  # both ends of 2..O are drawn


def test_random_sub_layout_of_two_objects_is_the_layout():
    layout = flush_pair()
    for seed in range(3):
        assert random_sub_layout(layout, np.random.default_rng(seed)) == layout


def test_a_bool_is_not_a_number_of_metres_or_partners():
    """True == 1 in Python; a settings file or call that says True means something else."""
    from pipeline.data.relations import RelationSettings, sample_training_graph

    with pytest.raises(InputError) as exc:
        RelationSettings(touch_margin_m=True)
    assert str(exc.value) == ("relation settings: touch_margin_m must be a finite number >= 0 "
                              "(metres), got True")
    layout = Layout((4.0, 3.0, 2.5), (LayoutObject("desk", (0.0, 0.0, 0.0, 1.0, 0.5, 0.75)),
                                      LayoutObject("chair", (2.0, 2.0, 0.0, 2.5, 2.5, 0.9))))
    with pytest.raises(InputError) as exc:
        sample_training_graph(layout, np.random.default_rng(0), partners_per_object=True)
    assert str(exc.value) == "partners_per_object must be an integer >= 0, got True"
