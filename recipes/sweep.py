"""Run a recipe over methods and seeds on Ray Tune, one trial per run; finished runs are skipped, interrupted ones
resumed.

    python recipes/sweep.py env=crossgrid goals=directed,directed_prio,targets,uniform_box seeds=0-9 cycles=60
    python recipes/sweep.py recipe=her env=mazegrid goals=directed,targets seeds=0-4 root=results/her jobs=2
    python recipes/sweep.py recipe=goalgan env=crossgrid method=goalgan,directed_goalgan,uniform_box seeds=0-4
    python recipes/sweep.py address=10.0.0.1:6379 storage=/shared/dcg env=crossgrid goals=directed,targets seeds=0-9

The grid is the methods, listed under the recipe's own key (``goals=`` for her, ``method=`` for goalgan), times
``seeds=`` (``0-9``, ``0,3,5``, ``0-4,7``); every other key=value is passed to each run. Each run is one Tune trial,
and each trial is the recipe's own run: the trial starts ``python recipes/<recipe>.py ...`` in the sweep's working
directory (its output goes to the run folder's ``log.txt``), so the run folder ``<root>/<env>_<method>_s<seed>``,
its ``config.yaml``, ``metrics.csv`` and checkpoints are the recipe's, and the same config and seed give the same
``metrics.csv`` as ``python recipes/her.py``. The trial reports each row of the run's ``metrics.csv`` to Tune as the
recipe writes it, coverages first, so Tune's status table (``verbose=1``), its result files and loggers show the
coverages while runs go.

The run folders are the sweep's state, not Tune's: a run whose newest checkpoint is at its last cycle (iteration)
is done and skipped (the recipe writes that checkpoint after the last metrics row), and so is a run that the recipe
stopped on a plateau (``recipes/goalgan.py``'s ``stop_on_plateau``: its folder's ``stopped.yaml``); a run with a
checkpoint is resumed (``resume=<out>``, from its newest readable checkpoint; the metrics rows after it are dropped
and those cycles run again), and any other one starts from the beginning. So an interrupted sweep (the driver killed
or stopped with Ctrl-C, a trial's process killed, a node lost) run again with the same arguments resumes every
unfinished run: nothing is lost past the last checkpoint, and no finished run is done again. Within a sweep, a run
whose process fails or is killed, or whose node is lost, is started again (resumed, on any node) up to ``retries``
times. The recipe process dies with its trial (Linux: ``PR_SET_PDEATHSIG``), so a killed sweep leaves no run going on
alone. Tune's own checkpoints are not used: the recipe's checkpoint, in the run folder, holds everything a resume
needs (the replay buffer too) and is written once, not copied.

One writer per folder: a sweep holds ``<root>/.sweep.lock`` and each run's process its folder's ``.lock``
(:class:`dcg.harness.safe_folder.FolderLock`), so a second sweep on the same root, or a run started by hand in a folder
that a trial writes, is refused with one line naming the holder. The lock of a process that was killed (or of a node
that was lost, once it has not been refreshed for a minute) is taken over, with a warning. A trial whose run folder is
still held waits for that lock to go stale (up to 80 s) before it starts the recipe. Nothing a person may want is
deleted: a checkpoint that a resume cannot read is moved aside (``checkpoint.unreadable-<time>/``), and one that the
disk cannot hold fails the run with one line naming the folder and the space needed, the previous one kept.

The sweep's own arguments:

* ``recipe=her`` (or ``goalgan``), ``env=crossgrid``, the methods, ``seeds=0``, ``root=results/<recipe>``.
* ``cpus=1``, ``gpus=0``: what each trial reserves (fractions allowed: ``cpus=0.5`` runs two per CPU; a run with
  ``workers=4`` wants ``cpus=5``). A trial with GPUs sees them (``CUDA_VISIBLE_DEVICES``); the recipe's config decides
  whether it uses them. A request no node can meet is refused before any trial starts.
* ``jobs=N``: at most ``N`` runs at once (default: as many as the resources allow).
* ``address=HOST:PORT`` (or ``auto``, or ``ray://HOST:PORT``): join a running Ray cluster (see the README); without
  it, Ray is started on this machine for the sweep, with ``ceil(jobs * cpus)`` CPUs (all cores without ``jobs``),
  and stopped at its end. An address that does not answer is refused before any trial starts.
* ``storage=DIR``: a folder that every node of the cluster sees (an NFS mount, say). The run folders go under it (a
  relative ``root`` is taken inside ``DIR``: ``DIR/results/her/...``) and so does Tune's experiment folder
  (``DIR/_tune/``). Without it, ``root`` is relative to the working directory and Tune's folder is ``<root>/_tune/``:
  on one machine that is all there is, but on a cluster each run folder is then written on the node that runs its
  trial, so a run retried on another node starts over, and a later sweep cannot see the runs finished on other
  nodes and does them again (the sweep warns of it when the cluster has more than one node and no ``storage=`` is
  given). Every node needs the checkout and its ``.venv`` at the same path, and the sweep is started from that
  checkout (``config=`` files and a relative ``root`` are read from there on every node).
* ``retries=1``: how many times a failed run is started again within the sweep.
* ``report_every=60``: seconds between the sweep's status lines: runs done / running / failed / retried, the
  slowest running run's progress (``slowest crossgrid_targets_s3 at cycle 12 of 60``) and each running run's latest
  cycle and coverages; a line is printed for each run as it ends, fails or is started again, and one at the end
  (``sweep: 39 of 40 runs done (0 done before), 1 failed, 2 retries (crossgrid_l2_s4 x2), 1 not finished, in 3605
  s``).
* ``verbose=1``: Tune's own output: ``0`` none, ``1`` its status table every 30 s, ``2`` each result too.

The sweep's arguments and every run's config are checked (``dcg.harness.config``), and the address and the resources,
before any folder is made or trial started: a bad one stops the sweep with one line, exit code 2 (so does another sweep
on the same root). The exit code is 1 when a run is not finished at the end (it failed after its retries, or the sweep
was stopped), else 0.
"""

import csv
import ctypes
import logging
import math
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import ray
import torch
import yaml
from ray import tune

from dcg.analysis.runs import run_is_done
from dcg.harness.checkpoint import checkpoint_folders
from dcg.harness.config import Choice, ConfigError, Entry, Float, Int, load_config, run_main
from dcg.harness.run_folder import LOCK_FILE
from dcg.harness.safe_folder import HEARTBEAT_S, STALE_S, FolderLock

from recipe_schemas import GOALGAN_SCHEMA, HER_SCHEMA  # recipes/recipe_schemas.py, beside this script

METHOD_KEY = {"her": "goals", "goalgan": "method"}  # the config entry that names the method, per recipe
LENGTH_KEY = {"her": "cycles", "goalgan": "iterations"}  # the config entry (and metrics column) of the run length
SCHEMA = {"her": HER_SCHEMA, "goalgan": GOALGAN_SCHEMA}
POLL_S = 1.0  # how often a trial looks for new rows in its run's metrics.csv
PR_SET_PDEATHSIG = 1  # prctl(2): the signal a process gets when the thread that started it ends
SWEEP_LOCK = ".sweep.lock"  # in the sweep's root while a sweep runs there
LOCK_WAIT_S = STALE_S + 2 * HEARTBEAT_S  # how long a trial waits for its run's lock (a lost node's run) to go stale

logger = logging.getLogger("sweep")


def parse_seeds(text: str) -> list[int]:
    """``"0-9"``, ``"0,3,5"`` or ``"0-4,7"`` as a list of seeds."""
    seeds = []
    for part in str(text).split(","):
        lo, dash, hi = part.strip().partition("-")
        if not lo.isdigit() or (dash and not hi.isdigit()) or (hi and int(hi) < int(lo)):
            raise ConfigError(f"seeds={text!r}: expected ints >= 0 and ranges low-high, as in 0-9 or 0,3,5")
        seeds += list(range(int(lo), int(hi) + 1)) if hi else [int(lo)]
    return seeds


# -- what a trial runs -----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Run:
    """One run of the sweep: its folder and the recipe's arguments to start it.

    Attributes:
        out (str): the run folder, relative to the sweep's working directory or absolute.
        start (tuple of str): the recipe's arguments for a run from the beginning.
        extra (tuple of str): the sweep's other ``key=value`` arguments, which a resume gets too.
        length (int or None): the run's length when the sweep sets it, else ``None`` (its ``config.yaml``'s).
        total (int): the run's length either way (cycles, iterations), for the sweep's lines.
    """

    out: str
    start: tuple[str, ...]
    extra: tuple[str, ...]
    length: int | None
    total: int = 0

    @property
    def name(self) -> str:
        return Path(self.out).name

    def argv(self, cwd: Path) -> list[str]:
        """The recipe's arguments now: a resume if the run folder has a checkpoint, else a start."""
        if checkpoint_folders(cwd / self.out):
            return [f"resume={self.out}", "progress=false", *self.extra]
        return list(self.start)


@dataclass(frozen=True)
class Sweep:
    """What every trial needs: the recipe script, the working directory and the runs by name."""

    recipe: str
    cwd: str
    length_key: str
    runs: dict[str, Run]


def as_result(row: dict[str, str]) -> dict[str, int | float | str]:
    """A metrics.csv row as a Tune result: numbers parsed, empty entries left out, the coverages first (Tune's status
    table shows a result's first four entries)."""
    result = {}
    for key in sorted(row, key=lambda k: not k.startswith("coverage_")):  # stable: the others keep their order
        value = row[key]
        if value in ("", None):
            continue
        try:
            result[key] = int(value)
        except ValueError:
            try:
                result[key] = float(value)
            except ValueError:
                result[key] = value
    return result


class MetricsTail:
    """The rows that a run's process writes to its ``metrics.csv``, each once, as they are written.

    A recipe writes ``metrics.csv`` anew when it starts (the header) or resumes (the rows up to its checkpoint: those
    past it are dropped), then appends a row per evaluation. With ``skip_existing``, the file found before the process
    started is not read (some of its rows may be about to be dropped): the rows are read once it has been replaced.
    Only complete rows (ended by a newline) are read.

    Args:
        path (Path): the run's ``metrics.csv``.

    Keyword Args:
        skip_existing (bool): wait for the file to be replaced. Default ``True``.
    """

    def __init__(self, path: Path, *, skip_existing: bool = True) -> None:
        self.path = path
        self._old = None
        if skip_existing and path.exists():
            self._old = path.stat().st_ino
        self._count = 0

    def rows(self) -> list[dict[str, int | float | str]]:
        """The rows written since the last call, as Tune results (:func:`as_result`)."""
        try:
            if self._old is not None and self.path.stat().st_ino == self._old:
                return []
            text = self.path.read_text()
        except FileNotFoundError:
            return []
        self._old = None
        rows = list(csv.DictReader(text.split("\n")[:-1]))  # the piece after the last newline is not a whole row
        new, self._count = rows[self._count :], len(rows)
        return [as_result(row) for row in new]


def run_trial(config: dict[str, Any], sweep: Sweep) -> None:
    """A Tune trial: the recipe's run of ``config["run"]``, to its end, its metrics rows reported as they are written.

    Raises:
        RuntimeError: if the checkout is not on this node, or the recipe process fails (or is killed).
    """
    run, cwd = sweep.runs[config["run"]], Path(sweep.cwd)
    if not cwd.is_dir() or not Path(sweep.recipe).is_file():
        raise RuntimeError(
            f"{sweep.recipe} (run in {cwd}) is missing on node {socket.gethostname()}: every node needs the checkout "
            "at the same path"
        )
    out = cwd / run.out
    if run_is_done(out, run.length, sweep.length_key):  # it ended as its process was killed: nothing left to do
        for row in MetricsTail(out / "metrics.csv", skip_existing=False).rows():
            tune.report(row)
        return
    tail = MetricsTail(out / "metrics.csv")
    out.mkdir(parents=True, exist_ok=True)
    lock = FolderLock(out / LOCK_FILE, f"out={out}")
    holder = lock.holder()
    if holder is not None and lock.stale(holder) is None:  # a process still writes it: one on a lost node, say
        with (out / "log.txt").open("a") as log:
            log.write(f"sweep: {lock.path} is held ({holder}); waiting up to {LOCK_WAIT_S:.0f} s for it to go\n")
        lock.wait(LOCK_WAIT_S)  # the recipe refuses a folder still held, with one line in log.txt
    die_with_trial = None
    if sys.platform.startswith("linux"):
        prctl = ctypes.CDLL(None).prctl
        die_with_trial = lambda: prctl(PR_SET_PDEATHSIG, signal.SIGKILL)  # this thread waits for it to end
    with (out / "log.txt").open("a") as log:
        proc = subprocess.Popen(
            [sys.executable, sweep.recipe, *run.argv(cwd)],
            cwd=cwd,
            stdout=log,
            stderr=subprocess.STDOUT,
            preexec_fn=die_with_trial,
        )
    while True:
        try:
            proc.wait(timeout=POLL_S)
        except subprocess.TimeoutExpired:
            pass
        for row in tail.rows():
            tune.report(row)
        if proc.returncode is not None:
            break
    if proc.returncode != 0:
        lines = (out / "log.txt").read_text(errors="replace").strip().splitlines()
        last = f" ({lines[-1].strip()})" if lines else ""
        raise RuntimeError(
            f"{run.out}: the recipe exited with code {proc.returncode}{last}; its output: {out / 'log.txt'}"
        )


def _trial_name(trial: Any) -> str:
    return trial.config["run"]


# -- the driver ------------------------------------------------------------------------------------------------------
def describe(name: str, result: dict[str, Any] | None) -> str:
    """A running run's latest result in a few words (its name alone before the first one)."""
    if not result:
        return f"{name} starting"
    step = "cycle" if "cycle" in result else "iteration"
    coverages = ", ".join(f"{k[9:]} {v:.2f}" for k, v in result.items() if k.startswith("coverage_"))
    return f"{name} {step} {result.get(step, '?')} ({coverages})"


class SweepLines(tune.Callback):
    """The sweep's own lines: one per run as it ends (or fails, or is started again), and every ``report_every`` s
    the counts (runs done, running, failed, retried), the slowest running run's progress and each running run's
    latest result.

    Args:
        runs (dict of str to Run): the runs, by name.
        report_every (float): seconds between the lines on the running runs.

    Attributes:
        done (list of str), failed (list of str): the runs that ended so, by name.
        retries (dict of str to int): how many times each run was started again.
    """

    def __init__(self, runs: dict[str, Run], report_every: float) -> None:
        self.runs, self.report_every = runs, report_every
        self.done: list[str] = []
        self.failed: list[str] = []
        self.retries: dict[str, int] = {}
        self.last_report = time.time()
        self.started: dict[str, float] = {}
        self.latest: dict[str, dict[str, Any]] = {}

    @property
    def finished(self) -> int:
        return len(self.done) + len(self.failed)

    def on_trial_start(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        self.started.setdefault(trial.config["run"], time.time())

    def on_trial_result(self, iteration: int, trials: list, trial: Any, result: dict, **info: Any) -> None:
        self.latest[trial.config["run"]] = result

    def _ended(self, trial: Any, status: str) -> None:
        name = trial.config["run"]
        seconds = time.time() - self.started.get(name, time.time())
        print(f"[{self.finished}/{len(self.runs)}] {self.runs[name].out}: {status} in {seconds:.0f} s", flush=True)

    def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        self.done.append(trial.config["run"])
        self._ended(trial, "done")

    def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        self.failed.append(trial.config["run"])
        self._ended(trial, f"FAILED, see {Path(self.runs[trial.config['run']].out) / 'log.txt'}")

    def on_trial_recover(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        name = trial.config["run"]
        self.retries[name] = self.retries.get(name, 0) + 1
        print(f"{self.runs[name].out}: failed, started again (it resumes from its checkpoint)", flush=True)

    def progress(self, name: str) -> float:
        """A run's share done, from its latest result (``0`` before the first)."""
        result, total = self.latest.get(name) or {}, self.runs[name].total
        step = result.get("cycle", result.get("iteration", 0))
        return step / total if total and isinstance(step, int) else 0.0

    def status(self, running: list[str]) -> str:
        """The counts, the slowest of the ``running`` runs and each one's latest result, in one line."""
        counts = (
            f"[{self.finished}/{len(self.runs)}] {len(self.done)} done, {len(running)} running, {len(self.failed)} "
            f"failed, {len(self.retries)} retried"
        )
        if not running:
            return counts
        slowest = min(running, key=self.progress)
        result = self.latest.get(slowest) or {}
        step = "cycle" if "cycle" in result or "iteration" not in result else "iteration"
        at = f"{step} {result.get(step, 0)} of {self.runs[slowest].total or '?'}"
        lines = "; ".join(describe(name, self.latest.get(name)) for name in running)
        return f"{counts}; slowest {slowest} at {at}; running: {lines}"

    def on_step_end(self, iteration: int, trials: list, **info: Any) -> None:
        running = [t.config["run"] for t in trials if t.status == "RUNNING"]
        if running and time.time() - self.last_report >= self.report_every:
            self.last_report = time.time()
            print(self.status(running), flush=True)


def _option(args: dict[str, str], key: str, entry: Entry, default: Any) -> Any:
    """The sweep argument ``key`` (parsed as YAML, checked by ``entry``), or ``default`` when it is not given."""
    if key not in args:
        return default
    text = args.pop(key)
    value = yaml.safe_load(text) if text else None
    if entry.problem(value) is not None:
        raise ConfigError(f"{key}={text!r}: expected {entry.expected()}")
    return value


def connect(address: str | None, num_cpus: int | None) -> None:
    """Joins the Ray cluster at ``address``, or starts Ray on this machine (``num_cpus`` CPUs) without one.

    The runs' output is in their ``log.txt``: the Ray workers' is not shown (``log_to_driver=False``).

    Raises:
        ConfigError: if the address is malformed, nothing answers there, or Ray cannot join it.
    """
    if address is None:
        try:
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
        except Exception as error:  # Ray waits 30 s for its processes: a machine busy with other work may miss it
            logger.warning("Ray did not start (%s); trying once more", error)
            ray.shutdown()
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
        return
    if address != "auto":
        host, _, port = address.removeprefix("ray://").rpartition(":")
        if not host or not port.isdigit():
            raise ConfigError(
                f"address={address!r}: expected the HOST:PORT of a Ray cluster's head (`ray start --head` prints it), "
                "ray://HOST:PORT or auto"
            )
        try:
            socket.create_connection((host, int(port)), timeout=5).close()
        except OSError as error:
            raise ConfigError(
                f"address={address!r}: no Ray cluster answers at {host}:{port} ({error.strerror or error}); start one "
                "with `ray start --head`, or leave address= out to start Ray on this machine"
            ) from None
    try:
        ray.init(address=address, log_to_driver=False)
    except Exception as error:  # ConnectionError (no cluster), RuntimeError / AuthenticationError (its token), ...
        message = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        hint = "" if "token" not in message.lower() else " (a cluster with token authentication: RAY_AUTH_MODE=token)"
        raise ConfigError(f"address={address!r}: Ray cannot join the cluster there: {message}{hint}") from None


def check_resources(cpus: float, gpus: float, nodes: list[dict[str, float]]) -> None:
    """Refuses a trial's ``cpus`` or ``gpus`` that no node (its resources: ``{"CPU": 2, "GPU": 0}``) has."""
    for key, want, name in (("CPU", cpus, "cpus"), ("GPU", gpus, "gpus")):
        most = max((node.get(key, 0) for node in nodes), default=0)
        if want > most:
            where = "one node of the cluster" if len(nodes) > 1 else "this machine" if len(nodes) else "a node"
            raise ConfigError(f"{name}={want:g}: expected at most the {key}s of {where} ({most:g})")


def cluster_nodes() -> list[dict[str, float]]:
    """The resources of each live node of the cluster Ray is connected to."""
    return [node["Resources"] for node in ray.nodes() if node.get("Alive")]


@dataclass(frozen=True)
class Options:
    """The sweep's own arguments (see the module's docstring); ``extra`` holds the others, passed to every run."""

    recipe: str
    env: str
    methods: tuple[str, ...]
    seeds: tuple[int, ...]
    root: Path
    jobs: int | None
    cpus: float
    gpus: float
    retries: int
    report_every: int
    verbose: int
    address: str | None
    storage: str | None
    extra: dict[str, str]


def parse_options(argv: list[str]) -> Options:
    """The sweep's arguments, each checked; the rest are the runs' ``key=value`` arguments.

    Raises:
        ConfigError: for an argument that is not ``key=value`` or a value that the sweep does not take.
    """
    args = {}
    for arg in argv:
        if "=" not in arg:
            raise ConfigError(f"arguments are key=value, got {arg!r}")
        key, value = arg.split("=", 1)
        args[key] = value
    recipe = args.pop("recipe", "her")
    if recipe not in METHOD_KEY:
        raise ConfigError(f"recipe={recipe!r}: expected one of {tuple(METHOD_KEY)}")
    env = args.pop("env", "crossgrid")
    methods = args.pop(METHOD_KEY[recipe], "directed,targets" if recipe == "her" else "goalgan").split(",")
    seeds = parse_seeds(args.pop("seeds", "0"))
    jobs = _option(args, "jobs", Int(low=1), None)
    cpus = _option(args, "cpus", Float(low=0, low_open=True), 1)
    gpus = _option(args, "gpus", Float(low=0), 0)
    retries = _option(args, "retries", Int(low=0), 1)
    report_every = _option(args, "report_every", Int(low=1), 60)
    verbose = _option(args, "verbose", Choice((0, 1, 2)), 1)
    address = args.pop("address", None) or None
    storage = args.pop("storage", None)
    if storage is not None and not Path(storage).is_dir():
        raise ConfigError(
            f"storage={storage!r}: expected a folder that every node of the cluster sees (no such folder)"
        )
    root = Path(args.pop("root", f"results/{recipe}"))
    if storage is not None:
        root = Path(storage).absolute() / root  # an absolute root stays as it is
    return Options(
        recipe=recipe,
        env=env,
        methods=tuple(methods),
        seeds=tuple(seeds),
        root=root,
        jobs=jobs,
        cpus=cpus,
        gpus=gpus,
        retries=retries,
        report_every=report_every,
        verbose=verbose,
        address=address,
        storage=storage,
        extra=args,
    )


def plan_runs(options: Options) -> tuple[dict[str, Run], int]:
    """The runs left to do, by name, and how many are done already; every run's config is checked first.

    Raises:
        ConfigError: for a run whose config the recipe would refuse (its name first).
    """
    name, extra = options.recipe, tuple(f"{k}={v}" for k, v in options.extra.items())
    method_key, length_key = METHOD_KEY[name], LENGTH_KEY[name]
    default = Path(__file__).resolve().parent / "configs" / f"{name}.yaml"
    runs, done = {}, 0
    for seed in options.seeds:
        for method in options.methods:
            out = options.root / f"{options.env}_{method}_s{seed}"
            start = (f"env={options.env}", f"{method_key}={method}", f"seed={seed}", f"out={out}", "progress=false")
            start += extra
            run_args = [f"resume={out}", "progress=false", *extra] if checkpoint_folders(out) else list(start)
            try:
                cfg = load_config(run_args, default, SCHEMA[name])
            except ConfigError as error:
                raise ConfigError(f"{out.name}: {error}") from None
            length = cfg[length_key] if length_key in options.extra else None
            if run_is_done(out, length, length_key):
                done += 1
                continue
            runs[out.name] = Run(out=str(out), start=start, extra=extra, length=length, total=cfg[length_key])
    return runs, done


def start_ray(options: Options) -> None:
    """Starts Ray here or joins the cluster at ``options.address``, after checking that a trial's resources fit.

    Raises:
        ConfigError: for an address where no cluster answers, or resources that no node has.
    """
    if options.address is None:  # Ray started here: checked before it starts
        num_cpus = math.ceil(options.jobs * options.cpus) if options.jobs is not None else os.cpu_count()
        check_resources(options.cpus, options.gpus, [{"CPU": num_cpus, "GPU": torch.cuda.device_count()}])
        connect(None, num_cpus)
        return
    connect(options.address, None)
    nodes = cluster_nodes()
    check_resources(options.cpus, options.gpus, nodes)
    if len(nodes) > 1 and options.storage is None:
        logger.warning(
            "the cluster has %d nodes and no storage= was given: each run folder is written under %s on the node "
            "that runs it; unless every node sees that folder, give storage=<a folder every node sees>, or resumed "
            "runs may start over and finished runs be done again",
            len(nodes),
            options.root.absolute(),
        )


def tune_runs(options: Options, runs: dict[str, Run]) -> SweepLines:
    """Runs ``runs`` as Tune trials, one per run, to their end (or the sweep's interruption).

    Returns:
        the sweep's lines (:class:`SweepLines`), with the runs done, failed and retried.
    """
    sweep = Sweep(
        recipe=str(Path(__file__).resolve().parent / f"{options.recipe}.py"),
        cwd=os.getcwd(),
        length_key=LENGTH_KEY[options.recipe],
        runs=runs,
    )
    storage = Path(options.storage).absolute() if options.storage is not None else options.root.absolute()
    lines = SweepLines(runs, options.report_every)
    tuner = tune.Tuner(
        tune.with_resources(tune.with_parameters(run_trial, sweep=sweep), {"cpu": options.cpus, "gpu": options.gpus}),
        param_space={"run": tune.grid_search(list(runs))},
        tune_config=tune.TuneConfig(
            max_concurrent_trials=options.jobs,
            trial_name_creator=_trial_name,
            trial_dirname_creator=_trial_name,
            reuse_actors=True,  # a Ray worker runs trial after trial: its start and imports are paid once
        ),
        run_config=tune.RunConfig(
            name=f"sweep-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}",
            storage_path=str(storage / "_tune"),
            failure_config=tune.FailureConfig(max_failures=options.retries),
            callbacks=[lines],
            verbose=options.verbose,
        ),
    )
    tuner.fit()
    return lines


def root_lock(root: Path) -> FolderLock:
    """The sweep's lock on ``root`` (:data:`SWEEP_LOCK`), not taken yet; refused now if another sweep holds it.

    :meth:`~dcg.harness.safe_folder.FolderLock.acquire` takes it (and the lock of a sweep that was killed over, with a
    warning); this checks first, before anything is written or Ray started.

    Raises:
        FolderLockedError: if another sweep runs on ``root`` now (a :class:`~dcg.harness.config.ConfigError`).
    """
    advice = "wait for it to end (it skips or resumes every run of it), or pick another root="
    lock = FolderLock(root / SWEEP_LOCK, f"root={root}", advice=advice)
    holder = lock.holder()
    if holder is not None and lock.stale(holder) is None:
        lock.acquire()  # refused, with the holder named
    return lock


def summary(lines: SweepLines, runs: dict[str, Run], done_before: int, unfinished: list[str], seconds: float) -> str:
    """The sweep's last line: what became of its runs, and how long it took."""
    retried = ", ".join(f"{name} x{n}" if n > 1 else name for name, n in lines.retries.items())
    text = (
        f"sweep: {len(runs) - len(unfinished)} of {len(runs)} runs done ({done_before} done before), "
        f"{len(lines.failed)} failed, {sum(lines.retries.values())} retries"
    )
    text += f" ({retried})" if retried else ""
    return text + f", {len(unfinished)} not finished, in {seconds:.0f} s"


def main(argv: list[str]) -> None:
    began = time.time()
    options = parse_options(argv)
    runs, done = plan_runs(options)
    if not runs:
        print(f"0 runs to do ({done} already done)", flush=True)
        return
    lock = root_lock(options.root)
    start_ray(options)
    options.root.mkdir(parents=True, exist_ok=True)
    try:
        lock.acquire()
        print(f"{len(runs)} runs to do ({done} already done)", flush=True)
        lines = tune_runs(options, runs)
    finally:
        ray.shutdown()
        lock.release()
    length_key = LENGTH_KEY[options.recipe]
    unfinished = [run.out for run in runs.values() if not run_is_done(Path(run.out), run.length, length_key)]
    print(summary(lines, runs, done, [Path(out).name for out in unfinished], time.time() - began), flush=True)
    if unfinished:  # failed after its retries, or the sweep was stopped (Ctrl-C)
        print(f"{len(unfinished)} runs not finished ({', '.join(unfinished)}): the same command resumes them")
        sys.exit(1)


if __name__ == "__main__":
    run_main(main, sys.argv[1:])  # a bad argument: one line on stderr, exit code 2
