"""Collection in worker processes with the goal proposer kept in this one: TorchRL's ``MultiSyncCollector`` under a
driver that hands every batch's goals and random seeds to the workers.

A goal proposer must live in the process that trains: it learns from every batch (``observe``) and its random
numbers are checkpointed with the run. :class:`DriverGoalCollector` therefore keeps it here and runs TorchRL's
:class:`~torchrl.collectors.MultiSyncCollector` over ``workers`` processes, each with ``n_envs / workers`` of the
envs and its own copy of the policy, as follows:

* before each batch the driver asks the proposer for the ``n_envs`` goals of the batch (``propose(n_envs)``: the
  call :class:`~dcg.transforms.ResetGoal` makes at the batch's reset in one process) and writes them, with one
  random seed per worker, into shared-memory tensors;
* each worker's env is ``TransformedEnv(base, Compose(WorkerSeed, ResetGoal(SharedGoals)))``: at the reset that
  starts the batch (``reset_at_each_iter``) :class:`SharedGoals` reads its rows of the shared goals and
  :class:`WorkerSeed` seeds the worker's torch RNG (the exploration noise of its policy copy) with its seed;
* the policy's parameters and buffers are synced to the workers before each batch (``update_policy_weights_``), its
  state outside them (HER's :class:`~dcg.modules.RunningNormalizer` statistics, plain tensors on purpose) is put in
  shared memory (``shared=``) and updated in place, and the workers step only between the driver's request for a
  batch and its delivery (``MultiSyncCollector`` is synchronous), so every batch is collected by the policy and
  the goals of the driver as they are when it is asked for;
* the batch comes back as ``[n_envs, T]`` (worker ``w``'s envs at rows ``w * n_envs / workers ...``) and its
  trajectory ids are renumbered from its done flags (TorchRL's shared id pool hands ids to the workers in the order
  they ask, which varies from run to run).

What is the same as collecting in one process (``Collector`` over ``TransformedEnv(GoalEnvBatch(n_envs),
ResetGoal(proposer))``): the simulations (worker ``w``'s env ``i`` is seeded as env ``w * n_envs / workers + i``),
the proposer's goals (the same calls, in this process) and the policy's weights. What is not: the exploration
noise, drawn in each worker from its own seed rather than in this process from torch's global stream, so a run's
results per seed differ from the in-process run's; they are reproducible (a seed gives the same batches, whatever
the timing of the processes) and a resumed run goes on exactly (the seeds are a function of the run's seed, the
batch's number and the worker). The proposer is asked once per batch, where the in-process collector asks it a
second time at the batch's last step (its envs truncate and are reset; those goals are replaced at the next batch's
reset before any step): the proposer's random numbers are not drawn in the same order either.

Not supported (refused with a ``ValueError``): proposers that read the start states at reset (``reset_keys``:
MEGA, OMEGA, VDS; the start states exist only in the workers) and episodes that end before the batch does (a
reset in the middle of a batch would need goals the driver has not proposed): every env must run exactly
``frames_per_env`` steps per batch, ending truncated.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from functools import partial
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.collectors import MultiSyncCollector
from torchrl.envs import Compose, EnvBase, Transform, TransformedEnv

from dcg.proposers.proposer import GoalProposer
from dcg.trajectories import split_at_done
from dcg.transforms import ResetGoal

__all__ = ["DriverGoalCollector", "SharedGoals", "WorkerSeed", "worker_seed"]

logger = logging.getLogger(__name__)


def worker_seed(seed: int, batch: int, worker: int) -> int:
    """The torch seed of ``worker`` for batch number ``batch`` of a run seeded ``seed`` (a 63-bit int).

    Examples:
        >>> from dcg.collectors import worker_seed
        >>> worker_seed(0, 1, 0) == worker_seed(0, 1, 0), worker_seed(0, 1, 0) != worker_seed(0, 1, 1)
        (True, True)
    """
    return int(np.random.SeedSequence([seed, batch, worker]).generate_state(1, dtype=np.uint64)[0] >> 1)


class SharedGoals(GoalProposer):
    """A worker's proposer: rows ``start:stop`` of a goal tensor that the driver process fills before each batch.

    Args:
        goals (tensor [n, goal_dim]): the goals of every worker's envs, in shared memory
            (``tensor.share_memory_()``), written by the driver.
        start, stop (int): this worker's rows.

    Examples:
        >>> import torch
        >>> from dcg.collectors import SharedGoals
        >>> goals = torch.arange(8.0).reshape(4, 2).share_memory_()
        >>> SharedGoals(goals, 2, 4).propose(2).tolist()
        [[4.0, 5.0], [6.0, 7.0]]
    """

    def __init__(self, goals: torch.Tensor, start: int, stop: int) -> None:
        if not isinstance(goals, torch.Tensor) or goals.ndim != 2:
            raise ValueError(f"goals must be a [n, goal_dim] tensor, got {getattr(goals, 'shape', goals)!r}.")
        if not 0 <= start < stop <= len(goals):
            raise ValueError(f"need 0 <= start < stop <= {len(goals)}, got start={start}, stop={stop}.")
        super().__init__(goals.shape[1], seed=0)
        self.goals, self.start, self.stop = goals, start, stop

    def _propose(self, n: int) -> torch.Tensor:
        if n != self.stop - self.start:
            raise RuntimeError(
                f"SharedGoals: {n} of this worker's {self.stop - self.start} envs are reset at once: an episode ended "
                "before the batch did, and only the driver can propose its goal (collect with one process instead)."
            )
        return self.goals[self.start : self.stop].clone()


class WorkerSeed(Transform):
    """Seeds the process's torch RNG at every reset with ``seeds[worker]``, a shared tensor the driver fills.

    Inside a collector worker the reset that starts a batch comes before any policy call of the batch, so the
    policy's random numbers (exploration noise) of the batch follow from the seed. Holds no spec, changes no entry.

    Args:
        seeds (tensor [workers], int64): the seeds, in shared memory.
        worker (int): this worker's entry.
    """

    def __init__(self, seeds: torch.Tensor, worker: int) -> None:
        super().__init__(in_keys=[], out_keys=[])
        self.seeds, self.worker = seeds, worker

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        torch.manual_seed(int(self.seeds[self.worker]))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict


def _worker_env(
    make_base: Callable[[int, int], EnvBase],
    n: int,
    seed: int,
    reward_fn: Any,
    with_goals: bool,
    *,
    goals: torch.Tensor,
    seeds: torch.Tensor,
    worker: int,
) -> TransformedEnv:
    """Worker ``worker``'s env (``make_base(n, seed)``, seeded at each reset, goals from the driver's rows)."""
    transforms: list[Transform] = [WorkerSeed(seeds, worker)]
    if with_goals:
        start = worker * n
        transforms.append(ResetGoal(SharedGoals(goals, start, start + n), reward_fn=reward_fn))
    return TransformedEnv(make_base(n, seed), Compose(*transforms))


class DriverGoalCollector:
    """Batches of one episode of each of ``n_envs`` envs, collected in ``workers`` processes (see the module doc).

    Args:
        make_base (callable): ``make_base(n, seed) -> EnvBase`` of batch ``[n]`` without goal transform, whose env
            ``i`` is seeded ``seed + i`` (:class:`~dcg.envs.GoalEnvBatch`, ``Task.make_base``); it is pickled to
            the workers (cloudpickle) and called there.
        n_envs (int): envs in all, a multiple of ``workers``.
        workers (int): processes.
        proposer (GoalProposer or None): the goals; ``None``: each env keeps the goal it draws (no ``ResetGoal``).
        policy (nn.Module): the policy; its parameters and buffers are synced to the workers before each batch.

    Keyword Args:
        frames_per_env (int): steps of each env per batch (its episode length).
        batches (int): how many batches to collect.
        seed (int): the run's seed: env ``i`` is seeded ``seed + i``, worker seeds come from :func:`worker_seed`.
        first_batch (int): the number of batches collected before (a resumed run's): seeds go on from there.
            Default ``0``.
        reward_fn (callable, optional): passed to each worker's :class:`~dcg.transforms.ResetGoal`.
        shared (sequence, optional): the policy's state outside its parameters and buffers, as objects with a
            ``share_memory_()`` method that keep their tensors and update them in place
            (:class:`~dcg.modules.RunningNormalizer`): moved into shared memory before the workers start, so that
            their copies of the policy see every update. Leaving one out leaves the workers with its first state.

    Raises:
        ValueError: if ``n_envs`` is not a multiple of ``workers`` or the proposer reads reset data.

    Examples:
        Four CrossGrid GoalEnvs in two worker processes, their goals the targets proposed here:

        >>> import torch
        >>> from tensordict.nn import TensorDictModule
        >>> from dcg.collectors import DriverGoalCollector
        >>> from dcg.envs import GoalEnvBatch
        >>> from dcg.proposers import TargetGoalProposer
        >>> def make_base(n, seed):
        ...     return GoalEnvBatch("dcg/CrossGrid-v0", n, seed=seed, max_episode_steps=20)
        >>> policy = TensorDictModule(torch.nn.Linear(8, 2), ["observation"], ["action"])
        >>> proposer = TargetGoalProposer(torch.tensor([[0.9, 0.0], [0.0, 0.9]]), seed=0)
        >>> collector = DriverGoalCollector(  # doctest: +SKIP
        ...     make_base, 4, 2, proposer, policy, frames_per_env=20, batches=2, seed=0
        ... )
        >>> for batch in collector:  # doctest: +SKIP
        ...     print(batch.shape, bool((batch["desired_goal"].abs().sum(-1) > 0.8).all()))
        torch.Size([4, 20]) True
        torch.Size([4, 20]) True
        >>> collector.shutdown()  # doctest: +SKIP

        (Skipped in the doctests: starting the workers takes seconds; ``tests/test_collectors.py`` runs it.)
    """

    def __init__(
        self,
        make_base: Callable[[int, int], EnvBase],
        n_envs: int,
        workers: int,
        proposer: GoalProposer | None,
        policy: torch.nn.Module,
        *,
        frames_per_env: int,
        batches: int,
        seed: int,
        first_batch: int = 0,
        reward_fn: Any = None,
        shared: Sequence[Any] = (),
    ) -> None:
        if workers < 1 or n_envs % workers:
            raise ValueError(f"n_envs ({n_envs}) must be a multiple of workers ({workers}), workers >= 1.")
        if proposer is not None and proposer.reset_keys:
            raise ValueError(
                f"{type(proposer).__name__} reads the start states at reset ({list(proposer.reset_keys)}), which "
                "exist only in the worker processes: collect in one process for it."
            )
        self.proposer, self.n_envs, self.workers = proposer, n_envs, workers
        self.frames_per_env, self.batches, self.seed, self.first_batch = frames_per_env, batches, seed, first_batch
        per = n_envs // workers
        goal_dim = proposer.goal_dim if proposer is not None else 1
        self.goals = torch.zeros(n_envs, goal_dim).share_memory_()
        self.seeds = torch.zeros(workers, dtype=torch.int64).share_memory_()
        self._set_seeds(first_batch)
        for obj in shared:
            obj.share_memory_()
        with_goals = proposer is not None
        self.collector = MultiSyncCollector(
            [partial(_worker_env, make_base, per, seed + w * per, reward_fn, with_goals) for w in range(workers)],
            policy,
            create_env_kwargs=[{"goals": self.goals, "seeds": self.seeds, "worker": w} for w in range(workers)],
            frames_per_batch=n_envs * frames_per_env,
            total_frames=n_envs * frames_per_env * batches,
            reset_at_each_iter=True,
            cat_results=0,
            update_at_each_batch=True,
            auto_register_policy_transforms=False,
            num_threads=1,
            num_sub_threads=1,
        )
        self._traj_base = 0

    def _set_seeds(self, batch: int) -> None:
        self.seeds.copy_(torch.tensor([worker_seed(self.seed, batch, w) for w in range(self.workers)]))

    def __iter__(self) -> Iterator[TensorDictBase]:
        batches = iter(self.collector)
        for b in range(self.first_batch + 1, self.first_batch + self.batches + 1):
            if self.proposer is not None:
                self.goals.copy_(self.proposer.propose(self.n_envs))
            self._set_seeds(b)
            data = next(batches)
            if data.shape != (self.n_envs, self.frames_per_env):
                raise RuntimeError(f"expected a batch of [{self.n_envs}, {self.frames_per_env}], got {data.shape}.")
            done = data["next", "done"].squeeze(-1)
            if done[:, :-1].any() or not done[:, -1].all():
                raise RuntimeError(
                    "DriverGoalCollector: an episode ended before the batch did (or ran past it); every env must run "
                    f"exactly {self.frames_per_env} steps per batch."
                )
            ids = split_at_done(done).reshape(self.n_envs, self.frames_per_env) + self._traj_base
            data["collector", "traj_ids"] = ids
            self._traj_base = int(ids.max()) + 1
            yield data

    def shutdown(self) -> None:
        """Stops the workers (and closes their envs)."""
        self.collector.shutdown()
