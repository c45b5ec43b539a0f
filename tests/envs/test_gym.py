"""Tests of dcg's gymnasium envs: API conformance, seeding, rewards, truncation and the batched vector env."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from torchrl.envs.utils import step_mdp

import dcg  # noqa: F401  (importing dcg alone registers the ids)
from dcg.envs import CrossGrid, MazeGrid
from dcg.envs.gym import ENV_IDS, GridGoalEnv, GridGoalVectorEnv
from dcg.reward import GoalReward

IDS = sorted(ENV_IDS)
TORCHRL_ENVS = {"dcg/CrossGrid-v0": CrossGrid, "dcg/MazeGrid-v0": MazeGrid}


def _actions(n_steps: int, shape: tuple[int, ...] = (2,), seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, size=(n_steps, *shape)).astype(np.float32)


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_passes_without_warnings(env_id):
    env = gymnasium.make(env_id)
    assert isinstance(env.unwrapped, GridGoalEnv)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_trajectory(env_id):
    actions = _actions(40)

    def trajectory(seed):
        env = gymnasium.make(env_id)
        obs, _ = env.reset(seed=seed)
        out = [obs["desired_goal"]]
        for a in actions:
            obs, reward, *_ = env.step(a)
            out.append(np.concatenate([obs["observation"], obs["desired_goal"], [reward]]))
        obs, _ = env.reset()  # the next, unseeded reset is fixed by the seed too
        out.append(obs["desired_goal"])
        return np.concatenate(out)

    np.testing.assert_array_equal(trajectory(3), trajectory(3))
    assert not np.array_equal(trajectory(3), trajectory(4))


@pytest.mark.parametrize("env_id", IDS)
def test_reset_goal_is_feasible_and_in_observation(env_id):
    env = gymnasium.make(env_id).unwrapped
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        assert env.goal.dtype == np.float32 and env.goal.shape == (2,)
        np.testing.assert_array_equal(obs["desired_goal"], env.goal)
        assert bool(env.layout.is_feasible(torch.from_numpy(env.goal)))
        np.testing.assert_array_equal(obs["achieved_goal"], np.asarray(env.layout.start, dtype=np.float32))
        assert info["is_success"] in (0.0, 1.0)
    obs, _ = env.reset(options={"goal": [0.1, 0.0]})
    np.testing.assert_array_equal(obs["desired_goal"], np.array([0.1, 0.0], dtype=np.float32))


@pytest.mark.parametrize("env_id", IDS)
def test_physics_matches_torchrl_env(env_id):
    env = gymnasium.make(env_id).unwrapped
    obs, _ = env.reset(seed=0)
    trl = TORCHRL_ENVS[env_id](seed=0)
    td = trl.reset()
    td["desired_goal"] = torch.from_numpy(env.goal).unsqueeze(0)
    for a in _actions(200, seed=1) * 1.5:  # some actions outside [-1, 1], clipped by both
        obs, reward, terminated, truncated, _ = env.step(a)
        td["action"] = torch.from_numpy(a).unsqueeze(0)
        td = trl.step(td)
        np.testing.assert_array_equal(obs["observation"], td["next", "observation"][0].numpy())
        assert reward == float(td["next", "reward"])
        assert truncated == bool(td["next", "truncated"])
        if truncated:
            break
        td = step_mdp(td)
    assert truncated


def test_compute_reward_vectorised_matches_per_sample():
    env = gymnasium.make("dcg/CrossGrid-v0").unwrapped
    rng = np.random.default_rng(0)
    achieved = rng.uniform(-1, 1, size=(4, 6, 2)).astype(np.float32)
    # half of the desired goals close to the achieved ones, so that both rewards occur
    desired = achieved + rng.normal(0, 0.15, size=achieved.shape).astype(np.float32)
    rewards = env.compute_reward(achieved, desired, {})
    assert rewards.shape == (4, 6) and rewards.dtype == np.float32
    assert set(np.unique(rewards)) == {-1.0, 0.0}
    reward_fn = GoalReward(0.02)
    for i in range(4):
        for j in range(6):
            single = env.compute_reward(achieved[i, j], desired[i, j], {})
            assert single.shape == ()
            assert float(single) == rewards[i, j]
            expected = float(reward_fn(torch.from_numpy(achieved[i, j]), torch.from_numpy(desired[i, j])))
            assert rewards[i, j] == expected
    # broadcasting one desired goal against a batch, and float64 inputs
    np.testing.assert_array_equal(
        env.compute_reward(achieved[0], desired[0, 0], None),
        [env.compute_reward(a, desired[0, 0], None) for a in achieved[0]],
    )
    assert env.compute_reward(achieved.astype(np.float64), desired.astype(np.float64), {}).shape == (4, 6)
    assert env.compute_terminated(achieved, desired, {}).shape == (4, 6)


def test_compute_reward_matches_step_reward():
    env = gymnasium.make("dcg/MazeGrid-v0").unwrapped
    obs, _ = env.reset(seed=1)
    for a in _actions(30, seed=2):
        obs, reward, _, _, info = env.step(a)
        assert reward == float(env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
        assert info["is_success"] == reward + 1.0


def test_setting_goal_after_reset_changes_reward():
    env = gymnasium.make("dcg/CrossGrid-v0")
    env.reset(seed=0)
    env.unwrapped.goal = np.array([0.9, 0.0], dtype=np.float32)
    obs, reward, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert reward == -1.0 and info["is_success"] == 0.0
    np.testing.assert_array_equal(obs["desired_goal"], np.array([0.9, 0.0], dtype=np.float32))
    env.unwrapped.goal = obs["achieved_goal"] + np.float32(0.05)  # squared distance 0.005 < 0.02
    obs, reward, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert reward == 0.0 and info["is_success"] == 1.0
    np.testing.assert_array_equal(obs["desired_goal"], env.unwrapped.goal)
    env.unwrapped.goal = np.zeros(3)
    with pytest.raises(ValueError, match="goal must have shape"):
        env.step(np.zeros(2, dtype=np.float32))


@pytest.mark.parametrize("env_id", IDS)
def test_truncation_at_150(env_id):
    env = gymnasium.make(env_id)
    assert env.spec.max_episode_steps is None  # the env truncates itself
    env.reset(seed=0)
    for t in range(1, 151):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert terminated is False
        assert truncated is (t == 150)


def test_invalid_arguments():
    with pytest.raises(ValueError, match="max_speed"):
        GridGoalEnv(max_speed=-1.0)
    with pytest.raises(ValueError, match="horizon"):
        GridGoalEnv(horizon=0)
    with pytest.raises(ValueError, match="render"):
        GridGoalEnv(render_mode="human")
    with pytest.raises(ValueError, match="num_envs"):
        GridGoalVectorEnv(0)
    env = GridGoalEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, dtype=np.float32))


def test_layout_defaults_follow_torchrl_envs():
    cross, maze = GridGoalEnv("crossgrid"), GridGoalEnv("mazegrid")
    assert (cross.max_speed, cross.max_acceleration) == (CrossGrid().max_speed, CrossGrid().max_acceleration)
    assert (maze.max_speed, maze.max_acceleration) == (MazeGrid().max_speed, MazeGrid().max_acceleration)


# -- the vector env ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", IDS)
def test_make_vec_gives_batched_vector_env(env_id):
    envs = gymnasium.make_vec(env_id, num_envs=5, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, GridGoalVectorEnv)
    assert isinstance(envs, gymnasium.vector.VectorEnv)
    assert isinstance(gymnasium.make_vec(env_id, num_envs=2).unwrapped, GridGoalVectorEnv)  # the default mode
    assert envs.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    assert envs.single_observation_space == gymnasium.make(env_id).observation_space
    obs, info = envs.reset(seed=0)
    assert obs in envs.observation_space
    assert info["is_success"].shape == (5,)
    obs, rewards, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert obs in envs.observation_space
    assert rewards.shape == terminated.shape == truncated.shape == (5,)
    assert rewards.dtype == np.float64 and truncated.dtype == np.bool_
    envs.close()


@pytest.mark.parametrize("env_id", IDS)
def test_vector_env_matches_single_envs_step_for_step(env_id):
    """Same actions and goals: the batched env equals a SyncVectorEnv of GridGoalEnv, autoresets included."""
    n, horizon = 4, 60
    vec = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", horizon=horizon)
    sync = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="sync", horizon=horizon)
    vec_obs, _ = vec.reset(seed=0)
    sync_obs, _ = sync.reset(seed=10)
    for key in ("observation", "achieved_goal"):
        np.testing.assert_array_equal(vec_obs[key], sync_obs[key])
    vec.unwrapped.goal = sync_obs["desired_goal"].copy()
    resets = (horizon, 2 * horizon + 1)  # the autoreset steps (the autoreset step is not a step of the new episode)
    n_truncated = 0
    for t, actions in enumerate(_actions(2 * horizon + 5, (n, 2), seed=3) * 1.2):
        vec_obs, vec_r, vec_term, vec_trunc, vec_info = vec.step(actions)
        sync_obs, sync_r, sync_term, sync_trunc, sync_info = sync.step(actions)
        if t in resets:  # both envs sampled new goals: give the batched env those of the sync env
            vec.unwrapped.goal = sync_obs["desired_goal"].copy()
            vec_obs["desired_goal"] = sync_obs["desired_goal"]
            vec_info["is_success"] = sync_info["is_success"]  # the reset state against another goal
            np.testing.assert_array_equal(vec_r, 0.0)
        for key in ("observation", "achieved_goal", "desired_goal"):
            np.testing.assert_array_equal(vec_obs[key], sync_obs[key], err_msg=f"{key} at step {t}")
        np.testing.assert_array_equal(vec_r, sync_r, err_msg=f"reward at step {t}")
        np.testing.assert_array_equal(vec_term, sync_term)
        np.testing.assert_array_equal(vec_trunc, sync_trunc, err_msg=f"truncated at step {t}")
        np.testing.assert_array_equal(vec_info["is_success"], sync_info["is_success"])
        n_truncated += int(vec_trunc.all())
    assert n_truncated == 2


def test_vector_env_seeding_and_partial_reset():
    def goals(seed):
        envs = GridGoalVectorEnv(6, "mazegrid")
        first = envs.reset(seed=seed)[0]["desired_goal"]
        return np.concatenate([first, envs.reset()[0]["desired_goal"]])

    np.testing.assert_array_equal(goals(1), goals(1))
    assert not np.array_equal(goals(1), goals(2))
    envs = GridGoalVectorEnv(3)
    envs.reset(seed=0)
    for _ in range(5):
        obs, *_ = envs.step(np.ones((3, 2), dtype=np.float32))
    before = envs.goal.copy()
    mask = np.array([True, False, True])
    obs, _ = envs.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(obs["achieved_goal"][mask], 0.0)
    assert (obs["achieved_goal"][~mask] > 0).all()
    np.testing.assert_array_equal(obs["desired_goal"][~mask], before[~mask])
    assert bool(envs.layout.is_feasible(torch.from_numpy(envs.goal)).all())
    with pytest.raises(TypeError, match="one int seed"):
        envs.reset(seed=[0, 1, 2])


def test_vector_env_truncates_at_150_and_autoresets():
    envs = GridGoalVectorEnv(2, "crossgrid")
    envs.reset(seed=0)
    actions = np.ones((2, 2), dtype=np.float32)
    for t in range(1, 151):
        obs, rewards, terminated, truncated, _ = envs.step(actions)
        assert not terminated.any()
        assert truncated.all() == (t == 150) and truncated.any() == (t == 150)
    obs, rewards, terminated, truncated, _ = envs.step(actions)  # next-step autoreset
    np.testing.assert_array_equal(rewards, 0.0)
    assert not truncated.any()
    np.testing.assert_array_equal(obs["observation"][:, :4], 0.0)
    obs, *_ = envs.step(actions)
    assert (obs["observation"][:, 2:4] > 0).all()


def test_rgb_array_render_shows_the_agent_move():
    env = gymnasium.make("dcg/CrossGrid-v0", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[-1] == 3
    for _ in range(60):
        env.step(np.array([1.0, 0.0], dtype=np.float32))
    assert (env.render() != first).any()
    with pytest.raises(ValueError, match="render_mode"):
        GridGoalEnv(render_mode="svg")
