"""recipes/her.py on gymnasium GoalEnvs of every family: the env's own goals (goals=env), the reward range, Maze."""

import pytest
import torch
from torchrl.envs import TransformedEnv

from dcg.proposers.env_goals import EnvOwnGoals
from dcg.transforms import ResetGoal
from tests.recipes.recipe_files import RECIPES, load, metrics
from tests.recipes.test_her_recipe import TINY


def _pieces(her, argv):
    cfg = her.load_her_config(argv)
    task = her.build_task(cfg)
    proposer, _ = her.build_proposer(cfg, task)
    env = her.make_env(cfg, task, cfg["n_envs"], proposer)
    return cfg, task, proposer, env, her.build_agent(cfg, task, env)


def test_goals_env_needs_no_targets_file_and_overrides_no_goal(tmp_path):
    her = load("her")
    out = tmp_path / "own"
    argv = [*TINY, "env=dcg/CrossGrid-v0", "goals=env", "cycles=2", "n_envs=2", f"out={out}"]
    _, task, proposer, env, agent = _pieces(her, argv)
    assert isinstance(proposer, EnvOwnGoals) and isinstance(env, TransformedEnv)
    assert not any(isinstance(t, ResetGoal) for t in env.transform)  # the env keeps the goals it draws
    assert task.eval_goals["target"].shape == (5, 2)  # n_eval_target goals the env drew itself (eval_seed)
    gamma = 1 - 1 / task.horizon  # the default, for rewards in [-1, 0]
    assert task.reward_range == (-1.0, 0.0) and agent.loss.target_clip == (-1 / (1 - gamma), 0.0)
    her.main(argv)
    rows = metrics(out)
    assert [int(r["env_steps"]) for r in rows] == [300, 600] and rows[0]["coverage_space"] == ""
    assert 0.0 <= float(rows[-1]["coverage_target"]) <= 1.0
    goals = torch.load(out / "initial_goals.pt")  # the env's own, uniform over the feasible space: all different
    assert len(torch.unique(torch.cat(goals), dim=0)) == 4


def test_point_maze_runs_with_its_own_reward_range(tmp_path):
    """PointMaze: reward 1 at the goal, 0 otherwise; the critic's targets are clipped to [0, 1 / (1 - gamma)]."""
    pytest.importorskip("gymnasium_robotics")
    her = load("her")
    out = tmp_path / "maze"
    argv = [f"config={RECIPES / 'configs' / 'her_maze.yaml'}", *TINY, "cycles=1", "horizon=40", f"out={out}"]
    argv += ["n_envs=2", "n_eval_target=4"]
    cfg, task, _, _, agent = _pieces(her, argv)
    assert task.reward_range == (0.0, 1.0) and cfg["gamma"] == 0.98
    assert agent.loss.target_clip == (0.0, pytest.approx(50.0))
    her.main(argv)
    rows = metrics(out)
    assert [int(r["env_steps"]) for r in rows] == [80] and 0.0 <= float(rows[0]["coverage_target"]) <= 1.0


def test_fetch_config_is_baselines(tmp_path):
    pytest.importorskip("gymnasium_robotics")
    her = load("her")
    cfg = her.load_her_config([f"config={RECIPES / 'configs' / 'her_fetch.yaml'}", f"out={tmp_path}"])
    assert (cfg["env"], cfg["goals"], cfg["n_envs"], cfg["updates"], cfg["batch_size"]) == (
        "FetchReach-v4",
        "env",
        2,
        40,
        256,
    )
    with pytest.raises(SystemExit, match="needs targets_file"):  # other goals still need targets
        her.main(["env=FetchReach-v4", "goals=targets", f"out={tmp_path / 'no'}", *TINY])


@pytest.mark.slow
def test_fetch_reach_learns_with_baselines_settings(tmp_path):
    """FetchReach-v4, plain HER with baselines' Fetch settings, one seed: target coverage 0.9 within 5,000 env steps.

    (Seed 0 reached 0.94 at 2,500 steps and 1.0 from 3,500 to 10,000; SB3's SAC + HER reaches 1.0 at 5,000.)
    """
    pytest.importorskip("gymnasium_robotics")
    out = tmp_path / "fetch"
    load("her").main(
        [f"config={RECIPES / 'configs' / 'her_fetch.yaml'}", "cycles=50", "seed=0", f"out={out}", "progress=false"]
    )
    rows = metrics(out)
    assert int(rows[-1]["env_steps"]) == 5000
    coverage = [float(r["coverage_target"]) for r in rows]
    assert max(coverage) >= 0.9, coverage
