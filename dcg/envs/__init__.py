"""dcg's goal-conditioned environments.

The names below are imported on first use (PEP 562), so that ``import dcg.envs`` (and ``import dcg``, which
registers the gymnasium ids through :mod:`dcg.envs.registry`) imports neither torch nor TorchRL (whose
``torchrl.envs`` imports MuJoCo).

Examples:
    >>> from dcg.envs import CROSSGRID, CrossGrid
    >>> CrossGrid(batch_size=2).batch_size, CROSSGRID.name
    (torch.Size([2]), 'crossgrid')
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY: dict[str, str] = {
    "GoalEnvBatch": "dcg.envs.goal_env_batch",
    "CrossGrid": "dcg.envs.grid",
    "GridEnv": "dcg.envs.grid",
    "MazeGrid": "dcg.envs.grid",
    "grid_observation": "dcg.envs.grid",
    "make_grid_env": "dcg.envs.grid",
    "point_mass_step": "dcg.envs.grid",
    "CROSSGRID": "dcg.envs.layout",
    "LAYOUTS": "dcg.envs.layout",
    "MAZEGRID": "dcg.envs.layout",
    "Layout": "dcg.envs.layout",
    "get_layout": "dcg.envs.layout",
    "scripted_steps_to_target": "dcg.envs.scripted",
}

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


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'dcg.envs' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
