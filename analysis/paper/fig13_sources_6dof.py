"""Fig. 13 (§5.6): adaptive 6-DOF inverse-dynamics control with the prior vs the number of sources.

An unknown copper sphere (r = 0.02 m; the estimator starts at r = 0.01 m, copper's sigma, with the
Eq. 25 prior) is moved from the shipped offset pose to the workspace origin frame by the
inverse-dynamics policy (Eq. 18) with 2, 3, 4, 5 or 6 sources equidistant from the centre, maximally
separated: the shipped ``regulate_6dof_{2,3,4,6}_sources`` scenarios, and 5 sources as
``regulate_6dof_4_sources`` with ``sources: {layout: {count: 5}}``.

Two errors, as in the figure:

* pose error: position distance and orientation angle of the true object from the origin frame
  (the goal);
* trajectory error: the same distances from a nominal trajectory in which the PD controller's
  requested acceleration is exactly induced: the PD law of ``eddy_drake.control.feedback.pd_acceleration``
  on the same reference, sampled and held at the controller's period (0.5 s) like the controller,
  integrated on a 6-DOF double integrator (world-frame angular velocity, q <- exp(omega dt) q, 10 ms
  steps) from the same initial pose at rest: the ideal closed loop.

A few seeds (sensor-noise realisations) per source count; the figure shows the mean and the
min-max range over seeds.  The JSON has, per count, the final and time-averaged errors (mean over
seeds, and per seed) and the final parameter estimates.

Usage: ``python -m analysis.paper.fig13_sources_6dof [--quick] [--seeds K] [--out DIR]``.
"""

from __future__ import annotations

import gc
from pathlib import Path

import numpy as np

from analysis.common.figures import plt, save_figure
from analysis.common.results import write_json
from analysis.common.runner import closed_loop, experiment_parser, scenario_trials
from eddy_drake.common import rotations
from eddy_drake.common.layouts import (
    ANGULAR_VELOCITY,
    LINEAR_VELOCITY,
    POSITION,
    QUATERNION,
    STATE_SIZE,
)
from eddy_drake.control.feedback import pd_acceleration
from eddy_drake.runs import metrics
from eddy_drake.scenario import build as scenario_build

NAME = "fig13_sources_6dof"
FULL_COUNTS = (2, 3, 4, 5, 6)
QUICK_COUNTS = (2, 6)
NOMINAL_STEP_S = 0.01
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def base_and_text(count: int, seed: int, duration_s: float | None = None) -> tuple[str, str]:
    """(base scenario, YAML override) of the §5.6 scenario with ``count`` sources and ``seed``."""
    if duration_s is None:
        text = f"simulation: {{seed: {seed}}}\n"
    else:
        text = f"simulation: {{seed: {seed}, duration_s: {duration_s}}}\n"
    if count == 5:
        text += "name: regulate_6dof_5_sources\nsources: {layout: {count: 5}}\n"
        return "regulate_6dof_4_sources", text
    return f"regulate_6dof_{count}_sources", text


def load(count: int, seed: int, duration_s: float | None = None):
    """The §5.6 scenario with ``count`` sources and simulation seed ``seed``."""
    from eddy_drake.scenario.loading import load_scenario

    base, text = base_and_text(count, seed, duration_s)
    return load_scenario(base, scenario_text=text)


def nominal_trajectory(scenario, times: np.ndarray, step_s: float = NOMINAL_STEP_S) -> np.ndarray:
    """The ideal closed loop's state (len(times), 13) at ``times`` (see the module docstring).

    The requested acceleration is recomputed at every control tick k T from the nominal state and
    the reference at k T and held until the next tick; within a step it is integrated exactly for
    the position and with q <- exp((omega + alpha dt / 2) dt) q for the orientation.
    """
    reference = scenario_build.reference_trajectory(scenario)
    gains = scenario_build.pd_gains(scenario)
    period = scenario.controller.period_s
    substeps = max(1, int(round(period / step_s)))
    dt = period / substeps
    state = np.zeros(STATE_SIZE)
    state[0:7] = scenario_build.initial_pose(scenario)
    horizon = float(times[-1])
    tick_times = np.arange(0.0, horizon + period, period)
    samples = np.empty((tick_times.size * substeps + 1, STATE_SIZE))
    sample_times = np.empty(tick_times.size * substeps + 1)
    row = 0
    for tick in tick_times:
        acceleration = pd_acceleration(state, reference.evaluate(tick), gains, planar=False)
        for j in range(substeps):
            samples[row] = state
            sample_times[row] = tick + j * dt
            row += 1
            linear, angular = acceleration[0:3], acceleration[3:6]
            velocity = state[LINEAR_VELOCITY].copy()
            omega = state[ANGULAR_VELOCITY].copy()
            state[POSITION] += velocity * dt + 0.5 * linear * dt * dt
            state[LINEAR_VELOCITY] += linear * dt
            turn = rotations.quaternion_from_rotation_vector((omega + 0.5 * angular * dt) * dt)
            state[QUATERNION] = rotations.quaternion_normalize(
                rotations.quaternion_multiply(turn, state[QUATERNION])
            )
            state[ANGULAR_VELOCITY] += angular * dt
    samples[row] = state
    sample_times[row] = tick_times[-1] + period
    samples, sample_times = samples[: row + 1], sample_times[: row + 1]
    index = np.clip(np.round(np.asarray(times) / dt).astype(int), 0, row)
    return samples[index]


def run_trial(scenario) -> dict:
    """One closed-loop trial and its errors (the sweep runner's trial function)."""
    run, logs = closed_loop(scenario)
    times = logs["time"]
    actual = logs["true_state"]
    nominal = nominal_trajectory(scenario, times)
    result = {
        "time": times.tolist(),
        "pose_position_error_m": metrics.position_error(actual[:, 0:3], 0.0 * actual[:, 0:3]),
        "pose_orientation_error_rad": metrics.orientation_error_angle(actual[:, 3:7], IDENTITY),
        "trajectory_position_error_m": metrics.position_error(actual[:, 0:3], nominal[:, 0:3]),
        "trajectory_orientation_error_rad": metrics.orientation_error_angle(
            actual[:, 3:7], nominal[:, 3:7]
        ),
        "nominal_final_position_error_m": float(np.linalg.norm(nominal[-1, 0:3])),
        "tracking": metrics.tracking_summary(times, actual, logs["desired_state"]),
        "final_parameters": logs["object_parameters"][-1].tolist(),
        "timing": {"wall_s": run.wall_time_s},
    }
    for key in list(result):
        if isinstance(result[key], np.ndarray):
            result[key] = result[key].tolist()
    del run, logs
    gc.collect()
    return result


def run_all(jobs: list[dict], args) -> list[dict]:
    """Runs (or reuses) the jobs' trials through the sweep runner."""
    for job in jobs:
        job["scenario"], job["overrides"] = base_and_text(
            job["count"], job["seed"], job["duration_s"]
        )
    return scenario_trials(NAME, __name__, jobs, args, labels=("count", "seed"))


ERROR_KEYS = (
    "pose_position_error_m",
    "pose_orientation_error_rad",
    "trajectory_position_error_m",
    "trajectory_orientation_error_rad",
)


def _time_mean(times, values) -> float:
    times, values = np.asarray(times), np.asarray(values)
    return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(times)) / (times[-1] - times[0]))


def summarise(results: list[dict], counts) -> dict:
    summary = {}
    for count in counts:
        rows = [r for r in results if r["count"] == count]
        block = {"seeds": [r["seed"] for r in rows]}
        for key in ERROR_KEYS:
            finals = np.array([r[key][-1] for r in rows])
            means = np.array([_time_mean(r["time"], r[key]) for r in rows])
            block[key] = {
                "final_mean": float(finals.mean()),
                "final_per_seed": finals.tolist(),
                "time_mean_mean": float(means.mean()),
                "time_mean_per_seed": means.tolist(),
            }
        block["tracking_mean_position_error_m"] = float(
            np.mean([r["tracking"]["mean_position_error"] for r in rows])
        )
        block["final_parameters_per_seed"] = [r["final_parameters"] for r in rows]
        block["nominal_final_position_error_m"] = rows[0]["nominal_final_position_error_m"]
        summary[f"{count}_sources"] = block
    return summary


def plot(results: list[dict], counts, path: Path) -> None:
    fig, axes = plt.subplots(2, 2, figsize=(12, 7.5), sharex=True)
    cmap = plt.get_cmap("viridis")
    panels = [
        (axes[0, 0], "pose_position_error_m", 1e3, "position error from goal (mm)"),
        (axes[0, 1], "pose_orientation_error_rad", np.degrees(1.0), "orientation error (deg)"),
        (axes[1, 0], "trajectory_position_error_m", 1e3, "position error from nominal (mm)"),
        (
            axes[1, 1],
            "trajectory_orientation_error_rad",
            np.degrees(1.0),
            "orientation error (deg)",
        ),
    ]
    for ax, key, scale, label in panels:
        for k, count in enumerate(counts):
            rows = [r for r in results if r["count"] == count]
            length = min(len(r["time"]) for r in rows)
            times = np.asarray(rows[0]["time"][:length])
            values = scale * np.array([r[key][:length] for r in rows])
            colour = cmap(k / max(1, len(counts) - 1))
            ax.plot(times, values.mean(axis=0), color=colour, lw=1.6, label=f"{count} sources")
            ax.fill_between(times, values.min(axis=0), values.max(axis=0), color=colour, alpha=0.2)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0, 0].set_title("pose error (to the origin frame)")
    axes[0, 1].set_title("pose error (to the origin frame)")
    axes[1, 0].set_title("trajectory error (to the ideal closed loop)")
    axes[1, 1].set_title("trajectory error (to the ideal closed loop)")
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    axes[0, 1].legend(fontsize=9)
    seeds = len({r["seed"] for r in results})
    fig.suptitle(
        "6-DOF adaptive inverse-dynamics control with prior, unknown copper sphere: "
        f"mean and range over {seeds} seed(s)",
        fontsize=11,
    )
    save_figure(fig, path)


def main(argv=None) -> Path:
    parser = experiment_parser(__file__, __doc__, "2 and 6 sources, 1 seed, 60 s")
    parser.add_size("--seeds", 1, 3, "seeds per source count")
    parser.add_size("--counts", QUICK_COUNTS, FULL_COUNTS, "source counts", type=int, nargs="+")
    parser.add_size("--duration", 60.0, None, "trial length, s")
    args = parser.parse_args(argv)
    counts, seeds, duration = tuple(args.counts), args.seeds, args.duration
    jobs = [
        {"count": count, "seed": seed, "duration_s": duration}
        for count in counts
        for seed in range(seeds)
    ]
    print(f"{NAME}: {len(jobs)} trials on {args.workers} workers", flush=True)
    results = run_all(jobs, args)
    summary = summarise(results, counts)
    args.out.mkdir(parents=True, exist_ok=True)
    png = args.out / f"{NAME}.png"
    plot(results, counts, png)
    scenario = load(counts[0], 0, duration)
    settings = {
        "counts": list(counts),
        "seeds": seeds,
        "trial_length_s": scenario.simulation.duration_s,
        "move_duration_s": scenario.trajectory.duration_s,
        "initial_position_m": scenario.trajectory.initial_position,
        "initial_rotation_vector": scenario.trajectory.initial_rotation_vector,
        "policy": scenario.controller.policy,
        "estimator": {
            "enabled": scenario.estimator.enabled,
            "initial_radius": scenario.estimator.initial_radius,
            "initial_conductivity": scenario.estimator.initial_conductivity,
            "prior_weight": scenario.estimator.prior_weight,
        },
        "truth": {
            "radius": scenario.object.shape.radius,
            "material": scenario.object.shape.material,
        },
        "nominal": "PD on the reference, sample-and-hold at the control period, double integrator",
    }
    payload = {"name": NAME, "settings": settings, "summary": summary, "trials": results}
    write_json(args.out / f"{NAME}.json", payload, rounded=True)
    for count in counts:
        block = summary[f"{count}_sources"]
        print(
            f"{count} sources: final pose error {1e3 * block['pose_position_error_m']['final_mean']:.2f}"
            f" mm / {np.degrees(block['pose_orientation_error_rad']['final_mean']):.2f} deg;"
            f" mean trajectory error"
            f" {1e3 * block['trajectory_position_error_m']['time_mean_mean']:.2f} mm /"
            f" {np.degrees(block['trajectory_orientation_error_rad']['time_mean_mean']):.2f} deg"
        )
    print(f"wrote {png}")
    return png


if __name__ == "__main__":
    main()
