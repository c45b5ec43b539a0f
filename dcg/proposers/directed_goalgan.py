"""Directed GoalGAN (thesis section 3.3, Algorithm 3): GoalGAN's goals chosen by a target discriminator.

Each iteration, GoalGAN's goal generation (GAN goals mixed with replayed ones) produces ``k`` candidates; a
:class:`~dcg.modules.TargetDiscriminator` rates them, and the goal set of ``n`` goals takes the ``eps n``
best-rated candidates plus ``(1 - eps) n`` drawn uniformly from the other candidates. After the iteration the
discriminator is trained on the targets (label 1) against the goals used for training (label 0).

**eps.** The thesis's experiments say "the best 0.75 n goals ... and additionally 0.75 n randomly selected goals",
which would be 1.5 n goals; its method text and Algorithm 3 define ``eps n`` best plus ``(1 - eps) n`` random, i.e.
``n`` goals in all. dcg implements the latter (see :func:`~dcg.proposers.select_by_rating`).
"""

from __future__ import annotations

import logging
from typing import Any

import torch

from dcg.modules.discriminator import TargetDiscriminator
from dcg.proposers.checks import Bound, check_count, check_fraction, check_goals
from dcg.proposers.goalgan import GoalGANProposer
from dcg.proposers.proposer import ObserveRecord
from dcg.proposers.target_rating import TargetRating, TargetRatingMixin

__all__ = ["DirectedGoalGANProposer"]

logger = logging.getLogger(__name__)


class DirectedGoalGANProposer(TargetRatingMixin, GoalGANProposer):
    """Directed GoalGAN: each iteration's goal set selected from ``k`` GoalGAN candidates by a target discriminator.

    Everything of :class:`~dcg.proposers.GoalGANProposer` holds, except how the goal set is built (Algorithm 3,
    lines 5-6): ``num_candidates`` goals are generated as GoalGAN's goal set would be (GAN goals with noise, mixed
    ``new_fraction`` : rest with replayed ones), rated with ``discriminator.rate``, and
    :meth:`TargetRating.select <dcg.proposers.TargetRating.select>` keeps ``goals_per_iteration`` of them (as
    :func:`~dcg.proposers.select_by_rating` does). :meth:`observe` does GoalGAN's learning, then (line 10) fits the
    discriminator on the targets (label 1) against the distinct goals of the iteration's ended episodes (the goals
    used for training, label 0), and then builds the next goal set, rated by the updated discriminator.
    :meth:`pretrain` also pretrains the discriminator on the same random-rollout states against the targets
    (line 1, :meth:`TargetDiscriminator.pretrain <dcg.modules.TargetDiscriminator.pretrain>`).

    Args:
        discriminator (TargetDiscriminator): rates goals (``rate(goals) -> [k]``) and, when ``train_discriminator``,
            learns (``fit``, ``pretrain``).
        targets (tensor [m, goal_dim]): the target goals, ``m >= 1``, finite.

    Keyword Args:
        low (float or tensor [goal_dim]): the lower corner of the goal box.
        high (float or tensor [goal_dim]): the upper corner.
        eps (float): the share of best-rated goals, in ``[0, 1]``. Default ``0.75`` (thesis).
        num_candidates (int, optional): ``k``, ``>= goals_per_iteration``. Default ``2 * goals_per_iteration`` (the
            thesis does not give ``k``; 300 for 150 goals, as many as the published GoalGAN generates).
        train_discriminator (bool): fit the discriminator in :meth:`observe` and :meth:`pretrain`. Default ``True``.
        discriminator_steps (int): optimizer steps per fit, ``>= 1``. Default ``100``.
        discriminator_batch_size (int): the discriminator's minibatch size, ``>= 2``. Default ``128``.
        **kwargs: the other keyword arguments of :class:`~dcg.proposers.GoalGANProposer` (``goal_dim``, ``gan``,
            ``goals_per_iteration``, ``r_min``, ``r_max``, ``seed``, ``device``, ...).

    Attributes:
        rating (TargetRating): the discriminator with its targets and training settings.
        last_fit (dict or None): the statistics of the latest discriminator fit.

    Examples:
        >>> import torch
        >>> from dcg.modules import TargetDiscriminator
        >>> from dcg.proposers import DirectedGoalGANProposer
        >>> _ = torch.manual_seed(0)
        >>> targets = torch.tensor([[0.95, 0.0], [0.92, 0.1]])
        >>> proposer = DirectedGoalGANProposer(
        ...     TargetDiscriminator(2), targets, low=-1.0, high=1.0, goals_per_iteration=8, gan_iterations=5, seed=0
        ... )
        >>> states = 0.05 * torch.randn(32, 2)  # reached by short random rollouts from the origin
        >>> _ = proposer.pretrain(states)
        >>> proposer.propose(8).shape
        torch.Size([8, 2])
        >>> proposer.goal_set_is_best.sum().item()  # round(0.75 * 8) best-rated of 16 candidates
        6
    """

    def __init__(
        self,
        discriminator: TargetDiscriminator,
        targets: torch.Tensor,
        *,
        low: Bound,
        high: Bound,
        eps: float = 0.75,
        num_candidates: int | None = None,
        train_discriminator: bool = True,
        discriminator_steps: int = 100,
        discriminator_batch_size: int = 128,
        **kwargs: Any,
    ) -> None:
        rating = TargetRating(
            discriminator,
            check_goals(targets, "targets").float(),  # GoalGAN's goals are float32
            train_discriminator=train_discriminator,
            discriminator_steps=discriminator_steps,
            discriminator_batch_size=discriminator_batch_size,
        )
        self.rating = rating
        self.eps = check_fraction(eps, "eps")
        kwargs.setdefault("goal_dim", rating.goal_dim)
        super().__init__(low, high, **kwargs)
        if self.goal_dim != rating.goal_dim:
            raise ValueError(f"goal_dim mismatch: targets have goal_dim {rating.goal_dim}, the box {self.goal_dim}.")
        if num_candidates is None:
            num_candidates = 2 * self.goals_per_iteration
        self.num_candidates = check_count(num_candidates, "num_candidates")
        if self.num_candidates < self.goals_per_iteration:
            raise ValueError(
                f"num_candidates must be >= goals_per_iteration ({self.goals_per_iteration}), got {num_candidates}."
            )
        self._goal_set_ratings = torch.empty(0)
        self._goal_set_best = torch.empty(0, dtype=torch.bool)

    # -- the goal set ---------------------------------------------------------------------------------------------
    def _build_goal_set(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        candidates, is_new = super()._build_goal_set(self.num_candidates)
        ratings = self.rating.rate(self.denormalize(candidates))
        index = self.rating.select(ratings, n, self.eps, generator=self.generator)
        self._goal_set_ratings = ratings[index]
        self._goal_set_best = torch.arange(n) < self.rating.num_best(n, self.eps)
        return candidates[index], is_new[index]

    @property
    def goal_set_ratings(self) -> torch.Tensor:
        """The discriminator's ratings ``[goals_per_iteration]`` of :attr:`goal_set`, at selection time."""
        if self._goal_set is None:
            self.refresh()
        return self._goal_set_ratings.clone()

    @property
    def goal_set_is_best(self) -> torch.Tensor:
        """Whether each goal of :attr:`goal_set` was selected as best-rated (``True``) or uniformly (``False``)."""
        if self._goal_set is None:
            self.refresh()
        return self._goal_set_best.clone()

    # -- learning -------------------------------------------------------------------------------------------------
    def _learn(self, goals: torch.Tensor, labels: torch.Tensor) -> dict[str, float] | None:
        super()._learn(goals, labels)
        return self.rating.fit(goals, generator=self.generator)

    def _pretrain(self, states: torch.Tensor, iterations: int) -> ObserveRecord:
        record = super()._pretrain(states, iterations)
        return ObserveRecord(gan=record.gan, fit=self.rating.pretrain(states, generator=self.generator))

    # -- checkpointing --------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state.update(goal_set_ratings=self._goal_set_ratings.clone(), goal_set_best=self._goal_set_best.clone())
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        super().load_state_dict(state_dict)
        self._goal_set_ratings = state_dict.get("goal_set_ratings", torch.empty(0)).clone()
        self._goal_set_best = state_dict.get("goal_set_best", torch.empty(0, dtype=torch.bool)).clone()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(goal_dim={self.goal_dim}, num_targets={self.num_targets}, eps={self.eps}, "
            f"num_candidates={self.num_candidates}, goals_per_iteration={self.goals_per_iteration}, "
            f"buffer={len(self.buffer)}, device={self.device})"
        )
