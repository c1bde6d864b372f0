"""Other systems' layouts as ``sln-layout/1``: ATISS/DiffuScene box arrays and LayoutGPT JSON.

Every convention is spelled out in ``docs/import.md``; in short (our frame: metres, Z up,
origin at the room's min corner, canonical front ``-Y``, yaw counter-clockwise from above):

* **ATISS / DiffuScene** ``boxes.npz`` (metres, **Y up**, sizes are half extents, angles in
  radians about +y): read by :func:`pipeline.data.front3d.load_front3d_room` (the one reader),
  which maps ``X = x - min x``, ``Y = max z - z``, ``Z = y - floor``, ``yaw = angle``, width =
  ``2 sizes[0]``, depth = ``2 sizes[2]``, height = ``2 sizes[1]``. Files without a floor plan
  get the objects' bounds as the room.
* **LayoutGPT** ``object_list`` of ``[class, {length, width, height, left, top, depth,
  orientation}]`` (centimetres and degrees; LayoutGPT writes these from the same ATISS
  arrays): ``length`` = extent along the object's own x (our width, box X side), ``width`` =
  extent along its own z (our depth, box Y side), ``height`` = vertical extent; ``left``,
  ``top`` = the box *centre* measured from the room's min x and min z corner on their floor
  plane, ``depth`` = the centre's height above the floor; ``orientation`` = ATISS's angle in
  degrees. So ``X = left``, ``Y = room_y - top``, ``Z = depth``, ``yaw = orientation``. The
  room: ``room_size`` / ``room_length``..., else the ``prompt``'s "Room Size: max length L,
  max width W" (LayoutGPT's own output files), else the objects' bounds.

Class names are lower-cased, spaces and hyphens become ``_``, then :data:`SYNONYMS` maps
other datasets' names onto our vocabulary; what still is not ours is dropped and counted per
class (:attr:`ImportedScene.dropped`), never silently. Boxes that stick out of the room by more
than the layout tolerance are moved back inside (never resized) and counted
(:attr:`ImportedScene.moved_inside`): ``sln-layout/1`` holds only rooms whose objects fit.
"""
from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import InputError, read_json_file
from ..graph import vocab
from .front3d import DEFAULT_ROOM_HEIGHT_M, load_front3d_room, read_class_labels
from .layout import (OUTSIDE_TOLERANCE_M, Layout, clip_boxes_to_room, footprint_bounds,
                     yaw_to_bin)

IMPORT_REPORT_FORMAT = "sln-import-report/1"
SOURCES = ("atiss", "layoutgpt")
UNITS_M = {"cm": 0.01, "m": 1.0}

# Other datasets' names (after normalize_name) -> our class. 3D-FRONT's living/dining-room
# lists (ATISS, DiffuScene), SUNRGBD/ScanNet-style names and plain English words.
SYNONYMS: dict[str, str] = {
    "night_stand": "nightstand", "bedside_table": "nightstand", "nightstand_table": "nightstand",
    "bed": "double_bed", "double_bed": "double_bed", "king_size_bed": "double_bed",
    "queen_size_bed": "double_bed", "bunk_bed": "kids_bed", "kid_bed": "kids_bed",
    "child_bed": "kids_bed", "children_bed": "kids_bed", "twin_bed": "single_bed",
    "closet": "wardrobe", "armoire": "wardrobe", "dresser": "cabinet",
    "chest_of_drawers": "cabinet", "wine_cabinet": "cabinet", "sideboard": "cabinet",
    "drawer_chest": "cabinet", "children_cabinet": "children_cabinet",
    "bookcase": "bookshelf", "book_shelf": "bookshelf", "shelves": "shelf",
    "dining_table": "table", "console_table": "table", "corner_side_table": "table",
    "round_end_table": "table", "side_table": "table", "end_table": "table",
    "dining_chair": "chair", "chinese_chair": "chair", "office_chair": "chair",
    "lounge_chair": "armchair", "accent_chair": "armchair",
    "multi_seat_sofa": "sofa", "loveseat_sofa": "sofa", "l_shaped_sofa": "sofa",
    "lazy_sofa": "sofa", "chaise_longue_sofa": "sofa", "couch": "sofa", "loveseat": "sofa",
    "tv_cabinet": "tv_stand", "tv_stand": "tv_stand", "media_console": "tv_stand",
    "tv": "television", "monitor": "television",
    "lamp": "table_lamp", "desk_lamp": "table_lamp", "floor_lamp": "table_lamp",
    "ceiling_light": "ceiling_lamp", "chandelier": "pendant_lamp",
    "carpet": "rug", "mat": "rug", "potted_plant": "plant", "flower_pot": "plant",
    "vanity": "dressing_table", "makeup_table": "dressing_table", "vanity_stool": "dressing_chair",
    "ottoman": "stool", "footstool": "stool", "bench": "stool", "coffee_table": "coffee_table",
}
_OURS = frozenset(vocab.OBJECT_CLASSES[1:])


def normalize_name(name: str) -> str:
    """``"Night-Stand "`` -> ``"night_stand"``: lower case, runs of space/hyphen/slash -> ``_``."""
    return re.sub(r"[\s\-/]+", "_", str(name).strip().lower())


def map_class(name: str) -> str | None:
    """Our class for another system's name (None: not in our vocabulary, dropped)."""
    key = normalize_name(name)
    if key in _OURS:
        return key
    return SYNONYMS.get(key)


@dataclass(frozen=True)
class ImportedScene:
    """One converted room.

    Members:
        name: output file stem (from the source file / folder / scene id).
        layout: the room as :class:`~pipeline.data.layout.Layout` (kept objects, source order).
        dropped: class name (as the source spells it) -> objects dropped (not in our
            vocabulary).
        moved_inside: objects that left the room by more than the tolerance and were moved in.
        room_from: ``"source"`` (the file gave the room), ``"prompt"`` (LayoutGPT's prompt
            "Room Size: max length L, max width W" gave it) or ``"objects"`` (their bounds).
        too_large: class name (as the source spells it) -> objects dropped because their
            rotated footprint is larger than the given room (they cannot be moved inside; they
            are out of bounds like ``moved_inside``, never resized).
    """

    name: str
    layout: Layout
    dropped: Mapping[str, int] = field(default_factory=dict)
    moved_inside: int = 0
    room_from: str = "source"
    too_large: Mapping[str, int] = field(default_factory=dict)


# ------------------------------------------------------------------------------------ ATISS
def atiss_files(src: str | Path) -> list[tuple[str, Path]]:
    """``(name, boxes.npz)`` of an ATISS source: one ``.npz`` file, a room folder holding
    ``boxes.npz``, a folder of room folders (``*/boxes.npz``) or a folder of ``*.npz`` files."""
    src = Path(src)
    if src.is_file():
        return [(src.parent.name if src.name == "boxes.npz" else src.stem, src)]
    if not src.is_dir():
        raise InputError(f"ATISS source {str(src)!r} does not exist; pass a boxes.npz, a room "
                         "folder or a folder of them")
    if (src / "boxes.npz").is_file():
        return [(src.name, src / "boxes.npz")]
    found = [(p.parent.name, p) for p in sorted(src.glob("*/boxes.npz"))]
    found += [(p.stem, p) for p in sorted(src.glob("*.npz"))]
    if not found:
        raise InputError(f"{src}: no boxes.npz, */boxes.npz or *.npz files; pass ATISS's or "
                         "DiffuScene's per-room box arrays")
    return found


def import_atiss(src: str | Path, *, class_labels: Sequence[str] | str | Path | None = None,
                 room_height: float | None = None) -> list[ImportedScene]:
    """Convert ATISS/DiffuScene ``boxes.npz`` rooms (see the module docstring).

    ``class_labels``: the names of the one-hot columns, or ATISS's ``dataset_stats.txt``
    (default: the 3D-FRONT bedroom list, :data:`pipeline.data.front3d.ATISS_BEDROOM_CLASSES`).
    """
    if isinstance(class_labels, (str, Path)):
        class_labels = read_class_labels(class_labels)
    class_map = None
    if class_labels is not None:
        class_map = {lab: map_class(lab) for lab in class_labels
                     if lab not in _OURS and map_class(lab) is not None}
    scenes = []
    for name, path in atiss_files(src):
        room = load_front3d_room(path, class_labels=class_labels, class_map=class_map,
                                 unknown="skip", room_height=room_height, clip_to_room=True)
        dropped = Counter(lab for _, lab in room.skipped if lab not in ("start", "end"))
        has_plan = _has_floor_plan(path)
        scenes.append(ImportedScene(_safe(name), room.layout, dict(sorted(dropped.items())),
                                    room.clipped, "source" if has_plan else "objects"))
    return _unique_names(scenes)


def _has_floor_plan(path: Path) -> bool:
    try:
        with np.load(path, allow_pickle=False) as data:
            return "floor_plan_vertices" in data
    except (OSError, ValueError):
        return False


def layout_to_atiss(layout: Layout, class_labels: Sequence[str] | None = None) -> dict:
    """The inverse of :func:`import_atiss` for one layout: ``boxes.npz`` arrays (``floor_plan``
    the room rectangle, centroid at its centre, floor at ``y = 0``). For tests and for handing
    our layouts to tools that read ATISS files."""
    from .front3d import ATISS_BEDROOM_CLASSES

    labels = list(class_labels if class_labels is not None else ATISS_BEDROOM_CLASSES)
    X, Y, _ = layout.room_size
    centroid = np.array([X / 2, 0.0, Y / 2])  # ATISS (x, y, z) of the floor's centre
    b = layout.boxes
    c = (b[:, :3] + b[:, 3:]) / 2
    half = (b[:, 3:] - b[:, :3]) / 2
    # ours -> ATISS world with min x = 0, max z = Y: x = X, z = Y - Y_ours, y = Z
    world = np.stack([c[:, 0], c[:, 2], Y - c[:, 1]], 1)
    onehot = np.zeros((layout.num_objects, len(labels)))
    for i, cls in enumerate(layout.classes):
        onehot[i, labels.index(cls)] = 1
    verts = np.array([[0, 0, 0], [X, 0, 0], [X, 0, Y], [0, 0, Y]], dtype=np.float64)
    return {"class_labels": onehot, "translations": world - centroid,
            "sizes": np.stack([half[:, 0], half[:, 2], half[:, 1]], 1),
            "angles": (layout.angle_bins * math.radians(vocab.ANGLE_BIN_DEGREES))[:, None],
            "floor_plan_vertices": verts, "floor_plan_faces": np.array([[0, 1, 2], [0, 2, 3]]),
            "floor_plan_centroid": centroid}


# -------------------------------------------------------------------------------- LayoutGPT
LAYOUTGPT_FIELDS = ("length", "width", "height", "left", "top", "depth", "orientation")


def layoutgpt_scene(scene: Any, name: str, *, unit: str = "cm",
                    where: str = "scene") -> ImportedScene | None:
    """One LayoutGPT scene (``{"object_list": [...], optional room}``) as a layout; None when
    none of its objects is in our vocabulary or fits its room (the caller reports it)."""
    scale = UNITS_M[unit]
    if not isinstance(scene, dict) or not isinstance(scene.get("object_list"), list):
        raise InputError(f"{where}: expected an object with an 'object_list' list of "
                         "[class, {length, width, height, left, top, depth, orientation}]")
    classes, names, rows, dropped = [], [], [], Counter()
    for i, item in enumerate(scene["object_list"]):
        at = f"{where}.object_list[{i}]"
        if (not isinstance(item, (list, tuple)) or len(item) != 2 or not isinstance(item[0], str)
                or not isinstance(item[1], dict)):
            raise InputError(f"{at} must be [class, {{length, width, height, left, top, depth, "
                             f"orientation}}], got {item!r}")
        cls, box = item
        missing = [k for k in LAYOUTGPT_FIELDS if k not in box]
        if missing:
            raise InputError(f"{at} ({cls}) lacks {missing}; give all of {list(LAYOUTGPT_FIELDS)}")
        vals = [box[k] for k in LAYOUTGPT_FIELDS]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                   for v in vals):
            raise InputError(f"{at} ({cls}): every field must be a finite number, got {box!r}")
        if min(vals[:3]) <= 0:
            raise InputError(f"{at} ({cls}): length, width and height must be > 0, got "
                             f"{vals[:3]}")
        ours = map_class(cls)
        if ours is None:
            dropped[cls] += 1
            continue
        classes.append(ours)
        names.append(cls)
        rows.append(vals)
    if not rows:
        return None
    a = np.asarray(rows, dtype=np.float64)
    length, width, height, left, top, depth = (a[:, k] * scale for k in range(6))
    bins = yaw_to_bin(np.radians(a[:, 6]))
    # Their floor plane (left along x, top along z) in our axes: X = left, Y = -top (then
    # shifted by the room extent), Z = depth (the centre height).
    boxes = np.stack([left - length / 2, -top - width / 2, depth - height / 2,
                      left + length / 2, -top + width / 2, depth + height / 2], 1)
    room, room_from = _layoutgpt_room(scene, scale, where), "source"
    if room is None:
        room, room_from = _layoutgpt_prompt_room(scene, unit, where), "prompt"
    if room is not None:
        size = (room[0], room[1], room[2] if room[2] else
                max(DEFAULT_ROOM_HEIGHT_M, float(boxes[:, 5].max())))
        shift = np.array([0.0, room[1], 0.0])  # Y = room_y - top
    else:
        lo, hi = footprint_bounds(boxes, bins)
        shift = np.array([-lo[:, 0].min(), -lo[:, 1].min(), 0.0])
        size = (float(hi[:, 0].max() - lo[:, 0].min()), float(hi[:, 1].max() - lo[:, 1].min()),
                max(DEFAULT_ROOM_HEIGHT_M, float(boxes[:, 5].max())))
        room_from = "objects"
    boxes = boxes + np.concatenate([shift, shift])
    # An object wider than the room it was given (the room from the file or the prompt) cannot
    # be moved inside: drop it and count it (too_large), like a class outside the vocabulary.
    lo, hi = footprint_bounds(boxes, bins)
    fits = np.all(hi - lo <= np.asarray(size[:2]) + OUTSIDE_TOLERANCE_M, axis=1)
    too_large = Counter(n for n, ok in zip(names, fits) if not ok)
    if not fits.all():
        boxes, bins = boxes[fits], bins[fits]
        classes = [c for c, ok in zip(classes, fits) if ok]
        if not classes:
            return None
    moved = clip_boxes_to_room(boxes, bins, size)
    moved_inside = int(np.sum(np.any(np.abs(moved - boxes) > 0.05, axis=1)))
    try:
        layout = Layout.from_arrays(size, classes, moved, bins)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    return ImportedScene(_safe(name), layout, dict(sorted(dropped.items())), moved_inside,
                         room_from, dict(sorted(too_large.items())))


def _layoutgpt_room(scene: dict, scale: float, where: str):
    """``(X, Y, Z or None)`` metres from ``room_size: [length, width(, height)]`` or
    ``room_length`` / ``room_width`` (/ ``room_height``), in the file's unit; None if absent."""
    if "room_size" in scene:
        vals = scene["room_size"]
    elif "room_length" in scene or "room_width" in scene:
        vals = [scene.get("room_length"), scene.get("room_width")]
        if "room_height" in scene:
            vals.append(scene["room_height"])
    else:
        return None
    if (not isinstance(vals, list) or len(vals) not in (2, 3)
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                       and math.isfinite(v) and v > 0 for v in vals)):
        raise InputError(f"{where}: room size must be [length, width] or [length, width, "
                         f"height], positive numbers in the file's unit, got {vals!r}")
    return (vals[0] * scale, vals[1] * scale, vals[2] * scale if len(vals) == 3 else None)


# LayoutGPT's own output files (llm_output/3D/*.json) carry the room only in the prompt they
# answered: "Condition:\nRoom Type: bedroom\nRoom Size: max length 270px, max width 252px\n",
# length along their x (our X), width along their z (our Y), in the unit of the layout
# ("px" in their px runs: the same numbers as the objects', centimetres).
_PROMPT_ROOM = re.compile(r"Room Size:\s*max length\s*([0-9]+(?:\.[0-9]*)?)\s*(px|cm|m)?\s*,"
                          r"\s*max width\s*([0-9]+(?:\.[0-9]*)?)\s*(px|cm|m)?", re.IGNORECASE)


def _layoutgpt_prompt_room(scene: dict, unit: str, where: str):
    """``(X, Y, None)`` metres from a ``prompt`` string's "Room Size: max length L, max width
    W" (LayoutGPT's condition), or None when there is no such prompt."""
    prompt = scene.get("prompt")
    if not isinstance(prompt, str):
        return None
    m = _PROMPT_ROOM.search(prompt)
    if m is None:
        return None
    for suffix in (m.group(2), m.group(4)):
        if suffix and suffix.lower() in UNITS_M and suffix.lower() != unit:
            raise InputError(f"{where}: its prompt gives the room in {suffix!r} but the file is "
                             f"read in {unit!r}; pass --unit {suffix.lower()}")
    length, width = float(m.group(1)), float(m.group(3))
    if not (length > 0 and width > 0):
        raise InputError(f"{where}: the prompt's room size must be positive, got "
                         f"{m.group(0)!r}")
    scale = UNITS_M[unit]
    return (length * scale, width * scale, None)


def layoutgpt_files(src: str | Path) -> list[Path]:
    src = Path(src)
    if src.is_file():
        return [src]
    if not src.is_dir():
        raise InputError(f"LayoutGPT source {str(src)!r} does not exist; pass a JSON file or "
                         "a folder of them")
    files = sorted(p for p in src.glob("*.json") if p.is_file())
    if not files:
        raise InputError(f"{src}: no *.json files; pass LayoutGPT's output JSON")
    return files


def import_layoutgpt(src: str | Path, *, unit: str = "cm"
                     ) -> tuple[list[ImportedScene], list[tuple[str, dict]]]:
    """Convert LayoutGPT JSON: a file holding one scene, a list of scenes or ``{id: scene}``,
    or a folder of such files. Scene names: ``query_id`` / ``scene_id`` / ``id`` when present,
    else the file stem (plus ``_<index>`` in a list).

    Returns the scenes and ``(name, dropped)`` of scenes with no object of a known class.
    """
    if unit not in UNITS_M:
        raise InputError(f"unit {unit!r} is unknown; use one of {list(UNITS_M)}")
    scenes, empty = [], []
    for path in layoutgpt_files(src):
        data = read_json_file(path, what="LayoutGPT")
        if isinstance(data, dict) and "object_list" in data:
            items = [(_scene_name(data, path.stem), data, str(path))]
        elif isinstance(data, list):
            items = [(_scene_name(s, f"{path.stem}_{i}"), s, f"{path}[{i}]")
                     for i, s in enumerate(data)]
        elif isinstance(data, dict):
            items = [(str(k), s, f"{path}[{k!r}]") for k, s in data.items()]
        else:
            raise InputError(f"{path}: expected a scene, a list of scenes or {{id: scene}}")
        for name, scene, where in items:
            got = layoutgpt_scene(scene, name, unit=unit, where=where)
            if got is None:
                empty.append((_safe(name), dict(Counter(
                    o[0] for o in scene["object_list"]
                    if isinstance(o, (list, tuple)) and o and map_class(o[0]) is None))))
            else:
                scenes.append(got)
    if not scenes:
        raise InputError(f"{src}: no scene has an object of a class in our vocabulary; see "
                         "docs/import.md for the synonym table")
    return _unique_names(scenes), empty


def layout_to_layoutgpt(layout: Layout, unit: str = "cm") -> dict:
    """The inverse of :func:`layoutgpt_scene`: a LayoutGPT scene with the room size given."""
    s = 1.0 / UNITS_M[unit]
    X, Y, Z = layout.room_size
    out = []
    for o in layout.objects:
        c, size = o.center, o.size
        out.append([o.cls, {"length": size[0] * s, "width": size[1] * s, "height": size[2] * s,
                            "left": c[0] * s, "top": (Y - c[1]) * s, "depth": c[2] * s,
                            "orientation": o.angle_bin * vocab.ANGLE_BIN_DEGREES}])
    return {"room_size": [X * s, Y * s, Z * s], "object_list": out}


def _scene_name(scene: Any, default: str) -> str:
    if isinstance(scene, dict):
        for key in ("query_id", "scene_id", "id"):
            if isinstance(scene.get(key), (str, int)) and not isinstance(scene.get(key), bool):
                return str(scene[key])
    return default


# ---------------------------------------------------------------------------------- report
def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "scene"


def _unique_names(scenes: list[ImportedScene]) -> list[ImportedScene]:
    seen: Counter = Counter()
    out = []
    for s in scenes:
        seen[s.name] += 1
        name = s.name if seen[s.name] == 1 else f"{s.name}_{seen[s.name]}"
        out.append(ImportedScene(name, s.layout, s.dropped, s.moved_inside, s.room_from,
                                 s.too_large))
    return out


def import_report(source: str, src: str, scenes: Sequence[ImportedScene],
                  empty: Sequence[tuple[str, dict]] = ()) -> dict:
    """The ``import_report.json`` content: per scene and in total, what was dropped/moved."""
    total: Counter = Counter()
    large: Counter = Counter()
    for s in scenes:
        total.update(s.dropped)
        large.update(s.too_large)
    for _, d in empty:
        total.update(d)
    return {
        "format": IMPORT_REPORT_FORMAT, "from": source, "source": str(src),
        "scenes": len(scenes), "objects": sum(s.layout.num_objects for s in scenes),
        "dropped_objects": sum(total.values()), "dropped_by_class": dict(sorted(total.items())),
        "moved_inside": sum(s.moved_inside for s in scenes),
        "too_large_objects": sum(large.values()), "too_large_by_class": dict(sorted(large.items())),
        "scenes_without_known_objects": [name for name, _ in empty],
        "per_scene": [{"name": s.name, "file": f"{s.name}.json", "objects": s.layout.num_objects,
                       "dropped": dict(s.dropped), "moved_inside": s.moved_inside,
                       "too_large": dict(s.too_large), "room_from": s.room_from}
                      for s in scenes],
    }


__all__ = ["IMPORT_REPORT_FORMAT", "SOURCES", "SYNONYMS", "ImportedScene", "import_atiss",
           "import_layoutgpt", "import_report", "layout_to_atiss", "layout_to_layoutgpt",
           "layoutgpt_scene", "map_class", "normalize_name"]
