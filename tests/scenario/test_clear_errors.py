"""Reliability, clear errors and no lost or fake data: every user error of the CLI and the ``python -m``
entry points exits 2 with one line naming the field or file; scenarios that are physical nonsense
are refused; outputs are atomic, come with the resolved scenario and the version, and a run that
did not finish (or never commanded) leaves nothing that looks like a result."""

import json
import subprocess
import sys

import numpy as np
import pytest

from eddy_drake.cli import main as cli
from eddy_drake.diagrams import hardware as hardware_module
from eddy_drake.diagrams import rig_emulator
from eddy_drake.rig.lcm_url import check_lcm_url
from eddy_drake.runs import files as run_files
from eddy_drake.runs.summary import package_version
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError


@pytest.fixture()
def files(tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: x\n  bad: [\n")
    duplicate = tmp_path / "duplicate.yaml"
    duplicate.write_text("name: a\ncontroller:\n  period_s: 0.5\n  period_s: 0.25\n")
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    a_file = tmp_path / "a_file"
    a_file.write_text("not a folder")
    return {
        "broken": str(broken),
        "duplicate": str(duplicate),
        "binary": str(binary),
        "file": str(a_file),
        "dir": str(tmp_path),
    }


def _fill(text: str, files: dict) -> str:
    for name, path in files.items():
        text = text.replace(f"@{name}@", path)
    return text


def _simulate(*extra, out="OUT", scenario="square_copper_tank"):
    return ["simulate", scenario, "--out", out, *extra]


# (argv with placeholders, text the one-line message must contain)
CLI_ERRORS = [
    (_simulate(scenario="@broken@"), "line 2: not valid YAML"),
    (_simulate(scenario="@duplicate@"), "duplicate key 'period_s'"),
    (_simulate(scenario="@binary@"), "cannot read"),
    (_simulate(scenario="@dir@"), "is a directory"),
    (_simulate(scenario="no_such_scenario"), "no file 'no_such_scenario'"),
    (_simulate("--duration", "nan"), "--duration"),
    (_simulate("--duration", "inf"), "--duration"),
    (_simulate("--duration", "-5"), "--duration"),
    (_simulate("--duration", "0"), "--duration"),
    (_simulate(out="@file@"), "--out: "),
    (_simulate(out="@file@/below"), "--out: cannot create"),
    (_simulate("--scenario-text", "sources: {failed: [7]}"), "sources.failed[0]: 7"),
    (_simulate("--scenario-text", "sources: {failed: [0, 1, 2, 3]}"), "all 4 sources failed"),
    (_simulate("--scenario-text", "sources: {failed: [1, 1]}"), "listed twice"),
    (
        _simulate(
            "--scenario-text", "sources: {layout: !CustomPositions {positions: [[.nan, 0, -0.1]]}}"
        ),
        "sources.layout.positions[0][0]: must be finite",
    ),
    (_simulate("--scenario-text", "controller: {nominal_mass: .inf}"), "controller.nominal_mass"),
    (_simulate("--scenario-text", "sensing: {rate_hz: .inf}"), "sensing.rate_hz"),
    (_simulate("--scenario-text", "simulation: {log_period_s: .inf}"), "simulation.log_period_s"),
    (
        _simulate("--scenario-text", "simulation: {duration_s: 10, log_period_s: 20}"),
        "longer than the run",
    ),
    (_simulate("--scenario-text", "object: {shape: {radius: 0.3}}"), "does not fit in the tank"),
    (
        _simulate(
            "--scenario-text",
            "object: {shape: {radius: 0.3}}",
            scenario="regulate_6dof_4_sources",
        ),
        "encloses field source",
    ),
    (
        _simulate("--scenario-text", "simulator_config: {accuracy: .nan}"),
        "simulator_config.accuracy",
    ),
    (_simulate("--scenario-text", "sensing: {sensor: !Lidar {}}"), "unknown type !Lidar"),
    (_simulate("--scenario-text", "controller: {period_s: -1}"), "controller.period_s"),
    (_simulate("--scenario-text", "name: [1"), "--scenario-text: line 1: not valid YAML"),
    (["replay", "missing.avi", "--out", "OUT"], "no video file 'missing.avi'"),
    (["replay", "@file@", "--out", "OUT"], "cannot open"),
    (["replay", "missing.avi", "--out", "@file@"], "--out: "),
    (["diagram", "square_copper_tank", "--out", "@dir@"], "is a directory"),
    (["diagram", "square_copper_tank", "--out", "@file@/x.png"], "cannot create the folder"),
    (["diagram", "square_copper_tank", "--out", "OUT/graph.jpg"], "must end in"),
    (["diagram", "@broken@", "--out", "OUT/graph.dot"], "not valid YAML"),
    (["demo", "--duration", "nan", "--out", "OUT"], "--duration"),
]


@pytest.mark.parametrize(
    ("argv", "expected"), CLI_ERRORS, ids=[str(i) for i in range(len(CLI_ERRORS))]
)
def test_every_cli_user_error_exits_2_with_one_line(argv, expected, files, tmp_path, capsys):
    argv = [_fill(a, files).replace("OUT", str(tmp_path / "out")) for a in argv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("eddy-drake: "), err
    assert expected in err, err


# The rig's bus is Drake's DrakeLcmParams in the scenario (lcm_buses), not a flag.
BUS = "lcm_buses: {{default: {{lcm_url: '{}'}}}}"

ENTRY_POINT_ERRORS = [
    (hardware_module.main, ["square_copper_tank", "--duration", "nan"], "--duration"),
    (hardware_module.main, ["square_copper_tank", "--duration", "-1"], "--duration"),
    (hardware_module.main, ["@broken@", "--duration", "1"], "not valid YAML"),
    (
        hardware_module.main,
        ["square_copper_tank", "--duration", "1", "--scenario-text", BUS.format("bogus")],
        "lcm_buses.default.lcm_url: lcm url 'bogus'",
    ),
    (
        hardware_module.main,
        [
            "square_copper_tank",
            "--duration",
            "1",
            "--scenario-text",
            BUS.format("udpm://10.0.0.1:7667"),
        ],
        "not a multicast address",
    ),
    (
        hardware_module.main,
        ["square_copper_tank", "--duration", "1", "--camera", "@dir@/missing.avi"],
        "no video file",
    ),
    (
        hardware_module.main,
        ["square_copper_tank", "--duration", "1", "--record-commands", "@dir@"],
        "--record-commands",
    ),
    (rig_emulator.main, ["square_copper_tank", "--duration", "inf"], "--duration"),
    (rig_emulator.main, ["@duplicate@", "--duration", "1"], "duplicate key"),
    (
        rig_emulator.main,
        ["square_copper_tank", "--duration", "1", "--scenario-text", BUS.format("x://")],
        "x://",
    ),
    (
        rig_emulator.main,
        ["square_copper_tank", "--duration", "1", "--image-compression", "gif"],
        "--image-compression",
    ),
]


@pytest.mark.parametrize(
    ("main", "argv", "expected"),
    ENTRY_POINT_ERRORS,
    ids=[str(i) for i in range(len(ENTRY_POINT_ERRORS))],
)
def test_the_python_m_entry_points_exit_2_with_one_line(main, argv, expected, files, capsys):
    assert main([_fill(a, files) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("python -m eddy_drake.diagrams."), err
    assert expected in err, err


@pytest.mark.slow
def test_a_real_subprocess_prints_no_traceback(files):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "eddy_drake.cli.main",
            "simulate",
            files["broken"],
            "--out",
            files["dir"],
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_lcm_urls_are_checked():
    for good in ["memq://", "udpm://239.255.76.67:7667?ttl=0", "tcpq://localhost:7700"]:
        assert check_lcm_url(good) == good
    for bad in [
        "",
        "memq",
        "udp://239.255.76.67:7667",
        "udpm://239.255.76.67:99999",
        "file:///tmp/log.lcm?mode=w",
        "mpudpm://239.255.76.67:7667",
    ]:
        with pytest.raises(ValueError, match="lcm url"):
            check_lcm_url(bad)


def test_scenario_errors_from_the_python_api_name_the_field():
    with pytest.raises(ScenarioError, match="trajectory.initial_position"):
        load_scenario(
            "regulate_6dof_4_sources", scenario_text="trajectory: {initial_position: [.nan, 0, 0]}"
        )
    with pytest.raises(ScenarioError, match="duplicate key 'object'"):
        load_scenario(scenario_text="object: {radius: 0.01}\nobject: {radius: 0.02}\n")
    with pytest.raises(ScenarioError, match="estimator.enabled: the estimator models .*servicer"):
        load_scenario("servicer_detumble", scenario_text="estimator: {enabled: true}")
    for name in ("square_copper_tank", "regulate_6dof_6_sources", "block_u_cuboid_tank"):
        load_scenario(name)  # the shipped scenarios pass every check
    for name in ("servicer_detumble", "servicer_tow"):
        load_scenario(name)


# --- outputs -------------------------------------------------------------------------------------


@pytest.mark.slow
def test_outputs_carry_the_scenario_version_and_named_columns(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(_simulate("--duration", "5", out=str(out))) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is True and summary["eddy_drake_version"] == package_version()
    assert load_scenario(out / "scenario.yaml") == load_scenario("square_copper_tank")
    log = np.load(out / "log.npz")  # no pickle needed
    assert list(log["command__columns"]) == [
        "source_index",
        "dipole_strength",
        "psi",
        "xi",
        "valid",
        "time",
    ]
    assert list(log["true_state__columns"][:3]) == ["x", "y", "z"]
    for name in ("true_state", "desired_state", "command", "object_parameters"):
        assert log[name].shape[1] == len(log[f"{name}{run_files.COLUMNS_SUFFIX}"])
    assert not list(out.glob(".*.tmp"))  # no temporary files left behind


def test_a_run_killed_while_writing_leaves_no_summary(tmp_path, capsys, monkeypatch):
    """A previous run's files are removed first and the summary is written last: a run that dies
    after its log leaves a folder without summary.json (nothing that looks like a result)."""
    out = tmp_path / "run"
    assert cli.main(_simulate("--duration", "3", out=str(out))) == 0
    assert (out / "summary.json").exists()

    def killed(*args, **kwargs):
        raise KeyboardInterrupt  # stands in for a kill while the plots are drawn

    monkeypatch.setattr(run_files, "plot_errors", killed)
    with pytest.raises(KeyboardInterrupt):
        cli.main(_simulate("--duration", "3", out=str(out)))
    assert not (out / "summary.json").exists()
    assert not (out / "errors.png").exists()  # the old plot is gone too, not left looking current
    assert (out / "log.npz").exists() and not list(out.glob(".*.tmp"))


def test_a_trial_that_never_commands_does_not_report_completed(tmp_path, capsys, monkeypatch):
    """A run whose controller never produced a valid command (here its command log is marked
    invalid throughout) must not say completed, and the CLI exits 3."""
    original = run_files.collect_logs

    def never_valid(run):
        logs = original(run)
        logs["command"][:, 4] = 0.0  # layouts.COMMAND_VALID
        return logs

    monkeypatch.setattr(run_files, "collect_logs", never_valid)
    out = tmp_path / "blind"
    assert cli.main(_simulate("--duration", "3", out=str(out))) == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False
    assert "never produced a valid command" in summary["failure_reason"]
