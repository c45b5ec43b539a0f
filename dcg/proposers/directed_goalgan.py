"""Directed GoalGAN (thesis section 3.3, Algorithm 3): GoalGAN's goals chosen by a target discriminator.

Each iteration, GoalGAN's goal generation (GAN goals mixed with replayed ones) produces ``k`` candidates; a
:class:`~dcg.modules.TargetDiscriminator` rates them, and the goal set of ``n`` goals takes the ``eps n``
best-rated candidates plus ``(1 - eps) n`` drawn uniformly from the other candidates. After the iteration the
discriminator is trained on the targets (label 1) against the goals used for training (label 0).

**eps.** The thesis's experiments say "the best 0.75 n goals ... and additionally 0.75 n randomly selected goals",
which would be 1.5 n goals; its method text and Algorithm 3 define ``eps n`` best plus ``(1 - eps) n`` random, i.e.
``n`` goals in all. dcg implements the latter (see :func:`select_by_rating`).
"""

from __future__ import annotations

import logging
import math
from typing import Any

import torch

from dcg.modules.discriminator import TargetDiscriminator
from dcg.proposers.directed import check_discriminator, check_eps
from dcg.proposers.fixed import check_goals
from dcg.proposers.goalgan import GoalGANProposer
from dcg.proposers.proposer import check_count
from dcg.proposers.uniform import Bound

__all__ = ["DirectedGoalGANProposer", "check_eps", "select_by_rating"]

logger = logging.getLogger(__name__)


def _select_index(ratings: torch.Tensor, n: int, eps: float, generator: torch.Generator | None) -> torch.Tensor:
    k = ratings.shape[0]
    m = int(math.floor(eps * n + 0.5))
    order = torch.argsort(ratings.cpu(), descending=True, stable=True)
    rest = order[m:]
    pick = torch.randperm(k - m, generator=generator)[: n - m]
    return torch.cat([order[:m], rest[pick]])


def select_by_rating(
    candidates: torch.Tensor,
    ratings: torch.Tensor,
    n: int,
    eps: float,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Directed GoalGAN's ``sample_by_rating``: the ``eps n`` best-rated candidates and ``(1 - eps) n`` others.

    Exactly ``m = round(eps * n)`` (rounded half up) candidates with the highest ratings (ties: the earlier
    candidate first), followed by ``n - m`` drawn uniformly without replacement from the other ``k - m``; no
    candidate is taken twice.

    Args:
        candidates (tensor [k, goal_dim]): the candidate goals.
        ratings (tensor [k]): their ratings, finite.
        n (int): how many to select, ``0 <= n <= k``.
        eps (float): the share of best-rated goals, in ``[0, 1]``.
        generator (torch.Generator, optional): a CPU generator for the uniform part. Default: torch's global RNG.

    Returns:
        the selected goals ``[n, goal_dim]``: the best-rated first (in decreasing rating), then the uniform ones.

    Raises:
        ValueError: if ``eps`` is outside ``[0, 1]``, ``n > k``, or the shapes do not match.

    Examples:
        >>> import torch
        >>> from dcg.proposers import select_by_rating
        >>> candidates = torch.arange(6.0).unsqueeze(-1)
        >>> ratings = torch.tensor([0.1, 0.9, 0.3, 0.8, 0.2, 0.0])
        >>> selected = select_by_rating(candidates, ratings, 4, 0.5, torch.Generator().manual_seed(0))
        >>> selected[:2, 0].tolist()  # the two best
        [1.0, 3.0]
        >>> bool(torch.isin(selected[2:, 0], torch.tensor([0.0, 2.0, 4.0, 5.0])).all())  # two of the others
        True
    """
    eps = check_eps(eps)
    n = check_count(n)
    if not isinstance(candidates, torch.Tensor) or candidates.ndim != 2:
        shape = tuple(candidates.shape) if isinstance(candidates, torch.Tensor) else type(candidates).__name__
        raise ValueError(f"candidates must be a 2-D tensor [k, goal_dim], got {shape}.")
    k = candidates.shape[0]
    if not isinstance(ratings, torch.Tensor) or ratings.shape != (k,):
        shape = tuple(ratings.shape) if isinstance(ratings, torch.Tensor) else type(ratings).__name__
        raise ValueError(f"ratings must have shape ({k},) (one per candidate), got {shape}.")
    if not bool(torch.isfinite(ratings).all()):
        raise ValueError("ratings must be finite.")
    if n > k:
        raise ValueError(f"n must be <= the number of candidates ({k}), got n={n}.")
    if generator is not None and not isinstance(generator, torch.Generator):
        raise TypeError(f"generator must be a torch.Generator or None, got {generator!r}.")
    return candidates[_select_index(ratings, n, eps, generator).to(candidates.device)]


class DirectedGoalGANProposer(GoalGANProposer):
    """Directed GoalGAN: each iteration's goal set selected from ``k`` GoalGAN candidates by a target discriminator.

    Everything of :class:`~dcg.proposers.GoalGANProposer` holds, except how the goal set is built (Algorithm 3,
    lines 5-6): ``num_candidates`` goals are generated as GoalGAN's goal set would be (GAN goals with noise, mixed
    ``new_fraction`` : rest with replayed ones), rated with ``discriminator.rate``, and :func:`select_by_rating`
    keeps ``goals_per_iteration`` of them. :meth:`observe` does GoalGAN's learning, then (line 10) fits the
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
        targets = check_goals(targets, "targets")
        check_discriminator(discriminator, targets.shape[1], train=train_discriminator)
        self.eps = check_eps(eps)
        self.discriminator_steps = check_count(discriminator_steps, "discriminator_steps")
        if self.discriminator_steps < 1:
            raise ValueError(f"discriminator_steps must be an int >= 1, got {discriminator_steps}.")
        self.discriminator_batch_size = check_count(discriminator_batch_size, "discriminator_batch_size")
        if self.discriminator_batch_size < 2:
            raise ValueError(f"discriminator_batch_size must be an int >= 2, got {discriminator_batch_size}.")
        kwargs.setdefault("goal_dim", int(targets.shape[1]))
        super().__init__(low, high, **kwargs)
        if self.goal_dim != targets.shape[1]:
            raise ValueError(f"goal_dim mismatch: targets have goal_dim {targets.shape[1]}, the box {self.goal_dim}.")
        if num_candidates is None:
            num_candidates = 2 * self.goals_per_iteration
        self.num_candidates = check_count(num_candidates, "num_candidates")
        if self.num_candidates < self.goals_per_iteration:
            raise ValueError(
                f"num_candidates must be >= goals_per_iteration ({self.goals_per_iteration}), got {num_candidates}."
            )
        self.discriminator = discriminator
        self.targets = targets.cpu().float().clone()
        self.train_discriminator = bool(train_discriminator)
        self._goal_set_ratings = torch.empty(0)
        self._goal_set_best = torch.empty(0, dtype=torch.bool)
        self.last_fit: dict[str, float] | None = None

    @property
    def num_targets(self) -> int:
        """The number of target goals."""
        return int(self.targets.shape[0])

    # -- the goal set ---------------------------------------------------------------------------------------------
    def _rate(self, goals: torch.Tensor) -> torch.Tensor:
        ratings = self.discriminator.rate(goals)
        if not isinstance(ratings, torch.Tensor) or ratings.shape != (goals.shape[0],):
            got = tuple(ratings.shape) if isinstance(ratings, torch.Tensor) else type(ratings).__name__
            raise RuntimeError(f"discriminator.rate(goals [{goals.shape[0]}, {self.goal_dim}]) returned {got}.")
        ratings = ratings.detach().cpu().float()
        if not bool(torch.isfinite(ratings).all()):
            raise RuntimeError("discriminator.rate returned NaN or infinite ratings.")
        return ratings

    def _build_goal_set(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        candidates, is_new = super()._build_goal_set(self.num_candidates)
        ratings = self._rate(self.denormalize(candidates))
        index = _select_index(ratings, n, self.eps, self.generator)
        m = int(math.floor(self.eps * n + 0.5))
        self._goal_set_ratings = ratings[index]
        self._goal_set_best = torch.arange(n) < m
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
    def _learn(self, goals: torch.Tensor, labels: torch.Tensor) -> None:
        super()._learn(goals, labels)
        if self.train_discriminator:
            self.last_fit = self.discriminator.fit(
                self.targets,
                goals,
                steps=self.discriminator_steps,
                batch_size=self.discriminator_batch_size,
                generator=self.generator,
            )

    def _pretrain(self, states: torch.Tensor, iterations: int) -> dict[str, float]:
        stats = super()._pretrain(states, iterations)
        if self.train_discriminator:
            pretrain = getattr(self.discriminator, "pretrain", None)
            kwargs = {"steps": self.discriminator_steps, "batch_size": self.discriminator_batch_size}
            if callable(pretrain):
                self.last_fit = pretrain(states, self.targets, generator=self.generator, **kwargs)
            else:
                self.last_fit = self.discriminator.fit(self.targets, states, generator=self.generator, **kwargs)
        return stats

    # -- checkpointing --------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        discriminator_state = getattr(self.discriminator, "state_dict", None)
        if callable(discriminator_state):
            discriminator_state = {
                k: v.detach().clone() if isinstance(v, torch.Tensor) else v for k, v in discriminator_state().items()
            }
        else:
            discriminator_state = None
        state.update(
            discriminator=discriminator_state,
            num_targets=self.num_targets,
            goal_set_ratings=self._goal_set_ratings.clone(),
            goal_set_best=self._goal_set_best.clone(),
        )
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        num_targets = state_dict.get("num_targets", self.num_targets) if isinstance(state_dict, dict) else None
        if num_targets is not None and num_targets != self.num_targets:
            raise ValueError(f"state_dict is for {num_targets} targets, but this proposer has {self.num_targets}.")
        super().load_state_dict(state_dict)
        if state_dict.get("discriminator") is not None:
            self.discriminator.load_state_dict(state_dict["discriminator"])
        self._goal_set_ratings = state_dict.get("goal_set_ratings", torch.empty(0)).clone()
        self._goal_set_best = state_dict.get("goal_set_best", torch.empty(0, dtype=torch.bool)).clone()

    def to(self, device: torch.device | str) -> DirectedGoalGANProposer:
        """Return goals on ``device`` and move the GAN and the discriminator there."""
        super().to(device)
        if callable(getattr(self.discriminator, "to", None)):
            self.discriminator.to(device)
        return self

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(goal_dim={self.goal_dim}, num_targets={self.num_targets}, eps={self.eps}, "
            f"num_candidates={self.num_candidates}, goals_per_iteration={self.goals_per_iteration}, "
            f"buffer={len(self.buffer)}, device={self.device})"
        )
