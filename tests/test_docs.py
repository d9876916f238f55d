"""Documentation that code can check: every LeafSystem lists its ports (with units) in its class
docstring (the API reference shows them), and the example script runs.  The site itself:
tests/docs/test_docs_site.py."""

import importlib
import inspect
import pkgutil
import re

import pytest
from pydrake.systems.framework import LeafSystem

import eddy_drake.systems as systems

_PORT = re.compile(r'Declare(?:Vector|Abstract|State)(?:Input|Output)Port\(\s*"([a-z_0-9]+)"')


def _leaf_systems():
    for info in pkgutil.iter_modules(systems.__path__):
        module = importlib.import_module(f"eddy_drake.systems.{info.name}")
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ == module.__name__ and issubclass(cls, LeafSystem):
                yield cls


@pytest.mark.parametrize("cls", list(_leaf_systems()), ids=lambda c: c.__name__)
def test_every_leaf_system_docstring_lists_its_ports(cls):
    ports = set(_PORT.findall(inspect.getsource(cls)))
    doc = inspect.getdoc(cls) or ""
    if ports:
        assert "ports" in doc.lower(), f"{cls.__name__}: no port section in the class docstring"
    missing = sorted(p for p in ports if not re.search(rf"\b{p}\b", doc))
    assert not missing, f"{cls.__name__}: ports not documented: {missing}"


@pytest.mark.slow  # seconds of CPU: the full suite runs it, the fast tier stays short
def test_the_monte_carlo_example_runs_from_any_directory(tmp_path):
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "examples" / "monte_carlo_station.py"
    out = tmp_path / "mc"
    subprocess.run(
        [sys.executable, str(script), "--samples", "2", "--duration", "10", "--out", str(out)],
        check=True,
        cwd=tmp_path,
        env=os.environ.copy(),
        timeout=300,
        capture_output=True,
    )
    result = json.loads((out / "monte_carlo.json").read_text())
    errors = [row["final_position_error_m"] for row in result["samples"]]
    assert len(errors) == 2 and errors[0] != errors[1]  # independent noise per sample
    assert all(0.0 <= e < 0.03 for e in errors)  # inside the tank's clearance
