"""dcg.checkpoint: a checkpoint file or folder is replaced only once the new one is complete."""

import pytest

from dcg.checkpoint import write_file_atomically, write_folder_atomically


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
