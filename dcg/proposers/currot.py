"""CURROT (Klink et al. 2022, "Curriculum Reinforcement Learning via Constrained Optimal Transport"): a curriculum
of particles that move towards the target distribution as far as the learner's estimated performance allows.

The curriculum is a set of ``n`` particles (goals). Episodes start at a uniformly chosen particle (plus a tiny
uniform jitter). Every ``episodes_per_update`` finished episodes, CURROT

1. files the episodes' goals and successes in its :class:`~dcg.proposers.currot_buffer.SuccessBuffer` (and, once the
   threshold has been reached, keeps the latest ``n`` rejected ones as failures);
2. fits a Nadaraya-Watson estimate of the success rate on the buffer and the failures
   (:class:`~dcg.modules.nadaraya_watson.NadarayaWatson`, lengthscale ``0.3 sqrt(epsilon)``);
3. replaces the particles whose estimated performance is below ``perf_lb`` by the buffer's noisy successful goals
   (an optimal assignment, nearest first), draws ``n`` target goals and moves the particles towards them: the
   sliced Wasserstein movement (:func:`~dcg.proposers.sliced_wasserstein.sliced_wasserstein`) gives each particle
   a destination, 100 candidates are drawn in the ball of radius ``min(sqrt(epsilon), distance)`` around it (in
   the half facing the destination for particles that met the threshold), and each particle moves to the candidate
   nearest its destination among those with estimated performance above ``perf_lb`` (to the best-performing one
   when there is none).

This is the main branch of psclklnk/currot (``deep_sprl/teachers/spl/currot.py``, ``wasserstein_interpolation.py``
``SamplingWassersteinInterpolation``, ``sliced_wasserstein.py``), whose README describes it as the improved version
of the ICML algorithm (Nadaraya-Watson instead of a GP, SciPy's assignment instead of Gurobi, a per-particle sampled
step instead of IPOPT); the defaults are those of its sparse goal-reaching (maze) experiment: ``perf_lb = 0.8`` on the
binary success, 500 particles, 50 episodes per update. ``epsilon`` is in squared goal units (the maze's 1.5 is for a
goal box 18 wide).
"""

from __future__ import annotations

import logging
import math
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey, unravel_key

from dcg.modules.nadaraya_watson import NadarayaWatson
from dcg.proposers.checks import Bound, check_count, check_fraction, check_goals, goal_box
from dcg.proposers.currot_buffer import SuccessBuffer, linear_sum_assignment
from dcg.proposers.proposer import GoalProposer, ObserveRecord
from dcg.proposers.sliced_wasserstein import sliced_wasserstein
from dcg.trajectories import finished_episodes

__all__ = ["CURROTProposer", "sample_ball"]

logger = logging.getLogger(__name__)


def sample_ball(
    samples: torch.Tensor,
    destinations: torch.Tensor,
    radius: float,
    low: torch.Tensor,
    high: torch.Tensor,
    *,
    half_ball: torch.Tensor | None = None,
    n: int = 100,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """``n`` candidate moves of every particle: points of the ball of radius ``min(radius, |destination - sample|)``.

    The same ``n`` uniform points of the unit ball serve every particle; for the particles marked in ``half_ball``,
    points facing away from the destination are mirrored to face it (only steps that do not increase the distance).
    The candidates are clipped to ``[low, high]``.

    Args:
        samples (tensor [N, d]): the particles.
        destinations (tensor [N, d]): where each particle heads.
        radius (float): the largest step, ``sqrt(epsilon)``.
        low, high (tensor [d]): the bounds.

    Keyword Args:
        half_ball (tensor [N], optional): bool, the particles whose candidates face their destination. Default: all.
        n (int): candidates per particle. Default ``100``.
        generator (torch.Generator, optional): draws the points.

    Returns:
        ``[N, n, d]`` candidates.

    Examples:
        >>> import torch
        >>> from dcg.proposers.currot import sample_ball
        >>> candidates = sample_ball(torch.zeros(1, 2), torch.tensor([[1.0, 0.0]]), 0.5, -torch.ones(2), torch.ones(2))
        >>> candidates.shape, bool((candidates.norm(dim=-1) <= 0.5 + 1e-6).all()), bool((candidates[..., 0] >= 0).all())
        (torch.Size([1, 100, 2]), True, True)
    """
    dim = samples.shape[1]
    direction = torch.randn(n, dim, generator=generator, dtype=samples.dtype)
    r = torch.rand(n, 1, generator=generator, dtype=samples.dtype).pow(1.0 / dim)
    noise = r * direction / direction.norm(dim=-1, keepdim=True)  # uniform in the unit ball
    dirs = destinations - samples
    dir_norms = (dirs * dirs).sum(-1)  # squared distances
    safe = torch.where(dir_norms > 0, dir_norms, torch.ones_like(dir_norms))
    projections = (dirs / safe[:, None]) @ noise.T  # [N, n]: (d . noise) / |d|^2
    mirrored = noise[None] - 2 * projections[..., None] * dirs[:, None, :]  # reflected across the plane normal to d
    projected = torch.where((projections > 0)[..., None], noise[None].expand_as(mirrored), mirrored)
    if half_ball is None:
        half_ball = torch.ones(samples.shape[0], dtype=torch.bool)
    projected = torch.where(half_ball[:, None, None], projected, noise[None].expand_as(projected))
    scales = torch.minimum(torch.full_like(dir_norms, radius), dir_norms.sqrt())[:, None, None]
    candidates = samples[:, None, :] + scales * projected
    return torch.minimum(torch.maximum(candidates, low), high)


class CURROTProposer(GoalProposer):
    """CURROT's goals: a uniformly chosen particle of the curriculum (see the module docstring).

    :meth:`observe` takes each finished episode of the batch (:func:`dcg.trajectories.finished_episodes`) with its
    behavioural goal (``goal_key`` at its first row) and its success (``success_key`` at any row) as the return, and
    updates the curriculum every ``episodes_per_update`` episodes. :meth:`propose` draws particles uniformly and adds
    a uniform jitter of ``1e-3 (high - low)``, clipped to the box.

    Args:
        targets (tensor [m, goal_dim]): the target distribution (drawn uniformly with replacement).
        init_samples (tensor [n, goal_dim]): the first particles, an easy distribution (``recipes/her.py``: achieved
            goals of random rollouts from the start); ``n >= 2`` is the number of particles.

    Keyword Args:
        low, high (float or tensor [goal_dim]): the goal box (particles and candidates stay inside).
        perf_lb (float): the performance threshold on the success rate, in ``[0, 1]``. Default ``0.8``.
        epsilon (float): the bound on a particle's squared step per update (its radius is ``sqrt(epsilon)``),
            ``> 0``.
        episodes_per_update (int): episodes between updates, ``1 <= episodes_per_update < n``. Default ``50``.
        ball_samples (int): candidate steps per particle, ``>= 1``. Default ``100``.
        projections (int): sliced Wasserstein directions, ``>= 1``. Default ``100``.
        wait_until_threshold (bool): leave the particles unchanged until their mean estimated performance reaches
            ``perf_lb`` once. Default ``False`` (the reference's default: the particles move from the start).
        goal_key (NestedKey): the behavioural goal in observed batches. Default ``"desired_goal"``.
        success_key, traj_key, done_key, mask_key (NestedKey): how episodes and their success are read
            (:func:`dcg.trajectories.finished_episodes`).
        seed (int, optional): seeds the proposer's generator (every draw of the curriculum).
        device (torch.device or str, optional): where goals are returned. Default CPU.

    Attributes:
        particles (tensor [n, goal_dim]): the current curriculum.
        buffer (SuccessBuffer): the successful goals.
        threshold_reached (bool): whether the particles' estimated performance has reached ``perf_lb``.
        updates (int): the updates done.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from dcg.proposers import CURROTProposer
        >>> targets, start = torch.tensor([[0.9, 0.0]]), torch.zeros(20, 2)
        >>> proposer = CURROTProposer(targets, start, low=-1, high=1, epsilon=0.01, episodes_per_update=4, seed=0)
        >>> bool(proposer.propose(3).abs().max() < 0.01)  # the first particles: at the start, with a little jitter
        True
        >>> done = torch.ones(4, 1, 1, dtype=torch.bool)
        >>> batch = TensorDict({"desired_goal": proposer.propose(4).unsqueeze(1), ("next", "done"): done,
        ...                     ("next", "success"): done}, batch_size=[4, 1])
        >>> _ = proposer.observe(batch)  # 4 successful episodes: one update, towards the target
        >>> proposer.updates, bool(proposer.particles[:, 0].mean() > 0)
        (1, True)
    """

    def __init__(
        self,
        targets: torch.Tensor,
        init_samples: torch.Tensor,
        *,
        low: Bound,
        high: Bound,
        perf_lb: float = 0.8,
        epsilon: float,
        episodes_per_update: int = 50,
        ball_samples: int = 100,
        projections: int = 100,
        wait_until_threshold: bool = False,
        goal_key: NestedKey = "desired_goal",
        success_key: NestedKey = ("next", "success"),
        traj_key: NestedKey = ("collector", "traj_ids"),
        done_key: NestedKey = ("next", "done"),
        mask_key: NestedKey = ("collector", "mask"),
        seed: int | None = None,
        device: torch.device | str | None = None,
    ) -> None:
        targets = check_goals(targets, "targets").cpu()
        init_samples = check_goals(init_samples, "init_samples", goal_dim=targets.shape[1]).cpu()
        n = init_samples.shape[0]
        if n < 2:
            raise ValueError(f"init_samples must hold at least 2 particles, got {n}.")
        low_t, high_t, goal_dim = goal_box(low, high, targets.shape[1], strict=True)
        self.perf_lb = check_fraction(perf_lb, "perf_lb")
        if isinstance(epsilon, bool) or not isinstance(epsilon, (int, float)) or not 0 < epsilon < math.inf:
            raise ValueError(f"epsilon must be a finite number > 0, got {epsilon!r}.")
        self.episodes_per_update = check_count(episodes_per_update, "episodes_per_update", minimum=1)
        if self.episodes_per_update >= n:
            raise ValueError(
                f"episodes_per_update must be below the number of particles ({n}), got {episodes_per_update}."
            )
        self.ball_samples = check_count(ball_samples, "ball_samples", minimum=1)
        self.projections = check_count(projections, "projections", minimum=1)
        super().__init__(goal_dim, seed=seed, device=device)
        self.targets = targets.double()
        self.low, self.high = low_t.double(), high_t.double()
        self.epsilon = float(epsilon)
        self.radius = math.sqrt(self.epsilon)
        self.wait_until_threshold = bool(wait_until_threshold)
        self.particles = torch.minimum(torch.maximum(init_samples.double(), self.low), self.high)
        self.buffer = SuccessBuffer(self.perf_lb, n, self.epsilon, self.low, self.high)
        self.fail_contexts = torch.empty(0, goal_dim, dtype=torch.float64)
        self.fail_returns = torch.empty(0, dtype=torch.float64)
        self.pending_contexts = torch.empty(0, goal_dim, dtype=torch.float64)
        self.pending_returns = torch.empty(0, dtype=torch.float64)
        self.threshold_reached = False
        self.updates = 0
        self.goal_key = unravel_key(goal_key)
        self.success_key = unravel_key(success_key)
        self.traj_key = unravel_key(traj_key)
        self.done_key = unravel_key(done_key)
        self.mask_key = unravel_key(mask_key)

    @property
    def num_particles(self) -> int:
        """The number of particles ``n``."""
        return self.particles.shape[0]

    @property
    def num_targets(self) -> int:
        """The number of targets."""
        return self.targets.shape[0]

    # -- proposing ------------------------------------------------------------------------------------------------
    def _propose(self, n: int) -> torch.Tensor:
        index = torch.randint(self.num_particles, (n,), generator=self.generator)
        jitter = 1e-3 * (self.high - self.low)
        noise = (torch.rand(n, self.goal_dim, generator=self.generator, dtype=torch.float64) * 2 - 1) * jitter
        goals = self.particles[index] + noise
        return torch.minimum(torch.maximum(goals, self.low), self.high).float()

    # -- observing ------------------------------------------------------------------------------------------------
    def observe(self, batch: TensorDictBase) -> ObserveRecord:
        """File the batch's finished episodes; update the curriculum every ``episodes_per_update`` of them.

        Raises:
            KeyError: naming the entry, if the goals or success flags are missing.
            ValueError: if the goals are mis-shaped or not finite.
        """
        who = type(self).__name__
        first, success = finished_episodes(
            batch,
            success_key=self.success_key,
            traj_key=self.traj_key,
            done_key=self.done_key,
            mask_key=self.mask_key,
            who=f"{who}.observe",
        )
        goals = batch.get(self.goal_key, None)
        if goals is None:
            raise KeyError(f"{who}.observe: the batch has no {self.goal_key!r} entry (the episodes' goals).")
        goals = check_goals(goals, f"batch[{self.goal_key!r}]", goal_dim=self.goal_dim, allow_empty=True, leading=True)
        goals = goals.reshape(-1, self.goal_dim).cpu().double()[first]
        pending_contexts = torch.cat([self.pending_contexts, goals])
        pending_returns = torch.cat([self.pending_returns, success.double()])
        k = self.episodes_per_update
        while pending_returns.shape[0] >= k:  # an update every k episodes, in episode order, as the reference
            contexts, returns = pending_contexts[:k], pending_returns[:k]
            pending_contexts, pending_returns = pending_contexts[k:], pending_returns[k:]
            self.pending_contexts, self.pending_returns = pending_contexts, pending_returns
            self._update(contexts, returns)
        self.pending_contexts, self.pending_returns = pending_contexts, pending_returns
        return ObserveRecord()

    def _draw_targets(self, n: int) -> torch.Tensor:
        return self.targets[torch.randint(self.num_targets, (n,), generator=self.generator)]

    def _update(self, contexts: torch.Tensor, returns: torch.Tensor) -> None:
        n = self.num_particles
        fail_contexts, fail_returns = self.buffer.update(contexts, returns, self._draw_targets(n))
        if self.threshold_reached:
            self.fail_contexts = torch.cat([self.fail_contexts, fail_contexts])[-n:]
            self.fail_returns = torch.cat([self.fail_returns, fail_returns])[-n:]
        success_contexts, success_returns = self.buffer.read_train()
        model = NadarayaWatson(
            torch.cat([self.fail_contexts, success_contexts]),
            torch.cat([self.fail_returns, success_returns]),
            0.3 * self.radius,
        )
        performance = float(model(self.particles).mean())
        if self.threshold_reached or performance >= self.perf_lb:
            self.threshold_reached = True
            self._move(model, self.buffer.read_update(generator=self.generator))
        elif not self.wait_until_threshold:
            self._move(model, self.buffer.read_update(generator=self.generator))
        self.updates += 1
        logger.debug(
            "%s: update %d, mean estimated performance %.3f (threshold %s), mean distance to the targets %.3f.",
            type(self).__name__,
            self.updates,
            performance,
            "reached" if self.threshold_reached else "not reached",
            float(torch.cdist(self.particles, self.targets).min(1).values.mean()),
        )

    def _successful_start(
        self, model: NadarayaWatson, success_samples: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The particles, those below the threshold replaced by successful samples (nearest first, assigned)."""
        start = self.particles.clone()
        reached = model(start) >= self.perf_lb
        replace = ~reached
        n_replace = int(replace.sum())
        if n_replace:
            valid = model(success_samples) >= self.perf_lb
            if int(valid.sum()) >= n_replace:  # only successful samples, when there are enough of them
                success_samples = success_samples[valid]
                valid = torch.ones(success_samples.shape[0], dtype=torch.bool)
            distances = torch.cdist(start[replace], success_samples).square()
            _, columns = linear_sum_assignment(distances.numpy())
            columns = torch.as_tensor(columns, dtype=torch.long)
            start[replace] = success_samples[columns]
            reached[replace] = valid[columns]
        return start, reached

    def _move(self, model: NadarayaWatson, success_samples: torch.Tensor) -> None:
        start, reached = self._successful_start(model, success_samples)
        targets = self._draw_targets(self.num_particles)
        _, movements = sliced_wasserstein(start, targets, self.projections, generator=self.generator)
        destinations = start + movements
        candidates = sample_ball(
            start,
            destinations,
            self.radius,
            self.low,
            self.high,
            half_ball=reached,
            n=self.ball_samples,
            generator=self.generator,
        )
        distances = (candidates - destinations[:, None, :]).norm(dim=-1)
        performance = model(candidates)
        feasible = performance > self.perf_lb
        nearest = torch.where(feasible, distances, torch.full_like(distances, math.inf)).argmin(1)
        best = performance.argmax(1)
        choice = torch.where(feasible.any(1), nearest, best)
        self.particles = candidates[torch.arange(self.num_particles), choice]

    # -- checkpointing --------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state.update(
            num_targets=self.num_targets,
            particles=self.particles.clone(),
            buffer=self.buffer.state_dict(),
            fail_contexts=self.fail_contexts.clone(),
            fail_returns=self.fail_returns.clone(),
            pending_contexts=self.pending_contexts.clone(),
            pending_returns=self.pending_returns.clone(),
            threshold_reached=self.threshold_reached,
            updates=self.updates,
        )
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        keys = {"particles", "buffer", "fail_contexts", "fail_returns", "pending_contexts", "pending_returns"}
        if not isinstance(state_dict, dict) or not keys <= set(state_dict):
            raise ValueError(
                f"{type(self).__name__}.load_state_dict expects a dict with {sorted(keys)} (a state_dict()), got "
                f"{type(state_dict).__name__}."
            )
        num_targets = state_dict.get("num_targets", self.num_targets)
        if num_targets != self.num_targets:
            raise ValueError(f"state_dict is for {num_targets} targets, but there are {self.num_targets} targets.")
        particles = state_dict["particles"]
        if tuple(particles.shape) != tuple(self.particles.shape):
            raise ValueError(
                f"state_dict holds particles of shape {tuple(particles.shape)}, this proposer "
                f"{tuple(self.particles.shape)}."
            )
        super().load_state_dict(state_dict)
        self.buffer.load_state_dict(state_dict["buffer"])
        self.particles = particles.double().clone()
        for name in ("fail_contexts", "fail_returns", "pending_contexts", "pending_returns"):
            setattr(self, name, state_dict[name].double().clone())
        self.threshold_reached = bool(state_dict.get("threshold_reached", False))
        self.updates = int(state_dict.get("updates", 0))

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(particles={self.num_particles}, num_targets={self.num_targets}, "
            f"perf_lb={self.perf_lb}, epsilon={self.epsilon}, updates={self.updates}, device={self.device})"
        )
