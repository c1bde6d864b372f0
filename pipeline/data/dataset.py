"""The procedural bedroom splits: generated once, cached, loaded by index.

Splits (:data:`SPLIT_SIZES`, :data:`SPLIT_SEEDS`): ``train`` 50,000 rooms, ``val`` and ``test``
1,000 rooms each, each with its own fixed seed. Room ``i`` of a split is
:func:`pipeline.data.procedural.generate_room` of :func:`pipeline.data.procedural.room_seed`
``(seed, i)``, so it is the same whatever ``n`` is asked for; a cache holding fewer rooms than
asked is extended, never regenerated.

Cache: ``$SLN_DATA_DIR`` if set, else ``<repo>/data/`` when running from a checkout (the
folder is git-ignored; generated data is never committed), else ``~/.cache/sln-mitsuba``. Each
split lives in ``<cache>/<split>-seed<seed>/``:

* ``layouts.jsonl.gz``: gzip JSON lines. Line 1 is a header ``{"format": "sln-dataset/1",
  "split", "seed", "count", "generator", "settings"}``; every further line is one room in the
  layout JSON form (``sln-layout/1`` without the per-line ``format`` key and without
  ``"attribute": "none"``). ``zcat layouts.jsonl.gz | sed -n 2p > room.json`` gives a layout
  file the CLIs read.
* ``stats.json`` and ``stats.md``: objects per room, class frequencies and size ranges,
  orientation, relation frequencies over training-style graphs and over all ordered pairs, and
  the attribute cut-offs (per-class height/volume quantiles) of that split's layouts. The cut-offs
  the model uses are the training split's (:func:`attribute_cutoffs`).

A cache made by another generator version or other settings is regenerated. Every file is
written to a temporary file in the same folder and renamed into place, so readers never see a
partial file.
"""
from __future__ import annotations

import gzip
import io
import json
import os
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from . import procedural
from ..graph import vocab
from ..errors import InputError
from ..io import write_bytes
from .sizes import class_size_ranges
from ..resources import CHECKOUT
from .layout import Layout

DATASET_FORMAT = "sln-dataset/1"
STATS_FORMAT = "sln-dataset-stats/1"
SPLITS = ("train", "val", "test")
SPLIT_SIZES = {"train": 50_000, "val": 1_000, "test": 1_000}
SPLIT_SEEDS = {"train": 20_200_614, "val": 20_200_615, "test": 20_200_616}
LAYOUTS_FILE = "layouts.jsonl.gz"
STATS_JSON = "stats.json"
STATS_MD = "stats.md"
TRAINING_GRAPH_PARTNERS = 1  # partners per object in the training-style graphs of the stats


# ---------------------------------------------------------------------------------- places
def default_cache_dir() -> Path:
    """``$SLN_DATA_DIR``, else ``<repo>/data`` in a checkout, else ``~/.cache/sln-mitsuba``."""
    env = os.environ.get("SLN_DATA_DIR")
    if env:
        return Path(env).expanduser()
    if CHECKOUT is not None:
        return CHECKOUT / "data"
    return Path.home() / ".cache" / "sln-mitsuba"


def _check_split(split: str) -> str:
    if split not in SPLITS:
        raise InputError(f"split {split!r} is unknown; use one of {', '.join(SPLITS)}")
    return split


def split_dir(split: str, *, seed: int | None = None, cache_dir=None) -> Path:
    """Folder of a split's cache (``<cache>/<split>-seed<seed>``)."""
    _check_split(split)
    seed = SPLIT_SEEDS[split] if seed is None else int(seed)
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    return root / f"{split}-seed{seed}"


# ------------------------------------------------------------------------------ file I/O
def _header(split: str, seed: int, count: int, settings: procedural.GeneratorSettings) -> dict:
    return {"format": DATASET_FORMAT, "split": split, "seed": int(seed), "count": int(count),
            "generator": procedural.GENERATOR_VERSION, "settings": settings.to_json()}


def write_layout_lines(path, header: dict, lines: Sequence[str]) -> None:
    """Write a header and JSON lines as one gzip file, atomically."""
    buf = io.BytesIO()
    # mtime=0: the same rooms give the same bytes
    with gzip.GzipFile(fileobj=buf, mode="wb", compresslevel=6, mtime=0) as gz:
        gz.write((json.dumps(header, separators=(",", ":")) + "\n").encode())
        gz.write(("\n".join(lines) + ("\n" if lines else "")).encode())
    write_bytes(Path(path), buf.getvalue())


def read_layout_lines(path, n: int | None = None) -> tuple[dict, list[str]]:
    """The header and the first ``n`` (all when None) room lines of a layouts file."""
    path = Path(path)
    try:
        with gzip.open(path, "rt", encoding="utf-8") as f:
            first = f.readline()
            try:
                header = json.loads(first)
            except json.JSONDecodeError:
                header = None
            if not isinstance(header, dict) or header.get("format") != DATASET_FORMAT:
                raise InputError(f"{path}: not an sln dataset file (its first line must be a "
                                 f"{DATASET_FORMAT!r} header); regenerate it with `sln data`")
            lines = []
            for line in f:
                if n is not None and len(lines) >= n:
                    break
                line = line.rstrip("\n")
                if line:
                    lines.append(line)
    except FileNotFoundError:
        raise InputError(f"dataset file {str(path)!r} does not exist; generate it with "
                         "`python -m pipeline data`") from None
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read dataset file {str(path)!r} ({exc}); delete it and "
                         "regenerate it") from None
    return header, lines


def parse_layout_lines(lines: Iterable[str], *, source: str = "dataset") -> list[Layout]:
    out = []
    for i, line in enumerate(lines):
        try:
            out.append(Layout.from_json(json.loads(line)))
        except (json.JSONDecodeError, InputError) as exc:
            raise InputError(f"{source}: room {i} is invalid ({exc}); delete the file and "
                             "regenerate it") from None
    return out


def read_layouts(path, n: int | None = None) -> list[Layout]:
    """Layouts of a ``layouts.jsonl.gz`` file (the first ``n``)."""
    _, lines = read_layout_lines(path, n)
    return parse_layout_lines(lines, source=str(path))


# ------------------------------------------------------------------------------ generation
@dataclass(frozen=True)
class SplitFiles:
    """What :func:`write_split` wrote.

    Members:
        directory: the output folder; layouts, stats_json, stats_md: the files in it.
        count: rooms written. generated: rooms generated in this call (the rest were reused).
        generation_s: wall time of generating them; stats_s: of computing the statistics.
        stats: the statistics (as in ``stats.json``).
    """

    directory: Path
    layouts: Path
    stats_json: Path
    stats_md: Path
    count: int
    generated: int
    generation_s: float
    stats_s: float
    stats: dict


def _cached_lines(path: Path, split: str, seed: int, settings, n: int | None = None
                  ) -> tuple[list[str], int]:
    """The first ``n`` (all when None) room lines of an up-to-date cache file and the number
    of rooms the file holds; ``([], 0)`` when it is absent, damaged or made otherwise."""
    if not path.is_file():
        return [], 0
    try:
        header, lines = read_layout_lines(path, n)
    except InputError:
        return [], 0
    want = _header(split, seed, 0, settings)
    if not all(header.get(k) == want[k] for k in ("split", "seed", "generator", "settings")):
        return [], 0
    count = header.get("count")
    if not isinstance(count, int) or len(lines) != (count if n is None else min(count, n)):
        return [], 0  # truncated or inconsistent
    return lines, count


def _ensure_lines(directory: Path, split: str, n: int, seed: int, settings, workers: int
                  ) -> tuple[list[str], int, float, int]:
    """The first ``n`` room lines of ``directory``'s file, which is extended (or regenerated)
    when it holds fewer. Returns the lines, how many rooms were generated now, the seconds that
    took, and how many rooms the file holds."""
    path = directory / LAYOUTS_FILE
    lines, count = _cached_lines(path, split, seed, settings, n)
    if len(lines) >= n:
        return lines, 0, 0.0, count
    have = len(lines)
    _note_slow(f"generating {n - have} procedural rooms of the {split} split", n - have,
               directory)
    t0 = time.perf_counter()
    lines = lines + procedural.generate_json_lines(seed, have, n, settings=settings,
                                                   workers=workers)
    elapsed = time.perf_counter() - t0
    write_layout_lines(path, _header(split, seed, len(lines), settings), lines)
    return lines, n - have, elapsed, len(lines)


# Measured on two busy cores (docs/data.md): about 2 ms of wall time per room to generate and
# as much again for the statistics. Longer jobs than NOTE_ROOMS rooms say so on stderr first.
NOTE_ROOMS = 2000
SECONDS_PER_ROOM = 0.002


def _note_slow(what: str, rooms: int, directory: Path) -> None:
    if rooms >= NOTE_ROOMS:
        minutes = max(1, round(rooms * SECONDS_PER_ROOM / 60))
        print(f"note: {what} (once, about {minutes} min on two cores; cached in {directory})",
              file=sys.stderr, flush=True)


def write_split(out_dir, split: str, n: int | None = None, *, seed: int | None = None,
                settings: procedural.GeneratorSettings | None = None, workers: int = 2,
                stats: bool = True) -> SplitFiles:
    """Generate (or reuse) ``n`` rooms of ``split`` into ``out_dir`` and write its statistics.

    Args:
        out_dir: folder for ``layouts.jsonl.gz``, ``stats.json``, ``stats.md``.
        split: "train", "val" or "test" (picks the default seed and size).
        n: number of rooms (default: the split's size).
        seed: split seed (default: the split's fixed seed).
        settings: generator settings (default: :data:`pipeline.data.procedural.DEFAULT_SETTINGS`).
        workers: generator processes.
        stats: also compute and write the statistics files.
    """
    _check_split(split)
    n = SPLIT_SIZES[split] if n is None else n
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise InputError(f"number of rooms n = {n!r} is invalid; use an integer >= 1")
    if not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers = {workers!r} is invalid; use an integer >= 1")
    seed = SPLIT_SEEDS[split] if seed is None else int(seed)
    settings = settings if settings is not None else procedural.DEFAULT_SETTINGS
    directory = Path(out_dir)
    lines, generated, gen_s, held = _ensure_lines(directory, split, int(n), seed, settings,
                                                  workers)
    if held > n:
        # The folder held more rooms than asked: it gets exactly the n asked for.
        write_layout_lines(directory / LAYOUTS_FILE, _header(split, seed, n, settings), lines)
    t0 = time.perf_counter()
    st: dict = {}
    if stats:
        _note_slow(f"computing the statistics of {n} rooms of the {split} split", int(n),
                   directory)
        st = compute_stats_from_lines(lines, split=split, seed=seed, settings=settings,
                                      workers=workers)
        st["timing"] = {"generated_rooms": generated, "generation_s": round(gen_s, 3),
                        "workers": workers}
        stats_s = time.perf_counter() - t0
        st["timing"]["stats_s"] = round(stats_s, 3)
        write_bytes(directory / STATS_JSON, (json.dumps(st, indent=1) + "\n").encode())
        write_bytes(directory / STATS_MD, stats_markdown(st).encode())
    stats_s = time.perf_counter() - t0
    return SplitFiles(directory, directory / LAYOUTS_FILE, directory / STATS_JSON,
                      directory / STATS_MD, n, generated, gen_s, stats_s, st)


# ------------------------------------------------------------------------------ loading
def load_split(split: str, n: int | None = None, *, cache_dir=None) -> list[Layout]:
    """The first ``n`` rooms (default: all) of a split, generated and cached on first use.

    Room ``i`` is the same whatever ``n``. A cache with fewer rooms is extended. Generating
    many rooms uses two spawned worker processes, so a script that calls this at import time
    must do so under ``if __name__ == "__main__":`` (as every multiprocessing user must).
    """
    _check_split(split)
    n = SPLIT_SIZES[split] if n is None else n
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise InputError(f"load_split: n = {n!r} is invalid; use an integer >= 1 or None")
    directory = split_dir(split, cache_dir=cache_dir)
    lines, _, _, _ = _ensure_lines(directory, split, int(n), SPLIT_SEEDS[split],
                                   procedural.DEFAULT_SETTINGS, workers=2)
    return parse_layout_lines(lines, source=str(directory / LAYOUTS_FILE))


# Extra training rooms with the generator's variety arrangements: their own seed and folder,
# so they never mix with the benchmark splits.
VARIETY_SEED = 20200617
VARIETY_SETTINGS = procedural.GeneratorSettings(variety=1.0)


def load_variety_rooms(n: int, *, cache_dir=None) -> list[Layout]:
    """``n`` training rooms drawn with :data:`VARIETY_SETTINGS` (generated and cached in
    ``<cache>/train-variety-seed<VARIETY_SEED>`` on first use; room ``i`` fixed whatever ``n``)."""
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise InputError(f"load_variety_rooms: n = {n!r} is invalid; use an integer >= 1")
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    directory = root / f"train-variety-seed{VARIETY_SEED}"
    lines, _, _, _ = _ensure_lines(directory, "train", int(n), VARIETY_SEED, VARIETY_SETTINGS,
                                   workers=2)
    return parse_layout_lines(lines, source=str(directory / LAYOUTS_FILE))


def load_stats(split: str = "train", cache_dir=None) -> dict:
    """Statistics of a whole split (computed, with the split, on first use).

    Includes ``"attribute_cutoffs"`` (the JSON of :class:`pipeline.data.relations.AttributeCutoffs`)
    and ``"size_ranges"`` (:func:`class_size_ranges`).
    """
    _check_split(split)
    directory = split_dir(split, cache_dir=cache_dir)
    path = directory / STATS_JSON
    n = SPLIT_SIZES[split]
    settings = procedural.DEFAULT_SETTINGS
    if path.is_file():
        try:
            st = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            st = None
        if (isinstance(st, dict) and st.get("format") == STATS_FORMAT
                and st.get("count") == n and st.get("seed") == SPLIT_SEEDS[split]
                and st.get("generator") == procedural.GENERATOR_VERSION
                and st.get("settings") == settings.to_json()):
            return st
    return write_split(directory, split, n, settings=settings).stats


def attribute_cutoffs(cache_dir=None):
    """The training split's attribute cut-offs (:class:`pipeline.data.relations.AttributeCutoffs`)."""
    from .relations import AttributeCutoffs

    return AttributeCutoffs.from_json(load_stats("train", cache_dir)["attribute_cutoffs"])


# ------------------------------------------------------------------------------ statistics
def _summary(values: np.ndarray, digits: int = 3) -> dict:
    v = np.asarray(values, dtype=np.float64)
    q = np.quantile(v, [0.05, 0.5, 0.95])
    return {"min": round(float(v.min()), digits), "p5": round(float(q[0]), digits),
            "median": round(float(q[1]), digits), "p95": round(float(q[2]), digits),
            "max": round(float(v.max()), digits), "mean": round(float(v.mean()), digits)}


class _Objects:
    """All objects of many rooms as one duck-typed "layout" (``boxes`` (M, 6), ``classes``):
    what :func:`pipeline.data.relations.compute_attribute_cutoffs` reads, without building a
    650,000-object Layout."""

    def __init__(self, boxes: np.ndarray, classes: list[str]):
        self.boxes, self.classes = boxes, classes


def _partial_stats(layouts: Sequence[Layout], seed: int, offset: int) -> dict:
    """Aggregates of rooms ``offset ..`` that :func:`_merge_stats` combines."""
    from .relations import relation_matrix, sample_training_graph

    P = vocab.PREDICATES
    classes: list[str] = []
    boxes, rooms_with, train_rel = [], Counter(), Counter()
    all_rel = np.zeros(len(P), dtype=np.int64)
    n_pairs = 0
    for i, layout in enumerate(layouts):
        b = layout.boxes  # (O, 6)
        classes.extend(layout.classes)
        boxes.append(np.concatenate([b, layout.angle_bins[:, None]], 1))  # (O, 7)
        rooms_with.update(set(layout.classes))
        m = relation_matrix(b, layout.angle_bins)  # (O, O), -1 on the diagonal
        # every ordered pair (i, j), i != j: index order carries no meaning here, so both
        # directions count (left of ~ right of, inside ~ surrounding; the reverse of "on" is
        # "surrounding")
        all_rel += np.bincount(m[m >= 0], minlength=len(P))
        n_pairs += len(b) * (len(b) - 1)
        g = sample_training_graph(layout, np.random.default_rng([seed, offset + i, 1]),
                                  partners_per_object=TRAINING_GRAPH_PARTNERS)
        train_rel.update(p for _, p, _ in g.relations)
    return {"counts": [l.num_objects for l in layouts],
            "rooms": [l.room_size for l in layouts], "classes": classes,
            "boxes": np.concatenate(boxes), "rooms_with": rooms_with, "train_rel": train_rel,
            "all_rel": all_rel, "n_pairs": n_pairs}


def _partial_from_lines(args) -> dict:
    """Worker: parse JSON lines and aggregate them (module level, picklable)."""
    lines, seed, offset = args
    return _partial_stats(parse_layout_lines(lines), seed, offset)


def compute_stats(layouts: Sequence[Layout], *, split: str = "custom", seed: int | None = None,
                  settings: procedural.GeneratorSettings | None = None) -> dict:
    """Statistics of a list of layouts (see the module docstring for what they hold).

    Relation frequencies use :func:`pipeline.data.relations.sample_training_graph` with
    ``TRAINING_GRAPH_PARTNERS`` partners per object and the rng ``default_rng([seed, i, 1])``
    for room ``i`` (deterministic), and :func:`pipeline.data.relations.relation_matrix` for all pairs.
    """
    if not layouts:
        raise InputError("dataset statistics: no layouts given")
    seed_v = 0 if seed is None else int(seed)
    return _merge_stats([_partial_stats(layouts, seed_v, 0)], split, seed, settings)


def compute_stats_from_lines(lines: Sequence[str], *, split: str, seed: int | None,
                             settings: procedural.GeneratorSettings | None = None,
                             workers: int = 2, chunk: int = 5000) -> dict:
    """:func:`compute_stats` of room JSON lines, parsed and aggregated by ``workers``
    processes (same result for any ``workers``)."""
    if not lines:
        raise InputError("dataset statistics: no layouts given")
    seed_v = 0 if seed is None else int(seed)
    jobs = [(lines[a:a + chunk], seed_v, a) for a in range(0, len(lines), chunk)]
    if workers <= 1 or len(jobs) < 2:
        parts = [_partial_from_lines(j) for j in jobs]
    else:
        import multiprocessing as mp

        from ..errors import worker_ignores_interrupts

        with mp.get_context("spawn").Pool(min(workers, len(jobs)),
                                          initializer=worker_ignores_interrupts) as pool:
            parts = pool.map(_partial_from_lines, jobs)
    return _merge_stats(parts, split, seed, settings)


def _merge_stats(parts: list[dict], split, seed, settings) -> dict:
    from .relations import compute_attribute_cutoffs

    P = vocab.PREDICATES
    counts = np.array([c for p in parts for c in p["counts"]])
    rooms = np.array([r for p in parts for r in p["rooms"]])  # (N, 3)
    classes = [c for p in parts for c in p["classes"]]
    table = np.concatenate([p["boxes"] for p in parts])  # (M, 7): box, angle bin
    rooms_with: Counter = sum((p["rooms_with"] for p in parts), Counter())
    train_rel: Counter = sum((p["train_rel"] for p in parts), Counter())
    all_rel = {P[k]: int(c) for k, c in enumerate(sum(p["all_rel"] for p in parts))}
    n_pairs = sum(p["n_pairs"] for p in parts)
    boxes = table[:, :6]
    size = boxes[:, 3:] - boxes[:, :3]  # (M, 3)
    angle = table[:, 6].astype(np.int64)  # (M,)
    raised = int(np.sum(boxes[:, 2] > 1e-9))
    names = np.array(classes)
    n_rooms, n_obj = len(counts), len(classes)

    per_class = {}
    for cls in vocab.OBJECT_CLASSES[1:]:
        sel = names == cls
        k = int(sel.sum())
        if not k:
            per_class[cls] = {"count": 0, "rooms_with": 0.0, "per_room": 0.0, "share": 0.0}
            continue
        s = size[sel]
        per_class[cls] = {
            "count": k,
            "rooms_with": round(rooms_with[cls] / n_rooms, 4),
            "per_room": round(k / n_rooms, 4),
            "share": round(k / n_obj, 4),
            "width_m": _summary(s[:, 0]), "depth_m": _summary(s[:, 1]),
            "height_m": _summary(s[:, 2]),
        }
    train_edges = sum(train_rel.values())
    cutoffs = compute_attribute_cutoffs([_Objects(boxes, classes)])
    hist = np.bincount(counts, minlength=counts.max() + 1)
    st = {
        "format": STATS_FORMAT,
        "split": split,
        "seed": seed,
        "count": n_rooms,
        "generator": procedural.GENERATOR_VERSION,
        "settings": (settings or procedural.DEFAULT_SETTINGS).to_json(),
        "objects_per_room": {
            "mean": round(float(counts.mean()), 3), "std": round(float(counts.std()), 3),
            "min": int(counts.min()), "max": int(counts.max()),
            "histogram": {str(k): int(c) for k, c in enumerate(hist) if c},
        },
        "room_size_m": {"x": _summary(rooms[:, 0], 2), "y": _summary(rooms[:, 1], 2),
                        "z": _summary(rooms[:, 2], 2),
                        "floor_area_m2": _summary(rooms[:, 0] * rooms[:, 1], 2)},
        "objects": n_obj,
        "classes": per_class,
        "orientation": {
            "wall_aligned_fraction": round(float(np.mean(angle % 6 == 0)), 4),
            "bin_histogram": {str(k): int(c) for k, c in
                              enumerate(np.bincount(angle, minlength=vocab.NUM_ANGLE_BINS)) if c},
        },
        "raised_objects_fraction": round(raised / n_obj, 4),
        "relations": {
            "training_graphs": {
                "partners_per_object": TRAINING_GRAPH_PARTNERS,
                "edges_per_room": round(train_edges / n_rooms, 3),
                "room_edges_per_room": round(n_obj / n_rooms, 3),
                "counts": {p: int(train_rel[p]) for p in P[1:]},
                "fractions": {p: round(train_rel[p] / max(1, train_edges), 4) for p in P[1:]},
            },
            "all_pairs": {
                "ordered": True,
                "pairs": n_pairs,
                "counts": {p: int(all_rel[p]) for p in P[1:]},
                "fractions": {p: round(all_rel[p] / max(1, n_pairs), 4) for p in P[1:]},
            },
        },
        "attribute_cutoffs": cutoffs.to_json(),
        "size_ranges": class_size_ranges([_Objects(boxes, classes)]),
    }
    return st


def stats_markdown(st: dict) -> str:
    """The statistics as a Markdown report (what ``stats.md`` holds)."""
    opr = st["objects_per_room"]
    out = [f"# Dataset statistics: {st['split']} split",
           "",
           f"{st['count']} rooms, seed {st['seed']}, generator `{st['generator']}`, "
           f"{st['objects']} objects.",
           ""]
    timing = st.get("timing")
    if timing and timing.get("generated_rooms"):
        out += [f"Generated {timing['generated_rooms']} rooms in {timing['generation_s']:.1f} s "
                f"with {timing['workers']} worker(s); statistics in "
                f"{timing.get('stats_s', 0):.1f} s.",
                ""]
    rs = st["room_size_m"]
    out += ["## Rooms", "",
            f"- objects per room: mean {opr['mean']:.2f} (std {opr['std']:.2f}), "
            f"min {opr['min']}, max {opr['max']}",
            "- histogram: " + ", ".join(f"{k}: {v}" for k, v in opr["histogram"].items()),
            f"- size x {rs['x']['min']}..{rs['x']['max']} m, "
            f"y {rs['y']['min']}..{rs['y']['max']} m, "
            f"height {rs['z']['min']}..{rs['z']['max']} m, floor area mean "
            f"{rs['floor_area_m2']['mean']} m2",
            f"- wall-aligned angle bins: {100 * st['orientation']['wall_aligned_fraction']:.1f}% "
            f"of objects; raised (supported or hanging): "
            f"{100 * st['raised_objects_fraction']:.1f}%",
            "", "## Classes", "",
            "| class | per room | rooms with | share | width m (p5-p95) | depth m (p5-p95) | "
            "height m (p5-p95) |",
            "|---|---:|---:|---:|---|---|---|"]
    cls_items = sorted(st["classes"].items(), key=lambda kv: -kv[1]["count"])
    for cls, c in cls_items:
        if not c["count"]:
            out.append(f"| {cls} | 0 | 0% | 0% | | | |")
            continue
        rng = lambda s: f"{s['p5']:.2f}-{s['p95']:.2f}"  # noqa: E731
        out.append(f"| {cls} | {c['per_room']:.3f} | {100 * c['rooms_with']:.1f}% | "
                   f"{100 * c['share']:.1f}% | {rng(c['width_m'])} | {rng(c['depth_m'])} | "
                   f"{rng(c['height_m'])} |")
    tr, ap = st["relations"]["training_graphs"], st["relations"]["all_pairs"]
    out += ["", "## Relations", "",
            f"Training-style graphs ({tr['partners_per_object']} partner per object, every "
            f"\"on\" edge): {tr['edges_per_room']:.2f} edges per room plus "
            f"{tr['room_edges_per_room']:.2f} room edges. All pairs: {ap['pairs']} ordered pairs "
            "(i, j), i != j (so the reverse of every \"on\" is a \"surrounding\").",
            "", "| predicate | training graphs | all pairs |", "|---|---:|---:|"]
    for p in vocab.PREDICATES[1:]:
        out.append(f"| {p} | {100 * tr['fractions'][p]:.2f}% | {100 * ap['fractions'][p]:.2f}% |")
    cut = st["attribute_cutoffs"]
    out += ["", "## Attribute cut-offs", "",
            f"Quantiles {cut['low_quantile']} / {cut['high_quantile']} of height (short/tall) "
            "and box volume (small/large), per class.", "",
            "| class | n | height low | height high | volume low m3 | volume high m3 |",
            "|---|---:|---:|---:|---:|---:|"]
    for cls, c in cut["classes"].items():
        out.append(f"| {cls} | {c['count']} | {c['height'][0]:.3f} | {c['height'][1]:.3f} | "
                   f"{c['volume'][0]:.4f} | {c['volume'][1]:.4f} |")
    return "\n".join(out) + "\n"


def stats_table(st: dict) -> str:
    """A short plain-text summary for the terminal."""
    opr = st["objects_per_room"]
    lines = [f"{st['split']}: {st['count']} rooms, objects/room mean {opr['mean']:.2f} "
             f"(min {opr['min']}, max {opr['max']}), {st['objects']} objects",
             f"{'class':18s} {'per room':>8s} {'rooms':>7s}  {'width':>11s} {'depth':>11s} "
             f"{'height':>11s}"]
    for cls, c in sorted(st["classes"].items(), key=lambda kv: -kv[1]["count"]):
        if not c["count"]:
            lines.append(f"{cls:18s} {0:8.3f} {0:6.1f}%")
            continue
        f = lambda s: f"{s['p5']:.2f}-{s['p95']:.2f}"  # noqa: E731
        lines.append(f"{cls:18s} {c['per_room']:8.3f} {100 * c['rooms_with']:6.1f}%  "
                     f"{f(c['width_m']):>11s} {f(c['depth_m']):>11s} {f(c['height_m']):>11s}")
    tr = st["relations"]["training_graphs"]["fractions"]
    lines.append("training-graph predicates: " + ", ".join(
        f"{p} {100 * v:.1f}%" for p, v in sorted(tr.items(), key=lambda kv: -kv[1]) if v))
    return "\n".join(lines)


__all__ = ["DATASET_FORMAT", "SPLITS", "SPLIT_SEEDS", "SPLIT_SIZES", "SplitFiles",
           "attribute_cutoffs", "compute_stats", "default_cache_dir", "load_split", "load_stats",
           "load_variety_rooms", "VARIETY_SEED", "VARIETY_SETTINGS",
           "read_layouts", "split_dir", "stats_markdown", "stats_table", "write_split"]


_TRAINING_RANGES: dict = {}


def training_size_ranges(cache_dir=None) -> dict[str, dict]:
    """:func:`class_size_ranges` of the whole training split: from its statistics (written with
    the split), or computed from its rooms for a cache made before they held them."""
    key = str(cache_dir)
    if key not in _TRAINING_RANGES:
        ranges = load_stats("train", cache_dir).get("size_ranges")
        if not isinstance(ranges, dict):
            ranges = class_size_ranges(load_split("train", cache_dir=cache_dir))
        _TRAINING_RANGES[key] = ranges
    return _TRAINING_RANGES[key]
