"""OMEGA (Pitis et al. 2020, section 5): MEGA that hands over to the desired goals as the achieved goals cover them.

OMEGA mixes MEGA's goals with the desired goal distribution (in dcg: the targets). After every observed batch it
estimates how far the achieved goals are from covering the desired ones, ``KL(p_dg || p_ag)``, from KDEs of both
(standardised alike) evaluated at desired-goal samples, and sets

    ``alpha = 1 / max(beta + mean log p_dg(g) - mean log p_ag(g), 1)``,  ``g ~ p_dg``,

with ``beta = -3``. Each env being reset then keeps a desired goal with probability ``alpha`` (when that goal's value
from the start state is not below MEGA's cutoff) and takes MEGA's goal otherwise. ``alpha`` is ``0`` until the
first estimate. The reference is spitis/mrl, ``mrl/modules/curiosity.py`` (``CuriosityAlphaMixtureModule``, with
1000 desired-goal samples standardised by the achieved-goal KDE's statistics; its use in
``AchievedGoalCuriosity``: ``replace_goal = random > alpha or Q(s0, dg) < cutoff``).
"""

from __future__ import annotations

import logging
import math
from typing import Any

import torch
from tensordict import TensorDictBase

from dcg.modules.kde import GaussianKDE
from dcg.proposers.checks import check_count
from dcg.proposers.mega import MEGAProposer
from dcg.proposers.proposer import ObserveRecord

__all__ = ["OMEGAProposer", "omega_alpha"]

logger = logging.getLogger(__name__)


def omega_alpha(log_p_desired: torch.Tensor, log_p_achieved: torch.Tensor, beta: float = -3.0) -> float:
    """OMEGA's mixing probability ``1 / max(beta + mean(log_p_desired) - mean(log_p_achieved), 1)``.

    Args:
        log_p_desired (tensor [n]): the desired-goal KDE's log densities at desired-goal samples.
        log_p_achieved (tensor [n]): the achieved-goal KDE's log densities at the same samples.
        beta (float): the offset. Default ``-3.0``.

    Examples:
        >>> import torch
        >>> from dcg.proposers.omega import omega_alpha
        >>> omega_alpha(torch.tensor([1.0, 1.0]), torch.tensor([-4.0, -6.0]))  # KL about 6: alpha = 1 / (6 - 3)
        0.3333333333333333
        >>> omega_alpha(torch.tensor([1.0]), torch.tensor([0.5]))  # covered: all desired goals
        1.0
    """
    kl = float(log_p_desired.mean()) - float(log_p_achieved.mean())
    return 1.0 / max(beta + kl, 1.0)


class OMEGAProposer(MEGAProposer):
    """OMEGA's goals: a desired goal with probability ``alpha`` (if viable), else MEGA's (see the module docstring).

    Everything of :class:`~dcg.proposers.MEGAProposer` applies; in addition :meth:`observe` updates :attr:`alpha`
    from ``desired_samples`` targets drawn with replacement, and :meth:`propose_at_reset` draws one target per env
    being reset, rates it with ``value_fn`` and keeps it with probability ``alpha`` unless its value is below the
    cutoff.

    Args:
        targets (tensor [m, goal_dim]): the desired goals (the target distribution).

    Keyword Args:
        beta (float): the offset of the mixing rule, finite. Default ``-3.0``.
        desired_samples (int): targets drawn for the desired-goal KDE and the estimate, ``>= 1``. Default ``1000``.
        **kwargs: :class:`~dcg.proposers.MEGAProposer`'s keyword arguments (``gamma`` and ``horizon`` needed).

    Attributes:
        alpha (float): the probability of keeping a desired goal (``0`` before the first estimate).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from dcg.proposers import OMEGAProposer
        >>> targets = torch.tensor([[0.1, 0.0], [0.12, 0.0]])
        >>> proposer = OMEGAProposer(targets, gamma=0.98, horizon=50, candidates=10, seed=0)
        >>> _ = proposer.attach_agent(value_fn=lambda s, g: -10 * g.norm(dim=-1))
        >>> achieved = (torch.arange(50.0) / 200).reshape(1, 50, 1).expand(1, 50, 2) * torch.tensor([1.0, 0.0])
        >>> done = torch.zeros(1, 50, 1, dtype=torch.bool)
        >>> done[0, -1] = True
        >>> _ = proposer.observe(TensorDict(
        ...     {("next", "achieved_goal"): achieved, ("next", "success"): done, ("next", "done"): done},
        ...     batch_size=[1, 50],
        ... ))
        >>> 0 < proposer.alpha <= 1  # the achieved goals cover the targets partly
        True
        >>> proposer.propose_at_reset(TensorDict({"observation": torch.zeros(3, 4)}, batch_size=[3])).shape
        torch.Size([3, 2])
    """

    def __init__(
        self, targets: torch.Tensor, *, beta: float = -3.0, desired_samples: int = 1000, **kwargs: Any
    ) -> None:
        if isinstance(beta, bool) or not isinstance(beta, (int, float)) or not math.isfinite(beta):
            raise ValueError(f"beta must be a finite number, got {beta!r}.")
        self.beta = float(beta)
        self.desired_samples = check_count(desired_samples, "desired_samples", minimum=1)
        self.alpha = 0.0
        super().__init__(targets, **kwargs)

    # -- observing ------------------------------------------------------------------------------------------------
    def observe(self, batch: TensorDictBase) -> ObserveRecord:
        """MEGA's :meth:`~dcg.proposers.MEGAProposer.observe`, then a new :attr:`alpha`."""
        fitted = self.kde.samples
        record = super().observe(batch)
        if self.kde.ready and self.kde.samples is not fitted:  # the achieved-goal KDE was refitted
            self.alpha = self._estimate_alpha()
        return record

    def _estimate_alpha(self) -> float:
        desired = self._draw_targets(self.desired_samples)
        desired_kde = GaussianKDE(self.kde.bandwidth).fit(desired, mean=self.kde.mean, std=self.kde.std)
        alpha = omega_alpha(desired_kde.log_density(desired), self.kde.log_density(desired), self.beta)
        logger.debug("%s: alpha %.3f.", type(self).__name__, alpha)
        return alpha

    # -- proposing ------------------------------------------------------------------------------------------------
    def _propose_at_reset(self, reset_data: TensorDictBase) -> torch.Tensor:
        k = reset_data.batch_size[0]
        if len(self.achieved) == 0 or not self.kde.ready:
            return self._draw_targets(k)
        observation = reset_data.get(self.observation_key)
        goals = self._mega_goals(observation)  # moves the cutoff first, as the reference does
        desired = self._draw_targets(k)
        desired_values = self.values(observation, desired.unsqueeze(1))[:, 0]
        replace = (torch.rand(k, generator=self.generator) > self.alpha) | (desired_values < self.cutoff.value)
        return torch.where(replace.unsqueeze(-1), goals, desired)

    # -- checkpointing --------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state["alpha"] = self.alpha
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        super().load_state_dict(state_dict)
        self.alpha = float(state_dict.get("alpha", 0.0))

    def __repr__(self) -> str:
        return super().__repr__()[:-1] + f", alpha={self.alpha:.3f})"
