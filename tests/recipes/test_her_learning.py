"""Long learning check of recipes/her.py (not in CI: `make test-slow`)."""

import pytest

from tests.recipes.recipe_files import RECIPES, load, metrics


@pytest.mark.slow
def test_her_uniform_learns_crossgrid(tmp_path):
    """HER with uniform goals on the grid settings covers a good part of CrossGrid within 45,000 env steps.

    About 1.5 minutes on one core. With baselines' defaults (recipes/configs/her.yaml) coverage stays below 0.2 at
    this budget (docs/results.md, "Choosing the grid settings").
    """
    out = tmp_path / "run"
    load("her").main(
        [
            f"config={RECIPES / 'configs' / 'her_grid.yaml'}",
            "goals=uniform",
            "cycles=30",
            "seed=0",
            f"out={out}",
            "progress=false",
        ]
    )
    rows = metrics(out)
    first, last = float(rows[0]["coverage_space"]), float(rows[-1]["coverage_space"])
    assert last > 0.3 and last > first + 0.15, (first, last)
