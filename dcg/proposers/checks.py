"""The argument checks that the goal proposers share: counts, shares, goal tensors, goal boxes.

Every check returns the validated (and normalised) value or raises a ``TypeError`` / ``ValueError`` whose message
names the argument, so that a proposer's constructor reads as a list of checks.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from tensordict import NestedKey, TensorDictBase

__all__ = [
    "Bound",
    "achieved_goals",
    "as_bound",
    "check_count",
    "check_fraction",
    "check_goals",
    "check_nonnegative",
    "goal_box",
]

Bound = float | int | Sequence[float] | torch.Tensor
"""A corner of a goal box: a number (the same in every dimension) or a ``[goal_dim]`` sequence or tensor."""


def check_count(n: Any, name: str = "n", *, minimum: int = 0) -> int:
    """Return ``n`` as an ``int`` if it is an integer ``>= minimum``, else raise.

    0-d integer tensors and numpy integers (which collectors and masks easily produce) are accepted; a ``bool`` is
    refused.

    Args:
        n (int): the value to check.
        name (str): the argument's name, used in the error messages. Default ``"n"``.

    Keyword Args:
        minimum (int): the smallest value accepted. Default ``0``.

    Raises:
        TypeError: if ``n`` is not an integer.
        ValueError: if ``n < minimum``.

    Examples:
        >>> import torch
        >>> from dcg.proposers import check_count
        >>> check_count(torch.tensor(3), "steps")
        3
        >>> check_count(0, "steps", minimum=1)
        Traceback (most recent call last):
        ...
        ValueError: steps must be an int >= 1, got 0.
    """
    if isinstance(n, bool) or not isinstance(n, int):
        if isinstance(n, torch.Tensor) and n.ndim == 0 and not n.dtype.is_floating_point and n.dtype != torch.bool:
            n = int(n)
        elif type(n).__module__ == "numpy" and hasattr(n, "dtype") and getattr(n.dtype, "kind", "") in "iu":
            n = int(n)
        else:
            raise TypeError(f"{name} must be an int >= {minimum}, got {n!r} of type {type(n).__name__}.")
    if n < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {n}.")
    return n


def check_fraction(value: Any, name: str) -> float:
    """Return ``value`` as a ``float`` if it is a number in ``[0, 1]`` (a share or a probability), else raise.

    Args:
        value (float): the value to check; a ``bool``, a string or NaN is refused.
        name (str): the argument's name, used in the error message.

    Raises:
        ValueError: if ``value`` is not a number in ``[0, 1]``.

    Examples:
        >>> from dcg.proposers import check_fraction
        >>> check_fraction(1, "eps")
        1.0
        >>> check_fraction(1.5, "eps")
        Traceback (most recent call last):
        ...
        ValueError: eps must be a number in [0, 1], got 1.5.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be a number in [0, 1], got {value!r}.")
    return float(value)


def check_nonnegative(value: Any, name: str) -> float:
    """Return ``value`` as a ``float`` if it is a finite number ``>= 0`` (a distance, a standard deviation), else raise.

    Args:
        value (float): the value to check; a ``bool``, a string, NaN or infinity is refused.
        name (str): the argument's name, used in the error message.

    Raises:
        ValueError: if ``value`` is not a finite number ``>= 0``.

    Examples:
        >>> from dcg.proposers import check_nonnegative
        >>> check_nonnegative(0, "noise_std")
        0.0
        >>> check_nonnegative(-0.1, "noise_std")
        Traceback (most recent call last):
        ...
        ValueError: noise_std must be a finite number >= 0, got -0.1.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value < float("inf"):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}.")
    return float(value)


def check_goals(
    goals: Any, name: str, *, goal_dim: int | None = None, allow_empty: bool = False, leading: bool = False
) -> torch.Tensor:
    """Validate a goal tensor and return it as a detached float tensor (same device).

    Args:
        goals (tensor): ``[m, goal_dim]``, or ``[..., goal_dim]`` when ``leading``.
        name (str): the argument's name, used in the error messages.

    Keyword Args:
        goal_dim (int, optional): the required last dimension.
        allow_empty (bool): accept ``m == 0`` rows. Default ``False``.
        leading (bool): accept any number of leading dimensions (they are kept). Default ``False``: exactly 2-D.

    Raises:
        TypeError: if ``goals`` is not a real-valued tensor.
        ValueError: if it is mis-shaped, empty (unless allowed) or has NaN / infinite values.

    Examples:
        >>> import torch
        >>> from dcg.proposers import check_goals
        >>> check_goals(torch.tensor([[1, 2]]), "targets").dtype
        torch.float32
    """
    if not isinstance(goals, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor of shape [m, goal_dim], got {type(goals).__name__}.")
    if (goals.ndim < 1) if leading else (goals.ndim != 2):
        shape = "[..., goal_dim]" if leading else "2-D [m, goal_dim]"
        raise ValueError(f"{name} must be {shape}, got shape {tuple(goals.shape)}.")
    if goals.shape[-1] == 0 or (goal_dim is not None and goals.shape[-1] != goal_dim):
        want = goal_dim if goal_dim is not None else ">= 1"
        raise ValueError(f"{name} must have goal_dim {want} (its last dimension), got shape {tuple(goals.shape)}.")
    if not allow_empty and goals.numel() == 0:
        raise ValueError(f"{name} must hold at least one goal, got shape {tuple(goals.shape)}.")
    if goals.dtype == torch.bool or goals.is_complex():
        raise TypeError(f"{name} must be a real-valued tensor, got dtype {goals.dtype}.")
    goals = goals.detach()
    if not goals.dtype.is_floating_point:
        goals = goals.float()
    finite = torch.isfinite(goals).all(-1)
    if not bool(finite.all()):
        raise ValueError(f"{name} must be finite, got {int((~finite).sum())} goal(s) with NaN or infinite values.")
    return goals


def achieved_goals(batch: Any, key: NestedKey, goal_dim: int, who: str) -> torch.Tensor:
    """The ``key`` entries of a collected ``batch`` (any batch shape) as a checked ``[N, goal_dim]`` CPU tensor.

    Args:
        batch (TensorDictBase): collected data holding ``key`` entries of shape ``[*batch, goal_dim]``.
        key (NestedKey): the entry read.
        goal_dim (int): the required goal size.
        who (str): the caller, named in the error raised when ``key`` is missing.

    Raises:
        TypeError: if ``batch`` is not a TensorDict.
        KeyError: naming ``who``, if ``key`` is missing.
        ValueError: (the errors of :func:`check_goals`) if the goals are mis-shaped or not finite.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from dcg.proposers import achieved_goals
        >>> batch = TensorDict({("next", "achieved_goal"): torch.zeros(2, 3, 2)}, batch_size=[2, 3])
        >>> achieved_goals(batch, ("next", "achieved_goal"), 2, "MyProposer").shape
        torch.Size([6, 2])
    """
    if not isinstance(batch, TensorDictBase):
        raise TypeError(f"batch must be a TensorDictBase, got {type(batch).__name__}.")
    goals = batch.get(key, None)
    if goals is None:
        raise KeyError(f"{who}.observe: the batch has no {key!r} entry.")
    goals = check_goals(goals, f"batch[{key!r}]", goal_dim=goal_dim, allow_empty=True, leading=True)
    return goals.reshape(-1, goal_dim).cpu()


def as_bound(value: Bound, name: str) -> torch.Tensor:
    """A box corner as a finite CPU float tensor, 0-d or ``[goal_dim]``.

    Args:
        value (float or sequence or tensor): the corner.
        name (str): the argument's name, used in the error messages.

    Raises:
        TypeError: if ``value`` is not numeric.
        ValueError: if it has more than one dimension or is not finite.

    Examples:
        >>> from dcg.proposers import as_bound
        >>> as_bound([0, 1], "low").tolist()
        [0.0, 1.0]
    """
    try:
        tensor = torch.as_tensor(value, dtype=torch.float32).detach().cpu()
    except (TypeError, ValueError, RuntimeError) as err:
        raise TypeError(f"{name} must be a number or a 1-D tensor of numbers, got {value!r}.") from err
    if tensor.ndim > 1:
        raise ValueError(f"{name} must be a scalar or a 1-D tensor [goal_dim], got shape {tuple(tensor.shape)}.")
    if not bool(torch.isfinite(tensor).all()):
        raise ValueError(f"{name} must be finite, got {value!r}.")
    return tensor


def goal_box(
    low: Bound, high: Bound, goal_dim: int | None = None, *, strict: bool = False
) -> tuple[torch.Tensor, torch.Tensor, int]:
    """Validate a goal box: ``low`` and ``high`` (scalars or ``[goal_dim]``) as two ``[goal_dim]`` CPU tensors.

    Args:
        low (float or tensor [goal_dim]): the lower corner.
        high (float or tensor [goal_dim]): the upper corner.
        goal_dim (int, optional): the goal size: inferred from a 1-D bound (and checked against it), required when
            both bounds are scalars.

    Keyword Args:
        strict (bool): require ``high > low`` everywhere instead of ``high >= low``. Default ``False``.

    Returns:
        ``(low [goal_dim], high [goal_dim], goal_dim)``.

    Raises:
        ValueError: naming the argument, if the bounds are inconsistent.

    Examples:
        >>> from dcg.proposers import goal_box
        >>> low, high, goal_dim = goal_box(-1, [1.0, 2.0])
        >>> low.tolist(), high.tolist(), goal_dim
        ([-1.0, -1.0], [1.0, 2.0], 2)
    """
    low_t, high_t = as_bound(low, "low"), as_bound(high, "high")
    sizes = {t.shape[0] for t in (low_t, high_t) if t.ndim == 1}
    if len(sizes) > 1:
        raise ValueError(f"low and high must have the same size, got {tuple(low_t.shape)} and {tuple(high_t.shape)}.")
    if sizes:
        (size,) = sizes
        if goal_dim is not None and goal_dim != size:
            raise ValueError(f"goal_dim={goal_dim!r} does not match the size {size} of low/high.")
        goal_dim = size
    elif goal_dim is None:
        raise ValueError("goal_dim is required when low and high are both scalars.")
    low_t, high_t = low_t.expand(goal_dim).clone(), high_t.expand(goal_dim).clone()
    if not bool(((high_t > low_t) if strict else (high_t >= low_t)).all()):
        raise ValueError(
            f"high must be {'>' if strict else '>='} low everywhere, got low={low_t.tolist()}, high={high_t.tolist()}."
        )
    return low_t, high_t, goal_dim
