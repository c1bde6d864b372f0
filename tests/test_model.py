"""3D-SLN network: shapes, the graph convolution against its loop reference, training, checkpoints."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from pipeline.graph import vocab
from pipeline.data.layout import Layout, LayoutObject
from pipeline.generator.model import (LayoutModel, SLNConfig, TripleGraphConv, collate,
    sanitize_boxes)
from pipeline.graph.scene_graph import GraphObject, SceneGraph


def randomize_batch_norms(module: torch.nn.Module, affine: bool = False) -> None:
    """Non-trivial batch-norm statistics (and affine parameters), then eval mode: what the
    inference paths fold into their linears."""
    with torch.no_grad():
        for m in module.modules():
            if isinstance(m, torch.nn.BatchNorm1d):
                m.running_mean.uniform_(-1, 1)
                m.running_var.uniform_(0.5, 2.0)
                if affine:
                    m.weight.uniform_(0.5, 1.5)
                    m.bias.uniform_(-0.5, 0.5)
    module.eval()


def reference_graph_conv(conv: TripleGraphConv, nodes, preds, triples):
    """Slow, obvious version of ``conv(nodes, preds, triples)`` for tests (pure Python loops).

    The MLPs are applied to the stacked rows (BatchNorm needs a batch), but gathering the triple
    inputs and average-pooling the messages into nodes are explicit loops.
    """
    rows = [torch.cat([nodes[int(t[0])], preds[k], nodes[int(t[2])]]) for k, t in enumerate(triples)]
    out = conv.net1(torch.stack(rows))
    d, p = conv.node_dim, conv.pred_dim
    pooled = []
    for i in range(nodes.shape[0]):
        msgs = []
        for k, t in enumerate(triples):
            if int(t[0]) == i:
                msgs.append(out[k, :d])
            if int(t[2]) == i:
                msgs.append(out[k, d + p:])
        pooled.append(torch.stack(msgs).mean(0) if msgs else torch.zeros(d, dtype=nodes.dtype))
    return conv.net2(torch.stack(pooled)), out[:, d:d + p]


def bedroom_layout(rng: np.random.Generator) -> Layout:
    """A tiny hand-made bedroom: bed against the back wall, night stands, a lamp, a wardrobe."""
    X, Y = rng.uniform(4.0, 5.0), rng.uniform(3.0, 5.0)
    bx = rng.uniform(1.4, X - 2.1)
    objs = (
        LayoutObject("double_bed", (bx, Y - 2.0, 0, bx + 1.6, Y, 0.5), 0),
        LayoutObject("nightstand", (bx - 0.5, Y - 0.5, 0, bx, Y, 0.5), 0),
        LayoutObject("nightstand", (bx + 1.6, Y - 0.5, 0, bx + 2.1, Y, 0.5), 0),
        LayoutObject("table_lamp", (bx - 0.4, Y - 0.4, 0.5, bx - 0.1, Y - 0.1, 0.9), 0),
        LayoutObject("wardrobe", (0, 0, 0, 1.2, 0.6, 2.0), int(rng.integers(0, 2)) * 12),
    )
    return Layout((X, Y, 2.7), objs)


def tiny_graph() -> SceneGraph:
    return SceneGraph(
        (GraphObject("double_bed"), GraphObject("nightstand"), GraphObject("table_lamp", "small")),
        ((1, "right touching", 0), (2, "on", 1)),
    )


def assert_close(a: torch.Tensor, b: torch.Tensor, tol: float, what: str) -> None:
    a, b = a.detach(), b.detach()
    diff = (a - b).abs()
    scale = b.abs().clamp(min=2e-2)
    rel = diff / scale
    worst = int(rel.argmax())
    assert float(rel.max()) <= tol, (
        f"{what}: max relative difference {float(rel.max()):.3g} at flat index {worst} "
        f"({float(a.flatten()[worst]):.6g} vs {float(b.flatten()[worst]):.6g})"
    )


# ----------------------------------------------------------------------------------- shapes
def test_collate_offsets_and_room_node():
    g1, g2 = tiny_graph(), SceneGraph((GraphObject("desk"), GraphObject("chair")),
                                      ((1, "in front of", 0),))
    b = collate([g1, g2], [(4, 4, 2.7), (3, 3, 2.5)])
    assert b.classes.shape == (3 + 1 + 2 + 1,)
    assert b.is_room.tolist() == [False, False, False, True, False, False, True]
    # triples: g1 has 2 relations + 3 room edges, g2 1 relation + 2 room edges, offsets applied
    assert b.triples.shape == (2 + 3 + 1 + 2, 3)
    assert b.triples[5].tolist() == [4 + 1, vocab.PREDICATE_INDEX["in front of"], 4 + 0]
    assert b.triples[-1].tolist() == [5, 0, 6]  # chair -> room node of g2
    assert b.node_to_graph.tolist() == [0, 0, 0, 0, 1, 1, 1]
    assert b.num_objects == (3, 2)


def test_forward_shapes():
    torch.manual_seed(0)
    model = LayoutModel(SLNConfig())
    lay = [bedroom_layout(np.random.default_rng(i)) for i in range(3)]
    graphs = [SceneGraph(tuple(GraphObject(o.cls) for o in l.objects), ((1, "left of", 0),))
              for l in lay]
    batch = collate(graphs, [l.room_size for l in lay], lay)
    n = batch.classes.shape[0]
    mu, logvar = model.encode(batch)
    assert mu.shape == logvar.shape == (n, 64)
    boxes, logp = model.decode(batch, mu)
    assert boxes.shape == (n, 6) and logp.shape == (n, 24)
    assert torch.allclose(logp.exp().sum(1), torch.ones(n), atol=1e-5)
    terms = model.loss(batch)
    assert all(torch.isfinite(t) for t in (terms.total, terms.box, terms.angle, terms.kl))


def test_config_embedding_sizes():
    model = LayoutModel(SLNConfig())
    enc, dec = model.encoder, model.decoder
    assert enc.embed.cls.embedding_dim == 48 and enc.embed.attr.embedding_dim == 16
    assert enc.box.in_features == 6 and enc.box.out_features == 48
    assert enc.angle.embedding_dim == 16 and enc.embed.pred.embedding_dim == 128
    assert len(enc.gconv.layers) == len(dec.gconv.layers) == 5
    assert enc.embed is not dec.embed  # separate embeddings for encoder and decoder
    assert not hasattr(dec, "box_embedding") and not hasattr(dec, "angle_embedding")
    gcn = LayoutModel(SLNConfig(kind="gcn"))
    assert gcn.encoder is None
    with pytest.raises(ValueError, match="kind"):
        SLNConfig(kind="vae")


# ------------------------------------------------------------------------- graph convolution
@pytest.mark.parametrize("training", [True, False])
def test_graph_conv_matches_loop_reference(training):
    torch.manual_seed(1)
    conv = TripleGraphConv(node_dim=8, pred_dim=6, hidden_dim=16).double()
    if not training:  # give BatchNorm non-trivial running statistics first
        conv.train()
        for _ in range(3):
            conv(torch.randn(7, 8, dtype=torch.double), torch.randn(9, 6, dtype=torch.double),
                 torch.randint(0, 7, (9, 3)))
    conv.train(training)
    # node 6 is in no triple (its pooled message is zero); triples repeat nodes and pairs
    triples = torch.tensor([[0, 1, 1], [1, 2, 0], [2, 0, 3], [3, 4, 4], [4, 1, 0], [5, 3, 0],
                            [0, 2, 1], [2, 1, 5]])
    nodes = torch.randn(7, 8, dtype=torch.double, requires_grad=True)
    preds = torch.randn(len(triples), 6, dtype=torch.double, requires_grad=True)
    w_n = torch.randn(7, 8, dtype=torch.double)
    w_p = torch.randn(len(triples), 6, dtype=torch.double)

    out_n, out_p = conv(nodes, preds, triples)
    ref_n, ref_p = reference_graph_conv(conv, nodes, preds, triples)
    assert_close(out_n, ref_n, 1e-9, "node outputs")
    assert_close(out_p, ref_p, 1e-9, "predicate outputs")

    grads = torch.autograd.grad((out_n * w_n).sum() + (out_p * w_p).sum(),
                                [nodes, preds] + list(conv.parameters()))
    ref_grads = torch.autograd.grad((ref_n * w_n).sum() + (ref_p * w_p).sum(),
                                    [nodes, preds] + list(conv.parameters()))
    for i, (g, r) in enumerate(zip(grads, ref_grads)):
        assert_close(g, r, 1e-8, f"gradient {i}")


def test_graph_conv_inference_path_is_the_same_function():
    """Eval mode without autograd takes the folded, per-node path: the loop reference's values
    (in float64 to rounding), with or without the new predicates."""
    torch.manual_seed(4)
    conv = TripleGraphConv(node_dim=8, pred_dim=6, hidden_dim=16).double()
    randomize_batch_norms(conv, affine=True)
    triples = torch.tensor([[0, 1, 1], [1, 2, 0], [2, 0, 3], [3, 4, 4], [4, 1, 0], [5, 3, 0],
                            [0, 2, 1], [2, 1, 5]])
    nodes = torch.randn(7, 8, dtype=torch.double)
    preds = torch.randn(len(triples), 6, dtype=torch.double)
    ref_n, ref_p = reference_graph_conv(conv, nodes, preds, triples)
    with torch.no_grad():
        out_n, out_p = conv(nodes, preds, triples)
        last_n, none = conv(nodes, preds, triples, need_preds=False)
    assert_close(out_n, ref_n, 1e-12, "node outputs")
    assert_close(out_p, ref_p, 1e-12, "predicate outputs")
    assert_close(last_n, ref_n, 1e-12, "node outputs without predicates")
    assert none is None
    with torch.no_grad():  # vmap over the nodes alone (weights and predicates shared)
        batched = torch.stack([nodes, nodes.flip(0)])
        out_v = torch.func.vmap(lambda x: conv(x, preds, triples, need_preds=False)[0])(batched)
        ref_flip, _ = reference_graph_conv(conv, nodes.flip(0), preds, triples)
    assert_close(out_v[0], ref_n, 1e-12, "vmapped node outputs")
    assert_close(out_v[1], ref_flip, 1e-12, "vmapped node outputs, second row")
    with torch.enable_grad():  # with autograd: the plain path, predicates always computed
        grad_n, grad_p = conv(nodes, preds, triples, need_preds=False)
    assert grad_p is not None
    assert_close(grad_n, ref_n, 1e-12, "autograd path")


def test_graph_conv_inference_path_sees_every_weight_change():
    """The inference path folds its batch norms once per weight version: an in-place update
    (an optimizer step), a loaded state dict and weights swapped in by ``functional_call``
    are all used at once, never a stale fold. Node and predicate widths are equal here, the
    case where the messages are pooled from a view of the product."""
    from torch.func import functional_call

    torch.manual_seed(7)
    conv = TripleGraphConv(node_dim=6, pred_dim=6, hidden_dim=10).double()
    randomize_batch_norms(conv)
    triples = torch.tensor([[0, 1, 1], [1, 2, 0], [2, 0, 3], [3, 4, 2], [0, 2, 3]])
    nodes = torch.randn(5, 6, dtype=torch.double)  # node 4 receives no message
    preds = torch.randn(len(triples), 6, dtype=torch.double)

    def check(what):
        ref_n, ref_p = reference_graph_conv(conv, nodes, preds, triples)
        with torch.no_grad():
            out_n, out_p = conv(nodes, preds, triples)
        assert_close(out_n, ref_n, 1e-12, what)
        assert_close(out_p, ref_p, 1e-12, what)
        return out_n

    first = check("fresh")
    assert torch.equal(first, check("cached"))
    with torch.no_grad():
        conv.net1[0].weight.mul_(1.5)
        conv.net2[1].running_var.add_(0.3)
    changed = check("after in-place updates")
    assert not torch.allclose(changed, first)
    conv.load_state_dict({k: v * 0.9 if v.is_floating_point() else v
                          for k, v in conv.state_dict().items()})
    check("after load_state_dict")
    swapped = {k: v.detach() + 0.05 for k, v in conv.named_parameters()}
    with torch.no_grad():
        out_swapped, _ = functional_call(conv, swapped, (nodes, preds, triples))
    other = TripleGraphConv(node_dim=6, pred_dim=6, hidden_dim=10).double()
    other.load_state_dict(conv.state_dict())
    other.load_state_dict(swapped, strict=False)
    other.eval()
    assert_close(out_swapped, reference_graph_conv(other, nodes, preds, triples)[0], 1e-12,
                 "weights swapped in by functional_call")
    check("the module's own weights again")


def test_model_encodes_and_decodes_the_same_with_and_without_autograd():
    torch.manual_seed(5)
    model = LayoutModel(SLNConfig()).eval()
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm1d):
                m.running_mean.uniform_(-0.2, 0.2)
                m.running_var.uniform_(0.5, 2.0)
    lay = [bedroom_layout(np.random.default_rng(i)) for i in range(2)]
    graphs = [SceneGraph(tuple(GraphObject(o.cls) for o in l.objects), ((1, "left of", 0),))
              for l in lay]
    batch = collate(graphs, [l.room_size for l in lay], lay)
    z = torch.randn(batch.classes.shape[0], 64)
    with torch.no_grad():
        fast = model.decode(batch, z) + model.encode(batch)
    plain = model.decode(batch, z) + model.encode(batch)  # autograd on: the per-triple path
    for what, a, b in zip(("boxes", "angle log-probabilities", "posterior means",
                           "posterior log-variances"), fast, plain):
        assert_close(a, b, 1e-5, what)


def test_batched_graphs_decode_like_single_graphs():
    """Concatenating graphs with offsets must not mix them (eval-mode BatchNorm)."""
    torch.manual_seed(2)
    model = LayoutModel(SLNConfig()).eval()
    g1 = tiny_graph()
    g2 = SceneGraph((GraphObject("desk"), GraphObject("chair")), ((1, "in front of", 0),))
    sizes = [(4.0, 4.0, 2.7), (3.0, 3.5, 2.5)]
    both = collate([g1, g2], sizes)
    z = torch.randn(both.classes.shape[0], 64)
    with torch.no_grad():
        boxes, logp = model.decode(both, z)
        b1, l1 = model.decode(collate([g1], sizes[:1]), z[:4])
        b2, l2 = model.decode(collate([g2], sizes[1:]), z[4:])
    assert_close(boxes, torch.cat([b1, b2]), 1e-5, "boxes")
    assert_close(logp, torch.cat([l1, l2]), 1e-5, "angle log-probabilities")


def test_room_size_conditions_the_decoder():
    """The room node carries the room size: it reaches every decoded box (gradient non-zero)."""
    torch.manual_seed(3)
    model = LayoutModel(SLNConfig()).eval()
    g = tiny_graph()
    from dataclasses import replace

    batch = collate([g], [(3, 3, 2.5)])
    size = batch.room_size.clone().requires_grad_(True)
    boxes, _ = model.decode(replace(batch, room_size=size), torch.randn(4, 64))
    (grad,) = torch.autograd.grad(boxes[:3].sum(), size)
    assert float(grad.abs().sum()) > 0
    nodes = model.decoder.embed.nodes(batch, torch.zeros(4, 64))
    other = model.decoder.embed.nodes(collate([g], [(6, 5, 3.0)]), torch.zeros(4, 64))
    assert torch.equal(nodes[:3], other[:3]) and not torch.equal(nodes[3], other[3])


# ---------------------------------------------------------------------------------- training
def test_loss_decreases_on_tiny_set():
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    lays = [bedroom_layout(rng) for _ in range(8)]
    graphs = [SceneGraph(tuple(GraphObject(o.cls) for o in l.objects),
                         ((1, "right touching", 0), (2, "left touching", 0), (3, "on", 1)))
              for l in lays]
    batch = collate(graphs, [l.room_size for l in lays], lays)
    model = LayoutModel(SLNConfig(hidden_dim=64, head_hidden_dim=64))  # small: a fast test
    opt = torch.optim.Adam(model.parameters(), lr=2e-3)
    gen = torch.Generator().manual_seed(0)
    first = None
    for _ in range(30):
        terms = model.loss(batch, generator=gen)
        first = first if first is not None else terms.as_floats()
        opt.zero_grad()
        terms.total.backward()
        opt.step()
    last = terms.as_floats()
    assert last["total"] < 0.5 * first["total"], (first, last)
    assert last["box"] < first["box"] and last["angle"] < first["angle"]


def test_room_node_excluded_from_losses():
    """Changing the room node's (meaningless) box target must not change the loss."""
    torch.manual_seed(0)
    lay = bedroom_layout(np.random.default_rng(0))
    g = SceneGraph(tuple(GraphObject(o.cls) for o in lay.objects), ())
    batch = collate([g], [lay.room_size], [lay])
    model = LayoutModel(SLNConfig(kind="gcn"))
    a = model.loss(batch, generator=torch.Generator().manual_seed(0)).total
    boxes = batch.boxes.clone()
    boxes[batch.is_room] = 5.0
    from dataclasses import replace
    b = model.loss(replace(batch, boxes=boxes), generator=torch.Generator().manual_seed(0)).total
    assert torch.equal(a, b)


def test_sanitize_boxes_orders_and_floors():
    b = sanitize_boxes(np.array([[0.5, 0.2, 0.0, 0.1, 0.6, 0.3], [0.3, 0.3, 0.3, 0.3, 0.3, 0.3]]),
                       0.01)
    assert np.all(b[:, 3:] - b[:, :3] >= 0.01 - 1e-12)
    assert np.allclose(b[0], [0.1, 0.2, 0.0, 0.5, 0.6, 0.3])


def _graph_of(lay):
    return SceneGraph(tuple(GraphObject(o.cls) for o in lay.objects),
                      ((1, "right touching", 0), (2, "left touching", 0), (3, "on", 1)))


def _metric_model():
    torch.manual_seed(0)
    cfg = SLNConfig(hidden_dim=32, head_hidden_dim=32, num_layers=2, class_dim=16,
                    attribute_dim=8, box_dim=16, angle_dim=8, latent_dim=24, predicate_dim=32,
                    box_coding="metric")
    model = LayoutModel(cfg)
    n = cfg.num_classes
    model.set_size_statistics(np.full((n, 3), 0.8), np.full((n, 3), 0.2), np.full((n, 3), 2.5))
    return model


def test_metric_coding_round_trip_and_sizes_in_metres():
    from pipeline.generator.model import boxes_to_params, params_to_boxes

    rng = np.random.default_rng(0)
    lay = bedroom_layout(rng)
    model = _metric_model()
    batch = collate([_graph_of(lay)], [lay.room_size], [lay])
    room = batch.room_size[batch.node_to_graph]
    med = model.size_log_median[batch.classes]
    params = boxes_to_params(batch.boxes, room, med)
    obj = batch.object_mask
    back = params_to_boxes(params, room, med)
    assert torch.allclose(back[obj], batch.boxes[obj], atol=1e-5)
    # The same parameters give the same metric size in a room twice as large.
    big = params_to_boxes(params, room * 2, med)
    size = (back[:, 3:] - back[:, :3]) * room
    size_big = (big[:, 3:] - big[:, :3]) * room * 2
    assert torch.allclose(size[obj], size_big[obj], atol=1e-5)
    # Centres stay at the same fraction of the room.
    assert torch.allclose(((big[:, :2] + big[:, 3:5]) / 2)[obj], ((back[:, :2] + back[:, 3:5]) / 2)[obj])


def test_metric_model_decodes_boxes_and_trains_with_hinges():
    from pipeline.generator.model import GeometryWeights

    rng = np.random.default_rng(1)
    lays = [bedroom_layout(rng) for _ in range(4)]
    model = _metric_model()
    batch = collate([_graph_of(lay) for lay in lays], [lay.room_size for lay in lays], lays)
    terms = model.loss(batch, 0.1, generator=torch.Generator().manual_seed(0), free_bits=0.05,
                       geometry=GeometryWeights())
    values = terms.as_floats()
    assert set(values) >= {"relation", "collision", "room", "size"}
    assert all(np.isfinite(v) for v in values.values())
    terms.total.backward()
    grads = [p.grad for p in model.decoder.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
    boxes, logp = model.decode(batch, torch.zeros(batch.classes.shape[0], 24))
    obj = batch.object_mask
    assert (boxes[obj, 3:] > boxes[obj, :3]).all()  # metric coding: never inverted


def _losses_without_and_with(seed: int, **weights):
    """(model, batch, loss with the default GeometryWeights, loss with ``weights``) of four
    random bedrooms, both losses drawing the same noise."""
    from pipeline.generator.model import GeometryWeights

    rng = np.random.default_rng(seed)
    lays = [bedroom_layout(rng) for _ in range(4)]
    model = _metric_model()
    batch = collate([_graph_of(lay) for lay in lays], [lay.room_size for lay in lays], lays)
    g = lambda: torch.Generator().manual_seed(0)  # noqa: E731
    off = model.loss(batch, 0.1, generator=g(), geometry=GeometryWeights())
    on = model.loss(batch, 0.1, generator=g(), geometry=GeometryWeights(**weights))
    return model, batch, off, on


def test_diversity_term_adds_a_second_prior_decode_and_trains():
    from pipeline.generator.model import GeometryWeights

    model, batch, off, on = _losses_without_and_with(3, diversity=2.0, diversity_margin=10.0)
    assert off.diversity is None and "diversity" not in off.as_floats()
    # a 10-room margin is never met: the term is 10 minus the mean centre distance, > 9
    assert 9.0 < float(on.diversity.detach()) < 10.0
    extra = float((on.total - off.total).detach())
    assert extra == pytest.approx(2.0 * float(on.diversity.detach()), rel=1e-5)
    on.total.backward()
    assert all(torch.isfinite(p.grad).all() for p in model.decoder.parameters()
               if p.grad is not None)
    # without prior samples there is no pair to compare
    none = model.loss(batch, 0.1, generator=torch.Generator().manual_seed(0),
                      geometry=GeometryWeights(prior_samples=False, diversity=2.0))
    assert none.diversity is None


def test_wall_term_holds_wall_furniture_whose_back_is_at_a_wall(monkeypatch):
    from pipeline.generator import box_losses
    from pipeline.generator.model import GeometryWeights

    rng = np.random.default_rng(5)
    lays = [bedroom_layout(rng) for _ in range(4)]
    model = _metric_model()
    batch = collate([_graph_of(lay) for lay in lays], [lay.room_size for lay in lays], lays)
    seen = []
    real = box_losses.wall_gap

    reaches = []

    def spy(boxes, room, sides, backed, objects, reach=0.0):
        reaches.append(reach)
        seen.append((sides.clone(), backed.clone(),
                     real(boxes, room, sides, backed, objects, reach=reach)))
        return seen[-1][2]

    monkeypatch.setattr(box_losses, "wall_gap", spy)
    g = lambda: torch.Generator().manual_seed(0)  # noqa: E731
    off = model.loss(batch, 0.1, generator=g(), geometry=GeometryWeights())
    assert off.wall is None and "wall" not in off.as_floats() and not seen
    on = model.loss(batch, 0.1, generator=g(), geometry=GeometryWeights(wall=2.0))
    # the posterior decode towards the ground truth's walls, the prior decode towards its own;
    # both over exactly the wall furniture whose ground-truth back is at a wall
    room = model._node_rooms(batch)
    gt_m = batch.boxes * torch.cat([room, room], 1)
    gt_sides = torch.round(batch.angles.float() / 6).long() % 4
    wall_class = torch.tensor([vocab.OBJECT_CLASSES[c] in vocab.WALL_CLASSES
                               for c in batch.classes.tolist()])
    want = (batch.object_mask & wall_class
            & (box_losses.back_gaps(gt_m, room, gt_sides).abs() < 0.03))
    assert len(seen) == 2 and want.any() and all(torch.equal(b, want) for _, b, _ in seen)
    assert torch.equal(seen[0][0], gt_sides)
    assert float(on.wall.detach()) == pytest.approx(float((seen[0][2] + seen[1][2]).detach()))
    assert float(on.wall.detach()) > 0  # an untrained decoder leaves them off the walls
    extra = float((on.total - off.total).detach())
    assert extra == pytest.approx(2.0 * float(on.wall.detach()), rel=1e-5)
    on.total.backward()
    assert all(torch.isfinite(p.grad).all() for p in model.decoder.parameters()
               if p.grad is not None)
    # with a reach, only the prior decode's pull is limited to furniture near its wall
    reaches.clear()
    near = model.loss(batch, 0.1, generator=g(), geometry=GeometryWeights(wall=2.0,
                                                                          wall_reach=0.3))
    assert reaches == [0.0, 0.3] and float(near.wall.detach()) <= float(on.wall.detach())


def test_ceiling_term_holds_the_ground_truths_hanging_lamps_up(monkeypatch):
    from pipeline.generator import box_losses
    from pipeline.generator.model import GeometryWeights

    rng = np.random.default_rng(4)
    lays = []
    for _ in range(4):
        lay = bedroom_layout(rng)
        X, Y, Z = lay.room_size
        lamp = LayoutObject("pendant_lamp", (X / 2 - 0.2, Y / 2 - 0.2, Z - 0.6, X / 2 + 0.2,
                                             Y / 2 + 0.2, Z), 0)
        lays.append(Layout(lay.room_size, lay.objects + (lamp,)))
    graphs = [SceneGraph(tuple(GraphObject(o.cls) for o in lay.objects),
                         ((1, "right touching", 0), (2, "left touching", 0), (3, "on", 1)))
              for lay in lays]
    model = _metric_model()
    batch = collate(graphs, [lay.room_size for lay in lays], lays)
    seen = []
    real = box_losses.ceiling_gap

    def spy(boxes, room, hanging, objects):
        seen.append((hanging.clone(), real(boxes, room, hanging, objects)))
        return seen[-1][1]

    monkeypatch.setattr(box_losses, "ceiling_gap", spy)
    g = lambda: torch.Generator().manual_seed(0)  # noqa: E731
    off = model.loss(batch, 0.1, generator=g(), geometry=GeometryWeights())
    assert off.ceiling is None and "ceiling" not in off.as_floats() and not seen
    on = model.loss(batch, 0.1, generator=g(), geometry=GeometryWeights(ceiling=3.0))
    # the posterior and the prior decode, each over exactly the lamps: the only boxes whose
    # top is at the ceiling and bottom off the floor (the wardrobe's top is 0.7 m below)
    lamps = batch.object_mask & (batch.classes == vocab.CLASS_INDEX["pendant_lamp"])
    assert len(seen) == 2 and all(torch.equal(h, lamps) for h, _ in seen)
    assert float(on.ceiling.detach()) == pytest.approx(float((seen[0][1] + seen[1][1]).detach()))
    assert float(on.ceiling.detach()) > 0  # an untrained decoder does not hang them at the ceiling
    extra = float((on.total - off.total).detach())
    assert extra == pytest.approx(3.0 * float(on.ceiling.detach()), rel=1e-5)
    on.total.backward()
    assert all(torch.isfinite(p.grad).all() for p in model.decoder.parameters()
               if p.grad is not None)


def test_aggregate_prior_latents_are_the_posterior_latents_shuffled_among_objects():
    from pipeline.generator.model import LayoutModel

    obj = torch.tensor([True, True, False, True, True, True, False])  # two graphs' rooms: False
    z = torch.randn(7, 5, generator=torch.Generator().manual_seed(1)).requires_grad_()
    normal = LayoutModel._prior_latents(z, obj, torch.Generator().manual_seed(0), "normal")
    # "normal" is the plain draw the loss always made, so earlier runs resume unchanged
    assert torch.equal(normal, torch.randn(7, 5, generator=torch.Generator().manual_seed(0)))
    agg = LayoutModel._prior_latents(z, obj, torch.Generator().manual_seed(0), "aggregate")
    assert not agg.requires_grad  # the prior terms train the decoder, not the encoder
    assert torch.equal(agg[~obj], normal[~obj])  # room nodes keep the noise
    rows = {tuple(r) for r in z.detach()[obj].tolist()}
    assert {tuple(r) for r in agg[obj].tolist()} == rows  # a permutation of the object rows
    again = LayoutModel._prior_latents(z, obj, torch.Generator().manual_seed(0), "aggregate")
    assert torch.equal(agg, again)  # seeded
    other = LayoutModel._prior_latents(z, obj, torch.Generator().manual_seed(5), "aggregate")
    assert not torch.equal(agg, other)


def test_aggregate_prior_latents_reach_the_loss_and_are_validated():
    from pipeline.errors import InputError
    from pipeline.generator.model import GeometryWeights
    from pipeline.generator.train import TrainSettings, geometry_weights

    model, batch, off, on = _losses_without_and_with(4, prior_latents="aggregate", diversity=1.0)
    assert float(on.collision.detach()) != float(off.collision.detach())  # another prior decode
    on.total.backward()
    assert all(torch.isfinite(p.grad).all() for p in model.parameters() if p.grad is not None)
    assert geometry_weights(TrainSettings(prior_latents="aggregate")).prior_latents == "aggregate"
    with pytest.raises(InputError, match="--prior-latents"):
        TrainSettings(prior_latents="fitted")
    with pytest.raises(ValueError, match="prior_latents"):
        GeometryWeights(prior_latents="uniform")


def test_free_bits_floor_the_kl_of_each_dimension():
    rng = np.random.default_rng(2)
    lays = [bedroom_layout(rng) for _ in range(4)]
    model = _metric_model()
    batch = collate([_graph_of(lay) for lay in lays], [lay.room_size for lay in lays], lays)
    g = lambda: torch.Generator().manual_seed(0)  # noqa: E731
    plain = model.loss(batch, 1.0, generator=g())
    floored = model.loss(batch, 1.0, generator=g(), free_bits=10.0)
    # Every dimension is below 10 nats, so the KL part of the total is exactly 24 * 10.
    assert float((floored.total - floored.box - floored.angle).detach()) == pytest.approx(240.0, rel=1e-4)
    assert float(plain.kl.detach()) == pytest.approx(float(floored.kl.detach()))  # the plain KL


def test_collision_factor_scales_the_collision_hinge_in_training():
    """``TrainSettings.collision_factor`` reaches the loss: the geometry weights of a run."""
    from pipeline.generator.box_losses import GeometryWeights
    from pipeline.generator.train import TrainSettings, geometry_weights

    g = geometry_weights(TrainSettings(geometry_weight=0.5, collision_factor=3.0))
    assert isinstance(g, GeometryWeights)
    assert (g.relation, g.collision, g.room, g.size, g.floor) == (0.5, 1.5, 0.5, 0.5, 0.5)
    assert geometry_weights(TrainSettings(geometry_weight=0.0)).enabled is False
    g = geometry_weights(TrainSettings(unrelated_collision_factor=4.0, unrelated_clearance=0.02))
    assert (g.unrelated, g.unrelated_clearance) == (4.0, 0.02)
    assert geometry_weights(TrainSettings(relative_weight=2.0)).relative == 2.0
    from pipeline.errors import InputError
    with pytest.raises(InputError, match="--relative-weight"):
        TrainSettings(relative_weight=-1.0)
    with pytest.raises(InputError, match="--geometry-weight > 0"):
        TrainSettings(relative_weight=1.0, geometry_weight=0.0)
    assert geometry_weights(TrainSettings(ceiling_weight=2.0)).ceiling == 2.0
    assert geometry_weights(TrainSettings()).ceiling == 0.0  # off unless asked for
    with pytest.raises(InputError, match="--ceiling-weight"):
        TrainSettings(ceiling_weight=float("nan"))
    with pytest.raises(InputError, match="--ceiling-weight: needs"):
        TrainSettings(ceiling_weight=1.0, geometry_weight=0.0)
    assert geometry_weights(TrainSettings(wall_weight=2.0)).wall == 2.0
    assert geometry_weights(TrainSettings()).wall == 0.0
    with pytest.raises(InputError, match="--wall-weight: needs"):
        TrainSettings(wall_weight=1.0, geometry_weight=0.0)
    assert geometry_weights(TrainSettings(wall_weight=1.0, wall_reach=0.4)).wall_reach == 0.4
    with pytest.raises(InputError, match="--wall-reach"):
        TrainSettings(wall_weight=1.0, wall_reach=-0.1)


def test_relative_term_is_added_on_the_posterior_decode_and_moves_boxes_only():
    model, _, off, on = _losses_without_and_with(4, relative=3.0)
    assert off.relative is None and "relative" not in off.as_floats()
    assert float(on.relative.detach()) > 0  # an untrained decoder misses the gaps
    extra = float((on.total - off.total).detach())
    assert extra == pytest.approx(3.0 * float(on.relative.detach()), rel=1e-5)
    # Only centres get its gradient: the box head's size rows stay untouched by it.
    model.zero_grad()
    on.relative.backward()
    last = model.decoder.box.net[-1]
    assert last.weight.grad[:3].abs().sum() > 0
    assert last.weight.grad[3:].abs().sum() == 0
