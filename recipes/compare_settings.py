"""Compare one method run under two or more settings, seed by seed: which setting covers the target sooner?

    python recipes/compare_settings.py env=mazegrid method=goalgan iterations=30 \
        "ref 300x64=results/goalgan/gan300x64" "thesis 3000x32=results/goalgan/gan3000x32" \
        out=docs/results/gan_training_length/mazegrid_gan_iterations

Each ``LABEL=ROOT`` argument names a setting and the sweep folder holding its runs
(``ROOT/<env>_<method>_s<seed>/metrics.csv``). Only runs that reached ``iterations`` (the recipe's ``cycles`` for
HER runs) count, cut there, so every setting is compared over the same budget; a GoalGAN run stopped on a plateau
(``stop_on_plateau``) counts with its last evaluation carried to its configured length
(:func:`dcg.harness.stopping.carry_past_stop`), the carried rows left out of its mean GOID share. Per setting and seed:
the area under the target-coverage curve over iterations (its mean height), the final target coverage, the first
iteration at which target coverage reaches 0.5, and, for GoalGAN runs, the mean share of goals of intermediate
difficulty (GOID).
Then the first setting against each other by a two-sided Welch t-test over seeds
(:func:`dcg.analysis.runs.compare_seeds`, claim "equal": "contradicted" means the settings differ at p < 0.05). Writes
``out.md`` (the tables) and ``out.png`` (target coverage per setting, each seed's curve below 5 seeds).
"""

import csv
import sys
from pathlib import Path

import torch
from matplotlib.figure import Figure

from dcg.analysis.plotting import plot_curves, steps_to_threshold
from dcg.analysis.runs import area_under_curve, compare_seeds, final_value
from dcg.harness.config import ConfigError, run_main
from dcg.harness.stopping import carry_past_stop


def load_setting(root: Path, env: str, method: str, length: int) -> dict[int, dict[str, torch.Tensor]]:
    """Per seed, the columns of each complete run of ``method`` under ``root``, cut at ``length`` iterations."""
    runs = {}
    for path in sorted(root.glob(f"{env}_{method}_s*/metrics.csv")):
        seed = path.parent.name.rsplit("_s", 1)[1]
        measured = list(csv.DictReader(path.open()))
        carried = [r | {"intermediate": ""} for r in carry_past_stop(measured, path.parent)[len(measured) :]]
        rows = measured + carried
        x_key = "iteration" if rows and "iteration" in rows[0] else "cycle"
        rows = [r for r in rows if int(r[x_key]) <= length]
        if not seed.isdigit() or not rows or int(rows[-1][x_key]) < length:
            continue
        columns = {"x": x_key, "target": "coverage_target", "goid": "intermediate"}
        runs[int(seed)] = {
            name: torch.tensor([float(r[key] or "nan") for r in rows])
            for name, key in columns.items()
            if key in rows[0]
        }
    return runs


def summary(run: dict[str, torch.Tensor]) -> dict[str, float]:
    """A run's area under the target-coverage curve, final coverage, first iteration at 0.5 and mean GOID share."""
    x, y = run["x"], run["target"]
    out = {
        "area": area_under_curve(x, y),
        "final": final_value(y),
        "first_at_half": steps_to_threshold(x, y, 0.5),
    }
    if "goid" in run:
        out["goid"] = float(run["goid"].nanmean())
    return out


def main(argv: list[str]) -> None:
    options, settings = {"env": None, "method": None, "iterations": None, "out": None}, {}
    for arg in argv:
        key, eq, value = arg.partition("=")
        if not eq:
            raise ConfigError(f"arguments are key=value or LABEL=ROOT, got {arg!r}")
        if key in options:
            options[key] = value
        elif Path(value).is_dir():
            settings[key] = Path(value)
        else:
            raise ConfigError(f"{key}={value}: expected a setting LABEL=ROOT with ROOT an existing folder")
    missing = [k for k, v in options.items() if v is None]
    if missing:
        raise ConfigError(f"missing {', '.join(f'{k}=' for k in missing)} (see the docstring)")
    if not options["iterations"].isdigit() or int(options["iterations"]) < 1:
        raise ConfigError(f"iterations={options['iterations']}: expected an int >= 1")
    if len(settings) < 2:
        raise ConfigError(f"give at least two settings LABEL=ROOT, got {len(settings)}")
    env, method, length = options["env"], options["method"], int(options["iterations"])
    runs = {label: load_setting(root, env, method, length) for label, root in settings.items()}
    for label, seeds in runs.items():
        if len(seeds) < 2:
            raise ConfigError(
                f"setting {label!r} has {len(seeds)} run(s) of {method} on {env} with {length} iterations"
            )

    lines = [f"{method} on {env}, {length} iterations; per seed: area under the target-coverage curve / final", ""]
    lines += [
        "| setting | seeds | area | final | first iteration at 0.5 | mean GOID share |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    summaries = {label: {seed: summary(run) for seed, run in seeds.items()} for label, seeds in runs.items()}
    for label, per_seed in summaries.items():
        cells = [
            " ".join(
                f"s{s}:{v[key]:.2f}" if key != "first_at_half" else f"s{s}:{v[key]:.0f}" for s, v in per_seed.items()
            )
            for key in ("area", "final", "first_at_half")
        ]
        goid = " ".join(f"s{s}:{v['goid']:.2f}" for s, v in per_seed.items() if "goid" in v) or "-"
        lines.append(f"| {label} | {len(per_seed)} | {cells[0]} | {cells[1]} | {cells[2]} | {goid} |")
    lines += [
        "",
        "| against | on | mean (first) | mean (other) | Welch p | verdict (claim: equal) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    first, *others = summaries
    for label in others:
        for key in ("area", "final"):
            a = [v[key] for v in summaries[first].values()]
            b = [v[key] for v in summaries[label].values()]
            c = compare_seeds(a, b, claim="equal")
            lines.append(
                f"| {first} vs {label} | {key} | {c.mean_a:.2f} ± {c.ci_a:.2f} | {c.mean_b:.2f} ± {c.ci_b:.2f} | "
                f"{c.p:.3f} | {c.verdict} |"
            )
    text = "\n".join(lines) + "\n"
    out = Path(options["out"])
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".md").write_text(text)
    figure = Figure(figsize=(6, 4))
    ax = figure.subplots()
    plot_curves(
        {
            label: (next(iter(s.values()))["x"], torch.stack([r["target"] for r in s.values()]))
            for label, s in runs.items()
        },
        ax,
        xlabel="iteration",
        ylabel="target coverage",
        title=f"{method} on {env}",
    )
    ax.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(out.with_suffix(".png"), dpi=120)
    print(text)


if __name__ == "__main__":
    run_main(main, sys.argv[1:])
