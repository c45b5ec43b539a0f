"""recipes/goalgan.py's ppo_update: ppo_loss=tanh_normal and ppo_loss=torchrl take the same steps, bit for bit."""

import copy

import pytest
import torch

from tests.recipes.recipe_files import load

goalgan = load("goalgan")

# 8 episodes of 150 steps in 7 minibatches of 171 rows and one of 3
SMALL = ["method=uniform_box", "goals_per_iteration=8", "hidden=[16,16]", "epochs=2", "minibatches=7", "progress=false"]


def update(overrides, ppo_loss, tmp_path):
    """The state after one ppo_update on a collected batch (seeded, so both paths start from the same one)."""
    cfg = goalgan.load_goalgan_config([*SMALL, *overrides, f"ppo_loss={ppo_loss}", f"out={tmp_path / ppo_loss}"])
    torch.manual_seed(0)
    task = goalgan.build_task(cfg)
    env = goalgan.make_env(cfg, task, cfg["goals_per_iteration"], goalgan.build_proposer(cfg, task))
    agent = goalgan.build_agent(cfg, task, env)
    collector = goalgan.make_collector(cfg, task, env, agent.actor, iterations=1)
    batch = next(iter(collector))
    collector.shutdown()
    agent.obs_norm.update(batch["observation"])  # statistics of a batch, as after the recipe's first update
    agent.goal_norm.update(batch["desired_goal"])
    before = copy.deepcopy(agent.loss.state_dict())
    losses = goalgan.ppo_update(cfg, agent, batch)
    return before, losses, agent, torch.get_rng_state()


@pytest.mark.parametrize("overrides", [[], ["policy_scale=0.7", "entropy_coef=0.01", "critic_coef=1.0"]])
def test_tensor_loss_takes_the_same_steps_as_clip_ppo_loss(tmp_path, overrides):
    before, losses, agent, rng = update(overrides, "tanh_normal", tmp_path)
    ref_before, ref_losses, ref_agent, ref_rng = update(overrides, "torchrl", tmp_path)
    assert all(torch.equal(before[k], ref_before[k]) for k in ref_before)  # the same start
    params, ref_params = agent.loss.state_dict(), ref_agent.loss.state_dict()
    assert any(not torch.equal(params[k], before[k]) for k in params)  # the update moved the parameters
    assert all(torch.equal(params[k], ref_params[k]) for k in ref_params)  # to the same place
    state, ref_state = agent.optim.state_dict()["state"], ref_agent.optim.state_dict()["state"]
    assert state.keys() == ref_state.keys()
    for i in ref_state:
        assert all(torch.equal(state[i][k], ref_state[i][k]) for k in ref_state[i])  # Adam's moments and steps
    assert losses == ref_losses  # the last minibatch's losses, as floats
    assert torch.equal(rng, ref_rng)  # the same random draws (minibatch permutations, entropy samples)


def test_the_networks_are_shared_between_the_losses(tmp_path):
    cfg = goalgan.load_goalgan_config([*SMALL, f"out={tmp_path}"])
    task = goalgan.build_task(cfg)
    agent = goalgan.build_agent(cfg, task, goalgan.make_env(cfg, task, 2, goalgan.build_proposer(cfg, task)))
    ids = {id(p) for p in agent.loss.parameters()}
    assert {id(p) for p in agent.tensor_loss.parameters()} == ids  # the optimiser's parameters train both
    assert agent.optim.param_groups[0]["foreach"] is True
