"""CrossGrid and MazeGrid: the thesis's continuous grid worlds as batched, pure-torch TorchRL envs."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite
from torchrl.envs import EnvBase

from dcg.envs.layout import CROSSGRID, MAZEGRID, Layout, get_layout
from dcg.reward import GoalReward

__all__ = ["GridEnv", "CrossGrid", "MazeGrid", "make_grid_env", "point_mass_step", "grid_observation"]


def point_mass_step(
    layout: Layout,
    position: torch.Tensor,
    velocity: torch.Tensor,
    action: torch.Tensor,
    max_speed: float,
    max_acceleration: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """One step of the thesis's point mass (eq. 4.4), batched over any leading dimensions.

    The action (clipped to ``[-1, 1]``) times ``max_acceleration`` is added to the velocity, each velocity component
    is clipped to ``[-max_speed, max_speed]``, and the position moves by the velocity through
    :meth:`Layout.move`: x first, then y, each leg stopped at the first wall face it meets. A blocked axis's velocity
    is set to zero (an inelastic stop); the other axis keeps moving, so the agent slides along walls.

    Returns:
        the new position and velocity.
    """
    velocity = (velocity + action.clamp(-1.0, 1.0) * max_acceleration).clamp(-max_speed, max_speed)
    position, blocked = layout.move(position, velocity)
    velocity = velocity.masked_fill(blocked, 0.0)
    return position, velocity


def grid_observation(layout: Layout, position: torch.Tensor, velocity: torch.Tensor) -> torch.Tensor:
    """The 8-D observation ``(x, y, vx, vy, d+x, d-x, d+y, d-y)`` of the thesis (section 4.1.1)."""
    return torch.cat([position, velocity, layout.distances(position)], -1)


def _batch_size(batch_size: int | Sequence[int] | torch.Size) -> torch.Size:
    if isinstance(batch_size, int) and not isinstance(batch_size, bool):
        batch_size = (batch_size,)
    try:
        size = torch.Size(batch_size)
    except TypeError as err:
        raise TypeError(f"batch_size must be an int >= 1 or a one-element sequence, got {batch_size!r}.") from err
    if len(size) != 1 or size[0] < 1:
        raise ValueError(f"batch_size must be an int >= 1 or a one-element sequence [n], got {batch_size!r}.")
    return size


class GridEnv(EnvBase):
    """A batch of point masses in a 2-D continuous grid world with walls and a sparse goal reward.

    Every env of the batch is stepped at once with tensor operations (no Python loop over envs or steps). The
    physical state (position, velocity, step count) lives in the env; the goal is read from the ``desired_goal``
    entry of the step input when present, so a transform may set it at reset time (it is declared in both the
    observation and the state spec). Episodes are truncated, never terminated, after ``horizon`` steps.

    Entries (batch ``[n]``): ``observation`` ``[8]`` (x, y, vx, vy and the distances to the nearest wall in the
    +x, -x, +y and -y directions), ``achieved_goal`` ``[2]`` (the position), ``desired_goal`` ``[2]``, ``success``
    ``[1]`` (bool); after a step also ``reward`` ``[1]`` (``0`` on success, ``-1`` otherwise), ``done``,
    ``terminated`` (always ``False``) and ``truncated`` ``[1]``. The action ``[2]`` is an acceleration in
    ``[-1, 1]^2``; actions outside are clipped, non-finite actions raise a ``ValueError``.

    At reset each env starts at the layout's start with zero velocity and a goal drawn uniformly from the feasible
    space. Partial resets through a ``"_reset"`` mask reset only the masked envs.

    Args:
        layout (Layout or str): the map, or ``"crossgrid"`` / ``"mazegrid"``.

    Keyword Args:
        batch_size (int or [n]): the number of envs ``n >= 1``. Default ``1``.
        max_speed (float): the largest velocity component per step. Default ``0.01``.
        max_acceleration (float): the velocity change per step at full action. Default ``max_speed / 25``.
        threshold (float): the success threshold ``eps`` on the squared distance. Default ``0.02``.
        horizon (int): steps until truncation. Default ``150``.
        device (torch.device or str): where the env runs. Default CPU.
        seed (int, optional): seeds the env's goal sampler.

    Examples:
        >>> import torch
        >>> from torchrl.envs.utils import check_env_specs
        >>> from dcg.envs import CrossGrid
        >>> env = CrossGrid(batch_size=4, seed=0)
        >>> check_env_specs(env)
        >>> rollout = env.rollout(150)
        >>> rollout.shape
        torch.Size([4, 150])
        >>> bool(rollout["next", "truncated"][:, -1].all())
        True
    """

    def __init__(
        self,
        layout: Layout | str,
        *,
        batch_size: int | Sequence[int] | torch.Size = 1,
        max_speed: float = 0.01,
        max_acceleration: float | None = None,
        threshold: float = 0.02,
        horizon: int = 150,
        device: torch.device | str | None = None,
        seed: int | None = None,
    ) -> None:
        layout = get_layout(layout)
        size = _batch_size(batch_size)
        if max_acceleration is None:
            max_acceleration = max_speed / 25
        for name, value in (("max_speed", max_speed), ("max_acceleration", max_acceleration)):
            if not isinstance(value, (int, float)) or not 0 < value < float("inf"):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}.")
        if not isinstance(horizon, int) or isinstance(horizon, bool) or horizon < 1:
            raise ValueError(f"horizon must be an int >= 1, got {horizon!r}.")
        super().__init__(device=torch.device(device) if device is not None else torch.device("cpu"), batch_size=size)
        self.layout = layout
        self.max_speed = float(max_speed)
        self.max_acceleration = float(max_acceleration)
        self.reward_fn = GoalReward(threshold, squared=True)
        self.horizon = horizon
        self._make_specs()
        n, dev = size[0], self.device
        self._position = torch.zeros(n, 2, device=dev)
        self._velocity = torch.zeros(n, 2, device=dev)
        self._steps = torch.zeros(n, 1, dtype=torch.long, device=dev)
        self._goal = torch.zeros(n, 2, device=dev)
        self._start = torch.tensor(layout.start, dtype=torch.float32, device=dev)
        self.rng = torch.Generator(device=dev)
        self.set_seed(seed if seed is not None else int(torch.empty((), dtype=torch.int64).random_()))

    @property
    def threshold(self) -> float:
        """The success threshold on the squared distance."""
        return self.reward_fn.threshold

    def _make_specs(self) -> None:
        shape, dev = self.batch_size, self.device
        low, high = self.layout.low, self.layout.high
        goal_spec = Bounded(low=low, high=high, shape=(*shape, 2), device=dev)
        span = high - low
        obs_low = torch.tensor([low, low, -self.max_speed, -self.max_speed, 0, 0, 0, 0], device=dev)
        obs_high = torch.tensor([high, high, self.max_speed, self.max_speed, span, span, span, span], device=dev)
        self.observation_spec = Composite(
            observation=Bounded(low=obs_low.expand(*shape, 8), high=obs_high.expand(*shape, 8), device=dev),
            achieved_goal=goal_spec.clone(),
            desired_goal=goal_spec.clone(),
            success=Categorical(2, shape=(*shape, 1), dtype=torch.bool, device=dev),
            shape=shape,
            device=dev,
        )
        self.state_spec = Composite(desired_goal=goal_spec.clone(), shape=shape, device=dev)
        self.action_spec = Bounded(low=-1.0, high=1.0, shape=(*shape, 2), device=dev)
        self.reward_spec = Bounded(low=-1.0, high=0.0, shape=(*shape, 1), device=dev)
        self.done_spec = Composite(
            done=Categorical(2, shape=(*shape, 1), dtype=torch.bool, device=dev),
            terminated=Categorical(2, shape=(*shape, 1), dtype=torch.bool, device=dev),
            truncated=Categorical(2, shape=(*shape, 1), dtype=torch.bool, device=dev),
            shape=shape,
            device=dev,
        )

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self.rng.manual_seed(int(seed))

    def _check_goal(self, goal: torch.Tensor, name: str) -> torch.Tensor:
        if goal.shape != self._goal.shape:
            raise ValueError(f"{name} must have shape {tuple(self._goal.shape)}, got {tuple(goal.shape)}.")
        if not bool(((goal >= self.layout.low) & (goal <= self.layout.high)).all()):
            raise ValueError(
                f"{name} must be finite and inside the goal space [{self.layout.low}, {self.layout.high}]^2, got "
                f"values in [{goal.min().item()}, {goal.max().item()}]."
            )
        return goal.to(self._goal.dtype)

    def _output(self) -> TensorDict:
        pos = self._position
        return TensorDict(
            observation=grid_observation(self.layout, pos, self._velocity),
            achieved_goal=pos.clone(),
            desired_goal=self._goal.clone(),
            success=self.reward_fn.success(pos, self._goal).unsqueeze(-1),
            batch_size=self.batch_size,
            device=self.device,
        )

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(self.batch_size[0], 1)
        if mask is None:
            mask = torch.ones(self.batch_size[0], 1, dtype=torch.bool, device=self.device)
        goals = self.layout.sample_uniform(self.batch_size[0], generator=self.rng, device=self.device)
        self._position = torch.where(mask, self._start, self._position)
        self._velocity = self._velocity.masked_fill(mask, 0.0)
        self._steps = self._steps.masked_fill(mask, 0)
        self._goal = torch.where(mask, goals, self._goal)
        out = self._output()
        truncated = self._steps >= self.horizon
        out.update(
            {"done": truncated.clone(), "terminated": torch.zeros_like(truncated), "truncated": truncated},
        )
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        if not bool(torch.isfinite(action).all()):
            raise ValueError("action must be finite; got NaN or infinite values.")
        goal = tensordict.get("desired_goal", None)
        if goal is not None:
            self._goal = self._check_goal(goal, "desired_goal")
        self._position, self._velocity = point_mass_step(
            self.layout,
            self._position,
            self._velocity,
            action.to(self._velocity.dtype),
            self.max_speed,
            self.max_acceleration,
        )
        self._steps = self._steps + 1
        out = self._output()
        truncated = self._steps >= self.horizon
        out.update(
            {
                "reward": self.reward_fn(self._position, self._goal),
                "done": truncated.clone(),
                "terminated": torch.zeros_like(truncated),
                "truncated": truncated,
            }
        )
        return out


class CrossGrid(GridEnv):
    """The thesis's CrossGrid (section 4.1.1): a plus-shaped grid, start at the centre, target at the right arm.

    Defaults follow the text: ``max_speed=0.01`` and ``max_acceleration = max_speed / 25``. Table 4.1 of the thesis
    swaps the accelerations of the two grids (``0.01/5`` here); dcg follows the text, which is also what its
    sentence "chosen such that both environments have a similar time frame" supports: the slow acceleration on the
    straight CrossGrid and a quick one on the MazeGrid, whose corners need braking. Pass ``max_acceleration`` to
    change it.

    Args and keyword args are those of :class:`GridEnv`, without ``layout``.

    Examples:
        >>> from dcg.envs import CrossGrid
        >>> env = CrossGrid(batch_size=2, seed=0)
        >>> env.reset()["observation"].shape
        torch.Size([2, 8])
    """

    def __init__(self, *, max_speed: float = 0.01, max_acceleration: float | None = None, **kwargs) -> None:
        if max_acceleration is None:
            max_acceleration = max_speed / 25
        super().__init__(CROSSGRID, max_speed=max_speed, max_acceleration=max_acceleration, **kwargs)


class MazeGrid(GridEnv):
    """dcg's MazeGrid (section 4.1.1; the walls are dcg's design, see :data:`dcg.envs.layout.MAZEGRID`).

    Defaults follow the text: ``max_speed=0.02`` and ``max_acceleration = max_speed / 5`` (Table 4.1 says
    ``0.02/25``; see :class:`CrossGrid` for why dcg follows the text).

    Args and keyword args are those of :class:`GridEnv`, without ``layout``.

    Examples:
        >>> from dcg.envs import MazeGrid
        >>> env = MazeGrid(batch_size=3, seed=0)
        >>> env.rollout(10).shape
        torch.Size([3, 10])
    """

    def __init__(self, *, max_speed: float = 0.02, max_acceleration: float | None = None, **kwargs) -> None:
        if max_acceleration is None:
            max_acceleration = max_speed / 5
        super().__init__(MAZEGRID, max_speed=max_speed, max_acceleration=max_acceleration, **kwargs)


def make_grid_env(layout: Layout | str, **kwargs) -> GridEnv:
    """The grid env of a layout with its defaults: :class:`CrossGrid`, :class:`MazeGrid` or a plain :class:`GridEnv`.

    Args:
        layout (Layout or str): ``"crossgrid"``, ``"mazegrid"`` or any :class:`~dcg.envs.layout.Layout`.

    Keyword Args:
        **kwargs: the keyword arguments of :class:`GridEnv` (``batch_size``, ``seed``, ``max_speed``, ...).

    Examples:
        >>> from dcg.envs import make_grid_env
        >>> type(make_grid_env("mazegrid", batch_size=2)).__name__
        'MazeGrid'
    """
    layout = get_layout(layout)
    if layout is CROSSGRID:
        return CrossGrid(**kwargs)
    if layout is MAZEGRID:
        return MazeGrid(**kwargs)
    return GridEnv(layout, **kwargs)
