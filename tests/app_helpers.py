"""Helpers shared by the applications' tests (text, generate, exemplar, pictures, export)."""
from __future__ import annotations

import torch

from pipeline.data.layout import Layout, LayoutObject


def tiny_generator(seed: int = 0):
    """An untrained, small LayoutGenerator: fast, deterministic, no checkpoint needed."""
    from pipeline.generator.model import LayoutModel, SLNConfig
    from pipeline.generator.sampling import LayoutGenerator

    torch.manual_seed(seed)
    cfg = SLNConfig(hidden_dim=32, head_hidden_dim=32, num_layers=2, class_dim=16,
                    attribute_dim=8, box_dim=16, angle_dim=8, latent_dim=24, predicate_dim=32)
    model = LayoutModel(cfg)
    cov = torch.eye(cfg.latent_dim, dtype=torch.float64) * 0.5
    return LayoutGenerator(model, prior_mean=torch.zeros(cfg.latent_dim, dtype=torch.float64),
                           prior_cov=cov, room_sizes=torch.tensor([[4.0, 3.6, 2.7],
                                                                  [5.0, 4.0, 2.8]]))


def bedroom() -> Layout:
    """A small hand-made bedroom: bed, two nightstands with lamps, a wardrobe, a rug."""
    objs = (
        LayoutObject("double_bed", (1.2, 1.6, 0.0, 2.8, 3.6, 0.9)),
        LayoutObject("nightstand", (0.68, 3.1, 0.0, 1.2, 3.6, 0.55)),
        LayoutObject("nightstand", (2.8, 3.1, 0.0, 3.32, 3.6, 0.55)),
        LayoutObject("table_lamp", (0.8, 3.2, 0.55, 1.1, 3.5, 1.0)),
        LayoutObject("wardrobe", (-0.3, 0.9, 0.0, 0.9, 1.5, 2.1), angle_bin=6),
        LayoutObject("rug", (1.0, 0.5, 0.0, 3.0, 1.5, 0.02)),
    )
    return Layout((4.0, 3.6, 2.7), objs)
