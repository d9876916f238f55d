"""A run's logs and its summary: the tracking errors and settling of §5.2, saturation, source use.

``collect_logs`` reads the run's loggers onto one time grid; ``summarize`` turns them into the
numbers of ``summary.json`` (``metrics``: the tracking error of the truth against the reference, as
the paper reports it), with the package version so that a result can be reproduced.
"""

from __future__ import annotations

from importlib import metadata

import numpy as np

from eddy_drake.common import layouts
from eddy_drake.common.layouts import COMMAND_DIPOLE, COMMAND_SOURCE, COMMAND_VALID
from eddy_drake.runs import metrics
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.schema import Scenario


def package_version() -> str:
    try:
        return metadata.version("eddy_drake")
    except metadata.PackageNotFoundError:  # run from a source tree that was not pip-installed
        return "unknown"


def collect_logs(run) -> dict[str, np.ndarray]:
    """Logged signals as arrays: time (N,) and one (N, size) array per logger, on one time grid."""
    logs = {}
    times = None
    for name, logger in run.sim.loggers.items():
        log = logger.FindLog(run.context)
        data = log.data().T.copy()
        sample_times = log.sample_times().copy()
        if times is None:
            times = sample_times
        count = min(len(times), len(sample_times))
        times = times[:count]
        logs[name] = data
    logs = {name: data[: len(times)] for name, data in logs.items()}
    logs["time"] = times
    return logs


def summarize(scenario: Scenario, run, logs) -> dict:
    true_state = logs["true_state"]
    desired = logs["desired_state"]
    command = logs["command"]
    # Tracking error of the truth (not the estimate) against the reference, as the paper reports.
    tracking = metrics.tracking_summary(logs["time"], true_state, desired)
    valid = layouts.is_valid(command[:, COMMAND_VALID])
    dipoles = np.where(valid, command[:, COMMAND_DIPOLE], 0.0)
    superposed = "phasor_command" in logs  # controller.actuation: superposition
    if superposed:
        count = scenario_build.source_layout(scenario).count
        phasor_command = logs["phasor_command"]
        valid = layouts.is_valid(phasor_command[:, layouts.phasor_command_valid(count)])
        phasors = np.array([layouts.unpack_phasors(row) for row in phasor_command[:, : 6 * count]])
        # Each source's peak dipole over the cycle (superposition.phasor_drive's dipole peak).
        dipoles = np.sqrt(
            0.5 * (np.sum(np.abs(phasors) ** 2, axis=2) + np.abs(np.sum(phasors * phasors, axis=2)))
        )
        dipoles = np.where(valid[:, None], dipoles, 0.0)
    parameters = logs["object_parameters"][-1] if len(logs["time"]) else [np.nan, np.nan]
    solve_ms = run.sim.stack.controller.solve_times_ms()
    completed, failure_reason = bool(run.completed), run.failure_reason
    if completed and not np.any(valid):
        completed = False
        failure_reason = "the controller never produced a valid command"
    summary = {
        "scenario": scenario.name,
        "dof": scenario.dof,
        "eddy_drake_version": package_version(),
        "duration_s": float(run.end_time),
        "completed": completed,
        "failure_reason": failure_reason,
        "mean_position_error_m": float(tracking["mean_position_error"]),
        "max_position_error_m": float(tracking["max_position_error"]),
        "mean_orientation_error_rad": float(tracking["mean_orientation_error"]),
        "saturation_fraction": float(
            metrics.saturation_fraction(dipoles[valid], scenario.sources.max_dipole)
        )
        if np.any(valid)
        else 0.0,
        "final_parameters": {"radius": float(parameters[0]), "conductivity": float(parameters[1])},
        "wall_time_s": float(run.wall_time_s),
        "real_time_factor": float(run.end_time / max(run.wall_time_s, 1e-9)),
        "solve_ms_median": float(np.median(solve_ms)) if len(solve_ms) else None,
        "source_use_fraction": (
            [float(v) for v in np.mean(dipoles[valid] > 0.0, axis=0)]
            if superposed and np.any(valid)
            else _source_use(command, valid, scenario)
        ),
        "actuation": scenario.controller.actuation,
    }
    if scenario.servicer is not None and "servicer_state" in logs:
        summary["servicer"] = servicer_summary(scenario, logs, dipoles)
    return summary


#: |omega| reduced to this fraction of its start counts as detumbled (the detumble study's 90 %).
DETUMBLED_FRACTION = 0.1


def servicer_summary(scenario: Scenario, logs, dipoles) -> dict:
    """The mission's numbers with a servicer: both masses, time to detumble (first |omega| <=
    ``DETUMBLED_FRACTION`` of its start), the servicer's drift from its start (position, m, and
    attitude, rad), delta-V and propellant (with thrusters), and the coil energy
    E = R / alpha^2 int sum_sources m^2 dt (the cycle average of sum i^2 R of a rotating dipole of
    strength m = alpha i; the logged commands held between samples; None with superposed
    phasors)."""
    times, debris, servicer = logs["time"], logs["true_state"], logs["servicer_state"]
    spin = np.linalg.norm(debris[:, layouts.ANGULAR_VELOCITY], axis=1)
    below = np.flatnonzero(spin <= DETUMBLED_FRACTION * spin[0]) if len(spin) else []
    drift = np.linalg.norm(servicer[:, layouts.POSITION] - servicer[0, layouts.POSITION], axis=1)
    # The angle from the initial attitude: 2 acos |q_0 . q|.
    alignment = np.abs(servicer[:, layouts.QUATERNION] @ servicer[0, layouts.QUATERNION])
    tilt = 2.0 * np.arccos(np.clip(alignment, 0.0, 1.0))
    energy = None  # superposed phasors: not a rotating dipole per source (see the docstring)
    if np.ndim(dipoles) == 1 and len(times):
        limits = scenario_build.omnimagnet_limits(scenario)
        held = np.diff(times, append=times[-1])
        squared = np.asarray(dipoles, dtype=float) ** 2
        energy = limits.coil_resistance_ohm / limits.dipole_per_current**2 * float(squared @ held)
    result = {
        "servicer_mass_kg": float(scenario.servicer.mass),
        "debris_mass_kg": float(scenario_build.rigid_object(scenario).mass_matrix_diagonal[0]),
        "initial_spin_rad_s": float(spin[0]) if len(spin) else None,
        "final_spin_rad_s": float(spin[-1]) if len(spin) else None,
        "time_to_detumble_s": float(times[below[0]]) if len(below) else None,
        "max_servicer_drift_m": float(drift.max()) if len(drift) else 0.0,
        "final_servicer_drift_m": float(drift[-1]) if len(drift) else 0.0,
        "max_servicer_attitude_drift_rad": float(tilt.max()) if len(tilt) else 0.0,
        "coil_energy_j": energy,
    }
    if "delta_v" in logs:
        result["delta_v_m_s"] = float(logs["delta_v"][-1, 0]) if len(times) else 0.0
        result["propellant_kg"] = float(logs["propellant_used"][-1, 0]) if len(times) else 0.0
    return result


def _source_use(command, valid, scenario):
    count = scenario_build.source_layout(scenario).count
    if not np.any(valid):
        return [0.0] * count
    used = command[valid, COMMAND_SOURCE].astype(int)
    return [float(np.mean(used == k)) for k in range(count)]
