"""AdaptiveCutoff: MEGA's reachability threshold on the critic's value, moved by the recent success rate.

MEGA (Pitis et al. 2020, section 4 and appendix) keeps only the candidate goals whose value from the start state,
``Q(s0, pi(s0, g), g)``, is at least a cutoff: with the sparse ``-1`` / ``0`` reward the value is about minus the
number of steps the agent expects to need, so the cutoff says how far away a goal may be. The cutoff adapts to the
agent's success on its own goals (spitis/mrl, ``mrl/modules/curiosity.py``, ``AchievedGoalCuriosity``):

- it starts at ``initial`` (``-3``: goals about three steps away), never above it, and never below the *floor*
  ``-(1 - r^(0.8 T)) / (1 - r)`` with ``r = min(gamma, 0.99)`` and ``T`` the horizon (``-0.8 T`` when ``gamma = 1``);
- the successes of the latest ``window`` (10) episodes are kept; when the window is full, at the next proposal,
  ``min_cutoff`` becomes ``max(floor, min(min_cutoff, lowest candidate value))`` and then if the success rate is
  ``>= high`` (0.7) the cutoff goes down by 1 (further goals allowed, not below ``min_cutoff``) and the window is
  emptied, if it is ``<= low`` (0.3) the cutoff goes up by 1 (not above ``initial``) and the window is emptied.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import torch

from dcg.proposers.checks import check_count, check_fraction

__all__ = ["AdaptiveCutoff", "cutoff_floor"]


def cutoff_floor(gamma: float, horizon: int) -> float:
    """The lowest cutoff: the discounted return of failing for 80 % of an episode, ``r = min(gamma, 0.99)``.

    Examples:
        >>> from dcg.proposers.cutoff import cutoff_floor
        >>> round(cutoff_floor(0.98, 50), 4), cutoff_floor(1.0, 50)
        (-27.715, -40.0)
    """
    if gamma >= 1:
        return -0.8 * horizon
    r = min(gamma, 0.99)
    return -(1 - r ** (horizon * 0.8)) / (1 - r)


class AdaptiveCutoff:
    """MEGA's cutoff on the value of a goal from the start state (see the module docstring).

    Keyword Args:
        gamma (float): the critic's discount, in ``(0, 1]``.
        horizon (int): the episode length, ``>= 1``.
        initial (float): the first (and highest) cutoff, finite. Default ``-3.0`` (MEGA's ``initial_cutoff``).
        window (int): the episodes whose success rate moves the cutoff, ``>= 1``. Default ``10``.
        low (float): the success rate at or below which the cutoff goes up. Default ``0.3``.
        high (float): the success rate at or above which it goes down, ``> low``. Default ``0.7``.

    Attributes:
        value (float): the current cutoff.
        min_cutoff (float): the lowest the cutoff may go now.
        floor (float): the lowest ``min_cutoff`` may go (:func:`cutoff_floor`).

    Examples:
        >>> import torch
        >>> from dcg.proposers.cutoff import AdaptiveCutoff
        >>> cutoff = AdaptiveCutoff(gamma=0.98, horizon=50)
        >>> cutoff.value
        -3.0
        >>> cutoff.record([True] * 8 + [False] * 2)  # 80 % success over the window
        >>> cutoff.update(torch.tensor([-10.0, -1.0]))  # goals one step further are allowed now
        -4.0
    """

    def __init__(
        self,
        *,
        gamma: float,
        horizon: int,
        initial: float = -3.0,
        window: int = 10,
        low: float = 0.3,
        high: float = 0.7,
    ) -> None:
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not 0 < gamma <= 1:
            raise ValueError(f"gamma must be a number in (0, 1], got {gamma!r}.")
        self.horizon = check_count(horizon, "horizon", minimum=1)
        if isinstance(initial, bool) or not isinstance(initial, (int, float)) or not math.isfinite(initial):
            raise ValueError(f"initial must be a finite number, got {initial!r}.")
        self.window = check_count(window, "window", minimum=1)
        self.low, self.high = check_fraction(low, "low"), check_fraction(high, "high")
        if self.low >= self.high:
            raise ValueError(f"low must be < high, got low={low} and high={high}.")
        self.gamma, self.initial = float(gamma), float(initial)
        self.floor = cutoff_floor(self.gamma, self.horizon)
        self.min_cutoff = max(self.initial, self.floor)
        self.value = self.min_cutoff
        self._successes: list[bool] = []

    @property
    def successes(self) -> list[bool]:
        """A copy of the recorded successes (at most ``window``, the latest last)."""
        return list(self._successes)

    def record(self, successes: Iterable[bool] | torch.Tensor) -> None:
        """Record the success of finished episodes (in order); only the latest ``window`` are kept."""
        values = successes.reshape(-1).tolist() if isinstance(successes, torch.Tensor) else list(successes)
        self._successes = [*self._successes, *(bool(v) for v in values)][-self.window :]

    def update(self, values: torch.Tensor) -> float:
        """Move the cutoff if the window is full (the candidates' ``values`` lower ``min_cutoff``); the new cutoff.

        Args:
            values (tensor): the values of the candidate goals of this proposal (at least one, finite).
        """
        if len(self._successes) < self.window:
            return self.value
        self.min_cutoff = max(self.floor, min(float(values.min()), self.min_cutoff))
        rate = sum(self._successes) / len(self._successes)
        if rate >= self.high:
            self.value = max(self.min_cutoff, self.value - 1.0)
            self._successes = []
        elif rate <= self.low:
            self.value = max(min(self.initial, self.value + 1.0), self.floor)
            self._successes = []
        return self.value

    # -- checkpointing ------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The cutoff, ``min_cutoff`` and the window of successes (plain floats and bools)."""
        return {"value": self.value, "min_cutoff": self.min_cutoff, "successes": list(self._successes)}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict`.

        Raises:
            ValueError: if the state is not a cutoff's.
        """
        if not isinstance(state_dict, dict) or not {"value", "min_cutoff", "successes"} <= set(state_dict):
            raise ValueError(f"AdaptiveCutoff.load_state_dict expects a dict from state_dict(), got {state_dict!r}.")
        self.value, self.min_cutoff = float(state_dict["value"]), float(state_dict["min_cutoff"])
        self._successes = [bool(s) for s in state_dict["successes"]][-self.window :]

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(value={self.value}, min_cutoff={self.min_cutoff}, floor={self.floor:.3f}, "
            f"window={len(self._successes)}/{self.window})"
        )
