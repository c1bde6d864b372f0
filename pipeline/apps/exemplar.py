"""Exemplar-based generation (paper section 5.3): example -> scene graph -> new layouts.

The example is a layout JSON or a target EXR (depth + labels, + instances when present, and the
camera and room size in its header, :mod:`pipeline.render.exr`). An EXR's objects are lifted to
boxes by :func:`pipeline.render.lift.fit_views` (see there how); the example's full scene
graph is then sampled from by :func:`pipeline.apps.generation.generate_to_dir`.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..data.layout import Layout
from ..errors import InputError
from ..render.lift import RAISED_CLASSES, ExemplarFit, FitSettings, fit_box, fit_views  # noqa: F401


def exemplar_graph(path: str | Path, settings: FitSettings | None = None) -> ExemplarFit:
    """The scene graph of an example: a layout JSON (its full scene graph) or a target EXR."""
    from ..data.relations import full_scene_graph

    path = Path(path)
    if path.exists() and not path.is_file():
        kind = "a folder" if path.is_dir() else "not a regular file"
        raise InputError(f"exemplar: input {str(path)!r} is {kind}; give a layout JSON or a "
                         "target EXR file")
    if not path.is_file():
        raise InputError(f"exemplar: input {str(path)!r} does not exist; give a layout JSON or "
                         "a target EXR")
    if path.suffix.lower() == ".exr":
        from ..render.exr import read_target

        target = read_target(path)
        inst = getattr(target, "instances", None)
        return fit_views(target.depth, target.labels, target.camera, target.room_size,
                         instances=inst, settings=settings)
    if path.suffix.lower() == ".json":
        from ..data.layout import load_layout

        layout = load_layout(path)
        return ExemplarFit(layout, full_scene_graph(layout), tuple([0] * layout.num_objects),
                           (), tuple(range(layout.num_objects)))
    raise InputError(f"exemplar: {str(path)!r} must be a layout .json or a target .exr")


def graph_agreement(a: Layout, b: Layout, settings=None) -> float:
    """Share of object pairs whose predicate is the same in two layouts of the same objects."""
    from ..data.relations import layout_relation_matrix

    if a.classes != b.classes:
        raise InputError(f"graph_agreement: the layouts hold different objects ({a.classes} vs "
                         f"{b.classes})")
    ma, mb = layout_relation_matrix(a, settings), layout_relation_matrix(b, settings)
    iu = np.triu_indices(a.num_objects, 1)
    if len(iu[0]) == 0:
        return 1.0
    # a pair agrees when both directions agree (the matrix holds i->j and j->i)
    same = (ma[iu] == mb[iu]) & (ma.T[iu] == mb.T[iu])
    return float(np.mean(same))


def run_exemplar(input_path: str | Path, out: str | Path, *, n: int = 6, seed: int = 0,
                 checkpoint=None, room_size=None, prior: str = "fitted",
                 overwrite: bool = False, generator=None, settings: FitSettings | None = None):
    """Core of ``python -m pipeline exemplar``: fit the example, then sample ``n`` layouts.

    Writes the folder of :func:`pipeline.apps.generation.generate_to_dir` plus ``exemplar.json``
    (the fitted or given layout), ``exemplar.png`` (its top-down view) and
    ``exemplar_notes.txt`` when fitting dropped or merged
    anything. The room size defaults to the example's (which holds its furniture, so only a
    given ``room_size`` is checked for being too small). Returns (ExemplarFit, GenerationResult).
    """
    from .generation import generate_to_dir

    fit = exemplar_graph(input_path, settings)
    size = room_size if room_size is not None else fit.layout.room_size
    extra = {"exemplar.json": json.dumps(fit.layout.to_json(), indent=1) + "\n"}
    if fit.notes:
        extra["exemplar_notes.txt"] = "".join(f"- {x}\n" for x in fit.notes)
    sheets = {"exemplar.png": ([fit.layout], [f"example: {fit.layout.num_objects} objects, "
                                               f"{len(fit.graph.relations)} relations"])}
    result = generate_to_dir(fit.graph, out, n=n, seed=seed, checkpoint=checkpoint,
                             room_size=size, prior=prior, extra_files=extra,
                             extra_sheets=sheets, overwrite=overwrite, generator=generator,
                             check_room=room_size is not None)
    return fit, result
