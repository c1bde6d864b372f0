"""Speed of the relation stage: ``python bench/bench_relations.py [--repeats N]``.

Training re-samples a scene graph for each of the 128 rooms of every batch, so
``sample_training_graph`` must stay well below a millisecond per room (target: < 0.3 ms for a
13-object room). Prints microseconds per call; asserts nothing.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from pipeline.data.relations import (compute_attribute_cutoffs, full_scene_graph, relation_matrix,
    sample_training_graph)


def _time(fn, repeats: int, rounds: int = 5) -> float:
    """Best of ``rounds`` means over ``repeats`` calls, in microseconds (the CPU is shared, so
    the minimum is the least noisy estimate of the cost itself)."""
    fn()  # warm-up
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1000)
    args = parser.parse_args()
    # The tests' hand-made 13-object bedroom (two "on" pairs, flush night stands): benchmarks
    # reuse the tests' builders rather than keeping a copy.
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from test_relations import bedroom

    layout = bedroom()
    cutoffs = compute_attribute_cutoffs([layout])
    rng = np.random.default_rng(0)
    boxes, bins = layout.boxes, layout.angle_bins
    rows = [
        ("relation_matrix (arrays)", lambda: relation_matrix(boxes, bins)),
        ("sample_training_graph k=1", lambda: sample_training_graph(layout, rng)),
        ("sample_training_graph k=1 + attributes",
         lambda: sample_training_graph(layout, rng, cutoffs=cutoffs)),
        ("sample_training_graph k=3", lambda: sample_training_graph(layout, rng, partners_per_object=3)),
        ("full_scene_graph", lambda: full_scene_graph(layout)),
    ]
    print(f"hand-made 13-object room, best of 5 x {args.repeats} calls, numpy {np.__version__}")
    for name, fn in rows:
        print(f"  {name:42s} {_time(fn, args.repeats):8.1f} us/call")
    try:
        from pipeline.data.procedural import generate_room
    except ImportError:
        return
    rooms = [r for r in (generate_room(s) for s in range(400)) if r.num_objects == 13]
    cut = compute_attribute_cutoffs(rooms)
    it = iter(range(10**9))

    def one_room(**kw):
        sample_training_graph(rooms[next(it) % len(rooms)], rng, **kw)

    print(f"{len(rooms)} procedural 13-object rooms (generate_room seeds 0..399), round robin")
    print(f"  {'sample_training_graph k=1':42s} {_time(one_room, args.repeats):8.1f} us/call")
    print(f"  {'sample_training_graph k=1 + attributes':42s} "
          f"{_time(lambda: one_room(cutoffs=cut), args.repeats):8.1f} us/call")


if __name__ == "__main__":
    main()
