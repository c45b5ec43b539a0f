"""Tests of the HER L2 (nearest achieved goal) proposer."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from dcg.proposers import NearestAchievedGoalProposer

TARGETS = torch.tensor([[0.95, 0.0], [0.0, 0.95], [-0.95, -0.95]])


def batch(achieved: torch.Tensor) -> TensorDict:
    return TensorDict({("next", "achieved_goal"): achieved}, achieved.shape[:-1])


def test_targets_while_the_pool_is_empty() -> None:
    proposer = NearestAchievedGoalProposer(TARGETS, seed=0)
    goals = proposer.propose(30)
    assert bool((goals[:, None] == TARGETS).all(-1).any(-1).all())
    proposer.observe(batch(torch.empty(0, 2)))  # an empty batch changes nothing
    assert proposer.pool.shape == (0, 2)


def test_picks_the_nearest_achieved_goal() -> None:
    g = torch.Generator().manual_seed(0)
    achieved = torch.rand(4, 25, 2, generator=g) * 2 - 1
    proposer = NearestAchievedGoalProposer(TARGETS, seed=1)
    proposer.observe(batch(achieved))
    pool = achieved.reshape(-1, 2)
    nearest = torch.stack([pool[(pool - t).norm(dim=-1).argmin()] for t in TARGETS])
    goals = proposer.propose(200)
    assert bool((goals[:, None] == nearest).all(-1).any(-1).all())  # always one of the three nearest goals
    assert len(goals.unique(dim=0)) == 3  # and each target's nearest is used
    # the same with tiny chunks of the distance matrix
    chunked = NearestAchievedGoalProposer(TARGETS, seed=1)
    chunked.CHUNK = 1
    chunked.observe(batch(achieved))
    assert torch.equal(chunked.propose(200), goals)


def test_pool_is_replaced_and_subsampled() -> None:
    proposer = NearestAchievedGoalProposer(TARGETS, pool_size=10, seed=0)
    proposer.observe(batch(torch.zeros(3, 2)))
    assert proposer.pool.shape == (3, 2)
    achieved = torch.rand(50, 2)
    proposer.observe(batch(achieved))
    assert proposer.pool.shape == (10, 2)
    assert bool((proposer.pool[:, None] == achieved).all(-1).any(-1).all())  # only the latest batch
    assert len(proposer.pool.unique(dim=0)) == 10  # without replacement


def test_state_round_trip() -> None:
    proposer = NearestAchievedGoalProposer(TARGETS, seed=0)
    proposer.observe(batch(torch.rand(2, 10, 2)))
    state = proposer.state_dict()
    expected = proposer.propose(20)
    restored = NearestAchievedGoalProposer(TARGETS, seed=5)
    restored.load_state_dict(state)
    assert torch.equal(restored.pool, proposer.pool)
    assert torch.equal(restored.propose(20), expected)
    with pytest.raises(ValueError, match="targets"):
        NearestAchievedGoalProposer(TARGETS[:1]).load_state_dict(state)


def test_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError, match="targets must hold"):
        NearestAchievedGoalProposer(torch.empty(0, 2))
    with pytest.raises(ValueError, match="targets must be 2-D"):
        NearestAchievedGoalProposer(torch.zeros(2))
    with pytest.raises(ValueError, match="targets must be finite"):
        NearestAchievedGoalProposer(torch.tensor([[float("nan"), 0.0]]))
    with pytest.raises(ValueError, match="pool_size"):
        NearestAchievedGoalProposer(TARGETS, pool_size=0)
    proposer = NearestAchievedGoalProposer(TARGETS)
    with pytest.raises(KeyError, match="achieved_goal"):
        proposer.observe(TensorDict({"achieved_goal": torch.zeros(3, 2)}, [3]))
    with pytest.raises(ValueError, match="finite"):
        proposer.observe(batch(torch.tensor([[0.0, float("nan")]])))
    with pytest.raises(ValueError, match="goal_dim"):
        proposer.observe(batch(torch.zeros(3, 3)))
