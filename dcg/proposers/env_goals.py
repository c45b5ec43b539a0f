"""The env's own goal distribution: as a goal proposer (HER Uniform on gymnasium GoalEnvs), or left to the env.

:class:`EnvGoalProposer` draws the goals a GoalEnv would draw itself and hands them to
:class:`dcg.transforms.ResetGoal`; :class:`EnvOwnGoals` marks the case where dcg does not choose goals at all (the
env keeps the goal it draws at each reset: standard HER, ``goals=env`` in ``recipes/her.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
import torch

from dcg._compat import robot_sample_goal, samples_goals
from dcg.envs.registry import ensure_registered
from dcg.proposers.proposer import GoalProposer

__all__ = ["EnvGoalProposer", "EnvOwnGoals"]


class EnvGoalProposer(GoalProposer):
    """Goals drawn from a gymnasium GoalEnv's own goal distribution (what the env would train on left to itself).

    The thesis's *HER Uniform* on the Shadow Hand trains on the env's own goals; this proposer hands them to
    :class:`dcg.transforms.ResetGoal`, so HER Uniform runs through the same pipeline as every other proposer. It
    keeps one sampling env. Envs with a gymnasium-robotics style ``_sample_goal`` (Fetch, the Shadow Hand) draw
    goals with it; any other GoalEnv (PointMaze, AntMaze, dcg's grid ids) is reset, and its ``desired_goal`` read:
    the public API, at the cost of a reset per goal. Before each :meth:`propose` the env is reseeded from the
    proposer's torch generator, so the goals follow the proposer's seed and its :meth:`state_dict`.

    Args:
        env (str or callable): a gymnasium id, or a factory returning the env.

    Keyword Args:
        env_kwargs (dict, optional): keyword arguments of ``gymnasium.make`` (with an id) or of the factory.
        seed (int, optional): seeds the proposer's generator.
        device (torch.device or str, optional): where goals are returned. Default CPU.

    Examples:
        >>> import pytest
        >>> _ = pytest.importorskip("gymnasium_robotics")  # the robotics extra: pip install 'dcg[robotics]'
        >>> import torch, dcg
        >>> from dcg.proposers import EnvGoalProposer
        >>> proposer = EnvGoalProposer("dcg/HandBlockRotateX-v0", env_kwargs={"goal_distribution": "uniform"}, seed=0)
        >>> goals = proposer.propose(4)  # uniformly random cube orientations (position, then a unit quaternion)
        >>> goals.shape, torch.allclose(goals[:, 3:].norm(dim=-1), torch.ones(4))
        (torch.Size([4, 7]), True)
        >>> state = proposer.state_dict()
        >>> again = proposer.propose(3)
        >>> proposer.load_state_dict(state)
        >>> bool((proposer.propose(3) == again).all())
        True

        A PointMaze's goals (no ``_sample_goal``: drawn by resets), the noisy centres of its free cells:

        >>> maze = EnvGoalProposer("PointMaze_UMaze-v3", seed=0)
        >>> maze.propose(3).shape
        torch.Size([3, 2])
    """

    def __init__(
        self,
        env: str | Callable[..., gymnasium.Env],
        *,
        env_kwargs: dict[str, Any] | None = None,
        seed: int | None = None,
        device: torch.device | str | None = None,
    ) -> None:
        kwargs = dict(env_kwargs or {})
        if isinstance(env, str):
            ensure_registered(env)
            sim = gymnasium.make(env, disable_env_checker=True, **kwargs)
        elif callable(env):
            sim = env(**kwargs)
        else:
            raise TypeError(f"env must be a gymnasium id or a factory, got {env!r}.")
        self.sim = sim.unwrapped
        space = getattr(sim, "observation_space", None)
        if not isinstance(space, gymnasium.spaces.Dict) or "desired_goal" not in space.spaces:
            raise TypeError(f"env {env!r} is not a GoalEnv: its observation space has no 'desired_goal' entry.")
        self.samples_goals = samples_goals(self.sim)  # else: goals drawn by resets
        super().__init__(int(np.prod(space["desired_goal"].shape)), seed=seed, device=device)
        self.sim.reset(seed=self.seed)

    def _propose(self, n: int) -> torch.Tensor:
        draw = int(torch.randint(2**62, (1,), generator=self.generator))
        if self.samples_goals:
            self.sim.np_random = np.random.default_rng(draw)
            goals = [robot_sample_goal(self.sim) for _ in range(n)]
        else:  # the first reset seeded (from the generator), the others follow the env's own RNG
            goals = [self.sim.reset(seed=draw % 2**31 if i == 0 else None)[0]["desired_goal"] for i in range(n)]
        return torch.from_numpy(np.stack([np.asarray(g, dtype=np.float32).reshape(-1) for g in goals]))


class EnvOwnGoals(GoalProposer):
    """The env's own goals, left to the env: a proposer that proposes nothing (standard HER).

    It marks a run in which dcg does not override the goal: the env (a :class:`~dcg.envs.GoalEnvBatch` without
    :class:`~dcg.transforms.ResetGoal` on top) keeps the goal it draws at every reset, by its own mechanism (Fetch's
    and the Shadow Hand's ``_sample_goal``, the Maze envs' goal cells), so no private method of the env is called.
    Put it where a recipe takes a proposer (``goals=env`` in ``recipes/her.py``) and build the env without
    ``ResetGoal``; :meth:`observe` learns nothing, and :meth:`propose` raises, since a ``ResetGoal`` asking it
    for goals would override the env's.

    Args:
        goal_dim (int): the size of a goal.

    Keyword Args:
        seed (int, optional), device (torch.device or str, optional): as for every :class:`GoalProposer` (unused).

    Examples:
        >>> from dcg.proposers.env_goals import EnvOwnGoals
        >>> own = EnvOwnGoals(3, seed=0)
        >>> own.propose(0).shape
        torch.Size([0, 3])
        >>> own.propose(2)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
            ...
        RuntimeError: EnvOwnGoals proposes no goals: ...
    """

    def _propose(self, n: int) -> torch.Tensor:
        raise RuntimeError(
            f"{type(self).__name__} proposes no goals: the env draws its own at every reset. Build the env without a "
            "ResetGoal transform (recipes/her.py does so for goals=env)."
        )
