"""recipes/her.py with the curricula of the literature (goals=mega, omega, vds, currot): they run, checkpoint and
resume exactly."""

import types

import pytest
import torch

from tests.recipes.recipe_files import load, metrics
from tests.recipes.test_her_recipe import TINY

CURRICULA = ["mega", "omega", "vds", "currot"]
SMALL = [
    *TINY,
    "mega.kde_samples=500",
    "mega.candidates=20",
    "vds.candidates=50",
    "vds.steps=3",
    "vds.batch_size=64",
    "currot.particles=20",
    "currot.episodes_per_update=3",  # an update every cycle of 3 episodes
]
STARTS_AT_TARGETS = {"mega", "omega"}  # before anything is achieved; VDS draws from its candidates at once


@pytest.mark.parametrize("goals", CURRICULA)
def test_runs_and_resumes_exactly(tmp_path, goals):
    her = load("her")
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    her.main([f"goals={goals}", "cycles=4", f"out={straight}", *SMALL])
    her.main([f"goals={goals}", "cycles=2", f"out={resumed}", *SMALL])
    her.main([f"resume={resumed}", "cycles=4"])
    keys = [k for k in her.METRICS if k != "wall_s"]
    a = [{k: r[k] for k in keys} for r in metrics(straight)]
    b = [{k: r[k] for k in keys} for r in metrics(resumed)]
    assert len(a) == 4 and a == b
    goals_a, goals_b = torch.load(straight / "initial_goals.pt"), torch.load(resumed / "initial_goals.pt")
    assert all(torch.equal(x, y) for x, y in zip(goals_a, goals_b, strict=True))
    task = her.build_task(her.load_her_config([f"goals={goals}", f"out={tmp_path / 'unused'}", *SMALL]))
    first, later = goals_a[0], torch.cat(goals_a[1:])
    if goals in STARTS_AT_TARGETS:
        assert bool((first[:, None] == task.targets).all(-1).any(-1).all())  # nothing achieved yet: targets
    assert not bool((later[:, None] == task.targets).all(-1).any(-1).all())  # then goals of their own
    if goals == "vds":
        assert bool(task.layout.is_feasible(torch.cat(goals_a)).all())  # uniform feasible candidates
    if goals == "currot":  # the first particles: goals reached by random actions, near the start
        assert float(first.norm(dim=-1).max()) < 0.5


def test_mega_refuses_rewards_other_than_minus_one_zero(tmp_path):
    her = load("her")
    cfg = her.load_her_config(["goals=mega", f"out={tmp_path / 'run'}", *SMALL])
    maze_like = types.SimpleNamespace(name="PointMaze_UMaze-v3", reward_range=(0.0, 1.0))
    with pytest.raises(SystemExit, match=r"goals=mega: MEGA's reachability cutoff is for the -1 / 0 reward"):
        her.build_mega(cfg, maze_like)


def test_currot_needs_fewer_episodes_per_update_than_particles(tmp_path):
    her = load("her")
    with pytest.raises(SystemExit, match=r"currot.episodes_per_update=50 must be below currot.particles=20"):
        her.main(["goals=currot", "currot.particles=20", f"out={tmp_path / 'run'}", *TINY])
    assert not (tmp_path / "run").exists()
