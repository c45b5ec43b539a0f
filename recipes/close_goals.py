"""Close-by goals for the HER-versus-PPO check (thesis Figure 4.8): states reached by short random rollouts.

    python recipes/close_goals.py env=dcg/HandReachThumbsUp-v0 steps=10 n=25 out=results/close_goals/reach.pt
    python recipes/her.py config=recipes/configs/her_hand_reach.yaml goals=targets \
        targets_file=results/close_goals/reach.pt out=results/close_goals/her_s0

Runs ``n`` episodes of ``steps`` random actions from the start state of a gymnasium GoalEnv (in one
``GoalEnvBatch``) and saves their final achieved goals as a targets file, ``{"train": goals, "validation": goals}``:
training on them with ``goals=targets`` and evaluating coverage of the same goals measures how fast a learner masters
goals close to the start. Prints how far the goals are from the start's achieved goal and what fraction of them the
start state already reaches.
"""

import sys
from pathlib import Path

import torch

from dcg.envs import GoalEnvBatch
from dcg.reward import GoalEnvReward


def main(argv: list[str]) -> Path:
    args = dict(arg.split("=", 1) for arg in argv)
    env_id = args.get("env", "dcg/HandReachThumbsUp-v0")
    steps, n, seed = int(args.get("steps", "10")), int(args.get("n", "25")), int(args.get("seed", "0"))
    out = Path(args.get("out", "results/close_goals/goals.pt"))
    torch.manual_seed(seed)
    env = GoalEnvBatch(env_id, n, seed=seed)
    with torch.no_grad():
        rollout = env.rollout(steps, break_when_any_done=False)
    start, goals = rollout["achieved_goal"][:, 0], rollout["next", "achieved_goal"][:, -1].contiguous()
    reward_fn = GoalEnvReward(env.sims[0])
    already = reward_fn.success(start, goals).float().mean().item()
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"train": goals, "validation": goals}, out)
    distance = (goals - start).norm(dim=-1)
    print(
        f"{out}: {n} goals after {steps} random steps of {env_id}; distance from the start {distance.min():.3f} "
        f"to {distance.max():.3f} (mean {distance.mean():.3f}); reached at the start: {already:.0%}"
    )
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
