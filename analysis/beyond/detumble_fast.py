"""Detumbling fast tumblers (0.5-5 rad/s) with the motion-induced response (the paper's §6).

The paper's model is quasistatic; §6 notes that rotation raises the braking torque.  The exact world
(``eddy_drake.physics.exact``) feeds the sphere's spin to its response: each azimuthal component of the field
about the spin axis is seen at w + m Omega.  Here, on ``detumble_6dof_6_sources`` (copper sphere
r = 2 cm at the centre of 6 sources at 0.1 m, ``controller.orientation_mode: detumble``), three ways:

* ``spin_aware``: the world with the spin term, and a controller whose one-source model is the
  paper's evaluated at the spin-shifted frequency f + |omega| / 2 pi (``controller.motion_induced``);
* ``quasistatic_controller``: the same world, the paper's quasistatic controller;
* ``world_at_rest``: the world without the spin term (``object.motion_induced: false``), the
  quasistatic controller (what the earlier detumbling results assumed).

Per trial: the time to cut |omega| by 90 % and the position drift (``analysis.beyond.detumble``'s metrics).
Fast tumbles need fast sensing: 50 Hz poses, a 0.3 s tracker window (a quadratic fit; the tracker
charts orientations within +-pi of its newest sample, so the window spans well under pi / |omega|),
a 0.1 s control period and the world's wrench held 0.05 s (choices, in ``FAST_SETTINGS``).

Also, without simulation: the braking torque of the counter-rotating field on a sphere spinning at
Omega, exact (with the spin) over exact (at rest), against the paper's model at the shifted
frequency over the same at f; and the translation term: a sphere moving at v through the field of
a source at rho sees it change at ~ v / rho, so the motion-induced part is ~ (d ln w / d ln f) *
v / (rho w) of the wrench, evaluated for the tank's and the 6-DOF tasks' reference speeds.

Usage: ``python -m analysis.beyond.detumble_fast [--quick] [--out DIR]``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.beyond.detumble import detumble_metrics
from analysis.common.figures import plt, save_figure
from analysis.common.results import write_json
from analysis.common.runner import closed_loop, experiment_parser, module_trial, run_trials
from eddy_drake.physics import exact, wrench_model
from eddy_drake.runs import metrics

NAME = "detumble_fast"
SCENARIO = "detumble_6dof_6_sources"
SPINS_RAD_S = (0.5, 1.0, 2.0, 3.5, 5.0)
AXES_PER_SPIN = 2
#: The paper's drive frequency, and (choice) a slow drive where 5 rad/s is 27 % of w.
FREQUENCIES_HZ = (15.0, 3.0)
CONFIGURATIONS = ("spin_aware", "quasistatic_controller", "world_at_rest")
LABELS = {
    "spin_aware": "world with spin, controller at f + |omega|/2pi",
    "quasistatic_controller": "world with spin, quasistatic controller",
    "world_at_rest": "world at rest (no spin term), quasistatic controller",
}
STYLES = {"spin_aware": "-", "quasistatic_controller": "--", "world_at_rest": ":"}
#: (choice) the fast loop: see the module docstring.
FAST_SETTINGS = {
    "rate_hz": 50.0,
    "tracker_window_s": 0.3,
    "tracker_method": "quadratic",
    "period_s": 0.1,
    "wrench_update_period_s": 0.05,
    "orientation_damping": 0.5,  # K_w: 90 % in ln(10) / 0.5 = 4.6 s if the torque were exact
}
RADIUS, COPPER, FREQUENCY_HZ, DISTANCE, DIPOLE = 0.02, 5.8e7, 15.0, 0.10, 40.0


def sample_axes(count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(count, 3))
    return axes / np.linalg.norm(axes, axis=1, keepdims=True)


def scenario_text(
    configuration: str, spin, duration_s: float, seed: int, frequency_hz: float = 15.0
) -> str:
    s = FAST_SETTINGS
    spin_text = f"[{spin[0]:.9g}, {spin[1]:.9g}, {spin[2]:.9g}]"
    world = "false" if configuration == "world_at_rest" else "true"
    controller = "true" if configuration == "spin_aware" else "false"
    return (
        f"sources: {{frequency_hz: {frequency_hz}}}\n"
        f"object: {{motion_induced: {world}}}\n"
        f"sensing: {{rate_hz: {s['rate_hz']}, tracker_window_s: {s['tracker_window_s']}, "
        f"tracker_method: {s['tracker_method']}}}\n"
        f"controller: {{period_s: {s['period_s']}, orientation_damping: "
        f"{s['orientation_damping']}, motion_induced: {controller}}}\n"
        f"trajectory: {{initial_angular_velocity: {spin_text}}}\n"
        f"simulation: {{duration_s: {duration_s}, seed: {seed}, log_period_s: 0.05, "
        f"wrench_update_period_s: {s['wrench_update_period_s']}}}\n"
    )


def run_trial(scenario) -> dict:
    """One trial (the sweep runner's trial function)."""
    run, logs = closed_loop(scenario)
    states = logs["true_state"]
    result = detumble_metrics(logs["time"], states)
    result["time_to_90_percent_interpolated_s"] = crossing_time(
        logs["time"], np.linalg.norm(states[:, 10:13], axis=1)
    )
    result.update(
        time=logs["time"].tolist(),
        spin_rad_s=np.linalg.norm(states[:, 10:13], axis=1).tolist(),
        position_drift_m=metrics.position_error(states[:, 0:3], states[0:1, 0:3]).tolist(),
        wall_s=run.wall_time_s,
    )
    return result


def crossing_time(times, spin, reduction: float = 0.1):
    """First time |omega| falls to reduction |omega_0|, interpolated in log |omega| between samples."""
    spin = np.asarray(spin, dtype=float)
    below = np.flatnonzero(spin <= reduction * spin[0])
    if below.size == 0:
        return None
    k = int(below[0])
    if k == 0:
        return float(times[0])
    a, b = np.log(spin[k - 1]), np.log(spin[k])
    target = np.log(reduction * spin[0])
    return float(times[k - 1] + (times[k] - times[k - 1]) * (a - target) / (a - b))


# ---------------------------------------------------------------------------------------------
# Without simulation: the spin's effect on the braking torque, and the translation term.


def braking_torque_ratios(spins, frequency_hz: float = FREQUENCY_HZ) -> dict:
    """Braking torque of the field turning against the spin: exact with the spin / exact at rest,
    and the paper's model ("experiment", Eq. 1) at f + Omega / 2 pi over at f (what the spin-aware
    controller assumes).  The source sits 0.1 m away on the spin's equator with its dipole turning
    about the spin axis: on a dipole's equator its field turns the other way (B ~ 3 (m.x)x - m)."""
    spin_axis = np.array([0.0, 0.0, 1.0])
    rho = np.array([DISTANCE, 0.0, 0.0])  # source -> sphere
    phasor = exact.rotating_phasor(DIPOLE, spin_axis)[None]
    at_rest = exact.sphere_wrench(
        rho, spin_axis, DIPOLE, RADIUS, COPPER, frequency_hz=frequency_hz
    )[5]
    paper_at_rest = wrench_model.sphere_wrench(
        rho,
        spin_axis,
        DIPOLE,
        RADIUS,
        COPPER,
        frequency_hz=frequency_hz,
        coefficients="experiment",
    )[5]
    exact_ratio, model_ratio, perpendicular_ratio = [], [], []
    for rate in spins:
        spinning = exact.sphere_wrench_from_phasors(
            rho,
            np.zeros((1, 3)),
            phasor,
            RADIUS,
            COPPER,
            frequency_hz=frequency_hz,
            angular_velocity=rate * spin_axis,
        )[5]
        exact_ratio.append(spinning / at_rest)
        shifted = wrench_model.sphere_wrench(
            rho,
            spin_axis,
            DIPOLE,
            RADIUS,
            COPPER,
            frequency_hz=frequency_hz + rate / (2 * np.pi),
            coefficients="experiment",
        )[5]
        model_ratio.append(shifted / paper_at_rest)
        # a field turning about an axis perpendicular to the spin: no torque along the spin at
        # rest; the spin's own braking torque, relative to the counter-rotating field's
        side = exact.sphere_wrench_from_phasors(
            rho,
            np.zeros((1, 3)),
            exact.rotating_phasor(DIPOLE, [0.0, 1.0, 0.0])[None],
            RADIUS,
            COPPER,
            frequency_hz=frequency_hz,
            angular_velocity=rate * spin_axis,
        )
        perpendicular_ratio.append(-side[5] / abs(at_rest))
    return {
        "spin_rad_s": list(map(float, spins)),
        "exact_spinning_over_at_rest": exact_ratio,
        "paper_model_shifted_over_at_f": model_ratio,
        "perpendicular_field_braking_over_counter_rotating_at_rest": perpendicular_ratio,
        "frequency_hz": frequency_hz,
        "geometry": "source 0.1 m from the sphere on the spin's equator, 40 A m^2, copper r = 2 cm",
    }


def translation_term() -> dict:
    """The motion-induced part of a translating sphere's wrench, ~ s * v / (rho w), s = d ln|w| /
    d ln f (a field varying on the scale rho, crossed at v, is seen to change at v / rho)."""
    from eddy_drake.scenario import build as scenario_build
    from eddy_drake.scenario.loading import load_scenario

    rows = []
    for name in (
        "square_copper_tank",
        "block_u_cuboid_tank",
        "regulate_6dof_4_sources",
    ):
        scenario = load_scenario(name)
        trajectory = scenario_build.reference_trajectory(scenario)
        times = np.linspace(trajectory.start_time, trajectory.end_time, 2000)
        states = np.array([trajectory.evaluate(t) for t in times])
        speed = float(np.max(np.linalg.norm(states[:, 7:10], axis=1)))
        positions = scenario_build.source_layout(scenario).positions
        distances = np.linalg.norm(states[:, None, :3] - positions[None], axis=2)
        rho = float(distances.min())
        ratios = []
        for scale in (0.999, 1.001):
            ratios.append(
                np.linalg.norm(
                    exact.sphere_wrench(
                        [rho, 0.0, 0.0],
                        [0.0, 0.0, 1.0],
                        40.0,
                        RADIUS,
                        COPPER,
                        frequency_hz=FREQUENCY_HZ * scale,
                    )[:3]
                )
            )
        sensitivity = float(np.log(ratios[1] / ratios[0]) / np.log(1.001 / 0.999))
        omega = 2 * np.pi * FREQUENCY_HZ
        rows.append(
            {
                "scenario": name,
                "max_reference_speed_m_s": speed,
                "closest_source_m": rho,
                "v_over_rho_rad_s": speed / rho,
                "dlnF_dlnf": sensitivity,
                "relative_motion_term": abs(sensitivity) * speed / (rho * omega),
            }
        )
    return {"drive_rad_s": 2 * np.pi * FREQUENCY_HZ, "rows": rows}


# ---------------------------------------------------------------------------------------------


def _mean(values):
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def summarise(results: list[dict]) -> dict:
    """Per drive frequency, configuration and |omega_0|: the means over the tumbles' axes."""
    summary = {}
    for frequency in sorted({r["frequency_hz"] for r in results}, reverse=True):
        by_configuration = {}
        for configuration in CONFIGURATIONS:
            block = {}
            for magnitude in sorted({r["spin_magnitude"] for r in results}):
                rows = [
                    r
                    for r in results
                    if r["configuration"] == configuration
                    and r["spin_magnitude"] == magnitude
                    and r["frequency_hz"] == frequency
                ]
                if not rows:
                    continue
                block[f"{magnitude:g}"] = {
                    "tumbles": len(rows),
                    "time_to_90_percent_s": _mean(
                        r["time_to_90_percent_interpolated_s"] for r in rows
                    ),
                    "never_reached_90_percent": sum(
                        r["time_to_90_percent_interpolated_s"] is None for r in rows
                    ),
                    "max_position_drift_m": float(max(r["max_position_drift_m"] for r in rows)),
                    "mean_max_position_drift_m": _mean(r["max_position_drift_m"] for r in rows),
                }
            by_configuration[configuration] = block
        summary[f"{frequency:g}_hz"] = by_configuration
    return summary


def plot(results, ratios, damping, path: Path) -> None:
    frequencies = sorted({r["frequency_hz"] for r in results}, reverse=True)
    fig, axes = plt.subplots(1, 2 + len(frequencies), figsize=(6 * (2 + len(frequencies)), 4.8))
    configurations = [c for c in CONFIGURATIONS if any(r["configuration"] == c for r in results)]
    colours = {
        "spin_aware": "C3",
        "quasistatic_controller": "C0",
        "world_at_rest": "0.4",
    }
    # t90 against |omega_0|, each drive frequency
    for k, frequency in enumerate(frequencies):
        ax = axes[k]
        for configuration in configurations:
            rows = [
                r
                for r in results
                if r["configuration"] == configuration and r["frequency_hz"] == frequency
            ]
            x = np.array([r["spin_magnitude"] for r in rows])
            y = np.array(
                [
                    np.nan
                    if r["time_to_90_percent_interpolated_s"] is None
                    else r["time_to_90_percent_interpolated_s"]
                    for r in rows
                ]
            )
            order = np.argsort(x, kind="stable")
            ax.plot(
                x[order],
                y[order],
                "o" + STYLES[configuration],
                color=colours[configuration],
                ms=4,
                lw=1,
                label=LABELS[configuration],
            )
        ax.axhline(np.log(10.0) / damping, color="k", lw=0.8, label="ideal ln(10) / K_w")
        ax.set_xlabel("|omega_0| (rad/s)")
        ax.set_ylabel("time to cut |omega| by 90 % (s)")
        ax.set_title(f"drive {frequency:g} Hz (each tumble)", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    ax = axes[len(frequencies)]
    for r in results:
        style = STYLES[r["configuration"]]
        ax.plot(
            r["time"],
            1e3 * np.asarray(r["position_drift_m"]),
            style,
            color=colours[r["configuration"]],
            lw=0.8,
            alpha=0.7,
        )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("distance from the start (mm)")
    ax.set_title("position held (every trial; colours as left)", fontsize=10)
    ax.grid(alpha=0.3)
    ax = axes[-1]
    for block, marker in zip(ratios, ("o", "s", "^"), strict=False):
        s_ = np.asarray(block["spin_rad_s"])
        f = block["frequency_hz"]
        ax.plot(
            s_,
            block["exact_spinning_over_at_rest"],
            marker + "-",
            label=f"exact, {f:g} Hz",
        )
        ax.plot(
            s_,
            block["paper_model_shifted_over_at_f"],
            marker + "--",
            label=f"paper's model at f + Omega/2pi, {f:g} Hz",
        )
    ax.set_xlabel("spin Omega (rad/s)")
    ax.set_ylabel("braking torque / at rest")
    ax.set_title("field turning against the spin, source 0.1 m", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.suptitle(
        "Detumbling fast tumblers with the motion-induced response (copper r = 2 cm, 6 sources)"
    )
    save_figure(fig, path, dpi=110)


def main(argv=None) -> Path:
    parser = experiment_parser(
        __file__, __doc__, "one tumble (5 rad/s) three ways at each drive frequency, 4 s"
    )
    parser.add_size("--duration", 4.0, 10.0, "trial length, s")
    parser.add_argument("--seed", type=int, default=11)
    args = parser.parse_args(argv)
    spins = (5.0,) if args.quick else SPINS_RAD_S
    per_spin = 1 if args.quick else AXES_PER_SPIN
    duration = args.duration
    axes = sample_axes(len(SPINS_RAD_S) * AXES_PER_SPIN, args.seed)
    jobs = []
    for frequency in FREQUENCIES_HZ:
        for magnitude in spins:
            for j in range(per_spin):
                k = SPINS_RAD_S.index(magnitude) * AXES_PER_SPIN + j
                for configuration in CONFIGURATIONS:
                    jobs.append(
                        (
                            configuration,
                            k,
                            magnitude,
                            (magnitude * axes[k]).tolist(),
                            frequency,
                        )
                    )
    print(
        f"{NAME}: {len(jobs)} trials of {duration:g} s on {args.workers} workers",
        flush=True,
    )
    trials = [
        module_trial(
            __name__,
            SCENARIO,
            scenario_text(configuration, spin, duration, k, frequency),
            k,
            {
                "configuration": configuration,
                "trial": k,
                "spin_magnitude": magnitude,
                "frequency_hz": frequency,
            },
        )
        for configuration, k, magnitude, spin, frequency in jobs
    ]
    results = run_trials(NAME, trials, args)
    ratios = [braking_torque_ratios(np.linspace(0.0, 5.0, 6), f) for f in FREQUENCIES_HZ]
    translation = translation_term()
    summary = summarise(results)
    args.out.mkdir(parents=True, exist_ok=True)
    png = args.out / f"{NAME}.png"
    plot(results, ratios, FAST_SETTINGS["orientation_damping"], png)
    settings = {
        "scenario": SCENARIO,
        "spins_rad_s": list(spins),
        "axes_per_spin": per_spin,
        "frequencies_hz": list(FREQUENCIES_HZ),
        "trial_length_s": duration,
        "fast_loop": FAST_SETTINGS,
        "ideal_time_to_90_percent_s": float(np.log(10.0) / FAST_SETTINGS["orientation_damping"]),
        "controller_coefficients": "experiment",
    }
    payload = {
        "name": NAME,
        "settings": settings,
        "summary": summary,
        "braking_torque": ratios,
        "translation": translation,
        "trials": results,
    }
    write_json(args.out / f"{NAME}.json", payload, rounded=True)
    for frequency, by_configuration in summary.items():
        for configuration, block in by_configuration.items():
            for spin, row in block.items():
                t90 = row["time_to_90_percent_s"]
                t90 = "never" if t90 is None else f"{t90:.3f} s"
                print(
                    f"{frequency:>6s} {configuration:24s} {spin:>4s} rad/s: t90 {t90}, max drift "
                    f"{1e3 * row['max_position_drift_m']:.2f} mm"
                )
    for row in translation["rows"]:
        print(
            f"translation {row['scenario']}: v {1e3 * row['max_reference_speed_m_s']:.3g} mm/s, "
            f"rho {row['closest_source_m']:.3g} m, relative term {row['relative_motion_term']:.2g}"
        )
    print(f"wrote {png}")
    return png


if __name__ == "__main__":
    main()
