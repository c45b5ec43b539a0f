"""The one sparse goal reward of dcg.

Envs, hindsight relabelling and coverage evaluation all call the same :class:`GoalReward`, so that what counts as
"reaching a goal" can never differ between them.
"""

from __future__ import annotations

import torch

__all__ = ["GoalReward", "GoalEnvReward"]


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
        return self.reward_and_success(achieved, desired)[0]

    def reward_and_success(self, achieved: torch.Tensor, desired: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Both at the cost of one distance: the reward ``[..., 1]`` and the success ``[...]``."""
        success = self.success(achieved, desired)
        return (success.to(achieved.dtype) - 1.0).unsqueeze(-1), success

    def __repr__(self) -> str:
        return f"{type(self).__name__}(threshold={self.threshold}, squared={self.squared})"


class GoalEnvReward:
    """A gymnasium GoalEnv's own ``compute_reward`` as a dcg goal-reward function (torch in, torch out).

    Use it where dcg takes a ``reward_fn`` (:class:`dcg.transforms.ResetGoal`, :class:`dcg.transforms.HindsightRelabel`,
    evaluation) so that relabelling and evaluation agree with the env's own reward. Success is ``reward >= 0`` (the
    sparse ``{-1, 0}`` convention of gymnasium-robotics and dcg's envs).

    Args:
        env (gymnasium.Env): the env, or any wrapper of it; ``env.unwrapped.compute_reward(achieved, desired, info)``
            must accept batched numpy arrays (as gymnasium-robotics' and dcg's envs do).

    Examples:
        >>> import gymnasium, torch
        >>> import dcg  # registers dcg/CrossGrid-v0
        >>> from dcg.reward import GoalEnvReward
        >>> reward_fn = GoalEnvReward(gymnasium.make("dcg/CrossGrid-v0"))
        >>> reward_fn(torch.zeros(2, 2), torch.tensor([[0.0, 0.1], [0.5, 0.5]]))
        tensor([[ 0.],
                [-1.]])
    """

    def __init__(self, env) -> None:
        compute = getattr(getattr(env, "unwrapped", env), "compute_reward", None)
        if compute is None:
            raise TypeError(f"env must be a gymnasium GoalEnv with compute_reward, got {env!r}.")
        self._compute = compute

    def __call__(self, achieved: torch.Tensor, desired: torch.Tensor) -> torch.Tensor:
        reward = self._compute(achieved.detach().cpu().numpy(), desired.detach().cpu().numpy(), None)
        return torch.as_tensor(reward, dtype=torch.float32, device=achieved.device).reshape(*achieved.shape[:-1], 1)

    def success(self, achieved: torch.Tensor, desired: torch.Tensor) -> torch.Tensor:
        return self(achieved, desired).squeeze(-1) >= 0
