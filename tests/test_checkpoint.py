"""dcg.checkpoint: a checkpoint folder is replaced only once the new one is complete."""

import pytest

from dcg.checkpoint import write_folder_atomically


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
