"""Tests of the VDS goal proposer: its draw against hand-computed disagreements and a written-out reference, how the
ensemble learns, checkpointing, argument checks and the transform battery with ResetGoal."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from dcg.envs import CROSSGRID
from dcg.proposers import UniformGoalProposer, VDSProposer, disagreement_choice
from tests.proposers.battery import BATTERY, grid_rollout_batch, policy_fn
from tests.proposers.test_mega import starts


def make(seed: int = 0, **kwargs) -> VDSProposer:
    sampler = UniformGoalProposer(-1, 1, goal_dim=2, feasible=CROSSGRID.is_feasible, seed=seed + 100)
    defaults = {
        "obs_dim": 8,
        "action_dim": 2,
        "gamma": 0.9,
        "value_range": (-10.0, 0.0),
        "hidden": (16, 16),
        "num_candidates": 40,
        "steps": 3,
        "batch_size": 32,
        "seed": seed,
    }
    return VDSProposer(sampler, **{**defaults, **kwargs}).attach_agent(policy_fn=policy_fn)


def test_draws_in_proportion_to_the_standard_deviation() -> None:
    # 2 members: the std (ddof 0) of candidate j is |a_j - b_j| / 2 = 0, 0.5, 1.5 -> probabilities 0, 1/4, 3/4
    values = torch.tensor([[[0.0, -1.0, -5.0]], [[0.0, -2.0, -2.0]]]).expand(2, 8000, 3)
    counts = disagreement_choice(values, generator=torch.Generator().manual_seed(0)).bincount(minlength=3).float()
    expected = torch.tensor([0.0, 2000.0, 6000.0])
    assert counts[0] == 0
    assert float(((counts[1:] - expected[1:]) ** 2 / expected[1:]).sum()) < 10.83  # chi-square, 1 dof, 0.999
    # all members agree: uniform, as the reference (p=None)
    flat = disagreement_choice(torch.zeros(3, 9000, 3), generator=torch.Generator().manual_seed(1))
    counts = flat.bincount(minlength=3).float()
    assert float(((counts - 3000) ** 2 / 3000).sum()) < 13.82  # 2 dof
    with pytest.raises(ValueError, match="size, k, m"):
        disagreement_choice(torch.zeros(3, 4))


def test_propose_matches_a_written_out_reference() -> None:
    proposer = make()
    proposer.observe(grid_rollout_batch(seed=0))
    observation = torch.rand(5, 8) * 0.2
    sampler_state, state = proposer.sampler.generator.get_state(), proposer.generator.get_state()
    goals = proposer.propose_at_reset(starts(observation))
    # the same candidates, the values member by member, the same draw
    proposer.sampler.generator.set_state(sampler_state)
    candidates = proposer.sampler.propose(5 * 40).reshape(5, 40, 2)
    ensemble = proposer.ensemble
    weights = torch.empty(5, 40)
    for i in range(5):
        for j in range(40):
            o, g = observation[i : i + 1], candidates[i, j : j + 1]
            a = policy_fn(o, g)
            x = torch.cat([ensemble.obs_norm.normalize(o), ensemble.goal_norm.normalize(g), a], -1)
            with torch.no_grad():
                q = [float(member(x).clamp(-10.0, 0.0)) for member in ensemble.members]
            mean = sum(q) / 3
            weights[i, j] = (sum((v - mean) ** 2 for v in q) / 3) ** 0.5
    generator = torch.Generator()
    generator.set_state(state)
    choice = torch.multinomial(weights, 1, generator=generator)[:, 0]
    assert torch.allclose(goals, candidates[torch.arange(5), choice])
    assert bool(CROSSGRID.is_feasible(goals).all())  # the candidates are the sampler's


def test_the_ensemble_learns_from_the_behavioural_goals() -> None:
    calls = []

    def recording_policy(observation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        calls.append(observation.shape[0])
        return policy_fn(observation, goal)

    proposer = make(steps=4, batch_size=16).attach_agent(policy_fn=recording_policy)
    batch = grid_rollout_batch(seed=1)
    proposer.observe(batch)
    assert len(proposer.transitions) == batch.numel()
    stored = proposer.transitions.rows()
    assert torch.equal(stored["desired_goal"], batch["desired_goal"].reshape(-1, 2))  # no relabelling
    assert torch.equal(stored["next_observation"], batch["next", "observation"].reshape(-1, 8))
    assert calls == [3 * 16] * 4  # the next actions of each member's own minibatch, one call per TD step
    assert proposer.ensemble.obs_norm.count == batch.numel()
    # terminal transitions: the ensemble learns their reward
    terminal = batch.clone()
    terminal["next", "terminated"] = torch.ones_like(terminal["next", "done"])
    learner = make(lr=1e-2, steps=200, batch_size=64, buffer_size=terminal.numel())
    learner.observe(terminal)
    assert learner.last_loss < 0.05
    calls.clear()
    proposer.propose_at_reset(starts(torch.zeros(2, 8)))
    assert calls == [2 * 40]  # the start states' actions, for every candidate


def test_masked_rows_missing_entries_and_the_policy() -> None:
    proposer = make()
    batch = grid_rollout_batch(seed=2)
    mask = torch.ones(batch.shape, dtype=torch.bool)
    mask[0] = False
    batch["collector", "mask"] = mask
    proposer.observe(batch)
    assert len(proposer.transitions) == int(mask.sum())
    for key in ["observation", "action", ("next", "reward"), ("next", "observation")]:
        with pytest.raises(KeyError, match=str(key[-1] if isinstance(key, tuple) else key)):
            proposer.observe(grid_rollout_batch(seed=2).exclude(key))
    bad = grid_rollout_batch(seed=2)
    bad["action"] = torch.zeros(*bad.shape, 3)
    with pytest.raises(ValueError, match="2 values per row"):
        proposer.observe(bad)
    assert len(proposer.transitions) == int(mask.sum())  # failed observations store nothing
    with pytest.raises(RuntimeError, match="propose_at_reset"):
        proposer.propose(2)
    unattached = VDSProposer(UniformGoalProposer(-1, 1, goal_dim=2), obs_dim=8, action_dim=2, gamma=0.9)
    with pytest.raises(RuntimeError, match="needs the agent's policy_fn"):
        unattached.propose_at_reset(starts(torch.zeros(1, 8)))
    proposer.attach_agent(policy_fn=lambda s, g: torch.zeros(len(s), 5))
    with pytest.raises(RuntimeError, match="policy_fn.*returned"):
        proposer.propose_at_reset(starts(torch.zeros(2, 8)))


def test_state_round_trip() -> None:
    proposer = make()
    proposer.observe(grid_rollout_batch(seed=0))
    state = proposer.state_dict()
    observation = torch.rand(6, 8) * 0.2
    expected = proposer.propose_at_reset(starts(observation))
    restored = make(seed=4)
    restored.load_state_dict(state)
    assert torch.equal(restored.propose_at_reset(starts(observation)), expected)
    batch = grid_rollout_batch(seed=1)
    proposer.observe(batch)
    restored.observe(batch)
    assert restored.last_loss == proposer.last_loss
    assert torch.equal(restored.propose_at_reset(starts(observation)), proposer.propose_at_reset(starts(observation)))
    with pytest.raises(ValueError, match="expects a dict"):
        restored.load_state_dict({"rng_state": state["rng_state"]})


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_candidates": 0}, "num_candidates"),
        ({"steps": -1}, "steps"),
        ({"batch_size": 0}, "batch_size"),
        ({"ensemble_size": 1}, "size"),
        ({"gamma": 0.0}, "gamma"),
        ({"lr": -1.0}, "lr"),
        ({"polyak": 2.0}, "polyak"),
        ({"hidden": (8, 0)}, "hidden"),
        ({"buffer_size": 0}, "capacity"),
        ({"obs_dim": 0}, "obs_dim"),
        ({"value_range": (1.0, -1.0)}, "value_range"),
    ],
)
def test_rejects_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises((TypeError, ValueError), match=match):
        make(**kwargs)


def test_rejects_a_sampler_that_is_not_a_proposer() -> None:
    with pytest.raises(TypeError, match="sampler must be a GoalProposer"):
        VDSProposer(torch.zeros(3, 2), obs_dim=8, action_dim=2, gamma=0.9)


def make_ready() -> VDSProposer:
    proposer = make()
    proposer.observe(grid_rollout_batch(seed=3))
    return proposer


@pytest.mark.parametrize("check", sorted(BATTERY))
def test_transform_battery(check: str) -> None:
    BATTERY[check](make_ready)


def test_rows_need_the_observation() -> None:
    with pytest.raises(KeyError, match="reads"):
        make().propose_at_reset(TensorDict({"obs": torch.zeros(2, 8)}, batch_size=[2]))
