"""Linearising the plant around a pose; the closed loop is refused with a reason, not an abort."""

import numpy as np
import pytest

from eddy_drake.diagrams.linearization import linearize_station
from eddy_drake.diagrams.simulation import make_simulation
from eddy_drake.physics.dynamics import PAPER_DRAG
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario


def _command(count, source, strength, axis, frequency=15.0):
    u = np.zeros(5 * count)
    u[5 * source : 5 * source + 5] = [strength, *axis, frequency]
    return u


def test_tank_linearisation_has_the_kinematics_drag_and_quadratic_dipole_dependence():
    scenario = load_scenario("square_copper_tank")
    u0 = _command(4, 0, 20.0, (0.0, 0.0, 1.0))
    lin = linearize_station(scenario, dipole_commands=u0)
    assert lin.state_names == [
        "planar_x",
        "planar_y",
        "planar_qz",
        "planar_vx",
        "planar_vy",
        "planar_wz",
    ]
    np.testing.assert_allclose(lin.A[0:3, 3:6], np.eye(3), atol=1e-9)
    np.testing.assert_allclose(lin.A[0:3, 0:3], 0.0, atol=1e-12)
    # Eq. 24 at rest: d(drag)/dv = -a (the paper's linear coefficient); divided by the body's
    # mass (raft + sphere, §5.1) and inertia.  (The quadratic term c |v| v has a kink at v = 0:
    # the central difference over +-h adds c h, 3e-4 of a here.)
    diagonal = scenario_build.rigid_object(scenario).mass_matrix_diagonal
    np.testing.assert_allclose(
        lin.A[3, 3], -PAPER_DRAG.linear_translational / diagonal[0], rtol=1e-3
    )
    # ... plus the sphere's own spin damping in the field (the exact world's motion-induced term,
    # object.motion_induced): d tau_z / d omega_z of the exact spinning sphere, by differences.
    from eddy_drake.physics import exact

    start = scenario_build.initial_pose(scenario)[:3]
    source = scenario_build.source_layout(scenario).positions[0:1]
    phasor = exact.rotating_phasor(20.0, [0.0, 0.0, 1.0])[None]
    h = 1e-3
    spin_torque = [
        exact.sphere_wrench_from_phasors(
            start, source, phasor, 0.02, 5.8e7, angular_velocity=[0.0, 0.0, s]
        )[5]
        for s in (h, -h)
    ]
    spin_damping = (spin_torque[0] - spin_torque[1]) / (2 * h)
    assert spin_damping < 0.0  # it brakes
    np.testing.assert_allclose(
        lin.A[5, 5], (-PAPER_DRAG.linear_rotational + spin_damping) / diagonal[5], rtol=1e-3
    )
    # Eq. 1: every magnitude is proportional to m^2, so d(accel)/dm = 2 accel / m.
    assert np.linalg.norm(lin.f0[3:6]) > 0.0
    np.testing.assert_allclose(lin.B[3:6, 0], 2.0 * lin.f0[3:6] / 20.0, rtol=1e-6)
    # An idle source does nothing to first order; the kinematic rows have no input.
    np.testing.assert_array_equal(lin.B[:, 5:], 0.0)
    np.testing.assert_array_equal(lin.B[0:3], 0.0)
    assert lin.input_names[0:5] == [
        "source_0.dipole_strength",
        "source_0.axis_x",
        "source_0.axis_y",
        "source_0.axis_z",
        "source_0.frequency_hz",
    ]
    affine = lin.affine_system()
    assert affine.A().shape == (6, 6) and affine.B().shape == (6, 20)
    np.testing.assert_allclose(affine.f0(), lin.f0)


def test_six_dof_linearisation_predicts_a_short_step_of_the_plant():
    """x(t) ~ x0 + f0 t + A f0 t^2 / 2 for a short t: the linearisation against the simulated
    plant itself (the station, open loop, without the wrench's hold)."""
    import dataclasses

    from pydrake.systems.analysis import Simulator

    from eddy_drake.diagrams.station import MakeEddyStation

    scenario = load_scenario("regulate_6dof_4_sources")
    pose = scenario_build.initial_pose(scenario)
    u0 = _command(4, 1, 30.0, (0.6, 0.0, 0.8))
    lin = linearize_station(scenario, pose, u0, velocity=[0.001, 0.0, -0.002, 0.01, 0.0, 0.0])
    plain = dataclasses.replace(
        scenario, simulation=dataclasses.replace(scenario.simulation, wrench_update_period_s=0.0)
    )
    station = MakeEddyStation(plain)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    context.SetContinuousState(lin.x0)
    station.GetInputPort("dipole_commands").FixValue(context, u0)
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    t = 0.05
    simulator.AdvanceTo(t)
    x = context.get_continuous_state_vector().CopyToVector()
    second_order = lin.x0 + lin.f0 * t + lin.A @ lin.f0 * t**2 / 2
    first_order = lin.x0 + lin.f0 * t
    # The second-order prediction is much closer than the first-order one: A is right.
    assert np.linalg.norm(x - second_order) < 0.1 * np.linalg.norm(x - first_order)


def test_the_closed_loop_is_refused_with_the_reason():
    sim = make_simulation(load_scenario("square_copper_tank"))
    with pytest.raises(ValueError, match="sample\\s+and hold.*AutoDiff"):
        linearize_station(sim.diagram)
