"""The trajectory-aware hindsight (HER) replay-buffer sampler.

:class:`HindsightSampler` is a ``torchrl.data`` :class:`~torchrl.data.replay_buffers.Sampler`: it draws transitions
uniformly and, for a fraction of them, a hindsight goal: the ``("next", "achieved_goal")`` of another step *of the
same trajectory*. Like TorchRL's samplers it hands this per-sample data to the buffer in the sample's info
(``("hindsight", "goal")``, ``("hindsight", "relabel")``, ...: :func:`info_keys`); the relabelling
(:class:`dcg.transforms.HindsightRelabel`) reads it from there. :class:`dcg.buffers.HindsightReplayBuffer` wires the
two together.

Bookkeeping (:class:`~dcg.samplers.trajectory_index.TrajectoryIndex`): every stored row knows its trajectory slot
and its step within the trajectory, and every trajectory slot keeps a small table from step to storage row plus the
window of its steps still in the buffer. Writes cost O(rows written) (done lazily, at the next sample, because a
sampler only sees the storage when it samples); sampling costs O(batch). No work scales with the buffer size, except
a rare re-layout when a trajectory outgrows the table (amortised, the table doubles). Draws are made
``batches_ahead`` batches at a time (one set of array ops for several samples) and dropped as soon as anything is
written. The strategies' choices of goal step are the functions of :mod:`dcg.samplers.strategies`.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import NestedKey, TensorDictBase
from torchrl.data.replay_buffers import Sampler
from torchrl.data.replay_buffers.storages import Storage, TensorStorage

from dcg._compat import sampler_generator, storage_tensors
from dcg.samplers.strategies import GOAL_STEP, STRATEGIES, HindsightStrategy, random_goal_row, uniform_below
from dcg.samplers.trajectory_index import TrajectoryIndex

__all__ = ["INFO_KEY", "STRATEGIES", "HindsightSampler", "HindsightStrategy", "info_keys"]

logger = logging.getLogger(__name__)


def _as_key(key: NestedKey) -> NestedKey:
    if isinstance(key, str):
        return key
    key = tuple(key)
    return key[0] if len(key) == 1 else key


INFO_KEY = "hindsight"
"""Where :class:`HindsightSampler` puts a sample's hindsight data in the sample's info (see :func:`info_keys`)."""


def info_keys(info_key: NestedKey = INFO_KEY) -> dict[str, NestedKey]:
    """The info entries of a :class:`HindsightSampler` sample, by name: ``goal``, ``goal_row``, ``relabel``, and
    ``reward`` / ``success`` when the sampler was given a ``reward_fn``.

    Examples:
        >>> from dcg.samplers.hindsight import info_keys
        >>> info_keys()["goal"]
        ('hindsight', 'goal')
    """
    prefix = (info_key,) if isinstance(info_key, str) else tuple(info_key)
    return {name: (*prefix, name) for name in ("goal", "goal_row", "relabel", "reward", "success")}


@dataclass
class _Block:
    """``batches_ahead`` samples drawn together: rows, relabel decisions, goal rows, goals, achieved goals."""

    n: int  # the stored length they were drawn from
    batch_size: int
    index: torch.Tensor
    goal_rows: torch.Tensor
    goals: torch.Tensor
    relabel: torch.Tensor
    achieved: torch.Tensor | None  # the sampled rows' own achieved goals (with a reward_fn)
    used: int = 0  # batches handed out
    rewards: tuple | None = None  # (reward, success) for all the batches, computed on first use


def _reward_and_success(reward_fn: Callable, achieved: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """``reward_fn``'s reward and success of ``achieved`` for ``goal`` (one distance computation for a
    :class:`~dcg.reward.GoalReward`; success ``reward == 0`` for a plain callable without a ``success`` method)."""
    both = getattr(reward_fn, "reward_and_success", None)
    if both is not None:
        return both(achieved, goal)
    reward = reward_fn(achieved, goal)
    success_fn = getattr(reward_fn, "success", None)
    return reward, success_fn(achieved, goal) if success_fn is not None else reward == 0


class HindsightSampler(Sampler):
    """Uniform transition sampler that chooses hindsight goals from the same trajectory.

    A sampled transition at step ``t`` of its trajectory is relabelled with probability ``relabel_ratio``; its
    hindsight goal is the ``("next", "achieved_goal")`` of step ``t'`` of the same trajectory where, for the
    strategies of Andrychowicz et al. (2017):

    - ``"future"``: ``t'`` uniform in ``[t, last]`` (the goal achieved by this step's own action included),
    - ``"final"``: ``t' = last``,
    - ``"episode"``: ``t'`` uniform in ``[first, last]``,
    - ``"random"``: any stored transition's achieved goal (the only strategy that crosses trajectories, by design).

    ``first`` and ``last`` are the trajectory's oldest and newest steps still in the buffer: goals never cross a
    trajectory boundary, including after the ring buffer wraps around and overwrites a trajectory's beginning.
    For an episode still being collected, ``last`` is its newest stored step.

    Trajectories are told apart by ``traj_key`` (TorchRL collectors write ``("collector", "traj_ids")``), so
    ``[n_envs, T]`` batches flattened into the buffer and interleaved writes from several collectors are handled,
    provided the ids are unique across collectors: the workers of a ``MultiSyncCollector`` / ``MultiAsyncCollector``
    share one id pool, but separate ``Collector`` instances each count from 0, so their ids must be offset before
    writing. Data without that key is split at ``done_key`` flags and must then come from one env, in time order.

    The sampler expects a buffer with a 1-D storage of single transitions (flatten collector batches with
    ``data.reshape(-1)``) and the default round-robin writer. Its :meth:`sample` returns the rows and an info dict
    that holds, per row, the hindsight goal, its storage row and whether the row is relabelled (and, with a
    ``reward_fn``, the hindsight reward and success, computed once per ``batches_ahead`` batches); a
    ``TensorDictReplayBuffer`` writes these entries into the sample, under ``info_key``. They are applied by
    :class:`dcg.transforms.HindsightRelabel`, called on the sample; :class:`dcg.buffers.HindsightReplayBuffer` does
    this for you, before the buffer's own transforms, so that entries computed from the goal (a ``CatTensors`` of
    observation and goal) see the relabelled goal. Prefer it: it checks the whole combination when it is built.

    Keyword Args:
        strategy (HindsightStrategy or str): ``"future"`` (default), ``"final"``, ``"episode"`` or ``"random"``.
        relabel_ratio (float): probability in ``[0, 1]`` that a sampled transition is relabelled. Default ``0.8``
            (``k = 4`` in HER's terms, ``ratio = k / (k + 1)``). Mutually exclusive with ``k``.
        k (int, optional): HER's number of relabelled goals per real one; sets ``relabel_ratio = k / (k + 1)``.
        achieved_goal_key (NestedKey): where hindsight goals are read. Default ``("next", "achieved_goal")``: the
            goal achieved *after* the action. (TorchRL's own HER buffer defaults to the pre-action goal.)
        traj_key (NestedKey): the trajectory id entry. Default ``("collector", "traj_ids")``.
        done_key (NestedKey): the done flag used when ``traj_key`` is absent. Default ``("next", "done")``.
        batches_ahead (int): how many batches' rows and goals one draw prepares (default ``20``): the per-sample
            Python overhead is shared by that many samples. The prepared batches are dropped, unused, at the next
            write through the buffer, so every sample reflects the data written before it; ``1`` draws per sample.
            A change of ``strategy`` or ``relabel_ratio`` applies from the next draw.
        reward_fn (GoalReward or callable, optional): the goal reward; when given, the info also holds each row's
            hindsight reward and success (``reward_fn(achieved, goal)`` on the ``achieved_goal_key`` of the row),
            which :class:`~dcg.transforms.HindsightRelabel` then uses. Default ``None``: the relabelling computes them.
        info_key (NestedKey): where the info entries go (see :func:`info_keys`). Default ``"hindsight"``.

    Examples:
        The sampler in a plain ``TensorDictReplayBuffer``: the sample holds the hindsight data, and
        :class:`~dcg.transforms.HindsightRelabel` applies it, before anything that reads the goal.

        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> from torchrl.envs import CatTensors, Compose
        >>> from dcg.reward import GoalReward
        >>> from dcg.samplers import HindsightSampler
        >>> from dcg.transforms import HindsightRelabel
        >>> sampler = HindsightSampler(strategy="future", relabel_ratio=0.8)
        >>> buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(1000), sampler=sampler, batch_size=32)
        >>> T = 10  # one episode of a point walking along x
        >>> pos = torch.linspace(0, 1, T + 1)[:, None].expand(T + 1, 2)
        >>> episode = TensorDict(
        ...     {
        ...         "observation": pos[:-1], "desired_goal": torch.full((T, 2), 5.0),
        ...         "collector": {"traj_ids": torch.zeros(T, dtype=torch.long)},
        ...         "next": {"observation": pos[1:], "achieved_goal": pos[1:], "desired_goal": torch.full((T, 2), 5.0),
        ...                  "reward": -torch.ones(T, 1), "done": torch.arange(T)[:, None] == T - 1},
        ...     },
        ...     batch_size=[T],
        ... )
        >>> _ = buffer.extend(episode)
        >>> sample = buffer.sample()
        >>> sample["hindsight", "goal"].shape, sample["hindsight", "relabel"].dtype
        (torch.Size([32, 2]), torch.bool)
        >>> relabel = Compose(
        ...     HindsightRelabel(GoalReward(0.02)),  # first: relabel ...
        ...     CatTensors(["observation", "desired_goal"], "policy_input", del_keys=False, sort=False),  # ... then
        ...     CatTensors([("next", "observation"), ("next", "desired_goal")], ("next", "policy_input"),
        ...                del_keys=False, sort=False),
        ... )
        >>> batch = relabel(sample)
        >>> relabelled = batch["relabelled"].squeeze(-1)
        >>> bool((batch["desired_goal"][relabelled] <= 1).all())  # hindsight goals come from the trajectory
        True
        >>> bool((batch["next", "policy_input"][:, -2:] == batch["desired_goal"]).all())  # CatTensors saw the new goal
        True
    """

    def __init__(
        self,
        *,
        strategy: HindsightStrategy | str = HindsightStrategy.FUTURE,
        relabel_ratio: float | None = None,
        k: int | None = None,
        achieved_goal_key: NestedKey = ("next", "achieved_goal"),
        traj_key: NestedKey = ("collector", "traj_ids"),
        done_key: NestedKey = ("next", "done"),
        batches_ahead: int = 20,
        reward_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] | None = None,
        info_key: NestedKey = INFO_KEY,
    ) -> None:
        strategy = HindsightStrategy.parse(strategy)
        if k is not None and relabel_ratio is not None:
            raise ValueError("give either relabel_ratio or k, not both.")
        if k is not None:
            if not isinstance(k, int) or isinstance(k, bool) or k < 0:
                raise ValueError(f"k must be an int >= 0, got {k!r}.")
            relabel_ratio = k / (k + 1)
        if relabel_ratio is None:
            relabel_ratio = 0.8
        if not isinstance(relabel_ratio, (int, float)) or not 0.0 <= relabel_ratio <= 1.0:
            raise ValueError(f"relabel_ratio must be a number in [0, 1], got {relabel_ratio!r}.")
        if not isinstance(batches_ahead, int) or isinstance(batches_ahead, bool) or batches_ahead < 1:
            raise ValueError(f"batches_ahead must be an int >= 1, got {batches_ahead!r}.")
        self.strategy = strategy
        self.relabel_ratio = float(relabel_ratio)
        self.batches_ahead = batches_ahead
        self._ahead_lock = threading.Lock()
        self.achieved_goal_key = _as_key(achieved_goal_key)
        self.traj_key = _as_key(traj_key)
        self.done_key = _as_key(done_key)
        self.info_key = _as_key(info_key)
        self._info_keys = info_keys(self.info_key)
        if reward_fn is not None and not callable(reward_fn):
            raise TypeError(
                f"reward_fn must be a GoalReward or a callable (achieved, desired) -> reward, got {reward_fn!r}."
            )
        self.reward_fn = reward_fn
        self._reset_bookkeeping()

    @property
    def strategy(self) -> HindsightStrategy:
        """The goal-selection strategy; set it to a :class:`HindsightStrategy` or its name (applies from the next
        draw)."""
        return self._strategy

    @strategy.setter
    def strategy(self, value: HindsightStrategy | str) -> None:
        self._strategy = HindsightStrategy.parse(value)

    # -- bookkeeping ------------------------------------------------------------------------------------------
    def _reset_bookkeeping(self) -> None:
        self._ahead: _Block | None = None  # the batches drawn ahead
        self._trajectories = TrajectoryIndex()

    def extend(self, index: torch.Tensor) -> None:
        """Records written rows; they are read from the storage at the next :meth:`sample`."""
        index = torch.as_tensor(index)
        self._ahead = None  # batches drawn before this write must not be used after it
        if index.ndim > 1:
            raise ValueError(
                "HindsightSampler needs a 1-D storage of single transitions: flatten batches with data.reshape(-1) "
                f"before extending (got a write index of shape {tuple(index.shape)})."
            )
        self._trajectories.pending.append(index.reshape(-1).to("cpu", torch.long))

    def add(self, index: int) -> None:
        self.extend(torch.tensor([index]))

    @staticmethod
    def _storage_td(storage: Storage) -> TensorDictBase:
        td = storage_tensors(storage) if isinstance(storage, TensorStorage) else None
        if not isinstance(td, TensorDictBase):
            raise TypeError(
                "HindsightSampler needs a TensorDict storage (LazyTensorStorage or LazyMemmapStorage), got "
                f"{type(storage).__name__}."
            )
        if td.ndim != 1:
            raise ValueError(
                "HindsightSampler needs a 1-D storage of single transitions (ndim=1); flatten collector batches "
                f"with data.reshape(-1). Got a storage of batch size {tuple(td.batch_size)}."
            )
        return td

    def _traj_ids(self, td: TensorDictBase, rows: torch.Tensor) -> torch.Tensor:
        ids = td.get(self.traj_key, None)
        if ids is not None:
            return ids[rows].reshape(len(rows)).to("cpu", torch.long)  # the bookkeeping lives on the CPU
        done = td.get(self.done_key, None)
        if done is None:
            raise KeyError(
                f"HindsightSampler needs the trajectory id entry {self.traj_key!r} (written by TorchRL collectors) "
                f"or the done entry {self.done_key!r} in the stored data; found neither."
            )
        done = done[rows].reshape(len(rows)).to("cpu", torch.bool)
        return self._trajectories.synthetic_ids(done)

    def _process_pending(self, storage: Storage) -> None:
        """Record the rows written since the last sample in the trajectory index."""
        if not self._trajectories.pending:
            return
        td = self._storage_td(storage)
        written = self._trajectories.take_pending()
        if written.numel() == 0:
            return
        self._trajectories.ensure_rows(len(td))
        # A row written twice since the last sample holds only its last write: keep each row's last occurrence,
        # in write order.
        order = torch.arange(len(written))
        sorted_rows, perm = torch.sort(written, stable=True)
        last = torch.ones(len(written), dtype=torch.bool)
        last[:-1] = sorted_rows[1:] != sorted_rows[:-1]
        keep = torch.sort(order[perm[last]]).values
        rows = written[keep]
        self._trajectories.record(rows, self._traj_ids(td, rows))

    # -- sampling ---------------------------------------------------------------------------------------------
    def sample(self, storage: Storage, batch_size: int) -> tuple[torch.Tensor, dict]:
        """Draws ``batch_size`` transitions uniformly and their hindsight goals.

        Returns:
            ``(index, info)``: the storage rows ``[batch_size]`` and the info entries of :func:`info_keys` (the goals
            ``[batch_size, goal_dim]``, their storage rows, the relabel mask, and the rewards with a ``reward_fn``).
        """
        n = len(storage)
        if n == 0:
            raise RuntimeError("Cannot sample from an empty replay buffer.")
        with self._ahead_lock:  # prefetching buffers sample from several threads
            self._process_pending(storage)
            block = self._ahead
            if block is None or block.n != n or block.batch_size != batch_size or block.used == self.batches_ahead:
                block = self._ahead = _Block(n, batch_size, *self._draw(storage, n, batch_size * self.batches_ahead))
            rows = slice(block.used * batch_size, (block.used + 1) * batch_size)
            block.used += 1
            keys = self._info_keys
            info = {
                keys["goal"]: block.goals[rows],
                keys["goal_row"]: block.goal_rows[rows],
                keys["relabel"]: block.relabel[rows],
            }
            if self.reward_fn is not None:
                reward, success = self._block_rewards(block)
                info[keys["reward"]], info[keys["success"]] = reward[rows], success[rows]
        return block.index[rows], info

    def _draw(self, storage: Storage, n: int, size: int) -> tuple[torch.Tensor, ...]:
        """``size`` uniform rows of the ``n`` stored, their relabel decisions, goal rows, goals and achieved goals."""
        td = self._storage_td(storage)
        achieved = td.get(self.achieved_goal_key, None)
        if achieved is None:
            raise KeyError(f"HindsightSampler reads hindsight goals from {self.achieved_goal_key!r}, not in the data.")
        # This is kept to few gathers from large arrays (in a 1M-row buffer each costs a TLB miss per sampled row)
        # and element-wise ops on batch-sized arrays. The draws come from torch's generator (the buffer's, else the
        # global one), so seeding torch seeds the sampler; the arithmetic runs on numpy views of the (CPU)
        # bookkeeping, several times cheaper per op than torch calls on a few hundred elements.
        # One draw of 53-bit uniforms gives the rows, the relabel decisions and the goal steps (its floor(u * n) are
        # uniform to within n / 2**53; the clamps only guard against rounding).
        u = torch.rand(3, size, generator=sampler_generator(self), dtype=torch.float64).numpy()
        index_np = uniform_below(u[0], n)
        index = torch.from_numpy(index_np)
        relabel = u[1] < self.relabel_ratio
        strategy = self.strategy
        if strategy is HindsightStrategy.RANDOM:
            goal_rows = random_goal_row(u[2], n)
        else:
            book = self._trajectories
            row_code = book.row_code.numpy()
            code = row_code[index_np]
            slot, t = code >> 32, code & 0xFFFFFFFF
            # the trajectory's stored steps are first .. last (count - 1, count the steps seen)
            first, last = book.slot_first.numpy()[slot], book.slot_count.numpy()[slot] - 1
            tp = GOAL_STEP[strategy](u[2], t, first, last)
            d = tp - t  # the goal step's offset from the sampled step
            # Step t' usually sits d rows away (a trajectory's steps are written contiguously within a write): check
            # that row's code (on a page just read, so cheap), and look the others up in the table.
            goal_rows = (index_np + d) % len(row_code)
            miss = np.flatnonzero(row_code[goal_rows] != code + d)
            if len(miss):
                width = book.table.shape[1]
                goal_rows[miss] = book.table.numpy().reshape(-1)[slot[miss] * width + (tp[miss] & (width - 1))]
        goal_rows = torch.from_numpy(np.where(relabel, goal_rows, index_np))
        on_cpu = achieved.device.type == "cpu"
        goals = achieved.index_select(0, goal_rows if on_cpu else goal_rows.to(achieved.device))
        own = None
        if self.reward_fn is not None:  # the rows' own achieved goals, for the block's rewards
            own = achieved.index_select(0, index if on_cpu else index.to(achieved.device))
        return index, goal_rows, goals, torch.from_numpy(relabel), own

    def _block_rewards(self, block: _Block) -> tuple[torch.Tensor, torch.Tensor]:
        """The hindsight reward and success of all the block's rows, computed once (``reward_fn`` on the sampled
        rows' achieved goals and their goals; rows that are not relabelled get their own achieved goal as the "goal"
        there, and the relabelling keeps their stored reward)."""
        if block.rewards is None:
            with torch.no_grad():
                block.rewards = _reward_and_success(self.reward_fn, block.achieved, block.goals)
        return block.rewards

    def trajectory_of(self, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The ``(trajectory id, step)`` the sampler holds for storage rows (processed writes only; id -1: none)."""
        return self._trajectories.trajectory_of(rows)

    # -- state ------------------------------------------------------------------------------------------------
    def _empty(self) -> None:
        self._reset_bookkeeping()

    def state_dict(self) -> dict[str, Any]:
        """The settings and the bookkeeping (the fields of :class:`TrajectoryIndex`, by name)."""
        return {
            "strategy": self.strategy.value,
            "relabel_ratio": self.relabel_ratio,
            **self._trajectories.state_dict(),
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self._ahead = None
        self.strategy = state_dict["strategy"]
        self.relabel_ratio = state_dict["relabel_ratio"]
        self._trajectories = TrajectoryIndex.from_state_dict(state_dict)

    def dumps(self, path: str | Path) -> None:
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        torch.save(self.state_dict(), path / "hindsight_sampler.pt")

    def loads(self, path: str | Path) -> None:
        self.load_state_dict(torch.load(Path(path) / "hindsight_sampler.pt", weights_only=True))  # tensors, no code

    def __repr__(self) -> str:
        return f"{type(self).__name__}(strategy={self.strategy.value!r}, relabel_ratio={self.relabel_ratio})"
