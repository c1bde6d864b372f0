"""Relations and attributes of a layout: the paper's supplementary Tables 1 and 2.

Relations (subject ``i``, object ``j``), decided from the top-down footprints and the box
heights, first rule that holds wins:

1. ``on``: ``i`` is inside ``j`` (rule 2) and ``|bottom_i - top_j| <= on_tolerance_m``: the
   subject stands on the object's top.
2. ``inside``: ``i``'s footprint lies strictly within ``j``'s on both axes.
3. ``surrounding``: ``j``'s footprint lies strictly within ``i``'s.
4. touching (``IoU > 0`` of the footprints grown by ``touch_margin_m / 2`` per side) or, if not
   touching, directional, by ``theta = atan2(Yi - Yj, Xi - Xj)`` of the footprint centres
   (the direction from the object to the subject):

   ============================  ==================  ==================
   theta                          not touching        touching
   ============================  ==================  ==================
   ``>= 3pi/4`` or ``<= -3pi/4``  ``left of``         ``right touching``
   ``-pi/4 .. pi/4``              ``right of``        ``left touching``
   ``pi/4 .. 3pi/4``              ``behind``          ``front touching``
   ``-3pi/4 .. -pi/4``            ``in front of``     ``behind touching``
   ============================  ==================  ==================

   A theta exactly on a boundary goes to the first row that contains it (the table order of the
   paper), so the diagonals count as left/right. Coincident centres give theta = 0.

**The touching names flip.** ``i right touching j`` holds when ``i`` stands *left of* ``j``: it
reads "``i``'s right side touches ``j``" (the paper's table; the authors' code does the same).
Likewise ``front touching`` means the subject is behind the object with its front (``-Y``, the
side that faces the default camera) against it.

**Rotation.** A footprint is the axis-aligned xy bounding rectangle of the object's rotated
footprint (:func:`pipeline.data.layout.footprint_bounds`). For yaws that are multiples of 90 degrees
(almost all furniture: it follows the walls) this is exact; for the other bins it is a slightly
larger rectangle. We chose it over exact polygon intersection because it is what "strict
footprint containment" of the table can be applied to, it is cheap to vectorize over all pairs
(training re-derives graphs for 128 rooms per batch), and it fixes the authors' code, which
ignores rotation altogether (a bed turned by 90 degrees kept its unrotated footprint).

**Touch margin.** Designers place night stands flush against the bed, so the footprints share an
edge and their IoU is exactly 0; under the paper's rule such a pair is "left of", not "touching".
``touch_margin_m`` grows every footprint by half the margin per side before the IoU test, so
objects less than the margin apart count as touching; ``touch_margin_m = 0`` is the paper's rule.
Inside/surrounding use the true (not grown) footprints.

**"On" tolerance in metres.** The authors compared heights in room-normalized units
(``0.05``), which makes the allowed gap depend on the room's height; we use metres.

**Exclusivity of "on".** When ``i`` is on ``j``, the pair's one relation in any scene graph made
here is ``(i, "on", j)``. The matrix's reverse entry ``(j, i)`` keeps the geometric truth
(``surrounding``), so a user's graph saying "the night stand surrounds the lamp" is still judged
satisfied.

Geometric comparisons tolerate ``GEOMETRY_EPS_M`` (1 nm) of floating-point rounding, so two
objects that share an edge exactly are neither overlapping nor nested.

Attributes (Table 2): per class cut-offs on height ``H`` and volume ``V`` computed over a set of
layouts (the training split, see :mod:`pipeline.data.dataset`). The paper writes "tall = top 30%,
short = bottom 70%"; we use symmetric tails instead: tall/large when at or above the 70th
percentile, short/small when at or below the 30th, none in between. With "bottom 70%", short and
small would be the state of most objects and carry almost no information (README, "Relations and
attributes").
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Iterable, Literal, Mapping, Sequence

import numpy as np

from ..graph import vocab
from ..errors import InputError
from .layout import Layout, footprint_bounds
from ..graph.scene_graph import GraphObject, SceneGraph

GEOMETRY_EPS_M = 1e-9  # floating-point slack of footprint comparisons (metres)
CUTOFFS_FORMAT = "sln-attribute-cutoffs/1"

_P = vocab.PREDICATE_INDEX
ON, INSIDE, SURROUNDING = _P["on"], _P["inside"], _P["surrounding"]
# Direction sectors in table order: 0 = theta near pi, 1 = near 0, 2 = near pi/2, 3 = near -pi/2.
_DIRECTIONAL = np.array([_P["left of"], _P["right of"], _P["behind"], _P["in front of"]])
_TOUCHING = np.array(
    [_P["right touching"], _P["left touching"], _P["front touching"], _P["behind touching"]]
)
_SECTOR_PREDICATE = np.concatenate([_DIRECTIONAL, _TOUCHING]).astype(np.int64)  # sector + 4*touch
_QUARTER, _THREE_QUARTERS = math.pi / 4, 3 * math.pi / 4


@dataclass(frozen=True)
class RelationSettings:
    """How relations are read from geometry.

    Members:
        on_tolerance_m: largest ``|bottom_i - top_j|`` (metres) for "i on j".
        touch_margin_m: footprints are grown by half of this per side before the IoU test, so
            objects placed flush (gap below the margin) count as touching; 0 = the paper's rule.
    """

    on_tolerance_m: float = 0.05
    touch_margin_m: float = 0.02

    def __post_init__(self):
        for name in ("on_tolerance_m", "touch_margin_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value) and value >= 0):
                raise InputError(
                    f"relation settings: {name} must be a finite number >= 0 (metres), got {value!r}"
                )


_DEFAULT_SETTINGS = RelationSettings()


# ------------------------------------------------------------------------------- relations
def relation_matrix(
    boxes: np.ndarray, angle_bins: np.ndarray, settings: RelationSettings | None = None
) -> np.ndarray:
    """Predicate of every ordered pair, vectorized.

    Args:
        boxes: (O, 6) boxes in metres. angle_bins: (O,) yaw bins.
        settings: thresholds (defaults: :class:`RelationSettings`).
    Returns:
        (O, O) int64: entry ``[i, j]`` is the index (:data:`pipeline.graph.vocab.PREDICATES`) of the
        predicate of subject ``i`` and object ``j``; -1 on the diagonal.
    """
    s = settings or _DEFAULT_SETTINGS
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    n = len(boxes)
    lo, hi = footprint_bounds(boxes, np.asarray(angle_bins).reshape(n))  # (O, 2) each
    center = (boxes[:, :2] + boxes[:, 3:5]) / 2  # (O, 2); yaw turns about it, so it stays
    d = center[:, None, :] - center[None, :, :]  # (O, O, 2): subject minus object
    theta = np.arctan2(d[..., 1], d[..., 0])  # (O, O)

    eps = GEOMETRY_EPS_M
    # Positive intersection length on both axes of the grown footprints <=> top-down IoU > 0.
    overlap = np.minimum(hi[:, None], hi[None]) - np.maximum(lo[:, None], lo[None])  # (O, O, 2)
    overlap += s.touch_margin_m
    touching = (overlap[..., 0] > eps) & (overlap[..., 1] > eps)
    below = lo[:, None] - lo[None] > eps  # (O, O, 2): object's min strictly below subject's
    above = hi[None] - hi[:, None] > eps
    inside = below[..., 0] & below[..., 1] & above[..., 0] & above[..., 1]
    gap = boxes[:, None, 2] - boxes[None, :, 5]  # (O, O): bottom_i - top_j
    on = inside & (np.abs(gap) <= s.on_tolerance_m + eps)

    # Sector in table order; a boundary value goes to the first row holding it, which is the
    # horizontal one at every diagonal (|theta| = pi/4 or 3pi/4).
    abs_t = np.abs(theta)
    sector = np.where(abs_t >= _THREE_QUARTERS, 0,
                      np.where(abs_t <= _QUARTER, 1, np.where(theta > 0, 2, 3)))
    pred = _SECTOR_PREDICATE[sector + 4 * touching]
    pred = np.where(inside.T, SURROUNDING, pred)
    pred = np.where(inside, INSIDE, pred)
    pred = np.where(on, ON, pred)
    np.fill_diagonal(pred, -1)
    return pred


def pair_predicates(
    boxes: np.ndarray, angle_bins: np.ndarray, subjects: np.ndarray, objects: np.ndarray,
    settings: RelationSettings | None = None,
) -> np.ndarray:
    """``relation_matrix(boxes, angle_bins, settings)[subjects, objects]`` without the (O, O)
    matrix: the same rules, element for element the same floating-point operations, for the
    few pairs a scene graph names (relation repair judges them after every sweep).

    Args:
        boxes: (O, 6) boxes in metres. angle_bins: (O,) yaw bins.
        subjects, objects: (P,) object indices of the pairs.
    Returns:
        (P,) int64 predicate indices; -1 where subject and object are the same object.
    """
    s = settings or _DEFAULT_SETTINGS
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    i, j = np.asarray(subjects, dtype=np.int64), np.asarray(objects, dtype=np.int64)
    lo, hi = footprint_bounds(boxes, np.asarray(angle_bins).reshape(len(boxes)))  # (O, 2) each
    center = (boxes[:, :2] + boxes[:, 3:5]) / 2  # (O, 2)
    d = center[i] - center[j]  # (P, 2): subject minus object
    theta = np.arctan2(d[:, 1], d[:, 0])  # (P,)

    eps = GEOMETRY_EPS_M
    lo_i, lo_j, hi_i, hi_j = lo[i], lo[j], hi[i], hi[j]  # (P, 2) each
    overlap = np.minimum(hi_i, hi_j) - np.maximum(lo_i, lo_j)
    overlap += s.touch_margin_m
    touching = (overlap[:, 0] > eps) & (overlap[:, 1] > eps)
    # inside: j's footprint strictly around i's; around: the reverse (relation_matrix's inside.T).
    below, above = lo_i - lo_j > eps, hi_j - hi_i > eps  # (P, 2)
    inside = below[:, 0] & below[:, 1] & above[:, 0] & above[:, 1]
    below_r, above_r = lo_j - lo_i > eps, hi_i - hi_j > eps
    around = below_r[:, 0] & below_r[:, 1] & above_r[:, 0] & above_r[:, 1]
    gap = boxes[i, 2] - boxes[j, 5]  # (P,): bottom_i - top_j
    on = inside & (np.abs(gap) <= s.on_tolerance_m + eps)

    abs_t = np.abs(theta)
    sector = np.where(abs_t >= _THREE_QUARTERS, 0,
                      np.where(abs_t <= _QUARTER, 1, np.where(theta > 0, 2, 3)))
    pred = _SECTOR_PREDICATE[sector + 4 * touching]
    pred = np.where(around, SURROUNDING, pred)
    pred = np.where(inside, INSIDE, pred)
    pred = np.where(on, ON, pred)
    return np.where(i == j, -1, pred)


def layout_relation_matrix(layout: Layout, settings: RelationSettings | None = None) -> np.ndarray:
    """:func:`relation_matrix` of a layout: (O, O) int64."""
    return relation_matrix(layout.boxes, layout.angle_bins, settings)


def relation_satisfied(
    layout: Layout, graph: SceneGraph, settings: RelationSettings | None = None
) -> np.ndarray:
    """Whether the layout realizes each relation of the graph.

    Room edges are not in ``graph.relations`` and so are not counted here.

    Returns:
        (T,) bool, one per ``graph.relations`` entry.
    Raises:
        InputError: when the layout's objects do not match the graph's.
    """
    _check_same_objects(layout, graph)
    if not graph.relations:
        return np.zeros(0, dtype=bool)
    m = layout_relation_matrix(layout, settings)
    rel = np.array([(s, _P[p], o) for s, p, o in graph.relations], dtype=np.int64)  # (T, 3)
    return m[rel[:, 0], rel[:, 2]] == rel[:, 1]


def _check_same_objects(layout: Layout, graph: SceneGraph) -> None:
    if layout.num_objects != graph.num_objects:
        raise InputError(
            f"layout has {layout.num_objects} objects but the scene graph has "
            f"{graph.num_objects}; pass the layout made for this graph"
        )
    for i, (a, b) in enumerate(zip(layout.classes, (o.cls for o in graph.objects))):
        if a != b:
            raise InputError(
                f"layout objects[{i}] is a {a!r} but scene graph objects[{i}] is a {b!r}; "
                "pass the layout made for this graph"
            )


def full_scene_graph(layout: Layout, settings: RelationSettings | None = None) -> SceneGraph:
    """The scene graph of every unordered pair, once each.

    A pair ``i < j`` appears as ``(i, p, j)``, except that an "on" pair always appears as
    ``(upper, "on", lower)``. Attributes are the layout's own (usually ``none``).
    """
    m = layout_relation_matrix(layout, settings)
    names = vocab.PREDICATES
    relations = []
    n = layout.num_objects
    for i in range(n):
        for j in range(i + 1, n):
            if m[j, i] == ON:
                relations.append((j, "on", i))
            else:
                relations.append((i, names[m[i, j]], j))
    objects = tuple(GraphObject(o.cls, o.attribute) for o in layout.objects)
    return SceneGraph(objects, tuple(relations))


# ------------------------------------------------------------------------------ attributes
@dataclass(frozen=True)
class AttributeCutoffs:
    """Per-class height and volume cut-offs for the tall/short and large/small attributes.

    An object is tall (large) when its height (volume) is at or above the class's high cut-off,
    short (small) when at or below the low cut-off, and gets no attribute in between or when
    the class was never seen or all its samples are equal.

    Members:
        height: class -> ``(low, high)`` heights in metres (the ``low_quantile`` and
            ``high_quantile`` quantiles of that class's heights).
        volume: class -> ``(low, high)`` box volumes in cubic metres.
        counts: class -> number of objects the cut-offs were computed from.
        low_quantile, high_quantile: the quantiles used (0.3 and 0.7).
    """

    height: Mapping[str, tuple[float, float]]
    volume: Mapping[str, tuple[float, float]]
    counts: Mapping[str, int]
    low_quantile: float = 0.3
    high_quantile: float = 0.7

    def __post_init__(self):
        # Private read-only copies: the caller's dicts are neither shared nor mutated.
        for name in ("height", "volume"):
            table = {}
            for cls, pair in dict(getattr(self, name)).items():
                where = f"attribute cut-offs: {name}[{cls!r}]"
                try:
                    vocab.class_index(cls, where=where)
                except ValueError as exc:
                    raise InputError(str(exc)) from None
                if (not isinstance(pair, (list, tuple)) or len(pair) != 2
                        or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                   and math.isfinite(v) for v in pair)
                        or pair[0] > pair[1]):
                    raise InputError(f"{where} must be [low, high] finite numbers with low <= high, "
                                     f"got {pair!r}")
                table[cls] = (float(pair[0]), float(pair[1]))
            object.__setattr__(self, name, MappingProxyType(table))
        counts = {k: int(v) for k, v in dict(self.counts).items()}
        object.__setattr__(self, "counts", MappingProxyType(counts))
        if set(self.height) != set(self.volume):
            raise InputError("attribute cut-offs: 'height' and 'volume' must list the same classes")
        if not 0 <= self.low_quantile <= self.high_quantile <= 1:
            raise InputError(
                f"attribute cut-offs: need 0 <= low_quantile <= high_quantile <= 1, got "
                f"{self.low_quantile}, {self.high_quantile}"
            )

    def to_json(self) -> dict:
        return {
            "format": CUTOFFS_FORMAT,
            "low_quantile": self.low_quantile,
            "high_quantile": self.high_quantile,
            "classes": {
                cls: {"height": list(self.height[cls]), "volume": list(self.volume[cls]),
                      "count": self.counts.get(cls, 0)}
                for cls in sorted(self.height, key=vocab.CLASS_INDEX.__getitem__)
            },
        }

    @classmethod
    def from_json(cls, data: Any) -> "AttributeCutoffs":
        if not isinstance(data, dict):
            raise InputError(f"attribute cut-offs: expected a JSON object, got {type(data).__name__}")
        fmt = data.get("format", CUTOFFS_FORMAT)
        if fmt != CUTOFFS_FORMAT:
            raise InputError(
                f"attribute cut-offs: unsupported format {fmt!r}; expected {CUTOFFS_FORMAT!r}"
            )
        classes = data.get("classes")
        if not isinstance(classes, dict):
            raise InputError(
                "attribute cut-offs: missing 'classes' object {class: {height, volume, count}}"
            )
        height, volume, counts = {}, {}, {}
        for name, entry in classes.items():
            if not isinstance(entry, dict) or "height" not in entry or "volume" not in entry:
                raise InputError(
                    f"attribute cut-offs: classes[{name!r}] must have 'height' and 'volume' "
                    f"[low, high] pairs, got {entry!r}"
                )
            height[name], volume[name] = entry["height"], entry["volume"]
            counts[name] = entry.get("count", 0)
        return cls(height, volume, counts, float(data.get("low_quantile", 0.3)),
                   float(data.get("high_quantile", 0.7)))


def compute_attribute_cutoffs(
    layouts: Iterable[Layout], *, low_quantile: float = 0.3, high_quantile: float = 0.7
) -> AttributeCutoffs:
    """Per-class height and volume quantiles over all objects of ``layouts``.

    Quantiles are numpy's default (linear interpolation between order statistics).
    """
    classes: list[str] = []
    sizes: list[np.ndarray] = []
    for layout in layouts:
        boxes = layout.boxes  # (O, 6)
        sizes.append(boxes[:, 3:] - boxes[:, :3])
        classes.extend(layout.classes)
    if not sizes:
        raise InputError("attribute cut-offs: no layouts given; pass at least one layout")
    size = np.concatenate(sizes)  # (N, 3)
    names = np.array(classes)
    height, volume, counts = {}, {}, {}
    q = [low_quantile, high_quantile]
    for cls in sorted(set(classes), key=vocab.CLASS_INDEX.__getitem__):
        s = size[names == cls]
        height[cls] = tuple(np.quantile(s[:, 2], q).tolist())
        volume[cls] = tuple(np.quantile(s.prod(1), q).tolist())
        counts[cls] = len(s)
    return AttributeCutoffs(height, volume, counts, low_quantile, high_quantile)


def assign_attribute(
    cutoffs: AttributeCutoffs, cls: str, size: Sequence[float], test: Literal["height", "volume"]
) -> str:
    """The attribute one test gives an object of class ``cls`` and ``size (3,)`` metres.

    ``test="height"`` gives tall/short/none, ``"volume"`` gives large/small/none.
    """
    if test == "height":
        value, table, names = float(size[2]), cutoffs.height, ("tall", "short")
    elif test == "volume":
        value = float(size[0]) * float(size[1]) * float(size[2])
        table, names = cutoffs.volume, ("large", "small")
    else:
        raise InputError(f"attribute test {test!r} is unknown; use 'height' or 'volume'")
    if cls not in table:
        return "none"
    low, high = table[cls]
    if high <= low:  # no spread: every object would be both tall and short
        return "none"
    if value >= high:
        return names[0]
    if value <= low:
        return names[1]
    return "none"


def sample_attributes(
    layout: Layout, rng: np.random.Generator, cutoffs: AttributeCutoffs
) -> list[str]:
    """Training-style attributes, one per object: half the time none, else a height or a
    volume test (equally likely) against the cut-offs, as the authors' loader does.

    Draws ``2 * O`` uniform numbers from ``rng``.
    """
    boxes = layout.boxes  # (O, 6)
    size = (boxes[:, 3:] - boxes[:, :3]).tolist()  # (O, 3)
    draw = rng.random((layout.num_objects, 2)).tolist()  # (O, 2): [use one?, which test]
    return [
        "none" if use < 0.5
        else assign_attribute(cutoffs, cls, sz, "height" if which < 0.5 else "volume")
        for cls, sz, (use, which) in zip(layout.classes, size, draw)
    ]


# -------------------------------------------------------------------------- training graphs
def _graph_with_attributes(layout: Layout, relations: Sequence[tuple[int, str, int]],
                           rng: np.random.Generator,
                           cutoffs: AttributeCutoffs | None) -> SceneGraph:
    """The scene graph of ``layout``'s objects with ``relations``: attributes drawn by
    :func:`sample_attributes` (from ``rng``, after the relations) with ``cutoffs``, else
    ``none``."""
    if cutoffs is not None:
        attributes = sample_attributes(layout, rng, cutoffs)
    else:
        attributes = ["none"] * layout.num_objects
    objects = tuple(GraphObject(o.cls, a) for o, a in zip(layout.objects, attributes))
    return SceneGraph(objects, tuple(relations))


def sample_training_graph(
    layout: Layout,
    rng: np.random.Generator,
    *,
    partners_per_object: int = 1,
    cutoffs: AttributeCutoffs | None = None,
    settings: RelationSettings | None = None,
) -> SceneGraph:
    """A training-style scene graph of a layout, as the paper samples them.

    Every "on" pair once as ``(upper, "on", lower)``, then for each object in turn up to
    ``partners_per_object`` random partners ``j`` with the relation ``(i, p, j)``, never a pair
    already used in either direction (fewer when the object has run out of partners). The room
    edges are implicit (:meth:`SceneGraph.to_indices` adds them). With ``cutoffs``, attributes
    are drawn by :func:`sample_attributes`; without, they are ``none``.

    Same ``rng`` state, same graph.
    """
    if (not isinstance(partners_per_object, (int, np.integer))
            or isinstance(partners_per_object, bool) or partners_per_object < 0):
        raise InputError(
            f"partners_per_object must be an integer >= 0, got {partners_per_object!r}"
        )
    n = layout.num_objects
    m = layout_relation_matrix(layout, settings)
    names = vocab.PREDICATES
    used = np.eye(n, dtype=bool)  # (O, O), symmetric: pair already in the graph (or i == j)
    relations: list[tuple[int, str, int]] = []
    for i, j in np.argwhere(m == ON).tolist():
        relations.append((i, "on", j))
        used[i, j] = used[j, i] = True
    if partners_per_object and n > 1:
        # One random priority per candidate; each object takes its first free partners.
        order = np.argsort(rng.random((n, n)), axis=1).tolist()  # (O, O)
        used_l = used.tolist()
        m_l = m.tolist()
        k = int(partners_per_object)
        for i in range(n):
            taken = 0
            row = used_l[i]
            for j in order[i]:
                if row[j]:
                    continue
                relations.append((i, names[m_l[i][j]], j))
                row[j] = used_l[j][i] = True
                taken += 1
                if taken == k:
                    break
    return _graph_with_attributes(layout, relations, rng, cutoffs)


def sample_neighbour_graph(
    layout: Layout,
    rng: np.random.Generator,
    *,
    nearest: int = 2,
    cutoffs: AttributeCutoffs | None = None,
    settings: RelationSettings | None = None,
) -> SceneGraph:
    """A scene graph of a layout written the way people write them: about neighbours.

    :func:`sample_training_graph` relates each object to *random* partners, which in a room
    are mostly far away ("the wardrobe is left of the lamp"); a person relates an object to
    what stands next to it ("a night stand touching the bed, a chair in front of the desk"),
    and such graphs were measured to be decoded less accurately and with more collisions.
    Here every "on" pair comes once as ``(upper, "on", lower)``; then each object that stands
    on nothing, in random order, gets one relation ``(i, p, j)`` to one of its ``nearest``
    closest partners (footprint gap, the larger of the x and y gaps) among those it is not yet
    related to and that stand on nothing themselves. Attributes as in
    :func:`sample_training_graph`.

    Same ``rng`` state, same graph.
    """
    if isinstance(nearest, bool) or not isinstance(nearest, (int, np.integer)) or nearest < 1:
        raise InputError(f"nearest must be an integer >= 1, got {nearest!r}")
    n = layout.num_objects
    m = layout_relation_matrix(layout, settings)
    lo, hi = footprint_bounds(layout.boxes, layout.angle_bins)  # (O, 2) each
    # (O, O) footprint gap: the larger of the per-axis gaps, 0 where the footprints meet.
    gap = np.maximum(np.maximum(lo[:, None] - hi[None], lo[None] - hi[:, None]), 0).max(-1)
    used = np.eye(n, dtype=bool)
    relations: list[tuple[int, str, int]] = []
    carried = set()
    for i, j in np.argwhere(m == ON).tolist():
        relations.append((i, "on", j))
        used[i, j] = used[j, i] = True
        carried.add(i)
    for i in rng.permutation(n).tolist():
        if i in carried:
            continue
        partners = [j for j in np.argsort(gap[i], kind="stable").tolist()
                    if not used[i, j] and j not in carried]
        if not partners:
            continue
        j = partners[int(rng.integers(min(nearest, len(partners))))]
        relations.append((i, vocab.PREDICATES[m[i, j]], j))
        used[i, j] = used[j, i] = True
    return _graph_with_attributes(layout, relations, rng, cutoffs)


def random_sub_layout(layout: Layout, rng: np.random.Generator) -> Layout:
    """A random subset of 2..O of the layout's objects, in their order, supports kept.

    An object that stands on another keeps its support (a lamp is not left floating where the
    night stand was).
    """
    n = layout.num_objects
    k = int(rng.integers(2, n + 1))
    keep = np.zeros(n, bool)
    keep[rng.choice(n, size=k, replace=False)] = True
    on = layout_relation_matrix(layout) == ON  # (O, O): i on j
    for _ in range(3):  # supports of supports (lamp on a book on a stand) are rare but possible
        keep |= (on & keep[:, None]).any(0)
    idx = np.flatnonzero(keep)
    objs = [layout.objects[i] for i in idx]
    return Layout(layout.room_size, tuple(objs))
