"""The goal-proposer interface: what chooses the goal an episode starts with (the behavioural goal).

A proposer is asked for goals by the reset-time transform :class:`dcg.transforms.ResetGoal` and learns from
collected data through :meth:`GoalProposer.observe`. It is deliberately small so that uniform, target, L2-nearest,
Directed HER and GoalGAN proposers all fit behind it.

Two optional parts serve the curricula that look at the agent (MEGA, OMEGA, VDS):

- **reset data**: a proposer that names entries in :attr:`GoalProposer.reset_keys` (e.g. ``("observation",)``) is
  asked :meth:`GoalProposer.propose_at_reset` with the reset output rows of the envs being reset, so that it can
  choose goals for their start states. A proposer without reset keys is asked ``propose(n)``, as before.
- **agent functions**: a proposer that lists ``"value_fn"`` or ``"policy_fn"`` in :attr:`GoalProposer.needs_agent`
  is given them with :meth:`GoalProposer.attach_agent` (``recipes/her.py`` builds them from its actor and critic);
  using it without them raises a ``RuntimeError`` naming what is missing.
"""

from __future__ import annotations

import functools
import logging
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import torch
from tensordict import NestedKey, TensorDictBase

from dcg.proposers.checks import check_count

__all__ = ["AGENT_FUNCTIONS", "AgentFn", "GoalProposer", "ObserveRecord"]

AgentFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
"""An agent function of ``(observation [n, obs_dim], goal [n, goal_dim])``: a ``value_fn`` returns the critic's value
``[n]`` of acting for ``goal`` from ``observation`` (``Q(s, pi(s, g), g)``), a ``policy_fn`` the actor's
deterministic action ``[n, action_dim]``. Both are called without gradients and must not change the agent."""

AGENT_FUNCTIONS = ("value_fn", "policy_fn")
"""The agent functions :meth:`GoalProposer.attach_agent` takes."""

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ObserveRecord:
    """What one :meth:`GoalProposer.observe` call did: returned by it, for logs and plots.

    Every field is ``None`` when the call did not do that part (a proposer that does not learn returns
    ``ObserveRecord()``; a GoalGAN batch in which no episode ended leaves ``gan`` ``None``).

    Attributes:
        fit (dict or None): the target discriminator's fit statistics (``"loss"``, ``"accuracy"``, ...), Directed
            HER and Directed GoalGAN.
        gan (dict or None): the GAN's training statistics (``"discriminator_loss"``, ``"generator_loss"``), GoalGAN.
        goals (tensor [G, goal_dim] or None): the goals the call labelled (GoalGAN) or kept as the next goal set
            (Directed HER).
        rates (tensor [G] or None): the goals' success rates (GoalGAN).
        labels (tensor [G] or None): the goals' labels, ``0`` too hard, ``1`` intermediate, ``2`` mastered (GoalGAN).
        ratings (tensor [G] or None): the discriminator's ratings of ``goals`` (Directed HER).

    Examples:
        >>> from dcg.proposers import ObserveRecord
        >>> record = ObserveRecord(fit={"accuracy": 0.9})
        >>> record.fit["accuracy"], record.gan
        (0.9, None)
        >>> ObserveRecord().learned
        False
    """

    fit: dict[str, float] | None = None
    gan: dict[str, float] | None = None
    goals: torch.Tensor | None = None
    rates: torch.Tensor | None = None
    labels: torch.Tensor | None = None
    ratings: torch.Tensor | None = None

    @property
    def learned(self) -> bool:
        """Whether the call learned anything (a fit, a GAN training, goals labelled or kept)."""
        return any(v is not None for v in (self.fit, self.gan, self.goals))


def _initial_seed(seed: int | None) -> int:
    if seed is None:
        # drawn from torch's global RNG, so that torch.manual_seed(...) makes unseeded proposers reproducible
        return int(torch.empty((), dtype=torch.int64).random_())
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise TypeError(f"seed must be an int or None, got {seed!r}.")
    return seed


class GoalProposer(ABC):
    """Chooses the goals that episodes start with.

    Subclasses implement :meth:`_propose` (``n >= 1`` already checked) and, when they learn, :meth:`observe`;
    :meth:`propose` validates ``n`` and the returned shape. Random numbers come from the proposer's own CPU
    :class:`torch.Generator` (``self.generator``), so a seed reproduces the same goals on every device and
    :meth:`state_dict` captures the RNG state for checkpointing. Results are moved to ``self.device``.

    A proposer that chooses goals for the start states of the envs being reset names the entries it reads in
    :attr:`reset_keys` and implements :meth:`_propose_at_reset`; one that needs the agent's critic or actor lists
    them in :attr:`needs_agent` and reads them with :meth:`agent_fn`. Both are empty by default, and then
    :meth:`propose_at_reset` is :meth:`propose` (the same goals, the same random numbers).

    Args:
        goal_dim (int): the size of a goal, ``>= 1``.

    Keyword Args:
        seed (int, optional): seeds the generator. Default: drawn from torch's global RNG.
        device (torch.device or str, optional): where proposed goals are returned. Default CPU.

    Attributes:
        goal_dim (int): the size of a goal; :meth:`propose` returns ``[n, goal_dim]``.
        device (torch.device): where proposed goals live.
        generator (torch.Generator): the proposer's CPU random number generator.
        needs_agent (tuple of str): the agent functions the proposer needs (``"value_fn"``, ``"policy_fn"``); a
            class attribute, ``()`` by default.

    Examples:
        >>> import torch
        >>> from dcg.proposers import GoalProposer
        >>> class Origin(GoalProposer):
        ...     def _propose(self, n):
        ...         return torch.zeros(n, self.goal_dim)
        >>> Origin(2).propose(3).shape
        torch.Size([3, 2])

        A proposer that starts each episode 0.1 above its start state, and one that asks the critic:

        >>> from tensordict import TensorDict
        >>> class Above(GoalProposer):
        ...     reset_keys = ("achieved_goal",)
        ...
        ...     def _propose(self, n):
        ...         raise RuntimeError("Above needs the reset data")
        ...
        ...     def _propose_at_reset(self, reset_data):
        ...         return reset_data["achieved_goal"] + torch.tensor([0.0, 0.1])
        >>> rows = TensorDict({"achieved_goal": torch.zeros(2, 2)}, batch_size=[2])
        >>> Above(2).propose_at_reset(rows).tolist()
        [[0.0, 0.10000000149011612], [0.0, 0.10000000149011612]]
        >>> class Hardest(Origin):
        ...     needs_agent = ("value_fn",)
        >>> Hardest(2).agent_fn("value_fn")
        Traceback (most recent call last):
        ...
        RuntimeError: Hardest needs the agent's value_fn: call attach_agent(value_fn=...) before its first reset.
        >>> value = Hardest(2).attach_agent(value_fn=lambda s, g: -g.norm(dim=-1)).agent_fn("value_fn")
        >>> value(torch.zeros(1, 8), torch.tensor([[3.0, 4.0]])).tolist()
        [-5.0]
    """

    needs_agent: ClassVar[tuple[str, ...]] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        # Count the batches every observe sees (the never-observed warning of ResetGoal reads the count), and mark
        # the proposers that learn from data: those whose class defines an observe of its own.
        super().__init_subclass__(**kwargs)
        observe = cls.__dict__.get("observe")
        if observe is None or getattr(observe, "_counts_batches", False):
            return

        @functools.wraps(observe)
        def counted(self: GoalProposer, batch: TensorDictBase) -> ObserveRecord:
            if self.__dict__.get("_observing"):  # a subclass's observe calling its base's: one batch
                return observe(self, batch)
            self.__dict__["_observing"] = True
            try:
                return observe(self, batch)
            finally:
                self.__dict__["_observing"] = False
                self.__dict__["_observed_batches"] = self.__dict__.get("_observed_batches", 0) + 1

        counted._counts_batches = True  # type: ignore[attr-defined]
        cls.observe = counted  # type: ignore[method-assign]

    @property
    def learns_from_data(self) -> bool:
        """Whether :meth:`observe` learns (the class or a base below :class:`GoalProposer` defines it): such a
        proposer must be shown every collected batch, or it keeps proposing what it proposed before any data."""
        return type(self).observe is not GoalProposer.observe

    @property
    def observed_batches(self) -> int:
        """How many batches :meth:`observe` has seen."""
        return self.__dict__.get("_observed_batches", 0)

    def as_postproc(self, *, flatten: bool = False) -> Callable[[TensorDictBase], TensorDictBase]:
        """A ``postproc`` for TorchRL collectors that shows every collected batch to :meth:`observe`.

        ``Collector(env, policy, ..., postproc=proposer.as_postproc())`` observes each batch before the collector
        yields it (or writes it into its ``replay_buffer``), so the proposer learns without a line in the loop. The
        proposer sees the batch on the CPU (a copy when it lives elsewhere); the batch itself is returned unchanged,
        or flattened to ``[N]`` rows with ``flatten=True``, which a collector's ``replay_buffer=`` of single
        transitions (a :class:`dcg.buffers.HindsightReplayBuffer`) needs.

        Keyword Args:
            flatten (bool): return ``batch.reshape(-1)``. Default ``False``.

        Examples:
            >>> import torch
            >>> from tensordict import TensorDict
            >>> from dcg.proposers import NearestAchievedGoalProposer
            >>> proposer = NearestAchievedGoalProposer(torch.tensor([[1.0, 0.0]]), seed=0)
            >>> postproc = proposer.as_postproc(flatten=True)
            >>> batch = TensorDict({("next", "achieved_goal"): torch.rand(2, 5, 2)}, batch_size=[2, 5])
            >>> postproc(batch).shape, proposer.observed_batches
            (torch.Size([10]), 1)
        """

        def postproc(batch: TensorDictBase) -> TensorDictBase:
            device = batch.device
            self.observe(batch if device is None or device.type == "cpu" else batch.cpu())
            return batch.reshape(-1) if flatten else batch

        return postproc

    def __init__(self, goal_dim: int, *, seed: int | None = None, device: torch.device | str | None = None) -> None:
        if isinstance(goal_dim, bool) or not isinstance(goal_dim, int) or goal_dim < 1:
            raise ValueError(f"goal_dim must be an int >= 1, got {goal_dim!r}.")
        self.goal_dim = goal_dim
        self.device = torch.device(device) if device is not None else torch.device("cpu")
        self.generator = torch.Generator()
        self.seed = _initial_seed(seed)
        self.generator.manual_seed(self.seed)
        self._agent: dict[str, AgentFn] = {}

    # -- proposing ----------------------------------------------------------------------------------------------
    def propose(self, n: int) -> torch.Tensor:
        """``n`` goals, a float tensor of shape ``[n, goal_dim]`` on ``self.device``.

        Raises:
            TypeError / ValueError: if ``n`` is not an int ``>= 0``.
        """
        n = check_count(n)
        if n == 0:
            return torch.empty(0, self.goal_dim, device=self.device)
        goals = self._propose(n)
        if not isinstance(goals, torch.Tensor) or tuple(goals.shape) != (n, self.goal_dim):
            got = tuple(goals.shape) if isinstance(goals, torch.Tensor) else type(goals).__name__
            raise RuntimeError(
                f"{self!r}._propose({n}) must return a tensor of shape ({n}, {self.goal_dim}), got {got}."
            )
        return goals.to(self.device)

    @abstractmethod
    def _propose(self, n: int) -> torch.Tensor:
        """Return ``n >= 1`` goals as a ``[n, goal_dim]`` tensor (any device; :meth:`propose` moves it)."""

    @property
    def reset_keys(self) -> tuple[NestedKey, ...]:
        """The entries of the reset data that :meth:`propose_at_reset` reads; ``()`` (the default): none."""
        return ()

    def propose_at_reset(self, reset_data: TensorDictBase) -> torch.Tensor:
        """Goals for the envs being reset, one per row of ``reset_data``: ``[k, goal_dim]`` on ``self.device``.

        :class:`dcg.transforms.ResetGoal` calls it at every (partial) reset with the reset output of the envs being
        reset, flattened to ``[k]`` rows and holding (at least) the :attr:`reset_keys` entries: their start state.
        Without reset keys this is ``propose(k)``: the same goals from the same random numbers.

        Args:
            reset_data (TensorDictBase): ``[k]`` rows, one per env being reset (``k >= 0``).

        Raises:
            TypeError: if ``reset_data`` is not a 1-D TensorDict.
            KeyError: naming the proposer, if a reset key is missing.
        """
        if not isinstance(reset_data, TensorDictBase) or reset_data.batch_dims != 1:
            got = f"batch_size {list(reset_data.batch_size)}" if isinstance(reset_data, TensorDictBase) else None
            raise TypeError(
                f"{type(self).__name__}.propose_at_reset: reset_data must be a TensorDict of [k] rows, got "
                f"{got or type(reset_data).__name__}."
            )
        n = reset_data.batch_size[0]
        keys = self.reset_keys
        if not keys:
            return self.propose(n)
        present = reset_data.keys(True, True)
        missing = [key for key in keys if key not in present]
        if missing:
            raise KeyError(
                f"{type(self).__name__} reads {missing} at reset, but the reset data has only "
                f"{sorted(map(str, present))}."
            )
        if n == 0:
            return torch.empty(0, self.goal_dim, device=self.device)
        goals = self._propose_at_reset(reset_data)
        if not isinstance(goals, torch.Tensor) or tuple(goals.shape) != (n, self.goal_dim):
            got = tuple(goals.shape) if isinstance(goals, torch.Tensor) else type(goals).__name__
            raise RuntimeError(
                f"{self!r}._propose_at_reset(<{n} rows>) must return a tensor of shape ({n}, {self.goal_dim}), "
                f"got {got}."
            )
        return goals.to(self.device)

    def _propose_at_reset(self, reset_data: TensorDictBase) -> torch.Tensor:
        """Return a ``[k, goal_dim]`` goal per row of ``reset_data`` (``k >= 1``, the reset keys present).

        Implemented by proposers with :attr:`reset_keys`; the default ignores the rows (``_propose(k)``).
        """
        return self._propose(reset_data.batch_size[0])

    # -- the agent ------------------------------------------------------------------------------------------------
    def attach_agent(self, *, value_fn: AgentFn | None = None, policy_fn: AgentFn | None = None) -> GoalProposer:
        """Give the proposer the agent's value function and / or policy (see :data:`AgentFn`); returns ``self``.

        A function passed replaces the one attached before; ``None`` leaves it as it is. The functions are not part
        of :meth:`state_dict` (they are the agent's, checkpointed with it): attach them again after a restore.

        Keyword Args:
            value_fn (callable, optional): ``value_fn(observation [n, obs_dim], goal [n, goal_dim]) -> [n]``.
            policy_fn (callable, optional): ``policy_fn(observation [n, obs_dim], goal [n, goal_dim]) -> [n,
                action_dim]``.

        Raises:
            TypeError: naming the argument, if it is not callable.
        """
        for name, fn in (("value_fn", value_fn), ("policy_fn", policy_fn)):
            if fn is None:
                continue
            if not callable(fn):
                raise TypeError(f"{name} must be a callable (observation, goal) -> tensor, got {fn!r}.")
            self._agent[name] = fn
        return self

    def agent_fn(self, name: str) -> AgentFn:
        """The attached agent function ``name`` (one of :data:`AGENT_FUNCTIONS`).

        Raises:
            ValueError: if ``name`` is not an agent function.
            RuntimeError: naming the proposer, if it has not been attached.
        """
        if name not in AGENT_FUNCTIONS:
            raise ValueError(f"name must be one of {AGENT_FUNCTIONS}, got {name!r}.")
        fn = self.__dict__.get("_agent", {}).get(name)
        if fn is None:
            raise RuntimeError(
                f"{type(self).__name__} needs the agent's {name}: call attach_agent({name}=...) before its first reset."
            )
        return fn

    # -- learning -----------------------------------------------------------------------------------------------
    def observe(self, batch: TensorDictBase) -> ObserveRecord:
        """Learn from collected data; the default does nothing (and returns an empty :class:`ObserveRecord`).

        Returns:
            an :class:`ObserveRecord` of what the call did (fit statistics, goals, labels, ...).

        Contract: ``batch`` is a collector's output (shape ``[n_envs, T]`` or flattened ``[N]``) with at least
        ``desired_goal`` (the behavioural goal), ``("next", "achieved_goal")``, ``("next", "success")``,
        ``("next", "done")`` and ``("collector", "traj_ids")``; other keys may be present. A proposer must not modify
        ``batch`` in place, and must accept batches from several calls of :meth:`propose` (goals of episodes that
        started before the latest call).
        """
        return ObserveRecord()

    # -- checkpointing ------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The proposer's state, including its RNG state; subclasses extend the dict (call ``super()``)."""
        return {"goal_dim": self.goal_dim, "seed": self.seed, "rng_state": self.generator.get_state()}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restore a state returned by :meth:`state_dict`: the next proposals repeat those that followed it."""
        if not isinstance(state_dict, dict) or "rng_state" not in state_dict:
            raise ValueError(
                f"{type(self).__name__}.load_state_dict expects a dict with 'rng_state', got {state_dict!r}."
            )
        goal_dim = state_dict.get("goal_dim", self.goal_dim)
        if goal_dim != self.goal_dim:
            raise ValueError(f"state_dict is for goal_dim={goal_dim}, but this proposer has goal_dim={self.goal_dim}.")
        self.generator.set_state(state_dict["rng_state"].clone())
        self.seed = state_dict.get("seed", self.seed)

    # -- devices ------------------------------------------------------------------------------------------------
    def to(self, device: torch.device | str) -> GoalProposer:
        """Return proposed goals on ``device`` from now on (in place; returns ``self``).

        The RNG and small internal tensors stay on the CPU (so seeded goals do not depend on the device); subclasses
        holding networks move them here too (call ``super().to(device)``).
        """
        self.device = torch.device(device)
        return self

    def __repr__(self) -> str:
        return f"{type(self).__name__}(goal_dim={self.goal_dim}, device={self.device})"
