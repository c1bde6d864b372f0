"""Smoke test of the refinement benchmark (bench/refine.py): 3 tiny targets, few steps."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
CHECKPOINT = REPO / "scenes" / "checkpoints" / "sln.pt"


def test_benchmark_smoke(tmp_path, mitsuba_variant):
    if not CHECKPOINT.is_file():
        pytest.skip("the shipped checkpoint scenes/checkpoints/sln.pt is not there")
    from bench.refine import run_benchmark
    from pipeline.render.exr import write_target
    from pipeline.data.procedural import generate_room
    from pipeline.render.targets import make_target

    targets = tmp_path / "targets"
    targets.mkdir()
    rooms = sorted((generate_room(910_000 + i) for i in range(20)),
                   key=lambda lay: lay.num_objects)[:3]  # the smallest: a fast test
    for i, lay in enumerate(rooms):
        write_target(targets / f"t{i}.exr", make_target(lay, resolution=24, spp=4, seed=i))
    out = tmp_path / "bench"
    res = run_benchmark(targets=targets, workers=1, steps=2, attempts=1, resolution=24, spp=1,
                        out=out, variants=("ours", "aov", "paper"), progress=False)
    assert {p.name for p in out.iterdir()} == {"results.md", "results.json", "scenes.csv"}
    data = json.loads((out / "results.json").read_text())
    assert set(data["summary"]) == {"ours", "aov", "paper"}
    for entry in data["summary"].values():
        assert entry["scenes"] == 3
        for key in ("iou_3d", "depth_mse", "semantic_ce", "semantic_ce_optim"):
            assert set(entry[key]) == {"pre", "post", "improvement_percent"}
            assert entry[key]["pre"] is not None and entry[key]["post"] is not None
        assert entry["median_seconds_per_scene"] > 0 and entry["median_seconds_per_step"] > 0
    rows = list(csv.DictReader(open(out / "scenes.csv")))
    assert len(rows) == 9 and {r["variant"] for r in rows} == {"ours", "aov", "paper"}
    md = (out / "results.md").read_text()
    assert "| ours |" in md and "| aov |" in md and "| paper |" in md and "Table 2" in md
    assert res["summary"]["ours"]["scenes"] == 3


def test_iou_ceiling_bounds(tmp_path, mitsuba_variant):
    if not CHECKPOINT.is_file():
        pytest.skip("the shipped checkpoint scenes/checkpoints/sln.pt is not there")
    from bench.iou_ceiling import iou_ceiling
    from pipeline.render.exr import write_target
    from pipeline.data.procedural import generate_room
    from pipeline.render.targets import make_target

    lay = min((generate_room(920_000 + i) for i in range(10)), key=lambda x: x.num_objects)
    write_target(tmp_path / "t.exr", make_target(lay, resolution=32, spp=4, seed=0))
    r = iou_ceiling(tmp_path, min_coverage=0.002)
    assert r["targets"] == 1 and 0 < r["visible_fraction"] <= 1
    assert 0 <= r["prior_iou"] <= r["ceiling_iou"] <= 1
    # nothing covers more than the whole image: the ceiling is the prior sample itself
    assert iou_ceiling(tmp_path, min_coverage=1.1)["ceiling_iou"] == pytest.approx(r["prior_iou"])
