"""Tests of :class:`dcg.reward.GoalReward`: the strict threshold, squared vs plain distance, shapes and bad input."""

from __future__ import annotations

import math

import pytest
import torch

from dcg.reward import GoalReward

# float64: this x has x * x == 0.02 exactly (checked below), so the squared distance equals the threshold.
X_AT_EPS_F64 = 0.1414213562373095
# float32: (X, Y) has X * X + Y * Y == float32(0.02) exactly when computed in float32 (checked below).
X_AT_EPS_F32, Y_AT_EPS_F32 = 0.09999851137399673, 0.10000148415565491


def _next_down(value: float, dtype: torch.dtype) -> float:
    t = torch.tensor(value, dtype=dtype)
    return float(torch.nextafter(t, torch.zeros((), dtype=dtype)))


def _next_up(value: float, dtype: torch.dtype) -> float:
    t = torch.tensor(value, dtype=dtype)
    return float(torch.nextafter(t, torch.ones((), dtype=dtype)))


def test_docstring_example():
    reward_fn = GoalReward(0.02)
    achieved = torch.tensor([[0.0, 0.0], [0.5, 0.5]])
    desired = torch.tensor([[0.1, 0.0], [0.0, 0.0]])
    assert reward_fn.success(achieved, desired).tolist() == [True, False]
    assert reward_fn(achieved, desired).tolist() == [[0.0], [-1.0]]


def test_threshold_boundary_float64():
    reward_fn = GoalReward(0.02)
    zero = torch.zeros(2, dtype=torch.float64)
    below = torch.tensor([_next_down(X_AT_EPS_F64, torch.float64), 0.0], dtype=torch.float64)
    at = torch.tensor([X_AT_EPS_F64, 0.0], dtype=torch.float64)
    above = torch.tensor([_next_up(X_AT_EPS_F64, torch.float64), 0.0], dtype=torch.float64)
    # The premises: the squared distances straddle 0.02 exactly.
    assert reward_fn.distance(zero, below).item() < 0.02
    assert reward_fn.distance(zero, at).item() == 0.02
    assert reward_fn.distance(zero, above).item() > 0.02
    desired = torch.stack([below, at, above])
    achieved = zero.expand_as(desired)
    assert reward_fn.success(achieved, desired).tolist() == [True, False, False]
    reward = reward_fn(achieved, desired)
    assert reward.dtype == torch.float64
    assert reward.tolist() == [[0.0], [-1.0], [-1.0]]


def test_threshold_boundary_float32():
    reward_fn = GoalReward(0.02)
    eps32 = torch.tensor(0.02, dtype=torch.float32)
    at = torch.tensor([[X_AT_EPS_F32, Y_AT_EPS_F32]])
    below = torch.tensor([[X_AT_EPS_F32, _next_down(Y_AT_EPS_F32, torch.float32)]])
    zero = torch.zeros(1, 2)
    assert reward_fn.distance(zero, at).item() == eps32.item()
    assert reward_fn.distance(zero, below).item() < eps32.item()
    assert reward_fn.success(zero, at).tolist() == [False]
    assert reward_fn.success(zero, below).tolist() == [True]
    assert reward_fn(zero, at).tolist() == [[-1.0]]
    assert reward_fn(zero, below).tolist() == [[0.0]]


def test_symmetric_in_the_goals():
    reward_fn = GoalReward(0.02)
    a = torch.tensor([[0.3, -0.2], [0.9, 0.9]])
    b = torch.tensor([[0.35, -0.1], [0.0, 0.0]])
    assert torch.equal(reward_fn(a, b), reward_fn(b, a))
    assert reward_fn(a, b).tolist() == [[0.0], [-1.0]]


def test_squared_versus_plain_distance():
    achieved = torch.zeros(1, 2, dtype=torch.float64)
    desired = torch.tensor([[0.3, 0.0]], dtype=torch.float64)  # distance 0.3, squared 0.09
    squared = GoalReward(0.1)
    plain = GoalReward(0.1, squared=False)
    assert squared.distance(achieved, desired).item() == pytest.approx(0.09)
    assert plain.distance(achieved, desired).item() == pytest.approx(0.3)
    assert squared.success(achieved, desired).tolist() == [True]
    assert plain.success(achieved, desired).tolist() == [False]
    # Plain distance: strict comparison at exactly the threshold (0.25 is exact in binary).
    plain = GoalReward(0.25, squared=False)
    at = torch.tensor([[0.25, 0.0]], dtype=torch.float64)
    below = torch.tensor([[_next_down(0.25, torch.float64), 0.0]], dtype=torch.float64)
    assert plain.success(achieved, at).tolist() == [False]
    assert plain.success(achieved, below).tolist() == [True]


@pytest.mark.parametrize("shape", [(5,), (4, 3), (2, 3, 4)])
def test_shapes_and_broadcasting(shape):
    reward_fn = GoalReward(0.02)
    achieved = torch.rand(*shape, 2)
    desired = torch.rand(2)
    assert reward_fn.success(achieved, desired).shape == shape
    assert reward_fn.success(achieved, desired).dtype == torch.bool
    reward = reward_fn(achieved, desired)
    assert reward.shape == (*shape, 1)
    assert reward.dtype == achieved.dtype
    assert set(reward.unique().tolist()) <= {0.0, -1.0}
    expected = ((achieved - desired).pow(2).sum(-1) < 0.02).float() - 1.0
    assert torch.equal(reward.squeeze(-1), expected)


def test_higher_dimensional_goals():
    reward_fn = GoalReward(0.02)
    achieved = torch.zeros(2, 3, dtype=torch.float64)
    desired = torch.tensor([[0.08, 0.08, 0.08], [0.1, 0.1, 0.0]], dtype=torch.float64)  # 0.0192 and ~0.02
    assert reward_fn.success(achieved, desired).tolist() == [True, False]


@pytest.mark.parametrize("threshold", [0.0, -0.1, math.nan, math.inf])
def test_invalid_threshold_raises(threshold):
    with pytest.raises(ValueError, match="threshold"):
        GoalReward(threshold)


def test_mismatched_goal_dimensions_raise():
    with pytest.raises(ValueError, match="last dimension"):
        GoalReward(0.02)(torch.zeros(3, 2), torch.zeros(3, 3))


def test_attributes_and_repr():
    reward_fn = GoalReward(0.05, squared=False)
    assert reward_fn.threshold == 0.05
    assert reward_fn.squared is False
    assert repr(reward_fn) == "GoalReward(threshold=0.05, squared=False)"
    assert GoalReward().threshold == 0.02 and GoalReward().squared is True


# -- GoalEnvReward: the env's own reward, its convention read off the env ------------------------------------------
def test_goal_reward_range():
    assert GoalReward(0.02).reward_range == (-1.0, 0.0)


@pytest.mark.parametrize(
    "env_id, values",
    [
        ("dcg/CrossGrid-v0", (-1.0, 0.0)),
        ("FetchReach-v4", (-1.0, 0.0)),
        ("dcg/HandBlockRotateX-v0", (-1.0, 0.0)),  # quaternion goals: the failure value from the conventions
        ("PointMaze_UMaze-v3", (0.0, 1.0)),
        ("AntMaze_UMaze-v5", (0.0, 1.0)),
    ],
)
def test_sparse_conventions_are_read_off_the_env(env_id, values):
    import gymnasium

    import dcg  # noqa: F401  (registers dcg's ids)
    from dcg.envs.registry import ensure_registered
    from dcg.reward import GoalEnvReward, sparse_reward_values

    if env_id != "dcg/CrossGrid-v0":
        pytest.importorskip("gymnasium_robotics")
    ensure_registered(env_id)
    env = gymnasium.make(env_id)
    assert sparse_reward_values(env) == values
    reward_fn = GoalEnvReward(env)
    assert reward_fn.reward_range == values and reward_fn.success_reward == values[1]
    goal = torch.as_tensor(env.reset(seed=0)[0]["desired_goal"], dtype=torch.float32)[None]
    far = goal + 100.0 if env_id != "dcg/CrossGrid-v0" else -goal.sign()  # the grid's box is [-1, 1]
    if "Block" not in env_id:  # a reached goal is a success, a far one not, whichever the convention
        assert reward_fn.success(torch.cat([goal, goal]), torch.cat([goal, far])).tolist() == [True, False]
        assert reward_fn(goal, goal).item() == values[1]


def test_a_declared_convention_the_env_contradicts_is_refused():
    import gymnasium

    from dcg.reward import GoalEnvReward

    pytest.importorskip("gymnasium_robotics")
    import gymnasium_robotics  # noqa: F401  (registers the ids)

    maze = gymnasium.make("PointMaze_UMaze-v3")
    with pytest.raises(ValueError, match=r"rewards 1\.0 when its goal is reached and 0\.0 otherwise, not 0\.0"):
        GoalEnvReward(maze, success_reward=0.0)
    assert GoalEnvReward(maze, success_reward=1.0).reward_range == (0.0, 1.0)
    for dense in ("PointMaze_UMazeDense-v3", "FetchReachDense-v4"):
        with pytest.raises(ValueError, match="not a sparse goal reward"):
            GoalEnvReward(gymnasium.make(dense))
    assert not GoalEnvReward(maze).terminates_on_success  # continuing by default
    assert GoalEnvReward(gymnasium.make("PointMaze_UMaze-v3", continuing_task=False)).terminates_on_success
