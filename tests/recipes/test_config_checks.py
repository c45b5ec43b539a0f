"""Every config entry of recipes/her.py and recipes/goalgan.py, and recipes/sweep.py's own arguments, is checked
before anything is written: a bad value ends with one line naming the entry, the value and what was expected; on
the command line, exit code 2 and no traceback."""

import importlib.util
import subprocess
import sys

import pytest
import torch

from dcg.harness.config import (
    AnyOf,
    Bool,
    Choice,
    Commit,
    ConfigError,
    Device,
    EnvName,
    File,
    Float,
    Folder,
    Int,
    Ints,
    Kwargs,
    read_config,
    run_main,
)
from dcg.harness.goal_methods import GOAL_METHODS, goal_methods, plot_order
from tests.recipes.recipe_files import RECIPES, load, schemas
from tests.recipes.test_her_recipe import TINY

CONFIGS = RECIPES / "configs"
SCHEMAS = {"her": schemas().HER_SCHEMA, "goalgan": schemas().GOALGAN_SCHEMA}
_MODULES = {}


def _recipe(name):
    if name not in _MODULES:
        _MODULES[name] = load(name)
    return _MODULES[name]


def bad_value(entry, which, tmp_path) -> str:
    """A command-line value (YAML) for ``entry``: of the wrong type, or of the right type but out of range."""
    if which == "type":
        if isinstance(entry, (Int, Float, Ints)):
            return "abc"
        if isinstance(entry, Bool):
            return "maybe"
        if isinstance(entry, AnyOf):
            return "[1]"
        return "3"  # Choice, Kwargs, File, Folder, EnvName: a number
    if isinstance(entry, Int):
        return str(entry.low - 1 if entry.low is not None else entry.high + 1)
    if isinstance(entry, Float):
        if entry.low is not None:
            return str(entry.low - 1)
        return str(entry.high + 1) if entry.high is not None else ".nan"
    if isinstance(entry, Choice):
        return "nope"
    if isinstance(entry, Ints):
        return "[64,0]"
    if isinstance(entry, File):
        return str(tmp_path / "no_such_file.pt")
    if isinstance(entry, Folder):
        (tmp_path / "a_file").write_text("")
        return str(tmp_path / "a_file")
    if isinstance(entry, EnvName):
        return "nowhere"
    if isinstance(entry, Device):
        return "tpu"
    if isinstance(entry, AnyOf):
        return "-1"
    if isinstance(entry, Commit):
        return "abc123"  # hexadecimal, but not 40 digits
    raise AssertionError(f"no out-of-range value for {entry!r}")


CASES = [
    (recipe, key, which)
    for recipe, schema in SCHEMAS.items()
    for key, entry in schema.flat().items()
    for which in (("type",) if isinstance(entry, (Bool, Kwargs)) else ("type", "range"))  # no range to leave
]


@pytest.mark.parametrize("recipe, key, which", CASES, ids=[f"{r}-{k}-{w}" for r, k, w in CASES])
def test_a_bad_entry_stops_the_recipe_before_anything_is_written(tmp_path, recipe, key, which):
    value = bad_value(SCHEMAS[recipe].flat()[key], which, tmp_path)
    out = tmp_path / "run"
    with pytest.raises(ConfigError) as info:
        _recipe(recipe).main([f"{key}={value}", *([] if key == "out" else [f"out={out}"])])
    message = str(info.value)
    assert message.startswith(f"{key}=") and ": expected " in message and "\n" not in message, message
    assert not out.exists()


def test_one_registry_names_the_methods_everywhere():
    her, goalgan = schemas().HER_SCHEMA.flat()["goals"], schemas().GOALGAN_SCHEMA.flat()["method"]
    assert her.choices == goal_methods("her") and goalgan.choices == goal_methods("goalgan")
    assert set(_recipe("her").PROPOSERS) == set(goal_methods("her"))  # a builder for every method
    assert _recipe("plot_her").ORDER == plot_order("her")
    assert sorted(_recipe("plot_goalgan").ORDER) == sorted(goal_methods("goalgan"))
    # the choices as they were before the registry: a config error lists them in this order
    assert goal_methods("her") == (
        *("targets", "l2", "directed", "directed_prio", "uniform_box", "uniform_feasible", "uniform", "env"),
        *("mega", "omega", "vds", "currot"),
    )
    assert [m for m in plot_order("her") if m != "env"] == [
        *("directed", "directed_prio", "targets", "l2", "uniform_box", "uniform_feasible", "uniform"),
        *("mega", "omega", "vds", "currot"),
    ]  # the figures' colours as they were
    assert {m.name for m in GOAL_METHODS.values() if m.reads_start_states} == {"mega", "omega", "vds"}


KWARGS_ENTRIES = ("uniform_env_kwargs", "env_kwargs")  # mappings of keyword arguments: one entry each, not a group


def _flat(cfg: dict) -> set[str]:
    return {f"{k}.{sub}" for k, v in cfg.items() if isinstance(v, dict) and k not in KWARGS_ENTRIES for sub in v} | {
        k for k, v in cfg.items() if not isinstance(v, dict) or k in KWARGS_ENTRIES
    }


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.yaml")), ids=lambda p: p.name)
def test_the_schemas_cover_every_entry_of_the_recipe_configs(path, monkeypatch):
    schema = SCHEMAS["goalgan" if path.name.startswith("goalgan") else "her"]
    cfg = read_config(path)
    assert _flat(cfg) == set(schema.flat())  # every entry checked, and no other
    if EnvName().problem(cfg["env"]) is not None and importlib.util.find_spec("gymnasium_robotics") is None:
        pytest.skip(f"{cfg['env']} needs the robotics extra (pip install 'dcg[robotics]')")
    monkeypatch.chdir(CONFIGS.parents[1])  # the hand configs' targets files are relative to the repository
    schema.check(cfg)  # and the configs the project ships pass


@pytest.mark.parametrize(
    "args, match",
    [
        (["env=dcg/CrossGrid-v0"], "env=dcg/CrossGrid-v0 \\(a gymnasium id\\) needs targets_file"),
        (["goals=uniform"], "goals=uniform is ambiguous on crossgrid"),
        (["env=dcg/CrossGrid-v0", "targets_file=recipes/configs/her.yaml", "goals=uniform_feasible"], "needs a grid"),
        (
            ["relabel={k: 4}"],
            r"relabel=\{'k': 4\}: expected a mapping with \['k', 'strategy'\]; missing: \['strategy'\]",
        ),
        (["hidden=[64,"], r"hidden=\[64,: not a YAML value"),
        (["noise"], "arguments are key=value overrides"),
        (["collector=multisync"], "collector=multisync needs a gymnasium id; env=crossgrid is a batched torch grid"),
        (
            ["env=dcg/CrossGrid-v0", "targets_file=recipes/configs/her.yaml", "goals=mega", "collector=multisync"],
            "collector=multisync cannot run goals=mega: it chooses goals from the start states at reset",
        ),
        (
            ["env=dcg/CrossGrid-v0", "goals=env", "collector=multisync", "n_envs=3", "workers=2"],
            "n_envs=3 must be a multiple of workers=2",
        ),
    ],
)
def test_her_entries_that_do_not_fit_together(tmp_path, args, match, monkeypatch):
    monkeypatch.chdir(RECIPES.parent)
    with pytest.raises(ConfigError, match=match):
        _recipe("her").main([*args, f"out={tmp_path / 'run'}"])
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "args, match",
    [
        (["r_min=0.9", "r_max=0.1"], "r_min must be < r_max"),
        (["method=directed_goalgan", "goals_per_iteration=20", "num_candidates=10"], "num_candidates=10: expected"),
        (["method=goalgan", "env=dcg/CrossGrid-v0"], "method=goalgan needs a grid env"),
    ],
)
def test_goalgan_entries_that_do_not_fit_together(tmp_path, args, match):
    with pytest.raises(ConfigError, match=match):
        _recipe("goalgan").main([*args, f"out={tmp_path / 'run'}"])
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "args, match",
    [
        (["recipe=nope"], r"recipe='nope': expected one of \('her', 'goalgan'\)"),
        (["seeds=a-b"], "seeds='a-b': expected ints >= 0 and ranges low-high"),
        (["seeds=5-2"], "seeds='5-2'"),
        (["jobs=0"], "jobs='0': expected an int >= 1"),
        (["goals=directed,nope"], r"crossgrid_nope_s0: goals='nope': expected one of"),
        (["cycles=-1"], "crossgrid_directed_s0: cycles=-1: expected an int >= 1"),
        (["recipe=goalgan", "method=goalgan", "trials=0"], "trials=0: expected an int >= 1"),
        (["env=nowhere"], "env='nowhere': expected"),
        (["no_such_key=1"], "unknown config entry 'no_such_key'"),
        (["jobs"], "arguments are key=value"),
    ],
)
def test_sweep_checks_its_arguments_and_every_run_before_making_a_folder(tmp_path, args, match):
    root = tmp_path / "runs"
    with pytest.raises(ConfigError, match=match):
        _recipe("sweep").main([*args, f"root={root}"])
    assert not root.exists()


def _cli(script, *args):
    return subprocess.run(
        [sys.executable, str(RECIPES / script), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=RECIPES.parent,
    )


@pytest.mark.parametrize(
    "script, args, message",
    [
        ("her", ["cycles=-1"], "cycles=-1: expected an int >= 1"),
        ("her", ["seed=abc"], "seed='abc': expected an int >= 0"),
        ("her", ["eps=1.5"], "eps=1.5: expected a number in [0, 1]"),
        (
            "her",
            ["env=nowhere"],
            "env='nowhere': expected one of ('crossgrid', 'mazegrid') or a registered gymnasium id (no gymnasium id "
            "'nowhere' is registered",
        ),
        ("her", ["resume={tmp}/missing"], "resume={tmp}/missing: expected the folder of a run to resume (no such"),
        ("goalgan", ["method=directed_goalgan", "eps=1.5"], "eps=1.5: expected a number in [0, 1]"),
        ("sweep", ["seeds=x"], "seeds='x': expected ints >= 0"),
    ],
)
def test_run_main_gives_one_line_and_exit_code_2(tmp_path, capsys, script, args, message, monkeypatch):
    monkeypatch.chdir(RECIPES.parent)
    out = tmp_path / "run"
    where = {"her": ["config=recipes/configs/her_grid.yaml", f"out={out}"], "goalgan": [f"out={out}"]}
    where["sweep"] = [f"root={out}"]
    args = [a.format(tmp=tmp_path) for a in args]
    with pytest.raises(SystemExit) as exit:
        run_main(_recipe(script).main, [*([] if args[0].startswith("resume=") else where[script]), *args])
    assert exit.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"error: {message.format(tmp=tmp_path)}" in err, err
    assert not out.exists()


def test_the_command_line_gets_one_line_and_exit_code_2(tmp_path):
    """As a new user would try it: recipes/her.py config=recipes/configs/her_grid.yaml cycles=-1."""
    out = tmp_path / "run"
    done = _cli("her.py", "config=recipes/configs/her_grid.yaml", "cycles=-1", f"out={out}")
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines()[-1] == "her.py: error: cycles=-1: expected an int >= 1", done.stderr
    assert "Traceback" not in done.stderr and not out.exists()


def test_a_truncated_checkpoint_on_the_command_line(tmp_path):
    her = _recipe("her")
    out = tmp_path / "run"
    her.main(["cycles=2", "keep_checkpoints=1", f"out={out}", *TINY])
    state = out / "checkpoint" / "state.pt"
    state.write_bytes(state.read_bytes()[:1000])
    metrics = (out / "metrics.csv").read_text()
    done = _cli("her.py", f"resume={out}", "cycles=4")
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    line = done.stderr.strip().splitlines()[-1]
    assert line.startswith(f"her.py: error: {out} has no checkpoint that can be read: {state} is truncated"), line
    assert "delete its checkpoint folders" in line and (out / "metrics.csv").read_text() == metrics


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the refusal on a machine without CUDA")
def test_her_refuses_cuda_without_a_gpu_before_anything_is_written(tmp_path):
    with pytest.raises(ConfigError, match=r"^device='cuda': expected .* \(CUDA is not available here"):
        _recipe("her").main(["device=cuda", f"out={tmp_path / 'run'}"])
    assert not (tmp_path / "run").exists()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_her_refuses_multisync_on_cuda(tmp_path):
    args = ["env=dcg/CrossGrid-v0", "goals=env", "collector=multisync", "device=cuda", f"out={tmp_path / 'run'}"]
    with pytest.raises(ConfigError, match="collector=multisync collects on the CPU; got device=cuda"):
        _recipe("her").main(args)
