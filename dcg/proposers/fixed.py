"""The fixed goal proposer: a given list of goals, returned in order and cycling (for evaluation).

Also home of :func:`check_goals`, the input check that the goal-set proposers share.
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import NestedKey, TensorDictBase

from dcg.proposers.proposer import GoalProposer, check_count

__all__ = ["FixedGoalProposer", "check_goals"]


def check_goals(
    goals: Any, name: str, *, goal_dim: int | None = None, allow_empty: bool = False, leading: bool = False
) -> torch.Tensor:
    """Validate a goal tensor and return it as a detached float tensor (same device).

    Args:
        goals (tensor): ``[m, goal_dim]``, or ``[..., goal_dim]`` when ``leading``.
        name (str): the argument's name, used in the error messages.

    Keyword Args:
        goal_dim (int, optional): the required last dimension.
        allow_empty (bool): accept ``m == 0`` rows. Default ``False``.
        leading (bool): accept any number of leading dimensions (they are kept). Default ``False``: exactly 2-D.

    Raises:
        TypeError: if ``goals`` is not a real-valued tensor.
        ValueError: if it is mis-shaped, empty (unless allowed) or has NaN / infinite values.

    Examples:
        >>> import torch
        >>> from dcg.proposers import check_goals
        >>> check_goals(torch.tensor([[1, 2]]), "targets").dtype
        torch.float32
    """
    if not isinstance(goals, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor of shape [m, goal_dim], got {type(goals).__name__}.")
    if (goals.ndim < 1) if leading else (goals.ndim != 2):
        shape = "[..., goal_dim]" if leading else "2-D [m, goal_dim]"
        raise ValueError(f"{name} must be {shape}, got shape {tuple(goals.shape)}.")
    if goals.shape[-1] == 0 or (goal_dim is not None and goals.shape[-1] != goal_dim):
        want = goal_dim if goal_dim is not None else ">= 1"
        raise ValueError(f"{name} must have goal_dim {want} (its last dimension), got shape {tuple(goals.shape)}.")
    if not allow_empty and goals.numel() == 0:
        raise ValueError(f"{name} must hold at least one goal, got shape {tuple(goals.shape)}.")
    if goals.dtype == torch.bool or goals.is_complex():
        raise TypeError(f"{name} must be a real-valued tensor, got dtype {goals.dtype}.")
    goals = goals.detach()
    if not goals.dtype.is_floating_point:
        goals = goals.float()
    finite = torch.isfinite(goals).all(-1)
    if not bool(finite.all()):
        raise ValueError(f"{name} must be finite, got {int((~finite).sum())} goal(s) with NaN or infinite values.")
    return goals


def achieved_goals(batch: Any, key: NestedKey, goal_dim: int, who: str) -> torch.Tensor:
    """The ``key`` entries of a collected ``batch`` (any batch shape) as a checked ``[N, goal_dim]`` CPU tensor.

    Raises a ``TypeError`` if ``batch`` is not a TensorDict, a ``KeyError`` naming ``who`` if ``key`` is missing, and
    the errors of :func:`check_goals` for mis-shaped or non-finite goals.
    """
    if not isinstance(batch, TensorDictBase):
        raise TypeError(f"batch must be a TensorDictBase, got {type(batch).__name__}.")
    goals = batch.get(key, None)
    if goals is None:
        raise KeyError(f"{who}.observe: the batch has no {key!r} entry.")
    goals = check_goals(goals, f"batch[{key!r}]", goal_dim=goal_dim, allow_empty=True, leading=True)
    return goals.reshape(-1, goal_dim).cpu()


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
