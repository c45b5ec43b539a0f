"""Goals rated by a target discriminator: the idea that Directed HER and Directed GoalGAN share (thesis chapter 3).

A :class:`~dcg.modules.TargetDiscriminator` learns to tell the target goals (label 1) from goals the agent already
trains on (label 0); its rating ``D(g)`` in ``(0, 1)`` says how target-like a goal is. The directed curricula use
the rating to choose goals among candidates:

- Directed GoalGAN keeps the ``eps n`` best-rated candidates and ``(1 - eps) n`` of the others, drawn uniformly
  (:meth:`TargetRating.select`, :func:`select_by_rating`);
- Directed HER Prio samples goals with probability proportional to their ratings, ``D(g) / sum_g' D(g')`` (eq. 3.1,
  :meth:`TargetRating.sample`).

:class:`TargetRating` holds the discriminator, the targets and the discriminator's training settings, validates
what the discriminator returns, and checkpoints and moves it; :class:`TargetRatingMixin` gives a proposer holding
one in ``self.rating`` the matching attributes, :meth:`state_dict`, :meth:`load_state_dict` and :meth:`to`.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import torch

from dcg.modules.discriminator import TargetDiscriminator
from dcg.proposers.checks import check_count, check_fraction, check_goals

__all__ = ["TargetRating", "TargetRatingMixin", "select_by_rating"]

logger = logging.getLogger(__name__)


def _check_ratings(ratings: Any, name: str = "ratings", *, finite: bool = True) -> torch.Tensor:
    if not isinstance(ratings, torch.Tensor) or ratings.ndim != 1:
        got = tuple(ratings.shape) if isinstance(ratings, torch.Tensor) else type(ratings).__name__
        raise ValueError(f"{name} must be a 1-D tensor [k] (one rating per goal), got {got}.")
    if finite and not bool(torch.isfinite(ratings).all()):
        raise ValueError(f"{name} must be finite.")
    return ratings


def _check_generator(generator: Any) -> torch.Generator | None:
    if generator is not None and not isinstance(generator, torch.Generator):
        raise TypeError(f"generator must be a torch.Generator or None, got {generator!r}.")
    return generator


class TargetRating:
    """A target discriminator with its targets: rates goals, learns from negatives, selects and samples by rating.

    Args:
        discriminator (TargetDiscriminator): rates goals (``rate(goals [N, goal_dim]) -> [N]`` in ``(0, 1)``) and,
            when ``train_discriminator``, learns (``fit(targets, negatives, steps=..., batch_size=...,
            generator=...)``, optionally ``pretrain(states, targets, ...)``). Any object with these methods works.
        targets (tensor [m, goal_dim]): the target goals, ``m >= 1``, finite. A CPU copy is kept (integer tensors
            become float32).

    Keyword Args:
        train_discriminator (bool): whether :meth:`fit` and :meth:`pretrain` train the discriminator; ``False``
            leaves its training to the caller. Default ``True``.
        discriminator_steps (int): optimizer steps per fit, ``>= 1``. Default ``100``.
        discriminator_batch_size (int): the discriminator's minibatch size, ``>= 2``. Default ``128``.

    Attributes:
        discriminator (TargetDiscriminator): the discriminator.
        targets (tensor [m, goal_dim]): the targets (CPU).
        last_fit (dict or None): the statistics of the latest fit or pretraining (``None`` before the first).

    Examples:
        >>> import torch
        >>> from dcg.modules import TargetDiscriminator
        >>> from dcg.proposers import TargetRating
        >>> _ = torch.manual_seed(0)
        >>> targets = torch.tensor([[0.9, 0.0], [1.0, 0.1]])
        >>> rating = TargetRating(TargetDiscriminator(2), targets, discriminator_steps=50)
        >>> generator = torch.Generator().manual_seed(0)
        >>> candidates = torch.stack([torch.linspace(-1, 1, 8), torch.zeros(8)], -1)
        >>> rating.fit(candidates, generator=generator)["accuracy"] > 0.5
        True
        >>> ratings = rating.rate(candidates)
        >>> index = rating.select(ratings, 4, 0.5, generator=generator)  # the 2 best-rated, then 2 of the other 6
        >>> bool((index[:2].sort().values == ratings.argsort(descending=True)[:2].sort().values).all())
        True
        >>> rating.sample(ratings, 3, generator=generator).shape  # 3 draws with probability D(g) / sum D
        torch.Size([3])
    """

    def __init__(
        self,
        discriminator: TargetDiscriminator,
        targets: torch.Tensor,
        *,
        train_discriminator: bool = True,
        discriminator_steps: int = 100,
        discriminator_batch_size: int = 128,
    ) -> None:
        targets = check_goals(targets, "targets")
        if not callable(getattr(discriminator, "rate", None)):
            raise TypeError(
                f"discriminator must have a rate(goals) method (a TargetDiscriminator), got {discriminator!r}."
            )
        if train_discriminator and not callable(getattr(discriminator, "fit", None)):
            raise TypeError(
                f"discriminator must have a fit(...) method when train_discriminator, got {discriminator!r}."
            )
        d_dim = getattr(discriminator, "goal_dim", None)
        if d_dim is not None and d_dim != targets.shape[1]:
            raise ValueError(
                f"goal_dim mismatch: targets have goal_dim {targets.shape[1]}, the discriminator has {d_dim}."
            )
        self.discriminator = discriminator
        self.targets = targets.cpu().clone()
        self.train_discriminator = bool(train_discriminator)
        self.discriminator_steps = check_count(discriminator_steps, "discriminator_steps", minimum=1)
        self.discriminator_batch_size = check_count(discriminator_batch_size, "discriminator_batch_size", minimum=2)
        self.last_fit: dict[str, float] | None = None

    @property
    def num_targets(self) -> int:
        """The number of target goals ``m``."""
        return int(self.targets.shape[0])

    @property
    def goal_dim(self) -> int:
        """The size of a goal."""
        return int(self.targets.shape[1])

    # -- rating and learning ------------------------------------------------------------------------------------
    def rate(self, goals: torch.Tensor) -> torch.Tensor:
        """The discriminator's ratings of ``goals`` ``[N, goal_dim]``: a finite float32 CPU tensor ``[N]``.

        Raises:
            RuntimeError: if the discriminator returns ratings of the wrong shape or non-finite ones.
        """
        ratings = self.discriminator.rate(goals)
        if not isinstance(ratings, torch.Tensor) or ratings.shape != (goals.shape[0],):
            got = tuple(ratings.shape) if isinstance(ratings, torch.Tensor) else type(ratings).__name__
            raise RuntimeError(f"discriminator.rate(goals [{goals.shape[0]}, {self.goal_dim}]) returned {got}.")
        ratings = ratings.detach().cpu().float()
        if not bool(torch.isfinite(ratings).all()):
            raise RuntimeError("discriminator.rate returned NaN or infinite ratings.")
        return ratings

    def fit(self, negatives: torch.Tensor, *, generator: torch.Generator | None = None) -> dict[str, float] | None:
        """Train the discriminator on the targets (label 1) against ``negatives`` (label 0), if it trains here.

        Args:
            negatives (tensor [N, goal_dim]): goals the agent trains on.

        Keyword Args:
            generator (torch.Generator, optional): draws the minibatches.

        Returns:
            the fit's statistics (also kept as :attr:`last_fit`), or ``None`` without ``train_discriminator``.
        """
        if not self.train_discriminator:
            return None
        self.last_fit = self.discriminator.fit(
            self.targets,
            negatives,
            steps=self.discriminator_steps,
            batch_size=self.discriminator_batch_size,
            generator=generator,
        )
        return self.last_fit

    def pretrain(
        self, states: torch.Tensor, *, generator: torch.Generator | None = None, steps: int | None = None
    ) -> dict[str, float] | None:
        """Pretrain the discriminator on the targets against ``states`` reached by the initial policy.

        Uses the discriminator's ``pretrain(states, targets, ...)`` when it has one, else ``fit(targets, states,
        ...)``; nothing without ``train_discriminator``. ``steps``: optimizer steps (default ``discriminator_steps``).

        Returns:
            the statistics (also kept as :attr:`last_fit`), or ``None`` without ``train_discriminator``.
        """
        if not self.train_discriminator:
            return None
        steps = self.discriminator_steps if steps is None else check_count(steps, "steps", minimum=1)
        kwargs = {"steps": steps, "batch_size": self.discriminator_batch_size}
        pretrain = getattr(self.discriminator, "pretrain", None)
        if callable(pretrain):
            self.last_fit = pretrain(states, self.targets, generator=generator, **kwargs)
        else:
            self.last_fit = self.discriminator.fit(self.targets, states, generator=generator, **kwargs)
        return self.last_fit

    # -- choosing by rating -------------------------------------------------------------------------------------
    @staticmethod
    def num_best(n: int, eps: float) -> int:
        """How many of ``n`` goals :meth:`select` takes by rating: ``round(eps * n)``, halves rounded up."""
        return int(math.floor(eps * n + 0.5))

    @staticmethod
    def select(ratings: torch.Tensor, n: int, eps: float, *, generator: torch.Generator | None = None) -> torch.Tensor:
        """Indices of ``n`` of ``k`` rated goals: the ``m = round(eps n)`` best-rated, then ``n - m`` of the others.

        The best come first, in decreasing rating (ties: the earlier goal first); the other ``n - m`` are drawn
        uniformly without replacement from the remaining ``k - m``. No goal is taken twice.

        Args:
            ratings (tensor [k]): the goals' ratings, finite.
            n (int): how many to select, ``0 <= n <= k``.
            eps (float): the share of best-rated goals, in ``[0, 1]``.

        Keyword Args:
            generator (torch.Generator, optional): a CPU generator for the uniform part. Default: torch's global RNG.

        Returns:
            an int64 CPU tensor ``[n]`` of indices into ``ratings``.

        Raises:
            ValueError: naming the argument, if ``eps`` is outside ``[0, 1]``, ``n`` is not an int in ``[0, k]`` or
                ``ratings`` is not a finite 1-D tensor.
            TypeError: if ``generator`` is not a ``torch.Generator``.

        Examples:
            >>> import torch
            >>> from dcg.proposers import TargetRating
            >>> ratings = torch.tensor([0.1, 0.9, 0.3, 0.8])
            >>> TargetRating.select(ratings, 2, 1.0).tolist()
            [1, 3]
        """
        eps = check_fraction(eps, "eps")
        n = check_count(n)
        ratings = _check_ratings(ratings)
        _check_generator(generator)
        k = ratings.shape[0]
        if n > k:
            raise ValueError(f"n must be <= the number of candidates ({k}), got n={n}.")
        m = TargetRating.num_best(n, eps)
        order = torch.argsort(ratings.cpu(), descending=True, stable=True)
        pick = torch.randperm(k - m, generator=generator)[: n - m]
        return torch.cat([order[:m], order[m:][pick]])

    @staticmethod
    def sample(
        ratings: torch.Tensor, n: int, *, generator: torch.Generator | None = None, proportional: bool = True
    ) -> torch.Tensor:
        """Indices of ``n`` goals drawn with replacement, goal ``i`` with probability ``r_i / sum_j r_j``.

        Negative ratings count as 0. Without ``proportional``, or when every rating is 0, the draws are uniform.

        Args:
            ratings (tensor [k]): the goals' ratings, ``k >= 1``; finite when ``proportional``.
            n (int): how many to draw, ``>= 0``.

        Keyword Args:
            generator (torch.Generator, optional): a CPU generator. Default: torch's global RNG.
            proportional (bool): draw in proportion to the ratings (else uniformly). Default ``True``.

        Returns:
            an int64 CPU tensor ``[n]`` of indices into ``ratings``.

        Raises:
            ValueError: naming the argument, if ``ratings`` is empty, not 1-D or (when ``proportional``) not finite,
                or ``n`` is not an int ``>= 0``.
            TypeError: if ``generator`` is not a ``torch.Generator``.

        Examples:
            >>> import torch
            >>> from dcg.proposers import TargetRating
            >>> generator = torch.Generator().manual_seed(0)
            >>> draws = TargetRating.sample(torch.tensor([0.0, 3.0, 1.0]), 4000, generator=generator)
            >>> counts = draws.bincount(minlength=3).tolist()
            >>> counts[0], 2800 < counts[1] < 3200
            (0, True)
        """
        n = check_count(n)
        ratings = _check_ratings(ratings, finite=proportional)
        _check_generator(generator)
        if ratings.shape[0] == 0:
            raise ValueError("ratings must hold at least one rating to sample from, got shape (0,).")
        weights = ratings.clamp_min(0.0)
        if proportional and float(weights.sum()) > 0.0:
            return torch.multinomial(weights, n, replacement=True, generator=generator)
        return torch.randint(ratings.shape[0], (n,), generator=generator)

    # -- checkpointing and devices ------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The discriminator's state (a detached copy; ``None`` if it has no ``state_dict``) and ``num_targets``."""
        discriminator_state = getattr(self.discriminator, "state_dict", None)
        if callable(discriminator_state):
            discriminator_state = {
                k: v.detach().clone() if isinstance(v, torch.Tensor) else v for k, v in discriminator_state().items()
            }
        else:
            discriminator_state = None
        return {"discriminator": discriminator_state, "num_targets": self.num_targets}

    def check_state_dict(self, state_dict: Any) -> None:
        """Raise a ``ValueError`` if ``state_dict`` is not a dict or is for another number of targets."""
        if not isinstance(state_dict, dict):
            raise ValueError(f"load_state_dict expects a dict (a state_dict()), got {type(state_dict).__name__}.")
        num_targets = state_dict.get("num_targets", self.num_targets)
        if num_targets != self.num_targets:
            raise ValueError(f"state_dict is for {num_targets} targets, but there are {self.num_targets} targets.")

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict` (other keys are ignored): the discriminator's weights and optimizer state."""
        self.check_state_dict(state_dict)
        if state_dict.get("discriminator") is not None:
            self.discriminator.load_state_dict(state_dict["discriminator"])

    def to(self, device: torch.device | str) -> TargetRating:
        """Move the discriminator to ``device`` (the targets and the ratings stay on the CPU); returns ``self``."""
        if callable(getattr(self.discriminator, "to", None)):
            self.discriminator.to(device)
        return self

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(num_targets={self.num_targets}, goal_dim={self.goal_dim}, "
            f"train_discriminator={self.train_discriminator}, discriminator_steps={self.discriminator_steps})"
        )


class TargetRatingMixin:
    """What a goal proposer holding a :class:`TargetRating` in ``self.rating`` shows of it.

    Put it before the proposer's base class (``class P(TargetRatingMixin, GoalProposer)``): it adds the read-only
    attributes below, saves the rating in :meth:`state_dict` (keys ``"discriminator"`` and ``"num_targets"``),
    checks and restores it in :meth:`load_state_dict`, and moves the discriminator in :meth:`to`.

    Attributes:
        rating (TargetRating): the rating, set by the proposer's constructor.

    Examples:
        >>> import torch
        >>> from dcg.modules import TargetDiscriminator
        >>> from dcg.proposers import GoalProposer, TargetRating, TargetRatingMixin
        >>> class BestTarget(TargetRatingMixin, GoalProposer):
        ...     def __init__(self, rating):
        ...         self.rating = rating
        ...         super().__init__(rating.goal_dim, seed=0)
        ...
        ...     def _propose(self, n):
        ...         return self.targets[self.rating.rate(self.targets).argmax()].expand(n, -1)
        >>> proposer = BestTarget(TargetRating(TargetDiscriminator(2), torch.tensor([[0.9, 0.0], [0.8, 0.1]])))
        >>> proposer.num_targets, proposer.propose(3).shape
        (2, torch.Size([3, 2]))
        >>> sorted(proposer.state_dict())
        ['discriminator', 'goal_dim', 'num_targets', 'rng_state', 'seed']
    """

    rating: TargetRating

    @property
    def discriminator(self) -> TargetDiscriminator:
        """The target discriminator."""
        return self.rating.discriminator

    @property
    def targets(self) -> torch.Tensor:
        """The target goals ``[m, goal_dim]`` (CPU)."""
        return self.rating.targets

    @property
    def num_targets(self) -> int:
        """The number of target goals."""
        return self.rating.num_targets

    @property
    def train_discriminator(self) -> bool:
        """Whether the proposer trains the discriminator."""
        return self.rating.train_discriminator

    @property
    def discriminator_steps(self) -> int:
        """The discriminator's optimizer steps per fit."""
        return self.rating.discriminator_steps

    @property
    def discriminator_batch_size(self) -> int:
        """The discriminator's minibatch size."""
        return self.rating.discriminator_batch_size

    @property
    def last_fit(self) -> dict[str, float] | None:
        """The statistics of the latest discriminator fit (``None`` before the first)."""
        return self.rating.last_fit

    def state_dict(self) -> dict[str, Any]:
        """The proposer's state with the rating's (:meth:`TargetRating.state_dict`) merged in."""
        state = super().state_dict()  # type: ignore[misc]
        state.update(self.rating.state_dict())
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict`; a state for another number of targets is refused before anything changes."""
        self.rating.check_state_dict(state_dict)
        super().load_state_dict(state_dict)  # type: ignore[misc]
        self.rating.load_state_dict(state_dict)

    def to(self, device: torch.device | str) -> Any:
        """Return goals on ``device`` and move the discriminator there (its optimizer state follows)."""
        super().to(device)  # type: ignore[misc]
        self.rating.to(device)
        return self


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
    candidate is taken twice (:meth:`TargetRating.select` gives the indices).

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
    if not isinstance(candidates, torch.Tensor) or candidates.ndim != 2:
        shape = tuple(candidates.shape) if isinstance(candidates, torch.Tensor) else type(candidates).__name__
        raise ValueError(f"candidates must be a 2-D tensor [k, goal_dim], got {shape}.")
    k = candidates.shape[0]
    if not isinstance(ratings, torch.Tensor) or ratings.shape != (k,):
        shape = tuple(ratings.shape) if isinstance(ratings, torch.Tensor) else type(ratings).__name__
        raise ValueError(f"ratings must have shape ({k},) (one per candidate), got {shape}.")
    index = TargetRating.select(ratings, n, eps, generator=generator)
    return candidates[index.to(candidates.device)]
