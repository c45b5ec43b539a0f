"""Tests of MEGA's adaptive cutoff against the rule of the reference code (spitis/mrl AchievedGoalCuriosity)."""

from __future__ import annotations

import pytest
import torch

from dcg.proposers import AdaptiveCutoff, cutoff_floor


def test_floor() -> None:
    # r = min(gamma, 0.99); -(1 - r^(0.8 T)) / (1 - r)
    assert cutoff_floor(0.98, 50) == pytest.approx(-(1 - 0.98**40) / 0.02)
    assert cutoff_floor(0.995, 100) == pytest.approx(-(1 - 0.99**80) / 0.01)  # r is capped at 0.99
    assert cutoff_floor(1.0, 50) == -40.0


def test_starts_at_the_initial_cutoff_and_waits_for_a_full_window() -> None:
    cutoff = AdaptiveCutoff(gamma=0.98, horizon=50)
    assert cutoff.value == cutoff.min_cutoff == -3.0
    cutoff.record([True] * 9)
    assert cutoff.update(torch.tensor([-20.0])) == -3.0 and cutoff.min_cutoff == -3.0  # 9 < 10 episodes
    # an initial cutoff below the floor is raised to it
    assert AdaptiveCutoff(gamma=0.5, horizon=10, initial=-3.0).value == pytest.approx(cutoff_floor(0.5, 10))


def test_hand_computed_sequence() -> None:
    cutoff = AdaptiveCutoff(gamma=0.98, horizon=50)  # floor -27.7
    cutoff.record([True] * 7 + [False] * 3)  # 70 %: down by one, window emptied
    assert cutoff.update(torch.tensor([-5.0, -1.0])) == -4.0
    assert cutoff.min_cutoff == -5.0 and cutoff.successes == []
    cutoff.record([True] * 10)  # down again, but not below min_cutoff (the lowest candidate value seen, -5)
    assert cutoff.update(torch.tensor([-2.0])) == -5.0
    cutoff.record([True] * 10)
    assert cutoff.update(torch.tensor([-4.5])) == -5.0  # min_cutoff stays at -5: it only goes down
    cutoff.record([True] * 10)
    assert cutoff.update(torch.tensor([-100.0])) == -6.0 and cutoff.min_cutoff == pytest.approx(cutoff_floor(0.98, 50))
    cutoff.record([False] * 7 + [True] * 3)  # 30 %: up by one
    assert cutoff.update(torch.tensor([-1.0])) == -5.0
    cutoff.record([True] * 5 + [False] * 5)  # 50 %: no change, and the window is kept (rolling)
    assert cutoff.update(torch.tensor([-1.0])) == -5.0 and len(cutoff.successes) == 10
    cutoff.record([True] * 8)  # the window rolls: 8 of the latest 10 succeeded
    assert cutoff.successes == [False, False, True, True, True, True, True, True, True, True]
    assert cutoff.update(torch.tensor([-1.0])) == -6.0
    for _ in range(5):  # failing pushes the cutoff back up, never above the initial one
        cutoff.record([False] * 10)
        cutoff.update(torch.tensor([-1.0]))
    assert cutoff.value == -3.0


def test_state_round_trip_and_errors() -> None:
    cutoff = AdaptiveCutoff(gamma=0.98, horizon=50)
    cutoff.record([True] * 10)
    cutoff.update(torch.tensor([-9.0]))
    cutoff.record([True, False])
    restored = AdaptiveCutoff(gamma=0.98, horizon=50)
    restored.load_state_dict(cutoff.state_dict())
    assert (restored.value, restored.min_cutoff, restored.successes) == (-4.0, -9.0, [True, False])
    with pytest.raises(ValueError, match="expects a dict"):
        restored.load_state_dict({"value": 1.0})
    for kwargs, match in [
        ({"gamma": 0.0}, "gamma"),
        ({"gamma": 1.5}, "gamma"),
        ({"horizon": 0}, "horizon"),
        ({"initial": float("nan")}, "initial"),
        ({"window": 0}, "window"),
        ({"low": 0.8}, "low must be < high"),
        ({"high": 1.5}, "high"),
    ]:
        with pytest.raises(ValueError, match=match):
            AdaptiveCutoff(**{"gamma": 0.98, "horizon": 50, **kwargs})
