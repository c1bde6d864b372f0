"""The differentiable hinge terms agree with the hard relation rules and with hand-computed
values, and their gradients match finite differences."""
import numpy as np
import pytest
import torch

from pipeline.data import relations
from pipeline.generator import box_losses
from pipeline.graph import vocab
from pipeline.generator.box_losses import HingeMargins

P = vocab.PREDICATE_INDEX


def _boxes(*rows):
    return torch.tensor(rows, dtype=torch.float64)


def _violation(boxes, pred, bins=None):
    bins = torch.zeros(len(boxes), dtype=torch.long) if bins is None else bins
    triples = torch.tensor([[0, P[pred], 1]])
    return float(box_losses.relation_violation(boxes, bins, triples)[0])


def test_left_of_hand_computed():
    # subject centre (1, 1), object centre (3, 1.5): dx = -2, |dy| = 0.5 -> sector holds.
    b = _boxes([0.5, 0.5, 0, 1.5, 1.5, 1], [2.5, 1.0, 0, 3.5, 2.0, 1])
    assert _violation(b, "left of") == 0.0
    # "right of" misses by dx + |dy| + margin = 2 + 0.5 + 0.05, plus nothing for apart.
    assert _violation(b, "right of") == pytest.approx(2.55)
    # "behind" (subject at +y): -dy + |dx| + m = 0.5 + 2 + 0.05
    assert _violation(b, "behind") == pytest.approx(2.55)
    # "in front of" (subject at -y): dy + |dx| + m = -0.5 + 2 + 0.05
    assert _violation(b, "in front of") == pytest.approx(1.55)


def test_touching_needs_contact_and_direction():
    # Flush pair: subject [0,1] x [0,1], object [1,2] x [0,1]: subject left of object.
    b = _boxes([0, 0, 0, 1, 1, 1], [1, 0, 0, 2, 1, 1])
    assert _violation(b, "right touching") == 0.0  # names flip: subject on the left
    # 0.3 m apart: the gap beyond (touch margin - touch slack) is the violation.
    far = _boxes([0, 0, 0, 1, 1, 1], [1.3, 0, 0, 2.3, 1, 1])
    m = HingeMargins()
    assert _violation(far, "right touching") == pytest.approx(0.3 - (m.touch_margin - m.touch))
    # A flush pair is not "left of" (directional pairs must be apart).
    assert _violation(b, "left of") == pytest.approx(m.touch_margin + m.apart)


def test_on_hand_computed():
    stand = [0, 0, 0, 0.5, 0.5, 0.6]
    lamp_on = [0.1, 0.1, 0.6, 0.4, 0.4, 1.0]
    assert _violation(_boxes(lamp_on, stand), "on") == 0.0
    lamp_high = [0.1, 0.1, 0.9, 0.4, 0.4, 1.3]  # 0.3 m above the top
    assert _violation(_boxes(lamp_high, stand), "on") == pytest.approx(0.3 - HingeMargins().on_height)


def test_hinges_zero_exactly_when_rules_hold_on_random_pairs():
    rng = np.random.default_rng(0)
    names = ["left of", "right of", "behind", "in front of", "left touching", "right touching",
             "front touching", "behind touching", "on", "inside", "surrounding"]
    agree = 0
    for _ in range(300):
        lo = rng.uniform(0, 3, (2, 3))
        lo[:, 2] = 0
        size = rng.uniform(0.2, 1.5, (2, 3))
        if rng.random() < 0.3:  # make stacked / nested cases common
            lo[0, :2] = lo[1, :2] + 0.05
            size[0, :2] = size[1, :2] * 0.5
            lo[0, 2] = size[1, 2] if rng.random() < 0.5 else 0
        boxes = np.concatenate([lo, lo + size], 1)
        bins = np.zeros(2, np.int64)
        true = vocab.PREDICATES[relations.relation_matrix(boxes, bins)[0, 1]]
        v = {p: _violation(torch.tensor(boxes), p) for p in names}
        # The true relation is the only one whose hinge can be zero (margins make the hinges
        # stricter than the rules, so a true relation may still show a small violation).
        zero = [p for p in names if v[p] == 0.0]
        assert all(p == true or (true == "on" and p == "inside") for p in zero), (true, zero)
        agree += zero == [true] or (true == "on" and set(zero) <= {"on", "inside"})
    assert agree > 150  # most true relations are clear of the margins


def test_penetration_and_room_hand_computed():
    b = _boxes([0, 0, 0, 1, 1, 1], [0.8, 0.5, 0.2, 2, 2, 2], [3, 3, 0, 4, 4, 1])
    bins = torch.zeros(3, dtype=torch.long)
    pairs = torch.tensor([[0, 1], [0, 2]])
    pen = box_losses.penetration(b, bins, pairs)
    assert pen.tolist() == pytest.approx([0.2, 0.0])  # overlaps x 0.2, y 0.5, z 0.8 -> 0.2
    room = torch.tensor([[3.5, 5.0, 3.0]] * 3, dtype=torch.float64)
    out = box_losses.outside_room(b, bins, room)
    assert out.tolist() == pytest.approx([0.0, 0.0, 0.5])


def test_rotated_footprint_bounds():
    b = _boxes([0, 0, 0, 2, 1, 1])  # 2 x 1 footprint, centre (1, 0.5)
    lo, hi = box_losses.footprint_bounds(b, torch.tensor([6]))  # 90 degrees
    assert lo[0].tolist() == pytest.approx([0.5, -0.5])
    assert hi[0].tolist() == pytest.approx([1.5, 1.5])


def test_gradients_match_finite_differences():
    rng = np.random.default_rng(1)
    lo = rng.uniform(0, 2, (4, 3))
    lo[:, 2] = [0.01, 0.02, 0.5, 0.03]  # off the floor: no kink of the in-room hinge at 0
    boxes = torch.tensor(np.concatenate([lo, lo + rng.uniform(0.3, 1.0, (4, 3))], 1),
                         requires_grad=True)
    bins = torch.tensor([0, 6, 0, 3])
    triples = torch.tensor([[0, P["left of"], 1], [2, P["on"], 3], [1, P["front touching"], 3],
                            [3, P["behind"], 0]])
    pairs = box_losses.same_graph_pairs([4])
    room = torch.full((4, 3), 2.5, dtype=torch.float64)

    def f(b):
        return (box_losses.relation_violation(b, bins, triples).sum()
                + box_losses.penetration(b, bins, pairs).sum()
                + box_losses.outside_room(b, bins, room).sum())

    f(boxes).backward()
    grad = boxes.grad.clone()
    h = 1e-6
    num = torch.zeros_like(grad)
    with torch.no_grad():
        for idx in np.ndindex(*boxes.shape):
            e = torch.zeros_like(boxes)
            e[idx] = h
            num[idx] = (f(boxes + e) - f(boxes - e)) / (2 * h)
    assert torch.allclose(grad, num, atol=1e-5)


def test_same_graph_pairs():
    pairs = box_losses.same_graph_pairs([3, 1, 2], offsets=[0, 4, 6])
    assert pairs.tolist() == [[0, 1], [0, 2], [1, 2], [6, 7]]


def test_contact_weight_scales_only_the_contact_hinges():
    # Lamp 0.3 m above its stand ("on" misses by 0.28 m) and the stand "right of" the lamp
    # (the lamp's centre is straight above: the sector misses by the 5 cm margin; the
    # footprints overlap by 0.4 m on both axes, so the apart test misses by 0.4 m plus touch
    # margin plus apart margin).
    stand = [0, 0, 0, 0.5, 0.5, 0.6]
    lamp = [0.1, 0.1, 0.9, 0.4, 0.4, 1.3]
    boxes = _boxes(lamp, stand)
    bins = torch.zeros(2, dtype=torch.long)
    triples = torch.tensor([[0, P["on"], 1], [1, P["right of"], 0]])
    room = torch.tensor([[3.0, 3.0, 3.0]] * 2, dtype=torch.float64)
    pairs = torch.tensor([[0, 1]])
    allowed = torch.tensor([True])
    objects = torch.tensor([True, True])
    m = HingeMargins()
    on_miss = 0.3 - m.on_height
    right_miss = m.sector + 0.4 + m.touch_margin + m.apart
    for w in (1.0, 4.0):
        relation, *_ = box_losses.plausibility_terms(boxes, bins, triples, room, pairs, allowed,
                                                     objects, contact_weight=w)
        assert float(relation) == pytest.approx((w * on_miss + right_miss) / 2)


def test_diversity_hinge_hand_computed_and_gradient():
    a = torch.tensor([[0.0, 0.0], [0.5, 0.5], [0.2, 0.1]], dtype=torch.float64, requires_grad=True)
    b = torch.tensor([[0.03, 0.04], [0.5, 0.9], [0.2, 0.1]], dtype=torch.float64)
    # distances 0.05, 0.4, 0.0 -> shortfalls of a 0.15 margin: 0.10, 0, 0.15 -> mean 0.25 / 3
    value = box_losses.diversity_hinge(a, b, 0.15)
    assert float(value.detach()) == pytest.approx(0.25 / 3)
    value.backward()
    # d/da of (0.15 - |a - b|) / 3 for the first row: -(a - b) / |a - b| / 3
    assert torch.allclose(a.grad[0], torch.tensor([0.6, 0.8], dtype=torch.float64) / 3)
    assert torch.all(a.grad[1] == 0)
    eps = 1e-6
    for row, col in ((0, 0), (0, 1)):
        shifted = a.detach().clone()
        shifted[row, col] += eps
        fd = (float(box_losses.diversity_hinge(shifted, b, 0.15)) - float(value.detach())) / eps
        assert fd == pytest.approx(float(a.grad[row, col]), rel=1e-4)
    assert float(box_losses.diversity_hinge(a[:0].detach(), b[:0], 0.15)) == 0.0
    with pytest.raises(ValueError, match="must both be"):
        box_losses.diversity_hinge(a, b[:2], 0.15)


def test_floor_pairs_separate_only_in_plan():
    # A bed (0..2 x 0..1.6, 0.6 tall) over a night stand overlapping it by 0.1 in x:
    # in 3D the cheapest move is 0.1 in x; the pair of floor objects must not get the
    # cheaper-looking lift either when the overlap in height is smaller than in plan.
    b = _boxes([0, 0, 0, 2, 1.6, 0.6], [1.9, 0.2, 0.0, 2.5, 0.7, 0.55])
    bins = torch.zeros(2, dtype=torch.long)
    pairs = torch.tensor([[0, 1]])
    assert box_losses.penetration(b, bins, pairs).tolist() == pytest.approx([0.1])
    lifted = b.clone()
    lifted[0, 2], lifted[0, 5] = 0.5, 1.1  # the bed raised to 0.5 m: z overlap 0.05
    assert box_losses.penetration(lifted, bins, pairs).tolist() == pytest.approx([0.05])
    plan = torch.tensor([True])
    assert box_losses.penetration(lifted, bins, pairs, plan).tolist() == pytest.approx([0.1])
    lifted[0, 2], lifted[0, 5] = 0.6, 1.2  # clear above: apart in any case
    assert box_losses.penetration(lifted, bins, pairs, plan).tolist() == pytest.approx([0.0])


def test_floor_term_hand_computed_and_pulls_bottoms_down():
    b = _boxes([0, 0, 0.3, 1, 1, 1], [2, 2, -0.1, 3, 3, 0.5], [0, 2, 1.2, 1, 3, 1.5])
    b.requires_grad_(True)
    bins = torch.zeros(3, dtype=torch.long)
    objects = torch.ones(3, dtype=torch.bool)
    on_floor = torch.tensor([True, True, False])  # the third hangs: free in height
    room = torch.full((3, 3), 4.0, dtype=torch.float64)
    pairs = box_losses.same_graph_pairs([3])
    triples = torch.zeros(0, 3, dtype=torch.long)
    *_, floor = box_losses.plausibility_terms(b, bins, triples, room, pairs,
                                              torch.zeros(3, dtype=torch.bool), objects,
                                              on_floor=on_floor)
    assert float(floor.detach()) == pytest.approx((0.3 + 0.1) / 3)
    floor.backward()
    assert b.grad[:, 2].tolist() == pytest.approx([1 / 3, -1 / 3, 0.0])
    *_, off = box_losses.plausibility_terms(b, bins, triples, room, pairs,
                                            torch.zeros(3, dtype=torch.bool), objects)
    assert float(off.detach()) == 0.0


def test_ceiling_gap_hand_computed_with_gradients_against_finite_differences():
    b = _boxes([0, 0, 2.0, 1, 1, 2.5], [2, 2, 1.9, 3, 3, 2.8], [0, 2, 0, 1, 3, 1.5])
    room = torch.tensor([[4.0, 4.0, 2.7]] * 3, dtype=torch.float64)
    objects = torch.ones(3, dtype=torch.bool)
    hanging = torch.tensor([True, True, False])  # the third stands: free in height here
    # 0.2 short of the ceiling, 0.1 through it; divided by the three objects
    gap = box_losses.ceiling_gap(b, room, hanging, objects)
    assert float(gap) == pytest.approx((0.2 + 0.1) / 3)
    b.requires_grad_(True)
    torch.autograd.gradcheck(lambda x: box_losses.ceiling_gap(x, room, hanging, objects), (b,))
    box_losses.ceiling_gap(b, room, hanging, objects).backward()
    assert b.grad[:, 5].tolist() == pytest.approx([-1 / 3, 1 / 3, 0.0])  # up, down, untouched
    assert float(box_losses.ceiling_gap(b.detach(), room, torch.zeros(3, dtype=torch.bool),
                                        objects)) == 0.0
    with pytest.raises(ValueError, match="hanging"):
        box_losses.ceiling_gap(b, room, hanging[:2], objects)


def test_collision_term_lets_the_overlap_tolerance_pass():
    # Two floor objects overlapping 0.015 m in x: 0.005 m counts with a 1 cm tolerance.
    b = _boxes([0, 0, 0, 1, 1, 1], [0.985, 0, 0, 2, 1, 1])
    bins = torch.zeros(2, dtype=torch.long)
    pairs = box_losses.same_graph_pairs([2])
    args = (b, bins, torch.zeros(0, 3, dtype=torch.long), torch.full((2, 3), 3.0,
            dtype=torch.float64), pairs, torch.zeros(1, dtype=torch.bool), torch.ones(2, dtype=torch.bool))
    _, strict, *_ = box_losses.plausibility_terms(*args)
    _, tolerant, *_ = box_losses.plausibility_terms(*args, overlap_tolerance=0.01)
    assert float(strict) == pytest.approx(0.015 / 2)
    assert float(tolerant) == pytest.approx(0.005 / 2)


def test_related_pairs_reads_triples_in_either_direction():
    pairs = box_losses.same_graph_pairs([3])  # (0, 1), (0, 2), (1, 2)
    triples = torch.tensor([[2, P["left of"], 0], [1, P[vocab.IN_ROOM], 3]])
    assert box_losses.related_pairs(pairs, triples, 4).tolist() == [False, True, False]


def _two_floor_objects(gap_x, triples):
    """A 1 m cube at the origin and one ``gap_x`` beyond it in x (negative: overlapping)."""
    b = _boxes([0, 0, 0, 1, 1, 1], [1 + gap_x, 0, 0, 2 + gap_x, 1, 1])
    return (b, torch.zeros(2, dtype=torch.long), triples,
            torch.full((2, 3), 3.0, dtype=torch.float64), box_losses.same_graph_pairs([2]),
            torch.zeros(1, dtype=torch.bool), torch.ones(2, dtype=torch.bool))


def test_unrelated_pairs_get_the_factor_and_no_tolerance():
    unrelated = torch.zeros(0, 3, dtype=torch.long)
    related = torch.tensor([[0, P["left touching"], 1]])
    # 1.5 cm of overlap, 1 cm tolerated: related 0.005, unrelated the full 0.015 times 3;
    # collision is summed over pairs and divided by the 2 objects.
    for triples, expected in ((unrelated, 3 * 0.015 / 2), (related, 0.005 / 2)):
        _, collision, *_ = box_losses.plausibility_terms(
            *_two_floor_objects(-0.015, triples), overlap_tolerance=0.01, unrelated_factor=3.0)
        assert float(collision) == pytest.approx(expected)
    # The clearance: 2 cm apart with 5 cm asked costs 3 cm, only for the unrelated pair.
    for triples, expected in ((unrelated, 0.03 / 2), (related, 0.0)):
        _, collision, *_ = box_losses.plausibility_terms(
            *_two_floor_objects(0.02, triples), unrelated_clearance=0.05)
        assert float(collision) == pytest.approx(expected)
    # Apart by more than the clearance, or apart in height (not both on the floor): free.
    _, collision, *_ = box_losses.plausibility_terms(*_two_floor_objects(0.06, unrelated),
                                                     unrelated_clearance=0.05)
    assert float(collision) == 0.0


def test_unrelated_clearance_gradient_matches_finite_differences():
    b, *rest = _two_floor_objects(0.01, torch.zeros(0, 3, dtype=torch.long))
    on_floor = torch.ones(2, dtype=torch.bool)

    def f(boxes):
        return box_losses.plausibility_terms(boxes, *rest, on_floor=on_floor,
                                             unrelated_factor=2.0, unrelated_clearance=0.05)[1]

    x = b.clone().requires_grad_(True)
    f(x).backward()
    eps = 1e-6
    for k in range(12):
        d = torch.zeros_like(b).view(-1)
        d[k] = eps
        num = (f(b + d.view_as(b)) - f(b - d.view_as(b))) / (2 * eps)
        assert float(x.grad.view(-1)[k]) == pytest.approx(float(num), abs=1e-6)
    assert float(x.grad[1, 0]) < 0  # the second cube is pushed further along +x


def test_relative_gap_error_hand_computed():
    # A night stand 0.5 m wide whose ground truth touches the bed (gap 0 on x, overlapping on
    # y); decoded 6 cm too far right and 2 cm shifted in y (still overlapping: the y gap is the
    # negative overlap, -0.48 against -0.50).
    truth = _boxes([0, 0, 0, 2, 2, 0.5], [2.0, 0.5, 0, 2.5, 1.0, 0.5])
    decoded = _boxes([0, 0, 0, 2, 2, 0.5], [2.06, 1.52, 0, 2.56, 2.02, 0.5])
    bins = torch.zeros(2, dtype=torch.long)
    triples = torch.tensor([[1, P["left touching"], 0]])
    err = box_losses.relative_gap_error(decoded, bins, truth, bins, triples)
    # x: gap 0.06 against 0; y: overlap 0.48 against 0.50 -> -0.48 vs -0.5 -> 0.02
    assert float(err[0]) == pytest.approx(0.06 + 0.02)
    # Moving both boxes together changes nothing: only the pair's relative placement counts.
    shifted = decoded.clone()
    shifted[:, [0, 3]] += 0.7
    assert torch.allclose(box_losses.relative_gap_error(shifted, bins, truth, bins, triples), err)
    # Gaps beyond the clip count as the clip: a pair 3 m apart against 1 m apart costs 0.
    far = _boxes([0, 0, 0, 1, 1, 1], [4, 0, 0, 5, 1, 1])
    near = _boxes([0, 0, 0, 1, 1, 1], [2, 0, 0, 3, 1, 1])
    assert float(box_losses.relative_gap_error(far, bins, near, bins, triples, clip=0.5)[0]) == 0.0
    # The gradient moves the stand back towards the bed (positive x gradient of the error).
    d = decoded.clone().requires_grad_(True)
    box_losses.relative_gap_error(d, bins, truth, bins, triples).sum().backward()
    assert d.grad[1, 0] > 0  # its near (left) side: the x gap is lo_stand - hi_bed


def test_wall_gap_hand_computed_with_gradients_against_finite_differences():
    # A 4 x 3 m room. Box 0 (1.6 x 2.0 m, back towards y = 3): back edge at y = 2.9, 0.1 off.
    # Box 1 (1.2 x 0.6 m) a quarter turned, back towards x = 0: plan extent in x is its depth,
    # 0.6, centre x 0.5, so its back is at x = 0.2. Box 2 (back towards y = 0) 0.05 into it.
    # Box 3, back towards x = 4, is not judged.
    b = _boxes([1.0, 0.9, 0, 2.6, 2.9, 0.6], [-0.1, 1.0, 0, 1.1, 1.6, 2.0],
               [2.0, -0.05, 0, 3.2, 0.55, 0.75], [2.0, 1.5, 0, 3.2, 2.1, 0.75])
    room = torch.tensor([[4.0, 3.0, 2.6]] * 4, dtype=torch.float64)
    sides = torch.tensor([0, 1, 2, 3])
    gaps = box_losses.back_gaps(b, room, sides)
    assert gaps.tolist() == pytest.approx([0.1, 0.2, -0.05, 1.1])  # box 3: x 2.9 when turned
    objects = torch.ones(4, dtype=torch.bool)
    backed = torch.tensor([True, True, True, False])
    gap = box_losses.wall_gap(b, room, sides, backed, objects)
    assert float(gap) == pytest.approx((0.1 + 0.2 + 0.05) / 4)
    b.requires_grad_(True)
    torch.autograd.gradcheck(lambda x: box_losses.wall_gap(x, room, sides, backed, objects),
                             (b,))
    box_losses.wall_gap(b, room, sides, backed, objects).backward()
    # box 0 is pulled towards +y, box 1 towards -x, box 2 out of the wall (+y); box 3 free
    assert float(b.grad[0, 1] + b.grad[0, 4]) < 0 and float(b.grad[1, 0] + b.grad[1, 3]) > 0
    assert float(b.grad[2, 1] + b.grad[2, 4]) < 0 and float(b.grad[3].abs().sum()) == 0.0
    with pytest.raises(ValueError, match="sides"):
        box_losses.wall_gap(b, room, sides[:2], backed, objects)


def test_wall_gap_within_reach_counts_only_the_near_ones():
    """With ``reach`` 0.15 m, of the three backed boxes above (gaps 0.1, 0.2 and 0.05 into the
    wall) the one 0.2 m out adds nothing and gets no gradient; the divisor stays the object
    count."""
    b = _boxes([1.0, 0.9, 0, 2.6, 2.9, 0.6], [-0.1, 1.0, 0, 1.1, 1.6, 2.0],
               [2.0, -0.05, 0, 3.2, 0.55, 0.75], [2.0, 1.5, 0, 3.2, 2.1, 0.75])
    room = torch.tensor([[4.0, 3.0, 2.6]] * 4, dtype=torch.float64)
    sides = torch.tensor([0, 1, 2, 3])
    objects = torch.ones(4, dtype=torch.bool)
    backed = torch.tensor([True, True, True, False])
    b.requires_grad_(True)
    gap = box_losses.wall_gap(b, room, sides, backed, objects, reach=0.15)
    assert float(gap.detach()) == pytest.approx((0.1 + 0.05) / 4)
    gap.backward()
    assert float(b.grad[1].abs().sum()) == 0.0 and float(b.grad[0].abs().sum()) > 0
    torch.autograd.gradcheck(lambda x: box_losses.wall_gap(x, room, sides, backed, objects,
                                                           reach=0.15), (b.detach().clone()
                                                                         .requires_grad_(True),))
    everything = box_losses.wall_gap(b.detach(), room, sides, backed, objects, reach=0.0)
    assert float(everything) == pytest.approx((0.1 + 0.2 + 0.05) / 4)
