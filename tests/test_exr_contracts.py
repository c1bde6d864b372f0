"""Pins for pipeline.render.exr beyond tests/test_exr.py: every user-facing error message of
TargetImage and read_target in full, the validation boundaries (depth 0 and 1000 m accepted,
below 0 and above 1000 m refused; labels 0..C-1, instances 0..O; room sides in (0, 1000] m; the
1e-4 tolerances of the layout's room size and of worldToCamera), what TargetImage stores (the
documented dtypes, read-only arrays, a tuple of floats, a JSON copy of the vocabulary), the
header write_target writes (the exact attribute set, the documented format string and comment,
ZIP scanline), and the code paths no other test walks: TargetImage.from_views, half-float depth,
a missing worldToCamera, subsampled channels, a file that is a device, a name too long, string
attributes handed back as bytes (older OpenEXR bindings) and OpenEXR's own printed reason for a
corrupt file."""
from __future__ import annotations

import json
import os
import types
from pathlib import Path

import numpy as np
import pytest
from conftest import require_module

from pipeline.data.layout import Layout, LayoutObject
from pipeline.errors import InputError
from pipeline.graph import vocab
from pipeline.graph.scene_graph import GraphObject, SceneGraph
from pipeline.render.camera import Camera
from pipeline.render.exr import TargetImage, read_target, write_target

OpenEXR = require_module("OpenEXR")

W, H = 4, 2  # not square: a swapped width and height shows in the messages
ROOM = (4.0, 3.0, 2.5)
CAMERA = Camera.for_room(ROOM, W, height=H)
GRAPH = SceneGraph((GraphObject("double_bed"), GraphObject("nightstand")), ())
ABC = {"object_classes": ["a", "b", "c"]}  # a 3-class vocabulary: labels 0..2
N = len(vocab.OBJECT_CLASSES)
BED = vocab.CLASS_INDEX["double_bed"]
LAYOUT = Layout(ROOM, (LayoutObject("double_bed", (1.0, 1.0, 0.0, 2.5, 3.0, 1.0), 0),
                       LayoutObject("nightstand", (0.3, 2.4, 0.0, 0.8, 2.9, 0.5), 0)))
RAW_ONLY = ("channels", "dataWindow", "displayWindow", "lineOrder", "pixelAspectRatio",
            "screenWindowCenter", "screenWindowWidth")


def _raises(exc_type, message, fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` raises ``exc_type`` whose text is exactly ``message``."""
    with pytest.raises(exc_type) as info:
        fn(*args, **kwargs)
    assert str(info.value) == message


def _target(**changes) -> TargetImage:
    """A valid 4 x 2 target (all 2 m, room shell, no instances), with ``changes`` applied."""
    kwargs = dict(depth=np.full((H, W), 2.0), labels=np.zeros((H, W), int),
                  instances=np.zeros((H, W), int), camera=CAMERA,
                  vocabulary=vocab.vocabulary_dict(), graph=GRAPH, room_size=ROOM, layout=None)
    kwargs.update(changes)
    return TargetImage(**kwargs)


def _good_file(tmp_path, **changes) -> Path:
    labels = np.array([[0, BED, 0, BED], [0, 0, BED, 0]])
    instances = (labels == BED).astype(int)
    return write_target(tmp_path / "good.exr",
                        _target(labels=labels, instances=instances, **changes))


def _rewritten(tmp_path, edit, **changes) -> Path:
    """The good file read raw, ``edit(header, channels)`` applied, written again as bad.exr."""
    with OpenEXR.File(str(_good_file(tmp_path, **changes)), separate_channels=True) as f:
        header = {k: v for k, v in f.header().items() if k not in RAW_ONLY}
        channels = {k: c.pixels.copy() for k, c in f.channels().items()}
    edit(header, channels)
    bad = tmp_path / "bad.exr"
    with OpenEXR.File(header, channels) as f:
        f.write(str(bad))
    return bad


def _where(path) -> str:
    return f"target {str(path)!r}"


# ======================================================================= TargetImage checks
@pytest.mark.parametrize("member, value, shown", [
    ("depth", np.zeros((2, 3)), "(3, 2)"),          # 2-D: shown as W x H
    ("labels", np.zeros((4, 2), int), "(2, 4)"),
    ("instances", np.zeros((2, 4, 1), int), "(2, 4, 1)"),  # not 2-D: the numpy shape as is
])
def test_size_mismatch_names_the_member_and_both_sizes(member, value, shown):
    _raises(InputError, f"target: {member} is {shown} (W x H) but the camera is 4 x 2; they "
            "must match", _target, **{member: value})


def test_non_finite_depth_counts_the_pixels_and_names_the_first():
    depth = np.full((H, W), 2.0)
    depth[0, 1] = np.nan
    depth[1, 3] = np.inf
    _raises(InputError, "target: depth has 2 NaN/inf pixel(s), first at row 0, column 1; every "
            "pixel needs a finite distance", _target, depth=depth)


def test_zero_depth_is_accepted_and_negative_depth_refused():
    """The format says Z >= 0: 0 and 0.5 m pass, -0.5 m (after them) is the one named."""
    ok = np.array([[0.0, 0.5, 2.0, 2.0], [2.0, 2.0, 2.0, 2.0]])
    assert _target(depth=ok).depth[0, 0] == 0.0
    bad = ok.copy()
    bad[1, 2] = -0.5
    _raises(InputError, "target: depth is negative (-0.5) at row 1, column 2", _target, depth=bad)


def test_depth_of_exactly_1000_m_is_accepted_and_more_refused():
    depth = np.full((H, W), 2.0)
    depth[0, 0] = 1000.0  # the limit itself: accepted
    assert _target(depth=depth).depth.max() == 1000.0
    depth[1, 1] = 1000.5  # exact in float32
    _raises(InputError, "target: depth 1000.5 m at row 1, column 1 exceeds the limit of 1000 m",
            _target, depth=depth)


@pytest.mark.parametrize("vocabulary", [{}, {"object_classes": []}])
def test_vocabulary_without_classes_is_refused(vocabulary):
    _raises(InputError, "target: vocabulary has no 'object_classes'", _target,
            vocabulary=vocabulary)


def test_a_one_class_vocabulary_is_enough():
    assert _target(vocabulary={"object_classes": ["shell"]}).vocabulary == {
        "object_classes": ["shell"]}


def test_labels_0_to_classes_minus_1_are_accepted():
    labels = np.array([[0, 1, 2, 2], [0, 0, 1, 0]])
    np.testing.assert_array_equal(_target(vocabulary=ABC, labels=labels).labels, labels)


@pytest.mark.parametrize("value, where", [(3, (1, 2)), (-1, (0, 3))])
def test_label_outside_the_vocabulary_is_named_with_its_pixel(value, where):
    labels = np.array([[0, 1, 2, 2], [0, 0, 1, 0]])
    labels[where] = value
    _raises(InputError, f"target: label {value} at row {where[0]}, column {where[1]} is outside "
            "the vocabulary (0..2)", _target, vocabulary=ABC, labels=labels)


def test_instance_ids_0_to_objects_are_accepted_and_more_refused():
    ok = np.array([[0, 1, 2, 2], [0, 0, 1, 0]])  # 2 graph objects: ids 0..2
    np.testing.assert_array_equal(_target(instances=ok).instances, ok)
    bad = ok.copy()
    bad[1, 3] = 3
    _raises(InputError, "target: instance ids must be 0..2 (object index + 1 for the 2 graph "
            "objects), found 3", _target, instances=bad)


def test_negative_instance_id_is_refused_naming_it():
    bad = np.array([[0, 1, 2, 2], [0, -1, 1, 0]])  # -1 is the bad id (2 is a valid one)
    _raises(InputError, "target: instance ids must be 0..2 (object index + 1 for the 2 graph "
            "objects), found -1", _target, instances=bad)


def test_no_instances_is_none():
    assert _target(instances=None).instances is None


@pytest.mark.parametrize("room_size, shown", [
    (None, "None"),                            # not iterable
    (("a", "b", "c"), "('a', 'b', 'c')"),      # not numbers
    ((4.0, 3.0), "(4.0, 3.0)"),                # two numbers, all fine otherwise
    ((4.0, 0.0, 2.5), "(4.0, 0.0, 2.5)"),      # not positive
    ((4.0, -1.0, 2.5), "(4.0, -1.0, 2.5)"),
    ((4.0, float("nan"), 2.5), "(4.0, nan, 2.5)"),
    ((4.0, 3.0, 1000.001), "(4.0, 3.0, 1000.001)"),
])
def test_bad_room_size_is_refused(room_size, shown):
    _raises(InputError, "target: room size must be three positive numbers of at most 1000 m, "
            f"got {shown}", _target, room_size=room_size)


def test_room_sides_just_above_0_and_exactly_1000_m_are_accepted():
    assert _target(room_size=(0.5, 1000.0, 2.5)).room_size == (0.5, 1000.0, 2.5)


def test_layout_room_size_must_match_within_1e_4():
    assert _target(layout=LAYOUT, room_size=(4.00005, 3.0, 2.5)).layout == LAYOUT
    _raises(InputError, "target: the layout's room size [4.0, 3.0, 2.5] differs from the "
            "target's [4.01, 3.0, 2.5]", _target, layout=LAYOUT, room_size=(4.01, 3.0, 2.5))


def test_layout_classes_must_be_the_graphs():
    graph = SceneGraph((GraphObject("double_bed"), GraphObject("wardrobe")), ())
    _raises(InputError, "target: the layout's object classes differ from the scene graph's "
            "(['double_bed', 'nightstand'] vs ['double_bed', 'wardrobe'])",
            _target, layout=LAYOUT, graph=graph)


def test_members_are_stored_in_the_documented_form():
    """depth float32, labels and instances int64, all read-only; room size a tuple of floats;
    the vocabulary a JSON copy (tuples become lists, later edits of the argument do not leak)."""
    vocabulary = {"object_classes": ("a", "b", "c")}
    t = _target(depth=[[1, 2, 3, 4], [5, 6, 7, 8]], labels=[[0, 1, 2, 0], [0, 0, 0, 0]],
                instances=[[0, 1, 2, 0], [0, 0, 0, 0]], vocabulary=vocabulary,
                room_size=[4, 3, 2.5])
    for arr, dtype in ((t.depth, np.float32), (t.labels, np.int64), (t.instances, np.int64)):
        assert isinstance(arr, np.ndarray) and arr.dtype == dtype and not arr.flags.writeable
    np.testing.assert_array_equal(t.instances, [[0, 1, 2, 0], [0, 0, 0, 0]])
    assert t.room_size == (4.0, 3.0, 2.5) and type(t.room_size) is tuple
    assert all(type(v) is float for v in t.room_size)
    assert t.vocabulary == {"object_classes": ["a", "b", "c"]}
    vocabulary["object_classes"] = ()
    assert t.vocabulary == {"object_classes": ["a", "b", "c"]}


# ======================================================================= from_views
class _Tensor:
    """The part of a torch tensor from_views uses (detach, cpu, numpy)."""

    def __init__(self, array):
        self.array = np.asarray(array)

    def detach(self):
        return self

    def cpu(self):
        return self

    def numpy(self):
        return self.array


def _views(labels=True, instances=True):
    lab = np.array([[0, BED, 0, 0], [0, 0, 0, 0]])
    return types.SimpleNamespace(
        depth=_Tensor(np.full((H, W), 1.5, np.float32)), camera=CAMERA,
        labels=_Tensor(lab) if labels else None,
        instances=_Tensor((lab == BED).astype(np.int64)) if instances else None)


def test_from_views_takes_pixels_camera_and_this_programs_vocabulary():
    t = TargetImage.from_views(_views(), GRAPH, list(ROOM), LAYOUT)
    np.testing.assert_array_equal(t.depth, np.full((H, W), 1.5))
    np.testing.assert_array_equal(t.labels, [[0, BED, 0, 0], [0, 0, 0, 0]])
    np.testing.assert_array_equal(t.instances, [[0, 1, 0, 0], [0, 0, 0, 0]])
    assert t.camera == CAMERA and t.graph == GRAPH and t.layout == LAYOUT
    assert t.vocabulary == vocab.vocabulary_dict() and t.room_size == ROOM


def test_from_views_without_instances_and_layout():
    t = TargetImage.from_views(_views(instances=False), GRAPH, ROOM)
    assert t.instances is None and t.layout is None


def test_from_views_without_labels_says_how_to_render():
    _raises(ValueError, "target: the views were rendered without labels; render with "
            "labels=True", TargetImage.from_views, _views(labels=False), GRAPH, ROOM)


# ======================================================================= write_target
def test_written_header_holds_exactly_the_documented_attributes(tmp_path):
    """The module docstring's table, plus OpenEXR's own required ones; ZIP, scanline."""
    path = write_target(str(tmp_path / "t.exr"), _target(layout=LAYOUT))
    assert isinstance(path, Path) and path == tmp_path / "t.exr"
    with OpenEXR.File(str(path), separate_channels=True) as f:
        header = dict(f.header())
    assert sorted(k for k in header if k not in RAW_ONLY) == [
        "comments", "compression", "sln.camera", "sln.format", "sln.intrinsics", "sln.layout",
        "sln.roomSize", "sln.sceneGraph", "sln.vocabulary", "type", "worldToCamera",
        "worldToNDC"]
    assert header["sln.format"] == "sln-target/1"
    assert header["comments"] == (
        "sln-mitsuba render target: Z = distance from camera (m), label = class index "
        "(sln.vocabulary, 0 = room shell), instance = object index + 1, RGB = preview")
    assert header["compression"] == OpenEXR.ZIP_COMPRESSION
    assert header["type"] == OpenEXR.scanlineimage
    np.testing.assert_array_equal(header["worldToNDC"], CAMERA.world_to_ndc_openexr())
    np.testing.assert_array_equal(header["sln.roomSize"], ROOM)
    assert json.loads(header["sln.camera"]) == json.loads(json.dumps(CAMERA.to_json()))
    assert json.loads(header["sln.vocabulary"]) == vocab.vocabulary_dict()
    assert json.loads(header["sln.layout"]) == LAYOUT.to_json()


def test_without_layout_and_instances_neither_is_written(tmp_path):
    path = write_target(tmp_path / "t.exr", _target(instances=None))
    with OpenEXR.File(str(path), separate_channels=True) as f:
        assert "sln.layout" not in f.header()
        assert sorted(f.channels()) == ["B", "G", "R", "Z", "label"]


# ======================================================================= read_target: the file
@pytest.mark.parametrize("name", ["", "   "])
def test_empty_file_name(name):
    _raises(InputError, "target: the file name is empty; pass a target EXR file", read_target,
            name)


def test_file_name_too_long_is_one_line():
    # short_repr keeps 17 + 18 of the 300 characters of the quoted name
    _raises(InputError, "cannot read target '" + "x" * 17 + "..." + "x" * 18 + "': File name "
            "too long", read_target, "x" * 300)


def test_missing_file_folder_and_device(tmp_path):
    _raises(InputError, f"{_where(tmp_path / 'nope.exr')} does not exist; check the path",
            read_target, tmp_path / "nope.exr")
    _raises(InputError, f"{_where(tmp_path)} is a folder; pass a target EXR file", read_target,
            str(tmp_path))
    if os.path.exists("/dev/null"):
        _raises(InputError, "target '/dev/null' is not a regular file; pass a target EXR file",
                read_target, "/dev/null")


def test_not_an_exr_file_names_the_librarys_reason(tmp_path):
    junk = tmp_path / "junk.exr"
    junk.write_bytes(b"this is not an image")
    with pytest.raises(InputError) as info:
        read_target(str(junk))
    prefix = f"{_where(junk)} is not a readable OpenEXR file, or truncated: "
    message = str(info.value)
    assert message.startswith(prefix) and message[len(prefix):].strip()
    assert "\n" not in message


def _failing_open(monkeypatch, printed: str, error: Exception):
    """OpenEXR.File that prints ``printed`` on fd 1 (as the C++ library does) and raises."""
    def fake(*args, **kwargs):
        os.write(1, printed.encode())
        raise error
    monkeypatch.setattr(OpenEXR, "File", fake)


def test_corrupt_file_reason_is_the_first_printed_line_without_the_file_name(tmp_path,
                                                                            monkeypatch):
    path = _good_file(tmp_path)
    _failing_open(monkeypatch, f"\n   \n{path}: Unexpected end of file.\nmore detail\n",
                  RuntimeError("not this"))
    _raises(InputError, f"{_where(path)} is not a readable OpenEXR file, or truncated: "
            "Unexpected end of file.", read_target, path)


@pytest.mark.parametrize("error, reason", [
    (RuntimeError("first line\nsecond line"), "first line"),
    (RuntimeError(), "RuntimeError"),  # nothing to say: the exception's type
])
def test_corrupt_file_reason_without_printed_lines(tmp_path, monkeypatch, error, reason):
    path = _good_file(tmp_path)
    _failing_open(monkeypatch, "", error)
    _raises(InputError, f"{_where(path)} is not a readable OpenEXR file, or truncated: {reason}",
            read_target, path)


# ======================================================================= read_target: header
def test_round_trip_through_a_str_path_without_instances(tmp_path):
    path = write_target(tmp_path / "t.exr", _target(instances=None, layout=LAYOUT))
    back = read_target(str(path))
    assert back.instances is None and back.layout == LAYOUT and back.room_size == ROOM


def test_missing_attributes_are_listed_in_the_documented_order(tmp_path):
    def edit(header, ch):
        del header["sln.vocabulary"], header["sln.format"]
    bad = _rewritten(tmp_path, edit)
    _raises(InputError, f"{_where(bad)}: missing header attribute(s) ['sln.format', "
            "'sln.vocabulary']; write targets with `python -m pipeline render` or "
            "pipeline.render.exr.write_target", read_target, bad)


@pytest.mark.parametrize("value, shown", [("something-else/2", "'something-else/2'"), (1, "1")])
def test_wrong_format_names_the_expected_one(tmp_path, value, shown):
    bad = _rewritten(tmp_path, lambda h, c: h.__setitem__("sln.format", value))
    _raises(InputError, f"{_where(bad)}: sln.format is {shown}; expected 'sln-target/1'",
            read_target, bad)


@pytest.mark.parametrize("key", ["sln.camera", "sln.vocabulary", "sln.sceneGraph", "sln.layout"])
def test_json_attribute_that_is_not_a_string(tmp_path, key):
    bad = _rewritten(tmp_path, lambda h, c: h.__setitem__(key, 5), layout=LAYOUT)
    _raises(InputError, f"{_where(bad)}: header attribute {key!r} must be a JSON string, got "
            "int", read_target, bad)


def test_invalid_json_is_named_once(tmp_path):
    bad = _rewritten(tmp_path, lambda h, c: h.__setitem__("sln.camera", "not json"))
    _raises(InputError, f"{_where(bad)}: header attribute 'sln.camera' is not valid JSON (line "
            "1, column 1: Expecting value); fix the syntax", read_target, bad)


def test_camera_error_gets_the_file_name_in_front(tmp_path):
    def edit(header, ch):
        cam = json.loads(header["sln.camera"])
        del cam["fov_deg"]
        header["sln.camera"] = json.dumps(cam)
    bad = _rewritten(tmp_path, edit)
    _raises(InputError, f"{_where(bad)}: camera: missing key(s) ['fov_deg']; write them with "
            "Camera.to_json()", read_target, bad)


def test_vocabulary_must_be_an_object(tmp_path):
    bad = _rewritten(tmp_path, lambda h, c: h.__setitem__("sln.vocabulary", "[1, 2]"))
    _raises(InputError, f"{_where(bad)}: sln.vocabulary must be a JSON object", read_target, bad)


def test_vocabulary_of_another_version(tmp_path):
    def edit(header, ch):
        v = json.loads(header["sln.vocabulary"])
        v["object_classes"] = v["object_classes"][:-1]
        header["sln.vocabulary"] = json.dumps(v)
    bad = _rewritten(tmp_path, edit)
    _raises(InputError, f"{_where(bad)}: sln.vocabulary: its vocabulary 'object_classes' does not "
            f"match this version of sln-mitsuba ({N - 1} vs {N} entries); re-create it with this "
            "version", read_target, bad)


@pytest.mark.parametrize("value, shown", [("abc", "'abc'"),
                                          (np.array([1.0, 2.0]), "array([1., 2.])")],
                         ids=["string", "V2d"])
def test_room_size_must_be_a_v3d(tmp_path, value, shown):
    bad = _rewritten(tmp_path, lambda h, c: h.__setitem__("sln.roomSize", value))
    _raises(InputError, f"{_where(bad)}: sln.roomSize must be a V3d (X, Y, Z), got {shown}",
            read_target, bad)


def _world_to_camera_off_by(delta):
    def edit(header, ch):
        m = np.array(header["worldToCamera"], dtype=np.float32)
        m[3, 0] += delta
        header["worldToCamera"] = m
    return edit


@pytest.mark.parametrize("edit", [
    lambda h, c: h.__setitem__("worldToCamera", np.eye(4, dtype=np.float32)),
    lambda h, c: h.__setitem__("worldToCamera", "abc"),  # not a matrix at all
    _world_to_camera_off_by(0.01),                        # beyond the 1e-4 tolerance
], ids=["identity", "not-a-matrix", "off-by-0.01"])
def test_world_to_camera_must_match_sln_camera(tmp_path, edit):
    bad = _rewritten(tmp_path, edit)
    _raises(InputError, f"{_where(bad)}: worldToCamera does not match the camera in sln.camera; "
            "the header was edited inconsistently (rewrite it with write_target)",
            read_target, bad)


def test_world_to_camera_is_optional(tmp_path):
    """sln.camera is authoritative; the standard attribute is only cross-checked when there."""
    bad = _rewritten(tmp_path, lambda h, c: h.pop("worldToCamera"))
    assert read_target(bad).camera == CAMERA


class _BytesHeaderFile:
    """OpenEXR.File whose string attributes come back as bytes (as older bindings return
    them), ``replace`` overriding some of them."""

    def __init__(self, real, replace, *args, **kwargs):
        self._file, self._replace = real(*args, **kwargs), replace

    def __enter__(self):
        self._file.__enter__()
        return self

    def __exit__(self, *exc):
        return self._file.__exit__(*exc)

    def header(self):
        header = {k: v.encode() if isinstance(v, str) else v
                  for k, v in self._file.header().items()}
        return {**header, **self._replace}

    def channels(self):
        return self._file.channels()


def _bytes_header(monkeypatch, replace=None):
    real, replace = OpenEXR.File, replace or {}
    monkeypatch.setattr(OpenEXR, "File",
                        lambda *args, **kwargs: _BytesHeaderFile(real, replace, *args, **kwargs))


def test_bytes_attributes_are_read_as_utf8(tmp_path, monkeypatch):
    path = _good_file(tmp_path, layout=LAYOUT)
    _bytes_header(monkeypatch)
    back = read_target(path)
    assert back.camera == CAMERA and back.graph == GRAPH and back.layout == LAYOUT


def test_bytes_format_that_is_not_utf8_is_shown_with_a_replacement_character(tmp_path,
                                                                             monkeypatch):
    path = _good_file(tmp_path)
    _bytes_header(monkeypatch, {"sln.format": b"sln-target/1\xff"})
    _raises(InputError, f"{_where(path)}: sln.format is 'sln-target/1\ufffd'; expected "
            "'sln-target/1'", read_target, path)


def test_bytes_json_that_is_not_utf8_is_invalid_json(tmp_path, monkeypatch):
    path = _good_file(tmp_path)
    _bytes_header(monkeypatch, {"sln.camera": b"\xff"})
    _raises(InputError, f"{_where(path)}: header attribute 'sln.camera' is not valid JSON (line "
            "1, column 1: Expecting value); fix the syntax", read_target, path)


# ======================================================================= read_target: channels
@pytest.mark.parametrize("name, present", [
    ("Z", "['B', 'G', 'R', 'instance', 'label']"), ("label", "['B', 'G', 'R', 'Z', 'instance']")])
def test_missing_channel_lists_the_present_ones(tmp_path, name, present):
    bad = _rewritten(tmp_path, lambda h, c: c.pop(name))
    _raises(InputError, f"{_where(bad)}: missing channel {name!r} (channels: {present}); a "
            "target needs 'Z' (float32 depth) and 'label' (uint32 class index)", read_target, bad)


def test_subsampled_channel_is_refused(tmp_path):
    def edit(header, ch):
        # every 2nd column, every row, as the subsampled array itself
        ch["R"] = OpenEXR.Channel("R", ch["R"][:, ::2].copy(), 2, 1)

    def edit_full(header, ch):  # what OpenEXR releases before 3.5.5 take
        ch["R"] = OpenEXR.Channel("R", ch["R"], 2, 1)

    try:
        bad = _rewritten(tmp_path, edit_full)
    except ValueError:
        try:
            bad = _rewritten(tmp_path, edit)
        except ValueError as exc:  # 3.5.5 wants R at 2 x 2 but also every channel's shape equal
            # (an optional check: the reason must not read as a missing library, see conftest)
            pytest.skip(f"the EXR bindings {OpenEXR.__version__} cannot write a subsampled "
                        f"channel ({exc})")
    _raises(InputError, f"{_where(bad)}: channel 'R' is subsampled (2x1); use full resolution",
            read_target, bad)


@pytest.mark.parametrize("name, dtype, expected", [
    ("Z", np.uint32, "float32 or float16"),
    ("label", np.float32, "uint32"),
    ("instance", np.float32, "uint32"),
])
def test_channel_of_the_wrong_type(tmp_path, name, dtype, expected):
    bad = _rewritten(tmp_path, lambda h, c: c.__setitem__(name, c[name].astype(dtype)))
    _raises(InputError, f"{_where(bad)}: channel {name!r} has type {np.dtype(dtype).name}; "
            f"expected {expected}", read_target, bad)


def test_half_float_depth_is_read_as_float32(tmp_path):
    def edit(header, ch):
        ch["Z"] = np.full((H, W), 1.25, np.float16)  # exact in half
    back = read_target(_rewritten(tmp_path, edit))
    assert back.depth.dtype == np.float32
    np.testing.assert_array_equal(back.depth, np.full((H, W), 1.25))


def test_channel_size_must_be_the_cameras(tmp_path):
    def edit(header, ch):
        cam = json.loads(header["sln.camera"])
        cam["width"], cam["height"] = 5, 3
        header["sln.camera"] = json.dumps(cam)
        header.pop("worldToCamera")
    bad = _rewritten(tmp_path, edit)
    _raises(InputError, f"{_where(bad)}: channel 'B' is 4 x 2 but sln.camera says 5 x 3; sizes "
            "must match", read_target, bad)


def test_pixel_errors_name_the_file_instead_of_target(tmp_path):
    def edit(header, ch):
        ch["Z"][1, 2] = np.nan
        ch["label"][0, 1] = N
    bad = _rewritten(tmp_path, edit)
    _raises(InputError, f"{_where(bad)}: depth has 1 NaN/inf pixel(s), first at row 1, column 2; "
            "every pixel needs a finite distance", read_target, bad)
    bad = _rewritten(tmp_path, lambda h, c: c["label"].__setitem__((0, 1), N))
    _raises(InputError, f"{_where(bad)}: label {N} at row 0, column 1 is outside the vocabulary "
            f"(0..{N - 1})", read_target, bad)


def test_preview_decodes_srgb_on_both_branches_of_the_curve(monkeypatch):
    """The preview is linear light: sRGB codes at or below 0.04045 are divided by 12.92, those
    above go through the 2.4 power (IEC 61966-2-1). The shipped palette has no channel on the
    linear branch except 0, so a palette of two dark greys is put in its place."""
    from pipeline.render import exr as exr_module

    codes = np.array([[[10, 10, 10], [11, 11, 11]]], dtype=np.uint8)  # 0.0392 and 0.0431
    monkeypatch.setattr(exr_module, "colorize_labels", lambda labels: codes)
    rgb = exr_module.preview_rgb(np.zeros((1, 2)), np.zeros((1, 2), dtype=np.int64))
    expected = [(10 / 255) / 12.92, ((11 / 255 + 0.055) / 1.055) ** 2.4]  # depth 0: no shade
    np.testing.assert_allclose(rgb[0, :, 0], expected, rtol=1e-6)
    assert rgb.dtype == np.float32
