"""Markdown of an evaluation: the Table 1 analog, the paper's numbers, delivered layouts,
physical plausibility (raw and delivered) and per-predicate accuracy."""
from __future__ import annotations

import math

from ..graph import vocab

SIZE_BUCKETS = ((2, 4), (5, 8), (9, 14), (15, 20))  # graph sizes (objects) accuracy is given by

# Table 1 of the paper (CVPR 2020, on SUNCG): accuracy %, L1, STD size, STD position,
# STD rotation (bins). Quoted for comparison only; nothing is computed from them.
PAPER_TABLE1 = {
    "Random": (57.1, 0.317, 0.000, 0.244, 6.48),
    "Perturbed": (82.6, 0.080, 0.000, 0.100, 3.00),
    "GCN": (86.3, 0.111, 0.000, 0.000, 0.00),
    "GCN+noise": (86.9, 0.109, 0.001, 0.002, 0.18),
    "3D-SLN": (94.3, 0.148, 0.026, 0.078, 4.77),
}


COLUMNS = (  # (field, header, format)
    ("accuracy", "SG acc. (%)", lambda v: f"{100 * v:.1f}"),
    ("accuracy_with_room", "SG acc. incl. room (%)", lambda v: f"{100 * v:.1f}"),
    ("accuracy_room_assumed", "SG acc., room assumed (%)", lambda v: f"{100 * v:.1f}"),
    ("l1", "L1 box", lambda v: f"{v:.3f}"),
    ("std_size", "STD size", lambda v: f"{v:.3f}"),
    ("std_position", "STD position", lambda v: f"{v:.3f}"),
    ("std_rotation_bins", "STD rot. (bins)", lambda v: f"{v:.2f}"),
    ("std_rotation_circular", "STD rot. (circular, bins)", lambda v: f"{v:.2f}"),
    ("collision_rate", "Collision (%)", lambda v: f"{100 * v:.2f}"),
    ("out_of_room_rate", "Out of room (%)", lambda v: f"{100 * v:.2f}"),
)



def evaluation_markdown(result) -> str:
    """``result``: an :class:`pipeline.apps.evaluate.EvaluationResult`."""
    s = result.settings
    div = result.rows[0].num_diversity_graphs if result.rows else 0
    lines = [
        "# Scene layout generation (Table 1 analog)",
        "",
        f"{result.source}; seed {result.seed}; {result.num_graphs} graphs "
        f"({result.graph_summary.get('mean_objects', float('nan')):.1f} objects and "
        f"{result.graph_summary.get('mean_relations', float('nan')):.1f} relations per graph "
        "on average). Accuracy and L1: first proposal per graph. STD: "
        f"{s.samples} proposals per graph over {div} graphs. Collision and out-of-room: all "
        "proposals. Accuracy, L1, STD and out-of-room: raw proposals (before the clip into the "
        "room); collisions: delivered layouts. *SG acc.* leaves the room edges out; *incl. "
        "room* counts a room edge as satisfied when the object is inside the room; *room "
        "assumed* counts every room edge as satisfied, as the authors' script does (the "
        "number comparable with the paper). Positions and sizes are room-normalized, "
        "rotations in 15-degree bins.",
        "",
        "| Method | " + " | ".join(h for _, h, _ in COLUMNS) + " |",
        "|---|" + "---:|" * len(COLUMNS),
    ]
    for r in result.rows:
        lines.append(f"| {r.name} | " + " | ".join(
            fmt(getattr(r, key)) for key, _, fmt in COLUMNS) + " |")
    for name, why in result.skipped:
        lines.append(f"| {name} | skipped: {why} |" + " |" * (len(COLUMNS) - 1))
    lines += [
        "",
        "Paper, Table 1 (SUNCG; its accuracy counts every room edge as satisfied, like the "
        "*room assumed* column):",
        "",
        "| Method | SG acc. (%) | L1 box | STD size | STD position | STD rot. (bins) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, (acc, l1, ss, sp, sr) in PAPER_TABLE1.items():
        lines.append(f"| {name} | {acc:.1f} | {l1:.3f} | {ss:.3f} | {sp:.3f} | {sr:.2f} |")
    if result.rows and result.rows[0].delivered:
        lines += [
            "",
            "Delivered layouts (what a user gets: baselines clipped into the room; generators "
            "after their own post-processing: shrink to fit, repair near-miss relations, "
            "settle objects onto what the graph puts them on, clip):",
            "",
            "| Method | SG acc. (%) | SG acc. incl. room (%) | 'on' acc. (%) | L1 box | "
            "STD position |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for r in result.rows:
            d = r.delivered
            ok, n = (d["per_predicate"].get("on", {}).get(k, 0) for k in ("satisfied", "total"))
            on = f"{100 * ok / n:.1f}" if n else "-"
            lines.append(f"| {r.name} | {100 * d['accuracy']:.1f} | "
                         f"{100 * d['accuracy_with_room']:.1f} | {on} | {d['l1']:.3f} | "
                         f"{d['std_position']:.3f} |")
    if result.rows and result.rows[0].plausibility:
        lines += [
            "",
            "## Physical plausibility, raw and delivered",
            "",
            "Over all proposals. *Col_obj*: share of objects in a pair whose boxes "
            "interpenetrate (PhyScene's measure; pairs stacked or nested by the ground truth "
            "or the graph, and rugs, exempt); *Col_scene*: share of layouts with any such pair; "
            "*floating*: share of objects that rest on nothing (bottom over 5 cm above the "
            "floor and over no other object's top; a ceiling or pendant lamp only when its top "
            "is also over 5 cm under the ceiling); *at wall*: share of wall furniture (beds, "
            "night stands, wardrobes, desks, ...) whose back is within 5 cm of the wall behind "
            "it (every training room: 100 %); "
            "*size plausible*: share of objects whose width, depth and height all lie in "
            "their class's training range (0.5-99.5 %, widened 10 %); *size dist.*: per-class "
            "Wasserstein distance of log sizes to the reference rooms; accuracy by graph "
            "size: first proposal, graphs of 2-4 / 5-8 / 9-14 / 15-20 objects; *active dims*: "
            "latent dimensions with KL > 0.01 nats.",
            "",
            "| Method | Col_obj raw / delivered (%) | Col_scene raw / delivered (%) | "
            "floating raw / delivered (%) | at wall raw / delivered (%) | "
            "size plausible raw / delivered (%) | size dist. raw / delivered | "
            "acc. by size, raw (%) | acc. by size, delivered (%) | active dims |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        pct = lambda v: "-" if v is None or not math.isfinite(v) else f"{100 * v:.1f}"  # noqa: E731
        num = lambda v: "-" if v is None or not math.isfinite(v) else f"{v:.3f}"  # noqa: E731

        def by_size(d):
            return " / ".join(pct(d.get(f"{lo}-{hi}")) for lo, hi in SIZE_BUCKETS)

        for r in result.rows:
            raw, dl = r.plausibility["raw"], r.plausibility["delivered"]
            dims = r.plausibility.get("active_dims")
            lines.append(
                f"| {r.name} | {pct(raw['col_obj'])} / {pct(dl['col_obj'])} | "
                f"{pct(raw['col_scene'])} / {pct(dl['col_scene'])} | "
                f"{pct(raw.get('floating'))} / {pct(dl.get('floating'))} | "
                f"{pct(raw.get('at_wall'))} / {pct(dl.get('at_wall'))} | "
                f"{pct(raw['size_plausible'])} / {pct(dl['size_plausible'])} | "
                f"{num(raw['size_distance'])} / {num(dl['size_distance'])} | "
                f"{by_size(raw['accuracy_by_size'])} | {by_size(dl['accuracy_by_size'])} | "
                f"{'-' if dims is None else dims} |")
    preds = [p for p in vocab.PREDICATES
             if any(p in r.per_predicate for r in result.rows)]
    if result.rows and preds:
        lines += ["", "## Accuracy per predicate (%; first raw proposal per graph)", "",
                  "| Predicate | Count | " + " | ".join(r.name for r in result.rows) + " |",
                  "|---|---:|" + "---:|" * len(result.rows)]
        for p in preds:
            total = max(r.per_predicate.get(p, (0, 0))[1] for r in result.rows)
            cells = []
            for r in result.rows:
                ok, n = r.per_predicate.get(p, (0, 0))
                cells.append(f"{100 * ok / n:.1f}" if n else "-")
            lines.append(f"| {p} | {total} | " + " | ".join(cells) + " |")
    lines.append("")
    return "\n".join(lines)
