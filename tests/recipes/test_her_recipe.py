"""Smoke runs of recipes/her.py, its resume, and the sweep + plot commands (tiny settings)."""

import logging
import shutil
import subprocess
import sys

import pytest
import torch

from tests.recipes.recipe_files import RECIPES, load, metrics

TINY = [
    "hidden=[32,32]",
    "updates=4",
    "n_envs=3",
    "eval_every=1",
    "checkpoint_every=2",
    "progress=false",
    "n_eval_space=10",
    "n_eval_target=5",
    "discriminator.pretrain_steps=20",
    "discriminator.steps=10",
]


@pytest.mark.parametrize("goals", ["directed", "directed_prio", "targets", "uniform_box", "uniform_feasible", "l2"])
def test_her_recipe_runs_and_writes_outputs(tmp_path, goals):
    her = load("her")
    out = tmp_path / goals
    her.main([f"goals={goals}", "cycles=2", f"out={out}", *TINY])
    rows = metrics(out)
    assert [int(r["cycle"]) for r in rows] == [1, 2]
    assert [int(r["env_steps"]) for r in rows] == [450, 900]
    for r in rows:
        assert 0.0 <= float(r["coverage_space"]) <= 1.0 and 0.0 <= float(r["coverage_target"]) <= 1.0
        assert 0.5 < float(r["relabelled"]) < 1.0  # k = 4 relabels about 80 %
    goals_used = torch.load(out / "initial_goals.pt")
    assert len(goals_used) == 2 and goals_used[0].shape == (3, 2)
    assert (out / "checkpoint" / "state.pt").exists() and (out / "config.yaml").exists()


def test_her_resume_continues_exactly(tmp_path):
    her = load("her")
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    her.main(["cycles=4", f"out={straight}", *TINY])
    her.main(["cycles=2", f"out={resumed}", *TINY])
    her.main([f"resume={resumed}", "cycles=4"])
    keys = [k for k in her.METRICS if k != "wall_s"]  # all but the wall time must repeat exactly
    a = [{k: r[k] for k in keys} for r in metrics(straight)]
    b = [{k: r[k] for k in keys} for r in metrics(resumed)]
    assert len(a) == 4 and a == b
    goals_a, goals_b = torch.load(straight / "initial_goals.pt"), torch.load(resumed / "initial_goals.pt")
    assert all(torch.equal(x, y) for x, y in zip(goals_a, goals_b, strict=True))


def test_her_resume_goes_on_in_a_moved_run_folder(tmp_path):
    her = load("her")
    straight, first, moved = tmp_path / "straight", tmp_path / "first", tmp_path / "elsewhere" / "moved"
    her.main(["cycles=4", f"out={straight}", *TINY])
    her.main(["cycles=2", f"out={first}", *TINY])
    moved.parent.mkdir()
    shutil.move(first, moved)  # its config.yaml still says out=<first>
    her.main([f"resume={moved}", "cycles=4"])
    assert not first.exists()  # nothing written where the run used to be
    keys = [k for k in her.METRICS if k != "wall_s"]
    assert [{k: r[k] for k in keys} for r in metrics(moved)] == [{k: r[k] for k in keys} for r in metrics(straight)]


def test_her_resume_falls_back_on_the_previous_checkpoint(tmp_path, caplog):
    her = load("her")
    straight, damaged = tmp_path / "straight", tmp_path / "damaged"
    her.main(["cycles=4", f"out={straight}", *TINY])
    her.main(["cycles=4", "keep_checkpoints=2", f"out={damaged}", *TINY])  # checkpoints at cycles 2 and 4
    assert (damaged / "checkpoint.cycle2" / "state.pt").is_file()
    state = damaged / "checkpoint" / "state.pt"
    state.write_bytes(state.read_bytes()[: state.stat().st_size // 3])  # truncated
    with caplog.at_level(logging.WARNING):
        her.main([f"resume={damaged}"])  # the run's 4 cycles: 3 and 4 again, from cycle 2
    assert "resuming from checkpoint.cycle2/, cycle 2" in caplog.text
    keys = [k for k in her.METRICS if k != "wall_s"]
    assert [{k: r[k] for k in keys} for r in metrics(damaged)] == [{k: r[k] for k in keys} for r in metrics(straight)]
    names = sorted(p.name for p in damaged.glob("checkpoint*"))  # the damaged one moved aside, not deleted
    assert names[:2] == ["checkpoint", "checkpoint.cycle2"] and len(names) == 3
    assert names[2].startswith("checkpoint.unreadable-") and (damaged / names[2] / "state.pt").is_file()
    with pytest.raises(SystemExit, match=r"cycles=4: the run in .* is at cycle 4 already .*cycles=<more than 4>"):
        her.main([f"resume={damaged}"])  # finished: a resume would have nothing to do


def test_her_rejects_bad_overrides(tmp_path):
    her = load("her")
    with pytest.raises(SystemExit, match=r"goals='nope': expected one of \('targets', 'l2'"):
        her.main(["goals=nope", f"out={tmp_path}"])
    with pytest.raises(SystemExit, match="unknown config entry"):
        her.main(["no_such_key=1", f"out={tmp_path}"])
    her.main(["cycles=1", f"out={tmp_path / 'run'}", *TINY])
    with pytest.raises(SystemExit, match=r"holds the checkpoint of an earlier run .*resume="):
        her.main(["cycles=1", f"out={tmp_path / 'run'}", *TINY])  # a new run would write over it


def test_sweep_and_plot(tmp_path):
    root, docs = tmp_path / "runs", tmp_path / "docs"
    cmd = [
        sys.executable,
        str(RECIPES / "sweep.py"),
        "env=crossgrid",
        "goals=directed,targets",
        "seeds=0-1",
        "jobs=2",
        f"root={root}",
        "cycles=2",
        *[t for t in TINY if not t.startswith("progress")],
    ]
    done = subprocess.run([*cmd, "report_every=1"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "4 runs to do" in done.stdout
    assert "[4/4] " in done.stdout  # runs counted as they end
    assert "running: crossgrid_" in done.stdout  # and the running ones reported while they go
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert "0 runs to do (4 already done)" in again.stdout
    plot = subprocess.run(
        [sys.executable, str(RECIPES / "plot_her.py"), f"root={root}", "env=crossgrid", f"out={docs}"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert plot.returncode == 0, plot.stderr
    assert (docs / "crossgrid_coverage.png").stat().st_size > 10_000
    assert (docs / "crossgrid_initial_goals.png").exists()
    table = (docs / "crossgrid_table.md").read_text()
    assert "| directed | 2 |" in table and "| targets | 2 |" in table


def test_her_recipe_on_a_gymnasium_goal_env(tmp_path):
    her = load("her")
    targets = tmp_path / "targets.pt"
    torch.save({"train": torch.tensor([[0.95, 0.0], [0.92, 0.1]]), "validation": torch.tensor([[0.0, 0.05]])}, targets)
    out = tmp_path / "gym"
    her.main(
        ["env=dcg/CrossGrid-v0", f"targets_file={targets}", "goals=l2", "cycles=2", "n_envs=2", f"out={out}", *TINY]
    )
    rows = metrics(out)
    assert [int(r["env_steps"]) for r in rows] == [450, 900]  # 3 envs x 150 steps per cycle
    assert rows[0]["coverage_space"] == ""  # gymnasium ids are evaluated on their validation targets only
    assert 0.0 <= float(rows[-1]["coverage_target"]) <= 1.0
    with pytest.raises(SystemExit, match="needs targets_file"):
        her.main(["env=dcg/CrossGrid-v0", f"out={tmp_path / 'none'}", *TINY])


def test_her_minimal_example_runs():
    cmd = [
        sys.executable,
        str(RECIPES / "her_minimal.py"),
        "--cycles",
        "2",
        "--updates",
        "3",
        "--envs",
        "2",
        "--horizon",
        "30",
        "--batch",
        "32",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = [line for line in done.stdout.splitlines() if line.startswith("cycle")]
    assert len(lines) == 2 and "relabelled" in lines[-1]
