"""The README's Python example, and the getting-started tutorial of the API reference, run as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"
TUTORIAL = README.parent / "docs" / "sphinx" / "tutorial.md"


def test_readme_python_blocks_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "the README should show a Python example"
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(README), "exec"), namespace)
    relabelled = namespace["batch"]["relabelled"].float().mean().item()
    assert 0.6 < relabelled < 0.95  # k = 4: about 80 % of the sampled rows get a hindsight goal


def test_tutorial_python_blocks_run():
    blocks = re.findall(r"```python\n(.*?)```", TUTORIAL.read_text(), flags=re.S)
    assert len(blocks) >= 3, "the tutorial should build the env, the buffer and the loop"
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(TUTORIAL), "exec"), namespace)
    assert namespace["proposer"].observed_batches == 2 and namespace["batch"].batch_size == (256,)
    assert ("next", "policy_input") in namespace["batch"].keys(True)
