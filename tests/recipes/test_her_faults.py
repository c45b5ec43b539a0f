"""Fault injection: recipes/her.py killed with SIGKILL at random points (while collecting, updating, evaluating and
writing a checkpoint), five times in a row and resumed after each, ends with the metrics of a straight run.

Each killed run is a forked child of the test process (no interpreter start-up, so the test stays short) that kills
itself with SIGKILL when it reaches the chosen point: the ``k``-th call of the phase in that run, ``k`` drawn among
the calls the run has left (from its checkpoint on), so that the run is killed before it finishes, and a later kill
finds it further on. The last run, left alone, completes it.
"""

import multiprocessing
import os
import pathlib
import random
import signal

import torch
from torchrl.data import TensorDictReplayBuffer

from dcg.harness.checkpoint import checkpoint_folders
from dcg.harness.run_folder import RunFolder
from dcg.modules import HERExploration
from tests.recipes.recipe_files import load, metrics
from tests.recipes.test_her_recipe import TINY

CYCLES = 6
ARGS = [f"cycles={CYCLES}", "keep_checkpoints=2", *TINY]  # TINY checkpoints every 2 cycles: at cycles 2, 4 and 6
CALLS = {  # phase -> its calls per cycle
    "collect": 150,  # exploration steps (3 envs stepped together)
    "update": 4,  # DDPG updates
    "evaluate": 1,  # evaluations
    "checkpoint-buffer": 1 / 2,  # checkpoints: killed once the buffer is dumped, before state.pt is written
    "checkpoint-state": 1 / 2,  # ... with half of state.pt written
    "checkpoint-swap": 1 / 2,  # ... between the renames: the previous checkpoint moved aside, the new one not in place
}
CHECKPOINT_PHASES = [phase for phase in CALLS if phase.startswith("checkpoint")]


def _die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def _install(her, phase: str, k: int) -> None:
    """Patches the recipe (in the child) to kill the process at the ``k``-th call of ``phase``."""
    calls = [0]

    def hit() -> bool:
        calls[0] += 1
        return calls[0] == k

    if phase == "collect":
        forward = HERExploration.forward

        def explore(self, tensordict):
            if hit():
                _die()
            return forward(self, tensordict)

        HERExploration.forward = explore
    elif phase in ("update", "evaluate"):
        name = "update" if phase == "update" else "coverage"  # her.train calls her.update; her.evaluate coverage
        original = getattr(her, name)

        def step(*args, **kwargs):
            if hit():
                _die()
            return original(*args, **kwargs)

        setattr(her, name, step)
    elif phase == "checkpoint-buffer":
        dumps = TensorDictReplayBuffer.dumps

        def dump(self, path):
            dumps(self, path)
            if hit():
                _die()

        TensorDictReplayBuffer.dumps = dump
    elif phase == "checkpoint-state":
        save = torch.save

        def half_save(obj, f, *args, **kwargs):
            save(obj, f, *args, **kwargs)
            if isinstance(f, (str, os.PathLike)) and pathlib.Path(f).name == "state.pt" and hit():
                data = pathlib.Path(f).read_bytes()
                pathlib.Path(f).write_bytes(data[: len(data) // 2])
                _die()

        torch.save = half_save
    elif phase == "checkpoint-swap":
        rename = pathlib.Path.rename

        def swap(self, target):
            if self.name == "checkpoint.tmp" and hit():
                _die()
            return rename(self, target)

        pathlib.Path.rename = swap


def _run(phase: str | None, k: int, argv: list[str]) -> None:
    her = load("her")
    if phase is not None:
        _install(her, phase, k)
    her.main(argv)


def _done(out: pathlib.Path) -> int:
    """The cycle a run in ``out`` would go on from: its newest readable checkpoint's."""
    return RunFolder(out, ["cycle"], step="cycle").load_checkpoint()["cycle"] if checkpoint_folders(out) else 0


def _argv(out: pathlib.Path) -> list[str]:
    """What recipes/sweep.py runs: a resume if the run has a checkpoint, else the run from the start."""
    return [f"resume={out}"] if checkpoint_folders(out) else [*ARGS, f"out={out}"]


def _in_child(phase: str | None, k: int, out: pathlib.Path) -> int:
    child = multiprocessing.get_context("fork").Process(target=_run, args=(phase, k, _argv(out)))
    child.start()
    child.join(timeout=300)
    return child.exitcode


def test_killed_five_times_and_resumed_ends_as_a_straight_run(tmp_path):
    her = load("her")
    straight, killed = tmp_path / "straight", tmp_path / "killed"
    her.main([*ARGS, f"out={straight}"])

    rng = random.Random(12)  # 2 kills before cycle 2, then at 2, 4, 4 (mid-swap)
    phases = ["collect", "update", "evaluate", rng.choice(CHECKPOINT_PHASES), rng.choice(sorted(CALLS))]  # all four
    rng.shuffle(phases)
    points = []
    for phase in phases:
        done = _done(killed)
        k = rng.randint(1, int(CALLS[phase] * (CYCLES - done)))  # among the calls left to make
        points.append((phase, k, done))
        assert _in_child(phase, k, killed) == -signal.SIGKILL, f"the run was not killed at {phase} #{k}: {points}"
    assert _in_child(None, 0, killed) == 0  # left alone, it completes the run

    keys = [k for k in her.METRICS if k != "wall_s"]
    a = [{k: r[k] for k in keys} for r in metrics(straight)]
    b = [{k: r[k] for k in keys} for r in metrics(killed)]
    assert len(a) == CYCLES and a == b, points
    goals_a, goals_b = torch.load(straight / "initial_goals.pt"), torch.load(killed / "initial_goals.pt")
    assert len(goals_b) == CYCLES and all(torch.equal(x, y) for x, y in zip(goals_a, goals_b, strict=True))
    assert [p.name for p in checkpoint_folders(killed)] == ["checkpoint", "checkpoint.cycle4"]
    assert not (killed / "checkpoint.tmp").exists()
