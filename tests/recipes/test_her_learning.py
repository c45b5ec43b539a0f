"""Long learning check of recipes/her.py (not in CI: `make test-slow`)."""

import csv
import importlib.util
from pathlib import Path

import pytest

RECIPES = Path(__file__).resolve().parents[2] / "recipes"


@pytest.mark.slow
def test_her_uniform_learns_crossgrid(tmp_path):
    """HER with uniform goals on the grid settings covers a good part of CrossGrid within 45,000 env steps.

    About 1.5 minutes on one core. With baselines' defaults (recipes/configs/her.yaml) coverage stays below 0.2 at
    this budget (docs/results.md, "Choosing the grid settings").
    """
    spec = importlib.util.spec_from_file_location("recipe_her", RECIPES / "her.py")
    her = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(her)
    out = tmp_path / "run"
    her.main(
        [
            f"config={RECIPES / 'configs' / 'her_grid.yaml'}",
            "goals=uniform",
            "cycles=30",
            "seed=0",
            f"out={out}",
            "progress=false",
        ]
    )
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    first, last = float(rows[0]["coverage_space"]), float(rows[-1]["coverage_space"])
    assert last > 0.3 and last > first + 0.15, (first, last)
