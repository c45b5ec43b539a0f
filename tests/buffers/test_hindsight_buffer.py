"""Tests of :class:`dcg.buffers.HindsightReplayBuffer`: one object, relabelling before the user's transforms, and
every wrong combination refused when it is built."""

from __future__ import annotations

import pytest
import torch
from torchrl.data import LazyTensorStorage, ListStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.writers import TensorDictMaxValueWriter
from torchrl.envs import CatTensors, Compose, ObservationNorm

from dcg.buffers import HindsightReplayBuffer
from dcg.reward import GoalReward
from dcg.samplers import HindsightSampler
from dcg.storages import IndexSelectStorage
from dcg.transforms import HindsightRelabel
from tests.transforms.test_hindsight_relabel import FAR, episodes

REWARD = GoalReward(0.02)


def cat(keys, out):
    return CatTensors(keys, out, del_keys=False, sort=False)


ROOT = cat(["observation", "desired_goal"], "policy_input")
NEXT = cat([("next", "observation"), ("next", "desired_goal")], ("next", "policy_input"))


@pytest.mark.parametrize("storage", [LazyTensorStorage, IndexSelectStorage])
def test_goal_input_is_made_from_the_relabelled_goal_at_the_root_and_next(storage):
    torch.manual_seed(0)
    rb = HindsightReplayBuffer(storage(1000), REWARD, k=4, goal_input="policy_input", batch_size=256, check_data=False)
    rb.extend(episodes(10, 8))
    batch = rb.sample()
    rel = batch["relabelled"].squeeze(-1)
    assert 0.7 < rel.float().mean() < 0.9
    assert bool((batch["desired_goal"][rel] != FAR).all()) and bool((batch["desired_goal"][~rel] == FAR).all())
    for key in ("policy_input", ("next", "policy_input")):
        assert batch[key].shape == (256, 6)
    assert torch.equal(batch["policy_input"][:, -2:], batch["desired_goal"])
    assert torch.equal(batch["next", "policy_input"][:, -2:], batch["next", "desired_goal"])
    assert torch.equal(batch["policy_input"][:, :4], batch["observation"])
    assert torch.equal(batch["next", "policy_input"][:, :4], batch["next", "observation"])
    assert "hindsight" not in batch.keys()  # the sampler's info is consumed by the relabelling
    assert batch["index"].shape == (256,)


def test_the_users_transforms_run_after_the_relabelling():
    torch.manual_seed(1)
    rb = HindsightReplayBuffer(
        LazyTensorStorage(1000),
        REWARD,
        relabel_ratio=1.0,
        transform=Compose(ROOT.clone(), NEXT.clone()),
        batch_size=128,
        check_data=False,
    )
    rb.extend(episodes(10, 8))
    batch = rb.sample()
    assert bool(batch["relabelled"].all())
    assert torch.equal(batch["policy_input"][:, -2:], batch["desired_goal"])
    assert torch.equal(batch["next", "policy_input"][:, -2:], batch["desired_goal"])
    assert bool((batch["policy_input"][:, -2:] != FAR).all())


def test_the_same_samples_as_the_sampler_and_relabel_on_their_own():
    """The buffer is the sampler + relabel pair: the same seeds give the same relabelled samples."""
    data = episodes(10, 8)
    torch.manual_seed(2)
    rb = HindsightReplayBuffer(LazyTensorStorage(1000), REWARD, k=4, batch_size=64, check_data=False)
    rb.extend(data)
    torch.manual_seed(3)
    ours = [rb.sample() for _ in range(3)]
    plain = TensorDictReplayBuffer(storage=LazyTensorStorage(1000), sampler=HindsightSampler(k=4), batch_size=64)
    plain.extend(data)
    relabel = HindsightRelabel(REWARD, check_data=False)
    torch.manual_seed(3)
    theirs = [relabel(plain.sample()) for _ in range(3)]
    for a, b in zip(ours, theirs, strict=True):
        assert (a == b.select(*a.keys(True, True))).all()


# -- refused when built -------------------------------------------------------------------------------------------


def test_a_goal_input_at_the_root_only_is_refused():
    with pytest.raises(
        ValueError,
        match=r"make 'policy_input' from the goal but not \('next', 'policy_input'\).*"
        r"goal_input='policy_input'",
    ):
        HindsightReplayBuffer(LazyTensorStorage(10), REWARD, transform=ROOT.clone())


def test_a_goal_input_under_next_only_is_refused():
    with pytest.raises(ValueError, match=r"make \('next', 'policy_input'\) from the next goal but not 'policy_input'"):
        HindsightReplayBuffer(LazyTensorStorage(10), REWARD, transform=[NEXT.clone()])


def test_both_twins_or_neither_are_accepted():
    HindsightReplayBuffer(LazyTensorStorage(10), REWARD, transform=[ROOT.clone(), NEXT.clone()])
    HindsightReplayBuffer(LazyTensorStorage(10), REWARD, transform=ObservationNorm(0.0, 1.0, in_keys=["observation"]))
    # with one goal entry relabelled there is nothing to pair
    HindsightReplayBuffer(LazyTensorStorage(10), REWARD, transform=ROOT.clone(), goal_keys=["desired_goal"])


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"sampler": HindsightSampler()}, TypeError, "makes its own HindsightSampler: pass strategy= and k="),
        ({"storage": ListStorage(10)}, TypeError, "needs a TensorDict storage"),
        ({"storage": LazyTensorStorage(10, ndim=2)}, ValueError, "1-D storage of single transitions"),
        ({"writer": TensorDictMaxValueWriter()}, TypeError, "round-robin writer"),
        ({"transform": HindsightRelabel(REWARD)}, ValueError, "relabels every sample itself.*remove the"),
        ({"strategy": "futur"}, ValueError, "strategy must be one of"),
        ({"k": 4, "relabel_ratio": 0.5}, ValueError, "either relabel_ratio or k"),
        ({"reward_fn": 0.02}, TypeError, "reward_fn must be a GoalReward or a callable"),
        ({"goal_input": ("next", "x")}, ValueError, "builds the \\('next', ...\\) twin"),
    ],
)
def test_wrong_combinations_fail_when_built(kwargs, error, match):
    kwargs = {"storage": LazyTensorStorage(10), "reward_fn": REWARD, **kwargs}
    with pytest.raises(error, match=match):
        HindsightReplayBuffer(kwargs.pop("storage"), kwargs.pop("reward_fn"), **kwargs)


def test_a_goal_input_made_before_a_standalone_relabel_says_the_order_is_wrong():
    """The order mistake on the stand-alone pieces: the message names the transform and the order to use."""
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100), sampler=HindsightSampler(k=4), batch_size=16)
    data = episodes(3, 8)
    data["desired_goal"] = torch.rand(len(data), 2)
    rb.extend(data)
    wrong = Compose(ROOT.clone(), HindsightRelabel(REWARD, check_data=True))
    with pytest.raises(
        ValueError,
        match=r"'policy_input' .* made by CatTensors.*order is wrong.*"
        r"Compose\(HindsightRelabel\(...\), CatTensors\(...\)\)",
    ):
        wrong(rb.sample())


def test_state_dict_round_trip_and_repr():
    torch.manual_seed(4)
    rb = HindsightReplayBuffer(LazyTensorStorage(100), REWARD, strategy="final", k=1, batch_size=16, check_data=False)
    rb.extend(episodes(4, 8))
    rb.sample()
    rb.extend(episodes(1, 8))  # drops the batches drawn ahead: both buffers draw afresh
    other = HindsightReplayBuffer(LazyTensorStorage(100), REWARD, batch_size=16, check_data=False)
    other.load_state_dict(rb.state_dict())
    assert other.hindsight_sampler.strategy == "final" and other.hindsight_sampler.relabel_ratio == 0.5
    torch.manual_seed(5)
    a = rb.sample()
    torch.manual_seed(5)
    assert (a == other.sample()).all()
    assert "HindsightSampler(strategy='final', relabel_ratio=0.5)" in repr(rb)


def test_a_collector_batch_written_unflattened_is_refused_with_the_postproc_fix():
    rb = HindsightReplayBuffer(LazyTensorStorage(100), REWARD, batch_size=8)
    with pytest.raises(
        ValueError, match=r"shape \(2, 4\).*reshape\(-1\).*postproc=proposer.as_postproc\(flatten=True\)"
    ):
        rb.extend(episodes(2, 4).reshape(2, 4))
    assert len(rb) == 0
    rb.extend(episodes(2, 4))
    assert len(rb) == 8
