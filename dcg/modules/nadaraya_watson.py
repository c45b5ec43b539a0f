"""NadarayaWatson: kernel regression of episode returns on contexts (CURROT's estimate of the learner's performance).

CURROT (Klink et al. 2022) predicts the learner's expected return at a context (here: a goal) from the returns of
recent episodes by Nadaraya-Watson regression with a Gaussian kernel, ``f(x) = sum_i w_i(x) y_i`` with ``w(x) =
softmax_i(-|x - x_i|^2 / (2 l^2))`` (psclklnk/currot, ``deep_sprl/teachers/util.py``: ``NadarayaWatson``, and its
NumPy twin ``NadarayaWatsonPy``). This is the exact estimate over all the data, as ``NadarayaWatsonPy`` computes it;
the reference's C++ version sums over at most ``n_max`` random neighbours within ``3 l`` (or the 10 nearest when
there are none), an approximation of the same quantity.
"""

from __future__ import annotations

import math

import torch

__all__ = ["NadarayaWatson"]


class NadarayaWatson:
    """Gaussian-kernel Nadaraya-Watson regression of ``returns`` on ``contexts``.

    Args:
        contexts (tensor [N, d]): the inputs, ``N >= 1``, finite.
        returns (tensor [N]): the outputs, finite.
        lengthscale (float): the kernel's standard deviation ``l``, ``> 0`` (CURROT: ``0.3 sqrt(epsilon)``).

    Examples:
        >>> import torch
        >>> from dcg.modules.nadaraya_watson import NadarayaWatson
        >>> model = NadarayaWatson(torch.tensor([[0.0], [1.0]]), torch.tensor([0.0, 1.0]), lengthscale=0.1)
        >>> [round(v, 6) for v in model(torch.tensor([[0.0], [0.5], [5.0]])).tolist()]  # far out: the nearest's
        [0.0, 0.5, 1.0]
    """

    CHUNK = 4096  # query rows per block of the distance matrix

    def __init__(self, contexts: torch.Tensor, returns: torch.Tensor, lengthscale: float) -> None:
        if not isinstance(contexts, torch.Tensor) or contexts.ndim != 2 or contexts.shape[0] == 0:
            got = tuple(contexts.shape) if isinstance(contexts, torch.Tensor) else type(contexts).__name__
            raise ValueError(f"contexts must be a [N, d] tensor with N >= 1, got {got}.")
        if not isinstance(returns, torch.Tensor) or returns.shape != contexts.shape[:1]:
            got = tuple(returns.shape) if isinstance(returns, torch.Tensor) else type(returns).__name__
            raise ValueError(f"returns must be a [{contexts.shape[0]}] tensor (one per context), got {got}.")
        if isinstance(lengthscale, bool) or not isinstance(lengthscale, (int, float)) or not 0 < lengthscale < math.inf:
            raise ValueError(f"lengthscale must be a finite number > 0, got {lengthscale!r}.")
        self.contexts = contexts.detach().cpu().double()
        self.returns = returns.detach().cpu().double()
        if not bool(torch.isfinite(self.contexts).all() and torch.isfinite(self.returns).all()):
            raise ValueError("contexts and returns must be finite.")
        self.lengthscale = float(lengthscale)

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        """The predicted return at each point of ``x`` ``[..., d]``: a float64 tensor ``[...]``."""
        d = self.contexts.shape[1]
        if not isinstance(x, torch.Tensor) or x.ndim < 1 or x.shape[-1] != d:
            got = tuple(x.shape) if isinstance(x, torch.Tensor) else type(x).__name__
            raise ValueError(f"x must be a [..., {d}] tensor, got {got}.")
        flat = x.detach().cpu().double().reshape(-1, d)
        out = torch.empty(flat.shape[0], dtype=torch.float64)
        for start in range(0, flat.shape[0], self.CHUNK):
            block = flat[start : start + self.CHUNK]
            log_w = -torch.cdist(block, self.contexts).square() / (2 * self.lengthscale**2)
            out[start : start + self.CHUNK] = torch.softmax(log_w, dim=1) @ self.returns
        return out.reshape(x.shape[:-1])

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n={self.contexts.shape[0]}, lengthscale={self.lengthscale})"
