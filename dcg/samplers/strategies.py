"""HER's goal-selection strategies (Andrychowicz et al., 2017, section 4.5): which step's achieved goal relabels a step.

A transition at step ``t`` of a trajectory whose steps ``first .. last`` are stored is relabelled with the goal
achieved at step ``t'`` of the same trajectory:

- ``future``: ``t'`` uniform in ``[t, last]``, a goal achieved later in the same episode (the goal achieved by the
  step's own action included);
- ``final``: ``t' = last``, the goal achieved at the end of the episode;
- ``episode``: ``t'`` uniform in ``[first, last]``, any goal achieved in the episode;
- ``random``: the goal achieved at any stored transition, of any trajectory.

Each strategy's choice is a pure function of the uniform numbers ``u`` in ``[0, 1)`` drawn by the sampler, so
the choice reads as the paper states it and can be tested on hand-made steps. The functions work on numpy arrays
(the sampler's bookkeeping is read through numpy views, several times cheaper than torch calls on small arrays).
"""

from __future__ import annotations

from collections.abc import Callable
from enum import StrEnum
from typing import Any

import numpy as np

__all__ = [
    "GOAL_STEP",
    "STRATEGIES",
    "HindsightStrategy",
    "episode_goal_step",
    "final_goal_step",
    "future_goal_step",
    "random_goal_row",
    "uniform_below",
]


class HindsightStrategy(StrEnum):
    """HER's goal-selection strategies; members equal their names as strings (``HindsightStrategy.FUTURE ==
    "future"``).

    Examples:
        >>> from dcg.samplers.strategies import HindsightStrategy
        >>> HindsightStrategy.parse("final") is HindsightStrategy.FINAL
        True
        >>> HindsightStrategy.parse("futur")
        Traceback (most recent call last):
        ...
        ValueError: strategy must be one of ('future', 'final', 'episode', 'random'), got 'futur'.
    """

    FUTURE = "future"
    FINAL = "final"
    EPISODE = "episode"
    RANDOM = "random"

    @classmethod
    def parse(cls, value: Any, name: str = "strategy") -> HindsightStrategy:
        """The strategy named by ``value`` (a member or its string); a ``ValueError`` naming ``name`` otherwise."""
        try:
            return cls(value)
        except (ValueError, TypeError):
            raise ValueError(f"{name} must be one of {STRATEGIES}, got {value!r}.") from None


STRATEGIES = tuple(strategy.value for strategy in HindsightStrategy)
"""The strategies' names: ``("future", "final", "episode", "random")``."""


def uniform_below(u: np.ndarray, span: np.ndarray | int) -> np.ndarray:
    """``floor(u * span)``, uniform in ``[0, span)`` for ``u`` uniform in ``[0, 1)`` (clamped against rounding).

    Examples:
        >>> import numpy as np
        >>> from dcg.samplers.strategies import uniform_below
        >>> uniform_below(np.array([0.0, 0.5, 0.99]), np.array([4, 4, 4])).tolist()
        [0, 2, 3]
    """
    return np.minimum((u * span).astype(np.int64), span - 1)


def future_goal_step(u: np.ndarray, step: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """``future``: a step uniform in ``[step, last]``.

    Args:
        u (ndarray [B]): uniform numbers in ``[0, 1)``.
        step (ndarray [B]): the relabelled transitions' steps ``t``.
        first (ndarray [B]): their trajectories' oldest stored steps.
        last (ndarray [B]): their trajectories' newest stored steps, ``>= step``.

    Returns:
        the goal steps ``t'`` ``[B]`` (int64).

    Examples:
        >>> import numpy as np
        >>> from dcg.samplers.strategies import future_goal_step
        >>> future_goal_step(np.array([0.0, 0.5, 0.99]), np.array([2, 2, 2]), np.zeros(3, int), np.array([5, 5, 5]))
        array([2, 4, 5])
    """
    return step + uniform_below(u, last - step + 1)


def final_goal_step(u: np.ndarray, step: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """``final``: the trajectory's newest stored step ``last`` (``u``, ``step`` and ``first`` are not used).

    Examples:
        >>> import numpy as np
        >>> from dcg.samplers.strategies import final_goal_step
        >>> final_goal_step(np.array([0.3, 0.7]), np.array([0, 3]), np.array([0, 0]), np.array([5, 9]))
        array([5, 9])
    """
    return last


def episode_goal_step(u: np.ndarray, step: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """``episode``: a step uniform in ``[first, last]``, before or after ``step``.

    Examples:
        >>> import numpy as np
        >>> from dcg.samplers.strategies import episode_goal_step
        >>> episode_goal_step(np.array([0.0, 0.5, 0.99]), np.array([4, 4, 4]), np.array([2, 2, 2]), np.array([5, 5, 5]))
        array([2, 4, 5])
    """
    return first + uniform_below(u, last - first + 1)


def random_goal_row(u: np.ndarray, n: int) -> np.ndarray:
    """``random``: a storage row uniform among the ``n`` stored, of any trajectory.

    Examples:
        >>> import numpy as np
        >>> from dcg.samplers.strategies import random_goal_row
        >>> random_goal_row(np.array([0.0, 0.5, 0.99]), 10)
        array([0, 5, 9])
    """
    return uniform_below(u, n)


GOAL_STEP: dict[HindsightStrategy, Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]] = {
    HindsightStrategy.FUTURE: future_goal_step,
    HindsightStrategy.FINAL: final_goal_step,
    HindsightStrategy.EPISODE: episode_goal_step,
}
"""The goal-step function ``(u, step, first, last) -> goal step`` of each strategy within a trajectory (all but
``random``, which picks a storage row with :func:`random_goal_row`)."""
