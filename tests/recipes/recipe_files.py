"""Helpers of the recipe tests: load a recipe script as a module, the recipes' schemas, read a run's metrics."""

import csv
import importlib
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

RECIPES = Path(__file__).resolve().parents[2] / "recipes"


def _recipes_on_path() -> None:
    if str(RECIPES) not in sys.path:  # as when a script runs: its folder first, for recipe_schemas
        sys.path.insert(0, str(RECIPES))


def load(name: str) -> ModuleType:
    """``recipes/<name>.py`` as a module (recipes are scripts, not a package)."""
    _recipes_on_path()
    spec = importlib.util.spec_from_file_location(f"recipe_{name}", RECIPES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def schemas() -> ModuleType:
    """``recipes/recipe_schemas.py``, the very module the recipes import as ``recipe_schemas``."""
    _recipes_on_path()
    return importlib.import_module("recipe_schemas")


def metrics(out: Path) -> list[dict]:
    """The rows of a run's ``metrics.csv``."""
    return list(csv.DictReader((out / "metrics.csv").open()))
