"""dcg's goal-conditioned environments."""

from dcg.envs.goal_env_batch import GoalEnvBatch
from dcg.envs.grid import CrossGrid, GridEnv, MazeGrid, grid_observation, make_grid_env, point_mass_step
from dcg.envs.layout import CROSSGRID, LAYOUTS, MAZEGRID, Layout, get_layout
from dcg.envs.scripted import scripted_steps_to_target

__all__ = [
    "CROSSGRID",
    "LAYOUTS",
    "MAZEGRID",
    "CrossGrid",
    "GoalEnvBatch",
    "GridEnv",
    "Layout",
    "MazeGrid",
    "get_layout",
    "make_grid_env",
    "grid_observation",
    "point_mass_step",
    "scripted_steps_to_target",
]
