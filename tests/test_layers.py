"""dcg's layers: the core imports neither the harness nor the analysis, the harness not the analysis, and the core
imports none of the extras' packages when it is imported.

The layers, bottom up: the core (every module of ``dcg`` outside ``dcg.harness`` and ``dcg.analysis``), the run
harness (``dcg.harness``), the analysis (``dcg.analysis``). Every ``import`` statement of a module is read with
:mod:`ast`, those inside functions too, so that no import runs back up a layer, even a deferred one.
"""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

import dcg

PACKAGE = Path(dcg.__file__).resolve().parent
LAYERS = ("core", "harness", "analysis")  # bottom up: a layer imports the ones below it only
EXTRAS = ("ray", "scipy", "matplotlib", "yaml", "tqdm")  # the extras' packages, which the core must not import


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def layer(module: str) -> str:
    """``"harness"`` or ``"analysis"`` for their modules, else ``"core"``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in ("harness", "analysis") else "core"


def _imports(path: Path, *, top_level_only: bool = False) -> list[tuple[int, str]]:
    """``(line, module)`` of every import statement in ``path`` (``from a import b`` names ``a`` and ``a.b``);
    with ``top_level_only``, those that run when the module is imported (outside function bodies)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = _module_name(path) if path.name == "__init__.py" else _module_name(path).rpartition(".")[0]
    skip: set[int] = set()
    if top_level_only:
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                skip.update(id(child) for child in ast.walk(node) if child is not node)
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                skip.update(id(child) for child in ast.walk(node) if child is not node)
    found = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # a relative import: resolve it against the module's package
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            found.append((node.lineno, base))
            found += [(node.lineno, f"{base}.{alias.name}") for alias in node.names]
    return found


def test_every_layer_holds_modules():
    assert {layer(m) for m in MODULES} == set(LAYERS)
    assert layer("dcg.envs.grid") == "core" and layer("dcg.harness.config") == "harness"


@pytest.mark.parametrize("module", sorted(MODULES), ids=str)
def test_no_import_runs_back_up_a_layer(module):
    own = LAYERS.index(layer(module))
    upward = [
        f"line {line}: {name}"
        for line, name in _imports(MODULES[module])
        if name.split(".")[0] == "dcg" and LAYERS.index(layer(name)) > own
    ]
    assert not upward, f"{module} ({layer(module)}) imports a higher layer: {upward}"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if layer(m) == "core"), ids=str)
def test_the_core_imports_no_extra_at_import_time(module):
    extras = [
        f"line {line}: {name}"
        for line, name in _imports(MODULES[module], top_level_only=True)
        if name.split(".")[0] in EXTRAS
    ]
    assert not extras, f"{module} imports an extra's package when imported: {extras}"


CORE_WITHOUT_EXTRAS = """
import importlib, sys
for name in {extras!r}:
    sys.modules[name] = None  # as if not installed: importing it raises ImportError
for module in {modules!r}:
    importlib.import_module(module)
print("ok")
"""


def test_the_core_imports_with_the_extras_missing():
    # torchrl imports some of these itself when they are installed; blocked, it goes without them, as in a core-only
    # install (tests/test_core_install.py builds one for real)
    core = sorted(m for m in MODULES if layer(m) == "core")
    script = CORE_WITHOUT_EXTRAS.format(extras=EXTRAS, modules=core)
    env = dict(os.environ, MUJOCO_GL="egl")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0 and done.stdout.strip().endswith("ok"), done.stderr[-3000:]
