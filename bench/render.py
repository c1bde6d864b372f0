"""Renderer speed: median forward+backward time per refinement step, and forward-only time.

    python -m bench.render [--steps 10] [--warmup 3] [--variant llvm_ad_rgb] [--threads N]
                           [--layout scenes/layouts/bedroom_13.json]

For the 13-object bedroom, at 64^2 and 128^2 and spp 4 and 16, for the projective integrator
(silhouette-correct gradients) and the ``aov`` baseline (interior-only gradients), it times

* ``fwd+bwd``: one refinement step: render (no labels) + class-conditioned-style L2 depth and
  cross-entropy loss + backward to all 13 boxes (centres, sizes, yaw);
* ``fwd``: a forward-only render under ``torch.no_grad`` (no labels);
* ``labels``: the extra 1-spp pixel-centre label pass that ``labels=True`` adds.

The projective rows are repeated with ``silhouette_spp=1`` (edge samples per pixel; the edge
pass dominates the step).

and prints a table and the ratio of the 128^2 spp 4 projective step to the 40 ms target.
Torch runs single-threaded: its share of the work is tiny and, on a shared 2-core machine,
OpenMP spin-waiting made small torch ops 10-100x slower. Numbers depend on the machine's load,
which is printed with the table.
"""
from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_MS = 40.0


def _time_config(layout, integrator, res, spp, steps, warmup, silhouette_spp=None):
    import torch

    from pipeline.render.camera import Camera
    from pipeline.render.renderer import LayoutParams, LayoutRenderer, RenderSettings

    cam = Camera.for_room(layout.room_size, res)
    sizes = layout.boxes[:, 3:] - layout.boxes[:, :3]
    renderer = LayoutRenderer(layout.room_size, layout.classes, cam,
                              RenderSettings(spp=spp, integrator=integrator,
                                             silhouette_spp=silhouette_spp), sizes=sizes)
    truth = LayoutParams.from_layout(layout)
    with torch.no_grad():
        target = renderer(truth, seed=10_000)
    tlabels = target.labels
    gen = torch.Generator().manual_seed(0)
    start = LayoutParams(truth.centers + 0.05 * torch.randn(truth.centers.shape, generator=gen),
                         truth.sizes.clone(), truth.yaw + 0.1 * torch.randn(truth.yaw.shape, generator=gen))
    params = LayoutParams(start.centers.clone().requires_grad_(), start.sizes.clone().requires_grad_(),
                          start.yaw.clone().requires_grad_())

    def step(seed):
        views = renderer(params, seed=seed, labels=False)
        p = views.semantics.clamp_min(1e-6)
        loss = ((views.depth - target.depth) ** 2).mean() \
            - torch.log(p.gather(0, tlabels[None])).mean()
        loss.backward()

    step_ms, fwd_ms, lab_ms = [], [], []
    for k in range(warmup + steps):
        t0 = time.perf_counter()
        step(k)
        t1 = time.perf_counter()
        with torch.no_grad():
            renderer(params, seed=k, labels=False)
        t2 = time.perf_counter()
        renderer._labels(k)
        t3 = time.perf_counter()
        if k >= warmup:
            step_ms.append(1000 * (t1 - t0))
            fwd_ms.append(1000 * (t2 - t1))
            lab_ms.append(1000 * (t3 - t2))
    return statistics.median(step_ms), statistics.median(fwd_ms), statistics.median(lab_ms)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.render", description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--variant", default="llvm_ad_rgb")
    parser.add_argument("--threads", type=int, default=0, help="Dr.Jit threads (0: its default)")
    parser.add_argument("--layout", default=str(ROOT / "scenes" / "layouts" / "bedroom_13.json"))
    args = parser.parse_args(argv)

    import drjit as dr
    import mitsuba as mi
    import torch

    mi.set_variant(args.variant)
    torch.set_num_threads(1)
    if args.threads:
        dr.set_thread_count(args.threads)
    from pipeline.data.layout import load_layout

    layout = load_layout(args.layout)
    load0 = os.getloadavg()[0]
    rows = []
    configs = [(i, None) for i in ("projective", "aov")] + [("projective", 1)]
    for integrator, sil in configs:
        name = integrator if sil is None else f"{integrator}, silhouette spp {sil}"
        for res in (64, 128):
            for spp in (4, 16):
                ms = _time_config(layout, integrator, res, spp, args.steps, args.warmup, sil)
                rows.append((name, res, spp) + ms)
                print(f"  {name:30s} {res:3d}^2 spp {spp:2d}: fwd+bwd {ms[0]:7.1f} ms  "
                      f"fwd {ms[1]:6.1f} ms  labels {ms[2]:5.1f} ms", flush=True)
    load1 = os.getloadavg()[0]
    print()
    print(f"{layout.num_objects}-object room, variant {args.variant}, Dr.Jit threads "
          f"{dr.thread_count()}, torch threads 1, {os.cpu_count()} CPUs, load average "
          f"{load0:.1f} -> {load1:.1f}; medians of {args.steps} steps after {args.warmup} warm-up")
    print()
    print("| integrator | resolution | spp | fwd+bwd ms/step | fwd-only ms | label pass ms |")
    print("|---|---|---|---|---|---|")
    for integrator, res, spp, step, fwd, lab in rows:
        print(f"| {integrator} | {res}x{res} | {spp} | {step:.1f} | {fwd:.1f} | {lab:.1f} |")
    ref = next(r for r in rows if r[:3] == ("projective", 128, 4))
    print()
    print(f"projective 128x128 spp 4: {ref[3]:.1f} ms per step = {ref[3] / TARGET_MS:.2f} x the "
          f"{TARGET_MS:.0f} ms target")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
