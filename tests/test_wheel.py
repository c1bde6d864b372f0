"""A built wheel carries the shipped data: ``sln sample`` and ``sln render`` work from outside
the repository with nothing but the installed files (issue 12)."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

from conftest import require_module

ROOT = Path(__file__).resolve().parents[1]


def _run(args, cwd, env):
    proc = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


def test_wheel_installs_and_runs_outside_the_repository(tmp_path):
    require_module("mitsuba")
    dist, site, work = tmp_path / "dist", tmp_path / "site", tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SLN_DATA_DIR")}
    # build from a clean copy: no stale build/ folder, and the checkout stays untouched
    src = tmp_path / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("pipeline", "bench", "scenes"):
        shutil.copytree(ROOT / name, src / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
          "-w", str(dist), str(src)], tmp_path, env)
    wheel, = dist.glob("sln_mitsuba-*.whl")
    _run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site),
          str(wheel)], tmp_path, env)
    env["PYTHONPATH"] = str(site)

    where = _run([sys.executable, "-c", "import pipeline; from pipeline.resources import "
                  "scenes_dir; print(pipeline.__file__); print(scenes_dir())"], work, env)
    package_file, scenes = where.split()
    assert Path(package_file).resolve().is_relative_to(site.resolve())
    assert Path(scenes).resolve().is_relative_to(site.resolve())
    shipped = Path(scenes)
    for name in ("checkpoints/sln.pt", "checkpoints/gcn.pt", "meshes/index.json",
                 "targets/default.exr", "graphs/bedroom.json", "layouts/bedroom_13.json"):
        assert (shipped / name).is_file(), name
    assert (site / "pipeline" / "py.typed").is_file()
    packages = {p.parent.relative_to(ROOT) for p in (ROOT / "pipeline").rglob("__init__.py")}
    missing = sorted(str(p) for p in packages if not (site / p / "__init__.py").is_file())
    assert not missing, f"packages missing from [tool.setuptools] packages: {missing}"

    _run([sys.executable, "-m", "pipeline", "sample", str(shipped / "graphs" / "bedroom.json"),
          "-n", "1", "--seed", "0", "--out", str(work / "sampled")], work, env)
    assert (work / "sampled" / "layout_000.json").is_file()
    _run([sys.executable, "-m", "pipeline", "render", str(shipped / "layouts" / "bedroom_13.json"),
          "--output", str(work / "target.exr"), "--resolution", "32", "--spp", "4"], work, env)
    assert (work / "target.exr").is_file()
