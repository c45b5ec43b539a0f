"""recipes/verdicts.py on hand-made runs: a clear difference is decided, a missing method is "not run"."""

import pytest

from tests.recipes.recipe_files import load


def write_run(root, name, target, space):
    run = root / name
    run.mkdir(parents=True)
    lines = ["env_steps,coverage_space,coverage_target"]
    lines += [f"{1000 * (i + 1)},{s},{t}" for i, (t, s) in enumerate(zip(target, space, strict=True))]
    (run / "metrics.csv").write_text("\n".join(lines) + "\n")


def test_verdict_table(tmp_path):
    verdicts = load("verdicts")
    for seed in range(4):
        write_run(tmp_path, f"crossgrid_directed_s{seed}", [0.2, 0.8, 0.9 + seed / 100], [0.5, 0.6, 0.7])
        write_run(tmp_path, f"crossgrid_targets_s{seed}", [0.0, 0.1 * (seed % 2), 0.2], [0.1, 0.2, 0.2])
        write_run(tmp_path, f"crossgrid_directed_prio_s{seed}", [0.2, 0.8 - seed / 10, 0.9], [0.5, 0.6, 0.7])
    out = tmp_path / "verdicts.md"
    table = verdicts.main([f"her={tmp_path}", f"out={out}"])
    assert out.read_text() == table
    rows = {line.split(" | ")[0].lstrip("| "): line for line in table.splitlines()[2:]}
    targets = rows["4.2.1, Fig. 4.11: Directed HER greatly outperforms HER Targets"]
    assert "| 4 / 4 |" in targets and targets.count("**reproduced**") == 2  # area and final
    assert "area: 0.68 ±" in targets  # ((0.2 + 0.8) / 2 + (0.8 + 0.915) / 2) / 2, the mean height over the span
    prio = rows["4.2.1: prioritised goal selection has no benefit"]
    assert "**not decided**" in prio and "seeds to decide" in prio
    assert "not run" in rows["4.2.1, Fig. 4.11: Directed HER greatly outperforms HER Uniform"]
    assert "not run" in rows["4.1.3, Fig. 4.6: Directed GoalGAN better than GoalGAN"]


def test_curricula_verdicts(tmp_path):
    verdicts = load("verdicts")
    for seed in range(3):
        write_run(tmp_path, f"mazegrid_directed_s{seed}", [0.0, 0.5, 0.9], [0.3, 0.5, 0.6])
        write_run(tmp_path, f"mazegrid_mega_s{seed}", [0.0, 0.0, 0.1 + seed / 100], [0.5, 0.8, 0.95 + seed / 100])
    table = verdicts.main([f"her={tmp_path}", "claims=curricula"])
    rows = {line.split(" | ")[0].lstrip("| "): line for line in table.splitlines()[2:] if "| mazegrid |" in line}
    assert table.startswith("| claim (source) |")
    assert rows["dcg: Directed HER above MEGA (target coverage)"].count("**reproduced**") == 2
    assert rows["dcg: Directed HER above MEGA (space coverage)"].count("**contradicted**") == 2
    assert "not run" in rows["dcg: Directed HER above CURROT (target coverage)"]


def test_goalgan_claims_alone(tmp_path):
    verdicts = load("verdicts")
    for seed in range(3):  # uniform PPO covers more of the maze than GoalGAN in every seed: the claim is contradicted
        write_run(tmp_path, f"mazegrid_goalgan_s{seed}", [0.0, 0.5, 1.0], [0.3, 0.5, 0.6 + seed / 100])
        write_run(tmp_path, f"mazegrid_uniform_box_s{seed}", [0.0, 0.5, 1.0], [0.5, 0.8, 0.95 + seed / 100])
        write_run(tmp_path, f"mazegrid_uniform_feasible_s{seed}", [0.0, 0.5, 1.0], [0.2, 0.4, 0.5 + seed / 100])
    table = verdicts.main([f"goalgan={tmp_path}", "claims=goalgan"])
    rows = {line.split(" | ")[0].lstrip("| "): line for line in table.splitlines()[2:]}
    assert all("GoalGAN" in claim or "PPO" in claim for claim in rows) and len(rows) == 8
    assert rows["4.1.3, Fig. 4.5: PPO greatly outperformed by GoalGAN"].count("**contradicted**") == 2
    feasible = rows["(Fig. 4.5 against PPO on feasible goals: GoalGAN)"]  # this uniform covers less than GoalGAN
    assert "goalgan > uniform_feasible" in feasible and feasible.count("**reproduced**") == 2
    assert "not run" in rows["4.1.3, Fig. 4.7: Directed GoalGAN better than GoalGAN, larger margin"]


def test_verdicts_refuses_an_unknown_claim_set(tmp_path):
    verdicts = load("verdicts")
    expected = r"claims='nope': expected one of \['confirm', 'curricula', 'goalgan', 'hand', 'thesis'\]"
    with pytest.raises(SystemExit, match=expected):
        verdicts.main([f"her={tmp_path}", "claims=nope"])


def test_hand_verdicts_use_the_last_10_cycles(tmp_path):
    verdicts = load("verdicts")
    for seed in range(3):  # Prio covers from cycle 8 on, Targets never; the last 10 of 12 cycles decide
        prio = [0.0] * 7 + [0.5 + seed / 20] * 5
        write_run(tmp_path, f"dcg/HandBlockRotateX-v0_directed_prio_s{seed}", prio, [""] * 12)
        write_run(tmp_path, f"dcg/HandBlockRotateX-v0_targets_s{seed}", [0.0] * 11 + [0.02 * seed], [""] * 12)
    table = verdicts.main([f"hand={tmp_path}", "claims=hand"])
    rows = {line.split(" | ")[0].lstrip("| "): line for line in table.splitlines()[2:]}
    prio = rows["4.2.3, Fig. 4.17: Directed HER Prio beats HER Targets"]
    assert "last 10: 0.28 ±" in prio and prio.count("**reproduced**") == 2  # (0.5 + seed / 20) * 5 / 10, mean 0.275
    assert "not run" in rows["4.2.2, Fig. 4.14: Directed HER loses to HER Targets"]
    assert "| 3 / 0 |" in rows["4.2.3, Fig. 4.17: Directed HER Prio beats HER L2"]  # implied by "even HER Targets"
    assert "not run" in rows["4.2.3, Fig. 4.17: Directed HER Prio beats HER Uniform"]


def test_hand_verdicts_at_an_equal_budget(tmp_path):
    """Directed HER run for 12 cycles against HER Targets for 6: with max_steps=6000 both are summarised over their
    first 6 cycles (Targets ahead there, the claim's direction); without it the two budgets differ and the row says
    so instead of testing."""
    verdicts = load("verdicts")
    for seed in range(3):
        write_run(tmp_path, f"dcg/HandReachThumbsUp-v0_directed_s{seed}", [0.0] * 6 + [1.0] * 6, [""] * 12)
        write_run(tmp_path, f"dcg/HandReachThumbsUp-v0_targets_s{seed}", [0.0] * 3 + [0.5 + seed / 20] * 3, [""] * 6)
    claim = "4.2.2, Fig. 4.14: Directed HER loses to HER Targets"

    def row(*extra):
        table = verdicts.main([f"hand={tmp_path}", "claims=hand", *extra])
        return {line.split(" | ")[0].lstrip("| "): line for line in table.splitlines()[2:]}[claim]

    assert row("max_steps=6000").count("**reproduced**") == 2  # Directed's first 6 cycles cover nothing
    assert "last 10: 0.00 ±" in row("max_steps=6000")
    assert "not compared: directed's runs end at 12,000 env steps, targets's at 6,000 (max_steps=" in row()
    assert row("max_steps=12000") == row()  # a budget beyond the shorter runs leaves them unequal
    with pytest.raises(SystemExit, match="max_steps='-1': expected a positive number"):
        verdicts.main([f"hand={tmp_path}", "claims=hand", "max_steps=-1"])
    with pytest.raises(SystemExit, match="max_steps='x'"):
        verdicts.main([f"hand={tmp_path}", "claims=hand", "max_steps=x"])
