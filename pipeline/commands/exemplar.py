"""``python -m pipeline exemplar INPUT -n 6 --out DIR``: new layouts sharing an example's graph.

INPUT is a layout JSON (its full scene graph is used) or a target EXR (objects are fitted from
depth + labels + instances, see :mod:`pipeline.apps.exemplar`). DIR gets the files of
``generate`` plus ``exemplar.json`` and ``exemplar.png`` (the fitted layout). ``--print-graph``
only prints the graph.
"""
from __future__ import annotations

import argparse
import json
import sys

from ..errors import InputError

HELP = "scene graph of an example (layout JSON or target EXR) and new layouts sharing it"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", help="a layout JSON (sln-layout/1) or a target EXR")
    parser.add_argument("-n", type=int, default=6, help="layouts to sample (default 6)")
    parser.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    parser.add_argument("--out", help="output folder (new or empty)")
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")
    parser.add_argument("--checkpoint", help="3D-SLN checkpoint (default scenes/checkpoints/sln.pt)")
    parser.add_argument("--room-size", type=float, nargs=3, metavar=("X", "Y", "Z"),
                        help="room size of the new layouts (default: the example's)")
    parser.add_argument("--prior", choices=("fitted", "normal"), default="fitted")
    parser.add_argument("--print-graph", action="store_true",
                        help="print the example's scene graph as JSON and stop")


def run(args: argparse.Namespace) -> int:
    from ..apps.exemplar import exemplar_graph, run_exemplar

    if args.print_graph:
        fit = exemplar_graph(args.input)
        for note in fit.notes:
            print(f"note: {note}", file=sys.stderr)
        print(json.dumps(fit.graph.to_json(), indent=1))
        return 0
    if not args.out:
        raise InputError("--out DIR is required (or pass --print-graph)")
    fit, result = run_exemplar(args.input, args.out, n=args.n, seed=args.seed,
                               checkpoint=args.checkpoint, room_size=args.room_size,
                               prior=args.prior, overwrite=args.overwrite)
    for note in fit.notes:
        print(f"note: {note}", file=sys.stderr)
    shares = [s for s in result.satisfied if s == s]
    mean = f"; relations satisfied {sum(shares) / len(shares):.0%} on average" if shares else ""
    print(f"example: {fit.layout.num_objects} objects, {len(fit.graph.relations)} relations; "
          f"wrote {len(result.layouts)} layouts and sheet.png to {result.out}{mean}")
    return 0
