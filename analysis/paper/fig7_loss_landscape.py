"""Fig. 7 (§5.3): the acceleration loss L_a (Eq. 20) and the wrench loss L_w (Eq. 21) over the radius.

The paper's setting: 6-DOF microgravity, six equidistant sources, the wrench controller (Eq. 17),
a known copper sphere (r = 0.02 m, sigma = 5.8e7 S/m), both losses evaluated in batch over the data
of one simulated trial with sigma known and r swept over [0.001, 0.1] m.  The paper finds a single
minimum of L_a, at the true radius, and a global minimum of L_w at r -> 0 (both the wrench and
M(lambda) vanish), with a wide region where L_w's gradient points there.

Here the trial is ``regulate_6dof_6_sources`` with ``controller.policy: wrench``, the estimator
disabled at the true parameters, and the PD's nominal mass matrix set to the sphere's (the default,
0.45 kg and 7.2e-4 kg m^2, is the tank's raft; with it the 6-DOF wrench loop is unstable).  The
logs are taken at the control period and turned into ``IdentificationData``: row j is the state
the controller saw at t_j and the command it computed then (found by its time stamp, since a
logger at t_{j+1} shows the command held during [t_j, t_{j+1})).

Two data sources: the simulator's true state (noise-free, Eq. 20 as written, horizon 1) and the
pose tracker's estimate as the adaptive estimator sees it (after the tracker's window has filled,
with the scenario's acceleration horizon).  The model is the world's Table 1 set (so the "true"
radius is the truth of the data; for the exact world, the default, Eq. 1 fitted to physics); the
controller's set is evaluated too and reported.

This module also holds the helpers the other identification scripts (fig8, fig9) share.

    python -m analysis.paper.fig7_loss_landscape [--quick] [--out analysis/results]
"""

from __future__ import annotations

import dataclasses
import gc
import time
import warnings

import numpy as np
from scipy.optimize import minimize_scalar

from analysis.common.figures import save_figure
from analysis.common.results import write_outputs
from analysis.common.runner import experiment_parser, scenario_trial, trial_logs
from eddy_drake.common.layouts import (
    COMMAND_DIPOLE,
    COMMAND_PSI,
    COMMAND_SOURCE,
    COMMAND_TIME,
    COMMAND_VALID,
    COMMAND_XI,
    POSITION,
    VELOCITY,
)
from eddy_drake.estimation.data import IdentificationData, ModelSpec, to_scaled
from eddy_drake.estimation.losses import (
    PreparedBatch,
    acceleration_loss,
    prepare_batch,
    unit_magnitudes,
    wrench_loss,
)
from eddy_drake.physics.objects import material, sphere_mass_matrix_diagonal
from eddy_drake.physics.wrench_model import omega_hat_from_angles
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import Scenario

NAME = "fig7_loss_landscape"
SCENARIO = "regulate_6dof_6_sources"


# ---------------------------------------------------------------------------------------------
# Shared helpers (also used by fig8_sysid_robustness and fig9_adaptive_spheres).
# ---------------------------------------------------------------------------------------------


def run_logged_trial(scenario: Scenario, duration_s: float | None = None):
    """Runs ``scenario`` and returns (run, logs) with the logs as arrays (eddy_drake.runs.summary).

    The FITPACK smoothing of the tracker warns when a window is nearly a straight line; that is
    expected on slow motion and is silenced here.
    """
    from eddy_drake.diagrams.simulation import run_simulation
    from eddy_drake.runs.summary import collect_logs

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        run = run_simulation(scenario, duration_s=duration_s)
    logs = collect_logs(run)
    gc.collect()  # Drake objects are invisible to the GC's heuristics
    return run, logs


def identification_data_from_logs(
    logs: dict, scenario: Scenario, *, state_log: str = "estimated_state", start_time_s: float = 0.0
) -> IdentificationData:
    """The (state, command) samples of a trial logged at the control period, Eq. 20's rows.

    Row j holds the state ``logs[state_log]`` at t_j and the command computed at t_j (the logged
    command whose time stamp is t_j; a logger at t_{j+1} shows it, since it was held during
    [t_j, t_{j+1})).  Rows before ``start_time_s``, rows with a NaN state and commands that are
    invalid or name no source are marked unusable.

    Raises:
        ValueError: if the log period is not the controller's period (``simulation.log_period_s``).
    """
    times = np.asarray(logs["time"], dtype=float)
    period = scenario.controller.period_s
    if times.size < 2 or not np.allclose(np.diff(times), period, rtol=0.0, atol=1e-6 * period):
        raise ValueError(
            f"logs: expected samples every controller.period_s = {period} s "
            f"(set simulation.log_period_s to it)"
        )
    states = np.asarray(logs[state_log], dtype=float)
    commands = np.asarray(logs["command"], dtype=float)
    sources = scenario_build.source_layout(scenario).positions
    count = times.size
    rows = np.full((count, commands.shape[1]), np.nan)
    stamps = commands[:, COMMAND_TIME]
    slot = np.rint((stamps - times[0]) / period).astype(int)
    on_grid = (
        (commands[:, COMMAND_VALID] > 0.5)
        & (slot >= 0)
        & (slot < count)
        & (np.abs(times[0] + slot * period - stamps) < 1e-3 * period)
    )
    rows[slot[on_grid]] = commands[on_grid]
    index = rows[:, COMMAND_SOURCE]
    command_valid = (
        np.isfinite(index) & (np.nan_to_num(index, nan=-1.0) >= 0) & (index < len(sources))
    )
    source_index = np.where(command_valid, np.nan_to_num(index), 0).astype(int)
    axes = omega_hat_from_angles(
        np.nan_to_num(rows[:, COMMAND_PSI]), np.nan_to_num(rows[:, COMMAND_XI])
    )
    state_valid = np.isfinite(states).all(axis=1) & (times >= start_time_s - 1e-9)
    return IdentificationData(
        positions=states[:, POSITION],
        velocities=states[:, VELOCITY],
        source_positions=sources[source_index],
        omega_hats=axes,
        dipole_strengths=np.nan_to_num(rows[:, COMMAND_DIPOLE]),
        valid=state_valid,
        dt=period,
        command_valid=command_valid,
    )


def true_parameters(scenario: Scenario) -> tuple[float, float]:
    """(r, sigma) of the scenario's sphere."""
    shape = scenario.object.shape
    return float(shape.radius), float(material(shape.material).conductivity)


def predicted_accelerations(params, batch: PreparedBatch, spec: ModelSpec):
    """M(lambda)^-1 (w + drag) for every row of a prepared batch, (P, 6) (Eqs. 19-20)."""
    magnitudes, _ = unit_magnitudes(to_scaled(params), spec, derivatives=False)
    mass = spec.added_mass_diagonal + sphere_mass_matrix_diagonal(params[0], spec.density)
    return (batch.basis @ magnitudes + batch.drag) / mass


def local_minima(radii, values, refine) -> list[dict]:
    """Grid points lower than both neighbours (an end counts if lower than its one neighbour);
    interior ones refined by ``refine(low, high) -> (radius, value)``."""
    padded = np.concatenate([[np.inf], values, [np.inf]])
    minima = []
    for k in np.flatnonzero((values < padded[:-2]) & (values <= padded[2:])):
        at_bound = k in (0, len(radii) - 1)
        if at_bound:
            radius, value = float(radii[k]), float(values[k])
        else:
            radius, value = refine(radii[k - 1], radii[k + 1])
        minima.append({"radius_m": radius, "loss": value, "at_bound": bool(at_bound)})
    return minima


# ---------------------------------------------------------------------------------------------
# The experiment.
# ---------------------------------------------------------------------------------------------


#: The world's member of the Eq. 1 family: the Table 1 set it obeys, or, for a physical world
#: (the exact sphere, or its dipole order), Eq. 1 fitted to physics (``wrench_model``).
WORLD_MODEL_SET = {
    "exact": "physics_fit",
    "physics": "physics_fit",
    "fea": "fea",
    "experiment": "experiment",
}


def landscape_scenario(duration_s: float, world: str = "exact") -> Scenario:
    """The §5.3 trial: 6-DOF, six sources, wrench controller, known copper sphere."""
    base = load_scenario(SCENARIO)
    sphere = material(base.object.shape.material)
    mass = sphere_mass_matrix_diagonal(base.object.shape.radius, sphere.density)
    # The PD's nominal mass matrix is the known sphere's (the default is the tank's raft); the
    # logs are taken at the control period, Eq. 20's dt.
    text = f"""
object: {{truth_model: {world}}}
controller: {{policy: wrench, nominal_mass: {float(mass[0])!r}, nominal_inertia: {float(mass[3])!r}}}
estimator: {{enabled: false, initial_radius: {float(base.object.shape.radius)!r},
             initial_conductivity: {float(sphere.conductivity)!r}}}
simulation: {{log_period_s: {base.controller.period_s!r}, duration_s: {duration_s!r}}}
"""
    return load_scenario(SCENARIO, scenario_text=text)


def estimator_spec(scenario: Scenario) -> ModelSpec:
    """The adaptive estimator's ``ModelSpec`` of ``scenario`` (the control stack's, built without
    simulating)."""
    from pydrake.systems.framework import DiagramBuilder

    from eddy_drake.diagrams.control_stack import add_control_stack

    return add_control_stack(DiagramBuilder(), scenario).estimator.spec


def sweep(data, spec, radii, conductivity) -> dict:
    """Both losses over ``radii`` at fixed sigma, their minima and L_w's gradient sign."""
    batch = prepare_batch(data, spec)
    wrench_spec = dataclasses.replace(spec, loss="wrench")

    def losses(radius):
        params = (radius, conductivity)
        return (
            acceleration_loss(params, batch, spec),
            wrench_loss(params, batch, wrench_spec),
        )

    evaluations = [losses(r) for r in radii]
    acceleration = np.array([a.value for a, _ in evaluations])
    wrench = np.array([w.value for _, w in evaluations])
    wrench_slope = np.array([w.gradient[0] for _, w in evaluations])

    def refiner(loss_function, loss_spec):
        def refine(low, high):
            result = minimize_scalar(
                lambda log_r: loss_function((np.exp(log_r), conductivity), batch, loss_spec).value,
                bounds=(np.log(low), np.log(high)),
                method="bounded",
                options={"xatol": 1e-6},
            )
            return float(np.exp(result.x)), float(result.fun)

        return refine

    # L_w's gradient points toward r -> 0 where dL_w/dr > 0; the span of that region from r_min.
    toward_zero = wrench_slope > 0.0
    span = int(np.argmin(toward_zero)) if not np.all(toward_zero) else len(radii)
    return {
        "pairs": batch.count,
        "acceleration_loss": acceleration,
        "wrench_loss": wrench,
        "acceleration_minima": local_minima(radii, acceleration, refiner(acceleration_loss, spec)),
        "wrench_minima": local_minima(radii, wrench, refiner(wrench_loss, wrench_spec)),
        "wrench_gradient_toward_zero_up_to_m": float(radii[span - 1]) if span else None,
    }


def _summary(result, radii, true_radius) -> dict:
    truth_a = float(np.interp(np.log(true_radius), np.log(radii), result["acceleration_loss"]))
    truth_w = float(np.interp(np.log(true_radius), np.log(radii), result["wrench_loss"]))
    best_a = min(result["acceleration_minima"], key=lambda m: m["loss"])
    best_w = min(result["wrench_minima"], key=lambda m: m["loss"])
    return {
        "pairs": result["pairs"],
        "acceleration_global_minimum_m": best_a["radius_m"],
        "acceleration_minima": result["acceleration_minima"],
        "acceleration_loss_at_r_min_over_truth": float(result["acceleration_loss"][0] / truth_a),
        "wrench_global_minimum_m": best_w["radius_m"],
        "wrench_minima": result["wrench_minima"],
        "wrench_loss_at_r_min_over_truth": float(result["wrench_loss"][0] / truth_w),
        "wrench_gradient_toward_zero_up_to_m": result["wrench_gradient_toward_zero_up_to_m"],
    }


def plot(path, radii, cases, true_radius):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(cases), figsize=(5.2 * len(cases), 7.0), sharex=True)
    axes = np.atleast_2d(axes).reshape(2, len(cases))
    for column, case in enumerate(cases):
        for row, (key, label, symbol) in enumerate(
            [
                ("acceleration_loss", "acceleration loss (Eq. 20)", r"$\mathcal{L}_a$"),
                ("wrench_loss", "wrench loss (Eq. 21)", r"$\mathcal{L}_w$"),
            ]
        ):
            ax = axes[row, column]
            main, other = case["world"], case["controller"]
            ax.plot(radii, np.log(main[key]), color="tab:blue", lw=2, label="world's Eq. 1 set")
            ax.plot(
                radii,
                np.log(other[key]),
                color="0.55",
                lw=1,
                ls="--",
                label="controller's Eq. 1 set",
            )
            minima = main["acceleration_minima" if row == 0 else "wrench_minima"]
            best = min(minima, key=lambda m: m["loss"])
            for minimum in minima:
                ax.plot(
                    minimum["radius_m"],
                    np.log(minimum["loss"]),
                    "o",
                    ms=7,
                    mfc="tab:red" if minimum is best else "none",
                    mec="tab:red",
                )
            ax.axvline(true_radius, color="k", ls=":", lw=1.2, label=f"true r = {true_radius} m")
            ax.set_xscale("log")
            ax.set_ylabel(f"ln {symbol}")
            ax.set_title(
                f"{label}\n{case['title']}: min at r = {1e3 * best['radius_m']:.1f} mm", fontsize=10
            )
            ax.grid(alpha=0.3, which="both")
            if row == 1:
                ax.set_xlabel("sphere radius r (m), conductivity known")
            if row == 0 and column == 0:
                ax.legend(fontsize=8, loc="lower left")
    fig.suptitle(
        "Fig. 7: loss landscapes over r (6-DOF, 6 sources, wrench controller, copper r = 0.02 m)\n"
        "filled red: global minimum, hollow: other local minima",
        fontsize=11,
    )
    save_figure(fig, path)


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, "a 120 s trial and a coarse grid")
    parser.add_size("--duration", 120.0, 600.0, "trial length, s")
    parser.add_size("--points", 61, 241, "radii in the sweep")
    parser.add_argument(
        "--world", default="exact", choices=sorted(WORLD_MODEL_SET), help="object.truth_model"
    )
    args = parser.parse_args(argv)
    duration, points = args.duration, args.points
    scenario = landscape_scenario(duration, args.world)
    true_radius, conductivity = true_parameters(scenario)
    start = time.perf_counter()
    # The closed-loop trial through the runner (analysis.common.runner.trial_logs): a rerun reuses it.
    logs, trial = trial_logs(NAME, scenario_trial(SCENARIO, scenario), args)
    print(
        f"trial: {trial['simulated_s']:.0f} s simulated (or reused) in "
        f"{time.perf_counter() - start:.1f} s",
        flush=True,
    )
    base_spec = estimator_spec(scenario)
    radii = np.geomspace(*base_spec.radius_bounds, points)
    world_set = WORLD_MODEL_SET[scenario.object.truth_model]
    sources = [
        ("true_state", "simulator's true state, horizon 1 (Eq. 20)", "true_state", 0.0, 1),
        (
            "tracker",
            f"tracker's estimate, horizon {base_spec.acceleration_horizon}",
            "estimated_state",
            scenario.sensing.tracker_window_s,
            base_spec.acceleration_horizon,
        ),
    ]
    cases, report = [], {}
    for key, title, state_log, start_time, horizon in sources:
        data = identification_data_from_logs(
            logs, scenario, state_log=state_log, start_time_s=start_time
        )
        results = {}
        for role, coefficients in [("world", world_set), ("controller", base_spec.coefficients)]:
            spec = dataclasses.replace(
                base_spec, coefficients=coefficients, acceleration_horizon=horizon
            )
            results[role] = sweep(data, spec, radii, conductivity)
        cases.append({"title": title, **results})
        report[key] = {
            "description": title,
            "state_log": state_log,
            "start_time_s": start_time,
            "acceleration_horizon": horizon,
            "world_table_1_set": {
                "coefficients": world_set,
                **_summary(results["world"], radii, true_radius),
            },
            "controller_table_1_set": {
                "coefficients": base_spec.coefficients,
                **_summary(results["controller"], radii, true_radius),
            },
            "curves": {
                "world_acceleration_loss": results["world"]["acceleration_loss"].tolist(),
                "world_wrench_loss": results["world"]["wrench_loss"].tolist(),
                "controller_acceleration_loss": results["controller"]["acceleration_loss"].tolist(),
                "controller_wrench_loss": results["controller"]["wrench_loss"].tolist(),
            },
        }
        world = report[key]["world_table_1_set"]
        print(
            f"{key:10s} L_a minima at {[round(m['radius_m'], 5) for m in world['acceleration_minima']]}"
            f" (global {world['acceleration_global_minimum_m']:.5f} m), L_w global minimum at "
            f"{world['wrench_global_minimum_m']:.4f} m, L_w gradient toward r -> 0 up to "
            f"{world['wrench_gradient_toward_zero_up_to_m']} m",
            flush=True,
        )
    result = {
        "settings": {
            "scenario": SCENARIO,
            "overrides": "controller.policy wrench, nominal mass = the sphere's, estimator off at the truth",
            "duration_s": duration,
            "control_period_s": scenario.controller.period_s,
            "world_truth_model": scenario.object.truth_model,
            "world_model_set": world_set,
            "true_radius_m": true_radius,
            "known_conductivity": conductivity,
            "radii_m": radii.tolist(),
            "weights": base_spec.weights.tolist(),
            "quick": bool(args.quick),
        },
        "trial": {
            "mean_position_error_m": trial["mean_position_error_m"],
            "mean_orientation_error_rad": trial["mean_orientation_error_rad"],
            "saturation_fraction": trial["saturation_fraction"],
        },
        "data": report,
    }
    return write_outputs(
        args.out, NAME, result, lambda path: plot(path, radii, cases, true_radius), indent=2
    )


if __name__ == "__main__":
    main()
