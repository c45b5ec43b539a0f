"""The uniform goal proposer: goals drawn uniformly from a box, optionally only from its feasible part."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch

from dcg.proposers.checks import Bound, goal_box
from dcg.proposers.proposer import GoalProposer

__all__ = ["UniformGoalProposer"]


class UniformGoalProposer(GoalProposer):
    """Goals drawn uniformly from the box ``[low, high]``, or from its feasible part by rejection.

    Args:
        low (float or tensor [goal_dim]): the lower corner of the box.
        high (float or tensor [goal_dim]): the upper corner; ``high >= low`` everywhere.

    Keyword Args:
        goal_dim (int, optional): the goal size. Required when both bounds are scalars; otherwise inferred from
            (and checked against) the bounds' shape.
        feasible (callable, optional): ``feasible(points [m, goal_dim]) -> bool [m]``; points where it is ``False``
            are rejected and redrawn, e.g. :meth:`dcg.envs.CROSSGRID.is_feasible <dcg.envs.Layout.is_feasible>`.
            It is called on CPU tensors.
        seed (int, optional): seeds the proposer's generator.
        device (torch.device or str, optional): where goals are returned. Default CPU.

    Examples:
        >>> import torch
        >>> from dcg.envs import CROSSGRID
        >>> from dcg.proposers import UniformGoalProposer
        >>> proposer = UniformGoalProposer(-1, 1, goal_dim=2, feasible=CROSSGRID.is_feasible, seed=0)
        >>> goals = proposer.propose(100)
        >>> goals.shape
        torch.Size([100, 2])
        >>> bool(CROSSGRID.is_feasible(goals).all())
        True
    """

    MAX_ROUNDS = 1000
    """Rejection rounds before :meth:`propose` gives up on finding feasible points."""

    def __init__(
        self,
        low: Bound,
        high: Bound,
        *,
        goal_dim: int | None = None,
        feasible: Callable[[torch.Tensor], torch.Tensor] | None = None,
        seed: int | None = None,
        device: torch.device | str | None = None,
    ) -> None:
        self_low, self_high, goal_dim = goal_box(low, high, goal_dim)
        super().__init__(goal_dim, seed=seed, device=device)
        self.low, self.high = self_low, self_high
        if feasible is not None and not callable(feasible):
            raise TypeError(f"feasible must be a callable points -> bool tensor, got {feasible!r}.")
        self.feasible = feasible

    def _draw(self, m: int) -> torch.Tensor:
        return self.low + (self.high - self.low) * torch.rand(m, self.goal_dim, generator=self.generator)

    def _propose(self, n: int) -> torch.Tensor:
        if self.feasible is None:
            return self._draw(n)
        found: list[torch.Tensor] = []
        have = 0
        for _ in range(self.MAX_ROUNDS):
            candidates = self._draw(2 * (n - have) + 16)
            keep = self.feasible(candidates)
            if (
                not isinstance(keep, torch.Tensor)
                or keep.dtype != torch.bool
                or tuple(keep.shape) != (len(candidates),)
            ):
                got = f"{keep.dtype} {tuple(keep.shape)}" if isinstance(keep, torch.Tensor) else type(keep).__name__
                raise TypeError(
                    f"feasible(points [m, {self.goal_dim}]) must return a bool tensor of shape [m], got {got}."
                )
            found.append(candidates[keep.to(candidates.device)])
            have += found[-1].shape[0]
            if have >= n:
                return torch.cat(found)[:n]
        raise RuntimeError(
            f"{self!r} found only {have} of {n} feasible points in {self.MAX_ROUNDS} rounds of rejection sampling; "
            "is the feasible set (nearly) empty inside [low, high]?"
        )

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state.update(low=self.low.clone(), high=self.high.clone())
        return state

    def __repr__(self) -> str:
        feasible = getattr(self.feasible, "__qualname__", repr(self.feasible)) if self.feasible is not None else None
        return (
            f"{type(self).__name__}(low={self.low.tolist()}, high={self.high.tolist()}, goal_dim={self.goal_dim}, "
            f"feasible={feasible}, device={self.device})"
        )
