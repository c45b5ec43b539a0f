"""Tests of ResetGoal, in the spirit of TorchRL's transform battery (test/transforms/_transforms_common.py).

Single env, serial env, parallel env, no env, Compose, replay buffer and model; plus the goal bookkeeping that makes
a curriculum correct: the goals used are the goals proposed, partial resets only change the reset envs' goals,
rewards are for the injected goal, and a collector's trajectories each carry one proposed goal.
"""

from __future__ import annotations

import functools
import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import CatTensors, Compose, GymEnv, ParallelEnv, SerialEnv, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

from dcg.envs import CrossGrid
from dcg.proposers import GoalProposer, UniformGoalProposer
from dcg.reward import GoalReward
from dcg.transforms import ResetGoal

REWARD = GoalReward(0.02)  # the grid envs' default reward


class RecordingProposer(GoalProposer):
    """Distinct, known goals; every call is recorded.

    Even-numbered goals lie 0.05 from the grid's start (a zero or random action keeps the agent within the success
    threshold for dozens of steps), odd-numbered ones far away in the right arm, so rewards tell goals apart.
    """

    def __init__(self) -> None:
        super().__init__(2, seed=0)
        self.calls: list[torch.Tensor] = []
        self.count = 0

    def _propose(self, n: int) -> torch.Tensor:
        i = torch.arange(self.count, self.count + n, dtype=torch.float64)
        self.count += n
        t = (i * (math.sqrt(5) - 1) / 2) % 1.0  # distinct in [0, 1) for distinct i
        near = torch.stack([0.05 * torch.cos(2 * math.pi * t), 0.05 * torch.sin(2 * math.pi * t)], -1)
        far = torch.stack([0.5 + 0.45 * t, 0.4 * (t - 0.5)], -1)
        goals = torch.where((i % 2 == 0).unsqueeze(-1), near, far).float()
        self.calls.append(goals.clone())
        return goals

    @property
    def proposed(self) -> torch.Tensor:
        return torch.cat(self.calls) if self.calls else torch.empty(0, 2)


def is_proposed(goals: torch.Tensor, proposed: torch.Tensor) -> torch.Tensor:
    """For goals [..., 2]: True where the goal is a row of proposed [m, 2]."""
    return (goals.unsqueeze(-2) == proposed).all(-1).any(-1)


def check_rollout(rollout: TensorDictBase, proposer: RecordingProposer, reward_fn: GoalReward = REWARD) -> None:
    """Goals are proposed, carried into next, and reward and success are for them."""
    goal = rollout["desired_goal"]
    assert bool(is_proposed(goal, proposer.proposed).all())
    assert torch.equal(rollout["next", "desired_goal"], goal)
    achieved = rollout["next", "achieved_goal"]
    assert torch.equal(rollout["next", "reward"], reward_fn(achieved, goal))
    if ("next", "success") in rollout.keys(True):
        assert torch.equal(rollout["next", "success"], reward_fn.success(achieved, goal).unsqueeze(-1))


def zero_policy(td: TensorDictBase) -> TensorDictBase:
    return td.set("action", torch.zeros(*td.batch_size, 2))


# -- single env -----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("batch", [1, 8])
def test_single_env(batch: int) -> None:
    proposer = RecordingProposer()
    base = CrossGrid(batch_size=batch, horizon=10, seed=0)
    env = TransformedEnv(base, ResetGoal(proposer))
    check_env_specs(env)
    proposer.calls.clear()
    rollout = env.rollout(6, zero_policy)
    assert [len(c) for c in proposer.calls] == [batch]
    assert torch.equal(rollout["desired_goal"], proposer.calls[0].unsqueeze(1).expand(batch, 6, 2))
    assert torch.equal(base._goal, proposer.calls[0])  # the env itself uses the goal
    check_rollout(rollout, proposer)
    if batch > 1:  # near goals succeed, far ones fail: the reward is for the injected goal
        assert set(rollout["next", "reward"].unique().tolist()) == {-1.0, 0.0}
        assert torch.equal(rollout["next", "success"][:, :, 0].all(-1), torch.arange(batch) % 2 == 0)


def test_reset_output_carries_proposed_goals_and_success() -> None:
    proposer = RecordingProposer()
    env = TransformedEnv(CrossGrid(batch_size=4, seed=0), ResetGoal(proposer, reward_fn=REWARD))
    td = env.reset()
    assert torch.equal(td["desired_goal"], proposer.calls[-1])
    assert td["success"].squeeze(-1).tolist() == [True, False, True, False]


def test_partial_reset_changes_only_the_masked_envs() -> None:
    proposer = RecordingProposer()
    base = CrossGrid(batch_size=8, seed=0)
    env = TransformedEnv(base, ResetGoal(proposer, reward_fn=REWARD))
    td = env.reset()
    td = step_mdp(env.step(env.rand_action(td)))
    before = td["desired_goal"].clone()
    mask = torch.tensor([True, False, False, True, True, False, False, False])
    td["_reset"] = mask.unsqueeze(-1)
    calls = len(proposer.calls)
    td = env.reset(td)
    assert len(proposer.calls) == calls + 1 and len(proposer.calls[-1]) == 3
    assert torch.equal(td["desired_goal"][mask], proposer.calls[-1])
    assert torch.equal(td["desired_goal"][~mask], before[~mask])
    assert torch.equal(td["success"].squeeze(-1), REWARD.success(td["achieved_goal"], td["desired_goal"]))
    rollout = env.rollout(3, zero_policy, tensordict=td, auto_reset=False)
    assert torch.equal(base._goal, td["desired_goal"])
    check_rollout(rollout, proposer)
    # an all-False mask proposes nothing
    td["_reset"] = torch.zeros(8, 1, dtype=torch.bool)
    env.reset(td)
    assert len(proposer.calls) == calls + 1


def test_step_and_maybe_reset_proposes_only_for_done_envs() -> None:
    proposer = RecordingProposer()
    base = CrossGrid(batch_size=3, horizon=100, seed=0)
    env = TransformedEnv(base, ResetGoal(proposer))
    td = env.reset()
    base._steps = torch.tensor([[98], [0], [99]])  # envs 0 and 2 end sooner
    _, td = env.step_and_maybe_reset(env.rand_action(td))
    assert [len(c) for c in proposer.calls] == [3, 1]
    assert torch.equal(td["desired_goal"][2], proposer.calls[-1][0])
    _, td = env.step_and_maybe_reset(env.rand_action(td))
    assert [len(c) for c in proposer.calls] == [3, 1, 1]
    assert torch.equal(
        td["desired_goal"], torch.stack([proposer.calls[2][0], *proposer.calls[0][1:2], proposer.calls[1][0]])
    )


def test_reward_fn_overrides_the_env_reward() -> None:
    proposer = RecordingProposer()
    lenient = GoalReward(10.0)  # every goal of the grid counts as reached
    env = TransformedEnv(CrossGrid(batch_size=4, seed=0), ResetGoal(proposer, reward_fn=lenient))
    check_env_specs(env)
    rollout = env.rollout(4)
    check_rollout(rollout, proposer, lenient)
    assert bool((rollout["next", "reward"] == 0).all() and rollout["next", "success"].all())

    def negative_distance(achieved: torch.Tensor, desired: torch.Tensor) -> torch.Tensor:
        return -(achieved - desired).norm(dim=-1, keepdim=True)

    env = TransformedEnv(CrossGrid(batch_size=4, seed=0), ResetGoal(RecordingProposer(), reward_fn=negative_distance))
    rollout = env.rollout(4)
    expected = negative_distance(rollout["next", "achieved_goal"], rollout["desired_goal"])
    assert torch.equal(rollout["next", "reward"], expected)
    assert torch.equal(rollout["next", "success"], expected >= 0)  # callables without .success: reward >= 0


# -- batched envs ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("batched", ["serial", "parallel"])
def test_batched_env(batched: str) -> None:
    proposer = RecordingProposer()
    make = functools.partial(CrossGrid, batch_size=1, horizon=4, seed=0)
    base = SerialEnv(2, make) if batched == "serial" else ParallelEnv(2, make, mp_start_method="fork")
    env = TransformedEnv(base, ResetGoal(proposer))
    try:
        check_env_specs(env)
        proposer.calls.clear()
        rollout = env.rollout(10, zero_policy, break_when_any_done=False)  # [2, 1, 10]: episodes of 4 steps
        assert [len(c) for c in proposer.calls] == [2, 2, 2]
        goals = rollout["desired_goal"][:, 0]
        for episode, start in enumerate((0, 4, 8)):
            assert torch.equal(goals[:, start], proposer.calls[episode])
            assert bool((goals[:, start : start + 4] == goals[:, start : start + 1]).all())
        # the workers used the goal: near goals succeed, far ones fail (the workers' own goals are uniform)
        check_rollout(rollout, proposer)
        # (env 0 always gets an even-numbered, near goal; env 1 an odd-numbered, far one)
        assert rollout["next", "success"][:, 0, :, 0].all(-1).tolist() == [True, False]
        assert not bool(rollout["next", "success"][1].any())
        # a partial reset of the batched env
        td = env.reset()
        before = td["desired_goal"].clone()
        td["_reset"] = torch.tensor([[[False]], [[True]]])
        td = env.reset(td)
        assert len(proposer.calls[-1]) == 1
        assert torch.equal(td["desired_goal"][0], before[0])
        assert torch.equal(td["desired_goal"][1, 0], proposer.calls[-1][0])
    finally:
        env.close()


# -- without an env, in a Compose, a replay buffer, a model ---------------------------------------------------------
def test_transform_no_env() -> None:
    proposer = RecordingProposer()
    t = ResetGoal(proposer, reward_fn=REWARD)
    td_reset = TensorDict(
        desired_goal=torch.full((4, 2), 0.5),
        achieved_goal=torch.zeros(4, 2),
        success=torch.zeros(4, 1, dtype=torch.bool),
        batch_size=[4],
    )
    mask = torch.tensor([[True], [False], [True], [False]])
    out = t._reset(TensorDict(_reset=mask, batch_size=[4]), td_reset)
    assert torch.equal(out["desired_goal"][mask[:, 0]], proposer.calls[-1])
    assert bool((out["desired_goal"][~mask[:, 0]] == 0.5).all())
    assert out["success"].squeeze(-1).tolist() == [True, False, False, False]  # row 0 got goal 0 (near), row 2 goal 1
    nxt = t._step(out, TensorDict(achieved_goal=torch.zeros(4, 2), reward=torch.zeros(4, 1), batch_size=[4]))
    assert torch.equal(nxt["desired_goal"], out["desired_goal"])
    assert torch.equal(nxt["reward"], REWARD(torch.zeros(4, 2), out["desired_goal"]))
    # called on data, the transform raises, as TorchRL's TargetReturn does: it only acts at reset inside an env
    data = TensorDict(desired_goal=torch.ones(3, 2), observation=torch.zeros(3, 8), batch_size=[3])
    with pytest.raises(NotImplementedError, match="only acts at reset inside an env"):
        t(data)
    # a single env without batch dimensions
    single = t._reset(TensorDict(batch_size=[]), TensorDict(desired_goal=torch.zeros(2), batch_size=[]))
    assert torch.equal(single["desired_goal"], proposer.calls[-1][0])


def test_transform_compose() -> None:
    proposer = RecordingProposer()
    transform = Compose(
        ResetGoal(proposer),
        CatTensors(["observation", "desired_goal"], "observation_goal", del_keys=False, sort=False),
        StepCounter(),
    )
    env = TransformedEnv(CrossGrid(batch_size=4, seed=0), transform)
    check_env_specs(env)
    td = env.reset()
    assert torch.equal(td["observation_goal"][:, 8:], proposer.calls[-1])  # later transforms see the new goal
    rollout = env.rollout(5)
    assert torch.equal(rollout["observation_goal"][..., 8:], rollout["desired_goal"])
    assert torch.equal(rollout["next", "observation_goal"][..., 8:], rollout["desired_goal"])
    check_rollout(rollout, proposer)


def test_transform_in_replay_buffer_raises() -> None:
    proposer = RecordingProposer()
    env = TransformedEnv(CrossGrid(batch_size=4, seed=0), ResetGoal(proposer))
    data = env.rollout(5).reshape(-1)
    calls = len(proposer.calls)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100), transform=ResetGoal(proposer), batch_size=8)
    rb.extend(data)  # writing goes through the transform's inverse, which leaves the data as it is
    assert (rb.storage.get(torch.arange(len(data))).exclude("index") == data).all()
    with pytest.raises(NotImplementedError, match="only acts at reset inside an env"):
        rb.sample()  # a sample has no reset: the stored goals are the data's
    assert len(proposer.calls) == calls  # no goal was proposed


class GoalSeeker(nn.Module):
    def forward(self, observation: torch.Tensor, desired_goal: torch.Tensor) -> torch.Tensor:
        return ((desired_goal - observation[..., :2]) * 100).clamp(-1, 1)


def test_transform_model() -> None:
    proposer = RecordingProposer()
    policy = TensorDictModule(GoalSeeker(), in_keys=["observation", "desired_goal"], out_keys=["action"])
    env = TransformedEnv(CrossGrid(batch_size=4, horizon=20, seed=0), ResetGoal(proposer))
    check_env_specs(env)
    rollout = env.rollout(20, policy)
    check_rollout(rollout, proposer)
    # the policy acted on the injected goals, and reached the far ones' direction
    assert torch.equal(rollout["action"], GoalSeeker()(rollout["observation"], rollout["desired_goal"]))
    assert bool((rollout["next", "achieved_goal"][1::2, -1, 0] > 0.01).all())
    # in a module, the transform raises: it only acts at reset inside an env
    td = env.reset()
    model = nn.Sequential(ResetGoal(proposer), policy)
    with pytest.raises(NotImplementedError, match="only acts at reset inside an env"):
        model(td.clone())


# -- collector ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("staggered", [False, True], ids=["aligned", "staggered"])
def test_collector_one_proposed_goal_per_trajectory(staggered: bool) -> None:
    proposer = RecordingProposer()
    base = CrossGrid(batch_size=4, horizon=10, seed=0)
    env = TransformedEnv(base, ResetGoal(proposer))
    collector = Collector(env, None, frames_per_batch=40, total_frames=120)
    if staggered:  # episodes of 3, 5, 7 and 10 steps: the collector resets envs one or two at a time
        base.horizon = torch.tensor([[3], [5], [7], [10]])
    try:
        batches = list(collector)
    finally:
        collector.shutdown()
    data = torch.cat(batches, 1)  # [4, 30]
    assert data.shape == (4, 30)
    check_rollout(data, proposer)
    traj_ids, goals, done = data["collector", "traj_ids"], data["desired_goal"], data["next", "done"][..., 0]
    proposed = proposer.proposed
    # exactly one goal proposed per env at the start and per episode end, never more
    assert len(proposed) == 4 + int(done.sum())
    if staggered:
        assert any(len(c) < 4 for c in proposer.calls)  # partial resets happened
    seen: dict[int, torch.Tensor] = {}
    for traj in traj_ids.unique().tolist():
        goal = goals[traj_ids == traj]
        assert bool((goal == goal[0]).all()), f"trajectory {traj} changed goal"
        assert bool(is_proposed(goal[:1], proposed).all())
        seen[traj] = goal[0]
    distinct = torch.stack(list(seen.values()))
    assert len(distinct.unique(dim=0)) == len(seen)  # each proposed goal is used by one trajectory only
    # a new trajectory id and a new goal right after every episode end, and only then
    for env_index in range(4):
        for t in range(29):
            new_traj = traj_ids[env_index, t + 1] != traj_ids[env_index, t]
            assert bool(new_traj) == bool(done[env_index, t])
            assert bool((goals[env_index, t + 1] != goals[env_index, t]).any()) == bool(done[env_index, t])


# -- gymnasium ------------------------------------------------------------------------------------------------------
class TinyGoalEnv(gym.Env):
    """A point on the plane, a GoalEnv in the gymnasium-robotics style: step rewards ``self.goal``."""

    def __init__(self, horizon: int = 20) -> None:
        box = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = gym.spaces.Dict(observation=box, achieved_goal=box, desired_goal=box)
        self.action_space = gym.spaces.Box(-0.1, 0.1, (2,), np.float32)
        self.horizon = horizon
        self.position = np.zeros(2, np.float32)
        self.goal = np.zeros(2, np.float32)
        self.steps = 0

    def _obs(self) -> dict[str, np.ndarray]:
        return {
            "observation": self.position.copy(),
            "achieved_goal": self.position.copy(),
            "desired_goal": self.goal.copy(),
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.position = np.zeros(2, np.float32)
        self.steps = 0
        self.goal = self.np_random.uniform(-1, 1, 2).astype(np.float32)
        return self._obs(), {}

    def step(self, action: np.ndarray):
        self.position = np.clip(self.position + np.clip(action, -0.1, 0.1), -1, 1).astype(np.float32)
        self.steps += 1
        success = float(((self.position - self.goal) ** 2).sum() < 0.02)
        return self._obs(), success - 1.0, False, self.steps >= self.horizon, {"is_success": success}


GYM_ID = "dcgtest/TinyGoal-v0"
if GYM_ID not in gym.registry:
    gym.register(GYM_ID, entry_point=TinyGoalEnv)


def test_gym_env_rewards_the_injected_goal() -> None:
    proposer = RecordingProposer()
    env = TransformedEnv(GymEnv(GYM_ID), ResetGoal(proposer))
    assert env.batch_size == torch.Size([])
    check_env_specs(env)
    unwrapped = env.base_env._env.unwrapped
    rewards = set()
    for _ in range(4):
        rollout = env.rollout(5, zero_policy)
        goal = proposer.calls[-1][0]
        assert np.array_equal(unwrapped.goal, goal.numpy()) and unwrapped.goal.dtype == np.float32
        assert torch.equal(rollout["desired_goal"], goal.expand(5, 2))
        # no reward_fn: the reward is the gym env's own, computed from the goal it was told
        check_rollout(rollout, proposer)
        near = (proposer.count - 1) % 2 == 0  # the goal numbered count - 1 is near the start
        assert bool((rollout["next", "reward"] == (0.0 if near else -1.0)).all())
        rewards.add(near)
    assert rewards == {True, False}


@pytest.mark.parametrize("batched", ["serial", "parallel"])
def test_batched_gym_env_needs_reward_fn(batched: str) -> None:
    proposer = RecordingProposer()
    make = functools.partial(GymEnv, GYM_ID)
    base = SerialEnv(2, make) if batched == "serial" else ParallelEnv(2, make, mp_start_method="fork")
    env = TransformedEnv(base, ResetGoal(proposer, reward_fn=REWARD))
    try:
        check_env_specs(env)
        rollout = env.rollout(5, zero_policy)
        check_rollout(rollout, proposer)
        assert rollout["next", "success"][:, :, 0].all(-1).tolist() == [True, False]
    finally:
        env.close()


# -- specs, errors, checkpointing -----------------------------------------------------------------------------------
def test_specs_keep_the_goal_and_declare_it_as_state() -> None:
    base = CrossGrid(batch_size=2)
    env = TransformedEnv(base, ResetGoal(RecordingProposer()))
    assert env.full_observation_spec["desired_goal"] == base.full_observation_spec["desired_goal"]
    assert env.full_state_spec["desired_goal"] == base.full_state_spec["desired_goal"]
    gym_env = TransformedEnv(GymEnv(GYM_ID), ResetGoal(RecordingProposer(), reward_fn=REWARD))
    assert "desired_goal" in gym_env.full_state_spec.keys()
    assert gym_env.full_observation_spec["success"].shape == (1,)
    assert gym_env.full_observation_spec["success"].dtype == torch.bool


class FixedOutput:
    """A duck-typed proposer returning whatever it is given."""

    goal_dim = 2

    def __init__(self, value: object) -> None:
        self.value = value

    def propose(self, n: int) -> object:
        return self.value

    def __repr__(self) -> str:
        return "FixedOutput()"


@pytest.mark.parametrize(
    ("proposer", "error", "match"),
    [
        (UniformGoalProposer(-1, 1, goal_dim=3), ValueError, r"UniformGoalProposer.*propose\(2\) returned shape"),
        (FixedOutput(torch.full((2, 2), float("nan"))), ValueError, r"FixedOutput\(\).*non-finite"),
        (FixedOutput(np.zeros((2, 2))), TypeError, r"FixedOutput\(\).*torch.Tensor"),
    ],
)
def test_bad_proposals(proposer: object, error: type[Exception], match: str) -> None:
    env = TransformedEnv(CrossGrid(batch_size=2), ResetGoal(proposer))
    with pytest.raises(error, match=match):
        env.reset()


def test_bad_arguments() -> None:
    with pytest.raises(TypeError, match="proposer"):
        ResetGoal(object())
    with pytest.raises(TypeError, match="reward_fn"):
        ResetGoal(RecordingProposer(), reward_fn=0.02)
    with pytest.raises(KeyError, match="nope"):
        env = TransformedEnv(CrossGrid(batch_size=2), ResetGoal(RecordingProposer(), goal_key="nope"))
        _ = env.full_observation_spec
    env = TransformedEnv(CrossGrid(batch_size=2), ResetGoal(RecordingProposer()))
    td = env.reset().exclude("desired_goal")
    with pytest.raises(KeyError, match="desired_goal"):
        env.step(env.rand_action(td))


def test_clone_shares_the_proposer() -> None:
    proposer = RecordingProposer()
    t = ResetGoal(proposer)
    env_a = TransformedEnv(CrossGrid(batch_size=2), t)
    env_b = TransformedEnv(CrossGrid(batch_size=3), t.clone())
    env_a.reset()
    env_b.reset()
    assert [len(c) for c in proposer.calls] == [2, 3]


def test_env_state_dict_checkpoints_the_proposer() -> None:
    env = TransformedEnv(CrossGrid(batch_size=4), ResetGoal(UniformGoalProposer(-1, 1, goal_dim=2, seed=0)))
    env.reset()
    state = env.state_dict()
    expected = env.reset()["desired_goal"]
    other = TransformedEnv(CrossGrid(batch_size=4), ResetGoal(UniformGoalProposer(-1, 1, goal_dim=2, seed=9)))
    other.load_state_dict(state)
    assert torch.equal(other.reset()["desired_goal"], expected)


def test_declared_keys_and_reset_key() -> None:
    plain = ResetGoal(RecordingProposer())
    assert plain.in_keys == plain.out_keys == ["desired_goal"]
    t = ResetGoal(RecordingProposer(), goal_key=("goal", "desired"), reward_fn=REWARD)
    assert t.in_keys == [("goal", "desired"), "achieved_goal"]
    assert t.out_keys == [("goal", "desired"), "reward", "success"]
    assert plain.reset_key == "_reset"  # no parent
    env = TransformedEnv(CrossGrid(batch_size=4, seed=0), ResetGoal(RecordingProposer(), reset_key="_reset"))
    assert env.transform.reset_key == "_reset"
    td = env.reset()
    before = td["desired_goal"].clone()
    td["_reset"] = torch.tensor([[False], [True], [False], [False]])
    td = env.reset(td)
    assert (td["desired_goal"] != before).any(-1).tolist() == [False, True, False, False]
    # a given key is the one read: "_my_reset" (env 0 only), not "_reset" (all envs)
    custom = ResetGoal(RecordingProposer(), reset_key="_my_reset")
    out = custom._reset(
        TensorDict(
            _my_reset=torch.tensor([[True], [False]]), _reset=torch.ones(2, 1, dtype=torch.bool), batch_size=[2]
        ),
        TensorDict(desired_goal=torch.zeros(2, 2), batch_size=[2]),
    )
    assert len(custom.proposer.calls[-1]) == 1 and bool((out["desired_goal"][1] == 0).all())


# -- reset data -----------------------------------------------------------------------------------------------------
class StartRecorder(GoalProposer):
    """Reads the start states: each goal is the start's achieved goal plus a known offset; records the rows."""

    reset_keys = ("observation", "achieved_goal")

    def __init__(self) -> None:
        super().__init__(2, seed=0)
        self.rows: list[TensorDictBase] = []

    def _propose(self, n: int) -> torch.Tensor:
        raise AssertionError("ResetGoal must ask propose_at_reset")

    def _propose_at_reset(self, reset_data: TensorDictBase) -> torch.Tensor:
        self.rows.append(reset_data.clone())
        return reset_data["achieved_goal"] + torch.tensor([0.3, -0.2])


def test_the_proposer_gets_the_reset_rows_of_the_envs_reset() -> None:
    proposer = StartRecorder()
    base = CrossGrid(batch_size=4, seed=0)
    env = TransformedEnv(base, ResetGoal(proposer, reward_fn=REWARD))
    check_env_specs(env)
    proposer.rows.clear()
    td = env.reset()
    (rows,) = proposer.rows
    assert rows.batch_size == (4,) and set(rows.keys()) == {"observation", "achieved_goal"}  # only the reset keys
    assert torch.equal(rows["observation"], td["observation"])
    assert torch.equal(td["desired_goal"], td["achieved_goal"] + torch.tensor([0.3, -0.2]))
    td = step_mdp(env.step(env.rand_action(td)))
    td["_reset"] = torch.tensor([[False], [True], [False], [True]])
    before = td["desired_goal"].clone()
    td = env.reset(td)
    rows = proposer.rows[-1]
    assert rows.batch_size == (2,)  # the envs reset, in order
    assert torch.equal(rows["observation"], td["observation"][[1, 3]])
    assert torch.equal(td["desired_goal"][[0, 2]], before[[0, 2]])
    rollout = env.rollout(5, zero_policy, tensordict=td, auto_reset=False)
    assert torch.equal(rollout["next", "reward"], REWARD(rollout["next", "achieved_goal"], rollout["desired_goal"]))


@pytest.mark.parametrize("batched", ["serial", "parallel"])
def test_reset_rows_of_batched_envs_are_flattened(batched: str) -> None:
    proposer = StartRecorder()
    make = functools.partial(CrossGrid, batch_size=1, horizon=4, seed=0)
    base = SerialEnv(2, make) if batched == "serial" else ParallelEnv(2, make, mp_start_method="fork")
    env = TransformedEnv(base, ResetGoal(proposer))
    try:
        td = env.reset()
        assert proposer.rows[-1].batch_size == (2,)
        assert torch.equal(proposer.rows[-1]["observation"], td["observation"].reshape(2, -1))
        td["_reset"] = torch.tensor([[[True]], [[False]]])
        td = env.reset(td)
        assert proposer.rows[-1].batch_size == (1,)
        assert torch.equal(td["desired_goal"][0, 0], td["achieved_goal"][0, 0] + torch.tensor([0.3, -0.2]))
    finally:
        env.close()


def test_a_missing_reset_key_is_named() -> None:
    class NeedsVelocity(StartRecorder):
        reset_keys = ("velocity",)

    env = TransformedEnv(CrossGrid(batch_size=2, seed=0), ResetGoal(NeedsVelocity()))
    with pytest.raises(KeyError, match=r"NeedsVelocity reads \['velocity'\] at reset"):
        env.reset()


def test_proposers_without_reset_keys_are_asked_propose() -> None:
    class NoRows(RecordingProposer):
        def propose_at_reset(self, reset_data: TensorDictBase) -> torch.Tensor:
            raise AssertionError("a proposer without reset keys is asked propose(k)")

    proposer = NoRows()
    env = TransformedEnv(CrossGrid(batch_size=3, seed=0), ResetGoal(proposer))
    td = env.reset()
    assert torch.equal(td["desired_goal"], proposer.calls[-1])
