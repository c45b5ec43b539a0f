"""recipes/keep_runs.py: the small files of each run are copied, checkpoints, Tune's folder and large files are not."""

import pytest

from dcg.runs import load_runs
from tests.recipes.recipe_files import load


def make_run(folder, metrics="env_steps,coverage_target\n10,0.5\n"):
    folder.mkdir(parents=True)
    (folder / "metrics.csv").write_text(metrics)
    (folder / "config.yaml").write_text("seed: 0\n")
    (folder / "checkpoint").mkdir()
    (folder / "checkpoint" / "state.pt").write_bytes(b"x" * 100)


def test_keeps_the_small_files_of_every_run(tmp_path):
    keep = load("keep_runs")
    root, out = tmp_path / "results", tmp_path / "kept"
    make_run(root / "crossgrid_directed_s0")
    make_run(root / "dcg" / "HandBlockRotateX-v0_targets_s1")  # a gymnasium id makes a subfolder
    make_run(root / "_tune" / "trial", metrics="x\n1\n")
    (root / "crossgrid_directed_s0" / "initial_goals.pt").write_bytes(b"y" * 3000)
    kept = keep.main([f"root={root}", f"out={out}", "max_mb=0.002"])  # 2,097 bytes: initial_goals.pt is left out
    assert sorted(p.relative_to(out).as_posix() for p in kept) == [
        "crossgrid_directed_s0/config.yaml",
        "crossgrid_directed_s0/metrics.csv",
        "dcg/HandBlockRotateX-v0_targets_s1/config.yaml",
        "dcg/HandBlockRotateX-v0_targets_s1/metrics.csv",
    ]
    assert not (out / "_tune").exists() and not (out / "crossgrid_directed_s0" / "checkpoint").exists()
    assert load_runs(out, "crossgrid", ["env_steps", "coverage_target"])["directed"][0]["coverage_target"].item() == 0.5


def test_a_second_call_takes_the_newer_metrics(tmp_path):
    keep = load("keep_runs")
    root, out = tmp_path / "results", tmp_path / "kept"
    make_run(root / "mazegrid_mega_s0")
    keep.main([f"root={root}", f"out={out}"])
    (root / "mazegrid_mega_s0" / "metrics.csv").write_text("env_steps,coverage_target\n10,0.5\n20,0.75\n")
    keep.main([f"root={root}", f"out={out}"])
    assert (out / "mazegrid_mega_s0" / "metrics.csv").read_text().endswith("20,0.75\n")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["root={tmp}/none", "out={tmp}/o"], r"root='.*none': expected a sweep folder, found none"),
        (["root={tmp}", "out={tmp}/o"], r"root='.*': expected run folders with a metrics.csv, found none"),
        (["root={tmp}"], r"expected root=<sweep folder> out=<folder> \[max_mb=2\]"),
        (["root={tmp}", "out={tmp}/o", "max_mb=big"], r"max_mb='big': expected a number of megabytes"),
    ],
)
def test_bad_arguments_are_refused_before_anything_is_written(tmp_path, argv, message):
    keep = load("keep_runs")
    with pytest.raises(SystemExit, match=message):
        keep.main([arg.format(tmp=tmp_path) for arg in argv])
    assert not (tmp_path / "o").exists()
