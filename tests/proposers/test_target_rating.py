"""Tests of :class:`dcg.proposers.TargetRating`: rating, learning, selecting and sampling by rating, checkpointing."""

from __future__ import annotations

import pytest
import torch

from dcg.modules import TargetDiscriminator
from dcg.proposers import TargetRating

TARGETS = torch.tensor([[0.95, 0.0], [0.92, 0.1], [0.98, -0.1]])


class Recorder:
    """A discriminator-like object with a known rating (``x``) that records its ``fit`` / ``pretrain`` calls."""

    goal_dim = 2

    def __init__(self, *, with_pretrain: bool = True) -> None:
        self.calls: list[tuple[str, torch.Tensor, torch.Tensor, dict]] = []
        if with_pretrain:
            self.pretrain = self._pretrain

    def rate(self, goals: torch.Tensor) -> torch.Tensor:
        return goals[:, 0]

    def fit(self, targets: torch.Tensor, negatives: torch.Tensor, **kwargs) -> dict[str, float]:
        self.calls.append(("fit", targets, negatives, kwargs))
        return {"accuracy": 0.5}

    def _pretrain(self, states: torch.Tensor, targets: torch.Tensor, **kwargs) -> dict[str, float]:
        self.calls.append(("pretrain", states, targets, kwargs))
        return {"accuracy": 0.75}


# -- selecting: the best round(eps n), then a uniform rest ------------------------------------------------------
def test_select_takes_the_best_then_the_others_drawn_by_the_generator() -> None:
    ratings = torch.tensor([0.1, 0.9, 0.3, 0.8, 0.5])
    # sorted by rating: 1 (0.9), 3 (0.8), 4 (0.5), 2 (0.3), 0 (0.1); eps n = 0.5 * 4 = 2 best
    index = TargetRating.select(ratings, 4, 0.5, generator=torch.Generator().manual_seed(7))
    rest = torch.tensor([4, 2, 0])[torch.randperm(3, generator=torch.Generator().manual_seed(7))[:2]]
    assert index.tolist() == [1, 3, *rest.tolist()]
    assert index.dtype == torch.long and index.unique().numel() == 4


@pytest.mark.parametrize(
    ("n", "eps", "best"),
    [(4, 1.0, [1, 3, 4, 2]), (4, 0.75, [1, 3, 4]), (5, 0.5, [1, 3, 4]), (3, 0.5, [1, 3]), (4, 0.1, []), (0, 0.5, [])],
)
def test_select_best_count_rounds_half_up(n: int, eps: float, best: list[int]) -> None:
    ratings = torch.tensor([0.1, 0.9, 0.3, 0.8, 0.5])
    assert TargetRating.num_best(n, eps) == len(best)
    index = TargetRating.select(ratings, n, eps, generator=torch.Generator().manual_seed(0))
    assert index[: len(best)].tolist() == best and len(index) == n
    assert not bool(torch.isin(index[len(best) :], torch.tensor(best, dtype=torch.long)).any())


def test_select_ties_keep_the_earlier_goal_first() -> None:
    assert TargetRating.select(torch.tensor([0.5, 0.7, 0.5, 0.7]), 3, 1.0).tolist() == [1, 3, 0]


def test_select_rest_is_uniform_over_the_others() -> None:
    ratings = torch.tensor([0.1, 0.9, 0.3, 0.8, 0.5, 0.2])
    g = torch.Generator().manual_seed(0)
    counts = torch.zeros(6)
    draws = 3000
    for _ in range(draws):
        index = TargetRating.select(ratings, 3, 1 / 3, generator=g)  # 1 best (goal 1), 2 of the other 5
        assert index[0] == 1
        counts[index[1:]] += 1
    assert counts[1] == 0
    # each other goal with probability 2 / 5: 1200 draws, std about 27
    assert torch.allclose(counts[[0, 2, 3, 4, 5]], torch.full((5,), draws * 2 / 5), atol=110), counts


# -- sampling in proportion to rating ---------------------------------------------------------------------------
def test_sample_in_proportion_to_rating() -> None:
    n = 40000
    draws = TargetRating.sample(torch.tensor([0.0, 1.0, 3.0]), n, generator=torch.Generator().manual_seed(0))
    frequencies = draws.bincount(minlength=3).double() / n
    assert frequencies[0] == 0
    assert abs(float(frequencies[1]) - 0.25) < 0.01 and abs(float(frequencies[2]) - 0.75) < 0.01


def test_sample_negative_ratings_count_as_zero_and_zero_ratings_are_uniform() -> None:
    g = torch.Generator().manual_seed(0)
    assert set(TargetRating.sample(torch.tensor([-1.0, 2.0, -3.0]), 100, generator=g).tolist()) == {1}
    uniform = TargetRating.sample(torch.zeros(4), 8000, generator=g).bincount(minlength=4)
    assert torch.allclose(uniform.double(), torch.full((4,), 2000.0, dtype=torch.float64), atol=200)
    not_proportional = TargetRating.sample(torch.tensor([0.0, 0.0, 9.0]), 3000, generator=g, proportional=False)
    assert set(not_proportional.tolist()) == {0, 1, 2}


def test_sample_draws_are_those_of_multinomial_and_randint() -> None:
    ratings = torch.tensor([0.2, 0.5, 0.3])
    got = TargetRating.sample(ratings, 10, generator=torch.Generator().manual_seed(3))
    want = torch.multinomial(ratings, 10, replacement=True, generator=torch.Generator().manual_seed(3))
    assert torch.equal(got, want)
    got = TargetRating.sample(ratings, 10, generator=torch.Generator().manual_seed(3), proportional=False)
    assert torch.equal(got, torch.randint(3, (10,), generator=torch.Generator().manual_seed(3)))


# -- bad arguments ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"eps": 1.5}, ValueError, r"eps must be a number in \[0, 1\]"),
        ({"eps": float("nan")}, ValueError, r"eps must be a number in \[0, 1\]"),
        ({"eps": True}, ValueError, r"eps must be a number in \[0, 1\]"),
        ({"n": 6}, ValueError, r"n must be <= the number of candidates \(5\)"),
        ({"n": -1}, ValueError, "n must be an int >= 0"),
        ({"n": 2.0}, TypeError, "n must be an int >= 0"),
        ({"ratings": torch.zeros(5, 1)}, ValueError, "ratings must be a 1-D tensor"),
        ({"ratings": [0.1, 0.2]}, ValueError, "ratings must be a 1-D tensor"),
        ({"ratings": torch.tensor([0.1, float("nan"), 0.0, 0.0, 0.0])}, ValueError, "ratings must be finite"),
        ({"generator": 0}, TypeError, "generator must be a torch.Generator"),
    ],
)
def test_select_refuses_bad_arguments(kwargs: dict, error: type[Exception], match: str) -> None:
    args = {"ratings": torch.rand(5), "n": 2, "eps": 0.5, "generator": None, **kwargs}
    with pytest.raises(error, match=match):
        TargetRating.select(args["ratings"], args["n"], args["eps"], generator=args["generator"])


def test_sample_refuses_bad_arguments() -> None:
    with pytest.raises(ValueError, match="ratings must hold at least one rating"):
        TargetRating.sample(torch.empty(0), 3)
    with pytest.raises(ValueError, match="ratings must be finite"):
        TargetRating.sample(torch.tensor([1.0, float("inf")]), 3)
    with pytest.raises(ValueError, match="ratings must be a 1-D tensor"):
        TargetRating.sample(torch.ones(2, 2), 3)
    with pytest.raises(ValueError, match="n must be an int >= 0"):
        TargetRating.sample(torch.ones(2), -2)
    with pytest.raises(TypeError, match="generator"):
        TargetRating.sample(torch.ones(2), 2, generator="seed")


def test_constructor_refuses_bad_arguments() -> None:
    with pytest.raises(TypeError, match="rate"):
        TargetRating(object(), TARGETS)  # type: ignore[arg-type]

    class RateOnly:
        def rate(self, goals: torch.Tensor) -> torch.Tensor:
            return goals[:, 0]

    with pytest.raises(TypeError, match="fit"):
        TargetRating(RateOnly(), TARGETS)  # type: ignore[arg-type]
    TargetRating(RateOnly(), TARGETS, train_discriminator=False)  # rating alone needs no fit
    with pytest.raises(ValueError, match="goal_dim mismatch"):
        TargetRating(TargetDiscriminator(3), TARGETS)
    with pytest.raises(ValueError, match="discriminator_steps must be an int >= 1"):
        TargetRating(Recorder(), TARGETS, discriminator_steps=0)
    with pytest.raises(ValueError, match="discriminator_batch_size must be an int >= 2"):
        TargetRating(Recorder(), TARGETS, discriminator_batch_size=1)
    with pytest.raises(ValueError, match="targets must hold at least one goal"):
        TargetRating(Recorder(), torch.empty(0, 2))
    with pytest.raises(TypeError, match="targets must be a torch.Tensor"):
        TargetRating(Recorder(), [[0.0, 0.0]])  # type: ignore[arg-type]


# -- rating and learning ----------------------------------------------------------------------------------------
def test_rate_returns_checked_float_ratings() -> None:
    rating = TargetRating(Recorder(), TARGETS)
    goals = torch.tensor([[0.5, 0.0], [-0.25, 1.0]], dtype=torch.float64)
    ratings = rating.rate(goals)
    assert ratings.dtype == torch.float32 and ratings.tolist() == [0.5, -0.25]

    class Bad(Recorder):
        def __init__(self, ratings: torch.Tensor) -> None:
            super().__init__()
            self.ratings = ratings

        def rate(self, goals: torch.Tensor) -> torch.Tensor:
            return self.ratings

    with pytest.raises(RuntimeError, match=r"returned \(3,\)"):
        TargetRating(Bad(torch.zeros(3)), TARGETS).rate(goals)
    with pytest.raises(RuntimeError, match="NaN or infinite"):
        TargetRating(Bad(torch.tensor([0.0, float("nan")])), TARGETS).rate(goals)


def test_fit_and_pretrain_call_the_discriminator_with_the_settings() -> None:
    d = Recorder()
    rating = TargetRating(d, TARGETS, discriminator_steps=7, discriminator_batch_size=16)
    g = torch.Generator()
    negatives = torch.zeros(4, 2)
    assert rating.last_fit is None
    assert rating.fit(negatives, generator=g) == {"accuracy": 0.5} == rating.last_fit
    ((name, targets, seen, kwargs),) = d.calls
    assert name == "fit" and torch.equal(targets, TARGETS) and seen is negatives
    assert kwargs == {"steps": 7, "batch_size": 16, "generator": g}
    assert rating.pretrain(negatives, generator=g) == {"accuracy": 0.75} == rating.last_fit
    name, states, targets, kwargs = d.calls[-1]
    assert name == "pretrain" and states is negatives and torch.equal(targets, TARGETS) and kwargs["steps"] == 7
    # without a pretrain method, pretraining is a fit on the states
    plain = Recorder(with_pretrain=False)
    TargetRating(plain, TARGETS).pretrain(negatives)
    assert plain.calls[-1][0] == "fit" and plain.calls[-1][2] is negatives
    # train_discriminator=False leaves the discriminator alone
    quiet = Recorder()
    off = TargetRating(quiet, TARGETS, train_discriminator=False)
    assert off.fit(negatives) is None and off.pretrain(negatives) is None and quiet.calls == []


# -- checkpointing and devices ----------------------------------------------------------------------------------
def test_state_dict_round_trip() -> None:
    torch.manual_seed(0)
    rating = TargetRating(TargetDiscriminator(2), TARGETS, discriminator_steps=5)
    rating.fit(torch.rand(20, 2), generator=torch.Generator().manual_seed(0))
    state = rating.state_dict()
    assert state["num_targets"] == 3 and set(state) == {"discriminator", "num_targets"}
    goals = torch.rand(10, 2)
    expected = rating.rate(goals)
    rating.fit(torch.rand(20, 2), generator=torch.Generator().manual_seed(1))  # the state is a copy, not a view
    torch.manual_seed(1)
    other = TargetRating(TargetDiscriminator(2), TARGETS, discriminator_steps=5)
    assert not torch.equal(other.rate(goals), expected)
    other.load_state_dict({**state, "unrelated": 1})
    assert torch.equal(other.rate(goals), expected)
    # the optimizer state travels too: the next fits agree
    again = TargetRating(TargetDiscriminator(2), TARGETS, discriminator_steps=5)
    again.load_state_dict(state)
    for r in (other, again):
        r.fit(torch.rand(20, 2, generator=torch.Generator().manual_seed(2)), generator=torch.Generator().manual_seed(3))
    assert torch.equal(other.rate(goals), again.rate(goals))
    # a discriminator without state_dict saves nothing
    assert TargetRating(Recorder(), TARGETS).state_dict() == {"discriminator": None, "num_targets": 3}


def test_load_state_dict_refuses_mismatches() -> None:
    rating = TargetRating(Recorder(), TARGETS)
    with pytest.raises(ValueError, match="for 2 targets, but there are 3"):
        rating.load_state_dict({"discriminator": None, "num_targets": 2})
    with pytest.raises(ValueError, match="expects a dict"):
        rating.load_state_dict([("num_targets", 3)])  # type: ignore[arg-type]


def test_to_moves_the_discriminator() -> None:
    discriminator = TargetDiscriminator(2)
    rating = TargetRating(discriminator, TARGETS)
    assert rating.to("cpu") is rating and discriminator.device == torch.device("cpu")
    assert TargetRating(Recorder(), TARGETS).to("cpu").targets.device == torch.device("cpu")  # nothing to move
    assert "num_targets=3" in repr(rating)
