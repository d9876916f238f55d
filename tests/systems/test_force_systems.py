"""EddyWrenchPlant and TankDrag against the core models, evaluated through Drake ports."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from eddy_drake.diagrams.station import add_wrench_hold
from eddy_drake.physics import dynamics, objects, wrench_model
from eddy_drake.physics.world import ObjectWrenchModel
from eddy_drake.systems.eddy_wrench_plant import EddyWrenchPlant
from eddy_drake.systems.tank_drag import TankDrag

SOURCES = np.array([[0.1, 0.1, -0.08], [-0.1, 0.1, -0.08]])
BODY = BodyIndex(1)  # the object in a plant with only the world before it


def _force_of(system, context):
    (force,) = system.GetOutputPort("spatial_forces").Eval(context)
    assert int(force.body_index) == BODY
    np.testing.assert_array_equal(force.p_BoBq_B, np.zeros(3))
    return np.concatenate([force.F_Bq_W.translational(), force.F_Bq_W.rotational()])


def _fix(system, context, pose, velocity=None, commands=None):
    velocity = np.zeros(6) if velocity is None else velocity
    poses = [RigidTransform(), pose if pose is not None else RigidTransform()]
    velocities = [SpatialVelocity(), SpatialVelocity(velocity[3:], velocity[:3])]
    if system.HasInputPort("body_poses"):
        system.GetInputPort("body_poses").FixValue(context, AbstractValue.Make(poses))
    system.GetInputPort("body_spatial_velocities").FixValue(context, AbstractValue.Make(velocities))
    if commands is not None:
        system.GetInputPort("dipole_commands").FixValue(context, commands)


def test_single_sphere_wrench_equals_the_model_at_its_centre():
    body = objects.single_sphere("copper", 0.02)
    plant = EddyWrenchPlant(BODY, ObjectWrenchModel(body, SOURCES, "fea"))
    context = plant.CreateDefaultContext()
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    commands = np.zeros(10)
    commands[5:10] = [25.0, *axis, 15.0]  # source 1 active
    position = np.array([0.01, -0.02, 0.0])
    _fix(plant, context, RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), position), commands=commands)
    expected = wrench_model.sphere_wrench(position - SOURCES[1], axis, 25.0, 0.02, 5.8e7)
    np.testing.assert_allclose(_force_of(plant, context), expected, rtol=1e-12)


def test_composite_wrench_is_the_sum_moved_to_the_origin_and_follows_the_rotation():
    spheres = (
        objects.Sphere.of("aluminum", 0.01, (0.02, 0.0, 0.0)),
        objects.Sphere.of("copper", 0.008, (-0.015, 0.01, 0.0)),
    )
    body = objects.RigidObject("pair", spheres)
    plant = EddyWrenchPlant(BODY, ObjectWrenchModel(body, SOURCES, "experiment"))
    context = plant.CreateDefaultContext()
    commands = np.zeros(10)
    commands[0:5] = [40.0, 0.0, 0.0, 1.0, 15.0]
    rotation = RollPitchYaw(0.0, 0.0, 0.7)
    origin = np.array([0.0, 0.01, 0.0])
    _fix(plant, context, RigidTransform(rotation, origin), commands=commands)
    expected = np.zeros(6)
    for sphere in spheres:
        lever = rotation.ToRotationMatrix().matrix() @ np.asarray(sphere.offset)
        w = wrench_model.sphere_wrench(
            origin + lever - SOURCES[0],
            [0, 0, 1],
            40.0,
            sphere.radius,
            sphere.conductivity,
            coefficients="experiment",
        )
        expected[:3] += w[:3]
        expected[3:] += w[3:] + np.cross(lever, w[:3])
    np.testing.assert_allclose(_force_of(plant, context), expected, rtol=1e-12)


def test_planar_mode_keeps_only_the_in_plane_components_and_zero_dipole_gives_zero():
    body = objects.single_sphere("copper", 0.02)
    plant = EddyWrenchPlant(BODY, ObjectWrenchModel(body, SOURCES, "fea"), planar=True)
    context = plant.CreateDefaultContext()
    commands = np.zeros(10)
    commands[0:5] = [40.0, 1.0, 0.0, 0.0, 15.0]
    _fix(plant, context, RigidTransform([0.0, 0.0, 0.0]), commands=commands)
    wrench = _force_of(plant, context)
    assert np.all(wrench[2:5] == 0.0) and np.any(wrench[[0, 1, 5]] != 0.0)
    _fix(plant, context, RigidTransform([0.0, 0.0, 0.0]), commands=np.zeros(10))
    assert np.all(_force_of(plant, context) == 0.0)


def test_held_wrench_changes_only_at_its_samples():
    """The station's hold (Drake's ZeroOrderHold on the force list), 1 ms after each 0.25 s tick."""
    body = objects.single_sphere("copper", 0.02)
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem(
        "eddy_wrench_plant", EddyWrenchPlant(BODY, ObjectWrenchModel(body, SOURCES, "fea"))
    )
    held = add_wrench_hold(builder, plant.GetOutputPort("spatial_forces"), 0.25)
    builder.ExportOutput(held, "spatial_forces")
    for name in ("body_poses", "body_spatial_velocities", "dipole_commands"):
        builder.ExportInput(plant.GetInputPort(name), name)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    commands = np.zeros(10)
    commands[0:5] = [40.0, 1.0, 0.0, 0.0, 15.0]
    _fix(diagram, context, RigidTransform([0.0, 0.0, 0.0]), commands=np.zeros(10))
    simulator.Initialize()
    simulator.AdvanceTo(0.1)  # past the first sample (t = 0.001), taken with no field
    assert np.all(_force_of(diagram, context) == 0.0)
    diagram.GetInputPort("dipole_commands").FixValue(context, commands)
    simulator.AdvanceTo(0.2)  # before the next sample at 0.251: still the held zero
    assert np.all(_force_of(diagram, context) == 0.0)
    simulator.AdvanceTo(0.26)
    expected = wrench_model.sphere_wrench(-SOURCES[0], [1, 0, 0], 40.0, 0.02, 5.8e7)
    np.testing.assert_allclose(_force_of(diagram, context), expected, rtol=1e-12)


def test_tank_drag_is_eq_24_on_the_planar_velocity():
    drag = TankDrag(BODY)
    context = drag.CreateDefaultContext()
    velocity = np.array([0.004, -0.003, 0.002, 0.05, -0.04, 0.1])  # [v, w]
    _fix(drag, context, None, velocity=velocity)
    planar = np.array([0.004, -0.003, 0.0, 0.0, 0.0, 0.1])
    speed, spin = 0.005, 0.1
    expected = np.zeros(6)
    expected[:2] = -(8.12e-3 + 2.15 * speed) * planar[:2]
    expected[5] = -(1.13e-5 + 1.90e-4 * spin) * 0.1
    np.testing.assert_allclose(_force_of(drag, context), expected, rtol=1e-12)
    np.testing.assert_allclose(expected, dynamics.drag_wrench(planar), rtol=1e-12)


def test_exact_world_feeds_the_body_spin_to_the_sphere_response():
    from eddy_drake.physics import exact

    body = objects.single_sphere("copper", 0.02)
    commands = np.zeros(10)
    commands[0:5] = [30.0, 0.0, 0.6, 0.8, 15.0]
    position = np.array([0.02, -0.01, 0.0])
    spin = np.array([0.5, -1.0, 4.0])
    forces = {}
    for motion in (True, False):
        plant = EddyWrenchPlant(
            BODY, ObjectWrenchModel(body, SOURCES, "exact", motion_induced=motion)
        )
        context = plant.CreateDefaultContext()
        _fix(
            plant,
            context,
            RigidTransform(position),
            velocity=np.concatenate([[0.01, 0.0, 0.0], spin]),
            commands=commands,
        )
        forces[motion] = _force_of(plant, context)
    expected = exact.sphere_wrench_from_phasors(
        position,
        SOURCES[:1],
        exact.rotating_phasor(30.0, [0.0, 0.6, 0.8])[None],
        0.02,
        5.8e7,
        angular_velocity=spin,
    )
    np.testing.assert_allclose(
        forces[True], expected, rtol=1e-8, atol=1e-9 * np.abs(expected).max()
    )
    at_rest = exact.sphere_wrench(position - SOURCES[0], [0.0, 0.6, 0.8], 30.0, 0.02, 5.8e7)
    np.testing.assert_allclose(forces[False], at_rest, rtol=1e-8)
