"""The target EXR: depth, labels and everything needed to refine a layout towards them.

One self-contained single-part scanline OpenEXR file (ZIP compression, lossless):

Channels (all ``H x W``, no subsampling):

=========== ========= ===============================================================
``Z``       float32   distance from the camera centre in metres (finite, >= 0)
``label``   uint32    class index per ``sln.vocabulary`` at the pixel centre; 0 = no
                      object (room shell)
``instance`` uint32   optional: object index + 1 into the scene graph; 0 = room shell
``R G B``   half      preview: class colour shaded by depth (linear; not read back)
=========== ========= ===============================================================

Header attributes (standard OpenEXR types where they exist):

===================== ======== ===========================================================
``worldToCamera``     M44f     OpenEXR standard: world -> camera, x right, y up, z forward,
                               row-vector convention (``p_cam = p_world @ M``)
``worldToNDC``        M44f     OpenEXR standard: ``[x, y, z, w] = [p, 1] @ M``, NDC is
                               ``(x / w, y / w)``, (0, 0) upper left, (1, 1) lower right
``sln.intrinsics``    M33d     K: camera (x right, y down, z forward) -> pixels (u right,
                               v down; pixel (i, j) centre at (j + 0.5, i + 0.5))
``sln.camera``        string   JSON of :class:`pipeline.render.camera.Camera` (authoritative)
``sln.roomSize``      V3d      room size (X, Y, Z) in metres
``sln.vocabulary``    string   JSON of :func:`pipeline.graph.vocab.vocabulary_dict`
``sln.sceneGraph``    string   JSON of the :class:`pipeline.graph.scene_graph.SceneGraph`
``sln.layout``        string   optional: JSON of the ground-truth :class:`pipeline.data.layout.Layout`
``sln.format``        string   ``"sln-target/1"``
``comments``          string   OpenEXR standard: a one-line description of the above
===================== ======== ===========================================================

:func:`read_target` validates all of it and raises :class:`~pipeline.errors.InputError` with a
one-line message per problem (missing channels or attributes, mismatched sizes, NaN/inf or
negative depth, labels outside the vocabulary, unparseable JSON, inconsistent camera, ...).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..graph import vocab
from .camera import Camera
from ..errors import MAX_LENGTH_M, InputError, captured_output, one_line, parse_json, short_repr
from ..io import atomic_file
from .palette import LABEL_COLOURS
from ..data.layout import Layout
from ..graph.scene_graph import SceneGraph

TARGET_FORMAT = "sln-target/1"
REQUIRED_ATTRIBUTES = ("sln.format", "sln.camera", "sln.roomSize", "sln.vocabulary", "sln.sceneGraph")
COMMENT = ("sln-mitsuba render target: Z = distance from camera (m), label = class index "
           "(sln.vocabulary, 0 = room shell), instance = object index + 1, RGB = preview")



def colorize_labels(labels: np.ndarray) -> np.ndarray:
    """(H, W) class indices -> (H, W, 3) uint8 sRGB."""
    labels = np.asarray(labels)
    return LABEL_COLOURS[np.clip(labels, 0, len(LABEL_COLOURS) - 1)]


def colorize_depth(depth: np.ndarray, max_depth: float | None = None) -> np.ndarray:
    """(H, W) metres -> (H, W, 3) uint8 (near = bright, far = dark; matplotlib's magma)."""
    from matplotlib import colormaps

    depth = np.asarray(depth, dtype=np.float64)
    top = float(max_depth if max_depth is not None else max(depth.max(), 1e-6))
    rgb = colormaps["magma"](1.0 - np.clip(depth / top, 0, 1))[..., :3]
    return (rgb * 255 + 0.5).astype(np.uint8)


def preview_rgb(depth: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(H, W, 3) float32 linear preview: class colour darkened with distance."""
    srgb = colorize_labels(labels).astype(np.float64) / 255
    linear = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    d = np.asarray(depth, dtype=np.float64)
    shade = 1.0 - 0.6 * np.clip(d / max(d.max(), 1e-6), 0, 1)
    return (linear * shade[..., None]).astype(np.float32)


# ================================================================================== target
@dataclass(frozen=True)
class TargetImage:
    """A render target.

    Members:
        depth: (H, W) float32 distance from the camera in metres.
        labels: (H, W) int64 class indices (0 = room shell).
        instances: (H, W) int64 object index + 1 (0 = room shell), or None.
        camera: the camera (its width and height are W and H).
        vocabulary: the vocabulary the labels refer to (:func:`vocab.vocabulary_dict` form).
        graph: the scene graph of the target room.
        room_size: (X, Y, Z) metres.
        layout: the ground-truth layout when known, else None.
    """

    depth: np.ndarray
    labels: np.ndarray
    instances: np.ndarray | None
    camera: Camera
    vocabulary: dict
    graph: SceneGraph
    room_size: tuple[float, float, float]
    layout: Layout | None = None

    def __post_init__(self):
        depth = np.array(self.depth, dtype=np.float32)
        labels = np.array(self.labels, dtype=np.int64)
        instances = None if self.instances is None else np.array(self.instances, dtype=np.int64)
        shape = (self.camera.height, self.camera.width)
        for name, arr in (("depth", depth), ("labels", labels), ("instances", instances)):
            if arr is not None and arr.shape != shape:
                raise InputError(
                    f"target: {name} is {arr.shape[::-1] if arr.ndim == 2 else arr.shape} "
                    f"(W x H) but the camera is {shape[1]} x {shape[0]}; they must match"
                )
        bad = ~np.isfinite(depth)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise InputError(
                f"target: depth has {int(bad.sum())} NaN/inf pixel(s), first at row {i}, column "
                f"{j}; every pixel needs a finite distance"
            )
        if (depth < 0).any():
            i, j = np.argwhere(depth < 0)[0]
            raise InputError(f"target: depth is negative ({depth[i, j]}) at row {i}, column {j}")
        if (depth > MAX_LENGTH_M).any():
            i, j = np.argwhere(depth > MAX_LENGTH_M)[0]
            raise InputError(f"target: depth {float(depth[i, j]):g} m at row {i}, column {j} "
                             f"exceeds the limit of {MAX_LENGTH_M:g} m")
        num_classes = len(self.vocabulary.get("object_classes", ()))
        if num_classes == 0:
            raise InputError("target: vocabulary has no 'object_classes'")
        if labels.size and (labels.min() < 0 or labels.max() >= num_classes):
            value = labels.max() if labels.max() >= num_classes else labels.min()
            i, j = np.argwhere(labels == value)[0]
            raise InputError(
                f"target: label {int(value)} at row {i}, column {j} is outside the vocabulary "
                f"(0..{num_classes - 1})"
            )
        if instances is not None and instances.size:
            n = self.graph.num_objects
            if instances.min() < 0 or instances.max() > n:
                bad = int(instances.min()) if instances.min() < 0 else int(instances.max())
                raise InputError(
                    f"target: instance ids must be 0..{n} (object index + 1 for the "
                    f"{n} graph objects), found {bad}"
                )
        try:
            size = tuple(float(v) for v in self.room_size)
        except (TypeError, ValueError):
            size = ()
        if len(size) != 3 or not all(np.isfinite(size)) or min(size) <= 0 \
                or max(size) > MAX_LENGTH_M:
            raise InputError(f"target: room size must be three positive numbers of at most "
                             f"{MAX_LENGTH_M:g} m, got {short_repr(self.room_size)}")
        if self.layout is not None:
            if not np.allclose(self.layout.room_size, size, atol=1e-4):
                raise InputError(
                    f"target: the layout's room size {list(self.layout.room_size)} differs from "
                    f"the target's {list(size)}"
                )
            if [o.cls for o in self.graph.objects] != self.layout.classes:
                raise InputError(
                    "target: the layout's object classes differ from the scene graph's "
                    f"({self.layout.classes} vs {[o.cls for o in self.graph.objects]})"
                )
        for arr in (depth, labels, instances):
            if arr is not None:
                arr.setflags(write=False)
        object.__setattr__(self, "depth", depth)
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "instances", instances)
        object.__setattr__(self, "room_size", size)
        object.__setattr__(self, "vocabulary", json.loads(json.dumps(self.vocabulary)))

    @classmethod
    def from_views(cls, views, graph: SceneGraph, room_size, layout: Layout | None = None) -> "TargetImage":
        """From :class:`pipeline.render.renderer.RenderedViews` (rendered with labels)."""
        if views.labels is None:
            raise ValueError("target: the views were rendered without labels; render with labels=True")
        to_np = lambda t: None if t is None else t.detach().cpu().numpy()  # noqa: E731
        return cls(to_np(views.depth), to_np(views.labels), to_np(views.instances), views.camera,
                   vocab.vocabulary_dict(), graph, tuple(room_size), layout)


# ================================================================================= writing
def write_target(path: str | Path, target: TargetImage) -> Path:
    """Write ``target`` to ``path`` (atomically: a temporary file moved into place)."""
    import OpenEXR

    path = Path(path)
    cam = target.camera
    # The OpenEXR binding reads array buffers as C-ordered: pass contiguous copies only.
    header = {
        "compression": OpenEXR.ZIP_COMPRESSION,
        "type": OpenEXR.scanlineimage,
        "worldToCamera": np.ascontiguousarray(cam.world_to_camera_openexr()),
        "worldToNDC": np.ascontiguousarray(cam.world_to_ndc_openexr()),
        "comments": COMMENT,
        "sln.format": TARGET_FORMAT,
        "sln.camera": json.dumps(cam.to_json()),
        "sln.intrinsics": np.ascontiguousarray(cam.intrinsics(), dtype=np.float64),
        "sln.roomSize": np.asarray(target.room_size, dtype=np.float64),
        "sln.vocabulary": json.dumps(target.vocabulary),
        "sln.sceneGraph": json.dumps(target.graph.to_json()),
    }
    if target.layout is not None:
        header["sln.layout"] = json.dumps(target.layout.to_json())
    preview = preview_rgb(target.depth, target.labels).astype(np.float16)
    channels = {
        "Z": np.ascontiguousarray(target.depth, dtype=np.float32),
        "label": np.ascontiguousarray(target.labels, dtype=np.uint32),
        "R": np.ascontiguousarray(preview[..., 0]),
        "G": np.ascontiguousarray(preview[..., 1]),
        "B": np.ascontiguousarray(preview[..., 2]),
    }
    if target.instances is not None:
        channels["instance"] = np.ascontiguousarray(target.instances, dtype=np.uint32)
    with atomic_file(path) as tmp:
        with OpenEXR.File(header, channels) as f:
            f.write(str(tmp))
    return path


# ================================================================================= reading
def _json_attr(header: dict, key: str, where: str) -> Any:
    value = header[key]
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    if not isinstance(value, str):
        raise InputError(f"{where}: header attribute {key!r} must be a JSON string, got {type(value).__name__}")
    return parse_json(value, where=f"{where}: header attribute {key!r}")


def read_target(path: str | Path) -> TargetImage:
    """Read and validate a target EXR written by :func:`write_target` (or any tool that follows
    the format in this module's docstring). Raises InputError with a one-line message."""
    import OpenEXR

    if isinstance(path, str) and not path.strip():
        raise InputError("target: the file name is empty; pass a target EXR file")
    path = Path(path)
    where = f"target {str(path)!r}"
    try:
        exists, is_file, is_dir = path.exists(), path.is_file(), path.is_dir()
    except OSError as exc:  # e.g. a name too long
        raise InputError(f"cannot read target {short_repr(str(path))}: "
                         f"{exc.strerror or one_line(exc)}") from None
    if not exists:
        raise InputError(f"{where} does not exist; check the path")
    if not is_file:
        kind = "a folder" if is_dir else "not a regular file"
        raise InputError(f"{where} is {kind}; pass a target EXR file")
    try:
        # OpenEXR prints its own lines about corrupt files (fds 1, 2): they become our reason
        with captured_output() as printed:
            with OpenEXR.File(str(path), separate_channels=True) as f:
                header = dict(f.header())
                channels = {name: ch for name, ch in f.channels().items()}
                pixels = {name: ch.pixels for name, ch in channels.items()}
                sampling = {name: (ch.xSampling, ch.ySampling) for name, ch in channels.items()}
    except Exception as exc:  # OpenEXR raises plain RuntimeErrors for corrupt files
        lines = [ln.strip() for ln in "".join(printed).splitlines() if ln.strip()]
        reason = (lines[0].removeprefix(f"{path}:").strip() if lines
                  else (str(exc).splitlines() or [type(exc).__name__])[0])
        raise InputError(f"{where} is not a readable OpenEXR file, or truncated: {reason}") from None

    missing = [k for k in REQUIRED_ATTRIBUTES if k not in header]
    if missing:
        raise InputError(
            f"{where}: missing header attribute(s) {missing}; write targets with "
            "`python -m pipeline render` or pipeline.render.exr.write_target"
        )
    fmt = header["sln.format"]
    fmt = fmt.decode("utf-8", "replace") if isinstance(fmt, bytes) else fmt
    if not isinstance(fmt, str) or fmt != TARGET_FORMAT:
        raise InputError(f"{where}: sln.format is {short_repr(fmt)}; expected {TARGET_FORMAT!r}")
    try:
        camera = Camera.from_json(_json_attr(header, "sln.camera", where))
        vocabulary = _json_attr(header, "sln.vocabulary", where)
        if not isinstance(vocabulary, dict):
            raise InputError("sln.vocabulary must be a JSON object")
        try:
            vocab.check_vocabulary(vocabulary, source="sln.vocabulary")
        except ValueError as exc:
            raise InputError(str(exc)) from None
        graph = SceneGraph.from_json(_json_attr(header, "sln.sceneGraph", where))
        layout = Layout.from_json(_json_attr(header, "sln.layout", where)) if "sln.layout" in header else None
    except InputError as exc:
        msg = str(exc)
        raise InputError(msg if msg.startswith(where) else f"{where}: {msg}") from None
    try:
        room = np.asarray(header["sln.roomSize"], dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        room = np.zeros(0)
    if room.shape != (3,):
        raise InputError(f"{where}: sln.roomSize must be a V3d (X, Y, Z), got "
                         f"{short_repr(header['sln.roomSize'])}")
    if "worldToCamera" in header:
        try:
            stored = np.asarray(header["worldToCamera"], dtype=np.float64)
        except (TypeError, ValueError):
            stored = np.zeros(0)
        if stored.shape != (4, 4) or not np.allclose(stored, camera.world_to_camera_openexr(), atol=1e-4):
            raise InputError(
                f"{where}: worldToCamera does not match the camera in sln.camera; the header was "
                "edited inconsistently (rewrite it with write_target)"
            )

    for name in ("Z", "label"):
        if name not in pixels:
            raise InputError(
                f"{where}: missing channel {name!r} (channels: {sorted(pixels)}); a target needs "
                "'Z' (float32 depth) and 'label' (uint32 class index)"
            )
    for name, (xs, ys) in sampling.items():
        if (xs, ys) != (1, 1):
            raise InputError(f"{where}: channel {name!r} is subsampled ({xs}x{ys}); use full resolution")
    expected = {"Z": (np.float32, np.float16), "label": (np.uint32,), "instance": (np.uint32,)}
    for name, kinds in expected.items():
        if name in pixels and pixels[name].dtype not in kinds:
            raise InputError(
                f"{where}: channel {name!r} has type {pixels[name].dtype}; expected "
                f"{' or '.join(np.dtype(k).name for k in kinds)}"
            )
    shape = (camera.height, camera.width)
    for name, arr in pixels.items():
        if arr.shape != shape:
            raise InputError(
                f"{where}: channel {name!r} is {arr.shape[1]} x {arr.shape[0]} but sln.camera says "
                f"{shape[1]} x {shape[0]}; sizes must match"
            )
    try:
        return TargetImage(
            depth=pixels["Z"].astype(np.float32),
            labels=pixels["label"].astype(np.int64),
            instances=pixels["instance"].astype(np.int64) if "instance" in pixels else None,
            camera=camera, vocabulary=vocabulary, graph=graph,
            room_size=tuple(room.tolist()), layout=layout,
        )
    except InputError as exc:
        raise InputError(f"{where}: {str(exc).removeprefix('target: ')}") from None
