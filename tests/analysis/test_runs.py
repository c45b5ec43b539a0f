"""dcg.analysis.runs: loading a sweep's metrics and the coverage table."""

import math
import os

import pytest
import torch
import yaml

from dcg.analysis.runs import (
    area_under_curve,
    compare_seeds,
    complete_runs,
    coverage_table,
    curves,
    final_value,
    load_her_run,
    load_runs,
    run_is_done,
    run_table,
    seeds_to_decide,
)
from dcg.harness.checkpoint import CheckpointError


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
    # b (2 seeds: each seed's value): 50% at iterations 2 and 1, 90% at 3 and 2; a never gets there
    assert b == "| b | 2 | 2; 1 / 200; 100 | 2/2 | 3; 2 / 300; 200 | 2/2 | 0.95; 0.90 | 0.30; 0.40 |"
    assert a == "| a | 1 | never | 0/1 | never | 0/1 | 0.10 | 0.60 |"
    assert "at 3 iterations, 300 env steps" in lines[-1] and "Fewer than 5 seeds: each seed's value" in lines[-1]
    assert "±" not in "\n".join(lines)

    # the final coverages as each seed's mean over its last 2 evaluations: b (0.6 + 0.95) / 2 and 0.9
    lines = coverage_table(runs, x=("iteration",), last=2).splitlines()
    assert "target coverage, mean of the last 2 evaluations" in lines[0]
    assert lines[2].endswith("| 0.77; 0.90 | 0.25; 0.30 |") and lines[3].endswith("| 0.05 | 0.55 |")
    assert "mean over its last 2 evaluations, up to 3 iterations" in lines[-1]
    with pytest.raises(ValueError, match="last must be an int >= 1"):
        coverage_table(runs, last=0)


def test_five_seeds_or_more_get_a_confidence_interval(tmp_path):
    """With 5 seeds: mean ± 95% CI (t(4) = 2.776); a seed that never reaches a threshold is left out of its mean."""
    targets = [0.6, 0.7, 0.8, 0.9, 0.4]  # seed 4 never reaches 50%
    for seed, final in enumerate(targets):
        write_run(tmp_path, f"grid_m_s{seed}", [(1, 100, 0.1, 0.0), (2, 200, 0.2, final)])
    runs = complete_runs(load_runs(tmp_path, "grid", ("iteration", "env_steps", "coverage_space", "coverage_target")))
    lines = coverage_table(runs).splitlines()
    std = torch.tensor(targets).std().item()
    half = 2.776 * std / 5**0.5
    assert lines[2].startswith("| m | 5 | 200 ± 0 | 4/5 | 200 | 1/5 | ")
    assert lines[2].endswith(f"| {sum(targets) / 5:.2f} ± {half:.2f} | 0.20 ± 0.00 |")
    assert lines[-1].startswith("To a threshold: mean ± 95% CI over the seeds that reached it; final coverage: at 200")


# -- verdicts ------------------------------------------------------------------------------------------------------
def test_welch_against_a_hand_computed_case():
    """a = 1, 2, 3 and b = 4, 5, 6: t = -3 / sqrt(1/3 + 1/3) = -3.674 with 4 Welch degrees of freedom, p = 0.0213."""
    c = compare_seeds([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], claim="less")
    assert c.p == pytest.approx(0.02131, abs=2e-5)
    assert c.verdict == "reproduced" and math.isnan(c.seeds_needed)
    assert (c.mean_a, c.mean_b, c.n_a, c.n_b) == (2.0, 5.0, 3, 3)
    assert c.ci_a == pytest.approx(4.303 * 1 / math.sqrt(3), abs=1e-3)  # t_{0.975, 2} * s / sqrt(n)
    assert compare_seeds([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], claim="greater").verdict == "contradicted"
    assert compare_seeds([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], claim="equal").verdict == "contradicted"


def test_mann_whitney_against_the_exact_distribution():
    """Three against three, fully separated: U = 0, and 2 of the C(6, 3) = 20 orderings are as extreme: p = 0.1."""
    c = compare_seeds([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], claim="less", test="mannwhitney")
    assert c.p == pytest.approx(0.1)
    assert c.verdict == "not decided" and c.seeds_needed == 4
    separated = compare_seeds([10.0, 11, 12, 13, 14], [1.0, 2, 3, 4, 5], test="mannwhitney")  # 2 / C(10, 5)
    assert separated.p == pytest.approx(2 / 252) and separated.verdict == "reproduced"


def test_constant_values_and_bad_input():
    zeros = [0.0, 0.0, 0.0]
    same = compare_seeds(zeros, zeros)
    assert same.p == 1.0 and same.verdict == "not decided" and same.seeds_needed == math.inf
    apart = compare_seeds([1.0, 1.0], zeros)
    assert apart.p == 0.0 and apart.verdict == "reproduced"
    with pytest.raises(ValueError, match="claim"):
        compare_seeds(zeros, zeros, claim="better")
    with pytest.raises(ValueError, match="test"):
        compare_seeds(zeros, zeros, test="ks")
    with pytest.raises(ValueError, match="a must hold at least 2"):
        compare_seeds([1.0], zeros)
    with pytest.raises(ValueError, match="b must hold at least 2"):
        compare_seeds(zeros, [0.0, float("nan")])


def test_seeds_to_decide_matches_the_textbook_power_table():
    """A two-sided two-sample t-test at 0.05 needs 17 per group for 80 % power at d = 1 and 64 at d = 0.5 (Cohen's
    table); the exact Mann-Whitney test never reaches p < 0.05 with 3 per group."""
    assert seeds_to_decide([0.0, 1.0, 2.0], [1.0, 2.0, 3.0]) == 17
    assert seeds_to_decide([0.0, 1.0, 2.0], [0.5, 1.5, 2.5]) == 64
    assert seeds_to_decide([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], test="mannwhitney") == 4
    assert seeds_to_decide([1.0, 2.0], [1.0, 2.0]) == math.inf


def test_area_under_curve_and_final_value():
    x = torch.tensor([0.0, 10.0, 30.0])
    y = torch.tensor([0.0, 1.0, 1.0])
    assert area_under_curve(x, y) == pytest.approx((5.0 + 20.0) / 30.0)
    assert final_value(y) == 1.0 and final_value(torch.tensor([0.0, 0.2, 0.4]), last=2) == pytest.approx(0.3)
    with pytest.raises(ValueError, match="same length"):
        area_under_curve(x, y[:2])
    with pytest.raises(ValueError, match="last"):
        final_value(y, last=0)


def test_load_her_run_never_runs_code_from_the_folder(tmp_path):
    class RunsCode:
        def __reduce__(self):
            return (os.makedirs, (str(tmp_path / "ran"),))

    (tmp_path / "config.yaml").write_text(yaml.safe_dump({"env": "crossgrid", "targets_file": None}))
    torch.save([torch.zeros(3, 2)], tmp_path / "initial_goals.pt")
    (tmp_path / "checkpoint").mkdir()
    torch.save({"cycle": 1, "proposer": {"discriminator": RunsCode()}}, tmp_path / "checkpoint" / "state.pt")
    with pytest.raises(CheckpointError, match=r"state\.pt holds objects other than tensors"):
        load_her_run(tmp_path)
    torch.save([RunsCode()], tmp_path / "initial_goals.pt")
    with pytest.raises(CheckpointError, match=r"initial_goals\.pt holds objects other than tensors"):
        load_her_run(tmp_path)
    assert not (tmp_path / "ran").exists()


@pytest.mark.parametrize(("length_key", "step"), [("cycles", "cycle"), ("iterations", "iteration")])
def test_run_is_done_reads_the_length_from_the_config(tmp_path, length_key, step):
    out = tmp_path / "run"
    assert not run_is_done(out)  # no folder, no config
    (out / "checkpoint").mkdir(parents=True)
    (out / "config.yaml").write_text(yaml.safe_dump({"seed": 0, length_key: 4}))
    assert not run_is_done(out)  # no checkpoint yet
    (out / "checkpoint" / "state.pt").write_bytes(b"not a checkpoint")
    assert not run_is_done(out)  # one that cannot be read counts as none
    torch.save({step: 3}, out / "checkpoint" / "state.pt")
    assert not run_is_done(out) and run_is_done(out, length=3)
    (out / "stopped.yaml").write_text(yaml.safe_dump({step: 3}))  # stopped on a plateau at 3
    assert run_is_done(out)
    torch.save({step: 4}, out / "checkpoint" / "state.pt")
    (out / "stopped.yaml").unlink()
    assert run_is_done(out) and run_is_done(out, None, length_key)


def test_run_table_gives_each_run_its_row_in_seed_order(tmp_path):
    """Seeds in numeric order (s10 after s2); the cycles and areas against a slow count of each curve."""
    curves = {0: [0.0, 0.0, 0.3, 0.6, 0.92], 2: [0.0, 0.0, 0.0, 0.0, 0.0], 10: [0.2, 0.5, 0.9, 0.9, 1.0]}
    for seed, ys in curves.items():
        write_run(tmp_path, f"grid_m_s{seed}", [(c + 1, 100 * (c + 1), 0.0, y) for c, y in enumerate(ys)])
    runs = load_runs(tmp_path, "grid", ("iteration", "env_steps", "coverage_target"))
    assert [float(r["seed"]) for r in runs["m"]] == [0.0, 2.0, 10.0]
    rows = run_table(runs, step="iteration", last=2).splitlines()
    assert rows[0].startswith("| method | seed | first iteration above 0 | iteration at 50% | iteration at 90% |")

    def first(ys, hit):  # the slow reference: a plain loop over the evaluations
        for c, y in enumerate(ys):
            if hit(y):
                return str(c + 1)
        return "never"

    for row, (seed, ys) in zip(rows[2:], curves.items(), strict=True):
        pairs = zip(ys[:-1], ys[1:], strict=True)
        area = sum((a + b) / 2 for a, b in pairs) / (len(ys) - 1)  # equal steps: the trapezoids' mean
        cells = ["m", str(seed), first(ys, lambda y: y > 0), first(ys, lambda y: y >= 0.5)]
        cells += [first(ys, lambda y: y >= 0.9), f"{area:.2f}", f"{sum(ys[-2:]) / 2:.2f}"]
        assert row == "| " + " | ".join(cells) + " |"
    with pytest.raises(ValueError, match="last must be an int >= 1"):
        run_table(runs, last=0)
