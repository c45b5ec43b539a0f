"""Checkpoints that are never half written: a new file or folder replaces the old one only once it is complete."""

from __future__ import annotations

import csv
import os
import shutil
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

__all__ = ["write_csv_atomically", "write_file_atomically", "write_folder_atomically"]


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


def write_file_atomically(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` to write a temporary file next to ``path``, then swap it in for ``path``.

    An interruption or an error during ``write`` (a full disk, say) leaves the previous ``path`` untouched and
    removes the temporary file.

    Args:
        path (str or Path): the file to (re)place.
        write (callable): ``write(tmp: Path)`` writes the new content to ``tmp``.

    Returns:
        ``path`` as a Path.

    Examples:
        >>> import tempfile, pathlib, torch
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "goals.pt"
        >>> _ = write_file_atomically(path, lambda tmp: torch.save([torch.zeros(2)], tmp))
        >>> def broken(tmp):
        ...     tmp.write_bytes(b"half")
        ...     raise OSError("disk full")
        >>> try:
        ...     _ = write_file_atomically(path, broken)
        ... except OSError:
        ...     pass
        >>> torch.load(path), sorted(p.name for p in path.parent.iterdir())
        ([tensor([0., 0.])], ['goals.pt'])
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def write_csv_atomically(path: str | Path, fieldnames: Sequence[str], rows: Iterable[Mapping]) -> Path:
    """Write a header and ``rows`` (dicts) as a CSV file that replaces ``path`` only once it is complete.

    Args:
        path (str or Path): the file.
        fieldnames (sequence of str): the columns, in order.
        rows (iterable of dict): one dict per row.

    Returns:
        ``path`` as a Path.

    Examples:
        >>> import tempfile, pathlib
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "metrics.csv"
        >>> print(write_csv_atomically(path, ["cycle", "loss"], [{"cycle": 1, "loss": 0.5}]).read_text(), end="")
        cycle,loss
        1,0.5
    """

    def write(tmp: Path) -> None:
        with tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(fieldnames))
            writer.writeheader()
            writer.writerows(rows)

    return write_file_atomically(path, write)
