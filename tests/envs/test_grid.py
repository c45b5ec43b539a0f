"""Tests of the batched CrossGrid / MazeGrid TorchRL envs: specs, physics, walls, sensors, reward, resets, seeds."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs, step_mdp

from dcg.envs import CROSSGRID, MAZEGRID, CrossGrid, GridEnv, Layout, MazeGrid, point_mass_step
from dcg.reward import GoalReward

ENVS = [CrossGrid, MazeGrid]

# float32 goal (X, Y) whose squared distance to the origin, computed in float32, is float32(0.02) exactly.
X_AT_EPS, Y_AT_EPS = 0.09999851137399673, 0.10000148415565491


def _name(value) -> str:
    return value.__name__ if isinstance(value, type) else str(value)


def _step(env: GridEnv, action, desired_goal=None) -> TensorDict:
    """One step from the env's current state; returns the ``"next"`` tensordict."""
    n = env.batch_size[0]
    action = torch.as_tensor(action, dtype=torch.float32).expand(n, 2).clone()
    td = TensorDict(action=action, batch_size=[n])
    if desired_goal is not None:
        td["desired_goal"] = torch.as_tensor(desired_goal, dtype=torch.float32).expand(n, 2).clone()
    return env.step(td)["next"]


def _assert_no_tunnelling(layout: Layout, start: torch.Tensor, end: torch.Tensor, n: int = 65) -> None:
    """Every point of the L-shaped path start -> (end.x, start.y) -> end must be feasible."""
    start, end = start.reshape(-1, 2).double(), end.reshape(-1, 2).double()
    corner = torch.stack([end[:, 0], start[:, 1]], -1)
    t = torch.linspace(0.0, 1.0, n, dtype=torch.float64).view(n, 1, 1)
    leg_x = start + t * (corner - start)
    leg_y = corner + t * (end - corner)
    ok = layout.is_feasible(leg_x).all(0) & layout.is_feasible(leg_y).all(0)
    if not bool(ok.all()):
        i = int((~ok).nonzero()[0])
        raise AssertionError(f"path {start[i].tolist()} -> {end[i].tolist()} crosses a wall of {layout.name}")


# -- specs and devices ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("batch_size", [1, 64])
@pytest.mark.parametrize("env_cls", ENVS, ids=_name)
def test_check_env_specs(env_cls, batch_size):
    env = env_cls(batch_size=batch_size, seed=0)
    check_env_specs(env)
    assert env.batch_size == torch.Size([batch_size])
    assert env.observation_spec["observation"].shape == (batch_size, 8)
    assert env.observation_spec["desired_goal"].shape == (batch_size, 2)
    assert "desired_goal" in env.state_spec.keys()
    assert env.action_spec.shape == (batch_size, 2)
    assert env.action_spec.space.low.min().item() == -1.0 and env.action_spec.space.high.max().item() == 1.0


def test_batch_size_as_a_sequence():
    assert CrossGrid(batch_size=[3]).batch_size == torch.Size([3])
    assert CrossGrid(batch_size=torch.Size([2])).batch_size == torch.Size([2])
    assert CrossGrid().batch_size == torch.Size([1])


@pytest.mark.parametrize("device", ["cpu", torch.device("cpu")], ids=["str", "device"])
@pytest.mark.parametrize("env_cls", ENVS, ids=_name)
def test_runs_on_cpu_explicitly(env_cls, device):
    env = env_cls(batch_size=4, seed=0, device=device)
    assert env.device == torch.device("cpu")
    check_env_specs(env)
    rollout = env.rollout(20)
    for key in ("observation", "achieved_goal", "desired_goal", "success", ("next", "reward")):
        assert rollout[key].device.type == "cpu"


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
@pytest.mark.parametrize("env_cls", ENVS, ids=_name)
def test_runs_on_cuda(env_cls):
    env = env_cls(batch_size=16, seed=0, device="cuda")
    check_env_specs(env)
    rollout = env.rollout(200, break_when_any_done=False)
    assert rollout["next", "observation"].device.type == "cuda"
    pos = rollout["next", "achieved_goal"]
    assert bool(env.layout.is_feasible(pos).all())
    torch.testing.assert_close(rollout["next", "observation"][..., 4:], env.layout.distances(pos))


# -- walls: no leaving the feasible space, no tunnelling ---------------------------------------------------------
@pytest.mark.parametrize(
    "speed", [None, 0.3], ids=lambda s: "default-speed" if s is None else f"max_speed={s}-max_acceleration={s}"
)
@pytest.mark.parametrize("env_cls", ENVS, ids=_name)
def test_random_rollouts_stay_feasible_and_never_cross_walls(env_cls, speed):
    kwargs = {} if speed is None else {"max_speed": speed, "max_acceleration": speed}
    env = env_cls(batch_size=64, seed=0, **kwargs)
    torch.manual_seed(0)
    rollout = env.rollout(300, break_when_any_done=False)
    assert rollout.shape == (64, 300)
    before, after = rollout["achieved_goal"], rollout["next", "achieved_goal"]
    layout = env.layout
    assert bool(layout.is_feasible(before).all()) and bool(layout.is_feasible(after).all())
    _assert_no_tunnelling(layout, before, after)
    obs = rollout["next", "observation"]
    torch.testing.assert_close(obs[..., :2], after)
    torch.testing.assert_close(obs[..., 4:], layout.distances(after))
    assert obs[..., 2:4].abs().max() <= torch.tensor(env.max_speed)  # float32, as the env computes it
    assert obs[..., 4:].min().item() >= 0.0
    if speed is not None:
        # The stress test does stress: long steps, and many of them stopped by a wall or bound.
        step = (after - before).abs().amax(-1)
        assert step.max().item() > 0.25
        assert bool(((obs[..., 2:4] == 0) & (rollout["action"].abs() > 0.1)).any())


def test_thin_wall_stops_a_very_fast_agent():
    thin = Layout("thin", walls=((0.5, -1.0, 0.501, 1.0),), target=(0.9, -0.1, 1.0, 0.1), start=(0.49, 0.0))
    env = GridEnv(thin, max_speed=50.0, max_acceleration=50.0, seed=0)
    env.reset()
    out = _step(env, [1.0, 0.0])  # wants x = 50.49, must stop at the wall's face
    assert out["achieved_goal"][0].tolist() == pytest.approx([0.5, 0.0], abs=1e-7)
    assert out["observation"][0, 2].item() == 0.0  # the blocked velocity is zeroed
    assert out["observation"][0, 4].item() == pytest.approx(0.0, abs=1e-7)  # the +x sensor reads zero
    out = _step(env, [1.0, 1.0])  # slides up the face to the top bound; no way round the wall along y = 1
    assert out["achieved_goal"][0].tolist() == pytest.approx([0.5, 1.0], abs=1e-7)
    out = _step(env, [1.0, 0.0])
    assert out["achieved_goal"][0, 0].item() == pytest.approx(0.5, abs=1e-7)
    assert out["observation"][0, 2:4].tolist() == [0.0, 0.0]


@pytest.mark.parametrize(
    ("env_cls", "action", "stop"),
    [
        (MazeGrid, [1.0, 0.0], (0.2, 0.0)),
        (MazeGrid, [-1.0, 0.0], (-0.2, 0.0)),
        (CrossGrid, [1.0, 0.0], (1.0, 0.0)),
        (CrossGrid, [0.0, -1.0], (0.0, -1.0)),
    ],
    ids=["maze+x", "maze-x", "cross+x", "cross-y"],
)
def test_high_speed_step_stops_at_the_first_face(env_cls, action, stop):
    env = env_cls(max_speed=10.0, max_acceleration=10.0, seed=0)
    env.reset()
    out = _step(env, action)
    assert out["achieved_goal"][0].tolist() == pytest.approx(list(stop), abs=1e-7)
    assert out["observation"][0, 2:4].tolist() == [0.0, 0.0]


# -- sensors ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("layout", "start", "expected"),
    [
        (CROSSGRID, (0.0, 0.0), (1.0, 1.0, 1.0, 1.0)),
        (CROSSGRID, (0.5, 0.0), (0.5, 1.5, 0.25, 0.25)),
        (CROSSGRID, (0.0, -0.7), (0.25, 0.25, 1.7, 0.3)),
        (CROSSGRID, (-0.95, 0.2), (1.95, 0.05, 0.05, 0.45)),
        (MAZEGRID, (0.0, 0.0), (0.2, 0.2, 0.6, 0.6)),
        (MAZEGRID, (0.8, -0.5), (0.2, 0.2, 1.1, 0.5)),  # right corridor
        (MAZEGRID, (-0.8, -0.4), (1.0, 0.2, 0.6, 0.2)),  # the additional corridor, looking along the connector
        (MAZEGRID, (0.4, 0.4), (0.6, 0.6, 0.2, 0.2)),  # the connector over the right-hand wall
    ],
    ids=lambda v: v.name if isinstance(v, Layout) else str(v),
)
def test_observation_sensors_hand_computed(layout, start, expected):
    env = GridEnv(dataclasses.replace(layout, start=start), seed=0)
    obs = env.reset()["observation"][0]
    torch.testing.assert_close(obs[:4], torch.tensor([*start, 0.0, 0.0]))
    torch.testing.assert_close(obs[4:], torch.tensor(expected), atol=1e-6, rtol=0)
    torch.testing.assert_close(env.layout.distances(torch.tensor([start]))[0], torch.tensor(expected))


def test_reset_observation_and_goals():
    env = MazeGrid(batch_size=256, seed=0)
    td = env.reset()
    torch.testing.assert_close(td["observation"], torch.tensor([0.0, 0, 0, 0, 0.2, 0.2, 0.6, 0.6]).expand(256, 8))
    assert torch.equal(td["achieved_goal"], torch.zeros(256, 2))
    goals = td["desired_goal"]
    assert bool(MAZEGRID.is_feasible(goals).all())
    assert goals.std(0).min().item() > 0.4  # spread over the square, not at one point
    assert not bool(td["done"].any()) and not bool(td["truncated"].any()) and not bool(td["terminated"].any())
    assert torch.equal(td["success"], GoalReward(0.02).success(td["achieved_goal"], goals).unsqueeze(-1))


# -- reward and success -----------------------------------------------------------------------------------------
def test_reward_and_success_at_the_threshold_through_the_env():
    eps32 = torch.tensor(0.02, dtype=torch.float32)
    below_y = float(torch.nextafter(torch.tensor(Y_AT_EPS), torch.tensor(0.0)))
    goals = torch.tensor([[X_AT_EPS, below_y], [X_AT_EPS, Y_AT_EPS], [0.0, 0.15], [0.09, 0.09], [0.5, -0.5]])
    sq = goals.pow(2).sum(-1)
    assert sq[0] < eps32 and sq[1] == eps32 and sq[2] > eps32 and sq[3] < eps32  # the premises
    env = CrossGrid(batch_size=5, seed=0)
    env.reset()
    out = _step(env, [0.0, 0.0], desired_goal=goals)  # a zero action from rest stays at the origin
    assert torch.equal(out["achieved_goal"], torch.zeros(5, 2))
    assert torch.equal(out["desired_goal"], goals)
    assert out["reward"].squeeze(-1).tolist() == [0.0, -1.0, -1.0, 0.0, -1.0]
    assert out["success"].squeeze(-1).tolist() == [True, False, False, True, False]
    assert out["reward"].shape == (5, 1) and out["success"].dtype == torch.bool


def test_custom_threshold_boundary_through_the_env():
    below = float(torch.nextafter(torch.tensor(0.25), torch.tensor(0.0)))
    env = MazeGrid(batch_size=3, threshold=0.0625, seed=0)  # 0.25 ** 2, exact in binary
    assert env.threshold == 0.0625
    env.reset()
    out = _step(env, [0.0, 0.0], desired_goal=[[below, 0.0], [0.25, 0.0], [0.0, -0.26]])
    assert out["reward"].squeeze(-1).tolist() == [0.0, -1.0, -1.0]
    assert out["success"].squeeze(-1).tolist() == [True, False, False]


def test_env_goal_is_used_when_the_step_input_has_none():
    env = CrossGrid(batch_size=16, seed=0)
    goals = env.reset()["desired_goal"]
    out = _step(env, [0.3, -0.2])
    assert torch.equal(out["desired_goal"], goals)
    torch.testing.assert_close(out["reward"], GoalReward(0.02)(out["achieved_goal"], goals))
    # A goal that the env sets itself: the origin (start) is a success at once.
    out = _step(env, [0.0, 0.0], desired_goal=out["achieved_goal"])
    assert bool(out["success"].all()) and bool((out["reward"] == 0).all())


@pytest.mark.parametrize("env_cls", ENVS, ids=_name)
def test_reward_matches_goal_reward_along_a_rollout(env_cls):
    env = env_cls(batch_size=32, seed=1, max_speed=0.1, max_acceleration=0.05)
    torch.manual_seed(1)
    rollout = env.rollout(150)
    nxt = rollout["next"]
    expected = GoalReward(0.02)(nxt["achieved_goal"], nxt["desired_goal"])
    assert torch.equal(nxt["reward"], expected)
    assert torch.equal(nxt["success"], nxt["reward"] == 0)
    assert bool(nxt["success"].any()) and not bool(nxt["success"].all())  # both outcomes occur


# -- horizon ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("env_cls", "horizon"), [(CrossGrid, None), (MazeGrid, None), (CrossGrid, 7), (MazeGrid, 1)], ids=_name
)
def test_truncation_exactly_at_the_horizon(env_cls, horizon):
    env = env_cls(batch_size=3, seed=0) if horizon is None else env_cls(batch_size=3, seed=0, horizon=horizon)
    horizon = horizon or 150
    assert env.horizon == horizon
    td = env.reset()
    torch.manual_seed(0)
    for t in range(1, horizon + 1):
        td = env.rand_step(td)
        nxt = td["next"]
        expected = t == horizon
        assert nxt["truncated"].squeeze(-1).tolist() == [expected] * 3, t
        assert nxt["done"].squeeze(-1).tolist() == [expected] * 3, t
        assert not bool(nxt["terminated"].any())
        td = step_mdp(td)
    rollout = env.rollout(10 * horizon)
    assert rollout.shape == (3, horizon)
    assert not bool(rollout["next", "terminated"].any())
    assert rollout["next", "done"].squeeze(-1).sum(-1).tolist() == [1, 1, 1]


# -- partial reset ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("mask_shape", [(8, 1), (8,)], ids=["[8,1]", "[8]"])
def test_partial_reset(mask_shape):
    env = MazeGrid(batch_size=8, seed=0)
    td = env.reset()
    torch.manual_seed(0)
    for _ in range(20):
        td = step_mdp(env.rand_step(td))
    old_pos, old_vel, old_goal = td["achieved_goal"], td["observation"][:, 2:4], td["desired_goal"]
    assert bool((old_pos != 0).any(-1).all()) and bool((old_vel != 0).any(-1).all())  # all have moved
    mask = torch.tensor([True, False, False, True, False, True, False, False])
    out = env.reset(TensorDict({"_reset": mask.reshape(mask_shape)}, batch_size=[8]))
    # The reset envs are back at the start, at rest, with a new feasible goal.
    torch.testing.assert_close(out["observation"][mask], torch.tensor([0.0, 0, 0, 0, 0.2, 0.2, 0.6, 0.6]).expand(3, 8))
    new_goal = out["desired_goal"][mask]
    assert bool((new_goal != old_goal[mask]).all(-1).all())
    assert bool(MAZEGRID.is_feasible(new_goal).all())
    assert not bool(out["done"][mask].any())
    # The others are untouched: a zero-action step continues their motion, towards their old goals.
    nxt = _step(env, [0.0, 0.0])
    expected_pos, expected_vel = point_mass_step(MAZEGRID, old_pos, old_vel, torch.zeros(8, 2), 0.02, 0.004)
    torch.testing.assert_close(nxt["achieved_goal"][~mask], expected_pos[~mask])
    torch.testing.assert_close(nxt["observation"][~mask, 2:4], expected_vel[~mask])
    assert torch.equal(nxt["desired_goal"][~mask], old_goal[~mask])
    assert torch.equal(nxt["achieved_goal"][mask], torch.zeros(3, 2))
    assert torch.equal(nxt["desired_goal"][mask], new_goal)
    # Step counters: the others truncate at their 150th step (20 + 1 + 129), the reset ones 20 steps later.
    for _ in range(129):
        nxt = _step(env, [0.0, 0.0])
    assert nxt["truncated"].squeeze(-1).tolist() == (~mask).tolist()
    for _ in range(20):
        nxt = _step(env, [0.0, 0.0])
    assert nxt["truncated"].squeeze(-1)[mask].tolist() == [True] * 3


def test_partial_reset_keeps_the_other_entries_of_the_input():
    env = CrossGrid(batch_size=4, seed=0)
    td = env.reset()
    for _ in range(10):
        td = step_mdp(env.step(td.set("action", torch.ones(4, 2))))
    before = td.clone()
    mask = torch.tensor([[False], [True], [False], [False]])
    out = env.reset(td.set("_reset", mask))
    keep = ~mask.squeeze(-1)
    assert torch.equal(out["observation"][keep], before["observation"][keep])
    assert torch.equal(out["desired_goal"][keep], before["desired_goal"][keep])
    assert torch.equal(out["observation"][1], torch.tensor([0.0, 0, 0, 0, 1, 1, 1, 1]))
    assert not torch.equal(out["desired_goal"][1], before["desired_goal"][1])


# -- seeding ----------------------------------------------------------------------------------------------------
def _seeded_rollout(env_cls, seed: int, torch_seed: int = 123) -> TensorDict:
    torch.manual_seed(torch_seed)
    return env_cls(batch_size=4, seed=seed).rollout(60)


@pytest.mark.parametrize("env_cls", ENVS, ids=_name)
def test_same_seed_same_rollout(env_cls):
    a, b = _seeded_rollout(env_cls, 0), _seeded_rollout(env_cls, 0)
    keys = list(a.keys(True, True))
    assert ("next", "observation") in keys and "action" in keys
    for key in keys:
        assert torch.equal(a[key], b[key]), key
    c = _seeded_rollout(env_cls, 1)
    assert not torch.equal(a["desired_goal"], c["desired_goal"])
    d = _seeded_rollout(env_cls, 0, torch_seed=321)  # other actions, same goals
    assert torch.equal(a["desired_goal"][:, 0], d["desired_goal"][:, 0])
    assert not torch.equal(a["next", "observation"], d["next", "observation"])


def test_goal_seed_does_not_depend_on_the_global_rng_and_set_seed_reproduces():
    torch.manual_seed(0)
    g0 = CrossGrid(batch_size=8, seed=5).reset()["desired_goal"]
    torch.manual_seed(1)
    g1 = CrossGrid(batch_size=8, seed=5).reset()["desired_goal"]
    assert torch.equal(g0, g1)
    env = CrossGrid(batch_size=8, seed=99)
    assert not torch.equal(env.reset()["desired_goal"], g0)
    env.set_seed(5)
    assert torch.equal(env.reset()["desired_goal"], g0)
    goals = [CrossGrid(batch_size=8, seed=s).reset()["desired_goal"] for s in range(4)]
    assert all(not torch.equal(goals[i], goals[j]) for i in range(4) for j in range(i))


# -- bad input --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("batch_size", [0, -1, [2, 3], "a", [0], 1.5], ids=str)
@pytest.mark.parametrize("env_cls", ENVS, ids=_name)
def test_bad_batch_size_raises(env_cls, batch_size):
    with pytest.raises((ValueError, TypeError), match="batch_size"):
        env_cls(batch_size=batch_size)


@pytest.mark.parametrize("layout", ["antmaze", "", 7])
def test_unknown_layout_raises(layout):
    with pytest.raises(ValueError, match="layout"):
        GridEnv(layout)


def test_layout_by_name():
    assert GridEnv("MazeGrid").layout is MAZEGRID
    assert GridEnv("crossgrid").layout is CROSSGRID


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"max_speed": 0.0}, "max_speed"),
        ({"max_speed": -0.1}, "max_speed"),
        ({"max_speed": math.inf}, "max_speed"),
        ({"max_acceleration": 0.0}, "max_acceleration"),
        ({"max_acceleration": math.nan}, "max_acceleration"),
        ({"horizon": 0}, "horizon"),
        ({"horizon": 1.5}, "horizon"),
        ({"threshold": 0.0}, "threshold"),
    ],
    ids=str,
)
def test_bad_parameters_raise(kwargs, name):
    with pytest.raises(ValueError, match=name):
        CrossGrid(**kwargs)


@pytest.mark.parametrize(
    "goal",
    [
        torch.zeros(4, 3),
        torch.zeros(4, 1),
        torch.full((4, 2), 1.5),
        torch.tensor([[0.0, 0.0]] * 3 + [[0.0, -1.01]]),
        torch.tensor([[0.0, 0.0]] * 3 + [[math.nan, 0.0]]),
        torch.tensor([[0.0, 0.0]] * 3 + [[math.inf, 0.0]]),
    ],
    ids=["shape3", "shape1", "above", "below", "nan", "inf"],
)
def test_bad_desired_goal_raises(goal):
    env = MazeGrid(batch_size=4, seed=0)
    env.reset()
    with pytest.raises(ValueError, match="desired_goal"):
        env.step(TensorDict(action=torch.zeros(4, 2), desired_goal=goal, batch_size=[4]))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf], ids=str)
def test_non_finite_action_raises_and_leaves_the_state(bad):
    env, ref = CrossGrid(batch_size=2, seed=0), CrossGrid(batch_size=2, seed=0)
    env.reset(), ref.reset()
    _step(env, [0.5, 0.5]), _step(ref, [0.5, 0.5])
    action = torch.tensor([[0.1, 0.2], [bad, 0.0]])
    with pytest.raises(ValueError, match="action"):
        env.step(TensorDict(action=action, batch_size=[2]))
    a, b = _step(env, [0.5, -0.5]), _step(ref, [0.5, -0.5])
    assert torch.equal(a["observation"], b["observation"])
    assert torch.equal(a["desired_goal"], b["desired_goal"])


@pytest.mark.parametrize("env_cls", ENVS, ids=_name)
def test_out_of_range_actions_are_clipped(env_cls):
    env, ref, other = (env_cls(batch_size=16, seed=0) for _ in range(3))
    for e in (env, ref, other):
        e.reset()
    gen = torch.Generator().manual_seed(0)
    for _ in range(30):
        action = 4 * torch.rand(16, 2, generator=gen) - 2  # in [-2, 2]
        a, b, c = _step(env, action), _step(ref, action.clamp(-1, 1)), _step(other, action / 2)
        assert torch.equal(a["observation"], b["observation"])
        assert torch.equal(a["reward"], b["reward"])
    assert not torch.equal(a["observation"], c["observation"])


# -- physics ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("env_cls", "kwargs", "max_speed", "max_acceleration"),
    [
        (CrossGrid, {}, 0.01, 0.01 / 25),
        (CrossGrid, {"max_speed": 0.05}, 0.05, 0.05 / 25),
        (CrossGrid, {"max_acceleration": 0.003}, 0.01, 0.003),
        (MazeGrid, {}, 0.02, 0.02 / 5),
        (MazeGrid, {"max_speed": 0.05}, 0.05, 0.05 / 5),
        (GridEnv, {"layout": "mazegrid"}, 0.01, 0.01 / 25),
    ],
    ids=["cross", "cross-speed", "cross-acc", "maze", "maze-speed", "gridenv"],
)
def test_acceleration_is_scaled_and_speed_clipped(env_cls, kwargs, max_speed, max_acceleration):
    env = env_cls(seed=0, **kwargs)
    assert env.max_speed == pytest.approx(max_speed)
    assert env.max_acceleration == pytest.approx(max_acceleration)
    env.reset()
    out = _step(env, [0.5, -1.0])
    torch.testing.assert_close(out["observation"][0, 2:4], torch.tensor([0.5, -1.0]) * max_acceleration)
    torch.testing.assert_close(out["achieved_goal"][0], torch.tensor([0.5, -1.0]) * max_acceleration)
    env.reset()
    n = math.ceil(max_speed / max_acceleration) + 5
    position = 0.0
    for k in range(1, n + 1):  # full thrust up the free direction (+y in CrossGrid's arm, MazeGrid's corridor)
        out = _step(env, [0.0, 1.0])
        vy = out["observation"][0, 3].item()
        assert vy == pytest.approx(min(k * max_acceleration, max_speed), rel=1e-5)
        assert vy <= torch.tensor(max_speed).item()  # max_speed in float32, as the env computes it
        position += vy
        assert out["achieved_goal"][0, 1].item() == pytest.approx(position, rel=1e-4)
    assert out["observation"][0, 2].item() == 0.0


def test_point_mass_step_clips_each_component():
    pos = torch.tensor([[0.0, 0.0], [0.0, 0.0]])
    vel = torch.tensor([[0.019, -0.019], [0.01, 0.0]])
    action = torch.tensor([[1.0, -1.0], [-3.0, 7.0]])
    new_pos, new_vel = point_mass_step(MAZEGRID, pos, vel, action, 0.02, 0.004)
    torch.testing.assert_close(new_vel, torch.tensor([[0.02, -0.02], [0.006, 0.004]]))
    torch.testing.assert_close(new_pos, new_vel)


def test_wall_zeros_only_the_blocked_component():
    # x blocked by the top-right wall's left face, y keeps moving (x is resolved first).
    pos, vel = point_mass_step(
        CROSSGRID, torch.tensor([[0.2, 0.5]]), torch.tensor([[0.1, 0.05]]), torch.zeros(1, 2), 1.0, 0.1
    )
    torch.testing.assert_close(pos, torch.tensor([[0.25, 0.55]]))
    torch.testing.assert_close(vel, torch.tensor([[0.0, 0.05]]))
    # y blocked by the bottom face of the same wall, x keeps moving.
    pos, vel = point_mass_step(
        CROSSGRID, torch.tensor([[0.5, 0.2]]), torch.tensor([[0.01, 0.1]]), torch.zeros(1, 2), 1.0, 0.1
    )
    torch.testing.assert_close(pos, torch.tensor([[0.51, 0.25]]))
    torch.testing.assert_close(vel, torch.tensor([[0.01, 0.0]]))


def test_sliding_along_a_wall_through_the_env():
    env = MazeGrid(seed=0)
    env.reset()
    xs, ys, vxs, vys = [], [], [], []
    for _ in range(150):
        out = _step(env, [1.0, 0.5])
        x, y, vx, vy = out["observation"][0, :4].tolist()
        xs.append(x), ys.append(y), vxs.append(vx), vys.append(vy)
    hit = next(i for i, vx in enumerate(vxs) if vx == 0.0)  # the first step stopped by the right-hand wall
    over = next(i for i, y in enumerate(ys) if y > 0.2)  # above the wall's top face
    assert 5 < hit < over
    for i in range(hit, over):  # pinned to the wall's face, velocity x zeroed, sliding up
        assert xs[i] == pytest.approx(0.2, abs=1e-7) and vxs[i] == 0.0
        assert ys[i] > ys[i - 1]
    assert xs[-1] == pytest.approx(1.0) and ys[-1] == pytest.approx(0.6)  # along the connector into its corner
    assert vxs[-1] == 0.0 and vys[-1] == 0.0


# -- reachability with a scripted controller ----------------------------------------------------------------------
def _drive(
    env: GridEnv, goals: torch.Tensor, waypoints: list[tuple[float, float]], radius: float = 0.1
) -> torch.Tensor:
    """Steer each env through the waypoints to its goal; returns the first step with success (-1 if never).

    Per axis, the commanded velocity is the largest one that can still brake to a stop at the current waypoint,
    ``sqrt(2 a d)`` capped at the top speed; the action is the (clipped) velocity change towards it. The next
    waypoint is taken once the current one is within ``radius`` (L-infinity).
    """
    n = env.batch_size[0]
    td = env.reset()
    a, vmax = env.max_acceleration, env.max_speed
    first = torch.full((n,), -1)
    index = torch.zeros(n, dtype=torch.long)
    obs = td["observation"]
    for t in range(1, env.horizon + 1):
        pos, vel = obs[:, :2], obs[:, 2:4]
        points = torch.cat(
            [torch.tensor(waypoints, dtype=torch.float32).reshape(1, -1, 2).expand(n, -1, 2), goals[:, None]], 1
        )
        for _ in range(len(waypoints)):
            near = ((points[torch.arange(n), index] - pos).abs().amax(-1) < radius) & (index < len(waypoints))
            index = index + near.long()
        d = points[torch.arange(n), index] - pos
        v_cmd = d.sign() * (2 * a * d.abs()).sqrt().mul(0.9).clamp(max=vmax)
        action = ((v_cmd - vel) / a).clamp(-1.0, 1.0)
        out = _step(env, action, desired_goal=goals)
        assert bool(env.layout.is_feasible(out["achieved_goal"]).all())
        first = torch.where((first < 0) & out["success"].squeeze(-1), torch.tensor(t), first)
        obs = out["observation"]
    return first


MAZE_GOALS = torch.tensor([[0.875, -0.875], [1.0, -1.0], [0.95, -0.95], [0.76, -0.99], [0.99, -0.76]])


def test_mazegrid_target_reachable_within_the_horizon():
    env = MazeGrid(batch_size=len(MAZE_GOALS), seed=0)
    # Up the middle corridor, right along the connector over the right-hand wall, down the right corridor.
    first = _drive(env, MAZE_GOALS, waypoints=[(0.0, 0.4), (0.8, 0.4)])
    assert bool((first > 0).all()), first.tolist()
    assert first.max().item() <= 150
    assert first[0].item() <= 130  # the centre of the target (about 120 steps)


def test_mazegrid_target_not_reachable_straight():
    """Without the waypoints the agent slides down the wall into the middle corridor's dead end."""
    env = MazeGrid(batch_size=len(MAZE_GOALS), seed=0)
    first = _drive(env, MAZE_GOALS, waypoints=[])
    assert first.tolist() == [-1] * len(MAZE_GOALS)


def test_crossgrid_target_reachable_within_the_horizon():
    goals = torch.tensor([[0.95, 0.0], [1.0, 0.25], [0.9, -0.25]])
    env = CrossGrid(batch_size=len(goals), seed=0)
    first = _drive(env, goals, waypoints=[])
    assert bool((first > 0).all()), first.tolist()
    assert first[0].item() <= 100  # about 93 steps: 25 to reach top speed, then cruise to within sqrt(0.02)
