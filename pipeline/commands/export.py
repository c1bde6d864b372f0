"""``python -m pipeline export LAYOUT.json [--glb out.glb] [--xml out.xml]``.

GLB: furniture meshes named ``<class>_<k>`` plus the floor and three walls, glTF Y-up (see
:mod:`pipeline.apps.export`). XML: a Mitsuba 3 scene with PLY meshes in ``<stem>_meshes/`` beside it,
per-class materials, a ceiling area light and the refinement camera; render it with
``mitsuba out.xml`` or ``mi.load_file``.
"""
from __future__ import annotations

import argparse
import contextlib
from pathlib import Path

from ..errors import InputError
from ..io import atomic_file

HELP = "export a layout as a GLB scene (trimesh) and/or a Mitsuba scene XML"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("layout", help="layout JSON (sln-layout/1)")
    parser.add_argument("--glb", help="write a glTF binary scene here")
    parser.add_argument("--xml", help="write a Mitsuba scene XML here (meshes beside it)")
    parser.add_argument("--resolution", type=int, default=256,
                        help="image size of the XML's camera (default 256)")
    parser.add_argument("--spp", type=int, default=64, help="samples per pixel in the XML")
    parser.add_argument("--no-walls", action="store_true", help="leave out the floor and walls")


def run(args: argparse.Namespace) -> int:
    from ..apps.export import ExportSettings, layout_to_glb, layout_to_mitsuba_xml
    from ..data.layout import load_layout

    if not args.glb and not args.xml:
        raise InputError("export: give --glb PATH and/or --xml PATH")
    if args.resolution < 1:
        raise InputError(f"--resolution must be a positive integer, got {args.resolution}")
    if args.glb and not args.glb.lower().endswith(".glb"):
        raise InputError(f"--glb {args.glb!r} must end in .glb")
    if args.xml and not args.xml.lower().endswith(".xml"):
        raise InputError(f"--xml {args.xml!r} must end in .xml")
    if args.glb and args.xml and Path(args.glb).absolute() == Path(args.xml).absolute():
        raise InputError("export: --glb and --xml name the same file")
    layout = load_layout(args.layout)
    settings = ExportSettings(walls=not args.no_walls, spp=args.spp)
    # Both or neither: the GLB is written under a temporary name and moved into place only
    # once the XML (and its mesh folder) are written.
    with contextlib.ExitStack() as stack:
        if args.glb:
            layout_to_glb(layout, stack.enter_context(atomic_file(args.glb)), settings)
        if args.xml:
            layout_to_mitsuba_xml(layout, args.xml, resolution=args.resolution,
                                  settings=settings)
    for path in (args.glb, args.xml):
        if path:
            print(f"wrote {path}")
    return 0
