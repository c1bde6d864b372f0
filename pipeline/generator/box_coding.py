"""Box codings of the decoder (the paper's room-normalized boxes, our metric per-class sizes)
and the numpy clean-ups of decoded boxes before they become :class:`~pipeline.data.layout.Layout`s.

Shapes: N boxes; boxes are ``min xyz, max xyz``; "room-normalized" divides each axis by the
room size.
"""
from __future__ import annotations

import numpy as np
import torch

from ..graph import vocab

MAX_LOG_SIZE_RATIO = 4.0  # metric coding: sizes stay within e^-4 .. e^4 of the class median


def boxes_to_params(boxes: torch.Tensor, room: torch.Tensor, log_median: torch.Tensor) -> torch.Tensor:
    """Room-normalized boxes (N, 6) -> metric-coding parameters (N, 6).

    ``room``: (N, 3) room size in metres of each box's room; ``log_median``: (N, 3) log median
    size (metres) of each box's class. Parameters: centre x / X, centre y / Y, bottom z / Z, and
    ``log(size / median size)`` per axis.
    """
    lo, hi = boxes[:, :3], boxes[:, 3:]
    size_m = ((hi - lo) * room).clamp(min=1e-4)
    centre = (lo + hi) / 2
    return torch.cat([centre[:, :2], lo[:, 2:3], torch.log(size_m) - log_median], 1)


def params_to_boxes(params: torch.Tensor, room: torch.Tensor, log_median: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`boxes_to_params`: (N, 6) parameters -> (N, 6) room-normalized boxes.

    The log size ratios are clamped to +-``MAX_LOG_SIZE_RATIO`` so an untrained network cannot
    overflow.
    """
    ratio = params[:, 3:].clamp(-MAX_LOG_SIZE_RATIO, MAX_LOG_SIZE_RATIO)
    size_n = torch.exp(log_median + ratio) / room  # (N, 3) room-normalized sizes
    half = size_n[:, :2] / 2
    lo = torch.cat([params[:, :2] - half, params[:, 2:3]], 1)
    hi = torch.cat([params[:, :2] + half, params[:, 2:3] + size_n[:, 2:3]], 1)
    return torch.cat([lo, hi], 1)


def sanitize_boxes(boxes: np.ndarray, min_side: float) -> np.ndarray:
    """Room-normalized boxes (O, 6) with ``min <= max`` per axis and sides >= ``min_side``."""
    b = np.asarray(boxes, dtype=np.float64)
    lo = np.minimum(b[:, :3], b[:, 3:])
    hi = np.maximum(b[:, :3], b[:, 3:])
    centre, half = (lo + hi) / 2, np.maximum((hi - lo) / 2, min_side / 2)
    lo, hi = centre - half, centre + half
    # Boxes partly outside the room are left to Layout.from_arrays(clip_to_room=True), which
    # translates them back in without resizing.
    return np.concatenate([lo, hi], 1)


def fit_boxes_to_room(boxes: np.ndarray, angle_bins: np.ndarray, room_size) -> np.ndarray:
    """Shrink (about their centres) metric boxes (O, 6) whose rotated footprint or height exceeds
    the room, so that ``Layout.from_arrays(clip_to_room=True)`` can translate them inside.

    A network may predict a ceiling lamp taller than the room or a wardrobe wider than it; the
    translation-only clip cannot fix those. ``room_size``: (3,) metres, or (O, 3), each box's
    room (a batch of layouts at once; row for row the same numbers).
    """
    b = np.array(boxes, dtype=np.float64)
    size = np.asarray(room_size, dtype=np.float64)
    yaw = np.asarray(angle_bins, dtype=np.float64) * (2 * np.pi / vocab.NUM_ANGLE_BINS)
    c, s = np.abs(np.cos(yaw)), np.abs(np.sin(yaw))
    w, d, h = (b[:, 3:] - b[:, :3]).T
    fw, fd = w * c + d * s, w * s + d * c  # rotated footprint extents
    k = np.minimum(1.0, np.minimum(size[..., 0] / np.maximum(fw, 1e-12),
                                   size[..., 1] / np.maximum(fd, 1e-12)))
    kz = np.minimum(1.0, size[..., 2] / np.maximum(h, 1e-12))
    scale = np.stack([k, k, kz], 1) * (1 - 1e-9)  # (O, 3); a hair inside to survive rounding
    centre, half = (b[:, :3] + b[:, 3:]) / 2, (b[:, 3:] - b[:, :3]) / 2 * scale
    return np.concatenate([centre - half, centre + half], 1)
