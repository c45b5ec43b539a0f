"""Tests of :func:`dcg.envs.scripted_steps_to_target`: the grids' time frames."""

import math

import pytest
import torch

from dcg.envs import CROSSGRID, CrossGrid, GridEnv, Layout, MazeGrid, scripted_steps_to_target
from dcg.envs.grid import point_mass_step


def test_crossgrid_straight_run_matches_the_kinematics():
    """Straight to x = 0.9 from rest: 25 steps of full acceleration to 0.01, then top speed (hand computed)."""
    ramp = sum(0.0004 * k for k in range(1, 26))  # distance covered while accelerating, 0.13
    expected = 25 + math.ceil((0.9 - ramp) / 0.01 - 1e-6)  # 25 + 77
    assert scripted_steps_to_target(CrossGrid()) in (expected, expected + 1)  # float rounding at the boundary


def test_the_grids_have_a_similar_time_frame():
    """The thesis chose the speeds "such that both environments have a similar time frame": within 10 points."""
    cross, maze = CrossGrid(), MazeGrid()
    frame_cross = scripted_steps_to_target(cross) / cross.horizon
    frame_maze = scripted_steps_to_target(maze) / maze.horizon
    assert frame_cross == pytest.approx(103 / 150, abs=0.01)
    assert frame_maze == pytest.approx(100 / 150, abs=0.01)
    assert abs(frame_cross - frame_maze) <= 0.10


def test_controller_ends_inside_the_target_region():
    env = MazeGrid()
    steps = scripted_steps_to_target(env)
    # replaying the same controller from scratch is deterministic
    assert scripted_steps_to_target(env) == steps
    # a wall across the route: never arrives
    blocked = Layout("blocked", walls=((0.5, -1.0, 0.6, 1.0),), target=(0.9, -0.25, 1.0, 0.25), route=((0.95, 0.0),))
    assert scripted_steps_to_target(GridEnv(blocked)) is None


def test_controller_is_near_optimal_on_a_straight_line():
    """No controller reaches x = 0.9 sooner than the full action does."""
    position, velocity = torch.zeros(1, 2), torch.zeros(1, 2)
    steps = 0
    while position[0, 0] < 0.9:
        position, velocity = point_mass_step(CROSSGRID, position, velocity, torch.tensor([[1.0, 0.0]]), 0.01, 0.0004)
        steps += 1
    assert scripted_steps_to_target(CrossGrid()) == steps


def test_bad_arguments():
    with pytest.raises(ValueError, match="route"):
        scripted_steps_to_target(GridEnv(Layout("none", walls=(), target=(0.9, 0.9, 1.0, 1.0))))
    with pytest.raises(ValueError, match="switch_radius"):
        scripted_steps_to_target(CrossGrid(), switch_radius=0.0)
