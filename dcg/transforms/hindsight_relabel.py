"""The replay-buffer transform that applies :class:`dcg.samplers.HindsightSampler`'s hindsight goals."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from tensordict import NestedKey, TensorDictBase
from torchrl.envs.transforms import Transform

from dcg.reward import GoalReward
from dcg.samplers.hindsight import HindsightSampler, _as_key

__all__ = ["HindsightRelabel"]


class HindsightRelabel(Transform):
    """Writes hindsight goals into a sampled batch and recomputes its reward; the first transform of the buffer.

    For the rows that the paired :class:`~dcg.samplers.HindsightSampler` chose to relabel, the goal entries
    (``desired_goal`` and ``("next", "desired_goal")`` by default) become the hindsight goal, the reward is
    recomputed from ``("next", "achieved_goal")`` and the new goal with ``reward_fn``, ``("next", "success")`` is
    recomputed when present, and a boolean ``relabelled`` entry (``[B, 1]``) marks the rows. Other rows are left
    as stored. Because it runs before the buffer's other transforms, a ``CatTensors`` or normaliser placed after it
    sees the new goals (see the example of :class:`~dcg.samplers.HindsightSampler`).

    Done flags of relabelled rows: with ``terminate_on_success=False`` (default) they are kept as stored, which is
    right for envs that never terminate on success (the thesis's grids and gymnasium-robotics' tasks: episodes end
    by truncation only, so a reached hindsight goal does not end the episode and the critic still bootstraps). With
    ``terminate_on_success=True``, ``terminated`` becomes the recomputed success and ``done`` becomes
    ``terminated | truncated``, for envs that end an episode when its goal is reached.

    Args:
        sampler (HindsightSampler): the buffer's sampler.
        reward_fn (GoalReward or callable): the goal reward; a callable maps ``(achieved, desired)`` to a reward of
            shape ``[..., 1]`` and, without a ``success`` method, success is taken to be ``reward == 0``.

    Keyword Args:
        goal_keys (sequence of NestedKey): the entries that receive the goal; missing ones are skipped, but at least
            one must be present. Default ``("desired_goal", ("next", "desired_goal"))``.
        achieved_goal_key (NestedKey, optional): the achieved goal the reward is computed from. Default: the
            sampler's ``achieved_goal_key``.
        reward_key (NestedKey): default ``("next", "reward")``.
        success_key (NestedKey): updated if present. Default ``("next", "success")``.
        relabelled_key (NestedKey): the mark written. Default ``"relabelled"``.
        terminate_on_success (bool): see above. Default ``False``.
        done_key, terminated_key, truncated_key (NestedKey): used when ``terminate_on_success``.

    Examples:
        See :class:`dcg.samplers.HindsightSampler`.
    """

    def __init__(
        self,
        sampler: HindsightSampler,
        reward_fn: GoalReward | Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
        *,
        goal_keys: Sequence[NestedKey] = ("desired_goal", ("next", "desired_goal")),
        achieved_goal_key: NestedKey | None = None,
        reward_key: NestedKey = ("next", "reward"),
        success_key: NestedKey = ("next", "success"),
        relabelled_key: NestedKey = "relabelled",
        terminate_on_success: bool = False,
        done_key: NestedKey = ("next", "done"),
        terminated_key: NestedKey = ("next", "terminated"),
        truncated_key: NestedKey = ("next", "truncated"),
    ) -> None:
        if not isinstance(sampler, HindsightSampler):
            raise TypeError(f"sampler must be a dcg HindsightSampler, got {type(sampler).__name__}.")
        if not callable(reward_fn):
            raise TypeError(
                f"reward_fn must be a GoalReward or a callable (achieved, desired) -> reward, got {reward_fn!r}."
            )
        goal_keys = [_as_key(k) for k in goal_keys]
        if not goal_keys:
            raise ValueError("goal_keys must name at least one entry.")
        super().__init__(in_keys=[], out_keys=[])
        self.sampler = sampler
        self.reward_fn = reward_fn
        self.goal_keys = goal_keys
        self.achieved_goal_key = _as_key(achieved_goal_key) if achieved_goal_key is not None else None
        self.reward_key = _as_key(reward_key)
        self.success_key = _as_key(success_key)
        self.relabelled_key = _as_key(relabelled_key)
        self.terminate_on_success = bool(terminate_on_success)
        self.done_key = _as_key(done_key)
        self.terminated_key = _as_key(terminated_key)
        self.truncated_key = _as_key(truncated_key)

    def _success(self, achieved: torch.Tensor, goal: torch.Tensor, reward: torch.Tensor) -> torch.Tensor:
        success_fn = getattr(self.reward_fn, "success", None)
        if success_fn is not None:
            return success_fn(achieved, goal)
        return reward == 0

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        # Runs for every sampled batch: each entry is read once and updated in place with one torch.where (the
        # sample's tensors are fresh copies gathered from the storage, never views of it).
        if tensordict.ndim != 1:
            raise ValueError(
                f"HindsightRelabel expects a [batch] sample, got batch size {tuple(tensordict.batch_size)}."
            )
        relabelling = self.sampler.take_relabelling(tensordict.batch_size[0])
        goals, relabel = relabelling.goals, relabelling.relabel
        device = tensordict.device
        if device is not None and goals.device != device:
            relabel, goals = relabel.to(device), goals.to(device)
        masks: dict[int, torch.Tensor] = {}

        def merge(key: NestedKey, old: torch.Tensor, new: torch.Tensor) -> None:
            mask = masks.get(old.ndim)
            if mask is None:
                mask = masks[old.ndim] = relabel.view(-1, *[1] * (old.ndim - 1))
            if new.shape != old.shape:
                new = new.reshape(old.shape)
            if new.dtype != old.dtype:
                new = new.to(old.dtype)
            torch.where(mask, new, old, out=old)

        olds = [(key, tensordict.get(key, None)) for key in self.goal_keys]
        olds = [(key, old) for key, old in olds if old is not None]
        if not olds:
            raise KeyError(f"HindsightRelabel found none of the goal entries {self.goal_keys} in the sample.")
        for key, old in olds:
            if old.shape != goals.shape:
                raise ValueError(
                    f"the goal entry {key!r} has shape {tuple(old.shape)} but the hindsight goals read "
                    f"from {self.sampler.achieved_goal_key!r} have shape {tuple(goals.shape)}: achieved and desired "
                    "goals must have the same shape."
                )
            merge(key, old, goals)
        achieved_key = self.achieved_goal_key or self.sampler.achieved_goal_key
        old_reward = tensordict.get(self.reward_key, None)
        if old_reward is None:
            raise KeyError(f"HindsightRelabel recomputes {self.reward_key!r}, not in the sample.")
        both = getattr(self.reward_fn, "reward_and_success", None)
        if both is not None and achieved_key == self.sampler.achieved_goal_key:
            # the sampler read these rows' achieved goals: rewards computed once for the batches it drew together
            reward, success = self.sampler.take_rewards(both)
            if device is not None and reward.device != device:
                reward, success = reward.to(device), success.to(device)
        else:
            achieved = tensordict.get(achieved_key, None)
            if achieved is None:
                raise KeyError(f"HindsightRelabel computes the reward from {achieved_key!r}, not in the sample.")
            if both is not None:  # one distance computation for both
                reward, success = both(achieved, goals)
            else:
                reward = self.reward_fn(achieved, goals)
                success = self._success(achieved, goals, reward)
        merge(self.reward_key, old_reward, reward)
        old_success = tensordict.get(self.success_key, None)
        if old_success is not None:
            merge(self.success_key, old_success, success)
        if self.terminate_on_success:
            terminated = tensordict.get(self.terminated_key)
            merge(self.terminated_key, terminated, success)
            truncated = tensordict.get(self.truncated_key, torch.zeros_like(terminated))
            tensordict.set(self.done_key, tensordict.get(self.terminated_key) | truncated)
        tensordict.set(self.relabelled_key, relabel.unsqueeze(-1))
        return tensordict

    _call = forward

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict

    def __repr__(self) -> str:
        return f"{type(self).__name__}(sampler={self.sampler!r}, reward_fn={self.reward_fn!r})"
