"""A scripted controller for the grid worlds: how many steps a layout's route takes at the env's speeds.

The thesis chose MazeGrid's speeds "such that both environments have a similar time frame" (section 4.1.1).
:func:`scripted_steps_to_target` makes that measurable: a near-optimal point-mass controller follows the layout's
:attr:`~dcg.envs.layout.Layout.route` and counts the steps until it is inside the target region.
"""

from __future__ import annotations

import torch

from dcg.envs.grid import GridEnv, point_mass_step

__all__ = ["scripted_steps_to_target"]


def scripted_steps_to_target(env: GridEnv, *, switch_radius: float = 0.25) -> int | None:
    """Steps a scripted controller needs from the start into the target region of ``env``, or ``None`` if it does
    not arrive within the env's horizon.

    The controller heads for the next waypoint of ``env.layout.route`` at the largest speed from which it can
    still brake before it (per axis: ``min(max_speed, sqrt(2 * max_acceleration * distance))``, reached with the
    full action where possible; at top speed towards the last waypoint, which lies in the target) and moves on to
    the next waypoint once within ``switch_radius``, cutting the corners the way a time-optimal path does. The
    step is the env's own :func:`~dcg.envs.point_mass_step`.

    Args:
        env (GridEnv): a grid env; its layout must have a route.

    Keyword Args:
        switch_radius (float): distance to a waypoint at which the controller turns to the next. Default ``0.25``
            (a bit more than half of a corridor's width).

    Returns:
        the number of steps, or ``None``.

    Examples:
        >>> from dcg.envs import CrossGrid, MazeGrid, scripted_steps_to_target
        >>> scripted_steps_to_target(CrossGrid()), scripted_steps_to_target(MazeGrid())
        (103, 100)
    """
    layout = env.layout
    if not layout.route:
        raise ValueError(f"layout {layout.name!r} has no route to follow; give Layout(route=...) its waypoints.")
    if not switch_radius > 0:
        raise ValueError(f"switch_radius must be > 0, got {switch_radius!r}.")
    speed, acc = env.max_speed, env.max_acceleration
    route = torch.tensor(layout.route, dtype=torch.float32)
    x0, y0, x1, y1 = layout.target
    position, velocity, waypoint = torch.tensor([layout.start], dtype=torch.float32), torch.zeros(1, 2), 0
    for step in range(1, env.horizon + 1):
        if waypoint < len(route) - 1 and float((route[waypoint] - position).norm()) < switch_radius:
            waypoint += 1
        delta = route[waypoint] - position
        top = torch.full_like(delta, speed)
        last = waypoint == len(route) - 1  # inside the target: arriving is enough, no need to brake
        wanted = delta.sign() * (top if last else torch.minimum(top, (2 * acc * delta.abs()).sqrt()))
        action = ((wanted - velocity) / acc).clamp(-1.0, 1.0)
        position, velocity = point_mass_step(layout, position, velocity, action, speed, acc)
        x, y = position[0].tolist()
        if x0 <= x <= x1 and y0 <= y <= y1:
            return step
    return None
