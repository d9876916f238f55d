"""Scenario checks: the fields' ranges and physical nonsense.

Called from ``loading.load_scenario`` (``validate``: each block's range ``check``, then
``check_scenario``); the YAML text itself (syntax, duplicate keys, size, strict numbers) is
checked as it is read (``bounded_yaml``).  Every failure is a ``ScenarioError`` naming the field:

* every number in the scenario is finite (``.inf`` and ``.nan`` are YAML numbers; a range check
  with only a lower bound would let ``.inf`` through);
* durations and periods are finite and > 0, the log period no longer than the run (a log period
  of ``.inf`` logged one sample and reported 0.0 mm error);
* ``sources.failed``: indices of existing sources, each once, and at least one source working
  (unless ``controller_knows_failures: false``: the deliberate zero-field baseline of
  ``analysis/beyond/detumble.py``, where the controller commands sources that give no field);
* the object fits: in the tank, its bounding circle (spheres' offsets + radii) plus nothing else is
  inside the tank walls, and its centre stays within the walls' limit (``wall_limits``: the run
  stops there) at its initial pose and along the whole reference, so a path outside the tank is
  refused at load, not found at run time; it never encloses a field source, nor touches a
  source's housing (``sources.housing_radius``), at its initial pose or anywhere along the
  reference (the dipole model has no meaning for a source inside the conductor); closer than
  1.5 r to a source (the near field, the paper's §3 and §6) only the exact world is valid: the
  other truth models refuse it.  ``check_pose`` applies the same to one pose (the rig emulator's
  ``--offset`` start);
* ``controller.coefficients: exact`` has no identification model: the sphere estimator must be
  off; nor has ``controller.object_model: response`` (nor a discrete or motion-induced model), and
  its ``object_shape`` must be a conductor the FEM can model; ``controller.object_model: tensor``
  and ``estimator.model: tensor`` go together (the controller reads that estimator's response).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from eddy_drake.common.options import SuperposingTruthModel, choices
from eddy_drake.common.rotations import rotate
from eddy_drake.rig.lcm_url import check_lcm_url
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.schema import Scenario, ScenarioError, _check_simulator_config, _one_of

# Reference poses sampled for the enclosure check (the tasks' paths are straight segments and
# smooth turns between a few waypoints; 400 samples resolve them to well under a sphere radius).
_REFERENCE_SAMPLES = 400
#: A reference exactly at the walls' limit is allowed (a limit computed as 0.15 - 0.04 falls short
#: of 0.11 in the last bit).
_WALL_TOLERANCE_M = 1e-9
#: rho / r below which the Table 1 fits (and the dipole-order model) are not valid (the paper, §3).
NEAR_FIELD = 1.5


def _walk_numbers(value, path: str):
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            yield from _walk_numbers(getattr(value, f.name), f"{path}.{f.name}" if path else f.name)
    elif hasattr(type(value), "__fields__"):  # Drake's bound config structs (SimulatorConfig)
        for f in type(value).__fields__:
            yield from _walk_numbers(getattr(value, f.name), f"{path}.{f.name}" if path else f.name)
    elif isinstance(value, dict):
        for key, item in value.items():
            yield from _walk_numbers(item, f"{path}.{key}")
    elif isinstance(value, (list, tuple)):
        for index, item in enumerate(value):
            yield from _walk_numbers(item, f"{path}[{index}]")
    elif isinstance(value, float):
        yield path, value


def check_finite(scenario) -> None:
    """Every float field of the scenario (nested, in lists) is finite."""
    for path, value in _walk_numbers(scenario, ""):
        if not math.isfinite(value):
            raise ScenarioError(f"{path}: must be finite (got {value})")


def _positive_finite(where: str, value) -> float:
    if not (math.isfinite(value) and value > 0):
        raise ScenarioError(f"{where}: must be finite and > 0 (got {value!r})")
    return float(value)


def check_times(scenario) -> None:
    sim = scenario.simulation
    duration = _positive_finite("simulation.duration_s", sim.duration_s)
    log_period = _positive_finite("simulation.log_period_s", sim.log_period_s)
    if log_period > duration:
        raise ScenarioError(
            f"simulation.log_period_s: {log_period} s is longer than the run "
            f"(simulation.duration_s = {duration} s): nothing would be logged after t = 0"
        )
    _positive_finite("simulator_config.max_step_size", scenario.simulator_config.max_step_size)
    _positive_finite("controller.period_s", scenario.controller.period_s)
    _positive_finite("sensing.rate_hz", scenario.sensing.rate_hz)
    _positive_finite("sources.watchdog_timeout_s", scenario.sources.watchdog_timeout_s)


def check_sources(scenario) -> None:
    try:
        count = scenario_build.source_layout(scenario).count
    except ValueError as error:
        raise ScenarioError(f"sources: {error}") from None
    try:
        scenario_build.omnimagnet_limits(scenario)
    except ValueError as error:  # e.g. max_dipole 0: the limits must be > 0
        raise ScenarioError(f"sources.{error}") from None
    failed = list(scenario.sources.failed)
    for k, index in enumerate(failed):
        if not 0 <= index < count:
            raise ScenarioError(
                f"sources.failed[{k}]: {index} is not a source (this layout has 0..{count - 1})"
            )
    if len(set(failed)) != len(failed):
        raise ScenarioError(f"sources.failed: a source is listed twice ({failed})")
    if len(set(failed)) >= count and scenario.sources.controller_knows_failures:
        raise ScenarioError(
            f"sources.failed: all {count} sources failed and the controller knows it: it has "
            "nothing to command (for an uncontrolled zero-field baseline set "
            "sources.controller_knows_failures: false)"
        )


def _object_spheres(scenario):
    """(offsets (k, 3) in the body frame, radii (k,)) of the object's conductive spheres."""
    try:
        body = scenario_build.rigid_object(scenario)
    except ValueError as error:
        raise ScenarioError(f"object: {error}") from None
    return body.offsets, np.array([s.radius for s in body.spheres])


def _reference_poses(scenario) -> tuple[np.ndarray, np.ndarray]:
    """(poses (n, 7), their times (n,)): the initial pose (at the trajectory's start), the
    reference's waypoints and ``_REFERENCE_SAMPLES`` samples between them."""
    try:
        initial = scenario_build.initial_pose(scenario)
        trajectory = scenario_build.reference_trajectory(scenario)
    except ValueError as error:
        raise ScenarioError(f"trajectory: {error}") from None
    samples = np.linspace(trajectory.start_time, trajectory.end_time, _REFERENCE_SAMPLES)
    times = np.concatenate([[trajectory.start_time], np.asarray(trajectory.times, float), samples])
    times = np.clip(times, trajectory.start_time, trajectory.end_time)
    poses = [initial] + [trajectory.evaluate(t)[:7] for t in times[1:]]
    return np.array(poses), times


def wall_limits(scenario) -> np.ndarray:
    """(x, y) bounds of a tank object's centre: the walls less the raft's radius (the run stops at
    a wall beyond them: ``diagrams.simulation.wall_violation``)."""
    tank = scenario.tank
    return np.array([tank.half_width_x, tank.half_width_y]) - tank.object_clearance


def _check_walls(scenario, positions: np.ndarray, describe) -> None:
    """Planar: every position (n, 3) within ``wall_limits``; ``describe(k)`` names position k."""
    limits = wall_limits(scenario)
    if np.any(limits <= 0.0):
        raise ScenarioError(
            f"tank.object_clearance: {scenario.tank.object_clearance} m leaves the raft no room "
            f"in the tank (tank.half_width_x/y = {scenario.tank.half_width_x}, "
            f"{scenario.tank.half_width_y} m)"
        )
    excess = np.abs(positions[:, :2]) - limits
    if np.max(excess) > _WALL_TOLERANCE_M:
        at, axis = np.unravel_index(np.argmax(excess), excess.shape)
        raise ScenarioError(
            f"{describe(at)} puts the raft's centre at {'xy'[axis]} = "
            f"{positions[at, axis]:+.4g} m, beyond the walls' limit +-{limits[axis]:.4g} m "
            "(tank.half_width_x/y - tank.object_clearance)"
        )


def check_geometry(scenario) -> None:
    """The object fits in the tank, stays inside its walls and never encloses a field source."""
    poses, times = _reference_poses(scenario)

    def describe(k):
        if k == 0:
            return "trajectory: the initial pose"
        return f"trajectory: the reference at t = {times[k]:.4g} s"

    _check_poses(scenario, poses, describe)


def check_pose(scenario, pose, where: str) -> None:
    """The object at ``pose`` (x, y, z, quaternion) fits where the scenario's checks require:
    inside the tank's walls (planar), clear of every source; ScenarioError naming ``where``."""
    pose = np.asarray(pose, dtype=float).reshape(1, 7)
    if not np.all(np.isfinite(pose)):
        raise ScenarioError(f"{where}: the pose must be finite (got {pose[0].tolist()})")
    _check_poses(scenario, pose, lambda k: f"{where}: the pose {np.round(pose[0, :3], 4).tolist()}")


def _check_poses(scenario, poses: np.ndarray, describe) -> None:
    offsets, radii = _object_spheres(scenario)
    extent = float(np.max(np.linalg.norm(offsets, axis=1) + radii))
    if scenario_build.is_planar(scenario):
        tank = scenario.tank
        half_width = min(tank.half_width_x, tank.half_width_y)
        if extent >= half_width:
            raise ScenarioError(
                f"object: {extent:.3g} m from its centre to its far edge does not fit in the tank "
                f"(tank.half_width_x/y = {tank.half_width_x}, {tank.half_width_y} m)"
            )
        _check_walls(scenario, poses[:, :3], describe)
    positions = scenario_build.source_layout(scenario).positions
    # (poses, spheres, 3) centres, then (poses, spheres, sources) gaps between surface and source.
    centres = poses[:, None, :3] + rotate(poses[:, None, 3:7], offsets[None, :, :])
    gaps = np.linalg.norm(centres[:, :, None, :] - positions[None, None], axis=3)
    centre_distances = gaps.copy()
    gaps -= radii[None, :, None]
    housing = float(scenario.sources.housing_radius)
    if housing > 0.0 and np.min(gaps) <= housing:
        at, sphere, source = np.unravel_index(np.argmin(gaps), gaps.shape)
        raise ScenarioError(
            f"object: its sphere {sphere} (radius {radii[sphere]:.3g} m) touches the housing of "
            f"source {source} (sources.housing_radius = {housing:.3g} m; surface gap "
            f"{gaps[at, sphere, source]:.3g} m) with the object at "
            f"{np.round(poses[at, :3], 4).tolist()}"
        )
    if np.min(gaps) <= 0.0:
        at, sphere, source = np.unravel_index(np.argmin(gaps), gaps.shape)
        raise ScenarioError(
            f"object: its sphere {sphere} (radius {radii[sphere]:.3g} m) encloses field "
            f"source {source} at {np.round(positions[source], 4).tolist()} with the object at "
            f"{np.round(poses[at, :3], 4).tolist()} (sources.positions / object size)"
        )
    ratios = centre_distances / radii[None, :, None]
    if scenario.object.truth_model != "exact" and np.min(ratios) < NEAR_FIELD:
        at, sphere, source = np.unravel_index(np.argmin(ratios), ratios.shape)
        raise ScenarioError(
            f"object.truth_model: {scenario.object.truth_model!r} is not valid closer than "
            f"{NEAR_FIELD} r to a source (the near field; sphere {sphere} comes to "
            f"{ratios[at, sphere, source]:.3g} r of source {source}); use truth_model: exact"
        )


def check_controller(scenario) -> None:
    ctl, est = scenario.controller, scenario.estimator
    if ctl.coefficients == "exact" and est.enabled and est.model == "sphere":
        raise ScenarioError(
            "controller.coefficients: 'exact' has no identification model (the estimator fits "
            "Eq. 1's Table 1 form); set estimator.enabled: false or use 'fea' / 'experiment'"
        )
    if (ctl.object_model == "tensor") != (est.model == "tensor"):
        raise ScenarioError(
            f"controller.object_model: {ctl.object_model!r} with estimator.model {est.model!r}: "
            "the tensor controller reads the tensor estimator's response (set both to tensor)"
        )
    if ctl.object_model == "tensor":
        _check_tensor_controller(scenario)
        return
    if ctl.object_model != "response":
        if ctl.object_shape is not None:
            raise ScenarioError(
                "controller.object_shape: only object_model 'response' models a shape (the "
                "sphere model's is the estimated r, sigma); remove it or set object_model: response"
            )
        return
    for name, wrong, why in (
        ("estimator.enabled", scenario.estimator.enabled, "the known shape needs no r, sigma"),
        ("controller.model", ctl.model == "discrete", "the discrete baseline is Eq. 1's"),
        ("controller.motion_induced", ctl.motion_induced, "the FEM response is of a body at rest"),
    ):
        if wrong:
            raise ScenarioError(f"{name}: not with controller.object_model 'response' ({why})")
    scenario_build.controller_conductor(scenario)  # a shape the FEM can model, named if not


def _check_tensor_controller(scenario) -> None:
    """``controller.object_model: tensor``: the identified response replaces the sphere's model."""
    ctl = scenario.controller
    for name, wrong, why in (
        ("controller.object_shape", ctl.object_shape is not None, "the tensor is identified"),
        ("controller.model", ctl.model == "discrete", "the discrete baseline is Eq. 1's"),
        ("controller.motion_induced", ctl.motion_induced, "the tensor is of a body at rest"),
    ):
        if wrong:
            raise ScenarioError(f"{name}: not with controller.object_model 'tensor' ({why})")
    if scenario.estimator.seed == "shape":
        scenario_build.estimator_conductor(scenario)  # a shape the FEM can model, named if not


def check_scenario(scenario) -> None:
    """All checks of this module on a range-checked scenario (see the module docstring)."""
    check_finite(scenario)
    check_times(scenario)
    check_sources(scenario)
    check_geometry(scenario)
    check_controller(scenario)


def validate(scenario: Scenario) -> Scenario:
    """Range checks with messages that name the field; returns the scenario."""
    _one_of("dof", scenario.dof, {3, 6})
    scenario.object.check("object")
    scenario.sources.check("sources")
    if scenario.servicer is not None:
        scenario.servicer.check("servicer", scenario.dof)
    scenario.tank.check("tank")
    scenario.sensing.check("sensing")
    scenario.controller.check("controller")
    if (
        scenario.controller.actuation == "superposition"
        and scenario.object.truth_model not in choices(SuperposingTruthModel)
    ):
        raise ScenarioError(
            f"controller.actuation: superposition needs a world in which the sources' fields "
            f"superpose (object.truth_model exact or physics), got "
            f"object.truth_model {scenario.object.truth_model!r}"
        )
    scenario.estimator.check("estimator")
    scenario.trajectory.check("trajectory", scenario.dof)
    scenario.simulation.check("simulation")
    _check_simulator_config(scenario.simulator_config, "simulator_config")
    if "default" not in scenario.lcm_buses:
        raise ScenarioError("lcm_buses: needs the 'default' bus (the rig's)")
    for bus, params in scenario.lcm_buses.items():
        if params.lcm_url:  # "": LCM_DEFAULT_URL, checked where the bus is opened
            try:
                check_lcm_url(params.lcm_url)
            except ValueError as error:
                raise ScenarioError(f"lcm_buses.{bus}.lcm_url: {error}") from None
    check_scenario(scenario)  # physical nonsense
    return scenario
