"""Checkpoints that are never half written: a new checkpoint folder replaces the old one only once it is complete."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

__all__ = ["write_folder_atomically"]


def write_folder_atomically(folder: str | Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` to fill a temporary folder next to ``folder``, then swap it in for ``folder``.

    An interruption during ``write`` leaves the previous ``folder`` untouched; one during the swap leaves it as
    ``<folder>.old`` next to the new one, which a later call cleans up.

    Args:
        folder (str or Path): the checkpoint folder to (re)place.
        write (callable): ``write(tmp: Path)`` writes the checkpoint's files into ``tmp``.

    Returns:
        ``folder`` as a Path.

    Examples:
        >>> import tempfile, pathlib
        >>> folder = pathlib.Path(tempfile.mkdtemp()) / "checkpoint"
        >>> _ = write_folder_atomically(folder, lambda tmp: (tmp / "state.txt").write_text("1"))
        >>> _ = write_folder_atomically(folder, lambda tmp: (tmp / "state.txt").write_text("2"))
        >>> (folder / "state.txt").read_text(), sorted(p.name for p in folder.parent.iterdir())
        ('2', ['checkpoint'])
    """
    folder = Path(folder)
    tmp, old = folder.with_name(folder.name + ".tmp"), folder.with_name(folder.name + ".old")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    write(tmp)
    if folder.exists():
        if old.exists():
            shutil.rmtree(old)
        folder.rename(old)
    tmp.rename(folder)
    if old.exists():
        shutil.rmtree(old)
    return folder
