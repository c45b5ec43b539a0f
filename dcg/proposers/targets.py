"""The target goal proposer: goals drawn uniformly from the rows of a tensor of target goals."""

from __future__ import annotations

from typing import Any

import torch

from dcg.proposers.checks import check_goals
from dcg.proposers.proposer import GoalProposer

__all__ = ["TargetGoalProposer"]


class TargetGoalProposer(GoalProposer):
    """Goals drawn uniformly, with replacement, from the rows of ``targets``.

    This is the "train on the targets" baseline: every episode aims at one of the example states of the region the
    user wants reached.

    Args:
        targets (tensor [m, goal_dim]): the target goals, ``m >= 1``, finite. Integer tensors are converted to
            float32; the proposer keeps its own copy.

    Keyword Args:
        seed (int, optional): seeds the proposer's generator.
        device (torch.device or str, optional): where goals are returned. Default CPU.

    Examples:
        >>> import torch
        >>> from dcg.proposers import TargetGoalProposer
        >>> targets = torch.tensor([[0.9, 0.0], [0.95, 0.1]])
        >>> proposer = TargetGoalProposer(targets, seed=0)
        >>> goals = proposer.propose(5)
        >>> bool((goals[:, None] == targets[None]).all(-1).any(-1).all())
        True
    """

    def __init__(
        self, targets: torch.Tensor, *, seed: int | None = None, device: torch.device | str | None = None
    ) -> None:
        targets = check_goals(targets, "targets")
        super().__init__(int(targets.shape[1]), seed=seed, device=device)
        self.targets = targets.cpu().clone()

    @property
    def num_targets(self) -> int:
        """The number of target goals ``m``."""
        return int(self.targets.shape[0])

    def _propose(self, n: int) -> torch.Tensor:
        index = torch.randint(self.num_targets, (n,), generator=self.generator)
        return self.targets[index]

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state["num_targets"] = self.num_targets
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        num_targets = state_dict.get("num_targets", self.num_targets) if isinstance(state_dict, dict) else None
        if num_targets != self.num_targets:
            raise ValueError(f"state_dict is for {num_targets} targets, but this proposer has {self.num_targets}.")
        super().load_state_dict(state_dict)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(num_targets={self.num_targets}, goal_dim={self.goal_dim}, device={self.device})"
