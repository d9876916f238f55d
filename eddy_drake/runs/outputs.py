"""What a simulation run writes: ``summary.json``, ``log.npz``, ``scenario.yaml``, two plots.

No lost or fake data (issue 9):
* every file goes through ``eddy_drake.common.atomic_io`` (temporary file, fsync, rename): a reader sees
  the old file or the whole new one, never a torn write;
* ``clear_outputs`` removes a previous run's files before a run starts, and ``summary.json`` is
  written last: a folder without ``summary.json`` holds no result (the run was killed or failed),
  and a summary always sits beside the log, plots and scenario of the same run;
* ``scenario.yaml`` is the resolved scenario (every default filled in, every variant tagged:
  ``loading.dump_scenario``), and the summary names the package version, so a result can be
  reproduced;
* ``completed`` is true only if the run reached its duration without a failure *and* the
  controller produced at least one valid command (otherwise ``failure_reason`` says why); with
  ``controller.actuation: superposition`` the command is the phasor command, the saturation a
  source's peak dipole over the cycle at m_max, and the source use the share of commands in which
  each source is on;
* ``log.npz``: ``time`` and one (N, k) array per signal, each with its column names in
  ``<signal>__columns`` (a string array; no pickle needed to load).
"""

from __future__ import annotations

import contextlib
import math
from importlib import metadata
from pathlib import Path

import numpy as np

from eddy_drake.common import atomic_io, layouts, rotations
from eddy_drake.common.layouts import COMMAND_DIPOLE, COMMAND_SOURCE, COMMAND_VALID
from eddy_drake.runs import metrics
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import dump_scenario
from eddy_drake.scenario.schema import Scenario

OUTPUT_FILES = ("summary.json", "log.npz", "scenario.yaml", "trajectory.png", "errors.png")
COLUMNS_SUFFIX = "__columns"

_STATE_COLUMNS = ["x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "wx", "wy", "wz"]
_DESIRED_COLUMNS = ["x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "wx", "wy", "wz"] + [
    "ax",
    "ay",
    "az",
    "alpha_x",
    "alpha_y",
    "alpha_z",
]
SIGNAL_COLUMNS = {
    "true_state": _STATE_COLUMNS,
    "estimated_state": _STATE_COLUMNS,
    "desired_state": _DESIRED_COLUMNS,
    "command": ["source_index", "dipole_strength", "psi", "xi", "valid", "time"],
    "object_parameters": ["radius", "conductivity"],
    "reference_time": ["tau", "rate"],
    "object_density": ["density"],
    "information": [
        "smallest_eigenvalue",
        "largest_eigenvalue",
        "condition",
        "relative_std_radius",
        "relative_std_conductivity",
        "relative_std_density",
    ],
    "measured_pose": ["time", "valid", "x", "y", "z", "qw", "qx", "qy", "qz"],
}


def package_version() -> str:
    try:
        return metadata.version("eddy_drake")
    except metadata.PackageNotFoundError:  # run from a source tree that was not pip-installed
        return "unknown"


def column_names(name: str, width: int) -> list[str]:
    """The column names of logged signal ``name`` (``name_0 ...`` for one without a layout)."""
    names = SIGNAL_COLUMNS.get(name)
    if names is not None and len(names) == width:
        return list(names)
    return [f"{name}_{k}" for k in range(width)]


def clear_outputs(out_dir: str | Path) -> None:
    """Removes a previous run's result files from ``out_dir`` (before a new run starts)."""
    for name in OUTPUT_FILES:
        with contextlib.suppress(FileNotFoundError):
            (Path(out_dir) / name).unlink()


def _json_safe(value):
    """NaN and Inf as None (JSON has neither; atomic_write_json refuses them)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: _json_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(item) for item in value]
    return value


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
    valid = command[:, COMMAND_VALID] > 0.5
    dipoles = np.where(valid, command[:, COMMAND_DIPOLE], 0.0)
    superposed = "phasor_command" in logs  # controller.actuation: superposition
    if superposed:
        count = scenario_build.source_layout(scenario).count
        phasor_command = logs["phasor_command"]
        valid = phasor_command[:, layouts.phasor_command_valid(count)] > 0.5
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
    return summary


def _source_use(command, valid, scenario):
    count = scenario_build.source_layout(scenario).count
    if not np.any(valid):
        return [0.0] * count
    used = command[valid, COMMAND_SOURCE].astype(int)
    return [float(np.mean(used == k)) for k in range(count)]


def write_outputs(scenario: Scenario, run, out_dir: str | Path) -> dict:
    """Writes log.npz, scenario.yaml, the two plots and, last, summary.json; returns the summary
    (NaN entries as None)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with contextlib.suppress(FileNotFoundError):
        (out / "summary.json").unlink()  # until the new one is written, the folder is no result
    logs = collect_logs(run)
    summary = _json_safe(summarize(scenario, run, logs))
    columns = {
        f"{name}{COLUMNS_SUFFIX}": np.array(column_names(name, data.shape[1]))
        for name, data in logs.items()
        if name != "time"
    }
    atomic_io.atomic_save_npz(out / "log.npz", **logs, **columns)
    atomic_io.atomic_write_text(out / "scenario.yaml", dump_scenario(scenario))
    plot_trajectory(scenario, logs, out / "trajectory.png", summary)
    plot_errors(logs, out / "errors.png")
    atomic_io.atomic_write_json(out / "summary.json", summary)
    return summary


def _save_figure(fig, path, dpi) -> None:
    path = Path(path)
    with atomic_io.atomic_open(path, "wb") as handle:
        fig.savefig(handle, dpi=dpi, format=path.suffix.lstrip(".") or "png")


def plot_trajectory(scenario: Scenario, logs, path, summary=None):
    """Top view (the paper's Fig. 9 style): sources, tank walls, desired and actual paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    layout = scenario_build.source_layout(scenario)
    fig, ax = plt.subplots(figsize=(6, 6))
    if scenario_build.is_planar(scenario):
        tank = scenario.tank
        ax.add_patch(
            plt.Rectangle(
                (-tank.half_width_x, -tank.half_width_y),
                2 * tank.half_width_x,
                2 * tank.half_width_y,
                fill=False,
                lw=2,
                color="0.3",
                label="tank wall",
            )
        )
    ax.scatter(
        layout.positions[:, 0],
        layout.positions[:, 1],
        marker="s",
        s=120,
        c="tab:orange",
        edgecolors="k",
        label="field sources",
        zorder=3,
    )
    for k, p in enumerate(layout.positions):
        ax.annotate(f"{k}", p[:2], textcoords="offset points", xytext=(8, 8))
    desired = logs["desired_state"]
    actual = logs["true_state"]
    ax.plot(desired[:, 0], desired[:, 1], "k--", lw=1.2, label="desired")
    ax.plot(actual[:, 0], actual[:, 1], "tab:blue", lw=1.5, label="actual")
    if len(actual):
        step = max(1, len(actual) // 25)
        heading = rotations.rotate(actual[::step, 3:7], np.array([1.0, 0.0, 0.0]))
        ax.quiver(
            actual[::step, 0],
            actual[::step, 1],
            heading[:, 0],
            heading[:, 1],
            color="tab:blue",
            scale=25,
            width=0.004,
            alpha=0.7,
        )
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    title = scenario.name
    if summary is not None:
        error = summary["mean_position_error_m"]
        title += (f"\nmean position error {1e3 * error:.1f} mm" if error is not None else "") + (
            "" if summary["completed"] else f"  (FAILED: {summary['failure_reason']})"
        )
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    _save_figure(fig, path, 120)
    plt.close(fig)


def plot_errors(logs, path):
    """Position and orientation error of the truth against the reference over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = logs["time"]
    actual = logs["true_state"]
    desired = logs["desired_state"]
    position_error = metrics.position_error(actual[:, 0:3], desired[:, 0:3])
    orientation_error = metrics.orientation_error_angle(actual[:, 3:7], desired[:, 3:7])
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].plot(t, 1e3 * position_error)
    axes[0].set_ylabel("position error (mm)")
    axes[1].plot(t, np.degrees(orientation_error))
    axes[1].set_ylabel("orientation error (deg)")
    command = logs["command"]
    axes[2].plot(t, command[:, COMMAND_DIPOLE], lw=0.8)
    axes[2].set_ylabel("dipole m (A m$^2$)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    _save_figure(fig, path, 110)
    plt.close(fig)
