"""Reading a sweep of recipe runs back: per-method metrics over seeds, and the coverage table of docs/results.md.

A sweep (``recipes/sweep.py``) writes one folder per run, ``<root>/<env>_<method>_s<seed>/metrics.csv``. These
helpers load the numeric columns of every run, keep the complete ones, and summarise them as a markdown table of how
long each method took to reach 50% and 90% target coverage (mean and 95% confidence interval over seeds, or each
seed's value with fewer than :data:`dcg.analysis.plotting.MIN_SEEDS_FOR_CI` seeds).
:func:`load_her_run` reads one ``recipes/her.py`` run folder's curriculum back (its initial goals and final target
discriminator) and :func:`select_epoch_goals` picks each epoch's best initial goal, for pictures of the curriculum.
"""

from __future__ import annotations

import csv
import math
import re
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
import torch
import yaml
from scipy import stats

from dcg.analysis.plotting import MIN_SEEDS_FOR_CI, mean_ci, steps_to_threshold, summarise_seeds
from dcg.harness.checkpoint import CheckpointError, checkpoint_folders, load_plain
from dcg.harness.stopping import STOPPED_FILE, carry_past_stop
from dcg.modules import TargetDiscriminator

__all__ = [
    "Comparison",
    "Runs",
    "area_under_curve",
    "checkpoint_step",
    "compare_seeds",
    "complete_runs",
    "coverage_table",
    "curriculum_distance",
    "curves",
    "final_value",
    "load_her_run",
    "load_runs",
    "run_is_done",
    "run_table",
    "seeds_to_decide",
    "select_epoch_goals",
]

Runs = dict[str, list[dict[str, torch.Tensor]]]
"""``runs[method]``: one dict per seed, column name -> float tensor over the run's evaluations (and ``"seed"``)."""


def checkpoint_step(out: Path, step: str = "cycle") -> int:
    """The ``step`` count (cycle, iteration) of the run's newest checkpoint; 0 without one, or when it cannot be read
    (a resume then falls back on an older one)."""
    folders = checkpoint_folders(out)
    if not folders:
        return 0
    try:
        state = load_plain(folders[0] / "state.pt", map_location="cpu")
    except CheckpointError:
        return 0
    value = state.get(step) if isinstance(state, dict) else None
    return value if isinstance(value, int) and not isinstance(value, bool) else 0


def run_is_done(out: Path, length: int | None = None, key: str | None = None) -> bool:
    """Whether the run in ``out`` is finished: its newest checkpoint reaches ``length`` (default: the ``key`` entry of
    its ``config.yaml``), or the step at which the recipe stopped it on a plateau
    (:data:`dcg.harness.stopping.STOPPED_FILE`).

    ``key`` is the config entry of the run's length, ``"cycles"`` (``recipes/her.py``) or ``"iterations"``
    (``recipes/goalgan.py``); by default the one its config has. The recipes write their last checkpoint after the
    last metrics row and history files: a run killed in between has the row but not the checkpoint, and is not done
    (a resume runs its last cycles again). ``recipes/sweep.py`` skips the runs that are done, and
    ``recipes/keep_runs.py`` keeps only those.
    """
    if not (out / "config.yaml").exists():
        return False
    config = yaml.safe_load((out / "config.yaml").read_text())
    key = key or ("iterations" if "iterations" in config else "cycles")
    step = key.rstrip("s")  # the checkpoint's and stopped.yaml's name for it: cycle, iteration
    done = checkpoint_step(out, step)
    if (out / STOPPED_FILE).exists():  # the recipe stopped it on a plateau (goalgan's stop_on_plateau)
        return done >= yaml.safe_load((out / STOPPED_FILE).read_text())[step]
    return done >= (length if length is not None else config[key])


def load_runs(
    root: str | Path,
    env: str,
    columns: Sequence[str] = ("env_steps", "coverage_space", "coverage_target"),
    *,
    max_steps: float = float("inf"),
    order: Sequence[str] = (),
    fill_stopped: bool = True,
) -> Runs:
    """Every ``<root>/<env>_<method>_s<seed>/metrics.csv``, as float tensors of ``columns``, grouped by method.

    Args:
        root (str or Path): the sweep's folder.
        env (str): the env name in the folder names.
        columns (sequence of str): the columns to read; each row must have them all (empty cells read as NaN).

    Keyword Args:
        max_steps (float): rows beyond this many env steps are left out. Default: all.
        order (sequence of str): the methods listed first, in this order (others follow, sorted).
        fill_stopped (bool): a run that stopped on a plateau (``recipes/goalgan.py``'s ``stop_on_plateau``, see
            :mod:`dcg.harness.stopping`) gets its last evaluation carried to its configured length, one row per
            evaluation it skipped, so that it counts as complete. Default: ``True``.

    Returns:
        ``runs[method]`` = list over seeds (in seed order) of ``{column: tensor}``, with the run's seed under
        ``"seed"`` (a 0-d tensor) after the columns.

    Examples:
        >>> import tempfile, pathlib
        >>> root = pathlib.Path(tempfile.mkdtemp())
        >>> run = root / "crossgrid_uniform_s0"
        >>> run.mkdir()
        >>> _ = (run / "metrics.csv").write_text("env_steps,coverage_target\\n10,0.5\\n20,1\\n")
        >>> load_runs(root, "crossgrid", ["env_steps", "coverage_target"])["uniform"][0]["coverage_target"]
        tensor([0.5000, 1.0000])
    """
    runs: dict[str, list] = defaultdict(list)
    for path in sorted(Path(root).glob(f"{env}_*_s*/metrics.csv")):  # a gymnasium id "ns/Name-v0" makes a subfolder
        match = re.fullmatch(rf"{re.escape(Path(env).name)}_(.+)_s(\d+)", path.parent.name)
        if not match:
            continue
        rows = list(csv.DictReader(path.open()))
        if fill_stopped:
            rows = carry_past_stop(rows, path.parent)
        rows = [r for r in rows if float(r["env_steps"]) <= max_steps]
        if rows:
            run = {k: torch.tensor([float(r[k] or "nan") for r in rows]) for k in columns}
            runs[match.group(1)].append(run | {"seed": torch.tensor(float(match.group(2)))})

    def rank(method: str) -> tuple[int, str]:
        return (list(order).index(method) if method in order else len(order), method)

    return {m: sorted(runs[m], key=lambda r: float(r["seed"])) for m in sorted(runs, key=rank)}


def complete_runs(runs: Runs) -> Runs:
    """Per method, only the runs as long as its longest one (runs still in progress are left out)."""
    out = {}
    for method, seeds in runs.items():
        longest = max(len(next(iter(r.values()))) for r in seeds)
        out[method] = [r for r in seeds if len(next(iter(r.values()))) == longest]
    return out


def curves(runs: Runs, key: str, x: str = "env_steps") -> dict[str, tuple[torch.Tensor, torch.Tensor]]:
    """``{method: (x [T], y [seeds, T])}`` for :func:`dcg.analysis.plotting.plot_curves` (complete runs share their
    x)."""
    return {m: (seeds[0][x], torch.stack([r[key] for r in seeds])) for m, seeds in runs.items()}


def coverage_table(
    runs: Runs, *, x: Sequence[str] = ("env_steps",), thresholds: Sequence[float] = (0.5, 0.9), last: int = 1
) -> str:
    """A markdown table: per method, ``x`` to each threshold of target coverage, and the final coverages.

    A method with :data:`~dcg.analysis.plotting.MIN_SEEDS_FOR_CI` seeds or more gets means and 95% confidence
    intervals; one with fewer gets each seed's value, in seed order (``never`` for a seed that did not reach a
    threshold), since the interval of 2 seeds is wider than the range of a coverage.

    Args:
        runs (Runs): complete runs with ``coverage_target``, ``coverage_space`` and the ``x`` columns.

    Keyword Args:
        x (sequence of str): the progress columns to report (e.g. ``("iteration", "env_steps")``); the first one
            decides which seeds reached a threshold.
        thresholds (sequence of float): target-coverage thresholds. Default 50% and 90%.
        last (int): the final coverages are each seed's mean over its last ``last`` evaluations (default ``1``: the
            last one), which steadies methods whose coverage swings from one evaluation to the next.

    Returns:
        the table and a note on how it was computed, as markdown.

    Examples:
        >>> import torch
        >>> runs = {"a": [{"env_steps": torch.tensor([1.0, 2.0]), "coverage_target": torch.tensor([0.6, 0.9]),
        ...                "coverage_space": torch.tensor([0.2, 0.4])}]}
        >>> print(coverage_table(runs).splitlines()[2])
        | a | 1 | 1 | 1/1 | 2 | 1/1 | 0.90 | 0.40 |
        >>> runs["a"].append({"env_steps": torch.tensor([1.0, 2.0]), "coverage_target": torch.tensor([0.2, 0.5]),
        ...                   "coverage_space": torch.tensor([0.1, 0.2])})
        >>> print(coverage_table(runs).splitlines()[2])  # 2 seeds: each seed's value
        | a | 2 | 1; 2 | 2/2 | 2; never | 1/2 | 0.90; 0.50 | 0.40; 0.20 |
    """
    names = [name.replace("_", " ") for name in x]
    header = ["method", "seeds"]
    for t in thresholds:
        header += [f"{' / '.join(names)} to {t:.0%} target coverage", "reached"]
    if not isinstance(last, int) or isinstance(last, bool) or last < 1:
        raise ValueError(f"last must be an int >= 1, got {last!r}.")
    for kind in ("target", "whole-space"):
        header.append(
            f"final {kind} coverage" if last == 1 else f"{kind} coverage, mean of the last {last} evaluations"
        )
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for method, seeds in runs.items():
        cells = [method, str(len(seeds))]
        few = len(seeds) < MIN_SEEDS_FOR_CI
        for t in thresholds:
            parts, reached = [], 0
            for column in x:
                values = torch.tensor([steps_to_threshold(r[column], r["coverage_target"], t) for r in seeds])
                reached = reached or int((~torch.isnan(values)).sum())
                mean, half = mean_ci(values)
                if reached == 0:
                    parts.append("never")
                    break
                if few:
                    parts.append(summarise_seeds(values, "{:,.0f}", missing="never"))
                else:
                    parts.append(f"{mean:,.0f} ± {half:,.0f}" if reached > 1 else f"{mean:,.0f}")
            cells += [" / ".join(parts), f"{reached}/{len(seeds)}"]
        for key in ("coverage_target", "coverage_space"):
            finals = torch.stack([r[key][-last:].mean() for r in seeds])
            mean, half = mean_ci(finals)
            if few:
                cells.append(summarise_seeds(finals))
                continue
            cells.append("n/a" if torch.isnan(mean) else f"{mean:.2f} ± {half:.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    ends = {column: int(next(iter(runs.values()))[0][column][-1]) for column in x}
    at = ", ".join(f"{v:,} {n if n.endswith('s') else n + 's'}" for v, n in zip(ends.values(), names, strict=True))
    final = f"at {at}" if last == 1 else f"each seed's mean over its last {last} evaluations, up to {at}"
    if all(len(seeds) >= MIN_SEEDS_FOR_CI for seeds in runs.values()):
        note = f"To a threshold: mean ± 95% CI over the seeds that reached it; final coverage: {final}, mean ± 95% CI "
        return "\n".join(lines) + "\n\n" + note + "over all seeds.\n"
    how = [f"Final coverage: {final}.", f"Fewer than {MIN_SEEDS_FOR_CI} seeds: each seed's value, in seed order"]
    how[-1] += " (never: not reached)."
    if any(len(seeds) >= MIN_SEEDS_FOR_CI for seeds in runs.values()):
        how.append(f"{MIN_SEEDS_FOR_CI} seeds or more: mean ± 95% CI (to a threshold: over the seeds that reached it).")
    return "\n".join(lines) + "\n\n" + " ".join(how) + "\n"


def run_table(runs: Runs, *, step: str = "cycle", thresholds: Sequence[float] = (0.5, 0.9), last: int = 1) -> str:
    """A markdown table with one row per run: when its target coverage first rose above 0 and reached each
    threshold, the area under its curve and its final coverage (the per-run figures of docs/results.md).

    Args:
        runs (Runs): runs with ``env_steps``, ``coverage_target``, ``seed`` and the ``step`` column.

    Keyword Args:
        step (str): the column that counts progress in the table (``"cycle"`` for HER, ``"iteration"`` for GoalGAN).
        thresholds (sequence of float): target-coverage thresholds. Default 50% and 90%.
        last (int): the final coverage is the run's mean over its last ``last`` evaluations. Default ``1``.

    Returns:
        the table, as markdown; ``never`` where a run did not get there. The area is :func:`area_under_curve` over
        env steps, as ``recipes/verdicts.py`` tests it.

    Examples:
        >>> import torch
        >>> runs = {"a": [{"cycle": torch.tensor([1.0, 2.0, 3.0]), "env_steps": torch.tensor([10.0, 20.0, 30.0]),
        ...                "coverage_target": torch.tensor([0.0, 0.6, 1.0]), "seed": torch.tensor(3.0)}]}
        >>> print(run_table(runs).splitlines()[2])
        | a | 3 | 2 | 2 | 3 | 0.55 | 1.00 |
    """
    if not isinstance(last, int) or isinstance(last, bool) or last < 1:
        raise ValueError(f"last must be an int >= 1, got {last!r}.")
    name = step.replace("_", " ")
    header = ["method", "seed", f"first {name} above 0"]
    header += [f"{name} at {t:.0%}" for t in thresholds]
    header += ["area (mean coverage over env steps)", "final" if last == 1 else f"mean of the last {last}"]
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]

    def when(x: float) -> str:  # steps_to_threshold's NaN is a run that never got there
        return "never" if math.isnan(x) else f"{x:,.0f}"

    for method, seeds in runs.items():
        for r in seeds:
            y = r["coverage_target"]
            cells = [method, f"{r['seed']:.0f}", when(steps_to_threshold(r[step], (y > 0).float(), 1.0))]
            cells += [when(steps_to_threshold(r[step], y, t)) for t in thresholds]
            cells += [f"{area_under_curve(r['env_steps'], y):.2f}", f"{final_value(y, last):.2f}"]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def curriculum_distance(
    initial_goals: Sequence[torch.Tensor],
    targets: torch.Tensor,
    distance: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] | None = None,
) -> torch.Tensor:
    """How far a curriculum's goals are from the target set, per cycle: ``[cycles]``, NaN for a cycle without one.

    For each cycle, the median over its initial goals of the distance to the nearest target. Goals that *are* targets
    (Directed HER mixes training targets in with probability eps; HER Targets uses only them) are left out, so the
    curve follows the goals the curriculum chose among achieved ones.

    Args:
        initial_goals (sequence of Tensor): one ``[n, goal_dim]`` tensor per cycle (a run's ``initial_goals.pt``).
        targets (Tensor): ``[m, goal_dim]``, the training targets.
        distance (callable, optional): ``distance(a [..., d], b [..., d]) -> [...]`` (broadcasting); default the
            Euclidean distance. Exact equality to a target is always tested in Euclidean distance.

    Examples:
        >>> import torch
        >>> targets = torch.tensor([[1.0, 0.0]])
        >>> cycles = [torch.tensor([[0.0, 0.0], [1.0, 0.0]]), torch.tensor([[0.5, 0.0]]), targets]
        >>> curriculum_distance(cycles, targets)
        tensor([1.0000, 0.5000,    nan])
    """
    if targets.ndim != 2 or len(targets) == 0:
        raise ValueError(f"targets must be a non-empty [m, goal_dim] tensor, got shape {tuple(targets.shape)}.")
    out = torch.full((len(initial_goals),), float("nan"))
    for c, goals in enumerate(initial_goals):
        goals = goals.reshape(-1, targets.shape[-1]).to(targets.dtype)
        # exact differences, not cdist (its matmul path is off by ~1e-3 and would miss targets mixed in)
        diff = goals[:, None] - targets[None]
        keep = ~(diff == 0).all(-1).any(-1)
        if keep.any():
            d = diff[keep].norm(dim=-1) if distance is None else distance(goals[keep][:, None], targets[None])
            out[c] = d.min(-1).values.median()
    return out


# -- verdicts over seeds ------------------------------------------------------------------------------------------
def area_under_curve(x: torch.Tensor, y: torch.Tensor) -> float:
    """The normalised area under a curve, ``trapezoid(y, x) / (x[-1] - x[0])``: the curve's mean height over its
    span (for a coverage curve, a number in ``[0, 1]`` that rewards getting there early).

    Examples:
        >>> import torch
        >>> area_under_curve(torch.tensor([0.0, 1.0, 2.0]), torch.tensor([0.0, 1.0, 1.0]))
        0.75
    """
    x, y = torch.as_tensor(x, dtype=torch.float64), torch.as_tensor(y, dtype=torch.float64)
    if x.ndim != 1 or x.shape != y.shape or len(x) < 2:
        raise ValueError(f"x and y must be 1-D of the same length >= 2, got {tuple(x.shape)} and {tuple(y.shape)}.")
    return float(torch.trapezoid(y, x) / (x[-1] - x[0]))


def final_value(y: torch.Tensor, last: int = 1) -> float:
    """The mean of the last ``last`` values of a curve (``last=1``: the final value).

    Examples:
        >>> import torch
        >>> final_value(torch.tensor([0.0, 0.5, 1.0]), last=2)
        0.75
    """
    if not isinstance(last, int) or isinstance(last, bool) or last < 1:
        raise ValueError(f"last must be an int >= 1, got {last!r}.")
    return float(torch.as_tensor(y, dtype=torch.float64)[-last:].mean())


class Comparison(NamedTuple):
    """The outcome of :func:`compare_seeds`: per-seed summaries of two methods and the test between them."""

    mean_a: float
    ci_a: float
    mean_b: float
    ci_b: float
    n_a: int
    n_b: int
    test: str
    p: float
    verdict: str
    """``"reproduced"``, ``"contradicted"`` or ``"not decided"``."""
    seeds_needed: float
    """Seeds per method at which the observed difference would be significant with 80 % power
    (:func:`seeds_to_decide`; ``inf``: no difference seen; ``nan``: already decided)."""


def seeds_to_decide(
    a: Sequence[float], b: Sequence[float], *, alpha: float = 0.05, power: float = 0.8, test: str = "welch"
) -> float:
    """Seeds per method at which a two-sided test at ``alpha`` detects the observed difference with ``power``.

    The observed standardised difference ``d`` (Cohen's d, pooled standard deviation) is taken as the true one; the
    power of the two-sample t-test at ``n`` seeds per method is ``P(|T| > t_{1-alpha/2})`` with ``T`` noncentral t
    (``2n - 2`` degrees of freedom, noncentrality ``d sqrt(n / 2)``). For ``test="mannwhitney"`` ``n`` is also at
    least the smallest sample at which the exact test can reach ``alpha`` at all (4 seeds at 0.05). ``inf`` when
    the means are equal or more than 1,000 seeds would be needed.

    Examples:
        >>> seeds_to_decide([0.0, 1.0, 2.0], [1.0, 2.0, 3.0])
        17
    """
    a_t, b_t = torch.as_tensor(a, dtype=torch.float64), torch.as_tensor(b, dtype=torch.float64)
    diff = abs(float(a_t.mean() - b_t.mean()))
    dof = len(a_t) + len(b_t) - 2
    pooled = math.sqrt((float(a_t.var()) * (len(a_t) - 1) + float(b_t.var()) * (len(b_t) - 1)) / dof)
    if diff == 0:
        return math.inf
    smallest = 2
    if test == "mannwhitney":
        while 2 / math.comb(2 * smallest, smallest) >= alpha:  # the exact test's smallest two-sided p
            smallest += 1
    if pooled == 0:
        return smallest
    d = diff / pooled
    for n in range(smallest, 1001):
        critical = stats.t.ppf(1 - alpha / 2, 2 * n - 2)
        noncentral = stats.nct(2 * n - 2, d * math.sqrt(n / 2))
        if noncentral.sf(critical) + noncentral.cdf(-critical) >= power:
            return n
    return math.inf


def compare_seeds(
    a: Sequence[float],
    b: Sequence[float],
    *,
    claim: Literal["greater", "less", "equal"] = "greater",
    test: Literal["welch", "mannwhitney"] = "welch",
    alpha: float = 0.05,
) -> Comparison:
    """A verdict on the claim "method a is ``claim`` than method b" from one value per seed of each.

    The test is two-sided: Welch's t-test (unequal variances) or the Mann-Whitney U test (its exact permutation
    distribution, ties included). With ``p < alpha`` the claim is ``"reproduced"`` if the difference points the
    claimed way and ``"contradicted"`` if it points the other way (for ``claim="equal"`` a significant difference
    contradicts it); otherwise it is ``"not decided"`` (a claim of no difference is never reproduced by a test that
    fails to reject). Two sets of identical constant values have ``p = 1``; two different constants ``p = 0``.

    Args:
        a, b (sequence of float): one value per seed (e.g. :func:`area_under_curve` of each seed's curve).

    Keyword Args:
        claim (str): ``"greater"`` (a > b), ``"less"`` (a < b) or ``"equal"``. Default ``"greater"``.
        test (str): ``"welch"`` or ``"mannwhitney"``. Default ``"welch"``.
        alpha (float): the significance level. Default ``0.05``.

    Returns:
        a :class:`Comparison` (means with 95 % CI half-widths, p, verdict, seeds that would decide it).

    Examples:
        >>> c = compare_seeds([0.9, 0.8, 0.95, 0.85, 0.9], [0.1, 0.3, 0.2, 0.0, 0.2])
        >>> c.verdict, round(c.p, 6) < 0.05
        ('reproduced', True)
        >>> compare_seeds([0.5, 0.6, 0.4], [0.55, 0.45, 0.5]).verdict
        'not decided'
    """
    if claim not in ("greater", "less", "equal"):
        raise ValueError(f"claim must be 'greater', 'less' or 'equal', got {claim!r}.")
    if test not in ("welch", "mannwhitney"):
        raise ValueError(f"test must be 'welch' or 'mannwhitney', got {test!r}.")
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be in (0, 1), got {alpha!r}.")
    a_t, b_t = torch.as_tensor(a, dtype=torch.float64), torch.as_tensor(b, dtype=torch.float64)
    for name, t in (("a", a_t), ("b", b_t)):
        if t.ndim != 1 or len(t) < 2 or not bool(torch.isfinite(t).all()):
            raise ValueError(f"{name} must hold at least 2 finite values (one per seed), got {t.tolist()}.")
    diff = float(a_t.mean() - b_t.mean())
    if float(a_t.var()) == 0 and float(b_t.var()) == 0:
        p = 1.0 if diff == 0 else 0.0
    elif test == "welch":
        p = float(stats.ttest_ind(a_t.numpy(), b_t.numpy(), equal_var=False).pvalue)
    else:
        # the permutation distribution of U (exact where there are at most 100,000 splits): with ties, scipy's
        # default falls back on the normal approximation, whose p can be below what the exact test can reach
        method = stats.PermutationMethod(n_resamples=100_000, rng=np.random.default_rng(0))
        p = float(stats.mannwhitneyu(a_t.numpy(), b_t.numpy(), alternative="two-sided", method=method).pvalue)
    if p < alpha:
        claimed = {"greater": diff > 0, "less": diff < 0, "equal": False}[claim]
        verdict = "reproduced" if claimed else "contradicted"
        needed = math.nan
    else:
        verdict, needed = "not decided", seeds_to_decide(a_t, b_t, alpha=alpha, test=test)
    (mean_a, ci_a), (mean_b, ci_b) = mean_ci(a_t), mean_ci(b_t)
    return Comparison(
        float(mean_a), float(ci_a), float(mean_b), float(ci_b), len(a_t), len(b_t), test, p, verdict, needed
    )


# -- a HER run's curriculum -----------------------------------------------------------------------------------------
def _discriminator_from_state(state: Mapping[str, Any], goal_dim: int) -> TargetDiscriminator:
    """A :class:`~dcg.modules.TargetDiscriminator` rebuilt from its state dict (hidden sizes read off the weights)."""
    weights = sorted(
        (int(key.split(".")[1]), value)
        for key, value in state.items()
        if key.startswith("net.") and key.endswith(".weight")
    )
    if not weights or int(weights[0][1].shape[1]) != goal_dim:
        raise ValueError(f"the discriminator state does not hold a net for goals of size {goal_dim}.")
    hidden = tuple(int(w.shape[0]) for _, w in weights[:-1])
    discriminator = TargetDiscriminator(goal_dim, hidden=hidden)
    discriminator.load_state_dict(dict(state))
    discriminator.eval()
    return discriminator


def load_her_run(run_dir: str | Path) -> dict[str, Any]:
    """The curriculum of a ``recipes/her.py`` run folder: its config, initial goals and final target discriminator.

    Reads ``config.yaml``, ``initial_goals.pt`` (a list with one ``[n_envs, goal_dim]`` tensor per cycle: the goals
    the cycle's episodes started with) and, when present, ``checkpoint/state.pt``, whose
    ``state["proposer"]["discriminator"]`` (a Directed HER run) is rebuilt as a
    :class:`~dcg.modules.TargetDiscriminator`. The training targets are those of the run's ``targets_file`` (its
    ``train`` entry, or the tensor) when that file exists.

    Args:
        run_dir (str or Path): the run folder.

    Returns:
        dict: ``env`` (the config's env), ``config`` (a dict), ``initial_goals`` (a list of float tensors
        ``[n_envs, goal_dim]``), ``discriminator`` (a TargetDiscriminator or ``None``) and ``targets`` (a float tensor
        ``[m, goal_dim]`` or ``None``).

    Raises:
        FileNotFoundError: if ``config.yaml`` or ``initial_goals.pt`` is missing.
        CheckpointError: if a file cannot be read, or holds more than tensors and plain containers (a run folder
            from someone else is never unpickled as code).
        ValueError: if the initial goals are not a non-empty list of ``[n_envs, goal_dim]`` tensors of one goal size,
            or the discriminator is not one for that size.

    Examples:
        >>> import tempfile, pathlib, torch, yaml
        >>> from dcg.analysis.runs import load_her_run
        >>> run = pathlib.Path(tempfile.mkdtemp())
        >>> _ = (run / "config.yaml").write_text(yaml.safe_dump({"env": "crossgrid", "targets_file": None}))
        >>> torch.save([torch.zeros(3, 2), torch.ones(3, 2)], run / "initial_goals.pt")
        >>> loaded = load_her_run(run)
        >>> loaded["env"], len(loaded["initial_goals"]), loaded["discriminator"], loaded["targets"]
        ('crossgrid', 2, None, None)
    """
    run_dir = Path(run_dir)
    for name in ("config.yaml", "initial_goals.pt"):
        if not (run_dir / name).is_file():
            raise FileNotFoundError(f"{run_dir / name} is missing: pass a recipes/her.py run folder.")
    config = yaml.safe_load((run_dir / "config.yaml").read_text()) or {}
    initial_goals = load_plain(run_dir / "initial_goals.pt")
    if isinstance(initial_goals, torch.Tensor):
        initial_goals = list(initial_goals)
    shapes = [tuple(g.shape) if isinstance(g, torch.Tensor) else None for g in initial_goals]
    if not shapes or any(s is None or len(s) != 2 or s[1] != shapes[0][1] for s in shapes):
        raise ValueError(f"{run_dir / 'initial_goals.pt'} must be a non-empty list of [n_envs, goal_dim] tensors.")
    goal_dim = shapes[0][1]
    discriminator = None
    folders = checkpoint_folders(run_dir)  # the newest checkpoint
    state_path = folders[0] / "state.pt" if folders else run_dir / "checkpoint" / "state.pt"
    if state_path.is_file():
        state = load_plain(state_path, map_location="cpu")  # tensors and plain containers only: never code
        d_state = (state.get("proposer") or {}).get("discriminator") if isinstance(state, Mapping) else None
        if d_state is not None:
            discriminator = _discriminator_from_state(d_state, goal_dim)
    targets = None
    targets_file = config.get("targets_file")
    if targets_file and Path(targets_file).is_file():
        loaded = load_plain(targets_file)
        targets = (loaded["train"] if isinstance(loaded, Mapping) else loaded).float()
    return {
        "env": config.get("env"),
        "config": config,
        "initial_goals": [g.detach().cpu().float() for g in initial_goals],
        "discriminator": discriminator,
        "targets": targets,
    }


def select_epoch_goals(
    initial_goals: Sequence[torch.Tensor],
    cycles_per_epoch: int,
    score: Callable[[torch.Tensor], torch.Tensor],
) -> list[dict[str, Any]]:
    """Per epoch (``cycles_per_epoch`` consecutive cycles; the last epoch may be shorter), its best initial goal.

    Args:
        initial_goals (sequence of tensor [n, d]): the initial goals of each cycle.
        cycles_per_epoch (int): cycles per epoch, ``>= 1``.
        score (callable): ``score(goals [N, d]) -> [N]``; higher is better.

    Returns:
        one dict per epoch with goals: ``{"epoch": e (from 1), "cycle": the goal's cycle (from 1), "goal":
        tensor [d], "score": float}``.

    Examples:
        >>> import torch
        >>> from dcg.analysis.runs import select_epoch_goals
        >>> goals = [torch.tensor([[0.0], [3.0]]), torch.tensor([[1.0], [2.0]]), torch.tensor([[5.0], [4.0]])]
        >>> [(s["epoch"], s["cycle"], s["score"]) for s in select_epoch_goals(goals, 2, lambda g: g[:, 0])]
        [(1, 1, 3.0), (2, 3, 5.0)]
    """
    if isinstance(cycles_per_epoch, bool) or not isinstance(cycles_per_epoch, int) or cycles_per_epoch < 1:
        raise ValueError(f"cycles_per_epoch must be an int >= 1, got {cycles_per_epoch!r}.")
    selected = []
    for e, start in enumerate(range(0, len(initial_goals), cycles_per_epoch), start=1):
        chunk = list(initial_goals[start : start + cycles_per_epoch])
        goals = torch.cat(chunk)
        if len(goals) == 0:  # nothing to choose from in this epoch
            continue
        cycles = torch.cat([torch.full((len(g),), start + k + 1) for k, g in enumerate(chunk)])
        with torch.no_grad():
            scores = torch.as_tensor(score(goals)).reshape(-1).float()
        if scores.shape != (len(goals),):
            raise RuntimeError(f"score returned {tuple(scores.shape)} for {len(goals)} goals.")
        best = int(torch.nan_to_num(scores, nan=-float("inf")).argmax())
        selected.append({"epoch": e, "cycle": int(cycles[best]), "goal": goals[best], "score": float(scores[best])})
    return selected
