"""TorchRL's transform battery for a proposer behind ResetGoal, shared by the tests of the learning proposers.

The battery of tests/transforms/test_reset_goal.py (single env, serial env, parallel env, Compose, replay buffer, a
model, a collector) run with a real proposer instead of the recording one: the goals used are the goals the proposer
returned, constant within an episode and rewarded as such; the proposer learns from the collector's batches and its
state_dict reproduces its proposals.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import pytest
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import CatTensors, Compose, ParallelEnv, SerialEnv, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs

from dcg.envs import CrossGrid
from dcg.proposers import GoalProposer
from dcg.transforms import ResetGoal
from tests.transforms.test_reset_goal import REWARD, GoalSeeker, check_rollout, zero_policy

MakeProposer = Callable[[], GoalProposer]


def value_fn(observation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """About minus the steps from the position (the first two observation entries) to the goal, at 0.1 a step."""
    return -10 * (goal - observation[..., :2]).norm(dim=-1)


def policy_fn(observation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """GoalSeeker's action."""
    return GoalSeeker()(observation, goal)


class Recorder:
    """Records every goal tensor the proposer hands to ResetGoal (through propose or propose_at_reset)."""

    def __init__(self, proposer: GoalProposer) -> None:
        self.calls: list[torch.Tensor] = []
        for name in ("propose", "propose_at_reset"):
            original = getattr(proposer, name)
            setattr(proposer, name, self._wrap(original))

    def _wrap(self, original: Callable) -> Callable:
        @functools.wraps(original)
        def recorded(*args, **kwargs):
            goals = original(*args, **kwargs)
            self.calls.append(goals.clone())
            return goals

        return recorded

    @property
    def proposed(self) -> torch.Tensor:
        return torch.cat(self.calls) if self.calls else torch.empty(0, 2)


def grid_rollout_batch(n_envs: int = 4, steps: int = 20, seed: int = 0) -> TensorDictBase:
    """A batch as a collector gives it: random actions on CrossGrid, with trajectory ids and success flags."""
    torch.manual_seed(seed)
    env = TransformedEnv(CrossGrid(batch_size=n_envs, horizon=steps, seed=seed))
    collector = Collector(env, None, frames_per_batch=n_envs * steps, total_frames=n_envs * steps)
    try:
        (batch,) = list(collector)
    finally:
        collector.shutdown()
    return batch


def check_single_env(make: MakeProposer) -> None:
    proposer = make()
    recorder = Recorder(proposer)
    env = TransformedEnv(CrossGrid(batch_size=4, horizon=10, seed=0), ResetGoal(proposer, reward_fn=REWARD))
    check_env_specs(env)
    recorder.calls.clear()
    rollout = env.rollout(15, zero_policy, break_when_any_done=False)  # [4, 15]: episodes of 10 steps
    assert [len(c) for c in recorder.calls] == [4, 4]
    assert torch.equal(rollout["desired_goal"][:, 0], recorder.calls[0])
    assert torch.equal(rollout["desired_goal"][:, 10], recorder.calls[1])
    assert bool((rollout["desired_goal"][:, :10] == rollout["desired_goal"][:, :1]).all())
    check_rollout(rollout, recorder)


def check_batched_env(make: MakeProposer, batched: str) -> None:
    proposer = make()
    recorder = Recorder(proposer)
    grid = functools.partial(CrossGrid, batch_size=1, horizon=4, seed=0)
    base = SerialEnv(2, grid) if batched == "serial" else ParallelEnv(2, grid, mp_start_method="fork")
    env = TransformedEnv(base, ResetGoal(proposer))
    try:
        check_env_specs(env)
        recorder.calls.clear()
        rollout = env.rollout(8, zero_policy, break_when_any_done=False)  # [2, 1, 8]
        assert [len(c) for c in recorder.calls] == [2, 2]
        assert torch.equal(rollout["desired_goal"][:, 0, 0], recorder.calls[0])
        assert torch.equal(rollout["desired_goal"][:, 0, 4], recorder.calls[1])
        check_rollout(rollout, recorder)
        td = env.reset()
        before = td["desired_goal"].clone()
        td["_reset"] = torch.tensor([[[False]], [[True]]])
        td = env.reset(td)
        assert len(recorder.calls[-1]) == 1
        assert torch.equal(td["desired_goal"][0], before[0])
        assert torch.equal(td["desired_goal"][1, 0], recorder.calls[-1][0])
    finally:
        env.close()


def check_compose(make: MakeProposer) -> None:
    proposer = make()
    recorder = Recorder(proposer)
    transform = Compose(
        ResetGoal(proposer),
        CatTensors(["observation", "desired_goal"], "observation_goal", del_keys=False, sort=False),
        StepCounter(),
    )
    env = TransformedEnv(CrossGrid(batch_size=4, seed=0), transform)
    check_env_specs(env)
    td = env.reset()
    assert torch.equal(td["observation_goal"][:, 8:], recorder.calls[-1])
    rollout = env.rollout(5)
    assert torch.equal(rollout["next", "observation_goal"][..., 8:], rollout["desired_goal"])
    check_rollout(rollout, recorder)


def check_replay_buffer(make: MakeProposer) -> None:
    proposer = make()
    env = TransformedEnv(CrossGrid(batch_size=4, seed=0), ResetGoal(proposer))
    data = env.rollout(5).reshape(-1)
    recorder = Recorder(proposer)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100), transform=ResetGoal(proposer), batch_size=8)
    rb.extend(data)
    with pytest.raises(NotImplementedError, match="only acts at reset inside an env"):
        rb.sample()
    assert recorder.calls == []  # no goal proposed for data


def check_model(make: MakeProposer) -> None:
    proposer = make()
    recorder = Recorder(proposer)
    policy = TensorDictModule(GoalSeeker(), in_keys=["observation", "desired_goal"], out_keys=["action"])
    env = TransformedEnv(CrossGrid(batch_size=4, horizon=20, seed=0), ResetGoal(proposer))
    rollout = env.rollout(20, policy)
    check_rollout(rollout, recorder)
    assert torch.equal(rollout["action"], GoalSeeker()(rollout["observation"], rollout["desired_goal"]))
    model = nn.Sequential(ResetGoal(proposer), policy)
    with pytest.raises(NotImplementedError, match="only acts at reset inside an env"):
        model(env.reset())


def check_collector_and_resume(make: MakeProposer) -> None:
    """The proposer learns from a collector's batches; a checkpoint taken between two resets repeats the next goals."""
    proposer = make()
    recorder = Recorder(proposer)
    env = TransformedEnv(CrossGrid(batch_size=4, horizon=10, seed=0), ResetGoal(proposer, reward_fn=REWARD))
    collector = Collector(env, None, frames_per_batch=40, total_frames=120, reset_at_each_iter=True)
    try:
        for batch in collector:
            assert batch.shape == (4, 10)
            traj = batch["collector", "traj_ids"]
            goals = batch["desired_goal"]
            for t in traj.unique().tolist():  # one proposed goal per trajectory
                assert bool((goals[traj == t] == goals[traj == t][0]).all())
            proposer.observe(batch)
    finally:
        collector.shutdown()
    check_rollout(batch, recorder)
    state = proposer.state_dict()
    start = env.reset()
    expected = start["desired_goal"]
    restored = make()
    restored.load_state_dict(state)
    other = TransformedEnv(CrossGrid(batch_size=4, horizon=10, seed=0), ResetGoal(restored, reward_fn=REWARD))
    assert torch.equal(other.reset()["desired_goal"], expected)


BATTERY = {
    "single": check_single_env,
    "serial": functools.partial(check_batched_env, batched="serial"),
    "parallel": functools.partial(check_batched_env, batched="parallel"),
    "compose": check_compose,
    "replay_buffer": check_replay_buffer,
    "model": check_model,
    "collector_resume": check_collector_and_resume,
}
"""The battery by name: ``BATTERY[name](make)`` with ``make()`` building a fresh, ready proposer."""
