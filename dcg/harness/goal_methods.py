"""The goal methods the recipes run, in one registry: their names, which recipe runs each, and what each needs.

``recipes/her.py`` takes one as its ``goals`` entry and ``recipes/goalgan.py`` as its ``method`` entry; the recipes'
config schemas (``recipes/recipe_schemas.py``), the proposers each recipe builds and the plot scripts' orders all read
:data:`GOAL_METHODS`, so that a method added here is added everywhere, and a recipe that lacks a builder for one of
its methods fails at import.

The registry's order is the order of the choices in a config error (``goals='nope': expected one of ('targets',
'l2', ...)``); :func:`plot_order` puts the directed methods (the thesis's) first.

Examples:
    >>> from dcg.harness.goal_methods import GOAL_METHODS, goal_methods, plot_order
    >>> goal_methods("goalgan")
    ('targets', 'goalgan', 'directed_goalgan', 'uniform_box', 'uniform_feasible', 'uniform')
    >>> plot_order("her")[:4]
    ('directed', 'directed_prio', 'targets', 'l2')
    >>> GOAL_METHODS["mega"].reads_start_states, GOAL_METHODS["directed"].title
    (True, 'Directed HER')
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

__all__ = ["GOAL_METHODS", "RECIPES", "UNIFORM_GOALS", "GoalMethod", "goal_methods", "plot_order"]

RECIPES = ("her", "goalgan")
"""The recipes that take a goal method: ``recipes/her.py`` (DDPG + HER) and ``recipes/goalgan.py`` (PPO)."""

UNIFORM_GOALS = ("uniform_box", "uniform_feasible", "uniform")
"""The kinds of uniform goals :meth:`dcg.harness.tasks.Task.uniform_proposer` makes."""


@dataclass(frozen=True)
class GoalMethod:
    """One goal method: a curriculum, or a fixed choice of goals, as the recipes name it.

    Args:
        name (str): the name in configs, run folders (``<env>_<name>_s<seed>``) and tables.
        title (str): the name in the thesis and in dcg's docs.
        recipes (tuple of str): the recipes that run it, out of :data:`RECIPES`.

    Keyword Args:
        directed (bool): the goals are rated by the target discriminator (the thesis's methods). Default ``False``.
        reads_start_states (bool): it chooses goals from the start states at reset (``propose_at_reset``), which
            ``collector=multisync`` keeps in its worker processes. Default ``False``.
        needs_grid (bool): it runs on the grid envs only. Default ``False``.
    """

    name: str
    title: str
    recipes: tuple[str, ...]
    directed: bool = False
    reads_start_states: bool = False
    needs_grid: bool = False

    def __post_init__(self) -> None:
        unknown = set(self.recipes) - set(RECIPES)
        if not self.recipes or unknown:
            raise ValueError(f"{self.name}: recipes must be a non-empty subset of {RECIPES}, got {self.recipes}.")


_BOTH = ("her", "goalgan")
_METHODS = (
    GoalMethod("targets", "HER Targets (PPO: the training targets)", _BOTH),
    GoalMethod("l2", "HER L2", ("her",)),
    GoalMethod("directed", "Directed HER", ("her",), directed=True),
    GoalMethod("directed_prio", "Directed HER Prio", ("her",), directed=True),
    GoalMethod("goalgan", "GoalGAN", ("goalgan",), needs_grid=True),
    GoalMethod("directed_goalgan", "Directed GoalGAN", ("goalgan",), directed=True, needs_grid=True),
    GoalMethod("uniform_box", "HER Uniform over the goal box", _BOTH),
    GoalMethod("uniform_feasible", "HER Uniform over the feasible goals", _BOTH, needs_grid=True),
    GoalMethod("uniform", "HER Uniform (gymnasium ids)", _BOTH),
    GoalMethod("env", "HER with the env's own goals", ("her",)),
    GoalMethod("mega", "MEGA (Pitis et al. 2020)", ("her",), reads_start_states=True),
    GoalMethod("omega", "OMEGA (Pitis et al. 2020)", ("her",), reads_start_states=True),
    GoalMethod("vds", "VDS (Zhang et al. 2020)", ("her",), reads_start_states=True),
    GoalMethod("currot", "CURROT (Klink et al. 2022)", ("her",)),
)

GOAL_METHODS: Mapping[str, GoalMethod] = MappingProxyType({method.name: method for method in _METHODS})
"""Every goal method by name, in the registry's order (read only)."""


def _check_recipe(recipe: str) -> None:
    if recipe not in RECIPES:
        raise ValueError(f"recipe must be one of {RECIPES}, got {recipe!r}.")


def goal_methods(recipe: str) -> tuple[str, ...]:
    """The names of the goal methods ``recipe`` runs, in the registry's order (its config's choices).

    Args:
        recipe (str): ``"her"`` or ``"goalgan"``.

    Returns:
        the names.

    Raises:
        ValueError: for another recipe.
    """
    _check_recipe(recipe)
    return tuple(name for name, method in GOAL_METHODS.items() if recipe in method.recipes)


def plot_order(recipe: str) -> tuple[str, ...]:
    """The order in which the plot scripts list ``recipe``'s methods: the directed ones first, then the others.

    Each keeps the registry's order within its group; the order fixes each method's colour in a figure.

    Args:
        recipe (str): ``"her"`` or ``"goalgan"``.

    Returns:
        the names.
    """
    names = goal_methods(recipe)
    return tuple(n for n in names if GOAL_METHODS[n].directed) + tuple(n for n in names if not GOAL_METHODS[n].directed)
