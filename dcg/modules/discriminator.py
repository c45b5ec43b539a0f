"""The target discriminator of directed curriculum generation (thesis section 3.2).

A small MLP with one sigmoid output that learns to tell the user's *target* goals (label 1) from the goals the
policy reached (label 0). Its rating ``D(g)`` in ``(0, 1)`` measures how promising a goal is on the way to the
target region; Directed HER (:class:`dcg.proposers.DirectedHERProposer`) and Directed GoalGAN use it to choose
training goals.
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Sequence
from typing import Any

import torch
from torch import nn
from torch.nn import functional as F

__all__ = ["TargetDiscriminator"]

logger = logging.getLogger(__name__)


class TargetDiscriminator(nn.Module):
    """An MLP that rates goals by how much they look like the targets: ``D(g) = sigmoid(f(g))`` in ``(0, 1)``.

    Trained with a *class-balanced* binary cross-entropy: every minibatch of :meth:`fit` draws ``batch_size / 2``
    goals (with replacement) from the targets, labelled 1, and as many from the negatives, labelled 0, and the loss
    is the mean of the two classes' mean losses. A handful of targets against thousands of achieved goals is thus
    weighted as much as the negatives, whatever the class sizes.

    The module owns its :class:`torch.optim.Adam` optimizer, so that repeated :meth:`fit` calls (one per training
    iteration, as in Algorithm 4 of the thesis) continue the same optimisation. **Checkpointing**: the optimizer's
    state travels inside the module's own :meth:`state_dict` through :meth:`get_extra_state` /
    :meth:`set_extra_state` (key ``"_extra_state"``), so ``load_state_dict(state_dict())`` restores the weights and
    the Adam moments together, and a discriminator nested in another module is checkpointed with it. Build the
    module on its final device (``device=...``); moving it later with :meth:`to` also moves the optimizer's state.

    Args:
        goal_dim (int): the size of a goal, ``>= 1``.

    Keyword Args:
        hidden (sequence of int): the hidden layer sizes, each followed by a ReLU. Default ``(64, 64)``.
        lr (float): Adam's learning rate. Default ``1e-3``.
        device (torch.device or str, optional): where the network lives. Default CPU.

    Examples:
        >>> import torch
        >>> from dcg.modules import TargetDiscriminator
        >>> _ = torch.manual_seed(0)
        >>> discriminator = TargetDiscriminator(2)
        >>> targets = torch.tensor([0.95, 0.0]) + 0.03 * torch.randn(50, 2)
        >>> negatives = 0.1 * torch.randn(500, 2)
        >>> stats = discriminator.fit(targets, negatives, steps=200)
        >>> stats["accuracy"] > 0.95
        True
        >>> ratings = discriminator.rate(torch.tensor([[0.95, 0.0], [0.0, 0.0]]))
        >>> bool(ratings[0] > 0.5 > ratings[1])
        True
    """

    def __init__(
        self,
        goal_dim: int,
        *,
        hidden: Sequence[int] = (64, 64),
        lr: float = 1e-3,
        device: torch.device | str | None = None,
    ) -> None:
        if isinstance(goal_dim, bool) or not isinstance(goal_dim, int) or goal_dim < 1:
            raise ValueError(f"goal_dim must be an int >= 1, got {goal_dim!r}.")
        if isinstance(hidden, (str, bytes)) or not isinstance(hidden, Sequence):
            raise TypeError(f"hidden must be a sequence of ints >= 1, got {hidden!r}.")
        hidden = tuple(hidden)
        if any(isinstance(h, bool) or not isinstance(h, int) or h < 1 for h in hidden):
            raise ValueError(f"hidden must be a sequence of ints >= 1, got {hidden!r}.")
        if isinstance(lr, bool) or not isinstance(lr, (int, float)) or not 0 < lr < float("inf"):
            raise ValueError(f"lr must be a positive finite number, got {lr!r}.")
        super().__init__()
        self.goal_dim = goal_dim
        self.hidden = hidden
        self.lr = float(lr)
        layers: list[nn.Module] = []
        size = goal_dim
        for h in hidden:
            layers += [nn.Linear(size, h), nn.ReLU()]
            size = h
        layers.append(nn.Linear(size, 1))
        self.net = nn.Sequential(*layers)
        if device is not None:
            self.net.to(device)
        self.optimizer = torch.optim.Adam(self.parameters(), lr=self.lr)

    # -- properties -----------------------------------------------------------------------------------------------
    @property
    def device(self) -> torch.device:
        """The device of the network's parameters."""
        return next(self.parameters()).device

    # -- inputs ---------------------------------------------------------------------------------------------------
    def _check(self, goals: Any, name: str) -> torch.Tensor:
        if not isinstance(goals, torch.Tensor):
            raise TypeError(f"{name} must be a torch.Tensor of shape [n, {self.goal_dim}], got {type(goals).__name__}.")
        if goals.ndim != 2 or goals.shape[1] != self.goal_dim:
            raise ValueError(
                f"{name} must have shape [n, {self.goal_dim}] (goal_dim={self.goal_dim}), got {tuple(goals.shape)}."
            )
        if goals.shape[0] == 0:
            raise ValueError(f"{name} must hold at least one goal, got shape {tuple(goals.shape)}.")
        if goals.dtype == torch.bool or goals.is_complex():
            raise TypeError(f"{name} must be a real-valued tensor, got dtype {goals.dtype}.")
        weight = self.net[0].weight
        goals = goals.detach().to(device=weight.device, dtype=weight.dtype)
        finite = torch.isfinite(goals).all(-1)
        if not bool(finite.all()):
            raise ValueError(f"{name} must be finite, got {int((~finite).sum())} row(s) with NaN or infinite values.")
        return goals

    # -- rating ---------------------------------------------------------------------------------------------------
    def forward(self, goals: torch.Tensor) -> torch.Tensor:
        """The logits ``f(g)`` of goals ``[..., goal_dim]``, shape ``[...]`` (``[n]`` for ``[n, goal_dim]``).

        No input checks beyond the last dimension (this is the training path); :meth:`rate` checks its input.
        """
        if goals.shape[-1] != self.goal_dim:
            raise ValueError(f"goals must have shape [..., {self.goal_dim}], got {tuple(goals.shape)}.")
        return self.net(goals).squeeze(-1)

    def rate(self, goals: torch.Tensor) -> torch.Tensor:
        """The ratings ``D(g) = sigmoid(f(g))`` in ``(0, 1)`` of goals ``[n, goal_dim]``, shape ``[n]``.

        Computed under :func:`torch.no_grad` in eval mode (the previous mode is restored), on the module's device.

        Raises:
            TypeError / ValueError: if ``goals`` is not a non-empty, finite ``[n, goal_dim]`` tensor.
        """
        goals = self._check(goals, "goals")
        was_training = self.training
        self.eval()
        try:
            with torch.no_grad():
                return torch.sigmoid(self(goals))
        finally:
            self.train(was_training)

    def accuracy(self, targets: torch.Tensor, negatives: torch.Tensor) -> dict[str, float]:
        """The class-balanced accuracy of the decision ``D(g) > 0.5`` on labelled goals.

        Args:
            targets (tensor [m, goal_dim]): goals that should be rated above 0.5.
            negatives (tensor [k, goal_dim]): goals that should be rated at most 0.5.

        Returns:
            ``{"accuracy": mean of the two, "target_accuracy": ..., "negative_accuracy": ...}`` as floats.
        """
        targets = self._check(targets, "targets")
        negatives = self._check(negatives, "negatives")
        target_accuracy = float((self.rate(targets) > 0.5).float().mean())
        negative_accuracy = float((self.rate(negatives) <= 0.5).float().mean())
        return {
            "accuracy": 0.5 * (target_accuracy + negative_accuracy),
            "target_accuracy": target_accuracy,
            "negative_accuracy": negative_accuracy,
        }

    # -- training -------------------------------------------------------------------------------------------------
    def fit(
        self,
        targets: torch.Tensor,
        negatives: torch.Tensor,
        *,
        steps: int = 100,
        batch_size: int = 128,
        generator: torch.Generator | None = None,
    ) -> dict[str, float]:
        """Train to rate ``targets`` 1 and ``negatives`` 0 with the class-balanced cross-entropy.

        Each of the ``steps`` Adam steps uses a minibatch of ``batch_size // 2`` targets and
        ``batch_size - batch_size // 2`` negatives, drawn with replacement; the loss is the average of the two
        classes' mean binary cross-entropies, so class sizes do not bias the discriminator.

        Args:
            targets (tensor [m, goal_dim]): the target goals (label 1), ``m >= 1``, finite.
            negatives (tensor [k, goal_dim]): the other goals (label 0), e.g. all goals achieved in the last
                iteration, ``k >= 1``, finite.

        Keyword Args:
            steps (int): optimizer steps, ``>= 1``. Default ``100``.
            batch_size (int): the minibatch size, ``>= 2``. Default ``128``.
            generator (torch.Generator, optional): draws the minibatch indices (on its device). Default: torch's
                global RNG.

        Returns:
            ``{"loss": the last minibatch's loss, "accuracy", "target_accuracy", "negative_accuracy"}`` (floats;
            the accuracies are those of :meth:`accuracy` on the full ``targets`` and ``negatives`` after training).

        Raises:
            TypeError / ValueError: for empty, mis-shaped or non-finite inputs (naming the argument), or bad
                ``steps`` / ``batch_size``.
        """
        targets = self._check(targets, "targets")
        negatives = self._check(negatives, "negatives")
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise ValueError(f"steps must be an int >= 1, got {steps!r}.")
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 2:
            raise ValueError(f"batch_size must be an int >= 2, got {batch_size!r}.")
        if generator is not None and not isinstance(generator, torch.Generator):
            raise TypeError(f"generator must be a torch.Generator or None, got {generator!r}.")
        n_pos = batch_size // 2
        n_neg = batch_size - n_pos
        index_device = generator.device if generator is not None else torch.device("cpu")
        pos_index = torch.randint(len(targets), (steps, n_pos), generator=generator, device=index_device)
        neg_index = torch.randint(len(negatives), (steps, n_neg), generator=generator, device=index_device)
        pos_index, neg_index = pos_index.to(targets.device), neg_index.to(negatives.device)
        ones = torch.ones(n_pos, device=targets.device, dtype=targets.dtype)
        zeros = torch.zeros(n_neg, device=targets.device, dtype=targets.dtype)
        was_training = self.training
        self.train()
        try:
            for step in range(steps):
                logits = self(torch.cat([targets[pos_index[step]], negatives[neg_index[step]]]))
                loss = 0.5 * (
                    F.binary_cross_entropy_with_logits(logits[:n_pos], ones)
                    + F.binary_cross_entropy_with_logits(logits[n_pos:], zeros)
                )
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                self.optimizer.step()
        finally:
            self.train(was_training)
        stats = {"loss": float(loss.detach()), **self.accuracy(targets, negatives)}
        logger.debug("%s.fit: %d steps, %d targets, %d negatives: %s", self, steps, len(targets), len(negatives), stats)
        return stats

    def pretrain(self, states: torch.Tensor, targets: torch.Tensor, **fit_kwargs: Any) -> dict[str, float]:
        """Pretrain on states from short random rollouts near the start (label 0) against the targets (label 1).

        This is the thesis's ``pretrain_target_discriminator()`` (Algorithm 3, line 1): before any curriculum
        iteration, collect goals reached by a few short random rollouts from the start state and fit the
        discriminator to tell them from the targets, so that its first ratings already point towards the target
        region. It is :meth:`fit` with ``negatives=states``.

        Args:
            states (tensor [k, goal_dim]): achieved goals of short random rollouts (negatives).
            targets (tensor [m, goal_dim]): the target goals (positives).

        Keyword Args:
            **fit_kwargs: ``steps``, ``batch_size``, ``generator``, as in :meth:`fit`.

        Returns:
            the statistics dict of :meth:`fit`.
        """
        states = self._check(states, "states")
        return self.fit(targets, states, **fit_kwargs)

    # -- checkpointing --------------------------------------------------------------------------------------------
    def get_extra_state(self) -> dict[str, Any]:
        """The optimizer's state (a deep copy), saved in the module's :meth:`state_dict` under ``_extra_state``."""
        return {"optimizer": copy.deepcopy(self.optimizer.state_dict()), "lr": self.lr}

    def set_extra_state(self, state: dict[str, Any]) -> None:
        """Restore the optimizer's state saved by :meth:`get_extra_state` (called by :meth:`load_state_dict`)."""
        if not isinstance(state, dict) or "optimizer" not in state:
            raise ValueError(f"{type(self).__name__}: the extra state must be a dict with 'optimizer', got {state!r}.")
        self.optimizer.load_state_dict(copy.deepcopy(state["optimizer"]))
        self.lr = float(state.get("lr", self.lr))

    def _apply(self, fn: Any, recurse: bool = True) -> TargetDiscriminator:
        module = super()._apply(fn, recurse)
        optimizer = getattr(self, "optimizer", None)
        if optimizer is not None and optimizer.state:
            # Optimizer.load_state_dict casts the moments to their parameters' devices and dtypes (keeping "step")
            optimizer.load_state_dict(optimizer.state_dict())
        return module

    def extra_repr(self) -> str:
        return f"goal_dim={self.goal_dim}, hidden={self.hidden}, lr={self.lr}"
