"""Per-class box sizes: medians and plausible ranges (0.5-99.5 % of the training sizes, widened
10 %), used by the metric box coding, its training hinge and the size-plausibility metric."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import InputError
from ..graph import vocab
from .layout import Layout

SIZE_RANGE_QUANTILES = (0.005, 0.995)
SIZE_RANGE_WIDEN = 1.1


def class_size_ranges(layouts: Sequence[Layout], quantiles=SIZE_RANGE_QUANTILES,
                      widen: float = SIZE_RANGE_WIDEN) -> dict[str, dict]:
    """Per class: the median box size and its plausible range, each ``[w, d, h]`` metres.

    The range is the ``quantiles`` (0.5 and 99.5 %) of the class's sizes over ``layouts``,
    widened by the factor ``widen`` on both sides (low / 1.1, high * 1.1): an object whose width,
    depth and height all lie inside is "plausible" (:mod:`pipeline.eval.metrics`). Sizes are the
    boxes' local (unrotated) extents, so a turned bed keeps its width and length.

    Returns:
        ``{class: {"median": [3], "low": [3], "high": [3], "count": int}}``, classes as seen.
    """
    by_class: dict[str, list] = {}
    for lay in layouts:
        size = lay.boxes[:, 3:] - lay.boxes[:, :3]  # (O, 3)
        for cls, sz in zip(lay.classes, size):
            by_class.setdefault(cls, []).append(sz)
    if not by_class:
        raise InputError("class size ranges: no objects in the given layouts")
    out = {}
    for cls in sorted(by_class, key=vocab.CLASS_INDEX.__getitem__):
        s = np.asarray(by_class[cls], np.float64)
        lo, hi = np.quantile(s, quantiles, axis=0)
        out[cls] = {"median": np.median(s, 0).tolist(), "low": (lo / widen).tolist(),
                    "high": (hi * widen).tolist(), "count": int(len(s))}
    return out


def size_range_arrays(ranges: dict[str, dict]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``class_size_ranges`` as three (num_classes, 3) arrays (median, low, high), vocabulary
    order; a class never seen gets median 0.5 m and the range 0.01 .. 10 m."""
    n = len(vocab.OBJECT_CLASSES)
    median, low, high = np.full((n, 3), 0.5), np.full((n, 3), 0.01), np.full((n, 3), 10.0)
    for cls, r in ranges.items():
        k = vocab.CLASS_INDEX[cls]
        median[k], low[k], high[k] = r["median"], r["low"], r["high"]
    return median, low, high
