"""3D-FRONT (ATISS boxes.npz) loader, on fixtures written here in ATISS's format."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pipeline.graph import vocab
from pipeline.errors import InputError
from pipeline.data.front3d import (ATISS_BEDROOM_CLASSES, load_front3d_dir, load_front3d_room,
    read_class_labels)
from pipeline.data.layout import Layout
from pipeline.data.procedural import generate_room


def write_atiss_npz(path, classes, labels, centres_world, half_sizes, angles, floor_xz,
                    floor_y=0.0, scene_id="Bedroom-1"):
    """An ATISS-style boxes.npz: y up, translations relative to the floor plan centroid.

    centres_world: (N, 3) box centres (x, y, z) in ATISS world coordinates; half_sizes (N, 3)
    along the object's x, y (up), z; floor_xz: (V, 2) floor polygon corners.
    """
    onehot = np.zeros((len(classes), len(labels)), np.float32)
    for i, c in enumerate(classes):
        onehot[i, labels.index(c)] = 1
    floor_xz = np.asarray(floor_xz, np.float64)
    verts = np.stack([floor_xz[:, 0], np.full(len(floor_xz), floor_y), floor_xz[:, 1]], 1)
    centroid = (verts.min(0) + verts.max(0)) / 2
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path, uids=np.array([f"u{i}" for i in range(len(classes))]),
        jids=np.array([f"j{i}" for i in range(len(classes))]), scene_id=np.array(scene_id),
        scene_uid=np.array("uid"), scene_type=np.array("bedroom"), json_path=np.array("x.json"),
        room_layout=np.zeros((8, 8, 1), np.uint8), floor_plan_vertices=verts.astype(np.float32),
        floor_plan_faces=np.array([[0, 1, 2], [0, 2, 3]]), floor_plan_centroid=centroid,
        class_labels=onehot,
        translations=(np.asarray(centres_world) - centroid).astype(np.float32),
        sizes=np.asarray(half_sizes, np.float32),
        angles=np.asarray(angles, np.float32).reshape(-1, 1))


def layout_to_atiss(layout: Layout, path, labels, origin=(1.5, 0.2, -0.7)):
    """The inverse of the documented mapping: our room frame -> ATISS world, written as npz."""
    ox, oy, oz_max = origin  # ATISS x of our X = 0, floor y, ATISS z of our Y = 0
    b = layout.boxes
    c = (b[:, :3] + b[:, 3:]) / 2
    s = (b[:, 3:] - b[:, :3]) / 2
    centres = np.stack([c[:, 0] + ox, c[:, 2] + oy, oz_max - c[:, 1]], 1)
    half = np.stack([s[:, 0], s[:, 2], s[:, 1]], 1)
    yaw = layout.angle_bins * 2 * math.pi / 24
    yaw = np.where(yaw > math.pi, yaw - 2 * math.pi, yaw)  # ATISS z_angle lies in (-pi, pi]
    X, Y, _ = layout.room_size
    floor = [(ox, oz_max), (ox + X, oz_max), (ox + X, oz_max - Y), (ox, oz_max - Y)]
    write_atiss_npz(path, layout.classes, labels, centres, half, yaw, floor, floor_y=oy)


def test_default_class_list_is_atiss_bedroom_order():
    assert len(ATISS_BEDROOM_CLASSES) == 23
    assert ATISS_BEDROOM_CLASSES[:21] == tuple(sorted(vocab.FRONT_BEDROOM_CLASSES))
    assert ATISS_BEDROOM_CLASSES[0] == "armchair" and ATISS_BEDROOM_CLASSES[8] == "double_bed"
    assert ATISS_BEDROOM_CLASSES[-2:] == ("start", "end")


def test_hand_made_room_maps_axes_and_angles(tmp_path):
    labels = list(ATISS_BEDROOM_CLASSES)
    # Floor x in [1, 5], z in [-2, 1.5]: our room is 4 x 3.5; our Y = 1.5 - z.
    floor = [(1, -2), (5, -2), (5, 1.5), (1, 1.5)]
    write_atiss_npz(
        tmp_path / "room" / "boxes.npz",
        ["double_bed", "nightstand", "wardrobe", "start"], labels,
        centres_world=[(3.0, 0.5, 0.3), (1.3, 0.3, 0.9), (4.6, 1.1, -1.0), (0, 0, 0)],
        half_sizes=[(0.8, 0.5, 1.0), (0.25, 0.3, 0.2), (1.0, 1.1, 0.3), (0.1, 0.1, 0.1)],
        angles=[math.pi, math.pi / 2, -math.pi / 2, 0.0], floor_xz=floor)
    room = load_front3d_room(tmp_path / "room")
    lay = room.layout
    assert room.scene_id == "Bedroom-1"
    assert lay.room_size == (4.0, 3.5, 2.8)
    assert lay.classes == ["double_bed", "nightstand", "wardrobe"]
    assert room.skipped == ((3, "start"),) and room.source_rows == (0, 1, 2)
    # bed: centre (2.0, 1.2, 0.5); width 2*0.8 along X, depth 2*1.0 along Y, height 1.0
    np.testing.assert_allclose(lay.objects[0].box, [1.2, 0.2, 0.0, 2.8, 2.2, 1.0], atol=1e-6)
    # ATISS angle pi turns the +z front to -z, which is our +Y: bin 12
    assert lay.angle_bins.tolist() == [12, 6, 18]
    # the night stand turned +90 deg about +y faces ATISS +x = our +X: bin 6, front (1, 0)
    yaw = lay.objects[1].yaw
    assert (round(math.sin(yaw), 6), round(-math.cos(yaw), 6)) == (1.0, 0.0)
    assert room.clipped == 0
    np.testing.assert_allclose(room.floor_polygon.min(0), [0, 0])
    np.testing.assert_allclose(room.floor_polygon.max(0), [4, 3.5])
    assert load_front3d_room(tmp_path / "room", room_height=3.0).layout.room_size[2] == 3.0


def test_round_trip_of_generated_rooms(tmp_path):
    labels = list(vocab.OBJECT_CLASSES[1:]) + ["start", "end"]  # a caller's own class list
    for seed in range(5):
        layout = generate_room(seed)
        layout_to_atiss(layout, tmp_path / f"r{seed}" / "boxes.npz", labels)
        back = load_front3d_room(tmp_path / f"r{seed}", class_labels=labels,
                                 room_height=layout.room_size[2])
        assert back.clipped == 0
        assert back.layout.classes == layout.classes
        assert back.layout.angle_bins.tolist() == layout.angle_bins.tolist()
        np.testing.assert_allclose(back.layout.room_size, layout.room_size, atol=1e-5)
        np.testing.assert_allclose(back.layout.boxes, layout.boxes, atol=2e-5)
    rooms = load_front3d_dir(tmp_path, class_labels=labels)
    assert len(rooms) == 5


def test_default_labels_skip_classes_atiss_lacks(tmp_path):
    layout = generate_room(3)
    labels = list(vocab.OBJECT_CLASSES[1:]) + ["start", "end"]
    layout_to_atiss(layout, tmp_path / "boxes.npz", labels)
    with pytest.raises(InputError, match="class list has 23 names"):
        load_front3d_room(tmp_path / "boxes.npz")  # 27 columns, default list is 23
    # same file read with a 27-name list where our extra classes carry foreign names
    foreign = ["lamp" if c == "table_lamp" else "tv" if c == "television" else c for c in labels]
    room = load_front3d_room(tmp_path / "boxes.npz", class_labels=foreign)
    assert not {"table_lamp", "television"} & set(room.layout.classes)
    assert {lab for _, lab in room.skipped} <= {"lamp", "tv"}
    mapped = load_front3d_room(tmp_path / "boxes.npz", class_labels=foreign,
                               class_map={"lamp": "table_lamp", "tv": "television"})
    assert mapped.layout.classes == layout.classes
    if any(c in ("table_lamp", "television") for c in layout.classes):
        with pytest.raises(InputError, match="class_map"):
            load_front3d_room(tmp_path / "boxes.npz", class_labels=foreign, unknown="error")


def test_boxes_outside_the_floor_plan_are_clipped(tmp_path):
    write_atiss_npz(tmp_path / "boxes.npz", ["wardrobe"], list(ATISS_BEDROOM_CLASSES),
                    [(0.1, 1.0, 0.0)], [(0.5, 1.0, 0.3)], [0.0], [(0, -1), (3, -1), (3, 1), (0, 1)])
    room = load_front3d_room(tmp_path / "boxes.npz")
    assert room.clipped == 1 and room.layout.objects[0].box[0] == pytest.approx(0.0)
    with pytest.raises(InputError, match="outside the room"):
        load_front3d_room(tmp_path / "boxes.npz", clip_to_room=False)


def test_bad_files(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_front3d_room(tmp_path / "nope.npz")
    np.savez(tmp_path / "partial.npz", class_labels=np.eye(23)[:1])
    with pytest.raises(InputError, match="missing key 'translations'"):
        load_front3d_room(tmp_path / "partial.npz")
    write_atiss_npz(tmp_path / "two.npz", ["desk"], list(ATISS_BEDROOM_CLASSES),
                    [(1, 0.4, 0)], [(0.6, 0.4, 0.3)], [0.0], [(0, -1), (3, -1), (3, 1), (0, 1)])
    data = dict(np.load(tmp_path / "two.npz"))
    data["class_labels"] = data["class_labels"] * 0.5
    np.savez(tmp_path / "soft.npz", **data)
    with pytest.raises(InputError, match="not one-hot"):
        load_front3d_room(tmp_path / "soft.npz")
    with pytest.raises(InputError, match="no \\*/boxes.npz"):
        load_front3d_dir(tmp_path)


def test_read_class_labels(tmp_path):
    stats = tmp_path / "dataset_stats.txt"
    stats.write_text(json.dumps({"class_labels": list(ATISS_BEDROOM_CLASSES)}))
    assert read_class_labels(stats) == ATISS_BEDROOM_CLASSES
    stats.write_text("{}")
    with pytest.raises(InputError, match="class_labels"):
        read_class_labels(stats)
