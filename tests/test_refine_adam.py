"""The refinement's Adam (pipeline.refine.adam) against torch.optim.Adam + LambdaLR."""
import math

import pytest
import torch

from pipeline.refine.adam import Adam, reference_update


def _problem(seed=0):
    g = torch.Generator().manual_seed(seed)
    a = torch.randn(5, 4, generator=g).requires_grad_(True)
    b = torch.randn(7, generator=g).requires_grad_(True)
    target = torch.randn(5, 4, generator=g)
    return a, b, target


def _loss(a, b, target):
    return ((a - target) ** 2).sum() + (b.sin() * b).sum() + (a.mean() * b[:3]).sum()


def _schedule(t):
    return min(1.0, (t + 1) / 3) * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(t, 10) / 10)))


def _run(make, steps=12):
    a, b, target = _problem()
    opt, after_step = make(a, b)
    for _ in range(steps):
        opt.zero_grad(set_to_none=True)
        _loss(a, b, target).backward()
        opt.step()
        after_step()
    return a.detach(), b.detach(), opt


def test_same_steps_as_torch_fused_adam_with_lambda_lr():
    def ours(a, b):
        return Adam([{"params": [a], "lr": 0.05}, {"params": [b], "lr": 0.02}], _schedule), \
            (lambda: None)

    def torchs(a, b):
        opt = torch.optim.Adam([{"params": [a], "lr": 0.05}, {"params": [b], "lr": 0.02}],
                               fused=True)
        sched = torch.optim.lr_scheduler.LambdaLR(opt, _schedule)
        return opt, sched.step

    a1, b1, mine = _run(ours)
    a2, b2, theirs = _run(torchs)
    assert torch.equal(a1, a2) and torch.equal(b1, b2)  # the same kernel, bit for bit
    assert mine.param_groups[0]["lr"] == pytest.approx(theirs.param_groups[0]["lr"])
    assert mine.steps_taken == 12


def test_reference_update_is_torch_adam():
    """The tensor-by-tensor fallback (builds without the fused kernel) is the same formula."""
    a, b, target = _problem()
    ref = torch.optim.Adam([a, b], lr=0.05, foreach=False)
    a2, b2 = a.detach().clone().requires_grad_(True), b.detach().clone().requires_grad_(True)
    state = {p: (torch.zeros_like(p), torch.zeros_like(p), torch.zeros(())) for p in (a2, b2)}
    for _ in range(10):
        for opt_params in ((a, b), (a2, b2)):
            for p in opt_params:
                p.grad = None
            _loss(*opt_params, target).backward()
        ref.step()
        with torch.no_grad():
            for p in (a2, b2):
                m, v, t = state[p]
                t += 1
                reference_update([p], [p.grad], [m], [v], [t], lr=0.05, beta1=0.9,
                                 beta2=0.999, eps=1e-8)
    torch.testing.assert_close(a2.detach(), a.detach(), rtol=1e-6, atol=1e-7)
    torch.testing.assert_close(b2.detach(), b.detach(), rtol=1e-6, atol=1e-7)


def test_parameters_without_gradients_stay_and_keep_no_state():
    a, b, target = _problem()
    opt = Adam([{"params": [a, b], "lr": 0.1}])
    before = b.detach().clone()
    ((a - target) ** 2).sum().backward()  # b gets no gradient
    opt.step()
    assert torch.equal(b.detach(), before) and b not in opt.state and a in opt.state
    assert float(opt.state[a]["step"]) == 1.0


def test_only_leaf_tensors():
    a, _, _ = _problem()
    with pytest.raises(ValueError, match="leaf"):
        Adam([{"params": [a * 2], "lr": 0.1}])


def test_refinement_does_not_import_the_compiler_stack():
    """The reason this Adam exists: a refinement in a fresh interpreter must not import
    torch._dynamo (about 2 s on these CPUs)."""
    import subprocess
    import sys

    code = ("import sys, torch\n"
            "from pipeline.refine.decoding import adam\n"
            "from pipeline.refine.batched import lr_factor\n"
            "from pipeline.refine.settings import RefineSettings\n"
            "p = torch.zeros(3, requires_grad=True)\n"
            "o = adam([{'params': [p], 'lr': 0.1}], lambda t: lr_factor(RefineSettings(), t))\n"
            "(p - 1).pow(2).sum().backward(); o.step(); o.zero_grad()\n"
            "print('torch._dynamo' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
