"""sln import: ATISS and LayoutGPT converters, on hand-made fixtures (docs/import.md)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.__main__ import main
from pipeline.data import importers
from pipeline.data.front3d import ATISS_BEDROOM_CLASSES
from pipeline.data.layout import Layout, LayoutObject
from pipeline.errors import InputError

ROOM = Layout((4.0, 3.0, 2.8), (
    LayoutObject("double_bed", (1.0, 1.0, 0.0, 2.6, 3.0, 0.5), 0),
    LayoutObject("nightstand", (0.4, 2.5, 0.0, 0.9, 2.9, 0.55), 0),
    LayoutObject("wardrobe", (3.0, 0.2, 0.0, 3.6, 1.4, 2.2), 6),  # 90 degrees
    LayoutObject("desk", (0.6, 0.4, 0.0, 1.6, 1.0, 0.75), 21),  # 315 degrees
))


def _same(a: Layout, b: Layout):
    assert a.room_size == pytest.approx(b.room_size, abs=1e-6)
    assert a.classes == b.classes
    np.testing.assert_allclose(a.boxes, b.boxes, atol=1e-6)
    assert a.angle_bins.tolist() == b.angle_bins.tolist()


def test_layoutgpt_hand_checked_object():
    # A bed 2.0 m long (its own x), 1.6 m wide (its own z), 0.5 m high, centre 150 cm from the
    # min-x wall and 100 cm from the min-z wall, centre 25 cm up, turned 90 degrees, in a
    # 300 x 400 x 280 cm room: X = 1.5, Y = 4.0 - 1.0 = 3.0, Z = 0.25; the box is its
    # unrotated extent and the bin 90 / 15 = 6.
    scene = {"room_size": [300, 400, 280], "object_list": [
        ["double bed", {"length": 200, "width": 160, "height": 50, "left": 150, "top": 100,
                        "depth": 25, "orientation": 90}]]}
    got = importers.layoutgpt_scene(scene, "bed")
    lay = got.layout
    assert lay.room_size == pytest.approx((3.0, 4.0, 2.8))
    assert lay.classes == ["double_bed"]
    np.testing.assert_allclose(lay.boxes[0], [0.5, 2.2, 0.0, 2.5, 3.8, 0.5], atol=1e-9)
    assert lay.angle_bins.tolist() == [6]
    assert got.room_from == "source" and got.moved_inside == 0 and got.dropped == {}


def test_layoutgpt_round_trip_and_room_from_objects():
    _same(importers.layoutgpt_scene(importers.layout_to_layoutgpt(ROOM), "r").layout, ROOM)
    scene = importers.layout_to_layoutgpt(ROOM)
    del scene["room_size"]
    got = importers.layoutgpt_scene(scene, "r")
    assert got.room_from == "objects"
    # the objects' rotated footprints span x 0.4 (nightstand) .. 3.9 (wardrobe turned 90
    # degrees: 3.3 +- 0.6); the bounds become the room, origin at their min corner
    assert got.layout.room_size[0] == pytest.approx(3.5)
    np.testing.assert_allclose(got.layout.boxes[1, [0, 3]], [0.0, 0.5], atol=1e-9)
    assert got.layout.room_size[2] == pytest.approx(2.8)


def test_atiss_hand_checked_object(tmp_path):
    # Floor x in [-2, 2], z in [-1.5, 1.5], centroid 0; an object centred at (1.0, 0.4, -0.5),
    # half extents (0.5, 0.4, 0.3), angle pi/2 about +y: X = 1 - (-2) = 3.0,
    # Y = max z - z = 1.5 + 0.5 = 2.0, Z = 0.4; width 1.0, depth 0.6, height 0.8; bin 6.
    labels = np.eye(len(ATISS_BEDROOM_CLASSES))[[ATISS_BEDROOM_CLASSES.index("wardrobe")]]
    np.savez(tmp_path / "boxes.npz", class_labels=labels, translations=[[1.0, 0.4, -0.5]],
             sizes=[[0.5, 0.4, 0.3]], angles=[[np.pi / 2]],
             floor_plan_vertices=[[-2, 0, -1.5], [2, 0, -1.5], [2, 0, 1.5], [-2, 0, 1.5]],
             floor_plan_centroid=[0.0, 0.0, 0.0])
    (scene,) = importers.import_atiss(tmp_path / "boxes.npz")
    assert scene.layout.room_size == pytest.approx((4.0, 3.0, 2.8))
    np.testing.assert_allclose(scene.layout.boxes[0], [2.5, 1.7, 0.0, 3.5, 2.3, 0.8], atol=1e-9)
    assert scene.layout.angle_bins.tolist() == [6]
    assert scene.room_from == "source"


def test_atiss_round_trip_synonyms_and_no_floor_plan(tmp_path):
    (tmp_path / "a").mkdir()
    np.savez(tmp_path / "a" / "boxes.npz", **importers.layout_to_atiss(ROOM))
    (scene,) = importers.import_atiss(tmp_path / "a")
    _same(scene.layout, ROOM)
    # A living-room class list: names mapped by the synonym table, the rest dropped + counted.
    labels = ["dining_chair", "lazy_sofa", "wine_cabinet", "hanging_spaceship", "start", "end"]
    rows = [0, 1, 3, 3, 2, 4]
    arr = {"class_labels": np.eye(6)[rows],
           "translations": [[0, .4, 0], [1.5, .4, 0], [3, .5, 0], [3, .5, 1], [-1, .6, 1],
                            [0, 0, 0]],
           "sizes": [[.25, .4, .25], [1, .4, .45], [.3, .5, .3], [.3, .5, .3], [.5, .6, .3],
                     [.1, .1, .1]],
           "angles": [[0], [np.pi], [0], [0], [np.pi / 2], [0]]}
    np.savez(tmp_path / "gen.npz", **arr)  # a generator's output: no floor plan
    (scene,) = importers.import_atiss(tmp_path / "gen.npz", class_labels=labels)
    assert scene.layout.classes == ["chair", "sofa", "cabinet"]
    assert scene.dropped == {"hanging_spaceship": 2}
    assert scene.room_from == "objects"
    # room = bounds of the footprints: x from -1 - 0.3 (turned cabinet) to 1.5 + 1 = 2.5
    assert scene.layout.room_size[0] == pytest.approx(3.8)
    assert scene.layout.boxes[:, 2].min() == pytest.approx(0.0)


def test_cli_import_writes_layouts_and_report(tmp_path, capsys):
    src = tmp_path / "lgpt.json"
    scenes = [dict(importers.layout_to_layoutgpt(ROOM), query_id="room 1"),
              {"object_list": [["spaceship", {k: 50 for k in importers.LAYOUTGPT_FIELDS}]]}]
    scenes[0]["object_list"].append(["Night-Stand", scenes[0]["object_list"][1][1]])
    scenes[0]["object_list"].append(["hoverboard", scenes[0]["object_list"][1][1]])
    src.write_text(json.dumps(scenes))
    out = tmp_path / "out"
    assert main(["import", "--from", "layoutgpt", str(src), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "hoverboard x1" in err and "spaceship x1" in err and "lgpt_1" in err
    report = json.loads((out / "import_report.json").read_text())
    assert report["dropped_by_class"] == {"hoverboard": 1, "spaceship": 1}
    assert report["scenes"] == 1 and report["per_scene"][0]["name"] == "room_1"
    lay = Layout.from_json(json.loads((out / "room_1.json").read_text()))
    assert lay.classes == ROOM.classes + ["nightstand"]
    # bad input: one line, exit 2, nothing written
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"object_list": [["bed", {"length": 100}]]}))
    assert main(["import", "--from", "layoutgpt", str(bad), "--out", str(tmp_path / "o2")]) == 2
    assert "lacks" in capsys.readouterr().err
    assert not (tmp_path / "o2").exists()
    assert main(["import", "--from", "atiss", str(tmp_path / "none"), "--out",
                 str(tmp_path / "o3")]) == 2
    assert not (tmp_path / "o3").exists()


def test_unknown_everything_is_an_error(tmp_path):
    src = tmp_path / "x.json"
    src.write_text(json.dumps({"object_list": [["ufo", {k: 10 for k in
                                                        importers.LAYOUTGPT_FIELDS}]]}))
    with pytest.raises(InputError, match="synonym"):
        importers.import_layoutgpt(src)


def test_imported_layouts_become_refinement_targets(tmp_path, mitsuba_variant):
    """sln render and make_targets --layouts take what sln import writes (bench.refine
    --targets reads the folder's *.exr)."""
    from pipeline.render.exr import read_target

    src = tmp_path / "scene.json"
    src.write_text(json.dumps(dict(importers.layout_to_layoutgpt(ROOM), query_id="r0")))
    imp = tmp_path / "imp"
    assert main(["import", "--from", "layoutgpt", str(src), "--out", str(imp)]) == 0
    assert main(["render", str(imp / "r0.json"), "-o", str(tmp_path / "one.exr"),
                 "--resolution", "16", "--spp", "1", "--variant", mitsuba_variant]) == 0
    out = tmp_path / "targets"
    assert main(["make_targets", "--layouts", str(imp), "--out", str(out), "--resolution", "16",
                 "--spp", "1", "--variant", mitsuba_variant]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["r0.exr"]
    target = read_target(out / "r0.exr")
    _same(target.layout, ROOM)
    assert [o.cls for o in target.graph.objects] == ROOM.classes
    # a bad layout folder: exit 2, no output folder
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "x.json").write_text("{}")
    assert main(["make_targets", "--layouts", str(tmp_path / "bad"), "--out",
                 str(tmp_path / "t2"), "--variant", mitsuba_variant]) == 2
    assert not (tmp_path / "t2").exists()


LAYOUTGPT_EXCERPT = Path(__file__).parent / "fixtures" / "layoutgpt_gpt4_bedroom_excerpt.json"


def test_layoutgpt_real_file_room_from_prompt_and_too_large():
    """Two entries of LayoutGPT's own GPT-4 output (tests/fixtures/README.md): no room_size
    key, the room only in the prompt ("Room Size: max length 270px, max width 252px"), px =
    the objects' centimetres; an object larger than its room is dropped and counted."""
    scenes, empty = importers.import_layoutgpt(LAYOUTGPT_EXCERPT)
    assert empty == []
    first, second = scenes
    assert first.name == "52e1f54c-3d9b-4d69-bebc-decfdc950f7c_Bedroom-803"
    assert first.room_from == "prompt"
    assert first.layout.room_size == pytest.approx((2.70, 2.52, 2.8))
    # floor_lamp is not ours: the synonym table makes it a table_lamp
    assert first.layout.classes == ["double_bed", "wardrobe", "nightstand", "nightstand",
                                    "pendant_lamp", "table_lamp"]
    # bed: length 170 along x, width 130 along z, centre (left 129, top 111), 28 cm up,
    # height 57: X 0.44..2.14, Y = 2.52 - 1.11 -+ 0.65, Z -0.005..0.565 lifted onto the floor
    np.testing.assert_allclose(first.layout.boxes[0], [0.44, 0.76, 0.0, 2.14, 2.06, 0.57],
                               atol=1e-9)
    # wardrobe at -90 degrees: its 45 cm depth lies along X (2.175..2.625 in a 2.70 m room)
    assert first.layout.angle_bins[1] == 18
    np.testing.assert_allclose(first.layout.boxes[1], [1.765, 1.485, 0.0, 3.035, 1.935, 1.52],
                               atol=1e-9)
    # the first nightstand (top 14, width 40) leaves the room by 6 cm along Y: moved inside
    assert first.moved_inside == 1
    np.testing.assert_allclose(first.layout.boxes[2, [1, 4]], [2.12, 2.52], atol=1e-9)
    assert first.too_large == {} and first.dropped == {}
    # 271 x 162 cm room; the single bed turned 180 degrees is 173 cm along Y: cannot fit
    assert second.room_from == "prompt"
    assert second.layout.room_size[:2] == pytest.approx((2.71, 1.62))
    assert second.too_large == {"single_bed": 1}
    assert second.layout.classes == ["nightstand", "wardrobe", "table_lamp", "pendant_lamp"]
    assert second.moved_inside == 1  # the wardrobe, 7.5 cm through two walls
    report = importers.import_report("layoutgpt", str(LAYOUTGPT_EXCERPT), scenes, empty)
    assert report["too_large_objects"] == 1 and report["too_large_by_class"] == {"single_bed": 1}
    assert report["moved_inside"] == 2
    assert [s["room_from"] for s in report["per_scene"]] == ["prompt", "prompt"]


def test_layoutgpt_prompt_unit_must_match():
    scene = {"prompt": "Condition:\nRoom Type: bedroom\nRoom Size: max length 2.70m, max "
                       "width 2.52m\n",
             "object_list": [["nightstand", {"length": 40, "width": 40, "height": 50,
                                             "left": 50, "top": 50, "depth": 25,
                                             "orientation": 0}]]}
    with pytest.raises(InputError, match="--unit m"):
        importers.layoutgpt_scene(scene, "s")
    got = importers.layoutgpt_scene(
        {**scene, "object_list": [["nightstand", {k: v / 100 for k, v in
                                                  scene["object_list"][0][1].items()}]]},
        "s", unit="m")
    assert got.room_from == "prompt" and got.layout.room_size[:2] == pytest.approx((2.7, 2.52))
