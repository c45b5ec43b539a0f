"""Plots and a table from a sweep of recipes/her.py runs (thesis Figures 4.9, 4.10, 4.11).

    python recipes/plot_her.py root=results/her env=crossgrid out=docs/results [max_steps=60000]
    python recipes/plot_her.py root=results/her env=crossgrid out=docs/results/curricula methods=directed,mega,vds
    python recipes/plot_her.py root=results/fetch env=FetchReach-v4 out=results/fetch     # a goals=env run

Reads ``<root>/<env>_<method>_s<seed>/metrics.csv`` (only the ``methods=`` listed, in that order, when given; up to
``max_steps`` env steps; runs shorter than their method's longest are left out); writes ``<out>/<name>_coverage.png``
(whole-space, where measured, and target coverage: the mean over seeds, with its 95% confidence interval from 5 seeds
on and each seed's curve below 5) and ``<out>/<name>_table.md`` (env steps to 50% and 90% target coverage; from 5
seeds on mean ± 95% CI, below 5 each seed's value),
``<name>`` being the env's last path part (``HandReachThumbsUp-v0`` for ``dcg/HandReachThumbsUp-v0``), and prints
the table. For the grids also ``<out>/<env>_initial_goals.png``, the initial goals of one Directed HER run over time
(for hand runs: ``python -m dcg.analysis.hand_render --run <run dir>``); for the Shadow Hand ids
``<out>/<name>_curriculum.png``, how far each method's initial goals are from the training targets over the cycles
(mean and 95% CI over seeds of the per-cycle median distance to the nearest target; targets mixed in left out), and
``<out>/<name>_curriculum.md``, that distance at the first cycle and over the last K, with the training success
(the episodes' own initial goals reached) over the last K. ``last=K`` reports the final coverages, distances and
training success as each seed's mean over its last K evaluations (cycles).
"""

import sys
from pathlib import Path

import torch
from matplotlib.figure import Figure

from dcg.analysis.plotting import plot_curves, plot_goal_snapshots, summarise_seeds
from dcg.analysis.runs import complete_runs, coverage_table, curriculum_distance, curves, load_runs, run_table
from dcg.envs import LAYOUTS
from dcg.envs.gym import HAND_ENV_IDS
from dcg.envs.hand_targets import load_hand_targets
from dcg.harness.goal_methods import plot_order

ORDER = plot_order("her")  # the directed methods first: each method's colour in the figures


def curriculum_curves(root: Path, env: str, cycles: dict[str, int]) -> tuple[dict, str]:
    """Per method, each seed's :func:`dcg.analysis.runs.curriculum_distance` to the shipped training targets, per cycle.

    ``cycles[method]``: how many cycles to read (those of the runs the coverage is read from); runs with fewer are
    left out. The cube's distance is the rotation angle (its goals' quaternions), the thumbs-up's the Euclidean
    distance of the 15 fingertip coordinates (what each env compares with its threshold).
    """
    targets, distance, label = load_hand_targets(env)["train"], None, "distance to the nearest training target"
    if "Block" in env:
        from dcg.envs.hand import rotation_distance  # the robotics extra, which hand runs need anyway

        def distance(a, b):
            return torch.from_numpy(rotation_distance(a[..., 3:].numpy(), b[..., 3:].numpy())).float()

        label = "rotation to the nearest training target (rad)"
    out = {}
    for method, n in cycles.items():
        seeds = [torch.load(f, weights_only=True) for f in sorted(root.glob(f"{env}_{method}_s*/initial_goals.pt"))]
        rows = [curriculum_distance(goals[:n], targets, distance) for goals in seeds if len(goals) >= n]
        rows = [r for r in rows if not r.isnan().all()]  # HER Targets: every goal is a target
        if rows:
            out[method] = (torch.arange(1, n + 1, dtype=torch.float32), torch.stack(rows))
    return out, label


def curriculum_table(lines: dict, runs: dict, label: str, last: int) -> str:
    """Markdown: per method, the curriculum distance at the first cycle and over the last ``last``; training success.

    ``lines`` as :func:`curriculum_curves` returns them; ``runs[method]``: the runs, with their ``train_success``
    columns (the episodes' own initial goals reached). Each seed's value (its distance at the first cycle with goals
    of its own, its mean over the last ``last`` cycles), then mean ± 95% CI over the seeds from 5 seeds on, each
    seed's value below (:func:`dcg.analysis.plotting.summarise_seeds`).
    """

    def cell(values: torch.Tensor | None) -> str:
        if values is None or values.isnan().all():
            return "n/a"
        return summarise_seeds(values)

    def first_defined(d: torch.Tensor) -> torch.Tensor:  # the first cycle with goals of the curriculum's own
        return torch.stack([row[~row.isnan()][0] if (~row.isnan()).any() else row[0] for row in d])

    header = [
        "method",
        "seeds",
        f"{label}: first cycle",
        f"last {last} cycles",
        f"training success, last {last} cycles",
    ]
    out = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for method, seeds in runs.items():
        d = lines[method][1] if method in lines else None
        cells = [
            method,
            str(len(seeds)),
            cell(None if d is None else first_defined(d)),
            cell(None if d is None else d[:, -last:].nanmean(1)),
            cell(torch.stack([r["train_success"][-last:].mean() for r in seeds])),
        ]
        out.append("| " + " | ".join(cells) + " |")
    note = (
        "\n\nPer seed, its value; then mean ± 95% CI over the seeds (with fewer than 5 seeds: each seed's value, in "
        "seed order); n/a: no initial goal of the method's own choosing.\n"
    )
    return "\n".join(out) + note


def main(argv: list[str]) -> None:
    args = dict(arg.split("=", 1) for arg in argv)
    root, env = Path(args.get("root", "results/her")), args.get("env", "crossgrid")
    out = Path(args.get("out", "docs/results"))
    out.mkdir(parents=True, exist_ok=True)
    last = int(args.get("last", "1"))
    columns = ("cycle", "env_steps", "coverage_space", "coverage_target")
    if env in HAND_ENV_IDS:  # the curriculum table reports training success too
        columns += ("train_success",)
    runs = complete_runs(load_runs(root, env, columns, max_steps=float(args.get("max_steps", "inf")), order=ORDER))
    if "methods" in args:  # only these, in this order
        wanted = args["methods"].split(",")
        runs = {m: runs[m] for m in wanted if m in runs}
    if not runs:
        raise SystemExit(f"no runs found under {root} for env {env!r}")

    name = Path(env).name  # a gymnasium id "dcg/HandReachThumbsUp-v0" names files "HandReachThumbsUp-v0_*"
    keys = [
        k
        for k in ("coverage_space", "coverage_target")
        if not all(r[k].isnan().all() for v in runs.values() for r in v)
    ]
    fig = Figure(figsize=(5 * len(keys), 4))
    for ax, key in zip(fig.subplots(1, len(keys), squeeze=False)[0], keys, strict=True):
        label = {"coverage_space": "whole-space coverage", "coverage_target": "target coverage"}[key]
        plot_curves(curves(runs, key), ax, ylabel=label, title=env)
    fig.tight_layout()
    fig.savefig(out / f"{name}_coverage.png", dpi=120)

    table = coverage_table(runs, last=last)
    (out / f"{name}_table.md").write_text(table)
    print(table)
    (out / f"{name}_runs.md").write_text(run_table(runs, step="cycle", last=last))

    if env in HAND_ENV_IDS:  # how far the goals each curriculum chose are from the targets, cycle by cycle
        lines, label = curriculum_curves(root, env, {m: len(seeds[0]["env_steps"]) for m, seeds in runs.items()})
        if lines:
            fig = Figure(figsize=(5, 4))
            plot_curves(lines, fig.subplots(), xlabel="cycle", ylabel=label, title=f"{env}: initial goals", ylim=None)
            fig.tight_layout()
            fig.savefig(out / f"{name}_curriculum.png", dpi=120)
        text = curriculum_table(lines, runs, label, last)
        (out / f"{name}_curriculum.md").write_text(text)
        print(text)

    goals_file = next(iter(sorted(root.glob(f"{env}_directed_s*/initial_goals.pt"))), None)
    if goals_file is not None and env in LAYOUTS:  # hand runs: python -m dcg.analysis.hand_render --run <dir>
        goals = torch.load(goals_file, weights_only=True)
        picks = sorted({int(i) for i in torch.linspace(0, len(goals) - 1, 10).round().tolist()})
        fig = plot_goal_snapshots(env, goals, picks)
        fig.savefig(out / f"{env}_initial_goals.png", dpi=100)
    print(f"wrote {out}/{name}_coverage.png, {name}_table.md, {name}_runs.md")


if __name__ == "__main__":
    main(sys.argv[1:])
