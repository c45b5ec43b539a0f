"""Tests of dcg's Shadow Hand envs (dcg.envs.hand) and their target sets (dcg.envs.hand_targets)."""

from __future__ import annotations

import importlib.util
import pickle
import sys
import warnings

import numpy as np
import pytest
import torch

pytest.importorskip("gymnasium_robotics")

import gymnasium  # noqa: E402
import mujoco  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402
from gymnasium_robotics.envs.shadow_dexterous_hand.manipulate import MujocoManipulateEnv  # noqa: E402
from gymnasium_robotics.utils import mujoco_utils  # noqa: E402
from torchrl.envs import Compose, DoubleToFloat, GymEnv, TransformedEnv  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

import dcg  # noqa: E402, F401  (registers the ids)
from dcg.envs import hand as hand_module  # noqa: E402
from dcg.envs import hand_targets  # noqa: E402
from dcg.envs.gym import HAND_ENV_IDS  # noqa: E402
from dcg.envs.hand import (  # noqa: E402
    HandBlockRotateXEnv,
    HandReachThumbsUpEnv,
    actuator_position_matrix,
    quat_mul,
    rotation_distance,
)
from dcg.proposers import FixedGoalProposer  # noqa: E402
from dcg.reward import GoalEnvReward  # noqa: E402
from dcg.transforms import ResetGoal  # noqa: E402

REACH, BLOCK = "dcg/HandReachThumbsUp-v0", "dcg/HandBlockRotateX-v0"
SHAPES = {REACH: (63, 15, 50), BLOCK: (61, 7, 75)}  # observation, goal, steps per episode


@pytest.fixture(scope="module")
def reach() -> HandReachThumbsUpEnv:
    return HandReachThumbsUpEnv()


@pytest.fixture(scope="module")
def block() -> HandBlockRotateXEnv:
    return HandBlockRotateXEnv()


@pytest.fixture(scope="module")
def targets() -> dict[str, dict[str, torch.Tensor]]:
    return {name: hand_targets.load_hand_targets(name) for name in hand_targets.TARGET_SETS}


# -- construction, stepping, episode length --------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", [REACH, BLOCK])
def test_make_step_and_truncate(env_id: str) -> None:
    obs_dim, goal_dim, steps = SHAPES[env_id]
    assert gymnasium.spec(env_id).entry_point == HAND_ENV_IDS[env_id][0]  # a string: registering imports no mujoco
    env = gymnasium.make(env_id)
    assert env.spec.max_episode_steps == steps
    obs, info = env.reset(seed=0)
    assert obs["observation"].shape == (obs_dim,) and obs["desired_goal"].shape == (goal_dim,)
    assert obs["achieved_goal"].shape == (goal_dim,) and env.action_space.shape == (20,)
    assert set(info) == {"is_success"}
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 20)).astype(np.float32)
    for t, action in enumerate(actions, 1):
        obs, reward, terminated, truncated, info = env.step(action)
        assert env.observation_space.contains(obs) and reward in (0.0, -1.0) and not terminated
        assert truncated == (t == steps)
    env.close()


def test_observation_matches_upstream(reach: HandReachThumbsUpEnv, block: HandBlockRotateXEnv) -> None:
    for env in (reach, block):
        env.reset(seed=1)
        env.step(np.full(20, 0.3))
        qpos, qvel = mujoco_utils.robot_get_obs(env.model, env.data, env._model_names.joint_names)
        obs = env._get_obs()["observation"]
        np.testing.assert_array_equal(obs[:48], np.concatenate([qpos, qvel]))
    tips = [mujoco_utils.get_site_xpos(reach.model, reach.data, name) for name in reach.fingertip_sites]
    np.testing.assert_array_equal(reach._get_obs()["achieved_goal"], np.concatenate(tips))
    object_qpos = mujoco_utils.get_joint_qpos(block.model, block.data, "object:joint")
    object_qvel = mujoco_utils.get_joint_qvel(block.model, block.data, "object:joint")
    np.testing.assert_array_equal(block._get_obs()["observation"][48:], np.concatenate([object_qvel, object_qpos]))


def test_bad_arguments() -> None:
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="n_substeps"):
            HandReachThumbsUpEnv(n_substeps=bad)
    with pytest.raises(ValueError, match="distance_threshold"):
        HandReachThumbsUpEnv(distance_threshold=-1.0)
    with pytest.raises(ValueError, match="target_position"):
        HandBlockRotateXEnv(target_position="random")
    with pytest.raises(TypeError, match="target_rotation"):
        HandBlockRotateXEnv(target_rotation="xyz")


def test_missing_robotics_raises_a_clear_import_error(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in list(sys.modules):
        if name == "gymnasium_robotics" or name.startswith("gymnasium_robotics."):
            monkeypatch.setitem(sys.modules, name, None)  # an import of it now raises ImportError
    spec = importlib.util.spec_from_file_location("_hand_without_robotics", hand_module.__file__)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for cls in (module.HandReachThumbsUpEnv, module.HandBlockRotateXEnv):
        with pytest.raises(ImportError, match=r"pip install 'dcg\[robotics\]'"):
            cls()


def test_pickle_keeps_the_arguments() -> None:
    env = pickle.loads(pickle.dumps(HandReachThumbsUpEnv(n_substeps=4, distance_threshold=0.02)))
    assert (env.n_substeps, env.distance_threshold, env.relative_control) == (4, 0.02, True)


# -- control ---------------------------------------------------------------------------------------------------------
def test_actuator_positions_follow_the_transmissions(reach: HandReachThumbsUpEnv) -> None:
    model = reach.model
    assert (model.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT).all()  # the J1 actuators drive J1 alone here
    reach.reset(seed=0)
    reach.step(np.random.default_rng(0).uniform(-1, 1, 20))
    mujoco.mj_forward(model, reach.data)
    np.testing.assert_allclose(reach.actuator_positions(), reach.data.actuator_length, atol=1e-12)
    np.testing.assert_array_equal(actuator_position_matrix(model), reach._ctrl_from_qpos)


def test_relative_control_writes_ctrl_and_moves_the_joints(reach: HandReachThumbsUpEnv) -> None:
    reach.reset(seed=0)
    model, data = reach.model, reach.data
    low, high = model.actuator_ctrlrange.T
    action = np.zeros(20)
    moved = {4: 0.5, 15: -0.5, 0: 0.5, 19: -0.5}  # FFJ1 +, THJ4 -, WRJ1 +, THJ0 -
    for i, a in moved.items():
        action[i] = a
    action[3] = -1.0  # FFJ2 at 0.32 would go below 0: clipped to the control range
    before = reach.actuator_positions().copy()
    reach.step(action.astype(np.float32))
    expected = np.clip(before + action * (high - low) / 2, low, high)
    np.testing.assert_allclose(data.ctrl, expected, atol=1e-6)  # float32 action
    assert data.ctrl[3] == 0.0
    after_one = reach.actuator_positions() - before
    for i, a in moved.items():
        assert np.sign(after_one[i]) == np.sign(a)  # the first step already moves the commanded way
    mujoco.mj_step(model, data, nstep=100 * reach.n_substeps)  # hold those targets for 100 more env steps (1 s)
    delta = reach.actuator_positions() - before
    for i in moved:
        commanded = expected[i] - before[i]
        assert abs(delta[i] - commanded) < 0.1 * abs(commanded), (i, delta[i], commanded)


def test_zero_relative_action_holds_the_fingers(reach: HandReachThumbsUpEnv) -> None:
    # upstream added J0 to the J1 targets (about 0.86 rad of curl over 50 steps); here J1 is asked to stay
    reach.reset(seed=0)
    start = reach.data.qpos.copy()
    for _ in range(50):
        reach.step(np.zeros(20, dtype=np.float32))
    joints = [f"robot0:{finger}J{k}" for finger in ("FF", "MF", "RF", "LF") for k in (0, 1)]
    index = [reach.model.jnt_qposadr[mujoco.mj_name2id(reach.model, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in joints]
    assert np.abs(reach.data.qpos[index] - start[index]).max() < 0.05  # J1 and the J0 it drives stay (about 0.013)


def test_absolute_control_maps_the_control_range(block: HandBlockRotateXEnv) -> None:
    assert not block.relative_control
    low, high = block.model.actuator_ctrlrange.T
    block.reset(seed=0)
    block.step(np.zeros(20, dtype=np.float32))
    np.testing.assert_allclose(block.data.ctrl, (low + high) / 2)
    block.step(np.ones(20, dtype=np.float32))
    np.testing.assert_allclose(block.data.ctrl, high)


@pytest.mark.parametrize(("n_substeps", "dt"), [(5, 0.01), (20, 0.04), (3, 0.006)])
def test_n_substeps_sets_dt_and_render_fps(n_substeps: int, dt: float) -> None:
    env = HandReachThumbsUpEnv(n_substeps=n_substeps)
    assert env.n_substeps == n_substeps and env.dt == pytest.approx(dt)
    assert env.metadata["render_fps"] == round(1 / dt)
    assert HandReachThumbsUpEnv.metadata["render_fps"] == 25  # per instance, the class is untouched
    env.reset(seed=0)
    time = env.data.time
    env.step(np.zeros(20, dtype=np.float32))
    assert env.data.time - time == pytest.approx(dt)


def test_block_start_state_does_not_depend_on_n_substeps() -> None:
    starts = [HandBlockRotateXEnv(n_substeps=n).reset(seed=3)[0]["observation"] for n in (5, 20)]
    np.testing.assert_allclose(starts[0], starts[1], atol=1e-10)


# -- goals -----------------------------------------------------------------------------------------------------------
def test_rotate_x_goal_is_a_quarter_turn_and_minus_q_counts(block: HandBlockRotateXEnv) -> None:
    np.testing.assert_allclose(block.start_pose, [1.0, 0.87, 0.2, 1.0, 0.0, 0.0, 0.0])  # the model's default pose
    goal = block.default_goal
    np.testing.assert_allclose(goal[3:], [0.70710678, 0.70710678, 0.0, 0.0])
    assert rotation_distance(goal[3:], block.start_pose[3:]) == pytest.approx(np.pi / 2)
    obs, _ = block.reset(seed=0)
    np.testing.assert_array_equal(obs["desired_goal"], goal)
    # the block settles on the palm about 9 degrees from its default orientation, about pi/2 + 0.09 from the goal
    assert 0.1 < rotation_distance(obs["achieved_goal"][3:], block.start_pose[3:]) < 0.2
    assert abs(rotation_distance(obs["achieved_goal"][3:], goal[3:]) - np.pi / 2) < 0.15
    flipped = np.concatenate([goal[:3], -goal[3:]])
    assert block.compute_reward(goal, flipped, {}) == 0.0 and block._is_success(goal, flipped) == 1.0
    assert MujocoManipulateEnv._goal_distance(block, goal, flipped)[1] == pytest.approx(2 * np.pi)  # upstream's bug
    # position is ignored; a rotation just under / over the threshold
    moved = goal.copy()
    moved[:3] += 1.0
    assert block.compute_reward(moved, goal, {}) == 0.0
    for angle, reward in ((0.099, 0.0), (0.101, -1.0)):
        turn = np.array([np.cos(angle / 2), 0.0, np.sin(angle / 2), 0.0])
        turned = np.concatenate([goal[:3], quat_mul(turn, goal[3:])])
        assert block.compute_reward(turned, goal, {}) == reward
    batch = np.stack([goal, flipped, block.start_pose])
    np.testing.assert_array_equal(block.compute_reward(batch, goal[None], {}), [0.0, 0.0, -1.0])


def test_reset_options_goal(reach: HandReachThumbsUpEnv, targets: dict) -> None:
    goal = targets["hand_reach_thumbs_up"]["train"][0].double().numpy()
    obs, info = reach.reset(seed=0, options={"goal": goal})
    np.testing.assert_array_equal(obs["desired_goal"], goal)
    np.testing.assert_array_equal(reach.goal, goal)
    assert info["is_success"] == 0.0
    obs, info = reach.reset(seed=0, options={"goal": obs["achieved_goal"]})
    assert info["is_success"] == 1.0
    with pytest.raises(ValueError, match=r"options\['goal'\]"):
        reach.reset(options={"goal": np.zeros(7)})


@pytest.mark.parametrize("with_reward_fn", [True, False])
def test_injected_goal_through_gym_env_and_reset_goal(with_reward_fn: bool, targets: dict) -> None:
    base = GymEnv(REACH)
    gym_env = base._env
    start = torch.as_tensor(gym_env.unwrapped.reset(seed=0)[0]["achieved_goal"])
    target = targets["hand_reach_thumbs_up"]["validation"][0]
    goals = torch.stack([start.float(), target])  # reached on the first step; far (about 0.2)
    reward_fn = GoalEnvReward(gym_env) if with_reward_fn else None
    env = TransformedEnv(base, Compose(DoubleToFloat(), ResetGoal(FixedGoalProposer(goals), reward_fn=reward_fn)))
    check_env_specs(env)
    env.transform[-1].proposer.position = 0
    for goal, reached in ((goals[0], True), (goals[1], False)):
        rollout = env.rollout(3, break_when_any_done=False)
        assert rollout["desired_goal"].dtype == torch.float32
        torch.testing.assert_close(rollout["desired_goal"], goal.expand(3, 15))
        torch.testing.assert_close(rollout["next", "desired_goal"], goal.expand(3, 15))
        np.testing.assert_allclose(gym_env.unwrapped.goal, goal.double().numpy())  # the gym env was told
        achieved = rollout["next", "achieved_goal"].double().numpy()
        own = gym_env.unwrapped.compute_reward(achieved, gym_env.unwrapped.goal, None)
        np.testing.assert_array_equal(rollout["next", "reward"].squeeze(-1).numpy(), own)
        assert bool(rollout["next", "reward"][0] == 0.0) == reached
        if with_reward_fn:
            assert bool(rollout["next", "success"][0]) == reached
            assert bool(rollout["success"][0]) == reached  # the reset's success is for the injected goal too


def test_injected_block_goal_is_rewarded(block: HandBlockRotateXEnv) -> None:
    base = GymEnv(BLOCK)
    start = torch.as_tensor(base._env.unwrapped.reset(seed=0)[0]["achieved_goal"]).float()
    flipped = torch.cat([start[:3], -start[3:]])
    goals = torch.stack([flipped, torch.as_tensor(block.default_goal).float()])
    env = TransformedEnv(
        base, Compose(DoubleToFloat(), ResetGoal(FixedGoalProposer(goals), reward_fn=GoalEnvReward(base._env)))
    )
    for goal, reached in ((goals[0], True), (goals[1], False)):
        rollout = env.rollout(2, break_when_any_done=False)
        torch.testing.assert_close(rollout["next", "desired_goal"], goal.expand(2, 7))
        assert bool(rollout["next", "success"][0]) == reached


# -- target sets -----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("name", "dim"), [("hand_reach_thumbs_up", 15), ("hand_block_rotate_x", 7)])
def test_shipped_targets(name: str, dim: int, targets: dict, reach: HandReachThumbsUpEnv, block) -> None:
    split = targets[name]
    assert split["train"].shape == (75, dim) and split["validation"].shape == (25, dim)
    assert split["train"].dtype == split["validation"].dtype == torch.float32
    both = torch.cat([split["train"], split["validation"]]).double().numpy()
    assert np.unique(both, axis=0).shape[0] == 100
    env = reach if dim == 15 else block
    np.testing.assert_array_equal(env.compute_reward(both, both, None), np.zeros(100))
    np.testing.assert_array_equal(np.vectorize(float)(env._is_success(both, both)), np.ones(100))
    if dim == 15:
        env.reset(seed=0)
        d = np.linalg.norm(both - env._get_obs()["achieved_goal"], axis=1)
        assert 0.15 < d.min() and d.max() < 0.25  # all about 0.2 from the start fingertips
    else:
        np.testing.assert_allclose(both[:, :3], np.tile(block.default_goal[:3], (100, 1)), atol=1e-7)
        assert rotation_distance(both[:, 3:], block.default_goal[3:]).max() < np.radians(5.0) + 1e-6
        np.testing.assert_allclose(rotation_distance(both[:, 3:], block.start_pose[3:]), np.pi / 2, atol=0.09)
        assert (both[:, 3] >= 0).all()
    assert hand_targets.load_hand_targets(hand_targets.TARGET_SETS[name])["train"].equal(split["train"])


def test_regenerating_the_targets_reproduces_the_shipped_files(targets: dict, tmp_path) -> None:
    written = hand_targets.main(["--out", str(tmp_path)])
    assert sorted(written) == sorted(hand_targets.TARGET_SETS)
    for name, path in written.items():
        built = torch.load(path, weights_only=True)
        for part in ("train", "validation"):
            torch.testing.assert_close(built[part], targets[name][part], rtol=0, atol=1e-6)


def test_thumbs_up_is_settled_under_control(reach: HandReachThumbsUpEnv) -> None:
    pose = hand_targets.thumbs_up_poses(reach.model, 1, jitter=0.0)
    kinematic = hand_targets.settled_fingertips(reach, pose, settle_steps=0)
    settled = hand_targets.settled_fingertips(reach, pose)
    longer = hand_targets.settled_fingertips(reach, pose, settle_steps=4 * hand_targets.SETTLE_STEPS)
    assert np.linalg.norm(settled - kinematic) > 0.005  # the sag under gravity that forward kinematics misses
    assert np.linalg.norm(longer - settled) < 0.001  # settled: much less than the 0.01 threshold


def test_bad_target_arguments() -> None:
    with pytest.raises(ValueError, match="name"):
        hand_targets.load_hand_targets("nope")
    with pytest.raises(ValueError, match="n_train"):
        hand_targets.split_targets(torch.zeros(10, 2), 10)


# -- API checkers ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", [REACH, BLOCK])
def test_gymnasium_check_env(env_id: str) -> None:
    env = gymnasium.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # the render check would open a "human" window (no display here); rgb_array needs MUJOCO_GL=egl
        check_env(env.unwrapped, skip_render_check=True)
    messages = {str(w.message) for w in caught}
    assert all("infinity" in m for m in messages), messages  # only upstream's unbounded Box spaces are flagged
    env.close()


@pytest.mark.parametrize("env_id", [REACH, BLOCK])
def test_torchrl_check_env_specs(env_id: str) -> None:
    check_env_specs(GymEnv(env_id))
