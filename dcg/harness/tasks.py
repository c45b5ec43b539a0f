"""A *task*: what a recipe needs to know about an env to train and evaluate goal-conditioned agents on it.

:func:`make_task` turns an env name into a :class:`Task`: a factory of batched TorchRL envs, the horizon, the goal
reward, the sizes of observation, goal and action, the training targets, the evaluation goal sets and a uniform goal
proposer. Two kinds of env:

* ``"crossgrid"`` / ``"mazegrid"``: dcg's batched grid envs; ``n_targets`` training targets drawn from the target
  region; evaluation on ``n_eval_space`` uniform feasible goals (``"space"``) and ``n_eval_target`` target-region
  goals (``"target"``).
* any other name is a gymnasium GoalEnv id (dict observations with ``observation``, ``achieved_goal``,
  ``desired_goal`` and a vectorised, sparse ``compute_reward``; dcg's Shadow Hand ids, gymnasium-robotics' Fetch,
  Shadow Hand, PointMaze and AntMaze ids, ...), run as a :class:`~dcg.envs.GoalEnvBatch` (several simulations in one
  process) or, with ``workers > 1``, a :class:`~torchrl.envs.ParallelEnv` of ``workers`` of them. Its targets come
  from ``targets_file``: a ``torch.save``d tensor ``[m, goal_dim]`` or a dict with ``train`` and ``validation``
  tensors; evaluation covers the validation targets (``"target"``). With ``targets_from_env=True`` and no file, the
  targets are goals the env draws itself (the desired goals of resets with a fixed seed): ``n_targets`` training
  ones from ``seed`` and ``n_eval_target`` validation ones from ``eval_seed``.

The reward is the env's own, as it is: :attr:`Task.reward_range` is ``(-1, 0)`` for dcg's grids and for
gymnasium-robotics' Fetch and Shadow Hand, ``(0, 1)`` for PointMaze and AntMaze (read off the env by
:class:`~dcg.reward.GoalEnvReward`, which refuses dense rewards).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import gymnasium
import numpy as np
import torch
from torchrl.envs import EnvBase, ParallelEnv

from dcg.envs import LAYOUTS, GoalEnvBatch, get_layout, make_grid_env
from dcg.envs.layout import EVAL_SEED, Layout
from dcg.envs.registry import ensure_registered
from dcg.evaluation import grid_goal_sets
from dcg.harness.goal_methods import UNIFORM_GOALS
from dcg.proposers import EnvGoalProposer, GoalProposer, UniformGoalProposer
from dcg.reward import GoalEnvReward, GoalReward

__all__ = ["UNIFORM_GOALS", "Task", "env_drawn_goals", "make_task"]

logger = logging.getLogger(__name__)


@dataclass
class Task:
    """An env and its goals, as :func:`make_task` builds them.

    Attributes:
        name (str): the env name.
        make_base (callable): ``make_base(n, seed, workers=1) -> EnvBase`` of batch ``[n]`` (``[workers, n //
            workers]`` for a ``ParallelEnv``), without goal transform.
        horizon (int): steps per episode.
        reward_fn (GoalReward or GoalEnvReward): the sparse goal reward (see :attr:`reward_range`).
        obs_dim, goal_dim, action_dim (int): the sizes.
        targets (tensor [m, goal_dim]): the training targets.
        eval_goals (dict of str to tensor): the evaluation goal sets, by name.
        low, high (tensor [goal_dim] or None): the goal box, where it is bounded.
        layout (Layout or None): the grid layout, for grids.
        device (torch.device): where :attr:`make_base`'s envs put their tensors (gymnasium ids: their outputs;
            the simulations run on the CPU).
    """

    name: str
    make_base: Callable[..., EnvBase]
    horizon: int
    reward_fn: GoalReward | GoalEnvReward
    obs_dim: int
    goal_dim: int
    action_dim: int
    targets: torch.Tensor
    eval_goals: dict[str, torch.Tensor]
    low: torch.Tensor | None = None
    high: torch.Tensor | None = None
    layout: Layout | None = field(default=None, repr=False)
    uniform_env_kwargs: dict | None = None
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))

    @property
    def reward_range(self) -> tuple[float, float]:
        """``(lowest, highest)`` reward of :attr:`reward_fn`: ``(-1.0, 0.0)``, or ``(0.0, 1.0)`` for the Maze envs.

        With rewards in ``[low, high]`` at every step, returns lie in ``[low, high] / (1 - gamma)``: the HER recipe
        clips its critic's targets there.
        """
        return self.reward_fn.reward_range

    @property
    def terminate_on_success(self) -> bool:
        """Whether the env ends an episode when its goal is reached (so relabelling must recompute ``terminated``)."""
        return bool(getattr(self.reward_fn, "terminates_on_success", False))

    def uniform_proposer(self, kind: str = "uniform", seed: int | None = None) -> GoalProposer:
        """HER Uniform's (and PPO's) goals, of one of the :data:`UNIFORM_GOALS` kinds.

        * ``"uniform_box"``: uniform over the whole goal box, walls included (the thesis's and GoalGAN's reference
          baseline; goals inside walls are never reached). Needs a bounded goal space.
        * ``"uniform_feasible"``: uniform over the feasible part of a grid's box. Grids only.
        * ``"uniform"``: gymnasium ids only: uniform over the goal box where it is bounded, else the env's own goal
          distribution (:class:`~dcg.proposers.EnvGoalProposer`, made with ``uniform_env_kwargs``). On a grid the
          name is ambiguous and refused.
        """
        if kind not in UNIFORM_GOALS:
            raise ValueError(f"kind must be one of {UNIFORM_GOALS}, got {kind!r}.")
        bounded = self.low is not None and self.high is not None
        if kind == "uniform" and self.layout is not None:
            raise ValueError(f"goals 'uniform' is ambiguous on {self.name}: use 'uniform_box' or 'uniform_feasible'.")
        if kind == "uniform_feasible" and self.layout is None:
            raise ValueError(f"'uniform_feasible' needs a grid layout; {self.name} has none (use 'uniform').")
        if kind == "uniform_box" and not bounded:
            raise ValueError(f"'uniform_box' needs a bounded goal space; {self.name}'s is not (use 'uniform').")
        if not bounded:
            return EnvGoalProposer(self.name, env_kwargs=self.uniform_env_kwargs, seed=seed)
        feasible = self.layout.is_feasible if kind == "uniform_feasible" else None
        return UniformGoalProposer(self.low, self.high, goal_dim=self.goal_dim, feasible=feasible, seed=seed)


def env_drawn_goals(env: gymnasium.Env, n: int, seed: int) -> torch.Tensor:
    """``n`` goals a GoalEnv draws itself: the ``desired_goal`` of ``n`` resets, the first seeded with ``seed``.

    Args:
        env (gymnasium.Env): the env (it is reset ``n`` times).
        n (int): how many goals.
        seed (int): the first reset's seed; the others follow the env's own RNG.

    Returns:
        a float32 tensor ``[n, goal_dim]``.

    Examples:
        >>> import gymnasium, dcg
        >>> from dcg.harness.tasks import env_drawn_goals
        >>> env = gymnasium.make("dcg/CrossGrid-v0")
        >>> goals = env_drawn_goals(env, 3, seed=0)
        >>> goals.shape, bool((goals == env_drawn_goals(env, 3, seed=0)).all())
        (torch.Size([3, 2]), True)
    """
    goals = [np.asarray(env.reset(seed=seed if i == 0 else None)[0]["desired_goal"]).reshape(-1) for i in range(n)]
    return torch.from_numpy(np.stack(goals).astype(np.float32)) if goals else torch.empty(0, 0)


def _load_targets(path: str | Path) -> tuple[torch.Tensor, torch.Tensor]:
    loaded = torch.load(path, weights_only=True)  # a targets file must not run code
    train, validation = (loaded["train"], loaded["validation"]) if isinstance(loaded, dict) else (loaded, loaded)
    return torch.as_tensor(train).float(), torch.as_tensor(validation).float()


def make_task(
    env: str,
    *,
    seed: int = 0,
    n_targets: int = 100,
    targets_file: str | Path | None = None,
    horizon: int | None = None,
    n_eval_space: int = 100,
    n_eval_target: int = 50,
    eval_seed: int = EVAL_SEED,
    uniform_env_kwargs: dict | None = None,
    env_kwargs: dict | None = None,
    targets_from_env: bool = False,
    device: torch.device | str | None = None,
) -> Task:
    """The :class:`Task` of ``env`` (see the module docstring).

    Args:
        env (str): ``"crossgrid"``, ``"mazegrid"`` or a gymnasium GoalEnv id.

    Keyword Args:
        seed (int): seeds the grids' training targets. Default ``0``.
        n_targets (int): grids: the number of training targets. Default ``100``.
        targets_file (str or Path, optional): gymnasium ids: the targets (required unless ``targets_from_env``).
        horizon (int, optional): gymnasium ids: the episode length. Default: the id's ``max_episode_steps``.
        n_eval_space, n_eval_target (int): the sizes of the evaluation sets (gymnasium ids: ``n_eval_target`` only,
            with ``targets_from_env``). Defaults ``100`` and ``50``.
        eval_seed (int): seeds the evaluation sets of the grids and of ``targets_from_env``. Default ``1234``.
        uniform_env_kwargs (dict, optional): gymnasium ids with an unbounded goal space: ``gymnasium.make`` keyword
            arguments of the env whose own goals are HER Uniform's (e.g. ``{"goal_distribution": "uniform"}`` for
            ``dcg/HandBlockRotateX-v0``, whose default goals are the targets' rotation).
        env_kwargs (dict, optional): gymnasium ids: ``gymnasium.make`` keyword arguments of the training and evaluation
            envs (e.g. ``{"n_substeps": 20}`` for ``dcg/HandBlockRotateX-v0``). Default ``None``: the id's own.
        targets_from_env (bool): gymnasium ids without ``targets_file``: draw the targets from the env's own goals
            (see the module docstring) instead of failing. Default ``False``.
        device (torch.device or str, optional): where the envs of :attr:`Task.make_base` put their tensors (the
            grids run there; gymnasium ids step on the CPU and return tensors there). Default CPU. Targets and
            evaluation goals stay on the CPU.

    Returns:
        the task.

    Raises:
        ValueError: for a gymnasium id without ``targets_file`` (and without ``targets_from_env``), without a known
            episode length, or with a dense reward.

    Examples:
        >>> from dcg.harness.tasks import make_task
        >>> task = make_task("crossgrid", n_targets=10)
        >>> task.horizon, task.obs_dim, task.goal_dim, task.targets.shape, sorted(task.eval_goals)
        (150, 8, 2, torch.Size([10, 2]), ['space', 'target'])
        >>> task.make_base(4, 0).batch_size
        torch.Size([4])
        >>> task.reward_range
        (-1.0, 0.0)

        A gymnasium-robotics PointMaze, evaluated on goals it draws itself (its reward: 1 on success, 0 otherwise):

        >>> import pytest
        >>> _ = pytest.importorskip("gymnasium_robotics")
        >>> maze = make_task("PointMaze_UMaze-v3", targets_from_env=True, n_targets=4, n_eval_target=3)
        >>> maze.horizon, maze.obs_dim, maze.goal_dim, maze.eval_goals["target"].shape, maze.reward_range
        (300, 4, 2, torch.Size([3, 2]), (0.0, 1.0))
    """
    device = torch.device(device) if device is not None else torch.device("cpu")
    if env in LAYOUTS and env_kwargs:
        raise ValueError(f"env_kwargs is for gymnasium ids; {env} takes none, got {env_kwargs!r}")
    if env in LAYOUTS:
        layout = get_layout(env)
        probe = make_grid_env(layout)

        def make_grid(n: int, seed: int, workers: int = 1) -> EnvBase:
            return make_grid_env(layout, batch_size=n, seed=seed, device=device)  # batched torch: one process

        return Task(
            name=env,
            make_base=make_grid,
            horizon=probe.horizon,
            reward_fn=probe.reward_fn,
            obs_dim=8,
            goal_dim=2,
            action_dim=2,
            targets=layout.targets(n_targets, seed=seed),
            eval_goals=grid_goal_sets(layout, n_space=n_eval_space, n_target=n_eval_target, seed=eval_seed),
            low=torch.full((2,), layout.low),
            high=torch.full((2,), layout.high),
            layout=layout,
            device=device,
        )
    if not targets_file and not targets_from_env:
        raise ValueError(
            f"env={env} (a gymnasium id) needs targets_file=<torch file of [m, goal_dim] goals>, unless it runs on "
            "the goals it draws itself (goals=env in recipes/her.py)"
        )
    ensure_registered(env)
    if env_kwargs is not None and not isinstance(env_kwargs, dict):
        raise TypeError(f"env_kwargs must be a dict of gymnasium.make keyword arguments or None, got {env_kwargs!r}")
    env_kwargs = dict(env_kwargs or {})
    gym_env = gymnasium.make(env, **env_kwargs)
    if targets_file:
        train, validation = _load_targets(targets_file)
    else:
        train = env_drawn_goals(gym_env, n_targets, seed)
        validation = env_drawn_goals(gym_env, n_eval_target, eval_seed)
        logger.info("%s: %d targets and %d evaluation goals drawn by the env", env, len(train), len(validation))
    spec = gym_env.spec
    horizon = horizon or (spec.max_episode_steps if spec else None) or getattr(gym_env.unwrapped, "horizon", 0)
    if not horizon:
        raise ValueError(f"could not tell the episode length of {env}: pass horizon=<steps>")
    space = gym_env.observation_space
    goal_space = space["desired_goal"]
    low, high = (torch.as_tensor(np.asarray(b), dtype=torch.float32) for b in (goal_space.low, goal_space.high))
    bounded = bool(torch.isfinite(low).all() and torch.isfinite(high).all())

    try:
        reward_fn = GoalEnvReward(gym_env)
    except ValueError as error:  # a dense reward
        raise ValueError(f"env={env}: {error}") from error

    def make_gym(n: int, seed: int, workers: int = 1) -> EnvBase:
        if workers <= 1:
            return GoalEnvBatch(env, n, env_kwargs=env_kwargs, max_episode_steps=horizon, seed=seed, device=device)
        if n % workers:
            raise ValueError(f"n_envs ({n}) must be a multiple of workers ({workers})")
        per = n // workers
        batch = partial(GoalEnvBatch, env, per, env_kwargs=env_kwargs, max_episode_steps=horizon, device=device)
        parallel = ParallelEnv(workers, batch, num_threads=1)
        parallel.set_seed(seed)
        return parallel

    return Task(
        name=env,
        make_base=make_gym,
        horizon=int(horizon),
        reward_fn=reward_fn,
        obs_dim=space["observation"].shape[-1],
        goal_dim=space["desired_goal"].shape[-1],
        action_dim=gym_env.action_space.shape[-1],
        targets=train,
        eval_goals={"target": validation},
        low=low if bounded else None,
        high=high if bounded else None,
        uniform_env_kwargs=uniform_env_kwargs,
        device=device,
    )
