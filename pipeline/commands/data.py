"""``sln data``: generate a procedural bedroom split and its statistics."""
from __future__ import annotations

import argparse
from pathlib import Path

HELP = "generate procedural bedrooms (layouts.jsonl.gz) and their statistics (stats.json/.md)"


def configure(parser: argparse.ArgumentParser) -> None:
    from ..data import dataset

    parser.add_argument("--split", choices=dataset.SPLITS, default="train",
                        help="which split (sets the default size and seed; default train)")
    parser.add_argument("--n", type=int, default=None,
                        help="number of rooms (default: 50000 for train, 1000 for val/test)")
    parser.add_argument("--seed", type=int, default=None,
                        help="split seed (default: the split's fixed seed)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: the cache folder that load_split reads, "
                             "$SLN_DATA_DIR or <repo>/data, /<split>-seed<seed>)")
    parser.add_argument("--workers", type=int, default=2,
                        help="generator processes (default 2)")


def run(args: argparse.Namespace) -> int:
    from ..data import dataset

    out = args.out if args.out is not None else dataset.split_dir(args.split, seed=args.seed)
    result = dataset.write_split(out, args.split, args.n, seed=args.seed, workers=args.workers)
    print(dataset.stats_table(result.stats))
    if result.generated:
        rate = result.generated / max(result.generation_s, 1e-9)
        print(f"generated {result.generated} rooms in {result.generation_s:.1f} s "
              f"({rate:.0f} rooms/s, {args.workers} worker(s)); statistics in "
              f"{result.stats_s:.1f} s")
    else:
        print(f"reused {result.count} cached rooms (nothing generated); statistics in "
              f"{result.stats_s:.1f} s")
    print(f"wrote {result.layouts}, {result.stats_json}, {result.stats_md}")
    return 0
