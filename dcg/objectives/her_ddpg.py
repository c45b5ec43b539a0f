"""DDPG as OpenAI baselines' HER runs it: clipped critic targets and an action L2 penalty, on TorchRL's DDPGLoss."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.objectives import DDPGLoss

__all__ = ["HERDDPGLoss"]


class _ClippedEstimator:
    """Delegates to a TorchRL value estimator and clamps its ``value_estimate`` to ``[low, high]``."""

    def __init__(self, estimator, low: float, high: float) -> None:
        self._estimator, self.low, self.high = estimator, low, high

    def value_estimate(self, *args, **kwargs) -> torch.Tensor:
        return self._estimator.value_estimate(*args, **kwargs).clamp(self.low, self.high)

    def __getattr__(self, name):
        return getattr(self._estimator, name)


class HERDDPGLoss(DDPGLoss):
    """:class:`torchrl.objectives.DDPGLoss` with the two additions of HER's DDPG (Plappert et al., 2018).

    - the critic's TD target is clipped to ``target_clip`` (``[-1 / (1 - gamma), 0]`` for rewards in ``[-1, 0]``);
    - the actor loss adds ``action_l2 * mean(action ** 2)`` (actions in ``[-1, 1]``).

    Args:
        actor_network, value_network: as for :class:`~torchrl.objectives.DDPGLoss`.

    Keyword Args:
        target_clip (tuple of float, optional): the clipping range of TD targets; ``None`` disables clipping.
        action_l2 (float): the action penalty's weight. Default ``1.0``.
        **kwargs: passed to :class:`~torchrl.objectives.DDPGLoss` (``delay_actor``, ``delay_value``, ...).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule, TensorDictSequential
        >>> from torchrl.modules import MLP, TanhModule, ValueOperator
        >>> from torchrl.data import Bounded
        >>> from dcg.objectives import HERDDPGLoss
        >>> actor = TensorDictSequential(
        ...     TensorDictModule(MLP(in_features=4, out_features=2), in_keys=["observation"], out_keys=["param"]),
        ...     TanhModule(in_keys=["param"], out_keys=["action"], spec=Bounded(-1, 1, (2,))),
        ... )
        >>> critic = ValueOperator(MLP(in_features=6, out_features=1), in_keys=["observation", "action"])
        >>> loss = HERDDPGLoss(actor, critic, target_clip=(-50.0, 0.0), delay_actor=True, delay_value=True)
        >>> loss.make_value_estimator(gamma=0.98)
        >>> data = TensorDict({"observation": torch.randn(8, 4), "action": torch.rand(8, 2),
        ...     "next": {"observation": torch.randn(8, 4), "reward": -torch.ones(8, 1),
        ...              "done": torch.zeros(8, 1, dtype=torch.bool),
        ...              "terminated": torch.zeros(8, 1, dtype=torch.bool)}},
        ...     batch_size=[8])
        >>> out = loss(data)
        >>> bool(out["target_value"].max() <= 0)
        True
    """

    def __init__(
        self,
        actor_network,
        value_network,
        *,
        target_clip: tuple[float, float] | None = None,
        action_l2: float = 1.0,
        **kwargs,
    ) -> None:
        super().__init__(actor_network=actor_network, value_network=value_network, **kwargs)
        if target_clip is not None and not target_clip[0] < target_clip[1]:
            raise ValueError(f"target_clip must be (low, high) with low < high, got {target_clip!r}.")
        if action_l2 < 0:
            raise ValueError(f"action_l2 must be >= 0, got {action_l2!r}.")
        self.target_clip = tuple(float(v) for v in target_clip) if target_clip is not None else None
        self.action_l2 = float(action_l2)

    @property
    def value_estimator(self):
        estimator = super().value_estimator
        if self.target_clip is None or estimator is None:
            return estimator
        return _ClippedEstimator(estimator, *self.target_clip)

    @value_estimator.setter
    def value_estimator(self, value) -> None:
        self._value_estimator = value

    def loss_actor(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        td = tensordict.select(*self.actor_in_keys, *self.value_exclusive_keys, strict=False).detach()
        with self.actor_network_params.to_module(self.actor_network, preserve_module_state=False):
            td = self.actor_network(td)
        with self._cached_detached_value_params.to_module(self.value_network, preserve_module_state=False):
            td = self.value_network(td)
        q = td.get(self.tensor_keys.state_action_value).squeeze(-1)
        action = td.get(self.tensor_keys.action) if hasattr(self.tensor_keys, "action") else td.get("action")
        loss = -q.mean() + self.action_l2 * action.pow(2).mean()
        return loss, {"action_l2": action.pow(2).mean().detach()}
