"""pipeline.baselines: the paper's Random and Perturbed baselines and the proposal container."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.generator import baselines
from pipeline.eval import metrics
from pipeline.data.layout import Layout
from pipeline.graph.scene_graph import GraphObject, SceneGraph


def bedroom() -> Layout:
    """A hand-made room: bed against the back wall, two night stands, a lamp, a wardrobe."""
    room = (4.0, 4.0, 2.7)
    boxes = np.array([
        [1.0, 2.0, 0.0, 3.0, 4.0, 0.5],   # double_bed
        [0.4, 3.5, 0.0, 1.0, 4.0, 0.5],   # nightstand left of it
        [3.0, 3.5, 0.0, 3.6, 4.0, 0.5],   # nightstand right of it
        [0.5, 3.6, 0.5, 0.9, 3.9, 0.9],   # table_lamp on the left night stand
        [0.0, 0.0, 0.0, 1.2, 0.6, 2.2],   # wardrobe at the front wall (turned to face +Y)
    ])
    classes = ["double_bed", "nightstand", "nightstand", "table_lamp", "wardrobe"]
    return Layout.from_arrays(room, classes, boxes, [0, 0, 0, 0, 12])


def graph_of(layout: Layout) -> SceneGraph:
    return SceneGraph(tuple(GraphObject(c) for c in layout.classes), ((3, "on", 1),))


def test_random_keeps_sizes_fits_boxes_and_is_seeded():
    ref = bedroom()
    g = graph_of(ref)
    before = ref.boxes.copy()
    p = baselines.RandomLayouts().propose_one(g, ref, 50, seed=3)
    assert p.raw_boxes.shape == (50, 5, 6) and p.angle_bins.shape == (50, 5)
    size = p.raw_boxes[..., 3:] - p.raw_boxes[..., :3]
    np.testing.assert_allclose(size, np.broadcast_to(ref.boxes[:, 3:] - ref.boxes[:, :3], size.shape))
    room = np.asarray(ref.room_size)
    # every box fits the room at its drawn rotation (all of these objects can)
    for b, a in zip(p.raw_boxes, p.angle_bins):
        assert metrics.objects_in_room(b, a, room, tolerance_m=1e-9).all()
    assert p.angle_bins.min() >= 0 and p.angle_bins.max() <= 23
    assert len(np.unique(p.angle_bins)) > 12  # uniform over all bins
    same = baselines.RandomLayouts().propose_one(g, ref, 50, seed=3)
    np.testing.assert_array_equal(same.raw_boxes, p.raw_boxes)
    np.testing.assert_array_equal(same.angle_bins, p.angle_bins)
    other = baselines.RandomLayouts().propose_one(g, ref, 50, seed=4)
    assert not np.array_equal(other.raw_boxes, p.raw_boxes)
    np.testing.assert_array_equal(ref.boxes, before)  # reference untouched
    # uniform centre over the free range: the bed (2 x 2 m, so its extent is 2 m at bins 0, 6,
    # 12, 18) spreads in x as (4 - 2) / sqrt(12)
    straight = p.angle_bins[:, 0] % 6 == 0
    cx = (p.raw_boxes[straight, 0, 0] + p.raw_boxes[straight, 0, 3]) / 2
    assert straight.sum() > 3 and np.all((cx >= 1 - 1e-9) & (cx <= 3 + 1e-9))
    many = baselines.RandomLayouts().propose_one(g, ref, 2000, seed=0)
    straight = many.angle_bins[:, 0] % 6 == 0
    cx = (many.raw_boxes[straight, 0, 0] + many.raw_boxes[straight, 0, 3]) / 2
    assert np.std(cx) == pytest.approx(2.0 / np.sqrt(12), rel=0.1)


def test_random_centres_a_box_that_cannot_fit_at_its_rotation():
    # a 3.8 x 0.5 rug in a 4 x 4 room: at 45 degrees its footprint spans 3.04 m, fits; a 3.9 x
    # 3.9 one turned 45 degrees spans 5.5 m and cannot fit: it is centred on x and y
    room = (4.0, 4.0, 2.7)
    ref = Layout.from_arrays(room, ["rug"], np.array([[0.05, 0.05, 0, 3.95, 3.95, 0.01]]), [0])
    g = SceneGraph((GraphObject("rug"),))
    p = baselines.RandomLayouts().propose_one(g, ref, 200, seed=0)
    tilted = p.angle_bins[:, 0] % 6 != 0
    centre = (p.raw_boxes[:, 0, :2] + p.raw_boxes[:, 0, 3:5]) / 2
    np.testing.assert_allclose(centre[tilted], 2.0)
    np.testing.assert_allclose(p.delivered_boxes[tilted], p.raw_boxes[tilted])


def test_perturbed_noise_levels_and_wrapping():
    ref = bedroom()
    g = graph_of(ref)
    p = baselines.PerturbedLayouts().propose_one(g, ref, 4000, seed=0)
    # sizes unchanged; the normalized centre moves by N(0, 0.1) on every axis
    size = p.raw_boxes[..., 3:] - p.raw_boxes[..., :3]
    np.testing.assert_allclose(size, np.broadcast_to(ref.boxes[:, 3:] - ref.boxes[:, :3], size.shape))
    room = np.asarray(ref.room_size)
    centre = (p.raw_boxes[..., :3] + p.raw_boxes[..., 3:]) / 2 / room  # (S, O, 3)
    np.testing.assert_allclose(np.std(centre, axis=0), 0.1, rtol=0.06)
    np.testing.assert_allclose(np.mean(centre, axis=0),
                               (ref.boxes[:, :3] + ref.boxes[:, 3:]) / 2 / room, atol=0.01)
    # rotation: about 3 bins of circular spread; bin 0 wraps to 23, 22, ... (not -1, -2)
    circ = metrics.circular_std_bins(p.angle_bins, axis=0)
    np.testing.assert_allclose(circ, 3.0, rtol=0.08)
    assert {22, 23}.issubset(set(p.angle_bins[:, 0].tolist()))
    # the paper's non-circular bins-STD is inflated by the wrap for objects at bin 0 only
    plain = np.std(p.angle_bins, axis=0)
    assert plain[0] > 8 and plain[4] == pytest.approx(3.0, rel=0.08)  # wardrobe at bin 12
    # the raw boxes leave the room sometimes; the delivered layouts never do
    out = ~np.stack([metrics.objects_in_room(b, a, room) for b, a in zip(p.raw_boxes, p.angle_bins)])
    assert out.mean() > 0.05
    for b, a in zip(p.delivered_boxes[:50], p.angle_bins[:50]):
        assert metrics.objects_in_room(b, a, room).all()


def test_perturbed_without_noise_is_the_ground_truth():
    ref = bedroom()
    p = baselines.PerturbedLayouts(position_std=0.0, rotation_std_bins=0.0).propose_one(
        graph_of(ref), ref, 3, seed=1)
    for s in range(3):
        lay = p.layout(s)
        np.testing.assert_allclose(lay.boxes, ref.boxes, atol=1e-12)
        np.testing.assert_array_equal(lay.angle_bins, ref.angle_bins)
    with pytest.raises(ValueError, match="noise levels"):
        baselines.PerturbedLayouts(position_std=-1)


def test_propose_batch_uses_per_graph_seeds():
    ref = bedroom()
    g = graph_of(ref)
    m = baselines.PerturbedLayouts()
    both = m.propose([g, g], [ref, ref], 4, [7, 8])
    alone = m.propose_one(g, ref, 4, 8)
    np.testing.assert_array_equal(both[1].raw_boxes, alone.raw_boxes)
    assert not np.array_equal(both[0].raw_boxes, both[1].raw_boxes)
    with pytest.raises(ValueError, match="one of each"):
        m.propose([g], [ref, ref], 4, [1])
    with pytest.raises(ValueError, match="n must be"):
        m.propose_one(g, ref, 0, 1)


def test_proposals_from_raw_clips_a_copy_into_the_room():
    ref = bedroom()
    raw = ref.boxes[None].copy()
    raw[0, 0, [0, 3]] -= 1.5  # bed pushed 0.5 m through the left wall
    p = baselines.Proposals.from_raw(ref.room_size, graph_of(ref), raw, ref.angle_bins[None])
    assert p.raw_boxes[0, 0, 0] == pytest.approx(-0.5)  # raw kept as proposed
    assert p.delivered_boxes[0, 0, 0] == pytest.approx(0.0)  # delivered: moved back in
    assert p.delivered_boxes[0, 0, 3] == pytest.approx(2.0)  # by translation only
    assert p.layout(0).boxes[0, 0] == pytest.approx(0.0)
    raw[0, 0, 0] = 99.0
    assert p.raw_boxes[0, 0, 0] == pytest.approx(-0.5)  # no aliasing with the caller's array
    with pytest.raises(ValueError):
        p.raw_boxes[0, 0, 0] = 1.0  # read-only
    np.testing.assert_allclose(p.normalized(delivered=True)[0], p.layout(0).normalized_boxes())
    np.testing.assert_allclose(p.normalized()[0, 0, 0], -0.5 / 4.0)


def test_ground_truth_method_copies_the_reference():
    ref = bedroom()
    (p,) = baselines.GroundTruthLayouts().propose([graph_of(ref)], [ref], 3, [0])
    assert p.num_samples == 3 and all(p.layout(s) == ref for s in range(3))
