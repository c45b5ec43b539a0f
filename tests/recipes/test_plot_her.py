"""recipes/plot_her.py on Shadow Hand runs: the coverage table over the last evaluations and the curriculum plot."""

import torch

from dcg.analysis.runs import curriculum_distance
from dcg.envs.hand_targets import load_hand_targets
from tests.recipes.recipe_files import load

ENV = "dcg/HandReachThumbsUp-v0"


def fake_run(root, method, seed, goals):
    out = root / f"{ENV}_{method}_s{seed}"
    out.mkdir(parents=True)
    rows = ["cycle,env_steps,coverage_space,coverage_target,train_success"]
    rows += [f"{c + 1},{1250 * (c + 1)},,{0.1 * c},{0.2 * c}" for c in range(len(goals))]
    (out / "metrics.csv").write_text("\n".join(rows) + "\n")
    torch.save(goals, out / "initial_goals.pt")


def test_hand_runs_give_a_table_and_a_curriculum_plot(tmp_path, capsys):
    targets = load_hand_targets(ENV)["train"]
    g = torch.Generator().manual_seed(0)
    for seed in range(2):
        # goals that walk towards the first target: the curriculum distance must fall
        start = targets[0] + 0.5
        fake_run(
            tmp_path,
            "l2",
            seed,
            [
                targets[0] + (start - targets[0]) * (1 - c / 4) + 0.01 * torch.randn(25, 15, generator=g)
                for c in range(5)
            ],
        )
        fake_run(tmp_path, "targets", seed, [targets[:25].clone() for _ in range(5)])  # only targets: no curve
    load("plot_her").main([f"root={tmp_path}", f"env={ENV}", f"out={tmp_path / 'docs'}", "last=2"])
    printed = capsys.readouterr().out
    assert "target coverage, mean of the last 2 evaluations" in printed
    assert "| l2 | 2 |" in printed and "| 0.35; 0.35 | n/a |" in printed  # (0.3 + 0.4) / 2, each of 2 seeds
    assert not any("±" in line for line in printed.splitlines() if line.startswith("|"))  # 2 seeds: no CI
    assert (tmp_path / "docs" / "HandReachThumbsUp-v0_curriculum.png").stat().st_size > 10_000
    d = curriculum_distance(torch.load(tmp_path / f"{ENV}_l2_s0" / "initial_goals.pt"), targets)
    assert d[0] > 1.0 and d[-1] < 0.1 and bool((d[1:] < d[:-1]).all())
    # the curriculum table: l2's first-cycle and last-2-cycles distances, training success (0.6 + 0.8) / 2
    table = (tmp_path / "docs" / "HandReachThumbsUp-v0_curriculum.md").read_text()
    assert table in printed
    rows = {line.split(" | ")[0].strip("| "): line.split(" | ") for line in table.splitlines()[2:4]}
    assert rows["targets"][2:4] == ["n/a", "n/a"] and rows["targets"][4].startswith("0.70")
    both = [curriculum_distance(torch.load(tmp_path / f"{ENV}_l2_s{s}" / "initial_goals.pt"), targets) for s in (0, 1)]
    first, tail = ([float(v) for v in rows["l2"][i].split("; ")] for i in (2, 3))
    assert all(abs(f - float(b[0])) < 0.006 for f, b in zip(first, both, strict=True))
    assert all(abs(t - float(b[-2:].mean())) < 0.006 for t, b in zip(tail, both, strict=True))
    assert rows["l2"][4].startswith("0.70; 0.70")
    # one row per run: coverage 0.1 * (cycle - 1) first above 0 at cycle 2, never at 50%; area 0.20, last 2 0.35
    per_run = (tmp_path / "docs" / "HandReachThumbsUp-v0_runs.md").read_text().splitlines()
    assert "| l2 | 1 | 2 | never | never | 0.20 | 0.35 |" in per_run and len(per_run) == 2 + 4


def test_few_seeds_draw_each_seed_and_many_a_band(tmp_path):
    """The coverage plot: 2 seeds' curves each (no band), 5 seeds' mean and 95% band."""
    from matplotlib.figure import Figure

    from dcg.analysis.plotting import plot_curves

    x = torch.arange(4.0)
    ax = plot_curves({"two": (x, torch.rand(2, 4)), "five": (x, torch.rand(5, 4))}, Figure().subplots())
    assert len(ax.lines) == 1 + 2 + 1 and len(ax.collections) == 1  # two: mean + 2 seeds; five: mean + band
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["two (n=2, each seed)", "five (n=5)"]


def test_methods_picks_and_orders_the_methods(tmp_path):
    goals = [load_hand_targets(ENV)["train"][:4].clone() for _ in range(3)]
    for method in ("directed", "mega", "targets"):
        for seed in range(2):
            fake_run(tmp_path, method, seed, goals)
    load("plot_her").main([f"root={tmp_path}", f"env={ENV}", f"out={tmp_path / 'docs'}", "methods=mega,directed,vds"])
    table = (tmp_path / "docs" / "HandReachThumbsUp-v0_table.md").read_text()
    assert "| mega |" in table and "| directed |" in table and "| targets |" not in table
    assert table.index("| mega |") < table.index("| directed |")
