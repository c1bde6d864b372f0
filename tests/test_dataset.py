"""Dataset splits: caching, index stability, the stats file and the `data` command."""
from __future__ import annotations

import gzip
import json

import pytest

from pipeline.data import dataset, procedural
from pipeline.__main__ import main
from pipeline.errors import InputError
from pipeline.data.relations import AttributeCutoffs


def test_load_split_caches_and_extends(tmp_path):
    a = dataset.load_split("val", 12, cache_dir=tmp_path)
    assert len(a) == 12
    path = dataset.split_dir("val", cache_dir=tmp_path) / dataset.LAYOUTS_FILE
    assert path.is_file()
    header = json.loads(gzip.open(path, "rt").readline())
    assert header["count"] == 12 and header["generator"] == procedural.GENERATOR_VERSION
    b = dataset.load_split("val", 20, cache_dir=tmp_path)  # extends the cache
    assert b[:12] == a
    assert json.loads(gzip.open(path, "rt").readline())["count"] == 20
    fresh = dataset.load_split("val", 20, cache_dir=tmp_path / "other")
    assert fresh == b  # room i is the same whatever n and whoever made the cache
    assert dataset.load_split("val", 5, cache_dir=tmp_path) == a[:5]
    assert dataset.load_split("test", 5, cache_dir=tmp_path) != a[:5]  # splits differ
    assert not [p for p in path.parent.iterdir() if p.name.startswith(".")]  # no temp files


def test_room_i_is_generate_room_of_room_seed(tmp_path):
    rooms = dataset.load_split("test", 3, cache_dir=tmp_path)
    seed = dataset.SPLIT_SEEDS["test"]
    assert rooms[2] == procedural.generate_room(procedural.room_seed(seed, 2))


def test_stale_or_damaged_cache_is_regenerated(tmp_path):
    good = dataset.load_split("val", 6, cache_dir=tmp_path)
    path = dataset.split_dir("val", cache_dir=tmp_path) / dataset.LAYOUTS_FILE
    header, lines = dataset.read_layout_lines(path)
    header["generator"] = "an-older-generator"
    # another generator's rooms (here: shuffled) must not be served
    dataset.write_layout_lines(path, header, lines[::-1])
    assert dataset.load_split("val", 6, cache_dir=tmp_path) == good
    path.write_bytes(b"not gzip at all")
    assert dataset.load_split("val", 6, cache_dir=tmp_path) == good


def test_bad_arguments(tmp_path):
    with pytest.raises(InputError, match="split 'bogus'"):
        dataset.load_split("bogus", 3, cache_dir=tmp_path)
    with pytest.raises(InputError, match="n = 0"):
        dataset.load_split("val", 0, cache_dir=tmp_path)
    with pytest.raises(InputError, match="does not exist"):
        dataset.read_layouts(tmp_path / "missing.jsonl.gz")


def test_stats_and_cutoffs_of_a_small_training_split(tmp_path, monkeypatch):
    monkeypatch.setitem(dataset.SPLIT_SIZES, "train", 40)
    st = dataset.load_stats("train", cache_dir=tmp_path)
    assert st["count"] == 40 and st["split"] == "train"
    opr = st["objects_per_room"]
    assert 4 <= opr["min"] <= opr["mean"] <= opr["max"] <= 18
    assert sum(opr["histogram"].values()) == 40
    assert st["classes"]["double_bed"]["count"] > 0
    assert st["classes"]["nightstand"]["height_m"]["min"] >= 0.45
    rel = st["relations"]["training_graphs"]
    assert rel["counts"]["on"] > 0 and abs(sum(rel["fractions"].values()) - 1) < 0.01
    cut = dataset.attribute_cutoffs(cache_dir=tmp_path)
    assert isinstance(cut, AttributeCutoffs)
    lo, hi = cut.height["wardrobe"]
    assert 1.8 <= lo <= hi <= 2.45
    # a second call reads the file instead of recomputing
    stats_file = dataset.split_dir("train", cache_dir=tmp_path) / dataset.STATS_JSON
    stamp = stats_file.stat().st_mtime_ns
    assert dataset.load_stats("train", cache_dir=tmp_path)["count"] == 40
    assert stats_file.stat().st_mtime_ns == stamp


def test_data_command_writes_layouts_and_stats(tmp_path, capsys):
    out = tmp_path / "val40"
    assert main(["data", "--split", "val", "--n", "40", "--seed", "5", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "generated 40 rooms" in printed and "double_bed" in printed
    st = json.loads((out / "stats.json").read_text())
    assert st["count"] == 40 and st["seed"] == 5
    assert "attribute_cutoffs" in st and st["timing"]["generated_rooms"] == 40
    md = (out / "stats.md").read_text()
    assert "## Relations" in md and "| double_bed |" in md
    layouts = dataset.read_layouts(out / "layouts.jsonl.gz")
    assert len(layouts) == 40
    assert layouts[0] == procedural.generate_room(procedural.room_seed(5, 0))
    # asking again reuses the rooms; asking for fewer writes exactly that many
    assert main(["data", "--split", "val", "--n", "10", "--seed", "5", "--out", str(out)]) == 0
    assert "reused" in capsys.readouterr().out
    assert dataset.read_layouts(out / "layouts.jsonl.gz") == layouts[:10]


def test_data_command_rejects_bad_n(tmp_path, capsys):
    assert main(["data", "--split", "val", "--n", "0", "--out", str(tmp_path / "x")]) == 2
    assert "error:" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_parallel_stats_equal_in_process_stats():
    lines = procedural.generate_json_lines(77, 0, 30, workers=1)
    layouts = dataset.parse_layout_lines(lines)
    one = dataset.compute_stats(layouts, split="val", seed=77)
    many = dataset.compute_stats_from_lines(lines, split="val", seed=77, workers=2, chunk=10)
    assert one == many
