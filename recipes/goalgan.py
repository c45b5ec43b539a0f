"""PPO with a GoalGAN curriculum: GoalGAN, Directed GoalGAN (thesis section 3.3), uniform or target goals.

    python recipes/goalgan.py                                     # GoalGAN on CrossGrid (recipes/configs/goalgan.yaml)
    python recipes/goalgan.py method=directed_goalgan env=mazegrid seed=2 iterations=30
    python recipes/goalgan.py resume=results/goalgan/crossgrid_goalgan_s0     # continue an interrupted run

Every config entry is checked (``recipe_schemas.GOALGAN_SCHEMA``) before anything is written: a bad value stops the
run with one line naming it, exit code 2. ``resume=<dir>`` goes on in ``<dir>`` (a moved or copied run folder too) from
its newest checkpoint that can be read; ``keep_checkpoints`` of them are kept (default 2: ``checkpoint/`` and
``checkpoint.iteration<n>/``), so a damaged newest one falls back on the one before (the log says which iteration
it restarts from). Checkpoints are read as tensors and plain containers only, never code.

Each iteration (Algorithm 2 / 3) the proposer holds a goal set of ``goals_per_iteration`` goals (GAN goals mixed
70:30 with replayed mastered goals; Directed GoalGAN keeps the ``eps`` best-rated of more candidates). A stock
TorchRL ``Collector`` over ``TransformedEnv(<env of goals_per_iteration envs>, ResetGoal(proposer))`` gives every goal
one episode per batch (the env comes from ``dcg.harness.tasks.make_task``: a grid, where GoalGAN's methods run, or, for
``method=uniform`` / ``targets``, any gymnasium GoalEnv id with a ``targets_file``; on a grid PPO's uniform goals
are ``uniform_box``, the whole box as in the thesis, or ``uniform_feasible``); each batch trains PPO
(``GAE``, then the clipped PPO loss: TorchRL's ``ClipPPOLoss`` or, by default, the same losses from plain tensors,
``dcg.objectives.TanhNormalPPOLoss``: ``ppo_loss``), and ``trials`` batches make the iteration.
``proposer.observe`` then labels every goal by its success rate over its ``trials`` episodes (too hard,
intermediate, mastered), trains the GAN on the intermediate ones, stores the mastered ones and builds the next goal
set; Directed GoalGAN also retrains its target discriminator. Every ``eval_every`` iterations the deterministic policy's
coverage of a whole-space and a target goal set is measured. Writes to ``out``: ``config.yaml``, ``metrics.csv``
(coverage, labels, losses and the seconds spent collecting, in PPO, in the GAN and evaluating), ``goals.pt`` (each
iteration's labelled goals, for the goal-development pictures of ``recipes/plot_goalgan.py``) and ``checkpoint/``.
With ``stop_on_plateau=<n>`` a run stops before ``iterations`` once both coverages stayed within ``plateau_tolerance``
for ``n`` iterations (``dcg.harness.stopping``): it writes its checkpoint and ``stopped.yaml``, a resume of it does
nothing unless given ``stop_on_plateau=null``, and ``dcg.analysis.runs.load_runs`` carries its last evaluation to
``iterations``.

The script reads top to bottom: the config, the pieces (``build_task``, ``build_proposer``, ``make_env``,
``build_agent``), the checkpoint's contents, PPO on a batch (``ppo_update``), ``evaluate`` and the curriculum's
metrics, then ``main`` with the loop. The run folder (config, metrics rows, checkpoint, resume) is
:class:`dcg.harness.run_folder.RunFolder`'s.
"""

import logging
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import yaml
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.envs import TransformedEnv
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE
from tqdm import tqdm

from dcg.evaluation import coverage
from dcg.harness.config import load_config, run_main
from dcg.harness.run_folder import RunFolder
from dcg.harness.stopping import STOPPED_FILE, plateau_reached
from dcg.harness.tasks import Task, make_task
from dcg.modules import FixedNormalScale, NormalizedInput, RunningNormalizer, TargetDiscriminator, normalized_input
from dcg.objectives import TanhNormalPPOLoss
from dcg.proposers import (
    INTERMEDIATE,
    MASTERED,
    TOO_HARD,
    DirectedGoalGANProposer,
    FixedGoalProposer,
    GoalGANProposer,
    GoalProposer,
    ObserveRecord,
    TargetGoalProposer,
)
from dcg.transforms import ResetGoal

from recipe_schemas import GOALGAN_SCHEMA  # recipes/recipe_schemas.py, beside this script

logger = logging.getLogger(__name__)

METRICS = [
    "iteration",
    "env_steps",
    "wall_s",
    "coverage_space",
    "coverage_target",
    "train_success",
    "too_hard",
    "intermediate",
    "mastered",
    "goal_buffer",
    "gan_loss_d",
    "gan_loss_g",
    "disc_accuracy",
    "loss_objective",
    "loss_critic",
    "time_collect",
    "time_ppo",
    "time_gan",
    "time_eval",
]  # the columns of metrics.csv; times are the iteration's seconds


def load_goalgan_config(argv: list[str]) -> dict:
    """recipes/configs/goalgan.yaml (or ``config=``) with the ``key=value`` overrides, every entry checked."""
    cfg = load_config(argv, Path(__file__).parent / "configs" / "goalgan.yaml", GOALGAN_SCHEMA)
    if cfg["resume"] is None:
        cfg["out"] = cfg["out"] or f"results/goalgan/{cfg['env']}_{cfg['method']}_s{cfg['seed']}"
    return cfg


def build_task(cfg: dict) -> Task:
    """The env's task: batched envs, horizon, goal reward, training targets and evaluation goal sets."""
    try:
        return make_task(
            cfg["env"],
            seed=cfg["seed"],
            n_targets=cfg["n_targets"],
            targets_file=cfg["targets_file"],
            n_eval_space=cfg["n_eval_space"],
            n_eval_target=cfg["n_eval_target"],
            eval_seed=cfg["eval_seed"],
            device=cfg["device"],
        )
    except ValueError as error:
        raise SystemExit(str(error)) from error


def build_proposer(cfg: dict, task: Task) -> GoalProposer:
    """The goal proposer of ``cfg["method"]``: GoalGAN, Directed GoalGAN, the training targets or uniform goals."""
    gan_kwargs = dict(
        goals_per_iteration=cfg["goals_per_iteration"],
        new_fraction=cfg["new_fraction"],
        r_min=cfg["r_min"],
        r_max=cfg["r_max"],
        noise_std=cfg["noise_std"],
        min_distance=cfg["min_distance"],
        gan_iterations=cfg["gan"]["iterations"],
        gan_batch_size=cfg["gan"]["batch_size"],
        min_episodes=cfg["trials"],
        store=cfg["store"],
        gan_options={"disc_slope": cfg["gan"]["disc_slope"], "tanh_span": cfg["gan"]["tanh_span"]},
        seed=cfg["seed"],
    )
    if cfg["method"] == "directed_goalgan":
        d = cfg["discriminator"]
        return DirectedGoalGANProposer(
            TargetDiscriminator(task.goal_dim, hidden=tuple(d["hidden"]), lr=d["lr"]),
            task.targets,
            low=task.low,
            high=task.high,
            eps=cfg["eps"],
            num_candidates=cfg["num_candidates"],
            discriminator_steps=d["steps"],
            **gan_kwargs,
        )
    if cfg["method"] == "goalgan":
        return GoalGANProposer(task.low, task.high, goal_dim=task.goal_dim, **gan_kwargs)
    if cfg["method"] == "targets":  # PPO on the training targets (the thesis's HER-versus-PPO check)
        return TargetGoalProposer(task.targets, seed=cfg["seed"])
    try:
        return task.uniform_proposer(cfg["method"], cfg["seed"])
    except ValueError as error:
        raise SystemExit(f"method={cfg['method']}: {error}") from error


def make_env(cfg: dict, task: Task, n: int, proposer: GoalProposer) -> TransformedEnv:
    """``n`` envs whose episodes start at the proposer's goals."""
    return TransformedEnv(task.make_base(n, cfg["seed"]), ResetGoal(proposer, reward_fn=task.reward_fn))


def make_eval_env(cfg: dict, task: Task) -> TransformedEnv:
    """One env per evaluation goal, every goal set in one batch (built once)."""
    goals = torch.cat(list(task.eval_goals.values()))
    return make_env(cfg, task, len(goals), FixedGoalProposer(goals))


@dataclass
class Agent:
    """PPO's policy and value nets (inputs normalised by running statistics), advantage, losses and optimiser.

    ``loss`` (TorchRL's, on TensorDict minibatches; the checkpoint holds its state dict) and ``tensor_loss`` (the same
    losses from plain tensors: ``policy_input`` rows, actions, log-probs, advantages, value targets) share the
    networks and their parameters; ``ppo_update`` uses the one that ``ppo_loss`` names."""

    obs_norm: RunningNormalizer
    goal_norm: RunningNormalizer
    actor: ProbabilisticActor
    advantage: GAE
    loss: ClipPPOLoss
    optim: torch.optim.Optimizer
    tensor_loss: TanhNormalPPOLoss
    policy_input: NormalizedInput


def build_agent(cfg: dict, task: Task, env: TransformedEnv) -> Agent:
    """A tanh-Gaussian policy (its scale learned or fixed: ``policy_scale``) and a value net (``hidden`` Tanh layers
    each), GAE, the clipped PPO loss (TorchRL's and dcg's, on the same networks), Adam (``foreach``: the same steps as
    the default single-tensor loop, bit for bit, in fewer calls)."""
    obs_dim, goal_dim, action_dim = task.obs_dim, task.goal_dim, task.action_dim
    device = torch.device(cfg["device"])
    obs_norm = RunningNormalizer(obs_dim, clip=cfg["clip_obs"], device=device)
    goal_norm = RunningNormalizer(goal_dim, clip=cfg["clip_obs"], device=device)
    hidden = cfg["hidden"]
    learned = cfg["policy_scale"] == "learned"  # or a fixed std, as GoalGAN's reference policy (learn_std=False)
    policy_net = torch.nn.Sequential(
        MLP(in_features=obs_dim + goal_dim, out_features=action_dim, num_cells=hidden, activation_class=torch.nn.Tanh),
        AddStateIndependentNormalScale(action_dim) if learned else FixedNormalScale(float(cfg["policy_scale"])),
    ).to(device)
    actor = ProbabilisticActor(
        TensorDictSequential(
            normalized_input([obs_norm, goal_norm]), TensorDictModule(policy_net, ["policy_input"], ["loc", "scale"])
        ),
        in_keys=["loc", "scale"],
        spec=env.action_spec_unbatched,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0},
        return_log_prob=True,
    )
    value_net = MLP(
        in_features=obs_dim + goal_dim, out_features=1, num_cells=hidden, activation_class=torch.nn.Tanh, device=device
    )
    critic = TensorDictSequential(
        normalized_input([obs_norm, goal_norm]), ValueOperator(value_net, in_keys=["policy_input"])
    )
    advantage = GAE(gamma=cfg["gamma"], lmbda=cfg["lmbda"], value_network=critic, average_gae=False)
    loss = ClipPPOLoss(
        actor,
        critic,
        clip_epsilon=cfg["clip_epsilon"],
        entropy_bonus=cfg["entropy_coef"] > 0,
        entropy_coeff=cfg["entropy_coef"],
        critic_coeff=cfg["critic_coef"],
        loss_critic_type="l2",
        normalize_advantage=True,
    )
    tensor_loss = TanhNormalPPOLoss(
        policy_net,
        value_net,
        clip_epsilon=cfg["clip_epsilon"],
        entropy_coeff=cfg["entropy_coef"],
        critic_coeff=cfg["critic_coef"],
        normalize_advantage=True,
    )
    optim = torch.optim.Adam(loss.parameters(), lr=cfg["lr"], foreach=True)
    return Agent(
        obs_norm=obs_norm,
        goal_norm=goal_norm,
        actor=actor,
        advantage=advantage,
        loss=loss,
        optim=optim,
        tensor_loss=tensor_loss,
        policy_input=NormalizedInput([obs_norm, goal_norm]),
    )


def checkpointed(agent: Agent, proposer: GoalProposer) -> dict[str, Any]:
    """What a checkpoint holds the state dicts of, by their entry in ``checkpoint/state.pt``."""
    return {
        "loss": agent.loss,
        "optim": agent.optim,
        "obs_norm": agent.obs_norm,
        "goal_norm": agent.goal_norm,
        "proposer": proposer,
    }


def save_checkpoint(
    run: RunFolder, agent: Agent, proposer: GoalProposer, goal_history: list[dict], counters: dict[str, Any]
) -> None:
    """``goals.pt``, then ``checkpoint/``: the state dicts and the loop's ``counters``."""
    state = {name: obj.state_dict() for name, obj in checkpointed(agent, proposer).items()}
    run.save_checkpoint(state | counters, files={"goals.pt": goal_history})


def pretrain_proposer(cfg: dict, task: Task, proposer: GoalProposer, actor: ProbabilisticActor) -> ObserveRecord:
    """GoalGAN's methods: the GAN (and discriminator) first learn from the states that the initial policy reaches
    from the start (Algorithm 2, line 1): random actions (``pretrain_policy=random``), or the initial ``actor``
    towards uniform box goals (``policy``, GoalGAN's reference code)."""
    if cfg["method"] not in ("goalgan", "directed_goalgan") or cfg["pretrain_rollouts"] <= 0:
        return ObserveRecord()
    with torch.no_grad():
        if cfg["pretrain_policy"] == "policy":
            states = visited_states(cfg, task, actor, cfg["pretrain_rollouts"], cfg["pretrain_steps"])
        else:
            random_env = task.make_base(cfg["pretrain_rollouts"], cfg["seed"])
            states = random_env.rollout(cfg["pretrain_steps"])["next", "achieved_goal"].reshape(-1, task.goal_dim)
    return proposer.pretrain(states.cpu(), iterations=cfg["gan"]["pretrain_iterations"])  # proposers: on the CPU


def visited_states(cfg: dict, task: Task, actor: ProbabilisticActor, n: int, steps: int) -> torch.Tensor:
    """The achieved goals of ``n`` rollouts of ``steps`` steps of the (stochastic) ``actor`` towards uniform box
    goals: what the policy reaches, as GoalGAN's reference code gathers it (``add_on_policy``, pretraining)."""
    env = make_env(cfg, task, n, task.uniform_proposer("uniform_box", cfg["seed"]))
    with torch.no_grad():
        rollout = env.rollout(steps, actor, break_when_any_done=False)
    return rollout["next", "achieved_goal"].reshape(-1, task.goal_dim).cpu()


def make_collector(
    cfg: dict, task: Task, env: TransformedEnv, policy: ProbabilisticActor, iterations: int
) -> Collector:
    """A collector of ``trials`` batches per iteration, each one episode of every goal of the iteration's set."""
    frames = cfg["goals_per_iteration"] * task.horizon
    return Collector(
        env,
        policy,
        frames_per_batch=frames,
        total_frames=frames * cfg["trials"] * iterations,
        reset_at_each_iter=True,
        auto_register_policy_transforms=False,
    )


def ppo_update(cfg: dict, agent: Agent, batch: TensorDictBase) -> dict[str, float]:
    """PPO on one batch: GAE, then ``epochs`` passes of ``minibatches`` clipped-gradient steps; the last losses.

    ``ppo_loss=tanh_normal`` computes a minibatch's losses with ``agent.tensor_loss`` from rows of plain tensors (the
    normalised inputs computed once for the batch), ``torchrl`` with ``agent.loss`` from a TensorDict minibatch: the
    same losses, gradients and steps, bit for bit (``tests/recipes/test_goalgan_ppo_loss.py``), the first about 1.7x
    faster (``docs/benchmarks.md``, "PPO update")."""
    batch["next", "reward"] += cfg["reward_offset"]  # the env's 1[success] - 1 becomes PPO's 1[success]
    with torch.no_grad():
        agent.advantage(batch)
    flat = batch.reshape(-1)
    if cfg["ppo_loss"] == "torchrl":

        def minibatch_losses(index: torch.Tensor) -> TensorDictBase:
            return agent.loss(flat[index])

    else:
        with torch.no_grad():
            policy_input = agent.policy_input(flat["observation"], flat["desired_goal"])
        columns = [policy_input, *(flat[key] for key in ("action", "action_log_prob", "advantage", "value_target"))]

        def minibatch_losses(index: torch.Tensor) -> dict[str, torch.Tensor]:
            return agent.tensor_loss(*(column.index_select(0, index) for column in columns))

    params = list(agent.loss.parameters())
    size = flat.numel() // cfg["minibatches"]
    for _ in range(cfg["epochs"]):
        for index in torch.randperm(flat.numel()).to(flat.device).split(size):
            losses = minibatch_losses(index)
            total = losses["loss_objective"]
            for key in ("loss_critic", "loss_entropy"):  # absent at critic_coef=0, entropy_coef=0
                if key in losses.keys():
                    total = total + losses[key]
            agent.optim.zero_grad()
            total.backward()
            torch.nn.utils.clip_grad_norm_(params, cfg["max_grad_norm"])
            agent.optim.step()
    return {k: losses[k].item() if k in losses.keys() else "" for k in ("loss_objective", "loss_critic")}


def evaluate(eval_env: TransformedEnv, actor: ProbabilisticActor, task: Task) -> dict[str, float]:
    """The deterministic policy's coverage of each evaluation goal set: all sets in one batched rollout, then split."""
    goals = torch.cat(list(task.eval_goals.values()))
    with torch.no_grad():
        _, reached = coverage(eval_env, actor, goals, max_steps=task.horizon)
    parts = reached.split([len(g) for g in task.eval_goals.values()])
    return {f"coverage_{name}": p.float().mean().item() for name, p in zip(task.eval_goals, parts, strict=True)}


def policy_scale(actor: ProbabilisticActor, task: Task) -> torch.Tensor:
    """The policy's pre-tanh standard deviation per action dimension (state independent, learned or fixed)."""
    device = next(actor.parameters()).device
    probe = TensorDict(
        observation=torch.zeros(1, task.obs_dim), desired_goal=torch.zeros(1, task.goal_dim), batch_size=[1]
    ).to(device)
    with torch.no_grad():
        return actor.module[0](probe)["scale"][0].cpu().clone()


def curriculum_metrics(
    iteration_data: TensorDictBase, proposer: GoalProposer, labels: torch.Tensor, learned: dict[str, dict | None]
) -> dict:
    """The metrics of an iteration's episodes and of what the proposer learnt from them (empty for uniform goals).

    ``labels``: the goal labels of the latest :class:`~dcg.proposers.ObserveRecord` that had some; ``learned``: the
    latest GAN (``"gan"``) and discriminator (``"fit"``) statistics the proposer reported (pretraining included).
    """
    counts = labels.bincount(minlength=3).float() / max(len(labels), 1)
    gan_stats = learned["gan"] or {}
    return {
        "train_success": iteration_data["next", "success"].any(-2).float().mean().item(),
        "too_hard": counts[TOO_HARD].item() if len(labels) else "",
        "intermediate": counts[INTERMEDIATE].item() if len(labels) else "",
        "mastered": counts[MASTERED].item() if len(labels) else "",
        "goal_buffer": len(proposer.buffer) if hasattr(proposer, "buffer") else "",
        "gan_loss_d": gan_stats.get("discriminator_loss", ""),
        "gan_loss_g": gan_stats.get("generator_loss", ""),
        "disc_accuracy": (learned["fit"] or {}).get("accuracy", ""),
    }


def main(argv: list[str]) -> dict:
    cfg = load_goalgan_config(argv)
    run = RunFolder.start(cfg, METRICS, step="iteration", length="iterations")  # config.yaml or checkpoint; seeds
    if (run.path / STOPPED_FILE).exists():
        if cfg["stop_on_plateau"] is not None:
            logger.info(
                "%s stopped on a plateau at iteration %d already (stop_on_plateau=null goes on)", run.path, run.done
            )
            run.close()
            return {}
        (run.path / STOPPED_FILE).unlink()  # asked to go on past the plateau

    task = build_task(cfg)
    proposer = build_proposer(cfg, task)
    env = make_env(cfg, task, cfg["goals_per_iteration"], proposer)
    eval_env = make_eval_env(cfg, task)
    agent = build_agent(cfg, task, env)

    # -- state: fresh, or restored from the checkpoint -----------------------------------------------------------
    env_steps, wall, goal_history, traj_offset, next_traj_id = 0, 0.0, [], 0, 0
    learned: dict[str, dict | None] = {"gan": None, "fit": None}  # the latest statistics the proposer reported
    labels, goals, rates = torch.empty(0, dtype=torch.long), None, None  # of the latest labelled goals
    if run.resumed:
        run.restore(**checkpointed(agent, proposer))  # and torch's random state
        env_steps, wall = run.state["env_steps"], run.state["wall"]
        traj_offset = run.state["next_traj_id"]  # a new collector counts trajectory ids from 0 again
        goal_history = [g for g in run.load("goals.pt") if g["iteration"] <= run.done]
        if goal_history:
            labels, goals, rates = (goal_history[-1][k] for k in ("labels", "goals", "rates"))
    else:
        pretrained = pretrain_proposer(cfg, task, proposer, agent.actor)
        learned.update(gan=pretrained.gan, fit=pretrained.fit)

    # -- training loop: `trials` collector batches per iteration, then the curriculum learns ----------------------
    collector = make_collector(cfg, task, env, agent.actor, iterations=cfg["iterations"] - run.done)
    run.restore(proposer=proposer)  # building the collector reset the env (goals drawn) and drew random numbers
    run.restore_cuda_rng(cfg["device"])
    bar = tqdm(total=cfg["iterations"], initial=run.done, disable=not cfg["progress"], desc=run.path.name)
    t0 = time.perf_counter() - wall
    iteration, metrics, batches, times = run.done, {}, [], dict.fromkeys(("collect", "ppo", "gan", "eval"), 0.0)
    evaluations = run.rows(("iteration", "coverage_target", "coverage_space"))  # for stop_on_plateau
    stopped = False
    tick = time.perf_counter()
    for data in collector:
        times["collect"] += time.perf_counter() - tick
        tick = time.perf_counter()
        data["collector", "traj_ids"] += traj_offset
        next_traj_id = int(data["collector", "traj_ids"].max()) + 1
        losses = ppo_update(cfg, agent, data)
        agent.obs_norm.update(data["observation"])  # after the update: the batch's log-probs used the old statistics
        agent.goal_norm.update(data["desired_goal"])
        env_steps += data.numel()
        batches.append(data.exclude("loc", "scale", "policy_input", ("next", "policy_input")))
        times["ppo"] += time.perf_counter() - tick
        tick = time.perf_counter()
        if len(batches) < cfg["trials"]:
            continue

        iteration_data = torch.cat(batches)
        batches = []
        observed = proposer.observe(iteration_data.cpu())  # the proposers work on the CPU (a no-op there)
        iteration += 1
        learned.update({k: v for k, v in (("gan", observed.gan), ("fit", observed.fit)) if v is not None})
        if observed.labels is not None:  # uniform goals have none; an iteration that labelled nothing keeps the last
            labels, goals, rates = observed.labels, observed.goals, observed.rates
        if len(labels) and cfg["on_policy_states"] > 0:  # the reference's add_on_policy
            episodes = math.ceil(cfg["on_policy_states"] / task.horizon)
            proposer.add_visited(visited_states(cfg, task, agent.actor, episodes, task.horizon))
        if len(labels):
            goal_history.append(
                {
                    "iteration": iteration,
                    "goals": goals,
                    "labels": labels,
                    "rates": rates,
                    "policy_scale": policy_scale(agent.actor, task),
                }
            )
        times["gan"] += time.perf_counter() - tick
        tick = time.perf_counter()
        wall = time.perf_counter() - t0
        if iteration % cfg["eval_every"] == 0 or iteration == cfg["iterations"]:
            coverages = evaluate(eval_env, agent.actor, task)
            times["eval"] += time.perf_counter() - tick
            metrics = {
                "iteration": iteration,
                "env_steps": env_steps,
                "wall_s": round(wall, 2),
                **coverages,
                **curriculum_metrics(iteration_data, proposer, labels, learned),
                **losses,
                **{f"time_{k}": round(v, 3) for k, v in times.items()},
            }
            run.log(metrics, step=env_steps)
            bar.set_postfix({k[9:]: f"{v:.2f}" for k, v in metrics.items() if k.startswith("coverage_")})
            evaluations.append([metrics.get(k, math.nan) for k in ("iteration", "coverage_target", "coverage_space")])
            steps, *curves = torch.tensor(evaluations, dtype=torch.float64).T
            curves = [c for c in curves if not c.isnan().all()]  # a gymnasium id has no whole-space coverage
            stopped = cfg["stop_on_plateau"] is not None and plateau_reached(
                steps, curves, cfg["stop_on_plateau"], cfg["plateau_tolerance"]
            )
        times = dict.fromkeys(times, 0.0)
        if stopped or iteration % cfg["checkpoint_every"] == 0 or iteration == cfg["iterations"]:
            counters = {"iteration": iteration, "env_steps": env_steps, "wall": wall, "next_traj_id": next_traj_id}
            counters |= run.cuda_rng_state(cfg["device"])
            save_checkpoint(run, agent, proposer, goal_history, counters)
        bar.update(1)
        if stopped:
            rule = f"both coverages within {cfg['plateau_tolerance']} for {cfg['stop_on_plateau']} iterations"
            (run.path / STOPPED_FILE).write_text(
                yaml.safe_dump({"iteration": iteration, "env_steps": env_steps, "rule": rule}, sort_keys=False)
            )
            logger.info("%s: stopped at iteration %d: %s (stop_on_plateau)", run.path, iteration, rule)
            break
        tick = time.perf_counter()
    collector.shutdown()
    bar.close()
    run.close()  # ends the wandb run, if any
    return metrics


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    run_main(main, sys.argv[1:])  # a bad argument or checkpoint: one line on stderr, exit code 2
