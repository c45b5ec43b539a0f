"""The HER L2 baseline: start episodes at the achieved goal nearest (in L2) to a random target."""

from __future__ import annotations

import logging
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey, unravel_key

from dcg.proposers.checks import achieved_goals, check_count, check_goals
from dcg.proposers.proposer import GoalProposer, ObserveRecord

__all__ = ["NearestAchievedGoalProposer"]

logger = logging.getLogger(__name__)


class NearestAchievedGoalProposer(GoalProposer):
    """Goals chosen among recently achieved goals: the one nearest in L2 to a uniformly drawn target.

    This is the undirected "HER L2" baseline of Directed HER: the same idea of asking the agent to repeat an achieved
    goal that looks promising, with the Euclidean distance to the targets instead of a learned discriminator.

    :meth:`observe` replaces the pool with the achieved goals of the observed batch (a uniform subsample of
    ``pool_size`` of them when there are more). :meth:`propose` draws ``n`` targets uniformly (with replacement)
    and returns, for each, the pool's goal nearest to it (:func:`torch.cdist`, in chunks to bound memory); while the
    pool is empty (before the first :meth:`observe`) it returns the drawn targets themselves.

    Args:
        targets (tensor [m, goal_dim]): the target goals, ``m >= 1``, finite.

    Keyword Args:
        pool_size (int): the most achieved goals kept, ``>= 1``. Default ``10000``.
        achieved_goal_key (NestedKey): the achieved goals in observed batches. Default ``("next", "achieved_goal")``.
        seed (int, optional): seeds the proposer's generator.
        device (torch.device or str, optional): where goals are returned. Default CPU.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from dcg.proposers import NearestAchievedGoalProposer
        >>> proposer = NearestAchievedGoalProposer(torch.tensor([[1.0, 0.0]]), seed=0)
        >>> proposer.propose(1).tolist()  # nothing observed yet: the targets
        [[1.0, 0.0]]
        >>> achieved = torch.tensor([[[0.0, 0.0], [0.5, 0.1], [-0.5, 0.0]]])  # [n_envs=1, T=3, 2]
        >>> _ = proposer.observe(TensorDict({("next", "achieved_goal"): achieved}, [1, 3]))
        >>> proposer.propose(2).tolist()
        [[0.5, 0.10000000149011612], [0.5, 0.10000000149011612]]
    """

    CHUNK = 1 << 22
    """The most distances computed at once by :meth:`propose` (``n_chunk * pool_size``)."""

    def __init__(
        self,
        targets: torch.Tensor,
        *,
        pool_size: int = 10000,
        achieved_goal_key: NestedKey = ("next", "achieved_goal"),
        seed: int | None = None,
        device: torch.device | str | None = None,
    ) -> None:
        targets = check_goals(targets, "targets")
        pool_size = check_count(pool_size, "pool_size")
        if pool_size < 1:
            raise ValueError(f"pool_size must be an int >= 1, got {pool_size}.")
        super().__init__(int(targets.shape[1]), seed=seed, device=device)
        self.targets = targets.cpu().clone()
        self.pool_size = pool_size
        self.achieved_goal_key = unravel_key(achieved_goal_key)
        self.pool = torch.empty(0, self.goal_dim)

    @property
    def num_targets(self) -> int:
        """The number of target goals."""
        return int(self.targets.shape[0])

    def observe(self, batch: TensorDictBase) -> ObserveRecord:
        """Replace the pool with the batch's achieved goals (subsampled to ``pool_size``).

        Args:
            batch (TensorDictBase): collected data of any batch shape with ``achieved_goal_key`` entries
                ``[*batch, goal_dim]``. An empty batch leaves the pool unchanged.

        Raises:
            KeyError: if the batch has no ``achieved_goal_key``.
            ValueError: if the achieved goals are mis-shaped or not finite.
        """
        goals = achieved_goals(batch, self.achieved_goal_key, self.goal_dim, type(self).__name__)
        if goals.shape[0] == 0:
            logger.debug("%s.observe: empty batch, pool unchanged.", type(self).__name__)
            return ObserveRecord()
        if goals.shape[0] > self.pool_size:
            goals = goals[torch.randperm(goals.shape[0], generator=self.generator)[: self.pool_size]]
        self.pool = goals.clone()
        logger.debug("%s.observe: pool of %d achieved goals.", type(self).__name__, self.pool.shape[0])
        return ObserveRecord()

    def _propose(self, n: int) -> torch.Tensor:
        targets = self.targets[torch.randint(self.num_targets, (n,), generator=self.generator)]
        if self.pool.shape[0] == 0:
            return targets
        chunk = max(1, self.CHUNK // self.pool.shape[0])
        index = torch.cat([torch.cdist(part, self.pool).argmin(-1) for part in targets.split(chunk)])
        return self.pool[index]

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state.update(pool=self.pool.clone(), pool_size=self.pool_size, num_targets=self.num_targets)
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        super().load_state_dict(state_dict)
        num_targets = state_dict.get("num_targets", self.num_targets)
        if num_targets != self.num_targets:
            raise ValueError(f"state_dict is for {num_targets} targets, but this proposer has {self.num_targets}.")
        pool = check_goals(
            state_dict.get("pool", self.pool), "state_dict['pool']", goal_dim=self.goal_dim, allow_empty=True
        )
        self.pool = pool.cpu().clone()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(num_targets={self.num_targets}, pool={self.pool.shape[0]}/{self.pool_size}, "
            f"goal_dim={self.goal_dim}, device={self.device})"
        )
