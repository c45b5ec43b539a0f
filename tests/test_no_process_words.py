"""The repository speaks of the project, not of how the work on it was organised: no work periods, no issue
numbers, no past CI runs, no absolute paths of the machine that made a run, no talk of who asked for what. A result
names a date or a commit instead. Kept run records (``docs/results/runs/``: each run's own config.yaml and log, as
the run wrote them) are data and are left as they were written."""

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PATTERNS = {
    "a work period": re.compile(r"\bsessions? \d+|\bsession's\b|\bthis session\b|\bnext session\b", re.I),
    "an issue number": re.compile(r"\bissues? #?\d+|\(#\d+\)|\bissue \"", re.I),
    "a past CI run": re.compile(r"\bbeside the CI\b|\bCI run (?:of|on) \w+|\bthe last CI\b", re.I),
    "a machine path": re.compile(r"(?<![\w.])/(?:work|root|home|tmp/bash_jobs)/"),
    "an instruction": re.compile(r"\bthe " + "b" + r"rief\b", re.I),
}
TEXT = {".py", ".md", ".yaml", ".yml", ".toml", ".txt", ".cfg", ".rst", ".sh", ""}


def tracked_files() -> list[Path]:
    out = subprocess.run(["git", "-C", str(ROOT), "ls-files"], capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip("needs a git checkout")
    files = [ROOT / line for line in out.stdout.splitlines()]
    return [
        f
        for f in files
        if f.suffix in TEXT and f.is_file() and "docs/results/runs/" not in f.relative_to(ROOT).as_posix()
    ]


def test_no_words_of_how_the_work_was_organised():
    found = []
    for path in tracked_files():
        if path == Path(__file__).resolve():
            continue
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            for what, pattern in PATTERNS.items():
                if pattern.search(line):
                    found.append(f"{path.relative_to(ROOT)}:{number}: {what}: {line.strip()[:100]}")
    assert not found, f"{len(found)} lines:\n" + "\n".join(found)


@pytest.mark.parametrize(
    "line, what",
    [
        ("the runs of " + "sess" + "ion 8", "a work period"),
        ("see issue 14", "an issue number"),
        ("49 s beside the CI", "a past CI run"),
        ("out: /" + "work/results/her", "a machine path"),
        ("as the " + "b" + "rief asks", "an instruction"),
    ],
)
def test_each_pattern_catches_its_words(line, what):
    assert PATTERNS[what].search(line)
    assert not any(p.search("a run of 8 seeds, commit 9a19622, 2026-12-24, docs/results.md") for p in PATTERNS.values())
