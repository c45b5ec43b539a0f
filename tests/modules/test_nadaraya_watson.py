"""Tests of the Nadaraya-Watson regression against a slow, obvious weighted mean."""

from __future__ import annotations

import math

import pytest
import torch

from dcg.modules import NadarayaWatson


def slow_predict(x: list[float], contexts: list[list[float]], returns: list[float], scale: float) -> float:
    logs = [-sum((a - b) ** 2 for a, b in zip(x, c, strict=True)) / (2 * scale * scale) for c in contexts]
    top = max(logs)
    weights = [math.exp(v - top) for v in logs]
    return sum(w * r for w, r in zip(weights, returns, strict=True)) / sum(weights)


def test_matches_the_slow_weighted_mean() -> None:
    g = torch.Generator().manual_seed(0)
    contexts, returns = torch.rand(40, 2, generator=g), (torch.rand(40, generator=g) < 0.5).float()
    queries = torch.rand(9, 2, generator=g) * 3 - 1  # inside and far outside the data
    model = NadarayaWatson(contexts, returns, lengthscale=0.1)
    want = [slow_predict(q, contexts.tolist(), returns.tolist(), 0.1) for q in queries.tolist()]
    assert torch.allclose(model(queries), torch.tensor(want, dtype=torch.float64), atol=1e-9)
    model.CHUNK = 2
    assert model(queries.reshape(3, 3, 2)).shape == (3, 3)


def test_hand_computed() -> None:
    model = NadarayaWatson(torch.tensor([[0.0], [1.0]]), torch.tensor([0.0, 1.0]), lengthscale=1.0)
    # at 0: weights exp(0) and exp(-1/2)
    assert model(torch.tensor([[0.0]])).item() == pytest.approx(math.exp(-0.5) / (1 + math.exp(-0.5)))
    assert model(torch.tensor([[0.5]])).item() == pytest.approx(0.5)


def test_errors() -> None:
    with pytest.raises(ValueError, match="contexts"):
        NadarayaWatson(torch.zeros(0, 2), torch.zeros(0), 0.1)
    with pytest.raises(ValueError, match="returns"):
        NadarayaWatson(torch.zeros(3, 2), torch.zeros(2), 0.1)
    with pytest.raises(ValueError, match="lengthscale"):
        NadarayaWatson(torch.zeros(3, 2), torch.zeros(3), 0.0)
    with pytest.raises(ValueError, match="finite"):
        NadarayaWatson(torch.zeros(3, 2), torch.tensor([0.0, float("nan"), 1.0]), 0.1)
    with pytest.raises(ValueError, match=r"\[\.\.\., 2\]"):
        NadarayaWatson(torch.zeros(3, 2), torch.zeros(3), 0.1)(torch.zeros(4, 3))
