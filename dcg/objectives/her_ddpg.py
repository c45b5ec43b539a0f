"""DDPG as OpenAI baselines' HER runs it: clipped critic targets and an action L2 penalty, on TorchRL's DDPGLoss."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.envs.utils import step_mdp
from torchrl.objectives import DDPGLoss
from torchrl.objectives.utils import distance_loss

from dcg._compat import loss_cache, module_slot_table, priority_weight, reduce_loss

__all__ = ["HERDDPGLoss"]


class _ClippedEstimator:
    """Delegates to a TorchRL value estimator and clamps its ``value_estimate`` to ``[low, high]``."""

    def __init__(self, estimator, low: float, high: float) -> None:
        self._estimator, self.low, self.high = estimator, low, high

    def value_estimate(self, *args, **kwargs) -> torch.Tensor:
        return self._estimator.value_estimate(*args, **kwargs).clamp(self.low, self.high)

    def __getattr__(self, name):
        return getattr(self._estimator, name)


class _ParameterSwap:
    """Puts a fixed set of tensors into a module's parameter and buffer slots for a ``with`` block, and back.

    What ``TensorDict.to_module`` does, for one module and one set of tensors known in advance: the slots
    (:func:`dcg._compat.module_slot_table`) are looked up once, so entering and leaving are a few dict writes. When
    the tensors already fill the slots (the loss's online networks), entering and leaving do nothing.

    ``parts`` are ``(prefix, params)`` pairs: the tensors of ``params`` go to the submodule at ``prefix`` (a tuple
    of submodule names, ``()`` for ``module`` itself), each under its own nested key.
    """

    def __init__(self, module: nn.Module, parts: list[tuple[tuple[str, ...], TensorDictBase]]) -> None:
        self.slots = []
        for prefix, params in parts:
            for key, value in params.items(True, True):
                key = (*prefix, *(key if isinstance(key, tuple) else (key,)))
                owner = module.get_submodule(".".join(key[:-1]))
                self.slots.append((module_slot_table(owner, key[-1]), key[-1], value))
        self.identity = all(table[name] is value for table, name, value in self.slots)
        self.saved: list[list] = []

    def __enter__(self) -> None:
        if not self.identity:
            self.saved.append([table[name] for table, name, _ in self.slots])
            for table, name, value in self.slots:
                table[name] = value

    def __exit__(self, *exc) -> None:
        if not self.identity:
            for (table, name, _), old in zip(self.slots, self.saved.pop(), strict=True):
                table[name] = old


class HERDDPGLoss(DDPGLoss):
    """:class:`torchrl.objectives.DDPGLoss` with the two additions of HER's DDPG (Plappert et al., 2018).

    - the critic's TD target is clipped to ``target_clip`` (``[-1 / (1 - gamma), 0]`` for rewards in ``[-1, 0]``);
    - the actor loss adds ``action_l2 * mean(action ** 2)`` (actions in ``[-1, 1]``).

    The losses are ``DDPGLoss``'s, computed with the same networks, parameters and value estimator; only the way
    target and detached parameters are put into the networks differs: each set is swapped in through slots looked up
    once (``TensorDict.to_module`` walks the module tree on every call, four times per update), and the online
    networks, which already hold their parameters, are called as they are. Build the loss, then move it to its
    device with ``.to()`` as usual; the slots are looked up again after a move.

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
        DDPGLoss.value_estimator.fset(self, value)

    def _swap(self, name: str) -> _ParameterSwap:
        # erased with TorchRL's own caches (by .to() and friends): the slots are then found again
        swaps = loss_cache(self, "swaps")
        if name not in swaps:
            if name == "actor":
                module, parts = self.actor_network, [((), self.actor_network_params)]
            elif name == "value":
                module, parts = self.value_network, [((), self.value_network_params)]
            elif name == "detached_value":  # the critic's parameters, detached (views of the same data)
                module, parts = self.value_network, [((), self.value_network_params.detach())]
            elif name == "target":  # the target actor, then critic: submodules "module.0" and "module.1"
                module = self.actor_critic
                parts = [
                    (("module", "0"), self.target_actor_network_params),
                    (("module", "1"), self.target_value_network_params),
                ]
            else:
                raise KeyError(name)
            swaps[name] = _ParameterSwap(module, parts)
        return swaps[name]

    def loss_value(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        weights = priority_weight(self, tensordict)
        td = tensordict.select(*self.value_network.in_keys, strict=False).detach()
        with self._swap("value"):
            self.value_network(td)
        pred_val = td.get(self.tensor_keys.state_action_value).squeeze(-1)
        with torch.no_grad(), self._swap("target"):  # the target actor, then the target critic, on the next step
            next_td = self.actor_critic(step_mdp(tensordict, keep_other=False))
        next_value = next_td.get(self.tensor_keys.state_action_value)
        target_value = self.value_estimator.value_estimate(tensordict, next_value=next_value).squeeze(-1)
        loss_value = distance_loss(pred_val, target_value, loss_function=self.loss_function)
        td_error = (pred_val - target_value).pow(2).detach()
        tensordict.set(self.tensor_keys.priority, td_error, inplace=True)
        with torch.no_grad():
            metadata = {
                "td_error": td_error,
                "pred_value": pred_val,
                "target_value": target_value,
                "target_value_max": target_value.max(),
                "pred_value_max": pred_val.max(),
            }
        return reduce_loss(self, loss_value, tensordict=tensordict, weights=weights), metadata

    def loss_actor(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        td = tensordict.select(*self.actor_in_keys, *self.value_exclusive_keys, strict=False).detach()
        with self._swap("actor"):
            td = self.actor_network(td)
        with self._swap("detached_value"):  # the critic's parameters detached: the actor loss trains the actor only
            td = self.value_network(td)
        q = td.get(self.tensor_keys.state_action_value).squeeze(-1)
        action = td.get(self.tensor_keys.action) if hasattr(self.tensor_keys, "action") else td.get("action")
        loss = -q.mean() + self.action_l2 * action.pow(2).mean()
        return loss, {"action_l2": action.pow(2).mean().detach()}
