"""Closed loop, one source at a time against superposition (the paper's §6).

The same scenarios run twice, ``controller.actuation: one_at_a_time`` (the paper: one rotating
source per control period, the controller's Table 1 "experiment" model, the one-source driver)
and ``superposition`` (every source's dipole phasor at once: ``superposition_inverse`` on the
dipole-order model, the phasor driver), in the same world (``truth_model: exact``: the sphere's
multipole solution, the box's FEM response; the fields of all sources superpose in it):

* the square task (§5.5, 0.10 m square in 2400 s, the tank's four sources) with a copper sphere
  (r = 2 cm), an aluminium sphere (r = 2 cm), a small titanium sphere (r = 1.5 cm; 2.4e6 S/m) and
  the thin-walled aluminium box of Fig. 14 (no iron; the shrunk square and clearance of
  ``fig14_nonspherical``).  The spheres are known (estimator off, true r, sigma and density); the
  box has no true sphere parameters, so it is adaptive (the paper's initialisation with the prior,
  as in ``fig14_nonspherical``; in superposition the estimator identifies on the superposed
  dipole-order model);
* the 6-DOF regulation (§5.6, ``regulate_6dof_{2,4,6}_sources``: copper r = 2 cm from the offset
  pose to the origin frame in 300 s, 600 s trials), known sphere.

Per trial: position and orientation error against the reference (time means and final), the
saturation fraction (share of control periods with a source at its cap: the dipole peak over the
cycle max_t |m_i(t)| >= (1 - 1e-6) m_max), and the energy E = int sum_coils i^2 dt (A^2 s; times
the coil resistance it is the Joule heat in the coils).  Each source's coil currents are
i(t) = Re(R^T M e^{jwt}) / alpha, so the cycle average of sum_c i_c^2 is |M|^2 / (2 alpha^2)
(for a rotating dipole of strength m: m^2 / alpha^2), integrated over the held commands.

One seed (sensor-noise realisation) per trial, and the square trials cut to their first
``SQUARE_DURATION_S`` = 1200 s (the 360 s approach and the first 1.6 edges of the 2400 s square;
CPU budget of the shared machine); ``--quick``: the copper square and the 4-source regulation,
120 s each.

Usage: ``python -m analysis.beyond.superposition_closed_loop [--quick] [--out DIR] [--workers N]``.
Writes ``superposition_closed_loop.json`` and ``.png``.
"""

from __future__ import annotations

import functools
import gc
import json
from pathlib import Path

import numpy as np

from analysis.common.figures import plt, save_figure
from analysis.common.results import write_outputs
from analysis.common.runner import (
    closed_loop,
    experiment_parser,
    module_trial,
    print_table,
    run_trials,
)
from analysis.paper.fig14_nonspherical import (
    BOX_CLEARANCE,
    BOX_HALF_SIZE,
    PAPER_INITIALISATION,
)
from eddy_drake.common import layouts
from eddy_drake.runs import metrics
from eddy_drake.scenario import build as scenario_build

NAME = "superposition_closed_loop"
ACTUATIONS = ("one_at_a_time", "superposition")
LOG_PERIOD_S = 0.5  # the control period: every held command is logged once
SATURATION_TOLERANCE = 1e-6
# Fig. 14's shrunk square and clearance for the 80 mm box, and the paper's initialisation
# (§5.5, §5.7) for the adaptive box: BOX_HALF_SIZE, BOX_CLEARANCE, PAPER_INITIALISATION.


def _known(radius, conductivity, density):
    return {
        "enabled": False,
        "initial_radius": radius,
        "initial_conductivity": conductivity,
        "density": density,
    }


#: case -> (base scenario, override blocks).
CASES = {
    "square_copper": ("square_copper_tank", {"estimator": _known(0.02, 5.8e7, 8940.0)}),
    "square_aluminium": ("square_aluminum_tank", {"estimator": _known(0.02, 2.5e7, 2700.0)}),
    "square_titanium": (
        "square_copper_tank",
        {
            "object": {"shape": {"_tag": "!Sphere", "material": "titanium", "radius": 0.015}},
            "estimator": _known(0.015, 2.38e6, 4506.0),
        },
    ),
    "square_thin_box": (
        "square_copper_tank",
        {
            "object": {
                "shape": {"_tag": "!Library", "name": "aluminum_box"},
                "truth_model": "exact",
                "in_raft": False,
            },
            "tank": {"object_clearance": BOX_CLEARANCE},
            "trajectory": {"half_size": BOX_HALF_SIZE},
            "estimator": dict(PAPER_INITIALISATION),
        },
    ),
    "regulate_6dof_2": ("regulate_6dof_2_sources", {"estimator": _known(0.02, 5.8e7, 8940.0)}),
    "regulate_6dof_4": ("regulate_6dof_4_sources", {"estimator": _known(0.02, 5.8e7, 8940.0)}),
    "regulate_6dof_6": ("regulate_6dof_6_sources", {"estimator": _known(0.02, 5.8e7, 8940.0)}),
}
QUICK_CASES = ("square_copper", "regulate_6dof_4")
QUICK_DURATION_S = 120.0
SQUARE_DURATION_S = 1200.0  # of the 2400 s square (module docstring)


def overrides(case: str, actuation: str, seed: int, duration_s: float | None) -> tuple[str, str]:
    """(base scenario, YAML override text) of one trial."""
    base, blocks = CASES[case]
    blocks = json.loads(json.dumps(blocks))  # a copy
    blocks.setdefault("controller", {})["actuation"] = actuation
    simulation = {"seed": int(seed), "log_period_s": LOG_PERIOD_S}
    if duration_s is not None:
        simulation["duration_s"] = float(duration_s)
    blocks["simulation"] = simulation
    return base, json.dumps(blocks)


def phasor_peaks(phasors: np.ndarray) -> np.ndarray:
    """max_t |m(t)| = sqrt((|M|^2 + |M^T M|) / 2) per source, (..., n)."""
    m = np.asarray(phasors)
    return np.sqrt(0.5 * (np.sum(np.abs(m) ** 2, axis=-1) + np.abs(np.sum(m * m, axis=-1))))


def run_trial(scenario) -> dict:
    """One closed-loop trial and its metrics (the sweep runner's trial function)."""
    run, logs = closed_loop(scenario)
    times = logs["time"]
    tracking = metrics.tracking_summary(times, logs["true_state"], logs["desired_state"])
    limits = scenario_build.omnimagnet_limits(scenario)
    cap = scenario.sources.max_dipole
    count = scenario_build.source_layout(scenario).count
    if scenario.controller.actuation == "superposition":
        command = logs["phasor_command"]
        valid = command[:, layouts.phasor_command_valid(count)] > 0.5
        phasors = np.array(
            [layouts.unpack_phasors(row[: layouts.PHASOR_WIDTH * count]) for row in command]
        )
        phasors[~valid] = 0.0
        peaks = phasor_peaks(phasors)
        squared_current = np.sum(np.abs(phasors) ** 2, axis=(1, 2)) / (
            2.0 * limits.dipole_per_current**2
        )
        active_sources = np.count_nonzero(peaks > 1e-6 * cap, axis=1)
    else:
        command = logs["command"]
        valid = command[:, layouts.COMMAND_VALID] > 0.5
        strength = np.where(valid, command[:, layouts.COMMAND_DIPOLE], 0.0)
        peaks = strength[:, None]
        squared_current = strength**2 / limits.dipole_per_current**2
        active_sources = (strength > 1e-6 * cap).astype(int)
    saturated = np.any(peaks >= (1.0 - SATURATION_TOLERANCE) * cap, axis=1)
    dt = np.diff(times, append=times[-1] + LOG_PERIOD_S)
    solve_ms = run.sim.stack.controller.solve_times_ms()
    result = {
        "completed": bool(run.completed),
        "failure_reason": run.failure_reason,
        "duration_s": float(run.end_time),
        "mean_position_error_m": tracking["mean_position_error"],
        "final_position_error_m": tracking["final_position_error"],
        "max_position_error_m": tracking["max_position_error"],
        "mean_orientation_error_rad": tracking["mean_orientation_error"],
        "final_orientation_error_rad": tracking["final_orientation_error"],
        "saturation_fraction": float(np.mean(saturated[valid])) if np.any(valid) else 0.0,
        "valid_fraction": float(np.mean(valid)),
        "mean_active_sources": float(np.mean(active_sources[valid])) if np.any(valid) else 0.0,
        "energy_A2s": float(np.sum(squared_current * dt)),
        "final_parameters": logs["object_parameters"][-1].tolist(),
        "solve_ms_median": float(np.median(solve_ms)) if len(solve_ms) else None,
        "wall_s": float(run.wall_time_s),
        "time": times[::10].tolist(),
        "position_error_m": metrics.position_error(
            logs["true_state"][::10, 0:3], logs["desired_state"][::10, 0:3]
        ).tolist(),
    }
    del run, logs
    gc.collect()
    return result


def plot(summary: dict, path: Path) -> None:
    cases = list(summary)
    panels = (
        ("mean_position_error_m", 1e3, "mean position error, mm", True),
        ("mean_orientation_error_rad", np.degrees(1.0), "mean orientation error, deg", True),
        ("saturation_fraction", 100.0, "saturated control periods, %", False),
        ("energy_A2s", 1.0, "energy  int sum i^2 dt, A^2 s", True),
    )
    figure, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 4.2))
    x = np.arange(len(cases))
    for ax, (key, scale, label, log) in zip(axes, panels, strict=True):
        for k, actuation in enumerate(ACTUATIONS):
            values = [scale * summary[c][actuation][key] for c in cases]
            ax.bar(x + (k - 0.5) * 0.38, values, 0.38, label=actuation.replace("_", " "))
        ax.set_xticks(x)
        ax.set_xticklabels([c.replace("square_", "sq. ").replace("regulate_", "") for c in cases])
        ax.tick_params(axis="x", rotation=45)
        if log:
            ax.set_yscale("log")
        ax.set_title(label, fontsize=10)
    axes[0].legend(fontsize=8)
    figure.suptitle(
        "One source at a time vs superposition, exact world (1 seed per trial)", fontsize=11
    )
    save_figure(figure, path, dpi=110)


def main(argv=None) -> dict:
    parser = experiment_parser(
        __file__, __doc__, "the copper square and the 4-source regulation, 120 s each"
    )
    parser.add_size("--cases", QUICK_CASES, list(CASES), "cases", nargs="+", choices=sorted(CASES))
    parser.add_size("--duration", QUICK_DURATION_S, None, "trial length, s")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    cases, duration = tuple(args.cases), args.duration
    trials = []
    for case in cases:
        length = duration
        if length is None and case.startswith("square_"):
            length = SQUARE_DURATION_S
        for actuation in ACTUATIONS:
            base, text = overrides(case, actuation, args.seed, length)
            trials.append(
                module_trial(
                    __name__, base, text, args.seed, {"case": case, "actuation": actuation}
                )
            )
    print(f"{NAME}: {len(trials)} trials on {args.workers} workers", flush=True)
    results = run_trials(
        NAME,
        trials,
        args,
        report={
            "by": ["case", "actuation"],
            "metrics": ["mean_position_error_m", "saturation_fraction", "energy_A2s"],
        },
    )
    summary: dict = {}
    for row in results:
        summary.setdefault(row["case"], {})[row["actuation"]] = {
            key: value for key, value in row.items() if key not in ("case", "actuation")
        }
    columns = [
        ("case", "18s"),
        ("actuation", "14s"),
        ("mean err mm", "11.2f"),
        ("final mm", "9.2f"),
        ("orient deg", "10.2f"),
        ("sat %", "6.1f"),
        ("sources", "7.2f"),
        ("E A^2 s", "9.3g"),
    ]

    def cells(case, actuation, r):
        return (
            case,
            actuation,
            1e3 * r["mean_position_error_m"],
            1e3 * r["final_position_error_m"],
            np.degrees(r["mean_orientation_error_rad"]),
            100 * r["saturation_fraction"],
            r["mean_active_sources"],
            r["energy_A2s"],
        )

    print_table(
        columns,
        [cells(case, a, block[a]) for case, block in summary.items() for a in ACTUATIONS],
    )
    record = {
        "quick": bool(args.quick),
        "seed": args.seed,
        "duration_s": duration,
        "square_duration_s": None if args.quick else SQUARE_DURATION_S,
        "log_period_s": LOG_PERIOD_S,
        "world": "truth_model exact (sphere multipoles; the box's FEM response)",
        "controllers": {
            "one_at_a_time": "Table 1 'experiment' model, one rotating source per period",
            "superposition": "dipole-order model, every source's phasor at once",
        },
        "cases": summary,
    }
    draw = functools.partial(plot, summary)
    return write_outputs(args.out, NAME, record, draw, rounded=True, indent=2, strict=True)


if __name__ == "__main__":
    main()
