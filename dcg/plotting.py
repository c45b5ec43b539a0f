"""Pictures of grid layouts (the thesis's Figure 4.1) with optional goals or trajectories drawn on top.

Run ``python -m dcg.plotting --out docs`` to redraw ``docs/crossgrid.png`` and ``docs/mazegrid.png``.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence
from pathlib import Path

import torch
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from dcg.envs.layout import LAYOUTS, Layout, get_layout

__all__ = ["draw_layout", "save_layout_png"]

logger = logging.getLogger(__name__)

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
        >>> from dcg.plotting import draw_layout
        >>> ax = draw_layout("crossgrid", Figure().subplots())
        >>> ax.get_title()
        'crossgrid'
    """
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


def save_layout_png(layout: Layout | str, path: str | Path, *, dpi: int = 120, **kwargs) -> Path:
    """Draw a layout (see :func:`draw_layout` for the keyword arguments) and save it as a PNG file.

    Examples:
        >>> import tempfile, pathlib
        >>> from dcg.plotting import save_layout_png
        >>> out = save_layout_png("mazegrid", pathlib.Path(tempfile.mkdtemp()) / "maze.png")
        >>> out.exists()
        True
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(4, 4))
    draw_layout(layout, fig.subplots(), **kwargs)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    logger.info("wrote %s", path)
    return path


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Draw dcg's grid layouts as PNG files.")
    parser.add_argument("--out", default="docs", help="output folder (default: docs)")
    parser.add_argument("layouts", nargs="*", default=sorted(LAYOUTS), help="layout names (default: all)")
    args = parser.parse_args(argv)
    for name in args.layouts:
        print(save_layout_png(name, Path(args.out) / f"{get_layout(name).name}.png"))


if __name__ == "__main__":
    main()
