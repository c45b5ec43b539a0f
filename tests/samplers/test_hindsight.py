"""Tests of :class:`dcg.samplers.HindsightSampler` against a slow, obvious reference of what the buffer holds.

Every transition written carries its ground truth: ``achieved_goal = [traj, step]`` and
``("next", "achieved_goal") = [traj, step + 0.5]`` (so a post-action goal is told from a pre-action one by its
``.5``). The reference replays the write history into a ring of ``capacity`` rows with plain Python loops and says,
for every storage row, which trajectory and step it holds and which steps of that trajectory are still stored.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections import defaultdict

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, ListStorage, TensorDictReplayBuffer

from dcg.buffers import HindsightReplayBuffer
from dcg.reward import GoalReward
from dcg.samplers import HindsightSampler
from dcg.samplers.hindsight import STRATEGIES, HindsightStrategy, info_keys
from dcg.transforms import HindsightRelabel

# -- data ---------------------------------------------------------------------------------------------------------


def transitions(records: list[tuple[int, int, bool]], *, with_traj: bool = True, goal_dim: int = 2) -> TensorDict:
    """A flat batch of transitions from ``(traj, step, done)`` records, in the given (write) order."""
    n = len(records)
    traj = torch.tensor([r[0] for r in records], dtype=torch.float32)
    step = torch.tensor([r[1] for r in records], dtype=torch.float32)
    done = torch.tensor([r[2] for r in records], dtype=torch.bool).reshape(n, 1)
    pad = torch.zeros(n, goal_dim - 2)
    achieved = torch.cat([torch.stack([traj, step], -1), pad], -1)
    next_achieved = torch.cat([torch.stack([traj, step + 0.5], -1), pad], -1)
    desired = torch.full((n, goal_dim), -100.0)
    data = {
        "observation": torch.randn(n, 3),
        "achieved_goal": achieved,
        "desired_goal": desired,
        "action": torch.randn(n, 2),
        "next": {
            "observation": torch.randn(n, 3),
            "achieved_goal": next_achieved,
            "desired_goal": desired.clone(),
            "reward": -torch.ones(n, 1),
            "done": done,
            "terminated": torch.zeros(n, 1, dtype=torch.bool),
            "truncated": done.clone(),
        },
    }
    if with_traj:
        data["collector"] = {"traj_ids": traj.long()}
    return TensorDict(data, batch_size=[n])


class FakeCollector:
    """Collector-like batches: ``n_envs`` envs with fixed episode lengths, ``[n_envs, T]`` flattened env-major.

    Trajectory ids are unique within the collector, counted from ``first_id`` in the order episodes start (as
    TorchRL's collectors do); two collectors get disjoint ranges.
    """

    def __init__(self, lengths: list[int], frames: int, first_id: int) -> None:
        self.lengths, self.frames = lengths, frames
        self.time = [0] * len(lengths)
        self.next_id = first_id
        self.traj = []
        for _ in lengths:
            self.traj.append(self.next_id)
            self.next_id += 1

    def batch(self) -> list[tuple[int, int, bool]]:
        out = []
        for e, length in enumerate(self.lengths):
            for _ in range(self.frames):
                step = self.time[e] % length
                if step == 0 and self.time[e] > 0:
                    self.traj[e] = self.next_id
                    self.next_id += 1
                out.append((self.traj[e], step, step == length - 1))
                self.time[e] += 1
        return out


# -- the reference ------------------------------------------------------------------------------------------------


def reference(history: list[tuple[int, int]], capacity: int):
    """Row contents and per-trajectory stored steps after round-robin writes of ``history`` into ``capacity`` rows."""
    rows: list[tuple[int, int] | None] = [None] * capacity
    for i, (traj, step) in enumerate(history):
        rows[i % capacity] = (traj, step)
    steps: dict[int, list[int]] = defaultdict(list)
    for row in rows:
        if row is not None:
            steps[row[0]].append(row[1])
    for v in steps.values():
        v.sort()
    return rows, dict(steps)


def check_draws(strategy, index, goal_rows, goals, relabel, rows, steps, next_achieved, seen=None) -> int:
    """Checks sampled ``(index, goal_row)`` pairs against the reference; returns the number relabelled."""
    n_stored = sum(r is not None for r in rows)
    assert goals.shape == (len(index), next_achieved.shape[-1])
    n_relabelled = 0
    for i, g, goal, rel in zip(index.tolist(), goal_rows.tolist(), goals, relabel.tolist(), strict=True):
        assert 0 <= i < n_stored and rows[i] is not None
        # the goal is the stored post-action achieved goal of goal_row (never the pre-action one)
        assert torch.equal(goal, next_achieved[g])
        assert goal[1].item() % 1 == 0.5
        if not rel:
            assert g == i
            continue
        n_relabelled += 1
        ti, si = rows[i]
        assert 0 <= g < n_stored and rows[g] is not None
        tg, sg = rows[g]
        assert goal[0].item() == tg and goal[1].item() == sg + 0.5
        if strategy == "random":
            if seen is not None:
                seen[i].add(g)
            continue
        assert tg == ti, f"goal of trajectory {tg} for a transition of trajectory {ti}"
        stored = steps[ti]
        assert sg in stored
        if strategy == "future":
            assert si <= sg <= stored[-1]
        elif strategy == "final":
            assert sg == stored[-1]
        if seen is not None:
            seen[i].add(sg)
    return n_relabelled


KEYS = info_keys()


def draw(sampler: HindsightSampler, rb: TensorDictReplayBuffer, batch_size: int):
    """``(index, goal_rows, goals, relabel)`` of one sample, from the sampler's info."""
    index, info = sampler.sample(rb.storage, batch_size)
    return index, info[KEYS["goal_row"]], info[KEYS["goal"]], info[KEYS["relabel"]]


def make_buffer(sampler, capacity, storage=None, batch_size=64):
    """A plain TorchRL buffer over ``sampler``: its samples hold the sampler's info entries (not applied)."""
    storage = storage if storage is not None else LazyTensorStorage(capacity)
    return TensorDictReplayBuffer(storage=storage, sampler=sampler, batch_size=batch_size)


def check_support(strategy, seen, rows, steps):
    """After many draws, every stored transition saw exactly the goal set its strategy allows."""
    for i, got in seen.items():
        ti, si = rows[i]
        stored = steps[ti]
        if strategy == "future":
            want = {s for s in stored if s >= si}
        elif strategy == "final":
            want = {stored[-1]}
        elif strategy == "episode":
            want = set(stored)
        else:
            continue
        assert got == want, f"row {i} (traj {ti}, step {si}): goal steps {sorted(got)} != {sorted(want)}"


# -- interleaved collectors, wrap-around --------------------------------------------------------------------------

# batches written between samples: several rounds write more than twice the capacity (rows overwritten twice)
SCHEDULE = [1, 2, 5, 1, 3, 6, 1, 1, 2, 7, 2, 1, 4, 1, 3, 5, 1, 2]
CAPACITY = 37  # not a multiple of any batch size (18 and 10) nor of their sum


def run_interleaved(sampler, rb, strategy, *, check_every=1, final_draws=20000):
    col_a = FakeCollector([7, 11, 60], frames=6, first_id=0)  # 18 rows a batch; one trajectory longer than the buffer
    col_b = FakeCollector([9, 4], frames=5, first_id=1000)  # 10 rows a batch
    history: list[tuple[int, int]] = []
    total_relabelled = total = 0
    turn = 0
    for round_, n_batches in enumerate(SCHEDULE):
        for _ in range(n_batches):
            records = (col_a if turn % 2 == 0 else col_b).batch()
            turn += 1
            index = rb.extend(transitions(records))
            # the writer is round robin: the reference's assumption
            assert index.tolist() == [(len(history) + j) % CAPACITY for j in range(len(records))]
            history.extend((t, s) for t, s, _ in records)
        if round_ % check_every:
            continue
        rows, steps = reference(history, CAPACITY)
        stored = rb.storage._storage[: len(rb)]
        # the reference agrees with what the storage holds
        assert [tuple(map(int, x)) for x in stored["achieved_goal"].tolist()] == rows[: len(rb)]
        for _ in range(3):  # the second and third come from the batches drawn ahead with the first (until a write)
            index, goal_rows, goals, relabel = draw(sampler, rb, 256)
            total += len(index)
            total_relabelled += check_draws(
                strategy, index, goal_rows, goals, relabel, rows, steps, stored["next", "achieved_goal"]
            )
    assert len(history) > 10 * CAPACITY
    rows, steps = reference(history, CAPACITY)
    stored = rb.storage._storage[: len(rb)]
    seen = defaultdict(set)
    index, goal_rows, goals, relabel = draw(sampler, rb, final_draws)
    check_draws(strategy, index, goal_rows, goals, relabel, rows, steps, stored["next", "achieved_goal"], seen)
    check_support(strategy, seen, rows, steps)
    assert set(index.tolist()) == set(range(CAPACITY))  # every stored row is drawn
    # the sampler's own view of the rows agrees, and its bookkeeping stays bounded: one slot per stored trajectory
    ids, _ = sampler.trajectory_of(torch.arange(len(rb)))
    assert ids.tolist() == [r[0] for r in rows]
    assert sorted(sampler._trajectories.id_of_slot.values()) == sorted(steps)
    assert len(sampler._trajectories.slot_count) <= 64
    return total_relabelled / total, seen


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_interleaved_collectors_wraparound(strategy):
    torch.manual_seed(0)
    sampler = HindsightSampler(strategy=strategy, relabel_ratio=0.8)
    rb = make_buffer(sampler, CAPACITY)
    frac, seen = run_interleaved(sampler, rb, strategy)
    assert abs(frac - 0.8) < 0.05
    if strategy == "random":
        # random goals cross trajectories and reach every stored row
        assert set().union(*seen.values()) == set(range(CAPACITY))


def test_interleaved_lazy_memmap_storage(tmp_path):
    torch.manual_seed(1)
    sampler = HindsightSampler(strategy="future", relabel_ratio=0.8)
    rb = make_buffer(sampler, CAPACITY, storage=LazyMemmapStorage(CAPACITY, scratch_dir=tmp_path / "s"))
    run_interleaved(sampler, rb, "future", check_every=3, final_draws=5000)


def test_sample_through_buffer_writes_goals_of_the_same_trajectory():
    """End to end: the goals written into ``rb.sample()`` decode to stored steps of the sampled row's trajectory."""
    torch.manual_seed(2)
    rb = HindsightReplayBuffer(LazyTensorStorage(CAPACITY), GoalReward(0.02), k=4, batch_size=128, check_data=False)
    col_a = FakeCollector([7, 11, 60], frames=6, first_id=0)
    col_b = FakeCollector([9, 4], frames=5, first_id=1000)
    history = []
    for round_ in range(12):
        for col in (col_a, col_b, col_a):
            records = col.batch()
            rb.extend(transitions(records))
            history.extend((t, s) for t, s, _ in records)
        rows, steps = reference(history, CAPACITY)
        batch = rb.sample()
        assert batch["relabelled"].shape == (128, 1) and batch["relabelled"].dtype == torch.bool
        for i, goal, next_goal, rel in zip(
            batch["index"].tolist(),
            batch["desired_goal"],
            batch["next", "desired_goal"],
            batch["relabelled"][:, 0],
            strict=True,
        ):
            assert torch.equal(goal, next_goal)
            if not rel:
                assert goal.tolist() == [-100.0, -100.0]
                continue
            ti, si = rows[i]
            tg, sg = int(goal[0]), goal[1].item() - 0.5
            assert tg == ti and sg in steps[ti] and sg >= si, (round_, i)


# -- the future distribution --------------------------------------------------------------------------------------


def test_future_offset_uniform_and_relabel_fraction():
    T = 50
    torch.manual_seed(3)
    sampler = HindsightSampler(strategy="future", relabel_ratio=0.8)
    rb = make_buffer(sampler, 100)
    rb.extend(transitions([(0, t, t == T - 1) for t in range(T)]))
    index, goal_rows, goals, relabel = draw(sampler, rb, 400_000)
    assert abs(relabel.float().mean().item() - 0.8) < 0.005
    steps = rb.storage._storage["achieved_goal"][:, 1].long()
    t, tp = steps[index[relabel]], steps[goal_rows[relabel]]
    offset = tp - t
    assert bool((offset >= 0).all()) and bool((tp <= T - 1).all())
    for fixed in (0, 10, 30):
        counts = torch.bincount(offset[t == fixed], minlength=T - fixed).double()
        assert len(counts) == T - fixed  # nothing beyond the episode's end
        expected = counts.sum() / (T - fixed)
        chi2 = ((counts - expected) ** 2 / expected).sum().item()
        df = T - fixed - 1
        # Wilson-Hilferty: the chi-square quantile at p = 1e-4 is about df * (1 - 2/(9 df) + 3.72 sqrt(2/(9 df)))^3
        bound = df * (1 - 2 / (9 * df) + 3.72 * math.sqrt(2 / (9 * df))) ** 3
        assert chi2 < bound, (fixed, chi2, bound)
    assert bool((offset[t == T - 1] == 0).all())
    # and the proportion of t' == t over all t averages 1/(T - t), i.e. offsets are not biased to either end
    mean_rel = (offset.double() / (T - t).double()).mean().item()
    assert abs(mean_rel - (1 - 1 / T * sum(1 / (T - s) for s in range(T))) / 2) < 0.01


# -- each strategy, ratios, k -------------------------------------------------------------------------------------


def single_episode_buffer(strategy, T=20, **kwargs):
    sampler = HindsightSampler(strategy=strategy, **kwargs)
    rb = make_buffer(sampler, 64)
    rb.extend(transitions([(5, t, t == T - 1) for t in range(T)]))
    rb.extend(transitions([(6, t, False) for t in range(7)]))  # an episode still running
    return sampler, rb


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_strategies_on_two_episodes(strategy):
    torch.manual_seed(4)
    sampler, rb = single_episode_buffer(strategy, relabel_ratio=1.0)
    index, goal_rows, goals, relabel = draw(sampler, rb, 20000)
    assert bool(relabel.all())
    src = rb.storage._storage["achieved_goal"]
    ti, si = src[index, 0].long(), src[index, 1].long()
    tg, sg = src[goal_rows, 0].long(), src[goal_rows, 1].long()
    last = torch.where(ti == 5, 19, 6)
    if strategy == "random":
        assert len(torch.unique(goal_rows)) == 27 and bool((ti != tg).any())
        return
    assert bool((ti == tg).all())
    if strategy == "future":
        assert bool(((sg >= si) & (sg <= last)).all())
        assert bool((sg == si).any()) and bool((sg == last).any())
    elif strategy == "final":
        assert bool((sg == last).all())
    else:
        assert bool((sg < si).any()) and bool((sg > si).any())
        assert set(sg[ti == 5].tolist()) == set(range(20)) and set(sg[ti == 6].tolist()) == set(range(7))


@pytest.mark.parametrize(
    ("kwargs", "ratio"),
    [({}, 0.8), ({"k": 4}, 0.8), ({"k": 1}, 0.5), ({"k": 0}, 0.0), ({"relabel_ratio": 0.3}, 0.3)],
)
def test_k_and_ratio(kwargs, ratio):
    torch.manual_seed(5)
    sampler, rb = single_episode_buffer("future", **kwargs)
    assert sampler.relabel_ratio == pytest.approx(ratio)
    _, _, _, relabel = draw(sampler, rb, 50000)
    assert abs(relabel.float().mean().item() - ratio) < 0.01


def test_ratio_zero_never_one_always():
    torch.manual_seed(6)
    for ratio, expect in ((0.0, False), (1.0, True)):
        sampler, rb = single_episode_buffer("episode", relabel_ratio=ratio)
        index, goal_rows, _, relabel = draw(sampler, rb, 5000)
        assert bool((relabel == expect).all())
        if not expect:
            assert torch.equal(goal_rows, index)
        batch = HindsightRelabel(GoalReward(0.02), check_data=False)(rb.sample(500))  # on its own, on the sample
        assert bool((batch["relabelled"] == expect).all())
        if not expect:
            assert bool((batch["desired_goal"] == -100).all()) and bool((batch["next", "reward"] == -1).all())


# -- done-flag fallback -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("strategy", ["future", "final", "episode"])
def test_done_flag_fallback(strategy):
    """No trajectory ids: episodes split at done flags, across extend calls, with wrap-around."""
    torch.manual_seed(7)
    lengths = [5, 13, 1, 8, 20, 3, 1, 1, 9, 30, 4, 6, 12, 2, 7] * 3
    records = [(ep, t, t == n - 1) for ep, n in enumerate(lengths) for t in range(n)]
    capacity = 23
    chunks = [7, 3, 11, 1, 50, 2, 9, 4, 60, 5, 13, 8, 2, 17, 6, 30, 3]
    sampler = HindsightSampler(strategy=strategy, relabel_ratio=0.8)
    rb = make_buffer(sampler, capacity)
    history, pos, n_checks = [], 0, 0
    while pos < len(records):
        for n in chunks:
            chunk = records[pos : pos + n]
            pos += n
            if not chunk:
                break
            rb.extend(transitions(chunk, with_traj=False))
            history.extend((t, s) for t, s, _ in chunk)
            rows, steps = reference(history, capacity)
            stored = rb.storage._storage[: len(rb)]
            index, goal_rows, goals, relabel = draw(sampler, rb, 128)
            check_draws(strategy, index, goal_rows, goals, relabel, rows, steps, stored["next", "achieved_goal"])
            n_checks += 1
    assert n_checks > 20
    seen = defaultdict(set)
    index, goal_rows, goals, relabel = draw(sampler, rb, 10000)
    check_draws(strategy, index, goal_rows, goals, relabel, rows, steps, stored["next", "achieved_goal"], seen)
    check_support(strategy, seen, rows, steps)


def test_done_flag_fallback_episode_running_across_extends():
    torch.manual_seed(8)
    sampler = HindsightSampler(strategy="final", relabel_ratio=1.0)
    rb = make_buffer(sampler, 100)
    rb.extend(transitions([(0, t, False) for t in range(4)], with_traj=False))
    _, goal_rows, _, _ = draw(sampler, rb, 50)
    assert set(goal_rows.tolist()) == {3}
    rb.extend(transitions([(0, 4, False), (0, 5, True), (1, 0, False)], with_traj=False))
    index, goal_rows, _, _ = draw(sampler, rb, 200)
    assert set(goal_rows[index < 6].tolist()) == {5} and set(goal_rows[index == 6].tolist()) == {6}


# -- storages and persistence -------------------------------------------------------------------------------------


def fill_for_state(rb):
    col_a = FakeCollector([7, 11, 60], frames=6, first_id=0)
    col_b = FakeCollector([9, 4], frames=5, first_id=1000)
    for _ in range(5):
        rb.extend(transitions(col_a.batch()))
        rb.extend(transitions(col_b.batch()))
        rb.sample()
    # unprocessed writes at save time (processed at the next sample, also after loading)
    rb.extend(transitions(col_a.batch()))
    rb.extend(transitions(col_b.batch()))


def assert_same_samples(rb1, rb2, n=5):
    for seed in range(n):
        torch.manual_seed(seed)
        a = rb1.sample()
        torch.manual_seed(seed)
        b = rb2.sample()
        assert (a == b).all(), f"different samples for seed {seed}"
        assert bool(a["relabelled"].any())


@pytest.mark.parametrize("storage", ["tensor", "memmap"])
def test_state_dict_round_trip(storage, tmp_path):
    def new():
        st = LazyTensorStorage(CAPACITY) if storage == "tensor" else LazyMemmapStorage(CAPACITY)
        return HindsightReplayBuffer(st, GoalReward(0.02), strategy="future", batch_size=64, check_data=False)

    rb1 = new()
    fill_for_state(rb1)
    state = rb1.state_dict()
    rb2 = new()
    rb2.load_state_dict(state)
    assert_same_samples(rb1, rb2)


def test_dumps_loads_round_trip(tmp_path):
    def new(sub):
        storage = LazyMemmapStorage(CAPACITY, scratch_dir=tmp_path / sub)
        return HindsightReplayBuffer(
            storage, GoalReward(0.02), strategy="episode", relabel_ratio=0.5, batch_size=64, check_data=False
        )

    rb1 = new("a")
    fill_for_state(rb1)
    rb1.dumps(tmp_path / "saved")
    rb2 = new("b")
    rb2.loads(tmp_path / "saved")
    assert rb2.sampler.strategy == "episode" and rb2.sampler.relabel_ratio == 0.5
    assert_same_samples(rb1, rb2)


def test_empty_resets_bookkeeping():
    sampler, rb = single_episode_buffer("final", relabel_ratio=1.0)
    rb.sample()
    rb.empty()
    rb.extend(transitions([(9, t, t == 2) for t in range(3)]))
    _, goal_rows, goals, _ = draw(sampler, rb, 100)
    assert set(goal_rows.tolist()) == {2} and bool((goals[:, 0] == 9).all())


def test_add_one_transition_at_a_time():
    torch.manual_seed(10)
    sampler = HindsightSampler(strategy="future", relabel_ratio=1.0)
    rb = make_buffer(sampler, 7)
    history = []
    records = [(e, t, t == 4) for e in range(4) for t in range(5)]
    for i, record in enumerate(records):
        rb.add(transitions([record])[0])
        history.append(record[:2])
        if i % 3 == 2:
            rows, steps = reference(history, 7)
            stored = rb.storage._storage[: len(rb)]
            index, goal_rows, goals, relabel = draw(sampler, rb, 200)
            check_draws("future", index, goal_rows, goals, relabel, rows, steps, stored["next", "achieved_goal"])


def test_prefetch_threads_keep_their_own_goals():
    torch.manual_seed(9)
    rb = HindsightReplayBuffer(
        LazyTensorStorage(200), GoalReward(0.02), relabel_ratio=1.0, batch_size=64, prefetch=3, check_data=False
    )
    rb.extend(transitions([(t // 10, t % 10, t % 10 == 9) for t in range(200)]))
    for _ in range(20):
        batch = rb.sample()
        src = batch["achieved_goal"]
        assert bool((batch["desired_goal"][:, 0] == src[:, 0]).all())
        assert bool((batch["desired_goal"][:, 1] >= src[:, 1] + 0.5).all())


# -- bad arguments ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"strategy": "futur"}, "strategy must be one of"),
        ({"relabel_ratio": -0.1}, r"relabel_ratio must be a number in \[0, 1\]"),
        ({"relabel_ratio": 1.5}, r"relabel_ratio must be a number in \[0, 1\]"),
        ({"relabel_ratio": float("nan")}, r"relabel_ratio must be a number in \[0, 1\]"),
        ({"relabel_ratio": "0.5"}, r"relabel_ratio must be a number in \[0, 1\]"),
        ({"relabel_ratio": 0.5, "k": 4}, "either relabel_ratio or k, not both"),
        ({"k": -1}, "k must be an int >= 0"),
        ({"k": 2.0}, "k must be an int >= 0"),
        ({"k": True}, "k must be an int >= 0"),
        ({"batches_ahead": 0}, "batches_ahead must be an int >= 1"),
        ({"batches_ahead": 2.0}, "batches_ahead must be an int >= 1"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        HindsightSampler(**kwargs)


def test_strategy_enum_and_strings():
    sampler = HindsightSampler(strategy=HindsightStrategy.FINAL)
    assert sampler.strategy is HindsightStrategy.FINAL and sampler.strategy == "final"
    sampler.strategy = "episode"  # applies from the next draw
    assert sampler.strategy is HindsightStrategy.EPISODE
    assert sampler.state_dict()["strategy"] == "episode" and type(sampler.state_dict()["strategy"]) is str
    assert repr(sampler) == "HindsightSampler(strategy='episode', relabel_ratio=0.8)"
    with pytest.raises(ValueError, match="strategy must be one of"):
        sampler.strategy = "latest"
    assert sampler.strategy is HindsightStrategy.EPISODE


def test_the_goals_travel_in_the_sample_info():
    torch.manual_seed(11)
    sampler, rb = single_episode_buffer("final", relabel_ratio=0.5)
    index, info = sampler.sample(rb.storage, 32)
    assert set(info) == {KEYS["goal"], KEYS["goal_row"], KEYS["relabel"]}  # no rewards without a reward_fn
    goals, goal_rows, relabel = info[KEYS["goal"]], info[KEYS["goal_row"]], info[KEYS["relabel"]]
    assert goals.shape == (32, 2) and relabel.dtype == torch.bool
    assert torch.equal(goal_rows[~relabel], index[~relabel])
    # a plain TorchRL buffer writes them into the sample, under ("hindsight", ...)
    sample = rb.sample(32)
    assert sample["hindsight", "goal"].shape == (32, 2) and sample["hindsight", "relabel"].shape == (32,)
    # with a reward_fn the sampler adds the rows' hindsight rewards and successes
    with_reward = HindsightSampler(strategy="final", relabel_ratio=0.5, reward_fn=GoalReward(0.02))
    rb2 = make_buffer(with_reward, 64)
    rb2.extend(rb.storage[torch.arange(len(rb))])
    index, info = with_reward.sample(rb2.storage, 32)
    achieved = rb2.storage[torch.arange(len(rb2))]["next", "achieved_goal"]
    want = GoalReward(0.02)(achieved[index], info[KEYS["goal"]])
    assert torch.equal(info[KEYS["reward"]], want)
    assert torch.equal(info[KEYS["success"]].reshape(want.shape), want == 0)


def test_missing_achieved_goal_key():
    sampler = HindsightSampler(achieved_goal_key=("next", "position"))
    rb = make_buffer(sampler, 10)
    rb.extend(transitions([(0, t, t == 4) for t in range(5)]))
    with pytest.raises(KeyError, match=r"reads hindsight goals from \('next', 'position'\)"):
        rb.sample()


def test_missing_traj_and_done_keys():
    sampler = HindsightSampler()
    rb = make_buffer(sampler, 10)
    td = transitions([(0, t, t == 4) for t in range(5)], with_traj=False)
    del td["next", "done"]
    rb.extend(td)
    with pytest.raises(KeyError, match=r"trajectory id entry \('collector', 'traj_ids'\).*done entry"):
        rb.sample()


def test_two_dimensional_storage():
    sampler = HindsightSampler()
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(40, ndim=2), sampler=sampler, batch_size=4)
    td = transitions([(e, t, t == 4) for e in range(2) for t in range(5)]).reshape(2, 5)
    with pytest.raises(ValueError, match="1-D storage of single transitions"):
        rb.extend(td)
    with pytest.raises(ValueError, match="1-D storage of single transitions"):
        rb.sample()


def test_list_storage_rejected():
    sampler = HindsightSampler()
    rb = TensorDictReplayBuffer(storage=ListStorage(10), sampler=sampler, batch_size=4)
    rb.extend(transitions([(0, t, t == 4) for t in range(5)]))
    with pytest.raises(TypeError, match="needs a TensorDict storage"):
        rb.sample()


def test_empty_buffer():
    sampler = HindsightSampler()
    rb = make_buffer(sampler, 10)
    with pytest.raises(RuntimeError, match="empty"):
        sampler.sample(rb.storage, 4)


# -- cost ---------------------------------------------------------------------------------------------------------


def _time_per_sample(n_stored: int) -> float:
    """Seconds per ``sample(256)`` in a full buffer of ``n_stored`` rows, with 100 rows written every 10 samples."""
    torch.manual_seed(0)
    episode = 50
    sampler = HindsightSampler(strategy="future")
    storage = LazyTensorStorage(n_stored)
    rb = TensorDictReplayBuffer(storage=storage, sampler=sampler, batch_size=256)

    def block(first_traj, n):
        traj = first_traj + torch.arange(n) // episode
        step = torch.arange(n) % episode
        return TensorDict(
            {
                "achieved_goal": torch.stack([traj, step], -1).float(),
                "collector": {"traj_ids": traj},
                "next": {"achieved_goal": torch.stack([traj, step], -1).float() + 0.5},
            },
            batch_size=[n],
        )

    chunk = min(n_stored, 200_000)
    for start in range(0, n_stored, chunk):
        rb.extend(block(start // episode, chunk))
    sampler.sample(storage, 256)  # processes the pre-fill
    new = [block(n_stored // episode + 2 * i, 100) for i in range(60)]
    best = float("inf")
    for rep in range(3):
        t0 = time.perf_counter()
        for i in range(20):
            rb.extend(new[rep * 20 + i])
            for _ in range(10):
                sampler.sample(storage, 256)
        best = min(best, (time.perf_counter() - t0) / 200)
    return best


@contextlib.contextmanager
def one_torch_thread():
    """torch on one thread inside, the thread count restored after (so later tests run as configured)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def test_sampling_cost_does_not_grow_with_buffer_size():
    with one_torch_thread():
        small, large = _time_per_sample(10_000), _time_per_sample(1_000_000)
    assert large < 3 * small, f"{large * 1e6:.0f} us per sample with 1M rows vs {small * 1e6:.0f} us with 10k"


def test_one_torch_thread_restores_the_thread_count():
    """The wall-clock test runs on one thread; the tests after it must run with the count they were configured with."""
    threads = torch.get_num_threads()
    with one_torch_thread():
        assert torch.get_num_threads() == 1
    assert torch.get_num_threads() == threads
    with pytest.raises(RuntimeError), one_torch_thread():
        raise RuntimeError  # restored on failure too
    assert torch.get_num_threads() == threads
