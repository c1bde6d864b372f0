import numpy as np
import pytest

from pipeline.data.layout import Layout, footprint_bounds
from pipeline.data.relations import relation_satisfied
from pipeline.post.repair import RepairSettings, repair_relations
from pipeline.graph.scene_graph import GraphObject, SceneGraph

ROOM = (4.0, 4.0, 2.6)


def _graph(classes, relations):
    return SceneGraph(tuple(GraphObject(c) for c in classes), tuple(relations))


def _holds(boxes, bins, graph):
    layout = Layout.from_arrays(ROOM, [o.cls for o in graph.objects], boxes, bins)
    return relation_satisfied(layout, graph)


def test_centre_across_the_diagonal_is_moved_into_the_sector():
    # Chair 0.6 m right of and 0.65 m in front of the desk: "in front of", not "right of".
    graph = _graph(["desk", "chair"], [(1, "right of", 0)])
    boxes = np.array([[1.0, 2.0, 0.0, 1.6, 2.6, 0.75],
                      [1.7, 1.4, 0.0, 2.1, 1.9, 0.9]])
    bins = np.zeros(2, int)
    assert not _holds(boxes, bins, graph).all()
    original = boxes.copy()
    out = repair_relations(boxes, bins, graph, ROOM)
    np.testing.assert_array_equal(boxes, original)  # caller's data untouched
    assert _holds(out, bins, graph).all()
    np.testing.assert_allclose(out[:, 3:] - out[:, :3], boxes[:, 3:] - boxes[:, :3])  # sizes kept
    np.testing.assert_allclose(out[:, [2, 5]], boxes[:, [2, 5]])  # heights kept
    # The smallest fix: each object moves a few centimetres, not metres.
    assert np.abs(out - boxes).max() < 0.06


def test_touching_pair_a_few_centimetres_apart_is_closed_and_the_bed_moves_less():
    # Night stand 4 cm left of the bed: the graph wants its right side touching the bed.
    graph = _graph(["double_bed", "nightstand"], [(1, "right touching", 0)])
    boxes = np.array([[1.0, 1.0, 0.0, 2.6, 3.0, 0.6],
                      [0.46, 2.5, 0.0, 0.96, 2.9, 0.5]])
    bins = np.zeros(2, int)
    assert not _holds(boxes, bins, graph).all()
    out = repair_relations(boxes, bins, graph, ROOM)
    assert _holds(out, bins, graph).all()
    moved = np.abs(out[:, 0] - boxes[:, 0])
    assert moved[0] < moved[1]  # the big bed is less mobile
    lo, hi = footprint_bounds(out, bins)
    assert lo[0, 0] - hi[1, 0] == pytest.approx(0.0, abs=0.011)  # flush (within the margin)


def test_directional_pair_that_touches_is_pushed_apart():
    graph = _graph(["wardrobe", "cabinet"], [(1, "left of", 0)])
    boxes = np.array([[2.0, 3.0, 0.0, 3.0, 3.6, 2.0],
                      [1.2, 3.1, 0.0, 2.005, 3.5, 0.8]])  # overlapping by 5 mm
    bins = np.zeros(2, int)
    assert not _holds(boxes, bins, graph).all()
    out = repair_relations(boxes, bins, graph, ROOM)
    assert _holds(out, bins, graph).all()


def test_objects_on_a_support_move_with_it_and_groups_stay_in_the_room():
    # A lamp on a stand; the stand must be left of the bed but sits inside the left wall's
    # reach: the group moves as one and never leaves the room.
    graph = _graph(["double_bed", "nightstand", "table_lamp"],
                   [(1, "right touching", 0), (2, "on", 1)])
    boxes = np.array([[0.6, 1.0, 0.0, 2.2, 3.0, 0.6],
                      [0.0, 2.4, 0.0, 0.5, 2.9, 0.5],
                      [0.1, 2.5, 0.5, 0.4, 2.8, 0.9]])
    bins = np.zeros(3, int)
    out = repair_relations(boxes, bins, graph, ROOM)
    assert _holds(out, bins, graph).all()
    np.testing.assert_allclose(out[2, :2] - out[1, :2], boxes[2, :2] - boxes[1, :2])  # rigid
    lo, hi = footprint_bounds(out, bins)
    assert (lo >= -1e-9).all() and (hi <= np.array(ROOM[:2]) + 1e-9).all()


def test_satisfied_layout_and_unrepairable_predicates_are_left_alone():
    graph = _graph(["double_bed", "nightstand", "rug"],
                   [(1, "left of", 0), (2, "inside", 0)])
    boxes = np.array([[1.0, 1.0, 0.0, 2.6, 3.0, 0.6],
                      [0.3, 2.5, 0.0, 0.8, 2.9, 0.5],
                      [3.0, 0.2, 0.0, 3.9, 0.9, 0.01]])  # rug not inside the bed: not repaired
    out = repair_relations(boxes, np.zeros(3, int), graph, ROOM)
    np.testing.assert_array_equal(out, boxes)


def test_never_worse_than_the_input_on_sampled_rooms():
    from pipeline.data.procedural import generate_room
    from pipeline.data.relations import sample_training_graph

    rng = np.random.default_rng(3)
    for k in range(20):
        layout = generate_room(np.random.default_rng(k))
        graph = sample_training_graph(layout, np.random.default_rng(k))
        noisy = layout.boxes.copy()
        shift = rng.normal(0, 0.08, size=(layout.num_objects, 2))
        noisy[:, 0:2] += shift
        noisy[:, 3:5] += shift
        before = relation_satisfied(Layout.from_arrays(layout.room_size, layout.classes, noisy,
                                                       layout.angle_bins, clip_to_room=True), graph)
        out = repair_relations(noisy, layout.angle_bins, graph, layout.room_size,
                               RepairSettings(max_sweeps=8))
        after = relation_satisfied(Layout.from_arrays(layout.room_size, layout.classes, out,
                                                      layout.angle_bins, clip_to_room=True), graph)
        assert after.sum() >= before.sum() - 1  # the final clip may cost one at most


def test_collisions_of_unrelated_pairs_are_resolved_without_breaking_relations():
    # A night stand 20 cm inside a wardrobe the graph does not relate it to; the bed and the
    # stand touch (that relation holds and must keep holding).
    graph = _graph(["double_bed", "nightstand", "wardrobe"], [(1, "right touching", 0)])
    boxes = np.array([[1.5, 2.0, 0.0, 3.1, 4.0, 0.9],     # bed against the back wall
                      [1.0, 3.5, 0.0, 1.5, 4.0, 0.55],    # stand flush left of the bed
                      [0.0, 3.2, 0.0, 1.2, 3.8, 2.0]])    # wardrobe overlapping the stand
    bins = np.zeros(3, int)
    assert _holds(boxes, bins, graph).all()
    from pipeline.eval.metrics import collisions

    assert len(collisions(boxes, bins).pairs) == 1
    out = repair_relations(boxes, bins, graph, ROOM)
    assert _holds(out, bins, graph).all()
    assert len(collisions(out, bins).pairs) == 0
    lo, hi = footprint_bounds(out, bins)
    assert (lo >= -1e-9).all() and (hi <= np.array(ROOM[:2]) + 1e-9).all()  # still in the room
    np.testing.assert_allclose(out[:, 3:] - out[:, :3], boxes[:, 3:] - boxes[:, :3])  # sizes kept


def test_stacked_and_rug_pairs_may_overlap():
    graph = _graph(["nightstand", "table_lamp", "rug", "double_bed"],
                   [(1, "on", 0), (3, "left touching", 2)])
    boxes = np.array([[0.2, 0.2, 0.0, 0.7, 0.7, 0.55],
                      [0.3, 0.3, 0.55, 0.6, 0.6, 1.0],
                      [1.0, 1.0, 0.0, 3.0, 2.5, 0.02],
                      [2.2, 1.2, 0.0, 3.8, 3.2, 0.9]])
    bins = np.zeros(4, int)
    assert _holds(boxes, bins, graph).all()
    out = repair_relations(boxes, bins, graph, ROOM)
    np.testing.assert_allclose(out, boxes)  # nothing to do: the overlaps are allowed


def test_collision_resolution_can_be_turned_off():
    graph = _graph(["nightstand", "wardrobe"], [])
    boxes = np.array([[1.0, 3.5, 0.0, 1.5, 4.0, 0.55], [0.0, 3.2, 0.0, 1.2, 3.8, 2.0]])
    bins = np.zeros(2, int)
    off = repair_relations(boxes, bins, graph, ROOM, RepairSettings(resolve_collisions=False))
    np.testing.assert_allclose(off, boxes)
    on = repair_relations(boxes, bins, graph, ROOM)
    from pipeline.eval.metrics import collisions

    assert len(collisions(on, bins).pairs) == 0


def _noisy_rooms(n, sigma=0.15):
    """n procedural rooms with training graphs, boxes jittered in plan by ``sigma`` metres."""
    from pipeline.data.procedural import generate_room
    from pipeline.data.relations import sample_training_graph

    rng = np.random.default_rng(8)
    out = []
    for k in range(n):
        layout = generate_room(np.random.default_rng(100 + k))
        graph = sample_training_graph(layout, np.random.default_rng(k))
        noisy = layout.boxes.copy()
        shift = rng.normal(0, sigma, size=(layout.num_objects, 2))
        noisy[:, 0:2] += shift
        noisy[:, 3:5] += shift
        out.append((noisy, layout.angle_bins, graph, layout.room_size))
    return out


def test_batched_repair_equals_one_repair_per_layout():
    """Judging all layouts of a batch together (sampling's path) changes no number: each
    layout comes back exactly as its own call returns it, fallbacks included."""
    from pipeline.post.repair import repair_relations_batch

    rooms = _noisy_rooms(24)
    batch = repair_relations_batch(*zip(*rooms))
    changed = 0
    for (boxes, bins, graph, room), got in zip(rooms, batch):
        want = repair_relations(boxes, bins, graph, room)
        np.testing.assert_array_equal(got, want)
        changed += not np.array_equal(got, boxes)
    assert changed >= 12  # the jitter gives the repair work in most rooms


def test_batched_post_process_equals_one_call_per_layout():
    from pipeline.post.repair import post_process_batch, post_process_boxes

    rooms = _noisy_rooms(12)
    for repair, settle in ((True, True), (True, False), (False, True)):
        boxes = np.concatenate([r[0] for r in rooms])
        bins = np.concatenate([r[1] for r in rooms])
        got = post_process_batch(boxes, bins, [r[2] for r in rooms], [r[3] for r in rooms],
                                 repair=repair, settle=settle)
        want = np.concatenate([post_process_boxes(b, a, g, room, repair=repair, settle=settle)
                               for b, a, g, room in rooms])
        np.testing.assert_array_equal(got, want)
    with pytest.raises(ValueError, match="boxes must be"):
        post_process_batch(boxes[:-1], bins[:-1], [r[2] for r in rooms], [r[3] for r in rooms])


SECTOR_CASES = [  # predicate, the subject-minus-object direction it asks for, touching
    ("left of", (-1, 0), False), ("right of", (1, 0), False),
    ("behind", (0, 1), False), ("in front of", (0, -1), False),
    ("right touching", (-1, 0), True), ("left touching", (1, 0), True),
    ("front touching", (0, 1), True), ("behind touching", (0, -1), True),
]


@pytest.mark.parametrize("predicate, axis, touching", SECTOR_CASES)
def test_each_sector_predicate_is_repaired_along_its_own_axis_by_the_least_move(
        predicate, axis, touching):
    """Two 0.6 m boxes, the subject 0.9 m on the wrong side of the object (and 0.1 m off the
    axis): the repair makes the relation hold by changing their offset along the predicate's
    axis by what the rule needs and no more: 0.9 m back, then 0.6 m to clear (flush for the
    touching predicates, plus the 2 cm touch margin and 1 cm gap margin for the apart ones);
    an apart pair first steps onto the sector's edge, diagonally."""
    room = (6.0, 6.0, 2.6)
    a, p = np.array(axis, float), np.array([-axis[1], axis[0]], float)
    c_obj = np.array([3.0, 3.0])
    c_sub = c_obj - 0.9 * a + 0.1 * p
    half = 0.3
    boxes = np.array([[*(c_sub - half), 0.0, *(c_sub + half), 0.5],
                      [*(c_obj - half), 0.0, *(c_obj + half), 0.5]])
    bins = np.zeros(2, int)
    graph = _graph(["nightstand", "nightstand"], [(0, predicate, 1)])
    layout = lambda b: Layout.from_arrays(room, ["nightstand"] * 2, b, bins)
    assert not relation_satisfied(layout(boxes), graph).all()
    out = repair_relations(boxes, bins, graph, room)
    assert relation_satisfied(layout(out), graph).all()
    centre = (out[:, :2] + out[:, 3:5]) / 2
    offset = centre[0] - centre[1]
    u, w = offset @ a, offset @ p
    s = RepairSettings()
    if touching:
        np.testing.assert_allclose(u, 2 * half, atol=s.relations.touch_margin_m)  # flush
    else:
        np.testing.assert_allclose(u, 2 * half + s.relations.touch_margin_m + s.gap_margin_m,
                                   atol=1e-6)
    if touching:
        assert abs(w) <= 0.1 + 1e-9  # nothing moved it further off the axis
    else:  # into the sector first: half the need along the axis, half across (the wedge's edge)
        need = s.sector_margin_m + 0.9 + 0.1
        np.testing.assert_allclose(abs(w), abs(0.1 - need / 2), atol=1e-6)
        assert abs(w) < u  # inside the sector
    np.testing.assert_allclose(out[:, 3:] - out[:, :3], boxes[:, 3:] - boxes[:, :3])  # sizes


def test_mobility_shares_the_move_by_footprint_area():
    """The 4 cm gap of a touching pair is closed by both, each in inverse proportion to its
    footprint area plus 0.1 m^2: a 1.6 x 2.0 m bed and a 0.5 x 0.4 m stand move 1 : 11."""
    graph = _graph(["double_bed", "nightstand"], [(1, "right touching", 0)])
    boxes = np.array([[1.0, 1.0, 0.0, 2.6, 3.0, 0.6],
                      [0.46, 2.5, 0.0, 0.96, 2.9, 0.5]])
    bins = np.zeros(2, int)
    out = repair_relations(boxes, bins, graph, ROOM)
    moved = out[:, 0] - boxes[:, 0]
    assert moved[0] < 0 < moved[1]  # towards each other
    assert moved[1] / -moved[0] == pytest.approx((3.2 + 0.1) / (0.2 + 0.1), rel=1e-6)
    assert moved[1] - moved[0] == pytest.approx(0.04, abs=1e-9)  # exactly flush


def test_a_support_group_stops_where_its_overhanging_member_meets_the_wall():
    """A stand that must go left of the bed, with a lamp (on it by the graph) overhanging its
    left edge by 0.2 m: the wall stops the group when the *lamp* reaches it, and the bed takes
    the rest of the move."""
    graph = _graph(["double_bed", "nightstand", "table_lamp"],
                   [(1, "left of", 0), (2, "on", 1)])
    boxes = np.array([[0.7, 1.0, 0.0, 2.3, 3.0, 0.6],    # bed
                      [0.5, 2.0, 0.0, 1.0, 2.4, 0.5],    # stand, overlapping the bed
                      [0.3, 2.05, 0.5, 0.6, 2.35, 0.9]])  # lamp 0.2 m beyond the stand's edge
    bins = np.zeros(3, int)
    out = repair_relations(boxes, bins, graph, ROOM)
    assert _holds(out, bins, graph)[0]
    np.testing.assert_allclose(out[2, :2] - out[1, :2], boxes[2, :2] - boxes[1, :2])  # rigid
    lo, hi = footprint_bounds(out, bins)
    assert (lo >= -1e-9).all() and (hi <= np.array(ROOM[:2]) + 1e-9).all()
    assert lo[2, 0] == pytest.approx(0.0, abs=1e-9)  # the lamp against the wall
    assert out[0, 0] > boxes[0, 0]  # the bed moved right to make room ...
    s = RepairSettings()
    gap = s.relations.touch_margin_m + s.gap_margin_m
    assert out[0, 0] - hi[1, 0] == pytest.approx(gap, abs=1e-9)  # ... as far as the rule needs


def test_pinned_objects_stay_and_their_partners_take_the_whole_move():
    # the night stand should touch the bed's left side; pinned, the bed stays exactly where
    # it is and the night stand alone closes the 20 cm gap
    graph = _graph(["double_bed", "nightstand", "wardrobe"], [(1, "right touching", 0)])
    boxes = np.array([[1.0, 1.0, 0.0, 2.6, 3.0, 0.6],
                      [0.3, 2.5, 0.0, 0.8, 2.9, 0.5],
                      [2.0, 3.2, 0.0, 3.0, 3.8, 2.0]])
    bins = np.zeros(3, int)
    pinned = np.array([True, False, True])
    out = repair_relations(boxes, bins, graph, ROOM, pinned=pinned)
    np.testing.assert_array_equal(out[pinned], boxes[pinned])
    assert _holds(out, bins, graph).all()
    assert out[1, 3] == pytest.approx(1.0, abs=0.011)  # flush with the bed's left side
    # without pins the bed moves a little too
    free = repair_relations(boxes, bins, graph, ROOM)
    assert abs(free[0, 0] - boxes[0, 0]) > 1e-4
    # a collision of an unpinned object with a pinned one: only the unpinned one moves
    crash = np.array([[1.0, 1.0, 0.0, 2.6, 3.0, 0.6],
                      [2.4, 2.0, 0.0, 2.9, 2.4, 0.5],
                      [0.2, 3.4, 0.0, 1.0, 3.9, 2.0]])
    graph2 = _graph(["double_bed", "nightstand", "wardrobe"], [])
    out2 = repair_relations(crash, bins, graph2, ROOM, pinned=np.array([True, False, False]))
    np.testing.assert_array_equal(out2[0], crash[0])
    lo, hi = footprint_bounds(out2, bins)
    assert lo[1, 0] >= hi[0, 0] - 1e-9 or hi[1, 1] <= lo[0, 1] + 1e-9 or lo[1, 1] >= hi[0, 1] - 1e-9
    # two pinned objects in collision stay as they are
    both = repair_relations(crash, bins, graph2, ROOM, pinned=np.array([True, True, True]))
    np.testing.assert_array_equal(both, crash)
    with pytest.raises(ValueError, match="pinned"):
        repair_relations(boxes, bins, graph, ROOM, pinned=np.array([True, False]))


def test_a_lamp_overhanging_its_stand_does_not_keep_the_stand_inside_the_bed():
    # The stand overlaps the bed by 10 cm and its lamp overhangs it by 5 cm towards the bed.
    # Were the lamp left overhanging while the repair ran, pushing the lamp (and with it the
    # stand) clear of the bed would open a gap, break the touching relation, and the repair
    # would fall back to leaving the stand inside the bed. post_process sets the lamp onto
    # its stand first.
    from pipeline.eval.metrics import collisions, graph_overlap_exempt
    from pipeline.post.repair import post_process_boxes

    graph = _graph(["double_bed", "nightstand", "table_lamp"],
                   [(1, "left touching", 0), (2, "on", 1)])
    boxes = np.array([[1.0, 2.0, 0.0, 3.0, 4.0, 0.9],     # bed against the back wall
                      [2.9, 3.5, 0.0, 3.4, 4.0, 0.55],    # stand 10 cm inside the bed
                      [2.85, 3.6, 0.55, 3.15, 3.9, 1.0]])  # lamp 5 cm over the stand's edge
    bins = np.zeros(3, int)
    out = post_process_boxes(boxes, bins, graph, ROOM)
    assert _holds(out, bins, graph).all()
    assert not len(collisions(out, bins, exempt=graph_overlap_exempt(graph)).pairs)
    np.testing.assert_allclose(out[:2, 3:] - out[:2, :3], boxes[:2, 3:] - boxes[:2, :3])


def test_when_relation_fixes_and_collision_pushes_fight_the_collision_free_candidate_wins():
    # A sampled README layout (seed 0) in a 3.08 m wide room: the bed lies across the room
    # between its two night stands, 16 cm into the left one, and the wardrobe the graph puts
    # "left of" the bed stands behind it. Fixing that relation and pushing the stand out of
    # the bed undo each other sweep after sweep, and the sweeps ran out with the stand still
    # inside the bed. Of the candidates that break no relation that held, the repair now
    # returns one without collisions (here the collisions resolved alone).
    from pipeline.data.relations import relation_satisfied as holds_in
    from pipeline.eval.metrics import collisions, graph_overlap_exempt

    graph = SceneGraph.from_json({
        "objects": ["double_bed", "nightstand:1", "nightstand:2", "table_lamp:1", "table_lamp:2",
                    "tall wardrobe", "desk", "chair", "plant"],
        "relations": [["nightstand:1", "right touching", "double_bed"],
                      ["nightstand:2", "left touching", "double_bed"],
                      ["table_lamp:1", "on", "nightstand:1"], ["table_lamp:2", "on", "nightstand:2"],
                      ["wardrobe", "left of", "double_bed"], ["desk", "in front of", "double_bed"],
                      ["chair", "behind touching", "desk"], ["plant", "right of", "desk"]]})
    room = (3.08, 6.15, 2.93)
    boxes = np.array([[0.935, 2.849, 0.0, 2.568, 4.923, 0.931], [0.26, 3.717, 0.0, 0.767, 4.146, 0.555],
                      [2.6, 3.728, 0.0, 3.105, 4.15, 0.547], [0.382, 3.812, 0.555, 0.659, 4.091, 1.064],
                      [2.705, 3.776, 0.547, 2.981, 4.051, 1.051], [0.0, 4.88, 0.0, 1.333, 5.489, 2.337],
                      [0.502, 1.524, 0.0, 1.718, 2.132, 0.726], [0.89, 1.029, 0.0, 1.391, 1.55, 0.92],
                      [2.512, 1.986, 0.0, 2.885, 2.367, 0.922]])
    bins = np.array([18, 6, 18, 6, 18, 0, 12, 18, 18])
    exempt = graph_overlap_exempt(graph)

    def held(b):
        return holds_in(Layout.from_arrays(room, [o.cls for o in graph.objects], b, bins), graph)

    before = held(boxes)
    assert not before[4] and len(collisions(boxes, bins, exempt=exempt).pairs)
    out = repair_relations(boxes, bins, graph, room)
    assert not len(collisions(out, bins, exempt=exempt).pairs)
    assert np.all(held(out) | ~before)  # no relation that held breaks
