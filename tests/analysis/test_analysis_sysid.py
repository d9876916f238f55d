"""Smoke tests of the identification analyses (Figs. 7-11) on tiny cases: files, JSON structure, and
physical properties (L_w's degenerate minimum at r -> 0, the prior pulling toward its centre, the
estimator's warm-up and the fixed baselines)."""

import json

import numpy as np
import pytest

from analysis.paper import fig7_loss_landscape, fig8_sysid_robustness, fig9_adaptive_spheres

pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings("ignore::RuntimeWarning")]


@pytest.fixture(autouse=True)
def _log_cache(tmp_path, monkeypatch):
    """The logged trials' machine-wide cache (analysis.common.runner.cached_logs) in a temp folder."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))


def test_fig7_quick_finds_the_wrench_loss_degenerate_minimum(tmp_path):
    result = fig7_loss_landscape.main(
        ["--quick", "--duration", "60", "--points", "25", "--workers", "1", "--out", str(tmp_path)]
    )
    assert (tmp_path / "fig7_loss_landscape.png").stat().st_size > 0
    saved = json.loads((tmp_path / "fig7_loss_landscape.json").read_text())
    assert set(saved["data"]) == {"true_state", "tracker"}
    clean = saved["data"]["true_state"]["world_table_1_set"]
    r_min = saved["settings"]["radii_m"][0]
    # Eq. 21: wrench and mass both vanish as r -> 0, so L_w is smallest at the lower bound ...
    assert clean["wrench_global_minimum_m"] == pytest.approx(r_min)
    assert clean["wrench_loss_at_r_min_over_truth"] < 1.0
    # ... while Eq. 20 is worse there than at the truth (nothing predicted vs the observed motion).
    assert clean["acceleration_loss_at_r_min_over_truth"] > 1.0
    assert r_min < clean["acceleration_global_minimum_m"] < 0.1
    assert len(saved["data"]["tracker"]["curves"]["world_acceleration_loss"]) == 25
    assert result["settings"]["duration_s"] == 60.0


def test_fig8_quick_the_prior_pulls_the_fits_toward_its_centre(tmp_path, monkeypatch):
    argv = ["--quick", "--duration", "80", "--starts", "6", "--grid", "6", "--minibatch-time"]
    argv += ["30", "--workers", "1", "--out", str(tmp_path)]
    fig8_sysid_robustness.main(argv)
    # Through the runner: one logged trial, 2 cases x 3 panels x 6 starts identification trials.
    sweeps = tmp_path / "sweeps"
    assert len(list((sweeps / "fig8_sysid_robustness_trial" / "trials").glob("*.json"))) == 1
    assert len(list((sweeps / "fig8_sysid_robustness" / "trials").glob("*.json"))) == 36
    first = (tmp_path / "fig8_sysid_robustness.json").read_text()

    def never(*args, **kwargs):
        raise AssertionError("a rerun must reuse the finished trials")

    from analysis.common import runner as experiment

    monkeypatch.setattr(experiment, "_simulate_logs", never)
    monkeypatch.setattr(fig8_sysid_robustness, "start_trial", never)
    fig8_sysid_robustness.main(argv)
    assert (tmp_path / "fig8_sysid_robustness.json").read_text() == first
    monkeypatch.undo()
    # A worker's trial reads the logs from the machine's cache, not by simulating again, and
    # gives the stored result.
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(experiment, "_simulate_logs", never)
    experiment._LOGS.clear()
    fig8_sysid_robustness._INPUTS.clear()
    from eddy_drake.runs.sweep import load_records
    from eddy_drake.runs.sweep_spec import Trial

    record = load_records(sweeps / "fig8_sysid_robustness")[7]
    trial = Trial.from_dict(record["trial"])
    again = fig8_sysid_robustness.start_trial(trial.resolve()[0], **trial.kwargs)
    assert again == record["result"]
    assert (tmp_path / "fig8_sysid_robustness.png").stat().st_size > 0
    saved = json.loads((tmp_path / "fig8_sysid_robustness.json").read_text())
    centre = np.array(saved["settings"]["estimator_spec"]["prior_center"]) * [1.0, 1e-9]
    for case in saved["cases"].values():
        assert set(case["panels"]) == {"full", "minibatch", "minibatch_prior"}
        distances = {}
        for key, panel in case["panels"].items():
            final = np.array(panel["final_parameters"])
            assert final.shape == (6, 2)
            assert np.all((final[:, 0] >= 0.001) & (final[:, 0] <= 0.1))
            assert np.all((final[:, 1] >= 2e6) & (final[:, 1] <= 8e7))
            assert 0.0 <= panel["fraction_in_global_minimum_region"] <= 1.0
            assert len(panel["paths"]) == 6
            distances[key] = np.mean(np.linalg.norm(final * [1.0, 1e-9] - centre, axis=1))
        # Eq. 25 on the same mini-batch and starts: the fits end nearer to lambda_p.
        assert distances["minibatch_prior"] < distances["minibatch"]


def test_fig9_quick_trials_warm_up_and_baselines_stay_fixed(tmp_path):
    fig9_adaptive_spheres.main(
        [
            "--quick",
            "--duration",
            "40",
            "--configurations",
            "inverse_dynamics_prior,continuous_known",
            "--materials",
            "copper",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
        ]
    )
    for name in ["fig9_paths.png", "fig10_errors.png", "fig11_parameters.png"]:
        assert (tmp_path / name).stat().st_size > 0
    saved = json.loads((tmp_path / "fig9_adaptive_spheres.json").read_text())
    assert set(saved["groups"]) == {"inverse_dynamics_prior/copper", "continuous_known/copper"}
    trials = {t["configuration"]: t for t in saved["trials"]}
    for trial in trials.values():
        assert trial["completed"]  # 40 s from the start pose cannot reach a wall
        assert 0.0 < trial["mean_position_error_m"] < 0.05
        assert 0.0 <= trial["saturation_fraction"] <= 1.0
    known = trials["continuous_known"]["series"]
    assert set(known["radius_m"]) == {0.02} and set(known["conductivity"]) == {5.8e7}
    adaptive = trials["inverse_dynamics_prior"]["series"]
    times = np.array(adaptive["time_s"])
    radius = np.array(adaptive["radius_m"])
    warm_up = times < 20.0  # estimator.start_time_s: the paper's initial r = 0.01 m until then
    assert np.all(radius[warm_up] == 0.01)
    assert np.all((radius >= 0.001) & (radius <= 0.1))
