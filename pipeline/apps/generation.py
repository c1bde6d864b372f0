"""Scene graph -> N layouts written to a folder (the core of ``generate`` and ``exemplar``).

Output folder::

    graph.json           the scene graph (sln-scene-graph/1)
    graph.txt            the graph in English (pipeline.text.graph_to_text; parses back to it)
    text.txt             the description and the parser's notes (only with text input)
    layout_000.json ...  the N sampled layouts (sln-layout/1)
    sheet.png            top-down views of all N (pipeline.plot.save_layout_sheet)
    summary.json         seed, checkpoint, room size, per-layout share of satisfied relations

Everything is written to a temp folder beside the output and moved into place at the end.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..data.layout import Layout
from ..graph.scene_graph import SceneGraph

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_CHECKPOINT = REPO_ROOT / "scenes" / "checkpoints" / "sln.pt"


@dataclass(frozen=True)
class GenerationResult:
    """What :func:`generate_to_dir` wrote.

    Members:
        graph: the scene graph the layouts were sampled for.
        layouts: the N layouts, in file order.
        satisfied: (N,) share of the graph's relations each layout satisfies (NaN: no relations).
        out: the output folder.
    """

    graph: SceneGraph
    layouts: tuple[Layout, ...]
    satisfied: tuple[float, ...]
    out: Path


def load_generator(checkpoint: str | Path | None = None, device: str = "cpu"):
    """``LayoutGenerator.load`` with a missing or foreign file turned into an InputError."""
    from ..generator.sampling import LayoutGenerator

    path = Path(checkpoint) if checkpoint is not None else DEFAULT_CHECKPOINT
    if not path.is_file():
        raise InputError(f"checkpoint {str(path)!r} does not exist; pass --checkpoint PATH "
                         "(the shipped one is scenes/checkpoints/sln.pt)")
    try:
        return LayoutGenerator.load(path, device=device)
    except InputError as exc:
        raise InputError(f"checkpoint {str(path)!r}: {exc}") from None
    except Exception as exc:  # torch.load of a foreign or truncated file raises many kinds
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise InputError(f"cannot load checkpoint {str(path)!r} ({first}); pass a checkpoint "
                         "written by `python -m pipeline train`") from None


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
) -> GenerationResult:
    """Sample ``n`` layouts of ``graph`` (seeded) and write them with a top-down sheet.

    Args:
        graph: the scene graph. out: the output folder (new or empty, unless ``overwrite``).
        n: layouts to sample (>= 1). seed: sampling seed (same seed, same layouts).
        checkpoint: a 3D-SLN checkpoint (default scenes/checkpoints/sln.pt).
        room_size: (X, Y, Z) metres, or None to let the generator choose.
        prior: "fitted" (the Gaussian fitted to training posteriors) or "normal" (N(0, I)).
        text, notes: the description and the parser's notes, written to text.txt.
        extra_files: more text files to write, name -> content (the exemplar's input graph).
        extra_sheets: more top-down PNGs, name -> (layouts, titles) (the exemplar's fit).
        generator: an already loaded LayoutGenerator (tests, and callers sampling many graphs).
    """
    from ..render import plot
    from ..commands._output import staged_dir
    from ..graph.text import graph_to_text

    if not isinstance(n, int) or n < 1:
        raise InputError(f"-n must be a positive integer, got {n!r}")
    if prior not in ("fitted", "normal"):
        raise InputError(f"--prior must be 'fitted' or 'normal', got {prior!r}")
    size = check_room_size(room_size)
    gen = generator if generator is not None else load_generator(checkpoint)
    layouts = tuple(gen.sample(graph, n, seed, prior=prior, room_size=size))
    shares = tuple(satisfied_share(lay, graph) for lay in layouts)
    with staged_dir(out, overwrite=overwrite) as tmp:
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
        for k, lay in enumerate(layouts):
            (tmp / f"layout_{k:03d}.json").write_text(json.dumps(lay.to_json(), indent=1) + "\n")
        titles = [f"#{k} seed {seed}" + ("" if np.isnan(s) else f", {s:.0%} relations hold")
                  for k, s in enumerate(shares)]
        plot.save_layout_sheet(list(layouts), tmp / "sheet.png", titles=titles, ncols=min(3, n))
        summary = {
            "seed": seed, "n": n, "prior": prior,
            "checkpoint": str(checkpoint if checkpoint is not None else DEFAULT_CHECKPOINT),
            "room_size": list(size) if size is not None else None,
            "relations_satisfied": [None if np.isnan(s) else round(s, 4) for s in shares],
            "mean_relations_satisfied": None if not graph.relations else
            round(float(np.mean(shares)), 4),
        }
        (tmp / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return GenerationResult(graph, layouts, shares, Path(out))
