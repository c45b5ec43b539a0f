"""Run the pre-registered confirmatory study (docs/preregistration.md), stage by stage, and keep each run as it ends.

    python recipes/confirm.py plan=true                                       # list every run, start nothing
    python recipes/confirm.py stages=grid_her jobs=2 root=results/confirm keep=docs/results/runs/confirm

Reads the plan from the YAML block of ``prereg=`` (default ``docs/preregistration.md``) and runs each stage named in
``stages=`` (comma-separated, in the pre-registration's order; default: all of them) through ``recipes/sweep.py``,
one sweep per group of the stage's methods that share seeds and arguments, into ``<root>/<stage>/``. Every run gets
``commit=<the code's commit>``, so its ``config.yaml`` names the code that made it: the commit that ``git archive``
wrote into ``recipes/commit.txt`` (run the study from a snapshot: ``git archive <commit> | tar -x -C <dir>``), or,
in a git checkout with no uncommitted change, ``HEAD``. A checkout with changes is refused: its runs would name a
commit whose code did not make them.

With ``keep=<folder>`` the small files of every finished run are copied to ``<folder>/<stage>/`` as it finishes
(``recipes/keep_runs.py``, every ``keep_every`` seconds, default 60, and once a sweep ends). The sweeps skip finished
runs and resume interrupted ones, so the same command continues a study that a new machine or a killed process
broke off: a seed whose run is kept complete under ``keep`` is not run again (the plan lists what is left).
``jobs=`` (default 1) and ``retries=`` (default 2) go to the sweep. The exit code is the first failed
sweep's, else 0.
"""

from __future__ import annotations

import re
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
import keep_runs  # noqa: E402
from sweep import METHOD_KEY  # noqa: E402

from dcg.analysis.confirmatory import parse_seeds, read_preregistration, study_runs  # noqa: E402

HERE = Path(__file__).resolve().parent
COMMIT_FILE = HERE / "commit.txt"


def seed_ranges(seeds: list[int]) -> str:
    """``[0, 1, 2, 5]`` as ``"0-2,5"`` (the sweep's ``seeds=``)."""
    parts, start = [], None
    for i, seed in enumerate(seeds):
        start = seed if start is None else start
        if i + 1 == len(seeds) or seeds[i + 1] != seed + 1:
            parts.append(str(seed) if seed == start else f"{start}-{seed}")
            start = None
    return ",".join(parts)


def sweep_groups(name: str, stage: dict[str, Any], keep: Path | None) -> list[tuple[list[str], str, dict[str, Any]]]:
    """The stage's methods grouped by (seeds left to run, args), in the plan's order: one sweep each.

    A seed whose run is kept complete under ``keep`` is left out: a new machine has only the kept runs, and running
    one again would overwrite what was kept.
    """
    groups: dict[tuple, tuple[list[str], str, dict[str, Any]]] = {}
    for method, spec in stage["methods"].items():
        args = {**(stage.get("args") or {}), **(spec.get("args") or {})}
        seeds = study_runs(keep, name, stage, method)[1] if keep else parse_seeds(spec["seeds"])
        if not seeds:
            continue
        key = (seed_ranges(seeds), yaml.safe_dump(args, sort_keys=True))
        groups.setdefault(key, ([], key[0], args))[0].append(method)
    return list(groups.values())


def code_commit() -> str:
    """The commit of the code here: ``recipes/commit.txt`` as ``git archive`` wrote it, else a clean checkout's HEAD.

    Raises:
        SystemExit: in a checkout with uncommitted changes, or where neither tells the commit.
    """
    written = COMMIT_FILE.read_text().strip() if COMMIT_FILE.exists() else ""
    if re.fullmatch(r"[0-9a-f]{40}", written):
        return written
    git = ["git", "-C", str(HERE.parent)]
    try:
        head = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run([*git, "status", "--porcelain"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        raise SystemExit("no commit to name: run from a `git archive` snapshot or a git checkout") from None
    if dirty.strip():
        raise SystemExit(
            "this checkout has uncommitted changes, so its runs would name a commit whose code did not make them: "
            "commit them, or run from a snapshot (git archive <commit> | tar -x -C <dir>)"
        )
    return head


def _arg(value: Any) -> str:
    return yaml.safe_dump(value, default_flow_style=True, width=10**6).strip().removesuffix("...").strip()


def sweep_commands(
    plan: dict[str, Any], stages: list[str], root: Path, commit: str, jobs: int, retries: int, keep: Path | None
):
    """``(stage, argv of recipes/sweep.py)`` for every sweep of ``stages`` with runs left to do, in order."""
    for name in stages:
        stage = plan["stages"][name]
        for methods, seeds, args in sweep_groups(name, stage, keep):
            argv = [
                f"recipe={stage['recipe']}",
                f"env={stage['env']}",
                f"{METHOD_KEY[stage['recipe']]}={','.join(methods)}",
                f"seeds={seeds}",
                f"root={root / name}",
                f"config={stage['config']}",
                f"jobs={jobs}",
                f"retries={retries}",
                f"commit={commit}",
                *(f"{k}={_arg(v)}" for k, v in args.items()),
            ]
            yield name, argv


def main(argv: list[str]) -> int:
    args = dict(arg.split("=", 1) for arg in argv if "=" in arg)
    known = {"prereg", "stages", "root", "keep", "jobs", "retries", "plan", "keep_every"}
    if set(args) - known or len(args) != len(argv):
        raise SystemExit(f"unknown argument(s) in {argv!r}; expected key=value with keys {sorted(known)}")
    plan = read_preregistration(args.get("prereg", HERE.parent / "docs" / "preregistration.md"))
    stages = args["stages"].split(",") if "stages" in args else list(plan["stages"])
    unknown = [s for s in stages if s not in plan["stages"]]
    if unknown:
        raise SystemExit(f"stages={args['stages']!r}: {unknown} not in the plan ({', '.join(plan['stages'])})")
    for key in ("jobs", "retries", "keep_every"):
        if key in args and not args[key].isdigit():
            raise SystemExit(f"{key}={args[key]!r}: expected an int >= 0")
    root, keep = Path(args.get("root", "results/confirm")), args.get("keep")
    commit = "0" * 40 if args.get("plan") == "true" else code_commit()
    jobs, retries = int(args.get("jobs", 1)), int(args.get("retries", 2))
    commands = list(sweep_commands(plan, stages, root, commit, jobs, retries, Path(keep) if keep else None))
    if args.get("plan") == "true":
        for name, sweep_argv in commands:
            print(f"{name}: python recipes/sweep.py {' '.join(sweep_argv)}")
        return 0

    def keep_stage(name: str) -> None:
        if keep and (root / name).is_dir() and keep_runs.run_folders(root / name):
            keep_runs.main([f"root={root / name}", f"out={Path(keep) / name}"])

    done = threading.Event()

    def keeper(name: str) -> None:
        while not done.wait(float(args.get("keep_every", 60))):
            keep_stage(name)

    code = 0
    for name, sweep_argv in commands:
        print(f"{name}: python recipes/sweep.py {' '.join(sweep_argv)}", flush=True)
        done.clear()
        thread = threading.Thread(target=keeper, args=(name,), daemon=True)
        thread.start()
        result = subprocess.run([sys.executable, str(HERE / "sweep.py"), *sweep_argv])
        done.set()
        thread.join()
        keep_stage(name)
        code = code or result.returncode
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
