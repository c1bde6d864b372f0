"""Training of 3D-SLN and the GCN ablation, and validation.

The checkpoint format (save, load) is :mod:`.checkpoint`; the latent priors :mod:`.prior`.

Every time a training room is fetched, a fresh scene graph is drawn from its ground-truth layout
(:func:`pipeline.data.relations.sample_training_graph`: every "on" pair, one random partner per
object, random attributes from the training split's cut-offs), exactly as the paper's data
augmentation. The loss is ``L1(box) + NLL(angle) + kl_weight * KL`` over object nodes (the room
node is conditioning only, see :mod:`pipeline.generator.model`), optimized with Adam.

Randomness is stateless per iteration: iteration ``k`` draws its rooms, graphs and latent noise
from generators seeded with ``(seed, k)``, so a run resumed from a state file continues exactly as
the uninterrupted run would have.

Learning rate: linear warm-up over ``warmup_iters``, then cosine decay from ``lr`` to
``lr * lr_min_fraction`` over the run's *progress*, the larger of ``iteration / iters`` and
``elapsed / max_minutes`` (so a wall-time-limited run still ends at the low learning rate).
The KL weight ramps from 0 to ``kl_weight`` over the first ``kl_warmup_fraction`` of the same
progress (against posterior collapse).

Files written:

* the **checkpoint** (``out``, e.g. ``scenes/checkpoints/sln.pt``): weights (float16 by default
  for a small file; loaded back as float32), ``model_kwargs``, the vocabulary, attribute
  cut-offs, the training room sizes (for drawing a room size at sampling time), the fitted
  prior (mean and full covariance of the encoder means over training rooms), the git commit,
  iterations, wall time, validation accuracy and the training settings. Loaded by
  :meth:`pipeline.generator.sampling.LayoutGenerator.load`.
* the **state** (``state``, default ``runs/<name>.state.pt``): float32 weights, optimizer state,
  iteration and elapsed time; ``--resume`` takes it.
"""
from __future__ import annotations

import datetime as _dt
import math
import subprocess
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from ..graph import vocab
from ..errors import InputError
from ..data.layout import Layout
from ..resources import WORK_ROOT
from .checkpoint import CHECKPOINT_FORMAT, atomic_save, load_checkpoint_file, model_from_checkpoint
from .model import GeometryWeights, GraphBatch, LayoutModel, SLNConfig, collate
from .box_losses import PRIOR_LATENTS
from .prior import autocast
from .validation import ValidationResult, validate, validation_graphs

STATE_FORMAT = "sln-train-state/1"
REPO_ROOT = WORK_ROOT  # git commit lookup; default folder of training states (runs/)
MAX_STORED_ROOM_SIZES = 4096
PRECISIONS = ("float32", "bfloat16")


@dataclass
class TrainSettings:
    """Settings of one training run (stored in the checkpoint).

    Members:
        model: ``"sln"`` or ``"gcn"``.
        iters: number of optimizer steps (the run may stop earlier at ``max_minutes``).
        batch_size: rooms per step (128 in the paper).
        lr: peak Adam learning rate (the paper uses 1e-4 for far longer runs).
        lr_min_fraction: final learning rate as a fraction of ``lr`` (cosine decay).
        warmup_iters: linear warm-up steps.
        kl_weight: weight of the KL term (0.1).
        kl_warmup_fraction: the KL weight ramps linearly from 0 to ``kl_weight`` over this
            fraction of the run's progress (0: constant). Without it the posterior collapses in
            the first few hundred steps (KL ~0.001 nats per object: the decoder ignores z and the
            samples lose their diversity); the authors' code has a similar schedule
            (``KL_linear_decay``).
        seed: seeds everything (weights, rooms per step, graphs, latent noise).
        max_minutes: wall-time limit of the run (None: no limit); counts resumed time too.
        val_every: validate every this many steps (0: only at the end).
        val_graphs: validation rooms used for the accuracy (one graph and one sample each).
        save_every_minutes: write checkpoint and state this often.
        fit_rooms: training rooms whose encoder means give the fitted prior (at the end;
            periodic checkpoints use an eighth of them).
        partners_per_object: random partner relations per object in training graphs.
        precision: ``"float32"`` or ``"bfloat16"`` (autocast of the graph convolutions; about
            twice as fast on CPUs with AMX / AVX512-BF16; the heads stay float32).
        weights_dtype: dtype of the weights in the checkpoint file (``"float16"`` or
            ``"float32"``).
        val_seed: seeds the validation graphs and noise (fixed across runs so they compare).
        model_kwargs: overrides of :class:`~pipeline.model.SLNConfig` fields (None: the paper's
            sizes; tests use a narrow network).
        box_coding: :attr:`pipeline.generator.model.SLNConfig.box_coding` (``"metric"``: sizes in metres
            per class, independent of the room; ``"room"``: the paper's room-normalized boxes).
        subgraph_fraction: share of training rooms cut down to a random subset of 2..O of their
            objects (objects that stand on a kept object's support keep it), so sparse user
            graphs ("a bed and a night stand") are in the training distribution.
        dense_fraction: share of training graphs that relate every pair (as ``sln relations``
            and the exemplar path produce them); the others take 1..``max_partners`` random
            partners per object (1 with probability 1/2).
        max_partners: most random partners per object in the non-dense graphs.
        neighbour_fraction: share of training graphs written about neighbours, as people
            write them (:func:`pipeline.data.relations.sample_neighbour_graph`: each object
            related to one of its two nearest partners) instead of random partners; drawn
            before ``dense_fraction``.
        free_bits: nats per latent dimension below which the KL term stops pushing (0: off).
        geometry_weight: weight of the differentiable relation, non-penetration, in-room,
            size-range and floor hinges (:class:`pipeline.generator.model.GeometryWeights`; 0: off).
        geometry_prior_samples: apply those hinges also to a decode of a prior sample.
        prior_latents: that prior sample's latents, ``"normal"`` (z ~ N(0, I)) or
            ``"aggregate"`` (the step's posterior latents shuffled among the batch's objects;
            :attr:`pipeline.generator.box_losses.GeometryWeights.prior_latents`); the
            diversity term's second sample too.
        contact_weight: factor on the touching / on / inside / surrounding hinges within the
            relation term (:attr:`pipeline.generator.box_losses.GeometryWeights.contact`);
            4 lifted raw "on" accuracy from 15 % to 39 % in a short ablation (docs/model.md).
        collision_factor: factor on the non-penetration hinge (its weight is
            ``geometry_weight * collision_factor``).
        unrelated_collision_factor, unrelated_clearance: factor on the non-penetration hinge
            of pairs the graph does not relate, and the plan clearance (metres) they must keep
            (:attr:`pipeline.generator.box_losses.GeometryWeights.unrelated`).
        prior_posterior_variance: the fitted prior adds the mean posterior variance to the
            covariance of the encoder means (see :func:`fit_prior`); False: the authors' prior.
        diversity_weight, diversity_margin: the mode-seeking term on pairs of prior samples
            (:attr:`pipeline.generator.box_losses.GeometryWeights.diversity`; 0: off).
        relative_weight: weight of the relative placement term on the posterior decode
            (:attr:`pipeline.generator.box_losses.GeometryWeights.relative`; 0: off; needs
            ``geometry_weight`` > 0, which switches the plausibility terms on).
        ceiling_weight: weight of the term holding hanging lamps' tops at the ceiling
            (:attr:`pipeline.generator.box_losses.GeometryWeights.ceiling`; 0: off; needs
            ``geometry_weight`` > 0).
        wall_weight: weight of the term holding wall furniture's back at the wall
            (:attr:`pipeline.generator.box_losses.GeometryWeights.wall`; 0: off; needs
            ``geometry_weight`` > 0).
        wall_reach: metres; on prior decodes the wall term pulls only furniture already
            this close to its wall (:attr:`pipeline.generator.box_losses.GeometryWeights.wall_reach`;
            0: all of it).
        variety_rooms: extra training rooms drawn with the generator's ``variety`` on (a rug
            under the whole bed or at its foot, a plant flush beside furniture:
            :func:`pipeline.data.dataset.load_variety_rooms`), added to the training rooms so
            relation and class pairs users write but the default rules never make are in
            distribution; 0: none.
    """

    model: str = "sln"
    iters: int = 20000
    batch_size: int = 128
    lr: float = 1e-4
    lr_min_fraction: float = 0.05
    warmup_iters: int = 100
    kl_weight: float = 0.1
    kl_warmup_fraction: float = 0.3
    seed: int = 0
    max_minutes: float | None = None
    val_every: int = 250
    val_graphs: int = 300
    save_every_minutes: float = 5.0
    fit_rooms: int = 8000
    partners_per_object: int = 1
    precision: str = "float32"
    weights_dtype: str = "float16"
    val_seed: int = 20200601
    model_kwargs: dict | None = None
    box_coding: str = "metric"
    subgraph_fraction: float = 0.5
    dense_fraction: float = 0.15
    max_partners: int = 3
    neighbour_fraction: float = 0.0
    free_bits: float = 0.05
    geometry_weight: float = 1.0
    geometry_prior_samples: bool = True
    prior_latents: str = "normal"
    contact_weight: float = 4.0
    collision_factor: float = 1.0
    unrelated_collision_factor: float = 1.0
    unrelated_clearance: float = 0.0
    prior_posterior_variance: bool = True
    diversity_weight: float = 0.0
    diversity_margin: float = 0.15
    relative_weight: float = 0.0
    ceiling_weight: float = 0.0
    wall_weight: float = 0.0
    wall_reach: float = 0.0
    variety_rooms: int = 0

    def __post_init__(self):
        for name in ("subgraph_fraction", "dense_fraction", "neighbour_fraction"):
            v = getattr(self, name)
            if not 0 <= v <= 1:
                raise InputError(f"--{name.replace('_', '-')}: must be in 0..1, got {v!r}")
        if not isinstance(self.max_partners, int) or self.max_partners < 1:
            raise InputError(f"--max-partners: must be a positive integer, got {self.max_partners!r}")
        if not (self.free_bits >= 0 and math.isfinite(self.free_bits)):
            raise InputError(f"--free-bits: must be a number >= 0, got {self.free_bits!r}")
        for name in ("contact_weight", "collision_factor", "unrelated_collision_factor",
                     "unrelated_clearance", "diversity_weight", "diversity_margin",
                     "relative_weight", "ceiling_weight", "wall_weight", "wall_reach"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0:
                raise InputError(f"--{name.replace('_', '-')}: must be a number >= 0, got {v!r}")
        if isinstance(self.variety_rooms, bool) or not isinstance(self.variety_rooms, int) \
                or self.variety_rooms < 0:
            raise InputError(f"--variety-rooms: must be an integer >= 0, got "
                             f"{self.variety_rooms!r}")
        if self.prior_latents not in PRIOR_LATENTS:
            raise InputError(f"--prior-latents: one of {', '.join(PRIOR_LATENTS)}, got "
                             f"{self.prior_latents!r}")
        if not (self.geometry_weight >= 0 and math.isfinite(self.geometry_weight)):
            raise InputError(f"--geometry-weight: must be a number >= 0, got {self.geometry_weight!r}")
        if self.relative_weight > 0 and self.geometry_weight == 0:
            raise InputError("--relative-weight: needs the plausibility terms on; pass "
                             "--geometry-weight > 0 or --relative-weight 0")
        if self.ceiling_weight > 0 and self.geometry_weight == 0:
            raise InputError("--ceiling-weight: needs the plausibility terms on; pass "
                             "--geometry-weight > 0 or --ceiling-weight 0")
        if self.wall_weight > 0 and self.geometry_weight == 0:
            raise InputError("--wall-weight: needs the plausibility terms on; pass "
                             "--geometry-weight > 0 or --wall-weight 0")
        if self.model not in ("sln", "gcn"):
            raise InputError(f"--model: unknown model {self.model!r}; use 'sln' or 'gcn'")
        pair_layers = (self.model_kwargs or {}).get("pair_layers", 0)
        if isinstance(pair_layers, bool) or not isinstance(pair_layers, int) or pair_layers < 0:
            raise InputError(f"--pair-layers: must be an integer >= 0, got {pair_layers!r}")
        if pair_layers and self.box_coding != "metric":
            raise InputError(f"--pair-layers: the pair layers compare boxes in metres and need "
                             f"--box-coding metric, got --box-coding {self.box_coding}")
        for name in ("iters", "batch_size", "fit_rooms"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise InputError(f"--{name.replace('_', '-')}: must be a positive integer, got {v!r}")
        if not (self.kl_weight >= 0 and math.isfinite(self.kl_weight)):
            raise InputError(f"--kl-weight: must be a number >= 0, got {self.kl_weight!r}")
        if not 0 <= self.kl_warmup_fraction <= 1:
            raise InputError(f"--kl-warmup: must be in 0..1, got {self.kl_warmup_fraction!r}")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise InputError(f"--lr: must be a positive number, got {self.lr!r}")
        if self.max_minutes is not None and not self.max_minutes > 0:
            raise InputError(f"--max-minutes: must be positive, got {self.max_minutes!r}")
        if self.precision not in PRECISIONS:
            raise InputError(f"--precision: unknown {self.precision!r}; use one of {PRECISIONS}")
        if self.weights_dtype not in ("float16", "float32"):
            raise InputError(f"weights_dtype: use 'float16' or 'float32', got {self.weights_dtype!r}")


@dataclass(frozen=True)
class TrainResult:
    """What :func:`train` did. ``history``: one dict per validation."""

    checkpoint_path: Path
    state_path: Path
    iterations: int
    wall_time_s: float
    validation: ValidationResult
    history: tuple[dict, ...] = field(default_factory=tuple)


# ----------------------------------------------------------------------------------- data
def training_batch(
    layouts: Sequence[Layout], indices: Sequence[int], rng: np.random.Generator, *,
    cutoffs=None, partners_per_object: int = 1, device="cpu", subgraph_fraction: float = 0.0,
    dense_fraction: float = 0.0, max_partners: int = 1, neighbour_fraction: float = 0.0,
) -> GraphBatch:
    """Draw a fresh training graph for each chosen layout and collate them with their boxes.

    With ``subgraph_fraction`` / ``dense_fraction`` / ``max_partners`` > 1 /
    ``neighbour_fraction`` (see :class:`TrainSettings`) rooms are cut to random subsets and
    graphs vary in density and in whom they relate; with the defaults this is the paper's
    sampling (``partners_per_object`` partners each).
    """
    from ..data import relations

    chosen, graphs = [], []
    for i in indices:
        lay = layouts[int(i)]
        if subgraph_fraction > 0 and lay.num_objects > 2 and rng.random() < subgraph_fraction:
            lay = relations.random_sub_layout(lay, rng)
        if neighbour_fraction > 0 and rng.random() < neighbour_fraction:
            chosen.append(lay)
            graphs.append(relations.sample_neighbour_graph(lay, rng, cutoffs=cutoffs))
            continue
        k = partners_per_object
        if dense_fraction > 0 and rng.random() < dense_fraction:
            k = max(1, lay.num_objects - 1)
        elif max_partners > 1:
            k = 1 if rng.random() < 0.5 else int(rng.integers(2, max_partners + 1))
        chosen.append(lay)
        graphs.append(relations.sample_training_graph(lay, rng, partners_per_object=k,
                                                      cutoffs=cutoffs))
    return collate(graphs, [lay.room_size for lay in chosen], chosen, device=device)


@torch.no_grad()
def fit_prior(model: LayoutModel, layouts: Sequence[Layout], n_rooms: int, seed: int, *,
              cutoffs=None, partners_per_object: int = 1, precision: str = "float32",
              device="cpu", batch_size: int = 256, posterior_variance: bool = False) -> dict:
    """Mean (64,) and full covariance (64, 64) of the encoder means over training rooms.

    With ``posterior_variance`` the covariance also gets the mean posterior variance on its
    diagonal: the moment-matched Gaussian of the aggregate posterior (the mixture of the
    posteriors of all training objects), not only of their means. The authors' prior (the
    means only) is narrower than what the decoder saw in training, which shrinks the samples'
    diversity.

    For a GCN (no encoder) the "fitted" prior is the point mass at zero noise: the
    deterministic GCN (see :mod:`pipeline.model`).
    """
    d = model.cfg.latent_dim
    if not model.has_encoder:
        return {"mean": torch.zeros(d), "cov": torch.zeros(d, d), "num_rooms": 0,
                "num_objects": 0, "note": "GCN: point mass at zero noise (deterministic GCN)"}
    rng = np.random.default_rng(seed)
    n = min(n_rooms, len(layouts))
    idx = rng.choice(len(layouts), size=n, replace=False)
    was_training = model.training
    model.eval()
    mus, variances = [], []
    try:
        for start in range(0, n, batch_size):
            batch = training_batch(layouts, idx[start:start + batch_size], rng, cutoffs=cutoffs,
                                   partners_per_object=partners_per_object, device=device)
            with autocast(precision, device):
                mu, logvar = model.encode(batch)
            mus.append(mu.float()[batch.object_mask].cpu().double())
            variances.append(logvar.float()[batch.object_mask].exp().cpu().double())
    finally:
        model.train(was_training)
    mu = torch.cat(mus)  # (M, 64)
    mean = mu.mean(0)
    cov = torch.cov(mu.T)
    note = "encoder means over training rooms"
    if posterior_variance:
        cov = cov + torch.diag(torch.cat(variances).mean(0))
        note = "aggregate posterior over training rooms (covariance of the means + mean variance)"
    return {"mean": mean.float(), "cov": cov.float(), "num_rooms": int(n),
            "num_objects": int(mu.shape[0]), "note": note}


# ---------------------------------------------------------------------------- checkpoints
def git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True,
                             text=True, timeout=10)
        return out.stdout.strip() or None if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def git_tree_changed() -> bool | None:
    """Whether tracked files differ from ``HEAD`` (then :func:`git_commit` alone does not name
    the code that ran); None outside a git checkout."""
    try:
        out = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                             cwd=REPO_ROOT, capture_output=True, text=True, timeout=10)
        return bool(out.stdout.strip()) if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def room_size_table(layouts: Sequence[Layout], seed: int = 0) -> torch.Tensor:
    """(K, 3) room sizes of (up to 4096 randomly chosen) training rooms, float32."""
    sizes = np.array([lay.room_size for lay in layouts], np.float32).reshape(-1, 3)
    if len(sizes) > MAX_STORED_ROOM_SIZES:
        sizes = sizes[np.random.default_rng(seed).choice(len(sizes), MAX_STORED_ROOM_SIZES,
                                                         replace=False)]
    return torch.from_numpy(sizes)


def build_checkpoint(model: LayoutModel, *, prior: dict, room_sizes: torch.Tensor, cutoffs=None,
                     iterations: int = 0, wall_time_s: float = 0.0, validation: dict | None = None,
                     settings: TrainSettings | None = None, history: Sequence[dict] = (),
                     weights_dtype: str = "float16", size_ranges: dict | None = None,
                     command: str | None = None, parent: dict | None = None) -> dict:
    """The self-describing checkpoint dict (everything :class:`LayoutGenerator` needs).

    ``parent``: for a run started from another checkpoint's weights (``init_from``), that
    checkpoint's path, commit, command, iterations and wall time (:func:`_parent_record`).
    """
    dt = getattr(torch, weights_dtype)
    state = {k: (v.detach().to("cpu", dt) if v.is_floating_point() else v.detach().cpu())
             for k, v in model.state_dict().items()}
    sizes = room_sizes.float()
    return {
        "format": CHECKPOINT_FORMAT,
        "kind": model.cfg.kind,
        "model_kwargs": model.cfg.to_dict(),
        "state_dict": state,
        "vocabulary": vocab.vocabulary_dict(),
        "attribute_cutoffs": None if cutoffs is None else cutoffs.to_json(),
        "room_sizes": sizes,
        "room_size_stats": {"mean": sizes.mean(0).tolist(), "std": sizes.std(0).tolist(),
                            "min": sizes.min(0).values.tolist(), "max": sizes.max(0).values.tolist()},
        "prior": prior,
        "git_commit": git_commit(),
        "git_tree_changed": git_tree_changed(),
        "iterations": int(iterations),
        "wall_time_s": float(wall_time_s),
        "validation": validation,
        "history": list(history),
        "train_settings": None if settings is None else asdict(settings),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "torch_version": str(torch.__version__),
        "size_ranges": size_ranges,
        "command": command,
        "parent": parent,
    }


def _grown_model(model: LayoutModel, overrides: dict, source) -> LayoutModel:
    """``model`` with architecture additions of ``overrides`` (``pair_layers``, more than the
    checkpoint has): the new layers start at their initialization (the pair layers' output at
    zero, so the grown model decodes exactly as ``model``), every other weight is kept. Other
    overrides must match the checkpoint's configuration."""
    cfg = model.cfg.to_dict()
    changed = {k: v for k, v in overrides.items() if cfg.get(k) != v}
    if not changed:
        return model
    if set(changed) != {"pair_layers"} or changed["pair_layers"] < model.cfg.pair_layers:
        raise InputError(f"--init-from {source}: the checkpoint's model differs in "
                         f"{sorted(changed)}; only more --pair-layers can be added to it")
    grown = LayoutModel(SLNConfig(**{**cfg, **changed}))
    missing, unexpected = grown.load_state_dict(model.state_dict(), strict=False)
    new_layers = [k for k in grown.state_dict() if k not in model.state_dict()]
    assert not unexpected and sorted(missing) == sorted(new_layers), (missing, unexpected)
    return grown


def _parent_record(path, ckpt: dict) -> dict:
    """What a checkpoint started from ``ckpt`` (loaded from ``path``) records of it, its own
    parent included, so that the whole training history (commands, time) stays readable."""
    return {"path": str(path), "git_commit": ckpt.get("git_commit"),
            "command": ckpt.get("command"), "iterations": ckpt.get("iterations"),
            "wall_time_s": ckpt.get("wall_time_s"), "created": ckpt.get("created"),
            "train_settings": ckpt.get("train_settings"), "parent": ckpt.get("parent")}


# ---------------------------------------------------------------------------------- train
def run_progress(settings: TrainSettings, iteration: int, elapsed_s: float) -> float:
    """0..1: the larger of the iteration and (with ``max_minutes``) the wall-time fractions."""
    progress = iteration / settings.iters
    if settings.max_minutes:
        progress = max(progress, elapsed_s / (60 * settings.max_minutes))
    return min(1.0, progress)


def kl_weight(settings: TrainSettings, iteration: int, elapsed_s: float) -> float:
    """The KL weight, ramped up over ``kl_warmup_fraction`` of the run."""
    if settings.kl_warmup_fraction <= 0:
        return settings.kl_weight
    ramp = run_progress(settings, iteration, elapsed_s) / settings.kl_warmup_fraction
    return settings.kl_weight * min(1.0, ramp)


def geometry_weights(settings: TrainSettings) -> GeometryWeights:
    """The plausibility terms' weights of a run (:class:`GeometryWeights`)."""
    w = settings.geometry_weight
    return GeometryWeights(relation=w, collision=w * settings.collision_factor, room=w, size=w,
                           floor=w, prior_samples=settings.geometry_prior_samples,
                           prior_latents=settings.prior_latents,
                           contact=settings.contact_weight, diversity=settings.diversity_weight,
                           diversity_margin=settings.diversity_margin,
                           unrelated=settings.unrelated_collision_factor,
                           unrelated_clearance=settings.unrelated_clearance,
                           relative=settings.relative_weight, ceiling=settings.ceiling_weight,
                           wall=settings.wall_weight, wall_reach=settings.wall_reach)


def learning_rate(settings: TrainSettings, iteration: int, elapsed_s: float) -> float:
    """Warm-up then cosine decay over the run's progress (see the module docstring)."""
    warm = min(1.0, (iteration + 1) / max(1, settings.warmup_iters))
    progress = run_progress(settings, iteration, elapsed_s)
    lo = settings.lr * settings.lr_min_fraction
    return warm * (lo + (settings.lr - lo) * 0.5 * (1 + math.cos(math.pi * progress)))


def train(
    settings: TrainSettings,
    *,
    out: str | Path,
    state: str | Path | None = None,
    resume: str | Path | None = None,
    init_from: str | Path | None = None,
    device: str = "cpu",
    train_layouts: Sequence[Layout] | None = None,
    val_layouts: Sequence[Layout] | None = None,
    cutoffs=None,
    progress: bool = True,
    log=None,
    stop_after: int | None = None,
    command: str | None = None,
) -> TrainResult:
    """Train a model and write its checkpoint (``out``) and resumable state (``state``).

    Args:
        settings: :class:`TrainSettings`.
        out: checkpoint path. state: state path (default ``runs/<out stem>.state.pt``).
        resume: a state file to continue from (its settings' model must match).
        init_from: a checkpoint whose weights the run starts from (a new optimizer and schedule:
            continued training on new data or with new loss weights); its model kind and box
            coding must match ``settings``. The size statistics are re-measured on
            ``train_layouts``, and the new checkpoint records the parent's command and time.
        device: torch device string, chosen by the caller (the CLI's ``--device``).
        train_layouts, val_layouts, cutoffs: data (default: the dataset's train and val splits
            and the training split's attribute cut-offs).
        progress: show a tqdm bar. log: optional callable(str) for progress lines.
        stop_after: pause after this iteration (state saved, schedule unchanged), as if the run
            had been interrupted; ``resume`` continues it.
        command: the command line that started the run (recorded in the checkpoint).
    """
    from tqdm import tqdm

    out = Path(out)
    state = Path(state) if state is not None else REPO_ROOT / "runs" / f"{out.stem}.state.pt"
    if train_layouts is None or val_layouts is None or cutoffs is None:
        from ..data import dataset

        if train_layouts is None:
            train_layouts = dataset.load_split("train")
        if val_layouts is None:
            val_layouts = dataset.load_split("val")
        if cutoffs is None:
            cutoffs = dataset.attribute_cutoffs()
    if not train_layouts or not val_layouts:
        raise InputError("train: the training and validation sets must not be empty")
    if settings.variety_rooms:
        from ..data import dataset

        train_layouts = [*train_layouts, *dataset.load_variety_rooms(settings.variety_rooms)]

    torch.manual_seed(settings.seed)
    model = LayoutModel(SLNConfig(**{"box_coding": settings.box_coding,
                                     **(settings.model_kwargs or {}), "kind": settings.model}))
    from ..data.sizes import class_size_ranges, size_range_arrays

    size_ranges = class_size_ranges(train_layouts)
    if model.metric:
        model.set_size_statistics(*size_range_arrays(size_ranges))
    model = model.to(device)
    geometry = geometry_weights(settings)
    opt = torch.optim.Adam(model.parameters(), lr=settings.lr)
    start_iter, elapsed0, history = 0, 0.0, []
    parent = None
    if init_from is not None and resume is None:
        start = load_checkpoint_file(init_from, what="--init-from checkpoint")
        model = _grown_model(model_from_checkpoint(start, source=str(init_from)),
                             settings.model_kwargs or {}, init_from)
        if model.cfg.kind != settings.model or model.cfg.box_coding != settings.box_coding:
            raise InputError(f"--init-from {init_from}: it holds a {model.cfg.kind!r} model with "
                             f"{model.cfg.box_coding!r} box coding, not {settings.model!r} / "
                             f"{settings.box_coding!r}; pass the matching --model / --box-coding")
        if model.metric:
            model.set_size_statistics(*size_range_arrays(size_ranges))
        model = model.to(device)
        opt = torch.optim.Adam(model.parameters(), lr=settings.lr)
        parent = _parent_record(init_from, start)
    if resume is not None:
        st = load_checkpoint_file(resume, what="training state")
        if st.get("format") != STATE_FORMAT:
            raise InputError(f"--resume {resume}: not a training state file (expected format "
                             f"{STATE_FORMAT!r}); pass the runs/<name>.state.pt file")
        if st["settings"]["model"] != settings.model:
            raise InputError(f"--resume {resume}: it trains model {st['settings']['model']!r}, "
                             f"not {settings.model!r}; pass the matching --model")
        model = model_from_checkpoint(st["checkpoint"], source=str(resume)).to(device)
        opt = torch.optim.Adam(model.parameters(), lr=settings.lr)
        opt.load_state_dict(st["optimizer"])
        start_iter, elapsed0 = int(st["iteration"]), float(st["elapsed_s"])
        history = list(st.get("history", []))
        parent = st.get("parent")

    val_graphs, val_lay = validation_graphs(val_layouts, settings.val_graphs, settings.val_seed,
                                            cutoffs, settings.partners_per_object)
    sizes = room_size_table(train_layouts, settings.seed)
    t0 = time.perf_counter() - elapsed0
    last_save = time.perf_counter()
    last_val: ValidationResult | None = None
    say = log or (lambda s: None)

    def save(iteration: int, final: bool, validation: ValidationResult | None):
        prior = fit_prior(model, train_layouts, settings.fit_rooms if final else
                          max(1, settings.fit_rooms // 8), settings.seed + 1, cutoffs=cutoffs,
                          partners_per_object=settings.partners_per_object,
                          precision=settings.precision, device=device,
                          posterior_variance=settings.prior_posterior_variance)
        wall = time.perf_counter() - t0
        val = None if validation is None else validation.to_dict()
        ckpt = build_checkpoint(model, prior=prior, room_sizes=sizes, cutoffs=cutoffs,
                                iterations=iteration, wall_time_s=wall, validation=val,
                                settings=settings, history=history,
                                weights_dtype=settings.weights_dtype, size_ranges=size_ranges,
                                command=command, parent=parent)
        full = build_checkpoint(model, prior=prior, room_sizes=sizes, cutoffs=cutoffs,
                                iterations=iteration, wall_time_s=wall, validation=val,
                                settings=settings, history=history, weights_dtype="float32",
                                size_ranges=size_ranges, command=command, parent=parent)
        atomic_save({"format": STATE_FORMAT, "checkpoint": full, "optimizer": opt.state_dict(),
                     "iteration": iteration, "elapsed_s": wall, "settings": asdict(settings),
                     "history": history, "parent": parent}, state)
        atomic_save(ckpt, out)
        return prior

    model.train()
    bar = tqdm(total=settings.iters, initial=start_iter, disable=not progress, dynamic_ncols=True,
               desc=settings.model, mininterval=2.0)
    it = start_iter
    stopped_early = False
    paused = False
    while it < settings.iters:
        if stop_after is not None and it >= stop_after:
            paused = True
            break
        elapsed = time.perf_counter() - t0
        if settings.max_minutes and elapsed >= 60 * settings.max_minutes:
            stopped_early = True
            break
        lr = learning_rate(settings, it, elapsed)
        for group in opt.param_groups:
            group["lr"] = lr
        rng = np.random.default_rng([settings.seed, it])
        idx = rng.choice(len(train_layouts), size=min(settings.batch_size, len(train_layouts)),
                         replace=False)
        batch = training_batch(train_layouts, idx, rng, cutoffs=cutoffs,
                               partners_per_object=settings.partners_per_object, device=device,
                               subgraph_fraction=settings.subgraph_fraction,
                               dense_fraction=settings.dense_fraction,
                               max_partners=settings.max_partners,
                               neighbour_fraction=settings.neighbour_fraction)
        gen = torch.Generator(device=device).manual_seed(
            int(np.random.default_rng([settings.seed, it, 1]).integers(2**62)))
        klw = kl_weight(settings, it, elapsed)
        with autocast(settings.precision, device):
            terms = model.loss(batch, klw, generator=gen, free_bits=settings.free_bits,
                               geometry=geometry)
        opt.zero_grad(set_to_none=True)
        terms.total.backward()
        opt.step()
        it += 1
        losses = terms.as_floats()
        if settings.val_every and it % settings.val_every == 0:
            last_val = validate(model, val_graphs, val_lay, prior="normal", seed=settings.val_seed,
                                precision=settings.precision, device=device)
            rec = {"iteration": it, "elapsed_s": round(time.perf_counter() - t0, 1), "lr": lr,
                   "kl_weight": klw,
                   **{k: round(v, 5) for k, v in losses.items()},
                   "val_acc": round(last_val.accuracy, 4),
                   "val_acc_room": round(last_val.accuracy_with_room, 4)}
            history.append(rec)
            say(" ".join(f"{k}={v}" for k, v in rec.items()))
        post = {"box": f"{losses['box']:.4f}", "ang": f"{losses['angle']:.3f}",
                "kl": f"{losses['kl']:.3f}", "lr": f"{lr:.1e}"}
        if "relation" in losses:
            post.update(rel=f"{losses['relation']:.3f}", col=f"{losses['collision']:.3f}")
        if last_val is not None:
            post["val"] = f"{last_val.accuracy:.3f}"
            post["val+room"] = f"{last_val.accuracy_with_room:.3f}"
        bar.set_postfix(post, refresh=False)
        bar.update(1)
        if time.perf_counter() - last_save >= 60 * settings.save_every_minutes:
            save(it, False, last_val)
            last_save = time.perf_counter()
    bar.close()
    if paused:
        save(it, False, last_val)
        v = last_val or ValidationResult(float("nan"), float("nan"), float("nan"), 0, 0, "none")
        return TrainResult(out, state, it, time.perf_counter() - t0, v, tuple(history))
    if stopped_early:
        say(f"stopped at iteration {it}: wall-time limit of {settings.max_minutes} min")

    # Final: fit the prior on more rooms, validate with it (the authors' test-time prior).
    prior = fit_prior(model, train_layouts, settings.fit_rooms, settings.seed + 1, cutoffs=cutoffs,
                      partners_per_object=settings.partners_per_object,
                      precision=settings.precision, device=device,
                      posterior_variance=settings.prior_posterior_variance)
    final_prior = "fitted" if model.has_encoder else "zero"
    val = validate(model, val_graphs, val_lay, prior=final_prior, seed=settings.val_seed,
                   prior_mean=prior["mean"], prior_cov=prior["cov"], precision="float32",
                   device=device)
    history.append({"iteration": it, "final": True, **val.to_dict()})
    say(f"final validation ({final_prior} prior, float32): acc={val.accuracy:.4f} "
        f"acc_with_room={val.accuracy_with_room:.4f} on {val.num_graphs} graphs")
    wall = time.perf_counter() - t0
    ckpt = build_checkpoint(model, prior=prior, room_sizes=sizes, cutoffs=cutoffs, iterations=it,
                            wall_time_s=wall, validation=val.to_dict(), settings=settings,
                            history=history, weights_dtype=settings.weights_dtype,
                            size_ranges=size_ranges, command=command, parent=parent)
    full = build_checkpoint(model, prior=prior, room_sizes=sizes, cutoffs=cutoffs, iterations=it,
                            wall_time_s=wall, validation=val.to_dict(), settings=settings,
                            history=history, weights_dtype="float32", size_ranges=size_ranges,
                            command=command, parent=parent)
    atomic_save({"format": STATE_FORMAT, "checkpoint": full, "optimizer": opt.state_dict(),
                 "iteration": it, "elapsed_s": wall, "settings": asdict(settings),
                 "history": history, "parent": parent}, state)
    atomic_save(ckpt, out)
    return TrainResult(out, state, it, wall, val, tuple(history))
