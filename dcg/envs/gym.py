"""CrossGrid and MazeGrid as gymnasium envs: a goal-env-style :class:`GridGoalEnv` and a batched vector env.

Both envs run the physics of the TorchRL envs (:func:`dcg.envs.grid.point_mass_step` and
:func:`dcg.envs.grid.grid_observation`) and the reward of :class:`dcg.reward.GoalReward`, so a trajectory is the same
whichever API steps it. Two grid ids run them (registered by :func:`dcg.envs.registry.register_envs`, which
``import dcg`` and importing this module run, with string entry points: registering imports neither torch nor
this module):

* ``"dcg/CrossGrid-v0"`` and ``"dcg/MazeGrid-v0"``: :func:`gymnasium.make` gives a :class:`GridGoalEnv`;
  :func:`gymnasium.make_vec` gives a :class:`GridGoalVectorEnv` (one batched torch env, no Python loop over the
  envs) with the default ``vectorization_mode`` or ``"vector_entry_point"``, and a
  :class:`gymnasium.vector.SyncVectorEnv` of :class:`GridGoalEnv` with ``"sync"``.

The envs truncate their episodes themselves after ``horizon`` steps (default ``150``), so the ids are registered
without ``max_episode_steps`` and :func:`gymnasium.make` adds no :class:`~gymnasium.wrappers.TimeLimit` (passing
``max_episode_steps=k`` to ``make`` still adds one, which then truncates at ``min(k, horizon)``).

The same function registers the Shadow Hand ids of :mod:`dcg.envs.hand` (:data:`HAND_ENV_IDS`), so that
registering imports neither gymnasium-robotics nor mujoco; :func:`gymnasium.make` of them needs
``pip install 'dcg[robotics]'`` and says so otherwise:

* ``"dcg/HandReachThumbsUp-v0"``: :class:`dcg.envs.hand.HandReachThumbsUpEnv`, truncated after 50 steps.
* ``"dcg/HandBlockRotateX-v0"``: :class:`dcg.envs.hand.HandBlockRotateXEnv`, truncated after 75 steps.
"""

from __future__ import annotations

import logging
from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from dcg.envs.drawing import draw_layout
from dcg.envs.grid import grid_observation, point_mass_step
from dcg.envs.layout import Layout, get_layout
from dcg.envs.registry import ENV_IDS, HAND_ENV_IDS, register_envs
from dcg.reward import GoalReward

__all__ = ["GridGoalEnv", "GridGoalVectorEnv", "register_envs", "ENV_IDS", "HAND_ENV_IDS"]

logger = logging.getLogger(__name__)

# (max_speed, max_acceleration as a fraction of max_speed): the defaults of dcg.envs.CrossGrid and dcg.envs.MazeGrid.
_LAYOUT_PHYSICS: dict[str, tuple[float, float]] = {"crossgrid": (0.01, 1 / 25), "mazegrid": (0.02, 1 / 5)}
_DEFAULT_PHYSICS: tuple[float, float] = (0.01, 1 / 25)  # GridEnv's defaults, for any other layout


def _physics(layout: Layout, max_speed: float | None, max_acceleration: float | None) -> tuple[float, float]:
    """The speed and acceleration of ``layout``: those given, else the defaults of its TorchRL env."""
    default_speed, acc_fraction = _LAYOUT_PHYSICS.get(layout.name, _DEFAULT_PHYSICS)
    if max_speed is None:
        max_speed = default_speed
    if max_acceleration is None:
        max_acceleration = max_speed * acc_fraction
    for name, value in (("max_speed", max_speed), ("max_acceleration", max_acceleration)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < float("inf"):
            raise ValueError(f"{name} must be a positive finite number, got {value!r}.")
    return float(max_speed), float(max_acceleration)


def _check_horizon(horizon: int) -> int:
    if not isinstance(horizon, (int, np.integer)) or isinstance(horizon, bool) or horizon < 1:
        raise ValueError(f"horizon must be an int >= 1, got {horizon!r}.")
    return int(horizon)


def _spaces(layout: Layout, max_speed: float) -> tuple[spaces.Dict, spaces.Box]:
    """The single-env observation space (a goal-env Dict) and action space, with the bounds of GridEnv's specs."""
    low, high = layout.low, layout.high
    span = high - low
    obs_low = np.array([low, low, -max_speed, -max_speed, 0, 0, 0, 0], dtype=np.float32)
    obs_high = np.array([high, high, max_speed, max_speed, span, span, span, span], dtype=np.float32)
    observation_space = spaces.Dict(
        {
            "observation": spaces.Box(obs_low, obs_high, dtype=np.float32),
            "achieved_goal": spaces.Box(low, high, shape=(2,), dtype=np.float32),
            "desired_goal": spaces.Box(low, high, shape=(2,), dtype=np.float32),
        }
    )
    action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    return observation_space, action_space


def _torch_seed(np_random: np.random.Generator) -> int:
    """A seed for a torch.Generator drawn from gymnasium's ``np_random`` (so ``reset(seed=s)`` fixes both)."""
    return int(np_random.integers(0, 2**63 - 1))


def _as_float_array(x: Any) -> np.ndarray:
    x = np.asarray(x)
    return x if np.issubdtype(x.dtype, np.floating) else x.astype(np.float32)


def _compute_reward(reward_fn: GoalReward, achieved_goal: Any, desired_goal: Any) -> np.ndarray:
    """``reward_fn`` on numpy arrays broadcast over their leading dimensions; float32 of shape ``[...]``."""
    achieved = torch.from_numpy(np.ascontiguousarray(_as_float_array(achieved_goal)))
    desired = torch.from_numpy(np.ascontiguousarray(_as_float_array(desired_goal)))
    return (reward_fn.success(achieved, desired).to(torch.float32) - 1.0).numpy()


class GridGoalEnv(gymnasium.Env[dict[str, np.ndarray], np.ndarray]):
    """One point mass in a dcg grid world, as a goal-conditioned gymnasium env (gymnasium-robotics ``GoalEnv`` style).

    Observations are dicts of float32 arrays: ``observation`` ``[8]`` (x, y, vx, vy and the distances to the nearest
    wall in the +x, -x, +y and -y directions), ``achieved_goal`` ``[2]`` (the position) and ``desired_goal`` ``[2]``.
    The action ``[2]`` is an acceleration in ``[-1, 1]^2`` (clipped; non-finite actions raise a ``ValueError``).
    The physics is that of :class:`dcg.envs.CrossGrid` / :class:`dcg.envs.MazeGrid`: the state is kept as torch
    tensors of batch 1 and stepped by :func:`dcg.envs.grid.point_mass_step`.

    The goal is the attribute :attr:`goal` (float32 ``[2]``). :meth:`reset` draws it uniformly from the feasible
    space (or takes ``options["goal"]``), and :meth:`step` rewards with respect to the current value of
    :attr:`goal`, so that setting ``env.unwrapped.goal`` after a reset changes the goal, as in gymnasium-robotics.
    The reward is ``0`` when the squared distance to the goal is below ``threshold`` and ``-1`` otherwise (see
    :meth:`compute_reward`); ``info["is_success"]`` is ``1.0`` or ``0.0``. Episodes are truncated after ``horizon``
    steps and never terminated.

    Args:
        layout (Layout or str): the map, ``"crossgrid"`` (default) or ``"mazegrid"``.

    Keyword Args:
        max_speed (float, optional): the largest velocity component per step. Default: that of the layout's TorchRL
            env (``0.01`` for CrossGrid, ``0.02`` for MazeGrid, else ``0.01``).
        max_acceleration (float, optional): the velocity change per step at full action. Default:
            ``max_speed / 25`` for CrossGrid (and unknown layouts), ``max_speed / 5`` for MazeGrid.
        threshold (float): the success threshold on the squared distance. Default ``0.02``.
        horizon (int): steps until truncation. Default ``150``.
        render_mode (str, optional): ``None`` or ``"rgb_array"`` (:meth:`render` returns the layout with the goal in
            red and the agent in black as an ``[H, W, 3]`` uint8 array).

    Examples:
        >>> import gymnasium
        >>> import numpy as np
        >>> import dcg.envs.gym  # registers the ids (so does ``import dcg``)
        >>> env = gymnasium.make("dcg/CrossGrid-v0")
        >>> obs, info = env.reset(seed=0)
        >>> sorted(obs)
        ['achieved_goal', 'desired_goal', 'observation']
        >>> env.unwrapped.goal = np.array([0.0, 0.05], dtype=np.float32)
        >>> obs, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        >>> reward, info["is_success"]
        (0.0, 1.0)
        >>> float(env.unwrapped.compute_reward(obs["achieved_goal"], np.ones(2, dtype=np.float32), {}))
        -1.0
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        layout: Layout | str = "crossgrid",
        *,
        max_speed: float | None = None,
        max_acceleration: float | None = None,
        threshold: float = 0.02,
        horizon: int = 150,
        render_mode: str | None = None,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}.")
        self.layout = get_layout(layout)
        self.max_speed, self.max_acceleration = _physics(self.layout, max_speed, max_acceleration)
        self.reward_fn = GoalReward(threshold, squared=True)
        self.horizon = _check_horizon(horizon)
        self.render_mode = render_mode
        self.observation_space, self.action_space = _spaces(self.layout, self.max_speed)
        self._start = torch.tensor([self.layout.start], dtype=torch.float32)
        self._position = self._start.clone()
        self._velocity = torch.zeros(1, 2)
        self._steps = 0
        self._rng = torch.Generator()
        self.goal: np.ndarray = np.zeros(2, dtype=np.float32)

    @property
    def threshold(self) -> float:
        """The success threshold on the squared distance."""
        return self.reward_fn.threshold

    def _goal_tensor(self) -> torch.Tensor:
        goal = np.asarray(self.goal, dtype=np.float32)
        if goal.shape != (2,):
            raise ValueError(f"goal must have shape (2,), got {goal.shape}.")
        return torch.from_numpy(goal.copy()).unsqueeze(0)

    def _observe(self, goal: torch.Tensor) -> tuple[dict[str, np.ndarray], bool]:
        obs = grid_observation(self.layout, self._position, self._velocity)
        observation = {
            "observation": obs[0].numpy().copy(),
            "achieved_goal": self._position[0].numpy().copy(),
            "desired_goal": goal[0].numpy().copy(),
        }
        return observation, bool(self.reward_fn.success(self._position, goal)[0])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start a new episode at the layout's start with zero velocity and a new goal.

        Keyword Args:
            seed (int, optional): reseeds ``np_random``, from which the torch generator of the goal is seeded.
            options (dict, optional): ``{"goal": array [2]}`` sets the goal instead of sampling one.

        Returns:
            the first observation and ``{"is_success": 0.0 or 1.0}``.
        """
        super().reset(seed=seed)
        self._rng.manual_seed(_torch_seed(self.np_random))
        goal = self.layout.sample_uniform(1, generator=self._rng)[0].numpy()
        if options is not None and options.get("goal") is not None:
            goal = options["goal"]
        self.goal = np.array(goal, dtype=np.float32)
        self._position = self._start.clone()
        self._velocity = torch.zeros(1, 2)
        self._steps = 0
        observation, success = self._observe(self._goal_tensor())
        return observation, {"is_success": float(success)}

    def render(self) -> np.ndarray | None:
        """The layout, the goal (red) and the agent (black) as an RGB array, with ``render_mode="rgb_array"``."""
        if self.render_mode != "rgb_array":
            return None
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # matplotlib: the analysis extra
        from matplotlib.figure import Figure

        fig = Figure(figsize=(3, 3), dpi=80)
        ax = draw_layout(self.layout, fig.subplots(), points=torch.as_tensor(self.goal)[None], title="")
        ax.scatter(*self._position[0].tolist(), s=30, c="black", zorder=6)
        fig.tight_layout()
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Accelerate by ``action``, move, and reward with respect to :attr:`goal`.

        Args:
            action (array [2]): the acceleration, clipped to ``[-1, 1]``.

        Returns:
            ``(observation, reward, terminated, truncated, info)`` with ``terminated`` always ``False``,
            ``truncated`` ``True`` from step ``horizon`` on, and ``info = {"is_success": 0.0 or 1.0}``.
        """
        action = np.asarray(action, dtype=np.float32)
        if action.shape != (2,):
            raise ValueError(f"action must have shape (2,), got {action.shape}.")
        if not np.isfinite(action).all():
            raise ValueError("action must be finite; got NaN or infinite values.")
        goal = self._goal_tensor()
        self._position, self._velocity = point_mass_step(
            self.layout,
            self._position,
            self._velocity,
            torch.from_numpy(action.copy()).unsqueeze(0),
            self.max_speed,
            self.max_acceleration,
        )
        self._steps += 1
        observation, success = self._observe(goal)
        return observation, float(success) - 1.0, False, self._steps >= self.horizon, {"is_success": float(success)}

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any = None) -> np.ndarray:
        """The reward for goals of any leading batch shape (the gymnasium-robotics ``GoalEnv`` method, for HER).

        Args:
            achieved_goal (array [..., 2]): achieved goals.
            desired_goal (array [..., 2]): desired goals, broadcastable against ``achieved_goal``.
            info (Any): ignored (the reward depends on the goals only).

        Returns:
            a float32 array of the broadcast leading shape: ``0`` on success, ``-1`` otherwise.
        """
        return _compute_reward(self.reward_fn, achieved_goal, desired_goal)

    def compute_terminated(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any = None) -> np.ndarray:
        """Always ``False`` (goal envs of dcg never terminate), of the broadcast leading shape."""
        shape = np.broadcast_shapes(np.shape(achieved_goal), np.shape(desired_goal))[:-1]
        return np.zeros(shape, dtype=bool)

    def compute_truncated(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any = None) -> np.ndarray:
        """Always ``False``: truncation depends on the step count only, not on the goals."""
        return self.compute_terminated(achieved_goal, desired_goal, info)


class GridGoalVectorEnv(VectorEnv[dict[str, np.ndarray], np.ndarray, np.ndarray]):
    """``num_envs`` point masses stepped as one batch of torch tensors: a gymnasium vector env of :class:`GridGoalEnv`.

    It is what ``gymnasium.make_vec("dcg/CrossGrid-v0", num_envs=n)`` returns (``vectorization_mode`` left out or
    ``"vector_entry_point"``). Each sub-env follows :class:`GridGoalEnv` exactly (same physics, spaces, reward and
    ``info["is_success"]``), with gymnasium's default next-step autoreset: the step after a sub-env is truncated
    resets it (to the start, with a new goal) and returns its first observation, reward ``0`` and
    ``terminated = truncated = False``; its action is ignored.

    The goals are the attribute :attr:`goal` (float32 ``[num_envs, 2]``), read at every step, so they can be set
    (whole or in part) after a reset. The goals of all the sub-envs come from one torch generator seeded from
    ``np_random``: ``reset(seed=s)`` fixes them, but they are not the goals of a ``SyncVectorEnv`` seeded ``s``.

    Args:
        num_envs (int): the number of sub-envs. Default ``1``.
        layout (Layout or str): the map, ``"crossgrid"`` (default) or ``"mazegrid"``.

    Keyword Args:
        max_speed (float, optional): as in :class:`GridGoalEnv`.
        max_acceleration (float, optional): as in :class:`GridGoalEnv`.
        threshold (float): the success threshold on the squared distance. Default ``0.02``.
        horizon (int): steps until truncation. Default ``150``.
        max_episode_steps (int, optional): if given, truncation comes at ``min(horizon, max_episode_steps)``, as a
            ``TimeLimit`` does on :class:`GridGoalEnv` (``make_vec`` passes the id's value, if it has one).
        device (torch.device or str, optional): where the tensors live. Default CPU.
        render_mode (str, optional): must be ``None``.

    Examples:
        >>> import gymnasium
        >>> import numpy as np
        >>> import dcg.envs.gym
        >>> envs = gymnasium.make_vec("dcg/CrossGrid-v0", num_envs=4, vectorization_mode="vector_entry_point")
        >>> obs, info = envs.reset(seed=0)
        >>> obs["observation"].shape, info["is_success"].shape
        ((4, 8), (4,))
        >>> envs.unwrapped.goal[:] = 0.0
        >>> obs, rewards, terminated, truncated, info = envs.step(np.zeros((4, 2), dtype=np.float32))
        >>> rewards
        array([0., 0., 0., 0.])
    """

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        layout: Layout | str = "crossgrid",
        *,
        max_speed: float | None = None,
        max_acceleration: float | None = None,
        threshold: float = 0.02,
        horizon: int = 150,
        max_episode_steps: int | None = None,
        device: torch.device | str | None = None,
        render_mode: str | None = None,
    ) -> None:
        if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, bool) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}.")
        if render_mode is not None:
            raise ValueError(f"{type(self).__name__} does not render; render_mode must be None, got {render_mode!r}.")
        self.num_envs = int(num_envs)
        self.layout = get_layout(layout)
        self.max_speed, self.max_acceleration = _physics(self.layout, max_speed, max_acceleration)
        self.reward_fn = GoalReward(threshold, squared=True)
        self.horizon = _check_horizon(horizon)
        if max_episode_steps is not None:
            self.horizon = min(self.horizon, _check_horizon(max_episode_steps))
        self.render_mode = render_mode
        self.device = torch.device(device) if device is not None else torch.device("cpu")
        self.single_observation_space, self.single_action_space = _spaces(self.layout, self.max_speed)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n, dev = self.num_envs, self.device
        self._start = torch.tensor(self.layout.start, dtype=torch.float32, device=dev)
        self._position = self._start.expand(n, 2).clone()
        self._velocity = torch.zeros(n, 2, device=dev)
        self._steps = torch.zeros(n, dtype=torch.long, device=dev)
        self._autoreset = torch.zeros(n, dtype=torch.bool, device=dev)
        self._rng = torch.Generator(device=dev)
        self.goal: np.ndarray = np.zeros((n, 2), dtype=np.float32)

    @property
    def threshold(self) -> float:
        """The success threshold on the squared distance."""
        return self.reward_fn.threshold

    def _goal_tensor(self) -> torch.Tensor:
        goal = np.asarray(self.goal, dtype=np.float32)
        if goal.shape != (self.num_envs, 2):
            raise ValueError(f"goal must have shape ({self.num_envs}, 2), got {goal.shape}.")
        return torch.from_numpy(goal.copy()).to(self.device)

    def _reset_envs(self, mask: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Put the envs of ``mask`` at the start with zero velocity and new goals; returns the goals."""
        n_reset = int(mask.sum())
        if n_reset == 0:
            return goal
        new_goals = self.layout.sample_uniform(n_reset, generator=self._rng, device=self.device)
        goal = goal.clone()
        goal[mask] = new_goals
        m = mask.unsqueeze(-1)
        self._position = torch.where(m, self._start, self._position)
        self._velocity = self._velocity.masked_fill(m, 0.0)
        self._steps = self._steps.masked_fill(mask, 0)
        self.goal = goal.cpu().numpy()
        return goal

    def _observe(self, goal: torch.Tensor) -> tuple[dict[str, np.ndarray], torch.Tensor]:
        obs = grid_observation(self.layout, self._position, self._velocity)
        observation = {
            "observation": obs.cpu().numpy().copy(),
            "achieved_goal": self._position.cpu().numpy().copy(),
            "desired_goal": goal.cpu().numpy().copy(),
        }
        return observation, self.reward_fn.success(self._position, goal)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset all the sub-envs, or those of ``options["reset_mask"]``.

        Keyword Args:
            seed (int, optional): reseeds ``np_random``, from which the torch generator of the goals is seeded (one
                int for the whole batch; a list of per-env seeds is not supported).
            options (dict, optional): ``{"reset_mask": bool array [num_envs]}`` resets only the masked sub-envs.

        Returns:
            the observations and ``{"is_success": float array [num_envs], "_is_success": all True}``.
        """
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise TypeError(f"{type(self).__name__}.reset takes one int seed for all sub-envs, got {seed!r}.")
        super().reset(seed=seed)
        self._rng.manual_seed(_torch_seed(self.np_random))
        mask = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        goal = torch.zeros(self.num_envs, 2, device=self.device)
        if options is not None and options.get("reset_mask") is not None:
            reset_mask = np.asarray(options["reset_mask"])
            if reset_mask.shape != (self.num_envs,) or reset_mask.dtype != np.bool_:
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},).")
            mask = torch.from_numpy(reset_mask.copy()).to(self.device)
            goal = self._goal_tensor()
        goal = self._reset_envs(mask, goal)
        self._autoreset = self._autoreset & ~mask
        observation, success = self._observe(goal)
        return observation, self._info(success)

    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every sub-env with its action (autoresetting those truncated at the previous step).

        Args:
            actions (array [num_envs, 2]): the accelerations, clipped to ``[-1, 1]``.

        Returns:
            ``(observations, rewards, terminations, truncations, infos)``; rewards are float64, terminations and
            truncations bool arrays of shape ``[num_envs]``, ``infos`` holds ``is_success`` and its mask.
        """
        actions = np.asarray(actions, dtype=np.float32)
        if actions.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2), got {actions.shape}.")
        if not np.isfinite(actions).all():
            raise ValueError("actions must be finite; got NaN or infinite values.")
        goal = self._goal_tensor()
        self._position, self._velocity = point_mass_step(
            self.layout,
            self._position,
            self._velocity,
            torch.from_numpy(actions.copy()).to(self.device),
            self.max_speed,
            self.max_acceleration,
        )
        self._steps = self._steps + 1
        resetting = self._autoreset
        goal = self._reset_envs(resetting, goal)
        observation, success = self._observe(goal)
        rewards = torch.where(resetting, 0.0, success.to(torch.float32) - 1.0)
        truncations = (self._steps >= self.horizon) & ~resetting
        self._autoreset = truncations
        return (
            observation,
            rewards.cpu().numpy().astype(np.float64),
            np.zeros(self.num_envs, dtype=np.bool_),
            truncations.cpu().numpy(),
            self._info(success),
        )

    def _info(self, success: torch.Tensor) -> dict[str, Any]:
        return {
            "is_success": success.cpu().numpy().astype(np.float64),
            "_is_success": np.ones(self.num_envs, dtype=np.bool_),
        }

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any = None) -> np.ndarray:
        """As :meth:`GridGoalEnv.compute_reward`: float32 rewards of the broadcast leading shape."""
        return _compute_reward(self.reward_fn, achieved_goal, desired_goal)


register_envs()
