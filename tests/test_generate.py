"""`generate`: sentence or graph -> folder of layouts + sheet (tiny untrained generator)."""
from __future__ import annotations

import json

import pytest
from app_helpers import tiny_generator

from pipeline.__main__ import main
from pipeline.errors import InputError
from pipeline.apps.generation import generate_to_dir
from pipeline.data.layout import load_layout
from pipeline.graph.scene_graph import load_scene_graph
from pipeline.graph.text import parse_text

TEXT = "A double bed with a nightstand on each side. A lamp is on each nightstand."


@pytest.fixture(scope="module")
def gen():
    return tiny_generator()


def test_generate_writes_graph_layouts_and_sheet(tmp_path, gen):
    parsed = parse_text(TEXT)
    out = tmp_path / "gen"
    result = generate_to_dir(parsed.graph, out, n=3, seed=0, text=TEXT, notes=parsed.notes,
                             generator=gen)
    names = sorted(p.name for p in out.iterdir())
    assert names == ["graph.json", "graph.txt", "layout_000.json", "layout_001.json",
                     "layout_002.json",
                     "sheet.png", "summary.json", "text.txt"]
    assert load_scene_graph(out / "graph.json") == parsed.graph
    lay = load_layout(out / "layout_001.json")
    assert lay.classes == [o.cls for o in parsed.graph.objects]
    assert lay.to_json() == result.layouts[1].to_json()
    assert "read as table_lamp" in (out / "text.txt").read_text()
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["relations_satisfied"]) == 3
    assert (out / "sheet.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # same seed, same layouts; another seed, others
    again = generate_to_dir(parsed.graph, tmp_path / "again", n=3, seed=0, generator=gen)
    assert again.layouts == result.layouts
    other = generate_to_dir(parsed.graph, tmp_path / "other", n=3, seed=1, generator=gen)
    assert other.layouts != result.layouts


def test_generate_refuses_bad_input_without_output(tmp_path, gen):
    graph = parse_text("A bed.").graph
    with pytest.raises(InputError, match="-n"):
        generate_to_dir(graph, tmp_path / "x", n=0, generator=gen)
    with pytest.raises(InputError, match="room-size"):
        generate_to_dir(graph, tmp_path / "x", n=1, room_size=(4, -1, 2), generator=gen)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("x")
    with pytest.raises(InputError, match="not empty"):
        generate_to_dir(graph, tmp_path / "full", n=1, generator=gen)
    assert not (tmp_path / "x").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["full"]


def test_cli_print_graph_and_errors(tmp_path, capsys):
    assert main(["generate", "--text", "A lamp is on the desk.", "--print-graph"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["relations"] == [[0, "on", 1]]
    assert [o["class"] for o in data["objects"]] == ["table_lamp", "desk"]
    assert main(["generate", "--text", "A purple desk.", "--print-graph"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "'purple'" in err and err.count("\n") == 1
    graph = tmp_path / "g.json"
    graph.write_text(json.dumps({"objects": ["desk", "chair"],
                                 "relations": [["chair", "in front of", "desk"]]}))
    assert main(["generate", "--graph", str(graph), "--print-graph"]) == 0
    assert json.loads(capsys.readouterr().out)["relations"] == [[1, "in front of", 0]]
    assert main(["generate", "--graph", str(graph), "--print-text"]) == 0
    assert capsys.readouterr().out == ("The room has a desk and a chair. The chair is in front "
                                       "of the desk.\n")
    assert main(["generate", "--graph", str(graph), "--out", str(tmp_path / "o"),
                 "--checkpoint", str(tmp_path / "missing.pt")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
