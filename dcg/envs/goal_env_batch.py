"""``k`` copies of one gymnasium GoalEnv as one batched TorchRL env, stepped in one process.

:class:`GoalEnvBatch` is dcg's replacement of ``SerialEnv(k, lambda: TransformedEnv(GymEnv(id), DoubleToFloat()))``
for gymnasium-robotics-style goal envs (the Shadow Hand envs of :mod:`dcg.envs.hand`, Fetch, PointMaze, AntMaze, dcg's
grid ids). Two things differ from TorchRL's :class:`~torchrl.envs.GymEnv`:

* speed: the ``k`` simulations are stepped in a plain Python loop inside one ``_step`` and the outputs are written
  into numpy arrays (one ``torch.from_numpy`` per entry), so TorchRL's per-step cost (tensordict bookkeeping,
  transforms, collector) is paid once per batch of ``k`` env steps instead of once per env step. For
  gymnasium-robotics' and dcg's MuJoCo envs the reward and success are computed once for the batch rather than once
  per env (see ``_step_robot_envs``). For the throughput against raw ``gymnasium.make`` and against a ``SerialEnv``
  of ``GymEnv`` (``benchmarks/hand_throughput.py``) see ``docs/benchmarks.md``, section "Shadow Hand stepping";
* the goal: ``desired_goal`` is declared in the *state spec* and read from the step input, and each simulation's
  ``unwrapped.goal`` is set from it before it steps (as gymnasium-robotics envs reward and render ``self.goal``). So a
  :class:`dcg.transforms.ResetGoal` on top of a :class:`GoalEnvBatch`, or of a ``ParallelEnv`` / ``SerialEnv`` of
  them, makes the simulations reward, report and render the injected goal, as dcg's grid envs do. (``GymEnv`` in a
  ``ParallelEnv`` cannot be told the goal: its workers reward their own.)
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, TensorSpec, Unbounded
from torchrl.envs import EnvBase

from dcg._compat import robot_is_success, robot_simulate_step, tensordict_unchecked
from dcg.envs.registry import ensure_registered
from dcg.reward import sparse_reward_values

try:  # optional (dcg[robotics]): the batched reward of gymnasium-robotics' MuJoCo envs
    from gymnasium_robotics.envs.robot_env import MujocoRobotEnv
except ImportError:  # pragma: no cover - exercised only without the robotics extra
    MujocoRobotEnv = None

__all__ = ["GoalEnvBatch", "GOAL_KEYS"]

logger = logging.getLogger(__name__)

_CPU = torch.device("cpu")

GOAL_KEYS: tuple[str, str, str] = ("observation", "achieved_goal", "desired_goal")
"""The entries of a GoalEnv's dict observation that :class:`GoalEnvBatch` requires."""


def _check_num_envs(num_envs: Any) -> int:
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}.")
    return int(num_envs)


def _numpy_dtype(space: spaces.Box) -> np.dtype:
    """float32 for floating spaces (float64 goals become float32, as ``DoubleToFloat`` would), else the space's."""
    return np.dtype(np.float32) if np.issubdtype(space.dtype, np.floating) else np.dtype(space.dtype)


def _as_numpy(tensor: torch.Tensor) -> np.ndarray:
    """The tensor as a numpy array, without copy for a CPU tensor (``detach().cpu()`` only where needed)."""
    try:
        return tensor.numpy()
    except (RuntimeError, TypeError):  # requires grad, or not on the CPU
        return tensor.detach().cpu().numpy()


def _batched_robot_envs(sims: Sequence[gymnasium.Env]) -> bool:
    """Whether ``sims`` are unwrapped gymnasium-robotics / dcg MuJoCo envs with upstream's ``step``, all alike.

    All alike: one class, one action space. For those, :class:`GoalEnvBatch` runs ``step``'s simulation part per
    env and its reward, success, ``terminated`` and ``truncated`` once for the batch: their ``compute_reward`` and
    ``_is_success`` are vectorised (upstream's and dcg's hand envs'; an env class from elsewhere, whose
    ``_is_success`` may not be, takes the per-env ``step``), and ``compute_terminated`` / ``compute_truncated``,
    when not overridden, are upstream's ``False``.
    """
    if MujocoRobotEnv is None or not sims:
        return False
    cls = type(sims[0])
    return (
        all(type(sim) is cls and sim is sim.unwrapped and sim.action_space == sims[0].action_space for sim in sims)
        and issubclass(cls, MujocoRobotEnv)
        and cls.__module__.startswith(("gymnasium_robotics.", "dcg."))
        and cls.step is MujocoRobotEnv.step
        and cls.compute_terminated is MujocoRobotEnv.compute_terminated
        and cls.compute_truncated is MujocoRobotEnv.compute_truncated
        and all(getattr(sim, "render_mode", None) != "human" for sim in sims)
    )


def _box_spec(space: spaces.Space, k: int, name: str, device: torch.device) -> TensorSpec:
    """A ``[k, *shape]`` spec of a Box: ``Bounded`` where every bound is finite, else ``Unbounded``."""
    if not isinstance(space, spaces.Box):
        raise TypeError(f"{name} must be a gymnasium Box space, got {space!r}.")
    dtype = torch.from_numpy(np.zeros(0, dtype=_numpy_dtype(space))).dtype
    shape = (k, *space.shape)
    low, high = np.broadcast_to(space.low, space.shape), np.broadcast_to(space.high, space.shape)
    if np.isfinite(low).all() and np.isfinite(high).all():
        as_tensor = lambda x: torch.from_numpy(np.array(x, dtype=_numpy_dtype(space))).expand(shape).clone()
        return Bounded(low=as_tensor(low), high=as_tensor(high), shape=shape, dtype=dtype, device=device)
    return Unbounded(shape=shape, dtype=dtype, device=device)


class GoalEnvBatch(EnvBase):
    """``num_envs`` instances of one gymnasium GoalEnv in one process, as a TorchRL env of batch size ``[num_envs]``.

    Each simulation is a gymnasium env with a dict observation (``observation``, ``achieved_goal``,
    ``desired_goal``, all :class:`~gymnasium.spaces.Box`), a ``goal`` attribute on its unwrapped env that its
    ``step`` rewards against (the gymnasium-robotics convention) and a ``compute_reward``. ``_step`` loops over the
    simulations, collecting what they return; each output entry is then made in one numpy array (``np.array`` of
    the ``k`` rows, cast to float32 for floating entries) and handed to torch with one ``torch.from_numpy``; the
    tensordict is built without re-validation, as TorchRL's ``GymLikeEnv`` builds its own. Every step allocates new
    arrays, so outputs never alias each other.

    Entries (batch ``[k]``): every Box of the observation dict (float32 ``observation``, ``achieved_goal``,
    ``desired_goal`` and any other), ``success`` ``[k, 1]`` (bool); after a step ``reward`` ``[k, 1]`` (float32, the
    simulation's own), ``done``, ``terminated``, ``truncated`` ``[k, 1]``. ``action`` ``[k, *action_shape]`` from the
    action space (``Bounded`` when the space is). ``success`` is the env's own: ``info["is_success"]``
    (gymnasium-robotics' Fetch and Shadow Hand, dcg's envs), else ``info["success"]`` (PointMaze, AntMaze), else read
    off the reward with the env's sparse convention (``0`` / ``-1`` or ``1`` / ``0``, see
    :func:`dcg.reward.sparse_reward_values`). Where the env reports success *and* its reward is sparse, every step
    checks that the two agree: a reward convention that contradicts the env's success raises a ``RuntimeError``
    rather than being learnt from silently.

    The goal: ``desired_goal`` is also in the state spec and read from the step input; a simulation whose goal in the
    input differs from the one it reported last gets ``unwrapped.goal`` set to it (cast to the dtype of its
    ``desired_goal`` space) before it steps, so its reward, ``success``, reported ``desired_goal`` and rendering are
    for that goal. This is how :class:`dcg.transforms.ResetGoal` (which writes the goal into the reset output) gets
    through, alone, in a :class:`~torchrl.envs.Compose` or on top of a ``SerialEnv`` / ``ParallelEnv`` of
    ``GoalEnvBatch``. Between a reset and the first step a simulation still holds the goal it drew itself (the
    reset output's ``success`` is for that goal; pass ``ResetGoal(..., reward_fn=dcg.reward.GoalEnvReward(...))``
    where the reset-time success matters). ``goal`` is where every gymnasium-robotics GoalEnv keeps its desired goal
    (Fetch and the Shadow Hand from construction, PointMaze and AntMaze from their first reset, which draws it); for
    the Maze envs the goal's marker is moved too (their ``update_target_site_pos``). An env without a ``goal``
    attribute runs with its own goals only: telling it another one raises a ``TypeError``. Without a goal transform
    on top, the simulations keep the goals they draw themselves at reset (standard HER: nothing is overridden).

    Episodes: ``terminated`` is the simulation's own; ``truncated`` is the simulation's own or-ed with the time limit
    ``horizon`` that :class:`GoalEnvBatch` counts itself. Partial resets through a ``"_reset"`` mask reset only the
    masked simulations (the other rows of the reset output repeat their last observation). A simulation is never
    reset behind the caller's back: after its episode ends it keeps stepping until reset (a collector or
    ``step_and_maybe_reset`` resets it). Partial steps (the ``"_step"`` mask of ``EnvBase.step``) step only the masked
    simulations; the others repeat their observation and done flags with reward ``0``.

    Args:
        env (str or callable): a registered gymnasium id, or a factory returning a gymnasium env. An id is built with
            ``gymnasium.make(env, **env_kwargs).unwrapped``: without gymnasium's ``TimeLimit``, ``OrderEnforcing``
            and ``PassiveEnvChecker`` wrappers (the time limit is counted here). A factory's env is used as returned
            (its wrappers, if any, are kept; the goal is set on its ``unwrapped``).
        num_envs (int): the number of simulations ``k >= 1``. Default ``1``.

    Keyword Args:
        env_kwargs (dict, optional): keyword arguments of ``gymnasium.make`` (with an id) or of the factory.
        max_episode_steps (int, optional): the time limit. Default: the id's (or the factory env's spec's)
            ``max_episode_steps``, else the env's own ``horizon`` attribute (dcg's grid ids), else none (only the
            env's own ``truncated``).
        seed (int, optional): calls :meth:`set_seed` (simulation ``i`` is reset with seed ``seed + i`` next).
        device (torch.device or str, optional): where the outputs go. Default CPU (the simulations run on the CPU).

    Attributes:
        sims (list of gymnasium.Env): the simulations (as built); ``unwrapped_sims``: their unwrapped envs.
        horizon (int or None): the time limit, ``max_episode_steps``.

    Examples:
        >>> import torch
        >>> from torchrl.envs import TransformedEnv
        >>> from torchrl.envs.utils import check_env_specs
        >>> from dcg.envs.goal_env_batch import GoalEnvBatch
        >>> from dcg.proposers import FixedGoalProposer
        >>> from dcg.transforms import ResetGoal
        >>> env = GoalEnvBatch("dcg/CrossGrid-v0", 4, seed=0)  # dcg's grid id: always registered by ``import dcg``
        >>> check_env_specs(env)
        >>> env.batch_size, env.horizon, env.observation_spec["observation"].dtype
        (torch.Size([4]), 150, torch.float32)
        >>> goals = torch.tensor([[0.0, 0.05], [0.5, 0.0], [0.0, -0.5], [-0.5, 0.0]])
        >>> env = TransformedEnv(env, ResetGoal(FixedGoalProposer(goals)))
        >>> rollout = env.rollout(150)
        >>> bool((rollout["next", "desired_goal"] == goals[:, None]).all())  # the injected goals are observed ...
        True
        >>> env.base_env.sim_goals().equal(goals)  # ... held by the simulations ...
        True
        >>> rollout["next", "reward"][:, 0, 0].tolist()  # ... and rewarded: env 0 starts 0.05 from its goal
        [0.0, -1.0, -1.0, -1.0]
        >>> bool(rollout["next", "truncated"][:, -1].all())
        True

        A Shadow Hand env (needs ``pip install 'dcg[robotics]'``):

        >>> import pytest
        >>> _ = pytest.importorskip("gymnasium_robotics")
        >>> hand = GoalEnvBatch("dcg/HandReachThumbsUp-v0", 2, seed=0)
        >>> td = hand.rand_step(hand.reset())
        >>> td["next", "observation"].shape, td["next", "desired_goal"].dtype, hand.horizon
        (torch.Size([2, 63]), torch.float32, 50)

        A PointMaze (its goal drawn at reset; its reward ``1`` at the goal, ``0`` otherwise; success its
        ``info["success"]``), told to reach where it starts:

        >>> maze = GoalEnvBatch("PointMaze_UMaze-v3", 2, seed=0)
        >>> td = maze.reset()
        >>> td["desired_goal"] = td["achieved_goal"].clone()
        >>> td["action"] = torch.zeros(2, 2)
        >>> out = maze.step(td)["next"]
        >>> out["reward"].view(-1).tolist(), out["success"].view(-1).tolist(), maze.horizon
        ([1.0, 1.0], [True, True], 300)
    """

    def __init__(
        self,
        env: str | Callable[..., gymnasium.Env],
        num_envs: int = 1,
        *,
        env_kwargs: Mapping[str, Any] | None = None,
        max_episode_steps: int | None = None,
        seed: int | None = None,
        device: torch.device | str | None = None,
    ) -> None:
        k = _check_num_envs(num_envs)
        env_kwargs = dict(env_kwargs or {})
        if isinstance(env, str):
            env_id = env
            ensure_registered(env_id)  # gymnasium-robotics' ids are registered when it is imported
            spec = gymnasium.spec(env_id)
            sims = [gymnasium.make(env_id, disable_env_checker=True, **env_kwargs).unwrapped for _ in range(k)]
        elif callable(env):
            env_id = getattr(env, "__name__", repr(env))
            sims = [env(**env_kwargs) for _ in range(k)]
            spec = getattr(sims[0], "spec", None)
        else:
            raise TypeError(f"env must be a gymnasium id or a callable returning a gymnasium env, got {env!r}.")
        unwrapped = [sim.unwrapped for sim in sims]
        first = unwrapped[0]
        space = sims[0].observation_space
        if not isinstance(space, spaces.Dict) or any(key not in space.spaces for key in GOAL_KEYS):
            raise TypeError(f"{env_id}: a GoalEnv needs a Dict observation space with keys {GOAL_KEYS}, got {space}.")
        horizon = max_episode_steps
        if horizon is None:
            horizon = getattr(spec, "max_episode_steps", None) or getattr(first, "horizon", None)
        if horizon is not None and (isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer))):
            raise ValueError(f"max_episode_steps must be an int >= 1 or None, got {horizon!r}.")
        if horizon is not None and horizon < 1:
            raise ValueError(f"max_episode_steps must be an int >= 1 or None, got {horizon!r}.")

        super().__init__(device=torch.device(device) if device is not None else torch.device("cpu"), batch_size=[k])
        self.env_id = env_id
        self.num_envs = k
        self.sims = sims
        self.unwrapped_sims = unwrapped
        self.horizon: int | None = None if horizon is None else int(horizon)
        self._obs_keys = tuple(space.spaces)
        self._obs_shapes = {key: (k, *space[key].shape) for key in self._obs_keys}
        self._obs_dtypes = {key: _numpy_dtype(space[key]) for key in self._obs_keys}
        self._goal_dtype = np.dtype(space["desired_goal"].dtype)
        self._goal_shape = tuple(space["desired_goal"].shape)
        action_space = sims[0].action_space
        self._action_dtype = np.dtype(action_space.dtype)
        self._make_specs(space, action_space)
        self._batched_robot = _batched_robot_envs(sims)
        try:  # the env's sparse reward values (failure, success), to read success off rewards and check it
            self._sparse: tuple[float, float] | None = sparse_reward_values(first)
        except (TypeError, ValueError):  # a compute_reward that is not vectorised: success from the env's info only
            self._sparse = None
        self._elapsed = np.zeros(k, dtype=np.int64)
        self._pending_seeds: list[int | None] = [None] * k
        self._last: dict[str, np.ndarray] | None = None  # the last observation and success of every sim
        self._held: np.ndarray | None = None  # the goals the sims last reported (a private copy: outputs may be edited)
        self.is_closed = False
        if seed is not None:
            self.set_seed(seed)
        logger.debug("GoalEnvBatch(%s, %d): horizon %s", env_id, k, self.horizon)

    # -- specs ----------------------------------------------------------------------------------------------------
    def _make_specs(self, space: spaces.Dict, action_space: spaces.Space) -> None:
        k, dev = self.num_envs, self.device
        shape = self.batch_size
        observations = {key: _box_spec(space[key], k, f"observation_space[{key!r}]", dev) for key in self._obs_keys}
        self.observation_spec = Composite(
            **observations,
            success=Categorical(2, shape=(k, 1), dtype=torch.bool, device=dev),
            shape=shape,
            device=dev,
        )
        self.state_spec = Composite(desired_goal=observations["desired_goal"].clone(), shape=shape, device=dev)
        self.action_spec = _box_spec(action_space, k, "action_space", dev)
        self.reward_spec = Unbounded(shape=(k, 1), dtype=torch.float32, device=dev)
        self.done_spec = Composite(
            done=Categorical(2, shape=(k, 1), dtype=torch.bool, device=dev),
            terminated=Categorical(2, shape=(k, 1), dtype=torch.bool, device=dev),
            truncated=Categorical(2, shape=(k, 1), dtype=torch.bool, device=dev),
            shape=shape,
            device=dev,
        )

    # -- seeding --------------------------------------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        """Simulation ``i`` is reset with ``seed + i`` at its next reset (as gymnasium's vector envs seed theirs)."""
        if seed is None:
            return
        seed = int(seed)
        if seed < 0:
            raise ValueError(f"seed must be a non-negative int, got {seed}.")
        self._pending_seeds = [seed + i for i in range(self.num_envs)]

    # -- helpers --------------------------------------------------------------------------------------------------
    def _output(self, source: dict[str, np.ndarray]) -> TensorDict:
        """One tensordict of the numpy arrays in ``source`` (one ``torch.from_numpy`` each, no copies)."""
        tensors = {key: torch.from_numpy(value) for key, value in source.items()}
        # TorchRL's own GymLikeEnv builds its outputs the same way: the entries are known to be well-formed
        out = tensordict_unchecked(tensors, self.batch_size, _CPU)
        return out if self.device == _CPU else out.to(self.device)

    def _stack(self, observations: Sequence[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
        """The observation dicts of the ``k`` sims as one ``[k, *shape]`` array per entry (float32 if floating)."""
        dtypes = self._obs_dtypes
        return {key: np.array([obs[key] for obs in observations], dtype=dtypes[key]) for key in self._obs_keys}

    def _set_goals(self, goal: torch.Tensor) -> None:
        """Tell each simulation whose goal in ``goal`` differs from its last reported one its new ``goal``."""
        value = _as_numpy(goal)
        held, k = self._held, self.num_envs
        if held is None:
            changed: Sequence[int] = range(k)
        else:
            differs = value != held
            if not differs.any():  # the common case: every sim already holds its goal
                return
            changed = np.flatnonzero(differs.reshape(k, -1).any(1))
        for i in changed:
            sim = self.unwrapped_sims[i]
            if not hasattr(sim, "goal"):
                raise TypeError(
                    f"{self.env_id}: the unwrapped env has no `goal` attribute to set the desired goal through, so it "
                    "can only run with the goals it draws itself: put no goal transform (ResetGoal) on top of it (in "
                    "recipes/her.py: goals=env)."
                )
            new = value[i].astype(self._goal_dtype)
            current = sim.goal
            if current is not None and np.size(current) == new.size:
                new = new.reshape(np.shape(current))
            sim.goal = new
            move_marker = getattr(sim, "update_target_site_pos", None)  # the Maze envs' goal marker (rendering only)
            if callable(move_marker):
                move_marker()

    def _reward_success(self, reward: Any) -> np.ndarray:
        """Success read off sparse rewards (either convention)."""
        if self._sparse is None:
            raise RuntimeError(
                f"{self.env_id}: the env reports neither info['is_success'] nor info['success'] and its reward is not "
                "sparse, so GoalEnvBatch cannot tell whether a goal was reached."
            )
        failure, success = self._sparse
        reward = np.asarray(reward, dtype=np.float64)
        return reward > (success + failure) / 2 if success > failure else reward < (success + failure) / 2

    def _info_success(self, info: Mapping[str, Any], reward: Any) -> bool:
        """The env's own success: ``info["is_success"]``, else ``info["success"]``, else read off the reward."""
        for key in ("is_success", "success"):
            if key in info:
                return bool(info[key])
        return bool(self._reward_success(reward))

    def _check_success(self, rewards: Any, successes: Any) -> None:
        """Raise if the env's reported success contradicts its sparse reward (a wrong convention somewhere)."""
        if self._sparse is None:
            return
        derived = self._reward_success(rewards).reshape(-1)
        reported = np.asarray(successes, dtype=bool).reshape(-1)
        if (derived != reported).any():
            i = int(np.flatnonzero(derived != reported)[0])
            failure, success = self._sparse
            raise RuntimeError(
                f"{self.env_id}: simulation {i} reports success {bool(reported[i])} with reward "
                f"{np.asarray(rewards, dtype=np.float64).reshape(-1)[i]}, but its compute_reward rewards {success} on "
                f"success and {failure} otherwise: the env's success and reward disagree, so neither can be trusted "
                "as the other (check the env's reward_type and any reward wrapper)."
            )

    def sim_goals(self) -> torch.Tensor:
        """The goal each simulation holds now (its ``unwrapped.goal``), as a float32 tensor ``[k, *goal_shape]``.

        Through a ``SerialEnv`` or ``ParallelEnv`` of :class:`GoalEnvBatch`, ``env.sim_goals()`` returns the list of
        the workers' answers.
        """
        goals = [np.asarray(sim.goal, dtype=np.float32).reshape(self._goal_shape) for sim in self.unwrapped_sims]
        return torch.from_numpy(np.stack(goals))

    # -- reset ----------------------------------------------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        k, last = self.num_envs, self._last
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is None or last is None:
            indices = np.arange(k)
        else:
            indices = np.flatnonzero(mask.reshape(k).cpu().numpy())
        observations, successes = [], []
        for i in indices:
            seed, self._pending_seeds[i] = self._pending_seeds[i], None
            obs, info = self.sims[i].reset(seed=seed)
            if "is_success" in info or "success" in info:
                success = self._info_success(info, None)
            else:
                reward = self.unwrapped_sims[i].compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
                success = bool(self._reward_success(reward))
            observations.append(obs)
            successes.append(success)
        self._elapsed[indices] = 0
        fresh = self._stack(observations)
        if last is None:  # the first reset: all the sims
            source = fresh
            source["success"] = np.array(successes, dtype=bool).reshape(k, 1)
        else:  # the other rows repeat the sims' last observation (TorchRL keeps the input's rows there anyway)
            source = {key: value.copy() for key, value in last.items()}
            if len(observations):
                for key, value in fresh.items():
                    source[key][indices] = value
                source["success"][indices, 0] = successes
        self._last, self._held = source, source["desired_goal"].copy()
        source = dict(source)
        source["done"] = np.zeros((k, 1), dtype=bool)
        source["terminated"] = np.zeros((k, 1), dtype=bool)
        source["truncated"] = np.zeros((k, 1), dtype=bool)
        return self._output(source)

    # -- step -----------------------------------------------------------------------------------------------------
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self._last is None:
            raise RuntimeError("GoalEnvBatch: call reset() before step().")
        goal = tensordict.get("desired_goal", None)
        if goal is not None:
            self._set_goals(goal)
        actions = _as_numpy(tensordict.get("action"))
        if actions.dtype != self._action_dtype:
            actions = actions.astype(self._action_dtype)
        partial_steps = tensordict.get("_step", None)  # set by EnvBase.step when only some envs step
        if partial_steps is not None:
            return self._partial_step(tensordict, actions, partial_steps.reshape(self.num_envs).cpu().numpy())
        k = self.num_envs
        if self._batched_robot:
            source, rewards, successes, term, trunc = self._step_robot_envs(actions)
        else:
            source, rewards, successes, term, trunc = self._step_each(actions)
        self._elapsed += 1
        self._check_success(rewards, successes)
        source["success"] = np.asarray(successes, dtype=bool).reshape(k, 1)
        self._last, self._held = source, source["desired_goal"].copy()
        source = dict(source)
        term = np.asarray(term, dtype=bool).reshape(k, 1)
        trunc = np.array(trunc, dtype=bool).reshape(k, 1)
        if self.horizon is not None:
            trunc[:, 0] |= self._elapsed >= self.horizon
        source["reward"] = np.asarray(rewards, dtype=np.float32).reshape(k, 1)
        source["done"] = term | trunc
        source["terminated"] = term
        source["truncated"] = trunc
        return self._output(source)

    def _step_each(self, actions: np.ndarray) -> tuple:
        """Every simulation's own ``step``: stacked observations, rewards, successes, terminated, truncated."""
        observations, rewards, terminated, truncated, successes = [], [], [], [], []
        for sim, action in zip(self.sims, actions, strict=True):
            obs, reward, term, trunc, info = sim.step(action)
            observations.append(obs)
            rewards.append(reward)
            terminated.append(term)
            truncated.append(trunc)
            successes.append(self._info_success(info, reward))
        return self._stack(observations), rewards, successes, terminated, truncated

    def _step_robot_envs(self, actions: np.ndarray) -> tuple:
        """``MujocoRobotEnv.step`` with its reward and success computed once for the batch (same results).

        Upstream's ``step`` per simulation: clip the action (here all ``k`` at once), then its simulation part
        (:func:`dcg._compat.robot_simulate_step`: ``_set_action``, ``_mujoco_step``, ``_step_callback``,
        ``_get_obs``); then ``_is_success`` and ``compute_reward`` of the achieved goal against ``self.goal`` (which
        the observation's ``desired_goal`` copies), here on the float64 ``[k, goal]`` stacks in one call each (see
        ``docs/benchmarks.md``, section "Shadow Hand stepping", for what that saves).
        """
        space = self.sims[0].action_space  # one class, one id: one action space
        clipped = np.clip(actions, space.low, space.high)
        observations = [robot_simulate_step(sim, action) for sim, action in zip(self.sims, clipped, strict=True)]
        achieved = np.array([obs["achieved_goal"] for obs in observations])
        desired = np.array([obs["desired_goal"] for obs in observations])
        first = self.unwrapped_sims[0]
        successes = np.asarray(robot_is_success(first, achieved, desired))
        rewards = np.asarray(first.compute_reward(achieved, desired, {"is_success": successes}))
        k = self.num_envs
        source = {
            key: np.array([obs[key] for obs in observations], dtype=self._obs_dtypes[key])
            for key in self._obs_keys
            if key not in ("achieved_goal", "desired_goal")
        }
        source["achieved_goal"] = achieved.astype(self._obs_dtypes["achieved_goal"])
        source["desired_goal"] = desired.astype(self._obs_dtypes["desired_goal"])
        source = {key: source[key] for key in self._obs_keys}  # the observation space's order
        # upstream's compute_terminated / compute_truncated: always False
        return source, rewards, successes, np.zeros(k, dtype=bool), np.zeros(k, dtype=bool)

    def _partial_step(self, tensordict: TensorDictBase, actions: np.ndarray, active: np.ndarray) -> TensorDictBase:
        """Step the ``active`` sims only; the others repeat their observation and done flags, with reward 0.

        This is what :meth:`torchrl.envs.EnvBase.step` itself returns when a partial step steps none of the envs.
        """
        k, last = self.num_envs, self._last
        source = {key: value.copy() for key, value in last.items()}
        reward = np.zeros((k, 1), dtype=np.float32)
        flags = {}
        for key in ("terminated", "truncated"):
            value = tensordict.get(key, None)
            flags[key] = np.zeros((k, 1), dtype=bool) if value is None else value.reshape(k, 1).cpu().numpy().copy()
        for i in np.flatnonzero(active):
            obs, r, term, trunc, info = self.sims[i].step(actions[i])
            for key in self._obs_keys:
                source[key][i] = obs[key]
            source["success"][i, 0] = self._info_success(info, r)
            self._check_success(r, source["success"][i, 0])
            reward[i, 0] = r
            self._elapsed[i] += 1
            flags["terminated"][i, 0] = term
            flags["truncated"][i, 0] = trunc or (self.horizon is not None and self._elapsed[i] >= self.horizon)
        self._last, self._held = source, source["desired_goal"].copy()
        source = dict(source, reward=reward, **flags)
        source["done"] = flags["terminated"] | flags["truncated"]
        return self._output(source)

    # -- lifetime -------------------------------------------------------------------------------------------------
    def close(self, *, raise_if_closed: bool = True) -> None:
        """Close every simulation."""
        self.is_closed = True
        for sim in self.sims:
            sim.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(env={self.env_id!r}, num_envs={self.num_envs}, horizon={self.horizon})"
