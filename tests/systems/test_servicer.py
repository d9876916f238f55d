"""The servicer that carries the sources: its frame, the reaction, and the momentum it conserves.

Independent numbers: the wrench of sources placed by hand at their world positions (no frame
change), the action-reaction balance about arbitrary points, the plant's own spatial momentum
(``CalcSpatialMomentumInWorldAboutPoint``) over a closed-loop detumble, and the fixed-source run
that an immovable servicer must reproduce.
"""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.tree import BodyIndex

from eddy_drake.diagrams.simulation import make_simulation, run_simulation, simulator_for
from eddy_drake.physics import objects, reaction, wrench_model
from eddy_drake.physics.world import ObjectWrenchModel
from eddy_drake.runs.summary import collect_logs
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError
from eddy_drake.systems.eddy_wrench_plant import EddyWrenchPlant
from eddy_drake.systems.phasor_wrench_plant import PhasorWrenchPlant

MOUNTS = np.array([[0.1, 0.0, 0.0], [0.0, -0.1, 0.02]])  # servicer frame
DEBRIS, SERVICER = BodyIndex(1), BodyIndex(2)
SERVICER_POSE = RigidTransform(RollPitchYaw(0.4, -0.3, 1.1), [0.03, -0.02, 0.01])
DEBRIS_POSE = RigidTransform(RollPitchYaw(0.2, 0.5, -0.7), [0.02, 0.01, -0.015])


def _forces(system, context):
    forces = system.GetOutputPort("spatial_forces").Eval(context)
    assert [int(f.body_index) for f in forces] == [int(DEBRIS), int(SERVICER)]
    for force in forces:
        np.testing.assert_array_equal(force.p_BoBq_B, np.zeros(3))
    return [np.concatenate([f.F_Bq_W.translational(), f.F_Bq_W.rotational()]) for f in forces]


def _fix_poses(system, context, spin=(0.0, 0.0, 0.0)):
    poses = [RigidTransform(), DEBRIS_POSE, SERVICER_POSE]
    system.GetInputPort("body_poses").FixValue(context, AbstractValue.Make(poses))
    if system.HasInputPort("body_spatial_velocities"):
        velocities = [SpatialVelocity(), SpatialVelocity(np.asarray(spin), np.zeros(3))]
        velocities.append(SpatialVelocity())
        system.GetInputPort("body_spatial_velocities").FixValue(
            context, AbstractValue.Make(velocities)
        )


def _world_mounts():
    return SERVICER_POSE.translation() + MOUNTS @ SERVICER_POSE.rotation().matrix().T


def _balance_about(point, debris_wrench, servicer_wrench):
    """Total force and total torque about ``point`` of the two wrenches (each about its origin)."""
    p_b, p_s = DEBRIS_POSE.translation(), SERVICER_POSE.translation()
    force = debris_wrench[:3] + servicer_wrench[:3]
    torque = (
        debris_wrench[3:]
        + np.cross(p_b - point, debris_wrench[:3])
        + servicer_wrench[3:]
        + np.cross(p_s - point, servicer_wrench[:3])
    )
    return force, torque


def test_reaction_is_the_opposite_wrench_about_any_point():
    # By hand: f = (1, 0, 0) at p_B = (0, 2, 0), tau_B = (0, 0, 0.5), servicer at the origin:
    # tau_S = -(0.5 + (2 y) x (1 x)) = -(0.5 - 2) z = 1.5 z.
    opposite = reaction.reaction_wrench([1.0, 0, 0, 0, 0, 0.5], [0.0, 2.0, 0.0], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(opposite, [-1.0, 0, 0, 0, 0, 1.5], atol=0.0)
    rng = np.random.default_rng(3)
    wrench, p_b, p_s, point = (
        rng.normal(size=6),
        rng.normal(size=3),
        rng.normal(size=3),
        rng.normal(size=3),
    )
    back = reaction.reaction_wrench(wrench, p_b, p_s)
    np.testing.assert_allclose(wrench[:3] + back[:3], 0.0, atol=1e-15)
    total = (
        wrench[3:] + np.cross(p_b - point, wrench[:3]) + back[3:] + np.cross(p_s - point, back[:3])
    )
    np.testing.assert_allclose(total, 0.0, atol=1e-14)


def test_servicer_frame_wrench_equals_sources_placed_in_the_world():
    sphere = objects.single_sphere("copper", 0.02)
    plant = EddyWrenchPlant(
        DEBRIS, ObjectWrenchModel(sphere, MOUNTS, "fea"), servicer_index=SERVICER
    )
    context = plant.CreateDefaultContext()
    _fix_poses(plant, context)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])  # world frame
    commands = np.zeros(10)
    commands[5:10] = [25.0, *axis, 15.0]  # source 1
    plant.GetInputPort("dipole_commands").FixValue(context, commands)
    debris, servicer = _forces(plant, context)
    # The analytic wrench (Eqs. 1-16) of the source at its world position: no frame change.
    rho = DEBRIS_POSE.translation() - _world_mounts()[1]
    expected = wrench_model.sphere_wrench(rho, axis, 25.0, 0.02, 5.8e7)
    np.testing.assert_allclose(debris, expected, rtol=1e-12)
    for point in (np.zeros(3), np.array([1.0, -2.0, 0.5])):
        force, torque = _balance_about(point, debris, servicer)
        np.testing.assert_allclose(force, 0.0, atol=1e-15 * np.abs(debris).max())
        np.testing.assert_allclose(torque, 0.0, atol=1e-14 * np.abs(debris).max())


def test_spinning_exact_sphere_on_a_servicer_equals_the_world_placed_sources():
    sphere = objects.single_sphere("copper", 0.02)
    spin = np.array([0.5, -1.0, 2.0])  # rad/s, world frame
    on_servicer = EddyWrenchPlant(
        DEBRIS,
        ObjectWrenchModel(sphere, MOUNTS, "exact", motion_induced=True),
        servicer_index=SERVICER,
    )
    context = on_servicer.CreateDefaultContext()
    _fix_poses(on_servicer, context, spin)
    commands = np.zeros(10)
    commands[0:5] = [30.0, 0.0, 0.6, 0.8, 15.0]
    on_servicer.GetInputPort("dipole_commands").FixValue(context, commands)
    debris, _ = _forces(on_servicer, context)
    placed = ObjectWrenchModel(sphere, _world_mounts(), "exact", motion_induced=True)
    expected = placed.wrench(
        DEBRIS_POSE.translation(), DEBRIS_POSE.rotation().matrix(), commands, spin
    )
    np.testing.assert_allclose(debris, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


def test_superposed_phasors_on_a_servicer_equal_the_world_placed_sources():
    sphere = objects.single_sphere("aluminum", 0.02)
    plant = PhasorWrenchPlant(
        DEBRIS,
        ObjectWrenchModel(sphere, MOUNTS, "physics"),
        frequency_hz=15.0,
        servicer_index=SERVICER,
    )
    context = plant.CreateDefaultContext()
    _fix_poses(plant, context)
    phasors = np.array([[10.0, -4.0, 3.0, 0.0, 8.0, -2.0], [-5.0, 6.0, 1.0, 7.0, 0.0, 3.0]])
    plant.GetInputPort("dipole_phasors").FixValue(context, phasors.reshape(-1))
    debris, servicer = _forces(plant, context)
    placed = ObjectWrenchModel(sphere, _world_mounts(), "physics")
    world_phasors = phasors[:, :3] + 1j * phasors[:, 3:]
    expected = placed.phasor_wrench(
        DEBRIS_POSE.translation(), DEBRIS_POSE.rotation().matrix(), world_phasors, 15.0
    )
    np.testing.assert_allclose(debris, expected, rtol=1e-10, atol=1e-14 * np.abs(expected).max())
    force, torque = _balance_about(np.array([-0.3, 0.2, 0.9]), debris, servicer)
    np.testing.assert_allclose(force, 0.0, atol=1e-15 * np.abs(debris).max())
    np.testing.assert_allclose(torque, 0.0, atol=1e-14 * np.abs(debris).max())


def test_a_servicer_needs_six_dof_and_a_physical_inertia():
    with pytest.raises(ScenarioError, match="servicer: .*needs dof: 6"):
        load_scenario(scenario_text="servicer: {}")
    with pytest.raises(ScenarioError, match="servicer.inertia: .*triangle"):
        load_scenario(
            "detumble_6dof_6_sources", scenario_text="servicer:\n  inertia: [1.0, 1.0, 3.0]"
        )


# The forces evaluated at every integrator step (no sample-and-hold: a held force keeps acting at
# the body's moving origin, whose lever arm about a fixed point drifts within each hold) and a
# tight error control; what is left is the integrator's error on the quadratic invariant
# (p x m v and I omega are not linear in the state, so a Runge-Kutta step does not conserve them).
CONSERVING = """
servicer:
  mass: 12.0
  inertia: [0.18, 0.21, 0.15, 0.01, -0.02, 0.005]
  center_of_mass: [0.01, -0.02, -0.25]
simulation:
  duration_s: 20.0
  wrench_update_period_s: 0.0
simulator_config:
  accuracy: 1.0e-10
"""


@pytest.mark.slow
def test_closed_loop_detumble_conserves_total_momentum():
    scenario = load_scenario("detumble_6dof_6_sources", scenario_text=CONSERVING)
    sim = make_simulation(scenario)
    assert sim.station.HasOutputPort("servicer_state")
    simulator = simulator_for(scenario, sim.diagram)
    context = simulator.get_mutable_context()
    plant_context = sim.plant.GetMyContextFromRoot(context)
    debris = sim.plant.get_body(sim.body_index)

    def momenta():
        total = sim.plant.CalcSpatialMomentumInWorldAboutPoint(plant_context, np.zeros(3))
        spin = sim.plant.EvalBodySpatialVelocityInWorld(plant_context, debris).rotational()
        velocity = sim.plant.EvalBodySpatialVelocityInWorld(plant_context, debris).translational()
        return total.translational(), total.rotational(), spin, debris.default_mass() * velocity

    simulator.Initialize()
    linear_0, angular_0, spin_0, _ = momenta()
    np.testing.assert_allclose(linear_0, 0.0, atol=0.0)  # both bodies start at rest
    exchanged_linear, angular_drift, linear_drift = 0.0, 0.0, 0.0
    for t in np.arange(1.0, scenario.simulation.duration_s + 0.5, 1.0):
        simulator.AdvanceTo(t)
        linear, angular, spin, debris_momentum = momenta()
        exchanged_linear = max(exchanged_linear, np.linalg.norm(debris_momentum))
        linear_drift = max(linear_drift, np.linalg.norm(linear - linear_0))
        angular_drift = max(angular_drift, np.linalg.norm(angular - angular_0))
    # The controller did detumble (the debris handed its spin to the servicer), and moved it.
    assert np.linalg.norm(spin) < 0.1 * np.linalg.norm(spin_0)
    assert exchanged_linear > 0.0
    assert angular_drift <= 1e-9 * np.linalg.norm(angular_0)
    assert linear_drift <= 1e-9 * exchanged_linear


def test_an_immovable_servicer_reproduces_the_fixed_sources():
    base = "simulation:\n  duration_s: 10.0\n"
    heavy = base + "servicer:\n  mass: 1.0e12\n  inertia: [1.0e12, 1.0e12, 1.0e12]\n"
    fixed = collect_logs(
        run_simulation(load_scenario("detumble_6dof_6_sources", scenario_text=base))
    )
    carried = collect_logs(
        run_simulation(load_scenario("detumble_6dof_6_sources", scenario_text=heavy))
    )
    assert "servicer_state" in carried and "servicer_state" not in fixed
    np.testing.assert_allclose(carried["time"], fixed["time"], atol=0.0)
    scale = np.abs(fixed["true_state"]).max(axis=0)
    assert np.all(np.abs(carried["true_state"] - fixed["true_state"]) <= 1e-9 * scale)
    # The spin is braked in both (a run that did nothing would agree trivially).
    omega = fixed["true_state"][:, 10:13]
    assert np.linalg.norm(omega[-1]) < 0.5 * np.linalg.norm(omega[0])
    np.testing.assert_allclose(carried["servicer_state"][:, 0:3], 0.0, atol=1e-12)
