"""Source placement (the paper's §6) from a scenario: its problem, and the scenario with its sources
placed.

``problem_from_scenario`` reads the object, layout, limits, trajectory and controller of a scenario
into ``control.placement``'s ``PlacementProblem`` (the tank's plane mount or the 6-DOF shell, the
path sampled along its arc length, the wrench directions); ``placed_scenario`` and
``override_text`` give the optimised layout back as a scenario and as a ``--scenario-text``
override (``sources.layout: !CustomPositions``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from eddy_drake.common.options import Actuation
from eddy_drake.control import authority
from eddy_drake.control.placement import (
    DEFAULT_MIN_SEPARATION,
    DEFAULT_PATH_POINTS,
    MODEL_CHOICES,
    Mount,
    PlacementError,
    PlacementProblem,
    PlaneMount,
    ShellMount,
    cube_directions,
    path_points,
)
from eddy_drake.physics.objects import material
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.checks import validate
from eddy_drake.scenario.schema import CustomPositions, Sphere


def _turns(trajectory) -> bool:
    q = np.asarray(trajectory.quaternions, dtype=float)
    return bool(np.any(np.abs(np.abs(q @ q[0]) - 1.0) > 1e-9))


def _world_model(scenario) -> str:
    truth = scenario.object.truth_model
    return {"exact": "exact", "physics": "dipole_order"}.get(truth, truth)


def problem_from_scenario(
    scenario,
    *,
    count: int | None = None,
    margin: float = 0.0,
    depth: float | None = None,
    radii: tuple[float, float] | None = None,
    min_separation: float = DEFAULT_MIN_SEPARATION,
    path_count: int = DEFAULT_PATH_POINTS,
    torque: str = "auto",
    model: str = "world",
    actuation: Actuation | None = None,
) -> PlacementProblem:
    """The placement problem of a scenario (its object, layout, limits, trajectory, controller).

    Args:
        count: sources to place (default: the scenario's layout's count).
        margin: tank: the mount is the tank's footprint grown by ``margin`` m (negative: shrunk).
        depth: tank: the plane's z (default: the layout's depth, the mean z of its sources).
        radii: 6-DOF: (r_min, r_max) of the shell (default: the layout's distance from the
            centre, a sphere).
        min_separation: the smallest distance between two sources, m.
        path_count: path samples along the arc length.
        torque: "auto" (when the path turns the object), "yes" or "no".
        model: "world" (the scenario's truth model) or "controller" (its Table 1 set).
        actuation: default the controller's (``controller.actuation``, else one at a time).
    """
    shape = scenario.object.shape
    if not isinstance(shape, Sphere):
        raise PlacementError(
            f"object.shape: eddy-drake place handles a !Sphere (its authority does not depend on "
            f"its orientation); got !{type(shape).__name__}"
        )
    if shape.inner_radius > 0.0:
        raise PlacementError(
            "object.shape: eddy-drake place handles a solid !Sphere (no inner_radius)"
        )
    if torque not in ("auto", "yes", "no"):
        raise PlacementError(f"--torque: expected auto, yes or no, got {torque!r}")
    if model not in MODEL_CHOICES:
        raise PlacementError(f"--model: expected one of {MODEL_CHOICES}, got {model!r}")
    if not (np.isfinite(min_separation) and min_separation > 0):
        raise PlacementError(f"--min-separation: must be > 0 m (got {min_separation})")
    if int(path_count) < 2:
        raise PlacementError(f"--path-points: at least 2 (got {path_count})")
    layout = scenario_build.source_layout(scenario)
    count = layout.count if count is None else int(count)
    if count < 1:
        raise PlacementError(f"--count: at least one source (got {count})")
    if actuation is None:
        actuation = getattr(scenario.controller, "actuation", "one_at_a_time")
    one_source_model = (
        _world_model(scenario) if model == "world" else scenario.controller.coefficients
    )
    trajectory = scenario_build.reference_trajectory(scenario)
    path, arc = path_points(trajectory, path_count)
    needs_torque = {"auto": _turns(trajectory), "yes": True, "no": False}[torque]
    mat = material(shape.material)
    radius = float(shape.radius)
    clearance = 1.5 * radius  # the paper's far-field limit: rho > 1.5 r
    planar = scenario_build.is_planar(scenario)
    if planar and radii is not None:
        raise PlacementError(
            "--radii: a 6-DOF shell; the tank's mount is a plane (--margin, --depth)"
        )
    if not planar and (margin != 0.0 or depth is not None):
        flag = "--depth" if depth is not None else "--margin"
        raise PlacementError(f"{flag}: the tank's plane; the 6-DOF mount is a shell (--radii)")
    if planar:
        mount: Mount = _tank_mount(
            scenario.tank, layout, path, margin, depth, clearance, min_separation
        )
        forces = authority.planar_force_directions()
        torques = authority.torque_directions("tank") if needs_torque else np.zeros((0, 6))
    else:
        mount = _shell_mount(layout, path, radii, clearance, min_separation)
        forces = cube_directions()
        torques = authority.torque_directions("6dof") if needs_torque else np.zeros((0, 6))
    return PlacementProblem(
        path=path,
        force_directions=forces,
        torque_directions=torques,
        mount=mount,
        count=count,
        default_positions=np.asarray(layout.positions, dtype=float),
        radius=radius,
        conductivity=mat.conductivity,
        max_dipole=scenario.sources.max_dipole,
        frequency_hz=scenario.sources.frequency_hz,
        model=one_source_model,
        actuation=actuation,
        arc=arc,
        notes={
            "model_from": "object.truth_model" if model == "world" else "controller.coefficients",
            "torque": needs_torque,
        },
    )


def _tank_mount(tank, layout, path, margin, depth, clearance, min_separation) -> PlaneMount:
    """The tank's mount: its footprint grown by ``margin`` on the plane z = ``depth`` (default: the
    layout's mean z), which must lie more than ``clearance`` below the path."""
    if not np.isfinite(margin):
        raise PlacementError(f"--margin: must be a finite number of metres (got {margin})")
    half_x, half_y = tank.half_width_x + margin, tank.half_width_y + margin
    if half_x <= 0 or half_y <= 0:
        raise PlacementError(
            f"--margin: {margin} m leaves no footprint (tank.half_width_x "
            f"{tank.half_width_x}, tank.half_width_y {tank.half_width_y})"
        )
    plane = float(np.mean(layout.positions[:, 2])) if depth is None else float(depth)
    if not np.isfinite(plane):
        raise PlacementError(f"--depth: must be a finite z in m (got {depth})")
    gap = float(np.min(path[:, 2]) - plane)
    if gap <= clearance:
        raise PlacementError(
            f"--depth: the plane z = {plane} m must lie more than 1.5 r = {clearance:.3g} m "
            f"below the path (lowest path point z = {np.min(path[:, 2]):.3g} m)"
        )
    return PlaneMount(plane, half_x, half_y, min_separation=min_separation)


def _shell_mount(layout, path, radii, clearance, min_separation) -> ShellMount:
    """The 6-DOF mount: the shell ``radii`` (default: the layout's mean distance from the centre),
    whose inner radius must exceed the path's reach by more than ``clearance``."""
    distances = np.linalg.norm(layout.positions, axis=1)
    if radii is None:
        r_min = r_max = float(np.mean(distances))
    else:
        r_min, r_max = (float(r) for r in radii)
        if not (np.isfinite(r_min) and np.isfinite(r_max) and 0 < r_min <= r_max):
            raise PlacementError(f"--radii: need 0 < RMIN <= RMAX (got {r_min}, {r_max})")
    reach = float(np.linalg.norm(path, axis=1).max())
    if r_min - reach <= clearance:
        raise PlacementError(
            f"--radii: RMIN = {r_min} m must exceed the path's reach {reach:.3g} m from the "
            f"centre by more than 1.5 r = {clearance:.3g} m"
        )
    return ShellMount(r_min, r_max, min_separation=min_separation)


def override_text(positions, header: str = "") -> str:
    """The scenario override that places the sources (``sources.layout: !CustomPositions``)."""
    rows = ",\n".join(
        "      [" + ", ".join(f"{v:.9f}" for v in row) + "]" for row in np.asarray(positions)
    )
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    return "\n".join(
        lines + ["sources:", "  layout: !CustomPositions", "    positions: [", rows, "    ]", ""]
    )


def placed_scenario(scenario, positions):
    """The scenario with its sources at ``positions`` (a copy)."""
    layout = CustomPositions(positions=[[float(v) for v in row] for row in positions])
    sources = dataclasses.replace(scenario.sources, layout=layout)
    return validate(dataclasses.replace(scenario, sources=sources))
