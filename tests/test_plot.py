"""Top-down plots: PNG output, one patch per object, no global matplotlib state."""
from __future__ import annotations

import json

import matplotlib
import pytest

from pipeline.__main__ import main
from pipeline.errors import InputError
from pipeline.data.layout import Layout
from pipeline.render.plot import CLASS_COLOURS, plot_layout, save_layout_sheet
from pipeline.data.procedural import generate_room
from pipeline.graph import vocab

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_every_class_has_its_own_colour():
    assert set(CLASS_COLOURS) == set(vocab.OBJECT_CLASSES[1:])
    assert len(set(CLASS_COLOURS.values())) == len(CLASS_COLOURS)


def test_plot_layout_draws_room_objects_ticks_and_legend():
    layout = generate_room(11)
    ax = plot_layout(layout, title="room 11")
    assert ax.get_title() == "room 11"
    assert len(ax.patches) == layout.num_objects + 1  # objects + room outline
    ticks = [o for o in layout.objects if o.cls not in ("rug", "ceiling_lamp", "pendant_lamp")]
    assert len(ax.lines) == len(ticks)  # one front tick per object that has a front
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert sorted(legend) == sorted(set(layout.classes))


def test_front_tick_points_the_way_the_object_faces():
    # a chair facing +X (bin 6): its tick starts on the +X edge and goes further +X
    layout = Layout.from_arrays(
        (3.0, 3.0, 2.6), ["chair"], [[1.0, 1.0, 0.0, 1.5, 1.6, 0.9]], [6])
    ax = plot_layout(layout)
    (x0, x1), (y0, y1) = ax.lines[0].get_xdata(), ax.lines[0].get_ydata()
    assert x0 == pytest.approx(1.55) and x1 > x0 and y0 == pytest.approx(1.3) == y1


def test_sheet_png_and_no_backend_change(tmp_path):
    before = matplotlib.get_backend()
    path = save_layout_sheet([generate_room(i) for i in range(3)], tmp_path / "sub" / "s.png",
                             titles=["a", "b", "c"], ncols=2)
    assert path.read_bytes()[:8] == PNG_MAGIC
    assert matplotlib.get_backend() == before
    assert [p.name for p in path.parent.iterdir()] == ["s.png"]  # no temp file left
    with pytest.raises(InputError, match="no layouts"):
        save_layout_sheet([], tmp_path / "e.png")
    with pytest.raises(InputError, match="titles"):
        save_layout_sheet([generate_room(1)], tmp_path / "e.png", titles=["a", "b"])


def test_plot_command(tmp_path, capsys):
    src = tmp_path / "room.json"
    src.write_text(json.dumps(generate_room(5).to_json()))
    out = tmp_path / "room.png"
    assert main(["plot", str(src), "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == PNG_MAGIC
    assert main(["plot", str(src), "-o", str(tmp_path / "room.jpg")]) == 2
    assert main(["plot", str(tmp_path / "missing.json"), "-o", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err
