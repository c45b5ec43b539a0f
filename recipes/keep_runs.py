"""Keep a sweep's results in the repository: each run folder's own files, without its checkpoint.

    python recipes/keep_runs.py root=results/her out=docs/results/runs/her
    python recipes/verdicts.py claims=curricula her=docs/results/runs/her   # recomputed from the kept files

A run folder under ``results/`` lives only on the machine that ran it, and its checkpoint is large (a Shadow Hand
run's holds a 1M-row buffer, about 1 GB). The verdict tables and plots need only the small files beside it:
``config.yaml``, ``metrics.csv``, ``stopped.yaml`` and the curriculum records (``initial_goals.pt``, ``goals.pt``).
This copies every plain file directly in each run folder (a folder holding ``metrics.csv``, found anywhere under
``root``, Ray Tune's ``_tune`` folder left out) to the same relative place under ``out``, leaving out files larger
than ``max_mb`` (default 2), and prints what it kept. Running it again overwrites the copies with the newer files, so
a run that went on since is kept at its newer length. The copies are not a resume: that needs the checkpoint.

Only finished runs are kept (:func:`dcg.analysis.runs.run_is_done`: the newest checkpoint at the run's length, or at the
step where the recipe stopped it on a plateau), so that it can run beside a sweep; ``unfinished=true`` keeps the
runs still going (or interrupted) too, and says which they are.
"""

import shutil
import sys
from pathlib import Path

from dcg.analysis.runs import run_is_done
from dcg.harness.run_folder import LOCK_FILE


def run_folders(root: Path) -> list[Path]:
    """The run folders under ``root``: those holding a ``metrics.csv``, outside Ray Tune's ``_tune``."""
    return sorted(p.parent for p in root.rglob("metrics.csv") if "_tune" not in p.relative_to(root).parts)


def main(argv: list[str]) -> list[Path]:
    args = dict(arg.split("=", 1) for arg in argv)
    unknown = set(args) - {"root", "out", "max_mb", "unfinished"}
    if unknown or not {"root", "out"} <= set(args):
        raise SystemExit(f"expected root=<sweep folder> out=<folder> [max_mb=2] [unfinished=false], got {argv!r}.")
    root, out = Path(args["root"]), Path(args["out"])
    try:
        max_bytes = float(args.get("max_mb", 2)) * 2**20
    except ValueError:
        raise SystemExit(f"max_mb={args['max_mb']!r}: expected a number of megabytes.") from None
    unfinished = args.get("unfinished", "false")
    if unfinished not in ("true", "false"):
        raise SystemExit(f"unfinished={unfinished!r}: expected true or false.")
    if not root.is_dir():
        raise SystemExit(f"root={str(root)!r}: expected a sweep folder, found none.")
    runs = run_folders(root)
    if not runs:
        raise SystemExit(f"root={str(root)!r}: expected run folders with a metrics.csv, found none.")
    going = [run for run in runs if not run_is_done(run)]
    if going:
        action = "kept as they are" if unfinished == "true" else "left out (unfinished=true keeps them)"
        print(f"{len(going)} runs not finished, {action}: {', '.join(str(r.relative_to(root)) for r in going)}")
    if unfinished == "false":
        runs = [run for run in runs if run not in going]
    kept = []
    for run in runs:
        target = out / run.relative_to(root)
        target.mkdir(parents=True, exist_ok=True)
        for file in sorted(p for p in run.iterdir() if p.is_file() and p.name != LOCK_FILE):  # not a writer's lock
            if file.stat().st_size > max_bytes:
                print(f"left out {file} ({file.stat().st_size / 2**20:.1f} MB > max_mb)")
                continue
            shutil.copy2(file, target / file.name)
            kept.append(target / file.name)
    print(f"kept {len(kept)} files of {len(runs)} runs under {out}")
    return kept


if __name__ == "__main__":
    main(sys.argv[1:])
