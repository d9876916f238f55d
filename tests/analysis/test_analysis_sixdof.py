"""Smoke tests of the 6-DOF experiment scripts (Fig. 6, Fig. 13, detumbling) on tiny cases.

Each runs a script's own ``main`` on a few short trials into tmp_path and checks the JSON's structure
and a physical property (errors shrink under control, the same poses for both models, a free body
keeps its spin).  The ideal closed loop of Fig. 13 is checked against the hand-solved critically
damped response.
"""

import json

import numpy as np
import pytest

from analysis.beyond import detumble
from analysis.paper import fig6_model_comparison, fig13_sources_6dof
from eddy_drake.scenario.loading import load_scenario


@pytest.mark.slow
def test_fig6_tiny_run(tmp_path):
    fig6_model_comparison.main(
        ["--trials", "1", "--duration", "60", "--workers", "1", "--out", str(tmp_path)]
    )
    payload = json.loads((tmp_path / "fig6_model_comparison.json").read_text())
    assert (tmp_path / "fig6_model_comparison.png").stat().st_size > 0
    assert set(payload["summary"]) == {"2_sources", "4_sources"}
    for block in payload["summary"].values():
        assert set(block["per_model"]) == {"continuous", "discrete"}
        assert set(block["mann_whitney"]) >= {"position_path_length", "orientation_path_length"}
    trials = payload["trials"]
    assert len(trials) == 4
    # One pose for all four configurations, inside the sampled cube.
    assert len({round(t["initial_position_error_m"], 12) for t in trials}) == 1
    assert trials[0]["initial_position_error_m"] <= np.sqrt(3) * 0.02
    for trial in trials:
        # 60 s is about one PD time constant times six: the error must have shrunk a lot.
        assert trial["final_position_error_m"] < 0.5 * trial["initial_position_error_m"]
        if trial["settled"]:
            assert trial["position_path_length"] >= 1.0 - 1e-9


def test_fig6_settling_needs_a_hold():
    times = np.arange(0.0, 200.0, 1.0)
    states = np.zeros((times.size, 13))
    states[:, 3] = 1.0
    states[:, 0] = 0.01 * np.exp(-times / 10.0)  # inside 1% of 10 mm from t = 47 s on
    settled = fig6_model_comparison.trial_metrics(times, states, hold_s=100.0)
    assert settled["settled"] and settled["settling_time_s"] == pytest.approx(47.0)
    # A straight monotone path: normalised length (1 - e^-4.7) / 0.99.
    assert settled["position_path_length"] == pytest.approx((1 - np.exp(-4.7)) / 0.99, rel=1e-9)
    late = fig6_model_comparison.trial_metrics(times, states, hold_s=160.0)
    assert not late["settled"] and late["position_path_length"] is None


@pytest.mark.slow  # seconds of CPU: the full suite runs it, the fast tier stays short
def test_fig13_nominal_matches_the_critically_damped_response():
    # A pure setpoint: with Kp = 0.01, Kd = 0.2 the ideal loop is e(t) = e0 (1 + w t) exp(-w t),
    # w = 0.1 rad/s; the 0.5 s sample-and-hold perturbs it by a few percent of e0.
    scenario = load_scenario(
        "regulate_6dof_2_sources",
        scenario_text="trajectory: {duration_s: 0.0, initial_rotation_vector: [0.0, 0.0, 0.3]}",
    )
    times = np.arange(0.0, 80.0, 1.0)
    nominal = fig13_sources_6dof.nominal_trajectory(scenario, times)
    start = np.linalg.norm(scenario.trajectory.initial_position)
    expected = start * (1.0 + 0.1 * times) * np.exp(-0.1 * times)
    np.testing.assert_allclose(np.linalg.norm(nominal[:, 0:3], axis=1), expected, atol=0.03 * start)
    # The rotation about a fixed axis follows the same law (same gains).
    angle = 2.0 * np.arctan2(np.linalg.norm(nominal[:, 4:7], axis=1), np.abs(nominal[:, 3]))
    np.testing.assert_allclose(angle, 0.3 * (1 + 0.1 * times) * np.exp(-0.1 * times), atol=0.01)


@pytest.mark.slow
def test_fig13_tiny_run(tmp_path):
    fig13_sources_6dof.main(
        [
            "--counts",
            "2",
            "--seeds",
            "1",
            "--duration",
            "20",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
        ]
    )
    payload = json.loads((tmp_path / "fig13_sources_6dof.json").read_text())
    assert (tmp_path / "fig13_sources_6dof.png").stat().st_size > 0
    block = payload["summary"]["2_sources"]
    for key in fig13_sources_6dof.ERROR_KEYS:
        assert {"final_mean", "time_mean_mean"} <= set(block[key])
    trial = payload["trials"][0]
    # Both start from the same pose: zero trajectory error at t = 0, pose error = the offset.
    assert trial["trajectory_position_error_m"][0] == pytest.approx(0.0, abs=1e-9)
    offset = np.linalg.norm(payload["settings"]["initial_position_m"])
    assert trial["pose_position_error_m"][0] == pytest.approx(offset, rel=1e-4)  # 5 digits


@pytest.mark.slow
def test_detumble_tiny_run(tmp_path):
    detumble.main(["--trials", "1", "--duration", "25", "--workers", "1", "--out", str(tmp_path)])
    payload = json.loads((tmp_path / "detumble.json").read_text())
    assert (tmp_path / "detumble.png").stat().st_size > 0
    summary = payload["summary"]
    assert set(summary) == set(detumble.CONFIGURATIONS)
    assert summary["uncontrolled"]["never_reached_90_percent"] == 1
    assert summary["uncontrolled"]["residual_over_initial"]["mean"] == pytest.approx(1.0, abs=1e-9)
    for configuration in ("6_sources", "4_sources"):
        assert summary[configuration]["residual_over_initial"]["mean"] < 0.2
        assert summary[configuration]["time_to_90_percent_s"]["n"] == 1
