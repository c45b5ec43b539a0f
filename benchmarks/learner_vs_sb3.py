"""dcg's DDPG + HER recipe against Stable-Baselines3's SAC + HER on FetchReach-v4: env steps and CPU time to 0.9.

Peers, each run in a fresh child process of this script, one thread (``torch.set_num_threads(1)``), 3 seeds each,
interleaved (dcg seed 0, SB3 seed 0, dcg seed 1, ...), so that a busy spell of a shared machine hits both alike:

* ``dcg``: ``recipes/her.py`` itself (its ``main``, imported) with ``recipes/configs/her_fetch.yaml``: plain HER
  (``goals=env``) at OpenAI baselines' single-worker Fetch settings (``baselines/her/experiment/config.py``: 2
  episodes of 50 steps then 40 updates of batch 256 per cycle, 3 x 256 nets, ``future`` with ``k = 4``);
  ``checkpoint_every`` is set past the budget, so no checkpoint is written before the run stops.
* ``sb3``: ``stable_baselines3.SAC`` with ``HerReplayBuffer`` at rl-baselines3-zoo's documented FetchReach settings
  (``hyperparams/sac.yml``, entry ``FetchReach-v1``: ``MultiInputPolicy``, buffer 1e6, ``ent_coef='auto'``, batch
  256, gamma 0.95, learning rate 1e-3, ``learning_starts`` 1000, ``normalize: True``, ``future`` with
  ``n_sampled_goal=4``, ``net_arch=[64, 64]``; SAC's defaults otherwise: one gradient step per env step, tau
  0.005). ``normalize: True`` is the zoo's ``VecNormalize`` of observation and reward with the algorithm's gamma
  (``rl_zoo3/exp_manager.py``, ``_preprocess_normalization`` and ``_maybe_normalize``); one env in a
  ``DummyVecEnv``, as the zoo makes it.

The same evaluation for both, every 500 env steps (dcg: every 5 cycles of 100 steps): the deterministic policy runs
one 50-step episode on each of 50 FetchReach-v4 envs reset with seeds ``1234 + i`` (so the same 50 goals every time,
for both learners), and the success is the share whose last step reports ``info["is_success"]`` (the measure of
SB3's evaluation and of baselines' test rollouts); the share that succeeds at any step (dcg's coverage measure) is
printed too. SB3's policy sees the observations through its ``VecNormalize`` statistics, dcg's through its own
normalisers (inside the actor).

A run stops at its first evaluation at or above ``--target`` (0.9) or at ``--budget`` env steps (20,000: the zoo's
``n_timesteps``). Reported per run: env steps and CPU time to the target. CPU time is the child process's own
(``time.process_time``: all its threads) plus that of any child processes it waited for (``resource.getrusage``;
dcg's in-process collector and SB3's ``DummyVecEnv`` have none), from just before the learner is built (imports
excluded) to the evaluation that reaches the target, with the time spent evaluating left out (this script's
evaluations, and dcg's own coverage evaluation and evaluation envs, are the benchmark's cost, not the learner's).
Wall time is printed too, and the load average before each run: on a shared machine it is the context of every
figure. Goal: dcg's median CPU time to 0.9 at most half of SB3's.

Usage (from the repository root; needs gymnasium-robotics and stable-baselines3, the ``bench`` extra)::

    python benchmarks/learner_vs_sb3.py [--seeds 0 1 2] [--target 0.9] [--budget 20000]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "FetchReach-v4"
EVAL_EVERY = 500  # env steps
N_EVAL = 50
EVAL_SEED = 1234
HORIZON = 50
SB3_SETTINGS = {  # rl-baselines3-zoo hyperparams/sac.yml, FetchReach-v1
    "buffer_size": 1_000_000,
    "ent_coef": "auto",
    "batch_size": 256,
    "gamma": 0.95,
    "learning_rate": 0.001,
    "learning_starts": 1000,
}
Policy = Callable[[dict[str, np.ndarray]], np.ndarray]


def cpu_seconds() -> float:
    """This process's CPU time (all threads) plus that of the child processes it waited for."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


class Evaluator:
    """The common evaluation: ``N_EVAL`` envs reset with fixed seeds, one deterministic episode each.

    Keeps the clock: :meth:`pause` / :meth:`resume` bracket evaluation work, whose CPU time is left out of
    :meth:`train_cpu`.
    """

    def __init__(self) -> None:
        self.start, self.paused, self.eval_cpu = cpu_seconds(), None, 0.0
        self.wall0 = time.perf_counter()
        self.envs: list | None = None
        self.points: list[dict[str, float]] = []

    def pause(self) -> None:
        self.paused = cpu_seconds()

    def resume(self) -> None:
        self.eval_cpu += cpu_seconds() - self.paused
        self.paused = None

    def train_cpu(self) -> float:
        now = self.paused if self.paused is not None else cpu_seconds()
        return now - self.start - self.eval_cpu

    def success(self, policy: Policy) -> tuple[float, float]:
        """(share successful at the last step, share successful at any step) of the ``N_EVAL`` episodes."""
        import gymnasium as gym
        import gymnasium_robotics

        gym.register_envs(gymnasium_robotics)
        if self.envs is None:
            self.envs = [gym.make(ENV_ID) for _ in range(N_EVAL)]
        obs = [env.reset(seed=EVAL_SEED + i)[0] for i, env in enumerate(self.envs)]
        last = np.zeros(N_EVAL, dtype=bool)
        anytime = np.zeros(N_EVAL, dtype=bool)
        for _ in range(HORIZON):
            batch = {key: np.stack([o[key] for o in obs]) for key in obs[0]}
            actions = policy(batch)
            for i, (env, action) in enumerate(zip(self.envs, actions, strict=True)):
                obs[i], _, _, _, info = env.step(action)
                last[i] = bool(info["is_success"])
                anytime[i] |= last[i]
        return float(last.mean()), float(anytime.mean())

    def record(self, env_steps: int, policy: Policy) -> bool:
        """Evaluates at ``env_steps`` (clock paused); ``True`` once the target is reached."""
        final, anytime = self.success(policy)
        point = {"env_steps": env_steps, "success": final, "success_any": anytime, "cpu_s": self.train_cpu()}
        point["wall_s"] = time.perf_counter() - self.wall0
        self.points.append(point)
        return final >= TARGET


TARGET = 0.9


class Reached(Exception):
    """Raised inside a learner's loop to stop it at the evaluation that reached the target."""


def run_dcg(seed: int, budget: int) -> Evaluator:
    """recipes/her.py's main with her_fetch.yaml; its evaluation wrapped to add (and time apart) the common one."""
    import torch
    from tensordict import TensorDict

    sys.path.insert(0, str(ROOT))
    from benchmarks.recipe_files import load_recipe

    her = load_recipe("her")
    ev = Evaluator()
    steps = {"n": 0}
    store, evaluate, make_eval_env = her.store, her.evaluate, her.make_eval_env

    def counting_store(data, *args, **kwargs):
        steps["n"] += data.numel()
        return store(data, *args, **kwargs)

    def timed_make_eval_env(*args, **kwargs):
        ev.pause()
        try:
            return make_eval_env(*args, **kwargs)
        finally:
            ev.resume()

    def common_evaluate(eval_env, actor, task):
        ev.pause()
        try:
            result = evaluate(eval_env, actor, task)  # dcg's own coverage, in metrics.csv

            def policy(obs: dict[str, np.ndarray]) -> np.ndarray:
                td = TensorDict(
                    {k: torch.as_tensor(obs[k], dtype=torch.float32) for k in ("observation", "desired_goal")},
                    batch_size=[len(obs["observation"])],
                )
                with torch.no_grad():
                    return actor(td)["action"].numpy()

            reached = ev.record(steps["n"], policy)
        finally:
            ev.resume()
        if reached:
            raise Reached
        return result

    her.store, her.evaluate, her.make_eval_env = counting_store, common_evaluate, timed_make_eval_env
    cycles = budget // 100
    with tempfile.TemporaryDirectory() as out:
        argv = [
            f"config={ROOT / 'recipes' / 'configs' / 'her_fetch.yaml'}",
            f"seed={seed}",
            f"cycles={cycles}",
            f"eval_every={EVAL_EVERY // 100}",
            f"checkpoint_every={cycles + 1}",
            "progress=false",
            f"out={Path(out) / 'run'}",
        ]
        try:
            her.main(argv)
        except Reached:
            pass
    return ev


def run_sb3(seed: int, budget: int) -> Evaluator:
    """SAC + HerReplayBuffer at rl-baselines3-zoo's FetchReach settings, evaluated every ``EVAL_EVERY`` steps."""
    import gymnasium as gym
    import gymnasium_robotics
    import torch
    from stable_baselines3 import SAC, HerReplayBuffer
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    gym.register_envs(gymnasium_robotics)
    torch.set_num_threads(1)
    ev = Evaluator()
    venv = VecNormalize(DummyVecEnv([lambda: gym.make(ENV_ID)]), gamma=SB3_SETTINGS["gamma"])
    model = SAC(
        "MultiInputPolicy",
        venv,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"goal_selection_strategy": "future", "n_sampled_goal": 4},
        policy_kwargs={"net_arch": [64, 64]},
        seed=seed,
        device="cpu",
        verbose=0,
        **SB3_SETTINGS,
    )

    class Every(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % EVAL_EVERY:
                return True
            ev.pause()
            try:
                reached = ev.record(
                    self.num_timesteps,
                    lambda obs: model.predict(venv.normalize_obs(obs), deterministic=True)[0],
                )
            finally:
                ev.resume()
            return not reached

    model.learn(budget, callback=Every())
    return ev


def child(learner: str, seed: int, budget: int) -> None:
    ev = {"dcg": run_dcg, "sb3": run_sb3}[learner](seed, budget)
    print(json.dumps({"learner": learner, "seed": seed, "points": ev.points}))


def first_reach(points: list[dict[str, float]]) -> dict[str, float] | None:
    return next((p for p in points if p["success"] >= TARGET), None)


def main() -> None:
    global TARGET
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--target", type=float, default=0.9, help="success to reach (default 0.9)")
    parser.add_argument("--budget", type=int, default=20_000, help="env steps at most per run (default 20,000)")
    parser.add_argument("--child", choices=("dcg", "sb3"), help=argparse.SUPPRESS)
    parser.add_argument("--seed", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    TARGET = args.target
    if args.child:
        child(args.child, args.seed, args.budget)
        return

    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    print(
        f"learner_vs_sb3: {ENV_ID}, success >= {TARGET} on {N_EVAL} seeded episodes every {EVAL_EVERY} env steps, "
        f"budget {args.budget:,} steps; seeds {args.seeds}; commit {commit.stdout.strip() or '?'}; "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    )
    results: dict[str, list[dict]] = {"dcg": [], "sb3": []}
    for seed in args.seeds:
        for learner in ("dcg", "sb3"):
            load = os.getloadavg()[0]
            cmd = [sys.executable, __file__, "--child", learner, "--seed", str(seed)]
            cmd += ["--target", str(TARGET), "--budget", str(args.budget)]
            proc = subprocess.run(
                cmd, cwd=ROOT, capture_output=True, text=True, env=os.environ | {"PYTHONPATH": str(ROOT)}
            )
            if proc.returncode:
                sys.exit(f"{learner} seed {seed} failed:\n{proc.stderr[-3000:]}")
            run = json.loads(proc.stdout.strip().splitlines()[-1]) | {"load": load}
            results[learner].append(run)
            hit = first_reach(run["points"])
            trace = " ".join(f"{p['success']:.2f}" for p in run["points"])
            where = (
                f"{hit['env_steps']:,} env steps, {hit['cpu_s']:.1f} s CPU ({hit['wall_s']:.1f} s wall)"
                if hit
                else f"not reached in {args.budget:,} steps"
            )
            print(f"  {learner} seed {seed} (load {load:.1f}): {where}; success every {EVAL_EVERY}: {trace}")
    print("summary (median over seeds; a run that missed counts as its budget):")
    medians = {}
    for learner, runs in results.items():
        hits = [first_reach(r["points"]) or {**r["points"][-1], "missed": True} for r in runs]
        medians[learner] = {k: statistics.median(h[k] for h in hits) for k in ("env_steps", "cpu_s", "wall_s")}
        missed = sum("missed" in h for h in hits)
        m = medians[learner]
        print(
            f"  {learner}: {m['env_steps']:,.0f} env steps, {m['cpu_s']:.1f} s CPU, {m['wall_s']:.1f} s wall"
            + (f" ({missed} run(s) missed)" if missed else "")
        )
    ratio = medians["dcg"]["cpu_s"] / medians["sb3"]["cpu_s"]
    print(f"  ratio dcg/sb3 CPU time to {TARGET}: {ratio:.2f}x (goal <= 0.5x): {'met' if ratio <= 0.5 else 'MISSED'}")
    steps = medians["dcg"]["env_steps"] / medians["sb3"]["env_steps"]
    print(f"  ratio dcg/sb3 env steps to {TARGET}: {steps:.2f}x")


if __name__ == "__main__":
    main()
