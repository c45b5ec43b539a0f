"""The sliced Wasserstein distance between two equally sized particle sets, and the movement that reduces it.

CURROT moves its particles towards the target distribution along the gradient of the sliced Wasserstein distance
(psclklnk/currot, ``deep_sprl/teachers/spl/sliced_wasserstein.py``): on ``n`` random unit directions, both sets are
projected and matched in sorted order (the optimal transport in one dimension); the distance is the mean squared
difference of the matched projections, and each source particle's movement is the average over the directions of
its projected difference times the direction.
"""

from __future__ import annotations

import torch

__all__ = ["sliced_wasserstein"]


def sliced_wasserstein(
    source: torch.Tensor, target: torch.Tensor, n: int = 100, *, generator: torch.Generator | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """The sliced Wasserstein distance from ``source`` to ``target`` and the movement of each source particle.

    Args:
        source (tensor [N, d]): the particles to move.
        target (tensor [N, d]): the particles to move towards (the same number).
        n (int): the number of random projection directions, ``>= 1``. Default ``100``.

    Keyword Args:
        generator (torch.Generator, optional): draws the directions. Default: torch's global RNG.

    Returns:
        ``(distance, movements)``: a 0-d tensor and ``[N, d]`` (``source + movements`` is closer to ``target``).

    Examples:
        >>> import torch
        >>> from dcg.proposers.sliced_wasserstein import sliced_wasserstein
        >>> source = torch.tensor([[0.0], [1.0]])
        >>> distance, movements = sliced_wasserstein(source, torch.tensor([[3.0], [2.0]]), n=5)
        >>> distance.item(), movements.tolist()  # in 1-D: sorted matching, 0 -> 2 and 1 -> 3
        (4.0, [[2.0], [2.0]])
    """
    if source.ndim != 2 or target.shape != source.shape:
        raise ValueError(
            f"source and target must be [N, d] of the same shape, got {tuple(source.shape)} and {tuple(target.shape)}."
        )
    dim = source.shape[1]
    directions = torch.randn(n, dim, generator=generator, dtype=source.dtype)
    directions = directions / directions.norm(dim=-1, keepdim=True)
    source_proj = directions @ source.T  # [n, N]
    target_proj = directions @ target.T
    source_rank = source_proj.argsort(dim=-1).argsort(dim=-1)  # the rank of each source particle, per direction
    target_sorted = target_proj.sort(dim=-1).values
    differences = target_sorted.gather(1, source_rank) - source_proj  # [n, N]
    distance = differences.square().mean()
    movements = differences.T @ directions / n  # [N, d]
    return distance, movements
