"""recipes/her.py on a disk that fills up (a small tmpfs, where this machine lets the test mount one): the checkpoint
that does not fit fails with one line naming the folder and the space needed, the previous checkpoint and
metrics.csv are left whole, and a resume once space is freed ends with the metrics of an uninterrupted run."""

import shutil
import subprocess
import sys

import pytest

from dcg.harness.checkpoint import load_plain
from dcg.harness.safe_folder import DiskFullError, folder_size
from tests.recipes.recipe_files import RECIPES, load, metrics
from tests.recipes.test_her_recipe import TINY

SMALL = [*TINY, "buffer_size=3000"]  # a checkpoint of about 0.5 MB (the default buffer's is 140 MB)


@pytest.fixture
def small_disk(tmp_path):
    """A 32 MB tmpfs mounted for the test (root on Linux only; skipped elsewhere)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    if not sys.platform.startswith("linux") or shutil.which("mount") is None:
        pytest.skip("mounts a tmpfs: Linux only")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=32m", "tmpfs", str(mount)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(
            f"cannot mount a tmpfs here ({done.stderr.decode().strip()}); tests/test_safe_folder.py injects ENOSPC"
        )
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=False)


def test_a_full_disk_stops_a_run_with_one_line_and_a_resume_after_freeing_space_goes_on(tmp_path, small_disk):
    her = load("her")
    straight, out = tmp_path / "straight", small_disk / "run"
    her.main(["cycles=4", f"out={straight}", *SMALL])
    her.main(["cycles=2", f"out={out}", *SMALL])  # its checkpoint of cycle 2
    size = folder_size(out / "checkpoint")
    ballast = small_disk / "ballast"
    ballast.write_bytes(bytes(shutil.disk_usage(small_disk).free - size // 2))  # room for half a checkpoint
    rows = metrics(out)

    script = subprocess.run(  # one line on stderr, exit code 2
        [sys.executable, str(RECIPES / "her.py"), f"resume={out}", "cycles=4"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert script.returncode == 2 and "Traceback" not in script.stderr, script.stderr
    assert script.stderr.strip().splitlines()[-1].startswith(f"her.py: error: {out}: the disk is full")

    with pytest.raises(DiskFullError) as error:  # the same in this process, which keeps the folder's lock
        her.main([f"resume={out}", "cycles=4"])
    message = str(error.value)
    assert "\n" not in message and message.startswith(f"{out}: the disk is full (No space left on device): ")
    assert "the checkpoint of cycle 4 needs about " in message and "the previous checkpoint (cycle 2)" in message
    assert message.endswith(f"free some space, then resume={out} goes on from there")
    assert load_plain(out / "checkpoint" / "state.pt")["cycle"] == 2  # whole
    assert [int(r["cycle"]) for r in metrics(out)] == [1, 2, 3, 4] and metrics(out)[:2] == rows  # rows whole
    assert not (out / "checkpoint.tmp").exists()  # refused before it was written: a memmap on a full disk
    # would end the process with a bus error (SIGBUS), not ENOSPC

    ballast.unlink()  # space freed
    her.main([f"resume={out}", "cycles=4"])
    keys = [k for k in her.METRICS if k != "wall_s"]
    assert [{k: r[k] for k in keys} for r in metrics(out)] == [{k: r[k] for k in keys} for r in metrics(straight)]
    assert load_plain(out / "checkpoint" / "state.pt")["cycle"] == 4
