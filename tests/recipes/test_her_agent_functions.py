"""recipes/her.py's agent functions: what a proposer (MEGA, OMEGA, VDS) may ask of the agent's actor and critic."""

import torch
from tensordict import TensorDict

from dcg.proposers import GoalProposer
from tests.recipes.recipe_files import load
from tests.recipes.test_her_recipe import TINY


class NeedsBoth(GoalProposer):
    needs_agent = ("value_fn", "policy_fn")

    def _propose(self, n: int) -> torch.Tensor:
        return torch.zeros(n, self.goal_dim)


def test_value_fn_is_the_critic_at_the_actors_action(tmp_path):
    her = load("her")
    cfg = her.load_her_config(["goals=targets", f"out={tmp_path / 'run'}", *TINY])
    task = her.build_task(cfg)
    proposer, _ = her.build_proposer(cfg, task)
    env = her.make_env(cfg, task, 2, proposer)
    agent = her.build_agent(cfg, task, env)
    agent.obs_norm.update(torch.randn(50, task.obs_dim) * 3)  # the normalisers are part of both networks
    agent.goal_norm.update(torch.randn(50, task.goal_dim))
    functions = her.agent_functions(agent)
    observation, goal = torch.randn(7, task.obs_dim), torch.rand(7, task.goal_dim) * 2 - 1

    td = TensorDict({"observation": observation, "desired_goal": goal}, batch_size=[7])
    action = agent.actor(td.clone())["action"]
    expected = agent.loss.value_network(td.clone().set("action", action))["state_action_value"].squeeze(-1)
    value = functions["value_fn"](observation, goal)
    assert value.shape == (7,) and not value.requires_grad
    assert torch.allclose(value, expected)
    assert torch.equal(functions["policy_fn"](observation, goal), action.detach())

    # the functions follow the training: after a change of the critic's weights, the value changes with them
    with torch.no_grad():
        for p in agent.loss.value_network.parameters():
            p.add_(0.1)
    assert not torch.allclose(functions["value_fn"](observation, goal), expected)

    # attach_agent gives a proposer the functions it declares, and only asks for those
    needy = NeedsBoth(task.goal_dim)
    her.attach_agent(needy, agent)
    assert needy.agent_fn("value_fn")(observation, goal).shape == (7,)
    assert needy.agent_fn("policy_fn")(observation, goal).shape == (7, task.action_dim)
    her.attach_agent(proposer, agent)  # targets need nothing: nothing attached
    assert proposer.__dict__["_agent"] == {}
