"""The decoder's no-autograd building blocks: the fused linear against addmm (and its fallback
without oneDNN), the weight cache's staleness rules, and the float32 graph convolution on the
fused path against the loop reference (a whole float32 decode on it against the autograd path:
tests/test_pair_placement.py)."""
import pytest
import torch

from pipeline.generator import inference_ops
from pipeline.generator.model import TripleGraphConv

from tests.test_model import randomize_batch_norms, reference_graph_conv


@pytest.mark.parametrize("dtype,atol", [(torch.float32, 1e-5), (torch.bfloat16, 5e-2),
                                        (torch.float64, 1e-12)])
@pytest.mark.parametrize("relu", [True, False])
def test_linear_is_addmm_then_relu(dtype, atol, relu):
    gen = torch.Generator().manual_seed(0)
    x = torch.randn(37, 24, generator=gen).to(dtype)
    weight = torch.randn(10, 24, generator=gen).to(dtype)
    bias = torch.randn(10, generator=gen).to(dtype)
    expected = torch.addmm(bias.double(), x.double(), weight.double().T)
    expected = expected.relu() if relu else expected
    with torch.no_grad():
        out = inference_ops.linear(x, weight, bias, relu=relu)
        wide = torch.zeros(37, 48, dtype=dtype)
        wide[:, ::2] = x
        assert not wide[:, ::2].is_contiguous()
        strided = inference_ops.linear(wide[:, ::2], weight, bias, relu=relu)
        no_bias = inference_ops.linear(x, weight, None, relu=relu)
    assert out.dtype == dtype and out.shape == (37, 10)
    assert torch.allclose(out.double(), expected, atol=atol * expected.abs().max().item())
    assert torch.allclose(strided.double(), expected, atol=atol * expected.abs().max().item())
    plain = x.double() @ weight.double().T
    assert torch.allclose(no_bias.double(), plain.relu() if relu else plain,
                          atol=atol * plain.abs().max().item())


def test_linear_without_onednn_takes_addmm(monkeypatch):
    """Without the fused kernel the plain path runs and gives the same numbers."""
    gen = torch.Generator().manual_seed(1)
    x, weight, bias = (torch.randn(9, 5, generator=gen), torch.randn(4, 5, generator=gen),
                       torch.randn(4, generator=gen))
    with torch.no_grad():
        fused = inference_ops.linear(x, weight, bias, relu=True)
    monkeypatch.setattr(inference_ops, "_FUSED", False)
    calls = []
    monkeypatch.setattr(torch, "addmm", lambda *a, **k: calls.append(1) or torch.mm(a[1], a[2]) + a[0])
    with torch.no_grad():
        plain = inference_ops.linear(x, weight, bias, relu=True)
    assert calls and torch.allclose(fused, plain, atol=1e-6)


def test_fused_linear_is_found_on_this_machine():
    """The CPU wheels this project installs ship oneDNN: if the probe stopped finding the fused
    kernel (a renamed op in a new PyTorch), sampling would silently lose its speed."""
    if not torch.backends.mkldnn.is_available():
        pytest.skip("this PyTorch has no oneDNN")
    assert inference_ops.fused_linear_available()


def test_cached_value_follows_its_sources():
    owner = torch.nn.Linear(2, 2)
    calls = []

    def build():
        calls.append(1)
        return owner.weight.sum().item()

    first = inference_ops.cached(owner, "k", (owner.weight,), build)
    assert inference_ops.cached(owner, "k", (owner.weight,), build) == first and len(calls) == 1
    with torch.no_grad():
        owner.weight.add_(1.0)  # an optimizer step bumps the version
    assert inference_ops.cached(owner, "k", (owner.weight,), build) != first and len(calls) == 2
    other = torch.nn.Parameter(owner.weight.detach().clone())  # swapped-in tensor
    inference_ops.cached(owner, "k", (other,), build)
    assert len(calls) == 3


def test_graph_conv_fused_float32_path_matches_the_reference():
    """In float32 (the path that runs on oneDNN) the inference layer is the loop reference to
    float32 rounding, with and without the new predicates, for unequal widths too."""
    torch.manual_seed(3)
    for node_dim, pred_dim in ((8, 8), (8, 6)):
        conv = TripleGraphConv(node_dim=node_dim, pred_dim=pred_dim, hidden_dim=16)
        randomize_batch_norms(conv)
        triples = torch.tensor([[0, 1, 1], [1, 2, 0], [2, 0, 3], [3, 4, 4], [4, 1, 0],
                                [0, 2, 1]])
        nodes = torch.randn(6, node_dim)  # node 5 receives no message
        preds = torch.randn(len(triples), pred_dim)
        ref_n, ref_p = reference_graph_conv(conv.double(), nodes.double(), preds.double(),
                                            triples)
        conv.float()
        with torch.no_grad():
            out_n, out_p = conv(nodes, preds, triples)
            last_n, _ = conv(nodes, preds, triples, need_preds=False)
        for got, want in ((out_n, ref_n), (out_p, ref_p), (last_n, ref_n)):
            assert got.dtype == torch.float32
            assert torch.allclose(got.double(), want, atol=1e-5)
