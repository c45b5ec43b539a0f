"""Tests of Directed GoalGAN: the selection by rating and the proposer."""

from __future__ import annotations

import io
from collections.abc import Iterator

import pytest
import torch
from tensordict import TensorDict

from dcg.modules import TargetDiscriminator
from dcg.proposers import DirectedGoalGANProposer, select_by_rating

TARGETS = torch.tensor([[0.95, 0.0], [0.92, 0.1], [0.98, -0.1]])


@pytest.fixture(autouse=True)
def one_thread() -> Iterator[None]:
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


class XRating(TargetDiscriminator):
    """A known monotone rating, ``sigmoid(4 x)``; ``fit`` and ``pretrain`` record their calls instead of training."""

    def __init__(self) -> None:
        super().__init__(2, hidden=(4,))
        self.fit_calls: list[tuple[torch.Tensor, torch.Tensor, dict]] = []
        self.pretrain_calls: list[tuple[torch.Tensor, torch.Tensor, dict]] = []

    def rate(self, goals: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(4 * goals[:, 0])

    def fit(self, targets: torch.Tensor, negatives: torch.Tensor, **kwargs) -> dict[str, float]:
        self.fit_calls.append((targets.clone(), negatives.clone(), kwargs))
        return {"loss": 0.0, "accuracy": 1.0}

    def pretrain(self, states: torch.Tensor, targets: torch.Tensor, **kwargs) -> dict[str, float]:
        self.pretrain_calls.append((states.clone(), targets.clone(), kwargs))
        return {"loss": 0.0, "accuracy": 1.0}


def make(discriminator: TargetDiscriminator | None = None, **kwargs) -> DirectedGoalGANProposer:
    kwargs.setdefault("goals_per_iteration", 20)
    kwargs.setdefault("gan_iterations", 2)
    kwargs.setdefault("seed", 0)
    kwargs.setdefault("low", -1.0)
    kwargs.setdefault("high", 1.0)
    return DirectedGoalGANProposer(discriminator or XRating(), kwargs.pop("targets", TARGETS), **kwargs)


# -- select_by_rating ------------------------------------------------------------------------------------------------
def test_selection_takes_exactly_the_best_and_a_uniform_rest() -> None:
    k, n, eps = 16, 8, 0.5
    candidates = torch.arange(float(k)).unsqueeze(-1)
    ratings = torch.rand(k, generator=torch.Generator().manual_seed(0))
    best = torch.argsort(ratings, descending=True)[:4]
    others = torch.argsort(ratings, descending=True)[4:]
    counts = torch.zeros(k)
    g = torch.Generator().manual_seed(1)
    draws = 2000
    for _ in range(draws):
        selected = select_by_rating(candidates, ratings, n, eps, g).squeeze(-1).long()
        assert torch.equal(selected[:4], best)  # the top eps * n, in decreasing rating
        assert selected.unique().numel() == n  # no candidate twice
        assert not bool(torch.isin(selected[4:], best).any())  # the rest comes from the others
        counts[selected[4:]] += 1
    # every other candidate is drawn with probability 4 / 12 (std of a count about 21)
    assert torch.allclose(counts[others], torch.full((12,), draws * 4 / 12), atol=90), counts[others]


def test_selection_edge_cases() -> None:
    candidates = torch.arange(10.0).unsqueeze(-1)
    ratings = torch.tensor([0.3, 0.9, 0.1, 0.5, 0.7, 0.2, 0.8, 0.0, 0.6, 0.4])
    # eps = 1: exactly the n best, whatever the generator
    for seed in range(3):
        selected = select_by_rating(candidates, ratings, 4, 1.0, torch.Generator().manual_seed(seed))
        assert selected.squeeze(-1).tolist() == [1.0, 6.0, 4.0, 8.0]
    # eps = 0: uniform over all candidates, the best included
    counts = torch.zeros(10)
    g = torch.Generator().manual_seed(0)
    for _ in range(1000):
        counts[select_by_rating(candidates, ratings, 3, 0.0, g).squeeze(-1).long()] += 1
    assert torch.allclose(counts, torch.full((10,), 300.0), atol=60), counts
    # n = k: every candidate once; n = 0: none
    assert sorted(select_by_rating(candidates, ratings, 10, 0.5).squeeze(-1).tolist()) == candidates.squeeze().tolist()
    assert select_by_rating(candidates, ratings, 0, 0.5).shape == (0, 1)
    # round(eps * n) rounds half up: 0.5 * 5 = 2.5 -> 3 best; 0.75 * 150 = 112.5 -> 113
    selected = select_by_rating(candidates, ratings, 5, 0.5, torch.Generator().manual_seed(0)).squeeze(-1)
    assert selected[:3].tolist() == [1.0, 6.0, 4.0] and selected.unique().numel() == 5
    many = torch.arange(300.0)
    top = select_by_rating(many.unsqueeze(-1), many, 150, 0.75).squeeze(-1)
    assert top[:113].tolist() == many.flip(0)[:113].tolist() and bool((top[113:] < 187).all())
    # ties: the earlier candidate first
    assert select_by_rating(candidates, torch.zeros(10), 3, 1.0).squeeze(-1).tolist() == [0.0, 1.0, 2.0]


def test_selection_bad_arguments() -> None:
    candidates, ratings = torch.zeros(5, 2), torch.zeros(5)
    for eps in (-0.1, 1.1, float("nan"), True, "0.5"):
        with pytest.raises(ValueError, match="eps must be a number in"):
            select_by_rating(candidates, ratings, 2, eps)
    with pytest.raises(ValueError, match="n must be <="):
        select_by_rating(candidates, ratings, 6, 0.5)
    with pytest.raises(ValueError, match="ratings must have shape"):
        select_by_rating(candidates, torch.zeros(4), 2, 0.5)
    with pytest.raises(ValueError, match="ratings must be finite"):
        select_by_rating(candidates, torch.full((5,), float("nan")), 2, 0.5)
    with pytest.raises(ValueError, match="candidates must be"):
        select_by_rating(torch.zeros(5), ratings, 2, 0.5)


# -- the proposer ----------------------------------------------------------------------------------------------------
def test_goal_set_is_selected_from_the_candidates_by_rating() -> None:
    proposer = make(goals_per_iteration=20, num_candidates=60, eps=0.75)
    ratings = proposer.goal_set_ratings
    best = proposer.goal_set_is_best
    assert int(best.sum()) == 15 and bool(best[:15].all())
    assert torch.allclose(ratings, torch.sigmoid(4 * proposer.goal_set[:, 0]))
    assert bool((ratings[:15].diff() <= 0).all())  # best first, decreasing
    assert float(ratings[:15].min()) >= float(ratings[15:].max())  # the rest is rated no higher
    # the directed set leans towards the targets (x near 1) compared with the undirected candidates
    assert float(proposer.goal_set[:, 0].mean()) > float(proposer._generate(60)[:, 0].mean())
    goals = proposer.propose(20)
    assert torch.equal(torch.unique(goals, dim=0), torch.unique(proposer.goal_set, dim=0))


def test_observe_trains_the_discriminator_on_targets_against_the_goals_used() -> None:
    discriminator = XRating()
    proposer = make(discriminator, goals_per_iteration=6, discriminator_steps=7, discriminator_batch_size=16)
    goals = proposer.propose(6)
    success = torch.zeros(6, 3, 1, dtype=torch.bool)
    success[:2, 1] = True
    done = torch.zeros(6, 3, 1, dtype=torch.bool)
    done[:, -1] = True
    batch = TensorDict(
        {
            "desired_goal": goals[:, None].expand(6, 3, 2),
            ("next", "success"): success,
            ("next", "done"): done,
            ("collector", "traj_ids"): torch.arange(6)[:, None].expand(6, 3),
        },
        batch_size=[6, 3],
    )
    proposer.observe(batch)
    (targets, negatives, kwargs) = discriminator.fit_calls[-1]
    assert torch.equal(targets, TARGETS)
    assert torch.equal(negatives, proposer.last_goals) and torch.equal(torch.unique(goals, dim=0), negatives)
    assert kwargs["steps"] == 7 and kwargs["batch_size"] == 16 and kwargs["generator"] is proposer.generator
    assert proposer.last_fit == {"loss": 0.0, "accuracy": 1.0}
    # train_discriminator=False leaves it alone
    quiet = XRating()
    make(quiet, goals_per_iteration=6, train_discriminator=False).observe(batch)
    assert quiet.fit_calls == []


def test_pretrain_pretrains_gan_and_discriminator() -> None:
    discriminator = XRating()
    proposer = make(discriminator)
    states = 0.05 * torch.randn(30, 2)
    proposer.pretrain(states, iterations=2)
    (seen_states, targets, kwargs) = discriminator.pretrain_calls[-1]
    assert torch.equal(seen_states, states) and torch.equal(targets, TARGETS)
    assert kwargs["steps"] == 100 and kwargs["batch_size"] == 128


def test_with_a_real_discriminator_and_state_round_trip() -> None:
    torch.manual_seed(0)
    proposer = make(TargetDiscriminator(2), goals_per_iteration=10, discriminator_steps=20)
    proposer.pretrain(0.05 * torch.randn(30, 2, generator=torch.Generator().manual_seed(0)))
    assert proposer.last_fit is not None and proposer.last_fit["accuracy"] > 0.9
    proposer.propose(3)
    buffer = io.BytesIO()
    torch.save(proposer.state_dict(), buffer)
    buffer.seek(0)
    torch.manual_seed(1)
    other = make(TargetDiscriminator(2), goals_per_iteration=10, discriminator_steps=20, seed=9)
    other.load_state_dict(torch.load(buffer, weights_only=False))
    assert torch.equal(other.propose(15), proposer.propose(15))
    assert torch.equal(other.goal_set_ratings, proposer.goal_set_ratings)
    states = torch.rand(20, 2, generator=torch.Generator().manual_seed(3))
    for p in (proposer, other):
        p.pretrain(states, iterations=2)
    assert torch.equal(other.propose(10), proposer.propose(10))
    assert torch.allclose(other.discriminator.rate(states), proposer.discriminator.rate(states))
    with pytest.raises(ValueError, match="targets"):
        make(targets=TARGETS[:2]).load_state_dict(proposer.state_dict())


def test_bad_arguments_name_the_argument() -> None:
    for eps in (-0.5, 1.5, None):
        with pytest.raises(ValueError, match="eps must be a number in"):
            make(eps=eps)
    with pytest.raises(ValueError, match="r_min must be < r_max"):
        make(r_min=0.5, r_max=0.5)
    with pytest.raises(ValueError, match="r_min must be < r_max"):
        make(r_min=0.9, r_max=0.1)
    with pytest.raises(ValueError, match="targets must hold at least one goal"):
        make(targets=torch.empty(0, 2))
    with pytest.raises(TypeError, match="targets"):
        make(targets=[[0.0, 0.0]])
    with pytest.raises(ValueError, match="num_candidates must be >= goals_per_iteration"):
        make(goals_per_iteration=20, num_candidates=10)
    with pytest.raises(ValueError, match="goal_dim mismatch"):
        make(TargetDiscriminator(3))
    with pytest.raises(TypeError, match="rate"):
        make(object())  # type: ignore[arg-type]
