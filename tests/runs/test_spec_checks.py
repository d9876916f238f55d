"""Sweep specs are checked like scenarios (types, finite ranges, seeds, a cap on the trials, no
duplicate keys), ``trial:`` names only registered trial functions, and a Dask or Ray address
that does not answer is one line and exit 2 within the connection timeout."""

import socket
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from eddy_drake.cli import main as cli
from eddy_drake.runs import trial_registry
from eddy_drake.runs.sweep import SweepError, make_executor
from eddy_drake.runs.sweep_spec import MAX_TRIALS, SpecError, check_spec, expand, load_spec

NAN = float("nan")
TINY = "simulation: {duration_s: 8.0, log_period_s: 0.5}"


def _spec(**extra) -> dict:
    spec = {"name": "tiny", "scenario": "square_copper_tank", "scenario_text": TINY, "seeds": 1}
    spec.update(extra)
    return spec


@trial_registry.register_trial
def registered_trial(scenario) -> dict:
    return {"name": scenario.name}


def _cli_error(argv, capsys) -> str:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("eddy-drake: "), err
    return err


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (
            {"random": {"draws": 2, "fields": {"object.shape.radius": {"uniform": [NAN, 1]}}}},
            "random.fields.object.shape.radius.uniform: the bounds must be finite",
        ),
        (
            {"random": {"draws": 2, "fields": {"object.shape.radius": {"uniform": [0.01, "x"]}}}},
            "random.fields.object.shape.radius.uniform: expected numbers",
        ),
        (
            {"random": {"draws": 2, "fields": {"controller.force_weight": {"normal": [1, -1]}}}},
            "normal: std < 0",
        ),
        ({"report": "mean_position_error_m"}, "report: expected a mapping"),
        ({"report": {"by": "controller.model"}}, "report.by: expected a list of field names"),
        ({"report": {"metric": ["x"]}}, "report.metric: unknown field"),
        ({"seeds": 10**9}, f"seeds: a count must be in [1, {MAX_TRIALS}]"),
        ({"seeds": 1.5}, "seeds: expected a count"),
        ({"seeds": [0, -1]}, "seeds[1]: must be an integer in [0, 4294967295]"),
        ({"seeds": [2**32]}, "seeds[0]: must be an integer in [0, 4294967295]"),
        (
            {"random": {"draws": 1, "seed": -1, "fields": {"name": {"choice": ["a"]}}}},
            "random.seed",
        ),
        ({"grid": {5: [1]}}, "grid: 5 is not a dotted scenario field"),
        ({"grid": {"controller.model": "continuous"}}, "grid.controller.model: expected a non"),
        ({"name": ["x"]}, "name: expected text"),
        ({"scenario_text": 5}, "scenario_text: expected YAML text"),
        ({"trial_kwargs": {"not an argument": 1}}, "trial_kwargs"),
        (
            {"seeds": 100, "grid": {"controller.force_weight": list(range(101))}},
            f"more than the {MAX_TRIALS} a spec may hold",
        ),
    ],
)
def test_bad_specs_are_one_line_naming_the_field(change, expected):
    spec = _spec(**change)
    with pytest.raises(SpecError) as error:
        expand(spec)
    assert expected in str(error.value) and "\n" not in str(error.value), str(error.value)


def test_a_nan_range_from_a_spec_file_is_refused(tmp_path, capsys):
    path = tmp_path / "nan.yaml"
    path.write_text(
        "scenario: square_copper_tank\n"
        "random: {draws: 2, fields: {object.shape.radius: {uniform: [.nan, 0.02]}}}\n"
    )
    err = _cli_error(["sweep", str(path), "--out", str(tmp_path / "out")], capsys)
    assert "uniform: the bounds must be finite" in err


def test_a_billion_seeds_is_refused_before_anything_is_expanded(tmp_path, capsys):
    path = tmp_path / "many.yaml"
    path.write_text("scenario: square_copper_tank\nseeds: 1000000000\n")
    err = _cli_error(["sweep", str(path), "--out", str(tmp_path / "out")], capsys)
    assert f"[1, {MAX_TRIALS}]" in err
    assert not (tmp_path / "out").exists()


def test_duplicate_keys_in_a_spec_are_an_error_naming_both_lines(tmp_path):
    path = tmp_path / "duplicate.yaml"
    path.write_text("scenario: square_copper_tank\nseeds: 2\nname: a\nseeds: 3\n")
    with pytest.raises(SpecError, match=r"line 4: duplicate key 'seeds' \(first on line 2\)"):
        load_spec(path)
    text = (
        "scenario: square_copper_tank\nscenario_text: |\n  controller: {period_s: 1, period_s: 2}\n"
    )
    path.write_text(text)
    with pytest.raises(SpecError, match="scenario_text: line 1: duplicate key 'period_s'"):
        expand(load_spec(path))


def test_a_spec_file_is_bounded_like_a_scenario(tmp_path):
    with pytest.raises(SpecError, match="not a regular file"):
        load_spec("/dev/zero")
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(
        "a: &a [x, x, x, x, x, x, x, x, x]\n"
        + "".join(
            f"{n}: &{n} [{', '.join([f'*{p}'] * 9)}]\n"
            for p, n in zip("abcdefg", "bcdefgh", strict=False)
        )
    )
    with pytest.raises(SpecError, match="more than"):
        load_spec(bomb)


def test_trial_names_only_registered_functions_and_never_imports_another(tmp_path, monkeypatch):
    marker = tmp_path / "imported"
    (tmp_path / "spec_payload.py").write_text(
        f"open({str(marker)!r}, 'w').close()\n\ndef run(scenario):\n    return {{}}\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    for named in ("spec_payload:run", "os:system", "summary", 5):
        with pytest.raises(SpecError, match="is not a registered trial function"):
            check_spec(_spec(trial=named))
    assert not marker.exists() and "spec_payload" not in sys.modules
    # Registered: the package's by name or path, a decorated function by its module:function.
    (default,) = expand(_spec())
    assert default.function == "eddy_drake.runs.sweep:summary_trial"
    assert expand(_spec(trial="summary_trial"))[0].function == default.function
    path = f"{__name__}:registered_trial"
    assert expand(_spec(trial=path))[0].function == path


@pytest.mark.parametrize("executor", ["dask", "ray"])
def test_a_refused_address_is_one_line_and_exit_2(executor, tmp_path, capsys):
    pytest.importorskip("distributed" if executor == "dask" else "ray")
    closed = socket.socket()
    closed.bind(("127.0.0.1", 0))
    port = closed.getsockname()[1]
    closed.close()  # nothing listens on it now
    spec = tmp_path / "spec.yaml"
    spec.write_text(f"scenario: square_copper_tank\nscenario_text: '{TINY}'\n")
    argv = ["sweep", str(spec), "--out", str(tmp_path / "out"), "--executor", executor]
    err = _cli_error([*argv, "--address", f"127.0.0.1:{port}"], capsys)
    assert "--address: cannot reach the" in err and f"127.0.0.1:{port}" in err


def test_a_malformed_dask_address_is_one_line():
    pytest.importorskip("distributed")
    with pytest.raises(
        SweepError, match="--address: cannot connect to the Dask scheduler"
    ) as error:
        make_executor("dask", 1, "no port here", timeout_s=5.0)
    assert "\n" not in str(error.value)


def test_a_dask_scheduler_that_never_answers_times_out_with_one_line(loopback_server):
    pytest.importorskip("distributed")
    address = f"tcp://{loopback_server()}"
    with pytest.raises(SweepError, match=r"no answer from the Dask scheduler .* within 1 s"):
        make_executor("dask", 1, address, timeout_s=1.0)


SPEC_TOKENS = list("[]{}:,-&*!|'\"#\n 0123456789.-") + [
    "scenario: square_copper_tank\n",
    "seeds: ",
    "grid: ",
    "random: ",
    "draws: ",
    "fields: ",
    "uniform: ",
    "choice: ",
    "rotation: ",
    "report: ",
    "trial: ",
    "trial_kwargs: ",
    "controller.model",
    ".nan",
    "1e9",
    "-1",
    "\n  ",
]


@settings(max_examples=200, deadline=None)
@given(text=st.lists(st.sampled_from(SPEC_TOKENS), max_size=40).map("".join))
def test_fuzzed_specs_raise_only_spec_errors(text, tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "spec.yaml"
    path.write_text(text)
    try:
        check_spec(load_spec(path))
    except SpecError as error:
        assert "\n" not in str(error), str(error)


@pytest.mark.slow
@pytest.mark.parametrize("executor", ["dask", "ray"])
def test_a_cluster_that_never_answers_ends_the_command_with_exit_2(
    executor, tmp_path, loopback_server
):
    pytest.importorskip("distributed" if executor == "dask" else "ray")
    address = loopback_server()
    spec = tmp_path / "spec.yaml"
    spec.write_text(f"scenario: square_copper_tank\nscenario_text: '{TINY}'\n")
    command = [sys.executable, "-m", "eddy_drake.cli.main", "sweep", str(spec)]
    command += ["--out", str(tmp_path / "out"), "--executor", executor, "--address", address]
    done = subprocess.run(command, capture_output=True, text=True, timeout=180)
    assert done.returncode == 2, done.stderr
    # One line and nothing else: no log line of the engine around the verdict.
    (verdict,) = done.stderr.splitlines()
    assert verdict.startswith("eddy-drake: --address: no answer from the") and address in verdict
