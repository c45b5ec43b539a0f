"""Env steps per second of the Shadow Hand tasks: raw gymnasium against dcg's TorchRL pipeline, all in one run.

Timed for ``dcg/HandReachThumbsUp-v0`` (50 steps per episode) and ``dcg/HandBlockRotateX-v0`` (75), both at the
thesis's 5 substeps, with uniform random actions in ``[-1, 1]^20``, on one CPU thread per process
(``torch.set_num_threads(1)``):

* ``gymnasium.make``: the peer. ``gymnasium.make(id)`` (so with gymnasium's ``TimeLimit``, ``OrderEnforcing`` and
  ``PassiveEnvChecker`` wrappers) stepped by ``env.step`` in a Python loop, ``env.reset()`` at every episode end
  (reset time included); 100 episodes of actions generated before the clock starts, cycled (MuJoCo's cost per
  step depends on the contacts that the actions cause, so a few cycled episodes would not be a fair sample);
* ``GoalEnvBatch(k) Collector``: dcg's pipeline as the recipes run it,
  ``TransformedEnv(GoalEnvBatch(id, k), ResetGoal(TargetGoalProposer(targets)))`` (the training targets of
  :func:`dcg.envs.hand_targets.load_hand_targets`) under a stock ``torchrl.collectors.Collector`` with
  ``frames_per_batch = k * horizon`` (one episode of every env per batch) and a random policy
  (:class:`RandomPolicy`, drawing ``torch.rand`` actions at every step: its cost is counted);
* ``GoalEnvBatch(k) step_and_maybe_reset``: the same env stepped by ``env.step_and_maybe_reset`` in a Python loop
  (TorchRL's collector loop without the collector), actions generated before the clock starts;
* both for ``k`` = 24 and 48 (``--envs``): TorchRL's cost per ``step`` call (tensordict bookkeeping, transforms, the
  collector: several hundred microseconds here) is paid once per batch of ``k`` env steps, so it shrinks per env
  step as ``k`` grows (the recipes' hand configs collect 25 episodes at a time);
* ``ParallelEnv(w) x GoalEnvBatch(k/w) Collector``: ``TransformedEnv(ParallelEnv(w, GoalEnvBatch(id, k // w)),
  ResetGoal(...))`` under the same collector, for ``w = 1`` (one worker process, the cost of the process hop) and
  ``w = 2`` (on a 2-core machine that also runs other work this measures contention more than parallelism);
* ``SerialEnv(k) x GymEnv Collector``: the path dcg had before, ``SerialEnv(k, TransformedEnv(GymEnv(id),
  DoubleToFloat()))`` with ``ResetGoal`` on top, under the same collector (for reference; ``--no-gymenv`` skips it).

Steps/s counts env steps (batch size times ``step`` calls) per second of this process's CPU time
(``time.process_time``) for the peers that run in it, so that the other jobs of a shared machine do not stretch one
peer's time more than another's, and of wall time for the ``ParallelEnv`` peers (whose work is in their worker
processes; marked ``wall`` in the table). For each task every env is built first (not
timed: workers started, sims constructed) and warmed up with one chunk (an episode, or a collector batch); then
``--repeats`` rounds time each of them for at least ``--min-time`` seconds in turn (every other round in reverse
order), all of them staying alive in between (idle workers wait on their pipes), so that the measurements of a task
are interleaved closely and a slow spell of the machine hits them alike; the median over the rounds is reported.
Prints a table, one line per ratio (containing "ratio"), and for each task whether dcg's collector pipeline is
within 1.3x of raw gymnasium (``gymnasium.make`` steps/s over the pipeline's at most 1.3). The figures are only as
steady as the machine: on a busy one use the default rounds (or more) rather than ``--quick``. Default: 6 rounds
of 1.5 s (about 5 minutes); ``--quick``: 2 rounds of 0.5 s, ``k = 24`` only, without the ``SerialEnv`` of
``GymEnv`` (about a minute, most of it building envs and starting worker processes).

Usage (from the repository root; needs ``pip install 'dcg[robotics]'``)::

    python benchmarks/hand_throughput.py [--quick] [--envs K1,K2] [--min-time SECONDS] [--repeats R] [--no-gymenv]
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
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.collectors import Collector
from torchrl.envs import DoubleToFloat, EnvBase, GymEnv, ParallelEnv, SerialEnv, TransformedEnv

import dcg  # noqa: F401  (registers the ids)
from dcg.envs.goal_env_batch import GoalEnvBatch
from dcg.envs.hand_targets import load_hand_targets
from dcg.proposers import TargetGoalProposer
from dcg.transforms import ResetGoal

logger = logging.getLogger("hand_throughput")

TASKS = ("dcg/HandReachThumbsUp-v0", "dcg/HandBlockRotateX-v0")
GOAL = 1.3  # raw gymnasium steps/s over the pipeline's, at most
N_EPISODES = 4  # pre-generated episodes of actions of every env of the batch (4 k episodes in all), cycled
RAW_EPISODES = 100  # pre-generated episodes of actions of the raw gymnasium env, cycled


class RandomPolicy(TensorDictModuleBase):
    """A random policy: uniform actions in ``[-1, 1]^action_dim`` for every env of the batch, drawn at each call.

    A ``TensorDictModuleBase`` writing its output itself: a plain ``TensorDictModule`` passes every output through
    ``TensorDict.from_any``, which in tensordict 0.14.3 calls ``importlib.util.find_spec("pandas")`` each time (about
    30 us here, where pandas is not installed), a cost of the policy wrapper, not of the env pipeline.
    """

    def __init__(self, action_dim: int) -> None:
        super().__init__()
        self.in_keys, self.out_keys = ["observation"], ["action"]
        self.action_dim = action_dim

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        shape = tensordict.get("observation").shape[:-1]
        tensordict.set("action", torch.rand(*shape, self.action_dim) * 2 - 1)
        return tensordict


Runner = tuple[Callable[[], int], Callable[[], None]]  # (run one chunk -> env steps taken, close)


def _clock(name: str) -> Callable[[], float]:
    """CPU time of this process for the peers that run in it; wall time for those with worker processes."""
    return time.perf_counter if "ParallelEnv" in name else time.process_time


def _timed(run_chunk: Callable[[], int], min_time: float, clock: Callable[[], float]) -> float:
    """Steps/s of ``run_chunk`` (which returns the env steps it took), repeated for at least ``min_time`` seconds."""
    steps, start = 0, clock()
    while True:
        steps += run_chunk()
        elapsed = clock() - start
        if elapsed >= min_time:
            return steps / elapsed


def _horizon(env_id: str) -> int:
    return int(gymnasium.spec(env_id).max_episode_steps)


def _with_goals(env_id: str, base: EnvBase) -> TransformedEnv:
    targets = load_hand_targets(env_id)["train"]
    return TransformedEnv(base, ResetGoal(TargetGoalProposer(targets, seed=0)))


def setup_gymnasium(env_id: str) -> Runner:
    """Raw gymnasium: one chunk is one episode's worth of ``env.step`` calls."""
    env = gymnasium.make(env_id)
    horizon = _horizon(env_id)
    actions = np.random.default_rng(0).uniform(-1, 1, (RAW_EPISODES * horizon, 20)).astype(np.float32)
    env.reset(seed=0)
    state = {"t": 0}

    def chunk() -> int:
        t0 = state["t"]
        for t in range(t0, t0 + horizon):
            _, _, terminated, truncated, _ = env.step(actions[t % len(actions)])
            if terminated or truncated:
                env.reset()
        state["t"] = t0 + horizon
        return horizon

    return chunk, env.close


def setup_step_and_maybe_reset(env_id: str, k: int) -> Runner:
    """dcg's pipeline stepped by ``step_and_maybe_reset``: one chunk is ``horizon`` steps of the ``k`` envs."""
    env = _with_goals(env_id, GoalEnvBatch(env_id, k, seed=0))
    horizon = _horizon(env_id)
    actions = torch.rand(N_EPISODES * horizon, k, 20, generator=torch.Generator().manual_seed(0)) * 2 - 1
    state = {"td": env.reset(), "t": 0}

    def chunk() -> int:
        td, t0 = state["td"], state["t"]
        for t in range(t0, t0 + horizon):
            td["action"] = actions[t % len(actions)]
            _, td = env.step_and_maybe_reset(td)
        state["td"], state["t"] = td, t0 + horizon
        return horizon * k

    return chunk, env.close


def setup_collector(env_id: str, make_base: Callable[[], EnvBase]) -> Runner:
    """``make_base()`` with ``ResetGoal`` under a ``Collector``: one chunk is one batch (an episode of every env)."""
    env = _with_goals(env_id, make_base())
    env.set_seed(0)
    n = env.batch_size.numel()
    collector = Collector(
        env,
        RandomPolicy(20),
        frames_per_batch=n * _horizon(env_id),
        total_frames=-1,
        auto_register_policy_transforms=False,
    )
    batches = iter(collector)

    def close() -> None:
        collector.shutdown()  # closes the env too
        env.close(raise_if_closed=False)

    return (lambda: next(batches).numel()), close


def _gym_env(env_id: str) -> TransformedEnv:
    return TransformedEnv(GymEnv(env_id), DoubleToFloat())


def measure(
    setups: dict[str, Callable[[], Runner]],
    repeats: int,
    min_time: float,
    clock_of: Callable[[str], Callable[[], float]] = _clock,
) -> dict[str, list[float]]:
    """Build every runner, warm each up with one chunk, then ``repeats`` rounds of ``min_time`` seconds over all,
    each peer timed by the clock ``clock_of(name)`` (default: CPU time, wall time for ``ParallelEnv`` peers).

    The runners stay alive across the rounds (idle worker processes wait on their pipes), so the rounds interleave
    the measurements closely; every other round runs them in reverse order.
    """
    runners = {}
    try:
        for name, setup in setups.items():
            runners[name] = setup()
            runners[name][0]()  # warm-up
        samples: dict[str, list[float]] = {name: [] for name in setups}
        for r in range(repeats):
            for name in list(runners)[:: -1 if r % 2 else 1]:
                samples[name].append(_timed(runners[name][0], min_time, clock_of(name)))
                logger.info("round %d/%d %-72s %9.0f steps/s", r + 1, repeats, name, samples[name][-1])
        return samples
    finally:
        for _, close in runners.values():
            close()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="2 rounds of 0.5 s, k = 24, no SerialEnv of GymEnv")
    parser.add_argument(
        "--envs",
        default=None,
        help="k, the envs of the pipeline, comma-separated (default 24,48; quick 24); "
        "the first (even) is also split over the workers",
    )
    parser.add_argument("--min-time", type=float, default=None, help="seconds per sample (default 1.5, quick 0.5)")
    parser.add_argument("--repeats", type=int, default=None, help="rounds, the median is reported (default 6, quick 2)")
    parser.add_argument("--no-gymenv", action="store_true", help="skip the SerialEnv of GymEnv")
    args = parser.parse_args(argv)
    try:
        ks = [int(x) for x in (args.envs or ("24" if args.quick else "24,48")).split(",")]
    except ValueError:
        parser.error(f"--envs must be comma-separated ints, got {args.envs!r}")
    if any(k < 1 for k in ks) or ks[0] < 2 or ks[0] % 2:
        parser.error(f"--envs must be ints >= 1, the first even (it is split over 2 workers), got {args.envs!r}")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    min_time = args.min_time if args.min_time is not None else (0.5 if args.quick else 1.5)
    repeats = args.repeats if args.repeats is not None else (2 if args.quick else 6)
    gymenv = not (args.quick or args.no_gymenv)
    k = ks[0]
    torch.set_num_threads(1)
    logger.info(
        "machine: %s, Python %s, %d logical CPUs, load average %s; torch %s threads=%d; gymnasium %s",
        platform.processor() or platform.machine(),
        platform.python_version(),
        os.cpu_count(),
        " ".join(f"{x:.2f}" for x in os.getloadavg()),
        torch.__version__,
        torch.get_num_threads(),
        gymnasium.__version__,
    )

    samples: dict[str, list[float]] = {}
    for env_id in TASKS:  # one task at a time: its envs are all alive during its rounds
        setups: dict[str, Callable[[], Runner]] = {f"{env_id} gymnasium.make": partial(setup_gymnasium, env_id)}
        for n in ks:
            make = partial(GoalEnvBatch, env_id, n, seed=0)
            setups[f"{env_id} GoalEnvBatch({n}) Collector"] = partial(setup_collector, env_id, make)
            setups[f"{env_id} GoalEnvBatch({n}) step_and_maybe_reset"] = partial(setup_step_and_maybe_reset, env_id, n)
        for w in (1, 2):
            make = partial(ParallelEnv, w, partial(GoalEnvBatch, env_id, k // w))
            setups[f"{env_id} ParallelEnv({w}) x GoalEnvBatch({k // w}) Collector"] = partial(
                setup_collector, env_id, make
            )
        if gymenv:
            make = partial(SerialEnv, k, partial(_gym_env, env_id))
            setups[f"{env_id} SerialEnv({k}) x GymEnv Collector"] = partial(setup_collector, env_id, make)
        samples.update(measure(setups, repeats, min_time))
    results = {name: float(np.median(values)) for name, values in samples.items()}

    rule = "-" * 118
    head = f"{'measurement':<67} {'time':>4} {'steps/s (median of ' + str(repeats) + ')':>22} {'min .. max':>21}"
    print(f"\n{rule}\n{head}\n{rule}")
    for name, value in results.items():
        clock = "wall" if _clock(name) is time.perf_counter else "cpu"
        print(f"{name:<67} {clock:>4} {value:>22,.0f} {min(samples[name]):>9,.0f} .. {max(samples[name]):>8,.0f}")
    print(f"{rule}\n")

    verdicts = []
    for env_id in TASKS:
        peer = f"{env_id} gymnasium.make"
        for name in results:
            if name.startswith(env_id) and name != peer:
                ratio = results[peer] / results[name]
                short = name[len(env_id) + 1 :]
                goal = f" (goal: within {GOAL}x)" if short.startswith("GoalEnvBatch") else ""
                print(f"ratio {env_id}: gymnasium.make / {short}: {ratio:.2f}x{goal}")
        for n in ks:
            ratio = results[peer] / results[f"{env_id} GoalEnvBatch({n}) Collector"]
            verdicts.append(
                f"goal {env_id}: GoalEnvBatch({n}) Collector within {GOAL}x of gymnasium.make: {ratio:.2f}x, "
                + ("met" if ratio <= GOAL else "NOT met")
            )
    print()
    print("\n".join(verdicts))


if __name__ == "__main__":
    main()
