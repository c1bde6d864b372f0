"""Evaluation: the paper's Table 1 analog, plus plausibility, on held-out scene graphs.

For every ground-truth layout a training-style scene graph is sampled from it
(:func:`pipeline.relations.sample_training_graph`, seeded per layout, attributes drawn against
the training split's cut-offs), and every method proposes ``samples`` layouts for that graph:

* scene-graph accuracy (with and without room edges, and per predicate) and the L1 box loss use
  the first proposal of each graph, as the paper does;
* the STD columns use all ``samples`` proposals of each graph (of the first
  ``diversity_graphs`` graphs when that is set);
* the collision rate and the out-of-room rate pool all proposals of all graphs.

**Raw and delivered proposals.** A method's *raw* proposal is its boxes as it made them; the
*delivered* layout is what a user receives: for the baselines the raw boxes translated back into
the room (:func:`pipeline.layout.clip_boxes_to_room`), for a generator the layouts of its own
``sample`` (shrink to fit, near-miss relations repaired by small plan translations
(:mod:`pipeline.repair`), objects settled onto the supports the graph puts them ``on``
(:mod:`pipeline.settle`), clip). The Table 1 columns (accuracy, L1, STD) and the out-of-room
rate are measured on the raw proposals, as the paper measures its networks' outputs: after the
post-processing every room edge and every ``on`` edge holds by construction (the authors'
script counts room edges that way) and the clip squeezes the spread of whatever it moves. The collision rate is measured
on the delivered layouts, since that is what a user sees. A second table gives accuracy, L1 and
STD (position) of the delivered layouts. Collisions exempt the pairs that the ground truth relates by on / inside /
surrounding, and pairs with a rug (they overlap by design).

Numbers are pooled (micro averages): relations over all graphs for accuracy, box coordinates for
L1, objects for the STD columns, pairs for collisions, objects for out-of-room.
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..eval import metrics
from ..eval.plausibility import PlausibilityTally
from ..data import relations
from ..generator.baselines import GroundTruthLayouts, LayoutMethod, PerturbedLayouts, RandomLayouts
from ..errors import InputError
from ..io import write_text
from .evaluation_table import COLUMNS, PAPER_TABLE1, SIZE_BUCKETS, evaluation_markdown  # noqa: F401
from ..data.layout import Layout, load_layout
from ..graph.scene_graph import SceneGraph
from ..generator.checkpoint import CHECKPOINT_DIR

RESULTS_FORMAT = "sln-evaluation/1"
DEFAULT_CHECKPOINT_DIR = CHECKPOINT_DIR
METHOD_NAMES = ("Ground truth", "Random", "Perturbed", "GCN", "GCN+noise", "3D-SLN")
GRAPH_MIXES = ("paper", "mixed", "neighbour")

@dataclass(frozen=True)
class EvaluationSettings:
    """How the evaluation runs.

    Members:
        samples: proposals per graph for the STD, collision and out-of-room columns (10 as the
            paper); accuracy and L1 use the first one.
        diversity_graphs: compute the STD columns on the first this many graphs only (None: all).
        partners_per_object: random partner relations per object in the sampled graphs (1, as
            in training).
        batch_graphs: graphs handed to a method at once (models batch them into one pass).
        metric_settings: tolerances of the plausibility metrics.
        relation_settings: rules that make the graphs and judge them (None: the defaults).
        graph_mix: ``"paper"`` (every room whole, one partner per object, as the paper and
            training sample them) or ``"mixed"`` (graphs of every size and density: whole
            rooms, random sub-rooms of 2..O objects, every pair related;
            :func:`pipeline.apps.quality.mixed_test_graphs`) or ``"neighbour"`` (each object
            related to a near neighbour, as people write graphs, whole rooms and sub-rooms;
            :func:`pipeline.apps.quality.neighbour_test_graphs`).
        size_ranges: per-class plausible sizes (:func:`pipeline.data.sizes.class_size_ranges`
            of the training split) for the size-plausibility column; None: not measured.
    """

    samples: int = 10
    diversity_graphs: int | None = None
    partners_per_object: int = 1
    batch_graphs: int = 128
    metric_settings: metrics.MetricSettings = field(default_factory=metrics.MetricSettings)
    relation_settings: relations.RelationSettings | None = None
    graph_mix: str = "paper"
    size_ranges: dict | None = None

    def __post_init__(self):
        if not isinstance(self.samples, int) or self.samples < 2:
            raise InputError(
                f"samples must be an integer >= 2 (a spread needs two samples), got {self.samples!r}"
            )
        if self.diversity_graphs is not None and (
                not isinstance(self.diversity_graphs, int) or self.diversity_graphs < 1):
            raise InputError(
                f"diversity_graphs must be an integer >= 1 or None, got {self.diversity_graphs!r}"
            )
        if not isinstance(self.batch_graphs, int) or self.batch_graphs < 1:
            raise InputError(f"batch_graphs must be an integer >= 1, got {self.batch_graphs!r}")
        if self.graph_mix not in GRAPH_MIXES:
            raise InputError(f"graph mix {self.graph_mix!r} is unknown; use one of {GRAPH_MIXES}")


@dataclass(frozen=True)
class MethodScores:
    """One row of the table (see the module docstring for what is measured on raw proposals and
    what on delivered layouts, and how each number is pooled).

    Members:
        accuracy, accuracy_with_room: scene-graph accuracy in [0, 1].
        accuracy_room_assumed: the authors' accuracy (every room edge counted as satisfied),
            the one comparable with the paper's Table 1.
        l1: mean absolute error of room-normalized boxes.
        std_size, std_position: in room-normalized units; std_rotation_bins: non-circular, in
            bins (the paper's); std_rotation_circular: circular, in bins.
        collision_rate: colliding / eligible object pairs; out_of_room_rate: objects out / all.
        per_predicate: predicate -> (satisfied, total); room edges under ``__in_room__``.
        num_graphs, num_diversity_graphs, samples: what the numbers were computed over.
        seconds: wall time of proposing and scoring.
        delivered: accuracy, accuracy_with_room, l1, std_position and per_predicate of the
            delivered (post-processed) layouts, for comparison with the raw-proposal columns.
        plausibility: ``{"raw": {...}, "delivered": {...}}`` over all proposals, each with
            ``col_obj`` (share of objects in a colliding pair, PhyScene's Col_obj),
            ``col_scene`` (share of layouts with any), ``floating`` (share of objects resting
            on nothing, hanging lamps whose tops miss the ceiling included,
            :func:`pipeline.eval.metrics.unsupported_objects`),
            ``size_plausible`` (share of objects whose three sizes lie in the class's
            training range, 0.5-99.5 % widened 10 %),
            ``size_distance`` (per-class Wasserstein distance of log sizes to the references),
            ``accuracy_by_size`` (first proposal; graphs of 2-4 / 5-8 / 9-14 / 15-20 objects);
            plus ``active_dims`` (3D-SLN: latent dimensions with KL > 0.01 nats on the graphs).
    """

    name: str
    accuracy: float
    accuracy_with_room: float
    accuracy_room_assumed: float
    l1: float
    std_size: float
    std_position: float
    std_rotation_bins: float
    std_rotation_circular: float
    collision_rate: float
    out_of_room_rate: float
    per_predicate: dict[str, tuple[int, int]]
    num_graphs: int
    num_diversity_graphs: int
    samples: int
    seconds: float
    delivered: dict = field(default_factory=dict)
    plausibility: dict = field(default_factory=dict)


@dataclass(frozen=True)
class EvaluationResult:
    """The table and what it was computed on."""

    source: str
    seed: int
    num_graphs: int
    settings: EvaluationSettings
    rows: tuple[MethodScores, ...]
    skipped: tuple[tuple[str, str], ...] = ()
    graph_summary: dict = field(default_factory=dict)

    def row(self, name: str) -> MethodScores:
        for r in self.rows:
            if r.name == name:
                return r
        raise KeyError(f"no row {name!r}; rows are {[r.name for r in self.rows]}")

    def to_json(self) -> dict:
        settings = asdict(self.settings)
        return {
            "format": RESULTS_FORMAT,
            "source": self.source,
            "seed": self.seed,
            "num_graphs": self.num_graphs,
            "settings": settings,
            "graphs": self.graph_summary,
            "rows": [
                {**{k: v for k, v in asdict(r).items() if k != "per_predicate"},
                 "per_predicate": {p: {"satisfied": s, "total": t}
                                   for p, (s, t) in r.per_predicate.items()}}
                for r in self.rows
            ],
            "skipped": {name: why for name, why in self.skipped},
            "paper_table1": {
                name: dict(zip(("accuracy_pct", "l1", "std_size", "std_position",
                                "std_rotation_bins"), vals))
                for name, vals in PAPER_TABLE1.items()
            },
        }

    def to_markdown(self) -> str:
        """The tables as markdown (:func:`pipeline.apps.evaluation_table.evaluation_markdown`)."""
        return evaluation_markdown(self)


# ----------------------------------------------------------------------------------- graphs
def training_graphs(
    layouts: Sequence[Layout], seed: int, *, partners_per_object: int = 1,
    cutoffs: relations.AttributeCutoffs | None = None,
    relation_settings: relations.RelationSettings | None = None,
) -> list[SceneGraph]:
    """One training-style graph per layout; layout g's graph depends only on (seed, g)."""
    _check_seed(seed)
    return [
        relations.sample_training_graph(
            lay, np.random.default_rng([seed, g]), partners_per_object=partners_per_object,
            cutoffs=cutoffs, settings=relation_settings)
        for g, lay in enumerate(layouts)
    ]


def _check_seed(seed) -> None:
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")


def method_seeds(seed: int, name: str, num_graphs: int) -> list[int]:
    """Per-graph seeds of one method: graph g's proposals depend on (seed, method, g) only."""
    key = zlib.crc32(name.encode())  # stable across runs, unlike hash()
    return [int(np.random.SeedSequence([seed, key, g]).generate_state(1)[0])
            for g in range(num_graphs)]


def load_layout_folder(folder: str | Path, n: int | None = None, *, skip_invalid: bool = False,
                       log: Callable[[str], None] | None = None) -> list[Layout]:
    """The layouts ``*.json`` of a folder, in name order (the first ``n`` files when given).

    With ``skip_invalid`` an invalid file is left out with a line to ``log`` (``skipped FILE:
    reason``) instead of stopping the run; a folder without one valid layout is still an error.
    """
    folder = Path(folder)
    if not folder.exists():
        raise InputError(f"--layouts folder {str(folder)!r} does not exist; pass a folder of "
                         "sln-layout/1 JSON files")
    if not folder.is_dir():
        raise InputError(f"--layouts {str(folder)!r} is a file, not a folder; pass the folder "
                         "that holds the layout JSON files")
    files = sorted(p for p in folder.iterdir() if p.suffix == ".json" and p.is_file()
                   and p.name != "import_report.json")  # what `sln import` writes beside them
    if not files:
        raise InputError(f"--layouts folder {str(folder)!r} holds no *.json layout files; "
                         "write layouts there (format sln-layout/1)")
    if n is not None:
        files = files[:n]
    if not skip_invalid:
        return [load_layout(p) for p in files]
    layouts = []
    for p in files:
        try:
            layouts.append(load_layout(p))
        except InputError as exc:
            if log is not None:
                log(f"skipped {p}: {exc}")
    if not layouts:
        raise InputError(f"--layouts folder {str(folder)!r}: none of its {len(files)} files is a "
                         "valid layout (each was skipped)")
    return layouts


# ------------------------------------------------------------------------------------ core
class _Scores:
    """Running sums of one method's metrics."""

    def __init__(self):
        self.acc: list[metrics.GraphAccuracy] = []  # raw proposals
        self.acc_delivered: list[metrics.GraphAccuracy] = []
        self.l1_sum = self.l1_delivered_sum = 0.0
        self.l1_count = 0
        self.std: list[metrics.DiversityStd] = []  # raw proposals
        self.std_delivered_position: list[np.ndarray] = []
        self.pairs_hit = 0
        self.pairs_checked = 0
        self.objects_out = 0
        self.objects_seen = 0
        self.physical = {"raw": PlausibilityTally(SIZE_BUCKETS),
                         "delivered": PlausibilityTally(SIZE_BUCKETS)}


def _score_graph(acc: _Scores, graph: SceneGraph, ref: Layout, exempt: np.ndarray, prop,
                 with_diversity: bool, settings: EvaluationSettings) -> None:
    ms = settings.metric_settings
    room = ref.room_size
    in_room = np.stack([
        metrics.objects_in_room(prop.raw_boxes[s], prop.angle_bins[s], room, ms.room_tolerance_m)
        for s in range(prop.num_samples)
    ])  # (S, O), raw proposals
    acc.acc.append(metrics.raw_scene_graph_accuracy(
        prop.raw_boxes[0], prop.angle_bins[0], room, graph,
        relation_settings=settings.relation_settings, settings=ms))
    acc.acc_delivered.append(metrics.raw_scene_graph_accuracy(
        prop.delivered_boxes[0], prop.delivered_bins[0], room, graph,
        relation_settings=settings.relation_settings, settings=ms))
    gt = ref.normalized_boxes()  # (O, 6)
    raw_norm = prop.normalized()  # (S, O, 6)
    delivered_norm = prop.normalized(delivered=True)
    # Pooled over box coordinates: each graph's mean weighted by its number of coordinates.
    acc.l1_sum += metrics.l1_box_loss(raw_norm[0], gt) * gt.size
    acc.l1_delivered_sum += metrics.l1_box_loss(delivered_norm[0], gt) * gt.size
    acc.l1_count += gt.size
    if with_diversity:
        acc.std.append(metrics.diversity_std(raw_norm, prop.angle_bins, ddof=ms.std_ddof))
        acc.std_delivered_position.append(metrics.diversity_std(
            delivered_norm, prop.delivered_bins, ddof=ms.std_ddof).position)
    for boxes, bins in zip(prop.delivered_boxes, prop.delivered_bins):
        hit = metrics.collisions(boxes, bins, exempt=exempt, min_fraction=ms.collision_fraction)
        acc.pairs_hit += len(hit.pairs)
        acc.pairs_checked += hit.num_checked
    acc.objects_out += int((~in_room).sum())
    acc.objects_seen += in_room.size
    classes = [o.cls for o in graph.objects]
    exempt_all = exempt | metrics.graph_overlap_exempt(graph, ms.collision_free_classes)
    for kind, all_boxes, all_bins, first in (
            ("raw", prop.raw_boxes, prop.angle_bins, acc.acc[-1]),
            ("delivered", prop.delivered_boxes, prop.delivered_bins, acc.acc_delivered[-1])):
        phys = acc.physical[kind]
        for boxes, bins in zip(all_boxes, all_bins):
            phys.add(boxes, bins, classes, exempt_all, settings.size_ranges, ms.collision_fraction,
                     ceiling=room[2], room_size=room)
        phys.add_accuracy(graph.num_objects, first.satisfied)


def _finish(name: str, acc: _Scores, samples: int, seconds: float,
            reference_sizes: dict | None = None, with_sizes: bool = False) -> MethodScores:
    summary = metrics.summarize_accuracy(acc.acc)
    delivered = metrics.summarize_accuracy(acc.acc_delivered)

    def pooled(values):
        return float(np.mean(np.concatenate(values))) if values else float("nan")

    l1 = (lambda total: total / acc.l1_count if acc.l1_count else float("nan"))
    return MethodScores(
        name=name,
        accuracy=summary.accuracy,
        accuracy_with_room=summary.accuracy_with_room,
        accuracy_room_assumed=summary.accuracy_room_assumed,
        l1=l1(acc.l1_sum),
        std_size=pooled([d.size for d in acc.std]),
        std_position=pooled([d.position for d in acc.std]),
        std_rotation_bins=pooled([d.rotation_bins for d in acc.std]),
        std_rotation_circular=pooled([d.rotation_circular for d in acc.std]),
        collision_rate=acc.pairs_hit / acc.pairs_checked if acc.pairs_checked else 0.0,
        out_of_room_rate=acc.objects_out / acc.objects_seen if acc.objects_seen else 0.0,
        per_predicate=summary.per_predicate,
        num_graphs=len(acc.acc),
        num_diversity_graphs=len(acc.std),
        samples=samples,
        seconds=seconds,
        delivered={"accuracy": delivered.accuracy,
                   "accuracy_with_room": delivered.accuracy_with_room,
                   "l1": l1(acc.l1_delivered_sum),
                   "std_position": pooled(acc.std_delivered_position),
                   "per_predicate": {p: {"satisfied": ok, "total": n}
                                     for p, (ok, n) in delivered.per_predicate.items()}},
        plausibility={kind: phys.summary(reference_sizes or {}, with_sizes)
                      for kind, phys in acc.physical.items()},
    )


def evaluate_methods(
    methods: Sequence[LayoutMethod], graphs: Sequence[SceneGraph], references: Sequence[Layout],
    *, seed: int = 0, settings: EvaluationSettings = EvaluationSettings(), source: str = "",
    skipped: Sequence[tuple[str, str]] = (), log: Callable[[str], None] | None = None,
) -> EvaluationResult:
    """Score every method on the given graphs (the core that the CLI and the tests call).

    Args:
        methods: objects with ``name`` and ``propose(graphs, references, n, seeds)``
            (:mod:`pipeline.baselines`).
        graphs: G scene graphs; ``references[g]`` is graph g's ground-truth layout (objects in
            the same order).
        seed: seeds every method's proposals (graph g of method m from (seed, m, g)).
        skipped: (method, reason) pairs to list in the table as not evaluated.
        log: called with one line per finished method (progress), or None.
    """
    _check_seed(seed)
    if len(graphs) != len(references) or not graphs:
        raise InputError(
            f"need one reference layout per graph and at least one graph, got {len(graphs)} "
            f"graphs and {len(references)} layouts"
        )
    names = [m.name for m in methods]
    if len(set(names)) != len(names):
        raise ValueError(f"method names must be unique, got {names}")
    exempt = [metrics.overlap_exempt(
        relations.relation_matrix(r.boxes, r.angle_bins, settings.relation_settings), r.classes,
        settings.metric_settings.collision_free_classes) for r in references]
    reference_sizes: dict[str, list] = {}
    for ref in references:
        for cls, size in zip(ref.classes, ref.boxes[:, 3:] - ref.boxes[:, :3]):
            reference_sizes.setdefault(cls, []).append(size)
    n_div = len(graphs) if settings.diversity_graphs is None else min(
        settings.diversity_graphs, len(graphs))
    rows = []
    for method in methods:
        t0 = time.perf_counter()
        acc = _Scores()
        seeds = method_seeds(seed, method.name, len(graphs))
        for start in range(0, len(graphs), settings.batch_graphs):
            stop = min(start + settings.batch_graphs, len(graphs))
            props = method.propose(list(graphs[start:stop]), list(references[start:stop]),
                                   settings.samples, seeds[start:stop])
            for g, prop in zip(range(start, stop), props):
                _score_graph(acc, graphs[g], references[g], exempt[g], prop, g < n_div, settings)
        row = _finish(method.name, acc, settings.samples, time.perf_counter() - t0,
                      reference_sizes, settings.size_ranges is not None)
        if getattr(method, "generator", None) is not None and method.name == "3D-SLN":
            from .quality import TestGraph, active_dims

            dims = active_dims(method.generator, [TestGraph(gr, ref, "") for gr, ref in
                                                  zip(graphs[:500], references[:500])])
            row = dataclasses.replace(row, plausibility={**row.plausibility, "active_dims": dims})
        rows.append(row)
        if log is not None:
            log(f"{method.name}: {row.seconds:.1f} s")
    counts = np.array([g.num_objects for g in graphs])
    rels = np.array([len(g.relations) for g in graphs])
    summary = {"mean_objects": float(counts.mean()), "mean_relations": float(rels.mean()),
               "total_relations": int(rels.sum()), "total_objects": int(counts.sum())}
    return EvaluationResult(source, int(seed), len(graphs), settings, tuple(rows),
                            tuple(skipped), summary)


# ------------------------------------------------------------------------------ top level
def evaluate(
    *, split: str = "test", n: int | None = 1000, seed: int = 0, samples: int = 10,
    graphs_dir: str | Path | None = None, checkpoint_dir: str | Path | None = None,
    methods: Sequence[str] | None = None, diversity_graphs: int | None = None,
    cache_dir: str | Path | None = None, device: str = "cpu",
    cutoffs: relations.AttributeCutoffs | str | None = "dataset",
    log: Callable[[str], None] | None = None, graph_mix: str = "paper",
    size_ranges: dict | str | None = "dataset",
    wrap_method: Callable[[LayoutMethod], LayoutMethod] | None = None,
    skip_invalid: bool = False,
) -> EvaluationResult:
    """Build the graphs and methods and run :func:`evaluate_methods`.

    Args:
        split, n: the dataset split and how many of its layouts (ignored with ``graphs_dir``
            except that ``n`` caps the number of files).
        graphs_dir: a folder of ``sln-layout/1`` JSON files to evaluate on instead.
        checkpoint_dir: where ``sln.pt`` and ``gcn.pt`` are (default ``scenes/checkpoints``);
            model rows whose checkpoint is missing are skipped and listed as such.
        methods: names from :data:`METHOD_NAMES` (default: all).
        device: torch device of the models (chosen here, at the edge, never in a library).
        cutoffs: attribute cut-offs of the sampled graphs: ``"dataset"`` (the training split's,
            :func:`pipeline.dataset.attribute_cutoffs`, as in training), given cut-offs, or None
            (every attribute ``none``).
        graph_mix: ``"paper"`` or ``"mixed"`` (see :class:`EvaluationSettings`).
        size_ranges: ``"dataset"`` (the training split's, as the shipped generator was
            trained on), given ranges, or None (no size-plausibility column).
        wrap_method: applied to every built method (``pipeline.apps.evaluate_layouts`` adds
            the peer metrics this way).
        skip_invalid: with ``graphs_dir``, leave out invalid files (one ``log`` line each)
            instead of stopping at the first.
    """
    _check_seed(seed)
    if n is not None and (not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1):
        raise InputError(f"n must be an integer >= 1, got {n!r}")
    wanted = list(METHOD_NAMES if methods is None else methods)
    unknown = [m for m in wanted if m not in METHOD_NAMES]
    if unknown or not wanted:
        raise InputError(f"unknown method(s) {unknown}; choose from {list(METHOD_NAMES)}")
    if isinstance(size_ranges, str):
        if size_ranges != "dataset":
            raise InputError(f"size_ranges must be 'dataset', a dict or None, got {size_ranges!r}")
        from ..data import dataset

        if log is not None:
            log("reading the training split for the per-class size ranges")
        size_ranges = dataset.training_size_ranges(cache_dir=cache_dir)
    settings = EvaluationSettings(samples=samples, diversity_graphs=diversity_graphs,
                                  graph_mix=graph_mix, size_ranges=size_ranges)
    if graphs_dir is not None:
        references = load_layout_folder(graphs_dir, n, skip_invalid=skip_invalid, log=log)
        source = f"{len(references)} layouts from {graphs_dir}"
    else:
        from ..data import dataset  # imported only where needed: the folder path does without it

        if split not in ("train", "val", "test"):
            raise InputError(f"split must be 'train', 'val' or 'test', got {split!r}")
        references = dataset.load_split(split, n, cache_dir=cache_dir)
        source = f"{split} split, first {len(references)} rooms"
    if isinstance(cutoffs, str):
        if cutoffs != "dataset":
            raise InputError(f"cutoffs must be 'dataset', AttributeCutoffs or None, got {cutoffs!r}")
        from ..data import dataset

        cutoffs = dataset.attribute_cutoffs(cache_dir=cache_dir)  # the split size_ranges read
    if settings.graph_mix in ("mixed", "neighbour"):
        from .quality import mixed_test_graphs, neighbour_test_graphs

        make, what = {
            "mixed": (mixed_test_graphs,
                      "graphs of every size and density (whole rooms, sub-rooms, dense)"),
            "neighbour": (neighbour_test_graphs, "graphs relating each object to a near "
                                                 "neighbour (whole rooms, sub-rooms)"),
        }[settings.graph_mix]
        drawn = make(references, len(references), seed, cutoffs)
        graphs = [t.graph for t in drawn]
        references = [t.reference for t in drawn]
        source += f", {what}"
    else:
        graphs = training_graphs(references, seed,
                                 partners_per_object=settings.partners_per_object,
                                 cutoffs=cutoffs, relation_settings=settings.relation_settings)
    built, skipped = build_methods(wanted, checkpoint_dir, device=device)
    if wrap_method is not None:
        built = [wrap_method(m) for m in built]
    return evaluate_methods(built, graphs, references, seed=seed, settings=settings,
                            source=source, skipped=skipped, log=log)


def build_methods(names: Sequence[str], checkpoint_dir: str | Path | None = None, *,
                  device: str = "cpu") -> tuple[list[LayoutMethod], list[tuple[str, str]]]:
    """The named methods, in table order; models whose checkpoint is missing are skipped."""
    from ..generator.baselines import GeneratorLayouts

    ckpt = Path(checkpoint_dir) if checkpoint_dir is not None else DEFAULT_CHECKPOINT_DIR
    built: list[LayoutMethod] = []
    skipped: list[tuple[str, str]] = []
    loaded = {}

    def generator(file):
        if file not in loaded:
            from ..generator.sampling import LayoutGenerator

            loaded[file] = LayoutGenerator.load(ckpt / file, device=device)
        return loaded[file]

    for name in METHOD_NAMES:
        if name not in names:
            continue
        if name == "Ground truth":
            built.append(GroundTruthLayouts())
        elif name == "Random":
            built.append(RandomLayouts())
        elif name == "Perturbed":
            built.append(PerturbedLayouts())
        else:
            file = "sln.pt" if name == "3D-SLN" else "gcn.pt"
            if not (ckpt / file).is_file():
                skipped.append((name, f"no checkpoint {ckpt / file}"))
                continue
            built.append(GeneratorLayouts.for_method(name, generator(file)))
    return built, skipped


def write_results(result: EvaluationResult, out_dir: str | Path) -> tuple[Path, Path]:
    """Write ``results.md`` and ``results.json`` into ``out_dir``, each atomically (a temporary
    file in the same folder, then renamed), so a failed run leaves no partial file."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {str(out)!r} is a file; pass a folder for the results")
    out.mkdir(parents=True, exist_ok=True)
    texts = {"results.md": result.to_markdown(),
             "results.json": json.dumps(_finite(result.to_json()), indent=2) + "\n"}
    for name, text in texts.items():
        write_text(out / name, text)
    return out / "results.md", out / "results.json"


def _finite(obj):
    """JSON has no NaN: write None instead."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj
