"""The image losses of refinement (class-conditioned depth, multi-scale semantic cross-entropy,
size L1), their sum with the 3D point term (:func:`refinement_loss`), and the image metrics."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch
import torch.nn.functional as F

from .settings import RefineSettings


# --------------------------------------------------------------------------------- loss pieces
def circular_soft_argmax(logits: torch.Tensor, temperature: float = 1.0) -> torch.Tensor:
    """Differentiable yaw from angle-bin logits, circular in the bins.

    Args:
        logits: (..., K) scores of K bins; bin k is the yaw ``2 pi k / K``.
    Returns:
        (...,) yaw in radians in (-pi, pi]: the direction of the expected unit vector
        ``sum_k p_k (cos theta_k, sin theta_k)``, p = softmax(logits / temperature). Bins K-1
        and 0 are neighbours, unlike the reference's linear expectation of bin indices.
    """
    k = logits.shape[-1]
    p = torch.softmax(logits / temperature, dim=-1)
    theta = torch.arange(k, dtype=logits.dtype, device=logits.device) * (2 * math.pi / k)
    return torch.atan2((p * torch.sin(theta)).sum(-1), (p * torch.cos(theta)).sum(-1))


def one_hot_labels(labels: torch.Tensor, num_classes: int, dtype=torch.float32) -> torch.Tensor:
    """(..., H, W) int labels -> (..., C, H, W) one-hot weights."""
    return F.one_hot(labels.long(), num_classes).movedim(-1, -3).to(dtype)


def class_conditioned_depth(depth: torch.Tensor, weights: torch.Tensor, eps: float = 1e-6,
                            prior_mean: torch.Tensor | None = None, prior_mass: float = 1.0
                            ) -> torch.Tensor:
    """The paper's class-conditioned depth maps, with soft class weights.

    Args:
        depth: (H, W) depth, or (A, H, W) for A candidates at once.
        weights: (C, H, W) (or (A, C, H, W)) per-pixel class weights (hard one-hot for the target, soft
            probabilities for the candidate).
        prior_mean: optional (C, 1, 1) class means (the target's) that each class mean is
            shrunk towards by ``prior_mass`` pseudo-pixels. A class the candidate does not show
            then gets the target's mean instead of an undefined (or zero) one, so the loss has
            no cliff when an object is briefly hidden.
    Returns:
        (C, H, W) (or (A, C, H, W)): ``w_c * D + (1 - w_c) * m_c``, ``m_c = sum(w_c D) / (sum(w_c) + eps)``. With
        one-hot weights: D where the label is c, the mean depth of class c elsewhere.
    """
    depth = depth.unsqueeze(-3)  # (..., 1, H, W)
    mass = weights.sum(dim=(-2, -1), keepdim=True)  # (..., C, 1, 1)
    total = (weights * depth).sum(dim=(-2, -1), keepdim=True)  # (..., C, 1, 1)
    if prior_mean is None:
        mean = total / (mass + eps)
    else:
        mean = (total + prior_mass * prior_mean.to(depth.dtype)) / (mass + prior_mass)
    return weights * depth + (1 - weights) * mean


def class_means(depth: torch.Tensor, labels: torch.Tensor, classes: torch.Tensor) -> torch.Tensor:
    """(P, 1, 1) mean depth of each of ``classes`` (P,) over the pixels labelled with it."""
    w = (labels[None] == classes[:, None, None]).to(depth.dtype)  # (P, H, W)
    return (w * depth).sum(dim=(-2, -1), keepdim=True) / w.sum(dim=(-2, -1), keepdim=True).clamp(min=1)


def multiscale_pool(x: torch.Tensor, scales: Sequence[int]) -> list[torch.Tensor]:
    """Average-pool (C, H, W) or (A, C, H, W) maps with kernel = stride = s for each scale:
    list of (..., C, H/s, W/s)."""
    return [x if s == 1 else F.avg_pool2d(x, kernel_size=s, stride=s) for s in scales]


def depth_loss(cand_depth: torch.Tensor, cand_weights: torch.Tensor, target_depth: torch.Tensor,
               target_labels: torch.Tensor, scales: Sequence[int] = (1,)) -> torch.Tensor:
    """Sum over target classes of the class-conditioned depth MSE, averaged over pool scales.

    The candidate's class means are shrunk towards the target's by one pseudo-pixel (see
    :func:`class_conditioned_depth`).

    Args:
        cand_depth: (H, W); cand_weights: (C, H, W) soft semantics (or (A, H, W) and
        (A, C, H, W): A candidates at once, one loss each); target_depth: (H, W);
        target_labels: (H, W) int class indices < C.
    Returns: a scalar, or (A,).
    """
    present = torch.unique(target_labels)  # classes with a defined target map
    tdepth = target_depth.to(cand_depth.dtype)
    target_w = (target_labels[None] == present[:, None, None]).to(cand_depth.dtype)  # (P, H, W)
    target = class_conditioned_depth(tdepth, target_w)  # (P, H, W)
    cand = class_conditioned_depth(cand_depth, cand_weights[..., present, :, :],
                                   prior_mean=class_means(tdepth, target_labels, present))
    terms = [((c - t) ** 2).mean(dim=(-2, -1)).sum(-1)
             for c, t in zip(multiscale_pool(cand, scales), multiscale_pool(target, scales))]
    return torch.stack(terms).mean(0)


def semantic_ce(cand_probs: torch.Tensor, target_labels: torch.Tensor, scales: Sequence[int] = (1,),
                eps: float = 1e-3) -> torch.Tensor:
    """Cross-entropy of candidate class probabilities against the target labels.

    Args:
        cand_probs: (C, H, W) soft semantics (each pixel sums to about 1), or (A, C, H, W).
        target_labels: (H, W) int class indices < C.
    Returns:
        (a scalar, or (A,)) Mean over pixels of ``-sum_c p_t log((1 - eps) p + eps / C)``, averaged over pool scales
        (at scale s both maps are average-pooled first, so the target is a class histogram).
    """
    # Only the classes the target shows have target mass (pooled or not); the sum over the
    # others is exactly 0, so they are left out (a 26-channel map costs 3x the time).
    present = torch.unique(target_labels)
    target = (target_labels[None] == present[:, None, None]).to(cand_probs.dtype)  # (P, H, W)
    num_classes = cand_probs.shape[-3]
    cand_probs = cand_probs[..., present, :, :]
    terms = []
    for c, t in zip(multiscale_pool(cand_probs, scales), multiscale_pool(target, scales)):
        logp = torch.log((1 - eps) * c.clamp(min=0) + eps / num_classes)
        terms.append(-(t * logp).sum(-3).mean((-2, -1)))
    return torch.stack(terms).mean(0)


def size_l1(sizes: torch.Tensor, initial_sizes: torch.Tensor) -> torch.Tensor:
    """Mean |s_t - s_0| over objects and axes; sizes: (O, 3) (or (A, O, 3): one value per
    candidate) metres."""
    return (sizes - initial_sizes.to(sizes.dtype)).abs().mean((-2, -1))




PHYSICS_TERMS = ("relation", "penetration", "outside")


@dataclass(frozen=True)
class LossTerms:
    """The refinement loss and its (unweighted) parts: scalar tensors for one candidate, (A,)
    tensors for A candidates at once."""

    total: torch.Tensor
    size: torch.Tensor
    depth: torch.Tensor
    semantic: torch.Tensor
    points: torch.Tensor | None = None  # the 3D point term, when used
    physics: dict | None = None  # PHYSICS_TERMS -> hinge (metres), when used
    plain_depth: torch.Tensor | None = None  # the per-pixel depth MSE, when used (delta > 0)
    box: torch.Tensor | None = None  # the box term, when used (fit_box_weight > 0)

    def _parts(self) -> dict[str, torch.Tensor | None]:
        parts = {k: getattr(self, k)
                 for k in ("total", "size", "depth", "plain_depth", "semantic", "points", "box")}
        for k in PHYSICS_TERMS:
            parts[k] = None if self.physics is None else self.physics.get(k)
        return parts

    def as_floats(self) -> dict[str, float]:
        """Every part as a float (0.0 for a term not used); one candidate only."""
        return {k: 0.0 if v is None else float(v.detach()) for k, v in self._parts().items()}

    def per_candidate(self) -> dict[str, np.ndarray]:
        """Every part as an (A,) float64 array (zeros for a term not used)."""
        a = int(self.total.numel())
        return {k: np.zeros(a) if v is None else v.detach().reshape(-1).double().cpu().numpy()
                for k, v in self._parts().items()}


def candidate_class_weights(cand_semantics: torch.Tensor, cand_labels: torch.Tensor | None,
                            mode: str) -> torch.Tensor:
    """(C, H, W) class weights of the candidate for the class-conditioned depth maps.

    ``"soft"``: the soft semantics themselves. ``"hard"``: the one-hot of the candidate's own
    labels (the paper's definition on both images; no gradient through the masks).
    ``"straight_through"``: the hard one-hot's value with the soft semantics' gradient
    (``hard + soft - soft.detach()``).
    """
    if mode == "soft":
        return cand_semantics
    if cand_labels is None:
        raise ValueError(f"candidate mask {mode!r} needs the candidate's labels")
    hard = one_hot_labels(cand_labels, cand_semantics.shape[-3], cand_semantics.dtype)
    return hard if mode == "hard" else hard + cand_semantics - cand_semantics.detach()


def refinement_loss(cand_depth, cand_semantics, sizes, initial_sizes, target_depth, target_labels,
                    settings: RefineSettings, cand_labels=None, point_term=None,
                    physics: dict | None = None, box=None) -> LossTerms:
    """``alpha * size L1 + beta * class-conditioned depth L2 + delta * per-pixel depth L2 +
    gamma * semantic CE`` (defaults: beta 0, delta 1), ``+ point_weight * point_term`` when a
    3D point term is given, ``+ relation_weight * relation + penetration_weight * penetration
    + outside_weight * outside`` when the physical hinges of
    :func:`pipeline.refine.physics.physical_terms` are given, ``+ fit_box_weight * box`` when
    the box term (:func:`pipeline.refine.decoding.box_term`) is given.

    Shapes: cand_depth (H, W); cand_semantics (C, H, W); sizes, initial_sizes (O, 3);
    target_depth (H, W); target_labels (H, W); cand_labels (H, W) (needed unless
    ``settings.candidate_mask == "soft"``); point_term and the hinges: scalars. For A
    candidates at once every candidate tensor gets a leading A dimension (the point term and
    hinges become (A,)), and so does every part of the result.
    """
    size = size_l1(sizes, initial_sizes)
    weights = candidate_class_weights(cand_semantics, cand_labels, settings.candidate_mask)
    depth = depth_loss(cand_depth, weights, target_depth, target_labels, settings.pool_scales)
    sem = semantic_ce(cand_semantics, target_labels, settings.pool_scales)
    total = settings.alpha * size + settings.beta * depth + settings.gamma * sem
    plain_depth = None
    if settings.delta:
        plain = [((c - t) ** 2).mean((-3, -2, -1)) for c, t in zip(
            multiscale_pool(cand_depth.unsqueeze(-3), settings.pool_scales),
            multiscale_pool(target_depth.to(cand_depth.dtype)[None], settings.pool_scales))]
        plain_depth = torch.stack(plain).mean(0)
        total = total + settings.delta * plain_depth
    if point_term is not None:
        total = total + settings.point_weight * point_term
    if physics is not None:
        for name in PHYSICS_TERMS:
            total = total + getattr(settings, f"{name}_weight") * physics[name]
    if box is not None:
        total = total + settings.fit_box_weight * box
    return LossTerms(total, size, depth, sem, point_term, physics, plain_depth, box)


# --------------------------------------------------------------------------- image metrics
def image_metrics(views, target_depth, target_labels) -> dict[str, float]:
    """Metrics of a render against the target (full resolution, no pooling).

    Returns ``depth_mse`` (the paper's class-conditioned depth MSE with hard labels on both
    sides, averaged over the target's classes; the render's class means are shrunk towards the
    target's by one pseudo-pixel, so a class it does not show has the target's mean as its
    map), ``depth_mse_plain`` (plain per-pixel MSE), ``semantic_ce`` (soft semantics vs target
    labels, see :func:`semantic_ce`, from ``views.semantics_metric`` when the views carry it:
    the metric temperature), ``semantic_ce_optim`` (from ``views.semantics``: the temperature
    the render was made at) and ``pixel_accuracy`` (hard labels).
    """
    with torch.no_grad():
        depth = views.depth.detach().to(torch.float64)
        tdepth = torch.tensor(np.asarray(target_depth), dtype=torch.float64)
        tlabels = torch.tensor(np.asarray(target_labels), dtype=torch.int64)
        labels = torch.as_tensor(np.asarray(views.labels), dtype=torch.int64)
        c = views.semantics.shape[0]
        metric_semantics = getattr(views, "semantics_metric", None)
        if metric_semantics is None:
            metric_semantics = views.semantics
        present = torch.unique(tlabels)
        hard_c = class_conditioned_depth(depth, one_hot_labels(labels, c, depth.dtype)[present],
                                         prior_mean=class_means(tdepth, tlabels, present))
        hard_t = class_conditioned_depth(tdepth, one_hot_labels(tlabels, c, depth.dtype)[present])
        return {
            "depth_mse": float(((hard_c - hard_t) ** 2).mean()),
            "depth_mse_plain": float(((depth - tdepth) ** 2).mean()),
            "semantic_ce": float(semantic_ce(metric_semantics.detach().to(torch.float64), tlabels)),
            "semantic_ce_optim": float(semantic_ce(views.semantics.detach().to(torch.float64),
                                                   tlabels)),
            "pixel_accuracy": float((labels == tlabels).to(torch.float64).mean()),
        }
