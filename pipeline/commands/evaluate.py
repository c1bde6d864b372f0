"""``sln evaluate``: the paper's Table 1 analog (plus plausibility) on held-out scene graphs."""
from __future__ import annotations

import argparse
import sys
import time

from ..errors import MAX_EVALUATE_N, MAX_LAYOUTS, InputError, check_int

HELP = "score Random, Perturbed, GCN, GCN+noise and 3D-SLN layouts on held-out scene graphs"


def configure(parser: argparse.ArgumentParser) -> None:
    from ..apps.evaluate import METHOD_NAMES

    parser.add_argument("--split", default="test", choices=("train", "val", "test"),
                        help="dataset split whose rooms give the graphs (default: test)")
    parser.add_argument("--n", type=int, default=1000,
                        help="number of rooms (or, with --graphs, at most this many files)")
    parser.add_argument("--seed", type=int, default=0, help="seeds the graphs and every method")
    parser.add_argument("--out", required=True, help="folder for results.md and results.json")
    parser.add_argument("--layouts", default=None, metavar="DIR",
                        help="a folder of sln-layout/1 files: alone, the ground truth to sample "
                             "graphs from instead of the split; with --graphs, another "
                             "system's answers to those graphs (row 'layouts')")
    parser.add_argument("--graphs", default=None, metavar="DIR",
                        help="with --layouts: the sln-scene-graph/1 files the layouts answer, "
                             "matched by file name (alone: deprecated name of --layouts)")
    parser.add_argument("--ckl-reference", default="dataset", metavar="DIR",
                        help="layouts whose class frequencies CKL compares with (default: the "
                             "training split's)")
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
    parser.add_argument("--skip-invalid", action="store_true",
                        help="with --layouts/--graphs: leave out invalid files, one 'skipped "
                             "FILE: reason' line each on stderr (default: stop at the first)")
    parser.add_argument("--graph-mix", choices=("paper", "mixed", "neighbour"), default="paper",
                        help="paper: whole rooms, one partner per object (default, as the paper); "
                             "mixed: graphs of every size and density; neighbour: each object "
                             "related to a near neighbour, as people write graphs")


def check_counts(args: argparse.Namespace) -> None:
    """--n, --samples and --diversity-graphs, before the split or the layouts are read (the
    library checks them too, but only after seconds of loading)."""
    check_int(args.n, "evaluate: --n", 1, MAX_EVALUATE_N)
    check_int(args.samples, "evaluate: --samples", 2, MAX_LAYOUTS,
              hint=" (a spread needs two samples)")
    if args.diversity_graphs is not None:
        check_int(args.diversity_graphs, "evaluate: --diversity-graphs", 1, MAX_EVALUATE_N)


def run(args: argparse.Namespace) -> int:
    from ..apps.evaluate import evaluate, write_results
    from ..apps import evaluate_layouts as el

    check_counts(args)
    methods = None
    if args.methods is not None:
        methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    layouts, graphs = args.layouts, args.graphs
    if layouts is None and graphs is not None:
        print("warning: --graphs DIR alone is deprecated (it takes layouts); use --layouts DIR",
              file=sys.stderr)
        layouts, graphs = graphs, None
    log = lambda line: print(line, file=sys.stderr)  # noqa: E731
    t0 = time.perf_counter()
    if layouts is None:
        if args.skip_invalid:
            raise InputError("--skip-invalid applies to --layouts (and --graphs) folders only")
        result = evaluate(
            split=args.split, n=args.n, seed=args.seed, samples=args.samples,
            checkpoint_dir=args.checkpoints, methods=methods,
            diversity_graphs=args.diversity_graphs, device=args.device,
            cutoffs=None if args.no_attributes else "dataset", log=log, graph_mix=args.graph_mix,
        )
        md, js = write_results(result, args.out)
    else:
        extra = {} if graphs is not None else {
            "cutoffs": None if args.no_attributes else "dataset", "graph_mix": args.graph_mix}
        result = el.evaluate_layouts(
            layouts_dir=layouts, graphs_dir=graphs, n=args.n, seed=args.seed,
            samples=args.samples, methods=methods if graphs is None or methods else (),
            ckl_reference=args.ckl_reference, log=log, skip_invalid=args.skip_invalid,
            checkpoint_dir=args.checkpoints,
            device=args.device, diversity_graphs=args.diversity_graphs, **extra)
        md, js = el.write_results(result, args.out)
    if not args.quiet:
        print(result.to_markdown())
        if layouts is not None:
            print(el.peer_markdown(result))
    print(f"wrote {md} and {js} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0
