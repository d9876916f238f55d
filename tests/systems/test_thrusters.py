"""The servicer's thrusters against hand numbers: delta-V = F T / m, propellant = F T / (Isp g0),
the limits clip, a command below the minimum impulse bit does nothing, a couple burns tau / r."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from eddy_drake.physics.thrusters import STANDARD_GRAVITY, ThrusterModel, delta_v_rate
from eddy_drake.systems.thrusters import Thrusters

MASS = 8.0  # kg
INERTIA = 0.4  # kg m^2, each axis
ISP = 65.0  # s
ARM = 0.25  # m
PERIOD = 0.5  # s
MODEL = ThrusterModel(
    max_force=(0.02, 0.02, 0.01),
    max_torque=(0.004, 0.004, 0.004),
    torque_arm=ARM,
    specific_impulse=ISP,
    minimum_impulse_bit=1e-4,
)


def _run(command, duration_s, start_rotation=None, model=MODEL):
    """A lone free servicer driven by a constant command; returns what the test reads."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    body = plant.AddRigidBody(
        "servicer",
        SpatialInertia(MASS, [0.0, 0.0, 0.0], UnitInertia(*(3 * [INERTIA / MASS]), 0, 0, 0)),
    )
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    start = RotationMatrix() if start_rotation is None else start_rotation
    plant.SetDefaultFloatingBaseBodyPose(body, RigidTransform(start, [0.0, 0.0, 0.0]))
    thrusters = builder.AddSystem(
        Thrusters(body.index(), model, mass=MASS, center_of_mass=np.zeros(3), period_s=PERIOD)
    )
    source = builder.AddSystem(ConstantVectorSource(np.asarray(command, float)))
    builder.Connect(source.get_output_port(), thrusters.GetInputPort("thruster_command"))
    builder.Connect(plant.get_body_poses_output_port(), thrusters.GetInputPort("body_poses"))
    builder.Connect(
        thrusters.GetOutputPort("spatial_forces"), plant.get_applied_spatial_force_input_port()
    )
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    simulator.AdvanceTo(duration_s)
    context = thrusters.GetMyContextFromRoot(simulator.get_context())
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    velocity = plant.EvalBodySpatialVelocityInWorld(plant_context, body)
    return {
        "delta_v": thrusters.GetOutputPort("delta_v").Eval(context)[0],
        "propellant": thrusters.GetOutputPort("propellant_used").Eval(context)[0],
        "applied": thrusters.GetOutputPort("applied_wrench").Eval(context),
        "velocity": velocity.translational(),
        "omega": velocity.rotational(),
    }


def test_constant_thrust_gives_f_t_over_m_and_f_t_over_isp_g0():
    force, duration = 0.015, 20.0
    out = _run([force, 0.0, 0.0, 0.0, 0.0, 0.0], duration)
    assert out["delta_v"] == pytest.approx(force * duration / MASS, rel=1e-9)
    assert out["propellant"] == pytest.approx(force * duration / (ISP * STANDARD_GRAVITY), rel=1e-9)
    np.testing.assert_allclose(out["velocity"], [force * duration / MASS, 0, 0], atol=1e-12)


def test_body_frame_force_follows_the_servicer_attitude():
    # Turned 90 degrees about z: the body's x axis is the world's y axis.
    quarter = RotationMatrix.MakeZRotation(np.pi / 2)
    out = _run([0.01, 0.0, 0.0, 0.0, 0.0, 0.0], 10.0, start_rotation=quarter)
    np.testing.assert_allclose(out["velocity"], [0.0, 0.01 * 10.0 / MASS, 0.0], atol=1e-12)


def test_a_couple_burns_tau_over_r_and_gives_no_delta_v():
    torque, duration = 0.002, 10.0
    out = _run([0.0, 0.0, 0.0, 0.0, 0.0, torque], duration)
    assert out["delta_v"] == 0.0
    # Two thrusters of tau / (2 r) each.
    expected = torque / ARM * duration / (ISP * STANDARD_GRAVITY)
    assert out["propellant"] == pytest.approx(expected, rel=1e-9)
    np.testing.assert_allclose(out["omega"], [0.0, 0.0, torque * duration / INERTIA], rtol=1e-9)


def test_limits_clip_each_axis():
    out = _run([1.0, -1.0, 0.5, -1.0, 0.0, 1.0], 1.0)
    np.testing.assert_allclose(out["applied"], [0.02, -0.02, 0.01, -0.004, 0.0, 0.004])


def test_commands_below_the_minimum_impulse_bit_do_nothing():
    # Force impulse 1.9e-4 N * 0.5 s < 1e-4 N s; couple thrusters 4.9e-5 N m / (2 r) * 0.5 s too.
    out = _run([1.9e-4, 0.0, -1.9e-4, 0.0, 4.9e-5, 0.0], 10.0)
    assert out["delta_v"] == 0.0 and out["propellant"] == 0.0
    np.testing.assert_array_equal(out["applied"], np.zeros(6))
    np.testing.assert_array_equal(out["velocity"], np.zeros(3))
    # Just above the bit, the same axis fires.
    fired = MODEL.delivered_wrench([2.1e-4, 0.0, 0.0, 0.0, 0.0, 0.0], PERIOD)
    np.testing.assert_allclose(fired, [2.1e-4, 0, 0, 0, 0, 0])


def test_propellant_and_delta_v_rates_by_hand():
    wrench = [0.01, -0.02, 0.0, 0.0, 0.003, -0.001]
    # (0.01 + 0.02 + (0.003 + 0.001) / 0.25) / (65 g0)
    assert MODEL.propellant_rate(wrench) == pytest.approx(0.046 / (65.0 * 9.80665), rel=1e-14)
    assert delta_v_rate(wrench, 2.0) == pytest.approx(np.sqrt(5e-4) / 2.0, rel=1e-14)
    with pytest.raises(ValueError, match="torque_arm"):
        ThrusterModel((1.0, 1.0, 1.0), (1.0, 1.0, 1.0), 0.0, 60.0)
