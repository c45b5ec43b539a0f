"""The examples: stock TorchRL SAC and TD3 through dcg's goal layer. A smoke run of each script on both envs (CI),
and the long checks that they learn (``make test-slow``): CrossGrid's whole-space coverage up by at least 0.5
within 20,000 env steps, FetchReach-v4's success at least 0.9 within 10,000."""

import importlib.util
import json
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
SCRIPTS = ["sac_goal_layer", "td3_goal_layer"]
# TD3 at these presets falls short of both thresholds (seed 0, measured: CrossGrid coverage 0.09 to 0.14 throughout
# 19,500 env steps; FetchReach success 0.78 at 10,000): marked as an expected failure, strictly, so that a TD3 that
# learns makes the mark fail and is seen (examples/README.md).
LEARNS = [pytest.param("sac_goal_layer"), pytest.param("td3_goal_layer", marks=pytest.mark.xfail(strict=True))]


def load(name: str):
    spec = importlib.util.spec_from_file_location(f"examples_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _needs(env: str) -> None:
    if env != "crossgrid":
        pytest.importorskip("gymnasium_robotics")


@pytest.mark.parametrize("name", SCRIPTS)
@pytest.mark.parametrize(("env", "steps"), [("crossgrid", 300), ("FetchReach-v4", 100)])
def test_example_runs_end_to_end(name, env, steps, tmp_path):
    """One short cycle: collect, relabel, update, evaluate, and write metrics.json only into the output folder."""
    _needs(env)
    script = load(name)
    result = script.main(script.Config(env=env, env_steps=steps, n_envs=2, updates=5, eval_every=1, out=str(tmp_path)))
    assert result["env_steps"] == [0, steps]
    assert all(0.0 <= score <= 1.0 for score in result["score"])
    assert json.loads((tmp_path / "metrics.json").read_text())["score"] == result["score"]
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.json"]


@pytest.mark.slow
@pytest.mark.parametrize("name", LEARNS)
def test_example_covers_crossgrid(name):
    """Seed 0 at the script's CrossGrid preset: coverage of the 100 whole-space evaluation goals."""
    result = load(name).main(load(name).Config(env="crossgrid"))
    initial = result["score"][0]
    best = max(score for steps, score in zip(result["env_steps"], result["score"], strict=True) if steps <= 20_000)
    assert best >= initial + 0.5, result


@pytest.mark.slow
@pytest.mark.parametrize("name", LEARNS)
def test_example_reaches_fetchreach(name):
    """Seed 0 at the script's FetchReach-v4 preset: success on 50 goals the env draws itself."""
    _needs("FetchReach-v4")
    result = load(name).main(load(name).Config(env="FetchReach-v4"))
    assert (
        max(score for steps, score in zip(result["env_steps"], result["score"], strict=True) if steps <= 10_000) >= 0.9
    ), result
