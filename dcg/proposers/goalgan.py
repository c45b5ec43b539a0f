"""GoalGAN (Held et al., 2018; thesis section 2.3.4, Algorithm 2): goals of intermediate difficulty from a GAN.

Every iteration trains the policy on a *goal set*: goals from an LSGAN's generator (with Gaussian noise) mixed
70:30 with goals replayed from a :class:`~dcg.proposers.GoalBuffer`. After the iteration, each goal's success rate
over its episodes labels it *too hard*, *intermediate* (a goal of intermediate difficulty, GOID) or *mastered*; the
GAN learns to generate intermediate goals from these labels, and mastered goals enter the buffer.

**Labels** follow the published code (rllab-curriculum ``compute_labels``): a goal is *intermediate* iff
``r_min < rate < r_max`` (both strict), *too hard* iff ``rate <= r_min`` and *mastered* iff ``rate >= r_max``, so
the three classes split ``[0, 1]``. The thesis writes GOID with ``<=`` (eq. 2.13) but also calls ``[0, R_min]`` too
hard and ``(R_max, 1]`` mastered, which overlap at ``R_min``; the published code is unambiguous. Defaults ``0.1``
/ ``0.9`` as in its ``label_states``.

**Scales.** The GAN works in the normalised goal space ``[-1, 1]^goal_dim`` (the box ``[low, high]`` mapped affinely),
and so do ``noise_std`` and ``min_distance``: they are fractions of the box's half-width (for the thesis's
``[-1, 1]^2`` grids, plain goal units). The published values, noise std ``0.5`` and buffer distance ``0.3``, are
absolute units of the point-mass maze (rllab-curriculum's ``maze_gan.py``). Its goal box has half-width 5 for maze
id 0, which gives the defaults ``0.1`` and ``0.06``; the script itself runs maze id 11 with half-width 7, where they
are ``0.071`` and ``0.043`` (``min_distance=0.043``, docs/fidelity.md).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from typing import Any, Literal

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey, unravel_key

from dcg.modules.lsgan import LSGAN
from dcg.proposers.checks import Bound, check_count, check_fraction, check_goals, check_nonnegative, goal_box
from dcg.proposers.goal_buffer import GoalBuffer
from dcg.proposers.proposer import GoalProposer, ObserveRecord
from dcg.trajectories import collector_mask, trajectory_ids

__all__ = [
    "INTERMEDIATE",
    "LABEL_NAMES",
    "MASTERED",
    "TOO_HARD",
    "GoalGANProposer",
    "check_reward_bounds",
    "goal_success_rates",
    "label_goals",
]

logger = logging.getLogger(__name__)

TOO_HARD = 0
"""Label of goals with success rate ``<= r_min``."""
INTERMEDIATE = 1
"""Label of goals of intermediate difficulty, ``r_min < rate < r_max`` (the GAN's good goals)."""
MASTERED = 2
"""Label of goals with success rate ``>= r_max``."""
LABEL_NAMES = ("too hard", "intermediate", "mastered")
"""Names of the labels, indexed by label (for plot legends)."""


def check_reward_bounds(r_min: Any, r_max: Any) -> tuple[float, float]:
    """Validate GoalGAN's success-rate bounds: numbers with ``0 <= r_min < r_max <= 1``; returns them as floats."""
    low, high = check_fraction(r_min, "r_min"), check_fraction(r_max, "r_max")
    if not low < high:
        raise ValueError(f"r_min must be < r_max, got r_min={r_min!r} and r_max={r_max!r}.")
    return low, high


def label_goals(rates: torch.Tensor, r_min: float = 0.1, r_max: float = 0.9) -> torch.Tensor:
    """GoalGAN's labels of success rates: :data:`TOO_HARD`, :data:`INTERMEDIATE` or :data:`MASTERED`.

    Intermediate iff ``r_min < rate < r_max``; too hard iff ``rate <= r_min``; mastered iff ``rate >= r_max``.

    Args:
        rates (tensor [G]): success rates in ``[0, 1]``.
        r_min (float): the lower bound. Default ``0.1``.
        r_max (float): the upper bound, ``> r_min``. Default ``0.9``.

    Returns:
        an int64 tensor ``[G]`` of labels.

    Examples:
        >>> import torch
        >>> from dcg.proposers import label_goals
        >>> label_goals(torch.tensor([0.0, 0.1, 0.5, 0.9, 1.0])).tolist()  # the bounds are not intermediate
        [0, 0, 1, 2, 2]
    """
    r_min, r_max = check_reward_bounds(r_min, r_max)
    labels = torch.full(rates.shape, INTERMEDIATE, dtype=torch.long, device=rates.device)
    labels[rates <= r_min] = TOO_HARD
    labels[rates >= r_max] = MASTERED
    return labels


def goal_success_rates(goals: torch.Tensor, successes: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per distinct goal, the fraction of its episodes that succeeded (vectorised).

    Args:
        goals (tensor [E, goal_dim]): the goal of each episode; episodes of the same goal hold equal rows.
        successes (tensor [E]): whether each episode succeeded (bool or ``{0, 1}``).

    Returns:
        ``(unique_goals [G, goal_dim], rates [G], counts [G])``, the goals sorted lexicographically.

    Examples:
        >>> import torch
        >>> from dcg.proposers import goal_success_rates
        >>> goals = torch.tensor([[0.5, 0.0], [0.1, 0.0], [0.5, 0.0], [0.5, 0.0]])
        >>> unique, rates, counts = goal_success_rates(goals, torch.tensor([True, False, True, False]))
        >>> unique[:, 0].tolist(), [round(r, 4) for r in rates.tolist()], counts.tolist()
        ([0.10000000149011612, 0.5], [0.0, 0.6667], [1, 3])
    """
    if goals.ndim != 2 or successes.shape != (goals.shape[0],):
        raise ValueError(
            f"goals must be [E, goal_dim] and successes [E], got {tuple(goals.shape)} and {tuple(successes.shape)}."
        )
    unique, inverse, counts = torch.unique(goals, dim=0, return_inverse=True, return_counts=True)
    hits = torch.zeros(unique.shape[0], dtype=torch.float32, device=goals.device)
    hits = hits.index_add(0, inverse, successes.to(torch.float32))
    return unique, hits / counts, counts


def _round_half_up(x: float) -> int:
    return int(math.floor(x + 0.5))


class GoalGANProposer(GoalProposer):
    """GoalGAN's goals: an LSGAN's goals of intermediate difficulty mixed with replayed mastered goals.

    **Goal set.** Each iteration has a goal set of ``goals_per_iteration`` goals: ``round(new_fraction * n)`` from
    the GAN (with Gaussian noise of std ``noise_std``, clipped into ``[low, high]``) and the rest drawn from the goal
    buffer (all from the GAN while the buffer is empty). :meth:`propose` hands the set out in a random order,
    cycling (a new random order per pass), so ``t * goals_per_iteration`` episodes train every goal ``t`` times, as
    in the thesis (150 goals, 70:30, 5 episodes per goal). The set is rebuilt after every :meth:`observe` and
    :meth:`pretrain`, and built at the first :meth:`propose`.

    **Learning.** :meth:`observe` is one GoalGAN iteration's lines 6-8 (Algorithm 2): call it once per iteration
    with all episodes of the iteration (a collector's batches concatenated; a call per batch makes each batch an
    iteration). It

    1. splits the batch into episodes (by ``traj_key``; see below) and gives each episode its goal (the
       ``desired_goal_key`` entry at its first row) and its success (``success_key`` true at any step);
    2. averages successes per distinct goal (:func:`goal_success_rates`), drops goals with fewer than
       ``min_episodes`` episodes and labels the rest (:func:`label_goals`), exposed as :attr:`last_goals`,
       :attr:`last_rates`, :attr:`last_labels`;
    3. trains the GAN (``gan_iterations`` minibatches of ``gan_batch_size``) with intermediate goals as good (1) and
       the others as bad (0);
    4. adds the ``store`` goals (mastered, as in the thesis, or intermediate, as in the published code) to the
       buffer, which keeps them ``min_distance`` apart;
    5. builds the next goal set.

    **Episodes.** With ``traj_key`` (TorchRL collectors write ``("collector", "traj_ids")``), an episode counts once
    it has ended (``done_key`` true at some row); unfinished episodes are carried over to the next :meth:`observe`
    and counted when their end arrives, so an episode split across batches counts once, with its whole success (an
    unfinished episode missing from the next batch is dropped). Without ``traj_key`` (e.g. an
    :meth:`~torchrl.envs.EnvBase.rollout` ``[n_envs, T]``), the batch is split at the done flags along its last
    dimension (:func:`dcg.trajectories.trajectory_ids`) and every piece counts as an episode. Rows masked out by
    ``mask_key`` are ignored.

    Args:
        low (float or tensor [goal_dim]): the lower corner of the goal box.
        high (float or tensor [goal_dim]): the upper corner, ``> low`` everywhere.

    Keyword Args:
        goal_dim (int, optional): required when both bounds are scalars.
        gan (LSGAN, optional): the GAN, over the same box. Default: ``LSGAN(goal_dim, low=low, high=high)``
            initialised from ``seed`` (so a seed reproduces everything), on ``device``.
        gan_options (dict, optional): keyword arguments of the :class:`~dcg.modules.LSGAN` built when ``gan`` is
            not given, e.g. ``{"disc_slope": 0.1}`` (the reference code's discriminator).
        goals_per_iteration (int): the size of the goal set, ``>= 1``. Default ``150`` (thesis; published 300).
        new_fraction (float): the GAN's share of the goal set, in ``[0, 1]``. Default ``0.7`` (thesis; published
            200 : 100).
        r_min (float): success rates ``<= r_min`` are too hard. Default ``0.1``.
        r_max (float): success rates ``>= r_max`` are mastered, ``> r_min``. Default ``0.9``.
        noise_std (float): the std of the noise added to the GAN's goals, a fraction of the half-width, ``>= 0``.
            Default ``0.1``.
        min_distance (float): the buffer's minimum distance, a fraction of the half-width, ``>= 0``.
            Default ``0.06``.
        buffer_capacity (int, optional): the buffer's capacity (oldest evicted first). Default unbounded.
        store (str): which goals enter the buffer: ``"mastered"`` (thesis) or ``"intermediate"`` (published code).
            Default ``"mastered"``.
        gan_iterations (int): GAN minibatches per :meth:`observe` (and :meth:`pretrain`). Default ``3000``
            (thesis; published 300).
        gan_batch_size (int): the GAN's minibatch size. Default ``32`` (thesis; published 64).
        min_episodes (int): goals with fewer episodes in an observed batch are not labelled, ``>= 1``. Default ``1``.
        desired_goal_key (NestedKey): the episode's goal in observed batches. Default ``"desired_goal"``.
        success_key (NestedKey): the success flags. Default ``("next", "success")``.
        traj_key (NestedKey): the trajectory ids. Default ``("collector", "traj_ids")``.
        done_key (NestedKey): the done flags. Default ``("next", "done")``.
        mask_key (NestedKey): the collector's mask of valid rows. Default ``("collector", "mask")``.
        seed (int, optional): seeds the proposer's generator (the GAN's initialisation, noise, minibatches, orders).
        device (torch.device or str, optional): where goals are returned and the default GAN lives. Default CPU.

    Attributes:
        gan (LSGAN): the GAN.
        buffer (GoalBuffer): the replay buffer, holding goals in the normalised space ``[-1, 1]^goal_dim``.
        last_gan_stats (dict or None): the statistics of the latest GAN training.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from dcg.proposers import GoalGANProposer
        >>> proposer = GoalGANProposer(-1.0, 1.0, goal_dim=2, goals_per_iteration=10, gan_iterations=5, seed=0)
        >>> goals = proposer.propose(10)  # the whole goal set, in a random order
        >>> goals.shape, bool(((goals >= -1) & (goals <= 1)).all())
        (torch.Size([10, 2]), True)
        >>> success = torch.zeros(10, 3, 1, dtype=torch.bool)
        >>> success[:3, -1] = True  # the first three episodes reach their goals
        >>> done = torch.zeros(10, 3, 1, dtype=torch.bool)
        >>> done[:, -1] = True
        >>> batch = TensorDict(
        ...     {
        ...         "desired_goal": goals[:, None].expand(10, 3, 2),
        ...         ("next", "success"): success,
        ...         ("next", "done"): done,
        ...         ("collector", "traj_ids"): torch.arange(10)[:, None].expand(10, 3),
        ...     },
        ...     batch_size=[10, 3],
        ... )
        >>> record = proposer.observe(batch)
        >>> record.labels.bincount(minlength=3).tolist()  # too hard, intermediate, mastered
        [7, 0, 3]
        >>> stored = proposer.buffer.goals  # the mastered goals, normalised, near-duplicates dropped
        >>> 1 <= len(stored) <= 3 and bool((torch.pdist(stored) >= 0.06).all())
        True
    """

    def __init__(
        self,
        low: Bound,
        high: Bound,
        *,
        goal_dim: int | None = None,
        gan: LSGAN | None = None,
        gan_options: Mapping[str, Any] | None = None,
        goals_per_iteration: int = 150,
        new_fraction: float = 0.7,
        r_min: float = 0.1,
        r_max: float = 0.9,
        noise_std: float = 0.1,
        min_distance: float = 0.06,
        buffer_capacity: int | None = None,
        store: Literal["mastered", "intermediate"] = "mastered",
        gan_iterations: int = 3000,
        gan_batch_size: int = 32,
        min_episodes: int = 1,
        desired_goal_key: NestedKey = "desired_goal",
        success_key: NestedKey = ("next", "success"),
        traj_key: NestedKey = ("collector", "traj_ids"),
        done_key: NestedKey = ("next", "done"),
        mask_key: NestedKey = ("collector", "mask"),
        seed: int | None = None,
        device: torch.device | str | None = None,
    ) -> None:
        low_t, high_t, goal_dim = goal_box(low, high, goal_dim, strict=True)
        self.r_min, self.r_max = check_reward_bounds(r_min, r_max)
        self.goals_per_iteration = check_count(goals_per_iteration, "goals_per_iteration", minimum=1)
        new_fraction = check_fraction(new_fraction, "new_fraction")
        noise_std = check_nonnegative(noise_std, "noise_std")
        min_distance = check_nonnegative(min_distance, "min_distance")
        if store not in ("mastered", "intermediate"):
            raise ValueError(f"store must be 'mastered' or 'intermediate', got {store!r}.")
        self.gan_iterations = check_count(gan_iterations, "gan_iterations", minimum=1)
        self.gan_batch_size = check_count(gan_batch_size, "gan_batch_size", minimum=1)
        self.min_episodes = check_count(min_episodes, "min_episodes", minimum=1)
        if gan is not None:
            if not isinstance(gan, LSGAN):
                raise TypeError(f"gan must be an LSGAN, got {type(gan).__name__}.")
            if gan.goal_dim != goal_dim:
                raise ValueError(f"goal_dim mismatch: the bounds have goal_dim {goal_dim}, the gan {gan.goal_dim}.")
            if not (torch.allclose(gan.low.cpu(), low_t) and torch.allclose(gan.high.cpu(), high_t)):
                raise ValueError(
                    f"the gan's box [{gan.low.tolist()}, {gan.high.tolist()}] differs from the proposer's "
                    f"[{low_t.tolist()}, {high_t.tolist()}]."
                )
        super().__init__(goal_dim, seed=seed, device=device)
        self.low, self.high = low_t, high_t
        self.new_fraction = new_fraction
        self.noise_std = noise_std
        self.store = store
        self.desired_goal_key = unravel_key(desired_goal_key)
        self.success_key = unravel_key(success_key)
        self.traj_key = unravel_key(traj_key)
        self.done_key = unravel_key(done_key)
        self.mask_key = unravel_key(mask_key)
        if gan is not None and gan_options:
            raise ValueError("pass either gan or gan_options (the keyword arguments of the GAN built here), not both.")
        if gan is None:
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(self.seed)
                gan = LSGAN(goal_dim, low=low_t, high=high_t, **dict(gan_options or {}))
            gan.to(self.device)
        self.gan = gan
        self.buffer = GoalBuffer(goal_dim, min_distance=min_distance, capacity=buffer_capacity)
        self._goal_set: torch.Tensor | None = None
        self._goal_set_new = torch.empty(0, dtype=torch.bool)
        self._order = torch.empty(0, dtype=torch.long)
        self._position = 0
        self._pending_ids = torch.empty(0, dtype=torch.long)
        self._pending_goals = torch.empty(0, goal_dim)
        self._pending_success = torch.empty(0, dtype=torch.bool)
        self._last_goals = torch.empty(0, goal_dim)
        self._last_rates = torch.empty(0)
        self._last_counts = torch.empty(0, dtype=torch.long)
        self._last_labels = torch.empty(0, dtype=torch.long)
        self.last_gan_stats: dict[str, float] | None = None

    # -- scaling --------------------------------------------------------------------------------------------------
    def normalize(self, goals: torch.Tensor) -> torch.Tensor:
        """Goals of the box ``[low, high]`` mapped to ``[-1, 1]^goal_dim`` (where noise and distances are measured)."""
        return self.gan.normalize(goals)

    def denormalize(self, goals: torch.Tensor) -> torch.Tensor:
        """The inverse of :meth:`normalize`."""
        return self.gan.denormalize(goals)

    @property
    def min_distance(self) -> float:
        """The buffer's minimum distance (normalised units)."""
        return self.buffer.min_distance

    # -- the goal set ---------------------------------------------------------------------------------------------
    def _generate(self, n: int) -> torch.Tensor:
        """``n`` noisy GAN goals, normalised, clipped to ``[-1, 1]`` (CPU)."""
        goals = self.normalize(self.gan.sample(n, generator=self.generator).cpu())
        if self.noise_std > 0:
            goals = goals + self.noise_std * torch.randn(goals.shape, generator=self.generator)
        return goals.clamp(-1.0, 1.0)

    def _build_goal_set(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        """``n`` goals (normalised, CPU) and whether each is new (from the GAN) rather than replayed."""
        n_new = n if len(self.buffer) == 0 else _round_half_up(self.new_fraction * n)
        new = self._generate(n_new)
        old = self.buffer.sample(n - n_new, generator=self.generator)
        is_new = torch.cat([torch.ones(n_new, dtype=torch.bool), torch.zeros(n - n_new, dtype=torch.bool)])
        return torch.cat([new, old]), is_new

    def refresh(self) -> None:
        """Build a new goal set now (done by :meth:`observe` and :meth:`pretrain`); proposals restart with it."""
        goals, is_new = self._build_goal_set(self.goals_per_iteration)
        self._goal_set = self.denormalize(goals)
        self._goal_set_new = is_new
        self._order = torch.randperm(self.goals_per_iteration, generator=self.generator)
        self._position = 0

    @property
    def goal_set(self) -> torch.Tensor:
        """A copy of the current goal set ``[goals_per_iteration, goal_dim]`` (CPU; built on first access)."""
        if self._goal_set is None:
            self.refresh()
        return self._goal_set.clone()

    @property
    def goal_set_is_new(self) -> torch.Tensor:
        """Whether each goal of :attr:`goal_set` came from the GAN (``True``) or the buffer (``False``)."""
        if self._goal_set is None:
            self.refresh()
        return self._goal_set_new.clone()

    def _propose(self, n: int) -> torch.Tensor:
        if self._goal_set is None:
            self.refresh()
        size = self.goals_per_iteration
        parts = []
        need = n
        while need > 0:
            if self._position >= size:
                self._order = torch.randperm(size, generator=self.generator)
                self._position = 0
            take = min(need, size - self._position)
            parts.append(self._order[self._position : self._position + take])
            self._position += take
            need -= take
        return self._goal_set[torch.cat(parts)]

    # -- observing ------------------------------------------------------------------------------------------------
    @property
    def last_goals(self) -> torch.Tensor:
        """The distinct goals labelled by the latest :meth:`observe` ``[G, goal_dim]`` (CPU), for plots."""
        return self._last_goals.clone()

    @property
    def last_rates(self) -> torch.Tensor:
        """Their success rates ``[G]``."""
        return self._last_rates.clone()

    @property
    def last_counts(self) -> torch.Tensor:
        """Their numbers of episodes ``[G]``."""
        return self._last_counts.clone()

    @property
    def last_labels(self) -> torch.Tensor:
        """Their labels ``[G]``: :data:`TOO_HARD`, :data:`INTERMEDIATE` or :data:`MASTERED` (:data:`LABEL_NAMES`)."""
        return self._last_labels.clone()

    def _flat(self, batch: TensorDictBase, key: NestedKey, n: int, required: bool = True) -> torch.Tensor | None:
        value = batch.get(key, None)
        if value is None:
            if required:
                raise KeyError(f"{type(self).__name__}.observe: the batch has no {key!r} entry.")
            return None
        if value.numel() != n:
            raise ValueError(f"batch[{key!r}] must hold one value per row ({n}), got shape {tuple(value.shape)}.")
        return value.reshape(-1).cpu()

    def _episodes(self, batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """The goal ``[E, goal_dim]`` and success ``[E]`` of every episode that ended (carrying unfinished ones)."""
        goals = batch.get(self.desired_goal_key, None)
        if goals is None:
            raise KeyError(f"{type(self).__name__}.observe: the batch has no {self.desired_goal_key!r} entry.")
        goals = check_goals(
            goals, f"batch[{self.desired_goal_key!r}]", goal_dim=self.goal_dim, allow_empty=True, leading=True
        )
        goals = goals.reshape(-1, self.goal_dim).cpu().float()
        n = goals.shape[0]
        success = self._flat(batch, self.success_key, n).bool()
        ids = self._flat(batch, self.traj_key, n, required=False)
        done = self._flat(batch, self.done_key, n, required=False)
        carry = ids is not None and done is not None
        if ids is None:
            ids = trajectory_ids(
                batch, n, traj_key=self.traj_key, done_key=self.done_key, who=f"{type(self).__name__}.observe"
            )
        ids = ids.long()
        done = done.bool() if done is not None else torch.zeros(n, dtype=torch.bool)
        keep = collector_mask(batch, n, mask_key=self.mask_key)
        if keep is not None:
            goals, success, ids, done = goals[keep], success[keep], ids[keep], done[keep]
        n_pending = self._pending_ids.shape[0] if carry else 0
        if n_pending:
            ids = torch.cat([self._pending_ids, ids])
            goals = torch.cat([self._pending_goals, goals])
            success = torch.cat([self._pending_success, success])
            done = torch.cat([torch.zeros(n_pending, dtype=torch.bool), done])
        rows = ids.shape[0]
        if rows == 0:
            return torch.empty(0, self.goal_dim), torch.empty(0, dtype=torch.bool)
        unique, inverse = torch.unique(ids, return_inverse=True)
        g = unique.shape[0]
        first = torch.full((g,), rows, dtype=torch.long).scatter_reduce(0, inverse, torch.arange(rows), "amin")
        episode_goals = goals[first]
        episode_success = torch.zeros(g).scatter_reduce(0, inverse, success.float(), "amax") > 0
        if not carry:
            return episode_goals, episode_success
        ended = torch.zeros(g).scatter_reduce(0, inverse, done.float(), "amax") > 0
        seen = torch.zeros(g).index_fill(0, inverse[n_pending:], 1.0) > 0
        pending = ~ended & seen
        dropped = int((~ended & ~seen).sum())
        if dropped:
            logger.debug("%s.observe: dropped %d unfinished episodes absent from the batch.", self, dropped)
        self._pending_ids = unique[pending]
        self._pending_goals = episode_goals[pending]
        self._pending_success = episode_success[pending]
        return episode_goals[ended], episode_success[ended]

    def observe(self, batch: TensorDictBase) -> ObserveRecord:
        """One GoalGAN iteration's learning: label the goals of ended episodes, train the GAN, store, refresh.

        Returns:
            an :class:`~dcg.proposers.ObserveRecord` with the labelled ``goals``, their success ``rates`` and
            ``labels``, the GAN's statistics (``gan``) and, for Directed GoalGAN, the discriminator's (``fit``);
            empty when nothing was learnt.

        Args:
            batch (TensorDictBase): the iteration's episodes, ``[n_envs, T]`` or flat ``[N]``, with
                ``desired_goal_key``, ``success_key`` and ``traj_key`` (or ``done_key``). A batch in which no
                episode ends (or no goal reaches ``min_episodes``) changes nothing but the carried episodes.

        Raises:
            KeyError: if a needed entry is missing.
            ValueError: if the entries are mis-shaped or the goals not finite.
        """
        if not isinstance(batch, TensorDictBase):
            raise TypeError(f"batch must be a TensorDictBase, got {type(batch).__name__}.")
        episode_goals, episode_success = self._episodes(batch)
        if episode_goals.shape[0] == 0:
            logger.debug("%s.observe: no episode ended, nothing learnt.", type(self).__name__)
            return ObserveRecord()
        goals, rates, counts = goal_success_rates(episode_goals, episode_success)
        enough = counts >= self.min_episodes
        goals, rates, counts = goals[enough], rates[enough], counts[enough]
        if goals.shape[0] == 0:
            logger.debug("%s.observe: no goal has %d episodes, nothing learnt.", type(self).__name__, self.min_episodes)
            return ObserveRecord()
        labels = label_goals(rates, self.r_min, self.r_max)
        self._last_goals, self._last_rates, self._last_counts, self._last_labels = goals, rates, counts, labels
        fit = self._learn(goals, labels)
        self.refresh()
        logger.debug(
            "%s.observe: %d episodes, %d goals labelled %s; buffer %d.",
            type(self).__name__,
            episode_goals.shape[0],
            goals.shape[0],
            labels.bincount(minlength=3).tolist(),
            len(self.buffer),
        )
        return ObserveRecord(
            fit=fit, gan=self.last_gan_stats, goals=goals.clone(), rates=rates.clone(), labels=labels.clone()
        )

    def _learn(self, goals: torch.Tensor, labels: torch.Tensor) -> dict[str, float] | None:
        """Train the GAN on labelled goals (goal units, CPU) and store the ``store`` goals in the buffer; returns the
        target discriminator's fit statistics where a subclass fits one (``None`` here)."""
        self.last_gan_stats = self.gan.train(
            goals,
            (labels == INTERMEDIATE).float(),
            iterations=self.gan_iterations,
            batch_size=self.gan_batch_size,
            generator=self.generator,
        )
        stored = labels == (MASTERED if self.store == "mastered" else INTERMEDIATE)
        self.buffer.add(self.normalize(goals[stored]))
        return None

    def add_visited(self, states: torch.Tensor) -> int:
        """Store states the current policy visits in the goal buffer, kept ``min_distance`` apart from it and each
        other; returns how many were stored.

        GoalGAN's reference code does this every iteration (``add_on_policy`` in rllab-curriculum's
        ``maze_gan_algo.py``: states of the current policy's rollouts towards uniform goals), so that the replayed
        goals cover what the policy already reaches. The goal set changes at the next :meth:`refresh`.

        Args:
            states (tensor [k, goal_dim]): achieved goals (goal units), finite; ``k = 0`` is accepted.

        Examples:
            >>> import torch
            >>> from dcg.proposers import GoalGANProposer
            >>> proposer = GoalGANProposer(-1.0, 1.0, goal_dim=2, min_distance=0.1, seed=0)
            >>> proposer.add_visited(torch.tensor([[0.0, 0.0], [0.01, 0.0], [0.5, 0.5]]))  # the second is too close
            2
        """
        states = check_goals(states, "states", goal_dim=self.goal_dim, allow_empty=True).cpu().float()
        return self.buffer.add(self.normalize(states))

    # -- pretraining ----------------------------------------------------------------------------------------------
    def pretrain(self, states: torch.Tensor, *, iterations: int | None = None) -> ObserveRecord:
        """Pretrain the GAN on states the initial policy reaches, all labelled good; then build a new goal set.

        This is ``pretrain_GAN()`` (Algorithm 2, line 1): the published code collects the states of short rollouts
        of the initial (random) policy from the start and trains the GAN to generate them.

        Args:
            states (tensor [k, goal_dim]): achieved goals of short random rollouts, finite.

        Keyword Args:
            iterations (int, optional): GAN minibatches. Default ``gan_iterations``.

        Returns:
            an :class:`~dcg.proposers.ObserveRecord` with the GAN's training statistics (``gan``) and, for Directed
            GoalGAN, the discriminator's pretraining statistics (``fit``).
        """
        states = check_goals(states, "states", goal_dim=self.goal_dim).cpu().float()
        record = self._pretrain(states, self.gan_iterations if iterations is None else iterations)
        self.refresh()
        return record

    def _pretrain(self, states: torch.Tensor, iterations: int) -> ObserveRecord:
        self.last_gan_stats = self.gan.train(
            states,
            torch.ones(states.shape[0]),
            iterations=iterations,
            batch_size=self.gan_batch_size,
            generator=self.generator,
        )
        return ObserveRecord(gan=self.last_gan_stats)

    # -- checkpointing --------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state.update(
            gan={k: v.detach().clone() if isinstance(v, torch.Tensor) else v for k, v in self.gan.state_dict().items()},
            buffer=self.buffer.state_dict(),
            goal_set=None if self._goal_set is None else self._goal_set.clone(),
            goal_set_new=self._goal_set_new.clone(),
            order=self._order.clone(),
            position=self._position,
            pending_ids=self._pending_ids.clone(),
            pending_goals=self._pending_goals.clone(),
            pending_success=self._pending_success.clone(),
            last_goals=self._last_goals.clone(),
            last_rates=self._last_rates.clone(),
            last_counts=self._last_counts.clone(),
            last_labels=self._last_labels.clone(),
        )
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        super().load_state_dict(state_dict)
        if state_dict.get("gan") is not None:
            self.gan.load_state_dict(state_dict["gan"])
        if state_dict.get("buffer") is not None:
            self.buffer.load_state_dict(state_dict["buffer"])
        goal_set = state_dict.get("goal_set")
        if goal_set is not None:
            goal_set = check_goals(goal_set, "state_dict['goal_set']", goal_dim=self.goal_dim).cpu().float().clone()
            if goal_set.shape[0] != self.goals_per_iteration:
                raise ValueError(
                    f"state_dict['goal_set'] holds {goal_set.shape[0]} goals, but goals_per_iteration is "
                    f"{self.goals_per_iteration}."
                )
        self._goal_set = goal_set
        self._goal_set_new = state_dict.get("goal_set_new", torch.empty(0, dtype=torch.bool)).clone()
        self._order = state_dict.get("order", torch.empty(0, dtype=torch.long)).clone()
        self._position = int(state_dict.get("position", 0))
        for name in ("pending_ids", "pending_goals", "pending_success", "last_goals", "last_rates", "last_counts"):
            if name in state_dict:
                setattr(self, f"_{name}", state_dict[name].clone())
        if "last_labels" in state_dict:
            self._last_labels = state_dict["last_labels"].clone()

    def to(self, device: torch.device | str) -> GoalGANProposer:
        """Return goals on ``device`` and move the GAN there (its optimizers' states follow)."""
        super().to(device)
        self.gan.to(device)
        return self

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(goal_dim={self.goal_dim}, goals_per_iteration={self.goals_per_iteration}, "
            f"new_fraction={self.new_fraction}, r_min={self.r_min}, r_max={self.r_max}, buffer={len(self.buffer)}, "
            f"device={self.device})"
        )
