"""How much 3D IoU can image-driven refinement reach on a folder of targets?

    python -m bench.iou_ceiling TARGET_DIR [--min-coverage 0.002] [--checkpoint PATH] [--seed 0]

For each target EXR (with its ground-truth layout and instance channel) an object counts as
*visible* when its instance covers at least ``--min-coverage`` of the image. The printed ceiling
is the mean 3D IoU of a layout in which every visible object is exact and every other object
keeps the box of a prior sample of the scene graph (what refinement starts from): the best an
image-only method can do without guessing hidden objects. Prints the visible fraction, the
prior-sample IoU and the ceiling.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def iou_ceiling(target_dir, *, min_coverage: float = 0.002, checkpoint=None, seed: int = 0) -> dict:
    import torch

    from pipeline.refine import loop as R
    from pipeline.render.exr import read_target
    from pipeline.eval.metrics import BIN_RADIANS, box_iou_3d
    from pipeline.generator.checkpoint import DEFAULT_CHECKPOINT
    from pipeline.generator.sampling import load_generator

    gen = load_generator(checkpoint or DEFAULT_CHECKPOINT, "cpu", kind="sln")
    files = sorted(Path(target_dir).glob("*.exr"))
    visible, prior, ceiling = [], [], []
    for f in files:
        target = read_target(f)
        if target.layout is None or target.instances is None:
            continue
        inst = np.asarray(target.instances)
        counts = np.bincount(inst.ravel(), minlength=target.layout.num_objects + 1)[1:]
        seen = counts >= min_coverage * inst.size  # (O,)
        z = gen.prior_sample(target.graph, 1, seed)[0]
        with torch.no_grad():
            c, s, y = R.decoded_params(gen, target.graph, z, target.room_size, R.RefineSettings())
        start = R.layout_from_tensors(c, s, y, target.graph, target.room_size)
        iou = box_iou_3d(start.boxes, start.angle_bins * BIN_RADIANS,
                         target.layout.boxes, target.layout.angle_bins * BIN_RADIANS)  # (O,)
        visible.append(seen.mean())
        prior.append(iou.mean())
        ceiling.append(np.where(seen, 1.0, iou).mean())
    return {"targets": len(visible), "visible_fraction": float(np.mean(visible)),
            "prior_iou": float(np.mean(prior)), "ceiling_iou": float(np.mean(ceiling))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("targets")
    p.add_argument("--min-coverage", type=float, default=0.002)
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    r = iou_ceiling(a.targets, min_coverage=a.min_coverage, checkpoint=a.checkpoint, seed=a.seed)
    print(f"{r['targets']} targets; objects covering >= {100 * a.min_coverage:.2f} % of the image: "
          f"{100 * r['visible_fraction']:.0f} %; prior-sample 3D IoU {r['prior_iou']:.3f}; "
          f"ceiling (those exact, the rest as sampled) {r['ceiling_iou']:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
