"""PPO with a GoalGAN curriculum: GoalGAN, Directed GoalGAN (thesis section 3.3), uniform or target goals.

    python recipes/goalgan.py                                     # GoalGAN on CrossGrid (recipes/configs/goalgan.yaml)
    python recipes/goalgan.py method=directed_goalgan env=mazegrid seed=2 iterations=30
    python recipes/goalgan.py resume=results/goalgan/crossgrid_goalgan_s0     # continue an interrupted run

Each iteration (Algorithm 2 / 3) the proposer holds a goal set of ``goals_per_iteration`` goals (GAN goals mixed
70:30 with replayed mastered goals; Directed GoalGAN keeps the ``eps`` best-rated of more candidates). A stock
TorchRL ``Collector`` over ``TransformedEnv(<env of goals_per_iteration envs>, ResetGoal(proposer))`` gives every goal
one episode per batch (the env comes from ``dcg.tasks.make_task``: a grid, where GoalGAN's methods run, or, for
``method=uniform`` / ``targets``, any gymnasium GoalEnv id with a ``targets_file``; on a grid PPO's uniform goals
are ``uniform_box``, the whole box as in the thesis, or ``uniform_feasible``); each batch trains PPO
(``ClipPPOLoss`` with ``GAE``), and ``trials`` batches make the iteration.
``proposer.observe`` then labels every goal by its success rate over its ``trials`` episodes (too hard,
intermediate, mastered), trains the GAN on the intermediate ones, stores the mastered ones and builds the next goal
set; Directed GoalGAN also retrains its target discriminator. Every ``eval_every`` iterations the deterministic policy's
coverage of a whole-space and a target goal set is measured. Writes to ``out``: ``config.yaml``, ``metrics.csv``
(coverage, labels, losses and the seconds spent collecting, in PPO, in the GAN and evaluating), ``goals.pt`` (each
iteration's labelled goals, for the goal-development pictures of ``recipes/plot_goalgan.py``) and ``checkpoint/``.
"""

import csv
import logging
import sys
import time
from pathlib import Path

import torch
import yaml
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.envs import TransformedEnv
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE
from tqdm import tqdm

from dcg.checkpoint import write_csv_atomically, write_file_atomically, write_folder_atomically
from dcg.config import load_config
from dcg.envs import LAYOUTS
from dcg.evaluation import coverage
from dcg.modules import RunningNormalizer, TargetDiscriminator, normalized_input
from dcg.proposers import (
    INTERMEDIATE,
    MASTERED,
    TOO_HARD,
    DirectedGoalGANProposer,
    FixedGoalProposer,
    GoalGANProposer,
    TargetGoalProposer,
)
from dcg.tasks import UNIFORM_GOALS, make_task
from dcg.transforms import ResetGoal

logger = logging.getLogger("recipes.goalgan")
METHODS = ("goalgan", "directed_goalgan", "targets", *UNIFORM_GOALS)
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
    cfg = load_config(argv, Path(__file__).parent / "configs" / "goalgan.yaml")
    if cfg["resume"] is None:
        if cfg["method"] not in METHODS:
            raise SystemExit(f"method must be one of {METHODS}, got {cfg['method']!r}")
        if cfg["env"] not in LAYOUTS and cfg["method"] in ("goalgan", "directed_goalgan"):
            raise SystemExit(f"method={cfg['method']} needs a grid env, one of {sorted(LAYOUTS)}; got {cfg['env']!r}")
        cfg["out"] = cfg["out"] or f"results/goalgan/{cfg['env']}_{cfg['method']}_s{cfg['seed']}"
    return cfg


def main(argv: list[str]) -> dict:
    cfg = load_goalgan_config(argv)
    out = Path(cfg["out"])
    resume = cfg["resume"] is not None
    out.mkdir(parents=True, exist_ok=True)
    if not resume:
        (out / "config.yaml").write_text(yaml.safe_dump({k: v for k, v in cfg.items() if k != "resume"}))
    torch.manual_seed(cfg["seed"])
    torch.set_num_threads(1)  # small nets: one thread is faster than two (a GAN step 4.5 ms against 169 ms)
    torch.set_flush_denormal(True)

    # -- environment, targets, the goal proposer ---------------------------------------------------------------
    try:
        task = make_task(
            cfg["env"],
            seed=cfg["seed"],
            n_targets=cfg["n_targets"],
            targets_file=cfg["targets_file"],
            n_eval_space=cfg["n_eval_space"],
            n_eval_target=cfg["n_eval_target"],
            eval_seed=cfg["eval_seed"],
        )
    except ValueError as error:
        raise SystemExit(str(error)) from error
    horizon, n_goals, targets, eval_goals = task.horizon, cfg["goals_per_iteration"], task.targets, task.eval_goals
    obs_dim, goal_dim = task.obs_dim, task.goal_dim
    gan_kwargs = dict(
        goals_per_iteration=n_goals,
        new_fraction=cfg["new_fraction"],
        r_min=cfg["r_min"],
        r_max=cfg["r_max"],
        noise_std=cfg["noise_std"],
        min_distance=cfg["min_distance"],
        gan_iterations=cfg["gan"]["iterations"],
        gan_batch_size=cfg["gan"]["batch_size"],
        min_episodes=cfg["trials"],
        seed=cfg["seed"],
    )
    if cfg["method"] == "directed_goalgan":
        d = cfg["discriminator"]
        proposer = DirectedGoalGANProposer(
            TargetDiscriminator(goal_dim, hidden=tuple(d["hidden"]), lr=d["lr"]),
            targets,
            low=task.low,
            high=task.high,
            eps=cfg["eps"],
            num_candidates=cfg["num_candidates"],
            discriminator_steps=d["steps"],
            **gan_kwargs,
        )
    elif cfg["method"] == "goalgan":
        proposer = GoalGANProposer(task.low, task.high, goal_dim=goal_dim, **gan_kwargs)
    elif cfg["method"] == "targets":  # PPO on the training targets (the thesis's HER-versus-PPO check)
        proposer = TargetGoalProposer(targets, seed=cfg["seed"])
    else:
        try:
            proposer = task.uniform_proposer(cfg["method"], cfg["seed"])
        except ValueError as error:
            raise SystemExit(f"method={cfg['method']}: {error}") from error

    def make_env(n: int, goal_proposer) -> TransformedEnv:
        return TransformedEnv(task.make_base(n, cfg["seed"]), ResetGoal(goal_proposer, reward_fn=task.reward_fn))

    env = make_env(n_goals, proposer)
    all_eval_goals = torch.cat(list(eval_goals.values()))
    eval_env = make_env(len(all_eval_goals), FixedGoalProposer(all_eval_goals))  # built once

    # -- policy and value nets (2 x 64 each), inputs normalised by running statistics ------------------------------
    obs_norm = RunningNormalizer(obs_dim, clip=cfg["clip_obs"])
    goal_norm = RunningNormalizer(goal_dim, clip=cfg["clip_obs"])
    hidden = cfg["hidden"]
    policy_net = torch.nn.Sequential(
        MLP(
            in_features=obs_dim + goal_dim,
            out_features=task.action_dim,
            num_cells=hidden,
            activation_class=torch.nn.Tanh,
        ),
        AddStateIndependentNormalScale(task.action_dim),
    )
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
    critic = TensorDictSequential(
        normalized_input([obs_norm, goal_norm]),
        ValueOperator(
            MLP(in_features=obs_dim + goal_dim, out_features=1, num_cells=hidden, activation_class=torch.nn.Tanh),
            in_keys=["policy_input"],
        ),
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
    optim = torch.optim.Adam(loss.parameters(), lr=cfg["lr"])

    # -- state: fresh, or restored from the checkpoint -----------------------------------------------------------
    ckpt_dir = out / "checkpoint"
    start, env_steps, wall, goal_history, traj_offset, next_traj_id = 0, 0, 0.0, [], 0, 0
    if resume:
        state = torch.load(ckpt_dir / "state.pt", weights_only=False)
        loss.load_state_dict(state["loss"])
        optim.load_state_dict(state["optim"])
        obs_norm.load_state_dict(state["obs_norm"])
        goal_norm.load_state_dict(state["goal_norm"])
        proposer.load_state_dict(state["proposer"])
        torch.set_rng_state(state["torch_rng"])
        start, env_steps, wall, traj_offset = (
            state["iteration"],
            state["env_steps"],
            state["wall"],
            state["next_traj_id"],
        )
        goal_history = [g for g in torch.load(out / "goals.pt") if g["iteration"] <= start]
        rows = [r for r in csv.DictReader((out / "metrics.csv").open()) if int(r["iteration"]) <= start]
        logger.info("resumed %s at iteration %d", out, start)
    else:
        rows = []
        if cfg["method"] in ("goalgan", "directed_goalgan") and cfg["pretrain_rollouts"] > 0:
            with torch.no_grad():  # states the initial (random) policy reaches from the start (Algorithm 2, line 1)
                random_env = task.make_base(cfg["pretrain_rollouts"], cfg["seed"])
                states = random_env.rollout(cfg["pretrain_steps"])["next", "achieved_goal"].reshape(-1, goal_dim)
            proposer.pretrain(states, iterations=cfg["gan"]["pretrain_iterations"])

    csv_path = write_csv_atomically(out / "metrics.csv", METRICS, rows)  # a resume keeps the checkpoint's rows
    wandb_logger = None
    if cfg["wandb"]:
        from torchrl.record.loggers import WandbLogger  # optional dependency: pip install 'dcg[wandb]'

        wandb_logger = WandbLogger(exp_name=out.name, offline=cfg["wandb_mode"] == "offline", save_dir=str(out))

    def save_checkpoint(iteration: int) -> None:
        def write(folder: Path) -> None:
            torch.save(
                {
                    "loss": loss.state_dict(),
                    "optim": optim.state_dict(),
                    "obs_norm": obs_norm.state_dict(),
                    "goal_norm": goal_norm.state_dict(),
                    "proposer": proposer.state_dict(),
                    "torch_rng": torch.get_rng_state(),
                    "iteration": iteration,
                    "env_steps": env_steps,
                    "wall": wall,
                    "next_traj_id": next_traj_id,
                },
                folder / "state.pt",
            )

        # first: a resume reads only the checkpoint's iterations
        write_file_atomically(out / "goals.pt", lambda path: torch.save(goal_history, path))
        write_folder_atomically(ckpt_dir, write)

    def ppo_update(batch) -> dict:
        batch["next", "reward"] += cfg["reward_offset"]  # the env's 1[success] - 1 becomes PPO's 1[success]
        with torch.no_grad():
            advantage(batch)
        flat = batch.reshape(-1)
        size = flat.numel() // cfg["minibatches"]
        for _ in range(cfg["epochs"]):
            for index in torch.randperm(flat.numel()).split(size):
                losses = loss(flat[index])
                total = losses["loss_objective"] + losses["loss_critic"] + losses.get("loss_entropy", 0.0)
                optim.zero_grad()
                total.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), cfg["max_grad_norm"])
                optim.step()
        return {k: losses[k].item() for k in ("loss_objective", "loss_critic")}

    # -- training loop: `trials` collector batches per iteration, then the curriculum learns ----------------------
    frames = n_goals * horizon
    collector = Collector(
        env,
        actor,
        frames_per_batch=frames,
        total_frames=frames * cfg["trials"] * (cfg["iterations"] - start),
        reset_at_each_iter=True,
        auto_register_policy_transforms=False,
    )
    if resume:  # building the collector reset the env (goals drawn) and drew random numbers: restore both again
        proposer.load_state_dict(state["proposer"])
        torch.set_rng_state(state["torch_rng"])
    bar = tqdm(total=cfg["iterations"], initial=start, disable=not cfg["progress"], desc=out.name)
    t0 = time.perf_counter() - wall
    iteration, metrics, batches, times = start, {}, [], dict.fromkeys(("collect", "ppo", "gan", "eval"), 0.0)
    tick = time.perf_counter()
    for data in collector:
        times["collect"] += time.perf_counter() - tick
        tick = time.perf_counter()
        data["collector", "traj_ids"] += traj_offset
        next_traj_id = int(data["collector", "traj_ids"].max()) + 1
        losses = ppo_update(data)
        obs_norm.update(data["observation"])  # after the update: the batch's log-probs used the old statistics
        goal_norm.update(data["desired_goal"])
        env_steps += data.numel()
        batches.append(data.exclude("loc", "scale", "policy_input", ("next", "policy_input")))
        times["ppo"] += time.perf_counter() - tick
        tick = time.perf_counter()
        if len(batches) < cfg["trials"]:
            continue

        iteration_data = torch.cat(batches)
        batches = []
        proposer.observe(iteration_data)
        iteration += 1
        labels = getattr(proposer, "last_labels", torch.empty(0, dtype=torch.long))  # uniform goals have none
        if len(labels):
            goal_history.append({"iteration": iteration, "goals": proposer.last_goals, "labels": labels})
        times["gan"] += time.perf_counter() - tick
        tick = time.perf_counter()
        wall = time.perf_counter() - t0
        if iteration % cfg["eval_every"] == 0 or iteration == cfg["iterations"]:
            with torch.no_grad():
                _, reached = coverage(eval_env, actor, all_eval_goals, max_steps=horizon)
            parts = reached.split([len(g) for g in eval_goals.values()])
            times["eval"] += time.perf_counter() - tick
            counts = labels.bincount(minlength=3).float() / max(len(labels), 1)
            gan_stats = getattr(proposer, "last_gan_stats", None) or {}
            metrics = {
                "iteration": iteration,
                "env_steps": env_steps,
                "wall_s": round(wall, 2),
                **{f"coverage_{name}": p.float().mean().item() for name, p in zip(eval_goals, parts, strict=True)},
                "train_success": iteration_data["next", "success"].any(-2).float().mean().item(),
                "too_hard": counts[TOO_HARD].item() if len(labels) else "",
                "intermediate": counts[INTERMEDIATE].item() if len(labels) else "",
                "mastered": counts[MASTERED].item() if len(labels) else "",
                "goal_buffer": len(proposer.buffer) if hasattr(proposer, "buffer") else "",
                "gan_loss_d": gan_stats.get("discriminator_loss", ""),
                "gan_loss_g": gan_stats.get("generator_loss", ""),
                "disc_accuracy": (getattr(proposer, "last_fit", None) or {}).get("accuracy", ""),
                **losses,
                **{f"time_{k}": round(v, 3) for k, v in times.items()},
            }
            with csv_path.open("a", newline="") as f:
                csv.DictWriter(f, fieldnames=METRICS).writerow(metrics)
            if wandb_logger is not None:
                for k, v in metrics.items():
                    if isinstance(v, float):
                        wandb_logger.log_scalar(k, v, step=env_steps)
            bar.set_postfix({k[9:]: f"{v:.2f}" for k, v in metrics.items() if k.startswith("coverage_")})
        times = dict.fromkeys(times, 0.0)
        if iteration % cfg["checkpoint_every"] == 0 or iteration == cfg["iterations"]:
            save_checkpoint(iteration)
        bar.update(1)
        tick = time.perf_counter()
    collector.shutdown()
    bar.close()
    return metrics


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    main(sys.argv[1:])
