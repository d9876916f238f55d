"""§6 identifiability: density as a third parameter, the information of the loss, and persistent
excitation; their effect on the Fig. 8 basins and on the adaptive trials' parameter error.

Two studies on the exact world (``truth_model: exact``, the default truth):

1. **Basins (Fig. 8's question).**  A known copper sphere (r = 0.02 m) on the square under the
   wrench controller (Eq. 17, as in Fig. 8), estimator off, logged at the control period, once on
   the nominal reference and once with the persistent-excitation dither running throughout
   (``estimator.excitation`` with an infinite threshold: 3 mm circle, 0.1 rad yaw, 60 s a turn).
   On each record the batch problem (Eq. 22, ``batch.batch_identify``) starts from random
   points of the box, with the density fixed (the paper's two parameters) and free (three), on the
   full batch, on a mini-batch of the estimator's 25 windows, and on the mini-batch with Eq. 25's
   prior.  A start "reaches the global minimum" when its predicted accelerations differ from those
   of the full-batch optimum by less than ``fig8_sysid_robustness.EQUIVALENT_PREDICTION`` (5 %,
   relative Q-norm over the whole record), Fig. 8's criterion.  The information
   (``information.information``) of the full batch and of the mini-batch at the optimum is
   reported with it.
2. **Adaptive trials.**  The adaptive inverse-dynamics controller with the paper's weak
   initialisation (r = 0.01 m, copper sigma and density, prior) on the copper sphere and on the
   thin-walled aluminium box, four ways: density fixed or free, excitation off or on (the
   scenario's default threshold).  Parameter error: the median over the second half of the trial
   of |r - r_true| / r_true, |sigma - sigma_true| / sigma_true and |gamma - gamma_true| / gamma_true
   (sphere only; the box is no sphere) and, for both, of the translational mass error
   |M(r, gamma) + raft - M_true| / M_true, the number Eq. 19 feeds the controller; with the
   tracking error, the mini-batch information and the share of time the dither ran.  A
   sensitivity run gives the box gamma's bounds down to 200 kg/m^3 (a hollow object's equivalent
   density is below any metal's).

Shrunk to fit a CPU budget: records of ``--record`` s (default 400 s, the paper's
2400 s), 40 random starts (the paper's 100), adaptive trials of ``--duration`` s (default 600 s),
one seed.  Figures ``identifiability.png``; JSON ``identifiability.json``.

Usage: ``python -m analysis.sensitivity.identifiability [--quick] [--record S] [--duration S] [--starts N]``.
"""

from __future__ import annotations

import dataclasses
import functools
import gc
import json
import math
import warnings
from pathlib import Path

import numpy as np

from analysis.common.figures import plt, save_figure
from analysis.common.results import write_outputs
from analysis.common.runner import Trial, experiment_parser, run_trials, trial_function
from analysis.paper import fig14_nonspherical as fig14

NAME = "identifiability"
SCENARIO = "square_copper_tank"
TRUE_SPHERE = {"radius": 0.02, "conductivity": 5.8e7, "density": 8940.0}
ALWAYS_ON = 1e30  # an excitation threshold no information reaches: the dither runs throughout
PANELS = ("full", "minibatch", "minibatch_prior")
ADAPTIVE_OBJECTS = ("copper_sphere", "aluminum_box")
CONFIGS = (
    ("fixed", False, False),
    ("fixed+excitation", False, True),
    ("density", True, False),
    ("density+excitation", True, True),
)


# ---------------------------------------------------------------------------------------------
# 1. Basins.
# ---------------------------------------------------------------------------------------------


def record_overrides(dither: bool, record_s: float) -> dict:
    estimator = {
        "enabled": False,
        "initial_radius": TRUE_SPHERE["radius"],
        "initial_conductivity": TRUE_SPHERE["conductivity"],
    }
    if dither:
        estimator["excitation"] = {"enabled": True, "threshold": ALWAYS_ON}
    return {
        "controller": {"policy": "wrench"},
        "estimator": estimator,
        "simulation": {"log_period_s": 0.5, "duration_s": float(record_s)},
    }


def _predicted(params, batch, spec):
    from eddy_drake.estimation.data import to_scaled
    from eddy_drake.estimation.losses import unit_magnitudes
    from eddy_drake.physics.objects import sphere_mass_matrix_diagonal

    params = np.asarray(params, dtype=float)
    magnitudes, _ = unit_magnitudes(to_scaled(params), spec, derivatives=False)
    density = params[2] if params.size == 3 else spec.density
    mass = spec.added_mass_diagonal + sphere_mass_matrix_diagonal(params[0], density)
    return (batch.basis @ magnitudes + batch.drag) / mass * np.sqrt(spec.weights)


def basin_panel(results, full_batch, spec, best) -> dict:
    from analysis.paper.fig8_sysid_robustness import EQUIVALENT_PREDICTION

    reference = _predicted(best, full_batch, spec)
    final = np.array([r.params for r in results])
    difference = np.array(
        [
            np.linalg.norm(_predicted(p, full_batch, spec) - reference) / np.linalg.norm(reference)
            for p in final
        ]
    )
    lower, upper = spec.lower, spec.upper
    z = np.array([np.asarray(p) * np.array([1.0, 1e-9, 1e-5])[: len(p)] for p in final])
    span = upper - lower
    at_bound = np.any((z <= lower + 1e-9 * span) | (z >= upper - 1e-9 * span), axis=1)
    return {
        "fraction_in_global_minimum_region": float(np.mean(difference <= EQUIVALENT_PREDICTION)),
        "fraction_at_a_bound": float(np.mean(at_bound)),
        "median_prediction_difference": float(np.median(difference)),
        "final_parameters": np.round(final, 7).tolist(),
    }


def _information_summary(info) -> dict:
    return {
        "smallest_eigenvalue": info.smallest,
        "largest_eigenvalue": float(info.eigenvalues[-1]),
        "condition": info.condition if math.isfinite(info.condition) else None,
        "relative_std": [float(v) if math.isfinite(v) else None for v in info.relative_std],
    }


def run_basin_trial(
    scenario, *, starts: int, start_seed: int = 0, minibatch_start_s: float
) -> dict:
    """Logs a trial and runs the random-start identifications on it (sweep trial function)."""
    from analysis.paper.fig7_loss_landscape import identification_data_from_logs, run_logged_trial
    from analysis.paper.fig8_sysid_robustness import minibatch
    from eddy_drake.estimation.batch import batch_identify
    from eddy_drake.estimation.data import DEFAULT_DENSITY_BOUNDS, from_scaled
    from eddy_drake.estimation.information import information
    from eddy_drake.estimation.losses import prepare_batch

    run, logs = run_logged_trial(scenario)
    base = run.sim.stack.estimator.spec
    warm_up = max(scenario.sensing.tracker_window_s, scenario.estimator.start_time_s)
    data = identification_data_from_logs(logs, scenario, start_time_s=warm_up)
    rows = scenario.estimator.batch_size + base.acceleration_horizon
    mini_data = minibatch(data, int(round(minibatch_start_s / data.dt)), rows)
    rng = np.random.default_rng(start_seed)
    unit = rng.uniform(size=(starts, 3))
    path_error = None
    if "excitation_active" in logs:
        nominal = run.sim.stack.reference.trajectory.evaluate_many(logs["time"])
        path_error = float(
            np.max(np.linalg.norm(logs["desired_state"][:, :2] - nominal[:, :2], axis=1))
        )
    record = {
        "record_s": float(run.end_time),
        "mean_position_error_m": float(
            np.mean(
                np.linalg.norm(logs["true_state"][:, :3] - logs["desired_state"][:, :3], axis=1)
            )
        ),
        "max_dither_offset_m": path_error,
        "mean_dipole": float(np.mean(data.dipole_strengths[data.command_valid])),
        "models": {},
    }
    for model in ("fixed", "density"):
        spec = (
            dataclasses.replace(base, density_bounds=DEFAULT_DENSITY_BOUNDS)
            if model == "density"
            else base
        )
        n = spec.parameter_count
        initial = from_scaled(spec.lower + (spec.upper - spec.lower) * unit[:, :n])
        full = prepare_batch(data, spec)
        mini = prepare_batch(mini_data, spec)
        results = {}
        for panel, batch, prior in (
            ("full", full, 0.0),
            ("minibatch", mini, 0.0),
            ("minibatch_prior", mini, spec.prior_weight),
        ):
            results[panel] = [
                batch_identify(batch, spec, p, use_prior=prior > 0.0, prior_weight=prior)
                for p in initial
            ]
        best = min(results["full"], key=lambda r: r.loss).params
        record["models"][model] = {
            "full_batch_optimum": best.tolist(),
            "full_batch_windows": full.count,
            "minibatch_windows": mini.count,
            "information_full": _information_summary(information(best, full, spec)),
            "information_minibatch": _information_summary(information(best, mini, spec)),
            "panels": {p: basin_panel(results[p], full, spec, best) for p in PANELS},
        }
    del run, logs
    gc.collect()
    return record


# ---------------------------------------------------------------------------------------------
# 2. Adaptive trials.
# ---------------------------------------------------------------------------------------------


#: Sensitivity (the box): gamma's lower bound down to hollow objects' effective density.
WIDE_DENSITY_BOUNDS = [200.0, 20000.0]


def adaptive_overrides(
    name: str, estimate_density: bool, excitation: bool, duration_s: float, bounds=None
):
    estimator = dict(fig14.PAPER_INITIALISATION)
    estimator["estimate_density"] = estimate_density
    estimator["excitation"] = {"enabled": excitation}
    if bounds is not None:
        estimator["density_bounds"] = list(bounds)
    return fig14.trial_overrides(name, 0, duration_s, estimator)


def true_translational_mass(scenario) -> float:
    from eddy_drake.scenario import build as scenario_build

    return float(scenario_build.rigid_object(scenario).mass_matrix_diagonal[0])


def run_adaptive_trial(scenario, *, sphere: bool) -> dict:
    from eddy_drake.diagrams.simulation import run_simulation
    from eddy_drake.physics.objects import sphere_mass_matrix_diagonal
    from eddy_drake.runs.summary import collect_logs, summarize
    from eddy_drake.scenario import build as scenario_build

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        run = run_simulation(scenario)
    logs = collect_logs(run)
    summary = summarize(scenario, run, logs)
    t = logs["time"]
    late = t >= 0.5 * t[-1]
    params = logs["object_parameters"]
    density = logs["object_density"][:, 0]
    added = scenario_build.added_mass_for_controller(scenario)[0]
    mass = added + np.array(
        [sphere_mass_matrix_diagonal(r, g)[0] for r, g in zip(params[:, 0], density, strict=True)]
    )
    truth_mass = true_translational_mass(scenario)
    info = logs["information"][:, 0]
    adapting = t >= scenario.estimator.start_time_s
    record = {
        "completed": summary["completed"],
        "failure_reason": summary["failure_reason"],
        "end_time_s": summary["duration_s"],
        "mean_position_error_m": summary["mean_position_error_m"],
        "saturation_fraction": summary["saturation_fraction"],
        "true_mass_kg": truth_mass,
        "mass_error": float(np.median(np.abs(mass[late] - truth_mass) / truth_mass)),
        "median_parameters": {
            "radius": float(np.median(params[late, 0])),
            "conductivity": float(np.median(params[late, 1])),
            "density": float(np.median(density[late])),
        },
        "median_smallest_information": float(np.nanmedian(info[adapting]))
        if np.any(np.isfinite(info[adapting]))
        else None,
        "excitation_share": float(np.mean(logs["excitation_active"][adapting, 0]))
        if "excitation_active" in logs
        else 0.0,
        "timing": {"wall_time_s": summary["wall_time_s"]},
    }
    if sphere:
        record["parameter_error"] = {
            "radius": float(np.median(np.abs(params[late, 0] / TRUE_SPHERE["radius"] - 1.0))),
            "conductivity": float(
                np.median(np.abs(params[late, 1] / TRUE_SPHERE["conductivity"] - 1.0))
            ),
            "density": float(np.median(np.abs(density[late] / TRUE_SPHERE["density"] - 1.0))),
        }
    step = max(1, int(round(5.0 / scenario.simulation.log_period_s)))
    record["series"] = {
        "time": t[::step].round(1).tolist(),
        "radius": params[::step, 0].round(6).tolist(),
        "conductivity": params[::step, 1].round(-3).tolist(),
        "density": density[::step].round(1).tolist(),
        "smallest_information": [
            None if not math.isfinite(v) else float(f"{v:.4g}") for v in info[::step]
        ],
    }
    del run, logs
    gc.collect()
    return record


# ---------------------------------------------------------------------------------------------


def plot(path: Path, basins: list[dict], adaptive: list[dict]) -> None:
    fig, axes = plt.subplots(1, 4, figsize=(21, 5.2))
    ax = axes[0]
    labels, groups = [], []
    for b in basins:
        for model in ("fixed", "density"):
            labels.append(
                f"{'dither' if b['dither'] else 'nominal'}\n"
                f"{'(r, σ)' if model == 'fixed' else '(r, σ, γ)'}"
            )
            groups.append(b["models"][model]["panels"])
    x = np.arange(len(labels))
    names = {
        "full": "full batch",
        "minibatch": "mini-batch",
        "minibatch_prior": "mini-batch + prior",
    }
    for k, (panel, colour) in enumerate(
        zip(PANELS, ("tab:blue", "tab:orange", "tab:green"), strict=True)
    ):
        values = [100 * g[panel]["fraction_in_global_minimum_region"] for g in groups]
        ax.bar(x + (k - 1) * 0.27, values, 0.27, color=colour, label=names[panel])
        for xi, value in zip(x, values, strict=True):
            ax.text(xi + (k - 1) * 0.27, value + 0.5, f"{value:.0f}", ha="center", fontsize=7)
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("% of random starts reaching the global minimum")
    ax.set_title("Fig. 8 basins: known Cu sphere, wrench controller", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    ax = axes[1]
    for b in basins:
        for model, marker in (("fixed", "o"), ("density", "s")):
            m = b["models"][model]
            values = [
                m["information_full"]["smallest_eigenvalue"],
                m["information_minibatch"]["smallest_eigenvalue"],
            ]
            ax.semilogy(
                [0, 1],
                values,
                marker=marker,
                ls="-" if b["dither"] else "--",
                label=f"{'dither' if b['dither'] else 'nominal'}, {model}",
            )
    ax.set_xticks([0, 1], ["full batch", "mini-batch (25 windows)"])
    ax.set_ylabel("smallest eigenvalue of the relative information")
    ax.set_title("excitation at the full-batch optimum", fontsize=10)
    ax.legend(fontsize=8)
    names = [f"{r['object'].replace('_', ' ')}\n{r['config']}" for r in adaptive]
    x = np.arange(len(adaptive))
    ax = axes[2]
    ax.bar(x, [100 * r["mass_error"] for r in adaptive], 0.6, color="tab:purple")
    for xi, r in zip(x, adaptive, strict=True):
        error = r.get("parameter_error")
        if error:
            ax.plot(xi, 100 * error["radius"], "k_", ms=14, mew=2)
    ax.set_yscale("log")
    ax.set_xticks(x, names, fontsize=6, rotation=35, ha="right")
    ax.set_ylabel("median error, second half (%)")
    ax.set_title(
        "adaptive trials: mass error M(r, γ) + raft (bars), r error (—, sphere)", fontsize=10
    )
    ax.grid(axis="y", alpha=0.3)
    ax = axes[3]
    ax.bar(x, [1e3 * r["mean_position_error_m"] for r in adaptive], 0.6, color="tab:gray")
    ax.set_xticks(x, names, fontsize=6, rotation=35, ha="right")
    ax.set_ylabel("mean tracking error (mm)")
    ax.set_title("adaptive trials: tracking error (against the dithered reference)", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    fig.suptitle(
        "§6 identifiability on the exact world: density as a third parameter, persistent "
        "excitation (3 mm, 0.1 rad, 60 s dither)",
        fontsize=11,
    )
    save_figure(fig, path, dpi=90)


def main(argv=None) -> dict:
    parser = experiment_parser(
        __file__, __doc__, "an 80 s record, 6 starts, 80 s adaptive trials of the sphere only"
    )
    parser.add_size("--record", 80.0, 400.0, "basin record length, s")
    parser.add_size("--duration", 80.0, 600.0, "adaptive trial length, s")
    parser.add_size("--starts", 6, 40, "random starts per panel")
    args = parser.parse_args(argv)
    record_s, duration, starts = args.record, args.duration, args.starts
    minibatch_start = 0.5 * record_s
    trials = [
        Trial(
            SCENARIO,
            json.dumps(record_overrides(dither, record_s)),
            function=trial_function(__name__, "run_basin_trial"),
            kwargs={"starts": starts, "minibatch_start_s": minibatch_start},
            labels={"study": "basins", "dither": dither},
        )
        for dither in (False, True)
    ]
    objects = ADAPTIVE_OBJECTS[:1] if args.quick else ADAPTIVE_OBJECTS
    configs = [(name, *c, None) for name in objects for c in CONFIGS]
    if not args.quick:
        configs.append(("aluminum_box", "density, wide bounds", True, False, WIDE_DENSITY_BOUNDS))
    for name, config, density, excitation, bounds in configs:
        trials.append(
            Trial(
                fig14.BASE_SCENARIO,
                json.dumps(adaptive_overrides(name, density, excitation, duration, bounds)),
                function=trial_function(__name__, "run_adaptive_trial"),
                kwargs={"sphere": name == "copper_sphere"},
                labels={"study": "adaptive", "object": name, "config": config},
            )
        )
    results = run_trials(NAME, trials, args)
    basins = [r for r in results if r["study"] == "basins"]
    adaptive = [r for r in results if r["study"] == "adaptive"]
    for b in basins:
        for model, m in b["models"].items():
            panels = m["panels"]
            print(
                f"basins {'dither ' if b['dither'] else 'nominal'} {model:8s}: "
                + "  ".join(
                    f"{p} {100 * panels[p]['fraction_in_global_minimum_region']:.0f}%"
                    for p in PANELS
                )
                + f"  info full {m['information_full']['smallest_eigenvalue']:.3g}"
                f" mini {m['information_minibatch']['smallest_eigenvalue']:.3g}"
            )
    for r in adaptive:
        error = r.get("parameter_error")
        print(
            f"adaptive {r['object']:14s} {r['config']:20s}: tracking "
            f"{1e3 * r['mean_position_error_m']:.2f} mm, mass error {100 * r['mass_error']:.1f} %"
            + (
                f", r {100 * error['radius']:.0f} %, sigma {100 * error['conductivity']:.0f} %, "
                f"gamma {100 * error['density']:.0f} %"
                if error
                else ""
            )
            + f", dither {100 * r['excitation_share']:.0f} %"
            + ("" if r["completed"] else " WALL")
        )
    result = {
        "description": "§6 identifiability: density as a third parameter, information, "
        "persistent excitation; Fig. 8 basins and adaptive parameter error (exact world)",
        "settings": {
            "record_s": record_s,
            "adaptive_duration_s": duration,
            "starts": starts,
            "minibatch_start_s": minibatch_start,
            "true_sphere": TRUE_SPHERE,
            "adaptive_objects": list(objects),
            "default_density_bounds": [2000.0, 20000.0],
            "wide_density_bounds": WIDE_DENSITY_BOUNDS,
            "estimator": fig14.PAPER_INITIALISATION,
            "quick": bool(args.quick),
        },
        "basins": basins,
        "adaptive": adaptive,
    }
    draw = functools.partial(plot, basins=basins, adaptive=adaptive)
    return write_outputs(args.out, NAME, result, draw, indent=2, strict=True)


if __name__ == "__main__":
    main()
