"""Every module a test imports on condition (``pytest.importorskip``) is declared in pyproject's
``test`` extra or the core dependencies, directly or as a requirement of one of them, so that the
README's ``pip install -e ".[test]"`` runs every test instead of skipping some silently."""

from __future__ import annotations

import ast
import importlib.metadata as metadata
import re
import sys
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

ROOT = Path(__file__).resolve().parents[1]


def _name(requirement: str) -> str:
    """The normalised distribution name of a requirement string ("ray>=2.9; extra == 'x'")."""
    return re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9._-]+", requirement).group()).lower()


def _declared() -> set[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return {_name(r) for r in project["dependencies"] + project["optional-dependencies"]["test"]}


def _required_by(distributions: set[str]) -> set[str]:
    """The distributions and their own unconditional requirements, one level down."""
    found = set(distributions)
    for distribution in distributions:
        try:
            requirements = metadata.requires(distribution) or []
        except metadata.PackageNotFoundError:
            continue
        found |= {_name(r) for r in requirements if "extra ==" not in r}
    return found


def _conditional_imports() -> dict[str, str]:
    """{module: the first test file that imports it with pytest.importorskip}."""
    modules: dict[str, str] = {}
    for path in sorted((ROOT / "tests").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.Call)
                and getattr(node.func, "attr", None) == "importorskip"
                and node.args
                and isinstance(node.args[0], ast.Constant)
            ):
                modules.setdefault(node.args[0].value, str(path.relative_to(ROOT)))
    return modules


@pytest.mark.slow
def test_every_conditionally_imported_test_module_is_declared():
    modules = _conditional_imports()
    assert {"ngsolve", "trimesh", "mpmath"} <= set(modules), "the scan found no importorskip"
    available = _required_by(_declared())
    owners = metadata.packages_distributions()
    undeclared = {}
    for module, where in modules.items():
        top = module.split(".")[0]
        if top in sys.stdlib_module_names:
            continue
        distributions = {_name(d) for d in owners.get(top, [top])}
        if not distributions & available:
            undeclared[module] = where
    assert not undeclared, (
        f"declare these in pyproject's test extra (module: the test that imports it): {undeclared}"
    )
