"""Input hardening (issue 15): bad input is one line on stderr, exit 2 and no output; Ctrl-C
and SIGTERM are one line, exit 130 / 143 and no output; a second writer to one output is
refused. Each case is one the issue reproduced (what it did before is in the test's comment).

Most run ``python -m pipeline`` / ``run_refine.py`` in this process (fast); the signal tests
run a subprocess and signal it while it writes its output.
"""
from __future__ import annotations

import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import require_module

from pipeline import errors
from pipeline.__main__ import main
from pipeline.data.layout import Layout, LayoutObject
from pipeline.errors import InputError
from pipeline.graph.scene_graph import GraphObject, SceneGraph
from pipeline.io import atomic_dir, check_output_path, claim_output

REPO = Path(__file__).resolve().parent.parent
GRAPH = REPO / "scenes" / "graphs" / "bedroom.json"
LAYOUT = REPO / "scenes" / "layouts" / "bedroom_13.json"
TARGET = REPO / "scenes" / "targets" / "default.exr"


# ---------------------------------------------------------------------------------- helpers
STDOUT = [""]  # what the last cli / refine_cli printed on stdout


def cli(capsys, *argv):
    """(exit status, stderr lines) of ``python -m pipeline ARGV`` run in this process."""
    rc = main([str(a) for a in argv])
    STDOUT[0], err = capsys.readouterr()
    return rc, err.splitlines()


def refine_cli(capsys, *argv):
    """(exit status, stderr lines) of ``run_refine.py ARGV`` run in this process."""
    spec = importlib.util.spec_from_file_location("run_refine_cli", REPO / "run_refine.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    rc = module.main([str(a) for a in argv])
    STDOUT[0], err = capsys.readouterr()
    return rc, err.splitlines()


def refused(rc, err, match, folder: Path | None = None):
    """Exit 2, exactly one ``error:`` line matching ``match``, nothing in ``folder``."""
    assert rc == 2, err
    assert len(err) == 1 and err[0].startswith("error: "), err
    assert re.search(match, err[0]), err[0]
    if folder is not None:
        assert sorted(p.name for p in folder.iterdir()) == [], list(folder.iterdir())


@pytest.fixture
def outdir(tmp_path):
    """An empty folder the command's output goes into (as ``outdir / 'res'``)."""
    d = tmp_path / "o"
    d.mkdir()
    return d


def write_json(path: Path, data) -> Path:
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return path


# -------------------------------------------------------------------- JSON size, depth, ints
@pytest.mark.parametrize("command", ["sample", "relations", "plot", "export", "generate"])
def test_json_nested_100000_deep_is_one_line(tmp_path, outdir, capsys, command):
    # before: RecursionError traceback in every command
    deep = write_json(tmp_path / "deep.json", "[" * 100_000 + "]" * 100_000)
    argv = {"sample": ["sample", deep, "--out", outdir / "res"],
            "relations": ["relations", deep],
            "plot": ["plot", deep, "-o", outdir / "p.png"],
            "export": ["export", deep, "--glb", outdir / "a.glb"],
            "generate": ["generate", "--graph", deep, "--out", outdir / "res"]}[command]
    refused(*cli(capsys, *argv), r"deeper than 64 levels", outdir)


def test_json_5001_digit_index_and_oversized_file(tmp_path, outdir, capsys):
    # before: ValueError "Exceeds the limit (4300 digits)" traceback; a 50 MB graph of 2.6 M
    # objects tried to allocate 2.7 GB
    long_int = write_json(tmp_path / "g.json", '{"objects": ["desk", "chair"], "relations": '
                                               f'[[{"1" * 5001}, "left of", 0]]}}')
    refused(*cli(capsys, "sample", long_int, "--out", outdir / "res"),
            r"integer of 5001 digits; the limit is 20 digits", outdir)
    big = tmp_path / "big.json"
    with open(big, "w") as f:
        f.write('{"objects": [' + ", ".join(['"desk"'] * (errors.MAX_JSON_BYTES // 8 + 10))
                + "]}")
    refused(*cli(capsys, "sample", big, "--out", outdir / "res"),
            r"MB; JSON inputs may be at most 16 MB", outdir)


def test_json_limits_at_their_edges():
    assert errors.parse_json("[" * 64 + "]" * 64, where="x") is not None
    with pytest.raises(InputError, match="deeper than 64"):
        errors.parse_json("[" * 65 + "]" * 65, where="x")
    assert errors.parse_json(str(2**64), where="x") == 2**64  # 20 digits
    with pytest.raises(InputError, match="21 digits"):
        errors.parse_json("1" * 21, where="x")
    with pytest.raises(InputError, match=r"x is not valid JSON \(line 1, column 2"):
        errors.parse_json("[", where="x")


def test_object_count_limit(tmp_path, outdir, capsys):
    graph = write_json(tmp_path / "g.json", {"objects": ["desk"] * 201, "relations": []})
    refused(*cli(capsys, "sample", graph, "--out", outdir / "res"),
            r"201 objects; the limit is 200", outdir)
    lay = {"room": {"size": [4, 4, 3]},
           "objects": [{"class": "stool", "box": [1, 1, 0, 1.2, 1.2, 0.4]}] * 201}
    refused(*cli(capsys, "plot", write_json(tmp_path / "l.json", lay), "-o", outdir / "p.png"),
            r"layout: 201 objects; the limit is 200", outdir)
    with pytest.raises(InputError, match="the limit is 200"):
        SceneGraph(tuple(GraphObject("desk") for _ in range(201)))


def test_folder_and_device_as_json_input(tmp_path, outdir, capsys):
    refused(*cli(capsys, "sample", tmp_path, "--out", outdir / "res"), r"is a folder", outdir)
    refused(*cli(capsys, "sample", "/dev/null", "--out", outdir / "res"),
            r"not a regular file", outdir)


def test_layout_passed_as_a_scene_graph(tmp_path, outdir, capsys):
    # before: read as a graph with no relations, exit 0
    data = json.loads(LAYOUT.read_text())
    data.pop("format", None)
    lay = write_json(tmp_path / "layout.json", data)
    refused(*cli(capsys, "sample", lay, "--out", outdir / "res"),
            r"this is a layout .* not a scene graph", outdir)


# ---------------------------------------------------------------------------- contradictions
@pytest.mark.parametrize("objects, relations, named", [
    (["desk", "chair"], [["desk", "left of", "chair"], ["chair", "left of", "desk"]],
     r"relations 0 \(desk left of chair\) and 1 \(chair left of desk\) contradict"),
    (["desk", "chair"], [["desk", "left of", "chair"], ["desk", "right of", "chair"]],
     r"relations 0 .* and 1 .* contradict .*along X"),
    (["desk", "chair"], [["desk", "behind", "chair"], ["desk", "front touching", "chair"],
                         ["chair", "behind", "desk"]],
     r"relations 0 \(desk behind chair\) and 2 \(chair behind desk\) contradict .*along Y"),
    (["table_lamp", "nightstand"], [["table_lamp", "on", "nightstand"],
                                    ["nightstand", "on", "table_lamp"]],
     r"relations 0 \(table_lamp on nightstand\) and 1 \(nightstand on table_lamp\)"),
    (["table_lamp", "nightstand", "desk"],  # a 3-object "on" cycle (before: lamp at 0.90 m)
     [["table_lamp", "on", "nightstand"], ["nightstand", "on", "desk"],
      ["desk", "on", "table_lamp"]],
     r"relations 0 \(table_lamp on nightstand\), 1 \(nightstand on desk\) and 2 \(desk on "
     r"table_lamp\) contradict"),
    (["rug", "double_bed"], [["rug", "inside", "double_bed"], ["rug", "surrounding",
                                                               "double_bed"]],
     r"relations 0 \(rug inside double_bed\) and 1 \(rug surrounding double_bed\)"),
    (["nightstand:1", "nightstand:2"], [["nightstand:1", "left touching", "nightstand:2"],
                                        ["nightstand:1", "right touching", "nightstand:2"]],
     r"nightstand#0 left touching nightstand#1"),
])
def test_contradicting_relations_are_refused_naming_them(tmp_path, outdir, capsys, objects,
                                                         relations, named):
    # before: accepted silently
    graph = write_json(tmp_path / "g.json", {"objects": objects, "relations": relations})
    rc, err = cli(capsys, "sample", graph, "--out", outdir / "res")
    refused(rc, err, named + r".*; drop one", outdir)


@pytest.mark.parametrize("relations", [
    [(0, "left of", 1), (1, "right of", 0)],                 # the same fact twice
    [(0, "right touching", 1), (0, "left of", 1)],           # touching names the side
    [(0, "inside", 1), (1, "surrounding", 0)],
    [(0, "on", 1), (1, "surrounding", 0)],
    [(0, "left of", 1), (1, "behind", 2), (2, "left of", 0)],  # different axes
    [(0, "behind", 1), (1, "behind touching", 0)],
    [(0, "left of", 1), (1, "left of", 2), (0, "left of", 2)],
])
def test_consistent_relations_stay_accepted(relations):
    SceneGraph(tuple(GraphObject(c) for c in ("desk", "chair", "plant")), relations)


def test_shipped_and_training_graphs_are_never_contradictory():
    from pipeline.data.procedural import generate_room
    from pipeline.data.relations import full_scene_graph, sample_training_graph
    from pipeline.graph.scene_graph import load_scene_graph

    for path in sorted((REPO / "scenes" / "graphs").glob("*.json")):
        load_scene_graph(path)
    rng = np.random.default_rng(0)
    for i in range(150):
        lay = generate_room(70_000 + i)
        full_scene_graph(lay)
        for k in (1, 3, lay.num_objects):
            sample_training_graph(lay, rng, partners_per_object=k)


# --------------------------------------------------------------------------------- layouts
def test_every_object_outside_the_room_is_named_and_oversize_is_not_moved():
    # before: only the first bad object, always "move it inside"
    objs = (LayoutObject("desk", (3.9, 1, 0, 4.9, 1.6, 0.75)),
            LayoutObject("chair", (1, 1, 0, 1.5, 1.5, 0.9)),
            LayoutObject("wardrobe", (-0.5, 2, 0, 0.7, 2.6, 2.1)),
            LayoutObject("stool", (1, 3.9, 0, 1.4, 4.3, 0.5)))
    with pytest.raises(InputError) as info:
        Layout((4.0, 4.0, 2.7), objs)
    msg = str(info.value)
    assert "objects[0] (desk)" in msg and "move it inside" in msg
    assert "2 more outside: objects[2] (wardrobe), objects[3] (stool)" in msg
    with pytest.raises(InputError, match=r"it is 5 m along X, larger than the room; shrink it"):
        Layout((4.0, 4.0, 2.7), (LayoutObject("sofa", (-0.5, 1, 0, 4.5, 2, 0.8)),))


def test_boxes_of_1e308_give_one_line_and_no_numpy_warning(tmp_path, outdir, capsys):
    # before: numpy RuntimeWarnings (overflow) printed before the error
    for box in ([1e308, 1e308, 0, 1e308, 1e308, 1], [-1e308, 0, 0, 1e308, 1, 1]):
        data = json.loads(LAYOUT.read_text())
        data["objects"][0]["box"] = box
        lay = write_json(tmp_path / "l.json", data)
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            refused(*cli(capsys, "plot", lay, "-o", outdir / "p.png"),
                    r"coordinates beyond the limit of \+-1000 m", outdir)


# ------------------------------------------------------------------------------- flags
@pytest.mark.parametrize("seed", [-1, 2**32, 2**64])
def test_seeds_outside_0_to_2_32_are_refused(outdir, capsys, seed):
    # before: tracebacks from numpy / torch (sample and run_refine.py)
    refused(*cli(capsys, "sample", GRAPH, "--seed", seed, "--out", outdir / "res"),
            r"--seed must be an integer in 0\.\.4294967295", outdir)
    refused(*refine_cli(capsys, TARGET, "--seed", seed, "--out", outdir / "res"),
            r"--seed must be an integer in 0\.\.4294967295", outdir)


@pytest.mark.parametrize("flags, match", [
    (["--resolution", "100000"], r"--resolution must be an integer in 1\.\.4096"),
    (["--spp", "1000000000"], r"--spp must be an integer in 1\.\.65536"),
    (["--resolution", "4096", "--spp", "64"], r"samples per image; the limit is 67,108,864"),
    (["--variant", "scalar_rgb"], r"--variant 'scalar_rgb' cannot refine"),
    (["--steps", "0"], r"--steps must be an integer in 1\.\.100000"),
    (["--threads", "100000"], r"--threads must be an integer in 1\.\.256"),
])
def test_refine_flags_outside_their_limits(outdir, capsys, flags, match):
    # before: tracebacks (an 80 GB allocation, Mitsuba's wavefront error, a RuntimeError)
    refused(*refine_cli(capsys, TARGET, *flags, "--out", outdir / "res"), match, outdir)


@pytest.mark.parametrize("flags, match", [
    (["--resolution", "100000"], r"render: --resolution must be an integer in 1\.\.4096"),
    (["--spp", "1000000000"], r"render: --spp must be an integer in 1\.\.65536"),
    (["--spp", "10000"], r"163,840,000 samples per image"),
    (["--variant", "scalar_rgb"], r"--variant 'scalar_rgb' cannot be used .*llvm_ad_rgb"),
])
def test_render_flags_outside_their_limits(outdir, capsys, flags, match):
    refused(*cli(capsys, "render", LAYOUT, "-o", outdir / "t.exr", *flags), match, outdir)


def test_folder_as_exemplar_input_is_not_called_missing(tmp_path, capsys):
    refused(*cli(capsys, "exemplar", tmp_path, "--print-graph"), r"is a folder; give a layout")


def test_garbage_checkpoint_is_one_short_line(tmp_path, outdir, capsys):
    # before: four lines of torch's weights_only advice
    bad = tmp_path / "garbage.pt"
    bad.write_bytes(b"garbage, not a checkpoint\n" * 4)
    rc, err = cli(capsys, "sample", GRAPH, "--checkpoint", bad, "--out", outdir / "res")
    refused(rc, err, r"cannot read checkpoint .*not a torch checkpoint", outdir)
    assert "weights_only" not in err[0] and len(err[0]) < 300


# --------------------------------------------------------------------------- output paths
def test_out_under_a_regular_file_is_refused_before_any_work(tmp_path, outdir, capsys):
    # before: a traceback, and for run_refine.py only after the whole refinement
    afile = outdir / "afile"
    afile.write_text("x")
    under = afile / "res"
    t0 = time.perf_counter()
    refused(*refine_cli(capsys, TARGET, "--out", under), r"'.*afile' is a file, not a folder")
    refused(*cli(capsys, "sample", GRAPH, "--out", under), r"is a file, not a folder")
    refused(*cli(capsys, "plot", LAYOUT, "-o", under / "p.png"), r"is a file, not a folder")
    assert time.perf_counter() - t0 < 30
    assert sorted(p.name for p in outdir.iterdir()) == ["afile"]


def test_unwritable_place_is_refused(outdir, capsys):
    if not Path("/proc/self").is_dir():
        pytest.skip("needs Linux's /proc")
    refused(*cli(capsys, "sample", GRAPH, "--out", "/proc/sln-hardening/res"),
            r"cannot be (created|written).*choose a writable place")
    refused(*refine_cli(capsys, TARGET, "--out", "/proc/sln-hardening/res"),
            r"cannot be (created|written).*choose a writable place")


def test_check_output_path_cases(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    with pytest.raises(InputError, match="is a file; name a folder"):
        check_output_path(f, kind="dir")
    with pytest.raises(InputError, match="is a folder; name a file"):
        check_output_path(tmp_path, kind="file")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(InputError, match="is not empty"):
        check_output_path(tmp_path / "full", must_be_empty=True)
    assert check_output_path(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"


def test_claim_removes_its_lock_and_the_folders_it_made_on_failure(tmp_path):
    out = tmp_path / "a" / "b" / "out"
    with pytest.raises(RuntimeError):
        with claim_output(out):
            assert (tmp_path / "a" / "b" / ".out.lock").is_file()
            raise RuntimeError("work failed")
    assert list(tmp_path.iterdir()) == []
    with claim_output(out):
        with atomic_dir(out) as tmp:
            (tmp / "x.txt").write_text("x")
    assert sorted(p.name for p in (tmp_path / "a" / "b").iterdir()) == ["out"]


def test_second_writer_to_one_output_is_refused(tmp_path, outdir, capsys):
    # before: both runs reported success, the later one's files replaced the other's
    out = outdir / "res"
    with claim_output(out):
        rc, err = cli(capsys, "sample", GRAPH, "-n", 1, "--out", out)
        refused(rc, err, rf"{re.escape(str(out))} is being written by another run \(pid "
                         rf"{os.getpid()}\); wait for it or choose another --out")
        rc, err = refine_cli(capsys, TARGET, "--out", out)
        refused(rc, err, r"is being written by another run")
    assert list(outdir.iterdir()) == []


def test_export_leaves_no_glb_when_the_xml_fails(outdir, capsys, monkeypatch):
    # before: `export --glb A --xml B` left A behind when B failed
    afile = outdir / "afile"
    afile.write_text("x")
    rc, err = cli(capsys, "export", LAYOUT, "--glb", outdir / "a.glb", "--xml",
                  afile / "b.xml")
    refused(rc, err, r"is a file, not a folder")
    import pipeline.apps.export as export

    def fail(*args, **kwargs):
        raise InputError("export: the XML failed")

    monkeypatch.setattr(export, "layout_to_mitsuba_xml", fail)
    refused(*cli(capsys, "export", LAYOUT, "--glb", outdir / "a.glb", "--xml",
                 outdir / "b.xml"), r"the XML failed")
    assert sorted(p.name for p in outdir.iterdir()) == ["afile"]


# --------------------------------------------------------------------------------- targets
def _raw_default():
    OpenEXR = require_module("OpenEXR")
    with OpenEXR.File(str(TARGET), separate_channels=True) as f:
        header = {k: v for k, v in f.header().items()
                  if k not in ("channels", "dataWindow", "displayWindow", "lineOrder",
                               "pixelAspectRatio", "screenWindowCenter", "screenWindowWidth")}
        return header, {k: c.pixels.copy() for k, c in f.channels().items()}


def _write_raw(path, header, channels):
    import OpenEXR

    with OpenEXR.File(header, {k: np.ascontiguousarray(v) for k, v in channels.items()}) as f:
        f.write(str(path))
    return path


@pytest.fixture(scope="module")
def bad_targets(tmp_path_factory):
    d = tmp_path_factory.mktemp("targets")
    header, ch = _raw_default()
    out = {"noinst": _write_raw(d / "noinst.exr", header,
                                {k: v for k, v in ch.items() if k != "instance"})}
    out["roomsize"] = _write_raw(d / "roomsize.exr", {**header, "sln.roomSize": "4 3 2.7"}, ch)
    far = dict(ch, Z=ch["Z"].copy())
    far["Z"][0, 0] = 1e30
    out["far"] = _write_raw(d / "far.exr", header, far)
    data = TARGET.read_bytes()
    (d / "trunc.exr").write_bytes(data[: len(data) // 2])
    out["trunc"] = d / "trunc.exr"
    from pipeline.render.camera import Camera
    from pipeline.render.exr import TargetImage, read_target, write_target

    t = read_target(TARGET)
    ii = (np.arange(3) * t.depth.shape[0] // 3)[:, None]
    jj = (np.arange(7) * t.depth.shape[1] // 7)[None]
    out["7x3"] = write_target(d / "t73.exr", TargetImage(
        t.depth[ii, jj], t.labels[ii, jj], t.instances[ii, jj],
        Camera.for_room(t.room_size, 7, height=3), t.vocabulary, t.graph, t.room_size, t.layout))
    return out


@pytest.mark.parametrize("case, flags, match", [
    # before: ValueError traceback (np.asarray of a string)
    ("roomsize", [], r"sln\.roomSize must be a V3d .*got '4 3 2\.7'"),
    # before: OpenEXR's own two lines (on stdout and stderr), then ours
    ("trunc", [], r"is not a readable OpenEXR file, or truncated: \(EXR_ERR_BAD_CHUNK_LEADER\)"),
    # before: numpy RuntimeWarnings, then absurd metrics
    ("far", [], r"depth 1e\+30 m at row 0, column 0 exceeds the limit of 1000 m"),
    # before: a RuntimeError in the multi-scale pooling
    ("7x3", ["--resolution", "16"], r"renders at 16 x 7, smaller than the largest pool scale "
                                    r"\(8 px\).*pass --resolution 19 or more"),
])
def test_bad_targets_are_one_line(bad_targets, outdir, capfd, case, flags, match):
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        refused(*refine_cli(capfd, bad_targets[case], *flags, "--out", outdir / "res"), match,
                outdir)
    assert STDOUT[0] == ""  # OpenEXR printed one of its lines on stdout


@pytest.mark.parametrize("target, match", [
    ("/dev/null", r"target '/dev/null' is not a regular file"),
    (None, r"is a folder; pass a target EXR file"),
])
def test_folder_or_device_as_target_is_not_called_missing(tmp_path, outdir, capsys, target,
                                                          match):
    # before: "does not exist"
    refused(*refine_cli(capsys, target or tmp_path, "--out", outdir / "res"), match, outdir)


def test_target_without_instance_channel_loads(bad_targets):
    # before: refinement crashed resampling the missing instance image
    from pipeline.refine.run import load_inputs

    inputs = load_inputs(bad_targets["noinst"], resolution=32)
    assert inputs.target.instances is None and inputs.depth.shape == (32, 32)


@pytest.mark.slow
def test_target_without_instance_channel_refines(bad_targets, outdir, capsys):
    rc, _ = refine_cli(capsys, bad_targets["noinst"], "--steps", 1, "--attempts", 1,
                       "--resolution", 16, "--quiet", "--out", outdir / "res")
    assert rc == 0 and (outdir / "res" / "metrics.json").is_file()


@pytest.mark.slow
def test_the_largest_seed_refines(outdir, capsys):
    # before: `run_refine.py --seed 4295` failed, the render seed overflowing 32 bits
    rc, _ = refine_cli(capsys, TARGET, "--seed", 2**32 - 1, "--steps", 1, "--attempts", 1,
                       "--resolution", 16, "--quiet", "--out", outdir / "res")
    assert rc == 0 and (outdir / "res" / "metrics.json").is_file()


# --------------------------------------------------------------------- silent surprises
def test_evaluate_skips_and_reports_invalid_files(tmp_path, outdir, capsys):
    from pipeline.apps.evaluate import load_layout_folder
    from pipeline.apps.evaluate_layouts import load_answered_graphs

    lays, graphs = tmp_path / "lays", tmp_path / "graphs"
    lays.mkdir()
    graphs.mkdir()
    good = json.loads(LAYOUT.read_text())
    for name in ("a", "c"):
        write_json(lays / f"{name}.json", good)
    write_json(lays / "b.json", "{broken")
    from pipeline.data.layout import load_layout
    from pipeline.data.relations import full_scene_graph

    graph = full_scene_graph(load_layout(LAYOUT)).to_json()
    for name in ("a", "b", "c"):
        write_json(graphs / f"{name}.json", graph)
    # without --skip-invalid: the first invalid file stops the run (one line, exit 2)
    refused(*cli(capsys, "evaluate", "--layouts", lays, "--methods", "Random", "--out",
                 outdir / "res"), r"b\.json' is not valid JSON", outdir)
    logged = []
    assert len(load_layout_folder(lays, skip_invalid=True, log=logged.append)) == 2
    assert len(logged) == 1 and logged[0].startswith(f"skipped {lays / 'b.json'}: ")
    logged.clear()
    layouts, _, names = load_answered_graphs(lays, graphs, skip_invalid=True, log=logged.append)
    assert names == ["a", "c"] and len(logged) == 1
    write_json(lays / "a.json", "[]")
    write_json(lays / "c.json", "[]")
    with pytest.raises(InputError, match="none of its 3 files is a valid layout"):
        load_layout_folder(lays, skip_invalid=True)


def test_long_dataset_generation_says_so_first(tmp_path, capsys, monkeypatch):
    # before: the first `evaluate` spent about 2 minutes generating the training split silently
    from pipeline.data import dataset

    monkeypatch.setattr(dataset, "NOTE_ROOMS", 3)
    dataset.write_split(tmp_path / "split", "val", 3, seed=1, workers=1)
    err = capsys.readouterr().err
    assert "note: generating 3 procedural rooms of the val split (once, about 1 min" in err
    dataset.write_split(tmp_path / "split", "val", 3, seed=1, workers=1, stats=False)
    assert "generating" not in capsys.readouterr().err  # cached: no note


def test_camera_inside_an_object_warning_says_how_to_choose_another(tmp_path, capsys,
                                                                   mitsuba_variant):
    # before: the warning did not say how to choose another camera
    from pipeline.commands.render import render_target

    layout = Layout((4.0, 3.6, 2.7), (
        LayoutObject("wardrobe", (1.4, 0.0, 0.0, 2.6, 0.6, 2.1), 12),))
    render_target(layout=layout, output=tmp_path / "t.exr", resolution=8, spp=1)
    err = capsys.readouterr().err
    assert "is inside object(s) 0 (wardrobe)" in err and "pass --camera CAMERA.json" in err


# ------------------------------------------------------------------------------- signals
BLOCKER = r"""
import pathlib, sys, time
original = pathlib.Path.write_text
def write_text(self, *args, **kwargs):
    n = original(self, *args, **kwargs)
    if self.parent.name.startswith("."):  # inside an atomic writer's temporary folder
        original(pathlib.Path(sys.argv[1]), "ready")
        time.sleep(60)
    return n
pathlib.Path.write_text = write_text
from pipeline.__main__ import main
sys.exit(main(sys.argv[2:]))
"""


def _layoutgpt_file(tmp_path: Path) -> Path:
    from pipeline.data import importers
    from pipeline.data.layout import load_layout

    return write_json(tmp_path / "theirs.json",
                      importers.layout_to_layoutgpt(load_layout(LAYOUT)))


def _start_blocked_writer(tmp_path: Path, out: Path) -> tuple[subprocess.Popen, Path]:
    marker = tmp_path / "ready"
    proc = subprocess.Popen(
        [sys.executable, "-c", BLOCKER, str(marker), "import", "--from", "layoutgpt",
         str(_layoutgpt_file(tmp_path)), "--out", str(out)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not marker.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"the writer did not start: {proc.communicate()}")
        time.sleep(0.05)
    return proc, marker


@pytest.mark.parametrize("sig, status, line", [(signal.SIGINT, 130, "interrupted"),
                                               (signal.SIGTERM, 143, "terminated")])
def test_signal_during_the_final_write_leaves_nothing(tmp_path, outdir, sig, status, line):
    # before: Ctrl-C printed an 18-65 line traceback; SIGTERM left a hidden .out.tmp-* folder
    proc, _ = _start_blocked_writer(tmp_path, outdir / "res")
    assert any(p.name.startswith(".res.") and p.is_dir() for p in outdir.iterdir())  # temporary
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    assert err.splitlines() == [line]
    assert list(outdir.iterdir()) == []  # no temporary folder, no lock, no output


def test_a_second_process_is_refused_while_the_first_writes(tmp_path, outdir, capsys):
    proc, _ = _start_blocked_writer(tmp_path, outdir / "res")
    try:
        rc, err = cli(capsys, "import", "--from", "layoutgpt", _layoutgpt_file(tmp_path),
                      "--out", outdir / "res")
        refused(rc, err, rf"is being written by another run \(pid {proc.pid}\)")
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=60)
    assert proc.returncode == 143 and list(outdir.iterdir()) == []


def test_interrupt_inside_deferred_commit_takes_effect_after_it(tmp_path, capsys):
    def work():
        with atomic_dir(tmp_path / "res") as tmp:
            (tmp / "a.txt").write_text("a")
            with errors.signals_deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)  # the handler has run: deferred, nothing raised yet
                (tmp / "b.txt").write_text("b")
        return 0

    assert errors.run_cli(work) == 143
    assert capsys.readouterr().err.splitlines() == ["terminated"]
    assert list(tmp_path.iterdir()) == []  # the signal came before the commit: nothing


def test_swallowed_interrupt_still_ends_the_run_and_writes_nothing(tmp_path, capsys):
    before = signal.getsignal(signal.SIGINT)

    def work():  # library code that catches everything (Dr.Jit wraps it in a RuntimeError)
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
        except BaseException:
            pass
        with atomic_dir(tmp_path / "res") as tmp:
            (tmp / "a.txt").write_text("a")
        return 0

    assert errors.run_cli(work) == 130
    assert capsys.readouterr().err.splitlines() == ["interrupted"]
    assert list(tmp_path.iterdir()) == []
    assert signal.getsignal(signal.SIGINT) is before  # restored


@pytest.mark.slow
def test_sigterm_during_refinement_leaves_nothing(outdir):
    proc = subprocess.Popen([sys.executable, str(REPO / "run_refine.py"), str(TARGET),
                             "--steps", "500", "--attempts", "2", "--resolution", "32",
                             "--quiet", "--out", str(outdir / "res")],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(8)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and err.splitlines()[-1] == "terminated", err
    assert list(outdir.iterdir()) == []


# ------------------------------------------------- found by the CLI fuzzer (bench/fuzz_cli.py)
@pytest.mark.parametrize("device, match", [
    ("meta", r"device 'meta': the models run on cpu or cuda, not 'meta'"),
    ("foo", r"device 'foo' is not a torch device; use cpu or cuda"),
    ("", r"device '' is not a torch device"),
    ("cuda:x", r"device 'cuda:x' is not a torch device"),
])
def test_devices_the_models_cannot_run_on_are_refused(outdir, capsys, device, match):
    # before: --device meta gave a 48-line traceback (Tensor.item() on meta tensors) from sample
    # and from run_refine.py; foo a "cannot load checkpoint" line
    refused(*cli(capsys, "sample", GRAPH, "--device", device, "--out", outdir / "res"),
            r"sample: --" + match, outdir)
    # run_refine.py's own check (torch.empty on the device) words the first three its way
    refused(*refine_cli(capsys, TARGET, "--device", device, "--steps", 1, "--attempts", 1,
                        "--resolution", 16, "--spp", 1, "--quiet", "--out", outdir / "res"),
            match if device == "meta" else rf"--device '{device}' cannot be used here", outdir)
    assert errors.check_device("cpu") == "cpu"


def test_cuda_without_a_gpu_is_refused():
    torch = require_module("torch")
    if torch.cuda.is_available():
        pytest.skip("this machine has a GPU")  # optional: CUDA
    with pytest.raises(InputError, match="CUDA is not available here; use cpu"):
        errors.check_device("cuda:0", "--device")


LONG = "x" * 300


@pytest.mark.parametrize("argv", [
    ["sample", GRAPH, "-n", 1, "--out", LONG],
    ["plot", LAYOUT, "-o", LONG + ".png"],
    ["export", LAYOUT, "--glb", LONG + ".glb"],
    ["render", LAYOUT, "-o", LONG + ".exr", "--resolution", 8, "--spp", 1],
])
def test_a_300_character_output_name_is_one_line(outdir, capsys, monkeypatch, argv):
    # before: OSError: [Errno 36] File name too long (a traceback) from check_output_path
    monkeypatch.chdir(outdir)
    refused(*cli(capsys, *argv), r"cannot be used: File name too long; choose another path",
            outdir)


def test_a_300_character_input_name_is_one_line(outdir, capsys, monkeypatch):
    # before: a traceback from read_target's path.exists() (and from the checkpoint's is_file);
    # run_refine.py still raises one in pipeline/refine/run.py's load_inputs (reported)
    from pipeline.render.exr import read_target

    monkeypatch.chdir(outdir)
    with pytest.raises(InputError, match=r"cannot read target .*File name too long"):
        read_target(LONG + ".exr")
    refused(*cli(capsys, "sample", GRAPH, "--checkpoint", LONG + ".pt", "--out", "res"),
            r"cannot read checkpoint .*File name too long", outdir)
    refused(*cli(capsys, "relations", LONG + ".json"), r"File name too long", outdir)


def test_empty_names_are_called_empty(outdir, capsys, monkeypatch):
    # before: "layout file '' is a folder", "--out '.' is not empty"
    monkeypatch.chdir(outdir)
    refused(*cli(capsys, "relations", ""), r"layout: the file name is empty", outdir)
    refused(*cli(capsys, "sample", GRAPH, "--out", ""), r"--out is an empty name; name a folder",
            outdir)
    refused(*cli(capsys, "plot", LAYOUT, "-o", ""), r"--out is an empty name; name a file", outdir)
    from pipeline.render.exr import read_target

    with pytest.raises(InputError, match="target: the file name is empty"):
        read_target("")


@pytest.mark.parametrize("out", ["", "."])
def test_overwrite_of_the_current_folder_is_refused_and_deletes_nothing(tmp_path, capsys,
                                                                        monkeypatch, out):
    # before: `sample --out "" --overwrite` removed every file of the current folder, then
    # failed with a traceback (OSError: Invalid argument: '.'), and wrote no layout
    work = tmp_path / "work"
    work.mkdir()
    (work / "precious.txt").write_text("keep me")
    monkeypatch.chdir(work)
    rc, err = cli(capsys, "sample", GRAPH, "-n", 1, "--out", out, "--overwrite")
    refused(rc, err, r"empty name|is the current folder or holds it")
    assert sorted(p.name for p in work.iterdir()) == ["precious.txt"]
    with pytest.raises(InputError, match="current folder or holds it"):
        with atomic_dir(tmp_path, overwrite=True):  # the library refuses it too (cwd inside)
            pass
    assert (work / "precious.txt").read_text() == "keep me"


@pytest.mark.parametrize("flags, match", [
    (["--samples", 1], r"evaluate: --samples must be an integer in 2\.\.1000, got 1 \(a spread"),
    (["--n", 0], r"evaluate: --n must be an integer in 1\.\.50000, got 0"),
    (["--n", -1], r"evaluate: --n must be an integer in 1\.\.50000, got -1"),
    (["--diversity-graphs", 0], r"evaluate: --diversity-graphs must be an integer in 1\.\."),
])
def test_evaluate_counts_are_checked_before_the_work(tmp_path, outdir, capsys, monkeypatch,
                                                     flags, match):
    # before: --samples 1 and --diversity-graphs -1 were refused after 12 s of loading the
    # training split; --n -1 said "none of its 0 layouts has a valid answered graph"
    from pipeline.data import dataset

    def no_loading(*args, **kwargs):
        raise AssertionError("the split was loaded before the flags were checked")

    monkeypatch.setattr(dataset, "load_split", no_loading)
    lay = tmp_path / "L"
    lay.mkdir()
    (lay / "a.json").write_text(LAYOUT.read_text())
    refused(*cli(capsys, "evaluate", "--layouts", lay, *flags, "--out", outdir / "res"), match,
            outdir)


def test_plot_ncols_names_the_flag(outdir, capsys):
    # before: "save_layout_sheet: ncols must be a positive integer"
    refused(*cli(capsys, "plot", LAYOUT, "--ncols", 0, "-o", outdir / "p.png"),
            r"plot: --ncols must be an integer in 1\.\.1000, got 0", outdir)


def test_a_folder_or_device_as_checkpoint_is_not_called_missing(tmp_path, outdir, capsys):
    refused(*cli(capsys, "sample", GRAPH, "--checkpoint", tmp_path, "--out", outdir / "res"),
            r"checkpoint .* is a folder; pass --checkpoint PATH", outdir)
    refused(*cli(capsys, "sample", GRAPH, "--checkpoint", "/dev/null", "--out",
                 outdir / "res"), r"checkpoint '/dev/null' is not a regular file", outdir)
