"""Tests of coverage evaluation and the fixed goal proposer."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDictBase
from torchrl.envs import TransformedEnv

from dcg.envs import CROSSGRID, MAZEGRID, CrossGrid
from dcg.evaluation import coverage, grid_goal_sets
from dcg.proposers import FixedGoalProposer, GoalProposer, UniformGoalProposer
from dcg.transforms import ResetGoal

# right arm near the axis (reached by going right) interleaved with left / top arm goals (never reached)
GOALS = torch.tensor([[0.3, 0.0], [-0.3, 0.0], [0.6, 0.05], [-0.8, 0.1], [0.95, -0.05], [0.0, 0.7], [0.8, 0.1]])
REACHED = [True, False, True, False, True, False, True]


def make_env(batch_size: int, proposer: GoalProposer) -> TransformedEnv:
    return TransformedEnv(CrossGrid(batch_size=batch_size, seed=0), ResetGoal(proposer))


def go_right(td: TensorDictBase) -> TensorDictBase:
    return td.set("action", torch.tensor([1.0, 0.0]).expand(*td.batch_size, 2))


def test_fixed_proposer_assigns_goal_i_to_env_i() -> None:
    proposer = FixedGoalProposer(GOALS)
    env = make_env(len(GOALS), proposer)
    assert torch.equal(env.reset()["desired_goal"], GOALS)
    assert torch.equal(env.reset()["desired_goal"], GOALS)  # every full reset again
    rollout = env.rollout(3, go_right)
    assert torch.equal(rollout["desired_goal"], GOALS[:, None].expand(-1, 3, -1))


def test_fixed_proposer_cycles() -> None:
    proposer = FixedGoalProposer(GOALS[:3])
    assert torch.equal(proposer.propose(5), GOALS[[0, 1, 2, 0, 1]])
    assert proposer.position == 2
    proposer.position = 4
    assert torch.equal(proposer.propose(1), GOALS[[1]])
    state = proposer.state_dict()
    restored = FixedGoalProposer(GOALS[:3])
    restored.load_state_dict(state)
    assert torch.equal(restored.propose(4), proposer.propose(4))
    with pytest.raises(ValueError, match="goals must hold"):
        FixedGoalProposer(torch.empty(0, 2))
    with pytest.raises(ValueError, match="goals must be finite"):
        FixedGoalProposer(torch.tensor([[float("nan"), 0.0]]))


def test_coverage_of_a_scripted_policy() -> None:
    fraction, reached = coverage(make_env, go_right, GOALS)
    assert reached.tolist() == REACHED
    assert fraction == pytest.approx(4 / 7)
    assert reached.dtype == torch.bool and reached.device.type == "cpu"


def test_coverage_with_a_built_env_of_another_batch_size() -> None:
    training_proposer = UniformGoalProposer(-1, 1, goal_dim=2, seed=0)
    env = make_env(3, training_proposer)  # 7 goals, 3 at a time: 3 rollouts, the last one wraps around
    fraction, reached = coverage(env, go_right, GOALS)
    assert reached.tolist() == REACHED
    assert env.transform.proposer is training_proposer  # restored


def test_success_at_any_step_within_max_steps() -> None:
    goals = torch.tensor([[0.05, 0.0], [0.6, 0.0]])
    assert coverage(make_env, go_right, goals, max_steps=1)[1].tolist() == [True, False]  # near the start: step 1
    # the agent passes (0.05, 0) and leaves it: success at an earlier step still counts
    assert coverage(make_env, go_right, goals)[1].tolist() == [True, True]


def test_coverage_rejects_bad_setups() -> None:
    with pytest.raises(ValueError, match="ResetGoal"):
        coverage(CrossGrid(batch_size=2), go_right, GOALS)
    with pytest.raises(TypeError, match="EnvBase"):
        coverage(lambda n, p: None, go_right, GOALS)
    with pytest.raises(ValueError, match="goals must be 2-D"):
        coverage(make_env, go_right, GOALS[0])
    with pytest.raises(ValueError, match="max_steps"):
        coverage(make_env, go_right, GOALS, max_steps=0)

    base = CrossGrid(batch_size=2)
    del base.horizon  # an env without a horizon attribute needs max_steps
    env = TransformedEnv(base, ResetGoal(UniformGoalProposer(-1, 1, goal_dim=2)))
    with pytest.raises(ValueError, match="max_steps"):
        coverage(env, go_right, GOALS)


def test_grid_goal_sets() -> None:
    sets = grid_goal_sets(CROSSGRID)
    assert sets["space"].shape == (100, 2) and sets["target"].shape == (50, 2)
    assert bool(CROSSGRID.is_feasible(sets["space"]).all())
    x, y = sets["target"].unbind(-1)
    assert bool(((x >= 0.9) & (x <= 1.0) & (y.abs() <= 0.25)).all())
    again = grid_goal_sets("crossgrid")
    assert torch.equal(again["space"], sets["space"]) and torch.equal(again["target"], sets["target"])
    other = grid_goal_sets(CROSSGRID, n_space=10, n_target=5, seed=1)
    assert other["space"].shape == (10, 2) and not torch.equal(other["space"], sets["space"][:10])
    # each set depends only on its own size
    assert torch.equal(grid_goal_sets(CROSSGRID, n_space=3)["target"], sets["target"])
    maze = grid_goal_sets("mazegrid", n_space=20, n_target=10)
    assert bool(MAZEGRID.is_feasible(maze["space"]).all() and MAZEGRID.is_feasible(maze["target"]).all())
