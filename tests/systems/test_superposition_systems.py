"""Superposition in the loop: the controller's superposition mode, the phasor plant, and a 6-DOF
regulation closed through PhasorOmnimagnetDriver (true state, no sensing).

Independent checks: the plant's force is the quadratic form of the phasors it is given (written
out here with ``physics_model.sphere_wrench`` for one rotating source); the closed loop is judged by
the position error falling, and by every coil current staying within its limits on the way.
"""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from eddy_drake.common import layouts
from eddy_drake.control.feedback import PdGains
from eddy_drake.physics import physics_model
from eddy_drake.physics import superposition as sp
from eddy_drake.physics.objects import sphere_mass_matrix_diagonal
from eddy_drake.physics.sources import OmnimagnetLimits, equidistant_layout
from eddy_drake.rig import omnimagnet
from eddy_drake.systems.body_state import BodyStateReporter
from eddy_drake.systems.phasor_omnimagnet_driver import PhasorOmnimagnetDriver
from eddy_drake.systems.phasor_wrench_plant import PhasorWrenchPlant
from eddy_drake.systems.wrench_inverse_controller import WrenchInverseController

RADIUS, COPPER, DENSITY = 0.02, 5.8e7, 8940.0
LAYOUT = equidistant_layout(4, 0.1)


def controller(period=0.1):
    mass = sphere_mass_matrix_diagonal(RADIUS, DENSITY)
    return WrenchInverseController(
        LAYOUT.positions,
        policy="inverse_dynamics",
        model="continuous",
        gains=PdGains(1.0, 2.0, 1.0, 2.0),
        weights=np.r_[np.full(3, 1.0), np.full(3, 1e-3)],
        period_s=period,
        max_dipole=40.0,
        frequency_hz=15.0,
        coefficients="experiment",
        density=DENSITY,
        nominal_mass_diagonal=mass,
        actuation="superposition",
    )


def test_superposition_mode_writes_a_valid_phasor_command_and_no_single_source_one():
    system = controller()
    context = system.CreateDefaultContext()
    state = np.zeros(13)
    state[:3] = [0.01, -0.005, 0.004]
    state[3] = 1.0
    desired = np.zeros(19)
    desired[3] = 1.0
    system.GetInputPort("estimated_state").FixValue(context, state)
    system.GetInputPort("desired_state").FixValue(context, desired)
    system.GetInputPort("object_parameters").FixValue(context, [RADIUS, COPPER])
    Simulator(system, context).AdvanceTo(0.05)  # the periodic update at t = 0
    command = system.GetOutputPort("phasor_command").Eval(context)
    assert command[layouts.phasor_command_valid(4)] == 1.0
    assert system.GetOutputPort("command").Eval(context)[layouts.COMMAND_VALID] == 0.0
    phasors = layouts.unpack_phasors(command[:24])
    model = sp.DipoleOrderModel(LAYOUT.positions, RADIUS, COPPER)
    wrench = sp.quadratic_wrench(model.wrench_matrices(state[:3]), sp.stack(phasors))
    assert wrench[:3] @ (-state[:3]) > 0  # pushes towards the reference
    assert np.all(
        [
            np.linalg.svd(np.column_stack([m.real, m.imag]), compute_uv=False)[0] <= 40 + 1e-6
            for m in phasors
        ]
    )


def build(start, duration_check=False):
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    mass = sphere_mass_matrix_diagonal(RADIUS, DENSITY)
    inertia = SpatialInertia(mass[0], np.zeros(3), UnitInertia(*(mass[3:] / mass[0]), 0, 0, 0))
    body = plant.AddRigidBody("sphere", inertia)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    model = sp.DipoleOrderModel(LAYOUT.positions, RADIUS, COPPER)
    world = builder.AddSystem(PhasorWrenchPlant(body.index(), model))
    driver = builder.AddSystem(PhasorOmnimagnetDriver(LAYOUT))
    control = builder.AddSystem(controller())
    reporter = builder.AddSystem(BodyStateReporter(body.index()))
    desired = np.zeros(19)
    desired[3] = 1.0
    reference = builder.AddSystem(ConstantVectorSource(desired))
    parameters = builder.AddSystem(ConstantVectorSource([RADIUS, COPPER]))
    builder.Connect(plant.get_body_poses_output_port(), reporter.GetInputPort("body_poses"))
    builder.Connect(
        plant.get_body_spatial_velocities_output_port(),
        reporter.GetInputPort("body_spatial_velocities"),
    )
    builder.Connect(reporter.GetOutputPort("state"), control.GetInputPort("estimated_state"))
    builder.Connect(reference.get_output_port(), control.GetInputPort("desired_state"))
    builder.Connect(parameters.get_output_port(), control.GetInputPort("object_parameters"))
    builder.Connect(control.GetOutputPort("phasor_command"), driver.GetInputPort("phasor_command"))
    builder.Connect(driver.GetOutputPort("dipole_phasors"), world.GetInputPort("dipole_phasors"))
    builder.Connect(plant.get_body_poses_output_port(), world.GetInputPort("body_poses"))
    builder.Connect(world.get_output_port(), plant.get_applied_spatial_force_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetFreeBodyPose(plant_context, body, RigidTransform(start))
    return diagram, context, driver


@pytest.mark.slow
def test_six_dof_regulation_converges_with_every_source_at_once():
    start = np.array([0.012, -0.008, 0.006])
    diagram, context, driver = build(start)
    simulator = Simulator(diagram, context)
    amplitude = omnimagnet.coil_amplitude_limit(OmnimagnetLimits(), 15.0)
    errors = []
    for t in np.arange(0.5, 8.01, 0.5):
        simulator.AdvanceTo(t)
        driver_context = driver.GetMyContextFromRoot(context)
        currents = driver.GetOutputPort("coil_currents").Eval(driver_context).reshape(4, 3)
        assert np.all(np.abs(currents) <= amplitude * (1 + 1e-12))
        assert np.all(np.abs(currents).sum(axis=1) <= 10.0 * (1 + 1e-12))
        positions = context.get_continuous_state_vector().CopyToVector()[4:7]
        errors.append(np.linalg.norm(positions))
    assert errors[-1] < 0.25 * np.linalg.norm(start)


def test_phasor_plant_force_is_the_physics_model_for_one_rotating_source():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    body = plant.AddRigidBody("sphere", SpatialInertia(1.0, np.zeros(3), UnitInertia(1, 1, 1)))
    plant.Finalize()
    model = sp.DipoleOrderModel(LAYOUT.positions, RADIUS, COPPER)
    world = builder.AddSystem(PhasorWrenchPlant(body.index(), model))
    builder.Connect(plant.get_body_poses_output_port(), world.GetInputPort("body_poses"))
    builder.ExportInput(world.GetInputPort("dipole_phasors"), "phasors")
    builder.ExportOutput(world.get_output_port(), "forces")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    position = np.array([0.01, 0.02, -0.01])
    plant.SetFreeBodyPose(
        plant.GetMyMutableContextFromRoot(context), body, RigidTransform(position)
    )
    axis = np.array([0.3, -0.2, 0.9])
    phasors = np.zeros((4, 3), complex)
    phasors[2] = sp.rotating_phasor(30.0, axis)
    diagram.get_input_port(0).FixValue(context, layouts.pack_phasors(phasors))
    force = diagram.get_output_port(0).Eval(context)[0].F_Bq_W
    want = physics_model.sphere_wrench(position - LAYOUT.positions[2], axis, 30.0, RADIUS, COPPER)
    np.testing.assert_allclose(force.translational(), want[:3], rtol=1e-10)
    np.testing.assert_allclose(force.rotational(), want[3:], rtol=1e-10)
