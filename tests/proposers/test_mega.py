"""Tests of the MEGA goal proposer: its rule on hand-computed cases and against a slow reference, its cutoff,
checkpointing, argument checks and the transform battery with ResetGoal."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict

from dcg.proposers import MEGAProposer, mega_choice
from tests.modules.test_kde import slow_log_density
from tests.proposers.battery import BATTERY, grid_rollout_batch, value_fn

TARGETS = torch.tensor([[0.95, 0.0], [0.92, 0.1]])


def episodes(achieved: torch.Tensor, success: bool | torch.Tensor = False) -> TensorDict:
    """[n_envs, T, d] achieved goals as finished episodes (done at the last step)."""
    n, t = achieved.shape[:2]
    done = torch.zeros(n, t, 1, dtype=torch.bool)
    done[:, t - 1 :] = True
    success = torch.as_tensor(success).expand(n, t, 1) if not isinstance(success, torch.Tensor) else success
    return TensorDict(
        {("next", "achieved_goal"): achieved, ("next", "success"): success, ("next", "done"): done}, batch_size=[n, t]
    )


def starts(observation: torch.Tensor) -> TensorDict:
    return TensorDict({"observation": observation}, batch_size=observation.shape[:1])


def steps_away(observation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """1-D goals: minus the distance from the first observation entry, one step per unit."""
    return -(goal[:, 0] - observation[:, 0]).abs()


def test_targets_before_any_achieved_goal() -> None:
    proposer = MEGAProposer(TARGETS, gamma=0.98, horizon=50, seed=0)  # no value_fn needed yet
    goals = proposer.propose_at_reset(starts(torch.zeros(30, 8)))
    assert bool((goals[:, None] == TARGETS).all(-1).any(-1).all())
    proposer.observe(episodes(torch.zeros(1, 0, 2)))  # an empty batch changes nothing
    assert len(proposer.achieved) == 0 and not proposer.kde.ready


def test_hand_computed_choice() -> None:
    # 1-D achieved goals: six at 0, three at 1, one at 2, one at 5; value = -distance (steps); cutoff -3
    achieved = torch.tensor([0.0] * 6 + [1.0] * 3 + [2.0, 5.0]).reshape(1, 11, 1)
    proposer = MEGAProposer(torch.tensor([[9.0]]), gamma=0.98, horizon=50, candidates=300, kde_samples=2000, seed=0)
    proposer.attach_agent(value_fn=steps_away)
    proposer.observe(episodes(achieved))
    # from 0: 0, 1, 2 are viable (value >= -3), 5 is not; 2 is the rarest of them
    assert proposer.propose_at_reset(starts(torch.zeros(4, 1))).tolist() == [[2.0]] * 4
    # from 10 nothing is viable: the most reachable candidate, 5
    assert proposer.propose_at_reset(starts(torch.full((2, 1), 10.0))).tolist() == [[5.0]] * 2
    # each env its own start: from 4, 1, 2 and 5 are viable, 2 and 5 are equally rare (one sample each) and rarer than 1
    goal = proposer.propose_at_reset(starts(torch.tensor([[0.0], [4.0]])))
    assert goal[0].item() == 2.0 and goal[1].item() in (2.0, 5.0)


def test_mega_choice_rule() -> None:
    values = torch.tensor([[-1.0, -2.0, -9.0, -2.0], [-8.0, -5.0, -9.0, -4.0]])
    density = torch.tensor([[0.5, 0.1, -3.0, 0.1], [0.0, 1.0, -1.0, 2.0]])
    assert mega_choice(values, density, -3.0).tolist() == [1, 3]  # ties: the first; no viable: the highest value
    assert mega_choice(values, density, -100.0).tolist() == [2, 2]  # everything viable: the rarest
    with pytest.raises(ValueError, match="same shape"):
        mega_choice(values, density[:, :2], -3.0)


def reference_mega(proposer: MEGAProposer, observation: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """MEGA's proposal written out: the same draws, then candidate by candidate in Python floats."""
    stored = proposer.achieved.rows()["goal"]
    k, m = observation.shape[0], proposer.num_candidates
    index = torch.randint(len(proposer.achieved), (k, m), generator=generator)
    samples = proposer.kde.samples.tolist()
    mean, std = proposer.kde.mean, proposer.kde.std
    cutoff = proposer.cutoff.value  # the window is not full in this test: the cutoff does not move
    goals = []
    for i in range(k):
        best, best_density, best_value, fallback = None, math.inf, -math.inf, None
        for j in range(m):
            goal = stored[index[i, j]]
            value = float(value_fn(observation[i : i + 1], goal.unsqueeze(0)))
            density = slow_log_density(((goal - mean) / std).tolist(), samples, proposer.kde.bandwidth)
            if value >= cutoff and density < best_density - 1e-4:
                best, best_density = goal, density
            if value > best_value:
                best_value, fallback = value, goal
        goals.append(best if best is not None else fallback)
    return torch.stack(goals)


def test_matches_a_slow_reference() -> None:
    batch = grid_rollout_batch(n_envs=4, steps=30, seed=1)
    proposer = MEGAProposer(TARGETS, gamma=0.98, horizon=50, candidates=25, kde_samples=300, seed=2)
    proposer.attach_agent(value_fn=value_fn)
    proposer.observe(batch)
    observation = torch.zeros(6, 8)
    observation[:, :2] = torch.tensor([[0.0, 0.0], [0.1, -0.05], [0.3, 0.0], [0.32, 0.1], [0.8, 0.8], [-0.9, 0.2]])
    values = proposer.values(observation, proposer.achieved.rows()["goal"].expand(6, -1, -1))
    viable = (values >= proposer.cutoff.value).float().mean(1)
    assert viable[0] == 1 and 0 < viable[2] < 1 and viable[4] == 0  # all, some and no candidates viable
    generator = torch.Generator()
    generator.set_state(proposer.generator.get_state())
    expected = reference_mega(proposer, observation, generator)
    got = proposer.propose_at_reset(starts(observation))
    assert torch.allclose(got, expected)


def test_the_cutoff_follows_the_success_on_the_proposed_goals() -> None:
    proposer = MEGAProposer(torch.tensor([[9.0]]), gamma=0.98, horizon=50, candidates=20, seed=0)
    proposer.attach_agent(value_fn=steps_away)
    achieved = torch.linspace(0, 8, 40).reshape(10, 4, 1)
    proposer.observe(episodes(achieved, success=True))  # 10 successful episodes: the window is full
    assert proposer.cutoff.successes == [True] * 10
    goals = proposer.propose_at_reset(starts(torch.zeros(5, 1)))
    assert proposer.cutoff.value == -4.0  # allowed one step further
    assert bool((goals <= 4.0).all())  # and no goal beyond it
    unfinished = episodes(achieved[:3], success=True).exclude(("next", "done"))
    unfinished["collector", "traj_ids"] = torch.arange(3).unsqueeze(-1).expand(3, 4)
    unfinished["next", "done"] = torch.zeros(3, 4, 1, dtype=torch.bool)
    proposer.observe(unfinished)  # episodes that have not ended are not counted
    assert proposer.cutoff.successes == []


def test_masked_rows_and_missing_entries() -> None:
    proposer = MEGAProposer(TARGETS, gamma=0.98, horizon=50, seed=0)
    batch = episodes(torch.rand(2, 5, 2))
    batch["collector", "mask"] = torch.tensor([[True] * 5, [False] * 5])
    proposer.observe(batch)
    assert len(proposer.achieved) == 5 and proposer.cutoff.successes == [False]
    for key in [("next", "achieved_goal"), ("next", "success")]:
        with pytest.raises(KeyError, match=str(key[1])):
            proposer.observe(episodes(torch.rand(2, 5, 2)).exclude(key))
    assert len(proposer.achieved) == 5  # failed observations change nothing
    bad = episodes(torch.rand(2, 5, 2))
    bad["next", "achieved_goal"][0, 1, 0] = float("nan")
    with pytest.raises(ValueError, match="finite"):
        proposer.observe(bad)
    with pytest.raises(RuntimeError, match="needs the agent's value_fn"):
        proposer.propose_at_reset(starts(torch.zeros(2, 8)))
    with pytest.raises(KeyError, match="reads"):
        proposer.propose_at_reset(TensorDict({"obs": torch.zeros(2, 8)}, batch_size=[2]))
    with pytest.raises(RuntimeError, match="propose_at_reset"):
        proposer.propose(2)
    proposer.attach_agent(value_fn=lambda s, g: torch.zeros(3))
    with pytest.raises(RuntimeError, match="value_fn.*returned"):
        proposer.propose_at_reset(starts(torch.zeros(2, 8)))
    proposer.attach_agent(value_fn=lambda s, g: torch.full((len(g),), float("nan")))
    with pytest.raises(RuntimeError, match="NaN"):
        proposer.propose_at_reset(starts(torch.zeros(2, 8)))


def test_state_round_trip() -> None:
    def make(seed: int) -> MEGAProposer:
        proposer = MEGAProposer(TARGETS, gamma=0.98, horizon=50, candidates=30, kde_samples=200, seed=seed)
        return proposer.attach_agent(value_fn=value_fn)

    proposer = make(0)
    proposer.observe(grid_rollout_batch(seed=0))
    proposer.observe(grid_rollout_batch(seed=1))
    state = proposer.state_dict()
    observation = torch.rand(6, 8) * 0.2
    expected = proposer.propose_at_reset(starts(observation))
    restored = make(7)
    restored.load_state_dict(state)
    assert torch.equal(restored.propose_at_reset(starts(observation)), expected)
    batch = grid_rollout_batch(seed=2)
    proposer.observe(batch)
    restored.observe(batch)  # the KDE is refitted from the same draws
    assert torch.equal(restored.kde.samples, proposer.kde.samples)
    assert torch.equal(restored.propose_at_reset(starts(observation)), proposer.propose_at_reset(starts(observation)))
    with pytest.raises(ValueError, match="targets"):
        MEGAProposer(TARGETS[:1], gamma=0.98, horizon=50).load_state_dict(state)
    with pytest.raises(ValueError, match="expects a dict"):
        restored.load_state_dict({"rng_state": state["rng_state"]})


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"targets": torch.zeros(0, 2)}, "targets must hold"),
        ({"targets": [[0.0, 1.0]]}, "targets must be a torch.Tensor"),
        ({"gamma": 0.0}, "gamma"),
        ({"horizon": 0}, "horizon"),
        ({"candidates": 0}, "candidates"),
        ({"kde_samples": 0}, "kde_samples"),
        ({"bandwidth": 0.0}, "bandwidth"),
        ({"initial_cutoff": float("inf")}, "initial_cutoff"),
        ({"cutoff_window": 0}, "cutoff_window"),
        ({"cutoff_low": 0.8}, "cutoff_low must be < cutoff_high"),
        ({"cutoff_high": 2.0}, "cutoff_high"),
        ({"buffer_size": 0}, "capacity"),
        ({"seed": 1.5}, "seed"),
    ],
)
def test_rejects_bad_arguments(kwargs: dict, match: str) -> None:
    arguments = {"targets": TARGETS, "gamma": 0.98, "horizon": 50, **kwargs}
    with pytest.raises((TypeError, ValueError), match=match):
        MEGAProposer(arguments.pop("targets"), **arguments)


def make_ready() -> MEGAProposer:
    """A MEGA proposer that has seen random CrossGrid episodes, with a value function."""
    proposer = MEGAProposer(TARGETS, gamma=0.98, horizon=10, candidates=20, kde_samples=200, seed=0)
    proposer.attach_agent(value_fn=value_fn)
    proposer.observe(grid_rollout_batch(seed=3))
    return proposer


@pytest.mark.parametrize("check", sorted(BATTERY))
def test_transform_battery(check: str) -> None:
    BATTERY[check](make_ready)
