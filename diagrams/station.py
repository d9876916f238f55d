"""``MakeEddyStation(scenario, meshcat=None, *, hardware=False)``: the world, or the rig, as one Diagram.

After manipulation's ``MakeHardwareStation``: a station is everything on the far side of the
control stack, and it exports the same ports whether it simulates the world or talks to the rig,
so the control stack (``eddy_drake.diagrams.control_stack``) and a user's own systems connect to the station's
ports only.

Exported ports (n = number of sources; layouts in ``eddy_drake/common/layouts.py``):

| port                        | dir | size | units / content                                          | where      |
|-----------------------------|-----|------|----------------------------------------------------------|------------|
| ``dipole_commands``         | in  | 5 n  | per source [m (A m^2), omega_hat (3), frequency (Hz)]    | both       |
| ``coil_currents``           | in  | 3 n  | per source coil x, y, z currents, A (monitoring)         | both       |
| ``measured_pose``           | out | 9    | [capture time s, valid, p (m), q (w, x, y, z)]           | both       |
| ``camera_image``            | out | abs. | ``ImageGrey8U`` frame (when the station has a camera)    | both (*)   |
| ``camera_image_time``       | out | 1    | the frame's capture time, s                              | both (*)   |
| ``applied_dipole_commands`` | out | 5 n  | what reaches the sources (rig: after the CameraInterlock)| both       |
| ``applied_coil_currents``   | out | 3 n  | the same for the coil currents                           | both       |
| ``true_state``              | out | 13   | the body's true [p, q, v, omega] (world frame)           | simulation |
| ``servicer_state``          | out | 13   | the servicer's true [p, q, v, omega] (with ``servicer``)  | simulation |
| ``body_poses``              | out | abs. | the plant's body poses (``RigidTransform`` list)         | simulation |
| ``body_spatial_velocities`` | out | abs. | the plant's body spatial velocities                      | simulation |
| ``spatial_forces``          | out | abs. | the applied ``ExternallyAppliedSpatialForce`` list       | simulation |
| ``query_object``            | out | abs. | SceneGraph's ``QueryObject`` (the 3D geometry)           | simulation |
| ``camera_fresh``            | out | 1    | 1.0 while the interlock sees fresh valid poses           | rig        |
| ``dipole_phasors``          | in  | 6 n  | per source [Re M (3), Im M (3)], A m^2 (superposition)   | both (**)  |
| ``applied_dipole_phasors``  | out | 6 n  | what reaches the sources (rig: after the interlock)      | both (**)  |

(**) Only with ``controller.actuation: superposition`` (§6): the simulated world is then a
``PhasorWrenchPlant`` (the fields of every source superpose; ``dipole_commands`` still works, as
rotating phasors), and the rig publishes the phasors after the interlock on
``EDDY_DIPOLE_PHASORS``; with ``rig_takes_phasors=False`` (a rig that takes one source at a time)
the phasors become a rotating ``dipole_commands`` message when they are one
(``PhasorToRotatingCommand``), else zero field, and there is no ``applied_dipole_phasors``.

(*) In simulation the station has a camera when ``sensing.sensor`` is an ``!ArucoCamera`` (or
``render_camera=True``, as the rig emulator asks: with a ``!NoisyPose`` scenario, the default
``!ArucoCamera``); on the rig it always has one (``scenario_build.camera_sensor``).

The simulation-only ports are "cheat" ports, as in manipulation's station: they expose the truth a
rig cannot measure, for logging and tests; a controller must not use them.  ``camera_fresh`` is
the rig's interlock diagnostic.

Simulation: a MultibodyPlant (continuous, gravity off) with the object's body on a PlanarJoint
(3-DOF tank: x, y, yaw on the water surface z = 0) or free (6-DOF), its SceneGraph illustration
geometry (``eddy_drake.diagrams.scene_geometry``), the world's eddy-current wrench (``EddyWrenchPlant``, the
scenario's truth model) and, in the tank, Eq. 24 drag (``TankDrag``), and the pose sensing
(``NoisyPoseSensor`` fed by ``RandomSource``s, or ``ArucoCamera`` -> ``ArucoPoseSensor``).
The plant's default state is the scenario's initial pose, so the station's default Context, and
``SetRandomContext`` (the noise sources are the only random elements), start where the scenario
starts; Drake's ``RandomSimulation`` / ``MonteCarloSimulation`` need nothing else.  (A 6-DOF
``trajectory.initial_angular_velocity`` is not part of the default state: MultibodyPlant has no
default velocities; ``eddy_drake.diagrams.simulation.set_initial_conditions`` applies it.)

In orbit (``servicer:``, 6-DOF): the sources ride on a second floating body, ``servicer``, whose
frame is the world frame at t = 0; the wrench plant takes its pose too and applies the field's
reaction to it (``eddy_drake.physics.reaction``), the sources' cubes and the servicer's bus (a box)
are drawn on it, and ``servicer_state`` reports its state.  With ``servicer.thrusters`` the station
also takes ``thruster_command`` (6: the body-frame [f, tau], N and N m) and reports the delivered
``thruster_wrench`` (6), ``delta_v`` (1, m/s) and ``propellant_used`` (1, kg) (``Thrusters``;
their force bypasses the wrench's sample-and-hold: they hold their own command).

Rig (``hardware=True``): the camera (``VideoCaptureSource``, or ``lcmt_image`` frames received by
``LcmImageReceiver``) -> ``ArucoPoseSensor``; the commands pass the ``CameraInterlock`` (zero field
when the marker has not been seen for ``camera_timeout_s``) and go out as ``lcmt_drake_signal``
(``eddy_drake.diagrams.rig_interface``).

Adding a system or a logger from Python needs no private call: add the station to your builder,
connect to its ports, e.g.::

    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeEddyStation(scenario))
    stack = add_control_stack(builder, scenario)
    connect_control_stack(builder, station, stack)
    logger = LogVectorOutput(station.GetOutputPort("true_state"), builder, 1.0)

``examples/monte_carlo_station.py`` does this and runs a Monte Carlo study.
"""

from __future__ import annotations

import os

import numpy as np
from drake import lcmt_drake_signal, lcmt_image
from pydrake.common import RandomDistribution
from pydrake.common.eigen_geometry import Quaternion
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.lcm import DrakeLcmInterface
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    ExternallyAppliedSpatialForceMultiplexer,
)
from pydrake.multibody.tree import PlanarJoint, RotationalInertia, SpatialInertia, UnitInertia
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.lcm import ApplyLcmBusConfig, LcmInterfaceSystem, LcmPublisherSystem
from pydrake.systems.primitives import PassThrough, RandomSource, ZeroOrderHold

from eddy_drake.common import layouts
from eddy_drake.diagrams.rig_interface import LcmChannels, scenario_camera, scenario_marker
from eddy_drake.diagrams.scene_geometry import (
    object_primitives,
    servicer_primitives,
    world_primitives,
)
from eddy_drake.rig import lcm_messages
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario import schema
from eddy_drake.scenario.schema import Scenario
from eddy_drake.systems.aruco_camera import ArucoCamera
from eddy_drake.systems.aruco_pose_sensor import ArucoPoseSensor
from eddy_drake.systems.camera_interlock import CameraInterlock
from eddy_drake.systems.eddy_wrench_plant import EddyWrenchPlant
from eddy_drake.systems.joint_state import JointStateReporter
from eddy_drake.systems.lcm_image_receiver import LcmImageReceiver
from eddy_drake.systems.noisy_pose_sensor import NoisyPoseSensor
from eddy_drake.systems.phasor_to_rotating_command import PhasorToRotatingCommand
from eddy_drake.systems.phasor_wrench_plant import PhasorWrenchPlant
from eddy_drake.systems.tank_drag import TankDrag
from eddy_drake.systems.thrusters import Thrusters
from eddy_drake.systems.untrusted_lcm_subscriber import make_untrusted_subscriber
from eddy_drake.systems.vector_to_lcm_signal import VectorToLcmSignal
from eddy_drake.systems.video_capture_source import VideoCaptureSource

# The held wrench is sampled this long after each control tick, so a new command acts at once.
WRENCH_SAMPLE_DELAY_S = 1e-3
# The detector samples just after each frame (so it processes the frame of this instant, not the
# previous one) and before the tracker ingests.
DETECTION_DELAY_S = 5e-5
DEFAULT_PUBLISH_OFFSET_S = 1e-3
# 3D view: how often the live view and the recording are updated (s of simulated time).
DEFAULT_MESHCAT_PERIOD_S = 0.1

SIMULATION_ONLY_PORTS = (
    "true_state",
    "body_poses",
    "body_spatial_velocities",
    "spatial_forces",
    "query_object",
)
RIG_ONLY_PORTS = ("camera_fresh",)
#: The simulation-only ports a station with a ``servicer:`` adds.
SERVICER_PORTS = ("servicer_state",)
#: And with ``servicer.thrusters`` (the first is an input).
THRUSTER_PORTS = ("thruster_command", "thruster_wrench", "delta_v", "propellant_used")


def uses_superposition(scenario: Scenario) -> bool:
    """Whether the scenario drives every source's phasor at once (``controller.actuation``)."""
    return scenario.controller.actuation == "superposition"


def uses_camera(scenario: Scenario) -> bool:
    """Whether the scenario's pose sensing is the simulated camera (else the noisy pose sensor)."""
    return isinstance(scenario.sensing.sensor, schema.ArucoCamera)


def MakeEddyStation(  # noqa: N802 (Drake's and manipulation's naming for this factory)
    scenario: Scenario,
    meshcat=None,
    *,
    hardware: bool = False,
    render_camera: bool | None = None,
    meshcat_period_s: float = DEFAULT_MESHCAT_PERIOD_S,
    lcm: DrakeLcmInterface | None = None,
    camera_source: int | str | os.PathLike | None = None,
    channels: LcmChannels | None = None,
    camera_timeout_s: float | None = None,
    image_time_stamp: str = "arrival",
    publish_offset_s: float = DEFAULT_PUBLISH_OFFSET_S,
    add_lcm_interface: bool = True,
    rig_takes_phasors: bool = True,
) -> Diagram:
    """Builds the station of ``scenario`` (ports and contents: the module docstring).

    Args:
        scenario: the scenario (object, sources, tank, sensing, truth model, seed).
        meshcat: a ``pydrake.geometry.Meshcat``: the station's SceneGraph geometry is drawn in it
            (simulation only; with ``hardware=True`` it is an error, the rig has no plant).
        hardware: False: the simulated world; True: the rig's LCM interface.
        render_camera: simulation: also render the camera image with a noisy-pose sensing (the
            rig emulator); default: only with ``sensing.sensor: !ArucoCamera``.
        meshcat_period_s: how often the 3D view is updated, s of simulated time.
        lcm: rig only: the LCM bus (default: the scenario's ``lcm_buses["default"]``, Drake's
            ``ApplyLcmBusConfig``; ``lcm_url: ""`` is the ``LCM_DEFAULT_URL``).
        camera_source: rig only: None: frames arrive as ``lcmt_image``; an int: a camera device;
            a path: a video file.
        channels: rig only: LCM channel names (default ``LcmChannels()``).
        camera_timeout_s: rig only: the interlock's limit on the age of the newest valid marker
            detection, s (default ``sources.watchdog_timeout_s``).
        image_time_stamp: rig, LCM frames only: "arrival" (this diagram's clock) or "header".
        publish_offset_s: rig only: offset of the LCM publishers after each control update, s.
        add_lcm_interface: rig only: add an ``LcmInterfaceSystem`` pumping ``lcm`` (False inside a
            diagram that already pumps it).
        rig_takes_phasors: rig with ``controller.actuation: superposition`` only: True publishes
            every source's phasor on ``channels.dipole_phasors``; False serves a rig that takes
            one source at a time (``PhasorToRotatingCommand``: the phasor command as a rotating
            dipole command when it is one, else zero field).

    Returns:
        A Diagram named ``station`` with the ports of the module docstring.

    Raises:
        ValueError: a rig-only argument without ``hardware=True``, ``meshcat`` with it, or an
            argument out of range.
    """
    if hardware:
        if meshcat is not None:
            raise ValueError(
                "meshcat: the rig station has no plant or SceneGraph to draw; draw the rig "
                "emulator's world (make_rig_emulator(..., meshcat=...)) or a simulated station"
            )
        return _make_rig_station(
            scenario,
            lcm=lcm,
            camera_source=camera_source,
            channels=channels,
            camera_timeout_s=camera_timeout_s,
            image_time_stamp=image_time_stamp,
            publish_offset_s=publish_offset_s,
            add_lcm_interface=add_lcm_interface,
            rig_takes_phasors=rig_takes_phasors,
        )
    for name, value in [
        ("lcm", lcm),
        ("camera_source", camera_source),
        ("channels", channels),
        ("camera_timeout_s", camera_timeout_s),
    ]:
        if value is not None:
            raise ValueError(f"{name}: a rig argument; pass hardware=True")
    return _make_simulated_station(
        scenario, meshcat, render_camera=render_camera, meshcat_period_s=meshcat_period_s
    )


def _body_inertia(body_model) -> SpatialInertia:
    """The body's spatial inertia about its origin: the mass, the centre of mass and the inertia
    tensor about the origin (diagonal and products) of the ``RigidObject``."""
    diagonal = body_model.mass_matrix_diagonal
    mass = float(diagonal[0])
    unit = np.concatenate([diagonal[3:], body_model.products_of_inertia]) / mass
    return SpatialInertia(mass, np.asarray(body_model.center_of_mass), UnitInertia(*unit))


def initial_pose_transform(scenario: Scenario, pose=None) -> RigidTransform:
    """The scenario's initial pose (or ``pose``, 7: [p, q]) as a RigidTransform."""
    pose = scenario_build.initial_pose(scenario) if pose is None else np.asarray(pose, float)
    rotation = RotationMatrix(Quaternion(pose[3:7] / np.linalg.norm(pose[3:7])))
    return RigidTransform(rotation, pose[0:3])


def _make_simulated_station(scenario, meshcat, *, render_camera, meshcat_period_s) -> Diagram:
    planar = scenario_build.is_planar(scenario)
    layout = scenario_build.source_layout(scenario)
    body_model = scenario_build.rigid_object(scenario)
    count = layout.count
    builder = DiagramBuilder()

    plant, scene_graph, body, joint = _add_plant(builder, scenario, body_model, planar)

    superposed = uses_superposition(scenario)
    eddy, applied_forces = _add_world_forces(builder, scenario, plant, body, body_model, layout)

    dipoles = builder.AddNamedSystem(
        "dipole_commands", PassThrough(layouts.DIPOLE_COMMAND_WIDTH * count)
    )
    builder.Connect(dipoles.get_output_port(), eddy.GetInputPort("dipole_commands"))
    currents = builder.AddNamedSystem("coil_currents", PassThrough(3 * count))
    builder.ExportInput(dipoles.get_input_port(), "dipole_commands")
    builder.ExportInput(currents.get_input_port(), "coil_currents")
    if superposed:
        phasors = builder.AddNamedSystem(
            "dipole_phasors", PassThrough(layouts.PHASOR_WIDTH * count)
        )
        builder.Connect(phasors.get_output_port(), eddy.GetInputPort("dipole_phasors"))
        builder.ExportInput(phasors.get_input_port(), "dipole_phasors")
        builder.ExportOutput(phasors.get_output_port(), "applied_dipole_phasors")

    # The object's joint coordinates are its world pose and velocity: read them from the plant's
    # state (no kinematics, no lists of poses; BodyStateReporter is the general form).
    true_state = builder.AddNamedSystem(
        "true_state", JointStateReporter(plant, body, joint if planar else None)
    )
    builder.Connect(plant.get_state_output_port(), true_state.GetInputPort("plant_state"))

    camera = None
    if uses_camera(scenario) or render_camera:
        camera = _add_simulated_camera(builder, scenario_build.with_camera(scenario), plant, body)
    if uses_camera(scenario):
        measured_pose = _add_camera_pose_sensor(builder, scenario, camera)
    else:
        measured_pose = _add_noisy_pose_sensor(builder, scenario, true_state)

    builder.ExportOutput(measured_pose, "measured_pose")
    if camera is not None:
        builder.ExportOutput(camera.GetOutputPort("image"), "camera_image")
        builder.ExportOutput(camera.GetOutputPort("image_time"), "camera_image_time")
    builder.ExportOutput(dipoles.get_output_port(), "applied_dipole_commands")
    builder.ExportOutput(currents.get_output_port(), "applied_coil_currents")
    builder.ExportOutput(true_state.GetOutputPort("state"), "true_state")
    if scenario.servicer is not None:
        servicer_state = builder.AddNamedSystem(
            "servicer_state", JointStateReporter(plant, plant.GetBodyByName("servicer"))
        )
        builder.Connect(plant.get_state_output_port(), servicer_state.GetInputPort("plant_state"))
        builder.ExportOutput(servicer_state.GetOutputPort("state"), "servicer_state")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(plant.get_body_spatial_velocities_output_port(), "body_spatial_velocities")
    builder.ExportOutput(applied_forces, "spatial_forces")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")

    if meshcat is not None:
        params = MeshcatVisualizerParams()
        params.publish_period = float(meshcat_period_s)
        params.role = Role.kIllustration
        params.prefix = "station"
        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)

    diagram = builder.Build()
    diagram.set_name("station")
    return diagram


def _add_plant(builder, scenario, body_model, planar: bool):
    """The MultibodyPlant (no gravity) with the object's body, its visuals and the world's, at the
    initial pose: on a PlanarJoint in the tank, a floating body in 6-DOF.  Returns (plant,
    scene_graph, body, the planar joint or None)."""
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    plant.set_name("plant")
    scene_graph.set_name("scene_graph")
    body = plant.AddRigidBody("object", _body_inertia(body_model))
    for prim in object_primitives(scenario):
        plant.RegisterVisualGeometry(body, prim.pose, prim.shape, prim.name, prim.color.rgba)
    # The sources ride on the servicer when there is one (their mounts are in its body frame).
    carrier = plant.world_body() if scenario.servicer is None else _add_servicer(plant, scenario)
    for prim in world_primitives(scenario):
        plant.RegisterVisualGeometry(carrier, prim.pose, prim.shape, prim.name, prim.color.rgba)
    start = initial_pose_transform(scenario)
    if planar:
        joint = plant.AddJoint(
            PlanarJoint("planar", plant.world_frame(), body.body_frame(), damping=[0.0, 0.0, 0.0])
        )
        yaw = float(RotationMatrix(start.rotation()).ToRollPitchYaw().yaw_angle())
        joint.set_default_pose(start.translation()[0:2], yaw)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    if not planar:
        plant.SetDefaultFloatingBaseBodyPose(body, start)
    return plant, scene_graph, body, (joint if planar else None)


def _add_servicer(plant, scenario):
    """The servicer's floating body (``scenario.servicer``), its bus drawn as a box."""
    config = scenario.servicer
    inertia = config.inertia_matrix()
    rotational = RotationalInertia(
        inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]
    )
    servicer = plant.AddRigidBody(
        "servicer",
        SpatialInertia.MakeFromCentralInertia(
            config.mass, np.asarray(config.center_of_mass, float), rotational
        ),
    )
    for prim in servicer_primitives(scenario):
        plant.RegisterVisualGeometry(servicer, prim.pose, prim.shape, prim.name, prim.color.rgba)
    return servicer


def _add_world_forces(builder, scenario, plant, body, body_model, layout):
    """The world's wrench on the object (one source at a time, or the superposed fields, §6),
    the tank's drag (Eq. 24), multiplexed and sampled-and-held into the plant.  Returns (the
    wrench plant, the held forces' port)."""
    planar = scenario_build.is_planar(scenario)
    truth = scenario_build.world_wrench_model(
        scenario, body_model, layout.positions, motion_induced=scenario.object.motion_induced
    )
    hold = scenario.simulation.wrench_update_period_s or None
    superposed = uses_superposition(scenario)
    servicer = plant.GetBodyByName("servicer").index() if plant.HasBodyNamed("servicer") else None
    if superposed:
        # Every source at once (§6): the fields superpose before the wrench is taken; the
        # one-source commands enter the same world as their rotating phasors.
        eddy = builder.AddNamedSystem(
            "phasor_wrench_plant",
            PhasorWrenchPlant(
                body.index(),
                truth,
                planar=planar,
                frequency_hz=scenario.sources.frequency_hz,
                rotating_input=True,
                failed_sources=~scenario_build.active_sources(scenario),
                servicer_index=servicer,
            ),
        )
    else:
        eddy = builder.AddNamedSystem(
            "eddy_wrench_plant",
            EddyWrenchPlant(
                body.index(),
                truth,
                planar=planar,
                failed_sources=~scenario_build.active_sources(scenario),
                servicer_index=servicer,
            ),
        )
    if eddy.HasInputPort("body_spatial_velocities"):
        builder.Connect(
            plant.get_body_spatial_velocities_output_port(),
            eddy.GetInputPort("body_spatial_velocities"),
        )
    builder.Connect(plant.get_body_poses_output_port(), eddy.GetInputPort("body_poses"))
    force_sources = [eddy.GetOutputPort("spatial_forces")]
    if planar and scenario.tank.drag:
        drag = builder.AddNamedSystem(
            "tank_drag",
            TankDrag(body.index()),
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
    applied_forces = add_wrench_hold(builder, mux.get_output_port(), hold)
    if servicer is not None and scenario.servicer.thrusters is not None:
        # The thrusters hold their own command (their valve period), outside the wrench's hold.
        applied_forces = _add_thrusters(builder, scenario, plant, servicer, applied_forces)
    builder.Connect(applied_forces, plant.get_applied_spatial_force_input_port())
    return eddy, applied_forces


def _add_thrusters(builder, scenario, plant, servicer_index, world_forces: OutputPort):
    """The servicer's thrusters (``Thrusters``), their command and outputs exported, their force
    multiplexed with ``world_forces``.  Returns the multiplexed forces' port."""
    config = scenario.servicer
    # Sampled just after each station-keeping tick, so a new command acts at once.
    thrusters = builder.AddNamedSystem(
        "thrusters",
        Thrusters(
            servicer_index,
            scenario_build.thruster_model(scenario),
            mass=config.mass,
            center_of_mass=config.center_of_mass,
            period_s=config.thrusters.period_s,
            offset_s=WRENCH_SAMPLE_DELAY_S,
        ),
    )
    builder.Connect(plant.get_body_poses_output_port(), thrusters.GetInputPort("body_poses"))
    builder.ExportInput(thrusters.GetInputPort("thruster_command"), "thruster_command")
    builder.ExportOutput(thrusters.GetOutputPort("applied_wrench"), "thruster_wrench")
    builder.ExportOutput(thrusters.GetOutputPort("delta_v"), "delta_v")
    builder.ExportOutput(thrusters.GetOutputPort("propellant_used"), "propellant_used")
    mux = builder.AddNamedSystem(
        "thruster_force_multiplexer", ExternallyAppliedSpatialForceMultiplexer(2)
    )
    builder.Connect(world_forces, mux.get_input_port(0))
    builder.Connect(thrusters.GetOutputPort("spatial_forces"), mux.get_input_port(1))
    return mux.get_output_port()


def add_wrench_hold(builder, spatial_forces: OutputPort, period_s: float | None) -> OutputPort:
    """Samples and holds ``spatial_forces`` (a list of ExternallyAppliedSpatialForce) with Drake's
    ``ZeroOrderHold`` every ``period_s``, ``WRENCH_SAMPLE_DELAY_S`` after each control tick, so the
    integrator sees a piecewise-constant force and takes long steps (None or 0: no hold, the
    forces are evaluated at every integrator step).  Returns the port the plant should read.

    Why it is accurate: the wrench changes by ~c4 |dx| / rho over a period (c4 = 7), at the tank's
    speeds a small fraction of a percent per period, far below the model's own uncertainty.
    Before the first sample (the first ``WRENCH_SAMPLE_DELAY_S``) the held force list is empty.
    """
    if not period_s:
        return spatial_forces
    hold = builder.AddNamedSystem(
        "wrench_hold",
        ZeroOrderHold(float(period_s), spatial_forces.Allocate(), WRENCH_SAMPLE_DELAY_S),
    )
    builder.Connect(spatial_forces, hold.get_input_port())
    return hold.get_output_port()


def _add_noisy_pose_sensor(builder, scenario, true_state):
    sensing = scenario.sensing.sensor
    period = 1.0 / scenario.sensing.rate_hz
    burst = (
        (
            sensing.dropout_burst_start_s,
            sensing.dropout_burst_duration_s,
            sensing.dropout_burst_probability,
        )
        if sensing.dropout_burst_duration_s > 0.0
        else None
    )
    sensor = builder.AddNamedSystem(
        "noisy_pose_sensor",
        NoisyPoseSensor(
            period,
            sensing.position_noise_m,
            sensing.orientation_noise_rad,
            sensing.dropout_probability,
            scenario_build.is_planar(scenario),
            dropout_burst=burst,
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
    return sensor.GetOutputPort("measured_pose")


def _add_simulated_camera(builder, scenario, plant, body) -> ArucoCamera:
    """The rendered marker camera (OpenCV, image noise from the scenario)."""
    camera = builder.AddNamedSystem(
        "aruco_camera",
        ArucoCamera(
            body.index(),
            scenario_camera(scenario),
            scenario_marker(scenario),
            frame_rate_hz=scenario.sensing.rate_hz,
            noise_std=scenario_build.camera_sensor(scenario).image_noise_std,
            seed=scenario.simulation.seed,
        ),
    )
    builder.Connect(plant.get_body_poses_output_port(), camera.GetInputPort("body_poses"))
    return camera


def _add_camera_pose_sensor(builder, scenario, camera, *, offset_s=DETECTION_DELAY_S):
    """ArUco detection + solvePnP on the camera's frames; returns ``measured_pose``."""
    sensor = builder.AddNamedSystem(
        "aruco_pose_sensor",
        ArucoPoseSensor(
            scenario_camera(scenario),
            scenario_marker(scenario),
            period_s=1.0 / scenario.sensing.rate_hz,
            offset_s=offset_s,
        ),
    )
    builder.Connect(camera.GetOutputPort("image"), sensor.GetInputPort("image"))
    builder.Connect(camera.GetOutputPort("image_time"), sensor.GetInputPort("image_time"))
    return sensor.GetOutputPort("measured_pose")


def _add_rig_camera(
    builder, scenario, lcm, camera_source, channels, image_time_stamp, *, max_age_s
):
    """The rig's camera frames: ``lcmt_image`` on the camera channel (camera_source None) or a
    device / video file; either way only fresh frames (``sensing.frame_change_floor``)."""
    sensing = scenario.sensing
    camera_model = scenario_camera(scenario)
    size = (camera_model.width, camera_model.height)
    options = dict(
        period_s=1.0 / sensing.rate_hz,
        change_floor=sensing.frame_change_floor,
        memory_s=sensing.frame_memory_s,
    )
    if camera_source is not None:
        return builder.AddNamedSystem(
            "video_capture_source", VideoCaptureSource(camera_source, *size, **options)
        )
    subscriber = builder.AddNamedSystem(
        "camera_image_subscriber",
        make_untrusted_subscriber(channels.camera_image, lcmt_image, lcm),
    )
    camera = builder.AddNamedSystem(
        "camera_image_receiver",
        LcmImageReceiver(*size, time_stamp=image_time_stamp, max_age_s=max_age_s, **options),
    )
    builder.Connect(subscriber.get_output_port(), camera.GetInputPort("lcmt_image"))
    return camera


def _make_rig_station(
    scenario,
    *,
    lcm,
    camera_source,
    channels,
    camera_timeout_s,
    image_time_stamp,
    publish_offset_s,
    add_lcm_interface,
    rig_takes_phasors,
) -> Diagram:
    from pydrake.lcm import DrakeLcm

    channels = channels if channels is not None else LcmChannels()
    sensing = scenario.sensing
    frame_period = 1.0 / sensing.rate_hz
    count = scenario_build.source_layout(scenario).count
    timeout = scenario.sources.watchdog_timeout_s if camera_timeout_s is None else camera_timeout_s
    if not 0.0 < publish_offset_s < scenario.controller.period_s:
        raise ValueError(
            f"publish_offset_s: must be in (0, controller.period_s = "
            f"{scenario.controller.period_s}) (got {publish_offset_s})"
        )

    builder = DiagramBuilder()
    if lcm is None and add_lcm_interface:
        # The scenario's buses (Drake's LcmBuses), each pumped by its LcmInterfaceSystem.
        lcm = ApplyLcmBusConfig(scenario.lcm_buses, builder).Find("the rig station", "default")
    elif lcm is None:
        lcm = DrakeLcm(scenario.lcm_buses["default"])
    elif add_lcm_interface:
        builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
    camera = _add_rig_camera(
        builder, scenario, lcm, camera_source, channels, image_time_stamp, max_age_s=timeout
    )
    measured_pose = _add_camera_pose_sensor(builder, scenario, camera, offset_s=0.0)

    superposed = uses_superposition(scenario)
    publishes_phasors = superposed and rig_takes_phasors
    interlock = builder.AddNamedSystem(
        "camera_interlock",
        CameraInterlock(count, timeout, period_s=frame_period, phasors=publishes_phasors),
    )
    builder.Connect(measured_pose, interlock.GetInputPort("measured_pose"))
    outgoing = [
        (
            "dipole_commands",
            lcm_messages.dipole_command_coordinates(count),
            channels.dipole_commands,
        ),
        ("coil_currents", lcm_messages.coil_current_coordinates(count), channels.coil_currents),
    ]
    if publishes_phasors:
        outgoing.append(
            (
                "dipole_phasors",
                lcm_messages.dipole_phasor_coordinates(count),
                channels.dipole_phasors,
            )
        )
    for name, coordinates, channel in outgoing:
        to_message = builder.AddNamedSystem(f"{name}_to_lcm", VectorToLcmSignal(coordinates))
        publisher = builder.AddNamedSystem(
            f"{name}_publisher",
            LcmPublisherSystem.Make(
                channel,
                lcmt_drake_signal,
                lcm,
                publish_period=scenario.controller.period_s,
                publish_offset=publish_offset_s,
            ),
        )
        builder.Connect(interlock.GetOutputPort(name), to_message.GetInputPort("signal"))
        builder.Connect(to_message.GetOutputPort("message"), publisher.get_input_port())
        if name == "dipole_commands" and superposed and not rig_takes_phasors:
            # A rig that takes one source at a time: the phasor command as a rotating command
            # when it is one, else zero (systems/phasor_to_rotating_command.py).
            serve = builder.AddNamedSystem(
                "phasor_to_rotating_command",
                PhasorToRotatingCommand(count, scenario.sources.frequency_hz),
            )
            builder.Connect(serve.GetOutputPort("dipole_commands"), interlock.GetInputPort(name))
            builder.ExportInput(serve.GetInputPort("dipole_commands"), name)
            builder.ExportInput(serve.GetInputPort("dipole_phasors"), "dipole_phasors")
        else:
            builder.ExportInput(interlock.GetInputPort(name), name)
    if publishes_phasors:
        builder.ExportOutput(interlock.GetOutputPort("dipole_phasors"), "applied_dipole_phasors")

    builder.ExportOutput(measured_pose, "measured_pose")
    builder.ExportOutput(camera.GetOutputPort("image"), "camera_image")
    builder.ExportOutput(camera.GetOutputPort("image_time"), "camera_image_time")
    builder.ExportOutput(interlock.GetOutputPort("dipole_commands"), "applied_dipole_commands")
    builder.ExportOutput(interlock.GetOutputPort("coil_currents"), "applied_coil_currents")
    builder.ExportOutput(interlock.GetOutputPort("camera_fresh"), "camera_fresh")
    diagram = builder.Build()
    diagram.set_name("station")
    return diagram
