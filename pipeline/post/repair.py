"""Relation repair: nudge sampled boxes in plan until the graph's relations hold.

A decoder regresses every box on its own, so a relation the graph asks for can come out *almost*
right: a night stand 3 cm from the bed it should touch, a chair whose centre lies a few degrees
past the diagonal that separates "right of" from "in front of" (the rules of the paper's
supplementary Table 1 are hard thresholds, see :mod:`pipeline.relations`). Measured on 400
test graphs with the shipped checkpoint, after settling: 92.1 % of relations held; of the misses
about two thirds were a neighbouring direction (the centre just across a diagonal) and most of
the rest a touching pair a few centimetres apart, or a directional pair that touched.

:func:`repair_relations` fixes such near misses the way position-based dynamics resolves
constraints: a few Gauss-Seidel sweeps over the graph's relations; each violated relation moves
its two objects apart or together by the smallest plan translation that satisfies it (with a
small margin), shared between them by mobility (a large bed moves less than a stool):

* **directional** (left of, right of, behind, in front of): the centre offset is projected into
  the predicate's 90-degree sector; if the enlarged footprints still touch, the pair is pushed
  apart along the sector's axis until the gap exceeds the touch margin.
* **touching** (left/right/front/behind touching): the offset is projected into the sector, then
  the gap along the axis is closed to flush, and the footprints are slid to overlap across it.
* ``on``, ``inside`` and ``surrounding`` are left alone (``pipeline.settle`` handles "on").

Objects that stand on others move with their support as one rigid group (a lamp never leaves
its night stand), the groups are kept inside the room, and only plan positions change (sizes,
heights and rotations never). It is a post-process of :class:`pipeline.generator.sampling.LayoutGenerator`
(``repair_relations=True`` by default), reported separately from raw network accuracy by
``python -m pipeline evaluate``.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..graph import vocab
from ..data.layout import Layout, clip_boxes_to_room, footprint_bounds
from ..data.relations import RelationSettings, pair_predicates
from ..errors import InputError
from ..graph.scene_graph import SceneGraph
from .settle import align_carried_yaws, settle_supported_objects, support_edges, support_roots

# Sector axis (unit vector from the object's centre to the subject's) of each predicate, and
# whether the predicate needs the pair to touch.
_SECTORS = {
    "left of": ((-1.0, 0.0), False),
    "right of": ((1.0, 0.0), False),
    "behind": ((0.0, 1.0), False),
    "in front of": ((0.0, -1.0), False),
    # Touching names flip (relations.py): "i right touching j" = i stands left of j.
    "right touching": ((-1.0, 0.0), True),
    "left touching": ((1.0, 0.0), True),
    "front touching": ((0.0, 1.0), True),
    "behind touching": ((0.0, -1.0), True),
}


@dataclass(frozen=True)
class RepairSettings:
    """How :func:`repair_relations` nudges boxes.

    Members:
        max_sweeps: Gauss-Seidel sweeps over the relations at most (stops early when all
            repairable relations hold and nothing collides). In a crowded room relation fixes
            and collision pushes take turns for many sweeps before both settle: with 24 instead
            of 12, the shipped checkpoint's delivered layouts of the held-out hand-written
            graphs collide half as often (docs/model.md, thirteenth round), for about 25 ms
            more per 128 sampled layouts; 50 gain almost nothing more and cost 110 ms.
        sector_margin_m: the centre offset is put this far inside the predicate's sector (its
            along-axis part exceeds the perpendicular part by this much), so rounding does not
            flip it back.
        gap_margin_m: a directional pair is separated until its footprints are this much
            farther apart than the touch margin.
        relations: the rules relations are judged by (touch margin, "on" tolerance).
        resolve_collisions: also push apart (in plan, along the axis of least penetration)
            pairs whose boxes interpenetrate although the graph does not stack them (a night
            stand inside a wardrobe, a chair inside a desk); rugs and pairs the graph relates by
            on / inside / surrounding, and objects of one support group, may overlap.
        collision_margin_m: pushed-apart pairs end this far apart.
        collision_passes: push-apart passes per sweep once the relations hold.
        fix_relations: move the pairs of violated relations (False: only push colliding pairs
            apart; the repair's second candidate when fixing relations and resolving
            collisions together fails, see :func:`repair_relations_batch`).
    """

    max_sweeps: int = 24
    sector_margin_m: float = 0.02
    gap_margin_m: float = 0.01
    relations: RelationSettings = RelationSettings()
    resolve_collisions: bool = True
    collision_margin_m: float = 0.01
    collision_passes: int = 30
    fix_relations: bool = True

    def __post_init__(self):
        for name in ("max_sweeps", "collision_passes"):
            value = getattr(self, name)
            if type(value) is not int or value < 0:
                raise InputError(f"repair settings: {name} must be an integer >= 0, got "
                                 f"{value!r}")
        for name in ("sector_margin_m", "gap_margin_m", "collision_margin_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value) and value >= 0):
                raise InputError(f"repair settings: {name} must be a finite number >= 0 "
                                 f"(metres), got {value!r}")
        if not isinstance(self.relations, RelationSettings):
            raise InputError(f"repair settings: relations must be a RelationSettings, got "
                             f"{type(self.relations).__name__}")
        for name in ("resolve_collisions", "fix_relations"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"repair settings: {name} must be True or False, got "
                                 f"{getattr(self, name)!r}")


@dataclass(frozen=True)
class _GraphPlan:
    """What :func:`repair_relations` needs of a graph alone, computed once per graph (sampling
    repairs many layouts of one graph, and a batch holds 128 graphs).

    Members:
        subjects, objects, wanted: (T,) int64 subject, object and predicate of every relation.
        repairable: (T,) bool, the relations with a sector (directional and touching ones).
        edges: (T,) per relation ``(subject, object, axis, perpendicular, touching)`` with the
            axes as ``(x, y)`` floats, or None where it is not repairable.
        root: (O,) support root of each object, and as a list; members: each root's group,
            as lists.
        near: (P, 2) pairs ``i < j`` that must not interpenetrate (``_may_overlap`` is False).
    """

    subjects: np.ndarray
    objects: np.ndarray
    wanted: np.ndarray
    repairable: np.ndarray
    edges: tuple
    root: np.ndarray
    root_list: list
    members: tuple
    near: np.ndarray


@functools.lru_cache(maxsize=1024)
def _graph_plan(graph: SceneGraph) -> _GraphPlan:
    rel = graph.relations
    subjects = np.array([a for a, _, _ in rel], dtype=np.int64)
    objects = np.array([b for _, _, b in rel], dtype=np.int64)
    wanted = np.array([vocab.PREDICATE_INDEX[p] for _, p, _ in rel], dtype=np.int64)
    repairable = np.array([p in _SECTORS for _, p, _ in rel], dtype=bool)
    edges = []
    for a, p, b in rel:
        if p in _SECTORS:
            (ax, ay), touching = _SECTORS[p]
            # The perpendicular as the array code built it: np.array([-a[1], a[0]]).
            edges.append((a, b, (ax, ay), (-ay, ax), touching))
        else:
            edges.append(None)
    root = support_roots(graph)
    members = tuple(np.nonzero(root == r)[0].tolist() for r in range(graph.num_objects))
    iu, ju = np.triu_indices(graph.num_objects, 1)
    keep = ~_may_overlap(graph, root)[iu, ju]
    near = np.stack([iu[keep], ju[keep]], 1)
    for a in (subjects, objects, wanted, repairable, root, near):
        a.setflags(write=False)  # shared by every layout of the graph
    return _GraphPlan(subjects, objects, wanted, repairable, tuple(edges), root, root.tolist(),
                      members, near)


class _Groups:
    """Plan positions of one layout's rigid support groups while :func:`repair_relations` runs.

    The Gauss-Seidel loop moves one or two groups at a time, and on (2,) numpy arrays every
    step is mostly call overhead; so the footprint centres live here as Python floats. Python
    and numpy compute the same IEEE doubles, and every expression keeps the operation order of
    the array code it replaced (noted where it matters), so the results are bit for bit the
    same.

    Args:
        centre: (O, 2) footprint centres; half: (O, 2) footprint half extents (fixed).
        plan: the graph's :class:`_GraphPlan`. room: (2,) room size in plan.
        pinned: optional (O,) bool: objects that must not move; a support group with a pinned
            member stays where it is, and the other object of a pair takes the whole move.
    """

    def __init__(self, centre: np.ndarray, half: np.ndarray, plan: _GraphPlan, room: np.ndarray,
                 pinned: np.ndarray | None = None):
        self.root, self.members = plan.root_list, plan.members
        self.pinned_roots = frozenset() if pinned is None else frozenset(
            self.root[i] for i in np.flatnonzero(pinned).tolist())
        self.c = centre.tolist()  # [[x, y], ...], the state
        self.c0 = centre.tolist()  # the input's centres, for the group bounds
        self.half = half.tolist()
        self.room = room.tolist()
        self.bounds: dict[int, tuple] = {}  # group root -> (lo, hi) of its centre, on demand
        self.moves = 0  # move() calls so far
        self.clear_at = -1  # self.moves when push_apart last found nothing to push

    @property
    def moved(self) -> bool:
        return self.moves > 0

    def mobility(self, r: int) -> float:
        """How readily r's group moves: big furniture moves less; a pinned group not at all."""
        if r in self.pinned_roots:
            return 0.0
        h = self.half[r]
        return 1.0 / (4 * h[0] * h[1] + 0.1)

    def group_bounds(self, r: int) -> tuple[list, list]:
        """Room bounds ``([lo x, lo y], [hi x, hi y])`` of root r's centre such that every
        member's footprint stays inside: the max (min) over members of half - offset (room -
        half - offset), offsets taken in the input (a group moves rigidly)."""
        if r not in self.bounds and r in self.pinned_roots:
            self.bounds[r] = (list(self.c0[r]), list(self.c0[r]))
        if r not in self.bounds:
            h, c0, room = self.half, self.c0, self.room
            lo, hi = [], []
            for k in (0, 1):
                offsets = [(m, c0[m][k] - c0[r][k]) for m in self.members[r]]
                lo.append(max(h[m][k] - d for m, d in offsets))
                hi.append(min(room[k] - h[m][k] - d for m, d in offsets))
            self.bounds[r] = (lo, hi)
        return self.bounds[r]

    def array(self) -> np.ndarray:
        """(O, 2) current centres."""
        return np.array(self.c)

    def move(self, i: int, dx: float, dy: float) -> None:
        """Translate i's group by (dx, dy), clipped so the group stays in the room (a group
        wider than the room stays centred)."""
        self.moves += 1
        r = self.root[i]
        cr, (lo, hi) = self.c[r], self.group_bounds(r)
        tx, ty = cr[0] + dx, cr[1] + dy
        tx = min(max(tx, lo[0]), hi[0]) if lo[0] <= hi[0] else (lo[0] + hi[0]) / 2
        ty = min(max(ty, lo[1]), hi[1]) if lo[1] <= hi[1] else (lo[1] + hi[1]) / 2
        dx, dy = tx - cr[0], ty - cr[1]  # every member moves by target - centre[root]
        for m in self.members[r]:
            cm = self.c[m]
            cm[0] += dx
            cm[1] += dy

    def jump_to(self, centres: Sequence[Sequence[float]]) -> None:
        """Put every centre where a later pass of a cycle of pushes would have put it
        (:meth:`_Job._push_passes`); counts as a move."""
        self.c = [list(c) for c in centres]
        self.moves += 1

    def shift_pair(self, i: int, j: int, cx: float, cy: float) -> None:
        """Change the offset centre[i] - centre[j] by (cx, cy), shared by mobility; what a wall
        keeps one of them from taking, the other takes."""
        c, ri, rj = self.c, self.root[i], self.root[j]
        mi, mj = self.mobility(ri), self.mobility(rj)
        share = mi / (mi + mj) if mi + mj > 0 else 0.5
        bx, by = c[ri][0] - c[rj][0], c[ri][1] - c[rj][1]
        self.move(i, share * cx, share * cy)
        rest = -(1 - share)
        self.move(j, rest * cx, rest * cy)
        rx = cx - ((c[ri][0] - c[rj][0]) - bx)
        ry = cy - ((c[ri][1] - c[rj][1]) - by)
        if max(abs(rx), abs(ry)) > 1e-9:
            self.move(i, rx, ry)
            rx = cx - ((c[ri][0] - c[rj][0]) - bx)
            ry = cy - ((c[ri][1] - c[rj][1]) - by)
            self.move(j, -rx, -ry)

    def push_apart(self, pairs: np.ndarray, reach: np.ndarray, margin: float) -> int:
        """One pass over the interpenetrating ``pairs (P, 2)``; returns how many it moved.

        ``reach (P, 2)``: the pairs' summed half extents. A vectorized test first; only the
        (few) overlapping pairs are visited one by one, with their overlap recomputed since an
        earlier push may have moved them. Nothing moved since a pass that pushed nothing: no
        need to test again.
        """
        if not len(pairs) or self.clear_at == self.moves:
            return 0
        centre = self.array()
        overlap_all = reach - np.abs(centre[pairs[:, 0]] - centre[pairs[:, 1]])  # (P, 2)
        hit = (overlap_all > 0.005).all(1)
        c, h, moved = self.c, self.half, 0
        for i, j in pairs[hit].tolist():
            d = (c[i][0] - c[j][0], c[i][1] - c[j][1])
            overlap = (h[i][0] + h[j][0] - abs(d[0]), h[i][1] + h[j][1] - abs(d[1]))
            if overlap[0] <= 0.005 or overlap[1] <= 0.005:
                continue
            k = 0 if overlap[0] <= overlap[1] else 1  # the cheaper axis (np.argmin: first)
            sign = 1.0 if d[k] >= 0 else -1.0
            if d[k] == 0:
                sign = 1.0 if c[i][k] < self.room[k] / 2 else -1.0
            step = sign * (overlap[k] + margin)
            self.shift_pair(i, j, step if k == 0 else 0.0, step if k == 1 else 0.0)
            moved += 1
        if not moved:
            self.clear_at = self.moves
        return moved

    def fix(self, i: int, j: int, a: tuple, p: tuple, touching: bool, s: "RepairSettings") -> None:
        """Move i and j so that their violated relation of sector axis ``a`` (perpendicular
        ``p``) holds. The axes have components 0 and +-1, so the dot products below are exact
        and equal the array code's ``d @ a``."""
        c, h, margin = self.c, self.half, s.relations.touch_margin_m
        d = (c[i][0] - c[j][0], c[i][1] - c[j][1])
        u, w = d[0] * a[0] + d[1] * a[1], d[0] * p[0] + d[1] * p[1]
        # 1. into the sector: u >= |w| + margin (projection onto the wedge's boundary).
        need = s.sector_margin_m - (u - abs(w))
        if need > 0:
            sign = 1.0 if w >= 0 else -1.0
            half_need = need / 2
            self.shift_pair(i, j, half_need * (a[0] - sign * p[0]),
                            half_need * (a[1] - sign * p[1]))
            d = (c[i][0] - c[j][0], c[i][1] - c[j][1])
            u, w = d[0] * a[0] + d[1] * a[1], d[0] * p[0] + d[1] * p[1]
        sx, sy = h[i][0] + h[j][0], h[i][1] + h[j][1]
        ext_a = abs(a[0]) * sx + abs(a[1]) * sy  # centre distance at flush contact
        ext_p = abs(p[0]) * sx + abs(p[1]) * sy
        gap = u - ext_a  # footprint gap along the axis (< 0: overlapping)
        if not touching:
            # 2. apart: the enlarged footprints must not overlap along the axis.
            need = margin + s.gap_margin_m - gap
            if need > 0 and abs(w) < ext_p + margin:
                self.shift_pair(i, j, need * a[0], need * a[1])
        else:
            # 2. together: flush (gap 0) when farther apart than the margin allows.
            if gap > margin / 2:
                self.shift_pair(i, j, -gap * a[0], -gap * a[1])
            # 3. overlapping across the axis (with a little slack).
            w = (c[i][0] - c[j][0]) * p[0] + (c[i][1] - c[j][1]) * p[1]
            excess = abs(w) - (ext_p - s.gap_margin_m)
            if excess > 0:
                k = -float(np.sign(w)) * excess
                self.shift_pair(i, j, k * p[0], k * p[1])


class _Job:
    """One layout's repair between the batch-wide judgements of :func:`repair_relations_batch`.

    The relation rules are judged for all layouts of a batch in one vectorized call per sweep
    (:func:`_judge`); each sweep then fixes, one layout after the other, what that judgement
    found violated. Within a layout the order of fixes is that of a plain loop over its own
    sweeps, so the results are the same as repairing each layout on its own.
    """

    def __init__(self, boxes: np.ndarray, angle_bins: np.ndarray, graph: SceneGraph, room_size,
                 s: RepairSettings, pinned: np.ndarray | None = None):
        self.start = np.array(boxes, dtype=np.float64)  # (O, 6)
        self.pinned = None if pinned is None else np.asarray(pinned, bool)
        self.bins = np.asarray(angle_bins)  # (O,)
        n = graph.num_objects
        if self.start.shape != (n, 6) or self.bins.shape != (n,):
            raise ValueError(f"boxes must be ({n}, 6) and angle_bins ({n},) for this graph of "
                             f"{n} objects, got {self.start.shape} and {self.bins.shape}")
        if self.pinned is not None and self.pinned.shape != (n,):
            raise ValueError(f"pinned must be ({n},) for this graph, got {self.pinned.shape}")
        self.graph, self.room_size, self.s = graph, room_size, s
        self.plan = plan = _graph_plan(graph)
        self.collide = s.resolve_collisions and graph.num_objects > 1
        fixes = s.fix_relations and plan.repairable.any()
        self.trivial = not fixes and not self.collide  # nothing to repair
        self.stopped = False  # a sweep found nothing to do
        if self.trivial:
            return
        self.lo, self.hi = footprint_bounds(self.start, self.bins)  # (O, 2) each
        centre = (self.lo + self.hi) / 2  # (O, 2) footprint centres: what the rules compare
        self.half = (self.hi - self.lo) / 2  # (O, 2) fixed: rotations do not change
        self.groups = _Groups(centre, self.half, plan,
                              np.asarray(room_size, dtype=np.float64)[:2], self.pinned)
        self.near = plan.near[:0]
        if self.collide:
            z_lo, z_hi = self.start[:, 2], self.start[:, 5]
            iu, ju = plan.near[:, 0], plan.near[:, 1]
            z_overlap = np.minimum(z_hi[iu], z_hi[ju]) - np.maximum(z_lo[iu], z_lo[ju]) > 0.005
            self.near = plan.near[z_overlap]  # heights never change: only these can collide
        self.reach = self.half[self.near[:, 0]] + self.half[self.near[:, 1]]  # (P, 2)
        self.pred_start = self.pred = None  # (T,) predicates of the input, of the last sweep
        self.fresh = False  # self.pred is of the current centres

    def boxes(self) -> np.ndarray:
        """(O, 6) the input boxes translated to the current centres."""
        return _boxes_at(self.start, self.lo, self.hi, self.groups.array())

    def push_apart(self) -> int:
        if not self.collide:
            return 0
        moved = self.groups.push_apart(self.near, self.reach, self.s.collision_margin_m)
        self.fresh = self.fresh and not moved
        return moved

    def sweep(self, pred: np.ndarray) -> None:
        """One Gauss-Seidel sweep, given ``pred (T,)``, the predicates of :meth:`boxes`."""
        s, plan, groups = self.s, self.plan, self.groups
        self.pred, self.fresh = pred, True
        violated = np.flatnonzero(plan.repairable & (pred != plan.wanted)) if s.fix_relations \
            else plan.subjects[:0]
        if not len(violated):
            # Pushes ripple through chains (a stand between a wardrobe at the wall and the
            # bed): several cheap passes per sweep.
            self.stopped = not self._push_passes(s.collision_passes)
            return
        for t in violated.tolist():
            i, j, a, p, touching = plan.edges[t]
            if groups.root[i] == groups.root[j]:
                continue  # one rigid group: settle decides their arrangement
            groups.fix(i, j, a, p, touching, s)
        self.fresh = False
        self.push_apart()

    def _push_passes(self, passes: int) -> int:
        """Up to ``passes`` push-apart passes, stopping at one that pushes nothing; returns how
        many pushed.

        In a layout the pushes cannot clear (a chain of furniture longer than the room) the
        centres soon cycle exactly: pass after pass the same few states, a bed pushed against
        a wall and back. Once a state repeats, the rest of the passes would only go round that
        cycle, so the state they would end in is taken from it directly: the same floats as
        running them (tests/test_repair_exact.py), at a few passes' cost instead of 30.
        """
        groups = self.groups
        seen: dict[tuple, int] = {}  # state after a pass -> that pass's index
        history: list[tuple] = []  # history[p]: the centres after pass p
        for p in range(passes):
            if not self.push_apart():
                return p
            state = tuple(map(tuple, groups.c))
            if state in seen:
                first = seen[state]
                rest = passes - 1 - p  # passes still to run, each one step round the cycle
                groups.jump_to(history[first + rest % (p - first)])
                return passes
            seen[state] = p
            history.append(state)
        return passes

    def repaired(self) -> np.ndarray:
        return self.start if self.trivial else self.boxes()

    def colliding_pairs(self, boxes: np.ndarray) -> int:
        """How many of the pairs that must not interpenetrate do in ``boxes (O, 6)`` (this
        layout translated, or shrunk, in plan; the test :meth:`_Groups.push_apart` resolves)."""
        return len(self.colliding(boxes))

    def colliding(self, boxes: np.ndarray) -> np.ndarray:
        """(P', 2) the pairs of :meth:`colliding_pairs`."""
        if not self.collide or not len(self.near):
            return np.zeros((0, 2), dtype=np.int64)
        lo, hi = footprint_bounds(boxes, self.bins)
        centre, half = (lo + hi) / 2, (hi - lo) / 2  # (O, 2) each
        i, j = self.near[:, 0], self.near[:, 1]
        overlap = half[i] + half[j] - np.abs(centre[i] - centre[j])  # (P, 2)
        return self.near[(overlap > 0.005).all(1)]


def colliding_pairs(boxes: np.ndarray, angle_bins: np.ndarray, near: np.ndarray) -> np.ndarray:
    """The pairs of ``near (P, 2)`` (pairs that must not interpenetrate, ``_GraphPlan.near``)
    whose boxes ``(O, 6)`` overlap by more than 5 mm in height and on both plan axes of their
    footprints: (P', 2), the test the repair resolves (``_Job.colliding``)."""
    if not len(near):
        return np.zeros((0, 2), dtype=np.int64)
    boxes = np.asarray(boxes, dtype=np.float64)
    i, j = near[:, 0], near[:, 1]
    z_overlap = np.minimum(boxes[i, 5], boxes[j, 5]) - np.maximum(boxes[i, 2], boxes[j, 2])
    lo, hi = footprint_bounds(boxes, angle_bins)
    centre, half = (lo + hi) / 2, (hi - lo) / 2  # (O, 2) each
    overlap = half[i] + half[j] - np.abs(centre[i] - centre[j])  # (P, 2)
    return near[(z_overlap > 0.005) & (overlap > 0.005).all(1)]


def _judge(jobs: Sequence[_Job], boxes: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Predicates ``(T_k,)`` of every job's relations in its ``boxes[k] (O_k, 6)``: one
    :func:`pair_predicates` call on all of them (it works pair by pair)."""
    if not jobs:
        return []
    offsets = np.cumsum([0] + [len(b) for b in boxes[:-1]]).tolist()
    pred = pair_predicates(np.concatenate(boxes), np.concatenate([j.bins for j in jobs]),
                           np.concatenate([j.plan.subjects + o for j, o in zip(jobs, offsets)]),
                           np.concatenate([j.plan.objects + o for j, o in zip(jobs, offsets)]),
                           jobs[0].s.relations)
    ends = np.cumsum([len(j.plan.subjects) for j in jobs]).tolist()
    return [pred[e - len(j.plan.subjects):e] for j, e in zip(jobs, ends)]


def repair_relations(boxes: np.ndarray, angle_bins: np.ndarray, graph: SceneGraph,
                     room_size, settings: RepairSettings | None = None, *,
                     pinned: np.ndarray | None = None) -> np.ndarray:
    """Boxes (O, 6) in metres translated in plan so that more of ``graph``'s relations hold.

    Args:
        boxes: (O, 6) metric boxes [min xyz, max xyz] (unrotated extents at their positions).
        angle_bins: (O,) yaw bins (fixed).
        graph: the scene graph the boxes were generated for (O objects).
        room_size: (3,) metres; every support group stays inside ``[0, X] x [0, Y]``.
        pinned: optional (O,) bool: objects that stay where they are (with their support
            groups); their partners take the whole of each move (the fitted start of
            refinement pins what the target shows and places the rest around it).
    Returns:
        A new (O, 6) array; the input is not modified. Relations that already hold are only
        disturbed when repairing a neighbouring one needs it; the result never has fewer
        satisfied relations than the input (if a repair made things worse, the input is
        returned unchanged). A layout whose relations hold and whose boxes do not collide
        comes back as it is after one judgement and one collision test.
    """
    return repair_relations_batch([boxes], [angle_bins], [graph], [room_size], settings,
                                  pinned=None if pinned is None else [pinned])[0]


def repair_relations_batch(boxes: Sequence[np.ndarray], angle_bins: Sequence[np.ndarray],
                           graphs: Sequence[SceneGraph], room_sizes,
                           settings: RepairSettings | None = None, *,
                           pinned: Sequence[np.ndarray | None] | None = None,
                           size_floor: np.ndarray | None = None) -> list[np.ndarray]:
    """:func:`repair_relations` of many layouts (``boxes[k] (O_k, 6)``, ``angle_bins[k]
    (O_k,)``, ``graphs[k]``, ``room_sizes[k] (3,)``, ``pinned[k] (O_k,)`` or None), the same
    arrays as one call each; the relation rules are judged for all layouts together, once per
    sweep.

    ``size_floor``: optional ``(num_classes, 2)`` local width and depth (metres) per class of
    :data:`pipeline.graph.vocab.OBJECT_CLASSES`, no smaller than the class's plausible range.
    A layout that still collides after the repair is repaired once more from its input with the
    colliding objects and their related partners made no larger in plan than that
    (:func:`_shrink_where_crowded`): a chain of wardrobe, night stand, bed and night stand
    that is longer than a narrow room is can only be resolved by smaller furniture. A layout
    free of collisions that misses directional or touching relations is repaired once more
    with the objects of those relations made so (kept when it holds more and breaks none).
    """
    s = settings or RepairSettings()
    pins = [None] * len(boxes) if pinned is None else list(pinned)
    jobs = [_Job(b, a, g, r, s, p) for b, a, g, r, p in zip(boxes, angle_bins, graphs,
                                                             room_sizes, pins, strict=True)]
    active = [j for j in jobs if not j.trivial]
    # Sweeps: judge with the exact rules on the current boxes, fix what fails. At the first
    # sweep the boxes are the input's (translated by zero), so the input's predicates serve.
    for job, pred in zip(active, _judge(active, [j.start for j in active])):
        job.pred_start = pred
    for sweep in range(s.max_sweeps):
        if not active:
            break
        preds = ([j.pred_start for j in active] if sweep == 0
                 else _judge(active, [j.boxes() for j in active]))
        for job, pred in zip(active, preds):
            job.sweep(pred)
        active = [j for j in active if not j.stopped]

    # Judge the results: nothing moved -> the input's predicates; judged on exactly these
    # centres in the last sweep -> those; else anew.
    done = [j for j in jobs if not j.trivial]
    stale = [j for j in done if j.groups.moved and not j.fresh]
    after = {id(j): p for j, p in zip(stale, _judge(stale, [j.boxes() for j in stale]))}
    out: list[np.ndarray | None] = [j.repaired() for j in jobs]
    fallback, kept = [], {}  # kept: job index -> relations held (T,) by out[k]
    for k, job in enumerate(jobs):
        if job.trivial:
            continue
        before = job.pred_start == job.plan.wanted
        if not job.groups.moved:
            held = before
        else:
            held = after.get(id(job), job.pred) == job.plan.wanted
        if job.collide:
            # Keep the result when it breaks no relation that held, is no worse overall and
            # leaves no collision; otherwise compare it with the other candidates below.
            if _keeps_what_held(held, before):
                kept[k] = held
                if job.colliding_pairs(out[k]) == 0:
                    continue
            fallback.append(k)
        elif held.sum() < before.sum():
            out[k] = job.start
    if fallback:
        # Candidates, kept when they break no relation that held: the result above, the
        # relations repaired alone, and (when this call fixes relations) the collisions
        # resolved alone, from the input and from the relations-only result: relation fixes
        # and collision pushes can fight, in a crowded room, until the sweeps run out. The one
        # with fewer colliding pairs wins (a wardrobe inside the desk is worse than a missed
        # "left of"), then the one with more relations held, then the earlier one; the input
        # when none is kept.
        args = ([jobs[k].start for k in fallback], [jobs[k].bins for k in fallback],
                [jobs[k].graph for k in fallback], [jobs[k].room_size for k in fallback])
        pins = [jobs[k].pinned for k in fallback]
        relations_only = repair_relations_batch(
            *args, dataclasses.replace(s, resolve_collisions=False), pinned=pins)
        candidates = [relations_only]
        if s.fix_relations:
            # Without relation fixes a sweep is only push passes: two sweeps of them are plenty
            # (a layout they cannot clear is infeasible by translation, and would spend every
            # sweep on it).
            pushes = dataclasses.replace(s, fix_relations=False, max_sweeps=min(s.max_sweeps, 2))
            candidates.append(repair_relations_batch(*args, pushes, pinned=pins))
            # ... and the collisions resolved after the relations were repaired alone.
            candidates.append(repair_relations_batch(relations_only, *args[1:], pushes,
                                                     pinned=pins))
        preds = [_judge([jobs[k] for k in fallback], c) for c in candidates]
        for n, k in enumerate(fallback):
            job = jobs[k]
            boxes = ([out[k]] if k in kept else []) + [c[n] for c in candidates]
            held = ([kept[k]] if k in kept else []) + [p[n] == job.plan.wanted for p in preds]
            best = _least_colliding(job, job.pred_start == job.plan.wanted, boxes, held)
            out[k] = job.start if best is None else best
    if size_floor is not None:
        out = _shrink_where_crowded(jobs, out, s, size_floor)
    return out


def _shrink_where_crowded(jobs: Sequence[_Job], out: list[np.ndarray], s: RepairSettings,
                          size_floor: np.ndarray) -> list[np.ndarray]:
    """``out`` with every layout that still collides replaced by a repair of its input with
    smaller furniture, when that collides less and keeps every relation that held; and every
    layout free of collisions that misses a directional or touching relation replaced so too,
    when that collides nowhere, keeps every relation ``out`` holds and holds more.

    Shrunk are, in a colliding layout, the objects of the colliding pairs and their partners in
    the graph's directional and touching relations (what a crowded chain is made of); in a
    layout that misses relations, the objects of those relations (a rug in front of the bed
    with a TV stand in front of it, in a room 4.4 m deep: bed, rug and stand are 4.35 m, and
    both gaps cannot open). Of those, the ones that stand on the floor and are not pinned,
    each to at most ``size_floor (num_classes, 2)`` in local width and depth about its centre;
    heights and rotations stay, and what stands on a shrunk support is settled back onto it
    before the repair. Sizes the model chose stay whenever the translation-only repair
    resolves the layout.
    """
    floor = np.asarray(size_floor, dtype=np.float64)
    if floor.shape != (len(vocab.OBJECT_CLASSES), 2):
        raise ValueError(f"size_floor must be ({len(vocab.OBJECT_CLASSES)}, 2), got "
                         f"{floor.shape}")
    crowded, starts = [], []
    colliding = {k: job.colliding(out[k]) for k, job in enumerate(jobs) if not job.trivial}
    # Layouts free of collisions: the relations each holds now (T,), judged in one call, and
    # the directional and touching ones it misses.
    free = [k for k, pairs in colliding.items()
            if s.fix_relations and not len(pairs) and jobs[k].plan.repairable.any()]
    free_held, missed = {}, {}
    for k, p in zip(free, _judge([jobs[k] for k in free], [out[k] for k in free])):
        held = p == jobs[k].plan.wanted
        failed = np.flatnonzero(jobs[k].plan.repairable & ~held)
        if len(failed):
            free_held[k], missed[k] = held, failed
    for k, job in enumerate(jobs):
        if job.trivial:
            continue
        pairs = colliding[k]
        if not len(pairs):
            if k not in missed:
                continue
            chosen = set(job.plan.subjects[missed[k]].tolist()) | \
                set(job.plan.objects[missed[k]].tolist())
        else:
            hit = set(pairs.ravel().tolist())
            chosen = set(hit)
            for t in np.flatnonzero(job.plan.repairable).tolist():
                a, b = int(job.plan.subjects[t]), int(job.plan.objects[t])
                if a in hit or b in hit:
                    chosen.update((a, b))
        start = job.start.copy()
        for i in sorted(chosen):
            if job.plan.root_list[i] != i or (job.pinned is not None and job.pinned[i]):
                continue
            cap = floor[vocab.CLASS_INDEX[job.graph.objects[i].cls]]  # (2,)
            centre = (start[i, :2] + start[i, 3:5]) / 2
            half = np.minimum(start[i, 3:5] - start[i, :2], cap) / 2
            start[i, :2], start[i, 3:5] = centre - half, centre + half
        if not np.array_equal(start, job.start):
            if support_edges(job.graph):  # what stands on a shrunk support, back onto it
                start = settle_supported_objects(start, job.bins, job.graph)
            crowded.append(k)
            starts.append(start)
    if not crowded:
        return out
    again = repair_relations_batch(starts, [jobs[k].bins for k in crowded],
                                   [jobs[k].graph for k in crowded],
                                   [jobs[k].room_size for k in crowded], s,
                                   pinned=[jobs[k].pinned for k in crowded])
    out = list(out)
    for k, boxes, pred in zip(crowded, again, _judge([jobs[k] for k in crowded], again)):
        job = jobs[k]
        if k in free_held:  # shrunk for relations
            held = pred == job.plan.wanted
            if (held.sum() > free_held[k].sum() and _keeps_what_held(held, free_held[k])
                    and job.colliding_pairs(boxes) == 0):
                out[k] = boxes
            continue
        best = _least_colliding(job, job.pred_start == job.plan.wanted, [boxes],
                                [pred == job.plan.wanted], job.colliding_pairs(out[k]))
        if best is not None:
            out[k] = best
    return out


def _least_colliding(job: _Job, before: np.ndarray, boxes: Sequence[np.ndarray],
                     held: Sequence[np.ndarray], fewer_than: int | None = None
                     ) -> np.ndarray | None:
    """Of the candidate ``boxes[i] (O, 6)`` of ``job``'s layout, whose relations hold as
    ``held[i] (T,)``, those that keep every relation holding ``before (T,)`` (and, with
    ``fewer_than``, have fewer colliding pairs than that): the one with the fewest colliding
    pairs, then the most relations held, then the earliest; None when no candidate qualifies.
    A wardrobe inside the desk is worse than a missed "left of"."""
    best = None  # (colliding pairs, -relations held, index, boxes)
    for i, (b, h) in enumerate(zip(boxes, held)):
        if not _keeps_what_held(h, before):
            continue
        pairs = job.colliding_pairs(b)
        if fewer_than is not None and pairs >= fewer_than:
            continue
        if best is None or (pairs, -int(h.sum()), i) < best[:3]:
            best = (pairs, -int(h.sum()), i, b)
    return None if best is None else best[3]


def _keeps_what_held(held: np.ndarray, before: np.ndarray) -> bool:
    """Whether relations holding as ``held (T,)`` keep every one that held ``before (T,)``, and
    so are no fewer."""
    return bool(np.all(held | ~before) and held.sum() >= before.sum())


def _may_overlap(graph: SceneGraph, root: np.ndarray) -> np.ndarray:
    """(O, O) bool: pairs allowed to interpenetrate (see :class:`RepairSettings`)."""
    n = graph.num_objects
    ok = root[:, None] == root[None, :]
    for a, p, b in graph.relations:
        if p in ("on", "inside", "surrounding"):
            ok[a, b] = ok[b, a] = True
    rug = np.array([o.cls == "rug" for o in graph.objects])
    ok |= rug[:, None] | rug[None, :]
    return ok | np.eye(n, dtype=bool)


def _boxes_at(start: np.ndarray, lo: np.ndarray, hi: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """``start`` boxes translated in plan so their footprint centres are ``centre``."""
    shift = centre - (lo + hi) / 2  # (O, 2)
    out = start.copy()
    out[:, 0:2] += shift
    out[:, 3:5] += shift
    return out


def post_process_boxes(boxes: np.ndarray, angle_bins: np.ndarray, graph: SceneGraph, room_size,
                       *, repair: bool = True, settle: bool = True) -> np.ndarray:
    """``LayoutGenerator.sample``'s post-processing of metric boxes (O, 6) that fit the room:
    standing objects set down on the floor and carried ones onto their supports (with
    ``settle``), the relation repair, then objects settled onto their supports again
    (:mod:`pipeline.post.settle`), the last two each after a clip into the room (supports must be in their final place before objects settle on
    them: clipping after would move a support without what stands on it). A new array."""
    return post_process_batch(boxes, angle_bins, [graph], [room_size], repair=repair,
                              settle=settle)


def post_process_batch(boxes: np.ndarray, angle_bins: np.ndarray, graphs: Sequence[SceneGraph],
                       room_sizes, *, repair: bool = True, settle: bool = True,
                       size_floor: np.ndarray | None = None) -> np.ndarray:
    """:func:`post_process_boxes` of many layouts at once, row for row the same numbers.

    Args:
        boxes: (M, 6) metric boxes of all layouts, graph after graph (M = sum of O_g), fitting
            their rooms. angle_bins: (M,) yaw bins.
        graphs: the G scene graphs, in order. room_sizes: (G, 3) metres.
        size_floor: optional (num_classes, 2) plan sizes the repair may shrink furniture of a
            layout it cannot otherwise free of collisions to (:func:`repair_relations_batch`).
    Returns:
        A new (M, 6) float64 array. The clips work row by row, so they run once for the whole
        batch (with each row's room); the repair judges all layouts together
        (:func:`repair_relations_batch`), and settle runs per layout, only for graphs that
        stand something on something.
    """
    counts = [g.num_objects for g in graphs]
    bins = np.asarray(angle_bins)
    out = np.array(boxes, dtype=np.float64).reshape(-1, 6)
    if out.shape[0] != sum(counts) or bins.shape != (out.shape[0],):
        raise ValueError(f"boxes must be ({sum(counts)}, 6) and angle_bins ({sum(counts)},) for "
                         f"these graphs, got {out.shape} and {bins.shape}")
    if not graphs:
        return out
    room = np.repeat(np.asarray(room_sizes, dtype=np.float64).reshape(-1, 3), counts, axis=0)
    spans = [(e - n, e) for n, e in zip(counts, np.cumsum(counts).tolist())]
    if settle:
        # Standing objects go down to the floor first (and hanging lamps up to the ceiling):
        # the collisions a lifted bed hides must be there for the repair to resolve them.
        # Objects the graph stands on others are set onto them too, so that a lamp
        # overhanging its night stand does not make the repair push the stand (the lamp's
        # rigid group) away from the bed it must touch.
        from .settle import ground_standing_objects

        ceilings = np.asarray(room_sizes, dtype=np.float64).reshape(-1, 3)[:, 2].tolist()
        for g, (a, e), ceiling in zip(graphs, spans, ceilings):
            out[a:e] = ground_standing_objects(out[a:e], g, ceiling=ceiling)
            if repair and support_edges(g):
                out[a:e] = settle_supported_objects(out[a:e], bins[a:e], g)
    if repair:
        out = clip_boxes_to_room(out, bins, room)
        out = np.concatenate(repair_relations_batch([out[a:e] for a, e in spans],
                                                    [bins[a:e] for a, e in spans], graphs,
                                                    list(room_sizes), size_floor=size_floor))
    if settle:
        out = clip_boxes_to_room(out, bins, room)
        for g, (a, e) in zip(graphs, spans):
            if support_edges(g):
                out[a:e] = settle_supported_objects(out[a:e], bins[a:e], g)
    return out

def post_process_turning(boxes: np.ndarray, angle_bins: np.ndarray, graphs: Sequence[SceneGraph],
                         room_sizes, *, settle: bool = True,
                         size_floor: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`post_process_batch` (with the repair) that may also turn furniture by 90 degrees:
    ``(boxes (M, 6), angle_bins (M,))``, both new arrays.

    A layout still colliding after :func:`post_process_batch` is processed once more from the
    same input with its colliding, elongated floor-standing objects turned a quarter (two
    single beds laid across a 3 m room with a night stand between them are 4.5 m of furniture
    in a row; side by side, 2.6 m). Each turns the way that puts its back nearer a wall. The
    turned layout is post-processed twice (the second pass from the first's result, which
    closes near misses the first left while it freed the room); the better of the two (fewer
    colliding pairs, then more relations held) replaces the first result when it has fewer
    colliding pairs and keeps every relation the first holds. Arguments as
    :func:`post_process_batch`.

    A layout free of collisions whose directional or touching relations do not all hold is
    tried the same way with the elongated objects of those relations turned: two single beds
    the graph puts side by side ("right of"), laid across a 3.2 m room, are 3.9 m of beds in
    a row, and the repair can only separate them front to back. That result replaces the
    first when it collides no more, keeps every relation the first holds, holds more, and
    shrinks no object below ``size_floor`` (nothing at all without one).
    """
    bins = np.asarray(angle_bins)
    out = post_process_batch(boxes, bins, graphs, room_sizes, settle=settle,
                             size_floor=size_floor)
    bins = bins.copy()
    counts = [g.num_objects for g in graphs]
    spans = [(e - n, e) for n, e in zip(counts, np.cumsum(counts).tolist())]
    rooms = np.asarray(room_sizes, dtype=np.float64).reshape(-1, 3)
    firsts = [_Job(out[a:e], bins[a:e], g, rooms[k], RepairSettings())
              for k, (g, (a, e)) in enumerate(zip(graphs, spans))]
    judged = [k for k, job in enumerate(firsts) if len(job.plan.subjects)]
    preds = dict(zip(judged, _judge([firsts[k] for k in judged],
                                    [out[slice(*spans[k])] for k in judged])))
    todo = []  # (layout index, turned bins, its colliding pairs now, its relations held now)
    for k, (g, (a, e)) in enumerate(zip(graphs, spans)):
        first = firsts[k]
        held = preds[k] == first.plan.wanted if k in preds else np.zeros(0, bool)
        pairs = first.colliding(out[a:e])
        if len(pairs):
            chosen = np.unique(pairs)
        else:  # no collision: the objects of the directional / touching relations that fail
            failed = np.flatnonzero(first.plan.repairable & ~held)
            if not len(failed):
                continue
            chosen = np.unique(np.concatenate([first.plan.subjects[failed],
                                               first.plan.objects[failed]]))
        turned = _turned_bins(out[a:e], bins[a:e], g, rooms[k], chosen)
        if turned is not None:
            todo.append((k, turned, len(pairs), held))
    if not todo:
        return out, bins
    inputs = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    turned_bins = np.concatenate([t[1] for t in todo])
    turned_graphs, turned_rooms = [graphs[t[0]] for t in todo], rooms[[t[0] for t in todo]]
    once = post_process_batch(np.concatenate([inputs[slice(*spans[t[0]])] for t in todo]),
                              turned_bins, turned_graphs, turned_rooms, settle=settle,
                              size_floor=size_floor)
    # From the turned input the repair frees the room first; a relation it then left a few
    # centimetres short (a night stand between two beds, flush with one of them) a second pass
    # from that result closes.
    twice = post_process_batch(once, turned_bins, turned_graphs, turned_rooms, settle=settle,
                               size_floor=size_floor)
    row = 0
    for k, turned, pairs_first, held_first in todo:
        (a, e), g = spans[k], graphs[k]
        rows = slice(row, row + e - a)
        row += e - a
        job = _Job(once[rows], turned, g, rooms[k], RepairSettings())
        candidates = [once[rows], twice[rows]]
        held = [p == job.plan.wanted for p in _judge([job, job], candidates)]
        if pairs_first:
            best = _least_colliding(job, held_first, candidates, held, pairs_first)
        else:  # turned for relations: no collision, every relation that held, and more,
            # with no object shrunk below its class's floor (a turned wardrobe too long for
            # the room's depth is clipped to fit: a worse layout than a missed "left of")
            floor = _plan_floor(g, out[a:e], size_floor)
            best = next((b for b, h in sorted(zip(candidates, held), key=lambda c: -c[1].sum())
                         if h.sum() > held_first.sum() and _keeps_what_held(h, held_first)
                         and job.colliding_pairs(b) == 0
                         and np.all(b[:, 3:5] - b[:, :2] >= floor - 1e-9)), None)
        if best is not None:
            out[a:e], bins[a:e] = best, turned
    return out, bins


def _plan_floor(graph: SceneGraph, boxes: np.ndarray, size_floor: np.ndarray | None
                ) -> np.ndarray:
    """(O, 2) the smallest local width and depth each object of ``boxes (O, 6)`` may be given:
    its size there, or the class's ``size_floor`` where that is smaller (None: no shrinking)."""
    sizes = boxes[:, 3:5] - boxes[:, :2]
    if size_floor is None:
        return sizes
    cap = np.asarray(size_floor, dtype=np.float64)[
        [vocab.CLASS_INDEX[o.cls] for o in graph.objects]]  # (O, 2)
    return np.minimum(sizes, cap)


def _turned_bins(boxes: np.ndarray, bins: np.ndarray, graph: SceneGraph, room_size,
                 chosen: np.ndarray) -> np.ndarray | None:
    """``bins (O,)`` with the objects of ``chosen`` that stand on the floor, are not rugs and are
    elongated in plan (one side at least 1.3 times the other) turned by 90 degrees, each the way
    whose back (canonical front -Y, yawed: ``(sin, -cos)``) meets a wall sooner, and what stands
    on each turned by as much (a television stays parallel to its stand); None when no object
    qualifies."""
    root = _graph_plan(graph).root_list
    quarter = vocab.NUM_ANGLE_BINS // 4
    out = np.array(bins, copy=True)
    for i in np.asarray(chosen).tolist():
        w, d = boxes[i, 3] - boxes[i, 0], boxes[i, 4] - boxes[i, 1]
        if root[i] != i or graph.objects[i].cls == "rug" or max(w, d) < 1.3 * min(w, d):
            continue
        centre = (boxes[i, :2] + boxes[i, 3:5]) / 2
        best = None
        for b in ((bins[i] + quarter) % vocab.NUM_ANGLE_BINS,
                  (bins[i] - quarter) % vocab.NUM_ANGLE_BINS):
            yaw = b * 2 * math.pi / vocab.NUM_ANGLE_BINS
            back = (-math.sin(yaw), math.cos(yaw))
            reach = min(((room_size[k] - centre[k]) / v if v > 0 else -centre[k] / v)
                        for k, v in enumerate(back) if abs(v) > 1e-6)
            if best is None or reach < best[0]:
                best = (reach, b)
        out[i] = best[1]
        for m in _graph_plan(graph).members[i]:  # what stands on it turns with it
            if m != i:
                out[m] = (bins[m] + best[1] - bins[i]) % vocab.NUM_ANGLE_BINS
    return None if np.array_equal(out, bins) else out


def repair_layout(layout: Layout, graph: SceneGraph) -> Layout:
    """A new Layout: ``layout``'s boxes through :func:`post_process_boxes` and kept in the room,
    for layouts made another way than by sampling (e.g. refined ones); carried objects first
    turned parallel to their supports where they fit better so
    (:func:`pipeline.post.settle.align_carried_yaws`)."""
    bins = align_carried_yaws(layout.boxes, layout.angle_bins, graph)
    boxes = post_process_boxes(layout.boxes, bins, graph, layout.room_size)
    return Layout.from_arrays(layout.room_size, layout.classes, boxes, bins,
                              [o.attribute for o in graph.objects], clip_to_room=True)
