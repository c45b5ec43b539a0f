"""Tests of GaussianKDE against a slow, obvious Gaussian kernel density (what scikit-learn's KernelDensity computes)."""

from __future__ import annotations

import math

import pytest
import torch

from dcg.modules import GaussianKDE


def slow_log_density(x: list[float], samples: list[list[float]], h: float) -> float:
    """log (1/N sum_i prod_j N(x_j; s_ij, h^2)), term by term in float64 (the sum of kernels in the log domain, so
    that points far from every sample keep a finite log density)."""
    logs = []
    for s in samples:
        log_kernel = 0.0
        for a, b in zip(x, s, strict=True):
            log_kernel += -((a - b) ** 2) / (2 * h * h) - 0.5 * math.log(2 * math.pi * h * h)
        logs.append(log_kernel)
    top = max(logs)
    return top + math.log(sum(math.exp(v - top) for v in logs)) - math.log(len(samples))


def test_matches_the_slow_density_without_normalisation() -> None:
    g = torch.Generator().manual_seed(0)
    samples = torch.randn(30, 2, generator=g)
    queries = torch.randn(7, 2, generator=g)
    kde = GaussianKDE(bandwidth=0.7, normalize=False).fit(samples)
    got = kde.log_density(queries)
    want = [slow_log_density(q, samples.tolist(), 0.7) for q in queries.tolist()]
    assert torch.allclose(got, torch.tensor(want), atol=1e-5)


def test_standardises_by_the_samples_mean_and_std() -> None:
    g = torch.Generator().manual_seed(1)
    samples = torch.randn(40, 3, generator=g) * torch.tensor([2.0, 0.5, 1.0]) + torch.tensor([1.0, -1.0, 0.0])
    queries = torch.randn(5, 3, generator=g)
    kde = GaussianKDE(bandwidth=0.1).fit(samples)
    mean, std = samples.mean(0), samples.std(0, unbiased=False) + 1e-4  # numpy's std, plus MEGA's 1e-4
    assert torch.allclose(kde.mean, mean) and torch.allclose(kde.std, std)
    z, zq = ((samples - mean) / std).tolist(), ((queries - mean) / std).tolist()
    want = torch.tensor([slow_log_density(q, z, 0.1) for q in zq])
    assert torch.allclose(kde.log_density(queries), want, rtol=1e-4)
    # given statistics replace the samples' own (OMEGA's desired-goal KDE uses the achieved-goal KDE's)
    other = GaussianKDE(bandwidth=0.1).fit(samples[:10], mean=mean, std=std)
    want = torch.tensor([slow_log_density(q, z[:10], 0.1) for q in zq])
    assert torch.allclose(other.log_density(queries), want, rtol=1e-4)


def test_a_hand_computed_case() -> None:
    # two samples at 0 and 2, h = 1, no normalisation: p(1) = N(1; 0, 1) (both kernels give the same), p(0) > p(1)
    kde = GaussianKDE(bandwidth=1.0, normalize=False).fit(torch.tensor([[0.0], [2.0]]))
    got = kde.log_density(torch.tensor([[1.0], [0.0]]))
    assert got[0].item() == pytest.approx(-0.5 - 0.5 * math.log(2 * math.pi), abs=1e-6)
    assert got[1].item() == pytest.approx(math.log((1 + math.exp(-2)) / 2) - 0.5 * math.log(2 * math.pi), abs=1e-6)


def test_chunks_and_shapes() -> None:
    g = torch.Generator().manual_seed(2)
    kde = GaussianKDE().fit(torch.randn(100, 2, generator=g))
    queries = torch.randn(4, 5, 2, generator=g)
    whole = kde.log_density(queries)
    assert whole.shape == (4, 5)
    kde.CHUNK = 3
    assert torch.allclose(kde.log_density(queries), whole)


def test_state_round_trip_and_errors() -> None:
    kde = GaussianKDE(0.2).fit(torch.randn(20, 2))
    restored = GaussianKDE(0.2)
    assert not restored.ready
    restored.load_state_dict(kde.state_dict())
    x = torch.randn(6, 2)
    assert restored.ready and torch.equal(restored.log_density(x), kde.log_density(x))
    with pytest.raises(ValueError, match="bandwidth=0.2"):
        GaussianKDE(0.1).load_state_dict(kde.state_dict())
    with pytest.raises(RuntimeError, match="call fit"):
        GaussianKDE().log_density(x)
    for bad in (0, -1, float("nan"), True, "0.1"):
        with pytest.raises(ValueError, match="bandwidth"):
            GaussianKDE(bad)
    with pytest.raises(ValueError, match="samples must be a"):
        GaussianKDE().fit(torch.zeros(0, 2))
    with pytest.raises(ValueError, match="samples must be finite"):
        GaussianKDE().fit(torch.tensor([[float("nan"), 0.0]]))
    with pytest.raises(ValueError, match=r"x must be a \[\.\.\., 2\] tensor"):
        kde.log_density(torch.zeros(3, 3))
    with pytest.raises(ValueError, match="std must be"):
        GaussianKDE().fit(torch.zeros(3, 2), std=torch.tensor([1.0, 0.0]))
