"""``sln evaluate --layouts DIR [--graphs DIR]``: any system's layouts beside ours, with the
peer metrics (:mod:`pipeline.eval.peer_metrics`) added to every row.

* ``--layouts DIR`` alone (what ``--graphs DIR`` used to mean): the layouts are the ground
  truth; training-style graphs are sampled from them and our methods are scored on those
  graphs (:func:`pipeline.apps.evaluate.evaluate`).
* ``--layouts DIR --graphs DIR``: the layouts are another system's answers to the scene graphs
  (``sln-scene-graph/1``) in the graphs folder, matched **by file name** (``X.json`` answers
  ``X.json``; objects in the graph's order, same classes). They are scored as the method row
  ``layouts`` (one proposal per graph; raw = delivered; the STD and L1 columns, which need
  several samples or a ground truth, are left empty). ``methods`` adds our methods on the same
  graphs, with the given layouts as their references (room sizes, and for Ground truth /
  Perturbed / Random the boxes and sizes).

Every row gains ``plausibility["peer"]``: out-of-bounds share (raw proposals), walkable rate
(delivered, mean over layouts), CKL of the delivered classes against ``ckl_reference`` (the
training split's class counts by default) and constraint accuracy per category (first
proposal, raw, like Table 1; the box categories against the reference layout, so left empty
for the ``layouts`` row, whose reference is itself).
"""
from __future__ import annotations

import dataclasses
import json
import math
from collections import Counter
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..data.layout import Layout
from ..errors import InputError
from ..eval import peer_metrics as pm
from ..generator.baselines import Proposals
from ..graph.scene_graph import SceneGraph, load_scene_graph
from ..io import write_text
from . import evaluate as ev

LAYOUTS_ROW = "layouts"


class PeerTally:
    """Running sums of the peer metrics of one method."""

    def __init__(self):
        self.out = self.objects = 0
        self.walkable: list[float] = []
        self.classes: Counter = Counter()
        self.constraints = {c: [0, 0] for c in pm.CATEGORIES}

    def add(self, graph: SceneGraph, reference: Layout, prop: Proposals,
            with_reference_boxes: bool = True) -> None:
        room = prop.room_size
        for s in range(prop.num_samples):
            oob = pm.out_of_bounds(prop.raw_boxes[s], prop.angle_bins[s], room)
            self.out += int(oob.sum())
            self.objects += len(oob)
            self.walkable.append(pm.layout_walkable_rate(
                prop.delivered_boxes[s], prop.delivered_bins[s], prop.classes, room))
            self.classes.update(prop.classes)
        got = pm.constraint_accuracy(
            graph, prop.raw_boxes[0], prop.angle_bins[0],
            reference.boxes if with_reference_boxes else None, reference.angle_bins)
        for cat, (ok, n) in got.items():
            self.constraints[cat][0] += ok
            self.constraints[cat][1] += n

    def summary(self, ckl_reference: dict | None) -> dict:
        frac = lambda a, b: a / b if b else float("nan")  # noqa: E731
        return {
            "out_of_bounds": frac(self.out, self.objects),
            "walkable_rate": float(np.mean(self.walkable)) if self.walkable else float("nan"),
            "ckl": pm.ckl(self.classes, ckl_reference) if ckl_reference else float("nan"),
            "constraint_accuracy": {c: frac(ok, n) for c, (ok, n) in self.constraints.items()},
            "constraint_counts": {c: {"satisfied": ok, "total": n}
                                  for c, (ok, n) in self.constraints.items()},
        }


class RecordingMethod:
    """A :class:`~pipeline.generator.baselines.LayoutMethod` whose proposals also feed a
    :class:`PeerTally` (attributes such as ``generator`` pass through)."""

    def __init__(self, method, with_reference_boxes: bool = True):
        self._method = method
        self.name = method.name
        self.tally = PeerTally()
        self._with_ref = with_reference_boxes

    def __getattr__(self, item):
        return getattr(self._method, item)

    def propose(self, graphs, references, n, seeds):
        props = self._method.propose(graphs, references, n, seeds)
        for graph, ref, prop in zip(graphs, references, props):
            self.tally.add(graph, ref, prop, self._with_ref)
        return props


class GivenLayouts:
    """The method whose proposals are given layouts (another system's output): graph g's
    proposal is ``layouts[g]``, repeated ``n`` times (raw = delivered)."""

    name = LAYOUTS_ROW

    def __init__(self, layouts: Sequence[Layout]):
        self.layouts = list(layouts)
        self._index = {id(lay): g for g, lay in enumerate(self.layouts)}

    def propose(self, graphs, references, n, seeds):
        return [Proposals.from_layouts([self.layouts[self._index[id(ref)]]] * n)
                for ref in references]


# ---------------------------------------------------------------------------------- loading
def _layout_files(folder, n: int | None, what: str) -> list[Path]:
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{what} {str(folder)!r} is not a folder; pass a folder of JSON files")
    files = sorted(p for p in folder.iterdir() if p.suffix == ".json" and p.is_file()
                   and p.name != "import_report.json")
    if not files:
        raise InputError(f"{what} {str(folder)!r} holds no *.json files")
    return files[:n] if n is not None else files


def load_answered_graphs(layouts_dir, graphs_dir, n: int | None = None, *,
                         skip_invalid: bool = False, log: Callable[[str], None] | None = None
                         ) -> tuple[list[Layout], list[SceneGraph], list[str]]:
    """The layouts of ``layouts_dir`` and, by file name, the graphs they answer.

    With ``skip_invalid`` a pair with an invalid or missing file is left out with a line to
    ``log`` (``skipped FILE: reason``) instead of stopping at the first.
    """
    files = _layout_files(layouts_dir, n, "--layouts")
    gdir = Path(graphs_dir)
    if not gdir.is_dir():
        raise InputError(f"--graphs {str(gdir)!r} is not a folder; pass the folder of "
                         "sln-scene-graph/1 files the layouts answer")
    layouts, graphs, names = [], [], []
    for f in files:
        try:
            lay, graph = _answered_pair(f, gdir)
        except InputError as exc:
            if not skip_invalid:
                raise
            if log is not None:
                log(f"skipped {f}: {exc}")
            continue
        layouts.append(lay)
        graphs.append(graph)
        names.append(f.stem)
    if not layouts:
        raise InputError(f"--layouts {str(layouts_dir)!r}: none of its {len(files)} layouts "
                         "has a valid answered graph (each was skipped)")
    return layouts, graphs, names


def _answered_pair(f: Path, gdir: Path) -> tuple[Layout, SceneGraph]:
    g = gdir / f.name
    if not g.is_file():
        raise InputError(f"--graphs {str(gdir)!r} has no {f.name} for layout {f}; graphs "
                         "are matched to layouts by file name")
    lay = ev.load_layout(f)
    graph = load_scene_graph(g)
    if [o.cls for o in graph.objects] != lay.classes:
        raise InputError(f"{f}: its objects {lay.classes} differ from those of graph {g} "
                         f"({[o.cls for o in graph.objects]}); a layout must list the "
                         "graph's objects in the graph's order")
    return lay, graph


def ckl_reference_counts(source) -> dict | None:
    """Class counts for CKL: ``"dataset"`` (the training split's statistics), a folder of
    layouts, or None (no CKL)."""
    if source is None:
        return None
    if source == "dataset":
        from ..data import dataset

        return {c: v["count"] for c, v in dataset.load_stats("train")["classes"].items()}
    counts: Counter = Counter()
    for f in _layout_files(source, None, "--ckl-reference"):
        counts.update(ev.load_layout(f).classes)
    return dict(counts)


# ------------------------------------------------------------------------------------- runs
def _with_peers(result: ev.EvaluationResult, wrapped: dict, ckl_ref) -> ev.EvaluationResult:
    rows = []
    for row in result.rows:
        rec = wrapped.get(row.name)
        if rec is not None:
            row = dataclasses.replace(
                row, plausibility={**row.plausibility, "peer": rec.tally.summary(ckl_ref)})
        if row.name == LAYOUTS_ROW:  # one answer per graph and no ground truth
            nan = float("nan")
            row = dataclasses.replace(row, l1=nan, std_size=nan, std_position=nan,
                                      std_rotation_bins=nan, std_rotation_circular=nan,
                                      delivered={**row.delivered, "l1": nan, "std_position": nan})
        rows.append(row)
    return dataclasses.replace(result, rows=tuple(rows))


def evaluate_layouts(*, layouts_dir, graphs_dir=None, n: int | None = None, seed: int = 0,
                     samples: int = 10, methods: Sequence[str] | None = None,
                     ckl_reference="dataset", log: Callable[[str], None] | None = None,
                     skip_invalid: bool = False, **kwargs) -> ev.EvaluationResult:
    """See the module docstring. ``kwargs`` go to :func:`pipeline.apps.evaluate.evaluate`
    (``--layouts`` alone) or :func:`pipeline.apps.evaluate.build_methods` (``checkpoint_dir``,
    ``device``) with ``--graphs``. ``skip_invalid``: leave out invalid files (one ``log``
    line each) instead of stopping at the first."""
    wrapped: dict[str, RecordingMethod] = {}

    def wrap(method, with_ref=True):
        wrapped[method.name] = RecordingMethod(method, with_ref)
        return wrapped[method.name]

    if graphs_dir is None:
        # bad input fails before the slow reads (skipped files are reported by evaluate)
        ev.load_layout_folder(layouts_dir, n, skip_invalid=skip_invalid)
        ckl_ref = ckl_reference_counts(ckl_reference)
        result = ev.evaluate(graphs_dir=layouts_dir, n=n, seed=seed, samples=samples,
                             methods=methods, log=log, wrap_method=wrap,
                             skip_invalid=skip_invalid, **kwargs)
        return _with_peers(result, wrapped, ckl_ref)
    layouts, graphs, names = load_answered_graphs(layouts_dir, graphs_dir, n,
                                                  skip_invalid=skip_invalid, log=log)
    ckl_ref = ckl_reference_counts(ckl_reference)
    size_ranges = kwargs.pop("size_ranges", "dataset")
    if size_ranges == "dataset":
        from ..data import dataset

        size_ranges = dataset.training_size_ranges(cache_dir=kwargs.pop("cache_dir", None))
    settings = ev.EvaluationSettings(samples=samples, size_ranges=size_ranges,
                                     diversity_graphs=kwargs.pop("diversity_graphs", None))
    built, skipped = ev.build_methods(list(methods or ()), kwargs.pop("checkpoint_dir", None),
                                      device=kwargs.pop("device", "cpu"))
    runs = [wrap(GivenLayouts(layouts), with_ref=False)] + [wrap(m) for m in built]
    result = ev.evaluate_methods(
        runs, graphs, layouts, seed=seed, settings=settings, skipped=skipped, log=log,
        source=f"{len(layouts)} layouts from {layouts_dir} answering the graphs in {graphs_dir}")
    return _with_peers(result, wrapped, ckl_ref)


# ----------------------------------------------------------------------------------- tables
def _pct(v) -> str:
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.1f}"


def peer_markdown(result: ev.EvaluationResult) -> str:
    head = (["Method", "Out of bounds (%)", "Walkable (%)", "CKL (x100)"]
            + [f"{c} (%)" for c in pm.CATEGORIES])
    lines = ["## Peer metrics (PhyScene, scene-graph line, ATISS)", "",
             f"Walkable rate: {pm.GRID_M} m grid, agent radius {pm.AGENT_RADIUS_M} m; CKL = "
             "KL(reference || method) of the class frequencies; constraint accuracy over the "
             "graphs' related pairs (docs/evaluation.md, \"Peer metrics\").", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in result.rows:
        peer = row.plausibility.get("peer")
        if peer is None:
            continue
        ckl = peer["ckl"]
        cells = [row.name, _pct(peer["out_of_bounds"]), _pct(peer["walkable_rate"]),
                 "" if math.isnan(ckl) else f"{100 * ckl:.2f}"]
        cells += [_pct(peer["constraint_accuracy"][c]) for c in pm.CATEGORIES]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_results(result: ev.EvaluationResult, out_dir) -> tuple[Path, Path]:
    """``results.md`` (the evaluation tables, then the peer table) and ``results.json``."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {str(out)!r} is a file; pass a folder for the results")
    out.mkdir(parents=True, exist_ok=True)
    md = result.to_markdown().rstrip("\n") + "\n\n" + peer_markdown(result)
    write_text(out / "results.md", md)
    write_text(out / "results.json", json.dumps(ev._finite(result.to_json()), indent=2) + "\n")
    return out / "results.md", out / "results.json"
