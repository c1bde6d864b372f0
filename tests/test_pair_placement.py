"""The decoder's all-pairs placement layers: which pairs they see, that they start as the decoder
they are added to, what they may change, and that a checkpoint grows them."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from pipeline.errors import InputError
from pipeline.generator.model import (LayoutModel, PairPlacement, SLNConfig, collate,
                                      graph_object_pairs)
from pipeline.generator.train import _grown_model
from pipeline.graph import vocab
from pipeline.graph.scene_graph import SceneGraph

SMALL = dict(hidden_dim=32, head_hidden_dim=32, num_layers=2, box_coding="metric")
P = vocab.PREDICATE_INDEX


def _graphs():
    three = SceneGraph.from_json({"objects": [{"class": "double_bed"}, {"class": "nightstand"},
                                              {"class": "wardrobe"}],
                                  "relations": [[1, "right touching", 0], [2, "left of", 0]]})
    two = SceneGraph.from_json({"objects": [{"class": "desk"}, {"class": "chair"}],
                                "relations": [[1, "in front of", 0]]})
    return [three, two]


def _model(pair_layers: int, seed: int = 0) -> LayoutModel:
    torch.manual_seed(seed)
    model = LayoutModel(SLNConfig(**SMALL, pair_layers=pair_layers))
    sizes = np.array([[1.0, 1.0, 1.0]] * model.cfg.num_classes)
    model.set_size_statistics(sizes, sizes * 0.5, sizes * 2)
    return model.eval()


def test_graph_object_pairs_are_every_ordered_pair_within_each_graph():
    batch = collate(_graphs(), [(4, 4, 3), (3, 3, 3)])
    i, j = graph_object_pairs(batch)
    # Nodes: graph 0 objects 0, 1, 2 and its room node 3; graph 1 objects 4, 5, room 6.
    assert list(zip(i.tolist(), j.tolist())) == [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1),
                                                 (4, 5), (5, 4)]


def test_pair_relations_name_the_predicate_and_its_direction():
    batch = collate(_graphs(), [(4, 4, 3), (3, 3, 3)])
    layer = PairPlacement(SLNConfig(**SMALL))
    i, j = graph_object_pairs(batch)
    rel = layer.pair_relations(batch, i, j).tolist()
    n_p, none = len(vocab.PREDICATES), 2 * len(vocab.PREDICATES)
    expected = {(1, 0): P["right touching"], (0, 1): P["right touching"] + n_p,
                (2, 0): P["left of"], (0, 2): P["left of"] + n_p,
                (5, 4): P["in front of"], (4, 5): P["in front of"] + n_p}
    for a, b, r in zip(i.tolist(), j.tolist(), rel):
        assert r == expected.get((a, b), none), (a, b)


def test_pair_layers_start_as_the_decoder_without_them():
    plain = _model(0)
    grown = _grown_model(plain, {"pair_layers": 2}, "test").eval()
    assert grown.cfg.pair_layers == 2 and plain.cfg.pair_layers == 0
    batch = collate(_graphs(), [(4, 4, 3), (3, 3, 3)])
    z = torch.randn(batch.classes.shape[0], 64, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        a, la = plain.decode_params(batch, z)
        b, lb = grown.decode_params(batch, z)
    assert torch.allclose(a, b, atol=1e-6) and torch.equal(la, lb)


def test_more_pair_layers_grow_onto_trained_ones():
    """A checkpoint with pair layers grows more: the trained layers keep their weights and the
    grown model decodes exactly as the checkpoint."""
    two = _model(2)
    for layer in two.decoder.pairs:  # trained-like: a non-zero output
        torch.nn.init.normal_(layer.move.weight, std=0.1, generator=torch.Generator().manual_seed(5))
    four = _grown_model(two, {"pair_layers": 4}, "test").eval()
    assert four.cfg.pair_layers == 4
    for a, b in zip(two.decoder.pairs, four.decoder.pairs):
        assert torch.equal(a.move.weight, b.move.weight)
    assert all(not layer.move.weight.any() for layer in four.decoder.pairs[2:])
    batch = collate(_graphs(), [(4, 4, 3), (3, 3, 3)])
    z = torch.randn(batch.classes.shape[0], 64, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        a, _ = two.decode_params(batch, z)
        b, _ = four.decode_params(batch, z)
        plain, _ = _model(0).decode_params(batch, z)  # the same weights, no pair layers
    assert torch.allclose(a, b, atol=1e-6)
    assert not torch.allclose(a[:, :2], plain[:, :2])  # the trained layers do move boxes


def test_pair_layers_move_plan_centres_only_and_learn():
    model = _model(1)
    layer = model.decoder.pairs[0]
    torch.nn.init.normal_(layer.move.weight, std=0.1, generator=torch.Generator().manual_seed(2))
    batch = collate(_graphs(), [(4, 4, 3), (3, 3, 3)])
    z = torch.randn(batch.classes.shape[0], 64, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        moved, _ = model.decode_params(batch, z)
        layer.move.weight.zero_()
        still, _ = model.decode_params(batch, z)
    assert not torch.allclose(moved[:, :2], still[:, :2])
    assert torch.equal(moved[:, 2:], still[:, 2:])  # bottoms and sizes are the box head's
    # Zero-initialized output, yet the output layer gets a gradient, so the layers can learn.
    params, _ = model.decode_params(batch, z)
    params[:, :2].sum().backward()
    assert layer.move.weight.grad.abs().sum() > 0


def test_pair_layer_message_depends_on_whether_boxes_overlap():
    """Two copies of one pair, one overlapping and one 2 m apart, get different moves: the
    layer sees the geometry, not only the features."""
    layer = PairPlacement(SLNConfig(**SMALL)).eval()
    torch.nn.init.normal_(layer.move.weight, generator=torch.Generator().manual_seed(3))
    nodes = torch.randn(2, SLNConfig(**SMALL).node_dim, generator=torch.Generator().manual_seed(4))
    half = torch.full((2, 2), 0.5)
    z_range = torch.tensor([[0.0, 1.0], [0.0, 1.0]])
    pairs = (torch.tensor([0, 1]), torch.tensor([1, 0]))
    rel = torch.full((2,), 2 * len(vocab.PREDICATES))
    near = layer(nodes, torch.tensor([[1.0, 1.0], [1.5, 1.0]]), half, z_range, pairs, rel)
    far = layer(nodes, torch.tensor([[1.0, 1.0], [3.5, 1.0]]), half, z_range, pairs, rel)
    assert not torch.allclose(near, far)


def test_pair_layers_need_metric_boxes_and_a_count():
    with pytest.raises(ValueError, match="metric"):
        SLNConfig(pair_layers=1, box_coding="room")
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="pair_layers"):
            SLNConfig(box_coding="metric", pair_layers=bad)


def test_grown_model_refuses_other_architecture_changes():
    plain = _model(0)
    with pytest.raises(InputError, match="pair-layers"):
        _grown_model(plain, {"hidden_dim": 64}, "ckpt.pt")
    with pytest.raises(InputError, match="pair-layers"):
        _grown_model(_model(2), {"pair_layers": 1}, "ckpt.pt")
    assert _grown_model(plain, {"pair_layers": 0}, "ckpt.pt") is plain


def test_pair_layers_decode_under_vmap_as_one_by_one():
    """Refinement decodes its attempts under torch.func.vmap, one decoder copy each; the pair
    layers must allow it and give each attempt its own decode."""
    from torch.func import functional_call, vmap

    model = _model(1)
    torch.nn.init.normal_(model.decoder.pairs[0].move.weight, std=0.1,
                          generator=torch.Generator().manual_seed(5))
    batch = collate(_graphs()[:1], [(4, 4, 3)])
    z = torch.randn(2, batch.classes.shape[0], 64, generator=torch.Generator().manual_seed(6))
    copies = {k: v.detach()[None].repeat(2, *([1] * v.dim()))
              for k, v in model.decoder.named_parameters()}
    medians = model.size_log_median[batch.classes]
    with torch.no_grad():
        both, _ = vmap(lambda w, zz: functional_call(model.decoder, w, (batch, zz, medians)))(
            copies, z)
        for a in range(2):
            one, _ = model.decode_params(batch, z[a])
            assert torch.allclose(both[a], one, atol=1e-5)


def test_pair_layer_inference_path_is_the_same_function():
    """Eval mode without autograd writes the pair tensors in place: the plain path's moves to
    float64 rounding, and a whole decode agrees too."""
    cfg = SLNConfig(**SMALL)
    layer = PairPlacement(cfg).double().eval()
    gen = torch.Generator().manual_seed(6)
    for p in layer.parameters():  # a trained-like layer: every weight non-zero
        torch.nn.init.normal_(p, std=0.3, generator=gen)
    nodes = torch.randn(5, cfg.node_dim, dtype=torch.double, generator=gen)
    centre = torch.rand(5, 2, dtype=torch.double, generator=gen) * 3
    half = torch.rand(5, 2, dtype=torch.double, generator=gen) * 0.5 + 0.1
    z_range = torch.tensor([[0.0, 0.5], [0.0, 0.9], [0.5, 0.8], [0.0, 2.0], [0.0, 0.4]],
                           dtype=torch.double)
    i = torch.tensor([0, 0, 1, 1, 2, 3, 4, 4])
    j = torch.tensor([1, 2, 0, 3, 1, 4, 0, 3])
    rel = torch.randint(0, 2 * len(vocab.PREDICATES) + 1, (len(i),), generator=gen)
    with torch.enable_grad():
        plain = layer(nodes, centre, half, z_range, (i, j), rel)
    with torch.no_grad():
        fast = layer(nodes, centre, half, z_range, (i, j), rel)
    assert plain.requires_grad and not fast.requires_grad
    assert torch.allclose(plain, fast, atol=1e-12, rtol=0)
    model = _model(2)
    for layer in model.decoder.pairs:
        torch.nn.init.normal_(layer.move.weight, std=0.1, generator=gen)
    batch = collate(_graphs(), [(4, 4, 3), (3, 3, 3)])
    z = torch.randn(batch.classes.shape[0], 64, generator=gen)
    with torch.enable_grad():
        slow, slow_logp = model.decode_params(batch, z)
    with torch.no_grad():  # float32: the fused oneDNN linears (pipeline.generator.inference_ops)
        quick, quick_logp = model.decode_params(batch, z)
    assert torch.allclose(slow, quick, atol=1e-5, rtol=0)
    assert torch.allclose(slow_logp, quick_logp, atol=1e-5, rtol=0)
