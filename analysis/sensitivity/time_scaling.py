"""§6 saturation-aware trajectories: the reference slows while the command saturates (time scaling).

Three objects on the exact world (``truth_model: exact``): the thin-walled aluminium box (floats
without the raft, shrunk square, as in §5.7), the copper cuboid and a small titanium sphere
(r = 10 mm: sigma = 2.4e6 S/m, the weakest conductor the estimator's box admits).  Each runs the
adaptive inverse-dynamics controller with the paper's weak initialisation (§5.7: r = 0.01 m,
copper's sigma and density, prior) on the square without the approach (§5.8's modification), with
three timings of the same path:

* ``fixed``: the nominal speed (time_scale 1), the paper's fixed-speed reference;
* ``time_scaled``: the same nominal timing on the saturation-aware clock
  (``controller.time_scaling``, ``eddy_drake.systems.reference_trajectory.TimeScaledReferenceSource``), run
  for up to ``TIME_SCALED_ALLOWANCE`` times the nominal time;
* ``hand_slowed``: §5.8's hand-slowed square, every segment twice as long (``fig21_slower``'s
  ``SLOW_TRAJECTORY``).

Per trial: the path error (distance of the true position from the nominal path, whatever the
timing: the one number comparable across the three), the tracking error against the trial's own
reference, the completion time (the reference at the path's end and the object past 95 % of the
path's length; a wall hit or a lagging object: none), how much of the path the object and the
reference covered, the saturation fraction and the clock's mean rate.

Shrunk to fit a CPU budget (the FEM objects run several times slower than the spheres): the
square's nominal length is ``--square`` (default 400 s, a sixth of the paper's 2400 s, so 6x the
paper's speed: more saturation, which is where time scaling matters), one seed; the time-scaled
trial may take up to 2.5x the nominal time.

Figures: ``time_scaling.png`` (path error and completion time per object and timing; the clock
rate of the time-scaled trials).  JSON: ``time_scaling.json``.

Usage: ``python -m analysis.sensitivity.time_scaling [--quick] [--square S] [--seeds N] [--out DIR]``.
"""

from __future__ import annotations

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
    run_trials,
    summary_record,
)
from analysis.paper import fig14_nonspherical as fig14
from analysis.paper.fig21_slower import APPROACH_SHARE, SLOW_TRAJECTORY

NAME = "time_scaling"
OBJECTS = ("aluminum_box", "copper_cuboid", "titanium_sphere")
LABELS = {
    "aluminum_box": "Al thin-walled box",
    "copper_cuboid": "Cu cuboid",
    "titanium_sphere": "Ti sphere r = 10 mm",
}
TIMINGS = ("fixed", "time_scaled", "hand_slowed")
TIMING_LABELS = {
    "fixed": "fixed speed",
    "time_scaled": "time-scaled (§6)",
    "hand_slowed": "hand-slowed x2 (§5.8)",
}
TITANIUM_RADIUS = 0.01  # (choice) "a small titanium sphere"
#: The time-scaled trial runs for at most this many times the nominal length.
TIME_SCALED_ALLOWANCE = 2.5
PATH_SAMPLES = 20001


def object_overrides(name: str) -> dict:
    if name == "titanium_sphere":
        return {
            "object": {
                "shape": {"_tag": "!Sphere", "material": "titanium", "radius": TITANIUM_RADIUS},
                "truth_model": fig14.TRUTH,
            }
        }
    return fig14.object_overrides(name)


def trial_overrides(name: str, timing: str, seed: int, square_s: float) -> dict:
    nominal = (1.0 - APPROACH_SHARE) * square_s  # the square without its approach
    trajectory = {"duration_s": square_s, "skip_approach": True, "time_scale": 1.0}
    duration = nominal
    controller = {}
    if timing == "hand_slowed":
        trajectory["time_scale"] = SLOW_TRAJECTORY["time_scale"]
        duration = nominal * SLOW_TRAJECTORY["time_scale"]
    elif timing == "time_scaled":
        controller = {"time_scaling": {"enabled": True}}
        duration = nominal * TIME_SCALED_ALLOWANCE
    blocks = [
        object_overrides(name),
        {"estimator": dict(fig14.PAPER_INITIALISATION)},
        {"trajectory": trajectory},
        {"simulation": {"seed": int(seed), "duration_s": float(duration)}},
    ]
    if controller:
        blocks.append({"controller": controller})
    return fig14.merged(*blocks)


def distance_to_path(trajectory, positions) -> np.ndarray:
    """Distance (m) of each planar position from the nominal path (densely sampled)."""
    from scipy.spatial import cKDTree

    times = np.linspace(trajectory.start_time, trajectory.end_time, PATH_SAMPLES)
    path = trajectory.evaluate_many(times)[:, 0:2]
    distance, _ = cKDTree(path).query(np.asarray(positions)[:, 0:2])
    return distance


#: The task is complete once the reference has reached the path's end and the object has covered
#: this share of the path's length (its nearest path point, ``object_progress``).
COMPLETION_SHARE = 0.95
#: Per log sample, the object's place on the path may move by at most this share of its length (an
#: object well off the path still finds its projection; the end, where the square closes, stays
#: out of reach of the start).
PROGRESS_WINDOW = 0.25


def object_progress(trajectory, positions) -> np.ndarray:
    """The share of the path's length the object has covered at each sample: its nearest path
    point, searched just ahead of the previous one and never going back (the square closes on
    itself, so a global nearest point could jump from the start to the end)."""
    times = np.linspace(trajectory.start_time, trajectory.end_time, PATH_SAMPLES)
    path = trajectory.evaluate_many(times)[:, 0:2]
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    keep = np.concatenate([[True], steps > 1e-12])  # drop the turns in place
    path = path[keep]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    window = max(1, int(PROGRESS_WINDOW * len(path)))
    index, progress = 0, []
    for p in np.asarray(positions)[:, 0:2]:
        high = min(index + window, len(path) - 1)
        local = np.linalg.norm(path[index : high + 1] - p, axis=1)
        index += int(np.argmin(local))
        progress.append(arc[index] / arc[-1])
    return np.array(progress)


def run_trial(scenario) -> dict:
    """One trial (the sweep runner's trial function; runs in a worker process): the log's
    numbers that ``trial_metrics`` needs, at the log period."""
    from eddy_drake.runs.summary import summarize

    run, logs = closed_loop(scenario)
    summary = summarize(scenario, run, logs)
    tau, rate = logs["reference_time"].T
    fields = ("mean_position_error_m", "mean_orientation_error_rad", "saturation_fraction")
    record = {
        **summary_record(summary, fields + ("final_parameters",)),
        "log": {  # 0.01 mm, 1e-4 s: below anything measured here
            "time": logs["time"].round(4).tolist(),
            "tau": tau.round(4).tolist(),
            "rate": rate.round(5).tolist(),
            "x": logs["true_state"][:, 0].round(8).tolist(),
            "y": logs["true_state"][:, 1].round(8).tolist(),
        },
        "timing": {"wall_time_s": summary["wall_time_s"]},
    }
    del run, logs
    gc.collect()
    return record


def trial_metrics(record: dict, trajectory) -> dict:
    """Path error, progress and completion of one trial against the nominal ``trajectory``."""
    log = record["log"]
    t, tau, rate = (np.asarray(log[k]) for k in ("time", "tau", "rate"))
    positions = np.column_stack([log["x"], log["y"], np.zeros(len(t))])
    covered = object_progress(trajectory, positions)
    done = np.flatnonzero((tau >= trajectory.end_time - 1e-6) & (covered >= COMPLETION_SHARE))
    completion = float(t[done[0]]) if record["completed"] and done.size else None
    until = t <= (completion if completion is not None else t[-1])
    path_error = distance_to_path(trajectory, positions)
    step = max(1, int(round(5.0 / max(t[1] - t[0], 1e-9)))) if len(t) > 1 else 1
    result = {k: v for k, v in record.items() if k != "log"}
    result.update(
        {
            "nominal_duration_s": trajectory.duration,
            "completion_time_s": completion,
            "reference_progress": float(min(tau[-1], trajectory.end_time) / trajectory.end_time),
            "object_progress": float(covered[-1]),
            "mean_path_error_m": float(np.mean(path_error[until])),
            "max_path_error_m": float(np.max(path_error[until])),
            "mean_rate": float(np.mean(rate[until])),
            "min_rate": float(np.min(rate)),
            "series": {
                "time": t[::step].round(1).tolist(),
                "rate": rate[::step].round(4).tolist(),
                "path_error_mm": (1e3 * path_error[::step]).round(3).tolist(),
                "progress": covered[::step].round(4).tolist(),
            },
        }
    )
    return result


def summary_table(results) -> dict:
    table: dict = {}
    for r in results:
        entry = table.setdefault(r["object"], {}).setdefault(r["timing"], [])
        entry.append(r)
    out = {}
    for name, timings in table.items():
        out[name] = {}
        for timing, trials in timings.items():
            completions = [t["completion_time_s"] for t in trials]
            out[name][timing] = {
                "trials": len(trials),
                "wall_hits": int(sum(not t["completed"] for t in trials)),
                "mean_path_error_mm": float(np.mean([t["mean_path_error_m"] for t in trials]))
                * 1e3,
                "max_path_error_mm": float(np.max([t["max_path_error_m"] for t in trials])) * 1e3,
                "mean_tracking_error_mm": float(
                    np.mean([t["mean_position_error_m"] for t in trials])
                )
                * 1e3,
                "completion_time_s": (
                    float(np.mean(completions)) if all(c is not None for c in completions) else None
                ),
                "nominal_duration_s": trials[0]["nominal_duration_s"],
                "reference_progress": float(np.mean([t["reference_progress"] for t in trials])),
                "object_progress": float(np.mean([t["object_progress"] for t in trials])),
                "saturation_fraction": float(np.mean([t["saturation_fraction"] for t in trials])),
                "mean_rate": float(np.mean([t["mean_rate"] for t in trials])),
            }
    return out


def plot(path: Path, results, table) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    width = 0.26
    x = np.arange(len(OBJECTS))
    colours = {"fixed": "tab:red", "time_scaled": "tab:blue", "hand_slowed": "tab:green"}
    for k, timing in enumerate(TIMINGS):
        errors = [
            table.get(o, {}).get(timing, {}).get("mean_path_error_mm", np.nan) for o in OBJECTS
        ]
        times = []
        for o in OBJECTS:
            row = table.get(o, {}).get(timing, {})
            value = row.get("completion_time_s")
            times.append(np.nan if value is None else value / 60.0)
        axes[0].bar(
            x + (k - 1) * width, errors, width, color=colours[timing], label=TIMING_LABELS[timing]
        )
        axes[1].bar(
            x + (k - 1) * width, times, width, color=colours[timing], label=TIMING_LABELS[timing]
        )
        for xi, o in zip(x, OBJECTS, strict=True):
            row = table.get(o, {}).get(timing, {})
            if row and row.get("completion_time_s") is None:
                axes[1].text(
                    xi + (k - 1) * width, 0.5, "not\ndone", ha="center", fontsize=7, rotation=90
                )
    for ax, label in (
        (axes[0], "mean distance from the path (mm)"),
        (axes[1], "completion time (min)"),
    ):
        ax.set_xticks(x, [LABELS[o] for o in OBJECTS], fontsize=8)
        ax.set_ylabel(label)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title("path error (same path, any timing)")
    axes[1].set_title("completion time (none: wall hit or the object short of the end)")
    for r in results:
        if r["timing"] == "time_scaled":
            series = r["series"]
            axes[2].plot(
                np.array(series["time"]) / 60.0, series["rate"], label=LABELS[r["object"]], lw=1
            )
    axes[2].set_xlabel("time (min)")
    axes[2].set_ylabel("clock rate ds/dt")
    axes[2].set_ylim(0.0, 1.05)
    axes[2].set_title("time-scaled trials: the reference's clock")
    axes[2].legend(fontsize=8)
    fig.suptitle(
        "§6 saturation-aware time scaling on the exact world: adaptive control, weak initialisation, "
        "square without the approach",
        fontsize=10,
    )
    save_figure(fig, path, dpi=90)


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, "one object (the box), a 120 s square")
    parser.add_size("--square", 120.0, 400.0, "nominal square length, s")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_size(
        "--objects", ["aluminum_box"], list(OBJECTS), "objects", nargs="+", choices=list(OBJECTS)
    )
    args = parser.parse_args(argv)
    square_s, objects = args.square, args.objects
    trials = []
    for name in objects:
        for timing in TIMINGS:
            for seed in range(args.seeds):
                trials.append(
                    module_trial(
                        __name__,
                        "square_copper_tank",
                        json.dumps(trial_overrides(name, timing, seed, square_s)),
                        seed,
                        {"object": name, "timing": timing, "seed": seed},
                    )
                )
    raw = run_trials(
        NAME,
        trials,
        args,
        report={
            "by": ["object", "timing"],
            "metrics": ["mean_position_error_m", "saturation_fraction"],
        },
    )
    from eddy_drake.scenario import build as scenario_build
    from eddy_drake.scenario.loading import load_scenario

    results = []
    for trial, record in zip(trials, raw, strict=True):
        scenario = load_scenario(trial.scenario, scenario_text=trial.overrides)
        results.append(trial_metrics(record, scenario_build.reference_trajectory(scenario)))
    table = summary_table(results)
    for name, rows in table.items():
        for timing, row in rows.items():
            done = row["completion_time_s"]
            print(
                f"{name:16s} {timing:12s} path {row['mean_path_error_mm']:6.2f} mm  "
                f"tracking {row['mean_tracking_error_mm']:6.2f} mm  done "
                f"{'-' if done is None else f'{done:.0f} s'} (nominal {row['nominal_duration_s']:.0f} s)"
                f"  sat {100 * row['saturation_fraction']:.0f} %  rate {row['mean_rate']:.2f}"
                f"  covered {100 * row['object_progress']:.0f} % (reference "
                f"{100 * row['reference_progress']:.0f} %)"
            )
    result = {
        "description": "§6 saturation-aware time scaling against the fixed-speed and the §5.8 "
        "hand-slowed reference (exact world, adaptive control, weak initialisation)",
        "settings": {
            "objects": objects,
            "square_duration_s": square_s,
            "paper_square_duration_s": 2400.0,
            "seeds": args.seeds,
            "titanium_radius_m": TITANIUM_RADIUS,
            "time_scaled_allowance": TIME_SCALED_ALLOWANCE,
            "hand_slowed": SLOW_TRAJECTORY,
            "estimator": fig14.PAPER_INITIALISATION,
            "quick": bool(args.quick),
        },
        "summary": table,
        "trials": results,
    }
    return write_outputs(
        args.out, NAME, result, lambda png: plot(png, results, table), indent=2, strict=True
    )


if __name__ == "__main__":
    main()
