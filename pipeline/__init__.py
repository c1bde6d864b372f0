"""sln-mitsuba: 3D scene layouts from scene graphs, refined by differentiable rendering.

Stages (one folder each; each imports only the stages listed before it), talking through
small typed intermediates:

    graph/      SceneGraph, the class vocabulary, the English parser
    data/       Layout, geometric relations, the procedural rooms and the data sets
    post/       relation repair and settling of generated layouts
    eval/       layout metrics (scene-graph accuracy, IoU, collisions)
    generator/  the 3D-SLN network, its checkpoints, priors, training and sampling
    render/     meshes, camera, the differentiable Mitsuba renderer, target EXRs, top-down plots
    refine/     refinement by differentiable rendering (``run_refine.py``)
    apps/       generation to folders, evaluation tables, exemplars, pictures, export
    commands/   the ``sln`` sub-commands (thin wrappers)

    SceneGraph --(LayoutGenerator.sample)--> Layout --(LayoutRenderer)--> RenderedViews
               --(refine)--> Layout

Importing this package has no side effects: it never selects a Mitsuba variant or a torch
device. Callers (the CLIs, the tests) choose those.
"""
from .data.layout import Layout, LayoutObject
from .graph.scene_graph import GraphObject, SceneGraph

__all__ = ["GraphObject", "Layout", "LayoutObject", "SceneGraph"]
__version__ = "0.1.0"
