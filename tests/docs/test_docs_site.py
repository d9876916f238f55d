"""The documentation runs: README's station snippet ends where ``eddy-drake demo`` ends, to the
last digit (both set up their Simulator with ``simulator_for``)."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
RUNNABLE = "<!-- runnable -->"
_FENCE = re.compile(r"^```python\n(.*?)^```$", re.S | re.M)


def runnable_blocks(path: Path) -> list[str]:
    """The fenced python blocks of ``path`` that follow a ``<!-- runnable -->`` line."""
    text = path.read_text()
    blocks = []
    for part in text.split(RUNNABLE)[1:]:
        match = _FENCE.match(part.lstrip("\n"))
        assert match, f"{path.name}: {RUNNABLE} is not followed by a python block"
        blocks.append(match.group(1))
    return blocks


def test_the_readme_snippet_ends_where_the_cli_does_to_the_last_digit(tmp_path):
    (snippet,) = runnable_blocks(README)
    namespace: dict = {}
    exec(compile(snippet, str(README), "exec"), namespace)
    out = tmp_path / "demo"
    subprocess.run(
        [sys.executable, "-m", "eddy_drake.cli", "demo", "--duration", "60", "--out", str(out)],
        check=True,
        capture_output=True,
        timeout=600,
    )
    log = np.load(out / "log.npz")
    assert log["time"][-1] == 60.0
    cli_x, cli_y = log["true_state"][-1, 0:2]
    assert (namespace["x"], namespace["y"]) == (cli_x, cli_y)
