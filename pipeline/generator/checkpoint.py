"""The checkpoint file: format, save and load.

A checkpoint is a plain dict saved with ``torch.save`` (loaded with ``weights_only=True``): the
weights, ``model_kwargs`` (the :class:`~.model.SLNConfig`), the vocabulary, attribute cut-offs,
the training room sizes, the fitted prior and the training record; see :mod:`.train` for the
entries and :meth:`.sampling.LayoutGenerator.load` for the loader most callers use.
"""
from __future__ import annotations

from pathlib import Path

import torch

from ..errors import InputError
from ..graph import vocab
from ..io import atomic_file
from ..resources import shipped
from .model import LayoutModel, SLNConfig

CHECKPOINT_FORMAT = "sln-checkpoint/1"
DEFAULT_CHECKPOINT = shipped("checkpoints", "sln.pt")  # the shipped 3D-SLN
CHECKPOINT_DIR = shipped("checkpoints")  # the shipped sln.pt and gcn.pt


def atomic_save(obj, path: Path) -> None:
    """torch.save to a temporary file beside ``path``, then rename (no partial files)."""
    with atomic_file(path) as tmp:
        torch.save(obj, tmp)


def model_from_checkpoint(ckpt: dict, *, source: str) -> LayoutModel:
    """Rebuild the float32 model from a checkpoint dict (vocabulary checked)."""
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise InputError(f"{source}: not an sln-mitsuba checkpoint (format "
                         f"{ckpt.get('format') if isinstance(ckpt, dict) else None!r}, expected "
                         f"{CHECKPOINT_FORMAT!r})")
    try:
        vocab.check_vocabulary(ckpt.get("vocabulary") or {}, source=source)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    cfg = SLNConfig.from_dict(ckpt["model_kwargs"])
    model = LayoutModel(cfg)
    state = {k: (v.float() if v.is_floating_point() else v) for k, v in ckpt["state_dict"].items()}
    model.load_state_dict(state)
    return model


def load_checkpoint_file(path, *, what: str = "checkpoint") -> dict:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} file {str(path)!r} does not exist; check the path "
                         "(train one with `python -m pipeline train`)")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # corrupt or foreign file: report it as bad input
        raise InputError(f"cannot read {what} {str(path)!r} ({_short_reason(exc)}); pass a "
                         "checkpoint written by `python -m pipeline train`") from None


def _short_reason(exc: Exception) -> str:
    """One short line out of torch.load's several paragraphs."""
    text = str(exc)
    prefix = ""
    if "WeightsUnpickler error:" in text:  # the rest is advice about weights_only=False
        prefix, text = "not a torch checkpoint: ", text.split("WeightsUnpickler error:", 1)[1]
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    first = prefix + (lines[0] if lines else type(exc).__name__)
    return first if len(first) <= 160 else first[:157] + "..."
