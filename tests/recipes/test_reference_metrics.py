"""The recipes repeat, column for column, the metrics they wrote before they were split into functions.

The reference files under ``tests/recipes/data/`` are the ``metrics.csv`` of two runs made from commit ab61f57,
with the tiny settings of ``tests/recipes/test_her_recipe.py`` and ``tests/recipes/test_goalgan_recipe.py``
(their ``TINY`` lists)::

    python recipes/her.py goals=directed env=crossgrid cycles=3 seed=3 out=<dir> <her TINY>
        -> her_directed_crossgrid_s3.csv
    python recipes/goalgan.py method=directed_goalgan env=crossgrid iterations=2 seed=3 out=<dir> <goalgan TINY>
        -> goalgan_directed_goalgan_crossgrid_s3.csv

Every column but the times (``wall_s``, ``time_*``) must come out the same: the counts (cycles, steps, updates, goal
buffer sizes) and the coverages and success rates (shares of a fixed number of goals) as text, the losses and
accuracies to float32 rounding (relative 1e-5, absolute 1e-6). The same random draws in the same order give the same
floats on one CPU, but not across CPUs: on an AMD EPYC other than the CPU that wrote the reference files, the losses
differed from them by 1e-7 relative (the last bits of a float32; matrix products take other kernels on another
instruction set) while every count, coverage and success rate was the same.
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


ROUNDED = ("loss", "gan_loss", "disc_accuracy")
"""The columns of learned quantities, compared to float32 rounding; every other untimed column is compared as text."""


def _untimed(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "wall_s" and not k.startswith("time_")} for row in rows]


def _comparable(rows: list[dict], approx: bool = False) -> list[dict]:
    """``rows`` untimed, each learned quantity as a float (or its ``pytest.approx``); empty cells stay text."""

    def value(key: str, text: str):
        if not key.startswith(ROUNDED) or not text:
            return text
        return pytest.approx(float(text), rel=1e-5, abs=1e-6) if approx else float(text)

    return [{k: value(k, v) for k, v in row.items()} for row in _untimed(rows)]


@pytest.mark.parametrize("recipe", sorted(RUNS))
def test_recipe_repeats_its_reference_metrics(tmp_path, recipe):
    args, reference = RUNS[recipe]
    out = tmp_path / recipe
    load(recipe).main([*args, f"out={out}"])
    with (DATA / reference).open() as f:
        expected = list(csv.DictReader(f))
    got = metrics(out)
    assert list(got[0]) == list(expected[0])  # the same columns, in the same order
    assert _comparable(got) == _comparable(expected, approx=True)
