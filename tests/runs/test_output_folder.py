"""A run never deletes or overwrites a file it did not write, and every output-path problem is one
line and exit 2 before the run (``eddy_drake.common.output_folder`` and its callers)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from eddy_drake.cli import main as cli
from eddy_drake.cli import place
from eddy_drake.common.output_folder import (
    MANIFEST_NAME,
    OutputFolder,
    OutputPathError,
    read_manifest,
)
from eddy_drake.runs.files import OUTPUT_FILES

USER_TEXT = "# my own notes, not a result\n"


def _one_line_exit_2(argv, capsys, *expected) -> str:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    for part in expected:
        assert part in err
    return err


@pytest.fixture
def user_scenario(tmp_path):
    folder = tmp_path / "d"
    folder.mkdir()
    path = folder / "scenario.yaml"
    path.write_text("# the user's commented scenario\nsimulation: {duration_s: 1.0}\n")
    return path


@pytest.mark.parametrize("command", ["simulate", "place"])
def test_a_run_refuses_an_out_that_holds_its_own_input(command, user_scenario, capsys, monkeypatch):
    before = user_scenario.read_bytes()
    monkeypatch.chdir(user_scenario.parent)
    _one_line_exit_2([command, "scenario.yaml", "--out", "."], capsys, "holds this run's input")
    assert user_scenario.read_bytes() == before
    assert sorted(p.name for p in user_scenario.parent.iterdir()) == ["scenario.yaml"]


@pytest.mark.parametrize("name", OUTPUT_FILES)
def test_a_users_file_of_an_outputs_name_is_never_replaced(name, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / name).write_text(USER_TEXT)
    argv = ["simulate", "square_copper_tank", "--out", str(out), "--duration", "1"]
    _one_line_exit_2(argv, capsys, "not written by eddy-drake", name)
    assert (out / name).read_text() == USER_TEXT
    assert not (out / MANIFEST_NAME).exists()


@pytest.mark.parametrize("name", place.OUTPUT_FILES)
def test_place_never_replaces_a_users_file(name, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / name).write_text(USER_TEXT)
    _one_line_exit_2(["place", "square_copper_tank", "--out", str(out)], capsys, name)
    assert (out / name).read_text() == USER_TEXT


def test_a_directory_where_an_output_file_goes_is_refused_before_the_run(tmp_path, capsys):
    out = tmp_path / "out"
    (out / "summary.json").mkdir(parents=True)
    argv = ["simulate", "square_copper_tank", "--out", str(out)]
    _one_line_exit_2(argv, capsys, "is a directory where the output file 'summary.json' goes")


def test_an_out_that_is_a_file_is_refused(tmp_path, capsys):
    out = tmp_path / "a_file"
    out.write_text(USER_TEXT)
    _one_line_exit_2(["simulate", "square_copper_tank", "--out", str(out)], capsys, "is a file")
    assert out.read_text() == USER_TEXT


@pytest.mark.skipif(
    not Path("/proc/sys").is_dir(), reason="needs Linux's /proc/sys (an unwritable folder)"
)
def test_an_unwritable_out_is_refused_before_the_run(capsys):
    # Root may write almost anywhere, but not into /proc/sys: the probe file finds it out.
    _one_line_exit_2(
        ["simulate", "square_copper_tank", "--out", "/proc/sys"], capsys, "cannot write into"
    )


def test_a_read_only_folder_is_refused(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes into a read-only folder (the /proc/sys test covers root)")
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(OutputPathError, match="cannot write into"):
            OutputFolder(folder, ["a.json"])
    finally:
        folder.chmod(0o700)


def test_the_manifest_lets_a_run_replace_only_what_it_wrote(tmp_path):
    out = tmp_path / "out"
    folder = OutputFolder(out, ["a.json", "b.png"])
    folder.clear()
    (out / "a.json").write_text("{}\n")
    (out / "b.png").write_bytes(b"\x89PNG")
    folder.written("a.json", "b.png")
    (out / "keep.txt").write_text(USER_TEXT)  # not an output: never touched
    manifest = read_manifest(out)
    assert set(manifest) == {"a.json", "b.png"} and all(len(v) == 64 for v in manifest.values())

    again = OutputFolder(out, ["a.json", "b.png"])  # a rerun: its own files may go
    again.clear()
    assert not (out / "a.json").exists() and not (out / "b.png").exists()
    assert (out / "keep.txt").read_text() == USER_TEXT
    assert read_manifest(out) == {"a.json": None, "b.png": None}  # pending: a killed run reruns
    OutputFolder(out, ["a.json", "b.png"]).clear()


def test_a_file_edited_after_the_run_wrote_it_is_not_replaced(tmp_path):
    out = tmp_path / "out"
    folder = OutputFolder(out, ["summary.json"])
    folder.clear()
    (out / "summary.json").write_text('{"completed": true}\n')
    folder.written("summary.json")
    (out / "summary.json").write_text('{"completed": true, "my note": 1}\n')
    with pytest.raises(OutputPathError, match="changed since eddy-drake wrote it"):
        OutputFolder(out, ["summary.json"])
    assert "my note" in (out / "summary.json").read_text()


@pytest.mark.parametrize("content", [b"", b"\x00garbage", b'{"files": []}', b"[1, 2]"])
def test_a_manifest_eddy_drake_did_not_write_is_refused(content, tmp_path):
    (tmp_path / MANIFEST_NAME).write_bytes(content)
    with pytest.raises(OutputPathError, match="not an eddy-drake manifest"):
        OutputFolder(tmp_path, ["summary.json"])
    assert (tmp_path / MANIFEST_NAME).read_bytes() == content


def test_an_explicitly_named_file_may_be_replaced_but_not_its_companion(tmp_path):
    (tmp_path / "notes.png").write_bytes(b"old picture")
    OutputFolder(tmp_path, ["notes.png"], explicit=["notes.png"])  # the user named it
    (tmp_path / "notes.dot").write_text(USER_TEXT)
    with pytest.raises(OutputPathError, match="notes.dot"):
        OutputFolder(tmp_path, ["notes.png", "notes.dot"], explicit=["notes.png"])


@pytest.mark.skipif(shutil.which("dot") is not None, reason="the fallback runs without Graphviz")
def test_diagram_without_graphviz_keeps_a_users_dot_file(tmp_path, capsys):
    (tmp_path / "notes.dot").write_text(USER_TEXT)
    out = str(tmp_path / "notes.png")
    _one_line_exit_2(["diagram", "square_copper_tank", "--out", out], capsys, "notes.dot")
    assert (tmp_path / "notes.dot").read_text() == USER_TEXT
    assert not (tmp_path / "notes.png").exists()


def test_replay_checks_its_folder_before_reading_the_video(tmp_path):
    from eddy_drake.diagrams.replay import CSV_NAME, replay_video

    (tmp_path / CSV_NAME).write_text(USER_TEXT)
    with pytest.raises(OutputPathError, match=CSV_NAME):
        replay_video(tmp_path / "missing.avi", tmp_path)
    assert (tmp_path / CSV_NAME).read_text() == USER_TEXT


@pytest.mark.slow
def test_a_real_run_reruns_into_its_own_folder_and_records_its_files(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["simulate", "square_copper_tank", "--out", str(out), "--duration", "2"]
    assert cli.main(argv) == 0
    manifest = json.loads((out / MANIFEST_NAME).read_text())["files"]
    assert set(manifest) == set(OUTPUT_FILES) and None not in manifest.values()
    assert cli.main(argv) == 0  # its own files are replaced
    (out / "errors.png").write_bytes(b"the user's picture")
    capsys.readouterr()
    _one_line_exit_2(argv, capsys, "changed since eddy-drake wrote it")
    assert (out / "errors.png").read_bytes() == b"the user's picture"


def test_analysis_scripts_never_default_to_the_committed_results():
    from analysis.common.results import ANALYSIS, FOLDERS, ROOT
    from analysis.common.runner import experiment_parser

    script = ANALYSIS / "paper" / "fig3_continuous_model.py"
    committed = [ANALYSIS / folder / "results" for folder in FOLDERS]
    for argv in ([], ["--quick"]):
        args = experiment_parser(script, "doc", quick_help="q").parse_args(argv)
        out = Path(args.out).resolve()
        assert out.is_relative_to(ROOT / "out"), out
        assert not any(out == c or out.is_relative_to(c) for c in committed)
    named = experiment_parser(script, "doc", quick_help="q").parse_args(
        ["--out", str(committed[0])]
    )
    assert Path(named.out) == committed[0]  # only when --out names them


def _spec_file(folder: Path) -> Path:
    spec = {"name": "tiny", "scenario": "square_copper_tank", "seeds": 1}
    path = folder / "spec.yaml"
    path.write_text(json.dumps(spec))  # JSON is YAML
    return path


def test_a_sweep_checks_its_out_before_any_trial_runs(tmp_path, capsys):
    spec = _spec_file(tmp_path)
    (tmp_path / "a_file").write_text(USER_TEXT)
    argv = ["sweep", str(spec), "--out", str(tmp_path / "a_file")]
    _one_line_exit_2(argv, capsys, "it is a file")
    assert (tmp_path / "a_file").read_text() == USER_TEXT
    if Path("/proc/sys").is_dir():
        _one_line_exit_2(["sweep", str(spec), "--out", "/proc/sys"], capsys, "cannot write into")


@pytest.mark.parametrize("name", ["report.csv", "trials.csv", "report.md", "report.png"])
def test_a_sweep_never_replaces_a_users_report_file(name, tmp_path, capsys):
    """A user's file of a report file's name in a sweep's folder: refused before any trial runs
    (nothing else is written there), and it is left as it was."""
    spec = _spec_file(tmp_path)
    out = tmp_path / "sweep"
    out.mkdir()
    (out / name).write_text(USER_TEXT)
    _one_line_exit_2(["sweep", str(spec), "--out", str(out)], capsys, name, "not written by")
    assert (out / name).read_text() == USER_TEXT
    assert sorted(p.name for p in out.iterdir()) == [name]


@pytest.mark.skipif(not Path("/proc/sys").is_dir(), reason="needs Linux's /proc/sys")
def test_an_unwritable_html_is_refused_before_the_run(tmp_path, capsys):
    argv = ["simulate", "square_copper_tank", "--out", str(tmp_path / "run")]
    _one_line_exit_2([*argv, "--html", "/proc/sys/view.html"], capsys, "--html", "cannot write")
    assert not (tmp_path / "run" / "summary.json").exists()
