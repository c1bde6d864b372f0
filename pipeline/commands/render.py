"""``sln render LAYOUT.json -o target.exr``: render a layout into a self-contained target EXR.

Writes the EXR (format in :mod:`pipeline.render.exr`) and two PNG previews beside it,
``<name>_depth.png`` and ``<name>_semantics.png``. The scene graph stored in the target is the
layout's full scene graph (:func:`pipeline.data.relations.full_scene_graph`) when that module is
available, else the objects without relations; the layout itself is stored as ground truth.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..errors import (MAX_SAMPLES_PER_IMAGE, InputError, check_image, check_seed,
                      read_json_file)
from ..io import atomic_file

HELP = "render a layout into a target EXR (depth, labels, camera, scene graph) and PNG previews"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("layout", help="layout JSON file (sln-layout/1)")
    parser.add_argument("-o", "--output", required=True, help="target EXR to write")
    parser.add_argument("--resolution", type=int, default=128,
                        help="image width and height in pixels (default: %(default)s)")
    parser.add_argument("--spp", type=int, default=64,
                        help="samples per pixel of the depth image (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="sampler seed (default: %(default)s)")
    parser.add_argument("--variant", default="llvm_ad_rgb",
                        help="Mitsuba variant: llvm_ad_rgb (CPU) or cuda_ad_rgb (GPU)")
    parser.add_argument("--camera", default=None,
                        help="camera JSON (sln-camera/1) instead of the default room camera; "
                             "--resolution is ignored then")


def _scene_graph(layout):
    """The full scene graph of a layout (stored in the target's header)."""
    from ..data.relations import full_scene_graph

    return full_scene_graph(layout)


def _upscale(img: np.ndarray, min_side: int = 256) -> np.ndarray:
    k = max(1, -(-min_side // max(img.shape[:2])))
    return np.repeat(np.repeat(img, k, 0), k, 1)


def render_target(*, layout, output: str | Path, resolution: int = 128, spp: int = 64,
                  seed: int = 0, camera=None) -> dict[str, Path]:
    """Render ``layout`` (a Layout) from ``camera`` (default: the room camera at ``resolution``)
    and write the target EXR plus PNG previews. The Mitsuba variant must already be set.

    Returns the written paths: ``{"exr": ..., "depth_png": ..., "semantics_png": ...}``.
    """
    from matplotlib.image import imsave

    from ..render.camera import Camera
    from ..render.exr import TargetImage, colorize_depth, colorize_labels, write_target
    from ..render.renderer import RenderSettings, objects_around_camera, render_layout

    check_image(resolution, spp, what="render")
    check_seed(seed, "render: --seed")
    output = Path(output)
    if output.suffix.lower() != ".exr":
        raise InputError(f"render: output {str(output)!r} must end in .exr")
    camera = camera if camera is not None else Camera.for_room(layout.room_size, resolution)
    if camera.width * camera.height * spp > MAX_SAMPLES_PER_IMAGE:
        raise InputError(f"render: the {camera.width} x {camera.height} camera at --spp {spp} is "
                         f"{camera.width * camera.height * spp:,} samples; the limit is "
                         f"{MAX_SAMPLES_PER_IMAGE:,}: lower --spp or the camera's size")
    blocked = objects_around_camera(layout, camera)
    if blocked:
        names = ", ".join(f"{i} ({layout.objects[i].cls})" for i in blocked)
        print(f"warning: the camera at {[round(v, 3) for v in camera.origin]} is inside object(s) "
              f"{names}; the target will show their inside; to view from elsewhere pass "
              "--camera CAMERA.json (sln-camera/1: origin, target, up, fov_deg, width, height; "
              "docs/formats.md, 'Camera')", file=sys.stderr)
    views = render_layout(layout, camera, RenderSettings(spp=spp, seed=seed))
    target = TargetImage.from_views(views, _scene_graph(layout), layout.room_size, layout)

    paths = {"exr": output,
             "depth_png": output.with_name(f"{output.stem}_depth.png"),
             "semantics_png": output.with_name(f"{output.stem}_semantics.png")}
    # the PNGs appear only once the EXR is written (each file atomic, pipeline.io)
    with atomic_file(paths["depth_png"]) as depth_png, \
            atomic_file(paths["semantics_png"]) as semantics_png:
        imsave(depth_png, _upscale(colorize_depth(target.depth)), format="png")
        imsave(semantics_png, _upscale(colorize_labels(target.labels)), format="png")
        write_target(output, target)
    return paths


def run(args: argparse.Namespace) -> int:
    from ..render.camera import Camera
    from ..data.layout import load_layout

    try:
        import mitsuba as mi
    except ImportError as exc:  # pragma: no cover - mitsuba is a hard dependency
        raise InputError(f"render: cannot import mitsuba ({exc})") from None
    if args.variant not in mi.variants():
        raise InputError(
            f"render: Mitsuba variant {args.variant!r} is not available; use one of "
            f"{[v for v in mi.variants() if v.endswith('_ad_rgb')]}"
        )
    try:
        mi.set_variant(args.variant)
    except Exception as exc:  # e.g. no CUDA device for cuda_ad_rgb
        raise InputError(f"render: cannot use Mitsuba variant {args.variant!r}: {exc}") from None
    layout = load_layout(args.layout)
    camera = None
    if args.camera:
        camera = Camera.from_json(read_json_file(args.camera, what="camera"))
    paths = render_target(layout=layout, output=args.output, resolution=args.resolution,
                          spp=args.spp, seed=args.seed, camera=camera)
    for key, path in paths.items():
        print(f"wrote {path}")
    return 0
