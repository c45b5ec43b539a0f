"""dcg.harness.safe_folder and its use in dcg.harness.run_folder: one process at a time writes a run folder (a second is
refused with one line, the lock of a killed one is taken over and logged), a checkpoint that meets a full disk fails
with one line and leaves the previous checkpoint and metrics.csv as they were, and an unreadable checkpoint is moved
aside."""

import errno
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

import dcg.harness.safe_folder as safe_folder
from dcg.harness.checkpoint import CheckpointError, load_plain
from dcg.harness.run_folder import LOCK_FILE, RunFolder
from dcg.harness.safe_folder import DiskFullError, FolderLock, FolderLockedError, move_aside

COLUMNS = ["cycle", "env_steps", "loss"]
HOLD = """
import sys, time
from dcg.harness.run_folder import RunFolder
run = RunFolder.start({"out": sys.argv[1], "resume": None, "seed": 0}, ["cycle"], step="cycle")
print("held", flush=True)
time.sleep(600)
"""


def _cfg(tmp_path, **extra) -> dict:
    return {"out": str(tmp_path / "run"), "resume": None, "seed": 3} | extra


@pytest.fixture
def holder(tmp_path):
    """A process that holds the run folder ``tmp_path / "run"`` (RunFolder.start) until it is killed."""
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(tmp_path / "run")], stdout=subprocess.PIPE, text=True, env=os.environ.copy()
    )
    assert proc.stdout.readline() == "held\n"
    yield proc
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def test_a_second_process_on_a_run_folder_is_refused_with_one_line(tmp_path, holder):
    out = tmp_path / "run"
    before = sorted(p.name for p in out.iterdir())
    with pytest.raises(FolderLockedError, match=rf"out={out}: another process writes there: process {holder.pid} on "):
        RunFolder.start(_cfg(tmp_path) | {"resume": str(out)}, COLUMNS, step="cycle")
    recipe = Path(__file__).parents[2] / "recipes" / "her.py"
    done = subprocess.run(
        [sys.executable, str(recipe), f"out={out}", "cycles=1"], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr
    line = done.stderr.strip().splitlines()[-1]
    assert line.startswith(f"her.py: error: out={out}: another process writes there: process {holder.pid}"), line
    assert f"its lock: {out / LOCK_FILE}; wait for it to end, or pick another out=" in line
    assert sorted(p.name for p in out.iterdir()) == before  # nothing written


def test_the_lock_of_a_killed_process_is_taken_over_and_logged(tmp_path, holder, caplog):
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    assert (tmp_path / "run" / LOCK_FILE).exists()  # left behind
    with caplog.at_level(logging.WARNING, logger="dcg.harness.safe_folder"):
        run = RunFolder.start(_cfg(tmp_path) | {"out": str(tmp_path / "run2")}, COLUMNS, step="cycle")  # another
        assert not caplog.text
        lock = FolderLock(tmp_path / "run" / LOCK_FILE, "out=run").acquire()
    assert f"out=run: took over the stale lock {tmp_path / 'run' / LOCK_FILE} of process {holder.pid} on" in caplog.text
    assert f"process {holder.pid} no longer runs" in caplog.text
    assert json.loads(lock.path.read_text())["pid"] == os.getpid()
    lock.release()
    run.close()
    assert not lock.path.exists() and not (run.path / LOCK_FILE).exists()


def _write_lock(path: Path, age: float, **holder) -> None:
    path.write_text(json.dumps({"host": "elsewhere", "pid": 1, "since": "then", "command": "her.py"} | holder))
    os.utime(path, (time.time() - age, time.time() - age))


def test_another_hosts_lock_is_stale_once_its_heartbeat_stops(tmp_path, caplog):
    path = tmp_path / LOCK_FILE
    _write_lock(path, age=safe_folder.STALE_S / 2)  # refreshed a while ago: its holder may be writing
    with pytest.raises(FolderLockedError, match="process 1 on elsewhere since then"):
        FolderLock(path, "out=run").acquire()
    _write_lock(path, age=safe_folder.STALE_S + 1)  # a lost node's
    with caplog.at_level(logging.WARNING, logger="dcg.harness.safe_folder"):
        lock = FolderLock(path, "out=run").acquire()
    assert "it was last refreshed 61 s ago" in caplog.text
    lock.release()


def test_a_lock_whose_process_id_is_another_process_now_is_stale(tmp_path):
    path = tmp_path / LOCK_FILE
    _write_lock(path, age=0, host=socket.gethostname(), pid=os.getppid(), start="1")  # alive, but started later
    lock = FolderLock(path, "out=run")
    assert lock.stale(lock.holder()) == f"process {os.getppid()} no longer runs (that id is another process's now)"


def test_the_holder_refreshes_its_lock(tmp_path, monkeypatch):
    monkeypatch.setattr(safe_folder, "HEARTBEAT_S", 0.05)
    lock = FolderLock(tmp_path / LOCK_FILE, "out=run").acquire()
    os.utime(lock.path, (0, 0))
    time.sleep(0.5)
    assert time.time() - lock.path.stat().st_mtime < 5
    lock.release()


def _buffer() -> TensorDictReplayBuffer:
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(10), batch_size=2)
    buffer.extend(TensorDict({"x": torch.arange(4.0)}, batch_size=[4]))
    return buffer


class FullDisk:
    """A buffer whose dump writes some bytes, then finds the disk full."""

    def dumps(self, path):
        Path(path).mkdir(parents=True)
        (Path(path) / "part.memmap").write_bytes(bytes(1000))
        raise OSError(errno.ENOSPC, "No space left on device")


def test_a_checkpoint_on_a_full_disk_fails_with_one_line_and_keeps_the_previous_one(tmp_path):
    run = RunFolder.start(_cfg(tmp_path), COLUMNS, step="cycle")
    for cycle in (1, 2):
        run.log({"cycle": cycle, "env_steps": 10 * cycle, "loss": 0.5})
        run.save_checkpoint({"cycle": cycle}, buffer=_buffer(), files={"history.pt": list(range(cycle))})
    metrics = (run.path / "metrics.csv").read_text()
    state = (run.checkpoint_dir / "state.pt").read_bytes()
    size = safe_folder.folder_size(run.checkpoint_dir)
    with pytest.raises(DiskFullError) as error:
        run.save_checkpoint({"cycle": 3}, buffer=FullDisk(), files={"history.pt": [0, 1, 2]})
    message = str(error.value)
    assert isinstance(error.value, CheckpointError) and error.value.errno == errno.ENOSPC and "\n" not in message
    assert message.startswith(f"{run.path}: the disk is full (No space left on device): the checkpoint of cycle 3 ")
    assert (
        f"needs about {safe_folder._size(size)}, " in message  # as much as the checkpoint before
        and " free; the previous checkpoint (cycle 2) and metrics.csv are " in message
    )
    assert message.endswith(f"intact: free some space, then resume={run.path} goes on from there")
    assert (run.path / "metrics.csv").read_text() == metrics and (run.checkpoint_dir / "state.pt").read_bytes() == state
    assert not (run.path / "checkpoint.tmp").exists()  # the part written is removed: its space back
    run.close()
    again = RunFolder.start(_cfg(tmp_path) | {"resume": str(run.path)}, COLUMNS, step="cycle")
    assert again.done == 2
    again.save_checkpoint({"cycle": 3}, buffer=_buffer(), files={"history.pt": [0, 1, 2]})  # space freed: goes on
    assert load_plain(again.checkpoint_dir / "state.pt")["cycle"] == 3
    again.close()


def test_a_checkpoint_that_cannot_fit_is_refused_before_it_is_written(tmp_path, monkeypatch):
    run = RunFolder.start(_cfg(tmp_path), COLUMNS, step="cycle")
    run.save_checkpoint({"cycle": 1}, buffer=_buffer())
    size, files = safe_folder.folder_size(run.checkpoint_dir), sorted(p.name for p in run.path.rglob("*"))
    usage = safe_folder.shutil.disk_usage(tmp_path)
    monkeypatch.setattr(safe_folder.shutil, "disk_usage", lambda path: usage._replace(free=size - 1))
    with pytest.raises(DiskFullError, match=f"checkpoint of cycle 2 needs about {safe_folder._size(size)}, "):
        run.save_checkpoint({"cycle": 2}, buffer=_buffer())
    assert sorted(p.name for p in run.path.rglob("*")) == files  # nothing written
    run.close()


def test_a_full_disk_in_a_history_file_is_named_too(tmp_path, monkeypatch):
    run = RunFolder.start(_cfg(tmp_path), COLUMNS, step="cycle")
    run.save_checkpoint({"cycle": 1}, files={"history.pt": [0]})

    def full(obj, path, *args, **kwargs):
        Path(path).write_bytes(b"half")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(torch, "save", full)
    with pytest.raises(DiskFullError, match=f"{run.path}: the disk is full .* the previous checkpoint \\(cycle 1\\)"):
        run.save_checkpoint({"cycle": 2}, files={"history.pt": [0, 1]})
    monkeypatch.undo()
    assert run.load("history.pt") == [0] and sorted(p.name for p in run.path.iterdir() if "tmp" in p.name) == []
    run.close()


def test_other_write_errors_are_not_called_a_full_disk(tmp_path):
    run = RunFolder.start(_cfg(tmp_path), COLUMNS, step="cycle")

    class Denied:
        def dumps(self, path):
            raise PermissionError(errno.EACCES, "Permission denied")

    with pytest.raises(PermissionError):
        run.save_checkpoint({"cycle": 1}, buffer=Denied())
    run.close()


def test_move_aside_never_overwrites(tmp_path):
    names = []
    for _ in range(3):
        (tmp_path / "checkpoint").mkdir()
        names.append(move_aside(tmp_path / "checkpoint", "unreadable").name)
    assert len(set(names)) == 3 and all(n.startswith("checkpoint.unreadable-") for n in names)
