"""Speed of the layout generator: sampling a batch of 128 graphs, and training throughput.

    python -m bench.model [--checkpoint scenes/checkpoints/sln.pt] [--repeats 20] [--threads N]

Prints the median time to decode a batch of 128 validation-style graphs (the paper: 70 ms on a
Titan Xp; our target: <= 35 ms on 2 CPU cores) in float32 and with bfloat16 autocast, the time of
the full ``LayoutGenerator.sample_batch`` (decoding plus building validated Layouts), and the
training throughput (graphs per second, forward + backward + Adam step, batch 128). CPU always;
CUDA too when present. Not a test: numbers only.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

PAPER_MS = 70.0
TARGET_MS = 35.0


def graphs_for_bench(n: int, seed: int = 0):
    """n procedural rooms and one training-style scene graph of each."""
    from pipeline.data.procedural import generate_room
    from pipeline.data.relations import sample_training_graph

    rng = np.random.default_rng(seed)
    layouts = [generate_room(10_000_000 + i) for i in range(n)]
    graphs = [sample_training_graph(lay, rng) for lay in layouts]
    return layouts, graphs


def _median_ms(fn, repeats: int, warmup: int = 3) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def bench_sampling(gen, graphs, layouts, repeats: int) -> dict:
    from pipeline.generator.model import collate

    sizes = [lay.room_size for lay in layouts]
    z = [gen.prior_sample(g, 1, seed=i)[0] for i, g in enumerate(graphs)]
    batch = collate(graphs, sizes, device=gen.device)
    zz = torch.zeros(batch.classes.shape[0], gen.latent_dim)
    zz[batch.object_mask] = torch.cat(z)
    out = {"graphs": len(graphs), "nodes": int(batch.classes.shape[0]),
           "triples": int(batch.triples.shape[0])}
    for precision in ("float32", "bfloat16"):
        gen.precision = precision
        with torch.inference_mode():
            out[f"decode_{precision}_ms"] = _median_ms(lambda: gen.decode_batch(graphs, z, sizes),
                                                       repeats)
        out[f"sample_{precision}_ms"] = _median_ms(lambda: gen.sample_batch(graphs, z, sizes),
                                                   repeats)
    gen.precision = "float32"
    return out


def bench_training(kind: str, layouts, cutoffs, steps: int, precision: str) -> float:
    from pipeline.generator.model import LayoutModel, SLNConfig
    from pipeline.generator.train import autocast, training_batch

    torch.manual_seed(0)
    model = LayoutModel(SLNConfig(kind=kind))
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    rng = np.random.default_rng(0)
    times = []
    for i in range(steps + 2):
        t = time.perf_counter()
        idx = rng.choice(len(layouts), size=128, replace=False)
        batch = training_batch(layouts, idx, rng, cutoffs=cutoffs)
        with autocast(precision, "cpu"):
            terms = model.loss(batch)
        opt.zero_grad()
        terms.total.backward()
        opt.step()
        if i >= 2:
            times.append(time.perf_counter() - t)
    return 128 / statistics.median(times)


def main(argv=None) -> int:
    from pipeline.generator.checkpoint import DEFAULT_CHECKPOINT
    from pipeline.generator.sampling import LayoutGenerator

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", default=str(DEFAULT_CHECKPOINT))
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--train-steps", type=int, default=5,
                   help="timed training steps per model and precision (0: skip training)")
    p.add_argument("--threads", type=int, default=None)
    args = p.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    # bfloat16 autocast is fast only where the CPU has bfloat16 instructions (AVX512-BF16,
    # AMX); on an AVX2-only CPU it is emulated and several times slower than float32.
    print(f"torch {torch.__version__}, {torch.get_num_threads()} CPU threads, CPU capability "
          f"{torch.backends.cpu.get_cpu_capability()}")
    layouts, graphs = graphs_for_bench(128)
    gen = LayoutGenerator.load(args.checkpoint)
    r = bench_sampling(gen, graphs, layouts, args.repeats)
    print(f"batch: {r['graphs']} graphs, {r['nodes']} nodes (objects + room nodes), "
          f"{r['triples']} triples")
    for precision in ("float32", "bfloat16"):
        ms = r[f"decode_{precision}_ms"]
        print(f"decode 128 graphs, {precision:8s}: {ms:7.1f} ms median  "
              f"(paper {PAPER_MS:.0f} ms: x{PAPER_MS / ms:.2f}; target {TARGET_MS:.0f} ms: "
              f"x{TARGET_MS / ms:.2f})")
        print(f"sample_batch -> 128 Layouts, {precision:8s}: {r[f'sample_{precision}_ms']:7.1f} ms "
              "median (decode + validated Layout objects)")
    from pipeline.data.relations import compute_attribute_cutoffs

    cutoffs = compute_attribute_cutoffs(layouts)
    for kind in ("sln", "gcn") if args.train_steps > 0 else ():  # 0: sampling only
        for precision in ("float32", "bfloat16"):
            gps = bench_training(kind, layouts, cutoffs, args.train_steps, precision)
            print(f"train {kind}, {precision:8s}: {gps:7.1f} graphs/s "
                  f"({128 / gps * 1e3:.0f} ms per step of 128, data sampling included)")
    if torch.cuda.is_available():
        gpu = LayoutGenerator.load(args.checkpoint, device="cuda")
        def run():
            gpu.decode_batch(graphs, [gpu.prior_sample(g, 1, 0)[0] for g in graphs],
                             [lay.room_size for lay in layouts])
            torch.cuda.synchronize()
        print(f"decode 128 graphs on CUDA: {_median_ms(run, args.repeats):.1f} ms median")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
