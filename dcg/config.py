"""Recipe configuration: YAML files with a ``base:`` chain, overridden by ``key=value`` command-line arguments, and
checked against the recipe's schema before anything is written.

A recipe reads its defaults from a YAML file (``config=<file>`` picks another one), then applies ``key=value``
overrides; dotted keys reach into a nested entry (``discriminator.steps=50``) and values are parsed as YAML
(``hidden=[64,64]``, ``eps=0.5``). ``resume=<run dir>`` reloads the ``config.yaml`` that the run wrote, with the other
overrides on top (to extend a run: ``resume=<dir> cycles=80``); the run goes on in ``<dir>``, wherever it was first
written (a moved or copied run folder is the same run).

Each recipe's entries are described by a :class:`Schema`, a table of entry -> :class:`Entry` (type, range, choices,
files that must exist) plus the rules that tie entries together: :data:`HER_SCHEMA` (``recipes/her.py``) and
:data:`GOALGAN_SCHEMA` (``recipes/goalgan.py``). :func:`load_config` checks the whole config with it, and a bad
value ends in a :class:`ConfigError`: one line naming the entry, the value and what was expected.
:func:`run_main`, the recipes' entry point, turns it into that line on stderr and exit code 2, without a traceback.
"""

from __future__ import annotations

import importlib
import logging
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium
import torch
import yaml

from dcg.checkpoint import CheckpointError, checkpoint_folders
from dcg.envs import LAYOUTS
from dcg.envs.registry import ensure_registered
from dcg.samplers.strategies import STRATEGIES
from dcg.tasks import UNIFORM_GOALS

__all__ = [
    "GOALGAN_METHODS",
    "GOALGAN_SCHEMA",
    "HER_GOALS",
    "HER_SCHEMA",
    "AnyOf",
    "Bool",
    "Choice",
    "Commit",
    "ConfigError",
    "Device",
    "Entry",
    "EnvName",
    "File",
    "Float",
    "Folder",
    "Int",
    "Ints",
    "Kwargs",
    "Schema",
    "load_config",
    "read_config",
    "run_main",
]

logger = logging.getLogger(__name__)

_UNSET = object()


class ConfigError(SystemExit):
    """A bad command-line argument or config entry; ``str(error)`` is the one-line message.

    A :class:`SystemExit`, so that a recipe stops with the message even outside :func:`run_main` (which prints it
    and exits with code 2).
    """

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def _show(value: Any) -> str:
    """A value as it would be written on the command line (YAML)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value)


# -- the entries' kinds --------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class Entry:
    """One config entry's kind: what :meth:`problem` accepts, and how :meth:`expected` says it.

    Keyword Args:
        optional (bool): ``null`` (``None``) is accepted too. Default ``False``.
        legacy: the value a resumed run gets when its ``config.yaml`` predates the entry (default: the recipe's
            default config's).
    """

    optional: bool = False
    legacy: Any = field(default=_UNSET, compare=False)

    def expected(self) -> str:
        """What the entry takes, in words (``"an int >= 1"``)."""
        raise NotImplementedError

    def problem(self, value: Any) -> str | None:
        """``None`` if ``value`` is fine, else a sentence on what is wrong (``""``: only that it is not expected)."""
        if value is None and self.optional:
            return None
        return None if self._accepts(value) else ""

    def _accepts(self, value: Any) -> bool:
        raise NotImplementedError

    def _or_null(self, text: str) -> str:
        return f"{text} or null" if self.optional else text


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass(frozen=True)
class Int(Entry):
    """An int, ``low <= value <= high`` (either bound may be left out).

    Examples:
        >>> from dcg.config import Int
        >>> Int(low=1).expected(), Int(low=1).problem(0), Int(low=1).problem(3)
        ('an int >= 1', '', None)
    """

    low: int | None = None
    high: int | None = None

    def expected(self) -> str:
        if self.low is not None and self.high is not None:
            return self._or_null(f"an int in [{self.low}, {self.high}]")
        if self.low is not None or self.high is not None:
            return self._or_null(f"an int >= {self.low}" if self.high is None else f"an int <= {self.high}")
        return self._or_null("an int")

    def _accepts(self, value: Any) -> bool:
        return _is_int(value) and (self.low is None or value >= self.low) and (self.high is None or value <= self.high)


@dataclass(frozen=True)
class Float(Entry):
    """A finite number (an int is fine) between ``low`` and ``high``, each bound included unless ``*_open``.

    Examples:
        >>> from dcg.config import Float
        >>> Float(low=0, high=1).expected(), Float(low=0, low_open=True).expected(), Float(low=0, high=1).problem(1.5)
        ('a number in [0, 1]', 'a number > 0', '')
    """

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def expected(self) -> str:
        if self.low is not None and self.high is not None:
            left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
            return self._or_null(f"a number in {left}{self.low}, {self.high}{right}")
        if self.low is not None:
            return self._or_null(f"a number {'>' if self.low_open else '>='} {self.low}")
        if self.high is not None:
            return self._or_null(f"a number {'<' if self.high_open else '<='} {self.high}")
        return self._or_null("a finite number")

    def _accepts(self, value: Any) -> bool:
        if not _is_number(value) or not math.isfinite(value):
            return False
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return self.high is None or not (value >= self.high if self.high_open else value > self.high)


@dataclass(frozen=True)
class Bool(Entry):
    """``true`` or ``false``."""

    def expected(self) -> str:
        return self._or_null("true or false")

    def _accepts(self, value: Any) -> bool:
        return isinstance(value, bool)


@dataclass(frozen=True)
class Choice(Entry):
    """One of ``choices``.

    Examples:
        >>> from dcg.config import Choice
        >>> Choice(("relu", "tanh")).expected()
        "one of ('relu', 'tanh')"
    """

    choices: tuple = ()

    def expected(self) -> str:
        return self._or_null(f"one of {tuple(self.choices)}")

    def _accepts(self, value: Any) -> bool:
        return isinstance(value, (str, int, float)) and not isinstance(value, bool) and value in self.choices


@dataclass(frozen=True)
class Ints(Entry):
    """A list of ints, each ``>= low`` (layer sizes: ``[64, 64]``)."""

    low: int = 1

    def expected(self) -> str:
        return self._or_null(f"a list of ints >= {self.low}")

    def _accepts(self, value: Any) -> bool:
        return isinstance(value, (list, tuple)) and all(_is_int(v) and v >= self.low for v in value)


@dataclass(frozen=True)
class Kwargs(Entry):
    """A mapping of names to values (keyword arguments: ``{goal_distribution: uniform}``)."""

    def expected(self) -> str:
        return self._or_null("a mapping of names to values")

    def _accepts(self, value: Any) -> bool:
        return isinstance(value, dict) and all(isinstance(k, str) for k in value)


@dataclass(frozen=True)
class File(Entry):
    """The path of an existing file."""

    def expected(self) -> str:
        return self._or_null("the path of an existing file")

    def problem(self, value: Any) -> str | None:
        if value is None and self.optional:
            return None
        if not isinstance(value, str) or not value:
            return ""
        if not Path(value).is_file():
            return "a folder, not a file" if Path(value).is_dir() else "no such file"
        return None


@dataclass(frozen=True)
class Folder(Entry):
    """A folder path (made if missing); an existing file there is refused."""

    def expected(self) -> str:
        return self._or_null("a folder path (quote a name made of digits: '2024')")

    def problem(self, value: Any) -> str | None:
        if value is None and self.optional:
            return None
        if not isinstance(value, str) or not value:
            return ""
        return "it is a file" if Path(value).is_file() else None


@dataclass(frozen=True)
class Commit(Entry):
    """A git commit id: 40 hexadecimal digits (what ``git rev-parse HEAD`` prints).

    Examples:
        >>> from dcg.config import Commit
        >>> Commit(optional=True).problem("0" * 40) is None, Commit().problem("main")
        (True, '')
    """

    def expected(self) -> str:
        return self._or_null("a commit id of 40 hexadecimal digits")

    def _accepts(self, value: Any) -> bool:
        return isinstance(value, str) and len(value) == 40 and all(c in "0123456789abcdef" for c in value)


@dataclass(frozen=True)
class Device(Entry):
    """A torch device name, ``cpu``, ``cuda`` or ``cuda:<index>``, that this machine has.

    ``cuda`` is refused (with the reason) where ``torch.cuda.is_available()`` is false, and ``cuda:<index>`` where
    there is no GPU of that index: before anything is written.

    Examples:
        >>> from dcg.config import Device
        >>> Device().expected(), Device().problem("cpu"), Device().problem("tpu")
        ("'cpu', 'cuda' or 'cuda:<index>'", None, '')
    """

    def expected(self) -> str:
        return self._or_null("'cpu', 'cuda' or 'cuda:<index>'")

    def problem(self, value: Any) -> str | None:
        if value is None and self.optional:
            return None
        if not isinstance(value, str):
            return ""
        kind, _, index = value.partition(":")
        if value == "cpu":
            return None
        if kind != "cuda" or (index and not index.isdigit()):
            return ""
        if not torch.cuda.is_available():
            return "CUDA is not available here (torch.cuda.is_available() is False)"
        if index and int(index) >= torch.cuda.device_count():
            return f"this machine has {torch.cuda.device_count()} CUDA device(s)"
        return None


def _gymnasium_problem(name: str) -> str | None:
    """Why ``name`` is not a registered gymnasium id (``None`` if it is), once dcg's and gymnasium-robotics' ids are
    registered (:func:`dcg.envs.registry.ensure_registered`)."""
    module, _, env_id = name.rpartition(":")
    if module:  # gymnasium.make's "module:Env-v0": importing the module registers the id
        try:
            importlib.import_module(module)
        except ImportError as error:
            return f"its module {module!r} cannot be imported: {error}"
    try:
        ensure_registered(env_id)
    except gymnasium.error.Error as error:
        return f"no gymnasium id {env_id!r} is registered: {error}"
    except (ImportError, OSError) as error:  # gymnasium-robotics installed, but it (or MuJoCo) fails to import
        return f"{env_id!r} is not registered, and importing gymnasium_robotics to look for it failed: {error}"
    return None


@dataclass(frozen=True)
class EnvName(Entry):
    """A grid (``crossgrid``, ``mazegrid``) or a registered gymnasium id.

    Examples:
        >>> from dcg.config import EnvName
        >>> EnvName().problem("crossgrid"), EnvName().problem("dcg/MazeGrid-v0")
        (None, None)
        >>> EnvName().problem("nowhere")
        "no gymnasium id 'nowhere' is registered: Environment `nowhere` doesn't exist."
    """

    def expected(self) -> str:
        return f"one of {tuple(sorted(LAYOUTS))} or a registered gymnasium id"

    def problem(self, value: Any) -> str | None:
        if not isinstance(value, str) or not value:
            return ""
        return None if value in LAYOUTS else _gymnasium_problem(value)


@dataclass(frozen=True)
class AnyOf(Entry):
    """A value that one of ``entries`` accepts (``AnyOf((Choice(("learned",)), Float(low=0, low_open=True)))``).

    Examples:
        >>> from dcg.config import AnyOf, Choice, Float
        >>> scale = AnyOf((Choice(("learned",)), Float(low=0, low_open=True)))
        >>> scale.expected(), scale.problem("learned"), scale.problem(0.5), scale.problem(-1)
        ("one of ('learned',) or a number > 0", None, None, '')
    """

    entries: tuple[Entry, ...] = ()

    def expected(self) -> str:
        return self._or_null(" or ".join(entry.expected() for entry in self.entries))

    def _accepts(self, value: Any) -> bool:
        return any(entry.problem(value) is None for entry in self.entries)


# -- the schema -----------------------------------------------------------------------------------------------------
Rule = Callable[[Mapping[str, Any]], "str | None"]
"""A check across entries: ``rule(cfg)`` returns ``None`` or the error message (naming the entries)."""


class Schema:
    """A recipe's config entries and the rules between them.

    Args:
        entries (dict): entry name -> :class:`Entry`, or -> a dict of the same for a nested entry
            (``{"relabel": {"strategy": Choice(...), "k": Int(low=0)}}``).
        rules (sequence of callable, optional): ``rule(cfg) -> None or message``, run once every entry is fine.

    Examples:
        >>> from dcg.config import ConfigError, Float, Int, Schema
        >>> schema = Schema({"cycles": Int(low=1), "net": {"lr": Float(low=0, low_open=True)}})
        >>> schema.check({"cycles": 3, "net": {"lr": 0.1}})
        >>> try:
        ...     schema.check({"cycles": -1, "net": {"lr": 0.1}})
        ... except ConfigError as error:
        ...     print(error)
        cycles=-1: expected an int >= 1
        >>> sorted(schema.flat())
        ['cycles', 'net.lr']
    """

    def __init__(self, entries: Mapping[str, Entry | Mapping[str, Entry]], rules: Sequence[Rule] = ()) -> None:
        self.entries = dict(entries)
        self.rules = tuple(rules)

    def flat(self) -> dict[str, Entry]:
        """Every entry by its dotted name (``"relabel.k"``)."""
        out = {}
        for name, entry in self.entries.items():
            if isinstance(entry, Mapping):
                out.update({f"{name}.{sub}": e for sub, e in entry.items()})
            else:
                out[name] = entry
        return out

    def check(self, cfg: Mapping[str, Any]) -> None:
        """Checks every entry of ``cfg`` that the schema has, then the rules.

        Raises:
            ConfigError: for the first entry that is missing or bad, or the first rule broken.
        """
        for name, entry in self.entries.items():
            if name not in cfg:
                raise ConfigError(f"config entry {name!r} is missing")
            value = cfg[name]
            if isinstance(entry, Mapping):
                if not isinstance(value, dict):
                    raise ConfigError(f"{name}={_show(value)}: expected a mapping with {sorted(entry)}")
                unknown, missing = sorted(set(value) - set(entry)), sorted(set(entry) - set(value))
                if unknown or missing:
                    raise ConfigError(
                        f"{name}={_show(value)}: expected a mapping with {sorted(entry)}"
                        + (f"; unknown: {unknown}" if unknown else "")
                        + (f"; missing: {missing}" if missing else "")
                    )
                for sub, sub_entry in entry.items():
                    _check_entry(f"{name}.{sub}", sub_entry, value[sub])
            else:
                _check_entry(name, entry, value)
        for rule in self.rules:
            message = rule(cfg)
            if message:
                raise ConfigError(message)

    def fill_missing(self, cfg: dict[str, Any], defaults: Mapping[str, Any]) -> list[str]:
        """Adds the entries a resumed run's config lacks (its ``config.yaml`` predates them), nested ones too: each
        entry's ``legacy`` value, else the default config's. Returns their (dotted) names."""
        added = []
        for name, entry in self.entries.items():
            if isinstance(entry, Mapping):
                if isinstance(cfg.get(name), dict) and isinstance(defaults.get(name), dict):
                    for sub, sub_entry in entry.items():
                        if sub not in cfg[name] and _fill(cfg[name], sub, sub_entry, defaults[name]):
                            added.append(f"{name}.{sub}")
            elif name not in cfg and _fill(cfg, name, entry, defaults):
                added.append(name)
        return added


def _fill(cfg: dict[str, Any], name: str, entry: Entry, defaults: Mapping[str, Any]) -> bool:
    if entry.legacy is not _UNSET:
        cfg[name] = entry.legacy
    elif name in defaults:
        cfg[name] = defaults[name]
    else:
        return False
    return True


def _check_entry(name: str, entry: Entry, value: Any) -> None:
    problem = entry.problem(value)
    if problem is not None:
        raise ConfigError(f"{name}={_show(value)}: expected {entry.expected()}" + (f" ({problem})" if problem else ""))


# -- the recipes' schemas -------------------------------------------------------------------------------------------
HER_GOALS = ("targets", "l2", "directed", "directed_prio", *UNIFORM_GOALS, "env", "mega", "omega", "vds", "currot")
"""``recipes/her.py``'s initial-goal proposers (the ``goals`` entry; ``recipes/her.py``'s ``GOALS``)."""

GOALGAN_METHODS = ("goalgan", "directed_goalgan", "targets", *UNIFORM_GOALS)
"""``recipes/goalgan.py``'s goal proposers (the ``method`` entry)."""

_POSITIVE = Float(low=0, low_open=True)
_NON_NEGATIVE = Float(low=0)
_FRACTION = Float(low=0, high=1)
_COUNT = Int(low=1)


def _is_grid(cfg: Mapping[str, Any]) -> bool:
    return cfg["env"] in LAYOUTS


def _needs_targets_file(cfg: Mapping[str, Any]) -> str | None:
    if not _is_grid(cfg) and not cfg["targets_file"] and cfg.get("goals") != "env":  # goals=env: the env's goals
        return f"env={cfg['env']} (a gymnasium id) needs targets_file=<torch file of [m, goal_dim] goals>"
    return None


def _uniform_fits_env(key: str) -> Rule:
    def rule(cfg: Mapping[str, Any]) -> str | None:
        if cfg[key] == "uniform" and _is_grid(cfg):
            return f"{key}=uniform is ambiguous on {cfg['env']}: use uniform_box or uniform_feasible"
        if cfg[key] == "uniform_feasible" and not _is_grid(cfg):
            return f"{key}=uniform_feasible needs a grid env, one of {sorted(LAYOUTS)}; got env={cfg['env']}"
        return None

    return rule


def _workers_divide_n_envs(cfg: Mapping[str, Any]) -> str | None:
    if not _is_grid(cfg) and cfg["workers"] > 1 and cfg["n_envs"] % cfg["workers"]:
        return f"n_envs={cfg['n_envs']} must be a multiple of workers={cfg['workers']}"
    return None


def _multisync_fits(cfg: Mapping[str, Any]) -> str | None:
    """``collector=multisync``: gymnasium ids, goals chosen without the start states, on the CPU."""
    if cfg["collector"] != "multisync":
        return None
    if _is_grid(cfg):
        return (
            f"collector=multisync needs a gymnasium id; env={cfg['env']} is a batched torch grid, fastest in one "
            "process (use collector=env)"
        )
    if cfg["goals"] in ("mega", "omega", "vds"):
        return (
            f"collector=multisync cannot run goals={cfg['goals']}: it chooses goals from the start states at reset, "
            "which exist only in the worker processes (use collector=env)"
        )
    if cfg["device"] != "cpu":
        return f"collector=multisync collects on the CPU; got device={cfg['device']} (use collector=env)"
    if cfg["random_steps"]:
        return (
            f"collector=multisync cannot run random_steps={cfg['random_steps']}: its workers explore with copies of "
            "the policy (use collector=env)"
        )
    return None


def _currot_updates_fit(cfg: Mapping[str, Any]) -> str | None:
    c = cfg["currot"]
    if c["episodes_per_update"] >= c["particles"]:
        return f"currot.episodes_per_update={c['episodes_per_update']} must be below currot.particles={c['particles']}"
    return None


def _gan_needs_a_grid(cfg: Mapping[str, Any]) -> str | None:
    if cfg["method"] in ("goalgan", "directed_goalgan") and not _is_grid(cfg):
        return f"method={cfg['method']} needs a grid env, one of {sorted(LAYOUTS)}; got {cfg['env']!r}"
    return None


def _r_min_below_r_max(cfg: Mapping[str, Any]) -> str | None:
    if cfg["r_min"] >= cfg["r_max"]:
        return f"r_min must be < r_max, got r_min={cfg['r_min']} and r_max={cfg['r_max']}"
    return None


def _enough_candidates(cfg: Mapping[str, Any]) -> str | None:
    if cfg["num_candidates"] is not None and cfg["num_candidates"] < cfg["goals_per_iteration"]:
        return (
            f"num_candidates={cfg['num_candidates']}: expected null or an int >= goals_per_iteration "
            f"({cfg['goals_per_iteration']})"
        )
    return None


_RUN = {  # evaluation, logging, checkpoints: the same in both recipes
    "eval_every": _COUNT,
    "n_eval_space": _COUNT,
    "n_eval_target": _COUNT,
    "eval_seed": Int(low=0),
    "checkpoint_every": _COUNT,
    "keep_checkpoints": Int(low=1, legacy=1),  # runs from before the entry kept one
    "wandb": Bool(),
    "wandb_mode": Choice(("offline", "online")),
    "progress": Bool(),
    "commit": Commit(optional=True, legacy=None),  # the code's commit, recorded (recipes/confirm.py)
}

HER_SCHEMA = Schema(
    {
        "env": EnvName(),
        "targets_file": File(optional=True),
        "horizon": Int(low=1, optional=True),
        "uniform_env_kwargs": Kwargs(optional=True),
        "env_kwargs": Kwargs(optional=True),
        "goals": Choice(HER_GOALS),
        "seed": Int(low=0),
        "out": Folder(optional=True),
        "n_envs": _COUNT,
        "workers": _COUNT,
        "collector": Choice(("env", "multisync"), legacy="env"),
        "device": Device(legacy="cpu"),
        "cycles": _COUNT,
        "updates": _COUNT,
        "batch_size": _COUNT,
        "buffer_size": _COUNT,
        "relabel": {"strategy": Choice(STRATEGIES), "k": Int(low=0)},
        "hidden": Ints(),
        "activation": Choice(("relu", "tanh")),
        "lr_actor": _POSITIVE,
        "lr_critic": _POSITIVE,
        "polyak": _FRACTION,
        "action_l2": _NON_NEGATIVE,
        "gamma": Float(low=0, high=1, high_open=True, optional=True),
        "clip_obs": _POSITIVE,
        "layer_norm": Bool(),
        "random_prob": _FRACTION,
        "noise_std": _NON_NEGATIVE,
        "random_steps": Int(low=0),
        "warm_up": Int(low=0),
        "eps": _FRACTION,
        "n_targets": _COUNT,
        "discriminator": {
            "hidden": Ints(),
            "lr": _POSITIVE,
            "steps": _COUNT,
            "pretrain_steps": _COUNT,
            "pretrain_rollouts": Int(low=0),
        },
        "mega": {"candidates": _COUNT, "kde_samples": _COUNT, "bandwidth": _POSITIVE, "initial_cutoff": Float()},
        "omega": {"beta": Float(), "desired_samples": _COUNT},
        "vds": {
            "candidates": _COUNT,
            "ensemble": Int(low=2),
            "lr": _POSITIVE,
            "steps": Int(low=0),
            "batch_size": _COUNT,
            "polyak": _FRACTION,
        },
        "currot": {"particles": Int(low=2), "perf_lb": _FRACTION, "epsilon": _POSITIVE, "episodes_per_update": _COUNT},
        **_RUN,
    },
    rules=(
        _needs_targets_file,
        _uniform_fits_env("goals"),
        _workers_divide_n_envs,
        _multisync_fits,
        _currot_updates_fit,
    ),
)
"""The entries of ``recipes/her.py`` (``recipes/configs/her*.yaml``)."""

GOALGAN_SCHEMA = Schema(
    {
        "env": EnvName(),
        "targets_file": File(optional=True),
        "method": Choice(GOALGAN_METHODS),
        "seed": Int(low=0),
        "out": Folder(optional=True),
        "iterations": _COUNT,
        "stop_on_plateau": Int(low=1, optional=True),
        "plateau_tolerance": _NON_NEGATIVE,
        "goals_per_iteration": _COUNT,
        "trials": _COUNT,
        "new_fraction": _FRACTION,
        "r_min": _FRACTION,
        "r_max": _FRACTION,
        "noise_std": _NON_NEGATIVE,
        "min_distance": _NON_NEGATIVE,
        "gan": {
            "iterations": _COUNT,
            "batch_size": _COUNT,
            "pretrain_iterations": _COUNT,
            "disc_slope": Float(low=0, high=1, high_open=True),
            "tanh_span": Float(low=0, high=1, low_open=True),
        },
        "pretrain_rollouts": Int(low=0),
        "pretrain_steps": _COUNT,
        "pretrain_policy": Choice(("random", "policy")),
        "store": Choice(("mastered", "intermediate")),
        "on_policy_states": Int(low=0),
        "eps": _FRACTION,
        "num_candidates": Int(low=1, optional=True),
        "n_targets": _COUNT,
        "discriminator": {"hidden": Ints(), "lr": _POSITIVE, "steps": _COUNT},
        "policy_scale": AnyOf((Choice(("learned",)), _POSITIVE)),
        "hidden": Ints(),
        "lr": _POSITIVE,
        "gamma": _FRACTION,
        "lmbda": _FRACTION,
        "clip_epsilon": _POSITIVE,
        "epochs": _COUNT,
        "minibatches": _COUNT,
        "entropy_coef": _NON_NEGATIVE,
        "critic_coef": _NON_NEGATIVE,
        "max_grad_norm": _POSITIVE,
        "reward_offset": Float(),
        "clip_obs": _POSITIVE,
        "ppo_loss": Choice(("tanh_normal", "torchrl")),
        "device": Device(legacy="cpu"),
        **_RUN,
    },
    rules=(_gan_needs_a_grid, _needs_targets_file, _uniform_fits_env("method"), _r_min_below_r_max, _enough_candidates),
)
"""The entries of ``recipes/goalgan.py`` (``recipes/configs/goalgan.yaml``)."""


# -- reading a config -----------------------------------------------------------------------------------------------
def _read_yaml(path: Path, what: str) -> Any:
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ConfigError(f"{what}: {path} is not valid YAML ({str(error).splitlines()[0]})") from None


def read_config(path: str | Path) -> dict[str, Any]:
    """A YAML config file; ``base: other.yaml`` (relative to it) is read first and updated with the rest.

    Args:
        path (str or Path): the YAML file.

    Returns:
        the merged config.

    Raises:
        ConfigError: if the file (or its base) is missing, is not a YAML mapping, or names entries that its base does
            not have.

    Examples:
        >>> import tempfile, pathlib
        >>> folder = pathlib.Path(tempfile.mkdtemp())
        >>> _ = (folder / "a.yaml").write_text("lr: 0.1\\nseed: 0\\n")
        >>> _ = (folder / "b.yaml").write_text("base: a.yaml\\nlr: 0.2\\n")
        >>> read_config(folder / "b.yaml")
        {'lr': 0.2, 'seed': 0}
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config={path}: expected the path of an existing YAML file (no such file)")
    cfg = _read_yaml(path, f"config={path}")
    cfg = {} if cfg is None else cfg
    if not isinstance(cfg, dict):
        raise ConfigError(f"config={path}: expected a YAML mapping of entries, got {type(cfg).__name__}")
    base = cfg.pop("base", None)
    if base is None:
        return cfg
    merged = read_config(path.parent / base)
    unknown = set(cfg) - set(merged)
    if unknown:
        raise ConfigError(f"{path}: unknown config entries {sorted(unknown)}")
    return merged | cfg


def _parse_overrides(argv: Sequence[str]) -> dict[str, Any]:
    overrides = {}
    for arg in argv:
        if "=" not in arg:
            raise ConfigError(f"arguments are key=value overrides, got {arg!r}")
        key, value = arg.split("=", 1)
        try:
            overrides[key] = yaml.safe_load(value)
        except yaml.YAMLError as error:
            raise ConfigError(f"{key}={value}: not a YAML value ({str(error).splitlines()[0]})") from None
    return overrides


def _lookup(cfg: Mapping[str, Any], key: str) -> Any:
    node, _, sub = key.partition(".")
    return cfg[node][sub] if sub else cfg[node]


def _apply_overrides(cfg: dict[str, Any], overrides: Mapping[str, Any]) -> None:
    for key, value in overrides.items():
        node, *path = key.split(".")
        if node not in cfg:
            raise ConfigError(f"unknown config entry {node!r}; known: {sorted(cfg)}")
        if path:
            if not isinstance(cfg[node], dict) or len(path) != 1 or path[0] not in cfg[node]:
                known = sorted(cfg[node]) if isinstance(cfg[node], dict) else []
                raise ConfigError(f"unknown config entry {key!r}; {node!r} has {known}")
            cfg[node][path[0]] = value
        else:
            cfg[node] = value


def _resumed_config(folder: Any, defaults: dict[str, Any], schema: Schema | None) -> dict[str, Any]:
    """The config of the run to resume in ``folder``, entries it predates added; checks it is a run to resume."""
    if not isinstance(folder, str) or not folder:
        raise ConfigError(f"resume={_show(folder)}: expected the folder of a run to resume")
    run_dir = Path(folder)
    if not run_dir.is_dir():
        raise ConfigError(f"resume={folder}: expected the folder of a run to resume (no such folder)")
    if not (run_dir / "config.yaml").is_file():
        raise ConfigError(f"resume={folder}: expected the folder of a run to resume (it has no config.yaml)")
    cfg = _read_yaml(run_dir / "config.yaml", f"resume={folder}")
    if not isinstance(cfg, dict):
        raise ConfigError(f"resume={folder}: {run_dir / 'config.yaml'} is not a YAML mapping of entries")
    if not checkpoint_folders(run_dir):
        raise ConfigError(
            f"resume={folder}: the run has no checkpoint (it stopped before its first one): start it again with "
            f"out={folder}"
        )
    added = (schema or Schema({})).fill_missing(cfg, defaults)
    if added:
        logger.info("%s/config.yaml predates %s: added as %s", folder, added, [_lookup(cfg, k) for k in added])
    return cfg


def load_config(argv: Sequence[str], default: str | Path, schema: Schema | None = None) -> dict[str, Any]:
    """The config of a recipe run from its command-line arguments, checked against the recipe's schema.

    Nothing is written: a recipe calls it first, so that a bad argument stops it before its run folder exists.

    Args:
        argv (list of str): ``key=value`` arguments; ``config=<file>`` replaces ``default``, ``resume=<dir>`` reloads
            ``<dir>/config.yaml`` (then ``config=`` only gives the entries that the run's config predates) and sets
            ``out`` to ``<dir>``: the run goes on there, whatever its ``config.yaml`` says.
        default (str or Path): the recipe's default YAML config.
        schema (Schema, optional): the recipe's entries (:data:`HER_SCHEMA`, :data:`GOALGAN_SCHEMA`); without it
            the values are not checked.

    Returns:
        the config, with ``cfg["resume"]`` the run directory to resume or ``None``.

    Raises:
        ConfigError: for an argument without ``=``, a key the config does not have, a value the schema refuses, a
            missing ``config=`` file or a ``resume=`` folder without a run to resume; the message is one line.

    Examples:
        >>> import tempfile, pathlib
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "c.yaml"
        >>> _ = path.write_text("lr: 0.1\\nnet: {hidden: [64], act: relu}\\n")
        >>> load_config(["lr=0.3", "net.hidden=[32,32]"], path)
        {'lr': 0.3, 'net': {'hidden': [32, 32], 'act': 'relu'}, 'resume': None}
        >>> schema = Schema({"lr": Float(low=0, low_open=True), "net": {"hidden": Ints(), "act": Choice(("relu",))}})
        >>> try:
        ...     load_config(["lr=-1"], path, schema)
        ... except ConfigError as error:
        ...     print(error)
        lr=-1: expected a number > 0
    """
    overrides = _parse_overrides(argv)
    config = overrides.pop("config", default)
    if not isinstance(config, str | Path):
        raise ConfigError(f"config={_show(config)}: expected the path of an existing YAML file")
    if "resume" in overrides:
        folder = overrides.pop("resume")
        if "out" in overrides:
            raise ConfigError(
                f"resume={folder} goes on in {folder}: drop out={overrides['out']} (to continue a copy, copy the run "
                "folder and resume the copy)"
            )
        cfg = _resumed_config(folder, read_config(config), schema)
        _apply_overrides(cfg, overrides)
        cfg["out"] = str(folder)  # a moved or copied run folder is the same run: it goes on where it is now
        cfg["resume"] = str(folder)
    else:
        cfg = read_config(config)
        _apply_overrides(cfg, overrides)
        cfg["resume"] = None
    if schema is not None:
        schema.check(cfg)
    return cfg


def run_main(main: Callable[[list[str]], Any], argv: Sequence[str] | None = None) -> None:
    """Runs a recipe's ``main(argv)``; a bad argument or checkpoint ends the process with one line, exit code 2.

    A :class:`ConfigError` or a :class:`~dcg.checkpoint.CheckpointError` prints ``<script>: error: <message>`` on
    stderr, without a traceback, and exits with code 2 (as ``argparse`` does); anything else propagates.

    Args:
        main (callable): the recipe's ``main``, given the arguments as a list.
        argv (sequence of str, optional): the arguments. Default ``sys.argv[1:]``.

    Examples:
        >>> from dcg.config import ConfigError, run_main
        >>> def main(argv):
        ...     raise ConfigError("cycles=-1: expected an int >= 1")
        >>> try:
        ...     run_main(main, ["cycles=-1"])
        ... except SystemExit as exit:
        ...     print(exit.code)
        2
    """
    try:
        main(list(sys.argv[1:] if argv is None else argv))
    except (ConfigError, CheckpointError) as error:
        sys.stderr.write(f"{Path(sys.argv[0]).name}: error: {error}\n")
        raise SystemExit(2) from None
