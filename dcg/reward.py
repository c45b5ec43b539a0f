"""The one sparse goal reward of dcg, and a gymnasium GoalEnv's own.

Envs, hindsight relabelling and coverage evaluation all call the same :class:`GoalReward` (dcg's envs) or
:class:`GoalEnvReward` (a gymnasium GoalEnv's ``compute_reward``), so that what counts as "reaching a goal" can never
differ between them.

Sparse goal rewards come in two conventions: ``0`` on success and ``-1`` otherwise (dcg's envs, gymnasium-robotics'
Fetch and Shadow Hand envs) and ``1`` on success and ``0`` otherwise (gymnasium-robotics' PointMaze and AntMaze).
Nothing in dcg assumes either: :func:`sparse_reward_values` reads the two values off the env's ``compute_reward``,
:class:`GoalEnvReward` takes success from them and reports them as :attr:`GoalEnvReward.reward_range` (what the HER
recipe clips its critic's targets to), and a declared convention that the env contradicts is an error.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import torch

__all__ = ["GoalReward", "GoalEnvReward", "SPARSE_CONVENTIONS", "sparse_reward_values"]

logger = logging.getLogger(__name__)

SPARSE_CONVENTIONS: dict[float, float] = {0.0: -1.0, 1.0: 0.0}
"""The sparse conventions, reward on success -> reward otherwise: ``0 / -1`` (dcg, Fetch, Shadow Hand) and ``1 / 0``
(PointMaze, AntMaze)."""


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

    @property
    def reward_range(self) -> tuple[float, float]:
        """``(lowest, highest)`` reward: ``(-1.0, 0.0)``."""
        return (-1.0, 0.0)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(threshold={self.threshold}, squared={self.squared})"


_PROBE_SCALES = (0.0, 1e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0, 3.0, 10.0, 100.0)


def _env_name(env: Any) -> str:
    spec = getattr(env, "spec", None) or getattr(getattr(env, "unwrapped", env), "spec", None)
    return getattr(spec, "id", None) or type(getattr(env, "unwrapped", env)).__name__


def _probe_goals(env: Any) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of goals at growing distances: ``achieved [n, *shape]`` (all one goal) and ``desired [n, *shape]``.

    The goal is the centre of the ``desired_goal`` box where it is bounded, else ``1`` (so quaternion goals, as the
    Shadow Hand's cube has, are not the zero quaternion); each desired goal moves it by ``scale`` half-widths (``scale``
    units where unbounded), clipped into the box. The first pair is the goal itself: distance zero, a success.
    """
    space = env.observation_space["desired_goal"]
    dtype = space.dtype if np.issubdtype(space.dtype, np.floating) else np.float32
    low = np.broadcast_to(np.asarray(space.low, dtype=np.float64), space.shape)
    high = np.broadcast_to(np.asarray(space.high, dtype=np.float64), space.shape)
    bounded = np.isfinite(low) & np.isfinite(high)
    low0, high0 = np.where(bounded, low, 0.0), np.where(bounded, high, 0.0)
    centre = np.where(bounded, (low0 + high0) / 2, 1.0)
    step = np.where(bounded, (high0 - low0) / 2, 1.0)
    scales = np.asarray(_PROBE_SCALES).reshape(-1, *[1] * len(space.shape))
    desired = np.clip(centre + scales * step, low, high).astype(dtype)
    achieved = np.broadcast_to(centre.astype(dtype), desired.shape).copy()
    return achieved, desired


def sparse_reward_values(env: Any) -> tuple[float, float] | None:
    """The ``(failure, success)`` rewards of a GoalEnv's sparse ``compute_reward``, or ``None`` if it is not sparse.

    ``compute_reward`` is called once on a batch of goal pairs at growing distances, the first at distance zero
    (see ``_probe_goals``). The reward there is the success reward; if the batch holds exactly one other value, that
    is the failure reward; if it holds more, the reward is dense (``None``). If every pair counted as a success (a goal
    space whose distance the probe cannot grow, e.g. quaternions), the failure reward is the one of the
    :data:`SPARSE_CONVENTIONS` for that success reward (``None`` for any other).

    Args:
        env (gymnasium.Env): a GoalEnv (or a wrapper of one) with a ``desired_goal`` Box and a vectorised
            ``compute_reward``.

    Examples:
        >>> import gymnasium
        >>> import dcg
        >>> from dcg.reward import sparse_reward_values
        >>> sparse_reward_values(gymnasium.make("dcg/CrossGrid-v0"))
        (-1.0, 0.0)
    """
    unwrapped = getattr(env, "unwrapped", env)
    achieved, desired = _probe_goals(unwrapped)
    rewards = np.asarray(unwrapped.compute_reward(achieved, desired, None), dtype=np.float64)
    if rewards.shape != (len(desired),):
        raise TypeError(
            f"{_env_name(env)}: compute_reward must be vectorised over leading batch dimensions (the GoalEnv "
            f"contract); for {len(desired)} goal pairs it returned shape {rewards.shape}."
        )
    if not np.isfinite(rewards).all():
        return None
    success = float(rewards[0]) + 0.0  # + 0.0: Fetch's -(d > threshold) rewards -0.0 on success
    others = {float(r) + 0.0 for r in rewards[1:]} - {success}
    if len(others) > 1:
        return None
    failure = others.pop() if others else SPARSE_CONVENTIONS.get(success)
    return None if failure is None else (failure, success)


def _terminates_on_success(env: Any) -> bool:
    """Whether ``compute_terminated`` ends an episode when the goal is reached (probed on one goal pair)."""
    compute = getattr(env, "compute_terminated", None)
    if not callable(compute):
        return False
    achieved, desired = _probe_goals(env)
    try:
        reached, missed = compute(achieved[0], desired[0], {}), compute(achieved[0], desired[-1], {})
    except Exception:  # noqa: BLE001 - an env whose compute_terminated needs more than goals: assume it does not
        logger.debug("%s: compute_terminated could not be probed", _env_name(env), exc_info=True)
        return False
    return bool(np.all(reached)) and not bool(np.any(missed))


class GoalEnvReward:
    """A gymnasium GoalEnv's own ``compute_reward`` as a dcg goal-reward function (torch in, torch out).

    Use it where dcg takes a ``reward_fn`` (:class:`dcg.transforms.ResetGoal`, :class:`dcg.transforms.HindsightRelabel`,
    evaluation) so that relabelling and evaluation agree with the env's own reward. The reward must be sparse: its two
    values are read off the env (:func:`sparse_reward_values`): ``0`` / ``-1`` for Fetch, the Shadow Hand and dcg's
    envs, ``1`` / ``0`` for PointMaze and AntMaze. :meth:`success` is "the reward is the success value", and
    :attr:`reward_range` the two values in order. A dense reward (the ``...Dense`` ids) is refused: HER's relabelled
    rewards and dcg's coverage need a success test.

    Args:
        env (gymnasium.Env): the env, or any wrapper of it; ``env.unwrapped.compute_reward(achieved, desired, info)``
            must accept batched numpy arrays (as gymnasium-robotics' and dcg's envs do).

    Keyword Args:
        success_reward (float, optional): the reward the caller expects on success (``0.0`` or ``1.0``); if the
            env's differs, a ``ValueError`` says so. Default: whatever the env's is.

    Attributes:
        success_reward, failure_reward (float): the env's two reward values.
        reward_range (tuple of float): ``(lowest, highest)`` reward.
        terminates_on_success (bool): whether the env's ``compute_terminated`` ends an episode at its goal (episodic
            Maze envs, ``continuing_task=False``); relabelling then has to recompute ``terminated`` too
            (``HindsightRelabel(..., terminate_on_success=True)``).

    Raises:
        TypeError: if the env has no ``compute_reward``.
        ValueError: if its reward is not sparse, or is not ``success_reward`` on success.

    Examples:
        >>> import gymnasium, torch
        >>> import dcg  # registers dcg/CrossGrid-v0
        >>> from dcg.reward import GoalEnvReward
        >>> reward_fn = GoalEnvReward(gymnasium.make("dcg/CrossGrid-v0"))
        >>> reward_fn(torch.zeros(2, 2), torch.tensor([[0.0, 0.1], [0.5, 0.5]]))
        tensor([[ 0.],
                [-1.]])
        >>> reward_fn.reward_range, reward_fn.success(torch.zeros(1, 2), torch.zeros(1, 2))
        ((-1.0, 0.0), tensor([True]))
        >>> GoalEnvReward(gymnasium.make("dcg/CrossGrid-v0"), success_reward=1.0)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
            ...
        ValueError: dcg/CrossGrid-v0 rewards 0.0 when its goal is reached and -1.0 otherwise, not 1.0 ...
    """

    def __init__(self, env: Any, *, success_reward: float | None = None) -> None:
        unwrapped = getattr(env, "unwrapped", env)
        compute = getattr(unwrapped, "compute_reward", None)
        if compute is None:
            raise TypeError(f"env must be a gymnasium GoalEnv with compute_reward, got {env!r}.")
        name = _env_name(env)
        values = sparse_reward_values(unwrapped)
        if values is None:
            raise ValueError(
                f"{name}'s compute_reward is not a sparse goal reward (two values, one when the goal is reached): "
                "dcg's relabelled rewards, success and coverage need one. Use the env's sparse variant (e.g. "
                "FetchReach-v4, not FetchReachDense-v4; PointMaze_UMaze-v3, not PointMaze_UMazeDense-v3)."
            )
        failure, success = values
        if success_reward is not None and float(success_reward) != success:
            raise ValueError(
                f"{name} rewards {success} when its goal is reached and {failure} otherwise, not "
                f"{float(success_reward)} on success as declared: with that convention every step would be taken for "
                f"{'a success' if float(success_reward) == failure else 'a failure'}. Leave success_reward out to "
                "use the env's."
            )
        self._compute = compute
        self.name = name
        self.success_reward, self.failure_reward = success, failure
        self._midpoint = (success + failure) / 2
        self.terminates_on_success = _terminates_on_success(unwrapped)
        logger.debug("%s: sparse reward %s on success, %s otherwise", name, success, failure)

    @property
    def reward_range(self) -> tuple[float, float]:
        """``(lowest, highest)`` reward: ``(-1.0, 0.0)`` or ``(0.0, 1.0)``."""
        return (min(self.failure_reward, self.success_reward), max(self.failure_reward, self.success_reward))

    def __call__(self, achieved: torch.Tensor, desired: torch.Tensor) -> torch.Tensor:
        """The env's reward ``[..., 1]`` (float32) of achieved against desired goals ``[..., goal_dim]``."""
        reward = self._compute(achieved.detach().cpu().numpy(), desired.detach().cpu().numpy(), None)
        return torch.as_tensor(reward, dtype=torch.float32, device=achieved.device).reshape(*achieved.shape[:-1], 1)

    def success(self, achieved: torch.Tensor, desired: torch.Tensor) -> torch.Tensor:
        """A bool tensor ``[...]``: ``True`` where the reward is the env's success value."""
        reward = self(achieved, desired).squeeze(-1)
        if self.success_reward > self.failure_reward:
            return reward > self._midpoint
        return reward < self._midpoint

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name}, success_reward={self.success_reward})"
