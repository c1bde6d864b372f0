"""Mutation testing of the core modules: how many small deliberate bugs the tests catch.

    pip install "mutmut<3"
    python -m bench.mutation [--modules relations metrics ...] [--out bench/results/mutation.md]

For each module, a copy of the working tree (mutmut edits files in place, so never the checkout
itself) runs ``mutmut run`` with that module's test selection (the tests that cover it, kept to
a few seconds, since every mutant re-runs them), and the kill rate is read from mutmut's cache.
Killed: a test failed or timed out on the mutant; survived: every test passed. Slow (2-6 s
per mutant on 2 cores) and opt-in: not part of CI. Prints a markdown table.

Each mutant's test run goes through a small fork server (``--runner fork``, the default): one
process per module imports the heavy libraries (torch, Mitsuba, numpy, pytest) once, and every
test run is a ``fork`` of it that imports the package afresh from the copy and calls
``pytest.main``. That removes 1-3.5 s of interpreter and import start-up per mutant;
``--runner subprocess`` keeps mutmut's plain ``python -m pytest`` runs for comparison.
"""
from __future__ import annotations

import argparse
import compileall
import json
import os
import select
import signal
import socket
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MAX_SHOWN = 1000  # survivors' diffs written to --out per module (all of them, in practice)

# module -> (path to mutate, the tests that cover it: the runner's selection)
MODULES = {
    "relations": ("pipeline/data/relations.py",
                  ["tests/test_relations.py", "tests/test_relations_exact.py",
                   "tests/test_type_contracts.py"]),
    "layout": ("pipeline/data/layout.py",
               ["tests/test_layout.py", "tests/test_layout_messages.py",
                "tests/test_type_contracts.py"]),
    "exr": ("pipeline/render/exr.py",
            ["tests/test_exr.py", "tests/test_exr_contracts.py", "tests/test_pins.py",
             "tests/test_type_contracts.py"]),
    "repair": ("pipeline/post/repair.py",
               ["tests/test_repair.py", "tests/test_repair_exact.py", "tests/test_pins.py",
                "tests/test_type_contracts.py"]),
    "metrics": ("pipeline/eval/metrics.py",
                ["tests/test_metrics.py", "tests/test_metrics_hand_computed.py",
                 "tests/test_pins.py", "tests/test_type_contracts.py"]),
    "evaluate": ("pipeline/apps/evaluate.py",
                 ["tests/test_evaluate.py", "tests/test_evaluate_settings_and_outputs.py",
                  "tests/test_pins.py", "tests/test_type_contracts.py"]),
    "refine_losses": ("pipeline/refine/losses.py",
                      ["tests/test_pins.py", "tests/test_refine.py", "tests/test_refine_losses.py",
                       "tests/test_type_contracts.py"]),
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
                      "image_metrics_of or type_contracts or test_refine_losses"],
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


# ============================================================================= fork server
# mutmut runs the runner command once per mutant, after writing the mutant into the copy. The
# command below is a tiny client: it asks the module's server to run the selection and exits 1
# (mutmut's "killed") on any failing status, 0 when every test passed.
_CLIENT = """import socket, sys
s = socket.socket(socket.AF_UNIX)
s.connect(sys.argv[1])
s.sendall(b"run")
reply = s.recv(16).strip()
sys.exit(0 if reply == b"0" else 1)
"""
PRELOAD = ("numpy", "scipy", "torch", "pytest", "hypothesis", "mitsuba", "drjit", "trimesh",
           "OpenEXR", "shapely", "matplotlib")


def serve(work: Path, mutated: str, sock_path: str, pytest_args: list[str],
          preload: tuple[str, ...] = PRELOAD) -> None:
    """Answer each connection on ``sock_path`` with the exit status of ``pytest_args`` run in a
    fork of this process (so each run imports ``pipeline`` from ``work`` afresh); ``stop``
    ends the server. ``preload``: libraries imported once, before any fork.

    A client that goes away (mutmut killed it on its time limit) has its run killed too."""
    os.chdir(work)
    sys.path.insert(0, str(work))
    for name in preload:
        try:
            __import__(name)
        except ImportError:
            pass
    # Bytecode of the unmutated files is written once here and reused; the mutated file is
    # always compiled from source (its .pyc is removed and none is ever written for it), since
    # a mutant of the same size written within the same second would pass the .pyc check.
    for folder in ("pipeline", "tests"):
        if (work / folder).is_dir():
            compileall.compile_dir(str(work / folder), quiet=2)
    stem = Path(mutated).stem
    for pyc in (work / Path(mutated).parent / "__pycache__").glob(f"{stem}.*.pyc"):
        pyc.unlink()
    sys.dont_write_bytecode = True
    log = work / ".mutation-last-run.log"
    server = socket.socket(socket.AF_UNIX)
    server.bind(sock_path)
    server.listen(1)
    while True:
        conn, _ = server.accept()
        request = conn.recv(16)
        if request != b"run":
            conn.close()
            break
        pid = os.fork()
        if pid == 0:  # the test run
            server.close()
            conn.close()
            fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            try:
                import pytest
                status = int(pytest.main(pytest_args))
            except BaseException:  # noqa: BLE001 -- any crash is a failing run
                status = 3
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(status)
        while True:
            done, wait_status = os.waitpid(pid, os.WNOHANG)
            if done:
                conn.sendall(str(os.waitstatus_to_exitcode(wait_status)).encode())
                break
            readable, _, _ = select.select([conn], [], [], 0.02)
            if readable and conn.recv(1) == b"":  # the client was killed: stop its run
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                break
        conn.close()
    server.close()


def _start_server(work: Path, path: str, args: list[str], preload: tuple[str, ...] = PRELOAD
                  ) -> tuple[subprocess.Popen, str, str]:
    """The fork server of one module's copy, and the runner command mutmut is given."""
    sock = str(work / ".mutation.sock")
    if os.path.exists(sock):
        os.unlink(sock)
    (work / ".mutation_client.py").write_text(_CLIENT)
    proc = subprocess.Popen([sys.executable, "-c",
                             f"import sys, json; sys.path.insert(0, {str(REPO)!r}); "
                             "from bench.mutation import serve; from pathlib import Path; "
                             "serve(Path(sys.argv[1]), sys.argv[2], sys.argv[3], "
                             "json.loads(sys.argv[4]), tuple(json.loads(sys.argv[5])))",
                             str(work), path, sock, json.dumps(args), json.dumps(list(preload))],
                            cwd=work, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(600):  # the imports take a few seconds
        if os.path.exists(sock):
            break
        if proc.poll() is not None:
            raise SystemExit(f"mutation: the fork server for {path} exited ({proc.returncode})")
        time.sleep(0.1)
    return proc, sock, f"{sys.executable} {work / '.mutation_client.py'} {sock}"


def _stop_server(proc: subprocess.Popen, sock: str) -> None:
    try:
        with socket.socket(socket.AF_UNIX) as s:
            s.connect(sock)
            s.sendall(b"stop")
    except OSError:
        pass
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
    if os.path.exists(sock):
        os.unlink(sock)


def _statuses(cache: Path) -> dict:
    """mutmut's status counts, read-only (a failed read: {})."""
    try:
        with sqlite3.connect(f"file:{cache}?mode=ro", uri=True, timeout=1) as db:
            return dict(db.execute("select status, count(*) from Mutant group by status"))
    except sqlite3.Error:
        return {}


def _run_mutmut(argv: list[str], work: Path, env: dict, timeout_s: float,
                stall_s: float = 300.0, max_restarts: int = 3) -> bool:
    """``mutmut run`` in ``work`` until it ends; True if stopped at ``timeout_s`` (partial).

    mutmut 2's worker process can die silently, after which mutmut waits forever: when no
    mutant's status changes for ``stall_s``, mutmut is stopped, the file it was mutating is
    restored from its ``.bak`` and the run resumes from the cache (at most ``max_restarts``
    times). Its output goes to ``work/.mutmut-run.log``."""
    deadline = time.perf_counter() + timeout_s
    for _ in range(max_restarts + 1):
        with open(work / ".mutmut-run.log", "a") as log:
            proc = subprocess.Popen(argv, cwd=work, env=env, stdout=log, stderr=subprocess.STDOUT)
        last, last_change = None, time.perf_counter()
        while proc.poll() is None:
            time.sleep(5)
            now = time.perf_counter()
            counts = _statuses(work / ".mutmut-cache")
            if counts != last:
                last, last_change = counts, now
            if now > deadline or now - last_change > stall_s:
                proc.kill()
                proc.wait()
                for backup in work.rglob("*.py.bak"):
                    os.replace(backup, backup.with_suffix(""))
                if now > deadline:
                    return True
                break
        else:
            return False
    return False


def run_module(name: str, timeout_s: float, work_root: Path | None = None,
               runner: str = "fork", refresh: bool = False) -> dict:
    """Mutate one module in a copy of the tree and count what its tests kill.

    ``work_root``: keep the copy in ``work_root/name`` (made on first use): mutmut's cache there
    lets a later call resume a stopped run. Past ``timeout_s`` mutmut is stopped and the result
    counts the mutants tested so far (``partial``). ``runner``: ``"fork"`` (each test run a fork
    of a process that imported the heavy libraries once) or ``"subprocess"`` (a fresh
    ``python -m pytest`` per mutant). ``refresh``: copy the checkout's files over an existing
    copy first (new tests; mutmut then re-tests the survivors and keeps the kills)."""
    path, tests = MODULES[name]
    pytest_args = ["-q", "-x", "-p", "no:cacheprovider", *tests, *SELECT.get(name, [])]
    with tempfile.TemporaryDirectory(prefix=f"mutation-{name}-") as tmp:
        work = Path(tmp) if work_root is None else Path(work_root) / name
        if refresh or not (work / "pipeline").is_dir():
            work.mkdir(parents=True, exist_ok=True)
            copy_tree(work)
        # The copy shares the checkout's dataset cache (tests that need a split do not
        # regenerate it per mutant).
        env = {**os.environ, "SLN_DATA_DIR": os.environ.get("SLN_DATA_DIR", str(REPO / "data"))}
        server = None
        if runner == "fork":
            os.environ["SLN_DATA_DIR"] = env["SLN_DATA_DIR"]  # the server inherits it
            server, sock, command = _start_server(work, path, pytest_args)
        else:
            pytest = " ".join([sys.executable, "-m", "pytest",
                               *(f'"{a}"' if " " in a else a for a in pytest_args)])
            # mutmut 2 counts only exit status 1 as a failing test run; a mutant that breaks
            # the module's import makes pytest exit 2 (collection error) and would count as
            # survived.
            command = f"bash -c '{pytest} || exit 1'"
        t0 = time.perf_counter()
        try:
            # -b: a killed mutant counts as "suspicious" (not killed) only past 20 s more than
            # twice the unmutated run, so a busy machine does not turn kills into suspicions.
            partial = _run_mutmut([sys.executable, "-m", "mutmut", "run", "--paths-to-mutate",
                                   path, "--runner", command, "--no-progress", "-b", "20"],
                                  work, env, timeout_s)
        finally:
            if server is not None:
                _stop_server(server, sock)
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
            # mutmut keeps a few "untested" rows it never schedules (stale duplicates of
            # decorator lines); they are listed in ``counts``, not counted as partial.
            "partial": partial}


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
    ap.add_argument("--runner", choices=("fork", "subprocess"), default="fork",
                    help="fork: test runs fork a process that imported the libraries once; "
                         "subprocess: a fresh python -m pytest per mutant")
    ap.add_argument("--refresh", action="store_true",
                    help="with --work-dir: copy this checkout over the kept copies first, so "
                         "the survivors are judged by the current tests (kills are kept)")
    ap.add_argument("--work-dir", default=None,
                    help="keep each module's mutated copy here (a rerun resumes from its cache)")
    args = ap.parse_args(argv)
    try:
        import mutmut  # noqa: F401
    except ImportError:
        raise SystemExit('mutation: mutmut is not installed; run `pip install "mutmut<3"`')
    rows = []
    for name in args.modules:
        r = run_module(name, 60 * args.timeout_minutes, args.work_dir, args.runner,
                       args.refresh)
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
