"""``sln import --from {atiss,layoutgpt} SRC --out DIR``: other systems' layouts as ours.

Writes ``DIR/<scene>.json`` (``sln-layout/1``) per converted room and ``DIR/import_report.json``
(objects dropped per class, objects moved back inside the room, objects larger than their
room, where each room size came from); all at once, nothing on error. Conventions:
``docs/import.md``.
"""
from __future__ import annotations

import argparse
import json
import sys

HELP = "convert ATISS/DiffuScene box arrays or LayoutGPT JSON into sln-layout/1 files"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--from", dest="source", required=True, choices=("atiss", "layoutgpt"),
                        help="atiss: boxes.npz box arrays (metres, Y up, half extents, "
                             "radians); layoutgpt: object_list JSON (centimetres, degrees)")
    parser.add_argument("src", help="a file, a room folder or a folder of them")
    parser.add_argument("--out", required=True, help="new folder for the layouts and the report")
    parser.add_argument("--class-labels", default=None, metavar="STATS",
                        help="atiss: dataset_stats.txt naming the one-hot columns (default: "
                             "the 3D-FRONT bedroom list)")
    parser.add_argument("--room-height", type=float, default=None,
                        help="atiss: ceiling height in metres (default: max(2.8, top object))")
    parser.add_argument("--unit", default="cm", choices=("cm", "m"),
                        help="layoutgpt: unit of lengths and positions (default: cm)")
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")


def run(args: argparse.Namespace) -> int:
    from ..data import importers
    from ..errors import InputError
    from ..io import atomic_dir

    empty = []
    if args.source == "atiss":
        if args.unit != "cm":
            raise InputError("--unit applies to --from layoutgpt only; ATISS files are metres")
        scenes = importers.import_atiss(args.src, class_labels=args.class_labels,
                                        room_height=args.room_height)
    else:
        if args.class_labels is not None or args.room_height is not None:
            raise InputError("--class-labels and --room-height apply to --from atiss only")
        scenes, empty = importers.import_layoutgpt(args.src, unit=args.unit)
    report = importers.import_report(args.source, args.src, scenes, empty)
    with atomic_dir(args.out, overwrite=args.overwrite) as tmp:
        for s in scenes:
            (tmp / f"{s.name}.json").write_text(json.dumps(s.layout.to_json(), indent=1) + "\n")
        (tmp / "import_report.json").write_text(json.dumps(report, indent=2) + "\n")
    if report["dropped_objects"]:
        counts = ", ".join(f"{c} x{n}" for c, n in report["dropped_by_class"].items())
        print(f"dropped {report['dropped_objects']} objects of classes outside the vocabulary: "
              f"{counts}", file=sys.stderr)
    if empty:
        print(f"skipped {len(empty)} scenes with no known class: "
              f"{', '.join(n for n, _ in empty)}", file=sys.stderr)
    if report["moved_inside"]:
        print(f"moved {report['moved_inside']} objects that left their room back inside",
              file=sys.stderr)
    if report["too_large_objects"]:
        counts = ", ".join(f"{c} x{n}" for c, n in report["too_large_by_class"].items())
        print(f"dropped {report['too_large_objects']} objects larger than their room: {counts}",
              file=sys.stderr)
    print(f"wrote {len(scenes)} layouts ({report['objects']} objects) and import_report.json "
          f"to {args.out}", file=sys.stderr)
    return 0
