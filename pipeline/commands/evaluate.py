"""``sln evaluate``: the paper's Table 1 analog (plus plausibility) on held-out scene graphs."""
from __future__ import annotations

import argparse
import sys
import time

HELP = "score Random, Perturbed, GCN, GCN+noise and 3D-SLN layouts on held-out scene graphs"


def configure(parser: argparse.ArgumentParser) -> None:
    from ..apps.evaluate import METHOD_NAMES

    parser.add_argument("--split", default="test", choices=("train", "val", "test"),
                        help="dataset split whose rooms give the graphs (default: test)")
    parser.add_argument("--n", type=int, default=1000,
                        help="number of rooms (or, with --graphs, at most this many files)")
    parser.add_argument("--seed", type=int, default=0, help="seeds the graphs and every method")
    parser.add_argument("--out", required=True, help="folder for results.md and results.json")
    parser.add_argument("--graphs", default=None, metavar="DIR",
                        help="evaluate on a folder of sln-layout/1 JSON files instead of the split")
    parser.add_argument("--samples", type=int, default=10,
                        help="proposals per graph for the STD, collision and out-of-room columns")
    parser.add_argument("--diversity-graphs", type=int, default=None, metavar="K",
                        help="compute the STD columns on the first K graphs only (default: all)")
    parser.add_argument("--checkpoints", default=None, metavar="DIR",
                        help="folder with sln.pt and gcn.pt (default: scenes/checkpoints)")
    parser.add_argument("--methods", default=None,
                        help="comma-separated subset of: " + ", ".join(METHOD_NAMES))
    parser.add_argument("--no-attributes", action="store_true",
                        help="leave every attribute of the sampled graphs 'none' (default: drawn "
                             "against the training split's cut-offs, as in training)")
    parser.add_argument("--device", default="cpu", help="torch device of the models (cpu, cuda)")
    parser.add_argument("--quiet", action="store_true", help="do not print the table")
    parser.add_argument("--graph-mix", choices=("paper", "mixed"), default="paper",
                        help="paper: whole rooms, one partner per object (default, as the paper); "
                             "mixed: graphs of every size and density")


def run(args: argparse.Namespace) -> int:
    from ..apps.evaluate import evaluate, write_results

    methods = None
    if args.methods is not None:
        methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    t0 = time.perf_counter()
    result = evaluate(
        split=args.split, n=args.n, seed=args.seed, samples=args.samples,
        graphs_dir=args.graphs, checkpoint_dir=args.checkpoints, methods=methods,
        diversity_graphs=args.diversity_graphs, device=args.device,
        cutoffs=None if args.no_attributes else "dataset",
        log=lambda line: print(line, file=sys.stderr), graph_mix=args.graph_mix,
    )
    md, js = write_results(result, args.out)
    if not args.quiet:
        print(result.to_markdown())
    print(f"wrote {md} and {js} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0
