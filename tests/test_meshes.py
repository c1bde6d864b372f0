"""Furniture mesh library: coverage, canonical pose, retrieval, room shell, generator sync."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.graph import vocab
from pipeline.errors import InputError
from pipeline.render.mesh_catalogue import write_library
from pipeline.render.meshes import (DEFAULT_MESH_DIR, MeshLibrary, merge_meshes,
    proportion_distance, room_shell)


@pytest.fixture(scope="module")
def library():
    return MeshLibrary.load()


def test_every_class_has_two_or_three_small_meshes(library):
    assert library.classes == sorted(vocab.OBJECT_CLASSES[1:])
    for cls in vocab.OBJECT_CLASSES[1:]:
        assert 2 <= len(library.variants(cls)) <= 3, cls
    sizes = [p.stat().st_size for p in DEFAULT_MESH_DIR.glob("*.ply")]
    assert len(sizes) == 75 and max(sizes) < 64_000 and sum(sizes) < 1_000_000


def test_canonical_pose_and_outward_faces(library):
    import trimesh

    for cls in library.classes:
        for m in library.variants(cls):
            np.testing.assert_allclose(m.vertices.min(0), -0.5, atol=1e-6, err_msg=m.name)
            np.testing.assert_allclose(m.vertices.max(0), 0.5, atol=1e-6, err_msg=m.name)
            assert m.faces.min() >= 0 and m.faces.max() < len(m.vertices)
            assert len(m.faces) <= 600, f"{m.name}: keep meshes light ({len(m.faces)} faces)"
            mesh = trimesh.Trimesh(m.vertices, m.faces, process=False)
            for part in mesh.split(only_watertight=False):
                # Emitters are one-sided: every part must face outwards (positive volume).
                assert part.volume > 0, f"{m.name} has an inward-facing part"


@pytest.mark.parametrize("cls", ["double_bed", "single_bed", "kids_bed", "chair", "sofa",
                                 "armchair", "dressing_table"])
def test_tall_backs_are_at_plus_y(library, cls):
    """Front faces -Y: headboards, chair backs, sofa backs and mirrors stand at +Y."""
    for m in library.variants(cls):
        top = m.vertices[m.vertices[:, 2] > 0.45]
        assert top[:, 1].mean() > 0.2, m.name


def test_retrieval_by_proportions(library):
    assert library.retrieve("wardrobe", (0.6, 0.6, 2.0)).name == "wardrobe_1"
    assert library.retrieve("wardrobe", (1.8, 0.62, 2.2)).name == "wardrobe_2"
    for size in [(0.5, 0.4, 0.55), (1.7, 2.1, 1.0), (0.3, 0.3, 0.9)]:
        for cls in ("nightstand", "double_bed", "table_lamp"):
            a = library.retrieve(cls, size)
            assert library.retrieve(cls, np.asarray(size) * 2.5) is a  # scale-free
            d = proportion_distance(size, a.reference_size)
            assert all(d <= proportion_distance(size, m.reference_size) + 1e-12
                       for m in library.variants(cls))
    assert library.retrieve("rug") is library.variants("rug")[0]


def test_retrieval_errors(library):
    with pytest.raises(InputError, match="no meshes for class"):
        library.retrieve("spaceship", (1, 1, 1))
    with pytest.raises(InputError, match="positive"):
        library.retrieve("chair", (1, -1, 1))


def test_fitted_vertices_fill_the_rotated_box(library):
    m = library.retrieve("desk", (1.4, 0.7, 0.76))
    v = m.fitted((1.4, 0.7, 0.76), 0.0, (2.0, 1.0, 0.38))
    np.testing.assert_allclose(v.min(0), [1.3, 0.65, 0.0], atol=1e-6)
    np.testing.assert_allclose(v.max(0), [2.7, 1.35, 0.76], atol=1e-6)
    v = m.fitted((1.4, 0.7, 0.76), np.pi / 2, (0.0, 0.0, 0.0))  # a quarter turn swaps x and y
    np.testing.assert_allclose(v.max(0)[:2], [0.35, 0.7], atol=1e-6)


def test_room_shell_faces_inwards():
    size = np.array([4.0, 3.6, 2.7])
    for ceiling, quads in ((True, 6), (False, 5)):
        v, f = room_shell(size, ceiling=ceiling)
        assert v.shape == (4 * quads, 3) and f.shape == (2 * quads, 3)
        tri = v[f]  # (F, 3, 3)
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        inside = tri.mean(1) + 0.01 * n / np.linalg.norm(n, axis=1, keepdims=True)
        assert np.all((inside > 0) & (inside < size))


def test_merge_meshes_reindexes():
    a = (np.zeros((3, 3)), np.array([[0, 1, 2]]))
    b = (np.ones((4, 3)), np.array([[0, 1, 2], [1, 2, 3]]))
    v, f, vo, fo = merge_meshes([a, b])
    assert v.shape == (7, 3) and f.tolist() == [[0, 1, 2], [3, 4, 5], [4, 5, 6]]
    assert vo.tolist() == [0, 0, 0, 1, 1, 1, 1] and fo.tolist() == [0, 1, 1]


def test_committed_files_match_the_generator(tmp_path, library):
    write_library(tmp_path)
    fresh = MeshLibrary.load(tmp_path)
    committed = json.loads((DEFAULT_MESH_DIR / "index.json").read_text())
    regenerated = json.loads((tmp_path / "index.json").read_text())
    assert committed == regenerated, "scenes/meshes is stale: run `python -m pipeline.render.mesh_catalogue`"
    for cls in library.classes:
        for a, b in zip(library.variants(cls), fresh.variants(cls), strict=True):
            np.testing.assert_array_equal(a.vertices, b.vertices)
            np.testing.assert_array_equal(a.faces, b.faces)
