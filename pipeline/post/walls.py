"""Wall furniture set back against the wall behind it, where that move breaks nothing.

In every training room a bed, wardrobe, desk or sofa stands with its back at a wall (the
classes of :data:`pipeline.graph.vocab.WALL_CLASSES`); a sampled one often stops short of it,
half a metre out in the room, which reads as furniture left where the movers put it down. This
pass, the last of the delivered post-processing, slides such an object straight back (along
the direction its back faces, the yaw rounded to a wall) until its back is at the wall, with
what stands on it (a lamp on the night stand); where that alone breaks something it tries
again taking along everything the graph joins to it by contact (the night stands touching a
bed), closed transitively, until the first of them meets a wall.

A move is kept only if it breaks nothing: every object stays inside the room, every relation
of the graph that held still holds, and the slide passes through nothing it must not
interpenetrate (the repair's rule, :func:`pipeline.post.repair.colliding_pairs`, applied to
the footprint swept on the way: a desk never jumps across the room past the bed). Otherwise
the object stays where it was. The raw decoder output never passes here
(``sln sample --raw``); evaluation tables report the model's own "at wall" beside the
delivered one.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..data.layout import footprint_bounds
from ..data.relations import pair_predicates
from ..graph import vocab
from .repair import _graph_plan, colliding_pairs

# Relations that put two objects in contact: when one moves to the wall the other comes along.
_JOINING = frozenset({"left touching", "right touching", "front touching", "behind touching",
                      "on"})
AT_WALL_TOLERANCE_M = 0.05  # a back this close to the wall is already there (metrics.backs_to_wall)
_QUARTER = vocab.NUM_ANGLE_BINS // 4


def _back_gaps(lo: np.ndarray, hi: np.ndarray, bins: np.ndarray, room) -> tuple[np.ndarray, np.ndarray]:
    """Each object's gap (O,) from the back of its footprint to the wall behind it, and the
    unit plan direction (O, 2) its back faces (yaw rounded to a wall: bins 0, 6, 12, 18 face
    their back to +Y, -X, -Y, +X)."""
    side = np.rint(np.asarray(bins) / _QUARTER).astype(np.int64) % 4
    gap = np.select([side == 0, side == 1, side == 2],
                    [room[1] - hi[:, 1], lo[:, 0], lo[:, 1]], room[0] - hi[:, 0])
    direction = np.array([[0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [1.0, 0.0]])[side]
    return gap, direction


def _joined(graph, start: int) -> list[int]:
    """``start`` and every object the graph joins to it by contact or support, transitively."""
    links: dict[int, set[int]] = {}
    for a, p, b in graph.relations:
        if p in _JOINING:
            links.setdefault(a, set()).add(b)
            links.setdefault(b, set()).add(a)
    seen, todo = {start}, [start]
    while todo:
        for other in links.get(todo.pop(), ()):
            if other not in seen:
                seen.add(other)
                todo.append(other)
    return sorted(seen)


def backs_to_walls(boxes: np.ndarray, angle_bins: np.ndarray, graph, room_size,
                   tolerance_m: float = AT_WALL_TOLERANCE_M) -> np.ndarray:
    """``boxes (O, 6)`` (metres, inside the room) with wall furniture moved back to its wall
    where the move breaks nothing (module docstring): a new array.

    Objects are tried largest footprint first, so a bed goes to its wall before its night
    stands are considered on their own.
    """
    out = np.array(boxes, dtype=np.float64)
    bins = np.asarray(angle_bins)
    n = len(out)
    if n == 0:
        return out
    room = np.asarray(room_size, dtype=np.float64).reshape(3)
    classes = [o.cls for o in graph.objects]
    plan = _graph_plan(graph)
    lo, hi = footprint_bounds(out, bins)
    gap, direction = _back_gaps(lo, hi, bins, room)
    candidates = [i for i in range(n) if classes[i] in vocab.WALL_CLASSES
                  and gap[i] > tolerance_m and plan.root_list[i] == i]
    if not candidates:
        return out
    area = (hi - lo).prod(1)
    held = _held(out, bins, plan)
    collide = {tuple(p) for p in colliding_pairs(out, bins, plan.near).tolist()}
    for i in sorted(candidates, key=lambda k: -area[k]):
        lo, hi = footprint_bounds(out, bins)
        gap_i = _back_gaps(lo[i:i + 1], hi[i:i + 1], bins[i:i + 1], room)[0][0]
        if gap_i <= tolerance_m:  # brought along by an earlier move
            continue
        alone = plan.members[i]  # i with what stands on it
        joined = sorted({m for j in _joined(graph, i) for m in plan.members[plan.root_list[j]]})
        for group in (alone, joined) if joined != alone else (alone,):
            # The group slides until its back reaches the wall or another member meets its
            # own wall first (a bed whose head is nearer the wall than its night stands' backs).
            reach = min(gap_i, _room_ahead(lo[group], hi[group], direction[i], room))
            if reach <= tolerance_m:
                continue
            shift = direction[i] * reach  # (2,)
            moved = out.copy()
            moved[group, 0:2] += shift
            moved[group, 3:5] += shift
            m_lo, m_hi = footprint_bounds(moved[group], bins[group])
            if (m_lo < -1e-9).any() or (m_hi > room[:2] + 1e-9).any():
                continue
            held_now = _held(moved, bins, plan)
            if not np.all(held_now | ~held):
                continue
            if _blocked(out, moved, bins, group, plan.near, collide):
                continue
            out, held = moved, held_now
            collide = {tuple(p) for p in colliding_pairs(out, bins, plan.near).tolist()}
            break
    return out


def _room_ahead(lo: np.ndarray, hi: np.ndarray, direction: np.ndarray, room: np.ndarray) -> float:
    """How far footprints ``lo, hi (K, 2)`` can move along the unit axis ``direction (2,)``
    before the first of them meets a wall."""
    axis = int(np.flatnonzero(direction)[0])
    if direction[axis] > 0:
        return float((room[axis] - hi[:, axis]).min())
    return float(lo[:, axis].min())


def _blocked(before: np.ndarray, after: np.ndarray, bins: np.ndarray, group: list[int],
             near: np.ndarray, colliding: set) -> bool:
    """Whether sliding ``group`` from ``before`` to ``after`` (both (O, 6)) passes through an
    object it must not interpenetrate: the footprint each member sweeps (the bounds of its
    start and end footprints: the move is along one axis) overlaps another's by more than
    5 mm on both axes while their heights overlap, for a pair that did not collide already."""
    if not len(near):
        return False
    in_group = np.zeros(len(before), dtype=bool)
    in_group[group] = True
    crossing = near[in_group[near[:, 0]] != in_group[near[:, 1]]]  # one member, one other
    if not len(crossing):
        return False
    lo0, hi0 = footprint_bounds(before, bins)
    lo1, hi1 = footprint_bounds(after, bins)
    lo, hi = np.minimum(lo0, lo1), np.maximum(hi0, hi1)  # swept for members, fixed for others
    i, j = crossing[:, 0], crossing[:, 1]
    z_overlap = np.minimum(before[i, 5], before[j, 5]) - np.maximum(before[i, 2], before[j, 2])
    overlap = np.minimum(hi[i], hi[j]) - np.maximum(lo[i], lo[j])  # (P, 2)
    hit = (z_overlap > 0.005) & (overlap > 0.005).all(1)
    return any(tuple(p) not in colliding for p in crossing[hit].tolist())


def _held(boxes: np.ndarray, bins: np.ndarray, plan) -> np.ndarray:
    """(T,) bool: which of the graph's relations hold in ``boxes``."""
    if not len(plan.subjects):
        return np.zeros(0, dtype=bool)
    return pair_predicates(boxes, bins, plan.subjects, plan.objects) == plan.wanted


def backs_to_walls_batch(boxes: np.ndarray, angle_bins: np.ndarray, graphs: Sequence,
                         room_sizes) -> np.ndarray:
    """:func:`backs_to_walls` of many layouts, ``boxes (M, 6)`` graph after graph: a new array."""
    out = np.array(boxes, dtype=np.float64)
    rooms = np.asarray(room_sizes, dtype=np.float64).reshape(-1, 3)
    start = 0
    for k, g in enumerate(graphs):
        end = start + g.num_objects
        if any(o.cls in vocab.WALL_CLASSES for o in g.objects):
            out[start:end] = backs_to_walls(out[start:end], angle_bins[start:end], g, rooms[k])
        start = end
    return out
