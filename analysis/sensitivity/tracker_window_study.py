"""The pose tracker's window and warm start against the truth: accuracy and cost per fit.

The tracker (``eddy_drake.sensing.tracking``, §5.1's smoothing splines) fits the last ``window`` seconds of
samples at every control tick.  Its window trades noise against lag, and its cost grows with the
samples and knots in it: the 6-DOF §5.2 trials (Fig. 6) sense at 10 um / 0.1 mrad but had inherited
the base scenario's 20 s window, chosen for 0.5 mm; those fits were the largest part of a trial.  This
study records the tracker's inputs over one closed-loop trial (the sample window and the true state
at every fit; the loop runs with the scenario's own tracker), then replays the same windows through
trackers of other windows, cold (FITPACK's knot search from none at every fit) and warm (each fit
continues from the previous fit's knots, ``TrackerSettings.warm_start``), and compares the estimates
with the truth at the fit times.  Cases: one Fig. 6 trial (4 sources, continuous model, the pose of
``bench_simulation``), the default tank trial, and synthetic circles (noisy samples of a known
planar or 6-DOF motion, 8 seeds) that show where a warm start differs from a cold one.

    python -m analysis.sensitivity.tracker_window_study [--quick] [--out DIR] [--workers N] [--executor E]

Its two recorded trials run through the sweep runner (``OUT/sweeps/tracker_window_study/``; a rerun
reuses them); the circles run in this process.

Writes tracker_window_study.{json,png}.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from analysis.common.figures import save_figure
from analysis.common.results import compact
from analysis.common.runner import Trial, experiment_parser, run_trials, trial_function
from eddy_drake.common import layouts
from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.common.rotations import quaternion_from_yaw
from eddy_drake.sensing import tracking

NAME = "tracker_window_study"
WINDOWS_S = (3.0, 5.0, 10.0, 20.0)
#: The first fits are skipped: the recorded window (20 s) is filling.
SKIP_S = 20.0


def record_trial(scenario) -> dict:
    """Runs one closed-loop trial of ``scenario`` and returns, at every tracker fit, the window the
    tracker saw, the fit time and the true state then (arrays), with the tracker's settings."""
    from pydrake.common import RandomGenerator
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    from eddy_drake.diagrams.simulation import make_simulation, set_initial_conditions
    from eddy_drake.systems.pose_tracker import PoseTracker

    windows, times, truths = [], [], []
    root = {}
    original = PoseTracker._update

    def recording_update(self, context, discrete_state):
        # The event handler is bound when the tracker is built: patch the class first.
        window = discrete_state.get_vector(int(self._window_index)).get_value()
        windows.append(np.array(window))
        times.append(context.get_time())
        station_context = station.GetMyContextFromRoot(root["context"])
        truths.append(np.array(station.GetOutputPort("true_state").Eval(station_context)))
        return original(self, context, discrete_state)

    PoseTracker._update = recording_update
    try:
        sim = make_simulation(scenario, None)
    finally:
        PoseTracker._update = original
    station = sim.diagram.GetSubsystemByName("station")
    simulator = Simulator(sim.diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    root["context"] = simulator.get_mutable_context()
    sim.diagram.SetRandomContext(root["context"], RandomGenerator(scenario.simulation.seed))
    set_initial_conditions(sim, root["context"], scenario)
    simulator.Initialize()
    simulator.AdvanceTo(scenario.simulation.duration_s)
    settings = sim.diagram.GetSubsystemByName("pose_tracker").settings
    return {
        "windows": np.array(windows),
        "times": np.array(times),
        "truth": np.array(truths),
        "settings": settings,
    }


def trial(scenario) -> dict:
    """One recorded trial replayed through every window, cold and warm (the sweep runner's trial
    function: the windows stay in the worker; only the table comes back)."""
    recorded = record_trial(scenario)
    return {
        "scenario": scenario.name,
        "duration_s": scenario.simulation.duration_s,
        "fits": int(len(recorded["times"])),
        "recorded_window_s": recorded["settings"].window_duration,
        "replays": [
            replay(recorded, window, warm) for window in WINDOWS_S for warm in (False, True)
        ],
    }


def replay(recorded: dict, window_s: float, warm: bool) -> dict:
    """Root-mean-square errors of a tracker with this window (cold or warm) on the recorded fits,
    and its mean time per fit."""
    settings = dataclasses.replace(recorded["settings"], window_duration=window_s, warm_start=warm)
    knots = tracking.empty_knots(settings.capacity) if warm else None
    estimates = []
    start = time.perf_counter()
    for window, fit_time in zip(recorded["windows"], recorded["times"], strict=True):
        pose, velocity = tracking.estimate_state(
            window.reshape(settings.capacity, layouts.MEASUREMENT_SIZE), fit_time, settings, knots
        )
        estimates.append(np.concatenate([pose, velocity]))
    per_fit = (time.perf_counter() - start) / len(estimates)
    keep = recorded["times"] >= SKIP_S
    estimates, truth = np.array(estimates)[keep], recorded["truth"][keep]

    def rms(columns):
        return float(np.sqrt(np.mean(np.sum((estimates[:, columns] - truth[:, columns]) ** 2, 1))))

    return {
        "window_s": window_s,
        "warm_start": warm,
        "fit_us": 1e6 * per_fit,
        "position_rms_m": rms(layouts.POSITION),
        "velocity_rms_m_s": rms(layouts.LINEAR_VELOCITY),
        "angular_velocity_rms_rad_s": rms(layouts.ANGULAR_VELOCITY),
    }


def circle_errors(mode: str, radius: float, period: float, noise: float, seeds: int) -> dict:
    """Velocity RMS of a cold and a warm tracker (20 s window at 10 Hz, a fit every 0.5 s) on
    noisy samples of a circle of ``radius`` m per ``period`` s (yaw rate 0.05 rad/s)."""
    errors = {False: [], True: []}
    omega = 2.0 * np.pi / period
    times = np.arange(0.0, 80.0, 0.1)
    positions = np.column_stack(
        [radius * np.cos(omega * times), radius * np.sin(omega * times), np.zeros_like(times)]
    )
    velocities = radius * omega * np.column_stack([-np.sin(omega * times), np.cos(omega * times)])
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        noisy = positions + noise * rng.standard_normal(positions.shape)
        if mode == "planar":
            noisy[:, 2] = 0.0
        yaws = 0.05 * times + 10.0 * noise * rng.standard_normal(len(times))
        for warm in (False, True):
            settings = tracking.TrackerSettings(
                mode=mode,
                window_duration=20.0,
                capacity=204,
                position_noise_std=noise,
                angle_noise_std=10.0 * noise,
                warm_start=warm,
            )
            window = tracking.empty_window(settings.capacity)
            knots = tracking.empty_knots(settings.capacity) if warm else None
            squared = []
            for index, (sample_time, position, yaw) in enumerate(
                zip(times, noisy, yaws, strict=True)
            ):
                row = np.zeros(layouts.MEASUREMENT_SIZE)
                row[layouts.MEASUREMENT_TIME] = sample_time
                row[layouts.MEASUREMENT_VALID] = 1.0
                row[layouts.MEASUREMENT_POSITION] = position
                row[layouts.MEASUREMENT_QUATERNION] = quaternion_from_yaw(yaw)
                window, _ = tracking.append_measurement(window, row)
                if index % 5 or sample_time < SKIP_S:
                    continue
                _, velocity = tracking.estimate_state(window, sample_time, settings, knots)
                squared.append(np.sum((velocity[:2] - velocities[index]) ** 2))
            errors[warm].append(np.mean(squared))
    cold, warm = (float(np.sqrt(np.mean(errors[flag]))) for flag in (False, True))
    return {
        "mode": mode,
        "radius_m": radius,
        "period_s": period,
        "speed_m_s": radius * omega,
        "noise_m": noise,
        "seeds": seeds,
        "cold_velocity_rms_m_s": cold,
        "warm_velocity_rms_m_s": warm,
        "warm_over_cold": warm / cold,
    }


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = result["trials"]
    figure, axes = plt.subplots(1, len(cases), figsize=(5.5 * len(cases), 4.0), squeeze=False)
    for axis, (label, case) in zip(axes[0], cases.items(), strict=True):
        rows = case["replays"]
        for warm, marker in ((False, "o-"), (True, "s--")):
            chosen = [row for row in rows if row["warm_start"] == warm]
            windows = [row["window_s"] for row in chosen]
            axis.plot(
                windows,
                [1e6 * row["velocity_rms_m_s"] for row in chosen],
                marker,
                label=("warm" if warm else "cold") + " start: velocity RMS",
            )
        axis.set_xlabel("tracker window (s)")
        axis.set_ylabel("velocity error RMS (um/s)")
        axis.set_title(f"{label}\n(recorded with the {case['recorded_window_s']:.0f} s tracker)")
        twin = axis.twinx()
        twin.plot(
            [row["window_s"] for row in rows if not row["warm_start"]],
            [row["fit_us"] for row in rows if not row["warm_start"]],
            "k:",
            label="cold fit time",
        )
        twin.set_ylabel("time per fit, cold (us)")
        axis.legend(loc="upper left", fontsize=8)
    save_figure(figure, path)


def main(argv=None) -> Path:
    parser = experiment_parser(__file__, __doc__, "200 s trials, 2 seeds")
    args = parser.parse_args(argv)
    from analysis.paper import fig6_model_comparison as fig6

    trials = []
    for label, name, full_s in (
        ("§5.2 trial (Fig. 6; 10 um, 0.1 mrad)", "regulate_6dof_4_sources", 600.0),
        ("default tank trial (0.5 mm, 5 mrad)", "square_copper_tank", 1200.0),
    ):
        duration = 200.0 if args.quick else full_s
        if name == "regulate_6dof_4_sources":  # recorded with the 20 s window it had before
            text = fig6.scenario_text(
                4, "continuous", [0.02, -0.015, 0.01], [0.3, -0.2, 0.4], duration
            ).replace(f"tracker_window_s: {fig6.TRACKER_WINDOW_S}", "tracker_window_s: 20.0")
        else:
            text = f"simulation: {{duration_s: {duration}}}"
        trials.append(
            Trial(
                name,
                text,
                seed=0,
                function=trial_function(__name__, "trial"),
                labels={"case": label},
            )
        )
    result = {"windows_s": list(WINDOWS_S), "skip_s": SKIP_S, "trials": {}, "circles": []}
    for row in run_trials(NAME, trials, args):
        label = row.pop("case")
        result["trials"][label] = row
        print(f"\n{label}: {row['fits']} fits")
        print("window s | start | fit us | position RMS um | velocity RMS um/s | omega RMS mrad/s")
        for replayed in row["replays"]:
            print(
                f"{replayed['window_s']:8.0f} | {'warm' if replayed['warm_start'] else 'cold':5s} | "
                f"{replayed['fit_us']:6.0f} | {1e6 * replayed['position_rms_m']:15.1f} | "
                f"{1e6 * replayed['velocity_rms_m_s']:17.1f} | "
                f"{1e3 * replayed['angular_velocity_rms_rad_s']:16.2f}"
            )
    seeds = 2 if args.quick else 8
    print("\nsynthetic circles, 20 s window: velocity RMS, cold vs warm start")
    for mode, radius, period, noise in (
        ("planar", 0.02, 40.0, 1e-3),
        ("planar", 0.05, 20.0, 1e-3),
        ("6dof", 0.05, 20.0, 1e-3),
        ("planar", 0.02, 40.0, 1e-5),
        ("6dof", 0.02, 40.0, 1e-5),
    ):
        row = circle_errors(mode, radius, period, noise, seeds)
        result["circles"].append(row)
        print(
            f"{mode:6s} {1e3 * row['speed_m_s']:5.1f} mm/s, noise {1e6 * noise:6.0f} um: cold "
            f"{1e6 * row['cold_velocity_rms_m_s']:7.1f} um/s, warm "
            f"{1e6 * row['warm_velocity_rms_m_s']:7.1f} um/s ({row['warm_over_cold']:.2f}x)"
        )
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{NAME}.json"
    atomic_write_json(path, compact(result))
    plot(result, args.out / f"{NAME}.png")
    print(f"\nwrote {path}")
    return path


if __name__ == "__main__":
    main()
