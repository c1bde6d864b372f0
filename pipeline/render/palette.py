"""The one class palette, and the albedos of the exported scenes.

* :data:`CLASS_COLOURS` -- one distinct sRGB colour per object class (hex strings): top-down
  plots, sheets, legends and the label previews of target EXRs;
* :data:`LABEL_COLOURS` -- the same colours as a ``(C, 3)`` uint8 table indexed by class index,
  with index 0 (the room shell) grey, for colouring label images;
* :data:`CLASS_ALBEDO` -- the linear-RGB surface reflectance given to each class in exported
  scenes (GLB, Mitsuba XML) and their RGB renders: materials, not labels.
"""
from __future__ import annotations

import numpy as np

from ..graph import vocab

ROOM_SHELL_COLOUR = (200, 200, 200)  # sRGB of label 0 in label previews

# One fixed colour per class (index = class index - 1), chosen to keep neighbours distinct.
_PALETTE = (
    "#8c564b", "#1f77b4", "#9467bd", "#ffd92f", "#17becf", "#e377c2", "#bcbd22", "#2ca02c",
    "#d62728", "#f7b6d2", "#ff7f0e", "#ff9896", "#aec7e8", "#fdbf6f", "#98df8a", "#c49c94",
    "#6b6ecf", "#dbdb8d", "#7f7f7f", "#393b79", "#637939", "#e7ba52", "#000000", "#c7c7c7",
    "#31a354",
)
CLASS_COLOURS = {c: _PALETTE[i % len(_PALETTE)] for i, c in enumerate(vocab.OBJECT_CLASSES[1:])}

LABEL_COLOURS = np.array(
    [ROOM_SHELL_COLOUR] + [tuple(int(CLASS_COLOURS[c][k:k + 2], 16) for k in (1, 3, 5))
                           for c in vocab.OBJECT_CLASSES[1:]], dtype=np.uint8)  # (C, 3)

# Linear-RGB albedo per class: woods, fabrics, metal greys; chosen so that neighbouring classes
# in a bedroom (bed / nightstand / lamp) read apart in a render.
CLASS_ALBEDO: dict[str, tuple[float, float, float]] = {
    "armchair": (0.45, 0.18, 0.12), "bookshelf": (0.40, 0.25, 0.13),
    "cabinet": (0.55, 0.42, 0.28), "ceiling_lamp": (0.90, 0.88, 0.80),
    "chair": (0.30, 0.20, 0.12), "children_cabinet": (0.70, 0.55, 0.25),
    "coffee_table": (0.35, 0.22, 0.12), "desk": (0.50, 0.34, 0.20),
    "double_bed": (0.62, 0.60, 0.72), "dressing_chair": (0.60, 0.45, 0.50),
    "dressing_table": (0.72, 0.66, 0.58), "kids_bed": (0.40, 0.62, 0.80),
    "nightstand": (0.42, 0.28, 0.16), "pendant_lamp": (0.85, 0.80, 0.60),
    "shelf": (0.60, 0.48, 0.34), "single_bed": (0.55, 0.66, 0.58),
    "sofa": (0.20, 0.32, 0.45), "stool": (0.55, 0.35, 0.20), "table": (0.48, 0.33, 0.20),
    "tv_stand": (0.25, 0.25, 0.27), "wardrobe": (0.66, 0.56, 0.44),
    "table_lamp": (0.90, 0.82, 0.55), "television": (0.05, 0.05, 0.06),
    "rug": (0.55, 0.20, 0.18), "plant": (0.15, 0.45, 0.15),
}
