"""The mutation bench's fork server (bench/mutation.py): each test run sees the file as it is on
disk now (never a stale import or .pyc), reports pass / fail as mutmut expects (0 / 1), and a run
the client abandons is killed so the next one starts at once. mutmut itself is not needed."""
from __future__ import annotations

import subprocess
import sys
import time

import pytest

from bench.mutation import _start_server, _stop_server

if not sys.platform.startswith("linux"):
    pytest.skip("the fork server uses fork and Unix sockets (Linux)", allow_module_level=True)

PLUS = "def add(a, b):\n    return a + b\n"
TIMES = "def add(a, b):\n    return a * b\n"  # same size as PLUS: a .pyc check by size fails


@pytest.fixture
def project(tmp_path):
    (tmp_path / "pipeline").mkdir()
    (tmp_path / "pipeline" / "__init__.py").write_text("")
    (tmp_path / "pipeline" / "mod.py").write_text(PLUS)
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "test_mod.py").write_text(
        "from pipeline.mod import add\n\ndef test_add():\n    assert add(2, 3) == 5\n")
    server, sock, command = _start_server(
        tmp_path, "pipeline/mod.py", ["-q", "-p", "no:cacheprovider", "tests/test_mod.py"],
        preload=("pytest", "hypothesis"))
    yield tmp_path, command
    _stop_server(server, sock)


def _status(command, timeout=60):
    return subprocess.run(command.split(), timeout=timeout).returncode


def test_each_run_imports_the_file_as_it_is_now(project):
    folder, command = project
    mod = folder / "pipeline" / "mod.py"
    assert _status(command) == 0
    for _ in range(3):  # mutant and original alternate within the same second, same size
        mod.write_text(TIMES)
        assert _status(command) == 1
        mod.write_text(PLUS)
        assert _status(command) == 0
    mod.write_text("def add(a, b)\n    return a + b\n")  # a syntax error fails the run
    assert _status(command) == 1


def test_an_abandoned_run_is_killed_and_the_next_starts(project):
    folder, command = project
    mod = folder / "pipeline" / "mod.py"
    mod.write_text("import time\ntime.sleep(120)\n" + PLUS)  # a mutant that hangs
    with pytest.raises(subprocess.TimeoutExpired):
        _status(command, timeout=2)
    mod.write_text(PLUS)
    t0 = time.perf_counter()
    assert _status(command, timeout=30) == 0
    assert time.perf_counter() - t0 < 20  # not behind the 120 s sleep
