"""EXR refinement benchmark: the paper's Table 2, with speed, beside baselines.

    python -m bench.refine [--targets DIR | --n 150 [--start 0]] [--workers N] [--steps 60] [--attempts 6]
                           [--resolution 128] [--seed 0] [--out DIR] [--variants ours,aov,...]
                           [--scaling] [--checkpoint PATH] [--backend {local,ray}] [--address ADDR]

With ``--n`` it renders N target EXRs from held-out test rooms (ground truth in each header) into
``OUT/targets``; with ``--targets`` it reads any folder of target EXRs. Every target is refined
by every variant (rows of the table):

* ``ours``: prior start given only the scene graph, 3D point warm-up + point term, projective
  (silhouette-correct) gradients, latent codes + decoder copy optimized -- what
  ``run_refine.py`` does.
* ``paperloss``: ours with the paper's loss only (class-conditioned depth, no 3D point term,
  no warm-up).
* ``aov``: the same loop, depth and semantics from Mitsuba's ``aov`` integrator (derivatives in
  object interiors only, no silhouette terms): the baseline.
* ``latent``: ours, latent codes only (decoder frozen).
* ``paper``: the paper's protocol: the start is drawn from the encoder's posterior of the
  ground-truth layout (it sees the answer; labelled as such, for reading beside Table 2).
* ``classdepth`` / ``fitclassdepth``: ours / init fit with the paper's class-conditioned depth
  term in place of the plain per-pixel depth MSE; ``bothdepth``: both terms.
* ``fit`` and its ablations (``fitseen``, ``floating``, ``fitlr03``), ``nophysics`` and the
  single-hinge ablations, ``noschedule``, ``sequential``: see ``VARIANTS`` below.

Columns: Pre / Post / Improvement of mean 3D IoU (rotated boxes, per object, matched by graph
node), class-conditioned depth MSE and semantic CE; scene-graph accuracy after refinement;
median seconds per scene and per step. Writes ``results.md``, ``results.json`` and
``scenes.csv``. Workers are separate processes, each with a fixed thread count (1 by default)
and a per-scene seed, so results do not depend on the number of workers.

``--backend ray`` runs the same jobs on Ray actors instead of a local process pool (on this
machine, or on a cluster with ``--address``; ``bench/refine_ray.py``), with the same results.

``--scaling`` adds a sweep of seconds per step against resolution and object count
(``scaling.md``).
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import multiprocessing as mp
import os
import statistics
import sys
import time
from pathlib import Path

VARIANTS = {
    "ours": ({}, "ours: prior start, 3D point warm-up + term, fitted-box term, projective "
                 "gradients, latent + decoder, the winner repaired (the refined layouts before "
                 "the repair are reported under the table)"),
    "nofitbox": ({"fit_box_weight": 0.0}, "ours without the fitted-box term (prior start)"),
    "aov": ({"integrator": "aov"}, "baseline: same loop, aov integrator (no silhouette gradients)"),
    "paperloss": ({"point_weight": 0.0, "point_warmup_steps": 0, "beta": 1.0, "delta": 0.0,
                   "fit_box_weight": 0.0},
                  "ours with the paper's loss only (class-conditioned depth, no 3D point or "
                  "fitted-box term, no warm-up)"),
    "latent": ({"optimize": "latent"}, "ours, latent codes only"),
    "sil4": ({"silhouette_spp": None},
             "ours with spp (4) edge samples per pixel in the silhouette pass, not 1"),
    "paper": ({"init": "posterior"}, "paper protocol: start from the GT layout's posterior"),
    "bothdepth": ({"beta": 1.0}, "ours + the class-conditioned depth term (weight 1)"),
    "sequential": ({"batched": False}, "ours, attempts one after another (one renderer and "
                                       "decoder pass each; no coarse phase or dropping)"),
    "fit": ({"init": "fit"}, "ours from boxes fitted to the target's pixels, encoded (init fit)"),
    "floating": ({"init": "fit", "ground_objects": False},
                 "init fit, heights free (objects not kept on the floor / their support)"),
    "fitlr03": ({"init": "fit", "fit_lr_scale": 0.3},
                "init fit at the previous rate (learning rates x 0.3 instead of x 0.1)"),
    "classdepth": ({"beta": 1.0, "delta": 0.0},
                   "ours with the paper's class-conditioned depth term instead of plain depth MSE"),
    "fitbothdepth": ({"init": "fit", "beta": 1.0},
                     "init fit with both depth terms (class-conditioned and per-pixel)"),
    "fitclassdepth": ({"init": "fit", "beta": 1.0, "delta": 0.0},
                      "init fit with the paper's class-conditioned depth term"),
    "fitseen": ({"init": "fit", "fit_hidden_sides": False},
                "init fit with the boxes as seen (hidden sides not completed)"),
    "fitunclamped": ({"init": "fit", "fit_size_ranges": False},
                     "init fit without the size-range clamp of the fitted boxes"),
    "fitunplaced": ({"init": "fit", "fit_place_unseen": False},
                    "init fit with the unseen objects where the prior put them"),
    "nophysics": ({"relation_weight": 0.0, "penetration_weight": 0.0, "outside_weight": 0.0},
                  "ours without the relation / penetration / room hinges"),
    "norelation": ({"relation_weight": 0.0}, "ours without the relation hinge"),
    "nopenetration": ({"penetration_weight": 0.0}, "ours without the penetration hinge"),
    "nooutside": ({"outside_weight": 0.0}, "ours without the room hinge"),
    "noschedule": ({"coarse_fraction": 0.0, "keep_attempts": 0},
                   "ours with every attempt at full resolution for every step"),
}
METRICS = (("iou_3d", "3D IoU", True), ("depth_mse", "Depth MSE", False),
           ("semantic_ce", "Semantic CE", False),
           ("semantic_ce_optim", "Semantic CE at the optimization's temperature", False))

PARTS = ("warmup", "decode", "render", "loss", "backward", "optimizer", "bookkeeping")
_WORKER: dict = {}


# ---------------------------------------------------------------------------------- workers
def _init_worker(variant: str, checkpoint: str, threads: int) -> None:
    """Per process: Mitsuba variant, thread counts, the generator (loaded once)."""
    import drjit as dr
    import mitsuba as mi
    import torch

    mi.set_variant(variant)
    dr.set_thread_count(threads)
    torch.set_num_threads(threads)
    from pipeline.generator.sampling import load_generator

    _WORKER["generator"] = load_generator(checkpoint, "cpu", kind="sln")


def _run_job(job: dict) -> dict:
    """Refine one target under one variant; returns a flat row of numbers."""
    from pipeline.refine.settings import RefineSettings
    from pipeline.refine.run import load_inputs, refine_inputs

    settings = RefineSettings(**job["settings"])
    inputs = load_inputs(job.get("path", job["target"]), resolution=settings.resolution)
    t0 = time.perf_counter()
    result, m = refine_inputs(inputs, _WORKER["generator"], settings)
    row = {"scene": job["scene"], "target": job["target"], "variant": job["variant"],
           "objects": inputs.graph.num_objects, "seconds": time.perf_counter() - t0,
           "seconds_per_step": m["seconds_per_step"], "best_attempt": m["best_attempt"],
           "loss_initial": m["loss"]["initial"], "loss_final": m["loss"]["final"]}
    for key in ("iou_3d", "depth_mse", "depth_mse_plain", "semantic_ce", "semantic_ce_optim",
                "pixel_accuracy",
                "scene_graph_accuracy", "scene_graph_accuracy_with_room", "objects_in_collision",
                "sizes_plausible"):
        row[f"{key}_pre"] = m["before"].get(key)
        row[f"{key}_post"] = m["after"].get(key)
    unrepaired = m.get("after_unrepaired_layout")  # repair_relations: before the repair
    if unrepaired is not None:
        for key in ("iou_3d", "scene_graph_accuracy", "objects_in_collision"):
            row[f"{key}_refined"] = unrepaired[key]
    for part, sec in m.get("seconds_by_part", {}).items():
        row[f"seconds_{part}"] = sec
    return row


def write_scenes_csv(path, rows: list[dict]) -> None:
    """One CSV line per scene row. Variants report different columns (only repaired ones have
    ``*_refined``) and rows come in the order the workers finish, so the header is every row's
    keys in order of first appearance, a cell a row lacks left blank."""
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(dict.fromkeys(k for r in rows for k in r)),
                                restval="")
        writer.writeheader()
        writer.writerows(rows)


# --------------------------------------------------------------------------------- summary
def _mean(values):
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return statistics.fmean(vals) if vals else None


def summarize(rows: list[dict], variants: list[str]) -> dict:
    """Per variant: mean Pre / Post / improvement % of each metric, and median timings."""
    out = {}
    for v in variants:
        rs = [r for r in rows if r["variant"] == v]
        if not rs:
            continue
        entry = {"label": VARIANTS[v][1], "scenes": len(rs)}
        for key, _, higher in METRICS:
            pre, post = _mean(r[f"{key}_pre"] for r in rs), _mean(r[f"{key}_post"] for r in rs)
            imp = None
            if pre not in (None, 0) and post is not None:
                imp = 100 * ((post - pre) if higher else (pre - post)) / abs(pre)
            entry[key] = {"pre": pre, "post": post, "improvement_percent": imp}
        entry["scene_graph_accuracy_pre"] = _mean(r["scene_graph_accuracy_pre"] for r in rs)
        entry["scene_graph_accuracy_post"] = _mean(r["scene_graph_accuracy_post"] for r in rs)
        entry["collision_pre"] = _mean(r.get("objects_in_collision_pre") for r in rs)
        entry["collision_post"] = _mean(r.get("objects_in_collision_post") for r in rs)
        entry["sizes_pre"] = _mean(r.get("sizes_plausible_pre") for r in rs)
        entry["sizes_post"] = _mean(r.get("sizes_plausible_post") for r in rs)
        if all("iou_3d_refined" in r for r in rs):  # repaired: the refined layouts too
            entry["refined"] = {k: _mean(r[f"{k}_refined"] for r in rs) for k in
                                ("iou_3d", "scene_graph_accuracy", "objects_in_collision")}
        entry["sg_kept_share"] = _mean(float(r["scene_graph_accuracy_post"] >=
                                             r["scene_graph_accuracy_pre"] - 1e-9) for r in rs)
        entry["collision_kept_share"] = _mean(
            float(r.get("objects_in_collision_post", 0) <= r.get("objects_in_collision_pre", 0)
                  + 1e-9) for r in rs)
        parts = sorted({k for r in rs for k in r if k.startswith("seconds_") and
                        k != "seconds_per_step"})
        entry["mean_seconds_by_part"] = {k[len("seconds_"):]: _mean(r.get(k) for r in rs)
                                         for k in parts}
        entry["median_seconds_per_scene"] = statistics.median(r["seconds"] for r in rs)
        entry["mean_seconds_per_scene"] = statistics.fmean(r["seconds"] for r in rs)
        entry["median_seconds_per_step"] = statistics.median(r["seconds_per_step"] for r in rs)
        out[v] = entry
    return out


def _f(v, nd=4):
    return "n/a" if v is None else f"{v:.{nd}f}"


def results_markdown(summary: dict, meta: dict) -> str:
    head = ("| variant | scenes | 3D IoU pre | post | impr. % | depth MSE pre | post | impr. % "
            "| sem. CE pre | post | impr. % | sem. CE (T=3) pre | post | impr. % "
            "| SG acc. pre | post | SG kept % | Col_obj pre | post | Col kept % "
            "| s/scene (median) | s/scene, machine | s/step (median) |")
    lines = [f"# Refinement benchmark ({meta['scenes']} targets, {meta['steps']} steps x "
             f"{meta['attempts']} attempts, {meta['resolution']}^2, spp {meta['spp']}, "
             f"{meta['workers']} workers x {meta['threads']} threads)", "",
             f"Command: `{meta['command']}`  ", f"Wall time: {meta['wall_seconds']:.1f} s", "",
             head, "|" + "---|" * 23]
    for v, e in summary.items():
        cells = [v, str(e["scenes"])]
        for key, _, _ in METRICS:
            cells += [_f(e[key]["pre"]), _f(e[key]["post"]), _f(e[key]["improvement_percent"], 1)]
        pct = lambda x: _f(None if x is None else 100 * x, 0)  # noqa: E731
        cells += [_f(e["scene_graph_accuracy_pre"], 3), _f(e["scene_graph_accuracy_post"], 3),
                  pct(e["sg_kept_share"]), _f(e["collision_pre"], 3), _f(e["collision_post"], 3),
                  pct(e["collision_kept_share"]), _f(e["median_seconds_per_scene"], 2),
                  _f(e["mean_seconds_per_scene"] / meta["workers"], 2),
                  _f(e["median_seconds_per_step"], 3)]
        lines.append("| " + " | ".join(cells) + " |")
    sized = [(v, e) for v, e in summary.items() if e.get("sizes_post") is not None]
    if sized:
        lines += ["", "Objects whose width, depth and height lie in their class's training range "
                  "(pre -> post): " + "; ".join(f"`{v}` {_f(e['sizes_pre'], 3)} -> "
                                                f"{_f(e['sizes_post'], 3)}" for v, e in sized) + "."]
    repaired = [(v, e["refined"]) for v, e in summary.items() if "refined" in e]
    if repaired:
        lines += ["", "With `repair_relations` the *post* columns are of the repaired layouts; "
                  "the refined layouts before the repair (3D IoU / SG acc. / Col_obj): "
                  + "; ".join(f"`{v}` {_f(r['iou_3d'])} / {_f(r['scene_graph_accuracy'], 3)} / "
                              f"{_f(r['objects_in_collision'], 3)}" for v, r in repaired) + "."]
    lines += ["", f"*s/scene, machine*: the machine's time per scene with its {meta['workers']} "
              "workers busy (mean seconds of one scene's refinement / workers), i.e. its "
              "throughput; *s/scene (median)*: one scene's latency on one worker.", "",
              "Mean seconds per scene by part (warm-up = starts + 3D point warm-up; backward "
              "includes the render gradients):", "",
              "| variant | " + " | ".join(PARTS) + " |", "|" + "---|" * (len(PARTS) + 1)]
    for v, e in summary.items():
        lines.append("| " + " | ".join([v] + [_f(e["mean_seconds_by_part"].get(k), 2)
                                              for k in PARTS]) + " |")
    lines += ["", "Paper (Table 2, 150 scenes, GPU, ~3 min/scene): 3D IoU 0.2353 -> 0.3035 (+28.9%), "
              "depth MSE 0.0525 -> 0.0480 (-8.64%), semantic CE 2.9471 -> 2.8504 (-3.28%).", "",
              "Semantic CE is computed from soft semantics at temperature 0.1 (sharp: about 0.1-0.2 "
              "at the ground truth, from anti-aliased edges); *sem. CE (T=3)* at the temperature "
              "the loss uses, where the ground truth itself scores about 1.2.", ""]
    lines += [f"- `{v}`: {e['label']}" for v, e in summary.items()]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------- scaling
def scaling_sweep(targets: list[Path], generator, *, resolutions=(64, 128, 256), steps: int = 6,
                  spp: int = 4, seed: int = 0) -> list[dict]:
    """Seconds per step (median over steps 2.., one attempt) per resolution and target size."""
    from pipeline.refine.settings import RefineSettings
    from pipeline.refine.run import load_inputs, refine_inputs

    by_count = {}
    for t in targets:  # smallest, median and largest object counts among the targets
        inputs = load_inputs(t, resolution=resolutions[0])
        by_count.setdefault(inputs.graph.num_objects, t)
    counts = sorted(by_count)
    picks = sorted({counts[0], counts[len(counts) // 2], counts[-1]})
    rows = []
    for res in resolutions:
        for n in picks:
            settings = RefineSettings(steps=steps, attempts=1, resolution=res, spp=spp, seed=seed,
                                      pool_scales=(1, 2, 4, 8), progress=False)
            inputs = load_inputs(by_count[n], resolution=res)
            result, _ = refine_inputs(inputs, generator, settings)
            rows.append({"resolution": res, "objects": n,
                         "seconds_per_step": result.seconds_per_step})
    return rows


def scaling_markdown(rows: list[dict]) -> str:
    res = sorted({r["resolution"] for r in rows})
    counts = sorted({r["objects"] for r in rows})
    lines = ["# Seconds per step (forward + backward + update), 1 attempt", "",
             "| objects | " + " | ".join(f"{r}^2" for r in res) + " |", "|---|" + "---|" * len(res)]
    for n in counts:
        cells = [next((f"{x['seconds_per_step']:.3f}" for x in rows
                       if x["objects"] == n and x["resolution"] == r), "n/a") for r in res]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------- core
def run_benchmark(*, targets: str | Path | None = None, n: int | None = None, start: int = 0,
                  workers: int = 1,
                  threads: int = 1, steps: int = 60, attempts: int = 6, resolution: int = 128,
                  spp: int | None = None, seed: int = 0, out: str | Path = "out/bench_refine",
                  variants=("ours", "aov", "paperloss", "paper"), checkpoint=None, scaling: bool = False,
                  variant: str = "llvm_ad_rgb", progress: bool = True,
                  backend: str = "local", address: str | None = None,
                  split: str = "test", overrides: dict | None = None,
                  command: str = "") -> dict:
    """Run the benchmark; returns the summary (also written to ``out``).

    ``backend="ray"`` runs the jobs on Ray actors (``bench.refine_ray``): a local instance, or
    the cluster at ``address``; the rows are the same as the local backend's.
    """
    from tqdm.auto import tqdm

    from pipeline.errors import InputError
    from pipeline.refine.settings import RefineSettings
    from pipeline.generator.checkpoint import DEFAULT_CHECKPOINT
    from pipeline.generator.sampling import load_generator
    from pipeline.refine.run import load_inputs

    t_start = time.perf_counter()
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise InputError(f"--variants: unknown {unknown}; use some of {list(VARIANTS)}")
    if (targets is None) == (n is None):
        raise InputError("pass exactly one of --targets DIR and --n N")
    if workers < 1 or threads < 1:
        raise InputError(f"--workers and --threads must be >= 1, got {workers}, {threads}")
    if backend not in ("local", "ray"):
        raise InputError(f"--backend: unknown {backend!r}; use local or ray")
    if address and backend != "ray":
        raise InputError("--address is for --backend ray; add --backend ray or drop --address")
    if backend == "ray":
        from bench.refine_ray import require_ray

        require_ray()  # fail before any target is rendered
    out = Path(out)
    checkpoint = str(checkpoint or DEFAULT_CHECKPOINT)
    load_generator(checkpoint, "cpu", kind="sln")  # fail early, in this process, on a bad checkpoint
    # Every row starts from the prior sample (the paper's start) unless it says otherwise
    # (``fit``, ``paper``); run_refine.py's default start is the fit.
    # (checked before any target is rendered: a bad --set leaves nothing behind)
    base = RefineSettings(steps=steps, attempts=attempts, resolution=resolution, seed=seed,
                          progress=False, **({} if spp is None else {"spp": spp}),
                          **{"init": "prior", **(overrides or {})})
    if n is not None:
        from pipeline.render.targets import write_held_out_targets

        if n < 1:
            raise InputError(f"--n must be >= 1, got {n}")
        paths = write_held_out_targets(out / "targets", n, resolution=resolution, seed=seed,
                                       start=start, split=split)
    else:
        paths = sorted(Path(targets).glob("*.exr"))
        if not Path(targets).is_dir() or not paths:
            raise InputError(f"--targets {str(targets)!r} holds no .exr files; pass a folder of "
                             "target EXRs")
    for p in paths:  # validate every target before spending time
        load_inputs(p, resolution=resolution)
    jobs = []
    for v in variants:
        for i, p in enumerate(paths):
            s = dataclasses.replace(base, seed=seed + i, **VARIANTS[v][0])
            jobs.append({"scene": i, "target": str(p), "path": str(Path(p).resolve()),
                         "variant": v,
                         "settings": {k: (list(x) if isinstance(x, tuple) else x)
                                      for k, x in dataclasses.asdict(s).items()}})
    rows = []
    bar = tqdm(total=len(jobs), desc="scenes", unit="scene", disable=not progress)
    if backend == "ray":
        from bench.refine_ray import run_jobs

        def on_row(row):
            rows.append(row)
            bar.update(1)

        run_jobs(jobs, workers=workers, threads=threads, variant=variant,
                 checkpoint=str(Path(checkpoint).resolve()), address=address, on_row=on_row)
    elif workers == 1:  # in this process; its thread counts are restored afterwards
        import drjit as dr
        import torch

        saved = (dr.thread_count(), torch.get_num_threads())
        try:
            _init_worker(variant, checkpoint, threads)
            for job in jobs:
                rows.append(_run_job(job))
                bar.update(1)
        finally:
            dr.set_thread_count(saved[0])
            torch.set_num_threads(saved[1])
    else:
        ctx = mp.get_context("spawn")  # a forked LLVM JIT is not safe
        with ctx.Pool(workers, initializer=_init_worker,
                      initargs=(variant, checkpoint, threads)) as pool:
            for row in pool.imap_unordered(_run_job, jobs):
                rows.append(row)
                bar.update(1)
    bar.close()
    rows.sort(key=lambda r: (list(variants).index(r["variant"]), r["scene"]))
    summary = summarize(rows, list(variants))
    meta = {"scenes": len(paths), "steps": steps, "attempts": attempts, "resolution": resolution,
            "spp": base.spp, "workers": workers, "threads": threads, "seed": seed,
            "backend": backend,
            "checkpoint": checkpoint, "variant": variant,
            "command": command or "python -m bench.refine",
            "wall_seconds": time.perf_counter() - t_start}
    out.mkdir(parents=True, exist_ok=True)
    scaling_rows = None
    if scaling:  # in this process, with the workers' thread count
        import drjit as dr
        import torch

        saved = (dr.thread_count(), torch.get_num_threads())
        try:
            _init_worker(variant, checkpoint, threads)
            scaling_rows = scaling_sweep(paths, _WORKER["generator"], seed=seed)
        finally:
            dr.set_thread_count(saved[0])
            torch.set_num_threads(saved[1])
        (out / "scaling.md").write_text(scaling_markdown(scaling_rows))
        meta["wall_seconds"] = time.perf_counter() - t_start
    (out / "results.md").write_text(results_markdown(summary, meta))
    (out / "results.json").write_text(json.dumps(
        {"meta": meta, "summary": summary, "scenes": rows, "scaling": scaling_rows}, indent=1))
    write_scenes_csv(out / "scenes.csv", rows)
    return {"meta": meta, "summary": summary, "rows": rows, "scaling": scaling_rows}


def _overrides(text: str) -> dict:
    """``"a=1,b=0.5,c=true"`` -> RefineSettings field values (InputError on an unknown field)."""
    from pipeline.errors import InputError
    from pipeline.refine.settings import RefineSettings

    fields = {f.name: f for f in dataclasses.fields(RefineSettings)}
    out = {}
    for item in (x for x in text.split(",") if x.strip()):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in fields:
            raise InputError(f"--set: {item!r} is not KEY=VALUE of a RefineSettings field "
                             f"({', '.join(sorted(fields))})")
        default = getattr(RefineSettings(), key)
        try:
            if default is None:  # an optional field: "none", a boolean or an integer
                v = value.strip().lower()
                out[key] = None if v == "none" else (v == "true") if v in ("true", "false") \
                    else int(value)
            elif isinstance(default, bool):
                if value.strip().lower() not in ("true", "false", "1", "0"):
                    raise ValueError(value)
                out[key] = value.strip().lower() in ("true", "1")
            elif isinstance(default, int):
                out[key] = int(value)
            elif isinstance(default, float):
                out[key] = float(value)
            else:
                out[key] = value.strip()
        except ValueError:
            kind = "none, true, false or an integer" if default is None \
                else f"a {type(default).__name__}"
            raise InputError(f"--set: {key}={value!r} is not {kind}") from None
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.refine", description=__doc__.splitlines()[0])
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--targets", help="folder of target EXRs")
    src.add_argument("--n", type=int, help="render N held-out test targets")
    p.add_argument("--start", type=int, default=0, help="first held-out room with --n (0)")
    p.add_argument("--split", choices=("test", "val"), default="test",
                   help="held-out split of --n's rooms: test to judge, val to tune on (test)")
    p.add_argument("--set", default="", metavar="KEY=VALUE,...",
                   help="RefineSettings fields for every row (tuning), e.g. relation_weight=2")
    p.add_argument("--workers", type=int, default=max(1, os.cpu_count() or 1))
    p.add_argument("--threads", type=int, default=1, help="threads per worker (1)")
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--attempts", type=int, default=6)
    p.add_argument("--resolution", type=int, default=128)
    p.add_argument("--spp", type=int, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="out/bench_refine")
    p.add_argument("--variants", default="ours,aov,paperloss,paper",
                   help=f"comma-separated rows, of {','.join(VARIANTS)}")
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--scaling", action="store_true", help="also sweep seconds per step")
    p.add_argument("--variant", default="llvm_ad_rgb", help="Mitsuba variant")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local process pool (default) or Ray actors (pip install -e '.[ray]')")
    p.add_argument("--address", default=None,
                   help="with --backend ray: a running cluster's address (default: start one here)")
    args = p.parse_args(argv)
    from pipeline.errors import InputError

    try:
        import mitsuba as mi

        mi.set_variant(args.variant)
        res = run_benchmark(
            targets=args.targets, n=args.n, start=args.start, workers=args.workers, threads=args.threads,
            steps=args.steps, attempts=args.attempts, resolution=args.resolution, spp=args.spp,
            seed=args.seed, out=args.out, variants=[v for v in args.variants.split(",") if v],
            checkpoint=args.checkpoint, scaling=args.scaling, variant=args.variant,
            backend=args.backend, address=args.address, split=args.split,
            overrides=_overrides(args.set),
            command="python -m bench.refine " + " ".join(sys.argv[1:] if argv is None else argv))
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print((Path(args.out) / "results.md").read_text())
    if res["scaling"]:
        print(scaling_markdown(res["scaling"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
