"""The plots draw the data they are given: the coverage curves' mean and 95 % band, each seed's curve where seeds
are few, and every goal of a goal snapshot in its label's colour (checked on the drawn artists, not the file)."""

import numpy as np
import torch
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from scipy import stats

from dcg.analysis.plotting import GOAL_LABEL_COLORS, plot_curves, plot_goal_snapshots


def test_the_curves_are_the_mean_and_its_95_percent_band_clipped_to_the_axis():
    x = torch.arange(5.0)
    y = torch.tensor([[0.0, 0.2, 0.5, 0.9, 1.0], [0.1, 0.3, 0.4, 1.0, 1.0], [0.0, 0.1, 0.6, 0.8, 1.0]])
    y = torch.cat([y, y + 0.05, y - 0.05]).clamp(0, 1)  # 9 seeds: a band
    ax = plot_curves({"m": (x, y)}, Figure().subplots())
    mean = y.double().mean(0).numpy()
    np.testing.assert_allclose(ax.lines[0].get_ydata(), mean)
    half = stats.t.ppf(0.975, len(y) - 1) * y.double().std(0).numpy() / np.sqrt(len(y))
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    np.testing.assert_allclose(band.min(), max(0.0, (mean - half).min()), atol=1e-6)
    np.testing.assert_allclose(band.max(), min(1.0, (mean + half).max()), atol=1e-6)


def test_few_seeds_are_drawn_one_curve_each():
    x, y = torch.arange(3.0), torch.tensor([[0.0, 0.5, 1.0], [0.2, 0.2, 0.4]])
    ax = plot_curves({"m": (x, y)}, Figure().subplots())
    np.testing.assert_allclose(ax.lines[0].get_ydata(), [0.1, 0.35, 0.7])
    for line, seed in zip(ax.lines[1:], y, strict=True):
        np.testing.assert_allclose(line.get_ydata(), seed.numpy())


def test_goal_snapshots_draw_every_goal_in_its_labels_colour():
    goals = [torch.tensor([[0.1, 0.2], [0.5, -0.5], [0.9, 0.0]]), torch.tensor([[-0.3, 0.4], [0.2, 0.2], [0.0, 0.9]])]
    labels = [torch.tensor([0, 1, 2]), torch.tensor([2, 2, 1])]
    fig = plot_goal_snapshots("crossgrid", goals, [0, 1], goal_labels=labels)
    for ax, g, lab in zip(fig.axes, goals, labels, strict=True):
        points = max(ax.collections, key=lambda c: len(c.get_offsets()))
        np.testing.assert_allclose(points.get_offsets(), g.numpy())
        colours = points.get_facecolors()
        expected = [to_rgba(GOAL_LABEL_COLORS[int(k)]) for k in lab]
        np.testing.assert_allclose(colours[:, :3], np.array(expected)[:, :3])
