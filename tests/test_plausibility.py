"""Plausibility metrics, per-class size ranges and training sub-rooms, on hand-computed cases."""
import numpy as np
import pytest

from pipeline.data import relations
from pipeline.data.sizes import class_size_ranges, size_range_arrays
from pipeline.data.layout import Layout, LayoutObject
from pipeline.eval import metrics
from pipeline.graph import vocab
from pipeline.graph.scene_graph import GraphObject, SceneGraph


def test_objects_in_collision_col_obj_hand_computed():
    boxes = np.array([[0, 0, 0, 1, 1, 1],          # overlaps box 1 by half its volume
                      [0.5, 0, 0, 1.5, 1, 1],
                      [3, 3, 0, 4, 4, 1],          # alone
                      [3.2, 3.2, 1.0, 3.8, 3.8, 1.5]])  # on box 2: touches, no volume
    bins = np.zeros(4, int)
    hit = metrics.objects_in_collision(boxes, bins)
    assert hit.tolist() == [True, True, False, False]  # Col_obj = 2 / 4
    exempt = np.zeros((4, 4), bool)
    exempt[0, 1] = exempt[1, 0] = True
    assert not metrics.objects_in_collision(boxes, bins, exempt=exempt).any()


def test_graph_overlap_exempt():
    g = SceneGraph((GraphObject("nightstand"), GraphObject("table_lamp"), GraphObject("rug"),
                    GraphObject("wardrobe")), ((1, "on", 0), (3, "left of", 0)))
    ex = metrics.graph_overlap_exempt(g)
    assert ex[0, 1] and ex[1, 0]
    assert ex[2].all() and ex[:, 2].all()  # the rug
    assert not ex[0, 3] and not ex[3, 1]


def test_sizes_plausible_hand_computed():
    ranges = {"nightstand": {"low": [0.3, 0.3, 0.4], "high": [0.7, 0.6, 0.8]}}
    boxes = np.array([[0, 0, 0, 0.5, 0.4, 0.6],   # inside on every axis
                      [0, 0, 0, 0.5, 0.4, 0.03],  # 3 cm tall: implausible
                      [0, 0, 0, 0.5, 0.4, 0.6]])  # a class with no range
    ok = metrics.sizes_plausible(["nightstand", "nightstand", "sofa"], boxes, ranges)
    assert ok.tolist() == [True, False, False]


def test_active_latent_dims_hand_computed():
    mu = np.zeros((100, 4))
    logvar = np.zeros((100, 4))  # N(0, 1) posterior: KL 0
    mu[:, 1] = np.linspace(-1, 1, 100)  # KL 0.5 * mean(mu^2) ~ 0.17
    logvar[:, 2] = -0.05  # KL = -0.5 (1 - 0.05 - e^-0.05) ~ 0.0012: below 0.01
    assert metrics.active_latent_dims(mu, logvar) == 1


def test_size_distribution_distance_hand_computed():
    a = {"bed": np.tile([1.0, 2.0, 0.5], (10, 1))}
    b = {"bed": np.tile([1.0, 2.0, 0.5], (10, 1)) * np.e}  # every size e times larger
    assert metrics.size_distribution_distance(a, b) == pytest.approx(1.0)
    assert metrics.size_distribution_distance(a, a) == pytest.approx(0.0)
    assert np.isnan(metrics.size_distribution_distance({"bed": a["bed"][:3]}, b))  # too few


def _room():
    objs = (LayoutObject("double_bed", (1.0, 2.0, 0.0, 2.6, 4.0, 0.9)),
            LayoutObject("nightstand", (0.5, 3.5, 0.0, 1.0, 4.0, 0.5)),
            LayoutObject("table_lamp", (0.6, 3.6, 0.5, 0.9, 3.9, 0.9)),
            LayoutObject("wardrobe", (3.0, 0.0, 0.0, 4.0, 0.6, 2.0)),
            LayoutObject("desk", (3.0, 2.0, 0.0, 4.0, 2.6, 0.75)))
    return Layout((4.0, 4.0, 2.7), objs)


def test_random_sub_layout_keeps_supports_and_order():
    room = _room()
    seen = set()
    for seed in range(60):
        sub = relations.random_sub_layout(room, np.random.default_rng(seed))
        classes = sub.classes
        assert 2 <= sub.num_objects <= room.num_objects
        assert classes == [c for c in room.classes if c in classes]  # room order kept
        if "table_lamp" in classes:
            assert "nightstand" in classes  # the lamp keeps what it stands on
        seen.add(sub.num_objects)
    assert seen == {2, 3, 4, 5}


def test_class_size_ranges_quantiles_and_widening():
    lays = []
    for k in range(201):  # nightstand widths 0.30 .. 0.70
        w = 0.3 + 0.4 * k / 200
        lays.append(Layout((4, 4, 2.7), (LayoutObject("nightstand", (0, 0, 0, w, 0.4, 0.5)),)))
    r = class_size_ranges(lays)["nightstand"]
    assert r["count"] == 201
    assert r["median"] == pytest.approx([0.5, 0.4, 0.5])
    assert r["low"][0] == pytest.approx((0.3 + 0.4 * 0.005) / 1.1)
    assert r["high"][0] == pytest.approx((0.3 + 0.4 * 0.995) * 1.1)
    median, low, high = size_range_arrays({"nightstand": r})
    k = vocab.CLASS_INDEX["nightstand"]
    assert median[k].tolist() == pytest.approx(r["median"])
    assert low[vocab.CLASS_INDEX["sofa"]].tolist() == [0.01] * 3  # never seen: wide open


def test_plausibility_tally_counts_floating_objects():
    from pipeline.eval.plausibility import PlausibilityTally

    tally = PlausibilityTally()
    stand, bed_up = [0, 0, 0, 0.5, 0.5, 0.6], [1, 0, 1.5, 3, 1.6, 2.1]
    on_floor = [1, 0, 0, 3, 1.6, 0.6]
    none = np.zeros((2, 2), dtype=bool)
    tally.add(np.array([stand, bed_up], float), np.zeros(2, int), ["nightstand", "double_bed"],
              none, None, 0.05)
    tally.add(np.array([stand, on_floor], float), np.zeros(2, int), ["nightstand", "double_bed"],
              none, None, 0.05)
    summary = tally.summary({}, with_sizes=False)
    assert summary["floating"] == pytest.approx(1 / 4)
    assert summary["col_obj"] == 0.0
