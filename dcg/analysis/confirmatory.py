"""The confirmatory study's analysis: its plan read from the pre-registration, its kept runs, its generated table.

``docs/preregistration.md`` holds one YAML block, the plan: stages (a recipe, an env, a config, methods with their
seeds), claims (``a`` and ``b`` as ``stage/method``, a relation, a coverage) and the tests' settings.
:func:`read_preregistration` reads and checks it; :func:`study_runs` finds the kept runs of a stage and says which
are complete; :func:`confirmatory_table` tests every claim whose runs are all in, as the plan declares
(:mod:`dcg.analysis.statistics`), and writes the table of ``docs/results.md``.

Nothing is tested early: a claim's tests run only once every run it lists is complete, and the Holm-adjusted p and
the verdicts only once every hypothesis of the family has its tests (the family without the stages listed under
``droppable`` if the plan drops them), so that no row is tested again as runs arrive.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
import yaml

from dcg.analysis import statistics
from dcg.analysis.plotting import mean_ci
from dcg.analysis.runs import area_under_curve, final_value
from dcg.harness.stopping import STOPPED_FILE, carry_past_stop

__all__ = ["ClaimResult", "confirmatory_table", "parse_seeds", "read_preregistration", "study_runs", "analyse_claims"]

STAGE_KEYS = {"recipe", "env", "config", "args", "methods", "last"}
CLAIM_KEYS = {"id", "thesis", "a", "relation", "b", "coverage", "max_steps"}
LENGTH = {"her": ("cycles", "cycle"), "goalgan": ("iterations", "iteration")}
SIGN = {"greater": ">", "less": "<", "equal": "="}


def parse_seeds(text: str | int) -> list[int]:
    """``"1000-1029"``, ``"0,3,5"`` or ``"0-4,7"`` as a list of seeds.

    Examples:
        >>> parse_seeds("1000-1002,1005")
        [1000, 1001, 1002, 1005]
    """
    seeds = []
    for part in str(text).split(","):
        match = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not match or (match.group(2) and int(match.group(2)) < int(match.group(1))):
            raise ValueError(f"seeds {text!r}: expected ints >= 0 and ranges low-high, as in 0-9 or 0,3,5")
        low = int(match.group(1))
        seeds += list(range(low, int(match.group(2) or low) + 1))
    return seeds


def read_preregistration(path: str | Path) -> dict[str, Any]:
    """The plan of a pre-registration: its one fenced YAML block (a line of three backticks and ``yaml``), checked.

    Raises:
        SystemExit: naming the file and what is wrong (no block or several, a stage or claim that does not fit).
    """
    text = Path(path).read_text()
    blocks = re.findall(r"^```yaml\n(.*?)^```", text, flags=re.S | re.M)
    if len(blocks) != 1:
        raise SystemExit(f"prereg={str(path)!r}: expected one ```yaml block, found {len(blocks)}")
    plan = yaml.safe_load(blocks[0])
    stages = plan.get("stages") or {}
    for name, stage in stages.items():
        if set(stage) - STAGE_KEYS or not {"recipe", "env", "config", "methods"} <= set(stage):
            raise SystemExit(f"prereg: stage {name!r} has keys {sorted(stage)}; expected {sorted(STAGE_KEYS)}")
        if stage["recipe"] not in LENGTH:
            raise SystemExit(f"prereg: stage {name!r}: recipe {stage['recipe']!r} is not one of {tuple(LENGTH)}")
        for method, spec in stage["methods"].items():
            if set(spec) - {"seeds", "args"}:
                raise SystemExit(f"prereg: stage {name!r}, method {method!r}: expected seeds and args only")
            try:
                parse_seeds(spec["seeds"])
            except (KeyError, ValueError) as error:
                raise SystemExit(f"prereg: stage {name!r}, method {method!r}: {error}") from None
    for claim in plan.get("claims") or []:
        if set(claim) - CLAIM_KEYS or claim.get("relation") not in SIGN:
            raise SystemExit(
                f"prereg: claim {claim!r}: expected keys {sorted(CLAIM_KEYS)}, relation greater|less|equal"
            )
        for side in ("a", "b"):
            stage, _, method = str(claim[side]).partition("/")
            if method not in stages.get(stage, {}).get("methods", {}):
                raise SystemExit(f"prereg: claim {claim['id']}: {side}={claim[side]!r} is no stage/method of the plan")
        if claim["coverage"] not in ("target", "space"):
            raise SystemExit(f"prereg: claim {claim['id']}: coverage {claim['coverage']!r} is not target or space")
    for name in plan.get("droppable") or []:
        if name not in stages:
            raise SystemExit(f"prereg: droppable stage {name!r} is not a stage of the plan")
    return plan


def _is_complete(run: Path, recipe: str) -> bool:
    """Whether a kept run went to its length (or stopped on a plateau, as its config allowed)."""
    length_key, step_key = LENGTH[recipe]
    if (run / STOPPED_FILE).exists():
        return True
    with (run / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    return bool(rows) and int(rows[-1][step_key]) == cfg[length_key]


def study_runs(root: str | Path, stage_name: str, stage: dict[str, Any], method: str) -> tuple[list[Path], list[int]]:
    """The complete kept runs of ``stage/method`` under ``root/<stage>`` (in seed order), and the planned seeds
    that have none yet."""
    folder = Path(root) / stage_name / f"{stage['env']}_{method}"
    complete, missing = [], []
    for seed in parse_seeds(stage["methods"][method]["seeds"]):
        run = folder.parent / f"{folder.name}_s{seed}"
        if (run / "metrics.csv").exists() and (run / "config.yaml").exists() and _is_complete(run, stage["recipe"]):
            complete.append(run)
        else:
            missing.append(seed)
    return complete, missing


@dataclass
class ClaimResult:
    """One claim of the plan: its runs, its summaries and its tests (``None`` until its runs are complete)."""

    claim: dict[str, Any]
    n: tuple[int, int]
    planned: tuple[int, int]
    area: tuple[list[float], list[float]] | None = None
    final: tuple[list[float], list[float]] | None = None
    span: tuple[float, list[float], list[float]] | None = None
    """(env steps, areas a, areas b) over the span that every run of both methods observed (stopped runs)."""
    welch: float = math.nan
    permutation: float = math.nan
    decides: str = ""
    tost: float = math.nan
    adjusted: dict[str, float] = field(default_factory=dict)

    @property
    def tested(self) -> bool:
        return self.area is not None

    @property
    def hypotheses(self) -> list[str]:
        """``difference`` for every claim, ``tost`` too for a claim of no difference."""
        return ["difference", "tost"] if self.claim["relation"] == "equal" else ["difference"]

    @property
    def p(self) -> dict[str, float]:
        """The deciding raw p of each hypothesis."""
        difference = self.permutation if self.decides == "permutation" else self.welch
        return {"difference": difference, "tost": self.tost}


def _curves(runs: list[Path], coverage: str, max_steps: float, fill: bool) -> list[dict[str, torch.Tensor]]:
    """Each run's env steps and coverage up to ``max_steps``; with ``fill``, a run stopped on a plateau has its last
    evaluation carried to its length (:func:`dcg.harness.stopping.carry_past_stop`, as
    :func:`dcg.analysis.runs.load_runs` does)."""
    out, key = [], f"coverage_{coverage}"
    for run in runs:
        with (run / "metrics.csv").open() as f:
            rows = list(csv.DictReader(f))
        rows = [r for r in (carry_past_stop(rows, run) if fill else rows) if float(r["env_steps"]) <= max_steps]
        out.append(
            {k: torch.tensor([float(r[k] or "nan") for r in rows], dtype=torch.float64) for k in ("env_steps", key)}
        )
    return out


def analyse_claims(plan: dict[str, Any], root: str | Path) -> list[ClaimResult]:
    """Every claim of ``plan`` with what its kept runs under ``root`` show; Holm's correction once all are in."""
    results = []
    resamples, seed = plan["permutation"]["resamples"], plan["permutation"]["seed"]
    for claim in plan["claims"]:
        sides = [str(claim[s]).partition("/")[::2] for s in ("a", "b")]
        if _dropped(plan, claim):
            results.append(ClaimResult(claim, (0, 0), (0, 0)))
            continue
        found = [study_runs(root, stage, plan["stages"][stage], method) for stage, method in sides]
        planned = tuple(len(parse_seeds(plan["stages"][s]["methods"][m]["seeds"])) for s, m in sides)
        result = ClaimResult(claim, (len(found[0][0]), len(found[1][0])), planned)
        results.append(result)
        if found[0][1] or found[1][1]:
            continue
        max_steps = float(claim.get("max_steps", math.inf))
        stages = [plan["stages"][s] for s, _ in sides]
        curves = [_curves(runs, claim["coverage"], max_steps, True) for runs, _ in found]
        key = f"coverage_{claim['coverage']}"
        area = tuple([area_under_curve(c["env_steps"], c[key]) for c in side] for side in curves)
        lasts = [int(st.get("last", 1)) for st in stages]
        final = tuple([final_value(c[key], last) for c in side] for side, last in zip(curves, lasts, strict=True))
        observed = [_curves(runs, claim["coverage"], max_steps, False) for runs, _ in found]
        common = min(float(c["env_steps"][-1]) for side in observed for c in side)
        if any(float(c["env_steps"][-1]) > common for side in curves for c in side):
            span = [[_area_to(c, key, common) for c in side] for side in curves]
            result.span = (common, span[0], span[1])
        result.area, result.final = area, final
        result.welch, result.permutation, result.decides = statistics.difference_p(
            *area, resamples=resamples, seed=seed
        )
        if claim["relation"] == "equal":
            result.tost = statistics.tost_p(*area, plan["margin"])
    family = [r for r in results if not _dropped(plan, r.claim)]
    if all(r.tested for r in family):
        keys = [(r, h) for r in family for h in r.hypotheses]
        for (r, h), q in zip(keys, statistics.holm([r.p[h] for r, h in keys]), strict=True):
            r.adjusted[h] = q
    return results


def _area_to(curve: dict, key: str, steps: float) -> float:
    keep = curve["env_steps"] <= steps
    return area_under_curve(curve["env_steps"][keep], curve[key][keep])


def _dropped(plan: dict[str, Any], claim: dict[str, Any]) -> bool:
    """Whether the claim's stage was dropped from the plan (a droppable stage no longer in ``stages``)."""
    return any(str(claim[s]).partition("/")[0] not in plan["stages"] for s in ("a", "b"))


def _cell(values: list[float]) -> str:
    mean, half = mean_ci(torch.tensor(values, dtype=torch.float64))
    return f"{float(mean):.2f} ± {float(half):.2f}"


def _p(p: float) -> str:
    return "< 0.0001" if p < 1e-4 else f"{p:.2g}" if p < 0.01 else f"{p:.3f}"


def confirmatory_table(plan: dict[str, Any], root: str | Path) -> str:
    """The confirmatory table in markdown: one row per claim, with what is known so far and nothing more."""
    results = analyse_claims(plan, root)
    family = [r for r in results if not _dropped(plan, r.claim)]
    m = sum(len(r.hypotheses) for r in family)
    ready = sum(r.tested for r in family)
    complete = [
        run
        for name, stage in plan["stages"].items()
        for method in stage["methods"]
        for run in study_runs(root, name, stage, method)[0]
    ]
    planned = sum(len(parse_seeds(spec["seeds"])) for st in plan["stages"].values() for spec in st["methods"].values())
    commits = sorted({str(yaml.safe_load((run / "config.yaml").read_text()).get("commit")) for run in complete})
    final = all(r.tested for r in family)
    lines = [
        f"{ready} of {len(family)} claims have all their runs ({m} hypotheses in the family). "
        + (
            "Every hypothesis is in: Holm-adjusted p over the family and verdicts below."
            if final
            else "A claim's raw p is computed once all its runs are in; the Holm-adjusted p and the verdicts wait "
            "until every claim of the family has its runs."
        ),
        "",
        "| id | thesis | claim (area of coverage) | seeds a / b | area: a vs b (mean ± 95 % CI) | "
        "raw p (Welch / permutation) | Holm p | verdict | secondary: final a vs b |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in results:
        c = r.claim
        (stage_a, a), (stage_b, b) = (str(c[s]).partition("/")[::2] for s in ("a", "b"))
        pair = (
            f"{stage_a}: {a} {SIGN[c['relation']]} {b}"
            if stage_a == stage_b
            else f"{c['a']} {SIGN[c['relation']]} {c['b']}"
        )
        label = f"{pair} ({c['coverage']})"
        head = f"| {c['id']} | {c['thesis']} | {label} | {r.n[0]} / {r.n[1]} of {r.planned[0]} / {r.planned[1]} |"
        if _dropped(plan, c):
            lines.append(f"{head} | | | dropped with its stage (exploratory) | |")
            continue
        if not r.tested:
            lines.append(f"{head} | | | waits for its runs | |")
            continue
        decide = "permutation decides" if r.decides == "permutation" else "Welch decides"
        raw = f"difference: {_p(r.welch)} / {_p(r.permutation)} ({decide})"
        holm = f"{_p(r.adjusted['difference'])}" if final else "waits for the family"
        if c["relation"] == "equal":
            raw += f"<br>TOST ±{plan['margin']:g}: {_p(r.tost)}"
            holm += f"<br>{_p(r.adjusted['tost'])}" if final else ""
        word = "waits for the family"
        if final:
            word = (
                "**"
                + statistics.verdict(
                    c["relation"],
                    sum(r.area[0]) / len(r.area[0]) - sum(r.area[1]) / len(r.area[1]),
                    r.adjusted["difference"],
                    r.adjusted.get("tost"),
                    alpha=plan["alpha"],
                    margin=plan["margin"],
                )
                + "**"
            )
        secondary = f"{_cell(r.final[0])} vs {_cell(r.final[1])}"
        if r.span is not None:
            secondary += f"<br>area to {r.span[0]:,.0f} env steps: {_cell(r.span[1])} vs {_cell(r.span[2])}"
        lines.append(f"{head} {_cell(r.area[0])} vs {_cell(r.area[1])} | {raw} | {holm} | {word} | {secondary} |")
    lines += [
        "",
        f"Runs complete: {len(complete)} of {planned} planned; made by commit "
        + (", ".join(f"`{c[:7]}`" for c in commits) if commits else "(none yet)")
        + ".",
    ]
    return "\n".join(lines) + "\n"
