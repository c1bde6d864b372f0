"""No NaN or inf in what a refinement reports, over many seeded runs on varied targets.

    python -m bench.nan_check --runs 100 [--seed 0] [--out DIR] [--steps 3] [--attempts 2]

Renders held-out rooms as 32 px targets (:func:`pipeline.render.targets.write_held_out_targets`:
test and val rooms, each with its own graph seed), plus a one-object room (the largest object of
a test room) and the most crowded of the first 300 test rooms, then runs ``--runs`` refinements
through :func:`pipeline.refine.run.refine_target` (the targets in turn; run ``i`` with seed
``--seed + i`` at 16, 24 or 32 px, spp 1 or 2, ``--steps`` x ``--attempts``). Each run's
``metrics.json`` is read back and walked: every number must be finite (``NaN`` / ``Infinity``
literals are caught while parsing), and ``null`` is allowed only where docs/benchmarks.md
("Robustness") documents it: ``iou_3d`` of a target without a ground-truth layout,
``scene_graph_accuracy`` of a graph without relations, an improvement whose before value is 0
or null, the final loss of an attempt dropped early, and the optional fields of ``settings``
(RefineSettings' own defaults). The initial and refined layouts must load (finite, inside the
room). Prints a table per target and writes ``DIR/nan_check.md`` and ``DIR/nan_check.json``;
exit status 1 if any run failed the check.
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import tempfile
import time
from pathlib import Path

RESOLUTIONS = (16, 24, 32)


# ============================================================================ the JSON walk
def _parse_strict(text: str):
    """JSON with NaN / Infinity literals recorded instead of accepted."""
    bad: list[str] = []

    def constant(name):
        bad.append(name)
        return float("nan")

    return json.loads(text, parse_constant=constant), bad


def _none_allowed(path: tuple, doc: dict, has_ground_truth: bool) -> bool:
    """Is ``null`` at ``path`` of metrics.json documented (docs/benchmarks.md, "Robustness")?"""
    if path and path[0] == "settings":  # RefineSettings' own None defaults (silhouette_spp)
        return True
    if len(path) == 2 and path[0] in ("before", "after", "after_unrepaired_layout") \
            and path[1] == "iou_3d":
        return not has_ground_truth or doc.get("graph") != "from the target"
    if len(path) == 2 and path[0] in ("before", "after", "after_unrepaired_layout") \
            and path[1] == "scene_graph_accuracy":  # 0 of 0 relations (room edges aside)
        return doc.get("num_relations") == 0
    if len(path) == 2 and path[0] == "improvement_percent":
        before = doc.get("before", {}).get(path[1])
        after = doc.get("after", {}).get(path[1])
        return before is None or after is None or before == 0
    if len(path) == 3 and path[:2] == ("loss", "per_attempt_final"):
        return path[2] != doc.get("best_attempt")
    return False


def problems(doc, has_ground_truth: bool = True) -> list[str]:
    """Every non-finite number and undocumented null in a metrics.json document."""
    found = []
    stack = [((), doc)]
    while stack:
        path, value = stack.pop()
        where = "/".join(str(p) for p in path) or "(document)"
        if isinstance(value, dict):
            stack.extend((path + (k,), v) for k, v in value.items())
        elif isinstance(value, list):
            stack.extend((path + (i,), v) for i, v in enumerate(value))
        elif value is None:
            if not _none_allowed(path, doc, has_ground_truth):
                found.append(f"{where} is null")
        elif isinstance(value, float) and not math.isfinite(value):
            found.append(f"{where} = {value}")
    return sorted(found)


def check_metrics_file(path: Path, has_ground_truth: bool = True) -> list[str]:
    doc, literals = _parse_strict(path.read_text())
    return [f"{path.name} holds a {name} literal" for name in literals] + \
        problems(doc, has_ground_truth)


# ============================================================================== the targets
def make_targets(folder: Path, seed: int, *, n_test: int = 6, n_val: int = 2,
                 resolution: int = 32, spp: int = 16) -> list[dict]:
    """The targets: held-out test and val rooms, a one-object room, the most crowded test room
    among the first 300. Returns ``[{"path", "name", "objects"}]``."""
    from pipeline.data.layout import Layout
    from pipeline.render.exr import read_target, write_target
    from pipeline.render.targets import held_out_layouts, make_target, write_held_out_targets

    folder.mkdir(parents=True, exist_ok=True)
    paths = write_held_out_targets(folder / "test", n_test, resolution=resolution, spp=spp,
                                   seed=seed)
    paths += write_held_out_targets(folder / "val", n_val, resolution=resolution, spp=spp,
                                    seed=seed + 1000, split="val")
    rooms = held_out_layouts(300)
    crowded = max(range(len(rooms)), key=lambda i: (rooms[i].num_objects, -i))
    base = rooms[0]
    big = max(range(base.num_objects), key=lambda i: float(
        (base.boxes[i, 3] - base.boxes[i, 0]) * (base.boxes[i, 4] - base.boxes[i, 1])))
    one = Layout(base.room_size, (base.objects[big],))
    for name, layout, s in (("one_object", one, seed + 1), (f"crowded_{crowded:04d}",
                                                              rooms[crowded], seed + crowded)):
        path = folder / f"{name}.exr"
        write_target(path, make_target(layout, resolution=resolution, spp=spp, seed=s))
        paths.append(path)
    out = []
    for p in paths:
        t = read_target(p)
        name = p.stem if p.parent == folder else f"{p.parent.name}_{p.stem}"
        out.append({"path": p, "name": name, "objects": t.graph.num_objects,
                    "ground_truth": t.layout is not None})
    return out


# ================================================================================ the runs
def run_nan_check(runs: int = 100, *, seed: int = 0, out: str | Path | None = None,
                  steps: int = 3, attempts: int = 2, variant: str = "llvm_ad_rgb",
                  n_test: int = 6, n_val: int = 2, progress: bool = True) -> dict:
    """Make the targets and run the refinements (the Mitsuba variant is set here). Returns
    ``{"meta", "targets", "runs"}``; writes ``out/nan_check.md`` and ``.json`` if ``out``."""
    import drjit as dr
    import mitsuba as mi
    import torch

    from pipeline.data.layout import load_layout
    from pipeline.errors import InputError
    from pipeline.refine.run import refine_target

    mi.set_variant(variant)
    dr.set_thread_count(1)
    torch.set_num_threads(1)
    work = Path(tempfile.mkdtemp(prefix="sln-nan-check-"))
    t0 = time.perf_counter()
    try:
        targets = make_targets(work / "targets", seed, n_test=n_test, n_val=n_val)
        results = []
        for i in range(runs):
            t = targets[i % len(targets)]
            res, spp = RESOLUTIONS[i % len(RESOLUTIONS)], 1 + (i // len(targets)) % 2
            run_out = work / "runs" / f"{i:04d}"
            row = {"run": i, "target": t["name"], "objects": t["objects"], "seed": seed + i,
                   "resolution": res, "spp": spp, "problems": []}
            t1 = time.perf_counter()
            try:
                run = refine_target(target_path=t["path"], steps=steps, attempts=attempts,
                                    resolution=res, spp=spp, seed=seed + i, variant=variant,
                                    out=run_out, progress=False)
            except InputError as exc:
                row["problems"].append(f"refused: {exc}")
            else:
                row["problems"] += check_metrics_file(run_out / "metrics.json",
                                                      t["ground_truth"])
                for name in ("initial_layout.json", "refined_layout.json"):
                    try:
                        load_layout(run_out / name)
                    except InputError as exc:
                        row["problems"].append(f"{name}: {exc}")
                m = run.metrics
                row.update(loss_initial=m["loss"]["initial"], loss_final=m["loss"]["final"],
                           iou_before=m["before"]["iou_3d"], iou_after=m["after"]["iou_3d"],
                           nulls=["/".join(map(str, p)) for p in _nulls(m)
                                  if p[0] != "settings"])
            row["seconds"] = round(time.perf_counter() - t1, 2)
            results.append(row)
            shutil.rmtree(run_out, ignore_errors=True)
            if progress and (row["problems"] or (i + 1) % 10 == 0):
                print(f"[{i + 1}/{runs}] {t['name']} seed {seed + i} {res} px: "
                      f"{'; '.join(row['problems'][:3]) or 'ok'} "
                      f"({time.perf_counter() - t0:.0f} s)", flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    meta = {"runs": runs, "seed": seed, "steps": steps, "attempts": attempts,
            "resolutions": list(RESOLUTIONS), "variant": variant,
            "seconds": round(time.perf_counter() - t0, 1),
            "failed": sum(bool(r["problems"]) for r in results)}
    report = {"meta": meta, "targets": [{k: (str(v) if k == "path" else v) for k, v in t.items()}
                                        for t in targets], "runs": results}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "nan_check.json").write_text(json.dumps(report, indent=1) + "\n")
        (out / "nan_check.md").write_text(markdown(report))
    if progress:
        print(markdown(report))
    return report


def _nulls(doc, path=()):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _nulls(v, path + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _nulls(v, path + (i,))
    elif doc is None:
        yield path


def markdown(report: dict) -> str:
    meta, rows = report["meta"], report["runs"]
    lines = [f"# NaN check: {meta['runs']} refinements, seed {meta['seed']}", "",
             f"{meta['steps']} steps x {meta['attempts']} attempts at "
             f"{'/'.join(map(str, meta['resolutions']))} px, spp 1-2, {meta['variant']}; "
             f"{meta['seconds']:.0f} s in all. **{meta['failed']} run(s) with a non-finite "
             "number or an undocumented null.**", "",
             "| target | objects | runs | failed | documented nulls | loss initial -> final "
             "(mean) | IoU before -> after (mean) | s / run |",
             "|---|---:|---:|---:|---:|---|---|---:|"]

    def mean(values):
        values = [v for v in values if isinstance(v, (int, float))]
        return sum(values) / len(values) if values else float("nan")

    for t in report["targets"]:
        rs = [r for r in rows if r["target"] == t["name"]]
        if not rs:
            continue
        lines.append(
            f"| {t['name']} | {t['objects']} | {len(rs)} | {sum(bool(r['problems']) for r in rs)}"
            f" | {sum(len(r.get('nulls', ())) for r in rs)} | "
            f"{mean(r.get('loss_initial') for r in rs):.3f} -> "
            f"{mean(r.get('loss_final') for r in rs):.3f} | "
            f"{mean(r.get('iou_before') for r in rs):.3f} -> "
            f"{mean(r.get('iou_after') for r in rs):.3f} | "
            f"{mean(r['seconds'] for r in rs):.1f} |")
    nulls = sorted({p for r in rows for p in r.get("nulls", ())})
    if nulls:
        lines += ["", f"Documented nulls seen: {', '.join(f'`{p}`' for p in nulls)}."]
    bad = [r for r in rows if r["problems"]]
    if bad:
        lines += ["", "## Failed runs", ""]
        lines += [f"- run {r['run']} ({r['target']}, seed {r['seed']}, {r['resolution']} px): "
                  + "; ".join(r["problems"][:5]) for r in bad]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.nan_check",
                                description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=100, help="refinements (100)")
    p.add_argument("--seed", type=int, default=0, help="first seed (0)")
    p.add_argument("--steps", type=int, default=3, help="steps per attempt (3)")
    p.add_argument("--attempts", type=int, default=2, help="attempts (2)")
    p.add_argument("--variant", default="llvm_ad_rgb", help="Mitsuba variant (llvm_ad_rgb)")
    p.add_argument("--out", default=None, help="folder for nan_check.md and nan_check.json")
    args = p.parse_args(argv)
    report = run_nan_check(args.runs, seed=args.seed, out=args.out, steps=args.steps,
                           attempts=args.attempts, variant=args.variant)
    return 1 if report["meta"]["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
