"""The pinhole camera that renders a room: pose, field of view, resolution, and its matrices.

The default (:meth:`Camera.for_room`) follows the paper's refinement setup: the camera stands
inside the room against the near ``y = 0`` wall, centred in x, at mid height, looks towards
``+Y`` pitched down by 0.4 rad, with a 104 degree horizontal field of view. With a square image
that sees the floor from about 0.4 m in front of the wall, both side walls, the back wall and a
strip of ceiling in a 4 x 3.6 x 2.7 m room.

Coordinate conventions of the matrices (documented once here, used by the renderer and the
target EXR):

* **world**: the room frame of :mod:`pipeline.data.layout` (metres, Z up, origin at the room's min
  corner).
* **camera** (:meth:`Camera.world_to_camera`, OpenCV convention): x to the right of the image,
  y down the image, z along the viewing direction (points in front of the camera have z > 0).
* **pixels** (:meth:`Camera.intrinsics`): ``[u, v, 1]^T ~ K [x, y, z]^T`` with u to the right and
  v downwards, in pixel units, so pixel ``(row i, column j)`` has its centre at
  ``u = j + 0.5, v = i + 0.5`` and the image spans ``[0, W] x [0, H]``.

The EXR header additionally stores OpenEXR's standard ``worldToCamera`` (x right, y *up*,
z forward, row-vector convention) and ``worldToNDC``; see :mod:`pipeline.render.exr`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..errors import InputError

CAMERA_FORMAT = "sln-camera/1"

DEFAULT_FOV_DEG = 104.0  # horizontal, as the authors' refinement camera
DEFAULT_PITCH_RAD = 0.4  # downwards
DEFAULT_WALL_OFFSET_M = 0.02  # in front of the y = 0 wall, so the wall itself is behind the lens
CAMERA_WALLS = ("near", "far", "left", "right")  # Camera.for_room(wall=...)


def _vec3(value: Any, name: str) -> tuple[float, float, float]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.array([])
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"camera: {name} must be three finite numbers [x, y, z], got {value!r}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class Camera:
    """A pinhole camera.

    Members:
        origin: (3,) eye position in the room frame, metres.
        target: (3,) a point the camera looks at (only the direction matters).
        up: (3,) approximate up direction; must not be parallel to the view direction.
        fov_deg: horizontal field of view in degrees, in (0, 180).
        width, height: image size in pixels (square pixels).
    """

    origin: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov_deg: float = DEFAULT_FOV_DEG
    width: int = 128
    height: int = 128

    def __post_init__(self):
        object.__setattr__(self, "origin", _vec3(self.origin, "origin"))
        object.__setattr__(self, "target", _vec3(self.target, "target"))
        object.__setattr__(self, "up", _vec3(self.up, "up"))
        fov = self.fov_deg
        if isinstance(fov, bool) or not isinstance(fov, (int, float)) or not 0 < fov < 180:
            raise InputError(f"camera: fov_deg must be a number in (0, 180) degrees, got {fov!r}")
        object.__setattr__(self, "fov_deg", float(fov))
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise InputError(f"camera: {name} must be a positive integer (pixels), got {value!r}")
            object.__setattr__(self, name, int(value))
        forward = np.subtract(self.target, self.origin)
        if np.linalg.norm(forward) < 1e-9:
            raise InputError(
                f"camera: target {list(self.target)} equals origin {list(self.origin)}; "
                "look at a different point"
            )
        cross = np.cross(forward / np.linalg.norm(forward), self.up)
        if np.linalg.norm(self.up) < 1e-9 or np.linalg.norm(cross) < 1e-6 * np.linalg.norm(self.up):
            raise InputError(
                f"camera: up {list(self.up)} is zero or parallel to the view direction "
                f"{list(np.round(forward, 4))}; use e.g. [0, 0, 1]"
            )

    # ---------------------------------------------------------------------------- factories
    @classmethod
    def for_room(
        cls,
        room_size: Sequence[float],
        resolution: int = 128,
        *,
        fov_deg: float = DEFAULT_FOV_DEG,
        pitch_rad: float = DEFAULT_PITCH_RAD,
        height_fraction: float = 0.5,
        wall_offset_m: float = DEFAULT_WALL_OFFSET_M,
        height: int | None = None,
        wall: str = "near",
    ) -> "Camera":
        """The paper's camera for a room of size ``(X, Y, Z)`` metres.

        Args:
            room_size: (3,) room extent in metres.
            resolution: image width in pixels (and height unless ``height`` is given).
            fov_deg: horizontal field of view.
            pitch_rad: downward pitch of the view direction.
            height_fraction: eye height as a fraction of the room height (0.5 = mid height).
            wall_offset_m: distance of the eye in front of its wall.
            wall: which wall the camera stands at, looking across the room: ``"near"`` (the
                paper's: ``y = 0``, looking along +y), ``"far"`` (``y = Y``, along -y),
                ``"left"`` (``x = 0``, along +x) or ``"right"`` (``x = X``, along -x); centred
                on that wall.
        """
        size = np.asarray(room_size, dtype=np.float64)
        if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise InputError(f"camera: room size must be three positive numbers, got {room_size!r}")
        if not 0 < height_fraction < 1:
            raise InputError(f"camera: height_fraction must be in (0, 1), got {height_fraction!r}")
        if wall not in CAMERA_WALLS:
            raise InputError(f"camera: wall must be one of {', '.join(CAMERA_WALLS)}, got {wall!r}")
        across = 0 if wall in ("left", "right") else 1  # the axis the camera looks along
        if not 0 < wall_offset_m < size[across]:
            raise InputError(
                f"camera: wall_offset_m must be in (0, room depth {size[across]}), got "
                f"{wall_offset_m!r}"
            )
        sign = 1.0 if wall in ("near", "left") else -1.0  # looking along +axis or -axis
        origin = np.array([size[0] / 2, size[1] / 2, size[2] * height_fraction])
        origin[across] = wall_offset_m if sign > 0 else size[across] - wall_offset_m
        direction = np.array([0.0, 0.0, -math.sin(pitch_rad)])
        direction[across] = sign * math.cos(pitch_rad)
        return cls(
            origin=tuple(origin), target=tuple(origin + direction), up=(0.0, 0.0, 1.0),
            fov_deg=fov_deg, width=resolution, height=resolution if height is None else height,
        )

    def with_resolution(self, width: int, height: int | None = None) -> "Camera":
        """The same pose and field of view at another image size."""
        return Camera(self.origin, self.target, self.up, self.fov_deg, width,
                      width if height is None else height)

    # ---------------------------------------------------------------------------- matrices
    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit vectors (right, down, forward) of the camera frame in world coordinates."""
        forward = np.subtract(self.target, self.origin)
        forward = forward / np.linalg.norm(forward)
        right = np.cross(forward, self.up)
        right = right / np.linalg.norm(right)
        down = np.cross(forward, right)  # completes a right-handed (right, down, forward) frame
        return right, down, forward

    def world_to_camera(self) -> np.ndarray:
        """(4, 4) float64 world -> camera (x right, y down, z forward), column-vector form."""
        right, down, forward = self.basis()
        rot = np.stack([right, down, forward])  # (3, 3) rows are the camera axes
        m = np.eye(4)
        m[:3, :3] = rot
        m[:3, 3] = -rot @ np.asarray(self.origin)
        return m

    def camera_to_world(self) -> np.ndarray:
        """(4, 4) inverse of :meth:`world_to_camera`."""
        return np.linalg.inv(self.world_to_camera())

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (square pixels; the fov is horizontal)."""
        return (self.width / 2) / math.tan(math.radians(self.fov_deg) / 2)

    @property
    def vertical_fov_deg(self) -> float:
        return math.degrees(2 * math.atan((self.height / 2) / self.focal_px))

    def intrinsics(self) -> np.ndarray:
        """(3, 3) float64 K: camera (OpenCV) -> pixel coordinates, principal point centred."""
        f = self.focal_px
        return np.array([[f, 0.0, self.width / 2], [0.0, f, self.height / 2], [0.0, 0.0, 1.0]])

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points ``(N, 3)`` to pixels: ``(uv (N, 2), z (N,))``."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        cam = pts @ self.world_to_camera()[:3, :3].T + self.world_to_camera()[:3, 3]
        uvw = cam @ self.intrinsics().T
        return uvw[:, :2] / uvw[:, 2:3], cam[:, 2]

    def ray_length_per_z(self) -> np.ndarray:
        """(H, W) float64: distance / camera-space z along each pixel centre's ray (>= 1)."""
        f = self.focal_px
        u = (np.arange(self.width) + 0.5 - self.width / 2) / f
        v = (np.arange(self.height) + 0.5 - self.height / 2) / f
        return np.sqrt(1.0 + u[None, :] ** 2 + v[:, None] ** 2)

    def world_to_camera_openexr(self) -> np.ndarray:
        """(4, 4) float32 OpenEXR ``worldToCamera``: x right, y up, z forward (left-handed),
        row-vector convention (``p_cam = p_world @ M``), as OpenEXR's standard attribute."""
        flip = np.diag([1.0, -1.0, 1.0, 1.0])
        return np.ascontiguousarray((flip @ self.world_to_camera()).T, dtype=np.float32)

    def world_to_ndc_openexr(self) -> np.ndarray:
        """(4, 4) float32 OpenEXR ``worldToNDC``: ``[x, y, z, w] = [p, 1] @ M`` and
        ``(x / w, y / w)`` is the point in NDC, (0, 0) the upper left and (1, 1) the lower right
        corner of the image."""
        k = self.intrinsics()
        proj = np.zeros((4, 4))
        proj[0, :3] = k[0] / self.width
        proj[1, :3] = k[1] / self.height
        proj[2, 2] = 1.0  # keeps camera z (OpenEXR discards it)
        proj[3, 2] = 1.0  # w = camera z
        return np.ascontiguousarray((proj @ self.world_to_camera()).T, dtype=np.float32)

    # -------------------------------------------------------------------------------- JSON
    def to_json(self) -> dict:
        return {
            "format": CAMERA_FORMAT,
            "origin": list(self.origin), "target": list(self.target), "up": list(self.up),
            "fov_deg": self.fov_deg, "width": self.width, "height": self.height,
            # Derived, for readers that do not want to recompute them; ignored by from_json.
            "intrinsics": self.intrinsics().tolist(),
            "world_to_camera": self.world_to_camera().tolist(),
            "conventions": "world: room frame, metres, Z up; camera: x right, y down, z forward; "
                           "pixels: u right, v down, pixel (i, j) centre at (j + 0.5, i + 0.5)",
        }

    @classmethod
    def from_json(cls, data: Any) -> "Camera":
        if not isinstance(data, dict):
            raise InputError(f"camera: expected a JSON object, got {type(data).__name__}")
        fmt = data.get("format", CAMERA_FORMAT)
        if fmt != CAMERA_FORMAT:
            raise InputError(f"camera: unsupported format {fmt!r}; expected {CAMERA_FORMAT!r}")
        missing = [k for k in ("origin", "target", "fov_deg", "width", "height") if k not in data]
        if missing:
            raise InputError(f"camera: missing key(s) {missing}; write them with Camera.to_json()")
        return cls(
            origin=data["origin"], target=data["target"], up=data.get("up", (0.0, 0.0, 1.0)),
            fov_deg=data["fov_deg"], width=data["width"], height=data["height"],
        )


def backproject(depth: np.ndarray, camera: Camera) -> np.ndarray:
    """(H, W) distances from the camera centre -> (H, W, 3) world points (room frame)."""
    depth = np.asarray(depth, np.float64)
    h, w = depth.shape
    if (h, w) != (camera.height, camera.width):
        raise InputError(f"backproject: depth is {w}x{h} pixels but the camera is "
                         f"{camera.width}x{camera.height}; the EXR header does not match its image")
    f = camera.focal_px
    u = (np.arange(w) + 0.5 - w / 2) / f
    v = (np.arange(h) + 0.5 - h / 2) / f
    rays = np.stack(np.broadcast_arrays(u[None, :], v[:, None], np.ones((h, w))), -1)  # (H,W,3)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    right, down, forward = camera.basis()
    world_dirs = rays @ np.stack([right, down, forward])  # (H, W, 3)
    return np.asarray(camera.origin) + depth[..., None] * world_dirs
