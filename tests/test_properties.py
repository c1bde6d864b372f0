"""Property-based tests of the input readers (issue 15): whatever a user hands us, a reader
either loads it or raises :class:`pipeline.errors.InputError` with a one-line message -- never
any other exception.

Readers: scene graphs (:meth:`SceneGraph.from_json`, :func:`load_scene_graph`), layouts
(:meth:`Layout.from_json`, :func:`load_layout`) and target EXRs (:func:`read_target`). Inputs:
valid ones (which must load, and round-trip), then mutations of them: wrong types, missing and
extra keys, unknown classes and predicates, out-of-range indices, NaN/inf and extreme numbers,
deep nesting, broken text; EXRs written by the project's writer with header attributes and
channels changed. Inputs of the kinds that broke before are kept as files in
``tests/fixtures/fuzz_corpus/`` (the large ones are made here, not committed).

Hypothesis runs derandomized (the same examples on every run) with few examples, so the file
takes well under a minute. Every case passes: the cases that once failed (an ``angle_bin``
beyond int64, integers beyond the float range, 100,000-deep documents in error messages, a
vocabulary entry that is not a list, array-valued header attributes) are kept as regressions.
"""
from __future__ import annotations

import copy
import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from conftest import require_module
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from pipeline.data.layout import Layout, load_layout
from pipeline.errors import InputError
from pipeline.graph import vocab
from pipeline.graph.scene_graph import SceneGraph, load_scene_graph

CORPUS = Path(__file__).resolve().parent / "fixtures" / "fuzz_corpus"
SETTINGS = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.data_too_large])
FEW = settings(SETTINGS, max_examples=25)

CLASSES = vocab.OBJECT_CLASSES[1:]  # not the room
PREDICATES = tuple(p for p in vocab.PREDICATES if p != vocab.IN_ROOM)
INT64 = (-2**63, 2**63 - 1)


def check_reader(read, arg):
    """``read(arg)`` loads, or raises InputError with a one-line message; returns the result or
    None. Any other exception propagates (the test fails with it)."""
    try:
        return read(arg)
    except InputError as exc:
        message = str(exc)
        assert message and "\n" not in message, f"InputError message is not one line: {message!r}"
        return None


_TMP = tempfile.TemporaryDirectory(prefix="sln-properties-")


def as_file(text: str | bytes, name: str = "input.json") -> Path:
    path = Path(_TMP.name) / name
    if isinstance(text, str):
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
    else:
        path.write_bytes(text)
    return path


# ======================================================================== valid documents
@st.composite
def valid_layouts(draw, max_objects: int = 6) -> dict:
    """A valid layout JSON: boxes far enough from the walls to fit at any rotation."""
    room = [draw(st.floats(2.0, 9.0)), draw(st.floats(2.0, 9.0)), draw(st.floats(2.2, 3.5))]
    objects = []
    for _ in range(draw(st.integers(1, max_objects))):
        size = [draw(st.floats(0.05, 0.9)) for _ in range(3)]
        r = math.hypot(size[0], size[1]) / 2 + 1e-3
        cx, cy = draw(st.floats(r, room[0] - r)), draw(st.floats(r, room[1] - r))
        z0 = draw(st.floats(0.0, room[2] - size[2]))
        box = [cx - size[0] / 2, cy - size[1] / 2, z0, cx + size[0] / 2, cy + size[1] / 2,
               z0 + size[2]]
        obj = {"class": draw(st.sampled_from(CLASSES)), "box": box,
               "angle_bin": draw(st.integers(0, vocab.NUM_ANGLE_BINS - 1))}
        if draw(st.booleans()):
            obj["attribute"] = draw(st.sampled_from(vocab.ATTRIBUTES))
        objects.append(obj)
    doc = {"format": "sln-layout/1", "room": {"size": room}, "objects": objects}
    return doc


@st.composite
def valid_graphs(draw) -> dict:
    """A valid scene graph JSON (index form, or word form with tagged names): the relations
    of a random layout (:func:`valid_layouts`), so they never contradict each other."""
    from pipeline.data.relations import relation_matrix

    layout = Layout.from_json(draw(valid_layouts(max_objects=7)))
    n = layout.num_objects
    attrs = draw(st.lists(st.sampled_from(vocab.ATTRIBUTES), min_size=n, max_size=n))
    triples = []
    if n > 1:
        m = relation_matrix(layout.boxes, layout.angle_bins)
        pairs = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)),
                              max_size=10))
        triples = list(dict.fromkeys((s, vocab.PREDICATES[m[s, o]], o) for s, o in pairs
                                     if s != o and m[s, o] > 0))
    classes = layout.classes
    if draw(st.booleans()):
        objects = [{"class": c, "attribute": a} for c, a in zip(classes, attrs)]
        doc = {"format": "sln-scene-graph/1", "objects": objects,
               "relations": [[s, p, o] for s, p, o in triples]}
        if draw(st.booleans()):
            doc.pop("format")
        return doc
    names = [f"{c}:{i}" if a == "none" else f"{a} {c}:{i}"
             for i, (c, a) in enumerate(zip(classes, attrs))]
    tag = [f"{c}:{i}" for i, c in enumerate(classes)]
    return {"objects": names, "relations": [[tag[s], p, tag[o]] for s, p, o in triples]}


@SETTINGS
@given(valid_graphs())
def test_valid_scene_graphs_load_and_round_trip(doc):
    graph = SceneGraph.from_json(doc)
    assert SceneGraph.from_json(graph.to_json()) == graph
    assert load_scene_graph(as_file(json.dumps(doc))) == graph
    assert graph.num_objects == len(doc["objects"])
    assert len(graph.relations) == len(doc["relations"])


@SETTINGS
@given(valid_layouts())
def test_valid_layouts_load_and_round_trip(doc):
    layout = Layout.from_json(doc)
    assert Layout.from_json(layout.to_json()).classes == layout.classes
    np.testing.assert_allclose(Layout.from_json(layout.to_json()).boxes, layout.boxes, atol=1e-6)
    assert load_layout(as_file(json.dumps(doc))).classes == layout.classes


# ============================================================================= mutations
def json_values(max_int=INT64):
    """Any JSON value (NaN and inf included), small and shallow."""
    leaves = (st.none() | st.booleans() | st.integers(*max_int)
              | st.floats(allow_nan=True, allow_infinity=True)
              | st.text(max_size=8)
              | st.sampled_from(CLASSES + PREDICATES + vocab.ATTRIBUTES
                                + ("__room__", vocab.IN_ROOM, "sofa_bed", "on top of", "")))
    return st.recursive(leaves, lambda inner: st.lists(inner, max_size=3)
                        | st.dictionaries(st.text(max_size=6), inner, max_size=3), max_leaves=6)


SPECIAL_NUMBERS = st.sampled_from([
    float("nan"), float("inf"), float("-inf"), -0.0, 0, -1, 1e308, -1e308, 5e-324, 1.5,
    2**31, 2**53 + 1, 2**63 - 1, -2**63, 10**18, 24, 23, -24, True, False])


from bench.fuzz_cli import _get, _paths  # noqa: E402  (one JSON walker for both suites)


def _nested(value, depth: int):
    for _ in range(depth):
        value = [value]
    return value


OPS = ("replace", "number", "name", "index", "delete", "insert", "wrap", "nest", "duplicate")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


@st.composite
def mutated(draw, base, values=None, max_depth: int = 60, ops=OPS, where=None):
    """``base`` (a strategy of JSON documents) with 1-3 random edits at random places (places
    whose value passes ``where``, when given and there are such)."""
    doc = copy.deepcopy(draw(base))
    values = values if values is not None else json_values()
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(doc))
        if where is not None:
            paths = [p for p in paths if p and where(_get(doc, p))] or paths
        path = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(ops))
        new = None
        if op == "replace":
            new = draw(values)
        elif op == "number":
            new = draw(SPECIAL_NUMBERS)
        elif op == "name":
            new = draw(st.sampled_from(CLASSES + PREDICATES + ("__room__", vocab.IN_ROOM, "bed",
                                                                "double bed", "Nightstand")))
        elif op == "index":
            new = draw(st.integers(-3, 12))
        elif op == "wrap":
            new = draw(st.sampled_from([[_get(doc, path)], {"value": _get(doc, path)}]))
        elif op == "nest":
            new = _nested(_get(doc, path), draw(st.integers(2, max_depth)))
        if not path:  # the document itself
            if new is not None or op in ("delete", "insert", "duplicate"):
                doc = new if new is not None else draw(values)
            continue
        parent, key = _get(doc, path[:-1]), path[-1]
        if op == "delete":
            del parent[key]
        elif op == "insert":
            if isinstance(parent, dict):
                parent[draw(st.sampled_from(["format", "objects", "relations", "room", "box",
                                             "class", "attribute", "angle_bin", "extra"]))] = \
                    draw(values)
            else:
                parent.insert(key, draw(values))
        elif op == "duplicate":
            if isinstance(parent, list):
                parent.insert(key, copy.deepcopy(parent[key]))
        else:
            parent[key] = new
    return doc


def _dump(doc) -> str:
    return json.dumps(doc, allow_nan=True)  # NaN / Infinity literals, which json.loads reads


def _check_graph_doc(doc) -> None:
    check_reader(SceneGraph.from_json, doc)
    check_reader(load_scene_graph, as_file(_dump(doc)))


def _check_layout_doc(doc) -> None:
    check_reader(Layout.from_json, doc)
    check_reader(load_layout, as_file(_dump(doc)))


@SETTINGS
@given(mutated(valid_graphs()))
def test_mutated_scene_graphs_load_or_raise_input_error(doc):
    _check_graph_doc(doc)


@SETTINGS
@given(mutated(valid_layouts()))
def test_mutated_layouts_load_or_raise_input_error(doc):
    _check_layout_doc(doc)


@SETTINGS
@given(st.one_of(json_values(), mutated(st.just({"objects": [], "relations": []}))))
def test_any_json_value_is_a_graph_or_an_input_error(doc):
    _check_graph_doc(doc)
    _check_layout_doc(doc)


@st.composite
def broken_text(draw, base):
    """The JSON text of a valid document, cut, spliced or re-encoded."""
    text = json.dumps(draw(base))
    op = draw(st.sampled_from(["truncate", "delete", "insert", "splice", "bom", "utf16",
                               "latin1", "nul", "control"]))
    k = draw(st.integers(0, len(text)))
    if op == "truncate":
        return text[:k]
    if op == "delete":
        return text[:k] + text[k + draw(st.integers(1, 5)):]
    if op == "insert":
        return text[:k] + draw(st.sampled_from(list('{}[],:"\\') + ["NaN", "-", "1e999", "\x00",
                                                                      "\ud800", "//"])) + text[k:]
    if op == "splice":
        j = draw(st.integers(0, len(text)))
        return text[:k] + text[j:]
    if op == "bom":
        return "\ufeff" + text
    if op == "utf16":
        return text.encode("utf-16")
    if op == "latin1":
        return text.replace("}", "\u00e9}").encode("latin-1")
    if op == "nul":
        return text.encode() + b"\x00"
    return text[:k] + "\x07" + text[k:]


@SETTINGS
@given(st.one_of(broken_text(valid_graphs()), broken_text(valid_layouts())))
def test_broken_json_text_raises_input_error_or_loads(text):
    path = as_file(text)
    check_reader(load_scene_graph, path)
    check_reader(load_layout, path)


# ---------------------------------------------------------- the kinds that broke before
HUGE_INTS = st.one_of(st.integers(2**63, 2**64 + 1), st.integers(-2**64, -2**63 - 1),
                      st.sampled_from([2**63, 10**19, 10**30, 10**309, -10**309, 10**400]))


@FEW
@given(mutated(valid_layouts(), values=HUGE_INTS, ops=("replace",), where=_is_number))
def test_layout_files_with_huge_integers_raise_input_error(doc):
    check_reader(load_layout, as_file(_dump(doc)))


@st.composite
def layouts_with_a_huge_angle_bin(draw):
    doc = draw(valid_layouts())
    obj = draw(st.sampled_from(doc["objects"]))
    obj["angle_bin"] = draw(st.integers(2**63, 10**20 - 1) | st.integers(-10**19, -2**63 - 1))
    return doc


@FEW
@given(layouts_with_a_huge_angle_bin())
def test_layout_files_with_an_angle_bin_beyond_int64_raise_input_error(doc):
    check_reader(load_layout, as_file(_dump(doc)))


@FEW
@given(mutated(valid_layouts(), values=HUGE_INTS, ops=("replace",), where=_is_number))
def test_layout_objects_with_huge_integers_raise_input_error(doc):
    check_reader(Layout.from_json, doc)


@FEW
@given(mutated(valid_graphs(), values=HUGE_INTS, ops=("replace", "insert"), where=_is_number))
def test_graphs_with_huge_integers_raise_input_error(doc):
    _check_graph_doc(doc)


@st.composite
def deeply_nested_text(draw, base):
    """A valid document with one value replaced by 1,000..5,000 nested arrays (as text: the
    standard encoder itself refuses such depths)."""
    doc = draw(base)
    path = draw(st.sampled_from([p for p in _paths(doc) if p]))
    _get(doc, path[:-1])[path[-1]] = "__deep__"
    depth = draw(st.integers(1000, 5000))
    return _dump(doc).replace('"__deep__"', "[" * depth + "0" + "]" * depth, 1)


@FEW
@given(st.one_of(deeply_nested_text(valid_graphs()), deeply_nested_text(valid_layouts())))
def test_deeply_nested_json_files_raise_input_error(text):
    path = as_file(text)
    check_reader(load_scene_graph, path)
    check_reader(load_layout, path)


# =================================================================================== EXR
OpenEXR = require_module("OpenEXR")
_BOOKKEEPING = ("channels", "dataWindow", "displayWindow", "lineOrder", "pixelAspectRatio",
                "screenWindowCenter", "screenWindowWidth")


def _good_target_bytes() -> bytes:
    from pipeline.render.camera import Camera
    from pipeline.render.exr import TargetImage, write_target
    from pipeline.data.layout import LayoutObject
    from pipeline.graph.scene_graph import GraphObject

    layout = Layout((4.0, 3.6, 2.7), (
        LayoutObject("double_bed", (1.2, 1.5, 0.0, 2.8, 3.6, 1.05), 0),
        LayoutObject("nightstand", (0.65, 3.0, 0.0, 1.15, 3.4, 0.55), 1, "tall")))
    graph = SceneGraph((GraphObject("double_bed"), GraphObject("nightstand", "tall")),
                       ((1, "left touching", 0),))
    rng = np.random.default_rng(3)
    h, w = 5, 7
    labels = rng.choice([0, vocab.CLASS_INDEX["double_bed"], vocab.CLASS_INDEX["nightstand"]],
                        (h, w))
    target = TargetImage(rng.uniform(0.5, 5.0, (h, w)).astype(np.float32), labels,
                         rng.integers(0, 3, (h, w)), Camera.for_room(layout.room_size, w, height=h),
                         vocab.vocabulary_dict(), graph, layout.room_size, layout)
    return write_target(Path(_TMP.name) / "good.exr", target).read_bytes()


_GOOD = _good_target_bytes()


def good_parts():
    """(header, channels) of the good target, fresh copies, as OpenEXR reads them."""
    path = as_file(_GOOD, "good-copy.exr")
    with OpenEXR.File(str(path), separate_channels=True) as f:
        header = {k: v for k, v in f.header().items() if k not in _BOOKKEEPING}
        return header, {k: c.pixels.copy() for k, c in f.channels().items()}


def read_mutated(header, channels, name="mutated.exr") -> None:
    """Write (rejecting what the OpenEXR writer itself refuses) and read back."""
    from pipeline.render.exr import read_target

    path = Path(_TMP.name) / name
    try:
        with OpenEXR.File(header, channels) as f:
            f.write(str(path))
    except Exception:
        assume(False)
    check_reader(read_target, path)


def test_the_good_target_loads():
    from pipeline.render.exr import read_target

    header, channels = good_parts()
    read_mutated(header, channels)
    assert read_target(Path(_TMP.name) / "mutated.exr").graph.num_objects == 2


CHANNEL_VALUES = st.sampled_from([np.nan, np.inf, -np.inf, -1.0, 0.0, 1e30, 65504.0, 7.0,
                                  25.0, 26.0, 3.0, 2**32 - 1])


@SETTINGS
@given(st.data())
def test_mutated_exr_channels_load_or_raise_input_error(data):
    header, ch = good_parts()
    for _ in range(data.draw(st.integers(1, 3))):
        name = data.draw(st.sampled_from(sorted(ch) + ["X"]))
        op = data.draw(st.sampled_from(["drop", "dtype", "fill", "pixel", "resize"]))
        if op == "drop" and name in ch:
            del ch[name]
        elif op == "dtype" and name in ch:
            dtype = data.draw(st.sampled_from([np.float16, np.float32, np.uint32]))
            with np.errstate(all="ignore"):
                ch[name] = np.nan_to_num(ch[name]).astype(dtype)
        elif op in ("fill", "pixel"):
            base = ch.get(name, np.zeros_like(ch["Z"]))
            value = data.draw(CHANNEL_VALUES)
            arr = base.copy()
            with np.errstate(all="ignore"):
                cast = np.array(value).astype(arr.dtype) if np.isfinite(value) or \
                    arr.dtype.kind == "f" else np.array(0, arr.dtype)
            if op == "fill":
                arr[...] = cast
            else:
                arr[data.draw(st.integers(0, arr.shape[0] - 1)),
                    data.draw(st.integers(0, arr.shape[1] - 1))] = cast
            ch[name] = arr
        elif op == "resize":
            h, w = data.draw(st.integers(1, 9)), data.draw(st.integers(1, 9))
            ch = {k: np.resize(v, (h, w)) for k, v in ch.items()}
    assume(ch)
    read_mutated(header, ch)


JSON_ATTRIBUTES = ("sln.camera", "sln.sceneGraph", "sln.layout")


@SETTINGS
@given(st.data())
def test_mutated_exr_json_attributes_load_or_raise_input_error(data):
    header, ch = good_parts()
    key = data.draw(st.sampled_from(JSON_ATTRIBUTES))
    doc = data.draw(mutated(st.just(json.loads(header[key]))))
    header[key] = _dump(doc)
    read_mutated(header, ch)


@FEW
@given(st.data())
def test_mutated_exr_vocabulary_raises_input_error(data):
    header, ch = good_parts()
    stored = json.loads(header["sln.vocabulary"])
    doc = data.draw(mutated(st.just(stored), ops=("replace", "number", "delete", "nest"),
                            where=lambda v: isinstance(v, list)))
    header["sln.vocabulary"] = _dump(doc)
    read_mutated(header, ch)


def _attribute_values():
    floats = st.floats(allow_nan=True, allow_infinity=True, width=32)
    arrays = st.sampled_from([(2,), (3,), (3, 3), (4, 4)]).flatmap(
        lambda shape: st.tuples(st.sampled_from([np.float32, np.float64]),
                                st.lists(floats, min_size=int(np.prod(shape)),
                                         max_size=int(np.prod(shape)))).map(
            lambda t: np.array(t[1], dtype=t[0]).reshape(shape)))
    return st.one_of(st.text(max_size=20), st.integers(-2**31, 2**31 - 1), floats, arrays,
                     st.sampled_from(["{}", "[]", "null", "sln-target/1", "NaN"]))


@SETTINGS
@given(st.data())
def test_exr_header_attributes_of_any_type_load_or_raise_input_error(data):
    header, ch = good_parts()
    keys = sorted(header)
    for _ in range(data.draw(st.integers(1, 2))):
        key = data.draw(st.sampled_from(keys))
        if data.draw(st.integers(0, 4)) == 0:
            header.pop(key, None)
        else:
            header[key] = data.draw(_attribute_values())
    read_mutated(header, ch)


# ============================================================== the regression corpus
def _corpus_reader(name: str):
    if name.startswith("graph_"):
        return load_scene_graph
    if name.startswith("layout_"):
        return load_layout
    raise AssertionError(f"corpus file {name} must start with graph_ or layout_")


def _corpus_cases():
    for path in sorted(CORPUS.glob("*.json")):
        yield pytest.param(path, id=path.name)


def test_the_corpus_is_there():
    assert len(list(CORPUS.glob("*.json"))) >= 20


@pytest.mark.parametrize("path", list(_corpus_cases()))
def test_corpus_file_raises_one_line_input_error(path):
    with pytest.raises(InputError) as info:
        _corpus_reader(path.name)(path)
    message = str(info.value)
    assert "\n" not in message and path.name in message


def _deep(levels: int) -> str:
    return "[" * levels + "]" * levels


def _two(index: str) -> str:
    return ('{"objects": [{"class": "double_bed"}, {"class": "nightstand"}], '
            f'"relations": [[{index}, "right touching", 0]]}}')


LARGE = {  # name -> (reader, text maker, must it fail); made here, too big (or deep) to commit
    "graph_deep_100000": (load_scene_graph, lambda: _deep(100_000), True),
    "layout_deep_100000": (load_layout, lambda: _deep(100_000), True),
    "graph_class_nested_100000": (
        load_scene_graph, lambda: '{"objects": [{"class": ' + _deep(100_000) + "}]}", True),
    "graph_index_5001_digits": (load_scene_graph, lambda: _two("1" + "0" * 5000), True),
    "graph_index_4000_digits": (load_scene_graph, lambda: _two("1" + "0" * 3999), True),
    "layout_number_5001_digits": (
        load_layout, lambda: '{"room": {"size": [4, 4, 2.6]}, "objects": [{"class": '
        '"double_bed", "box": [1, 1, 0, 2, 3, 1' + "0" * 5000 + "]}]}", True),
    "graph_200000_objects_last_unknown": (load_scene_graph, lambda: json.dumps(
        {"objects": [{"class": "double_bed"}] * 200_000 + [{"class": "sofa_bed"}]}), True),
    "graph_200000_relations_out_of_range": (load_scene_graph, lambda: json.dumps(
        {"objects": [{"class": "double_bed"}, {"class": "nightstand"}],
         "relations": [[1, "left of", 0]] + [[0, "on", k] for k in range(2, 200_002)]}), True),
    "layout_200000_objects_first_inverted": (load_layout, lambda: json.dumps(
        {"room": {"size": [4, 4, 2.6]},
         "objects": [{"class": "double_bed", "box": [2, 1, 0, 1, 3, 0.6]}]
         + [{"class": "double_bed", "box": [1, 1, 0, 2, 3, 0.6]}] * 200_000}), True),
    # valid but huge: loads, or is refused by a limit (one line either way)
    "graph_200000_objects_valid": (load_scene_graph, lambda: json.dumps(
        {"objects": [{"class": "double_bed"}] * 200_000}), False),
    "layout_100000_objects_valid": (load_layout, lambda: json.dumps(
        {"room": {"size": [4, 4, 2.6]},
         "objects": [{"class": "double_bed", "box": [1, 1, 0, 2, 3, 0.6]}] * 100_000}), False),
}


@pytest.mark.parametrize("name", list(LARGE))
def test_large_inputs_raise_one_line_input_error(name, tmp_path):
    read, make, must_fail = LARGE[name]
    path = tmp_path / f"{name}.json"
    path.write_text(make())
    if not must_fail:
        check_reader(read, path)
        return
    with pytest.raises(InputError) as info:
        read(path)
    message = str(info.value)
    assert "\n" not in message and len(message) < 2000, message[:300]


def _deep_value(levels: int = 100_000):
    value = 0
    for _ in range(levels):
        value = [value]
    return value


PYTHON_CASES = {  # name -> (reader, document maker); the Python API, no JSON text in between
    "graph_class_deep": (SceneGraph.from_json, lambda: {"objects": [{"class": _deep_value()}]}),
    "graph_object_deep": (SceneGraph.from_json, lambda: {"objects": [_deep_value()]}),
    "graph_relation_deep": (SceneGraph.from_json, lambda: {
        "objects": [{"class": "double_bed"}], "relations": [_deep_value()]}),
    "layout_class_deep": (Layout.from_json, lambda: {
        "room": {"size": [4, 4, 2.6]},
        "objects": [{"class": _deep_value(), "box": [1, 1, 0, 2, 3, 0.6]}]}),
    "layout_room_deep": (Layout.from_json, lambda: {"room": {"size": _deep_value()},
                                                    "objects": []}),
    "layout_angle_bin_2_pow_63": (Layout.from_json, lambda: {
        "room": {"size": [4, 4, 2.6]},
        "objects": [{"class": "double_bed", "box": [1, 1, 0, 2, 3, 0.6], "angle_bin": 2**63}]}),
    "layout_box_10_pow_400": (Layout.from_json, lambda: {
        "room": {"size": [4, 4, 2.6]},
        "objects": [{"class": "double_bed", "box": [10**400, 1, 0, 2, 3, 0.6]}]}),
}
@pytest.mark.parametrize("name", list(PYTHON_CASES))
def test_python_documents_raise_one_line_input_error(name):
    read, make = PYTHON_CASES[name]
    with pytest.raises(InputError) as info:
        read(make())
    assert "\n" not in str(info.value)


EXR_CASES = {  # name -> (header edit, what it raised before the hardening of issue 15, or None)
    "room_size_string": (lambda h: h.update({"sln.roomSize": "4 3.6 2.7"}), None),
    "room_size_matrix": (lambda h: h.update({"sln.roomSize": np.eye(3)}),
                         "a multi-line message (the array's repr)"),
    "world_to_camera_string": (lambda h: h.update({"worldToCamera": "identity"}), None),
    "format_vector": (lambda h: h.update({"sln.format": np.array([1.0, 2.0, 3.0])}),
                      "ValueError: the truth value of an array is ambiguous"),
    "vocabulary_classes_number": (
        lambda h: h.update({"sln.vocabulary": json.dumps(
            {**json.loads(h["sln.vocabulary"]), "object_classes": 5})}),
        "TypeError: 'int' object is not iterable"),
    "vocabulary_predicates_null": (
        lambda h: h.update({"sln.vocabulary": json.dumps(
            {**json.loads(h["sln.vocabulary"]), "predicates": None})}),
        "TypeError: 'NoneType' object is not iterable"),
    "camera_origin_huge_int": (
        lambda h: h.update({"sln.camera": json.dumps(
            {**json.loads(h["sln.camera"]), "origin": [10**400, 0, 0]})}), None),
    "graph_deep": (lambda h: h.update({"sln.sceneGraph": _deep(100_000)}), None),
    "graph_index_5001_digits": (
        lambda h: h.update({"sln.sceneGraph": _two("1" + "0" * 5000)}), None),
    "layout_box_huge_int": (
        lambda h: h.update({"sln.layout": json.dumps(
            {**json.loads(h["sln.layout"]), "objects": [
                {**o, "box": [10**400] * 6} for o in json.loads(h["sln.layout"])["objects"]]})}),
        None),
    "layout_angle_bin_huge_int": (
        lambda h: h.update({"sln.layout": json.dumps(
            {**json.loads(h["sln.layout"]), "objects": [
                {**o, "angle_bin": 10**30} for o in json.loads(h["sln.layout"])["objects"]]})}),
        None),
    "graph_null": (lambda h: h.update({"sln.sceneGraph": "null"}), None),
    "camera_fov_nan": (
        lambda h: h.update({"sln.camera": json.dumps(
            {**json.loads(h["sln.camera"]), "fov_deg": float("nan")})}), None),
    "camera_width_huge": (
        lambda h: h.update({"sln.camera": json.dumps(
            {**json.loads(h["sln.camera"]), "width": 10**30})}), None),
}


@pytest.mark.parametrize("name", list(EXR_CASES))
def test_exr_regression_cases_raise_one_line_input_error(name):
    from pipeline.render.exr import read_target

    header, ch = good_parts()
    EXR_CASES[name][0](header)
    path = Path(_TMP.name) / f"{name}.exr"
    with OpenEXR.File(header, ch) as f:
        f.write(str(path))
    with pytest.raises(InputError) as info:
        read_target(path)
    assert "\n" not in str(info.value)
