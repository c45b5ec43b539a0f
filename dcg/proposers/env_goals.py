"""The env's own goal distribution as a goal proposer: HER Uniform on gymnasium GoalEnvs."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
import torch

from dcg._compat import robot_sample_goal, samples_goals
from dcg.proposers.proposer import GoalProposer

__all__ = ["EnvGoalProposer"]


class EnvGoalProposer(GoalProposer):
    """Goals drawn by a gymnasium GoalEnv's own ``_sample_goal`` (what the env would train on left to itself).

    The thesis's *HER Uniform* on the Shadow Hand trains on the env's own goals; this proposer hands them to
    :class:`dcg.transforms.ResetGoal`, so HER Uniform runs through the same pipeline as every other proposer. It
    keeps one sampling env (reset once); before each :meth:`propose` the env's ``np_random`` is reseeded from the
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
            sim = gymnasium.make(env, disable_env_checker=True, **kwargs)
        elif callable(env):
            sim = env(**kwargs)
        else:
            raise TypeError(f"env must be a gymnasium id or a factory, got {env!r}.")
        self.sim = sim.unwrapped
        if not samples_goals(self.sim):
            raise TypeError(f"env {env!r} has no _sample_goal method (a gymnasium-robotics style GoalEnv).")
        space = sim.observation_space["desired_goal"]
        super().__init__(int(np.prod(space.shape)), seed=seed, device=device)
        sim.reset(seed=self.seed)

    def _propose(self, n: int) -> torch.Tensor:
        self.sim.np_random = np.random.default_rng(int(torch.randint(2**62, (1,), generator=self.generator)))
        goals = np.stack([np.asarray(robot_sample_goal(self.sim), dtype=np.float32).reshape(-1) for _ in range(n)])
        return torch.from_numpy(goals)
