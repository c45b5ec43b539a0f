"""The goal layer's wiring mistakes end in an error or a one-time warning that names the fix.

The four ways a stock TorchRL loop over dcg's goal layer trained something other than what its user wrote, each
silent before: a learning proposer never observed, a goal-reading transform placed before ResetGoal, a goal-derived
input built at the root only (``tests/buffers/test_hindsight_buffer.py``), and ``Collector(replay_buffer=...)``,
which yields ``None`` so that nothing reaches ``observe``.
"""

from __future__ import annotations

import warnings

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage
from torchrl.envs import CatTensors, Compose, TransformedEnv

from dcg.buffers import HindsightReplayBuffer
from dcg.envs import CROSSGRID, CrossGrid
from dcg.modules import TargetDiscriminator
from dcg.proposers import DirectedHERProposer, UniformGoalProposer
from dcg.transforms import ResetGoal

HORIZON, ENVS = 10, 4


def directed(seed: int = 0) -> DirectedHERProposer:
    return DirectedHERProposer(TargetDiscriminator(2), CROSSGRID.targets(20, seed=seed), seed=seed)


def collect(proposer, batches: int, *, observe: bool = False, **collector_kwargs):
    env = TransformedEnv(CrossGrid(batch_size=ENVS, horizon=HORIZON, seed=0), ResetGoal(proposer))
    collector = Collector(
        env, None, frames_per_batch=ENVS * HORIZON, total_frames=ENVS * HORIZON * batches, **collector_kwargs
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for data in collector:
            if observe:
                proposer.observe(data)
    collector.shutdown()
    return [w for w in caught if "never observed" in str(w.message)]


# -- 1. a proposer that learns, never observed ----------------------------------------------------------------------


def test_a_learning_proposer_never_observed_warns_once_with_the_fix():
    caught = collect(directed(), 30)  # 30 batches: about 30 resets, observe never called
    assert len(caught) == 1, [str(w.message) for w in caught]
    message = str(caught[0].message)
    assert "DirectedHERProposer" in message and "proposer.observe(data)" in message
    assert "postproc=proposer.as_postproc()" in message


def test_no_warning_when_observed_or_when_the_proposer_does_not_learn():
    proposer = directed()
    assert collect(proposer, 30, observe=True) == [] and proposer.observed_batches == 30
    uniform = UniformGoalProposer(-1.0, 1.0, goal_dim=2, seed=0)
    assert not uniform.learns_from_data and collect(uniform, 30) == []


def test_as_postproc_observes_every_batch():
    proposer = directed()
    assert collect(proposer, 25, postproc=proposer.as_postproc()) == []
    assert proposer.observed_batches == 25 and proposer.last_goal_set.shape[0] > 0


# -- 2. a goal-reading transform before ResetGoal -------------------------------------------------------------------


def cat():
    return CatTensors(["observation", "desired_goal"], "policy_input", del_keys=False, sort=False)


def test_a_goal_reader_before_reset_goal_is_refused_with_the_order_to_use():
    reset_goal = ResetGoal(UniformGoalProposer(-1.0, 1.0, goal_dim=2, seed=0))
    with pytest.raises(
        ValueError,
        match=r"CatTensors reads 'desired_goal' but runs before ResetGoal.*"
        r"Compose\(ResetGoal\(...\), CatTensors\(...\)\)",
    ):
        TransformedEnv(CrossGrid(batch_size=2), Compose(cat(), reset_goal))


def test_a_dtype_cast_of_the_goal_before_reset_goal_is_allowed():
    """A cast before ResetGoal (DoubleToFloat on a gymnasium env's float64 goal): ResetGoal writes in the dtype it
    finds, so the cast changes nothing of its goals."""
    from torchrl.envs import DTypeCastTransform

    proposer = UniformGoalProposer(-1.0, 1.0, goal_dim=2, seed=0)
    cast = DTypeCastTransform(torch.float32, torch.float64, in_keys=["desired_goal"])
    td = TransformedEnv(CrossGrid(batch_size=2), Compose(cast, ResetGoal(proposer))).reset()
    assert td["desired_goal"].dtype == torch.float64 and bool((td["desired_goal"].abs() <= 1).all())


def test_a_goal_reader_inserted_before_it_later_is_caught_at_the_first_reset():
    env = TransformedEnv(CrossGrid(batch_size=2), ResetGoal(UniformGoalProposer(-1.0, 1.0, goal_dim=2, seed=0)))
    env.insert_transform(0, cat())
    with pytest.raises(ValueError, match="runs before ResetGoal"):
        env.reset()


def test_the_right_order_works_and_the_first_input_holds_the_proposers_goal():
    env = TransformedEnv(
        CrossGrid(batch_size=2), Compose(ResetGoal(UniformGoalProposer(-1.0, 1.0, goal_dim=2, seed=0)), cat())
    )
    td = env.reset()
    assert torch.equal(td["policy_input"][:, -2:], td["desired_goal"])


# -- 4. Collector(replay_buffer=...) --------------------------------------------------------------------------------


def test_a_collector_writing_into_the_buffer_observes_through_as_postproc():
    proposer = directed()
    rb = HindsightReplayBuffer(LazyTensorStorage(1000), CrossGrid().reward_fn, k=4, batch_size=16)
    caught = collect(proposer, 5, replay_buffer=rb, postproc=proposer.as_postproc(flatten=True))
    assert caught == [] and len(rb) == 5 * ENVS * HORIZON and proposer.observed_batches == 5
    assert rb.sample()["relabelled"].any()


def test_a_collector_writing_unflattened_batches_fails_with_the_fix():
    rb = HindsightReplayBuffer(LazyTensorStorage(1000), CrossGrid().reward_fn, k=4, batch_size=16)
    with pytest.raises(ValueError, match=r"postproc=proposer.as_postproc\(flatten=True\)"):
        collect(directed(), 2, replay_buffer=rb)
