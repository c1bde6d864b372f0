"""Relations and attributes (pipeline/relations.py) and the `relations` command.

Hand-built pairs for every predicate and both sides of every angle boundary, a brute-force
pure-Python reference of the paper's table checked against the vectorized matrix, attribute
cut-offs on a hand-computed set, and the training-graph sampler.
"""
from __future__ import annotations

import io
import json
import math
import sys
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest

from pipeline.graph import vocab
from pipeline.__main__ import main
from pipeline.errors import InputError
from pipeline.data.layout import Layout, LayoutObject
from pipeline.data.relations import (GEOMETRY_EPS_M, AttributeCutoffs, RelationSettings,
    assign_attribute, compute_attribute_cutoffs, full_scene_graph, layout_relation_matrix,
    relation_matrix, relation_satisfied, sample_attributes, sample_training_graph)
from pipeline.graph.scene_graph import GraphObject, SceneGraph

PI = math.pi
NAMES = vocab.PREDICATES


def box_at(cx, cy, w=0.2, d=0.2, z0=0.0, h=0.5):
    """An unrotated box (6,) with footprint centre (cx, cy), width w (x), depth d (y)."""
    return (cx - w / 2, cy - d / 2, z0, cx + w / 2, cy + d / 2, z0 + h)


def rel(subject, obj, bins=(0, 0), settings=None) -> str:
    """Predicate name of (subject, object) for two boxes."""
    m = relation_matrix(np.array([subject, obj]), np.array(bins), settings)
    return NAMES[m[0, 1]]


def at_angle(phi, r, **kw):
    """A subject whose centre lies at angle phi, distance r from the object centre (5, 5)."""
    return box_at(5 + r * math.cos(phi), 5 + r * math.sin(phi), **kw)


OBJECT = box_at(5, 5)
BIG_OBJECT = box_at(5, 5, w=1.0, d=1.0)


# ------------------------------------------------------------------------ directional rules
@pytest.mark.parametrize("phi, far, touching", [
    (PI, "left of", "right touching"),
    (0.0, "right of", "left touching"),
    (PI / 2, "behind", "front touching"),
    (-PI / 2, "in front of", "behind touching"),
])
def test_each_sector_names_directional_and_touching_predicates(phi, far, touching):
    assert rel(at_angle(phi, 2.0), OBJECT) == far
    # Same-sized 1 m boxes 0.5 m apart overlap without nesting: the touching variant.
    assert rel(at_angle(phi, 0.5, w=1.0, d=1.0), BIG_OBJECT) == touching


# theta = atan2(Yi - Yj, Xi - Xj): each boundary with the sector just below and just above it.
BOUNDARIES = [
    # boundary,       below,          above
    (PI / 4,          "right of",     "behind"),
    (3 * PI / 4,      "behind",       "left of"),
    (-PI / 4,         "in front of",  "right of"),
    (-3 * PI / 4,     "left of",      "in front of"),
    (PI,              "left of",      "left of"),  # wraps to -pi: left on both sides
]
TOUCHING_OF = {"left of": "right touching", "right of": "left touching",
               "behind": "front touching", "in front of": "behind touching"}


@pytest.mark.parametrize("boundary, below, above", BOUNDARIES)
def test_both_sides_of_every_angle_boundary(boundary, below, above):
    delta = 0.01
    assert rel(at_angle(boundary - delta, 2.0), OBJECT) == below
    assert rel(at_angle(boundary + delta, 2.0), OBJECT) == above
    big = dict(w=1.0, d=1.0)
    assert rel(at_angle(boundary - delta, 0.5, **big), BIG_OBJECT) == TOUCHING_OF[below]
    assert rel(at_angle(boundary + delta, 0.5, **big), BIG_OBJECT) == TOUCHING_OF[above]


@pytest.mark.parametrize("dx, dy, theta, expected", [
    (1.0, 1.0, PI / 4, "right of"),          # right of (row 2) before behind (row 3)
    (-1.0, 1.0, 3 * PI / 4, "left of"),      # left of (row 1) before behind
    (1.0, -1.0, -PI / 4, "right of"),        # right of before in front of
    (-1.0, -1.0, -3 * PI / 4, "left of"),    # left of before in front of
    (-1.0, 0.0, PI, "left of"),
])
def test_exact_boundary_ties_go_to_the_first_row_of_the_table(dx, dy, theta, expected):
    assert math.atan2(dy, dx) == theta  # precondition: we really are on the boundary
    assert rel(box_at(5 + dx, 5 + dy), OBJECT) == expected
    touching = rel(box_at(5 + dx / 4, 5 + dy / 4, w=1.0, d=1.0), BIG_OBJECT)
    assert touching == TOUCHING_OF[expected]


def test_coincident_centres_count_as_theta_zero():
    # Same centre, different shape (neither nested): theta = atan2(0, 0) = 0.
    assert rel(box_at(5, 5, w=1.0, d=0.2), box_at(5, 5, w=0.2, d=1.0)) == "left touching"


def test_right_touching_means_the_subject_is_on_the_left():
    bed = (1.2, 1.5, 0.0, 2.8, 3.6, 0.55)
    left_stand = (0.75, 3.15, 0.0, 1.2, 3.6, 0.5)    # flush against the bed's left side
    right_stand = (2.8, 3.15, 0.0, 3.25, 3.6, 0.5)   # flush against its right side
    assert rel(left_stand, bed) == "right touching"   # its right side touches the bed
    assert rel(right_stand, bed) == "left touching"
    assert rel(bed, left_stand) == "left touching"    # the bed's left side touches it
    assert rel(bed, right_stand) == "right touching"


# ------------------------------------------------------------------------------- touching
def test_touch_margin_decides_flush_and_near_pairs():
    obj = (2.0, 2.0, 0.0, 3.0, 3.0, 1.0)
    flush = (1.5, 2.2, 0.0, 2.0, 2.8, 1.0)           # shares the x = 2 edge exactly
    gap_small = (1.485, 2.2, 0.0, 1.985, 2.8, 1.0)   # 1.5 cm gap < 2 cm margin
    gap_large = (1.475, 2.2, 0.0, 1.975, 2.8, 1.0)   # 2.5 cm gap > margin
    overlapping = (1.51, 2.2, 0.0, 2.01, 2.8, 1.0)   # 1 cm overlap
    paper = RelationSettings(touch_margin_m=0.0)
    assert rel(flush, obj) == "right touching"
    assert rel(gap_small, obj) == "right touching"
    assert rel(gap_large, obj) == "left of"
    assert rel(overlapping, obj) == "right touching"
    # Margin 0 is the paper's rule: IoU == 0 for flush and separated pairs.
    assert rel(flush, obj, settings=paper) == "left of"
    assert rel(gap_small, obj, settings=paper) == "left of"
    assert rel(overlapping, obj, settings=paper) == "right touching"
    assert rel(gap_large, obj, settings=RelationSettings(touch_margin_m=0.03)) == "right touching"


def test_touching_needs_overlap_on_both_axes():
    obj = (2.0, 2.0, 0.0, 3.0, 3.0, 1.0)
    corner_near = (0.98, 0.99, 0.0, 1.99, 1.99, 1.0)  # 1 cm gaps in x and y: grown boxes overlap
    beside_far = (1.0, 0.5, 0.0, 1.99, 1.5, 1.0)     # 1 cm gap in x, 50 cm in y
    assert rel(corner_near, obj) == "right touching"  # theta just below -3pi/4
    assert rel(corner_near, obj, settings=RelationSettings(touch_margin_m=0.0)) == "left of"
    assert rel(beside_far, obj) == "in front of"  # not "behind touching"


def test_touching_ignores_height_as_the_paper_does():
    # Top-down IoU only: a pendant lamp overhanging a wardrobe's footprint "touches" it.
    wardrobe = (1.0, 1.0, 0.0, 2.0, 1.6, 2.0)
    lamp = (1.8, 1.1, 2.3, 2.2, 1.5, 2.7)
    assert rel(lamp, wardrobe) == "left touching"


# ----------------------------------------------------------------------- inside/surrounding
def test_inside_and_surrounding_are_strict():
    big = (0.1, 0.1, 0.0, 0.7, 0.7, 0.4)            # a rug-like footprint
    small = (0.2, 0.3, 0.0, 0.4, 0.5, 1.0)
    assert rel(small, big) == "inside"
    assert rel(big, small) == "surrounding"
    shares_edge = (0.1, 0.3, 0.0, 0.3, 0.5, 1.0)     # min x equal to the big one's: not strict
    assert rel(shares_edge, big) == "right touching"  # it lies left of the big one's centre
    assert rel(big, shares_edge) == "left touching"
    same = (0.1, 0.1, 0.0, 0.7, 0.7, 1.0)
    assert rel(same, big) == "left touching"          # identical footprint, theta = 0
    tiny_margin = (0.1 + 1e-6, 0.3, 0.0, 0.3, 0.5, 1.0)  # 1 micron in: strictly inside
    assert rel(tiny_margin, big) == "inside"


def test_floating_point_rounding_does_not_make_shared_edges_nested():
    # 0.1 + 0.2 != 0.3 in floating point; an edge shared up to rounding is not "strictly inside".
    big = (0.1, 0.1, 0.0, 0.1 + 0.2 + 0.4, 0.7, 1.0)
    small = (0.3, 0.3, 0.0, 0.7, 0.5, 1.0)
    assert abs(big[3] - small[3]) < GEOMETRY_EPS_M and big[3] != small[3]
    assert rel(small, big) == "left touching"


# --------------------------------------------------------------------------------------- on
STAND = (1.0, 1.0, 0.0, 1.5, 1.5, 0.5)


def lamp(bottom):
    return (1.1, 1.1, bottom, 1.4, 1.4, bottom + 0.4)


@pytest.mark.parametrize("bottom, expected", [
    (0.5, "on"), (0.54, "on"), (0.46, "on"),           # within 5 cm of the top
    (0.56, "inside"), (0.44, "inside"),                # beyond: only nested footprints
    (1.5, "inside"),                                   # hanging far above
])
def test_on_tolerance(bottom, expected):
    assert rel(lamp(bottom), STAND) == expected


def test_on_tolerance_is_a_setting_in_metres_and_needs_containment():
    assert rel(lamp(0.56), STAND, settings=RelationSettings(on_tolerance_m=0.1)) == "on"
    assert rel(lamp(0.5), STAND, settings=RelationSettings(on_tolerance_m=0.0)) == "on"
    assert rel(lamp(0.52), STAND, settings=RelationSettings(on_tolerance_m=0.0)) == "inside"
    overhanging = (1.3, 1.1, 0.5, 1.6, 1.4, 0.9)       # sits on the top but sticks out
    assert rel(overhanging, STAND) == "left touching"
    # The stand is never "on" the lamp, whatever the heights.
    assert rel(STAND, lamp(0.5)) == "surrounding"


def test_on_is_independent_of_room_height():
    # The authors' 0.05 was in room-normalized units; ours is metres, so the room height is
    # irrelevant.
    objs = (LayoutObject("nightstand", STAND), LayoutObject("table_lamp", lamp(0.54)))
    for height in (2.5, 3.2):
        m = layout_relation_matrix(Layout((3.0, 3.0, height), objs))
        assert NAMES[m[1, 0]] == "on"


@pytest.mark.parametrize("lamp_first", [True, False])
def test_on_is_exclusive_for_the_pair(lamp_first):
    objs = [LayoutObject("nightstand", STAND), LayoutObject("table_lamp", lamp(0.5))]
    if lamp_first:
        objs.reverse()
    layout = Layout((3.0, 3.0, 2.6), tuple(objs))
    li, si = (0, 1) if lamp_first else (1, 0)
    m = layout_relation_matrix(layout)
    assert NAMES[m[li, si]] == "on"
    assert NAMES[m[si, li]] == "surrounding"
    graph = full_scene_graph(layout)
    assert graph.relations == ((li, "on", si),)
    for _ in range(5):
        g = sample_training_graph(layout, np.random.default_rng(_), partners_per_object=3)
        assert g.relations == ((li, "on", si),)


# --------------------------------------------------------------------------------- rotation
def test_rotated_footprint_by_90_degrees():
    shelf = (1.0, 1.75, 0.0, 3.0, 2.25, 0.8)          # 2 m x 0.5 m, centre (2, 2)
    plant = (1.9, 2.6, 0.8, 2.1, 2.8, 1.2)            # centre 0.7 m behind the shelf's centre
    # Unrotated: the plant is clear of the shelf (behind it).
    assert rel(plant, shelf, bins=(0, 0)) == "behind"
    # Turned by 90 degrees the shelf spans y 1..3: the plant stands on it.
    assert rel(plant, shelf, bins=(0, 6)) == "on"
    assert rel(plant, shelf, bins=(0, 18)) == "on"
    assert rel(plant, shelf, bins=(0, 12)) == "behind"  # 180 degrees: same footprint
    # Turning the small square plant by 90 degrees changes nothing.
    assert rel(plant, shelf, bins=(6, 6)) == "on"


def test_rotation_by_45_degrees_uses_the_bounding_rectangle():
    obj = (2.0, 2.0, 0.0, 3.0, 3.0, 1.0)                # 1 m square, centre (2.5, 2.5)
    near = (1.7, 2.4, 0.0, 1.8, 2.6, 1.0)               # 20 cm left of its unrotated edge
    assert rel(near, obj, bins=(0, 0)) == "left of"
    # At 45 degrees the square's bounding rectangle reaches 2.5 - 0.707 = 1.79 m.
    assert rel(near, obj, bins=(0, 3)) == "right touching"


# ----------------------------------------------------------------- brute-force reference
def reference_predicate(bi, ai, bj, aj, on_tol=0.05, margin=0.02) -> str:
    """The paper's Table 1 read literally, one pair at a time, in pure Python."""
    eps = GEOMETRY_EPS_M

    def centre(b):
        return (b[0] + b[3]) / 2, (b[1] + b[4]) / 2

    def footprint(b, a):  # axis-aligned bounds of the rotated footprint
        cx, cy = centre(b)
        hx, hy = (b[3] - b[0]) / 2, (b[4] - b[1]) / 2
        yaw = a * 2 * math.pi / 24
        c, s = math.cos(yaw), math.sin(yaw)
        xs = [cx + c * sx * hx - s * sy * hy for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        ys = [cy + s * sx * hx + c * sy * hy for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        return min(xs), min(ys), max(xs), max(ys)

    fi, fj = footprint(bi, ai), footprint(bj, aj)

    def strictly_inside(f, g):  # f inside g
        return (g[0] < f[0] - eps and f[2] < g[2] - eps
                and g[1] < f[1] - eps and f[3] < g[3] - eps)

    if strictly_inside(fi, fj):
        return "on" if abs(bi[2] - bj[5]) <= on_tol + eps else "inside"
    if strictly_inside(fj, fi):
        return "surrounding"
    m = margin / 2
    gi = (fi[0] - m, fi[1] - m, fi[2] + m, fi[3] + m)
    gj = (fj[0] - m, fj[1] - m, fj[2] + m, fj[3] + m)
    ix = min(gi[2], gj[2]) - max(gi[0], gj[0])
    iy = min(gi[3], gj[3]) - max(gi[1], gj[1])
    inter = (ix if ix > eps else 0.0) * (iy if iy > eps else 0.0)
    union = ((gi[2] - gi[0]) * (gi[3] - gi[1]) + (gj[2] - gj[0]) * (gj[3] - gj[1]) - inter)
    iou = inter / union
    (xi, yi), (xj, yj) = centre(bi), centre(bj)
    theta = math.atan2(yi - yj, xi - xj)
    if theta >= 3 * math.pi / 4 or theta <= -3 * math.pi / 4:
        return "right touching" if iou > 0 else "left of"
    if -math.pi / 4 <= theta <= math.pi / 4:
        return "left touching" if iou > 0 else "right of"
    if math.pi / 4 <= theta <= 3 * math.pi / 4:
        return "front touching" if iou > 0 else "behind"
    return "behind touching" if iou > 0 else "in front of"


def random_scene(rng, n):
    """Boxes on a 5 cm grid (so shared edges, flush contacts, equal centres and exact
    diagonals are common), some stacked on others with gaps around the "on" tolerance."""
    q = 0.05
    boxes = []
    for k in range(n):
        size = rng.integers(1, 30, 2) * q
        lo = rng.integers(0, 60, 2) * q
        z0, h = 0.0, rng.integers(1, 20) * q
        if boxes and rng.random() < 0.35:  # stack on / hover above an earlier box
            base = boxes[rng.integers(len(boxes))]
            lo = np.array(base[:2]) + rng.integers(0, 3, 2) * q
            size = np.maximum(np.array(base[3:5]) - lo - rng.integers(0, 3, 2) * q, q)
            z0 = base[5] + rng.choice([0.0, -0.02, 0.03, 0.05, 0.08, -0.06])
        if k and rng.random() < 0.1:  # an exact duplicate footprint
            lo, size = np.array(boxes[-1][:2]), np.array(boxes[-1][3:5]) - np.array(boxes[-1][:2])
        boxes.append((lo[0], lo[1], z0, lo[0] + size[0], lo[1] + size[1], z0 + h))
    bins = rng.choice([0, 0, 0, 6, 12, 18, 3, 1, 9, 23], size=n)
    return np.array(boxes, dtype=np.float64), bins


@pytest.mark.parametrize("settings", [RelationSettings(), RelationSettings(0.0, 0.0),
                                      RelationSettings(0.1, 0.05)])
def test_vectorized_matrix_matches_brute_force_reference(settings):
    rng = np.random.default_rng(1234)
    counts = np.zeros(len(NAMES), int)
    for trial in range(150):
        boxes, bins = random_scene(rng, int(rng.integers(2, 14)))
        m = relation_matrix(boxes, bins, settings)
        assert m.shape == (len(boxes), len(boxes)) and m.dtype == np.int64
        assert np.all(np.diag(m) == -1)
        for i in range(len(boxes)):
            for j in range(len(boxes)):
                if i == j:
                    continue
                want = reference_predicate(boxes[i], bins[i], boxes[j], bins[j],
                                           settings.on_tolerance_m, settings.touch_margin_m)
                got = NAMES[m[i, j]]
                assert got == want, (f"trial {trial}, pair ({i}, {j}): vectorized {got!r}, "
                                     f"reference {want!r}; boxes {boxes[i]}, {boxes[j]}, "
                                     f"bins {bins[i]}, {bins[j]}")
                counts[m[i, j]] += 1
    # The random scenes exercise every predicate (else this test would prove little).
    assert all(counts[vocab.PREDICATE_INDEX[p]] > 0 for p in NAMES[1:]), dict(zip(NAMES, counts))


@pytest.mark.parametrize("settings", [RelationSettings(), RelationSettings(0.0, 0.0),
                                      RelationSettings(0.1, 0.05)])
def test_pair_predicates_equal_the_matrix_entries(settings):
    """``pair_predicates`` (the repair's per-pair judge) gives exactly ``relation_matrix``'s
    entries for any list of pairs, -1 for a pair of an object with itself."""
    from pipeline.data.relations import pair_predicates

    rng = np.random.default_rng(99)
    seen = set()
    for _ in range(150):
        boxes, bins = random_scene(rng, int(rng.integers(2, 14)))
        m = relation_matrix(boxes, bins, settings)
        i = rng.integers(0, len(boxes), 3 * len(boxes))
        j = rng.integers(0, len(boxes), 3 * len(boxes))
        got = pair_predicates(boxes, bins, i, j, settings)
        assert got.dtype == np.int64 and got.shape == i.shape
        np.testing.assert_array_equal(got, m[i, j])
        seen.update(got.tolist())
    assert seen >= {-1} | {vocab.PREDICATE_INDEX[p] for p in NAMES[1:]}, seen  # all exercised


def test_relation_matrix_of_zero_and_one_object_and_no_mutation():
    assert relation_matrix(np.zeros((0, 6)), np.zeros(0, int)).shape == (0, 0)
    assert relation_matrix(np.array([STAND]), np.array([0])).tolist() == [[-1]]
    boxes = np.array([STAND, lamp(0.5)])
    bins = np.array([6, 0])
    before = boxes.copy(), bins.copy()
    relation_matrix(boxes, bins)
    assert np.array_equal(boxes, before[0]) and np.array_equal(bins, before[1])


def test_relation_settings_reject_bad_values():
    with pytest.raises(InputError, match=r"^relation settings: touch_margin_m must be a finite "
                                         r"number >= 0 \(metres\), got -0\.01$"):
        RelationSettings(touch_margin_m=-0.01)
    with pytest.raises(InputError, match=r"^relation settings: on_tolerance_m must be a finite "
                                         r"number >= 0 \(metres\), got nan$"):
        RelationSettings(on_tolerance_m=float("nan"))
    RelationSettings(0.0, 0.0)  # zero is allowed: exact rules


def test_relation_settings_are_immutable():
    import dataclasses

    s = RelationSettings()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.touch_margin_m = 0.5


def test_angle_bins_may_come_as_a_column():
    """(O, 1) bins (a column from a table) are read as (O,): the same matrix."""
    rng = np.random.default_rng(4)
    boxes, bins = random_scene(rng, 6)
    np.testing.assert_array_equal(relation_matrix(boxes, bins.reshape(-1, 1)),
                                  relation_matrix(boxes, bins))


# ------------------------------------------------------------------------ graph-level API
def bedroom() -> Layout:
    o = LayoutObject
    return Layout((4.0, 3.6, 2.7), (
        o("double_bed", (1.2, 1.5, 0.0, 2.8, 3.6, 0.55)),
        o("nightstand", (0.75, 3.15, 0.0, 1.2, 3.6, 0.5)),
        o("nightstand", (2.8, 3.15, 0.0, 3.25, 3.6, 0.5)),
        o("table_lamp", (0.85, 3.25, 0.5, 1.1, 3.5, 0.95)),
        o("table_lamp", (2.9, 3.25, 0.5, 3.15, 3.5, 0.95)),
        o("rug", (0.9, 1.0, 0.0, 3.1, 3.0, 0.01)),
        o("wardrobe", (3.1, 0.7, 0.0, 4.3, 1.3, 2.1), angle_bin=6),
        o("tv_stand", (1.4, 0.0, 0.0, 2.6, 0.45, 0.5), angle_bin=12),
        o("television", (1.5, 0.1, 0.5, 2.5, 0.3, 1.1), angle_bin=12),
        o("desk", (-0.3, 0.8, 0.0, 0.9, 1.4, 0.75), angle_bin=18),
        o("chair", (0.675, 0.875, 0.0, 1.125, 1.325, 0.9), angle_bin=6),
        o("pendant_lamp", (1.75, 2.3, 2.1, 2.25, 2.8, 2.7)),
        o("plant", (3.5, 3.1, 0.0, 3.9, 3.5, 1.0)),
    ))


ON_PAIRS = {(3, 1), (4, 2), (8, 7)}


def test_full_scene_graph_lists_every_pair_once_and_is_satisfied():
    layout = bedroom()
    g = full_scene_graph(layout)
    n = layout.num_objects
    pairs = [frozenset((s, o)) for s, _, o in g.relations]
    assert len(pairs) == len(set(pairs)) == n * (n - 1) // 2
    assert {(s, o) for s, p, o in g.relations if p == "on"} == ON_PAIRS
    assert relation_satisfied(layout, g).all()
    assert [o.cls for o in g.objects] == layout.classes
    words = {(layout.classes[s], p, layout.classes[o]) for s, p, o in g.relations}
    assert ("double_bed", "left touching", "nightstand") in words
    assert ("double_bed", "right touching", "nightstand") in words


def test_relation_satisfied_flags_wrong_relations_and_accepts_reverse_of_on():
    layout = bedroom()
    objects = tuple(GraphObject(c) for c in layout.classes)
    graph = SceneGraph(objects, (
        (1, "right touching", 0),   # true: left night stand's right side touches the bed
        (1, "surrounding", 3),      # true: reverse of "lamp on night stand"
        (11, "inside", 0),          # true: pendant lamp above the bed
        (6, "right of", 9),         # true
    ))
    assert relation_satisfied(layout, graph).tolist() == [True, True, True, True]
    # the opposites of the first two (one graph with both would be refused as contradictory)
    wrong = SceneGraph(objects, ((1, "left touching", 0), (1, "on", 3)))
    assert relation_satisfied(layout, wrong).tolist() == [False, False]
    empty = SceneGraph(graph.objects)
    assert relation_satisfied(layout, empty).shape == (0,)


def test_relation_satisfied_rejects_mismatched_objects():
    layout = bedroom()
    with pytest.raises(InputError, match="13 objects but the scene graph has 2"):
        relation_satisfied(layout, SceneGraph((GraphObject("sofa"), GraphObject("desk"))))
    wrong = SceneGraph(tuple(GraphObject("sofa") for _ in layout.classes))
    with pytest.raises(InputError, match="objects\\[0\\] is a 'double_bed'"):
        relation_satisfied(layout, wrong)


# ------------------------------------------------------------------------------ attributes
def wardrobe_layouts():
    """Five 1 m x 0.5 m wardrobes of heights 1.0..3.0 m, plus one sofa (a single sample)."""
    rooms = [Layout((4.0, 4.0, 3.2), (LayoutObject("wardrobe", (0, 0, 0, 1.0, 0.5, h)),))
             for h in (3.0, 1.0, 2.5, 1.5, 2.0)]
    rooms.append(Layout((4.0, 4.0, 3.2), (LayoutObject("sofa", (1, 1, 0, 3, 2, 0.8)),)))
    return rooms


def test_attribute_cutoffs_on_a_hand_computed_set():
    cut = compute_attribute_cutoffs(wardrobe_layouts())
    # Sorted heights 1, 1.5, 2, 2.5, 3; linear quantiles: 30% at rank 1.2 -> 1.6, 70% at 2.8 -> 2.4.
    assert cut.height["wardrobe"] == pytest.approx((1.6, 2.4))
    assert cut.volume["wardrobe"] == pytest.approx((0.8, 1.2))  # footprint 0.5 m^2
    assert cut.counts == {"wardrobe": 5, "sofa": 1}
    assert cut.height["sofa"] == pytest.approx((0.8, 0.8))

    def attr(h, test):
        return assign_attribute(cut, "wardrobe", (1.0, 0.5, h), test)

    assert [attr(h, "height") for h in (1.0, 1.6, 1.61, 2.0, 2.39, 2.4, 3.0)] == \
        ["short", "short", "none", "none", "none", "tall", "tall"]
    assert [attr(h, "volume") for h in (1.0, 2.0, 3.0)] == ["small", "none", "large"]
    # A class never seen, or one without spread, gets no attribute.
    assert assign_attribute(cut, "desk", (1, 1, 5), "height") == "none"
    assert assign_attribute(cut, "sofa", (2, 1, 0.8), "height") == "none"
    with pytest.raises(InputError, match="'weight'"):
        assign_attribute(cut, "wardrobe", (1, 1, 1), "weight")


def test_attribute_cutoffs_depend_on_sizes_not_positions():
    """The same wardrobes standing elsewhere (and 0.2 m up) give the same cut-offs: sizes are
    max - min, never max + min."""
    moved = [Layout((8.0, 8.0, 3.5), tuple(
        LayoutObject(o.cls, (o.box[0] + 1.5, o.box[1] + 2.0, o.box[2] + 0.2,
                             o.box[3] + 1.5, o.box[4] + 2.0, o.box[5] + 0.2)) for o in lay.objects))
        for lay in wardrobe_layouts()]
    a, b = compute_attribute_cutoffs(wardrobe_layouts()), compute_attribute_cutoffs(moved)
    assert set(a.height) == set(b.height) == {"wardrobe", "sofa"}
    for cls in a.height:
        assert b.height[cls] == pytest.approx(a.height[cls])
        assert b.volume[cls] == pytest.approx(a.volume[cls])
    assert b.height["wardrobe"] == pytest.approx((1.6, 2.4))


def test_attribute_cutoffs_json_round_trip_and_validation():
    cut = compute_attribute_cutoffs(wardrobe_layouts())
    data = json.loads(json.dumps(cut.to_json()))
    assert data["format"] == "sln-attribute-cutoffs/1"
    back = AttributeCutoffs.from_json(data)
    assert dict(back.height) == dict(cut.height) and dict(back.volume) == dict(cut.volume)
    assert dict(back.counts) == dict(cut.counts)
    bad = json.loads(json.dumps(data))
    bad["classes"]["spaceship"] = bad["classes"]["wardrobe"]
    with pytest.raises(InputError, match="unknown object class 'spaceship'"):
        AttributeCutoffs.from_json(bad)
    bad = json.loads(json.dumps(data))
    bad["classes"]["wardrobe"]["height"] = [2.0, 1.0]
    with pytest.raises(InputError, match="low <= high"):
        AttributeCutoffs.from_json(bad)
    with pytest.raises(InputError, match="unsupported format"):
        AttributeCutoffs.from_json({**data, "format": "other/1"})
    with pytest.raises(InputError, match="no layouts"):
        compute_attribute_cutoffs([])


def test_attribute_cutoffs_copy_the_callers_tables():
    height = {"sofa": (0.5, 0.9)}
    cut = AttributeCutoffs(height, {"sofa": (1.0, 2.0)}, {"sofa": 3})
    height["sofa"] = (5.0, 6.0)
    assert cut.height["sofa"] == (0.5, 0.9)
    with pytest.raises(TypeError):
        cut.height["sofa"] = (0.0, 1.0)


def test_sample_attributes_half_none_then_height_or_volume():
    cut = compute_attribute_cutoffs(wardrobe_layouts())
    tallest = Layout((4.0, 4.0, 3.2), (LayoutObject("wardrobe", (0, 0, 0, 1.0, 0.5, 3.0)),))
    rng = np.random.default_rng(7)
    draws = [sample_attributes(tallest, rng, cut)[0] for _ in range(4000)]
    frac = {a: draws.count(a) / len(draws) for a in ("none", "tall", "large")}
    assert set(draws) == {"none", "tall", "large"}
    assert frac["none"] == pytest.approx(0.5, abs=0.03)
    assert frac["tall"] == pytest.approx(0.25, abs=0.03)
    assert frac["large"] == pytest.approx(0.25, abs=0.03)
    a = sample_attributes(tallest, np.random.default_rng(3), cut)
    assert a == sample_attributes(tallest, np.random.default_rng(3), cut)


# ------------------------------------------------------------------------ training graphs
def test_sample_training_graph_is_deterministic_by_seed():
    layout = bedroom()
    cut = compute_attribute_cutoffs([layout, bedroom()])
    graphs = [sample_training_graph(layout, np.random.default_rng(s), cutoffs=cut) for s in range(6)]
    again = [sample_training_graph(layout, np.random.default_rng(s), cutoffs=cut) for s in range(6)]
    assert graphs == again
    assert len({g.relations for g in graphs}) > 1  # different seeds, different graphs


@pytest.mark.parametrize("k", [0, 1, 2, 3])
def test_sample_training_graph_edges(k):
    layout = bedroom()
    m = layout_relation_matrix(layout)
    n = layout.num_objects
    for seed in range(20):
        g = sample_training_graph(layout, np.random.default_rng(seed), partners_per_object=k)
        pairs = [frozenset((s, o)) for s, _, o in g.relations]
        assert len(pairs) == len(set(pairs)), "duplicate or reversed duplicate pair"
        on = [(s, o) for s, p, o in g.relations if p == "on"]
        assert set(on) == ON_PAIRS and len(on) == len(ON_PAIRS)
        assert all(NAMES[m[s, o]] == p for s, p, o in g.relations)
        assert all(o.attribute == "none" for o in g.objects)
        # Partner edges: at most k per subject, and exactly k unless the subject had run out.
        partner = [(s, o) for s, p, o in g.relations if p != "on"]
        used = {frozenset(pr) for pr in pairs}
        for i in range(n):
            mine = sum(1 for s, _ in partner if s == i)
            free = sum(1 for j in range(n) if j != i and frozenset((i, j)) not in used)
            assert mine <= k and (mine == k or free == 0)
        assert len(partner) >= min(k, n - 1) if k else not partner


def test_sample_training_graph_with_many_partners_covers_every_pair():
    layout = bedroom()
    g = sample_training_graph(layout, np.random.default_rng(0), partners_per_object=50)
    full = full_scene_graph(layout)
    assert {frozenset((s, o)) for s, _, o in g.relations} == \
        {frozenset((s, o)) for s, _, o in full.relations}
    assert relation_satisfied(layout, g).all()


def test_sample_training_graph_edge_cases():
    one = Layout((3.0, 3.0, 2.5), (LayoutObject("sofa", (0, 0, 0, 2, 1, 0.8)),))
    assert sample_training_graph(one, np.random.default_rng(0)).relations == ()
    with pytest.raises(InputError, match="partners_per_object"):
        sample_training_graph(one, np.random.default_rng(0), partners_per_object=-1)
    cut = compute_attribute_cutoffs(wardrobe_layouts())
    g = sample_training_graph(bedroom(), np.random.default_rng(0), cutoffs=cut)
    assert all(o.attribute in vocab.ATTRIBUTES for o in g.objects)
    assert {o.attribute for o in g.objects if o.cls != "wardrobe"} <= {"none"}


# -------------------------------------------------------------------------------- command
def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture
def layout_file(tmp_path):
    path = tmp_path / "room.json"
    path.write_text(json.dumps(bedroom().to_json()))
    return path


def test_cli_prints_the_full_graph(layout_file):
    code, out, _ = run_cli(["relations", str(layout_file)])
    assert code == 0
    assert SceneGraph.from_json(json.loads(out)) == full_scene_graph(bedroom())


def test_cli_sample_is_seeded_and_takes_cutoffs(layout_file, tmp_path):
    args = ["relations", str(layout_file), "--sample", "--no-attributes", "--partners", "2"]
    _, a, _ = run_cli(args + ["--seed", "5"])
    _, b, _ = run_cli(args + ["--seed", "5"])
    assert a == b
    g = SceneGraph.from_json(json.loads(a))
    assert g == sample_training_graph(bedroom(), np.random.default_rng(5), partners_per_object=2)
    cut_path = tmp_path / "stats.json"
    cut = compute_attribute_cutoffs([bedroom()])
    cut_path.write_text(json.dumps({"attribute_cutoffs": cut.to_json()}))
    code, out, _ = run_cli(["relations", str(layout_file), "--sample", "--cutoffs", str(cut_path)])
    assert code == 0
    want = sample_training_graph(bedroom(), np.random.default_rng(0), cutoffs=cut)
    assert SceneGraph.from_json(json.loads(out)) == want



def test_cli_uses_dataset_cutoffs_and_survives_their_failure(layout_file, monkeypatch):
    import types

    cut = compute_attribute_cutoffs([bedroom()])
    fake = types.ModuleType("pipeline.data.dataset")
    fake.attribute_cutoffs = lambda: cut
    monkeypatch.setitem(sys.modules, "pipeline.data.dataset", fake)
    code, out, err = run_cli(["relations", str(layout_file), "--sample", "--seed", "4"])
    assert code == 0 and err == ""
    want = sample_training_graph(bedroom(), np.random.default_rng(4), cutoffs=cut)
    assert SceneGraph.from_json(json.loads(out)) == want

    def broken():
        raise OSError("cache unreadable")

    fake.attribute_cutoffs = broken
    code, out, err = run_cli(["relations", str(layout_file), "--sample"])
    assert code == 0 and "failed (OSError: cache unreadable)" in err
    assert all(o["attribute"] == "none" for o in json.loads(out)["objects"])


def test_cli_errors_print_one_line_and_no_output(tmp_path, layout_file):
    bad = tmp_path / "bad.json"
    bad.write_text('{"room": {"size": [4, 4, 3]}, "objects": [')
    code, out, err = run_cli(["relations", str(bad)])
    assert code == 2 and out == "" and err.startswith("error:") and "not valid JSON" in err
    code, out, err = run_cli(["relations", str(layout_file), "--touch-margin", "-1"])
    assert code == 2 and out == "" and "touch_margin_m" in err
    code, out, err = run_cli(["relations", str(layout_file), "--sample", "--partners", "-2",
                              "--no-attributes"])
    assert code == 2 and out == "" and "--partners" in err
