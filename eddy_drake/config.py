"""Typed scenario configuration, loaded with ``pydrake.common.yaml.yaml_load_typed``.

One ``Scenario`` dataclass holds a block per concern (object, sources, tank, sensing, controller,
estimator, trajectory, simulation).  Scenario files live in ``diagrams/scenarios/*.yaml``; a
``--scenario-text`` override is merged on top, as in Drake's ``hardware_sim.py``.

Loading first walks the raw YAML against the schema so that a bad field is reported with its full
path and the allowed values ("controller.policy: must be one of [...]"), then ``validate`` checks
ranges.  Every default below is a choice where the paper is silent; the shipped YAML files repeat
them with comments.
"""

import dataclasses
import typing
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.common.yaml import yaml_load, yaml_load_typed

from eddy_drake.object_library import LIBRARY_NAMES, UNCALIBRATED_SUFFIX
from eddy_drake.object_wrench import TRUTH_MODELS, exact_unavailable_reason, fem_only_reason
from eddy_drake.objects import MATERIALS
from eddy_drake.shapes import IRON_INSERT_NAMES
from eddy_drake.wrench_model import TABLE_1


@dataclass
class SphereConfig:
    """One conductive sphere of a composite object, at ``offset`` in the body frame."""

    radius: float = 0.01
    material: str = "copper"
    offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class ObjectConfig:
    """The manipulated object (the simulator's truth)."""

    kind: str = "sphere"  # sphere | cuboid | composite | library
    # library: one of object_library.LIBRARY_NAMES (the §5.7 objects), optionally + "_uncalibrated"
    name: str = ""
    material: str = "copper"
    radius: float = 0.02  # sphere
    size: list[float] = field(default_factory=lambda: [0.03, 0.03, 0.03])  # cuboid, m
    spheres_per_side: int = 2  # cuboid: lattice of isolated spheres standing in for the solid
    spheres: list[SphereConfig] = field(default_factory=list)  # composite
    in_raft: bool = True  # tank only: the raft's mass (§5.1) is added to the body
    # exact (multipole solution of each sphere) | physics (its dipole order) | fea | experiment
    # (Table 1): what the simulated world obeys; library objects need one of the last three.
    truth_model: str = "exact"


@dataclass
class SourcesConfig:
    layout: str = "tank"  # tank | equidistant | custom
    count: int = 4  # equidistant: 2..6
    distance: float = 0.10  # equidistant: m from the workspace centre
    half_spacing: float = 0.10  # tank: sources at (+-h, +-h, depth)
    depth: float = -0.08  # tank: m below the water surface z = 0
    positions: list[list[float]] = field(default_factory=list)  # custom
    max_dipole: float = 40.0  # A m^2, the paper's m_max
    frequency_hz: float = 15.0  # the paper's fixed rotation frequency
    watchdog_timeout_s: float = 0.5  # driver zeroes the dipole without a fresh valid command
    failed: list[int] = field(default_factory=list)  # faults: these sources produce no field
    controller_knows_failures: bool = True  # the controller's `active` mask excludes them


@dataclass
class TankConfig:
    """The 3-DOF water tank (§5.1); its geometry is not in the paper."""

    half_width_x: float = 0.15  # m; walls at x = +-half_width_x
    half_width_y: float = 0.15
    object_clearance: float = 0.04  # m; the raft's radius: touching a wall at this distance
    drag: bool = True  # Eq. 24 with the paper's coefficients


@dataclass
class SensingConfig:
    kind: str = "noisy_pose"  # noisy_pose | aruco_camera
    rate_hz: float = 10.0  # pose measurements per second (the tracker runs at the same rate)
    position_noise_m: float = 0.0005
    orientation_noise_rad: float = 0.005
    dropout_probability: float = 0.02
    camera_height_m: float = 0.5  # aruco_camera: above the water surface, looking down
    focal_length_px: float = 600.0
    image_noise_std: float = 2.0  # grey levels
    # What the tracker assumes of the camera pipeline's pose noise (it sets the spline smoothing);
    # bench_vision measures ~0.07 mm and ~0.01 deg for a rendered marker, a real lens does worse.
    camera_position_noise_m: float = 2e-4
    camera_orientation_noise_rad: float = 2e-3
    marker_size_m: float = 0.05
    tracker_window_s: float = (
        20.0  # smoothing-spline window: ~0.1 mm/s velocity noise at 1 mm, 10 Hz
    )
    stale_timeout_s: float = 1.0  # no valid pose for this long: NaN estimate -> zero field
    # Faults: a camera dropout burst, [start, start + duration) s with this dropout probability
    # (noisy_pose only; duration 0: none).
    dropout_burst_start_s: float = 0.0
    dropout_burst_duration_s: float = 0.0
    dropout_burst_probability: float = 1.0
    tracker_method: str = "spline"  # spline (FITPACK, the paper's) | quadratic | spline_per_coordinate | finite_difference


@dataclass
class ControllerConfig:
    policy: str = "inverse_dynamics"  # wrench (Eq. 17) | inverse_dynamics (Eq. 18)
    model: str = "continuous"  # continuous (Eqs. 2-16) | discrete (Pham et al. 2021)
    coefficients: str = "experiment"  # the controller's Table 1 set (the truth defaults to "exact")
    period_s: float = 0.5  # control period; the PD's bandwidth is 0.016 Hz, 2 Hz is ample
    # PD on pose error.  inverse_dynamics: accelerations (1/s^2, 1/s); wrench: the same gains times
    # the nominal mass matrix below (N/m, N s/m), since Eq. 17 needs a wrench.
    position_stiffness: float = 0.01
    position_damping: float = 0.2
    orientation_stiffness: float = 0.01
    orientation_damping: float = 0.2
    nominal_mass: float = 0.45  # kg, wrench policy only: raft + sphere, §5.1 / DESIGN.md
    nominal_inertia: float = 7.2e-4  # kg m^2, wrench policy only
    force_weight: float = 1.0  # Q for forces (wrench) or linear accelerations (inverse dynamics)
    torque_weight: float = 100.0  # wrench policy: (1/0.1 m)^2 makes 1e-5 N m weigh like 1e-4 N
    angular_acceleration_weight: float = 1e-3  # inverse dynamics: (0.03 m)^2
    compensate_drag: bool = False  # feed forward the known drag (tank only); the paper does not
    # track: PD on the full pose (the paper's tasks).  detumble (§6): PD on position only, and the
    # angular part of the PD law is -orientation_damping * omega (no orientation target).
    orientation_mode: str = "track"


@dataclass
class EstimatorConfig:
    enabled: bool = False  # False: fixed parameters (the known-object baselines)
    initial_radius: float = 0.02
    initial_conductivity: float = 5.8e7
    density: float = 8940.0  # fixed, the paper uses copper's even for aluminium
    batch_size: int = 25
    method: str = "momentum"  # momentum | gradient
    use_prior: bool = True
    # Eq. 25's weight in the scaled variables (r, sigma * 1e-9) against Eq. 20 in acceleration_scale
    # units; 1e4 is a prior "std" of 0.01 (1 cm, 1e7 S/m), firm because the tracker's errors are
    # correlated over its window (analysis/fig9_adaptive_spheres.py measured 1e-5 ... 1e4).
    prior_weight: float = 1e4
    prior_radius: float = 0.0505  # Eq. 25's lambda_p: the middle of r in [0.001, 0.1] m
    prior_conductivity: float = 4.1e7  # the middle of sigma in [2e6, 8e7] S/m
    angular_acceleration_weight: float = 1e-3  # Q of Eq. 20 on angular vs linear accelerations
    # Eq. 20's residuals are divided by this (m/s^2), so the loss counts squared "noise units" and
    # the prior weight has a meaning independent of the task's scale (the paper gives no Q).
    acceleration_scale: float = 1e-4
    # Control periods per acceleration sample (1 = Eq. 20 as written).
    acceleration_horizon: int = 10
    start_time_s: float = 20.0  # no parameter step before the tracker's window has filled
    momentum: float = 0.5  # Qian 1999; 0.9 overshoots along the (r, sigma) ridge in 6-DOF
    initial_step: float = 0.002  # cap on the first trial step: 2 mm in r, 2e6 S/m in sigma


@dataclass
class TrajectoryConfig:
    kind: str = "square"  # square | block_u | regulate
    half_size: float = 0.05  # square: m
    duration_s: float = 2400.0  # square / block_u: the whole task; regulate: the move
    scale: float = 0.05  # block_u: m
    initial_position: list[float] = field(default_factory=lambda: [0.03, -0.02, 0.02])  # regulate
    initial_rotation_vector: list[float] = field(default_factory=lambda: [0.3, -0.2, 0.4])
    # §5.8's slower task: every segment's time multiplied by time_scale; skip_approach drops the
    # first segment (square: centre -> first corner; block_u: centre -> first serif), so the task
    # starts there.  square / block_u only.
    time_scale: float = 1.0
    skip_approach: bool = False
    # regulate (6-DOF): world-frame angular velocity at t = 0, rad/s (a tumbling object; 0: at rest)
    initial_angular_velocity: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class SimulationConfig:
    duration_s: float = 2400.0
    seed: int = 0
    integrator: str = "runge_kutta3"
    accuracy: float = 1e-4
    max_step_s: float = 0.25
    log_period_s: float = 1.0
    # The world's wrench sampled and held at this period, 1 ms after each control tick (0: evaluated
    # at every integrator step).  Error ~7 |dx| / rho per period: < 0.4 % in the tank at 0.25 s.
    wrench_update_period_s: float = 0.25


@dataclass
class Scenario:
    name: str = "square_copper_tank"
    dof: int = 3  # 3: planar tank (x, y, yaw); 6: microgravity
    object: ObjectConfig = field(default_factory=ObjectConfig)
    sources: SourcesConfig = field(default_factory=SourcesConfig)
    tank: TankConfig = field(default_factory=TankConfig)
    sensing: SensingConfig = field(default_factory=SensingConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)


SCENARIO_DIR = Path(__file__).resolve().parent.parent / "diagrams" / "scenarios"
DEFAULT_SCENARIO = "square_copper_tank"


class ScenarioError(ValueError):
    """A scenario that cannot be loaded or is out of range; the message names the field."""


def _check_against_schema(schema, data, path: str) -> None:
    """Names unknown fields and wrongly typed values with their full dotted path."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{path or 'scenario'}: expected a mapping, got {data!r}")
    hints = typing.get_type_hints(schema)
    known = {f.name for f in dataclasses.fields(schema)}
    for key, value in data.items():
        where = f"{path}.{key}" if path else key
        if key not in known:
            raise ScenarioError(f"{where}: unknown field (known: {sorted(known)})")
        _check_value(hints[key], value, where)


def _check_value(hint, value, where: str) -> None:
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        _check_against_schema(hint, value, where)
    elif origin is list:
        if not isinstance(value, list):
            raise ScenarioError(f"{where}: expected a list, got {value!r}")
        (item_hint,) = typing.get_args(hint)
        for index, item in enumerate(value):
            _check_value(item_hint, item, f"{where}[{index}]")
    elif hint is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: expected true or false, got {value!r}")
    elif hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: expected an integer, got {value!r}")
    elif hint is float:
        if isinstance(value, str):
            # YAML 1.1 reads "5.8e7" (no sign in the exponent) as text; Drake's loader accepts it.
            try:
                float(value)
            except ValueError:
                raise ScenarioError(f"{where}: expected a number, got {value!r}") from None
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{where}: expected a number, got {value!r}")
    elif hint is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: expected text, got {value!r}")


def _one_of(where: str, value, allowed) -> None:
    if value not in allowed:
        raise ScenarioError(f"{where}: must be one of {sorted(allowed)} (got {value!r})")


def _positive(where: str, value) -> None:
    if not value > 0:
        raise ScenarioError(f"{where}: must be > 0 (got {value!r})")


def _in_range(where: str, value, low, high) -> None:
    if not (low <= value <= high):
        raise ScenarioError(f"{where}: must be in [{low}, {high}] (got {value!r})")


def validate(scenario: Scenario) -> Scenario:
    """Range checks with messages that name the field; returns the scenario."""
    _one_of("dof", scenario.dof, {3, 6})
    obj = scenario.object
    _one_of("object.kind", obj.kind, {"sphere", "cuboid", "composite", "library"})
    if obj.kind == "library":
        library = set(LIBRARY_NAMES) | {n + UNCALIBRATED_SUFFIX for n in LIBRARY_NAMES}
        library |= set(IRON_INSERT_NAMES)
        _one_of("object.name", obj.name.replace("aluminium", "aluminum"), library)
    _one_of("object.material", obj.material, set(MATERIALS) | {"aluminium"})
    _one_of("object.truth_model", obj.truth_model, set(TRUTH_MODELS))
    if obj.truth_model == "exact" and obj.kind == "library":
        reason = exact_unavailable_reason(obj.name)
        if reason is not None:
            raise ScenarioError(f"object.truth_model: {reason}")
    if obj.kind == "library":
        reason = fem_only_reason(obj.name, obj.truth_model)
        if reason is not None:
            raise ScenarioError(f"object.truth_model: {reason}")
    _in_range("object.radius", obj.radius, 1e-4, 0.5)
    if len(obj.size) != 3:
        raise ScenarioError(f"object.size: expected 3 lengths, got {obj.size!r}")
    for k, length in enumerate(obj.size):
        _positive(f"object.size[{k}]", length)
    _in_range("object.spheres_per_side", obj.spheres_per_side, 1, 6)
    if obj.kind == "composite" and not obj.spheres:
        raise ScenarioError("object.spheres: a composite object needs at least one sphere")
    for k, sphere in enumerate(obj.spheres):
        _in_range(f"object.spheres[{k}].radius", sphere.radius, 1e-4, 0.5)
        _one_of(f"object.spheres[{k}].material", sphere.material, set(MATERIALS) | {"aluminium"})
        if len(sphere.offset) != 3:
            raise ScenarioError(f"object.spheres[{k}].offset: expected 3 numbers")
    src = scenario.sources
    _one_of("sources.layout", src.layout, {"tank", "equidistant", "custom"})
    if src.layout == "equidistant":
        _in_range("sources.count", src.count, 2, 6)
    if src.layout == "custom":
        if not src.positions or any(len(p) != 3 for p in src.positions):
            raise ScenarioError("sources.positions: a custom layout needs a list of [x, y, z]")
    _positive("sources.distance", src.distance)
    _positive("sources.half_spacing", src.half_spacing)
    _in_range("sources.max_dipole", src.max_dipole, 0.0, 1e4)
    _in_range("sources.frequency_hz", src.frequency_hz, 0.1, 1000.0)
    _positive("sources.watchdog_timeout_s", src.watchdog_timeout_s)
    tank = scenario.tank
    _positive("tank.half_width_x", tank.half_width_x)
    _positive("tank.half_width_y", tank.half_width_y)
    _in_range("tank.object_clearance", tank.object_clearance, 0.0, 1.0)
    sensing = scenario.sensing
    _one_of("sensing.kind", sensing.kind, {"noisy_pose", "aruco_camera"})
    _in_range("sensing.rate_hz", sensing.rate_hz, 0.1, 1000.0)
    _in_range("sensing.dropout_probability", sensing.dropout_probability, 0.0, 0.99)
    _in_range("sensing.position_noise_m", sensing.position_noise_m, 0.0, 1.0)
    _in_range("sensing.orientation_noise_rad", sensing.orientation_noise_rad, 0.0, 1.0)
    _in_range("sensing.tracker_window_s", sensing.tracker_window_s, 0.1, 600.0)
    _in_range("sensing.stale_timeout_s", sensing.stale_timeout_s, 1e-3, 1e3)
    _in_range("sensing.dropout_burst_start_s", sensing.dropout_burst_start_s, 0.0, 1e7)
    _in_range("sensing.dropout_burst_duration_s", sensing.dropout_burst_duration_s, 0.0, 1e7)
    _in_range("sensing.dropout_burst_probability", sensing.dropout_burst_probability, 0.0, 1.0)
    if sensing.dropout_burst_duration_s > 0.0 and sensing.kind != "noisy_pose":
        raise ScenarioError("sensing.dropout_burst_duration_s: a burst needs kind: noisy_pose")
    _one_of(
        "sensing.tracker_method",
        sensing.tracker_method,
        {"spline", "quadratic", "spline_per_coordinate", "finite_difference"},
    )
    _positive("sensing.camera_height_m", sensing.camera_height_m)
    _positive("sensing.focal_length_px", sensing.focal_length_px)
    _positive("sensing.marker_size_m", sensing.marker_size_m)
    _in_range("sensing.camera_position_noise_m", sensing.camera_position_noise_m, 1e-6, 1.0)
    _in_range(
        "sensing.camera_orientation_noise_rad", sensing.camera_orientation_noise_rad, 1e-6, 1.0
    )
    ctl = scenario.controller
    _one_of("controller.policy", ctl.policy, {"wrench", "inverse_dynamics"})
    _one_of("controller.model", ctl.model, {"continuous", "discrete"})
    _one_of("controller.coefficients", ctl.coefficients, set(TABLE_1))
    _one_of("controller.orientation_mode", ctl.orientation_mode, {"track", "detumble"})
    _in_range("controller.period_s", ctl.period_s, 1e-3, 10.0)
    for name in (
        "position_stiffness",
        "position_damping",
        "orientation_stiffness",
        "orientation_damping",
        "force_weight",
        "torque_weight",
        "angular_acceleration_weight",
    ):
        _in_range(f"controller.{name}", getattr(ctl, name), 0.0, 1e9)
    _positive("controller.nominal_mass", ctl.nominal_mass)
    _positive("controller.nominal_inertia", ctl.nominal_inertia)
    est = scenario.estimator
    _in_range("estimator.initial_radius", est.initial_radius, 0.001, 0.1)
    _in_range("estimator.initial_conductivity", est.initial_conductivity, 2e6, 8e7)
    _positive("estimator.density", est.density)
    _in_range("estimator.batch_size", est.batch_size, 2, 10000)
    _one_of("estimator.method", est.method, {"momentum", "gradient"})
    _in_range("estimator.momentum", est.momentum, 0.0, 0.999)
    _in_range("estimator.prior_weight", est.prior_weight, 0.0, 1e9)
    _positive("estimator.initial_step", est.initial_step)
    _in_range("estimator.prior_radius", est.prior_radius, 0.001, 0.1)
    _in_range("estimator.prior_conductivity", est.prior_conductivity, 2e6, 8e7)
    _in_range("estimator.angular_acceleration_weight", est.angular_acceleration_weight, 0.0, 1e9)
    _in_range("estimator.acceleration_scale", est.acceleration_scale, 1e-12, 1e3)
    _in_range("estimator.acceleration_horizon", est.acceleration_horizon, 1, 1000)
    _in_range("estimator.start_time_s", est.start_time_s, 0.0, 1e6)
    traj = scenario.trajectory
    _one_of("trajectory.kind", traj.kind, {"square", "block_u", "regulate"})
    _positive("trajectory.half_size", traj.half_size)
    if traj.kind == "regulate":  # 0: a pure setpoint (the goal pose from t = 0)
        _in_range("trajectory.duration_s", traj.duration_s, 0.0, 1e9)
    else:
        _positive("trajectory.duration_s", traj.duration_s)
    _positive("trajectory.scale", traj.scale)
    _in_range("trajectory.time_scale", traj.time_scale, 1e-3, 1e3)
    if traj.kind == "regulate" and (traj.time_scale != 1.0 or traj.skip_approach):
        raise ScenarioError("trajectory.time_scale/skip_approach: square and block_u only")
    if len(traj.initial_position) != 3 or len(traj.initial_rotation_vector) != 3:
        raise ScenarioError("trajectory.initial_position/initial_rotation_vector: 3 numbers each")
    if len(traj.initial_angular_velocity) != 3:
        raise ScenarioError("trajectory.initial_angular_velocity: expected 3 numbers (rad/s)")
    if scenario.dof == 3 and any(w != 0.0 for w in traj.initial_angular_velocity):
        raise ScenarioError("trajectory.initial_angular_velocity: a 6-DOF knob; use dof: 6")
    if scenario.dof == 3 and traj.kind == "regulate":
        raise ScenarioError("trajectory.kind: 'regulate' is the 6-DOF task; use dof: 6")
    sim = scenario.simulation
    _positive("simulation.duration_s", sim.duration_s)
    _one_of(
        "simulation.integrator",
        sim.integrator,
        {"runge_kutta2", "runge_kutta3", "runge_kutta5", "radau3", "implicit_euler"},
    )
    _in_range("simulation.accuracy", sim.accuracy, 1e-12, 1.0)
    _positive("simulation.max_step_s", sim.max_step_s)
    _positive("simulation.log_period_s", sim.log_period_s)
    _in_range("simulation.wrench_update_period_s", sim.wrench_update_period_s, 0.0, 10.0)
    from eddy_drake import scenario_checks  # physical nonsense (issue 9); imports this module

    scenario_checks.check_scenario(scenario)
    return scenario


def scenario_path(name_or_path: str | Path) -> Path:
    """A scenario file: a path, or the name of one shipped in diagrams/scenarios."""
    path = Path(name_or_path)
    if path.is_dir():
        raise ScenarioError(f"scenario: {str(name_or_path)!r} is a directory, not a YAML file")
    if path.exists():
        return path
    shipped = SCENARIO_DIR / f"{Path(name_or_path).stem}.yaml"
    if shipped.exists():
        return shipped
    available = sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))
    raise ScenarioError(
        f"scenario: no file {name_or_path!r} and no shipped scenario of that name "
        f"(shipped: {available})"
    )


def load_scenario(
    filename: str | Path | None = None, *, scenario_text: str | None = None
) -> Scenario:
    """Loads a scenario file (default: the shipped default) with an optional YAML text override."""
    scenario = Scenario()
    sources = []
    if filename is not None or scenario_text is None:
        path = scenario_path(filename if filename is not None else DEFAULT_SCENARIO)
        try:
            sources.append((path.read_text(), str(path)))
        except (OSError, UnicodeDecodeError) as error:
            raise ScenarioError(f"scenario: cannot read {str(path)!r} ({error})") from None
    if scenario_text:
        sources.append((scenario_text, "--scenario-text"))
    for text, origin in sources:
        from eddy_drake import scenario_checks  # syntax and duplicate keys (issue 9)

        scenario_checks.check_yaml_text(text, origin)
        raw = yaml_load(data=text) if text.strip() else {}
        raw = raw or {}
        try:
            _check_against_schema(Scenario, raw, "")
        except ScenarioError as error:
            raise ScenarioError(f"{origin}: {error}") from None
        if raw:
            scenario = yaml_load_typed(schema=Scenario, data=text, defaults=scenario)
    try:
        return validate(scenario)
    except ScenarioError as error:
        raise ScenarioError(f"{sources[-1][1]}: {error}") from None
