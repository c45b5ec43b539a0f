"""Pictures of grid layouts (the thesis's Figure 4.1) with optional goals or trajectories drawn on top.

Run ``python -m dcg.analysis.plotting --out docs`` to redraw ``docs/crossgrid.png`` and ``docs/mazegrid.png``.
"""

from __future__ import annotations

import argparse
import logging
import math
from collections.abc import Sequence
from pathlib import Path

import torch
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from dcg.envs.drawing import draw_layout
from dcg.envs.layout import LAYOUTS, Layout, get_layout

__all__ = [
    "GOAL_LABEL_COLORS",
    "MIN_SEEDS_FOR_CI",
    "draw_layout",
    "mean_ci",
    "plot_curves",
    "plot_goal_snapshots",
    "save_layout_png",
    "steps_to_threshold",
    "summarise_seeds",
]

logger = logging.getLogger(__name__)


def save_layout_png(layout: Layout | str, path: str | Path, *, dpi: int = 120, **kwargs) -> Path:
    """Draw a layout (see :func:`draw_layout` for the keyword arguments) and save it as a PNG file.

    Examples:
        >>> import tempfile, pathlib
        >>> from dcg.analysis.plotting import save_layout_png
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


# two-sided 95% Student t quantiles for 1..30 degrees of freedom (then the normal 1.96)
_T95 = (
    12.706,
    4.303,
    3.182,
    2.776,
    2.571,
    2.447,
    2.365,
    2.306,
    2.262,
    2.228,
    2.201,
    2.179,
    2.160,
    2.145,
    2.131,
    2.120,
    2.110,
    2.101,
    2.093,
    2.086,
    2.080,
    2.074,
    2.069,
    2.064,
    2.060,
    2.056,
    2.052,
    2.048,
    2.045,
    2.042,
)


def mean_ci(values: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean over the first dimension (seeds) and the half-width of its 95% Student-t confidence interval.

    NaN entries (e.g. a seed that never reached a threshold) are left out; with fewer than two values the half-width
    is NaN.

    Examples:
        >>> import torch
        >>> from dcg.analysis.plotting import mean_ci
        >>> m, h = mean_ci(torch.tensor([1.0, 2.0, 3.0]))
        >>> round(float(m), 3), round(float(h), 3)
        (2.0, 2.484)
    """
    values = torch.as_tensor(values, dtype=torch.float64)
    ok = ~torch.isnan(values)
    n = ok.sum(0)
    mean = torch.where(ok, values, 0.0).sum(0) / n
    var = torch.where(ok, (values - mean).pow(2), 0.0).sum(0) / (n - 1).clamp_min(1)
    t = torch.tensor(
        [_T95[min(int(k) - 1, 30) - 1] if k >= 2 else float("nan") for k in n.reshape(-1).tolist()], dtype=torch.float64
    ).reshape(n.shape)
    return mean, t * (var / n).sqrt()


MIN_SEEDS_FOR_CI = 5
"""Below this many seeds, tables show each seed's value and plots each seed's curve instead of a 95% confidence
interval: with 2 seeds the t quantile is 12.7, and the interval of two coverages spans more than ``[0, 1]``."""


def summarise_seeds(values: torch.Tensor, fmt: str = "{:.2f}", *, missing: str = "n/a") -> str:
    """One table cell for a value per seed: each seed's value (fewer than :data:`MIN_SEEDS_FOR_CI`), else mean ± CI.

    Args:
        values (Tensor): ``[seeds]``; NaN marks a seed without a value.
        fmt (str): the format of one number. Default ``"{:.2f}"``.

    Keyword Args:
        missing (str): written for a NaN seed (few seeds) or when no seed has a value. Default ``"n/a"``.

    Returns:
        ``"v1; v2; ..."`` in seed order, or ``"mean ± half-width"`` of the 95% interval over the seeds with a value
        (the mean alone if only one has one).

    Examples:
        >>> import torch
        >>> from dcg.analysis.plotting import summarise_seeds
        >>> summarise_seeds(torch.tensor([0.5, float("nan")]), missing="never")
        '0.50; never'
        >>> summarise_seeds(torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0]), "{:.1f}")
        '3.0 ± 2.0'
    """
    values = torch.as_tensor(values, dtype=torch.float64).reshape(-1)
    if len(values) < MIN_SEEDS_FOR_CI:
        cells = [missing if math.isnan(v) else fmt.format(v) for v in values.tolist()]
        return "; ".join(cells) if any(not math.isnan(v) for v in values.tolist()) else missing
    mean, half = mean_ci(values)
    if torch.isnan(mean):
        return missing
    return fmt.format(float(mean)) if torch.isnan(half) else f"{fmt.format(float(mean))} ± {fmt.format(float(half))}"


def steps_to_threshold(x: torch.Tensor, y: torch.Tensor, threshold: float) -> float:
    """The first ``x`` at which ``y >= threshold``, or NaN if never.

    Examples:
        >>> import torch
        >>> from dcg.analysis.plotting import steps_to_threshold
        >>> steps_to_threshold(torch.tensor([10, 20, 30]), torch.tensor([0.1, 0.6, 0.9]), 0.5)
        20.0
    """
    hit = (torch.as_tensor(y) >= threshold).nonzero()
    return float(torch.as_tensor(x)[hit[0, 0]]) if len(hit) else float("nan")


def plot_curves(
    curves: dict[str, tuple[torch.Tensor, torch.Tensor]],
    ax: Axes,
    *,
    xlabel: str = "env steps",
    ylabel: str = "coverage",
    title: str | None = None,
    ylim: tuple[float, float] | None = (0.0, 1.0),
) -> Axes:
    """The mean per method, and its 95% confidence band or each seed's curve: ``curves[name] = (x [T], y [seeds, T])``.

    With :data:`MIN_SEEDS_FOR_CI` seeds or more, a band of the 95% interval of the mean; with fewer (where the
    interval says little: 2 seeds' spans the whole axis), each seed's curve, thin, in the method's colour.
    ``ylim`` bounds the axis and the bands (default ``[0, 1]``, for coverages); ``None`` leaves both free.

    Examples:
        >>> import torch
        >>> from matplotlib.figure import Figure
        >>> from dcg.analysis.plotting import plot_curves
        >>> ax = plot_curves({"a": (torch.arange(3), torch.rand(6, 3))}, Figure().subplots())
        >>> len(ax.lines), len(ax.collections)  # the mean and its band
        (1, 1)
        >>> ax = plot_curves({"a": (torch.arange(3), torch.rand(2, 3))}, Figure().subplots())
        >>> len(ax.lines), len(ax.collections)  # the mean and the 2 seeds' curves
        (3, 0)
    """
    for name, (x, y) in curves.items():
        y = torch.as_tensor(y, dtype=torch.float64)
        mean, half = mean_ci(y)
        few = len(y) < MIN_SEEDS_FOR_CI
        label = f"{name} (n={len(y)}{', each seed' if few and len(y) > 1 else ''})"
        line = ax.plot(x, mean, label=label)[0]
        if few and len(y) > 1:
            for seed in y:
                ax.plot(x, seed, color=line.get_color(), lw=0.7, alpha=0.45)
        elif len(y) > 1:
            low, high = mean - half, mean + half
            if ylim is not None:
                low, high = low.clamp(*ylim), high.clamp(*ylim)
            ax.fill_between(x, low, high, color=line.get_color(), alpha=0.2)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if ylim is not None:
        pad = 0.02 * (ylim[1] - ylim[0])
        ax.set_ylim(ylim[0] - pad, ylim[1] + pad)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    return ax


GOAL_LABEL_COLORS = ("#d62728", "#1f3f9f", "#2ca02c")
"""Colours of GoalGAN's goal labels, indexed by label: too hard red, intermediate blue, mastered green."""


def plot_goal_snapshots(
    layout: Layout | str,
    goals: Sequence[torch.Tensor],
    cycles: Sequence[int],
    *,
    labels: Sequence[str] | None = None,
    goal_labels: Sequence[torch.Tensor] | None = None,
    label_names: Sequence[str] = ("too hard", "intermediate", "mastered"),
) -> Figure:
    """One layout panel per chosen cycle with the goals of that cycle (the thesis's Figures 4.2, 4.3 and 4.9).

    Args:
        layout (Layout or str): the map.
        goals (sequence of Tensor): ``goals[c]`` is the ``[n, 2]`` goals used in cycle ``c``.
        cycles (sequence of int): the cycles to draw.

    Keyword Args:
        labels (sequence of str, optional): panel titles; default ``"cycle c"``.
        goal_labels (sequence of Tensor, optional): ``goal_labels[c]`` is the ``[n]`` integer label of each goal
            of cycle ``c`` (GoalGAN's :data:`~dcg.proposers.TOO_HARD`, ``INTERMEDIATE``, ``MASTERED``), drawn in
            :data:`GOAL_LABEL_COLORS` with a legend.
        label_names (sequence of str): the legend's names of the labels.

    Returns:
        the figure.

    Examples:
        >>> import torch
        >>> from dcg.analysis.plotting import plot_goal_snapshots
        >>> goals = [torch.rand(5, 2), torch.rand(5, 2)]
        >>> fig = plot_goal_snapshots("crossgrid", goals, [0, 1], goal_labels=[torch.tensor([0, 1, 2, 1, 0])] * 2)
        >>> [ax.get_title() for ax in fig.axes]
        ['cycle 1', 'cycle 2']
    """
    cols = min(len(cycles), 5)
    rows = (len(cycles) + cols - 1) // cols
    fig = Figure(figsize=(3 * cols, 3 * rows))
    axes = fig.subplots(rows, cols, squeeze=False).reshape(-1)
    for i, ax in enumerate(axes):
        if i >= len(cycles):
            ax.set_axis_off()
            continue
        c = cycles[i]
        colors = None
        if goal_labels is not None:
            colors = [GOAL_LABEL_COLORS[int(k)] for k in goal_labels[c].tolist()]
        draw_layout(layout, ax, points=goals[c], point_colors=colors, title=labels[i] if labels else f"cycle {c + 1}")
    if goal_labels is not None:
        handles = [
            Line2D([], [], marker="o", ls="", color=color, label=name)
            for color, name in zip(GOAL_LABEL_COLORS, label_names, strict=False)
        ]
        fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False)
        fig.tight_layout(rect=(0, 0.06, 1, 1))
    else:
        fig.tight_layout()
    return fig


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Draw dcg's grid layouts as PNG files.")
    parser.add_argument("--out", default="docs", help="output folder (default: docs)")
    parser.add_argument("layouts", nargs="*", default=sorted(LAYOUTS), help="layout names (default: all)")
    args = parser.parse_args(argv)
    for name in args.layouts:
        print(save_layout_png(name, Path(args.out) / f"{get_layout(name).name}.png"))


if __name__ == "__main__":
    main()
