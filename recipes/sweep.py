"""Run a recipe over methods and seeds, a few processes at a time; finished runs are skipped, interrupted ones resumed.

    python recipes/sweep.py env=crossgrid goals=directed,directed_prio,targets,uniform seeds=0-9 jobs=2 cycles=60
    python recipes/sweep.py recipe=her env=mazegrid goals=directed,targets seeds=0-4 root=results/her
    python recipes/sweep.py recipe=goalgan env=crossgrid method=goalgan,directed_goalgan,uniform seeds=0-4

The methods are listed under the recipe's own key (``goals=`` for her, ``method=`` for goalgan). Every other
key=value is passed to each run. A run is done when its ``metrics.csv`` has a row for the last cycle (iteration);
a run with a ``checkpoint/`` folder is resumed (``resume=<out>``); each run's output goes to its log file.
"""

import csv
import subprocess
import sys
import time
from pathlib import Path

import yaml


def parse_seeds(text: str) -> list[int]:
    seeds = []
    for part in str(text).split(","):
        lo, _, hi = part.partition("-")
        seeds += list(range(int(lo), int(hi) + 1)) if hi else [int(lo)]
    return seeds


METHOD_KEY = {"her": "goals", "goalgan": "method"}  # the config entry that names the method, per recipe
LENGTH_KEY = {"her": "cycles", "goalgan": "iterations"}  # the config entry (and metrics column) of the run length


def run_is_done(out: Path, length: int | None, key: str = "cycles") -> bool:
    """Whether the run's metrics reach ``length`` (default: the ``key`` entry of the run's own config.yaml)."""
    path, config = out / "metrics.csv", out / "config.yaml"
    if not path.exists() or not config.exists():
        return False
    length = length if length is not None else yaml.safe_load(config.read_text())[key]
    rows = list(csv.DictReader(path.open()))
    return bool(rows) and int(rows[-1][key.rstrip("s")]) >= length


def main(argv: list[str]) -> None:
    args = dict(arg.split("=", 1) for arg in argv)
    name = args.pop("recipe", "her")
    recipe = Path(__file__).parent / f"{name}.py"
    method_key, length_key = METHOD_KEY[name], LENGTH_KEY[name]
    env = args.pop("env", "crossgrid")
    methods = args.pop(method_key, "directed,targets" if name == "her" else "goalgan").split(",")
    seeds = parse_seeds(args.pop("seeds", "0"))
    jobs = int(args.pop("jobs", "2"))
    root = Path(args.pop("root", f"results/{recipe.stem}"))
    length = int(args[length_key]) if length_key in args else None
    extra = [f"{k}={v}" for k, v in args.items()]

    queue = []
    for seed in seeds:
        for method in methods:
            out = root / f"{env}_{method}_s{seed}"
            if run_is_done(out, length, length_key):
                continue
            if (out / "checkpoint" / "state.pt").exists():
                cmd = [sys.executable, str(recipe), f"resume={out}", "progress=false", *extra]
            else:
                cmd = [
                    sys.executable,
                    str(recipe),
                    f"env={env}",
                    f"{method_key}={method}",
                    f"seed={seed}",
                    f"out={out}",
                    "progress=false",
                    *extra,
                ]
            queue.append((out, cmd))
    print(f"{len(queue)} runs to do ({len(seeds) * len(methods) - len(queue)} already done)", flush=True)
    running: list[tuple[Path, subprocess.Popen, float]] = []
    failed = 0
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
                print(f"{out}: {status} in {time.time() - started:.0f} s", flush=True)
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main(sys.argv[1:])
