"""Tests of the OMEGA goal proposer: the mixing rule (alpha) against a slow reference, the mix of desired and MEGA
goals, checkpointing, argument checks and the transform battery with ResetGoal."""

from __future__ import annotations

import math

import pytest
import torch

from dcg.proposers import MEGAProposer, OMEGAProposer, omega_alpha
from tests.modules.test_kde import slow_log_density
from tests.proposers.battery import BATTERY, grid_rollout_batch, value_fn
from tests.proposers.test_mega import starts

NEAR = torch.tensor([[0.05, 0.0], [0.0, 0.05]])  # targets next to the grid's start: viable from it
FAR = torch.tensor([[0.95, 0.0], [0.92, 0.1]])  # far beyond the first cutoff


def make(targets: torch.Tensor = NEAR, seed: int = 0, **kwargs) -> OMEGAProposer:
    proposer = OMEGAProposer(targets, gamma=0.98, horizon=50, candidates=20, kde_samples=200, seed=seed, **kwargs)
    return proposer.attach_agent(value_fn=value_fn)


def test_alpha_rule() -> None:
    # beta + KL below 1: alpha = 1; above: 1 / (beta + KL)
    assert omega_alpha(torch.tensor([0.0]), torch.tensor([-2.0])) == 1.0
    assert omega_alpha(torch.tensor([2.0, 0.0]), torch.tensor([-5.0, -7.0])) == pytest.approx(1 / 4)
    assert omega_alpha(torch.tensor([2.0]), torch.tensor([-5.0]), beta=0.0) == pytest.approx(1 / 7)


def test_alpha_matches_a_slow_reference() -> None:
    proposer = make(FAR, desired_samples=40)
    assert proposer.alpha == 0.0  # no estimate yet: MEGA's goals only
    batch = grid_rollout_batch(seed=1)
    generator = torch.Generator()
    generator.set_state(proposer.generator.get_state())
    proposer.observe(batch)
    # the same draws: the achieved-goal KDE's samples, then the desired samples
    achieved = batch["next", "achieved_goal"].reshape(-1, 2)
    kde_rows = achieved[torch.randint(len(achieved), (200,), generator=generator)]
    desired = FAR[torch.randint(2, (40,), generator=generator)]
    mean, std = kde_rows.mean(0), kde_rows.std(0, unbiased=False) + 1e-4
    z_ag, z_dg = ((kde_rows - mean) / std).tolist(), ((desired - mean) / std).tolist()
    log_p_dg = sum(slow_log_density(g, z_dg, 0.1) for g in z_dg) / 40
    log_p_ag = sum(slow_log_density(g, z_ag, 0.1) for g in z_dg) / 40
    expected = 1 / max(-3.0 + log_p_dg - log_p_ag, 1.0)
    assert proposer.alpha == pytest.approx(expected, rel=1e-4)
    assert 0 < proposer.alpha < 0.05  # the targets are far from what random actions reach


def test_mixes_viable_desired_goals_with_probability_alpha() -> None:
    observation = torch.zeros(4000, 8)  # all at the grid's start
    proposer = make(NEAR)
    proposer.observe(grid_rollout_batch(seed=2))
    state = proposer.state_dict()
    # alpha = 0: MEGA's goals, exactly those MEGA gives from the same state
    mega = MEGAProposer(NEAR, gamma=0.98, horizon=50, candidates=20, kde_samples=200).attach_agent(value_fn=value_fn)
    mega.load_state_dict(state)
    omega = make(NEAR)
    omega.load_state_dict(state)
    omega.alpha = 0.0
    first = starts(observation[:50])
    assert torch.equal(omega.propose_at_reset(first), mega.propose_at_reset(first))
    # alpha = 0.3: about 30 % targets (they are viable), the rest MEGA's
    omega.load_state_dict(state)
    omega.alpha = 0.3
    goals = omega.propose_at_reset(starts(observation))
    is_target = (goals[:, None] == NEAR).all(-1).any(-1)
    assert abs(float(is_target.float().mean()) - 0.3) < 4 * math.sqrt(0.3 * 0.7 / 4000) + 0.01
    # alpha = 1 with unreachable targets (value below the cutoff): MEGA's goals all the same
    far = make(FAR)
    far.load_state_dict({**state, "num_targets": 2})
    far.alpha = 1.0
    goals = far.propose_at_reset(starts(observation[:200]))
    assert not bool((goals[:, None] == FAR).all(-1).any(-1).any())


def test_state_round_trip() -> None:
    proposer = make(NEAR)
    proposer.observe(grid_rollout_batch(seed=0))
    state = proposer.state_dict()
    assert state["alpha"] == proposer.alpha
    observation = torch.zeros(30, 8)
    expected = proposer.propose_at_reset(starts(observation))
    restored = make(NEAR, seed=5)
    restored.load_state_dict(state)
    assert restored.alpha == proposer.alpha
    assert torch.equal(restored.propose_at_reset(starts(observation)), expected)
    assert "alpha=" in repr(restored)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"beta": float("nan")}, "beta"),
        ({"beta": "3"}, "beta"),
        ({"desired_samples": 0}, "desired_samples"),
        ({"candidates": 0}, "candidates"),
        ({"gamma": 2.0}, "gamma"),
    ],
)
def test_rejects_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises((TypeError, ValueError), match=match):
        OMEGAProposer(NEAR, **{"gamma": 0.98, "horizon": 50, **kwargs})


def test_gamma_and_horizon_are_required() -> None:
    with pytest.raises(TypeError, match="gamma"):
        OMEGAProposer(NEAR)


def make_ready() -> OMEGAProposer:
    proposer = make(NEAR)
    proposer.observe(grid_rollout_batch(seed=3))
    proposer.alpha = 0.5  # both kinds of goals
    return proposer


@pytest.mark.parametrize("check", sorted(BATTERY))
def test_transform_battery(check: str) -> None:
    BATTERY[check](make_ready)
