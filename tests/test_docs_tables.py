"""The generated tables of the docs equal the output of the commands that generate them.

A generated block in ``docs/*.md`` or ``docs/studies/*.md`` is::

    <!-- generated: python recipes/verdicts.py claims=confirm -->

    ...the command's output...

    <!-- end generated -->

Each command is a recipe run from the repository root (``python recipes/<name>.py key=value ...``); the test loads
the recipe as a module and calls its ``main(argv)``, which returns the text. A command must not name ``out=``, so
that checking a block writes nothing. Blank lines right after the opening marker and right before the closing one
are not part of the output.

After new runs are kept, rewrite every block from its command with::

    python tests/test_docs_tables.py --write

Most of the time is the first import of ``recipes/verdicts.py`` (torch, scipy, dcg), 5 to 15 s on a 2-core CPU;
every command after it takes 0.1 to 3 s.
"""

import contextlib
import io
import os
import re
import shlex
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script: `tests` as a package, the recipes importable
    sys.path.insert(0, str(ROOT))

from tests.recipes.recipe_files import load  # noqa: E402

BLOCK = re.compile(r"^<!-- generated: (?P<command>.+?) -->\n(?P<body>.*?)^<!-- end generated -->$", re.M | re.S)
COMMAND = re.compile(r"^python recipes/(?P<recipe>[a-z_]+)\.py(?P<args>( \S+)*)$")


def pages() -> list[Path]:
    """Every markdown page that may hold generated blocks."""
    return sorted([*(ROOT / "docs").glob("*.md"), *(ROOT / "docs" / "studies").glob("*.md")])


def blocks() -> list[tuple[Path, str, str]]:
    """``(page, command, body)`` of every generated block, the body without its surrounding blank lines."""
    found = []
    for page in pages():
        for m in BLOCK.finditer(page.read_text()):
            found.append((page, m["command"], m["body"].strip("\n")))
    return found


_recipes: dict = {}


def generate(command: str) -> str:
    """The text that ``command`` generates, run in-process from the repository root (stdout swallowed)."""
    m = COMMAND.match(command)
    assert m, f"{command!r}: expected `python recipes/<name>.py key=value ...`"
    argv = shlex.split(m["args"])
    assert not any(a.startswith("out=") for a in argv), f"{command!r}: a generated block's command writes no file"
    name = m["recipe"]
    if name not in _recipes:
        _recipes[name] = load(name)
    cwd = os.getcwd()
    os.chdir(ROOT)  # the commands' paths are relative to the repository root
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            out = _recipes[name].main(argv)
    finally:
        os.chdir(cwd)
    assert isinstance(out, str), f"{command!r}: main(argv) returned {type(out).__name__}, expected the text"
    return out.strip("\n")


def test_the_docs_hold_generated_blocks():
    """The report holds the confirmatory table, so a page without blocks is noticed rather than passed."""
    commands = [c for _, c, _ in blocks()]
    assert "python recipes/verdicts.py claims=confirm" in commands
    for page in pages():  # an opening marker without its closing one, or the reverse, is a typo
        text = page.read_text()
        assert text.count("<!-- generated: ") == text.count("<!-- end generated -->"), page.name


@pytest.mark.parametrize("page, command, body", blocks(), ids=[f"{p.relative_to(ROOT)}: {c}" for p, c, _ in blocks()])
def test_generated_block_equals_its_command(page, command, body):
    assert body == generate(command), (
        f"{page.relative_to(ROOT)}: the block of `{command}` differs from its output; "
        "rewrite it with `python tests/test_docs_tables.py --write`"
    )


def write() -> None:
    """Rewrite every generated block from its command."""
    for page in pages():
        text = page.read_text()
        new = BLOCK.sub(
            lambda m: f"<!-- generated: {m['command']} -->\n\n{generate(m['command'])}\n\n<!-- end generated -->", text
        )
        if new != text:
            page.write_text(new)
            print(f"rewrote {page.relative_to(ROOT)}")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        raise SystemExit("usage: python tests/test_docs_tables.py --write")
    write()
