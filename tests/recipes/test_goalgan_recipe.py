"""Smoke runs of recipes/goalgan.py, its resume, its bad arguments, and the sweep + plot commands (tiny settings)."""

import subprocess
import sys

import pytest
import torch
import yaml

from dcg.analysis.runs import checkpoint_step, load_runs, run_is_done
from dcg.harness.stopping import STOPPED_FILE
from tests.recipes.recipe_files import RECIPES, load, metrics

TINY = [
    "goals_per_iteration=12",
    "trials=2",
    "hidden=[16,16]",
    "epochs=1",
    "minibatches=2",
    "gan.iterations=10",
    "gan.pretrain_iterations=10",
    "gan.batch_size=32",
    "pretrain_rollouts=4",
    "pretrain_steps=10",
    "discriminator.steps=5",
    "n_eval_space=8",
    "n_eval_target=4",
    "eval_every=1",
    "checkpoint_every=2",
    "progress=false",
]


@pytest.mark.parametrize("method", ["goalgan", "directed_goalgan", "uniform_box", "uniform_feasible"])
def test_goalgan_recipe_runs_and_writes_outputs(tmp_path, method):
    goalgan = load("goalgan")
    out = tmp_path / method
    goalgan.main([f"method={method}", "env=mazegrid", "iterations=2", f"out={out}", *TINY])
    rows = metrics(out)
    assert [int(r["iteration"]) for r in rows] == [1, 2]
    assert [int(r["env_steps"]) for r in rows] == [12 * 150 * 2, 12 * 150 * 4]  # goals x horizon x trials
    for r in rows:
        assert 0.0 <= float(r["coverage_space"]) <= 1.0 and 0.0 <= float(r["coverage_target"]) <= 1.0
        assert all(float(r[f"time_{k}"]) > 0 for k in ("collect", "ppo", "eval"))
        assert float(r["time_gan"]) >= 0 if method.startswith("uniform") else float(r["time_gan"]) > 0
    assert (out / "checkpoint" / "state.pt").exists() and (out / "config.yaml").exists()
    history = torch.load(out / "goals.pt")
    if method.startswith("uniform"):
        assert history == [] and rows[0]["too_hard"] == ""
    else:
        assert [h["iteration"] for h in history] == [1, 2]
        for h, r in zip(history, rows, strict=True):
            # every goal of the set was tried `trials` times: 12 goals labelled (fewer only if two coincide)
            assert h["goals"].shape[1] == 2 and 1 <= len(h["goals"]) <= 12 and h["labels"].shape == (len(h["goals"]),)
            fractions = [float(r[k]) for k in ("too_hard", "intermediate", "mastered")]
            assert sum(fractions) == pytest.approx(1.0)
            assert fractions[1] == pytest.approx((h["labels"] == 1).float().mean().item())
    if method == "directed_goalgan":
        assert all(0.0 <= float(r["disc_accuracy"]) <= 1.0 for r in rows)


@pytest.mark.parametrize("method", ["goalgan", "directed_goalgan"])
def test_goalgan_resume_continues_exactly(tmp_path, method):
    goalgan = load("goalgan")
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    goalgan.main([f"method={method}", "iterations=4", f"out={straight}", *TINY])
    goalgan.main([f"method={method}", "iterations=2", f"out={resumed}", *TINY])
    goalgan.main([f"resume={resumed}", "iterations=4"])
    keys = [k for k in goalgan.METRICS if k != "wall_s" and not k.startswith("time_")]
    a = [{k: r[k] for k in keys} for r in metrics(straight)]
    b = [{k: r[k] for k in keys} for r in metrics(resumed)]
    assert len(a) == 4 and a == b
    ha, hb = torch.load(straight / "goals.pt"), torch.load(resumed / "goals.pt")
    assert len(ha) == 4 and all(torch.equal(x["goals"], y["goals"]) for x, y in zip(ha, hb, strict=True))


def test_goalgan_rejects_bad_overrides(tmp_path):
    goalgan = load("goalgan")
    with pytest.raises(SystemExit, match=r"method='nope': expected one of \('targets', 'goalgan', 'directed_goalgan'"):
        goalgan.main(["method=nope", f"out={tmp_path}"])
    with pytest.raises(SystemExit, match="method=goalgan needs a grid env"):
        goalgan.main(["env=dcg/HandReachThumbsUp-v0", f"out={tmp_path}"])
    with pytest.raises(SystemExit, match="needs targets_file"):
        goalgan.main(["env=dcg/CrossGrid-v0", "method=targets", f"out={tmp_path}"])
    with pytest.raises(SystemExit, match="unknown config entry 'gan.nope'"):
        goalgan.main(["gan.nope=1", f"out={tmp_path}"])
    with pytest.raises(SystemExit, match="r_min must be < r_max"):  # checked before anything is written
        goalgan.main(["r_min=0.9", "r_max=0.1", f"out={tmp_path / 'run'}"])
    with pytest.raises(SystemExit, match=r"eps=1.5: expected a number in \[0, 1\]"):
        goalgan.main(["method=directed_goalgan", "eps=1.5", f"out={tmp_path / 'run'}", *TINY])
    assert not (tmp_path / "run").exists()


def test_goalgan_sweep_and_plot(tmp_path):
    root, docs = tmp_path / "runs", tmp_path / "docs"
    cmd = [
        sys.executable,
        str(RECIPES / "sweep.py"),
        "recipe=goalgan",
        "env=crossgrid",
        "method=goalgan,uniform_box",
        "seeds=0-1",
        "jobs=2",
        f"root={root}",
        "iterations=2",
        *[t for t in TINY if not t.startswith("progress")],
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "4 runs to do" in done.stdout
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert "0 runs to do (4 already done)" in again.stdout
    plot = subprocess.run(
        [sys.executable, str(RECIPES / "plot_goalgan.py"), f"root={root}", "env=crossgrid", f"out={docs}", "panels=2"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert plot.returncode == 0, plot.stderr
    assert (docs / "crossgrid_goalgan_coverage.png").stat().st_size > 10_000
    assert (docs / "crossgrid_goalgan_goals.png").stat().st_size > 10_000
    assert (root / "crossgrid_goalgan_s1" / "goal_development.png").exists()
    assert (root / "crossgrid_goalgan_s1" / "curriculum.png").exists()
    assert not (docs / "crossgrid_uniform_goals.png").exists()  # uniform goals have no labels
    table = (docs / "crossgrid_goalgan_table.md").read_text()
    assert "| goalgan | 2 |" in table and "| uniform_box | 2 |" in table
    assert "iteration / env steps to 50% target coverage" in table


def test_goalgan_recipe_ppo_on_targets_of_a_gymnasium_goal_env(tmp_path):
    goalgan = load("goalgan")
    targets = tmp_path / "targets.pt"
    goals = torch.tensor([[0.05, 0.0], [0.0, 0.05], [0.92, 0.1]])
    torch.save({"train": goals, "validation": goals}, targets)
    out = tmp_path / "ppo"
    stop = ["stop_on_plateau=1", "plateau_tolerance=1.0"]  # the target coverage alone decides: stops at iteration 2
    goalgan.main(
        [
            "env=dcg/CrossGrid-v0",
            "method=targets",
            f"targets_file={targets}",
            "iterations=3",
            f"out={out}",
            *TINY,
            *stop,
        ]
    )
    rows = metrics(out)
    assert [int(r["env_steps"]) for r in rows] == [12 * 150 * 2, 12 * 150 * 4] and (out / STOPPED_FILE).exists()
    assert rows[0]["coverage_space"] == "" and 0.0 <= float(rows[-1]["coverage_target"]) <= 1.0
    assert torch.load(out / "goals.pt") == []  # no GoalGAN labels


def test_goalgan_reference_options(tmp_path):
    """GoalGAN's reference choices (docs/fidelity.md) as config entries: a fixed policy std, intermediate goals and
    on-policy states in the buffer, pretraining on the initial policy's rollouts, the discriminator's slope and the
    box's part of the generator's tanh range."""
    goalgan = load("goalgan")
    reference = [
        "policy_scale=1.0",
        "store=intermediate",
        "pretrain_policy=policy",
        "gan.disc_slope=0.1",
        "gan.tanh_span=0.5",
    ]
    plain, on_policy = tmp_path / "plain", tmp_path / "on_policy"
    common = ["method=goalgan", "env=mazegrid", "iterations=2", *TINY, *reference]
    goalgan.main([*common, f"out={plain}"])
    goalgan.main([*common, "on_policy_states=300", f"out={on_policy}"])
    history = torch.load(on_policy / "goals.pt")
    assert [h["iteration"] for h in history] == [1, 2]
    assert all(torch.equal(h["policy_scale"], torch.ones(2)) for h in history)  # fixed, not learned
    assert all(h["rates"].shape == h["labels"].shape for h in history)
    buffer_plain = [int(r["goal_buffer"]) for r in metrics(plain)]
    buffer_on_policy = [int(r["goal_buffer"]) for r in metrics(on_policy)]
    assert all(b > a for a, b in zip(buffer_plain, buffer_on_policy, strict=True))  # visited states were stored


def test_goalgan_stops_on_a_plateau_and_counts_as_done(tmp_path):
    goalgan = load("goalgan")
    out = tmp_path / "crossgrid_uniform_box_s0"
    stop = ["stop_on_plateau=2", "plateau_tolerance=1.0"]  # any curve is flat: the run stops once it spans 2 iterations
    goalgan.main(["method=uniform_box", "iterations=6", f"out={out}", *TINY, *stop])
    assert [r["iteration"] for r in metrics(out)] == ["1", "2", "3"]
    assert yaml.safe_load((out / STOPPED_FILE).read_text())["iteration"] == 3
    assert checkpoint_step(out, "iteration") == 3 and run_is_done(out) and run_is_done(out, None, "iterations")
    assert goalgan.main([f"resume={out}"]) == {} and len(metrics(out)) == 3  # stopped already: nothing done

    runs = load_runs(tmp_path, "crossgrid")  # carried to iteration 6 at the last evaluation's values
    assert runs["uniform_box"][0]["env_steps"].tolist() == [float(r["env_steps"]) for r in metrics(out)] + [
        float(metrics(out)[-1]["env_steps"]) / 3 * i for i in (4, 5, 6)
    ]
    assert load_runs(tmp_path, "crossgrid", fill_stopped=False)["uniform_box"][0]["env_steps"].numel() == 3

    goalgan.main([f"resume={out}", "stop_on_plateau=null"])  # goes on past the plateau, to its length
    assert [r["iteration"] for r in metrics(out)] == ["1", "2", "3", "4", "5", "6"]
    assert not (out / STOPPED_FILE).exists() and run_is_done(out)


def test_goalgan_plateau_rule_waits_for_flat_curves(tmp_path):
    goalgan = load("goalgan")
    out = tmp_path / "run"
    goalgan.main(
        ["method=uniform_box", "iterations=3", f"out={out}", *TINY, "stop_on_plateau=1", "plateau_tolerance=0"]
    )
    rows = metrics(out)
    flat = [
        i
        for i in range(1, len(rows))
        if all(rows[i][k] == rows[i - 1][k] for k in ("coverage_target", "coverage_space"))
    ]
    assert [r["iteration"] for r in rows] == [str(i) for i in range(1, (flat[0] + 2 if flat else 4))]
    assert (out / STOPPED_FILE).exists() == bool(flat)


def test_goalgan_without_a_critic_loss(tmp_path):
    goalgan = load("goalgan")
    for loss in ("tanh_normal", "torchrl"):
        goalgan.main(
            ["method=goalgan", "iterations=1", f"out={tmp_path / loss}", *TINY, "critic_coef=0", f"ppo_loss={loss}"]
        )
    rows = {loss: metrics(tmp_path / loss)[0] for loss in ("tanh_normal", "torchrl")}
    assert rows["torchrl"]["loss_critic"] == rows["tanh_normal"]["loss_critic"] == ""
    assert rows["torchrl"]["loss_objective"] == rows["tanh_normal"]["loss_objective"] != ""
    assert rows["torchrl"]["coverage_space"] == rows["tanh_normal"]["coverage_space"]
