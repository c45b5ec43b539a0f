"""DDPG + HER with a choice of initial-goal proposer: Directed HER (thesis section 3.4) and its baselines.

    python recipes/her.py                                   # Directed HER on CrossGrid (recipes/configs/her.yaml)
    python recipes/her.py goals=targets seed=3 cycles=50    # any config entry can be overridden as key=value
    python recipes/her.py resume=results/her/crossgrid_directed_s0   # continue an interrupted run
    python recipes/her.py resume=results/her/crossgrid_directed_s0 cycles=80   # or extend a finished one
    python recipes/her.py config=recipes/configs/her_hand_reach.yaml goals=directed   # Shadow Hand thumbs-up
    python recipes/her.py config=recipes/configs/her_fetch.yaml   # FetchReach-v4, plain HER (goals=env)
    python recipes/her.py config=recipes/configs/her_maze.yaml    # PointMaze_UMaze-v3, plain HER (goals=env)

Any gymnasium-robotics GoalEnv runs (Fetch, Shadow Hand, PointMaze, AntMaze): ``goals=env`` leaves every goal to
the env (no ``ResetGoal``: standard HER, no private method of the env called) and needs no ``targets_file`` (the
coverage is then measured on ``n_eval_target`` goals the env draws itself, seeded by ``eval_seed``); the other
proposers set the env's goal through its ``goal`` attribute. The reward is the env's own (``0`` / ``-1``, or ``1`` /
``0`` for the Maze envs: read off the env, see ``dcg.reward.GoalEnvReward``) and the critic's targets are clipped to
its range over ``1 - gamma``.

Every config entry is checked (``recipe_schemas.HER_SCHEMA``) before anything is written: a bad value stops the run
with one line naming it, exit code 2. ``resume=<dir>`` goes on in ``<dir>`` (a moved or copied run folder too) from its
newest checkpoint that can be read: ``keep_checkpoints`` of them are kept (``checkpoint/`` and the previous ones,
``checkpoint.cycle<n>/``; 2 by default, 1 in the hand configs, whose 1M-transition buffers take about 1 GB each),
so a damaged newest one falls back on the one before (the log says which cycle it restarts from, and the metrics
rows after it are dropped). Checkpoints are read as tensors and plain containers only, never code.

Each cycle collects ``n_envs`` episodes in parallel with a stock TorchRL ``Collector`` over
``TransformedEnv(<env>, ResetGoal(proposer))`` (``<env>``: a batched grid env, or for a gymnasium GoalEnv id a
``GoalEnvBatch``, or a ``ParallelEnv`` of ``workers`` of them; see ``dcg.harness.tasks``), stores them in a
``HindsightReplayBuffer`` (dcg.buffers) whose sampler and relabelling replay future achieved goals, and runs
``updates`` DDPG steps
(``HERDDPGLoss``: TorchRL's ``DDPGLoss`` with clipped targets and an action penalty). The proposer sees each
cycle's episodes (``proposer.observe``): Directed HER rates their achieved goals with the target discriminator and
keeps the best of each episode as next cycle's initial goals. Every ``eval_every`` cycles the deterministic policy's
coverage of a whole-space and a target goal set is measured. Writes to ``out``: ``config.yaml``, ``metrics.csv``,
``initial_goals.pt`` (the goals each cycle's episodes started with), ``checkpoint/`` (everything needed to resume).

Collection beyond one process (gymnasium ids): ``workers > 1`` with ``collector=env`` makes the env a
``ParallelEnv`` of ``workers`` ``GoalEnvBatch``: the policy and ``ResetGoal`` stay in this process and every step
is a round trip to the workers (the exploration noise is this process's, the simulations are seeded by
``ParallelEnv.set_seed``).
``collector=multisync`` runs TorchRL's ``MultiSyncCollector`` instead (:class:`dcg.collectors.DriverGoalCollector`):
each of ``workers`` processes steps ``n_envs / workers`` envs through a whole episode with its own copy of the
policy (weights and normaliser statistics synced before each cycle), while the proposer stays here: it proposes the
cycle's ``n_envs`` goals before the cycle and they reach the workers through shared memory. The envs are seeded as
in-process and the proposer and the learning are the same, but the exploration noise is drawn in the workers from
seeds of ``(seed, cycle, worker)`` instead of this process's random stream, so a seed's results differ from
``collector=env``'s; they repeat exactly from run to run, and a resumed run goes on exactly. It refuses the grids
(batched torch, fastest in one process), ``goals=mega|omega|vds`` (they read the start states at reset, which exist
only in the workers) and a device other than the CPU. Speed on the hand tasks: ``docs/benchmarks.md``.

``device=cuda`` puts the envs' tensors (the grids run there; gymnasium ids step their simulations on the CPU), the
replay storage, the networks and their normaliser statistics on the GPU; proposers, their random numbers and the
target discriminator stay on the CPU (they are given the cycle's episodes on the CPU). It is refused before
anything is written where ``torch.cuda.is_available()`` is false. Checkpoints hold the CUDA random state too.

The curricula of the literature run the same way: ``goals=mega`` / ``omega`` (Pitis et al. 2020: the rarest achieved
goal the critic deems reachable from each env's start state; OMEGA mixes in the targets), ``goals=vds`` (Zhang et al.
2020: uniform candidates drawn by the disagreement of a value ensemble, trained on each cycle before the agent),
``goals=currot`` (Klink et al. 2022: particles moving from goals reached by random actions towards the targets under a
success constraint); their entries are ``mega``, ``omega``, ``vds`` and ``currot``. MEGA, OMEGA and VDS are given the
agent's critic or actor (``agent_functions``).

The script reads top to bottom: the config, the pieces (``build_task``, ``build_proposer``, ``make_env``,
``build_agent``, ``build_buffer``), the checkpoint's contents, the steps of a cycle (``store``, ``update`` /
``train``, ``evaluate``), then ``main`` with the loop. The run folder (config, metrics rows, checkpoint, resume) is
:class:`dcg.harness.run_folder.RunFolder`'s; ``benchmarks/train_throughput.py`` times these same functions.
"""

import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.envs import TransformedEnv
from torchrl.modules import MLP
from tqdm import tqdm

from dcg.buffers import HindsightReplayBuffer
from dcg.collectors import DriverGoalCollector
from dcg.evaluation import coverage
from dcg.harness.config import load_config, run_main
from dcg.harness.goal_methods import UNIFORM_GOALS, goal_methods
from dcg.harness.run_folder import RunFolder
from dcg.harness.tasks import Task, make_task
from dcg.modules import HERActor, HERCritic, HERExploration, RunningNormalizer, TargetDiscriminator
from dcg.objectives import ForeachSoftUpdate, HERDDPGLoss
from dcg.proposers import (
    CURROTProposer,
    DirectedHERProposer,
    FixedGoalProposer,
    GoalProposer,
    MEGAProposer,
    NearestAchievedGoalProposer,
    ObserveRecord,
    OMEGAProposer,
    TargetGoalProposer,
    VDSProposer,
)
from dcg.proposers.env_goals import EnvOwnGoals
from dcg.storages import IndexSelectStorage
from dcg.transforms import ResetGoal

from recipe_schemas import HER_SCHEMA  # recipes/recipe_schemas.py, beside this script

METRICS = [
    "cycle",
    "env_steps",
    "updates",
    "wall_s",
    "coverage_space",
    "coverage_target",
    "train_success",
    "loss_actor",
    "loss_critic",
    "disc_accuracy",
    "relabelled",
]  # the columns of metrics.csv


def load_her_config(argv: list[str]) -> dict:
    """recipes/configs/her.yaml (or ``config=``) with the ``key=value`` overrides, every entry checked (HER_SCHEMA)."""
    cfg = load_config(argv, Path(__file__).parent / "configs" / "her.yaml", HER_SCHEMA)
    if cfg["resume"] is None:
        cfg["out"] = cfg["out"] or f"results/her/{cfg['env']}_{cfg['goals']}_s{cfg['seed']}"
    return cfg


def build_task(cfg: dict) -> Task:
    """The env's task: batched envs, horizon, goal reward, training targets and evaluation goal sets."""
    try:
        return make_task(
            cfg["env"],
            seed=cfg["seed"],
            n_targets=cfg["n_targets"],
            targets_file=cfg["targets_file"],
            horizon=cfg["horizon"],
            n_eval_space=cfg["n_eval_space"],
            n_eval_target=cfg["n_eval_target"],
            eval_seed=cfg["eval_seed"],
            uniform_env_kwargs=cfg["uniform_env_kwargs"],
            env_kwargs=cfg["env_kwargs"],
            targets_from_env=cfg["goals"] == "env",  # no targets_file: evaluated on goals the env draws itself
            device=cfg["device"],
        )
    except ValueError as error:
        raise SystemExit(str(error)) from error


def discount(cfg: dict, task: Task) -> float:
    """The critic's discount: ``gamma``, by default ``1 - 1 / horizon``."""
    return cfg["gamma"] or 1 - 1 / task.horizon


def build_mega(cfg: dict, task: Task) -> MEGAProposer:
    """MEGA (``goals=mega``) or OMEGA (``goals=omega``), with the ``mega`` (and ``omega``) entries.

    Their cutoff is in units of the sparse ``-1`` / ``0`` reward (minus the steps to a goal): other rewards refused.
    """
    if tuple(task.reward_range) != (-1.0, 0.0):
        raise SystemExit(
            f"goals={cfg['goals']}: MEGA's reachability cutoff is for the -1 / 0 reward (values about minus the steps "
            f"to a goal); {task.name} rewards in {tuple(task.reward_range)}"
        )
    m = cfg["mega"]
    kwargs = {
        "gamma": discount(cfg, task),
        "horizon": task.horizon,
        "candidates": m["candidates"],
        "kde_samples": m["kde_samples"],
        "bandwidth": m["bandwidth"],
        "initial_cutoff": m["initial_cutoff"],
        "buffer_size": cfg["buffer_size"],
        "seed": cfg["seed"],
    }
    if cfg["goals"] == "omega":
        o = cfg["omega"]
        return OMEGAProposer(task.targets, beta=o["beta"], desired_samples=o["desired_samples"], **kwargs)
    return MEGAProposer(task.targets, **kwargs)


def build_vds(cfg: dict, task: Task) -> VDSProposer:
    """VDS (``goals=vds``) with the ``vds`` entries: candidates uniform over the feasible goals (grids) or the goal
    space (gymnasium ids), an ensemble of the agent's critic's size, targets clipped to the returns' range."""
    v, gamma = cfg["vds"], discount(cfg, task)
    sampler = task.uniform_proposer("uniform_feasible" if task.layout is not None else "uniform", cfg["seed"] + 1)
    activation = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}[cfg["activation"]]
    return VDSProposer(
        sampler,
        obs_dim=task.obs_dim,
        action_dim=task.action_dim,
        gamma=gamma,
        value_range=(task.reward_range[0] / (1 - gamma), task.reward_range[1] / (1 - gamma)),
        ensemble_size=v["ensemble"],
        num_candidates=v["candidates"],
        hidden=tuple(cfg["hidden"]),
        activation=activation,
        lr=v["lr"],
        steps=v["steps"],
        batch_size=v["batch_size"],
        polyak=v["polyak"],
        buffer_size=cfg["buffer_size"],
        clip_obs=cfg["clip_obs"],
        seed=cfg["seed"],
    )


def easy_goals(cfg: dict, task: Task, n: int) -> torch.Tensor:
    """``n`` goals reached from the start: achieved goals of ``n_envs`` random rollouts of a third of an episode.

    Seeded by ``seed``; torch's global random state is left as it was.
    """
    with torch.no_grad(), torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg["seed"])
        env = task.make_base(cfg["n_envs"], cfg["seed"])
        states = env.rollout(max(task.horizon // 3, 1))["next", "achieved_goal"].reshape(-1, task.goal_dim).cpu()
        env.close()
        return states[torch.randint(len(states), (n,))].clone()


def build_currot(cfg: dict, task: Task) -> CURROTProposer:
    """CURROT (``goals=currot``) with the ``currot`` entries: particles start at goals reached by random actions
    (:func:`easy_goals`), move towards the training targets within the goal box."""
    if task.low is None or task.high is None:
        raise SystemExit(f"goals=currot needs a bounded goal space; {task.name}'s is not")
    c = cfg["currot"]
    return CURROTProposer(
        task.targets,
        easy_goals(cfg, task, c["particles"]),
        low=task.low,
        high=task.high,
        perf_lb=c["perf_lb"],
        epsilon=c["epsilon"],
        episodes_per_update=c["episodes_per_update"],
        seed=cfg["seed"],
    )


def build_directed(cfg: dict, task: Task) -> tuple[DirectedHERProposer, TargetDiscriminator]:
    """Directed HER (``goals=directed``) or Directed HER Prio (``goals=directed_prio``) and its target
    discriminator, with the ``discriminator`` entries."""
    d = cfg["discriminator"]
    discriminator = TargetDiscriminator(task.goal_dim, hidden=tuple(d["hidden"]), lr=d["lr"])
    proposer = DirectedHERProposer(
        discriminator,
        task.targets,
        eps=cfg["eps"],
        prio=cfg["goals"] == "directed_prio",
        discriminator_steps=d["steps"],
        seed=cfg["seed"],
    )
    return proposer, discriminator


def build_uniform(cfg: dict, task: Task) -> GoalProposer:
    """HER Uniform (``goals=uniform_box|uniform_feasible|uniform``): :meth:`dcg.harness.tasks.Task.uniform_proposer`."""
    try:
        return task.uniform_proposer(cfg["goals"], cfg["seed"])
    except ValueError as error:
        raise SystemExit(f"goals={cfg['goals']}: {error}") from error


PROPOSERS = {  # goals -> builder(cfg, task): the proposer, or (proposer, Directed HER's target discriminator)
    "targets": lambda cfg, task: TargetGoalProposer(task.targets, seed=cfg["seed"]),
    "l2": lambda cfg, task: NearestAchievedGoalProposer(task.targets, seed=cfg["seed"]),
    "directed": build_directed,
    "directed_prio": build_directed,
    **dict.fromkeys(UNIFORM_GOALS, build_uniform),
    # no goal is overridden: the envs keep the goals they draw at reset
    "env": lambda cfg, task: EnvOwnGoals(task.goal_dim, seed=cfg["seed"]),
    "mega": build_mega,
    "omega": build_mega,
    "vds": build_vds,
    "currot": build_currot,
}
if set(PROPOSERS) != set(goal_methods("her")):  # the registry, dcg.harness.goal_methods, names every method
    raise ImportError(f"recipes/her.py builds {sorted(PROPOSERS)}, the registry names {sorted(goal_methods('her'))}")


def build_proposer(cfg: dict, task: Task) -> tuple[GoalProposer, TargetDiscriminator | None]:
    """The initial-goal proposer of ``cfg["goals"]`` (:data:`PROPOSERS`), and Directed HER's target discriminator
    (else ``None``)."""
    built = PROPOSERS[cfg["goals"]](cfg, task)
    return built if isinstance(built, tuple) else (built, None)


def make_env(cfg: dict, task: Task, n: int, proposer: GoalProposer, workers: int = 1) -> TransformedEnv:
    """``n`` envs (in ``workers`` processes) whose episodes start at the proposer's goals."""
    if isinstance(proposer, EnvOwnGoals):  # goals=env: standard HER, the env's own goals and reward
        return TransformedEnv(task.make_base(n, cfg["seed"], workers))
    return TransformedEnv(task.make_base(n, cfg["seed"], workers), ResetGoal(proposer, reward_fn=task.reward_fn))


def make_eval_env(cfg: dict, task: Task) -> TransformedEnv:
    """One env per evaluation goal, every goal set in one batch (built once: hand sims are slow to build)."""
    goals = torch.cat(list(task.eval_goals.values()))
    return make_env(cfg, task, len(goals), FixedGoalProposer(goals))


@dataclass
class Agent:
    """DDPG's nets, loss and optimisers; inputs normalised by running statistics shared by online and target nets."""

    obs_norm: RunningNormalizer
    goal_norm: RunningNormalizer
    actor: HERActor
    loss: HERDDPGLoss
    optim_actor: torch.optim.Optimizer
    optim_critic: torch.optim.Optimizer
    target_update: ForeachSoftUpdate
    explore: TensorDictSequential  # the actor, then exploration noise and random actions


def build_agent(cfg: dict, task: Task, env: TransformedEnv) -> Agent:
    """Actor, critic, loss (clipped targets, action penalty), optimisers, soft target update and exploration."""
    obs_dim, goal_dim, action_dim = task.obs_dim, task.goal_dim, task.action_dim
    gamma = discount(cfg, task)
    device = torch.device(cfg["device"])
    obs_norm = RunningNormalizer(obs_dim, clip=cfg["clip_obs"], device=device)
    goal_norm = RunningNormalizer(goal_dim, clip=cfg["clip_obs"], device=device)
    hidden = cfg["hidden"]
    activation = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}[cfg["activation"]]
    # layer_norm: Linear, LayerNorm, activation in every hidden layer (spitis/mrl's FCBody); none by default
    norm = {"norm_class": torch.nn.LayerNorm, "norm_kwargs": [{"normalized_shape": h} for h in hidden]}
    norm = norm if cfg["layer_norm"] else {}
    spec = env.action_spec_unbatched
    actor = HERActor(
        MLP(
            in_features=obs_dim + goal_dim,
            out_features=action_dim,
            num_cells=hidden,
            activation_class=activation,
            device=device,
            **norm,
        ),
        [obs_norm, goal_norm],
        low=spec.space.low,
        high=spec.space.high,
    )
    critic = HERCritic(
        MLP(
            in_features=obs_dim + goal_dim + action_dim,
            out_features=1,
            num_cells=hidden,
            activation_class=activation,
            device=device,
            **norm,
        ),
        [obs_norm, goal_norm],
    )
    loss = HERDDPGLoss(
        actor,
        critic,
        target_clip=(task.reward_range[0] / (1 - gamma), task.reward_range[1] / (1 - gamma)),  # returns' range
        action_l2=cfg["action_l2"],
        delay_actor=True,
        delay_value=True,
    )
    loss.make_value_estimator(gamma=gamma)
    return Agent(
        obs_norm=obs_norm,
        goal_norm=goal_norm,
        actor=actor,
        loss=loss,
        optim_actor=torch.optim.Adam(loss.actor_network_params.parameters(), lr=cfg["lr_actor"]),
        optim_critic=torch.optim.Adam(loss.value_network_params.parameters(), lr=cfg["lr_critic"]),
        target_update=ForeachSoftUpdate(loss, eps=cfg["polyak"]),
        explore=TensorDictSequential(actor, HERExploration(noise_std=cfg["noise_std"], random_prob=cfg["random_prob"])),
    )


def agent_functions(agent: Agent) -> dict[str, Any]:
    """What a proposer may ask of the agent (``GoalProposer.attach_agent``), without gradients, normalisers included.

    ``value_fn(observation [n, obs_dim], goal [n, goal_dim]) -> [n]``: the online critic's ``Q(s, pi(s, g), g)``
    with the deterministic actor's action; ``policy_fn(observation, goal) -> [n, action_dim]``: that action. The
    inputs are moved to the agent's device and the outputs come back on the inputs' (the proposers': the CPU).
    """
    device = agent.obs_norm.device

    def inputs(observation: torch.Tensor, goal: torch.Tensor) -> TensorDict:
        td = TensorDict({"observation": observation, "desired_goal": goal}, batch_size=observation.shape[:-1])
        return td.to(device)

    def policy_fn(observation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return agent.actor(inputs(observation, goal))["action"].to(observation.device)

    def value_fn(observation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            value = agent.loss.value_network(agent.actor(inputs(observation, goal)))["state_action_value"]
            return value.squeeze(-1).to(observation.device)

    return {"value_fn": value_fn, "policy_fn": policy_fn}


def attach_agent(proposer: GoalProposer, agent: Agent) -> None:
    """Give the proposer the agent functions it declares it needs (``proposer.needs_agent``; none for most)."""
    if proposer.needs_agent:
        functions = agent_functions(agent)
        proposer.attach_agent(**{name: functions[name] for name in proposer.needs_agent})


def build_buffer(cfg: dict, task: Task) -> HindsightReplayBuffer:
    """The replay buffer: hindsight goals (future achieved goals of the same trajectory), relabelled in every sample."""
    return HindsightReplayBuffer(
        IndexSelectStorage(cfg["buffer_size"], device=torch.device(cfg["device"])),
        task.reward_fn,
        strategy=cfg["relabel"]["strategy"],
        k=cfg["relabel"]["k"],
        terminate_on_success=task.terminate_on_success,
        batch_size=cfg["batch_size"],
    )


def checkpointed(agent: Agent, proposer: GoalProposer) -> dict[str, Any]:
    """What a checkpoint holds the state dicts of, by their entry in ``checkpoint/state.pt``."""
    return {
        "loss": agent.loss,
        "optim_actor": agent.optim_actor,
        "optim_critic": agent.optim_critic,
        "obs_norm": agent.obs_norm,
        "goal_norm": agent.goal_norm,
        "proposer": proposer,
    }


def save_checkpoint(
    run: RunFolder,
    agent: Agent,
    proposer: GoalProposer,
    buffer: HindsightReplayBuffer,
    initial_goals: list[torch.Tensor],
    counters: dict[str, Any],
) -> None:
    """``initial_goals.pt``, then ``checkpoint/``: the replay buffer, the state dicts and the loop's ``counters``."""
    state = {name: obj.state_dict() for name, obj in checkpointed(agent, proposer).items()}
    run.save_checkpoint(state | counters, buffer=buffer, files={"initial_goals.pt": initial_goals})


def pretrain_discriminator(cfg: dict, task: Task, discriminator: TargetDiscriminator | None) -> None:
    """Directed HER: the discriminator's first fit, on states of short random rollouts (thesis section 3.3)."""
    rollouts = cfg["discriminator"]["pretrain_rollouts"]
    if discriminator is None or rollouts <= 0:
        return
    with torch.no_grad():
        random_env = task.make_base(rollouts, cfg["seed"])
        states = random_env.rollout(task.horizon // 3)["next", "achieved_goal"].reshape(-1, task.goal_dim).cpu()
    discriminator.pretrain(states, task.targets, steps=cfg["discriminator"]["pretrain_steps"])


def make_collector(cfg: dict, task: Task, env: TransformedEnv, policy: TensorDictSequential, cycles: int) -> Collector:
    """A collector of ``cycles`` batches, each one episode of every env (``collector=env``).

    ``reset_at_each_iter``: every cycle's episodes start after ``proposer.observe`` saw the previous cycle, so
    Directed HER's goals come from the previous iteration (Algorithm 4), not the one before.
    """
    frames = cfg["n_envs"] * task.horizon
    return Collector(
        env,
        policy,
        frames_per_batch=frames,
        total_frames=frames * cycles,
        reset_at_each_iter=True,
        auto_register_policy_transforms=False,
    )


def make_multisync_collector(
    cfg: dict, task: Task, proposer: GoalProposer, agent: Agent, cycles: int, done: int
) -> DriverGoalCollector:
    """``collector=multisync``: ``cycles`` batches of one episode of every env, from ``workers`` processes that each
    step ``n_envs / workers`` envs with a copy of the exploring policy; the goals are the proposer's, proposed here
    before each cycle (none with ``goals=env``: the envs keep their own). ``done`` cycles ran before (a resume)."""
    return DriverGoalCollector(
        task.make_base,
        cfg["n_envs"],
        cfg["workers"],
        None if isinstance(proposer, EnvOwnGoals) else proposer,
        agent.explore,
        frames_per_env=task.horizon,
        batches=cycles,
        seed=cfg["seed"],
        first_batch=done,
        reward_fn=task.reward_fn,
        shared=[agent.obs_norm, agent.goal_norm],  # plain tensors, not buffers: shared so the workers see updates
    )


def store(
    data: TensorDictBase,
    traj_offset: int,
    initial_goals: list[torch.Tensor],
    agent: Agent,
    proposer: GoalProposer,
    buffer: HindsightReplayBuffer,
) -> tuple[int, ObserveRecord]:
    """Files a cycle's episodes: trajectory ids, initial goals, proposer, normalisers, replay buffer.

    A new collector counts trajectory ids from 0 again: ``traj_offset`` keeps them unique across resumes. Returns
    the next free trajectory id and what the proposer's ``observe`` did.
    """
    data["collector", "traj_ids"] += traj_offset
    next_traj_id = int(data["collector", "traj_ids"].max()) + 1
    goals = data["desired_goal"]
    initial_goals.append(goals[..., 0, :].reshape(-1, goals.shape[-1]).cpu().clone())
    observed = proposer.observe(data if data.device is None or data.device.type == "cpu" else data.cpu())  # on CPU
    agent.obs_norm.update(data["observation"])
    agent.goal_norm.update(torch.cat([data["desired_goal"], data["next", "achieved_goal"]]))
    buffer.extend(data.reshape(-1))
    return next_traj_id, observed


def update(agent: Agent, batch: TensorDictBase) -> TensorDictBase:
    """One DDPG step on a batch: both losses, one backward, both optimisers, the soft target update."""
    losses = agent.loss(batch)
    agent.optim_actor.zero_grad()
    agent.optim_critic.zero_grad()
    (losses["loss_actor"] + losses["loss_value"]).backward()  # the actor loss sees detached critic params
    agent.optim_actor.step()
    agent.optim_critic.step()
    agent.target_update.step()
    return losses


def explore_at_random(agent: Agent, cfg: dict, env_steps: int) -> None:
    """``random_steps``: every action uniformly random while fewer env steps than that were taken (spitis/mrl's
    ``initial_explore``), then ``random_prob`` of them again. Sets the exploration of the next cycle."""
    agent.explore.module[-1].random_prob = 1.0 if env_steps < cfg["random_steps"] else cfg["random_prob"]


def train(agent: Agent, buffer: HindsightReplayBuffer, updates: int) -> tuple[TensorDictBase, TensorDictBase]:
    """``updates`` DDPG steps on batches sampled (and relabelled) from the buffer; the last losses and batch."""
    for _ in range(updates):
        batch = buffer.sample()
        losses = update(agent, batch)
    return losses, batch


def evaluate(eval_env: TransformedEnv, actor: HERActor, task: Task) -> dict[str, float]:
    """The deterministic policy's coverage of each evaluation goal set: all sets in one batched rollout, then split."""
    goals = torch.cat(list(task.eval_goals.values()))
    _, reached = coverage(eval_env, actor, goals, max_steps=task.horizon)
    parts = reached.split([len(g) for g in task.eval_goals.values()])
    return {f"coverage_{name}": part.float().mean().item() for name, part in zip(task.eval_goals, parts, strict=True)}


def train_metrics(
    data: TensorDictBase, losses: TensorDictBase | None, batch: TensorDictBase | None, fit: dict[str, float] | None
) -> dict[str, float | str]:
    """The metrics of a cycle's collection and its last update (empty loss entries before the first: ``warm_up``);
    ``fit``: the proposer's latest discriminator fit."""
    trained = losses is not None and batch is not None
    return {
        "train_success": data["next", "success"].any(-2).float().mean().item(),
        "loss_actor": losses["loss_actor"].item() if trained else "",
        "loss_critic": losses["loss_value"].item() if trained else "",
        "disc_accuracy": (fit or {}).get("accuracy", ""),
        "relabelled": batch["relabelled"].float().mean().item() if trained else "",
    }


def main(argv: list[str]) -> dict:
    cfg = load_her_config(argv)
    run = RunFolder.start(cfg, METRICS, step="cycle", length="cycles")  # config.yaml, or the checkpoint; seeds

    task = build_task(cfg)
    proposer, discriminator = build_proposer(cfg, task)
    multisync = cfg["collector"] == "multisync"
    # multisync: the envs live in the collector's workers; one env here gives the agent its action spec
    env = make_env(cfg, task, 1 if multisync else cfg["n_envs"], proposer, 1 if multisync else cfg["workers"])
    agent = build_agent(cfg, task, env)
    if multisync:
        env.close()
    attach_agent(proposer, agent)  # MEGA, OMEGA, VDS: the critic or actor, to choose goals with
    buffer = build_buffer(cfg, task)

    # -- state: fresh, or restored from the checkpoint -----------------------------------------------------------
    env_steps, n_updates, wall, initial_goals, traj_offset, next_traj_id = 0, 0, 0.0, [], 0, 0
    if run.resumed:
        run.restore(buffer=buffer, **checkpointed(agent, proposer))  # and torch's random state
        state = run.state
        env_steps, n_updates, wall = state["env_steps"], state["updates"], state["wall"]
        traj_offset = state["next_traj_id"]  # a new collector counts trajectory ids from 0 again
        initial_goals = run.load("initial_goals.pt")[: run.done]
    else:
        pretrain_discriminator(cfg, task, discriminator)
    eval_env = make_eval_env(cfg, task)

    # -- training loop ---------------------------------------------------------------------------------------------
    if multisync:
        collector = make_multisync_collector(cfg, task, proposer, agent, cfg["cycles"] - run.done, run.done)
    else:
        collector = make_collector(cfg, task, env, agent.explore, cycles=cfg["cycles"] - run.done)
    run.restore(proposer=proposer)  # building the collector reset the env (goals drawn) and drew random numbers
    run.restore_cuda_rng(cfg["device"])  # the exploration noise on a GPU
    explore_at_random(agent, cfg, env_steps)
    bar = tqdm(total=cfg["cycles"], initial=run.done, disable=not cfg["progress"], desc=run.path.name)
    t0 = time.perf_counter() - wall
    metrics, fit = {}, None  # fit: the latest discriminator fit the proposer reported
    for cycle, data in enumerate(collector, start=run.done + 1):
        next_traj_id, observed = store(data, traj_offset, initial_goals, agent, proposer, buffer)
        fit = observed.fit if observed.fit is not None else fit
        env_steps += data.numel()
        explore_at_random(agent, cfg, env_steps)  # the next cycle's
        losses, batch = None, None
        if env_steps > cfg["warm_up"]:  # warm_up: no update before the buffer holds more (spitis/mrl's warm_up)
            losses, batch = train(agent, buffer, cfg["updates"])
            n_updates += cfg["updates"]
        wall = time.perf_counter() - t0
        if cycle % cfg["eval_every"] == 0 or cycle == cfg["cycles"]:
            metrics = {
                "cycle": cycle,
                "env_steps": env_steps,
                "updates": n_updates,
                "wall_s": round(wall, 2),
                **evaluate(eval_env, agent.actor, task),
                **train_metrics(data, losses, batch, fit),
            }
            run.log(metrics, step=env_steps)
            bar.set_postfix({k[9:]: f"{v:.2f}" for k, v in metrics.items() if k.startswith("coverage_")})
        if cycle % cfg["checkpoint_every"] == 0 or cycle == cfg["cycles"]:
            counters = {"cycle": cycle, "env_steps": env_steps, "updates": n_updates, "wall": wall}
            counters |= run.cuda_rng_state(cfg["device"])
            save_checkpoint(run, agent, proposer, buffer, initial_goals, counters | {"next_traj_id": next_traj_id})
        bar.update(1)
    collector.shutdown()
    bar.close()
    run.close()  # ends the wandb run, if any
    return metrics


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    run_main(main, sys.argv[1:])  # a bad argument or checkpoint: one line on stderr, exit code 2
