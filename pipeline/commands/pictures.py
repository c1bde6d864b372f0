"""``python -m pipeline pictures KIND ...``: sheets, heatmaps, latent strips and RGB renders.

    pictures sheet   (--text T | --graph G)... [-n 5] --out sheet.png
    pictures heatmap (--text T | --graph G) [-n 20000] --out heat.png
    pictures interp  (--text T | --graph G) [--steps 7] --out interp.png
    pictures sweep   (--text T | --graph G) [--object K] [--dims 11 62] --out sweep.png
    pictures rgb     LAYOUT.json [--resolution 256] [--spp 128] --out render.png

See :mod:`pipeline.apps.pictures`. ``rgb`` path-traces with Mitsuba (``--variant``, default
``llvm_ad_rgb``); the others need a checkpoint (``--checkpoint``, default the shipped sln.pt).
"""
from __future__ import annotations

import argparse
import sys

from ..errors import InputError

HELP = "pictures: top-down sheets, centre heatmaps, latent interpolation/sweeps, path-traced RGB"

KINDS = ("sheet", "heatmap", "interp", "sweep", "rgb")


def _graph_args(p: argparse.ArgumentParser, many: bool) -> None:
    action = "append" if many else "store"
    p.add_argument("--text", action=action, help="a room description" +
                   (" (repeat for more rows)" if many else ""))
    p.add_argument("--graph", action=action, metavar="GRAPH.json",
                   help="a scene graph file" + (" (repeat for more rows)" if many else ""))
    p.add_argument("--checkpoint", help="3D-SLN checkpoint (default scenes/checkpoints/sln.pt)")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("--room-size", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="room size in metres (default: the median training room)")
    p.add_argument("--prior", choices=("fitted", "normal"), default="fitted")


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="kind", metavar="KIND", required=True)
    p = sub.add_parser("sheet", help="top-down views of several samples per graph")
    _graph_args(p, many=True)
    p.add_argument("-n", type=int, default=5, help="samples per graph (default 5)")
    p.add_argument("--out", required=True, help="PNG path")
    p = sub.add_parser("heatmap", help="object-centre heatmaps over many samples")
    _graph_args(p, many=False)
    p.add_argument("-n", type=int, default=20000, help="samples (default 20000)")
    p.add_argument("--batch-size", type=int, default=2500, help="graphs per decoder pass")
    p.add_argument("--precision", choices=("bfloat16", "float32"), default="bfloat16",
                   help="decoder precision (default bfloat16: centres within ~1 cm of float32, "
                        "about 1.6x faster on a CPU)")
    p.add_argument("--out", required=True, help="PNG path")
    p = sub.add_parser("interp", help="layouts along a line between two latents")
    _graph_args(p, many=False)
    p.add_argument("--steps", type=int, default=7)
    p.add_argument("--out", required=True, help="PNG path")
    p = sub.add_parser("sweep", help="sweep single latent dimensions of one object")
    _graph_args(p, many=False)
    p.add_argument("--object", type=int, default=None,
                   help="object index (default: the first bed, else 0)")
    p.add_argument("--dims", type=int, nargs="+", default=None,
                   help="latent dimensions (default: the two with the widest fitted prior; "
                        "the paper's 11 and 62 belong to its own training run)")
    p.add_argument("--steps", type=int, default=7)
    p.add_argument("--out", required=True, help="PNG path")
    p = sub.add_parser("rgb", help="path-traced RGB image of a layout (Mitsuba)")
    p.add_argument("layout", help="layout JSON (sln-layout/1)")
    p.add_argument("--resolution", type=int, default=256)
    p.add_argument("--spp", type=int, default=128)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--variant", default="llvm_ad_rgb", help="Mitsuba variant (default llvm_ad_rgb)")
    p.add_argument("--out", required=True, help="PNG path")


def read_graphs(texts, graphs) -> list[tuple[str, object]]:
    """(title, SceneGraph) for every --text and --graph given (texts first)."""
    from ..graph.scene_graph import load_scene_graph
    from ..graph.text import parse_text

    texts = [texts] if isinstance(texts, str) else list(texts or [])
    graphs = [graphs] if isinstance(graphs, str) else list(graphs or [])
    out = []
    for t in texts:
        parsed = parse_text(t)
        for note in parsed.notes:
            print(f"note: {note}", file=sys.stderr)
        out.append((t, parsed.graph))
    for g in graphs:
        out.append((g, load_scene_graph(g)))
    if not out:
        raise InputError("give a scene graph with --text \"...\" or --graph GRAPH.json")
    return out


def run(args: argparse.Namespace) -> int:
    from ..apps import pictures

    if args.kind == "rgb":
        import mitsuba as mi

        from ..data.layout import load_layout

        layout = load_layout(args.layout)
        if args.variant not in mi.variants():
            raise InputError(f"--variant {args.variant!r} is not available; use one of "
                             f"{mi.variants()}")
        try:
            mi.set_variant(args.variant)
        except Exception as exc:  # e.g. no LLVM / CUDA library on this machine
            raise InputError(f"--variant {args.variant!r} cannot be used here ({exc})") from None
        path, _ = pictures.render_rgb_image(layout, args.out, resolution=args.resolution,
                                            spp=args.spp, seed=args.seed)
        print(f"wrote {path}")
        return 0
    from ..apps.generation import check_room_size
    from ..generator.sampling import load_generator

    gen = load_generator(args.checkpoint)
    size = check_room_size(args.room_size)
    graphs = read_graphs(args.text, args.graph)
    if args.kind != "sheet" and len(graphs) != 1:
        raise InputError(f"pictures {args.kind}: give exactly one of --text or --graph")
    if args.kind == "sheet":
        path = pictures.graph_sheet([g for _, g in graphs], gen, args.out, n=args.n,
                                    seed=args.seed, room_size=size,
                                    titles=[t for t, _ in graphs], prior=args.prior)
    elif args.kind == "heatmap":
        maps = pictures.center_heatmaps(graphs[0][1], gen, n=args.n, seed=args.seed,
                                        room_size=size, batch_size=args.batch_size,
                                        prior=args.prior,
                                        precision=args.precision)
        path = pictures.save_heatmaps(maps, args.out)
        print(f"{len(maps.centers)} samples decoded in {maps.seconds:.1f} s")
    elif args.kind == "interp":
        path, _ = pictures.interpolation_strip(graphs[0][1], gen, args.out, steps=args.steps,
                                               seed=args.seed, room_size=size, prior=args.prior)
    else:
        path = pictures.dimension_sweep(graphs[0][1], gen, args.out, obj=args.object,
                                        dims=args.dims, steps=args.steps, seed=args.seed,
                                        room_size=size, prior=args.prior)
    print(f"wrote {path}")
    return 0
