"""Env steps per second of the HER recipe's collection on a Shadow Hand task: in one process against TorchRL's
``MultiSyncCollector`` in 1, 2 and 4 worker processes (``recipes/her.py collector=multisync``), in one run.

What is timed is the recipe's own collection (its functions, loaded from ``recipes/her.py``), on
``recipes/configs/her_hand_reach.yaml`` (``dcg/HandReachThumbsUp-v0``, 50 steps per episode, 5 substeps) with
``goals=targets`` and ``n_envs = k`` (``--envs``, default 24: divisible by 1, 2 and 4), the recipe's exploring DDPG
actor (untrained) as the policy:

* ``in-process``: ``make_collector`` (``collector=env``, ``workers=1``): a stock ``Collector`` over
  ``TransformedEnv(GoalEnvBatch(k), ResetGoal(proposer))``, policy and simulations in this process;
* ``multisync(w)``: ``make_multisync_collector`` (``collector=multisync``, ``workers=w``):
  :class:`dcg.collectors.DriverGoalCollector`, ``w`` processes of ``k / w`` simulations and a policy copy each,
  the goals proposed here and the policy's weights synced before every batch (as in the recipe).

One chunk is one batch (an episode of every env, ``k * 50`` steps). Every collector is built first (not timed:
worker processes started, simulations built) and warmed up with one batch; then ``--repeats`` rounds time each for
at least ``--min-time`` seconds of wall time in turn (every other round in reverse order), all of them alive in
between (idle workers wait on their pipes). Wall time throughout, since the multi-process peers' work is in their
workers; the driver runs with one torch thread, as do the workers. The median over the rounds is reported, with
each peer's ratio to ``in-process`` of the same run. On ``c`` free cores ``w`` workers can at best step
``min(w, c)`` times as fast as one process (less the driver's share and the hand-offs); the load average is printed
before and after, as other jobs take cores away from the workers and stretch the figures.

Default: 2 rounds of 1.5 s, k = 24, about 1 to 2 minutes (most of it starting workers and building simulations).

Usage (from the repository root; needs ``pip install 'dcg[robotics]'``)::

    python benchmarks/collection.py [--envs K] [--workers 1,2,4] [--min-time SECONDS] [--repeats R]
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import time
from collections.abc import Callable, Iterator

import numpy as np
import torch
from hand_throughput import measure  # benchmarks/ is on sys.path when this file is run as a script
from recipe_files import load_recipe

logger = logging.getLogger("collection")

CONFIG = "recipes/configs/her_hand_reach.yaml"
Runner = tuple[Callable[[], int], Callable[[], None]]  # (collect one batch -> env steps, close)


def setup(her, k: int, workers: int | None) -> Runner:
    """The recipe's collector of ``k`` envs: in this process (``workers=None``) or ``collector=multisync``."""
    mode = ["collector=env", "workers=1"] if workers is None else ["collector=multisync", f"workers={workers}"]
    cfg = her.load_her_config([f"config={CONFIG}", "goals=targets", f"n_envs={k}", "progress=false", *mode])
    task = her.build_task(cfg)
    proposer, _ = her.build_proposer(cfg, task)
    if workers is None:
        env = her.make_env(cfg, task, k, proposer)
        agent = her.build_agent(cfg, task, env)
        collector = her.make_collector(cfg, task, env, agent.explore, cycles=10**6)
    else:
        spec_env = her.make_env(cfg, task, 1, proposer)
        agent = her.build_agent(cfg, task, spec_env)
        spec_env.close()
        collector = her.make_multisync_collector(cfg, task, proposer, agent, cycles=10**6, done=0)
    batches: Iterator = iter(collector)
    return (lambda: next(batches).numel()), collector.shutdown


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, default=24, help="k, the envs (a multiple of every worker count)")
    parser.add_argument("--workers", default="1,2,4", help="worker counts of the multisync peers, comma-separated")
    parser.add_argument("--min-time", type=float, default=1.5, help="seconds per sample (default 1.5)")
    parser.add_argument("--repeats", type=int, default=2, help="rounds; the median is reported (default 2)")
    args = parser.parse_args(argv)
    try:
        counts = [int(w) for w in args.workers.split(",")]
    except ValueError:
        parser.error(f"--workers must be comma-separated ints, got {args.workers!r}")
    if args.envs < 1 or any(w < 1 or args.envs % w for w in counts):
        parser.error(f"--envs ({args.envs}) must be a multiple of every worker count ({counts})")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    torch.set_num_threads(1)
    load_before = " ".join(f"{x:.2f}" for x in os.getloadavg())
    logger.info(
        "machine: %s, Python %s, %d logical CPUs, load average %s; torch %s threads=%d",
        platform.processor() or platform.machine(),
        platform.python_version(),
        os.cpu_count(),
        load_before,
        torch.__version__,
        torch.get_num_threads(),
    )
    her = load_recipe("her")
    setups: dict[str, Callable[[], Runner]] = {"in-process": lambda: setup(her, args.envs, None)}
    for w in counts:
        setups[f"multisync({w})"] = lambda w=w: setup(her, args.envs, w)
    samples = measure(setups, args.repeats, args.min_time, clock_of=lambda name: time.perf_counter)  # wall time
    results = {name: float(np.median(values)) for name, values in samples.items()}

    rule = "-" * 86
    print(f"\n{rule}\n{'HandReachThumbsUp, k = ' + str(args.envs):<30} {'steps/s (median)':>18} {'min .. max':>21}")
    print(rule)
    for name, value in results.items():
        print(f"{name:<30} {value:>18,.0f} {min(samples[name]):>9,.0f} .. {max(samples[name]):>8,.0f}")
    print(rule)
    for name, value in results.items():
        if name != "in-process":
            print(f"ratio {name} / in-process: {value / results['in-process']:.2f}x")
    cores = os.cpu_count() or 1
    load_after = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"bound: {cores} logical CPUs: at most min(w, {cores})x; load {load_before} before, {load_after} after")


if __name__ == "__main__":
    main()
