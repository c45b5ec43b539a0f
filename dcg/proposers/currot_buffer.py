"""CURROT's success buffer: the contexts (goals) on which the learner met the performance threshold, and the
exploration around them that CURROT's particles start each update from.

This is ``WassersteinSuccessBuffer`` of psclklnk/currot (main branch, ``deep_sprl/teachers/spl/currot.py``) on
torch tensors and a torch generator:

- **until the threshold is reached** (the median return in the buffer above ``delta``), the buffer keeps the best
  contexts seen: a new episode enters if its return is at least the buffer's median, the lower part of the buffer
  making room, and the buffer (sorted by return) grows up to ``size``;
- **afterwards** only successful contexts (return ``>= delta``) enter: they replace unsuccessful ones first, and
  once the buffer is full of successes the ``size`` contexts closest to the current particles are kept (an optimal
  assignment, :func:`scipy.optimize.linear_sum_assignment`);
- :meth:`SuccessBuffer.read_update` returns ``size`` contexts drawn from the buffer (the upper half, in proportion
  to the returns above the median, before the threshold; all of it, topped up uniformly, after) with Gaussian noise
  of standard deviation ``0.005 epsilon + (delta - return) / (delta - min_return) (high - low) / 4``, redrawn up to
  10 times while outside the context bounds, then clipped.

Deviations, on edge cases only: ties between equal returns are sorted stably (NumPy's default sort is not stable) and
the lowest returns are dropped by a stable sort rather than ``argpartition``; ``min_return`` is the lowest return
seen so far, not only in the first update (the same whenever the first update holds the lowest return, e.g. a
failure among binary returns; the reference's noise scale turns negative otherwise).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

__all__ = ["SuccessBuffer"]


def linear_sum_assignment(cost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`scipy.optimize.linear_sum_assignment` of a cost matrix, scipy imported on the first call.

    scipy is no dependency of dcg's core: CURROT, the only curriculum that assigns, takes it from the ``currot``
    extra (``pip install 'dcg[currot]'``).

    Raises:
        ImportError: if scipy is not installed, saying which extra brings it.
    """
    try:
        from scipy.optimize import linear_sum_assignment as assign
    except ImportError as error:
        raise ImportError("CURROT's optimal assignment needs scipy: pip install 'dcg[currot]'") from error
    return assign(cost)


class SuccessBuffer:
    """CURROT's buffer of successful contexts (see the module docstring).

    Args:
        delta (float): the performance threshold (CURROT's ``perf_lb``).
        size (int): the most contexts kept, the number of CURROT's particles, ``>= 2``.
        epsilon (float): CURROT's distance bound, ``> 0`` (the smallest noise is ``0.005 epsilon``).
        low, high (tensor [d]): the context bounds, ``low < high``.

    Attributes:
        contexts (tensor [B, d]): the kept contexts (one placeholder with return ``-inf`` before the first update).
        returns (tensor [B]): their returns.
        delta_reached (bool): whether the median return has passed ``delta``.

    Examples:
        >>> import torch
        >>> from dcg.proposers.currot_buffer import SuccessBuffer
        >>> buffer = SuccessBuffer(0.5, 4, 0.1, torch.zeros(1), torch.ones(1))
        >>> contexts, returns = torch.tensor([[0.1], [0.2], [0.3]]), torch.tensor([0.0, 1.0, 1.0])
        >>> fail_contexts, _ = buffer.update(contexts, returns, torch.rand(4, 1))
        >>> buffer.returns.tolist(), fail_contexts.tolist()  # all enter (at least the median -inf), sorted
        ([0.0, 1.0, 1.0], [])
        >>> buffer.read_update(generator=torch.Generator().manual_seed(0)).shape
        torch.Size([4, 1])
    """

    def __init__(self, delta: float, size: int, epsilon: float, low: torch.Tensor, high: torch.Tensor) -> None:
        if isinstance(size, bool) or not isinstance(size, int) or size < 2:
            raise ValueError(f"size must be an int >= 2, got {size!r}.")
        if isinstance(epsilon, bool) or not isinstance(epsilon, (int, float)) or not 0 < epsilon < math.inf:
            raise ValueError(f"epsilon must be a finite number > 0, got {epsilon!r}.")
        self.low, self.high = low.double().clone(), high.double().clone()
        d = self.low.shape[0]
        self.delta, self.size, self.epsilon = float(delta), size, float(epsilon)
        self.delta_stds = (self.high - self.low) / 4
        self.min_stds = torch.full((d,), 0.005 * self.epsilon, dtype=torch.float64)
        self.contexts = torch.zeros(1, d, dtype=torch.float64)
        self.returns = torch.tensor([-math.inf], dtype=torch.float64)
        self.delta_reached = False
        self.min_return: float | None = None

    # -- updating -------------------------------------------------------------------------------------------------
    def update(
        self, contexts: torch.Tensor, returns: torch.Tensor, current_samples: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Add the episodes ``(contexts [n, d], returns [n])`` (``n < size``); the contexts and returns not kept.

        Args:
            current_samples (tensor [size, d]): the particles the buffer is matched to once full of successes (the
                reference passes target samples here).
        """
        contexts, returns = contexts.double(), returns.double()
        if contexts.shape[0] >= self.size:
            raise ValueError(f"an update must hold fewer than size={self.size} episodes, got {contexts.shape[0]}.")
        low = float(returns.min())
        self.min_return = low if self.min_return is None else min(self.min_return, low)
        if not self.delta_reached:
            self.delta_reached, self.contexts, self.returns, rejected = self._update_delta_not_reached(
                contexts, returns
            )
        else:
            self.contexts, self.returns, rejected = self._update_delta_reached(contexts, returns, current_samples)
        return contexts[rejected], returns[rejected]

    def _update_delta_not_reached(
        self, contexts: torch.Tensor, returns: torch.Tensor
    ) -> tuple[bool, torch.Tensor, torch.Tensor, torch.Tensor]:
        med_idx = self.returns.shape[0] // 2
        mask = returns >= self.returns[med_idx]
        n_new = int(mask.sum())
        offset_idx = min(med_idx + 1, n_new)  # the buffer never shrinks
        new_returns = torch.cat([returns[mask], self.returns[offset_idx:]])
        new_contexts = torch.cat([contexts[mask], self.contexts[offset_idx:]])
        order = torch.argsort(new_returns, stable=True)
        rejected = ~mask
        if new_returns.shape[0] > self.size:
            order = order[-self.size :]
            kept_new = torch.zeros(n_new, dtype=torch.bool)
            kept_new[order[order < n_new]] = True
            rejected[mask] = ~kept_new
        reached = bool(self.returns[self.returns.shape[0] // 2] > self.delta)  # the buffer before this update
        return reached, new_contexts[order], new_returns[order], rejected

    def _update_delta_reached(
        self, contexts: torch.Tensor, returns: torch.Tensor, current_samples: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        mask = returns >= self.delta
        n_new = int(mask.sum())
        if n_new == 0:
            return self.contexts, self.returns, ~mask
        remove = self.returns < self.delta
        if not bool(remove.any()) and self.returns.shape[0] >= self.size:
            extended_contexts = torch.cat([self.contexts, contexts[mask]])
            extended_returns = torch.cat([self.returns, returns[mask]])
            distances = torch.cdist(extended_contexts, current_samples.double()).square()
            rows, _ = linear_sum_assignment(distances.numpy())
            rows = torch.as_tensor(rows, dtype=torch.long)
            kept_new = torch.zeros(n_new, dtype=torch.bool)
            kept_new[rows[rows >= self.contexts.shape[0]] - self.contexts.shape[0]] = True
            new_mask = mask.clone()
            new_mask[mask] = kept_new
            return extended_contexts[rows], extended_returns[rows], ~new_mask
        if n_new < int(remove.sum()):  # replace the n_new lowest returns
            remove = torch.zeros_like(remove)
            remove[torch.argsort(self.returns, stable=True)[:n_new]] = True
        new_returns = torch.cat([returns[mask], self.returns[~remove]])[: self.size]
        new_contexts = torch.cat([contexts[mask], self.contexts[~remove]])[: self.size]
        return new_contexts, new_returns, ~mask

    # -- reading --------------------------------------------------------------------------------------------------
    def read_train(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Copies of the kept contexts and returns (CURROT's performance model learns from them)."""
        return self.contexts.clone(), self.returns.clone()

    def read_update(self, *, generator: torch.Generator | None = None) -> torch.Tensor:
        """``size`` noisy contexts around the kept ones, within the bounds (see the module docstring): ``[size, d]``."""
        spread = self.delta - (self.min_return if self.min_return is not None else self.delta)
        shortfall = (self.delta - self.returns).clamp_min(0.0)
        scales = shortfall / spread if spread > 0 else torch.zeros_like(shortfall)
        stds = self.min_stds[None, :] + scales[:, None] * self.delta_stds[None, :]
        n = self.returns.shape[0]
        if not self.delta_reached:
            offset = n // 2
            sub_returns, sub_contexts, sub_stds = self.returns[offset:], self.contexts[offset:], stds[offset:]
            probs = sub_returns - self.returns[offset - 1]
            norm = float(probs.sum())
            if norm == 0 or not math.isfinite(norm):
                probs = torch.full_like(probs, 1.0 / probs.shape[0])
            else:
                probs = probs / norm
            index = torch.multinomial(probs, self.size, replacement=True, generator=generator)
            sampled, sampled_stds = sub_contexts[index], sub_stds[index]
        else:
            extra = torch.randint(n, (self.size - n,), generator=generator)
            sampled = torch.cat([self.contexts, self.contexts[extra]])
            sampled_stds = torch.cat([stds, stds[extra]])
        noise = torch.randn(sampled.shape, generator=generator, dtype=torch.float64)
        out = sampled + sampled_stds * noise
        invalid = ((out < self.low) | (out > self.high)).any(-1)
        for _ in range(10):
            if not bool(invalid.any()):
                break
            redraw = torch.randn(int(invalid.sum()), out.shape[1], generator=generator, dtype=torch.float64)
            out[invalid] = sampled[invalid] + sampled_stds[invalid] * redraw
            invalid = ((out < self.low) | (out > self.high)).any(-1)
        return torch.minimum(torch.maximum(out, self.low), self.high)

    # -- checkpointing ------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The kept contexts and returns, whether the threshold was reached, the lowest return (plain values)."""
        return {
            "contexts": self.contexts.clone(),
            "returns": self.returns.clone(),
            "delta_reached": self.delta_reached,
            "min_return": self.min_return,
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict`.

        Raises:
            ValueError: if the state is not a buffer's of this dimension and size.
        """
        if not isinstance(state_dict, dict) or not {"contexts", "returns", "delta_reached"} <= set(state_dict):
            raise ValueError(f"SuccessBuffer.load_state_dict expects a dict from state_dict(), got {state_dict!r}.")
        contexts, returns = state_dict["contexts"].double(), state_dict["returns"].double()
        d = self.low.shape[0]
        if contexts.ndim != 2 or contexts.shape[1] != d or returns.shape != contexts.shape[:1]:
            raise ValueError(f"state_dict holds contexts {tuple(contexts.shape)} for a buffer of dimension {d}.")
        if contexts.shape[0] > self.size:
            raise ValueError(f"state_dict holds {contexts.shape[0]} contexts, more than size={self.size}.")
        self.contexts, self.returns = contexts.clone(), returns.clone()
        self.delta_reached = bool(state_dict["delta_reached"])
        self.min_return = state_dict.get("min_return")

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(delta={self.delta}, size={self.size}, kept={self.returns.shape[0]}, "
            f"delta_reached={self.delta_reached})"
        )
