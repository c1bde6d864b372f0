"""Wall furniture set back against the wall behind it, where that move breaks nothing.

In every training room a bed, wardrobe, desk or sofa stands with its back at a wall (the
classes of :data:`pipeline.graph.vocab.WALL_CLASSES`); a sampled one often stops short of it,
half a metre out in the room, which reads as furniture left where the movers put it down. This
pass, the last of the delivered post-processing, slides such an object straight back (along
the direction its back faces, the yaw rounded to a wall), rigidly with everything the graph
joins to it by contact or support, transitively (a bed with the night stands touching it and
the lamps on them), until its back or the first of them meets a wall. Where that breaks
something, an object joined to something larger slides with only what stands on it (a night
stand along its bed, back to the wall); a bed never slides away from its night stands, which
would leave them touching its foot.

A move is kept only if it breaks nothing: every object stays inside the room, every relation
of the graph that held still holds, and the slide passes through nothing it must not
interpenetrate (the repair's rule, :func:`pipeline.post.repair.colliding_pairs`, applied to
the footprint swept on the way: a desk never jumps across the room past the bed). Otherwise
the object stays where it was. The raw decoder output never passes here
(``sln sample --raw``); evaluation tables report the model's own "at wall" beside the
delivered one.

A batch of layouts is processed in rounds, one candidate of every layout per round, so each
test is one vectorized call over the whole batch (128 layouts in a few tens of milliseconds);
within a layout the candidates still go one after the other, each seeing the moves before it,
so a layout comes out as it would alone.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..data.layout import footprint_bounds
from ..data.relations import pair_predicates
from ..graph import vocab
from ..graph.scene_graph import SceneGraph
from .repair import _graph_plan

# Relations that put two objects in contact: when one moves to the wall the other may come along.
_JOINING = frozenset({"left touching", "right touching", "front touching", "behind touching",
                      "on"})
AT_WALL_TOLERANCE_M = 0.05  # a back this close to the wall is already there (metrics.backs_to_wall)
_OVERLAP_M = 0.005  # the repair's test: deeper than this in height and on both plan axes collides
_QUARTER = vocab.NUM_ANGLE_BINS // 4
# The unit plan direction each rounded yaw turns the back to: bins 0, 6, 12, 18 -> +Y, -X, -Y, +X.
_BACK = np.array([[0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [1.0, 0.0]])


@dataclass(frozen=True)
class _WallPlan:
    """What the pass needs of a graph alone (cached per graph).

    Members:
        wall: (O,) bool, wall furniture standing on the floor or on nothing of the graph
            (a support root), the objects that may be slid.
        alone: per object, itself and what stands on it (its support group).
        joined: per object, every object the graph joins to it by contact or support,
            transitively, with their support groups.
        subjects, objects, wanted, near: the repair's (``_GraphPlan``).
    """

    wall: np.ndarray
    alone: tuple
    joined: tuple
    subjects: np.ndarray
    objects: np.ndarray
    wanted: np.ndarray
    near: np.ndarray


@functools.lru_cache(maxsize=1024)
def _wall_plan(graph: SceneGraph) -> _WallPlan:
    plan = _graph_plan(graph)
    n = graph.num_objects
    links: dict[int, set[int]] = {}
    for a, p, b in graph.relations:
        if p in _JOINING:
            links.setdefault(a, set()).add(b)
            links.setdefault(b, set()).add(a)
    joined = []
    for start in range(n):
        seen, todo = {start}, [start]
        while todo:
            for other in links.get(todo.pop(), ()):
                if other not in seen:
                    seen.add(other)
                    todo.append(other)
        joined.append(np.array(sorted({m for j in seen for m in plan.members[plan.root_list[j]]}),
                               dtype=np.int64))
    wall = np.array([o.cls in vocab.WALL_CLASSES and plan.root_list[i] == i
                     for i, o in enumerate(graph.objects)], dtype=bool)
    alone = tuple(np.array(plan.members[i], dtype=np.int64) for i in range(n))
    return _WallPlan(wall, alone, tuple(joined), plan.subjects, plan.objects, plan.wanted,
                     plan.near)


def _sides(bins: np.ndarray) -> np.ndarray:
    """(O,) each yaw rounded to a quarter turn, 0..3: the row of ``_BACK`` its back faces."""
    return np.rint(np.asarray(bins) / _QUARTER).astype(np.int64) % 4


def _back_gaps(lo: np.ndarray, hi: np.ndarray, bins: np.ndarray, rooms: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Each object's gap (O,) from the back of its footprint (``lo, hi (O, 2)``) to the wall
    behind it in its room (``rooms (O, 3)``), and the unit direction (O, 2) its back faces."""
    side = _sides(bins)
    gap = np.select([side == 0, side == 1, side == 2],
                    [rooms[:, 1] - hi[:, 1], lo[:, 0], lo[:, 1]], rooms[:, 0] - hi[:, 0])
    return gap, _BACK[side]


def backs_to_walls(boxes: np.ndarray, angle_bins: np.ndarray, graph: SceneGraph, room_size,
                   tolerance_m: float = AT_WALL_TOLERANCE_M) -> np.ndarray:
    """``boxes (O, 6)`` (metres, inside the room) with wall furniture slid back to its wall
    where the move breaks nothing (module docstring): a new array. Objects are tried largest
    footprint first, so a bed goes to its wall (with its night stands) before they are tried."""
    return backs_to_walls_batch(boxes, angle_bins, [graph], [room_size], tolerance_m)


def backs_to_walls_batch(boxes: np.ndarray, angle_bins: np.ndarray, graphs: Sequence[SceneGraph],
                         room_sizes, tolerance_m: float = AT_WALL_TOLERANCE_M) -> np.ndarray:
    """:func:`backs_to_walls` of many layouts: ``boxes (M, 6)`` and ``angle_bins (M,)`` graph
    after graph, ``room_sizes`` one per graph. A new array."""
    out = np.array(boxes, dtype=np.float64).reshape(-1, 6)
    bins = np.asarray(angle_bins).reshape(-1)
    counts = [g.num_objects for g in graphs]
    if len(out) != sum(counts) or len(bins) != len(out):
        raise ValueError(f"boxes must be ({sum(counts)}, 6) and angle_bins ({sum(counts)},) for "
                         f"these graphs, got {out.shape} and {bins.shape}")
    if not len(out):
        return out
    starts = np.cumsum([0] + counts[:-1])
    rooms = np.asarray(room_sizes, dtype=np.float64).reshape(-1, 3)
    row_rooms = np.repeat(rooms, counts, axis=0)  # (M, 3)
    plans = [_wall_plan(g) for g in graphs]
    lo, hi = footprint_bounds(out, bins)  # (M, 2) each; yaws never change, so only shifts
    gap, direction = _back_gaps(lo, hi, bins, row_rooms)
    sides = _sides(bins).tolist()
    area = (hi - lo).prod(1)
    # Per layout, the global rows to try, largest footprint first.
    queue = []
    for plan, start in zip(plans, starts.tolist()):
        rows = start + np.flatnonzero(plan.wall)
        rows = rows[gap[rows] > tolerance_m]
        queue.append(rows[np.argsort(-area[rows], kind="stable")].tolist())
    if not any(queue):
        return out
    state = _BatchState(out, bins, lo, hi, row_rooms, plans, starts)
    for r in range(max(len(q) for q in queue)):
        todo = [k for k, q in enumerate(queue) if len(q) > r]
        for attempt in ("joined", "alone"):
            proposals = []
            gap_now = _back_gaps(state.lo, state.hi, bins, row_rooms)[0].tolist()
            # per back direction (+Y, -X, -Y, +X), how far each object is from the wall ahead
            ahead = [(row_rooms[:, 1] - state.hi[:, 1]).tolist(), state.lo[:, 0].tolist(),
                     state.lo[:, 1].tolist(), (row_rooms[:, 0] - state.hi[:, 0]).tolist()]
            for k in todo:
                i = queue[k][r]
                gap_i = gap_now[i]
                if gap_i <= tolerance_m:  # brought along by an earlier move
                    continue
                local = i - int(starts[k])
                group = getattr(plans[k], attempt)[local]
                if attempt == "alone":
                    # Alone only when joined to something larger: a night stand slides along
                    # its bed, but a bed never slides away from its night stands (which would
                    # leave them at its foot, still touching).
                    others = np.setdiff1d(plans[k].joined[local], group)
                    if not len(others) or area[int(starts[k]) + others].max() <= area[i]:
                        continue
                rows = int(starts[k]) + group
                # The group slides until the back reaches the wall or another member meets its
                # own wall first (a bed whose head is nearer the wall than its stands' backs).
                wall_ahead = ahead[sides[i]]
                reach = min(gap_i, min(wall_ahead[m] for m in rows.tolist()))
                if reach > tolerance_m:
                    proposals.append((k, rows, direction[i] * reach))
            moved = state.try_moves(proposals)
            todo = [k for k in todo if k not in moved]
    return state.boxes


class _BatchState:
    """The batch's boxes and footprints as the pass moves them, with the graphs' relations and
    the pairs that must not interpenetrate, concatenated with global row indices."""

    def __init__(self, boxes, bins, lo, hi, row_rooms, plans, starts):
        self.boxes, self.bins, self.lo, self.hi, self.row_rooms = boxes, bins, lo, hi, row_rooms
        self.num_layouts = len(plans)
        g = np.arange(len(plans))
        self.subjects = np.concatenate([p.subjects + s for p, s in zip(plans, starts)])
        self.objects = np.concatenate([p.objects + s for p, s in zip(plans, starts)])
        self.wanted = np.concatenate([p.wanted for p in plans])
        self.relation_layout = np.repeat(g, [len(p.subjects) for p in plans])
        near = np.concatenate([p.near + s for p, s in zip(plans, starts)]).reshape(-1, 2)
        near_layout = np.repeat(g, [len(p.near) for p in plans])
        i, j = near[:, 0], near[:, 1]
        z = np.minimum(boxes[i, 5], boxes[j, 5]) - np.maximum(boxes[i, 2], boxes[j, 2])
        keep = z > _OVERLAP_M  # heights never change: only these pairs can ever collide
        self.near, self.near_layout = near[keep], near_layout[keep]
        self.held = self._held(boxes, np.ones(len(self.subjects), dtype=bool))
        self.colliding = self._overlapping(lo, hi, np.ones(len(self.near), dtype=bool))

    def _held(self, boxes, select):
        """(T',) whether the selected relations hold in ``boxes``."""
        if not select.any():
            return np.zeros(0, dtype=bool)
        return pair_predicates(boxes, self.bins, self.subjects[select],
                               self.objects[select]) == self.wanted[select]

    def _overlapping(self, lo, hi, select):
        """(P',) whether the selected near pairs' footprints overlap (their heights do)."""
        i, j = self.near[select, 0], self.near[select, 1]
        overlap = np.minimum(hi[i], hi[j]) - np.maximum(lo[i], lo[j])  # (P', 2)
        return (overlap > _OVERLAP_M).all(1)

    def try_moves(self, proposals) -> set:
        """Apply each ``(layout, rows, shift (2,))`` of distinct layouts that breaks nothing
        (module docstring); returns the layouts moved."""
        if not proposals:
            return set()
        num_layouts = self.num_layouts
        proposal_of_layout = np.full(num_layouts, -1)
        row_shift = np.zeros((len(self.boxes), 2))
        moving = np.zeros(len(self.boxes), dtype=bool)
        for p, (k, rows, shift) in enumerate(proposals):
            proposal_of_layout[k] = p
            row_shift[rows] = shift
            moving[rows] = True
        trial = self.boxes.copy()
        trial[:, 0:2] += row_shift
        trial[:, 3:5] += row_shift
        lo, hi = self.lo + row_shift, self.hi + row_shift
        ok = np.ones(len(proposals), dtype=bool)
        # every object stays in its room
        outside = moving & ((lo < -1e-9).any(1) | (hi > self.row_rooms[:, :2] + 1e-9).any(1))
        ok[np.unique(self._proposal_of_rows(outside, proposals))] = False
        # every relation that held still holds
        rel = proposal_of_layout[self.relation_layout] >= 0
        held_now = self._held(trial, rel)
        broke = self.held[rel] & ~held_now
        ok[np.unique(proposal_of_layout[self.relation_layout[rel]][broke])] = False
        # the swept footprints cross nothing new
        pair = proposal_of_layout[self.near_layout] >= 0
        pair &= moving[self.near[:, 0]] != moving[self.near[:, 1]]
        swept_lo, swept_hi = np.minimum(self.lo, lo), np.maximum(self.hi, hi)
        hit = self._overlapping(swept_lo, swept_hi, pair) & ~self.colliding[pair]
        ok[np.unique(proposal_of_layout[self.near_layout[pair]][hit])] = False
        accepted = {proposals[p][0] for p in np.flatnonzero(ok)}
        if not accepted:
            return accepted
        take = np.zeros(len(self.boxes), dtype=bool)
        for p in np.flatnonzero(ok):
            take[proposals[p][1]] = True
        self.boxes[take], self.lo[take], self.hi[take] = trial[take], lo[take], hi[take]
        layout_ok = np.zeros(num_layouts, dtype=bool)
        layout_ok[list(accepted)] = True
        rel_now = layout_ok[self.relation_layout]
        self.held[rel_now] = held_now[layout_ok[self.relation_layout[rel]]]
        pairs_now = layout_ok[self.near_layout]
        self.colliding[pairs_now] = self._overlapping(self.lo, self.hi, pairs_now)
        return accepted

    @staticmethod
    def _proposal_of_rows(mask: np.ndarray, proposals) -> np.ndarray:
        """Indices of the proposals that move a row of ``mask``."""
        return np.array([p for p, (_, rows, _) in enumerate(proposals) if mask[rows].any()],
                        dtype=np.int64)
