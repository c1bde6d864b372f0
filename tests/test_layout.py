"""The layout data model (pipeline/layout.py): validation, JSON, conversions, footprints."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pipeline.errors import InputError
from pipeline.data.layout import (LAYOUT_FORMAT, OUTSIDE_TOLERANCE_M, Layout, LayoutObject,
    bin_to_yaw, clip_boxes_to_room, denormalize_boxes, footprint_bounds, footprint_corners,
    load_layout, normalize_boxes, yaw_to_bin)

ROOM = [4.0, 3.6, 2.7]


def one(**fields) -> dict:
    obj = {"class": "double_bed", "box": [1.2, 1.6, 0.0, 2.8, 3.6, 0.55], "angle_bin": 0}
    obj.update(fields)
    return {"format": LAYOUT_FORMAT, "room": {"size": list(ROOM)}, "objects": [obj]}


def sample_layout() -> Layout:
    return Layout((4.0, 3.6, 2.7), (
        LayoutObject("double_bed", (1.2, 1.6, 0.0, 2.8, 3.6, 0.55)),
        LayoutObject("wardrobe", (3.1, 0.7, 0.0, 4.3, 1.3, 2.1), 6, "tall"),
        LayoutObject("table_lamp", (0.85, 3.25, 0.5, 1.1, 3.5, 0.95), 3),
    ))


def test_json_round_trip_and_arrays():
    layout = sample_layout()
    data = json.loads(json.dumps(layout.to_json()))
    assert data["format"] == LAYOUT_FORMAT and data["room"] == {"size": ROOM}
    assert Layout.from_json(data) == layout
    assert layout.boxes.shape == (3, 6) and layout.boxes.dtype == np.float64
    assert layout.angle_bins.tolist() == [0, 6, 3] and layout.angle_bins.dtype == np.int64
    assert layout.classes == ["double_bed", "wardrobe", "table_lamp"]
    assert layout.num_objects == 3
    # Optional keys default: no format key, no angle bin, no attribute.
    minimal = {"room": {"size": ROOM}, "objects": [{"class": "sofa", "box": [0, 0, 0, 2, 1, 0.8]}]}
    obj = Layout.from_json(minimal).objects[0]
    assert obj.angle_bin == 0 and obj.attribute == "none"


def test_layout_object_geometry():
    obj = LayoutObject("wardrobe", (3.1, 0.7, 0.0, 4.3, 1.3, 2.1), 6)
    assert obj.center == pytest.approx([3.7, 1.0, 1.05])
    assert obj.size == pytest.approx([1.2, 0.6, 2.1])
    assert obj.yaw == pytest.approx(math.pi / 2)


def test_load_layout_files(tmp_path):
    good = tmp_path / "room.json"
    good.write_text(json.dumps(sample_layout().to_json()))
    assert load_layout(good) == sample_layout()
    broken = tmp_path / "broken.json"
    broken.write_text('{"room": {"size": [4, 3, 2.5]}, "objects": [}')
    with pytest.raises(InputError, match=r"broken\.json' is not valid JSON \(line 1, column"):
        load_layout(broken)
    with pytest.raises(InputError, match="does not exist"):
        load_layout(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(one(angle_bin=30)))
    with pytest.raises(InputError, match=r"bad\.json: layout: objects\[0\]\.angle_bin 30"):
        load_layout(bad)
    arr = tmp_path / "list.json"
    arr.write_text("[1, 2]")
    with pytest.raises(InputError, match="expected a JSON object, got list"):
        load_layout(arr)


@pytest.mark.parametrize("data, match", [
    (one(**{"class": "bed"}), r"objects\[0\]\.class: unknown object class 'bed'"),
    (one(**{"class": "__room__"}), "unknown object class '__room__'"),
    (one(attribute="huge"), r"objects\[0\]\.attribute: unknown attribute 'huge'"),
    (one(box=[1, 1, 0, float("nan"), 2, 1]), r"box must be 6 finite numbers .* got \[1\.0, 1\.0, 0\.0, nan"),
    (one(box=[1, 1, 0, float("inf"), 2, 1]), "must be 6 finite numbers"),
    (one(box=[2, 1, 0, 1, 2, 1]), r"box \[2\.0, 1\.0, 0\.0, 1\.0, 2\.0, 1\.0\] is inverted or flat"),
    (one(box=[1, 1, 0, 1, 2, 1]), "inverted or flat"),
    (one(box=[1, 1, 0.5, 2, 2, 0.5]), "inverted or flat"),
    (one(box=[1, 1, 0, 2, 2]), "box must be 6 numbers"),
    (one(box=[1, 1, 0, 2, 2, "1"]), "box must be 6 numbers"),
    (one(box=[1, 1, 0, 2, 2, True]), "box must be 6 numbers"),
    (one(box=[3.5, 1, 0, 4.06, 2, 1]),
     r"objects\[0\] \(double_bed\) box \[3\.5, 1\.0, 0\.0, 4\.06, 2\.0, 1\.0\] at angle bin 0 lies "
     r"outside the room \[0, 0, 0\]\.\.\[4\.0, 3\.6, 2\.7\] by more than 0\.05 m"),
    (one(box=[-0.06, 1, 0, 1, 2, 1]), "outside the room"),
    (one(box=[1, 1, 0, 2, 2, 2.8]), "outside the room"),           # through the ceiling
    (one(box=[1, 1, -0.1, 2, 2, 1]), "outside the room"),          # below the floor
    # Fits unrotated (4 m wide), but turned by 90 degrees it is 4 m deep in a 3.6 m room.
    (one(box=[0, 1.5, 0, 4, 2.1, 1], angle_bin=6), "at angle bin 6 lies outside"),
    (one(angle_bin=24), r"objects\[0\]\.angle_bin 24 is out of range; use 0\.\.23"),
    (one(angle_bin=-1), "angle_bin -1 is out of range"),
    (one(angle_bin=1.5), "angle_bin must be an integer 0..23, got 1.5"),
    (one(angle_bin=True), "angle_bin must be an integer"),
    ({"room": {"size": [4, 0, 2.7]}, "objects": one()["objects"]},
     r"room\.size must be three positive finite numbers .* got \[4\.0, 0\.0, 2\.7\]"),
    ({"room": {"size": [4, float("nan"), 2.7]}, "objects": one()["objects"]}, "positive finite"),
    ({"room": {"size": [4, 2.7]}, "objects": one()["objects"]}, r"room\.size must be \[X, Y, Z\]"),
    ({"room": {}, "objects": one()["objects"]}, 'missing "room"'),
    ({"room": {"size": ROOM}, "objects": []}, "'objects' is empty"),
    ({"room": {"size": ROOM}}, "missing 'objects' list"),
    ({"room": {"size": ROOM}, "objects": [{"class": "sofa"}]}, "must have 'class' and 'box'"),
    ({**one(), "format": "sln-layout/2"}, "unsupported format 'sln-layout/2'"),
    ("layout", "expected a JSON object, got str"),
])
def test_every_validation_error_is_one_line_naming_the_field(data, match):
    with pytest.raises(InputError, match=match) as info:
        Layout.from_json(data)
    message = str(info.value)
    assert "\n" not in message and "np.float64" not in message


def test_outside_tolerance_is_accepted():
    eps = OUTSIDE_TOLERANCE_M - 0.01
    Layout.from_json(one(box=[-eps, 1, 0, 1, 2, 1]))
    Layout.from_json(one(box=[3, 1, 0, 4 + eps, 2, 2.7 + eps]))
    # Rotated: 0.6 m wide along x once turned, well inside.
    Layout.from_json(one(box=[3.1, 0.7, 0.0, 4.3, 1.3, 2.1], angle_bin=6))


def test_direct_construction_validates():
    with pytest.raises(InputError, match="angle_bin 25"):
        Layout(ROOM, (LayoutObject("sofa", (0, 0, 0, 2, 1, 0.8), 25),))
    with pytest.raises(InputError, match=r"box must be 6 finite numbers"):
        Layout(ROOM, (LayoutObject("sofa", (0, 0, 0, 2, 1)),))
    with pytest.raises(InputError, match=r"room\.size"):
        Layout((4.0, 3.0), (LayoutObject("sofa", (0, 0, 0, 2, 1, 0.8)),))


def test_normalize_denormalize_round_trip():
    layout = sample_layout()
    norm = layout.normalized_boxes()
    assert norm.shape == (3, 6)
    assert norm[0] == pytest.approx([0.3, 1.6 / 3.6, 0.0, 0.7, 1.0, 0.55 / 2.7])
    assert denormalize_boxes(norm, layout.room_size) == pytest.approx(layout.boxes)
    assert np.allclose(normalize_boxes(denormalize_boxes(norm, ROOM), ROOM), norm)
    # Leading batch axes pass through.
    batch = np.stack([norm, norm])  # (2, 3, 6)
    assert denormalize_boxes(batch, ROOM).shape == (2, 3, 6)
    back = Layout.from_arrays(layout.room_size, layout.classes, norm, layout.angle_bins,
                              [o.attribute for o in layout.objects], normalized=True)
    assert back.boxes == pytest.approx(layout.boxes) and back.angle_bins.tolist() == [0, 6, 3]
    assert [o.attribute for o in back.objects] == ["none", "tall", "none"]


def test_from_arrays_wraps_bins_and_keeps_inputs():
    boxes = np.array([[1, 1, 0, 3, 2, 0.8]])
    bins = np.array([-1])
    layout = Layout.from_arrays(ROOM, ["sofa"], boxes, bins)
    assert layout.angle_bins.tolist() == [23]
    assert bins.tolist() == [-1] and boxes[0, 3] == 3
    with pytest.raises(ValueError):
        Layout.from_arrays(ROOM, ["sofa", "desk"], boxes, bins)  # lengths differ


def test_bins_and_yaw():
    assert bin_to_yaw(6) == pytest.approx(math.pi / 2)
    assert bin_to_yaw(np.array([0, 12])) == pytest.approx([0, math.pi])
    assert yaw_to_bin(math.pi / 2) == 6
    assert yaw_to_bin(-math.pi / 12) == 23          # circular
    assert yaw_to_bin(2 * math.pi) == 0
    assert yaw_to_bin(np.radians([7.0, 8.0, 352.0])).tolist() == [0, 1, 23]


def test_footprint_corners_of_a_rotated_box():
    box = np.array([[1.0, 0.5, 0.0, 3.0, 1.5, 1.0]])  # 2 m x 1 m, centre (2, 1)
    unrotated = footprint_corners(box, np.array([0]))[0]
    assert unrotated == pytest.approx(np.array([[1, 0.5], [3, 0.5], [3, 1.5], [1, 1.5]]))
    quarter = footprint_corners(box, np.array([6]))[0]  # 90 degrees counter-clockwise
    assert quarter == pytest.approx(np.array([[2.5, 0], [2.5, 2], [1.5, 2], [1.5, 0]]))
    eighth = footprint_corners(box, np.array([3]))[0]    # 45 degrees
    r2 = math.sqrt(0.5)
    first = np.array([2 + r2 * (-1) - r2 * (-0.5), 1 + r2 * (-1) + r2 * (-0.5)])
    assert eighth[0] == pytest.approx(first)
    for corners in (unrotated, quarter, eighth):  # counter-clockwise: positive signed area
        x, y = corners[:, 0], corners[:, 1]
        area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
        assert area == pytest.approx(2.0)
    lo, hi = footprint_bounds(np.repeat(box, 3, 0), np.array([0, 6, 3]))
    assert lo == pytest.approx(np.array([[1, 0.5], [1.5, 0], [2 - 1.5 * r2, 1 - 1.5 * r2]]))
    assert hi == pytest.approx(np.array([[3, 1.5], [2.5, 2], [2 + 1.5 * r2, 1 + 1.5 * r2]]))


def test_clip_boxes_to_room():
    boxes = np.array([
        [-0.5, 1.0, 0.0, 1.0, 2.0, 1.0],   # sticks out at x < 0
        [3.5, 3.0, 2.0, 4.5, 4.0, 3.0],    # out at +x, +y, +z
        [1.0, 1.0, 0.0, 6.0, 2.0, 1.0],    # wider than the room: centred on x
        [3.5, 1.0, 0.0, 4.5, 1.4, 1.0],    # rotated by 90 degrees: 0.4 m wide once turned
        [1.0, 1.0, 0.0, 2.0, 2.0, 1.0],    # inside: unchanged
    ])
    bins = np.array([0, 0, 0, 6, 0])
    before = boxes.copy()
    out = clip_boxes_to_room(boxes, bins, (4.0, 3.6, 2.7))
    assert np.array_equal(boxes, before)  # caller's array untouched
    assert out[:, 3:] - out[:, :3] == pytest.approx(boxes[:, 3:] - boxes[:, :3])  # moved only
    assert out[0] == pytest.approx([0, 1, 0, 1.5, 2, 1])
    assert out[1] == pytest.approx([3, 2.6, 1.7, 4, 3.6, 2.7])
    assert out[2, [0, 3]] == pytest.approx([-0.5, 4.5])
    lo, hi = footprint_bounds(out[3:4], bins[3:4])
    assert hi[0, 0] == pytest.approx(4.0) and lo[0, 0] == pytest.approx(3.6)
    assert out[4] == pytest.approx(boxes[4])
    # from_arrays(clip_to_room=True) yields a valid layout from out-of-room boxes.
    layout = Layout.from_arrays((4.0, 3.6, 2.7), ["sofa"] * 2, boxes[:2], bins[:2], clip_to_room=True)
    assert layout.boxes == pytest.approx(out[:2])


def _batch(rng, n_layouts=12):
    """Random (room sizes, classes, boxes, bins, attributes) of n layouts, stacked."""
    from pipeline.graph import vocab

    rooms, classes, attrs, boxes, bins = [], [], [], [], []
    names = [c for c in vocab.OBJECT_CLASSES if c != vocab.ROOM_CLASS]
    for _ in range(n_layouts):
        room = [float(rng.uniform(2.4, 7)), float(rng.uniform(2.4, 7)), float(rng.uniform(2.5, 3.2))]
        n = int(rng.integers(1, 8))
        size = rng.uniform(0.2, 1.2, (n, 3))
        # centres 0.7 m from the walls: a box of sides <= 1.2 m fits at any of the 4 yaws
        lo = rng.uniform(0.7, np.array(room) - 0.7, (n, 3)) - size / 2
        lo[:, 2] = 0.0
        rooms.append(room)
        classes.append([names[k] for k in rng.integers(0, len(names), n)])
        attrs.append(["none"] * n)
        boxes.append(np.concatenate([lo, lo + size], 1))
        bins.append(rng.choice([0, 6, 12, 18], n))
    return rooms, classes, np.concatenate(boxes), np.concatenate(bins), attrs


def test_layouts_from_arrays_equals_one_from_arrays_per_layout():
    """The batch builder (sampling's) gives the same Layouts as one ``from_arrays`` each, with
    each layout's rows checked against its own room."""
    from pipeline.data.layout import layouts_from_arrays

    rng = np.random.default_rng(5)
    rooms, classes, boxes, bins, attrs = _batch(rng)
    got = layouts_from_arrays(rooms, classes, boxes, bins, attrs)
    end = 0
    for room, cls_g, attr_g, lay in zip(rooms, classes, attrs, got):
        n = len(cls_g)
        want = Layout.from_arrays(room, cls_g, boxes[end:end + n], bins[end:end + n], attr_g)
        assert lay == want and lay.to_json() == want.to_json()
        end += n
    with pytest.raises(ValueError, match="objects but boxes"):
        layouts_from_arrays(rooms, classes, boxes[:-1], bins[:-1], attrs)


@pytest.mark.parametrize("damage", ["outside", "nan", "inverted", "too_high"])
def test_layouts_from_arrays_reports_a_bad_layout_as_from_arrays_does(damage):
    """A box that is invalid only for its own room (another layout's larger room would hold
    it) is refused with the same message as ``from_arrays`` gives for that layout."""
    from pipeline.data.layout import layouts_from_arrays

    rng = np.random.default_rng(6)
    rooms, classes, boxes, bins, attrs = _batch(rng, 3)
    rooms = [[3.0, 3.0, 2.6], [6.5, 6.5, 3.2], [6.5, 6.5, 3.2]]
    counts = [len(c) for c in classes]
    k = 0  # the first layout's first object, in the smallest room
    boxes = boxes.copy()
    if damage == "outside":  # fits the 6.5 m rooms, not the 3 m one
        boxes[k] = [3.5, 0.5, 0.0, 4.0, 1.0, 0.5]
    elif damage == "nan":
        boxes[k, 3] = np.nan
    elif damage == "inverted":
        boxes[k, 3] = boxes[k, 0] - 0.1
    else:  # taller than the 2.6 m room, fine in a 3.2 m one
        boxes[k, 5] = 2.9
    with pytest.raises(InputError) as batch_error:
        layouts_from_arrays(rooms, classes, boxes, bins, attrs)
    with pytest.raises(InputError) as single_error:
        Layout.from_arrays(rooms[0], classes[0], boxes[:counts[0]], bins[:counts[0]], attrs[0])
    assert str(batch_error.value) == str(single_error.value)


# ------------------------------------------------------ validation: exact limits and messages
def _box_layout(boxes, room=(4.0, 3.0, 2.5), bins=None):
    boxes = np.asarray(boxes, float)
    return Layout.from_arrays(room, ["nightstand"] * len(boxes), boxes,
                              bins if bins is not None else np.zeros(len(boxes), int))


def test_outside_tolerance_is_five_centimetres_on_every_side():
    t = OUTSIDE_TOLERANCE_M
    assert t == 0.05
    e = 1e-6  # the footprint's centre +- half extent rounds; a micrometre inside is exact enough
    inside = [[-t + e, -t + e, -t + e, 0.5, 0.5, 0.5],
              [3.5, 2.5, 0.0, 4.0 + t - e, 3.0 + t - e, 2.5 + t - e]]
    _box_layout(inside)  # at the tolerance: accepted
    for k, v in [(0, -t - 1e-6), (1, -t - 1e-6), (2, -t - 1e-6)]:
        b = [0.0, 0.0, 0.0, 0.5, 0.5, 0.5]
        b[k] = v
        with pytest.raises(InputError, match="by more than 0.05 m; move it inside$"):
            _box_layout([b])
    for k, limit in [(3, 4.0), (4, 3.0), (5, 2.5)]:
        b = [3.0, 2.0, 1.0, 3.5, 2.5, 2.0]
        b[k] = limit + t + 1e-6
        with pytest.raises(InputError, match=r"^layout: objects\[0\] \(nightstand\) box .* lies "
                                             r"outside the room \[0, 0, 0\]\.\.\[4\.0, 3\.0, 2\.5\]"):
            _box_layout([b])


def test_an_object_larger_than_the_room_is_told_to_shrink_not_move():
    with pytest.raises(InputError, match=r"it is 4\.2 m along X, larger than the room; shrink it "
                                         r"or enlarge room\.size$"):
        _box_layout([[-0.1, 0.0, 0.0, 4.1, 1.0, 1.0]])
    with pytest.raises(InputError, match=r"it is 2\.7 m along Z, larger than the room"):
        _box_layout([[0.0, 0.0, -0.1, 1.0, 1.0, 2.6]])
    # just inside the tolerance along X: "move it", not "shrink it" (it only sticks out)
    with pytest.raises(InputError, match="move it inside"):
        _box_layout([[0.5, 0.0, 0.0, 4.55, 1.0, 1.0]])


def test_every_object_outside_is_counted_and_the_first_five_after_the_first_named():
    out = [[4.5, 0.0, 0.0, 5.0, 0.5, 0.5]]
    with pytest.raises(InputError) as one:
        _box_layout(out)
    assert "more outside" not in str(one.value)
    for n, shown, dots in [(2, 1, False), (6, 5, False), (7, 5, True), (9, 5, True)]:
        with pytest.raises(InputError) as err:
            _box_layout(out * n)
        msg = str(err.value)
        assert f"; {n - 1} more outside: " in msg
        named = msg.split("more outside: ")[1]
        assert named.count("objects[") == shown
        assert named.startswith("objects[1] (nightstand)")
        assert named.endswith(", ...") == dots


def test_angle_bin_and_room_limits_are_exact():
    from pipeline.errors import MAX_LENGTH_M, MAX_OBJECTS

    obj = LayoutObject("nightstand", (1.5, 1.0, 0.0, 2.0, 1.5, 0.5), angle_bin=23)
    Layout((4.0, 3.0, 2.5), (obj,))  # bin 23 is the last valid one
    for bad in (24, -1):
        with pytest.raises(InputError, match=rf"angle_bin {bad} is out of range; use 0\.\.23$"):
            Layout((4.0, 3.0, 2.5), (LayoutObject("nightstand", obj.box, angle_bin=bad),))
    rug = (LayoutObject("rug", (0.0, 0.0, 0.0, 0.1, 0.1, 0.01)),)
    Layout((MAX_LENGTH_M, 1.0, 1.0), rug)  # a side of exactly the limit is accepted
    with pytest.raises(InputError, match="per side"):
        Layout((MAX_LENGTH_M * 1.0001, 1.0, 1.0), rug)
    Layout((0.5, 0.5, 0.5), rug)  # small rooms are valid (half a metre)
    many = tuple([LayoutObject("rug", (0.0, 0.0, 0.0, 0.1, 0.1, 0.01))] * MAX_OBJECTS)
    Layout((4.0, 3.0, 2.5), many)  # exactly the limit
    with pytest.raises(InputError, match=rf"objects; the limit is {MAX_OBJECTS}$"):
        Layout((4.0, 3.0, 2.5), many + many[:1])


def test_json_names_the_format_and_keeps_six_decimals():
    lay = _box_layout([[0.1234564, 0.0, 0.0, 0.5, 0.5, 0.5]], room=(4.0000004, 3.0, 2.5))
    doc = lay.to_json()
    assert doc["format"] == "sln-layout/1"
    assert doc["room"]["size"][0] == 4.0 and doc["objects"][0]["box"][0] == 0.123456


def test_unchecked_keeps_what_validation_would_refuse():
    """A generator's raw boxes (outside the room, bins past 23) are kept as they are, bins
    wrapped into 0..23 and attributes defaulting to 'none'."""
    boxes = np.array([[-1.0, 0.0, 0.0, 0.5, 0.5, 0.5], [3.0, 2.0, 0.0, 9.0, 2.5, 0.5]])
    lay = Layout.unchecked((4.0, 3.0, 2.5), ["desk", "chair"], boxes, [25, -1])
    np.testing.assert_array_equal(lay.boxes, boxes)
    assert lay.angle_bins.tolist() == [1, 23]
    assert [o.attribute for o in lay.objects] == ["none", "none"]
    assert list(lay.classes) == ["desk", "chair"]
    with pytest.raises(InputError):
        lay.validate()
    with pytest.raises(ValueError):
        Layout.unchecked((4.0, 3.0, 2.5), ["desk"], boxes, [0, 0])  # one class for two boxes
