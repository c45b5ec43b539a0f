"""The fixed goal proposer: a given list of goals, returned in order and cycling (for evaluation)."""

from __future__ import annotations

from typing import Any

import torch

from dcg.proposers.checks import check_count, check_goals
from dcg.proposers.proposer import GoalProposer

__all__ = ["FixedGoalProposer"]


class FixedGoalProposer(GoalProposer):
    """Returns the rows of ``goals`` in order, cycling: ``propose(n)`` continues where the previous call stopped.

    Made for evaluation: a :class:`~dcg.transforms.ResetGoal` with this proposer on a batch of ``m`` envs assigns
    ``goals[i]`` to env ``i`` at a full reset, and every later full reset of the ``m`` envs again assigns the same
    goals to the same envs (``m`` proposals bring the cycle back to where it was). Set :attr:`position` to start the
    next proposal elsewhere. Nothing is random; the generator exists only to satisfy the interface.

    Args:
        goals (tensor [m, goal_dim]): the goals, ``m >= 1``, finite. The proposer keeps a CPU float copy.

    Keyword Args:
        seed (int, optional): unused (no randomness); accepted for a uniform interface.
        device (torch.device or str, optional): where goals are returned. Default CPU.

    Attributes:
        goals (tensor [m, goal_dim]): the goals.
        position (int): the index of the next goal returned, in ``[0, m)``.

    Examples:
        >>> import torch
        >>> from dcg.proposers import FixedGoalProposer
        >>> proposer = FixedGoalProposer(torch.tensor([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]]))
        >>> proposer.propose(2)[:, 0].tolist()
        [0.0, 0.5]
        >>> proposer.propose(3)[:, 0].tolist()
        [1.0, 0.0, 0.5]
        >>> proposer.position
        2
    """

    def __init__(
        self, goals: torch.Tensor, *, seed: int | None = None, device: torch.device | str | None = None
    ) -> None:
        goals = check_goals(goals, "goals")
        super().__init__(int(goals.shape[1]), seed=0 if seed is None else seed, device=device)
        self.goals = goals.cpu().clone()
        self._position = 0

    @property
    def num_goals(self) -> int:
        """The number of goals ``m``."""
        return int(self.goals.shape[0])

    @property
    def position(self) -> int:
        """The index of the next goal :meth:`propose` returns."""
        return self._position

    @position.setter
    def position(self, value: int) -> None:
        self._position = check_count(value, "position") % self.num_goals

    def _propose(self, n: int) -> torch.Tensor:
        index = (self._position + torch.arange(n)) % self.num_goals
        self._position = (self._position + n) % self.num_goals
        return self.goals[index]

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state.update(goals=self.goals.clone(), position=self._position)
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        super().load_state_dict(state_dict)
        if "goals" in state_dict:
            self.goals = check_goals(state_dict["goals"], "state_dict['goals']", goal_dim=self.goal_dim).cpu().clone()
        self.position = int(state_dict.get("position", 0))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(num_goals={self.num_goals}, goal_dim={self.goal_dim}, device={self.device})"
