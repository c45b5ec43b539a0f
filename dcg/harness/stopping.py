"""Stopping a run before its length once its curves are flat, and reading such a run as if it had gone on.

GoalGAN's recipe stops a run with ``stop_on_plateau=<iterations>`` once both its coverage curves stayed within
``plateau_tolerance`` for that many iterations (:func:`plateau_reached`); it writes its checkpoint at that iteration
and :data:`STOPPED_FILE` beside it. ``recipes/sweep.py`` counts such a run as done, and
:func:`dcg.analysis.runs.load_runs` carries its last evaluation to the run's configured length
(:func:`carry_past_stop`), so that verdicts and plots compare it over the same budget as the runs that went on.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch
import yaml

__all__ = ["STOPPED_FILE", "carry_past_stop", "plateau_reached"]

STOPPED_FILE = "stopped.yaml"
"""The file a recipe writes into a run folder when it stops the run on a plateau: the iteration, env steps and rule."""


def plateau_reached(steps: torch.Tensor, values: Sequence[torch.Tensor], window: float, tolerance: float) -> bool:
    """Whether every curve has stayed within ``tolerance`` (its largest minus its smallest value) over the last
    ``window`` steps: from the last evaluation at or before ``steps[-1] - window`` to the newest one.

    Args:
        steps (Tensor): the evaluations' steps (iterations), increasing.
        values (sequence of Tensor): the curves, each of ``steps``' length.
        window (float): how many steps the curves must have been flat for.
        tolerance (float): the largest spread a flat curve may have (give or take 1e-6, for float rounding).

    Returns:
        ``False`` while the evaluations span less than ``window`` steps.

    Examples:
        >>> import torch
        >>> steps = torch.tensor([3.0, 6.0, 9.0, 12.0, 15.0])
        >>> flat = torch.tensor([0.5, 1.0, 1.0, 0.99, 1.0])
        >>> plateau_reached(steps, [flat], window=9, tolerance=0.02), plateau_reached(steps, [flat], 12, 0.02)
        (True, False)
    """
    steps = torch.as_tensor(steps, dtype=torch.float64)
    if window <= 0 or tolerance < 0:
        raise ValueError(f"window must be > 0 and tolerance >= 0, got {window!r} and {tolerance!r}.")
    if len(steps) == 0 or steps[0] > steps[-1] - window:
        return False
    first = int((steps <= steps[-1] - window).nonzero().max())
    return all(float(v[first:].max() - v[first:].min()) <= tolerance + 1e-6 for v in map(torch.as_tensor, values))


def carry_past_stop(rows: list[dict[str, str]], run_dir: Path) -> list[dict[str, str]]:
    """``rows`` (``metrics.csv``'s, as read by ``csv.DictReader``) of the run in ``run_dir``; if it stopped on a
    plateau (its :data:`STOPPED_FILE`), with its last row repeated at each evaluation it skipped: at every
    ``eval_every``-th iteration of its ``config.yaml`` up to ``iterations``, env steps in proportion to the iteration.

    Examples:
        >>> import tempfile, pathlib, yaml
        >>> run = pathlib.Path(tempfile.mkdtemp())
        >>> _ = (run / "config.yaml").write_text(yaml.safe_dump({"eval_every": 3, "iterations": 10}))
        >>> _ = (run / STOPPED_FILE).write_text(yaml.safe_dump({"iteration": 6}))
        >>> rows = [{"iteration": "6", "env_steps": "60", "coverage_target": "1.0"}]
        >>> [(r["iteration"], r["env_steps"]) for r in carry_past_stop(rows, run)]
        [('6', '60'), ('9', '90'), ('10', '100')]
    """
    if not rows or not (run_dir / STOPPED_FILE).exists() or "iteration" not in rows[-1]:
        return rows
    cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
    last = rows[-1]
    done, per_iteration = int(last["iteration"]), float(last["env_steps"]) / int(last["iteration"])
    every, length = cfg["eval_every"], cfg["iterations"]
    later = [i for i in range(done + 1, length + 1) if i % every == 0 or i == length]
    return rows + [last | {"iteration": str(i), "env_steps": f"{i * per_iteration:g}"} for i in later]
