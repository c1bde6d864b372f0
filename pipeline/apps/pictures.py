"""Pictures of generated layouts (paper section 4.5 and 5, supplementary heatmaps).

* :func:`graph_sheet`: top-down views of several samples per scene graph, one row per graph
  (paper Fig. 1).
* :func:`center_heatmaps` / :func:`save_heatmaps`: where each object's centre lands over many
  samples (the supplementary uses 20,000). Latents are drawn at once and decoded in batches of
  ``batch_size`` graphs through :meth:`LayoutGenerator.decode_batch`; boxes get the same
  post-processing as ``sample`` (sanitize, fit and clip into the room: vectorised over all
  samples; settling supported objects: per sample, only for graphs with "on" edges), and no
  Layout objects are built.
* :func:`interpolation_strip`: layouts along the line between two prior latents (paper Fig. 5).
* :func:`dimension_sweep`: one latent dimension of one object swept over the prior's
  mean +- 3 standard deviations, others fixed (paper Fig. 6 uses dimensions 11 and 62 of the
  bed; by default we sweep the two dimensions our model uses most, :func:`active_dims`).
* :func:`render_rgb_image`: a path-traced RGB image of a layout: the Mitsuba XML export
  (:mod:`pipeline.apps.export`: a diffuse material per class, a ceiling area light, the refinement
  camera) rendered by Mitsuba's ``path`` integrator; the caller sets the Mitsuba variant.

All functions take a loaded :class:`pipeline.generator.sampling.LayoutGenerator` (or a layout) and a seed;
same seed, same picture. Figures use matplotlib's Agg canvas (no global pyplot state).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from ..errors import InputError
from ..io import atomic_file
from ..data.layout import Layout, clip_boxes_to_room, denormalize_boxes
from ..graph.scene_graph import SceneGraph


def object_labels(graph: SceneGraph) -> list[str]:
    """``<class>#<k>`` per object (k counts objects of that class from 1)."""
    seen: dict[str, int] = {}
    out = []
    for o in graph.objects:
        seen[o.cls] = seen.get(o.cls, 0) + 1
        out.append(f"{o.cls}#{seen[o.cls]}")
    return out


def _figure(rows: int, cols: int, size: float = 3.0):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(size * cols, size * rows + 0.4), dpi=100)
    FigureCanvasAgg(fig)
    axes = np.asarray(fig.subplots(rows, cols, squeeze=False))
    return fig, axes


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    with atomic_file(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png")
    return path


def default_room_size(gen) -> tuple[float, float, float]:
    """The median training room size stored in the checkpoint (metres)."""
    return tuple(float(v) for v in np.median(np.asarray(gen.room_sizes, np.float64), axis=0))


# --------------------------------------------------------------------------------- sheets
def graph_sheet(graphs: Sequence[SceneGraph], gen, path: str | Path, *, n: int = 5,
                seed: int = 0, room_size: Sequence[float] | None = None,
                titles: Sequence[str] | None = None, prior: str = "fitted") -> Path:
    """PNG with one row per graph and ``n`` sampled layouts per row (top-down)."""
    from ..render.plot import plot_layout

    if not graphs:
        raise InputError("graph_sheet: give at least one scene graph")
    import textwrap

    fig, axes = _figure(len(graphs), n, 3.4)
    for r, graph in enumerate(graphs):
        layouts = gen.sample(graph, n, seed + r, prior=prior, room_size=room_size)
        for c, lay in enumerate(layouts):
            plot_layout(lay, ax=axes[r, c], title=f"graph {r + 1}, sample {c}",
                        legend=c == n - 1)
    if titles:
        lines = [textwrap.shorten(f"graph {r + 1}: {t}", 160) for r, t in enumerate(titles)]
        fig.suptitle("\n".join(lines), fontsize=8, ha="left", x=0.01)
    fig.tight_layout()
    return _save(fig, path)


# ------------------------------------------------------------------------------- heatmaps
@dataclass(frozen=True)
class Heatmaps:
    """Object centres over many samples.

    Members:
        centers: (S, O, 2) float32 xy centres in metres.
        room_size: the room (metres) all samples were decoded for.
        labels: O object names.
        seconds: wall time of sampling + decoding.
    """

    centers: np.ndarray
    room_size: tuple[float, float, float]
    labels: tuple[str, ...]
    seconds: float


@torch.no_grad()
def center_heatmaps(graph: SceneGraph, gen, *, n: int = 20000, seed: int = 0,
                    room_size: Sequence[float] | None = None, batch_size: int = 2500,
                    prior: str = "fitted", precision: str | None = "bfloat16") -> Heatmaps:
    """Decode ``n`` prior samples of ``graph`` in batches and collect the object centres.

    ``precision`` ("float32" / "bfloat16", None: the generator's own) is used for these passes
    only (on a shallow copy; the caller's generator is not changed). bfloat16 is the default:
    on the shipped checkpoint it moved centres by 5 mm (median; 95th percentile 1.7 cm) against
    float32, far below a heatmap bin; 20,000 samples took 20 s of CPU instead of 28 s
    (``python -m bench.heatmap``, settling included). Boxes get ``sample``'s post-processing
    except its relation repair (:mod:`pipeline.post.repair`, a per-layout loop of about 1.5 ms):
    a heatmap shows where the decoder puts objects.
    """
    import copy

    from ..generator.model import fit_boxes_to_room, sanitize_boxes
    from ..post.settle import settle_supported_objects, support_edges

    if precision is not None and precision != gen.precision:
        if precision not in ("float32", "bfloat16"):
            raise InputError(f"heatmap: precision must be 'float32' or 'bfloat16', got {precision!r}")
        gen = copy.copy(gen)
        gen.precision = precision

    if not isinstance(n, int) or n < 1:
        raise InputError(f"heatmap: -n must be a positive integer, got {n!r}")
    if not isinstance(batch_size, int) or batch_size < 1:
        raise InputError(f"heatmap: batch_size must be a positive integer, got {batch_size!r}")
    size = tuple(float(v) for v in room_size) if room_size is not None else default_room_size(gen)
    t0 = time.perf_counter()
    o = graph.num_objects
    z = gen.prior_sample(graph, n, seed, prior=prior)  # (n, O, 64)
    centers = np.empty((n, o, 2), np.float32)
    min_side = gen.model.cfg.min_box_side
    settle = bool(getattr(gen, "settle_supports", False)) and bool(support_edges(graph))
    for start in range(0, n, batch_size):
        m = min(batch_size, n - start)
        boxes, logp, batch = gen.decode_batch([graph] * m, z[start:start + m], [size] * m)
        obj = batch.object_mask
        b = boxes[obj].cpu().numpy().astype(np.float64)  # (m * O, 6) normalized
        bins = logp[obj].argmax(-1).cpu().numpy()         # (m * O,)
        # the post-processing of LayoutGenerator.to_layout, vectorised where it can be
        b = fit_boxes_to_room(denormalize_boxes(sanitize_boxes(b, min_side), size), bins, size)
        b = clip_boxes_to_room(b, bins, size)  # supports inside first, then settle onto them
        if settle:  # per sample: a few support edges each
            b = b.reshape(m, o, 6)
            bins_s = bins.reshape(m, o)
            b = np.concatenate([settle_supported_objects(b[k], bins_s[k], graph)
                                for k in range(m)])
            b = clip_boxes_to_room(b, bins, size)
        centers[start:start + m] = ((b[:, :2] + b[:, 3:5]) / 2).reshape(m, o, 2)
    return Heatmaps(centers, size, tuple(object_labels(graph)), time.perf_counter() - t0)


def save_heatmaps(maps: Heatmaps, path: str | Path, *, bins: int = 64,
                  title: str | None = None) -> Path:
    """PNG: one panel per object (log-density of its centre) and one of all objects."""
    import matplotlib
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    cmap = matplotlib.colormaps["magma"].with_extremes(bad="black", under="black")

    o = maps.centers.shape[1]
    cols = min(4, o + 1)
    rows = math.ceil((o + 1) / cols)
    fig, axes = _figure(rows, cols, 2.8)
    x, y, _ = maps.room_size
    rng = [[0, x], [0, y]]
    for k in range(rows * cols):
        ax = axes.flat[k]
        if k > o:
            ax.set_axis_off()
            continue
        pts = maps.centers.reshape(-1, 2) if k == o else maps.centers[:, k]
        hist, _, _ = np.histogram2d(pts[:, 0], pts[:, 1], bins=bins, range=rng)
        hist = np.ma.masked_equal(hist, 0)
        ax.imshow(hist.T, origin="lower", extent=(0, x, 0, y), cmap=cmap,
                  norm=LogNorm(vmin=1, vmax=max(2.0, hist.max())), interpolation="nearest")
        ax.set_facecolor("black")
        ax.add_patch(Rectangle((0, 0), x, y, fill=False, lw=1.2, color="w"))
        ax.set_title("all objects" if k == o else maps.labels[k], fontsize=9)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
    fig.suptitle(title or f"object centres over {len(maps.centers):,} samples "
                          f"({x:.1f} x {y:.1f} m room; camera wall at y = 0)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


# ------------------------------------------------------------------------- latent pictures
def interpolation_strip(graph: SceneGraph, gen, path: str | Path, *, steps: int = 7,
                        seed: int = 0, room_size: Sequence[float] | None = None,
                        prior: str = "fitted") -> tuple[Path, list[Layout]]:
    """Top-down strip of layouts decoded along z_a -> z_b (two prior draws of ``seed``)."""
    from ..render.plot import plot_layout

    size = tuple(room_size) if room_size is not None else default_room_size(gen)
    z = gen.prior_sample(graph, 2, seed, prior=prior)
    layouts = gen.interpolate(graph, z[0], z[1], steps, room_size=size)
    fig, axes = _figure(1, steps, 2.6)
    for k, lay in enumerate(layouts):
        plot_layout(lay, ax=axes[0, k], title=f"t = {k / (steps - 1):.2f}", legend=k == steps - 1)
    fig.suptitle("latent interpolation between two prior samples", fontsize=10)
    fig.tight_layout()
    return _save(fig, path), layouts


@torch.no_grad()
def sweep_layouts(graph: SceneGraph, gen, *, obj: int, dim: int, steps: int = 7, seed: int = 0,
                  span: float = 3.0, room_size: Sequence[float] | None = None,
                  prior: str = "fitted") -> list[Layout]:
    """Layouts with ``z[obj, dim]`` swept over mean +- span * std of the fitted prior."""
    o, d = graph.num_objects, gen.latent_dim
    if not 0 <= obj < o:
        raise InputError(f"sweep: --object {obj} is out of range; the graph has objects 0..{o - 1}")
    if not 0 <= dim < d:
        raise InputError(f"sweep: --dims value {dim} is out of range; use 0..{d - 1}")
    size = tuple(room_size) if room_size is not None else default_room_size(gen)
    base = gen.prior_sample(graph, 1, seed, prior=prior)[0]  # (O, 64)
    mean = float(gen.prior_mean[dim])
    std = float(gen.prior_cov[dim, dim].clamp(min=1e-12).sqrt())
    values = mean + std * torch.linspace(-span, span, steps, dtype=torch.float64)
    z = base[None].repeat(steps, 1, 1)
    z[:, obj, dim] = values.to(z.dtype)
    return gen.sample_batch([graph] * steps, z, [size] * steps)


def active_dims(gen, k: int = 2) -> list[int]:
    """The ``k`` latent dimensions with the largest fitted-prior standard deviation.

    A VAE leaves most dimensions unused (their encoder means barely vary, so the fitted prior
    is narrow there and sweeping them changes nothing); these are the ones it uses. The
    paper's dimensions 11 and 62 belong to the authors' training run, not to ours.
    """
    sd = gen.prior_cov.diagonal().clamp(min=0).sqrt()
    return [int(i) for i in torch.argsort(sd, descending=True)[:k]]


def dimension_sweep(graph: SceneGraph, gen, path: str | Path, *, obj: int | None = None,
                    dims: Sequence[int] | None = None, steps: int = 7, seed: int = 0,
                    room_size: Sequence[float] | None = None, prior: str = "fitted") -> Path:
    """PNG: one row per latent dimension of object ``obj`` (default: the first bed), for the
    given ``dims`` or, by default, the two most active ones (:func:`active_dims`)."""
    from ..render.plot import plot_layout

    dims = list(dims) if dims is not None else active_dims(gen, 2)

    if obj is None:
        beds = [i for i, o in enumerate(graph.objects) if o.cls.endswith("_bed")]
        obj = beds[0] if beds else 0
    labels = object_labels(graph)
    fig, axes = _figure(len(dims), steps, 2.4)
    for r, dim in enumerate(dims):
        layouts = sweep_layouts(graph, gen, obj=obj, dim=dim, steps=steps, seed=seed,
                                room_size=room_size, prior=prior)
        for k, lay in enumerate(layouts):
            t = -3 + 6 * k / (steps - 1)
            plot_layout(lay, ax=axes[r, k], title=f"dim {dim}: {t:+.1f} sd", legend=k == steps - 1)
    fig.suptitle(f"sweeping latent dimensions of {labels[obj]} (object {obj})", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


# ------------------------------------------------------------------------------------ RGB
def render_rgb_image(layout: Layout, path: str | Path, *, resolution: int = 256,
                     spp: int = 128, seed: int = 0, camera=None) -> tuple[Path, np.ndarray]:
    """Path-trace the layout (Mitsuba XML export) and save an sRGB PNG.

    The linear image is exposed so that its 90th-percentile luminance maps to 0.8 (a fixed
    rule, so equal scenes give equal pictures; the light itself may clip). Returns the path and the (H, W, 3) linear image.
    """
    import shutil
    import tempfile

    import matplotlib.image

    from .export import ExportSettings, layout_to_mitsuba_xml, render_rgb, to_srgb8

    work = Path(tempfile.mkdtemp(prefix="sln-rgb-"))
    try:
        xml = layout_to_mitsuba_xml(layout, work / "scene.xml", camera=camera,
                                    resolution=resolution, settings=ExportSettings(spp=spp))
        image = render_rgb(xml, spp=spp, seed=seed)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    lum = image @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    exposure = 0.8 / max(float(np.percentile(lum, 90)), 1e-6)
    path = Path(path)
    with atomic_file(path) as tmp:
        matplotlib.image.imsave(tmp, to_srgb8(image, exposure), format="png")
    return path, image
