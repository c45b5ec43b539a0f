"""GoalGAN's goal replay buffer: a set of goals kept at least a minimum distance apart.

GoalGAN replays goals of earlier iterations to prevent forgetting (Held et al., 2018). The published code
(rllab-curriculum's ``StateCollection``, ``coll_eps = 0.3``) keeps a new goal only if it lies farther than a
threshold from every stored goal and from the new goals kept before it, so that the buffer covers the region it
has seen evenly instead of piling up copies of the goals proposed most often.
"""

from __future__ import annotations

import logging
from typing import Any

import torch

from dcg.proposers.checks import check_count, check_goals, check_nonnegative

__all__ = ["GoalBuffer"]

logger = logging.getLogger(__name__)


class GoalBuffer:
    """Stores goals at least ``min_distance`` (Euclidean) from each other.

    :meth:`add` filters new goals greedily, in their order: a goal is stored if its distance to every stored goal,
    including the new goals stored before it, is ``>= min_distance`` (the published code uses ``>``; the two differ
    only at exact ties). With ``capacity``, the oldest goals are evicted to make room (first in, first out).

    Args:
        goal_dim (int): the size of a goal, ``>= 1``.

    Keyword Args:
        min_distance (float): the minimum distance between stored goals, ``>= 0`` (``0`` keeps everything,
            duplicates included).
        capacity (int, optional): the most goals kept, ``>= 1``. Default: unbounded.

    Examples:
        >>> import torch
        >>> from dcg.proposers import GoalBuffer
        >>> buffer = GoalBuffer(2, min_distance=0.3)
        >>> buffer.add(torch.tensor([[0.0, 0.0], [0.1, 0.0], [0.5, 0.0], [0.0, 0.3]]))  # the 2nd is too close
        3
        >>> buffer.goals.tolist()
        [[0.0, 0.0], [0.5, 0.0], [0.0, 0.30000001192092896]]
        >>> buffer.add(torch.tensor([[0.45, 0.1]]))
        0
        >>> buffer.sample(2, generator=torch.Generator().manual_seed(0)).shape
        torch.Size([2, 2])
    """

    def __init__(self, goal_dim: int, *, min_distance: float, capacity: int | None = None) -> None:
        if isinstance(goal_dim, bool) or not isinstance(goal_dim, int) or goal_dim < 1:
            raise ValueError(f"goal_dim must be an int >= 1, got {goal_dim!r}.")
        min_distance = check_nonnegative(min_distance, "min_distance")
        if capacity is not None:
            capacity = check_count(capacity, "capacity")
            if capacity < 1:
                raise ValueError(f"capacity must be an int >= 1 or None, got {capacity}.")
        self.goal_dim = goal_dim
        self.min_distance = min_distance
        self.capacity = capacity
        self._goals = torch.empty(0, goal_dim)

    def __len__(self) -> int:
        return int(self._goals.shape[0])

    @property
    def goals(self) -> torch.Tensor:
        """A copy of the stored goals ``[len, goal_dim]`` (CPU float), oldest first."""
        return self._goals.clone()

    def add(self, goals: torch.Tensor) -> int:
        """Store the goals that keep the buffer ``min_distance`` apart; returns how many were stored.

        The comparison with the goals already stored is vectorised; the greedy pass over the remaining new goals
        loops over them (each compared with the new goals kept so far).

        Args:
            goals (tensor [m, goal_dim]): candidate goals, finite; ``m = 0`` is accepted.

        Raises:
            TypeError / ValueError: if ``goals`` is not a finite ``[m, goal_dim]`` tensor.
        """
        goals = check_goals(goals, "goals", goal_dim=self.goal_dim, allow_empty=True).cpu().float()
        if goals.shape[0] == 0:
            return 0
        if self.min_distance > 0 and len(self) > 0:
            far = torch.cdist(goals, self._goals).amin(-1) >= self.min_distance
            goals = goals[far]
        if self.min_distance > 0 and goals.shape[0] > 1:
            kept = [0]
            for i in range(1, goals.shape[0]):
                if bool((torch.linalg.vector_norm(goals[kept] - goals[i], dim=-1) >= self.min_distance).all()):
                    kept.append(i)
            goals = goals[kept]
        if self.capacity is not None:
            goals = goals[-self.capacity :]
        self._goals = torch.cat([self._goals, goals])
        if self.capacity is not None and len(self) > self.capacity:
            self._goals = self._goals[-self.capacity :].clone()
        logger.debug("%s.add: stored %d goals, %d in all.", type(self).__name__, goals.shape[0], len(self))
        return int(goals.shape[0])

    def sample(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``n`` stored goals, drawn uniformly; without replacement as far as the buffer goes.

        For ``n <= len`` the goals are distinct rows; for ``n > len`` every stored goal appears once and the other
        ``n - len`` are drawn with replacement (the published code returns only ``len`` goals then).

        Args:
            n (int): how many, ``>= 0``.
            generator (torch.Generator, optional): a CPU generator. Default: torch's global RNG.

        Raises:
            ValueError: if ``n >= 1`` and the buffer is empty.
        """
        n = check_count(n)
        if n == 0:
            return torch.empty(0, self.goal_dim)
        size = len(self)
        if size == 0:
            raise ValueError(f"cannot sample {n} goals from an empty {type(self).__name__}.")
        index = torch.randperm(size, generator=generator)[:n]
        if n > size:
            index = torch.cat([index, torch.randint(size, (n - size,), generator=generator)])
        return self._goals[index].clone()

    def clear(self) -> None:
        """Remove every goal."""
        self._goals = torch.empty(0, self.goal_dim)

    # -- checkpointing --------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The stored goals and the settings."""
        return {
            "goals": self._goals.clone(),
            "goal_dim": self.goal_dim,
            "min_distance": self.min_distance,
            "capacity": self.capacity,
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restore the goals of a :meth:`state_dict` (the settings of this buffer are kept, and checked)."""
        if not isinstance(state_dict, dict) or "goals" not in state_dict:
            raise ValueError(f"{type(self).__name__}.load_state_dict expects a dict with 'goals', got {state_dict!r}.")
        goal_dim = state_dict.get("goal_dim", self.goal_dim)
        if goal_dim != self.goal_dim:
            raise ValueError(f"state_dict is for goal_dim={goal_dim}, but this buffer has goal_dim={self.goal_dim}.")
        goals = check_goals(state_dict["goals"], "state_dict['goals']", goal_dim=self.goal_dim, allow_empty=True)
        if self.capacity is not None and goals.shape[0] > self.capacity:
            raise ValueError(f"state_dict holds {goals.shape[0]} goals, more than capacity={self.capacity}.")
        self._goals = goals.cpu().float().clone()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(goal_dim={self.goal_dim}, len={len(self)}, min_distance={self.min_distance}, "
            f"capacity={self.capacity})"
        )
