"""The reset-time goal transform: a goal proposer chooses every episode's desired goal."""

from __future__ import annotations

import logging
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey, unravel_key
from torchrl.data import Categorical, Composite, TensorSpec
from torchrl.envs import Compose, DTypeCastTransform, GymWrapper, Transform

from dcg._compat import reset_mask, transform_holder
from dcg.proposers.proposer import GoalProposer

__all__ = ["ResetGoal"]

logger = logging.getLogger(__name__)

RewardFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


class ResetGoal(Transform):
    """Sets the desired goal of every episode from a :class:`~dcg.proposers.GoalProposer`, at every (partial) reset.

    Modelled on TorchRL's :class:`~torchrl.envs.transforms.TargetReturn`. At each reset the transform asks the
    proposer for exactly as many goals as envs are being reset (the ``reset_key`` mask of collectors,
    :class:`~torchrl.envs.SerialEnv` and :class:`~torchrl.envs.ParallelEnv` selects them) and writes them into the
    reset output's goal entry; the other envs keep their goal. The proposer is asked
    ``proposer.propose_at_reset(rows)``, ``rows`` being the reset output of the ``k`` envs being reset, flattened to
    ``[k]`` and holding the entries the proposer names in ``proposer.reset_keys`` (e.g. ``"observation"``: their
    start states); for a proposer without reset keys (or without that method) this is ``proposer.propose(k)``.
    During steps it copies the step input's goal into the ``"next"`` tensordict, so the goal stays constant within an
    episode and the transform holds no per-env state (it works on top of batched envs). Like ``TargetReturn`` it
    only acts inside an env: called on data (a replay buffer's sample, a module's input) it raises, as there is no
    reset to propose goals at.

    Keys: :attr:`in_keys` are the goal entry (read from the step input) and, with ``reward_fn``, the achieved-goal
    entry (read from ``"next"``); :attr:`out_keys` are the goal entry and, with ``reward_fn``, the reward and
    success entries.

    How the base env learns the goal:

    - dcg's grid envs, :class:`dcg.envs.GoalEnvBatch` (and any env declaring the goal in its ``state_spec``) read it
      from the step input, also inside :class:`~torchrl.envs.SerialEnv` / :class:`~torchrl.envs.ParallelEnv`: the
      env, not the transform, tells its simulations;
    - a local, non-vectorised :class:`~torchrl.envs.GymEnv` / :class:`~torchrl.envs.GymWrapper` base env cannot read
      the goal from its step input, so the transform sets ``env.unwrapped.goal`` (as numpy) at reset, through
      TorchRL's attribute forwarding to the wrapped gymnasium env: a gymnasium GoalEnv that computes its reward from
      ``self.goal`` (gymnasium-robotics Hand and Fetch envs) then rewards the injected goal;
    - otherwise (e.g. ``ParallelEnv(GymEnv)``) pass ``reward_fn``: the reward and success are then recomputed from
      ``("next", achieved_goal_key)`` and the goal at every step, which is right whatever the worker envs think.

    Order and observing: put ResetGoal before every transform that reads the goal (``Compose(ResetGoal(...),
    CatTensors([...,"desired_goal"], ...))``; the other order is refused, since the reader would see the base env's
    own goal at every reset), and show a proposer that learns every collected batch
    (``proposer.observe(data)``, or ``Collector(..., postproc=proposer.as_postproc())``): ResetGoal warns once when
    such a proposer has served ``warn_unobserved_after`` resets without being observed.

    Place the transform on top of a batched env, not inside its workers: a proposer copied into worker processes
    would neither share its RNG nor see :meth:`~dcg.proposers.GoalProposer.observe`.

    Args:
        proposer (GoalProposer): chooses the goals; ``propose_at_reset(rows)`` (or ``propose(k)``) must return a
            finite ``[k, *goal_shape]`` tensor, ``goal_shape`` being the goal spec's shape without the env's batch
            dimensions.

    Keyword Args:
        goal_key (NestedKey): the goal entry, in the parent's observation spec. Default ``"desired_goal"``.
        achieved_goal_key (NestedKey): the achieved-goal entry read by ``reward_fn``. Default ``"achieved_goal"``.
        success_key (NestedKey): the success entry written when ``reward_fn`` is given (added to the observation spec,
            as a bool ``[*batch, 1]``, if the env has none). Default ``"success"``.
        reward_key (NestedKey): the reward entry written when ``reward_fn`` is given. Default ``"reward"``.
        reward_fn (callable, optional): a :class:`dcg.reward.GoalReward` or any ``reward_fn(achieved, desired) ->
            reward [..., 1]``. Success is ``reward_fn.success(achieved, desired)`` when it has that method, else
            ``reward >= 0`` (the sparse ``0`` on success / ``-1`` otherwise convention). Default ``None``: the env's
            own reward and success are kept; note that the *reset* output's success entry is then the env's, computed
            for the goal it sampled itself (step outputs are right for envs that read the goal). Pass the env's own
            reward (e.g. ``ResetGoal(proposer, reward_fn=CrossGrid().reward_fn)``) to have it right as well.
        warn_unobserved_after (int, optional): warn once when a proposer that learns from data
            (:attr:`~dcg.proposers.GoalProposer.learns_from_data`) has chosen the goals of this many resets without
            a single :meth:`~dcg.proposers.GoalProposer.observe`. Default ``20``; ``None``: never.
        reset_key (NestedKey, optional): the partial-reset entry. Default: the parent env's only reset key, or
            ``"_reset"`` among several (an error otherwise), and ``"_reset"`` without a parent.

    Examples:
        >>> import torch
        >>> from torchrl.envs import TransformedEnv
        >>> from dcg.envs import CrossGrid
        >>> from dcg.proposers import UniformGoalProposer
        >>> from dcg.transforms import ResetGoal
        >>> env = TransformedEnv(CrossGrid(batch_size=4), ResetGoal(UniformGoalProposer(-1, 1, goal_dim=2, seed=0)))
        >>> env.transform.in_keys, env.transform.out_keys
        (['desired_goal'], ['desired_goal'])
        >>> rollout = env.rollout(5)
        >>> rollout.shape
        torch.Size([4, 5])
        >>> bool((rollout["desired_goal"] == rollout["desired_goal"][:, :1]).all())  # constant within an episode
        True
        >>> td = env.reset()
        >>> goals = td["desired_goal"].clone()
        >>> td["_reset"] = torch.tensor([[True], [False], [False], [True]])
        >>> td = env.reset(td)  # a partial reset: new goals for envs 0 and 3 only
        >>> (td["desired_goal"] != goals).all(-1).tolist()
        [True, False, False, True]

        Outside an env, on data, there is no reset to act at:

        >>> env.transform(td)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
            ...
        NotImplementedError: ResetGoal only acts at reset inside an env ...
    """

    def __init__(
        self,
        proposer: GoalProposer,
        *,
        goal_key: NestedKey = "desired_goal",
        achieved_goal_key: NestedKey = "achieved_goal",
        success_key: NestedKey = "success",
        reward_key: NestedKey = "reward",
        reward_fn: RewardFn | None = None,
        reset_key: NestedKey | None = None,
        warn_unobserved_after: int | None = 20,
    ) -> None:
        if not callable(getattr(proposer, "propose", None)):
            raise TypeError(f"proposer must be a GoalProposer (with a propose(n) method), got {proposer!r}.")
        if reward_fn is not None and not callable(reward_fn):
            raise TypeError(f"reward_fn must be a callable (achieved, desired) -> reward, got {reward_fn!r}.")
        goal_key, achieved_goal_key = unravel_key(goal_key), unravel_key(achieved_goal_key)
        success_key, reward_key = unravel_key(success_key), unravel_key(reward_key)
        in_keys, out_keys = [goal_key], [goal_key]
        if reward_fn is not None:
            in_keys.append(achieved_goal_key)
            out_keys += [reward_key, success_key]
        super().__init__(in_keys=in_keys, out_keys=out_keys)
        self.proposer = proposer
        self.goal_key = goal_key
        self.achieved_goal_key = achieved_goal_key
        self.success_key = success_key
        self.reward_key = reward_key
        self.reward_fn = reward_fn
        self.reset_key = reset_key
        self.warn_unobserved_after = warn_unobserved_after
        self._resets_served = 0
        self._warned_unobserved = False
        self._order_checked = False

    # -- helpers --------------------------------------------------------------------------------------------------
    @property
    def reset_key(self) -> NestedKey:
        """The partial-reset key: the one given, else the parent env's (``"_reset"`` without a parent)."""
        reset_key = self.__dict__.get("_reset_key", None)
        if reset_key is not None:
            return reset_key
        parent = self.parent
        if parent is None:
            return "_reset"
        reset_keys = parent.reset_keys
        if len(reset_keys) == 1:
            return reset_keys[0]
        if "_reset" in reset_keys:
            return "_reset"
        raise RuntimeError(
            f"{type(self).__name__}: cannot choose among the reset keys {reset_keys} of {parent}; pass reset_key."
        )

    @reset_key.setter
    def reset_key(self, value: NestedKey | None) -> None:
        self._reset_key = None if value is None else unravel_key(value)

    def _goal_shape(self, tensordict: TensorDictBase, goal: torch.Tensor | None) -> tuple[int, ...]:
        parent = self.parent
        if parent is not None and self.goal_key in parent.full_observation_spec.keys(True, True):
            spec = parent.full_observation_spec[self.goal_key]
            return tuple(spec.shape[parent.batch_dims :])
        if goal is not None:
            return tuple(goal.shape[tensordict.batch_dims :])
        return (int(self.proposer.goal_dim),)

    def _ask(self, k: int, rows: Callable[[tuple[NestedKey, ...]], TensorDictBase]) -> tuple[Any, str]:
        """The proposer's goals for ``k`` envs, and the call that gave them (for error messages).

        ``rows(keys)`` builds the reset rows holding ``keys``; it is only called for a proposer with reset keys.
        """
        propose_at_reset = getattr(self.proposer, "propose_at_reset", None)
        keys = tuple(getattr(self.proposer, "reset_keys", ()) or ())
        if callable(propose_at_reset) and keys:
            return propose_at_reset(rows(keys)), f"propose_at_reset(<{k} reset rows>)"
        return self.proposer.propose(k), f"propose({k})"

    def _proposals(
        self,
        k: int,
        goal_shape: tuple[int, ...],
        like: torch.Tensor,
        rows: Callable[[tuple[NestedKey, ...]], TensorDictBase],
    ) -> torch.Tensor:
        goals, call = self._ask(k, rows)
        if not isinstance(goals, torch.Tensor):
            raise TypeError(f"{self.proposer!r}.{call} must return a torch.Tensor, got {type(goals).__name__}.")
        if tuple(goals.shape) != (k, *goal_shape):
            raise ValueError(
                f"{self.proposer!r}.{call} returned shape {tuple(goals.shape)}, but the goal spec of "
                f"{self.goal_key!r} needs ({k}, {', '.join(map(str, goal_shape))})."
            )
        if goals.dtype == torch.bool or (goals.dtype.is_floating_point and not bool(torch.isfinite(goals).all())):
            raise ValueError(f"{self.proposer!r}.{call} returned non-finite or boolean goals: {goals}.")
        return goals.to(device=like.device, dtype=like.dtype)

    def _success(self, achieved: torch.Tensor, goal: torch.Tensor, reward: torch.Tensor | None = None) -> torch.Tensor:
        success_fn = getattr(self.reward_fn, "success", None)
        if callable(success_fn):
            return success_fn(achieved, goal).reshape(goal.shape[:-1])
        if reward is None:
            reward = self.reward_fn(achieved, goal)
        return (reward >= 0).reshape(goal.shape[:-1])

    @staticmethod
    def _like(value: torch.Tensor, reference: torch.Tensor | None, shape: tuple[int, ...]) -> torch.Tensor:
        if reference is not None:
            return value.reshape(reference.shape).to(device=reference.device, dtype=reference.dtype)
        return value.reshape(shape)

    def _local_gym_env(self) -> Any | None:
        """The unwrapped gymnasium env of a local, non-vectorised ``GymEnv`` / ``GymWrapper`` base env, else ``None``.

        ``base_env.unwrapped`` is TorchRL's documented forwarding of attributes to the wrapped env (``_EnvWrapper``:
        ``env.custom_attribute`` is ``env._env.custom_attribute``), so no private attribute is read. Such an env
        cannot be told the goal through its step input (TorchRL's ``GymWrapper`` steps the gymnasium env with the
        action only), which is why the transform, and not the env, sets it.
        """
        parent = self.parent
        if parent is None:
            return None
        base_env = parent.base_env
        if isinstance(base_env, GymWrapper) and base_env.batch_size == torch.Size([]):
            return base_env.unwrapped
        return None

    def _tell_gym_env(self, goal: torch.Tensor) -> None:
        """Set the goal of a local gymnasium base env (:meth:`_local_gym_env`) to ``goal``, in its own dtype."""
        unwrapped = self._local_gym_env()
        if unwrapped is None:
            return
        value = goal.detach().cpu().numpy()
        current = getattr(unwrapped, "goal", None)
        if current is not None:
            current = np.asarray(current)
            value = value.astype(current.dtype, copy=False).reshape(current.shape)
        unwrapped.goal = value.copy()

    # -- wiring checks --------------------------------------------------------------------------------------------
    def _check_order(self) -> None:
        """Refuse a transform that reads the goal and runs before this one in the same ``Compose``: at every reset
        it would see the base env's own goal, not the proposer's. A dtype cast (``DoubleToFloat``: a gymnasium
        env's float64 goal) is allowed: this transform writes its goals in the dtype it finds, so the cast changes
        nothing of them."""
        holder = transform_holder(self)
        if not isinstance(holder, Compose):
            return
        for transform in holder.transforms:
            if transform is self:
                return
            if isinstance(transform, DTypeCastTransform):
                continue
            reads = [unravel_key(k) for k in (getattr(transform, "in_keys", None) or [])]
            if self.goal_key in reads:
                name = type(transform).__name__
                raise ValueError(
                    f"{name} reads {self.goal_key!r} but runs before ResetGoal in the same env: at every reset it "
                    "would see the base env's own goal, not the proposer's, and every episode's first input would be "
                    f"made from the wrong goal. Put ResetGoal first: Compose(ResetGoal(...), {name}(...))."
                )

    def set_container(self, container: Any) -> None:
        super().set_container(container)
        self._check_order()

    def _warn_if_never_observed(self) -> None:
        proposer = self.proposer
        after = self.warn_unobserved_after
        if self._warned_unobserved or after is None or self._resets_served < after:
            return
        if not getattr(proposer, "learns_from_data", False) or getattr(proposer, "observed_batches", 1) > 0:
            return
        self._warned_unobserved = True
        warnings.warn(
            f"ResetGoal: {type(proposer).__name__} has chosen the goals of {self._resets_served} resets but was never "
            "observed. It learns from collected data (observe(batch)); without it, it keeps proposing what it "
            "proposes before any data (Directed HER: only targets). Call proposer.observe(data) on every collected "
            "batch, or build the collector with postproc=proposer.as_postproc() (flatten=True when the collector "
            "writes into a replay_buffer). warn_unobserved_after=None silences this.",
            UserWarning,
            stacklevel=2,
        )

    # -- reset ----------------------------------------------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        if not self._order_checked:  # transforms inserted after the Compose was built
            self._check_order()
            self._order_checked = True
        batch_size = tensordict_reset.batch_size
        mask = reset_mask(self.reset_key, tensordict).reshape(batch_size).to(tensordict_reset.device)
        k = int(mask.sum())
        if k == 0:
            return tensordict_reset
        # the goal of the envs not reset: the reset input's when it carries one, else the env's
        goal = tensordict.get(self.goal_key, None)
        if goal is None or goal.shape[: len(batch_size)] != batch_size:
            goal = tensordict_reset.get(self.goal_key, None)
        goal_shape = self._goal_shape(tensordict_reset, goal)
        if goal is None:
            spec = self.parent.full_observation_spec[self.goal_key] if self.parent is not None else None
            dtype = spec.dtype if spec is not None else torch.get_default_dtype()
            goal = torch.zeros(*batch_size, *goal_shape, dtype=dtype, device=tensordict_reset.device)
        flat_mask = mask.reshape(-1)
        flat_goal = goal.reshape(-1, *goal_shape).clone()

        def rows(keys: tuple[NestedKey, ...]) -> TensorDictBase:  # the reset output of the envs being reset
            return tensordict_reset.select(*keys, strict=False).reshape(-1)[flat_mask]

        flat_goal[flat_mask] = self._proposals(k, goal_shape, flat_goal, rows)
        self._resets_served += 1
        self._warn_if_never_observed()
        goal = flat_goal.reshape(*batch_size, *goal_shape)
        tensordict_reset.set(self.goal_key, goal)
        logger.debug("%s: %d of %d envs reset, new goals proposed.", type(self).__name__, k, flat_mask.numel())

        if self.reward_fn is not None:
            achieved = tensordict_reset.get(self.achieved_goal_key, None)
            if achieved is not None:
                old = tensordict_reset.get(self.success_key, None)
                success = self._like(self._success(achieved, goal), old, (*batch_size, 1))
                if old is not None:
                    success = torch.where(
                        mask.reshape(*batch_size, *([1] * (old.ndim - len(batch_size)))), success, old
                    )
                tensordict_reset.set(self.success_key, success)
        self._tell_gym_env(goal)
        return tensordict_reset

    def _reset_on_native_autoreset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        return self._reset(tensordict, tensordict_reset)

    # -- step -----------------------------------------------------------------------------------------------------
    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        goal = tensordict.get(self.goal_key, None)
        if goal is None:
            if self.missing_tolerance:
                return next_tensordict
            raise KeyError(
                f"{type(self).__name__}: the step input has no {self.goal_key!r} entry; step with the tensordict "
                "returned by reset() (or step_mdp of the previous step)."
            )
        goal = goal.clone()
        next_tensordict.set(self.goal_key, goal)
        if self.reward_fn is not None:
            achieved = next_tensordict.get(self.achieved_goal_key, None)
            if achieved is None:
                raise KeyError(f"{type(self).__name__}: reward_fn needs ('next', {self.achieved_goal_key!r}).")
            shape = (*next_tensordict.batch_size, 1)
            raw = self.reward_fn(achieved, goal)
            next_tensordict.set(self.reward_key, self._like(raw, next_tensordict.get(self.reward_key, None), shape))
            success = self._success(achieved, goal, raw)
            next_tensordict.set(
                self.success_key, self._like(success, next_tensordict.get(self.success_key, None), shape)
            )
        return next_tensordict

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Raises: the transform only acts at the resets of an env (as TorchRL's ``TargetReturn``).

        Raises:
            NotImplementedError: always; put the transform in a ``TransformedEnv``, not in a replay buffer or a
                module (the goals of stored data are already in it).
        """
        name = type(self).__name__
        raise NotImplementedError(
            f"{name} only acts at reset inside an env (TransformedEnv(env, {name}(...))): it proposes the goals of "
            "new episodes and cannot be called on data (a replay buffer's sample, a module's input), whose goals are "
            "already set."
        )

    # -- specs ----------------------------------------------------------------------------------------------------
    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        if self.goal_key not in observation_spec.keys(True, True):
            raise KeyError(
                f"{type(self).__name__}: the goal key {self.goal_key!r} is not in the observation spec of the env "
                f"(keys: {list(observation_spec.keys(True, True))})."
            )
        if self.reward_fn is not None and self.success_key not in observation_spec.keys(True, True):
            observation_spec[self.success_key] = Categorical(
                2, shape=(*observation_spec.shape, 1), dtype=torch.bool, device=observation_spec.device
            )
        return observation_spec

    def transform_input_spec(self, input_spec: TensorSpec) -> TensorSpec:
        # the goal is an input of step (it is carried from the step input), so declare it as state if the env does not
        state_spec = input_spec["full_state_spec"] if "full_state_spec" in input_spec.keys() else None
        if state_spec is None:
            state_spec = Composite(shape=input_spec.shape, device=input_spec.device)
        if self.goal_key not in state_spec.keys(True, True) and self.parent is not None:
            observation_spec = self.parent.full_observation_spec
            if self.goal_key in observation_spec.keys(True, True):
                state_spec[self.goal_key] = observation_spec[self.goal_key].clone()
                input_spec["full_state_spec"] = state_spec
        return input_spec

    # -- checkpointing --------------------------------------------------------------------------------------------
    def get_extra_state(self) -> dict[str, Any]:
        """The proposer's :meth:`~dcg.proposers.GoalProposer.state_dict`, saved with the env's ``state_dict``."""
        state_dict = getattr(self.proposer, "state_dict", None)
        return {"proposer": state_dict() if callable(state_dict) else None}

    def set_extra_state(self, state: dict[str, Any]) -> None:
        proposer_state = state.get("proposer") if isinstance(state, dict) else None
        if proposer_state is not None and callable(getattr(self.proposer, "load_state_dict", None)):
            self.proposer.load_state_dict(proposer_state)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(proposer={self.proposer!r}, goal_key={self.goal_key!r}, "
            f"reward_fn={self.reward_fn!r})"
        )
