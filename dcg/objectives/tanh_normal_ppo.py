"""ClipPPOLoss's objective for a TanhNormal policy, computed on plain tensors without TensorDict dispatch."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn
from torchrl.modules.distributions.utils import safeatanh_noeps

__all__ = ["TanhNormalPPOLoss"]

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))  # torch.distributions.Normal.log_prob's constant
_LOG_2 = math.log(2.0)


def _normal_log_prob(value: torch.Tensor, loc: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """``torch.distributions.Normal(loc, scale).log_prob(value)``, the same operations in the same order."""
    var = scale**2
    return -((value - loc) ** 2) / (2 * var) - scale.log() - _LOG_SQRT_2PI


def _tanh_log_abs_det_jacobian(x: torch.Tensor) -> torch.Tensor:
    """``torch.distributions.TanhTransform.log_abs_det_jacobian(x, tanh(x))``."""
    return 2.0 * (_LOG_2 - x - F.softplus(-2.0 * x))


class TanhNormalPPOLoss(nn.Module):
    """TorchRL's :class:`~torchrl.objectives.ClipPPOLoss` objective for a TanhNormal policy, on plain tensors.

    The clipped surrogate, the critic loss and the entropy bonus of ``ClipPPOLoss`` for a policy whose network maps
    an input to ``(loc, scale)`` of a :class:`~torchrl.modules.TanhNormal` on ``[-1, 1]`` (TorchRL's defaults:
    no ``tanh_loc``, the safe tanh transform) and a value network, with ``loss_critic_type="l2"`` and no value
    clipping, ``delay_actor=False``, ``reduction="mean"`` and no loss mask. It performs the same tensor
    operations as ``ClipPPOLoss`` in the same order, so losses and gradients are equal to TorchRL's, bit for bit
    on the CPU (``tests/objectives/test_tanh_normal_ppo.py``):

    - the advantage, when ``normalize_advantage`` and it has more than one element, is standardised over the
      minibatch: ``(a - a.mean()) / a.std().clamp_min(eps)``, ``eps`` float32's resolution;
    - ``log_weight = log pi(action) - sample_log_prob``, with TorchRL's TanhNormal log-probability
      (``safeatanh`` of the action, the Normal log-density minus the tanh Jacobian, summed over the action);
    - ``loss_objective = -mean(min(exp(lw) * a, exp(clamp(lw, log(1 - eps_clip), log(1 + eps_clip))) * a))``;
    - ``loss_critic = mean(critic_coeff * (value_target - value) ** 2)``;
    - ``loss_entropy = mean(-entropy_coeff * H)`` if ``entropy_coeff > 0``, with ``H`` TorchRL's one-sample Monte
      Carlo estimate (TanhNormal has no closed-form entropy): one reparameterised draw from the global random
      generator, as ``ClipPPOLoss`` takes it.

    What it leaves out is what costs ``ClipPPOLoss`` most of its time on small networks (``docs/benchmarks.md``,
    "PPO update"): TensorDict cloning, indexing and dispatch through the actor and critic, the functional
    parameter swaps, building the distribution, and the logging outputs (``clip_fraction``, ``kl_approx``,
    ``ESS``, the ratios and ``entropy``, which do not enter the loss). The networks are called as they are, so a
    ``ClipPPOLoss`` built from the same modules shares their parameters: an optimiser over either loss's
    parameters trains both.

    Args:
        policy_net (nn.Module): maps ``policy_input`` to ``(loc, scale)`` of the action distribution, e.g.
            ``nn.Sequential(MLP(...), AddStateIndependentNormalScale(action_dim))``.
        value_net (nn.Module): maps ``value_input`` to the state value, ``[..., 1]``.

    Keyword Args:
        clip_epsilon (float): the clipping range of the ratio, as ``ClipPPOLoss``'s. Default ``0.2``.
        entropy_coeff (float): the entropy bonus's weight; ``0`` leaves the bonus (and its random draw) out, as
            ``ClipPPOLoss(entropy_bonus=False)``. Default ``0.0``.
        critic_coeff (float): the critic loss's weight; ``0`` leaves the critic loss out, as ``ClipPPOLoss`` does.
            Default ``1.0``.
        normalize_advantage (bool): standardise the advantage per minibatch. Default ``True``.

    Examples:
        >>> import torch
        >>> from tensordict.nn import AddStateIndependentNormalScale
        >>> from torchrl.modules import MLP
        >>> from dcg.objectives import TanhNormalPPOLoss
        >>> _ = torch.manual_seed(0)
        >>> policy_net = torch.nn.Sequential(MLP(in_features=4, out_features=2, num_cells=[8]),
        ...                                  AddStateIndependentNormalScale(2))
        >>> loss = TanhNormalPPOLoss(policy_net, MLP(in_features=4, out_features=1, num_cells=[8]), critic_coeff=0.5)
        >>> x, action = torch.randn(16, 4), torch.rand(16, 2) * 2 - 1
        >>> losses = loss(x, action, torch.randn(16), torch.randn(16, 1), torch.randn(16, 1))
        >>> sorted(losses)
        ['loss_critic', 'loss_objective']
        >>> (losses["loss_objective"] + losses["loss_critic"]).backward()
    """

    def __init__(
        self,
        policy_net: nn.Module,
        value_net: nn.Module,
        *,
        clip_epsilon: float = 0.2,
        entropy_coeff: float = 0.0,
        critic_coeff: float = 1.0,
        normalize_advantage: bool = True,
    ) -> None:
        super().__init__()
        if not clip_epsilon > 0:
            raise ValueError(f"clip_epsilon must be > 0, got {clip_epsilon!r}.")
        if entropy_coeff < 0 or critic_coeff < 0:
            raise ValueError(f"entropy_coeff and critic_coeff must be >= 0, got {entropy_coeff!r}, {critic_coeff!r}.")
        self.policy_net = policy_net
        self.value_net = value_net
        self.normalize_advantage = normalize_advantage
        self.entropy_bonus = entropy_coeff > 0
        self.has_critic = critic_coeff > 0
        # float32 tensors, as ClipPPOLoss registers them, so that the arithmetic is the same
        clip = torch.tensor(clip_epsilon)
        self.register_buffer("clip_low", (-clip).log1p(), persistent=False)
        self.register_buffer("clip_high", clip.log1p(), persistent=False)
        self.register_buffer("entropy_coeff", torch.tensor(entropy_coeff), persistent=False)
        self.register_buffer("critic_coeff", torch.tensor(critic_coeff), persistent=False)

    def log_prob(self, loc: torch.Tensor, scale: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """The TanhNormal log-probability of ``action`` (``[..., action_dim]`` in ``[-1, 1]``), as TorchRL's.

        Examples:
            >>> import torch
            >>> from torchrl.modules import TanhNormal
            >>> from dcg.objectives import TanhNormalPPOLoss
            >>> loc, scale, action = torch.zeros(3, 2), torch.ones(3, 2), torch.full((3, 2), 0.5)
            >>> ours = TanhNormalPPOLoss(torch.nn.Identity(), torch.nn.Identity()).log_prob(loc, scale, action)
            >>> torch.equal(ours, TanhNormal(loc, scale).log_prob(action))
            True
        """
        x = safeatanh_noeps(action)
        log_prob = 0.0 - _tanh_log_abs_det_jacobian(x).sum(-1)
        return log_prob + _normal_log_prob(x, loc, scale).sum(-1)

    def entropy(self, loc: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
        """TorchRL's one-sample estimate of the TanhNormal entropy, ``[...]``: ``-log pi(a)`` of one
        reparameterised draw ``a`` (from the global random generator)."""
        eps = torch.empty((1, *loc.shape), dtype=loc.dtype, device=loc.device).normal_()
        preimage = loc + eps * scale
        log_prob = _normal_log_prob(preimage, loc, scale).sum(-1) - _tanh_log_abs_det_jacobian(preimage).sum(-1)
        return -log_prob.mean(0)

    def forward(
        self,
        policy_input: torch.Tensor,
        action: torch.Tensor,
        sample_log_prob: torch.Tensor,
        advantage: torch.Tensor,
        value_target: torch.Tensor,
        value_input: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """The losses of one minibatch of ``n`` rows.

        Args:
            policy_input (torch.Tensor): the policy network's input, ``[n, in_features]``.
            action (torch.Tensor): the actions taken, ``[n, action_dim]``.
            sample_log_prob (torch.Tensor): their log-probabilities under the behaviour policy, ``[n]``.
            advantage (torch.Tensor): ``[n, 1]``.
            value_target (torch.Tensor): the critic's target, ``[n, 1]``.
            value_input (torch.Tensor, optional): the value network's input; ``policy_input`` if ``None``.

        Returns:
            ``"loss_objective"``, ``"loss_critic"`` (if ``critic_coeff > 0``) and ``"loss_entropy"`` (if
            ``entropy_coeff > 0``): scalar tensors, the terms of ``ClipPPOLoss``'s total loss.
        """
        if advantage.shape != value_target.shape or advantage.shape[-1:] != (1,):
            raise ValueError(
                f"advantage and value_target must both be [n, 1], got {tuple(advantage.shape)} and "
                f"{tuple(value_target.shape)}."
            )
        if self.normalize_advantage and advantage.numel() > 1:
            advantage = (advantage - advantage.mean()) / advantage.std().clamp_min(torch.finfo(torch.float).resolution)
        loc, scale = self.policy_net(policy_input)
        log_weight = (self.log_prob(loc, scale, action) - sample_log_prob).unsqueeze(-1)
        gain1 = log_weight.exp() * advantage
        gain2 = log_weight.clamp(self.clip_low, self.clip_high).exp() * advantage
        gain = torch.stack([gain1, gain2], -1).min(dim=-1).values
        losses = {"loss_objective": (-gain).mean()}
        if self.entropy_bonus:
            entropy = self.entropy(loc, scale).unsqueeze(-1)
            losses["loss_entropy"] = (-self.entropy_coeff * entropy).mean()
        if self.has_critic:
            value = self.value_net(policy_input if value_input is None else value_input)
            losses["loss_critic"] = (self.critic_coeff * F.mse_loss(value_target, value, reduction="none")).mean()
        return losses
