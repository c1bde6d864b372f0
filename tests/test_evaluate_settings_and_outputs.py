"""pipeline.apps.evaluate: hand-computed columns, validation boundaries, messages and defaults.

What tests/test_evaluate.py leaves open: every column of one scripted method on two hand-made
graphs (raw versus delivered proposals, first sample versus all samples, pooling over graphs),
the exemptions of the two collision measures, batching, the settings' defaults and the exact
one-line errors of the settings, the layouts folder, ``evaluate``, ``build_methods`` and
``write_results``, and the JSON written for NaN columns.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict

import numpy as np
import pytest

from pipeline.apps import evaluate
from pipeline.data.layout import Layout, LayoutObject, load_layout
from pipeline.errors import InputError
from pipeline.generator import baselines
from pipeline.generator.baselines import Proposals
from pipeline.graph.scene_graph import GraphObject, SceneGraph
from test_evaluate import rooms  # tests/ is on sys.path (rootdir conftest, no package)

# ------------------------------------------------------------------ a scripted method
# Room 4 x 4 x 3 m. A wardrobe W (1.0 x 0.6 m footprint, against the front wall) left of a
# desk D; the graph asks for exactly that. Normalized coordinates are metres / 4.
ROOM = (4.0, 4.0, 3.0)
W_REF = (0.0, 0.0, 0.0, 1.0, 0.6, 2.0)
D_REF = (2.0, 0.0, 0.0, 3.0, 0.6, 0.8)
REFERENCE = Layout(ROOM, (LayoutObject("wardrobe", W_REF), LayoutObject("desk", D_REF)))
GRAPH = SceneGraph((GraphObject("wardrobe"), GraphObject("desk")), ((0, "left of", 1),))


def _w(dx=0.0, dy=0.0):
    """The wardrobe moved by (dx, dy) metres, the desk where it is: (2, 6) boxes."""
    x0, y0, z0, x1, y1, z1 = W_REF
    return np.array([(x0 + dx, y0 + dy, z0, x1 + dx, y1 + dy, z1), D_REF])


# Bins of sample 0: both at yaw 0; of sample 1: the wardrobe turned 90 degrees (bin 6), which
# makes its footprint 0.6 x 1.0 m about the same centre.
BINS = np.array([[0, 0], [6, 0]])
# Graph 0. Raw: sample 0 slides W 3.4 m back to the back wall (centre (0.5, 3.7) against D's
# (2.5, 0.3): 120 degrees, "behind"-ish, so "left of" fails), sample 1 is the reference (turned,
# W's footprint reaches y = -0.2: out of the room). Delivered: sample 0 W 0.4 m back (still left
# of D), sample 1 W on top of D (turned: 0.6 x 0.6 x 0.8 m inside D, 60 % of D: a collision).
# Graph 1. Raw: sample 0 W 0.8 m back (still left of D), sample 1 the reference (turned, out).
# Delivered: sample 0 the reference, sample 1 W 0.8 m back.
SCRIPT = [
    {"raw": [_w(dy=3.4), _w()], "delivered": [_w(dy=0.4), _w(dx=2.0)]},
    {"raw": [_w(dy=0.8), _w()], "delivered": [_w(), _w(dy=0.8)]},
]


class _ScriptedMethod:
    """Proposes ``SCRIPT[g]`` for the g-th graph it is handed; records every call."""

    def __init__(self, name="Scripted"):
        self.name = name
        self.calls = []  # (number of graphs, n, seeds) per call
        self._next = 0

    def propose(self, graphs, references, n, seeds):
        self.calls.append((len(graphs), n, list(seeds)))
        out = []
        for graph, ref in zip(graphs, references):
            step = SCRIPT[self._next % len(SCRIPT)]
            self._next += 1
            out.append(Proposals.from_raw(ref.room_size, graph, np.stack(step["raw"]), BINS,
                                          np.stack(step["delivered"])))
        return out


def _scripted(settings=evaluate.EvaluationSettings(samples=2), **kwargs):
    method = _ScriptedMethod()
    res = evaluate.evaluate_methods([method], [GRAPH, GRAPH], [REFERENCE, REFERENCE],
                                    settings=settings, **kwargs)
    return method, res


def test_scripted_method_accuracy_uses_the_first_raw_and_the_first_delivered_proposal():
    _, res = _scripted()
    row = res.row("Scripted")
    # raw sample 0: "left of" fails in graph 0, holds in graph 1; all four room edges hold
    assert row.accuracy == 0.5
    assert row.accuracy_with_room == pytest.approx(5 / 6)  # (1 + 4) / (2 + 4)
    assert row.accuracy_room_assumed == pytest.approx(5 / 6)
    assert row.per_predicate == {"left of": (1, 2), "__in_room__": (4, 4)}
    # delivered sample 0 (at its own bins, yaw 0): everything holds
    d = row.delivered
    assert set(d) == {"accuracy", "accuracy_with_room", "l1", "std_position", "per_predicate"}
    assert d["accuracy"] == 1.0 and d["accuracy_with_room"] == 1.0
    assert d["per_predicate"] == {"left of": {"satisfied": 2, "total": 2},
                                  "__in_room__": {"satisfied": 4, "total": 4}}
    assert row.plausibility["raw"]["accuracy_by_size"] == {"2-4": 0.5}
    assert row.plausibility["delivered"]["accuracy_by_size"] == {"2-4": 1.0}


def test_scripted_method_l1_is_pooled_over_the_coordinates_of_every_graph():
    _, res = _scripted()
    row = res.row("Scripted")
    # raw sample 0: graph 0 moves 2 of 12 coordinates by 3.4 / 4, graph 1 by 0.8 / 4:
    # (2 * 0.85 + 2 * 0.2) / 24 = 2.1 / 24
    assert row.l1 == pytest.approx(2.1 / 24)
    # delivered sample 0: graph 0 moves 2 coordinates by 0.4 / 4, graph 1 is exact: 0.2 / 24
    assert row.delivered["l1"] == pytest.approx(0.2 / 24)


def test_scripted_method_std_columns_use_all_samples():
    _, res = _scripted()
    row = res.row("Scripted")
    # raw: W's centre moves 0.85 (graph 0) and 0.2 (graph 1) in y between the two samples:
    # population std 0.425 and 0.1 on one of three axes; D stays: (0.425 + 0.1) / 3 / 4 objects
    assert row.std_position == pytest.approx(0.525 / 12)
    assert row.std_size == pytest.approx(0.0, abs=1e-12)  # float rounding of hi - lo
    # W's bins 0 and 6: std 3 bins; circular: R = |1 + i| / 2, sqrt(-2 ln R) = sqrt(ln 2) rad
    assert row.std_rotation_bins == pytest.approx(1.5)
    assert row.std_rotation_circular == pytest.approx(
        2 * math.sqrt(math.log(2)) / (2 * math.pi / 24) / 4)
    # delivered: graph 0 W moves (0.5, 0.1) -> std (0.25, 0.05, 0); graph 1 0.2 in y -> 0.1
    assert row.delivered["std_position"] == pytest.approx((0.3 / 3 + 0.1 / 3) / 4)
    assert row.num_diversity_graphs == 2 and row.num_graphs == 2 and row.samples == 2


def test_scripted_method_collisions_on_delivered_and_out_of_room_on_raw_layouts():
    _, res = _scripted()
    row = res.row("Scripted")
    # delivered: one pair per proposal, 4 checked, W on D in graph 0 sample 1 only
    assert row.collision_rate == 0.25
    # raw: the turned reference wardrobe of sample 1 leaves the room, in both graphs: 2 of 8
    assert row.out_of_room_rate == 0.25
    p = row.plausibility
    assert set(p) == {"raw", "delivered"}
    assert p["raw"]["col_obj"] == 0.0 and p["raw"]["col_scene"] == 0.0
    assert p["delivered"]["col_obj"] == 0.25 and p["delivered"]["col_scene"] == 0.25
    assert p["raw"]["size_plausible"] is None  # no size ranges: column not measured
    assert res.graph_summary == {"mean_objects": 2.0, "mean_relations": 1.0,
                                 "total_relations": 2, "total_objects": 4}


def test_batches_of_graphs_get_their_own_seeds_and_score_alike():
    method, res = _scripted(evaluate.EvaluationSettings(samples=2, batch_graphs=1), seed=5)
    seeds = evaluate.method_seeds(5, "Scripted", 2)
    assert method.calls == [(1, 2, seeds[:1]), (1, 2, seeds[1:])]
    whole, res_whole = _scripted(seed=5)
    assert whole.calls == [(2, 2, seeds)]
    a, b = res.to_json()["rows"][0], res_whole.to_json()["rows"][0]
    a.pop("seconds"), b.pop("seconds")
    assert a == b


def test_seconds_and_the_progress_line():
    lines = []
    t0 = time.perf_counter()
    _, res = _scripted(log=lines.append)
    elapsed = time.perf_counter() - t0
    row = res.row("Scripted")
    assert 0.0 <= row.seconds <= elapsed
    assert lines == [f"Scripted: {row.seconds:.1f} s"]


def test_evaluate_methods_defaults_seed_zero_and_an_empty_source():
    method, res = _scripted()
    assert res.seed == 0 and res.source == "" and res.skipped == ()
    assert method.calls[0][2] == evaluate.method_seeds(0, "Scripted", 2)


# --------------------------------------------------------------- collision exemptions
STAND = (0.0, 0.0, 0.0, 0.5, 0.5, 0.5)
LAMP_ON = (0.1, 0.1, 0.5, 0.4, 0.4, 0.9)
LAMP_SUNK = np.array([STAND, (0.1, 0.1, 0.3, 0.4, 0.4, 0.7)])  # half the lamp in the stand


class _Fixed:
    def __init__(self, boxes):
        self.name, self.boxes = "Fixed", np.asarray(boxes, dtype=np.float64)

    def propose(self, graphs, references, n, seeds):
        return [Proposals.from_raw(r.room_size, g, np.stack([self.boxes] * n),
                                   np.zeros((n, len(self.boxes)), int), np.stack([self.boxes] * n))
                for g, r in zip(graphs, references)]


def _sunk_lamp(reference_lamp, relations):
    ref = Layout(ROOM, (LayoutObject("nightstand", STAND),
                        LayoutObject("table_lamp", reference_lamp)))
    graph = SceneGraph((GraphObject("nightstand"), GraphObject("table_lamp")), relations)
    res = evaluate.evaluate_methods([_Fixed(LAMP_SUNK)], [graph], [ref],
                                    settings=evaluate.EvaluationSettings(samples=2))
    return res.row("Fixed")


def test_a_pair_the_ground_truth_puts_on_is_exempt_from_both_collision_measures():
    row = _sunk_lamp(LAMP_ON, ())  # the graph does not say "on"; the ground truth does
    assert row.collision_rate == 0.0  # no eligible pair
    assert row.plausibility["delivered"]["col_obj"] == 0.0
    assert row.plausibility["raw"]["col_obj"] == 0.0


def test_a_pair_only_the_graph_puts_on_is_exempt_from_col_obj_only():
    row = _sunk_lamp((2.0, 2.0, 0.0, 2.3, 2.3, 0.4), ((1, "on", 0),))  # apart in the reference
    assert row.collision_rate == 1.0  # the ground truth's exemptions: the pair is eligible
    assert row.plausibility["delivered"]["col_obj"] == 0.0
    assert row.plausibility["delivered"]["col_scene"] == 0.0


def test_a_single_object_room_has_no_eligible_pair_and_collision_rate_zero():
    ref = Layout(ROOM, (LayoutObject("desk", D_REF),))
    graph = SceneGraph((GraphObject("desk"),), ())
    res = evaluate.evaluate_methods([baselines.GroundTruthLayouts()], [graph], [ref],
                                    settings=evaluate.EvaluationSettings(samples=2))
    row = res.row("Ground truth")
    assert row.collision_rate == 0.0 and row.out_of_room_rate == 0.0


def test_ground_truth_sizes_match_the_reference_sizes():
    """The size distance compares the proposals' sizes with the references' (extents, hi - lo)."""
    refs = rooms()
    settings = evaluate.EvaluationSettings(samples=2, size_ranges={})
    res = evaluate.evaluate_methods([baselines.GroundTruthLayouts()],
                                    evaluate.training_graphs(refs, 0), refs, settings=settings)
    row = res.row("Ground truth")
    for kind in ("raw", "delivered"):
        assert row.plausibility[kind]["size_distance"] == 0.0
        assert row.plausibility[kind]["size_plausible"] == 0.0  # no class has a range
    assert row.l1 == 0.0 and row.delivered["l1"] == 0.0


# ----------------------------------------------------------------- active dimensions
class _WithGenerator:
    def __init__(self, name, generator):
        self.name, self.generator = name, generator

    def propose(self, graphs, references, n, seeds):
        return baselines.GroundTruthLayouts().propose(graphs, references, n, seeds)


def test_active_dims_only_for_the_3d_sln_row_with_a_generator():
    from app_helpers import tiny_generator
    from pipeline.apps.quality import TestGraph, active_dims

    gen = tiny_generator()
    refs = rooms()[:2]
    graphs = evaluate.training_graphs(refs, 0)
    no_gen = _WithGenerator("3D-SLN", None)
    res = evaluate.evaluate_methods([_WithGenerator("GCN", gen)], graphs, refs,
                                    settings=evaluate.EvaluationSettings(samples=2))
    assert set(res.row("GCN").plausibility) == {"raw", "delivered"}
    res = evaluate.evaluate_methods([no_gen], graphs, refs,
                                    settings=evaluate.EvaluationSettings(samples=2))
    assert set(res.row("3D-SLN").plausibility) == {"raw", "delivered"}
    res = evaluate.evaluate_methods([_WithGenerator("3D-SLN", gen)], graphs, refs,
                                    settings=evaluate.EvaluationSettings(samples=2))
    p = res.row("3D-SLN").plausibility
    assert set(p) == {"raw", "delivered", "active_dims"}
    expected = active_dims(gen, [TestGraph(g, r, "") for g, r in zip(graphs, refs)])
    assert isinstance(expected, int) and p["active_dims"] == expected


# ------------------------------------------------------------------ core errors
def test_evaluate_methods_refuses_mismatched_or_empty_inputs():
    with pytest.raises(InputError) as exc:
        evaluate.evaluate_methods([_ScriptedMethod()], [GRAPH, GRAPH], [REFERENCE])
    assert str(exc.value) == ("need one reference layout per graph and at least one graph, "
                              "got 2 graphs and 1 layouts")
    with pytest.raises(InputError) as exc:
        evaluate.evaluate_methods([_ScriptedMethod()], [], [])
    assert str(exc.value) == ("need one reference layout per graph and at least one graph, "
                              "got 0 graphs and 0 layouts")
    with pytest.raises(ValueError) as exc:
        evaluate.evaluate_methods([_ScriptedMethod(), _ScriptedMethod()], [GRAPH], [REFERENCE])
    assert str(exc.value) == "method names must be unique, got ['Scripted', 'Scripted']"
    with pytest.raises(InputError) as exc:
        evaluate.evaluate_methods([_ScriptedMethod()], [GRAPH], [REFERENCE], seed=-1)
    assert str(exc.value) == "seed must be an integer >= 0, got -1"


@pytest.mark.parametrize("seed", [-1, True, 1.0, "1"])
def test_training_graphs_refuse_a_bad_seed(seed):
    with pytest.raises(InputError) as exc:
        evaluate.training_graphs([REFERENCE], seed)
    assert str(exc.value) == f"seed must be an integer >= 0, got {seed!r}"


def test_training_graphs_accept_seed_zero_and_numpy_integers_one_partner_by_default():
    zero = evaluate.training_graphs(rooms(), 0)
    assert evaluate.training_graphs(rooms(), np.int64(0)) == zero
    # one random partner per object, as in training (and as EvaluationSettings' default)
    assert zero == evaluate.training_graphs(rooms(), 0, partners_per_object=1)
    assert zero != evaluate.training_graphs(rooms(), 0, partners_per_object=2)


def test_method_seeds_are_stable_numbers():
    """Published tables must be reproducible: these values may never change."""
    seeds = evaluate.method_seeds(0, "Random", 3)
    assert seeds == [612572802, 2232856222, 3489508781]
    assert evaluate.method_seeds(0, "Random", 2) == seeds[:2]
    assert evaluate.method_seeds(0, "Perturbed", 3) != seeds


# ------------------------------------------------------------------------ settings
def test_settings_defaults():
    s = evaluate.EvaluationSettings()
    assert s.samples == 10  # the paper's 10 proposals per graph
    assert s.diversity_graphs is None  # STD over every graph
    assert s.partners_per_object == 1  # as in training
    assert s.batch_graphs == 128  # graphs per model pass
    assert s.relation_settings is None and s.size_ranges is None  # the default rules; no sizes
    assert s.graph_mix == "paper"
    assert s.metric_settings == evaluate.metrics.MetricSettings()


@pytest.mark.parametrize("kwargs", [
    {"samples": 2}, {"diversity_graphs": 1}, {"diversity_graphs": None}, {"batch_graphs": 1},
    {"graph_mix": "paper"}, {"graph_mix": "mixed"},
])
def test_settings_accept_the_smallest_values(kwargs):
    s = evaluate.EvaluationSettings(**kwargs)
    for key, value in kwargs.items():
        assert getattr(s, key) == value


@pytest.mark.parametrize("kwargs, message", [
    ({"samples": 1}, "samples must be an integer >= 2 (a spread needs two samples), got 1"),
    ({"samples": 2.0}, "samples must be an integer >= 2 (a spread needs two samples), got 2.0"),
    ({"diversity_graphs": 0}, "diversity_graphs must be an integer >= 1 or None, got 0"),
    ({"diversity_graphs": 1.0}, "diversity_graphs must be an integer >= 1 or None, got 1.0"),
    ({"batch_graphs": 0}, "batch_graphs must be an integer >= 1, got 0"),
    ({"batch_graphs": 1.0}, "batch_graphs must be an integer >= 1, got 1.0"),
    ({"graph_mix": "dense"}, "graph mix 'dense' is unknown; use one of ('paper', 'mixed', 'neighbour')"),
])
def test_settings_refuse_with_one_line(kwargs, message):
    with pytest.raises(InputError) as exc:
        evaluate.EvaluationSettings(**kwargs)
    assert str(exc.value) == message


def test_diversity_graphs_one_uses_the_first_graph_only():
    _, res = _scripted(evaluate.EvaluationSettings(samples=2, diversity_graphs=1))
    row = res.row("Scripted")
    assert row.num_diversity_graphs == 1 and row.num_graphs == 2
    assert row.std_position == pytest.approx(0.425 / 3 / 2)  # graph 0's W and D only


# ------------------------------------------------------------------ result objects
def _scores(name, **kw):
    base = dict(name=name, accuracy=0.5, accuracy_with_room=0.75, accuracy_room_assumed=0.8,
                l1=float("nan"), std_size=0.0, std_position=0.25, std_rotation_bins=1.0,
                std_rotation_circular=1.5, collision_rate=0.125, out_of_room_rate=0.0,
                per_predicate={"on": (1, 2)}, num_graphs=1, num_diversity_graphs=1, samples=2,
                seconds=0.5)
    base.update(kw)
    return evaluate.MethodScores(**base)


def _result(**kw):
    return evaluate.EvaluationResult("hand-made", 3, 1, evaluate.EvaluationSettings(samples=2),
                                     (_scores("Random"), _scores("Perturbed")), **kw)


def test_result_defaults_and_row_lookup():
    row = _scores("Random")
    assert row.delivered == {} and row.plausibility == {}
    res = _result()
    assert res.skipped == () and res.graph_summary == {}
    assert res.row("Perturbed").name == "Perturbed" and res.row("Random").name == "Random"
    with pytest.raises(KeyError) as exc:
        res.row("GCN")
    assert exc.value.args == ("no row 'GCN'; rows are ['Random', 'Perturbed']",)


def test_to_json_layout():
    res = _result(skipped=(("GCN", "no checkpoint x/gcn.pt"),), graph_summary={"total_objects": 2})
    data = res.to_json()
    assert list(data) == ["format", "source", "seed", "num_graphs", "settings", "graphs", "rows",
                          "skipped", "paper_table1"]
    assert data["format"] == "sln-evaluation/1" and data["source"] == "hand-made"
    assert data["seed"] == 3 and data["num_graphs"] == 1
    assert data["settings"] == asdict(res.settings) and data["settings"]["samples"] == 2
    assert data["graphs"] == {"total_objects": 2}
    assert data["skipped"] == {"GCN": "no checkpoint x/gcn.pt"}
    row = data["rows"][0]
    expected = {k: v for k, v in asdict(res.rows[0]).items() if k != "per_predicate"}
    assert {k: v for k, v in row.items() if k != "per_predicate"} == expected
    assert row["per_predicate"] == {"on": {"satisfied": 1, "total": 2}}
    assert list(row) == [k for k in asdict(res.rows[0]) if k != "per_predicate"] + [
        "per_predicate"]  # results.json lists the counts last
    assert [r["name"] for r in data["rows"]] == ["Random", "Perturbed"]
    assert data["paper_table1"]["3D-SLN"] == {"accuracy_pct": 94.3, "l1": 0.148, "std_size": 0.026,
                                              "std_position": 0.078, "std_rotation_bins": 4.77}
    assert list(data["paper_table1"]) == ["Random", "Perturbed", "GCN", "GCN+noise", "3D-SLN"]


# ------------------------------------------------------------------- write_results
def test_write_results_into_an_existing_or_a_nested_new_folder(tmp_path):
    res = _result()
    md, js = evaluate.write_results(res, tmp_path)  # exists already
    assert (md, js) == (tmp_path / "results.md", tmp_path / "results.json")
    assert md.read_text() == res.to_markdown()
    text = js.read_text()
    assert text.startswith('{\n  "format": "sln-evaluation/1",\n') and text.endswith("\n}\n")
    data = json.loads(text)
    row = data["rows"][0]
    assert row["l1"] is None  # NaN has no JSON spelling
    assert row["std_position"] == 0.25 and row["collision_rate"] == 0.125  # finite floats stay
    assert data["paper_table1"]["Random"]["l1"] == 0.317
    nested = tmp_path / "a" / "b"
    assert evaluate.write_results(res, nested) == (nested / "results.md", nested / "results.json")
    assert sorted(p.name for p in nested.iterdir()) == ["results.json", "results.md"]


def test_write_results_refuses_a_file(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError) as exc:
        evaluate.write_results(_result(), tmp_path / "file")
    assert str(exc.value) == (f"--out {str(tmp_path / 'file')!r} is a file; "
                              "pass a folder for the results")


# ------------------------------------------------------------------ the layouts folder
def _folder(tmp_path, names=("b.json", "a.json", "c.json")):
    d = tmp_path / "in"
    d.mkdir()
    for k, name in enumerate(names):
        (d / name).write_text(json.dumps(rooms()[k].to_json()))
    return d


def test_layout_folder_reads_json_files_in_name_order_and_caps_at_n(tmp_path):
    d = _folder(tmp_path)
    (d / "notes.txt").write_text("not a layout")
    (d / "import_report.json").write_text("{}")  # what `sln import` writes beside them
    (d / "sub.json").mkdir()
    got = evaluate.load_layout_folder(d)
    assert got == [load_layout(d / n) for n in ("a.json", "b.json", "c.json")]
    assert evaluate.load_layout_folder(d, 2) == got[:2]
    assert evaluate.load_layout_folder(d, None) == got


def test_layout_folder_stops_at_an_invalid_file_unless_told_to_skip_it(tmp_path):
    d = _folder(tmp_path, ("a.json",))
    bad = d / "b.json"
    bad.write_text("{}")
    with pytest.raises(InputError) as exc:
        load_layout(bad)
    why = str(exc.value)
    with pytest.raises(InputError) as exc:
        evaluate.load_layout_folder(d)
    assert str(exc.value) == why
    lines = []
    assert evaluate.load_layout_folder(d, skip_invalid=True, log=lines.append) == [
        load_layout(d / "a.json")]
    assert lines == [f"skipped {bad}: {why}"]
    assert len(evaluate.load_layout_folder(d, skip_invalid=True)) == 1  # no log: quietly


def test_layout_folder_errors_name_the_folder_and_the_fix(tmp_path):
    missing = tmp_path / "missing"
    with pytest.raises(InputError) as exc:
        evaluate.load_layout_folder(missing)
    assert str(exc.value) == (f"--layouts folder {str(missing)!r} does not exist; pass a folder of "
                              "sln-layout/1 JSON files")
    (tmp_path / "f.json").write_text("{}")
    with pytest.raises(InputError) as exc:
        evaluate.load_layout_folder(tmp_path / "f.json")
    assert str(exc.value) == (f"--layouts {str(tmp_path / 'f.json')!r} is a file, not a folder; "
                              "pass the folder that holds the layout JSON files")
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "import_report.json").write_text("{}")
    with pytest.raises(InputError) as exc:
        evaluate.load_layout_folder(empty)
    assert str(exc.value) == (f"--layouts folder {str(empty)!r} holds no *.json layout files; "
                              "write layouts there (format sln-layout/1)")
    (empty / "x.json").write_text("{}")
    (empty / "y.json").write_text("[]")
    with pytest.raises(InputError) as exc:
        evaluate.load_layout_folder(empty, skip_invalid=True)
    assert str(exc.value) == (f"--layouts folder {str(empty)!r}: none of its 2 files is a "
                              "valid layout (each was skipped)")


# --------------------------------------------------------------------- evaluate(...)
class _Recorder:
    """wrap_method: passes a method through, keeping the graphs and references it was given."""

    def __init__(self):
        self.seen = []

    def __call__(self, method):
        recorder = self

        class Wrapped:
            name = method.name

            def propose(self, graphs, references, n, seeds):
                recorder.seen.append((method.name, list(graphs), list(references), n))
                return method.propose(graphs, references, n, seeds)

        return Wrapped()


def _two_rooms(tmp_path):
    return _folder(tmp_path, ("a.json", "b.json"))


def _on_folder(folder, **kwargs):
    """``evaluate`` on a folder. The split is ignored then; naming the (cached, shared) training
    split anyway keeps a regression that read it from writing any data."""
    return evaluate.evaluate(graphs_dir=folder, split="train", **kwargs)


def test_evaluate_a_folder_with_the_defaults(tmp_path):
    """Defaults: seed 0, 10 samples per graph, paper graphs, every file read."""
    d = _two_rooms(tmp_path)
    rec = _Recorder()
    res = _on_folder(d, methods=["Ground truth"], cutoffs=None, size_ranges=None,
                     wrap_method=rec)
    refs = evaluate.load_layout_folder(d)
    assert [r.name for r in res.rows] == ["Ground truth"] and res.skipped == ()
    assert res.seed == 0 and res.settings.samples == 10 and res.settings.graph_mix == "paper"
    assert res.settings.size_ranges is None
    assert res.source == f"2 layouts from {d}"
    [(name, graphs, references, n)] = rec.seen
    assert (name, n) == ("Ground truth", 10) and references == refs
    assert graphs == evaluate.training_graphs(refs, 0, cutoffs=None)


def test_evaluate_caps_the_folder_at_n(tmp_path):
    d = _two_rooms(tmp_path)
    for n in (1, np.int64(1)):
        res = _on_folder(d, n=n, samples=2, methods=["Random"], cutoffs=None,
                         size_ranges=None)
        assert res.num_graphs == 1 and res.source == f"1 layouts from {d}"


def test_evaluate_reads_the_training_cutoffs_and_size_ranges_by_default(tmp_path):
    from pipeline.data import dataset

    d = _two_rooms(tmp_path)
    rec = _Recorder()
    lines = []
    res = _on_folder(d, samples=2, methods=["Ground truth"], wrap_method=rec,
                     log=lines.append)
    refs = evaluate.load_layout_folder(d)
    assert lines[0] == "reading the training split for the per-class size ranges"
    assert res.settings.size_ranges == dataset.training_size_ranges()
    graphs = rec.seen[0][1]
    assert graphs == evaluate.training_graphs(refs, 0, cutoffs=dataset.attribute_cutoffs())
    assert graphs != evaluate.training_graphs(refs, 0, cutoffs=None)  # attributes drawn
    quiet = _on_folder(d, samples=2, methods=["Ground truth"], cutoffs=None)
    assert quiet.settings.size_ranges == res.settings.size_ranges  # log=None: no line, same


def test_the_cutoffs_come_from_the_same_cache_as_the_size_ranges(tmp_path, monkeypatch):
    """With ``cache_dir`` both the attribute cut-offs and the size ranges are read from that
    cache's training split, never one from the default cache."""
    from pipeline.data import dataset

    asked = []
    real_cutoffs, real_ranges = dataset.attribute_cutoffs, dataset.training_size_ranges
    monkeypatch.setattr(dataset, "attribute_cutoffs",
                        lambda cache_dir=None: asked.append(("cutoffs", cache_dir))
                        or real_cutoffs())
    monkeypatch.setattr(dataset, "training_size_ranges",
                        lambda cache_dir=None: asked.append(("ranges", cache_dir))
                        or real_ranges())
    _on_folder(_two_rooms(tmp_path), samples=2, methods=["Ground truth"],
               cache_dir=tmp_path / "cache")
    assert asked == [("ranges", tmp_path / "cache"), ("cutoffs", tmp_path / "cache")]


@pytest.mark.parametrize("mix, builder, described", [
    ("mixed", "mixed_test_graphs", "graphs of every size and density (whole rooms, sub-rooms, dense)"),
    ("neighbour", "neighbour_test_graphs",
     "graphs relating each object to a near neighbour (whole rooms, sub-rooms)"),
])
def test_evaluate_other_graph_mixes(tmp_path, mix, builder, described):
    from pipeline.apps import quality

    d = _two_rooms(tmp_path)
    rec = _Recorder()
    res = _on_folder(d, samples=2, methods=["Ground truth"], cutoffs=None,
                     size_ranges=None, graph_mix=mix, wrap_method=rec, seed=1)
    refs = evaluate.load_layout_folder(d)
    expected = getattr(quality, builder)(refs, 2, 1, None)
    assert res.source == f"2 layouts from {d}, {described}"
    assert res.settings.graph_mix == mix
    assert rec.seen[0][1] == [t.graph for t in expected]
    assert rec.seen[0][2] == [t.reference for t in expected]
    assert rec.seen[0][1] != evaluate.training_graphs(refs, 1)


def test_evaluate_skips_invalid_files_only_when_told(tmp_path):
    d = _two_rooms(tmp_path)
    (d / "c.json").write_text("{}")
    with pytest.raises(InputError):
        _on_folder(d, samples=2, methods=["Random"], cutoffs=None,
                   size_ranges=None)
    lines = []
    res = _on_folder(d, samples=2, methods=["Random"], cutoffs=None,
                     size_ranges=None, skip_invalid=True, log=lines.append)
    assert res.num_graphs == 2 and lines[0].startswith(f"skipped {d / 'c.json'}: ")


@pytest.mark.parametrize("split", ["train", "val", "test", None])
def test_evaluate_a_split(tmp_path, split):
    kwargs = {} if split is None else {"split": split}  # None: the default, the test split
    res = evaluate.evaluate(n=1, samples=2, methods=["Ground truth"], cutoffs=None,
                            size_ranges=None, cache_dir=tmp_path, **kwargs)
    assert res.source == f"{split or 'test'} split, first 1 rooms" and res.num_graphs == 1


@pytest.mark.parametrize("kwargs, message", [
    ({"n": 0}, "n must be an integer >= 1, got 0"),
    ({"n": 1.0}, "n must be an integer >= 1, got 1.0"),
    ({"n": True}, "n must be an integer >= 1, got True"),
    ({"seed": -1}, "seed must be an integer >= 0, got -1"),
    ({"methods": ["DeepSynth", "Random"]},
     "unknown method(s) ['DeepSynth']; choose from ['Ground truth', 'Random', 'Perturbed', "
     "'GCN', 'GCN+noise', '3D-SLN']"),
    ({"methods": []},
     "unknown method(s) []; choose from ['Ground truth', 'Random', 'Perturbed', 'GCN', "
     "'GCN+noise', '3D-SLN']"),
    ({"size_ranges": "train"}, "size_ranges must be 'dataset', a dict or None, got 'train'"),
    ({"size_ranges": None, "cutoffs": "train"},
     "cutoffs must be 'dataset', AttributeCutoffs or None, got 'train'"),
    ({"size_ranges": None, "graphs_dir": None, "split": "dev"},
     "split must be 'train', 'val' or 'test', got 'dev'"),
])
def test_evaluate_refuses_with_one_line(tmp_path, kwargs, message):
    args = {"graphs_dir": _two_rooms(tmp_path), "split": "train", "samples": 2,
            "methods": ["Random"]}
    args.update(kwargs)
    with pytest.raises(InputError) as exc:
        evaluate.evaluate(**args)
    assert str(exc.value) == message


def test_evaluate_with_every_method_and_no_checkpoints(tmp_path):
    d = _two_rooms(tmp_path)
    res = _on_folder(d, n=None, samples=2, checkpoint_dir=tmp_path, cutoffs=None,
                     size_ranges=None)
    assert [r.name for r in res.rows] == ["Ground truth", "Random", "Perturbed"]
    assert [name for name, _ in res.skipped] == ["GCN", "GCN+noise", "3D-SLN"]


# ------------------------------------------------------------------ build_methods
def test_build_methods_in_table_order_with_exact_skip_reasons(tmp_path):
    built, skipped = evaluate.build_methods(["3D-SLN", "Perturbed", "GCN", "Ground truth"],
                                            tmp_path)
    assert [m.name for m in built] == ["Ground truth", "Perturbed"]
    assert skipped == [("GCN", f"no checkpoint {tmp_path / 'gcn.pt'}"),
                       ("3D-SLN", f"no checkpoint {tmp_path / 'sln.pt'}")]
    built, skipped = evaluate.build_methods(["Random"])
    assert [type(m) for m in built] == [baselines.RandomLayouts] and skipped == []
    built, _ = evaluate.build_methods(["GCN+noise", "Random"], tmp_path)
    assert [type(m) for m in built] == [baselines.RandomLayouts]


def test_build_methods_loads_gcn_pt_once_on_the_cpu(tmp_path):
    from test_evaluate import _tiny_checkpoints

    _tiny_checkpoints(tmp_path)
    (tmp_path / "sln.pt").unlink()
    built, skipped = evaluate.build_methods(["GCN", "GCN+noise", "3D-SLN"], tmp_path)
    assert [m.name for m in built] == ["GCN", "GCN+noise"]
    assert skipped == [("3D-SLN", f"no checkpoint {tmp_path / 'sln.pt'}")]
    assert built[0].generator is built[1].generator
    assert str(built[0].generator.device) == "cpu"
    res = _on_folder(_two_rooms(tmp_path), samples=2, methods=["GCN"],
                     checkpoint_dir=tmp_path, cutoffs=None, size_ranges=None)
    assert [r.name for r in res.rows] == ["GCN"]
