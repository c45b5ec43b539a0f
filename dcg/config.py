"""Recipe configuration: YAML files with a ``base:`` chain, overridden by ``key=value`` command-line arguments.

A recipe reads its defaults from a YAML file (``config=<file>`` picks another one), then applies ``key=value``
overrides; dotted keys reach into a nested entry (``discriminator.steps=50``) and values are parsed as YAML
(``hidden=[64,64]``, ``eps=0.5``). ``resume=<run dir>`` reloads the ``config.yaml`` that the run wrote, with the other
overrides on top (to extend a run: ``resume=<dir> cycles=80``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

__all__ = ["load_config", "read_config"]


def read_config(path: str | Path) -> dict[str, Any]:
    """A YAML config file; ``base: other.yaml`` (relative to it) is read first and updated with the rest.

    Args:
        path (str or Path): the YAML file.

    Returns:
        the merged config.

    Raises:
        SystemExit: if the file names entries that its base does not have.

    Examples:
        >>> import tempfile, pathlib
        >>> folder = pathlib.Path(tempfile.mkdtemp())
        >>> _ = (folder / "a.yaml").write_text("lr: 0.1\\nseed: 0\\n")
        >>> _ = (folder / "b.yaml").write_text("base: a.yaml\\nlr: 0.2\\n")
        >>> read_config(folder / "b.yaml")
        {'lr': 0.2, 'seed': 0}
    """
    path = Path(path)
    cfg = yaml.safe_load(path.read_text()) or {}
    base = cfg.pop("base", None)
    if base is None:
        return cfg
    merged = read_config(path.parent / base)
    unknown = set(cfg) - set(merged)
    if unknown:
        raise SystemExit(f"{path}: unknown config entries {sorted(unknown)}")
    return merged | cfg


def load_config(argv: list[str], default: str | Path) -> dict[str, Any]:
    """The config of a recipe run from its command-line arguments.

    Args:
        argv (list of str): ``key=value`` arguments; ``config=<file>`` replaces ``default``, ``resume=<dir>`` reloads
            ``<dir>/config.yaml``.
        default (str or Path): the recipe's default YAML config.

    Returns:
        the config, with ``cfg["resume"]`` the run directory to resume or ``None``.

    Raises:
        SystemExit: for an argument without ``=`` or a key the config does not have.

    Examples:
        >>> import tempfile, pathlib
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "c.yaml"
        >>> _ = path.write_text("lr: 0.1\\nnet: {hidden: [64], act: relu}\\n")
        >>> load_config(["lr=0.3", "net.hidden=[32,32]"], path)
        {'lr': 0.3, 'net': {'hidden': [32, 32], 'act': 'relu'}, 'resume': None}
    """
    overrides = {}
    for arg in argv:
        if "=" not in arg:
            raise SystemExit(f"arguments are key=value overrides, got {arg!r}")
        key, value = arg.split("=", 1)
        overrides[key] = yaml.safe_load(value)
    if "resume" in overrides:
        cfg = yaml.safe_load((Path(overrides["resume"]) / "config.yaml").read_text())
        cfg.update({k: v for k, v in overrides.items() if k != "resume"})
        cfg["resume"] = overrides["resume"]
        return cfg
    cfg = read_config(overrides.pop("config", default))
    for key, value in overrides.items():
        node, *path = key.split(".")
        if node not in cfg:
            raise SystemExit(f"unknown config entry {node!r}; known: {sorted(cfg)}")
        if path:
            if not isinstance(cfg[node], dict) or len(path) != 1 or path[0] not in cfg[node]:
                known = sorted(cfg[node]) if isinstance(cfg[node], dict) else []
                raise SystemExit(f"unknown config entry {key!r}; {node!r} has {known}")
            cfg[node][path[0]] = value
        else:
            cfg[node] = value
    cfg["resume"] = None
    return cfg
