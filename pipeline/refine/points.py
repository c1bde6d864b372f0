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
    """The 3D point term: ``cover + REACH_WEIGHT * reach`` (m^2); a scalar tensor for one
    layout, (A,) for A stacked ones.

    * cover: for each class the target shows, the mean over its points of the squared distance
      to the nearest box of that class; averaged over those classes (small objects count as
      much as the bed).
    * reach: for each box whose class the target shows, the squared distance to the nearest
      point of its class; averaged over those boxes (a second night stand must not hide in a
      corner because the first covers all the points).

    Shapes: centers, sizes (O, 3) or (A, O, 3) metres; yaw (O,) or (A, O) radians;
    object_classes (O,) class index of each box. Classes the target does not show add nothing
    (the object may be hidden or out of view: the image terms judge that).

    Only (point, box) pairs of the same class are measured (about one box per point, instead
    of all O), all attempts in one pass.
    """
    single = centers.dim() == 2
    if single:
        centers, sizes, yaw = centers[None], sizes[None], yaw[None]
    a_count = centers.shape[0]
    pairs = _class_pairs(points, object_classes.to(centers.device), centers.device)
    if pairs is None:  # no point has a box of its class (or there are no points)
        zero = centers.sum((1, 2)) * 0.0
        return zero[0] if single else zero
    pn, po, has_box, shown_of_point, n_shown, reached = pairs
    pts = points.points.to(centers)[pn]  # (P, 3)
    d = pts - centers[:, po]  # (A, P, 3)
    c, s = torch.cos(yaw[:, po]), torch.sin(yaw[:, po])  # into each box's frame: rotate by -yaw
    x = c * d[..., 0] + s * d[..., 1]
    y = -s * d[..., 0] + c * d[..., 1]
    q = torch.stack([x, y, d[..., 2]], -1).abs() - sizes[:, po] / 2
    dist = (q.clamp(min=0) ** 2).sum(-1)  # (A, P)
    n_points, n_objects = points.points.shape[0], centers.shape[1]
    big = torch.full((a_count, n_points), float("inf"), dtype=dist.dtype, device=dist.device)
    nearest = big.scatter_reduce(1, pn.expand(a_count, -1), dist, "amin")  # (A, N)
    per_class_sum = torch.zeros(a_count, n_shown, dtype=dist.dtype, device=dist.device).index_add(
        1, shown_of_point, nearest[:, has_box])
    counts = torch.bincount(shown_of_point, minlength=n_shown).to(dist.dtype)
    cover = (per_class_sum / counts).mean(1)  # (A,)
    big = torch.full((a_count, n_objects), float("inf"), dtype=dist.dtype, device=dist.device)
    per_box = big.scatter_reduce(1, po.expand(a_count, -1), dist, "amin")  # (A, O)
    reach = per_box[:, reached].mean(1)
    total = cover + REACH_WEIGHT * reach
    return total[0] if single else total


def _class_pairs(points: TargetPoints, object_classes: torch.Tensor, device):
    """The same-class (point, box) pairs: their point and box indices (P,); the points that
    have a box of their class (N,) bool and, for those, the index of their class among the
    classes shown; how many such classes; the boxes that have points of their class (O,) bool.
    None when no point has a box of its class."""
    classes = points.classes.to(device)
    same = classes[:, None] == object_classes[None]  # (N, O)
    pn, po = same.nonzero(as_tuple=True)
    if len(pn) == 0:
        return None
    has_box = same.any(1)
    shown, shown_of_point = torch.unique(classes[has_box], return_inverse=True)
    return pn, po, has_box, shown_of_point, len(shown), same.any(0)
