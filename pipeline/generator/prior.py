"""Latent priors of the generator and the precision context of its graph convolutions.

Shared by training (validation samples) and inference (:mod:`.sampling`), so that sampling
never imports the training module. Priors: ``"fitted"`` (the Gaussian fitted to the encoder
means of training rooms, stored in the checkpoint), ``"normal"`` (N(0, I)) and ``"zero"``.
"""
from __future__ import annotations

import contextlib

import torch

from ..errors import InputError


def autocast(precision: str, device) -> contextlib.AbstractContextManager:
    if precision == "bfloat16":
        return torch.autocast(device_type=torch.device(device).type, dtype=torch.bfloat16)
    return contextlib.nullcontext()


def sample_prior(n_nodes: int, latent_dim: int, generator: torch.Generator, prior: str,
                 mean: torch.Tensor | None = None, cov_factor: torch.Tensor | None = None,
                 device="cpu") -> torch.Tensor:
    """(n_nodes, latent_dim) latents: N(0, I), the fitted Gaussian, or zeros."""
    if prior == "zero":
        return torch.zeros(n_nodes, latent_dim, device=device)
    eps = torch.randn(n_nodes, latent_dim, generator=generator, dtype=torch.float64)
    if prior == "fitted":
        if mean is None or cov_factor is None:
            raise ValueError("prior 'fitted' needs the fitted mean and covariance factor")
        eps = mean.double() + eps @ cov_factor.double().T
    elif prior != "normal":
        raise InputError(f"prior: unknown prior {prior!r}; use 'fitted', 'normal' or 'zero'")
    return eps.to(device=device, dtype=torch.float32)


def covariance_factor(cov: torch.Tensor) -> torch.Tensor:
    """A matrix ``L`` with ``L @ L.T == cov`` for a symmetric PSD ``cov`` (zero allowed)."""
    w, v = torch.linalg.eigh(cov.double())
    return (v * w.clamp(min=0).sqrt()).to(torch.float64)
