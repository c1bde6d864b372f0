#!/usr/bin/env python
"""Refine a layout of a scene graph until its renders match a target depth + semantics EXR.

    python run_refine.py [TARGET.exr] [--graph GRAPH.json] [--checkpoint PATH] [--steps 60]
                         [--attempts 6] [--resolution 128] [--spp N] [--seed 0]
                         [--variant llvm_ad_rgb] [--device cpu] [--threads 1] [--out DIR]
                         [--init prior|fit|posterior] [--sequential] [--repair-relations]
                         [--quiet]

With no TARGET it refines the shipped ``scenes/targets/default.exr`` at the paper's setting
(60 steps x 6 attempts at 128 x 128; about 12 s on two cores). Outputs (see README,
"Refinement"): refined_layout.json, initial_layout.json, initial.exr, refined.exr, sheet.png,
metrics.json. Bad input: one line on stderr, exit status 2, nothing written.

This file is only the command line; the work is :func:`pipeline.refine.run.refine_target`.
The Mitsuba variant and the torch device are chosen here and nowhere else.
"""
from __future__ import annotations

import argparse
import sys

from pipeline import errors
from pipeline.errors import InputError
from pipeline.refine.settings import RefineSettings


def build_parser() -> argparse.ArgumentParser:
    d = RefineSettings()
    p = argparse.ArgumentParser(prog="run_refine.py", description=__doc__.splitlines()[1])
    p.add_argument("target", nargs="?", default=None,
                   help="target EXR (default: the shipped scenes/targets/default.exr)")
    p.add_argument("--graph", default=None, help="scene graph JSON overriding the EXR header's")
    p.add_argument("--checkpoint", default=None,
                   help="3D-SLN checkpoint (default: scenes/checkpoints/sln.pt)")
    p.add_argument("--steps", type=int, default=None, help=f"steps per attempt ({d.steps})")
    p.add_argument("--attempts", type=int, default=None,
                   help=f"independent starts, best kept ({d.attempts})")
    p.add_argument("--resolution", type=int, default=None,
                   help=f"render size in pixels ({d.resolution})")
    p.add_argument("--spp", type=int, default=None, help=f"samples per pixel ({d.spp})")
    p.add_argument("--seed", type=int, default=0, help="seed of samples and render noise (0)")
    p.add_argument("--variant", default="llvm_ad_rgb",
                   help="Mitsuba variant (llvm_ad_rgb; cuda_ad_rgb on a GPU)")
    p.add_argument("--device", default="cpu", help="torch device of the generator (cpu, cuda)")
    p.add_argument("--out", default=None, help="output folder (default: out/refine)")
    p.add_argument("--threads", type=int, default=1,
                   help="Dr.Jit render threads (1: reproducible; more: faster, but parallel "
                        "gradient sums change the last bits, and so the result, run to run)")
    p.add_argument("--repair-relations", action=argparse.BooleanOptionalAction, default=None,
                   help="post-process the refined layout like sampled ones (relation repair, "
                        "settling) and render it again (default: on for --init prior and "
                        "posterior, off for fit); see README")
    p.add_argument("--init", choices=("prior", "fit", "posterior"), default=None,
                   help=f"where the attempts start ({d.init}): prior samples given the graph; "
                        "boxes fitted to the target's pixels, encoded (fit); or the paper's "
                        "protocol, the posterior of the target's own layout (needs it)")
    p.add_argument("--sequential", action="store_true",
                   help="run the attempts one after another (the comparison path; slower)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def check_args(args: argparse.Namespace) -> None:
    """The flags' limits (docs/formats.md, "Limits"), checked before anything is loaded."""
    d = RefineSettings()
    errors.check_seed(args.seed)
    for name, hi in (("steps", errors.MAX_STEPS), ("attempts", errors.MAX_ATTEMPTS)):
        if getattr(args, name) is not None:
            errors.check_int(getattr(args, name), f"--{name}", 1, hi)
    errors.check_int(args.threads, "--threads", 1, errors.MAX_THREADS)
    res = args.resolution if args.resolution is not None else d.resolution
    errors.check_image(res, args.spp if args.spp is not None else d.spp)
    if not args.variant.endswith("_ad_rgb"):
        raise InputError(f"--variant {args.variant!r} cannot refine: use an autodiff RGB "
                         "variant, llvm_ad_rgb (CPU) or cuda_ad_rgb (GPU)")


def main(argv: list[str] | None = None) -> int:
    """Exit status: 0; 2 on bad input; 130 on Ctrl-C, 143 on SIGTERM (one line, nothing
    written, temporary files removed)."""
    return errors.run_cli(lambda: _main(argv))


def _main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        check_args(args)
        import mitsuba as mi
        import torch

        if args.variant not in mi.variants():
            raise InputError(f"--variant {args.variant!r} is not available; use one of "
                             f"{mi.variants()}")
        try:
            mi.set_variant(args.variant)
        except Exception as exc:  # e.g. no LLVM / CUDA library on this machine
            raise InputError(f"--variant {args.variant!r} cannot be used here ({exc})") from None
        try:
            torch.empty(0, device=args.device)
        except Exception as exc:
            raise InputError(f"--device {args.device!r} cannot be used here ({exc}); "
                             "use cpu") from None
        import drjit as dr

        from pipeline.io import claim_output
        from pipeline.refine.run import DEFAULT_OUT, refine_target

        if args.threads < 1:
            raise InputError(f"--threads must be >= 1, got {args.threads}")
        # Gradients reach the boxes through parallel scatter-adds; with several threads their
        # summation order, hence the last bits of every step, varies between runs, and 60
        # steps amplify that into different layouts. One thread: same seed, same result.
        dr.set_thread_count(args.threads)

        # The tensors of one refinement are small; torch's intra-op threads then only compete
        # with Dr.Jit's render threads (measured: 1.14 s vs 0.42 s per step at 128^2 on a busy
        # two-core machine).
        torch.set_num_threads(1)
        d = RefineSettings()
        chosen = {k: getattr(args, k) if getattr(args, k) is not None else getattr(d, k)
                  for k in ("steps", "attempts", "resolution")}
        # --out is checked and held against a second run before the refinement starts
        with claim_output(args.out if args.out is not None else DEFAULT_OUT, what="--out"):
            run = refine_target(
                target_path=args.target, graph_path=args.graph, checkpoint=args.checkpoint,
                steps=chosen["steps"], attempts=chosen["attempts"],
                resolution=chosen["resolution"], spp=args.spp,
                seed=args.seed, variant=args.variant, device=args.device, out=args.out,
                progress=not args.quiet,
                settings=RefineSettings(repair_relations=args.repair_relations,
                                        batched=not args.sequential,
                                        **({} if args.init is None else {"init": args.init})))
    except InputError as exc:
        print(f"error: {errors.one_line(exc)}", file=sys.stderr)
        return 2
    m = run.metrics
    print(f"wrote {', '.join(run.files)} to {run.out}")
    rows = [("3D IoU", "iou_3d"), ("depth MSE (class-cond.)", "depth_mse"),
            ("semantic CE", "semantic_ce"), ("scene-graph accuracy", "scene_graph_accuracy"),
            ("objects in collision", "objects_in_collision"),
            ("sizes plausible", "sizes_plausible")]
    fmt = lambda v: "n/a" if v is None else f"{v:.4f}"  # noqa: E731
    print(f"{'metric':26s} {'before':>8s} {'after':>8s} {'improve %':>9s}")
    for name, key in rows:
        imp = m["improvement_percent"].get(key)
        print(f"{name:26s} {fmt(m['before'].get(key)):>8s} {fmt(m['after'].get(key)):>8s} "
              f"{'n/a' if imp is None else f'{imp:+.1f}':>9s}")
    print(f"{m['seconds_per_step']:.3f} s per step, {m['seconds_total']:.1f} s in total")
    return 0


if __name__ == "__main__":
    sys.exit(main())
