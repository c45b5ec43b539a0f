"""HER's exploration: Gaussian action noise plus, with some probability, a uniformly random action."""

from __future__ import annotations

import torch
from tensordict import NestedKey, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, exploration_type

__all__ = ["HERExploration"]


class HERExploration(TensorDictModuleBase):
    """Perturbs the actions in a tensordict as OpenAI baselines' HER does (actions in ``[low, high]``).

    ``a' = clip(a + noise_std * (high - low) / 2 * N(0, 1), low, high)``, replaced by a uniform random action with
    probability ``random_prob``. Under ``set_exploration_type(ExplorationType.DETERMINISTIC)`` (evaluation) actions
    pass unchanged.

    Keyword Args:
        noise_std (float): Gaussian noise as a fraction of the half action range. Default ``0.2``.
        random_prob (float): probability of a uniform random action. Default ``0.3``.
        low, high (float): the action bounds. Default ``-1`` and ``1``.
        action_key (NestedKey): default ``"action"``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from dcg.modules import HERExploration
        >>> td = TensorDict({"action": torch.zeros(1000, 2)}, batch_size=[1000])
        >>> out = HERExploration(noise_std=0.2, random_prob=0.3)(td)
        >>> bool(out["action"].abs().max() <= 1)
        True
    """

    def __init__(
        self,
        *,
        noise_std: float = 0.2,
        random_prob: float = 0.3,
        low: float = -1.0,
        high: float = 1.0,
        action_key: NestedKey = "action",
    ) -> None:
        super().__init__()
        if not 0 <= random_prob <= 1:
            raise ValueError(f"random_prob must be in [0, 1], got {random_prob!r}.")
        if noise_std < 0:
            raise ValueError(f"noise_std must be >= 0, got {noise_std!r}.")
        self.noise_std, self.random_prob, self.low, self.high = float(noise_std), float(random_prob), low, high
        self.action_key = action_key
        self.in_keys = [action_key]
        self.out_keys = [action_key]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if exploration_type() == ExplorationType.DETERMINISTIC:
            return tensordict
        action = tensordict.get(self.action_key)
        half = (self.high - self.low) / 2
        noisy = (action + self.noise_std * half * torch.randn_like(action)).clamp(self.low, self.high)
        uniform = torch.empty_like(action).uniform_(self.low, self.high)
        pick = torch.rand(action.shape[:-1] + (1,), device=action.device) < self.random_prob
        tensordict.set(self.action_key, torch.where(pick, uniform, noisy))
        return tensordict
