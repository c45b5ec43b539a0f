"""The least-squares GAN of GoalGAN (Held et al., 2018): a goal generator and a goal-quality discriminator.

GoalGAN's GAN is not trained on a data set of "real" samples: its discriminator learns from *labelled* goals, good
goals (label 1, of intermediate difficulty) and bad ones (label 0), to which the generator's own samples are added as
bad goals. The generator then learns to produce goals that the discriminator scores as good. This module is the GAN
alone; :class:`dcg.proposers.GoalGANProposer` labels goals and drives it.

**Loss constants.** The least-squares losses of Mao et al. (2017) push the discriminator's scores of real samples to
``b`` and of generated samples to ``a``, and the generator's to ``c`` (thesis eq. 2.10). GoalGAN's published code
(rllab-curriculum, ``curriculum/gan/gan.py``, ``gan_type='lsgan'``) uses the targets ``2 y - 1`` for labelled goals,
i.e. ``b = +1`` for good goals and ``a = -1`` for bad ones, appends the generated goals with ``y = 0`` (target
``a = -1``), and trains the generator towards ``c = +1``: the score of a good goal, so that the generator imitates
the good goals. These are the defaults here: ``a = -1, b = 1, c = 1``. (Mao et al.'s ``a = 0, b = c = 1`` is the
0-1 coding; their ``a = -1, b = 1, c = 0`` minimises the Pearson chi-square divergence; neither is GoalGAN's.)

Architecture and optimisation follow the published code: generator ``noise_dim = 4`` -> 2 x 256 ReLU -> ``tanh``;
discriminator 2 x 128 leaky ReLU (slope 0.2, ``disc_slope``) -> 1 linear score; Xavier-uniform weights, zero biases;
RMSProp with learning rate ``1e-3`` for both nets (``alpha = 0.9``, TensorFlow's RMSProp decay).

**Goal space.** :meth:`LSGAN.normalize` maps the box ``[low, high]`` affinely onto ``[-1, 1]^goal_dim``, the space in
which :class:`~dcg.proposers.GoalGANProposer` measures noise and distances. The nets see that space scaled by
``tanh_span``: the box takes ``[-tanh_span, tanh_span]`` of the generator's ``tanh`` range, and the discriminator
sees goals scaled the same way. With the default ``1`` the box is the whole ``tanh`` range. The reference code maps
the ``tanh`` output to the box's centre plus ``2 x`` its half-width (``curriculum/state/generator.py``,
``StateGAN.sample_states`` with ``state_range``), so the box takes the middle half, ``tanh_span = 0.5``, and goals
beyond it are clipped to it. :meth:`LSGAN.sample` clips to the box for either value.
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Sequence
from typing import Any

import torch
from torch import nn

__all__ = ["LSGAN", "discriminator_loss", "generator_loss"]

logger = logging.getLogger(__name__)


def discriminator_loss(
    scores_real: torch.Tensor,
    labels: torch.Tensor,
    scores_fake: torch.Tensor,
    a: float = -1.0,
    b: float = 1.0,
) -> torch.Tensor:
    """GoalGAN's least-squares discriminator loss.

    Labelled goals get the target ``a + (b - a) y`` (``b`` for good goals, ``a`` for bad ones; with the defaults
    ``2 y - 1``), generated goals the target ``a``; the loss is the mean squared error over the concatenation of
    both, as in the published code (with as many generated as labelled goals, this is ``thesis eq. 2.10``'s
    ``1/2 E_real + 1/2 E_fake``).

    Args:
        scores_real (tensor [m]): the discriminator's scores of labelled goals.
        labels (tensor [m]): their labels in ``{0, 1}`` (float or bool).
        scores_fake (tensor [k]): the scores of generated goals (label 0).
        a (float): the target of bad and generated goals. Default ``-1``.
        b (float): the target of good goals. Default ``1``.

    Returns:
        the scalar loss.

    Examples:
        >>> import torch
        >>> from dcg.modules import discriminator_loss
        >>> real, labels, fake = torch.tensor([0.5, 0.0]), torch.tensor([1.0, 0.0]), torch.tensor([1.0])
        >>> discriminator_loss(real, labels, fake)  # ((1 - 0.5)^2 + (-1 - 0)^2 + (-1 - 1)^2) / 3
        tensor(1.7500)
    """
    labels = labels.to(scores_real.dtype)
    if labels.shape != scores_real.shape:
        raise ValueError(
            f"labels must have the shape of scores_real {tuple(scores_real.shape)}, got {tuple(labels.shape)}."
        )
    target_real = a + (b - a) * labels
    errors = torch.cat([(scores_real - target_real).reshape(-1), (scores_fake - a).reshape(-1)])
    return errors.square().mean()


def generator_loss(scores_fake: torch.Tensor, c: float = 1.0) -> torch.Tensor:
    """GoalGAN's least-squares generator loss ``mean((D(G(z)) - c)^2)``.

    Args:
        scores_fake (tensor [k]): the discriminator's scores of generated goals.
        c (float): the score the generator aims at. Default ``1`` (the score of a good goal).

    Examples:
        >>> import torch
        >>> from dcg.modules import generator_loss
        >>> generator_loss(torch.tensor([1.0, -1.0, 0.0]))  # (0 + 4 + 1) / 3
        tensor(1.6667)
    """
    return (scores_fake - c).square().mean()


def _mlp(sizes: Sequence[int], activation: type[nn.Module], **activation_kwargs: Any) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(activation(**activation_kwargs))
    net = nn.Sequential(*layers)
    for module in net:
        if isinstance(module, nn.Linear):
            nn.init.xavier_uniform_(module.weight)
            nn.init.zeros_(module.bias)
    return net


def _check_hidden(hidden: Any, name: str) -> tuple[int, ...]:
    if isinstance(hidden, (str, bytes)) or not isinstance(hidden, Sequence):
        raise TypeError(f"{name} must be a sequence of ints >= 1, got {hidden!r}.")
    hidden = tuple(hidden)
    if any(isinstance(h, bool) or not isinstance(h, int) or h < 1 for h in hidden):
        raise ValueError(f"{name} must be a sequence of ints >= 1, got {hidden!r}.")
    return hidden


def _check_number(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not abs(value) < float("inf"):
        raise ValueError(f"{name} must be a finite number, got {value!r}.")
    return float(value)


def _as_bounds(low: Any, high: Any, goal_dim: int) -> tuple[torch.Tensor, torch.Tensor]:
    tensors = []
    for value, name in ((low, "low"), (high, "high")):
        try:
            t = torch.as_tensor(value, dtype=torch.float32).detach().cpu()
        except (TypeError, ValueError, RuntimeError) as err:
            raise TypeError(f"{name} must be a number or a 1-D tensor [goal_dim], got {value!r}.") from err
        if t.ndim > 1 or (t.ndim == 1 and t.shape[0] != goal_dim):
            raise ValueError(f"{name} must be a scalar or have shape [{goal_dim}] (goal_dim), got {tuple(t.shape)}.")
        if not bool(torch.isfinite(t).all()):
            raise ValueError(f"{name} must be finite, got {value!r}.")
        tensors.append(t.expand(goal_dim).clone())
    low_t, high_t = tensors
    if not bool((high_t > low_t).all()):
        raise ValueError(f"high must be > low everywhere, got low={low_t.tolist()}, high={high_t.tolist()}.")
    return low_t, high_t


class LSGAN(nn.Module):
    """GoalGAN's least-squares GAN over the goal box ``[low, high]``.

    :meth:`sample` draws goals from the generator, :meth:`score` rates goals with the discriminator, and
    :meth:`train` alternates one discriminator step (labelled goals plus as many generated goals, see
    :func:`discriminator_loss`) and one generator step (:func:`generator_loss`, on the same noise) per iteration.
    The module owns its two RMSProp optimizers; their states travel in :meth:`state_dict` (through
    :meth:`get_extra_state`) and follow :meth:`to`, so ``load_state_dict(state_dict())`` resumes training exactly.

    Args:
        goal_dim (int): the size of a goal, ``>= 1``.

    Keyword Args:
        low (float or tensor [goal_dim]): the lower corner of the goal box.
        high (float or tensor [goal_dim]): the upper corner, ``> low`` everywhere.
        noise_dim (int): the size of the generator's Gaussian input. Default ``4``.
        gen_hidden (sequence of int): the generator's hidden sizes (ReLU). Default ``(256, 256)``.
        disc_hidden (sequence of int): the discriminator's hidden sizes (leaky ReLU). Default ``(128, 128)``.
        disc_slope (float): the negative slope of the discriminator's leaky ReLUs, in ``[0, 1)``. Default ``0.2``
            (GoalGAN's reference code, rllab-curriculum's maze experiments, uses ``0.1``).
        tanh_span (float): the part of the generator's ``tanh`` range, ``[-tanh_span, tanh_span]``, that the box
            takes, in ``(0, 1]``. Default ``1`` (the whole range; GoalGAN's reference code: ``0.5``, see the module's
            docstring).
        lr (float): RMSProp's learning rate for both nets. Default ``1e-3``.
        a (float): the discriminator's target for bad and generated goals. Default ``-1``.
        b (float): its target for good goals, ``!= a``. Default ``1``.
        c (float): the generator's target score. Default ``1``.
        device (torch.device or str, optional): where the nets live. Default CPU.

    Attributes:
        generator (nn.Sequential): noise ``[n, noise_dim]`` -> ``tanh_span`` x normalised goals ``[n, goal_dim]``,
            in ``(-1, 1)``.
        discriminator (nn.Sequential): ``tanh_span`` x normalised goals -> scores ``[n, 1]``.
        low, high (tensor [goal_dim]): the goal box (buffers).

    Examples:
        >>> import torch
        >>> from dcg.modules import LSGAN
        >>> _ = torch.manual_seed(0)
        >>> gan = LSGAN(2, low=-1.0, high=1.0)
        >>> goals = gan.sample(5, generator=torch.Generator().manual_seed(0))
        >>> goals.shape, bool(((goals >= -1) & (goals <= 1)).all())
        (torch.Size([5, 2]), True)
        >>> good = torch.tensor([0.5, 0.5]) + 0.05 * torch.randn(64, 2)
        >>> stats = gan.train(good, torch.ones(64), iterations=5, generator=torch.Generator().manual_seed(0))
        >>> sorted(stats)
        ['discriminator_loss', 'generator_loss', 'iterations']
    """

    def __init__(
        self,
        goal_dim: int,
        *,
        low: float | Sequence[float] | torch.Tensor,
        high: float | Sequence[float] | torch.Tensor,
        noise_dim: int = 4,
        gen_hidden: Sequence[int] = (256, 256),
        disc_hidden: Sequence[int] = (128, 128),
        disc_slope: float = 0.2,
        tanh_span: float = 1.0,
        lr: float = 1e-3,
        a: float = -1.0,
        b: float = 1.0,
        c: float = 1.0,
        device: torch.device | str | None = None,
    ) -> None:
        if isinstance(goal_dim, bool) or not isinstance(goal_dim, int) or goal_dim < 1:
            raise ValueError(f"goal_dim must be an int >= 1, got {goal_dim!r}.")
        if isinstance(noise_dim, bool) or not isinstance(noise_dim, int) or noise_dim < 1:
            raise ValueError(f"noise_dim must be an int >= 1, got {noise_dim!r}.")
        gen_hidden = _check_hidden(gen_hidden, "gen_hidden")
        disc_hidden = _check_hidden(disc_hidden, "disc_hidden")
        if isinstance(lr, bool) or not isinstance(lr, (int, float)) or not 0 < lr < float("inf"):
            raise ValueError(f"lr must be a positive finite number, got {lr!r}.")
        if isinstance(disc_slope, bool) or not isinstance(disc_slope, (int, float)) or not 0 <= disc_slope < 1:
            raise ValueError(f"disc_slope must be a number in [0, 1), got {disc_slope!r}.")
        if isinstance(tanh_span, bool) or not isinstance(tanh_span, (int, float)) or not 0 < tanh_span <= 1:
            raise ValueError(f"tanh_span must be a number in (0, 1], got {tanh_span!r}.")
        a, b, c = _check_number(a, "a"), _check_number(b, "b"), _check_number(c, "c")
        if a == b:
            raise ValueError(f"a and b must differ (the targets of bad and good goals), got a = b = {a}.")
        low_t, high_t = _as_bounds(low, high, goal_dim)
        super().__init__()
        self.goal_dim = goal_dim
        self.noise_dim = noise_dim
        self.gen_hidden = gen_hidden
        self.disc_hidden = disc_hidden
        self.lr = float(lr)
        self.a, self.b, self.c = a, b, c
        self.register_buffer("low", low_t)
        self.register_buffer("high", high_t)
        self.generator = _mlp((noise_dim, *gen_hidden, goal_dim), nn.ReLU)
        self.generator.append(nn.Tanh())
        self.disc_slope = float(disc_slope)
        self.tanh_span = float(tanh_span)
        self.discriminator = _mlp((goal_dim, *disc_hidden, 1), nn.LeakyReLU, negative_slope=self.disc_slope)
        if device is not None:
            self.to(device)
        # TensorFlow's RMSProp (the published code) decays the squared gradients with 0.9; torch's default is 0.99
        self.generator_optimizer = torch.optim.RMSprop(self.generator.parameters(), lr=self.lr, alpha=0.9)
        self.discriminator_optimizer = torch.optim.RMSprop(self.discriminator.parameters(), lr=self.lr, alpha=0.9)

    # -- properties and scaling -----------------------------------------------------------------------------------
    @property
    def device(self) -> torch.device:
        """The device of the nets' parameters."""
        return self.low.device

    def normalize(self, goals: torch.Tensor) -> torch.Tensor:
        """Map goals of the box ``[low, high]`` to ``[-1, 1]^goal_dim`` (affinely, per dimension)."""
        low, high = self.low.to(goals.device), self.high.to(goals.device)
        return 2.0 * (goals - low) / (high - low) - 1.0

    def denormalize(self, goals: torch.Tensor) -> torch.Tensor:
        """The inverse of :meth:`normalize`: ``[-1, 1]^goal_dim`` to the box ``[low, high]``."""
        low, high = self.low.to(goals.device), self.high.to(goals.device)
        return low + 0.5 * (goals + 1.0) * (high - low)

    def _to_nets(self, goals: torch.Tensor) -> torch.Tensor:
        """Goals of the box to the nets' space: :meth:`normalize` scaled by ``tanh_span``."""
        return self.tanh_span * self.normalize(goals)

    def _check(self, goals: Any, name: str) -> torch.Tensor:
        if not isinstance(goals, torch.Tensor):
            raise TypeError(f"{name} must be a torch.Tensor of shape [n, {self.goal_dim}], got {type(goals).__name__}.")
        if goals.ndim != 2 or goals.shape[1] != self.goal_dim or goals.shape[0] == 0:
            raise ValueError(
                f"{name} must have shape [n, {self.goal_dim}] with n >= 1 (goal_dim={self.goal_dim}), "
                f"got {tuple(goals.shape)}."
            )
        if goals.dtype == torch.bool or goals.is_complex():
            raise TypeError(f"{name} must be a real-valued tensor, got dtype {goals.dtype}.")
        goals = goals.detach().to(device=self.device, dtype=self.low.dtype)
        if not bool(torch.isfinite(goals).all()):
            raise ValueError(f"{name} must be finite.")
        return goals

    def _noise(self, n: int, generator: torch.Generator | None) -> torch.Tensor:
        noise_device = generator.device if generator is not None else torch.device("cpu")
        return torch.randn(n, self.noise_dim, generator=generator, device=noise_device).to(self.device)

    # -- generating and scoring -----------------------------------------------------------------------------------
    def forward(self, noise: torch.Tensor) -> torch.Tensor:
        """Generated goals in the box ``[low, high]`` for noise ``[n, noise_dim]`` (differentiable)."""
        return self.denormalize(self.generator(noise) / self.tanh_span)

    def sample(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``n`` goals from the generator, ``[n, goal_dim]`` inside ``[low, high]``, on the module's device.

        Args:
            n (int): how many, ``>= 0``.
            generator (torch.Generator, optional): draws the Gaussian noise (on its device). Default: torch's
                global RNG.
        """
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"n must be an int >= 0, got {n!r}.")
        with torch.no_grad():
            goals = self(self._noise(n, generator))
        # tanh saturates to exactly +-1 in float32, and the affine map may round just past a bound
        return torch.maximum(torch.minimum(goals, self.high), self.low)

    def score(self, goals: torch.Tensor) -> torch.Tensor:
        """The discriminator's scores ``[n]`` of goals ``[n, goal_dim]`` (no gradient; near ``b``: good)."""
        goals = self._check(goals, "goals")
        with torch.no_grad():
            return self.discriminator(self._to_nets(goals)).squeeze(-1)

    # -- training -------------------------------------------------------------------------------------------------
    def train(  # type: ignore[override]
        self,
        goals: torch.Tensor | bool = True,
        labels: torch.Tensor | None = None,
        *,
        iterations: int | None = None,
        batch_size: int = 64,
        generator: torch.Generator | None = None,
    ) -> dict[str, float] | LSGAN:
        """Train the GAN on labelled goals; ``train(mode: bool)`` keeps :meth:`torch.nn.Module.train`'s meaning.

        Each of the ``iterations`` iterations draws ``batch_size`` labelled goals (uniformly, with replacement) and
        ``batch_size`` generated goals, takes one discriminator step on :func:`discriminator_loss` and then one
        generator step on :func:`generator_loss` with the same noise, scored by the updated discriminator (the
        published code's order). The published code cycles through the goals in their order instead of drawing
        them; with its data (a few hundred goals, 64 per batch) both visit every goal alike.

        Args:
            goals (tensor [m, goal_dim]): labelled goals, ``m >= 1``, finite; they need not lie inside the box.
            labels (tensor [m]): ``1`` (good) or ``0`` (bad), bool or float; ``[m, 1]`` is accepted.

        Keyword Args:
            iterations (int): discriminator-and-generator steps, ``>= 1``.
            batch_size (int): labelled (and generated) goals per step, ``>= 1``. Default ``64``.
            generator (torch.Generator, optional): draws minibatches and noise (on its device). Default: torch's
                global RNG.

        Returns:
            ``{"discriminator_loss", "generator_loss"}``: the means over the iterations (floats), and
            ``"iterations"``.

        Raises:
            TypeError / ValueError: for mis-shaped or non-finite goals, labels outside ``{0, 1}``, bad counts.
        """
        if isinstance(goals, bool):  # nn.Module.train(mode), also called by nn.Module.eval()
            return super().train(goals)
        goals = self._check(goals, "goals")
        if not isinstance(labels, torch.Tensor):
            raise TypeError(f"labels must be a torch.Tensor of shape [{goals.shape[0]}], got {type(labels).__name__}.")
        labels = labels.detach().reshape(-1) if labels.ndim == 2 and labels.shape[1] == 1 else labels.detach()
        if labels.shape != (goals.shape[0],):
            raise ValueError(f"labels must have shape [{goals.shape[0]}] (one per goal), got {tuple(labels.shape)}.")
        labels = labels.to(device=self.device, dtype=self.low.dtype)
        if not bool(((labels == 0) | (labels == 1)).all()):
            raise ValueError("labels must be 0 (bad goal) or 1 (good goal).")
        if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
            raise ValueError(f"iterations must be an int >= 1, got {iterations!r}.")
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise ValueError(f"batch_size must be an int >= 1, got {batch_size!r}.")
        if generator is not None and not isinstance(generator, torch.Generator):
            raise TypeError(f"generator must be a torch.Generator or None, got {generator!r}.")
        index_device = generator.device if generator is not None else torch.device("cpu")
        index = torch.randint(goals.shape[0], (iterations, batch_size), generator=generator, device=index_device)
        index = index.to(self.device)
        real = self._to_nets(goals)
        d_total = torch.zeros((), device=self.device)
        g_total = torch.zeros((), device=self.device)
        for it in range(iterations):
            noise = self._noise(batch_size, generator)
            rows = index[it]
            with torch.no_grad():
                fake = self.generator(noise)
            scores = self.discriminator(torch.cat([real[rows], fake])).squeeze(-1)
            d_loss = discriminator_loss(scores[:batch_size], labels[rows], scores[batch_size:], self.a, self.b)
            self.discriminator_optimizer.zero_grad(set_to_none=True)
            d_loss.backward()
            self.discriminator_optimizer.step()
            g_loss = generator_loss(self.discriminator(self.generator(noise)).squeeze(-1), self.c)
            self.generator_optimizer.zero_grad(set_to_none=True)
            g_loss.backward()
            self.generator_optimizer.step()
            d_total += d_loss.detach()
            g_total += g_loss.detach()
        # the generator step also wrote gradients into the discriminator: drop them
        self.discriminator_optimizer.zero_grad(set_to_none=True)
        stats = {
            "discriminator_loss": float(d_total) / iterations,
            "generator_loss": float(g_total) / iterations,
            "iterations": iterations,
        }
        logger.debug("%s.train: %d goals (%d good): %s", type(self).__name__, len(goals), int(labels.sum()), stats)
        return stats

    # -- checkpointing --------------------------------------------------------------------------------------------
    def get_extra_state(self) -> dict[str, Any]:
        """Both optimizers' states (deep copies), saved in :meth:`state_dict` under ``_extra_state``."""
        return {
            "generator_optimizer": copy.deepcopy(self.generator_optimizer.state_dict()),
            "discriminator_optimizer": copy.deepcopy(self.discriminator_optimizer.state_dict()),
            "lr": self.lr,
            "constants": (self.a, self.b, self.c),
            "tanh_span": self.tanh_span,
        }

    def set_extra_state(self, state: dict[str, Any]) -> None:
        """Restore the optimizers' states saved by :meth:`get_extra_state` (called by :meth:`load_state_dict`)."""
        if not isinstance(state, dict) or not {"generator_optimizer", "discriminator_optimizer"} <= set(state):
            raise ValueError(
                f"{type(self).__name__}: the extra state must be a dict with 'generator_optimizer' and "
                f"'discriminator_optimizer', got {state!r}."
            )
        self.generator_optimizer.load_state_dict(copy.deepcopy(state["generator_optimizer"]))
        self.discriminator_optimizer.load_state_dict(copy.deepcopy(state["discriminator_optimizer"]))
        self.lr = float(state.get("lr", self.lr))
        self.a, self.b, self.c = (float(x) for x in state.get("constants", (self.a, self.b, self.c)))
        self.tanh_span = float(state.get("tanh_span", 1.0))  # checkpoints from before the option: the whole range

    def _apply(self, fn: Any, recurse: bool = True) -> LSGAN:
        module = super()._apply(fn, recurse)
        for name in ("generator_optimizer", "discriminator_optimizer"):
            optimizer = getattr(self, name, None)
            if optimizer is not None and optimizer.state:
                # Optimizer.load_state_dict casts the moments to their parameters' devices and dtypes
                optimizer.load_state_dict(optimizer.state_dict())
        return module

    def extra_repr(self) -> str:
        return (
            f"goal_dim={self.goal_dim}, noise_dim={self.noise_dim}, low={self.low.tolist()}, "
            f"high={self.high.tolist()}, tanh_span={self.tanh_span}, lr={self.lr}, a={self.a}, b={self.b}, c={self.c}"
        )
