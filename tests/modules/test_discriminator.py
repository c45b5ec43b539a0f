"""Tests of the target discriminator."""

from __future__ import annotations

import copy
import io

import pytest
import torch

from dcg.modules import TargetDiscriminator


def labelled(n_targets: int, n_negatives: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    targets = torch.tensor([0.95, 0.0]) + 0.03 * torch.randn(n_targets, 2, generator=g)
    negatives = 0.1 * torch.randn(n_negatives, 2, generator=g)
    return targets, negatives


def make(seed: int = 0, **kwargs) -> TargetDiscriminator:
    torch.manual_seed(seed)
    return TargetDiscriminator(2, **kwargs)


def test_separates_targets_from_negatives() -> None:
    targets, negatives = labelled(64, 512)
    discriminator = make()
    stats = discriminator.fit(targets, negatives, steps=150, generator=torch.Generator().manual_seed(0))
    assert set(stats) == {"loss", "accuracy", "target_accuracy", "negative_accuracy"}
    assert stats["accuracy"] > 0.95 and stats["loss"] < 0.3
    held_out_targets, held_out_negatives = labelled(64, 512, seed=1)
    assert discriminator.accuracy(held_out_targets, held_out_negatives)["accuracy"] > 0.95


def test_class_balance_few_targets_many_negatives() -> None:
    targets, negatives = labelled(10, 5000)
    discriminator = make()
    stats = discriminator.fit(targets, negatives, steps=150, generator=torch.Generator().manual_seed(0))
    assert bool((discriminator.rate(targets) > 0.5).all())
    assert stats["negative_accuracy"] > 0.95


def test_forward_and_rate() -> None:
    discriminator = make()
    goals = torch.randn(7, 2)
    logits = discriminator(goals)
    assert logits.shape == (7,) and logits.requires_grad
    assert discriminator(torch.randn(3, 4, 2)).shape == (3, 4)
    ratings = discriminator.rate(goals)
    assert ratings.shape == (7,) and not ratings.requires_grad
    assert bool(((ratings > 0) & (ratings < 1)).all())
    assert torch.allclose(ratings, torch.sigmoid(logits.detach()))
    assert discriminator.training  # rate restores the mode
    discriminator.eval()
    discriminator.rate(goals)
    assert not discriminator.training
    assert discriminator.rate(torch.tensor([[1, 0]])).dtype == torch.float32  # integer goals are converted


def test_fit_is_reproducible_with_a_generator() -> None:
    targets, negatives = labelled(16, 64)
    a, b = make(3), make(3)
    a.fit(targets, negatives, steps=5, generator=torch.Generator().manual_seed(7))
    b.fit(targets, negatives, steps=5, generator=torch.Generator().manual_seed(7))
    for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.equal(pa, pb)


def test_pretrain_is_fit_on_states() -> None:
    targets, states = labelled(16, 128)
    discriminator = make()
    stats = discriminator.pretrain(states, targets, steps=100, batch_size=64)
    assert stats["accuracy"] > 0.9
    with pytest.raises(ValueError, match="states"):
        discriminator.pretrain(torch.empty(0, 2), targets)


def test_state_round_trip_includes_the_optimizer() -> None:
    targets, negatives = labelled(16, 64)
    a = make(0)
    a.fit(targets, negatives, steps=10, generator=torch.Generator().manual_seed(0))
    buffer = io.BytesIO()
    torch.save(a.state_dict(), buffer)
    saved = copy.deepcopy(a.state_dict())
    assert "_extra_state" in saved and saved["_extra_state"]["optimizer"]["state"]
    a.fit(targets, negatives, steps=3, generator=torch.Generator().manual_seed(1))
    assert not torch.equal(
        saved["_extra_state"]["optimizer"]["state"][0]["exp_avg"], a.optimizer.state_dict()["state"][0]["exp_avg"]
    )
    buffer.seek(0)
    for state in (saved, torch.load(buffer)):  # in memory and through torch.save / torch.load (weights_only)
        b, c = make(5), make(6)
        b.load_state_dict(state)
        c.load_state_dict(state)
        # identical continuation proves that Adam's moments were restored (a fresh Adam would step differently)
        b.fit(targets, negatives, steps=3, generator=torch.Generator().manual_seed(1))
        c.fit(targets, negatives, steps=3, generator=torch.Generator().manual_seed(1))
        for pa, pb, pc in zip(a.parameters(), b.parameters(), c.parameters(), strict=True):
            assert torch.allclose(pa, pb) and torch.equal(pb, pc)
    fresh = make(0)
    fresh.load_state_dict({k: v for k, v in saved.items() if k != "_extra_state"}, strict=False)
    fresh.fit(targets, negatives, steps=3, generator=torch.Generator().manual_seed(1))
    assert not all(torch.allclose(pa, pf) for pa, pf in zip(a.parameters(), fresh.parameters(), strict=True))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"goal_dim": 0}, "goal_dim"),
        ({"goal_dim": True}, "goal_dim"),
        ({"goal_dim": 2, "hidden": (64, 0)}, "hidden"),
        ({"goal_dim": 2, "hidden": "64"}, "hidden"),
        ({"goal_dim": 2, "lr": 0.0}, "lr"),
    ],
)
def test_rejects_bad_construction(kwargs, match) -> None:
    with pytest.raises((TypeError, ValueError), match=match):
        TargetDiscriminator(**kwargs)


def test_rejects_bad_inputs() -> None:
    discriminator = make()
    targets, negatives = labelled(4, 8)
    nan = negatives.clone()
    nan[3, 1] = float("nan")
    cases = [
        ((torch.empty(0, 2), negatives), {}, "targets"),
        ((targets, torch.empty(0, 2)), {}, "negatives"),
        ((targets[:, :1], negatives), {}, "targets"),
        ((targets, negatives[0]), {}, "negatives"),
        ((targets, nan), {}, "negatives must be finite"),
        ((targets.tolist(), negatives), {}, "targets"),
        ((targets, negatives), {"steps": 0}, "steps"),
        ((targets, negatives), {"batch_size": 1}, "batch_size"),
        ((targets, negatives), {"generator": 3}, "generator"),
    ]
    for args, kwargs, match in cases:
        with pytest.raises((TypeError, ValueError), match=match):
            discriminator.fit(*args, **kwargs)
    with pytest.raises(ValueError, match="goals"):
        discriminator.rate(torch.zeros(3, 3))
    with pytest.raises(ValueError, match="goals must be finite"):
        discriminator.rate(torch.tensor([[float("inf"), 0.0]]))
    with pytest.raises(ValueError, match="goals"):
        discriminator(torch.zeros(3, 5))
