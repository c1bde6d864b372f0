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
from dataclasses import dataclass

import numpy as np

from ..graph import vocab
from ..data.layout import Layout, clip_boxes_to_room, footprint_bounds
from ..data.relations import RelationSettings, relation_matrix
from ..graph.scene_graph import SceneGraph
from .settle import support_edges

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
            repairable relations hold).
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
    """

    max_sweeps: int = 12
    sector_margin_m: float = 0.02
    gap_margin_m: float = 0.01
    relations: RelationSettings = RelationSettings()
    resolve_collisions: bool = True
    collision_margin_m: float = 0.01
    collision_passes: int = 30


def _support_roots(graph: SceneGraph) -> np.ndarray:
    """(O,) index of the object at the bottom of each object's support chain (itself if none)."""
    root = np.arange(graph.num_objects)
    for s, o in support_edges(graph):  # supports come before what stands on them
        root[s] = root[o]
    return root


def repair_relations(boxes: np.ndarray, angle_bins: np.ndarray, graph: SceneGraph,
                     room_size, settings: RepairSettings | None = None) -> np.ndarray:
    """Boxes (O, 6) in metres translated in plan so that more of ``graph``'s relations hold.

    Args:
        boxes: (O, 6) metric boxes [min xyz, max xyz] (unrotated extents at their positions).
        angle_bins: (O,) yaw bins (fixed).
        graph: the scene graph the boxes were generated for (O objects).
        room_size: (3,) metres; every support group stays inside ``[0, X] x [0, Y]``.
    Returns:
        A new (O, 6) array; the input is not modified. Relations that already hold are only
        disturbed when repairing a neighbouring one needs it; the result never has fewer
        satisfied relations than the input (if a repair made things worse, the input is
        returned unchanged).
    """
    s = settings or RepairSettings()
    start = np.array(boxes, dtype=np.float64)
    bins = np.asarray(angle_bins)
    if start.shape != (graph.num_objects, 6):
        raise ValueError(f"boxes must be ({graph.num_objects}, 6) for this graph, got {start.shape}")
    edges = [(a, vocab.PREDICATE_INDEX[p], _SECTORS[p], b)
             for a, p, b in graph.relations if p in _SECTORS]  # (subject, predicate, sector, object)
    collide = s.resolve_collisions and graph.num_objects > 1
    if not edges and not collide:
        return start
    wanted = np.array([vocab.PREDICATE_INDEX[p] for _, p, _ in graph.relations], dtype=np.int64)
    pairs = np.array([(a, b) for a, _, b in graph.relations], dtype=np.int64).reshape(-1, 2)

    def held(b: np.ndarray) -> np.ndarray:
        m = relation_matrix(b, bins, s.relations)
        return m[pairs[:, 0], pairs[:, 1]] == wanted

    def satisfied(b: np.ndarray) -> int:
        return int(held(b).sum())

    lo, hi = footprint_bounds(start, bins)  # (O, 2) each
    centre = (lo + hi) / 2  # (O, 2) footprint centres: what the relation rules compare
    half = (hi - lo) / 2  # (O, 2) fixed: rotations do not change
    root = _support_roots(graph)
    members = [np.nonzero(root == r)[0] for r in range(graph.num_objects)]
    area = 4 * half[:, 0] * half[:, 1]
    mobility = 1.0 / (area + 0.1)  # (O,) per group root: big furniture moves less
    room = np.asarray(room_size, dtype=np.float64)[:2]
    # Room bounds of each group's root centre: every member's footprint stays inside.
    group_lo = np.zeros((graph.num_objects, 2))
    group_hi = np.zeros((graph.num_objects, 2))
    for r in range(graph.num_objects):
        if len(members[r]):
            mem = members[r]
            group_lo[r] = np.max(half[mem] - (centre[mem] - centre[r]), axis=0)
            group_hi[r] = np.min(room - half[mem] - (centre[mem] - centre[r]), axis=0)
    margin = s.relations.touch_margin_m
    if collide:
        may_overlap = _may_overlap(graph, root)
        iu, ju = np.triu_indices(graph.num_objects, 1)
        keep = ~may_overlap[iu, ju]
        iu, ju = iu[keep], ju[keep]
        z_lo, z_hi = start[:, 2], start[:, 5]
        z_overlap = np.minimum(z_hi[iu], z_hi[ju]) - np.maximum(z_lo[iu], z_lo[ju]) > 0.005
        iu, ju = iu[z_overlap], ju[z_overlap]  # heights never change: only these can collide

    def move(i: int, delta: np.ndarray) -> None:
        r = root[i]
        target = centre[r] + delta
        # Keep the group in the room (a group wider than the room stays centred).
        target = np.where(group_lo[r] <= group_hi[r],
                          np.clip(target, group_lo[r], group_hi[r]), (group_lo[r] + group_hi[r]) / 2)
        centre[members[r]] += target - centre[r]

    def shift_pair(i: int, j: int, change: np.ndarray) -> None:
        """Change the offset centre[i] - centre[j] by ``change`` (shared by mobility; what a
        wall keeps one of them from taking, the other takes)."""
        ri, rj = root[i], root[j]
        share = mobility[ri] / (mobility[ri] + mobility[rj])
        before = centre[ri] - centre[rj]
        move(i, share * change)
        move(j, -(1 - share) * change)
        rest = change - ((centre[ri] - centre[rj]) - before)
        if np.abs(rest).max() > 1e-9:
            move(i, rest)
            rest = change - ((centre[ri] - centre[rj]) - before)
            move(j, -rest)

    def push_apart() -> int:
        """One pass over interpenetrating pairs; returns how many it moved."""
        if not collide or not len(iu):
            return 0
        moved = 0
        # Vectorized test first; only the (few) overlapping pairs are visited one by one, with
        # their overlap recomputed since an earlier push may have moved them.
        overlap_all = half[iu] + half[ju] - np.abs(centre[iu] - centre[ju])  # (P, 2)
        hit = (overlap_all > 0.005).all(1)
        for i, j in zip(iu[hit].tolist(), ju[hit].tolist()):
            d = centre[i] - centre[j]
            overlap = half[i] + half[j] - np.abs(d)  # (2,) footprint overlap per axis
            if overlap[0] <= 0.005 or overlap[1] <= 0.005:
                continue
            k = int(np.argmin(overlap))  # the cheaper axis to separate along
            sign = 1.0 if d[k] >= 0 else -1.0
            if d[k] == 0:
                sign = 1.0 if centre[i][k] < room[k] / 2 else -1.0
            change = np.zeros(2)
            change[k] = sign * (overlap[k] + s.collision_margin_m)
            shift_pair(i, j, change)
            moved += 1
        return moved

    # Sweeps: judge with the exact rules on the current boxes, fix what fails.
    for _ in range(s.max_sweeps):
        current = _boxes_at(start, lo, hi, centre)
        m = relation_matrix(current, bins, s.relations)
        violated = [(i, sector, j) for i, pred, sector, j in edges if m[i, j] != pred]
        if not violated:
            # Pushes ripple through chains (a stand between a wardrobe at the wall and the
            # bed): several cheap passes per sweep.
            moved = 0
            for _ in range(s.collision_passes):
                if not push_apart():
                    break
                moved += 1
            if not moved:
                break
            continue
        for i, (axis, touching), j in violated:
            if root[i] == root[j]:
                continue  # one rigid group: settle decides their arrangement
            a = np.asarray(axis)
            p = np.array([-a[1], a[0]])  # perpendicular axis
            d = centre[i] - centre[j]
            u, w = float(d @ a), float(d @ p)
            # 1. into the sector: u >= |w| + margin (projection onto the wedge's boundary).
            need = s.sector_margin_m - (u - abs(w))
            if need > 0:
                sign = 1.0 if w >= 0 else -1.0
                shift_pair(i, j, need / 2 * (a - sign * p))
                d = centre[i] - centre[j]
                u, w = float(d @ a), float(d @ p)
            ext_a = float(abs(a) @ (half[i] + half[j]))  # centre distance at flush contact
            ext_p = float(abs(p) @ (half[i] + half[j]))
            gap = u - ext_a  # footprint gap along the axis (< 0: overlapping)
            if not touching:
                # 2. apart: the enlarged footprints must not overlap along the axis.
                need = margin + s.gap_margin_m - gap
                if need > 0 and abs(w) < ext_p + margin:
                    shift_pair(i, j, need * a)
            else:
                # 2. together: flush (gap 0) when farther apart than the margin allows.
                if gap > margin / 2:
                    shift_pair(i, j, -gap * a)
                # 3. overlapping across the axis (with a little slack).
                d = centre[i] - centre[j]
                w = float(d @ p)
                excess = abs(w) - (ext_p - s.gap_margin_m)
                if excess > 0:
                    shift_pair(i, j, -np.sign(w) * excess * p)
        push_apart()
    repaired = _boxes_at(start, lo, hi, centre)
    before, after = held(start), held(repaired)
    if collide:
        # Keep the result only when it breaks no relation that held and is no worse overall;
        # otherwise fall back to repairing the relations alone.
        if np.all(after | ~before) and after.sum() >= before.sum():
            return repaired
        return repair_relations(start, bins, graph, room_size,
                                dataclasses.replace(s, resolve_collisions=False))
    return repaired if after.sum() >= before.sum() else start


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
    """``LayoutGenerator.sample``'s post-processing of metric boxes (O, 6) that fit the room: the
    relation repair, then objects settled onto their supports (:mod:`pipeline.settle`), each
    after a clip into the room (supports must be in their final place before objects settle on
    them: clipping after would move a support without what stands on it). A new array."""
    from .settle import settle_supported_objects

    if repair:
        boxes = repair_relations(clip_boxes_to_room(boxes, angle_bins, room_size), angle_bins,
                                 graph, room_size)
    if settle:
        boxes = settle_supported_objects(clip_boxes_to_room(boxes, angle_bins, room_size),
                                         angle_bins, graph)
    return np.array(boxes, dtype=np.float64)


def repair_layout(layout: Layout, graph: SceneGraph) -> Layout:
    """A new Layout: ``layout``'s boxes through :func:`post_process_boxes` and kept in the room,
    for layouts made another way than by sampling (e.g. refined ones)."""
    boxes = post_process_boxes(layout.boxes, layout.angle_bins, graph, layout.room_size)
    return Layout.from_arrays(layout.room_size, layout.classes, boxes, layout.angle_bins,
                              [o.attribute for o in graph.objects], clip_to_room=True)
