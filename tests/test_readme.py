"""The README's Python example runs as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_blocks_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "the README should show a Python example"
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(README), "exec"), namespace)
    relabelled = namespace["batch"]["relabelled"].float().mean().item()
    assert 0.6 < relabelled < 0.95  # k = 4: about 80 % of the sampled rows get a hindsight goal
