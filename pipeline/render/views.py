"""The renderer's typed hand-overs: :class:`RenderSettings` in, :class:`LayoutParams` (the
differentiable boxes) in, :class:`RenderedViews` out; see :mod:`.renderer` for how they are used.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch

from ..data.layout import Layout, bin_to_yaw, yaw_to_bin
from ..graph import vocab
from .camera import Camera

INTEGRATORS = ("projective", "aov")
SAMPLERS = ("independent", "stratified")
PROJECTIVE_PLUGINS = ("prb_projective", "direct_projective")
NUM_CLASSES = len(vocab.OBJECT_CLASSES)


# ================================================================================ settings
@dataclass(frozen=True)
class RenderSettings:
    """How to render.

    Members:
        spp: samples per pixel of the primal image and of the interior (continuous) gradient.
        silhouette_spp: samples per pixel for the silhouette (edge) gradient of the projective
            integrator; None = ``spp``. The edge pass dominates the cost of a step (about 70 /
            100 / 130 ms for 1 / 2 / 4 at 128 x 128 on a loaded 2-core machine, see
            bench/render.py); 1 roughly doubles the noise of per-object gradients versus 4.
        integrator: ``"projective"`` (silhouette-correct gradients; the default) or ``"aov"``
            (naive AD of Mitsuba's ``aov`` integrator alone: derivatives inside objects only,
            no silhouette terms; the baseline). Both give the same forward images.
        seed: default random seed of a render (a call's ``seed`` argument overrides it).
        sampler: ``"independent"`` or ``"stratified"`` (jittered strata; lower variance at
            edges, spp rounded up to a square by Mitsuba).
        projective_plugin: ``"prb_projective"`` or ``"direct_projective"`` (same result for
            directly visible emitters; see bench/render.py for their speed).
        contact_gap_m: every mesh is inset by this much on each side, see the module docstring.
        min_size_m: box sizes are clamped to at least this (keeps meshes from inverting).
        semantic_temperature: softmax temperature, as a fraction of the smallest squared
            distance between two class codes.
        near_clip_m: near clipping distance of the camera.
    """

    spp: int = 4
    silhouette_spp: int | None = None
    integrator: str = "projective"
    seed: int = 0
    sampler: str = "independent"
    projective_plugin: str = "prb_projective"
    contact_gap_m: float = 0.001
    min_size_m: float = 0.01
    semantic_temperature: float = 0.1
    near_clip_m: float = 0.01

    def __post_init__(self):
        if isinstance(self.spp, bool) or not isinstance(self.spp, int) or self.spp < 1:
            raise ValueError(f"RenderSettings.spp must be a positive integer, got {self.spp!r}")
        sil = self.silhouette_spp
        if sil is not None and (isinstance(sil, bool) or not isinstance(sil, int) or sil < 1):
            raise ValueError(
                f"RenderSettings.silhouette_spp must be None or a positive integer, got {sil!r}")
        for name, allowed in (("integrator", INTEGRATORS), ("sampler", SAMPLERS),
                              ("projective_plugin", PROJECTIVE_PLUGINS)):
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"RenderSettings.{name} must be one of {list(allowed)}, got {getattr(self, name)!r}"
                )
        if not 0 <= self.contact_gap_m < 0.05:
            raise ValueError(f"RenderSettings.contact_gap_m must be in [0, 0.05) m, got {self.contact_gap_m!r}")
        if not self.min_size_m > 2 * self.contact_gap_m:
            raise ValueError(
                f"RenderSettings.min_size_m ({self.min_size_m}) must exceed 2 * contact_gap_m "
                f"({2 * self.contact_gap_m})"
            )
        if not self.semantic_temperature > 0:
            raise ValueError(
                f"RenderSettings.semantic_temperature must be > 0, got {self.semantic_temperature!r}"
            )
        if not self.near_clip_m > 0:
            raise ValueError(f"RenderSettings.near_clip_m must be > 0, got {self.near_clip_m!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"RenderSettings.seed must be a non-negative integer, got {self.seed!r}")


# ========================================================================= layout parameters
@dataclass
class LayoutParams:
    """Differentiable box parameters of O objects (torch tensors, one dtype and device).

    Members:
        centers: (O, 3) box centres in metres (room frame).
        sizes: (O, 3) box sizes (width, depth, height) in metres, unrotated.
        yaw: (O,) yaw in radians, counter-clockwise seen from above (a soft angle: any real).
    """

    centers: torch.Tensor
    sizes: torch.Tensor
    yaw: torch.Tensor

    def __post_init__(self):
        o = self.centers.shape[0] if self.centers.dim() == 2 else -1
        if self.centers.shape != (o, 3) or self.sizes.shape != (o, 3) or self.yaw.shape != (o,):
            raise ValueError(
                "LayoutParams: expected centers (O, 3), sizes (O, 3), yaw (O,), got "
                f"{tuple(self.centers.shape)}, {tuple(self.sizes.shape)}, {tuple(self.yaw.shape)}"
            )

    @property
    def num_objects(self) -> int:
        return int(self.centers.shape[0])

    @classmethod
    def from_layout(cls, layout: Layout, *, dtype: torch.dtype = torch.float32,
                    device: torch.device | str | None = None,
                    requires_grad: bool = False) -> "LayoutParams":
        """Centres, sizes and bin yaws of a layout as (new) tensors."""
        boxes = layout.boxes
        centers = torch.tensor((boxes[:, :3] + boxes[:, 3:]) / 2, dtype=dtype, device=device)
        sizes = torch.tensor(boxes[:, 3:] - boxes[:, :3], dtype=dtype, device=device)
        yaw = torch.tensor(bin_to_yaw(layout.angle_bins), dtype=dtype, device=device).reshape(-1)
        return cls(centers.requires_grad_(requires_grad), sizes.requires_grad_(requires_grad),
                   yaw.requires_grad_(requires_grad))

    def to_layout(self, classes: Sequence[str], room_size: Sequence[float],
                  attributes: Sequence[str] | None = None, *, clip_to_room: bool = True) -> Layout:
        """A validated Layout: yaw snapped to the nearest of the 24 bins, sizes clamped to
        1 mm, and (by default) boxes moved back inside the room, as for network outputs."""
        c = self.centers.detach().cpu().double().numpy()
        s = np.maximum(self.sizes.detach().cpu().double().numpy(), 1e-3)
        boxes = np.concatenate([c - s / 2, c + s / 2], 1)
        bins = yaw_to_bin(self.yaw.detach().cpu().double().numpy())
        return Layout.from_arrays(room_size, list(classes), boxes, bins, attributes,
                                  clip_to_room=clip_to_room)

    def detach(self) -> "LayoutParams":
        return LayoutParams(self.centers.detach(), self.sizes.detach(), self.yaw.detach())

    def clone(self) -> "LayoutParams":
        return LayoutParams(self.centers.clone(), self.sizes.clone(), self.yaw.clone())


# ============================================================================ rendered views
@dataclass(frozen=True)
class RenderedViews:
    """What one render produces.

    Members:
        depth: (H, W) float32 distance from the camera centre in metres (differentiable).
        semantics: (C, H, W) float32 soft class probabilities, C = len(vocab.OBJECT_CLASSES),
            summing to 1 per pixel; classes absent from the scene are exactly 0 (use
            ``log(p.clamp_min(eps))`` in a cross-entropy). Differentiable.
        labels: (H, W) int64 class index of the surface seen through each pixel centre
            (0 = room shell), no gradient; None when rendered with ``labels=False``.
        instances: (H, W) int64 object index + 1 at each pixel centre (0 = room shell);
            None when rendered with ``labels=False``.
        camera: the camera rendered from.
        radiance: (H, W, 3) float32 raw render (camera z, code u, code v), for diagnostics.
        semantics_metric: optional (C, H, W) soft semantics of the same render at another
            temperature (:meth:`LayoutRenderer.soft_semantics`), for metrics that must not
            depend on the temperature an optimization used; None unless a caller adds it.
    """

    depth: torch.Tensor
    semantics: torch.Tensor
    labels: torch.Tensor | None
    instances: torch.Tensor | None
    camera: Camera
    radiance: torch.Tensor
    semantics_metric: torch.Tensor | None = None
