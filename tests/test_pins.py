"""Pinning tests (issue 15): hand-computed cases that fail when a number's meaning changes.

Each section names the regression it pins: the signs of the refinement loss terms, the
collision metric (smaller box, 5 % threshold) and the evaluation columns built on it, every
channel of the target EXR, ``repair_layout`` and the refinement's ``improvement_percent``.
No Mitsuba: the loss terms get synthetic depth and semantics tensors.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import require_module
import torch

from pipeline.data.layout import Layout, LayoutObject
from pipeline.data.relations import relation_satisfied
from pipeline.eval import metrics
from pipeline.graph import vocab
from pipeline.graph.scene_graph import GraphObject, SceneGraph
from pipeline.refine import losses
from pipeline.refine.points import TargetPoints, point_box_terms
from pipeline.refine.settings import RefineSettings

C = len(vocab.OBJECT_CLASSES)
BED, STAND, LAMP = (vocab.CLASS_INDEX[c] for c in ("double_bed", "nightstand", "table_lamp"))


# =========================================================== 1. refinement loss: signs, effects
def _one_hot(labels: torch.Tensor, p: float = 0.9) -> torch.Tensor:
    """(C, H, W) probabilities: ``p`` on the label, the rest spread over all C classes."""
    return losses.one_hot_labels(labels, C, torch.float64) * p + (1 - p) / C


LABELS = torch.tensor([[0, BED, BED, STAND],
                       [0, BED, BED, STAND],
                       [0, 0, LAMP, LAMP],
                       [0, 0, LAMP, LAMP]])


def test_semantic_ce_is_lower_for_the_matching_render_hand_computed():
    eps = 1e-3
    match = losses.semantic_ce(_one_hot(LABELS), LABELS, eps=eps)
    wrong = losses.semantic_ce(_one_hot(torch.roll(LABELS, 1, dims=1)), LABELS, eps=eps)
    uniform = losses.semantic_ce(torch.full((C, 4, 4), 1.0 / C, dtype=torch.float64), LABELS,
                                 eps=eps)
    # every pixel's target class has probability 0.9 + 0.1 / C in the match
    assert float(match) == pytest.approx(-math.log((1 - eps) * (0.9 + 0.1 / C) + eps / C))
    assert float(uniform) == pytest.approx(math.log(C))  # -log(1 / C), eps changes nothing
    assert 0 < float(match) < float(uniform) < float(wrong)
    # pooled scales: the match stays lowest
    scales = (1, 2, 4)
    assert float(losses.semantic_ce(_one_hot(LABELS), LABELS, scales)) < float(
        losses.semantic_ce(_one_hot(torch.roll(LABELS, 1, dims=1)), LABELS, scales))


def _step(param: torch.Tensor, loss: torch.Tensor, lr: float) -> None:
    loss.backward()
    with torch.no_grad():
        param -= lr * param.grad
    param.grad = None


def test_a_step_on_the_size_term_brings_sizes_back_to_the_start():
    s0 = torch.tensor([[2.0, 1.6, 0.5], [0.5, 0.4, 0.55]], dtype=torch.float64)
    sizes = (s0 + torch.tensor([[0.3, -0.2, 0.1], [-0.1, 0.2, 0.05]])).requires_grad_()
    before = float((sizes.detach() - s0).abs().mean())
    assert float(losses.size_l1(sizes, s0).detach()) == pytest.approx(0.95 / 6) == before
    _step(sizes, losses.size_l1(sizes, s0), lr=0.5)
    assert float((sizes.detach() - s0).abs().mean()) < before


def test_a_step_on_the_depth_term_brings_the_depth_to_the_target():
    tdepth = torch.where(LABELS == 0, 4.0, torch.where(LABELS == BED, 2.0, 2.5)).double()
    weights = losses.one_hot_labels(LABELS, C, torch.float64)  # the render shows these classes
    assert float(losses.depth_loss(tdepth, weights, tdepth, LABELS)) == pytest.approx(0.0, abs=1e-9)
    depth = (tdepth + torch.linspace(-0.5, 0.7, 16, dtype=torch.float64).reshape(4, 4)
             ).requires_grad_()
    before = float(((depth.detach() - tdepth) ** 2).mean())
    loss = losses.depth_loss(depth, weights, tdepth, LABELS, scales=(1, 2))
    assert float(loss.detach()) > 0
    _step(depth, loss, lr=0.5)
    assert float(((depth.detach() - tdepth) ** 2).mean()) < before


def test_a_step_on_the_semantic_term_raises_the_target_class_probability():
    logits = torch.zeros(C, 4, 4, dtype=torch.float64)
    logits[STAND] = 2.0  # the render says "night stand" everywhere
    logits.requires_grad_()

    def target_prob(lg):
        p = torch.softmax(lg.detach(), 0)
        return float(torch.gather(p, 0, LABELS[None]).mean())

    before = target_prob(logits)
    _step(logits, losses.semantic_ce(torch.softmax(logits, 0), LABELS, (1, 2)), lr=20.0)
    assert target_prob(logits) > before + 0.01


def test_a_step_on_the_point_term_moves_the_box_onto_its_points():
    rng = np.random.default_rng(0)
    pts = torch.tensor(np.array([2.0, 2.0, 0.3]) + rng.uniform(-0.3, 0.3, (50, 3)),
                       dtype=torch.float32)
    points = TargetPoints(pts, torch.full((50,), STAND))
    centers = torch.tensor([[1.0, 1.2, 0.3]], requires_grad=True)  # 1.3 m away in plan
    sizes, yaw = torch.tensor([[0.5, 0.4, 0.6]]), torch.zeros(1)

    def mean_distance(c):  # to the axis-aligned box, by hand
        q = ((pts - c).abs() - sizes / 2).clamp(min=0)
        return float(q.norm(dim=1).mean())

    before = mean_distance(centers.detach())
    term = point_box_terms(points, centers, sizes, yaw, torch.tensor([STAND]))
    assert float(term.detach()) > 0
    _step(centers, term, lr=0.2)
    assert mean_distance(centers.detach()) < before
    # inside the points' cloud, the term is (nearly) zero
    inside = point_box_terms(points, torch.tensor([[2.0, 2.0, 0.3]]),
                             torch.tensor([[0.6, 0.6, 0.6]]), yaw, torch.tensor([STAND]))
    assert float(inside) == pytest.approx(0.0, abs=1e-9)


def test_refinement_loss_adds_each_term_with_its_positive_weight():
    settings = RefineSettings(alpha=1.0, beta=2.0, gamma=0.5, delta=3.0, pool_scales=(1,),
                              candidate_mask="soft")
    tdepth = torch.full((4, 4), 3.0, dtype=torch.float64)
    probs = _one_hot(torch.roll(LABELS, 1, dims=1))
    s0 = torch.ones(2, 3, dtype=torch.float64)
    t = losses.refinement_loss(tdepth + 0.5, probs, s0 + 0.1, s0, tdepth, LABELS, settings,
                               point_term=torch.tensor(0.25, dtype=torch.float64))
    assert float(t.size) == pytest.approx(0.1)
    assert float(t.semantic) == pytest.approx(float(losses.semantic_ce(probs, LABELS)))
    assert float(t.plain_depth) == pytest.approx(0.25)  # every pixel 0.5 m off
    assert min(float(t.size), float(t.depth), float(t.semantic)) > 0
    assert float(t.total) == pytest.approx(
        1.0 * float(t.size) + 2.0 * float(t.depth) + 3.0 * 0.25 + 0.5 * float(t.semantic)
        + settings.point_weight * 0.25)


# ================================================== 2-4. collisions: the smaller box, 5 %, columns
# A 2 x 2 x 1 m bed (4 m^3) and 0.5 m cubes (0.125 m^3) pushed into its side by dx: the overlap
# is dx * 0.5 * 0.5 m^3, i.e. 2 * dx of the cube (the smaller box) and dx / 16 of the bed.
BIG = [1.0, 1.0, 0.0, 3.0, 3.0, 1.0]


def _cube_right(fraction, y=1.2):
    dx = fraction / 2
    return [3.0 - dx, y, 0.0, 3.5 - dx, y + 0.5, 0.5]


def _cube_left(fraction, y=2.0):
    dx = fraction / 2
    return [0.5 + dx, y, 0.0, 1.0 + dx, y + 0.5, 0.5]


@pytest.mark.parametrize("fraction, collides", [
    (0.049, False), (0.051, True), (0.054, True), (0.5, True), (0.0, False)])
def test_collision_threshold_is_five_percent_of_the_smaller_box(fraction, collides):
    boxes = np.array([BIG, _cube_right(fraction)])
    inter = metrics.intersection_volume_3d(boxes[:1], 0.0, boxes[1:], 0.0)[0]
    assert inter == pytest.approx(fraction * 0.125)  # of the cube; of the bed it is / 32
    hit = metrics.collisions(boxes, [0, 0])
    assert hit.num_checked == 1 and len(hit.pairs) == int(collides)
    assert hit.rate == float(collides)
    assert metrics.objects_in_collision(boxes, [0, 0]).tolist() == [collides, collides]
    # the same pair, the cube turned 90 degrees (a cube's footprint does not change)
    assert len(metrics.collisions(boxes, [0, 6]).pairs) == int(collides)


def test_collision_threshold_setting_is_five_percent():
    assert metrics.MetricSettings().collision_fraction == 0.05
    boxes = np.array([BIG, _cube_right(0.3)])  # 30 % of the cube
    assert len(metrics.collisions(boxes, [0, 0], min_fraction=0.29).pairs) == 1
    assert len(metrics.collisions(boxes, [0, 0], min_fraction=0.31).pairs) == 0


def test_collision_of_a_long_box_turned_uses_its_rotated_footprint():
    # A 1.0 x 0.25 x 0.5 box (0.125 m^3) centred 0.25 m right of the bed's right side: along x
    # it overlaps the bed by 0.25 m (0.25 * 0.25 * 0.5 = 0.03125 m^3, 25 % of it); turned 90
    # degrees its footprint is 0.25 wide in x: it only touches (0 %).
    box = [2.75, 1.5, 0.0, 3.75, 1.75, 0.5]
    boxes = np.array([BIG, box])
    assert len(metrics.collisions(boxes, [0, 0]).pairs) == 1
    assert len(metrics.collisions(boxes, [0, 6]).pairs) == 0


class _FixedMethod:
    """A layout method whose proposals are given boxes (same for every sample)."""

    def __init__(self, name, raw, delivered):
        self.name, self.raw, self.delivered = name, np.asarray(raw), np.asarray(delivered)

    def propose(self, graphs, references, n, seeds):
        from pipeline.generator.baselines import Proposals

        return [Proposals.from_raw(ref.room_size, g, np.stack([self.raw] * n),
                                   np.zeros((n, len(self.raw)), int),
                                   np.stack([self.delivered] * n))
                for g, ref in zip(graphs, references)]


ROOM = (5.0, 4.0, 2.6)
REFERENCE = Layout(ROOM, (LayoutObject("double_bed", tuple(BIG)),
                          LayoutObject("nightstand", (3.5, 1.2, 0.0, 4.0, 1.7, 0.5)),
                          LayoutObject("nightstand", (0.2, 2.0, 0.0, 0.7, 2.5, 0.5))))


def _evaluate(raw, delivered):
    from pipeline.apps import evaluate

    graphs = evaluate.training_graphs([REFERENCE], 0)
    res = evaluate.evaluate_methods([_FixedMethod("Fixed", raw, delivered)], graphs, [REFERENCE],
                                    settings=evaluate.EvaluationSettings(samples=2))
    return res, res.row("Fixed")


def test_evaluation_collision_columns_hand_computed():
    """Raw: both cubes 5.1 % into the bed (3 of 3 objects, 2 of 3 pairs collide); delivered:
    the right cube 5.1 % in, the left one 4.9 % (2 of 3 objects, 1 of 3 pairs). The Collision
    column is the delivered pair share, 33.33 %; Col_obj raw / delivered 100 / 66.7 %."""
    raw = [BIG, _cube_right(0.051), _cube_left(0.051)]
    delivered = [BIG, _cube_right(0.051), _cube_left(0.049)]
    res, row = _evaluate(raw, delivered)
    assert row.collision_rate == pytest.approx(1 / 3)
    assert row.out_of_room_rate == 0.0
    assert row.plausibility["raw"]["col_obj"] == pytest.approx(1.0)
    assert row.plausibility["delivered"]["col_obj"] == pytest.approx(2 / 3)
    assert row.plausibility["raw"]["col_scene"] == 1.0
    assert row.plausibility["delivered"]["col_scene"] == 1.0
    md = res.to_markdown()
    assert "| 33.33 | 0.00 |" in md.split("\n| Fixed |", 1)[1].split("\n", 1)[0]
    assert "| Fixed | 100.0 / 66.7 | 100.0 / 100.0 |" in md


def test_evaluation_collision_columns_just_below_the_threshold_are_zero():
    """Both cubes 4.9 % into the bed (and 4.9 % is 0.15 % of the bed): nothing collides; 5.4 %
    (1.7 ‰ of the bed): the two cube pairs collide, raw and delivered."""
    below = [BIG, _cube_right(0.049), _cube_left(0.049)]
    res, row = _evaluate(below, below)
    assert row.collision_rate == 0.0
    assert row.plausibility["raw"]["col_obj"] == 0.0
    assert row.plausibility["delivered"]["col_scene"] == 0.0
    assert "| Fixed | 0.0 / 0.0 | 0.0 / 0.0 |" in res.to_markdown()
    above = [BIG, _cube_right(0.054), _cube_left(0.054)]
    res, row = _evaluate(above, above)
    assert row.collision_rate == pytest.approx(2 / 3)
    assert row.plausibility["delivered"]["col_obj"] == 1.0
    assert "| 66.67 | 0.00 |" in res.to_markdown()


# ======================================================================= 5. the target EXR
def test_every_target_exr_channel_means_what_the_format_says(tmp_path):
    """A hand-made 2 x 2 target: Z is the depth, label the class, instance the object + 1, and
    R, G, B the class's palette colour (sRGB hex -> linear) darkened by 1 - 0.6 d / max d."""
    OpenEXR = require_module("OpenEXR")
    from matplotlib.colors import to_rgb

    from pipeline.render.camera import Camera
    from pipeline.render.exr import TargetImage, read_target, write_target
    from pipeline.render.palette import CLASS_COLOURS

    depth = np.array([[1.0, 2.0], [3.0, 4.0]], np.float32)
    labels = np.array([[0, BED], [STAND, LAMP]])
    instances = np.array([[0, 1], [2, 3]])
    graph = SceneGraph((GraphObject("double_bed"), GraphObject("nightstand"),
                        GraphObject("table_lamp")), ((2, "on", 1),))
    target = TargetImage(depth, labels, instances, Camera.for_room(ROOM, 2, height=2),
                         vocab.vocabulary_dict(), graph, ROOM)
    path = write_target(tmp_path / "t.exr", target)
    with OpenEXR.File(str(path), separate_channels=True) as f:
        ch = {k: c.pixels.copy() for k, c in f.channels().items()}
    assert sorted(ch) == ["B", "G", "R", "Z", "instance", "label"]
    np.testing.assert_array_equal(ch["Z"], depth)
    np.testing.assert_array_equal(ch["label"], labels)
    np.testing.assert_array_equal(ch["instance"], instances)

    def linear(c):
        return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4

    srgb = {0: (200 / 255,) * 3, BED: to_rgb(CLASS_COLOURS["double_bed"]),
            STAND: to_rgb(CLASS_COLOURS["nightstand"]), LAMP: to_rgb(CLASS_COLOURS["table_lamp"])}
    assert abs(srgb[BED][0] - srgb[BED][2]) > 0.5  # red bed: a swap of R and B shows
    for i in range(2):
        for j in range(2):
            shade = 1 - 0.6 * depth[i, j] / 4.0
            want = [linear(c) * shade for c in srgb[int(labels[i, j])]]
            got = [float(ch[k][i, j]) for k in "RGB"]
            np.testing.assert_allclose(got, want, rtol=2e-3, atol=1e-4,
                                       err_msg=f"preview of pixel ({i}, {j})")
    back = read_target(path)
    np.testing.assert_array_equal(back.labels, labels)
    np.testing.assert_array_equal(back.instances, instances)
    np.testing.assert_array_equal(back.depth, depth)


# ======================================================================= 6. repair_layout
def test_repair_layout_makes_a_violated_relation_hold():
    """A night stand 4 cm left of the bed that the graph wants touching it."""
    from pipeline.post.repair import repair_layout

    graph = SceneGraph((GraphObject("double_bed"), GraphObject("nightstand", "tall")),
                       ((1, "right touching", 0),))
    layout = Layout((4.0, 4.0, 2.6), (LayoutObject("double_bed", (1.0, 1.0, 0.0, 2.6, 3.0, 0.6)),
                                      LayoutObject("nightstand", (0.46, 2.5, 0.0, 0.96, 2.9, 0.5))))
    assert not relation_satisfied(layout, graph).all()
    original = layout.boxes.copy()
    out = repair_layout(layout, graph)
    assert relation_satisfied(out, graph).all()
    assert not np.allclose(out.boxes, original)
    np.testing.assert_array_equal(layout.boxes, original)  # the input is untouched
    np.testing.assert_allclose(out.boxes[:, 3:] - out.boxes[:, :3],
                               original[:, 3:] - original[:, :3])
    assert out.classes == layout.classes and out.objects[1].attribute == "tall"
    assert np.abs(out.boxes - original).max() < 0.1  # a nudge, not a new layout


# ================================================================= 7. improvement_percent
def test_improvement_percent_signs_hand_computed():
    """Before -> after, lower is better: depth MSE (plain) 1 -> 0.25 is +75 %; the
    class-conditioned depth MSE 13/18 -> 1/4 is +65.385 %; semantic CE log(C) -> -log(1 - eps
    + eps / C) is +99.97 %. Higher is better: pixel accuracy 0.5 -> 1 is +100 %, 3D IoU 1/6 ->
    1 is +500 %, scene-graph accuracy 1 -> 0 is -100 % and with room edges 1 -> 2/3 -33.333 %."""
    from pipeline.refine.report import run_metrics

    graph = SceneGraph((GraphObject("double_bed"), GraphObject("nightstand")),
                       ((1, "left of", 0),))
    room = (5.0, 4.0, 2.6)
    bed, stand = (1.0, 1.0, 0.0, 3.0, 3.0, 0.6), (3.5, 1.0, 0.0, 4.0, 1.5, 0.5)
    truth = Layout(room, (LayoutObject("double_bed", bed), LayoutObject("nightstand", stand)))
    initial = Layout(room, (LayoutObject("double_bed", (2.0, 1.0, 0.0, 4.0, 3.0, 0.6)),
                            LayoutObject("nightstand", (0.5, 1.0, 0.0, 1.0, 1.5, 0.5))))
    refined = truth  # the night stand now right of the bed: "left of" breaks
    tdepth, tlabels = np.full((2, 2), 2.0), np.zeros((2, 2), int)
    initial_views = SimpleNamespace(
        depth=torch.full((2, 2), 3.0, dtype=torch.float64),
        labels=torch.tensor([[0, BED], [0, BED]]),
        semantics=torch.full((C, 2, 2), 1.0 / C, dtype=torch.float64))
    refined_views = SimpleNamespace(
        depth=torch.full((2, 2), 2.5, dtype=torch.float64),
        labels=torch.zeros(2, 2, dtype=torch.long),
        semantics=losses.one_hot_labels(torch.zeros(2, 2, dtype=torch.long), C, torch.float64))
    attempt = SimpleNamespace(best_loss=0.5, best_step=3)
    result = SimpleNamespace(initial=initial, refined=refined, initial_views=initial_views,
                             refined_views=refined_views, losses=np.array([[1.0, 0.7, 0.6, 0.5]]),
                             best_attempt=0, attempts=(attempt,), seconds_total=1.0,
                             seconds_per_step=0.1, unrepaired=None, seconds_by_part={})
    m = run_metrics(result, graph, tdepth, tlabels, truth)
    b, a, imp = m["before"], m["after"], m["improvement_percent"]
    assert (b["depth_mse_plain"], a["depth_mse_plain"]) == (1.0, 0.25)
    assert (b["pixel_accuracy"], a["pixel_accuracy"]) == (0.5, 1.0)
    assert (b["scene_graph_accuracy"], a["scene_graph_accuracy"]) == (1.0, 0.0)
    assert b["iou_3d"] == pytest.approx(1 / 6, abs=1e-6) and a["iou_3d"] == 1.0
    eps = 1e-3
    ce_after = -math.log(1 - eps + eps / C)
    expected = {
        "depth_mse_plain": 75.0,
        "depth_mse": 100 * (1 - 0.25 / (13 / 18)),
        "semantic_ce": 100 * (1 - ce_after / math.log(C)),
        "pixel_accuracy": 100.0,
        "iou_3d": 500.0,
        "scene_graph_accuracy": -100.0,
        "scene_graph_accuracy_with_room": -100 / 3,
    }
    for key, value in expected.items():
        assert imp[key] == pytest.approx(value, abs=2e-3), key
    assert m["loss"] == {"initial": 1.0, "final": 0.5, "final_step": 3, "last_step": 0.5,
                         "per_attempt_final": [0.5]}
