"""Env steps per second: dcg's batched CrossGrid against a plain numpy gymnasium peer, all in one run.

Timed, each on one CPU thread (``torch.set_num_threads(1)``, so that the batched torch env gets no more cores than
the numpy envs), with random actions in ``[-1, 1]^2`` generated before the clock starts:

* ``CrossGrid.step(n)``: :class:`dcg.envs.CrossGrid` with ``batch_size=n`` stepped by ``env.step`` and
  ``torchrl.envs.utils.step_mdp`` in a Python loop, one ``env.reset()`` per 150-step episode (reset time included);
* ``CrossGrid.step_and_maybe_reset(n)``: the same loop through ``env.step_and_maybe_reset`` (TorchRL's collector
  loop; resets the truncated envs itself);
* ``CrossGrid.rollout(n)``: ``env.rollout(150, policy)`` with a policy that reads the pre-generated actions;
* ``numpy Env``, ``numpy SyncVectorEnv(m)``: the numpy peer of ``benchmarks/numpy_pointmass.py`` (same dynamics,
  checked against dcg's before timing) alone and in :class:`gymnasium.vector.SyncVectorEnv` through ``make_vec``;
* ``dcg/CrossGrid-v0 SyncVectorEnv(m)``: the registered gymnasium env (:class:`dcg.envs.gym.GridGoalEnv`) the same
  way, and ``dcg/CrossGrid-v0 make_vec(n)``: its vector entry point (:class:`dcg.envs.gym.GridGoalVectorEnv`).

For n = 1, 256 and 4096. Prints a table of steps/s (env steps, i.e. batch size times ``step`` calls, per second),
one line per ratio (containing "ratio") and whether the goals (CrossGrid.step at least 15x the numpy
SyncVectorEnv(256) at n = 256, 100x at n = 4096) are met. Every measurement runs for at least ``--min-time``
seconds (after one warm-up chunk), in ``--repeats`` rounds over all measurements; the median is reported.
``--quick`` (one round of 0.3 s each, about 25 s) skips the slow 4096-copy numpy SyncVectorEnv.

Usage (from the repository root; the numpy peer is imported from this file's folder)::

    python benchmarks/env_throughput.py [--quick] [--min-time SECONDS] [--repeats K]
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import time
from collections.abc import Callable
from functools import partial

import gymnasium
import numpy as np
import torch
from numpy_pointmass import NumpyPointMassEnv  # benchmarks/ is on sys.path when this file is run as a script
from tensordict import TensorDictBase
from torchrl.envs.utils import step_mdp

import dcg  # noqa: F401  (registers dcg/CrossGrid-v0)
from dcg.envs import CrossGrid

logger = logging.getLogger("env_throughput")

HORIZON = 150
N_ACTIONS = 4 * HORIZON  # pre-generated steps of the vector envs, cycled (the others use one episode of actions)
PEER_ID = "bench/NumpyPointMass-v0"
DCG_ID = "dcg/CrossGrid-v0"


def _timed(run_chunk: Callable[[], int], min_time: float) -> float:
    """Steps/s of ``run_chunk`` (which returns the env steps it took), repeated for at least ``min_time`` seconds."""
    run_chunk()  # warm-up
    steps, start = 0, time.perf_counter()
    while True:
        steps += run_chunk()
        elapsed = time.perf_counter() - start
        if elapsed >= min_time:
            return steps / elapsed


def bench_torchrl_step(n: int, min_time: float) -> float:
    env = CrossGrid(batch_size=n, seed=0)
    actions = torch.rand(HORIZON, n, 2, generator=torch.Generator().manual_seed(0)) * 2 - 1

    def episode() -> int:
        td = env.reset()
        for t in range(HORIZON):
            td["action"] = actions[t]
            td = step_mdp(env.step(td))
        return HORIZON * n

    return _timed(episode, min_time)


def bench_torchrl_step_and_maybe_reset(n: int, min_time: float) -> float:
    env = CrossGrid(batch_size=n, seed=0)
    actions = torch.rand(HORIZON, n, 2, generator=torch.Generator().manual_seed(0)) * 2 - 1
    state = {"td": env.reset()}

    def chunk() -> int:
        td = state["td"]
        for t in range(HORIZON):
            td["action"] = actions[t]
            _, td = env.step_and_maybe_reset(td)
        state["td"] = td
        return HORIZON * n

    return _timed(chunk, min_time)


def bench_torchrl_rollout(n: int, min_time: float) -> float:
    env = CrossGrid(batch_size=n, seed=0)
    actions = torch.rand(HORIZON, n, 2, generator=torch.Generator().manual_seed(0)) * 2 - 1
    counter = {"t": 0}

    def policy(td: TensorDictBase) -> TensorDictBase:
        td["action"] = actions[counter["t"] % HORIZON]
        counter["t"] += 1
        return td

    def rollout() -> int:
        counter["t"] = 0
        out = env.rollout(HORIZON, policy)
        return out.numel()

    return _timed(rollout, min_time)


def bench_gym_env(make: Callable[[], gymnasium.Env], min_time: float) -> float:
    env = make()
    actions = np.random.default_rng(0).uniform(-1, 1, size=(HORIZON, 2)).astype(np.float32)
    env.reset(seed=0)

    def chunk() -> int:
        for t in range(HORIZON):
            _, _, terminated, truncated, _ = env.step(actions[t])
            if terminated or truncated:
                env.reset()
        return HORIZON

    return _timed(chunk, min_time)


def bench_vector_env(make: Callable[[], gymnasium.vector.VectorEnv], min_time: float) -> float:
    envs = make()
    n = envs.num_envs
    actions = np.random.default_rng(0).uniform(-1, 1, size=(N_ACTIONS, n, 2)).astype(np.float32)
    envs.reset(seed=0)
    state = {"t": 0}
    steps = max(1, min(HORIZON, 12800 // n))  # about 12800 env steps per chunk

    def chunk() -> int:
        t0 = state["t"]
        for t in range(t0, t0 + steps):
            envs.step(actions[t % N_ACTIONS])
        state["t"] = t0 + steps
        return steps * n

    return _timed(chunk, min_time)


def check_peer_matches_dcg(n_steps: int = 3 * HORIZON, tol: float = 1e-5) -> float:
    """Step the numpy peer and ``dcg/CrossGrid-v0`` with the same actions and goals; the largest observation gap."""
    peer, ours = NumpyPointMassEnv(), gymnasium.make(DCG_ID).unwrapped
    rng = np.random.default_rng(1)
    worst = 0.0
    for episode in range(n_steps // HORIZON):
        peer.reset(seed=episode)
        ours.reset(seed=episode)
        peer.goal = ours.goal.astype(np.float64)
        for a in rng.uniform(-1.2, 1.2, size=(HORIZON, 2)).astype(np.float32):
            obs_p, r_p, term_p, trunc_p, _ = peer.step(a)
            obs_o, r_o, term_o, trunc_o, _ = ours.step(a)
            worst = max(worst, float(np.abs(obs_p["observation"] - obs_o["observation"]).max()))
            if (r_p, term_p, trunc_p) != (r_o, term_o, trunc_o) or worst > tol:
                raise RuntimeError(f"numpy peer departs from {DCG_ID} (gap {worst:.2e}, rewards {r_p}/{r_o}).")
    return worst


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="short measurements, no 4096-copy SyncVectorEnvs")
    parser.add_argument("--min-time", type=float, default=None, help="seconds per measurement (default 1, quick 0.3)")
    parser.add_argument("--repeats", type=int, default=None, help="rounds, the median is reported (default 3, quick 1)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    min_time = args.min_time if args.min_time is not None else (0.3 if args.quick else 1.0)
    repeats = args.repeats if args.repeats is not None else (1 if args.quick else 3)
    torch.set_num_threads(1)
    gymnasium.register(PEER_ID, entry_point=NumpyPointMassEnv)
    gap = check_peer_matches_dcg()
    logger.info("numpy peer matches dcg/CrossGrid-v0 over %d steps (largest observation gap %.1e)", 3 * HORIZON, gap)
    logger.info(
        "machine: %s, %s, %d logical CPUs; torch %s threads=%d; gymnasium %s; numpy %s",
        platform.processor() or platform.machine(),
        platform.python_version(),
        os.cpu_count(),
        torch.__version__,
        torch.get_num_threads(),
        gymnasium.__version__,
        np.__version__,
    )

    benches: dict[str, Callable[[], float]] = {}
    for n in (1, 256, 4096):
        benches[f"CrossGrid.step(n={n})"] = partial(bench_torchrl_step, n, min_time)
        benches[f"CrossGrid.step_and_maybe_reset(n={n})"] = partial(bench_torchrl_step_and_maybe_reset, n, min_time)
        benches[f"CrossGrid.rollout(n={n})"] = partial(bench_torchrl_rollout, n, min_time)
    benches["numpy Env"] = partial(bench_gym_env, partial(gymnasium.make, PEER_ID), min_time)
    benches["dcg/CrossGrid-v0 Env"] = partial(bench_gym_env, partial(gymnasium.make, DCG_ID), min_time)
    for m in (256,) if args.quick else (256, 4096):
        make = partial(gymnasium.make_vec, PEER_ID, m, vectorization_mode="sync")
        benches[f"numpy SyncVectorEnv({m})"] = partial(bench_vector_env, make, min_time)
    make = partial(gymnasium.make_vec, DCG_ID, 256, vectorization_mode="sync")
    benches["dcg/CrossGrid-v0 SyncVectorEnv(256)"] = partial(bench_vector_env, make, min_time)
    for n in (1, 256, 4096):
        make = partial(gymnasium.make_vec, DCG_ID, n, vectorization_mode="vector_entry_point")
        benches[f"dcg/CrossGrid-v0 make_vec(n={n})"] = partial(bench_vector_env, make, min_time)

    # rounds over all the measurements, so that a slow spell of the machine hits them alike; the median is reported
    samples: dict[str, list[float]] = {name: [] for name in benches}
    for r in range(repeats):
        for name, bench in benches.items():
            samples[name].append(bench())
            logger.info("round %d/%d %-45s %14.0f steps/s", r + 1, repeats, name, samples[name][-1])
    results = {name: float(np.median(values)) for name, values in samples.items()}

    rule = "-" * 92
    print(f"\n{rule}\n{'measurement':<45} {'steps/s (median of ' + str(repeats) + ')':>22} {'min .. max':>23}\n{rule}")
    for name, value in results.items():
        print(f"{name:<45} {value:>22,.0f} {min(samples[name]):>11,.0f} .. {max(samples[name]):>9,.0f}")
    print(f"{rule}\n")

    peer = "numpy SyncVectorEnv(256)"
    kinds = ("step", "step_and_maybe_reset", "rollout")
    ratios = [(f"CrossGrid.{kind}(n={n})", peer) for kind in kinds for n in (1, 256, 4096)]
    ratios += [
        ("CrossGrid.step(n=1)", "numpy Env"),
        ("dcg/CrossGrid-v0 Env", "numpy Env"),
        ("dcg/CrossGrid-v0 SyncVectorEnv(256)", peer),
        *((f"dcg/CrossGrid-v0 make_vec(n={n})", peer) for n in (1, 256, 4096)),
    ]
    if "numpy SyncVectorEnv(4096)" in results:
        ratios += [("CrossGrid.step(n=4096)", "numpy SyncVectorEnv(4096)")]
        ratios += [("dcg/CrossGrid-v0 make_vec(n=4096)", "numpy SyncVectorEnv(4096)")]
    for num, den in ratios:
        ratio = results[num] / results[den]
        print(f"ratio {num} / {den}: {ratio:.1f}x" if ratio >= 10 else f"ratio {num} / {den}: {ratio:.2f}x")
    print()
    for n, goal in ((256, 15.0), (4096, 100.0)):
        ratio = results[f"CrossGrid.step(n={n})"] / results[peer]
        verdict = "met" if ratio >= goal else "NOT met"
        print(f"goal CrossGrid.step(n={n}) >= {goal:.0f}x {peer}: {ratio:.1f}x, {verdict}")


if __name__ == "__main__":
    main()
