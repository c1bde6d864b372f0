"""On CI (``CI=true``) a missing renderer, LLVM, library or shipped file fails the suite; on a
developer's machine it is a skip (tests/conftest.py)."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import missing, require_file, require_module

TESTS = Path(__file__).resolve().parent


def test_missing_is_a_skip_here_and_a_failure_on_ci(monkeypatch, tmp_path):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception):
        missing("the shipped checkpoint is not there")
    with pytest.raises(pytest.skip.Exception):
        require_module("no_such_module_sln")
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true"):
        missing("the shipped checkpoint is not there")
    with pytest.raises(pytest.fail.Exception, match="no_such_module_sln"):
        require_module("no_such_module_sln")
    with pytest.raises(pytest.fail.Exception, match="nope.pt"):
        require_file(tmp_path / "nope.pt", "the shipped checkpoint")
    assert require_file(Path(__file__), "this file") == Path(__file__)


def _run_inner(tmp_path, ci: bool) -> str:
    """A tiny suite with our conftest (whose shipped files are not beside it): a module's own
    skip of a required thing, an optional skip, the shipped-checkpoint fixture."""
    (tmp_path / "conftest.py").write_text((TESTS / "conftest.py").read_text())
    (tmp_path / "test_inner.py").write_text(
        "import pytest\n"
        "def test_required():\n"
        "    pytest.skip('the shipped checkpoint scenes/checkpoints/sln.pt is not there')\n"
        "def test_optional():\n"
        "    pytest.skip('Mitsuba variant cuda_ad_rgb is not available')\n"
        "def test_fixture(shipped_checkpoint, mitsuba_variant):\n"
        "    pass\n")
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    if ci:
        env["CI"] = "true"
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           "test_inner.py"], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=120)
    return proc.stdout


def test_a_modules_own_skip_of_a_required_thing_fails_on_ci(tmp_path):
    here = _run_inner(tmp_path, ci=False)
    assert re.search(r"\b3 skipped\b", here) and "failed" not in here, here
    ci = _run_inner(tmp_path, ci=True)
    assert re.search(r"\b1 failed\b", ci) and re.search(r"\b1 skipped\b", ci), ci
    assert re.search(r"\b1 error\b", ci), ci
    assert "skipped on CI (CI=true)" in ci, ci


def test_no_test_skips_the_renderer_or_shipped_files_on_its_own():
    """Such skips go through conftest (missing / require_module / the shipped_* fixtures)."""
    offenders = []
    for path in sorted(TESTS.glob("test_*.py")):
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if re.search(r"importorskip\(\s*[\"'](mitsuba|drjit|OpenEXR|torch)", line):
                offenders.append(f"{path.name}:{n}: {line.strip()}")
    assert not offenders, offenders
