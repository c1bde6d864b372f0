"""The CLI fuzzer (bench/fuzz_cli.py) itself: its outcome rules, its determinism, and a few
cases of the cheapest kinds run for real so that it cannot rot; 100 cases of every kind are
slow."""
from __future__ import annotations

import json

import pytest

from bench import fuzz_cli
from bench.fuzz_cli import CHEAP_KINDS, GOOD, Context, classify, generate_cases, run_fuzz

USAGE = ("usage: sln sample [-h] [-n N] --out OUT graph\n"
         "sln sample: error: unrecognized arguments: --bogus\n")


@pytest.mark.parametrize("expected, rc, stderr, left, missing, outcome", [
    ("refuse", 2, "error: bad graph\n", [], [], "refused_clean"),
    ("refuse", 2, USAGE, [], [], "refused_clean"),
    ("either", 2, "error: bad graph\n", [], [], "refused_clean"),
    ("refuse", 2, "warning: the camera is inside\nerror: bad\n", [], [], "multi_line"),
    ("refuse", 2, "usage: sln sample\n", [], [], "multi_line"),
    ("refuse", 2, "error: bad\n", [".out.lock"], [], "partial_output"),
    ("refuse", 1, "Traceback (most recent call last):\n  File x\nValueError\n", [], [],
     "traceback"),
    ("refuse", 2, "error: x\nTraceback (most recent call last):\n", [], [], "traceback"),
    ("refuse", 0, "", [], [], "accepted_should_refuse"),
    ("accept", 0, "", [], ["out.png"], "missing_files"),
    ("accept", 0, "note: something\n", [], [], "accepted_ok"),
    ("either", 0, "", [], [], "accepted_either"),
    ("accept", 2, "error: x\n", [], [], "refused_valid"),
    ("refuse", None, "", [], [], "timeout"),
    ("refuse", -11, "", [], [], "bad_exit"),
    ("refuse", 1, "error: x\n", [], [], "bad_exit"),
])
def test_outcome_rules(expected, rc, stderr, left, missing, outcome):
    assert classify(expected, rc, stderr, left, missing) == outcome


def test_deleted_files_and_slow_refusals():
    assert classify("refuse", 2, "error: x\n", [], [], ["keep.txt"]) == "deleted_files"
    assert classify("accept", 0, "", [], [], ["keep.txt"]) == "deleted_files"
    assert classify("refuse", 2, "error: x\n", [], [], seconds=12.0) == "slow_refusal"
    assert classify("refuse", 2, "error: x\n", [], [], seconds=2.0) == "refused_clean"


def test_promised_files_follow_a_moved_output():
    assert fuzz_cli._retarget(["out.exr", "out_depth.png", "outx/room.xml"], "out.exr",
                              "ro/out.exr") == ["ro/out.exr", "ro/out_depth.png", "outx/room.xml"]
    assert fuzz_cli._retarget(["out/layout_000.json"], "out", "full") == ["full/layout_000.json"]


def test_cases_are_seeded(tmp_path):
    def made(folder, seed):
        cases = generate_cases(12, seed, folder, Context(folder), CHEAP_KINDS)
        return [(c.kind, c.expected, c.note, [a.replace(str(folder), "F") for a in c.args])
                for c in cases]

    first = made(tmp_path / "a", 3)
    assert first == made(tmp_path / "b", 3)
    assert first != made(tmp_path / "c", 4)
    assert {k for k, *_ in first} == set(CHEAP_KINDS)


def test_smoke_cheap_kinds(tmp_path):
    res = run_fuzz(10, 0, tmp_path, kinds=CHEAP_KINDS, timeout=60, progress=False)
    bad = [r for r in res["results"] if r["outcome"] not in GOOD]
    assert not bad, json.dumps(bad, indent=1)
    assert res["summary"]["total"]["cases"] == 10
    assert (tmp_path / "fuzz.md").is_file()
    data = json.loads((tmp_path / "fuzz.json").read_text())
    assert len(data["results"]) == 10 and all(r["command"] for r in data["results"])
    assert not list((tmp_path / "cases").iterdir())  # good cases' folders are removed


# (kind, note) -> why it still goes wrong: reported, in code this suite does not own
KNOWN = {
    ("exr_bytes", "300-character name"): "run_refine.py TARGET with a 300-character name: "
    "OSError (File name too long) from Path.exists() in pipeline/refine/run.py load_inputs",
}


@pytest.mark.slow
def test_100_cases_of_every_kind(tmp_path, mitsuba_variant, shipped_checkpoint):
    res = run_fuzz(100, 1, tmp_path, timeout=60, progress=False)
    bad = [r for r in res["results"] if r["outcome"] not in GOOD
           and (r["kind"], r["note"]) not in KNOWN]
    assert not bad, json.dumps(bad, indent=1)
    assert res["summary"]["total"]["accepted_ok"] >= 10  # the valid borderline cases ran
