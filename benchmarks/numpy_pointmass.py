"""The reference peer of the throughput benchmark: CrossGrid's point mass as a gymnasium user would write it in numpy.

This is *not* library code and imports nothing from dcg: it is an independent numpy re-implementation of the same
dynamics (velocity update and clip, the move swept against the walls x first and then y with the velocity of a
blocked axis zeroed, the four wall-distance sensors, the sparse reward on the squared distance), as a plain
:class:`gymnasium.Env` with goal-env Dict observations. ``benchmarks/env_throughput.py`` checks that it follows the
same trajectories as ``dcg/CrossGrid-v0`` before it times the two.

Examples:
    >>> import numpy as np
    >>> from numpy_pointmass import NumpyPointMassEnv
    >>> env = NumpyPointMassEnv()
    >>> obs, info = env.reset(seed=0)
    >>> obs["observation"].shape
    (8,)
    >>> obs, reward, terminated, truncated, info = env.step(np.ones(2, dtype=np.float32))
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

__all__ = ["NumpyPointMassEnv", "CROSSGRID_WALLS"]

CROSSGRID_WALLS = np.array(
    [
        [-1.0, 0.25, -0.25, 1.0],
        [0.25, 0.25, 1.0, 1.0],
        [-1.0, -1.0, -0.25, -0.25],
        [0.25, -1.0, 1.0, -0.25],
    ]
)
"""CrossGrid's four corner blocks, rows ``(x0, y0, x1, y1)``: a plus of arms 0.5 wide in ``[-1, 1]^2``."""


class NumpyPointMassEnv(gymnasium.Env):
    """A point mass in a square with rectangular walls and a sparse goal reward, in plain numpy (float64 state).

    Args:
        walls (array [n, 4]): the walls, rows ``(x0, y0, x1, y1)``. Default CrossGrid's.

    Keyword Args:
        max_speed (float): the velocity clip per component. Default ``0.01``.
        max_acceleration (float, optional): velocity change at full action. Default ``max_speed / 25``.
        threshold (float): success when the squared distance to the goal is below it. Default ``0.02``.
        horizon (int): steps until truncation. Default ``150``.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        walls: np.ndarray = CROSSGRID_WALLS,
        *,
        max_speed: float = 0.01,
        max_acceleration: float | None = None,
        threshold: float = 0.02,
        horizon: int = 150,
    ) -> None:
        self.walls = np.asarray(walls, dtype=np.float64)
        self.max_speed = max_speed
        self.max_acceleration = max_speed / 25 if max_acceleration is None else max_acceleration
        self.threshold = threshold
        self.horizon = horizon
        self.low, self.high = -1.0, 1.0
        box = spaces.Box(self.low, self.high, shape=(2,), dtype=np.float32)
        span = self.high - self.low
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(
                    np.array([-1, -1, -max_speed, -max_speed, 0, 0, 0, 0], dtype=np.float32),
                    np.array([1, 1, max_speed, max_speed, span, span, span, span], dtype=np.float32),
                ),
                "achieved_goal": box,
                "desired_goal": box,
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.pos = np.zeros(2)
        self.vel = np.zeros(2)
        self.goal = np.zeros(2)
        self.t = 0

    def _feasible(self, p: np.ndarray) -> bool:
        w = self.walls
        inside = (p[0] > w[:, 0]) & (p[0] < w[:, 2]) & (p[1] > w[:, 1]) & (p[1] < w[:, 3])
        return bool(np.all((p >= self.low) & (p <= self.high)) and not inside.any())

    def _limits(self, x: float, y: float) -> tuple[float, float, float, float]:
        """Where motion stops along +x, -x, +y, -y: the nearest wall face (or bound) the point cannot slide past."""
        w = self.walls
        in_y = (y > w[:, 1]) & (y < w[:, 3])
        in_x = (x > w[:, 0]) & (x < w[:, 2])
        x_pos = min(self.high, w[in_y & (w[:, 0] >= x), 0].min(initial=np.inf))
        x_neg = max(self.low, w[in_y & (w[:, 2] <= x), 2].max(initial=-np.inf))
        y_pos = min(self.high, w[in_x & (w[:, 1] >= y), 1].min(initial=np.inf))
        y_neg = max(self.low, w[in_x & (w[:, 3] <= y), 3].max(initial=-np.inf))
        return x_pos, x_neg, y_pos, y_neg

    def _obs(self) -> dict[str, np.ndarray]:
        x, y = self.pos
        x_pos, x_neg, y_pos, y_neg = self._limits(x, y)
        sensors = [x_pos - x, x - x_neg, y_pos - y, y - y_neg]
        return {
            "observation": np.concatenate([self.pos, self.vel, sensors]).astype(np.float32),
            "achieved_goal": self.pos.astype(np.float32),
            "desired_goal": self.goal.astype(np.float32),
        }

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any = None) -> np.ndarray:
        """``0`` where the squared distance is below the threshold, else ``-1``, over leading dimensions."""
        d2 = np.sum((np.asarray(achieved_goal) - np.asarray(desired_goal)) ** 2, axis=-1)
        return (d2 < self.threshold).astype(np.float32) - 1.0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        while True:
            goal = self.np_random.uniform(self.low, self.high, size=2)
            if self._feasible(goal):
                break
        self.goal = goal
        self.pos = np.zeros(2)
        self.vel = np.zeros(2)
        self.t = 0
        return self._obs(), {"is_success": float(np.sum((self.pos - self.goal) ** 2) < self.threshold)}

    def step(self, action: np.ndarray):
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        vel = np.clip(self.vel + a * self.max_acceleration, -self.max_speed, self.max_speed)
        x, y = self.pos
        # x leg, stopped at the first wall face
        x_pos, x_neg, _, _ = self._limits(x, y)
        want_x = x + vel[0]
        new_x = min(want_x, x_pos) if vel[0] > 0 else max(want_x, x_neg)
        # then the y leg, from the new x
        _, _, y_pos, y_neg = self._limits(new_x, y)
        want_y = y + vel[1]
        new_y = min(want_y, y_pos) if vel[1] > 0 else max(want_y, y_neg)
        if new_x != want_x:
            vel[0] = 0.0
        if new_y != want_y:
            vel[1] = 0.0
        self.pos = np.array([new_x, new_y])
        self.vel = vel
        self.t += 1
        success = float(np.sum((self.pos - self.goal) ** 2) < self.threshold)
        return self._obs(), success - 1.0, False, self.t >= self.horizon, {"is_success": success}
