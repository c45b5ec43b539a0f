"""dcg.harness.tasks: gymnasium GoalEnv tasks of every family, their targets and reward ranges."""

import pytest
import torch

from dcg.harness.tasks import make_task


def test_a_gymnasium_id_needs_targets_unless_it_draws_its_own():
    with pytest.raises(ValueError, match="needs targets_file.*goals=env"):
        make_task("dcg/CrossGrid-v0")
    task = make_task("dcg/CrossGrid-v0", targets_from_env=True, n_targets=6, n_eval_target=4, seed=1, eval_seed=2)
    again = make_task("dcg/CrossGrid-v0", targets_from_env=True, n_targets=6, n_eval_target=4, seed=1, eval_seed=2)
    assert task.targets.shape == (6, 2) and task.eval_goals["target"].shape == (4, 2)
    assert torch.equal(task.targets, again.targets) and torch.equal(
        task.eval_goals["target"], again.eval_goals["target"]
    )
    assert not torch.equal(task.targets[:4], task.eval_goals["target"])  # two seeds, two sets
    assert task.reward_range == (-1.0, 0.0) and not task.terminate_on_success


@pytest.mark.parametrize(
    "env_id, dims, reward_range",
    [("FetchReach-v4", (10, 3, 4), (-1.0, 0.0)), ("PointMaze_UMaze-v3", (4, 2, 2), (0.0, 1.0))],
)
def test_robotics_families(env_id, dims, reward_range):
    pytest.importorskip("gymnasium_robotics")
    task = make_task(env_id, targets_from_env=True, n_targets=3, n_eval_target=2)
    assert (task.obs_dim, task.goal_dim, task.action_dim) == dims and task.reward_range == reward_range
    base = task.make_base(2, 0)
    assert base.rollout(3).shape == (2, 3)
    assert task.uniform_proposer("uniform", seed=0).propose(2).shape == (2, dims[1])  # the env's own distribution


def test_dense_rewards_are_refused():
    pytest.importorskip("gymnasium_robotics")
    with pytest.raises(ValueError, match="PointMaze_UMazeDense-v3.*not a sparse goal reward"):
        make_task("PointMaze_UMazeDense-v3", targets_from_env=True, n_targets=1, n_eval_target=1)


def test_env_kwargs_reach_the_training_envs_and_grids_refuse_them():
    pytest.importorskip("gymnasium_robotics")
    task = make_task(
        "dcg/HandBlockRotateX-v0", targets_from_env=True, n_targets=1, n_eval_target=1, env_kwargs={"n_substeps": 20}
    )
    base = task.make_base(2, 0)
    assert [sim.dt for sim in base.unwrapped_sims] == pytest.approx([0.04, 0.04])  # 20 MuJoCo steps of 0.002 s
    default = make_task("dcg/HandBlockRotateX-v0", targets_from_env=True, n_targets=1, n_eval_target=1)
    assert default.make_base(1, 0).unwrapped_sims[0].dt == pytest.approx(0.01)
    with pytest.raises(ValueError, match="FetchReach-v4.*not a sparse goal reward"):  # the kwargs reach the probe
        make_task(
            "FetchReach-v4", targets_from_env=True, n_targets=1, n_eval_target=1, env_kwargs={"reward_type": "dense"}
        )
    with pytest.raises(ValueError, match="env_kwargs is for gymnasium ids; crossgrid"):
        make_task("crossgrid", env_kwargs={"max_speed": 0.1})
    with pytest.raises(TypeError, match="env_kwargs must be a dict"):
        make_task("FetchReach-v4", targets_from_env=True, env_kwargs=[("reward_type", "sparse")])
