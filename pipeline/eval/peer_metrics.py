"""The metrics other scene generators report, as pure functions (docs/evaluation.md,
"Peer metrics"), so that any system's layouts can be compared with ours:

* **Out-of-bounds share** (PhyScene): objects whose rotated footprint or height leaves the
  room by more than the layout tolerance, over all objects.
* **Walkable rate** (PhyScene's definition): on a top-down grid of :data:`GRID_M` cells, the
  free floor is the room minus the footprints of the objects an agent cannot pass (everything
  but floor coverings and objects hung above :data:`OVERHEAD_M`); it is eroded by a disc of
  :data:`AGENT_RADIUS_M` (walls included, so the agent keeps its radius from them too) and the
  rate is the share of the eroded free floor in its largest 4-connected region (1: one can
  reach every free spot; 0: no spot at all is free).
* **CKL**: ``KL(P_ref || P_eval)`` of the class frequencies (the reference first, as ATISS's
  evaluation script), over our vocabulary, each frequency smoothed by adding :data:`CKL_EPS`
  and renormalizing (so a class missing from the evaluated set costs a large but finite
  amount).
* **Constraint accuracy** in the scene-graph line's categories (EchoScene, SG-FRONT), over
  the pairs the graph relates: *left/right* (our ``left of / right of / left touching / right
  touching``) and *front/behind* (``behind / in front of / front touching / behind touching``)
  judged by our relation rules; *smaller/larger*, *taller/shorter* and *close-by* judged from
  boxes against the reference layout: where the reference's volumes differ by a factor of at
  least :data:`LARGER_RATIO`, the proposal must order them the same way; where its heights
  differ by at least :data:`TALLER_M`, likewise; where its footprints lie within
  :data:`CLOSE_M` of each other, the proposal's must too. *Symmetrical* is not measured (our
  graphs have no such edge).
"""
from __future__ import annotations

import math
from collections import Counter
from typing import Iterable, Mapping, Sequence

import numpy as np
import shapely
from scipy import ndimage

from ..data.layout import OUTSIDE_TOLERANCE_M, footprint_corners
from ..graph import vocab
from . import metrics

GRID_M = 0.05  # walkable-rate grid cell (metres)
AGENT_RADIUS_M = 0.2  # agent radius (a 0.4 m wide walker)
OVERHEAD_M = 1.8  # objects whose bottom is above this do not block the floor (ceiling lamps)
WALK_OVER_CLASSES = ("rug",)  # floor coverings: walked on, not around
CKL_EPS = 1e-6
LARGER_RATIO = 1.2
TALLER_M = 0.1
CLOSE_M = 0.5
CATEGORIES = ("left/right", "front/behind", "smaller/larger", "taller/shorter", "close-by")
_LEFT_RIGHT = ("left of", "right of", "left touching", "right touching")
_FRONT_BEHIND = ("behind", "in front of", "front touching", "behind touching")


# ------------------------------------------------------------------------------ out of room
def out_of_bounds(boxes: np.ndarray, angle_bins: np.ndarray, room_size: Sequence[float],
                  tolerance_m: float = OUTSIDE_TOLERANCE_M) -> np.ndarray:
    """(O,) bool: the object leaves the room (rotated footprint or height) by more than
    ``tolerance_m``. The share over a set of layouts is ``sum / count`` of these."""
    return ~metrics.objects_in_room(boxes, angle_bins, room_size, tolerance_m)


# ---------------------------------------------------------------------------------- walkable
def free_floor(boxes: np.ndarray, angle_bins: np.ndarray, classes: Sequence[str],
               room_size: Sequence[float], grid_m: float = GRID_M) -> np.ndarray:
    """(NY, NX) bool top-down grid of the room floor, True where no blocking object stands.

    Cell (j, i) is the square ``[i, i+1] x [j, j+1] * grid_m`` (row j along Y); a cell is
    blocked when its centre lies in a blocking object's rotated footprint.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    nx = max(1, int(round(room_size[0] / grid_m)))
    ny = max(1, int(round(room_size[1] / grid_m)))
    xs = (np.arange(nx) + 0.5) * room_size[0] / nx
    ys = (np.arange(ny) + 0.5) * room_size[1] / ny
    px, py = np.meshgrid(xs, ys)  # (NY, NX)
    free = np.ones((ny, nx), dtype=bool)
    blocking = [i for i, c in enumerate(classes)
                if c not in WALK_OVER_CLASSES and boxes[i, 2] <= OVERHEAD_M]
    if not blocking:
        return free
    b = boxes[blocking]
    yaw = np.asarray(angle_bins, dtype=np.float64)[blocking] * math.radians(vocab.ANGLE_BIN_DEGREES)
    centre = (b[:, :2] + b[:, 3:5]) / 2
    half = (b[:, 3:5] - b[:, :2]) / 2
    for (cx, cy), (hx, hy), a in zip(centre, half, yaw):
        dx, dy = px - cx, py - cy
        lx = math.cos(a) * dx + math.sin(a) * dy  # into the object's frame (rotate by -yaw)
        ly = -math.sin(a) * dx + math.cos(a) * dy
        free &= ~((np.abs(lx) <= hx) & (np.abs(ly) <= hy))
    return free


def disc(radius_cells: float) -> np.ndarray:
    """Boolean disc structuring element of the given radius in cells."""
    r = int(math.floor(radius_cells))
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    return x * x + y * y <= radius_cells * radius_cells + 1e-9


def walkable_rate(free: np.ndarray, grid_m: float = GRID_M,
                  agent_radius_m: float = AGENT_RADIUS_M) -> tuple[float, np.ndarray, np.ndarray]:
    """PhyScene's walkable rate of a free-floor grid (:func:`free_floor`).

    Returns ``(rate, eroded, largest)``: the rate in [0, 1] (0 when nothing survives the
    erosion), the eroded free floor and its largest 4-connected region (both (NY, NX) bool).
    Outside the grid counts as wall.
    """
    eroded = ndimage.binary_erosion(free, structure=disc(agent_radius_m / grid_m),
                                    border_value=0)
    labels, n = ndimage.label(eroded)
    if n == 0:
        return 0.0, eroded, np.zeros_like(eroded)
    sizes = np.bincount(labels.ravel())[1:]
    largest = labels == (1 + int(np.argmax(sizes)))
    return float(sizes.max() / sizes.sum()), eroded, largest


def layout_walkable_rate(boxes, angle_bins, classes, room_size, grid_m: float = GRID_M,
                         agent_radius_m: float = AGENT_RADIUS_M) -> float:
    return walkable_rate(free_floor(boxes, angle_bins, classes, room_size, grid_m), grid_m,
                         agent_radius_m)[0]


# ---------------------------------------------------------------------------------------- CKL
def class_frequencies(classes: Iterable[str]) -> dict[str, float]:
    counts = Counter(classes)
    total = sum(counts.values())
    return {c: n / total for c, n in sorted(counts.items())} if total else {}


def ckl(evaluated: Mapping[str, float], reference: Mapping[str, float],
        eps: float = CKL_EPS) -> float:
    """``KL(reference || evaluated)`` in nats of two class histograms (counts or
    frequencies, over our vocabulary); each side normalized, ``eps`` added per class,
    renormalized. NaN when either side is empty."""
    names = vocab.OBJECT_CLASSES[1:]
    p = np.array([float(reference.get(c, 0.0)) for c in names])
    q = np.array([float(evaluated.get(c, 0.0)) for c in names])
    if p.sum() <= 0 or q.sum() <= 0:
        return float("nan")
    p = p / p.sum() + eps
    q = q / q.sum() + eps
    p, q = p / p.sum(), q / q.sum()
    return float(np.sum(p * np.log(p / q)))


# ------------------------------------------------------------------------ constraint accuracy
def _gaps(boxes: np.ndarray, bins: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    polys = shapely.polygons(footprint_corners(boxes, bins))
    return shapely.distance(polys[pairs[:, 0]], polys[pairs[:, 1]])


def constraint_accuracy(graph, boxes: np.ndarray, angle_bins: np.ndarray,
                        reference_boxes: np.ndarray | None = None,
                        reference_bins: np.ndarray | None = None,
                        relation_settings=None) -> dict[str, tuple[int, int]]:
    """Per category of :data:`CATEGORIES`: ``(satisfied, total)`` over the pairs that the
    graph relates (see the module docstring). The three box categories need the reference
    layout's boxes and bins (objects in the graph's order); without them they count 0 of 0.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    out = {c: (0, 0) for c in CATEGORIES}
    if not graph.relations:
        return out
    ok = metrics.relations_satisfied(boxes, angle_bins, graph, relation_settings)
    preds = [p for _, p, _ in graph.relations]
    for cat, group in (("left/right", _LEFT_RIGHT), ("front/behind", _FRONT_BEHIND)):
        sel = np.array([p in group for p in preds])
        out[cat] = (int(ok[sel].sum()), int(sel.sum()))
    if reference_boxes is None:
        return out
    ref = np.asarray(reference_boxes, dtype=np.float64).reshape(-1, 6)
    pairs = np.array(sorted({(min(s, o), max(s, o)) for s, _, o in graph.relations}))
    vol = lambda b: np.prod(b[:, 3:] - b[:, :3], 1)  # noqa: E731
    ratio_ref = np.log(vol(ref)[pairs[:, 0]] / vol(ref)[pairs[:, 1]])
    ratio = np.log(vol(boxes)[pairs[:, 0]] / vol(boxes)[pairs[:, 1]])
    sel = np.abs(ratio_ref) >= math.log(LARGER_RATIO)
    out["smaller/larger"] = (int(np.sum(np.sign(ratio[sel]) == np.sign(ratio_ref[sel]))),
                             int(sel.sum()))
    h_ref = (ref[:, 5] - ref[:, 2])[pairs[:, 0]] - (ref[:, 5] - ref[:, 2])[pairs[:, 1]]
    h = (boxes[:, 5] - boxes[:, 2])[pairs[:, 0]] - (boxes[:, 5] - boxes[:, 2])[pairs[:, 1]]
    sel = np.abs(h_ref) >= TALLER_M
    out["taller/shorter"] = (int(np.sum(np.sign(h[sel]) == np.sign(h_ref[sel]))), int(sel.sum()))
    ref_bins = np.asarray(reference_bins if reference_bins is not None else angle_bins)
    sel = _gaps(ref, ref_bins, pairs) <= CLOSE_M
    out["close-by"] = (int(np.sum(_gaps(boxes, np.asarray(angle_bins), pairs)[sel] <= CLOSE_M)),
                       int(sel.sum()))
    return out


__all__ = ["AGENT_RADIUS_M", "CATEGORIES", "CKL_EPS", "CLOSE_M", "GRID_M", "LARGER_RATIO",
           "OVERHEAD_M", "TALLER_M", "ckl", "class_frequencies", "constraint_accuracy", "disc",
           "free_floor", "layout_walkable_rate", "out_of_bounds", "walkable_rate"]
