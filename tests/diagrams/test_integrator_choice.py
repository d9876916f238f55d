"""The tank scenarios' fixed-step RK2 is exact: between events the world's wrench and the drag are
held, so the planar motion of a body whose centre of mass is its origin is piecewise quadratic in
time, which RK2 integrates without error.  Checked against Drake's error-controlled RK3."""

import numpy as np
import pytest

from eddy_drake.diagrams.simulation import run_simulation
from eddy_drake.runs.summary import collect_logs
from eddy_drake.scenario.loading import load_scenario

RK3 = "simulator_config: {integration_scheme: runge_kutta3, use_error_control: true, accuracy: 1.0e-4}"


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, extra",
    [
        ("square_copper_tank", ""),
        ("block_u_cuboid_tank", ""),
        ("square_copper_tank", "object: {shape: !Library {name: aluminum_box}}\n"),
    ],
)
def test_tank_rk2_matches_error_controlled_rk3_to_rounding(name, extra):
    shipped = load_scenario(name, scenario_text=extra or None)
    assert shipped.simulator_config.integration_scheme == "runge_kutta2"
    reference = load_scenario(name, scenario_text=extra + RK3)
    # 20 s: before the first near tie of the controller's source choice, where any rounding
    # difference (RK2's or another's) sends the two runs along different, equally good paths.
    states = [
        np.asarray(collect_logs(run_simulation(scenario, duration_s=20.0))["true_state"])
        for scenario in (shipped, reference)
    ]
    assert states[0].shape == states[1].shape
    travelled = np.abs(states[1][:, :3] - states[1][0, :3]).max()
    assert travelled > 1e-4  # the body moved: the comparison is not between two rests
    np.testing.assert_allclose(states[0], states[1], rtol=0, atol=1e-12)
