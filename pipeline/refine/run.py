"""The core of ``run_refine.py``: read a target EXR, refine a layout of its scene graph until the
renders match, and write the results (layout JSON, EXR renders, a PNG sheet, metrics.json).

:func:`refine_target` is a keyword-argument function that tests and the benchmark call
directly; ``run_refine.py`` at the repository root is only its command line. The Mitsuba
variant must already be set by the caller (the CLI's ``main`` or a test fixture).

Every input is validated before anything is written, and outputs go to a temporary folder
beside ``out`` that is moved into place at the end, so a failure leaves no partial results.
"""
from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from ..data.layout import Layout
from ..errors import InputError
from ..generator.checkpoint import DEFAULT_CHECKPOINT
from ..generator.sampling import load_generator
from ..graph import vocab
from ..graph.scene_graph import SceneGraph, load_scene_graph
from ..io import atomic_dir, check_output_path
from ..render.targets import DEFAULT_TARGET_PATH
from ..resources import WORK_ROOT
from .loop import RefineResult, refine
from .report import _num, run_metrics, write_sheet
from .points import target_points
from .settings import RefineSettings

DEFAULT_TARGET = DEFAULT_TARGET_PATH
DEFAULT_OUT = WORK_ROOT / "out" / "refine"
OUTPUT_FILES = ("refined_layout.json", "initial_layout.json", "initial.exr", "refined.exr",
                "sheet.png", "metrics.json")


@dataclass(frozen=True)
class RefineRun:
    """What :func:`refine_target` did.

    Members:
        out: the output folder. files: the files written there (names of OUTPUT_FILES).
        metrics: the content of metrics.json. result: the in-memory RefineResult.
    """

    out: Path
    files: tuple[str, ...]
    metrics: dict
    result: RefineResult


# ------------------------------------------------------------------------------ validation
def check_graph_matches_labels(graph: SceneGraph, labels: np.ndarray, *, source: str) -> None:
    """Every object label in the target image must be a class of the graph (0 = room shell)."""
    shown = set(int(v) for v in np.unique(labels)) - {0}
    bad = sorted(v for v in shown if not 0 < v < len(vocab.OBJECT_CLASSES))
    if bad:
        raise InputError(f"{source}: label values {bad} are not class indices 1..."
                         f"{len(vocab.OBJECT_CLASSES) - 1}; the EXR was made by another program")
    classes = set(vocab.CLASS_INDEX[o.cls] for o in graph.objects)
    missing = sorted(shown - classes)
    if missing:
        names = [vocab.OBJECT_CLASSES[v] for v in missing]
        raise InputError(
            f"{source}: the target shows classes {names} that the scene graph does not contain "
            f"(graph classes: {sorted(set(o.cls for o in graph.objects))}); pass the graph the "
            "target was made from with --graph"
        )


def _resample(target, resolution: int):
    """Target depth/labels/instances at the render size and the matching camera.

    The render keeps the target camera's field of view and aspect; its longer side becomes
    ``resolution``. Images are resampled nearest-neighbour (labels must stay labels).
    """
    cam = target.camera
    h, w = np.asarray(target.depth).shape
    scale = resolution / max(h, w)
    nh, nw = max(1, round(h * scale)), max(1, round(w * scale))
    if (nh, nw) == (h, w):
        return np.asarray(target.depth, np.float32), np.asarray(target.labels, np.int64), \
            None if target.instances is None else np.asarray(target.instances, np.int64), cam

    def near(a, dtype):
        t = torch.as_tensor(np.asarray(a).astype(np.float64))[None, None]
        return F.interpolate(t, size=(nh, nw), mode="nearest")[0, 0].numpy().astype(dtype)

    cam = dataclasses.replace(cam, width=nw, height=nh)
    return near(target.depth, np.float32), near(target.labels, np.int64), \
        None if target.instances is None else near(target.instances, np.int64), cam


def check_render_size(inputs, settings) -> None:
    """The render (the target's aspect, longer side ``--resolution``) must be at least as large
    as the largest pool scale on its shorter side."""
    h, w = np.asarray(inputs.depth).shape
    scale = max(settings.pool_scales)
    if min(h, w) < scale:
        need = -(-scale * settings.resolution // min(h, w))
        cam = inputs.target.camera
        raise InputError(
            f"{inputs.target_path}: at --resolution {settings.resolution} the {cam.width} x "
            f"{cam.height} target renders at {w} x {h}, smaller than the largest pool scale "
            f"({scale} px) on its short side; pass --resolution {need} or more")


# ------------------------------------------------------------------------------------ core
@dataclass(frozen=True)
class RefineInputs:
    """A validated target, ready to refine.

    Members:
        target_path: the EXR. target: its TargetImage. graph: the scene graph used (the
        header's or ``--graph``'s). ground_truth: the header's layout when its objects are the
        graph's (else None: no 3D IoU). room_size: (3,) metres. depth (H, W), labels (H, W):
        the target at the render resolution; camera: the render camera.
    """

    target_path: Path
    target: Any
    graph: SceneGraph
    graph_source: str
    ground_truth: Layout | None
    room_size: tuple[float, float, float]
    depth: np.ndarray
    labels: np.ndarray
    camera: Any


def load_inputs(target_path, graph_path=None, *, resolution: int = 128) -> RefineInputs:
    """Read and check a target EXR (and optional graph); InputError on any problem."""
    from ..render.exr import read_target

    if target_path is not None and str(target_path) == "":
        raise InputError("the target name is empty; pass a target EXR (see README, 'Refinement')")
    target_path = Path(target_path) if target_path is not None else DEFAULT_TARGET
    try:
        exists, is_file, is_dir = target_path.exists(), target_path.is_file(), target_path.is_dir()
    except OSError as exc:  # e.g. a name longer than the filesystem allows
        raise InputError(f"target {str(target_path)[:80]!r}...: {exc.strerror}; pass a target "
                         "EXR") from None
    if not exists:
        raise InputError(f"target {str(target_path)!r} does not exist; pass a target EXR "
                         "(see README, 'Refinement')")
    if not is_file:
        kind = "a folder" if is_dir else "not a regular file"
        raise InputError(f"target {str(target_path)!r} is {kind}; pass a target EXR file "
                         "(see README, 'Refinement')")
    target = read_target(target_path)  # validated; InputError on a bad file
    if graph_path is not None:
        graph = load_scene_graph(graph_path)
    elif target.graph is not None:
        graph = target.graph
    else:
        raise InputError(f"target {str(target_path)!r} has no scene graph in its header; pass one "
                         "with --graph GRAPH.json")
    check_graph_matches_labels(graph, np.asarray(target.labels), source=str(target_path))
    ground_truth = target.layout
    if ground_truth is not None and ground_truth.classes != [o.cls for o in graph.objects]:
        ground_truth = None  # another graph: objects cannot be matched by node; no 3D IoU
    depth, labels, _, camera = _resample(target, resolution)
    return RefineInputs(target_path, target, graph,
                        str(graph_path) if graph_path is not None else "from the target",
                        ground_truth, tuple(float(v) for v in target.room_size), depth, labels,
                        camera)


def refine_inputs(inputs: RefineInputs, generator, settings: RefineSettings
                  ) -> tuple[RefineResult, dict]:
    """Refine one validated target; returns the result and its before/after metrics."""
    from ..render.attempts import AttemptsRenderer
    from ..render.renderer import LayoutParams, LayoutRenderer, RenderSettings

    if settings.init == "posterior" and inputs.ground_truth is None:
        raise InputError(f"{inputs.target_path}: init='posterior' (the paper's protocol) needs "
                         "the ground-truth layout in the target's header")
    classes = [o.cls for o in inputs.graph.objects]
    render_settings = RenderSettings(spp=settings.spp, silhouette_spp=settings.silhouette_spp,
                                     integrator=settings.integrator,
                                     seed=settings.seed,
                                     semantic_temperature=settings.semantic_temperature)

    def camera_at(resolution):
        camera = inputs.camera
        if resolution is not None:  # the coarse phase: same view, longer side = resolution
            scale = resolution / max(camera.width, camera.height)
            camera = camera.with_resolution(max(1, round(camera.width * scale)),
                                            max(1, round(camera.height * scale)))
        return camera

    def make_renderer(sizes, resolution=None):
        return LayoutRenderer(inputs.room_size, classes, camera_at(resolution), render_settings,
                              sizes=sizes)

    def for_attempts(sizes, resolutions):  # all attempts and resolutions in one scene
        return AttemptsRenderer(inputs.room_size, classes, camera_at(None), render_settings,
                                sizes=sizes, extra_cameras=[camera_at(r) for r in resolutions])

    make_renderer.for_attempts = for_attempts

    points = fitted = None
    if settings.point_weight > 0 or settings.point_warmup_steps > 0:
        points = target_points(inputs.depth, inputs.labels, inputs.camera, seed=settings.seed)
    if settings.init == "fit" or settings.fit_box_weight > 0:
        fitted = fitted_target(inputs, generator.typical_sizes()
                               if settings.fit_hidden_sides else None,
                               generator.size_ranges() if settings.fit_size_ranges else None)
    result = refine(generator, inputs.graph, inputs.depth, inputs.labels, make_renderer,
                    LayoutParams, settings, room_size=inputs.room_size,
                    ground_truth=inputs.ground_truth, points=points, fitted=fitted)
    return result, run_metrics(result, inputs.graph, inputs.depth, inputs.labels,
                               inputs.ground_truth, getattr(generator, "meta", {}).get("size_ranges"))


def fitted_target(inputs: RefineInputs, typical_sizes=None, size_ranges=None):
    """Boxes fitted to the target's pixels (:func:`pipeline.render.lift.fit_views`, at the
    target's own resolution, with its instance image when it has one): ``init="fit"``'s start.
    With ``typical_sizes`` (the generator's class medians) sides the camera could not see are
    completed to the class's typical size; with ``size_ranges`` (the generator's plausible
    ranges) every fitted size is brought inside its class's range."""
    from ..render.lift import fit_views

    target = inputs.target
    instances = getattr(target, "instances", None)
    if instances is not None and not np.any(np.asarray(instances) > 0):
        instances = None
    try:
        return fit_views(np.asarray(target.depth), np.asarray(target.labels), target.camera,
                         inputs.room_size, instances=instances, typical_sizes=typical_sizes,
                         size_ranges=size_ranges)
    except InputError:  # no object big enough to fit: the starts stay prior samples
        return False


def refine_target(target_path: str | Path | None = None, graph_path: str | Path | None = None,
                  checkpoint: str | Path | None = None, steps: int = 60, attempts: int = 6,
                  resolution: int = 128, spp: int | None = None, seed: int = 0,
                  variant: str = "llvm_ad_rgb", device: str = "cpu",
                  out: str | Path | None = None, progress: bool = True,
                  settings: RefineSettings | None = None) -> RefineRun:
    """Refine the target's scene graph to match its depth and semantics; write the outputs.

    Args:
        target_path: a target EXR (``pipeline.render.exr`` format); None: the shipped
            ``scenes/targets/default.exr``.
        graph_path: a scene graph JSON overriding the one in the EXR header.
        checkpoint: a 3D-SLN checkpoint; None: ``scenes/checkpoints/sln.pt``.
        steps, attempts, resolution, spp, seed: see :class:`pipeline.refine.settings.RefineSettings`
            (``spp=None`` keeps its default). ``settings`` gives every other knob; the explicit
            arguments override its fields.
        variant: the Mitsuba variant, which the caller must already have set (recorded).
        device: torch device of the generator.
        out: output folder (None: ``out/refine``); its files of the same names are replaced.
    Raises:
        InputError: any bad input (nothing is written then).
    """
    import mitsuba as mi

    from ..render.exr import write_target

    t0 = time.perf_counter()
    if mi.variant() != variant:
        raise InputError(f"the active Mitsuba variant is {mi.variant()!r}, not {variant!r}; "
                         "set it with mi.set_variant before calling refine_target")
    base = settings or RefineSettings()
    settings = dataclasses.replace(
        base, steps=steps, attempts=attempts, resolution=resolution, seed=seed,
        progress=progress, **({} if spp is None else {"spp": spp}))
    out = Path(out) if out is not None else DEFAULT_OUT
    check_output_path(out, what="--out")  # before the work: a file, under a file, read-only
    inputs = load_inputs(target_path, graph_path, resolution=settings.resolution)
    check_render_size(inputs, settings)
    checkpoint = Path(checkpoint) if checkpoint is not None else DEFAULT_CHECKPOINT
    gen = load_generator(checkpoint, device, kind="sln")
    result, metrics = refine_inputs(inputs, gen, settings)
    metrics.update({
        "target": str(inputs.target_path), "graph": inputs.graph_source,
        "checkpoint": str(checkpoint),
        "settings": {k: (list(v) if isinstance(v, tuple) else v)
                     for k, v in dataclasses.asdict(settings).items() if k != "progress"},
        "variant": variant, "device": device, "num_objects": inputs.graph.num_objects,
        "num_relations": len(inputs.graph.relations),
    })

    with atomic_dir(out, merge=True) as tmp:  # replaces only these files in an existing out
        (tmp / "refined_layout.json").write_text(json.dumps(result.refined.to_json(), indent=1))
        (tmp / "initial_layout.json").write_text(json.dumps(result.initial.to_json(), indent=1))
        for name, views, lay in (("initial", result.initial_views, result.initial),
                                 ("refined", result.refined_views, result.refined)):
            write_target(tmp / f"{name}.exr",
                         _target_image(views, inputs.graph, inputs.room_size, lay))
        write_sheet(tmp / "sheet.png", inputs.depth, inputs.labels, result, metrics,
                    inputs.ground_truth, inputs.camera)
        metrics["seconds_total"] = _num(time.perf_counter() - t0)
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=1))
    return RefineRun(out, OUTPUT_FILES, metrics, result)


def _target_image(views, graph, room_size, layout):
    from ..render.exr import TargetImage

    return TargetImage.from_views(views, graph, room_size, layout)

