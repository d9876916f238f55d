"""``analysis.reproduce``: it runs every experiment script of analysis/, each takes the flags it passes,
and its record says what each script cost (no timing is asserted: the machine is shared); the
package's ``eddy-drake reproduce`` runs it from the checkout and never imports ``analysis``."""

from __future__ import annotations

import ast
import contextlib
import importlib
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from analysis import reproduce

ANALYSIS = Path(reproduce.__file__).resolve().parent


def _modules_with_main() -> set[str]:
    """Modules below analysis/ with a ``main`` (``paper.fig3_continuous_model``), benchmarks aside."""
    return {
        ".".join(path.relative_to(ANALYSIS).with_suffix("").parts)
        for path in ANALYSIS.rglob("*.py")
        if path.relative_to(ANALYSIS).parts[0] not in ("benchmarks", "common")
        and not path.stem.startswith("_")
        and re.search(r"^def main\(", path.read_text(), re.MULTILINE)
    }


def test_every_experiment_script_is_run_or_said_why_not():
    scripts = {module for module, _, _ in reproduce.SCRIPTS}
    assert len(scripts) == len(reproduce.NAMES) == len(reproduce.SCRIPTS), "a script listed twice"
    assert not scripts & set(reproduce.NOT_RUN)
    missing = _modules_with_main() - scripts - set(reproduce.NOT_RUN)
    assert not missing, (
        f"add to analysis/reproduce.py SCRIPTS (or NOT_RUN with a reason): {missing}"
    )
    assert set(reproduce.NOT_RUN) <= _modules_with_main()


def _help(module: str) -> str:
    text = io.StringIO()
    with contextlib.redirect_stdout(text), pytest.raises(SystemExit) as stop:
        importlib.import_module(f"analysis.{module}").main(["--help"])
    assert stop.value.code == 0
    return text.getvalue()


@pytest.mark.parametrize("module, has_trials", [(n, t) for n, t, _ in reproduce.SCRIPTS])
def test_each_script_takes_the_flags_reproduce_passes(module, has_trials):
    text = _help(module)
    assert "--quick" in text and "--out" in text
    if has_trials:  # its trials go through the sweep runner, on reproduce's executor
        assert "--workers" in text and "--executor" in text and "--address" in text


def test_the_record_has_wall_and_cpu_time_and_load_and_a_failure_does_not_stop_the_rest(
    tmp_path, monkeypatch
):
    scripts = (("no_such_experiment", False, []), ("paper.model_comparison_table", False, []))
    monkeypatch.setattr(reproduce, "SCRIPTS", scripts)
    monkeypatch.setattr(reproduce, "NAMES", ["no_such_experiment", "model_comparison_table"])
    assert reproduce.main(["--quick", "--out", str(tmp_path)]) == 1
    record = json.loads((tmp_path / "reproduce.json").read_text())
    assert record["quick"] is True and record["cpu_count"] >= 1 and "commit" in record["code"]
    assert record["total_cpu_s"] == pytest.approx(
        sum(r["cpu_s"] for r in record["scripts"].values())
    )
    failed, ok = (
        record["scripts"]["no_such_experiment"],
        record["scripts"]["model_comparison_table"],
    )
    assert failed["status"].startswith("failed") and "no_such_experiment" in failed["status"]
    assert ok["status"] == "ok" and ok["argv"] == ["--out", str(tmp_path), "--quick"]
    for entry in (failed, ok):
        assert (
            set(entry) >= {"wall_s", "cpu_s", "cpu_workers_s", "load_1min"}
            and len(entry["load_1min"]) == 2
        )
    assert (tmp_path / "model_comparison_table.json").exists()


@pytest.mark.slow
def test_the_package_never_imports_analysis():
    root = ANALYSIS.parent
    importers = []
    for folder in ("eddy_drake", "systems", "diagrams"):
        for path in (root / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                names = []
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0:
                    names = [node.module or ""]
                if any(n == "analysis" or n.startswith("analysis.") for n in names):
                    importers.append(f"{path.relative_to(root)}:{node.lineno}")
    assert not importers, f"the package imports analysis/: {importers}"


def test_a_run_without_out_does_not_write_the_committed_results():
    from analysis.common.runner import experiment_parser
    from analysis.paper import fig3_continuous_model as script

    parser = experiment_parser(script.__file__, script.__doc__, "small")
    assert parser.parse_args([]).out == ANALYSIS.parent / "out" / "fig3_continuous_model"
    assert parser.parse_args(["--quick"]).out == ANALYSIS.parent / "out" / (
        "fig3_continuous_model-quick"
    )
    assert parser.parse_args(["--quick", "--out", "x"]).out == Path("x")


def test_a_size_option_defaults_to_its_quick_or_full_value_unless_given():
    from analysis.common.runner import experiment_parser
    from analysis.paper import fig3_continuous_model as script

    parser = experiment_parser(script.__file__, script.__doc__, "small")
    parser.add_size("--duration", 40.0, 120.0, "trial length, s")
    parser.add_size("--counts", [2, 6], [2, 3, 4], "source counts", type=int, nargs="+")
    parser.add_size("--length", 60.0, None, "s")
    full, quick = parser.parse_args([]), parser.parse_args(["--quick"])
    assert (full.duration, full.counts, full.length) == (120.0, [2, 3, 4], None)
    assert (quick.duration, quick.counts, quick.length) == (40.0, [2, 6], 60.0)
    given = parser.parse_args(["--quick", "--duration", "7", "--counts", "5"])
    assert given.duration == 7.0 and isinstance(given.duration, float) and given.counts == [5]


@pytest.mark.slow  # two CLI subprocesses
def test_the_cli_runs_the_checkouts_runner_and_says_when_there_is_none(tmp_path):
    from eddy_drake.cli import sweep as cli_sweep

    assert cli_sweep.find_checkout(ANALYSIS.parent) == ANALYSIS.parent
    command = [sys.executable, "-m", "eddy_drake.cli.main", "reproduce", "--out", str(tmp_path)]
    # --only an unknown script: the checkout's runner (a subprocess) rejects it, exit 2
    found = subprocess.run(command + ["--only", "no_such"], cwd=tmp_path, capture_output=True)
    assert found.returncode == 2 and b"invalid choice" in found.stderr
    script = (
        "import sys; from eddy_drake.cli import sweep; sweep.find_checkout = lambda: None; "
        "from eddy_drake.cli.main import main; sys.exit(main(sys.argv[1:]))"
    )
    missing = subprocess.run(
        [sys.executable, "-c", script, "reproduce", "--out", str(tmp_path)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert missing.returncode == 2
    assert missing.stderr.strip().splitlines() == [
        "eddy-drake reproduce: no analysis/ here; run it from a checkout of the repository"
    ]
