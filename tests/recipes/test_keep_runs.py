"""recipes/keep_runs.py: the small files of each run are copied, checkpoints, Tune's folder and large files are not."""

import pytest
import torch

from dcg.analysis.runs import load_runs
from tests.recipes.recipe_files import load


def make_run(folder, metrics="env_steps,coverage_target\n10,0.5\n", cycles_done=2):
    """A run folder of a 2-cycle run whose newest checkpoint is at ``cycles_done``."""
    folder.mkdir(parents=True)
    (folder / "metrics.csv").write_text(metrics)
    (folder / "config.yaml").write_text("seed: 0\ncycles: 2\n")
    (folder / "checkpoint").mkdir()
    torch.save({"cycle": cycles_done}, folder / "checkpoint" / "state.pt")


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


def test_unfinished_runs_are_kept_only_when_asked(tmp_path, capsys):
    keep = load("keep_runs")
    root, out = tmp_path / "results", tmp_path / "kept"
    make_run(root / "mazegrid_vds_s0")
    make_run(root / "mazegrid_vds_s1", cycles_done=1)  # still going, or interrupted
    keep.main([f"root={root}", f"out={out}"])
    assert (out / "mazegrid_vds_s0" / "metrics.csv").exists() and not (out / "mazegrid_vds_s1").exists()
    assert "1 runs not finished, left out (unfinished=true keeps them): mazegrid_vds_s1" in capsys.readouterr().out
    keep.main([f"root={root}", f"out={out}", "unfinished=true"])
    assert (out / "mazegrid_vds_s1" / "metrics.csv").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["root={tmp}/none", "out={tmp}/o"], r"root='.*none': expected a sweep folder, found none"),
        (["root={tmp}", "out={tmp}/o"], r"root='.*': expected run folders with a metrics.csv, found none"),
        (["root={tmp}"], r"expected root=<sweep folder> out=<folder> \[max_mb=2\] \[unfinished=false\]"),
        (["root={tmp}", "out={tmp}/o", "max_mb=big"], r"max_mb='big': expected a number of megabytes"),
        (["root={tmp}", "out={tmp}/o", "unfinished=yes"], r"unfinished='yes': expected true or false"),
    ],
)
def test_bad_arguments_are_refused_before_anything_is_written(tmp_path, argv, message):
    keep = load("keep_runs")
    with pytest.raises(SystemExit, match=message):
        keep.main([arg.format(tmp=tmp_path) for arg in argv])
    assert not (tmp_path / "o").exists()
