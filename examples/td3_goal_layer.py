"""TorchRL's own TD3 (``TD3Loss``, an actor ending in ``TanhModule``, ``ValueOperator``, ``AdditiveGaussianModule``,
``SoftUpdate``, ``Collector``) trained through dcg's goal layer: ``ResetGoal`` with the Directed HER proposer chooses
every episode's goal, a ``HindsightReplayBuffer`` relabels the samples.

    python examples/td3_goal_layer.py --env crossgrid        # whole-space coverage of 100 evaluation goals
    python examples/td3_goal_layer.py --env FetchReach-v4    # success on 50 goals FetchReach draws itself
"""

import argparse
import dataclasses
import json
import time
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage
from torchrl.envs import TransformedEnv
from torchrl.modules import MLP, AdditiveGaussianModule, TanhModule, ValueOperator
from torchrl.objectives import SoftUpdate, TD3Loss

from dcg.buffers import HindsightReplayBuffer
from dcg.evaluation import coverage
from dcg.harness.tasks import make_task
from dcg.modules import TargetDiscriminator
from dcg.proposers import DirectedHERProposer, FixedGoalProposer
from dcg.transforms import ResetGoal

KEYS = ["observation", "desired_goal"]  # two in_keys: no CatTensors; the loss reads the same keys under "next"


@dataclasses.dataclass
class Config:
    env: str = "crossgrid"  # "crossgrid" or a gymnasium GoalEnv id such as "FetchReach-v4"
    seed: int = 0
    env_steps: int = 0  # 0: the env's preset (below)
    n_envs: int = 0  # episodes per collection cycle
    updates: int = 0  # gradient updates per cycle
    batch_size: int = 256
    hidden: int = 64  # two hidden layers of this width, tanh
    lr: float = 1e-3
    gamma: float = 0.98
    noise: float = 0.2  # exploration: Gaussian action noise
    policy_delay: int = 2  # actor and target updates every policy_delay critic updates
    tau: float = 0.005  # SoftUpdate: target <- (1 - tau) target + tau online, after every actor update
    eval_every: int = 0  # cycles between evaluations
    out: str = ""  # optional folder for metrics.json


PRESETS = {  # for the entries left at 0
    "crossgrid": dict(env_steps=19_500, n_envs=10, updates=500, eval_every=1),  # 13 cycles of 10 x 150 steps
    "FetchReach-v4": dict(env_steps=10_000, n_envs=2, updates=40, eval_every=10),  # 100 cycles of 2 x 50 steps
}


box = lambda low, high: torch.stack([(high + low) / 2, (high - low) / 2])  # [loc, scale]
spread = lambda x: torch.stack([x.mean(0), x.std(0).clamp_min(0.01)])


class GoalNet(torch.nn.Module):
    """An MLP on (observation, goal[, action]); observation and goal scaled by fixed ``[loc, scale]`` and clipped."""

    def __init__(self, norms: tuple[torch.Tensor, torch.Tensor], out: int, hidden: list[int]) -> None:
        super().__init__()
        self.register_buffer("obs_norm", norms[0])
        self.register_buffer("goal_norm", norms[1])
        self.mlp = MLP(out_features=out, num_cells=hidden, activation_class=torch.nn.Tanh)

    def forward(self, obs: torch.Tensor, goal: torch.Tensor, *action: torch.Tensor) -> torch.Tensor:
        obs = ((obs - self.obs_norm[0]) / self.obs_norm[1]).clamp(-5, 5)
        goal = ((goal - self.goal_norm[0]) / self.goal_norm[1]).clamp(-5, 5)
        return self.mlp(torch.cat([obs, goal, *action], -1))


def main(cfg: Config) -> dict:
    preset = PRESETS.get(cfg.env, PRESETS["FetchReach-v4"])  # other GoalEnv ids: FetchReach's settings
    cfg = dataclasses.replace(cfg, **{k: v for k, v in preset.items() if not getattr(cfg, k)})
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(1)  # small networks: one thread is the fastest, above all on a shared CPU
    task = make_task(cfg.env, seed=cfg.seed, targets_from_env=cfg.env != "crossgrid")
    goals = task.eval_goals["space" if "space" in task.eval_goals else "target"]

    # -- the goal layer: Directed HER proposes each episode's goal at reset (discriminator pretrained on random steps)
    base = task.make_base(cfg.n_envs, cfg.seed)
    if task.layout is not None:  # the grids' bounded specs: positions ~1 beside velocities ~0.01
        space = base.observation_spec["observation"].space
        norms = box(space.low[0], space.high[0]), box(task.low, task.high)
    else:  # the spread of a random rollout's observations and of the goals the env draws itself
        norms = spread(base.rollout(task.horizon)["observation"].reshape(-1, task.obs_dim)), spread(task.targets)
    proposer = DirectedHERProposer(TargetDiscriminator(task.goal_dim), task.targets, seed=cfg.seed)
    proposer.pretrain(base.rollout(task.horizon // 3)["next", "achieved_goal"].reshape(-1, task.goal_dim))
    env = TransformedEnv(base, ResetGoal(proposer))
    eval_env = TransformedEnv(task.make_base(len(goals), cfg.seed + 1), ResetGoal(FixedGoalProposer(goals)))

    # -- stock TorchRL TD3 --------------------------------------------------------------------------------------------
    actor = TensorDictSequential(
        TensorDictModule(GoalNet(norms, task.action_dim, [cfg.hidden] * 2), in_keys=KEYS, out_keys=["param"]),
        TanhModule(in_keys=["param"], out_keys=["action"], spec=env.action_spec_unbatched),
    )
    qvalue = ValueOperator(GoalNet(norms, 1, [cfg.hidden] * 2), in_keys=[*KEYS, "action"])
    qvalue(actor(env.fake_tensordict()))  # initialise the lazy layers
    noise = AdditiveGaussianModule(env.action_spec, sigma_init=cfg.noise, sigma_end=cfg.noise)
    loss = TD3Loss(actor, qvalue, action_spec=env.action_spec_unbatched, num_qvalue_nets=2)
    loss.make_value_estimator(gamma=cfg.gamma)
    target_update = SoftUpdate(loss, tau=cfg.tau)
    optim_actor = torch.optim.Adam(loss.actor_network_params.parameters(), lr=cfg.lr)
    optim_critic = torch.optim.Adam(loss.qvalue_network_params.parameters(), lr=cfg.lr)
    buffer = HindsightReplayBuffer(LazyTensorStorage(cfg.env_steps), task.reward_fn, k=4, batch_size=cfg.batch_size)
    frames = cfg.n_envs * task.horizon
    collector = Collector(
        env,
        TensorDictSequential(actor, noise),  # exploration: the actor plus Gaussian noise
        frames_per_batch=frames,
        total_frames=cfg.env_steps // frames * frames,
        init_random_frames=frames,  # the first cycle acts at random
        auto_register_policy_transforms=True,
        postproc=proposer.as_postproc(),  # the curriculum sees every batch before it is yielded
    )
    start, steps, score = time.perf_counter(), [0], [coverage(eval_env, actor, goals)[0]]
    for cycle, data in enumerate(collector, 1):
        buffer.extend(data.reshape(-1))
        for update in range(cfg.updates):
            losses = loss(buffer.sample())
            delayed = update % cfg.policy_delay == 0  # the actor loss reads detached critic parameters
            loss.zero_grad()
            (losses["loss_qvalue"] + losses["loss_actor"] * delayed).backward()
            optim_critic.step()
            if delayed:
                optim_actor.step()
                target_update.step()
        if cycle % cfg.eval_every == 0:
            steps.append(cycle * frames)
            score.append(coverage(eval_env, actor, goals)[0])  # CrossGrid's whole-space coverage; a GoalEnv's success
            print(f"env steps {steps[-1]:6d}  evaluation {score[-1]:.2f}  critic {losses['loss_qvalue'].item():.3f}")
    collector.shutdown()
    result = dict(env=cfg.env, env_steps=steps, score=score, wall_s=time.perf_counter() - start, config=vars(cfg))
    if cfg.out:
        Path(cfg.out).mkdir(parents=True, exist_ok=True)
        (Path(cfg.out) / "metrics.json").write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for f in dataclasses.fields(Config):
        parser.add_argument(f"--{f.name.replace('_', '-')}", type=f.type)
    main(Config(**{k: v for k, v in vars(parser.parse_args()).items() if v is not None}))
