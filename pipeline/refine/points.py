"""The 3D part of the refinement loss: target pixels back-projected to class-labelled points,
and how far each object's box is from the points of its class."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


# ------------------------------------------------------------------------------- 3D points
REACH_WEIGHT = 0.1  # weight of the "every box reaches its class's points" part of the 3D term


@dataclass(frozen=True)
class TargetPoints:
    """Target object pixels lifted to 3D (room frame).

    Members:
        points: (N, 3) float32 metres. classes: (N,) int64 class index of each (never 0).
    """

    points: torch.Tensor
    classes: torch.Tensor


def target_points(depth, labels, camera, *, max_points: int = 2048, seed: int = 0) -> TargetPoints:
    """The target's object pixels as 3D points: depth (H, W) metres and labels (H, W) of the
    target, ``camera`` its camera (at this resolution).

    Outline pixels (a label differing from one of the 4 neighbours) are left out: their depth
    is anti-aliased, a mix of the object and what lies behind it. At most ``max_points`` points
    are kept, a seeded uniform subset.
    """
    from ..render.camera import backproject

    labels = np.asarray(labels, np.int64)
    world = backproject(np.asarray(depth, np.float64), camera)  # (H, W, 3)
    pad = np.pad(labels, 1, mode="edge")
    interior = ((pad[1:-1, :-2] == labels) & (pad[1:-1, 2:] == labels)
                & (pad[:-2, 1:-1] == labels) & (pad[2:, 1:-1] == labels))
    keep = np.nonzero(interior.ravel() & (labels.ravel() > 0))[0]
    if len(keep) > max_points:
        keep = np.sort(np.random.default_rng(seed).choice(keep, max_points, replace=False))
    return TargetPoints(torch.tensor(world.reshape(-1, 3)[keep], dtype=torch.float32),
                        torch.tensor(labels.ravel()[keep], dtype=torch.int64))


def point_box_distance2(points: torch.Tensor, centers: torch.Tensor, sizes: torch.Tensor,
                        yaw: torch.Tensor) -> torch.Tensor:
    """(N, O) squared distance from each point to each (yawed) box; 0 inside.

    Shapes: points (N, 3); centers, sizes (O, 3) metres; yaw (O,) radians.
    """
    d = points[:, None, :] - centers[None]  # (N, O, 3)
    c, s = torch.cos(yaw), torch.sin(yaw)  # into each box's frame: rotate by -yaw
    x = c * d[..., 0] + s * d[..., 1]
    y = -s * d[..., 0] + c * d[..., 1]
    q = torch.stack([x, y, d[..., 2]], -1).abs() - sizes[None] / 2
    return (q.clamp(min=0) ** 2).sum(-1)


def point_box_terms(points: TargetPoints, centers, sizes, yaw, object_classes: torch.Tensor
                    ) -> torch.Tensor:
    """The 3D point term: ``cover + REACH_WEIGHT * reach`` (m^2), a scalar tensor.

    * cover: for each class the target shows, the mean over its points of the squared distance
      to the nearest box of that class; averaged over those classes (small objects count as
      much as the bed).
    * reach: for each box whose class the target shows, the squared distance to the nearest
      point of its class; averaged over those boxes (a second night stand must not hide in a
      corner because the first covers all the points).

    object_classes: (O,) class index of each box. Classes the target does not show add nothing
    (the object may be hidden or out of view: the image terms judge that).
    """
    if points.points.shape[0] == 0:
        return centers.sum() * 0.0
    dist = point_box_distance2(points.points.to(centers), centers, sizes, yaw)  # (N, O)
    same = points.classes.to(centers.device)[:, None] == object_classes.to(centers.device)[None]
    inf = torch.tensor(float("inf"), dtype=dist.dtype, device=dist.device)
    masked = torch.where(same, dist, inf)
    has_box = same.any(1)  # (N,) points whose class has a box (all, for a matching graph)
    nearest = masked.min(1).values[has_box]  # (N',)
    cls = points.classes.to(centers.device)[has_box]
    shown, inverse = torch.unique(cls, return_inverse=True)
    per_class = torch.zeros(len(shown), dtype=dist.dtype, device=dist.device).index_add(
        0, inverse, nearest) / torch.bincount(inverse, minlength=len(shown)).to(dist.dtype)
    cover = per_class.mean() if len(shown) else centers.sum() * 0.0
    reached = same.any(0)  # (O,) boxes whose class has points
    reach = masked.min(0).values[reached].mean() if bool(reached.any()) else centers.sum() * 0.0
    return cover + REACH_WEIGHT * reach
