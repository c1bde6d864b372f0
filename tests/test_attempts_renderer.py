"""All refinement attempts in one Mitsuba scene (pipeline.render.attempts): each attempt's view
renders and differentiates exactly like a renderer of that attempt alone."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from pipeline.errors import InputError
from pipeline.render.camera import Camera

ROOM = (4.0, 3.6, 2.7)
CLASSES = ["double_bed", "chair"]
POSES = [  # (centres, sizes, yaw) of three attempts of the same two objects
    ([[2.0, 2.6, 0.55], [1.7, 1.15, 0.5]], [[1.6, 2.0, 1.0], [0.45, 0.5, 0.9]], [0.0, 0.5]),
    ([[1.4, 2.2, 0.55], [2.7, 1.3, 0.5]], [[1.5, 2.1, 0.9], [0.5, 0.5, 0.9]], [0.3, -0.2]),
    ([[2.6, 2.4, 0.5], [1.2, 1.0, 0.45]], [[1.7, 1.9, 0.8], [0.45, 0.45, 0.8]], [1.2, 0.1]),
]


def _params(pose):
    from pipeline.render.renderer import LayoutParams

    c, s, y = (torch.tensor(v, dtype=torch.float32).requires_grad_() for v in pose)
    return LayoutParams(c, s, y)


def _render_and_grad(renderer, pose, seed):
    p = _params(pose)
    v = renderer(p, seed=seed)
    g = torch.Generator().manual_seed(1)
    wd = torch.randn(v.depth.shape, generator=g)
    ws = torch.randn(v.semantics.shape, generator=g)
    ((wd * v.depth).mean() + (ws * v.semantics).sum(0).mean()).backward()
    grad = torch.cat([p.centers.grad, p.sizes.grad, p.yaw.grad[:, None]], 1)
    return v, grad


def _pair(integrator, spp, res=32):
    from pipeline.render.attempts import AttemptsRenderer
    from pipeline.render.renderer import LayoutRenderer, RenderSettings

    cam = Camera.for_room(ROOM, res)
    settings = RenderSettings(spp=spp, sampler="stratified", semantic_temperature=0.5,
                              integrator=integrator)
    sizes = np.array([p[1] for p in POSES])  # (A, O, 3): each attempt's meshes by its sizes
    shared = AttemptsRenderer(ROOM, CLASSES, cam, settings, sizes=sizes)
    alone = LayoutRenderer(ROOM, CLASSES, cam, settings, sizes=sizes[1])
    return shared, alone


def test_an_attempt_renders_like_a_renderer_of_it_alone(mitsuba_variant):
    shared, alone = _pair("aov", spp=16)
    assert [m.name for m in shared.attempt(1).meshes] == [m.name for m in alone.meshes]
    for seed in (3, 4):
        v_shared, g_shared = _render_and_grad(shared.attempt(1), POSES[1], seed)
        v_alone, g_alone = _render_and_grad(alone, POSES[1], seed)
        # the other attempts' parked triangles are never hit: the same samples see the same thing
        np.testing.assert_allclose(v_shared.depth.detach(), v_alone.depth.detach(), atol=1e-5)
        np.testing.assert_array_equal(v_shared.labels, v_alone.labels)
        np.testing.assert_array_equal(v_shared.instances, v_alone.instances)
        np.testing.assert_allclose(g_shared, g_alone, rtol=1e-4, atol=1e-6)


def test_an_attempts_silhouette_gradients_match_it_alone(mitsuba_variant):
    """The edge samples are drawn over every attempt's edges (the parked ones have zero length),
    so they differ from the lone renderer's; the estimates must agree."""
    shared, alone = _pair("projective", spp=256)
    g_shared = torch.stack([_render_and_grad(shared.attempt(1), POSES[1], s)[1]
                            for s in (5, 6)]).mean(0)
    g_alone = torch.stack([_render_and_grad(alone, POSES[1], s)[1] for s in (5, 6)]).mean(0)
    floor = 0.05 * g_alone.abs().max()
    err = ((g_shared - g_alone).abs() / torch.maximum(g_alone.abs(), floor)).max()
    assert err < 0.15, (g_shared, g_alone)
    # and the other attempts' boxes get nothing
    other = _params(POSES[0])
    v = shared.attempt(1)(_params(POSES[1]), seed=5)
    v.depth.sum().backward()
    assert other.centers.grad is None


def test_attempts_do_not_see_each_other(mitsuba_variant):
    shared, _ = _pair("aov", spp=4)
    with torch.no_grad():
        views = [shared.attempt(a)(_params(POSES[a]), seed=0) for a in range(3)]
    assert not np.array_equal(views[0].labels, views[2].labels)
    for v in views:  # instance ids are the attempt's own object indices + 1
        assert set(np.unique(v.instances).tolist()) <= {0, 1, 2}
    with pytest.raises(IndexError):
        shared.attempt(3)


def test_one_scene_renders_at_two_resolutions(mitsuba_variant):
    """A coarse phase switches sensors of the same scene: the 16 px render is the 32 px view
    at half the size (same camera, fewer pixels)."""
    from pipeline.render.attempts import AttemptsRenderer
    from pipeline.render.renderer import LayoutRenderer, RenderSettings

    settings = RenderSettings(spp=16, sampler="stratified", integrator="aov")
    sizes = np.array([p[1] for p in POSES])
    cam32, cam16 = Camera.for_room(ROOM, 32), Camera.for_room(ROOM, 16)
    shared = AttemptsRenderer(ROOM, CLASSES, cam32, settings, sizes=sizes, extra_cameras=[cam16])
    alone16 = LayoutRenderer(ROOM, CLASSES, cam16, settings, sizes=sizes[2])
    shared.use_resolution(16)
    with torch.no_grad():
        v = shared.attempt(2)(_params(POSES[2]), seed=1)
        ref = alone16(_params(POSES[2]), seed=1)
    assert v.depth.shape == (16, 16) and v.camera.width == 16
    np.testing.assert_allclose(v.depth, ref.depth, atol=1e-5)
    shared.use_resolution(32)
    with torch.no_grad():
        assert shared.attempt(2)(_params(POSES[2]), seed=1).depth.shape == (32, 32)
    with pytest.raises(InputError):
        shared.use_resolution(64)
