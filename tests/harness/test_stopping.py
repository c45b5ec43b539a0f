"""dcg.harness.stopping: the plateau rule against a slow reference, and a stopped run's rows carried to its length."""

import pytest
import torch
import yaml

from dcg.harness.stopping import STOPPED_FILE, carry_past_stop, plateau_reached


def reference_plateau(steps, curves, window, tolerance):
    """The rule written out: the evaluations from the last one at or before ``steps[-1] - window`` on."""
    steps = [float(s) for s in steps]
    starts = [i for i, s in enumerate(steps) if s <= steps[-1] - window]
    if not starts:
        return False
    first = starts[-1]
    return all(max(c[first:]) - min(c[first:]) <= tolerance + 1e-6 for c in ([float(v) for v in c] for c in curves))


def test_plateau_reached_matches_the_reference_on_random_curves():
    gen = torch.Generator().manual_seed(0)
    checked = {True: 0, False: 0}
    for _ in range(500):
        n = int(torch.randint(1, 12, (1,), generator=gen))
        steps = torch.arange(1, n + 1, dtype=torch.float64) * 3
        curves = [torch.randint(95, 101, (n,), generator=gen).double() / 100 for _ in range(2)]
        window, tolerance = float(torch.randint(1, 25, (1,), generator=gen)), [0.0, 0.02, 0.04][_ % 3]
        expected = reference_plateau(steps, curves, window, tolerance)
        assert plateau_reached(steps, curves, window, tolerance) == expected
        checked[expected] += 1
    assert min(checked.values()) > 20  # both answers were tried


def test_plateau_reached_by_hand():
    steps = torch.tensor([3.0, 6.0, 9.0, 12.0, 15.0, 18.0, 21.0, 24.0])
    target = torch.tensor([0.0, 0.2, 0.9, 1.0, 1.0, 1.0, 0.98, 1.0])
    space = torch.tensor([0.1, 0.5, 0.8, 0.9, 0.95, 0.96, 0.96, 0.97])
    assert plateau_reached(steps, [target, space], window=9, tolerance=0.02)  # from iteration 15: both within 0.02
    assert not plateau_reached(steps, [target, space], window=12, tolerance=0.02)  # from 12: space spreads 0.07
    assert not plateau_reached(steps, [target], window=30, tolerance=1.0)  # the evaluations span 21 < 30
    assert plateau_reached(steps, [target], window=21, tolerance=1.0)


def test_plateau_reached_refuses_bad_arguments():
    with pytest.raises(ValueError, match="window must be > 0"):
        plateau_reached(torch.tensor([1.0]), [torch.tensor([1.0])], window=0, tolerance=0.0)
    with pytest.raises(ValueError, match="tolerance >= 0"):
        plateau_reached(torch.tensor([1.0]), [torch.tensor([1.0])], window=1, tolerance=-0.1)


def test_carry_past_stop(tmp_path):
    (tmp_path / "config.yaml").write_text(yaml.safe_dump({"eval_every": 3, "iterations": 100}))
    rows = [
        {"iteration": "3", "env_steps": "337500", "coverage_target": "0.5", "coverage_space": "0.9"},
        {"iteration": "6", "env_steps": "675000", "coverage_target": "1", "coverage_space": "1"},
    ]
    assert carry_past_stop(rows, tmp_path) == rows  # not stopped: as written
    (tmp_path / STOPPED_FILE).write_text(yaml.safe_dump({"iteration": 6, "env_steps": 675000}))
    filled = carry_past_stop(rows, tmp_path)
    assert filled[:2] == rows
    assert [int(r["iteration"]) for r in filled[2:]] == [*range(9, 100, 3), 100]
    assert [float(r["env_steps"]) for r in filled[2:]] == [i * 112500.0 for i in [*range(9, 100, 3), 100]]
    assert {(r["coverage_target"], r["coverage_space"]) for r in filled[2:]} == {("1", "1")}
    assert carry_past_stop([], tmp_path) == []
