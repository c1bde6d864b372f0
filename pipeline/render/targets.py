"""Refinement targets: render a known layout to a target EXR (depth, labels, instances, camera,
scene graph and the ground-truth layout in the header).

Used to make the shipped default target (``scenes/targets/default.exr``), the benchmark's
held-out targets and the tests' targets. Held-out targets come from the *test* split of
:mod:`pipeline.data.dataset`, never seen in training; the scene graph of each is a training-style
graph (every "on" edge, one random partner per object) drawn with a seeded generator.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..data.layout import Layout
from ..resources import shipped
from ..graph.scene_graph import SceneGraph

DEFAULT_TARGET_ROOM = 0  # test-split room of the shipped default target
TARGET_SPP = 64  # targets are clean: many samples per pixel


def target_graph(layout: Layout, seed: int) -> SceneGraph:
    """The training-style scene graph of ``layout`` (attributes "none"), seeded."""
    from ..data.relations import sample_training_graph

    return sample_training_graph(layout, np.random.default_rng(seed))


def make_target(layout: Layout, graph: SceneGraph | None = None, *, resolution: int = 128,
                spp: int = TARGET_SPP, seed: int = 0, camera=None):
    """Render ``layout`` into a :class:`pipeline.render.exr.TargetImage` holding its ground truth.

    Args:
        layout: the known layout. graph: its scene graph (None: :func:`target_graph`).
        resolution: image side; camera: None for :func:`clear_camera` (the paper's camera,
            or the same camera at the first other wall that no object blocks).
    """
    from .exr import TargetImage
    from .renderer import RenderSettings, render_layout

    graph = graph if graph is not None else target_graph(layout, seed)
    camera = camera if camera is not None else clear_camera(layout, resolution)
    views = render_layout(layout, camera, RenderSettings(spp=spp, seed=seed))
    return TargetImage.from_views(views, graph, layout.room_size, layout)


CAMERA_CLEARANCE_M = 0.3  # an object nearer the eye than this fills the target image


def clear_camera(layout: Layout, resolution: int = 128,
                 clearance_m: float = CAMERA_CLEARANCE_M):
    """The paper's camera (``Camera.for_room``, at the near wall) unless an object blocks it,
    else the same camera at the first of the far, left and right walls that no object blocks
    (the near camera when every wall is blocked).

    Blocked: the eye is inside an object's box or, at a height within it, less than
    ``clearance_m`` from its footprint (:func:`pipeline.render.renderer.objects_around_camera`).
    Rooms put wardrobes, shelves and TVs against the near wall too, and a target seen from
    inside a wardrobe shows nothing of the room: 3 of the first 30 validation rooms (an
    unblocked room keeps the paper's camera exactly)."""
    from .camera import CAMERA_WALLS, Camera
    from .renderer import objects_around_camera

    cameras = [Camera.for_room(layout.room_size, resolution, wall=w) for w in CAMERA_WALLS]
    for camera in cameras:
        if not objects_around_camera(layout, camera, clearance_m):
            return camera
    return cameras[0]


def held_out_layouts(n: int, start: int = 0, split: str = "test") -> list[Layout]:
    """Rooms ``start .. start + n - 1`` of a held-out split (the same rooms whatever n):
    ``"test"`` to judge, ``"val"`` to tune on."""
    from ..data.dataset import load_split

    if split not in ("test", "val"):
        raise InputError(f"held-out targets come from the 'test' or 'val' split, not {split!r}")
    return load_split(split, start + n)[start:start + n]


def write_held_out_targets(out_dir: str | Path, n: int, *, resolution: int = 128,
                           spp: int = TARGET_SPP, seed: int = 0, start: int = 0,
                           split: str = "test") -> list[Path]:
    """Render rooms ``start..start+n-1`` of ``split`` (test or val) to
    ``out_dir/target_XXXX.exr``; graph seed ``seed + room index``. Returns the paths."""
    from .exr import write_target

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, layout in enumerate(held_out_layouts(n, start, split), start=start):
        path = out_dir / f"target_{i:04d}.exr"
        write_target(path, make_target(layout, resolution=resolution, spp=spp, seed=seed + i))
        paths.append(path)
    return paths


def write_layout_targets(out_dir: str | Path, layout_dir: str | Path, *, resolution: int = 128,
                         spp: int = TARGET_SPP, seed: int = 0, n: int | None = None,
                         overwrite: bool = False) -> list[Path]:
    """Render every ``*.json`` layout of ``layout_dir`` (name order; what ``sln import``
    writes, its ``import_report.json`` aside) to ``out_dir/<name>.exr``, the file's k-th
    layout with graph seed ``seed + k``. All layouts are read (and validated) before anything
    is rendered, and ``out_dir`` appears only when every target is written."""
    from ..data.layout import load_layout
    from ..errors import InputError
    from ..io import atomic_dir
    from .exr import write_target

    layout_dir = Path(layout_dir)
    if not layout_dir.is_dir():
        raise InputError(f"--layouts {str(layout_dir)!r} is not a folder; pass a folder of "
                         "sln-layout/1 files (e.g. the output of sln import)")
    files = sorted(p for p in layout_dir.glob("*.json") if p.name != "import_report.json")
    if not files:
        raise InputError(f"--layouts {str(layout_dir)!r} holds no *.json layouts")
    layouts = [load_layout(p) for p in files[:n]]
    with atomic_dir(out_dir, overwrite=overwrite) as tmp:
        for k, (path, layout) in enumerate(zip(files, layouts)):
            write_target(tmp / f"{path.stem}.exr",
                         make_target(layout, resolution=resolution, spp=spp, seed=seed + k))
    return [Path(out_dir) / f"{p.stem}.exr" for p in files[:len(layouts)]]


DEFAULT_TARGET_PATH = shipped("targets", "default.exr")


def write_default_target(path: str | Path = DEFAULT_TARGET_PATH, *, resolution: int = 128,
                         spp: int = TARGET_SPP, seed: int = 0) -> Path:
    """(Re-)create the shipped default target: test-split room DEFAULT_TARGET_ROOM."""
    from .exr import write_target

    path = Path(path)
    layout = held_out_layouts(1, DEFAULT_TARGET_ROOM)[0]
    target = make_target(layout, resolution=resolution, spp=spp, seed=seed + DEFAULT_TARGET_ROOM)
    return write_target(path, target)  # atomic, mode 0644 (pipeline.io)
