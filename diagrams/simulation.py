"""``make_simulation(scenario)``: the control stack around a MultibodyPlant floating body.

3-DOF tank: a PlanarJoint body on the water surface z = 0, the raft's mass added (§5.1), Eq. 24 drag,
walls (leaving the tank ends the trial as a failure, reason recorded).  6-DOF: a free body, gravity
off, no drag.  The world's wrench (EddyWrenchPlant) uses the scenario's truth model, which by default
differs from the controller's ("fea" vs "experiment"), as a rig would.

``run_simulation`` advances it with a progress bar and returns the logs and the summary of
``diagrams.outputs``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.common import RandomDistribution, RandomGenerator
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import (
    ExternallyAppliedSpatialForceMultiplexer,
    MultibodyPlant,
)
from pydrake.multibody.tree import PlanarJoint, SpatialInertia, UnitInertia
from pydrake.systems.analysis import (
    ApplySimulatorConfig,
    Simulator,
    SimulatorConfig,
)
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus, InputPort
from pydrake.systems.primitives import LogVectorOutput, RandomSource, VectorLogSink

from diagrams.control_stack import ControlStack, add_control_stack
from eddy_drake import scenario_build
from eddy_drake.config import Scenario
from eddy_drake.object_wrench import ObjectWrenchModel
from systems.body_state import BodyStateReporter
from systems.eddy_wrench_plant import EddyWrenchPlant
from systems.noisy_pose_sensor import NoisyPoseSensor
from systems.tank_drag import TankDrag

# The held wrench is sampled this long after each control tick, so a new command acts at once.
_WRENCH_SAMPLE_DELAY_S = 1e-3


@dataclass
class SimulationDiagram:
    diagram: Diagram
    plant: MultibodyPlant
    body_index: object
    stack: ControlStack
    loggers: dict[str, VectorLogSink] = field(default_factory=dict)
    planar_joint: PlanarJoint | None = None


def _body_inertia(mass_matrix_diagonal: np.ndarray) -> SpatialInertia:
    mass = float(mass_matrix_diagonal[0])
    inertia = mass_matrix_diagonal[3:] / mass
    return SpatialInertia(mass, np.zeros(3), UnitInertia(*inertia, 0.0, 0.0, 0.0))


@dataclass
class ObjectPlant:
    """The simulated world of a scenario: the body, its eddy-current wrench and (tank) drag.

    ``dipole_commands_input`` is the EddyWrenchPlant's input (5 n, layouts.py); ``true_state`` is
    the sim-only cheat port's system (13-vector ``state``).
    """

    plant: MultibodyPlant
    body: object
    planar_joint: PlanarJoint | None
    eddy_wrench_plant: EddyWrenchPlant
    true_state: BodyStateReporter
    dipole_commands_input: InputPort


def add_object_plant(builder: DiagramBuilder, scenario: Scenario) -> ObjectPlant:
    """Adds the MultibodyPlant body, EddyWrenchPlant, TankDrag (tank) and the true-state reporter.

    Shared by ``make_simulation`` and the rig emulator, so both simulate the same world.
    """
    planar = scenario_build.is_planar(scenario)
    layout = scenario_build.source_layout(scenario)
    body_model = scenario_build.rigid_object(scenario)

    plant = builder.AddNamedSystem("plant", MultibodyPlant(0.0))
    body = plant.AddRigidBody("object", _body_inertia(body_model.mass_matrix_diagonal))
    planar_joint = None
    if planar:
        planar_joint = plant.AddJoint(
            PlanarJoint("planar", plant.world_frame(), body.body_frame(), damping=[0.0, 0.0, 0.0])
        )
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()

    truth = ObjectWrenchModel(body_model, layout.positions, scenario.object.truth_model)
    failed = ~scenario_build.active_sources(scenario)
    eddy = builder.AddNamedSystem(
        "eddy_wrench_plant",
        EddyWrenchPlant(
            body.index(),
            truth,
            planar=planar,
            failed_sources=failed,
            update_period_s=scenario.simulation.wrench_update_period_s or None,
            update_offset_s=_WRENCH_SAMPLE_DELAY_S,
        ),
    )
    builder.Connect(plant.get_body_poses_output_port(), eddy.GetInputPort("body_poses"))
    builder.Connect(
        plant.get_body_spatial_velocities_output_port(),
        eddy.GetInputPort("body_spatial_velocities"),
    )
    force_sources = [eddy.GetOutputPort("spatial_forces")]
    if planar and scenario.tank.drag:
        drag = builder.AddNamedSystem(
            "tank_drag",
            TankDrag(
                body.index(),
                update_period_s=scenario.simulation.wrench_update_period_s or None,
                update_offset_s=_WRENCH_SAMPLE_DELAY_S,
            ),
        )
        builder.Connect(
            plant.get_body_spatial_velocities_output_port(),
            drag.GetInputPort("body_spatial_velocities"),
        )
        force_sources.append(drag.GetOutputPort("spatial_forces"))
    mux = builder.AddNamedSystem(
        "spatial_force_multiplexer", ExternallyAppliedSpatialForceMultiplexer(len(force_sources))
    )
    for k, port in enumerate(force_sources):
        builder.Connect(port, mux.get_input_port(k))
    builder.Connect(mux.get_output_port(), plant.get_applied_spatial_force_input_port())

    true_state = builder.AddNamedSystem("true_state", BodyStateReporter(body.index()))
    builder.Connect(plant.get_body_poses_output_port(), true_state.GetInputPort("body_poses"))
    builder.Connect(
        plant.get_body_spatial_velocities_output_port(),
        true_state.GetInputPort("body_spatial_velocities"),
    )
    return ObjectPlant(
        plant, body, planar_joint, eddy, true_state, eddy.GetInputPort("dipole_commands")
    )


def make_simulation(scenario: Scenario, meshcat=None) -> SimulationDiagram:
    """Builds the closed-loop simulation diagram of ``scenario`` (see the module docstring).

    ``meshcat``: reserved for a visualiser; the plant has no geometry yet, so it is unused.
    """
    del meshcat
    builder = DiagramBuilder()
    parts = add_object_plant(builder, scenario)
    plant, body, true_state = parts.plant, parts.body, parts.true_state

    stack = add_control_stack(builder, scenario)
    builder.Connect(stack.dipole_commands_output, parts.dipole_commands_input)
    _add_pose_sensing(builder, scenario, plant, body, true_state, stack)

    loggers = {}
    period = scenario.simulation.log_period_s
    for name, port in [
        ("true_state", true_state.GetOutputPort("state")),
        ("estimated_state", stack.tracker.GetOutputPort("estimated_state")),
        ("desired_state", stack.reference.GetOutputPort("desired_state")),
        ("command", stack.controller.GetOutputPort("command")),
        ("solver_cost", stack.controller.GetOutputPort("solver_cost")),
        ("object_parameters", stack.estimator.GetOutputPort("object_parameters")),
    ]:
        loggers[name] = LogVectorOutput(port, builder, period)
        loggers[name].set_name(f"log_{name}")
    diagram = builder.Build()
    diagram.set_name(f"simulation_{scenario.name}")
    return SimulationDiagram(diagram, plant, body.index(), stack, loggers, parts.planar_joint)


def _add_pose_sensing(builder, scenario, plant, body, true_state, stack):
    sensing = scenario.sensing
    planar = scenario_build.is_planar(scenario)
    period = 1.0 / sensing.rate_hz
    if sensing.kind == "noisy_pose":
        sensor = builder.AddNamedSystem(
            "noisy_pose_sensor",
            NoisyPoseSensor(
                period,
                sensing.position_noise_m,
                sensing.orientation_noise_rad,
                sensing.dropout_probability,
                planar,
                dropout_burst=(
                    (
                        sensing.dropout_burst_start_s,
                        sensing.dropout_burst_duration_s,
                        sensing.dropout_burst_probability,
                    )
                    if sensing.dropout_burst_duration_s > 0.0
                    else None
                ),
            ),
        )
        gaussian = builder.AddNamedSystem(
            "gaussian_noise", RandomSource(RandomDistribution.kGaussian, 6, period)
        )
        uniform = builder.AddNamedSystem(
            "uniform_noise", RandomSource(RandomDistribution.kUniform, 1, period)
        )
        builder.Connect(true_state.GetOutputPort("state"), sensor.GetInputPort("true_state"))
        builder.Connect(gaussian.get_output_port(0), sensor.GetInputPort("gaussian_noise"))
        builder.Connect(uniform.get_output_port(0), sensor.GetInputPort("uniform_noise"))
        builder.Connect(sensor.GetOutputPort("measured_pose"), stack.measured_pose_input)
        return
    from diagrams.camera import add_simulated_camera  # the OpenCV pipeline only when asked for

    pose_port = add_simulated_camera(builder, scenario, plant, body)
    builder.Connect(pose_port, stack.measured_pose_input)


def set_initial_conditions(sim: SimulationDiagram, context, scenario: Scenario, pose=None) -> None:
    """Puts the object at ``pose`` (7: [p, q]; default: the scenario's initial pose), at rest
    unless the 6-DOF scenario sets ``trajectory.initial_angular_velocity``.

    ``sim`` needs only ``plant``, ``body_index`` and ``planar_joint`` (the rig emulator has them too).
    """
    pose = scenario_build.initial_pose(scenario) if pose is None else np.asarray(pose, float)
    plant_context = sim.plant.GetMyMutableContextFromRoot(context)
    if sim.planar_joint is not None:
        yaw = 2.0 * np.arctan2(pose[6], pose[3])
        sim.planar_joint.set_pose(plant_context, pose[0:2], yaw)
    else:
        body = sim.plant.get_body(sim.body_index)
        rotation = RotationMatrix(Quaternion(pose[3:7] / np.linalg.norm(pose[3:7])))
        sim.plant.SetFreeBodyPose(plant_context, body, RigidTransform(rotation, pose[0:3]))
        spin = np.asarray(scenario.trajectory.initial_angular_velocity, dtype=float)
        if np.any(spin != 0.0):  # a tumbling start (detumbling, §6); world-frame omega
            sim.plant.SetFreeBodySpatialVelocity(
                plant_context, body, SpatialVelocity(spin, np.zeros(3))
            )


def wall_violation(scenario: Scenario, position) -> str | None:
    """The reason a tank trial fails at ``position``, or None (6-DOF has no walls)."""
    if not scenario_build.is_planar(scenario):
        return None
    tank = scenario.tank
    limit = np.array([tank.half_width_x, tank.half_width_y]) - tank.object_clearance
    outside = np.abs(np.asarray(position)[0:2]) > limit
    if np.any(outside):
        axis = "xy"[int(np.argmax(outside))]
        return (
            f"the raft hit the tank wall ({axis} = {position[int(np.argmax(outside))]:+.3f} m, "
            f"limit +-{limit[int(np.argmax(outside))]:.3f} m)"
        )
    return None


@dataclass
class SimulationRun:
    sim: SimulationDiagram
    context: object
    completed: bool
    failure_reason: str | None
    end_time: float
    wall_time_s: float


def run_simulation(
    scenario: Scenario, *, duration_s: float | None = None, progress: bool = False
) -> SimulationRun:
    """Builds, initialises (seeded) and advances the simulation; stops early at a wall."""
    sim = make_simulation(scenario)
    simulator = Simulator(sim.diagram)
    config = SimulatorConfig()
    config.integration_scheme = scenario.simulation.integrator
    config.accuracy = scenario.simulation.accuracy
    config.max_step_size = scenario.simulation.max_step_s
    config.target_realtime_rate = 0.0
    config.publish_every_time_step = False
    ApplySimulatorConfig(config, simulator)
    context = simulator.get_mutable_context()
    sim.diagram.SetRandomContext(context, RandomGenerator(scenario.simulation.seed))
    set_initial_conditions(sim, context, scenario)
    plant_context = sim.plant.GetMyContextFromRoot(context)
    body = sim.plant.get_body(sim.body_index)
    failure: list[str] = []

    tank = scenario.tank
    limit_x = tank.half_width_x - tank.object_clearance
    limit_y = tank.half_width_y - tank.object_clearance

    # The planar joint's q = [x, y, yaw] is the body's pose in the world exactly; reading it from
    # the state costs a fraction of a pose evaluation, and the monitor runs at every step.
    positions = plant_context.get_continuous_state_vector() if sim.planar_joint else None

    def monitor(root_context):
        if positions is not None:
            if abs(positions.GetAtIndex(0)) <= limit_x and abs(positions.GetAtIndex(1)) <= limit_y:
                return EventStatus.Succeeded()
        position = sim.plant.EvalBodyPoseInWorld(plant_context, body).translation()
        # Plain float comparisons first: the monitor runs at every step.
        if abs(position[0]) <= limit_x and abs(position[1]) <= limit_y:
            return EventStatus.Succeeded()
        reason = wall_violation(scenario, position)
        if reason is not None:
            failure.append(f"{reason} at t = {root_context.get_time():.1f} s")
            return EventStatus.ReachedTermination(sim.diagram, failure[-1])
        return EventStatus.Succeeded()

    if scenario_build.is_planar(scenario):
        simulator.set_monitor(monitor)
    simulator.Initialize()
    duration = scenario.simulation.duration_s if duration_s is None else duration_s
    start = time.perf_counter()
    chunks = max(1, int(np.ceil(duration / 20.0)))
    bar = _progress_bar(chunks, scenario.name) if progress else None
    for k in range(1, chunks + 1):
        status = simulator.AdvanceTo(duration * k / chunks)
        if bar is not None:
            bar.update(1)
        if status.reason() == status.ReturnReason.kReachedTerminationCondition:
            break
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - start
    return SimulationRun(
        sim=sim,
        context=context,
        completed=not failure,
        failure_reason=failure[0] if failure else None,
        end_time=context.get_time(),
        wall_time_s=wall,
    )


def _progress_bar(total, name):
    try:
        from tqdm import tqdm
    except ImportError:  # tqdm is optional: fall back to a plain counter on stderr
        return _PlainProgress(total, name)
    return tqdm(total=total, desc=name, unit="chunk", leave=False)


class _PlainProgress:
    def __init__(self, total, name):
        self.total, self.count, self.name = total, 0, name

    def update(self, n):
        import sys

        self.count += n
        print(f"\r{self.name}: {100 * self.count // self.total:3d}%", end="", file=sys.stderr)

    def close(self):
        import sys

        print(file=sys.stderr)
