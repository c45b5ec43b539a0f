"""Tests of the shared argument checks of :mod:`dcg.proposers.checks`."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from dcg.proposers import (
    achieved_goals,
    as_bound,
    check_count,
    check_fraction,
    check_goals,
    check_nonnegative,
    goal_box,
)


def test_check_count() -> None:
    assert check_count(np.int32(2), "k") == 2 and check_count(torch.tensor(0)) == 0
    assert check_count(3, "steps", minimum=3) == 3
    with pytest.raises(ValueError, match="steps must be an int >= 1, got 0"):
        check_count(0, "steps", minimum=1)
    for bad in (True, 1.0, torch.tensor(1.0), torch.tensor([1]), "1"):
        with pytest.raises(TypeError, match="k must be an int >= 2"):
            check_count(bad, "k", minimum=2)


def test_check_fraction_and_nonnegative() -> None:
    assert check_fraction(0, "eps") == 0.0 and isinstance(check_fraction(1, "eps"), float)
    for bad in (-0.01, 1.01, float("nan"), True, "0.5", None):
        with pytest.raises(ValueError, match=r"eps must be a number in \[0, 1\]"):
            check_fraction(bad, "eps")
    assert check_nonnegative(2, "noise_std") == 2.0
    for bad in (-1e-9, float("inf"), float("nan"), False, "1"):
        with pytest.raises(ValueError, match="noise_std must be a finite number >= 0"):
            check_nonnegative(bad, "noise_std")


def test_check_goals() -> None:
    goals = torch.tensor([[1, 2], [3, 4]])
    assert check_goals(goals, "g").dtype == torch.float32
    assert check_goals(torch.zeros(2, 3, 2), "g", leading=True).shape == (2, 3, 2)
    assert check_goals(torch.zeros(0, 2), "g", allow_empty=True).shape == (0, 2)
    for bad, error, match in [
        ([[0.0]], TypeError, "g must be a torch.Tensor"),
        (torch.zeros(2), ValueError, "g must be 2-D"),
        (torch.zeros(2, 3), ValueError, "g must have goal_dim 2"),
        (torch.zeros(0, 2), ValueError, "g must hold at least one goal"),
        (torch.zeros(2, 2, dtype=torch.bool), TypeError, "g must be a real-valued tensor"),
        (torch.tensor([[0.0, float("nan")]]), ValueError, r"g must be finite, got 1 goal\(s\)"),
    ]:
        with pytest.raises(error, match=match):
            check_goals(bad, "g", goal_dim=2)


def test_achieved_goals() -> None:
    batch = TensorDict({("next", "achieved_goal"): torch.arange(12.0).reshape(2, 3, 2)}, batch_size=[2, 3])
    assert achieved_goals(batch, ("next", "achieved_goal"), 2, "P").tolist()[-1] == [10.0, 11.0]
    with pytest.raises(KeyError, match=r"P.observe: the batch has no 'position' entry"):
        achieved_goals(batch, "position", 2, "P")
    with pytest.raises(TypeError, match="batch must be a TensorDictBase"):
        achieved_goals({}, "position", 2, "P")


def test_goal_box() -> None:
    low, high, goal_dim = goal_box(0, 1, 3)
    assert low.tolist() == [0.0] * 3 and high.tolist() == [1.0] * 3 and goal_dim == 3
    assert as_bound(torch.tensor([1, 2]), "low").dtype == torch.float32
    for args, kwargs, error, match in [
        ((0, 1), {}, ValueError, "goal_dim is required"),
        (([0, 0], [1, 1, 1]), {}, ValueError, "the same size"),
        (([0, 0], [1, 1], 3), {}, ValueError, "does not match the size 2"),
        ((1, 1, 2), {"strict": True}, ValueError, "high must be > low"),
        ((1, 0, 2), {}, ValueError, "high must be >= low"),
        (("a", 1, 2), {}, TypeError, "low must be a number"),
        ((0, [[1.0]], 1), {}, ValueError, "high must be a scalar or a 1-D tensor"),
        ((0, float("inf"), 1), {}, ValueError, "high must be finite"),
    ]:
        with pytest.raises(error, match=match):
            goal_box(*args, **kwargs)
