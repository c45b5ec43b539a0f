"""Run a recipe over methods and seeds, a few processes at a time; finished runs are skipped, interrupted ones resumed.

    python recipes/sweep.py env=crossgrid goals=directed,directed_prio,targets,uniform_box seeds=0-9 jobs=2 cycles=60
    python recipes/sweep.py recipe=her env=mazegrid goals=directed,targets seeds=0-4 root=results/her
    python recipes/sweep.py recipe=goalgan env=crossgrid method=goalgan,directed_goalgan,uniform_box seeds=0-4

The methods are listed under the recipe's own key (``goals=`` for her, ``method=`` for goalgan). Every other
key=value is passed to each run. A run is done when its ``metrics.csv`` has a row for the last cycle (iteration);
a run with a checkpoint is resumed (``resume=<out>``); each run's output goes to its log file. The sweep's own
arguments and every run's config are checked (``dcg.config``) before any folder is made: a bad one stops the sweep
with one line, exit code 2. While runs go, every ``report_every`` seconds (default 60) a line says how many runs
are done and each running run's latest cycle (iteration) and coverages.
"""

import csv
import subprocess
import sys
import time
from pathlib import Path

import yaml

from dcg.checkpoint import checkpoint_folders
from dcg.config import GOALGAN_SCHEMA, HER_SCHEMA, ConfigError, load_config, run_main

METHOD_KEY = {"her": "goals", "goalgan": "method"}  # the config entry that names the method, per recipe
LENGTH_KEY = {"her": "cycles", "goalgan": "iterations"}  # the config entry (and metrics column) of the run length
SCHEMA = {"her": HER_SCHEMA, "goalgan": GOALGAN_SCHEMA}


def parse_seeds(text: str) -> list[int]:
    """``"0-9"``, ``"0,3,5"`` or ``"0-4,7"`` as a list of seeds."""
    seeds = []
    for part in str(text).split(","):
        lo, dash, hi = part.strip().partition("-")
        if not lo.isdigit() or (dash and not hi.isdigit()) or (hi and int(hi) < int(lo)):
            raise ConfigError(f"seeds={text!r}: expected ints >= 0 and ranges low-high, as in 0-9 or 0,3,5")
        seeds += list(range(int(lo), int(hi) + 1)) if hi else [int(lo)]
    return seeds


def run_is_done(out: Path, length: int | None, key: str = "cycles") -> bool:
    """Whether the run's metrics reach ``length`` (default: the ``key`` entry of the run's own config.yaml)."""
    path, config = out / "metrics.csv", out / "config.yaml"
    if not path.exists() or not config.exists():
        return False
    length = length if length is not None else yaml.safe_load(config.read_text())[key]
    rows = list(csv.DictReader(path.open()))
    return bool(rows) and int(rows[-1][key.rstrip("s")]) >= length


def main(argv: list[str]) -> None:
    args = {}
    for arg in argv:
        if "=" not in arg:
            raise ConfigError(f"arguments are key=value, got {arg!r}")
        key, value = arg.split("=", 1)
        args[key] = value
    name = args.pop("recipe", "her")
    if name not in METHOD_KEY:
        raise ConfigError(f"recipe={name!r}: expected one of {tuple(METHOD_KEY)}")
    recipe = Path(__file__).parent / f"{name}.py"
    method_key, length_key = METHOD_KEY[name], LENGTH_KEY[name]
    env = args.pop("env", "crossgrid")
    methods = args.pop(method_key, "directed,targets" if name == "her" else "goalgan").split(",")
    seeds = parse_seeds(args.pop("seeds", "0"))
    jobs = args.pop("jobs", "2")
    if not jobs.isdigit() or int(jobs) < 1:
        raise ConfigError(f"jobs={jobs!r}: expected an int >= 1")
    jobs = int(jobs)
    root = Path(args.pop("root", f"results/{recipe.stem}"))
    report_every = args.pop("report_every", "60")
    if not report_every.isdigit() or int(report_every) < 1:
        raise ConfigError(f"report_every={report_every!r}: expected an int >= 1 (seconds)")
    report_every = int(report_every)
    extra = [f"{k}={v}" for k, v in args.items()]

    # every run's config is checked before any folder is made (and the length comes from it)
    default = Path(__file__).parent / "configs" / f"{name}.yaml"
    queue, done = [], 0
    for seed in seeds:
        for method in methods:
            out = root / f"{env}_{method}_s{seed}"
            if checkpoint_folders(out):
                run_args = [f"resume={out}", "progress=false", *extra]
            else:
                run_args = [f"env={env}", f"{method_key}={method}", f"seed={seed}", f"out={out}", "progress=false"]
                run_args += extra
            try:
                cfg = load_config(run_args, default, SCHEMA[name])
            except ConfigError as error:
                raise ConfigError(f"{out.name}: {error}") from None
            if run_is_done(out, cfg[length_key] if length_key in args else None, length_key):
                done += 1
                continue
            queue.append((out, [sys.executable, str(recipe), *run_args]))
    total = len(queue)
    print(f"{total} runs to do ({done} already done)", flush=True)
    running: list[tuple[Path, subprocess.Popen, float]] = []
    failed, finished, last_report = 0, 0, time.time()
    while queue or running:
        while queue and len(running) < jobs:
            out, cmd = queue.pop(0)
            out.mkdir(parents=True, exist_ok=True)
            log = (out / "log.txt").open("a")
            running.append((out, subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT), time.time()))
        time.sleep(2)
        for item in list(running):
            out, proc, started = item
            if proc.poll() is not None:
                running.remove(item)
                status = "done" if proc.returncode == 0 else f"FAILED ({proc.returncode}), see {out / 'log.txt'}"
                failed += proc.returncode != 0
                finished += 1
                print(f"[{finished}/{total}] {out}: {status} in {time.time() - started:.0f} s", flush=True)
        if running and time.time() - last_report >= report_every:
            last_report = time.time()
            print(f"[{finished}/{total}] running: " + "; ".join(progress(out) for out, _, _ in running), flush=True)
    sys.exit(1 if failed else 0)


def progress(out: Path) -> str:
    """A running run's latest row of metrics.csv, in a few words (its name alone before the first row)."""
    path = out / "metrics.csv"
    rows = list(csv.DictReader(path.open())) if path.exists() else []
    if not rows:
        return f"{out.name} starting"
    last = rows[-1]
    step = "cycle" if "cycle" in last else "iteration"
    coverages = ", ".join(f"{k[9:]} {float(v):.2f}" for k, v in last.items() if k.startswith("coverage_") and v)
    return f"{out.name} {step} {last[step]} ({coverages})"


if __name__ == "__main__":
    run_main(main, sys.argv[1:])  # a bad argument: one line on stderr, exit code 2
