"""Hindsight (HER) replay sampling cost: dcg against TorchRL's and Stable-Baselines3's HER buffers, in one run.

One *loop* is what HER training does between updates of a cycle (OpenAI baselines' HER settings,
``baselines/her/experiment/config.py``: 2 rollouts, then 40 batches of 256 per cycle, ``future`` with ``k = 4``;
Plappert et al. 2018, "Multi-Goal Reinforcement Learning", arXiv:1802.09464): write one batch of episodes from 2
envs (2 x 50 transitions, with trajectory ids), then sample 40 batches of 256 with ``future`` relabelling at ratio
0.8 (``k = 4``). Every buffer is pre-filled to ``--capacity`` transitions (1M) of
50-step episodes before the clock starts. Peers, timed in the same run, in interleaved rounds (so load from other
processes hits them alike), each on one CPU thread and timed in this process's CPU time (``time.process_time``), so
that other jobs on a shared machine do not inflate one peer more than another:

* ``floor``: TorchRL's plain :class:`~torchrl.data.TensorDictReplayBuffer` with a ``RandomSampler``, sampling the
  same batches without relabelling (gathering 256 rows from a 1M-row storage is the cost no sampler avoids);
* ``dcg``: :class:`dcg.buffers.HindsightReplayBuffer` (its ``HindsightSampler`` hands the goals to its
  ``HindsightRelabel`` in the sample info) over a ``LazyTensorStorage`` (pre-filled through ``extend``, so its
  bookkeeping is the real one; the full buffer wraps at every write);
* ``floor-gather`` and ``dcg-gather``: the same two on :class:`dcg.storages.IndexSelectStorage`, which packs each
  row's entries together and gathers the sampled rows with ``index_select`` (what ``recipes/her.py`` uses). The
  floor goal compares dcg with the floor on the same storage (``LazyTensorStorage``: what relabelling adds); the
  throughput goals take dcg as the recipe runs it (``dcg-gather``), and the script prints dcg on
  ``LazyTensorStorage`` against the peers too;
* ``torchrl-her``: :class:`torchrl.data.HERReplayBuffer` with ``achieved_goal_key=("next", "achieved_goal")``
  (its default, the pre-action goal, is off by one step), given twice the capacity because it crashes at the first
  sample after a write into a full storage (its episode-cache check ``key != self._last_cache_key`` compares a
  tuple holding a tensor: class ``HERReplayBuffer`` in ``torchrl/data/replay_buffers/her.py``, torchrl 0.14.1);
* ``sb3-her``: Stable-Baselines3's :class:`~stable_baselines3.HerReplayBuffer` (``n_envs=2``,
  ``n_sampled_goal=4``) with a ``DummyVecEnv`` of a trivial GoalEnv for ``compute_reward``; written one env step
  at a time through ``add`` (its only write API); pre-filled by writing its arrays and episode bookkeeping
  directly (what ``add`` would have left), since 500k ``add`` calls would take minutes.

All peers compute the same sparse reward (:class:`dcg.reward.GoalReward` with threshold 0.02, or its numpy twin
for SB3). Two sizes: goal 2 / observation 10 / action 2 (the thesis's grids) and goal 15 / observation 63 /
action 20 (HandReach). Prints ms per loop (median over the timed loops) per peer, then one line per ratio
(containing "ratio" and the peer's name) with the goal it is held to: dcg's throughput at least 2.5x TorchRL HER's
and 4x SB3's, and dcg's time at most 1.5x the floor's.

Usage (from the repository root; needs ``stable-baselines3``, skipped with a note if absent)::

    python benchmarks/her_sampling.py [--quick] [--capacity N] [--rounds R] [--loops K]
"""

from __future__ import annotations

import argparse
import gc
import logging
import os
import platform
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import HERReplayBuffer, LazyTensorStorage, RandomSampler, TensorDictReplayBuffer

from dcg.buffers import HindsightReplayBuffer
from dcg.reward import GoalReward
from dcg.storages import IndexSelectStorage

EPISODE = 50
N_ENVS = 2
BATCH = 256
SAMPLES_PER_LOOP = 40
RATIO = 0.8  # k = 4
THRESHOLD = 0.02
REWARD = GoalReward(THRESHOLD)
SIZES = ((2, 10, 2), (15, 63, 20))  # (goal, observation, action)
GOALS = {"torchrl-her": 2.5, "sb3-her": 4.0, "floor": 1.5}


def transitions(n_episodes: int, goal: int, obs: int, act: int, first_traj: int) -> TensorDict:
    """``n_episodes`` 50-step episodes, episode-major (as ``[n_envs, T].reshape(-1)`` of a collector batch)."""
    n = n_episodes * EPISODE
    traj = first_traj + torch.arange(n) // EPISODE
    last = (torch.arange(n) % EPISODE == EPISODE - 1).unsqueeze(-1)
    desired = torch.rand(n, goal)
    return TensorDict(
        {
            "observation": torch.randn(n, obs),
            "achieved_goal": torch.rand(n, goal),
            "desired_goal": desired,
            "action": torch.rand(n, act) * 2 - 1,
            "collector": {"traj_ids": traj},
            "next": {
                "observation": torch.randn(n, obs),
                "achieved_goal": torch.rand(n, goal),
                "desired_goal": desired.clone(),
                "reward": -torch.ones(n, 1),
                "success": torch.zeros(n, 1, dtype=torch.bool),
                "done": last.clone(),
                "terminated": torch.zeros(n, 1, dtype=torch.bool),
                "truncated": last.clone(),
            },
        },
        batch_size=[n],
    )


class Peer:
    """A buffer under test: ``write(i)`` writes the i-th loop's episodes, ``sample()`` draws one batch."""

    name: str
    write: Callable[[int], None]
    sample: Callable[[], object]


def _extend_in_chunks(rb, prefill: TensorDict, chunk: int = 100_000) -> None:
    for start in range(0, len(prefill), chunk):
        rb.extend(prefill[start : start + chunk])


def make_floor(prefill, writes, capacity, storage=LazyTensorStorage, name="floor"):
    rb = TensorDictReplayBuffer(storage=storage(capacity), sampler=RandomSampler(), batch_size=BATCH)
    _extend_in_chunks(rb, prefill)
    peer = Peer()
    peer.name, peer.write, peer.sample = name, lambda i: rb.extend(writes[i]), rb.sample
    return peer


def make_dcg(prefill, writes, capacity, storage=LazyTensorStorage, name="dcg"):
    rb = HindsightReplayBuffer(
        storage(capacity),
        REWARD,
        strategy="future",
        relabel_ratio=RATIO,
        check_data=False,  # synthetic data: rewards all -1
        batch_size=BATCH,
    )
    _extend_in_chunks(rb, prefill)
    batch = rb.sample()  # processes the pre-fill's bookkeeping (O(rows written), once)
    assert bool(batch["relabelled"].any())
    peer = Peer()
    peer.name, peer.write, peer.sample = name, lambda i: rb.extend(writes[i]), rb.sample
    return peer


def make_floor_gather(prefill, writes, capacity):
    return make_floor(prefill, writes, capacity, IndexSelectStorage, "floor-gather")


def make_dcg_gather(prefill, writes, capacity):
    return make_dcg(prefill, writes, capacity, IndexSelectStorage, "dcg-gather")


def make_torchrl_her(prefill, writes, capacity):
    def reward_fn(td):
        return REWARD(td["next", "achieved_goal"], td["desired_goal"])

    rb = HERReplayBuffer(
        reward_fn=reward_fn,
        her_ratio=RATIO,
        strategy="future",
        goal_key="desired_goal",
        achieved_goal_key=("next", "achieved_goal"),
        storage=LazyTensorStorage(2 * capacity),  # it crashes once full (see the module docstring)
        batch_size=BATCH,
    )
    _extend_in_chunks(rb, prefill)
    rb.sample()
    peer = Peer()
    peer.name, peer.write, peer.sample = "torchrl-her", lambda i: rb.extend(writes[i]), rb.sample
    return peer


def make_sb3_her(prefill, writes, capacity, goal, obs, act):
    import gymnasium as gym
    from gymnasium import spaces
    from stable_baselines3 import HerReplayBuffer
    from stable_baselines3.common.vec_env import DummyVecEnv

    class TrivialGoalEnv(gym.Env):
        observation_space = spaces.Dict(
            {
                "observation": spaces.Box(-np.inf, np.inf, (obs,), np.float32),
                "achieved_goal": spaces.Box(-np.inf, np.inf, (goal,), np.float32),
                "desired_goal": spaces.Box(-np.inf, np.inf, (goal,), np.float32),
            }
        )
        action_space = spaces.Box(-1.0, 1.0, (act,), np.float32)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return self.observation_space.sample(), {}

        def step(self, action):
            return self.observation_space.sample(), -1.0, False, False, {}

        def compute_reward(self, achieved_goal, desired_goal, info):  # GoalReward(0.02), in numpy
            return ((np.square(achieved_goal - desired_goal).sum(-1) < THRESHOLD) - 1.0).astype(np.float32)

    vec_env = DummyVecEnv([TrivialGoalEnv])
    env = vec_env.envs[0]
    rb = HerReplayBuffer(
        capacity,
        env.observation_space,
        env.action_space,
        env=vec_env,
        device="cpu",
        n_envs=N_ENVS,
        n_sampled_goal=round(RATIO / (1 - RATIO)),
        goal_selection_strategy="future",
    )
    per_env = rb.buffer_size  # capacity // n_envs rows, each holding one transition of every env
    assert per_env % EPISODE == 0

    def env_major(x: torch.Tensor) -> np.ndarray:  # [n_envs * per_env, ...] episode-major -> [per_env, n_envs, ...]
        return x[: N_ENVS * per_env].reshape(N_ENVS, per_env, *x.shape[1:]).transpose(0, 1).numpy()

    for key in ("observation", "achieved_goal", "desired_goal"):
        rb.observations[key][:] = env_major(prefill[key])
        rb.next_observations[key][:] = env_major(prefill["next", key])
    rb.actions[:] = env_major(prefill["action"])
    rb.rewards[:] = env_major(prefill["next", "reward"].squeeze(-1))
    rb.dones[:] = env_major(prefill["next", "done"].squeeze(-1).float())
    rb.timeouts[:] = rb.dones
    steps = np.arange(per_env)
    rb.ep_start[:] = ((steps // EPISODE) * EPISODE)[:, None]
    rb.ep_length[:] = EPISODE
    rb.pos, rb.full = 0, True
    rb._current_ep_start[:] = 0
    rb.sample(BATCH)

    # each loop's episodes as SB3's per-step add arguments: [n_envs, ...] arrays, one env step at a time
    def steps_of(td: TensorDict):
        td = td.reshape(N_ENVS, EPISODE)
        out = []
        for t in range(EPISODE):
            x = td[:, t]
            done = x["next", "done"].squeeze(-1).numpy()
            out.append(
                (
                    {k: x[k].numpy() for k in ("observation", "achieved_goal", "desired_goal")},
                    {k: x["next", k].numpy() for k in ("observation", "achieved_goal", "desired_goal")},
                    x["action"].numpy(),
                    x["next", "reward"].squeeze(-1).numpy(),
                    done,
                    [{"TimeLimit.truncated": bool(d)} for d in done],
                )
            )
        return out

    sb3_writes = [steps_of(w) for w in writes]

    def write(i):
        for args in sb3_writes[i]:
            rb.add(*args)

    peer = Peer()
    peer.name, peer.write, peer.sample = "sb3-her", write, lambda: rb.sample(BATCH)
    return peer


def run_size(goal, obs, act, args) -> dict[str, float]:
    n_loops = args.warmup + args.rounds * args.loops
    torch.manual_seed(0)
    np.random.seed(0)
    n_prefill = args.capacity // EPISODE
    prefill = transitions(n_prefill, goal, obs, act, first_traj=0)
    writes = [transitions(N_ENVS, goal, obs, act, first_traj=n_prefill + N_ENVS * i) for i in range(n_loops)]
    makers = [make_floor, make_floor_gather, make_dcg, make_dcg_gather, make_torchrl_her]
    try:
        import stable_baselines3  # noqa: F401

        makers.append(lambda *a: make_sb3_her(*a, goal, obs, act))
    except ImportError:
        print("  (stable-baselines3 not installed: sb3-her skipped; pip install stable-baselines3)")
    peers = []
    for make in makers:
        t0 = time.perf_counter()
        peers.append(make(prefill, writes, args.capacity))
        logging.info("%s pre-filled in %.1f s", peers[-1].name, time.perf_counter() - t0)
    del prefill
    gc.collect()

    def loop(peer, i):
        t0 = time.process_time()
        peer.write(i)
        for _ in range(SAMPLES_PER_LOOP):
            peer.sample()
        return time.process_time() - t0

    times: dict[str, list[float]] = {p.name: [] for p in peers}
    for peer in peers:  # warm-up
        for i in range(args.warmup):
            loop(peer, i)
    i = args.warmup
    for _ in range(args.rounds):
        for peer in peers:
            for j in range(args.loops):
                times[peer.name].append(loop(peer, i + j))
        i += args.loops
    return {name: statistics.median(t) for name, t in times.items()}


LABELS = {
    "floor": "TorchRL TensorDictReplayBuffer + RandomSampler, no relabelling",
    "floor-gather": "the same on dcg's IndexSelectStorage",
    "dcg": "dcg HindsightReplayBuffer, LazyTensorStorage",
    "dcg-gather": "the same on dcg's IndexSelectStorage (as recipes/her.py runs it)",
    "torchrl-her": 'torchrl.data.HERReplayBuffer, achieved_goal_key=("next", "achieved_goal")',
    "sb3-her": "stable_baselines3 HerReplayBuffer, n_envs=2, DummyVecEnv",
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="100k transitions, 2 rounds of 3 loops")
    parser.add_argument("--capacity", type=int, default=None, help="transitions stored (default 1,000,000)")
    parser.add_argument("--rounds", type=int, default=None, help="interleaved rounds over the peers (default 6)")
    parser.add_argument("--loops", type=int, default=None, help="timed loops per peer and round (default 5)")
    parser.add_argument("--warmup", type=int, default=None, help="untimed loops per peer first (default 3)")
    args = parser.parse_args()
    quick = args.quick
    args.capacity = args.capacity or (100_000 if quick else 1_000_000)
    args.rounds = args.rounds or (2 if quick else 6)
    args.loops = args.loops or (3 if quick else 5)
    args.warmup = args.warmup if args.warmup is not None else (1 if quick else 3)
    if args.capacity % (N_ENVS * EPISODE):
        parser.error(f"--capacity must be a multiple of {N_ENVS * EPISODE}")
    logging.basicConfig(level=logging.INFO if os.environ.get("HER_BENCH_VERBOSE") else logging.WARNING)
    torch.set_num_threads(1)

    print(
        f"her_sampling: {args.capacity:,} transitions stored ({EPISODE}-step episodes); loop = write {N_ENVS} x "
        f"{EPISODE} transitions + {SAMPLES_PER_LOOP} samples of {BATCH}; future, relabel ratio {RATIO}; "
        f"median of {args.rounds} x {args.loops} loops per peer after {args.warmup} warm-up; 1 thread; "
        f"torch {torch.__version__}, {platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    )
    met_all = True
    for goal, obs, act in SIZES:
        print(f"goal {goal}, observation {obs}, action {act}:")
        ms = {k: 1e3 * v for k, v in run_size(goal, obs, act, args).items()}
        for name, value in ms.items():
            print(f"  {name:12s} {value:8.2f} ms/loop   ({LABELS[name]})")
        lines = [  # (text, ratio, goal, at least or at most)
            ("dcg/floor time, both on LazyTensorStorage", ms["dcg"] / ms["floor"], GOALS["floor"], "<="),
            (
                "dcg-gather/floor-gather time, both on IndexSelectStorage",
                ms["dcg-gather"] / ms["floor-gather"],
                None,
                "",
            ),
        ]
        for peer in ("torchrl-her", "sb3-her"):
            if peer in ms:
                lines.append((f"dcg-gather/{peer} throughput", ms[peer] / ms["dcg-gather"], GOALS[peer], ">="))
                lines.append((f"dcg/{peer} throughput (dcg on LazyTensorStorage)", ms[peer] / ms["dcg"], None, ""))
        for text, ratio, goal_ratio, sense in lines:
            if goal_ratio is None:
                print(f"  ratio {text}: {ratio:5.2f}x")
                continue
            met = ratio <= goal_ratio if sense == "<=" else ratio >= goal_ratio
            met_all &= met
            print(f"  ratio {text}: {ratio:5.2f}x (goal {sense} {goal_ratio}x): {'met' if met else 'MISSED'}")
    print("all goals met" if met_all else "some goals missed")


if __name__ == "__main__":
    main()
