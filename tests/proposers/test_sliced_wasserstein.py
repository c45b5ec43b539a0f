"""Tests of the sliced Wasserstein step against a slow per-direction matching, and of its use: moving closer."""

from __future__ import annotations

import pytest
import torch

from dcg.proposers import sliced_wasserstein


def slow_sliced(source: torch.Tensor, target: torch.Tensor, directions: torch.Tensor) -> tuple[float, torch.Tensor]:
    """Per direction: sort both projections, match the i-th smallest source to the i-th smallest target."""
    n, (count, dim) = directions.shape[0], source.shape
    total, movements = 0.0, torch.zeros(count, dim, dtype=torch.float64)
    for u in directions.double():
        s, t = (source.double() @ u).tolist(), (target.double() @ u).tolist()
        s_order = sorted(range(count), key=lambda i: s[i])
        t_sorted = sorted(t)
        for rank, i in enumerate(s_order):
            difference = t_sorted[rank] - s[i]
            total += difference**2
            movements[i] += difference * u / n
    return total / (n * count), movements


def test_matches_a_slow_matching() -> None:
    g = torch.Generator().manual_seed(0)
    source, target = torch.randn(12, 3, generator=g, dtype=torch.float64), torch.randn(12, 3, generator=g) + 2
    target = target.double()
    state = g.get_state()
    distance, movements = sliced_wasserstein(source, target, 7, generator=g)
    g.set_state(state)
    directions = torch.randn(7, 3, generator=g, dtype=torch.float64)
    directions = directions / directions.norm(dim=-1, keepdim=True)
    want_distance, want_movements = slow_sliced(source, target, directions)
    assert distance.item() == pytest.approx(want_distance)
    assert torch.allclose(movements, want_movements)


def test_the_movements_bring_the_particles_closer() -> None:
    g = torch.Generator().manual_seed(1)
    source = torch.randn(100, 2, generator=g, dtype=torch.float64) * 0.3
    target = torch.randn(100, 2, generator=g, dtype=torch.float64) * 0.3 + 3
    distances = []
    for _ in range(30):
        distance, movements = sliced_wasserstein(source, target, generator=g)
        distances.append(distance.item())
        source = source + movements
    assert distances[-1] < 0.01 * distances[0]
    assert torch.allclose(source.mean(0), target.mean(0), atol=0.05)


def test_shapes_must_match() -> None:
    with pytest.raises(ValueError, match="same shape"):
        sliced_wasserstein(torch.zeros(3, 2), torch.zeros(4, 2))
