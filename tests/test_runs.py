"""dcg.runs: loading a sweep's metrics and the coverage table."""

import pytest
import torch

from dcg.runs import complete_runs, coverage_table, curves, load_runs


def write_run(root, name, rows):
    (root / name).mkdir(parents=True)
    lines = ["iteration,env_steps,coverage_space,coverage_target"] + [",".join(map(str, r)) for r in rows]
    (root / name / "metrics.csv").write_text("\n".join(lines) + "\n")


def test_load_order_complete_and_table(tmp_path):
    write_run(tmp_path, "maze_b_s0", [(1, 100, 0.1, 0.0), (2, 200, 0.2, 0.6), (3, 300, 0.3, 0.95)])
    write_run(tmp_path, "maze_b_s1", [(1, 100, 0.1, 0.5), (2, 200, 0.2, 0.9), (3, 300, 0.4, 0.9)])
    write_run(tmp_path, "maze_b_s2", [(1, 100, 0.1, 0.5)])  # still running: left out
    write_run(tmp_path, "maze_a_s0", [(1, 100, 0.5, 0.0), (2, 200, 0.5, 0.0), (3, 300, 0.6, 0.1)])
    write_run(tmp_path, "other_a_s0", [(1, 100, 0.5, 1.0)])  # another env
    columns = ("iteration", "env_steps", "coverage_space", "coverage_target")
    runs = load_runs(tmp_path, "maze", columns, order=("b",))
    assert list(runs) == ["b", "a"] and len(runs["b"]) == 3
    runs = complete_runs(runs)
    assert [len(v) for v in runs.values()] == [2, 1]
    x, y = curves(runs, "coverage_target", x="iteration")["b"]
    assert torch.equal(x, torch.tensor([1.0, 2.0, 3.0])) and y.shape == (2, 3)
    assert len(load_runs(tmp_path, "maze", columns, max_steps=200)["a"][0]["env_steps"]) == 2

    lines = coverage_table(runs, x=("iteration", "env_steps")).splitlines()
    b, a = lines[2], lines[3]
    # b: 50% at iterations 2 and 1 (mean 1.5, t(1) CI 6.35), 90% at 3 and 2; a never gets there
    assert b.startswith("| b | 2 | 2 ± 6 / 150 ± 635 | 2/2 | 2 ± 6 / 250 ± 635 | 2/2 | 0.92 ± 0.32 | 0.35 ± 0.64 |")
    assert a == "| a | 1 | never | 0/1 | never | 0/1 | 0.10 | 0.60 |"
    assert "at 3 iterations, 300 env steps" in lines[-1]

    # the final coverages as each seed's mean over its last 2 evaluations: b (0.6 + 0.95) / 2 and 0.9, mean 0.84
    lines = coverage_table(runs, x=("iteration",), last=2).splitlines()
    assert "target coverage, mean of the last 2 evaluations" in lines[0]
    assert lines[2].endswith("| 0.84 ± 0.79 | 0.28 ± 0.32 |") and lines[3].endswith("| 0.05 | 0.55 |")
    assert "mean over its last 2 evaluations, up to 3 iterations" in lines[-1]
    with pytest.raises(ValueError, match="last must be an int >= 1"):
        coverage_table(runs, last=0)
