"""Settling supported objects: make every ``on`` edge of a graph physically true.

A decoder regresses each box independently, so a lamp that the graph puts *on* a night stand
comes out a few centimetres beside it or floating above it; under the paper's rules (footprint
strictly inside, bottom at the support's top within 5 cm) that relation then fails, although a
person would only see a lamp slightly off its stand. The authors' generator leaves this as is.
We settle such objects the way a person would set them down: for each ``(s, "on", o)`` edge,

1. if ``s``'s rotated footprint does not fit inside ``o``'s, shrink ``s`` uniformly in plan until
   it does (a lamp wider than its stand is an impossible request), after narrowing the 1 cm
   inset to as little as 1 mm where that is enough. A television at a quarter
   turn to its stand is another matter: :func:`align_carried_yaws`, which the sampler and
   ``repair_layout`` run first, turns such an object parallel to its support when it fits
   better so;
2. translate ``s`` in plan by the smallest amount that puts its footprint strictly inside
   ``o``'s (with a 1 cm inset);
3. put ``s``'s bottom on ``o``'s top.

A rug is the exception: it is laid under what stands on it instead (grown to hold it and
moved, the furniture left where it is; :func:`_lay_rugs_under`), since a bed shrunk to fit a
rug is a worse room than a larger rug. Supports are settled before what stands on them (a TV
on a stand on a cabinet), so chains work.
Only objects that are the subject of an ``on`` edge move; nothing else changes. This is a
post-process on sampled layouts (:class:`pipeline.sampling.LayoutGenerator` applies it unless
``settle_supports=False``); evaluation reports accuracy with and without it.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from ..data.layout import footprint_bounds
from ..graph import vocab
from ..graph.scene_graph import SceneGraph

INSET_M = 0.01  # keep the settled footprint this far inside the support's (strict containment)
TIGHT_INSET_M = 0.001  # ... or only this far, where the subject would otherwise have to shrink
RUG = "rug"


def support_edges(graph: SceneGraph) -> list[tuple[int, int]]:
    """``(subject, support)`` pairs of the graph's ``on`` edges, supports before dependents."""
    edges = [(s, o) for s, p, o in graph.relations if p == "on"]
    depth = {i: 0 for i in range(graph.num_objects)}
    # Longest support chain below each object (bounded: cycles are cut after O passes).
    for _ in range(graph.num_objects):
        changed = False
        for s, o in edges:
            if depth[s] < depth[o] + 1 <= graph.num_objects:
                depth[s] = depth[o] + 1
                changed = True
        if not changed:
            break
    return sorted(edges, key=lambda e: depth[e[0]])


@functools.lru_cache(maxsize=None)
def _cos_sin(angle_bin) -> tuple[float, float]:
    """cos and sin of a bin's yaw, computed exactly as :func:`footprint_bounds` computes them
    for a one-box array."""
    yaw = np.asarray([angle_bin], dtype=np.float64) * (2 * math.pi / vocab.NUM_ANGLE_BINS)
    return float(np.cos(yaw)[0]), float(np.sin(yaw)[0])


def _bounds(box: list[float], angle_bin) -> tuple[float, float, float, float]:
    """``footprint_bounds`` of one box as ``(lo x, lo y, hi x, hi y)`` Python floats, bit for
    bit (the same IEEE operations in the same order; settling one support edge is a dozen
    scalar steps, and numpy's call overhead on (1, 2) arrays was most of its cost)."""
    c, s = _cos_sin(angle_bin)
    cx, cy = (box[0] + box[3]) / 2, (box[1] + box[4]) / 2
    hx, hy = (box[3] - box[0]) / 2, (box[4] - box[1]) / 2
    ex, ey = abs(c * hx) + abs(s * hy), abs(c * hy) + abs(s * hx)
    if not (math.isfinite(ex) and math.isfinite(ey)):
        lo, hi = footprint_bounds(np.array([box]), np.array([angle_bin]))
        return lo[0, 0], lo[0, 1], hi[0, 0], hi[0, 1]
    return cx - ex, cy - ey, cx + ex, cy + ey


def support_roots(graph: SceneGraph) -> np.ndarray:
    """(O,) index of the object at the bottom of each object's support chain (itself if none)."""
    root = np.arange(graph.num_objects)
    for s, o in support_edges(graph):  # supports come before what stands on them
        root[s] = root[o]
    return root


def height_plan(graph: SceneGraph) -> tuple[tuple[int, ...], tuple[tuple[int, int], ...]]:
    """Who stands on what: ``(floor, stacked)``.

    ``floor``: objects that stand on the floor: every object that is not the subject of an
    ``on`` edge and does not hang from the ceiling, plus those ``on`` a rug (a rug is a few
    millimetres of cloth; the training rooms stand them at height 0). ``stacked``:
    ``(subject, support)`` of the other ``on`` edges, supports first, one per subject.
    """
    classes = [o.cls for o in graph.objects]
    stacked, seen = [], set()
    for s, o in support_edges(graph):
        if s not in seen and classes[o] != "rug":
            stacked.append((s, o))
            seen.add(s)
    floor = tuple(i for i, c in enumerate(classes)
                  if i not in seen and c not in vocab.HANGING_CLASSES)  # free to move
    return floor, tuple(stacked)


def hanging_objects(graph: SceneGraph) -> tuple[int, ...]:
    """Objects that hang from the ceiling: those of
    :data:`pipeline.graph.vocab.HANGING_CLASSES` that the graph does not stand on something
    (a graph that puts a pendant lamp on a table gets it on the table). Every training room
    hangs them with their tops at the ceiling."""
    stacked = {s for s, _ in height_plan(graph)[1]}
    return tuple(i for i, o in enumerate(graph.objects)
                 if o.cls in vocab.HANGING_CLASSES and i not in stacked)


def ground_standing_objects(boxes: np.ndarray, graph: SceneGraph,
                            ceiling: float | None = None) -> np.ndarray:
    """Boxes (O, 6) in metres with every floor object of :func:`height_plan` moved vertically
    so its bottom is at z = 0 and, given the room's ``ceiling`` height (metres), every
    :func:`hanging_objects` one so its top is at the ceiling (heights and plan positions
    unchanged; a hanging object taller than the room spans it); a new array.

    A decoder may leave a bed or sofa in the air (it is a regression of six numbers per box)
    and a pendant lamp a hand's width under the ceiling with nothing holding it; nothing in a
    graph asks for either, and a lifted object hides collisions in plan, so the delivered
    layouts set standing objects down and hang lamps up before collisions are resolved.
    """
    out = np.array(boxes, dtype=np.float64)
    if out.shape != (graph.num_objects, 6):
        raise ValueError(f"boxes must be ({graph.num_objects}, 6) for this graph, got {out.shape}")
    floor = list(height_plan(graph)[0])
    if floor:
        out[floor, 5] -= out[floor, 2]
        out[floor, 2] = 0.0
    hung = list(hanging_objects(graph)) if ceiling is not None else []
    if hung:
        if not (math.isfinite(ceiling) and ceiling > 0):
            raise ValueError(f"ceiling must be a positive height in metres, got {ceiling!r}")
        height = np.minimum(out[hung, 5] - out[hung, 2], ceiling)
        out[hung, 2], out[hung, 5] = ceiling - height, ceiling
    return out


def _shrink_factor(subject: tuple[float, float, float, float],
                   support: tuple[float, float, float, float], ix: float, iy: float) -> float:
    """The uniform plan shrink (<= 1) that fits the ``subject`` footprint inside the
    ``support`` one (each ``(lo x, lo y, hi x, hi y)``) with insets ``ix``, ``iy``."""
    room_x = max(support[2] - support[0] - 2 * ix, 1e-3)
    room_y = max(support[3] - support[1] - 2 * iy, 1e-3)
    return min(1.0, room_x / max(subject[2] - subject[0], 1e-12),
               room_y / max(subject[3] - subject[1], 1e-12))


def _fit_factor(box: list[float], angle_bin, support: tuple[float, float, float, float]
                ) -> float:
    """The uniform plan shrink (<= 1) that fits ``box`` at ``angle_bin`` inside the
    ``support`` footprint with the full inset."""
    return _shrink_factor(_bounds(box, angle_bin), support, INSET_M, INSET_M)


def align_carried_yaws(boxes: np.ndarray, angle_bins: np.ndarray,
                       graph: SceneGraph) -> np.ndarray:
    """(O,) yaw bins, a new array: each subject of an ``on`` edge that would have to shrink to
    fit on its support, and fits better turned parallel to it, turned so.

    The decoder picks every yaw on its own, and now and then sets a television at a quarter
    turn to the stand it stands on (bins 12 and 6): its 1.1 m would have to lie across the
    stand's 0.42 m depth, and :func:`settle_supported_objects` would shrink it to 0.40 m, a
    third of any real television. Turned to the support's yaw (or the opposite one, when that
    fits better), it fits as it is. Subjects that fit already, or fit no better turned, keep
    their yaw. Supports are treated before what stands on them, each with its own final yaw.

    Args:
        boxes: (O, 6) metric boxes (unrotated extents at their positions).
        angle_bins: (O,) yaw bins.
        graph: the scene graph (O objects).
    """
    bins = np.array(angle_bins, dtype=np.int64, copy=True).reshape(-1)
    out = np.asarray(boxes, dtype=np.float64)
    if out.shape != (graph.num_objects, 6) or bins.shape != (graph.num_objects,):
        raise ValueError(f"boxes must be ({graph.num_objects}, 6) and angle_bins "
                         f"({graph.num_objects},) for this graph, got {out.shape} and "
                         f"{bins.shape}")
    half_turn = vocab.NUM_ANGLE_BINS // 2
    for s, o in support_edges(graph):
        if graph.objects[o].cls == RUG:
            continue  # a rug is laid out under what stands on it (settle_supported_objects)
        box, support = out[s].tolist(), _bounds(out[o].tolist(), int(bins[o]))
        now = _fit_factor(box, int(bins[s]), support)
        if now >= 1.0:
            continue
        best, best_k = int(bins[s]), now
        for candidate in (int(bins[o]), (int(bins[o]) + half_turn) % vocab.NUM_ANGLE_BINS):
            k = _fit_factor(box, candidate, support)
            if k > best_k + 1e-9:  # the support's own yaw first: it wins a tie
                best, best_k = candidate, k
        bins[s] = best
    return bins


def _lay_rugs_under(rows: list[list[float]], bin_of: list[int], graph: SceneGraph,
                    edges: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Lay each rug that furniture stands on under all of it, in place on ``rows``; returns the
    edges left for the plain settle.

    A rug is a few millimetres of cloth of any size: shrinking a double bed "on" a 2.4 x 1.8 m
    rug until it fits (1.65 x 2.08 m down to 1.37 x 1.75 m) would make the bed implausible,
    and moving the bed would break what the bed is related to. So a rug whose footprint does
    not hold its subjects (all of them: a bed and its night stands on one rug) grows, per axis,
    to their bounding box plus the inset, never shrinks, and moves by the least amount that puts
    them inside; its height and yaw stay, the subjects do not move. Only rugs at a multiple of
    90 degrees, standing on nothing themselves, are laid out so (an off-axis rug's footprint is
    not a box of its sides); the other edges go on to the plain settle.
    """
    quarter = vocab.NUM_ANGLE_BINS // 4
    carried = {s for s, _ in edges}
    rugs = {o for _, o in edges if graph.objects[o].cls == RUG and o not in carried
            and bin_of[o] % quarter == 0}
    if not rugs:
        return edges
    inset = INSET_M
    for rug in sorted(rugs):
        subjects = [s for s, o in edges if o == rug]
        bounds = [_bounds(rows[s], bin_of[s]) for s in subjects]
        need = (min(b[0] for b in bounds) - inset, min(b[1] for b in bounds) - inset,
                max(b[2] for b in bounds) + inset, max(b[3] for b in bounds) + inset)
        lx, ly, hx, hy = _bounds(rows[rug], bin_of[rug])
        if lx < need[0] and ly < need[1] and hx > need[2] and hy > need[3]:
            continue  # strictly inside already
        # per axis: at least the need's extent, and the least shift that covers the need
        new = []
        for lo, hi, n_lo, n_hi in ((lx, hx, need[0], need[2]), (ly, hy, need[1], need[3])):
            width = max(hi - lo, n_hi - n_lo + 2e-6)
            lo = min(max(lo, n_hi + 1e-6 - width), n_lo - 1e-6)
            new.append((lo, lo + width))
        (nlx, nhx), (nly, nhy) = new
        box = rows[rug]
        if bin_of[rug] % (2 * quarter) == quarter:  # turned a quarter: its sides swap axes
            half_w, half_d = (nhy - nly) / 2, (nhx - nlx) / 2
        else:
            half_w, half_d = (nhx - nlx) / 2, (nhy - nly) / 2
        cx, cy = (nlx + nhx) / 2, (nly + nhy) / 2
        rows[rug] = [cx - half_w, cy - half_d, box[2], cx + half_w, cy + half_d, box[5]]
    return [(s, o) for s, o in edges if o not in rugs]


def make_room_on_supports(boxes: np.ndarray, angle_bins: np.ndarray, graph: SceneGraph,
                          size_ranges: dict) -> np.ndarray:
    """(O, 6) boxes, a new array: each support that is too small for what the graph stands on
    it grown, and each carried object too large for its support shrunk, both about their
    centres and within their classes' ranges, so that settling need not shrink the carried
    object out of its range.

    A television (0.64 m at the least) on a 0.50 m night stand: settling would shrink it to
    0.48 m. Here the stand grows towards the top of its range (0.66 m) and the television
    shrinks towards the bottom of its (0.64 m), per plan axis, the support first; whatever
    still does not fit is left to :func:`settle_supported_objects`. Only pairs at multiples of
    90 degrees (their footprints are boxes of their sides), and not rugs (laid under what
    stands on them instead).

    Args:
        boxes: (O, 6) metric boxes; angle_bins: (O,) yaw bins; graph: the scene graph.
        size_ranges: class -> ``(low (3,), high (3,))`` local width, depth, height in metres
            (``LayoutGenerator.size_ranges()``); classes missing from it are left alone.
    """
    out = np.array(boxes, dtype=np.float64)
    bins = np.asarray(angle_bins).reshape(-1)
    if out.shape != (graph.num_objects, 6) or bins.shape != (graph.num_objects,):
        raise ValueError(f"boxes must be ({graph.num_objects}, 6) and angle_bins "
                         f"({graph.num_objects},) for this graph, got {out.shape} and "
                         f"{bins.shape}")
    quarter = vocab.NUM_ANGLE_BINS // 4
    classes = [o.cls for o in graph.objects]
    for s, o in support_edges(graph):
        if classes[o] == RUG or classes[s] not in size_ranges or classes[o] not in size_ranges \
                or bins[s] % quarter or bins[o] % quarter:
            continue
        # plan extents along world x, y: a box turned a quarter has its sides swapped
        swap_s, swap_o = bool(bins[s] // quarter % 2), bool(bins[o] // quarter % 2)
        ext_s = (out[s, 3:5] - out[s, :2])[::-1] if swap_s else out[s, 3:5] - out[s, :2]
        ext_o = (out[o, 3:5] - out[o, :2])[::-1] if swap_o else out[o, 3:5] - out[o, :2]
        high_o = np.asarray(size_ranges[classes[o]][1][:2], np.float64)
        low_s = np.asarray(size_ranges[classes[s]][0][:2], np.float64)
        high_o = high_o[::-1] if swap_o else high_o
        low_s = low_s[::-1] if swap_s else low_s
        need = ext_s + 2 * TIGHT_INSET_M + 1e-6
        if np.all(ext_o >= need):
            continue
        new_o = np.maximum(ext_o, np.minimum(need, high_o))  # the support first
        new_s = np.minimum(ext_s, np.maximum(new_o - 2 * TIGHT_INSET_M - 1e-6, low_s))
        for k, ext, swap in ((o, new_o, swap_o), (s, new_s, swap_s)):
            local = ext[::-1] if swap else ext
            centre = (out[k, :2] + out[k, 3:5]) / 2
            out[k, :2], out[k, 3:5] = centre - local / 2, centre + local / 2
    return out


def make_room_on_supports_batch(boxes: np.ndarray, angle_bins: np.ndarray, graphs,
                                size_ranges: dict) -> np.ndarray:
    """:func:`make_room_on_supports` of many layouts (``boxes (M, 6)``, ``angle_bins (M,)``,
    graph after graph); a new (M, 6) array."""
    out = np.array(boxes, dtype=np.float64)
    start = 0
    for g in graphs:
        end = start + g.num_objects
        if support_edges(g):
            out[start:end] = make_room_on_supports(out[start:end], angle_bins[start:end], g,
                                                   size_ranges)
        start = end
    return out


def align_carried_yaws_batch(boxes: np.ndarray, angle_bins: np.ndarray,
                             graphs) -> np.ndarray:
    """:func:`align_carried_yaws` of many layouts: ``boxes (M, 6)`` and ``angle_bins (M,)`` of
    all layouts, graph after graph (M = sum of O_g); a new (M,) array."""
    bins = np.array(angle_bins, dtype=np.int64, copy=True).reshape(-1)
    start = 0
    for g in graphs:
        end = start + g.num_objects
        if support_edges(g):
            bins[start:end] = align_carried_yaws(boxes[start:end], bins[start:end], g)
        start = end
    if start != len(bins):
        raise ValueError(f"boxes and angle_bins hold {len(bins)} objects but the graphs {start}")
    return bins


def settle_supported_objects(boxes: np.ndarray, angle_bins: np.ndarray,
                             graph: SceneGraph) -> np.ndarray:
    """Boxes (O, 6) in metres with every ``on`` edge of ``graph`` made true; a new array.

    Args:
        boxes: (O, 6) metric boxes (unrotated extents at their positions).
        angle_bins: (O,) yaw bins.
        graph: the scene graph the boxes were generated for (O objects).
    """
    out = np.array(boxes, dtype=np.float64)
    bins = np.asarray(angle_bins)
    if out.shape != (graph.num_objects, 6):
        raise ValueError(f"boxes must be ({graph.num_objects}, 6) for this graph, got {out.shape}")
    edges = support_edges(graph)
    if not edges:
        return out
    # Python floats from here: the same arithmetic as numpy on each coordinate, in order.
    rows, bin_of = out.tolist(), bins.tolist()
    inset = INSET_M
    edges = _lay_rugs_under(rows, bin_of, graph, edges)
    for s, o in edges:
        bs, bo = rows[s], rows[o]
        slx, sly, shx, shy = _bounds(bs, bin_of[s])
        olx, oly, ohx, ohy = _bounds(bo, bin_of[o])
        # 1. shrink in plan (uniformly, about the centre) until s's footprint fits in o's; a
        # subject that fits only with less inset gets less (down to TIGHT_INSET_M) first
        ix = min(inset, max(TIGHT_INSET_M, (ohx - olx - (shx - slx)) / 2))
        iy = min(inset, max(TIGHT_INSET_M, (ohy - oly - (shy - sly)) / 2))
        k = _shrink_factor((slx, sly, shx, shy), (olx, oly, ohx, ohy), ix, iy)
        centre = [(bs[0] + bs[3]) / 2, (bs[1] + bs[4]) / 2, (bs[2] + bs[5]) / 2]
        half = [(bs[3] - bs[0]) / 2 * k, (bs[4] - bs[1]) / 2 * k, (bs[5] - bs[2]) / 2]
        slx, sly = centre[0] - (centre[0] - slx) * k, centre[1] - (centre[1] - sly) * k
        shx, shy = centre[0] + (shx - centre[0]) * k, centre[1] + (shy - centre[1]) * k
        # 2. the least plan translation that puts it inside (with the inset).
        centre[0] += ((olx + ix - slx if slx < olx + ix else 0.0)
                      + (ohx - ix - shx if shx > ohx - ix else 0.0))
        centre[1] += ((oly + iy - sly if sly < oly + iy else 0.0)
                      + (ohy - iy - shy if shy > ohy - iy else 0.0))
        # 3. its bottom on the support's top.
        centre[2] = bo[5] + half[2]
        rows[s] = [centre[0] - half[0], centre[1] - half[1], centre[2] - half[2],
                   centre[0] + half[0], centre[1] + half[1], centre[2] + half[2]]
    return np.array(rows, dtype=np.float64)
