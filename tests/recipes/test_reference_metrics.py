"""The recipes repeat, column for column, the metrics they wrote before they were split into functions.

The reference files under ``tests/recipes/data/`` are the ``metrics.csv`` of two runs made from commit ab61f57,
with the tiny settings of ``tests/recipes/test_her_recipe.py`` and ``tests/recipes/test_goalgan_recipe.py``
(their ``TINY`` lists)::

    python recipes/her.py goals=directed env=crossgrid cycles=3 seed=3 out=<dir> <her TINY>
        -> her_directed_crossgrid_s3.csv
    python recipes/goalgan.py method=directed_goalgan env=crossgrid iterations=2 seed=3 out=<dir> <goalgan TINY>
        -> goalgan_directed_goalgan_crossgrid_s3.csv

Every column but the times (``wall_s``, ``time_*``) must come out the same, as text: the same random draws in the
same order give the same floats.
"""

import csv
from pathlib import Path

import pytest

from tests.recipes import test_goalgan_recipe, test_her_recipe
from tests.recipes.recipe_files import load, metrics

DATA = Path(__file__).parent / "data"
RUNS = {
    "her": (
        ["goals=directed", "env=crossgrid", "cycles=3", "seed=3", *test_her_recipe.TINY],
        "her_directed_crossgrid_s3.csv",
    ),
    "goalgan": (
        ["method=directed_goalgan", "env=crossgrid", "iterations=2", "seed=3", *test_goalgan_recipe.TINY],
        "goalgan_directed_goalgan_crossgrid_s3.csv",
    ),
}


def _untimed(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "wall_s" and not k.startswith("time_")} for row in rows]


@pytest.mark.parametrize("recipe", sorted(RUNS))
def test_recipe_repeats_its_reference_metrics(tmp_path, recipe):
    args, reference = RUNS[recipe]
    out = tmp_path / recipe
    load(recipe).main([*args, f"out={out}"])
    with (DATA / reference).open() as f:
        expected = list(csv.DictReader(f))
    got = metrics(out)
    assert list(got[0]) == list(expected[0])  # the same columns, in the same order
    assert _untimed(got) == _untimed(expected)
