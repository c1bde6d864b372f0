"""Settling supported objects: make every ``on`` edge of a graph physically true.

A decoder regresses each box independently, so a lamp that the graph puts *on* a night stand
comes out a few centimetres beside it or floating above it; under the paper's rules (footprint
strictly inside, bottom at the support's top within 5 cm) that relation then fails, although a
person would only see a lamp slightly off its stand. The authors' generator leaves this as is.
We settle such objects the way a person would set them down: for each ``(s, "on", o)`` edge,

1. if ``s``'s rotated footprint does not fit inside ``o``'s, shrink ``s`` uniformly in plan until
   it does (a lamp wider than its stand is an impossible request);
2. translate ``s`` in plan by the smallest amount that puts its footprint strictly inside
   ``o``'s (with a 1 cm inset);
3. put ``s``'s bottom on ``o``'s top.

Supports are settled before what stands on them (a TV on a stand on a rug), so chains work.
Only objects that are the subject of an ``on`` edge move; nothing else changes. This is a
post-process on sampled layouts (:class:`pipeline.sampling.LayoutGenerator` applies it unless
``settle_supports=False``); evaluation reports accuracy with and without it.
"""
from __future__ import annotations

import numpy as np

from ..data.layout import footprint_bounds
from ..graph.scene_graph import SceneGraph

INSET_M = 0.01  # keep the settled footprint this far inside the support's (strict containment)


def support_edges(graph: SceneGraph) -> list[tuple[int, int]]:
    """``(subject, support)`` pairs of the graph's ``on`` edges, supports before dependents."""
    edges = [(s, o) for s, p, o in graph.relations if p == "on"]
    depth = {i: 0 for i in range(graph.num_objects)}
    # Longest support chain below each object (bounded: cycles are cut after O passes).
    for _ in range(graph.num_objects):
        changed = False
        for s, o in edges:
            if depth[s] < depth[o] + 1 <= graph.num_objects:
                depth[s] = depth[o] + 1
                changed = True
        if not changed:
            break
    return sorted(edges, key=lambda e: depth[e[0]])


def settle_supported_objects(boxes: np.ndarray, angle_bins: np.ndarray,
                             graph: SceneGraph) -> np.ndarray:
    """Boxes (O, 6) in metres with every ``on`` edge of ``graph`` made true; a new array.

    Args:
        boxes: (O, 6) metric boxes (unrotated extents at their positions).
        angle_bins: (O,) yaw bins.
        graph: the scene graph the boxes were generated for (O objects).
    """
    out = np.array(boxes, dtype=np.float64)
    bins = np.asarray(angle_bins)
    if out.shape != (graph.num_objects, 6):
        raise ValueError(f"boxes must be ({graph.num_objects}, 6) for this graph, got {out.shape}")
    for s, o in support_edges(graph):
        lo_s, hi_s = (a[0] for a in footprint_bounds(out[s:s + 1], bins[s:s + 1]))
        lo_o, hi_o = (a[0] for a in footprint_bounds(out[o:o + 1], bins[o:o + 1]))
        room_for_s = np.maximum(hi_o - lo_o - 2 * INSET_M, 1e-3)  # (2,)
        extent_s = hi_s - lo_s
        k = float(min(1.0, *(room_for_s / np.maximum(extent_s, 1e-12))))
        centre = (out[s, :3] + out[s, 3:]) / 2
        half = (out[s, 3:] - out[s, :3]) / 2
        half[:2] *= k
        lo_s = centre[:2] - (centre[:2] - lo_s) * k
        hi_s = centre[:2] + (hi_s - centre[:2]) * k
        shift = np.where(lo_s < lo_o + INSET_M, lo_o + INSET_M - lo_s, 0.0)
        shift += np.where(hi_s > hi_o - INSET_M, hi_o - INSET_M - hi_s, 0.0)
        centre[:2] += shift
        centre[2] = out[o, 5] + half[2]
        out[s, :3], out[s, 3:] = centre - half, centre + half
    return out
