"""Plots and a table from a sweep of recipes/her.py runs (thesis Figures 4.9, 4.10, 4.11).

    python recipes/plot_her.py root=results/her env=crossgrid out=docs/results [max_steps=60000]

Reads ``<root>/<env>_<method>_s<seed>/metrics.csv`` (up to ``max_steps`` env steps; runs shorter than their method's
longest are left out); writes ``<out>/<env>_coverage.png`` (whole-space and target
coverage, mean and 95% confidence interval over seeds), ``<out>/<env>_initial_goals.png`` (the initial goals of one
Directed HER run over time) and ``<out>/<env>_table.md`` (env steps to 50% and 90% target coverage), and prints the
table.
"""

import csv
import re
import sys
from collections import defaultdict
from pathlib import Path

import torch
from matplotlib.figure import Figure

from dcg.plotting import mean_ci, plot_curves, plot_goal_snapshots, steps_to_threshold

ORDER = ("directed", "directed_prio", "targets", "uniform", "l2")


def load_runs(root: Path, env: str, max_steps: float = float("inf")) -> dict[str, list[dict[str, torch.Tensor]]]:
    runs = defaultdict(list)
    for path in sorted(root.glob(f"{env}_*_s*/metrics.csv")):
        match = re.fullmatch(rf"{env}_(.+)_s(\d+)", path.parent.name)
        rows = [r for r in csv.DictReader(path.open()) if float(r["env_steps"]) <= max_steps]
        if match and rows:
            cols = {
                k: torch.tensor([float(r[k]) for r in rows]) for k in ("env_steps", "coverage_space", "coverage_target")
            }
            runs[match.group(1)].append(cols)
    return dict(sorted(runs.items(), key=lambda kv: ORDER.index(kv[0]) if kv[0] in ORDER else len(ORDER)))


def complete_runs(runs: dict) -> dict:
    """Per method, the runs as long as its longest one (runs still in progress are left out)."""
    return {
        m: [r for r in seeds if len(r["env_steps"]) == max(len(x["env_steps"]) for x in seeds)]
        for m, seeds in runs.items()
    }


def curves_of(runs: dict, key: str) -> dict[str, tuple[torch.Tensor, torch.Tensor]]:
    return {m: (seeds[0]["env_steps"], torch.stack([r[key] for r in seeds])) for m, seeds in runs.items()}


def main(argv: list[str]) -> None:
    args = dict(arg.split("=", 1) for arg in argv)
    root, env = Path(args.get("root", "results/her")), args.get("env", "crossgrid")
    out = Path(args.get("out", "docs/results"))
    out.mkdir(parents=True, exist_ok=True)
    runs = complete_runs(load_runs(root, env, float(args.get("max_steps", "inf"))))
    if not runs:
        raise SystemExit(f"no runs found under {root} for env {env!r}")

    fig = Figure(figsize=(10, 4))
    ax_space, ax_target = fig.subplots(1, 2)
    plot_curves(curves_of(runs, "coverage_space"), ax_space, ylabel="whole-space coverage", title=env)
    plot_curves(curves_of(runs, "coverage_target"), ax_target, ylabel="target coverage", title=env)
    fig.tight_layout()
    fig.savefig(out / f"{env}_coverage.png", dpi=120)

    lines = [
        "| method | seeds | env steps to 50% target coverage | reached | env steps to 90% | reached "
        "| final target coverage | final whole-space coverage |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for method, seeds in runs.items():
        cells = []
        for threshold in (0.5, 0.9):
            steps = torch.tensor([steps_to_threshold(r["env_steps"], r["coverage_target"], threshold) for r in seeds])
            reached = int((~torch.isnan(steps)).sum())
            mean, half = mean_ci(steps)
            text = "never" if reached == 0 else f"{mean:,.0f} ± {half:,.0f}" if reached > 1 else f"{mean:,.0f}"
            cells += [text, f"{reached}/{len(seeds)}"]
        for key in ("coverage_target", "coverage_space"):
            final = torch.stack([r[key][-1] for r in seeds])
            mean, half = mean_ci(final)
            cells.append("n/a" if torch.isnan(mean) else f"{mean:.2f} ± {half:.2f}")
        lines.append(f"| {method} | {len(seeds)} | " + " | ".join(cells) + " |")
    last = int(next(iter(runs.values()))[0]["env_steps"][-1])
    table = "\n".join(lines) + (
        f"\n\nEnv steps: mean ± 95% CI over the seeds that reached the threshold; final coverage: at {last:,} env "
        "steps, mean ± 95% CI over all seeds.\n"
    )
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
