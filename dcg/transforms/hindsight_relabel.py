"""The relabelling that applies :class:`dcg.samplers.HindsightSampler`'s hindsight goals to a sample."""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence

import torch
from tensordict import NestedKey, TensorDictBase
from torchrl.envs.transforms import Compose, Transform

from dcg._compat import transform_holder
from dcg.reward import GoalReward
from dcg.samplers.hindsight import INFO_KEY, HindsightSampler, _as_key, _reward_and_success, info_keys

__all__ = ["HindsightRelabel"]

logger = logging.getLogger(__name__)

_MISMATCH_TOLERANCE = 0.01
"""The fraction of sampled rows whose stored reward may differ from ``reward_fn``'s (float32 goals at the threshold)."""


class HindsightRelabel(Transform):
    """Writes a sample's hindsight goals into it and recomputes its reward, from the sampler's info entries.

    :class:`~dcg.samplers.HindsightSampler` hands each sample's hindsight goals, relabel mask (and, given a
    ``reward_fn``, rewards) to the buffer in the sample's info, which a ``TensorDictReplayBuffer`` writes into the
    sample under ``info_key`` (``"hindsight"``). For the rows to relabel, this transform sets the goal entries
    (``desired_goal`` and ``("next", "desired_goal")`` by default) to the hindsight goal, recomputes the reward from
    ``("next", "achieved_goal")`` and the new goal with ``reward_fn``, recomputes ``("next", "success")`` when
    present, and marks the rows in a boolean ``relabelled`` entry (``[B, 1]``); other rows are left as stored. The
    info entries are removed from the sample.

    Where it runs: :class:`dcg.buffers.HindsightReplayBuffer` calls :meth:`relabel` on every sample before the
    buffer's own transforms, which is the way to use it. On its own, call it on what a plain
    ``TensorDictReplayBuffer(sampler=HindsightSampler(...))`` samples, first in a ``Compose`` of whatever reads the
    goal (``Compose(HindsightRelabel(reward), CatTensors(...))(buffer.sample())``). It cannot be a transform *of*
    such a buffer: TorchRL writes the sampler's info into the sample after the buffer's transforms, so it would find
    no goals (it says so, with these two fixes).

    Done flags of relabelled rows: with ``terminate_on_success=False`` (default) they are kept as stored, which is
    right for envs that never terminate on success (the thesis's grids and gymnasium-robotics' tasks: episodes end
    by truncation only, so a reached hindsight goal does not end the episode and the critic still bootstraps). With
    ``terminate_on_success=True``, ``terminated`` becomes the recomputed success and ``done`` becomes
    ``terminated | truncated``, for envs that end an episode when its goal is reached.

    Checks of the data, at the first sample (``check_data=True``, default), each a ``ValueError`` that says what to
    do:

    * no entry may be *derived from the goal* before the relabelling: a ``[B, d]`` entry other than the goal entries
      that holds the goal in some of its columns. Relabelling rewrites the goal entries only, so such an entry would
      keep the pre-relabel goal and the networks reading it would train on wrong targets, silently. Made by a
      transform placed before this one, the order is wrong (the message names the transform); stored with the data
      (a ``CatTensors(["observation", "desired_goal"], "obs_goal")`` in the env), store the data without it and
      compute it after the relabelling; or name it in ``goal_keys`` if it *is* a goal;
    * ``reward_fn`` must give the stored rewards (for all but 1 % of the rows, the float32 goals at the threshold):
      otherwise relabelled rows would get ``reward_fn``'s rewards and the others the env's, two conventions mixed
      (say ``GoalReward``'s ``0`` / ``-1`` on a PointMaze, whose reward is ``1`` / ``0``).

    Args:
        reward_fn (GoalReward or callable): the goal reward; a callable maps ``(achieved, desired)`` to a reward of
            shape ``[..., 1]`` and, without a ``success`` method, success is taken to be ``reward == 0``. When the
            info holds rewards (the sampler was given ``reward_fn``), those are used: give both the same function.

    Keyword Args:
        goal_keys (sequence of NestedKey): the entries that receive the goal; missing ones are skipped, but at least
            one must be present. Default ``("desired_goal", ("next", "desired_goal"))``.
        achieved_goal_key (NestedKey): the achieved goal the reward is computed from. Default
            ``("next", "achieved_goal")``.
        info_key (NestedKey): where the sampler's info entries are in the sample. Default ``"hindsight"``.
        reward_key (NestedKey): default ``("next", "reward")``.
        success_key (NestedKey): updated if present. Default ``("next", "success")``.
        relabelled_key (NestedKey): the mark written. Default ``"relabelled"``.
        terminate_on_success (bool): see above. Default ``False``.
        done_key, terminated_key, truncated_key (NestedKey): used when ``terminate_on_success``.
        check_data (bool): check the data at the first sample (see above). Default ``True``.

    Examples:
        The pipeline is in :class:`dcg.buffers.HindsightReplayBuffer`'s and :class:`dcg.samplers.HindsightSampler`'s
        examples. A goal-derived entry made before the relabelling is caught at the first sample:

        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> from torchrl.envs import CatTensors, Compose
        >>> from dcg.reward import GoalReward
        >>> from dcg.samplers import HindsightSampler
        >>> from dcg.transforms import HindsightRelabel
        >>> buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(100), sampler=HindsightSampler(k=4), batch_size=8)
        >>> T, goal = 10, torch.rand(10, 2)
        >>> pos = torch.linspace(0, 1, T + 1)[:, None].expand(T + 1, 2)
        >>> episode = TensorDict(
        ...     {
        ...         "observation": pos[:-1], "desired_goal": goal,
        ...         "next": {"achieved_goal": pos[1:], "reward": -torch.ones(T, 1),
        ...                  "done": torch.arange(T)[:, None] == T - 1},
        ...     },
        ...     batch_size=[T],
        ... )
        >>> _ = buffer.extend(episode)
        >>> cat = CatTensors(["observation", "desired_goal"], "obs_goal", del_keys=False, sort=False)
        >>> Compose(cat, HindsightRelabel(GoalReward(0.02)))(buffer.sample())  # doctest: +ELLIPSIS
        Traceback (most recent call last):
            ...
        ValueError: HindsightRelabel: the entry 'obs_goal' holds the goal 'desired_goal' ... the order is wrong...
    """

    def __init__(
        self,
        reward_fn: GoalReward | Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
        *,
        goal_keys: Sequence[NestedKey] = ("desired_goal", ("next", "desired_goal")),
        achieved_goal_key: NestedKey = ("next", "achieved_goal"),
        info_key: NestedKey = INFO_KEY,
        reward_key: NestedKey = ("next", "reward"),
        success_key: NestedKey = ("next", "success"),
        relabelled_key: NestedKey = "relabelled",
        terminate_on_success: bool = False,
        done_key: NestedKey = ("next", "done"),
        terminated_key: NestedKey = ("next", "terminated"),
        truncated_key: NestedKey = ("next", "truncated"),
        check_data: bool = True,
    ) -> None:
        if isinstance(reward_fn, HindsightSampler):
            raise TypeError(
                "HindsightRelabel takes the reward, not the sampler: the goals travel in the sample's info now. Use "
                "dcg.buffers.HindsightReplayBuffer(storage, reward_fn=..., strategy=..., k=...), or "
                "HindsightRelabel(reward_fn) on what a buffer with a HindsightSampler samples."
            )
        if not callable(reward_fn):
            raise TypeError(
                f"reward_fn must be a GoalReward or a callable (achieved, desired) -> reward, got {reward_fn!r}."
            )
        goal_keys = [_as_key(k) for k in goal_keys]
        if not goal_keys:
            raise ValueError("goal_keys must name at least one entry.")
        super().__init__(in_keys=[], out_keys=[])
        self.reward_fn = reward_fn
        self.goal_keys = goal_keys
        self.achieved_goal_key = _as_key(achieved_goal_key)
        self.info_key = _as_key(info_key)
        self._info_keys = info_keys(self.info_key)
        self.reward_key = _as_key(reward_key)
        self.success_key = _as_key(success_key)
        self.relabelled_key = _as_key(relabelled_key)
        self.terminate_on_success = bool(terminate_on_success)
        self.done_key = _as_key(done_key)
        self.terminated_key = _as_key(terminated_key)
        self.truncated_key = _as_key(truncated_key)
        self.check_data = bool(check_data)
        self._checked = False

    # -- checks of the stored data (first sample) ---------------------------------------------------------------
    def _goal_derived_entries(self, tensordict: TensorDictBase, goal_entries: list) -> list[tuple]:
        """``(entry, goal entry, first column)`` for each stored ``[B, d]`` entry that holds a stored goal."""
        known = {*self.goal_keys, self.achieved_goal_key, self.reward_key, self.success_key}
        known |= {self.relabelled_key, self.done_key, self.terminated_key, self.truncated_key}
        info = self.info_key if isinstance(self.info_key, tuple) else (self.info_key,)
        found = []
        batch = tensordict.batch_size[0]
        for key, value in tensordict.items(include_nested=True, leaves_only=True):
            key = _as_key(key)
            if (
                key in known
                or (isinstance(key, tuple) and key[: len(info)] == info)
                or key == self.info_key
                or not isinstance(value, torch.Tensor)
                or not value.is_floating_point()
            ):
                continue
            if value.ndim != 2 or value.shape[0] != batch:
                continue
            for goal_key, goal in goal_entries:
                width = goal.shape[-1]
                if goal.ndim != 2 or value.shape[-1] < width or len(torch.unique(goal, dim=0)) < 2:
                    continue  # a constant goal cannot be told from a constant column
                windows = value.unfold(-1, width, 1)  # [B, columns - width + 1, width]
                same = (windows == goal.to(value.dtype)[:, None, :]).all(-1).all(0)
                if same.any():
                    found.append((key, goal_key, int(same.nonzero()[0, 0])))
                    break
        return found

    def _earlier_transforms(self) -> list[Transform]:
        """The transforms that run before this one in the ``Compose`` holding it (none outside a ``Compose``)."""
        container = transform_holder(self)
        if not isinstance(container, Compose):
            return []
        earlier = []
        for transform in container.transforms:
            if transform is self:
                return earlier
            earlier.append(transform)
        return []

    def _check_stored(self, tensordict: TensorDictBase, goal_entries: list) -> None:
        derived = self._goal_derived_entries(tensordict, goal_entries)
        if derived:
            key, goal_key, start = derived[0]
            width = tensordict.get(goal_key).shape[-1]
            where = f"{key!r} holds the goal {goal_key!r} in its columns {start}:{start + width}"
            for transform in self._earlier_transforms():
                if key in [_as_key(k) for k in getattr(transform, "out_keys", [])]:
                    name = type(transform).__name__
                    raise ValueError(
                        f"HindsightRelabel: the entry {where} and is made by {name}(...), which runs before "
                        f"HindsightRelabel: the order is wrong. It would be computed from the pre-relabel goal and "
                        f"whatever reads it (the critic) would train on wrong targets. Put HindsightRelabel first: "
                        f"Compose(HindsightRelabel(...), {name}(...)), or let dcg.buffers.HindsightReplayBuffer "
                        f"(transform={name}(...)) run it before your transforms."
                    )
            others = f" (and {[d[0] for d in derived[1:]]})" if len(derived) > 1 else ""
            raise ValueError(
                f"HindsightRelabel: the stored entry {where}{others}. Relabelling rewrites the goal entries "
                f"{self.goal_keys} only, so this entry would keep the pre-relabel goal and whatever reads it (the "
                "critic) would train on wrong targets. Store the data without it (buffer.extend(data.exclude(...))) "
                "and compute it after the relabelling (dcg.buffers.HindsightReplayBuffer(transform=CatTensors(...)), "
                "which relabels before its transforms), or add it to goal_keys if it is a goal itself. "
                "check_data=False skips this check."
            )
        achieved_key = self.achieved_goal_key
        stored, achieved = tensordict.get(self.reward_key, None), tensordict.get(achieved_key, None)
        if stored is None or achieved is None:
            return  # forward says what is missing
        goal_key, goal = goal_entries[-1]  # ("next", "desired_goal") by default: the goal the step was rewarded for
        with torch.no_grad():
            recomputed = self.reward_fn(achieved, goal)
        recomputed = recomputed.reshape(stored.shape).to(stored.dtype)
        differ = int((recomputed != stored).sum())
        if differ > _MISMATCH_TOLERANCE * stored.numel():
            values = lambda x: sorted({float(v) for v in x.reshape(-1).tolist()})  # noqa: E731
            raise ValueError(
                f"HindsightRelabel: reward_fn does not give the stored rewards ({differ} of {stored.numel()} sampled "
                f"rows differ): the stored {self.reward_key!r} takes the values {values(stored)[:6]}, reward_fn"
                f"({achieved_key!r}, {goal_key!r}) gives {values(recomputed)[:6]}. Relabelled rows would get "
                "reward_fn's rewards and the others the stored ones: two reward conventions mixed. Pass the env's own "
                "reward (dcg.reward.GoalEnvReward(env) for a gymnasium GoalEnv, the env's reward_fn for dcg's grids), "
                "or check_data=False if the stored rewards are meant to differ (e.g. shaped rewards)."
            )
        logger.debug("HindsightRelabel: stored data checked (no goal-derived entry, rewards agree)")

    def _info(self, tensordict: TensorDictBase) -> dict:
        """The sampler's info entries, read from (and removed from) the sample."""
        info = tensordict.get(self.info_key, None)
        if info is None:
            raise RuntimeError(
                f"HindsightRelabel found no hindsight goals in the sample (no {self.info_key!r} entry). The goals "
                "travel in the info of a HindsightSampler's sample, which a TensorDictReplayBuffer writes into the "
                "sample *after* its transforms, so HindsightRelabel cannot be one of them: the order is wrong. Use "
                "dcg.buffers.HindsightReplayBuffer(storage, reward_fn, strategy=..., k=..., transform=<yours>), which "
                "relabels before your transforms, or call HindsightRelabel on buffer.sample()'s output (first in a "
                "Compose with whatever reads the goal)."
            )
        tensordict.del_(self.info_key)
        keys = self._info_keys
        return {keys[name]: info.get(keys[name][-1]) for name in keys if keys[name][-1] in info.keys()}

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Relabel a sample that holds the sampler's info entries (see above)."""
        return self.relabel(tensordict, self._info(tensordict))

    _call = forward

    def relabel(self, tensordict: TensorDictBase, info: Mapping[NestedKey, torch.Tensor]) -> TensorDictBase:
        """Relabel ``tensordict`` in place with the hindsight data of ``info`` (a :class:`HindsightSampler`'s
        sample info, keys of :func:`dcg.samplers.hindsight.info_keys`); returns it.

        Raises:
            ValueError / KeyError: naming the entry, if the sample does not fit the goals (see the class doc).
        """
        # Runs for every sampled batch: each entry is read once and updated in place with one torch.where (the
        # sample's tensors are fresh copies gathered from the storage, never views of it).
        if tensordict.ndim != 1:
            raise ValueError(
                f"HindsightRelabel expects a [batch] sample, got batch size {tuple(tensordict.batch_size)}."
            )
        keys = self._info_keys
        goals, relabel = info.get(keys["goal"]), info.get(keys["relabel"])
        if goals is None or relabel is None:
            raise KeyError(f"HindsightRelabel needs the info entries {keys['goal']!r} and {keys['relabel']!r}.")
        batch = tensordict.batch_size[0]
        if len(relabel) != batch:
            raise RuntimeError(
                f"HindsightRelabel got a batch of {batch} rows but the sampler drew {len(relabel)}: a transform "
                "before it changed the batch. Relabel first."
            )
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
                    f"the goal entry {key!r} has shape {tuple(old.shape)} but the hindsight goals have shape "
                    f"{tuple(goals.shape)}: achieved and desired goals must have the same shape."
                )
        if self.check_data and not self._checked:
            self._check_stored(tensordict, olds)
            self._checked = True
        for key, old in olds:
            merge(key, old, goals)
        old_reward = tensordict.get(self.reward_key, None)
        if old_reward is None:
            raise KeyError(f"HindsightRelabel recomputes {self.reward_key!r}, not in the sample.")
        reward, success = info.get(keys["reward"]), info.get(keys["success"])
        if reward is not None and success is not None:  # the sampler computed them for the batches it drew together
            if device is not None and reward.device != device:
                reward, success = reward.to(device), success.to(device)
        else:
            achieved = tensordict.get(self.achieved_goal_key, None)
            if achieved is None:
                raise KeyError(
                    f"HindsightRelabel computes the reward from {self.achieved_goal_key!r}, not in the sample."
                )
            reward, success = _reward_and_success(self.reward_fn, achieved, goals)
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

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict

    def __repr__(self) -> str:
        return f"{type(self).__name__}(reward_fn={self.reward_fn!r})"
