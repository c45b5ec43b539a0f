"""dcg without extras, installed into a fresh virtual environment: every core module imports, the README's stock
TorchRL loop runs, and none of ray, scipy, matplotlib, yaml is imported (nor even installed).

Slow (a few minutes): the environment gets this suite's torch (``pip install torch==<this version>``, which pip takes
from a local file where one lies), then ``pip install <repository>`` with no extra, which lets pip choose the newest
torchrl, tensordict, gymnasium and numpy in pyproject.toml's ranges that fit that torch. The environment does not see
this one's packages (no ``--system-site-packages``).
"""

import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
EXTRAS = ("ray", "scipy", "matplotlib", "yaml")

CHECK = """
import importlib, importlib.metadata, importlib.util, pkgutil, sys
import dcg

core = [m.name for m in pkgutil.walk_packages(dcg.__path__, "dcg.")]
core = [name for name in core if name.split(".")[1] not in ("harness", "analysis")]
for name in core:
    importlib.import_module(name)
print("imported", len(core), "core modules")

exec(compile(open(sys.argv[1]).read(), "readme_loop", "exec"))  # the README's stock loop
print("loop", batch.batch_size, int(batch["relabelled"].sum()))

imported = [m for m in {extras!r} if m in sys.modules]
installed = [m for m in {extras!r} if importlib.util.find_spec(m) is not None]
assert not imported and not installed, (imported, installed)
core_packages = ("torch", "torchrl", "tensordict", "gymnasium", "numpy")
print("versions", {{p: importlib.metadata.version(p) for p in core_packages}})
print("ok")
"""


def readme_loop() -> str:
    """The README's python block with the stock TorchRL loop over dcg's goal layer."""
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    (loop,) = [block for block in blocks if "Collector(env, policy" in block]
    return loop


def _run(args: list, **kwargs) -> subprocess.CompletedProcess:
    done = subprocess.run([str(a) for a in args], capture_output=True, text=True, **kwargs)
    assert done.returncode == 0, f"{args}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done


@pytest.mark.slow
def test_core_install_runs_the_readme_loop_without_the_extras(tmp_path):
    start = time.monotonic()
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", venv])
    python = venv / "bin" / "python"
    torch_version = torch.__version__.split("+")[0]
    _run([python, "-m", "pip", "install", "-q", f"torch=={torch_version}"], timeout=1500)
    _run([python, "-m", "pip", "install", "-q", ROOT], timeout=900)
    (tmp_path / "loop.py").write_text(readme_loop())
    done = _run([python, "-c", CHECK.format(extras=EXTRAS), tmp_path / "loop.py"], timeout=600, cwd=tmp_path)
    print(done.stdout, f"({time.monotonic() - start:.0f} s in all)")
    assert done.stdout.strip().endswith("ok")
