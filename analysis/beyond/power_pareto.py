"""Tracking error against coil energy: the power weight of the superposition policy (§6).

The superposition inverse (Eq. 18 over every source's phasor) with the power term
|y|^2 P(M) min(lambda / P_ref, 1 / P_min(y)) (``eddy_drake.control.superposition_inverse``;
P = sum_coils R_c |I_c|^2 / 2, P_ref the power of one source's rotating dipole at the cap, P_min(y)
the least power whose wrench reaches the target's size along it), swept over
``controller.power_weight`` lambda in closed loop, against one source at a time (the paper's
actuation) on the same axes.
The runs are the 6-DOF regulations of ``superposition_closed_loop`` (``regulate_6dof_{2,4,6}_sources``:
copper r = 2 cm from the offset pose to the origin frame in 300 s, 600 s trials, known sphere, the
exact world).

Per trial: the time means of the position and orientation errors, and the coil energy
E = int P dt (J) from the driver's logged ``coil_power`` (the cycle-averaged power of what it
applied: the limited command, zero while stale), for either driver.  The pose error is
|p err| + L |theta err| with L = 0.03 m, the length that weighs angular against linear
accelerations in the controller's Q (``controller.angular_acceleration_weight`` = L^2).

Goal: at equal tracking error, no more energy than one source at a time.  Per case, on measured
points only (the curve has a cliff where the controller stops pushing, so no interpolation): the
cheapest weight whose pose error is no worse than one source at a time's, and the cheapest whose
position and orientation errors both are, each with its energy over one source at a time's.

Usage: ``python -m analysis.beyond.power_pareto [--quick] [--out DIR] [--workers N]``.
``--quick``: the 4-source regulation, 120 s, three weights.  Writes ``power_pareto.json`` and ``.png``.
"""

from __future__ import annotations

import functools
import gc
import json

import numpy as np

from analysis.beyond.superposition_closed_loop import LOG_PERIOD_S
from analysis.beyond.superposition_closed_loop import overrides as closed_loop_overrides
from analysis.common.figures import plt, save_figure
from analysis.common.results import write_outputs
from analysis.common.runner import (
    closed_loop,
    experiment_parser,
    module_trial,
    print_table,
    run_trials,
)
from eddy_drake.physics.sources import OmnimagnetLimits
from eddy_drake.rig.phasor_drive import reference_power
from eddy_drake.runs import metrics
from eddy_drake.scenario import build as scenario_build

NAME = "power_pareto"
SIX_DOF_CASES = ("regulate_6dof_2", "regulate_6dof_4", "regulate_6dof_6")
POWER_WEIGHTS = (0.0, 1e-2, 10.0, 100.0, 300.0, 500.0, 1e3, 1e4)
QUICK_CASES = ("regulate_6dof_4",)
QUICK_WEIGHTS = (0.0, 100.0, 1e3)
QUICK_DURATION_S = 120.0
ANGLE_LENGTH_M = 0.03  # sqrt of controller.angular_acceleration_weight's 1e-3 (module docstring)


#: The printed table: (column, format, value of (case, point, one source at a time's point)).
TABLE = (
    ("case", "16s", lambda case, point, one: case),
    ("actuation", "14s", lambda case, point, one: point["actuation"]),
    ("lambda", "7g", lambda case, point, one: point["power_weight"]),
    ("pos mm", "7.2f", lambda case, point, one: 1e3 * point["mean_position_error_m"]),
    (
        "orient deg",
        "10.2f",
        lambda case, point, one: np.degrees(point["mean_orientation_error_rad"]),
    ),
    ("pose mm", "8.2f", lambda case, point, one: 1e3 * point["mean_pose_error_m"]),
    ("E J", "9.3g", lambda case, point, one: point["energy_J"]),
    ("E / one", "8.2f", lambda case, point, one: point["energy_J"] / one["energy_J"]),
    ("solve ms", "8.2f", lambda case, point, one: point["solve_ms_median"] or 0.0),
)


def overrides(case: str, actuation: str, weight: float, seed: int, duration_s) -> tuple[str, str]:
    """(base scenario, YAML override text) of one trial: ``superposition_closed_loop``'s, plus the
    power weight."""
    base, text = closed_loop_overrides(case, actuation, seed, duration_s)
    blocks = json.loads(text)
    if actuation == "superposition":
        blocks["controller"]["power_weight"] = float(weight)
    return base, json.dumps(blocks)


def run_trial(scenario) -> dict:
    """One closed-loop trial: tracking errors and the energy of the driver's logged power."""
    run, logs = closed_loop(scenario)
    times = logs["time"]
    tracking = metrics.tracking_summary(times, logs["true_state"], logs["desired_state"])
    power = logs["coil_power"][:, 0]
    dt = np.diff(times, append=times[-1] + LOG_PERIOD_S)
    limits = scenario_build.omnimagnet_limits(scenario)
    solve_ms = run.sim.stack.controller.solve_times_ms()
    result = {
        "completed": bool(run.completed),
        "duration_s": float(run.end_time),
        "mean_position_error_m": tracking["mean_position_error"],
        "final_position_error_m": tracking["final_position_error"],
        "mean_orientation_error_rad": tracking["mean_orientation_error"],
        "mean_pose_error_m": tracking["mean_position_error"]
        + ANGLE_LENGTH_M * tracking["mean_orientation_error"],
        "energy_J": float(np.sum(power * dt)),
        # int sum_coils i^2 dt, as superposition_closed_loop reports it: E / R_coil.
        "energy_A2s": float(np.sum(power * dt)) / limits.coil_resistance_ohm,
        "mean_power_W": float(np.mean(power)),
        "peak_power_W": float(np.max(power)),
        "solve_ms_median": float(np.median(solve_ms)) if len(solve_ms) else None,
        "wall_s": float(run.wall_time_s),
    }
    del run, logs
    gc.collect()
    return result


def cheapest(points: list[dict], *keys: str, within: dict) -> dict | None:
    """The point of least energy whose ``keys`` are all at most ``within``'s (None: no point)."""
    good = [p for p in points if all(p[key] <= within[key] for key in keys)]
    return min(good, key=lambda point: point["energy_J"]) if good else None


def goal(one: dict, curve: list[dict]) -> dict:
    """The case's verdict on measured points (module docstring): the cheapest weight no worse in
    pose error, and the cheapest no worse in both position and orientation, with their energy
    ratios to one source at a time."""
    out = {"lowest_energy_ratio": min(point["energy_J"] for point in curve) / one["energy_J"]}
    for name, keys in (
        ("pose", ("mean_pose_error_m",)),
        ("position_and_orientation", ("mean_position_error_m", "mean_orientation_error_rad")),
    ):
        best = cheapest(curve, *keys, within=one)
        out[f"no_worse_{name}_weight"] = None if best is None else best["power_weight"]
        out[f"no_worse_{name}_energy_ratio"] = (
            None if best is None else best["energy_J"] / one["energy_J"]
        )
    return out


def plot(summary: dict, path) -> None:
    cases = list(summary)
    figure, axes = plt.subplots(1, len(cases), figsize=(4.6 * len(cases), 4.2), squeeze=False)
    for ax, case in zip(axes[0], cases, strict=True):
        curve, one = summary[case]["superposition"], summary[case]["one_at_a_time"]
        energy = [p["energy_J"] for p in curve]
        error = [1e3 * p["mean_pose_error_m"] for p in curve]
        ax.plot(energy, error, "o-", label="superposition, power weight")
        for p, x, y in zip(curve, energy, error, strict=True):
            ax.annotate(
                f"{p['power_weight']:g}",
                (x, y),
                fontsize=7,
                xytext=(3, 3),
                textcoords="offset points",
            )
        ax.plot(
            one["energy_J"],
            1e3 * one["mean_pose_error_m"],
            "s",
            color="C3",
            ms=8,
            label="one source at a time",
        )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("coil energy  int P dt, J")
        ax.set_ylabel("mean pose error |p| + 0.03 m |theta|, mm")
        ax.set_title(case.replace("regulate_", "").replace("_", " ") + " sources", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=8)
    figure.suptitle("Tracking error vs coil energy, exact world (1 seed per trial)", fontsize=11)
    save_figure(figure, path, dpi=110)


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, "the 4-source regulation, 120 s, three weights")
    parser.add_size(
        "--cases",
        QUICK_CASES,
        list(SIX_DOF_CASES),
        "cases",
        nargs="+",
        choices=sorted(SIX_DOF_CASES),
    )
    parser.add_size(
        "--weights", QUICK_WEIGHTS, list(POWER_WEIGHTS), "power weights", nargs="+", type=float
    )
    parser.add_size("--duration", QUICK_DURATION_S, None, "trial length, s")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    trials = []
    for case in args.cases:
        runs = [("one_at_a_time", 0.0)] + [("superposition", w) for w in args.weights]
        for actuation, weight in runs:
            base, text = overrides(case, actuation, weight, args.seed, args.duration)
            labels = {"case": case, "actuation": actuation, "power_weight": weight}
            trials.append(module_trial(__name__, base, text, args.seed, labels))
    print(f"{NAME}: {len(trials)} trials on {args.workers} workers", flush=True)
    report = {
        "by": ["case", "actuation", "power_weight"],
        "metrics": ["mean_pose_error_m", "energy_J"],
    }
    results = run_trials(NAME, trials, args, report=report)
    summary: dict = {}
    for row in results:
        block = summary.setdefault(row["case"], {"superposition": []})
        if row["actuation"] == "one_at_a_time":
            block["one_at_a_time"] = row
        else:
            block["superposition"].append(row)
    for block in summary.values():
        block["superposition"].sort(key=lambda point: point["power_weight"])
        block["goal"] = goal(block["one_at_a_time"], block["superposition"])
    rows = [
        [get(case, point, block["one_at_a_time"]) for _, _, get in TABLE]
        for case, block in summary.items()
        for point in [block["one_at_a_time"], *block["superposition"]]
    ]
    print_table([(name, style) for name, style, _ in TABLE], rows)
    for case, block in summary.items():
        print(case, block["goal"])
    record = {
        "cases": summary,
        "world": "truth_model exact (the sphere's multipoles)",
        "reference_power_W": reference_power(OmnimagnetLimits()),
        "angle_length_m": ANGLE_LENGTH_M,
        "quick": bool(args.quick),
        "seed": args.seed,
        "duration_s": args.duration,
        "log_period_s": LOG_PERIOD_S,
    }
    plot_summary = functools.partial(plot, summary)
    return write_outputs(args.out, NAME, record, plot_summary, rounded=True, indent=2, strict=True)


if __name__ == "__main__":
    main()
