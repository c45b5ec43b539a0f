"""Running mean / std normalisation of observations and goals, shared by online and target networks (HER style)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from tensordict import NestedKey
from tensordict.nn import TensorDictModule
from torch import nn

__all__ = ["RunningNormalizer", "NormalizedInput", "normalized_input"]


class RunningNormalizer:
    """Running mean and standard deviation of a vector, with clipping, as in OpenAI baselines' HER.

    ``normalize(x) = clip((x - mean) / max(std, eps), -clip, clip)``. The statistics are plain tensors, not module
    buffers, on purpose: TorchRL losses copy a network's parameters *and buffers* into target networks, whereas HER
    shares one normaliser between online and target networks. Save it with :meth:`state_dict`.

    Args:
        size (int): the vector size.

    Keyword Args:
        clip (float): the clipping range of normalised values. Default ``5``.
        eps (float): the smallest standard deviation. Default ``0.01``.
        device (torch.device or str, optional): where ``mean`` and ``std`` live (the inputs' device, so that
            :meth:`normalize` moves nothing); the sums stay on the CPU in float64. Default CPU.

    Examples:
        >>> import torch
        >>> from dcg.modules import RunningNormalizer
        >>> norm = RunningNormalizer(2)
        >>> norm.update(torch.tensor([[0.0, 10.0], [2.0, 30.0]]))
        >>> norm.normalize(torch.tensor([[1.0, 20.0]]))
        tensor([[0., 0.]])
    """

    def __init__(
        self, size: int, *, clip: float = 5.0, eps: float = 0.01, device: torch.device | str | None = None
    ) -> None:
        if not isinstance(size, int) or size < 1:
            raise ValueError(f"size must be an int >= 1, got {size!r}.")
        self.size, self.clip, self.eps = size, float(clip), float(eps)
        self.sum = torch.zeros(size, dtype=torch.float64)
        self.sumsq = torch.zeros(size, dtype=torch.float64)
        self.count = 0
        self.mean = torch.zeros(size, device=device)
        self.std = torch.ones(size, device=device)

    @property
    def device(self) -> torch.device:
        """Where ``mean`` and ``std`` live."""
        return self.mean.device

    def share_memory_(self) -> RunningNormalizer:
        """Moves ``mean`` and ``std`` (CPU) into shared memory, so that copies of the normaliser sent to other
        processes (the policy in :class:`dcg.collectors.DriverGoalCollector`'s workers) see every :meth:`update`.
        Returns ``self``."""
        self.mean.share_memory_()
        self.std.share_memory_()
        return self

    def update(self, x: torch.Tensor) -> None:
        """Add the rows of ``x`` (``[..., size]``) to the statistics."""
        x = x.detach().reshape(-1, self.size).to("cpu", torch.float64)
        self.sum += x.sum(0)
        self.sumsq += x.pow(2).sum(0)
        self.count += len(x)
        mean = self.sum / self.count
        var = (self.sumsq / self.count - mean.pow(2)).clamp_min(0)
        self.mean.copy_(mean)  # in place: a copy sharing the tensors (another process's) follows
        self.std.copy_(var.sqrt().clamp_min(self.eps))

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        mean, std = self.mean.to(x.device), self.std.to(x.device)
        return ((x - mean) / std).clamp(-self.clip, self.clip)

    def state_dict(self) -> dict[str, Any]:
        return {"sum": self.sum.clone(), "sumsq": self.sumsq.clone(), "count": self.count}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.sum, self.sumsq, self.count = state["sum"].clone(), state["sumsq"].clone(), int(state["count"])
        if self.count:
            self.update(torch.empty(0, self.size))


class NormalizedInput(nn.Module):
    """Concatenates normalised inputs, e.g. ``cat(norm_obs(observation), norm_goal(desired_goal))``."""

    def __init__(self, normalizers: Sequence[RunningNormalizer]) -> None:
        super().__init__()
        self.normalizers = list(normalizers)

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        return torch.cat([n.normalize(x) for n, x in zip(self.normalizers, inputs, strict=True)], -1)


def normalized_input(
    normalizers: Sequence[RunningNormalizer],
    in_keys: Sequence[NestedKey] = ("observation", "desired_goal"),
    out_key: NestedKey = "policy_input",
) -> TensorDictModule:
    """A :class:`~tensordict.nn.TensorDictModule` writing the normalised concatenation of ``in_keys`` to ``out_key``.

    Put it first in the actor and the critic: TorchRL losses then also apply it to the ``next`` observations.
    """
    return TensorDictModule(NormalizedInput(normalizers), in_keys=list(in_keys), out_keys=[out_key])
