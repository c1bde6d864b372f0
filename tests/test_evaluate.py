"""pipeline.evaluate: the core on a tiny hand-made set, result files, and the CLI's errors."""
from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import require_module

from pipeline.generator import baselines
from pipeline.apps import evaluate
from pipeline.data import relations
from pipeline.__main__ import main
from pipeline.errors import InputError
from pipeline.data.layout import Layout
from test_baselines import bedroom  # tests/ is on sys.path (rootdir conftest, no package)


def rooms() -> list[Layout]:
    """Five small hand-made rooms (the bedroom, moved and mirrored)."""
    base = bedroom()
    out = [base]
    room = np.asarray(base.room_size)
    for k in range(1, 5):
        boxes = base.boxes.copy()
        if k % 2:  # mirror in x
            boxes[:, [0, 3]] = room[0] - boxes[:, [3, 0]]
        boxes[:4, [1, 4]] -= 0.2 * k  # bed group slides forward
        out.append(Layout.from_arrays(base.room_size, base.classes, boxes, base.angle_bins))
    return out


SETTINGS = evaluate.EvaluationSettings(samples=4)


def run_core(methods, seed=0, settings=SETTINGS):
    refs = rooms()
    graphs = evaluate.training_graphs(refs, seed)
    return evaluate.evaluate_methods(methods, graphs, refs, seed=seed, settings=settings,
                                     source="hand-made rooms")


def test_ground_truth_row_is_perfect_and_baselines_are_not():
    res = run_core([baselines.GroundTruthLayouts(), baselines.RandomLayouts(),
                    baselines.PerturbedLayouts()])
    gt = res.row("Ground truth")
    assert gt.accuracy == 1.0 and gt.accuracy_with_room == 1.0 and gt.l1 == 0.0
    assert gt.std_size == gt.std_position == gt.std_rotation_bins == 0.0
    assert gt.collision_rate == 0.0 and gt.out_of_room_rate == 0.0
    assert gt.num_graphs == 5 and gt.num_diversity_graphs == 5 and gt.samples == 4
    rnd, per = res.row("Random"), res.row("Perturbed")
    assert rnd.accuracy < 1.0 and rnd.l1 > per.l1 > 0.0
    assert rnd.std_size == pytest.approx(0.0, abs=1e-12) and rnd.std_position > 0.1
    assert per.std_position > 0.03 and per.std_rotation_circular > 1.0
    assert per.out_of_room_rate > 0.0  # raw proposals pushed through walls
    # per-predicate counts add up to the graph's relations, room edges separately
    total = sum(t for p, (_, t) in gt.per_predicate.items() if p != "__in_room__")
    assert total == res.graph_summary["total_relations"]
    assert gt.per_predicate["__in_room__"] == (25, 25)
    assert gt.per_predicate["on"] == (5, 5)  # the lamp on its night stand, every room


def test_same_seed_same_table_other_seed_other_table():
    methods = [baselines.RandomLayouts(), baselines.PerturbedLayouts()]
    a = run_core(methods, seed=1).to_json()
    b = run_core(methods, seed=1).to_json()
    c = run_core(methods, seed=2).to_json()
    for row in a["rows"] + b["rows"] + c["rows"]:
        row.pop("seconds")
    assert a == b and a["rows"] != c["rows"]


def test_diversity_subset_and_settings_validation():
    res = run_core([baselines.RandomLayouts()],
                   settings=evaluate.EvaluationSettings(samples=3, diversity_graphs=2))
    assert res.row("Random").num_diversity_graphs == 2
    with pytest.raises(InputError, match="samples"):
        evaluate.EvaluationSettings(samples=1)


def test_training_graphs_depend_on_seed_and_index_only():
    refs = rooms()
    g5 = evaluate.training_graphs(refs, 3)
    g2 = evaluate.training_graphs(refs[:2], 3)
    assert g5[:2] == g2
    cut = relations.compute_attribute_cutoffs(refs)
    with_attr = evaluate.training_graphs(refs, 3, cutoffs=cut)
    assert [g.relations for g in with_attr] == [g.relations for g in g5]


def test_results_files_and_markdown(tmp_path):
    res = run_core([baselines.GroundTruthLayouts(), baselines.RandomLayouts()])
    res = evaluate.EvaluationResult(res.source, res.seed, res.num_graphs, res.settings,
                                    res.rows, (("3D-SLN", "no checkpoint x/sln.pt"),),
                                    res.graph_summary)
    md, js = evaluate.write_results(res, tmp_path / "out")
    data = json.loads(js.read_text())
    assert data["format"] == "sln-evaluation/1" and [r["name"] for r in data["rows"]] == [
        "Ground truth", "Random"]
    assert data["skipped"] == {"3D-SLN": "no checkpoint x/sln.pt"}
    assert data["rows"][0]["per_predicate"]["on"] == {"satisfied": 5, "total": 5}
    text = md.read_text()
    assert "| Ground truth | 100.0 | 100.0 | 100.0 | 0.000 |" in text
    assert "3D-SLN | skipped" in text and "Accuracy per predicate" in text
    assert "Delivered layouts" in text and "| Random | " in text.split("Delivered layouts")[1]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["results.json", "results.md"]
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="is a file"):
        evaluate.write_results(res, tmp_path / "file")


def test_missing_checkpoints_skip_model_rows(tmp_path):
    built, skipped = evaluate.build_methods(list(evaluate.METHOD_NAMES), tmp_path)
    assert [m.name for m in built] == ["Ground truth", "Random", "Perturbed"]
    assert [name for name, _ in skipped] == ["GCN", "GCN+noise", "3D-SLN"]
    assert all("no checkpoint" in why for _, why in skipped)


@pytest.mark.parametrize("make, message", [
    (lambda p: p / "missing", "does not exist"),
    (lambda p: p, "holds no"),
    (lambda p: (p / "a.json").write_text("{}") and p / "a.json", "is a file"),
    (lambda p: (p / "a.json").write_text('{"room": {"size": [1, 1, 1]}, "objects": [}') and p,
     "not valid JSON"),
    (lambda p: (p / "a.json").write_text(json.dumps(
        {"room": {"size": [2, 2, 2]}, "objects": [{"class": "sofa", "box": [0, 0, 0, 9, 1, 1]}]}))
     and p, "outside the room"),
])
def test_cli_rejects_bad_graphs_folder(tmp_path, capsys, make, message):
    folder = make(_mk(tmp_path))
    code = main(["evaluate", "--layouts", str(folder), "--out", str(tmp_path / "out"),
                 "--methods", "Random", "--n", "3"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and message in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def _mk(tmp_path):
    d = tmp_path / "in"
    d.mkdir()
    return d


def test_cli_on_a_folder_of_layouts(tmp_path, capsys):
    d = _mk(tmp_path)
    for k, lay in enumerate(rooms()):
        (d / f"room{k}.json").write_text(json.dumps(lay.to_json()))
    code = main(["evaluate", "--layouts", str(d), "--out", str(tmp_path / "out"), "--samples", "3",
                 "--methods", "Ground truth,Random", "--checkpoints", str(tmp_path),
                 "--no-attributes"])
    out = capsys.readouterr().out
    assert code == 0 and "| Ground truth | 100.0 |" in out
    data = json.loads((tmp_path / "out" / "results.json").read_text())
    assert data["num_graphs"] == 5 and "5 layouts from" in data["source"]


# ------------------------------------------------------------------------- model rows
def _tiny_checkpoints(folder):
    """Untrained, narrow sln.pt and gcn.pt (the code path, not the numbers, is under test)."""
    torch = require_module("torch")
    from pipeline.generator.model import LayoutModel, SLNConfig
    from pipeline.generator.train import atomic_save, build_checkpoint

    torch.manual_seed(0)
    prior = {"mean": torch.zeros(64), "cov": torch.eye(64)}
    for kind in ("sln", "gcn"):
        model = LayoutModel(SLNConfig(kind=kind, hidden_dim=32, num_layers=1, head_hidden_dim=32))
        atomic_save(build_checkpoint(model, prior=prior, room_sizes=torch.tensor([[4.0, 4.0, 2.7], [5.0, 4.0, 2.7]]),
                                     weights_dtype="float32"), folder / f"{kind}.pt")


def test_model_rows_from_checkpoints(tmp_path):
    _tiny_checkpoints(tmp_path)
    built, skipped = evaluate.build_methods(["GCN", "GCN+noise", "3D-SLN"], tmp_path)
    assert [m.name for m in built] == ["GCN", "GCN+noise", "3D-SLN"] and not skipped
    res = run_core(built)
    gcn, noisy, sln = res.row("GCN"), res.row("GCN+noise"), res.row("3D-SLN")
    # the deterministic GCN proposes the same layout every time
    for v in (gcn.std_size, gcn.std_position, gcn.std_rotation_bins, gcn.std_rotation_circular):
        assert v == pytest.approx(0.0, abs=1e-6)
    assert noisy.std_position > 0 and sln.std_position > 0
    for r in (gcn, noisy, sln):
        assert 0 <= r.accuracy <= 1 and 0 <= r.out_of_room_rate <= 1 and r.num_graphs == 5


def test_generator_rows_deliver_what_sample_returns(tmp_path):
    _tiny_checkpoints(tmp_path)
    from pipeline.generator.sampling import LayoutGenerator

    gen = LayoutGenerator.load(tmp_path / "sln.pt")
    refs = rooms()
    graphs = evaluate.training_graphs(refs, 0)
    method = baselines.GeneratorLayouts.for_method("3D-SLN", gen)
    props = method.propose(graphs[:2], refs[:2], 3, [11, 12])
    again = method.propose(graphs[:2], refs[:2], 3, [11, 12])
    for k in range(2):
        expected = gen.sample(graphs[k], 3, [11, 12][k], room_size=refs[k].room_size)
        raw = gen.sample(graphs[k], 3, [11, 12][k], room_size=refs[k].room_size, raw=True)
        for s in range(3):  # equal up to float32 rounding of differently composed batches
            np.testing.assert_allclose(props[k].delivered_boxes[s], expected[s].boxes, atol=1e-6)
            np.testing.assert_array_equal(props[k].delivered_bins[s], expected[s].angle_bins)
            # Raw bins are the decoder's, whatever the post-processing turned.
            np.testing.assert_array_equal(props[k].angle_bins[s], raw[s].angle_bins)
        np.testing.assert_array_equal(props[k].raw_boxes, again[k].raw_boxes)
    with pytest.raises(ValueError, match="needs a 'gcn' checkpoint"):
        baselines.GeneratorLayouts.for_method("GCN", gen)


def test_evaluate_on_a_tiny_split_with_tiny_models(tmp_path):
    _tiny_checkpoints(tmp_path / "ck")
    res = evaluate.evaluate(split="test", n=5, seed=0, samples=3, checkpoint_dir=tmp_path / "ck",
                            cutoffs=None, cache_dir=tmp_path / "data", size_ranges=None)
    assert [r.name for r in res.rows] == list(evaluate.METHOD_NAMES) and not res.skipped
    gt = res.row("Ground truth")
    assert gt.accuracy == 1.0 and gt.collision_rate == 0.0 and gt.out_of_room_rate == 0.0
    assert res.num_graphs == 5 and "test split" in res.source
    with pytest.raises(InputError, match="unknown method"):
        evaluate.evaluate(split="test", n=5, methods=["DeepSynth"], cache_dir=tmp_path / "data")


def test_shipped_checkpoints_beat_random(tmp_path, shipped_checkpoints):
    res = evaluate.evaluate(split="test", n=5, seed=0, samples=4, cutoffs=None,
                            cache_dir=tmp_path / "data", size_ranges=None)
    assert not res.skipped
    assert res.row("3D-SLN").accuracy > res.row("Random").accuracy
    assert res.row("GCN").accuracy > res.row("Random").accuracy
    assert res.row("3D-SLN").std_position > res.row("GCN").std_position


def test_plausibility_columns_on_a_hand_computed_room():
    from pipeline.data.sizes import class_size_ranges
    from pipeline.data.layout import LayoutObject
    from pipeline.graph.scene_graph import GraphObject, SceneGraph

    # Three objects: a wardrobe and a night stand interpenetrating by half the stand (a pair no
    # relation exempts: their footprints merely touch), and a desk apart from both.
    room = Layout((4.0, 4.0, 2.7), (
        LayoutObject("wardrobe", (0.0, 0.0, 0.0, 1.0, 0.6, 2.0)),
        LayoutObject("nightstand", (0.75, 0.0, 0.0, 1.25, 0.5, 0.5)),
        LayoutObject("desk", (2.5, 2.5, 0.0, 3.7, 3.1, 0.75)),
    ))
    graph = SceneGraph(tuple(GraphObject(c) for c in room.classes), ((2, "right of", 0),))
    ranges = class_size_ranges([room])  # every size is its class's own: all plausible
    settings = evaluate.EvaluationSettings(samples=2, size_ranges=ranges)
    res = evaluate.evaluate_methods([baselines.GroundTruthLayouts()], [graph], [room],
                                    settings=settings)
    p = res.row("Ground truth").plausibility
    assert p["raw"]["col_obj"] == pytest.approx(2 / 3)
    assert p["raw"]["col_scene"] == 1.0
    assert p["raw"]["size_plausible"] == 1.0
    assert p["raw"]["accuracy_by_size"] == {"2-4": 1.0}
    assert "Col_obj" in res.to_markdown()


def test_raw_scores_use_the_proposed_bins_and_delivered_scores_the_delivered_ones():
    """A generator's post-processing may turn an object a quarter: the raw columns must judge
    the decoder's bins, the delivered ones (and ``layout``) the turned ones."""
    from pipeline.data.layout import Layout
    from pipeline.graph.scene_graph import GraphObject, SceneGraph

    graph = SceneGraph((GraphObject("double_bed"), GraphObject("nightstand")),
                       ((1, "right touching", 0),))
    room = (4.0, 4.0, 2.6)
    # A 1.6 x 2.1 m bed at bin 6 lies 2.1 m along x (1.45 .. 3.55), the stand flush at its
    # left; turned back to bin 0 the bed spans 1.7 .. 3.3 and the stand is 25 cm away.
    raw = np.array([[[1.7, 1.0, 0.0, 3.3, 3.1, 0.9], [1.0, 1.8, 0.0, 1.45, 2.2, 0.5]]])
    raw_bins, turned = np.array([[6, 0]]), np.array([[0, 0]])
    prop = baselines.Proposals.from_raw(room, graph, raw, raw_bins, raw, turned)
    np.testing.assert_array_equal(prop.angle_bins, raw_bins)
    np.testing.assert_array_equal(prop.delivered_bins, turned)
    assert prop.layout(0).angle_bins.tolist() == [0, 0]
    settings = evaluate.EvaluationSettings()
    scores = evaluate._Scores()
    ref = Layout.from_arrays(room, ["double_bed", "nightstand"], raw[0], raw_bins[0])
    evaluate._score_graph(scores, graph, ref, np.zeros((2, 2), bool), prop, False, settings)
    assert scores.acc[-1].satisfied.tolist() == [True]  # raw: the decoder's bins
    assert scores.acc_delivered[-1].satisfied.tolist() == [False]  # delivered: the turned ones
    with pytest.raises(ValueError, match="delivered_bins"):
        baselines.Proposals.from_raw(room, graph, raw, raw_bins, raw, np.zeros((1, 3), int))
