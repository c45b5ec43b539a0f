"""Ray Tune's overhead per run: ``recipes/sweep.py`` against running ``recipes/her.py`` directly, as a ratio.

    python benchmarks/sweep_overhead.py                    # 1 and 4 runs of 3 cycles, 2 rounds, about 6 min
    python benchmarks/sweep_overhead.py --runs 1,4,8 --rounds 3 --cycles 5

For each number of runs ``R``: ``R`` runs of the demo's settings (``recipes/configs/her_grid.yaml``, CrossGrid,
``goals=targets``, seeds ``0..R-1``, ``--cycles`` cycles) are run one after another as ``python recipes/her.py``
processes, then as one ``python recipes/sweep.py ... jobs=1`` (one trial at a time, Ray started locally with one
CPU, so that the runs do not overlap in either case), each in a fresh folder. Both times are wall-clock from the
first process's start to the last one's end: the sweep's include its interpreter, torch and Ray imports, starting
Ray, Tune's set-up, a Ray worker per trial, the metrics rows reported and Ray's shutdown. (CPU seconds cannot be
had the same way: ``getrusage`` of the children misses the runs of a sweep, whose Ray workers are not waited for
with their children's times.) The overhead per run is
``(sweep - direct) / R``; its ratio is given against a 60 s run (``make demo``'s runs are about that on an idle
core) and against the measured runs' own mean. From two ``R`` it is split into a fixed part (once per sweep) and a
part per trial (the slope). Each measurement is repeated ``--rounds`` times, direct and sweep alternating, and the
median is reported. Every run's metrics.csv is checked to be the same (but for ``wall_s``) both ways.
"""

import argparse
import csv
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = ["config=recipes/configs/her_grid.yaml", "env=crossgrid", "progress=false"]
DEMO_RUN_S = 60.0


def run(cmd: list[str]) -> float:
    """Wall-clock seconds of one command (run in the repository root); its output is shown if it fails."""
    start = time.perf_counter()
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
    return seconds


def rows(out: Path) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader((out / "metrics.csv").open())]


def direct(n: int, cycles: int, root: Path) -> float:
    """``n`` runs of ``recipes/her.py``, one after another."""
    total = 0.0
    for seed in range(n):
        out = root / f"crossgrid_targets_s{seed}"
        cmd = [sys.executable, "recipes/her.py", *SETTINGS, "goals=targets", f"seed={seed}", f"cycles={cycles}"]
        total += run([*cmd, f"out={out}"])
    return total


def sweep(n: int, cycles: int, root: Path) -> float:
    """The same ``n`` runs as one sweep on Ray Tune, one trial at a time."""
    return run(
        [
            sys.executable,
            "recipes/sweep.py",
            *SETTINGS,
            "goals=targets",
            f"seeds=0-{n - 1}",
            f"cycles={cycles}",
            f"root={root}",
            "jobs=1",
            "verbose=0",
            "report_every=3600",
        ]
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", default="1,4", help="numbers of runs, comma-separated")
    parser.add_argument("--cycles", type=int, default=3, help="cycles per run")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    counts = [int(n) for n in args.runs.split(",")]
    times: dict[tuple[str, int], list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for round_ in range(args.rounds):
            for n in counts:
                for way in ("direct", "sweep") if round_ % 2 == 0 else ("sweep", "direct"):
                    root = Path(tmp) / f"{way}_{n}_{round_}"
                    seconds = (direct if way == "direct" else sweep)(n, args.cycles, root)
                    times.setdefault((way, n), []).append(seconds)
                    print(f"round {round_}: {n} runs {way}: {seconds:.1f} s", file=sys.stderr, flush=True)
                a, b = Path(tmp) / f"direct_{n}_{round_}", Path(tmp) / f"sweep_{n}_{round_}"
                for seed in range(n):
                    name = f"crossgrid_targets_s{seed}"
                    if rows(a / name) != rows(b / name):
                        raise SystemExit(f"{name}: the sweep's metrics.csv differs from the direct run's")
    print(f"recipes/her.py {' '.join(SETTINGS)} goals=targets cycles={args.cycles}, {args.rounds} rounds (median)\n")
    print("| runs | direct s | sweep s | overhead per run s | / 60 s run | / measured run |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: |")
    overhead = {}
    for n in counts:
        d, s = statistics.median(times[("direct", n)]), statistics.median(times[("sweep", n)])
        overhead[n] = s - d
        per = (s - d) / n
        print(f"| {n} | {d:.1f} | {s:.1f} | {per:.1f} | {per / DEMO_RUN_S:.1%} | {per / (d / n):.1%} |")
    if len(counts) >= 2:
        lo, hi = min(counts), max(counts)
        slope = (overhead[hi] - overhead[lo]) / (hi - lo)
        print(f"\nfixed (once per sweep): {overhead[lo] - slope * lo:.1f} s; per trial: {slope:.1f} s")


if __name__ == "__main__":
    main()
