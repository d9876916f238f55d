"""Fault experiments (beyond the paper): a failed field source, and a camera dropout burst.

Task: the copper sphere square (``square_copper_tank``: known object, inverse-dynamics control,
2400 s), logged at the control period (0.5 s) so that every command is seen.

* **One failed source**, each of the four in turn: the EddyWrenchPlant gives it no field whatever it
  is commanded (``sources.failed``).  (a) The controller knows (``controller_knows_failures: true``:
  the source is left out of Eq. 18's optimisation) or (b) it does not: it may keep choosing the dead
  source, and nothing happens while it does.
* **Camera dropout burst**: every pose (or 90 % of them) dropped for a window on the second edge
  (``sensing.sensor.dropout_burst_*``, a ``!NoisyPose`` fault).  The stale-pose interlock: once the newest pose is older than
  ``sensing.stale_timeout_s`` (1 s) the PoseTracker outputs NaN, the controller emits invalid
  commands and the driver a zero field; the raft coasts under drag until the camera is back.

Per trial: mean and max position error, mean orientation error, wall hits, saturation fraction, the
time the field was off (control periods whose command is invalid or m = 0, times 0.5 s; in the
burst window and in all), the time the estimate was NaN, the share of commands on the failed
source; for bursts also the error at the end of the burst, the worst error in the 300 s after it,
and the recovery time (from the end of the burst until the error, past its post-burst peak, is
back below the no-fault trial's 90th-percentile error for the same seed).

Figure ``faults.png``: (a) error per failed source, knows vs does not, (b) paths with source 2
failed, (c) the error around the bursts with the field-off intervals, (d) the drift during the
30 s burst.  Usage: ``python -m analysis.beyond.faults [--quick] [--seeds N] [--workers W] [--out DIR]``.
"""

from __future__ import annotations

import gc
import json
from pathlib import Path

import numpy as np

from analysis.common.figures import plt, save_figure, tank_axes, trials_range
from analysis.common.results import write_json
from analysis.common.runner import (
    ERRORS,
    closed_loop,
    experiment_parser,
    scenario_trials,
    summary_record,
)
from eddy_drake.common.layouts import COMMAND_DIPOLE, COMMAND_SOURCE, COMMAND_VALID
from eddy_drake.runs import metrics

NAME = "faults"
SCENARIO = "square_copper_tank"
CONTROL_PERIOD_S = 0.5  # the scenario's controller.period_s; the log period is set to it
BURST_START_S = 1000.0  # (choice) on the second edge (930-1380 s), the object moving north
BURSTS = (  # (label, duration s, dropout probability)
    ("30 s blind", 30.0, 1.0),
    ("120 s blind", 120.0, 1.0),
    ("120 s at 90 % dropout", 120.0, 0.9),
)
AFTER_BURST_S = 300.0
RECOVERY_PERCENTILE = 90.0
SERIES_STEP_S = 2.0  # resolution of the series stored in the JSON


def overrides(case: dict, seed: int, duration_s: float) -> dict:
    """Scenario override blocks of one fault case (JSON is YAML flow style)."""
    blocks = {
        "simulation": {
            "seed": int(seed),
            "duration_s": float(duration_s),
            "log_period_s": CONTROL_PERIOD_S,
        }
    }
    if case["kind"] == "source":
        blocks["sources"] = {
            "failed": [int(case["source"])],
            "controller_knows_failures": bool(case["knows"]),
        }
    elif case["kind"] == "burst":
        blocks["sensing"] = {
            "sensor": {
                "dropout_burst_start_s": float(case["start_s"]),
                "dropout_burst_duration_s": float(case["duration_s"]),
                "dropout_burst_probability": float(case["probability"]),
            }
        }
    return blocks


def load(blocks: dict):
    from eddy_drake.scenario.loading import load_scenario

    return load_scenario(SCENARIO, scenario_text=json.dumps(blocks))


def field_off(command) -> np.ndarray:
    """Per logged control period: True if the driver outputs no field (invalid command or m = 0)."""
    return (command[:, COMMAND_VALID] < 0.5) | (command[:, COMMAND_DIPOLE] <= 0.0)


def run_trial(scenario, case: dict) -> dict:
    """One trial (the sweep runner's trial function; runs in a worker process)."""
    from eddy_drake.runs.summary import summarize

    run, logs = closed_loop(scenario)
    summary = summarize(scenario, run, logs)
    t = logs["time"]
    true, desired, command = logs["true_state"], logs["desired_state"], logs["command"]
    error = metrics.position_error(true[:, 0:3], desired[:, 0:3])
    off = field_off(command)
    nan_estimate = ~np.all(np.isfinite(logs["estimated_state"]), axis=1)
    record = {
        **summary_record(summary, ERRORS + ("saturation_fraction", "source_use_fraction")),
        # t = 0 holds the controller's initial (invalid) command; count from the first tick on.
        "field_off_s": float(CONTROL_PERIOD_S * np.sum(off[1:])),
        "estimate_nan_s": float(CONTROL_PERIOD_S * np.sum(nan_estimate)),
        # Series at the control period (the plots and the recovery time use them); the JSON keeps
        # them decimated (SERIES_STEP_S), rounded to 0.1 um.
        "time": t.round(3).tolist(),
        "position_error_m": error.round(7).tolist(),
        "field_off": off.astype(int).tolist(),
        "x": true[:, 0].round(7).tolist(),
        "y": true[:, 1].round(7).tolist(),
        "desired_x": desired[:, 0].round(7).tolist(),
        "desired_y": desired[:, 1].round(7).tolist(),
    }
    valid = command[:, COMMAND_VALID] > 0.5
    if case["kind"] == "source":
        on_failed = command[valid, COMMAND_SOURCE].astype(int) == case["source"]
        record["failed_source_command_fraction"] = float(on_failed.mean()) if valid.any() else 0.0
    if case["kind"] == "burst":
        start, end = case["start_s"], case["start_s"] + case["duration_s"]
        window = (t >= start) & (t < end)
        record["field_off_in_burst_s"] = float(CONTROL_PERIOD_S * np.sum(off[window]))
        record["estimate_nan_in_burst_s"] = float(CONTROL_PERIOD_S * np.sum(nan_estimate[window]))
        record["error_at_burst_start_m"] = float(np.interp(start, t, error))
        record["error_at_burst_end_m"] = float(np.interp(end, t, error))
        after = (t >= end) & (t <= end + AFTER_BURST_S)
        record["max_error_after_burst_m"] = float(error[after].max()) if after.any() else None
        record["drift_in_burst_m"] = float(
            np.hypot(
                np.interp(end, t, true[:, 0]) - np.interp(start, t, true[:, 0]),
                np.interp(end, t, true[:, 1]) - np.interp(start, t, true[:, 1]),
            )
        )
    del run, logs
    gc.collect()
    return record


def _case_of(job: dict) -> dict:
    return {"case": job["case"]}


def run_all(jobs: list[dict], args) -> list[dict]:
    """Runs (or reuses) the jobs' trials through the sweep runner."""
    results = scenario_trials(NAME, __name__, jobs, args, SCENARIO, ("case", "seed"), _case_of)
    for r in results:
        print(
            f"  {case_label(r['case'])} seed {r['seed']}: "
            f"{1e3 * r['mean_position_error_m']:.1f} mm, field off {r['field_off_s']:.0f} s, "
            f"{'ok' if r['completed'] else 'WALL'}"
        )
    return results


def case_label(case: dict) -> str:
    if case["kind"] == "none":
        return "no fault"
    if case["kind"] == "source":
        return (
            f"source {case['source']} failed, controller {'knows' if case['knows'] else 'unaware'}"
        )
    return f"camera: {case['label']}"


def add_recovery(results: list[dict]) -> None:
    """Recovery time of each burst trial against the no-fault trial of the same seed."""
    baselines = {r["seed"]: r for r in results if r["case"]["kind"] == "none"}
    for r in results:
        if r["case"]["kind"] != "burst" or r["seed"] not in baselines:
            continue
        base = baselines[r["seed"]]
        t = np.array(r["time"])
        error = np.array(r["position_error_m"])
        end = r["case"]["start_s"] + r["case"]["duration_s"]
        # "Normal" error: the no-fault trial's 90th percentile (paths of two noisy runs differ by a
        # few mm anyway, so a pointwise comparison would never call them the same again).
        normal = float(np.percentile(base["position_error_m"], RECOVERY_PERCENTILE))
        window = np.flatnonzero((t >= end) & (t <= end + AFTER_BURST_S))
        r["normal_error_m"] = normal
        if window.size == 0:
            r["recovery_time_s"] = None  # the trial ended before the burst did
            continue
        peak = window[int(np.argmax(error[window]))]
        if error[peak] <= normal:
            r["recovery_time_s"] = 0.0
            continue
        back = np.flatnonzero((np.arange(t.size) > peak) & (error <= normal))
        r["recovery_time_s"] = float(t[back[0]] - end) if back.size else None


def _decimated(record: dict) -> dict:
    """A trial for the JSON: the series every SERIES_STEP_S, without the paths."""
    step = max(1, int(round(SERIES_STEP_S / CONTROL_PERIOD_S)))
    series = ("time", "position_error_m", "field_off")
    result = {k: v for k, v in record.items() if k not in ("x", "y", "desired_x", "desired_y")}
    for key in series:
        result[key] = record[key][::step]
    return result


def summarise(results: list[dict]) -> dict:
    groups: dict[str, list[dict]] = {}
    for r in results:
        groups.setdefault(case_label(r["case"]), []).append(r)
    table = {}
    for label, trials in groups.items():

        def mean(key, scale=1.0, trials=trials):
            values = [t[key] for t in trials if t.get(key) is not None]
            return float(np.mean(values) * scale) if values else None

        table[label] = {
            "trials": len(trials),
            "failures": int(sum(not t["completed"] for t in trials)),
            "mean_position_error_mm": mean("mean_position_error_m", 1e3),
            "max_position_error_mm": mean("max_position_error_m", 1e3),
            "mean_orientation_error_deg": mean("mean_orientation_error_rad", np.degrees(1.0)),
            "saturation_fraction": mean("saturation_fraction"),
            "field_off_s": mean("field_off_s"),
            "estimate_nan_s": mean("estimate_nan_s"),
            "failed_source_command_fraction": mean("failed_source_command_fraction"),
            "field_off_in_burst_s": mean("field_off_in_burst_s"),
            "error_at_burst_end_mm": mean("error_at_burst_end_m", 1e3),
            "max_error_after_burst_mm": mean("max_error_after_burst_m", 1e3),
            "drift_in_burst_mm": mean("drift_in_burst_m", 1e3),
            "recovery_time_s": mean("recovery_time_s"),
        }
    return table


def plot(results: list[dict], sources: list[int], path: Path) -> None:
    fig, axes = plt.subplots(2, 2, figsize=(13, 10))
    # (a) error per failed source
    ax = axes[0, 0]
    base = [r for r in results if r["case"]["kind"] == "none"]
    if base:
        level = 1e3 * np.mean([r["mean_position_error_m"] for r in base])
        ax.axhline(level, color="k", ls="--", lw=1, label=f"no fault ({level:.1f} mm)")
    for knows, colour, shift in ((True, "tab:blue", -0.12), (False, "tab:red", 0.12)):
        for s in sources:
            trials = [
                r
                for r in results
                if r["case"]["kind"] == "source"
                and r["case"]["source"] == s
                and r["case"]["knows"] == knows
            ]
            key = "mean_position_error_m"
            trials_range(ax, s + shift, trials, key, 1e3, colour, "k", marker="o", zorder=3)
        ax.scatter([], [], c=colour, label="controller knows" if knows else "controller unaware")
    ax.scatter([], [], c="k", label="hit a wall")
    ax.set_xticks(sources)
    ax.set_xticklabels([f"source {s} failed" for s in sources])
    ax.set_xlim(min(sources) - 0.6, max(sources) + 0.6)
    ax.set_yscale("log")
    ax.set_ylabel("mean position error (mm)")
    ax.set_title("(a) one failed source (copper sphere, square, 3 seeds)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    # (b) paths with one failed source, seed 0
    ax = axes[0, 1]
    shown = 2 if 2 in sources else sources[0]
    for knows, colour in ((True, "tab:blue"), (False, "tab:red")):
        for r in results:
            c = r["case"]
            if c["kind"] == "source" and c["source"] == shown and c["knows"] == knows:
                if r["seed"] == 0:
                    label = f"{case_label(c)}" + ("" if r["completed"] else " (hit a wall)")
                    ax.plot(r["x"], r["y"], color=colour, lw=1.2, label=label)
    if base:
        ax.plot(base[0]["desired_x"], base[0]["desired_y"], "k--", lw=1, label="desired")
    from eddy_drake.scenario.build import source_layout

    layout = source_layout(load({})).positions
    for k, p in enumerate(layout):
        ax.scatter(
            *p[:2],
            marker="s",
            s=120,
            c="0.6" if k == shown else "tab:orange",
            edgecolors="k",
            zorder=3,
        )
        ax.annotate(
            f"{k}" + (" (failed)" if k == shown else ""),
            p[:2],
            textcoords="offset points",
            xytext=(6, 6),
            fontsize=8,
        )
    ax.add_patch(plt.Rectangle((-0.15, -0.15), 0.3, 0.3, fill=False, color="0.3", lw=1.5))
    ax.add_patch(plt.Rectangle((-0.11, -0.11), 0.22, 0.22, fill=False, color="tab:red", ls=":"))
    tank_axes(ax)
    ax.set_title(f"(b) source {shown} failed, seed 0")
    ax.legend(fontsize=7, loc="upper center")
    # (c) error around the bursts
    ax = axes[1, 0]
    colours = ("tab:green", "tab:purple", "tab:orange")
    bursts = [r for r in results if r["case"]["kind"] == "burst" and r["seed"] == 0]
    start = bursts[0]["case"]["start_s"] if bursts else 0.0
    window = (start - 100.0, start + 120.0 + AFTER_BURST_S)
    for r in base[:1]:
        t = np.array(r["time"])
        keep = (t >= window[0]) & (t <= window[1])
        ax.plot(t[keep], 1e3 * np.array(r["position_error_m"])[keep], "k", lw=1, label="no fault")
    for r, colour in zip(bursts, colours, strict=False):
        t = np.array(r["time"])
        keep = (t >= window[0]) & (t <= window[1])
        ax.plot(
            t[keep],
            1e3 * np.array(r["position_error_m"])[keep],
            color=colour,
            lw=1.2,
            label=f"{r['case']['label']}: field off {r['field_off_in_burst_s']:.0f} s",
        )
        off = np.array(r["field_off"], dtype=bool) & keep
        ax.scatter(
            t[off], np.full(off.sum(), -0.3 - 0.3 * colours.index(colour)), s=2, color=colour
        )
    ax.axvline(start, color="0.5", ls=":")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position error (mm)")
    ax.set_title(f"(c) camera dropout bursts from t = {start:.0f} s (dots below 0: field off)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    # (d) drift during the 30 s burst
    ax = axes[1, 1]
    for r, colour in zip(bursts, colours, strict=False):
        t = np.array(r["time"])
        keep = (t >= start - 60.0) & (t <= start + r["case"]["duration_s"] + 120)
        ax.plot(
            1e3 * np.array(r["x"])[keep],
            1e3 * np.array(r["y"])[keep],
            color=colour,
            lw=1.2,
            label=r["case"]["label"],
        )
        off = np.array(r["field_off"], dtype=bool) & keep
        ax.scatter(1e3 * np.array(r["x"])[off], 1e3 * np.array(r["y"])[off], s=6, color=colour)
    for r in base[:1]:
        t = np.array(r["time"])
        keep = (t >= start - 60.0) & (t <= start + 240.0)
        ax.plot(
            1e3 * np.array(r["desired_x"])[keep],
            1e3 * np.array(r["desired_y"])[keep],
            "k--",
            lw=1,
            label="desired",
        )
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("(d) paths around the bursts (dots: field off), seed 0")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.suptitle("Faults (beyond the paper): copper sphere, square task, known object")
    save_figure(fig, path, dpi=110)


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, "source 0 and one burst, 1 seed")
    parser.add_size("--seeds", 1, 3, "trials per case")
    parser.add_size("--duration", 1060.0, 2400.0, "s per trial")
    parser.add_argument("--burst-start", type=float, default=BURST_START_S, help="s")
    args = parser.parse_args(argv)
    seeds, duration = args.seeds, args.duration
    sources = [0] if args.quick else [0, 1, 2, 3]
    bursts = BURSTS[:1] if args.quick else BURSTS

    cases = [{"kind": "none"}]
    cases += [{"kind": "source", "source": s, "knows": k} for s in sources for k in (True, False)]
    cases += [
        {
            "kind": "burst",
            "label": label,
            "start_s": args.burst_start,
            "duration_s": d,
            "probability": p,
        }
        for label, d, p in bursts
    ]
    jobs = [
        {"case": c, "seed": seed, "overrides": overrides(c, seed, duration)}
        for c in cases
        for seed in range(seeds)
    ]
    print(f"{NAME}: {len(jobs)} trials of {duration:.0f} s on {args.workers} workers", flush=True)
    results = run_all(jobs, args)
    add_recovery(results)
    table = summarise(results)

    args.out.mkdir(parents=True, exist_ok=True)
    plot(results, sources, args.out / f"{NAME}.png")
    report = {
        "description": "faults (beyond the paper): one failed source (controller knows / unaware) "
        "and camera dropout bursts (stale-pose interlock), copper sphere square task",
        "settings": {
            "scenario": SCENARIO,
            "duration_s": duration,
            "seeds": seeds,
            "log_period_s": CONTROL_PERIOD_S,
            "burst_start_s": args.burst_start,
            "bursts": [list(b) for b in bursts],
            "after_burst_window_s": AFTER_BURST_S,
            "recovery_percentile_of_no_fault_error": RECOVERY_PERCENTILE,
            "quick": args.quick,
        },
        "summary": table,
        "trials": [_decimated(r) for r in results],
    }
    write_json(args.out / f"{NAME}.json", report)
    for label, row in table.items():
        extra = ""
        if row["failed_source_command_fraction"] is not None:
            extra = f", on the dead source {100 * row['failed_source_command_fraction']:.0f} %"
        if row["field_off_in_burst_s"] is not None:
            extra = (
                f", off in burst {row['field_off_in_burst_s']:.0f} s, end-of-burst error "
                f"{row['error_at_burst_end_mm']:.1f} mm, recovery {row['recovery_time_s']}"
            )
        print(
            f"{label:>42}: {row['mean_position_error_mm']:.1f} mm (max "
            f"{row['max_position_error_mm']:.1f}), {row['mean_orientation_error_deg']:.1f} deg, "
            f"fail {row['failures']}/{row['trials']}, field off {row['field_off_s']:.0f} s{extra}"
        )
    return report


if __name__ == "__main__":
    main()
