"""Camera: the paper's default pose, matrices and their conventions, JSON round trip."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.render.camera import Camera
from pipeline.errors import InputError

ROOM = (4.0, 3.6, 2.7)


def test_default_camera_is_the_papers():
    cam = Camera.for_room(ROOM, 96)
    assert cam.origin == pytest.approx((2.0, 0.02, 1.35))
    _, _, forward = cam.basis()
    assert forward == pytest.approx([0.0, math.cos(0.4), -math.sin(0.4)])
    assert cam.fov_deg == 104.0 and (cam.width, cam.height) == (96, 96)
    # The room's far corners at floor level are in view, the wall behind the camera is not.
    uv, z = cam.project(np.array([[0.0, 3.6, 0.0], [4.0, 3.6, 0.0], [2.0, 3.6, 2.7]]))
    assert np.all(z > 0) and np.all((uv >= 0) & (uv <= 96))



@pytest.mark.parametrize("wall, eye, forward", [
    ("near", (2.0, 0.02), (0.0, 1.0)),
    ("far", (2.0, 3.58), (0.0, -1.0)),
    ("left", (0.02, 1.8), (1.0, 0.0)),
    ("right", (3.98, 1.8), (-1.0, 0.0)),
])
def test_the_camera_at_each_wall_looks_across_the_room(wall, eye, forward):
    cam = Camera.for_room(ROOM, 32, wall=wall)
    assert cam.origin == pytest.approx((*eye, 1.35))
    _, _, f = cam.basis()
    c = math.cos(0.4)
    assert f == pytest.approx([forward[0] * c, forward[1] * c, -math.sin(0.4)])
    # the floor's far edge, across the room from the wall, is in view
    far = np.array([[eye[0] + forward[0] * 3.5, eye[1] + forward[1] * 3.5, 0.0]])
    uv, z = cam.project(far)
    assert z[0] > 0 and np.all((uv >= 0) & (uv <= 32))


def test_an_unknown_wall_is_refused():
    with pytest.raises(InputError, match="wall must be one of near, far, left, right"):
        Camera.for_room(ROOM, 8, wall="ceiling")

def test_matrices_are_consistent():
    cam = Camera(origin=(1.0, 0.5, 1.2), target=(2.5, 3.0, 0.8), fov_deg=80, width=64, height=48)
    w2c = cam.world_to_camera()
    rot = w2c[:3, :3]
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    np.testing.assert_allclose(w2c @ np.r_[cam.origin, 1.0], [0, 0, 0, 1], atol=1e-12)
    uv, z = cam.project(np.array([cam.target]))
    np.testing.assert_allclose(uv[0], [32.0, 24.0], atol=1e-9)  # principal point = centre
    # A point at half the horizontal fov to the right lands on the right image border, and
    # "up" in the world is up (smaller v) in the image.
    right, down, forward = cam.basis()
    edge = np.asarray(cam.origin) + forward + math.tan(math.radians(40)) * right
    uv, _ = cam.project(edge[None])
    assert uv[0, 0] == pytest.approx(64.0)
    uv_up, _ = cam.project((np.asarray(cam.origin) + forward + 0.1 * np.array([0, 0, 1]))[None])
    assert uv_up[0, 1] < 24.0
    assert cam.vertical_fov_deg < cam.fov_deg


def test_openexr_matrices_follow_the_standard():
    cam = Camera.for_room(ROOM, 32).with_resolution(40, 30)
    p = np.array([1.3, 2.9, 0.4])
    cv = cam.world_to_camera() @ np.r_[p, 1]
    rm = np.r_[p, 1] @ cam.world_to_camera_openexr()  # row vector, y up
    np.testing.assert_allclose(rm[:3], cv[:3] * [1, -1, 1], atol=1e-5)
    assert cam.world_to_camera_openexr().flags.c_contiguous
    ndc = np.r_[p, 1] @ cam.world_to_ndc_openexr()
    uv, _ = cam.project(p[None])
    np.testing.assert_allclose(ndc[:2] / ndc[3], uv[0] / [40, 30], atol=1e-5)


def test_ray_length_per_z():
    cam = Camera.for_room(ROOM, 16)
    scale = cam.ray_length_per_z()
    assert scale.shape == (16, 16) and scale.min() >= 1.0
    f = cam.focal_px
    assert scale[0, 0] == pytest.approx(math.sqrt(1 + 2 * (7.5 / f) ** 2))


def test_json_round_trip():
    cam = Camera(origin=(1.0, 0.5, 1.2), target=(2.5, 3.0, 0.8), up=(0, 0, 1), fov_deg=75.5,
                 width=33, height=21)
    assert Camera.from_json(cam.to_json()) == cam


@pytest.mark.parametrize("change, match", [
    ({"fov_deg": 190}, "fov_deg"),
    ({"width": 0}, "width"),
    ({"target": [2.0, 0.02, 1.35]}, "equals origin"),
    ({"up": [0, 1, 0]}, "parallel"),
    ({"origin": [1, "a", 2]}, "origin"),
    ({"format": "other/1"}, "format"),
])
def test_bad_camera_json_is_rejected(change, match):
    data = Camera.for_room(ROOM, 8).to_json()
    data["target"] = [2.0, 1.0, 1.35] if "up" in change else data["target"]
    data.update(change)
    with pytest.raises(InputError, match=match):
        Camera.from_json(data)


def test_missing_camera_key():
    data = Camera.for_room(ROOM, 8).to_json()
    del data["fov_deg"]
    with pytest.raises(InputError, match="missing"):
        Camera.from_json(data)
