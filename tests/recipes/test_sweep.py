"""recipes/sweep.py on Ray Tune, on local Ray with 2 CPUs and tiny runs: a 2 x 2 sweep completes and its runs are
the recipe's own (the same metrics.csv as ``python recipes/her.py``); a sweep whose trial process and then whose
driver are killed, run again, ends with the same files as an uninterrupted one; bad arguments stop it with one line
and exit code 2 before any trial starts."""

import csv
import datetime
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import torch

from tests.recipes.recipe_files import RECIPES, load, metrics
from tests.recipes.test_her_recipe import TINY

CYCLES = 10  # checkpoints every 2 cycles (TINY): a window to kill a run between two of them
SETTINGS = [f"cycles={CYCLES}", *(t for t in TINY if not t.startswith("progress"))]
GRID = ["env=crossgrid", "goals=directed,targets", "jobs=2", "cpus=1", "verbose=0", *SETTINGS]  # Ray gets 2 CPUs
NOT_COMPARED = {"wall_s"}  # the only column that may differ between two runs of a seed
SWEEP = load("sweep")
FAULTS = Path(__file__).parent / "faults"  # a sitecustomize that fails a recipe run at a chosen cycle


def _sweep(*args, **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(RECIPES / "sweep.py"), *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=RECIPES.parent,
        **kwargs,
    )


def _finish(proc: subprocess.Popen, timeout: float = 600) -> str:
    out, _ = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, out
    return out


def _rows(out: Path) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in NOT_COMPARED} for row in metrics(out)]


def _same_state(a, b) -> bool:
    """Two checkpoints' state.pt contents, equal but for the wall time."""
    if isinstance(a, dict):
        keys = set(a) - {"wall"}
        return keys == set(b) - {"wall"} and all(_same_state(a[k], b[k]) for k in keys)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same_state(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, torch.Tensor):
        return torch.equal(a, b)
    return a == b


def assert_same_run(a: Path, b: Path) -> None:
    """Two run folders hold the same files (their log.txt aside), with the same contents (but for wall times and
    the out entry of config.yaml)."""
    names = {p.relative_to(a) for p in a.rglob("*") if p.name != "log.txt"}
    assert names == {p.relative_to(b) for p in b.rglob("*") if p.name != "log.txt"}
    assert _rows(a) == _rows(b) and len(_rows(a)) == CYCLES
    config = [
        [line for line in (run / "config.yaml").read_text().splitlines() if not line.startswith("out:")]
        for run in (a, b)
    ]
    assert config[0] == config[1]
    for name in sorted(names):
        if (a / name).is_dir() or name.name == "metrics.csv" or name.name == "config.yaml":
            continue
        if name.suffix == ".pt":
            assert _same_state(torch.load(a / name), torch.load(b / name)), name
        else:
            assert (a / name).read_bytes() == (b / name).read_bytes(), name


@pytest.fixture(scope="module")
def straight(tmp_path_factory) -> tuple[Path, str]:
    """An uninterrupted 2 x 2 sweep: its root and its output."""
    root = tmp_path_factory.mktemp("straight") / "runs"
    return root, _finish(_sweep(*GRID, "seeds=0-1", f"root={root}", "report_every=1"))


def test_a_2x2_sweep_completes_and_a_second_call_finds_it_done(straight):
    root, out = straight
    assert "4 runs to do (0 already done)" in out
    assert out.count("/4] ") >= 4 and "[4/4] " in out and "running: crossgrid_" in out  # our lines, as runs go
    for method in ("directed", "targets"):
        for seed in (0, 1):
            run = root / f"crossgrid_{method}_s{seed}"
            assert [int(r["cycle"]) for r in metrics(run)] == list(range(1, CYCLES + 1))
            assert (run / "checkpoint" / "state.pt").is_file() and (run / "log.txt").is_file()
    trials = list((root / "_tune").glob("sweep-*/crossgrid_directed_s0/result.json"))
    assert len(trials) == 1  # Tune got every metrics row as it was written, coverages among them
    reported = [json.loads(line) for line in trials[0].read_text().splitlines()]
    assert [r["cycle"] for r in reported] == list(range(1, CYCLES + 1))
    assert all("coverage_target" in r and "coverage_space" in r for r in reported)
    again = subprocess.run(
        [sys.executable, str(RECIPES / "sweep.py"), *GRID, "seeds=0-1", f"root={root}"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=RECIPES.parent,
    )
    assert again.returncode == 0 and "0 runs to do (4 already done)" in again.stdout, again.stdout + again.stderr


def test_a_trial_gives_the_same_metrics_as_the_recipe_run_directly(straight, tmp_path):
    root, _ = straight
    direct = tmp_path / "direct"
    done = subprocess.run(
        [
            sys.executable,
            str(RECIPES / "her.py"),
            "env=crossgrid",
            "goals=targets",
            "seed=1",
            f"out={direct}",
            *TINY,
            f"cycles={CYCLES}",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=RECIPES.parent,
    )
    assert done.returncode == 0, done.stderr
    a = (direct / "metrics.csv").read_text().splitlines()
    b = (root / "crossgrid_targets_s1" / "metrics.csv").read_text().splitlines()
    column = a[0].split(",").index("wall_s")
    assert len(a) == CYCLES + 1 and a[0] == b[0]
    assert [r.split(",")[:column] + r.split(",")[column + 1 :] for r in a] == [
        r.split(",")[:column] + r.split(",")[column + 1 :] for r in b
    ]


def _pids_of(path: Path) -> list[int]:
    """The recipe processes of the run folder ``path``, or of the runs under it: their ``out=`` or ``resume=``
    argument names it (no other process's does)."""
    pids = []
    for proc in Path("/proc").iterdir():
        try:
            args = (proc / "cmdline").read_bytes().decode(errors="replace").split("\0")
        except OSError:
            continue
        folders = [a.split("=", 1)[1] for a in args if a.startswith(("out=", "resume="))]
        if proc.name.isdigit() and any(f == str(path) or f.startswith(f"{path}/") for f in folders):
            pids.append(int(proc.name))
    return pids


def _wait(what, timeout: float = 300, every: float = 0.2):
    end = time.time() + timeout
    while time.time() < end:
        value = what()
        if value:
            return value
        time.sleep(every)
    raise AssertionError(f"timed out waiting for {what.__doc__ or what}")


def faults(monkeypatch, *faults: dict) -> None:
    """Sets up ``faults`` (see ``tests/recipes/faults/sitecustomize.py``) for every process started from now on: a
    recipe run fails or pauses at the cycle chosen, once, instead of the test racing it."""
    path = [str(FAULTS), *filter(None, [os.environ.get("PYTHONPATH")])]
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(path))
    monkeypatch.setenv("DCG_TEST_FAULTS", json.dumps([{k: str(v) for k, v in f.items()} for f in faults]))


def _marker(path: Path) -> dict | None:
    """A fault's marker, once written: the process id and run folder of the recipe process it stopped."""
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, ValueError):
        return None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc; the recipe dies with its trial on Linux")
def test_a_killed_sweep_resumes_and_ends_with_the_files_of_an_uninterrupted_one(straight, tmp_path, monkeypatch):
    root, _ = straight
    killed = tmp_path / "runs"
    first, second = killed / "crossgrid_directed_s0", killed / "crossgrid_targets_s0"
    # the first run's process killed after cycle 3, between its checkpoints of cycles 2 and 4: Tune starts the trial
    # again and it resumes; the second run paused after cycle 5 (checkpoint 4), where the driver is killed
    kill, pause = tmp_path / "killed.json", tmp_path / "paused.json"
    faults(
        monkeypatch,
        {"runs": first, "at": 3, "action": "kill", "marker": kill},
        {"runs": second, "at": 5, "action": "pause", "marker": pause},
    )
    sweep = _sweep(*GRID, "seeds=0", f"root={killed}", "report_every=1")
    try:
        _wait(lambda: _marker(pause) and "resumed" in (first / "log.txt").read_text())
        sweep.kill()
        sweep.wait()
    finally:
        if sweep.poll() is None:
            sweep.kill()
    printed = sweep.stdout.read()
    assert _marker(kill)["run"] == str(first) and _marker(pause)["run"] == str(second)
    assert "crossgrid_directed_s0: failed, started again" in printed, printed
    _wait(lambda: not _pids_of(killed), timeout=60)  # no run goes on without its trial
    assert (killed / SWEEP.SWEEP_LOCK).exists()  # the killed sweep's lock, left behind
    done = [r for r in (first, second) if SWEEP.run_is_done(r, CYCLES)]
    assert second not in done and _cycle(second) == 5 and SWEEP.run_is_done(second, 4)  # checkpoint 4, row 5
    resumed = {r: (r / "log.txt").read_text().count("resumed ") for r in (first, second) if r not in done}
    again = _sweep(*GRID, "seeds=0", f"root={killed}")
    out = _finish(again)
    assert f"{2 - len(done)} runs to do ({len(done)} already done)" in out  # the finished one is not run again
    assert "took over the stale lock" in out and f"process {sweep.pid} no longer runs" in out  # the killed sweep's
    assert all((r / "log.txt").read_text().count("resumed ") == n + 1 for r, n in resumed.items())  # checkpoints
    assert f"sweep: {2 - len(done)} of {2 - len(done)} runs done ({len(done)} done before), 0 failed" in out
    assert not (killed / SWEEP.SWEEP_LOCK).exists()
    for run in (first, second):
        assert_same_run(run, root / run.name)


def _cycle(run: Path) -> int:
    """The last cycle in a run's metrics.csv, 0 before the first."""
    try:
        rows = list(csv.DictReader((run / "metrics.csv").open()))
        return int(rows[-1]["cycle"]) if rows else 0
    except (FileNotFoundError, KeyError, ValueError):
        return 0


def _node_of(pid: int, nodes: list) -> object | None:
    """The node (of ``nodes``, ``ray.cluster_utils`` nodes) whose raylet started process ``pid``, or its parent's."""
    raylets = {node.all_processes["raylet"][0].process.pid: node for node in nodes}
    while pid > 1:
        if pid in raylets:
            return raylets[pid]
        try:
            pid = int(Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[1])  # its parent
        except (OSError, ValueError):
            return None
    return None


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc to find the node of a run")
def test_a_sweep_on_three_nodes_loses_one_and_ends_with_every_run_as_a_straight_one(straight, tmp_path, monkeypatch):
    """A head (no CPUs: it runs no trial) and two worker nodes of one CPU each, started as separate raylets on this
    machine by Ray's own ``Cluster``; the sweep joins it (``address=``) with ``storage=`` a folder they all see. The
    first run to reach cycle 3 pauses there (checkpoint 2), and its node is removed: its trial fails, Tune starts it
    again on the node left, and it resumes from its checkpoint in the shared folder."""
    from ray.cluster_utils import Cluster

    root, _ = straight
    ray_tmp = Path(tempfile.mkdtemp(prefix="dcgray", dir="/tmp"))  # short (Ray's socket paths), and its own:
    (ray_tmp / "ray").mkdir()  # Ray's address file goes there, so no other Ray on this machine finds this cluster
    monkeypatch.setenv("RAY_TMPDIR", str(ray_tmp))
    shared = tmp_path / "shared"
    shared.mkdir()
    pause = tmp_path / "paused.json"
    faults(monkeypatch, {"runs": shared / "runs", "at": 3, "action": "pause", "marker": pause})
    ports = ("dashboard_port", "dashboard_agent_listen_port", "runtime_env_agent_port", "metrics_export_port")
    ports += ("metrics_agent_port",)  # all free ones: another Ray on this machine keeps its own
    began = time.time()
    cluster = Cluster(
        initialize_head=True,
        head_node_args={"num_cpus": 0, "temp_dir": str(ray_tmp / "ray"), "include_dashboard": False}
        | {port: _free_port() for port in ports},
    )
    try:
        workers = [cluster.add_node(num_cpus=1, temp_dir=str(ray_tmp / "ray")) for _ in range(2)]
        up = time.time() - began
        sweep = _sweep(
            f"address={cluster.address}", f"storage={shared}", "root=runs", *GRID, "seeds=0-1", "report_every=1"
        )
        try:
            paused = _wait(lambda: _marker(pause))
            node = _node_of(paused["pid"], workers)
            assert node is not None, "the paused run is not on a worker node"
            lost = time.time()
            cluster.remove_node(node)
            _wait(lambda: not Path(f"/proc/{paused['pid']}").exists(), timeout=60)  # its run died with it
            out = _finish(sweep)
        finally:
            if sweep.poll() is None:
                sweep.kill()
        ended = time.time()
    finally:
        cluster.shutdown()
        shutil.rmtree(ray_tmp, ignore_errors=True)
    lost_run = Path(paused["run"])
    assert "4 runs to do (0 already done)" in out
    assert out.count("failed, started again") == 1 and f"{lost_run}: failed, started again" in out, out
    assert f"sweep: 4 of 4 runs done (0 done before), 0 failed, 1 retries ({lost_run.name})" in out, out
    log = (lost_run / "log.txt").read_text()
    assert log.count("resumed ") == 1 and f"resumed {lost_run} at cycle 2 (checkpoint/)" in log  # its own checkpoint
    (line,) = [line for line in log.splitlines() if "resumed " in line]
    resumed = datetime.datetime.strptime(line[:19], "%Y-%m-%d %H:%M:%S").timestamp()  # the log's local time
    for method in ("directed", "targets"):
        for seed in (0, 1):
            name = f"crossgrid_{method}_s{seed}"
            assert_same_run(
                shared / "runs" / name, root / name
            )  # every metrics.csv (and checkpoint) as a straight run's
    assert len(list((shared / "_tune").glob("sweep-*/crossgrid_*"))) == 4  # Tune's folder in the shared one too
    print(
        f"\ncluster of 3 nodes up in {up:.1f} s; sweep of 4 runs {ended - began - up:.1f} s; node lost "
        f"{lost - began - up:.1f} s in, its run resumed on another node {resumed - lost:.0f} s later (cycle 2), "
        f"{ended - lost:.1f} s from the loss to the end; 1 trial retried ({lost_run.name})"
    )


def test_a_run_is_done_once_its_last_checkpoint_is_written(tmp_path):
    out = tmp_path / "run"
    load("her").main(["cycles=4", "keep_checkpoints=2", f"out={out}", *TINY])  # checkpoints at cycles 2 and 4
    assert SWEEP.run_is_done(out, None) and not SWEEP.run_is_done(out, 6)  # its config's 4 cycles, not 6
    shutil.rmtree(out / "checkpoint")  # as if killed after the last row, before the last checkpoint was in place
    (out / "checkpoint.cycle2").rename(out / "checkpoint")
    assert [int(r["cycle"]) for r in metrics(out)] == [1, 2, 3, 4] and not SWEEP.run_is_done(out, None)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    "args, message",
    [
        (["goals=directed,nope"], "crossgrid_nope_s0: goals='nope': expected one of ('targets', 'l2'"),
        (["seeds=3-1"], "seeds='3-1': expected ints >= 0 and ranges low-high, as in 0-9 or 0,3,5"),
        (["address=127.0.0.1:{port}"], "address='127.0.0.1:{port}': no Ray cluster answers at 127.0.0.1:{port}"),
        (["gpus=64"], "gpus=64: expected at most the GPUs of this machine"),
    ],
)
def test_bad_arguments_stop_the_sweep_with_one_line_before_any_trial(tmp_path, args, message):
    port = _free_port()  # nothing listens there
    root = tmp_path / "runs"
    args = [a.format(port=port) for a in args]
    done = subprocess.run(
        [sys.executable, str(RECIPES / "sweep.py"), *args, f"root={root}", "cycles=2", *TINY],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=RECIPES.parent,
    )
    assert done.returncode == 2, done.stdout + done.stderr
    # the last line (gymnasium-robotics may warn on import before it), no traceback, nothing started
    assert done.stderr.strip().splitlines()[-1].startswith(f"sweep.py: error: {message.format(port=port)}"), done.stderr
    assert "Traceback" not in done.stderr and done.stdout == "" and not root.exists()


def test_the_sweep_checks_its_ray_arguments_before_making_a_folder(tmp_path):
    sweep = load("sweep")
    root = tmp_path / "runs"
    for args, match in [
        (["cpus=0"], "cpus='0': expected a number > 0"),
        (["gpus=-1"], "gpus='-1': expected a number >= 0"),
        (["retries=x"], "retries='x': expected an int >= 0"),
        (["verbose=3"], r"verbose='3': expected one of \(0, 1, 2\)"),
        ([f"storage={tmp_path / 'nowhere'}"], "storage=.*: expected a folder that every node of the cluster sees"),
        (["address=nohost"], "address='nohost': expected the HOST:PORT of a Ray cluster's head"),
    ]:
        with pytest.raises(SystemExit, match=match):
            sweep.main([*args, f"root={root}"])
    assert not root.exists()


def test_a_second_sweep_on_the_same_root_is_refused_with_one_line(tmp_path):
    root = tmp_path / "runs"
    root.mkdir()
    hold = "import sys, time; from dcg.harness.safe_folder import FolderLock; FolderLock(sys.argv[1], 'x').acquire(); "
    holder = subprocess.Popen(
        [sys.executable, "-c", hold + "print('held', flush=True); time.sleep(600)", str(root / SWEEP.SWEEP_LOCK)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline() == "held\n"
        done = subprocess.run(
            [sys.executable, str(RECIPES / "sweep.py"), *GRID, "seeds=0", f"root={root}"],
            capture_output=True,
            text=True,
            timeout=300,
            cwd=RECIPES.parent,
        )
    finally:
        holder.kill()
        holder.wait()
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stdout + done.stderr
    line = done.stderr.strip().splitlines()[-1]
    assert line.startswith(f"sweep.py: error: root={root}: another process writes there: process {holder.pid} on ")
    assert line.endswith("wait for it to end (it skips or resumes every run of it), or pick another root=")
    assert done.stdout == "" and sorted(p.name for p in root.iterdir()) == [SWEEP.SWEEP_LOCK]  # nothing started


def test_the_status_line_counts_the_runs_and_names_the_slowest():
    runs = {n: SWEEP.Run(out=f"root/{n}", start=(), extra=(), length=None, total=10) for n in "abcd"}
    lines = SWEEP.SweepLines(runs, report_every=60)
    lines.done, lines.failed, lines.retries = ["a"], ["d"], {"b": 2}
    lines.latest = {
        "b": {"coverage_target": 0.5, "coverage_space": 0.25, "cycle": 7},
        "c": {"coverage_target": 0.1, "coverage_space": 0.2, "cycle": 3},
    }
    assert lines.status(["b", "c"]) == (
        "[2/4] 1 done, 2 running, 1 failed, 1 retried; slowest c at cycle 3 of 10; running: b cycle 7 (target 0.50, "
        "space 0.25); c cycle 3 (target 0.10, space 0.20)"
    )
    assert lines.status([]) == "[2/4] 1 done, 0 running, 1 failed, 1 retried"
    assert SWEEP.summary(lines, runs, 5, ["d"], 12.3) == (
        "sweep: 3 of 4 runs done (5 done before), 1 failed, 2 retries (b x2), 1 not finished, in 12 s"
    )
