"""Exemplar: back-projection, box fitting, the rendered-target round trip, new layouts."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import require_module
from app_helpers import bedroom, tiny_generator

from pipeline.render.camera import Camera
from pipeline.errors import InputError
from pipeline.render.camera import backproject
from pipeline.apps.exemplar import (exemplar_graph, fit_box, fit_views,
    graph_agreement, run_exemplar)
from pipeline.data.layout import Layout, LayoutObject
from pipeline.data.relations import full_scene_graph


def test_backproject_inverts_projection():
    cam = Camera.for_room((4.0, 3.6, 2.7), 16)
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 4.0, size=(16, 16))
    pts = backproject(depth, cam)  # (16, 16, 3)
    uv, _ = cam.project(pts.reshape(-1, 3))
    jj, ii = np.meshgrid(np.arange(16) + 0.5, np.arange(16) + 0.5)
    assert np.allclose(uv, np.stack([jj.ravel(), ii.ravel()], 1), atol=1e-6)
    dist = np.linalg.norm(pts - np.asarray(cam.origin), axis=-1)
    assert np.allclose(dist, depth)
    with pytest.raises(InputError, match="does not match"):
        backproject(depth[:8], cam)


@pytest.mark.parametrize("angle_bin", [0, 3, 6, 14])
def test_fit_box_recovers_rotated_box(angle_bin):
    # points on the visible surface of a 1.0 x 0.5 x 0.8 box, rotated by angle_bin
    rng = np.random.default_rng(angle_bin)
    local = rng.uniform(-0.5, 0.5, size=(4000, 3)) * [1.0, 0.5, 0.8]
    face = rng.integers(0, 3, size=4000)
    for axis, half in ((0, 0.5), (1, 0.25), (2, 0.4)):
        sel = face == axis
        local[sel, axis] = np.sign(local[sel, axis] + 1e-9) * half
    yaw = angle_bin * math.pi / 12
    c, s = math.cos(yaw), math.sin(yaw)
    centre = np.array([2.0, 1.8, 0.4])
    pts = np.stack([c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1],
                    local[:, 2]], 1) + centre
    box, got = fit_box(pts, "cabinet", (4.0, 3.6, 2.7))
    assert got % 6 == angle_bin % 6
    size = box[3:] - box[:3]
    assert np.allclose(sorted(size[:2]), [0.5, 1.0], atol=0.04)
    assert box[2] == 0.0 and size[2] == pytest.approx(0.8, abs=0.03)
    assert np.allclose((box[:2] + box[3:5]) / 2, centre[:2], atol=0.03)


def test_rendered_target_gives_back_its_graph(mitsuba_variant):
    from pipeline.render.renderer import RenderSettings, render_layout

    layout = bedroom()
    cam = Camera.for_room(layout.room_size, 96)
    views = render_layout(layout, cam, RenderSettings(spp=8, seed=0))
    fit = fit_views(views.depth.numpy(), np.asarray(views.labels), cam, layout.room_size,
                    instances=np.asarray(views.instances))
    assert fit.source == tuple(range(layout.num_objects))
    assert fit.layout.classes == layout.classes
    assert graph_agreement(layout, fit.layout) >= 0.9
    truth = full_scene_graph(layout)
    shared = set(truth.relations) & set(fit.graph.relations)
    assert len(shared) >= 0.9 * len(truth.relations)
    # centres within a few pixels' worth of their true place; the wardrobe (index 4) shows the
    # camera only its doors, so its hidden back is not recovered and its centre is off
    centres = (fit.layout.boxes[:, :2] + fit.layout.boxes[:, 3:5]) / 2
    true = (layout.boxes[:, :2] + layout.boxes[:, 3:5]) / 2
    err = np.abs(centres - true).max(1)
    assert np.all(np.delete(err, 4) < 0.1) and err[4] < 0.35
    # labels alone (no instance image): every class found, tiny fragments reported
    alone = fit_views(views.depth.numpy(), np.asarray(views.labels), cam, layout.room_size)
    assert set(alone.layout.classes) == set(layout.classes)


def test_rendered_target_exr_round_trip(tmp_path, mitsuba_variant):
    exr = require_module("pipeline.render.exr")
    from pipeline.render.targets import make_target

    layout = bedroom()
    target = make_target(layout, full_scene_graph(layout), resolution=96, spp=8)
    exr.write_target(tmp_path / "t.exr", target)
    fit = exemplar_graph(tmp_path / "t.exr")
    assert fit.layout.classes == layout.classes
    assert graph_agreement(layout, fit.layout) >= 0.9
    # an EXR without an instance channel: objects from connected label regions
    import dataclasses

    exr.write_target(tmp_path / "n.exr", dataclasses.replace(target, instances=None))
    alone = exemplar_graph(tmp_path / "n.exr")
    assert sorted(alone.layout.classes) == sorted(layout.classes)
    assert set(alone.source) == {-1}


def test_layout_json_input_and_new_layouts(tmp_path):
    layout = bedroom()
    path = tmp_path / "room.json"
    path.write_text(json.dumps(layout.to_json()))
    fit = exemplar_graph(path)
    assert fit.graph == full_scene_graph(layout)
    gen = tiny_generator()
    fit, result = run_exemplar(path, tmp_path / "out", n=2, seed=0, generator=gen)
    assert len(result.layouts) == 2
    assert all(lay.classes == layout.classes for lay in result.layouts)
    assert all(lay.room_size == pytest.approx(layout.room_size) for lay in result.layouts)
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert {"exemplar.json", "exemplar.png", "sheet.png", "graph.json"} <= set(names)


def test_exemplar_errors(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        exemplar_graph(tmp_path / "nope.json")
    bad = tmp_path / "room.txt"
    bad.write_text("x")
    with pytest.raises(InputError, match="layout .json or a target .exr"):
        exemplar_graph(bad)
    cam = Camera.for_room((4.0, 3.6, 2.7), 8)
    with pytest.raises(InputError, match="no object"):
        fit_views(np.ones((8, 8)), np.zeros((8, 8), int), cam, (4.0, 3.6, 2.7))
    with pytest.raises(InputError, match="not class indices"):
        fit_views(np.ones((8, 8)), np.full((8, 8), 99), cam, (4.0, 3.6, 2.7))


def test_graph_agreement_counts_pairs():
    a = Layout((4, 4, 3), (LayoutObject("desk", (0.5, 0.5, 0, 1.5, 1.0, 0.7)),
                           LayoutObject("chair", (2.0, 0.5, 0, 2.5, 1.0, 0.9))))
    b = Layout((4, 4, 3), (LayoutObject("desk", (0.5, 0.5, 0, 1.5, 1.0, 0.7)),
                           LayoutObject("chair", (0.7, 2.0, 0, 1.2, 2.5, 0.9))))
    assert graph_agreement(a, a) == 1.0
    assert graph_agreement(a, b) == 0.0


def test_cli_print_graph(tmp_path, capsys):
    from pipeline.__main__ import main

    path = tmp_path / "room.json"
    path.write_text(json.dumps(bedroom().to_json()))
    assert main(["exemplar", str(path), "--print-graph"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["relations"]) == 15  # every pair of 6 objects
    assert main(["exemplar", str(path)]) == 2
    assert "--out" in capsys.readouterr().err


def test_complete_hidden_sides_grows_away_from_the_eye():
    from pipeline.render.lift import complete_hidden_sides

    # a wardrobe seen from the front (eye at -Y): 1.0 m wide, 5 cm deep as seen
    seen = np.array([1.0, 2.0, 0.0, 2.0, 2.05, 2.0])
    done = complete_hidden_sides(seen, 0, (1.0, 0.6, 2.0), eye=(1.5, 0.0, 1.5), fraction=0.5)
    np.testing.assert_allclose(done, [1.0, 2.0, 0.0, 2.0, 2.6, 2.0])  # depth grown to +Y
    # the eye behind it: grown towards -Y instead; the seen face stays put
    back = complete_hidden_sides(seen, 0, (1.0, 0.6, 2.0), eye=(1.5, 4.0, 1.5), fraction=0.5)
    np.testing.assert_allclose(back, [1.0, 1.45, 0.0, 2.0, 2.05, 2.0])
    # sides at least fraction * typical are kept; so is the height
    wide = complete_hidden_sides(seen, 0, (1.9, 0.09, 2.6), eye=(1.5, 0.0, 1.5), fraction=0.5)
    np.testing.assert_allclose(wide, seen)
    # turned a quarter (bin 6): local width runs along world +Y, local depth along world -X;
    # the eye at +X sees the local -Y face, so the local +Y side (world -X) was hidden
    turned = np.array([1.0, 1.475, 0.0, 2.0, 1.525, 2.0])  # centre (1.5, 1.5), w 1.0, d 0.05
    t = complete_hidden_sides(turned, 6, (1.0, 0.6, 2.0), eye=(5.0, 1.5, 1.5), fraction=0.5)
    np.testing.assert_allclose(t, [0.725, 1.2, 0.0, 1.725, 1.8, 2.0], atol=1e-12)


def test_completed_sides_stop_short_of_space_the_camera_saw_through():
    from pipeline.render.lift import complete_hidden_sides, free_space_points

    seen = np.array([1.0, 2.0, 0.0, 2.0, 2.05, 2.0])  # the wardrobe above, 5 cm deep as seen
    eye = (1.5, 0.0, 1.5)
    # a ray that passed 2.4 m deep (y) at mid-width and 1 m up: the box may grow to 2.38 only
    free = np.array([[1.5, 2.4, 1.0]])
    done = complete_hidden_sides(seen, 0, (1.0, 0.6, 2.0), eye=eye, fraction=0.5,
                                 free_points=free, margin=0.02)
    np.testing.assert_allclose(done, [1.0, 2.0, 0.0, 2.0, 2.38, 2.0])
    # free points beside it, above it, or in front of the seen face change nothing
    aside = np.array([[2.5, 2.4, 1.0], [1.5, 2.4, 2.5], [1.5, 1.5, 1.0]])
    np.testing.assert_allclose(complete_hidden_sides(seen, 0, (1.0, 0.6, 2.0), eye=eye,
                                                     fraction=0.5, free_points=aside),
                               [1.0, 2.0, 0.0, 2.0, 2.6, 2.0])
    # a free point just behind the seen face: the side stays as seen, never cut
    tight = np.array([[1.5, 2.06, 1.0]])
    np.testing.assert_allclose(complete_hidden_sides(seen, 0, (1.0, 0.6, 2.0), eye=eye,
                                                     fraction=0.5, free_points=tight), seen)
    # free-space samples lie on the rays, in front of what each pixel hit
    points = np.array([[[1.0, 4.0, 1.5], [2.0, 4.0, 0.0]]])  # (H=1, W=2, 3)
    valid = np.array([[True, False]])
    fs = free_space_points(points, valid, eye, stride=1, near_m=0.08)
    assert fs.shape == (6, 3)
    np.testing.assert_allclose(fs[:, 2], 1.5)  # along the one valid ray, at the eye's height
    np.testing.assert_allclose(np.linalg.norm(fs - np.array(eye), axis=1),
                               [0.1 * np.hypot(0.5, 4), 0.25 * np.hypot(0.5, 4),
                                0.5 * np.hypot(0.5, 4),
                                0.7 * np.hypot(0.5, 4), 0.85 * np.hypot(0.5, 4),
                                np.hypot(0.5, 4) - 0.08])


def test_an_object_cut_by_the_frame_grows_towards_the_camera_up_to_the_wall():
    from pipeline.render.lift import complete_hidden_sides

    # a bed whose foot the image border cuts: 1.6 m wide, 1.2 m of its 2.0 m seen, from
    # y = 0.5 on; the eye at y = -0.2 (the room's front wall is y = 0)
    seen = np.array([1.0, 0.5, 0.0, 2.6, 1.7, 0.5])
    eye = (1.8, -0.2, 1.5)
    free = np.array([[5.0, 5.0, 5.0]])  # nothing seen through near it
    args = dict(eye=eye, fraction=0.5, free_points=free, room_size=(4.0, 4.0, 2.6))
    # not cut: 1.2 of 2.0 is over half the typical side, so it stays as seen
    np.testing.assert_allclose(complete_hidden_sides(seen, 0, (1.6, 2.0, 0.5), **args), seen)
    # cut: grows 0.8 towards the eye, but only 0.5 fit before the wall at y = 0
    cut = complete_hidden_sides(seen, 0, (1.6, 2.0, 0.5), cut_by_frame=True, **args)
    np.testing.assert_allclose(cut, [1.0, 0.0, 0.0, 2.6, 1.7, 0.5], atol=1e-6)
    # floor the camera saw in front of the bed (y = 0.3) stops the growth 2 cm short of it
    seen_floor = np.array([[1.8, 0.3, 0.2]])
    carved = complete_hidden_sides(seen, 0, (1.6, 2.0, 0.5), cut_by_frame=True,
                                   **{**args, "free_points": seen_floor})
    np.testing.assert_allclose(carved, [1.0, 0.32, 0.0, 2.6, 1.7, 0.5], atol=1e-9)


def test_typical_sizes_recover_a_wardrobe_seen_from_the_front(mitsuba_variant):
    from pipeline.eval.metrics import BIN_RADIANS, box_iou_3d
    from pipeline.render.renderer import RenderSettings, render_layout

    layout = bedroom()
    cam = Camera.for_room(layout.room_size, 96)
    views = render_layout(layout, cam, RenderSettings(spp=8, seed=0))
    args = (views.depth.numpy(), np.asarray(views.labels), cam, layout.room_size)
    inst = np.asarray(views.instances)
    typical = {c: tuple((b[3:] - b[:3]).tolist()) for c, b in zip(layout.classes, layout.boxes)}
    seen = fit_views(*args, instances=inst)
    done = fit_views(*args, instances=inst, typical_sizes=typical)

    def iou(fit, k):
        return box_iou_3d(fit.layout.boxes[k], fit.layout.angle_bins[k] * BIN_RADIANS,
                          layout.boxes[k], layout.angle_bins[k] * BIN_RADIANS)

    assert layout.classes[4] == "wardrobe"
    assert iou(done, 4) > iou(seen, 4) + 0.2  # its hidden back is completed
    assert np.mean([iou(done, k) for k in range(layout.num_objects)]) > \
        np.mean([iou(seen, k) for k in range(layout.num_objects)])


def test_fitted_sizes_are_brought_inside_the_class_range():
    from pipeline.render.lift import clamp_to_size_range

    eye = (2.0, 0.0, 1.4)
    rug_low, rug_high = (0.9, 1.1, 0.009), (3.5, 2.6, 0.022)
    # a rug fitted 0.36 m tall from outline pixels that mixed in the bed behind it: the foot
    # stays on the floor; a class this flat (its heights span under 3 cm) is thinner than the
    # fit can measure, so it takes the middle of its range, not the top the clamp would give
    rug = np.array([1.0, 1.5, 0.0, 2.6, 2.7, 0.36])
    np.testing.assert_allclose(clamp_to_size_range(rug, 0, "rug", rug_low, rug_high, eye),
                               [1.0, 1.5, 0.0, 2.6, 2.7, 0.0155], atol=1e-5)
    thin = np.array([1.0, 1.5, 0.0, 2.6, 2.7, 0.004])  # fitted thinner than any rug: the same
    np.testing.assert_allclose(clamp_to_size_range(thin, 0, "rug", rug_low, rug_high, eye),
                               [1.0, 1.5, 0.0, 2.6, 2.7, 0.0155], atol=1e-5)
    # a box inside its range comes back unchanged, a plan side longer than the range too
    np.testing.assert_allclose(clamp_to_size_range(rug, 0, "rug", rug_low, (4.0, 2.6, 0.5), eye),
                               rug, atol=1e-5)
    # a hanging lamp keeps its top (the ceiling) and loses height at the bottom
    lamp = np.array([1.0, 1.0, 2.0, 1.5, 1.5, 2.7])
    np.testing.assert_allclose(
        clamp_to_size_range(lamp, 0, "ceiling_lamp", (0.3, 0.3, 0.07), (0.9, 0.9, 0.33), eye),
        [1.0, 1.0, 2.37, 1.5, 1.5, 2.7], atol=1e-5)
    # a night stand seen as a 10 cm sliver (eye at -Y): its depth grows away from the eye to
    # the smallest night stand, the seen front face stays
    stand = np.array([1.0, 2.0, 0.0, 1.5, 2.1, 0.55])
    low, high = (0.37, 0.32, 0.41), (0.66, 0.55, 0.71)
    np.testing.assert_allclose(clamp_to_size_range(stand, 0, "nightstand", low, high, eye),
                               [1.0, 2.0, 0.0, 1.5, 2.32, 0.55], atol=1e-5)
    # ... and stops 2 cm short of floor the camera saw behind it
    free = np.array([[1.25, 2.2, 0.3]])
    np.testing.assert_allclose(
        clamp_to_size_range(stand, 0, "nightstand", low, high, eye, free_points=free),
        [1.0, 2.0, 0.0, 1.5, 2.18, 0.55], atol=1e-5)
    # the eye behind it (+Y): the sliver grows towards -Y instead
    np.testing.assert_allclose(
        clamp_to_size_range(stand, 0, "nightstand", low, high, (1.25, 4.0, 1.4)),
        [1.0, 1.78, 0.0, 1.5, 2.1, 0.55], atol=1e-5)
    # strict: the carved sliver grows the rest of the way to the smallest night stand towards
    # the eye (0.18 m away from it, to the free point; 0.14 m more towards it), and a table
    # lamp 1.1 m deep (outline pixels of what lies behind it) shrinks from its far side
    np.testing.assert_allclose(
        clamp_to_size_range(stand, 0, "nightstand", low, high, eye, free_points=free,
                            strict=True), [1.0, 1.86, 0.0, 1.5, 2.18, 0.55], atol=1e-5)
    lamp = np.array([1.0, 2.0, 0.5, 1.25, 3.1, 1.0])
    out = clamp_to_size_range(lamp, 0, "table_lamp", (0.15, 0.15, 0.2), (0.43, 0.43, 0.71), eye,
                              strict=True)
    np.testing.assert_allclose(out, [1.0, 2.0, 0.5, 1.25, 2.43, 1.0], atol=1e-5)
    turned = clamp_to_size_range(lamp, 0, "table_lamp", (0.15, 0.15, 0.2), (0.43, 0.43, 0.71),
                                 (1.1, 4.0, 1.4), strict=True)  # seen from +Y: the far side is -Y
    np.testing.assert_allclose(turned, [1.0, 2.67, 0.5, 1.25, 3.1, 1.0], atol=1e-5)
    np.testing.assert_allclose(clamp_to_size_range(lamp, 0, "table_lamp", (0.15, 0.15, 0.2),
                                                   (0.43, 0.43, 0.71), eye), lamp, atol=1e-5)


def test_a_round_objects_hidden_depth_grows_to_its_seen_width():
    from pipeline.graph import vocab
    from pipeline.render.lift import square_footprint

    assert {"plant", "table_lamp"} <= vocab.SQUARE_FOOTPRINT_CLASSES
    assert "ceiling_lamp" not in vocab.SQUARE_FOOTPRINT_CLASSES  # seen from below: both sides
    # a plant 0.5 m wide seen from the front (eye at -Y): only 0.3 m of its depth was visible
    eye = (2.0, 0.0, 1.4)
    plant = np.array([1.0, 2.0, 0.0, 1.5, 2.3, 1.2])
    np.testing.assert_allclose(square_footprint(plant, 0, eye), [1.0, 2.0, 0.0, 1.5, 2.5, 1.2])
    # the eye behind it: it grows towards -Y; turned a quarter, the same in its own frame
    np.testing.assert_allclose(square_footprint(plant, 0, (1.25, 4.0, 1.4)),
                               [1.0, 1.8, 0.0, 1.5, 2.3, 1.2])
    # carved: it stops 2 cm short of floor the camera saw behind it
    free = np.array([[1.25, 2.42, 0.5]])
    np.testing.assert_allclose(square_footprint(plant, 0, eye, free), [1.0, 2.0, 0.0, 1.5, 2.4, 1.2])
    square = np.array([1.0, 2.0, 0.0, 1.5, 2.5, 1.2])  # already square: unchanged
    np.testing.assert_allclose(square_footprint(square, 0, eye), square)


def test_fit_views_clamps_only_with_size_ranges(mitsuba_variant):
    from pipeline.render.lift import FitSettings
    from pipeline.render.renderer import RenderSettings, render_layout

    layout = bedroom()
    cam = Camera.for_room(layout.room_size, 48)
    views = render_layout(layout, cam, RenderSettings(spp=4))
    depth, labels = views.depth.numpy(), np.asarray(views.labels)
    plain = fit_views(depth, labels, cam, layout.room_size)
    # a range whose only bound that binds is a height of exactly 0.2 m: every box keeps its
    # plan and its foot and becomes 0.2 m tall
    ranges = {c: ((0.01, 0.01, 0.2), (9.0, 9.0, 0.2)) for c in plain.layout.classes}
    clamped = fit_views(depth, labels, cam, layout.room_size, size_ranges=ranges)
    np.testing.assert_allclose(clamped.layout.boxes[:, [0, 1, 2, 3, 4]],
                               plain.layout.boxes[:, [0, 1, 2, 3, 4]], atol=1e-9)
    np.testing.assert_allclose(clamped.layout.boxes[:, 5] - clamped.layout.boxes[:, 2], 0.2,
                               atol=1e-9)
    unclamped = fit_views(depth, labels, cam, layout.room_size, size_ranges=ranges,
                          settings=FitSettings(clamp_to_size_range=False))
    np.testing.assert_allclose(unclamped.layout.boxes, plain.layout.boxes)
    # the round objects are squared only when the hidden sides are completed (typical sizes);
    # at 96 px the table lamp is big enough to be fitted, 0.26 x 0.32 m as seen
    cam = Camera.for_room(layout.room_size, 96)
    views = render_layout(layout, cam, RenderSettings(spp=4))
    depth, labels = views.depth.numpy(), np.asarray(views.labels)
    typical = {c: (0.01, 0.01, 0.01) for c in layout.classes}  # nothing else grows
    squared = fit_views(depth, labels, cam, layout.room_size, typical_sizes=typical)
    kept = fit_views(depth, labels, cam, layout.room_size, typical_sizes=typical,
                     settings=FitSettings(square_round_objects=False))
    assert "table_lamp" in squared.layout.classes
    for k, cls in enumerate(squared.layout.classes):
        side, seen = (b.layout.boxes[k, 3:5] - b.layout.boxes[k, :2] for b in (squared, kept))
        if cls == "table_lamp":
            assert abs(seen[0] - seen[1]) > 0.03 and side[0] == pytest.approx(side[1])
            assert side.max() == pytest.approx(seen.max())  # the seen width is kept
        else:
            np.testing.assert_allclose(squared.layout.boxes[k], kept.layout.boxes[k])


def test_free_space_counts_points_inside_boxes():
    from pipeline.render.lift import FreeSpace

    pts = np.array([[1.02, 1.02, 0.52], [1.52, 1.02, 0.52], [1.52, 1.02, 1.52],
                    [3.97, 3.97, 2.47]])
    space = FreeSpace(pts, (4.0, 4.0, 2.5), cell=0.05, margin=0.02)
    lo = np.array([[0.9, 0.9, 0.0], [0.9, 0.9, 0.0], [3.0, 3.0, 0.0], [0.0, 0.0, 0.0],
                   [1.0, 1.0, 0.5]])
    hi = np.array([[1.1, 1.1, 1.0], [1.6, 1.1, 1.0], [3.5, 3.5, 2.0], [4.0, 4.0, 2.5],
                   [1.05, 1.05, 0.55]])
    # one point; two (the third is above); none; the whole room: three (the fourth lies in a
    # voxel that reaches within the margin of the room's corner); a box around one point but
    # no wider than the margins: none
    np.testing.assert_array_equal(space.count(lo, hi), [1, 2, 0, 3, 0])


def test_hidden_shift_moves_a_group_out_of_seen_space_by_the_least_shift():
    from pipeline.render.lift import FreeSpace, hidden_shift

    room = (4.0, 4.0, 2.5)
    # the camera saw through a slab of floor x 0..2, y 0..4, 0.1..0.3 m up
    g = np.mgrid[0.025:2.0:0.05, 0.025:4.0:0.05, 0.125:0.3:0.05].reshape(3, -1).T
    space = FreeSpace(g, room)
    stand = np.array([[1.5, 2.0, 0.0, 2.0, 2.4, 0.5]])
    shift = hidden_shift(stand, np.zeros(1, int), space, np.zeros((0, 6)), room)
    # out of the slab along +x: its left side at x >= 2 - margin, a 5 cm grid of shifts
    assert shift[1] == pytest.approx(0.0)
    assert 0.45 <= shift[0] <= 0.55
    # already hidden: no shift
    hidden = stand + np.array([2.0, 0, 0, 2.0, 0, 0])
    np.testing.assert_array_equal(hidden_shift(hidden, np.zeros(1, int), space,
                                               np.zeros((0, 6)), room), [0.0, 0.0])
    # a wardrobe filling the hidden half's near part blocks those places: the stand goes past
    # it (seen space is resolved to the 5 cm voxel: a box reaching into it by less than one
    # voxel plus the margin counts as hidden)
    wardrobe = np.array([[2.0, 1.5, 0.0, 4.0, 2.9, 2.0]])
    s2 = hidden_shift(stand, np.zeros(1, int), space, wardrobe, room)
    moved = stand[0] + np.array([s2[0], s2[1], 0, s2[0], s2[1], 0])
    assert moved[0] >= 1.95 - 1e-9 and (moved[1] >= 2.89 or moved[4] <= 1.51), moved
    # no hidden place in the room at all: None
    full = FreeSpace(np.mgrid[0.025:4.0:0.05, 0.025:4.0:0.05, 0.125:0.3:0.05].reshape(3, -1).T, room)
    assert hidden_shift(stand, np.zeros(1, int), full, np.zeros((0, 6)), room) is None
