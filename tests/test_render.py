"""Renderer: finite-difference gradient checks, depth and labels, soft vs hard semantics, CLI.

Finite differences (FD) are central, step 5 mm / 5 mrad, on renders with a stratified sampler
and the same seed at both ends (common random numbers). The checked quantity is a smooth random
linear functional of the depth and soft-semantic images; the semantic softmax is softened
(temperature 0.5) so that a 5 mm step resolves it; the renderer's image Jacobian, which is what
is under test, does not depend on that. Error = |grad - fd| / max(|fd|, 5% of max |fd|).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from pipeline.graph import vocab
from pipeline.render.camera import Camera
from pipeline.errors import InputError
from pipeline.data.layout import load_layout

ROOT = Path(__file__).resolve().parents[1]
BEDROOM = ROOT / "scenes" / "layouts" / "bedroom_13.json"
ROOM = (4.0, 3.6, 2.7)

# name -> (classes, centres, sizes, yaw). Objects float a few cm above the floor and keep
# > 1 cm apart, so that no 5 mm FD step crosses a contact (contacts are one-sided).
SCENES = {
    "single": (["wardrobe"], [[2.0, 2.4, 1.05]], [[1.2, 0.6, 2.0]], [0.3]),
    "occlusion": (["double_bed", "chair"], [[2.0, 2.6, 0.55], [1.7, 1.15, 0.5]],
                  [[1.6, 2.0, 1.0], [0.45, 0.5, 0.9]], [0.0, 0.5]),
    "stack": (["nightstand", "table_lamp", "table"], [[1.0, 2.8, 0.33], [1.0, 2.8, 0.88],
              [2.8, 2.2, 0.42]], [[0.5, 0.4, 0.55], [0.3, 0.3, 0.5], [1.2, 0.8, 0.75]],
              [0.2, -0.4, 1.0]),
}
COMPONENTS = ("cx", "cy", "cz", "sx", "sy", "sz", "yaw")


def _weights(res, seed=0):
    """Smooth random weight images: depth (H, W) and semantics (C, H, W)."""
    g = torch.Generator().manual_seed(seed)
    up = lambda x: torch.nn.functional.interpolate(  # noqa: E731
        x, size=(res, res), mode="bilinear", align_corners=True)[0]
    return up(torch.randn(1, 1, 4, 4, generator=g))[0], up(torch.randn(1, len(vocab.OBJECT_CLASSES), 4, 4, generator=g))


def fd_check(scene, *, res=32, spp=1024, seeds=(5, 6), step=0.005, temperature=0.5, objects=None,
             components=range(7), integrator="projective"):
    """Gradient and central FD of the test functional: two (O, 7) arrays."""
    from pipeline.render.renderer import LayoutParams, LayoutRenderer, RenderSettings

    classes, c, s, y = SCENES[scene] if isinstance(scene, str) else scene
    cam = Camera.for_room(ROOM, res)
    r = LayoutRenderer(ROOM, classes, cam, RenderSettings(
        spp=spp, sampler="stratified", semantic_temperature=temperature, integrator=integrator))
    wd, ws = _weights(res)
    loss = lambda v: (wd * v.depth).mean() + (ws * v.semantics).sum(0).mean()  # noqa: E731
    c0, s0, y0 = torch.tensor(c), torch.tensor(s), torch.tensor(y)
    grads = []
    for seed in seeds:
        p = LayoutParams(c0.clone().requires_grad_(), s0.clone().requires_grad_(),
                         y0.clone().requires_grad_())
        loss(r(p, seed=seed, labels=False)).backward()
        grads.append(torch.cat([p.centers.grad, p.sizes.grad, p.yaw.grad[:, None]], 1))
    grad = torch.stack(grads).mean(0).numpy()
    fd = np.zeros_like(grad)
    for o in (range(len(classes)) if objects is None else objects):
        for j in components:
            vals = []
            for sign in (1, -1):
                cc, ss, yy = c0.clone(), s0.clone(), y0.clone()
                (cc[o] if j < 3 else ss[o] if j < 6 else yy[o:o + 1])[j % 3 if j < 6 else 0] += sign * step
                with torch.no_grad():
                    vals.append(np.mean([float(loss(r(LayoutParams(cc, ss, yy), seed=sd, labels=False)))
                                         for sd in seeds]))
            fd[o, j] = (vals[0] - vals[1]) / (2 * step)
    objects = list(range(len(classes))) if objects is None else list(objects)
    return grad[objects][:, list(components)], fd[objects][:, list(components)]


def relative_error(grad, fd, floor_fraction=0.05):
    floor = floor_fraction * np.abs(fd).max()
    return np.abs(grad - fd) / np.maximum(np.abs(fd), floor)


def _report(name, grad, fd, err, components=COMPONENTS):
    lines = [f"{name}: max relative error {err.max():.3f}"]
    for o in range(grad.shape[0]):
        for j, comp in enumerate(components):
            lines.append(f"  obj {o} {comp:>3}: grad {grad[o, j]:+.5f} fd {fd[o, j]:+.5f} err {err[o, j]:.3f}")
    return "\n".join(lines)


# ------------------------------------------------------------------------------ gradients
def test_gradients_match_finite_differences_single_object(mitsuba_variant):
    grad, fd = fd_check("single")
    err = relative_error(grad, fd)
    assert err.max() < 0.15, _report("single", grad, fd, err)


def test_gradients_match_finite_differences_at_an_occlusion(mitsuba_variant):
    """A chair partly hides the bed: moving either one changes the occlusion boundary."""
    grad, fd = fd_check("occlusion", components=(0, 1))
    err = relative_error(grad, fd)
    assert err.max() < 0.15, _report("occlusion", grad, fd, err, ("cx", "cy"))


@pytest.mark.slow
@pytest.mark.parametrize("scene", sorted(SCENES))
def test_gradients_match_finite_differences(mitsuba_variant, scene):
    grad, fd = fd_check(scene, spp=4096, seeds=(5, 6))
    err = relative_error(grad, fd)
    print(_report(scene, grad, fd, err))
    assert err.max() < 0.25, _report(scene, grad, fd, err)


@pytest.mark.slow
def test_contact_with_the_floor_keeps_its_edge_term(mitsuba_variant):
    """A box standing on the floor: d/dz must match the one-sided (upward) difference; without
    the 1 mm inset the floor contact edge would lose its term."""
    scene = (["cabinet"], [[2.0, 2.2, 0.45]], [[1.0, 0.45, 0.9]], [0.2])
    from pipeline.render.renderer import LayoutParams, LayoutRenderer, RenderSettings

    cam = Camera.for_room(ROOM, 32)
    r = LayoutRenderer(ROOM, scene[0], cam, RenderSettings(spp=4096, sampler="stratified",
                                                          semantic_temperature=0.5))
    wd, ws = _weights(32)
    loss = lambda v: (wd * v.depth).mean() + (ws * v.semantics).sum(0).mean()  # noqa: E731
    c0 = torch.tensor(scene[1])
    p = LayoutParams(c0.clone().requires_grad_(), torch.tensor(scene[2]), torch.tensor(scene[3]))
    loss(r(p, seed=5, labels=False)).backward()
    h = 0.003
    with torch.no_grad():
        up = c0.clone()
        up[0, 2] += h
        f1 = float(loss(r(LayoutParams(up, p.sizes, p.yaw), seed=5, labels=False)))
        f0 = float(loss(r(LayoutParams(c0, p.sizes, p.yaw), seed=5, labels=False)))
    fd = (f1 - f0) / h
    assert abs(p.centers.grad[0, 2].item() - fd) < 0.2 * abs(fd), (p.centers.grad[0, 2].item(), fd)


def test_several_renders_in_one_graph(mitsuba_variant):
    """Renders with different parameters may share one autograd graph (the scene state of each
    forward pass is restored for its backward pass)."""
    from pipeline.render.renderer import LayoutParams, LayoutRenderer, RenderSettings

    classes, c, s, y = SCENES["occlusion"]
    r = LayoutRenderer(ROOM, classes, Camera.for_room(ROOM, 24), RenderSettings(spp=16))
    wd, ws = _weights(24)
    loss = lambda v: (wd * v.depth).mean() + (ws * v.semantics).sum(0).mean()  # noqa: E731

    def params(shift):
        return LayoutParams(torch.tensor(c).add(shift).requires_grad_(),
                            torch.tensor(s).requires_grad_(), torch.tensor(y).requires_grad_())

    a, b = params(0.0), params(0.15)
    separate = []
    for p, seed in ((a, 1), (b, 2)):
        loss(r(p, seed=seed, labels=False)).backward()
        separate.append(p.centers.grad.clone())
        p.centers.grad = None
    total = loss(r(a, seed=1, labels=False)) + loss(r(b, seed=2, labels=False))
    total.backward()
    torch.testing.assert_close(a.centers.grad, separate[0], rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(b.centers.grad, separate[1], rtol=1e-4, atol=1e-6)
    assert not torch.allclose(separate[0], separate[1])


def test_one_pass_silhouette_backward_equals_mitsubas(mitsuba_variant, monkeypatch):
    """``primary_silhouette_backward`` is Mitsuba's own primary-silhouette estimator (same samples)
    in one pass: the gradients agree to float precision with ``render_backward``'s."""
    from pipeline.render import renderer as render
    from pipeline.render.renderer import LayoutParams, LayoutRenderer, RenderSettings

    classes, c, s, y = SCENES["stack"]
    r = LayoutRenderer(ROOM, classes, Camera.for_room(ROOM, 40), RenderSettings(spp=4))
    wd, ws = _weights(40)
    loss = lambda v: (wd * v.depth).mean() + (ws * v.semantics).sum(0).mean()  # noqa: E731

    def grads():
        p = LayoutParams(torch.tensor(c).requires_grad_(), torch.tensor(s).requires_grad_(),
                         torch.tensor(y).requires_grad_())
        loss(r(p, seed=3, labels=False)).backward()
        return torch.cat([p.centers.grad.ravel(), p.sizes.grad.ravel(), p.yaw.grad])

    ours = grads()

    def mitsubas(integrator, scene, sensor, grad_image, seed, spp):
        integrator.render_backward(scene, r._params, grad_image, sensor, seed=seed, spp=spp)

    monkeypatch.setattr(render, "primary_silhouette_backward", mitsubas)
    reference = grads()
    assert float(reference.abs().max()) > 0
    torch.testing.assert_close(ours, reference, rtol=1e-4, atol=1e-6 * float(reference.abs().max()))


# ------------------------------------------------------------------------- forward images
def test_depth_matches_analytic_walls_and_floor(mitsuba_variant):
    """Depth = pixel-mean camera z times the ray length per unit z at the pixel centre. On the
    fronto-parallel back wall that is the exact distance through the pixel centre; on the floor
    it is compared with the pixel-mean z integrated on a 16 x 16 sub-pixel grid."""
    from pipeline.render.renderer import LayoutParams, LayoutRenderer, RenderSettings

    res, sub = 32, 16
    cam = Camera(origin=(2.0, 0.5, 1.35), target=(2.0, 1.5, 1.35), fov_deg=70, width=res, height=res)
    right, down, forward = cam.basis()
    o, f = np.asarray(cam.origin), cam.focal_px
    offsets = (np.arange(sub) + 0.5) / sub - 0.5
    u = (np.arange(res)[:, None] + 0.5 + offsets[None]).reshape(-1)  # (res * sub,) sub-pixels
    uu, vv = np.meshgrid(u, u)
    d = forward + ((uu - res / 2) / f)[..., None] * right + ((vv - res / 2) / f)[..., None] * down
    t_back = (ROOM[1] - o[1]) / d[..., 1]  # rays with unit camera z: t is the camera z
    t_floor = np.where(d[..., 2] < 0, -o[2] / np.minimum(d[..., 2], -1e-12), np.inf)
    hit = o + np.minimum(t_back, t_floor)[..., None] * d
    inside_x = (hit[..., 0] > 0.3) & (hit[..., 0] < 3.7)
    plane = np.where((t_back < t_floor) & inside_x & (hit[..., 2] < 2.4), 1,
                     np.where((t_floor < t_back) & inside_x & (hit[..., 1] < 3.3), 2, 0))
    blocks = lambda a: a.reshape(res, sub, res, sub).swapaxes(1, 2).reshape(res, res, -1)  # noqa: E731
    plane_px = blocks(plane)
    mask = (plane_px == plane_px[..., :1]).all(-1) & (plane_px[..., 0] > 0)
    mean_z = blocks(np.minimum(t_back, t_floor)).mean(-1)
    analytic = mean_z * cam.ray_length_per_z()
    back = mask & (plane_px[..., 0] == 1)
    floor = mask & (plane_px[..., 0] == 2)
    assert back.sum() > 200 and floor.sum() > 100

    r = LayoutRenderer(ROOM, ["rug"], cam, RenderSettings(spp=64, sampler="stratified"))
    v = r(LayoutParams(torch.tensor([[3.6, 0.2, 0.005]]), torch.tensor([[0.2, 0.2, 0.01]]),
                       torch.zeros(1)))  # the rug lies behind the camera
    err = np.abs(v.depth.numpy() - analytic)
    assert err[back].max() < 1e-3, err[back].max()
    assert err[floor].max() < 5e-3, err[floor].max()
    assert (v.labels.numpy()[mask] == 0).all()


def test_soft_semantics_agree_with_hard_labels_away_from_edges(mitsuba_variant):
    from pipeline.render.renderer import render_layout, RenderSettings

    layout = load_layout(BEDROOM)
    v = render_layout(layout, Camera.for_room(layout.room_size, 48), RenderSettings(spp=16))
    labels = v.labels.numpy()
    interior = np.ones_like(labels, dtype=bool)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            interior &= np.roll(np.roll(labels, di, 0), dj, 1) == labels
    interior[[0, -1]] = False
    interior[:, [0, -1]] = False
    sem = v.semantics.numpy()
    assert sem.shape == (len(vocab.OBJECT_CLASSES), 48, 48)
    np.testing.assert_allclose(sem.sum(0), 1.0, atol=1e-5)
    agree = (sem.argmax(0) == labels)[interior].mean()
    p_label = np.take_along_axis(sem, labels[None], 0)[0][interior]
    assert interior.mean() > 0.6
    assert agree > 0.995, agree
    assert p_label.mean() > 0.99, p_label.mean()
    absent = sorted(set(range(len(vocab.OBJECT_CLASSES))) - {0} - {vocab.CLASS_INDEX[c] for c in layout.classes})
    assert np.all(sem[absent] == 0)
    # Labels and instances agree, and every large object is seen.
    inst = v.instances.numpy()
    cls = np.array([0] + [vocab.CLASS_INDEX[c] for c in layout.classes])
    np.testing.assert_array_equal(cls[inst], labels)
    for name in ("double_bed", "wardrobe", "rug", "bookshelf"):
        assert (labels == vocab.CLASS_INDEX[name]).sum() > 10, name


def test_projection_matches_the_camera_intrinsics(mitsuba_variant):
    """A cube's label mask covers exactly the pixels whose centres project inside its box."""
    import trimesh

    from pipeline.render.meshes import CanonicalMesh
    from pipeline.render.renderer import LayoutParams, LayoutRenderer, RenderSettings

    box = trimesh.creation.box((1, 1, 1))
    cube = CanonicalMesh("cube", "table", np.asarray(box.vertices, np.float32),
                         np.asarray(box.faces, np.int32), (1.0, 1.0, 1.0))
    cam = Camera.for_room(ROOM, 64)
    center, size = np.array([1.3, 2.2, 0.9]), np.array([0.6, 0.5, 0.4])
    r = LayoutRenderer(ROOM, ["table"], cam, RenderSettings(spp=1, contact_gap_m=0.0), meshes=[cube])
    v = r(LayoutParams(torch.tensor(center[None], dtype=torch.float32),
                       torch.tensor(size[None], dtype=torch.float32), torch.zeros(1)))
    mask = v.labels.numpy() == vocab.CLASS_INDEX["table"]
    corners = center + size * (np.array(np.meshgrid([-.5, .5], [-.5, .5], [-.5, .5])).reshape(3, -1).T)
    uv, _ = cam.project(corners)
    lo, hi = uv.min(0), uv.max(0)
    rows, cols = np.nonzero(mask)
    assert abs(cols.min() + 0.5 - lo[0]) <= 1 and abs(cols.max() + 0.5 - hi[0]) <= 1
    assert abs(rows.min() + 0.5 - lo[1]) <= 1 and abs(rows.max() + 0.5 - hi[1]) <= 1


def test_same_seed_same_image_and_aov_shares_the_forward(mitsuba_variant):
    from pipeline.render.renderer import LayoutParams, LayoutRenderer, RenderSettings

    classes, c, s, y = SCENES["stack"]
    cam = Camera.for_room(ROOM, 24)
    p = LayoutParams(torch.tensor(c), torch.tensor(s), torch.tensor(y))
    proj = LayoutRenderer(ROOM, classes, cam, RenderSettings(spp=4))
    aov = LayoutRenderer(ROOM, classes, cam, RenderSettings(spp=4, integrator="aov"))
    a, b, c2 = proj(p, seed=3), proj(p, seed=3), proj(p, seed=4)
    assert torch.equal(a.depth, b.depth) and torch.equal(a.labels, b.labels)
    assert not torch.equal(a.depth, c2.depth)
    assert torch.equal(aov(p, seed=3).depth, a.depth)
    # The aov baseline still gives (interior-only) finite gradients.
    q = LayoutParams(torch.tensor(c, requires_grad=True), torch.tensor(s), torch.tensor(y))
    aov(q, seed=1, labels=False).depth.mean().backward()
    assert torch.isfinite(q.centers.grad).all() and q.centers.grad.abs().sum() > 0


def test_layout_params_round_trip():
    from pipeline.render.renderer import LayoutParams

    layout = load_layout(BEDROOM)
    p = LayoutParams.from_layout(layout, requires_grad=True)
    assert p.centers.shape == (13, 3) and p.yaw.requires_grad
    back = p.to_layout(layout.classes, layout.room_size)
    np.testing.assert_allclose(back.boxes, layout.boxes, atol=1e-5)
    np.testing.assert_array_equal(back.angle_bins, layout.angle_bins)
    with pytest.raises(ValueError, match="expected centers"):
        LayoutParams(p.centers, p.sizes[:2], p.yaw)


def test_objects_around_the_camera():
    from pipeline.data.layout import Layout, LayoutObject
    from pipeline.render.renderer import objects_around_camera

    layout = Layout(ROOM, (
        LayoutObject("wardrobe", (1.4, 0.0, 0.0, 2.6, 0.6, 2.1), 12),  # at the near wall, centred
        LayoutObject("double_bed", (1.2, 1.5, 0.0, 2.8, 3.6, 1.05), 0),
        LayoutObject("nightstand", (1.7, 0.0, 0.0, 2.2, 0.4, 0.55), 0),  # below the eye
    ))
    assert objects_around_camera(layout, Camera.for_room(ROOM, 8)) == [0]


def test_objects_just_in_front_of_the_camera_count_with_a_clearance():
    from pipeline.data.layout import Layout, LayoutObject
    from pipeline.render.renderer import objects_around_camera

    layout = Layout(ROOM, (
        LayoutObject("wardrobe", (1.4, 0.25, 0.0, 2.6, 0.85, 2.1), 12),  # 0.23 m from the eye
        LayoutObject("double_bed", (1.2, 1.5, 0.0, 2.8, 3.6, 1.05), 0),
        LayoutObject("nightstand", (1.7, 0.0, 0.0, 2.2, 0.4, 0.55), 0),  # below the eye
    ))
    cam = Camera.for_room(ROOM, 8)  # eye (2.0, 0.02, 1.35)
    assert objects_around_camera(layout, cam) == []
    assert objects_around_camera(layout, cam, clearance_m=0.3) == [0]
    assert objects_around_camera(layout, cam, clearance_m=0.2) == []


def test_bad_inputs(mitsuba_variant):
    from pipeline.render.renderer import LayoutParams, LayoutRenderer, RenderSettings

    cam = Camera.for_room(ROOM, 8)
    with pytest.raises(InputError, match="unknown object class"):
        LayoutRenderer(ROOM, ["spaceship"], cam)
    with pytest.raises(ValueError, match="integrator"):
        RenderSettings(integrator="path")
    with pytest.raises(ValueError, match="spp"):
        RenderSettings(spp=0)
    r = LayoutRenderer(ROOM, ["chair", "desk"], cam)
    with pytest.raises(InputError, match="params hold 3 objects, the renderer 2"):
        r(LayoutParams(torch.zeros(3, 3), torch.ones(3, 3), torch.zeros(3)))


# --------------------------------------------------------------------------------- command
def test_render_command_writes_target_and_previews(tmp_path, mitsuba_variant):
    from pipeline.__main__ import main
    from pipeline.render.exr import read_target

    out = tmp_path / "out" / "target.exr"
    rc = main(["render", str(BEDROOM), "-o", str(out), "--resolution", "24", "--spp", "4",
               "--variant", mitsuba_variant])
    assert rc == 0
    assert sorted(p.name for p in out.parent.iterdir()) == [
        "target.exr", "target_depth.png", "target_semantics.png"]
    target = read_target(out)
    layout = load_layout(BEDROOM)
    assert target.layout == layout and target.camera == Camera.for_room(layout.room_size, 24)
    try:
        from pipeline.data.relations import full_scene_graph
    except ModuleNotFoundError:
        assert target.graph.relations == ()
    else:
        assert target.graph == full_scene_graph(layout)
    assert np.isfinite(target.depth).all() and target.depth.min() > 0


def test_render_command_errors_leave_no_output(tmp_path, mitsuba_variant, capsys):
    from pipeline.__main__ import main

    out = tmp_path / "target.exr"
    assert main(["render", str(tmp_path / "missing.json"), "-o", str(out),
                 "--variant", mitsuba_variant]) == 2
    assert main(["render", str(BEDROOM), "-o", str(out), "--resolution", "0",
                 "--variant", mitsuba_variant]) == 2
    assert main(["render", str(BEDROOM), "-o", str(out), "--variant", "no_such_variant"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("error: ") for line in err)
    assert list(tmp_path.iterdir()) == []


def test_targets_keep_the_papers_camera_unless_an_object_blocks_it():
    from pipeline.data.layout import Layout, LayoutObject
    from pipeline.render.targets import clear_camera

    bed = LayoutObject("double_bed", (1.2, 1.5, 0.0, 2.8, 3.6, 1.05), 0)
    near_wardrobe = LayoutObject("wardrobe", (1.4, 0.0, 0.0, 2.6, 0.6, 2.1), 12)
    far_wardrobe = LayoutObject("wardrobe", (1.4, 3.0, 0.0, 2.6, 3.6, 2.1), 0)
    assert clear_camera(Layout(ROOM, (bed,)), 8) == Camera.for_room(ROOM, 8)
    assert clear_camera(Layout(ROOM, (bed, near_wardrobe)), 8) == \
        Camera.for_room(ROOM, 8, wall="far")
    # near and far both blocked: the left wall's camera
    assert clear_camera(Layout(ROOM, (near_wardrobe, far_wardrobe)), 8) == \
        Camera.for_room(ROOM, 8, wall="left")
    # every wall blocked: the paper's camera after all
    walls = (near_wardrobe, far_wardrobe,
             LayoutObject("wardrobe", (0.0, 1.2, 0.0, 0.6, 2.4, 2.1), 0),
             LayoutObject("wardrobe", (3.4, 1.2, 0.0, 4.0, 2.4, 2.1), 0))
    assert clear_camera(Layout(ROOM, walls), 8) == Camera.for_room(ROOM, 8)
