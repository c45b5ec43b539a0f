"""A fixed standard deviation for a Gaussian policy head: ``loc -> (loc, scale)`` with a constant scale."""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["FixedNormalScale"]


class FixedNormalScale(nn.Module):
    """Appends a constant, untrained scale to a location: ``forward(loc) -> (loc, scale * ones_like(loc))``.

    The drop-in counterpart of TorchRL's ``AddStateIndependentNormalScale`` (which learns the scale) for policies
    whose exploration noise is fixed, as in GoalGAN's reference code (rllab-curriculum's maze experiments use a
    Gaussian MLP policy with ``learn_std=False``: "different goals will require different variances").

    Args:
        scale (float): the standard deviation, ``> 0``.

    Examples:
        >>> import torch
        >>> from dcg.modules import FixedNormalScale
        >>> loc, scale = FixedNormalScale(1.0)(torch.zeros(3, 2))
        >>> scale
        tensor([[1., 1.],
                [1., 1.],
                [1., 1.]])
        >>> list(FixedNormalScale(0.5).parameters())
        []
    """

    def __init__(self, scale: float) -> None:
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not 0 < scale < float("inf"):
            raise ValueError(f"scale must be a positive finite number, got {scale!r}.")
        super().__init__()
        self.scale = float(scale)

    def forward(self, loc: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return loc, torch.full_like(loc, self.scale)

    def extra_repr(self) -> str:
        return f"scale={self.scale}"
