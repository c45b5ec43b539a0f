"""recipes/her.py's entries for spitis/mrl's DDPG + HER settings: layer_norm, random_steps, warm_up, and the Fetch
manipulation configs that use them (recipes/configs/her_fetch_push.yaml, her_fetch_pick_and_place.yaml)."""

import pytest
import torch
from tensordict import TensorDict

from dcg.harness.config import ConfigError
from tests.recipes.recipe_files import RECIPES, load, metrics
from tests.recipes.test_her_recipe import TINY


def _agent(her, argv):
    cfg = her.load_her_config(argv)
    task = her.build_task(cfg)
    proposer, _ = her.build_proposer(cfg, task)
    env = her.make_env(cfg, task, cfg["n_envs"], proposer)
    return cfg, her.build_agent(cfg, task, env)


def _norms(module):
    return [m for m in module.modules() if isinstance(m, torch.nn.LayerNorm)]


def test_layer_norm_after_every_hidden_linear_and_none_by_default(tmp_path):
    her = load("her")
    _, plain = _agent(her, [*TINY, f"out={tmp_path / 'a'}"])
    assert not _norms(plain.actor) and not _norms(plain.loss.value_network)
    _, normed = _agent(her, [*TINY, "layer_norm=true", f"out={tmp_path / 'b'}"])
    for net in (normed.actor, normed.loss.value_network):
        layers = [m for m in net.modules() if isinstance(m, (torch.nn.Linear, torch.nn.LayerNorm, torch.nn.ReLU))]
        kinds = [type(m).__name__ for m in layers]
        assert kinds == ["Linear", "LayerNorm", "ReLU"] * 2 + ["Linear"]  # TINY: hidden [32, 32]
        assert [n.normalized_shape for n in _norms(net)] == [(32,), (32,)]
    # the target networks get LayerNorm parameters too (copies of the online ones)
    assert any("weight" in str(k) for k in normed.loss.target_value_network_params.keys(True, True))


def test_random_steps_explore_uniformly_until_reached(tmp_path):
    her = load("her")
    cfg, agent = _agent(her, [*TINY, "random_steps=100", "random_prob=0.3", f"out={tmp_path}"])
    exploration = agent.explore.module[-1]
    her.explore_at_random(agent, cfg, 99)
    assert exploration.random_prob == 1.0
    td = TensorDict({"action": torch.zeros(2000, 2)}, batch_size=[2000])
    actions = exploration(td)["action"]
    assert (actions != 0).all() and actions.abs().max() <= 1  # uniform: no action left at the actor's 0
    her.explore_at_random(agent, cfg, 100)
    assert exploration.random_prob == 0.3


def test_warm_up_skips_the_updates_of_the_first_cycles(tmp_path):
    her = load("her")
    out = tmp_path / "warm"
    # 3 envs x 150 steps = 450 env steps a cycle: no update after cycle 1 (450 <= 500), updates from cycle 2 (900)
    her.main([*TINY, "cycles=3", "warm_up=500", "random_steps=450", f"out={out}"])
    rows = metrics(out)
    assert [int(r["env_steps"]) for r in rows] == [450, 900, 1350]
    assert [int(r["updates"]) for r in rows] == [0, 4, 8]
    assert rows[0]["loss_actor"] == rows[0]["loss_critic"] == rows[0]["relabelled"] == ""
    assert float(rows[1]["loss_critic"]) >= 0


def test_multisync_refuses_random_steps(tmp_path):
    her = load("her")
    argv = ["env=dcg/CrossGrid-v0", "goals=env", "collector=multisync", "n_envs=2", "workers=2", "random_steps=10"]
    with pytest.raises(ConfigError, match="collector=multisync cannot run random_steps=10"):
        her.main([*argv, f"out={tmp_path / 'run'}"])
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "config, env",
    [("her_fetch_push.yaml", "FetchPush-v4"), ("her_fetch_pick_and_place.yaml", "FetchPickAndPlace-v4")],
)
def test_fetch_manipulation_configs_are_mrls(tmp_path, config, env):
    """The entries of spitis/mrl's experiments/benchmarks/her.txt runs (best_slide_config, --num_envs 8, future_4)."""
    pytest.importorskip("gymnasium_robotics")
    cfg = load("her").load_her_config([f"config={RECIPES / 'configs' / config}", f"out={tmp_path}"])
    assert (cfg["env"], cfg["goals"], cfg["n_envs"], cfg["updates"], cfg["batch_size"]) == (env, "env", 8, 200, 2000)
    assert cfg["n_envs"] * 50 * cfg["cycles"] == 500_000 and cfg["n_envs"] * 50 / cfg["updates"] == 2
    assert (cfg["hidden"], cfg["layer_norm"], cfg["activation"]) == ([512, 512, 512], True, "relu")
    assert (cfg["noise_std"], cfg["random_prob"], cfg["random_steps"], cfg["warm_up"]) == (0.1, 0.2, 10000, 5000)
    assert (cfg["action_l2"], cfg["gamma"], cfg["relabel"]) == (0.01, 0.98, {"strategy": "future", "k": 4})
    assert cfg["polyak"] ** 10 == pytest.approx(0.95, abs=1e-4)
