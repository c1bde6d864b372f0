"""The Ray backend of ``python -m bench.refine --backend ray``.

An actor pool of ``--workers`` actors, each initialised like a local pool worker
(``bench.refine._init_worker``: Mitsuba variant, thread counts, the generator loaded once),
runs the same ``bench.refine._run_job`` on one scene at a time; rows come back as they finish.
Without ``--address`` a Ray instance is started on this machine (``workers * threads`` CPUs, no
dashboard, workers' output not forwarded) and shut down afterwards; with ``--address`` it joins an
existing cluster and ships this repository's code as the job's ``working_dir`` (not ``.venv``,
``data``, ``runs``, ``out`` or ``.git``). Targets and the checkpoint are passed as absolute paths:
on a cluster of several machines they must be at the same path on every node.

Ray is an optional extra (``pip install -e '.[ray]'``); it is imported only here.
"""
from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Callable, Iterable

REPO_ROOT = Path(__file__).resolve().parent.parent
# anchored at the repository root (.gitignore syntax): a bare "data" would also drop pipeline/data
EXCLUDES = ["/.venv", "/data", "/runs", "/out", "/.git"]
NEEDS_RAY = "--backend ray needs Ray: pip install -e '.[ray]'"


def require_ray():
    """Return the ``ray`` module, or raise InputError with the line that installs it."""
    from pipeline.errors import InputError

    try:
        import ray
    except ImportError:
        raise InputError(NEEDS_RAY) from None
    return ray


class _Worker:
    """One actor: a local pool worker's state, kept for the scenes it is given."""

    def __init__(self, variant: str, checkpoint: str, threads: int) -> None:
        from bench.refine import _init_worker

        _init_worker(variant, checkpoint, threads)

    def run(self, job: dict) -> dict:
        from bench.refine import _run_job

        return _run_job(job)


def run_jobs(jobs: Iterable[dict], *, workers: int, threads: int, variant: str, checkpoint: str,
             address: str | None, on_row: Callable[[dict], None]) -> None:
    """Run every job on Ray; ``on_row(row)`` is called as each finishes (in any order)."""
    ray = require_ray()
    from ray.util import ActorPool

    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING,
                     runtime_env={"working_dir": str(REPO_ROOT), "excludes": EXCLUDES})
        else:
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            ray.init(num_cpus=workers * threads, include_dashboard=False, log_to_driver=False,
                     logging_level=logging.WARNING)
        started = True
    actors = []
    try:
        remote = ray.remote(num_cpus=threads)(_Worker)
        actors = [remote.remote(variant, checkpoint, threads) for _ in range(workers)]
        pool = ActorPool(actors)
        for row in pool.map_unordered(lambda actor, job: actor.run.remote(job), list(jobs)):
            on_row(row)
    finally:
        for actor in actors:
            ray.kill(actor)
        if started:
            ray.shutdown()
