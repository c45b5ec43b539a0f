"""Plots and a table from a sweep of recipes/goalgan.py runs (thesis Figures 4.2 to 4.7).

    python recipes/plot_goalgan.py root=results/goalgan env=crossgrid out=docs/results [panels=10]

Reads ``<root>/<env>_<method>_s<seed>/metrics.csv`` (runs shorter than their method's longest are left out) and
writes to ``out``: ``<env>_goalgan_coverage.png`` (whole-space and target coverage over iterations, mean and 95%
confidence interval over seeds), ``<env>_goalgan_table.md`` (iterations and env steps to 50% and 90% target coverage)
and, for the lowest seed of each curriculum, ``<env>_<method>_goals.png``: the goals trained on at ``panels``
iterations, coloured by label (too hard red, intermediate blue, mastered green). Every run folder also gets its own
``goal_development.png`` and ``curriculum.png``: per iteration, the share of goals of intermediate difficulty (GOID),
a histogram of the goals' success rates (10 bins) and the policy's standard deviation, read from the run's
``goals.pt`` (iterations logged without rates or scale are left out of those panels). Prints the table.
"""

import sys
from pathlib import Path

import torch
from matplotlib.figure import Figure

from dcg.analysis.plotting import plot_curves, plot_goal_snapshots
from dcg.analysis.runs import complete_runs, coverage_table, curves, load_runs
from dcg.proposers import INTERMEDIATE

# each method's colour in the figures; the registry's goalgan methods (dcg.harness.goal_methods), as a test checks
ORDER = ("goalgan", "directed_goalgan", "uniform_box", "uniform_feasible", "uniform", "targets")


def goal_development(env: str, history: list[dict], panels: int) -> Figure:
    """The labelled goals of ``panels`` iterations spread over the run (the first and the last included)."""
    picks = sorted({int(i) for i in torch.linspace(0, len(history) - 1, panels).round().tolist()})
    titles = [f"iteration {history[i]['iteration']}" for i in picks]
    return plot_goal_snapshots(
        env,
        [h["goals"] for h in history],
        picks,
        labels=titles,
        goal_labels=[h["labels"] for h in history],
    )


def curriculum_figure(history: list[dict]) -> Figure:
    """GOID share, success-rate histogram (iterations x 10 bins) and policy scale of one run, per iteration."""
    fig = Figure(figsize=(13, 3.5))
    ax_goid, ax_hist, ax_scale = fig.subplots(1, 3)
    iterations = [h["iteration"] for h in history]
    ax_goid.plot(iterations, [float((h["labels"] == INTERMEDIATE).float().mean()) for h in history])
    ax_goid.set(xlabel="iteration", ylabel="share of goals of intermediate difficulty", ylim=(0, 1))
    rated = [h for h in history if "rates" in h]
    if rated:
        hist = torch.stack(
            [torch.histc(h["rates"].float(), bins=10, min=0.0, max=1.0) / len(h["rates"]) for h in rated]
        )
        image = ax_hist.imshow(
            hist.T, origin="lower", aspect="auto", extent=(rated[0]["iteration"], rated[-1]["iteration"], 0, 1)
        )
        fig.colorbar(image, ax=ax_hist, label="share of goals")
    ax_hist.set(xlabel="iteration", ylabel="success rate of a goal")
    scaled = [h for h in history if "policy_scale" in h]
    if scaled:
        ax_scale.plot([h["iteration"] for h in scaled], torch.stack([h["policy_scale"] for h in scaled]).numpy())
    ax_scale.set(xlabel="iteration", ylabel="policy std (pre-tanh), per action")
    fig.tight_layout()
    return fig


def main(argv: list[str]) -> None:
    args = dict(arg.split("=", 1) for arg in argv)
    root, env = Path(args.get("root", "results/goalgan")), args.get("env", "crossgrid")
    out, panels = Path(args.get("out", "docs/results")), int(args.get("panels", "10"))
    out.mkdir(parents=True, exist_ok=True)
    columns = ("iteration", "env_steps", "coverage_space", "coverage_target")
    runs = complete_runs(load_runs(root, env, columns, order=ORDER))
    if not runs:
        raise SystemExit(f"no runs found under {root} for env {env!r}")

    fig = Figure(figsize=(10, 4))
    ax_space, ax_target = fig.subplots(1, 2)
    space, target = curves(runs, "coverage_space", x="iteration"), curves(runs, "coverage_target", x="iteration")
    plot_curves(space, ax_space, xlabel="iteration", ylabel="whole-space coverage", title=env)
    plot_curves(target, ax_target, xlabel="iteration", ylabel="target coverage", title=env)
    fig.tight_layout()
    fig.savefig(out / f"{env}_goalgan_coverage.png", dpi=120)

    table = coverage_table(runs, x=("iteration", "env_steps"))
    (out / f"{env}_goalgan_table.md").write_text(table)
    print(table)

    for method in ORDER[:2]:
        run_dirs = sorted(root.glob(f"{env}_{method}_s*/goals.pt"), key=lambda p: int(p.parent.name.rsplit("_s", 1)[1]))
        for i, path in enumerate(run_dirs):
            history = torch.load(path, weights_only=True)
            if not history:
                continue
            curriculum_figure(history).savefig(path.parent / "curriculum.png", dpi=90)
            fig = goal_development(env, history, panels)
            fig.savefig(path.parent / "goal_development.png", dpi=90)
            if i == 0:
                fig.savefig(out / f"{env}_{method}_goals.png", dpi=90)
    print(f"wrote {out}/{env}_goalgan_coverage.png, {env}_goalgan_table.md and the goal-development pictures")


if __name__ == "__main__":
    main(sys.argv[1:])
