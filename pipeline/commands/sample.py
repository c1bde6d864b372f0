"""``sln sample``: draw layouts of a scene graph file from a trained checkpoint.

The same core as ``sln generate --graph`` (:func:`pipeline.apps.generation.generate_to_dir`),
writing only the layouts and the sheet.
"""
from __future__ import annotations

import argparse

HELP = "sample N layouts of a scene graph (JSON or word form); writes layout JSONs and a sheet PNG"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("graph", help="scene graph JSON file (sln-scene-graph/1 or word form)")
    parser.add_argument("-n", type=int, default=6, help="number of layouts (default 6)")
    parser.add_argument("--seed", type=int, default=0, help="same seed, same layouts")
    parser.add_argument("--out", required=True, help="output folder (created; must be new or empty)")
    parser.add_argument("--checkpoint", default=None,
                        help="checkpoint (default scenes/checkpoints/sln.pt)")
    parser.add_argument("--prior", choices=("fitted", "normal", "zero"), default="fitted",
                        help="latent prior: the Gaussian fitted to the training set (default, as "
                             "the authors), N(0, I), or the latent at zero")
    parser.add_argument("--room-size", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                        help="room size in metres (default: drawn from the training rooms)")
    parser.add_argument("--device", default="cpu", help="torch device (default cpu)")
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")
    parser.add_argument("--raw", action="store_true",
                        help="the decoder's own output: no shrink, clip, repair or settle (boxes "
                             "may leave the room or interpenetrate)")


def run(args: argparse.Namespace) -> int:
    from ..apps.generation import sample_to_folder

    paths = sample_to_folder(graph_path=args.graph, n=args.n, seed=args.seed, out=args.out,
                             checkpoint=args.checkpoint, prior=args.prior,
                             room_size=args.room_size, device=args.device,
                             overwrite=args.overwrite, raw=args.raw)
    print(f"wrote {len(paths) - 1} layouts and {paths[-1].name} to {args.out}")
    if not args.raw:
        _note_collisions(args.graph, paths[:-1])
    return 0


def _note_collisions(graph_path, layout_paths) -> None:
    """A line on stderr when delivered layouts still interpenetrate (a room too small for the
    graph's furniture, most often), so a user does not learn it from the picture alone."""
    import sys

    from ..data.layout import load_layout
    from ..eval import metrics
    from ..graph.scene_graph import load_scene_graph

    graph = load_scene_graph(graph_path)
    exempt = metrics.graph_overlap_exempt(graph)
    colliding = []
    for path in layout_paths:
        lay = load_layout(path)
        if len(metrics.collisions(lay.boxes, lay.angle_bins, exempt=exempt).pairs):
            colliding.append(lay)
    if colliding:
        x, y = colliding[0].room_size[:2]
        print(f"note: {len(colliding)} of {len(layout_paths)} layouts still have objects "
              f"inside one another (first: a {x:.1f} x {y:.1f} m room for "
              f"{graph.num_objects} objects); a larger --room-size, or another --seed, "
              "gives them room", file=sys.stderr)
