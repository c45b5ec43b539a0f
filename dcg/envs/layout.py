"""The map of a continuous grid world: bounds, walls, start and target region, as data.

A :class:`Layout` answers every geometric question dcg asks of a map: is a point feasible, how far is the next wall
along each axis, where does a move stop when it meets a wall, and it samples uniform feasible points and points of
the target region. The grid envs, the gymnasium envs and the plots all read the same object.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

__all__ = ["Layout", "CROSSGRID", "EVAL_SEED", "MAZEGRID", "LAYOUTS", "get_layout"]

EVAL_SEED = 1234
"""The default seed of the evaluation goal sets: :meth:`Layout.eval_goals`, :func:`dcg.evaluation.grid_goal_sets`,
:func:`dcg.harness.tasks.make_task` and the recipes' configs (``eval_seed``) all use it, so every run is measured on
the same goals."""


def _derive(seed: int, stream: int) -> int:
    # two well-separated seeds from one, so that the two sets are not drawn from overlapping streams
    return (seed * 2654435761 + stream * 40503 + 0x9E3779B9) % (2**63)


Box = tuple[float, float, float, float]


@dataclass(frozen=True)
class Layout:
    """An axis-aligned map: the square ``[low, high]^2``, rectangular walls, a start point and a target box.

    Walls are closed rectangles ``(x0, y0, x1, y1)``; a point is *feasible* when it lies inside the bounds and not
    strictly inside any wall, so a point on a wall's face is feasible (the agent can slide along it).

    Args:
        name (str): the layout's name.
        walls (tuple of boxes): the walls, each ``(x0, y0, x1, y1)`` with ``x0 < x1`` and ``y0 < y1``.
        target (box): the target region ``(x0, y0, x1, y1)``; must be feasible everywhere.

    Keyword Args:
        start (tuple of float): the start point, default the origin.
        low (float): the lower bound of both coordinates, default ``-1``.
        high (float): the upper bound of both coordinates, default ``1``.
        route (tuple of points): waypoints of a shortest route from the start into the target region, through the
            corridors' centres (the last one inside the target); read by :func:`dcg.envs.scripted_steps_to_target`
            to measure the layout's time frame. Default: empty.

    Examples:
        >>> import torch
        >>> from dcg.envs.layout import CROSSGRID
        >>> CROSSGRID.is_feasible(torch.tensor([[0.0, 0.0], [0.9, 0.9]]))
        tensor([ True, False])
        >>> points = CROSSGRID.sample_uniform(5, generator=torch.Generator().manual_seed(0))
        >>> bool(CROSSGRID.is_feasible(points).all())
        True
    """

    name: str
    walls: tuple[Box, ...]
    target: Box
    start: tuple[float, float] = (0.0, 0.0)
    low: float = -1.0
    high: float = 1.0
    route: tuple[tuple[float, float], ...] = ()
    _walls: torch.Tensor = field(init=False, repr=False, compare=False)
    _solid: torch.Tensor = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for w in self.walls:
            if len(w) != 4 or not (w[0] < w[2] and w[1] < w[3]):
                raise ValueError(f"each wall must be (x0, y0, x1, y1) with x0 < x1 and y0 < y1, got {w}.")
        walls = torch.tensor(self.walls, dtype=torch.float32).reshape(-1, 4)
        object.__setattr__(self, "_walls", walls)
        # Wall faces that lie on (or beyond) a bound are pushed out to infinity for the geometry, so that a point on
        # the bound cannot slide through the zero-width gap between a wall and the bound it touches.
        inf = float("inf")
        solid = walls.clone()
        solid[:, 0:2] = solid[:, 0:2].masked_fill(solid[:, 0:2] <= self.low, -inf)
        solid[:, 2:4] = solid[:, 2:4].masked_fill(solid[:, 2:4] >= self.high, inf)
        object.__setattr__(self, "_solid", solid)
        if not bool(self.is_feasible(torch.tensor([self.start])).all()):
            raise ValueError(f"start {self.start} of layout {self.name!r} is not feasible.")

    # -- geometry -----------------------------------------------------------------------------------------------
    def walls_tensor(self, device: torch.device | str | None = None) -> torch.Tensor:
        """The walls as a ``[n_walls, 4]`` float tensor of ``(x0, y0, x1, y1)`` rows."""
        return self._walls.to(device) if device is not None else self._walls

    def is_feasible(self, points: torch.Tensor) -> torch.Tensor:
        """``True`` for the points (``[..., 2]``) inside the bounds and not strictly inside any wall."""
        if points.shape[-1] != 2:
            raise ValueError(f"points must have shape [..., 2], got {tuple(points.shape)}.")
        w = self._solid.to(device=points.device, dtype=points.dtype)
        x, y = points[..., 0:1], points[..., 1:2]
        inside_wall = (x > w[:, 0]) & (x < w[:, 2]) & (y > w[:, 1]) & (y < w[:, 3])
        in_bounds = ((points >= self.low) & (points <= self.high)).all(-1)
        return in_bounds & ~inside_wall.any(-1)

    def axis_limits(self, points: torch.Tensor, axis: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Where motion along ``axis`` (0: x, 1: y) stops, upwards and downwards: two ``[..., 1]`` tensors.

        A wall blocks motion along x when the point lies strictly within its y-range (and along y when strictly
        within its x-range), which is exactly when the point cannot slide past it.
        """
        w = self._solid.to(device=points.device, dtype=points.dtype)
        other = 1 - axis
        c, o = points[..., axis : axis + 1], points[..., other : other + 1]
        facing = (o > w[:, other]) & (o < w[:, other + 2])
        near, far = w[:, axis], w[:, axis + 2]
        up = torch.where(facing & (near >= c), near, float("inf")).amin(-1, keepdim=True).clamp(max=self.high)
        down = torch.where(facing & (far <= c), far, float("-inf")).amax(-1, keepdim=True).clamp(min=self.low)
        return up, down

    def limits(self, points: torch.Tensor) -> torch.Tensor:
        """The coordinates where motion stops along each axis, ``[..., 4]``: ``(x+, x-, y+, y-)``."""
        return torch.cat([*self.axis_limits(points, 0), *self.axis_limits(points, 1)], -1)

    def distances(self, points: torch.Tensor) -> torch.Tensor:
        """Distances to the nearest wall or bound in the ``+x, -x, +y, -y`` directions, shape ``[..., 4]``."""
        lim = self.limits(points)
        x, y = points[..., 0:1], points[..., 1:2]
        return torch.cat([lim[..., 0:1] - x, x - lim[..., 1:2], lim[..., 2:3] - y, y - lim[..., 3:4]], -1)

    def move(self, points: torch.Tensor, delta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Move feasible points by ``delta``, stopping at walls; x is resolved first, then y.

        Each axis leg is swept against every wall, so a move of any length never passes through a wall; a blocked
        axis stops at the wall's face while the other axis still moves (sliding).

        Returns:
            the new points and a boolean ``[..., 2]`` tensor that is ``True`` where an axis was blocked.
        """
        x, y = points[..., 0:1], points[..., 1:2]
        dx, dy = delta[..., 0:1], delta[..., 1:2]
        up, down = self.axis_limits(points, 0)
        want_x = x + dx
        new_x = torch.where(dx > 0, want_x.minimum(up), want_x.maximum(down))
        up, down = self.axis_limits(torch.cat([new_x, y], -1), 1)
        want_y = y + dy
        new_y = torch.where(dy > 0, want_y.minimum(up), want_y.maximum(down))
        blocked = torch.cat([new_x != want_x, new_y != want_y], -1)
        return torch.cat([new_x, new_y], -1), blocked

    # -- sampling -----------------------------------------------------------------------------------------------
    def sample_uniform(
        self,
        n: int,
        *,
        generator: torch.Generator | None = None,
        device: torch.device | str | None = None,
    ) -> torch.Tensor:
        """``n`` points drawn uniformly from the feasible space (by rejection), shape ``[n, 2]``."""
        return self._rejection_sample(n, (self.low, self.low, self.high, self.high), generator, device)

    def sample_target(
        self,
        n: int,
        *,
        generator: torch.Generator | None = None,
        device: torch.device | str | None = None,
    ) -> torch.Tensor:
        """``n`` points drawn uniformly from the feasible part of the target region, shape ``[n, 2]``."""
        return self._rejection_sample(n, self.target, generator, device)

    def targets(self, n: int = 100, *, seed: int = 0) -> torch.Tensor:
        """The training targets of the recipes: ``n`` feasible points of the target region drawn with a generator
        seeded by ``seed`` (the run's seed), shape ``[n, 2]``; the same as :func:`dcg.harness.tasks.make_task`'s
        ``targets``.

        Examples:
            >>> from dcg.envs import CROSSGRID
            >>> targets = CROSSGRID.targets(100, seed=0)
            >>> targets.shape, bool((targets[:, 0] >= 0.9).all())
            (torch.Size([100, 2]), True)
        """
        return self.sample_target(n, generator=torch.Generator().manual_seed(seed))

    def eval_goals(self, n_space: int = 100, n_target: int = 50, *, seed: int = EVAL_SEED) -> dict[str, torch.Tensor]:
        """The evaluation goals: ``{"space": [n_space, 2] uniform feasible, "target": [n_target, 2] of the target
        region}``, two sets fixed by ``seed`` (default :data:`EVAL_SEED`, what the recipes and the results use);
        the same as :func:`dcg.evaluation.grid_goal_sets`.

        Examples:
            >>> from dcg.envs import CROSSGRID
            >>> goals = CROSSGRID.eval_goals()
            >>> goals["space"].shape, goals["target"].shape
            (torch.Size([100, 2]), torch.Size([50, 2]))
        """
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise TypeError(f"seed must be an int, got {seed!r}.")
        return {
            "space": self.sample_uniform(n_space, generator=torch.Generator().manual_seed(_derive(seed, 0))),
            "target": self.sample_target(n_target, generator=torch.Generator().manual_seed(_derive(seed, 1))),
        }

    def _rejection_sample(self, n, box, generator, device) -> torch.Tensor:
        if not isinstance(n, int) or n < 0:
            raise ValueError(f"n must be a non-negative int, got {n!r}.")
        device = torch.device(device) if device is not None else torch.device("cpu")
        gen_device = generator.device if generator is not None else device
        lo = torch.tensor(box[:2], device=gen_device)
        hi = torch.tensor(box[2:], device=gen_device)
        out, have = [], 0
        for _ in range(1000):
            if have >= n:
                break
            cand = lo + (hi - lo) * torch.rand(2 * (n - have) + 16, 2, generator=generator, device=gen_device)
            cand = cand[self.is_feasible(cand)]
            out.append(cand)
            have += len(cand)
        else:
            raise RuntimeError(f"could not sample {n} feasible points from box {box} of layout {self.name!r}.")
        return torch.cat(out)[:n].to(device) if out else torch.empty(0, 2, device=device)

    def area_fraction(self) -> float:
        """The feasible fraction of the square, estimated on a 400 x 400 grid of cell centres."""
        c = torch.linspace(self.low, self.high, 401)
        c = (c[1:] + c[:-1]) / 2
        grid = torch.stack(torch.meshgrid(c, c, indexing="xy"), -1)
        return float(self.is_feasible(grid).float().mean())


CROSSGRID = Layout(
    name="crossgrid",
    walls=(
        (-1.0, 0.25, -0.25, 1.0),
        (0.25, 0.25, 1.0, 1.0),
        (-1.0, -1.0, -0.25, -0.25),
        (0.25, -1.0, 1.0, -0.25),
    ),
    target=(0.9, -0.25, 1.0, 0.25),
    route=((0.95, 0.0),),
)
"""The thesis's CrossGrid: a plus of arms 0.5 wide; target ``0.9 <= x <= 1, -0.25 <= y <= 0.25`` (eq. 4.1)."""

MAZEGRID = Layout(
    name="mazegrid",
    walls=(
        (-1.0, 0.6, 1.0, 1.0),
        (-1.0, 0.2, -0.2, 0.6),
        (-0.6, -0.2, -0.2, 0.2),
        (0.2, -1.0, 0.6, 0.2),
        (-1.0, -1.0, 0.2, -0.6),
    ),
    target=(0.75, -1.0, 1.0, -0.75),
    route=((0.0, 0.4), (0.8, 0.4), (0.875, -0.875)),
)
"""dcg's MazeGrid (the thesis does not give its walls): a corridor maze of 0.4-wide cells on a 5 x 5 grid.

Corridors and walls are one cell each, as in Held et al.'s maze, which the thesis's MazeGrid extends "by an
additional vertical corridor" (rows from the top, ``#`` wall, ``S`` start at the origin, ``T`` target)::

    # # # # #
    # # . . .
    . # S # .
    . . . # .
    # # # # T

Three vertical corridors: the agent starts in the middle one. Its top end leads right, over the wall and down
the right corridor to the target region ``0.75 <= x <= 1, -1 <= y <= -0.75`` (eq. 4.2), a U as in Held et al.'s
maze; its bottom end leads left into the additional corridor, a dead end whose bottom is closer to the target (in
L2) than any point of the way there. 11 of the 25 cells are free: 44 % of the box is feasible (CrossGrid: 43.75 %).
A scripted near-optimal controller (:func:`dcg.envs.scripted_steps_to_target`) reaches the target in 100 of the
150 steps (67 %) at MazeGrid's defaults, against 103 (69 %) on CrossGrid: the "similar time frame" of the thesis.
"""

LAYOUTS: dict[str, Layout] = {layout.name: layout for layout in (CROSSGRID, MAZEGRID)}


def get_layout(name: str | Layout) -> Layout:
    """The layout called ``name`` (``"crossgrid"`` or ``"mazegrid"``, any case), or ``name`` if it is a Layout."""
    if isinstance(name, Layout):
        return name
    if not isinstance(name, str) or name.lower() not in LAYOUTS:
        raise ValueError(f"layout must be a Layout or one of {sorted(LAYOUTS)}, got {name!r}.")
    return LAYOUTS[name.lower()]
