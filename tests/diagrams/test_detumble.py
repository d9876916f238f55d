"""Detumble mode (§6): the PD law's angular part opposes omega; the closed loop brakes a tumble.

The PD checks use hand-made states and hand-computed expectations; the closed-loop checks use
physical limits: a free sphere in zero field keeps its angular velocity exactly (no torque, an
isotropic inertia), and the controlled one must lose most of it.
"""

import numpy as np
import pytest

from eddy_drake.common import rotations
from eddy_drake.common.layouts import DESIRED_STATE_SIZE, STATE_SIZE
from eddy_drake.control.feedback import PdGains, pd_acceleration
from eddy_drake.diagrams.simulation import run_simulation
from eddy_drake.runs.summary import collect_logs
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError

GAINS = PdGains(
    position_stiffness=0.01,
    position_damping=0.2,
    orientation_stiffness=0.05,
    orientation_damping=0.3,
)


def _state(position, rotation_vector, velocity, omega):
    state = np.zeros(STATE_SIZE)
    state[0:3] = position
    state[3:7] = rotations.quaternion_from_rotation_vector(np.asarray(rotation_vector, float))
    state[7:10] = velocity
    state[10:13] = omega
    return state


def _desired(rotation_vector=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0), alpha=(0.0, 0.0, 0.0)):
    desired = np.zeros(DESIRED_STATE_SIZE)
    desired[3:7] = rotations.quaternion_from_rotation_vector(np.asarray(rotation_vector, float))
    desired[10:13] = omega
    desired[16:19] = alpha
    return desired


def test_detumble_angular_part_is_minus_damping_times_omega():
    omega = np.array([0.1, -0.2, 0.05])
    state = _state([0.01, -0.02, 0.005], [0.4, 0.1, -0.3], [0.001, 0.0, -0.002], omega)
    # A desired orientation, angular velocity and angular acceleration that "track" would use:
    desired = _desired(rotation_vector=(0.0, 0.5, 0.0), omega=(0.0, 0.0, 0.3), alpha=(0.1, 0, 0))
    acceleration = pd_acceleration(state, desired, GAINS, planar=False, orientation_mode="detumble")
    # By hand: -Kd omega = -0.3 * (0.1, -0.2, 0.05).
    np.testing.assert_allclose(acceleration[3:6], [-0.03, 0.06, -0.015], atol=1e-15)
    cosine = acceleration[3:6] @ omega / (np.linalg.norm(acceleration[3:6]) * np.linalg.norm(omega))
    assert cosine == pytest.approx(-1.0, abs=1e-12)  # antiparallel
    # Linear part by hand: Kp (0 - p) + Kd (0 - v).
    expected_linear = 0.01 * np.array([-0.01, 0.02, -0.005]) + 0.2 * np.array([-0.001, 0, 0.002])
    np.testing.assert_allclose(acceleration[0:3], expected_linear, atol=1e-15)


def test_detumble_ignores_orientation_error():
    omega = np.array([0.02, 0.03, -0.01])
    desired = _desired(rotation_vector=(1.0, -0.5, 0.2))
    results = [
        pd_acceleration(_state([0, 0, 0], rv, [0, 0, 0], omega), desired, GAINS, False, "detumble")
        for rv in ([0.0, 0.0, 0.0], [2.0, 1.0, -0.5], [-0.7, 0.0, 1.9])
    ]
    for result in results[1:]:
        np.testing.assert_allclose(result, results[0], atol=1e-15)
    # At rest there is no angular request at all, whatever the orientation error.
    at_rest = pd_acceleration(
        _state([0, 0, 0], [2.0, 1.0, -0.5], [0, 0, 0], [0, 0, 0]), desired, GAINS, False, "detumble"
    )
    np.testing.assert_array_equal(at_rest[3:6], np.zeros(3))
    # "track" does use it: Kp times the error's rotation vector is nonzero here.
    tracking = pd_acceleration(
        _state([0, 0, 0], [2.0, 1.0, -0.5], [0, 0, 0], [0, 0, 0]), desired, GAINS, False
    )
    assert np.linalg.norm(tracking[3:6]) > 0.01


def test_orientation_mode_is_validated():
    with pytest.raises(ValueError, match="orientation_mode"):
        pd_acceleration(
            _state([0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]), _desired(), GAINS, False, "spin"
        )
    with pytest.raises(ScenarioError, match="controller.orientation_mode"):
        load_scenario("detumble_6dof_6_sources", scenario_text="controller: {orientation_mode: x}")
    # A spin belongs to the 6-DOF !Regulate task: the square has no such field.
    with pytest.raises(ScenarioError, match="trajectory.initial_angular_velocity: unknown field"):
        load_scenario(
            "square_copper_tank", scenario_text="trajectory: {initial_angular_velocity: [0, 0, 1]}"
        )
    with pytest.raises(ScenarioError, match="trajectory: !Regulate is the 6-DOF task"):
        load_scenario(
            "square_copper_tank",
            scenario_text="trajectory: !Regulate {initial_angular_velocity: [0, 0, 1]}",
        )


def _spin_and_drift(text, duration):
    scenario = load_scenario("detumble_6dof_6_sources", scenario_text=text)
    logs = collect_logs(run_simulation(scenario, duration_s=duration))
    spin = np.linalg.norm(logs["true_state"][:, 10:13], axis=1)
    drift = np.linalg.norm(logs["true_state"][:, 0:3], axis=1)
    return logs["time"], spin, drift


def test_uncontrolled_sphere_keeps_its_spin():
    # Zero field (every source failed): a free isotropic body, so omega and the position stay.
    _, spin, drift = _spin_and_drift(
        "sources: {failed: [0, 1, 2, 3, 4, 5], controller_knows_failures: false}", 20.0
    )
    expected = np.linalg.norm([0.08, -0.06, 0.09])  # the scenario's initial_angular_velocity
    np.testing.assert_allclose(spin, expected, rtol=1e-9)
    assert drift.max() < 1e-12


def test_closed_loop_detumble_removes_most_of_the_spin():
    times, spin, drift = _spin_and_drift("", 30.0)
    assert spin[0] == pytest.approx(np.linalg.norm([0.08, -0.06, 0.09]))
    # Stated margin: at least 80% of |omega| gone within 30 s (the ideal exp(-0.2 t) gives 99.8%;
    # the residual is set by the tracker's velocity noise, ~1e-3 rad/s).
    assert spin[times >= 20.0].max() < 0.2 * spin[0]
    # ...while the position regulator holds the sphere within 1 cm of the centre (sources at 10 cm).
    assert drift.max() < 0.01
