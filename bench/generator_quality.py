"""Raw and delivered quality of generator checkpoints on graphs of every size and density.

    python -m bench.generator_quality scenes/checkpoints/sln.pt [more.pt ...] --split val --n 300 \
        [--graphs mixed|neighbour]

``--graphs neighbour`` relates each object to a near neighbour instead, as people write graphs
(:func:`pipeline.apps.quality.neighbour_test_graphs`). Prints one markdown table (two rows per
checkpoint: raw decoder output, delivered layout) plus diversity and active latent dimensions;
``--json FILE`` also writes the numbers.
"""
from __future__ import annotations

import argparse
import json
import os
import time


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("checkpoints", nargs="+")
    p.add_argument("--split", default="val")
    p.add_argument("--n", type=int, default=300)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--samples", type=int, default=10)
    p.add_argument("--diversity-graphs", type=int, default=100)
    p.add_argument("--prior", default="fitted")
    p.add_argument("--graphs", choices=("mixed", "neighbour"), default="mixed",
                   help="mixed: every size and density (default); neighbour: each object "
                        "related to a near neighbour, as people write graphs")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)

    from pipeline.data import dataset
    from pipeline.apps.quality import (QUALITY_HEADER, format_quality, generator_quality,
                                       mixed_test_graphs, neighbour_test_graphs)
    from pipeline.generator.sampling import LayoutGenerator

    layouts = dataset.load_split(args.split, args.n)
    ranges = dataset.training_size_ranges()
    make_graphs = mixed_test_graphs if args.graphs == "mixed" else neighbour_test_graphs
    graphs = make_graphs(layouts, args.n, args.seed, dataset.attribute_cutoffs())
    rows, extra, results = [], [], {}
    for path in args.checkpoints:
        gen = LayoutGenerator.load(path)
        t0 = time.perf_counter()
        q = generator_quality(gen, graphs, ranges=ranges, seed=args.seed, prior=args.prior,
                              samples=args.samples, diversity_graphs=args.diversity_graphs)
        name = os.path.basename(path)
        rows.append(format_quality(name, q))
        extra.append(f"{name}: position STD {q['std_position']:.3f}, rotation STD "
                     f"{q['std_rotation_bins']:.2f} bins, active latent dims {q['active_dims']}, "
                     f"by kind raw {q['raw']['by_kind']} ({time.perf_counter() - t0:.1f} s)")
        results[path] = q
    print(f"{args.split} split, {len(graphs)} {args.graphs} graphs (seed {args.seed}, prior "
          f"{args.prior}); load {os.getloadavg()[0]:.2f}")
    print(QUALITY_HEADER)
    print("\n".join(rows))
    print("\n".join(extra))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1, default=float)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
