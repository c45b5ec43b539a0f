"""The confirmatory study's plan and table: synthetic kept runs, tested as docs/preregistration.md declares, and
nothing tested before its runs are in."""

import subprocess
from pathlib import Path

import pytest
import yaml
from scipy import stats

from dcg.analysis.confirmatory import analyse_claims, confirmatory_table, parse_seeds, read_preregistration
from dcg.analysis.runs import area_under_curve
from dcg.analysis.statistics import holm

ROOT = Path(__file__).resolve().parents[2]
PREREG = ROOT / "docs" / "preregistration.md"
PLAN = {
    "alpha": 0.05,
    "margin": 0.1,
    "permutation": {"resamples": 1000, "seed": 0},
    "stages": {
        "s": {
            "recipe": "her",
            "env": "crossgrid",
            "config": "x.yaml",
            "args": {"cycles": 4},
            "methods": {"good": {"seeds": "10-13"}, "bad": {"seeds": "10-13"}, "same": {"seeds": "10-13"}},
        },
    },
    "claims": [
        {"id": "A", "thesis": "t", "a": "s/good", "relation": "greater", "b": "s/bad", "coverage": "target"},
        {"id": "B", "thesis": "t", "a": "s/bad", "relation": "equal", "b": "s/same", "coverage": "target"},
    ],
}
LEVEL = {"good": 0.8, "bad": 0.1, "same": 0.12}


def write_run(root, method, seed, cycles=4, level=None):
    run = root / "s" / f"crossgrid_{method}_s{seed}"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump({"cycles": 4, "commit": "a" * 40}))
    level = LEVEL[method] + 0.01 * (seed % 3) if level is None else level
    rows = ["cycle,env_steps,coverage_target,coverage_space"]
    rows += [f"{c},{1500 * c},{level * c / 4:.4f},0.5" for c in range(1, cycles + 1)]
    (run / "metrics.csv").write_text("\n".join(rows) + "\n")
    return run


def test_nothing_is_tested_before_a_claims_runs_are_in_and_no_verdict_before_the_family_is(tmp_path):
    for seed in range(10, 14):
        write_run(tmp_path, "good", seed)
        write_run(tmp_path, "bad", seed, cycles=4 if seed < 13 else 2)  # bad's last seed still going
    table = confirmatory_table(PLAN, tmp_path)
    assert "0 of 2 claims have all their runs" in table and "| 4 / 3 of 4 / 4 | | | | waits for its runs | |" in table
    assert "supported" not in table and "p (Welch" in table
    # the good and bad runs complete, the same runs not yet: A has its raw p, but no Holm p and no verdict
    (tmp_path / "s" / "crossgrid_bad_s13").rename(tmp_path / "going")
    write_run(tmp_path, "bad", 13)
    table = confirmatory_table(PLAN, tmp_path)
    row = next(line for line in table.splitlines() if line.startswith("| A |"))
    assert "difference:" in row and "waits for the family" in row and "supported" not in row


def test_the_table_tests_as_declared_and_holm_corrects_over_every_hypothesis(tmp_path):
    for method in LEVEL:
        for seed in range(10, 14):
            write_run(tmp_path, method, seed)
    results = analyse_claims(PLAN, tmp_path)
    areas = {
        m: [
            area_under_curve(
                [1500.0 * c for c in range(1, 5)], [round((LEVEL[m] + 0.01 * (s % 3)) * c / 4, 4) for c in range(1, 5)]
            )
            for s in range(10, 14)
        ]
        for m in LEVEL
    }
    a, b = results
    assert a.area == (pytest.approx(areas["good"]), pytest.approx(areas["bad"]))
    assert a.welch == pytest.approx(stats.ttest_ind(areas["good"], areas["bad"], equal_var=False).pvalue)
    assert b.hypotheses == ["difference", "tost"] and a.hypotheses == ["difference"]
    raw = [a.p["difference"], b.p["difference"], b.p["tost"]]
    assert [a.adjusted["difference"], b.adjusted["difference"], b.adjusted["tost"]] == pytest.approx(holm(raw))
    table = confirmatory_table(PLAN, tmp_path)
    assert "2 of 2 claims have all their runs (3 hypotheses in the family). Every hypothesis is in" in table
    assert "**supported**" in next(line for line in table.splitlines() if line.startswith("| A |"))
    assert "Runs complete: 12 of 12 planned; made by commit `aaaaaaa`." in table


def test_a_dropped_stage_leaves_the_family():
    plan = read_preregistration(PREREG)
    assert plan["droppable"] == ["cube"]
    dropped = {**plan, "stages": {k: v for k, v in plan["stages"].items() if k != "cube"}}
    results = analyse_claims(dropped, "/nonexistent")
    assert len(results) == 23
    table = confirmatory_table(dropped, "/nonexistent")
    assert "0 of 18 claims have all their runs (20 hypotheses in the family)" in table
    assert table.count("dropped with its stage") == 5


def test_the_preregistration_declares_26_hypotheses_on_fresh_seeds():
    plan = read_preregistration(PREREG)
    claims = plan["claims"]
    assert len(claims) == 23 and sum(2 if c["relation"] == "equal" else 1 for c in claims) == 26
    assert plan["alpha"] == 0.05 and plan["correction"] == "holm" and plan["margin"] == 0.1
    kept = [p for p in (ROOT / "docs" / "results" / "runs").rglob("metrics.csv") if "confirm" not in p.parts]
    used = {int(p.parent.name.rsplit("_s", 1)[1]) for p in kept}
    for stage in plan["stages"].values():
        for spec in stage["methods"].values():
            seeds = parse_seeds(spec["seeds"])
            assert min(seeds) >= 1000 and not used & set(seeds)


def test_a_bad_plan_is_refused_with_the_reason(tmp_path):
    bad = tmp_path / "p.md"
    bad.write_text("no block")
    with pytest.raises(SystemExit, match="expected one ```yaml block"):
        read_preregistration(bad)
    text = PREREG.read_text().replace("a: grid_her/directed,", "a: grid_her/nothing,", 1)
    bad.write_text(text)
    with pytest.raises(SystemExit, match="grid_her/nothing"):
        read_preregistration(bad)


def _git(*args):
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True)


def test_every_kept_confirmatory_run_was_made_after_the_preregistration():
    """Each kept run's config.yaml names a commit that has the pre-registration's first commit as an ancestor."""
    runs = sorted((ROOT / "docs" / "results" / "runs" / "confirm").rglob("config.yaml"))
    first = _git("log", "--diff-filter=A", "--format=%H", "--", "docs/preregistration.md").stdout.split()
    if _git("rev-parse", "--is-shallow-repository").stdout.strip() != "false" or not first:
        pytest.skip("needs the repository's full git history")
    assert runs, "no kept confirmatory runs"
    commits = {yaml.safe_load(p.read_text())["commit"] for p in runs}
    for commit in commits:
        assert _git("merge-base", "--is-ancestor", first[-1], commit).returncode == 0, commit
    changed = _git("log", "--format=%H", "--", "docs/preregistration.md").stdout.split()
    assert changed == first, "the pre-registration changed after it was committed"
