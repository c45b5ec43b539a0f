"""HER as one replay buffer: :class:`HindsightReplayBuffer`, whose sampler hands the hindsight goals to the
relabelling in the sample's info, and whose relabelling runs before the user's transforms."""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from typing import Any

import torch
from tensordict import NestedKey, TensorDictBase
from torchrl.data import TensorDictReplayBuffer
from torchrl.data.replay_buffers.storages import Storage, TensorStorage
from torchrl.data.replay_buffers.utils import pin_memory_output
from torchrl.data.replay_buffers.writers import RoundRobinWriter
from torchrl.envs import CatTensors, Compose, Transform

from dcg._compat import sample_rows
from dcg.reward import GoalReward
from dcg.samplers.hindsight import HindsightSampler, HindsightStrategy, _as_key, info_keys
from dcg.transforms.hindsight_relabel import HindsightRelabel

__all__ = ["HindsightReplayBuffer"]

logger = logging.getLogger(__name__)


def _is_next(key: NestedKey) -> bool:
    return isinstance(key, tuple) and len(key) > 1 and key[0] == "next"


def _strip_next(key: NestedKey) -> NestedKey:
    return _as_key(key[1:]) if _is_next(key) else key


def _flatten(transform: Transform | Sequence[Transform] | None) -> list[Transform]:
    if transform is None:
        return []
    if isinstance(transform, Compose):
        return [t for inner in transform.transforms for t in _flatten(inner)]
    if isinstance(transform, Transform):
        return [transform]
    if isinstance(transform, Sequence):
        return [t for inner in transform for t in _flatten(inner)]
    raise TypeError(f"transform must be a torchrl Transform or a list of them, got {type(transform).__name__}.")


def _keys(transform: Transform, name: str) -> list[NestedKey]:
    return [_as_key(k) for k in (getattr(transform, name, None) or [])]


class HindsightReplayBuffer(TensorDictReplayBuffer):
    """A TorchRL replay buffer with hindsight experience replay (HER) built in, which cannot be wired wrongly.

    It is a :class:`~torchrl.data.TensorDictReplayBuffer` whose sampler is a :class:`~dcg.samplers.HindsightSampler`
    (uniform transitions, hindsight goals from the same trajectory) and whose every sample is relabelled by a
    :class:`~dcg.transforms.HindsightRelabel` (goals, rewards, success, the ``relabelled`` mark) *before* the
    buffer's own ``transform``: entries computed from the goal there (a ``CatTensors`` of observation and goal, a
    goal normaliser) always see the relabelled goal. The sampler hands the goals to the relabelling in the sample's
    info, the way TorchRL's samplers hand per-sample data to their buffer; the info entries are consumed (the
    sample holds ``index`` and ``relabelled``, not the goals twice).

    Checked when the buffer is built (``ValueError`` / ``TypeError`` naming the fix), not at the first sample:

    * the storage is a 1-D TensorDict storage (``LazyTensorStorage``, ``LazyMemmapStorage``,
      :class:`~dcg.storages.IndexSelectStorage`) and the writer round-robin (the trajectory bookkeeping's model);
    * no ``sampler`` is given (the buffer makes its own) and no ``HindsightRelabel`` is in ``transform`` (the buffer
      relabels);
    * every goal-derived input is made at the root *and* under ``"next"``: a transform reading ``desired_goal`` into
      ``policy_input`` needs its twin reading ``("next", "desired_goal")`` into ``("next", "policy_input")``, or
      TorchRL's losses, which read the next input to bootstrap, would find none or a stale one. ``goal_input=``
      builds both twins for you.

    At the first sample the relabelling checks the stored data (no stored goal-derived entry, ``reward_fn`` gives
    the stored rewards; see :class:`~dcg.transforms.HindsightRelabel`).

    Args:
        storage (Storage): a 1-D TensorDict storage of single transitions (extend with ``data.reshape(-1)``).
        reward_fn (GoalReward or callable): the goal reward, ``reward_fn(achieved, desired) -> [..., 1]`` (the env's
            own: ``env.reward_fn`` for dcg's grids, :class:`dcg.reward.GoalEnvReward` for a gymnasium GoalEnv).

    Keyword Args:
        strategy (HindsightStrategy or str): ``"future"`` (default), ``"final"``, ``"episode"`` or ``"random"``.
        k (int, optional): relabelled goals per real one (``relabel_ratio = k / (k + 1)``).
        relabel_ratio (float, optional): the share of relabelled rows; default ``0.8`` (``k = 4``). Not with ``k``.
        transform (Transform or list of Transform, optional): the user's transforms, run on every sample after the
            relabelling.
        goal_input (NestedKey, optional): build ``CatTensors(goal_input_keys, goal_input)`` and its twin under
            ``"next"`` (run after the relabelling, before ``transform``), the input of networks that read one tensor.
            Modules reading ``observation`` and ``desired_goal`` as two ``in_keys`` need none.
        goal_input_keys (sequence of NestedKey): what ``goal_input`` concatenates, in order. Default
            ``("observation", "desired_goal")``.
        batch_size (int, optional): the default sample size.
        goal_keys, achieved_goal_key, terminate_on_success, check_data: as for
            :class:`~dcg.transforms.HindsightRelabel`.
        traj_key, done_key, batches_ahead: as for :class:`~dcg.samplers.HindsightSampler`.
        **kwargs: passed to :class:`~torchrl.data.TensorDictReplayBuffer` (``writer``, ``prefetch``,
            ``generator``, ``pin_memory``, ...).

    Attributes:
        hindsight_sampler (HindsightSampler): the buffer's sampler.
        relabelling (HindsightRelabel): what relabels each sample.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage
        >>> from dcg.buffers import HindsightReplayBuffer
        >>> from dcg.reward import GoalReward
        >>> buffer = HindsightReplayBuffer(
        ...     LazyTensorStorage(1000), GoalReward(0.02), strategy="future", k=4, goal_input="policy_input",
        ...     batch_size=32,
        ... )
        >>> T = 10  # one episode of a point walking along x
        >>> pos = torch.linspace(0, 1, T + 1)[:, None].expand(T + 1, 2)
        >>> far = torch.full((T, 2), 5.0)
        >>> episode = TensorDict(
        ...     {
        ...         "observation": pos[:-1], "desired_goal": far,
        ...         "collector": {"traj_ids": torch.zeros(T, dtype=torch.long)},
        ...         "next": {"observation": pos[1:], "achieved_goal": pos[1:], "desired_goal": far,
        ...                  "reward": -torch.ones(T, 1), "done": torch.arange(T)[:, None] == T - 1},
        ...     },
        ...     batch_size=[T],
        ... )
        >>> _ = buffer.extend(episode)
        >>> batch = buffer.sample()
        >>> relabelled = batch["relabelled"].squeeze(-1)
        >>> bool((batch["desired_goal"][relabelled] <= 1).all())  # hindsight goals come from the trajectory
        True
        >>> bool((batch["next", "policy_input"][:, -2:] == batch["desired_goal"]).all())  # made from the new goal
        True

        A goal-derived input built at the root only is refused when the buffer is built:

        >>> from torchrl.envs import CatTensors
        >>> HindsightReplayBuffer(
        ...     LazyTensorStorage(10), GoalReward(0.02), transform=CatTensors(["observation", "desired_goal"], "x")
        ... )  # doctest: +ELLIPSIS
        Traceback (most recent call last):
            ...
        ValueError: HindsightReplayBuffer: the transforms make 'x' from the goal but not ('next', 'x')...
    """

    def __init__(
        self,
        storage: Storage,
        reward_fn: GoalReward | Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
        *,
        strategy: HindsightStrategy | str = HindsightStrategy.FUTURE,
        k: int | None = None,
        relabel_ratio: float | None = None,
        transform: Transform | Sequence[Transform] | None = None,
        goal_input: NestedKey | None = None,
        goal_input_keys: Sequence[NestedKey] = ("observation", "desired_goal"),
        batch_size: int | None = None,
        goal_keys: Sequence[NestedKey] = ("desired_goal", ("next", "desired_goal")),
        achieved_goal_key: NestedKey = ("next", "achieved_goal"),
        terminate_on_success: bool = False,
        check_data: bool = True,
        traj_key: NestedKey = ("collector", "traj_ids"),
        done_key: NestedKey = ("next", "done"),
        batches_ahead: int = 20,
        **kwargs: Any,
    ) -> None:
        if "sampler" in kwargs:
            raise TypeError(
                "HindsightReplayBuffer makes its own HindsightSampler: pass strategy= and k= (or relabel_ratio=) "
                "instead of sampler=."
            )
        if not isinstance(storage, TensorStorage):
            raise TypeError(
                "HindsightReplayBuffer needs a TensorDict storage (LazyTensorStorage, LazyMemmapStorage or "
                f"dcg.storages.IndexSelectStorage), got {type(storage).__name__}."
            )
        if getattr(storage, "ndim", 1) != 1:
            raise ValueError(
                "HindsightReplayBuffer needs a 1-D storage of single transitions (ndim=1; extend with "
                f"data.reshape(-1)), got a storage with ndim={storage.ndim}."
            )
        writer = kwargs.get("writer")
        if writer is not None and not isinstance(writer, RoundRobinWriter):
            raise TypeError(
                "HindsightReplayBuffer needs a round-robin writer (the default), whose writes keep each "
                f"trajectory's steps in write order; got {type(writer).__name__}."
            )
        sampler = HindsightSampler(
            strategy=strategy,
            k=k,
            relabel_ratio=relabel_ratio,
            achieved_goal_key=achieved_goal_key,
            traj_key=traj_key,
            done_key=done_key,
            batches_ahead=batches_ahead,
            reward_fn=reward_fn,
        )
        relabelling = HindsightRelabel(
            reward_fn,
            goal_keys=goal_keys,
            achieved_goal_key=achieved_goal_key,
            info_key=sampler.info_key,
            terminate_on_success=terminate_on_success,
            check_data=check_data,
        )
        transforms = _flatten(transform)
        if any(isinstance(t, HindsightRelabel) for t in transforms):
            raise ValueError(
                "HindsightReplayBuffer relabels every sample itself, before its transforms: remove the "
                "HindsightRelabel from transform=."
            )
        if goal_input is not None:
            goal_input, inputs = _as_key(goal_input), [_as_key(k) for k in goal_input_keys]
            if _is_next(goal_input) or any(_is_next(k) for k in inputs):
                raise ValueError(
                    "goal_input and goal_input_keys name root entries; the buffer builds the ('next', ...) twin."
                )
            twin = ("next", *((goal_input,) if isinstance(goal_input, str) else goal_input))
            transforms = [
                CatTensors(inputs, goal_input, del_keys=False, sort=False),
                CatTensors(
                    [("next", *((k,) if isinstance(k, str) else k)) for k in inputs], twin, del_keys=False, sort=False
                ),
                *transforms,
            ]
        self._check_goal_inputs(transforms, relabelling.goal_keys)
        super().__init__(
            storage=storage, sampler=sampler, transform=Compose(*transforms), batch_size=batch_size, **kwargs
        )
        self.hindsight_sampler = sampler
        self.relabelling = relabelling
        self._info_keys = list(info_keys(sampler.info_key).values())

    @staticmethod
    def _check_goal_inputs(transforms: list[Transform], goal_keys: list[NestedKey]) -> None:
        """Every entry a transform derives from the root goal has its twin derived from the next goal, and back."""
        root_goals = {k for k in goal_keys if not _is_next(k)}
        next_goals = {k for k in goal_keys if _is_next(k)}
        if not root_goals or not next_goals:
            return  # only one goal entry is relabelled: nothing to pair
        from_root: dict[NestedKey, Transform] = {}
        from_next: dict[NestedKey, Transform] = {}
        for transform in transforms:
            reads = set(_keys(transform, "in_keys"))
            outs = _keys(transform, "out_keys")
            if reads & root_goals:
                from_root.update({k: transform for k in outs if not _is_next(k)})
            if reads & next_goals:
                from_next.update({_strip_next(k): transform for k in outs if _is_next(k)})
        for key in from_root.keys() - from_next.keys():
            name = type(from_root[key]).__name__
            twin = ("next", *((key,) if isinstance(key, str) else key))
            raise ValueError(
                f"HindsightReplayBuffer: the transforms make {key!r} from the goal but not {twin!r}: TorchRL's losses "
                f"read {twin!r} to bootstrap and would find none, or one made from the stale goal. Add the twin "
                f"{name}(...) reading the ('next', ...) entries into {twin!r}, or pass goal_input={key!r} (which "
                "builds both) instead of the transform."
            )
        for key in from_next.keys() - from_root.keys():
            name = type(from_next[key]).__name__
            twin = ("next", *((key,) if isinstance(key, str) else key))
            raise ValueError(
                f"HindsightReplayBuffer: the transforms make {twin!r} from the next goal but not {key!r}: the "
                f"networks' input at the root would be missing or stale. Add the twin {name}(...) reading the root "
                f"entries into {key!r}, or pass goal_input={key!r} (which builds both) instead of the transform."
            )

    def extend(self, data: TensorDictBase, *args: Any, **kwargs: Any) -> torch.Tensor:
        """Write single transitions (``[N]`` rows); a ``[n_envs, T]`` collector batch is refused with the fix."""
        if isinstance(data, TensorDictBase) and data.batch_dims != 1:
            raise ValueError(
                f"HindsightReplayBuffer stores single transitions: got a batch of shape {tuple(data.batch_size)}. "
                "Flatten it: buffer.extend(data.reshape(-1)). With Collector(..., replay_buffer=buffer), which writes "
                "for you and yields None, pass postproc=proposer.as_postproc(flatten=True): it flattens each batch "
                "and shows it to the goal proposer, which would otherwise never see the data."
            )
        return super().extend(data, *args, **kwargs)

    @pin_memory_output
    def _sample(self, batch_size: int) -> tuple[TensorDictBase, dict]:
        data, info = sample_rows(self, batch_size)
        data = self.relabelling.relabel(data, info)
        for key in self._info_keys:
            info.pop(key, None)
        transform = self.transform
        if transform is not None and len(transform):
            with data.unlock_():
                data = transform(data)
        return data, info

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(storage={type(self.storage).__name__}, sampler={self.hindsight_sampler!r}, "
            f"relabelling={self.relabelling!r})"
        )
