"""Target EXR: exact round trip, standard tools, and one clear error per bad file."""
from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
from conftest import require_module

from pipeline.graph import vocab
from pipeline.render.camera import Camera
from pipeline.errors import InputError
from pipeline.render.exr import TargetImage, read_target, write_target
from pipeline.data.layout import Layout, LayoutObject
from pipeline.graph.scene_graph import GraphObject, SceneGraph

OpenEXR = require_module("OpenEXR")

W, H = 7, 5


def make_target(with_instances=True, with_layout=True) -> TargetImage:
    rng = np.random.default_rng(3)
    layout = Layout((4.0, 3.6, 2.7), (
        LayoutObject("double_bed", (1.2, 1.5, 0.0, 2.8, 3.6, 1.05), 0),
        LayoutObject("nightstand", (0.65, 3.0, 0.0, 1.15, 3.4, 0.55), 1, "tall"),
    ))
    graph = SceneGraph((GraphObject("double_bed"), GraphObject("nightstand", "tall")),
                       ((1, "left touching", 0),))
    labels = rng.choice([0, vocab.CLASS_INDEX["double_bed"], vocab.CLASS_INDEX["nightstand"]], (H, W))
    return TargetImage(
        depth=rng.uniform(0.5, 5.0, (H, W)).astype(np.float32),
        labels=labels, instances=rng.integers(0, 3, (H, W)) if with_instances else None,
        camera=Camera.for_room(layout.room_size, W, height=H), vocabulary=vocab.vocabulary_dict(),
        graph=graph, room_size=layout.room_size, layout=layout if with_layout else None)


def raw(path):
    """(header, {name: pixels}) of an EXR, read with OpenEXR directly."""
    with OpenEXR.File(str(path), separate_channels=True) as f:
        header = {k: v for k, v in f.header().items()
                  if k not in ("channels", "dataWindow", "displayWindow", "lineOrder",
                               "pixelAspectRatio", "screenWindowCenter", "screenWindowWidth")}
        return header, {k: c.pixels.copy() for k, c in f.channels().items()}


def write_raw(path, header, channels):
    with OpenEXR.File(header, channels) as f:
        f.write(str(path))


@pytest.mark.parametrize("with_instances, with_layout", [(True, True), (False, False)])
def test_round_trip_is_exact(tmp_path, with_instances, with_layout):
    target = make_target(with_instances, with_layout)
    path = write_target(tmp_path / "t.exr", target)
    back = read_target(path)
    np.testing.assert_array_equal(back.depth, target.depth)
    assert back.depth.dtype == np.float32 and back.labels.dtype == np.int64
    np.testing.assert_array_equal(back.labels, target.labels)
    if with_instances:
        np.testing.assert_array_equal(back.instances, target.instances)
    else:
        assert back.instances is None
    assert back.camera == target.camera
    assert back.graph == target.graph
    assert back.layout == target.layout
    assert back.room_size == target.room_size
    assert back.vocabulary == target.vocabulary
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind


def test_channel_types_and_standard_attributes(tmp_path):
    target = make_target()
    header, ch = raw(write_target(tmp_path / "t.exr", target))
    assert ch["Z"].dtype == np.float32 and ch["label"].dtype == np.uint32
    assert ch["instance"].dtype == np.uint32
    assert all(ch[c].dtype == np.float16 for c in "RGB")
    np.testing.assert_allclose(header["worldToCamera"], target.camera.world_to_camera_openexr())
    np.testing.assert_allclose(header["sln.intrinsics"], target.camera.intrinsics())
    assert json.loads(header["sln.sceneGraph"]) == target.graph.to_json()


def test_opens_in_mitsuba_bitmap(tmp_path, mitsuba_variant):
    import mitsuba as mi

    target = make_target()
    bmp = mi.Bitmap(str(write_target(tmp_path / "t.exr", target)))
    names = [field.name for field in bmp.struct_()]  # mi.Bitmap may reorder: index by name
    arr = np.array(bmp)
    assert arr.shape == (H, W, 6) and sorted(names) == ["B", "G", "R", "Z", "instance", "label"]
    labels = arr[..., names.index("label")]
    np.testing.assert_array_equal(labels, target.labels)  # small integers: exact in any type
    # mi.Bitmap stores all channels in one type, here the preview's half: Z to ~1e-3 relative.
    np.testing.assert_allclose(arr[..., names.index("Z")], target.depth, rtol=2e-3)


@pytest.mark.parametrize("tool, args", [("exrheader", []), ("iinfo", ["-v"])])
def test_opens_in_standard_tools(tmp_path, tool, args):
    exe = shutil.which(tool)
    if exe is None:
        pytest.skip(f"{tool} is not installed (apt-get install openexr openimageio-tools)")
    path = write_target(tmp_path / "t.exr", make_target())
    out = subprocess.run([exe, *args, str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "worldToCamera" in out.stdout and "label" in out.stdout


# ------------------------------------------------------------------------------- bad files
def _mutate(header, ch, case):
    if case == "no_Z":
        del ch["Z"]
    elif case == "no_label":
        del ch["label"]
    elif case == "nan_depth":
        ch["Z"][1, 2] = np.nan
    elif case == "inf_depth":
        ch["Z"][0, 0] = np.inf
    elif case == "negative_depth":
        ch["Z"][2, 3] = -1.0
    elif case == "label_outside":
        ch["label"][0, 1] = len(vocab.OBJECT_CLASSES)
    elif case == "label_float":
        ch["label"] = ch["label"].astype(np.float32)
    elif case == "instance_outside":
        ch["instance"][0, 0] = 9
    elif case == "size_mismatch":
        cam = json.loads(header["sln.camera"])
        cam["width"] = W + 1
        header["sln.camera"] = json.dumps(cam)
        header.pop("worldToCamera")
    elif case == "graph_json":
        header["sln.sceneGraph"] = '{"objects": [oops'
    elif case == "camera_json":
        header["sln.camera"] = "not json"
    elif case == "layout_json":
        header["sln.layout"] = "{"
    elif case == "no_camera":
        del header["sln.camera"]
    elif case == "no_vocabulary":
        del header["sln.vocabulary"]
    elif case == "format":
        header["sln.format"] = "something-else/2"
    elif case == "vocabulary_mismatch":
        v = json.loads(header["sln.vocabulary"])
        v["object_classes"] = v["object_classes"][:-1]
        header["sln.vocabulary"] = json.dumps(v)
    elif case == "camera_inconsistent":
        header["worldToCamera"] = np.eye(4, dtype=np.float32)
    elif case == "layout_classes":
        lay = json.loads(header["sln.layout"])
        lay["objects"][1]["class"] = "wardrobe"
        header["sln.layout"] = json.dumps(lay)
    elif case == "bad_graph":
        g = json.loads(header["sln.sceneGraph"])
        g["relations"] = [[0, "on", 7]]
        header["sln.sceneGraph"] = json.dumps(g)
    else:
        raise AssertionError(case)


@pytest.mark.parametrize("case, match", [
    ("no_Z", "missing channel 'Z'"),
    ("no_label", "missing channel 'label'"),
    ("nan_depth", "NaN/inf"),
    ("inf_depth", "NaN/inf"),
    ("negative_depth", "negative"),
    ("label_outside", "outside the vocabulary"),
    ("label_float", "channel 'label' has type float32"),
    ("instance_outside", "instance ids"),
    ("size_mismatch", "sizes must match"),
    ("graph_json", "'sln.sceneGraph' is not valid JSON"),
    ("camera_json", "'sln.camera' is not valid JSON"),
    ("layout_json", "'sln.layout' is not valid JSON"),
    ("no_camera", "missing header attribute"),
    ("no_vocabulary", "missing header attribute"),
    ("format", "sln.format"),
    ("vocabulary_mismatch", "vocabulary"),
    ("camera_inconsistent", "worldToCamera does not match"),
    ("layout_classes", "object classes differ"),
    ("bad_graph", "out of range"),
])
def test_bad_target_is_rejected_with_one_line(tmp_path, case, match):
    good = write_target(tmp_path / "good.exr", make_target())
    header, ch = raw(good)
    _mutate(header, ch, case)
    bad = tmp_path / f"{case}.exr"
    write_raw(bad, header, ch)
    with pytest.raises(InputError, match=match) as info:
        read_target(bad)
    message = str(info.value)
    assert "\n" not in message and str(bad) in message


def test_missing_and_non_exr_files(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        read_target(tmp_path / "nope.exr")
    junk = tmp_path / "junk.exr"
    junk.write_text("this is not an image")
    with pytest.raises(InputError, match="not a readable OpenEXR file") as info:
        read_target(junk)
    assert "\n" not in str(info.value)


def test_target_image_validates_and_is_read_only():
    t = make_target()
    with pytest.raises(ValueError):
        t.depth[0, 0] = 1.0
    with pytest.raises(InputError, match="must match"):
        TargetImage(t.depth[:, :3], t.labels, None, t.camera, t.vocabulary, t.graph, t.room_size)


# ----------------------------------------------------------- preview colours, hand-computed
def test_colorize_labels_maps_each_class_and_clips_out_of_range_labels():
    from pipeline.render.exr import LABEL_COLOURS, colorize_labels

    n = len(LABEL_COLOURS)
    labels = np.array([[0, 1, n - 1], [n, n + 5, -3]])
    got = colorize_labels(labels)
    assert got.shape == (2, 3, 3) and got.dtype == LABEL_COLOURS.dtype
    np.testing.assert_array_equal(got[0], LABEL_COLOURS[[0, 1, n - 1]])
    np.testing.assert_array_equal(got[1], LABEL_COLOURS[[n - 1, n - 1, 0]])


def test_colorize_depth_is_magma_reversed_and_rounded():
    from matplotlib import colormaps
    from pipeline.render.exr import colorize_depth

    magma = colormaps["magma"]
    depth = np.array([[0.0, 1.0], [2.0, 4.0]])
    got = colorize_depth(depth)  # scaled by the largest depth, 4 m
    assert got.shape == (2, 2, 3) and got.dtype == np.uint8
    for (i, j), t in {(0, 0): 1.0, (0, 1): 0.75, (1, 0): 0.5, (1, 1): 0.0}.items():
        want = np.floor(np.asarray(magma(t)[:3]) * 255 + 0.5)
        np.testing.assert_array_equal(got[i, j], want)
    # a fixed scale: 2 m and beyond are the far colour
    far = np.floor(np.asarray(magma(0.0)[:3]) * 255 + 0.5)
    np.testing.assert_array_equal(colorize_depth(depth, max_depth=2.0)[1, 1], far)
    np.testing.assert_array_equal(colorize_depth(np.zeros((1, 1)))[0, 0],
                                  np.floor(np.asarray(magma(1.0)[:3]) * 255 + 0.5))


def test_preview_rgb_is_linear_light_darkened_by_distance():
    """sRGB class colour -> linear (the standard curve, both branches), times 1 - 0.6 d / d_max."""
    from pipeline.render.exr import LABEL_COLOURS, preview_rgb

    dark = int(np.flatnonzero((LABEL_COLOURS <= 10).any(1))[0])  # a colour on the linear branch
    labels = np.array([[1, dark, 2]])
    depth = np.array([[0.0, 2.0, 4.0]])
    got = preview_rgb(depth, labels)
    assert got.dtype == np.float32 and got.shape == (1, 3, 3)

    def linear(c):  # the sRGB transfer function, by hand
        c = c / 255.0
        return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4

    for j, shade in enumerate([1.0, 0.7, 0.4]):
        want = [linear(c) * shade for c in LABEL_COLOURS[labels[0, j]]]
        np.testing.assert_allclose(got[0, j], want, rtol=1e-6)
    assert linear(255) == pytest.approx(1.0)
