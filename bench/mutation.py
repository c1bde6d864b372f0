"""Mutation testing of the core modules: how many small deliberate bugs the tests catch.

    pip install "mutmut<3"
    python -m bench.mutation [--modules relations metrics ...] [--out bench/results/mutation.md]

For each module, a copy of the working tree (mutmut edits files in place, so never the checkout
itself) runs ``mutmut run`` with that module's test selection (the tests that cover it, kept to
a few seconds, since every mutant re-runs them), and the kill rate is read from mutmut's cache.
Killed: a test failed or timed out on the mutant; survived: every test passed. Slow (about 4 s
per mutant on 2 cores) and opt-in: not part of CI. Prints a markdown table.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MAX_SHOWN = 60  # survivors' diffs written to --out per module

# module -> (path to mutate, the tests that cover it: the runner's selection)
MODULES = {
    "relations": ("pipeline/data/relations.py", ["tests/test_relations.py"]),
    "layout": ("pipeline/data/layout.py", ["tests/test_layout.py"]),
    "exr": ("pipeline/render/exr.py", ["tests/test_exr.py", "tests/test_pins.py"]),
    "repair": ("pipeline/post/repair.py", ["tests/test_repair.py", "tests/test_pins.py"]),
    "metrics": ("pipeline/eval/metrics.py", ["tests/test_metrics.py", "tests/test_pins.py"]),
    "evaluate": ("pipeline/apps/evaluate.py", ["tests/test_evaluate.py", "tests/test_pins.py"]),
    "refine_losses": ("pipeline/refine/losses.py", ["tests/test_pins.py", "tests/test_refine.py"]),
}
# -k selections keep each mutant's test run to a few seconds: the pins that cover the module,
# and for the refinement loss no slow refinement runs (see docs/benchmarks.md).
SELECT = {
    "exr": ["-k", "not pins or exr_channel"],
    "repair": ["-k", "not pins or repair_layout"],
    "metrics": ["-k", "not pins or collision"],
    "evaluate": ["-k", "not pins or evaluation_collision or improvement_percent"],
    "refine_losses": ["-k", "class_conditioned or depth_loss or multiscale or semantic_ce "
                      "or size_l1 or circular or refinement_loss or semantic_term or "
                      "size_term or depth_term or a_step_on or batched_loss or "
                      "image_metrics_of"],
}


def copy_tree(dest: Path) -> None:
    """The checkout's tracked and untracked (not ignored) files into ``dest``."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=REPO,
                           check=True, capture_output=True).stdout.decode().split("\0")
    for name in filter(None, files):
        src = REPO / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def run_module(name: str, timeout_s: float, work_root: Path | None = None) -> dict:
    """Mutate one module in a copy of the tree and count what its tests kill.

    ``work_root``: keep the copy in ``work_root/name`` (made on first use): mutmut's cache there
    lets a later call resume a stopped run. Past ``timeout_s`` mutmut is stopped and the result
    counts the mutants tested so far (``partial``)."""
    path, tests = MODULES[name]
    pytest = " ".join([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
                       *tests, *(f'"{a}"' if " " in a else a for a in SELECT.get(name, []))])
    # mutmut 2 counts only exit status 1 as a failing test run; a mutant that breaks the
    # module's import makes pytest exit 2 (collection error) and would count as survived.
    runner = f"bash -c '{pytest} || exit 1'"
    with tempfile.TemporaryDirectory(prefix=f"mutation-{name}-") as tmp:
        work = Path(tmp) if work_root is None else Path(work_root) / name
        if not (work / "pipeline").is_dir():
            work.mkdir(parents=True, exist_ok=True)
            copy_tree(work)
        # The copy shares the checkout's dataset cache (tests that need a split do not
        # regenerate it per mutant).
        env = {**os.environ, "SLN_DATA_DIR": os.environ.get("SLN_DATA_DIR", str(REPO / "data"))}
        t0 = time.perf_counter()
        partial = False
        try:
            subprocess.run([sys.executable, "-m", "mutmut", "run", "--paths-to-mutate", path,
                            "--runner", runner, "--no-progress"], cwd=work, env=env,
                           capture_output=True, text=True, timeout=timeout_s)
        except subprocess.TimeoutExpired:
            partial = True
        wall = time.perf_counter() - t0
        cache = work / ".mutmut-cache"
        if not cache.exists():
            raise SystemExit(f"mutation: mutmut made no cache for {name}; run it by hand in "
                             f"{work} to see why")
        with sqlite3.connect(cache) as db:
            counts = dict(db.execute("select status, count(*) from Mutant group by status"))
            alive = [i for (i,) in db.execute("select id from Mutant where status = "
                                              "'bad_survived' order by id")]
        survivors = "\n".join(subprocess.run([sys.executable, "-m", "mutmut", "show", str(i)],
                                             cwd=work, env=env, capture_output=True,
                                             text=True).stdout
                              for i in alive[:MAX_SHOWN])
    killed = counts.get("ok_killed", 0) + counts.get("bad_timeout", 0)
    total = killed + counts.get("bad_survived", 0) + counts.get("ok_suspicious", 0)
    return {"module": name, "path": path, "tests": " ".join(tests), "killed": killed,
            "total": total, "counts": counts, "wall_s": wall, "survivors": survivors,
            "partial": partial or counts.get("untested", 0) > 0}


def _table(rows: list[dict]) -> str:
    lines = ["| module | tests run per mutant | killed / mutants | kill rate | minutes |",
             "|---|---|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| `{r['path']}`{' (partial)' if r['partial'] else ''} | {r['tests']} | "
                     f"{r['killed']} / {r['total']} | "
                     f"{100 * r['killed'] / max(1, r['total']):.0f} % | {r['wall_s'] / 60:.1f} |")
    k, t = sum(r["killed"] for r in rows), sum(r["total"] for r in rows)
    lines.append(f"| all | | {k} / {t} | {100 * k / max(1, t):.0f} % | "
                 f"{sum(r['wall_s'] for r in rows) / 60:.1f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--modules", nargs="+", choices=sorted(MODULES), default=list(MODULES))
    ap.add_argument("--timeout-minutes", type=float, default=60.0, help="per module")
    ap.add_argument("--out", default=None, help="also write the table (and survivors) here")
    ap.add_argument("--work-dir", default=None,
                    help="keep each module's mutated copy here (a rerun resumes from its cache)")
    args = ap.parse_args(argv)
    try:
        import mutmut  # noqa: F401
    except ImportError:
        raise SystemExit('mutation: mutmut is not installed; run `pip install "mutmut<3"`')
    rows = []
    for name in args.modules:
        r = run_module(name, 60 * args.timeout_minutes, args.work_dir)
        rows.append(r)
        print(f"{name}: {r['killed']} of {r['total']} killed "
              f"({100 * r['killed'] / max(1, r['total']):.0f} %), {r['wall_s'] / 60:.1f} min, "
              f"{r['counts']}", flush=True)
        table = _table(rows)
        if args.out:  # after every module, so that a stopped run keeps what it measured
            body = [table, ""] + [f"## Survivors of {x['module']}\n\n```\n{x['survivors']}\n```\n"
                                  for x in rows]
            Path(args.out).write_text("\n".join(body))
    print(_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
