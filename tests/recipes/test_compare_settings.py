"""recipes/compare_settings.py on hand-made runs: per-seed summaries over the same budget, a clear difference found."""

import pytest
import yaml

from dcg.harness.config import ConfigError
from tests.recipes.recipe_files import load


def write_run(root, name, target, goid):
    run = root / name
    run.mkdir(parents=True)
    lines = ["iteration,coverage_target,intermediate"]
    lines += [f"{3 * (i + 1)},{t},{g}" for i, (t, g) in enumerate(zip(target, goid, strict=True))]
    (run / "metrics.csv").write_text("\n".join(lines) + "\n")


def test_two_settings_compared_seed_by_seed(tmp_path):
    compare = load("compare_settings")
    fast, slow = tmp_path / "fast", tmp_path / "slow"
    for seed in range(3):
        write_run(fast, f"mazegrid_goalgan_s{seed}", [0.0, 0.6, 1.0 - seed / 100, 1.0], [0.2, 0.1, 0.1, 0.0])
        write_run(slow, f"mazegrid_goalgan_s{seed}", [0.0, 0.0, 0.1 * seed, 0.0], [0.0, 0.0, 0.0, 0.0])
    write_run(slow, "mazegrid_goalgan_s9", [0.0, 0.0], [0.0, 0.0])  # too short for 9 iterations: left out
    out = tmp_path / "cmp"
    compare.main(["env=mazegrid", "method=goalgan", "iterations=9", f"fast={fast}", f"slow={slow}", f"out={out}"])
    text = (out.with_suffix(".md")).read_text()
    assert out.with_suffix(".png").exists()
    rows = {line.split(" | ")[0].lstrip("| "): line for line in text.splitlines() if line.startswith("| ")}
    # cut at iteration 9: fast seed 0 is (0, 0.6, 1.0) at 3, 6, 9: mean height (0.3 + 0.8) / 2 = 0.55
    assert "s0:0.55" in rows["fast"] and "| 3 |" in rows["fast"] and "s0:6" in rows["fast"]  # first at 0.5: iteration 6
    assert "s9" not in rows["slow"] and "s2:0.20" in rows["slow"].split(" | ")[3]  # final of slow seed 2
    assert "s0:0.13" in rows["fast"].split(" | ")[5]  # mean GOID share (0.2 + 0.1 + 0.1) / 3
    verdicts = [line for line in text.splitlines() if line.startswith("| fast vs slow")]
    assert len(verdicts) == 2 and all("contradicted" in line for line in verdicts)  # they differ


def test_bad_arguments(tmp_path):
    compare = load("compare_settings")
    with pytest.raises(ConfigError, match="nowhere=.*existing folder"):
        compare.main(["env=mazegrid", "method=goalgan", "iterations=9", f"nowhere={tmp_path / 'x'}", "out=o"])
    with pytest.raises(ConfigError, match="missing method="):
        compare.main(["env=mazegrid", "iterations=9", "out=o"])
    with pytest.raises(ConfigError, match="at least two settings"):
        compare.main(["env=mazegrid", "method=goalgan", "iterations=9", f"a={tmp_path}", "out=o"])
    with pytest.raises(ConfigError, match="setting 'a' has 0 run"):
        compare.main(["env=mazegrid", "method=goalgan", "iterations=9", f"a={tmp_path}", f"b={tmp_path}", "out=o"])


def test_a_run_stopped_on_a_plateau_counts_to_the_budget(tmp_path):
    """A run that stopped on its plateau at iteration 6 of 12 is carried to 12 (its last coverage repeated), and its
    mean GOID share is over the evaluations it made."""
    compare = load("compare_settings")
    for setting, stop in (("plain", None), ("stopped", 6)):
        for seed in range(2):
            run = tmp_path / setting / f"mazegrid_goalgan_s{seed}"
            run.mkdir(parents=True)
            n = 2 if stop else 4
            lines = ["iteration,env_steps,coverage_target,intermediate"]
            lines += [f"{3 * (i + 1)},{300 * (i + 1)},{0.5 * i},{0.3 if i == 0 else 0.1}" for i in range(n)]
            (run / "metrics.csv").write_text("\n".join(lines) + "\n")
            (run / "config.yaml").write_text(yaml.safe_dump({"eval_every": 3, "iterations": 12}))
            if stop:
                (run / "stopped.yaml").write_text(yaml.safe_dump({"iteration": stop}))
    out = tmp_path / "cmp"
    compare.main(
        ["env=mazegrid", "method=goalgan", "iterations=12", f"plain={tmp_path / 'plain'}"]
        + [f"stopped={tmp_path / 'stopped'}", f"out={out}"]
    )
    rows = {line.split(" | ")[0].lstrip("| "): line for line in out.with_suffix(".md").read_text().splitlines()}
    stopped = rows["stopped"].split(" | ")
    assert stopped[1] == "2"  # both seeds count
    assert "s0:0.50" in stopped[3]  # final: iteration 6's 0.5, carried to 12
    assert "s0:0.20" in stopped[5]  # GOID over iterations 3 and 6 only: (0.3 + 0.1) / 2
