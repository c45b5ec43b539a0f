"""Tests of HER's goal-selection strategies (:mod:`dcg.samplers.strategies`) on hand-made steps."""

from __future__ import annotations

import numpy as np
import pytest

from dcg.samplers.strategies import (
    GOAL_STEP,
    STRATEGIES,
    HindsightStrategy,
    episode_goal_step,
    final_goal_step,
    future_goal_step,
    random_goal_row,
    uniform_below,
)

# three transitions: steps 2, 5 and 9 of trajectories storing steps 0..9, 3..5 and 4..9
STEP = np.array([2, 5, 9])
FIRST = np.array([0, 3, 4])
LAST = np.array([9, 5, 9])


def test_strategy_names() -> None:
    assert STRATEGIES == ("future", "final", "episode", "random")
    assert HindsightStrategy.FUTURE == "future" and HindsightStrategy.parse("episode") is HindsightStrategy.EPISODE
    assert HindsightStrategy.parse(HindsightStrategy.RANDOM) is HindsightStrategy.RANDOM
    assert set(GOAL_STEP) == {HindsightStrategy.FUTURE, HindsightStrategy.FINAL, HindsightStrategy.EPISODE}
    for bad in ("Future", "futur", 1, None, ["future"]):
        with pytest.raises(ValueError, match=r"strategy must be one of \('future', 'final', 'episode', 'random'\)"):
            HindsightStrategy.parse(bad)


def test_uniform_below() -> None:
    u = np.array([0.0, 0.2499, 0.25, 0.999999, 1.0])  # 1.0 never comes from a generator; clamped anyway
    assert uniform_below(u, 4).tolist() == [0, 0, 1, 3, 3]
    assert uniform_below(u, np.array([1, 1, 1, 1, 1])).tolist() == [0, 0, 0, 0, 0]


def test_future_is_a_later_step_of_the_episode() -> None:
    assert future_goal_step(np.zeros(3), STEP, FIRST, LAST).tolist() == [2, 5, 9]  # u = 0: the step itself
    assert future_goal_step(np.full(3, 0.5), STEP, FIRST, LAST).tolist() == [2 + 4, 5, 9]  # floor(0.5 * 8) = 4
    assert future_goal_step(np.full(3, 0.99), STEP, FIRST, LAST).tolist() == [9, 5, 9]  # up to the last step


def test_final_is_the_last_step() -> None:
    for u in (0.0, 0.5, 0.99):
        assert final_goal_step(np.full(3, u), STEP, FIRST, LAST).tolist() == [9, 5, 9]


def test_episode_is_any_stored_step_of_the_episode() -> None:
    assert episode_goal_step(np.zeros(3), STEP, FIRST, LAST).tolist() == [0, 3, 4]  # back to the oldest stored
    assert episode_goal_step(np.full(3, 0.5), STEP, FIRST, LAST).tolist() == [5, 4, 7]  # floor(0.5 * [10, 3, 6])
    assert episode_goal_step(np.full(3, 0.99), STEP, FIRST, LAST).tolist() == [9, 5, 9]


def test_random_is_any_stored_row() -> None:
    assert random_goal_row(np.array([0.0, 0.1, 0.55, 0.999]), 20).tolist() == [0, 2, 11, 19]


@pytest.mark.parametrize("strategy", [HindsightStrategy.FUTURE, HindsightStrategy.FINAL, HindsightStrategy.EPISODE])
def test_support_matches_the_definitions(strategy: HindsightStrategy) -> None:
    """On a fine grid of ``u``, every strategy reaches exactly the steps its definition allows, uniformly."""
    u = (np.arange(100_000) + 0.5) / 100_000
    for step, first, last in zip(STEP.tolist(), FIRST.tolist(), LAST.tolist(), strict=True):
        n = len(u)
        got = GOAL_STEP[strategy](u, np.full(n, step), np.full(n, first), np.full(n, last))
        want = {"future": range(step, last + 1), "final": [last], "episode": range(first, last + 1)}[strategy]
        values, counts = np.unique(got, return_counts=True)
        assert values.tolist() == list(want)
        assert counts.max() - counts.min() <= 1  # equal shares of the grid
