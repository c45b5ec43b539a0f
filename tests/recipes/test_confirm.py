"""recipes/confirm.py: the pre-registered plan as sweeps, kept runs left out on a new machine, the code's commit in
every run's config.yaml, and a checkout with uncommitted changes refused."""

import subprocess
import sys

import pytest
import yaml

from tests.recipes.recipe_files import RECIPES, load
from tests.recipes.test_her_recipe import TINY

CONFIRM = load("confirm")
PREREG = RECIPES.parent / "docs" / "preregistration.md"


def test_the_plan_is_one_sweep_per_method_group_in_the_preregistrations_order(capsys):
    assert CONFIRM.main(["plan=true", "keep=/nonexistent"]) == 0
    lines = capsys.readouterr().out.splitlines()
    stages = [line.split(":")[0] for line in lines]
    assert (
        stages
        == ["grid_her", "goalgan_crossgrid", "goalgan_mazegrid", "close_her", "close_ppo"]
        + ["thumbs_up"] * 3
        + ["cube"] * 2
    )
    assert "goals=directed,directed_prio,targets,uniform_box seeds=1000-1029" in lines[0] and "cycles=80" in lines[0]
    assert "goals=l2 seeds=4000-4005" in lines[6] and "cycles=100" in lines[6]


def test_seed_ranges():
    assert CONFIRM.seed_ranges([0, 1, 2, 5, 7, 8]) == "0-2,5,7-8" and CONFIRM.seed_ranges([3]) == "3"


def test_kept_runs_are_not_run_again(tmp_path):
    plan = CONFIRM.read_preregistration(PREREG)
    stage = plan["stages"]["grid_her"]
    for method, seed in (("directed", 1000), ("directed", 1001), ("targets", 1000)):
        run = tmp_path / "grid_her" / f"crossgrid_{method}_s{seed}"
        run.mkdir(parents=True)
        (run / "config.yaml").write_text(yaml.safe_dump({"cycles": 80}))
        (run / "metrics.csv").write_text("cycle,env_steps\n80,120000\n")
    (tmp_path / "grid_her" / "crossgrid_directed_prio_s1000").mkdir()  # no metrics: not kept
    groups = CONFIRM.sweep_groups("grid_her", stage, tmp_path)
    assert [(methods, seeds) for methods, seeds, _ in groups] == [
        (["directed"], "1002-1029"),
        (["directed_prio", "uniform_box"], "1000-1029"),
        (["targets"], "1001-1029"),
    ]


def test_the_commit_comes_from_the_archive_or_a_clean_checkout(tmp_path, monkeypatch):
    monkeypatch.setattr(CONFIRM, "COMMIT_FILE", tmp_path / "commit.txt")
    (tmp_path / "commit.txt").write_text("ab" * 20 + "\n")  # what git archive writes
    assert CONFIRM.code_commit() == "ab" * 20
    repo = tmp_path / "repo"
    (repo / "recipes").mkdir(parents=True)
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    (repo / "recipes" / "commit.txt").write_text("$Format:%H$\n")
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-qm", "c"], check=True)
    monkeypatch.setattr(CONFIRM, "COMMIT_FILE", repo / "recipes" / "commit.txt")
    monkeypatch.setattr(CONFIRM, "HERE", repo / "recipes")
    head = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    assert CONFIRM.code_commit() == head
    (repo / "recipes" / "new.py").write_text("")
    with pytest.raises(SystemExit, match="uncommitted changes"):
        CONFIRM.code_commit()


def test_a_stage_runs_through_the_sweep_and_its_runs_are_kept_naming_the_commit(tmp_path):
    settings = {k: v for k, v in (t.split("=", 1) for t in TINY)}
    plan = (
        PREREG.read_text().split("```yaml")[0]
        + "```yaml\n"
        + yaml.safe_dump(
            {
                "alpha": 0.05,
                "margin": 0.1,
                "permutation": {"resamples": 100, "seed": 0},
                "stages": {
                    "tiny": {
                        "recipe": "her",
                        "env": "crossgrid",
                        "config": "recipes/configs/her_grid.yaml",
                        "args": {"cycles": 2, **{k: yaml.safe_load(v) for k, v in settings.items()}},
                        "methods": {"targets": {"seeds": "1000-1001"}},
                    }
                },
                "claims": [],
            }
        )
        + "```\n"
    )
    (tmp_path / "plan.md").write_text(plan)
    commit = "cd" * 20
    (tmp_path / "commit.txt").write_text(commit)
    code = (
        "import sys; sys.argv[0] = 'confirm'; import runpy; m = runpy.run_path(sys.argv[1]);"
        "m['main'].__globals__['COMMIT_FILE'] = __import__('pathlib').Path(sys.argv[2]);"
        "sys.exit(m['main'](sys.argv[3:]))"
    )
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            code,
            str(RECIPES / "confirm.py"),
            str(tmp_path / "commit.txt"),
            f"prereg={tmp_path / 'plan.md'}",
            f"root={tmp_path / 'runs'}",
            f"keep={tmp_path / 'kept'}",
            "jobs=2",
        ],
        cwd=RECIPES.parent,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    for seed in (1000, 1001):
        kept = tmp_path / "kept" / "tiny" / f"crossgrid_targets_s{seed}"
        assert yaml.safe_load((kept / "config.yaml").read_text())["commit"] == commit
        assert (kept / "metrics.csv").read_text().count("\n") == 3 and not (kept / "checkpoint").exists()
