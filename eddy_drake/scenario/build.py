"""Turns a ``schema.Scenario`` into the core objects the systems are built from.

Kept in the core (plain numpy, no systems) so that the simulation and hardware builders, the
analysis scripts and the tests all interpret a scenario the same way.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from eddy_drake.common import rotations
from eddy_drake.control import online_placement, trajectories
from eddy_drake.control.feedback import PLANAR_MASK, PdGains, task_weights
from eddy_drake.estimation import shape_seed, tensor_identification
from eddy_drake.physics import fem, object_library, response_wrench, shapes, tensor_response
from eddy_drake.physics.objects import (
    RAFT_MASS_MATRIX_DIAGONAL,
    RigidObject,
    Sphere,
    cuboid_of_spheres,
    material,
    sphere_mass_matrix_diagonal,
)
from eddy_drake.physics.physics_model import polarizability
from eddy_drake.physics.sources import (
    OmnimagnetLimits,
    SourceLayout,
    equidistant_layout,
    tank_layout,
)
from eddy_drake.physics.thrusters import ThrusterModel
from eddy_drake.physics.world import ObjectWrenchModel
from eddy_drake.scenario import schema
from eddy_drake.scenario.schema import Scenario, ScenarioError

# Share of a square or block-U task's duration per kind of segment (approach, 4 edges, 4 turns):
# 360 s, 450 s and 60 s of a 2400 s trial.
_SQUARE_SHARES = {"approach": 0.15, "edge": 0.1875, "turn": 0.025}


def is_planar(scenario: Scenario) -> bool:
    return scenario.dof == 3


def source_layout(scenario: Scenario) -> SourceLayout:
    layout = scenario.sources.layout
    if isinstance(layout, schema.TankCorners):
        return tank_layout(layout.half_spacing, layout.depth)
    if isinstance(layout, schema.Equidistant):
        return equidistant_layout(layout.count, layout.distance)
    return SourceLayout("custom", np.asarray(layout.positions, dtype=float))


def thruster_model(scenario: Scenario) -> ThrusterModel:
    """The servicer's thrusters (``servicer.thrusters``; the scenario must have them)."""
    thrust = scenario.servicer.thrusters
    return ThrusterModel(
        max_force=tuple(thrust.max_force),
        max_torque=tuple(thrust.max_torque),
        torque_arm=thrust.torque_arm,
        specific_impulse=thrust.specific_impulse,
        minimum_impulse_bit=thrust.minimum_impulse_bit,
    )


def omnimagnet_limits(scenario: Scenario) -> OmnimagnetLimits:
    return OmnimagnetLimits(
        max_dipole=scenario.sources.max_dipole, frequency_hz=scenario.sources.frequency_hz
    )


def active_sources(scenario: Scenario) -> np.ndarray:
    """Which sources work (False for scenario.sources.failed), shape (n,)."""
    count = source_layout(scenario).count
    active = np.ones(count, dtype=bool)
    for index in scenario.sources.failed:
        if not 0 <= index < count:
            raise ValueError(f"sources.failed: index {index} is not a source (0..{count - 1})")
        active[index] = False
    return active


def rigid_object(scenario: Scenario) -> RigidObject:
    """The simulated object, including the raft's mass in the tank (§5.1).

    A shape the exact world solves by FEM (``schema.solved_by_fem``; a ``!Box`` keeps its sphere
    lattice, which has the solid's mass matrix) is the body of its geometry's mass, centre of mass
    and inertia (``ObjectConfig.mass_properties``), its one sphere the bounding sphere about the
    origin: the extent the scenario checks keep clear of the sources, as the FEM world does.
    """
    obj = scenario.object
    if fem_body(scenario):
        body = _fem_body(obj)
    else:
        body = _sphere_model(obj.shape, "object.shape")
    if is_planar(scenario) and obj.in_raft:
        body = body.with_added_mass(obj.raft_mass_scale * RAFT_MASS_MATRIX_DIAGONAL)
    return body


def fem_body(scenario: Scenario) -> bool:
    """Whether ``rigid_object`` is the body of the object's geometry (``_fem_body``)."""
    shape = scenario.object.shape
    return (
        scenario.object.truth_model == "exact"
        and schema.solved_by_fem(shape)
        and not isinstance(shape, schema.Box)
    )


def _fem_body(obj: schema.ObjectConfig) -> RigidObject:
    props = obj.mass_properties()
    mass, com = props["mass"], np.asarray(props["com"], dtype=float)
    about_origin = props["inertia"] + mass * ((com @ com) * np.eye(3) - np.outer(com, com))
    diagonal = np.concatenate([np.full(3, mass), np.diag(about_origin)])
    products = (about_origin[0, 1], about_origin[0, 2], about_origin[1, 2])
    mat = material(obj.conductor_material())
    radius = shapes.bounding_radius(obj.to_shape_spec())
    name = f"{mat.name}_{obj.to_shape_spec()['kind']}"
    return RigidObject(
        name, (Sphere(radius, mat.conductivity, mat.density),), diagonal, tuple(com), products
    )


def _sphere_model(shape, where: str) -> RigidObject:
    """``shape`` as the sphere-based truth models see it (module ``objects``)."""
    if isinstance(shape, schema.Sphere):
        mat = material(shape.material)
        return RigidObject(
            f"{mat.name}_sphere",
            (Sphere(shape.radius, mat.conductivity, mat.density, inner_radius=shape.inner_radius),),
        )
    if isinstance(shape, schema.Box):
        return cuboid_of_spheres(shape.material, shape.size, shape.spheres_per_side)
    if isinstance(shape, schema.Library):
        return object_library.library_object(shape.name)
    if isinstance(shape, schema.Assembly):
        spheres, diagonal = [], np.zeros(6)
        for k, part in enumerate(shape.parts):
            piece = _sphere_model(part.shape, f"{where}.parts[{k}].shape")
            offset = np.asarray(part.offset, dtype=float)
            # Only rotation-invariant parts here (ObjectConfig.check): a sphere turns into itself.
            spheres += [
                dataclasses.replace(s, offset=tuple(np.add(s.offset, offset)))
                for s in piece.spheres
            ]
            mass = piece.mass_matrix_diagonal[0]
            # Parallel-axis theorem; products of inertia dropped, as in objects.py.
            shift = mass * (offset @ offset - offset**2)
            diagonal += piece.mass_matrix_diagonal + np.concatenate([np.zeros(3), shift])
        return RigidObject("assembly", tuple(spheres), diagonal)
    raise ScenarioError(
        f"{where}: the sphere-based truth models cannot represent a !{type(shape).__name__}"
    )


def library_name(scenario: Scenario) -> str | None:
    """The ``object_library`` name of a ``!Library`` object, else None."""
    shape = scenario.object.shape
    return shape.name if isinstance(shape, schema.Library) else None


def world_conductor(scenario: Scenario):
    """(shape, conductivity) the ``exact`` world solves by FEM for this object, or None.

    Every shape ``schema.solved_by_fem`` (a ``!Box`` is one solid block; its sphere lattice stays
    the other truths' model); library objects get their real shapes by name inside
    ``ObjectWrenchModel``; spheres and assemblies of spheres are analytic.
    """
    obj = scenario.object
    if obj.truth_model != "exact" or not schema.solved_by_fem(obj.shape):
        return None
    return obj.to_shape_spec(), material(obj.conductor_material()).conductivity


def world_wrench_model(
    scenario: Scenario, body: RigidObject, source_positions, *, motion_induced: bool = False
) -> ObjectWrenchModel:
    """The world's wrench on ``body`` (the scenario's object as ``rigid_object`` models it) from
    sources at ``source_positions``: ``object.truth_model`` with the object's FEM conductor or
    library shape (``world_conductor``, ``library_name``), its response at the scenario's
    frequency loaded (computed on first use); ``motion_induced`` as in ``ObjectWrenchModel``."""
    model = ObjectWrenchModel(
        body,
        source_positions,
        scenario.object.truth_model,
        conductor=world_conductor(scenario),
        library_name=library_name(scenario),
        name=scenario.name,
        motion_induced=motion_induced,
    )
    # A response missing from the package and the cache is computed here, before the run.
    model.prepare(scenario.sources.frequency_hz)
    return model


def _controller_shape(scenario: Scenario):
    """The shape ``controller.object_model: response`` knows: ``controller.object_shape``, or the
    scenario's object."""
    given = scenario.controller.object_shape
    return scenario.object.shape if given is None else given


def controller_conductor(scenario: Scenario) -> tuple[dict, float]:
    """(shape spec, conductivity) of the FEM response ``controller.object_model: response`` uses:
    a library object's real shape, else the shape (with the object's inserts when it is the
    scenario's own) and its material's conductivity."""
    ctl = scenario.controller
    where = "controller.object_shape" if ctl.object_shape is not None else "object.shape"
    return _conductor(scenario, ctl.object_shape, where, "controller.object_model response")


def _conductor(scenario: Scenario, shape, where: str, user: str) -> tuple[dict, float]:
    """(shape spec, conductivity) of ``shape`` (None: the scenario's object, with its inserts)."""
    own = shape is None
    shape = scenario.object.shape if own else shape
    if isinstance(shape, schema.Library):
        conductor = fem.library_conductor(shape.name)
        if conductor is None:
            raise ScenarioError(
                f"{where}: {shape.name!r} is a lattice of isolated spheres with no FEM conductor "
                f"({user} models a connected conductor)"
            )
        return conductor
    spec = scenario.object.to_shape_spec() if own else shape.to_shape_spec()
    conductor = schema.ObjectConfig(shape=shape).conductor_material()
    return spec, material(conductor).conductivity


#: The seed's workspace: the reference path's bounding box grown by this much on every side, m.
SEED_WORKSPACE_MARGIN = 0.01


def seed_workspace(scenario: Scenario) -> shape_seed.Workspace:
    """Where ``estimator.seed: shape`` samples: the sources, the reference path's box grown by
    ``SEED_WORKSPACE_MARGIN`` (in the plane only, for the tank), orientations about z in the tank."""
    positions = np.asarray(reference_trajectory(scenario).positions, dtype=float)
    planar = is_planar(scenario)
    margin = np.array([1.0, 1.0, 0.0 if planar else 1.0]) * SEED_WORKSPACE_MARGIN
    return shape_seed.Workspace(
        source_layout(scenario).positions,
        positions.min(axis=0) - margin,
        positions.max(axis=0) + margin,
        planar=planar,
    )


def seed_coefficients(scenario: Scenario) -> str:
    """The sphere model's coefficient set the estimator identifies with (the controller's; its
    "exact" has no identification model, so "experiment", as the estimator does)."""
    coefficients = scenario.controller.coefficients
    return "experiment" if coefficients == "exact" else coefficients


def estimator_conductor(scenario: Scenario) -> tuple[dict, float]:
    """(shape spec, conductivity) of the geometry ``estimator.seed: shape`` fits:
    ``estimator.seed_shape``, else the scenario's object."""
    est = scenario.estimator
    where = "estimator.seed_shape" if est.seed_shape is not None else "object.shape"
    return _conductor(scenario, est.seed_shape, where, "estimator.seed shape")


def estimator_seed(scenario: Scenario) -> shape_seed.ShapeSeed:
    """The shape seed of ``estimator.seed_shape`` (None: the scenario's object) over the
    scenario's workspace (``seed_workspace``), cached."""
    return shape_seed.cached_shape_seed(*_seed_inputs(scenario))


def estimator_start(scenario: Scenario) -> tuple[tuple[float, float], tuple[float, float], float]:
    """(initial (r, sigma), the prior's centre, the prior's weight) of the estimator: as
    configured with ``estimator.seed: none``; with ``shape``, the seed's (r, sigma) for both and
    ``shape_seed.prior_weight`` (the fit's information) for the weight."""
    est = scenario.estimator
    if est.seed == "none":
        return (
            (est.initial_radius, est.initial_conductivity),
            (est.prior_radius, est.prior_conductivity),
            est.prior_weight,
        )
    seed = estimator_seed(scenario)
    params = (seed.radius, seed.conductivity)
    return params, params, shape_seed.prior_weight(seed)


def controller_response(scenario: Scenario) -> fem.Response:
    """The FEM response of ``controller_conductor`` at the sources' frequency (shipped, cached, or
    computed with NGSolve)."""
    spec, conductivity = controller_conductor(scenario)
    return response_wrench.shape_response(spec, conductivity, scenario.sources.frequency_hz)


def known_mass_diagonal(scenario: Scenario) -> np.ndarray:
    """Eq. 19's diagonal (6,) for ``controller.object_model: response`` (the raft not included):
    the known shape's body as the world builds it (``rigid_object``), else the solid shape's mass
    and its inertia's diagonal about its centre of mass (``shapes.mass_properties``)."""
    shape = _controller_shape(scenario)
    return _shape_mass_diagonal(shape, "controller.object_shape", controller_conductor(scenario)[0])


def _shape_mass_diagonal(shape, where: str, conductor_spec: dict) -> np.ndarray:
    """The mass matrix diagonal (6,) of ``shape`` (``known_mass_diagonal``)."""
    try:
        return _sphere_model(shape, where).mass_matrix_diagonal.copy()
    except ScenarioError:  # a shape with no sphere model: its solid's mass properties
        density = material(schema.ObjectConfig(shape=shape).conductor_material()).density
        properties = shapes.mass_properties(conductor_spec, density)
        return np.concatenate([np.full(3, properties["mass"]), np.diag(properties["inertia"])])


def tensor_seed(scenario: Scenario) -> shape_seed.TensorSeed:
    """The least-squares tensor of ``estimator.tensor_order`` of the seed's geometry
    (``estimator_conductor``) over ``seed_workspace``, cached."""
    return shape_seed.cached_tensor_seed(*_seed_inputs(scenario), scenario.estimator.tensor_order)


def _seed_inputs(scenario: Scenario) -> tuple:
    """(shape spec, conductivity, workspace, options) of the scenario's seeds."""
    spec, conductivity = estimator_conductor(scenario)
    options = shape_seed.SeedOptions(seed_coefficients(scenario), scenario.sources.frequency_hz)
    return spec, conductivity, seed_workspace(scenario), options


def tensor_prior(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(theta_p, mu_p) of ``estimator.model: tensor``: with ``estimator.seed: none`` the isotropic
    tensor of the sphere (initial_radius, initial_conductivity) and that sphere's Eq. 19 mass at
    ``density``; with ``shape`` the seed geometry's least-squares tensor and its mass."""
    est = scenario.estimator
    if est.seed == "shape":
        theta = tensor_seed(scenario).theta
        shape = scenario.object.shape if est.seed_shape is None else est.seed_shape
        diagonal = _shape_mass_diagonal(
            shape, "estimator.seed_shape", estimator_conductor(scenario)[0]
        )
    else:
        alpha = polarizability(
            est.initial_radius, est.initial_conductivity, scenario.sources.frequency_hz
        )
        theta = tensor_response.sphere_parameters(alpha, est.tensor_order)
        diagonal = sphere_mass_matrix_diagonal(est.initial_radius, est.density)
    return theta, diagonal[[0, 3, 4, 5]]


def tensor_spec(scenario: Scenario, drag=None) -> tensor_identification.TensorSpec:
    """The tensor estimator's ``TensorSpec`` (prior ``tensor_prior``, the raft, the world's
    ``drag`` as the sphere estimator's, Eq. 20's weights, the memory in control periods)."""
    est, period = scenario.estimator, scenario.controller.period_s
    theta, mass = tensor_prior(scenario)
    return tensor_identification.TensorSpec(
        order=est.tensor_order,
        prior_theta=theta,
        prior_mass=mass,
        added_mass_diagonal=added_mass_for_controller(scenario),
        drag=drag,
        weights=identification_weights(scenario),
        prior_weight=est.tensor_prior_weight,
        mass_prior_weight=est.tensor_mass_prior_weight,
        estimate_mass=est.tensor_estimate_mass,
        memory_samples=max(est.tensor_memory_s / period, 1.0),
        batch_size=est.batch_size,
        acceleration_horizon=est.acceleration_horizon,
    )


def added_mass_for_controller(scenario: Scenario) -> np.ndarray:
    """The known raft mass the inverse-dynamics controller and the estimator add to Eq. 19."""
    if is_planar(scenario) and scenario.object.in_raft:
        return scenario.object.raft_mass_scale * RAFT_MASS_MATRIX_DIAGONAL
    return np.zeros(6)


def reference_trajectory(scenario: Scenario) -> trajectories.PoseTrajectory:
    traj = scenario.trajectory
    if isinstance(traj, schema.Square):
        d = traj.duration_s
        task = trajectories.square_task(
            half_size=traj.half_size,
            edge_time=_SQUARE_SHARES["edge"] * d,
            turn_time=_SQUARE_SHARES["turn"] * d,
            approach_time=_SQUARE_SHARES["approach"] * d,
        )
    elif isinstance(traj, schema.BlockU):
        # The letter's default timing is proportional to segment length; stretch it to duration_s.
        task = _rescaled(trajectories.block_u_task(scale=traj.scale), traj.duration_s)
    else:
        return trajectories.regulation_task(initial_pose(scenario), duration=traj.duration_s)
    return _slowed(task, traj.time_scale, traj.skip_approach)


def _slowed(trajectory: trajectories.PoseTrajectory, time_scale: float, skip_approach: bool):
    """§5.8: without the first segment (if asked), every segment time_scale times longer, from 0."""
    if time_scale == 1.0 and not skip_approach:
        return trajectory
    first = 1 if skip_approach else 0
    times = trajectory.times[first:]
    return trajectories.PoseTrajectory(
        (times - times[0]) * time_scale,
        trajectory.positions[first:],
        trajectory.quaternions[first:],
        interpolation=trajectory.interpolation,
    )


def _rescaled(trajectory: trajectories.PoseTrajectory, duration: float):
    times = trajectory.times
    scaled = times[0] + (times - times[0]) * (duration / (times[-1] - times[0]))
    return trajectories.PoseTrajectory(scaled, trajectory.positions, trajectory.quaternions)


def initial_pose(scenario: Scenario) -> np.ndarray:
    """Where the object starts: the trajectory's first pose (regulate: the configured pose)."""
    traj = scenario.trajectory
    if isinstance(traj, schema.Regulate):
        q = rotations.quaternion_from_rotation_vector(np.asarray(traj.initial_rotation_vector))
        return np.concatenate([np.asarray(traj.initial_position, dtype=float), q])
    first = reference_trajectory(scenario)
    return np.concatenate([first.positions[0], first.quaternions[0]])


def servicer_initial_pose(scenario: Scenario) -> np.ndarray:
    """The servicer's pose at t = 0 (7: [p, q]; ``servicer.initial_position`` and
    ``initial_rotation_vector``; the scenario must have a servicer)."""
    config = scenario.servicer
    q = rotations.quaternion_from_rotation_vector(np.asarray(config.initial_rotation_vector, float))
    return np.concatenate([np.asarray(config.initial_position, dtype=float), q])


def planner_task(scenario: Scenario) -> online_placement.AuthorityTask:
    """The online placement's authority model (``servicer.planner``): the mounted sources, the
    controller's sphere (the estimator's initial radius and conductivity) and its one-source model
    (its Table 1 set; the dipole-order model for ``physics_fit``)."""
    ctl, est, src = scenario.controller, scenario.estimator, scenario.sources
    model = {"physics_fit": "dipole_order"}.get(ctl.coefficients, ctl.coefficients)
    return online_placement.AuthorityTask(
        mounts=np.asarray(source_layout(scenario).positions, dtype=float),
        radius=float(est.initial_radius),
        conductivity=float(est.initial_conductivity),
        max_dipole=float(src.max_dipole),
        frequency_hz=float(src.frequency_hz),
        model=model,
        torque=bool(scenario.servicer.planner.torque),
    )


def planner_bounds(scenario: Scenario) -> online_placement.PoseBounds:
    """The online placement's limits (``servicer.planner``)."""
    plan = scenario.servicer.planner
    return online_placement.PoseBounds(
        plan.step_m, plan.step_rad, plan.min_standoff_m, plan.max_standoff_m
    )


def initial_angular_velocity(scenario: Scenario) -> np.ndarray:
    """World-frame angular velocity at t = 0 (rad/s): a tumbling start (!Regulate only)."""
    traj = scenario.trajectory
    if isinstance(traj, schema.Regulate):
        return np.asarray(traj.initial_angular_velocity, dtype=float)
    return np.zeros(3)


def camera_sensor(scenario: Scenario) -> schema.ArucoCamera:
    """The scenario's ``!ArucoCamera``, or the default one when it senses with ``!NoisyPose``.

    The rig, the rig emulator and a video replay always look through a camera; a ``!NoisyPose``
    scenario does not describe one, so they use the default (docs: Choices).
    """
    sensor = scenario.sensing.sensor
    return sensor if isinstance(sensor, schema.ArucoCamera) else schema.ArucoCamera()


def with_camera(scenario: Scenario) -> Scenario:
    """The scenario, its sensor ``camera_sensor(scenario)`` (for a simulation asked to render
    frames although it senses with ``!NoisyPose``, as the rig emulator)."""
    if isinstance(scenario.sensing.sensor, schema.ArucoCamera):
        return scenario
    sensing = dataclasses.replace(scenario.sensing, sensor=camera_sensor(scenario))
    return dataclasses.replace(scenario, sensing=sensing)


def pinhole_camera(scenario: Scenario):
    """The tank camera (``vision.PinholeCamera``): ``height_m`` above the centre, looking down."""
    from eddy_drake.sensing import vision  # OpenCV only when a camera is asked for

    sensor = camera_sensor(scenario)
    intrinsics = sensor.intrinsics
    return vision.PinholeCamera(
        width=intrinsics.width,
        height=intrinsics.height,
        fx=intrinsics.focal_x,
        fy=intrinsics.focal_y,
        cx=intrinsics.center_x,
        cy=intrinsics.center_y,
        world_p_camera=np.array([0.0, 0.0, sensor.height_m]),
        world_R_camera=vision.TOP_DOWN_ROTATION.copy(),
        distortion=np.asarray(intrinsics.distortion, dtype=float),
    )


def aruco_marker(scenario: Scenario):
    """The fiducial (``vision.ArucoMarker``) at the body origin, its face along body +z."""
    from eddy_drake.sensing import vision

    marker = camera_sensor(scenario).marker
    return vision.ArucoMarker(dictionary=marker.dictionary, marker_id=marker.id, side=marker.size_m)


def pd_gains(scenario: Scenario) -> PdGains:
    ctl = scenario.controller
    return PdGains(
        ctl.position_stiffness,
        ctl.position_damping,
        ctl.orientation_stiffness,
        ctl.orientation_damping,
    )


def controller_weights(scenario: Scenario) -> np.ndarray:
    ctl = scenario.controller
    return task_weights(
        ctl.policy,
        is_planar(scenario),
        ctl.force_weight,
        ctl.torque_weight,
        ctl.angular_acceleration_weight,
    )


def nominal_mass_diagonal(scenario: Scenario) -> np.ndarray:
    ctl = scenario.controller
    return np.repeat([ctl.nominal_mass, ctl.nominal_inertia], 3)


def identification_weights(scenario: Scenario) -> np.ndarray:
    """Q of Eq. 20: linear and angular accelerations; the tank observes x, y and yaw only."""
    est = scenario.estimator
    weights = np.repeat([1.0, est.angular_acceleration_weight], 3) / est.acceleration_scale**2
    return weights * PLANAR_MASK if is_planar(scenario) else weights
