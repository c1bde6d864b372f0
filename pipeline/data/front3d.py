"""3D-FRONT rooms in the ATISS per-room ``boxes.npz`` layout, as our layouts.

For those who hold 3D-FRONT (licence-bound, not downloadable here) and ran ATISS's
``scripts/preprocess_data.py``: every room folder holds a ``boxes.npz`` with

====================== ============ ==================================================
key                    shape        meaning (ATISS, **y up**: x, z span the floor)
====================== ============ ==================================================
``class_labels``       (N, C)       one-hot rows over the dataset's class list
``translations``       (N, 3)       box centre minus ``floor_plan_centroid``
``sizes``              (N, 3)       half extents along the object's own x, y (up), z
``angles``             (N, 1)       yaw about +y in radians (ATISS ``z_angle``)
``floor_plan_vertices`` (V, 3)      floor mesh vertices, world coordinates (optional)
``floor_plan_faces``   (F, 3)       floor mesh triangles
``floor_plan_centroid`` (3,)        centre of the floor plan's bounding box (optional, 0)
``scene_id``, ...      ()           room id (and uids, jids, json_path, room_layout)
====================== ============ ==================================================

**Class list.** ATISS's ``class_labels`` is the sorted list of the dataset's object types
followed by ``"start"`` and ``"end"`` (``ThreedFront.class_labels``); the preprocessing writes it
to ``dataset_stats.txt``. For the bedroom filter that is the 21 classes of
:data:`pipeline.graph.vocab.FRONT_BEDROOM_CLASSES` in alphabetical order, then start and end: C = 23
(:data:`ATISS_BEDROOM_CLASSES`). A different filter or version gives a different list: pass it
(``class_labels=``, or :func:`read_class_labels` of that ``dataset_stats.txt``). Rows labelled
start/end are skipped, names outside our vocabulary are mapped by ``class_map`` or skipped (or
rejected with ``unknown="error"``).

**Axes.** 3D-FUTURE models face ``+z`` in ATISS's frame and turn by ``angle`` about ``+y``
(right-handed). Our frame is Z up with canonical front ``-Y``: ``X = x``, ``Y = -z``, ``Z = y``
is a right-handed relabelling under which a turn by ``angle`` about ``+y`` is the same turn
about ``+Z`` (counter-clockwise from above) and ``+z`` becomes ``-Y``. So ``yaw = angle`` and
the angle bin is the nearest multiple of 15 degrees. The object's width (our local x) is
``2 * sizes[0]``, its depth (local y) ``2 * sizes[2]`` and its height ``2 * sizes[1]``.

**Room frame.** The origin is the min corner of the floor plan's bounding box: ``X = x -
min x``, ``Y = max z - z`` (so the room's ``y = 0`` wall is ATISS's ``max z`` side), ``Z = y -
floor y``. The room size is the bounding box. A file without a floor plan (a generator's output) gets
the bounds of its objects' rotated footprints instead, with the floor at ``y = 0`` (or the
lowest object bottom, if lower) and the centroid 0. ATISS stores no ceiling height, so the height is
``room_height`` when given, else the highest object top or 2.8 m, whichever is larger.
3D-FRONT boxes sometimes poke out of the floor plan; by default (``clip_to_room``) such a box
is moved back inside (never resized) and counted in :attr:`Front3DRoom.clipped`.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Literal, Mapping, Sequence

import numpy as np

from ..graph import vocab
from ..errors import InputError
from .layout import Layout, clip_boxes_to_room, footprint_bounds, yaw_to_bin

# ATISS's bedroom class list: sorted object types, then the two sequence tokens.
ATISS_BEDROOM_CLASSES: tuple[str, ...] = (tuple(sorted(vocab.FRONT_BEDROOM_CLASSES))
                                          + ("start", "end"))
ATISS_TOKENS = frozenset({"start", "end"})
DEFAULT_ROOM_HEIGHT_M = 2.8
REQUIRED_KEYS = ("class_labels", "translations", "sizes", "angles")
FLOOR_PLAN_KEYS = ("floor_plan_vertices", "floor_plan_centroid")  # optional: see below


@dataclass(frozen=True)
class Front3DRoom:
    """One converted room.

    Members:
        layout: the room as our :class:`~pipeline.data.layout.Layout` (objects in file order,
            skipped rows left out).
        scene_id: the npz ``scene_id`` (or the folder name when absent).
        source_rows: (O,) the npz row of each layout object.
        skipped: ``(row, label)`` of rows not converted (start/end tokens, unknown classes).
        clipped: number of boxes moved back inside the room by more than 1 mm.
        floor_polygon: (V, 2) the floor plan's vertices in the room frame (x, y), metres.
        origin_world: (3,) ATISS world point (x, y, z) of our room origin.
    """

    layout: Layout
    scene_id: str
    source_rows: tuple[int, ...]
    skipped: tuple[tuple[int, str], ...]
    clipped: int
    floor_polygon: np.ndarray
    origin_world: tuple[float, float, float]


def read_class_labels(path) -> tuple[str, ...]:
    """``class_labels`` of an ATISS ``dataset_stats.txt`` (JSON) file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"ATISS stats file {str(path)!r} does not exist; check the path") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"cannot read ATISS stats file {str(path)!r}: {exc}") from None
    labels = data.get("class_labels") if isinstance(data, dict) else None
    if not isinstance(labels, list) or not all(isinstance(x, str) for x in labels) or not labels:
        raise InputError(f"{path}: no 'class_labels' list of names; pass the dataset_stats.txt "
                         "written by ATISS's preprocess_data.py")
    return tuple(labels)


def _array(data, key, path, shape_doc):
    if key not in data:
        raise InputError(f"{path}: missing key {key!r} ({shape_doc}); is this an ATISS "
                         "boxes.npz?")
    try:
        arr = np.asarray(data[key], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{path}: {key!r} must be numeric ({shape_doc})") from None
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{path}: {key!r} has non-finite values; the file is damaged")
    return arr


def load_front3d_room(
    path,
    *,
    class_labels: Sequence[str] | None = None,
    class_map: Mapping[str, str] | None = None,
    unknown: Literal["skip", "error"] = "skip",
    room_height: float | None = None,
    clip_to_room: bool = True,
) -> Front3DRoom:
    """Read one ATISS ``boxes.npz`` (or its folder) as a layout.

    Args:
        path: the ``boxes.npz`` file, or a room folder holding one.
        class_labels: names of the one-hot columns (default :data:`ATISS_BEDROOM_CLASSES`).
        class_map: extra ``{their name: our class}`` (e.g. ``{"lamp": "table_lamp"}``); our
            own class names map to themselves.
        unknown: what to do with a name that is neither ours nor in ``class_map``.
        room_height: ceiling height in metres (default: max(2.8, highest object top)).
        clip_to_room: move boxes that stick out of the floor plan's bounds back inside.
    Raises:
        InputError: a missing file or key, wrong shapes, rows that are not one-hot, an
            unknown class with ``unknown="error"``, a room with no convertible object.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "boxes.npz"
    if unknown not in ("skip", "error"):
        raise InputError(f"unknown = {unknown!r} is invalid; use 'skip' or 'error'")
    labels = tuple(class_labels) if class_labels is not None else ATISS_BEDROOM_CLASSES
    mapping = {c: c for c in vocab.OBJECT_CLASSES[1:]}
    for theirs, ours in (class_map or {}).items():
        try:
            vocab.class_index(ours, where=f"class_map[{theirs!r}]")
        except ValueError as exc:
            raise InputError(str(exc)) from None
        mapping[theirs] = ours
    try:
        npz = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise InputError(f"3D-FRONT file {str(path)!r} does not exist; pass an ATISS room "
                         "folder or its boxes.npz") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read {str(path)!r} as an npz archive: {exc}") from None
    with npz as data:
        onehot = _array(data, "class_labels", path, "(N, C) one-hot")
        trans = _array(data, "translations", path, "(N, 3) metres")
        sizes = _array(data, "sizes", path, "(N, 3) half extents")
        angles = _array(data, "angles", path, "(N, 1) radians")
        # A generator's output often has no floor plan: the room is then the objects' bounds.
        verts = (_array(data, "floor_plan_vertices", path, "(V, 3)")
                 if "floor_plan_vertices" in data else None)
        centroid = (_array(data, "floor_plan_centroid", path, "(3,)")
                    if "floor_plan_centroid" in data else np.zeros(3))
        scene_id = str(np.asarray(data["scene_id"])) if "scene_id" in data else path.parent.name

    n = len(onehot)
    if onehot.ndim != 2 or onehot.shape[1] != len(labels):
        raise InputError(
            f"{path}: class_labels has shape {list(onehot.shape)} but the class list has "
            f"{len(labels)} names; pass the class list this file was made with "
            "(class_labels=..., e.g. read_class_labels('dataset_stats.txt'))")
    for key, arr, want in (("translations", trans, (n, 3)), ("sizes", sizes, (n, 3))):
        if arr.shape != want:
            raise InputError(f"{path}: {key} has shape {list(arr.shape)}, expected {list(want)}")
    angles = angles.reshape(-1)
    if angles.shape != (n,):
        raise InputError(f"{path}: angles has {angles.size} values for {n} objects; "
                         "expected (N, 1)")
    if verts is not None and (verts.ndim != 2 or verts.shape[1] != 3 or len(verts) < 3):
        raise InputError(f"{path}: floor_plan_vertices has shape {list(verts.shape)}, "
                         "expected (V >= 3, 3)")
    if centroid.shape != (3,):
        raise InputError(f"{path}: floor_plan_centroid has shape {list(centroid.shape)}, "
                         "expected [3]")
    if np.any(sizes <= 0):
        row = int(np.argwhere(np.any(sizes <= 0, axis=1))[0, 0])
        raise InputError(f"{path}: sizes[{row}] = {sizes[row].tolist()} must be positive "
                         "half extents")
    hot = onehot.argmax(1) if n else np.zeros(0, dtype=np.int64)
    for i in range(n):
        row = onehot[i]
        if not (abs(row.sum() - 1) < 1e-4 and abs(row[hot[i]] - 1) < 1e-4):
            raise InputError(f"{path}: class_labels[{i}] is not one-hot (sum {row.sum():.3f}); "
                             "expected a single 1 per row")

    keep, names, skipped = [], [], []
    for i in range(n):
        label = labels[hot[i]]
        if label in ATISS_TOKENS:
            skipped.append((i, label))
            continue
        ours = mapping.get(label)
        if ours is None:
            if unknown == "error":
                raise InputError(
                    f"{path}: row {i} has class {label!r}, which is not one of ours; map it with "
                    f"class_map={{{label!r}: ...}} or pass unknown='skip'")
            skipped.append((i, label))
            continue
        keep.append(i)
        names.append(ours)
    if not keep:
        raise InputError(f"{path}: no object with a known class (skipped {len(skipped)} rows); "
                         "check class_labels / class_map")

    world = trans[keep] + centroid  # (O, 3)
    half = sizes[keep]  # (O, 3): x, y (up), z
    bins = yaw_to_bin(angles[keep])  # (O,)
    if verts is None:
        verts = _bounds_floor_plan(world, half, bins)
    # ATISS world (x, y up, z) -> our room frame (X = x - min x, Y = max z - z, Z = y - floor).
    x_min, z_max = float(verts[:, 0].min()), float(verts[:, 2].max())
    floor_y = float(verts[:, 1].min())
    room_x = float(verts[:, 0].max()) - x_min
    room_y = z_max - float(verts[:, 2].min())
    if room_x <= 0 or room_y <= 0:
        raise InputError(f"{path}: the floor plan is degenerate ({room_x:.3f} x {room_y:.3f} m)")
    cx = world[:, 0] - x_min
    cy = z_max - world[:, 2]
    cz = world[:, 1] - floor_y
    boxes = np.stack([cx - half[:, 0], cy - half[:, 2], cz - half[:, 1],
                      cx + half[:, 0], cy + half[:, 2], cz + half[:, 1]], 1)  # (O, 6)
    top = float(boxes[:, 5].max())
    if room_height is None:
        height = max(DEFAULT_ROOM_HEIGHT_M, math.ceil(top * 1000) / 1000)
    else:
        if not (isinstance(room_height, (int, float)) and math.isfinite(room_height)
                and room_height > 0):
            raise InputError(f"room_height = {room_height!r} is invalid; give metres > 0")
        height = float(room_height)
    size = (room_x, room_y, height)
    clipped = 0
    if clip_to_room:
        moved = clip_boxes_to_room(boxes, bins, size)
        # float32 files leave wall-flush boxes ~1e-7 m out: count only real moves (> 1 mm)
        clipped = int(np.sum(np.any(np.abs(moved - boxes) > 1e-3, axis=1)))
        boxes = moved
    try:
        layout = Layout.from_arrays(size, names, boxes, bins)
    except InputError as exc:
        raise InputError(f"{path}: {exc} (load with clip_to_room=True to move boxes "
                         "inside)") from None
    polygon = np.stack([verts[:, 0] - x_min, z_max - verts[:, 2]], 1)  # (V, 2)
    return Front3DRoom(layout, scene_id, tuple(keep), tuple(skipped), clipped, polygon,
                       (x_min, floor_y, z_max))


def _bounds_floor_plan(world: np.ndarray, half: np.ndarray, bins: np.ndarray) -> np.ndarray:
    """A rectangular stand-in floor plan (4, 3) for a file without one: the bounds of the
    objects' rotated footprints on the x-z plane, at floor height ``y = min(0, lowest bottom)``."""
    # In our axes (X = x, Y = -z) the footprints are ordinary boxes at their bins.
    boxes = np.stack([world[:, 0] - half[:, 0], -world[:, 2] - half[:, 2], np.zeros(len(world)),
                      world[:, 0] + half[:, 0], -world[:, 2] + half[:, 2], np.ones(len(world))],
                     1)
    lo, hi = footprint_bounds(boxes, bins)
    x0, x1 = float(lo[:, 0].min()), float(hi[:, 0].max())
    z0, z1 = -float(hi[:, 1].max()), -float(lo[:, 1].min())
    floor = min(0.0, float((world[:, 1] - half[:, 1]).min()))
    return np.array([[x0, floor, z0], [x1, floor, z0], [x1, floor, z1], [x0, floor, z1]])


def load_front3d_dir(root, **kwargs) -> list[Front3DRoom]:
    """Every ``*/boxes.npz`` under ``root`` (sorted by folder name); kwargs as
    :func:`load_front3d_room`."""
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"3D-FRONT folder {str(root)!r} does not exist; pass ATISS's output "
                         "directory")
    paths = sorted(root.glob("*/boxes.npz"))
    if not paths:
        raise InputError(f"{root}: no */boxes.npz room folders found; pass ATISS's "
                         "preprocessed output directory")
    return [load_front3d_room(p, **kwargs) for p in paths]


def layouts_of(rooms: Iterable[Front3DRoom]) -> list[Layout]:
    return [r.layout for r in rooms]


__all__ = ["ATISS_BEDROOM_CLASSES", "DEFAULT_ROOM_HEIGHT_M", "Front3DRoom", "layouts_of",
           "load_front3d_dir", "load_front3d_room", "read_class_labels"]
