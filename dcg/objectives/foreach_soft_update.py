"""Polyak averaging of target networks in one fused ``lerp_`` call over all parameters."""

from __future__ import annotations

import torch
from torchrl.objectives import SoftUpdate

from dcg._compat import foreach_lerp_, soft_update_pairs

__all__ = ["ForeachSoftUpdate"]


class ForeachSoftUpdate(SoftUpdate):
    """:class:`torchrl.objectives.SoftUpdate` whose :meth:`step` is one fused ``lerp_`` over all parameters.

    ``target = eps * target + (1 - eps) * source``, as for ``SoftUpdate``. TorchRL's version walks the loss's
    parameter TensorDicts on every call; this one lists the parameter tensors once, at construction, and updates
    them all in one fused call (:func:`dcg._compat.foreach_lerp_`; see ``docs/benchmarks.md``, section "Training
    throughput", for what it saves). Like ``SoftUpdate``, build it after the loss has been moved to its device.

    Args:
        loss_module (LossModule): a loss with target parameters (``delay_actor`` / ``delay_value``).

    Keyword Args:
        eps (float): the weight of the old target parameters. Exclusive with ``tau``.
        tau (float): ``1 - eps``.

    Examples:
        >>> import torch
        >>> from torchrl.modules import MLP, ValueOperator, Actor
        >>> from torchrl.objectives import DDPGLoss
        >>> from dcg.objectives import ForeachSoftUpdate
        >>> actor = Actor(MLP(in_features=3, out_features=1, num_cells=[8]))
        >>> critic = ValueOperator(MLP(in_features=4, out_features=1, num_cells=[8]), in_keys=["observation", "action"])
        >>> loss = DDPGLoss(actor, critic, delay_actor=True, delay_value=True)
        >>> update = ForeachSoftUpdate(loss, eps=0.9)
        >>> with torch.no_grad():
        ...     _ = loss.actor_network_params.apply(lambda p: p.add_(1.0))
        >>> key = ("module", "0", "weight")
        >>> before = loss.target_actor_network_params[key].clone()
        >>> update.step()
        >>> expected = 0.9 * before + 0.1 * loss.actor_network_params[key].detach()
        >>> torch.allclose(loss.target_actor_network_params[key], expected)
        True
    """

    def init_(self) -> None:
        super().init_()
        pairs = soft_update_pairs(self)
        self._source_list = [source.data for source, _ in pairs]
        self._target_list = [target.data for _, target in pairs]

    @torch.no_grad()
    def step(self) -> None:
        if not self.initialized:
            raise RuntimeError(f"{type(self).__name__} must be initialised (init_()) before step() is called.")
        foreach_lerp_(self._target_list, self._source_list, 1 - self.eps)
