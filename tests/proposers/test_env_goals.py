"""EnvGoalProposer: the env's own goals (HER Uniform on the Shadow Hand)."""

import pytest
import torch

import dcg  # noqa: F401  (registers the ids)
from dcg.envs.layout import CROSSGRID
from dcg.proposers import EnvGoalProposer
from dcg.proposers.env_goals import EnvOwnGoals

pytest.importorskip("gymnasium_robotics")


def test_reach_goals_are_the_envs_own_and_follow_the_seed():
    a = EnvGoalProposer("dcg/HandReachThumbsUp-v0", seed=0)
    b = EnvGoalProposer("dcg/HandReachThumbsUp-v0", seed=0)
    c = EnvGoalProposer("dcg/HandReachThumbsUp-v0", seed=1)
    goals = a.propose(6)
    assert goals.shape == (6, 15) and goals.dtype == torch.float32
    assert torch.equal(goals, b.propose(6)) and not torch.equal(goals, c.propose(6))
    assert len(torch.unique(goals, dim=0)) > 1  # upstream HandReach draws random finger poses
    reward = a.sim.compute_reward(goals.numpy(), goals.numpy(), {})
    assert (reward == 0).all()


def test_block_uniform_orientations():
    proposer = EnvGoalProposer("dcg/HandBlockRotateX-v0", env_kwargs={"goal_distribution": "uniform"}, seed=0)
    goals = proposer.propose(200)
    quats = goals[:, 3:].double()
    assert torch.allclose(quats.norm(dim=-1), torch.ones(200, dtype=torch.float64), atol=1e-6)
    assert (quats[:, 0] >= 0).all()
    assert torch.allclose(goals[:, :3], goals[:1, :3].expand(200, 3))  # the start position
    # uniform rotations: each of x, y, z components has mean about 0 and E[q_i^2] = 1/4
    assert quats[:, 1:].mean(0).abs().max() < 0.15
    assert ((quats**2).mean(0) - 0.25).abs().max() < 0.08
    default = EnvGoalProposer("dcg/HandBlockRotateX-v0", seed=0).propose(3)  # the env's default: the x turn
    assert torch.allclose(default[:, 3:], torch.tensor([0.7071068, 0.7071068, 0.0, 0.0]).expand(3, 4), atol=1e-6)


def test_state_dict_resumes_and_bad_input():
    proposer = EnvGoalProposer("dcg/HandReachThumbsUp-v0", seed=3)
    state = proposer.state_dict()
    first = proposer.propose(4)
    proposer.load_state_dict(state)
    assert torch.equal(proposer.propose(4), first)
    with pytest.raises(TypeError, match="gymnasium id or a factory"):
        EnvGoalProposer(42)
    with pytest.raises(TypeError, match="not a GoalEnv"):
        EnvGoalProposer("CartPole-v1")
    with pytest.raises(ValueError, match="goal_distribution"):
        EnvGoalProposer("dcg/HandBlockRotateX-v0", env_kwargs={"goal_distribution": "nope"})


@pytest.mark.parametrize("env_id", ["dcg/CrossGrid-v0", "PointMaze_UMaze-v3"])
def test_envs_without_sample_goal_draw_goals_by_resets(env_id):
    """No private _sample_goal: the goals are the desired goals of seeded resets, and follow the proposer's state."""
    a, b = EnvGoalProposer(env_id, seed=0), EnvGoalProposer(env_id, seed=0)
    assert not a.samples_goals
    state = a.state_dict()
    goals = a.propose(8)
    assert goals.shape == (8, 2) and torch.equal(goals, b.propose(8)) and len(torch.unique(goals, dim=0)) == 8
    a.load_state_dict(state)
    assert torch.equal(a.propose(8), goals)
    if env_id == "dcg/CrossGrid-v0":
        assert bool(CROSSGRID.is_feasible(goals).all())
    else:  # the U-maze's free cells are centred at -1, 0 or 1 in x and y, and goals get +-0.25 of noise
        assert bool((goals.abs() <= 1.25 + 1e-6).all())


def test_own_goals_proposes_nothing():
    own = EnvOwnGoals(2, seed=0)
    assert own.propose(0).shape == (0, 2)
    with pytest.raises(RuntimeError, match="without a ResetGoal"):
        own.propose(1)
