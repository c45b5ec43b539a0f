"""Tests of the headless hand pictures (dcg.analysis.hand_render): renders, goal markers, thumbs-up poses, commands."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

pytest.importorskip("gymnasium_robotics")

import mujoco  # noqa: E402
from matplotlib.image import imread  # noqa: E402

from dcg.analysis import hand_render  # noqa: E402
from dcg.analysis.hand_render import (  # noqa: E402
    BLOCK_ID,
    REACH_ID,
    RenderError,
    check_rendering,
    image_grid,
    make_render_env,
    render_goal,
    render_start,
    thumbs_up_target_pose,
)
from dcg.analysis.runs import load_her_run, select_epoch_goals  # noqa: E402
from dcg.envs.hand import ROT_X_90, quat_mul  # noqa: E402
from dcg.envs.hand_targets import load_hand_targets  # noqa: E402
from dcg.modules import TargetDiscriminator  # noqa: E402
from dcg.proposers import DirectedHERProposer  # noqa: E402

SIZE = 128


def _gl_or_skip() -> None:
    try:
        check_rendering()
    except RenderError as error:
        pytest.skip(f"no OpenGL backend loads here, so nothing can be rendered: {error}")


@pytest.fixture(scope="module")
def reach():
    _gl_or_skip()
    env = make_render_env(REACH_ID, width=SIZE, height=SIZE)
    yield env
    env.close()


@pytest.fixture(scope="module")
def block():
    _gl_or_skip()
    env = make_render_env(BLOCK_ID, width=SIZE, height=SIZE)
    yield env
    env.close()


def _differ(a: np.ndarray, b: np.ndarray) -> float:
    """The share of pixels that differ by more than 10 (of 255) in some channel."""
    return float((np.abs(a.astype(int) - b.astype(int)).max(-1) > 10).mean())


# -- renders -----------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["reach", "block"])
def test_start_render_has_the_shape_and_is_not_blank(which: str, request) -> None:
    env = request.getfixturevalue(which)
    image = render_start(env)
    assert image.shape == (SIZE, SIZE, 3) and image.dtype == np.uint8
    assert image.reshape(-1, 3).std(0).max() > 20  # the hand on the floor, not one flat colour
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 100
    assert np.array_equal(render_start(env), image)  # deterministic


def test_reach_goal_sites_follow_the_goal(reach) -> None:
    start = render_start(reach)
    targets = load_hand_targets(REACH_ID)["train"]
    a = render_goal(reach, targets[0], pose=None)
    b = render_goal(reach, targets[0] + torch.tensor([0.0, 0.0, 0.03] * 5), pose=None)  # 3 cm higher
    assert _differ(a, start) > 0.001  # the five target spheres are drawn (hidden at the start)
    assert _differ(a, b) > 0.001  # and move with the goal
    assert np.array_equal(render_goal(reach, targets[0], pose=None), a)


def test_reach_thumbs_up_pose_is_reproduced_and_drawn(reach) -> None:
    shipped = load_hand_targets(REACH_ID)
    model = reach.unwrapped.model
    for goal in (shipped["train"][0], shipped["validation"][-1]):
        qpos = thumbs_up_target_pose(reach, goal)
        assert qpos is not None and qpos.shape == (model.nq,)
        data = mujoco.MjData(model)
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        assert np.abs(data.site_xpos[reach.unwrapped._site_idx].ravel() - goal.double().numpy()).max() < 1e-5
    assert thumbs_up_target_pose(reach, shipped["train"][0] + 1e-3) is None  # not a shipped target
    posed = render_goal(reach, shipped["train"][0])  # pose="auto": the hand makes the fist
    assert _differ(posed, render_goal(reach, shipped["train"][0], pose=None)) > 0.05


def test_block_target_cube_follows_the_goal_orientation(block) -> None:
    start = render_start(block)
    goal = load_hand_targets(BLOCK_ID)["train"][0].double().numpy()
    a = render_goal(block, goal)
    turned = np.concatenate([goal[:3], quat_mul(ROT_X_90, goal[3:])])  # another quarter turn about x
    b = render_goal(block, turned)
    assert _differ(a, start) > 0.01  # the target cube appears beside the hand
    assert _differ(a, b) > 0.005  # and shows the goal's orientation
    assert _differ(render_start(block, show_goal=True), start) > 0.01


def test_render_goal_checks_its_arguments(reach) -> None:
    with pytest.raises(ValueError, match="15 entries"):
        render_goal(reach, np.zeros(7))
    with pytest.raises(ValueError, match="pose"):
        render_goal(reach, np.zeros(15), pose="fist")
    plain = hand_render._env_class(REACH_ID)()  # no render_mode
    with pytest.raises(ValueError, match="rgb_array"):
        render_start(plain)
    plain.close()


def test_missing_backend_raises_a_clear_error(monkeypatch) -> None:
    monkeypatch.setenv("MUJOCO_GL", "nogl")  # an unknown backend: nothing is imported
    with pytest.raises(RenderError, match="apt-get install libegl1.*libosmesa6.*MUJOCO_GL=osmesa"):
        check_rendering()


def test_image_grid_titles_and_captions() -> None:
    images = [np.full((10, 20, 3), v, np.uint8) for v in (0, 128, 255)]
    fig = image_grid(images, ["a", "b", "c"], ncols=2, captions=["1", "2", "3"], suptitle="s")
    assert [ax.get_title() for ax in fig.axes] == ["a", "b", "c", ""]
    with pytest.raises(ValueError, match="one title per image"):
        image_grid(images, ["a"])


# -- commands ----------------------------------------------------------------------------------------------------------
def test_docs_command_writes_the_four_pictures(tmp_path: Path) -> None:
    _gl_or_skip()
    written = hand_render.main(["--out", str(tmp_path), "--size", "64"])
    names = ["reach_start.png", "reach_targets.png", "block_start.png", "block_targets.png"]
    assert sorted(written) == sorted(names)
    for name in names:
        image = imread(tmp_path / name)
        assert (tmp_path / name).stat().st_size > 1000 and image[..., :3].std() > 0.05, name
    assert imread(tmp_path / "reach_start.png").shape[:2] == (64, 64)
    height, width = imread(tmp_path / "reach_targets.png").shape[:2]
    assert height > width / 2  # two rows: goal sites, then the thumbs-up poses


def _fake_run(root: Path, env_id: str, initial_goals: list[torch.Tensor], proposer=None) -> Path:
    """A recipes/her.py run folder: config.yaml, initial_goals.pt and (for Directed HER) checkpoint/state.pt."""
    root.mkdir(parents=True)
    goals = "directed" if proposer is not None else "targets"
    config = {"env": env_id, "goals": goals, "targets_file": None, "discriminator": {"hidden": [8], "lr": 0.001}}
    (root / "config.yaml").write_text(yaml.safe_dump(config))
    torch.save(initial_goals, root / "initial_goals.pt")
    if proposer is not None:
        (root / "checkpoint").mkdir()
        torch.save({"proposer": proposer.state_dict(), "cycle": len(initial_goals)}, root / "checkpoint" / "state.pt")
    return root


def test_load_her_run_rebuilds_the_discriminator_and_reads_the_targets_file(tmp_path: Path) -> None:
    targets = load_hand_targets(REACH_ID)["train"]
    torch.manual_seed(0)
    discriminator = TargetDiscriminator(15, hidden=(8, 4))
    discriminator.fit(targets, targets + 0.05, steps=20, batch_size=32)
    goals = [targets[c : c + 2].double() for c in range(3)]  # saved as float64: read back as float32
    run = _fake_run(tmp_path / "run", REACH_ID, goals, DirectedHERProposer(discriminator, targets, seed=0))
    torch.save({"train": targets[:4].double(), "validation": targets[4:6]}, tmp_path / "targets.pt")
    config = yaml.safe_load((run / "config.yaml").read_text()) | {"targets_file": str(tmp_path / "targets.pt")}
    (run / "config.yaml").write_text(yaml.safe_dump(config))
    loaded = load_her_run(run)
    assert loaded["config"]["goals"] == "directed" and all(g.dtype == torch.float32 for g in loaded["initial_goals"])
    assert loaded["discriminator"].hidden == (8, 4) and not loaded["discriminator"].training
    assert torch.allclose(loaded["discriminator"].rate(targets), discriminator.rate(targets))
    assert loaded["targets"].dtype == torch.float32 and torch.equal(loaded["targets"], targets[:4])
    torch.save([torch.zeros(2, 15), torch.zeros(2, 7)], run / "initial_goals.pt")
    with pytest.raises(ValueError, match="non-empty list"):
        load_her_run(run)


def test_run_command_with_a_discriminator(tmp_path: Path) -> None:
    _gl_or_skip()
    targets = load_hand_targets(REACH_ID)["train"]
    torch.manual_seed(0)
    discriminator = TargetDiscriminator(15, hidden=(8,))
    discriminator.fit(targets, targets + 0.05, steps=50, batch_size=32)
    proposer = DirectedHERProposer(discriminator, targets, seed=0)
    goals = [targets[c : c + 1] + 0.02 * torch.randn(3, 15) for c in range(5)]
    goals[3][1] = targets[4]  # a training target among the initial goals: drawn posed
    run = _fake_run(tmp_path / "reach_directed_s0", REACH_ID, goals, proposer)

    loaded = load_her_run(run)
    assert loaded["env"] == REACH_ID and len(loaded["initial_goals"]) == 5 and loaded["targets"] is None
    assert loaded["discriminator"].hidden == (8,)
    probe = torch.cat(goals)
    assert torch.allclose(loaded["discriminator"].rate(probe), discriminator.rate(probe))
    selected = select_epoch_goals(loaded["initial_goals"], 2, loaded["discriminator"].rate)
    assert [s["epoch"] for s in selected] == [1, 2, 3] and [s["cycle"] for s in selected][-1] == 5
    for s, chunk in zip(selected, [goals[0:2], goals[2:4], goals[4:]], strict=True):
        assert s["score"] == pytest.approx(float(discriminator.rate(torch.cat(chunk)).max()), abs=1e-6)

    out = tmp_path / "pictures"
    written = hand_render.main(["--run", str(run), "--out", str(out), "--cycles-per-epoch", "2", "--size", "64"])
    path = written["reach_directed_s0_initial_goals.png"]
    assert path == out / "reach_directed_s0_initial_goals.png" and path.stat().st_size > 1000
    assert imread(path)[..., :3].std() > 0.05


def test_run_command_without_a_discriminator_takes_the_goal_nearest_the_targets(tmp_path: Path) -> None:
    _gl_or_skip()
    targets = load_hand_targets(BLOCK_ID)["train"]
    mean = targets.mean(0)
    far = torch.cat([mean[:3] + 0.1, torch.tensor([1.0, 0.0, 0.0, 0.0])])
    goals = [torch.stack([far, mean + 0.01, far]), torch.stack([far, far, mean])]
    run = _fake_run(tmp_path / "block_targets_s0", BLOCK_ID, goals)
    loaded = load_her_run(run)
    assert loaded["discriminator"] is None
    selected = select_epoch_goals(loaded["initial_goals"], 1, lambda g: -(g - mean).norm(dim=-1))
    assert torch.equal(selected[0]["goal"], mean + 0.01) and torch.equal(selected[1]["goal"], mean)
    path = hand_render.render_run(run, tmp_path / "out", size=48)
    assert path.stat().st_size > 1000


def test_run_pictures_reject_other_runs(tmp_path: Path) -> None:
    run = _fake_run(tmp_path / "grid", "crossgrid", [torch.zeros(2, 2)])
    with pytest.raises(ValueError, match="hand pictures need"):
        hand_render.render_run(run, tmp_path / "out")
    wrong = _fake_run(tmp_path / "reach", REACH_ID, [torch.zeros(2, 7)])
    with pytest.raises(ValueError, match=r"\[n_envs, 15\] tensors"):
        hand_render.render_run(wrong, tmp_path / "out")
    with pytest.raises(FileNotFoundError, match="config.yaml is missing"):
        hand_render.render_run(tmp_path, tmp_path / "out")
    with pytest.raises(SystemExit) as exit_info:  # the command says so without a traceback
        hand_render.main(["--run", str(run), "--out", str(tmp_path / "out")])
    assert exit_info.value.code == 2


def test_run_pictures_leave_out_the_training_targets(tmp_path: Path, monkeypatch) -> None:
    targets = load_hand_targets(REACH_ID)["train"]
    discriminator = TargetDiscriminator(15, hidden=(8,))
    proposer = DirectedHERProposer(discriminator, targets, seed=0)
    achieved = targets[:3] + 0.05
    many = targets[5:35].clone()  # 30 rows: enough for torch.cdist's inexact matmul path
    goals = [torch.stack([targets[4], achieved[0]]), many, torch.stack([achieved[1], targets[0]])]
    run = _fake_run(tmp_path / "reach_directed_s0", REACH_ID, goals, proposer)
    drawn = []

    class NoEnv:
        def close(self) -> None:
            pass

    monkeypatch.setattr(hand_render, "make_render_env", lambda *a, **k: NoEnv())
    monkeypatch.setattr(hand_render, "render_goal", lambda env, goal: drawn.append(goal) or np.zeros((8, 8, 3)))
    hand_render.render_run(run, tmp_path / "out", size=8)
    # epoch 2 holds only targets (the eps draws) and is skipped; the others draw their achieved goal
    assert len(drawn) == 2 and torch.equal(drawn[0], achieved[0]) and torch.equal(drawn[1], achieved[1])
