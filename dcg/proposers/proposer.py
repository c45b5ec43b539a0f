"""The goal-proposer interface: what chooses the goal an episode starts with (the behavioural goal).

A proposer is asked for goals by the reset-time transform :class:`dcg.transforms.ResetGoal` and learns from
collected data through :meth:`GoalProposer.observe`. It is deliberately small so that uniform, target, L2-nearest,
Directed HER and GoalGAN proposers all fit behind it.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from typing import Any

import torch
from tensordict import TensorDictBase

from dcg.proposers.checks import check_count

__all__ = ["GoalProposer"]

logger = logging.getLogger(__name__)


def _initial_seed(seed: int | None) -> int:
    if seed is None:
        # drawn from torch's global RNG, so that torch.manual_seed(...) makes unseeded proposers reproducible
        return int(torch.empty((), dtype=torch.int64).random_())
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise TypeError(f"seed must be an int or None, got {seed!r}.")
    return seed


class GoalProposer(ABC):
    """Chooses the goals that episodes start with.

    Subclasses implement :meth:`_propose` (``n >= 1`` already checked) and, when they learn, :meth:`observe`;
    :meth:`propose` validates ``n`` and the returned shape. Random numbers come from the proposer's own CPU
    :class:`torch.Generator` (``self.generator``), so a seed reproduces the same goals on every device and
    :meth:`state_dict` captures the RNG state for checkpointing. Results are moved to ``self.device``.

    Args:
        goal_dim (int): the size of a goal, ``>= 1``.

    Keyword Args:
        seed (int, optional): seeds the generator. Default: drawn from torch's global RNG.
        device (torch.device or str, optional): where proposed goals are returned. Default CPU.

    Attributes:
        goal_dim (int): the size of a goal; :meth:`propose` returns ``[n, goal_dim]``.
        device (torch.device): where proposed goals live.
        generator (torch.Generator): the proposer's CPU random number generator.

    Examples:
        >>> import torch
        >>> from dcg.proposers import GoalProposer
        >>> class Origin(GoalProposer):
        ...     def _propose(self, n):
        ...         return torch.zeros(n, self.goal_dim)
        >>> Origin(2).propose(3).shape
        torch.Size([3, 2])
    """

    def __init__(self, goal_dim: int, *, seed: int | None = None, device: torch.device | str | None = None) -> None:
        if isinstance(goal_dim, bool) or not isinstance(goal_dim, int) or goal_dim < 1:
            raise ValueError(f"goal_dim must be an int >= 1, got {goal_dim!r}.")
        self.goal_dim = goal_dim
        self.device = torch.device(device) if device is not None else torch.device("cpu")
        self.generator = torch.Generator()
        self.seed = _initial_seed(seed)
        self.generator.manual_seed(self.seed)

    # -- proposing ----------------------------------------------------------------------------------------------
    def propose(self, n: int) -> torch.Tensor:
        """``n`` goals, a float tensor of shape ``[n, goal_dim]`` on ``self.device``.

        Raises:
            TypeError / ValueError: if ``n`` is not an int ``>= 0``.
        """
        n = check_count(n)
        if n == 0:
            return torch.empty(0, self.goal_dim, device=self.device)
        goals = self._propose(n)
        if not isinstance(goals, torch.Tensor) or tuple(goals.shape) != (n, self.goal_dim):
            got = tuple(goals.shape) if isinstance(goals, torch.Tensor) else type(goals).__name__
            raise RuntimeError(
                f"{self!r}._propose({n}) must return a tensor of shape ({n}, {self.goal_dim}), got {got}."
            )
        return goals.to(self.device)

    @abstractmethod
    def _propose(self, n: int) -> torch.Tensor:
        """Return ``n >= 1`` goals as a ``[n, goal_dim]`` tensor (any device; :meth:`propose` moves it)."""

    # -- learning -----------------------------------------------------------------------------------------------
    def observe(self, batch: TensorDictBase) -> None:
        """Learn from collected data; the default does nothing.

        Contract: ``batch`` is a collector's output (shape ``[n_envs, T]`` or flattened ``[N]``) with at least
        ``desired_goal`` (the behavioural goal), ``("next", "achieved_goal")``, ``("next", "success")``,
        ``("next", "done")`` and ``("collector", "traj_ids")``; other keys may be present. A proposer must not modify
        ``batch`` in place, and must accept batches from several calls of :meth:`propose` (goals of episodes that
        started before the latest call).
        """
        return None

    # -- checkpointing ------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The proposer's state, including its RNG state; subclasses extend the dict (call ``super()``)."""
        return {"goal_dim": self.goal_dim, "seed": self.seed, "rng_state": self.generator.get_state()}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restore a state returned by :meth:`state_dict`: the next proposals repeat those that followed it."""
        if not isinstance(state_dict, dict) or "rng_state" not in state_dict:
            raise ValueError(
                f"{type(self).__name__}.load_state_dict expects a dict with 'rng_state', got {state_dict!r}."
            )
        goal_dim = state_dict.get("goal_dim", self.goal_dim)
        if goal_dim != self.goal_dim:
            raise ValueError(f"state_dict is for goal_dim={goal_dim}, but this proposer has goal_dim={self.goal_dim}.")
        self.generator.set_state(state_dict["rng_state"].clone())
        self.seed = state_dict.get("seed", self.seed)

    # -- devices ------------------------------------------------------------------------------------------------
    def to(self, device: torch.device | str) -> GoalProposer:
        """Return proposed goals on ``device`` from now on (in place; returns ``self``).

        The RNG and small internal tensors stay on the CPU (so seeded goals do not depend on the device); subclasses
        holding networks move them here too (call ``super().to(device)``).
        """
        self.device = torch.device(device)
        return self

    def __repr__(self) -> str:
        return f"{type(self).__name__}(goal_dim={self.goal_dim}, device={self.device})"
