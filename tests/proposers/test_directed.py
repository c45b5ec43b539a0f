"""Tests of the Directed HER goal proposer."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.envs import TransformedEnv

from dcg.envs import CrossGrid
from dcg.modules import TargetDiscriminator
from dcg.proposers import DirectedHERProposer, best_per_trajectory
from dcg.transforms import ResetGoal

TARGETS = torch.tensor([[0.95, 0.0], [0.92, 0.1], [0.98, -0.1]])


class XRating(TargetDiscriminator):
    """A known monotone rating, ``sigmoid(4 x)``; ``fit`` records its calls instead of training."""

    def __init__(self, goal_dim: int = 2) -> None:
        super().__init__(goal_dim, hidden=(4,))
        self.fit_calls: list[tuple[torch.Tensor, torch.Tensor, dict]] = []

    def rate(self, goals: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(4 * goals[:, 0])

    def fit(self, targets: torch.Tensor, negatives: torch.Tensor, **kwargs) -> dict[str, float]:
        self.fit_calls.append((targets, negatives, kwargs))
        return {"loss": 0.0, "accuracy": 1.0}


def is_target(goals: torch.Tensor) -> torch.Tensor:
    return (goals[:, None] == TARGETS).all(-1).any(-1)


def batch_2d(seed: int = 0) -> TensorDict:
    """3 envs x 6 steps, 5 trajectories: env 0 holds two (ids 0, 3), env 2 two (ids 2, 4)."""
    g = torch.Generator().manual_seed(seed)
    traj_ids = torch.tensor([[0, 0, 0, 3, 3, 3], [1, 1, 1, 1, 1, 1], [2, 2, 2, 2, 4, 4]])
    achieved = torch.rand(3, 6, 2, generator=g) * 2 - 1
    return TensorDict({("next", "achieved_goal"): achieved, ("collector", "traj_ids"): traj_ids}, [3, 6])


def reference_best(batch: TensorDict) -> torch.Tensor:
    goals = batch["next", "achieved_goal"].reshape(-1, 2)
    ids = batch["collector", "traj_ids"].reshape(-1)
    return torch.stack([goals[ids == i][goals[ids == i][:, 0].argmax()] for i in ids.unique().tolist()])


def test_targets_before_any_observation() -> None:
    proposer = DirectedHERProposer(XRating(), TARGETS, eps=0.0, seed=0)
    assert proposer.last_goal_set.shape == (0, 2)
    assert bool(is_target(proposer.propose(50)).all())


def test_picks_the_best_rated_goal_of_each_trajectory() -> None:
    batch = batch_2d()
    proposer = DirectedHERProposer(XRating(), TARGETS, train_discriminator=False, seed=0)
    proposer.observe(batch)
    assert torch.equal(proposer.last_goal_set, reference_best(batch))
    assert torch.allclose(proposer.last_ratings, torch.sigmoid(4 * reference_best(batch)[:, 0]))
    # a flat [N] batch gives the same set
    flat = DirectedHERProposer(XRating(), TARGETS, train_discriminator=False, seed=0)
    flat.observe(batch.reshape(-1))
    assert torch.equal(flat.last_goal_set, proposer.last_goal_set)
    # the next observation replaces the set
    other = batch_2d(seed=1)[:2]
    proposer.observe(other)
    assert torch.equal(proposer.last_goal_set, reference_best(other))
    # the observed batch is not modified
    assert torch.equal(batch["next", "achieved_goal"], batch_2d()["next", "achieved_goal"])


def test_best_per_trajectory_ties_and_order() -> None:
    ids, rows = best_per_trajectory(torch.tensor([0.5, 0.5, 0.1, 0.9, 0.9]), torch.tensor([7, 7, 3, 3, 3]))
    assert ids.tolist() == [3, 7] and rows.tolist() == [3, 0]  # the first best row on ties
    with pytest.raises(ValueError, match="same length"):
        best_per_trajectory(torch.zeros(3), torch.zeros(4, dtype=torch.long))


def test_without_traj_ids_splits_at_done_flags() -> None:
    batch = batch_2d()
    done = torch.zeros(3, 6, 1, dtype=torch.bool)
    done[0, 2] = done[2, 3] = True  # the same trajectories as traj_ids
    proposer = DirectedHERProposer(XRating(), TARGETS, train_discriminator=False, seed=0)
    proposer.observe(
        TensorDict({("next", "achieved_goal"): batch["next", "achieved_goal"], ("next", "done"): done}, [3, 6])
    )
    got, want = proposer.last_goal_set, reference_best(batch)  # the same set (trajectories are numbered otherwise)
    assert torch.equal(got[got[:, 0].argsort()], want[want[:, 0].argsort()])
    with pytest.raises(KeyError, match="traj_ids"):
        proposer.observe(TensorDict({("next", "achieved_goal"): torch.zeros(4, 2)}, [4]))


@pytest.mark.parametrize("mask_key", [("collector", "mask"), "valid"])
def test_masked_rows_are_ignored(mask_key) -> None:
    batch = batch_2d()
    mask = torch.ones(3, 6, dtype=torch.bool)
    mask[1] = False  # trajectory 1 is padding
    mask[0, 5] = False
    batch.set(mask_key, mask)
    kwargs = {} if mask_key == ("collector", "mask") else {"mask_key": mask_key}
    discriminator = XRating()
    proposer = DirectedHERProposer(discriminator, TARGETS, seed=0, **kwargs)
    proposer.observe(batch)
    kept = batch[mask]
    assert torch.equal(proposer.last_goal_set, reference_best(kept))
    assert torch.equal(discriminator.fit_calls[-1][1], kept["next", "achieved_goal"])  # the negatives
    batch.set(mask_key, torch.zeros(3, 6, dtype=torch.bool))
    proposer.observe(batch)  # nothing valid: the goal set is kept
    assert torch.equal(proposer.last_goal_set, reference_best(kept))


def test_rating_and_its_attributes() -> None:
    discriminator = XRating()
    proposer = DirectedHERProposer(discriminator, TARGETS, discriminator_steps=3, discriminator_batch_size=8)
    assert proposer.rating.discriminator is proposer.discriminator is discriminator
    assert torch.equal(proposer.targets, TARGETS) and proposer.num_targets == 3
    assert proposer.train_discriminator and proposer.discriminator_steps == 3
    assert proposer.discriminator_batch_size == 8
    assert proposer.last_fit is None
    assert proposer.to("cpu") is proposer


def test_trains_the_discriminator_before_rating() -> None:
    batch = batch_2d()
    discriminator = XRating()
    proposer = DirectedHERProposer(discriminator, TARGETS, discriminator_steps=7, seed=0)
    proposer.observe(batch)
    ((targets, negatives, kwargs),) = discriminator.fit_calls
    assert torch.equal(targets, TARGETS)
    assert torch.equal(negatives, batch["next", "achieved_goal"].reshape(-1, 2))  # all achieved goals
    assert kwargs["steps"] == 7 and kwargs["generator"] is proposer.generator
    assert proposer.last_fit == {"loss": 0.0, "accuracy": 1.0}
    # with a real discriminator the set moves towards the targets
    real = DirectedHERProposer(TargetDiscriminator(2), TARGETS, discriminator_steps=50, seed=0)
    torch.manual_seed(0)
    real.observe(batch)
    assert real.last_goal_set.shape == (5, 2) and real.last_fit["accuracy"] > 0.9


def test_eps_mix() -> None:
    batch = batch_2d()
    n = 20000
    for eps in (0.0, 0.3, 1.0):
        proposer = DirectedHERProposer(XRating(), TARGETS, eps=eps, train_discriminator=False, seed=1)
        proposer.observe(batch)
        goals = proposer.propose(n)
        from_targets = is_target(goals)
        in_set = (goals[:, None] == proposer.last_goal_set).all(-1).any(-1)
        assert bool((from_targets ^ in_set).all())  # every goal is a target or from the set
        fraction = float(from_targets.float().mean())
        assert abs(fraction - eps) <= 4 * (eps * (1 - eps) / n) ** 0.5 + 1e-9


@pytest.mark.parametrize("prio", [False, True])
def test_goal_set_proportions(prio: bool) -> None:
    batch = batch_2d()
    proposer = DirectedHERProposer(XRating(), TARGETS, eps=0.0, prio=prio, train_discriminator=False, seed=2)
    proposer.observe(batch)
    n = 20000
    goals = proposer.propose(n)
    counts = (goals[:, None] == proposer.last_goal_set).all(-1).float().sum(0)
    ratings = proposer.last_ratings
    p = ratings / ratings.sum() if prio else torch.full_like(ratings, 1 / len(ratings))
    if prio:  # the ratings differ enough for the test to tell prio from uniform
        assert float(p.max() / p.min()) > 1.5
    chi2 = float(((counts - n * p) ** 2 / (n * p)).sum())
    assert chi2 < 18.47  # the 0.999 quantile of chi-square with 4 degrees of freedom


def test_prio_with_zero_ratings_falls_back_to_uniform() -> None:
    proposer = DirectedHERProposer(XRating(), TARGETS, eps=0.0, prio=True, train_discriminator=False, seed=0)
    proposer.observe(batch_2d())
    proposer.load_state_dict({**proposer.state_dict(), "ratings": torch.zeros(5)})
    n = 10000
    goals = proposer.propose(n)
    assert goals.shape == (n, 2)
    counts = (goals[:, None] == proposer.last_goal_set).all(-1).float().sum(0)  # proposals per goal of the set
    assert counts.sum() == n
    chi2 = float(((counts - n / 5) ** 2 / (n / 5)).sum())
    assert chi2 < 18.47, counts.tolist()  # uniform over the 5 goals (0.999 quantile, 4 degrees of freedom)


class FitCountingRating(XRating):
    """Rates every goal by the number of fits it has had: a rating made before the batch's fit reads 0."""

    def __init__(self) -> None:
        super().__init__()
        self.fits = 0

    def rate(self, goals: torch.Tensor) -> torch.Tensor:
        return torch.full((goals.shape[0],), float(self.fits)) + 0.01 * goals[:, 0]

    def fit(self, targets, negatives, **kwargs):
        self.fits += 1
        return super().fit(targets, negatives, **kwargs)


def test_the_goals_are_rated_by_the_discriminator_fitted_on_the_batch() -> None:
    """observe fits on the batch, then rates it: the stored ratings are those of the discriminator after the fit."""
    proposer = DirectedHERProposer(FitCountingRating(), TARGETS, seed=0)
    for fits in (1, 2, 3):
        record = proposer.observe(batch_2d(fits))
        assert bool((proposer.last_ratings.round() == fits).all()), proposer.last_ratings
        assert torch.equal(record.ratings, proposer.last_ratings) and record.fit == {"loss": 0.0, "accuracy": 1.0}


@pytest.mark.parametrize("observed", [False, True])
def test_every_target_is_proposed(observed: bool) -> None:
    """Target draws cover every target, uniformly, before and after the first observe."""
    targets = torch.stack([torch.full((7,), 0.95), torch.linspace(-0.3, 0.3, 7)], -1)
    proposer = DirectedHERProposer(XRating(), targets, eps=1.0, train_discriminator=False, seed=3)
    if observed:
        proposer.observe(batch_2d())
    n = 7000
    counts = (proposer.propose(n)[:, None] == targets).all(-1).float().sum(0)
    assert bool((counts > 0).all()), counts.tolist()
    chi2 = float(((counts - n / 7) ** 2 / (n / 7)).sum())
    assert chi2 < 22.46, counts.tolist()  # the 0.999 quantile of chi-square with 6 degrees of freedom


def test_state_round_trip() -> None:
    torch.manual_seed(0)
    proposer = DirectedHERProposer(TargetDiscriminator(2), TARGETS, eps=0.3, prio=True, discriminator_steps=5, seed=3)
    proposer.observe(batch_2d())
    state = proposer.state_dict()
    expected = proposer.propose(64)
    torch.manual_seed(1)
    restored = DirectedHERProposer(TargetDiscriminator(2), TARGETS, eps=0.3, prio=True, discriminator_steps=5, seed=9)
    restored.load_state_dict(state)
    assert torch.equal(restored.last_goal_set, proposer.last_goal_set)
    assert torch.equal(restored.last_ratings, proposer.last_ratings)
    assert torch.equal(restored.propose(64), expected)
    for a, b in zip(proposer.discriminator.parameters(), restored.discriminator.parameters(), strict=True):
        assert torch.equal(a, b)
    # the discriminator's optimizer state travels too: the next observe is identical
    proposer.observe(batch_2d(1))
    restored.observe(batch_2d(1))
    assert torch.equal(restored.last_goal_set, proposer.last_goal_set)
    assert torch.equal(restored.propose(16), proposer.propose(16))
    with pytest.raises(ValueError, match="targets"):
        DirectedHERProposer(XRating(), TARGETS[:2]).load_state_dict(state)


def test_rejects_bad_arguments() -> None:
    d = XRating()
    for eps in (-0.1, 1.5, True, float("nan"), "0.2"):
        with pytest.raises(ValueError, match="eps"):
            DirectedHERProposer(d, TARGETS, eps=eps)
    for targets, match in [
        (torch.empty(0, 2), "targets must hold"),
        (torch.tensor([0.9, 0.0]), "targets must be 2-D"),
        (torch.tensor([[float("nan"), 0.0]]), "targets must be finite"),
        ([[0.9, 0.0]], "targets must be a torch.Tensor"),
    ]:
        with pytest.raises((TypeError, ValueError), match=match):
            DirectedHERProposer(d, targets)
    with pytest.raises(ValueError, match="goal_dim mismatch"):
        DirectedHERProposer(TargetDiscriminator(3), TARGETS)
    with pytest.raises(ValueError, match="discriminator_steps"):
        DirectedHERProposer(d, TARGETS, discriminator_steps=0)
    with pytest.raises(TypeError, match="rate"):
        DirectedHERProposer(object(), TARGETS)  # type: ignore[arg-type]
    proposer = DirectedHERProposer(d, TARGETS, seed=0)
    bad = batch_2d()
    bad["next", "achieved_goal"][1, 2, 0] = float("nan")
    with pytest.raises(ValueError, match="achieved_goal.*finite"):
        proposer.observe(bad)
    with pytest.raises(KeyError, match="achieved_goal"):
        proposer.observe(TensorDict({"observation": torch.zeros(3, 2)}, [3]))
    with pytest.raises(ValueError, match="goal_dim"):
        proposer.observe(TensorDict({("next", "achieved_goal"): torch.zeros(3, 3)}, [3]))
    assert proposer.last_goal_set.shape == (0, 2)  # failed observations change nothing


def test_with_a_torchrl_collector() -> None:
    torch.manual_seed(0)
    proposer = DirectedHERProposer(TargetDiscriminator(2), TARGETS, eps=0.2, discriminator_steps=10, seed=0)
    env = TransformedEnv(CrossGrid(batch_size=4, horizon=10, seed=0), ResetGoal(proposer))
    # 4 envs x 15 steps per batch, episodes of 10 steps: episodes start at global steps 0, 10, 20
    collector = Collector(env, None, frames_per_batch=60, total_frames=120)
    sets = []
    try:
        for batch in collector:
            assert batch.shape == (4, 15)
            proposer.observe(batch)
            n_traj = batch["collector", "traj_ids"].unique().numel()
            assert proposer.last_goal_set.shape == (n_traj, 2)
            achieved = batch["next", "achieved_goal"].reshape(-1, 2)
            assert bool((proposer.last_goal_set[:, None] == achieved).all(-1).any(-1).all())
            sets.append((batch, proposer.last_goal_set))
    finally:
        collector.shutdown()
    (first, first_set), (second, _) = sets
    assert bool(is_target(first["desired_goal"].reshape(-1, 2)).all())  # before any observe: targets
    later = second["desired_goal"][:, 5:].reshape(-1, 2)  # episodes started after observe(first batch)
    from_set = (later[:, None] == first_set).all(-1).any(-1)
    assert bool((from_set | is_target(later)).all()) and bool(from_set.any())
