"""Fig. 8 (§5.4): batch identification of (r, sigma) from 100 random starts, full batch and mini-batch.

The paper's setting: a square-trajectory tank trial of the known copper sphere (r = 0.02 m,
sigma = 5.8e7 S/m) under the wrench controller (Eq. 17); the batch problem (Eq. 22) with L_a
(Eq. 20) started 100 times uniformly at random in r in [0.001, 0.1] m, sigma in [2e6, 8e7] S/m and
solved by Newton's method: (a) on the full trajectory, (b) on a mini-batch of 25 time steps, (c) on
the same mini-batch with the prior of Eq. 25.  The paper finds that all 100 starts of (a) reach the
global minimum (near, not at, the truth, but with equivalent performance), that (b) often ends at a
bound, and that (c) converges on the region that performs well on the full data.

Here: ``square_copper_tank`` with ``controller.policy: wrench`` and the estimator disabled at the
truth, logged at the control period; the data are the pose tracker's estimates (as the estimator
sees them; rows before the tracker's window has filled are dropped) and the model is the estimator's
own ``ModelSpec`` (the controller's Table 1 set, raft, drag, Q normalised by the acceleration
scale, the acceleration horizon).  The world is the exact sphere (``--world``), so, as on the rig,
the model is imperfect; the "ideal" case fits the noise-free state with the world's member of the
Eq. 1 family (Eq. 1 fitted to physics for a physical world, ``fig7_loss_landscape.WORLD_MODEL_SET``).  Newton's method is ``batch.batch_identify`` (projected Gauss-Newton).
The mini-batch is what the estimator holds at ``--minibatch-time``: batch_size windows of the
acceleration horizon.  The heat maps show ln(ln(loss)) as in the paper.

"Equivalent performance" is measured by prediction: for each final parameter set, the relative
difference between its predicted accelerations and those of the full-batch optimum over the whole
trajectory, and its relative error against the noise-free accelerations of the simulator's true
state.

    python -m analysis.paper.fig8_sysid_robustness [--quick] [--starts 100] [--out analysis/results]
        [--workers N] [--executor local|dask|ray]

Execution (``analysis.common.runner``): the closed-loop trial is a one-trial sweep
(``OUT/sweeps/fig8_sysid_robustness_trial/``, its record carries the logs), and every random start
of every panel is a trial of the sweep ``OUT/sweeps/fig8_sysid_robustness/`` (``start_trial``), so
the 600 identifications run in parallel, on Dask or Ray too, and a rerun or an interrupted run
reuses what is done; the heat maps and the reports are computed in the script's process.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from analysis.common.figures import save_figure
from analysis.common.runner import (
    Trial,
    cached_logs,
    experiment_parser,
    run_trials,
    scenario_trial,
    trial_function,
    trial_logs,
)
from analysis.paper.fig7_loss_landscape import (
    WORLD_MODEL_SET,
    estimator_spec,
    identification_data_from_logs,
    predicted_accelerations,
    true_parameters,
)
from eddy_drake.estimation.batch import BatchResult, batch_identify
from eddy_drake.estimation.data import IdentificationData
from eddy_drake.estimation.losses import acceleration_loss, objective, prepare_batch
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import Scenario

NAME = "fig8_sysid_robustness"
SCENARIO = "square_copper_tank"
#: Eq. 25's weight in the estimator's loss units (residuals divided by acceleration_scale).  Read
#: as a Gaussian prior, one independent window with noise ~acceleration_scale and a prior spread of
#: ~0.03 scaled units (3 cm in r, 3e7 S/m in sigma: the box's half-width) give 1 / 0.03^2 ~ 1e3.
#: But the tracker's velocity errors are correlated over its 20 s window, longer than a mini-batch
#: (25 windows of 10 periods span 17.5 s), so the summed loss counts about one noise sample ~10-25
#: times: 1e4.  Measured on copper, seed 0 (notes): 1e-5 (the shipped tank default, which predates
#: the normalisation and is negligible here), 1e2, 1e3 and 1e4 give 7.5, 7.7, 6.0 and 1.7 mm with
#: the inverse-dynamics controller.
DEFAULT_PRIOR_WEIGHT = 1e4
#: A start counts as reaching the global-minimum region if its predicted accelerations differ from
#: the full-batch optimum's by less than this (relative Q-norm over the whole trajectory).
EQUIVALENT_PREDICTION = 0.05


def robustness_scenario(duration_s: float, world: str = "exact") -> Scenario:
    base = load_scenario(SCENARIO)
    radius, conductivity = true_parameters(base)
    text = f"""
object: {{truth_model: {world}}}
controller: {{policy: wrench}}
estimator: {{enabled: false, initial_radius: {radius!r}, initial_conductivity: {conductivity!r}}}
simulation: {{log_period_s: {float(base.controller.period_s)!r}, duration_s: {duration_s!r}}}
"""
    return load_scenario(SCENARIO, scenario_text=text)


#: The three panels of a case: (key, batch, whether the prior of Eq. 25 is on).
PANELS = (("full", "full", False), ("minibatch", "mini", False), ("minibatch_prior", "mini", True))


def identification_inputs(scenario: Scenario, logs: dict, minibatch_time: float) -> dict:
    """What every panel needs from the logged trial: the estimator's spec, the two cases' data
    and models, the mini-batch rows, prepared batches per case."""
    spec = estimator_spec(scenario)
    world_spec = dataclasses.replace(
        spec, coefficients=WORLD_MODEL_SET[scenario.object.truth_model]
    )
    warm_up = max(scenario.sensing.tracker_window_s, scenario.estimator.start_time_s)
    tracked = identification_data_from_logs(logs, scenario, start_time_s=warm_up)
    clean = identification_data_from_logs(
        logs, scenario, state_log="true_state", start_time_s=warm_up
    )
    rows = scenario.estimator.batch_size + spec.acceleration_horizon
    start_row = int(round(minibatch_time / tracked.dt))
    definitions = [
        (
            "estimator",
            f"tracker data, estimator's model ({spec.coefficients} set)",
            tracked,
            spec,
        ),
        (
            "ideal",
            f"noise-free true state, world's model ({world_spec.coefficients} set)",
            clean,
            world_spec,
        ),
    ]
    batches = {
        key: {
            "full": prepare_batch(data, case_spec),
            "mini": prepare_batch(minibatch(data, start_row, rows), case_spec),
            "spec": case_spec,
        }
        for key, _, data, case_spec in definitions
    }
    return {
        "spec": spec,
        "warm_up": warm_up,
        "tracked": tracked,
        "clean": clean,
        "rows": rows,
        "start_row": start_row,
        "definitions": definitions,
        "batches": batches,
    }


_INPUTS: dict = {}


def start_trial(
    scenario: Scenario, *, case: str, panel: str, start, prior_weight: float, minibatch_time: float
) -> dict:
    """One random start of one panel (the sweep's trial function; runs in a worker): Eq. 22 by
    ``batch.batch_identify`` on the logged trial's data (``cached_logs``)."""
    from analysis.common.runner import logs_key

    memo = (logs_key(scenario), float(minibatch_time))
    if memo not in _INPUTS:
        _INPUTS.clear()
        _INPUTS[memo] = identification_inputs(scenario, cached_logs(scenario), minibatch_time)
    batches = _INPUTS[memo]["batches"][case]
    _, batch_key, prior = dict((p[0], p) for p in PANELS)[panel]
    weight = float(prior_weight) if prior else 0.0
    result = batch_identify(
        batches[batch_key],
        batches["spec"],
        tuple(start),
        use_prior=weight > 0.0,
        prior_weight=weight,
    )
    return {
        "radius": float(result.radius),
        "conductivity": float(result.conductivity),
        "loss": _finite_or_none(result.loss),
        "iterations": int(result.iterations),
        "converged": bool(result.converged),
        "history": [[_finite_or_none(v) for v in row] for row in np.asarray(result.history)],
    }


def _finite_or_none(value):
    value = float(value)
    return value if np.isfinite(value) else None


def _batch_result(record: dict) -> BatchResult:
    history = np.array(
        [[np.nan if v is None else v for v in row] for row in record["history"]], dtype=float
    )
    return BatchResult(
        radius=record["radius"],
        conductivity=record["conductivity"],
        loss=np.nan if record["loss"] is None else record["loss"],
        iterations=record["iterations"],
        converged=record["converged"],
        history=history,
    )


def minibatch(data: IdentificationData, start_row: int, rows: int) -> IdentificationData:
    """Rows [start_row, start_row + rows) of ``data``."""
    window = slice(start_row, start_row + rows)
    return IdentificationData(
        data.positions[window],
        data.velocities[window],
        data.source_positions[window],
        data.omega_hats[window],
        data.dipole_strengths[window],
        data.valid[window],
        data.dt,
        data.command_valid[window],
    )


def heat_map(batch, spec, radii, conductivities, prior_weight) -> np.ndarray:
    """The objective (loss + weighted prior) on the (sigma, r) grid, shape (len(sigma), len(r))."""
    values = np.empty((len(conductivities), len(radii)))
    for i, conductivity in enumerate(conductivities):
        for j, radius in enumerate(radii):
            values[i, j] = objective(
                (radius, conductivity), batch, spec, prior_weight=prior_weight
            ).value
    return values


def prediction_metrics(params, reference, full_batch, clean_batch, spec) -> tuple[float, float]:
    """(relative Q-norm difference to ``reference``'s predictions, relative error vs clean data)."""
    weights = np.sqrt(spec.weights)
    predicted = predicted_accelerations(params, full_batch, spec) * weights
    best = predicted_accelerations(reference, full_batch, spec) * weights
    clean = clean_batch.accelerations * weights
    clean_prediction = predicted_accelerations(params, clean_batch, spec) * weights
    return (
        float(np.linalg.norm(predicted - best) / np.linalg.norm(best)),
        float(np.linalg.norm(clean_prediction - clean) / np.linalg.norm(clean)),
    )


def run_starts(batch, spec, starts, prior_weight):
    results = []
    for start in starts:
        results.append(
            batch_identify(
                batch, spec, start, use_prior=prior_weight > 0.0, prior_weight=prior_weight
            )
        )
    return results


def clusters(final, r_tol=1e-3, sigma_tol=2e6) -> list[dict]:
    """Groups final parameters closer than (r_tol, sigma_tol); largest group first."""
    groups: list[list[int]] = []
    for k, (r, s) in enumerate(final):
        for group in groups:
            r0, s0 = final[group[0]]
            if abs(r - r0) <= r_tol and abs(s - s0) <= sigma_tol:
                group.append(k)
                break
        else:
            groups.append([k])
    groups.sort(key=len, reverse=True)
    return [
        {
            "count": len(g),
            "radius_m": float(np.median(final[g, 0])),
            "conductivity": float(np.median(final[g, 1])),
        }
        for g in groups
    ]


def _at_bound(values: np.ndarray, bounds) -> np.ndarray:
    """Which of ``values`` sit on (within 1e-9 relative of) a bound of ``bounds`` (low, high)."""
    return (values <= bounds[0] * (1 + 1e-9)) | (values >= bounds[1] * (1 - 1e-9))


def _spread(values: np.ndarray, in_region: np.ndarray) -> dict:
    """Median, 5th and 95th percentiles of ``values``, and their range within the global minimum's
    region (None where no start ends there)."""
    inside = values[in_region]
    return {
        "median": float(np.median(values)),
        "p5": float(np.percentile(values, 5)),
        "p95": float(np.percentile(values, 95)),
        "in_region_min": float(inside.min()) if inside.size else None,
        "in_region_max": float(inside.max()) if inside.size else None,
    }


def panel_report(results, full_batch, clean_batch, spec, reference, full_best_loss) -> dict:
    final = np.array([r.params for r in results])
    full_loss = np.array([acceleration_loss(p, full_batch, spec).value for p in final])
    metrics = np.array(
        [prediction_metrics(p, reference, full_batch, clean_batch, spec) for p in final]
    )
    in_region = metrics[:, 0] <= EQUIVALENT_PREDICTION
    r_bound = _at_bound(final[:, 0], spec.radius_bounds)
    s_bound = _at_bound(final[:, 1], spec.conductivity_bounds)
    return {
        "fraction_in_global_minimum_region": float(np.mean(in_region)),
        "fraction_at_a_bound": float(np.mean(r_bound | s_bound)),
        "fraction_converged": float(np.mean([r.converged for r in results])),
        "median_iterations": float(np.median([r.iterations for r in results])),
        "final_radius_m": _spread(final[:, 0], in_region),
        "final_conductivity": _spread(final[:, 1], in_region),
        "full_batch_loss_over_best": {
            "median": float(np.median(full_loss / full_best_loss)),
            "max": float(np.max(full_loss / full_best_loss)),
        },
        "prediction_difference_to_full_optimum": {
            "median": float(np.median(metrics[:, 0])),
            "max": float(np.max(metrics[:, 0])),
        },
        "clean_acceleration_error": {
            "median": float(np.median(metrics[:, 1])),
            "min": float(np.min(metrics[:, 1])),
            "max": float(np.max(metrics[:, 1])),
        },
        "clusters": clusters(final),
        "final_parameters": final.tolist(),
    }


def plot(path, cases, radii, conductivities, truth):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = len(cases[0]["panels"])
    fig, axes = plt.subplots(len(cases), columns, figsize=(5.6 * columns, 4.9 * len(cases)))
    axes = np.asarray(axes).reshape(len(cases), columns)
    for row, case in enumerate(cases):
        for ax, panel in zip(axes[row], case["panels"], strict=True):
            values = panel["heat_map"]
            with np.errstate(invalid="ignore", divide="ignore"):
                loglog = np.where(values > 1.0, np.log(np.log(np.maximum(values, 1.0))), np.nan)
            # loss < 1: ln(ln(loss)) undefined, drawn dark grey
            colormap = matplotlib.colormaps["viridis"].with_extremes(bad="0.25")
            mesh = ax.pcolormesh(
                radii, conductivities, loglog, shading="auto", cmap=colormap, rasterized=True
            )
            fig.colorbar(mesh, ax=ax, label="ln(ln(loss))")
            for result in panel["results"]:
                history = result.history
                ax.plot(history[:, 0], history[:, 1], color="w", lw=0.6, alpha=0.7)
                ax.plot(history[0, 0], history[0, 1], "o", ms=2.5, color="w", alpha=0.8)
                ax.plot(history[-1, 0], history[-1, 1], "x", ms=5, color="tab:red", mew=1.2)
            ax.plot(*truth, "*", ms=14, color="gold", mec="k", label="truth")
            ax.plot(
                *case["best"], "P", ms=10, color="tab:orange", mec="k", label="full-batch optimum"
            )
            report = panel["report"]
            ax.set_title(
                f"{case['title']}\n{panel['title']}: "
                f"{100 * report['fraction_in_global_minimum_region']:.0f}% reach the optimum's "
                f"region, {100 * report['fraction_at_a_bound']:.0f}% at a bound",
                fontsize=9,
            )
            ax.set_xlabel("radius r (m)")
            ax.set_ylabel("conductivity sigma (S/m)")
            ax.set_xlim(radii[0], radii[-1])
            ax.set_ylim(conductivities[0], conductivities[-1])
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(
        "Fig. 8: batch identification (Eq. 22, projected Gauss-Newton) from random starts; white: "
        "paths, red x: end points, dark grey: loss < 1.\nTank square trial, wrench controller, known copper sphere "
        "(r = 0.02 m, sigma = 5.8e7 S/m)",
        fontsize=11,
    )
    save_figure(fig, path, dpi=90)


def identification_case(batches, clean_data, grid_axes, weight, panel_results):
    """Panels (a) full batch, (b) mini-batch, (c) mini-batch + prior for one data/model choice;
    ``panel_results``: each panel's ``BatchResult`` per start (the sweep's trials)."""
    radii, conductivities = grid_axes
    spec = batches["spec"]
    full_batch = batches["full"]
    clean_batch = prepare_batch(clean_data, spec)
    if full_batch.count != clean_batch.count:
        raise RuntimeError("the tracker's and the true state's windows differ")
    mini = batches["mini"]
    full_results = panel_results["full"]
    full_map = heat_map(full_batch, spec, radii, conductivities, 0.0)
    # The optimum: the best of the runs and of a run from the best grid point.
    i, j = np.unravel_index(np.argmin(full_map), full_map.shape)
    seeded = batch_identify(full_batch, spec, (radii[j], conductivities[i]))
    best_result = min([*full_results, seeded], key=lambda r: r.loss)
    best = best_result.params
    panels = []
    for key, title, batch, prior, results, values in [
        ("full", "(a) full batch, L_a", full_batch, 0.0, full_results, full_map),
        ("minibatch", "(b) mini-batch, L_a", mini, 0.0, None, None),
        ("minibatch_prior", f"(c) mini-batch, L_a + {weight:g} L_p", mini, weight, None, None),
    ]:
        if results is None:
            results = panel_results[key]
            values = heat_map(batch, spec, radii, conductivities, prior)
        report = panel_report(results, full_batch, clean_batch, spec, best, best_result.loss)
        panels.append(
            {"key": key, "title": title, "results": results, "heat_map": values, "report": report}
        )
    return {
        "panels": panels,
        "best": best,
        "best_loss": best_result.loss,
        "full_batch": full_batch,
        "clean_batch": clean_batch,
        "minibatch_windows": mini.count,
    }


def _rounded_path(history) -> list:
    """[r, sigma] rows of an optimisation path (0.1 um, 10 S/m: below anything plotted)."""
    return np.column_stack([np.round(history[:, 0], 7), np.round(history[:, 1], -1)]).tolist()


def _grid_minimum(values, grid_axes) -> dict:
    i, j = np.unravel_index(np.argmin(values), values.shape)
    return {
        "radius_m": float(grid_axes[0][j]),
        "conductivity": float(grid_axes[1][i]),
        "objective": float(values[i, j]),
    }


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, "a 300 s trial, 12 starts, coarse map")
    parser.add_size("--duration", 300.0, 2400.0, "trial length, s")
    parser.add_size("--starts", 12, 100, "random initialisations")
    parser.add_size("--grid", 30, 120, "heat-map points per axis")
    parser.add_argument("--minibatch-time", type=float, default=None, help="mini-batch start, s")
    parser.add_argument("--prior-weight", type=float, default=DEFAULT_PRIOR_WEIGHT)
    parser.add_argument("--seed", type=int, default=0, help="of the random starts")
    parser.add_argument(
        "--world", default="exact", choices=sorted(WORLD_MODEL_SET), help="object.truth_model"
    )
    args = parser.parse_args(argv)
    duration, starts_count, grid = args.duration, args.starts, args.grid
    minibatch_time = (
        args.minibatch_time if args.minibatch_time is not None else min(1200.0, 0.5 * duration)
    )

    scenario = robustness_scenario(duration, args.world)
    trial = scenario_trial(SCENARIO, scenario)
    truth = true_parameters(scenario)
    clock = time.perf_counter()
    logs, summary = trial_logs(NAME, trial, args)
    print(
        f"trial: {summary['simulated_s']:.0f} s simulated (or reused) in "
        f"{time.perf_counter() - clock:.1f} s",
        flush=True,
    )
    inputs = identification_inputs(scenario, logs, minibatch_time)
    spec, warm_up, tracked = inputs["spec"], inputs["warm_up"], inputs["tracked"]
    clean, rows, start_row = inputs["clean"], inputs["rows"], inputs["start_row"]

    rng = np.random.default_rng(args.seed)
    low = np.array([spec.radius_bounds[0], spec.conductivity_bounds[0]])
    high = np.array([spec.radius_bounds[1], spec.conductivity_bounds[1]])
    starts = low + (high - low) * rng.uniform(size=(starts_count, 2))
    grid_axes = (np.linspace(low[0], high[0], grid), np.linspace(low[1], high[1], grid))

    definitions = inputs["definitions"]
    jobs = [
        Trial(
            trial.scenario,
            trial.overrides,
            trial.seed,
            function=trial_function(__name__, "start_trial"),
            kwargs={
                "case": key,
                "panel": panel,
                "start": [float(start[0]), float(start[1])],
                "prior_weight": float(args.prior_weight),
                "minibatch_time": float(minibatch_time),
            },
            labels={"case": key, "panel": panel, "start_index": k},
        )
        for key, *_ in definitions
        for panel, *_ in PANELS
        for k, start in enumerate(starts)
    ]
    print(f"{NAME}: {len(jobs)} identification starts on {args.workers} workers", flush=True)
    finished = run_trials(NAME, jobs, args)
    panel_results: dict = {}
    for record in finished:
        by_panel = panel_results.setdefault(record["case"], {})
        by_panel.setdefault(record["panel"], []).append(_batch_result(record))
    cases, report = [], {}
    for key, title, _data, case_spec in definitions:
        clock = time.perf_counter()
        case = identification_case(
            inputs["batches"][key], clean, grid_axes, args.prior_weight, panel_results[key]
        )
        case["title"] = title
        cases.append(case)
        truth_loss = acceleration_loss(truth, case["full_batch"], case_spec).value
        truth_metrics = prediction_metrics(
            truth, case["best"], case["full_batch"], case["clean_batch"], case_spec
        )
        best_metrics = prediction_metrics(
            case["best"], case["best"], case["full_batch"], case["clean_batch"], case_spec
        )
        print(
            f"[{key}] full batch optimum r = {case['best'][0]:.4f} m, sigma = "
            f"{case['best'][1]:.3e} S/m, loss {case['best_loss']:.4g} (truth {truth_loss:.4g}); "
            f"{time.perf_counter() - clock:.1f} s",
            flush=True,
        )
        for panel in case["panels"]:
            r = panel["report"]
            top = [
                (c["count"], round(c["radius_m"], 4), f"{c['conductivity']:.2e}")
                for c in r["clusters"][:3]
            ]
            print(
                f"  {panel['title']:30s} in region "
                f"{100 * r['fraction_in_global_minimum_region']:5.1f}%  at a bound "
                f"{100 * r['fraction_at_a_bound']:5.1f}%  clean-acceleration error median "
                f"{r['clean_acceleration_error']['median']:.3f}  clusters {top}",
                flush=True,
            )
        report[key] = {
            "description": title,
            "coefficients": case_spec.coefficients,
            "full_batch_windows": case["full_batch"].count,
            "minibatch_windows": case["minibatch_windows"],
            "truth": {
                "full_batch_loss": truth_loss,
                "prediction_difference_to_full_optimum": truth_metrics[0],
                "clean_acceleration_error": truth_metrics[1],
            },
            "full_batch_optimum": {
                "radius_m": float(case["best"][0]),
                "conductivity": float(case["best"][1]),
                "loss": case["best_loss"],
                "clean_acceleration_error": best_metrics[1],
            },
            "panels": {
                p["key"]: {
                    "title": p["title"],
                    **p["report"],
                    "paths": [_rounded_path(r.history) for r in p["results"]],
                    "heat_map_minimum": _grid_minimum(p["heat_map"], grid_axes),
                }
                for p in case["panels"]
            },
        }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plot(out / f"{NAME}.png", cases, *grid_axes, truth)
    result = {
        "settings": {
            "scenario": SCENARIO,
            "overrides": "controller.policy wrench, estimator off at the truth, logs at the "
            "control period",
            "duration_s": duration,
            "warm_up_dropped_s": warm_up,
            "world_truth_model": scenario.object.truth_model,
            "estimator_spec": {
                "coefficients": spec.coefficients,
                "acceleration_horizon": spec.acceleration_horizon,
                "weights": spec.weights.tolist(),
                "prior_center": list(spec.prior_center),
                "scenario_prior_weight": spec.prior_weight,
            },
            "prior_weight_used": args.prior_weight,
            "starts": starts.tolist(),
            "minibatch_start_s": start_row * tracked.dt,
            "minibatch_rows": rows,
            "equivalent_prediction_threshold": EQUIVALENT_PREDICTION,
            "heat_map_grid": {
                "radius_m": [float(grid_axes[0][0]), float(grid_axes[0][-1]), len(grid_axes[0])],
                "conductivity": [
                    float(grid_axes[1][0]),
                    float(grid_axes[1][-1]),
                    len(grid_axes[1]),
                ],
            },
            "quick": bool(args.quick),
        },
        "truth": {"radius_m": truth[0], "conductivity": truth[1]},
        "cases": report,
    }
    (out / f"{NAME}.json").write_text(json.dumps(result) + "\n")
    print(f"wrote {out / NAME}.png and .json")
    return result


if __name__ == "__main__":
    main()
