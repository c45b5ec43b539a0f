"""Tests of :mod:`dcg.envs.layout`: feasibility, wall sensors, swept moves, sampling and validation."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from dcg.envs.layout import CROSSGRID, LAYOUTS, MAZEGRID, Layout, get_layout

# Two thin walls that reach opposite bounds: the geometry cases below (sliding, bounds a wall touches) need them.
THIN = Layout(name="thin", walls=((0.3, -1.0, 0.4, 0.6), (-0.4, -0.6, -0.3, 1.0)), target=(0.75, -1.0, 1.0, -0.75))


def _id(value) -> str:
    return value.name if isinstance(value, Layout) else str(value)


# (layout, point, expected distances to the nearest wall or bound in +x, -x, +y, -y), computed by hand from the
# wall coordinates. CrossGrid walls: the four corner squares [+-0.25, +-1]^2; THIN's walls:
# (0.3, -1, 0.4, 0.6) and (-0.4, -0.6, -0.3, 1).
SENSOR_CASES = [
    (CROSSGRID, (0.0, 0.0), (1.0, 1.0, 1.0, 1.0)),
    (CROSSGRID, (0.5, 0.0), (0.5, 1.5, 0.25, 0.25)),
    (CROSSGRID, (0.0, 0.5), (0.25, 0.25, 0.5, 1.5)),
    (CROSSGRID, (-0.6, -0.1), (1.6, 0.4, 0.35, 0.15)),
    (CROSSGRID, (0.9, 0.1), (0.1, 1.9, 0.15, 0.35)),
    (CROSSGRID, (0.25, 0.5), (0.0, 0.5, 0.5, 1.5)),  # on the left face of the top-right wall
    (CROSSGRID, (1.0, 0.25), (0.0, 2.0, 0.0, 0.5)),  # corner of the right arm
    (THIN, (0.0, 0.0), (0.3, 0.3, 1.0, 1.0)),
    (THIN, (0.7, 0.0), (0.3, 0.3, 1.0, 1.0)),
    (THIN, (0.35, 0.8), (0.65, 0.65, 0.2, 0.2)),  # over the right wall, under the top bound
    (THIN, (-0.7, 0.5), (0.3, 0.3, 0.5, 1.5)),
    (THIN, (-0.35, -0.8), (0.65, 0.65, 0.2, 0.2)),  # under the left wall
    (THIN, (0.0, 0.7), (1.0, 0.3, 0.3, 1.7)),  # the right wall ends at 0.6, the left one goes on
    (THIN, (0.9, -0.9), (0.1, 0.5, 1.9, 0.1)),  # in the target
    (THIN, (0.0, -1.0), (0.3, 1.0, 2.0, 0.0)),  # the right wall reaches the bottom bound
    (THIN, (0.0, 1.0), (1.0, 0.3, 0.0, 2.0)),  # the left wall reaches the top bound
]


@pytest.mark.parametrize(("layout", "point", "expected"), SENSOR_CASES, ids=_id)
def test_distances_hand_computed(layout, point, expected):
    d = layout.distances(torch.tensor([point]))
    assert d.shape == (1, 4)
    torch.testing.assert_close(d[0], torch.tensor(expected), atol=1e-6, rtol=0)


def test_distances_batched_and_limits_consistent():
    points = torch.tensor([[[0.0, 0.0], [0.5, 0.0]], [[0.0, 0.5], [0.9, 0.1]]])
    d = CROSSGRID.distances(points)
    lim = CROSSGRID.limits(points)
    assert d.shape == lim.shape == (2, 2, 4)
    torch.testing.assert_close(d[0, 1], torch.tensor([0.5, 1.5, 0.25, 0.25]))
    torch.testing.assert_close(lim[0, 1], torch.tensor([1.0, -1.0, 0.25, -0.25]))
    assert bool((d >= 0).all())


def test_is_feasible():
    pts = torch.tensor(
        [
            [0.0, 0.0],  # centre
            [0.9, 0.9],  # inside a wall
            [0.25, 0.5],  # on a wall face
            [0.25, 0.25],  # on a wall corner
            [1.0, 0.0],  # on the bound
            [1.01, 0.0],  # outside the bounds
            [0.0, -1.0001],
            [0.2, 0.9],  # upper arm
        ]
    )
    assert CROSSGRID.is_feasible(pts).tolist() == [True, False, True, True, True, False, False, True]
    maze = torch.tensor([[0.35, 0.0], [0.35, 0.6], [0.35, 0.61], [-0.35, -0.61], [-0.35, -0.59], [0.3, 0.0]])
    assert THIN.is_feasible(maze).tolist() == [False, True, True, True, False, True]
    # A bound that a wall touches is not a zero-width corridor through the wall.
    on_bounds = torch.tensor([[1.0, 0.5], [0.5, 1.0], [-1.0, -0.5], [1.0, 0.25], [0.25, 1.0], [1.0, -0.25]])
    assert CROSSGRID.is_feasible(on_bounds).tolist() == [False, False, False, True, True, True]
    assert THIN.is_feasible(torch.tensor([[0.35, -1.0], [-0.35, 1.0], [0.3, -1.0]])).tolist() == [
        False,
        False,
        True,
    ]
    assert CROSSGRID.is_feasible(torch.zeros(3, 4, 2)).shape == (3, 4)
    with pytest.raises(ValueError, match="shape"):
        CROSSGRID.is_feasible(torch.zeros(3, 3))


def test_walls_tensor():
    w = THIN.walls_tensor()
    assert w.shape == (2, 4)
    torch.testing.assert_close(w, torch.tensor([[0.3, -1.0, 0.4, 0.6], [-0.4, -0.6, -0.3, 1.0]]))
    assert CROSSGRID.walls_tensor("cpu").device.type == "cpu"


# (layout, start, delta, expected end, expected blocked) for Layout.move, x resolved first then y.
MOVE_CASES = [
    (CROSSGRID, (0.0, 0.0), (0.1, -0.05), (0.1, -0.05), (False, False)),  # free move
    (CROSSGRID, (0.0, 0.0), (5.0, 0.0), (1.0, 0.0), (True, False)),  # stopped by the bound
    (CROSSGRID, (0.0, 0.0), (0.5, 0.5), (0.5, 0.25), (False, True)),  # x first: y then meets the wall
    (CROSSGRID, (0.0, 0.0), (-0.5, -0.5), (-0.5, -0.25), (False, True)),
    (CROSSGRID, (0.2, 0.2), (0.1, 0.1), (0.3, 0.25), (False, True)),  # no cutting through the corner
    (CROSSGRID, (0.0, 0.5), (0.5, 0.1), (0.25, 0.6), (True, False)),  # slides up the face
    (CROSSGRID, (0.25, 0.5), (0.1, 0.3), (0.25, 0.8), (True, False)),  # starts on the face, slides
    (CROSSGRID, (0.25, 0.5), (-0.1, 0.3), (0.15, 0.8), (False, False)),  # leaves the face
    (THIN, (0.0, 0.0), (3.0, 0.0), (0.3, 0.0), (True, False)),
    (THIN, (0.7, 0.0), (-3.0, 0.0), (0.4, 0.0), (True, False)),
    (THIN, (0.35, 0.8), (0.0, -3.0), (0.35, 0.6), (False, True)),  # lands on top of the right wall
    (THIN, (0.0, 0.7), (1.0, -1.5), (1.0, -0.8), (False, False)),  # over the wall, then down the right
    # Walls that touch a bound leave no zero-width corridor along that bound.
    (THIN, (0.0, -1.0), (1.0, 0.0), (0.3, -1.0), (True, False)),  # not under the right wall along y = -1
    (THIN, (0.0, 1.0), (-1.0, 0.0), (-0.3, 1.0), (True, False)),  # not over the left wall along y = 1
    (CROSSGRID, (1.0, 0.0), (0.0, 1.0), (1.0, 0.25), (False, True)),  # not up the right bound into a wall
    (CROSSGRID, (0.0, 1.0), (-1.0, 0.0), (-0.25, 1.0), (True, False)),  # top of the upper arm
    (CROSSGRID, (-1.0, -0.1), (0.0, -1.0), (-1.0, -0.25), (False, True)),
    (THIN, (0.0, 0.5), (1.0, 1.0), (0.3, 1.0), (True, True)),  # wall, then bound
]


@pytest.mark.parametrize(("layout", "start", "delta", "end", "blocked"), MOVE_CASES, ids=_id)
def test_move_hand_computed(layout, start, delta, end, blocked):
    new, was_blocked = layout.move(torch.tensor([start]), torch.tensor([delta]))
    torch.testing.assert_close(new[0], torch.tensor(end), atol=1e-6, rtol=0)
    assert was_blocked[0].tolist() == list(blocked)


def test_move_never_tunnels_through_a_thin_wall():
    thin = Layout("thin", walls=((0.5, -1.0, 0.501, 1.0),), target=(0.9, -0.1, 1.0, 0.1), start=(0.499, 0.0))
    new, blocked = thin.move(torch.tensor([[0.499, 0.0], [0.6, 0.3]]), torch.tensor([[100.0, 0.0], [-100.0, 0.0]]))
    assert new[0, 0].item() == pytest.approx(0.5, abs=1e-7)
    assert new[1, 0].item() == pytest.approx(0.501, abs=1e-7)
    assert bool(thin.is_feasible(new).all())
    assert blocked[:, 0].tolist() == [True, True]


def test_sample_uniform_feasible_and_reproducible():
    for layout in (CROSSGRID, MAZEGRID):
        pts = layout.sample_uniform(2000, generator=torch.Generator().manual_seed(0))
        assert pts.shape == (2000, 2)
        assert bool(layout.is_feasible(pts).all())
        assert bool(((pts >= -1) & (pts <= 1)).all())
        again = layout.sample_uniform(2000, generator=torch.Generator().manual_seed(0))
        other = layout.sample_uniform(2000, generator=torch.Generator().manual_seed(1))
        assert torch.equal(pts, again)
        assert not torch.equal(pts, other)
    assert CROSSGRID.sample_uniform(0).shape == (0, 2)
    assert CROSSGRID.sample_uniform(3, device="cpu").device.type == "cpu"


def test_sample_uniform_is_uniform_over_the_feasible_space():
    pts = CROSSGRID.sample_uniform(20000, generator=torch.Generator().manual_seed(0))
    # The centre square [-0.25, 0.25]^2 is 0.25 of the 1.75 feasible area; each arm is 0.375 of it.
    centre = (pts.abs() < 0.25).all(-1).float().mean().item()
    right_arm = (pts[:, 0] > 0.25).float().mean().item()
    assert centre == pytest.approx(0.25 / 1.75, abs=0.015)
    assert right_arm == pytest.approx(0.375 / 1.75, abs=0.015)
    assert pts.mean(0).abs().max().item() < 0.03


@pytest.mark.parametrize("layout", [CROSSGRID, MAZEGRID], ids=lambda v: v.name)
def test_sample_target_inside_target_box(layout):
    x0, y0, x1, y1 = layout.target
    pts = layout.sample_target(500, generator=torch.Generator().manual_seed(3))
    assert pts.shape == (500, 2)
    assert bool(layout.is_feasible(pts).all())
    assert bool(((pts[:, 0] >= x0) & (pts[:, 0] <= x1) & (pts[:, 1] >= y0) & (pts[:, 1] <= y1)).all())
    # It fills the box, not one corner of it.
    assert pts[:, 0].min().item() < x0 + 0.1 * (x1 - x0) and pts[:, 0].max().item() > x1 - 0.1 * (x1 - x0)
    assert pts[:, 1].min().item() < y0 + 0.1 * (y1 - y0) and pts[:, 1].max().item() > y1 - 0.1 * (y1 - y0)
    again = layout.sample_target(500, generator=torch.Generator().manual_seed(3))
    assert torch.equal(pts, again)


@pytest.mark.parametrize("n", [-1, 2.5, "3"])
def test_sample_bad_n_raises(n):
    with pytest.raises(ValueError, match="n must be"):
        CROSSGRID.sample_uniform(n)


def test_sampling_an_infeasible_box_raises():
    bad = Layout("bad", walls=((0.0, 0.0, 1.0, 1.0),), target=(0.2, 0.2, 0.8, 0.8), start=(-0.5, -0.5))
    with pytest.raises(RuntimeError, match="could not sample"):
        bad.sample_target(1)


def test_area_fraction():
    assert CROSSGRID.area_fraction() == pytest.approx(1 - 4 * 0.75**2 / 4, abs=1e-3)
    assert THIN.area_fraction() == pytest.approx(1 - 2 * 0.1 * 1.6 / 4, abs=1e-3)
    assert MAZEGRID.area_fraction() == pytest.approx(11 / 25, abs=1e-3)  # 11 free cells of 25
    assert Layout("empty", walls=(), target=(0.5, 0.5, 1.0, 1.0)).area_fraction() == pytest.approx(1.0)


@pytest.mark.parametrize(
    "wall",
    [(0.5, 0.0, 0.4, 1.0), (0.0, 0.5, 1.0, 0.5), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0, 1.0, 2.0)],
    ids=["x0>x1", "y0==y1", "three", "five"],
)
def test_invalid_wall_raises(wall):
    with pytest.raises(ValueError, match="wall"):
        Layout("bad", walls=(wall,), target=(0.9, 0.9, 1.0, 1.0), start=(-0.9, -0.9))


@pytest.mark.parametrize("start", [(0.5, 0.5), (1.5, 0.0)], ids=["in-wall", "out-of-bounds"])
def test_infeasible_start_raises(start):
    with pytest.raises(ValueError, match="start"):
        Layout("bad", walls=((0.0, 0.0, 1.0, 1.0),), target=(-1.0, -1.0, -0.9, -0.9), start=start)


def test_layouts_match_the_thesis():
    assert CROSSGRID.start == MAZEGRID.start == (0.0, 0.0)
    assert CROSSGRID.target == (0.9, -0.25, 1.0, 0.25)
    assert MAZEGRID.target == (0.75, -1.0, 1.0, -0.75)
    assert (CROSSGRID.low, CROSSGRID.high) == (-1.0, 1.0)
    assert len(CROSSGRID.walls) == 4 and len(MAZEGRID.walls) == 5
    moved = dataclasses.replace(CROSSGRID, start=(0.5, 0.0))
    assert moved.start == (0.5, 0.0) and torch.equal(moved.walls_tensor(), CROSSGRID.walls_tensor())


def test_get_layout():
    assert get_layout("crossgrid") is CROSSGRID
    assert get_layout("MazeGrid") is MAZEGRID
    assert get_layout(MAZEGRID) is MAZEGRID
    assert set(LAYOUTS) == {"crossgrid", "mazegrid"}
    for bad in ("antmaze", "", 3, None):
        with pytest.raises(ValueError, match="layout"):
            get_layout(bad)


# The new MazeGrid, cell by cell (rows from the top, as drawn in its docstring): 1 free, 0 wall.
MAZE_CELLS = [
    [0, 0, 0, 0, 0],
    [0, 0, 1, 1, 1],
    [1, 0, 1, 0, 1],
    [1, 1, 1, 0, 1],
    [0, 0, 0, 0, 1],
]


def test_mazegrid_cells_match_its_picture():
    centres = torch.tensor([-0.8, -0.4, 0.0, 0.4, 0.8])
    for row, y in enumerate(centres.flip(0).tolist()):
        points = torch.stack([centres, torch.full((5,), y)], -1)
        assert MAZEGRID.is_feasible(points).int().tolist() == MAZE_CELLS[row], f"row {row} (y = {y})"


def test_mazegrid_is_a_corridor_maze():
    """Feasible fraction within 30-45 % (GoalGAN's maze about 35 %, CrossGrid 43.75 %), corridors one cell wide."""
    assert 0.30 <= MAZEGRID.area_fraction() <= 0.45
    assert 0.30 <= CROSSGRID.area_fraction() <= 0.45
    # the straight way down from the start is walled in: the bottom of the middle corridor is a dead end
    end, _ = MAZEGRID.move(torch.tensor([[0.0, 0.0]]), torch.tensor([[0.0, -2.0]]))
    torch.testing.assert_close(end, torch.tensor([[0.0, -0.6]]))
    # and the right corridor is reached only over the top: moving right from the start stops at the wall
    end, _ = MAZEGRID.move(torch.tensor([[0.0, 0.0]]), torch.tensor([[2.0, 0.0]]))
    torch.testing.assert_close(end, torch.tensor([[0.2, 0.0]]))
    for waypoint in MAZEGRID.route:
        assert bool(MAZEGRID.is_feasible(torch.tensor([waypoint])).all())


def test_targets_and_evaluation_goals_come_from_the_layout_as_the_recipes_draw_them():
    """One default evaluation seed for the layout, grid_goal_sets, make_task and the configs; the same targets."""
    import yaml

    from dcg.envs.layout import EVAL_SEED
    from dcg.evaluation import grid_goal_sets
    from dcg.harness.tasks import make_task

    for layout in (CROSSGRID, MAZEGRID):
        task = make_task(layout.name, seed=3)
        assert torch.equal(layout.targets(100, seed=3), task.targets)
        goals = layout.eval_goals()
        for name in ("space", "target"):
            assert torch.equal(goals[name], task.eval_goals[name])
            assert torch.equal(grid_goal_sets(layout)[name], goals[name])
    assert EVAL_SEED == 1234
    for config in ("her", "goalgan"):
        path = __import__("pathlib").Path(__file__).parents[2] / "recipes" / "configs" / f"{config}.yaml"
        assert yaml.safe_load(path.read_text())["eval_seed"] == EVAL_SEED
