"""Every private name of torch, TorchRL, tensordict and gymnasium-robotics that dcg relies on, in one place.

dcg pins its upstream libraries (``pyproject.toml``): torch 2.14.1, torchrl 0.14.1, tensordict 0.14.3 and, with the
robotics extra, gymnasium-robotics 1.4.2 and mujoco 3.11.0. Where dcg needs something those libraries only offer
under a private name (a leading underscore), it goes through one of the small functions below, whose docstring says
which upstream name and version it wraps; ``tests/test_compat.py`` checks each name against the installed version,
so an upgrade that removes or changes one fails there, naming the package and the pinned version, rather than deep
inside a training run. Where a public API does the same job dcg uses it instead (for instance TorchRL's documented
attribute forwarding ``GymEnv(...).unwrapped`` rather than ``GymEnv(...)._env.unwrapped``).

Some private names cannot be wrapped in a function because dcg *overrides* them: they are hook methods that an
upstream base class calls on its subclasses. :data:`OVERRIDDEN_HOOKS` lists them with the dcg classes that override
them; ``tests/test_compat.py`` checks that the base classes still define and call them. (The documented extension
points of TorchRL, ``EnvBase._step`` / ``_reset`` / ``_set_seed`` and ``Transform._step`` / ``_reset`` / ``_call``,
are not listed: TorchRL's own docs tell subclasses to implement them.)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, MutableMapping, Sequence
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torch import nn

__all__ = [
    "OVERRIDDEN_HOOKS",
    "PINNED_VERSIONS",
    "apply_unchecked",
    "foreach_lerp_",
    "loss_cache",
    "module_slot_table",
    "priority_weight",
    "reduce_loss",
    "reset_mask",
    "robot_is_success",
    "robot_sample_goal",
    "sampler_generator",
    "robot_simulate_step",
    "samples_goals",
    "sample_rows",
    "set_storage_tensors",
    "soft_update_pairs",
    "storage_tensors",
    "tensordict_unchecked",
    "transform_holder",
    "upstream_changed",
]

PINNED_VERSIONS: dict[str, str] = {
    "torch": "2.14.1",
    "torchrl": "0.14.1",
    "tensordict": "0.14.3",
    "gymnasium-robotics": "1.4.2",
    "mujoco": "3.11.0",
}
"""The upstream versions the names below were checked against (``pyproject.toml``'s pins)."""


def upstream_changed(package: str, name: str, detail: str = "") -> str:
    """The message of an error raised when an upstream private name is gone or behaves differently.

    Args:
        package (str): the distribution, a key of :data:`PINNED_VERSIONS` (``"torchrl"``, ...).
        name (str): the upstream name, e.g. ``"torchrl.envs.transforms.utils._get_reset"``.
        detail (str): what was found instead. Default ``""``.

    Examples:
        >>> from dcg._compat import upstream_changed
        >>> upstream_changed("torchrl", "TensorStorage._storage")
        'TensorStorage._storage of torchrl changed: dcg relies on it as it is in torchrl==0.14.1 (see dcg/_compat.py).'
    """
    detail = f" ({detail})" if detail else ""
    return (
        f"{name} of {package} changed{detail}: dcg relies on it as it is in {package}=={PINNED_VERSIONS[package]} "
        "(see dcg/_compat.py)."
    )


try:  # a missing name fails at import, with the package and the pin in the message
    from torchrl.envs.transforms.utils import _get_reset as _torchrl_get_reset
except ImportError as _error:  # pragma: no cover - only after an upgrade
    raise ImportError(upstream_changed("torchrl", "torchrl.envs.transforms.utils._get_reset", str(_error))) from _error


_ROBOT_ENV = "gymnasium_robotics.envs.robot_env.MujocoRobotEnv"
_MANIPULATE_ENV = "gymnasium_robotics.envs.shadow_dexterous_hand.manipulate.MujocoManipulateEnv"
_REACH_ENV = "gymnasium_robotics.envs.shadow_dexterous_hand.reach.MujocoHandReachEnv"

OVERRIDDEN_HOOKS: tuple[tuple[str, str, str, str], ...] = (
    ("torch", "torch.nn.Module", "_apply", "dcg.modules.discriminator.TargetDiscriminator, dcg.modules.lsgan.LSGAN"),
    ("torchrl", "torchrl.data.LazyTensorStorage", "_init_standard", "dcg.storages.IndexSelectStorage"),
    ("torchrl", "torchrl.data.TensorDictReplayBuffer", "_sample", "dcg.buffers.HindsightReplayBuffer"),
    ("gymnasium-robotics", _ROBOT_ENV, "_initialize_simulation", "dcg.envs.hand"),
    ("gymnasium-robotics", _ROBOT_ENV, "_env_setup", "dcg.envs.hand"),
    ("gymnasium-robotics", _ROBOT_ENV, "_reset_sim", "dcg.envs.hand.HandBlockRotateXEnv"),
    ("gymnasium-robotics", _ROBOT_ENV, "_set_action", "dcg.envs.hand"),
    ("gymnasium-robotics", _ROBOT_ENV, "_get_obs", "dcg.envs.hand"),
    ("gymnasium-robotics", _ROBOT_ENV, "_sample_goal", "dcg.envs.hand.HandBlockRotateXEnv"),
    ("gymnasium-robotics", _ROBOT_ENV, "_is_success", "dcg.envs.hand.HandReachThumbsUpEnv"),
    ("gymnasium-robotics", _MANIPULATE_ENV, "_goal_distance", "dcg.envs.hand.HandBlockRotateXEnv"),
    ("gymnasium-robotics", _MANIPULATE_ENV, "_get_achieved_goal", "dcg.envs.hand.HandBlockRotateXEnv"),
    ("gymnasium-robotics", _REACH_ENV, "_get_achieved_goal", "dcg.envs.hand.HandReachThumbsUpEnv"),
)
"""``(package, base class, hook, dcg overriders)`` for each upstream private method that dcg overrides.

* ``nn.Module._apply``: every ``.to()`` / ``.cuda()`` / ``.double()`` / ... goes through it; dcg's modules that own an
  optimizer re-cast its moments there.
* ``TensorDictReplayBuffer._sample``: ``sample`` (and its prefetching threads) call it for the rows, their info and
  the transformed data; :class:`dcg.buffers.HindsightReplayBuffer` relabels there, between the gather and the
  buffer's transforms (with :func:`sample_rows`).
* ``LazyTensorStorage._init_standard``: allocates the storage at the first write (when not ``shared_init``);
  :class:`dcg.storages.IndexSelectStorage` packs the new entries there.
* the gymnasium-robotics hooks: ``MujocoRobotEnv.__init__`` calls ``_initialize_simulation`` then ``_env_setup``;
  ``reset`` calls ``_reset_sim``, ``_sample_goal`` and ``_get_obs``; ``step`` calls ``_set_action``, ``_mujoco_step``,
  ``_step_callback``, ``_get_obs`` and ``_is_success``; the manipulate env's ``_is_success`` / ``compute_reward``
  call ``_goal_distance``, its and the reach env's ``_get_obs`` call ``_get_achieved_goal``. :mod:`dcg.envs.hand`
  overrides them to fix gymnasium-robotics 1.4.2.
"""


# -- TorchRL (0.14.1) ----------------------------------------------------------------------------------------------
def reset_mask(reset_key: NestedKey, tensordict: TensorDictBase) -> torch.Tensor:
    """The boolean mask of the envs being reset: ``tensordict[reset_key]``, or all ``True`` when absent.

    Wraps ``torchrl.envs.transforms.utils._get_reset`` (torchrl 0.14.1), which reset-time transforms such as TorchRL's
    ``TargetReturn`` use: a missing key means every env is reset, and a mask with more dimensions than the
    tensordict that holds it is reduced with ``any`` over the extra ones.

    Args:
        reset_key (NestedKey): the partial-reset entry (unravelled), e.g. ``"_reset"``.
        tensordict (TensorDictBase): the reset input.

    Returns:
        a bool tensor of the batch shape of the tensordict that holds ``reset_key``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from dcg._compat import reset_mask
        >>> reset_mask("_reset", TensorDict(batch_size=[3])).tolist()
        [True, True, True]
        >>> reset_mask("_reset", TensorDict(_reset=torch.tensor([[True], [False]]), batch_size=[2])).tolist()
        [True, False]
    """
    return _torchrl_get_reset(reset_key, tensordict)


def storage_tensors(storage: Any) -> Any:
    """The data of a TorchRL tensor storage: the ``[max_size, ...]`` TensorDict (or tensor) that holds every row.

    Wraps the attribute ``torchrl.data.TensorStorage._storage`` (torchrl 0.14.1; ``None`` until a lazy storage is
    written to). TorchRL has no public accessor of the whole buffer: ``storage.get(index)`` gathers copies.

    Args:
        storage (TensorStorage): a ``LazyTensorStorage``, ``LazyMemmapStorage`` or ``TensorStorage``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage
        >>> from dcg._compat import storage_tensors
        >>> storage = LazyTensorStorage(10)
        >>> storage_tensors(storage) is None
        True
        >>> _ = storage.set(torch.arange(2), TensorDict(obs=torch.zeros(2, 3), batch_size=[2]))
        >>> storage_tensors(storage)["obs"].shape
        torch.Size([10, 3])
    """
    return storage._storage


def sample_rows(buffer: Any, batch_size: int) -> tuple[Any, dict]:
    """What ``ReplayBuffer._sample`` does before the transforms: the sampler's rows and info, and the rows gathered.

    Mirrors ``torchrl.data.ReplayBuffer._sample`` (torchrl 0.14.1): the sampler and the storage read under the
    buffer's ``_replay_lock`` and ``_write_lock``, ``info["index"]`` (and the writer's generations) set, then the
    buffer's ``_collate_fn``. The caller applies the transforms.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> from dcg._compat import sample_rows
        >>> buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(4))
        >>> _ = buffer.extend(TensorDict(obs=torch.arange(4.0), batch_size=[4]))
        >>> data, info = sample_rows(buffer, 3)
        >>> data.shape, info["index"].shape
        (torch.Size([3]), torch.Size([3]))
    """
    with buffer._replay_lock, buffer._write_lock:
        index, info = buffer._sampler.sample(buffer._storage, batch_size)
        info["index"] = index
        if buffer._writer.tracks_generations:
            info["index_generation"] = buffer._writer.generations_of(index)
        data = buffer._storage.get(index)
    return buffer._collate_fn(data), info


def transform_holder(transform: Any) -> Any:
    """The ``Compose`` or env that directly holds ``transform`` (``None`` when it stands alone).

    Reads the weak reference ``torchrl.envs.Transform._container`` (torchrl 0.14.1); the public ``container``
    climbs past every ``Compose`` to the env, and raises for a transform in a ``Compose`` without env.

    Examples:
        >>> from torchrl.envs import Compose, StepCounter
        >>> from dcg._compat import transform_holder
        >>> counter = StepCounter()
        >>> transform_holder(counter) is None
        True
        >>> compose = Compose(counter)
        >>> transform_holder(counter) is compose
        True
    """
    ref = transform.__dict__.get("_container")
    return ref() if ref is not None else None


def sampler_generator(sampler: Any) -> torch.Generator | None:
    """The random generator a replay buffer gave its sampler (``None``: torch's global one).

    Wraps the attribute ``torchrl.data.replay_buffers.Sampler._rng`` (torchrl 0.14.1), which
    ``ReplayBuffer(generator=...)`` / ``ReplayBuffer.set_rng`` set on the sampler; samplers draw with it.

    Examples:
        >>> import torch
        >>> from torchrl.data import RandomSampler, ReplayBuffer
        >>> from dcg._compat import sampler_generator
        >>> sampler = RandomSampler()
        >>> sampler_generator(sampler) is None
        True
        >>> generator = torch.Generator().manual_seed(0)
        >>> _ = ReplayBuffer(sampler=sampler, generator=generator)
        >>> sampler_generator(sampler) is generator
        True
    """
    return sampler._rng


def set_storage_tensors(storage: Any, data: Any) -> None:
    """Replace the data of a TorchRL tensor storage by ``data`` (same keys, shapes and dtypes, another layout).

    Writes the attribute ``torchrl.data.TensorStorage._storage`` (torchrl 0.14.1), which ``set``, ``get``,
    ``state_dict`` and ``dumps`` read back.

    Args:
        storage (TensorStorage): the storage.
        data (TensorDictBase or torch.Tensor): its new data, of the shape of :func:`storage_tensors` ``(storage)``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage
        >>> from dcg._compat import set_storage_tensors, storage_tensors
        >>> storage = LazyTensorStorage(4)
        >>> _ = storage.set(torch.arange(4), TensorDict(obs=torch.arange(4.0), batch_size=[4]))
        >>> set_storage_tensors(storage, storage_tensors(storage) * 2)
        >>> storage.get(torch.arange(4))["obs"].tolist()
        [0.0, 2.0, 4.0, 6.0]
    """
    storage._storage = data


def soft_update_pairs(updater: Any) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """The ``(source, target)`` parameter pairs that a TorchRL target-network updater updates, after ``init_()``.

    Wraps ``torchrl.objectives.utils.TargetNetUpdater._sources`` and ``._targets`` (torchrl 0.14.1): two TensorDicts
    of the loss's ``<name>_params`` and ``target_<name>_params``, keyed alike but for the ``target_`` prefix of the
    first key element, which ``init_()`` reduces to the pairs that differ.

    Args:
        updater (TargetNetUpdater): an initialised ``SoftUpdate`` / ``HardUpdate``.

    Examples:
        >>> from torchrl.modules import MLP, Actor, ValueOperator
        >>> from torchrl.objectives import DDPGLoss, SoftUpdate
        >>> from dcg._compat import soft_update_pairs
        >>> actor = Actor(MLP(in_features=3, out_features=1, num_cells=[8]))
        >>> critic = ValueOperator(MLP(in_features=4, out_features=1, num_cells=[8]), in_keys=["observation", "action"])
        >>> loss = DDPGLoss(actor, critic, delay_actor=True, delay_value=True)
        >>> pairs = soft_update_pairs(SoftUpdate(loss, eps=0.9))
        >>> len(pairs), all(source.shape == target.shape for source, target in pairs)
        (8, True)
    """
    sources, targets = updater._sources, updater._targets
    pairs = []
    for key in sources.keys(True, True):
        key = key if isinstance(key, tuple) else (key,)
        pairs.append((sources.get(key), targets.get(("target_" + key[0], *key[1:]))))
    return pairs


def reduce_loss(
    loss_module: nn.Module,
    loss: torch.Tensor,
    tensordict: TensorDictBase | None = None,
    weights: torch.Tensor | None = None,
) -> torch.Tensor:
    """A TorchRL loss module's reduction of a per-sample loss (its ``reduction``, masks and priority weights).

    Wraps ``torchrl.objectives.LossModule._reduce_loss(loss, tensordict=..., weights=...)`` (torchrl 0.14.1), which
    the losses of TorchRL (``DDPGLoss.loss_value`` among them) end with.

    Args:
        loss_module (LossModule): the loss.
        loss (torch.Tensor): the per-sample loss.
        tensordict (TensorDictBase, optional): the batch (for its loss masks). Default ``None``.
        weights (torch.Tensor, optional): per-sample weights (:func:`priority_weight`). Default ``None``.

    Examples:
        >>> import torch
        >>> from torchrl.modules import MLP, Actor, ValueOperator
        >>> from torchrl.objectives import DDPGLoss
        >>> from dcg._compat import reduce_loss
        >>> actor = Actor(MLP(in_features=3, out_features=1, num_cells=[8]))
        >>> critic = ValueOperator(MLP(in_features=4, out_features=1, num_cells=[8]), in_keys=["observation", "action"])
        >>> reduce_loss(DDPGLoss(actor, critic), torch.tensor([1.0, 2.0, 3.0]))  # reduction "mean"
        tensor(2.)
    """
    return loss_module._reduce_loss(loss, tensordict=tensordict, weights=weights)


def priority_weight(loss_module: nn.Module, tensordict: TensorDictBase) -> torch.Tensor | None:
    """The batch's priority weights when the loss uses them (prioritized replay), else ``None``.

    Wraps ``torchrl.objectives.LossModule._maybe_get_priority_weight`` (torchrl 0.14.1).

    Args:
        loss_module (LossModule): the loss.
        tensordict (TensorDictBase): the batch.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.modules import MLP, Actor, ValueOperator
        >>> from torchrl.objectives import DDPGLoss
        >>> from dcg._compat import priority_weight
        >>> actor = Actor(MLP(in_features=3, out_features=1, num_cells=[8]))
        >>> critic = ValueOperator(MLP(in_features=4, out_features=1, num_cells=[8]), in_keys=["observation", "action"])
        >>> loss = DDPGLoss(actor, critic)
        >>> priority_weight(loss, TensorDict(batch_size=[2])) is None
        True
        >>> priority_weight(loss, TensorDict(priority_weight=torch.ones(2), batch_size=[2])).tolist()
        [1.0, 1.0]
    """
    return loss_module._maybe_get_priority_weight(tensordict)


def loss_cache(loss_module: nn.Module, name: str) -> dict[Any, Any]:
    """A dict stored on a TorchRL loss module that TorchRL erases with its own caches (on ``.to()`` and the like).

    Relies on ``torchrl.objectives.LossModule._erase_cache`` (torchrl 0.14.1), called by ``LossModule._apply``, which
    deletes every instance attribute whose name starts with ``"_cache"``; the dict is the attribute
    ``"_cache_" + name``.

    Args:
        loss_module (LossModule): the loss.
        name (str): the cache's name.

    Examples:
        >>> from torchrl.modules import MLP, Actor, ValueOperator
        >>> from torchrl.objectives import DDPGLoss
        >>> from dcg._compat import loss_cache
        >>> actor = Actor(MLP(in_features=3, out_features=1, num_cells=[8]))
        >>> critic = ValueOperator(MLP(in_features=4, out_features=1, num_cells=[8]), in_keys=["observation", "action"])
        >>> loss = DDPGLoss(actor, critic)
        >>> loss_cache(loss, "example")["answer"] = 42
        >>> loss_cache(loss, "example")
        {'answer': 42}
        >>> loss_cache(loss.to("cpu"), "example")  # moving the loss erased it
        {}
    """
    return loss_module.__dict__.setdefault("_cache_" + name, {})


# -- tensordict (0.14.3) -------------------------------------------------------------------------------------------
def tensordict_unchecked(
    tensors: Mapping[str, torch.Tensor], batch_size: Sequence[int], device: torch.device | None
) -> TensorDict:
    """``TensorDict(tensors, batch_size, device=device)`` without validating the entries (shapes, devices).

    Wraps ``tensordict.TensorDict._new_unsafe`` (tensordict 0.14.3), which TorchRL's ``GymLikeEnv`` builds its step
    outputs with. Only for entries known to be well formed: every tensor of shape ``[*batch_size, ...]`` on
    ``device``, and ``batch_size`` a ``torch.Size`` (it is kept as given). The result equals the public
    constructor's.

    Args:
        tensors (mapping of str to torch.Tensor): the entries.
        batch_size (sequence of int): the batch size.
        device (torch.device, optional): the device of every entry.

    Examples:
        >>> import torch
        >>> from dcg._compat import tensordict_unchecked
        >>> td = tensordict_unchecked({"obs": torch.zeros(4, 2)}, torch.Size([4]), torch.device("cpu"))
        >>> td.batch_size, td.device
        (torch.Size([4]), device(type='cpu'))
    """
    return TensorDict._new_unsafe(tensors, batch_size=batch_size, device=device)


def apply_unchecked(
    tensordict: TensorDictBase, fn: Callable[[torch.Tensor], torch.Tensor], batch_size: Sequence[int]
) -> TensorDictBase:
    """``tensordict.apply(fn, batch_size=batch_size)`` without checking the results, and without propagating a lock.

    Wraps ``tensordict.TensorDictBase._fast_apply(fn, batch_size=..., propagate_lock=False)`` (tensordict 0.14.3).
    Only for an ``fn`` whose results have the ``batch_size`` given (an ``index_select`` along the first dimension,
    say); the result equals the public ``apply``'s.

    Args:
        tensordict (TensorDictBase): the input.
        fn (callable): applied to every leaf.
        batch_size (sequence of int): the batch size of the result.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from dcg._compat import apply_unchecked
        >>> td = TensorDict(obs=torch.arange(10.0).reshape(5, 2), batch_size=[5])
        >>> rows = torch.tensor([4, 0])
        >>> apply_unchecked(td, lambda t: t.index_select(0, rows), [2])["obs"].tolist()
        [[8.0, 9.0], [0.0, 1.0]]
    """
    return tensordict._fast_apply(fn, batch_size=batch_size, propagate_lock=False)


# -- torch (2.14.1) ------------------------------------------------------------------------------------------------
def foreach_lerp_(targets: Sequence[torch.Tensor], sources: Sequence[torch.Tensor], weight: float) -> None:
    """``target.lerp_(source, weight)`` for every pair, in one fused call.

    Wraps ``torch._foreach_lerp_(tensors, tensors, scalar)`` (torch 2.14.1), the fused kernel that torch's own
    optimizers use (``torch.optim`` has no public fused lerp).

    Args:
        targets (sequence of torch.Tensor): updated in place.
        sources (sequence of torch.Tensor): of the targets' shapes.
        weight (float): ``target += weight * (source - target)``.

    Examples:
        >>> import torch
        >>> from dcg._compat import foreach_lerp_
        >>> targets, sources = [torch.zeros(2), torch.ones(1)], [torch.ones(2), torch.full((1,), 3.0)]
        >>> foreach_lerp_(targets, sources, 0.25)
        >>> [t.tolist() for t in targets]
        [[0.25, 0.25], [1.5]]
    """
    torch._foreach_lerp_(targets, sources, weight)


def module_slot_table(module: nn.Module, name: str) -> MutableMapping[str, torch.Tensor | None]:
    """The dict in which ``module`` holds its parameter or buffer ``name``: writing it swaps the tensor in.

    Wraps ``torch.nn.Module._parameters`` and ``_buffers`` (torch 2.14.1): ``module.name`` (``nn.Module.__getattr__``)
    and so ``forward`` read the tensors there. Unlike ``setattr``, writing the dict accepts a plain tensor in a
    parameter's slot (e.g. a detached or target copy) and skips ``nn.Module.__setattr__``'s bookkeeping, which is
    what swapping parameters in and out for one call needs (as ``TensorDict.to_module`` does).

    Args:
        module (nn.Module): the module that holds ``name`` itself (not a submodule's).
        name (str): a parameter's or buffer's name.

    Raises:
        KeyError: if ``module`` has no parameter or buffer ``name``.

    Examples:
        >>> import torch
        >>> from torch import nn
        >>> from dcg._compat import module_slot_table
        >>> layer = nn.Linear(2, 1, bias=False)
        >>> table = module_slot_table(layer, "weight")
        >>> table["weight"] = torch.ones(1, 2)  # a plain tensor in a parameter's slot
        >>> layer(torch.tensor([[1.0, 2.0]])).tolist()
        [[3.0]]
    """
    parameters, buffers = module._parameters, module._buffers
    if name in parameters:
        return parameters
    if name in buffers:
        return buffers
    raise KeyError(f"{type(module).__name__} has no parameter or buffer {name!r}.")


# -- gymnasium-robotics (1.4.2) -------------------------------------------------------------------------------------
def robot_simulate_step(sim: Any, action: np.ndarray) -> dict[str, np.ndarray]:
    """The simulation part of ``MujocoRobotEnv.step``: apply ``action``, step MuJoCo, return the observation.

    Calls ``_set_action(action)``, ``_mujoco_step(action)``, ``_step_callback()`` and ``_get_obs()`` of
    ``gymnasium_robotics.envs.robot_env.MujocoRobotEnv`` (gymnasium-robotics 1.4.2), in the order ``step`` does;
    ``step`` then adds ``_is_success`` (:func:`robot_is_success`), ``compute_terminated``, ``compute_truncated`` and
    ``compute_reward``. The action must already be clipped to the action space (``step`` clips it first).

    Args:
        sim (MujocoRobotEnv): an unwrapped gymnasium-robotics MuJoCo env, or a subclass that keeps upstream's ``step``.
        action (np.ndarray): the clipped action.

    Examples:
        >>> import pytest
        >>> _ = pytest.importorskip("gymnasium_robotics")
        >>> import numpy as np
        >>> from dcg.envs.hand import HandReachThumbsUpEnv
        >>> from dcg._compat import robot_simulate_step
        >>> sim = HandReachThumbsUpEnv()
        >>> _ = sim.reset(seed=0)
        >>> sorted(robot_simulate_step(sim, np.zeros(20)))
        ['achieved_goal', 'desired_goal', 'observation']
    """
    sim._set_action(action)
    sim._mujoco_step(action)
    sim._step_callback()
    return sim._get_obs()


def robot_is_success(sim: Any, achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
    """The env's success test of achieved against desired goals, ``info["is_success"]`` of its ``step``.

    Wraps ``MujocoRobotEnv._is_success(achieved_goal, desired_goal)`` (gymnasium-robotics 1.4.2). Vectorised over
    leading batch dimensions for the hand envs of upstream and dcg (float ``1.0`` / ``0.0``).

    Args:
        sim (MujocoRobotEnv): an unwrapped gymnasium-robotics MuJoCo env.
        achieved_goal (np.ndarray): ``[..., goal]``.
        desired_goal (np.ndarray): ``[..., goal]``.

    Examples:
        >>> import pytest
        >>> _ = pytest.importorskip("gymnasium_robotics")
        >>> import numpy as np
        >>> from dcg.envs.hand import HandReachThumbsUpEnv
        >>> from dcg._compat import robot_is_success
        >>> sim = HandReachThumbsUpEnv()
        >>> robot_is_success(sim, np.zeros((2, 15)), np.array([np.zeros(15), np.ones(15)])).tolist()
        [1.0, 0.0]
    """
    return sim._is_success(achieved_goal, desired_goal)


def samples_goals(sim: Any) -> bool:
    """Whether ``sim`` draws its goals with a gymnasium-robotics style ``_sample_goal`` method (see below).

    Args:
        sim (gymnasium.Env): an unwrapped env.

    Examples:
        >>> import gymnasium
        >>> from dcg._compat import samples_goals
        >>> samples_goals(gymnasium.make("CartPole-v1").unwrapped)
        False
    """
    return callable(getattr(sim, "_sample_goal", None))


def robot_sample_goal(sim: Any) -> np.ndarray:
    """One goal drawn from the env's own goal distribution, with its ``np_random`` (what ``reset`` would set).

    Wraps ``MujocoRobotEnv._sample_goal()`` (gymnasium-robotics 1.4.2; ``reset`` sets ``self.goal`` to a copy of it).

    Args:
        sim (MujocoRobotEnv): an unwrapped gymnasium-robotics env (or any env with that method).

    Examples:
        >>> import pytest
        >>> _ = pytest.importorskip("gymnasium_robotics")
        >>> from dcg.envs.hand import HandBlockRotateXEnv
        >>> from dcg._compat import robot_sample_goal
        >>> sim = HandBlockRotateXEnv()
        >>> _ = sim.reset(seed=0)
        >>> robot_sample_goal(sim).shape
        (7,)
    """
    return sim._sample_goal()
