"""``sln plot``: a top-down PNG of one or more layout files."""
from __future__ import annotations

import argparse
from pathlib import Path

HELP = "draw layouts top-down (rotated footprints, class colours, legend) into a PNG"


def configure(parser: argparse.ArgumentParser) -> None:
    # plain strings (not Path): an empty name stays empty and is refused as such
    parser.add_argument("layouts", nargs="+", metavar="LAYOUT.json",
                        help="layout JSON file(s) (sln-layout/1); several make a sheet")
    parser.add_argument("-o", "--out", required=True, help="output PNG path")
    parser.add_argument("--ncols", type=int, default=2, help="panels per row (default 2)")


def run(args: argparse.Namespace) -> int:
    from ..errors import MAX_LAYOUTS, InputError, check_int
    from ..data.layout import load_layout
    from ..render.plot import save_layout_sheet

    check_int(args.ncols, "plot: --ncols", 1, MAX_LAYOUTS)
    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise InputError(f"--out {str(out)!r} must end in .png; name a PNG file")
    layouts = [load_layout(p) for p in args.layouts]
    titles = [f"{Path(p).name}: {l.num_objects} objects" for p, l in zip(args.layouts, layouts)]
    path = save_layout_sheet(layouts, out, titles=titles, ncols=args.ncols)
    print(f"wrote {path}")
    return 0
