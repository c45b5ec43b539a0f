"""Tests of VDS's value ensemble: its TD step against a written-out reference, member by member, its target networks,
clipping, seeding and checkpointing."""

from __future__ import annotations

import copy

import pytest
import torch

from dcg.modules import RunningNormalizer, ValueEnsemble


def batch(size: int = 3, b: int = 16, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        "observation": torch.randn(size, b, 4, generator=g),
        "desired_goal": torch.randn(size, b, 2, generator=g),
        "action": torch.rand(size, b, 2, generator=g) * 2 - 1,
        "reward": -(torch.rand(size, b, generator=g) < 0.7).float(),
        "next_observation": torch.randn(size, b, 4, generator=g),
        "terminated": torch.rand(size, b, generator=g) < 0.2,
    }


def make(**kwargs) -> ValueEnsemble:
    defaults = {"hidden": (16, 16), "gamma": 0.9, "value_range": (-10.0, 0.0), "seed": 0}
    return ValueEnsemble(4, 2, 2, **{**defaults, **kwargs})


def test_train_step_matches_a_written_out_td_step() -> None:
    ensemble = make()
    stats = torch.randn(50, 4) * 2
    ensemble.update_normalizers(stats, torch.randn(50, 2))
    obs_norm, goal_norm = RunningNormalizer(4), RunningNormalizer(2)
    obs_norm.load_state_dict(ensemble.obs_norm.state_dict())
    goal_norm.load_state_dict(ensemble.goal_norm.state_dict())
    data, next_action = batch(), torch.rand(3, 16, 2)
    reference = [copy.deepcopy(m) for m in ensemble.members]
    targets = [copy.deepcopy(t) for t in ensemble.targets]
    optimizers = [torch.optim.Adam(m.parameters(), lr=1e-3) for m in reference]
    expected_losses = []
    for e in range(3):  # member e learns from part e only, with its own target network

        def x(o, g, a):
            return torch.cat([obs_norm.normalize(o), goal_norm.normalize(g), a], -1)

        with torch.no_grad():
            following = targets[e](x(data["next_observation"][e], data["desired_goal"][e], next_action[e]))[:, 0]
            target = data["reward"][e] + 0.9 * (~data["terminated"][e]).float() * following
            target = target.clamp(-10.0, 0.0)
        value = reference[e](x(data["observation"][e], data["desired_goal"][e], data["action"][e]))[:, 0]
        loss = ((value - target) ** 2).mean()
        optimizers[e].zero_grad()
        loss.backward()
        optimizers[e].step()
        expected_losses.append(loss.item())
    got = ensemble.train_step(data, next_action)
    assert got == pytest.approx(sum(expected_losses) / 3, rel=1e-5)
    for member, ref in zip(ensemble.members, reference, strict=True):
        for p, q in zip(member.parameters(), ref.parameters(), strict=True):
            assert torch.allclose(p, q, atol=1e-6)
    for target, old in zip(ensemble.targets, targets, strict=True):  # the targets move only in update_targets
        for p, q in zip(target.parameters(), old.parameters(), strict=True):
            assert torch.equal(p, q)


def test_update_targets_is_polyak_averaging() -> None:
    ensemble = make(polyak=0.95)
    ensemble.train_step(batch(), torch.rand(3, 16, 2))
    online = [[p.detach().clone() for p in m.parameters()] for m in ensemble.members]
    old = [[p.detach().clone() for p in t.parameters()] for t in ensemble.targets]
    ensemble.update_targets()
    for target, ps, qs in zip(ensemble.targets, online, old, strict=True):
        for t, p, q in zip(target.parameters(), ps, qs, strict=True):
            assert torch.allclose(t, 0.95 * q + 0.05 * p)


def test_learns_terminal_rewards() -> None:
    ensemble = make(lr=1e-2)
    data = batch(b=32)
    data["terminated"] = torch.ones(3, 32, dtype=torch.bool)  # the target is the reward itself
    for _ in range(300):
        loss = ensemble.train_step(data, torch.zeros(3, 32, 2))
    assert loss < 0.01
    values = ensemble.values(data["observation"][0], data["desired_goal"][0], data["action"][0])
    assert torch.allclose(values[0], data["reward"][0], atol=0.2)


def test_values_are_clipped_and_without_gradients() -> None:
    ensemble = make(value_range=(-0.001, 0.0))
    values = ensemble.values(torch.randn(7, 4), torch.randn(7, 2), torch.rand(7, 2))
    assert values.shape == (3, 7) and not values.requires_grad
    assert bool(((values >= -0.001) & (values <= 0.0)).all())


def test_seeded_members_differ_and_leave_the_global_rng_alone() -> None:
    torch.manual_seed(5)
    before = torch.rand(3)
    torch.manual_seed(5)
    a = make(seed=1)
    assert torch.equal(torch.rand(3), before)  # the global stream is untouched
    b = make(seed=1)
    for p, q in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.equal(p, q)
    first, second = (list(m.parameters())[0] for m in a.members[:2])
    assert not torch.equal(first, second)  # the members start apart


def test_state_round_trip_and_errors() -> None:
    ensemble = make()
    ensemble.update_normalizers(torch.randn(10, 4), torch.randn(10, 2))
    ensemble.train_step(batch(), torch.rand(3, 16, 2))
    state = ensemble.state_dict()
    restored = make(seed=9)
    restored.load_state_dict(state)
    data, action = batch(seed=1), torch.rand(3, 16, 2)
    assert ensemble.train_step(data, action) == restored.train_step(data, action)  # the optimisers continue
    x = (torch.randn(5, 4), torch.randn(5, 2), torch.rand(5, 2))
    assert torch.equal(ensemble.values(*x), restored.values(*x))
    with pytest.raises(ValueError, match="ensemble of 3"):
        make(size=2).load_state_dict(state)
    for kwargs, match in [
        ({"size": 1}, "size"),
        ({"hidden": (0,)}, "hidden"),
        ({"lr": 0.0}, "lr"),
        ({"gamma": 0.0}, "gamma"),
        ({"polyak": 1.5}, "polyak"),
        ({"value_range": (0.0, 0.0)}, "value_range"),
    ]:
        with pytest.raises(ValueError, match=match):
            make(**kwargs)
    with pytest.raises(ValueError, match="obs_dim"):
        ValueEnsemble(0, 2, 2)
