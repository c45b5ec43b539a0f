"""The verdict tables of docs/results.md: each thesis claim, tested over seeds.

    python recipes/verdicts.py claims=confirm                                      # the confirmatory study
    python recipes/verdicts.py claims=goalgan goalgan=docs/results/runs/goalgan    # the GoalGAN rows
    python recipes/verdicts.py claims=hand hand=docs/results/runs/her_hand         # the cube rows
    python recipes/verdicts.py claims=hand hand=docs/results/runs/her_hand200 max_steps=125000   # 100 thumbs-up cycles
    python recipes/verdicts.py claims=curricula her=docs/results/runs/her          # MEGA, OMEGA, VDS, CURROT
    python recipes/verdicts.py her=results/her goalgan=results/goalgan out=verdicts.md   # also written to a file

docs/results.md and the pages of docs/studies/ embed the output of such commands between
``<!-- generated: <command> -->`` and ``<!-- end generated -->``, and ``tests/test_docs_tables.py`` checks that
each block equals its command's output.

``claims=thesis`` (the default) tests the thesis's grid claims (the CrossGrid HER claim and the GoalGAN claims
against a uniform baseline also against ``uniform_feasible``, dcg's stronger one); ``claims=goalgan`` only the
GoalGAN claims; ``claims=curricula`` tests Directed HER against MEGA,
OMEGA, VDS and CURROT (``recipes/her.py goals=...``) on target and on whole-space coverage; ``claims=hand`` the
Shadow Hand claims on validation coverage (area, and the mean of the last 10 cycles), from the runs under ``hand=``.

``claims=confirm`` is the pre-registered study: the plan of ``prereg=`` (default ``docs/preregistration.md``) and
its kept runs under ``confirm=`` (default ``docs/results/runs/confirm``), tested as the plan declares
(:func:`dcg.analysis.confirmatory.confirmatory_table`). Every other claim set is exploratory:

``max_steps=N`` leaves out every evaluation after ``N`` env steps, so runs of different lengths (the thumbs-up's
Directed HER at 200 cycles, HER L2 at 100) are compared at the same budget; a run that stops short of the longest
run of its method is left out, as without it. Two methods whose runs end at different env steps are not compared
(the row says so and names both budgets).

For each claim below, reads the complete runs of both methods (``<root>/<env>_<method>_s<seed>/metrics.csv``,
:func:`dcg.analysis.runs.load_runs`), summarises each seed by the area under its coverage curve over env steps
(:func:`dcg.analysis.runs.area_under_curve`, the curve's mean height) and by its final coverage (the last evaluation),
and compares the two methods with a two-sided Welch t-test (:func:`dcg.analysis.runs.compare_seeds`; the Mann-Whitney U
p-value is shown beside it): "reproduced" or "contradicted" at p < 0.05, otherwise "not decided" with the seeds per
method that would decide the observed difference with 80 % power. Claims whose runs are missing are listed as "not run".
Writes the table as markdown to ``out`` and prints it.
"""

import math
import sys
from pathlib import Path
from typing import NamedTuple

from dcg.analysis.confirmatory import confirmatory_table, read_preregistration
from dcg.analysis.runs import area_under_curve, compare_seeds, complete_runs, final_value, load_runs


class Claim(NamedTuple):
    """A claim "a <claim> b" on one coverage of one env, and the thesis's words and section."""

    recipe: str
    env: str
    a: str
    claim: str
    b: str
    coverage: str
    thesis: str
    last: int = 1
    """The "final" summary: the mean of the last ``last`` evaluations (the hand tasks: the last 10 cycles)."""


CLAIMS = [
    Claim(
        "her",
        "crossgrid",
        "directed",
        "greater",
        "targets",
        "target",
        "4.2.1, Fig. 4.11: Directed HER greatly outperforms HER Targets",
    ),
    Claim(
        "her",
        "crossgrid",
        "directed",
        "greater",
        "uniform_box",
        "target",
        "4.2.1, Fig. 4.11: Directed HER greatly outperforms HER Uniform",
    ),
    Claim(
        "her",
        "crossgrid",
        "directed",
        "greater",
        "uniform_feasible",
        "target",
        "(as above, dcg's stronger uniform: feasible goals only)",
    ),
    Claim(
        "her", "crossgrid", "uniform_box", "equal", "targets", "target", "4.2.1: HER Uniform comparable to HER Targets"
    ),
    Claim(
        "her",
        "crossgrid",
        "uniform_box",
        "greater",
        "directed",
        "space",
        "4.2.1, Fig. 4.10: HER Uniform best on whole-space coverage",
    ),
    Claim(
        "her",
        "crossgrid",
        "directed_prio",
        "equal",
        "directed",
        "target",
        "4.2.1: prioritised goal selection has no benefit",
    ),
    Claim(
        "her", "mazegrid", "directed", "greater", "targets", "target", "(dcg's extension: 4.2.1's claim on MazeGrid)"
    ),
    Claim(
        "her",
        "mazegrid",
        "directed",
        "greater",
        "uniform_box",
        "target",
        "(dcg's extension: 4.2.1's claim on MazeGrid)",
    ),
    Claim(
        "her",
        "mazegrid",
        "directed",
        "greater",
        "l2",
        "target",
        "(dcg's extension: Directed against HER L2 on MazeGrid)",
    ),
    Claim(
        "goalgan",
        "crossgrid",
        "directed_goalgan",
        "greater",
        "goalgan",
        "target",
        "4.1.3, Fig. 4.6: Directed GoalGAN better than GoalGAN",
    ),
    Claim(
        "goalgan",
        "mazegrid",
        "directed_goalgan",
        "greater",
        "goalgan",
        "target",
        "4.1.3, Fig. 4.7: Directed GoalGAN better than GoalGAN, larger margin",
    ),
    Claim(
        "goalgan",
        "mazegrid",
        "goalgan",
        "greater",
        "uniform_box",
        "space",
        "4.1.3, Fig. 4.5: PPO greatly outperformed by GoalGAN",
    ),
    Claim(
        "goalgan",
        "mazegrid",
        "directed_goalgan",
        "greater",
        "uniform_box",
        "space",
        "4.1.3, Fig. 4.5: PPO greatly outperformed by Directed GoalGAN",
    ),
    Claim(
        "goalgan",
        "crossgrid",
        "goalgan",
        "greater",
        "uniform_box",
        "space",
        "4.1.3, Fig. 4.4: GoalGAN above PPO on CrossGrid coverage",
    ),
    *(  # the same claims against dcg's stronger uniform baseline (feasible goals only), in no claim of the thesis
        Claim(
            "goalgan",
            env,
            a,
            "greater",
            "uniform_feasible",
            "space",
            f"({figure} against PPO on feasible goals: {name})",
        )
        for env, figure, a, name in (
            ("mazegrid", "Fig. 4.5", "goalgan", "GoalGAN"),
            ("mazegrid", "Fig. 4.5", "directed_goalgan", "Directed GoalGAN"),
            ("crossgrid", "Fig. 4.4", "goalgan", "GoalGAN"),
        )
    ),
]
CURRICULA = [  # dcg's extension: Directed HER against the goal curricula of the literature, on the grids
    Claim("her", env, "directed", "greater", b, coverage, f"dcg: Directed HER above {name} ({coverage} coverage)")
    for env in ("crossgrid", "mazegrid")
    for b, name in (("mega", "MEGA"), ("omega", "OMEGA"), ("vds", "VDS"), ("currot", "CURROT"))
    for coverage in ("target", "space")
]
THUMBS_UP, CUBE = "dcg/HandReachThumbsUp-v0", "dcg/HandBlockRotateX-v0"
HAND = [  # the Shadow Hand claims, on validation coverage over the last 10 cycles
    Claim("hand", env, a, claim, b, "target", f"{section}: {text}", last=10)
    for env, section, a, claim, b, text in (
        (THUMBS_UP, "4.2.2, Fig. 4.14", "directed", "greater", "l2", "Directed HER beats HER L2"),
        (THUMBS_UP, "4.2.2, Fig. 4.14", "directed", "greater", "uniform", "Directed HER beats HER Uniform"),
        (THUMBS_UP, "4.2.2, Fig. 4.14", "directed", "less", "targets", "Directed HER loses to HER Targets"),
        (CUBE, "4.2.3, Fig. 4.17", "directed_prio", "greater", "targets", "Directed HER Prio beats HER Targets"),
        # "manages to outperform even HER Targets": the thesis's two weaker baselines of Fig. 4.17 as well
        (CUBE, "4.2.3, Fig. 4.17", "directed_prio", "greater", "l2", "Directed HER Prio beats HER L2"),
        (CUBE, "4.2.3, Fig. 4.17", "directed_prio", "greater", "uniform", "Directed HER Prio beats HER Uniform"),
        (
            CUBE,
            "4.2.3, Fig. 4.17",
            "directed_prio",
            "greater",
            "directed",
            "Directed HER Prio above plain Directed HER (the thesis: plain Directed HER fails)",
        ),
    )
]
CLAIM_SETS = {
    "thesis": CLAIMS,
    "goalgan": [c for c in CLAIMS if c.recipe == "goalgan"],
    "curricula": CURRICULA,
    "hand": HAND,
}
SIGN = {"greater": ">", "less": "<", "equal": "="}


def summaries(runs: dict, method: str, coverage: str, last: int = 1) -> tuple[list[float], list[float]]:
    """Per seed of ``method``: the area under its ``coverage_<coverage>`` curve over env steps, and the mean of its
    last ``last`` values."""
    seeds = runs.get(method, [])
    key = f"coverage_{coverage}"
    return [area_under_curve(r["env_steps"], r[key]) for r in seeds], [final_value(r[key], last) for r in seeds]


def cell(mean: float, half: float) -> str:
    return f"{mean:.2f} ± {half:.2f}"


def verdict_rows(roots: dict[str, Path], claims: list[Claim] = CLAIMS, max_steps: float = float("inf")) -> list[str]:
    columns = ["env_steps", "coverage_space", "coverage_target"]
    cache: dict[tuple[str, str], dict] = {}
    lines = []
    for recipe, env, a, claim, b, coverage, thesis, last in claims:
        if (recipe, env) not in cache:
            root = roots.get(recipe)
            found = root is not None and root.exists()
            cache[recipe, env] = complete_runs(load_runs(root, env, columns, max_steps=max_steps)) if found else {}
        runs = cache[recipe, env]
        head = (
            f"| {thesis} | {env} | {a} {SIGN[claim]} {b} | {coverage} | {len(runs.get(a, []))} / {len(runs.get(b, []))}"
        )
        if len(runs.get(a, [])) < 2 or len(runs.get(b, [])) < 2:
            lines.append(f"{head} | | | not run (fewer than 2 complete seeds) |")
            continue
        ends = {m: max(float(r["env_steps"][-1]) for r in runs[m]) for m in (a, b)}
        if ends[a] != ends[b]:  # an area or a final value over different budgets would compare unlike things
            lines.append(
                f"{head} | | | not compared: {a}'s runs end at {ends[a]:,.0f} env steps, {b}'s at {ends[b]:,.0f} "
                f"(max_steps= compares them at one budget) |"
            )
            continue
        (auc_a, fin_a), (auc_b, fin_b) = summaries(runs, a, coverage, last), summaries(runs, b, coverage, last)
        parts = []
        for name, x, y in (("area", auc_a, auc_b), ("final" if last == 1 else f"last {last}", fin_a, fin_b)):
            c = compare_seeds(x, y, claim=claim)
            u = compare_seeds(x, y, claim=claim, test="mannwhitney")
            seeds = "more than 1,000" if math.isinf(c.seeds_needed) else f"{c.seeds_needed:g}"
            needed = "" if c.verdict != "not decided" else f" ({seeds} seeds to decide)"
            parts.append(
                (
                    f"{name}: {cell(c.mean_a, c.ci_a)} vs {cell(c.mean_b, c.ci_b)}",
                    f"{c.p:.3g} / {u.p:.3g}",
                    f"**{c.verdict}**{needed}",
                )
            )
        lines.append(
            f"{head} | {'<br>'.join(p[0] for p in parts)} | {'<br>'.join(p[1] for p in parts)} | "
            f"{'<br>'.join(p[2] for p in parts)} |"
        )
    return lines


def main(argv: list[str]) -> str:
    args = dict(arg.split("=", 1) for arg in argv)
    unknown = set(args) - {"her", "goalgan", "hand", "out", "claims", "max_steps", "prereg", "confirm"}
    if unknown:
        raise SystemExit(
            f"unknown argument(s) {sorted(unknown)}; expected her=, goalgan=, hand=, out=, claims=, max_steps=, "
            "prereg=, confirm="
        )
    claims = args.get("claims", "thesis")
    if claims not in [*CLAIM_SETS, "confirm"]:
        raise SystemExit(f"claims={claims!r}: expected one of {sorted([*CLAIM_SETS, 'confirm'])}")
    if claims == "confirm":
        prereg = Path(args.get("prereg", Path(__file__).resolve().parents[1] / "docs" / "preregistration.md"))
        if not prereg.is_file():
            raise SystemExit(f"prereg={str(prereg)!r}: expected the pre-registration's markdown file, found none")
        root = Path(args.get("confirm", "docs/results/runs/confirm"))
        table = confirmatory_table(read_preregistration(prereg), root)
        if "out" in args:
            Path(args["out"]).parent.mkdir(parents=True, exist_ok=True)
            Path(args["out"]).write_text(table)
        print(table)
        return table
    try:
        max_steps = float(args.get("max_steps", "inf"))
    except ValueError:
        max_steps = float("nan")
    if not max_steps > 0:
        raise SystemExit(f"max_steps={args['max_steps']!r}: expected a positive number of env steps")
    roots = {k: Path(args[k]) for k in ("her", "goalgan", "hand") if k in args}
    source = "thesis section" if claims == "thesis" else "source"
    header = [
        f"| claim ({source}) | env | a vs b | coverage | seeds a / b | dcg: a vs b (mean ± 95 % CI) | "
        "p (Welch / Mann-Whitney) | verdict (Welch) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    table = "\n".join(header + verdict_rows(roots, CLAIM_SETS[claims], max_steps)) + "\n"
    if "out" in args:
        Path(args["out"]).parent.mkdir(parents=True, exist_ok=True)
        Path(args["out"]).write_text(table)
    print(table)
    return table


if __name__ == "__main__":
    main(sys.argv[1:])
