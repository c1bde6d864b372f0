"""Refinement: loss pieces against hand-computed values, the circular soft-argmax, gradients,
a seeded end-to-end refinement, and every error path of run_refine's core."""
from __future__ import annotations

import dataclasses

import math

import numpy as np
import pytest
import torch

from pipeline.errors import InputError


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Tiny tensors: intra-op threads only add scheduling cost on a busy 2-core machine."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)

from pipeline.refine.losses import (circular_soft_argmax, class_conditioned_depth, depth_loss,
    multiscale_pool, one_hot_labels, refinement_loss, semantic_ce, size_l1)
from pipeline.refine.loop import boxes_to_metric
from pipeline.refine.settings import RefineSettings


# ----------------------------------------------------------------------------- loss pieces
def test_class_conditioned_depth_hard_labels_match_paper_definition():
    depth = torch.tensor([[1.0, 2.0], [3.0, 4.0]])
    labels = torch.tensor([[0, 1], [1, 1]])
    out = class_conditioned_depth(depth, one_hot_labels(labels, 3))
    # class 0: only pixel (0,0) = 1 -> kept there, mean 1 elsewhere
    assert torch.allclose(out[0], torch.tensor([[1.0, 1.0], [1.0, 1.0]]))
    # class 1: pixels 2, 3, 4 kept, mean 3 fills (0,0)
    assert torch.allclose(out[1], torch.tensor([[3.0, 2.0], [3.0, 4.0]]))


def test_class_conditioned_depth_soft_weights():
    depth = torch.tensor([[2.0, 4.0]])
    w = torch.tensor([[[0.5, 0.5]]])  # (1, 1, 2): mass 1, mean (1 + 2) / 1 = 3
    out = class_conditioned_depth(depth, w)
    assert torch.allclose(out, torch.tensor([[[2.5, 3.5]]]), atol=1e-5)


def test_depth_loss_hand_case_and_only_target_classes():
    tdepth = torch.tensor([[1.0, 1.0], [1.0, 1.0]])
    tlabels = torch.tensor([[0, 0], [1, 1]])
    cdepth = torch.tensor([[1.0, 1.0], [1.0, 3.0]])
    # candidate semantics: hard, equal to the target's, plus a class 2 the target lacks
    cw = one_hot_labels(tlabels, 3)
    assert float(depth_loss(tdepth, cw, tdepth, tlabels)) == pytest.approx(0.0)
    # class 1 candidate map: kept 1, 3; its mean, shrunk towards the target's class mean 1 by one
    # pseudo-pixel, (1 + 3 + 1) / 3 = 5/3 fills -> [[5/3, 5/3], [1, 3]] vs target [[1,1],[1,1]]:
    # MSE (2 (2/3)^2 + 0 + 4) / 4; class 0: all ones vs all ones -> 0.
    assert float(depth_loss(cdepth, cw, tdepth, tlabels)) == pytest.approx((2 * (2 / 3) ** 2 + 4) / 4)
    # without the pseudo-pixel (plain class mean 2): the paper's formula exactly
    plain = class_conditioned_depth(cdepth, cw[1:2])
    assert torch.allclose(plain[0], torch.tensor([[2.0, 2.0], [1.0, 3.0]]))
    # class 2 never appears in the target: it adds nothing to the depth term
    cw2 = cw.clone()
    cw2[:, 0, 0] = torch.tensor([0.0, 0.0, 1.0])
    loss = depth_loss(tdepth, cw2, tdepth, tlabels)
    # class 0 candidate now keeps only (0,1): mean 1 -> map all ones; no change from class 2
    assert float(loss) == pytest.approx(0.0)


def test_multiscale_pool_is_average_pooling_not_resizing():
    x = torch.arange(16.0).reshape(1, 4, 4)
    p1, p2, p4 = multiscale_pool(x, (1, 2, 4))
    assert torch.equal(p1, x)
    assert torch.allclose(p2, torch.tensor([[[2.5, 4.5], [10.5, 12.5]]]))
    assert torch.allclose(p4, torch.tensor([[[7.5]]]))


def test_semantic_ce_hand_cases():
    labels = torch.tensor([[0, 1], [2, 1]])
    uniform = torch.full((4, 2, 2), 0.25)
    assert float(semantic_ce(uniform, labels)) == pytest.approx(math.log(4), rel=1e-6)
    eps = 1e-3
    perfect = one_hot_labels(labels, 4)
    assert float(semantic_ce(perfect, labels, eps=eps)) == pytest.approx(
        -math.log(1 - eps + eps / 4), rel=1e-5)
    # pooled at scale 2: target histogram (1/4, 1/2, 1/4, 0) vs pooled perfect = same histogram
    hist = torch.tensor([0.25, 0.5, 0.25, 0.0])
    expected = -(hist * torch.log((1 - eps) * hist + eps / 4)).sum()
    got = semantic_ce(perfect, labels, scales=(2,), eps=eps)
    assert float(got) == pytest.approx(float(expected), rel=1e-5)


def test_size_l1_and_boxes_to_metric():
    s = torch.tensor([[1.0, 2.0, 3.0]])
    assert float(size_l1(s, torch.tensor([[1.5, 2.0, 2.0]]))) == pytest.approx(0.5)
    boxes = torch.tensor([[0.25, 0.5, 0.0, 0.75, 0.5, 0.5]])  # flat in y -> floored
    centers, sizes = boxes_to_metric(boxes, (4.0, 2.0, 2.0), min_size_m=0.05)
    assert torch.allclose(centers, torch.tensor([[2.0, 1.0, 0.5]]))
    assert torch.allclose(sizes, torch.tensor([[2.0, 0.05, 1.0]]))


# ---------------------------------------------------------------------- circular soft-argmax
def test_circular_soft_argmax_peaks_and_wrap():
    logits = torch.full((24, 24), -30.0)
    logits[torch.arange(24), torch.arange(24)] = 30.0
    yaw = circular_soft_argmax(logits)
    expected = torch.remainder(torch.arange(24) * (2 * math.pi / 24) + math.pi, 2 * math.pi) - math.pi
    assert torch.allclose(torch.remainder(yaw - expected + math.pi, 2 * math.pi) - math.pi,
                          torch.zeros(24), atol=1e-5)
    # equal mass on bins 23 and 0: the answer is between them (-7.5 deg), not bin 11.5
    wrap = torch.full((24,), -30.0)
    wrap[[0, 23]] = 30.0
    assert math.degrees(float(circular_soft_argmax(wrap))) == pytest.approx(-7.5, abs=1e-4)
    # and the gradient moves the yaw smoothly across the wrap
    x = wrap.clone().requires_grad_(True)
    circular_soft_argmax(x).backward()
    assert x.grad[0] > 0 and x.grad[23] < 0  # more bin 0 -> yaw up, more bin 23 -> yaw down


def test_circular_soft_argmax_temperature_sharpens():
    logits = torch.tensor([2.0, 1.0] + [0.0] * 22)
    hot = circular_soft_argmax(logits, temperature=10.0)
    cold = circular_soft_argmax(logits, temperature=0.01)
    assert abs(float(cold)) < 1e-4  # argmax bin 0
    assert abs(float(hot)) > abs(float(cold))


# ------------------------------------------------------------------------------ gradients
def test_refinement_loss_gradient_matches_finite_differences():
    torch.manual_seed(0)
    h = w = 4
    c = 3
    clabels = torch.randint(0, 3, (4, 4))
    depth = (torch.rand(h, w, dtype=torch.float64) * 3 + 0.5).requires_grad_(True)
    logits = torch.randn(c, h, w, dtype=torch.float64, requires_grad=True)
    sizes = torch.rand(3, 3, dtype=torch.float64, requires_grad=True)
    s0 = torch.rand(3, 3, dtype=torch.float64)
    tdepth = torch.rand(h, w, dtype=torch.float64) * 3 + 0.5
    tlabels = torch.randint(0, c, (h, w))

    for mode in ("soft", "hard"):  # straight-through is not a true gradient by design
        settings = RefineSettings(pool_scales=(1, 2), resolution=4, alpha=0.3, beta=1.0,
                                  gamma=0.5, candidate_mask=mode)

        def f(d, lg, s):
            return refinement_loss(d, torch.softmax(lg, 0), s, s0 + 0.5, tdepth, tlabels,
                                   settings, cand_labels=clabels).total

        assert torch.autograd.gradcheck(f, (depth, logits, sizes), eps=1e-6, atol=1e-5, rtol=1e-4)


def test_point_box_distance_hand_cases():
    from pipeline.refine.points import point_box_distance2

    centers = torch.tensor([[0.0, 0.0, 0.0]])
    sizes = torch.tensor([[2.0, 1.0, 1.0]])
    pts = torch.tensor([[0.5, 0.2, 0.1],    # inside
                        [2.0, 0.0, 0.0],    # 1 m beyond the +x face
                        [1.0, 1.5, 0.5],    # 1 m beyond +y (on the x face, the top)
                        [0.0, 2.0, 0.0]])
    d = point_box_distance2(pts, centers, sizes, torch.zeros(1))
    assert torch.allclose(d[:, 0], torch.tensor([0.0, 1.0, 1.0, 2.25]))
    # Yawed by 90 degrees the box is 1 x 2 in plan: (0, 2, 0) is 1 m from its +y face and
    # (1, 1.5, 0.5) 0.5 m beyond both its +x and +y faces.
    d = point_box_distance2(pts, centers, sizes, torch.tensor([math.pi / 2]))
    assert torch.allclose(d[:, 0], torch.tensor([0.0, 2.25, 0.5, 1.0]), atol=1e-6)


def test_point_box_terms_zero_at_cover_and_gradient_matches_finite_differences():
    from pipeline.refine.points import TargetPoints, point_box_terms

    pts = TargetPoints(torch.tensor([[0.0, 0.0, 0.2], [0.3, 0.1, 0.1], [2.0, 2.0, 0.3]]),
                       torch.tensor([5, 5, 7]))
    classes = torch.tensor([5, 7, 9])  # class 9 is not shown: adds nothing
    centers = torch.tensor([[0.1, 0.0, 0.2], [2.0, 2.1, 0.3], [5.0, 5.0, 0.0]], dtype=torch.float64)
    sizes = torch.tensor([[1.0, 1.0, 1.0], [0.5, 0.5, 0.8], [0.2, 0.2, 0.2]], dtype=torch.float64)
    yaw = torch.zeros(3, dtype=torch.float64)
    assert float(point_box_terms(pts, centers, sizes, yaw, classes)) == 0.0
    moved = centers + torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
                                   dtype=torch.float64)
    # Class 5's points are now 0.6 / 0.3 m outside the box (mean of 0.36 and 0.09 over class 5,
    # class 7 covered: cover = 0.225 / 2); reach: box 0 to its nearest point 0.3^2, box 1 0.
    value = point_box_terms(pts, moved, sizes, yaw, classes)
    assert float(value) == pytest.approx((0.36 + 0.09) / 2 / 2 + 0.1 * (0.09 + 0.0) / 2)
    params = torch.cat([moved.ravel(), sizes.ravel(), torch.tensor([0.3, -0.2, 0.1],
                                                                   dtype=torch.float64)])

    def f(x):
        return point_box_terms(pts, x[:9].reshape(3, 3), x[9:18].reshape(3, 3), x[18:], classes)

    x = params.clone().requires_grad_()
    f(x).backward()
    eps = 1e-6
    fd = torch.stack([(f(params + eps * e) - f(params - eps * e)) / (2 * eps)
                      for e in torch.eye(len(params), dtype=torch.float64)])
    assert torch.allclose(x.grad, fd, atol=1e-6, rtol=1e-4)


def test_point_box_terms_of_stacked_layouts_are_each_ones_alone():
    """(A, O, 3) inputs give A values, each the term of that layout alone; a class without
    boxes (4) and boxes without points (9) add nothing; no matching pair at all gives 0."""
    from pipeline.refine.points import TargetPoints, point_box_terms

    gen = torch.Generator().manual_seed(3)
    pts = TargetPoints(torch.rand(60, 3, generator=gen) * 3,
                       torch.tensor([5, 7, 4] * 20))
    classes = torch.tensor([5, 7, 5, 9])
    centers = torch.rand(3, 4, 3, generator=gen, dtype=torch.float64) * 3
    sizes = torch.rand(3, 4, 3, generator=gen, dtype=torch.float64) + 0.1
    yaw = torch.rand(3, 4, generator=gen, dtype=torch.float64) * 3
    stacked = point_box_terms(pts, centers, sizes, yaw, classes)
    assert stacked.shape == (3,)
    for a in range(3):
        alone = point_box_terms(pts, centers[a], sizes[a], yaw[a], classes)
        assert alone.shape == () and float(alone) == pytest.approx(float(stacked[a]), rel=1e-12)
        # by hand: per class the mean nearest squared distance, and per box its nearest point
        from pipeline.refine.points import point_box_distance2

        d = point_box_distance2(pts.points.double(), centers[a], sizes[a], yaw[a])  # (N, O)
        cover = np.mean([float(d[pts.classes == k][:, classes == k].min(1).values.mean())
                         for k in (5, 7)])
        reach = np.mean([float(d[pts.classes == classes[o]][:, o].min()) for o in range(3)])
        assert float(alone) == pytest.approx(cover + 0.1 * reach, rel=1e-9)
    none = point_box_terms(pts, centers[:, 3:], sizes[:, 3:], yaw[:, 3:], classes[3:])
    assert torch.equal(none, torch.zeros(3, dtype=torch.float64))


def test_target_points_lie_on_their_objects(mitsuba_variant):
    """A rendered room's object pixels, lifted back to 3D, lie on (within a few mm of) the boxes
    of their class; outline pixels are dropped."""
    from pipeline.graph import vocab
    from pipeline.render.camera import Camera
    from pipeline.data.layout import Layout
    from pipeline.refine.points import point_box_distance2, target_points
    from pipeline.render.renderer import LayoutParams, RenderSettings, render_layout

    layout = Layout.from_arrays((4.0, 4.0, 2.6), ["double_bed", "wardrobe"],
                                [[1.0, 2.0, 0.0, 2.6, 3.9, 0.6], [2.9, 3.2, 0.0, 3.9, 3.8, 2.0]],
                                [0, 0])
    cam = Camera.for_room(layout.room_size, 48)
    views = render_layout(layout, cam, RenderSettings(spp=16))
    pts = target_points(views.depth.numpy(), views.labels.numpy(), cam, max_points=500, seed=1)
    index = {vocab.CLASS_INDEX[c]: i for i, c in enumerate(layout.classes)}
    assert 50 < len(pts.points) <= 500 and set(pts.classes.tolist()) == set(index)
    p = LayoutParams.from_layout(layout)
    d = point_box_distance2(pts.points, p.centers, p.sizes, p.yaw).sqrt()  # (N, 2)
    own = d[torch.arange(len(d)), torch.tensor([index[int(c)] for c in pts.classes])]
    assert float(own.max()) < 0.03  # meshes fill their boxes only roughly: a few cm


def test_settings_validation():
    with pytest.raises(InputError, match="optimize"):
        RefineSettings(optimize="everything")
    with pytest.raises(InputError, match="init"):
        RefineSettings(init="target")
    with pytest.raises(InputError, match="pool"):
        RefineSettings(pool_scales=(1, 256), resolution=128)
    with pytest.raises(InputError, match="steps"):
        RefineSettings(steps=-1)


# --------------------------------------------------------------- the loop, renderer-free
# A tiny differentiable top-down "renderer" and a small decoder stand in for Mitsuba and the
# trained model, so the loop's mechanics (optimizer kept per attempt, decoder copies, best of
# attempts, prior-only start) are checked in well under a second. The real pipeline is checked
# end to end further down.
from dataclasses import dataclass as _dataclass  # noqa: E402

from pipeline.refine import loop as refine_mod  # noqa: E402
from pipeline.graph import vocab  # noqa: E402
from pipeline.data.layout import Layout  # noqa: E402
from pipeline.graph.scene_graph import GraphObject, SceneGraph  # noqa: E402

ROOM = (4.0, 4.0, 2.5)
GRAPH = SceneGraph((GraphObject("double_bed"), GraphObject("wardrobe")), ())


@_dataclass(frozen=True)
class _Params:
    centers: torch.Tensor
    sizes: torch.Tensor
    yaw: torch.Tensor


@_dataclass(frozen=True)
class _Views:
    depth: torch.Tensor
    semantics: torch.Tensor
    labels: torch.Tensor
    instances: torch.Tensor


class _TopDown:
    """Orthographic view from above, soft box edges: depth = ceiling height - top of the box."""

    def __init__(self, classes, res=16, tau=0.12):
        self.cls = [vocab.CLASS_INDEX[c] for c in classes]
        g = (torch.arange(res) + 0.5) / res
        self.py, self.px = torch.meshgrid(g * ROOM[1], g * ROOM[0], indexing="ij")
        self.tau = tau
        self.calls = 0

    def __call__(self, p, seed=None):
        self.calls += 1
        c, s = p.centers, p.sizes
        ox = torch.sigmoid((s[:, 0, None, None] / 2 - (self.px - c[:, 0, None, None]).abs()) / self.tau)
        oy = torch.sigmoid((s[:, 1, None, None] / 2 - (self.py - c[:, 1, None, None]).abs()) / self.tau)
        occ = (ox * oy).clamp(1e-6, 1 - 1e-6)  # (O, H, W)
        bg = torch.prod(1 - occ, 0)
        w = torch.cat([bg[None], occ], 0)
        w = w / w.sum(0, keepdim=True)  # (O + 1, H, W)
        top = torch.cat([torch.zeros(1), c[:, 2] + s[:, 2] / 2])
        depth = ROOM[2] - (w * top[:, None, None]).sum(0)
        sem = torch.zeros((len(vocab.OBJECT_CLASSES),) + depth.shape)
        sem = sem.index_add(0, torch.tensor([0] + self.cls), w)
        return _Views(depth, sem, sem.argmax(0), w.argmax(0))


class _TinyGenerator:
    """decode: z (O, 8) -> room-normalized boxes (O, 6) and angle logits (O, 24)."""

    def __init__(self):
        torch.manual_seed(0)
        self.decoder = torch.nn.Linear(8, 3 + 24)
        self.encode_calls = 0

    def prior_sample(self, graph, n, seed, prior="fitted"):
        gen = torch.Generator().manual_seed(seed)
        return torch.randn(n, graph.num_objects, 8, generator=gen)

    def encode(self, graph, layout):
        self.encode_calls += 1
        return torch.zeros(graph.num_objects, 8), torch.full((graph.num_objects, 8), -4.0)

    def decode(self, graph, z, room_size):
        out = self.decoder(z)  # (O, 27) or (S, O, 27), like the real decode
        center = 0.2 + 0.6 * torch.sigmoid(out[..., :3])
        half = torch.tensor([0.12, 0.15, 0.15])
        return torch.cat([center - half, center + half], -1), out[..., 3:]


def _target_of(layout, res=16):
    r = _TopDown(layout.classes, res=res)
    c = torch.as_tensor(layout.boxes[:, :3] + layout.boxes[:, 3:], dtype=torch.float32) / 2
    s = torch.as_tensor(layout.boxes[:, 3:] - layout.boxes[:, :3], dtype=torch.float32)
    v = r(_Params(c, s, torch.zeros(len(c))))
    return v.depth.detach(), v.labels


def _fake_refine(settings, gen=None, **kw):
    if settings.init == "fit":  # the default start needs a fitted target; these fakes have none
        settings = dataclasses.replace(settings, init="prior")
    gen = gen or _TinyGenerator()
    truth = Layout.from_arrays(ROOM, GRAPH.classes if hasattr(GRAPH, "classes") else
                               [o.cls for o in GRAPH.objects],
                               [[0.6, 0.6, 0.0, 1.6, 1.8, 0.75], [2.4, 2.0, 0.0, 3.4, 3.2, 0.75]],
                               [0, 0])
    tdepth, tlabels = _target_of(truth)
    res = refine_mod.refine(gen, GRAPH, tdepth, tlabels,
                            lambda sizes, resolution=16: _TopDown(truth.classes, res=resolution),
                            _Params,
                            settings, room_size=ROOM, ground_truth=truth, **kw)
    return res, gen, truth


@pytest.mark.parametrize("batched", [True, False])
def test_refine_loop_mechanics(monkeypatch, batched):
    import pipeline.refine.decoding as decoding

    made = []
    real_adam = decoding.Adam
    monkeypatch.setattr(decoding, "Adam", lambda *a, **k: made.append(1) or real_adam(*a, **k))
    settings = RefineSettings(steps=20, attempts=3, resolution=16, pool_scales=(1, 2),
                              lr_latent=0.1, lr_decoder=1e-2, progress=False, point_weight=0.0,
                              point_warmup_steps=0, batched=batched, coarse_fraction=0.0,
                              keep_attempts=0)
    gen = _TinyGenerator()
    before = [p.detach().clone() for p in gen.decoder.parameters()]
    res, _, truth = _fake_refine(settings, gen)
    # sequential: one optimizer per attempt, kept across its 20 steps; batched: one for all
    assert len(made) == (1 if batched else 3)
    assert gen.encode_calls == 0  # the prior start never looks at the target's layout
    for p, q in zip(gen.decoder.parameters(), before):  # the caller's model is untouched
        assert torch.equal(p.detach(), q) and p.grad is None
    assert res.losses.shape == (3, 21)
    assert res.best_attempt == int(np.argmin([a.best_loss for a in res.attempts]))
    for a in res.attempts:  # each result is its lowest-loss iterate
        assert a.best_loss == pytest.approx(a.losses.min()) and a.losses[a.best_step] == a.best_loss
    assert res.losses[res.best_attempt, -1] < 0.7 * res.losses[res.best_attempt, 0]
    assert res.refined.num_objects == 2 and res.seconds_per_step > 0
    # seeded: the same settings give the same losses
    again, _, _ = _fake_refine(settings)
    np.testing.assert_array_equal(res.losses, again.losses)


@pytest.fixture
def float64_default():
    """torch's default dtype float64 for one test (the toy generator and every tensor the loop
    makes follow it), restored afterwards."""
    old = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    yield
    torch.set_default_dtype(old)


def _lockstep_case(optimize: str, **extra):
    """Target points of a two-object layout and the settings of the lock-step comparisons
    (every loss term on, 3 attempts, 12 steps, full resolution every step)."""
    points = _points_of(Layout.from_arrays(ROOM, [o.cls for o in GRAPH.objects],
                                           [[0.6, 0.6, 0.0, 1.6, 1.8, 0.75],
                                            [2.4, 2.0, 0.0, 3.4, 3.2, 0.75]], [0, 0]))
    base = dict(steps=12, attempts=3, resolution=16, pool_scales=(1, 2), lr_latent=0.1,
                lr_decoder=1e-2, progress=False, point_weight=5.0, point_warmup_steps=5,
                relation_weight=1.0, penetration_weight=1.0, outside_weight=1.0,
                optimize=optimize, box_offsets=True, coarse_fraction=0.0, keep_attempts=0)
    return points, {**base, **extra}


@pytest.mark.parametrize("optimize", ["latent+decoder", "latent"])
def test_batched_attempts_move_as_the_sequential_ones_in_float64(optimize, float64_default):
    """In float64 the two paths agree to rounding: the float32 drift of the test below is
    summation order, not a different computation (grounded objects make Adam amplify it: a
    1.4e-3 relative drift in float32, 0 in float64)."""
    points, base = _lockstep_case(optimize)
    seq, _, _ = _fake_refine(RefineSettings(**base, batched=False), points=points)
    bat, _, _ = _fake_refine(RefineSettings(**base, batched=True), points=points)
    np.testing.assert_allclose(bat.losses, seq.losses, rtol=1e-9, atol=1e-12)
    for a, b in zip(bat.attempts, seq.attempts):
        np.testing.assert_allclose(a.refined.boxes, b.refined.boxes, rtol=1e-9, atol=1e-12)
    assert np.all(seq.losses[:, -1] < seq.losses[:, 0])  # every attempt did optimize


@pytest.mark.parametrize("optimize", ["latent+decoder", "latent"])
def test_batched_attempts_move_as_the_sequential_ones(optimize):
    """Lock step (one decode of all decoder copies, one loss, one Adam over the stacks) gives
    each attempt the losses it has when run alone, step by step, with every loss term on
    (float32, heights free: see the float64 test above for the grounded default)."""
    points, base = _lockstep_case(optimize, ground_objects=False)
    seq, _, _ = _fake_refine(RefineSettings(**base, batched=False), points=points)
    bat, _, _ = _fake_refine(RefineSettings(**base, batched=True), points=points)
    # float32 sums in another order drift apart over 12 Adam steps: 2.2e-4 relative on one
    # CPU model, 2e-4 on another; a wrong gradient or a mixed-up attempt is off by percents.
    np.testing.assert_allclose(bat.losses, seq.losses, rtol=1e-3, atol=1e-6)
    for a, b in zip(bat.attempts, seq.attempts):
        for k in a.terms:  # a small term inherits the total's drift: 3e-4 absolute seen
            np.testing.assert_allclose(a.terms[k], b.terms[k], rtol=1e-3, atol=2e-3)
    assert bat.best_attempt == seq.best_attempt
    assert seq.losses[:, -1].max() < seq.losses[:, 0].min()  # it did optimize


def test_coarse_phase_and_dropping():
    renders = []

    def make(sizes, resolution=None):
        renders.append(resolution)
        return _TopDown([o.cls for o in GRAPH.objects], res=resolution or 64)

    truth = Layout.from_arrays(ROOM, [o.cls for o in GRAPH.objects],
                               [[0.6, 0.6, 0.0, 1.6, 1.8, 0.75], [2.4, 2.0, 0.0, 3.4, 3.2, 0.75]],
                               [0, 0])
    tdepth, tlabels = _target_of(truth, res=64)
    settings = RefineSettings(steps=10, attempts=4, resolution=64, pool_scales=(1, 2),
                              lr_latent=0.1, progress=False, point_weight=0.0,
                              point_warmup_steps=0, coarse_fraction=0.4, keep_attempts=2,
                              drop_fraction=0.5, init="prior")
    assert settings.coarse_steps == 4 and settings.coarse_resolution == 32
    assert RefineSettings(resolution=32).coarse_steps == 0  # a 16 px phase is skipped
    assert settings.drop_step == 5
    res = refine_mod.refine(_TinyGenerator(), GRAPH, tdepth, tlabels, make, _Params, settings,
                            room_size=ROOM, ground_truth=truth)
    # one renderer per attempt and size, the full-size ones twice: the start is scored at full
    # resolution before the coarse phase (an AttemptsRenderer keeps one scene instead)
    assert renders.count(32) == 4 and renders.count(None) == 8
    live = ~np.isnan(res.losses[:, -1])
    assert live.sum() == 2  # two attempts went on after step 5 ...
    ranked = np.argsort(res.losses[:, 4], kind="stable")[:2]
    assert sorted(np.nonzero(live)[0].tolist()) == sorted(ranked.tolist())  # ... the best two
    assert np.all(~np.isnan(res.losses[~live][:, :5])) and np.all(np.isnan(res.losses[~live][:, 5:]))
    assert live[res.best_attempt]
    for a, rec in enumerate(res.attempts):
        assert rec.best_step == 0 or rec.best_step >= 4  # full-resolution iterates only
        assert np.isfinite(rec.best_loss) == bool(live[a])


@pytest.mark.parametrize("optimize", ["latent+decoder", "latent"])
def test_dropped_attempts_leave_the_survivor_as_it_was(optimize, float64_default):
    """Dropping cuts the stacked latents, offsets, decoder copies and their Adam state to the
    attempts that go on; the survivor then moves exactly as it does when nobody is dropped."""
    points, base = _lockstep_case(optimize)
    base.update(steps=8)
    full, _, _ = _fake_refine(RefineSettings(**base), points=points)
    cut, _, _ = _fake_refine(RefineSettings(**{**base, "keep_attempts": 1,
                                               "drop_fraction": 0.5}), points=points)
    live = np.nonzero(~np.isnan(cut.losses[:, -1]))[0]
    assert len(live) == 1
    a = int(live[0])
    assert a == int(np.argmin(full.losses[:, 3]))  # the best one after step 3 went on
    np.testing.assert_allclose(cut.losses[a], full.losses[a], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cut.attempts[a].refined.boxes, full.attempts[a].refined.boxes,
                               rtol=1e-9, atol=1e-12)
    assert np.all(np.isnan(np.delete(cut.losses, a, 0)[:, 4:]))


def test_keep_optimizer_rows_slices_parameters_and_adam_state():
    from pipeline.refine.decoding import adam, keep_optimizer_rows

    torch.manual_seed(0)
    w = torch.nn.Parameter(torch.randn(4, 3, 2))
    opt = adam([{"params": [w], "lr": 0.1}])
    for _ in range(3):
        opt.zero_grad()
        (w ** 2 * torch.arange(1.0, 5.0)[:, None, None]).sum().backward()
        opt.step()
    state = {k: v.clone() for k, v in opt.state[w].items()}
    replaced = keep_optimizer_rows(opt, [1, 3])
    new = replaced[w]
    assert new.shape == (2, 3, 2) and isinstance(new, torch.nn.Parameter)
    assert torch.equal(new.detach(), w.detach()[[1, 3]])
    assert opt.param_groups[0]["params"] == [new] and w not in opt.state
    assert torch.equal(opt.state[new]["exp_avg"], state["exp_avg"][[1, 3]])
    assert torch.equal(opt.state[new]["exp_avg_sq"], state["exp_avg_sq"][[1, 3]])
    assert torch.equal(opt.state[new]["step"], state["step"])
    # one more step moves the kept rows as it moves them in the full stack
    ref = w.detach().clone().requires_grad_(True)
    ref_opt = adam([{"params": [ref], "lr": 0.1}])
    ref_opt.state[ref] = {k: v.clone() for k, v in state.items()}
    for p, o, scale in ((ref, ref_opt, torch.arange(1.0, 5.0)), (new, opt, torch.tensor([2.0, 4.0]))):
        o.zero_grad()
        (p ** 2 * scale[:, None, None]).sum().backward()
        o.step()
    torch.testing.assert_close(new.detach(), ref.detach()[[1, 3]], rtol=0, atol=0)


def test_refine_latent_only_and_posterior_protocol():
    settings = RefineSettings(steps=3, attempts=2, resolution=16, pool_scales=(1,),
                              optimize="latent", init="posterior", progress=False,
                              point_weight=0.0, point_warmup_steps=0)
    res, gen, _ = _fake_refine(settings)
    assert gen.encode_calls == 1 and res.losses.shape == (2, 4)
    with pytest.raises(InputError, match="posterior"):
        refine_mod.initial_latents(gen, GRAPH, settings, ground_truth=None)


def _points_of(layout, per_object=40, seed=0):
    """Points spread through each box of a layout, with its class: a stand-in for a target's
    lifted pixels."""
    from pipeline.refine.points import TargetPoints

    rng = np.random.default_rng(seed)
    pts, cls = [], []
    for box, c in zip(layout.boxes, layout.classes):
        pts.append(box[:3] + rng.random((per_object, 3)) * (box[3:] - box[:3]))
        cls += [vocab.CLASS_INDEX[c]] * per_object
    return TargetPoints(torch.tensor(np.concatenate(pts), dtype=torch.float32), torch.tensor(cls))


def test_warm_up_and_point_term_pull_boxes_to_the_target_points():
    from pipeline.eval.metrics import mean_iou_3d

    base = dict(steps=4, attempts=2, resolution=16, pool_scales=(1,), progress=False,
                lr_latent=0.05)
    plain, _, truth = _fake_refine(RefineSettings(**base, point_weight=0.0, point_warmup_steps=0))
    with pytest.raises(InputError, match="3D points"):
        _fake_refine(RefineSettings(**base))  # the defaults use points: they must be given
    points = _points_of(truth)
    gen = _TinyGenerator()
    before = [p.detach().clone() for p in gen.decoder.parameters()]
    warm, _, _ = _fake_refine(RefineSettings(**base, point_warmup_steps=60, point_weight=5.0), gen,
                              points=points)
    for p, q in zip(gen.decoder.parameters(), before):  # the caller's model is untouched
        assert torch.equal(p.detach(), q) and p.grad is None
    assert warm.attempts[0].initial.boxes.tolist() == plain.attempts[0].initial.boxes.tolist()
    assert warm.attempts[0].terms["points"][0] > 0  # the point term is logged per step
    assert mean_iou_3d(warm.refined, truth) > mean_iou_3d(plain.refined, truth)


# ------------------------------------------------------------------ the real pipeline, CLI core
REPO = __import__("pathlib").Path(__file__).resolve().parent.parent
CHECKPOINT = REPO / "scenes" / "checkpoints" / "sln.pt"


@pytest.fixture(scope="module")
def small_target(tmp_path_factory, mitsuba_variant):
    """A 32 x 32 target EXR of a held-out procedural room (ground truth in the header)."""
    from pipeline.render.exr import write_target
    from pipeline.data.procedural import generate_room
    from pipeline.render.targets import make_target

    layout = next(lay for lay in (generate_room(900_000 + i) for i in range(50))
                  if 4 <= lay.num_objects <= 7)
    path = tmp_path_factory.mktemp("target") / "small.exr"
    write_target(path, make_target(layout, resolution=32, spp=16, seed=1))
    return path


@pytest.fixture(scope="module")
def checkpoint():
    if not CHECKPOINT.is_file():
        pytest.skip("the shipped checkpoint scenes/checkpoints/sln.pt is not there")
    return CHECKPOINT


def _core(**kw):
    from pipeline.refine.run import refine_target

    base = dict(steps=1, attempts=1, resolution=32, spp=1, progress=False)
    base.update(kw)
    return refine_target(**base)


def _assert_fails(tmp_path, match, **kw):
    out = tmp_path / "out"
    with pytest.raises(InputError, match=match):
        _core(out=out, **kw)
    assert not out.exists() and not any(p.name.startswith(".out") for p in tmp_path.iterdir())


def test_error_missing_target(tmp_path, mitsuba_variant, checkpoint):
    _assert_fails(tmp_path, "does not exist", target_path=tmp_path / "nope.exr",
                  checkpoint=checkpoint)


def test_error_unreadable_target(tmp_path, mitsuba_variant, checkpoint):
    bad = tmp_path / "bad.exr"
    bad.write_bytes(b"not an exr at all")
    _assert_fails(tmp_path, "not a readable OpenEXR", target_path=bad, checkpoint=checkpoint)


def test_error_exr_without_channels_or_header(tmp_path, mitsuba_variant, checkpoint,
                                              small_target):
    import OpenEXR

    plain = tmp_path / "plain.exr"  # an ordinary EXR: depth only, no sln header
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                      {"Z": np.ones((8, 8), np.float32)}) as f:
        f.write(str(plain))
    _assert_fails(tmp_path, "missing header", target_path=plain, checkpoint=checkpoint)
    # the full header but no label channel
    with OpenEXR.File(str(small_target), separate_channels=True) as f:
        header = dict(f.header())
        z = f.channels()["Z"].pixels
    nolabel = tmp_path / "nolabel.exr"
    with OpenEXR.File(header, {"Z": np.ascontiguousarray(z)}) as f:
        f.write(str(nolabel))
    _assert_fails(tmp_path, "missing channel 'label'", target_path=nolabel, checkpoint=checkpoint)


def test_error_graph_classes_do_not_match_labels(tmp_path, mitsuba_variant, checkpoint,
                                                 small_target):
    import json

    graph = tmp_path / "graph.json"
    graph.write_text(json.dumps({"objects": ["stool:1", "stool:2"], "relations": []}))
    _assert_fails(tmp_path, "does not contain", target_path=small_target, graph_path=graph,
                  checkpoint=checkpoint)
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    _assert_fails(tmp_path, "not valid JSON", target_path=small_target, graph_path=broken,
                  checkpoint=checkpoint)
    _assert_fails(tmp_path, "does not exist", target_path=small_target,
                  graph_path=tmp_path / "none.json", checkpoint=checkpoint)


def test_error_checkpoints(tmp_path, mitsuba_variant, checkpoint, small_target):
    _assert_fails(tmp_path, "does not exist", target_path=small_target,
                  checkpoint=tmp_path / "none.pt")
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"\x00" * 64)
    _assert_fails(tmp_path, "checkpoint", target_path=small_target, checkpoint=garbage)
    ckpt = torch.load(checkpoint, map_location="cpu", weights_only=True)
    ckpt["vocabulary"] = dict(ckpt["vocabulary"],
                              object_classes=ckpt["vocabulary"]["object_classes"][:-1])
    other = tmp_path / "other_vocab.pt"
    torch.save(ckpt, other)
    _assert_fails(tmp_path, "vocabulary", target_path=small_target, checkpoint=other)
    gcn = CHECKPOINT.parent / "gcn.pt"
    if gcn.is_file():
        _assert_fails(tmp_path, "3D-SLN", target_path=small_target, checkpoint=gcn)


def test_cli_error_is_one_line_exit_2(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(REPO / "run_refine.py"), str(tmp_path / "x.exr"),
                           "--out", str(out), "--quiet"], capture_output=True, text=True,
                          cwd=REPO, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: ") and proc.stderr.count("\n") == 1
    assert not out.exists()


def test_cli_rejects_a_bad_thread_count(tmp_path, capsys, mitsuba_variant):
    import importlib.util

    spec = importlib.util.spec_from_file_location("run_refine_cli", REPO / "run_refine.py")
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    out = tmp_path / "out"
    assert cli.main(["--threads", "0", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --threads") and err.count("\n") == 1
    assert not out.exists()


def test_refine_target_writes_outputs_loss_falls(tmp_path, mitsuba_variant, checkpoint,
                                                 small_target):
    import json

    from pipeline.render.exr import read_target

    run = _core(target_path=small_target, checkpoint=checkpoint, out=tmp_path / "o", steps=12,
                attempts=2, resolution=32, spp=4, seed=0,
                settings=RefineSettings(keep_graph=False))  # the result: the lowest loss
    files = sorted(p.name for p in (tmp_path / "o").iterdir())
    assert files == sorted(run.files)
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    for key in ("depth_mse", "semantic_ce", "scene_graph_accuracy", "iou_3d"):
        assert m["before"][key] is not None and m["after"][key] is not None
    # the result is the best iterate of the best attempt: the lowest loss on every attempt's
    # curve, at the step it reports, and below the start (the best attempt fell 2.65 -> 1.35;
    # that the IoU rises too is the slow test below: 12 steps at 32^2 cannot promise it)
    best = run.result.losses[run.result.best_attempt]
    full = np.concatenate([run.result.losses[:, :1],  # the start, scored at full resolution,
                           run.result.losses[:, run.result.settings.coarse_steps:]], 1)  # and after
    assert m["loss"]["final"] == pytest.approx(float(np.nanmin(full)), abs=1e-5)
    assert m["loss"]["final"] == pytest.approx(float(best[m["loss"]["final_step"]]), abs=1e-5)
    assert m["loss"]["final_step"] > 0 and m["loss"]["final"] < m["loss"]["initial"]
    assert m["seconds_per_step"] > 0
    again = read_target(tmp_path / "o" / "refined.exr")  # the target format, ground truth inside
    assert again.layout is not None and again.depth.shape == (32, 32)
    assert run.result.refined.num_objects == again.graph.num_objects


def test_keep_graph_choice_takes_the_best_iterate_that_keeps_the_start():
    """keep_graph: the lowest-loss iterate that keeps the start's relations and collisions; the
    lowest-loss iterate of all when none does."""
    from pipeline.eval.metrics import graph_overlap_exempt
    from pipeline.graph.scene_graph import SceneGraph
    from pipeline.refine.selection import BestIterate, graph_and_collisions

    graph = SceneGraph.from_json({"objects": ["wardrobe", "desk"],
                                  "relations": [["wardrobe", "left of", "desk"]]})
    room = (4.0, 4.0, 2.6)
    good = Layout.from_arrays(room, ["wardrobe", "desk"], [[0.2, 1, 0, 1.2, 1.6, 2.0],
                                                           [2.0, 1, 0, 3.0, 1.6, 0.8]], [0, 0])
    bad = Layout.from_arrays(room, ["wardrobe", "desk"], [[2.2, 1, 0, 3.2, 1.6, 2.0],
                                                          [2.0, 1, 0, 3.0, 1.6, 0.8]], [0, 0])
    exempt = graph_overlap_exempt(graph)
    assert graph_and_collisions(good, graph, exempt) == (1.0, 0.0)
    assert graph_and_collisions(bad, graph, exempt) == (0.0, 1.0)  # right of, and inside it
    choice = BestIterate(graph, exempt, graph_and_collisions(good, graph, exempt))
    choice.offer(2.0, 0, lambda: (good, "v0"))
    choice.offer(1.0, 1, lambda: (bad, "v1"))  # lower loss, loses the relation: not taken
    assert choice.chosen[1] == 0 and choice.fallback[1] == 1
    none_keep = BestIterate(graph, exempt, (1.0, 0.0))
    none_keep.offer(1.0, 3, lambda: (bad, "v"))
    assert none_keep.chosen[1] == 3  # nothing qualifies: the lowest loss of all
    free = BestIterate(graph, exempt, None)
    free.offer(2.0, 0, lambda: (good, "v0"))
    free.offer(1.0, 1, lambda: (bad, "v1"))
    assert free.chosen[1] == 1


def test_same_seed_same_refinement_with_one_render_thread(tmp_path, mitsuba_variant,
                                                           checkpoint, small_target):
    import drjit as dr

    before = dr.thread_count()
    dr.set_thread_count(1)  # what run_refine.py does by default (--threads 1)
    try:
        runs = [_core(target_path=small_target, checkpoint=checkpoint, out=tmp_path / f"o{k}",
                      steps=6, attempts=2, resolution=32, spp=2, seed=4,
                      settings=RefineSettings(point_warmup_steps=10)) for k in range(2)]
    finally:
        dr.set_thread_count(before)
    np.testing.assert_array_equal(runs[0].result.losses, runs[1].result.losses)
    np.testing.assert_array_equal(runs[0].result.refined.boxes, runs[1].result.refined.boxes)


def test_repair_relations_option_delivers_a_repaired_layout(tmp_path, mitsuba_variant,
                                                            checkpoint, small_target):
    from pipeline.render.exr import read_target

    run = _core(target_path=small_target, checkpoint=checkpoint, out=tmp_path / "o", steps=3,
                attempts=1, resolution=32, spp=2, seed=0,
                settings=RefineSettings(repair_relations=True, point_warmup_steps=10))
    m = run.metrics
    assert run.result.unrepaired is not None
    before_repair = m["after_unrepaired_layout"]["scene_graph_accuracy"]
    assert m["after"]["scene_graph_accuracy"] >= before_repair
    saved = read_target(tmp_path / "o" / "refined.exr").layout  # the delivered, repaired one
    np.testing.assert_allclose(saved.boxes, run.result.refined.boxes, atol=1e-6)


def test_fit_start_places_the_seen_objects_where_the_target_shows_them(
        tmp_path, mitsuba_variant, checkpoint, small_target):
    """init="fit": the boxes fitted to the target's pixels, encoded, are each attempt's start;
    on the objects the target shows, the start is far closer to the truth than a prior sample
    (0 refinement steps: the start is what is measured)."""
    from pipeline.eval.metrics import BIN_RADIANS, box_iou_3d
    from pipeline.refine.run import fitted_target, load_inputs
    from pipeline.render.exr import read_target

    from pipeline.generator.sampling import LayoutGenerator

    truth = read_target(small_target).layout
    generator = LayoutGenerator.load(checkpoint)  # what the run completes and clamps with
    fit = fitted_target(load_inputs(small_target, resolution=32), generator.typical_sizes(),
                        generator.size_ranges())
    seen = [i for i in fit.source if i >= 0]
    assert seen

    def seen_iou(layout):  # mean 3D IoU over the seen objects
        return float(np.mean(box_iou_3d(layout.boxes[seen], layout.angle_bins[seen] * BIN_RADIANS,
                                        truth.boxes[seen], truth.angle_bins[seen] * BIN_RADIANS)))

    starts = {}
    for init in ("prior", "fit"):
        run = _core(target_path=small_target, checkpoint=checkpoint, out=tmp_path / init,
                    steps=0, attempts=2, resolution=32, spp=2, seed=0,
                    settings=RefineSettings(init=init, point_warmup_steps=0, box_offsets=True))
        starts[init] = np.mean([seen_iou(a.initial) for a in run.result.attempts])
        assert run.metrics["settings"]["init"] == init
    # measured 0.59 vs 0.50 (0.58 vs 0.44 before the checkpoint stood beds on the floor)
    assert starts["fit"] > starts["prior"] + 0.05, (starts, seen)
    for a in run.result.attempts:  # every attempt starts with the seen objects on their fits
        for f, i in enumerate(fit.source):  # (bottoms grounded: floor or support, tops kept)
            np.testing.assert_allclose(a.initial.boxes[i, [0, 1, 3, 4, 5]],
                                       fit.layout.boxes[f, [0, 1, 3, 4, 5]], atol=2e-3)
            assert a.initial.boxes[i, 2] <= fit.layout.boxes[f, 2] + 2e-3


def test_unseen_objects_are_placed_around_the_fitted_ones():
    """fit start: an object the target does not show is moved until the graph's relations with
    the shown ones hold; the shown ones stay exactly on their fits."""
    from types import SimpleNamespace

    from pipeline.data.layout import Layout
    from pipeline.data.relations import relation_satisfied
    from pipeline.graph.scene_graph import SceneGraph
    from pipeline.refine.decoding import fitted_start_layouts

    room = (4.0, 4.0, 2.6)
    graph = SceneGraph.from_json({"objects": ["double_bed", "nightstand", "table_lamp"],
                                  "relations": [["nightstand", "right touching", "double_bed"],
                                                ["table_lamp", "on", "nightstand"]]})
    # the prior's sample: its bed at the left wall, the night stand beside it, the lamp on it
    prior = Layout.from_arrays(room, ["double_bed", "nightstand", "table_lamp"],
                               np.array([[0.5, 1.0, 0.0, 2.1, 3.0, 0.6],
                                         [0.0, 2.5, 0.0, 0.5, 2.9, 0.5],
                                         [0.1, 2.6, 0.5, 0.4, 2.8, 0.9]]), np.zeros(3, int))
    fake = SimpleNamespace(to_layout=lambda g, b, a, r: prior)
    # the target shows only the bed, 1.5 m further right
    fit_layout = Layout.from_arrays(room, ["double_bed"],
                                    np.array([[2.0, 1.0, 0.0, 3.6, 3.0, 0.62]]), np.zeros(1, int))
    fitted = SimpleNamespace(layout=fit_layout, source=(0,))
    boxes, logits = torch.zeros(1, 3, 6), torch.zeros(1, 3, 24)
    kept, placed = (fitted_start_layouts(fake, graph, boxes, logits, fitted, ground=True,
                                         place_unseen=p)[0] for p in (False, True))
    np.testing.assert_allclose(kept.boxes[1:], prior.boxes[1:])  # where the prior put them
    assert not relation_satisfied(kept, graph)[0]
    np.testing.assert_allclose(placed.boxes[0], fit_layout.boxes[0])
    assert relation_satisfied(placed, graph).all()
    assert placed.boxes[1, 3] == pytest.approx(2.0, abs=0.011)  # flush with the fitted bed
    # the lamp moved with its night stand and still stands on it
    np.testing.assert_allclose(placed.boxes[2] - placed.boxes[1],
                               prior.boxes[2] - prior.boxes[1], atol=1e-9)
    # the camera (at +y) saw through the floor beside the bed, where the night stand now
    # stands: it and its lamp move, together, to the nearest place the camera could not see
    # into, overlapping nothing
    floor = np.mgrid[1.0:2.0:0.05, 1.0:4.0:0.05, 0.1:1.2:0.05].reshape(3, -1).T
    seen_floor = SimpleNamespace(layout=fit_layout, source=(0,), free_points=floor)
    hidden = fitted_start_layouts(fake, graph, boxes, logits, seen_floor, ground=True,
                                  place_unseen=True)[0]
    np.testing.assert_allclose(hidden.boxes[0], fit_layout.boxes[0])
    from pipeline.render.lift import FreeSpace

    space = FreeSpace(floor, room)
    assert space.count(hidden.boxes[1:, :3], hidden.boxes[1:, 3:]).sum() == 0
    assert space.count(placed.boxes[1:2, :3], placed.boxes[1:2, 3:]).sum() > 0
    np.testing.assert_allclose(hidden.boxes[2] - hidden.boxes[1],
                               placed.boxes[2] - placed.boxes[1], atol=1e-9)
    # the nearest such place: behind the bed's corner (0.67 m away; left of the seen floor,
    # x <= 1, would be 1 m), and not in the bed
    np.testing.assert_allclose(hidden.boxes[1], [1.95, 3.0, 0.0, 2.45, 3.4, 0.5], atol=1e-9)


def test_physical_terms_hand_cases():
    """The hinges in metres: a pair overlapping by 0.2 m costs 0.2 / O; an 'on' pair 0.1 m off
    its support's top costs that; a box 0.3 m through the wall costs 0.3 / O."""
    from pipeline.graph.scene_graph import SceneGraph
    from pipeline.refine.physics import graph_geometry, physical_terms

    graph = SceneGraph.from_json({"objects": ["wardrobe", "desk", "nightstand", "table_lamp"],
                                  "relations": [["table_lamp", "on", "nightstand"]]})
    geom = graph_geometry(graph, (4.0, 4.0, 2.6))
    assert {tuple(p) for p in geom.pairs.tolist()} == {(0, 1), (0, 2), (0, 3), (1, 2), (1, 3)}  # not (2, 3)
    centers = torch.tensor([[1.0, 1.0, 1.0], [1.9, 1.0, 0.4], [3.0, 3.0, 0.3], [3.0, 3.0, 0.95]])
    sizes = torch.tensor([[1.0, 0.6, 2.0], [1.0, 0.6, 0.8], [0.5, 0.4, 0.6], [0.3, 0.3, 0.5]])
    yaw = torch.zeros(4)
    t = physical_terms(geom, centers, sizes, yaw)
    # wardrobe x 0.5..1.5, desk x 1.4..2.4: 0.1 m overlap in x (the cheapest axis)
    assert float(t["penetration"]) == pytest.approx(0.1 / 4, abs=1e-6)
    # lamp bottom 0.70 vs stand top 0.60: 0.10 m, minus the 5 cm on-height margin
    from pipeline.generator.box_losses import HingeMargins

    m = HingeMargins()
    assert float(t["relation"]) == pytest.approx(0.10 - m.on_height, abs=1e-5)
    assert float(t["outside"]) == pytest.approx(0.0, abs=1e-7)
    t2 = physical_terms(geom, centers + torch.tensor([[-0.8, 0, 0], [0, 0, 0], [0, 0, 0],
                                                      [0, 0, 0]]), sizes, yaw)
    assert float(t2["outside"]) == pytest.approx(0.3 / 4, abs=1e-6)  # x from -0.3
    # batched: one value per candidate
    tb = physical_terms(geom, torch.stack([centers, centers]), torch.stack([sizes, sizes]),
                        torch.stack([yaw, yaw]))
    assert tb["penetration"].shape == (2,)
    # the gradient of the penetration pushes the pair apart along x
    c = centers.clone().requires_grad_()
    physical_terms(geom, c, sizes, yaw)["penetration"].backward()
    assert c.grad[0, 0] > 0 and c.grad[1, 0] < 0  # descent moves the wardrobe -x, the desk +x


@pytest.mark.slow
def test_refinement_raises_mean_iou_on_held_out_targets(tmp_path, mitsuba_variant, checkpoint):
    """The README's quick settings on 4 held-out test rooms (seeded): every loss falls, and the
    mean depth error and mean 3D IoU against the ground truth improve. (Single scenes can lose
    IoU or depth: the images cannot tell two night stands apart, the loss trades depth against
    semantics and the physical terms, and a better image fit need not be a better 3D fit; the
    mean is what the paper's Table 2 reports.)"""
    from pipeline.render.targets import write_held_out_targets

    paths = write_held_out_targets(tmp_path / "targets", 4, resolution=64, spp=16, start=20)
    before, after = [], []
    for i, path in enumerate(paths):
        run = _core(target_path=path, checkpoint=checkpoint, out=tmp_path / f"o{i}", steps=30,
                    attempts=3, resolution=64, spp=4, seed=i)
        b, a = run.metrics["before"], run.metrics["after"]
        assert run.metrics["loss"]["final"] < run.metrics["loss"]["initial"]
        before.append((b["iou_3d"], b["depth_mse"]))
        after.append((a["iou_3d"], a["depth_mse"]))
    (iou_before, depth_before), (iou_after, depth_after) = np.mean(before, 0), np.mean(after, 0)
    assert iou_after > iou_before
    assert depth_after < depth_before


def test_batched_loss_terms_equal_each_candidate_alone():
    """The loss of A candidates at once is each candidate's own loss, term by term, and the
    physical hinges enter the total with their weights (hand-summed)."""
    from pipeline.refine.losses import refinement_loss

    g = torch.Generator().manual_seed(3)
    a, c, h, w, o = 3, len(vocab.OBJECT_CLASSES), 8, 8, 4
    depth = torch.rand(a, h, w, generator=g) * 3
    sem = torch.softmax(torch.randn(a, c, h, w, generator=g), dim=1)
    labels = sem.argmax(1)
    sizes, sizes0 = torch.rand(a, o, 3, generator=g), torch.rand(a, o, 3, generator=g)
    tdepth, tlabels = torch.rand(h, w, generator=g) * 3, torch.randint(0, 4, (h, w), generator=g)
    phys = {"relation": torch.tensor([0.1, 0.0, 0.3]), "penetration": torch.tensor([0.0, 0.2, 0.1]),
            "outside": torch.tensor([0.05, 0.0, 0.0])}
    settings = RefineSettings(pool_scales=(1, 2), delta=0.5, relation_weight=2.0,
                              penetration_weight=3.0, outside_weight=4.0)
    batch = refinement_loss(depth, sem, sizes, sizes0, tdepth, tlabels, settings,
                            cand_labels=labels, physics=phys)
    assert batch.total.shape == (a,)
    for k in range(a):
        one = refinement_loss(depth[k], sem[k], sizes[k], sizes0[k], tdepth, tlabels, settings,
                              cand_labels=labels[k], physics={n: v[k] for n, v in phys.items()})
        for name in ("total", "size", "depth", "semantic"):
            assert float(getattr(batch, name)[k]) == pytest.approx(float(getattr(one, name)),
                                                                   rel=1e-5)
    plain = refinement_loss(depth, sem, sizes, sizes0, tdepth, tlabels, settings,
                            cand_labels=labels)
    expect = plain.total + 2.0 * phys["relation"] + 3.0 * phys["penetration"] + 4.0 * phys["outside"]
    torch.testing.assert_close(batch.total, expect)
    np.testing.assert_allclose(batch.per_candidate()["relation"], phys["relation"].numpy())


def test_image_metrics_of_a_perfect_and_a_wrong_render():
    """A render identical to the target: depth MSE 0, pixel accuracy 1, semantic CE small (at the
    metric temperature's sharpness); one with the labels swapped scores worse on each."""
    from types import SimpleNamespace

    from pipeline.refine.losses import image_metrics, one_hot_labels

    h = w = 8
    tlabels = torch.zeros(h, w, dtype=torch.int64)
    tlabels[2:6, 2:6] = 5
    tdepth = torch.full((h, w), 3.0)
    tdepth[2:6, 2:6] = 2.0
    onehot = one_hot_labels(tlabels, len(vocab.OBJECT_CLASSES))
    soft = 0.98 * onehot + 0.02 / len(vocab.OBJECT_CLASSES)
    good = SimpleNamespace(depth=tdepth.clone(), labels=tlabels.clone(), semantics=soft,
                           semantics_metric=soft)
    m = image_metrics(good, tdepth.numpy(), tlabels.numpy())
    assert m["depth_mse"] == pytest.approx(0.0, abs=1e-12) and m["pixel_accuracy"] == 1.0
    assert m["depth_mse_plain"] == pytest.approx(0.0, abs=1e-12)
    n = len(vocab.OBJECT_CLASSES)  # semantic_ce mixes in eps / C (eps = 1e-3)
    assert m["semantic_ce"] == pytest.approx(
        -np.log((1 - 1e-3) * (0.98 + 0.02 / n) + 1e-3 / n), rel=1e-5)
    wrong_labels = torch.where(tlabels == 5, 0, 5)
    wrong_soft = one_hot_labels(wrong_labels, len(vocab.OBJECT_CLASSES))
    bad = SimpleNamespace(depth=tdepth.flip(0) + 0.5, labels=wrong_labels, semantics=wrong_soft,
                          semantics_metric=wrong_soft)
    mb = image_metrics(bad, tdepth.numpy(), tlabels.numpy())
    assert mb["depth_mse"] > 0.1 and mb["pixel_accuracy"] == 0.0
    assert mb["semantic_ce"] > 5 * m["semantic_ce"]
    # the metric temperature's semantics are what semantic_ce reads; semantic_ce_optim the other
    mixed = SimpleNamespace(depth=tdepth, labels=tlabels, semantics=wrong_soft,
                            semantics_metric=soft)
    mm = image_metrics(mixed, tdepth.numpy(), tlabels.numpy())
    assert mm["semantic_ce"] == pytest.approx(m["semantic_ce"])
    assert mm["semantic_ce_optim"] == pytest.approx(mb["semantic_ce"])


def test_an_unseen_object_beside_only_a_seen_rug_is_hidden_without_blockers():
    """The only seen object is a rug (never a blocker): the unseen night stand still moves out
    of the seen space, with nothing to avoid."""
    from types import SimpleNamespace

    from pipeline.data.layout import Layout
    from pipeline.graph.scene_graph import SceneGraph
    from pipeline.refine.decoding import fitted_start_layouts
    from pipeline.render.lift import FreeSpace

    room = (4.0, 4.0, 2.6)
    graph = SceneGraph.from_json({"objects": ["rug", "nightstand"], "relations": []})
    prior = Layout.from_arrays(room, ["rug", "nightstand"],
                               np.array([[1.0, 1.0, 0.0, 3.0, 3.0, 0.015],
                                         [1.5, 1.5, 0.0, 2.0, 1.9, 0.5]]), np.zeros(2, int))
    fake = SimpleNamespace(to_layout=lambda g, b, a, r: prior)
    floor = np.mgrid[0.0:4.0:0.05, 0.0:2.5:0.05, 0.1:0.6:0.05].reshape(3, -1).T
    fitted = SimpleNamespace(layout=Layout.from_arrays(room, ["rug"], prior.boxes[:1],
                                                       np.zeros(1, int)),
                             source=(0,), free_points=floor)
    out = fitted_start_layouts(fake, graph, torch.zeros(1, 2, 6), torch.zeros(1, 2, 24), fitted,
                               place_unseen=True)[0]
    np.testing.assert_allclose(out.boxes[0], prior.boxes[0])
    assert FreeSpace(floor, room).count(out.boxes[1:, :3], out.boxes[1:, 3:]).sum() == 0
    assert out.boxes[1, 1] >= 2.45 - 1e-9  # beyond the seen floor (voxel-resolved)


def test_keep_graph_is_on_for_the_fit_start_unless_set():
    assert RefineSettings(init="fit").keeps_graph
    assert not RefineSettings(init="prior").keeps_graph
    assert not RefineSettings(init="fit", keep_graph=False).keeps_graph
    assert RefineSettings(init="prior", keep_graph=True).keeps_graph
    with pytest.raises(InputError, match="keep_graph"):
        RefineSettings(keep_graph="yes")


def test_the_repair_is_on_for_starts_other_than_the_fit_unless_set():
    assert not RefineSettings(init="fit").repairs
    assert RefineSettings(init="prior").repairs and RefineSettings(init="posterior").repairs
    assert not RefineSettings(init="prior", repair_relations=False).repairs
    assert RefineSettings(init="fit", repair_relations=True).repairs
    with pytest.raises(InputError, match="repair_relations"):
        RefineSettings(repair_relations="yes")


def test_box_term_hand_computed():
    import math

    import pipeline.refine.decoding as decoding
    from pipeline.refine.decoding import box_term

    centers = torch.tensor([[[1.0, 1.0, 0.5], [2.0, 2.0, 0.5]],
                            [[1.0, 1.0, 0.5], [2.0, 2.0, 0.5]]])  # (A=2, O=2, 3)
    sizes = torch.ones(2, 2, 3)
    yaw = torch.tensor([[0.0, math.pi], [0.0, math.pi / 2]])  # the same box; a quarter turn
    targets = (torch.tensor([[[1.0, 1.3, 0.5], [2.0, 2.0, 0.9]]] * 2),  # 0.3 off; 0.4 off
               torch.tensor([[[1.0, 1.0, 1.0], [1.0, 1.5, 1.0]]] * 2),  # 0.5 too short
               torch.zeros(2, 2),
               torch.tensor([[True, True], [False, True]]))
    out = box_term(centers, sizes, yaw, targets)
    turn = decoding.BOX_TERM_YAW_WEIGHT  # a quarter turn costs it in full
    np.testing.assert_allclose(out.numpy(), [(0.09 + 0.16 + 0.25) / 2, 0.16 + 0.25 + turn],
                               rtol=1e-6, atol=1e-7)
    none = box_term(centers, sizes, yaw, (*targets[:3], torch.zeros(2, 2, dtype=bool)))
    assert torch.equal(none, torch.zeros(2))


def test_the_box_term_pulls_a_prior_start_to_the_fitted_boxes_and_keeps_its_before():
    """fit_box_weight: the warm-up moves each attempt's boxes (codes and offsets) towards the
    boxes fitted to the target; the "before" layouts stay the prior samples."""
    from types import SimpleNamespace

    truth = Layout.from_arrays(ROOM, [o.cls for o in GRAPH.objects],
                               [[0.6, 0.6, 0.0, 1.6, 1.8, 0.75], [2.4, 2.0, 0.0, 3.4, 3.2, 0.75]],
                               [0, 0])
    fitted = SimpleNamespace(layout=truth, source=(0, 1), free_points=None)
    points = _points_of(truth)
    base = RefineSettings(steps=0, attempts=2, resolution=16, pool_scales=(1, 2),
                          progress=False, point_warmup_steps=30, box_offsets=True,
                          init="prior", coarse_fraction=0.0, keep_attempts=0)
    plain, _, _ = _fake_refine(base, points=points)
    pulled, _, _ = _fake_refine(dataclasses.replace(base, fit_box_weight=20.0), points=points,
                                fitted=fitted)
    for a, b in zip(plain.attempts, pulled.attempts):
        np.testing.assert_array_equal(a.initial.boxes, b.initial.boxes)  # the same before

    def error(layout):  # mean distance of the box corners to the truth's
        return float(np.abs(layout.boxes - truth.boxes).mean())

    assert max(error(a.refined) for a in pulled.attempts) < \
        0.5 * min(error(a.refined) for a in plain.attempts)


def test_the_box_term_moves_batched_attempts_as_sequential_ones(float64_default):
    from types import SimpleNamespace

    truth = Layout.from_arrays(ROOM, [o.cls for o in GRAPH.objects],
                               [[0.6, 0.6, 0.0, 1.6, 1.8, 0.75], [2.4, 2.0, 0.0, 3.4, 3.2, 0.75]],
                               [0, 0])
    fitted = SimpleNamespace(layout=truth, source=(0, 1), free_points=None)
    points, base = _lockstep_case("latent+decoder", fit_box_weight=5.0)
    seq, _, _ = _fake_refine(RefineSettings(**base, batched=False), points=points, fitted=fitted)
    bat, _, _ = _fake_refine(RefineSettings(**base, batched=True), points=points, fitted=fitted)
    np.testing.assert_allclose(bat.losses, seq.losses, rtol=1e-9, atol=1e-12)
    for a, b in zip(bat.attempts, seq.attempts):
        np.testing.assert_allclose(a.terms["box"], b.terms["box"], rtol=1e-9, atol=1e-12)
        assert a.terms["box"][-1] < a.terms["box"][0]  # the boxes went towards their fits
