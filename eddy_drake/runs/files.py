"""What a simulation run writes: ``summary.json``, ``log.npz``, ``scenario.yaml``, two plots.

No lost or fake data:
* every file goes through ``eddy_drake.common.atomic_io`` (temporary file, fsync, rename): a reader sees
  the old file or the whole new one, never a torn write;
* ``prepare_outputs`` checks the folder before the run (``eddy_drake.common.output_folder``: a file
  of an output's name that eddy-drake did not write, a directory in its place, the run's own input
  in the folder, an unwritable folder are refused, one line) and removes a previous run's files
  (only those its manifest lists); ``summary.json`` is written last: a folder without
  ``summary.json`` holds no result (the run was killed or failed), and a summary always sits
  beside the log, plots and scenario of the same run;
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

The summary's numbers are ``summary.summarize``'s, the plots ``plots``'.
"""

from __future__ import annotations

import contextlib
import math
from pathlib import Path

import numpy as np

from eddy_drake.common import atomic_io
from eddy_drake.common.output_folder import OutputFolder
from eddy_drake.runs.plots import plot_errors, plot_trajectory
from eddy_drake.runs.summary import collect_logs, summarize
from eddy_drake.scenario.loading import dump_scenario
from eddy_drake.scenario.schema import Scenario

OUTPUT_FILES = ("summary.json", "log.npz", "scenario.yaml", "trajectory.png", "errors.png")


COLUMNS_SUFFIX = "__columns"


_WRENCH_COLUMNS = ["fx", "fy", "fz", "tx", "ty", "tz"]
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
    "servicer_state": _STATE_COLUMNS,
    "thruster_command": _WRENCH_COLUMNS,
    "thruster_wrench": _WRENCH_COLUMNS,
    "delta_v": ["delta_v"],
    "propellant_used": ["propellant_kg"],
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


def column_names(name: str, width: int) -> list[str]:
    """The column names of logged signal ``name`` (``name_0 ...`` for one without a layout)."""
    names = SIGNAL_COLUMNS.get(name)
    if names is not None and len(names) == width:
        return list(names)
    return [f"{name}_{k}" for k in range(width)]


def prepare_outputs(out_dir: str | Path, inputs=()) -> OutputFolder:
    """Checks ``out_dir`` for a run's files (``OutputPathError`` naming the problem) and removes a
    previous run's result files from it (before a new run starts); ``inputs``: the run's input
    files, refused inside ``out_dir``."""
    folder = OutputFolder(out_dir, OUTPUT_FILES, inputs=inputs)
    folder.clear()
    return folder


def _json_safe(value):
    """NaN and Inf as None (JSON has neither; atomic_write_json refuses them)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: _json_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(item) for item in value]
    return value


def write_outputs(scenario: Scenario, run, out_dir: str | Path | OutputFolder) -> dict:
    """Writes log.npz, scenario.yaml, the two plots and, last, summary.json; returns the summary
    (NaN entries as None).  ``out_dir``: a folder from ``prepare_outputs``, or a path (checked and
    cleared here)."""
    folder = out_dir if isinstance(out_dir, OutputFolder) else prepare_outputs(out_dir)
    out = folder.path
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
    folder.written("log.npz", "scenario.yaml", "trajectory.png", "errors.png")
    atomic_io.atomic_write_json(out / "summary.json", summary)
    folder.written("summary.json")
    return summary
