"""recipes/her.py collector=multisync: TorchRL's MultiSyncCollector in worker processes, goals proposed here.

On the gymnasium id ``dcg/CrossGrid-v0`` (a ``GoalEnvBatch`` like the hand tasks', cheap to step): a run and its
resume, the same run twice, and the goals of the proposer in the batches.
"""

import pytest
import torch

from tests.recipes.recipe_files import load, metrics
from tests.recipes.test_her_recipe import TINY


def _args(tmp_path, *extra):
    targets = tmp_path / "targets.pt"
    if not targets.exists():
        torch.save(
            {"train": torch.tensor([[0.95, 0.0], [0.92, 0.1]]), "validation": torch.tensor([[0.0, 0.05]])}, targets
        )
    tiny = [t for t in TINY if not t.startswith("n_envs")]
    return [
        "env=dcg/CrossGrid-v0",
        f"targets_file={targets}",
        "n_envs=4",
        "workers=2",
        "collector=multisync",
        *tiny,
        *extra,
    ]


def _rows(her, out):
    keys = [k for k in her.METRICS if k != "wall_s"]
    return [{k: r[k] for k in keys} for r in metrics(out)]


def test_multisync_runs_checkpoints_and_resumes(tmp_path):
    her = load("her")
    out = tmp_path / "run"
    her.main(_args(tmp_path, "goals=targets", "cycles=1", "checkpoint_every=1", f"out={out}"))
    assert (out / "checkpoint" / "state.pt").exists()
    her.main([f"resume={out}", "cycles=2"])
    rows = metrics(out)
    assert [int(r["cycle"]) for r in rows] == [1, 2] and [int(r["env_steps"]) for r in rows] == [600, 1200]
    assert 0.0 <= float(rows[-1]["coverage_target"]) <= 1.0 and 0.5 < float(rows[-1]["relabelled"]) < 1.0
    goals = torch.load(out / "initial_goals.pt")  # the training targets, proposed here, started every episode
    targets = torch.tensor([[0.95, 0.0], [0.92, 0.1]])
    assert len(goals) == 2 and all(((g[:, None] == targets).all(-1)).any(-1).all() for g in goals)


@pytest.mark.slow
def test_multisync_resume_continues_exactly_and_a_seed_repeats(tmp_path):
    her = load("her")
    straight, again, resumed = tmp_path / "straight", tmp_path / "again", tmp_path / "resumed"
    her.main(_args(tmp_path, "goals=directed", "cycles=4", f"out={straight}"))
    her.main(_args(tmp_path, "goals=directed", "cycles=4", f"out={again}"))
    her.main(_args(tmp_path, "goals=directed", "cycles=2", f"out={resumed}"))
    her.main([f"resume={resumed}", "cycles=4"])
    a, b, c = (_rows(her, out) for out in (straight, again, resumed))
    assert len(a) == 4 and a == b == c
    goals = [torch.load(out / "initial_goals.pt") for out in (straight, resumed)]
    assert all(torch.equal(x, y) for x, y in zip(*goals, strict=True))


def test_multisync_with_the_envs_own_goals_seeds_them_as_in_process(tmp_path):
    her = load("her")
    multi, single = tmp_path / "multi", tmp_path / "single"
    her.main(_args(tmp_path, "goals=env", "cycles=1", f"out={multi}"))
    her.main(_args(tmp_path, "goals=env", "cycles=1", "collector=env", "workers=1", f"out={single}"))
    goals = torch.load(multi / "initial_goals.pt")[0]  # drawn by the 4 envs (seeds 0-3 over the 2 workers)
    assert goals.shape == (4, 2) and len(torch.unique(goals, dim=0)) == 4
    assert torch.equal(goals, torch.load(single / "initial_goals.pt")[0])  # env i seeded seed + i either way
