"""sln-mitsuba: 3D scene layouts from scene graphs, refined by differentiable rendering.

Stages (one module each), talking through small typed intermediates:

    SceneGraph  --(model.sample)-->  Layout  --(render)-->  RenderedViews  --(refine)--> Layout

Importing this package has no side effects: it never selects a Mitsuba variant or a torch
device. Callers (the CLIs, the tests) choose those.
"""
from .data.layout import Layout, LayoutObject
from .graph.scene_graph import GraphObject, SceneGraph

__all__ = ["GraphObject", "Layout", "LayoutObject", "SceneGraph"]
__version__ = "0.1.0"
