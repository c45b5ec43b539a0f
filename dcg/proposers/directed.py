"""Directed HER (thesis section 3.4, Algorithm 4): initial goals chosen among achieved goals by a target discriminator.

After every collection iteration, each trajectory contributes its *best* achieved goal, the one the target
discriminator rates highest; these goals form the goal set of the next iteration. Episodes then start with a target
goal with probability ``eps`` and otherwise with a goal of the set, drawn uniformly (Directed HER) or with
probability proportional to its rating (Directed HER Prio, eq. 3.1).
"""

from __future__ import annotations

import logging
import math
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey, unravel_key

from dcg.modules.discriminator import TargetDiscriminator
from dcg.proposers.checks import achieved_goals, check_fraction, check_goals
from dcg.proposers.proposer import GoalProposer, ObserveRecord
from dcg.proposers.target_rating import TargetRating, TargetRatingMixin
from dcg.trajectories import collector_mask, trajectory_ids

__all__ = ["DirectedHERProposer", "best_per_trajectory"]

logger = logging.getLogger(__name__)


def best_per_trajectory(scores: torch.Tensor, traj_ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """For every trajectory, the row with the highest score (the first such row on ties); vectorised.

    Args:
        scores (tensor [N]): a finite score per row.
        traj_ids (tensor [N]): an integer trajectory id per row; rows of a trajectory need not be contiguous.

    Returns:
        ``(ids, rows)``: the distinct trajectory ids ``[G]`` in increasing order and, for each, the index ``[G]`` of
        its best row.

    Examples:
        >>> import torch
        >>> from dcg.proposers import best_per_trajectory
        >>> scores = torch.tensor([0.1, 0.7, 0.3, 0.9, 0.2])
        >>> traj_ids = torch.tensor([4, 4, 2, 2, 4])
        >>> ids, rows = best_per_trajectory(scores, traj_ids)
        >>> ids.tolist(), rows.tolist()
        ([2, 4], [3, 1])
    """
    if scores.ndim != 1 or traj_ids.shape != scores.shape:
        raise ValueError(
            f"scores and traj_ids must be 1-D of the same length, got {tuple(scores.shape)} and "
            f"{tuple(traj_ids.shape)}."
        )
    ids, inverse = torch.unique(traj_ids, return_inverse=True)
    n, g = scores.shape[0], ids.shape[0]
    best = torch.full((g,), -math.inf, dtype=scores.dtype, device=scores.device)
    best = best.scatter_reduce(0, inverse, scores, reduce="amax")
    is_best = scores == best[inverse]
    rows = torch.arange(n, device=scores.device)
    first = torch.full((g,), n, dtype=torch.long, device=scores.device)
    first = first.scatter_reduce(0, inverse[is_best], rows[is_best], reduce="amin")
    return ids, first


class DirectedHERProposer(TargetRatingMixin, GoalProposer):
    """Directed HER's initial goals: the best-rated achieved goal of each trajectory of the last iteration.

    :meth:`observe` (call it with each collected batch, before training on it) does lines 8-13 of Algorithm 4:

    1. if ``train_discriminator``, fit the discriminator (:meth:`TargetDiscriminator.fit
       <dcg.modules.TargetDiscriminator.fit>`, ``discriminator_steps`` steps) on the targets (label 1) against all
       achieved goals of the batch (label 0);
    2. rate every achieved goal with the discriminator and keep, per trajectory (grouped by ``traj_key``), the
       best-rated one;
    3. these goals **replace** the goal set ("the goals of the previous iteration"), and their ratings are stored.

    The order differs from Algorithm 4, which rates with the discriminator of the previous iteration and trains it
    afterwards: here the goals are rated by the discriminator that has just seen them as negatives, so the rating
    reflects the latest frontier of the policy. Pass ``train_discriminator=False`` to train the discriminator
    elsewhere (then the order is yours).

    :meth:`propose` draws every goal independently: with probability ``eps`` a uniform target, otherwise a goal of
    the set, uniformly (``prio=False``) or with probability ``D(g) / sum_g' D(g')`` (``prio=True``, eq. 3.1). Prio
    uses the ratings **stored at observe time** (no re-rating at propose time: proposals stay cheap, reproducible
    from the proposer's state alone, and consistent with the discriminator that chose the set). Before the first
    :meth:`observe` (empty goal set) all goals are targets, as in line 2 of Algorithm 4.

    Trajectories are told apart by ``traj_key`` (TorchRL collectors write ``("collector", "traj_ids")``); batches
    without it (e.g. an :meth:`~torchrl.envs.EnvBase.rollout` of shape ``[n_envs, T]``) are split into trajectories
    at the ``("next", "done")`` flags along the last batch dimension (:func:`dcg.trajectories.trajectory_ids`). When
    the batch has a ``mask_key`` entry (collectors with ``split_trajs=True``), padded rows are ignored.

    Pretrain the discriminator before the first collection with :meth:`pretrain` (the recipes' ``pretrain_steps``).
    Show the proposer every collected batch (:meth:`observe`, or ``Collector(..., postproc=proposer.as_postproc())``):
    unobserved it proposes only targets, and :class:`~dcg.transforms.ResetGoal` warns.

    The discriminator, its targets and its training live in :attr:`rating` (a
    :class:`~dcg.proposers.TargetRating`), which also draws the Prio samples.

    Args:
        discriminator (TargetDiscriminator): rates goals (``rate(goals [N, goal_dim]) -> [N]`` in ``(0, 1)``) and,
            when ``train_discriminator``, learns (``fit(targets, negatives, steps=..., batch_size=...,
            generator=...)``). Any object with these methods works.
        targets (tensor [m, goal_dim]): the target goals, ``m >= 1``, finite.

    Keyword Args:
        eps (float): the probability of a target goal, in ``[0, 1]``. Default ``0.2``.
        prio (bool): sample the goal set proportionally to the ratings (Directed HER Prio). Default ``False``.
        train_discriminator (bool): fit the discriminator in :meth:`observe`. Default ``True``.
        discriminator_steps (int): optimizer steps per :meth:`observe`, ``>= 1``. Default ``100``.
        discriminator_batch_size (int): the discriminator's minibatch size, ``>= 2``. Default ``128``.
        achieved_goal_key (NestedKey): the achieved goals in observed batches. Default ``("next", "achieved_goal")``.
        traj_key (NestedKey): the trajectory ids in observed batches. Default ``("collector", "traj_ids")``.
        done_key (NestedKey): the done flags used when ``traj_key`` is absent. Default ``("next", "done")``.
        mask_key (NestedKey): the collector's mask of valid rows. Default ``("collector", "mask")``.
        seed (int, optional): seeds the proposer's generator (goal draws and the discriminator's minibatches).
        device (torch.device or str, optional): where goals are returned. Default CPU.

    Attributes:
        rating (TargetRating): the discriminator with its targets and training settings.
        last_fit (dict or None): the statistics of the latest discriminator fit (see ``fit``).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from dcg.modules import TargetDiscriminator
        >>> from dcg.proposers import DirectedHERProposer
        >>> _ = torch.manual_seed(0)
        >>> targets = torch.tensor([[0.95, 0.0], [0.9, 0.1]])
        >>> proposer = DirectedHERProposer(TargetDiscriminator(2), targets, eps=0.2, seed=0)
        >>> bool((proposer.propose(4)[:, None] == targets).all(-1).any(-1).all())  # targets before any observe
        True
        >>> x = torch.linspace(0, 0.8, 10)
        >>> achieved = torch.stack([torch.stack([x, torch.zeros(10)], -1), torch.stack([-x, torch.zeros(10)], -1)])
        >>> traj_ids = torch.tensor([[0], [1]]).expand(2, 10)
        >>> batch = TensorDict(
        ...     {("next", "achieved_goal"): achieved, ("collector", "traj_ids"): traj_ids}, batch_size=[2, 10]
        ... )
        >>> record = proposer.observe(batch)  # trains the discriminator, then keeps the best goal of each trajectory
        >>> sorted(record.fit) == sorted(proposer.last_fit) and record.goals.shape == (2, 2)
        True
        >>> proposer.last_goal_set.shape
        torch.Size([2, 2])
        >>> proposer.last_goal_set[0].tolist()  # the first trajectory's goal closest to the targets
        [0.800000011920929, 0.0]
    """

    def __init__(
        self,
        discriminator: TargetDiscriminator,
        targets: torch.Tensor,
        *,
        eps: float = 0.2,
        prio: bool = False,
        train_discriminator: bool = True,
        discriminator_steps: int = 100,
        discriminator_batch_size: int = 128,
        achieved_goal_key: NestedKey = ("next", "achieved_goal"),
        traj_key: NestedKey = ("collector", "traj_ids"),
        done_key: NestedKey = ("next", "done"),
        mask_key: NestedKey = ("collector", "mask"),
        seed: int | None = None,
        device: torch.device | str | None = None,
    ) -> None:
        rating = TargetRating(
            discriminator,
            targets,
            train_discriminator=train_discriminator,
            discriminator_steps=discriminator_steps,
            discriminator_batch_size=discriminator_batch_size,
        )
        self.rating = rating
        self.eps = check_fraction(eps, "eps")
        super().__init__(rating.goal_dim, seed=seed, device=device)
        self.prio = bool(prio)
        self.achieved_goal_key = unravel_key(achieved_goal_key)
        self.traj_key = unravel_key(traj_key)
        self.done_key = unravel_key(done_key)
        self.mask_key = unravel_key(mask_key)
        self._goal_set = torch.empty(0, self.goal_dim)
        self._ratings = torch.empty(0)

    # -- the goal set ---------------------------------------------------------------------------------------------
    @property
    def last_goal_set(self) -> torch.Tensor:
        """A copy of the current goal set ``[G, goal_dim]`` (CPU; ``G = 0`` before the first observe), for plots."""
        return self._goal_set.clone()

    @property
    def last_ratings(self) -> torch.Tensor:
        """A copy of the goal set's ratings ``[G]``, as given by the discriminator at observe time."""
        return self._ratings.clone()

    # -- observing ------------------------------------------------------------------------------------------------
    def observe(self, batch: TensorDictBase) -> ObserveRecord:
        """Fit the discriminator (if ``train_discriminator``) and replace the goal set by each trajectory's best goal.

        Returns:
            an :class:`~dcg.proposers.ObserveRecord` with the fit's statistics (``fit``), the new goal set
            (``goals``) and its ratings (``ratings``); empty for an empty batch.

        Args:
            batch (TensorDictBase): a collector's batch, ``[n_envs, T]`` or flat ``[N]``, with ``achieved_goal_key``
                and ``traj_key`` (or ``done_key``). An empty batch leaves everything unchanged.

        Raises:
            KeyError: if a needed entry is missing.
            ValueError: if the achieved goals are mis-shaped or not finite.
            RuntimeError: if the discriminator returns ratings of the wrong shape or non-finite ones.
        """
        goals = achieved_goals(batch, self.achieved_goal_key, self.goal_dim, type(self).__name__)
        n = goals.shape[0]
        if n == 0:
            logger.debug("%s.observe: empty batch, goal set unchanged.", type(self).__name__)
            return ObserveRecord()
        traj_ids = trajectory_ids(
            batch, n, traj_key=self.traj_key, done_key=self.done_key, who=f"{type(self).__name__}.observe"
        )
        keep = collector_mask(batch, n, mask_key=self.mask_key)
        if keep is not None:
            goals, traj_ids = goals[keep], traj_ids[keep]
            if goals.shape[0] == 0:
                return ObserveRecord()
        fit = self.rating.fit(goals, generator=self.generator)
        ratings = self.rating.rate(goals)
        _, rows = best_per_trajectory(ratings, traj_ids)
        self._goal_set = goals[rows].clone()
        self._ratings = ratings[rows].clone()
        logger.debug(
            "%s.observe: %d achieved goals, %d trajectories, mean rating %.3f.",
            type(self).__name__,
            goals.shape[0],
            rows.shape[0],
            float(self._ratings.mean()),
        )
        return ObserveRecord(fit=fit, goals=self._goal_set.clone(), ratings=self._ratings.clone())

    def pretrain(self, states: torch.Tensor, *, steps: int | None = None) -> ObserveRecord:
        """Pretrain the discriminator on the targets against ``states`` the initial policy reaches, before any data.

        Without it the first :meth:`observe` fits a discriminator that has never seen the targets, and its first
        ratings are near chance. ``recipes/her.py`` does this with the achieved goals of ``pretrain_rollouts``
        random rollouts and ``pretrain_steps`` optimizer steps (``discriminator:`` in ``recipes/configs/her.yaml``).
        Uses the discriminator's ``pretrain(states, targets, ...)`` when it has one (the
        :class:`~dcg.modules.TargetDiscriminator` does), else ``fit(targets, states, ...)``; nothing without
        ``train_discriminator``.

        Args:
            states (tensor [k, goal_dim]): achieved goals of the initial policy (e.g. random rollouts).

        Keyword Args:
            steps (int, optional): optimizer steps. Default ``discriminator_steps``.

        Returns:
            an :class:`~dcg.proposers.ObserveRecord` with the statistics in ``fit`` (``None`` without
            ``train_discriminator``).

        Examples:
            >>> import torch
            >>> from dcg.envs import CROSSGRID
            >>> from dcg.modules import TargetDiscriminator
            >>> from dcg.proposers import DirectedHERProposer
            >>> proposer = DirectedHERProposer(TargetDiscriminator(2), CROSSGRID.targets(50), seed=0)
            >>> record = proposer.pretrain(CROSSGRID.sample_uniform(500), steps=200)
            >>> record.fit["accuracy"] > 0.5
            True
        """
        states = check_goals(states, "states", goal_dim=self.goal_dim).cpu().float()
        return ObserveRecord(fit=self.rating.pretrain(states, generator=self.generator, steps=steps))

    # -- proposing ------------------------------------------------------------------------------------------------
    def _propose(self, n: int) -> torch.Tensor:
        from_targets = torch.rand(n, generator=self.generator) < self.eps
        target_goals = self.targets[torch.randint(self.num_targets, (n,), generator=self.generator)]
        if self._goal_set.shape[0] == 0:
            return target_goals
        index = self.rating.sample(self._ratings, n, generator=self.generator, proportional=self.prio)
        return torch.where(from_targets.unsqueeze(-1), target_goals, self._goal_set[index])

    # -- checkpointing --------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state.update(goal_set=self._goal_set.clone(), ratings=self._ratings.clone())
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        super().load_state_dict(state_dict)
        goal_set = check_goals(
            state_dict.get("goal_set", self._goal_set),
            "state_dict['goal_set']",
            goal_dim=self.goal_dim,
            allow_empty=True,
        )
        ratings = torch.as_tensor(state_dict.get("ratings", self._ratings)).float()
        if ratings.shape != (goal_set.shape[0],):
            raise ValueError(
                f"state_dict['ratings'] must have shape ({goal_set.shape[0]},), got {tuple(ratings.shape)}."
            )
        self._goal_set, self._ratings = goal_set.cpu().clone(), ratings.cpu().clone()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(num_targets={self.num_targets}, goal_set={self._goal_set.shape[0]}, "
            f"eps={self.eps}, prio={self.prio}, train_discriminator={self.train_discriminator}, device={self.device})"
        )
