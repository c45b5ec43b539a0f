"""Tests of dcg._compat: each upstream private name dcg relies on still exists and behaves as dcg relies on.

One test per name. A failure names the upstream package, the version dcg pins and the installed one
(``dcg._compat.upstream_changed``), so an upgrade that removes or changes a name says so here first.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
import inspect
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import LazyTensorStorage
from torchrl.envs import GymEnv
from torchrl.modules import MLP, Actor, ValueOperator
from torchrl.objectives import DDPGLoss, SoftUpdate

from dcg import _compat
from dcg._compat import OVERRIDDEN_HOOKS, upstream_changed


@contextlib.contextmanager
def upstream(package: str, name: str) -> Iterator[None]:
    """Any error inside (a missing name, a changed behaviour) fails the test with the package and its pin."""
    try:
        yield
    except Exception as error:  # every failure of an upstream name is reported the same way
        installed = importlib.metadata.version(package)
        message = upstream_changed(package, name, f"{type(error).__name__}: {error}")
        pytest.fail(f"{message} Installed: {package} {installed}.", pytrace=False)


def ddpg_loss(**kwargs: Any) -> DDPGLoss:
    actor = Actor(MLP(in_features=3, out_features=1, num_cells=[8]))
    critic = ValueOperator(MLP(in_features=4, out_features=1, num_cells=[8]), in_keys=["observation", "action"])
    return DDPGLoss(actor, critic, **kwargs)


# -- TorchRL ---------------------------------------------------------------------------------------------------------
def test_torchrl_sampler_rng() -> None:
    with upstream("torchrl", "torchrl.data.replay_buffers.Sampler._rng"):
        from torchrl.data import RandomSampler, ReplayBuffer

        sampler = RandomSampler()
        assert _compat.sampler_generator(sampler) is None
        generator = torch.Generator().manual_seed(0)
        ReplayBuffer(sampler=sampler, generator=generator)
        assert _compat.sampler_generator(sampler) is generator  # the buffer hands its generator to the sampler


def test_torchrl_get_reset() -> None:
    with upstream("torchrl", "torchrl.envs.transforms.utils._get_reset"):
        from torchrl.envs.transforms.utils import _get_reset

        every = _compat.reset_mask("_reset", TensorDict(batch_size=[3]))
        assert every.dtype == torch.bool and every.shape == (3,) and bool(every.all())  # no mask: all envs
        mask = torch.tensor([[True], [False], [True]])
        assert _compat.reset_mask("_reset", TensorDict(_reset=mask, batch_size=[3])).tolist() == [True, False, True]
        nested = TensorDict(agents=TensorDict(_reset=torch.tensor([[True], [False]]), batch_size=[2]), batch_size=[])
        assert _compat.reset_mask(("agents", "_reset"), nested).tolist() == [True, False]
        assert _compat.reset_mask("_reset", TensorDict(_reset=mask, batch_size=[3])).equal(
            _get_reset("_reset", TensorDict(_reset=mask, batch_size=[3]))
        )


def test_torchrl_tensor_storage_storage() -> None:
    with upstream("torchrl", "torchrl.data.TensorStorage._storage"):
        storage = LazyTensorStorage(10)
        assert _compat.storage_tensors(storage) is None  # a lazy storage before its first write
        data = TensorDict(obs=torch.arange(6.0).reshape(2, 3), batch_size=[2])
        storage.set(torch.arange(2), data)
        held = _compat.storage_tensors(storage)
        assert isinstance(held, TensorDict) and held.batch_size == (10,)
        assert held["obs"][:2].equal(data["obs"])
        _compat.set_storage_tensors(storage, held * 2)
        assert storage.get(torch.arange(2))["obs"].equal(data["obs"] * 2)  # get reads the replaced data
        assert storage.state_dict()["_storage"]["obs"][:2].equal(data["obs"] * 2)  # and so does the state dict


def test_torchrl_lazy_tensor_storage_init_standard() -> None:
    calls = []

    class Recording(LazyTensorStorage):
        def _init_standard(self, data: Any) -> None:
            calls.append(data)
            super()._init_standard(data)

    with upstream("torchrl", "torchrl.data.LazyTensorStorage._init_standard"):
        assert "_init_standard" in LazyTensorStorage.__dict__
        storage = Recording(10)
        first = TensorDict(obs=torch.zeros(2, 3), batch_size=[2])
        storage.set(torch.arange(2), first)
        storage.set(torch.arange(2, 4), first)
        assert len(calls) == 1 and calls[0]["obs"].shape == (3,)  # called once, at the first write, with one row
        assert storage.initialized and _compat.storage_tensors(storage).batch_size == (10,)


def test_torchrl_target_net_updater_sources_targets() -> None:
    with upstream("torchrl", "torchrl.objectives.utils.TargetNetUpdater._sources / _targets"):
        loss = ddpg_loss(delay_actor=True, delay_value=True)
        updater = SoftUpdate(loss, eps=0.9)
        pairs = _compat.soft_update_pairs(updater)
        online = {t.data_ptr() for t in loss.actor_network_params.values(True, True)}
        online |= {t.data_ptr() for t in loss.value_network_params.values(True, True)}
        target = {t.data_ptr() for t in loss.target_actor_network_params.values(True, True)}
        target |= {t.data_ptr() for t in loss.target_value_network_params.values(True, True)}
        assert len(pairs) == len(online) == 8
        assert {s.data_ptr() for s, _ in pairs} == online and {t.data_ptr() for _, t in pairs} == target
        for source, tgt in pairs:  # each source next to its own target
            assert source.shape == tgt.shape and source.data_ptr() != tgt.data_ptr()
        key = ("module", "0", "weight")
        with torch.no_grad():
            loss.actor_network_params[key].add_(1.0)
        before = loss.target_actor_network_params[key].clone()
        _compat.foreach_lerp_([t.data for _, t in pairs], [s.data for s, _ in pairs], 0.1)
        expected = 0.9 * before + 0.1 * loss.actor_network_params[key].detach()
        assert torch.allclose(loss.target_actor_network_params[key], expected)  # the pairs are the loss's own


def test_torchrl_loss_reduce_loss() -> None:
    with upstream("torchrl", "torchrl.objectives.LossModule._reduce_loss"):
        loss = ddpg_loss()
        parameters = inspect.signature(loss._reduce_loss).parameters
        assert {"tensordict", "weights"} <= set(parameters)
        per_sample = torch.tensor([1.0, 2.0, 3.0])
        assert _compat.reduce_loss(loss, per_sample).item() == pytest.approx(2.0)  # reduction "mean"
        batch = TensorDict(batch_size=[3])
        weighted = _compat.reduce_loss(loss, per_sample, tensordict=batch, weights=torch.tensor([1.0, 0.0, 1.0]))
        assert weighted.item() == pytest.approx(2.0)  # sum(w * loss) / sum(w)


def test_torchrl_loss_maybe_get_priority_weight() -> None:
    with upstream("torchrl", "torchrl.objectives.LossModule._maybe_get_priority_weight"):
        loss = ddpg_loss()
        assert _compat.priority_weight(loss, TensorDict(batch_size=[2])) is None
        weights = torch.tensor([0.5, 2.0])
        batch = TensorDict({loss.tensor_keys.priority_weight: weights}, batch_size=[2])
        assert _compat.priority_weight(loss, batch).equal(weights)


def test_torchrl_loss_erase_cache() -> None:
    with upstream("torchrl", "torchrl.objectives.LossModule._erase_cache"):
        loss = ddpg_loss()
        assert callable(loss._erase_cache)
        _compat.loss_cache(loss, "test")["x"] = 1
        assert _compat.loss_cache(loss, "test") == {"x": 1}
        loss.to("cpu")  # LossModule._apply erases every "_cache..." attribute
        assert "_cache_test" not in loss.__dict__ and _compat.loss_cache(loss, "test") == {}


def test_torchrl_ddpg_actor_critic_layout() -> None:
    # public names, but dcg.objectives.HERDDPGLoss relies on their layout
    with upstream("torchrl", "torchrl.objectives.DDPGLoss.actor_critic"):
        loss = ddpg_loss(delay_actor=True, delay_value=True)
        assert loss.actor_critic.get_submodule("module.0") is loss.actor_network
        assert loss.actor_critic.get_submodule("module.1") is loss.value_network
        assert set(loss.target_actor_network_params.keys(True, True)) == set(loss.actor_network_params.keys(True, True))


def test_torchrl_env_wrapper_forwards_attributes() -> None:
    # public and documented (torchrl.envs.EnvBase wrappers: env.attr is env._env.attr); dcg.transforms.ResetGoal
    # reads GymEnv(...).unwrapped through it
    with upstream("torchrl", "torchrl.envs.common._EnvWrapper.__getattr__"):
        env = GymEnv("CartPole-v1")
        assert env.unwrapped is env._env.unwrapped
        env.close()


# -- tensordict ------------------------------------------------------------------------------------------------------
def test_tensordict_new_unsafe() -> None:
    with upstream("tensordict", "tensordict.TensorDict._new_unsafe"):
        tensors = {"obs": torch.zeros(4, 2), "reward": torch.ones(4, 1)}
        cpu = torch.device("cpu")
        unchecked = _compat.tensordict_unchecked(tensors, torch.Size([4]), cpu)
        checked = TensorDict(tensors, batch_size=[4], device=cpu)
        assert unchecked.batch_size == checked.batch_size and unchecked.device == checked.device
        assert set(unchecked.keys()) == set(checked.keys()) and (unchecked == checked).all()
        assert unchecked["obs"].data_ptr() == tensors["obs"].data_ptr()  # no copy


def test_tensordict_fast_apply() -> None:
    with upstream("tensordict", "tensordict.TensorDictBase._fast_apply"):
        td = TensorDict({"obs": torch.arange(10.0).reshape(5, 2), "next": {"obs": torch.arange(5.0)}}, [5]).lock_()
        rows = torch.tensor([4, 0, 4])
        fast = _compat.apply_unchecked(td, lambda t: t.index_select(0, rows), [3])
        public = td.apply(lambda t: t.index_select(0, rows), batch_size=[3])
        assert fast.batch_size == public.batch_size == (3,)
        assert set(fast.keys(True, True)) == set(public.keys(True, True)) and (fast == public).all()
        assert not fast.is_locked  # the lock of the input is not propagated


# -- torch -----------------------------------------------------------------------------------------------------------
def test_torch_foreach_lerp_() -> None:
    with upstream("torch", "torch._foreach_lerp_"):
        generator = torch.Generator().manual_seed(0)
        targets = [torch.randn(3, 2, generator=generator), torch.randn(5, generator=generator)]
        sources = [torch.randn(3, 2, generator=generator), torch.randn(5, generator=generator)]
        expected = [t.clone().lerp_(s, 0.3) for t, s in zip(targets, sources, strict=True)]
        _compat.foreach_lerp_(targets, sources, 0.3)  # in place
        for t, e in zip(targets, expected, strict=True):
            torch.testing.assert_close(t, e)


def test_torch_module_parameters_buffers() -> None:
    with upstream("torch", "torch.nn.Module._parameters / _buffers"):
        layer = nn.Linear(2, 1, bias=False)
        table = _compat.module_slot_table(layer, "weight")
        assert table is layer._parameters
        original, plain = table["weight"], torch.ones(1, 2)
        table["weight"] = plain  # a plain tensor in a parameter's slot
        assert layer.weight is plain and layer(torch.tensor([[1.0, 2.0]])).item() == 3.0
        table["weight"] = original
        assert layer.weight is original and isinstance(layer.weight, nn.Parameter)
        norm = nn.BatchNorm1d(2).eval()
        buffers = _compat.module_slot_table(norm, "running_mean")
        assert buffers is norm._buffers
        buffers["running_mean"] = torch.ones(2)
        assert norm(torch.ones(3, 2)).abs().max().item() == pytest.approx(0.0, abs=1e-6)  # the swapped-in mean
        with pytest.raises(KeyError):
            _compat.module_slot_table(layer, "nope")


def test_torch_module_apply() -> None:
    calls = []

    class Recording(nn.Linear):
        def _apply(self, fn: Any, recurse: bool = True) -> nn.Module:
            calls.append(recurse)
            return super()._apply(fn, recurse)

    with upstream("torch", "torch.nn.Module._apply"):
        assert "recurse" in inspect.signature(nn.Module._apply).parameters
        module = Recording(2, 2)
        module.to(torch.float64)
        module.double()
        module.float()
        module.cpu()
        assert len(calls) == 4 and module.weight.dtype == torch.float32  # every conversion goes through _apply


# -- hooks dcg overrides ---------------------------------------------------------------------------------------------
def _import_object(path: str) -> Any:
    module, _, name = path.rpartition(".")
    return getattr(importlib.import_module(module), name)


@pytest.mark.parametrize(
    ("package", "base", "hook", "users"),
    OVERRIDDEN_HOOKS,
    ids=[f"{b.rsplit('.', 1)[1]}.{h}" for _, b, h, _ in OVERRIDDEN_HOOKS],
)
def test_overridden_hooks_exist(package: str, base: str, hook: str, users: str) -> None:
    if package == "gymnasium-robotics":
        pytest.importorskip("gymnasium_robotics")
    with upstream(package, f"{base}.{hook}"):
        assert callable(getattr(_import_object(base), hook))  # dcg's methods override it, not add to it
    for user in users.split(", "):  # the list is honest: each dcg user overrides the hook
        try:
            module = importlib.import_module(user)
        except ImportError:  # a class
            candidates = [_import_object(user)]
        else:  # a module: its classes
            candidates = [obj for obj in vars(module).values() if inspect.isclass(obj) and obj.__module__ == user]
        defined = [
            cls for cls in candidates if any(hook in k.__dict__ for k in cls.__mro__ if k.__module__.startswith("dcg."))
        ]
        assert defined, f"{user} does not override {hook}: update dcg._compat.OVERRIDDEN_HOOKS"


# -- gymnasium-robotics ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def hand_envs() -> dict[str, Any]:
    pytest.importorskip("gymnasium_robotics")
    from dcg.envs.hand import HandBlockRotateXEnv, HandReachThumbsUpEnv

    return {"reach": HandReachThumbsUpEnv(), "block": HandBlockRotateXEnv()}


def _record(env: Any, names: list[str], calls: list[str]) -> None:
    """Wrap the methods ``names`` of the instance ``env`` so that each call appends its name to ``calls``."""
    for name in names:
        method = getattr(env, name)

        def wrapper(*args: Any, _method: Any = method, _name: str = name, **kwargs: Any) -> Any:
            calls.append(_name)
            return _method(*args, **kwargs)

        setattr(env, name, wrapper)


def _unrecord(env: Any, names: list[str]) -> None:
    for name in names:
        env.__dict__.pop(name, None)


STEP_HOOKS = ["_set_action", "_mujoco_step", "_step_callback", "_get_obs", "_is_success"]


def test_gymnasium_robotics_step_calls_the_hooks_in_order(hand_envs: dict[str, Any]) -> None:
    from gymnasium_robotics.envs.robot_env import MujocoRobotEnv

    env, calls = hand_envs["reach"], []
    with upstream("gymnasium-robotics", "MujocoRobotEnv.step (its calls of the _-hooks)"):
        assert type(env).step is MujocoRobotEnv.step
        env.reset(seed=0)
        _record(env, STEP_HOOKS, calls)
        try:
            env.step(np.zeros(20, dtype=np.float32))
        finally:
            _unrecord(env, STEP_HOOKS)
        assert calls == STEP_HOOKS


def test_gymnasium_robotics_set_action(hand_envs: dict[str, Any]) -> None:
    env = hand_envs["reach"]
    with upstream("gymnasium-robotics", "MujocoRobotEnv._set_action"):
        env.reset(seed=0)
        env.data.ctrl[:] = np.nan
        env._set_action(np.zeros(20))
        assert np.isfinite(env.data.ctrl).all()  # it writes the control


def test_gymnasium_robotics_mujoco_step(hand_envs: dict[str, Any]) -> None:
    env = hand_envs["reach"]
    with upstream("gymnasium-robotics", "MujocoRobotEnv._mujoco_step"):
        env.reset(seed=0)
        time = env.data.time
        env._mujoco_step(np.zeros(20))
        assert env.data.time - time == pytest.approx(env.dt)  # n_substeps MuJoCo steps


def test_gymnasium_robotics_step_callback(hand_envs: dict[str, Any]) -> None:
    env = hand_envs["reach"]
    with upstream("gymnasium-robotics", "MujocoRobotEnv._step_callback"):
        assert inspect.signature(env._step_callback).parameters == {}
        assert env._step_callback() is None


def test_gymnasium_robotics_get_obs() -> None:
    pytest.importorskip("gymnasium_robotics")
    from dcg.envs.hand import HandReachThumbsUpEnv

    env, twin = HandReachThumbsUpEnv(), HandReachThumbsUpEnv()  # fresh twins: the same MuJoCo state and history
    with upstream("gymnasium-robotics", "MujocoRobotEnv._get_obs (and the simulation part of step)"):
        action = np.random.default_rng(0).uniform(-1, 1, 20).astype(np.float32)
        env.reset(seed=1)
        twin.reset(seed=1)
        obs, _, _, _, info = env.step(action)
        mine = _compat.robot_simulate_step(twin, np.clip(action, -1, 1))
        assert set(mine) == {"observation", "achieved_goal", "desired_goal"}
        for key in obs:
            np.testing.assert_array_equal(mine[key], obs[key])
        assert float(_compat.robot_is_success(twin, mine["achieved_goal"], twin.goal)) == float(info["is_success"])


def test_gymnasium_robotics_is_success(hand_envs: dict[str, Any]) -> None:
    with upstream("gymnasium-robotics", "MujocoRobotEnv._is_success (vectorised)"):
        for name in ("reach", "block"):  # dcg's own (reach) and upstream's manipulate one (block)
            env = hand_envs[name]
            obs, _ = env.reset(seed=0)
            achieved = np.stack([obs["achieved_goal"], obs["achieved_goal"], obs["desired_goal"]])
            desired = np.stack([obs["achieved_goal"], obs["desired_goal"], obs["desired_goal"]])
            batch = np.asarray(_compat.robot_is_success(env, achieved, desired))
            rows = [float(_compat.robot_is_success(env, a, d)) for a, d in zip(achieved, desired, strict=True)]
            assert batch.shape == (3,) and batch.tolist() == rows and rows[0] == rows[2] == 1.0


def test_gymnasium_robotics_sample_goal(hand_envs: dict[str, Any]) -> None:
    env, calls = hand_envs["block"], []
    with upstream("gymnasium-robotics", "MujocoRobotEnv._sample_goal"):
        assert _compat.samples_goals(env)
        original = env._sample_goal

        def recording() -> np.ndarray:
            goal = original()
            calls.append(goal.copy())
            return goal

        env._sample_goal = recording
        try:
            env.reset(seed=0)
        finally:
            del env._sample_goal
        assert len(calls) == 1 and np.array_equal(env.goal, calls[0])  # reset's goal is _sample_goal's
        assert _compat.robot_sample_goal(env).shape == env.goal.shape


def test_gymnasium_robotics_construction_and_reset_hooks() -> None:
    pytest.importorskip("gymnasium_robotics")
    from dcg.envs.hand import HandBlockRotateXEnv, HandReachThumbsUpEnv

    calls: list[str] = []

    class RecordingReach(HandReachThumbsUpEnv):
        def _initialize_simulation(self) -> None:
            calls.append("_initialize_simulation")
            super()._initialize_simulation()

        def _env_setup(self, initial_qpos: Any) -> None:
            calls.append("_env_setup")
            super()._env_setup(initial_qpos)

        def _get_achieved_goal(self) -> np.ndarray:
            calls.append("_get_achieved_goal")
            return super()._get_achieved_goal()

    with upstream("gymnasium-robotics", "MujocoRobotEnv.__init__ (_initialize_simulation, _env_setup)"):
        RecordingReach()
        assert calls[:2] == ["_initialize_simulation", "_env_setup"]
        assert "_get_achieved_goal" in calls  # upstream's reach _env_setup reads the start fingertips through it
    block, calls = HandBlockRotateXEnv(), []
    with upstream("gymnasium-robotics", "MujocoRobotEnv.reset (_reset_sim) and MujocoManipulateEnv._goal_distance"):
        _record(block, ["_reset_sim", "_goal_distance"], calls)
        try:
            obs, _ = block.reset(seed=0)
            assert calls[0] == "_reset_sim"
            calls.clear()
            block.compute_reward(obs["achieved_goal"], obs["desired_goal"], {})
            assert calls == ["_goal_distance"]  # upstream's compute_reward measures through it
        finally:
            _unrecord(block, ["_reset_sim", "_goal_distance"])
