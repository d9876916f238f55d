"""Station keeping: the PD law against hand numbers, and a lone servicer brought home by its
thrusters (critically damped: the error after t is (1 + w t) e^{-w t} of the start)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import RotationalInertia, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from eddy_drake.common import rotations
from eddy_drake.control.station_keeping import StationKeepingGains, station_keeping_wrench
from eddy_drake.physics.thrusters import ThrusterModel
from eddy_drake.systems.joint_state import JointStateReporter
from eddy_drake.systems.station_keeping import StationKeeping
from eddy_drake.systems.thrusters import Thrusters

GAINS = StationKeepingGains(0.01, 0.2, 0.04, 0.4)
IDENTITY = [1.0, 0.0, 0.0, 0.0]
INERTIA = np.diag([1.0, 2.0, 3.0])


def test_position_error_gives_m_kp_error_in_the_body_frame():
    wrench = station_keeping_wrench(
        [0.01, 0, 0], IDENTITY, [0, 0.002, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], IDENTITY,
        GAINS, 5.0, INERTIA,
    )  # fmt: skip
    # f = m (Kp (0 - p) + Kd (0 - v)) = 5 (-0.0001, -0.0004, 0)
    np.testing.assert_allclose(wrench, [-5e-4, -2e-3, 0, 0, 0, 0], atol=1e-15)
    # Turned 90 degrees about z: the world's -x is the body's +y.
    quarter = rotations.quaternion_from_rotation_vector([0.0, 0.0, np.pi / 2])
    turned = station_keeping_wrench(
        [0.01, 0, 0], quarter, [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], quarter,
        GAINS, 5.0, INERTIA,
    )  # fmt: skip
    np.testing.assert_allclose(turned, [0, 5e-4, 0, 0, 0, 0], atol=1e-15)


def test_attitude_error_and_spin_give_inertia_times_the_pd_acceleration():
    # The servicer turned 0.1 rad about z, at rest: tau = I_zz Kq (-0.1) about z.
    turned = rotations.quaternion_from_rotation_vector([0.0, 0.0, 0.1])
    wrench = station_keeping_wrench(
        [0, 0, 0], turned, [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], IDENTITY,
        GAINS, 5.0, INERTIA,
    )  # fmt: skip
    np.testing.assert_allclose(wrench, [0, 0, 0, 0, 0, 3.0 * 0.04 * -0.1], atol=1e-15)
    # No gains: only the gyroscopic term, omega x I omega = (1, 1, 0) x (1, 2, 0) = (0, 0, 1).
    wrench = station_keeping_wrench(
        [0, 0, 0], IDENTITY, [0, 0, 0], [1.0, 1.0, 0], [0, 0, 0], [0, 0, 0], IDENTITY,
        StationKeepingGains(0.0, 0.0, 0.0, 0.0), 5.0, INERTIA,
    )  # fmt: skip
    np.testing.assert_allclose(wrench, [0, 0, 0, 0, 0, 1.0], atol=1e-15)


def test_relative_mode_holds_the_standoff_and_falls_back_inertially():
    keeping = StationKeeping(
        "relative", GAINS, mass=5.0, inertia_body=INERTIA, period_s=0.5, standoff=[0.0, 0.0, -0.3]
    )
    context = keeping.CreateDefaultContext()
    servicer = np.zeros(13)
    servicer[3] = 1.0
    debris = np.zeros(13)
    debris[3] = 1.0
    debris[0:3] = [0.02, 0.0, 0.3]  # the target is the debris + standoff = (0.02, 0, 0)
    debris[7:10] = [0.0, 0.001, 0.0]
    keeping.GetInputPort("servicer_state").FixValue(context, servicer)
    keeping.GetInputPort("debris_state").FixValue(context, debris)
    update = keeping.EvalUniquePeriodicDiscreteUpdate(context)
    np.testing.assert_allclose(
        update.get_vector().CopyToVector(), [5 * 0.01 * 0.02, 5 * 0.2 * 0.001, 0, 0, 0, 0]
    )
    debris[0] = np.nan  # no estimate: hold home (the servicer is there: no command)
    keeping.GetInputPort("debris_state").FixValue(context, debris)
    update = keeping.EvalUniquePeriodicDiscreteUpdate(context)
    np.testing.assert_array_equal(update.get_vector().CopyToVector(), np.zeros(6))


def test_a_non_finite_servicer_state_commands_zero_thrust_through_every_thruster():
    keeping = StationKeeping(
        "inertial", GAINS, mass=5.0, inertia_body=INERTIA, period_s=0.5, standoff=np.zeros(3)
    )
    context = keeping.CreateDefaultContext()
    keeping.GetInputPort("debris_state").FixValue(context, np.full(13, np.nan))
    servicer = np.r_[0.01, 0, 0, 1.0, 0, 0, 0, 0, 0.002, 0, 0, 0, 0]
    keeping.GetInputPort("servicer_state").FixValue(context, servicer)
    update = keeping.EvalUniquePeriodicDiscreteUpdate(context)
    # Finite: f = m (Kp (0 - p) + Kd (0 - v)) = 5 (-1e-4, -4e-4, 0), as by hand above.
    np.testing.assert_allclose(update.get_vector().CopyToVector()[:3], [-5e-4, -2e-3, 0])
    # Thrusters that fire every command (no minimum impulse bit) would pass a NaN on.
    model = ThrusterModel((1.0, 1.0, 1.0), (0.1, 0.1, 0.1), 0.2, 70.0, 0.0)
    for broken in (np.nan, np.inf):
        for index in (0, 3, 8, 12):  # position, quaternion, velocity, angular velocity
            state = servicer.copy()
            state[index] = broken
            keeping.GetInputPort("servicer_state").FixValue(context, state)
            command = keeping.EvalUniquePeriodicDiscreteUpdate(context).get_vector()
            np.testing.assert_array_equal(command.CopyToVector(), np.zeros(6))
            delivered = model.delivered_wrench(command.CopyToVector(), 0.5)
            np.testing.assert_array_equal(delivered, np.zeros(6))
    zero_quaternion = servicer.copy()
    zero_quaternion[3] = 0.0
    keeping.GetInputPort("servicer_state").FixValue(context, zero_quaternion)
    command = keeping.EvalUniquePeriodicDiscreteUpdate(context).get_vector().CopyToVector()
    np.testing.assert_array_equal(command, np.zeros(6))


@pytest.mark.slow
def test_a_lone_servicer_is_brought_home_by_its_thrusters():
    mass, offset, duration = 10.0, np.array([0.05, -0.03, 0.02]), 60.0
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    center_of_mass = np.array([0.0, 0.0, -0.2])
    body = plant.AddRigidBody(
        "servicer",
        SpatialInertia.MakeFromCentralInertia(
            mass, center_of_mass, RotationalInertia(0.2, 0.25, 0.15)
        ),
    )
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    model = ThrusterModel((1.0, 1.0, 1.0), (0.1, 0.1, 0.1), 0.2, 70.0, 0.0)
    thrusters = builder.AddSystem(
        Thrusters(body.index(), model, mass=mass, center_of_mass=center_of_mass, period_s=0.05)
    )
    # Fast gains against the 0.05 s period: w = 0.2 rad/s, critically damped.
    gains = StationKeepingGains(0.04, 0.4, 0.04, 0.4)
    keeping = builder.AddSystem(
        StationKeeping(
            "inertial", gains, mass=mass, inertia_body=np.diag([0.2, 0.25, 0.15]), period_s=0.05,
            standoff=np.zeros(3),
        )
    )  # fmt: skip
    state = builder.AddSystem(JointStateReporter(plant, body))
    builder.Connect(plant.get_state_output_port(), state.GetInputPort("plant_state"))
    builder.Connect(state.GetOutputPort("state"), keeping.GetInputPort("servicer_state"))
    builder.Connect(
        keeping.GetOutputPort("thruster_command"), thrusters.GetInputPort("thruster_command")
    )
    builder.Connect(plant.get_body_poses_output_port(), thrusters.GetInputPort("body_poses"))
    builder.Connect(
        thrusters.GetOutputPort("spatial_forces"), plant.get_applied_spatial_force_input_port()
    )
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    keeping.GetInputPort("debris_state").FixValue(
        keeping.GetMyMutableContextFromRoot(context), np.full(13, np.nan)
    )
    tilt = rotations.quaternion_to_matrix(rotations.quaternion_from_rotation_vector([0, 0, 0.05]))
    plant.SetFreeBodyPose(plant_context, body, RigidTransform(RotationMatrix(tilt), offset))
    plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity(np.zeros(3), np.zeros(3)))
    simulator.AdvanceTo(duration)
    pose = plant.EvalBodyPoseInWorld(plant_context, body)
    # Critically damped at w = 0.2 rad/s: (1 + w t) e^{-w t} = 13 e^{-12} ~ 8e-5 of the start
    # (the 0.05 s sample-and-hold adds a little lag); the attitude the same way.
    w = 0.2
    bound = 5 * (1 + w * duration) * np.exp(-w * duration)
    assert np.linalg.norm(pose.translation()) <= bound * np.linalg.norm(offset)
    angle = rotations.angle_between(pose.rotation().ToQuaternion().wxyz(), [1.0, 0, 0, 0])
    assert angle <= bound * 0.05
    delta_v = thrusters.GetOutputPort("delta_v").Eval(thrusters.GetMyContextFromRoot(context))[0]
    # It had to cover at least the distance: dV >= the peak speed, and >= 2 |offset| / duration.
    assert delta_v >= 2 * np.linalg.norm(offset) / duration
