"""Layout validation word for word: each refusal's full message, and the report of what lies
outside the room when the fast check and the report could disagree.

The messages are the user's interface (one line naming the field and the fix), so they are
pinned exactly; tests/test_layout.py checks the rules with patterns.
"""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.data.layout import Layout, LayoutObject, layouts_from_arrays, load_layout
from pipeline.errors import InputError
from pipeline.graph import vocab

BED = {"class": "double_bed", "box": [0.5, 0.5, 0.0, 2.0, 2.5, 0.6]}
UNIT = [0, 0, 0, 1, 1, 1]


def _doc(**changes) -> dict:
    doc = {"format": "sln-layout/1", "room": {"size": [4.0, 3.0, 2.6]}, "objects": [dict(BED)]}
    doc.update(changes)
    return doc


def _one(**item) -> dict:
    return _doc(objects=[{"class": "double_bed", "box": UNIT, **item}])


ROOM = "the room [0, 0, 0]..[4.0, 3.0, 2.6]"
JSON_CASES = [
    ([], "layout: expected a JSON object, got list"),
    (_doc(format="sln-layout/9"),
     "layout: unsupported format 'sln-layout/9'; expected 'sln-layout/1'"),
    ({"objects": [BED]}, 'layout: missing "room": {"size": [X, Y, Z]} (metres)'),
    (_doc(room={}), 'layout: missing "room": {"size": [X, Y, Z]} (metres)'),
    (_doc(room={"size": [4, 3]}), "layout: room.size must be [X, Y, Z] numbers, got [4, 3]"),
    (_doc(room={"size": [4, "3", 2.6]}),
     "layout: room.size must be [X, Y, Z] numbers, got [4, '3', 2.6]"),
    (_doc(room={"size": [4, 10**400, 2.6]}),
     "layout: room.size holds 1000000000...00000000000, beyond the limit of 1000 m"),
    (_doc(room={"size": [4, 1001, 2.6]}),
     "layout: room.size [4.0, 1001.0, 2.6] exceeds the limit of 1000 m per side"),
    (_doc(room={"size": [4, 0, 2.6]}),
     "layout: room.size must be three positive finite numbers [X, Y, Z] in metres, got "
     "[4.0, 0.0, 2.6]"),
    ({"room": {"size": [4, 3, 2.6]}}, "layout: missing 'objects' list"),
    (_doc(objects=[]), "layout: 'objects' is empty; a layout needs at least one object"),
    (_doc(objects=[BED] * 201), "layout: 201 objects; the limit is 200"),
    (_doc(objects=[3]), "layout: objects[0] must have 'class' and 'box', got 3"),
    (_doc(objects=[{"class": "double_bed"}]),
     "layout: objects[0] must have 'class' and 'box', got {'class': 'double_bed'}"),
    (_doc(objects=[{"box": UNIT}]),
     "layout: objects[0] must have 'class' and 'box', got {'box': [0, 0, 0, 1, 1, 1]}"),
    (_one(box=[0, 0, 0, 1, 1]),
     "layout: objects[0].box must be 6 numbers [minx, miny, minz, maxx, maxy, maxz], got "
     "[0, 0, 0, 1, 1]"),
    (_one(box=[0, 0, 0, 1, 1, 10**400]),
     "layout: objects[0].box holds 1000000000...00000000000, beyond the limit of 1000 m"),
    (_one(box=[0, 0, 0, 1, 1, 1001]),
     "layout: objects[0].box [0.0, 0.0, 0.0, 1.0, 1.0, 1001.0] has coordinates beyond the "
     "limit of +-1000 m"),
    (_one(box=[1.123456, 0, 0, 0.5, 1, 1]),
     "layout: objects[0].box [1.1235, 0.0, 0.0, 0.5, 1.0, 1.0] is inverted or flat; each max "
     "must exceed its min"),
    (_one(angle_bin="3"), "layout: objects[0].angle_bin must be an integer 0..23, got '3'"),
    (_one(angle_bin=True), "layout: objects[0].angle_bin must be an integer 0..23, got True"),
    (_one(angle_bin=24), "layout: objects[0].angle_bin 24 is out of range; use 0..23"),
    (_one(angle_bin=-1), "layout: objects[0].angle_bin -1 is out of range; use 0..23"),
    (_doc(objects=[{"class": 5, "box": UNIT}]),
     "layout: objects[0].class must be a name (a string), got 5"),
    (_one(attribute=5), "layout: objects[0].attribute must be a name (a string), got 5"),
    (_one(attribute="huge"),
     "layout: objects[0].attribute: unknown attribute 'huge'; use one of 'none', 'tall', "
     "'short', 'large', 'small'"),
    (_one(box=[3.5, 0, 0, 4.5, 1, 1]),
     f"layout: objects[0] (double_bed) box [3.5, 0.0, 0.0, 4.5, 1.0, 1.0] at angle bin 0 lies "
     f"outside {ROOM} by more than 0.05 m; move it inside"),
    (_one(box=[3.123456, 0, 0, 4.5, 1, 1]),
     f"layout: objects[0] (double_bed) box [3.123, 0.0, 0.0, 4.5, 1.0, 1.0] at angle bin 0 "
     f"lies outside {ROOM} by more than 0.05 m; move it inside"),
    (_one(box=[0, 0, 0, 5, 1, 1]),
     f"layout: objects[0] (double_bed) box [0.0, 0.0, 0.0, 5.0, 1.0, 1.0] at angle bin 0 lies "
     f"outside {ROOM}: it is 5 m along X, larger than the room; shrink it or enlarge room.size"),
    (_one(box=[0, 0, 0, 1, 1, 3]),
     f"layout: objects[0] (double_bed) box [0.0, 0.0, 0.0, 1.0, 1.0, 3.0] at angle bin 0 lies "
     f"outside {ROOM}: it is 3 m along Z, larger than the room; shrink it or enlarge room.size"),
    (_one(box=[0, 0, -0.2, 1, 1, 1]),
     f"layout: objects[0] (double_bed) box [0.0, 0.0, -0.2, 1.0, 1.0, 1.0] at angle bin 0 "
     f"lies outside {ROOM} by more than 0.05 m; move it inside"),
    # 3 m along X fits, but turned a quarter (bin 6) it spans 3 m along Y as well: 0..3.05.
    (_one(box=[0, 0, 0, 3.0, 0.4, 1], angle_bin=6),
     f"layout: objects[0] (double_bed) box [0.0, 0.0, 0.0, 3.0, 0.4, 1.0] at angle bin 6 lies "
     f"outside {ROOM} by more than 0.05 m; move it inside"),
    (_doc(objects=[{"class": "double_bed", "box": [3.5, 0, 0, 4.5, 1, 1]},
                   {"class": "desk", "box": [-1, 0, 0, 0.5, 1, 1]}]),
     f"layout: objects[0] (double_bed) box [3.5, 0.0, 0.0, 4.5, 1.0, 1.0] at angle bin 0 lies "
     f"outside {ROOM} by more than 0.05 m; move it inside; 1 more outside: objects[1] (desk)"),
    (_doc(objects=[{"class": "chair", "box": [3.5, 0, 0, 4.5, 1, 1]}] * 8),
     f"layout: objects[0] (chair) box [3.5, 0.0, 0.0, 4.5, 1.0, 1.0] at angle bin 0 lies "
     f"outside {ROOM} by more than 0.05 m; move it inside; 7 more outside: objects[1] (chair), "
     "objects[2] (chair), objects[3] (chair), objects[4] (chair), objects[5] (chair), ..."),
]


@pytest.mark.parametrize("doc, message", JSON_CASES)
def test_from_json_refuses_with_this_exact_message(doc, message):
    with pytest.raises(InputError) as err:
        Layout.from_json(doc)
    assert str(err.value) == message


def test_an_unknown_class_is_named_with_the_field_first():
    with pytest.raises(InputError) as err:
        Layout.from_json(_doc(objects=[{"class": "spaceship", "box": UNIT}]))
    assert str(err.value).startswith(
        "layout: objects[0].class: unknown object class 'spaceship'; use one of 'armchair', ")
    with pytest.raises(InputError) as err:
        Layout((4.0, 3.0, 2.6), (LayoutObject(vocab.ROOM_CLASS, (0, 0, 0, 1, 1, 1)),))
    assert str(err.value).startswith(
        f"layout: objects[0].class: unknown object class {vocab.ROOM_CLASS!r}")


def test_a_layout_file_error_names_the_file(tmp_path):
    path = tmp_path / "room.json"
    path.write_text('{"room": {"size": [4, 3, 2.6]}}')
    with pytest.raises(InputError) as err:
        load_layout(path)
    assert str(err.value) == f"{path}: layout: missing 'objects' list"


UNIT_BED = (LayoutObject("double_bed", (0, 0, 0, 1, 1, 1)),)
CONSTRUCTOR_CASES = [
    (lambda: Layout((4, 10**400, 2.6), UNIT_BED),
     "layout: a number of room.size or of a box is too large (the limit is 1000 m)"),
    (lambda: Layout((4, 3, 2.6), (LayoutObject("double_bed", (0, 0, 0, 1, 1, 10**400)),)),
     "layout: a number of room.size or of a box is too large (the limit is 1000 m)"),
    (lambda: Layout.from_arrays((4, 10**400, 2.6), ["double_bed"], np.array([UNIT]), [0]),
     "layout: a number of room.size or of a box is too large (the limit is 1000 m)"),
    (lambda: Layout((4, 3, 2.6), (LayoutObject("double_bed", (0, 0, float("nan"), 1, 1, 1)),)),
     "layout: objects[0].box must be 6 finite numbers [minx, miny, minz, maxx, maxy, maxz], "
     "got [0.0, 0.0, nan, 1.0, 1.0, 1.0]"),
    (lambda: Layout((4, float("inf"), 2.6), UNIT_BED),
     "layout: room.size must be three positive finite numbers [X, Y, Z] in metres, got "
     "[4.0, inf, 2.6]"),
    (lambda: Layout((4, 3), UNIT_BED),
     "layout: room.size must be three positive finite numbers [X, Y, Z] in metres, got "
     "[4.0, 3.0]"),
    (lambda: Layout((4, 3, 2.6), (LayoutObject("double_bed", (0, 0, 0, 1, 1)),)),
     "layout: objects[0].box must be 6 finite numbers [minx, miny, minz, maxx, maxy, maxz], "
     "got [0.0, 0.0, 0.0, 1.0, 1.0]"),
    (lambda: Layout((4, 3, 2.6), UNIT_BED * 201), "layout: 201 objects; the limit is 200"),
    (lambda: Layout((4, 3, 2.6), (LayoutObject("double_bed", (0, 0, 0, 1, 1, 1), 24),)),
     "layout: objects[0].angle_bin 24 is out of range; use 0..23"),
    (lambda: Layout.from_arrays((4, 3, 2.6), ["desk"], np.array([[3.5, 0, 0, 4.5, 1, 1]]), [0]),
     f"layout: objects[0] (desk) box [3.5, 0.0, 0.0, 4.5, 1.0, 1.0] at angle bin 0 lies "
     f"outside {ROOM} by more than 0.05 m; move it inside"),
]


@pytest.mark.parametrize("build, message", CONSTRUCTOR_CASES)
def test_construction_refuses_with_this_exact_message(build, message):
    with pytest.raises(InputError) as err:
        build()
    assert str(err.value) == message


def test_layouts_from_arrays_names_both_shapes_when_either_is_wrong():
    room, none = [(4.0, 3.0, 2.6)], [["none", "none"]]
    with pytest.raises(ValueError) as err:  # one box too many
        layouts_from_arrays(room, [["double_bed", "desk"]], np.zeros((3, 6)), np.zeros(3), none)
    assert str(err.value) == ("layouts_from_arrays: 2 objects but boxes (3, 6) and angle_bins "
                              "(3,)")
    with pytest.raises(ValueError) as err:  # boxes right, one bin too many
        layouts_from_arrays(room, [["double_bed"]], np.zeros((1, 6)), np.zeros(2), [["none"]])
    assert str(err.value) == ("layouts_from_arrays: 1 objects but boxes (1, 6) and angle_bins "
                              "(2,)")


# ------------------------------------------------------------------ the report of what is out
# Validation checks all objects at once and, when that fails, walks them one by one to name
# the problem. The walk must find exactly the objects the fast check refused: objects close to
# a wall but inside the tolerance are not "outside", on any side.
def _report_of(boxes, tolerance=0.05, room=(4.0, 3.0, 2.6)) -> str:
    lay = Layout.unchecked(room, ["nightstand"] * len(boxes), np.array(boxes, float),
                           [0] * len(boxes))
    with pytest.raises(InputError) as err:
        lay.validate(tolerance)
    return str(err.value)


OUT = [4.5, 0.5, 0.5, 5.0, 1.0, 1.0]  # 1 m past the X wall


@pytest.mark.parametrize("near_wall", [
    [0.01, 0.01, 0.01, 0.5, 0.5, 0.5],        # close to the three walls at 0, inside them
    [3.5, 2.5, 2.0, 3.99, 2.99, 2.59],        # close to the far walls and the ceiling
    [-0.04, -0.04, -0.04, 0.5, 0.5, 0.5],     # sticking out by less than the tolerance
    [3.5, 2.5, 2.0, 4.04, 3.04, 2.64],
])
def test_only_objects_beyond_the_tolerance_are_reported(near_wall):
    message = _report_of([near_wall, OUT])
    assert message.startswith("layout: objects[1] (nightstand) box [4.5, 0.5, 0.5, 5.0, 1.0, 1.0]")
    assert "more outside" not in message


def test_the_tolerance_itself_is_inside_on_every_side():
    # Binary-exact numbers: a tolerance of 0.25 m and boxes that end exactly 0.25 m out.
    at_low = [-0.25, -0.25, -0.25, 0.5, 0.5, 0.5]
    at_high = [3.25, 2.25, 1.75, 4.25, 3.25, 2.75]
    room = (4.0, 3.0, 2.5)
    Layout.unchecked(room, ["nightstand"] * 2, np.array([at_low, at_high]), [0, 0]).validate(0.25)
    message = _report_of([at_low, at_high, OUT], tolerance=0.25, room=room)
    assert message.startswith("layout: objects[2] (nightstand)")
    assert message.endswith("by more than 0.25 m; move it inside")


def test_a_coordinate_of_exactly_the_limit_is_not_beyond_it():
    """In a room of the largest side a box may end at 1000 m; the report walks past it to the
    object that is really out."""
    at_limit = [999.0, 0.0, 0.0, 1000.0, 1.0, 1.0]
    Layout.unchecked((1000.0, 2.0, 2.0), ["nightstand"], np.array([at_limit]), [0]).validate()
    message = _report_of([at_limit, [998.0, 1.5, 0.0, 999.0, 2.5, 1.0]], room=(1000.0, 2.0, 2.0))
    assert message.startswith("layout: objects[1] (nightstand) box [998.0, 1.5, 0.0, 999.0, ")


def test_from_json_takes_exactly_the_object_limit():
    from pipeline.errors import MAX_OBJECTS

    rug = {"class": "rug", "box": [0, 0, 0, 0.1, 0.1, 0.01]}
    assert Layout.from_json(_doc(objects=[rug] * MAX_OBJECTS)).num_objects == MAX_OBJECTS


def test_a_malformed_layout_file_is_named_as_a_layout(tmp_path):
    path = tmp_path / "room.json"
    path.write_text('{"room": ')
    with pytest.raises(InputError) as err:
        load_layout(path)
    assert str(err.value) == (f"layout file {str(path)!r} is not valid JSON (line 1, column 10: "
                              "Expecting value); fix the syntax")


def test_footprint_corners_rotate_the_half_extents():
    from pipeline.data.layout import footprint_bounds, footprint_corners

    # A 4 x 2 box centred at (10, 20), turned 90 degrees (bin 6): half extents (2, 1) become
    # (1, 2) along x and y; the corners, counter-clockwise from the box's own (-, -) corner.
    box = np.array([[8.0, 19.0, 0.0, 12.0, 21.0, 1.0]])
    corners = footprint_corners(box, np.array([6]))
    np.testing.assert_allclose(corners[0], [[11, 18], [11, 22], [9, 22], [9, 18]], atol=1e-12)
    lo, hi = footprint_bounds(box, np.array([6]))
    np.testing.assert_allclose(np.r_[lo[0], hi[0]], [9, 18, 11, 22], atol=1e-12)


def test_footprint_bounds_of_an_infinite_box_come_from_its_corners():
    from pipeline.data.layout import footprint_bounds, footprint_corners

    box = np.array([[0.0, 0.0, 0.0, np.inf, 1.0, 1.0], [0.0, 0.0, 0.0, 2.0, 1.0, 1.0]])
    bins = np.array([0, 3])
    with np.errstate(all="ignore"):
        corners = footprint_corners(box, bins)
        lo, hi = footprint_bounds(box, bins)
    np.testing.assert_array_equal(lo, corners.min(1))
    np.testing.assert_array_equal(hi, corners.max(1))
    assert lo.shape == hi.shape == (2, 2)


def test_clip_moves_only_what_sticks_out():
    from pipeline.data.layout import clip_boxes_to_room

    boxes = np.array([[0.5, 0.5, 0.0, 1.0, 1.0, 0.5],     # inside, off the walls: unmoved
                      [-0.25, 0.5, 0.0, 0.75, 1.0, 0.5],  # 0.25 m out at x = 0: moved in
                      [3.5, 2.5, 0.0, 4.5, 3.25, 0.5]])   # out at both far walls
    out = clip_boxes_to_room(boxes, np.zeros(3, int), (4.0, 3.0, 2.5))
    np.testing.assert_allclose(out, [[0.5, 0.5, 0.0, 1.0, 1.0, 0.5],
                                     [0.0, 0.5, 0.0, 1.0, 1.0, 0.5],
                                     [3.0, 2.25, 0.0, 4.0, 3.0, 0.5]])


def test_layouts_from_arrays_with_a_bad_room_reports_that_layout():
    """A room that is not three numbers cannot be stacked with the others; each layout is then
    checked alone, and the bad one says what is wrong with its room."""
    box = np.array([[0.5, 0.5, 0.0, 1.0, 1.0, 0.5]])
    with pytest.raises(InputError) as err:
        layouts_from_arrays([(4.0, 3.0)], [["desk"]], box, np.zeros(1), [["none"]])
    assert str(err.value) == ("layout: room.size must be three positive finite numbers [X, Y, "
                              "Z] in metres, got [4.0, 3.0]")
    good = layouts_from_arrays([(4.0, 3.0, 2.5), (5.0, 4.0, 2.5)], [["desk"], ["chair"]],
                               np.r_[box, box], np.zeros(2), [["none"], ["none"]])
    assert [lay.room_size for lay in good] == [(4.0, 3.0, 2.5), (5.0, 4.0, 2.5)]
    with pytest.raises(ValueError):  # two rooms for one layout's objects
        layouts_from_arrays([(4.0, 3.0, 2.5), (5.0, 4.0, 2.5)], [["desk"]], box, np.zeros(1),
                            [["none"]])
