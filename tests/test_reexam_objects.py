"""The sensitivity studies' measurements (analysis/reexam_objects.py) against independent numbers."""

import math

import numpy as np
import pytest

from analysis import detumble, reexam_objects


def test_centred_mean_of_a_ramp_is_the_ramp_inside_and_the_half_window_mean_at_the_edge():
    t = np.arange(0.0, 101.0, 1.0)
    smooth = reexam_objects.centred_mean(t, t.copy(), 10.0)
    np.testing.assert_allclose(smooth[5:-5], t[5:-5])
    assert smooth[0] == pytest.approx(np.mean(np.arange(0.0, 6.0)))


def test_recovery_time_of_a_step_excursion():
    """Error 1 before the burst (band 1), 5 during it and until 358 s, 1 again from 360 s: the
    first centred 10 s window without a 5 is at 364 s (samples 2 s apart), and None when the
    series ends inside the hold."""
    t = np.arange(0.0, 600.0, 2.0)
    error = np.ones_like(t)
    error[(t >= 300.0) & (t < 360.0)] = 5.0  # burst 300-320 s, excursion until 360 s
    value, band, peak = reexam_objects.recovery_time(t, error, 300.0, 320.0, 10.0, 60.0)
    assert band == pytest.approx(1.0)
    assert peak == pytest.approx(5.0)
    assert value == pytest.approx(364.0 - 320.0)
    assert reexam_objects.recovery_time(t, error, 300.0, 320.0, 10.0, 300.0)[0] is None


def test_world_equal_to_the_controllers_model_gives_torque_ratio_one():
    """With the world on the controller's own Table-1 set, every command's torque ratio is 1, and
    the spin then decays at the commanded rate (90 % near ln 10 / K_w)."""
    from eddy_drake.config import load_scenario

    spin = detumble.sample_spins(1, 7)[0]
    text = detumble.scenario_text("6_sources", spin, 16.0, 0)
    text += "object: {truth_model: experiment}\ncontroller: {coefficients: experiment}\n"
    scenario = load_scenario(detumble.SCENARIO, scenario_text=text)
    result = reexam_objects.detumble_trial(scenario)
    ratios = result["ratios"]
    assert ratios["decay_steps"] > 10
    for key in ("torque", "force"):
        assert ratios[key]["q1"] == pytest.approx(1.0, abs=1e-9)
        assert ratios[key]["q3"] == pytest.approx(1.0, abs=1e-9)
    gain = scenario.controller.orientation_damping
    assert result["time_to_90_percent_s"] == pytest.approx(math.log(10.0) / gain, rel=0.15)
