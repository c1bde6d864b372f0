"""Metrics for generated layouts: the paper's Table 1, plus plausibility checks.

Every function here is pure (arrays or validated objects in, numbers out; inputs are never
modified) so that the evaluation (:mod:`pipeline.evaluate`) and the refinement benchmark can
reuse them and the tests can check them against hand-computed cases.

What each number means (see README, "Evaluation"):

* **Scene-graph accuracy**: the fraction of the input graph's relations that a layout satisfies
  under the same rules that made the graph (:func:`pipeline.relations.relation_satisfied`).
  Reported without the ``__in_room__`` edges (the honest number) and with them, where a room
  edge counts as satisfied only when the object's box lies inside the room within
  ``room_tolerance_m``, and per predicate. The authors' script counts every room edge as
  correct (as the authors' script does); that number is kept too, to compare with the paper.
* **L1 box loss**: mean absolute difference of room-normalized boxes ``(O, 6)``, matched by index.
* **STD** of size, position (box centre) and rotation across S samples of one graph, per
  object (mean over the axes), then averaged over objects. Rotation is given both in angle bins
  as the paper does (non-circular: bins 23 and 0 count as 23 apart) and as the circular standard
  deviation ``sqrt(-2 ln R)`` expressed in bins (the authors' STD ignores the wrap-around).
* **Collision rate**: the fraction of object pairs whose 3D boxes, with rotated footprints,
  interpenetrate by more than ``collision_fraction`` of the smaller box's volume; pairs meant to
  overlap (``on``, ``inside``, ``surrounding``, and any pair with a rug) are exempt.
* **Out-of-room rate**: the fraction of objects whose rotated footprint or height leaves the
  room by more than ``room_tolerance_m``.

Rotated footprints are intersected with shapely (GEOS), not hand-rolled polygon clipping.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
import shapely

from ..data import relations
from ..graph import vocab
from ..data.layout import OUTSIDE_TOLERANCE_M, Layout, footprint_bounds, footprint_corners

BIN_RADIANS = 2 * math.pi / vocab.NUM_ANGLE_BINS
# Pairs whose boxes overlap by design: a lamp on a night stand, a chair pushed inside a desk's
# footprint, a rug under a bed. Collisions between them are not implausible.
OVERLAP_PREDICATES = ("on", "inside", "surrounding")


@dataclass(frozen=True)
class MetricSettings:
    """Tolerances of the plausibility metrics.

    Members:
        room_tolerance_m: an object may leave the room by this much (metres) before it counts as
            out of the room (and its room edge as unsatisfied); the same tolerance that
            :class:`pipeline.data.layout.Layout` accepts.
        collision_fraction: a pair collides when the intersection volume of its two rotated
            boxes exceeds this fraction of the smaller box's volume (so touching and
            rounding-level overlaps do not count).
        std_ddof: delta degrees of freedom of the STD columns; 0 (numpy's default, the
            population standard deviation over the S samples) as the authors' numbers suggest.
        collision_free_classes: classes that never collide: floor coverings, which beds and
            tables stand on partly by design (a bed half on a rug overlaps it in 3D, since
            both boxes start at the floor).
    """

    room_tolerance_m: float = OUTSIDE_TOLERANCE_M
    collision_fraction: float = 0.05
    std_ddof: int = 0
    collision_free_classes: tuple[str, ...] = ("rug",)

    def __post_init__(self):
        for name in ("room_tolerance_m", "collision_fraction"):
            if not _is_real(getattr(self, name)):
                raise ValueError(f"{name} must be a number, got {getattr(self, name)!r}")
        if not (np.isfinite(self.room_tolerance_m) and self.room_tolerance_m >= 0):
            raise ValueError(f"room_tolerance_m must be >= 0 metres, got {self.room_tolerance_m}")
        if not 0 <= self.collision_fraction < 1:
            raise ValueError(
                f"collision_fraction must lie in [0, 1), got {self.collision_fraction}"
            )
        # True == 1 and 1.0 == 1 in Python, so the type is checked too.
        if type(self.std_ddof) is not int or self.std_ddof not in (0, 1):
            raise ValueError(f"std_ddof must be 0 or 1, got {self.std_ddof!r}")
        object.__setattr__(self, "collision_free_classes", tuple(self.collision_free_classes))
        for cls in self.collision_free_classes:
            vocab.class_index(cls, where="collision_free_classes")


def _is_real(value) -> bool:
    """A real number (a bool or a string is not, although Python compares them with numbers)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


# ------------------------------------------------------------------------------ room edges
def objects_in_room(
    boxes: np.ndarray, angle_bins: np.ndarray, room_size: Sequence[float],
    tolerance_m: float = OUTSIDE_TOLERANCE_M,
) -> np.ndarray:
    """Which objects lie inside the room (rotated footprint and height) within a tolerance.

    Args:
        boxes: (O, 6) boxes in metres (need not be valid: raw network output is fine).
        angle_bins: (O,) yaw bins. room_size: (3,) metres.
    Returns:
        (O,) bool.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    size = np.asarray(room_size, dtype=np.float64)
    lo, hi = footprint_bounds(boxes, np.asarray(angle_bins))
    lo = np.concatenate([lo, boxes[:, 2:3]], 1)  # (O, 3)
    hi = np.concatenate([hi, boxes[:, 5:6]], 1)  # (O, 3)
    return np.all(lo >= -tolerance_m, 1) & np.all(hi <= size + tolerance_m, 1)


# ---------------------------------------------------------------------------------- accuracy
@dataclass(frozen=True)
class GraphAccuracy:
    """Which input relations one layout satisfies.

    Members:
        predicates: (T,) predicate names of ``graph.relations`` (room edges excluded).
        satisfied: (T,) bool, per relation.
        room_satisfied: (O,) bool, per object: its ``__in_room__`` edge holds.
    """

    predicates: tuple[str, ...]
    satisfied: np.ndarray
    room_satisfied: np.ndarray

    @property
    def accuracy(self) -> float:
        """Fraction of non-room relations satisfied (nan for a graph without relations)."""
        return float(np.mean(self.satisfied)) if len(self.satisfied) else float("nan")

    @property
    def accuracy_with_room(self) -> float:
        """Fraction of all edges satisfied, the ``__in_room__`` edges included."""
        total = len(self.satisfied) + len(self.room_satisfied)
        return float((np.sum(self.satisfied) + np.sum(self.room_satisfied)) / total)


def scene_graph_accuracy(
    layout: Layout, graph, *, room_satisfied: np.ndarray | None = None,
    relation_settings=None, settings: MetricSettings = MetricSettings(),
) -> GraphAccuracy:
    """Score one layout against the scene graph it was generated from.

    Args:
        layout: the generated layout, objects matched to ``graph.objects`` by index.
        graph: the input :class:`~pipeline.scene_graph.SceneGraph`.
        room_satisfied: (O,) bool, the room edges, when the caller measured them on the raw
            proposal (before it was clipped into the room, which would make every room edge
            hold by construction); by default measured on ``layout`` itself.
        relation_settings: :class:`pipeline.data.relations.RelationSettings` of the rules that made
            the graph (None: the defaults).
    """
    if layout.num_objects != graph.num_objects:
        raise ValueError(
            f"layout has {layout.num_objects} objects but the graph has {graph.num_objects}; "
            "objects are matched by index"
        )
    satisfied = np.asarray(
        relations.relation_satisfied(layout, graph, relation_settings), dtype=bool
    ).reshape(-1)
    if room_satisfied is None:
        room_satisfied = objects_in_room(
            layout.boxes, layout.angle_bins, layout.room_size, settings.room_tolerance_m
        )
    room_satisfied = np.asarray(room_satisfied, dtype=bool).reshape(-1)
    if room_satisfied.shape != (graph.num_objects,):
        raise ValueError(
            f"room_satisfied must have one entry per object ({graph.num_objects}), "
            f"got shape {room_satisfied.shape}"
        )
    return GraphAccuracy(tuple(p for _, p, _ in graph.relations), satisfied, room_satisfied)


def relations_satisfied(
    boxes: np.ndarray, angle_bins: np.ndarray, graph, relation_settings=None,
) -> np.ndarray:
    """:func:`pipeline.relations.relation_satisfied` for raw boxes that need not form a valid
    :class:`Layout` (a proposal partly outside the room): the same rules, read from
    :func:`pipeline.relations.relation_matrix`.

    Args:
        boxes: (O, 6) metres; angle_bins: (O,); graph: the scene graph (O objects).
    Returns:
        (T,) bool, one per ``graph.relations`` entry.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    if len(boxes) != graph.num_objects:
        raise ValueError(
            f"{len(boxes)} boxes but the graph has {graph.num_objects} objects; objects are "
            "matched by index"
        )
    if not graph.relations:
        return np.zeros(0, dtype=bool)
    m = relations.relation_matrix(boxes, np.asarray(angle_bins), relation_settings)  # (O, O)
    rel = np.array([(s, vocab.PREDICATE_INDEX[p], o) for s, p, o in graph.relations])  # (T, 3)
    return m[rel[:, 0], rel[:, 2]] == rel[:, 1]


def raw_scene_graph_accuracy(
    boxes: np.ndarray, angle_bins: np.ndarray, room_size: Sequence[float], graph, *,
    relation_settings=None, settings: MetricSettings = MetricSettings(),
) -> GraphAccuracy:
    """:func:`scene_graph_accuracy` of a raw proposal (boxes (O, 6) metres, before any clip into
    the room); its room edges hold for the objects inside the room within the tolerance."""
    satisfied = relations_satisfied(boxes, angle_bins, graph, relation_settings)
    room_ok = objects_in_room(boxes, angle_bins, room_size, settings.room_tolerance_m)
    return GraphAccuracy(tuple(p for _, p, _ in graph.relations), satisfied, room_ok)


@dataclass(frozen=True)
class AccuracySummary:
    """Accuracy pooled over many (layout, graph) pairs (micro average over relations).

    Members:
        accuracy: satisfied / total over all non-room relations.
        accuracy_with_room: the same with every ``__in_room__`` edge counted.
        per_predicate: predicate -> (satisfied, total), room edges under ``__in_room__``.
        accuracy_room_assumed: the authors' number: every ``__in_room__`` edge counted as
            satisfied whatever the layout (the authors' convention); comparable with the paper.
    """

    accuracy: float
    accuracy_with_room: float
    per_predicate: dict[str, tuple[int, int]]
    accuracy_room_assumed: float = float("nan")


def summarize_accuracy(results: Iterable[GraphAccuracy]) -> AccuracySummary:
    counts: dict[str, list[int]] = {p: [0, 0] for p in vocab.PREDICATES}
    for r in results:
        for p, ok in zip(r.predicates, r.satisfied):
            counts[p][0] += int(ok)
            counts[p][1] += 1
        counts[vocab.IN_ROOM][0] += int(np.sum(r.room_satisfied))
        counts[vocab.IN_ROOM][1] += len(r.room_satisfied)
    rel_ok = sum(c[0] for p, c in counts.items() if p != vocab.IN_ROOM)
    rel_n = sum(c[1] for p, c in counts.items() if p != vocab.IN_ROOM)
    all_ok = rel_ok + counts[vocab.IN_ROOM][0]
    all_n = rel_n + counts[vocab.IN_ROOM][1]
    return AccuracySummary(
        accuracy=rel_ok / rel_n if rel_n else float("nan"),
        accuracy_with_room=all_ok / all_n if all_n else float("nan"),
        per_predicate={p: (c[0], c[1]) for p, c in counts.items() if c[1]},
        accuracy_room_assumed=(rel_ok + counts[vocab.IN_ROOM][1]) / all_n if all_n else float("nan"),
    )


# ----------------------------------------------------------------------------------- L1 loss
def l1_box_loss(pred_boxes_norm: np.ndarray, gt_boxes_norm: np.ndarray) -> float:
    """Mean absolute difference of room-normalized boxes, objects matched by index.

    Args:
        pred_boxes_norm, gt_boxes_norm: (O, 6) (or any equal shapes) boxes divided by the room
            size per axis.
    """
    a = np.asarray(pred_boxes_norm, dtype=np.float64)
    b = np.asarray(gt_boxes_norm, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"box arrays differ in shape: {a.shape} vs {b.shape}")
    return float(np.mean(np.abs(a - b)))


# --------------------------------------------------------------------------------- diversity
def circular_std_bins(angle_bins: np.ndarray, axis: int = 0) -> np.ndarray:
    """Circular standard deviation ``sqrt(-2 ln R)`` of yaw bins, expressed in bins.

    ``R`` is the length of the mean unit vector of the yaws. Unlike the plain standard deviation
    of bin numbers, bins 23 and 0 are one bin apart. Equal to ``scipy.stats.circstd(bins,
    high=24)`` (the tests check it) except that a perfectly balanced set (R = 0) gives a large
    finite value instead of inf, so that averages stay finite.
    """
    yaw = np.asarray(angle_bins, dtype=np.float64) * BIN_RADIANS
    r = np.hypot(np.mean(np.cos(yaw), axis=axis), np.mean(np.sin(yaw), axis=axis))
    r = np.clip(r, 1e-12, 1.0)  # 1e-12 caps the result near 7.4 rad
    return np.sqrt(-2.0 * np.log(r)) / BIN_RADIANS


@dataclass(frozen=True)
class DiversityStd:
    """Per-object standard deviations across S samples of one graph.

    Members (each (O,), mean over the axes where there are several):
        size: std of the normalized box extents (width, depth, height).
        position: std of the normalized box centres (x, y, z).
        rotation_bins: std of the angle-bin numbers, non-circular as the paper.
        rotation_circular: circular std of the yaw, in bins.
    """

    size: np.ndarray
    position: np.ndarray
    rotation_bins: np.ndarray
    rotation_circular: np.ndarray


def diversity_std(boxes_norm: np.ndarray, angle_bins: np.ndarray, ddof: int = 0) -> DiversityStd:
    """Spread of S samples of the same graph.

    Args:
        boxes_norm: (S, O, 6) room-normalized boxes, object o of every sample is the same node.
        angle_bins: (S, O) yaw bins.
        ddof: 0 for the population std (numpy's default), 1 for the sample std.
    """
    boxes = np.asarray(boxes_norm, dtype=np.float64)
    bins = np.asarray(angle_bins)
    if boxes.ndim != 3 or boxes.shape[2] != 6 or bins.shape != boxes.shape[:2]:
        raise ValueError(
            f"expected boxes (S, O, 6) and angle_bins (S, O), got {boxes.shape} and {bins.shape}"
        )
    if boxes.shape[0] <= ddof:
        raise ValueError(f"need more than {ddof} samples for a standard deviation")
    size = boxes[..., 3:] - boxes[..., :3]  # (S, O, 3)
    centre = (boxes[..., 3:] + boxes[..., :3]) / 2  # (S, O, 3)
    return DiversityStd(
        size=np.std(size, axis=0, ddof=ddof).mean(-1),
        position=np.std(centre, axis=0, ddof=ddof).mean(-1),
        rotation_bins=np.std(bins.astype(np.float64), axis=0, ddof=ddof),
        rotation_circular=circular_std_bins(bins, axis=0),
    )


# ------------------------------------------------------------------------- rotated 3D boxes
def _footprints(boxes: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(N,) shapely polygons of the rotated footprints of (N, 6) boxes at yaw (N,) radians."""
    corners = footprint_corners(boxes, np.asarray(yaw, dtype=np.float64) / BIN_RADIANS)
    return shapely.polygons(corners)  # (N, 4, 2) -> (N,), rings closed by shapely


def intersection_volume_3d(
    boxes_a: np.ndarray, yaw_a: np.ndarray, boxes_b: np.ndarray, yaw_b: np.ndarray,
) -> np.ndarray:
    """Intersection volume of matched pairs of boxes rotated about Z.

    Args:
        boxes_a, boxes_b: (N, 6) unrotated boxes (any unit; volume in that unit cubed).
        yaw_a, yaw_b: (N,) yaw in radians, counter-clockwise from above, about each box centre.
    Returns:
        (N,) footprint intersection area times vertical overlap.
    """
    boxes_a = np.asarray(boxes_a, dtype=np.float64).reshape(-1, 6)
    boxes_b = np.asarray(boxes_b, dtype=np.float64).reshape(-1, 6)
    yaw_a = np.broadcast_to(np.asarray(yaw_a, dtype=np.float64), boxes_a.shape[:1])
    yaw_b = np.broadcast_to(np.asarray(yaw_b, dtype=np.float64), boxes_b.shape[:1])
    if boxes_a.shape != boxes_b.shape:
        raise ValueError(f"box arrays differ in shape: {boxes_a.shape} vs {boxes_b.shape}")
    dz = np.minimum(boxes_a[:, 5], boxes_b[:, 5]) - np.maximum(boxes_a[:, 2], boxes_b[:, 2])
    dz = np.maximum(dz, 0.0)
    area = np.zeros(len(boxes_a))
    todo = dz > 0  # skip the GEOS call for pairs apart in height
    if np.any(todo):
        pa = _footprints(boxes_a[todo], yaw_a[todo])
        pb = _footprints(boxes_b[todo], yaw_b[todo])
        area[todo] = shapely.area(shapely.intersection(pa, pb))
    return area * dz


def box_volume(boxes: np.ndarray) -> np.ndarray:
    """(N,) volumes of (N, 6) boxes (rotation does not change them)."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    return np.prod(np.maximum(boxes[:, 3:] - boxes[:, :3], 0.0), axis=1)


def box_iou_3d(
    boxes_a: np.ndarray, yaw_a: np.ndarray, boxes_b: np.ndarray, yaw_b: np.ndarray,
) -> np.ndarray:
    """3D intersection over union of matched pairs of Z-rotated boxes.

    Args:
        boxes_a, boxes_b: (N, 6) or (6,) unrotated boxes ``[minx, miny, minz, maxx, maxy, maxz]``.
        yaw_a, yaw_b: (N,) or scalar yaw in radians (``angle_bin * 15 deg``; fractional yaws of
            a refinement in progress are fine).
    Returns:
        (N,) IoU in [0, 1] (a float for a single pair).
    """
    single = np.ndim(boxes_a) == 1
    inter = intersection_volume_3d(boxes_a, yaw_a, boxes_b, yaw_b)
    union = box_volume(boxes_a) + box_volume(boxes_b) - inter
    iou = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    return float(iou[0]) if single else iou


def mean_iou_3d(layout_a: Layout, layout_b: Layout) -> float:
    """Mean 3D IoU of two layouts' objects, matched by index (same graph, same order)."""
    if layout_a.num_objects != layout_b.num_objects:
        raise ValueError(
            f"layouts have {layout_a.num_objects} and {layout_b.num_objects} objects; "
            "they must come from the same graph"
        )
    iou = box_iou_3d(
        layout_a.boxes, layout_a.angle_bins * BIN_RADIANS,
        layout_b.boxes, layout_b.angle_bins * BIN_RADIANS,
    )
    return float(np.mean(iou))


# -------------------------------------------------------------------------------- collisions
def overlap_exempt(relation_matrix: np.ndarray, classes: Sequence[str] | None = None,
                   free_classes: Sequence[str] = MetricSettings.collision_free_classes,
                   ) -> np.ndarray:
    """(O, O) bool: pairs allowed to overlap.

    Args:
        relation_matrix: (O, O) predicate indices, as :func:`pipeline.relations.relation_matrix`
            returns (-1 on the diagonal); pairs related (either way) by on / inside / surrounding
            are exempt.
        classes: the O object classes; with them, every pair with an object of
            ``free_classes`` (rugs) is exempt too.
    """
    rel = np.asarray(relation_matrix)
    codes = [vocab.PREDICATE_INDEX[p] for p in OVERLAP_PREDICATES]
    exempt = np.isin(rel, codes)
    if classes is not None:
        if len(classes) != len(rel):
            raise ValueError(f"{len(classes)} classes for a {rel.shape} relation matrix")
        free = np.isin(np.asarray(classes, dtype=object), list(free_classes))
        exempt |= free[:, None] | free[None, :]
    return exempt | exempt.T


@dataclass(frozen=True)
class CollisionResult:
    """Colliding pairs of one layout.

    Members:
        pairs: (K, 2) int index pairs i < j that collide.
        num_checked: how many pairs were eligible (i < j and not exempt).
        num_objects: O.
    """

    pairs: np.ndarray
    num_checked: int
    num_objects: int

    @property
    def rate(self) -> float:
        """Colliding / eligible pairs (0 when no pair is eligible)."""
        return len(self.pairs) / self.num_checked if self.num_checked else 0.0


def collisions(
    boxes: np.ndarray, angle_bins: np.ndarray, *, exempt: np.ndarray | None = None,
    min_fraction: float = MetricSettings.collision_fraction,
) -> CollisionResult:
    """Pairs of objects whose rotated 3D boxes interpenetrate.

    Args:
        boxes: (O, 6) boxes in metres. angle_bins: (O,) yaw bins.
        exempt: (O, O) bool, pairs allowed to overlap (see :func:`overlap_exempt`); None: none.
        min_fraction: a pair collides when its intersection volume exceeds this fraction of the
            smaller volume.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    bins = np.asarray(angle_bins).reshape(-1)
    n = len(boxes)
    i, j = np.triu_indices(n, k=1)
    if exempt is not None:
        exempt = np.asarray(exempt, dtype=bool)
        if exempt.shape != (n, n):
            raise ValueError(f"exempt must be ({n}, {n}), got {exempt.shape}")
        keep = ~exempt[i, j]
        i, j = i[keep], j[keep]
    num_checked = len(i)
    # Cheap rejection first: the axis-aligned bounds of the rotated footprints and the heights
    # must overlap before GEOS is asked for the exact area.
    lo, hi = footprint_bounds(boxes, bins)  # (O, 2) each
    near = (
        np.all(np.minimum(hi[i], hi[j]) > np.maximum(lo[i], lo[j]), 1)
        & (np.minimum(boxes[i, 5], boxes[j, 5]) > np.maximum(boxes[i, 2], boxes[j, 2]))
    )
    i, j = i[near], j[near]
    inter = intersection_volume_3d(boxes[i], bins[i] * BIN_RADIANS, boxes[j], bins[j] * BIN_RADIANS)
    vol = box_volume(boxes)
    hit = inter > min_fraction * np.minimum(vol[i], vol[j])
    return CollisionResult(np.stack([i[hit], j[hit]], 1).reshape(-1, 2), num_checked, n)


# ------------------------------------------------------------------ physical plausibility
def objects_in_collision(boxes: np.ndarray, angle_bins: np.ndarray, *,
                         exempt: np.ndarray | None = None,
                         min_fraction: float = MetricSettings.collision_fraction) -> np.ndarray:
    """(O,) bool: objects in at least one colliding pair (:func:`collisions`).

    The share of such objects is PhyScene's ``Col_obj``; a layout with any is a ``Col_scene``
    hit.
    """
    hit = collisions(boxes, angle_bins, exempt=exempt, min_fraction=min_fraction)
    out = np.zeros(len(np.asarray(boxes).reshape(-1, 6)), dtype=bool)
    out[hit.pairs.reshape(-1)] = True
    return out


SUPPORT_TOLERANCE_M = 0.05  # a bottom this close to the floor or to a top rests on it


def unsupported_objects(boxes: np.ndarray, angle_bins: np.ndarray, classes: Sequence[str], *,
                        tolerance: float = SUPPORT_TOLERANCE_M,
                        min_overlap: float = 0.1, ceiling: float | None = None) -> np.ndarray:
    """(O,) bool: objects that float, resting on nothing and hanging from nothing.

    An object floats when its class does not hang from the ceiling
    (:data:`pipeline.graph.vocab.HANGING_CLASSES`), its bottom is more than ``tolerance``
    above the floor, and no other object's top lies within ``tolerance`` of its bottom
    under at least ``min_overlap`` of its footprint area (rotated footprints). Given the
    room's ``ceiling`` height (metres), an object of a hanging class floats when its top is
    more than ``tolerance`` below the ceiling and its bottom more than ``tolerance`` above the
    floor (a pendant lamp with no cord; one set on the floor or on furniture counts as
    standing, and is judged as above); without it hanging classes never float. The test needs
    no scene graph, so layouts of other systems are scored alike; a bed 1.5 m in the air is
    implausible whatever the graph said.

    Args:
        boxes: (O, 6) metric boxes (unrotated extents, ``min xyz, max xyz``).
        angle_bins: (O,) yaw bins. classes: O class names.
    """
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    n = len(b)
    if len(classes) != n:
        raise ValueError(f"unsupported_objects: {n} boxes but {len(classes)} classes")
    hangs = np.array([c in vocab.HANGING_CLASSES for c in classes], dtype=bool)
    if ceiling is not None:
        # Hung: top at the ceiling. Otherwise a hanging lamp must stand like anything else.
        hangs &= b[:, 5] >= float(ceiling) - tolerance
    out = ~hangs & (b[:, 2] > tolerance)
    if not out.any():
        return out
    feet = _footprints(b, np.asarray(angle_bins, dtype=np.float64).reshape(-1) * BIN_RADIANS)
    area = shapely.area(feet)
    for i in np.flatnonzero(out):
        near = np.flatnonzero((np.abs(b[:, 5] - b[i, 2]) <= tolerance) & (np.arange(n) != i))
        if len(near):
            shared = shapely.area(shapely.intersection(feet[i], feet[near]))
            out[i] = not np.any(shared >= min_overlap * max(area[i], 1e-12))
    return out


def graph_overlap_exempt(graph, free_classes: Sequence[str] = MetricSettings.collision_free_classes
                         ) -> np.ndarray:
    """(O, O) bool: pairs a scene graph allows to overlap (related by on / inside /
    surrounding, either way, or involving a rug), for layouts that have no ground truth."""
    n = graph.num_objects
    exempt = np.zeros((n, n), dtype=bool)
    for s, p, o in graph.relations:
        if p in OVERLAP_PREDICATES:
            exempt[s, o] = exempt[o, s] = True
    free = np.isin(np.asarray([o.cls for o in graph.objects], dtype=object), list(free_classes))
    exempt |= free[:, None] | free[None, :]
    return exempt


def sizes_plausible(classes: Sequence[str], boxes: np.ndarray, ranges: dict) -> np.ndarray:
    """(O,) bool: width, depth and height all inside the class's range.

    ``ranges``: :func:`pipeline.data.sizes.class_size_ranges` (``{class: {"low": [3], "high": [3]}}``);
    a class missing from it is implausible (nothing like it was ever seen).
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    size = boxes[:, 3:] - boxes[:, :3]
    out = np.zeros(len(boxes), dtype=bool)
    for k, cls in enumerate(classes):
        r = ranges.get(cls)
        if r is not None:
            out[k] = bool(np.all(size[k] >= np.asarray(r["low"]))
                          and np.all(size[k] <= np.asarray(r["high"])))
    return out


WALL_CLASSES = vocab.WALL_CLASSES


def backs_to_wall(classes: Sequence[str], boxes: np.ndarray, angle_bins: np.ndarray,
                  room_size, tolerance_m: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Which wall furniture stands with its back against the wall behind it.

    An object's back is the side opposite its front (``(sin yaw, -cos yaw)``, the yaw rounded
    to the nearest wall direction); it is against the wall when the gap between that side of
    its footprint (:func:`pipeline.data.layout.footprint_bounds`) and the wall is within
    ``tolerance_m`` either way (a little into the wall counts; farther out of the room does
    not). Returns ``(judged (O,) bool: the class is in WALL_CLASSES, against (O,) bool)``.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    bins = np.asarray(angle_bins).reshape(-1)
    lo, hi = footprint_bounds(boxes, bins)  # (O, 2) each
    size_x, size_y = float(room_size[0]), float(room_size[1])
    quarter = vocab.NUM_ANGLE_BINS // 4
    side = np.rint(bins / quarter).astype(np.int64) % 4  # 0: front -Y ... 3: front -X
    # the back faces +Y (side 0), -X (1), -Y (2), +X (3)
    gap = np.select([side == 0, side == 1, side == 2],
                    [size_y - hi[:, 1], lo[:, 0], lo[:, 1]], size_x - hi[:, 0])
    judged = np.array([c in WALL_CLASSES for c in classes], dtype=bool)
    return judged, judged & (np.abs(gap) <= tolerance_m)


def active_latent_dims(mu: np.ndarray, logvar: np.ndarray, threshold: float = 0.01) -> int:
    """Latent dimensions whose KL to N(0, 1), averaged over objects, exceeds ``threshold`` nats.

    mu, logvar: (M, D) posterior parameters of M objects.
    """
    mu, logvar = np.asarray(mu, np.float64), np.asarray(logvar, np.float64)
    kl = -0.5 * (1 + logvar - mu ** 2 - np.exp(logvar))  # (M, D)
    return int((kl.mean(0) > threshold).sum())


def size_distribution_distance(sizes_a: dict, sizes_b: dict, min_count: int = 5) -> float:
    """Mean over classes and axes of the 1-D Wasserstein distance between log sizes.

    sizes_a, sizes_b: ``{class: (K, 3) metres}``; classes with fewer than ``min_count`` objects
    on either side are skipped; weighted by the class's count in ``sizes_b`` (the reference).
    In log units, so 0.1 means sizes off by about 10 %.
    """
    from scipy.stats import wasserstein_distance

    total, weight = 0.0, 0
    for cls, b in sizes_b.items():
        a = sizes_a.get(cls)
        b = np.asarray(b, np.float64).reshape(-1, 3)
        if a is None or len(a) < min_count or len(b) < min_count:
            continue
        a = np.asarray(a, np.float64).reshape(-1, 3)
        d = np.mean([wasserstein_distance(np.log(a[:, k]), np.log(b[:, k])) for k in range(3)])
        total += d * len(b)
        weight += len(b)
    return total / weight if weight else float("nan")
