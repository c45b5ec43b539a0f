"""Tests of :class:`dcg.transforms.HindsightRelabel`: what a relabelled sample holds, end to end with a collector.

Stored transitions carry ``achieved_goal = [traj, step]`` and ``("next", "achieved_goal") = [traj, step + 0.5]``;
rewards and success flags are stored as sentinels (``7`` and ``True``) that no recomputation gives, so a row left as
stored is told from a recomputed one.
"""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import CatTensors, Compose, StepCounter, TransformedEnv

from dcg.buffers import HindsightReplayBuffer
from dcg.envs import CrossGrid
from dcg.reward import GoalReward
from dcg.samplers import HindsightSampler
from dcg.transforms import HindsightRelabel

REWARD = GoalReward(0.02)
FAR = -100.0  # the stored desired goal, far from every achieved goal


def episodes(n_traj: int, T: int, *, goal_dim: int = 2, truncate_last: bool = True) -> TensorDict:
    traj = torch.arange(n_traj).repeat_interleave(T).float()
    step = torch.arange(T).repeat(n_traj).float()
    n = n_traj * T
    pad = torch.zeros(n, goal_dim - 2)
    last = (step == T - 1).unsqueeze(-1) & truncate_last
    return TensorDict(
        {
            "observation": torch.randn(n, 4),
            "achieved_goal": torch.cat([torch.stack([traj, step], -1), pad], -1),
            "desired_goal": torch.full((n, 2), FAR),
            "collector": {"traj_ids": traj.long()},
            "next": {
                "observation": torch.randn(n, 4),
                "achieved_goal": torch.cat([torch.stack([traj, step + 0.5], -1), pad], -1),
                "desired_goal": torch.full((n, 2), FAR),
                "reward": torch.full((n, 1), 7.0),
                "success": torch.ones(n, 1, dtype=torch.bool),
                "done": last.clone(),
                "terminated": torch.zeros(n, 1, dtype=torch.bool),
                "truncated": last.clone(),
            },
        },
        batch_size=[n],
    )


def buffer(strategy="future", relabel_ratio=0.5, *, capacity=1000, batch_size=512, reward=REWARD, **kwargs):
    kwargs.setdefault("check_data", False)  # the stored rewards are sentinels (7) that no reward gives
    rb = HindsightReplayBuffer(
        LazyTensorStorage(capacity),
        reward,
        strategy=strategy,
        relabel_ratio=relabel_ratio,
        batch_size=batch_size,
        **kwargs,
    )
    return rb.hindsight_sampler, rb


# -- what a relabelled sample holds -------------------------------------------------------------------------------


def test_goals_reward_success_and_mask():
    torch.manual_seed(0)
    _, rb = buffer()
    rb.extend(episodes(10, 8))
    batch = rb.sample()
    rel = batch["relabelled"]
    assert rel.shape == (512, 1) and rel.dtype == torch.bool
    rel = rel.squeeze(-1)
    assert 0.4 < rel.float().mean() < 0.6
    goal, next_goal = batch["desired_goal"], batch["next", "desired_goal"]
    # rows left alone keep everything as stored
    assert bool((goal[~rel] == FAR).all()) and bool((next_goal[~rel] == FAR).all())
    assert bool((batch["next", "reward"][~rel] == 7).all()) and bool(batch["next", "success"][~rel].all())
    # relabelled rows: both goal entries hold a post-action achieved goal of the same trajectory, not before the step
    assert torch.equal(goal[rel], next_goal[rel])
    assert bool((goal[rel, 0] == batch["achieved_goal"][rel, 0]).all())
    assert bool((goal[rel, 1] >= batch["next", "achieved_goal"][rel, 1]).all())
    assert bool((goal[rel, 1] % 1 == 0.5).all())
    # the reward and success are recomputed from ("next", "achieved_goal") and the new goal
    want = REWARD(batch["next", "achieved_goal"][rel], goal[rel])
    assert torch.equal(batch["next", "reward"][rel], want)
    assert torch.equal(batch["next", "success"][rel], want == 0)
    own = rel & (goal == batch["next", "achieved_goal"]).all(-1)  # t' == t: the goal this very action reached
    assert bool(own.any()) and bool((batch["next", "reward"][own] == 0).all())
    assert bool(batch["next", "success"][own].all())
    assert bool((batch["next", "reward"][rel & ~own] == -1).all())
    # done flags untouched by default
    assert not bool(batch["next", "terminated"].any())
    assert torch.equal(batch["next", "done"], batch["next", "truncated"])


class CountingReward(GoalReward):
    calls = 0

    def reward_and_success(self, achieved, desired):
        self.calls += 1
        return super().reward_and_success(achieved, desired)


def test_rewards_computed_once_per_block_of_batches_and_right_for_each():
    torch.manual_seed(1)
    reward = CountingReward(0.02)
    _, rb = buffer(batches_ahead=4, batch_size=64, reward=reward)
    rb.extend(episodes(10, 8))
    for _ in range(6):  # batches 0-3 from the first block, 4-5 from the second
        batch = rb.sample()
        rel = batch["relabelled"].squeeze(-1)
        want = REWARD(batch["next", "achieved_goal"][rel], batch["desired_goal"][rel])
        assert torch.equal(batch["next", "reward"][rel], want)
        assert torch.equal(batch["next", "success"][rel], want == 0)
        assert bool((batch["next", "reward"][~rel] == 7).all())
    assert reward.calls == 2
    rb.extend(episodes(1, 8))  # a write drops the rest of the second block: the next sample draws a third
    rb.sample()
    assert reward.calls == 3


@pytest.mark.parametrize("storage", ["tensor", "memmap"])
def test_stored_data_never_modified(storage, tmp_path):
    """The relabelling updates the sample's tensors in place: they must be copies, never views of the storage."""
    torch.manual_seed(6)
    st = LazyTensorStorage(100) if storage == "tensor" else LazyMemmapStorage(100, scratch_dir=tmp_path)
    rb = HindsightReplayBuffer(st, REWARD, relabel_ratio=0.8, terminate_on_success=True, check_data=False)
    rb.extend(episodes(10, 8))
    before = rb.storage._storage[: len(rb)].clone()
    for batch_size in (8, 64, 256):
        assert bool(rb.sample(batch_size)["relabelled"].any())
    assert (rb.storage._storage[: len(rb)] == before).all()


def test_terminate_on_success():
    torch.manual_seed(1)
    _, rb = buffer(terminate_on_success=True)
    rb.extend(episodes(10, 8))
    batch = rb.sample()
    rel = batch["relabelled"].squeeze(-1)
    success = batch["next", "success"].squeeze(-1)
    terminated = batch["next", "terminated"].squeeze(-1)
    truncated = batch["next", "truncated"].squeeze(-1)
    assert bool((rel & success).any()) and bool((rel & ~success).any())
    assert torch.equal(terminated[rel], success[rel])
    assert not bool(terminated[~rel].any())  # as stored
    assert torch.equal(batch["next", "done"].squeeze(-1), terminated | truncated)
    assert bool(batch["next", "done"].squeeze(-1)[rel & success & ~truncated].all())


def test_callable_reward_without_success_method():
    torch.manual_seed(2)

    def reward_fn(achieved, desired):
        return -(achieved - desired).norm(dim=-1, keepdim=True)

    _, rb = buffer(relabel_ratio=1.0, capacity=100, reward=reward_fn)
    rb.extend(episodes(3, 8))
    batch = rb.sample()
    want = reward_fn(batch["next", "achieved_goal"], batch["desired_goal"])
    assert torch.equal(batch["next", "reward"], want)
    assert torch.equal(batch["next", "success"], want == 0)
    assert bool((want == 0).any()) and bool((want < 0).any())


def test_cat_tensors_after_sees_the_new_goal():
    torch.manual_seed(3)
    transform = [
        CatTensors(["observation", "desired_goal"], "policy_input", del_keys=False, sort=False),
        CatTensors(
            [("next", "observation"), ("next", "desired_goal")], ("next", "policy_input"), del_keys=False, sort=False
        ),
    ]
    _, rb = buffer("episode", 0.8, transform=transform)
    rb.extend(episodes(10, 8))
    batch = rb.sample()
    rel = batch["relabelled"].squeeze(-1)
    assert bool(rel.any())
    assert torch.equal(batch["policy_input"][:, -2:], batch["desired_goal"])
    assert torch.equal(batch["next", "policy_input"][:, -2:], batch["desired_goal"])
    assert bool((batch["policy_input"][rel, -2:] != FAR).all())


def test_goal_keys_subset_and_custom_keys():
    torch.manual_seed(4)
    _, rb = buffer("final", 1.0, goal_keys=["desired_goal"])
    rb.relabelling.relabelled_key = "her"
    rb.extend(episodes(3, 5))
    batch = rb.sample()
    assert bool(batch["her"].all()) and "relabelled" not in batch.keys()
    assert bool((batch["desired_goal"][:, 1] == 4.5).all())
    assert bool((batch["next", "desired_goal"] == FAR).all())  # not in goal_keys: untouched

    # a goal entry that is absent is skipped
    _, rb = buffer("final", 1.0, capacity=100)
    data = episodes(3, 5)
    del data["next", "desired_goal"]
    rb.extend(data)
    assert bool((rb.sample()["desired_goal"][:, 1] == 4.5).all())


# -- a real collector into a buffer that wraps --------------------------------------------------------------------


@pytest.mark.parametrize("strategy", ["future", "final", "episode"])
def test_collector_crossgrid_wraparound(strategy):
    torch.manual_seed(5)
    env = TransformedEnv(CrossGrid(batch_size=4, horizon=20, seed=0), StepCounter())
    collector = Collector(env, policy=None, frames_per_batch=40, total_frames=40 * 14)
    capacity = 150  # 40 rows a batch: the ring wraps mid-batch and mid-trajectory
    _, rb = buffer(strategy, 0.8, capacity=capacity, batch_size=256)
    n_checked = 0
    try:
        for i, data in enumerate(collector):
            rb.extend(data.reshape(-1))
            if i % 3 == 1:  # several batches between some samples: rows overwritten more than once
                continue
            stored = rb.storage._storage[: len(rb)]
            traj = stored["collector", "traj_ids"].reshape(-1)
            steps = stored["step_count"].reshape(-1)
            batch = rb.sample()
            rel = batch["relabelled"].squeeze(-1)
            assert bool(rel.any())
            for row, goal in zip(batch["index"][rel].tolist(), batch["desired_goal"][rel], strict=True):
                same = traj == traj[row]
                # the goal is the post-action achieved goal of a stored row of the same trajectory
                match = same & (stored["next", "achieved_goal"] == goal).all(-1)
                assert bool(match.any()), f"goal {goal.tolist()} not achieved in trajectory {int(traj[row])}"
                goal_step = steps[match]
                if strategy == "future":
                    assert bool((goal_step >= steps[row]).any())
                elif strategy == "final":
                    assert bool((goal_step == steps[same].max()).any())
                n_checked += 1
            want = REWARD(batch["next", "achieved_goal"][rel], batch["desired_goal"][rel])
            assert torch.equal(batch["next", "reward"][rel], want)
            # rows left alone keep the env's reward for the env's goal
            keep = ~rel
            env_reward = REWARD(batch["next", "achieved_goal"][keep], batch["desired_goal"][keep])
            assert torch.equal(batch["next", "reward"][keep], env_reward)
    finally:
        collector.shutdown()
    assert rb.write_count > 3 * capacity and n_checked > 1000


# -- bad use ------------------------------------------------------------------------------------------------------


def test_the_sampler_is_not_an_argument_any_more():
    with pytest.raises(TypeError, match="takes the reward, not the sampler.*HindsightReplayBuffer"):
        HindsightRelabel(HindsightSampler())


def test_bad_reward_and_goal_keys():
    with pytest.raises(TypeError, match="reward_fn must be a GoalReward or a callable"):
        HindsightRelabel(0.02)
    with pytest.raises(ValueError, match="goal_keys must name at least one entry"):
        HindsightRelabel(REWARD, goal_keys=[])


def test_on_its_own_it_relabels_a_plain_buffers_sample():
    """A plain TorchRL buffer with a HindsightSampler writes the goals into the sample; the relabel applies them."""
    torch.manual_seed(7)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100), sampler=HindsightSampler(relabel_ratio=1.0))
    rb.extend(episodes(3, 8))
    sample = rb.sample(64)
    goals = sample["hindsight", "goal"].clone()
    batch = HindsightRelabel(REWARD, check_data=False)(sample)
    assert torch.equal(batch["desired_goal"], goals) and bool(batch["relabelled"].all())
    assert "hindsight" not in batch.keys()  # the info entries are consumed
    assert torch.equal(batch["next", "reward"], REWARD(batch["next", "achieved_goal"], goals))


def test_as_a_transform_of_a_plain_buffer_it_says_the_order_is_wrong():
    """TorchRL writes the sampler's info after the buffer's transforms: the relabel there finds no goals."""
    rb = TensorDictReplayBuffer(
        storage=LazyTensorStorage(100), sampler=HindsightSampler(), transform=HindsightRelabel(REWARD)
    )
    rb.extend(episodes(2, 4))
    with pytest.raises(RuntimeError, match=r"found no hindsight goals.*order is wrong.*HindsightReplayBuffer"):
        rb.sample(8)
    with pytest.raises(RuntimeError, match="found no hindsight goals"):  # a sample without the info
        HindsightRelabel(REWARD)(episodes(2, 4))


def test_a_batch_changed_before_the_relabel():
    sampler, rb = buffer()
    rb.extend(episodes(2, 4))
    _, info = sampler.sample(rb.storage, 8)
    with pytest.raises(RuntimeError, match="changed the batch. Relabel first"):
        HindsightRelabel(REWARD).relabel(rb.storage[torch.arange(5)], info)


def test_goal_shape_mismatch():
    sampler, rb = buffer()
    rb.extend(episodes(2, 4, goal_dim=3))  # achieved goals [3], desired goals [2]
    with pytest.raises(ValueError, match=r"shape \(512, 2\) but the hindsight goals .* shape \(512, 3\)"):
        rb.sample()


def test_missing_goal_entries_and_reward():
    sampler, rb = buffer()
    data = episodes(2, 4)
    del data["desired_goal"]
    del data["next", "desired_goal"]
    rb.extend(data)
    with pytest.raises(KeyError, match="found none of the goal entries"):
        rb.sample()
    sampler, rb = buffer()
    data = episodes(2, 4)
    del data["next", "reward"]
    rb.extend(data)
    with pytest.raises(KeyError, match=r"recomputes \('next', 'reward'\)"):
        rb.sample()


def test_batched_sample_rejected():
    sampler, rb = buffer()
    rb.extend(episodes(2, 4))
    _, info = sampler.sample(rb.storage, 8)
    with pytest.raises(ValueError, match=r"expects a \[batch\] sample"):
        HindsightRelabel(REWARD).relabel(episodes(2, 4).reshape(2, 4), info)


# -- checks of the stored data at the first sample ------------------------------------------------------------------
def _grid_collection(env_transform=None, frames: int = 2 * 40):
    """Two CrossGrid episodes of 40 steps from a collector, goals uniform, optionally with an env transform."""
    from dcg.proposers import UniformGoalProposer
    from dcg.transforms import ResetGoal

    base = CrossGrid(batch_size=2, horizon=40, seed=0)
    transforms = [ResetGoal(UniformGoalProposer(-1.0, 1.0, goal_dim=2, seed=0))]
    transforms += [env_transform] if env_transform is not None else []
    env = TransformedEnv(base, Compose(*transforms))
    collector = Collector(env, None, frames_per_batch=frames, total_frames=frames)
    data = next(iter(collector))
    collector.shutdown()
    return data.reshape(-1), base.reward_fn


def _relabel_buffer(reward_fn, **kwargs):
    return HindsightReplayBuffer(LazyTensorStorage(1000), reward_fn, strategy="future", k=4, batch_size=64, **kwargs)


def test_a_goal_derived_entry_stored_with_the_data_is_caught_at_the_first_sample():
    """The pitfall: CatTensors(["observation", "desired_goal"], "obs_goal") in the env, and the batches stored."""
    cat = CatTensors(["observation", "desired_goal"], "obs_goal", del_keys=False, sort=False)
    data, reward_fn = _grid_collection(cat)
    assert ("next", "obs_goal") in data.keys(True)
    rb = _relabel_buffer(reward_fn)
    rb.extend(data)
    with pytest.raises(ValueError, match=r"stored entry .*obs_goal.* holds the goal .* columns 8:10.*exclude"):
        rb.sample()
    # the fix the message names: store without it (and compute it after the relabel); or opt out of the check
    fixed = _relabel_buffer(reward_fn)
    fixed.extend(data.exclude("obs_goal", ("next", "obs_goal")))
    assert fixed.sample().shape == (64,)
    unchecked = _relabel_buffer(reward_fn, check_data=False)
    unchecked.extend(data)
    assert unchecked.sample().shape == (64,)


def test_a_reward_fn_of_another_convention_is_caught_at_the_first_sample():
    """Stored rewards 1 / 0 (a PointMaze's convention) relabelled with GoalReward's 0 / -1: two conventions mixed."""
    data, reward_fn = _grid_collection()
    maze_like = data.clone()
    maze_like["next", "reward"] = maze_like["next", "reward"] + 1.0  # 1 on success, 0 otherwise
    rb = _relabel_buffer(reward_fn)
    rb.extend(maze_like)
    with pytest.raises(ValueError, match=r"reward_fn does not give the stored rewards.*\[0\.0.*\[-1\.0"):
        rb.sample()
    right = _relabel_buffer(reward_fn)  # the env's own reward, as stored: no error
    right.extend(data)
    assert right.sample()["next", "reward"].unique().tolist() in ([-1.0], [-1.0, 0.0])
