"""DDPG + HER training throughput: dcg's training loop against plain torch and Stable-Baselines3, in one run.

Settings are those of ``recipes/configs/her.yaml`` (OpenAI baselines' HER defaults) with ``goals=uniform_feasible``:
CrossGrid, ``n_envs`` episodes of 150 steps collected in parallel per cycle, then ``updates`` gradient steps of
batch 256, actor and critic 3 x 256 ReLU (``--activation tanh`` measures ``her_grid.yaml``'s Tanh), ``future``
relabelling with ``k = 4``, Adam, soft target update after every update; one CPU thread
(``torch.set_num_threads(1)``). Every time is this process's CPU time (``time.process_time``), so that other jobs on
a shared machine do not inflate one peer more than another. Measured, in interleaved rounds (so a busy spell of
the shared machine hits every peer alike):

1. ``dcg loop``: the loop of ``recipes/her.py``, made of the recipe's own functions (the script imports the recipe):
   ``build_task``, ``build_proposer``, ``make_env``, ``build_agent``, ``build_buffer``, ``make_eval_env`` and
   ``make_collector`` build it; each cycle takes a collector batch, ``store`` files it, ``train`` runs the updates,
   and every ``eval_every`` cycles ``evaluate`` and ``train_metrics`` make the metrics row that
   :class:`dcg.harness.run_folder.RunFolder` writes, as in the recipe's ``main``. Reported: env steps/s, updates/s and
   where the time goes: gradient updates (buffer sample + loss + backward + optimiser steps + soft update; the
   buffer's ``sample`` is wrapped to time it apart from ``her.update``) against collection, bookkeeping
   (``her.store``: trajectory ids, initial goals, proposer, normalisers, buffer extend) and evaluation + logging.
   The sampler processes the rows a cycle wrote lazily, in the cycle's first sample, so that work counts as buffer
   sample (it was under 0.5 % of a cycle when this script still counted it as bookkeeping, see
   ``docs/benchmarks.md``). Checkpointing (``her.save_checkpoint``) is timed once on its own (full run only), not in
   the fraction. The full run adds two settings: 2 episodes per cycle (40 updates), and baselines' ratio of updates
   to collector steps (40 updates per cycle of 2 x 50-step episodes, so 120 updates per 150-step cycle). The script
   also checks that collection is batched (one base-env ``_step`` call per time step for all envs, counted by
   profiling one collector batch).
2. ``floor``: the same actor and critic (same normalisation, tanh head, clipped TD(0) target, action penalty,
   target nets, Adam, polyak) in plain torch on pre-generated random tensors: no TorchRL, no tensordict. Against
   it: ``dcg update`` (``HERDDPGLoss`` + backward + steps + ``ForeachSoftUpdate`` on batches pre-sampled from the
   dcg buffer) and ``dcg update+sample`` (with ``buffer.sample()``, as in the loop).
3. ``sb3``: Stable-Baselines3's ``DDPG`` + ``HerReplayBuffer`` (``future``, ``n_sampled_goal=4``) on the
   registered gymnasium env ``dcg/CrossGrid-v0`` in a ``DummyVecEnv`` of ``n_envs`` copies, ``net_arch`` 3 x 256,
   batch 256, ``train_freq=(150, "step")`` (one episode per env) and ``gradient_steps=updates``: the same updates per
   env step. ``model.learn`` is timed for whole cycles after a warm-up past ``learning_starts``; gradient steps are
   counted from ``model._n_updates``; the time inside ``model.train`` is recorded too.

Denormals: after about 600 updates a quarter of Adam's first-moment entries of the dcg nets (dead ReLU units, zero
gradients, decaying by 0.9 per step) are subnormal floats, and the update slows by up to about 15 %; the floor, trained
on random tensors, never gets there. So that this training-state effect does not pollute the comparisons, the script
calls ``torch.set_flush_denormal(True)`` for every peer (values below 1.2e-38 become 0), as ``recipes/her.py`` does
(:func:`dcg.harness.run_folder.seed_process`); ``--keep-denormals`` measures without it.

Prints the figures, then one line per ratio (containing "ratio" and the peer's name) with its goal: at least 80 %
of the dcg loop's time in gradient updates, a dcg update within 1.2x of the floor's time, and dcg's loop at
least 1.5x SB3's updates per second.

Usage (from the repository root; the SB3 peer needs ``pip install stable-baselines3==2.9.2``, skipped if absent)::

    python benchmarks/train_throughput.py [--quick] [--rounds R] [--n-envs N] [--activation relu|tanh]
        [--keep-denormals] [--profile]
"""

from __future__ import annotations

import argparse
import copy
import cProfile
import io
import os
import platform
import pstats
import shutil
import statistics
import tempfile
import time
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from recipe_files import load_recipe  # benchmarks/ is on sys.path when this file is run as a script
from torch import nn

import dcg  # noqa: F401  (registers dcg/CrossGrid-v0)
from dcg.harness.run_folder import RunFolder

her = load_recipe("her")
ENV = "crossgrid"
GYM_ID = "dcg/CrossGrid-v0"
GOALS = {"fraction": 0.80, "floor": 1.2, "sb3": 1.5}
ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh}


def now() -> float:
    """This process's CPU time: one torch thread, so other jobs on a shared machine do not inflate it."""
    return time.process_time()


# -- 1. dcg: recipes/her.py's own functions ----------------------------------------------------------------------
@dataclass
class DCG:
    """recipes/her.py (goals=uniform_feasible) built by its own functions, and the time accounts of its loop."""

    cfg: dict
    n_envs: int
    seed: int = 0
    activation: str = "relu"
    times: dict = field(default_factory=lambda: {k: 0.0 for k in ("collect", "bookkeep", "sample", "learn", "eval")})
    cycles: int = 0
    updates: int = 0
    env_steps: int = 0

    def __post_init__(self) -> None:
        cfg = self.cfg = self.cfg | {
            "env": ENV,
            "goals": "uniform_feasible",
            "n_envs": self.n_envs,
            "seed": self.seed,
            "activation": self.activation,
        }
        torch.manual_seed(self.seed)
        task = self.task = her.build_task(cfg)
        self.horizon = task.horizon
        self.gamma = cfg["gamma"] or 1 - 1 / task.horizon  # her.yaml's default, for the floor and SB3
        self.proposer, _ = her.build_proposer(cfg, task)
        self.env = her.make_env(cfg, task, self.n_envs, self.proposer)
        self.agent = her.build_agent(cfg, task, self.env)
        self.buffer = her.build_buffer(cfg, task)
        self.eval_env = her.make_eval_env(cfg, task)
        self.collector = her.make_collector(cfg, task, self.env, self.agent.explore, cycles=100_000)
        self.batches = iter(self.collector)
        self.run = RunFolder(tempfile.mkdtemp(prefix="dcg_train_throughput_"), her.METRICS, step="cycle")
        self.run.create(cfg)
        self.initial_goals: list[torch.Tensor] = []
        self.next_traj_id = 0
        # her.train samples and updates in turn: the buffer's sample is wrapped to tell the two apart
        self.sample_s = 0.0
        sample = self.buffer.sample

        def timed_sample(*args, **kwargs):
            t0 = now()
            batch = sample(*args, **kwargs)
            self.sample_s += now() - t0
            return batch

        self.buffer.sample = timed_sample
        self.t_start = now()

    def store(self, data) -> None:
        """The recipe's bookkeeping of a collected batch (``her.store``) and its env-step count."""
        self.next_traj_id = her.store(data, 0, self.initial_goals, self.agent, self.proposer, self.buffer)
        self.env_steps += data.numel()

    def cycle(self) -> None:
        """One cycle of recipes/her.py's loop (no checkpoint), each part added to ``self.times``."""
        cfg, t = self.cfg, self.times
        t0 = now()
        data = next(self.batches)
        t1 = now()
        self.store(data)
        t2 = now()
        self.sample_s = 0.0
        losses, batch = her.train(self.agent, self.buffer, cfg["updates"])
        t3 = now()
        self.cycles += 1
        self.updates += cfg["updates"]
        if self.cycles % cfg["eval_every"] == 0:
            metrics = {
                "cycle": self.cycles,
                "env_steps": self.env_steps,
                "updates": self.updates,
                "wall_s": round(now() - self.t_start, 2),
                **her.evaluate(self.eval_env, self.agent.actor, self.task),
                **her.train_metrics(data, losses, batch, self.proposer),
            }
            self.run.log(metrics, step=self.env_steps)
        t4 = now()
        t["collect"] += t1 - t0
        t["bookkeep"] += t2 - t1
        t["sample"] += self.sample_s
        t["learn"] += t3 - t2 - self.sample_s
        t["eval"] += t4 - t3

    def update(self, batch) -> None:
        """One gradient update on a sampled batch (``her.update``)."""
        her.update(self.agent, batch)

    def reset_times(self) -> None:
        self.times = {k: 0.0 for k in self.times}
        self.cycles_timed0, self.updates_timed0, self.steps_timed0 = self.cycles, self.updates, self.env_steps

    def checkpoint_seconds(self) -> float:
        """The time of the recipe's checkpoint (``her.save_checkpoint``: initial goals, buffer, state dicts)."""
        counters = {"cycle": self.cycles, "env_steps": self.env_steps, "updates": self.updates, "wall": 0.0}
        t0 = now()
        her.save_checkpoint(
            self.run,
            self.agent,
            self.proposer,
            self.buffer,
            self.initial_goals,
            counters | {"next_traj_id": self.next_traj_id},
        )
        return now() - t0

    def close(self) -> None:
        self.collector.shutdown()
        shutil.rmtree(self.run.path, ignore_errors=True)


def count_env_steps(d: DCG) -> tuple[int, int]:
    """(base-env ``_step`` calls, frames) during one collector batch: one call per time step means batched envs.

    The calls are counted by profiling the batch (``cProfile``), which leaves the env as it is.
    """
    code = type(d.env.base_env)._step.__code__
    profile = cProfile.Profile()
    profile.enable()
    data = next(d.batches)
    profile.disable()
    calls = sum(
        stat[1]  # (primitive calls, calls, ...)
        for (filename, line, name), stat in pstats.Stats(profile).stats.items()
        if (filename, line, name) == (code.co_filename, code.co_firstlineno, code.co_name)
    )
    d.store(data)  # keep the data (ids stay consistent)
    return calls, data.numel()


# -- 2. the floor: the same nets and losses in plain torch ----------------------------------------------------------
def _mlp(n_in: int, n_out: int, hidden: list[int], activation: type[nn.Module]) -> nn.Sequential:
    sizes = [n_in, *hidden]
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(a, b), activation()]
    return nn.Sequential(*layers, nn.Linear(sizes[-1], n_out))


def _forward_detached(net: nn.Sequential, x: torch.Tensor) -> torch.Tensor:
    """``net(x)`` with detached parameters: gradients reach ``x`` but not the net (the actor loss's critic)."""
    for layer in net:
        x = F.linear(x, layer.weight.detach(), layer.bias.detach()) if isinstance(layer, nn.Linear) else layer(x)
    return x


class Floor:
    """DDPG as HER runs it, in plain torch: what dcg's update computes, without TorchRL or tensordict."""

    def __init__(self, d: DCG) -> None:
        cfg = d.cfg
        torch.manual_seed(1)
        self.actor = _mlp(10, 2, cfg["hidden"], ACTIVATIONS[d.activation])
        self.critic = _mlp(12, 1, cfg["hidden"], ACTIVATIONS[d.activation])
        self.actor_target, self.critic_target = copy.deepcopy(self.actor), copy.deepcopy(self.critic)
        for p in [*self.actor_target.parameters(), *self.critic_target.parameters()]:
            p.requires_grad_(False)
        self.optim_actor = torch.optim.Adam(self.actor.parameters(), lr=cfg["lr_actor"])
        self.optim_critic = torch.optim.Adam(self.critic.parameters(), lr=cfg["lr_critic"])
        self.online = [*self.actor.parameters(), *self.critic.parameters()]
        self.target = [*self.actor_target.parameters(), *self.critic_target.parameters()]
        self.tau = 1 - cfg["polyak"]
        self.gamma, self.low, self.high = d.gamma, -1 / (1 - d.gamma), 0.0
        self.action_l2, self.clip = cfg["action_l2"], cfg["clip_obs"]
        norms = d.agent.obs_norm, d.agent.goal_norm
        self.stats = (norms[0].mean, norms[0].std, norms[1].mean, norms[1].std)
        batch = cfg["batch_size"]
        gen = torch.Generator().manual_seed(2)
        self.batches = [
            (
                torch.randn(batch, 8, generator=gen),  # observation
                torch.rand(batch, 2, generator=gen) * 2 - 1,  # desired goal
                torch.rand(batch, 2, generator=gen) * 2 - 1,  # action
                torch.randn(batch, 8, generator=gen),  # next observation
                -(torch.rand(batch, 1, generator=gen) < 0.7).float(),  # reward
                torch.zeros(batch, 1, dtype=torch.bool),  # terminated
            )
            for _ in range(16)
        ]
        self.i = 0

    def policy_input(self, obs: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        om, os_, gm, gs = self.stats
        return torch.cat(
            [((obs - om) / os_).clamp(-self.clip, self.clip), ((goal - gm) / gs).clamp(-self.clip, self.clip)], -1
        )

    def update(self) -> None:
        obs, goal, action, next_obs, reward, terminated = self.batches[self.i % len(self.batches)]
        self.i += 1
        x, next_x = self.policy_input(obs, goal), self.policy_input(next_obs, goal)
        with torch.no_grad():
            next_action = self.actor_target(next_x).tanh()
            next_q = self.critic_target(torch.cat([next_x, next_action], -1))
            target = (reward + self.gamma * (~terminated).float() * next_q).clamp(self.low, self.high)
        q = self.critic(torch.cat([x, action], -1))
        loss_value = (q - target).pow(2).mean()
        pi = self.actor(x).tanh()
        q_pi = _forward_detached(self.critic, torch.cat([x, pi], -1))
        loss_actor = -q_pi.mean() + self.action_l2 * pi.pow(2).mean()
        self.optim_actor.zero_grad()
        self.optim_critic.zero_grad()
        (loss_actor + loss_value).backward()
        self.optim_actor.step()
        self.optim_critic.step()
        with torch.no_grad():
            torch._foreach_lerp_(self.target, self.online, self.tau)


# -- 3. Stable-Baselines3 -----------------------------------------------------------------------------------------
class SB3:
    """SB3 DDPG + HerReplayBuffer on dcg/CrossGrid-v0 with the dcg loop's settings; ``learn`` timed by cycles."""

    def __init__(self, d: DCG, warmup_cycles: int) -> None:
        import numpy as np
        from stable_baselines3 import DDPG, HerReplayBuffer
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.noise import NormalActionNoise

        cfg = d.cfg
        self.frames = d.n_envs * d.horizon
        # DummyVecEnv of Monitor(GridGoalEnv); make_vec_env asks for render_mode="rgb_array" unless told otherwise,
        # and rendering is no part of what is timed
        venv = make_vec_env(GYM_ID, n_envs=d.n_envs, seed=d.seed, env_kwargs={"render_mode": None})
        self.model = DDPG(
            "MultiInputPolicy",
            venv,
            learning_rate=cfg["lr_actor"],
            buffer_size=cfg["buffer_size"],
            learning_starts=self.frames - 1,  # train from the first cycle on, as dcg does
            batch_size=cfg["batch_size"],
            tau=1 - cfg["polyak"],
            gamma=d.gamma,
            train_freq=(d.horizon, "step"),  # vec-env steps: one episode of each env
            gradient_steps=cfg["updates"],
            action_noise=NormalActionNoise(np.zeros(2), cfg["noise_std"] * np.ones(2)),
            replay_buffer_class=HerReplayBuffer,
            replay_buffer_kwargs={
                "n_sampled_goal": cfg["relabel"]["k"],
                "goal_selection_strategy": cfg["relabel"]["strategy"],
            },
            policy_kwargs={"net_arch": list(cfg["hidden"]), "activation_fn": ACTIVATIONS[d.activation]},
            device="cpu",
            seed=d.seed,
            verbose=0,
        )
        self.train_s = 0.0
        train = self.model.train

        def timed_train(*args, **kwargs):
            t0 = now()
            train(*args, **kwargs)
            self.train_s += now() - t0

        self.model.train = timed_train
        self.model.learn(total_timesteps=warmup_cycles * self.frames)

    def run(self, cycles: int) -> tuple[float, int, float, int]:
        """(wall s, gradient steps, s inside train, env steps) of ``learn`` over ``cycles`` cycles."""
        n0, s0, train0 = self.model._n_updates, self.model.num_timesteps, self.train_s
        t0 = now()
        self.model.learn(total_timesteps=cycles * self.frames, reset_num_timesteps=False)
        wall = now() - t0
        return wall, self.model._n_updates - n0, self.train_s - train0, self.model.num_timesteps - s0


# -- the run --------------------------------------------------------------------------------------------------------
def time_updates(fn, n: int) -> float:
    t0 = now()
    for _ in range(n):
        fn()
    return (now() - t0) / n


def micro(fns: dict, n: int, chunk: int = 4) -> dict[str, float]:
    """ms per call of each function: chunks of ``chunk`` calls, interleaved over the functions; median chunk."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(n // chunk):
        for key, fn in fns.items():
            times[key].append(time_updates(fn, chunk))
    return {k: 1e3 * statistics.median(v) for k, v in times.items()}


def profile_dcg_update(d: DCG, batches: list, n: int) -> None:
    prof = cProfile.Profile()
    prof.enable()
    for i in range(n):
        d.update(batches[i % len(batches)])
    prof.disable()
    for sort in ("tottime", "cumulative"):
        s = io.StringIO()
        pstats.Stats(prof, stream=s).sort_stats(sort).print_stats(30)
        print(f"--- cProfile of {n} dcg updates on pre-sampled batches, by {sort} ---")
        print(s.getvalue())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="1 round, the recipe's setting only (about 30 s)")
    parser.add_argument("--rounds", type=int, default=None, help="interleaved rounds (default 3, quick 1)")
    parser.add_argument("--n-envs", type=int, default=None, help="episodes per cycle (default: her.yaml's n_envs)")
    parser.add_argument(
        "--activation",
        choices=("relu", "tanh"),
        default="relu",
        help="hidden activation of every peer (default relu, as her.yaml; her_grid.yaml uses tanh)",
    )
    parser.add_argument(
        "--keep-denormals",
        action="store_true",
        help="do not call torch.set_flush_denormal(True) (recipes/her.py does; see the module docstring)",
    )
    parser.add_argument("--profile", action="store_true", help="cProfile the dcg update at the end")
    args = parser.parse_args()
    quick = args.quick
    rounds = args.rounds or (1 if quick else 3)
    torch.set_num_threads(1)
    if not args.keep_denormals:
        torch.set_flush_denormal(True)
    cfg = her.load_her_config([])  # recipes/configs/her.yaml
    n_envs = args.n_envs or cfg["n_envs"]
    updates = cfg["updates"]
    cycles_per_round = cfg["eval_every"]  # one evaluation per round, as in the recipe's loop
    micro_n = 20 if quick else 60
    # (label, n_envs, updates per cycle): the recipe's config, then (full run) 2 episodes per cycle and
    # baselines' ratio of updates to collector steps (40 updates per 2 x 50-step episodes: 120 per 150-step cycle)
    settings = [(f"recipe ({n_envs} envs, {updates} updates)", n_envs, updates)]
    if not quick:
        settings += [(f"2 envs, {updates} updates", 2, updates)] if n_envs != 2 else []
        settings += [(f"baselines' ratio ({n_envs} envs, {3 * updates} updates)", n_envs, 3 * updates)]

    try:
        import stable_baselines3

        sb3_version = stable_baselines3.__version__
    except ImportError:
        sb3_version = None
    print(
        f"train_throughput: {ENV}, goals uniform_feasible, {n_envs} envs x 150 steps then {updates} updates per cycle "
        f"(recipes/configs/her.yaml), batch {cfg['batch_size']}, actor/critic {cfg['hidden']} {args.activation}, "
        f"future k={cfg['relabel']['k']}, buffer {cfg['buffer_size']:,}, eval every {cfg['eval_every']} cycles; "
        f"{rounds} round(s) of {cycles_per_round} cycles per loop; 1 thread; flush denormals "
        f"{'off' if args.keep_denormals else 'on'}; torch {torch.__version__}, "
        f"sb3 {sb3_version}, {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"load {os.getloadavg()[0]:.1f}"
    )
    if sb3_version is None:
        print("  (stable-baselines3 not installed: the sb3 peer is skipped; pip install stable-baselines3==2.9.2)")

    t_setup = now()
    loops = []
    for i, (label, n, u) in enumerate(settings):
        peer = DCG(cfg | {"updates": u}, n, seed=i, activation=args.activation)
        peer.cycle()  # warm-up: a first cycle fills the buffer and trains on it
        if i == 0:
            calls, frames = count_env_steps(peer)
            verdict = "batched, no Python loop over envs" if calls == peer.horizon else "NOT batched"
            print(
                f"collection: {calls} base-env step calls for a batch of {frames} frames ({n} envs x "
                f"{peer.horizon} steps): {verdict}"
            )
        peer.cycle()
        loops.append((label, peer))
    d = loops[0][1]
    floor = Floor(d)
    presampled = [d.buffer.sample() for _ in range(16)]
    pre_i = [0]

    def dcg_presampled():
        d.update(presampled[pre_i[0] % len(presampled)])
        pre_i[0] += 1

    def dcg_sampled():
        d.update(d.buffer.sample())

    micro_fns = {"floor.ms": floor.update, "dcg_pre.ms": dcg_presampled, "dcg_sampled.ms": dcg_sampled}
    sb3 = SB3(d, warmup_cycles=2) if sb3_version else None
    for fn in micro_fns.values():
        time_updates(fn, 5)
    print(f"setup and warm-up: {now() - t_setup:.1f} s")

    res: dict[str, list[float]] = {}

    def add(key: str, value: float) -> None:
        res.setdefault(key, []).append(value)

    for _ in range(rounds):
        for label, peer in loops:
            peer.reset_times()
            t0 = now()
            for _ in range(cycles_per_round):
                peer.cycle()
            wall = now() - t0
            t = peer.times
            n_upd = peer.updates - peer.updates_timed0
            t_upd = t["sample"] + t["learn"]
            add(f"{label}.steps_s", (peer.env_steps - peer.steps_timed0) / wall)
            add(f"{label}.updates_s", n_upd / wall)
            add(f"{label}.frac_updates", t_upd / wall)
            add(f"{label}.updates_s_noeval", n_upd / (wall - t["eval"]))
            add(f"{label}.frac_updates_noeval", t_upd / (wall - t["eval"]))
            for k, v in t.items():
                add(f"{label}.frac_{k}", v / wall)
            add(f"{label}.frac_untimed", (wall - sum(t.values())) / wall)
            add(f"{label}.ms_update", 1e3 * t_upd / n_upd)
            add(f"{label}.ms_collect", 1e3 * t["collect"] / cycles_per_round)
            add(f"{label}.ms_other", 1e3 * (wall - t_upd) / cycles_per_round)
        if sb3 is not None:
            wall, n_upd, train_s, steps = sb3.run(cycles_per_round)
            add("sb3.updates_s", n_upd / wall)
            add("sb3.steps_s", steps / wall)
            add("sb3.updates_per_step", n_upd / steps)
            add("sb3.frac_train", train_s / wall)
            add("sb3.ms_update", 1e3 * train_s / n_upd)
        for key, ms in micro(micro_fns, micro_n).items():
            add(key, ms)
    med = {k: statistics.median(v) for k, v in res.items()}
    spread = {k: (min(v), max(v)) for k, v in res.items()}

    def fmt(key: str, scale: float = 1.0, digits: int = 0) -> str:
        lo, hi = spread[key]
        if rounds == 1:
            return f"{med[key] * scale:,.{digits}f}"
        return f"{med[key] * scale:,.{digits}f} ({lo * scale:,.{digits}f} .. {hi * scale:,.{digits}f})"

    print(f"median of {rounds} round(s){' (min .. max)' if rounds > 1 else ''}:")
    for label, peer in loops:
        u = peer.cfg["updates"]
        print(
            f"  dcg loop, {label}: {fmt(f'{label}.steps_s')} env steps/s, {fmt(f'{label}.updates_s', digits=1)} "
            f"updates/s ({u / (peer.n_envs * peer.horizon):.4f} updates per env step); without the evaluation "
            f"{fmt(f'{label}.updates_s_noeval', digits=1)} updates/s, "
            f"{100 * med[f'{label}.frac_updates_noeval']:.1f} % in updates"
        )
        parts = ", ".join(
            f"{name} {100 * med[f'{label}.frac_{k}']:.1f} %"
            for k, name in (
                ("sample", "buffer sample"),
                ("learn", "loss+backward+steps+soft update"),
                ("collect", "collection"),
                ("bookkeep", "bookkeeping+extend"),
                ("eval", "evaluation+logging"),
                ("untimed", "untimed"),
            )
        )
        print(f"    time: {parts}")
        ms_update, ms_other = med[f"{label}.ms_update"], med[f"{label}.ms_other"]
        print(
            f"    {fmt(f'{label}.ms_update', digits=2)} ms per update (sample included); per cycle "
            f"{fmt(f'{label}.ms_collect')} ms collecting {peer.n_envs * peer.horizon} frames, "
            f"{fmt(f'{label}.ms_other')} ms outside updates: 80 % in updates takes >= "
            f"{4 * ms_other / ms_update:.0f} updates per cycle"
        )
    print(f"  floor (plain torch, pre-generated tensors): {fmt('floor.ms', digits=2)} ms per update")
    print(f"  dcg update (HERDDPGLoss, pre-sampled batch): {fmt('dcg_pre.ms', digits=2)} ms per update")
    print(f"  dcg update + buffer.sample(): {fmt('dcg_sampled.ms', digits=2)} ms per update")
    if sb3 is not None:
        print(
            f"  sb3 DDPG + HerReplayBuffer learn(), DummyVecEnv of {n_envs} {GYM_ID}: {fmt('sb3.steps_s')} env "
            f"steps/s, {fmt('sb3.updates_s', digits=1)} updates/s ({med['sb3.updates_per_step']:.4f} updates per "
            f"env step); {100 * med['sb3.frac_train']:.1f} % of the time in train(), {fmt('sb3.ms_update', digits=2)} "
            "ms per update there (sampling included)"
        )
    if not quick:
        print(f"  checkpoint (the recipe's save_checkpoint, not in the loops above): {d.checkpoint_seconds():.2f} s")

    main_label = loops[0][0]
    lines = []
    for label, _ in loops:
        frac = med[f"{label}.frac_updates"]
        text = f"ratio dcg loop {label}: {100 * frac:.1f} % of its time in gradient updates"
        lines.append((text, ">= 80 %", frac >= GOALS["fraction"]))
    r = med["dcg_pre.ms"] / med["floor.ms"]
    lines.append((f"ratio dcg update / floor (plain torch) time: {r:.2f}x", "<= 1.2x", r <= GOALS["floor"]))
    r = med["dcg_sampled.ms"] / med["floor.ms"]
    lines.append((f"ratio dcg update+sample / floor (plain torch) time: {r:.2f}x", None, None))
    if sb3 is not None:
        r = med[f"{main_label}.updates_s_noeval"] / med["sb3.updates_s"]
        text = f"ratio dcg loop (evaluation left out, as SB3 does none) / sb3 loop updates per second: {r:.2f}x"
        lines.append((text, ">= 1.5x", r >= GOALS["sb3"]))
        r = med[f"{main_label}.updates_s"] / med["sb3.updates_s"]
        lines.append((f"ratio dcg loop (with its evaluation) / sb3 loop updates per second: {r:.2f}x", None, None))
        r = med["sb3.ms_update"] / med[f"{main_label}.ms_update"]
        lines.append((f"ratio dcg / sb3 updates per second inside the loops (sampling included): {r:.2f}x", None, None))
        r = med[f"{main_label}.steps_s"] / med["sb3.steps_s"]
        lines.append((f"ratio dcg loop / sb3 loop env steps per second: {r:.2f}x", None, None))
    for text, goal, met in lines:
        print(f"  {text}" + (f" (goal {goal}): {'met' if met else 'MISSED'}" if goal else ""))
    if args.profile:
        profile_dcg_update(d, presampled, 200)
    for _, peer in loops:
        peer.close()


if __name__ == "__main__":
    main()
