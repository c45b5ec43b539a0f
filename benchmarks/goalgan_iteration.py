"""Where a GoalGAN iteration's time goes: collection, PPO, GAN (and discriminator) training, evaluation.

    python benchmarks/goalgan_iteration.py                       # thesis defaults, 2 iterations per method
    python benchmarks/goalgan_iteration.py --iterations 3 gan.iterations=500 minibatches=8   # the results budget

Runs ``recipes/goalgan.py`` for each method (GoalGAN, Directed GoalGAN, uniform goals) on CrossGrid for a few
iterations in a temporary folder, with any extra ``key=value`` overrides, and prints a markdown table of the mean
seconds per iteration spent in each phase, as the recipe records them in ``metrics.csv``: ``collect`` (the
``Collector``: policy + env stepping of ``trials`` batches of ``goals_per_iteration`` episodes), ``ppo`` (GAE and
the PPO epochs of every batch, the normalisers), ``gan`` (``proposer.observe``: labelling, GAN training, the goal
buffer, the discriminator fit for Directed GoalGAN, building the next goal set) and ``eval`` (coverage of the 150
evaluation goals). One thread, as the recipe runs.
"""

import argparse
import csv
import tempfile
from pathlib import Path

from recipe_files import load_recipe  # benchmarks/ is on sys.path when this file is run as a script

PHASES = ("collect", "ppo", "gan", "eval")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--methods", default="goalgan,directed_goalgan,uniform_box")
    parser.add_argument("--env", default="crossgrid")
    parser.add_argument("overrides", nargs="*", help="key=value overrides of recipes/configs/goalgan.yaml")
    args = parser.parse_args()
    recipe = load_recipe("goalgan")
    print(f"recipes/goalgan.py env={args.env} iterations={args.iterations} {' '.join(args.overrides)}")
    print("\n| method | s / iteration | " + " | ".join(f"{p} s (share)" for p in PHASES) + " |")
    print("|" + " --- |" * (2 + len(PHASES)))
    with tempfile.TemporaryDirectory() as tmp:
        for method in args.methods.split(","):
            out = Path(tmp) / method
            recipe.main(
                [
                    f"method={method}",
                    f"env={args.env}",
                    f"iterations={args.iterations}",
                    "eval_every=1",
                    "progress=false",
                    f"out={out}",
                    *args.overrides,
                ]
            )
            rows = list(csv.DictReader((out / "metrics.csv").open()))
            mean = {p: sum(float(r[f"time_{p}"]) for r in rows) / len(rows) for p in PHASES}
            total = sum(mean.values())
            cells = [f"{mean[p]:.2f} ({mean[p] / total:.0%})" for p in PHASES]
            print(f"| {method} | {total:.2f} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
