"""A run folder that two processes never write at once, that a full disk does not damage, and from which nothing a
person may want is deleted.

* :class:`FolderLock`: a lock file in a folder (a run's, a sweep's), created atomically (``O_EXCL``, which NFS
  keeps too) and holding who took it: host, process id and its start time, the command, when. A second taker is
  refused with :class:`FolderLockedError` naming the holder. A lock whose holder is gone is *stale* and taken over
  (the log says so): on the same host when its process no longer runs (or its id now names another process); on
  another host when the holder has not refreshed it (the holder touches it every :data:`HEARTBEAT_S` s) for
  :data:`STALE_S` s, as after that node was lost.
* :func:`check_space` and :func:`disk_full_error`: a write that would not fit, or that hit a full disk (``ENOSPC``,
  ``EDQUOT``), as one line naming the folder, the space needed and the space free.
* :func:`move_aside`: a folder renamed to ``<name>.<why>-<time>`` next to it, instead of deleted.
"""

from __future__ import annotations

import atexit
import errno
import json
import logging
import os
import shutil
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

from dcg.harness.checkpoint import CheckpointError
from dcg.harness.config import ConfigError

__all__ = [
    "DiskFullError",
    "FolderLock",
    "FolderLockedError",
    "check_space",
    "disk_full_error",
    "folder_size",
    "move_aside",
]

HEARTBEAT_S = 10.0  # how often a lock's holder refreshes it (its modification time)
STALE_S = 60.0  # a lock from another host not refreshed for this long is stale
FULL_DISK = (errno.ENOSPC, errno.EDQUOT)

logger = logging.getLogger(__name__)


class FolderLockedError(ConfigError):
    """Another live process holds the folder's lock."""


class DiskFullError(CheckpointError):
    """A write that found the disk full (``ENOSPC``, its :attr:`errno`); the message names the folder and the space
    needed. A :class:`~dcg.harness.checkpoint.CheckpointError`: a recipe ends on it with that one line."""

    def __init__(self, message: str, errno: int = errno.ENOSPC) -> None:
        super().__init__(message)
        self.errno = errno


def _process_start(pid: int) -> str | None:
    """The start time of process ``pid`` (Linux: ``/proc/<pid>/stat``'s 22nd field, in clock ticks since boot), or
    ``None`` where it cannot be read."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rpartition(")")[2].split()[19]  # after the command name, which may hold spaces


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


class FolderLock:
    """A lock file that one process at a time holds, with a stale one (of a killed process, a lost node) taken over.

    Args:
        path (str or Path): the lock file (its folder must exist), as ``<run folder>/.lock``.
        what (str): what the lock guards, for the messages (``"out=results/her/crossgrid_targets_s0"``).

    Keyword Args:
        advice (str): the end of the refusal's message: what to do instead. Default: wait for the holder to end.

    Examples:
        >>> import tempfile, pathlib
        >>> folder = pathlib.Path(tempfile.mkdtemp())
        >>> lock = FolderLock(folder / ".lock", "out=run").acquire()
        >>> (folder / ".lock").exists()
        True
        >>> lock.release()
        >>> (folder / ".lock").exists()
        False
    """

    def __init__(self, path: str | Path, what: str, *, advice: str = "wait for it to end") -> None:
        self.path, self.what, self.advice = Path(path), what, advice
        self._stop: threading.Event | None = None
        self._mine: dict[str, Any] | None = None

    def holder(self) -> dict[str, Any] | None:
        """Who holds the lock (``host``, ``pid``, ``start``, ``command``, ``since``), ``{}`` for a lock being written,
        ``None`` when there is none."""
        try:
            text = self.path.read_text()
        except FileNotFoundError:
            return None
        try:
            holder = json.loads(text)
        except ValueError:
            return {}
        return holder if isinstance(holder, dict) else {}

    def stale(self, holder: dict[str, Any]) -> str | None:
        """Why the lock held by ``holder`` (:meth:`holder`) is stale, or ``None`` while its holder may be writing."""
        try:
            age = time.time() - self.path.stat().st_mtime
        except FileNotFoundError:
            return "it is gone"
        if holder.get("host") == socket.gethostname() and isinstance(holder.get("pid"), int):
            pid = holder["pid"]
            if not _alive(pid):
                return f"process {pid} no longer runs"
            start = _process_start(pid)
            if start is not None and holder.get("start") is not None and start != holder["start"]:
                return f"process {pid} no longer runs (that id is another process's now)"
            return None
        if age > STALE_S:  # another host's holder (or a lock never finished): its heartbeat stopped
            return f"it was last refreshed {age:.0f} s ago (its holder refreshes it every {HEARTBEAT_S:g} s)"
        return None

    def _describe(self, holder: dict[str, Any]) -> str:
        if not holder:
            return "a process that is taking it now"
        return (
            f"process {holder.get('pid')} on {holder.get('host')} since {holder.get('since')} ({holder.get('command')})"
        )

    def _mine_now(self, holder: dict[str, Any] | None) -> bool:
        me = {"host": socket.gethostname(), "pid": os.getpid()}
        return bool(holder) and all(holder.get(k) == v for k, v in me.items())

    def acquire(self) -> FolderLock:
        """Takes the lock, taking over a stale one (logged as a warning), and refreshes it until :meth:`release`.

        A lock that this same process holds already (a folder opened again in one process) is taken over without a
        word.

        Returns:
            the lock itself.

        Raises:
            FolderLockedError: if another live process holds it; the message names the folder, the holder and the
                lock file.
        """
        for _ in range(5):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = self.holder()
                if holder is None:  # released meanwhile
                    continue
                reason = None if self._mine_now(holder) else self.stale(holder)
                if reason is None and not self._mine_now(holder):
                    raise FolderLockedError(
                        f"{self.what}: another process writes there: {self._describe(holder)}; its lock: "
                        f"{self.path}; {self.advice}"
                    ) from None
                aside = self.path.with_name(f"{self.path.name}.stale-{os.getpid()}")
                try:
                    os.rename(self.path, aside)  # one taker wins; the others find its new lock
                except FileNotFoundError:
                    continue
                aside.unlink(missing_ok=True)
                if reason is not None:
                    logger.warning(
                        "%s: took over the stale lock %s of %s: %s",
                        self.what,
                        self.path,
                        self._describe(holder),
                        reason,
                    )
                continue
            self._mine = {
                "host": socket.gethostname(),
                "pid": os.getpid(),
                "start": _process_start(os.getpid()),
                "command": " ".join([Path(sys.argv[0]).name if sys.argv and sys.argv[0] else "python", *sys.argv[1:]]),
                "since": time.strftime("%Y-%m-%d %H:%M:%S"),
            }
            with os.fdopen(fd, "w") as f:
                json.dump(self._mine, f)
            self._stop = threading.Event()
            threading.Thread(target=self._heartbeat, args=(self._stop,), daemon=True).start()
            atexit.register(self.release)
            return self
        raise FolderLockedError(f"{self.what}: its lock {self.path} changes hands too fast to take; try again")

    def _heartbeat(self, stop: threading.Event) -> None:
        while not stop.wait(HEARTBEAT_S):
            try:
                os.utime(self.path)
            except OSError:
                pass

    def release(self) -> None:
        """Stops refreshing the lock and removes it, if this process still holds it; a no-op otherwise."""
        if self._stop is not None:
            self._stop.set()
            self._stop = None
        if self._mine is not None and self._mine_now(self.holder()):
            self.path.unlink(missing_ok=True)
        self._mine = None
        atexit.unregister(self.release)

    def wait(self, timeout: float, every: float = 1.0) -> bool:
        """Waits until nobody else holds the lock (none, this process's, or a stale one), at most ``timeout`` s.

        Returns:
            whether it is free now.
        """
        end = time.time() + timeout
        while True:
            holder = self.holder()
            if holder is None or self._mine_now(holder) or self.stale(holder) is not None:
                return True
            if time.time() >= end:
                return False
            time.sleep(every)


def _used(stat: os.stat_result) -> int:
    blocks = getattr(stat, "st_blocks", None)  # what the file takes on disk: a sparse one takes less than its size
    return stat.st_size if blocks is None else min(stat.st_size, blocks * 512)


def folder_size(path: str | Path) -> int:
    """The disk space that the files under ``path`` take, in bytes (``0`` if it does not exist)."""
    path = Path(path)
    if path.is_file():
        return _used(path.stat())
    return sum(_used(p.stat()) for p in path.rglob("*") if p.is_file()) if path.is_dir() else 0


def _size(n: float) -> str:
    """``n`` bytes in a few characters: ``"12 kB"``, ``"3.4 MB"``, ``"1.2 GB"``."""
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n:.0f} B"


def disk_full_error(error: OSError, folder: str | Path, what: str, need: int, kept: str) -> DiskFullError:
    """A write's ``ENOSPC`` (or ``EDQUOT``) ``error`` as one line naming the folder, the space needed and free.

    Args:
        error (OSError): the write's error.
        folder (str or Path): the folder written to.
        what (str): what was written (``"checkpoint/ of cycle 4"``).
        need (int): about how many bytes it needs.
        kept (str): what is left intact, and how to go on (``"the previous checkpoint ... : resume=..."``).

    Examples:
        >>> import errno
        >>> error = disk_full_error(OSError(errno.ENOSPC, "No space left on device"), "/tmp", "x", 2_000_000, "y")
        >>> str(error).split(":")[0], "needs about 2.0 MB" in str(error)
        ('/tmp', True)
    """
    try:
        free = _size(shutil.disk_usage(folder).free)
    except OSError:
        free = "? bytes"
    return DiskFullError(
        f"{folder}: the disk is full ({os.strerror(error.errno)}): {what} needs about {_size(need)}, {free} free; "
        f"{kept}",
        error.errno,
    )


def check_space(folder: str | Path, need: int, what: str, kept: str) -> None:
    """Refuses a write of about ``need`` bytes to ``folder`` that the free space there cannot hold, before it starts.

    A check first, since a full disk does not always answer with ``ENOSPC``: a memory-mapped file (a replay buffer's
    storage) written on a full disk ends its process with a bus error (SIGBUS) instead.

    Args:
        folder (str or Path): the folder to write in.
        need (int): about how many bytes the write takes.
        what (str), kept (str): as for :func:`disk_full_error`.

    Raises:
        DiskFullError: if the free space is under ``need``.
    """
    if need > 0 and shutil.disk_usage(folder).free < need:
        raise disk_full_error(OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)), folder, what, need, kept)


def move_aside(folder: str | Path, why: str) -> Path:
    """Renames ``folder`` to ``<folder>.<why>-<YYYYmmdd-HHMMSS>`` next to it (a number added if taken).

    Args:
        folder (str or Path): the folder to keep out of the way.
        why (str): a word for the new name (``"unreadable"``).

    Returns:
        its new path.

    Examples:
        >>> import tempfile, pathlib
        >>> run = pathlib.Path(tempfile.mkdtemp())
        >>> (run / "checkpoint").mkdir()
        >>> move_aside(run / "checkpoint", "unreadable").name.startswith("checkpoint.unreadable-")
        True
    """
    folder = Path(folder)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    target = folder.with_name(f"{folder.name}.{why}-{stamp}")
    n = 2
    while target.exists():
        target, n = folder.with_name(f"{folder.name}.{why}-{stamp}-{n}"), n + 1
    folder.rename(target)
    return target
