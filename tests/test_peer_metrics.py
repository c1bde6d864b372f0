"""Peer metrics (out of bounds, walkable rate, CKL, constraint accuracy) on hand-computed
cases, and `sln evaluate --layouts A --graphs G` on another system's (hand-made) layouts."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pipeline.__main__ import main
from pipeline.data import importers
from pipeline.data.layout import Layout, LayoutObject
from pipeline.eval import peer_metrics as pm
from pipeline.graph.scene_graph import GraphObject, SceneGraph


def test_out_of_bounds_by_hand():
    boxes = np.array([[0, 0, 0, 1, 1, 1],            # inside
                      [2.5, 0, 0, 3.2, 1, 1],        # 0.2 m past x = 3
                      [2.0, 0.5, 0, 2.9, 0.9, 1.0]])  # turned 90 deg: x 2.25..2.65, inside
    out = pm.out_of_bounds(boxes, np.array([0, 0, 6]), (3.0, 3.0, 2.5))
    assert out.tolist() == [False, True, False]


def test_free_floor_and_walkable_rate_by_hand():
    # A 2 m x 1 m room, 0.05 m grid: 40 x 20 cells. A wardrobe standing across the middle
    # (x 0.9..1.1, full depth) cuts the floor in two halves; a rug and a ceiling lamp block
    # nothing.
    boxes = np.array([[0.9, 0.0, 0.0, 1.1, 1.0, 2.0],
                      [0.0, 0.0, 0.0, 2.0, 1.0, 0.01],
                      [0.2, 0.2, 2.3, 0.5, 0.5, 2.5]])
    free = pm.free_floor(boxes, np.zeros(3, int), ["wardrobe", "rug", "ceiling_lamp"],
                         (2.0, 1.0, 2.6))
    assert free.shape == (20, 40) and (~free).sum() == 4 * 20  # columns 18..21 blocked
    # Agent radius 0.1 m = 2 cells: eroding removes 2 cells next to every wall and the wardrobe.
    # Left part: columns 0..17 -> 2..15 (14 wide), rows 2..17 (16 high); right part the same.
    rate, eroded, largest = pm.walkable_rate(free, 0.05, 0.1)
    assert eroded.sum() == 2 * 14 * 16 and largest.sum() == 14 * 16
    assert rate == pytest.approx(0.5)
    # Move the wardrobe to leave a 0.5 m gap at the back: one region, rate 1.
    boxes[0, 4] = 0.5
    free = pm.free_floor(boxes, np.zeros(3, int), ["wardrobe", "rug", "ceiling_lamp"],
                         (2.0, 1.0, 2.6))
    assert pm.walkable_rate(free, 0.05, 0.1)[0] == 1.0
    # An agent wider than the gap (0.3 m radius: needs 0.6 m) no longer passes: two regions.
    rate, eroded, largest = pm.walkable_rate(free, 0.05, 0.3)
    assert 0 < rate < 1
    assert pm.walkable_rate(np.zeros((4, 4), bool))[0] == 0.0


def test_ckl_by_hand():
    # reference a:b = 1:1, evaluated 3:1 -> 0.5 ln(0.5/0.75) + 0.5 ln(0.5/0.25)
    want = 0.5 * math.log(0.5 / 0.75) + 0.5 * math.log(2.0)
    got = pm.ckl({"sofa": 3, "desk": 1}, {"sofa": 2, "desk": 2})
    assert got == pytest.approx(want, abs=1e-5)
    assert pm.ckl({"sofa": 1}, {"sofa": 5}) == pytest.approx(0.0, abs=1e-9)
    assert pm.ckl({"sofa": 1}, {"desk": 1}) > 10  # a class never produced costs ~ln(1/eps)
    assert math.isnan(pm.ckl({}, {"desk": 1}))


def test_constraint_accuracy_by_hand():
    # a (0) left of b (1), c (2) behind b; b is larger and taller than a; c is close to b.
    ref = np.array([[0.0, 0.0, 0.0, 0.5, 0.5, 0.5],
                    [2.0, 0.0, 0.0, 3.0, 1.0, 1.0],
                    [2.0, 1.2, 0.0, 3.0, 2.0, 0.95]])
    graph = SceneGraph((GraphObject("nightstand"), GraphObject("desk"), GraphObject("cabinet")),
                       ((0, "left of", 1), (2, "behind", 1)))
    got = pm.constraint_accuracy(graph, ref, np.zeros(3, int), ref, np.zeros(3, int))
    # pairs (0,1): volumes 0.125 vs 1 (larger: counted), heights 0.5 vs 1 (counted), gap
    # 1.5 m (not close); (1,2): volumes 1 vs 0.76 (ratio 1.3: counted), heights 1 vs 0.95
    # (< 0.1 m: not counted), gap 0.2 m (close: counted)
    assert got == {"left/right": (1, 1), "front/behind": (1, 1), "smaller/larger": (2, 2),
                   "taller/shorter": (1, 1), "close-by": (1, 1)}
    # a proposal that swaps a and b's sizes, puts a right of b and c far away
    prop = np.array([[4.0, 0.0, 0.0, 5.0, 1.0, 1.0],
                     [2.0, 0.0, 0.0, 2.5, 0.5, 0.5],
                     [2.0, 3.0, 0.0, 3.0, 3.8, 0.95]])
    got = pm.constraint_accuracy(graph, prop, np.zeros(3, int), ref, np.zeros(3, int))
    assert got["left/right"] == (0, 1) and got["smaller/larger"][0] == 0
    assert got["taller/shorter"] == (0, 1) and got["close-by"] == (0, 1)
    assert pm.constraint_accuracy(graph, prop, np.zeros(3, int))["close-by"] == (0, 0)


ROOM = Layout((4.0, 3.0, 2.8), (
    LayoutObject("double_bed", (1.0, 1.0, 0.0, 2.6, 3.0, 0.5), 0),
    LayoutObject("nightstand", (0.4, 2.5, 0.0, 0.9, 2.9, 0.55), 0),
    LayoutObject("wardrobe", (3.0, 0.2, 0.0, 3.6, 1.4, 2.2), 6),
))


def test_evaluate_another_systems_layouts(tmp_path, capsys):
    from pipeline.data.relations import full_scene_graph

    src, graphs, ref = tmp_path / "lgpt", tmp_path / "graphs", tmp_path / "ref"
    for d in (src, graphs, ref):
        d.mkdir()
    graph = full_scene_graph(ROOM)
    (graphs / "r0.json").write_text(json.dumps(graph.to_json()))
    (ref / "r0.json").write_text(json.dumps(ROOM.to_json()))
    # the other system put the nightstand on the right of the bed
    moved = Layout(ROOM.room_size, (ROOM.objects[0], LayoutObject(
        "nightstand", (2.7, 2.5, 0.0, 3.2, 2.9, 0.55), 0), ROOM.objects[2]))
    (src / "r0.json").write_text(json.dumps({"query_id": "r0",
                                             **importers.layout_to_layoutgpt(moved)}))
    assert main(["import", "--from", "layoutgpt", str(src), "--out", str(tmp_path / "imp")]) == 0
    out = tmp_path / "res"
    assert main(["evaluate", "--layouts", str(tmp_path / "imp"), "--graphs", str(graphs),
                 "--ckl-reference", str(ref), "--samples", "2", "--out", str(out)]) == 0
    data = json.loads((out / "results.json").read_text())
    (row,) = data["rows"]
    assert row["name"] == "layouts" and row["num_graphs"] == 1
    assert 0 < row["accuracy"] < 1 and row["l1"] is None
    peer = row["plausibility"]["peer"]
    assert peer["out_of_bounds"] == 0 and peer["ckl"] == pytest.approx(0, abs=1e-6)
    assert peer["constraint_counts"]["smaller/larger"]["total"] == 0  # no reference boxes
    assert peer["constraint_accuracy"]["left/right"] < 1
    assert row["plausibility"]["raw"] == row["plausibility"]["delivered"]
    assert "Peer metrics" in (out / "results.md").read_text()
    capsys.readouterr()
    # a graph folder without the layout's name: one line, exit 2
    (graphs / "r0.json").rename(graphs / "other.json")
    assert main(["evaluate", "--layouts", str(tmp_path / "imp"), "--graphs", str(graphs),
                 "--ckl-reference", str(ref), "--out", str(tmp_path / "res2")]) == 2
    err = capsys.readouterr().err
    assert "matched to layouts by file name" in err and len(err.strip().splitlines()) == 1


def test_graphs_alone_is_deprecated_but_works(tmp_path, capsys):
    d = tmp_path / "lay"
    d.mkdir()
    (d / "r0.json").write_text(json.dumps(ROOM.to_json()))
    assert main(["evaluate", "--graphs", str(d), "--methods", "Ground truth", "--samples", "2",
                 "--ckl-reference", str(d), "--no-attributes", "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    assert sum("deprecated" in line for line in err.splitlines()) == 1
    row = json.loads((tmp_path / "o" / "results.json").read_text())["rows"][0]
    assert row["name"] == "Ground truth" and row["plausibility"]["peer"]["ckl"] == \
        pytest.approx(0, abs=1e-6)
    assert row["plausibility"]["peer"]["constraint_accuracy"]["left/right"] in (1.0, None)
