"""Tests of CURROT's success buffer, step by step on hand-computed cases (the rules of psclklnk/currot's
WassersteinSuccessBuffer), and of its exploration noise."""

from __future__ import annotations

import math

import pytest
import torch

from dcg.proposers import SuccessBuffer

LOW, HIGH = torch.zeros(1), torch.full((1,), 10.0)


def column(*values: float) -> torch.Tensor:
    return torch.tensor(values, dtype=torch.float64).unsqueeze(-1)


def test_hand_computed_sequence() -> None:
    buffer = SuccessBuffer(0.5, 4, 0.1, LOW, HIGH)
    targets = column(1, 2, 3, 4)
    # 1. everything is at least the placeholder's -inf median: all enter, sorted by return
    fail, _ = buffer.update(column(1, 2, 3), torch.tensor([0.0, 1.0, 1.0]), targets)
    assert buffer.returns.tolist() == [0.0, 1.0, 1.0] and buffer.contexts[:, 0].tolist() == [1.0, 2.0, 3.0]
    assert fail.numel() == 0 and not buffer.delta_reached and buffer.min_return == 0.0
    # 2. the median is now 1: only the new 1 enters, and replaces the lowest (the 0 at context 1)
    fail, fail_returns = buffer.update(column(4, 5, 6), torch.tensor([0.0, 0.0, 1.0]), targets)
    assert sorted(buffer.contexts[:, 0].tolist()) == [2.0, 3.0, 6.0] and buffer.returns.tolist() == [1.0] * 3
    assert fail[:, 0].tolist() == [4.0, 5.0] and fail_returns.tolist() == [0.0, 0.0]
    assert buffer.delta_reached  # the median of the buffer before this update (1) is above 0.5
    # 3. threshold reached: only successes enter; the buffer is not full, so they are added
    fail, _ = buffer.update(column(7, 8), torch.tensor([1.0, 0.0]), targets)
    assert sorted(buffer.contexts[:, 0].tolist()) == [2.0, 3.0, 6.0, 7.0] and fail[:, 0].tolist() == [8.0]
    # 4. full of successes: the size contexts nearest the current samples (an optimal assignment) are kept
    fail, _ = buffer.update(column(9.5), torch.tensor([1.0]), column(2.1, 3.1, 6.1, 9.0))
    assert sorted(buffer.contexts[:, 0].tolist()) == [2.0, 3.0, 6.0, 9.5] and fail.numel() == 0
    fail, _ = buffer.update(column(0.0), torch.tensor([1.0]), column(2.1, 3.1, 6.1, 9.0))
    assert sorted(buffer.contexts[:, 0].tolist()) == [2.0, 3.0, 6.0, 9.5] and fail[:, 0].tolist() == [0.0]


def test_successes_replace_failures_first() -> None:
    buffer = SuccessBuffer(0.5, 4, 0.1, LOW, HIGH)
    buffer.update(column(1, 2, 3), torch.tensor([0.0, 0.2, 0.9], dtype=torch.float64), column(0, 0, 0, 0))
    buffer.delta_reached = True  # (as after a later update)
    buffer.update(column(5), torch.tensor([1.0]), column(0, 0, 0, 0))  # replaces the lowest return, 0.0
    kept = sorted(zip(buffer.contexts[:, 0].tolist(), buffer.returns.tolist(), strict=True))
    assert kept == [(2, 0.2), (3, 0.9), (5, 1.0)]


def test_read_update_noise() -> None:
    buffer = SuccessBuffer(0.5, 200, 2.0, LOW, HIGH)
    buffer.update(column(2, 5, 8), torch.tensor([0.0, 0.4, 1.0]), torch.zeros(200, 1))
    generator = torch.Generator().manual_seed(0)
    samples = buffer.read_update(generator=generator)
    assert samples.shape == (200, 1) and bool(((samples >= 0) & (samples <= 10)).all())
    # before the threshold: only the upper half (contexts 5 and 8), in proportion to their returns above the lower
    # half's best (0): 0.4 / 1.4 of the samples around 5 (std 0.005 * 2 + (0.5 - 0.4) / 0.5 * 10 / 4 = 0.51), the rest
    # around 8 (std 0.01: its return is above delta)
    near_8 = (samples - 8).abs() < 6 * 0.01
    near_5 = (samples - 5).abs() < 6 * 0.51
    assert bool((near_5 | near_8).all())
    assert float(near_8.double().mean()) == pytest.approx(1 / 1.4, abs=4 * math.sqrt(0.2 / 200))
    # after: the whole buffer, in order, then topped up; context 5 has std 0.01 + (0.5 - 0.4) / 0.5 * 10 / 4 = 0.51
    buffer.delta_reached = True
    many = torch.stack([buffer.read_update(generator=generator)[:3, 0] for _ in range(400)])
    assert torch.allclose(many.mean(0)[1:], torch.tensor([5.0, 8.0], dtype=torch.float64), atol=0.1)
    assert many[:, 1].std().item() == pytest.approx(0.51, rel=0.15)
    assert many[:, 2].std().item() == pytest.approx(0.01, rel=0.2)
    # return 0: std 0.01 + 2.5, redrawn below the bound 0 (so its mean is above 2)
    assert many[:, 0].std().item() > 1.5 and many[:, 0].mean().item() > 2.0 and bool((many >= 0).all())


def test_state_round_trip_and_errors() -> None:
    buffer = SuccessBuffer(0.5, 4, 0.1, LOW, HIGH)
    buffer.update(column(1, 2, 3), torch.tensor([0.0, 1.0, 1.0]), column(1, 2, 3, 4))
    restored = SuccessBuffer(0.5, 4, 0.1, LOW, HIGH)
    restored.load_state_dict(buffer.state_dict())
    g1, g2 = torch.Generator().manual_seed(1), torch.Generator().manual_seed(1)
    assert torch.equal(restored.read_update(generator=g1), buffer.read_update(generator=g2))
    with pytest.raises(ValueError, match="fewer than size=4"):
        buffer.update(column(1, 2, 3, 4), torch.zeros(4), column(1, 2, 3, 4))
    with pytest.raises(ValueError, match="more than size=2"):
        SuccessBuffer(0.5, 2, 0.1, LOW, HIGH).load_state_dict(buffer.state_dict())
    with pytest.raises(ValueError, match="size"):
        SuccessBuffer(0.5, 1, 0.1, LOW, HIGH)
    with pytest.raises(ValueError, match="epsilon"):
        SuccessBuffer(0.5, 4, math.inf, LOW, HIGH)
