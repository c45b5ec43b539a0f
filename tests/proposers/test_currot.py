"""Tests of the CURROT goal proposer: its ball of candidate steps, its particle update against a written-out
reference, its behaviour under a performance constraint, checkpointing, argument checks and the ResetGoal battery."""

from __future__ import annotations

import math

import pytest
import torch
from scipy.optimize import linear_sum_assignment
from tensordict import TensorDict

from dcg.proposers import CURROTProposer, sample_ball, sliced_wasserstein
from tests.proposers.battery import BATTERY, grid_rollout_batch

TARGETS = torch.tensor([[0.9, 0.0], [0.85, 0.1], [0.95, -0.1]])


def make(particles: int = 60, seed: int = 0, **kwargs) -> CURROTProposer:
    init = torch.rand(particles, 2, generator=torch.Generator().manual_seed(seed)) * 0.1 - 0.05  # around the start
    defaults = {"low": -1, "high": 1, "epsilon": 0.01, "episodes_per_update": 20, "ball_samples": 50, "seed": seed}
    return CURROTProposer(TARGETS, init, **{**defaults, **kwargs})


def episodes(goals: torch.Tensor, success: torch.Tensor) -> TensorDict:
    """One-step finished episodes with the given goals and successes."""
    n = goals.shape[0]
    return TensorDict(
        {
            "desired_goal": goals.reshape(n, 1, -1),
            ("next", "success"): success.reshape(n, 1, 1),
            ("next", "done"): torch.ones(n, 1, 1, dtype=torch.bool),
        },
        batch_size=[n, 1],
    )


def test_sample_ball() -> None:
    g = torch.Generator().manual_seed(0)
    samples = torch.tensor([[0.0, 0.0], [0.0, 0.0], [0.5, 0.5], [0.9, 0.9]], dtype=torch.float64)
    destinations = torch.tensor([[1.0, 0.0], [1.0, 0.0], [0.5, 0.55], [2.0, 2.0]], dtype=torch.float64)
    half = torch.tensor([True, False, True, True])
    low, high = -torch.ones(2, dtype=torch.float64), torch.ones(2, dtype=torch.float64)
    candidates = sample_ball(samples, destinations, 0.2, low, high, half_ball=half, n=2000, generator=g)
    steps = candidates - samples[:, None]
    radius = steps.norm(dim=-1)
    assert bool((radius[:3] <= 0.2 + 1e-9).all())
    assert bool((radius[2] <= 0.05 + 1e-9).all())  # no further than the destination
    heading = (steps * (destinations - samples)[:, None]).sum(-1)
    assert bool((heading[0] >= -1e-12).all())  # the half ball facing the destination
    assert float((heading[1] < 0).double().mean()) == pytest.approx(0.5, abs=0.05)  # a full ball
    assert bool((candidates[3] <= 1).all())  # clipped to the box
    # uniform in the ball: the mean radius of a 2-D ball is 2/3 of its radius
    assert radius[1].mean().item() == pytest.approx(0.2 * 2 / 3, rel=0.05)
    # a particle at its destination stays there (no division by zero)
    still = sample_ball(samples[:1], samples[:1], 0.2, low, high, n=5)
    assert torch.equal(still, samples[:1, None].expand(1, 5, 2))


def test_propose_draws_jittered_particles() -> None:
    proposer = make(particles=4, episodes_per_update=2)
    proposer.particles = torch.tensor([[-0.5, 0.0], [0.0, 0.5], [0.5, 0.0], [1.0, 1.0]], dtype=torch.float64)
    goals = proposer.propose(8000)
    distance, index = torch.cdist(goals.double(), proposer.particles).min(1)
    assert bool((distance <= math.sqrt(2) * 2e-3 + 1e-7).all())  # a jitter of 1e-3 (high - low) per dimension
    assert bool((goals <= 1).all())  # clipped at the box
    counts = index.bincount(minlength=4).double()
    assert float(((counts - 2000) ** 2 / 2000).sum()) < 16.27  # uniform over the particles (chi-square, 3 dof)


def reference_move(proposer: CURROTProposer, model, success: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """One particle update written out: replacement, destinations, candidates, choice one by one."""
    start = proposer.particles.clone()
    reached = torch.tensor([float(model(p[None])[0]) >= proposer.perf_lb for p in start])
    low_idx = [i for i in range(len(start)) if not reached[i]]
    if low_idx:
        valid = torch.tensor([float(model(s[None])[0]) >= proposer.perf_lb for s in success])
        pool, pool_valid = (success[valid], torch.ones(int(valid.sum()), dtype=torch.bool))
        if int(valid.sum()) < len(low_idx):
            pool, pool_valid = success, valid
        costs = [[float(((start[i] - s) ** 2).sum()) for s in pool] for i in low_idx]
        _, cols = linear_sum_assignment(costs)
        for i, c in zip(low_idx, cols, strict=True):
            start[i], reached[i] = pool[c], pool_valid[c]
    targets = proposer.targets[torch.randint(proposer.num_targets, (len(start),), generator=generator)]
    _, movements = sliced_wasserstein(start, targets, proposer.projections, generator=generator)
    destinations = start + movements
    candidates = sample_ball(
        start, destinations, proposer.radius, proposer.low, proposer.high, half_ball=reached,
        n=proposer.ball_samples, generator=generator,
    )  # fmt: skip
    new = []
    for i in range(len(start)):
        performance = [float(model(c[None])[0]) for c in candidates[i]]
        distance = [float((c - destinations[i]).norm()) for c in candidates[i]]
        feasible = [j for j, p in enumerate(performance) if p > proposer.perf_lb]
        if feasible:
            j = min(feasible, key=lambda j: (distance[j], j))
        else:
            j = max(range(len(performance)), key=lambda j: (performance[j], -j))
        new.append(candidates[i, j])
    return torch.stack(new)


def test_the_update_matches_a_written_out_reference() -> None:
    def model(x: torch.Tensor) -> torch.Tensor:  # succeeds left of x = 0 only
        return (x[..., 0] < 0.0).double()

    proposer = make(particles=12, ball_samples=30, episodes_per_update=5)
    g = torch.Generator().manual_seed(5)
    success = (torch.rand(12, 2, generator=g, dtype=torch.float64) - 0.5) * 0.2  # some left of 0, some right
    assert 0 < int((proposer.particles[:, 0] < 0.0).sum()) < 12  # some particles to replace, some to keep
    generator = torch.Generator()
    generator.set_state(proposer.generator.get_state())
    expected = reference_move(proposer, model, success, generator)
    proposer._move(model, success.clone())
    assert torch.allclose(proposer.particles, expected)


def run(proposer: CURROTProposer, succeeds, updates: int) -> None:
    """Episodes on the proposer's goals, succeeding where ``succeeds(goals)``, for ``updates`` updates."""
    for _ in range(updates):
        goals = proposer.propose(proposer.episodes_per_update)
        proposer.observe(episodes(goals, succeeds(goals)))


def distance_to_targets(particles: torch.Tensor) -> float:
    return float(torch.cdist(particles.float(), TARGETS).min(1).values.mean())


def test_moves_to_the_targets_when_everything_succeeds() -> None:
    proposer = make(particles=60, epsilon=0.01)  # steps of at most 0.1
    before = proposer.particles.clone()
    run(proposer, lambda g: torch.ones(len(g), dtype=torch.bool), 1)
    assert proposer.updates == 1 and proposer.threshold_reached
    assert float((proposer.particles - before).norm(dim=-1).max()) <= 0.1 + 1e-9  # within the trust region
    run(proposer, lambda g: torch.ones(len(g), dtype=torch.bool), 19)
    assert distance_to_targets(proposer.particles) < 0.1  # from 0.9 away


def test_stays_where_the_learner_succeeds() -> None:
    proposer = make(particles=60, epsilon=0.01)
    run(proposer, lambda g: g[:, 0] < 0.3, 30)  # a wall at x = 0.3 that the learner cannot pass
    x = proposer.particles[:, 0]
    assert float(x.mean()) > 0.1  # the particles moved towards the targets
    assert float((x < 0.45).double().mean()) > 0.8  # but stay (mostly) where the learner succeeds
    assert distance_to_targets(proposer.particles) > 0.4


def test_updates_every_episodes_per_update_finished_episodes() -> None:
    proposer = make(episodes_per_update=20)
    goals = proposer.propose(15)
    proposer.observe(episodes(goals, torch.ones(15, dtype=torch.bool)))
    assert proposer.updates == 0 and proposer.pending_returns.shape == (15,)
    unfinished = episodes(goals[:10], torch.ones(10, dtype=torch.bool))
    unfinished["next", "done"] = torch.zeros(10, 1, 1, dtype=torch.bool)
    proposer.observe(unfinished)  # episodes that have not ended are not filed
    assert proposer.pending_returns.shape == (15,)
    proposer.observe(episodes(goals[:10], torch.zeros(10, dtype=torch.bool)))
    assert proposer.updates == 1 and proposer.pending_returns.shape == (5,)  # 20 filed, 5 wait
    assert torch.equal(proposer.pending_contexts, goals[5:10].double())  # the behavioural goals of the latest
    with pytest.raises(KeyError, match="desired_goal"):
        proposer.observe(episodes(goals, torch.ones(15, dtype=torch.bool)).exclude("desired_goal"))
    with pytest.raises(KeyError, match="success"):
        proposer.observe(episodes(goals, torch.ones(15, dtype=torch.bool)).exclude(("next", "success")))


def test_state_round_trip() -> None:
    proposer = make()
    run(proposer, lambda g: g[:, 0] < 0.3, 3)
    proposer.observe(episodes(proposer.propose(7), torch.ones(7, dtype=torch.bool)))  # pending episodes too
    state = proposer.state_dict()
    expected = proposer.propose(30)
    restored = make(seed=3)
    restored.load_state_dict(state)
    assert torch.equal(restored.propose(30), expected)
    goals = proposer.propose(40)
    assert torch.equal(restored.propose(40), goals)
    for p in (proposer, restored):
        p.observe(episodes(goals, goals[:, 0] < 0.3))
    assert restored.updates == proposer.updates == 5
    assert torch.equal(restored.particles, proposer.particles)
    with pytest.raises(ValueError, match="particles of shape"):
        make(particles=30).load_state_dict(state)
    with pytest.raises(ValueError, match="expects a dict"):
        restored.load_state_dict({"rng_state": state["rng_state"]})


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"epsilon": 0.0}, "epsilon"),
        ({"perf_lb": 1.5}, "perf_lb"),
        ({"episodes_per_update": 0}, "episodes_per_update"),
        ({"episodes_per_update": 60}, "below the number of particles"),
        ({"ball_samples": 0}, "ball_samples"),
        ({"projections": 0}, "projections"),
        ({"low": 1, "high": -1}, "high must be > low"),
        ({"particles": 1}, "at least 2 particles"),
    ],
)
def test_rejects_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises((TypeError, ValueError), match=match):
        make(**kwargs)


def test_rejects_bad_samples() -> None:
    with pytest.raises(ValueError, match="init_samples must have goal_dim 2"):
        CURROTProposer(TARGETS, torch.zeros(5, 3), low=-1, high=1, epsilon=0.01)
    with pytest.raises(ValueError, match="targets must be finite"):
        CURROTProposer(torch.tensor([[math.nan, 0.0]]), torch.zeros(5, 2), low=-1, high=1, epsilon=0.01)


def make_ready() -> CURROTProposer:
    proposer = make(particles=40, episodes_per_update=8)
    proposer.observe(grid_rollout_batch(n_envs=4, steps=20, seed=3))  # 4 episodes filed, no update yet
    run(proposer, lambda g: g[:, 0] < 0.3, 2)
    return proposer


@pytest.mark.parametrize("check", sorted(BATTERY))
def test_transform_battery(check: str) -> None:
    BATTERY[check](make_ready)
