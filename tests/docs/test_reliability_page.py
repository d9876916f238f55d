"""The Reliability page's table names real tests: every ``tests/...py::name`` it cites is a test
function defined in that file, so a guarantee cannot outlive the check behind it."""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "reliability.md"
CITATION = re.compile(r"`(tests/[\w/]+\.py)::(\w+)`")


def _test_functions(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    return {
        node.name
        for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef) and node.name.startswith("test_")
    }


@pytest.mark.slow
def test_every_test_the_reliability_page_names_exists():
    citations = CITATION.findall(PAGE.read_text())
    assert len(citations) >= 30  # one table row per guarantee, each with its test
    missing = [
        f"{file}::{name}"
        for file, name in citations
        if not (ROOT / file).is_file() or name not in _test_functions(ROOT / file)
    ]
    assert not missing, f"docs/reliability.md names tests that do not exist: {missing}"


def test_every_table_row_names_a_test():
    rows = [
        line
        for line in PAGE.read_text().splitlines()
        if line.startswith("| ") and not line.startswith("| guarantee") and "---" not in line
    ]
    assert rows and all(CITATION.search(row) for row in rows)
