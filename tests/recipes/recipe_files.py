"""Helpers of the recipe tests: load a recipe script as a module, read a run's metrics."""

import csv
import importlib.util
from pathlib import Path
from types import ModuleType

RECIPES = Path(__file__).resolve().parents[2] / "recipes"


def load(name: str) -> ModuleType:
    """``recipes/<name>.py`` as a module (recipes are scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(f"recipe_{name}", RECIPES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def metrics(out: Path) -> list[dict]:
    """The rows of a run's ``metrics.csv``."""
    return list(csv.DictReader((out / "metrics.csv").open()))
