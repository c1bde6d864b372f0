"""Time the batched heatmap decoder: 20,000 samples of a bedroom graph.

    .venv/bin/python -m bench.heatmap [--checkpoint scenes/checkpoints/sln.pt] [-n 20000]

Prints wall and process CPU seconds per batch size and precision (the machine's other load
shows as wall >> CPU / threads).
"""
from __future__ import annotations

import argparse
import time

import torch

TEXT = ("A double bed with a nightstand on each side. A lamp is on each nightstand. "
        "A wardrobe is to the left of the bed. A tall bookshelf stands behind the desk.")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", default=None)
    p.add_argument("-n", type=int, default=20000)
    p.add_argument("--batch-sizes", type=int, nargs="+", default=[1000, 2500, 5000])
    p.add_argument("--precisions", nargs="+", default=["float32", "bfloat16"])
    args = p.parse_args(argv)
    from pipeline.generator.sampling import load_generator
    from pipeline.apps.pictures import center_heatmaps
    from pipeline.graph.text import text_to_graph

    gen = load_generator(args.checkpoint)
    graph = text_to_graph(TEXT)
    print(f"torch threads {torch.get_num_threads()}, graph of {graph.num_objects} objects, "
          f"{len(graph.relations)} relations")
    for precision in args.precisions:
        for bs in args.batch_sizes:
            c0, t0 = time.process_time(), time.perf_counter()
            maps = center_heatmaps(graph, gen, n=args.n, seed=0, batch_size=bs,
                                   precision=precision)
            print(f"{precision:9s} batch {bs:5d}: {len(maps.centers)} samples in "
                  f"{time.perf_counter() - t0:6.1f} s wall, {time.process_time() - c0:6.1f} s CPU")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
