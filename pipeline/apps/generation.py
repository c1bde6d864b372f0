"""Scene graph -> N layouts written to a folder: the one core of ``sample``, ``generate`` and
``exemplar``.

Output folder of ``generate`` and ``exemplar`` (``sln sample`` writes only the layouts and the
sheet, see :func:`sample_to_folder`)::

    graph.json           the scene graph (sln-scene-graph/1)
    graph.txt            the graph in English (pipeline.graph.text.graph_to_text; parses back)
    text.txt             the description and the parser's notes (only with text input)
    layout_000.json ...  the N sampled layouts (sln-layout/1)
    sheet.png            top-down views of all N (pipeline.render.plot.save_layout_sheet)
    summary.json         seed, checkpoint, room size, per-layout share of satisfied relations

Everything is written to a temp folder beside the output and moved into place at the end.
"""
from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..data.layout import Layout
from ..errors import InputError, InputWarning
from ..generator.checkpoint import DEFAULT_CHECKPOINT
from ..generator.sampling import load_generator
from ..graph.scene_graph import SceneGraph, load_scene_graph
from ..io import atomic_dir

PRIORS = ("fitted", "normal", "zero")


@dataclass(frozen=True)
class GenerationResult:
    """What :func:`generate_to_dir` wrote.

    Members:
        graph: the scene graph the layouts were sampled for.
        layouts: the N layouts, in file order.
        satisfied: (N,) share of the graph's relations each layout satisfies (NaN: no relations).
        out: the output folder.
        room_warning: why the given room is too small for the graph, or None
            (:meth:`~pipeline.generator.sampling.LayoutGenerator.room_warning`; also issued as
            an :class:`~pipeline.errors.InputWarning`).
    """

    graph: SceneGraph
    layouts: tuple[Layout, ...]
    satisfied: tuple[float, ...]
    out: Path
    room_warning: str | None = None


def check_room_size(room_size: Sequence[float] | None) -> tuple[float, float, float] | None:
    if room_size is None:
        return None
    size = tuple(float(v) for v in room_size)
    if len(size) != 3 or not all(np.isfinite(size)) or min(size) <= 0:
        raise InputError(f"--room-size must be three positive numbers X Y Z in metres, got "
                         f"{list(room_size)}")
    return size


def satisfied_share(layout: Layout, graph: SceneGraph) -> float:
    """Share of the graph's relations that hold in the layout (NaN when it has none)."""
    from ..data.relations import relation_satisfied

    if not graph.relations:
        return float("nan")
    return float(np.mean(relation_satisfied(layout, graph)))


def generate_to_dir(
    graph: SceneGraph,
    out: str | Path,
    *,
    n: int = 6,
    seed: int = 0,
    checkpoint: str | Path | None = None,
    room_size: Sequence[float] | None = None,
    prior: str = "fitted",
    text: str | None = None,
    notes: Sequence[str] = (),
    extra_files: dict[str, str] | None = None,
    extra_sheets: dict[str, tuple[Sequence[Layout], Sequence[str]]] | None = None,
    overwrite: bool = False,
    generator=None,
    device: str = "cpu",
    details: bool = True,
    sheet_titles: Callable[[Sequence[Layout], Sequence[float]], Sequence[str]] | None = None,
    sheet_columns: int | None = None,
    raw: bool = False,
    check_room: bool = True,
) -> GenerationResult:
    """Sample ``n`` layouts of ``graph`` (seeded) and write them with a top-down sheet.

    Args:
        graph: the scene graph. out: the output folder (new or empty, unless ``overwrite``).
        n: layouts to sample (>= 1). seed: sampling seed (same seed, same layouts).
        checkpoint: a 3D-SLN checkpoint (default scenes/checkpoints/sln.pt).
        room_size: (X, Y, Z) metres, or None to let the generator choose.
        prior: "fitted" (the Gaussian fitted to training posteriors), "normal" (N(0, I)) or
            "zero" (the latent at zero).
        text, notes: the description and the parser's notes, written to text.txt.
        extra_files: more text files to write, name -> content (the exemplar's input graph).
        extra_sheets: more top-down PNGs, name -> (layouts, titles) (the exemplar's fit).
        generator: an already loaded LayoutGenerator (tests, and callers sampling many graphs).
        device: torch device of a generator loaded here.
        details: also write graph.json, graph.txt, text.txt and summary.json (False: only the
            layouts and the sheet, as ``sln sample``).
        sheet_titles: ``(layouts, shares) -> titles`` of the sheet's panels (default: seed and
            share of satisfied relations). sheet_columns: its columns (default ``min(3, n)``).
        raw: write the decoder's own output (denormalized, no shrink, clip, repair or settle;
            boxes may leave the room or interpenetrate), to see what the model itself does.
        check_room: warn when ``room_size`` is too small for the graph (False where the room is
            known to hold it: an exemplar's own room).
    """
    from ..graph.text import graph_to_text
    from ..render import plot

    if not isinstance(n, int) or n < 1:
        raise InputError(f"-n must be a positive integer, got {n!r}")
    if prior not in PRIORS:
        raise InputError(f"--prior must be one of {', '.join(map(repr, PRIORS))}, got {prior!r}")
    size = check_room_size(room_size)
    gen = generator if generator is not None else load_generator(checkpoint, device)
    room_warning = gen.room_warning(graph, size) if size is not None and check_room else None
    if room_warning is not None:
        warnings.warn(room_warning, InputWarning, stacklevel=2)
    layouts = tuple(gen.sample(graph, n, seed, prior=prior, room_size=size, raw=raw))
    shares = tuple(satisfied_share(lay, graph) for lay in layouts)
    with atomic_dir(out, overwrite=overwrite) as tmp:
        for k, lay in enumerate(layouts):
            (tmp / f"layout_{k:03d}.json").write_text(json.dumps(lay.to_json(), indent=1) + "\n",
                                                       encoding="utf-8")
        if sheet_titles is None:
            titles = [f"#{k} seed {seed}" + ("" if np.isnan(s) else f", {s:.0%} relations hold")
                      for k, s in enumerate(shares)]
        else:
            titles = list(sheet_titles(layouts, shares))
        plot.save_layout_sheet(list(layouts), tmp / "sheet.png", titles=titles,
                               ncols=sheet_columns if sheet_columns is not None else min(3, n))
        if not details:
            return GenerationResult(graph, layouts, shares, Path(out), room_warning)
        (tmp / "graph.json").write_text(json.dumps(graph.to_json(), indent=1) + "\n")
        try:
            (tmp / "graph.txt").write_text(graph_to_text(graph) + "\n")
        except InputError:  # more same-named objects than ordinals: no English form
            pass
        if text is not None:
            body = text.strip() + "\n"
            if notes:
                body += "\nparser notes:\n" + "".join(f"- {note}\n" for note in notes)
            (tmp / "text.txt").write_text(body)
        for name, content in (extra_files or {}).items():
            (tmp / name).write_text(content)
        for name, (lays, names) in (extra_sheets or {}).items():
            plot.save_layout_sheet(list(lays), tmp / name, titles=list(names),
                                   ncols=min(3, len(lays)))
        summary = {
            "seed": seed, "n": n, "prior": prior, "raw": bool(raw),
            "checkpoint": str(checkpoint if checkpoint is not None else DEFAULT_CHECKPOINT),
            "room_size": list(size) if size is not None else None,
            "room_warning": room_warning,
            "relations_satisfied": [None if np.isnan(s) else round(s, 4) for s in shares],
            "mean_relations_satisfied": None if not graph.relations else
            round(float(np.mean(shares)), 4),
        }
        (tmp / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return GenerationResult(graph, layouts, shares, Path(out), room_warning)


def sample_to_folder(*, graph_path, n: int, seed: int, out, checkpoint=None,
                     prior: str = "fitted", room_size=None, device: str = "cpu",
                     overwrite: bool = False, raw: bool = False) -> list[Path]:
    """Core of ``sln sample``: ``layout_000.json ...`` and ``sheet.png`` in ``out``.

    :func:`generate_to_dir` without the graph, text and summary files, with the sheet titled
    by seed and room size. Returns the written paths (the sheet last).
    """
    if not isinstance(n, int) or n < 1:
        raise InputError(f"-n: need a positive number of layouts, got {n!r}")
    graph = load_scene_graph(graph_path)

    def titles(layouts, shares):
        return [f"seed {seed} #{i} ({lay.room_size[0]:.1f}x{lay.room_size[1]:.1f} m)"
                + (", raw" if raw else "")
                for i, lay in enumerate(layouts)]

    result = generate_to_dir(graph, out, n=n, seed=seed, checkpoint=checkpoint,
                             room_size=room_size, prior=prior, overwrite=overwrite,
                             device=device, details=False, sheet_titles=titles, sheet_columns=2,
                             raw=raw)
    return [Path(out) / f"layout_{i:03d}.json" for i in range(len(result.layouts))] + \
        [Path(out) / "sheet.png"]
