"""Raw and delivered quality on hand-written scene graphs (inputs no model was tuned on).

    python -m bench.handwritten scenes/checkpoints/sln.pt [more.pt ...] \
        [--graphs scenes/graphs/handwritten/held_out] [--samples 10] [--seeds 0 1]

The validation and test splits hold graphs drawn the way training graphs are; a user writes
other ones (a reading corner of four objects, a 20-object suite, three wardrobes in a row). The
graphs under ``scenes/graphs/handwritten/`` were written by hand: ``dev/`` may be looked at
while changing the model or the post-processing, ``held_out/`` only to judge a change.

Per checkpoint, raw decoder output and delivered layouts, pooled over every graph x seed x
sample (rooms drawn from the training room sizes, or ``--room-size``):

* ``acc.``: share of the graph's relations that hold (no room edges);
* ``Col_obj``: share of objects interpenetrating another one (pairs the graph stacks, and
  rugs, may overlap), and ``collision-free``: share of layouts with no such pair;
* ``sizes``: share of objects whose width, depth and height are inside their class's training
  range (0.5-99.5 percentile, widened 10 %);
* ``floating``: share of objects resting on nothing;
* ``at wall``: share of the wall furniture (beds, night stands, wardrobes, desks, ...: every
  training room stands them with the back to a wall) whose back is within 5 cm of the wall
  behind it (:func:`pipeline.eval.metrics.backs_to_wall`).

``--per-graph`` adds one line per graph; ``--per-predicate`` a table of how often each predicate
holds and, where it fails, what the rules read instead (``in front of`` read as ``behind
touching``: the pair ended touching). Prints the load average: the numbers are not timings.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np


def default_graphs() -> Path:
    """The shipped held-out hand-written graphs."""
    from pipeline.resources import shipped

    return shipped("graphs", "handwritten", "held_out")


def layout_scores(layout, graph, ranges: dict) -> dict:
    """Counts of one layout: relations held / total, colliding / total objects, plausible
    sizes, floating objects, and whether any pair collides."""
    from pipeline.eval import metrics

    classes = [o.cls for o in graph.objects]
    held = metrics.relations_satisfied(layout.boxes, layout.angle_bins, graph)
    hit = metrics.collisions(layout.boxes, layout.angle_bins,
                             exempt=metrics.graph_overlap_exempt(graph))
    judged, against = metrics.backs_to_wall(classes, layout.boxes, layout.angle_bins,
                                            layout.room_size)
    colliding = np.zeros(len(classes), bool)
    for i, j in hit.pairs:
        colliding[i] = colliding[j] = True
    return {"held": int(held.sum()), "relations": int(held.size),
            "colliding": int(colliding.sum()), "objects": len(classes),
            "plausible": int(metrics.sizes_plausible(classes, layout.boxes, ranges).sum()),
            "floating": int(metrics.unsupported_objects(
                layout.boxes, layout.angle_bins, classes, ceiling=layout.room_size[2]).sum()),
            "wall_objects": int(judged.sum()), "at_wall": int(against.sum()),
            "collides": bool(len(hit.pairs))}


def relation_readings(layout, graph) -> list[tuple[str, str]]:
    """``(asked, read)`` per relation of ``graph``: the predicate the graph asks for and the one
    the relation rules read off ``layout`` for that ordered pair (equal exactly when it holds,
    as :func:`pipeline.eval.metrics.relations_satisfied` judges)."""
    from pipeline.data import relations
    from pipeline.graph import vocab

    if not graph.relations:
        return []
    m = relations.relation_matrix(layout.boxes, layout.angle_bins)  # (O, O)
    return [(p, vocab.PREDICATES[m[s, o]]) for s, p, o in graph.relations]


def summarize_predicates(readings: list[tuple[str, str]]) -> dict:
    """``{asked: {"relations", "held", "read_as": {read: count}}}`` pooled over ``readings``;
    ``read_as`` counts the failures only, most frequent first."""
    out: dict[str, dict] = {}
    for asked, read in readings:
        row = out.setdefault(asked, {"relations": 0, "held": 0, "read_as": {}})
        row["relations"] += 1
        if read == asked:
            row["held"] += 1
        else:
            row["read_as"][read] = row["read_as"].get(read, 0) + 1
    for row in out.values():
        row["read_as"] = dict(sorted(row["read_as"].items(), key=lambda kv: (-kv[1], kv[0])))
    return dict(sorted(out.items()))


def summarize(scores: list[dict]) -> dict:
    """Pooled shares of :func:`layout_scores` rows."""
    total = {k: sum(s[k] for s in scores) for k in scores[0] if k != "collides"}
    return {"accuracy": total["held"] / max(1, total["relations"]),
            "col_obj": total["colliding"] / total["objects"],
            "collision_free": float(np.mean([not s["collides"] for s in scores])),
            "sizes": total["plausible"] / total["objects"],
            "floating": total["floating"] / total["objects"],
            "at_wall": total["at_wall"] / max(1, total["wall_objects"]),
            "layouts": len(scores)}


def evaluate(checkpoint: str, graph_paths: list[Path], *, samples: int, seeds: list[int],
             room_size=None) -> dict:
    """{"raw": summary, "delivered": summary, "per_graph": {name: {"raw", "delivered"}},
    "by_predicate": {"raw": ..., "delivered": ...} (:func:`summarize_predicates`)}."""
    from pipeline.generator.sampling import LayoutGenerator
    from pipeline.graph.scene_graph import load_scene_graph

    gen = LayoutGenerator.load(checkpoint)
    ranges = gen.meta["size_ranges"]
    pooled = {"raw": [], "delivered": []}
    readings = {"raw": [], "delivered": []}
    per_graph = {}
    for path in graph_paths:
        graph = load_scene_graph(path)
        rows = {"raw": [], "delivered": []}
        for seed in seeds:
            for kind in rows:
                for lay in gen.sample(graph, samples, seed=seed, raw=kind == "raw",
                                      room_size=room_size):
                    rows[kind].append(layout_scores(lay, graph, ranges))
                    readings[kind] += relation_readings(lay, graph)
        for kind in rows:
            pooled[kind] += rows[kind]
        per_graph[path.stem] = {k: summarize(v) for k, v in rows.items()}
    return {"raw": summarize(pooled["raw"]), "delivered": summarize(pooled["delivered"]),
            "per_graph": per_graph,
            "by_predicate": {k: summarize_predicates(v) for k, v in readings.items()}}


def format_predicates(name: str, by_predicate: dict) -> str:
    """Markdown table of :func:`summarize_predicates` for raw and delivered layouts."""
    def cell(row):
        if row is None:
            return "- | -"
        wrong = ", ".join(f"{read} {n}" for read, n in list(row["read_as"].items())[:3])
        return f"{100 * row['held'] / row['relations']:.1f} | {wrong or '-'}"

    lines = [f"{name}, by predicate (failures: what the rules read instead, and how often)",
             "| predicate | relations | raw held % | raw read as | delivered held % | "
             "delivered read as |", "|---|---:|---:|---|---:|---|"]
    raw, delivered = by_predicate["raw"], by_predicate["delivered"]
    for pred in sorted(set(raw) | set(delivered)):
        total = (raw.get(pred) or delivered.get(pred))["relations"]
        lines.append(f"| {pred} | {total} | {cell(raw.get(pred))} | {cell(delivered.get(pred))} |")
    return "\n".join(lines)


def _row(name: str, kind: str, s: dict) -> str:
    return (f"| {name} | {kind} | {100 * s['accuracy']:.1f} | {100 * s['col_obj']:.1f} | "
            f"{100 * s['collision_free']:.1f} | {100 * s['sizes']:.1f} | "
            f"{100 * s['floating']:.1f} | {100 * s['at_wall']:.1f} | {s['layouts']} |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("checkpoints", nargs="+")
    p.add_argument("--graphs", default=None,
                   help="a folder of scene-graph JSON files (default: the held-out hand-written ones)")
    p.add_argument("--samples", type=int, default=10, help="layouts per graph and seed")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    p.add_argument("--room-size", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"))
    p.add_argument("--per-graph", action="store_true")
    p.add_argument("--per-predicate", action="store_true",
                   help="also print, per predicate, how often it holds and what fails read as")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    args.graphs = args.graphs or str(default_graphs())
    paths = sorted(Path(args.graphs).glob("*.json"))
    if not paths:
        raise SystemExit(f"bench.handwritten: no *.json scene graphs in {args.graphs}; pass "
                         "--graphs FOLDER")
    from pipeline.errors import InputError

    try:
        results = {c: evaluate(c, paths, samples=args.samples, seeds=args.seeds,
                               room_size=args.room_size) for c in args.checkpoints}
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{len(paths)} graphs in {args.graphs}, seeds {args.seeds}, {args.samples} samples "
          f"each; load {os.getloadavg()[0]:.2f}")
    print("| checkpoint | output | acc. | Col_obj | collision-free | sizes | floating | at wall "
          "| layouts |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for c, r in results.items():
        name = os.path.basename(c)
        print(_row(name, "raw", r["raw"]))
        print(_row(name, "delivered", r["delivered"]))
        if args.per_graph:
            for g, pg in r["per_graph"].items():
                print(_row(f"{name} {g}", "raw", pg["raw"]))
                print(_row(f"{name} {g}", "delivered", pg["delivered"]))
    if args.per_predicate:
        for c, r in results.items():
            print()
            print(format_predicates(os.path.basename(c), r["by_predicate"]))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
