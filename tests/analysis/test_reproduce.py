"""``analysis.reproduce``: it runs every experiment script of analysis/, each takes the flags it passes,
and its record says what each script cost (no timing is asserted: the machine is shared)."""

from __future__ import annotations

import contextlib
import importlib
import io
import json
import re
from pathlib import Path

import pytest

from analysis import reproduce

ANALYSIS = Path(reproduce.__file__).resolve().parent


def _modules_with_main() -> set[str]:
    return {
        path.stem
        for path in ANALYSIS.glob("*.py")
        if not path.stem.startswith(("bench_", "findings_", "_"))
        and re.search(r"^def main\(", path.read_text(), re.MULTILINE)
    }


def test_every_experiment_script_is_run_or_said_why_not():
    scripts = set(reproduce.NAMES)
    assert len(scripts) == len(reproduce.NAMES), "a script listed twice"
    assert not scripts & set(reproduce.NOT_RUN)
    missing = _modules_with_main() - scripts - set(reproduce.NOT_RUN)
    assert not missing, (
        f"add to analysis/reproduce.py SCRIPTS (or NOT_RUN with a reason): {missing}"
    )
    assert set(reproduce.NOT_RUN) <= _modules_with_main()


def _help(name: str) -> str:
    text = io.StringIO()
    with contextlib.redirect_stdout(text), pytest.raises(SystemExit) as stop:
        importlib.import_module(f"analysis.{name}").main(["--help"])
    assert stop.value.code == 0
    return text.getvalue()


@pytest.mark.parametrize("name, has_trials", [(n, t) for n, t, _ in reproduce.SCRIPTS])
def test_each_script_takes_the_flags_reproduce_passes(name, has_trials):
    text = _help(name)
    assert "--quick" in text and "--out" in text
    if has_trials:  # its trials go through the sweep runner, on reproduce's executor
        assert "--workers" in text and "--executor" in text and "--address" in text


def test_the_record_has_wall_and_cpu_time_and_load_and_a_failure_does_not_stop_the_rest(
    tmp_path, monkeypatch
):
    scripts = (("no_such_experiment", False, []), ("model_comparison_table", False, []))
    monkeypatch.setattr(reproduce, "SCRIPTS", scripts)
    monkeypatch.setattr(reproduce, "NAMES", [n for n, _, _ in scripts])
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
