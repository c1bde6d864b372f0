"""Smoke test of the refinement benchmark (bench/refine.py): 3 tiny targets, few steps."""
from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def _tiny_targets(folder: Path, n: int, resolution: int = 24) -> Path:
    """The n smallest of 20 procedural rooms as target EXRs: a fast test."""
    from pipeline.render.exr import write_target
    from pipeline.data.procedural import generate_room
    from pipeline.render.targets import make_target

    folder.mkdir()
    rooms = sorted((generate_room(910_000 + i) for i in range(20)),
                   key=lambda lay: lay.num_objects)[:n]
    for i, lay in enumerate(rooms):
        write_target(folder / f"t{i}.exr", make_target(lay, resolution=resolution, spp=4, seed=i))
    return folder


def test_benchmark_smoke(tmp_path, mitsuba_variant, shipped_checkpoint):
    from bench.refine import run_benchmark

    targets = _tiny_targets(tmp_path / "targets", 3)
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


def _timing(key: str) -> bool:
    return key.startswith("seconds")  # seconds, seconds_per_step, seconds_<part>


def test_ray_backend_matches_local(tmp_path, mitsuba_variant, shipped_checkpoint):
    """The same jobs on 2 local Ray actors give exactly the local backend's per-scene rows."""
    if os.environ.get("CI") == "true":
        import ray  # CI installs the ray extra (scripts/setup.sh): missing Ray fails there
    else:
        ray = pytest.importorskip("ray")
    from bench.refine import run_benchmark

    targets = _tiny_targets(tmp_path / "targets", 2, resolution=32)
    kw = dict(targets=targets, steps=2, attempts=1, resolution=32, spp=1, variants=("ours",),
              variant=mitsuba_variant, progress=False)
    local = run_benchmark(workers=1, out=tmp_path / "local", **kw)  # in this process
    try:
        remote = run_benchmark(workers=2, backend="ray", out=tmp_path / "ray", **kw)
    finally:
        ray.shutdown()
    assert remote["meta"]["backend"] == "ray" and len(remote["rows"]) == 2
    strip = [{k: v for k, v in r.items() if not _timing(k)} for r in local["rows"]]
    assert strip == [{k: v for k, v in r.items() if not _timing(k)} for r in remote["rows"]]
    local_csv, ray_csv = ([{k: v for k, v in r.items() if not _timing(k)}
                           for r in csv.DictReader(open(tmp_path / b / "scenes.csv"))]
                          for b in ("local", "ray"))
    assert local_csv == ray_csv and len(local_csv) == 2


def test_ray_backend_missing_ray(tmp_path, monkeypatch, capsys, mitsuba_variant):
    """Without Ray, --backend ray is one line on stderr and exit status 2, before any work."""
    import builtins

    from bench.refine import main

    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    code = main(["--n", "1", "--backend", "ray", "--variant", mitsuba_variant,
                 "--out", str(tmp_path / "o")])
    assert code == 2
    assert capsys.readouterr().err == "error: --backend ray needs Ray: pip install -e '.[ray]'\n"
    assert not (tmp_path / "o").exists()


def test_iou_ceiling_bounds(tmp_path, mitsuba_variant, shipped_checkpoint):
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


def _row(variant, scene, iou_post, refined=None):
    row = {"scene": scene, "target": f"t{scene}", "variant": variant, "objects": 5,
           "seconds": 2.0, "seconds_per_step": 0.1}
    for key in ("iou_3d", "depth_mse", "semantic_ce", "semantic_ce_optim"):
        row[f"{key}_pre"], row[f"{key}_post"] = 0.2, (iou_post if key == "iou_3d" else 0.1)
    row.update(scene_graph_accuracy_pre=0.9, scene_graph_accuracy_post=1.0,
               objects_in_collision_pre=0.2, objects_in_collision_post=0.0)
    if refined is not None:
        row.update(iou_3d_refined=refined[0], scene_graph_accuracy_refined=refined[1],
                   objects_in_collision_refined=refined[2])
    return row


def test_summary_reports_the_refined_layouts_beside_the_repaired_ones():
    """With repair_relations the rows carry the refined (unrepaired) numbers: their means go
    into the summary and a note under the table; a variant without them gets neither."""
    from bench.refine import results_markdown, summarize

    rows = [_row("ours", 0, 0.5, (0.6, 0.8, 0.1)), _row("ours", 1, 0.3, (0.4, 0.6, 0.3)),
            _row("fit", 0, 0.5), _row("fit", 1, 0.5)]
    s = summarize(rows, ["ours", "fit"])
    assert s["ours"]["refined"] == pytest.approx(
        {"iou_3d": 0.5, "scene_graph_accuracy": 0.7, "objects_in_collision": 0.2})
    assert s["ours"]["iou_3d"]["post"] == pytest.approx(0.4)
    assert "refined" not in s["fit"]
    meta = {"scenes": 2, "steps": 1, "attempts": 1, "resolution": 32, "spp": 1, "workers": 1,
            "threads": 1, "command": "x", "wall_seconds": 1.0}
    text = results_markdown(s, meta)
    assert "before the repair (3D IoU / SG acc. / Col_obj): `ours` 0.5000 / 0.700 / 0.200." in text
    assert "`fit` 0." not in text.split("before the repair")[1].split("\n")[0]


def test_scenes_csv_has_every_variants_columns(tmp_path):
    """A run whose first finished scene is of a variant without the repaired columns still
    writes every row (the header is the union of the rows' keys)."""
    from bench.refine import write_scenes_csv

    rows = [{"scene": 0, "variant": "fit", "iou_3d_post": 0.5},
            {"scene": 0, "variant": "ours", "iou_3d_post": 0.4, "iou_3d_refined": 0.45}]
    write_scenes_csv(tmp_path / "scenes.csv", rows)
    with open(tmp_path / "scenes.csv", newline="") as fh:
        back = list(csv.DictReader(fh))
    assert [r["variant"] for r in back] == ["fit", "ours"]
    assert back[0]["iou_3d_refined"] == "" and back[1]["iou_3d_refined"] == "0.45"
