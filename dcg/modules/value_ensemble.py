"""ValueEnsemble: VDS's ensemble of goal-conditioned Q-functions, each with its own target network and optimiser.

Value Disagreement Sampling (Zhang, Abbeel, Pinto 2020) scores goals by how much an ensemble of value functions
disagrees on them. The reference (zzyunzhi/vds, ``baselines/her/value_ensemble_v1.py`` with
``use_double_network=True``) trains ``size_ensemble = 3`` Q-functions ``Q_e(o, g, u)``, apart from the agent's
critic, by TD learning on the behavioural goals of the collected transitions (no hindsight relabelling: its
``ve_replay_strategy`` is ``'none'``): the target is ``clip(r + gamma Q'_e(o', g, pi(o', g)), low, high)`` with the
agent's deterministic policy ``pi`` and member ``e``'s own target network ``Q'_e`` (Polyak-averaged once per
collection, ``polyak = 0.95``), and each member learns from its own minibatch (a batch of ``size * batch_size``
transitions split in ``size`` parts), with its own Adam. Inputs are normalised by running statistics of the
ensemble's own (not the agent's). The members differ by their random initialisation and their minibatches.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import Any

import torch
from torch import nn
from torchrl.modules import MLP

from dcg._compat import foreach_lerp_
from dcg.modules.normalizer import RunningNormalizer

__all__ = ["ValueEnsemble"]


class ValueEnsemble(nn.Module):
    """``size`` goal-conditioned Q-functions trained by TD learning, for value disagreement (see the module docstring).

    Args:
        obs_dim (int): the observation size.
        goal_dim (int): the goal size.
        action_dim (int): the action size.

    Keyword Args:
        size (int): the number of Q-functions, ``>= 2``. Default ``3``.
        hidden (sequence of int): the hidden layers of each. Default ``(256, 256, 256)`` (the reference's DDPG nets).
        activation (type): the hidden layers' activation. Default :class:`torch.nn.ReLU` (the reference's).
        lr (float): Adam's learning rate, ``> 0``. Default ``1e-3``.
        gamma (float): the discount, in ``(0, 1]``. Default ``0.98``.
        polyak (float): the weight of the old target parameters in :meth:`update_targets`, in ``[0, 1]``. Default
            ``0.95``.
        value_range (tuple of float): the clipping range of TD targets and of :meth:`values` (the reference:
            ``[-1 / (1 - gamma), 0]`` for the ``-1`` / ``0`` reward). Default ``(-inf, inf)``.
        clip_obs (float): the clipping range of normalised inputs. Default ``5.0``.
        seed (int, optional): seeds the members' initialisation (torch's global RNG is left as it was). Default: the
            global RNG.

    Examples:
        >>> import torch
        >>> from dcg.modules.value_ensemble import ValueEnsemble
        >>> ensemble = ValueEnsemble(4, 2, 2, hidden=(16,), gamma=0.9, value_range=(-10.0, 0.0), seed=0)
        >>> obs, goal, action = torch.randn(5, 4), torch.randn(5, 2), torch.rand(5, 2)
        >>> ensemble.values(obs, goal, action).shape  # one row per member
        torch.Size([3, 5])
        >>> batch = {
        ...     "observation": torch.randn(3, 8, 4), "desired_goal": torch.randn(3, 8, 2),
        ...     "action": torch.rand(3, 8, 2), "reward": -torch.ones(3, 8), "next_observation": torch.randn(3, 8, 4),
        ...     "terminated": torch.zeros(3, 8, dtype=torch.bool),
        ... }
        >>> loss = ensemble.train_step(batch, next_action=torch.rand(3, 8, 2))  # one step of each member
        >>> loss >= 0
        True
    """

    def __init__(
        self,
        obs_dim: int,
        goal_dim: int,
        action_dim: int,
        *,
        size: int = 3,
        hidden: Sequence[int] = (256, 256, 256),
        activation: type[nn.Module] = nn.ReLU,
        lr: float = 1e-3,
        gamma: float = 0.98,
        polyak: float = 0.95,
        value_range: tuple[float, float] = (-math.inf, math.inf),
        clip_obs: float = 5.0,
        seed: int | None = None,
    ) -> None:
        super().__init__()
        for name, value in (("obs_dim", obs_dim), ("goal_dim", goal_dim), ("action_dim", action_dim)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an int >= 1, got {value!r}.")
        if isinstance(size, bool) or not isinstance(size, int) or size < 2:
            raise ValueError(f"size must be an int >= 2 (an ensemble disagrees), got {size!r}.")
        hidden = tuple(hidden)
        if not all(isinstance(h, int) and not isinstance(h, bool) and h >= 1 for h in hidden):
            raise ValueError(f"hidden must be a sequence of ints >= 1, got {hidden!r}.")
        if isinstance(lr, bool) or not isinstance(lr, (int, float)) or not 0 < lr < math.inf:
            raise ValueError(f"lr must be a finite number > 0, got {lr!r}.")
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not 0 < gamma <= 1:
            raise ValueError(f"gamma must be a number in (0, 1], got {gamma!r}.")
        if isinstance(polyak, bool) or not isinstance(polyak, (int, float)) or not 0 <= polyak <= 1:
            raise ValueError(f"polyak must be a number in [0, 1], got {polyak!r}.")
        low, high = (float(v) for v in value_range)
        if not low < high:
            raise ValueError(f"value_range must be (low, high) with low < high, got {value_range!r}.")
        self.obs_dim, self.goal_dim, self.action_dim = obs_dim, goal_dim, action_dim
        self.size, self.hidden, self.lr = size, hidden, float(lr)
        self.gamma, self.polyak, self.value_range = float(gamma), float(polyak), (low, high)
        self.obs_norm = RunningNormalizer(obs_dim, clip=clip_obs)
        self.goal_norm = RunningNormalizer(goal_dim, clip=clip_obs)
        with torch.random.fork_rng(devices=[]):
            if seed is not None:
                torch.manual_seed(seed)
            self.members = nn.ModuleList(
                MLP(
                    in_features=obs_dim + goal_dim + action_dim,
                    out_features=1,
                    num_cells=list(hidden),
                    activation_class=activation,
                )
                for _ in range(size)
            )
        self.targets = copy.deepcopy(self.members).requires_grad_(False)
        self.optimizers = [torch.optim.Adam(member.parameters(), lr=self.lr) for member in self.members]

    def _inputs(self, observation: torch.Tensor, goal: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.obs_norm.normalize(observation), self.goal_norm.normalize(goal), action], -1)

    def values(self, observation: torch.Tensor, goal: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Every member's ``Q_e(o, g, a)``, clipped to ``value_range``, without gradients: ``[size, *batch]``."""
        x = self._inputs(observation, goal, action)
        with torch.no_grad():
            out = torch.stack([member(x).squeeze(-1) for member in self.members])
        return out.clamp(*self.value_range)

    def update_normalizers(self, observation: torch.Tensor, goal: torch.Tensor) -> None:
        """Add observations and goals to the ensemble's own input statistics."""
        self.obs_norm.update(observation)
        self.goal_norm.update(goal)

    def train_step(self, batch: dict[str, torch.Tensor], next_action: torch.Tensor) -> float:
        """One TD step of every member, each on its own part of ``batch``; the mean loss.

        Args:
            batch (dict of tensors): ``[size, B, ...]`` entries ``"observation"``, ``"desired_goal"``, ``"action"``,
                ``"reward"`` (``[size, B]``), ``"next_observation"`` and ``"terminated"`` (``[size, B]``, bool):
                member ``e`` learns from ``batch[...][e]``.
            next_action (tensor [size, B, action_dim]): the agent's action at the next observation, for the goal.
        """
        losses = []
        for e, (member, target, optimizer) in enumerate(zip(self.members, self.targets, self.optimizers, strict=True)):
            with torch.no_grad():
                following = target(
                    self._inputs(batch["next_observation"][e], batch["desired_goal"][e], next_action[e])
                ).squeeze(-1)
                alive = (~batch["terminated"][e].bool()).float()
                td_target = (batch["reward"][e] + self.gamma * alive * following).clamp(*self.value_range)
            value = member(self._inputs(batch["observation"][e], batch["desired_goal"][e], batch["action"][e]))
            loss = (value.squeeze(-1) - td_target).pow(2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(float(loss.detach()))
        return sum(losses) / len(losses)

    def update_targets(self) -> None:
        """``target = polyak * target + (1 - polyak) * online`` for every member."""
        with torch.no_grad():
            foreach_lerp_(list(self.targets.parameters()), list(self.members.parameters()), 1 - self.polyak)

    # -- checkpointing ------------------------------------------------------------------------------------------
    def state_dict(self, *args: Any, **kwargs: Any) -> dict[str, Any]:  # type: ignore[override]
        """The members, their targets and optimisers and the input statistics (plain tensors and containers)."""
        return {
            "size": self.size,
            "members": [{k: v.clone() for k, v in m.state_dict().items()} for m in self.members],
            "targets": [{k: v.clone() for k, v in t.state_dict().items()} for t in self.targets],
            "optimizers": [copy.deepcopy(o.state_dict()) for o in self.optimizers],
            "obs_norm": self.obs_norm.state_dict(),
            "goal_norm": self.goal_norm.state_dict(),
        }

    def load_state_dict(self, state_dict: dict[str, Any], *args: Any, **kwargs: Any) -> None:  # type: ignore[override]
        """Restore a :meth:`state_dict`; the next training steps and values repeat those that followed it.

        Raises:
            ValueError: if the state is for another ensemble size.
        """
        if not isinstance(state_dict, dict) or "members" not in state_dict:
            raise ValueError(f"ValueEnsemble.load_state_dict expects a dict from state_dict(), got {state_dict!r}.")
        if state_dict.get("size", self.size) != self.size or len(state_dict["members"]) != self.size:
            raise ValueError(f"state_dict is for an ensemble of {state_dict.get('size')}, this one has {self.size}.")
        for module, states in ((self.members, state_dict["members"]), (self.targets, state_dict["targets"])):
            for m, s in zip(module, states, strict=True):
                m.load_state_dict(s)
        for o, s in zip(self.optimizers, state_dict["optimizers"], strict=True):
            o.load_state_dict(s)
        self.obs_norm.load_state_dict(state_dict["obs_norm"])
        self.goal_norm.load_state_dict(state_dict["goal_norm"])

    def extra_repr(self) -> str:
        return f"size={self.size}, hidden={self.hidden}, gamma={self.gamma}, value_range={self.value_range}"
