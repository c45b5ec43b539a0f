"""A stock TorchRL loop with dcg's goal layer: DDPG + hindsight relabelling on CrossGrid, in a short run.

Collector -> TransformedEnv(CrossGrid, ResetGoal(uniform proposer)) -> HindsightReplayBuffer(future, k=4,
goal_input="policy_input") -> DDPGLoss. Nothing here is specific to dcg except the three goal pieces;
the full Directed HER recipe builds on the same skeleton.

    python recipes/her_minimal.py                # 20 cycles of 8 episodes: 24,000 env steps, 800 updates
    python recipes/her_minimal.py --cycles 3     # a smoke run

What it shows is the plumbing, not learning: 24,000 env steps are too few for a policy to reach uniform goals of
CrossGrid (``recipes/her.py`` with ``recipes/configs/her_grid.yaml`` covers 0.25-0.45 of the space after 45,000,
``tests/recipes/test_her_learning.py``), so the share of episodes reaching their own goal stays at chance level
(the goals that happen to lie near the start). Each cycle's line shows what hindsight relabelling does to the data
the critic learns from: ``relabelled``, the share of sampled transitions given a hindsight goal (about
``k / (k + 1) = 0.8``), and ``rewarded``, the share of sampled transitions whose goal is reached (reward ``0``),
which relabelling lifts far above the episodes' own success rate. The script prints the two means over the run at
the end.
"""

import argparse
import logging
import sys

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage
from torchrl.envs import CatTensors, Compose, TransformedEnv
from torchrl.modules import MLP, AdditiveGaussianModule, TanhModule, ValueOperator
from torchrl.objectives import DDPGLoss, SoftUpdate

from dcg.buffers import HindsightReplayBuffer
from dcg.envs import CROSSGRID, CrossGrid
from dcg.proposers import UniformGoalProposer
from dcg.reward import GoalReward
from dcg.transforms import ResetGoal

parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("--envs", type=int, default=8)
parser.add_argument("--horizon", type=int, default=150)
parser.add_argument("--cycles", type=int, default=20, help="collect one batch of episodes, then update")
parser.add_argument("--updates", type=int, default=40, help="gradient updates per cycle")
parser.add_argument("--batch", type=int, default=256)
parser.add_argument("--seed", type=int, default=0)
args = parser.parse_args()
logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stdout)
logger = logging.getLogger("her_minimal")
torch.manual_seed(args.seed)

# -- env: every episode's goal comes from a proposer, written at (partial) reset by ResetGoal ----------------------
policy_input = CatTensors(["observation", "desired_goal"], "policy_input", del_keys=False, sort=False)
env = TransformedEnv(
    CrossGrid(batch_size=args.envs, horizon=args.horizon, seed=args.seed),
    Compose(
        ResetGoal(UniformGoalProposer(-1.0, 1.0, goal_dim=2, feasible=CROSSGRID.is_feasible, seed=args.seed)),
        policy_input.clone(),
    ),
)

# -- actor and critic ----------------------------------------------------------------------------------------------
actor = TensorDictSequential(
    TensorDictModule(MLP(out_features=2, num_cells=[64, 64]), in_keys=["policy_input"], out_keys=["param"]),
    TanhModule(in_keys=["param"], out_keys=["action"], spec=env.action_spec_unbatched),
)
critic = ValueOperator(MLP(out_features=1, num_cells=[64, 64]), in_keys=["policy_input", "action"])
explore = TensorDictSequential(actor, AdditiveGaussianModule(spec=env.action_spec, sigma_init=0.2, sigma_end=0.2))
with torch.no_grad():
    actor(env.fake_tensordict()), critic(actor(env.fake_tensordict()))  # initialise lazy layers

loss = DDPGLoss(actor_network=actor, value_network=critic, delay_actor=True, delay_value=True)
loss.make_value_estimator(gamma=1 - 1 / args.horizon)
target_update = SoftUpdate(loss, eps=0.95)
optim_actor = torch.optim.Adam(loss.actor_network_params.parameters(), lr=1e-3)
optim_critic = torch.optim.Adam(loss.value_network_params.parameters(), lr=1e-3)

# -- buffer: hindsight goals from the same trajectory; policy_input and ("next", "policy_input") are made from the
# relabelled goal, after the relabelling -----------------------------------------------------------------------------
buffer = HindsightReplayBuffer(
    LazyTensorStorage(100_000),
    GoalReward(0.02),
    strategy="future",
    k=4,
    goal_input="policy_input",
    batch_size=args.batch,
)

collector = Collector(
    env,
    explore,
    frames_per_batch=args.envs * args.horizon,
    total_frames=args.cycles * args.envs * args.horizon,
    auto_register_policy_transforms=True,
)
own, rewarded = [], []
for cycle, data in enumerate(collector):
    buffer.extend(data.exclude("policy_input", ("next", "policy_input")).reshape(-1))
    for _ in range(args.updates):
        batch = buffer.sample()
        losses = loss(batch)
        optim_actor.zero_grad()
        optim_critic.zero_grad()
        (losses["loss_actor"] + losses["loss_value"]).backward()  # the actor loss sees detached critic params
        optim_actor.step()
        optim_critic.step()
        target_update.step()
    success = data["next", "success"].any(-2).float().mean().item()
    reached = (batch["next", "reward"] == 0).float().mean().item()  # the sampled goals reached, hindsight ones included
    own.append(success)
    rewarded.append(reached)
    logger.info(
        "cycle %3d  episodes reaching their own goal %6.1f%%  sampled transitions: relabelled %.2f, rewarded %.2f  "
        "critic loss %.4f",
        cycle,
        100 * success,
        batch["relabelled"].float().mean().item(),
        reached,
        losses["loss_value"].item(),
    )
collector.shutdown()
logger.info(
    "over the run: %.1f%% of the episodes reached their own goal, %.1f%% of the sampled transitions were rewarded "
    "(hindsight goals). Learning to reach CrossGrid's goals takes far longer: recipes/her.py "
    "config=recipes/configs/her_grid.yaml goals=uniform_feasible.",
    100 * sum(own) / len(own),
    100 * sum(rewarded) / len(rewarded),
)
