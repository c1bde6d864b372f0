"""Shared fixtures. The Mitsuba variant is chosen here (never in library modules).

What the tests need and a machine may lack -- the renderer (Mitsuba and its LLVM backend),
OpenEXR, torch, the shipped checkpoints -- goes through :func:`missing`: a skip on a developer's
machine, a failure on CI (``CI=true``, as ``.ci/run`` and scripts/setup.sh know it), where a
skipped renderer test would hide that the suite did not test the renderer at all. Genuinely
optional things keep their own skips: Ray (tests/test_bench_refine.py), a CUDA variant, the
``exrheader`` / ``iinfo`` tools, Linux's ``/proc``. As a safety net, on CI a test skipped for
any other reason that names the renderer, a checkpoint or a shipped file (a module's own
``pytest.skip``) is reported as failed too (:func:`pytest_runtest_makereport`).
"""
from __future__ import annotations

import importlib
import os
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
CHECKPOINT_DIR = REPO / "scenes" / "checkpoints"


def in_ci() -> bool:
    return os.environ.get("CI") == "true"


def missing(reason: str):
    """A required renderer, library or shipped file is not there: skip here, fail on CI."""
    if in_ci():
        pytest.fail(f"{reason}; on CI (CI=true) a missing renderer, LLVM, library or shipped "
                    "file is a failure, not a skip: run scripts/setup.sh", pytrace=False)
    pytest.skip(reason, allow_module_level=True)


def require_module(name: str):
    """``import name`` (pytest.importorskip's replacement), through :func:`missing`."""
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        missing(f"cannot import {name} ({exc})")


def require_file(path: str | os.PathLike, what: str) -> Path:
    """``path`` if it is a file, else :func:`missing` naming ``what``."""
    path = Path(path)
    if not path.is_file():
        missing(f"{what} {path} is not there")
    return path


# Skip reasons that mean "a required thing is missing" (failures on CI), and the optional
# things that may be skipped anyway.
REQUIRED_SKIP = re.compile(r"checkpoint|shipped|[Mm]itsuba|LLVM|OpenEXR|drjit|torch")
OPTIONAL_SKIP = re.compile(r"cuda|CUDA|\bray\b|\bRay\b|exrheader|iinfo|/proc")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if not (in_ci() and report.skipped) or hasattr(report, "wasxfail"):
        return
    longrepr = report.longrepr
    reason = longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else str(longrepr)
    if REQUIRED_SKIP.search(reason) and not OPTIONAL_SKIP.search(reason):
        report.outcome = "failed"
        report.longrepr = (f"skipped on CI (CI=true), where a missing renderer, LLVM, library or "
                           f"shipped file is a failure: {reason}")


def _pick_variant() -> str:
    return os.environ.get("SLN_TEST_VARIANT", "llvm_ad_rgb")


@pytest.fixture(scope="session")
def mitsuba_variant():
    """Set (once) and return the Mitsuba variant for rendering tests. Without Mitsuba, the
    variant or its backend (LLVM): skipped here, failed on CI -- except a CUDA variant asked
    for with SLN_TEST_VARIANT on a machine without a GPU, which is optional."""
    mi = require_module("mitsuba")
    variant = _pick_variant()
    unavailable = missing if not variant.startswith("cuda") else pytest.skip
    if variant not in mi.variants():
        unavailable(f"Mitsuba variant {variant} is not available")
    try:
        mi.set_variant(variant)
    except Exception as exc:  # e.g. no LLVM library on this machine
        unavailable(f"cannot set Mitsuba variant {variant}: {exc}")
    return variant


@pytest.fixture(scope="session")
def shipped_checkpoint() -> Path:
    """The shipped 3D-SLN checkpoint scenes/checkpoints/sln.pt (skip here / fail on CI)."""
    return require_file(CHECKPOINT_DIR / "sln.pt", "the shipped checkpoint")


@pytest.fixture(scope="session")
def shipped_checkpoints() -> Path:
    """The folder of both shipped checkpoints, sln.pt and gcn.pt (skip here / fail on CI)."""
    for name in ("sln.pt", "gcn.pt"):
        require_file(CHECKPOINT_DIR / name, "the shipped checkpoint")
    return CHECKPOINT_DIR


@pytest.fixture(scope="session")
def shipped_target() -> Path:
    """The shipped default target scenes/targets/default.exr (skip here / fail on CI)."""
    return require_file(REPO / "scenes" / "targets" / "default.exr", "the shipped target")
