"""Sampling draws rooms big enough for the graph: LayoutGenerator.max_floor_occupancy."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import InputError
from pipeline.generator.sampling import LayoutGenerator
from pipeline.graph.scene_graph import SceneGraph

from test_sampling import tiny_data, tiny_run  # noqa: F401  (fixtures)

CROWDED = SceneGraph.from_json({
    "objects": ["double_bed", "nightstand", "table_lamp", "wardrobe:1", "wardrobe:2", "desk",
                "chair", "sofa", "rug", "pendant_lamp"],
    "relations": [["nightstand", "right touching", "double_bed"], ["table_lamp", "on", "nightstand"],
                  ["wardrobe:1", "left of", "double_bed"], ["chair", "in front of", "desk"]]})


def _generator(tiny_run, **kwargs):  # noqa: F811
    result, _, _ = tiny_run
    return LayoutGenerator.load(result.checkpoint_path, **kwargs)


def test_floor_footprint_counts_standing_furniture_at_median_sizes(tiny_run):  # noqa: F811
    gen = _generator(tiny_run)
    typical = gen.typical_sizes()
    # The lamp stands on the night stand, the rug lies under things, the pendant hangs.
    standing = ["double_bed", "nightstand", "wardrobe", "wardrobe", "desk", "chair", "sofa"]
    expected = sum(typical[c][0] * typical[c][1] for c in standing)
    assert gen.floor_footprint_m2(CROWDED) == pytest.approx(expected)


def test_rooms_too_small_for_the_graph_are_drawn_again(tiny_run):  # noqa: F811
    free = _generator(tiny_run, max_floor_occupancy=None)
    need = free.floor_footprint_m2(CROWDED)
    areas = (free.room_sizes[:, 0] * free.room_sizes[:, 1]).numpy()
    # A share between the smallest and the largest room's: some rooms fit, some do not.
    share = float(need / np.median(areas))
    gen = _generator(tiny_run, max_floor_occupancy=share)
    before = free._room_sizes(64, 3, None, CROWDED)
    after = gen._room_sizes(64, 3, None, CROWDED)
    assert any(b[0] * b[1] * share < need for b in before), "the test needs some small rooms"
    for b, a in zip(before, after):
        assert a[0] * a[1] * share >= need - 1e-9
        if b[0] * b[1] * share >= need:
            assert a == b  # a room that fits is kept as drawn
    assert gen._room_sizes(64, 3, None, CROWDED) == after  # same seed, same rooms
    # Without a graph, or with a room size given, nothing changes.
    assert gen._room_sizes(64, 3, None) == free._room_sizes(64, 3, None)
    assert gen._room_sizes(2, 3, (4.0, 3.5, 2.7), CROWDED) == [(4.0, 3.5, 2.7)] * 2


def test_a_graph_larger_than_every_room_gets_the_largest_rooms(tiny_run):  # noqa: F811
    gen = _generator(tiny_run, max_floor_occupancy=0.01)
    areas = sorted((gen.room_sizes[:, 0] * gen.room_sizes[:, 1]).tolist())
    drawn = gen._room_sizes(16, 0, None, CROWDED)
    assert min(r[0] * r[1] for r in drawn) >= areas[-max(1, len(areas) // 100)] - 1e-5


@pytest.mark.parametrize("value", [0, -0.1, 1.5, float("nan"), True, "0.4"])
def test_bad_max_floor_occupancy_is_refused(tiny_run, value):  # noqa: F811
    with pytest.raises(InputError, match="max_floor_occupancy"):
        _generator(tiny_run, max_floor_occupancy=value)


def test_a_given_room_too_small_for_the_graph_gets_a_warning(tiny_run):  # noqa: F811
    gen = _generator(tiny_run)
    need = gen.floor_footprint_m2(CROWDED)
    small, roomy = (2.0, need / 2.0 / 0.5, 2.6), (2.0, need / 2.0 / 0.4, 2.6)  # 50 % and 40 %
    assert gen.floor_share(CROWDED, small) == pytest.approx(0.5)
    message = gen.room_warning(CROWDED, small)
    assert "covers 50% of the floor" in message and "45%" in message
    assert f"{need / 0.45:.1f} m^2" in message and "\n" not in message
    assert gen.room_warning(CROWDED, roomy) is None
    assert _generator(tiny_run, max_floor_occupancy=None).room_warning(CROWDED, small) is None
    with pytest.raises(InputError, match="room_size"):
        gen.room_warning(CROWDED, (2.0, -1.0, 2.6))


def test_the_cli_prints_the_room_warning_and_records_it(tiny_run, tmp_path, capsys):  # noqa: F811
    import json

    from pipeline.__main__ import main

    result, _, _ = tiny_run
    graph = tmp_path / "crowded.json"
    graph.write_text(json.dumps(CROWDED.to_json()))
    args = ["generate", "--graph", str(graph), "-n", "1", "--checkpoint",
            str(result.checkpoint_path), "--room-size", "2.0", "2.0", "2.6"]
    assert main(args + ["--out", str(tmp_path / "small")]) == 0
    err = capsys.readouterr().err
    assert err.count("warning: the room 2 x 2 m is small for this graph") == 1
    summary = json.loads((tmp_path / "small" / "summary.json").read_text())
    assert summary["room_warning"].startswith("the room 2 x 2 m is small")
    assert main(args[:-3] + ["9.0", "9.0", "2.6", "--out", str(tmp_path / "big")]) == 0
    assert "warning" not in capsys.readouterr().err
    summary = json.loads((tmp_path / "big" / "summary.json").read_text())
    assert summary["room_warning"] is None


def test_an_exemplar_in_its_own_room_gets_no_room_warning(tiny_run, tmp_path):  # noqa: F811
    """The example's room holds the example's furniture, whatever the share at median sizes;
    a smaller room the user gives is checked."""
    import warnings

    from pipeline.apps.exemplar import exemplar_graph, run_exemplar
    from pipeline.data.layout import Layout
    from pipeline.errors import InputWarning
    from pipeline.resources import shipped

    # A limit so low that the example's own room is over it: only the given room is checked.
    gen = _generator(tiny_run, max_floor_occupancy=0.05)
    example = shipped("layouts", "bedroom_13.json")
    own = Layout.from_json(__import__("json").loads(example.read_text())).room_size
    assert gen.room_warning(exemplar_graph(example).graph, own) is not None
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        _, result = run_exemplar(example, tmp_path / "own", n=1, generator=gen)
    assert result.room_warning is None and tuple(result.layouts[0].room_size) == tuple(own)
    with pytest.warns(InputWarning, match="is small for this graph"):
        _, result = run_exemplar(example, tmp_path / "small", n=1, generator=gen,
                                 room_size=(2.0, 2.0, 2.6))
    assert result.room_warning is not None
