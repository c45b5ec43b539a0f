"""A recipe script loaded as a module, so that a benchmark times the recipe's own functions instead of a copy."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

RECIPES = Path(__file__).resolve().parents[1] / "recipes"


def load_recipe(name: str) -> ModuleType:
    """``recipes/<name>.py`` as a module named ``recipe_<name>`` (recipes are scripts, not a package)."""
    if str(RECIPES) not in sys.path:  # as when the script runs: its folder first, for recipe_schemas
        sys.path.insert(0, str(RECIPES))
    spec = importlib.util.spec_from_file_location(f"recipe_{name}", RECIPES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
