"""HER's actor and critic as single TensorDict modules: normalise, concatenate and run the MLP in one call.

The same networks can be composed from ``normalized_input`` + ``TensorDictModule`` + ``TanhModule`` (and
``ValueOperator``), but ``DDPGLoss`` calls the actor and critic five times per update, and each composed call
dispatches three TensorDict modules. One module per network does the same arithmetic with a fraction of the
Python overhead (``benchmarks/train_throughput.py``).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import NestedKey, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn

from dcg.modules.normalizer import RunningNormalizer

__all__ = ["HERActor", "HERCritic"]


def _check(normalizers: Sequence[RunningNormalizer], in_keys: Sequence[NestedKey]) -> None:
    if len(normalizers) != len(in_keys):
        raise ValueError(
            f"normalizers and in_keys must have the same length (one normaliser per input), "
            f"got {len(normalizers)} normalizers and in_keys={list(in_keys)!r}."
        )
    for norm in normalizers:
        if not isinstance(norm, RunningNormalizer):
            raise TypeError(f"normalizers must be RunningNormalizer instances, got {type(norm).__name__}.")


class HERActor(TensorDictModuleBase):
    """Deterministic goal-conditioned policy: ``action = low + (tanh(net(cat(norm_i(in_i)))) + 1) (high - low) / 2``.

    Args:
        net (nn.Module): maps the concatenated normalised inputs ``[..., sum(sizes)]`` to ``[..., action_dim]``.
        normalizers (sequence of RunningNormalizer): one per entry of ``in_keys``, shared with the critic (and with
            the target networks, since their statistics are not module buffers).

    Keyword Args:
        in_keys (sequence of NestedKey): default ``("observation", "desired_goal")``.
        out_key (NestedKey): default ``"action"``.
        low, high (float or Tensor): the action bounds. Default ``-1`` and ``1``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.modules import MLP
        >>> from dcg.modules import HERActor, RunningNormalizer
        >>> norms = [RunningNormalizer(4), RunningNormalizer(2)]  # observation, goal
        >>> actor = HERActor(MLP(in_features=6, out_features=2, num_cells=[32]), norms)
        >>> td = actor(TensorDict({"observation": torch.randn(5, 4), "desired_goal": torch.randn(5, 2)}, [5]))
        >>> td["action"].shape, bool(td["action"].abs().max() <= 1)
        (torch.Size([5, 2]), True)
    """

    def __init__(
        self,
        net: nn.Module,
        normalizers: Sequence[RunningNormalizer],
        *,
        in_keys: Sequence[NestedKey] = ("observation", "desired_goal"),
        out_key: NestedKey = "action",
        low: float | torch.Tensor = -1.0,
        high: float | torch.Tensor = 1.0,
    ) -> None:
        super().__init__()
        _check(normalizers, in_keys)
        low, high = torch.as_tensor(low, dtype=torch.float32), torch.as_tensor(high, dtype=torch.float32)
        if not bool((low < high).all()):
            raise ValueError(f"low must be below high everywhere, got low={low.tolist()} and high={high.tolist()}.")
        self.net, self.normalizers = net, list(normalizers)
        self.in_keys, self.out_keys = list(in_keys), [out_key]
        self.unit = bool((low == -1).all() and (high == 1).all())  # the common case needs no rescaling
        self.register_buffer("loc", (high + low) / 2)
        self.register_buffer("half_range", (high - low) / 2)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        x = torch.cat([n.normalize(tensordict.get(k)) for n, k in zip(self.normalizers, self.in_keys, strict=True)], -1)
        action = torch.tanh(self.net(x))
        if not self.unit:
            action = self.loc + self.half_range * action
        tensordict.set(self.out_keys[0], action)
        return tensordict


class HERCritic(TensorDictModuleBase):
    """Goal-conditioned Q-function: ``state_action_value = net(cat(norm_i(in_i), action))``.

    Args:
        net (nn.Module): maps ``[..., sum(sizes) + action_dim]`` to ``[..., 1]``.
        normalizers (sequence of RunningNormalizer): one per entry of ``in_keys`` (the action is not normalised).

    Keyword Args:
        in_keys (sequence of NestedKey): the normalised inputs. Default ``("observation", "desired_goal")``.
        action_key (NestedKey): default ``"action"``.
        out_key (NestedKey): default ``"state_action_value"``, the key TorchRL's DDPG loss reads.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.modules import MLP
        >>> from dcg.modules import HERCritic, RunningNormalizer
        >>> norms = [RunningNormalizer(4), RunningNormalizer(2)]  # observation, goal
        >>> critic = HERCritic(MLP(in_features=8, out_features=1, num_cells=[32]), norms)
        >>> td = TensorDict(
        ...     {"observation": torch.randn(5, 4), "desired_goal": torch.randn(5, 2), "action": torch.rand(5, 2)}, [5]
        ... )
        >>> critic(td)["state_action_value"].shape
        torch.Size([5, 1])
    """

    def __init__(
        self,
        net: nn.Module,
        normalizers: Sequence[RunningNormalizer],
        *,
        in_keys: Sequence[NestedKey] = ("observation", "desired_goal"),
        action_key: NestedKey = "action",
        out_key: NestedKey = "state_action_value",
    ) -> None:
        super().__init__()
        _check(normalizers, in_keys)
        self.net, self.normalizers = net, list(normalizers)
        self.in_keys, self.out_keys = [*in_keys, action_key], [out_key]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        inputs = [n.normalize(tensordict.get(k)) for n, k in zip(self.normalizers, self.in_keys[:-1], strict=True)]
        inputs.append(tensordict.get(self.in_keys[-1]))
        tensordict.set(self.out_keys[0], self.net(torch.cat(inputs, -1)))
        return tensordict
