"""Fuzz the command lines (issue 15): bad input must be refused cleanly, valid borderline input
must work.

    python -m bench.fuzz_cli --cases 500 --seed 0 --out DIR [--kinds K1,K2] [--timeout 60]

A seeded generator makes ``--cases`` cases, the kinds in turn (each case's variant drawn from
its own ``random.Random(f"{seed}:{index}")``), and runs each in a subprocess (``nice -n 19``,
one at a time, ``--timeout`` seconds) against the real entry points: ``python -m pipeline
sample | generate | relations | render | plot | export | evaluate`` and ``run_refine.py`` at
tiny settings (``--steps 1 --attempts 1 --resolution 16 --spp 1``). The inputs: malformed and
mutated scene graphs and layouts (deep nesting, huge integers, wrong types, unknown names,
contradictions, a layout given as a graph and the reverse, NaN/inf, too many objects, broken
text, folders, devices and pipes), target EXRs with missing channels, bad headers, truncated
or flipped bytes, NaN, negative or huge depth; flags out of range (seeds, resolution, spp,
counts, variants, devices, unknown flags), bad output places (under a regular file, a device,
``/proc`` and ``/sys``, a read-only or non-empty folder, a 300-character name); and valid
borderline inputs (seed 2^32-1, 1-object and 200-object graphs, 16 px renders, a target
without its optional channel or layout) that must succeed and write the promised files.

Every case records its kind, what is expected (``refuse``, ``accept`` or ``either``: a random
mutation may leave a document valid), the exit status, the stderr line count, whether stderr
holds a traceback, and the files left in the case's folder on a refusal. Outcomes:

``refused_clean``   exit 2 and exactly one ``error: ...`` line (or argparse's usage block
                    ending in ``PROG: error: ...``), nothing left behind
``accepted_ok``     exit 0 and the promised files, for an ``accept`` case
``accepted_either`` exit 0 and the promised files, for an ``either`` case
``accepted_should_refuse``  exit 0 for a ``refuse`` case
``refused_valid``   a clean refusal of an ``accept`` case
``slow_refusal``    a clean refusal after more than 8 s: work was done before the check
``deleted_files``   a file that was in the case's folder before the run is gone (the worst)
``traceback``, ``multi_line`` (exit 2 but not one line), ``partial_output`` (files left on a
refusal), ``missing_files`` (exit 0 without the promised files), ``bad_exit`` (any other
status: 1, a signal, a crash), ``timeout``.

It prints and writes ``DIR/fuzz.md`` (totals per kind) and ``DIR/fuzz.json`` (every case with
its command line); the folders of the cases that went wrong stay in ``DIR/cases/`` to be
rerun (``cd DIR/cases/NNNN && <command>``), the others are removed.
"""
from __future__ import annotations

import argparse
import copy
import json
import os
import random
import shlex
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parents[1]
RUN_REFINE = REPO / "run_refine.py"
GRAPH = REPO / "scenes" / "graphs" / "bedroom.json"
LAYOUT = REPO / "scenes" / "layouts" / "bedroom_13.json"
TINY_REFINE = ["--steps", "1", "--attempts", "1", "--resolution", "16", "--spp", "1", "--quiet"]
REFINE_FILES = ["refined_layout.json", "initial_layout.json", "initial.exr", "refined.exr",
                "sheet.png", "metrics.json"]
SEED_MAX = 2**32 - 1
MAX_OBJECTS = 200

OUTCOMES = ("refused_clean", "accepted_ok", "accepted_either", "accepted_should_refuse",
            "refused_valid", "slow_refusal", "deleted_files", "traceback", "multi_line",
            "partial_output", "missing_files", "bad_exit", "timeout")
SLOW_REFUSAL_S = 8.0  # a refusal takes 0.2-2 s on the 2-core machine
GOOD = ("refused_clean", "accepted_ok", "accepted_either")
# kinds whose cases refuse at the command-line edge or read only small JSON, and need no
# rendered asset: the smoke test's
CHEAP_KINDS = ("flag_unknown", "layout_geometry", "json_not_a_file")

CLASSES = ("armchair", "bookshelf", "cabinet", "ceiling_lamp", "chair", "children_cabinet",
           "coffee_table", "desk", "double_bed", "dressing_chair", "dressing_table", "kids_bed",
           "nightstand", "pendant_lamp", "shelf", "single_bed", "sofa", "stool", "table",
           "tv_stand", "wardrobe", "table_lamp", "television", "rug", "plant")
PREDICATES = ("left of", "right of", "behind", "in front of", "left touching", "right touching",
              "front touching", "behind touching", "inside", "surrounding", "on")
ATTRIBUTES = ("none", "tall", "short", "large", "small")


# ==================================================================================== cases
@dataclass
class Case:
    """One run: ``program`` is ``pipeline`` (``python -m pipeline ARGS``) or ``refine``
    (``python run_refine.py ARGS``), run in the case's folder. ``promised``: files (relative to
    the folder) an accepted run must leave; ``watch``: paths outside it that must not appear;
    ``replaces``: folders whose old files an accepted run may remove (``--overwrite``)."""

    kind: str
    program: str
    args: list[str]
    expected: str  # refuse | accept | either
    note: str
    promised: list[str] = field(default_factory=list)
    watch: list[str] = field(default_factory=list)
    replaces: list[str] = field(default_factory=list)
    index: int = -1
    folder: str = ""


class Context:
    """The shared, valid inputs (made once, lazily: EXRs only when a case needs them)."""

    def __init__(self, root: Path, python: str = sys.executable):
        self.root = root
        self.assets = root / "assets"
        self.assets.mkdir(parents=True, exist_ok=True)
        self.python = python
        self.graph_doc = json.loads(GRAPH.read_text())
        self.layout_doc = json.loads(LAYOUT.read_text())
        self.graph = self._copy(GRAPH, "graph.json")
        self.layout = self._copy(LAYOUT, "layout.json")
        self._targets: dict[str, Path] = {}
        self._index_graph: Path | None = None
        self._exr_parts = None

    def _copy(self, src: Path, name: str) -> Path:
        dst = self.assets / name
        if not dst.exists():
            shutil.copyfile(src, dst)
        return dst

    def _pipeline(self, *args: str) -> subprocess.CompletedProcess:
        r = subprocess.run(["nice", "-n", "19", self.python, "-m", "pipeline", *args],
                           cwd=self.assets, capture_output=True, text=True, timeout=300)
        if r.returncode != 0:
            raise RuntimeError(f"fuzz assets: pipeline {' '.join(args)} failed: {r.stderr}")
        return r

    def target(self, which: str = "bedroom") -> Path:
        """A valid 16 px target EXR: ``bedroom`` (the shipped 13-object layout) or ``one``
        (a single double bed)."""
        if which not in self._targets:
            path = self.assets / f"target_{which}.exr"
            if not path.exists():
                layout = self.layout
                if which == "one":
                    layout = self.assets / "one.json"
                    layout.write_text(json.dumps(one_object_layout()))
                self._pipeline("render", str(layout), "-o", str(path), "--resolution", "16",
                               "--spp", "4")
            self._targets[which] = path
        return self._targets[which]

    def index_graph(self) -> Path:
        """The full scene graph of the layout (index form; the bedroom target's graph)."""
        if self._index_graph is None:
            path = self.assets / "layout_graph.json"
            if not path.exists():
                path.write_text(self._pipeline("relations", str(self.layout)).stdout)
            self._index_graph = path
        return self._index_graph

    def exr_parts(self):
        """(header, channels) of the bedroom target, fresh copies."""
        import OpenEXR

        if self._exr_parts is None:
            with OpenEXR.File(str(self.target()), separate_channels=True) as f:
                skip = ("channels", "dataWindow", "displayWindow", "lineOrder",
                        "pixelAspectRatio", "screenWindowCenter", "screenWindowWidth")
                header = {k: v for k, v in f.header().items() if k not in skip}
                self._exr_parts = (header, {k: c.pixels.copy() for k, c in f.channels().items()})
        header, channels = self._exr_parts
        return copy.deepcopy(header), {k: v.copy() for k, v in channels.items()}


def one_object_layout() -> dict:
    return {"format": "sln-layout/1", "room": {"size": [4.0, 3.6, 2.7]},
            "objects": [{"class": "double_bed", "box": [1.2, 1.5, 0.0, 2.8, 3.6, 1.05],
                         "angle_bin": 0}]}


def _dump(doc) -> str:
    return json.dumps(doc, allow_nan=True)


def _write(folder: Path, name: str, content: str | bytes) -> str:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8", errors="surrogatepass")
    return name


# ------------------------------------------------------------------------ commands
def graph_command(rng: random.Random, graph: str, *, refine_target: str | None = None):
    """(program, args, promised) of a command reading the scene graph ``graph``."""
    choices = ["sample", "sample", "generate"] + (["refine"] if refine_target else [])
    cmd = rng.choice(choices)
    if cmd == "sample":
        return "pipeline", ["sample", graph, "-n", "1", "--out", "out"], \
            ["out/layout_000.json", "out/sheet.png"]
    if cmd == "generate":
        return "pipeline", ["generate", "--graph", graph, "-n", "1", "--out", "out"], \
            ["out/layout_000.json", "out/graph.json", "out/sheet.png"]
    return "refine", [refine_target, "--graph", graph, *TINY_REFINE, "--out", "out"], \
        [f"out/{f}" for f in REFINE_FILES]


LAYOUT_COMMANDS = ("relations", "plot", "plot", "export", "render")


def layout_command(rng: random.Random, layout: str, folder: Path, ctx: Context, *,
                   evaluate: bool = True, commands=LAYOUT_COMMANDS):
    """(program, args, promised) of a command reading the layout ``layout`` (a name in
    ``folder``, or an absolute path)."""
    cmd = rng.choice(commands + (("evaluate",) if evaluate and rng.random() < 0.1 else ()))
    if cmd == "relations":
        extra = ["--sample", "--seed", str(rng.randrange(100))] if rng.random() < 0.3 else []
        return "pipeline", ["relations", layout, *extra], []
    if cmd == "plot":
        return "pipeline", ["plot", layout, "-o", "out.png"], ["out.png"]
    if cmd == "export":
        return "pipeline", ["export", layout, "--glb", "out.glb", "--xml", "outx/room.xml"], \
            ["out.glb", "outx/room.xml"]
    if cmd == "render":
        return "pipeline", ["render", layout, "-o", "out.exr", "--resolution", "16", "--spp",
                            "1"], ["out.exr", "out_depth.png", "out_semantics.png"]
    # evaluate: the layout as another system's answer to the layout's own graph
    src = Path(layout) if Path(layout).is_absolute() else folder / layout
    (folder / "L").mkdir(exist_ok=True)
    (folder / "G").mkdir(exist_ok=True)
    shutil.copyfile(src, folder / "L" / "a.json")
    shutil.copyfile(ctx.index_graph(), folder / "G" / "a.json")
    return "pipeline", ["evaluate", "--layouts", "L", "--graphs", "G", "--n", "1", "--samples",
                        "2", "--ckl-reference", "L", "--quiet", "--out", "out"], \
        ["out/results.md", "out/results.json"]


# ------------------------------------------------------------------------ JSON mutation
SPECIALS = [float("nan"), float("inf"), float("-inf"), -0.0, 0, -1, 1e308, -1e308, 5e-324, 1.5,
            2**31, 2**63, -2**63 - 1, 10**19, 24, True, False, None, "", "x", [], {}]
HUGE_INTS = [2**63, 2**64, -2**63 - 1, 10**19, 99999999999999999999, -10**19]


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


def _get(obj, path):
    for key in path:
        obj = obj[key]
    return obj


def _set(doc, path, value):
    if not path:
        return value
    _get(doc, path[:-1])[path[-1]] = value
    return doc


def _random_value(rng: random.Random, depth: int = 0):
    r = rng.random()
    if r < 0.35 or depth > 2:
        return rng.choice(SPECIALS)
    if r < 0.6:
        return rng.choice(CLASSES + PREDICATES + ATTRIBUTES + ("__room__", "__in_room__",
                                                             "sofa_bed", "on top of"))
    if r < 0.8:
        return [_random_value(rng, depth + 1) for _ in range(rng.randrange(4))]
    return {rng.choice(["class", "box", "objects", "x"]): _random_value(rng, depth + 1)}


def mutate(rng: random.Random, doc, ops: int | None = None):
    """``doc`` with 1-3 random edits (replace, delete, insert, wrap, nest, duplicate, swap,
    special number, vocabulary name) at random places."""
    doc = copy.deepcopy(doc)
    for _ in range(ops or rng.randint(1, 3)):
        paths = list(_paths(doc))
        path = rng.choice(paths)
        op = rng.choice(["replace", "number", "name", "delete", "insert", "wrap", "nest",
                         "duplicate", "swap", "index"])
        value = _get(doc, path)
        if op == "replace":
            doc = _set(doc, path, _random_value(rng))
        elif op == "number":
            doc = _set(doc, path, rng.choice(SPECIALS[:16]))
        elif op == "name":
            doc = _set(doc, path, rng.choice(CLASSES + PREDICATES + ("bed", "Nightstand",
                                                                     "double bed", "__room__")))
        elif op == "index":
            doc = _set(doc, path, rng.randint(-3, 15))
        elif op == "wrap":
            doc = _set(doc, path, rng.choice([[value], {"value": value}]))
        elif op == "nest":
            nested = value
            for _ in range(rng.randint(2, 70)):
                nested = [nested]
            doc = _set(doc, path, nested)
        elif not path:
            continue
        else:
            parent, key = _get(doc, path[:-1]), path[-1]
            if op == "delete":
                del parent[key]
            elif op == "insert":
                if isinstance(parent, dict):
                    parent[rng.choice(["format", "objects", "relations", "room", "box", "class",
                                       "attribute", "angle_bin", "extra"])] = _random_value(rng)
                else:
                    parent.insert(key, _random_value(rng))
            elif op == "duplicate" and isinstance(parent, list):
                parent.insert(key, copy.deepcopy(value))
            elif op == "swap" and isinstance(parent, list) and len(parent) > 1:
                j = rng.randrange(len(parent))
                parent[key], parent[j] = parent[j], parent[key]
    return doc


def deep_text(rng: random.Random, doc, depth: int) -> str:
    """``doc`` as text with one value replaced by ``depth`` nested arrays."""
    doc = copy.deepcopy(doc)
    path = rng.choice([p for p in _paths(doc) if p])
    doc = _set(doc, path, "__deep__")
    return _dump(doc).replace('"__deep__"', "[" * depth + "0" + "]" * depth, 1)


def index_graph(classes, relations) -> dict:
    return {"format": "sln-scene-graph/1", "objects": [{"class": c} for c in classes],
            "relations": [list(r) for r in relations]}


# =========================================================================== case makers
Maker = Callable[[random.Random, Context, Path], Case]
KINDS: dict[str, Maker] = {}


def kind(name: str):
    def register(fn: Maker) -> Maker:
        KINDS[name] = fn
        return fn
    return register


def _graph_case(kind_name, rng, ctx, folder, text, expected, note, *, refine=True):
    name = _write(folder, "graph.json", text)
    target = str(ctx.target()) if refine and expected == "refuse" and rng.random() < 0.15 \
        else None
    program, args, promised = graph_command(rng, name, refine_target=target)
    return Case(kind_name, program, args, expected, note, promised)


@kind("graph_mutated")
def _graph_mutated(rng, ctx, folder):
    doc = mutate(rng, ctx.graph_doc if rng.random() < 0.5 else
                 json.loads(ctx.index_graph().read_text()))
    return _graph_case("graph_mutated", rng, ctx, folder, _dump(doc), "either",
                       "random edits of a valid graph")


@kind("graph_deep")
def _graph_deep(rng, ctx, folder):
    depth = rng.choice([65, 100, 1000, 5000, 100_000])
    if rng.random() < 0.3:
        text, note = "[" * depth + "]" * depth, f"a bare {depth}-deep array"
    else:
        text, note = deep_text(rng, ctx.graph_doc, depth), f"one value nested {depth} deep"
    return _graph_case("graph_deep", rng, ctx, folder, text, "refuse", note)


@kind("graph_huge_int")
def _graph_huge_int(rng, ctx, folder):
    big = rng.choice(HUGE_INTS + [10**25, 10**400])
    where = rng.choice(["subject", "object", "class", "attribute", "objects"])
    doc = index_graph(["double_bed", "nightstand"], [[1, "right touching", 0]])
    if where == "subject":
        doc["relations"][0][0] = big
    elif where == "object":
        doc["relations"][0][2] = big
    elif where == "class":
        doc["objects"][0]["class"] = big
    elif where == "attribute":
        doc["objects"][1]["attribute"] = big
    else:
        doc["objects"] = big
    return _graph_case("graph_huge_int", rng, ctx, folder, _dump(doc), "refuse",
                       f"{where} = {str(big)[:24]}")


@kind("graph_wrong_type")
def _graph_wrong_type(rng, ctx, folder):
    base = index_graph(["desk", "chair"], [[1, "behind touching", 0]])
    edits = {
        "objects=5": lambda d: d.update(objects=5),
        "objects=str": lambda d: d.update(objects="double_bed"),
        "objects=dict": lambda d: d.update(objects={"class": "desk"}),
        "objects=null": lambda d: d.update(objects=None),
        "relations=dict": lambda d: d.update(relations={"0": [1, "on", 0]}),
        "relations=str": lambda d: d.update(relations="1 on 0"),
        "relation len 2": lambda d: d.update(relations=[[1, "on"]]),
        "relation len 4": lambda d: d.update(relations=[[1, "on", 0, 0]]),
        "relation index float": lambda d: d.update(relations=[[1.5, "on", 0]]),
        "relation index bool": lambda d: d.update(relations=[[True, "on", 0]]),
        "relation index str": lambda d: d.update(relations=[["1", "on", 0]]),
        "predicate number": lambda d: d.update(relations=[[1, 3, 0]]),
        "class number": lambda d: d["objects"][0].update({"class": 3}),
        "class list": lambda d: d["objects"][0].update({"class": ["desk"]}),
        "attribute number": lambda d: d["objects"][0].update(attribute=7),
        "object number": lambda d: d["objects"].__setitem__(0, 7),
        "object null": lambda d: d["objects"].__setitem__(0, None),
        "format number": lambda d: d.update(format=1),
        "format other": lambda d: d.update(format="sln-scene-graph/2"),
        "document list": lambda d: d.clear(),
        "empty objects": lambda d: d.update(objects=[], relations=[]),
    }
    name = rng.choice(sorted(edits))
    doc = copy.deepcopy(base)
    edits[name](doc)
    text = "[]" if name == "document list" else _dump(doc)
    return _graph_case("graph_wrong_type", rng, ctx, folder, text, "refuse", name)


@kind("graph_unknown_name")
def _graph_unknown_name(rng, ctx, folder):
    doc = index_graph(["double_bed", "nightstand"], [[1, "left touching", 0]])
    what = rng.choice(["class", "predicate", "attribute", "room class", "in-room predicate",
                       "word form", "word relation"])
    if what == "class":
        doc["objects"][0]["class"] = rng.choice(["sofa_bed", "bed", "Double_Bed", "", "x" * 300])
    elif what == "predicate":
        doc["relations"][0][1] = rng.choice(["on top of", "Left of", "near", ""])
    elif what == "attribute":
        doc["objects"][1]["attribute"] = rng.choice(["huge", "TALL", ""])
    elif what == "room class":
        doc["objects"][0]["class"] = "__room__"
    elif what == "in-room predicate":
        doc["relations"][0][1] = "__in_room__"
    elif what == "word form":
        doc = {"objects": ["double_bed", "flying carpet"], "relations": []}
    else:
        doc = {"objects": ["double_bed", "nightstand"],
               "relations": [["nightstand", "left touching", "wardrobe"]]}
    return _graph_case("graph_unknown_name", rng, ctx, folder, _dump(doc), "refuse", what)


@kind("graph_contradiction")
def _graph_contradiction(rng, ctx, folder):
    cases = {
        "a left of b, b left of a": (["desk", "chair"], [[0, "left of", 1], [1, "left of", 0]]),
        "a on b, b on a": (["nightstand", "table_lamp"], [[1, "on", 0], [0, "on", 1]]),
        "3-cycle on": (["table", "nightstand", "table_lamp"],
                       [[0, "on", 1], [1, "on", 2], [2, "on", 0]]),
        "inside and surrounding": (["shelf", "plant"], [[1, "inside", 0], [1, "surrounding", 0]]),
        "left of and left touching": (["desk", "chair"],
                                      [[0, "left of", 1], [0, "left touching", 1]]),
        "3-cycle in front of": (["desk", "chair", "sofa"],
                                [[0, "in front of", 1], [1, "in front of", 2],
                                 [2, "in front of", 0]]),
        "behind and front touching": (["sofa", "coffee_table"],
                                      [[0, "behind", 1], [1, "front touching", 0]]),
    }
    if rng.random() < 0.3:  # a contradiction added to the shipped word-form graph
        doc = copy.deepcopy(ctx.graph_doc)
        doc["relations"].append(["double_bed", "left of", "wardrobe"])
        note = "bedroom.json + double_bed left of wardrobe"
    else:
        note = rng.choice(sorted(cases))
        doc = index_graph(*cases[note])
    return _graph_case("graph_contradiction", rng, ctx, folder, _dump(doc), "refuse", note)


@kind("graph_nan_inf")
def _graph_nan_inf(rng, ctx, folder):
    doc = index_graph(["double_bed", "nightstand"], [[1, "right touching", 0]])
    value = rng.choice([float("nan"), float("inf"), float("-inf")])
    where = rng.choice(["subject", "object", "class", "attribute"])
    if where == "subject":
        doc["relations"][0][0] = value
    elif where == "object":
        doc["relations"][0][2] = value
    elif where == "class":
        doc["objects"][0]["class"] = value
    else:
        doc["objects"][0]["attribute"] = value
    return _graph_case("graph_nan_inf", rng, ctx, folder, _dump(doc), "refuse",
                       f"{where} = {value}")


@kind("graph_huge_count")
def _graph_huge_count(rng, ctx, folder):
    what = rng.choice(["201 objects", "5000 objects", "20001 relations", "100000 objects"])
    if what == "20001 relations":
        doc = index_graph(["double_bed"] * 3, [])
        doc["relations"] = [[0, "left of", 1]] * 20_001
    else:
        doc = index_graph(["nightstand"] * int(what.split()[0]), [])
    return _graph_case("graph_huge_count", rng, ctx, folder, _dump(doc), "refuse", what)


@kind("layout_as_graph")
def _layout_as_graph(rng, ctx, folder):
    if rng.random() < 0.5:  # a layout where a graph is wanted
        return _graph_case("layout_as_graph", rng, ctx, folder, _dump(ctx.layout_doc), "refuse",
                           "a layout passed as a scene graph")
    doc = ctx.graph_doc if rng.random() < 0.5 else json.loads(ctx.index_graph().read_text())
    name = _write(folder, "layout.json", _dump(doc))
    program, args, promised = layout_command(rng, name, folder, ctx)
    return Case("layout_as_graph", program, args, "refuse", "a scene graph passed as a layout",
                promised)


@kind("json_broken_text")
def _json_broken_text(rng, ctx, folder):
    text = json.dumps(ctx.layout_doc if rng.random() < 0.5 else ctx.graph_doc)
    k = rng.randrange(1, len(text) - 1)
    ops = {
        "truncated": lambda: text[:k],
        "empty": lambda: "",
        "whitespace": lambda: " \n\t",
        "binary": lambda: bytes(rng.randrange(256) for _ in range(200)),
        "utf16": lambda: text.encode("utf-16"),
        "latin1": lambda: text.replace("}", "\u00e9}").encode("latin-1"),
        "nul": lambda: text.encode() + b"\x00",
        "trailing garbage": lambda: text + "}",
        "comment": lambda: "// a comment\n" + text,
        "single quotes": lambda: text.replace('"', "'"),
        "lone surrogate": lambda: text.replace('"double_bed"', '"\\ud800"', 1),
        "17 MB": lambda: text[:-1] + ', "pad": "' + "x" * (17 * 2**20) + '"}',
        "1e999": lambda: text.replace("0.0", "1e999", 1) if "0.0" in text else text + "1e999",
    }
    name = rng.choice(sorted(ops))
    content = ops[name]()
    graph = '"room"' not in text
    expected = "refuse"
    fname = _write(folder, "input.json", content)
    if graph:
        program, args, promised = graph_command(rng, fname)
    else:
        program, args, promised = layout_command(rng, fname, folder, ctx, evaluate=False)
    return Case("json_broken_text", program, args, expected, name, promised)


@kind("json_not_a_file")
def _json_not_a_file(rng, ctx, folder):
    what = rng.choice(["folder", "missing", "/dev/null", "fifo", "empty name", "/proc/self",
                       "300-character name"])
    if what == "folder":
        (folder / "adir").mkdir()
        path = "adir"
    elif what == "missing":
        path = "missing.json"
    elif what == "fifo":
        os.mkfifo(folder / "pipe.json")
        path = "pipe.json"
    elif what == "empty name":
        path = ""
    elif what == "300-character name":
        path = "x" * 295 + ".json"
    else:
        path = what
    if rng.random() < 0.5:
        program, args, promised = graph_command(rng, path)
    else:
        program, args, promised = layout_command(rng, path, folder, ctx, evaluate=False,
                                                 commands=("relations", "plot", "export"))
    return Case("json_not_a_file", program, args, "refuse", what, promised)


# ---------------------------------------------------------------------------- layouts
def _layout_case(kind_name, rng, ctx, folder, doc_or_text, expected, note, **kw):
    text = doc_or_text if isinstance(doc_or_text, str) else _dump(doc_or_text)
    name = _write(folder, "layout.json", text)
    program, args, promised = layout_command(rng, name, folder, ctx, **kw)
    return Case(kind_name, program, args, expected, note, promised)


@kind("layout_mutated")
def _layout_mutated(rng, ctx, folder):
    doc = mutate(rng, ctx.layout_doc)
    return _layout_case("layout_mutated", rng, ctx, folder, doc, "either",
                        "random edits of a valid layout", evaluate=False)


@kind("layout_nan_inf")
def _layout_nan_inf(rng, ctx, folder):
    doc = copy.deepcopy(ctx.layout_doc)
    value = rng.choice([float("nan"), float("inf"), float("-inf")])
    where = rng.choice(["box", "room", "angle_bin"])
    i = rng.randrange(len(doc["objects"]))
    if where == "box":
        doc["objects"][i]["box"][rng.randrange(6)] = value
    elif where == "room":
        doc["room"]["size"][rng.randrange(3)] = value
    else:
        doc["objects"][i]["angle_bin"] = value
    return _layout_case("layout_nan_inf", rng, ctx, folder, doc, "refuse", f"{where} = {value}")


@kind("layout_huge_number")
def _layout_huge_number(rng, ctx, folder):
    doc = copy.deepcopy(ctx.layout_doc)
    value = rng.choice(HUGE_INTS + [1e308, -1e308, 1e300, 1001.0, 10**400])
    where = rng.choice(["box", "room", "angle_bin", "all boxes"])
    i = rng.randrange(len(doc["objects"]))
    if where == "box":
        doc["objects"][i]["box"][rng.randrange(3, 6)] = value
    elif where == "room":
        doc["room"]["size"][rng.randrange(3)] = value
    elif where == "angle_bin":
        doc["objects"][i]["angle_bin"] = value
    else:
        for obj in doc["objects"]:
            obj["box"] = [value] * 6
    if value == 10**400:
        note = f"{where} = 10**400 (401 digits)"
    else:
        note = f"{where} = {str(value)[:24]}"
    return _layout_case("layout_huge_number", rng, ctx, folder, doc, "refuse", note)


@kind("layout_wrong_type")
def _layout_wrong_type(rng, ctx, folder):
    doc = copy.deepcopy(ctx.layout_doc)
    o = doc["objects"][0]
    edits = {
        "room=list": lambda: doc.update(room=[4, 3.6, 2.7]),
        "room size 2 values": lambda: doc["room"].update(size=[4, 3.6]),
        "room size str": lambda: doc["room"].update(size="4 3.6 2.7"),
        "room missing": lambda: doc.pop("room"),
        "objects=dict": lambda: doc.update(objects={"0": o}),
        "objects=null": lambda: doc.update(objects=None),
        "box 5 values": lambda: o.update(box=o["box"][:5]),
        "box str": lambda: o.update(box="1 2 3 4 5 6"),
        "box of str": lambda: o.update(box=[str(v) for v in o["box"]]),
        "box of bool": lambda: o.update(box=[True] * 6),
        "box missing": lambda: o.pop("box"),
        "class missing": lambda: o.pop("class"),
        "class number": lambda: o.update({"class": 9}),
        "angle_bin 24": lambda: o.update(angle_bin=24),
        "angle_bin -1": lambda: o.update(angle_bin=-1),
        "angle_bin 2.5": lambda: o.update(angle_bin=2.5),
        "angle_bin str": lambda: o.update(angle_bin="3"),
        "angle_bin bool": lambda: o.update(angle_bin=True),
        "attribute number": lambda: o.update(attribute=1),
        "format other": lambda: doc.update(format="sln-layout/2"),
        "object str": lambda: doc["objects"].__setitem__(0, "double_bed"),
        "document number": lambda: None,
    }
    name = rng.choice(sorted(edits))
    edits[name]()
    text = "3.5" if name == "document number" else _dump(doc)
    return _layout_case("layout_wrong_type", rng, ctx, folder, text, "refuse", name)


@kind("layout_unknown_class")
def _layout_unknown_class(rng, ctx, folder):
    doc = copy.deepcopy(ctx.layout_doc)
    o = doc["objects"][rng.randrange(len(doc["objects"]))]
    what = rng.choice(["class", "room class", "attribute"])
    if what == "class":
        o["class"] = rng.choice(["sofa_bed", "bed", "", "Wardrobe"])
    elif what == "room class":
        o["class"] = "__room__"
    else:
        o["attribute"] = rng.choice(["huge", "TALL", ""])
    return _layout_case("layout_unknown_class", rng, ctx, folder, doc, "refuse", what)


@kind("layout_geometry")
def _layout_geometry(rng, ctx, folder):
    doc = copy.deepcopy(ctx.layout_doc)
    o = doc["objects"][rng.randrange(len(doc["objects"]))]
    sx, sy, sz = doc["room"]["size"]
    what = rng.choice(["inverted box", "outside the room", "larger than the room",
                       "room size 0", "room size negative", "room 1001 m", "below the floor",
                       "201 objects", "zero-size box"])
    if what == "inverted box":
        b = o["box"]
        b[0], b[3] = b[3], b[0]
    elif what == "outside the room":
        b = o["box"]
        o["box"] = [b[0] + sx, b[1], b[2], b[3] + sx, b[4], b[5]]
    elif what == "larger than the room":
        o["box"] = [0, 0, 0, 2 * sx, 2 * sy, sz]
    elif what == "room size 0":
        doc["room"]["size"] = [0, 0, 0]
    elif what == "room size negative":
        doc["room"]["size"] = [-sx, sy, sz]
    elif what == "room 1001 m":
        doc["room"]["size"] = [1001.0, sy, sz]
    elif what == "below the floor":  # min z at -0.5 m, the height kept
        o["box"][5] -= o["box"][2] + 0.5
        o["box"][2] = -0.5
    elif what == "zero-size box":
        b = o["box"]
        o["box"] = [b[0], b[1], b[2], b[0], b[4], b[5]]
    else:
        doc["objects"] = doc["objects"] * 16
        doc["objects"] = doc["objects"][:MAX_OBJECTS + 1]
    # the cheap commands only: the smoke test runs this kind
    return _layout_case("layout_geometry", rng, ctx, folder, doc,
                        "either" if what == "zero-size box" else "refuse", what,
                        evaluate=False, commands=("relations", "plot", "export"))


@kind("camera_bad")
def _camera_bad(rng, ctx, folder):
    cam = {"format": "sln-camera/1", "origin": [2.0, 0.05, 1.5], "target": [2.0, 3.6, 1.0],
           "up": [0, 0, 1], "fov_deg": 70.0, "width": 16, "height": 16}
    edits = {
        "width 0": lambda: cam.update(width=0), "height -1": lambda: cam.update(height=-1),
        "width 100000": lambda: cam.update(width=100_000, height=100_000),
        "fov 0": lambda: cam.update(fov_deg=0), "fov 180": lambda: cam.update(fov_deg=180),
        "fov NaN": lambda: cam.update(fov_deg=float("nan")),
        "origin = target": lambda: cam.update(target=cam["origin"]),
        "up parallel": lambda: cam.update(up=[0, 1, 0], target=[2.0, 3.6, 1.5]),
        "origin inf": lambda: cam.update(origin=[float("inf"), 0, 1]),
        "width float": lambda: cam.update(width=16.5),
        "missing fov": lambda: cam.pop("fov_deg"),
        "format other": lambda: cam.update(format="sln-camera/9"),
    }
    name = rng.choice(sorted(edits) + ["mutated"])
    doc = cam
    if name == "mutated":
        doc = mutate(rng, cam)
    else:
        edits[name]()
    _write(folder, "camera.json", _dump(doc))
    return Case("camera_bad", "pipeline",
                ["render", str(ctx.layout), "-o", "out.exr", "--spp", "1", "--camera",
                 "camera.json"], "either" if name == "mutated" else "refuse", name,
                ["out.exr", "out_depth.png", "out_semantics.png"])


# ------------------------------------------------------------------------------- EXRs
def _refine_case(kind_name, target: str, expected: str, note: str, extra=()) -> Case:
    return Case(kind_name, "refine", [target, *TINY_REFINE, *extra, "--out", "out"], expected,
                note, [f"out/{f}" for f in REFINE_FILES])


def _write_exr(folder: Path, header, channels, name="target.exr") -> str | None:
    import OpenEXR

    try:
        with OpenEXR.File(header, channels) as f:
            f.write(str(folder / name))
    except Exception:  # noqa: BLE001 -- the writer itself refuses: no case
        return None
    return name


@kind("exr_channels")
def _exr_channels(rng, ctx, folder):
    import numpy as np

    header, ch = ctx.exr_parts()
    what = rng.choice(["drop Z", "drop label", "drop Z and label", "drop instance",
                       "Z as half", "label as float", "instance as float", "resized 8x8",
                       "resized 16x24", "only RGB", "extra channel"])
    expected = "refuse"
    if what == "drop Z":
        del ch["Z"]
    elif what == "drop label":
        del ch["label"]
    elif what == "drop Z and label":
        del ch["Z"], ch["label"]
    elif what == "drop instance":
        del ch["instance"]
        expected = "accept"
    elif what == "Z as half":
        ch["Z"] = ch["Z"].astype(np.float16)
    elif what == "label as float":
        ch["label"] = ch["label"].astype(np.float32)
    elif what == "instance as float":
        ch["instance"] = ch["instance"].astype(np.float32)
    elif what == "resized 8x8":  # the writer needs one size: every channel; camera unchanged
        ch = {k: np.ascontiguousarray(np.resize(v, (8, 8))) for k, v in ch.items()}
    elif what == "resized 16x24":
        ch = {k: np.ascontiguousarray(np.resize(v, (16, 24))) for k, v in ch.items()}
    elif what == "only RGB":
        ch = {k: ch[k] for k in ("R", "G", "B")}
    else:
        ch["extra"] = ch["Z"].copy()
        expected = "accept"
    name = _write_exr(folder, header, ch)
    if name is None:
        return _refine_case("exr_channels", "missing.exr", "refuse", f"{what} (unwritable)")
    return _refine_case("exr_channels", name, expected, what)


@kind("exr_values")
def _exr_values(rng, ctx, folder):
    import numpy as np

    header, ch = ctx.exr_parts()
    h, w = ch["Z"].shape
    i, j = rng.randrange(h), rng.randrange(w)
    what = rng.choice(["Z NaN pixel", "Z inf pixel", "Z -1 pixel", "Z 1e30 all", "Z 1001 pixel",
                       "Z 65504 all", "Z NaN all", "label 26", "label 2^32-1",
                       "label of a class not in the graph", "instance 99", "Z 999 pixel",
                       "Z 0 all"])
    expected = "refuse"
    z = ch["Z"]
    if what == "Z NaN pixel":
        z[i, j] = np.nan
    elif what == "Z inf pixel":
        z[i, j] = np.inf
    elif what == "Z -1 pixel":
        z[i, j] = -1
    elif what == "Z 1e30 all":
        z[...] = 1e30
    elif what == "Z 1001 pixel":
        z[i, j] = 1001
    elif what == "Z 65504 all":
        z[...] = 65504
    elif what == "Z NaN all":
        z[...] = np.nan
    elif what == "label 26":
        ch["label"][i, j] = 26
    elif what == "label 2^32-1":
        ch["label"][i, j] = 2**32 - 1
    elif what == "label of a class not in the graph":
        ch["label"][i, j] = CLASSES.index("sofa") + 1
    elif what == "instance 99":
        ch["instance"][i, j] = 99
    elif what == "Z 999 pixel":
        z[i, j] = 999.0
        expected = "accept"
    else:
        z[...] = 0.0
        expected = "either"
    name = _write_exr(folder, header, ch)
    return _refine_case("exr_values", name or "missing.exr", expected, what)


@kind("exr_header")
def _exr_header(rng, ctx, folder):
    import numpy as np

    header, ch = ctx.exr_parts()
    cam = json.loads(header["sln.camera"])
    what = rng.choice(["format other", "format missing", "camera missing", "roomSize missing",
                       "vocabulary missing", "sceneGraph missing", "sceneGraph not JSON",
                       "sceneGraph null", "sceneGraph a layout", "sceneGraph deep",
                       "sceneGraph mutated", "camera width 17", "camera fov NaN",
                       "camera mutated", "vocabulary reversed", "roomSize string",
                       "roomSize negative", "worldToCamera identity", "layout garbage",
                       "layout other room", "layout missing", "comments missing"])
    expected = "refuse"
    if what == "format other":
        header["sln.format"] = "sln-target/2"
    elif what.endswith(" missing"):
        key = {"format": "sln.format", "camera": "sln.camera", "roomSize": "sln.roomSize",
               "vocabulary": "sln.vocabulary", "sceneGraph": "sln.sceneGraph",
               "layout": "sln.layout", "comments": "comments"}[what.split()[0]]
        header.pop(key, None)
        if key in ("sln.layout", "comments"):
            expected = "accept"
    elif what == "sceneGraph not JSON":
        header["sln.sceneGraph"] = "{objects: [double_bed]}"
    elif what == "sceneGraph null":
        header["sln.sceneGraph"] = "null"
    elif what == "sceneGraph a layout":
        header["sln.sceneGraph"] = header["sln.layout"]
    elif what == "sceneGraph deep":
        header["sln.sceneGraph"] = "[" * 100_000 + "]" * 100_000
    elif what == "sceneGraph mutated":
        header["sln.sceneGraph"] = _dump(mutate(rng, json.loads(header["sln.sceneGraph"])))
        expected = "either"
    elif what == "camera width 17":
        header["sln.camera"] = json.dumps({**cam, "width": 17})
    elif what == "camera fov NaN":
        header["sln.camera"] = _dump({**cam, "fov_deg": float("nan")})
    elif what == "camera mutated":
        header["sln.camera"] = _dump(mutate(rng, cam))
        expected = "either"
    elif what == "vocabulary reversed":
        v = json.loads(header["sln.vocabulary"])
        key = next(k for k, val in v.items() if isinstance(val, list))
        v[key] = v[key][::-1]
        header["sln.vocabulary"] = json.dumps(v)
    elif what == "roomSize string":
        header["sln.roomSize"] = "four by three"
    elif what == "roomSize negative":
        header["sln.roomSize"] = np.array([-4.0, 3.6, 2.7])
    elif what == "worldToCamera identity":
        header["worldToCamera"] = np.eye(4, dtype=np.float32)
    elif what == "layout garbage":
        header["sln.layout"] = "[1, 2"
    elif what == "layout other room":
        lay = json.loads(header["sln.layout"])
        lay["room"]["size"] = [9.0, 9.0, 3.0]
        header["sln.layout"] = json.dumps(lay)
    name = _write_exr(folder, header, ch)
    return _refine_case("exr_header", name or "missing.exr", expected, what)


@kind("exr_bytes")
def _exr_bytes(rng, ctx, folder):
    good = ctx.target().read_bytes()
    what = rng.choice(["truncated", "truncated", "empty", "PNG", "random bytes",
                       "EXR magic + garbage", "flipped bytes", "flipped bytes", "doubled",
                       "a folder", "/dev/null", "missing", "fifo", "a layout JSON",
                       "300-character name", "empty name"])
    expected, target = "refuse", "target.exr"
    if what == "truncated":
        k = rng.choice([4, 8, 100, len(good) // 2, len(good) - 1, rng.randrange(len(good))])
        _write(folder, target, good[:k])
        what = f"truncated at {k} of {len(good)}"
    elif what == "empty":
        _write(folder, target, b"")
    elif what == "PNG":
        _write(folder, target, b"\x89PNG\r\n\x1a\n" + bytes(100))
    elif what == "random bytes":
        _write(folder, target, bytes(rng.randrange(256) for _ in range(4096)))
    elif what == "EXR magic + garbage":
        _write(folder, target, b"\x76\x2f\x31\x01" + bytes(rng.randrange(256) for _ in range(2000)))
    elif what == "flipped bytes":
        data = bytearray(good)
        for _ in range(rng.randint(1, 8)):
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        _write(folder, target, bytes(data))
        expected = "either"
    elif what == "doubled":
        _write(folder, target, good + good)
        expected = "either"
    elif what == "a folder":
        (folder / target).mkdir()
    elif what == "/dev/null":
        target = "/dev/null"
    elif what == "missing":
        target = "missing.exr"
    elif what == "fifo":
        os.mkfifo(folder / target)
    elif what == "300-character name":
        target = "x" * 296 + ".exr"
    elif what == "empty name":
        target = ""
    else:
        _write(folder, target, json.dumps(ctx.layout_doc))
    return _refine_case("exr_bytes", target, expected, what)


# ------------------------------------------------------------------------------ flags
def _base(command: str, ctx: Context) -> tuple[str, list[str], list[str]]:
    """A valid, quick invocation of ``command`` (flags appended later override its own)."""
    g, lay = str(ctx.graph), str(ctx.layout)
    if command == "sample":
        return "pipeline", ["sample", g, "-n", "1", "--out", "out"], \
            ["out/layout_000.json", "out/sheet.png"]
    if command == "generate":
        return "pipeline", ["generate", "--graph", g, "-n", "1", "--out", "out"], \
            ["out/layout_000.json", "out/sheet.png"]
    if command == "render":
        return "pipeline", ["render", lay, "-o", "out.exr", "--resolution", "16", "--spp", "1"], \
            ["out.exr", "out_depth.png", "out_semantics.png"]
    if command == "export":
        return "pipeline", ["export", lay, "--glb", "out.glb", "--xml", "outx/room.xml"], \
            ["out.glb", "outx/room.xml"]
    if command == "relations":
        return "pipeline", ["relations", lay, "--sample"], []
    if command == "plot":
        return "pipeline", ["plot", lay, "-o", "out.png"], ["out.png"]
    if command == "evaluate":
        return "pipeline", ["evaluate", "--layouts", str(ctx.assets / "evalL"), "--graphs",
                            str(ctx.assets / "evalG"), "--n", "1", "--samples", "2",
                            "--ckl-reference", str(ctx.assets / "evalL"), "--quiet", "--out",
                            "out"], ["out/results.md", "out/results.json"]
    if command == "refine":
        return "refine", [str(ctx.target()), *TINY_REFINE, "--out", "out"], \
            [f"out/{f}" for f in REFINE_FILES]
    raise ValueError(command)


def _eval_dirs(ctx: Context) -> None:
    for sub, src in (("evalL", ctx.layout), ("evalG", ctx.index_graph())):
        (ctx.assets / sub).mkdir(exist_ok=True)
        if not (ctx.assets / sub / "a.json").exists():
            shutil.copyfile(src, ctx.assets / sub / "a.json")


FLAG_CASES = [  # (flag, values, commands, expected)
    ("--seed", ["-1", str(2**32), str(2**64), str(-2**63), "abc", "1e3", "", "0x10"],
     ("sample", "generate", "render", "refine", "relations", "evaluate"), "refuse"),
    ("--resolution", ["0", "-1", "4097", "100000", str(2**64)], ("render", "refine", "export"),
     "refuse"),
    ("--spp", ["0", "-1", "65537", "1e9", str(10**9)], ("render", "refine", "export"), "refuse"),
    ("--variant", ["scalar_rgb", "llvm_mono", "foo", "", "llvm_ad_spectral", "nope_ad_rgb",
                   "llvm_ad_rgb_polarized"], ("render", "refine"), "refuse"),
    ("--variant", ["cuda_ad_rgb"], ("render", "refine"), "either"),
    ("-n", ["0", "-1", "1001", str(10**20)], ("sample", "generate"), "refuse"),
    ("--steps", ["0", "-1", "100001"], ("refine",), "refuse"),
    ("--attempts", ["0", "1001"], ("refine",), "refuse"),
    ("--threads", ["0", "257", "-1"], ("refine",), "refuse"),
    ("--device", ["foo", "cuda:99", "meta", "", "cuda:x"], ("sample", "refine"), "refuse"),
    ("--device", ["cpu:0", "cuda"], ("sample", "refine"), "either"),
    ("--ncols", ["0", "-1"], ("plot",), "refuse"),
    ("--partners", ["-1"], ("relations",), "refuse"),
    ("--on-tolerance", ["nan", "-1", "inf"], ("relations",), "refuse"),
    ("--touch-margin", ["nan", "-1"], ("relations",), "refuse"),
    ("--room-size", ["nan 3 2.7", "-1 3 2.7", "1e9 3 2.7", "0 0 0", "inf 3 3"],
     ("sample", "generate"), "refuse"),
    ("--n", ["0", "-1"], ("evaluate",), "refuse"),
    ("--samples", ["1", "0"], ("evaluate",), "refuse"),
    ("--diversity-graphs", ["0", "-1"], ("evaluate",), "refuse"),
    ("--checkpoint", ["garbage", "missing.pt", "adir", "/dev/null"], ("sample", "refine"),
     "refuse"),
]
PRODUCT_CASES = [("render", ["--resolution", "4096", "--spp", "64"]),
                 ("refine", ["--resolution", "2048", "--spp", "64"]),
                 ("render", ["--resolution", "1024", "--spp", "65536"])]


@kind("flag_range")
def _flag_range(rng, ctx, folder):
    if rng.random() < 0.06:
        command, extra = rng.choice(PRODUCT_CASES)
        program, args, promised = _base(command, ctx)
        return Case("flag_range", program, args + extra, "refuse",
                    f"{command} {' '.join(extra)}", promised)
    # evaluate takes 15 s when it gets past its flags: rarely
    weights = [0.35 if cmds == ("evaluate",) else 1.0 for _, _, cmds, _ in FLAG_CASES]
    flag, values, commands, expected = rng.choices(FLAG_CASES, weights)[0]
    value = rng.choice(values)
    others = [c for c in commands if c != "evaluate"]
    command = rng.choice(commands if not others or rng.random() < 0.15 else others)
    if command == "evaluate":
        _eval_dirs(ctx)
    if flag == "--checkpoint":
        if value == "garbage":
            _write(folder, "garbage", bytes(rng.randrange(256) for _ in range(1000)))
        elif value == "adir":
            (folder / "adir").mkdir()
    program, args, promised = _base(command, ctx)
    if command == "relations" and flag == "--seed" and rng.random() < 0.5:
        args = [a for a in args if a != "--sample"]  # --seed without --sample: still checked
    extra = [flag, *value.split()] if flag == "--room-size" else [flag, value]
    return Case("flag_range", program, args + extra, expected, f"{command} {flag} {value!r}",
                promised)


@kind("flag_unknown")
def _flag_unknown(rng, ctx, folder):
    command = rng.choice(["sample", "generate", "render", "relations", "plot", "export",
                          "refine", "evaluate"])
    program, args, promised = _base(command, ctx) if command not in ("refine", "evaluate") else (
        ("refine", ["missing.exr", "--out", "out"], []) if command == "refine" else
        ("pipeline", ["evaluate", "--layouts", "L", "--out", "out"], []))
    what = rng.choice(["--bogus", "--seed (no value)", "no arguments", "-n 1.5",
                       "--resolution 16.0", "a stray positional", "--prior magic"])
    if what == "--bogus":
        args = args + ["--bogus"]
    elif what == "--seed (no value)":
        args = args + ["--seed"]
    elif what == "no arguments":
        args = args[:1] if program == "pipeline" else ["--no-such"]
    elif what == "-n 1.5":
        args = args + ["-n", "1.5"] if command in ("sample", "generate") else args + ["--x"]
    elif what == "--resolution 16.0":
        args = args + ["--resolution", "16.0"]
    elif what == "a stray positional":
        args = args + ["stray.json"]
    else:
        args = args + ["--prior", "magic"]
    return Case("flag_unknown", program, args, "refuse", f"{command} {what}", promised)


# ---------------------------------------------------------------------------- outputs
def _retarget(promised: list[str], old: str, new: str) -> list[str]:
    """The promised files once the output ``old`` (a file or folder) is moved to ``new``: the
    file itself, the files in the folder, and the files named after the file's stem
    (``out.exr`` -> ``out_depth.png``)."""
    old_stem, new_stem = os.path.splitext(old)[0], os.path.splitext(new)[0]
    moved = []
    for p in promised:
        if p == old:
            moved.append(new)
        elif p.startswith(old + "/"):
            moved.append(new + p[len(old):])
        elif p.startswith(old_stem + "_"):
            moved.append(new_stem + p[len(old_stem):])
        else:
            moved.append(p)
    return moved


@kind("out_bad_path")
def _out_bad_path(rng, ctx, folder):
    command = rng.choice(["sample", "sample", "generate", "plot", "render", "export", "refine"])
    program, args, promised = _base(command, ctx)
    dir_flag = {"sample": "--out", "generate": "--out", "refine": "--out"}.get(command)
    file_flag = {"plot": "-o", "render": "-o", "export": "--glb"}.get(command)
    flag = dir_flag or file_flag
    ext = {"plot": ".png", "render": ".exr", "export": ".glb"}.get(command, "")
    default = f"out{ext}"
    what = rng.choice(["under a regular file", "is a regular file" if dir_flag else
                       "is a folder", "/dev/null", "/proc", "/sys", "read-only folder",
                       "300-character name", "non-empty folder" if dir_flag else "wrong suffix",
                       "new deep parents", "empty name", "the current folder" if dir_flag else
                       "is a folder"])
    expected, watch, replaces = "refuse", [], []
    if what == "under a regular file":
        _write(folder, "afile", "x")
        value = f"afile/out{ext}"
    elif what == "is a regular file":
        _write(folder, "afile", "x")
        value = "afile"
    elif what == "is a folder":
        (folder / f"adir{ext}").mkdir()
        value = f"adir{ext}"
    elif what == "/dev/null":
        value = "/dev/null"
        watch = ["/dev/.null.lock"]
    elif what == "/proc":
        value = f"/proc/sln-fuzz{ext}"
        watch = [value]
    elif what == "/sys":
        value = f"/sys/sln-fuzz/out{ext}"
        watch = ["/sys/sln-fuzz"]
    elif what == "read-only folder":
        (folder / "ro").mkdir()
        os.chmod(folder / "ro", 0o555)
        value = f"ro/out{ext}"
        if os.geteuid() == 0:  # root writes there anyway
            expected = "either"
            what += " (root: writable)"
    elif what == "300-character name":
        value = "x" * 300 + ext
    elif what == "empty name":
        value = ""
    elif what == "the current folder":  # holding a file that must survive
        _write(folder, "keep.txt", "x")
        value = "."
        if command == "refine":  # refine merges its files into --out
            expected = "either"
        elif rng.random() < 0.5:
            args = args + ["--overwrite"]
            what += " with --overwrite"
    elif what == "non-empty folder":
        _write(folder, "full/keep.txt", "x")
        value = "full"
        if command == "refine":
            expected = "either"
            what += " (refine)"
        elif rng.random() < 0.3:
            args = args + ["--overwrite"]
            expected = "accept"
            what += " with --overwrite"
            replaces = ["full"]
    elif what == "wrong suffix":
        value = "out.txt" if command != "render" else "out.png"
        expected = "either" if command != "render" else "refuse"
    else:
        value = f"a/b/c/out{ext}"
        expected = "accept"
    if expected != "refuse":
        promised = _retarget(promised, default, value)
    return Case("out_bad_path", program, args + [flag, value], expected,
                f"{command} {flag} {what}", promised, watch, replaces)


# ------------------------------------------------------------------------ valid borderline
@kind("valid_graph")
def _valid_graph(rng, ctx, folder):
    what = rng.choices(["seed 2^32-1", "seed 0", "1-object graph", "200-object graph",
                        "word form with attributes", "text", "index form", "prior zero"],
                       [3, 1, 3, 0.6, 2, 2, 2, 1])[0]
    g = str(ctx.graph)
    extra: list[str] = []
    if what == "seed 2^32-1":
        extra = ["--seed", str(SEED_MAX)]
    elif what == "1-object graph":
        g = _write(folder, "graph.json", json.dumps({"objects": ["double_bed"],
                                                     "relations": []}))
    elif what == "200-object graph":
        g = _write(folder, "graph.json", json.dumps(index_graph(["nightstand"] * MAX_OBJECTS,
                                                                [])))
    elif what == "word form with attributes":
        g = _write(folder, "graph.json", json.dumps(
            {"objects": ["large double_bed", "tall nightstand:1", "short nightstand:2",
                         "tall wardrobe"],
             "relations": [["nightstand:1", "right touching", "double_bed"],
                           ["nightstand:2", "left touching", "double_bed"],
                           ["wardrobe", "left of", "double_bed"]]}))
    elif what == "index form":
        g = str(ctx.index_graph())
    elif what == "prior zero":
        extra = ["--prior", "zero"]
    if what == "text":
        return Case("valid_graph", "pipeline",
                    ["generate", "--text", "A double bed with a nightstand on each side. A lamp "
                     "is on each nightstand.", "-n", "1", "--out", "out"], "accept", what,
                    ["out/layout_000.json", "out/graph.json", "out/sheet.png"])
    program, args, promised = graph_command(rng, g)
    return Case("valid_graph", program, args + extra, "accept", what, promised)


@kind("valid_layout")
def _valid_layout(rng, ctx, folder):
    what = rng.choices(["shipped layout", "1-object layout", "render 1 px", "render seed 2^32-1",
                        "relations --sample seed 2^32-1", "plot two layouts", "export no walls",
                        "evaluate"], [3, 2, 1, 1, 1, 1, 1, 0.5])[0]
    lay = str(ctx.layout)
    if what == "1-object layout":
        lay = _write(folder, "layout.json", json.dumps(one_object_layout()))
    if what in ("shipped layout", "1-object layout"):
        program, args, promised = layout_command(rng, lay, folder, ctx, evaluate=False)
    elif what == "render 1 px":
        program, args, promised = "pipeline", ["render", lay, "-o", "out.exr", "--resolution",
                                               "1", "--spp", "1"], ["out.exr"]
    elif what == "render seed 2^32-1":
        program, args, promised = _base("render", ctx)
        args = args + ["--seed", str(SEED_MAX)]
    elif what == "relations --sample seed 2^32-1":
        program, args, promised = "pipeline", ["relations", lay, "--sample", "--seed",
                                               str(SEED_MAX)], []
    elif what == "plot two layouts":
        program, args, promised = "pipeline", ["plot", lay, lay, "--ncols", "1", "-o",
                                               "out.png"], ["out.png"]
    elif what == "export no walls":
        program, args, promised = _base("export", ctx)
        args = args + ["--no-walls"]
    else:
        _eval_dirs(ctx)
        program, args, promised = _base("evaluate", ctx)
    return Case("valid_layout", program, args, "accept", what, promised)


@kind("valid_refine")
def _valid_refine(rng, ctx, folder):
    what = rng.choice(["seed 2^32-1", "seed 0", "1-object target", "--graph of the target",
                       "resolution 8", "no instance channel", "--repair-relations"])
    target = str(ctx.target("one" if what == "1-object target" else "bedroom"))
    extra: list[str] = []
    if what == "seed 2^32-1":
        extra = ["--seed", str(SEED_MAX)]
    elif what == "--graph of the target":
        extra = ["--graph", str(ctx.index_graph())]
    elif what == "resolution 8":
        extra = ["--resolution", "8"]
    elif what == "no instance channel":
        header, ch = ctx.exr_parts()
        del ch["instance"]
        target = _write_exr(folder, header, ch) or target
    elif what == "--repair-relations":
        extra = ["--repair-relations"]
    return _refine_case("valid_refine", target, "accept", what, extra)


# ================================================================================= running
def generate_cases(n: int, seed: int, root: Path, ctx: Context,
                   kinds: tuple[str, ...] | None = None) -> list[Case]:
    """Make the ``n`` cases (their input files under ``root/cases/NNNN``): the kinds in turn,
    each case's variant drawn from ``random.Random(f"{seed}:{index}")``."""
    names = list(kinds) if kinds else list(KINDS)
    unknown = [k for k in names if k not in KINDS]
    if unknown:
        raise SystemExit(f"unknown kind(s) {unknown}; known: {sorted(KINDS)}")
    cases = []
    for i in range(n):
        folder = root / "cases" / f"{i:04d}"
        if folder.exists():
            _rmtree(folder)
        folder.mkdir(parents=True)
        rng = random.Random(f"{seed}:{i}")
        case = KINDS[names[i % len(names)]](rng, ctx, folder)
        case.index, case.folder = i, str(folder)
        cases.append(case)
    return cases


def _rmtree(path: Path) -> None:
    for p in [path, *path.rglob("*")]:
        try:
            if p.is_dir() and not p.is_symlink():
                os.chmod(p, 0o755)
        except OSError:
            pass
    shutil.rmtree(path, ignore_errors=True)


def command_line(case: Case, python: str) -> list[str]:
    if case.program == "refine":
        return [python, str(RUN_REFINE), *case.args]
    return [python, "-m", "pipeline", *case.args]


def _snapshot(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def is_argparse_usage(lines: list[str]) -> bool:
    """argparse's refusal: ``usage: ...`` lines, then ``PROG: error: ...``."""
    return bool(lines) and lines[0].startswith("usage: ") and \
        ": error: " in lines[-1] and not lines[-1].startswith(" ")


def classify(expected: str, rc: int | None, stderr: str, leftovers: list[str],
             missing: list[str], deleted: list[str] = (), seconds: float = 0.0) -> str:
    """The outcome of one run (see the module docstring); ``rc`` None: timed out."""
    if deleted:
        return "deleted_files"
    if "Traceback (most recent call last)" in stderr:
        return "traceback"
    if rc is None:
        return "timeout"
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    if rc == 0:
        if expected == "refuse":
            return "accepted_should_refuse"
        if missing:
            return "missing_files"
        return "accepted_ok" if expected == "accept" else "accepted_either"
    if rc != 2:
        return "bad_exit"
    if leftovers:
        return "partial_output"
    clean = (len(lines) == 1 and lines[0].startswith("error: ")) or is_argparse_usage(lines)
    if not clean:
        return "multi_line"
    if expected == "accept":
        return "refused_valid"
    return "slow_refusal" if seconds > SLOW_REFUSAL_S else "refused_clean"


def run_case(case: Case, python: str, timeout: float) -> dict:
    folder = Path(case.folder)
    before = _snapshot(folder)
    watched_before = {w for w in case.watch if os.path.lexists(w)}
    argv = command_line(case, python)
    env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONDONTWRITEBYTECODE="1")
    t0 = time.perf_counter()
    proc = subprocess.Popen(["nice", "-n", "19", *argv], cwd=folder, env=env,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
        rc = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        rc = None
    seconds = time.perf_counter() - t0
    stderr = err.decode("utf-8", "replace")
    after = _snapshot(folder)
    new = sorted(after - before)
    new += [w for w in case.watch if os.path.lexists(w) and w not in watched_before]
    leftovers = new if rc != 0 else []
    missing = [p for p in case.promised if not (folder / p).exists()] if rc == 0 else []
    deleted = sorted(d for d in before - after if rc != 0 or not any(
        d == r or d.startswith(r + "/") for r in case.replaces))
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    outcome = classify(case.expected, rc, stderr, leftovers, missing, deleted, seconds)
    return {
        "index": case.index, "kind": case.kind, "note": case.note, "expected": case.expected,
        "command": "cd " + shlex.quote(str(folder)) + " && " + shlex.join(argv),
        "exit": rc, "seconds": round(seconds, 2), "stderr_lines": len(lines),
        "traceback": "Traceback (most recent call last)" in stderr,
        "stderr_first": (lines[0][:300] if lines else ""),
        "stderr_last": (lines[-1][:300] if lines else ""),
        "left_behind": leftovers[:10], "missing": missing, "deleted": deleted[:10],
        "outcome": outcome,
    }


def summarize(results: list[dict]) -> dict[str, dict[str, int]]:
    kinds: dict[str, dict[str, int]] = {}
    for r in results:
        row = kinds.setdefault(r["kind"], {"cases": 0, **{o: 0 for o in OUTCOMES}})
        row["cases"] += 1
        row[r["outcome"]] += 1
    total = {"cases": 0, **{o: 0 for o in OUTCOMES}}
    for row in kinds.values():
        for k, v in row.items():
            total[k] += v
    kinds["total"] = total
    return kinds


HEADINGS = {"refused_clean": "refused cleanly", "accepted_ok": "valid OK",
            "accepted_either": "mutant accepted", "accepted_should_refuse":
            "accepted, should refuse", "refused_valid": "valid refused",
            "slow_refusal": "slow refusal", "deleted_files": "deleted files",
            "traceback": "traceback", "multi_line": "multi-line error",
            "partial_output": "partial output", "missing_files": "missing files",
            "bad_exit": "other exit", "timeout": "timeout"}


def markdown(summary: dict[str, dict[str, int]], results: list[dict], meta: dict) -> str:
    cols = ["cases", *OUTCOMES]
    lines = [f"# CLI fuzz: {meta['cases']} cases, seed {meta['seed']}", "",
             f"{meta['seconds']:.0f} s in all ({meta['seconds'] / max(1, meta['cases']):.2f} s a "
             f"case), timeout {meta['timeout']} s, nice 19, one at a time; "
             f"{meta['bad']} case(s) went wrong.", "",
             "| kind | " + " | ".join(["cases"] + [HEADINGS[o] for o in OUTCOMES]) + " |",
             "|---|" + "---:|" * len(cols)]
    for name, row in summary.items():
        label = f"**{name}**" if name == "total" else name
        lines.append(f"| {label} | " + " | ".join(str(row[c]) for c in cols) + " |")
    bad = [r for r in results if r["outcome"] not in GOOD]
    if bad:
        lines += ["", "## Cases that went wrong", ""]
        for r in bad:
            lines.append(f"- `{r['index']:04d}` {r['kind']} ({r['note']}): **{r['outcome']}**, "
                         f"exit {r['exit']}, {r['stderr_lines']} stderr line(s); last: "
                         f"`{r['stderr_last'][:160]}`"
                         + (f"; left {r['left_behind']}" if r["left_behind"] else "")
                         + (f"; deleted {r['deleted']}" if r.get("deleted") else "")
                         + (f"; {r['seconds']} s" if r["outcome"] == "slow_refusal" else "")
                         + (f"; missing {r['missing']}" if r["missing"] else ""))
            lines.append(f"  `{r['command']}`")
    return "\n".join(lines) + "\n"


def run_fuzz(cases: int, seed: int, out: str | Path, *, kinds: tuple[str, ...] | None = None,
             timeout: float = 60.0, python: str = sys.executable, keep_all: bool = False,
             progress: bool = True) -> dict:
    """Generate and run the cases; write ``out/fuzz.md`` and ``out/fuzz.json``; return
    ``{"meta", "summary", "results"}``."""
    root = Path(out).absolute()
    root.mkdir(parents=True, exist_ok=True)
    ctx = Context(root, python)
    t0 = time.perf_counter()
    results = []
    made = generate_cases(cases, seed, root, ctx, kinds)
    for k, case in enumerate(made):
        r = run_case(case, python, timeout)
        results.append(r)
        if r["outcome"] in GOOD and not keep_all:
            _rmtree(Path(case.folder))
        if progress and (r["outcome"] not in GOOD):
            print(f"[{k + 1}/{len(made)}] {r['kind']} ({r['note']}): {r['outcome']}, exit "
                  f"{r['exit']}: {r['stderr_last'][:150]}", flush=True)
        elif progress and (k + 1) % 50 == 0:
            print(f"[{k + 1}/{len(made)}] {time.perf_counter() - t0:.0f} s", flush=True)
    summary = summarize(results)
    meta = {"cases": cases, "seed": seed, "kinds": list(kinds or KINDS), "timeout": timeout,
            "seconds": time.perf_counter() - t0, "python": python,
            "bad": sum(r["outcome"] not in GOOD for r in results)}
    md = markdown(summary, results, meta)
    (root / "fuzz.md").write_text(md)
    (root / "fuzz.json").write_text(json.dumps({"meta": meta, "summary": summary,
                                                "results": results}, indent=1) + "\n")
    if progress:
        print(md)
    return {"meta": meta, "summary": summary, "results": results}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.fuzz_cli",
                                description=__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=500, help="number of cases (500)")
    p.add_argument("--seed", type=int, default=0, help="seed of the generator (0)")
    p.add_argument("--out", required=True, help="folder for fuzz.md, fuzz.json and the cases")
    p.add_argument("--kinds", default=None,
                   help=f"comma-separated subset of: {', '.join(KINDS)}")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds a case (60)")
    p.add_argument("--keep-all", action="store_true", help="keep every case's folder")
    args = p.parse_args(argv)
    kinds = tuple(k.strip() for k in args.kinds.split(",")) if args.kinds else None
    res = run_fuzz(args.cases, args.seed, args.out, kinds=kinds, timeout=args.timeout,
                   keep_all=args.keep_all)
    return 1 if res["meta"]["bad"] else 0


if __name__ == "__main__":
    sys.exit(main())
