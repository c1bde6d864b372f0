"""Standing objects keep their bottoms on the floor or on their support during refinement, and
every refined size stays inside its class's range."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from pipeline.generator.checkpoint import DEFAULT_CHECKPOINT
from pipeline.graph.scene_graph import GraphObject, SceneGraph
from pipeline.refine.decoding import ground_objects, height_plan, refine_height_plan


def _graph():
    # 0 bed, 1 night stand, 2 lamp on the stand, 3 ceiling lamp, 4 rug, 5 table on the rug,
    # 6 vase-like plant on the lamp's stand via a chain: plant on lamp (odd, but a chain)
    objects = [GraphObject("double_bed"), GraphObject("nightstand"), GraphObject("table_lamp"),
               GraphObject("ceiling_lamp"), GraphObject("rug"), GraphObject("table"),
               GraphObject("plant")]
    relations = [(2, "on", 1), (5, "on", 4), (6, "on", 2), (1, "left of", 0)]
    return SceneGraph(objects, relations)


def test_height_plan_floor_stacked_and_hanging():
    floor, stacked = height_plan(_graph())
    assert floor == (0, 1, 4, 5)  # the table on the rug stands on the floor
    assert stacked == ((2, 1), (6, 2))  # supports first; the ceiling lamp (3) is free


def test_ground_objects_hand_computed_and_differentiable():
    plan = height_plan(_graph())
    centers = torch.tensor([[1.0, 1.0, 0.7], [0.2, 1.0, 0.1], [0.2, 1.0, 0.9],
                            [1.0, 1.0, 2.5], [1.0, 0.5, 0.3], [1.0, 0.5, 0.8],
                            [0.2, 1.0, 3.0]], dtype=torch.float64, requires_grad=True)
    sizes = torch.tensor([[1.6, 2.0, 0.9], [0.5, 0.4, 0.6], [0.3, 0.3, 0.4],
                          [0.5, 0.5, 0.2], [2.0, 1.0, 0.02], [0.8, 0.8, 0.7],
                          [0.2, 0.2, 0.3]], dtype=torch.float64, requires_grad=True)
    out = ground_objects(centers, sizes, plan)
    z = out[:, 2].detach().numpy()
    # floor: h / 2; lamp: stand top 0.6 + 0.2; plant: lamp top 1.0 + 0.15; ceiling lamp kept
    np.testing.assert_allclose(z, [0.45, 0.3, 0.8, 2.5, 0.01, 0.35, 1.15])
    assert torch.equal(out[:, :2], centers[:, :2])
    assert torch.autograd.gradcheck(lambda c, s: ground_objects(c, s, plan), (centers, sizes))
    # the plant's height depends on the stand's and the lamp's heights, not their z
    g_c, g_s = torch.autograd.grad(out[6, 2], (centers, sizes))
    assert float(g_c.abs().sum()) == 0.0
    np.testing.assert_allclose(g_s[:, 2].numpy(), [0, 1.0, 1.0, 0, 0, 0, 0.5])


def test_hanging_lamps_hang_from_the_ceiling():
    plan = refine_height_plan(_graph(), (4.0, 3.6, 2.7))
    assert plan[2:] == ((3,), 2.7)
    centers = torch.tensor([[1.0, 1.0, 0.7], [0.2, 1.0, 0.1], [0.2, 1.0, 0.9],
                            [1.0, 1.0, 1.5], [1.0, 0.5, 0.3], [1.0, 0.5, 0.8],
                            [0.2, 1.0, 3.0]], dtype=torch.float64, requires_grad=True)
    sizes = torch.full((7, 3), 0.4, dtype=torch.float64, requires_grad=True)
    out = ground_objects(centers, sizes, plan)
    assert float(out[3, 2].detach()) == pytest.approx(2.7 - 0.2)  # its top at the ceiling
    torch.testing.assert_close(out[:3], ground_objects(centers, sizes, height_plan(_graph()))[:3])
    g_s, = torch.autograd.grad(out[3, 2], (sizes,))
    assert float(g_s[3, 2]) == -0.5 and float(g_s.abs().sum()) == 0.5


def test_a_fitted_start_hangs_its_lamps_from_the_ceiling():
    from pipeline.data.layout import Layout, LayoutObject
    from pipeline.refine.decoding import fitted_start_layouts
    from pipeline.render.lift import ExemplarFit

    room = (4.0, 3.6, 2.7)
    graph = SceneGraph([GraphObject("double_bed"), GraphObject("pendant_lamp"),
                        GraphObject("ceiling_lamp")], [])
    # the view's top edge cut the pendant lamp: seen from 1.6 m to 2.1 m
    seen = Layout(room, (LayoutObject("double_bed", (1.2, 1.5, 0.0, 2.8, 3.5, 1.0), 0),
                         LayoutObject("pendant_lamp", (1.8, 1.8, 1.6, 2.2, 2.2, 2.1), 0)))
    fit = ExemplarFit(seen, graph, (500, 40), source=(0, 1))

    class Prior:  # the prior sample: the unseen ceiling lamp 0.3 m tall, 1 m below the ceiling
        def to_layout(self, graph, boxes, logits, room_size):
            return Layout(room, (LayoutObject("double_bed", (0.5, 0.5, 0.0, 2.1, 2.5, 1.0), 0),
                                 LayoutObject("pendant_lamp", (1.0, 1.0, 1.0, 1.4, 1.4, 1.6), 0),
                                 LayoutObject("ceiling_lamp", (3.0, 3.0, 1.4, 3.5, 3.5, 1.7), 0)))

    start, = fitted_start_layouts(Prior(), graph, torch.zeros(1, 3, 6), torch.zeros(1, 3, 24),
                                  fit, ground=True)
    np.testing.assert_allclose(start.boxes[1], [1.8, 1.8, 1.6, 2.2, 2.2, 2.7])
    np.testing.assert_allclose(start.boxes[2], [3.0, 3.0, 2.4, 3.5, 3.5, 2.7])
    np.testing.assert_allclose(start.boxes[0], seen.boxes[0])


def test_a_fitted_start_keeps_a_thin_rug_thin_and_centres_unseen_objects_on_seen_supports():
    from pipeline.data.layout import Layout, LayoutObject
    from pipeline.refine.decoding import fitted_start_layouts
    from pipeline.render.lift import ExemplarFit

    room = (4.0, 3.6, 2.7)
    graph = SceneGraph([GraphObject("rug"), GraphObject("nightstand"),
                        GraphObject("table_lamp")], [(2, "on", 1)])
    # the fit sees the rug (1.5 cm, as thin rugs are) and the night stand; the lamp on the
    # stand is cut off by the view's edge
    seen = Layout(room, (LayoutObject("rug", (1.0, 1.0, 0.0, 3.0, 2.5, 0.015), 0),
                         LayoutObject("nightstand", (0.2, 3.0, 0.0, 0.7, 3.5, 0.55), 0)))
    fit = ExemplarFit(seen, graph, (800, 300), source=(0, 1))

    class Prior:  # the prior sample: the lamp on its own night stand, at the stand's edge
        def to_layout(self, graph, boxes, logits, room_size):
            return Layout(room, (LayoutObject("rug", (0.5, 0.5, 0.0, 2.5, 2.0, 0.02), 0),
                                 LayoutObject("nightstand", (3.0, 0.2, 0.0, 3.5, 0.7, 0.55), 0),
                                 LayoutObject("table_lamp", (3.3, 0.4, 0.55, 3.6, 0.7, 1.0), 0)))

    start, = fitted_start_layouts(Prior(), graph, torch.zeros(1, 3, 6), torch.zeros(1, 3, 24),
                                  fit, ground=True, place_unseen=True)
    np.testing.assert_allclose(start.boxes[0], seen.boxes[0])  # grounded, yet not made 2 cm
    np.testing.assert_allclose(start.boxes[1], seen.boxes[1])
    lamp = start.boxes[2]  # on the seen stand, in its middle, its own size and height kept
    np.testing.assert_allclose((lamp[:2] + lamp[3:5]) / 2, [0.45, 3.25])
    np.testing.assert_allclose(lamp[3:] - lamp[:3], [0.3, 0.3, 0.45])
    assert lamp[2] == pytest.approx(0.55)
    # without place_unseen nothing moves the unseen lamp
    kept, = fitted_start_layouts(Prior(), graph, torch.zeros(1, 3, 6), torch.zeros(1, 3, 24),
                                 fit, ground=True)
    np.testing.assert_allclose(kept.boxes[2], [3.3, 0.4, 0.55, 3.6, 0.7, 1.0])


def test_ground_objects_batched_and_no_plan():
    plan = height_plan(_graph())
    centers = torch.rand(3, 7, 3, dtype=torch.float64)
    sizes = torch.rand(3, 7, 3, dtype=torch.float64) + 0.1
    out = ground_objects(centers, sizes, plan)
    for a in range(3):
        torch.testing.assert_close(out[a], ground_objects(centers[a], sizes[a], plan))
    assert ground_objects(centers, sizes, ((), ())) is centers


@pytest.mark.parametrize("batched", [True, False])
def test_refined_standing_objects_stay_grounded(batched):
    import dataclasses

    from pipeline.refine.settings import RefineSettings
    from test_refine import _fake_refine

    base = RefineSettings(steps=4, attempts=2, resolution=16, pool_scales=(1, 2), progress=False,
                          point_weight=0.0, point_warmup_steps=0, batched=batched, init="prior")
    grounded, _, _ = _fake_refine(base)
    free, _, _ = _fake_refine(dataclasses.replace(base, ground_objects=False))
    for lay in (grounded.initial, grounded.refined):
        np.testing.assert_allclose(lay.boxes[:, 2], 0.0, atol=1e-6)  # bed and wardrobe
    # the toy decoder puts box centres at 0.2..0.8 of the room height: off the floor
    assert np.all(free.initial.boxes[:, 2] > 0.1)



def test_size_bounds_clamp_the_forward_sizes_and_pass_the_gradient_straight_through():
    from pipeline.refine.decoding import apply_offsets

    centres = torch.zeros(2, 3)
    sizes = torch.tensor([[1.0, 0.43, 0.9], [0.3, 0.3, 0.5]], requires_grad=True)
    yaw = torch.zeros(2)
    offsets = torch.zeros(2, 7)
    offsets[0, 4] = 0.1  # the first object's depth grows by e^0.1: past its class's top
    low = torch.tensor([[0.9, 0.23, 0.5], [0.15, 0.15, 0.2]])
    high = torch.tensor([[1.3, 0.44, 2.3], [0.43, 0.43, 0.71]])
    _, out, _ = apply_offsets(centres, sizes, yaw, offsets, (low, high))
    expected = torch.minimum(torch.maximum(sizes.detach() * torch.exp(offsets[:, 3:6]), low), high)
    torch.testing.assert_close(out.detach(), expected)
    assert out[0, 1].item() == pytest.approx(0.44)
    out.sum().backward()  # straight through: d out / d sizes = e^offset, clamped or not
    torch.testing.assert_close(sizes.grad, torch.exp(offsets[:, 3:6]))
    c, s, y = apply_offsets(centres, sizes, yaw, None, None)  # nothing: unchanged
    assert c is centres and s is sizes and y is yaw


def test_class_size_bounds_follow_the_graph_and_the_setting():
    from pipeline.generator.sampling import LayoutGenerator
    from pipeline.refine.decoding import class_size_bounds
    from pipeline.refine.settings import RefineSettings

    gen = LayoutGenerator.load(DEFAULT_CHECKPOINT)
    graph = SceneGraph.from_json({"objects": [{"class": "double_bed"}, {"class": "nightstand"}],
                                  "relations": [[1, "right touching", 0]]})
    low, high = class_size_bounds(gen, graph, RefineSettings())
    ranges = gen.meta["size_ranges"]
    np.testing.assert_allclose(low[1].numpy(), ranges["nightstand"]["low"], atol=1e-5)
    np.testing.assert_allclose(high[0].numpy(), ranges["double_bed"]["high"], atol=1e-5)
    assert class_size_bounds(gen, graph, RefineSettings(size_range=False)) is None
