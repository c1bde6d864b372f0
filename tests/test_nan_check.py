"""bench/nan_check.py: the metrics.json walk (fast), and 5 seeded refinements with no NaN, inf
or undocumented null (slow)."""
from __future__ import annotations

import json

import pytest

from bench.nan_check import _parse_strict, problems, run_nan_check

DOC = {"before": {"iou_3d": 0.1, "depth_mse": 0.0, "pixel_accuracy": 0.0},
       "after": {"iou_3d": 0.2, "depth_mse": 0.5, "pixel_accuracy": 0.3},
       "improvement_percent": {"iou_3d": 100.0, "depth_mse": None, "pixel_accuracy": None},
       "loss": {"initial": 2.0, "final": 1.0, "per_attempt_final": [1.0, None]},
       "best_attempt": 0, "graph": "from the target", "settings": {"silhouette_spp": None}}


def test_documented_nulls_pass_and_others_fail():
    assert problems(DOC) == []
    bad = json.loads(json.dumps(DOC))
    bad["after"]["depth_mse"] = None  # NaN turned into null by report._num
    bad["loss"]["per_attempt_final"] = [None, 1.0]  # the best attempt's loss
    bad["before"]["iou_3d"] = None  # the target has a ground truth
    bad["seconds_by_part"] = {"render": float("inf")}
    assert problems(bad) == ["after/depth_mse is null", "before/iou_3d is null",
                             "loss/per_attempt_final/0 is null", "seconds_by_part/render = inf"]
    no_truth = json.loads(json.dumps(DOC))
    no_truth["before"]["iou_3d"] = no_truth["after"]["iou_3d"] = None
    no_truth["improvement_percent"]["iou_3d"] = None
    assert problems(no_truth, has_ground_truth=False) == []
    alone = {"before": {"scene_graph_accuracy": None}, "after": {"scene_graph_accuracy": None},
             "num_relations": 0}
    assert problems(alone) == []
    assert problems({**alone, "num_relations": 3}) == ["after/scene_graph_accuracy is null",
                                                       "before/scene_graph_accuracy is null"]


def test_nan_literals_are_caught_while_parsing():
    doc, literals = _parse_strict('{"a": NaN, "b": [1, Infinity, -Infinity]}')
    assert literals == ["NaN", "Infinity", "-Infinity"]


@pytest.mark.slow
def test_five_refinements_report_finite_numbers(tmp_path, mitsuba_variant, shipped_checkpoint):
    report = run_nan_check(5, seed=0, out=tmp_path, n_test=2, n_val=1, progress=False,
                           variant=mitsuba_variant)
    assert report["meta"]["failed"] == 0, [r["problems"] for r in report["runs"]]
    assert len(report["runs"]) == 5 and (tmp_path / "nan_check.md").is_file()
    assert {r["objects"] for r in report["runs"]} >= {1}  # the one-object room is among them
