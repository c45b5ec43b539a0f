"""DDPG + HER with a choice of initial-goal proposer: Directed HER (thesis section 3.4) and its baselines.

    python recipes/her.py                                   # Directed HER on CrossGrid (recipes/configs/her.yaml)
    python recipes/her.py goals=targets seed=3 cycles=50    # any config entry can be overridden as key=value
    python recipes/her.py resume=results/her/crossgrid_directed_s0   # continue an interrupted run
    python recipes/her.py config=recipes/configs/her_hand_reach.yaml goals=directed   # Shadow Hand thumbs-up

Each cycle collects ``n_envs`` episodes in parallel with a stock TorchRL ``Collector`` over
``TransformedEnv(<env>, ResetGoal(proposer))`` (``<env>``: a batched grid env, or for a gymnasium GoalEnv id a
``GoalEnvBatch``, or a ``ParallelEnv`` of ``workers`` of them; see ``dcg.tasks``), stores them in a
``TensorDictReplayBuffer`` whose ``HindsightSampler`` + ``HindsightRelabel`` replay future achieved goals, and runs
``updates`` DDPG steps
(``HERDDPGLoss``: TorchRL's ``DDPGLoss`` with clipped targets and an action penalty). The proposer sees each
cycle's episodes (``proposer.observe``): Directed HER rates their achieved goals with the target discriminator and
keeps the best of each episode as next cycle's initial goals. Every ``eval_every`` cycles the deterministic policy's
coverage of a whole-space and a target goal set is measured. Writes to ``out``: ``config.yaml``, ``metrics.csv``,
``initial_goals.pt`` (the goals each cycle's episodes started with), ``checkpoint/`` (everything needed to resume).
"""

import csv
import logging
import sys
import time
from pathlib import Path

import torch
import yaml
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import TensorDictReplayBuffer
from torchrl.envs import TransformedEnv
from torchrl.modules import MLP
from tqdm import tqdm

from dcg.checkpoint import write_csv_atomically, write_file_atomically, write_folder_atomically
from dcg.config import load_config
from dcg.evaluation import coverage
from dcg.modules import HERActor, HERCritic, HERExploration, RunningNormalizer, TargetDiscriminator
from dcg.objectives import ForeachSoftUpdate, HERDDPGLoss
from dcg.proposers import DirectedHERProposer, FixedGoalProposer, NearestAchievedGoalProposer, TargetGoalProposer
from dcg.samplers import HindsightSampler
from dcg.storages import IndexSelectStorage
from dcg.tasks import UNIFORM_GOALS, make_task
from dcg.transforms import HindsightRelabel, ResetGoal

logger = logging.getLogger("recipes.her")
GOALS = ("targets", "l2", "directed", "directed_prio", *UNIFORM_GOALS)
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
    cfg = load_config(argv, Path(__file__).parent / "configs" / "her.yaml")
    if cfg["resume"] is None:
        if cfg["goals"] not in GOALS:
            raise SystemExit(f"goals must be one of {GOALS}, got {cfg['goals']!r}")
        cfg["out"] = cfg["out"] or f"results/her/{cfg['env']}_{cfg['goals']}_s{cfg['seed']}"
    return cfg


def main(argv: list[str]) -> dict:
    cfg = load_her_config(argv)
    out = Path(cfg["out"])
    resume = cfg["resume"] is not None
    out.mkdir(parents=True, exist_ok=True)
    if not resume:
        (out / "config.yaml").write_text(yaml.safe_dump({k: v for k, v in cfg.items() if k != "resume"}))
    torch.manual_seed(cfg["seed"])
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)  # Adam's moments drift into subnormal floats, which slow updates by up to ~17 %

    # -- environment, goals and targets ------------------------------------------------------------------------
    try:
        task = make_task(
            cfg["env"],
            seed=cfg["seed"],
            n_targets=cfg["n_targets"],
            targets_file=cfg["targets_file"],
            horizon=cfg["horizon"],
            n_eval_space=cfg["n_eval_space"],
            n_eval_target=cfg["n_eval_target"],
            eval_seed=cfg["eval_seed"],
            uniform_env_kwargs=cfg["uniform_env_kwargs"],
        )
    except ValueError as error:
        raise SystemExit(str(error)) from error
    horizon, reward_fn, targets = task.horizon, task.reward_fn, task.targets
    gamma = cfg["gamma"] or 1 - 1 / horizon

    discriminator = None
    if cfg["goals"] in ("directed", "directed_prio"):
        d = cfg["discriminator"]
        discriminator = TargetDiscriminator(task.goal_dim, hidden=tuple(d["hidden"]), lr=d["lr"])
        proposer = DirectedHERProposer(
            discriminator,
            targets,
            eps=cfg["eps"],
            prio=cfg["goals"] == "directed_prio",
            discriminator_steps=d["steps"],
            seed=cfg["seed"],
        )
    elif cfg["goals"] == "l2":
        proposer = NearestAchievedGoalProposer(targets, seed=cfg["seed"])
    elif cfg["goals"] == "targets":
        proposer = TargetGoalProposer(targets, seed=cfg["seed"])
    else:
        try:
            proposer = task.uniform_proposer(cfg["goals"], cfg["seed"])
        except ValueError as error:
            raise SystemExit(f"goals={cfg['goals']}: {error}") from error

    def make_env(n: int, goal_proposer, workers: int = 1) -> TransformedEnv:
        base = task.make_base(n, cfg["seed"], workers)
        return TransformedEnv(base, ResetGoal(goal_proposer, reward_fn=reward_fn))

    env = make_env(cfg["n_envs"], proposer, cfg["workers"])  # evaluation envs run in this process
    obs_dim, goal_dim = task.obs_dim, task.goal_dim

    # -- actor, critic, loss: inputs normalised by running statistics shared by online and target nets ---------
    obs_norm = RunningNormalizer(obs_dim, clip=cfg["clip_obs"])
    goal_norm = RunningNormalizer(goal_dim, clip=cfg["clip_obs"])
    hidden = cfg["hidden"]
    activation = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}[cfg["activation"]]
    spec = env.action_spec_unbatched
    actor = HERActor(
        MLP(
            in_features=obs_dim + goal_dim, out_features=task.action_dim, num_cells=hidden, activation_class=activation
        ),
        [obs_norm, goal_norm],
        low=spec.space.low,
        high=spec.space.high,
    )
    critic = HERCritic(
        MLP(
            in_features=obs_dim + goal_dim + task.action_dim,
            out_features=1,
            num_cells=hidden,
            activation_class=activation,
        ),
        [obs_norm, goal_norm],
    )
    loss = HERDDPGLoss(
        actor,
        critic,
        target_clip=(-1 / (1 - gamma), 0.0),
        action_l2=cfg["action_l2"],
        delay_actor=True,
        delay_value=True,
    )
    loss.make_value_estimator(gamma=gamma)
    optim_actor = torch.optim.Adam(loss.actor_network_params.parameters(), lr=cfg["lr_actor"])
    optim_critic = torch.optim.Adam(loss.value_network_params.parameters(), lr=cfg["lr_critic"])
    target_update = ForeachSoftUpdate(loss, eps=cfg["polyak"])
    explore = TensorDictSequential(actor, HERExploration(noise_std=cfg["noise_std"], random_prob=cfg["random_prob"]))

    # -- replay buffer with hindsight relabelling ---------------------------------------------------------------
    sampler = HindsightSampler(strategy=cfg["relabel"]["strategy"], k=cfg["relabel"]["k"])
    buffer = TensorDictReplayBuffer(
        storage=IndexSelectStorage(cfg["buffer_size"]),
        sampler=sampler,
        transform=HindsightRelabel(sampler, reward_fn),
        batch_size=cfg["batch_size"],
    )

    # -- state: fresh, or restored from the checkpoint -----------------------------------------------------------
    ckpt_dir = out / "checkpoint"
    start_cycle, env_steps, n_updates, wall, initial_goals = 0, 0, 0, 0.0, []
    traj_offset = 0  # a new collector counts trajectory ids from 0 again: keep ids unique across resumes
    next_traj_id = 0
    if resume:
        state = torch.load(ckpt_dir / "state.pt", weights_only=False)
        loss.load_state_dict(state["loss"])
        optim_actor.load_state_dict(state["optim_actor"])
        optim_critic.load_state_dict(state["optim_critic"])
        obs_norm.load_state_dict(state["obs_norm"])
        goal_norm.load_state_dict(state["goal_norm"])
        proposer.load_state_dict(state["proposer"])
        buffer.loads(ckpt_dir / "buffer")
        torch.set_rng_state(state["torch_rng"])
        start_cycle, env_steps, n_updates, wall = state["cycle"], state["env_steps"], state["updates"], state["wall"]
        traj_offset = state["next_traj_id"]
        initial_goals = torch.load(out / "initial_goals.pt")[:start_cycle]
        rows = list(csv.DictReader((out / "metrics.csv").open()))
        rows = [r for r in rows if int(r["cycle"]) <= start_cycle]
        logger.info("resumed %s at cycle %d", out, start_cycle)
    else:
        rows = []
        if discriminator is not None and cfg["discriminator"]["pretrain_rollouts"] > 0:
            with torch.no_grad():  # pretraining on states of short random rollouts (thesis section 3.3)
                random_env = task.make_base(cfg["discriminator"]["pretrain_rollouts"], cfg["seed"])
                states = random_env.rollout(horizon // 3)["next", "achieved_goal"].reshape(-1, goal_dim)
            discriminator.pretrain(states, targets, steps=cfg["discriminator"]["pretrain_steps"])

    csv_path = write_csv_atomically(out / "metrics.csv", METRICS, rows)  # a resume keeps the checkpoint's rows
    wandb_logger = None
    if cfg["wandb"]:
        from torchrl.record.loggers import WandbLogger  # optional dependency: pip install 'dcg[wandb]'

        wandb_logger = WandbLogger(exp_name=out.name, offline=cfg["wandb_mode"] == "offline", save_dir=str(out))

    eval_goals = torch.cat(list(task.eval_goals.values()))
    eval_env = make_env(len(eval_goals), FixedGoalProposer(eval_goals))  # built once: hand sims take seconds to build

    def evaluate() -> dict:  # all goal sets in one batched rollout, then split
        _, reached = coverage(eval_env, actor, eval_goals, max_steps=horizon)
        parts = reached.split([len(g) for g in task.eval_goals.values()])
        return {
            f"coverage_{name}": part.float().mean().item() for name, part in zip(task.eval_goals, parts, strict=True)
        }

    def save_checkpoint(cycle: int) -> None:
        def write(folder: Path) -> None:
            buffer.dumps(folder / "buffer")
            torch.save(
                {
                    "loss": loss.state_dict(),
                    "optim_actor": optim_actor.state_dict(),
                    "optim_critic": optim_critic.state_dict(),
                    "obs_norm": obs_norm.state_dict(),
                    "goal_norm": goal_norm.state_dict(),
                    "proposer": proposer.state_dict(),
                    "torch_rng": torch.get_rng_state(),
                    "cycle": cycle,
                    "env_steps": env_steps,
                    "updates": n_updates,
                    "wall": wall,
                    "next_traj_id": next_traj_id,
                },
                folder / "state.pt",
            )

        # first: a resume reads only the checkpoint's cycles
        write_file_atomically(out / "initial_goals.pt", lambda path: torch.save(initial_goals, path))
        write_folder_atomically(ckpt_dir, write)

    # -- training loop ---------------------------------------------------------------------------------------------
    # reset_at_each_iter: every cycle's episodes start after proposer.observe saw the previous cycle, so Directed HER's
    # goals come from the previous iteration (Algorithm 4), not the one before
    frames = cfg["n_envs"] * horizon
    collector = Collector(
        env,
        explore,
        frames_per_batch=frames,
        total_frames=frames * (cfg["cycles"] - start_cycle),
        reset_at_each_iter=True,
        auto_register_policy_transforms=False,
    )
    if resume:  # building the collector reset the env (goals drawn) and drew random numbers: restore both again
        proposer.load_state_dict(state["proposer"])
        torch.set_rng_state(state["torch_rng"])
    bar = tqdm(total=cfg["cycles"], initial=start_cycle, disable=not cfg["progress"], desc=out.name)
    t0 = time.perf_counter() - wall
    metrics = {}
    for cycle, data in enumerate(collector, start=start_cycle):
        data["collector", "traj_ids"] += traj_offset
        next_traj_id = int(data["collector", "traj_ids"].max()) + 1
        initial_goals.append(data["desired_goal"][..., 0, :].reshape(-1, goal_dim).clone())
        proposer.observe(data)
        obs_norm.update(data["observation"])
        goal_norm.update(torch.cat([data["desired_goal"], data["next", "achieved_goal"]]))
        buffer.extend(data.reshape(-1))
        env_steps += data.numel()
        for _ in range(cfg["updates"]):
            batch = buffer.sample()
            losses = loss(batch)
            optim_actor.zero_grad()
            optim_critic.zero_grad()
            (losses["loss_actor"] + losses["loss_value"]).backward()  # the actor loss sees detached critic params
            optim_actor.step()
            optim_critic.step()
            n_updates += 1
            target_update.step()
        wall = time.perf_counter() - t0
        done_cycle = cycle + 1
        if done_cycle % cfg["eval_every"] == 0 or done_cycle == cfg["cycles"]:
            metrics = {
                "cycle": done_cycle,
                "env_steps": env_steps,
                "updates": n_updates,
                "wall_s": round(wall, 2),
                **evaluate(),
                "train_success": data["next", "success"].any(-2).float().mean().item(),
                "loss_actor": losses["loss_actor"].item(),
                "loss_critic": losses["loss_value"].item(),
                "disc_accuracy": (getattr(proposer, "last_fit", None) or {}).get("accuracy", ""),
                "relabelled": batch["relabelled"].float().mean().item(),
            }
            with csv_path.open("a", newline="") as f:
                csv.DictWriter(f, fieldnames=METRICS).writerow(metrics)
            if wandb_logger is not None:
                for k, v in metrics.items():
                    if isinstance(v, float):
                        wandb_logger.log_scalar(k, v, step=env_steps)
            bar.set_postfix({k[9:]: f"{v:.2f}" for k, v in metrics.items() if k.startswith("coverage_")})
        if done_cycle % cfg["checkpoint_every"] == 0 or done_cycle == cfg["cycles"]:
            save_checkpoint(done_cycle)
        bar.update(1)
    collector.shutdown()
    bar.close()
    return metrics


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    main(sys.argv[1:])
