"""GaussianKDE: a Gaussian kernel density estimate of goals, on standardised samples (MEGA's and OMEGA's density).

MEGA (Pitis et al. 2020) models the density of achieved goals with scikit-learn's ``KernelDensity(kernel="gaussian",
bandwidth=0.1)`` fitted on samples standardised by their own mean and standard deviation (plus ``1e-4``), and scores
goals by their log density in that standardised space (spitis/mrl, ``mrl/modules/density.py``,
``RawKernelDensity``). This is the same estimate in torch: exact (no tree), in chunks to bound memory.
"""

from __future__ import annotations

import math
from typing import Any

import torch

__all__ = ["GaussianKDE"]


def _copy(tensor: torch.Tensor | None) -> torch.Tensor | None:
    return None if tensor is None else tensor.clone()


class GaussianKDE:
    """Gaussian kernel density: ``log p(x) = logsumexp_i(-|z - z_i|^2 / (2 h^2)) - log N - d/2 log(2 pi h^2)``.

    ``z = (x - mean) / std`` is the standardised point and ``z_i`` the standardised samples; ``mean`` and ``std`` are
    the samples' own (``std + 1e-4``, as in MEGA's reference code) unless given, and with ``normalize=False`` they are
    0 and 1. The density is the one of ``z`` (no Jacobian of the standardisation), as scikit-learn's
    ``score_samples`` on standardised inputs gives it: what MEGA ranks goals by and what OMEGA's mixing rule compares.

    Args:
        bandwidth (float): the kernel's standard deviation ``h`` in standardised units, ``> 0``. Default ``0.1``
            (MEGA's).

    Keyword Args:
        normalize (bool): standardise by the samples' mean and standard deviation. Default ``True``.

    Attributes:
        samples (tensor [N, d] or None): the standardised samples (``None`` before :meth:`fit`).
        mean, std (tensor [d] or None): the standardisation.

    Examples:
        >>> import math, torch
        >>> from dcg.modules.kde import GaussianKDE
        >>> kde = GaussianKDE(bandwidth=1.0, normalize=False).fit(torch.zeros(1, 1))
        >>> round(kde.log_density(torch.zeros(1, 1)).item(), 6) == round(-0.5 * math.log(2 * math.pi), 6)
        True
        >>> kde = GaussianKDE().fit(torch.tensor([[0.0], [0.0], [0.0], [1.0]]))
        >>> bool(kde.log_density(torch.tensor([[1.0]])) < kde.log_density(torch.tensor([[0.0]])))  # rarer
        True
    """

    CHUNK = 1024  # query rows per block of the distance matrix

    def __init__(self, bandwidth: float = 0.1, *, normalize: bool = True) -> None:
        if isinstance(bandwidth, bool) or not isinstance(bandwidth, (int, float)) or not 0 < bandwidth < math.inf:
            raise ValueError(f"bandwidth must be a finite number > 0, got {bandwidth!r}.")
        self.bandwidth = float(bandwidth)
        self.normalize = bool(normalize)
        self.samples: torch.Tensor | None = None
        self.mean: torch.Tensor | None = None
        self.std: torch.Tensor | None = None

    @property
    def ready(self) -> bool:
        """Whether :meth:`fit` has been called."""
        return self.samples is not None

    @property
    def dim(self) -> int | None:
        """The dimension ``d`` of the samples (``None`` before :meth:`fit`)."""
        return None if self.samples is None else self.samples.shape[1]

    def fit(
        self, samples: torch.Tensor, *, mean: torch.Tensor | None = None, std: torch.Tensor | None = None
    ) -> GaussianKDE:
        """Fit on ``samples`` ``[N, d]`` (``N >= 1``, finite); ``mean`` / ``std`` ``[d]`` replace the samples' own.

        Returns:
            ``self``.

        Raises:
            ValueError: naming the argument, if the samples are not a finite ``[N, d]`` tensor or ``mean`` / ``std``
                do not fit them.
        """
        if not isinstance(samples, torch.Tensor) or samples.ndim != 2 or samples.shape[0] == 0 or samples.shape[1] == 0:
            got = tuple(samples.shape) if isinstance(samples, torch.Tensor) else type(samples).__name__
            raise ValueError(f"samples must be a [N, d] tensor with N, d >= 1, got {got}.")
        samples = samples.detach().cpu().float()
        if not bool(torch.isfinite(samples).all()):
            raise ValueError("samples must be finite.")
        d = samples.shape[1]
        if self.normalize:
            mean = samples.mean(0) if mean is None else self._check_stat(mean, "mean", d)
            std = samples.std(0, unbiased=False) + 1e-4 if std is None else self._check_stat(std, "std", d)
            if not bool((std > 0).all()):
                raise ValueError(f"std must be > 0 everywhere, got {std.tolist()}.")
        else:
            mean, std = torch.zeros(d), torch.ones(d)
        self.mean, self.std = mean, std
        self.samples = (samples - mean) / std
        return self

    @staticmethod
    def _check_stat(value: torch.Tensor, name: str, d: int) -> torch.Tensor:
        value = torch.as_tensor(value, dtype=torch.float32).detach().cpu().reshape(-1)
        if value.shape != (d,) or not bool(torch.isfinite(value).all()):
            raise ValueError(f"{name} must be a finite tensor of shape ({d},), got {value.tolist()}.")
        return value

    def log_density(self, x: torch.Tensor) -> torch.Tensor:
        """The log density of each point of ``x`` ``[..., d]``: a float32 CPU tensor ``[...]``.

        Raises:
            RuntimeError: before :meth:`fit`.
            ValueError: if the last dimension of ``x`` is not ``d``.
        """
        if self.samples is None:
            raise RuntimeError("GaussianKDE.log_density: call fit(samples) first.")
        d = self.samples.shape[1]
        if not isinstance(x, torch.Tensor) or x.ndim < 1 or x.shape[-1] != d:
            got = tuple(x.shape) if isinstance(x, torch.Tensor) else type(x).__name__
            raise ValueError(f"x must be a [..., {d}] tensor, got {got}.")
        shape = x.shape[:-1]
        z = ((x.detach().cpu().float().reshape(-1, d)) - self.mean) / self.std
        h2 = self.bandwidth**2
        constant = -math.log(self.samples.shape[0]) - 0.5 * d * math.log(2 * math.pi * h2)
        out = torch.empty(z.shape[0])
        for start in range(0, z.shape[0], self.CHUNK):
            block = z[start : start + self.CHUNK]
            squared = torch.cdist(block, self.samples).square()
            out[start : start + self.CHUNK] = torch.logsumexp(-squared / (2 * h2), dim=1) + constant
        return out.reshape(shape)

    # -- checkpointing ------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The fit (standardised samples, mean, std; ``None`` before :meth:`fit`) and the settings."""
        return {
            "bandwidth": self.bandwidth,
            "normalize": self.normalize,
            **{name: _copy(getattr(self, name)) for name in ("samples", "mean", "std")},
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict`.

        Raises:
            ValueError: if the state is not a dict of a fit of this bandwidth, or is mis-shaped.
        """
        if not isinstance(state_dict, dict) or "samples" not in state_dict:
            raise ValueError(f"GaussianKDE.load_state_dict expects a dict from state_dict(), got {state_dict!r}.")
        if state_dict.get("bandwidth", self.bandwidth) != self.bandwidth:
            raise ValueError(
                f"state_dict is for bandwidth={state_dict['bandwidth']}, but this KDE has bandwidth={self.bandwidth}."
            )
        samples = state_dict["samples"]
        if samples is None:
            self.samples = self.mean = self.std = None
            return
        samples = torch.as_tensor(samples).float()
        d = samples.shape[1] if samples.ndim == 2 else -1
        mean, std = state_dict.get("mean"), state_dict.get("std")
        if d < 1 or mean is None or std is None or tuple(mean.shape) != (d,) or tuple(std.shape) != (d,):
            raise ValueError("state_dict['samples'] must be [N, d] with mean and std of shape (d,).")
        self.samples, self.mean, self.std = samples.clone(), mean.float().clone(), std.float().clone()

    def __repr__(self) -> str:
        n = 0 if self.samples is None else self.samples.shape[0]
        return f"{type(self).__name__}(bandwidth={self.bandwidth}, normalize={self.normalize}, samples={n})"
