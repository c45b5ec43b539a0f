"""The one sparse goal reward of dcg.

Envs, hindsight relabelling and coverage evaluation all call the same :class:`GoalReward`, so that what counts as
"reaching a goal" can never differ between them.
"""

from __future__ import annotations

import torch

__all__ = ["GoalReward"]


class GoalReward:
    """Sparse goal-reaching reward ``1[d(achieved, desired) < threshold] - 1``.

    With ``squared=True`` (the thesis's equation 4.3) ``d`` is the squared Euclidean distance, otherwise the
    Euclidean distance (the gymnasium-robotics convention). The reward is ``0`` on success and ``-1`` otherwise.

    Args:
        threshold (float): the success threshold, compared with a strict ``<``. Must be positive.

    Keyword Args:
        squared (bool): compare the squared distance (``True``, default) or the distance itself.

    Examples:
        >>> import torch
        >>> from dcg.reward import GoalReward
        >>> reward_fn = GoalReward(0.02)
        >>> achieved = torch.tensor([[0.0, 0.0], [0.5, 0.5]])
        >>> desired = torch.tensor([[0.1, 0.0], [0.0, 0.0]])
        >>> reward_fn.success(achieved, desired)
        tensor([ True, False])
        >>> reward_fn(achieved, desired)
        tensor([[ 0.],
                [-1.]])
    """

    def __init__(self, threshold: float = 0.02, *, squared: bool = True) -> None:
        threshold = float(threshold)
        if not threshold > 0 or threshold != threshold or threshold == float("inf"):
            raise ValueError(f"threshold must be a positive finite number, got {threshold}.")
        self.threshold = threshold
        self.squared = bool(squared)

    def distance(self, achieved: torch.Tensor, desired: torch.Tensor) -> torch.Tensor:
        """The distance that is compared with ``threshold`` (squared if ``squared``), over the last dimension."""
        if achieved.shape[-1] != desired.shape[-1]:
            raise ValueError(
                f"achieved and desired goals must have the same last dimension, got {tuple(achieved.shape)} and "
                f"{tuple(desired.shape)}."
            )
        sq = (achieved - desired).pow(2).sum(-1)
        return sq if self.squared else sq.sqrt()

    def success(self, achieved: torch.Tensor, desired: torch.Tensor) -> torch.Tensor:
        """A boolean tensor of shape ``broadcast(achieved, desired).shape[:-1]``: ``True`` where the goal is reached."""
        return self.distance(achieved, desired) < self.threshold

    def __call__(self, achieved: torch.Tensor, desired: torch.Tensor) -> torch.Tensor:
        """The reward, with a trailing singleton dimension as TorchRL's ``reward`` entries have."""
        return (self.success(achieved, desired).to(achieved.dtype) - 1.0).unsqueeze(-1)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(threshold={self.threshold}, squared={self.squared})"
