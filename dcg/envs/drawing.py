"""A grid layout drawn on matplotlib axes: the picture behind :meth:`dcg.envs.gym.GridGoalEnv.render` and the
layout figures of :mod:`dcg.analysis.plotting`.

matplotlib is imported when a layout is drawn, not at import: it comes with dcg's ``analysis`` extra
(``pip install 'dcg[analysis]'``), which only pictures need.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import torch

from dcg.envs.layout import Layout, get_layout

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["TARGET_COLOR", "WALL_COLOR", "draw_layout"]

WALL_COLOR = "#9e9e9e"
TARGET_COLOR = "#4a7fd6"


def draw_layout(
    layout: Layout | str,
    ax: Axes,
    *,
    points: torch.Tensor | None = None,
    point_colors: Sequence | str | None = None,
    paths: torch.Tensor | None = None,
    title: str | None = None,
) -> Axes:
    """Draw a layout on ``ax``: free space white, walls grey, the target region blue, the start as a black "X".

    Args:
        layout (Layout or str): the layout or its name.
        ax (matplotlib Axes): where to draw.

    Keyword Args:
        points (Tensor, optional): ``[n, 2]`` points (goals) drawn as dots.
        point_colors (color or sequence of colors, optional): their colours.
        paths (Tensor, optional): ``[n_paths, T, 2]`` trajectories drawn as thin lines.
        title (str, optional): the axes title; default the layout's name.

    Returns:
        the axes.

    Examples:
        >>> from matplotlib.figure import Figure
        >>> from dcg.envs.drawing import draw_layout
        >>> ax = draw_layout("crossgrid", Figure().subplots())
        >>> ax.get_title()
        'crossgrid'
    """
    from matplotlib.patches import Rectangle  # matplotlib: the analysis extra (pictures only)

    layout = get_layout(layout)
    lo, hi = layout.low, layout.high
    ax.add_patch(Rectangle((lo, lo), hi - lo, hi - lo, facecolor="white", edgecolor="black", lw=1.5, zorder=0))
    for x0, y0, x1, y1 in layout.walls:
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=WALL_COLOR, edgecolor="none", zorder=1))
    tx0, ty0, tx1, ty1 = layout.target
    ax.add_patch(Rectangle((tx0, ty0), tx1 - tx0, ty1 - ty0, facecolor=TARGET_COLOR, alpha=0.85, zorder=2))
    if paths is not None:
        for path in paths.detach().cpu():
            ax.plot(path[:, 0], path[:, 1], lw=0.6, alpha=0.5, zorder=3)
    if points is not None:
        pts = points.detach().cpu()
        ax.scatter(pts[:, 0], pts[:, 1], s=9, c=point_colors if point_colors is not None else "#d62728", zorder=4)
    ax.scatter([layout.start[0]], [layout.start[1]], marker="x", s=80, c="black", linewidths=2.5, zorder=5)
    ax.set_xlim(lo - 0.02, hi + 0.02)
    ax.set_ylim(lo - 0.02, hi + 0.02)
    ax.set_aspect("equal")
    ax.set_xticks([lo, (lo + hi) / 2, hi])
    ax.set_yticks([lo, (lo + hi) / 2, hi])
    ax.set_title(title if title is not None else layout.name)
    return ax
