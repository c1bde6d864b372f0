"""Pictures: sheets, heatmaps, latent strips and sweeps (tiny generator), path-traced RGB."""
from __future__ import annotations

import numpy as np
import pytest
from app_helpers import bedroom, tiny_generator

from pipeline.apps import pictures
from pipeline.errors import InputError
from pipeline.graph.text import text_to_graph

GRAPH = "A double bed with a nightstand on each side. A lamp is on each nightstand."


@pytest.fixture(scope="module")
def gen():
    return tiny_generator()


def _is_png(path):
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_heatmap_centres_batched_and_seeded(tmp_path, gen):
    graph = text_to_graph(GRAPH)
    a = pictures.center_heatmaps(graph, gen, n=700, seed=3, batch_size=256,
                                 room_size=(4.0, 3.6, 2.7), precision="float32")
    assert a.centers.shape == (700, graph.num_objects, 2)
    assert np.all(a.centers >= 0) and np.all(a.centers[..., 0] <= 4.0)
    assert np.all(a.centers[..., 1] <= 3.6)
    b = pictures.center_heatmaps(graph, gen, n=700, seed=3, batch_size=700,
                                 room_size=(4.0, 3.6, 2.7), precision="float32")
    assert np.allclose(a.centers, b.centers, atol=1e-5)  # batching does not change samples
    # the batched path equals the per-sample layouts of gen.sample without its relation repair
    # (heatmaps show the decoder's distribution; the repair is a per-layout loop)
    import copy

    plain = copy.copy(gen)
    plain.repair_relations = False
    layouts = plain.sample(graph, 5, 3, room_size=(4.0, 3.6, 2.7))
    first = np.array([(lay.boxes[:, :2] + lay.boxes[:, 3:5]) / 2 for lay in layouts])
    assert np.allclose(a.centers[:5], first, atol=2e-3)  # float32 sums differ by batch size
    fast = pictures.center_heatmaps(graph, gen, n=700, seed=3, room_size=(4.0, 3.6, 2.7))
    assert fast.centers.shape == a.centers.shape  # bfloat16 (default): close, not equal
    assert np.median(np.abs(fast.centers - a.centers)) < 0.05
    assert gen.precision == "float32"  # the caller's generator is untouched
    path = pictures.save_heatmaps(a, tmp_path / "heat.png")
    assert _is_png(path)
    with pytest.raises(InputError):
        pictures.center_heatmaps(graph, gen, n=0)


def test_sheet_interp_sweep(tmp_path, gen):
    graph = text_to_graph(GRAPH)
    assert _is_png(pictures.graph_sheet([graph, text_to_graph("A desk and a chair.")], gen,
                                        tmp_path / "sheet.png", n=2, titles=["a", "b"]))
    path, layouts = pictures.interpolation_strip(graph, gen, tmp_path / "interp.png", steps=3)
    assert _is_png(path) and len(layouts) == 3
    z = gen.prior_sample(graph, 2, 0)
    ends = gen.sample_batch([graph] * 2, z, [pictures.default_room_size(gen)] * 2)
    assert layouts[0].to_json() == ends[0].to_json()
    assert layouts[-1].to_json() == ends[1].to_json()
    sweep = pictures.sweep_layouts(graph, gen, obj=0, dim=3, steps=3)
    assert len(sweep) == 3
    assert _is_png(pictures.dimension_sweep(graph, gen, tmp_path / "sweep.png", dims=(3, 20),
                                            steps=3))
    import copy

    import torch

    wide = copy.copy(gen)
    cov = torch.eye(gen.latent_dim, dtype=torch.float64) * 1e-4
    cov[5, 5], cov[2, 2] = 0.9, 0.4
    wide.prior_cov = cov
    assert pictures.active_dims(wide, 2) == [5, 2]
    assert _is_png(pictures.dimension_sweep(graph, gen, tmp_path / "auto.png", steps=2))
    with pytest.raises(InputError, match="out of range"):
        pictures.sweep_layouts(graph, gen, obj=0, dim=gen.latent_dim, steps=3)


def test_rgb_render(tmp_path, mitsuba_variant):
    path, image = pictures.render_rgb_image(bedroom(), tmp_path / "rgb.png", resolution=20, spp=4)
    assert _is_png(path)
    assert image.shape == (20, 20, 3) and np.all(np.isfinite(image)) and image.max() > 0


def test_cli_errors(tmp_path, capsys):
    from pipeline.__main__ import main

    assert main(["pictures", "heatmap", "--out", str(tmp_path / "h.png"),
                 "--checkpoint", str(tmp_path / "none.pt"), "--text", "A bed."]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["pictures", "rgb", str(tmp_path / "none.json"), "--out",
                 str(tmp_path / "r.png")]) == 2
    assert not any(tmp_path.iterdir())
