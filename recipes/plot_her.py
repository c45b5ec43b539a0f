"""Plots and a table from a sweep of recipes/her.py runs (thesis Figures 4.9, 4.10, 4.11).

    python recipes/plot_her.py root=results/her env=crossgrid out=docs/results [max_steps=60000]

Reads ``<root>/<env>_<method>_s<seed>/metrics.csv`` (up to ``max_steps`` env steps; runs shorter than their method's
longest are left out); writes ``<out>/<env>_coverage.png`` (whole-space and target
coverage, mean and 95% confidence interval over seeds), ``<out>/<env>_initial_goals.png`` (the initial goals of one
Directed HER run over time) and ``<out>/<env>_table.md`` (env steps to 50% and 90% target coverage), and prints the
table.
"""

import sys
from pathlib import Path

import torch
from matplotlib.figure import Figure

from dcg.plotting import plot_curves, plot_goal_snapshots
from dcg.runs import complete_runs, coverage_table, curves, load_runs

ORDER = ("directed", "directed_prio", "targets", "uniform", "l2")


def main(argv: list[str]) -> None:
    args = dict(arg.split("=", 1) for arg in argv)
    root, env = Path(args.get("root", "results/her")), args.get("env", "crossgrid")
    out = Path(args.get("out", "docs/results"))
    out.mkdir(parents=True, exist_ok=True)
    runs = complete_runs(load_runs(root, env, max_steps=float(args.get("max_steps", "inf")), order=ORDER))
    if not runs:
        raise SystemExit(f"no runs found under {root} for env {env!r}")

    fig = Figure(figsize=(10, 4))
    ax_space, ax_target = fig.subplots(1, 2)
    plot_curves(curves(runs, "coverage_space"), ax_space, ylabel="whole-space coverage", title=env)
    plot_curves(curves(runs, "coverage_target"), ax_target, ylabel="target coverage", title=env)
    fig.tight_layout()
    fig.savefig(out / f"{env}_coverage.png", dpi=120)

    table = coverage_table(runs)
    (out / f"{env}_table.md").write_text(table)
    print(table)

    goals_file = next(iter(sorted(root.glob(f"{env}_directed_s*/initial_goals.pt"))), None)
    if goals_file is not None:
        goals = torch.load(goals_file)
        picks = sorted({int(i) for i in torch.linspace(0, len(goals) - 1, 10).round().tolist()})
        fig = plot_goal_snapshots(env, goals, picks)
        fig.savefig(out / f"{env}_initial_goals.png", dpi=100)
    print(f"wrote {out}/{env}_coverage.png, {env}_table.md" + (", initial goals" if goals_file else ""))


if __name__ == "__main__":
    main(sys.argv[1:])
