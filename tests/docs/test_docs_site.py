"""The documentation runs: the site builds with warnings as errors, every page's runnable example
runs, and README's station snippet ends where ``eddy-drake demo`` ends, to the last digit (both set
up their Simulator with ``simulator_for``)."""

import importlib
import os
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
RUNNABLE = "<!-- runnable -->"
_FENCE = re.compile(r"^```python\n(.*?)^```$", re.S | re.M)


def runnable_blocks(path: Path) -> list[str]:
    """The fenced python blocks of ``path`` that follow a ``<!-- runnable -->`` line."""
    blocks = []
    for part in path.read_text().split(RUNNABLE)[1:]:
        match = _FENCE.match(part.lstrip("\n"))
        assert match, f"{path.name}: {RUNNABLE} is not followed by a python block"
        blocks.append(match.group(1))
    return blocks


def _docs_examples():
    for page in sorted(DOCS.rglob("*.md")):
        for index, block in enumerate(runnable_blocks(page)):
            yield pytest.param(block, id=f"{page.relative_to(DOCS)}[{index}]")


@pytest.fixture(scope="module")
def built_site(tmp_path_factory):
    """``mkdocs build --strict`` into a temporary folder (a warning fails the build)."""
    site = tmp_path_factory.mktemp("site")
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml")]
        + ["-d", str(site)],
        capture_output=True,
        text=True,
        timeout=600,
        env=os.environ | {"NO_MKDOCS_2_WARNING": "1"},
    )
    assert result.returncode == 0, result.stderr[-4000:]
    return site


@pytest.mark.slow  # builds the site (mkdocs) or runs the CLI for 60 s
def test_the_site_builds_with_warnings_as_errors(built_site):
    assert (built_site / "index.html").is_file()
    assert (built_site / "scenarios" / "reference" / "index.html").is_file()


@pytest.mark.slow  # builds the site (mkdocs) or runs the CLI for 60 s
@pytest.mark.parametrize("package", ["common", "physics", "control", "systems", "diagrams", "cli"])
def test_the_api_pages_cover_every_module(built_site, package):
    page = (built_site / "api" / package / "index.html").read_text()
    module = importlib.import_module(f"eddy_drake.{package}")
    for info in pkgutil.iter_modules(module.__path__):
        if not info.name.startswith("_"):
            assert f'id="eddy_drake.{package}.{info.name}"' in page, info.name


@pytest.mark.slow  # builds the site (mkdocs) or runs the CLI for 60 s
def test_the_api_reference_shows_the_station_and_the_ports(built_site):
    diagrams = (built_site / "api" / "diagrams" / "index.html").read_text()
    assert 'id="eddy_drake.diagrams.station.MakeEddyStation"' in diagrams
    assert 'id="eddy_drake.diagrams.simulation.simulator_for"' in diagrams
    systems = (built_site / "api" / "systems" / "index.html").read_text()
    assert "dipole_commands" in systems and "estimated_state" in systems


@pytest.mark.slow
def test_the_scenario_reference_lists_every_tag():
    site_hook = importlib.util.spec_from_file_location("site_hook", DOCS / "hooks" / "site.py")
    hook = importlib.util.module_from_spec(site_hook)
    site_hook.loader.exec_module(hook)
    text = hook.scenario_reference()
    for name in ("Sphere", "Library", "TankCorners", "CustomPositions", "ArucoCamera", "Regulate"):
        assert f"!{name}" in text, name
    assert "`watchdog_timeout_s`" in text and "`tracker_window_s`" in text
    assert "## `scenario`" in text and "## `scenario.controller`" in text


@pytest.mark.parametrize("example", list(_docs_examples()))
def test_every_runnable_docs_example_runs(example, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(example, "docs example", "exec"), {"__name__": "docs_example"})


@pytest.mark.slow  # builds the site (mkdocs) or runs the CLI for 60 s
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


@pytest.mark.slow
def test_the_readme_is_short_and_its_commands_table_matches_the_cli():
    text = README.read_text()
    assert len(text.splitlines()) <= 150
    first_block = text.split("```bash\n", 1)[1].split("```", 1)[0].strip().splitlines()
    assert len(first_block) == 2  # the two set-up commands: the demo, the tests
    assert "eddy-drake demo" in first_block[0] and "pytest" in first_block[1]
    usage = subprocess.run(
        [sys.executable, "-m", "eddy_drake.cli", "--help"], capture_output=True, text=True
    ).stdout
    commands = re.search(r"\{([a-z,]+)\}", usage).group(1).split(",")
    assert commands, usage
    for command in commands:
        assert f"| `eddy-drake {command}" in text, command
    for module in ("hardware", "rig_emulator"):
        assert f"| `python -m eddy_drake.diagrams.{module} " in text, module
