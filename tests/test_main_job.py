"""The README's main job -- ``run_refine.py`` on the shipped default target -- at small
settings, as a user runs it (a subprocess): exit 0, the files the README lists, finite before and
after metrics, and a loss that fell."""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
README = (REPO / "README.md").read_text()
METRICS = ("iou_3d", "depth_mse", "semantic_ce", "scene_graph_accuracy")


def readme_main_command() -> str:
    """The command under "Set up and run the main job" in the README."""
    section = README.split("Set up and run the main job", 1)[1]
    block = re.search(r"```bash\n(.*?)\n```", section, re.S)
    assert block, "README: no bash block under 'Set up and run the main job'"
    return block.group(1).strip()


def readme_outputs() -> list[str]:
    """The files of the sentence "It writes `a`, `b` ... and `z` to `out/refine`"."""
    sentence = re.search(r"It writes (.*?) to `out/refine`", README, re.S)
    assert sentence, "README: no 'It writes ... to `out/refine`' sentence"
    return re.findall(r"`([^`]+)`", sentence.group(1))


def test_readme_names_the_main_job_and_its_outputs():
    # the main job is run_refine.py with no target: the shipped default target
    assert readme_main_command().endswith(".venv/bin/python run_refine.py")
    assert set(readme_outputs()) >= {"refined_layout.json", "initial_layout.json", "initial.exr",
                                     "refined.exr", "sheet.png", "metrics.json"}


def test_readme_main_job_at_small_settings(tmp_path, mitsuba_variant, shipped_checkpoint,
                                           shipped_target):
    out = tmp_path / "refine"
    proc = subprocess.run(
        [sys.executable, str(REPO / "run_refine.py"), "--steps", "3", "--attempts", "1",
         "--resolution", "32", "--spp", "1", "--quiet", "--out", str(out)],
        cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    for name in readme_outputs():
        assert (out / name).is_file(), f"{name} (listed in the README) was not written"
    m = json.loads((out / "metrics.json").read_text())
    for key in METRICS:
        for side in ("before", "after"):
            value = m[side][key]
            assert isinstance(value, (int, float)) and math.isfinite(value), (side, key, value)
    assert m["target"].endswith("default.exr") and m["graph"] == "from the target"
    assert m["settings"]["steps"] == 3 and m["settings"]["resolution"] == 32
    # the loss fell: the kept iterate is a later step's, and its loss is below the start's
    assert m["loss"]["final"] < m["loss"]["initial"], m["loss"]
    assert m["loss"]["final_step"] > 0, m["loss"]
    # the printed table has every README row
    for row in ("3D IoU", "depth MSE (class-cond.)", "semantic CE", "scene-graph accuracy"):
        assert row in proc.stdout, proc.stdout
