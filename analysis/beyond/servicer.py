"""The servicer in orbit (§6): momentum conservation, station keeping, propellant.

The paper's §6: "the reaction force-torque on our field-generation system could be nontrivial to
compensate for ... it will presumably require some combination of station keeping using the
magnetic field sources ... and additional use of consumable gas thrusters".  The scenario is
``eddy_drake/scenario/scenarios/servicer_detumble.yaml``: a 12 kg servicer carrying 6 sources (an
octahedron at 0.1 m) detumbles an aluminium sphere (r = 25 mm, |omega_0| = 0.135 rad/s) at their
centre; every choice is commented there.  Configurations (one trial each):

* ``conserving``: thrusters off, the field's wrench evaluated at every integrator step
  (``wrench_update_period_s: 0``), RK3 at accuracy 1e-10: the total linear and angular momentum of
  both bodies, computed here from the logged states (sum m p_cm x v_cm + R I R^T omega, not
  Drake's), must stay constant; ``default_integrator``: the same at the scenario's accuracy 1e-4;
* ``free``: thrusters off, the servicer recoils freely, with the scenario's 0.25 s sample-and-hold
  of the wrench, whose held force keeps acting at each body's moving origin (its lever arm about
  a fixed point drifts within a hold, so angular momentum is not conserved at that order);
* ``inertial`` (the scenario): station keeping holds the servicer's initial pose;
* ``relative``: station keeping holds the standoff from the debris's *estimate*;
* ``fixed`` and ``immovable``: the sources fixed in the world, and a servicer of 1e12 kg: the
  debris's trajectories must agree (an independent check of the servicer's frame change);
* ``inertial_cancel``, ``inertial_assist``: the scenario with the station keeping's allocation
  (``station_keeping.allocation``: the field's reaction predicted from the command, cancelled, or
  counted where it pushes the PD's way).

The tow (``servicer_tow.yaml``: the debris towed 0.28 m, longer than the 0.1 m source cage):
``tow_fixed`` (station keeping ``inertial``: the sources stay where they started), ``tow_moving``
(the scenario: the servicer's pose planned online, ``servicer.planner``), and ``tow_moving_cancel``,
``tow_moving_assist`` (with the allocation).  Per tow trial also: the tracking error (max, RMS) and
the saturation fraction.

Per trial: time to detumble (|omega| <= 10 % of the start), the servicer's drift (position and
attitude), delta-V, propellant, coil energy (``eddy_drake.runs.summary.servicer_summary``), the
momentum drift series.

Usage: ``python -m analysis.beyond.servicer [--quick] [--out DIR]``.  Writes ``servicer.json``,
``servicer.png`` (the momentum check and the servicer's drift) and ``servicer_allocation.png``
(propellant against the allocation, and the tow's tracking error, fixed against moving sources).
"""

from __future__ import annotations

import gc
from pathlib import Path

import numpy as np

from analysis.common.figures import plt, save_figure
from analysis.common.results import write_json
from analysis.common.runner import closed_loop, experiment_parser, scenario_trials

NAME = "servicer"
SCENARIO = "servicer_detumble"
TOW = "servicer_tow"
NO_THRUSTERS = "servicer: {thrusters: null, station_keeping: null}\n"
UNHELD = "wrench_update_period_s: 0.0, "  # the wrench evaluated at every integrator step
#: name -> (YAML overrides, more simulation fields); the trial's duration is added to the latter.
CONFIGURATIONS = {
    "conserving": (NO_THRUSTERS + "simulator_config: {accuracy: 1.0e-10}\n", UNHELD),
    "default_integrator": (NO_THRUSTERS, UNHELD),
    "free": (NO_THRUSTERS, ""),  # the scenario's integrator and 0.25 s wrench hold
    "inertial": ("", ""),
    "relative": ("servicer: {station_keeping: {mode: relative}}\n", ""),
    "fixed": ("servicer: null\n", ""),
    "immovable": (
        "servicer: {thrusters: null, station_keeping: null, mass: 1.0e12, "
        "inertia: [1.0e12, 1.0e12, 1.0e12]}\n",
        "",
    ),
    "inertial_cancel": ("servicer: {station_keeping: {allocation: cancel}}\n", ""),
    "inertial_assist": ("servicer: {station_keeping: {allocation: assist}}\n", ""),
}
#: The tow's configurations (YAML overrides of servicer_tow.yaml).
TOW_CONFIGURATIONS = {
    "tow_fixed": "servicer: {planner: null, station_keeping: {mode: inertial}}\n",
    "tow_moving": "",
    "tow_moving_cancel": "servicer: {station_keeping: {allocation: cancel}}\n",
    "tow_moving_assist": "servicer: {station_keeping: {allocation: assist}}\n",
}
ALLOCATIONS = {
    "mission": ("inertial", "inertial_cancel", "inertial_assist"),
    "tow": ("tow_moving", "tow_moving_cancel", "tow_moving_assist"),
}
MOMENTUM_CHECKS = ("conserving", "default_integrator", "free")
MISSIONS = ("free", "inertial", "relative")
MOMENTUM_LABELS = {
    "conserving": "wrench at every step, accuracy 1e-10",
    "default_integrator": "wrench at every step, accuracy 1e-4",
    "free": "the scenario: wrench held 0.25 s, 1e-4",
}
COLOURS = {
    "conserving": "tab:blue",
    "default_integrator": "tab:orange",
    "free": "tab:red",
    "inertial": "tab:blue",
    "relative": "tab:green",
    "tow_fixed": "tab:red",
    "tow_moving": "tab:blue",
}


def total_momentum(scenario, debris_states, servicer_states):
    """(linear (N, 3), angular about the world origin (N, 3)) of both bodies from their logged
    states [p, q, v, omega] (world frame, body origins): sum m p_cm x v_cm + R I_cm R^T omega."""
    from eddy_drake.common import rotations
    from eddy_drake.scenario import build as scenario_build

    diagonal = scenario_build.rigid_object(scenario).mass_matrix_diagonal
    config = scenario.servicer
    bodies = [
        (debris_states, diagonal[0], np.diag(diagonal[3:6]), np.zeros(3)),
        (servicer_states, config.mass, config.inertia_matrix(), np.asarray(config.center_of_mass)),
    ]
    linear = np.zeros((len(debris_states), 3))
    angular = np.zeros_like(linear)
    for states, mass, inertia, center in bodies:
        rotation = rotations.quaternion_to_matrix(states[:, 3:7])
        omega = states[:, 10:13]
        lever = rotation @ center
        p_cm = states[:, 0:3] + lever
        v_cm = states[:, 7:10] + np.cross(omega, lever)
        spin = np.einsum("nij,jk,nlk,nl->ni", rotation, inertia, rotation, omega)
        linear += mass * v_cm
        angular += mass * np.cross(p_cm, v_cm) + spin
    return linear, angular


def run_trial(scenario) -> dict:
    """One trial (the sweep runner's trial function)."""
    from eddy_drake.runs.summary import servicer_summary

    run, logs = closed_loop(scenario)
    debris = logs["true_state"]
    result = {
        "time": logs["time"].tolist(),
        "spin_rad_s": np.linalg.norm(debris[:, 10:13], axis=1).tolist(),
        "debris_state": debris.tolist(),
        "timing": {"wall_s": run.wall_time_s},
    }
    if scenario.servicer is not None:
        from eddy_drake.runs import metrics

        servicer = logs["servicer_state"]
        valid = logs["command"][:, 4] > 0.5
        dipoles = np.where(valid, logs["command"][:, 1], 0.0)
        result["summary"] = servicer_summary(scenario, logs, dipoles)
        error = np.linalg.norm(debris[:, 0:3] - logs["desired_state"][:, 0:3], axis=1)
        result["tracking_error_m"] = error.tolist()
        result["summary"]["max_tracking_error_m"] = float(error.max())
        result["summary"]["rms_tracking_error_m"] = float(np.sqrt(np.mean(error**2)))
        result["summary"]["saturation_fraction"] = float(
            metrics.saturation_fraction(dipoles[valid], scenario.sources.max_dipole)
        )
        linear, angular = total_momentum(scenario, debris, servicer)
        # The debris's own momentum sets the scales: its initial spin momentum, and the largest
        # linear momentum it reached (both bodies start at rest: the total is zero).  A task
        # without a spin (the tow) has no angular scale: no drift series.
        spin_momentum = np.linalg.norm(angular[0])
        debris_mass = float(result["summary"]["debris_mass_kg"])
        exchanged = debris_mass * np.linalg.norm(debris[:, 7:10], axis=1).max()
        if spin_momentum > 0.0 and exchanged > 0.0:
            result["angular_momentum_drift"] = (
                np.linalg.norm(angular - angular[0], axis=1) / spin_momentum
            ).tolist()
            result["linear_momentum_drift"] = (
                np.linalg.norm(linear - linear[0], axis=1) / exchanged
            ).tolist()
        result["servicer_drift_m"] = np.linalg.norm(
            servicer[:, 0:3] - servicer[0, 0:3], axis=1
        ).tolist()
        if "propellant_used" in logs:
            result["propellant_kg"] = logs["propellant_used"][:, 0].tolist()
    del run, logs
    gc.collect()
    return result


def summarise(results: dict[str, dict]) -> dict:
    summary = {}
    for name, result in results.items():
        block = dict(result.get("summary", {}))
        if name in MOMENTUM_CHECKS:  # with thrusters the momentum changes by their impulse
            block["max_angular_momentum_drift"] = float(max(result["angular_momentum_drift"]))
            block["max_linear_momentum_drift"] = float(max(result["linear_momentum_drift"]))
        summary[name] = block
    fixed, immovable = (np.asarray(results[k]["debris_state"]) for k in ("fixed", "immovable"))
    count = min(len(fixed), len(immovable))
    summary["immovable_vs_fixed_max_state_difference"] = float(
        np.abs(fixed[:count] - immovable[:count]).max()
    )
    return summary


def _millimetre_series(ax, results, names, key, label_of, floor_m) -> None:
    """Each trial's series ``key`` (m) in mm on a log axis, labelled ``label_of(name, summary)``."""
    for name in names:
        result = results[name]
        ax.semilogy(
            result["time"],
            1e3 * np.maximum(np.asarray(result[key]), floor_m),
            color=COLOURS[name],
            lw=1.4,
            label=label_of(name, result["summary"]),
        )


def plot(results: dict[str, dict], path: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))
    for name in MOMENTUM_CHECKS:
        result = results[name]
        times = np.asarray(result["time"])
        drift = np.maximum(np.asarray(result["angular_momentum_drift"]), 1e-17)
        label = f"{MOMENTUM_LABELS[name]}: angular"
        axes[0].semilogy(times, drift, color=COLOURS[name], lw=1.4, label=label)
        linear = np.maximum(np.asarray(result["linear_momentum_drift"]), 1e-17)
        axes[0].semilogy(times, linear, color=COLOURS[name], lw=1.0, ls="--", label="linear")
    axes[0].axhline(1e-9, color="0.4", ls=":", lw=1.0, label="1e-9 (the test's bound)")
    axes[0].set_ylabel("|momentum - start| / scale")
    axes[0].set_title("total momentum of servicer + debris, thrusters off")

    def drift_label(name, block):
        label = f"{name}: dV {block.get('delta_v_m_s', 0.0):.2g} m/s"
        if "propellant_kg" in block:
            label += f", {1e6 * block['propellant_kg']:.3g} mg"
        return label

    _millimetre_series(axes[1], results, MISSIONS, "servicer_drift_m", drift_label, 1e-9)
    axes[1].set_ylabel("servicer's distance from its start (mm)")
    axes[1].set_title("servicer drift: free, and station kept by thrusters")
    for ax in axes:
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="lower right")
    fig.suptitle(
        "A 12 kg servicer with 6 sources detumbling an aluminium sphere (r = 25 mm)", fontsize=11
    )
    save_figure(fig, path)


def plot_allocation(results: dict[str, dict], path: Path) -> None:
    """Propellant against the allocation (mission and tow), and the tow's tracking error."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))
    width = 0.38
    for offset, (task, names) in zip((-width / 2, width / 2), ALLOCATIONS.items(), strict=True):
        propellant = [1e6 * results[n]["summary"].get("propellant_kg", 0.0) for n in names]
        x = np.arange(len(names)) + offset
        bars = axes[0].bar(x, propellant, width, label=task)
        axes[0].bar_label(bars, fmt="%.3g", fontsize=7)
    axes[0].set_xticks(np.arange(3), ["none", "cancel", "assist"])
    axes[0].set_yscale("log")
    axes[0].set_ylabel("propellant (mg)")
    axes[0].set_xlabel("station keeping's allocation")
    axes[0].set_title("propellant vs allocation")
    axes[0].legend(fontsize=8)

    def error_label(name, block):
        return (
            f"{name}: max {1e3 * block['max_tracking_error_m']:.3g} mm, "
            f"{1e6 * block.get('propellant_kg', 0.0):.3g} mg"
        )

    tows = ("tow_fixed", "tow_moving")
    _millimetre_series(axes[1], results, tows, "tracking_error_m", error_label, 1e-6)
    axes[1].set_xlabel("time (s)")
    axes[1].set_ylabel("debris position error (mm)")
    axes[1].set_title("the tow: fixed sources against sources that move")
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
    axes[1].legend(fontsize=7, loc="lower right")
    save_figure(fig, path)


def main(argv=None) -> Path:
    parser = experiment_parser(__file__, __doc__, "20 s trials")
    parser.add_size("--duration", 20.0, 120.0, "trial length, s")
    parser.add_size("--tow-duration", 40.0, 360.0, "tow trial length, s")
    args = parser.parse_args(argv)
    duration, tow_duration = args.duration, args.tow_duration
    jobs = [
        {
            "configuration": name,
            "scenario": SCENARIO,
            "overrides": text + f"simulation: {{{simulation}duration_s: {duration}}}\n",
            "seed": 0,
        }
        for name, (text, simulation) in CONFIGURATIONS.items()
    ]
    jobs += [
        {
            "configuration": name,
            "scenario": TOW,
            "overrides": text + f"simulation: {{duration_s: {tow_duration}}}\n",
            "seed": 0,
        }
        for name, text in TOW_CONFIGURATIONS.items()
    ]
    print(f"{NAME}: {len(jobs)} trials on {args.workers} workers", flush=True)
    rows = scenario_trials(NAME, __name__, jobs, args, None, ("configuration",))
    results = {row["configuration"]: row for row in rows}
    summary = summarise(results)
    args.out.mkdir(parents=True, exist_ok=True)
    png = args.out / f"{NAME}.png"
    plot(results, png)
    plot_allocation(results, args.out / f"{NAME}_allocation.png")
    for result in results.values():
        result.pop("debris_state", None)  # used above; the JSON keeps the series it plots
    payload = {
        "name": NAME,
        "settings": {
            "scenario": SCENARIO,
            "trial_length_s": duration,
            "tow_scenario": TOW,
            "tow_trial_length_s": tow_duration,
        },
        "summary": summary,
        "trials": results,
    }
    write_json(args.out / f"{NAME}.json", payload, rounded=True)
    for name, block in summary.items():
        print(f"{name}: {block}")
    print(f"wrote {png}")
    return png


if __name__ == "__main__":
    main()
