"""``python -m pipeline generate (--text "..." | --graph GRAPH.json) -n 6 --seed 0 --out DIR``.

Parses the description (pipeline.graph.text) or reads the graph (JSON or word form), samples N layouts
with the 3D-SLN generator and writes them, the graph and a top-down sheet to DIR
(see pipeline.apps.generation). ``--print-graph`` only parses and prints the graph.
"""
from __future__ import annotations

import argparse
import json
import sys

from ..errors import InputError

HELP = "sample layouts for a sentence (--text) or a scene graph (--graph); writes JSON + a sheet"


def configure(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--text", help='a room description, e.g. "A bed with a nightstand on each '
                                    'side. A lamp is on each nightstand."')
    src.add_argument("--graph", metavar="GRAPH.json",
                     help="a scene graph file (sln-scene-graph/1 or the word form)")
    parser.add_argument("-n", type=int, default=6, help="layouts to sample (default 6)")
    parser.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    parser.add_argument("--out", help="output folder (new or empty)")
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")
    parser.add_argument("--checkpoint", help="3D-SLN checkpoint (default scenes/checkpoints/sln.pt)")
    parser.add_argument("--room-size", type=float, nargs=3, metavar=("X", "Y", "Z"),
                        help="room size in metres (default: the generator's choice)")
    parser.add_argument("--prior", choices=("fitted", "normal", "zero"), default="fitted",
                        help="latent prior: the Gaussian fitted to the training set (default), "
                             "N(0, I), or the latent at zero")
    parser.add_argument("--print-graph", action="store_true",
                        help="print the parsed scene graph as JSON and stop")
    parser.add_argument("--print-text", action="store_true",
                        help="print the scene graph as English sentences and stop")


def run(args: argparse.Namespace) -> int:
    from ..apps.generation import generate_to_dir
    from ..graph.scene_graph import load_scene_graph

    notes: tuple[str, ...] = ()
    if args.text is not None:
        from ..graph.text import parse_text

        parsed = parse_text(args.text)
        graph, notes = parsed.graph, parsed.notes
        for note in notes:
            print(f"note: {note}", file=sys.stderr)
    else:
        graph = load_scene_graph(args.graph)
    if args.print_graph:
        print(json.dumps(graph.to_json(), indent=1))
        return 0
    if args.print_text:
        from ..graph.text import graph_to_text

        print(graph_to_text(graph))
        return 0
    if not args.out:
        raise InputError("--out DIR is required (or pass --print-graph)")
    result = generate_to_dir(graph, args.out, n=args.n, seed=args.seed, checkpoint=args.checkpoint,
                             room_size=args.room_size, prior=args.prior, text=args.text,
                             notes=notes, overwrite=args.overwrite)
    shares = [s for s in result.satisfied if s == s]
    mean = f"; relations satisfied {sum(shares) / len(shares):.0%} on average" if shares else ""
    print(f"wrote {len(result.layouts)} layouts, graph.json and sheet.png to {result.out}{mean}")
    return 0
