"""``make_simulation(scenario)``: the simulated station (``eddy_drake.diagrams.station.MakeEddyStation``)
and the control stack connected to its ports; ``simulator_for`` sets up its Simulator exactly as
``eddy-drake simulate`` does; ``run_simulation`` is that command's run.

3-DOF tank: a PlanarJoint body on the water surface z = 0, the raft's mass added (§5.1), Eq. 24 drag,
walls (leaving the tank ends the trial as a failure, reason recorded).  6-DOF: a free body, gravity
off, no drag.  The world's wrench (EddyWrenchPlant) uses the scenario's truth model, by default
``exact`` (the sphere's multipole solution, ``eddy_drake.physics.exact``, and the FEM responses of
connected conductors), while the controller keeps the paper's fitted model (Table 1 "experiment"),
as a rig would.

With ``controller.actuation: superposition`` the station's world superposes every source's
phasor and the stack drives it through the phasor driver (``eddy_drake.diagrams.control_stack``); the
logs then also hold ``phasor_command`` and the applied ``dipole_phasors``.

``meshcat`` adds the 3D view (the station's geometry, the reference ghost and the dipole axes).
``run_simulation`` advances it with a progress bar and returns the logs and the summary of
``eddy_drake.runs.summary``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import (
    MultibodyPlant,
)
from pydrake.multibody.tree import PlanarJoint
from pydrake.systems.analysis import (
    ApplySimulatorConfig,
    Simulator,
)
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from eddy_drake.control.station_keeping import StationKeepingGains
from eddy_drake.diagrams.control_stack import (
    ControlStack,
    add_control_stack,
    add_loggers,
    connect_control_stack,
    controller_object_model,
    stack_log_ports,
)
from eddy_drake.diagrams.station import DEFAULT_MESHCAT_PERIOD_S, MakeEddyStation
from eddy_drake.diagrams.visualization import add_meshcat_overlay
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.schema import Scenario
from eddy_drake.systems.reaction_predictor import ReactionPredictor
from eddy_drake.systems.servicer_planner import ServicerPlanner
from eddy_drake.systems.station_keeping import StationKeeping


@dataclass
class SimulationDiagram:
    """The closed loop: ``station`` (``eddy_drake.diagrams.station.MakeEddyStation``) + the control stack.

    ``plant``, ``body_index`` and ``planar_joint`` are the station's (for
    ``set_initial_conditions`` and monitors); ``loggers`` the VectorLogSinks ``summary.collect_logs`` reads.
    """

    diagram: Diagram
    plant: MultibodyPlant
    body_index: object
    stack: ControlStack
    loggers: dict[str, VectorLogSink] = field(default_factory=dict)
    planar_joint: PlanarJoint | None = None
    station: Diagram | None = None


class StationHandles(NamedTuple):
    """What ``set_initial_conditions`` needs of a simulated station."""

    plant: MultibodyPlant
    body_index: object
    planar_joint: PlanarJoint | None


def station_handles(station: Diagram) -> StationHandles:
    """The simulated station's plant, the object's BodyIndex and its PlanarJoint (None in 6-DOF)."""
    plant = station.GetSubsystemByName("plant")
    body = plant.GetBodyByName("object")
    joint = plant.GetJointByName("planar") if plant.HasJointNamed("planar") else None
    return StationHandles(plant, body.index(), joint)


def make_simulation(
    scenario: Scenario, meshcat=None, *, meshcat_period_s: float | None = None
) -> SimulationDiagram:
    """Builds the closed loop of ``scenario``: the station and the control stack on its ports.

    Args:
        scenario: the scenario.
        meshcat: a ``pydrake.geometry.Meshcat`` for the 3D view: the station's geometry plus the
            reference pose as a ghost and each source's dipole axis (``eddy_drake.systems.meshcat_overlay``).
        meshcat_period_s: the view's update period, s of simulated time (default
            ``eddy_drake.diagrams.station.DEFAULT_MESHCAT_PERIOD_S``).
    """
    period_3d = DEFAULT_MESHCAT_PERIOD_S if meshcat_period_s is None else meshcat_period_s
    builder = DiagramBuilder()
    station = builder.AddNamedSystem(
        "station", MakeEddyStation(scenario, meshcat, meshcat_period_s=period_3d)
    )
    plant, body_index, planar_joint = station_handles(station)
    stack = add_control_stack(builder, scenario)
    connect_control_stack(builder, station, stack)
    if meshcat is not None:
        add_meshcat_overlay(builder, scenario, meshcat, station, stack, period_s=period_3d)

    ports = [("true_state", station.GetOutputPort("true_state"))]
    if station.HasOutputPort("servicer_state"):
        ports.append(("servicer_state", station.GetOutputPort("servicer_state")))
        # The controller's navigation of the servicer: exact, as the station keeping's.
        builder.Connect(
            station.GetOutputPort("servicer_state"),
            stack.controller.GetInputPort("servicer_state"),
        )
    if station.HasInputPort("thruster_command"):
        ports += _add_station_keeping(builder, scenario, station, stack)
    ports += stack_log_ports(stack)
    ports += [
        ("solver_cost", stack.controller.GetOutputPort("solver_cost")),
        ("object_parameters", stack.estimator.GetOutputPort("object_parameters")),
    ]
    if stack.dither is not None:
        ports.append(("excitation_active", stack.dither.GetOutputPort("excitation_active")))
    driver = stack.driver if stack.phasor_driver is None else stack.phasor_driver
    ports.append(("coil_power", driver.GetOutputPort("coil_power")))
    if stack.phasor_driver is not None:  # controller.actuation: superposition
        ports += [
            ("phasor_command", stack.controller.GetOutputPort("phasor_command")),
            ("dipole_phasors", station.GetOutputPort("applied_dipole_phasors")),
        ]
    loggers = add_loggers(builder, ports, scenario.simulation.log_period_s)
    diagram = builder.Build()
    diagram.set_name(f"simulation_{scenario.name}")
    return SimulationDiagram(
        diagram, plant, body_index, stack, loggers, planar_joint, station=station
    )


def _add_station_keeping(builder, scenario: Scenario, station, stack: ControlStack):
    """The servicer's station keeping (``StationKeeping``) on the station's ``thruster_command``
    (no ``servicer.station_keeping``: a zero command, the thrusters idle).  Returns the ports to
    log."""
    config = scenario.servicer
    keeping = config.station_keeping
    planned = []
    if keeping is None:
        idle = builder.AddNamedSystem("idle_thrusters", ConstantVectorSource(np.zeros(6)))
        builder.Connect(idle.get_output_port(), station.GetInputPort("thruster_command"))
        command = idle.get_output_port()
    else:
        debris_start = scenario_build.initial_pose(scenario)[0:3]
        servicer_start = scenario_build.servicer_initial_pose(scenario)
        controller = builder.AddNamedSystem(
            "station_keeping",
            StationKeeping(
                keeping.mode,
                StationKeepingGains(
                    keeping.position_stiffness,
                    keeping.position_damping,
                    keeping.orientation_stiffness,
                    keeping.orientation_damping,
                ),
                mass=config.mass,
                inertia_body=config.inertia_matrix(),
                period_s=config.thrusters.period_s,
                standoff=servicer_start[0:3] - np.asarray(debris_start, float),
                home_position=servicer_start[0:3],
                home_quaternion=servicer_start[3:7],
                allocation=keeping.allocation,
            ),
        )
        if keeping.allocation != "none":
            _add_reaction_predictor(builder, scenario, station, stack, controller)
        builder.Connect(
            station.GetOutputPort("servicer_state"), controller.GetInputPort("servicer_state")
        )
        builder.Connect(
            stack.tracker.GetOutputPort("estimated_state"), controller.GetInputPort("debris_state")
        )
        command = controller.GetOutputPort("thruster_command")
        builder.Connect(command, station.GetInputPort("thruster_command"))
        if config.planner is not None:
            planned = _add_planner(builder, scenario, stack, controller, servicer_start)
    return planned + [
        ("thruster_command", command),
        ("thruster_wrench", station.GetOutputPort("thruster_wrench")),
        ("delta_v", station.GetOutputPort("delta_v")),
        ("propellant_used", station.GetOutputPort("propellant_used")),
    ]


def _add_reaction_predictor(builder, scenario: Scenario, station, stack: ControlStack, keeping):
    """The field's reaction predicted from the applied command (``ReactionPredictor`` on the
    controller's object model: ``controller_object_model``, the estimator's (r, sigma) or tensor
    as the controller reads them) into the station keeping's ``predicted_reaction``."""
    (start_radius, start_conductivity), _, _ = scenario_build.estimator_start(scenario)
    predictor = builder.AddNamedSystem(
        "reaction_predictor",
        ReactionPredictor(
            scenario_build.source_layout(scenario).positions,
            scenario.servicer.center_of_mass,
            radius=start_radius,
            conductivity=start_conductivity,
            coefficients=scenario.controller.coefficients,
            **controller_object_model(scenario),
        ),
    )
    estimator = stack.estimator
    builder.Connect(
        estimator.GetOutputPort("object_parameters"), predictor.GetInputPort("object_parameters")
    )
    if predictor.HasInputPort("tensor_parameters"):
        builder.Connect(
            estimator.GetOutputPort("tensor_parameters"),
            predictor.GetInputPort("tensor_parameters"),
        )
    builder.Connect(stack.dipole_commands_output, predictor.GetInputPort("dipole_commands"))
    builder.Connect(
        stack.tracker.GetOutputPort("estimated_state"), predictor.GetInputPort("debris_state")
    )
    builder.Connect(
        station.GetOutputPort("servicer_state"), predictor.GetInputPort("servicer_state")
    )
    builder.Connect(
        predictor.GetOutputPort("predicted_reaction"), keeping.GetInputPort("predicted_reaction")
    )


def _add_planner(builder, scenario: Scenario, stack: ControlStack, keeping, servicer_start):
    """The online placement of the servicer (``ServicerPlanner``) into the station keeping's
    ``servicer_target``; returns its ports to log."""
    plan = scenario.servicer.planner
    planner = builder.AddNamedSystem(
        "servicer_planner",
        ServicerPlanner(
            scenario_build.reference_trajectory(scenario),
            scenario_build.planner_task(scenario),
            scenario_build.planner_bounds(scenario),
            period_s=plan.period_s,
            horizon_s=plan.horizon_s,
            horizon_points=plan.horizon_points,
            initial_pose=servicer_start,
        ),
    )
    builder.Connect(
        stack.tracker.GetOutputPort("estimated_state"), planner.GetInputPort("debris_state")
    )
    builder.Connect(
        stack.reference.GetOutputPort("reference_time"), planner.GetInputPort("reference_time")
    )
    builder.Connect(
        planner.GetOutputPort("servicer_target"), keeping.GetInputPort("servicer_target")
    )
    return [
        ("servicer_target", planner.GetOutputPort("servicer_target")),
        ("planner_score", planner.GetOutputPort("planner_score")),
    ]


def set_initial_conditions(sim: SimulationDiagram, context, scenario: Scenario, pose=None) -> None:
    """Puts the object at ``pose`` (7: [p, q]; default: the scenario's initial pose), at rest
    unless the 6-DOF ``!Regulate`` task sets ``trajectory.initial_angular_velocity``; the servicer
    (when there is one) at its initial pose (``servicer.initial_position``, ``initial_rotation_vector``)
    with its ``initial_velocity`` and angular velocity.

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
        spin = scenario_build.initial_angular_velocity(scenario)
        if np.any(spin != 0.0):  # a tumbling start (detumbling, §6); world-frame omega
            sim.plant.SetFreeBodySpatialVelocity(
                plant_context, body, SpatialVelocity(spin, np.zeros(3))
            )
        if scenario.servicer is not None and sim.plant.HasBodyNamed("servicer"):
            servicer = sim.plant.GetBodyByName("servicer")
            start = scenario_build.servicer_initial_pose(scenario)
            sim.plant.SetFreeBodyPose(
                plant_context, servicer, RigidTransform(Quaternion(start[3:7]), start[0:3])
            )
            velocity = SpatialVelocity(
                np.asarray(scenario.servicer.initial_angular_velocity, float),
                np.asarray(scenario.servicer.initial_velocity, float),
            )
            sim.plant.SetFreeBodySpatialVelocity(plant_context, servicer, velocity)


def simulator_for(
    scenario: Scenario,
    diagram: Diagram,
    *,
    station: Diagram | None = None,
    randomize: bool = True,
) -> Simulator:
    """A Simulator of ``diagram`` set up exactly as ``eddy-drake simulate`` sets up its own.

    The scenario's ``simulator_config`` (integrator, accuracy, step) is applied, the context is
    drawn with ``SetRandomContext`` from a generator seeded with ``simulation.seed`` (the sensor
    noise lives in the context), and the object is put at the scenario's initial pose
    (``set_initial_conditions``).  So a diagram of your own around the station, advanced with
    ``AdvanceTo``, reproduces the command line's trajectory to the last digit.

    Args:
        scenario: the scenario the diagram was built from.
        diagram: ``make_simulation(scenario).diagram``, or any Diagram that holds the simulated
            station (``MakeEddyStation``) as a subsystem named ``station``.
        station: the station, when it is not ``diagram``'s subsystem named ``station``.
        randomize: False leaves the context's random draws to the caller (Drake's
            ``MonteCarloSimulation`` calls ``SetRandomContext`` with its own generator).
    """
    if station is None:
        station = diagram.GetSubsystemByName("station")
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    context = simulator.get_mutable_context()
    if randomize:
        diagram.SetRandomContext(context, RandomGenerator(scenario.simulation.seed))
    set_initial_conditions(station_handles(station), context, scenario)
    return simulator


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
    scenario: Scenario,
    *,
    duration_s: float | None = None,
    progress: bool = False,
    meshcat=None,
    meshcat_period_s: float | None = None,
) -> SimulationRun:
    """Builds, initialises (seeded) and advances the simulation; stops early at a wall.

    ``meshcat`` / ``meshcat_period_s``: the 3D view, as for ``make_simulation``.
    """
    sim = make_simulation(scenario, meshcat, meshcat_period_s=meshcat_period_s)
    simulator = simulator_for(scenario, sim.diagram, station=sim.station)
    context = simulator.get_mutable_context()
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
