"""``python -m pipeline relations LAYOUT.json [--sample] [--seed S] [--partners K]``.

Prints the scene graph of a layout as JSON on stdout: every unordered pair once, or with
``--sample`` a training-style graph (every "on" edge, K random partners per object, attributes
drawn against the training split's cut-offs).
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from ..errors import InputError, read_json_file
from ..data.layout import Layout, load_layout
from ..data.relations import (AttributeCutoffs, RelationSettings, full_scene_graph,
    sample_training_graph)
from ..graph.scene_graph import SceneGraph

HELP = "print the scene graph of a layout JSON (all pairs, or a training-style sample)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("layout", help="layout JSON file (sln-layout/1)")
    parser.add_argument("--sample", action="store_true",
                        help="a training-style graph instead of all pairs")
    parser.add_argument("--seed", type=int, default=0, help="random seed of --sample (default 0)")
    parser.add_argument("--partners", type=int, default=1, metavar="K",
                        help="random partner relations per object with --sample (default 1)")
    parser.add_argument("--cutoffs", metavar="JSON",
                        help="attribute cut-offs for --sample: an sln-attribute-cutoffs/1 file or a "
                             "dataset stats file holding 'attribute_cutoffs' (default: the training "
                             "split's, from pipeline.data.dataset)")
    parser.add_argument("--no-attributes", action="store_true",
                        help="with --sample, leave every attribute 'none'")
    parser.add_argument("--on-tolerance", type=float, default=RelationSettings.on_tolerance_m,
                        metavar="M", help="largest gap (metres) for 'on' (default %(default)s)")
    parser.add_argument("--touch-margin", type=float, default=RelationSettings.touch_margin_m,
                        metavar="M", help="gap (metres) below which footprints touch; 0 = the "
                                          "paper's rule (default %(default)s)")


def layout_scene_graph(
    layout: Layout,
    *,
    sample: bool = False,
    seed: int = 0,
    partners: int = 1,
    cutoffs: AttributeCutoffs | None = None,
    settings: RelationSettings | None = None,
) -> SceneGraph:
    """The core of the command: the graph of a layout (see the module docstring)."""
    if not sample:
        return full_scene_graph(layout, settings)
    if partners < 0:
        raise InputError(f"--partners {partners} is negative; use 0 or more")
    return sample_training_graph(layout, np.random.default_rng(seed), partners_per_object=partners,
                                 cutoffs=cutoffs, settings=settings)


def load_cutoffs(path) -> AttributeCutoffs:
    """Cut-offs from their own JSON file or from a stats file that holds them."""
    data = read_json_file(path, what="attribute cut-offs")
    if isinstance(data, dict) and "attribute_cutoffs" in data:
        data = data["attribute_cutoffs"]
    try:
        return AttributeCutoffs.from_json(data)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def dataset_cutoffs() -> AttributeCutoffs | None:
    """The training split's cut-offs, or None with a note on stderr when they are unavailable."""
    from ..data.dataset import attribute_cutoffs  # only here: building the cache is slow

    try:
        return attribute_cutoffs()
    except Exception as exc:  # noqa: BLE001 -- the graph is still useful without attributes
        print(f"note: attributes left 'none': pipeline.data.dataset.attribute_cutoffs() failed "
              f"({type(exc).__name__}: {exc}); pass --cutoffs FILE", file=sys.stderr)
        return None


def run(args: argparse.Namespace) -> int:
    settings = RelationSettings(on_tolerance_m=args.on_tolerance, touch_margin_m=args.touch_margin)
    layout = load_layout(args.layout)  # first: a bad file fails before any cut-off work
    cutoffs = None
    if args.sample and not args.no_attributes:
        cutoffs = load_cutoffs(args.cutoffs) if args.cutoffs else dataset_cutoffs()
    graph = layout_scene_graph(layout, sample=args.sample, seed=args.seed,
                               partners=args.partners, cutoffs=cutoffs, settings=settings)
    print(format_graph_json(graph.to_json()))
    return 0


def format_graph_json(data: dict) -> str:
    """JSON with one object or relation per line (valid JSON, easy to read and diff)."""
    lines = ["{"]
    keys = list(data)
    for n, key in enumerate(keys):
        value = data[key]
        comma = "," if n < len(keys) - 1 else ""
        if isinstance(value, list):
            items = [f"  {json.dumps(v)}" for v in value]
            body = ",\n".join(items)
            inner = f"[\n{body}\n ]" if items else "[]"
            lines.append(f" {json.dumps(key)}: {inner}{comma}")
        else:
            lines.append(f" {json.dumps(key)}: {json.dumps(value)}{comma}")
    lines.append("}")
    return "\n".join(lines)
