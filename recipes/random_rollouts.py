"""Random-action rollouts on CrossGrid and MazeGrid, pictures of the layouts with trajectories.

Run with ``make rollouts`` (or ``python recipes/random_rollouts.py --out results/rollouts``). Writes one PNG per
layout and prints, per layout, the env steps per second, the feasible area and the fraction of episodes whose random
goal was reached.
"""

import argparse
import time
from pathlib import Path

import torch

from dcg.analysis.plotting import save_layout_png
from dcg.envs import CrossGrid, MazeGrid

parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("--out", default="results/demo", help="output folder")
parser.add_argument("--envs", type=int, default=256, help="number of envs per layout")
parser.add_argument("--seed", type=int, default=0)
args = parser.parse_args()

torch.manual_seed(args.seed)
rows = []
for env_cls in (CrossGrid, MazeGrid):
    env = env_cls(batch_size=args.envs, seed=args.seed)
    start = time.perf_counter()
    with torch.no_grad():
        rollout = env.rollout(env.horizon, break_when_any_done=False)
    elapsed = time.perf_counter() - start
    positions = rollout["next", "achieved_goal"]
    reached = rollout["next", "success"].any(1).float().mean().item()
    feasible = env.layout.is_feasible(positions).all().item()
    png = save_layout_png(env.layout, Path(args.out) / f"{env.layout.name}_random.png", paths=positions[:32])
    rows.append((env.layout.name, rollout.numel() / elapsed, env.layout.area_fraction(), reached, feasible, png))

print(f"{'layout':<10} {'steps/s':>10} {'free area':>10} {'goal reached':>13} {'all feasible':>13}  picture")
for name, sps, area, reached, feasible, png in rows:
    print(f"{name:<10} {sps:>10.0f} {area:>10.3f} {reached:>13.1%} {feasible!s:>13}  {png}")
