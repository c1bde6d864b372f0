"""Building blocks of the decoder's no-autograd path (sampling, evaluation): weights prepared
once per weight version, and a linear layer with its bias and ReLU fused into one kernel.

Nothing here is used while training or refining (both need autograd, and refinement batches
its attempts with ``torch.func.vmap``); :mod:`.model` calls these only in eval mode without
autograd, where the result is the same function to float rounding (tests/test_model.py,
tests/test_pair_placement.py).

Why a fused linear: ``torch.addmm(bias, x, w.T)`` first copies the bias into every row of a
fresh output and then multiplies into it; for the (20,000, 64) pair messages of a 128-graph
batch the copy costs as much as the product, and the ReLU after it is a third pass over the
memory. oneDNN's linear (the kernel PyTorch's own CPU compiler emits) does all three in one
pass, about twice as fast in float32 and a third faster in bfloat16 (docs/model.md, "Speed").
Where oneDNN is missing (a PyTorch built without it, another device, float64) the plain
``addmm`` path computes the same numbers.
"""
from __future__ import annotations

import weakref
from typing import Callable, Sequence

import torch
from torch import nn

# Derived inference tensors per owner module and key, with a stamp of the tensors they came
# from. Outside the modules, so that pickling (worker processes) and deep copies (refinement's
# decoder copies) never carry it.
_DERIVED: "weakref.WeakKeyDictionary[nn.Module, dict]" = weakref.WeakKeyDictionary()


def cached(owner: nn.Module, key, sources: Sequence[torch.Tensor], build: Callable[[], object]):
    """``build()``, computed once while every tensor of ``sources`` is unchanged.

    A cached value is reused only if each source is the same object at the same version (an
    optimizer step or ``load_state_dict`` bumps it; ``functional_call`` swaps in other
    objects), so a stale value is never used. Not for tensors batched by vmap.
    """
    per_key = _DERIVED.setdefault(owner, {})
    hit = per_key.get(key)
    if hit is not None and len(hit[0]) == len(sources) and all(
            ref() is t and version == t._version for (ref, version), t in zip(hit[0], sources)):
        return hit[1]
    value = build()
    per_key[key] = (tuple((weakref.ref(t), t._version) for t in sources), value)
    return value


def folded(linear: nn.Linear, norm: nn.BatchNorm1d) -> tuple[torch.Tensor, torch.Tensor]:
    """An eval-mode ``Linear -> BatchNorm1d`` pair as one affine map: weight (out, in), bias."""
    scale = norm.weight * torch.rsqrt(norm.running_var + norm.eps)  # (out,)
    return linear.weight * scale[:, None], (linear.bias - norm.running_mean) * scale + norm.bias


def norm_sources(linear: nn.Linear, norm: nn.BatchNorm1d) -> tuple[torch.Tensor, ...]:
    """The six tensors :func:`folded` reads."""
    return (linear.weight, linear.bias, norm.weight, norm.bias, norm.running_mean,
            norm.running_var)


def _probe_fused_linear() -> bool:
    """Whether this PyTorch has oneDNN's fused linear and it computes ``relu(x w^T + b)``."""
    try:
        if not torch.backends.mkldnn.is_available():
            return False
        op = torch.ops.mkldnn._linear_pointwise
        x, w, b = torch.randn(3, 4), torch.randn(5, 4), torch.randn(5)
        with torch.no_grad():
            out = op(x, w, b, "relu", [None], "")
        return bool(torch.allclose(out, torch.addmm(b, x, w.T).relu(), atol=1e-5))
    except Exception:  # a build without the op, or with another signature
        return False


_FUSED: bool | None = None  # probed on first use, not at import


def fused_linear_available() -> bool:
    global _FUSED
    if _FUSED is None:
        _FUSED = _probe_fused_linear()
    return _FUSED


def linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None,
           relu: bool) -> torch.Tensor:
    """``x @ weight.T + bias``, then ReLU if ``relu``: (M, in), (out, in), (out,) -> (M, out).

    No autograd: for the inference path only. ``weight`` should be contiguous (the oneDNN
    kernel copies a strided one on every call).
    """
    if (x.device.type == "cpu" and x.dtype in (torch.float32, torch.bfloat16)
            and weight.dtype == x.dtype and torch.backends.mkldnn.enabled
            and x.dim() == 2 and x.shape[0] > 0 and fused_linear_available()):
        return torch.ops.mkldnn._linear_pointwise(x, weight, bias, "relu" if relu else "none",
                                                  [None] if relu else [], "")
    out = x @ weight.T if bias is None else torch.addmm(bias, x, weight.T)
    return out.relu_() if relu else out
