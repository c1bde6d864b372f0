"""The procedural bedroom generator: determinism, validity and the designer rules."""
from __future__ import annotations

import json
import math
from collections import Counter

import numpy as np
import pytest

from pipeline.graph import vocab
from pipeline.errors import InputError
from pipeline.data.layout import Layout, footprint_bounds
from pipeline.data.procedural import (GeneratorSettings, generate_json_lines, generate_room,
    generate_split_rooms, room_seed)
from pipeline.data.relations import relation_matrix

P = vocab.PREDICATES
ON = vocab.PREDICATE_INDEX["on"]
BEDS = {"double_bed", "single_bed", "kids_bed"}
HANGING = {"ceiling_lamp", "pendant_lamp"}
# Furniture that must have its back to a wall and face into the room.
WALL_CLASSES = BEDS | {"nightstand", "wardrobe", "cabinet", "children_cabinet", "bookshelf",
                       "shelf", "dressing_table", "desk", "tv_stand", "sofa"}
# Class pairs that are placed flush on purpose (and the rug under things).
TOUCH_OK = {frozenset(p) for p in [("nightstand", "double_bed"), ("nightstand", "single_bed"),
                                   ("nightstand", "kids_bed"), ("chair", "desk"),
                                   ("stool", "dressing_table"),
                                   ("dressing_chair", "dressing_table"), ("wardrobe",)]}


@pytest.fixture(scope="module")
def rooms() -> list[Layout]:
    return generate_split_rooms(12345, range(300))


@pytest.fixture(scope="module")
def variety_rooms() -> list[Layout]:
    return generate_split_rooms(12345, range(300), GeneratorSettings(variety=1.0))


def _front(angle_bin: int) -> np.ndarray:
    yaw = angle_bin * 2 * math.pi / vocab.NUM_ANGLE_BINS
    return np.array([math.sin(yaw), -math.cos(yaw)])


def test_same_seed_same_room_and_seeds_differ():
    a, b = generate_room(7), generate_room(7)
    assert a.to_json() == b.to_json()
    assert generate_room(8).to_json() != a.to_json()
    g1 = generate_room(np.random.default_rng(3))
    g2 = generate_room(np.random.default_rng(3))
    assert g1.to_json() == g2.to_json()


def test_room_i_independent_of_range_and_workers():
    seed = 99
    all_lines = generate_json_lines(seed, 0, 12, workers=1)
    assert generate_json_lines(seed, 5, 12, workers=1) == all_lines[5:]
    # a worker pool (tiny chunks so the pool is really used) gives the same rooms in order
    assert generate_json_lines(seed, 0, 12, workers=2, chunk=3) == all_lines
    assert room_seed(seed, 4) != room_seed(seed, 5) != room_seed(seed + 1, 4)


def test_json_round_trip_is_exact(rooms):
    for layout in rooms[:50]:
        again = Layout.from_json(json.loads(json.dumps(layout.to_json())))
        assert again == layout


def test_room_sizes_and_object_counts(rooms):
    counts = np.array([r.num_objects for r in rooms])
    assert counts.min() >= 4 and counts.max() <= 18
    assert 11.5 <= counts.mean() <= 14.5  # the paper's SUNCG bedrooms: 13.15
    sides = np.array([r.room_size for r in rooms])  # (R, 3)
    assert np.all((2.4 <= sides[:, :2]) & (sides[:, :2] <= 7.0))
    assert np.all((2.5 <= sides[:, 2]) & (sides[:, 2] <= 3.2))
    # the whole range is used, small single rooms and large master bedrooms alike
    assert sides[:, :2].min() < 2.7 and sides[:, :2].max() > 6.5


def test_class_frequencies(rooms):
    per_room = Counter(c for r in rooms for c in set(r.classes))
    assert set(per_room) == set(vocab.OBJECT_CLASSES[1:]), "every class appears"
    n = len(rooms)
    assert sum(any(c in BEDS for c in r.classes) for r in rooms) >= 0.95 * n
    assert per_room["nightstand"] >= 0.8 * n and per_room["wardrobe"] >= 0.75 * n
    with_cc = [r for r in rooms if "children_cabinet" in r.classes]
    assert np.mean(["kids_bed" in r.classes for r in with_cc]) >= 0.9  # kids furniture, kids rooms
    kids = [r for r in rooms if "kids_bed" in r.classes]
    assert kids and np.mean(["children_cabinet" in r.classes for r in kids]) > 0.5


@pytest.mark.parametrize("which", ["rooms", "variety_rooms"])
def test_inside_room_and_no_interpenetration(which, request):
    for r in request.getfixturevalue(which):
        b, a = r.boxes, r.angle_bins
        lo, hi = footprint_bounds(b, a)
        size = np.asarray(r.room_size)
        assert np.all(lo >= -1e-3) and np.all(hi <= size[:2] + 1e-3)
        assert np.all(b[:, 2] >= 0) and np.all(b[:, 5] <= size[2] + 1e-9)
        for i in range(len(b)):
            for j in range(i + 1, len(b)):
                ov = np.minimum(hi[i], hi[j]) - np.maximum(lo[i], lo[j])
                oz = min(b[i, 5], b[j, 5]) - max(b[i, 2], b[j, 2])
                if ov[0] > 1e-6 and ov[1] > 1e-6 and oz > 1e-6:
                    assert "rug" in (r.classes[i], r.classes[j]), (r.classes[i], r.classes[j])


@pytest.mark.parametrize("which", ["rooms", "variety_rooms"])
def test_support_floor_and_ceiling(which, request):
    """Every object stands on the floor, on another object's top, or hangs from the ceiling."""
    for r in request.getfixturevalue(which):
        b = r.boxes
        m = relation_matrix(b, r.angle_bins)
        for i, cls in enumerate(r.classes):
            if cls in HANGING:
                assert b[i, 5] == pytest.approx(r.room_size[2], abs=1e-6)
            elif b[i, 2] > 1e-9:
                j = int(np.argmax(m[i] == ON))
                assert m[i, j] == ON, f"{cls} floats"
                assert b[i, 2] == pytest.approx(b[j, 5], abs=1e-9)  # bottom exactly at the top
            if cls == "rug":
                assert b[i, 2] == 0 and b[i, 5] <= 0.021


def test_relations_of_the_designer_rules(rooms):
    for r in rooms:
        m = relation_matrix(r.boxes, r.angle_bins)
        c = r.classes
        for i, cls in enumerate(c):
            names = [P[m[i, j]] if j != i else None for j in range(len(c))]
            if cls == "nightstand":
                assert any("touching" in (names[j] or "") and c[j] in BEDS for j in range(len(c)))
            if cls == "table_lamp":
                assert any(names[j] == "on" and c[j] in {"nightstand", "desk", "dressing_table",
                                                          "cabinet", "children_cabinet", "shelf"}
                           for j in range(len(c)))
            if cls == "television":
                assert any(names[j] == "on" and c[j] == "tv_stand" for j in range(len(c)))
            if cls in {"double_bed", "single_bed", "kids_bed", "nightstand"}:
                assert not any(names[j] == "on" and c[j] == "rug" for j in range(len(c)))
        # nothing touches by accident: touching pairs are the flush ones or involve the rug
        for i in range(len(c)):
            for j in range(i + 1, len(c)):
                if "touching" in P[m[i, j]]:
                    pair = frozenset((c[i], c[j]))
                    assert "rug" in pair or pair in TOUCH_OK, (c[i], c[j])


def test_wall_furniture_backs_to_a_wall_and_faces_in(rooms):
    for r in rooms:
        X, Y, _ = r.room_size
        for o in r.objects:
            if o.cls not in WALL_CLASSES:
                continue
            assert o.angle_bin in (0, 6, 12, 18), o
            f = _front(o.angle_bin)
            back = o.center[:2] - f * o.size[1] / 2  # middle of the back edge
            # distance from the back to the wall behind it
            if o.angle_bin == 0:
                gap = Y - back[1]
            elif o.angle_bin == 6:
                gap = back[0]
            elif o.angle_bin == 12:
                gap = back[1]
            else:
                gap = X - back[0]
            assert -1e-3 <= gap <= 0.021, (o.cls, o.angle_bin, gap)


def test_tv_faces_the_bed_and_chairs_face_desks(rooms):
    n_tv = n_chair = 0
    for r in rooms:
        beds = [o for o in r.objects if o.cls in BEDS]
        for o in r.objects:
            if o.cls == "television" and beds:
                to_bed = beds[0].center[:2] - o.center[:2]
                assert np.dot(_front(o.angle_bin), to_bed) > 0
                n_tv += 1
        for d in (o for o in r.objects if o.cls == "desk"):
            f = _front(d.angle_bin)
            side_dir = np.array([-f[1], f[0]])
            for o in r.objects:
                rel = o.center[:2] - d.center[:2]
                ahead, side = np.dot(rel, f), np.dot(rel, side_dir)
                # a chair just in front of the desk faces it
                if o.cls == "chair" and d.size[1] / 2 < ahead < d.size[1] / 2 + 0.7 \
                        and abs(side) < d.size[0] / 2:
                    assert np.dot(_front(o.angle_bin), -f) > 0.7
                    n_chair += 1
    assert n_tv > 20 and n_chair > 20


def test_orientations_mostly_follow_walls(rooms):
    free = {"chair", "stool", "armchair", "plant", "table", "coffee_table", "dressing_chair"}
    bins = [o.angle_bin for r in rooms for o in r.objects if o.cls in free and o.box[2] == 0]
    off = np.mean([b % 6 != 0 for b in bins])
    assert 0.02 <= off <= 0.15
    allb = [o.angle_bin for r in rooms for o in r.objects]
    assert np.mean([b % 6 == 0 for b in allb]) > 0.95


def test_settings_are_checked():
    with pytest.raises(InputError, match="room_side_m"):
        GeneratorSettings(room_side_m=(6.0, 3.0))
    with pytest.raises(InputError, match="touch_gap_m"):
        GeneratorSettings(touch_gap_m=(0.0, 0.05))
    with pytest.raises(InputError, match="programme_weights"):
        GeneratorSettings(programme_weights=(("castle", 1.0),))
    with pytest.raises(InputError, match="seed"):
        generate_room("seven")  # type: ignore[arg-type]


def test_settings_change_the_rooms():
    only_kids = GeneratorSettings(programme_weights=(("kids", 1.0),), max_objects=10)
    rooms = [generate_room(i, only_kids) for i in range(30)]
    assert all(r.num_objects <= 10 for r in rooms)
    assert sum("kids_bed" in r.classes for r in rooms) >= 28


def test_no_variety_is_the_default_room():
    plain, zero = GeneratorSettings(), GeneratorSettings(variety=0.0)
    assert "variety" not in zero.to_json() and zero.to_json() == plain.to_json()
    assert "variety" in GeneratorSettings(variety=0.5).to_json()
    for i in range(20):
        assert generate_room(i, zero).to_json() == generate_room(i).to_json()
    with pytest.raises(InputError, match="variety"):
        GeneratorSettings(variety=1.5)


def _pairs(rooms, subject, obj):
    """Predicate counts of every (subject class, object class) pair in ``rooms``."""
    out = Counter()
    for r in rooms:
        m = relation_matrix(r.boxes, r.angle_bins)
        for i, ci in enumerate(r.classes):
            for j, cj in enumerate(r.classes):
                if i != j and ci in subject and cj in obj:
                    out[P[m[i, j]]] += 1
    return out


def test_variety_makes_what_the_rules_never_do(rooms, variety_rooms):
    """The extra arrangements: the bed on a rug, a rug apart from the bed, plants flush beside
    furniture; the default rooms have none of them."""
    def counts(which):
        bed_on_rug = _pairs(which, BEDS, {"rug"})["on"]
        # (a play rug or a sofa's rug may lie apart from a bed in the default rooms too)
        rug_apart = sum(n for p, n in _pairs(which, {"rug"}, BEDS).items()
                        if "touching" not in p and p not in ("inside", "surrounding"))
        plants = _pairs(which, {"plant"}, {"armchair", "desk", "wardrobe", "cabinet", "shelf",
                                           "tv_stand", "bookshelf", "dressing_table"})
        plant_flush = sum(n for p, n in plants.items() if "touching" in p)
        return bed_on_rug, rug_apart, plant_flush

    plain, varied = counts(rooms), counts(variety_rooms)
    assert plain[0] == 0 and plain[2] == 0, plain
    assert varied[0] >= 20 and varied[2] >= 20 and varied[1] >= 2 * plain[1] + 10, varied


def test_variety_keeps_rugs_and_plants_in_the_default_size_range(rooms, variety_rooms):
    """The extra arrangements use the catalogue's sizes: every rug and plant of the variety
    rooms lies in the plausible range (as the metrics define it) the default rooms give it."""
    from pipeline.data.sizes import class_size_ranges

    ranges = class_size_ranges(rooms)
    for r in variety_rooms:
        size = r.boxes[:, 3:] - r.boxes[:, :3]  # (O, 3)
        for cls, sz in zip(r.classes, size):
            if cls not in ("rug", "plant"):
                continue
            lo, hi = np.array(ranges[cls]["low"]), np.array(ranges[cls]["high"])
            assert np.all(sz >= lo - 1e-6) and np.all(sz <= hi + 1e-6), (cls, sz, lo, hi)
