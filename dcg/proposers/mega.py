"""MEGA (Pitis et al. 2020, "Maximum Entropy Gain Exploration for Long Horizon Multi-goal Reinforcement Learning"):
start each episode at the least explored goal that the agent can still reach from its start state.

For every env being reset, MEGA samples candidate goals among the achieved goals seen so far, drops those the critic
rates unreachable from the env's start state (value below an adaptive cutoff, :class:`~dcg.proposers.cutoff.
AdaptiveCutoff`) and takes the candidate of lowest density under a kernel density estimate of the achieved goals
(:class:`~dcg.modules.kde.GaussianKDE`): pursuing rare achieved goals pushes the frontier of what the agent reaches,
which maximises the entropy of the achieved-goal distribution. The reference is spitis/mrl (``mrl/modules/
curiosity.py``: ``DensityAchievedGoalCuriosity`` with ``alpha=-1``, ``keep_dg_percent=-0.1``; ``mrl/modules/
density.py``: ``RawKernelDensity``; ``experiments/mega/train_mega.py``: its settings, the defaults here).
"""

from __future__ import annotations

import logging
import math
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey, unravel_key

from dcg.modules.kde import GaussianKDE
from dcg.proposers.checks import achieved_goals, check_count, check_fraction, check_goals
from dcg.proposers.cutoff import AdaptiveCutoff
from dcg.proposers.proposer import GoalProposer, ObserveRecord
from dcg.proposers.ring_buffer import RingBuffer
from dcg.trajectories import collector_mask, finished_episodes

__all__ = ["MEGAProposer", "mega_choice"]

logger = logging.getLogger(__name__)


def mega_choice(values: torch.Tensor, log_density: torch.Tensor, cutoff: float) -> torch.Tensor:
    """MEGA's pick in each row of candidates: the lowest density among the viable ones, else the most reachable.

    A candidate is viable when its value is at least ``cutoff``. Among the viable candidates of a row the one of
    lowest log density is taken (the first on ties); a row without a viable candidate takes its candidate of highest
    value (the reference scores non-viable candidates by ``-1e-8`` times their value, which only wins when nothing
    is viable).

    Args:
        values (tensor [k, m]): the candidates' values from the start states.
        log_density (tensor [k, m]): their log densities.
        cutoff (float): the reachability cutoff.

    Returns:
        the int64 index ``[k]`` of the chosen candidate of each row.

    Examples:
        >>> import torch
        >>> from dcg.proposers.mega import mega_choice
        >>> values = torch.tensor([[-1.0, -2.0, -9.0], [-8.0, -5.0, -9.0]])
        >>> log_density = torch.tensor([[0.5, 0.1, -3.0], [0.0, 1.0, -1.0]])
        >>> mega_choice(values, log_density, cutoff=-3.0).tolist()  # row 0: the rarest viable; row 1: none viable
        [1, 1]
    """
    if values.shape != log_density.shape or values.ndim != 2:
        raise ValueError(
            f"values and log_density must be [k, m] of the same shape, got {tuple(values.shape)} and "
            f"{tuple(log_density.shape)}."
        )
    viable = values >= cutoff
    rarest = torch.where(viable, log_density, torch.full_like(log_density, float("inf"))).argmin(1)
    return torch.where(viable.any(1), rarest, values.argmax(1))


class MEGAProposer(GoalProposer):
    """MEGA's goals: the least dense viable achieved goal, for each env being reset (see the module docstring).

    :meth:`observe` (every collected batch) stores the achieved goals (a first-in-first-out buffer of
    ``buffer_size``), records each finished episode's success for the cutoff, and refits the density: a KDE on
    ``kde_samples`` achieved goals drawn from the buffer, standardised by their mean and standard deviation. The
    reference refits its KDE at every environment step; here it is refitted at every observe, when the buffer
    changes.

    :meth:`propose_at_reset` (called by :class:`~dcg.transforms.ResetGoal` with the reset rows, which must hold
    ``observation_key``) draws ``candidates`` achieved goals per env being reset, rates them with the agent's
    ``value_fn(observation, goal)`` (attach it with :meth:`attach_agent`; ``recipes/her.py`` gives ``Q(s, pi(s, g),
    g)``), moves the cutoff (:meth:`AdaptiveCutoff.update <dcg.proposers.cutoff.AdaptiveCutoff.update>`) and picks
    with :func:`mega_choice`. The successes that move the cutoff are those of the episodes observed so far (the
    reference counts the episodes that ended before the previous proposal: one collection later). Before the first
    observe (no achieved goal yet) the goals are drawn uniformly from ``targets``, as the reference keeps the env's
    desired goal then.

    Args:
        targets (tensor [m, goal_dim]): the goals used before any achieved goal is known (the desired goals).

    Keyword Args:
        gamma (float): the critic's discount, in ``(0, 1]`` (sets the cutoff's floor).
        horizon (int): the episode length, ``>= 1`` (sets the cutoff's floor).
        candidates (int): achieved goals sampled per env being reset, ``>= 1``. Default ``100`` (``num_sampled_ags``).
        kde_samples (int): achieved goals the KDE is fitted on, ``>= 1``. Default ``10000``.
        bandwidth (float): the KDE's bandwidth in standardised units, ``> 0``. Default ``0.1``.
        initial_cutoff (float): the first and highest cutoff. Default ``-3.0``.
        cutoff_window (int): the episodes whose success rate moves the cutoff. Default ``10``.
        cutoff_low, cutoff_high (float): the success rates that raise / lower the cutoff. Defaults ``0.3``, ``0.7``.
        buffer_size (int): the most achieved goals kept, ``>= 1``. Default ``1_000_000``.
        observation_key (NestedKey): the start state in the reset rows. Default ``"observation"``.
        achieved_goal_key (NestedKey): the achieved goals in observed batches. Default ``("next", "achieved_goal")``.
        success_key (NestedKey): the success flags in observed batches. Default ``("next", "success")``.
        traj_key, done_key, mask_key (NestedKey): how episodes are told apart (:func:`dcg.trajectories.
            finished_episodes`). Defaults ``("collector", "traj_ids")``, ``("next", "done")``,
            ``("collector", "mask")``.
        seed (int, optional): seeds the proposer's generator (candidates, KDE samples, target draws).
        device (torch.device or str, optional): where goals are returned. Default CPU.

    Attributes:
        cutoff (AdaptiveCutoff): the reachability cutoff.
        kde (GaussianKDE): the density of achieved goals (fitted at each observe).
        achieved (RingBuffer): the achieved goals seen (entry ``"goal"``).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from dcg.proposers import MEGAProposer
        >>> targets = torch.tensor([[0.5, 0.0]])
        >>> proposer = MEGAProposer(targets, gamma=0.98, horizon=50, candidates=20, seed=0)
        >>> proposer.attach_agent(value_fn=lambda s, g: -10 * (g - s[:, :2]).norm(dim=-1))  # about -steps
        MEGAProposer(num_targets=1, achieved=0, cutoff=-3.0, device=cpu)
        >>> start = TensorDict({"observation": torch.zeros(2, 4)}, batch_size=[2])
        >>> proposer.propose_at_reset(start).tolist()  # nothing achieved yet: the targets
        [[0.5, 0.0], [0.5, 0.0]]
        >>> x = torch.cat([torch.zeros(40), torch.linspace(0, 0.25, 10)])  # mostly at the start, a few further
        >>> achieved = torch.stack([x, torch.zeros(50)], -1).reshape(1, 50, 2)
        >>> done = torch.zeros(1, 50, 1, dtype=torch.bool)
        >>> done[0, -1] = True
        >>> _ = proposer.observe(TensorDict(
        ...     {("next", "achieved_goal"): achieved, ("next", "success"): ~done, ("next", "done"): done},
        ...     batch_size=[1, 50],
        ... ))
        >>> goals = proposer.propose_at_reset(start)
        >>> bool((goals[:, 0] > 0).all() and (goals[:, 0] <= 0.3).all())  # rare, and at most 3 steps away
        True
    """

    needs_agent = ("value_fn",)

    def __init__(
        self,
        targets: torch.Tensor,
        *,
        gamma: float,
        horizon: int,
        candidates: int = 100,
        kde_samples: int = 10_000,
        bandwidth: float = 0.1,
        initial_cutoff: float = -3.0,
        cutoff_window: int = 10,
        cutoff_low: float = 0.3,
        cutoff_high: float = 0.7,
        buffer_size: int = 1_000_000,
        observation_key: NestedKey = "observation",
        achieved_goal_key: NestedKey = ("next", "achieved_goal"),
        success_key: NestedKey = ("next", "success"),
        traj_key: NestedKey = ("collector", "traj_ids"),
        done_key: NestedKey = ("next", "done"),
        mask_key: NestedKey = ("collector", "mask"),
        seed: int | None = None,
        device: torch.device | str | None = None,
    ) -> None:
        targets = check_goals(targets, "targets").cpu()
        self.num_candidates = check_count(candidates, "candidates", minimum=1)
        self.kde_samples = check_count(kde_samples, "kde_samples", minimum=1)
        if (
            isinstance(initial_cutoff, bool)
            or not isinstance(initial_cutoff, (int, float))
            or not math.isfinite(initial_cutoff)
        ):
            raise ValueError(f"initial_cutoff must be a finite number, got {initial_cutoff!r}.")
        check_count(cutoff_window, "cutoff_window", minimum=1)
        if check_fraction(cutoff_low, "cutoff_low") >= check_fraction(cutoff_high, "cutoff_high"):
            raise ValueError(f"cutoff_low must be < cutoff_high, got {cutoff_low} and {cutoff_high}.")
        self.kde = GaussianKDE(bandwidth)
        self.cutoff = AdaptiveCutoff(
            gamma=gamma, horizon=horizon, initial=initial_cutoff, window=cutoff_window, low=cutoff_low, high=cutoff_high
        )
        self.achieved = RingBuffer(buffer_size)
        super().__init__(targets.shape[1], seed=seed, device=device)
        self.targets = targets.clone()
        self.observation_key = unravel_key(observation_key)
        self.achieved_goal_key = unravel_key(achieved_goal_key)
        self.success_key = unravel_key(success_key)
        self.traj_key = unravel_key(traj_key)
        self.done_key = unravel_key(done_key)
        self.mask_key = unravel_key(mask_key)

    @property
    def reset_keys(self) -> tuple[NestedKey, ...]:
        """The start state: ``(observation_key,)``."""
        return (self.observation_key,)

    @property
    def num_targets(self) -> int:
        """The number of targets."""
        return self.targets.shape[0]

    # -- observing ------------------------------------------------------------------------------------------------
    def observe(self, batch: TensorDictBase) -> ObserveRecord:
        """Store the batch's achieved goals, record its finished episodes' success, refit the KDE.

        Args:
            batch (TensorDictBase): a collector's batch with ``achieved_goal_key``, ``success_key`` and
                ``traj_key`` (or ``done_key``). An empty batch changes nothing.

        Raises:
            KeyError: naming the entry, if one is missing.
            ValueError: if the achieved goals are mis-shaped or not finite.
        """
        who = type(self).__name__
        goals = achieved_goals(batch, self.achieved_goal_key, self.goal_dim, who)
        if goals.shape[0] == 0:
            return ObserveRecord()
        keep = collector_mask(batch, goals.shape[0], mask_key=self.mask_key)
        _, success = finished_episodes(
            batch,
            success_key=self.success_key,
            traj_key=self.traj_key,
            done_key=self.done_key,
            mask_key=self.mask_key,
            who=f"{who}.observe",
        )
        goals = goals if keep is None else goals[keep]
        self.cutoff.record(success)
        if goals.shape[0]:
            self.achieved.extend({"goal": goals})
        if len(self.achieved):
            self._fit_density()
        logger.debug(
            "%s.observe: %d achieved goals (%d kept), %d episodes (%d successful), cutoff %.2f.",
            who,
            goals.shape[0],
            len(self.achieved),
            success.numel(),
            int(success.sum()),
            self.cutoff.value,
        )
        return ObserveRecord()

    def _fit_density(self) -> None:
        self.kde.fit(self.achieved.sample(self.kde_samples, generator=self.generator)["goal"])

    # -- proposing ------------------------------------------------------------------------------------------------
    def _propose(self, n: int) -> torch.Tensor:
        raise RuntimeError(
            f"{type(self).__name__} chooses goals for the start states of the envs being reset: call "
            "propose_at_reset(reset_data) with their reset output (ResetGoal does), not propose(n)."
        )

    def _draw_targets(self, k: int) -> torch.Tensor:
        return self.targets[torch.randint(self.num_targets, (k,), generator=self.generator)]

    def values(self, observation: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """The agent's values of ``goals`` ``[k, m, goal_dim]`` from the start states ``observation`` ``[k, ...]``.

        Returns:
            a float32 CPU tensor ``[k, m]``.

        Raises:
            RuntimeError: without an attached ``value_fn``, or if it returns a wrong shape or non-finite values.
        """
        value_fn = self.agent_fn("value_fn")
        k, m = goals.shape[:2]
        states = observation.reshape(k, -1)
        flat_states = states.repeat_interleave(m, 0)
        values = value_fn(flat_states, goals.reshape(k * m, self.goal_dim).to(flat_states.device))
        if not isinstance(values, torch.Tensor) or values.numel() != k * m:
            got = tuple(values.shape) if isinstance(values, torch.Tensor) else type(values).__name__
            raise RuntimeError(f"value_fn(observation [{k * m}, ...], goal [{k * m}, {self.goal_dim}]) returned {got}.")
        values = values.detach().reshape(k, m).cpu().float()
        if not bool(torch.isfinite(values).all()):
            raise RuntimeError("value_fn returned NaN or infinite values.")
        return values

    def _mega_goals(self, observation: torch.Tensor) -> torch.Tensor:
        k = observation.shape[0]
        candidates = self.achieved.sample((k, self.num_candidates), generator=self.generator)["goal"]
        values = self.values(observation, candidates)
        cutoff = self.cutoff.update(values)
        log_density = self.kde.log_density(candidates)
        choice = mega_choice(values, log_density, cutoff)
        logger.debug(
            "%s: %d goals, cutoff %.2f, %.0f %% of the candidates viable.",
            type(self).__name__,
            k,
            cutoff,
            100 * float((values >= cutoff).float().mean()),
        )
        return candidates[torch.arange(k), choice]

    def _propose_at_reset(self, reset_data: TensorDictBase) -> torch.Tensor:
        k = reset_data.batch_size[0]
        if len(self.achieved) == 0 or not self.kde.ready:
            return self._draw_targets(k)
        return self._mega_goals(reset_data.get(self.observation_key))

    # -- checkpointing --------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state.update(
            num_targets=self.num_targets,
            achieved=self.achieved.state_dict(),
            kde=self.kde.state_dict(),
            cutoff=self.cutoff.state_dict(),
        )
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        if not isinstance(state_dict, dict) or not {"achieved", "kde", "cutoff"} <= set(state_dict):
            raise ValueError(
                f"{type(self).__name__}.load_state_dict expects a dict with 'achieved', 'kde' and 'cutoff' (a "
                f"state_dict()), got {type(state_dict).__name__}."
            )
        num_targets = state_dict.get("num_targets", self.num_targets)
        if num_targets != self.num_targets:
            raise ValueError(f"state_dict is for {num_targets} targets, but there are {self.num_targets} targets.")
        super().load_state_dict(state_dict)
        self.achieved.load_state_dict(state_dict["achieved"])
        self.kde.load_state_dict(state_dict["kde"])
        self.cutoff.load_state_dict(state_dict["cutoff"])

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(num_targets={self.num_targets}, achieved={len(self.achieved)}, "
            f"cutoff={self.cutoff.value}, device={self.device})"
        )
