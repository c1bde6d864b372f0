"""LayoutGenerator and the train/sample commands: seeding, checkpoints, errors."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from pipeline.__main__ import main
from pipeline.errors import InputError
from pipeline.data.layout import Layout
from pipeline.generator.model import LayoutModel, SLNConfig
from pipeline.data.relations import compute_attribute_cutoffs
from pipeline.generator.sampling import LayoutGenerator
from pipeline.graph.scene_graph import SceneGraph, load_scene_graph
from pipeline.generator.train import (TrainSettings, atomic_save, build_checkpoint, fit_prior,
    train, validation_graphs)

from test_model import bedroom_layout

REPO = Path(__file__).resolve().parents[1]
BEDROOM = REPO / "scenes" / "graphs" / "bedroom.json"


# A narrow network keeps these tests fast; the paper-sized one is covered in test_model.py.
SMALL = {"hidden_dim": 32, "head_hidden_dim": 32, "num_layers": 2}


@pytest.fixture(scope="module")
def tiny_data():
    rng = np.random.default_rng(0)
    train_set = [bedroom_layout(rng) for _ in range(48)]
    val_set = [bedroom_layout(rng) for _ in range(8)]
    return train_set, val_set, compute_attribute_cutoffs(train_set)


@pytest.fixture(scope="module")
def tiny_run(tiny_data, tmp_path_factory):
    """A 12-step training run on hand-made rooms (checkpoint + state)."""
    train_set, val_set, cutoffs = tiny_data
    d = tmp_path_factory.mktemp("run")
    settings = TrainSettings(iters=12, batch_size=8, lr=1e-3, warmup_iters=2, val_every=6,
                             val_graphs=8, fit_rooms=32, weights_dtype="float32",
                             model_kwargs=SMALL)
    result = train(settings, out=d / "sln.pt", state=d / "sln.state.pt", train_layouts=train_set,
                   val_layouts=val_set, cutoffs=cutoffs, progress=False)
    return result, settings, d


def graph_of(layout: Layout) -> SceneGraph:
    return SceneGraph.from_json({"objects": [{"class": c} for c in layout.classes],
                                 "relations": [[1, "right touching", 0], [3, "on", 1]]})


def test_checkpoint_is_self_describing(tiny_run):
    result, settings, _ = tiny_run
    ckpt = torch.load(result.checkpoint_path, weights_only=True)
    for key in ("model_kwargs", "vocabulary", "attribute_cutoffs", "room_sizes", "prior",
                "git_commit", "git_tree_changed", "iterations", "wall_time_s", "validation",
                "train_settings"):
        assert key in ckpt, key
    assert ckpt["iterations"] == 12 and ckpt["wall_time_s"] > 0
    assert ckpt["prior"]["mean"].shape == (64,) and ckpt["prior"]["cov"].shape == (64, 64)
    assert 0 <= ckpt["validation"]["accuracy"] <= 1
    assert ckpt["train_settings"]["lr"] == settings.lr


def test_checkpoint_round_trip(tiny_run, tmp_path):
    result, _, _ = tiny_run
    gen = LayoutGenerator.load(result.checkpoint_path)
    model = gen.model
    prior = {"mean": gen.prior_mean.float(), "cov": gen.prior_cov.float()}
    path = tmp_path / "again.pt"
    atomic_save(build_checkpoint(model, prior=prior, room_sizes=gen.room_sizes,
                                 weights_dtype="float32"), path)
    again = LayoutGenerator.load(path)
    for (k, a), (_, b) in zip(model.state_dict().items(), again.model.state_dict().items()):
        assert torch.equal(a, b), k
    lay = bedroom_layout(np.random.default_rng(5))
    g = graph_of(lay)
    one = gen.sample(g, 3, seed=4, room_size=lay.room_size)
    two = again.sample(g, 3, seed=4, room_size=lay.room_size)
    assert [l.to_json() for l in one] == [l.to_json() for l in two]


def test_float16_checkpoint_loads_as_float32(tiny_run, tmp_path):
    result, _, _ = tiny_run
    gen = LayoutGenerator.load(result.checkpoint_path)
    path = tmp_path / "half.pt"
    atomic_save(build_checkpoint(gen.model, prior={"mean": gen.prior_mean.float(),
                                                   "cov": gen.prior_cov.float()},
                                 room_sizes=gen.room_sizes, weights_dtype="float16"), path)
    half = LayoutGenerator.load(path)
    assert all(p.dtype == torch.float32 for p in half.model.parameters())
    for (k, a), (_, b) in zip(gen.model.state_dict().items(), half.model.state_dict().items()):
        if a.is_floating_point():
            assert torch.allclose(a, b, rtol=1e-3, atol=1e-4), k


def test_same_seed_same_samples(tiny_run):
    gen = LayoutGenerator.load(tiny_run[0].checkpoint_path)
    g = graph_of(bedroom_layout(np.random.default_rng(1)))
    for prior in ("fitted", "normal"):
        a = gen.sample(g, 4, seed=7, prior=prior)
        b = gen.sample(g, 4, seed=7, prior=prior)
        c = gen.sample(g, 4, seed=8, prior=prior)
        assert [l.to_json() for l in a] == [l.to_json() for l in b]
        assert [l.to_json() for l in a] != [l.to_json() for l in c]
    # room sizes drawn from the training rooms when not given
    sizes = {l.room_size for l in gen.sample(g, 6, seed=3)}
    train_sizes = {tuple(float(v) for v in r) for r in gen.room_sizes}
    assert sizes <= train_sizes


def test_sample_decode_encode_interpolate_shapes(tiny_run):
    gen = LayoutGenerator.load(tiny_run[0].checkpoint_path)
    lay = bedroom_layout(np.random.default_rng(2))
    g = graph_of(lay)
    z = gen.prior_sample(g, 3, seed=0)
    assert z.shape == (3, 5, 64)
    zg = z[0].clone().requires_grad_(True)
    boxes, logits = gen.decode(g, zg, lay.room_size)
    assert boxes.shape == (5, 6) and logits.shape == (5, 24)
    boxes.sum().backward()
    assert zg.grad is not None and torch.isfinite(zg.grad).all() and zg.grad.abs().sum() > 0
    b3, l3 = gen.decode(g, z, lay.room_size)
    assert b3.shape == (3, 5, 6) and torch.allclose(b3[0], boxes.detach(), atol=1e-5)
    mu, logvar = gen.encode(g, lay)
    assert mu.shape == logvar.shape == (5, 64)
    path = gen.interpolate(g, z[0], z[1], steps=4, room_size=lay.room_size)
    assert len(path) == 4 and all(isinstance(p, Layout) for p in path)
    direct = gen.sample_batch([g], [z[0]], [lay.room_size])[0]
    assert np.allclose(path[0].boxes, direct.boxes, atol=1e-5)  # batch size changes rounding only
    assert np.array_equal(path[0].angle_bins, direct.angle_bins)


def test_samples_follow_requested_room(tiny_run):
    gen = LayoutGenerator.load(tiny_run[0].checkpoint_path)
    g = graph_of(bedroom_layout(np.random.default_rng(3)))
    for lay in gen.sample(g, 3, seed=0, room_size=(3.0, 3.2, 2.5)):
        assert lay.room_size == (3.0, 3.2, 2.5)
        assert [o.cls for o in lay.objects] == [o.cls for o in g.objects]


def test_resume_continues_exactly(tiny_data, tiny_run, tmp_path):
    """12 steps in one go == 6 steps, then resumed for 6 (same weights)."""
    train_set, val_set, cutoffs = tiny_data
    result, settings, _ = tiny_run
    train(settings, out=tmp_path / "a.pt", state=tmp_path / "a.state.pt", train_layouts=train_set,
          val_layouts=val_set, cutoffs=cutoffs, progress=False, stop_after=6)
    resumed = train(settings, out=tmp_path / "b.pt", state=tmp_path / "b.state.pt",
                    resume=tmp_path / "a.state.pt", train_layouts=train_set, val_layouts=val_set,
                    cutoffs=cutoffs, progress=False)
    assert resumed.iterations == 12
    full = torch.load(result.state_path, weights_only=True)["checkpoint"]["state_dict"]
    again = torch.load(resumed.state_path, weights_only=True)["checkpoint"]["state_dict"]
    for k in full:
        assert torch.allclose(full[k].float(), again[k].float(), atol=1e-6), k


def test_init_from_starts_at_the_parent_weights_and_records_it(tiny_data, tiny_run, tmp_path):
    """``init_from``: step 0 of the new run is the parent's model (zero steps change nothing),
    training moves on from there, the checkpoint names its parent, and a mismatched model kind
    is refused."""
    train_set, val_set, cutoffs = tiny_data
    result, settings, _ = tiny_run
    data = dict(train_layouts=train_set, val_layouts=val_set, cutoffs=cutoffs, progress=False)
    parent = torch.load(result.checkpoint_path, weights_only=True)
    same = train(settings, out=tmp_path / "c.pt", state=tmp_path / "c.state.pt",
                 init_from=result.checkpoint_path, stop_after=0, **data)
    again = torch.load(same.checkpoint_path, weights_only=True)
    for k, v in parent["state_dict"].items():
        assert torch.equal(v, again["state_dict"][k]), k
    assert again["parent"]["path"] == str(result.checkpoint_path)
    assert again["parent"]["iterations"] == parent["iterations"] == 12
    moved = train(settings, out=tmp_path / "d.pt", state=tmp_path / "d.state.pt",
                  init_from=result.checkpoint_path, **data)
    after = torch.load(moved.checkpoint_path, weights_only=True)["state_dict"]
    assert any(not torch.equal(parent["state_dict"][k], after[k]) for k in after
               if after[k].is_floating_point())
    gcn = TrainSettings(**{**settings.__dict__, "model": "gcn"})
    with pytest.raises(InputError, match="--init-from.*'sln' model"):
        train(gcn, out=tmp_path / "e.pt", state=tmp_path / "e.state.pt",
              init_from=result.checkpoint_path, **data)
    assert not (tmp_path / "e.pt").exists()


@pytest.mark.parametrize("kwargs", [dict(model_kwargs={"pair_layers": -1}),
                                    dict(model_kwargs={"pair_layers": 1.5}),
                                    dict(model_kwargs={"pair_layers": 2}, box_coding="room")])
def test_train_settings_refuse_bad_pair_layers(kwargs):
    with pytest.raises(InputError, match="--pair-layers"):
        TrainSettings(**kwargs)


def test_init_from_grows_pair_layers_and_the_run_trains_them(tiny_data, tiny_run, tmp_path):
    """``--pair-layers`` on an ``--init-from`` run: the parent's weights are kept, the new
    layers train, the checkpoint records them and loads back as a generator."""
    train_set, val_set, cutoffs = tiny_data
    result, settings, _ = tiny_run
    data = dict(train_layouts=train_set, val_layouts=val_set, cutoffs=cutoffs, progress=False)
    grown = TrainSettings(**{**settings.__dict__, "iters": 4,
                             "model_kwargs": {**SMALL, "pair_layers": 1}})
    run = train(grown, out=tmp_path / "p.pt", state=tmp_path / "p.state.pt",
                init_from=result.checkpoint_path, **data)
    ckpt = torch.load(run.checkpoint_path, weights_only=True)
    assert ckpt["model_kwargs"]["pair_layers"] == 1
    move = ckpt["state_dict"]["decoder.pairs.0.move.weight"]
    assert move.abs().sum() > 0  # zero at the start, trained since
    gen = LayoutGenerator.load(run.checkpoint_path)
    assert len(gen.sample(graph_of(train_set[0]), 2, seed=0)) == 2
    narrower = TrainSettings(**{**settings.__dict__, "model_kwargs": {**SMALL, "num_layers": 1}})
    with pytest.raises(InputError, match="pair-layers"):
        train(narrower, out=tmp_path / "q.pt", state=tmp_path / "q.state.pt",
              init_from=result.checkpoint_path, **data)


def test_gcn_fitted_prior_is_deterministic(tiny_data):
    train_set, _, cutoffs = tiny_data
    torch.manual_seed(0)
    model = LayoutModel(SLNConfig(kind="gcn", **SMALL))
    prior = fit_prior(model, train_set, 8, 0, cutoffs=cutoffs)
    assert torch.count_nonzero(prior["cov"]) == 0
    gen = LayoutGenerator(model, prior_mean=prior["mean"], prior_cov=prior["cov"],
                          room_sizes=torch.tensor([[4.0, 4.0, 2.7]]))
    g = graph_of(train_set[0])
    a = gen.sample(g, 3, seed=0)  # GCN: all samples identical
    assert len({json.dumps(l.to_json()) for l in a}) == 1
    b = gen.sample(g, 3, seed=0, prior="normal")  # GCN+noise: the noise reaches the output
    assert len({json.dumps(l.to_json()["objects"]) for l in b}) > 1
    with pytest.raises(InputError, match="no encoder"):
        gen.encode(g, train_set[0])


def test_validation_graphs_fixed(tiny_data):
    _, val_set, cutoffs = tiny_data
    a, _ = validation_graphs(val_set, 5, 11, cutoffs)
    b, _ = validation_graphs(val_set, 5, 11, cutoffs)
    assert [g.to_json() for g in a] == [g.to_json() for g in b]


# ----------------------------------------------------------------------------------- errors
def test_unknown_class_or_predicate_is_a_clear_error(tiny_run):
    gen = LayoutGenerator.load(tiny_run[0].checkpoint_path)
    with pytest.raises(InputError, match="unknown object class 'spaceship'"):
        gen.sample({"objects": ["double_bed", "spaceship"], "relations": []}, 1, 0)
    with pytest.raises(InputError, match="unknown predicate 'levitating above'"):
        gen.sample({"objects": ["double_bed", "nightstand"],
                    "relations": [["nightstand", "levitating above", "double_bed"]]}, 1, 0)


def test_vocabulary_mismatch_is_a_clear_error(tiny_run, tmp_path):
    ckpt = torch.load(tiny_run[0].checkpoint_path, weights_only=True)
    ckpt["vocabulary"]["object_classes"] = ckpt["vocabulary"]["object_classes"] + ["spaceship"]
    path = tmp_path / "other_vocab.pt"
    torch.save(ckpt, path)
    with pytest.raises(InputError, match="vocabulary 'object_classes' does not match"):
        LayoutGenerator.load(path)


def test_missing_or_foreign_checkpoint(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        LayoutGenerator.load(tmp_path / "nope.pt")
    torch.save({"weights": torch.zeros(2)}, tmp_path / "foreign.pt")
    with pytest.raises(InputError, match="not an sln-mitsuba checkpoint"):
        LayoutGenerator.load(tmp_path / "foreign.pt")


def test_bad_prior_and_room_size(tiny_run):
    gen = LayoutGenerator.load(tiny_run[0].checkpoint_path)
    g = graph_of(bedroom_layout(np.random.default_rng(0)))
    with pytest.raises(InputError, match="prior"):
        gen.sample(g, 1, 0, prior="uniform")
    with pytest.raises(InputError, match="room_size"):
        gen.sample(g, 1, 0, room_size=(4.0, -1.0, 2.7))


# --------------------------------------------------------------------------------- commands
def test_sample_command_on_shipped_checkpoint(tmp_path, capsys, shipped_checkpoint):
    out = tmp_path / "samples"
    assert main(["sample", str(BEDROOM), "-n", "2", "--seed", "0", "--out", str(out)]) == 0
    files = sorted(p.name for p in out.iterdir())
    assert files == ["layout_000.json", "layout_001.json", "sheet.png"]
    graph = load_scene_graph(BEDROOM)
    lay = Layout.from_json(json.loads((out / "layout_000.json").read_text()))
    assert lay.classes == [o.cls for o in graph.objects]


def test_sample_command_notes_layouts_that_still_collide(tmp_path, capsys, shipped_checkpoint):
    """Ten pieces of furniture in a 2.6 x 3.0 m room do not come apart: the command says so on
    stderr (it still writes the layouts); in a roomy room it says nothing."""
    lounge = REPO / "scenes" / "graphs" / "handwritten" / "dev2" / "lounge.json"
    assert main(["sample", str(lounge), "-n", "2", "--seed", "3", "--room-size", "2.6", "3.0",
                 "2.5", "--out", str(tmp_path / "small")]) == 0
    err = capsys.readouterr().err
    assert "note: 2 of 2 layouts still have objects inside one another" in err
    assert "2.6 x 3.0 m room for 10 objects" in err
    assert main(["sample", str(BEDROOM), "-n", "2", "--seed", "0", "--room-size", "5.0", "4.5",
                 "2.7", "--out", str(tmp_path / "roomy")]) == 0
    assert "note:" not in capsys.readouterr().err


def test_sample_command_errors_leave_nothing(tmp_path, capsys, tiny_run):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"objects": ["double_bed", "spaceship"]}))
    out = tmp_path / "never"
    code = main(["sample", str(bad), "-n", "1", "--out", str(out),
                 "--checkpoint", str(tiny_run[0].checkpoint_path)])
    assert code == 2 and not out.exists()
    assert "spaceship" in capsys.readouterr().err
    code = main(["sample", str(BEDROOM), "--out", str(out), "--checkpoint",
                 str(tmp_path / "missing.pt")])
    assert code == 2 and not out.exists()


def test_sample_command_with_tiny_checkpoint(tmp_path, tiny_run):
    out = tmp_path / "s"
    assert main(["sample", str(BEDROOM), "-n", "3", "--seed", "1", "--out", str(out),
                 "--checkpoint", str(tiny_run[0].checkpoint_path),
                 "--room-size", "4", "3.5", "2.7"]) == 0
    assert (out / "sheet.png").stat().st_size > 1000
    first = (out / "layout_000.json").read_text()
    out2 = tmp_path / "s2"
    assert main(["sample", str(BEDROOM), "-n", "3", "--seed", "1", "--out", str(out2),
                 "--checkpoint", str(tiny_run[0].checkpoint_path),
                 "--room-size", "4", "3.5", "2.7"]) == 0
    assert (out2 / "layout_000.json").read_text() == first


@pytest.mark.parametrize("field, value", [
    ("diversity_weight", -0.5), ("diversity_weight", float("nan")), ("diversity_weight", True),
    ("diversity_margin", -1.0), ("diversity_margin", "0.1"),
    ("contact_weight", -1.0), ("free_bits", float("inf")), ("geometry_weight", -2.0),
    ("collision_factor", -1.0), ("collision_factor", float("nan")), ("collision_factor", True),
    ("unrelated_collision_factor", -1.0), ("unrelated_clearance", float("inf")),
])
def test_train_settings_refuse_bad_loss_weights(field, value):
    from pipeline.errors import InputError
    from pipeline.generator.train import TrainSettings

    flag = "--" + field.replace("_", "-")
    with pytest.raises(InputError, match=flag):
        TrainSettings(**{field: value})


def test_training_with_the_diversity_term_logs_it(tiny_data, tmp_path):
    """``diversity_weight`` reaches the loss: the run's history records the term (off: absent)."""
    train_set, val_set, cutoffs = tiny_data
    kw = dict(iters=4, batch_size=8, lr=1e-3, warmup_iters=1, val_every=2, val_graphs=4,
              fit_rooms=16, weights_dtype="float32", model_kwargs=SMALL)
    on = train(TrainSettings(**kw, diversity_weight=1.0, diversity_margin=5.0),
               out=tmp_path / "on.pt", state=tmp_path / "on.state.pt", train_layouts=train_set,
               val_layouts=val_set, cutoffs=cutoffs, progress=False)
    logged = [r for r in torch.load(on.checkpoint_path, weights_only=True)["history"]
              if "diversity" in r]
    # a 5-room margin is never met: the term is 5 minus the mean centre distance
    assert len(logged) == 2 and all(4.0 < r["diversity"] < 5.0 for r in logged)
    assert TrainSettings().diversity_weight == 0.0  # off by default: the shipped recipe


def test_variety_rooms_join_the_training_rooms(tiny_data, tmp_path, monkeypatch):
    """``variety_rooms`` adds that many rooms drawn with the generator's variety (generated once
    into the data cache) to the training rooms; the checkpoint's size statistics count them."""
    from pipeline.data import dataset
    from pipeline.errors import InputError

    monkeypatch.setenv("SLN_DATA_DIR", str(tmp_path / "cache"))
    train_set, val_set, cutoffs = tiny_data
    settings = TrainSettings(iters=2, batch_size=8, lr=1e-3, warmup_iters=1, val_every=2,
                             val_graphs=8, fit_rooms=16, weights_dtype="float32",
                             model_kwargs=SMALL, variety_rooms=6)
    run = train(settings, out=tmp_path / "v.pt", state=tmp_path / "v.state.pt",
                train_layouts=train_set, val_layouts=val_set, cutoffs=cutoffs, progress=False)
    extra = dataset.load_variety_rooms(6)
    assert (tmp_path / "cache" / f"train-variety-seed{dataset.VARIETY_SEED}").is_dir()
    ckpt = torch.load(run.checkpoint_path, weights_only=True)
    stands = sum(c == "nightstand" for lay in [*train_set, *extra] for c in lay.classes)
    assert ckpt["size_ranges"]["nightstand"]["count"] == stands
    assert ckpt["train_settings"]["variety_rooms"] == 6
    # room i does not depend on how many are asked for
    assert [r.to_json() for r in dataset.load_variety_rooms(3)] == [r.to_json() for r in extra[:3]]
    with pytest.raises(InputError, match="--variety-rooms"):
        TrainSettings(variety_rooms=-1)
