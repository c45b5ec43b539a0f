"""The config schemas of ``recipes/her.py`` and ``recipes/goalgan.py``: every entry's kind and the rules between
entries.

A recipe checks its whole config against its schema before anything is written (:func:`dcg.harness.config.load_config`);
``recipes/sweep.py`` checks every run of a sweep the same way before the first starts. The kinds of entries
(:class:`~dcg.harness.config.Int`, :class:`~dcg.harness.config.Choice`, ...) and the :class:`~dcg.harness.config.Schema`
machinery are dcg's harness; the goal methods are those of the registry, :data:`dcg.harness.goal_methods.GOAL_METHODS`.

The recipes import this file as the module ``recipe_schemas`` (a script's folder is first on ``sys.path``); the tests
and benchmarks that load a recipe put ``recipes/`` on ``sys.path`` first.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from dcg.envs import LAYOUTS
from dcg.harness.config import (
    AnyOf,
    Bool,
    Choice,
    Commit,
    Device,
    EnvName,
    File,
    Float,
    Folder,
    Int,
    Ints,
    Kwargs,
    Rule,
    Schema,
)
from dcg.harness.goal_methods import GOAL_METHODS, UNIFORM_GOALS, goal_methods
from dcg.samplers.strategies import STRATEGIES

__all__ = ["GOALGAN_METHODS", "GOALGAN_SCHEMA", "HER_GOALS", "HER_SCHEMA"]

HER_GOALS = goal_methods("her")
"""``recipes/her.py``'s initial-goal proposers (the ``goals`` entry)."""

GOALGAN_METHODS = goal_methods("goalgan")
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
    if GOAL_METHODS[cfg["goals"]].reads_start_states:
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
    # the uniform kinds' own rule, _uniform_fits_env, says what to use instead
    if GOAL_METHODS[cfg["method"]].needs_grid and cfg["method"] not in UNIFORM_GOALS and not _is_grid(cfg):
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
