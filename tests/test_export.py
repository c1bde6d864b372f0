"""Exports load back: GLB with trimesh, Mitsuba XML with mi.load_file (and renders)."""
from __future__ import annotations

import numpy as np
import pytest
from app_helpers import bedroom

from pipeline.__main__ import main
from pipeline.apps.export import (ROOM_TO_GLTF, ExportSettings, layout_to_glb,
    layout_to_mitsuba_xml, object_names, render_rgb)


def test_object_names_count_per_class():
    assert object_names(bedroom()) == ["double_bed_0", "nightstand_0", "nightstand_1",
                                       "table_lamp_0", "wardrobe_0", "rug_0"]


def test_glb_loads_back_with_names_and_boxes(tmp_path):
    import trimesh

    layout = bedroom()
    path = layout_to_glb(layout, tmp_path / "room.glb")
    scene = trimesh.load(path)
    names = object_names(layout)
    assert set(scene.geometry) == set(names) | {"room_floor", "room_walls"}
    back = np.linalg.inv(ROOM_TO_GLTF)
    for name, obj in zip(names, layout.objects):
        mesh = scene.geometry[name].copy()
        mesh.apply_transform(scene.graph.get(name)[0])
        mesh.apply_transform(back)  # glTF Y-up -> room frame
        lo, hi = mesh.bounds
        # the fitted mesh fills its rotated box (footprint bounds), to within a millimetre
        from pipeline.data.layout import footprint_bounds

        flo, fhi = footprint_bounds(np.array([obj.box]), np.array([obj.angle_bin]))
        assert np.allclose(lo[:2], flo[0], atol=2e-3) and np.allclose(hi[:2], fhi[0], atol=2e-3)
        assert lo[2] == pytest.approx(obj.box[2], abs=2e-3)
        assert hi[2] == pytest.approx(obj.box[5], abs=2e-3)
    mat = scene.geometry["double_bed_0"].visual.material
    assert mat.name == "double_bed" and mat.doubleSided
    from pipeline.apps.export import CLASS_COLORS

    # glTF base colours are linear: the same albedo as the Mitsuba export
    assert np.allclose(np.asarray(mat.baseColorFactor[:3]) / 255, CLASS_COLORS["double_bed"],
                       atol=1 / 255)


def test_cli_export_rejects_bad_paths(tmp_path, capsys):
    layout = tmp_path / "l.json"
    import json

    layout.write_text(json.dumps(bedroom().to_json()))
    assert main(["export", str(layout)]) == 2
    assert main(["export", str(layout), "--glb", str(tmp_path / "a.glb"),
                 "--xml", str(tmp_path / "a.txt")]) == 2
    assert not (tmp_path / "a.glb").exists()
    assert "must end in .xml" in capsys.readouterr().err


def test_mitsuba_xml_loads_and_renders(tmp_path, mitsuba_variant):
    import mitsuba as mi

    layout = bedroom()
    xml = layout_to_mitsuba_xml(layout, tmp_path / "scene.xml", resolution=24,
                                settings=ExportSettings(spp=4))
    assert (tmp_path / "scene_meshes" / "double_bed_0.ply").is_file()
    scene = mi.load_file(str(xml), optimize=False)  # optimize merges same-material shapes
    ids = {s.id() for s in scene.shapes()}
    assert set(object_names(layout)) <= ids and "ceiling_light" in ids
    sensor = scene.sensors()[0]
    assert tuple(sensor.film().size()) == (24, 24)
    image = render_rgb(xml, spp=4)
    assert image.shape == (24, 24, 3) and np.all(np.isfinite(image)) and image.mean() > 0.01


def test_cli_export_glb(tmp_path, capsys):
    import json

    import trimesh

    layout = tmp_path / "l.json"
    layout.write_text(json.dumps(bedroom().to_json()))
    assert main(["export", str(layout), "--glb", str(tmp_path / "r.glb"), "--no-walls"]) == 0
    scene = trimesh.load(tmp_path / "r.glb")
    assert set(scene.geometry) == set(object_names(bedroom()))
