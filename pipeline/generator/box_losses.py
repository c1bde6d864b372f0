"""Differentiable hinge terms on metric boxes: the paper's relation rules, non-penetration,
staying in the room, and plausible sizes.

Each term is zero exactly when its rule holds (with a small safety margin) and grows linearly
(in metres) with the violation, so gradient descent on it moves boxes until the rule holds. They
mirror the hard rules of :mod:`pipeline.data.relations` and the collision metric of
:mod:`pipeline.eval.metrics`:

* footprints are the axis-aligned bounds of the rotated footprints (the yaw is a discrete bin,
  so it is not differentiated through: ``angle_bins`` are given);
* the direction sectors of left/right/behind/in front are decided by the centre offset
  ``d = c_subject - c_object``; "left of" wants ``-d_x >= |d_y| + margin``, and so on;
* directional relations also want the footprints apart (not touching), touching ones want
  them within the touch margin on both axes and not nested;
* "on" wants the subject's footprint inside the object's and its bottom at the object's top;
  "inside" / "surrounding" the footprint containment only.

Shapes: N boxes (any batch of objects), T triples, P pairs. Boxes are ``(N, 6)`` metric
``min xyz, max xyz`` in their local (unrotated) frame, as :class:`pipeline.data.layout.Layout` keeps
them.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from ..graph import vocab

_P = vocab.PREDICATE_INDEX
_ANGLE_STEP = 2 * torch.pi / vocab.NUM_ANGLE_BINS

# Sector code per predicate: 0 left (subject at -x), 1 right (+x), 2 behind (+y), 3 front (-y).
# The touching names flip (see pipeline.data.relations): "right touching" = subject on the left.
_SECTOR = {"left of": 0, "right of": 1, "behind": 2, "in front of": 3,
           "right touching": 0, "left touching": 1, "front touching": 2, "behind touching": 3}


@dataclass(frozen=True)
class HingeMargins:
    """Safety margins (metres) that make a satisfied hinge robust to rounding.

    Members:
        sector: the centre offset must clear a sector boundary by this much.
        apart: directional pairs keep at least ``touch_margin + apart`` between footprints.
        touch: touching pairs keep their footprints within ``touch_margin - touch`` on both axes.
        contain: "on" / "inside" footprints stay this far inside their support's.
        on_height: the bottom of an "on" subject stays within this of the support's top.
        touch_margin: the touching threshold of :class:`pipeline.data.relations.RelationSettings`.
    """

    sector: float = 0.05
    apart: float = 0.02
    touch: float = 0.005
    contain: float = 0.005
    on_height: float = 0.02
    touch_margin: float = 0.02


def footprint_bounds(boxes: torch.Tensor, angle_bins: torch.Tensor):
    """Axis-aligned xy bounds of rotated footprints: ``lo, hi`` each (N, 2)."""
    yaw = angle_bins.to(boxes.dtype) * _ANGLE_STEP
    c, s = torch.cos(yaw).abs(), torch.sin(yaw).abs()
    half = (boxes[:, 3:5] - boxes[:, :2]) / 2  # (N, 2) local half extents
    hx = c * half[:, 0] + s * half[:, 1]
    hy = s * half[:, 0] + c * half[:, 1]
    centre = (boxes[:, :2] + boxes[:, 3:5]) / 2
    ext = torch.stack([hx, hy], 1)
    return centre - ext, centre + ext


def relation_violation(boxes: torch.Tensor, angle_bins: torch.Tensor, triples: torch.Tensor,
                       margins: HingeMargins = HingeMargins()) -> torch.Tensor:
    """(T,) metres by which each ``(s, p, o)`` triple misses its predicate's rule (0: holds).

    ``triples`` hold node indices into ``boxes`` and predicate indices of
    :data:`pipeline.vocab.PREDICATES`; ``__in_room__`` rows get 0 (see :func:`outside_room`).
    """
    relu = torch.relu
    s_idx, p, o_idx = triples[:, 0], triples[:, 1], triples[:, 2]
    lo, hi = footprint_bounds(boxes, angle_bins)
    lo_s, hi_s, lo_o, hi_o = lo[s_idx], hi[s_idx], lo[o_idx], hi[o_idx]
    d = (lo_s + hi_s) / 2 - (lo_o + hi_o) / 2  # (T, 2) centre offset subject - object
    dx, dy = d[:, 0], d[:, 1]
    m = margins
    sector_terms = torch.stack([
        relu(dx + dy.abs() + m.sector),   # 0: subject at -x
        relu(-dx + dy.abs() + m.sector),  # 1: +x
        relu(-dy + dx.abs() + m.sector),  # 2: +y
        relu(dy + dx.abs() + m.sector),   # 3: -y
    ], 1)  # (T, 4)
    gap = torch.maximum(lo_s - hi_o, lo_o - hi_s)  # (T, 2) per-axis gap (negative: overlap)
    apart = relu(m.touch_margin + m.apart - gap.max(1).values)  # separated on some axis
    touch = relu(gap - (m.touch_margin - m.touch)).sum(1)  # close on both axes
    # ... but not nested: the rules read a footprint strictly inside another as inside /
    # surrounding, whatever the touching test says.
    nest_s_in_o = torch.minimum(lo_s - lo_o, hi_o - hi_s).min(1).values  # > 0: s inside o
    nest_o_in_s = torch.minimum(lo_o - lo_s, hi_s - hi_o).min(1).values
    touch = touch + relu(nest_s_in_o + m.contain) + relu(nest_o_in_s + m.contain)
    contain_s_in_o = (relu(lo_o - lo_s + m.contain) + relu(hi_s - hi_o + m.contain)).sum(1)
    contain_o_in_s = (relu(lo_s - lo_o + m.contain) + relu(hi_o - hi_s + m.contain)).sum(1)
    on_height = relu((boxes[s_idx, 2] - boxes[o_idx, 5]).abs() - m.on_height)

    out = torch.zeros_like(dx)
    for name, code in _SECTOR.items():
        sel = p == _P[name]
        extra = touch if "touching" in name else apart
        out = torch.where(sel, sector_terms[:, code] + extra, out)
    out = torch.where(p == _P["on"], contain_s_in_o + on_height, out)
    out = torch.where(p == _P["inside"], contain_s_in_o, out)
    out = torch.where(p == _P["surrounding"], contain_o_in_s, out)
    return out


def relative_gap_error(boxes: torch.Tensor, angle_bins: torch.Tensor, target: torch.Tensor,
                       target_bins: torch.Tensor, triples: torch.Tensor,
                       clip: float = 0.5) -> torch.Tensor:
    """(T,) metres by which each triple's per-axis footprint gap misses the ground truth's.

    The gap of a pair on an axis is ``max(lo_s - hi_o, lo_o - hi_s)`` of the rotated-footprint
    bounds (negative: overlapping on that axis). Both gaps are clipped to ``+-clip`` metres
    before the L1 difference (summed over x and y), so pairs metres apart, whose exact distance
    no relation reads, weigh little, and the term asks for centimetre agreement where the
    relation rules need it: a touching pair must end within 2 cm, an absolute position loss
    lets its two boxes err independently and only their difference matters.

    Args:
        boxes, angle_bins: (N, 6) decoded metric boxes and (N,) their yaw bins.
        target, target_bins: the ground truth's, the same shapes and nodes.
        triples: (T, 3) node indices and predicates (``__in_room__`` rows are the caller's to
            drop).
    """
    s, o = triples[:, 0], triples[:, 2]

    def gaps(b, bins):
        lo, hi = footprint_bounds(b, bins)
        return torch.maximum(lo[s] - hi[o], lo[o] - hi[s]).clamp(-clip, clip)  # (T, 2)

    return (gaps(boxes, angle_bins) - gaps(target, target_bins)).abs().sum(1)


def penetration(boxes: torch.Tensor, angle_bins: torch.Tensor, pairs: torch.Tensor,
                plan_only: torch.Tensor | None = None,
                clearance: torch.Tensor | float = 0.0) -> torch.Tensor:
    """(P,) metres two boxes would have to move apart to stop overlapping (0: apart).

    The smallest overlap over x, y (rotated-footprint bounds) and z: the cheapest separating
    move, so its gradient pushes each pair apart along the axis that costs least.
    ``plan_only``: (P,) bool, pairs that may only separate in plan (x or y). Two objects that
    both stand on the floor cannot resolve a collision by one of them rising over the other;
    with z allowed, a network learns exactly that (beds and sofas lifted over the night stands).
    ``clearance``: metres (scalar or (P,)) the footprints must keep apart in plan; a pair closer
    than that is charged as if its footprints were grown by it (0: touching is apart).
    """
    lo, hi = footprint_bounds(boxes, angle_bins)
    lo3 = torch.cat([lo, boxes[:, 2:3]], 1)
    hi3 = torch.cat([hi, boxes[:, 5:6]], 1)
    i, j = pairs[:, 0], pairs[:, 1]
    signed = torch.minimum(hi3[i], hi3[j]) - torch.maximum(lo3[i], lo3[j])  # (P, 3) <0: a gap
    overlap = torch.relu(signed)
    clearance = torch.as_tensor(clearance, dtype=boxes.dtype, device=boxes.device)
    plan = torch.relu(signed[:, :2] + clearance.reshape(-1, 1)).min(1).values
    cheapest = torch.minimum(plan, overlap[:, 2])
    if plan_only is None:
        return cheapest
    # A plan-only pair that overlaps in height must move the plan overlap; one apart in height
    # is apart (cheapest is 0 there).
    return torch.where(plan_only & (overlap[:, 2] > 0), plan, cheapest)


def outside_room(boxes: torch.Tensor, angle_bins: torch.Tensor, room_size: torch.Tensor) -> torch.Tensor:
    """(N,) metres by which each box's rotated footprint or height leaves its room (N, 3)."""
    lo, hi = footprint_bounds(boxes, angle_bins)
    lo3 = torch.cat([lo, boxes[:, 2:3]], 1)
    hi3 = torch.cat([hi, boxes[:, 5:6]], 1)
    return (torch.relu(-lo3) + torch.relu(hi3 - room_size)).sum(1)


def same_graph_pairs(num_objects, offsets=None, device="cpu") -> torch.Tensor:
    """(P, 2) all ``i < j`` pairs of nodes that belong to the same graph.

    ``num_objects``: objects per graph; nodes of graph g are ``offsets[g] .. offsets[g] + O_g``
    (default: graphs stored back to back).
    """
    rows = []
    start = 0
    for g, n in enumerate(num_objects):
        base = start if offsets is None else int(offsets[g])
        if n > 1:
            ij = torch.triu_indices(n, n, 1).T + base
            rows.append(ij)
        start += n
    if not rows:
        return torch.zeros(0, 2, dtype=torch.long, device=device)
    return torch.cat(rows).to(device)


# Sources of the latents of the prior decodes in training (GeometryWeights.prior_latents).
PRIOR_LATENTS = ("normal", "aggregate")


@dataclass(frozen=True)
class GeometryWeights:
    """Weights of the differentiable plausibility terms in the training loss (0: off).

    Each term (metres, see :mod:`pipeline.generator.box_losses`) is applied to the boxes decoded from the
    posterior sample and, with ``prior_samples``, also to boxes decoded from ``z ~ N(0, I)``,
    which is what sampling later does and where the reconstruction term cannot reach.

    Members:
        relation: mean hinge of the graph's relations (the paper's rules).
        collision: mean penetration depth of object pairs that do not overlap in the ground
            truth (so a lamp on a night stand or a bed on a rug stays allowed).
        room: mean distance by which boxes leave the room.
        size: mean distance (in log size) outside the class's training size range.
        floor: distance of the bottoms of objects that stand on the floor in the ground truth
            from z = 0 (summed, per object). Such pairs also separate only in plan, so a
            collision is never resolved by lifting a bed over its night stand.
        overlap_tolerance: penetration (metres) that the collision term lets pass. A pair the
            graph wants touching must end within 2 cm in plan without overlapping; with no
            tolerance that is a 1.5 cm band which a regression keeps missing, mostly by being
            pushed too far apart. The collision metric ignores overlaps under 5 % of the
            smaller box's volume (2.5 cm into a night stand's side), so 1 cm costs nothing there.
        prior_samples: also decode a prior sample per step and apply the terms to it.
        prior_latents: where those prior samples' latents come from: ``"normal"``, z ~ N(0, I);
            ``"aggregate"``, the step's posterior latents of the batch's objects, detached and
            shuffled among the objects: draws of the aggregate posterior, the distribution the
            fitted prior of sampling is moment-matched to (its covariance is far from I: a few
            directions vary 2-4 times as much), so the terms train the decoder where
            sampling will take it.
        contact: factor on the hinges of the contact predicates (the touching ones, "on",
            "inside", "surrounding") inside the relation mean. They are a few percent of the
            triples and need centimetre precision, so at factor 1 the far more numerous
            directional triples dominate the mean.
        diversity: weight of a mode-seeking term (0: off; needs ``prior_samples``): a second
            prior sample of every graph is decoded and each object's plan centre is pushed to
            lie at least ``diversity_margin`` (room-normalized) from its place in the first
            one, :func:`diversity_hinge`. The hinges alone make every prior sample valid by
            making them all alike; this term asks for valid *and* different.
        diversity_margin: the plan distance between two samples' centres below which an
            object is pushed, a fraction of the room.
        unrelated: factor on the collision term of pairs no triple relates (night stand and
            wardrobe, chair and bed). Most raw collisions are such pairs, overlapping by
            decimetres; a stronger hinge on all pairs also pushes touching pairs apart, this
            one does not. At any value other than 1, or with ``unrelated_clearance``, those
            pairs get no overlap tolerance (they have no contact to reach).
        unrelated_clearance: metres the footprints of unrelated pairs must keep apart in plan.
        relative: weight of the relative placement term on the posterior decode (0: off):
            the mean :func:`relative_gap_error` of the graph's triples, metres. The box
            reconstruction term is absolute, per object; a relation reads the two boxes' gap,
            which that term lets err by the sum of both objects' errors.
        ceiling: weight of the ceiling term (0: off), the floor term's counterpart for
            objects that hang in the ground truth (top at the ceiling, bottom off the floor:
            ceiling and pendant lamps): :func:`ceiling_gap`, on the posterior and prior
            decodes. A hanging lamp's top is the sum of two regressed numbers (bottom and
            height), and without this term nothing holds it up: the raw lamps of the shipped
            checkpoint ended 5-30 cm under the ceiling, held by nothing.
        wall: weight of the wall term (0: off), for objects of ``vocab.WALL_CLASSES`` whose
            back is at a wall in the ground truth (all of them in the training rooms):
            :func:`wall_gap`, on the posterior decode towards the ground truth's wall and on the
            prior decode towards the wall its own yaw turns its back to. Without it only 8-10 %
            of sampled beds stood with the headboard against a wall.
        wall_reach: metres; on the prior decode the wall term pulls only furniture whose back
            is already within this distance of its wall (0: all of it). At 0 the term pulls
            a bed sampled 2 m out through whatever stands between it and the wall.
    """

    relation: float = 1.0
    collision: float = 1.0
    room: float = 1.0
    size: float = 1.0
    floor: float = 1.0
    overlap_tolerance: float = 0.01
    prior_samples: bool = True
    prior_latents: str = "normal"
    contact: float = 1.0
    diversity: float = 0.0
    diversity_margin: float = 0.15
    unrelated: float = 1.0
    unrelated_clearance: float = 0.0
    relative: float = 0.0
    ceiling: float = 0.0
    wall: float = 0.0
    wall_reach: float = 0.0

    def __post_init__(self):
        if self.prior_latents not in PRIOR_LATENTS:
            raise ValueError(f"prior_latents: one of {PRIOR_LATENTS}, got {self.prior_latents!r}")

    @property
    def enabled(self) -> bool:
        return any(w > 0 for w in (self.relation, self.collision, self.room, self.size,
                                   self.floor))


_CONTACT = torch.tensor([("touching" in name or name in ("on", "inside", "surrounding"))
                         for name in vocab.PREDICATES])


def related_pairs(pairs: torch.Tensor, triples: torch.Tensor, num_nodes: int) -> torch.Tensor:
    """(P,) bool: pairs ``(i, j)`` that some triple relates, in either direction.

    ``triples``: (T, 3) node indices into the same ``num_nodes`` nodes as ``pairs`` (P, 2);
    ``__in_room__`` rows relate an object to its room node and so never match an object pair.
    """
    def key(a, b):
        return torch.minimum(a, b) * num_nodes + torch.maximum(a, b)
    wanted = key(triples[:, 0], triples[:, 2])
    return torch.isin(key(pairs[:, 0], pairs[:, 1]), wanted)


def plausibility_terms(boxes: torch.Tensor, angle_bins: torch.Tensor, triples: torch.Tensor,
                       room_size: torch.Tensor, pairs: torch.Tensor, allowed: torch.Tensor,
                       objects: torch.Tensor, log_sizes=None, contact_weight: float = 1.0,
                       on_floor: torch.Tensor | None = None, overlap_tolerance: float = 0.0,
                       unrelated_factor: float = 1.0, unrelated_clearance: float = 0.0):
    """The five training terms of :class:`GeometryWeights` for one decode.

    Args:
        boxes: (N, 6) metric boxes; angle_bins: (N,); room_size: (N, 3) each box's room.
        triples: (T, 3) the graphs' triples (``__in_room__`` rows are skipped).
        pairs: (P, 2) object pairs; allowed: (P,) bool, pairs that may overlap.
        objects: (N,) bool, object nodes (room nodes are left out).
        log_sizes: ``(log size, log low, log high)`` each (N, 3) for the size-range term, or
            None (term 0).
        contact_weight: factor on the contact predicates' hinges (:attr:`GeometryWeights.contact`).
        on_floor: (N,) bool, objects that must stand on the floor (their bottom at z = 0), or
            None (floor term 0, and every pair may separate in height). Pairs of two such
            objects may only separate in plan (:func:`penetration`'s ``plan_only``).
        overlap_tolerance: metres of penetration that cost nothing
            (:attr:`GeometryWeights.overlap_tolerance`) for pairs a triple relates.
        unrelated_factor, unrelated_clearance: factor on the penetration of pairs no triple
            relates, and the plan clearance they must keep (:attr:`GeometryWeights.unrelated`);
            those pairs have no contact to reach, so the tolerance does not apply to them.
            At factor 1 and clearance 0 every pair is treated alike (tolerance included).
    Returns:
        relation (mean hinge over triples, a contact triple's hinge times ``contact_weight``),
        collision (penetration summed over pairs, per object), room (mean over objects), size
        (mean over objects), floor (height of floor objects' bottoms above or below z = 0,
        summed, per object), all in metres.
    """
    zero = boxes.sum() * 0
    rel_t = triples[triples[:, 1] != _P[vocab.IN_ROOM]]
    relation = zero
    if len(rel_t):
        hinge = relation_violation(boxes, angle_bins, rel_t)
        if contact_weight != 1.0:
            contact = _CONTACT.to(rel_t.device)[rel_t[:, 1]]
            hinge = torch.where(contact, hinge * contact_weight, hinge)
        relation = hinge.mean()
    plan_only = None if on_floor is None else on_floor[pairs[:, 0]] & on_floor[pairs[:, 1]]
    unrelated = None
    clearance = 0.0
    if unrelated_factor != 1.0 or unrelated_clearance > 0:
        unrelated = ~related_pairs(pairs, triples, boxes.shape[0])
        clearance = unrelated.to(boxes.dtype) * unrelated_clearance  # (P,)
    pen = penetration(boxes, angle_bins, pairs, plan_only, clearance)
    if overlap_tolerance > 0:
        tolerated = torch.relu(pen - overlap_tolerance)
        pen = tolerated if unrelated is None else torch.where(unrelated, pen, tolerated)
    if unrelated is not None:
        pen = torch.where(unrelated, unrelated_factor * pen, pen)
    num_objects = max(1, int(objects.sum()))
    collision = (pen * ~allowed).sum() / num_objects
    floor = zero
    if on_floor is not None:
        floor = boxes[on_floor & objects, 2].abs().sum() / num_objects
    room = outside_room(boxes, angle_bins, room_size)[objects].mean()
    size = zero
    if log_sizes is not None:
        logsize, low, high = log_sizes
        size = (torch.relu(low - logsize) + torch.relu(logsize - high)).sum(1)[objects].mean()
    return relation, collision, room, size, floor


def ceiling_gap(boxes: torch.Tensor, room_size: torch.Tensor, hanging: torch.Tensor,
                objects: torch.Tensor) -> torch.Tensor:
    """How far the tops of the ``hanging`` boxes are from the ceiling, metres, summed and
    divided by the number of objects (as the floor term).

    Args:
        boxes: (N, 6) metric boxes; room_size: (N, 3) each box's room (metres).
        hanging: (N,) bool, the boxes whose top must be at the ceiling.
        objects: (N,) bool, object nodes (the divisor).
    """
    if boxes.shape[0] != room_size.shape[0] or hanging.shape != boxes.shape[:1]:
        raise ValueError(f"ceiling_gap: boxes (N, 6), room_size (N, 3) and hanging (N,), got "
                         f"{tuple(boxes.shape)}, {tuple(room_size.shape)}, "
                         f"{tuple(hanging.shape)}")
    num_objects = max(1, int(objects.sum()))
    rows = hanging & objects
    return (boxes[rows, 5] - room_size[rows, 2]).abs().sum() / num_objects


def back_gaps(boxes: torch.Tensor, room_size: torch.Tensor, sides: torch.Tensor) -> torch.Tensor:
    """(N,) signed metres from each box's back to the wall it faces away from (negative: into
    the wall). ``boxes (N, 6)`` metric canonical boxes, ``room_size (N, 3)``, ``sides (N,)``
    long: the quarter turn of each box's yaw (``round(bin / 6) % 4``; 0: back towards
    ``y = Y``, 1: ``x = 0``, 2: ``y = 0``, 3: ``x = X``), which also swaps its plan extents."""
    centre = (boxes[:, :2] + boxes[:, 3:5]) / 2  # (N, 2)
    half = (boxes[:, 3:5] - boxes[:, :2]) / 2  # (N, 2) canonical width / 2, depth / 2
    turned = sides % 2 == 1
    ext_x = torch.where(turned, half[:, 1], half[:, 0])
    ext_y = torch.where(turned, half[:, 0], half[:, 1])
    gaps = torch.stack([room_size[:, 1] - (centre[:, 1] + ext_y), centre[:, 0] - ext_x,
                        centre[:, 1] - ext_y, room_size[:, 0] - (centre[:, 0] + ext_x)], 1)
    return gaps.gather(1, sides.long().reshape(-1, 1)).squeeze(1)


def wall_gap(boxes: torch.Tensor, room_size: torch.Tensor, sides: torch.Tensor,
             backed: torch.Tensor, objects: torch.Tensor, reach: float = 0.0) -> torch.Tensor:
    """How far the backs of the ``backed`` boxes are from the wall behind them
    (:func:`back_gaps`, either way), metres, summed and divided by the number of objects (as the
    floor and ceiling terms).

    Args:
        boxes: (N, 6) metric boxes; room_size: (N, 3); sides: (N,) quarter turns of the yaws.
        backed: (N,) bool, the boxes whose back must be at a wall. objects: (N,) bool, object
            nodes (the divisor).
        reach: > 0: only boxes whose gap is under ``reach`` metres count (the others add
            nothing, and no gradient); 0: every backed box.
    """
    if not (boxes.shape[0] == room_size.shape[0] and sides.shape == backed.shape
            == boxes.shape[:1]):
        raise ValueError(f"wall_gap: boxes (N, 6), room_size (N, 3), sides (N,) and backed "
                         f"(N,), got {tuple(boxes.shape)}, {tuple(room_size.shape)}, "
                         f"{tuple(sides.shape)}, {tuple(backed.shape)}")
    num_objects = max(1, int(objects.sum()))
    rows = backed & objects
    gaps = back_gaps(boxes[rows], room_size[rows], sides[rows]).abs()
    if reach > 0:
        gaps = gaps[gaps.detach() < reach]
    return gaps.sum() / num_objects


def diversity_hinge(centres_a: torch.Tensor, centres_b: torch.Tensor, margin: float) -> torch.Tensor:
    """Mean of ``max(0, margin - |a - b|)`` over objects: how far two samples' plan centres
    ``(M, 2)`` (room-normalized, one row per object) fall short of ``margin`` apart. Zero
    when every object moved at least ``margin`` between the samples."""
    if centres_a.shape != centres_b.shape or centres_a.shape[-1] != 2:
        raise ValueError(f"diversity_hinge: centres must both be (M, 2), got "
                         f"{tuple(centres_a.shape)} and {tuple(centres_b.shape)}")
    if centres_a.shape[0] == 0:
        return centres_a.sum() * 0.0
    gap = torch.linalg.vector_norm(centres_a - centres_b, dim=-1)  # (M,)
    return torch.relu(margin - gap).mean()
