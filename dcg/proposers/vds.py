"""VDS (Zhang, Abbeel, Pinto 2020, "Automatic Curriculum Learning through Value Disagreement"): goals where an
ensemble of value functions disagrees most, sampled in proportion to the disagreement.

For every env being reset, VDS draws candidate goals from a fixed distribution (the reference: the env's own goal
sampler, uniform over the feasible goals), rates each with the value of the start state under every member of a
:class:`~dcg.modules.value_ensemble.ValueEnsemble` (``Q_e(s0, g, pi(s0, g))`` with the agent's deterministic
policy), and samples one candidate with probability proportional to the members' standard deviation (uniformly when
they all agree). The reference is zzyunzhi/vds (``baselines/her/goal_sampler.py``:
``make_goal_sampler_factory_random_init_ob`` with ``disagreement_fun_name='std'``; ``baselines/her/
value_ensemble_v1.py`` and ``baselines/her/experiment/config.py``: the ensemble and its settings, the defaults here;
``baselines/her/vds.py``: the ensemble trains on each collection before the policy does).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey, unravel_key
from torch import nn

from dcg.modules.value_ensemble import ValueEnsemble
from dcg.proposers.checks import check_count
from dcg.proposers.proposer import GoalProposer, ObserveRecord
from dcg.proposers.ring_buffer import RingBuffer
from dcg.trajectories import collector_mask

__all__ = ["VDSProposer", "disagreement_choice"]

logger = logging.getLogger(__name__)


def disagreement_choice(values: torch.Tensor, *, generator: torch.Generator | None = None) -> torch.Tensor:
    """VDS's draw in each row of candidates: index ``j`` with probability ``std_j / sum_i std_i``.

    ``std`` is the standard deviation over the ensemble (``ddof = 0``, as numpy's). A row whose disagreements sum to
    (about, ``atol = 1e-8``) zero is drawn uniformly, as the reference does.

    Args:
        values (tensor [size, k, m]): every member's value of the ``m`` candidates of ``k`` rows.

    Keyword Args:
        generator (torch.Generator, optional): a CPU generator. Default: torch's global RNG.

    Returns:
        the int64 index ``[k]`` of the drawn candidate of each row.

    Examples:
        >>> import torch
        >>> from dcg.proposers.vds import disagreement_choice
        >>> values = torch.tensor([[[0.0, -1.0, -5.0]], [[0.0, -3.0, -5.0]]])  # 2 members, 1 row, 3 candidates
        >>> draws = torch.cat([disagreement_choice(values) for _ in range(200)])
        >>> draws.bincount(minlength=3).tolist()  # candidates 0 and 2: the members agree, never drawn
        [0, 200, 0]
    """
    if values.ndim != 3:
        raise ValueError(f"values must be [size, k, m], got shape {tuple(values.shape)}.")
    disagreement = values.std(0, unbiased=False)
    total = disagreement.sum(1, keepdim=True)
    agree = total.abs() <= 1e-8
    weights = torch.where(agree, torch.ones_like(disagreement), disagreement)
    return torch.multinomial(weights, 1, generator=generator).squeeze(1)


class VDSProposer(GoalProposer):
    """VDS's goals: candidates drawn in proportion to the disagreement of a value ensemble (see the module docstring).

    **How the ensemble learns** (as published): :meth:`observe` stores the batch's transitions (``observation``,
    ``action``, ``("next", "reward")``, ``("next", "observation")``, ``desired_goal``, ``("next", "terminated")``)
    in a buffer of ``buffer_size``, updates the ensemble's input statistics with them, then runs ``steps`` TD steps
    of every member (:meth:`ValueEnsemble.train_step <dcg.modules.value_ensemble.ValueEnsemble.train_step>`), each
    on its own ``batch_size`` transitions drawn uniformly from the buffer, with the behavioural goals (no hindsight
    relabelling) and the agent's ``policy_fn`` for the next action, and finally Polyak-averages the members' target
    networks once. Call it before the agent trains on the batch (``recipes/her.py`` does), as the reference trains
    the ensemble before the policy.

    :meth:`propose_at_reset` draws ``num_candidates`` goals per env being reset from ``sampler`` and picks one with
    :func:`disagreement_choice` on the ensemble's values of ``(start state, candidate, policy_fn(start state,
    candidate))``. Before the first observe the ensemble is untrained and its disagreement is that of its random
    initialisation, as in the reference.

    Args:
        sampler (GoalProposer): draws the candidate goals (``propose(n)``), e.g. a
            :class:`~dcg.proposers.UniformGoalProposer` over the feasible goals; its state is part of this one's.

    Keyword Args:
        obs_dim (int): the observation size.
        action_dim (int): the action size.
        gamma (float): the ensemble's discount, in ``(0, 1]``.
        value_range (tuple of float): the clipping range of the ensemble's targets and values (the returns' range,
            ``[-1 / (1 - gamma), 0]`` for the ``-1`` / ``0`` reward). Default ``(-inf, inf)``.
        ensemble_size (int): the number of Q-functions, ``>= 2``. Default ``3``.
        num_candidates (int): candidates per env being reset, ``>= 1``. Default ``1000``.
        hidden (sequence of int): each Q-function's hidden layers. Default ``(256, 256, 256)``.
        activation (type): their activation. Default :class:`torch.nn.ReLU`.
        lr (float): the members' learning rate. Default ``1e-3``.
        steps (int): TD steps per observe, ``>= 0``. Default ``100`` (``ve_n_batches``).
        batch_size (int): transitions per member and step, ``>= 1``. Default ``1000`` (``ve_batch_size``).
        polyak (float): the target networks' averaging weight. Default ``0.95``.
        buffer_size (int): the most transitions kept, ``>= 1``. Default ``1_000_000``.
        clip_obs (float): the clipping range of normalised inputs. Default ``5.0``.
        observation_key (NestedKey): the start state in the reset rows and the observation in batches. Default
            ``"observation"``.
        goal_key (NestedKey): the behavioural goal in batches. Default ``"desired_goal"``.
        action_key (NestedKey): the action in batches. Default ``"action"``.
        mask_key (NestedKey): the collector's mask of valid rows. Default ``("collector", "mask")``.
        seed (int, optional): seeds the proposer's generator (minibatches, draws) and the ensemble's initialisation.
        device (torch.device or str, optional): where goals are returned. Default CPU.

    Attributes:
        ensemble (ValueEnsemble): the value functions.
        transitions (RingBuffer): the stored transitions.
        last_loss (float or None): the mean TD loss of the latest observe.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from dcg.proposers import UniformGoalProposer, VDSProposer
        >>> sampler = UniformGoalProposer(-1, 1, goal_dim=2, seed=0)
        >>> proposer = VDSProposer(sampler, obs_dim=4, action_dim=2, gamma=0.9, hidden=(16,), num_candidates=50,
        ...                        steps=2, batch_size=8, seed=0)
        >>> _ = proposer.attach_agent(policy_fn=lambda s, g: (g - s[:, :2]).clamp(-1, 1))
        >>> start = TensorDict({"observation": torch.zeros(3, 4)}, batch_size=[3])
        >>> proposer.propose_at_reset(start).shape
        torch.Size([3, 2])
        >>> batch = TensorDict({
        ...     "observation": torch.randn(2, 5, 4), "action": torch.rand(2, 5, 2), "desired_goal": torch.rand(2, 5, 2),
        ...     ("next", "observation"): torch.randn(2, 5, 4), ("next", "reward"): -torch.ones(2, 5, 1),
        ...     ("next", "terminated"): torch.zeros(2, 5, 1, dtype=torch.bool),
        ... }, batch_size=[2, 5])
        >>> _ = proposer.observe(batch)  # stores 10 transitions and trains the ensemble two steps
        >>> len(proposer.transitions), proposer.last_loss >= 0
        (10, True)
    """

    needs_agent = ("policy_fn",)

    def __init__(
        self,
        sampler: GoalProposer,
        *,
        obs_dim: int,
        action_dim: int,
        gamma: float,
        value_range: tuple[float, float] = (-math.inf, math.inf),
        ensemble_size: int = 3,
        num_candidates: int = 1000,
        hidden: Sequence[int] = (256, 256, 256),
        activation: type[nn.Module] = nn.ReLU,
        lr: float = 1e-3,
        steps: int = 100,
        batch_size: int = 1000,
        polyak: float = 0.95,
        buffer_size: int = 1_000_000,
        clip_obs: float = 5.0,
        observation_key: NestedKey = "observation",
        goal_key: NestedKey = "desired_goal",
        action_key: NestedKey = "action",
        mask_key: NestedKey = ("collector", "mask"),
        seed: int | None = None,
        device: torch.device | str | None = None,
    ) -> None:
        if not callable(getattr(sampler, "propose", None)) or not isinstance(getattr(sampler, "goal_dim", None), int):
            raise TypeError(f"sampler must be a GoalProposer (propose(n), goal_dim), got {sampler!r}.")
        self.num_candidates = check_count(num_candidates, "num_candidates", minimum=1)
        self.steps = check_count(steps, "steps")
        self.batch_size = check_count(batch_size, "batch_size", minimum=1)
        self.transitions = RingBuffer(buffer_size)
        super().__init__(sampler.goal_dim, seed=seed, device=device)
        self.sampler = sampler
        self.ensemble = ValueEnsemble(
            obs_dim,
            sampler.goal_dim,
            action_dim,
            size=ensemble_size,
            hidden=hidden,
            activation=activation,
            lr=lr,
            gamma=gamma,
            polyak=polyak,
            value_range=value_range,
            clip_obs=clip_obs,
            seed=self.seed,
        )
        self.observation_key = unravel_key(observation_key)
        self.goal_key = unravel_key(goal_key)
        self.action_key = unravel_key(action_key)
        self.mask_key = unravel_key(mask_key)
        self.last_loss: float | None = None

    @property
    def reset_keys(self) -> tuple[NestedKey, ...]:
        """The start state: ``(observation_key,)``."""
        return (self.observation_key,)

    # -- observing ------------------------------------------------------------------------------------------------
    def _transitions(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        who = f"{type(self).__name__}.observe"
        if not isinstance(batch, TensorDictBase):
            raise TypeError(f"batch must be a TensorDictBase, got {type(batch).__name__}.")
        n = batch.numel()
        obs, action = self.ensemble.obs_dim, self.ensemble.action_dim
        entries = {  # name: (key, values per row)
            "observation": (self.observation_key, obs),
            "action": (self.action_key, action),
            "desired_goal": (self.goal_key, self.goal_dim),
            "reward": (("next", "reward"), 1),
            "next_observation": (unravel_key(("next", self.observation_key)), obs),
        }
        sizes = {name: size for name, (_, size) in entries.items()}
        out = {}
        for name, (key, _) in entries.items():
            value = batch.get(key, None)
            if value is None:
                raise KeyError(f"{who}: the batch has no {key!r} entry.")
            if value.numel() != n * sizes[name]:
                raise ValueError(
                    f"{who}: batch[{key!r}] must hold {sizes[name]} values per row, got shape {tuple(value.shape)}."
                )
            value = value.detach().reshape(n, sizes[name]).cpu().float()
            if not bool(torch.isfinite(value).all()):
                raise ValueError(f"{who}: batch[{key!r}] must be finite.")
            out[name] = value
        out["reward"] = out["reward"][:, 0]
        terminated = batch.get(("next", "terminated"), None)
        out["terminated"] = (
            torch.zeros(n, dtype=torch.bool) if terminated is None else terminated.reshape(n).cpu().bool()
        )
        keep = collector_mask(batch, n, mask_key=self.mask_key)
        return out if keep is None else {name: value[keep] for name, value in out.items()}

    def observe(self, batch: TensorDictBase) -> ObserveRecord:
        """Store the batch's transitions and train the ensemble (see the class docstring).

        Raises:
            KeyError: naming the entry, if one is missing.
            ValueError: if an entry is mis-shaped or not finite.
            RuntimeError: without an attached ``policy_fn`` (when there is something to train on).
        """
        rows = self._transitions(batch)
        if rows["reward"].shape[0] == 0:
            return ObserveRecord()
        self.transitions.extend(rows)
        self.ensemble.update_normalizers(rows["observation"], rows["desired_goal"])
        losses = [self._train_step() for _ in range(self.steps)]
        if losses:
            self.ensemble.update_targets()
            self.last_loss = sum(losses) / len(losses)
        logger.debug(
            "%s.observe: %d transitions (%d kept), %d TD steps, loss %s.",
            type(self).__name__,
            rows["reward"].shape[0],
            len(self.transitions),
            len(losses),
            self.last_loss,
        )
        return ObserveRecord()

    def _train_step(self) -> float:
        size, b = self.ensemble.size, self.batch_size
        batch = self.transitions.sample((size, b), generator=self.generator)
        policy_fn = self.agent_fn("policy_fn")
        next_action = self._actions(
            policy_fn, batch["next_observation"].reshape(size * b, -1), batch["desired_goal"].reshape(size * b, -1)
        )
        return self.ensemble.train_step(batch, next_action.reshape(size, b, -1))

    def _actions(self, policy_fn: Any, observation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        actions = policy_fn(observation, goal)
        n, a = observation.shape[0], self.ensemble.action_dim
        if not isinstance(actions, torch.Tensor) or actions.numel() != n * a:
            got = tuple(actions.shape) if isinstance(actions, torch.Tensor) else type(actions).__name__
            raise RuntimeError(f"policy_fn(observation [{n}, ...], goal [{n}, {self.goal_dim}]) returned {got}.")
        actions = actions.detach().reshape(n, a).cpu().float()
        if not bool(torch.isfinite(actions).all()):
            raise RuntimeError("policy_fn returned NaN or infinite actions.")
        return actions

    # -- proposing ------------------------------------------------------------------------------------------------
    def _propose(self, n: int) -> torch.Tensor:
        raise RuntimeError(
            f"{type(self).__name__} chooses goals for the start states of the envs being reset: call "
            "propose_at_reset(reset_data) with their reset output (ResetGoal does), not propose(n)."
        )

    def disagreement(self, observation: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """Every member's value of ``goals`` ``[k, m, goal_dim]`` from the start states ``observation`` ``[k, ...]``.

        Returns:
            ``[ensemble_size, k, m]`` values (their standard deviation over the first dimension is the disagreement).
        """
        k, m = goals.shape[:2]
        states = observation.detach().reshape(k, -1).cpu().float().repeat_interleave(m, 0)
        flat_goals = goals.reshape(k * m, self.goal_dim)
        actions = self._actions(self.agent_fn("policy_fn"), states, flat_goals)
        return self.ensemble.values(states, flat_goals, actions).reshape(self.ensemble.size, k, m)

    def _propose_at_reset(self, reset_data: TensorDictBase) -> torch.Tensor:
        k = reset_data.batch_size[0]
        candidates = self.sampler.propose(k * self.num_candidates).cpu().reshape(k, self.num_candidates, -1)
        values = self.disagreement(reset_data.get(self.observation_key), candidates)
        choice = disagreement_choice(values, generator=self.generator)
        return candidates[torch.arange(k), choice]

    # -- checkpointing and devices --------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        sampler_state = getattr(self.sampler, "state_dict", None)
        state.update(
            sampler=sampler_state() if callable(sampler_state) else None,
            ensemble=self.ensemble.state_dict(),
            transitions=self.transitions.state_dict(),
            last_loss=self.last_loss,
        )
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        if not isinstance(state_dict, dict) or not {"ensemble", "transitions"} <= set(state_dict):
            raise ValueError(
                f"{type(self).__name__}.load_state_dict expects a dict with 'ensemble' and 'transitions' (a "
                f"state_dict()), got {type(state_dict).__name__}."
            )
        super().load_state_dict(state_dict)
        self.ensemble.load_state_dict(state_dict["ensemble"])
        self.transitions.load_state_dict(state_dict["transitions"])
        if state_dict.get("sampler") is not None and callable(getattr(self.sampler, "load_state_dict", None)):
            self.sampler.load_state_dict(state_dict["sampler"])
        self.last_loss = state_dict.get("last_loss")

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(sampler={self.sampler!r}, ensemble_size={self.ensemble.size}, "
            f"num_candidates={self.num_candidates}, transitions={len(self.transitions)}, device={self.device})"
        )
