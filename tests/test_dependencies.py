"""The core's dependencies: the installed versions lie in pyproject.toml's ranges, and they load together.

Run in any environment, this checks that environment's set: the exact one of ``constraints.txt`` under ``make test``,
the newest one the package index serves in ``tests/test_core_install.py``'s fresh virtual environment.
"""

import importlib.metadata
import tomllib
from pathlib import Path

import pytest
import torch
from packaging.requirements import Requirement
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
CORE = {Requirement(line).name: Requirement(line) for line in PYPROJECT["project"]["dependencies"]}


def test_the_core_needs_five_packages():
    assert sorted(CORE) == ["gymnasium", "numpy", "tensordict", "torch", "torchrl"]


@pytest.mark.parametrize("name", sorted(CORE))
def test_installed_versions_lie_in_the_ranges(name):
    installed = Version(importlib.metadata.version(name))
    assert CORE[name].specifier.contains(installed, prereleases=True), f"{name} {installed} not in {CORE[name]}"


def test_torchrl_compiled_extension_loads_with_this_torch():
    # torchrl._torchrl holds the segment trees behind PrioritizedSampler; it fails to load with a torch it was not
    # built for (torch 2.13.0 under torchrl 0.14.x: an undefined symbol), and torchrl then only warns
    import torchrl._torchrl  # noqa: F401
    from tensordict import TensorDict
    from torchrl.data import LazyTensorStorage, TensorDictPrioritizedReplayBuffer

    buffer = TensorDictPrioritizedReplayBuffer(alpha=0.7, beta=0.5, storage=LazyTensorStorage(16), batch_size=4)
    buffer.extend(TensorDict({"x": torch.arange(8.0)}, batch_size=[8]))
    assert buffer.sample()["x"].shape == (4,)


def test_the_extras_name_what_needs_them():
    extras = PYPROJECT["project"]["optional-dependencies"]
    assert {"harness", "analysis", "currot", "sweep", "recipes", "robotics", "dev"} <= set(extras)
    names = {Requirement(line).name for line in sum(extras.values(), [])}
    assert {"pyyaml", "matplotlib", "scipy", "ray", "tqdm", "gymnasium-robotics", "mujoco"} <= names
    assert not names & set(CORE)  # the core's packages are no extra's


def test_constraints_pin_the_core_inside_its_ranges():
    lines = [line for line in (ROOT / "constraints.txt").read_text().splitlines() if line and not line.startswith("#")]
    pins = {Requirement(line).name.lower(): Requirement(line) for line in lines}
    for name, requirement in CORE.items():
        (version,) = [Version(spec.version) for spec in pins[name].specifier if spec.operator == "=="]
        assert requirement.specifier.contains(version), f"constraints.txt pins {name} {version} outside {requirement}"
