"""Relation repair (pipeline/post/repair.py), pinned exactly: the documented defaults, the error
messages, the walls (near and far) and a group wider than the room, the on-axis tie-break, the
touching and apart steps on hand-computed offsets, the collision push (its axis, direction,
margin and height test), which pairs may overlap, the "never worse" fallbacks, Gauss-Seidel
chains over several sweeps, and post_process_batch's options.

All boxes are axis aligned (angle bin 0) and most coordinates are chosen so the arithmetic is
short enough to follow in the comments.
"""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.data.layout import Layout, footprint_bounds
from pipeline.data.relations import RelationSettings, relation_satisfied
from pipeline.eval.metrics import collisions
from pipeline.errors import InputError
from pipeline.graph.scene_graph import GraphObject, SceneGraph
from pipeline.post.repair import (RepairSettings, post_process_batch, post_process_boxes,
                                  repair_relations, repair_relations_batch)

ROOM = (4.0, 4.0, 2.6)
BIG_ROOM = (6.0, 6.0, 2.6)


def _graph(classes, relations=()):
    return SceneGraph(tuple(GraphObject(c) for c in classes), tuple(relations))


def _box(cx, cy, hx, hy, z0=0.0, z1=0.5):
    """[min xyz, max xyz] of a footprint centred at (cx, cy) with half extents (hx, hy)."""
    return [cx - hx, cy - hy, z0, cx + hx, cy + hy, z1]


def _holds(boxes, graph, room=ROOM):
    layout = Layout.from_arrays(room, [o.cls for o in graph.objects], boxes,
                                np.zeros(len(boxes), int))
    return relation_satisfied(layout, graph)


def _centres(boxes):
    return (boxes[:, :2] + boxes[:, 3:5]) / 2


def _bins(n):
    return np.zeros(n, int)


def _mirrored(boxes, flip=True):
    """``boxes`` (or box deltas) mirrored across the diagonal x = y when ``flip``: 'left of'
    becomes 'in front of', 'right touching' 'behind touching', x walls y walls."""
    return boxes[:, [1, 0, 2, 4, 3, 5]] if flip else boxes


# ============================================================================ settings, errors
def test_repair_settings_defaults_are_the_documented_ones():
    """The defaults the evaluation numbers (docs/evaluation.md, 'repaired') were measured with:
    24 sweeps (12 until the thirteenth round), 2 cm into the sector, 1 cm beyond the touch
    margin, collisions resolved to 1 cm apart in up to 30 passes per sweep, judged by the
    default relation rules."""
    s = RepairSettings()
    assert (s.max_sweeps, s.sector_margin_m, s.gap_margin_m, s.resolve_collisions,
            s.collision_margin_m, s.collision_passes) == (24, 0.02, 0.01, True, 0.01, 30)
    assert s.relations == RelationSettings()


def test_boxes_of_the_wrong_shape_for_the_graph_are_refused_with_one_line():
    graph = _graph(["double_bed", "nightstand"], [(1, "left of", 0)])
    boxes = np.zeros((3, 6))
    with pytest.raises(ValueError) as exc:
        repair_relations(boxes, _bins(3), graph, ROOM)
    assert str(exc.value) == ("boxes must be (2, 6) and angle_bins (2,) for this graph of 2 "
                              "objects, got (3, 6) and (3,)")
    # The right boxes, one bin too many: the same line, not a numpy broadcasting error.
    with pytest.raises(ValueError) as exc:
        repair_relations(np.zeros((2, 6)), _bins(3), graph, ROOM)
    assert str(exc.value) == ("boxes must be (2, 6) and angle_bins (2,) for this graph of 2 "
                              "objects, got (2, 6) and (3,)")


def test_post_process_batch_refuses_boxes_or_bins_that_do_not_match_the_graphs():
    graphs = [_graph(["double_bed", "nightstand"]), _graph(["desk"])]  # 3 objects in all
    rooms = [ROOM, ROOM]
    with pytest.raises(ValueError) as exc:
        post_process_batch(np.zeros((2, 6)), _bins(3), graphs, rooms)
    assert str(exc.value) == ("boxes must be (3, 6) and angle_bins (3,) for these graphs, "
                              "got (2, 6) and (3,)")
    # The right boxes but one bin short: refused as well (either mismatch is enough).
    with pytest.raises(ValueError) as exc:
        post_process_batch(np.zeros((3, 6)), _bins(2), graphs, rooms)
    assert str(exc.value) == ("boxes must be (3, 6) and angle_bins (3,) for these graphs, "
                              "got (3, 6) and (2,)")


def test_repair_batch_refuses_lists_of_different_lengths():
    graph = _graph(["nightstand"])
    box = np.array([_box(1.0, 1.0, 0.25, 0.2)])
    with pytest.raises(ValueError):
        repair_relations_batch([box, box], [_bins(1), _bins(1)], [graph], [ROOM, ROOM])


def test_post_process_batch_of_no_graphs_is_an_empty_float_array():
    out = post_process_batch(np.zeros((0, 6), int), _bins(0), [], [])
    assert out.shape == (0, 6) and out.dtype == np.float64
    assert repair_relations_batch([], [], [], []) == []


# ====================================================================== post_process options
def _stand_lamp_bed():
    """A stand 4 cm left of the bed (the graph wants it touching) with a lamp on it, floating
    0.2 m above the stand's top."""
    graph = _graph(["double_bed", "nightstand", "table_lamp"],
                   [(1, "right touching", 0), (2, "on", 1)])
    boxes = np.array([[1.0, 1.0, 0.0, 2.6, 3.0, 0.6],
                      [0.46, 2.5, 0.0, 0.96, 2.9, 0.5],
                      [0.56, 2.6, 0.7, 0.86, 2.8, 1.1]])
    return graph, boxes


@pytest.mark.parametrize("repair, settle", [(True, True), (True, False), (False, True),
                                            (False, False)])
def test_post_process_runs_exactly_the_parts_asked_for(repair, settle):
    graph, boxes = _stand_lamp_bed()
    out = post_process_boxes(boxes, _bins(3), graph, ROOM, repair=repair, settle=settle)
    assert out.dtype == np.float64
    touch, on = _holds(out, graph)
    assert touch == repair  # only the repair closes the 4 cm gap ...
    assert on == settle  # ... and only settling puts the lamp down on the stand
    if settle:
        assert out[2, 2] == pytest.approx(out[1, 5], abs=1e-9)  # lamp bottom = stand top
    else:
        np.testing.assert_array_equal(out[:, [2, 5]], boxes[:, [2, 5]])
    if not repair:
        np.testing.assert_allclose(out[:, [0, 1, 3, 4]], boxes[:, [0, 1, 3, 4]], atol=1e-12)


def test_post_process_repairs_and_settles_by_default():
    """Sampling's post-processing is both parts unless told otherwise (the signatures'
    defaults): the same boxes as asking for both, from either entry point."""
    graph, boxes = _stand_lamp_bed()
    both = post_process_boxes(boxes, _bins(3), graph, ROOM, repair=True, settle=True)
    assert _holds(both, graph).all()
    np.testing.assert_array_equal(post_process_boxes(boxes, _bins(3), graph, ROOM), both)
    np.testing.assert_array_equal(post_process_batch(boxes, _bins(3), [graph], [ROOM]), both)


def test_post_process_without_repair_or_settle_returns_the_boxes_as_floats_unclipped():
    graph = _graph(["nightstand"])
    boxes = np.array([[-1, 0, 0, 0, 1, 1]])  # outside the room: no clip is asked for either
    out = post_process_boxes(boxes, _bins(1), graph, ROOM, repair=False, settle=False)
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, boxes)


@pytest.mark.parametrize("repair, settle", [(True, False), (False, True)])
def test_post_process_clips_into_the_room_before_either_part(repair, settle):
    """One stand 0.3 m through the left wall, one through the right and the back wall: both
    come back inside, translated (not resized)."""
    graph = _graph(["nightstand", "nightstand"])
    boxes = np.array([[-0.3, 1.0, 0.0, 0.2, 1.4, 0.5], [3.8, 3.7, 0.0, 4.3, 4.1, 0.5]])
    out = post_process_boxes(boxes, _bins(2), graph, ROOM, repair=repair, settle=settle)
    np.testing.assert_allclose(out, [[0.0, 1.0, 0.0, 0.5, 1.4, 0.5],
                                     [3.5, 3.6, 0.0, 4.0, 4.0, 0.5]], atol=1e-12)


def test_repair_layout_keeps_a_lamp_settled_above_the_ceiling_in_the_room():
    """A lamp on a 2.4 m wardrobe in a 2.6 m room: settled, its 0.4 m would reach 2.8 m;
    repair_layout returns a valid layout, the lamp moved down against the ceiling."""
    from pipeline.data.layout import LayoutObject
    from pipeline.post.repair import repair_layout

    graph = SceneGraph((GraphObject("wardrobe"), GraphObject("table_lamp")), ((1, "on", 0),))
    layout = Layout(ROOM, (LayoutObject("wardrobe", (0.0, 3.0, 0.0, 1.2, 3.6, 2.4)),
                           LayoutObject("table_lamp", (0.4, 3.1, 2.0, 0.7, 3.4, 2.4))))
    out = repair_layout(layout, graph)
    np.testing.assert_allclose(out.boxes, [[0.0, 3.0, 0.0, 1.2, 3.6, 2.4],
                                           [0.4, 3.1, 2.2, 0.7, 3.4, 2.6]], atol=1e-9)


# =============================================================================== the walls
@pytest.mark.parametrize("axis", [0, 1])
def test_a_support_group_stops_where_its_overhanging_member_meets_the_far_wall(axis):
    """The mirror image of test_repair's left-wall case, at the right wall (x) and at the back
    wall (y, the same boxes transposed): the stand must go 'right of' ('behind') the bed, its
    lamp overhangs the stand's far edge by 0.2 m. The stand would take 0.3025 m of the 0.33 m
    the rule needs (mobility 1/0.3 against the bed's 1/3.3), the wall lets the group go 0.3 m
    (lamp flush with the wall), and the bed takes the other 0.03 m."""
    predicate = ("right of", "behind")[axis]
    graph = _graph(["double_bed", "nightstand", "table_lamp"], [(1, predicate, 0), (2, "on", 1)])
    boxes = np.array([[1.7, 1.0, 0.0, 3.3, 3.0, 0.6],
                      [3.0, 2.0, 0.0, 3.5, 2.4, 0.5],
                      [3.4, 2.05, 0.5, 3.7, 2.35, 0.9]])
    boxes = _mirrored(boxes, axis == 1)
    out = repair_relations(boxes, _bins(3), graph, ROOM)
    assert _holds(out, graph)[0]
    lo, hi = footprint_bounds(out, _bins(3))
    assert hi[2, axis] == pytest.approx(4.0, abs=1e-9)  # the lamp against the wall, not beyond
    assert hi[1, axis] == pytest.approx(3.8, abs=1e-9)  # the stand 0.2 m short of it
    assert (lo >= -1e-9).all() and (hi <= 4.0 + 1e-9).all()
    assert out[0, axis] == pytest.approx(1.67, abs=1e-9)  # the bed moved 3 cm the other way
    np.testing.assert_allclose(out[2, :2] - out[1, :2], boxes[2, :2] - boxes[1, :2])  # rigid


@pytest.mark.parametrize("axis", [0, 1])
def test_a_group_wider_than_the_room_is_centred_when_it_moves(axis):
    """A 4.4 m wardrobe in a 4 m room (no position fits): the first move of its group puts its
    footprint centre on the room's centre line (2.0 m), whatever the move asked for."""
    predicate = ("in front of", "left of")[axis]
    graph = _graph(["wardrobe", "nightstand"], [(1, predicate, 0)])
    boxes = np.array([[0.0, 3.4, 0.0, 4.4, 4.0, 2.0],   # centre x 2.2 (0.4 m past the wall)
                      [1.0, 3.2, 0.0, 1.5, 3.6, 0.5]])  # overlapping it in front
    boxes = _mirrored(boxes, axis == 1)
    out = repair_relations(boxes, _bins(2), graph, ROOM)
    centre = _centres(out)
    assert centre[0, axis] == pytest.approx(2.0, abs=1e-12)
    np.testing.assert_allclose(out[0, [axis, axis + 3]], [-0.2, 4.2], atol=1e-12)
    assert 0.3 <= centre[0, 1 - axis] <= 3.7  # across, the wardrobe fits and stays inside


# ============================================================================== the fix steps
@pytest.mark.parametrize("predicate, final", [
    ("behind", (0.46, 0.63)), ("in front of", (-0.46, -0.63)),
    ("left of", (-0.63, 0.46)), ("right of", (0.63, -0.46)),
])
def test_a_pair_exactly_on_the_axis_but_on_the_wrong_side_hand_computed(predicate, final):
    """Two 0.6 m stands, the subject 0.9 m on the wrong side, exactly on the axis (w = 0).
    Step 1 (into the sector) takes w = 0 as the + side: need = 0.02 + 0.9 = 0.92, the offset
    changes by 0.46 (a - p) with p = (-a_y, a_x); step 2 then pushes along a until the gap is
    the touch margin plus the gap margin: u = 0.6 + 0.03 = 0.63. So for 'behind' (a = (0, 1),
    p = (-1, 0)) the offset subject - object ends at (0.46, 0.63)."""
    a = {"behind": (0, 1), "in front of": (0, -1), "left of": (-1, 0), "right of": (1, 0)}
    obj = np.array([3.0, 3.0])
    sub = obj - 0.9 * np.array(a[predicate], float)
    boxes = np.array([_box(*sub, 0.3, 0.3), _box(*obj, 0.3, 0.3)])
    graph = _graph(["nightstand", "nightstand"], [(0, predicate, 1)])
    out = repair_relations(boxes, _bins(2), graph, BIG_ROOM)
    assert _holds(out, graph, BIG_ROOM).all()
    c = _centres(out)
    np.testing.assert_allclose(c[0] - c[1], final, atol=1e-9)
    np.testing.assert_allclose(c[0] + c[1], 2 * (sub + obj) / 2, atol=1e-9)  # equal shares


@pytest.mark.parametrize("predicate, flip", [("left of", False), ("in front of", True)])
def test_a_directional_pair_touching_at_a_corner_is_pushed_apart_along_the_axis(predicate, flip):
    """Two 1.0 x 0.2 m cabinets, the subject 0.52 m left and 0.2 m behind: across the axis
    their footprints are 0.2 m apart in centre, inside the 0.2 + 0.02 that still touches, so
    'left of' reads as touching. Step 2 pushes them apart along x by what the rule needs:
    the x offset goes from 0.52 to 1.0 + 0.02 + 0.01 = 1.03 (each cabinet 0.255 m). The same
    boxes mirrored across the diagonal (x <-> y) make the 'in front of' case."""
    graph = _graph(["cabinet", "cabinet"], [(0, predicate, 1)])
    boxes = _mirrored(np.array([_box(2.48, 3.2, 0.5, 0.1), _box(3.0, 3.0, 0.5, 0.1)]), flip)
    assert not _holds(boxes, graph, BIG_ROOM).all()
    out = repair_relations(boxes, _bins(2), graph, BIG_ROOM)
    assert _holds(out, graph, BIG_ROOM).all()
    np.testing.assert_allclose(out - boxes, _mirrored(np.array([[-0.255, 0, 0, -0.255, 0, 0],
                                                                [0.255, 0, 0, 0.255, 0, 0]]),
                                                      flip), atol=1e-9)


@pytest.mark.parametrize("predicate, flip", [("left of", False), ("in front of", True)])
def test_a_directional_pair_clear_across_the_axis_is_not_pushed_along_it(predicate, flip):
    """The same cabinets 0.5 m left and 0.52 m behind: out of the sector ('behind'). Step 1
    needs 0.02 - (0.5 - 0.52) = 0.04, half along the axis and half across: the offset becomes
    (-0.52, 0.50). Their x extents still overlap, but 0.5 m apart across (more than
    0.2 + 0.02) they cannot touch, so step 2 leaves them: each moved just 1 cm on each axis."""
    graph = _graph(["cabinet", "cabinet"], [(0, predicate, 1)])
    boxes = _mirrored(np.array([_box(2.5, 3.52, 0.5, 0.1), _box(3.0, 3.0, 0.5, 0.1)]), flip)
    assert not _holds(boxes, graph, BIG_ROOM).all()
    out = repair_relations(boxes, _bins(2), graph, BIG_ROOM)
    assert _holds(out, graph, BIG_ROOM).all()
    np.testing.assert_allclose(out - boxes, [[-0.01, -0.01, 0, -0.01, -0.01, 0],
                                             [0.01, 0.01, 0, 0.01, 0.01, 0]], atol=1e-9)
    # (the same move mirrored: both components are equal)


@pytest.mark.parametrize("predicate, flip", [("left of", False), ("in front of", True)])
def test_one_sweep_takes_a_pair_into_the_sector_and_then_apart(predicate, flip):
    """Two 1.0 x 0.2 m cabinets, the subject 0.2 m left and 0.24 m behind (out of the sector).
    Step 1: need = 0.02 - (0.2 - 0.24) = 0.06, the offset becomes (-0.23, 0.21); 0.21 m across
    is still within 0.2 + 0.02 (touching), so step 2 of the same fix pushes them along x by
    0.02 + 0.01 - (0.23 - 1.0) = 0.8: the offset ends at (-1.03, 0.21) after a single sweep."""
    graph = _graph(["cabinet", "cabinet"], [(0, predicate, 1)])
    boxes = _mirrored(np.array([_box(2.8, 3.24, 0.5, 0.1), _box(3.0, 3.0, 0.5, 0.1)]), flip)
    out = repair_relations(boxes, _bins(2), graph, BIG_ROOM, RepairSettings(max_sweeps=1))
    assert _holds(out, graph, BIG_ROOM).all()
    c = _centres(out)
    final = np.array([-1.03, 0.21])
    np.testing.assert_allclose(c[0] - c[1], final[::-1] if flip else final, atol=1e-9)


@pytest.mark.parametrize("predicate, flip", [("right touching", False),
                                             ("behind touching", True)])
@pytest.mark.parametrize("start, final", [
    # After step 1 the gap is 1.5 cm (> half the 2 cm touch margin): closed to flush; then
    # step 3 slides the pair 5 mm so they overlap across by the 1 cm gap margin (0.59 < 0.6 -
    # 0.01 would be exact: |w| 0.595 -> 0.59).
    ((-0.56, 0.65), (-0.6, 0.59)),
    # After step 1 the gap is 8 mm (<= half the margin): left as it is, and |w| = 0.588
    # already overlaps by more than the gap margin, so nothing slides.
    ((-0.546, 0.65), (-0.608, 0.588)),
])
def test_touching_pair_closes_a_gap_only_above_half_the_touch_margin(start, final, predicate,
                                                                     flip):
    """Two 0.6 m stands, 'right touching' (the subject left of the object, flush), with the
    subject off the diagonal (|w| > u). Step 1: need = 0.02 - (u - |w|), the offset moves by
    need / 2 along the axis and need / 2 towards it: for (-0.56, 0.65) need = 0.11 and the
    offset becomes (-0.615, 0.595), a gap of 1.5 cm; for (-0.546, 0.65) it is (-0.608, 0.588),
    a gap of 8 mm. All three steps belong to one fix: a single sweep ends there. Mirrored
    across the diagonal (x <-> y): the same for 'behind touching'."""
    graph = _graph(["nightstand", "nightstand"], [(0, predicate, 1)])
    boxes = _mirrored(np.array([_box(3 + start[0], 3 + start[1], 0.3, 0.3),
                                _box(3.0, 3.0, 0.3, 0.3)]), flip)
    assert not _holds(boxes, graph, BIG_ROOM).all()
    out = repair_relations(boxes, _bins(2), graph, BIG_ROOM, RepairSettings(max_sweeps=1))
    assert _holds(out, graph, BIG_ROOM).all()
    c = _centres(out)
    np.testing.assert_allclose(c[0] - c[1], final[::-1] if flip else final, atol=1e-9)


# ================================================================================ collisions
def test_a_collision_is_pushed_apart_along_the_cheaper_axis_to_the_margin():
    """Two equal stands overlapping 0.2 m in x and 0.4 m in y: pushed apart in x only, by
    0.2 + 0.01 (the collision margin), half each (equal mobility)."""
    graph = _graph(["nightstand", "nightstand"])
    boxes = np.array([_box(1.5, 2.0, 0.3, 0.3), _box(1.9, 2.2, 0.3, 0.3)])
    out = repair_relations(boxes, _bins(2), graph, ROOM)
    np.testing.assert_allclose(out - boxes, [[-0.105, 0, 0, -0.105, 0, 0],
                                             [0.105, 0, 0, 0.105, 0, 0]], atol=1e-9)


def test_a_collision_of_unequal_boxes_is_measured_on_each_axis_with_its_own_extents():
    """A 0.6 x 1.0 m cabinet and a 0.6 m stand, centres 0.4 m apart in x and 0.2 m in y:
    overlaps 0.3 + 0.3 - 0.4 = 0.2 in x and 0.5 + 0.3 - 0.2 = 0.6 in y, so 0.21 m apart in x,
    shared by mobility 1/0.7 : 1/0.46 (footprints 0.6 and 0.36 m^2)."""
    graph = _graph(["cabinet", "nightstand"])
    boxes = np.array([_box(1.5, 2.0, 0.3, 0.5), _box(1.9, 2.2, 0.3, 0.3)])
    out = repair_relations(boxes, _bins(2), graph, ROOM)
    first = 0.21 * 0.46 / 1.16
    np.testing.assert_allclose(out - boxes, [[-first, 0, 0, -first, 0, 0],
                                             [0.21 - first, 0, 0, 0.21 - first, 0, 0]],
                               atol=1e-9)


def test_one_collision_pass_visits_every_pair_and_skips_those_an_earlier_push_separated():
    """One sweep of one pass: the stand 0 overlaps the stand 1 by 0.2 m and the stand 2 by
    2 cm (both over the 5 mm that counts); pushing 0 off 1 (0.105 m each) takes it 8.5 cm
    clear of 2, which is then left where it is; the pair 3, 4 further on, 0.1 m into each
    other, is still pushed apart in the same pass (0.055 m each)."""
    graph = _graph(["nightstand"] * 5)
    boxes = np.array([_box(2.0, 2.0, 0.25, 0.25), _box(2.3, 1.8, 0.25, 0.25),
                      _box(2.48, 2.4, 0.25, 0.25),
                      _box(1.0, 3.5, 0.25, 0.25), _box(1.4, 3.5, 0.25, 0.25)])
    out = repair_relations(boxes, _bins(5), graph, ROOM,
                           RepairSettings(max_sweeps=1, collision_passes=1))
    np.testing.assert_allclose((out - boxes)[:, 0], [-0.105, 0.105, 0.0, -0.055, 0.055],
                               atol=1e-9)
    np.testing.assert_array_equal(out[:, [1, 2, 4, 5]], boxes[:, [1, 2, 4, 5]])


def test_a_collision_with_equal_overlaps_is_pushed_along_x():
    """Overlaps of exactly 0.25 m on both axes (binary fractions, no rounding): x is taken
    (the first of equal ones), 0.25 + 0.01 apart, 0.13 m each."""
    graph = _graph(["nightstand", "nightstand"])
    boxes = np.array([_box(1.5, 2.0, 0.25, 0.25), _box(1.75, 2.25, 0.25, 0.25)])
    out = repair_relations(boxes, _bins(2), graph, ROOM)
    np.testing.assert_allclose(out - boxes, [[-0.13, 0, 0, -0.13, 0, 0],
                                             [0.13, 0, 0, 0.13, 0, 0]], atol=1e-12)


@pytest.mark.parametrize("x, sign", [(1.5, 1.0), (2.5, -1.0), (2.0, -1.0)])
def test_a_collision_of_equal_centres_sends_the_first_object_towards_the_room_centre(x, sign):
    """Same centre x (no side to push to): the first object of the pair goes towards the
    room's centre line (x = 2), the second towards the wall; on the centre line itself the
    first goes to -x. The overlap is 0.3 + 0.2 = 0.5 m
    in x (0.7 m in y), the push 0.51 m, shared by mobility 1/0.46 : 1/0.42 (footprints 0.36
    and 0.32 m^2): the first object takes 0.51 * 0.42 / 0.88."""
    graph = _graph(["nightstand", "nightstand"])
    boxes = np.array([_box(x, 2.0, 0.3, 0.3), _box(x, 2.0, 0.2, 0.4)])
    out = repair_relations(boxes, _bins(2), graph, ROOM)
    first = 0.51 * 0.42 / 0.88
    np.testing.assert_allclose((out - boxes)[:, 0], [sign * first, -sign * (0.51 - first)],
                               atol=1e-9)
    np.testing.assert_array_equal(out[:, [1, 2, 4, 5]], boxes[:, [1, 2, 4, 5]])


@pytest.mark.parametrize("bottom, pushed", [(0.596, False), (0.594, True)])
def test_objects_overlapping_in_plan_collide_only_when_their_heights_overlap_over_5_mm(
        bottom, pushed):
    """A stand whose bottom is 4 mm below the bed's top (0.6 m) is not a collision; 6 mm is."""
    graph = _graph(["double_bed", "nightstand"])
    boxes = np.array([_box(2.0, 2.0, 0.8, 1.0, 0.0, 0.6), _box(2.2, 2.2, 0.25, 0.2, bottom, 1.5)])
    out = repair_relations(boxes, _bins(2), graph, ROOM)
    assert (not np.array_equal(out, boxes)) == pushed


@pytest.mark.parametrize("predicate, subject", [("inside", 1), ("surrounding", 0)])
def test_pairs_related_by_inside_or_surrounding_may_interpenetrate(predicate, subject):
    """A chair tucked under a desk (their heights overlap): left alone when the graph says the
    chair is inside the desk (or the desk surrounds it), pushed out when it says nothing."""
    boxes = np.array([[1.0, 1.0, 0.0, 2.2, 1.8, 0.75], [1.3, 1.1, 0.0, 1.8, 1.6, 0.9]])
    related = _graph(["desk", "chair"], [(subject, predicate, 1 - subject)])
    assert _holds(boxes, related).all()
    np.testing.assert_array_equal(repair_relations(boxes, _bins(2), related, ROOM), boxes)
    unrelated = _graph(["desk", "chair"])
    assert not np.array_equal(repair_relations(boxes, _bins(2), unrelated, ROOM), boxes)
    # With two colliding stands elsewhere: those are pushed apart, the desk and chair kept.
    more = np.concatenate([boxes, [_box(3.0, 3.0, 0.25, 0.2), _box(3.2, 3.0, 0.25, 0.2)]])
    graph = _graph(["desk", "chair", "nightstand", "nightstand"],
                   [(subject, predicate, 1 - subject)])
    out = repair_relations(more, _bins(4), graph, ROOM)
    np.testing.assert_array_equal(out[:2], boxes)
    assert len(collisions(out[2:], _bins(2)).pairs) == 0


def test_pushes_ripple_through_a_chain_until_nothing_collides():
    """A stand between a wardrobe at the left wall and a bed, overlapping both: pushing it off
    one drives it into the other, so it takes many passes; the wall keeps the wardrobe where
    it is, and in the end no pair collides (the bed made room)."""
    graph = _graph(["wardrobe", "nightstand", "double_bed"])
    boxes = np.array([[0.0, 3.0, 0.0, 0.6, 4.0, 2.0],
                      [0.5, 3.3, 0.0, 1.0, 3.7, 0.5],
                      [0.9, 2.0, 0.0, 2.5, 4.0, 0.6]])
    assert len(collisions(boxes, _bins(3)).pairs) == 2
    out = repair_relations(boxes, _bins(3), graph, ROOM)
    assert len(collisions(out, _bins(3)).pairs) == 0
    np.testing.assert_array_equal(out[0], boxes[0])
    assert out[2, 0] > boxes[2, 0]
    lo, hi = footprint_bounds(out, _bins(3))
    assert lo[2, 0] - hi[1, 0] == pytest.approx(0.01, abs=1e-9)  # bed and stand: the margin


def test_a_collision_made_by_a_later_sweep_is_still_pushed_apart():
    """Sweep 1 moves the stand left of the desk (nothing collides after it), which takes the
    second stand out of 'behind' the first; sweep 2's fix of that moves the second stand into
    a cabinet 3 cm to its left, which the graph does not relate: that collision is resolved
    too, and both relations hold."""
    graph = _graph(["desk", "nightstand", "nightstand", "cabinet"],
                   [(1, "left of", 0), (2, "behind", 1)])
    boxes = np.array([_box(3.8, 3.0, 0.8, 0.4, 0.0, 0.75), _box(3.05, 3.0, 0.25, 0.2),
                      _box(3.65, 3.65, 0.15, 0.15), _box(3.35, 3.65, 0.12, 0.2)])
    assert collisions(boxes, _bins(4)).pairs.tolist() == [[0, 1]]  # the pair to repair
    out = repair_relations(boxes, _bins(4), graph, BIG_ROOM)
    assert _holds(out, graph, BIG_ROOM).all()
    assert len(collisions(out, _bins(4)).pairs) == 0


# ========================================================================= never worse, sweeps
def _stand_breaks_two():
    """The stand must go left of the desk; two small stands stand behind and in front of it,
    each 0.05 m inside its sector (offsets (0.6, +-0.65)). Fixing the first relation moves
    the stand 0.27 m left and takes both others out of their sectors."""
    graph = _graph(["desk", "nightstand", "nightstand", "nightstand"],
                   [(1, "left of", 0), (2, "behind", 1), (3, "in front of", 1)])
    boxes = np.array([_box(3.8, 3.0, 0.8, 0.4, 0.0, 0.75), _box(3.05, 3.0, 0.25, 0.2),
                      _box(3.65, 3.65, 0.15, 0.15), _box(3.65, 2.35, 0.15, 0.15)])
    return graph, boxes


@pytest.mark.parametrize("collide", [False, True])
def test_a_repair_that_ends_worse_returns_the_input_unchanged(collide):
    """With one sweep the fix of the first relation is all there is: 1 relation holds instead
    of 2, so the input comes back (with collision resolution on, through the relations-only
    fallback, which ends the same way)."""
    graph, boxes = _stand_breaks_two()
    assert _holds(boxes, graph, BIG_ROOM).tolist() == [False, True, True]
    out = repair_relations(boxes, _bins(4), graph, BIG_ROOM,
                           RepairSettings(max_sweeps=1, resolve_collisions=collide))
    np.testing.assert_array_equal(out, boxes)


def test_a_repair_that_ends_no_worse_is_kept():
    """Two sweeps: the second restores the two relations the first broke and breaks the
    first again: 2 of 3 hold, as in the input, so the moved boxes are kept."""
    graph, boxes = _stand_breaks_two()
    out = repair_relations(boxes, _bins(4), graph, BIG_ROOM,
                           RepairSettings(max_sweeps=2, resolve_collisions=False))
    assert _holds(out, graph, BIG_ROOM).tolist() == [False, True, True]
    assert not np.array_equal(out, boxes)


def test_later_sweeps_repair_what_earlier_fixes_broke():
    graph, boxes = _stand_breaks_two()
    out = repair_relations(boxes, _bins(4), graph, BIG_ROOM)
    assert _holds(out, graph, BIG_ROOM).all()
    assert len(collisions(out, _bins(4)).pairs) == 0


def test_a_collision_push_that_breaks_a_relation_falls_back_to_the_relations_alone():
    """A stand flush left of the bed ('right touching' holds), near the sector's diagonal;
    an unrelated wardrobe overlaps it 0.1 m from behind. With one sweep, pushing the stand
    forward out of the wardrobe takes it across the diagonal and there is no sweep left to
    mend it: the relation that held would break, so the result is the relations-only repair,
    which has nothing to do: the input. With the default 12 sweeps both come right."""
    graph = _graph(["double_bed", "nightstand", "wardrobe"], [(1, "right touching", 0)])
    boxes = np.array([[1.5, 2.0, 0.0, 3.1, 4.0, 0.6],
                      [1.0, 1.8, 0.0, 1.5, 2.2, 0.5],
                      [0.9, 2.1, 0.0, 1.5, 3.1, 2.0]])
    assert _holds(boxes, graph).all()
    assert collisions(boxes, _bins(3)).pairs.tolist() == [[1, 2]]
    once = repair_relations(boxes, _bins(3), graph, ROOM, RepairSettings(max_sweeps=1))
    np.testing.assert_array_equal(once, boxes)
    out = repair_relations(boxes, _bins(3), graph, ROOM)
    assert _holds(out, graph).all()
    assert len(collisions(out, _bins(3)).pairs) == 0


def test_a_result_that_breaks_a_held_relation_falls_back_even_at_an_equal_count():
    """One sweep: the stand goes left of the desk, which breaks 'behind' (1 of 2 hold, as
    before, but not the same one), and two unrelated stands elsewhere collide. Breaking a
    relation that held is reason enough to fall back. The relations-only repair breaks it as
    well (the old fallback returned it all the same), so no candidate keeps every relation
    that held but the input."""
    graph = _graph(["desk", "nightstand", "nightstand", "nightstand", "nightstand"],
                   [(1, "left of", 0), (2, "behind", 1)])
    boxes = np.array([_box(3.8, 3.0, 0.8, 0.4, 0.0, 0.75), _box(3.05, 3.0, 0.25, 0.2),
                      _box(3.65, 3.65, 0.15, 0.15),
                      _box(1.0, 1.0, 0.25, 0.2), _box(1.2, 1.0, 0.25, 0.2)])
    assert _holds(boxes, graph, BIG_ROOM).tolist() == [False, True]
    out = repair_relations(boxes, _bins(5), graph, BIG_ROOM, RepairSettings(max_sweeps=1))
    alone = repair_relations(boxes, _bins(5), graph, BIG_ROOM,
                             RepairSettings(max_sweeps=1, resolve_collisions=False))
    assert _holds(alone, graph, BIG_ROOM).tolist() == [True, False]
    # Pushing the stand out of the desk (the collisions-only candidate) breaks 'behind' too,
    # and so does every candidate that moves it: the input comes back, 'behind' held.
    np.testing.assert_array_equal(out, boxes)


def test_a_batch_checks_every_layout_after_one_with_nothing_to_repair():
    """A batch whose first layout has nothing to repair (a chair inside a desk, collisions off)
    and whose second ends worse after its one sweep: the second still comes back as its
    input, as its own call returns it."""
    settings = RepairSettings(max_sweeps=1, resolve_collisions=False)
    desk = _graph(["desk", "chair"], [(1, "inside", 0)])
    desk_boxes = np.array([[1.0, 1.0, 0.0, 2.2, 1.8, 0.75], [1.3, 1.1, 0.0, 1.8, 1.6, 0.9]])
    graph, boxes = _stand_breaks_two()
    out = repair_relations_batch([desk_boxes, boxes], [_bins(2), _bins(4)], [desk, graph],
                                 [ROOM, BIG_ROOM], settings)
    np.testing.assert_array_equal(out[0], desk_boxes)
    np.testing.assert_array_equal(out[1], boxes)


def test_a_relation_within_one_support_group_is_skipped_and_the_others_still_repaired():
    """The graph puts the lamp on the stand and also left of it: 'on' wins (one rigid group,
    settle arranges it), so that relation stays unmet and nothing moves the pair; the second
    stand, 4 cm short of touching the bed, is still closed flush (the stand takes 11/12 of
    the gap: mobility 1/0.3 against the bed's 1/3.3)."""
    graph = _graph(["nightstand", "table_lamp", "double_bed", "nightstand"],
                   [(1, "on", 0), (1, "left of", 0), (3, "right touching", 2)])
    boxes = np.array([[0.2, 0.2, 0.0, 0.7, 0.7, 0.55],
                      [0.3, 0.3, 0.55, 0.6, 0.6, 1.0],
                      [1.5, 1.0, 0.0, 3.1, 3.0, 0.6],
                      [0.96, 2.5, 0.0, 1.46, 2.9, 0.5]])
    assert _holds(boxes, graph).tolist() == [True, False, False]
    out = repair_relations(boxes, _bins(4), graph, ROOM)
    assert _holds(out, graph).tolist() == [True, False, True]
    np.testing.assert_array_equal(out[:2], boxes[:2])
    np.testing.assert_allclose((out - boxes)[2:, 0], [-0.04 / 12, 0.04 * 11 / 12], atol=1e-9)


def test_whole_metre_integer_boxes_are_repaired_as_floats():
    """Boxes given as integers (whole metres, e.g. read from a hand-written file) are repaired
    like their float values: two 1 m cubes in the same place overlap 1 m on both axes, so they
    are pushed 1.01 m apart in x, 0.505 m each (the first towards the room's centre line), and
    the result is float64."""
    graph = _graph(["cabinet", "cabinet"])
    boxes = np.array([[1, 1, 0, 2, 2, 1], [1, 1, 0, 2, 2, 1]])
    out = repair_relations(boxes, _bins(2), graph, ROOM)
    assert out.dtype == np.float64
    np.testing.assert_allclose(out[:, [0, 3]] - boxes[:, [0, 3]], [[0.505, 0.505],
                                                                  [-0.505, -0.505]],
                               atol=1e-9)


def test_no_sweeps_return_the_input():
    graph, boxes = _stand_breaks_two()
    out = repair_relations(boxes, _bins(4), graph, BIG_ROOM, RepairSettings(max_sweeps=0))
    np.testing.assert_array_equal(out, boxes)


# ================================================================================ the plan
def test_the_per_graph_plan_is_computed_once_and_shared_read_only():
    """Sampling repairs many layouts of one graph: the graph's plan is computed once (cached on
    the graph) and its arrays are read-only, so no layout's repair can change another's."""
    from pipeline.post.repair import _graph_plan

    graph, _ = _stand_breaks_two()
    plan = _graph_plan(graph)
    assert _graph_plan(SceneGraph(graph.objects, graph.relations)) is plan  # equal graph
    for a in (plan.subjects, plan.objects, plan.wanted, plan.repairable, plan.root, plan.near):
        assert not a.flags.writeable


@pytest.mark.parametrize("changes, message", [
    ({"max_sweeps": -1}, "repair settings: max_sweeps must be an integer >= 0, got -1"),
    ({"max_sweeps": 1.5}, "repair settings: max_sweeps must be an integer >= 0, got 1.5"),
    ({"collision_passes": True},
     "repair settings: collision_passes must be an integer >= 0, got True"),
    ({"sector_margin_m": -0.01},
     "repair settings: sector_margin_m must be a finite number >= 0 (metres), got -0.01"),
    ({"gap_margin_m": float("nan")},
     "repair settings: gap_margin_m must be a finite number >= 0 (metres), got nan"),
    ({"collision_margin_m": "0.01"},
     "repair settings: collision_margin_m must be a finite number >= 0 (metres), got '0.01'"),
    ({"collision_margin_m": False},
     "repair settings: collision_margin_m must be a finite number >= 0 (metres), got False"),
    ({"relations": None}, "repair settings: relations must be a RelationSettings, got NoneType"),
    ({"resolve_collisions": 1},
     "repair settings: resolve_collisions must be True or False, got 1"),
])
def test_repair_settings_refuse_what_would_silently_do_nothing_or_fail_deep(changes, message):
    """max_sweeps=-1 would repair nothing without a word, 1.5 would fail inside range()."""
    with pytest.raises(InputError) as exc:
        RepairSettings(**changes)
    assert str(exc.value) == message


def test_repair_settings_accept_zero_everywhere():
    s = RepairSettings(max_sweeps=0, collision_passes=0, sector_margin_m=0, gap_margin_m=0.0,
                       collision_margin_m=0, resolve_collisions=False)
    assert (s.max_sweeps, s.collision_passes, s.sector_margin_m) == (0, 0, 0)


def test_push_passes_that_cycle_end_where_running_every_pass_ends(monkeypatch):
    """Three wardrobes 4.8 m in a row in a 4 m room (too deep to pass each other in y): the
    pushes cannot clear them, and the centres cycle. The repair takes the end of the cycle
    instead of running it; the centres and the count of pushing passes are those of running
    all 30 passes one by one."""
    import pipeline.post.repair as repair

    graph = _graph(["wardrobe"] * 3)
    boxes = np.array([_box(1.4, 2.0, 0.8, 1.5), _box(2.0, 2.0, 0.8, 1.5),
                      _box(2.6, 2.0, 0.8, 1.5)])
    jumps = []
    jump_to = repair._Groups.jump_to
    monkeypatch.setattr(repair._Groups, "jump_to",
                        lambda self, c: (jumps.append(len(c)), jump_to(self, c))[1])
    for passes in (3, 4, 7, 30):
        fast = repair._Job(boxes, _bins(3), graph, ROOM, RepairSettings())
        slow = repair._Job(boxes, _bins(3), graph, ROOM, RepairSettings())
        pushed = fast._push_passes(passes)
        ran = 0
        while ran < passes and slow.push_apart():
            ran += 1
        assert pushed == ran == passes
        assert fast.groups.c == slow.groups.c  # the same floats
    assert jumps  # the cycle was found and skipped
