"""Layouts: a room size and, per object, a 3D box and a yaw bin.

Conventions (used everywhere in sln-mitsuba, converted only at the edges):

* Metres, Z up, room frame: the origin is the room's min corner, the room spans
  ``[0, X] x [0, Y] x [0, Z]``; the floor is ``z = 0``. The default camera stands at the
  ``y = 0`` wall looking towards ``+Y``, so "behind" means larger Y and "left of" smaller X.
* ``box = [minx, miny, minz, maxx, maxy, maxz]`` is the object's *unrotated* (canonical) extent
  placed at its position: its centre is the object's position and its side lengths are the
  object's width (local x), depth (local y) and height.
* ``angle_bin`` k in 0..23 is the yaw ``k * 15`` degrees, counter-clockwise seen from above,
  about the box centre. In its canonical pose an object's front (the foot of a bed, the doors of a
  wardrobe, the open side of a chair) faces ``-Y``; yaw rotates that front direction.
* The network's normalized form divides every box coordinate by the room size per axis, so
  boxes inside the room lie in ``[0, 1]``. :func:`normalize_boxes` and :func:`denormalize_boxes`
  are the only conversions.

JSON form (``"format": "sln-layout/1"``)::

    {"format": "sln-layout/1", "room": {"size": [4.0, 3.5, 2.7]},
     "objects": [{"class": "double_bed", "box": [...6 numbers...], "angle_bin": 0,
                  "attribute": "none"}]}
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..graph import vocab
from ..errors import MAX_LENGTH_M, MAX_OBJECTS, InputError, read_json_file, short_repr

LAYOUT_FORMAT = "sln-layout/1"
OUTSIDE_TOLERANCE_M = 0.05  # boxes may stick out of the room by this much (rounding, rugs)


@dataclass(frozen=True)
class LayoutObject:
    """One placed object. ``box`` is ``(minx, miny, minz, maxx, maxy, maxz)`` in metres."""

    cls: str
    box: tuple[float, float, float, float, float, float]
    angle_bin: int = 0
    attribute: str = "none"

    @property
    def center(self) -> np.ndarray:
        b = np.asarray(self.box)
        return (b[:3] + b[3:]) / 2

    @property
    def size(self) -> np.ndarray:
        b = np.asarray(self.box)
        return b[3:] - b[:3]

    @property
    def yaw(self) -> float:
        """Yaw in radians, counter-clockwise from above."""
        return bin_to_yaw(self.angle_bin)


@dataclass(frozen=True)
class Layout:
    """A validated room layout (see the module docstring for conventions).

    Members:
        room_size: ``(X, Y, Z)`` in metres.
        objects: O placed objects.
    """

    room_size: tuple[float, float, float]
    objects: tuple[LayoutObject, ...]

    def __post_init__(self):
        try:
            object.__setattr__(self, "room_size", tuple(float(v) for v in self.room_size))
            objs = tuple(
                LayoutObject(o.cls, tuple(float(v) for v in o.box), int(o.angle_bin), o.attribute)
                for o in self.objects
            )
        except OverflowError:
            raise InputError(f"layout: a number of room.size or of a box is too large (the "
                             f"limit is {MAX_LENGTH_M:g} m)") from None
        object.__setattr__(self, "objects", objs)
        self.validate()

    def validate(self, tolerance: float = OUTSIDE_TOLERANCE_M, *, _arrays=None,
                 _rows_valid: bool = False) -> None:
        """Raise InputError naming the first problem.

        Private, for :meth:`from_arrays` and :func:`layouts_from_arrays`: ``_arrays``, the
        objects' ``(boxes (O, 6), bins (O,))`` (saves their rebuild); ``_rows_valid``, the
        caller found every object valid by :func:`_rows_valid` with this tolerance.
        """
        size = np.asarray(self.room_size)
        if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise InputError(
                f"layout: room.size must be three positive finite numbers [X, Y, Z] in metres, "
                f"got {list(self.room_size)}"
            )
        if np.any(size > MAX_LENGTH_M):
            raise InputError(f"layout: room.size {list(self.room_size)} exceeds the limit of "
                             f"{MAX_LENGTH_M:g} m per side")
        if not self.objects:
            raise InputError("layout: 'objects' is empty; a layout needs at least one object")
        if len(self.objects) > MAX_OBJECTS:
            raise InputError(f"layout: {len(self.objects)} objects; the limit is {MAX_OBJECTS}")
        with np.errstate(all="ignore"):  # absurd numbers are reported below, not warned about
            if self._valid_fast(size, tolerance, _arrays, _rows_valid):
                return
            self._report(size, tolerance)

    def _report(self, size: np.ndarray, tolerance: float) -> None:
        """Something is wrong: name the first bad field (every object outside the room)."""
        outside = []
        for i, o in enumerate(self.objects):
            where = f"layout: objects[{i}]"
            try:
                vocab.class_index(o.cls, where=f"{where}.class")
                vocab.attribute_index(o.attribute, where=f"{where}.attribute")
            except ValueError as exc:
                raise InputError(str(exc)) from None
            b = np.asarray(o.box, dtype=float)
            if b.shape != (6,) or not np.all(np.isfinite(b)):
                raise InputError(
                    f"{where}.box must be 6 finite numbers [minx, miny, minz, maxx, maxy, maxz], "
                    f"got {list(o.box)}"
                )
            if np.any(np.abs(b) > MAX_LENGTH_M):
                raise InputError(f"{where}.box {list(o.box)} has coordinates beyond the limit "
                                 f"of +-{MAX_LENGTH_M:g} m")
            if np.any(b[3:] <= b[:3]):
                raise InputError(
                    f"{where}.box {np.round(b, 4).tolist()} is inverted or flat; each max must "
                    "exceed its min"
                )
            # Before the footprint test: a bad bin would otherwise be reported as 'outside'.
            if not 0 <= o.angle_bin < vocab.NUM_ANGLE_BINS:
                raise InputError(
                    f"{where}.angle_bin {o.angle_bin} is out of range; use 0..{vocab.NUM_ANGLE_BINS - 1}"
                )
            lo, hi = footprint_bounds(b[None], np.array([o.angle_bin]))
            lo, hi = np.r_[lo[0], b[2]], np.r_[hi[0], b[5]]
            if np.any(lo < -tolerance) or np.any(hi > size + tolerance):
                outside.append((i, o, b, hi - lo))
        if not outside:
            return
        i, o, b, extent = outside[0]
        where = f"layout: objects[{i}] ({o.cls}) box {np.round(b, 3).tolist()} at angle bin " \
                f"{o.angle_bin}"
        big = [k for k in range(3) if extent[k] > size[k] + tolerance]
        if big:
            k = big[0]
            msg = (f"{where} lies outside the room [0, 0, 0]..{size.tolist()}: it is "
                   f"{extent[k]:.3g} m along {'XYZ'[k]}, larger than the room; shrink it or "
                   "enlarge room.size")
        else:
            msg = (f"{where} lies outside the room [0, 0, 0]..{size.tolist()} by more than "
                   f"{tolerance} m; move it inside")
        if len(outside) > 1:
            more = ", ".join(f"objects[{j}] ({q.cls})" for j, q, _, _ in outside[1:6])
            msg += (f"; {len(outside) - 1} more outside: {more}"
                    + (", ..." if len(outside) > 6 else ""))
        raise InputError(msg)

    def _valid_fast(self, size: np.ndarray, tolerance: float, arrays=None,
                    rows_valid: bool = False) -> bool:
        """All of :meth:`validate`'s per-object checks at once (vectorized); False when any
        fails, so that the slow loop can report it. Loading 50,000 rooms depends on this.
        ``arrays``: the objects' ``(boxes, bins)`` when the caller has them; ``rows_valid``:
        the caller has checked them."""
        objs = self.objects
        if any(o.cls == vocab.ROOM_CLASS or o.cls not in vocab.CLASS_INDEX
               or o.attribute not in vocab.ATTRIBUTE_INDEX for o in objs):
            return False
        if rows_valid:
            return True
        if arrays is not None:
            b, bins = arrays
        else:
            try:
                b = np.array([o.box for o in objs], dtype=float)  # (O, 6)
                bins = np.array([o.angle_bin for o in objs], dtype=np.int64)  # (O,)
            except (ValueError, TypeError, OverflowError):
                return False
        if b.shape != (len(objs), 6) or bins.shape != (len(objs),):
            return False
        return bool(_rows_valid(b, bins, size, tolerance).all())

    # ------------------------------------------------------------------------------- arrays
    @property
    def num_objects(self) -> int:
        return len(self.objects)

    @property
    def classes(self) -> list[str]:
        return [o.cls for o in self.objects]

    @property
    def boxes(self) -> np.ndarray:
        """(O, 6) float64 boxes in metres."""
        return np.array([o.box for o in self.objects], dtype=np.float64).reshape(-1, 6)

    @property
    def angle_bins(self) -> np.ndarray:
        """(O,) int64 yaw bins in 0..23."""
        return np.array([o.angle_bin for o in self.objects], dtype=np.int64)

    def normalized_boxes(self) -> np.ndarray:
        """(O, 6) boxes divided by the room size per axis."""
        return normalize_boxes(self.boxes, self.room_size)

    @classmethod
    def from_arrays(
        cls,
        room_size: Sequence[float],
        classes: Sequence[str],
        boxes: np.ndarray,
        angle_bins: Sequence[int],
        attributes: Sequence[str] | None = None,
        *,
        normalized: bool = False,
        clip_to_room: bool = False,
    ) -> "Layout":
        """Build from arrays: ``boxes (O, 6)`` in metres, or room-normalized with ``normalized``.

        ``clip_to_room`` moves (never resizes, unless larger than the room) boxes that a network
        placed partly outside the room back inside, so that generated layouts always validate.
        """
        boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
        if normalized:
            boxes = denormalize_boxes(boxes, room_size)
        angle_bins = np.asarray(angle_bins, dtype=np.int64) % vocab.NUM_ANGLE_BINS
        if clip_to_room:
            boxes = clip_boxes_to_room(boxes, angle_bins, room_size)
        return cls._build(room_size, classes, boxes, angle_bins, attributes)

    @classmethod
    def _build(cls, room_size, classes, boxes: np.ndarray, angle_bins: np.ndarray, attributes,
               rows_valid: bool = False) -> "Layout":
        """What ``cls(room_size, objects)`` makes of float64 ``boxes (O, 6)`` and int64
        ``angle_bins (O,)`` in 0..23, minus __post_init__'s rebuild of objects that already
        hold floats and ints and of the arrays that validation needs (sampling builds 128
        layouts per batch). ``rows_valid``: see :meth:`validate`."""
        attributes = attributes if attributes is not None else ["none"] * len(classes)
        objs = tuple(
            LayoutObject(c, tuple(b), a, attr)
            for c, b, a, attr in zip(classes, boxes.tolist(), angle_bins.tolist(), attributes,
                                     strict=True)
        )
        layout = object.__new__(cls)
        try:
            object.__setattr__(layout, "room_size", tuple(float(v) for v in room_size))
        except OverflowError:
            raise InputError(f"layout: a number of room.size or of a box is too large (the "
                             f"limit is {MAX_LENGTH_M:g} m)") from None
        object.__setattr__(layout, "objects", objs)
        layout.validate(_arrays=(boxes, angle_bins), _rows_valid=rows_valid)
        return layout

    @classmethod
    def unchecked(cls, room_size, classes, boxes, angle_bins, attributes=None) -> "Layout":
        """A layout built *without* validation: boxes may leave the room (a generator's raw
        output). Only for reporting what a network emitted; everything else takes validated
        layouts."""
        boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
        bins = np.asarray(angle_bins, dtype=np.int64) % vocab.NUM_ANGLE_BINS
        attributes = attributes if attributes is not None else ["none"] * len(classes)
        objs = tuple(LayoutObject(c, tuple(b.tolist()), int(a), attr)
                     for c, b, a, attr in zip(classes, boxes, bins, attributes, strict=True))
        layout = object.__new__(cls)
        object.__setattr__(layout, "room_size", tuple(float(v) for v in room_size))
        object.__setattr__(layout, "objects", objs)
        return layout

    # ---------------------------------------------------------------------------------- JSON
    def to_json(self) -> dict:
        return {
            "format": LAYOUT_FORMAT,
            "room": {"size": [round(v, 6) for v in self.room_size]},
            "objects": [
                {"class": o.cls, "box": [round(v, 6) for v in o.box], "angle_bin": o.angle_bin,
                 "attribute": o.attribute}
                for o in self.objects
            ],
        }

    @classmethod
    def from_json(cls, data: Any) -> "Layout":
        if not isinstance(data, dict):
            raise InputError(f"layout: expected a JSON object, got {type(data).__name__}")
        fmt = data.get("format", LAYOUT_FORMAT)
        if fmt != LAYOUT_FORMAT:
            raise InputError(f"layout: unsupported format {short_repr(fmt)}; expected "
                             f"{LAYOUT_FORMAT!r}")
        room = data.get("room")
        if not isinstance(room, dict) or "size" not in room:
            raise InputError('layout: missing "room": {"size": [X, Y, Z]} (metres)')
        size = room["size"]
        if not isinstance(size, list) or len(size) != 3 or not all(_is_number(v) for v in size):
            raise InputError(f"layout: room.size must be [X, Y, Z] numbers, got "
                             f"{short_repr(size)}")
        size = [_length(v, "layout: room.size") for v in size]
        objects = data.get("objects")
        if not isinstance(objects, list):
            raise InputError("layout: missing 'objects' list")
        if len(objects) > MAX_OBJECTS:
            raise InputError(f"layout: {len(objects)} objects; the limit is {MAX_OBJECTS}")
        objs = []
        for i, item in enumerate(objects):
            where = f"layout: objects[{i}]"
            if not isinstance(item, dict) or "class" not in item or "box" not in item:
                raise InputError(f"{where} must have 'class' and 'box', got {short_repr(item)}")
            box = item["box"]
            if not isinstance(box, list) or len(box) != 6 or not all(_is_number(v) for v in box):
                raise InputError(
                    f"{where}.box must be 6 numbers [minx, miny, minz, maxx, maxy, maxz], got "
                    f"{short_repr(box)}"
                )
            box = [_length(v, f"{where}.box") for v in box]
            angle = item.get("angle_bin", 0)
            if not isinstance(angle, int) or isinstance(angle, bool):
                raise InputError(f"{where}.angle_bin must be an integer 0..23, got "
                                 f"{short_repr(angle)}")
            if not 0 <= angle < vocab.NUM_ANGLE_BINS:
                raise InputError(f"{where}.angle_bin {short_repr(angle)} is out of range; use "
                                 f"0..{vocab.NUM_ANGLE_BINS - 1}")
            cls_name, attribute = item["class"], item.get("attribute", "none")
            for key, value in (("class", cls_name), ("attribute", attribute)):
                if not isinstance(value, str):
                    raise InputError(f"{where}.{key} must be a name (a string), got "
                                     f"{short_repr(value)}")
            objs.append(LayoutObject(cls_name, tuple(box), angle, attribute))
        return cls(tuple(size), tuple(objs))


def layouts_from_arrays(room_sizes: Sequence[Sequence[float]], classes: Sequence[Sequence[str]],
                        boxes: np.ndarray, angle_bins: np.ndarray,
                        attributes: Sequence[Sequence[str]]) -> list[Layout]:
    """``Layout.from_arrays`` of many layouts whose objects are stacked, graph after graph:
    the same Layouts (and InputErrors) as one call each, with the per-object checks of
    validation done once for all rows.

    Args:
        room_sizes: G rooms ``(X, Y, Z)`` metres. classes, attributes: G lists (O_g names).
        boxes: (M, 6) metres, M = sum of O_g. angle_bins: (M,) yaw bins.
    """
    counts = [len(c) for c in classes]
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    bins = np.asarray(angle_bins, dtype=np.int64) % vocab.NUM_ANGLE_BINS
    if boxes.shape[0] != sum(counts) or bins.shape != (sum(counts),):
        raise ValueError(f"layouts_from_arrays: {sum(counts)} objects but boxes {boxes.shape} "
                         f"and angle_bins {bins.shape}")
    try:
        size = np.repeat(np.asarray(room_sizes, dtype=np.float64).reshape(-1, 3), counts, axis=0)
    except (ValueError, TypeError, OverflowError):
        size = None  # a bad room: each layout reports its own
    ok = np.zeros(len(bins), dtype=bool)
    if size is not None:
        with np.errstate(all="ignore"):
            ok = _rows_valid(boxes, bins, size, OUTSIDE_TOLERANCE_M)
    layouts, end = [], 0
    for room, cls_g, attr_g, n in zip(room_sizes, classes, attributes, counts, strict=True):
        rows = slice(end, end + n)
        layouts.append(Layout._build(room, cls_g, boxes[rows], bins[rows], attr_g,
                                     rows_valid=bool(ok[rows].all())))
        end += n
    return layouts


def _rows_valid(b: np.ndarray, bins: np.ndarray, size: np.ndarray, tolerance: float) -> np.ndarray:
    """(O,) bool, per object what validation checks of its box and bin: 6 finite numbers,
    each max above its min, a bin in 0..23, and the rotated footprint and the height inside
    the room within ``tolerance``. ``b (O, 6)``, ``bins (O,)``; ``size``: (3,) metres or (O, 3),
    each row's room. Call under ``np.errstate(all="ignore")``."""
    size = np.asarray(size, dtype=np.float64)
    ok = np.isfinite(b).all(1) & (b[:, 3:] > b[:, :3]).all(1)
    ok &= (bins >= 0) & (bins < vocab.NUM_ANGLE_BINS)
    lo, hi = footprint_bounds(b, bins)  # (O, 2) each
    ok &= ~((lo < -tolerance).any(1) | (hi > size[..., :2] + tolerance).any(1)
            | (b[:, 2] < -tolerance) | (b[:, 5] > size[..., 2] + tolerance))
    return ok


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _length(v, where: str) -> float:
    """A JSON number as a float; an integer beyond the float range is refused here."""
    try:
        return float(v)
    except OverflowError:
        raise InputError(f"{where} holds {short_repr(v)}, beyond the limit of "
                         f"{MAX_LENGTH_M:g} m") from None


def load_layout(path) -> Layout:
    data = read_json_file(path, what="layout")
    try:
        return Layout.from_json(data)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


# ------------------------------------------------------------------------------ conversions
def bin_to_yaw(angle_bin) -> float | np.ndarray:
    """Angle bin(s) to yaw in radians."""
    return np.asarray(angle_bin) * (2 * math.pi / vocab.NUM_ANGLE_BINS) if np.ndim(angle_bin) \
        else float(angle_bin) * (2 * math.pi / vocab.NUM_ANGLE_BINS)


def yaw_to_bin(yaw) -> np.ndarray:
    """Yaw in radians to the nearest angle bin (circular)."""
    return np.round(np.asarray(yaw) / (2 * math.pi / vocab.NUM_ANGLE_BINS)).astype(np.int64) % \
        vocab.NUM_ANGLE_BINS


def normalize_boxes(boxes: np.ndarray, room_size: Sequence[float]) -> np.ndarray:
    """``boxes (..., 6)`` metres -> room-normalized (divided per axis by the room size)."""
    size = np.asarray(room_size, dtype=np.float64)
    return np.asarray(boxes, dtype=np.float64) / np.concatenate([size, size])


def denormalize_boxes(boxes: np.ndarray, room_size: Sequence[float]) -> np.ndarray:
    """Inverse of :func:`normalize_boxes`."""
    size = np.asarray(room_size, dtype=np.float64)
    return np.asarray(boxes, dtype=np.float64) * np.concatenate([size, size])


def footprint_corners(boxes: np.ndarray, angle_bins: np.ndarray) -> np.ndarray:
    """Top-down corners of the rotated footprints.

    Args:
        boxes: (O, 6) boxes. angle_bins: (O,) yaw bins.
    Returns:
        (O, 4, 2) xy corners, counter-clockwise.
    """
    boxes = np.asarray(boxes, dtype=np.float64)
    center = (boxes[:, :2] + boxes[:, 3:5]) / 2  # (O, 2)
    half = (boxes[:, 3:5] - boxes[:, :2]) / 2  # (O, 2)
    signs = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64)  # (4, 2)
    local = signs[None] * half[:, None]  # (O, 4, 2)
    yaw = np.asarray(angle_bins, dtype=np.float64) * (2 * math.pi / vocab.NUM_ANGLE_BINS)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    x = c * local[..., 0] - s * local[..., 1]
    y = s * local[..., 0] + c * local[..., 1]
    return np.stack([x, y], -1) + center[:, None]


def footprint_bounds(boxes: np.ndarray, angle_bins: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned xy bounds of the rotated footprints: two (O, 2) arrays (min, max).

    The same numbers as the min and max of :func:`footprint_corners`, bit for bit, without
    building the corners (this runs a dozen times per sampled layout). With ``A = c * hx`` and
    ``B = s * hy`` the corners' x offsets are ``+-A +- B`` in all four sign combinations, each
    rounded once; since rounding is monotonic and symmetric, their largest is exactly
    ``|A| + |B|`` rounded and their smallest its negative, and adding the centre (rounded
    once more) keeps the order. Likewise for y with ``s * hx`` and ``c * hy``. Only where a
    sum is not finite (infinite boxes, where the corners mix ``inf - inf = nan``) do we build
    the corners.
    """
    boxes = np.asarray(boxes, dtype=np.float64)
    center = (boxes[:, :2] + boxes[:, 3:5]) / 2  # (O, 2), as footprint_corners
    half = (boxes[:, 3:5] - boxes[:, :2]) / 2  # (O, 2)
    yaw = np.asarray(angle_bins, dtype=np.float64) * (2 * math.pi / vocab.NUM_ANGLE_BINS)
    # (O, 2) half extents: [|c hx| + |s hy|, |c hy| + |s hx|].
    ext = np.abs(np.cos(yaw)[:, None] * half) + np.abs(np.sin(yaw)[:, None] * half)[:, ::-1]
    if not math.isfinite(ext.sum()):  # (a finite sum that overflows only costs the slow way)
        corners = footprint_corners(boxes, angle_bins)
        return corners.min(1), corners.max(1)
    return center - ext, center + ext


def clip_boxes_to_room(boxes: np.ndarray, angle_bins: np.ndarray, room_size) -> np.ndarray:
    """Translate each box (O, 6) so its rotated footprint and height lie inside the room."""
    boxes = np.array(boxes, dtype=np.float64)
    size = np.asarray(room_size, dtype=np.float64)
    lo, hi = footprint_bounds(boxes, angle_bins)
    lo = np.concatenate([lo, boxes[:, 2:3]], 1)
    hi = np.concatenate([hi, boxes[:, 5:6]], 1)
    # shift = amount to move so that lo >= 0 and hi <= size; if too big, centre it
    shift = np.where(lo < 0, -lo, 0.0) + np.where(hi > size, size - hi, 0.0)
    too_big = (hi - lo) > size
    shift = np.where(too_big, size / 2 - (lo + hi) / 2, shift)
    boxes[:, :3] += shift
    boxes[:, 3:] += shift
    return boxes
