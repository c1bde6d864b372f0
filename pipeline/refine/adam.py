"""Adam for the refinement loop, with its learning-rate schedule built in.

``torch.optim`` is not used here because its first optimizer imports ``torch._dynamo`` (the
compiler stack: about 2 s on these CPUs, a tenth of ``run_refine.py``'s wall time) only to
mark its methods as not compilable. The update itself is torch's: the fused Adam kernel
``torch._fused_adam_`` that ``torch.optim.Adam(fused=True)`` calls, so the steps are the same
to the bit (tests/test_refine.py compares them); where a torch build lacks that kernel for
the device, the same formula runs tensor by tensor.
"""
from __future__ import annotations

from typing import Callable, Iterable

import torch


class Adam:
    """Adam (no weight decay, no AMSGrad) over parameter groups.

    Args:
        groups: dicts with ``"params"`` (leaf tensors) and ``"lr"`` (the base learning rate).
        lr_factor: ``lr_factor(t)`` multiplies every base rate at optimizer step t (0, 1, ...);
            None = constant rates. The same schedule as ``torch.optim.lr_scheduler.LambdaLR``
            stepped once after each optimizer step.
        betas, eps: Adam's constants (torch's defaults).

    ``param_groups`` and ``state`` (per parameter ``step``, ``exp_avg``, ``exp_avg_sq``) are
    laid out as in ``torch.optim``, so helpers such as
    :func:`pipeline.refine.decoding.keep_optimizer_rows` work on either.
    """

    def __init__(self, groups: Iterable[dict], lr_factor: Callable[[int], float] | None = None,
                 betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8):
        self.param_groups = []
        for group in groups:
            params = list(group["params"])
            if any(not isinstance(p, torch.Tensor) or not p.is_leaf for p in params):
                raise ValueError("Adam: every parameter must be a leaf tensor")
            self.param_groups.append({"params": params, "base_lr": float(group["lr"])})
        self.state: dict[torch.Tensor, dict] = {}
        self.betas, self.eps = (float(betas[0]), float(betas[1])), float(eps)
        self._lr_factor = lr_factor
        self.steps_taken = 0
        self._set_rates()

    def _set_rates(self) -> None:
        factor = 1.0 if self._lr_factor is None else float(self._lr_factor(self.steps_taken))
        for group in self.param_groups:
            group["lr"] = group["base_lr"] * factor

    def zero_grad(self, set_to_none: bool = True) -> None:
        for group in self.param_groups:
            for p in group["params"]:
                if set_to_none:
                    p.grad = None
                elif p.grad is not None:
                    p.grad.zero_()

    @torch.no_grad()
    def step(self) -> None:
        """One Adam step of every parameter that has a gradient, then the next step's rates."""
        beta1, beta2 = self.betas
        for group in self.param_groups:
            params = [p for p in group["params"] if p.grad is not None]
            if not params:
                continue
            for p in params:
                if p not in self.state:  # float32 step counter beside the weights: as fused
                    self.state[p] = {"step": torch.zeros((), dtype=torch.float32, device=p.device),
                                     "exp_avg": torch.zeros_like(p),
                                     "exp_avg_sq": torch.zeros_like(p)}
            states = [self.state[p] for p in params]
            steps = [s["step"] for s in states]
            torch._foreach_add_(steps, 1)
            _update(params, [p.grad for p in params], [s["exp_avg"] for s in states],
                    [s["exp_avg_sq"] for s in states], steps, lr=group["lr"], beta1=beta1,
                    beta2=beta2, eps=self.eps)
        self.steps_taken += 1
        self._set_rates()


def _update(params, grads, exp_avgs, exp_avg_sqs, steps, *, lr, beta1, beta2, eps) -> None:
    """Adam's update in place: torch's fused kernel where it exists for these tensors."""
    fused = getattr(torch, "_fused_adam_", None)
    if fused is not None:
        try:
            fused(params, grads, exp_avgs, exp_avg_sqs, [], steps, amsgrad=False, lr=lr,
                  beta1=beta1, beta2=beta2, weight_decay=0.0, eps=eps, maximize=False,
                  grad_scale=None, found_inf=None)
            return
        except (RuntimeError, NotImplementedError, TypeError):
            pass  # no fused kernel for this device or torch build
    reference_update(params, grads, exp_avgs, exp_avg_sqs, steps, lr=lr, beta1=beta1,
                     beta2=beta2, eps=eps)


def reference_update(params, grads, exp_avgs, exp_avg_sqs, steps, *, lr, beta1, beta2,
                     eps) -> None:
    """Adam's update tensor by tensor (Kingma & Ba, with bias correction); ``steps`` already
    counts this step."""
    for p, g, m, v, t in zip(params, grads, exp_avgs, exp_avg_sqs, steps):
        t = float(t)
        m.lerp_(g, 1 - beta1)
        v.mul_(beta2).addcmul_(g, g, value=1 - beta2)
        step_size = lr / (1 - beta1 ** t)
        denom = (v.sqrt() / (1 - beta2 ** t) ** 0.5).add_(eps)
        p.addcdiv_(m, denom, value=-step_size)
