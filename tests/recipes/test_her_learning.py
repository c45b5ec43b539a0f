"""Long learning check of recipes/her.py (not in CI: `make test-slow`)."""

import pytest

from tests.recipes.recipe_files import RECIPES, load, metrics


@pytest.mark.slow
def test_her_uniform_learns_crossgrid(tmp_path):
    """HER with uniform goals on the grid settings covers more of CrossGrid after 45,000 env steps than at the start,
    and more than the same seeds without hindsight relabelling (``relabel.k=0``): the relabelling is what learns.

    Three seeds (about 3 to 4 minutes on one core): a single seed's coverage at this budget ranges from 0.1 to 0.65
    (seeds 0-2 reached 0.25, 0.44 and 0.25 from about 0.14), so one seed at a threshold is a coin toss.
    With baselines' defaults (recipes/configs/her.yaml) coverage stays below 0.2 at this budget
    (docs/studies/grid-settings.md).
    """
    first, last = _coverages(tmp_path / "her")
    mean_first, mean_last = sum(first) / 3, sum(last) / 3
    assert mean_last > mean_first + 0.1 and max(last) > 0.3, (first, last)
    # the control: the same seeds without relabelling (k=0) must do worse; with it switched off the coverage went
    # from 0.15 to 0.27 (best 0.44), which passed the thresholds above on their own
    _, control = _coverages(tmp_path / "no_relabelling", "relabel.k=0")
    assert mean_last > sum(control) / 3 + 0.1 and max(last) > max(control), (last, control)


def _coverages(root, *overrides: str) -> tuple[list[float], list[float]]:
    """The first and last whole-space coverage of HER with uniform goals, seeds 0-2, 30 cycles of the grid settings."""
    first, last = [], []
    for seed in range(3):
        out = root / f"run{seed}"
        load("her").main(
            [
                f"config={RECIPES / 'configs' / 'her_grid.yaml'}",
                "goals=uniform_feasible",
                "cycles=30",
                f"seed={seed}",
                f"out={out}",
                "progress=false",
                *overrides,
            ]
        )
        rows = metrics(out)
        first.append(float(rows[0]["coverage_space"]))
        last.append(float(rows[-1]["coverage_space"]))
    return first, last
