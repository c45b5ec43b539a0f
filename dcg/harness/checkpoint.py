"""Checkpoints that are never half written, and run files read without running anyone's code.

Writing: a new file or folder replaces the old one only once it is complete (:func:`write_file_atomically`,
:func:`write_folder_atomically`, :func:`write_csv_atomically`). Reading: a run folder may come from someone else, and
unpickling can run any function, so :func:`load_plain` reads ``torch.save`` files with ``weights_only=True``
(tensors and plain containers only) and :func:`check_dump` vets a replay-buffer dump before TorchRL loads it; both
raise :class:`CheckpointError` naming the file and what is wrong with it. :func:`checkpoint_folders` lists a run
folder's checkpoints, newest first.
"""

from __future__ import annotations

import csv
import json
import os
import pickle
import re
import shutil
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

__all__ = [
    "CheckpointError",
    "check_dump",
    "checkpoint_folders",
    "file_sizes",
    "load_plain",
    "write_csv_atomically",
    "write_file_atomically",
    "write_folder_atomically",
]

_KEPT = re.compile(r"checkpoint\.([a-z_]+?)(\d+)")  # an older checkpoint kept next to checkpoint/: checkpoint.cycle8


class CheckpointError(RuntimeError):
    """A checkpoint or run file that cannot be read: missing, truncated or damaged, or holding more than data."""


def load_plain(path: str | Path, *, map_location: Any = None) -> Any:
    """``torch.load(path, weights_only=True)``: tensors and plain containers, never objects that run code.

    Args:
        path (str or Path): a file written by ``torch.save``.

    Keyword Args:
        map_location: as for ``torch.load``. Default ``None`` (where the tensors were saved).

    Returns:
        the loaded tensors and containers.

    Raises:
        CheckpointError: if the file is missing, truncated or damaged, or holds other objects (an object whose
            unpickling would call a function, say); the message names the file.

    Examples:
        >>> import os, tempfile, pathlib, torch
        >>> folder = pathlib.Path(tempfile.mkdtemp())
        >>> torch.save({"cycle": 3, "w": torch.zeros(2)}, folder / "state.pt")
        >>> load_plain(folder / "state.pt")["cycle"]
        3
        >>> class Evil:
        ...     def __reduce__(self):
        ...         return (os.makedirs, (str(folder / "pwned"),))
        >>> torch.save({"cycle": 3, "x": Evil()}, folder / "evil.pt")
        >>> try:
        ...     load_plain(folder / "evil.pt")
        ... except CheckpointError as error:
        ...     print("refused:", "could run code" in str(error), (folder / "pwned").exists())
        refused: True False
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path} is missing")
    try:
        return torch.load(path, weights_only=True, map_location=map_location)
    except pickle.UnpicklingError as error:
        lines = [line.strip() for line in str(error).splitlines() if "GLOBAL" in line or "global" in line]
        detail = lines[0] if lines else str(error).splitlines()[0]
        raise CheckpointError(
            f"{path} holds objects other than tensors and plain containers ({detail}); refused: loading them "
            "could run code"
        ) from None
    except Exception as error:  # torch's zip reader (RuntimeError), an empty file (EOFError), ...
        detail = str(error).split(". ")[0] or type(error).__name__
        raise CheckpointError(f"{path} is truncated or damaged ({detail})") from None


class _NoGlobals(pickle.Unpickler):
    """Unpickles plain data only: a pickle that names any class or function is refused."""

    def find_class(self, module: str, name: str) -> Any:
        raise pickle.UnpicklingError(f"it names {module}.{name}")


def file_sizes(folder: str | Path) -> dict[str, int]:
    """The size of every file under ``folder``, by its path relative to it (``/``-separated).

    Examples:
        >>> import tempfile, pathlib
        >>> folder = pathlib.Path(tempfile.mkdtemp())
        >>> (folder / "storage").mkdir()
        >>> _ = (folder / "storage" / "x.memmap").write_bytes(b"1234")
        >>> file_sizes(folder)
        {'storage/x.memmap': 4}
    """
    folder = Path(folder)
    return {p.relative_to(folder).as_posix(): p.stat().st_size for p in sorted(folder.rglob("*")) if p.is_file()}


def check_dump(folder: str | Path, sizes: Mapping[str, int] | None = None) -> None:
    """Checks a replay-buffer dump (``buffer.dumps(folder)``) before ``buffer.loads`` reads it.

    TorchRL's ``loads`` unpickles ``prefetch.pkl`` and tensordict's loader unpickles non-tensor sidecar files, so a
    dump from someone else could run code. Every file must be one that a dump of tensors holds: raw ``.memmap``
    arrays and ``.json`` metadata (read as such), ``.pt`` / ``.t`` files that load with ``weights_only=True``
    (:func:`load_plain`) and a ``prefetch.pkl`` of plain data only; and, where ``sizes`` (:func:`file_sizes` at
    save time) is given, no file may be missing, added or of another size (a truncated copy).

    Args:
        folder (str or Path): the dump.
        sizes (dict of str to int, optional): the files and sizes the dump had when it was written.

    Raises:
        CheckpointError: naming the first file that is missing, truncated, unexpected or unsafe.

    Examples:
        >>> import pickle, tempfile, pathlib
        >>> folder = pathlib.Path(tempfile.mkdtemp()) / "buffer"  # as buffer.dumps(folder) writes it
        >>> (folder / "storage").mkdir(parents=True)
        >>> _ = (folder / "storage" / "x.memmap").write_bytes(bytes(16))
        >>> _ = (folder / "storage" / "meta.json").write_text('{"shape": [4]}')
        >>> _ = (folder / "prefetch.pkl").write_bytes(pickle.dumps({"version": 1, "queue": ()}))
        >>> sizes = file_sizes(folder)
        >>> check_dump(folder, sizes)  # fine
        >>> _ = (folder / "prefetch.pkl").write_bytes(pickle.dumps(print))  # names a function
        >>> try:
        ...     check_dump(folder)
        ... except CheckpointError as error:
        ...     print("refused:", "prefetch.pkl" in str(error))
        refused: True
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise CheckpointError(f"{folder} is missing")
    found = {}
    for path in sorted(folder.rglob("*")):
        if path.is_symlink():
            raise CheckpointError(f"{path} is a link; a buffer dump holds plain files only")
        if path.is_dir():
            continue
        found[path.relative_to(folder).as_posix()] = path.stat().st_size
        if path.suffix == ".memmap":
            continue
        if path.suffix == ".json":
            try:
                json.loads(path.read_text())
            except (ValueError, UnicodeDecodeError) as error:
                raise CheckpointError(f"{path} is truncated or damaged ({error})") from None
        elif path.suffix in (".pt", ".t"):
            load_plain(path)
        elif path.name == "prefetch.pkl":
            try:
                with path.open("rb") as f:
                    _NoGlobals(f).load()
            except pickle.UnpicklingError as error:
                raise CheckpointError(
                    f"{path} holds more than plain data ({error}); refused: loading it could run code"
                ) from None
            except Exception as error:
                raise CheckpointError(f"{path} is truncated or damaged ({type(error).__name__})") from None
        else:
            raise CheckpointError(f"{path} is not a file of a buffer dump of tensors; refused: it could hold code")
    for name, size in (sizes or {}).items():
        if name not in found:
            raise CheckpointError(f"{folder / name} is missing")
        if found[name] != size:
            raise CheckpointError(f"{folder / name} has {found[name]} bytes, {size} when it was written: truncated")
    extra = sorted(set(found) - set(sizes)) if sizes is not None else []
    if extra:
        raise CheckpointError(f"{folder / extra[0]} was not part of the dump when it was written")


def checkpoint_folders(run_dir: str | Path) -> list[Path]:
    """A run folder's checkpoint folders, newest first.

    ``checkpoint/`` (the newest), then ``checkpoint.old/`` (the previous one, left only by an interruption between
    the two renames of :func:`write_folder_atomically`), then the older checkpoints kept next to them,
    ``checkpoint.<step><n>/`` (``checkpoint.cycle8/``), by ``n`` descending. ``checkpoint.tmp/``, one being
    written, is never listed.

    Args:
        run_dir (str or Path): the run folder.

    Returns:
        the folders that exist, newest first.

    Examples:
        >>> import tempfile, pathlib
        >>> run = pathlib.Path(tempfile.mkdtemp())
        >>> for name in ("checkpoint", "checkpoint.cycle8", "checkpoint.cycle10", "checkpoint.tmp"):
        ...     (run / name).mkdir()
        >>> [p.name for p in checkpoint_folders(run)]
        ['checkpoint', 'checkpoint.cycle10', 'checkpoint.cycle8']
    """
    run_dir = Path(run_dir)
    newest = [run_dir / name for name in ("checkpoint", "checkpoint.old") if (run_dir / name).is_dir()]
    kept = []
    for path in run_dir.glob("checkpoint.*"):
        match = _KEPT.fullmatch(path.name)
        if match and path.is_dir():
            kept.append((int(match.group(2)), path.name, path))
    return newest + [path for *_, path in sorted(kept, reverse=True)]


def write_folder_atomically(
    folder: str | Path, write: Callable[[Path], None], *, keep_as: str | Path | None = None
) -> Path:
    """Call ``write(tmp)`` to fill a temporary folder next to ``folder``, then swap it in for ``folder``.

    An interruption during ``write`` leaves the previous ``folder`` untouched; one during the swap leaves it as
    ``<folder>.old`` (or ``keep_as``) next to the new one, which a later call cleans up.

    Args:
        folder (str or Path): the checkpoint folder to (re)place.
        write (callable): ``write(tmp: Path)`` writes the checkpoint's files into ``tmp``.

    Keyword Args:
        keep_as (str or Path, optional): where the previous ``folder`` is kept (renamed), instead of deleted;
            an existing folder there is replaced.

    Returns:
        ``folder`` as a Path.

    Examples:
        >>> import tempfile, pathlib
        >>> folder = pathlib.Path(tempfile.mkdtemp()) / "checkpoint"
        >>> _ = write_folder_atomically(folder, lambda tmp: (tmp / "state.txt").write_text("1"))
        >>> _ = write_folder_atomically(folder, lambda tmp: (tmp / "state.txt").write_text("2"))
        >>> (folder / "state.txt").read_text(), sorted(p.name for p in folder.parent.iterdir())
        ('2', ['checkpoint'])
        >>> kept = folder.with_name("checkpoint.cycle2")  # keep the previous one instead
        >>> _ = write_folder_atomically(folder, lambda tmp: (tmp / "state.txt").write_text("3"), keep_as=kept)
        >>> sorted(p.name for p in folder.parent.iterdir()), (kept / "state.txt").read_text()
        (['checkpoint', 'checkpoint.cycle2'], '2')
    """
    folder = Path(folder)
    tmp, old = folder.with_name(folder.name + ".tmp"), folder.with_name(folder.name + ".old")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    write(tmp)
    if folder.exists():
        previous = old if keep_as is None else Path(keep_as)
        if previous.exists():
            shutil.rmtree(previous)
        folder.rename(previous)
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
