"""Speed of the procedural bedroom generator: rooms per second, 1 and 2 worker processes.

    nice python -m bench.procedural_speed [--n 5000]

Prints numbers only (no assertions); the issue's target is 50,000 rooms in under 2 minutes on
2 cores (about 420 rooms/s).
"""
from __future__ import annotations

import argparse
import os
import resource
import time

from pipeline.data import dataset, procedural


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=5000, help="rooms per measurement")
    args = parser.parse_args()
    seed = dataset.SPLIT_SEEDS["train"]
    print(f"cpus: {os.cpu_count()}, load average: {os.getloadavg()[0]:.2f}")
    def cpu() -> float:  # this process and its finished workers, seconds
        own = resource.getrusage(resource.RUSAGE_SELF)
        kids = resource.getrusage(resource.RUSAGE_CHILDREN)
        return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime

    for workers in (1, 2):
        t0, c0 = time.perf_counter(), cpu()
        lines = procedural.generate_json_lines(seed, 0, args.n, workers=workers)
        dt, dc = time.perf_counter() - t0, cpu() - c0
        print(f"workers={workers}: {len(lines)} rooms in {dt:.2f} s wall ({dc:.2f} s CPU, "
              f"{1e3 * dc / len(lines):.2f} ms CPU/room) = {len(lines) / dt:.0f} rooms/s "
              f"-> 50,000 rooms in {50_000 / (len(lines) / dt):.0f} s")
    t0 = time.perf_counter()
    layouts = dataset.parse_layout_lines(lines)
    dt = time.perf_counter() - t0
    print(f"parsing + validating {len(layouts)} layouts: {dt:.2f} s "
          f"({1e3 * dt / len(layouts):.2f} ms/room)")


if __name__ == "__main__":
    main()
