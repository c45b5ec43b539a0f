"""dcg: directed curriculum generation for goal-conditioned reinforcement learning on TorchRL.

``import dcg`` registers dcg's gymnasium ids (``dcg/CrossGrid-v0``, ``dcg/MazeGrid-v0``, the Shadow Hand ids; see
:mod:`dcg.envs.registry`) and imports nothing heavier than gymnasium: torch, TorchRL and MuJoCo are imported by the
submodules that need them (``dcg.GoalReward`` imports :mod:`dcg.reward` on first use).

Examples:
    >>> import gymnasium
    >>> import dcg
    >>> gymnasium.spec("dcg/CrossGrid-v0").entry_point
    'dcg.envs.gym:GridGoalEnv'
    >>> dcg.GoalReward(0.02)
    GoalReward(threshold=0.02, squared=True)
"""

from __future__ import annotations

import importlib
from typing import Any

from dcg.envs.registry import register_envs

__version__ = "0.1.0"
__all__ = ["GoalReward", "__version__"]

_LAZY = {"GoalReward": "dcg.reward"}

register_envs()


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'dcg' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
