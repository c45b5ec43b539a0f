"""dcg's gymnasium ids, registered without importing torch, TorchRL, gymnasium-robotics or MuJoCo.

``import dcg`` runs :func:`register_envs`: every id gets a *string* entry point, so the env's module (and what it
imports: torch for the grids, gymnasium-robotics and MuJoCo for the Shadow Hand) is imported only by
:func:`gymnasium.make`. (TorchRL's ``torchrl.envs`` imports MuJoCo where it is installed, and MuJoCo fails at import
under some ``MUJOCO_GL`` settings without their libraries, so ``import dcg`` keeps away from both.)

* ``"dcg/CrossGrid-v0"`` and ``"dcg/MazeGrid-v0"`` (:data:`ENV_IDS`): :class:`dcg.envs.gym.GridGoalEnv`, with
  :class:`dcg.envs.gym.GridGoalVectorEnv` as vector entry point; no ``max_episode_steps`` (the envs truncate after
  their ``horizon`` themselves).
* the Shadow Hand ids of :data:`HAND_ENV_IDS` (:mod:`dcg.envs.hand`, which needs ``pip install 'dcg[robotics]'``).

gymnasium-robotics registers its own ids (Fetch, Shadow Hand, PointMaze, AntMaze, ...) when it is imported;
:func:`ensure_registered` imports it for an id that gymnasium does not know yet.
"""

from __future__ import annotations

import importlib.util
import logging

import gymnasium

__all__ = ["ENV_IDS", "HAND_ENV_IDS", "ensure_registered", "register_envs"]

logger = logging.getLogger(__name__)

ENV_IDS: dict[str, str] = {"dcg/CrossGrid-v0": "crossgrid", "dcg/MazeGrid-v0": "mazegrid"}
"""The grid ids and the layout each one runs."""

HAND_ENV_IDS: dict[str, tuple[str, int]] = {
    "dcg/HandReachThumbsUp-v0": ("dcg.envs.hand:HandReachThumbsUpEnv", 50),
    "dcg/HandBlockRotateX-v0": ("dcg.envs.hand:HandBlockRotateXEnv", 75),
}
"""The Shadow Hand ids: entry point and ``max_episode_steps`` (thesis Tables 4.2 and 4.4)."""

_GRID_MODULE = "dcg.envs.gym"


def register_envs() -> None:
    """Register the grid ids and the Shadow Hand ids with gymnasium (idempotent; imports nothing but gymnasium).

    Each grid id has ``dcg.envs.gym:GridGoalEnv`` as entry point and ``dcg.envs.gym:GridGoalVectorEnv`` as vector
    entry point, with the layout as the only kwarg. The hand ids of :data:`HAND_ENV_IDS` get their entry point and
    ``max_episode_steps``.

    Examples:
        >>> import gymnasium
        >>> from dcg.envs.registry import register_envs
        >>> register_envs()
        >>> gymnasium.spec("dcg/MazeGrid-v0").entry_point
        'dcg.envs.gym:GridGoalEnv'
    """
    for env_id, layout in ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point=f"{_GRID_MODULE}:GridGoalEnv",
            vector_entry_point=f"{_GRID_MODULE}:GridGoalVectorEnv",
            kwargs={"layout": layout},
        )
        logger.debug("registered gymnasium id %s (layout %s)", env_id, layout)
    for env_id, (entry_point, max_episode_steps) in HAND_ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=max_episode_steps)
        logger.debug("registered gymnasium id %s (%s, %d steps)", env_id, entry_point, max_episode_steps)


def ensure_registered(env_id: str) -> None:
    """Make sure gymnasium knows ``env_id``: dcg's ids, else gymnasium-robotics' (imported, if installed, to register).

    Args:
        env_id (str): a gymnasium id.

    Raises:
        gymnasium.error.Error: (from :func:`gymnasium.spec`) if the id is still unknown; its message lists close ids.

    Examples:
        >>> from dcg.envs.registry import ensure_registered
        >>> ensure_registered("dcg/CrossGrid-v0")
    """
    register_envs()
    if env_id not in gymnasium.registry and importlib.util.find_spec("gymnasium_robotics") is not None:
        importlib.import_module("gymnasium_robotics")  # registers Fetch, Hand, PointMaze, AntMaze, ... on import
        logger.debug("imported gymnasium_robotics to register %s", env_id)
    gymnasium.spec(env_id)
