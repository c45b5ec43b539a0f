"""Tests of GoalEnvBatch: k gymnasium GoalEnvs as one batched TorchRL env that takes its goal from the step input."""

from __future__ import annotations

from functools import partial

import gymnasium
import numpy as np
import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs import Compose, ParallelEnv, RewardSum, SerialEnv, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs

import dcg  # noqa: F401  (registers the ids)
from dcg.envs.goal_env_batch import GoalEnvBatch
from dcg.proposers import FixedGoalProposer
from dcg.reward import GoalReward
from dcg.transforms import ResetGoal

GRID = "dcg/CrossGrid-v0"
REACH, BLOCK = "dcg/HandReachThumbsUp-v0", "dcg/HandBlockRotateX-v0"
GRID_REWARD = GoalReward(0.02, squared=True)  # CrossGrid's reward
# CrossGrid starts at (0, 0) and moves at most 0.01 per step: goal 0 is reached at once, the others are far
GOALS = torch.tensor([[0.0, 0.05], [0.5, 0.0], [0.0, -0.5], [-0.5, 0.0], [0.05, 0.0], [0.0, 0.5]])


def _actions(steps: int, shape: tuple[int, ...], seed: int = 0) -> torch.Tensor:
    return torch.rand(steps, *shape, generator=torch.Generator().manual_seed(seed)) * 2 - 1


def _step_all(env, actions: torch.Tensor):
    """Step ``env`` through ``actions`` with step_and_maybe_reset; the stacked step outputs."""
    td, out = env.reset(), []
    for action in actions:
        td["action"] = action
        data, td = env.step_and_maybe_reset(td)
        out.append(data.clone())
    return torch.stack(out, -1)


def _check_grid_goals(data, goals: torch.Tensor) -> None:
    """``data`` [..., T] of CrossGrid under the fixed goals ``goals`` [..., 2]: observed, rewarded, succeeded."""
    assert (data["desired_goal"] == goals[..., None, :]).all()
    assert (data["next", "desired_goal"] == goals[..., None, :]).all()
    reward, success = GRID_REWARD.reward_and_success(data["next", "achieved_goal"], data["next", "desired_goal"])
    assert torch.equal(data["next", "reward"], reward)
    assert torch.equal(data["next", "success"].squeeze(-1), success)


# -- specs -----------------------------------------------------------------------------------------------------------
def test_specs_grid() -> None:
    env = GoalEnvBatch(GRID, 3, seed=0)
    check_env_specs(env)
    assert env.batch_size == torch.Size([3]) and env.horizon == 150
    for key in ("observation", "achieved_goal", "desired_goal"):
        assert env.observation_spec[key].dtype == torch.float32
    assert env.observation_spec["success"].dtype == torch.bool and env.observation_spec["success"].shape == (3, 1)
    assert list(env.state_spec.keys()) == ["desired_goal"]
    assert env.reward_spec.shape == (3, 1) and env.action_spec.shape == (3, 2)
    assert set(env.full_done_spec.keys()) == {"done", "terminated", "truncated"}


@pytest.mark.parametrize("env_id, shapes", [(REACH, (63, 15, 50)), (BLOCK, (61, 7, 75))])
def test_specs_hand(env_id: str, shapes: tuple[int, int, int]) -> None:
    pytest.importorskip("gymnasium_robotics")
    obs_dim, goal_dim, horizon = shapes
    env = GoalEnvBatch(env_id, 2, seed=0)
    check_env_specs(env)
    assert env.horizon == horizon and env.action_spec.shape == (2, 20)
    assert env.observation_spec["observation"].shape == (2, obs_dim)
    assert env.state_spec["desired_goal"].shape == (2, goal_dim)
    assert all(type(sim) is type(sim.unwrapped) for sim in env.sims)  # no gymnasium wrappers on an id's sims


def test_factory_and_errors() -> None:
    env = GoalEnvBatch(lambda: gymnasium.make(GRID), 2, seed=0)
    assert env.horizon == 150 and env.rollout(3).shape == (2, 3)
    assert GoalEnvBatch(GRID, 1, max_episode_steps=7).horizon == 7
    with pytest.raises(TypeError, match="Dict observation space"):
        GoalEnvBatch("CartPole-v1", 1)
    with pytest.raises(TypeError, match="gymnasium id or a callable"):
        GoalEnvBatch(3, 1)
    with pytest.raises(ValueError, match="num_envs"):
        GoalEnvBatch(GRID, 0)
    with pytest.raises(ValueError, match="max_episode_steps"):
        GoalEnvBatch(GRID, 1, max_episode_steps=0)
    with pytest.raises(RuntimeError, match="reset"):
        GoalEnvBatch(GRID, 1).rand_step()


# -- stepping against gymnasium ----------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id, steps", [(GRID, 160), (REACH, 12), (BLOCK, 8)])
def test_matches_gymnasium(env_id: str, steps: int) -> None:
    if env_id != GRID:
        pytest.importorskip("gymnasium_robotics")
    k, seed = 2, 11
    env = GoalEnvBatch(env_id, k, seed=seed)
    peers = [gymnasium.make(env_id) for _ in range(k)]
    first = [peer.reset(seed=seed + i)[0] for i, peer in enumerate(peers)]
    td = env.reset()
    for key in ("observation", "achieved_goal", "desired_goal"):
        assert np.array_equal(td[key].numpy(), np.stack([obs[key] for obs in first]).astype(np.float32))
    actions = _actions(steps, (k, *env.action_spec.shape[1:])).numpy()
    for t, action in enumerate(actions, 1):
        td["action"] = torch.from_numpy(action)
        data, td = env.step_and_maybe_reset(td)
        for i, peer in enumerate(peers):
            obs, reward, terminated, truncated, info = peer.step(action[i])
            for key in ("observation", "achieved_goal", "desired_goal"):
                assert np.array_equal(data["next", key][i].numpy(), obs[key].astype(np.float32)), (t, i, key)
            assert data["next", "reward"][i].item() == reward
            assert data["next", "success"][i].item() == bool(info["is_success"])
            assert data["next", "terminated"][i].item() == terminated
            assert data["next", "truncated"][i].item() == truncated
            if terminated or truncated:
                obs, _ = peer.reset()
                assert np.array_equal(td["observation"][i].numpy(), obs["observation"].astype(np.float32))


@pytest.mark.parametrize("env_id", [REACH, BLOCK])
def test_batched_robot_step_matches_each_envs_own_step(env_id: str) -> None:
    """The hand envs' batched reward / success path gives exactly what every sim's own ``step`` gives."""
    pytest.importorskip("gymnasium_robotics")
    k, seed = 4, 3
    batched, each = GoalEnvBatch(env_id, k, seed=seed), GoalEnvBatch(env_id, k, seed=seed)
    assert batched._batched_robot
    each._batched_robot = False
    tds = [batched.reset(), each.reset()]
    # goals: two sims get their own start (reached by small actions at first: successes), two keep theirs
    goals = tds[0]["desired_goal"].clone()
    goals[:2] = tds[0]["achieved_goal"][:2]
    actions = _actions(6, (k, 20), seed=1) * 0.05
    successes = 0
    for action in actions:
        outs = []
        for i, env in enumerate((batched, each)):
            tds[i]["action"], tds[i]["desired_goal"] = action, goals
            outs.append(env.step(tds[i])["next"])
            tds[i] = outs[-1].clone()
        assert set(outs[0].keys(True, True)) == set(outs[1].keys(True, True))
        for key in outs[0].keys(True, True):
            assert outs[0][key].dtype == outs[1][key].dtype, key
            assert torch.equal(outs[0][key], outs[1][key]), key
        successes += int(outs[0]["success"].sum())
    assert successes > 0  # the comparison covered successful steps too


def test_batched_robot_step_only_for_upstream_step() -> None:
    pytest.importorskip("gymnasium_robotics")
    from dcg.envs.hand import HandReachThumbsUpEnv

    class OwnStep(HandReachThumbsUpEnv):
        def step(self, action):
            return super().step(action)

    OwnStep.__module__ = HandReachThumbsUpEnv.__module__  # so that only its own step rules the batched path out
    assert not GoalEnvBatch(OwnStep, 2)._batched_robot
    assert GoalEnvBatch(HandReachThumbsUpEnv, 2)._batched_robot
    assert not GoalEnvBatch(lambda: gymnasium.make(REACH), 2)._batched_robot  # wrapped: its wrappers must run
    assert not GoalEnvBatch(GRID, 2)._batched_robot


def test_seeding() -> None:
    def goals(seed: int) -> torch.Tensor:
        env = GoalEnvBatch(GRID, 3)
        env.set_seed(seed)
        return env.reset()["desired_goal"]  # CrossGrid's own goals are drawn from each sim's np_random

    assert torch.equal(goals(5), goals(5))
    assert not torch.equal(goals(5), goals(6))
    assert len({tuple(goal.tolist()) for goal in goals(5)}) == 3  # each sim seeded differently
    assert torch.equal(goals(5)[1:], goals(6)[:2])  # sim i gets seed + i, as gymnasium's vector envs
    env = GoalEnvBatch(GRID, 2, seed=3)
    first = env.reset()["desired_goal"]
    assert not torch.equal(env.reset()["desired_goal"], first)  # the seed is used once, then the sims' RNG goes on


# -- episodes --------------------------------------------------------------------------------------------------------
def test_partial_reset() -> None:
    env = GoalEnvBatch(GRID, 3, seed=0, max_episode_steps=6)
    td = env.reset()
    start = td.clone()
    for action in _actions(4, (3, 2)):
        td["action"] = action
        td = env.step(td)["next"].clone()
    moved = td.clone()
    td["_reset"] = torch.tensor([[True], [False], [True]])
    td = env.reset(td)
    for key in ("observation", "achieved_goal"):
        assert torch.equal(td[key][[0, 2]], start[key][[0, 2]])  # back at the start
        assert torch.equal(td[key][1], moved[key][1])
    assert not torch.equal(td["desired_goal"][[0, 2]], start["desired_goal"][[0, 2]])  # new own goals
    assert torch.equal(td["desired_goal"][1], moved["desired_goal"][1])
    assert not td["done"].any()
    truncated = []
    for action in _actions(6, (3, 2), seed=1):  # env 1 has 2 steps left, envs 0 and 2 six
        td["action"] = action
        out = env.step(td)["next"]
        truncated.append(out["truncated"].squeeze(-1).tolist())
        td = out.clone()
    assert [row[1] for row in truncated] == [False, True, True, True, True, True]
    assert [row[0] for row in truncated] == [False] * 5 + [True] == [row[2] for row in truncated]
    td["_reset"] = torch.tensor([[False], [True], [False]])
    td = env.reset(td)
    assert td["truncated"].squeeze(-1).tolist() == [True, False, True]  # the rows not reset are the input's
    assert torch.equal(td["observation"][1], start["observation"][1])


def test_partial_step() -> None:
    env = GoalEnvBatch(GRID, 3, seed=0, max_episode_steps=2)
    td = env.reset()
    td["action"] = torch.ones(3, 2)
    td = env.step(td)["next"].clone()
    before = td.clone()
    td["action"] = torch.ones(3, 2)
    td["_step"] = torch.tensor([True, False, True])
    out = env.step(td)["next"]
    assert torch.equal(out["observation"][1], before["observation"][1]) and out["reward"][1].item() == 0.0
    assert not torch.equal(out["observation"][[0, 2]], before["observation"][[0, 2]])
    assert out["truncated"].squeeze(-1).tolist() == [True, False, True]  # env 1 has one step left
    td = out.clone()
    td["action"] = torch.ones(3, 2)
    assert env.step(td)["next", "truncated"].squeeze(-1).tolist() == [True, True, True]


def test_truncation_at_horizon() -> None:
    env = GoalEnvBatch(GRID, 2, seed=0, max_episode_steps=7)
    rollout = env.rollout(20, break_when_any_done=False)  # auto-resets on truncation
    truncated = rollout["next", "truncated"].squeeze(-1)
    expected = torch.zeros(20, dtype=torch.bool)
    expected[[6, 13]] = True
    assert (truncated == expected).all()
    assert torch.equal(rollout["next", "done"], rollout["next", "truncated"])
    assert not rollout["next", "terminated"].any()
    start = rollout["observation"][:, 0]
    assert torch.equal(rollout["observation"][:, 7], start) and torch.equal(rollout["observation"][:, 14], start)


def test_hand_truncates_at_its_max_episode_steps() -> None:
    pytest.importorskip("gymnasium_robotics")
    env = GoalEnvBatch(REACH, 1, seed=0)
    rollout = env.rollout(60, break_when_any_done=False)
    assert rollout["next", "truncated"][0, :, 0].nonzero().flatten().tolist() == [49]


# -- the injected goal -----------------------------------------------------------------------------------------------
def test_reset_goal_alone() -> None:
    base = GoalEnvBatch(GRID, 4, seed=0)
    env = TransformedEnv(base, ResetGoal(FixedGoalProposer(GOALS[:4])))
    check_env_specs(env)
    data = env.rollout(5)
    _check_grid_goals(data, GOALS[:4])
    assert torch.equal(base.sim_goals(), GOALS[:4])
    assert [sim.goal.tolist() for sim in base.unwrapped_sims] == GOALS[:4].tolist()
    assert data["next", "success"][0].all() and not data["next", "success"][1:].any()


def test_goal_edited_in_place() -> None:
    env = GoalEnvBatch(GRID, 2, seed=0)
    td = env.reset()
    td["desired_goal"][0] = GOALS[0]  # written into the reset output's own tensor
    td["action"] = torch.zeros(2, 2)
    out = env.step(td)["next"]
    assert torch.equal(env.sim_goals()[0], GOALS[0]) and torch.equal(out["desired_goal"][0], GOALS[0])
    assert out["reward"][0].item() == 0.0 and out["success"][0].item()


def test_reset_goal_in_compose() -> None:
    base = GoalEnvBatch(GRID, 4, seed=0)
    env = TransformedEnv(base, Compose(StepCounter(), ResetGoal(FixedGoalProposer(GOALS[:4])), RewardSum()))
    check_env_specs(env)
    data = env.rollout(5)
    _check_grid_goals(data, GOALS[:4])
    assert torch.equal(base.sim_goals(), GOALS[:4])
    assert data["next", "episode_reward"][:, -1, 0].tolist() == [0.0, -5.0, -5.0, -5.0]


def test_reset_goal_serial_env() -> None:
    env = TransformedEnv(SerialEnv(2, partial(GoalEnvBatch, GRID, 2)), ResetGoal(FixedGoalProposer(GOALS[:4])))
    check_env_specs(env)
    goals = GOALS[:4].reshape(2, 2, 2)
    data = env.rollout(4)
    assert data.shape == (2, 2, 4)
    _check_grid_goals(data, goals)
    assert torch.equal(torch.stack(env.base_env.sim_goals()), goals)
    env.close()


def test_reset_goal_parallel_env() -> None:
    env = TransformedEnv(
        ParallelEnv(2, partial(GoalEnvBatch, GRID, 2, max_episode_steps=3)), ResetGoal(FixedGoalProposer(GOALS))
    )
    try:
        data = _step_all(env, _actions(5, (2, 2, 2)))  # reset at step 3: the next goals of the cycle
        first, second = GOALS[:4].reshape(2, 2, 2), GOALS[[4, 5, 0, 1]].reshape(2, 2, 2)
        _check_grid_goals(data[..., :3], first)
        _check_grid_goals(data[..., 3:], second)
        assert torch.equal(torch.stack(env.base_env.sim_goals()), second)  # the worker processes' sims hold them
    finally:
        env.close()


def test_reset_goal_hand() -> None:
    pytest.importorskip("gymnasium_robotics")
    from dcg.envs.hand_targets import load_hand_targets

    base = GoalEnvBatch(REACH, 2, seed=0)
    reached = base.reset()["achieved_goal"][0]  # the start pose's fingertips: a goal that a zero action keeps
    goals = torch.stack([reached, load_hand_targets(REACH)["train"][0]])
    env = TransformedEnv(base, ResetGoal(FixedGoalProposer(goals)))
    td = env.reset()
    assert torch.equal(td["desired_goal"], goals)
    td["action"] = torch.zeros(2, 20)
    out = env.step(td)["next"]
    assert torch.equal(out["desired_goal"], goals)
    assert torch.equal(base.sim_goals(), goals)
    assert out["reward"].squeeze(-1).tolist() == [0.0, -1.0] and out["success"].squeeze(-1).tolist() == [True, False]
    own = base.unwrapped_sims[1].compute_reward(out["achieved_goal"].numpy(), goals.numpy(), None)
    assert out["reward"].squeeze(-1).tolist() == own.tolist()


def test_collector() -> None:
    env = TransformedEnv(GoalEnvBatch(GRID, 4, seed=0, max_episode_steps=10), ResetGoal(FixedGoalProposer(GOALS)))
    collector = Collector(env, None, frames_per_batch=72, total_frames=72)  # 18 steps: one reset, after step 10
    try:
        data = next(iter(collector))
    finally:
        collector.shutdown()
    assert data.shape == (4, 18)
    _check_grid_goals(data[:, :10], GOALS[:4])
    _check_grid_goals(data[:, 10:], GOALS[[4, 5, 0, 1]])
    assert data["next", "truncated"].squeeze(-1).nonzero()[:, 1].unique().tolist() == [9]
    assert torch.equal(env.base_env.sim_goals(), GOALS[[4, 5, 0, 1]])


# -- every GoalEnv family: goals set through `goal` after the env's first reset, success the env's own -----------------
class _TinyGoalEnv(gymnasium.Env):
    """A 1-D GoalEnv that moves to its action: reward ``rewards[reached]``; ``info`` as ``info_key`` says.

    ``goal_attribute=False``: the goal lives under another name (an env dcg cannot tell a goal); ``lie=True``: the
    reported success is the opposite of the reward's.
    """

    def __init__(self, rewards=(0.0, 1.0), info_key="is_success", goal_attribute=True, lie=False):
        box = gymnasium.spaces.Box(-10.0, 10.0, shape=(1,), dtype=np.float32)
        self.observation_space = gymnasium.spaces.Dict(observation=box, achieved_goal=box, desired_goal=box)
        self.action_space = box
        self.rewards, self.info_key, self.goal_attribute, self.lie = rewards, info_key, goal_attribute, lie
        self._target = np.zeros(1, dtype=np.float32)
        self._x = np.zeros(1, dtype=np.float32)

    @property
    def _goal(self):
        return self.goal if self.goal_attribute else self._target

    def _obs(self):
        return {"observation": self._x.copy(), "achieved_goal": self._x.copy(), "desired_goal": self._goal.copy()}

    def compute_reward(self, achieved_goal, desired_goal, info):
        reached = np.abs(np.asarray(achieved_goal) - np.asarray(desired_goal))[..., 0] < 0.5
        return np.where(reached, self.rewards[1], self.rewards[0])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        goal = self.np_random.uniform(-5, 5, size=1).astype(np.float32)
        if self.goal_attribute:
            self.goal = goal
        self._target, self._x = goal, np.zeros(1, dtype=np.float32)
        return self._obs(), {}

    def step(self, action):
        self._x = np.asarray(action, dtype=np.float32).reshape(1)
        reward = float(self.compute_reward(self._x, self._goal, {}))
        info = {}
        if self.info_key is not None:
            info[self.info_key] = float((reward == self.rewards[1]) != self.lie)
        return self._obs(), reward, False, False, info


def _step_to(env, td, position: float):
    td["action"] = torch.full((env.num_envs, 1), position)
    return env.step(td)["next"]


@pytest.mark.parametrize("info_key", ["is_success", "success", None])
def test_success_is_the_envs_own_whatever_its_reward_convention(info_key) -> None:
    """A 1 / 0 reward: success from info["is_success"], info["success"] (the Maze envs) or the reward itself."""
    env = GoalEnvBatch(partial(_TinyGoalEnv, info_key=info_key), 2, max_episode_steps=10, seed=0)
    td = env.reset()
    td["desired_goal"] = torch.tensor([[1.0], [3.0]])  # injected through the sims' `goal`
    out = _step_to(env, td, 1.0)
    assert out["reward"].view(-1).tolist() == [1.0, 0.0] and out["success"].view(-1).tolist() == [True, False]
    assert env.sim_goals().view(-1).tolist() == [1.0, 3.0]


def test_env_without_goal_attribute_runs_on_its_own_goals_only() -> None:
    env = GoalEnvBatch(partial(_TinyGoalEnv, goal_attribute=False), 2, max_episode_steps=5, seed=0)
    rollout = env.rollout(5)  # no goal transform: nothing to set
    assert (rollout["next", "desired_goal"] == rollout["desired_goal"][:, :1]).all()
    td = env.reset()
    td["desired_goal"] = torch.zeros(2, 1)
    with pytest.raises(TypeError, match="no `goal` attribute.*goals=env"):
        _step_to(env, td, 0.0)


def test_a_success_that_contradicts_the_reward_is_an_error() -> None:
    env = GoalEnvBatch(partial(_TinyGoalEnv, lie=True), 1, max_episode_steps=5, seed=0)
    with pytest.raises(RuntimeError, match="success and reward disagree"):
        env.rollout(2)


def test_point_maze_goals_success_and_reward() -> None:
    """PointMaze: its goal is drawn at reset (no `goal` before); reward 1 at the goal; success is info["success"]."""
    pytest.importorskip("gymnasium_robotics")
    env = GoalEnvBatch("PointMaze_UMaze-v3", 3, seed=0)
    check_env_specs(env)
    assert env.horizon == 300
    td = env.reset()
    own = td["desired_goal"].clone()
    td["desired_goal"] = td["achieved_goal"].clone()
    td["desired_goal"][2] += 2.0
    td["action"] = torch.zeros(3, 2)
    out = env.step(td)["next"]
    assert out["reward"].view(-1).tolist() == [1.0, 1.0, 0.0] and out["success"].view(-1).tolist() == [
        True,
        True,
        False,
    ]
    assert torch.allclose(env.sim_goals(), td["desired_goal"]) and not torch.allclose(env.sim_goals(), own)
    sim = env.unwrapped_sims[2]  # the goal's marker moved with it
    assert np.allclose(sim.point_env.model.site_pos[sim.target_site_id][:2], td["desired_goal"][2].numpy())
    rollout = GoalEnvBatch("PointMaze_UMaze-v3", 2, seed=0).rollout(300)  # its own goals: never overridden
    assert (rollout["next", "desired_goal"] == rollout["desired_goal"][:, :1]).all()
    assert bool(rollout["next", "truncated"][:, -1].all())
