"""dcg.harness.checkpoint: a checkpoint file or folder is replaced only once the new one is complete, and run files are
read as tensors and plain containers only, naming what is wrong with them."""

import os
import pickle
import re

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from dcg.harness.checkpoint import (
    CheckpointError,
    check_dump,
    checkpoint_folders,
    file_sizes,
    load_plain,
    write_file_atomically,
    write_folder_atomically,
)
from dcg.samplers import HindsightSampler


def test_replaces_the_folder(tmp_path):
    folder = tmp_path / "checkpoint"
    write_folder_atomically(folder, lambda tmp: (tmp / "a.txt").write_text("1"))
    write_folder_atomically(folder, lambda tmp: (tmp / "b.txt").write_text("2"))
    assert sorted(p.name for p in folder.iterdir()) == ["b.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint"]


def test_an_interrupted_write_keeps_the_previous_checkpoint(tmp_path):
    folder = tmp_path / "checkpoint"
    write_folder_atomically(folder, lambda tmp: (tmp / "state.txt").write_text("good"))

    def crash(tmp):
        (tmp / "state.txt").write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_folder_atomically(folder, crash)
    assert (folder / "state.txt").read_text() == "good"
    write_folder_atomically(folder, lambda tmp: (tmp / "state.txt").write_text("next"))  # the leftover tmp is cleared
    assert (folder / "state.txt").read_text() == "next"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint"]


def test_a_leftover_old_folder_is_cleaned_up(tmp_path):
    folder = tmp_path / "checkpoint"
    write_folder_atomically(folder, lambda tmp: (tmp / "state.txt").write_text("1"))
    (tmp_path / "checkpoint.old").mkdir()  # as left by a crash between the two renames
    write_folder_atomically(folder, lambda tmp: (tmp / "state.txt").write_text("2"))
    assert (folder / "state.txt").read_text() == "2" and not (tmp_path / "checkpoint.old").exists()


def test_a_failed_file_write_keeps_the_previous_file(tmp_path):
    path = tmp_path / "initial_goals.pt"
    write_file_atomically(path, lambda tmp: tmp.write_text("good"))

    def disk_full(tmp):
        tmp.write_text("ha")  # what a full disk leaves: a truncated file
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        write_file_atomically(path, disk_full)
    assert path.read_text() == "good"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["initial_goals.pt"]
    write_file_atomically(path, lambda tmp: tmp.write_text("next"))
    assert path.read_text() == "next"


# -- reading: plain data only, damaged files named ---------------------------------------------------------------
class _RunsCode:
    """Unpickling it would call ``os.makedirs(marker)``: what a malicious checkpoint does."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.makedirs, (self.marker,))


def test_load_plain_reads_tensors_and_containers(tmp_path):
    state = {"cycle": 3, "w": torch.arange(3.0), "rng": torch.Generator().get_state(), "nested": [{"a": (1, 2.5)}]}
    torch.save(state, tmp_path / "state.pt")
    loaded = load_plain(tmp_path / "state.pt")
    assert loaded["cycle"] == 3 and torch.equal(loaded["w"], state["w"]) and loaded["nested"] == [{"a": (1, 2.5)}]


def test_load_plain_refuses_a_pickle_that_would_run_code(tmp_path):
    marker = tmp_path / "ran"
    torch.save({"cycle": 3, "x": _RunsCode(marker)}, tmp_path / "state.pt")
    with pytest.raises(CheckpointError, match=r"state\.pt holds objects other than tensors.*could run code"):
        load_plain(tmp_path / "state.pt")
    assert not marker.exists()


@pytest.mark.parametrize("cut", [0, 100, -10])
def test_load_plain_names_a_truncated_file(tmp_path, cut):
    torch.save({"w": torch.zeros(1000)}, tmp_path / "full.pt")
    data = (tmp_path / "full.pt").read_bytes()
    (tmp_path / "state.pt").write_bytes(data[:cut])
    with pytest.raises(CheckpointError, match=r"state\.pt is truncated or damaged"):
        load_plain(tmp_path / "state.pt")
    with pytest.raises(CheckpointError, match=r"nothing\.pt is missing"):
        load_plain(tmp_path / "nothing.pt")


def _buffer_dump(folder):
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(10), sampler=HindsightSampler(), batch_size=2)
    data = TensorDict(
        {"x": torch.arange(4.0), "collector": {"traj_ids": torch.zeros(4, dtype=torch.long)}}, batch_size=[4]
    )
    buffer.extend(data)
    buffer.dumps(folder)
    return buffer


def test_check_dump_passes_a_dump_and_names_what_is_wrong(tmp_path):
    dump = tmp_path / "buffer"
    _buffer_dump(dump)
    sizes = file_sizes(dump)
    assert "prefetch.pkl" in sizes and "sampler/hindsight_sampler.pt" in sizes
    check_dump(dump, sizes)
    check_dump(dump)  # without the sizes recorded (a checkpoint from before they were)

    memmap = next(p for p in dump.rglob("*.memmap"))
    memmap.write_bytes(memmap.read_bytes()[:-4])  # truncated
    with pytest.raises(CheckpointError, match=rf"{memmap.name} has \d+ bytes, \d+ when it was written: truncated"):
        check_dump(dump, sizes)


@pytest.mark.parametrize(
    "name", ["prefetch.pkl", "sampler/hindsight_sampler.pt", "transform.t", "storage/extra.pickle"]
)
def test_check_dump_refuses_files_that_would_run_code(tmp_path, name):
    dump, marker = tmp_path / "buffer", tmp_path / "ran"
    _buffer_dump(dump)
    if name.endswith((".pt", ".t")):
        torch.save({"x": _RunsCode(marker)}, dump / name)
    else:
        (dump / name).write_bytes(pickle.dumps(_RunsCode(marker)))
    with pytest.raises(CheckpointError, match=re.escape(name.split("/")[-1]) + ".*(could run code|refused)"):
        check_dump(dump)
    assert not marker.exists()


def test_checkpoint_folders_newest_first(tmp_path):
    assert checkpoint_folders(tmp_path / "none") == []
    for name in ("checkpoint.cycle2", "checkpoint.cycle10", "checkpoint.old", "checkpoint.tmp", "checkpoints"):
        (tmp_path / name).mkdir()
    (tmp_path / "checkpoint.cycle4").write_text("a file, not a checkpoint")
    assert [p.name for p in checkpoint_folders(tmp_path)] == [
        "checkpoint.old",
        "checkpoint.cycle10",
        "checkpoint.cycle2",
    ]


def test_keep_as_keeps_the_previous_folder(tmp_path):
    folder, kept = tmp_path / "checkpoint", tmp_path / "checkpoint.cycle1"
    write_folder_atomically(folder, lambda tmp: (tmp / "state.txt").write_text("1"))
    kept.mkdir()  # left from an earlier run of the same step: replaced
    write_folder_atomically(folder, lambda tmp: (tmp / "state.txt").write_text("2"), keep_as=kept)
    assert (folder / "state.txt").read_text() == "2" and (kept / "state.txt").read_text() == "1"
