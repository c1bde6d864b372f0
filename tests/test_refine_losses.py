"""The refinement loss pieces on cases small enough to compute by hand (the numbers are in the
comments): circular yaw, class-conditioned depth with and without the target prior, class
means, pooling, the depth and semantic terms, size L1, the weighted sum and its parts, and
the candidate's class weights. tests/test_refine.py checks the same functions on renders."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from pipeline.refine.losses import (LossTerms, candidate_class_weights, circular_soft_argmax,
                                    class_conditioned_depth, class_means, depth_loss,
                                    multiscale_pool, one_hot_labels, refinement_loss,
                                    semantic_ce, size_l1)
from pipeline.refine.settings import RefineSettings

D = torch.float64


def t(values):
    return torch.tensor(values, dtype=D)


def test_circular_soft_argmax_weights_the_unit_vectors():
    # K = 4 bins at 0, 90, 180, 270 degrees; logits ln 4, ln 2, 0, 0: p = (4, 2, 1, 1) / 8,
    # sum p (cos, sin) = (4 - 1, 2 - 1) / 8, so the yaw is atan2(1, 3).
    logits = t([math.log(4), math.log(2), 0.0, 0.0])
    assert float(circular_soft_argmax(logits)) == pytest.approx(math.atan2(1, 3), abs=1e-12)
    # Temperature 2 halves the logits: p = (2, sqrt 2, 1, 1) / (4 + sqrt 2), yaw atan2(sqrt 2 - 1, 1).
    assert float(circular_soft_argmax(logits, temperature=2.0)) == pytest.approx(
        math.atan2(math.sqrt(2) - 1, 1), abs=1e-12)
    # Bins 23 and 0 of 24 are neighbours: equal mass gives -7.5 degrees, not the linear 172.5.
    ring = torch.full((24,), -50.0, dtype=D)
    ring[[0, 23]] = 0.0
    assert float(circular_soft_argmax(ring)) == pytest.approx(-math.radians(7.5), abs=1e-9)
    # (..., K) batches: one yaw per row.
    assert circular_soft_argmax(torch.stack([logits, logits])).shape == (2,)


def test_one_hot_labels_puts_classes_before_the_pixels():
    labels = torch.tensor([[0, 2], [1, 2]])
    w = one_hot_labels(labels, 3)
    assert w.shape == (3, 2, 2) and w.dtype == torch.float32
    assert w[2].tolist() == [[0.0, 1.0], [0.0, 1.0]] and w[0].tolist() == [[1.0, 0.0], [0.0, 0.0]]
    assert one_hot_labels(labels[None], 3, D).shape == (1, 3, 2, 2)


def test_class_conditioned_depth_by_hand():
    depth = t([[2.0, 4.0]])
    w = t([[[0.5, 0.0]]])  # one class, half a pixel of mass on the first pixel
    # mean = sum(w D) / sum(w) = 1 / 0.5 = 2; map = w D + (1 - w) mean = [1 + 1, 0 + 2]
    np.testing.assert_allclose(class_conditioned_depth(depth, w, eps=0.0).numpy(), [[[2.0, 2.0]]])
    # eps in the denominator: mean = 1 / (0.5 + 0.5) = 1 -> [1 + 0.5, 1]
    np.testing.assert_allclose(class_conditioned_depth(depth, w, eps=0.5).numpy(), [[[1.5, 1.0]]])
    # Shrunk towards a prior mean 4 by 1 pseudo-pixel: mean = (1 + 4) / (0.5 + 1) = 10 / 3.
    shrunk = class_conditioned_depth(depth, w, prior_mean=t([[[4.0]]]))
    np.testing.assert_allclose(shrunk.numpy(), [[[1 + 5 / 3, 10 / 3]]])
    # prior_mass 3: mean = (1 + 12) / (0.5 + 3) = 26 / 7.
    heavy = class_conditioned_depth(depth, w, prior_mean=t([[[4.0]]]), prior_mass=3.0)
    np.testing.assert_allclose(heavy.numpy(), [[[1 + 13 / 7, 26 / 7]]])
    # A candidates at once: (A, H, W) and (A, C, H, W).
    batched = class_conditioned_depth(torch.stack([depth, depth]), torch.stack([w, w]), eps=0.0)
    assert batched.shape == (2, 1, 1, 2)


def test_class_means_over_their_pixels_and_zero_for_an_absent_class():
    depth = t([[1.0, 2.0], [3.0, 4.0]])
    labels = torch.tensor([[0, 0], [1, 1]])
    means = class_means(depth, labels, torch.tensor([0, 1, 5]))
    assert means.shape == (3, 1, 1)
    assert means.reshape(-1).tolist() == [1.5, 3.5, 0.0]


def test_multiscale_pool_keeps_scale_one_and_averages_blocks():
    x = t([[[1.0, 3.0, 5.0, 7.0], [1.0, 3.0, 5.0, 7.0]]])  # (C=1, H=2, W=4)
    full, half = multiscale_pool(x, (1, 2))
    assert full is x
    assert half.tolist() == [[[2.0, 6.0]]]


def test_depth_loss_by_hand():
    target_depth = t([[1.0, 3.0]])
    labels = torch.tensor([[0, 1]])  # two classes, one pixel each: target maps [1, 1], [3, 3]
    hard = one_hot_labels(labels, 2, D)
    # 0 up to the eps = 1e-6 of the target's own class means
    assert float(depth_loss(target_depth, hard, target_depth, labels)) == pytest.approx(0, abs=1e-10)
    # Candidate depth [2, 3] with the same labels: class 0 map [2, 2] (prior-shrunk mean
    # (2 + 1) / 2 = 1.5 elsewhere: [2, 1.5]); class 1 map: mean (3 + 3) / 2 = 3 -> [3, 3].
    # Squared errors: class 0 (1 + 0.25) / 2 = 0.625, class 1: 0. Sum over classes 0.625.
    cand = t([[2.0, 3.0]])
    assert float(depth_loss(cand, hard, target_depth, labels)) == pytest.approx(0.625)
    # Two rows of the same: class 0 now has 2 pixels of mass, so its prior-shrunk mean is
    # (4 + 1) / 3 = 5/3 and its map [2, 5/3]: full-resolution term (1 + 4/9) / 2 = 13/18;
    # pooled 2x2 -> one pixel: 11/6 against 1, (5/6)^2 = 25/36. Class 1 is 3 everywhere on
    # both sides. Scales are averaged: (13/18 + 25/36) / 2.
    wide_t, wide_c = t([[1.0, 3.0]]).repeat(2, 1), cand.repeat(2, 1)
    wide_l = labels.repeat(2, 1)
    both = depth_loss(wide_c, one_hot_labels(wide_l, 2, D), wide_t, wide_l, scales=(1, 2))
    assert float(both) == pytest.approx((13 / 18 + 25 / 36) / 2)
    # A candidates at once: one loss each.
    two = depth_loss(torch.stack([target_depth, cand]), torch.stack([hard, hard]),
                     target_depth, labels)
    np.testing.assert_allclose(two.numpy(), [0.0, 0.625], rtol=1e-5, atol=1e-10)


def test_semantic_ce_by_hand():
    labels = torch.tensor([[0, 1]])
    perfect = one_hot_labels(labels, 4, D)
    eps = 1e-3
    # Each pixel: -log((1 - eps) * 1 + eps / 4).
    expected = -math.log((1 - eps) + eps / 4)
    assert float(semantic_ce(perfect, labels)) == pytest.approx(expected, rel=1e-12)
    # Uniform 1/4 everywhere: -log((1 - eps) / 4 + eps / 4) = log 4, whatever eps.
    uniform = torch.full((4, 1, 2), 0.25, dtype=D)
    assert float(semantic_ce(uniform, labels, eps=0.1)) == pytest.approx(math.log(4))
    # Negative probabilities (a render's rounding) are clamped to 0 before the log: the
    # eps floor then gives -log(eps / 4) on that pixel.
    wrong = perfect.clone()
    wrong[0, 0, 0] = -0.5
    assert float(semantic_ce(wrong, labels)) == pytest.approx((-math.log(eps / 4) + expected) / 2)
    # Two scales: at scale 2 ... a 2x2 image pooled to one pixel; target histogram (0.5, 0.5).
    labels2 = torch.tensor([[0, 1], [0, 1]])
    probs = one_hot_labels(labels2, 2, D)
    pooled = -(0.5 * math.log((1 - eps) * 0.5 + eps / 2)) * 2
    full = -math.log((1 - eps) + eps / 2)
    assert float(semantic_ce(probs, labels2, scales=(1, 2))) == pytest.approx((full + pooled) / 2)


def test_size_l1_is_the_mean_absolute_change():
    s0 = t([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]])
    s = t([[1.5, 1.0, 1.0], [2.0, 1.0, 2.0]])
    assert float(size_l1(s, s0)) == pytest.approx(1.5 / 6)
    np.testing.assert_allclose(size_l1(torch.stack([s, s0]), s0).numpy(), [0.25, 0.0])


def _scene():
    labels = torch.tensor([[0, 1]])
    return t([[1.0, 3.0]]), labels, one_hot_labels(labels, 2, D)


def test_refinement_loss_is_the_weighted_sum_of_its_parts():
    depth, labels, probs = _scene()
    s0 = t([[1.0, 1.0, 1.0]])
    sizes = t([[1.6, 1.0, 1.0]])  # size L1 0.2
    cand = t([[2.0, 3.0]])  # depth term 0.625 (see test_depth_loss_by_hand)
    settings = RefineSettings(alpha=2.0, beta=3.0, gamma=5.0, pool_scales=(1,), delta=0.0)
    terms = refinement_loss(cand, probs, sizes, s0, depth, labels, settings, cand_labels=labels)
    sem = float(semantic_ce(probs, labels))
    assert float(terms.size) == pytest.approx(0.2)
    assert float(terms.depth) == pytest.approx(0.625)
    assert float(terms.total) == pytest.approx(2 * 0.2 + 3 * 0.625 + 5 * sem)
    # delta adds the plain per-pixel depth MSE ((2 - 1)^2 + 0) / 2 = 0.5.
    plus = refinement_loss(cand, probs, sizes, s0, depth, labels,
                           RefineSettings(alpha=2.0, beta=3.0, gamma=5.0, pool_scales=(1,),
                                          delta=4.0), cand_labels=labels)
    assert float(plus.total) == pytest.approx(float(terms.total) + 4 * 0.5)
    assert plus.as_floats()["plain_depth"] == pytest.approx(0.5)
    # The point term and the physical hinges, each times its weight.
    hinges = {"relation": t(0.1), "penetration": t(0.2), "outside": t(0.3)}
    full = refinement_loss(cand, probs, sizes, s0, depth, labels, settings, cand_labels=labels,
                           point_term=t(0.5), physics=hinges)
    extra = (settings.point_weight * 0.5 + settings.relation_weight * 0.1
             + settings.penetration_weight * 0.2 + settings.outside_weight * 0.3)
    assert float(full.total) == pytest.approx(float(terms.total) + extra)
    parts = full.as_floats()
    assert parts == pytest.approx({"total": float(full.total), "size": 0.2, "depth": 0.625,
                                   "plain_depth": 0.0, "semantic": sem, "points": 0.5, "relation": 0.1,
                                   "penetration": 0.2, "outside": 0.3, "box": 0.0})
    # The fitted-box term, times fit_box_weight.
    boxed = refinement_loss(cand, probs, sizes, s0, depth, labels, settings, cand_labels=labels,
                            box=t(0.25))
    assert float(boxed.total) == pytest.approx(float(terms.total) + settings.fit_box_weight * 0.25)
    assert boxed.as_floats()["box"] == pytest.approx(0.25)


def test_loss_parts_of_unused_terms_are_zero():
    depth, labels, probs = _scene()
    s0 = t([[1.0, 1.0, 1.0]])
    terms = refinement_loss(depth, probs, s0, s0, depth, labels, RefineSettings(pool_scales=(1,)),
                            cand_labels=labels)
    floats = terms.as_floats()
    assert floats["points"] == 0.0 and floats["relation"] == 0.0 and floats["size"] == 0.0
    assert floats["box"] == 0.0
    per = LossTerms(t([1.0, 2.0]), t([0.0, 0.5]), t([0.0, 0.0]), t([1.0, 1.5])).per_candidate()
    assert set(per) == {"total", "size", "depth", "plain_depth", "semantic", "points", "box",
                        "relation", "penetration", "outside"}
    assert per["total"].tolist() == [1.0, 2.0] and per["size"].tolist() == [0.0, 0.5]
    assert per["points"].tolist() == [0.0, 0.0] and per["outside"].dtype == np.float64
    partial = LossTerms(t(1.0), t(0.0), t(0.0), t(0.0), physics={"relation": t(0.25)})
    assert partial.as_floats()["relation"] == 0.25 and partial.as_floats()["outside"] == 0.0


def test_candidate_class_weights_modes():
    soft = t([[[0.7, 0.2]], [[0.3, 0.8]]]).requires_grad_()  # (C=2, 1, 2)
    labels = torch.tensor([[0, 1]])
    assert candidate_class_weights(soft, None, "soft") is soft
    hard = candidate_class_weights(soft, labels, "hard")
    assert hard.tolist() == [[[1.0, 0.0]], [[0.0, 1.0]]] and not hard.requires_grad
    st = candidate_class_weights(soft, labels, "straight_through")
    assert st.tolist() == hard.tolist()  # the hard value ...
    st.sum().backward()
    assert soft.grad.tolist() == [[[1.0, 1.0]], [[1.0, 1.0]]]  # ... the soft gradient
    for mode in ("hard", "straight_through"):
        with pytest.raises(ValueError) as exc:
            candidate_class_weights(soft, None, mode)
        assert str(exc.value) == f"candidate mask {mode!r} needs the candidate's labels"
