"""§5.3-5.5 re-examined on the exact world: which unstated choices decide the identification findings.

Five studies, each one-factor-at-a-time around the shipped defaults (the world is the exact sphere,
``object.truth_model: exact``; the controller and the estimator use Table 1's "experiment" set):

* ``landscape`` (§5.3, Fig. 7): L_a and L_w over r (sigma known) from a 6-DOF wrench-controlled
  trial, for the worlds exact / physics / fea and the model sets experiment / fea / physics_fit
  (Eq. 1 fitted to physics, ``wrench_model.physics_fit_coefficients``), on the true state (horizon
  1) and on the tracker's estimate (the estimator's horizon).  Does L_a have one minimum, at 0.02 m?
* ``basin`` (§5.4, Fig. 8): batch identification (Eq. 22) of (r, sigma) from random starts on a
  wrench-controlled square trial of the known copper sphere; the share of starts reaching the
  region of the best end point (predictions within 5 %, as in fig8_sysid_robustness) and the
  second basin, over: the model set, L_a's angular weight (Q of Eq. 20) and horizon, the raft in
  the model, the data (tracker or noise-free), and, as separate trials, the raft in the world,
  the sensing noise and the world.
* ``known`` (§5.5, Fig. 10): the known-object baselines, Pham 2021's discrete model and the
  continuous model, both with the wrench controller, over the controller's set (experiment, fea,
  physics_fit), the world (exact, physics, fea) and the PD gains.
* ``prior`` (§5.5): the adaptive wrench and inverse-dynamics controllers over Eq. 25's weight.
* ``low_x`` (X = sigma mu0 omega r^2 < 0.03): a known 2 cm titanium sphere (X = 0.018) under the
  inverse-dynamics controller, over the world and the controller's set.

What was shrunk to fit a CPU budget: one seed (0),
1200 s of the 2400 s square (the approach and the first 1.6 edges), 24 random starts instead of
100, 61 radii.  The 3-seed, 2400 s numbers of the default setting are fig9_adaptive_spheres' and
fig8_sysid_robustness' (read from their JSON by ``findings_identification``).

Every trial runs through the sweep runner (``analysis.common.runner.run_trials``: cached, resumable,
parallel).  Outputs: ``reexam_<study>.json`` and ``reexam_<study>.png`` per study.

    python -m analysis.sensitivity.reexamine_identification [--quick] [--only basin known] [--workers 2]
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from analysis.common.figures import save_figure
from analysis.common.runner import Trial, experiment_parser, run_trials, trial_function
from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.physics.objects import material, sphere_mass_matrix_diagonal

NAME = "reexamine_identification"
STUDIES = ("landscape", "basin", "known", "prior", "low_x")
TANK = "square_copper_tank"
SIX_DOF = "regulate_6dof_6_sources"
#: Trial length of the tank studies (s): 1200 of the square's 2400 (see the module docstring).
DURATION_S = 1200.0
QUICK_DURATION_S = 80.0
MODEL_SETS = ("experiment", "fea", "physics_fit")
#: A start reaches the optimum's region if its predictions differ from the best end point's by less
#: than this (relative Q-norm over the whole trajectory; fig8_sysid_robustness' criterion).
EQUIVALENT_PREDICTION = 0.05
#: The estimator's defaults (config.EstimatorConfig) the basin study varies one at a time.
DEFAULT_ANGULAR_WEIGHT = 1e-3
DEFAULT_HORIZON = 10
#: The wrench controller's PD gains (stiffness 1/s^2, damping 1/s), critically damped; "default"
#: is the scenario's.
GAINS = {"soft": (0.0025, 0.1), "default": (0.01, 0.2), "stiff": (0.04, 0.4)}
PRIOR_WEIGHTS = (0.0, 1e2, 1e3, 1e4, 1e5)
COPPER = material("copper")


# ---------------------------------------------------------------------------------------------
# Scenario texts
# ---------------------------------------------------------------------------------------------


def _simulation(duration_s: float, period_s: float = 0.5) -> str:
    return f"simulation: {{duration_s: {float(duration_s)!r}, log_period_s: {period_s!r}}}"


def tank_text(
    *,
    duration_s: float,
    world: str = "exact",
    policy: str = "wrench",
    model: str = "continuous",
    coefficients: str = "experiment",
    gains: tuple[float, float] = GAINS["default"],
    in_raft: bool = True,
    position_noise_m: float | None = None,
    material_name: str = "copper",
    estimator: str | None = None,
    raft_mass_scale: float = 1.0,
) -> str:
    """The override of ``square_copper_tank`` for one study trial."""
    truth = material(material_name)
    stiffness, damping = gains
    extra = ""
    if not in_raft:
        # Without the raft the wrench PD's nominal mass matrix is the sphere's.
        mass = sphere_mass_matrix_diagonal(0.02, truth.density)
        extra = f", nominal_mass: {float(mass[0])!r}, nominal_inertia: {float(mass[3])!r}"
    if estimator is None:
        estimator = (
            f"{{enabled: false, initial_radius: 0.02, initial_conductivity: "
            f"{float(truth.conductivity)!r}, density: {float(truth.density)!r}}}"
        )
    sensing = ""
    if position_noise_m is not None:
        # The orientation noise scales with the position noise (0.5 mm : 0.005 rad by default);
        # a noise-free sensor also drops no frame.
        dropout = 0.02 if position_noise_m > 0.0 else 0.0
        sensing = (
            f"\nsensing: {{sensor: !NoisyPose {{position_noise_m: {position_noise_m!r}, "
            f"orientation_noise_rad: {10.0 * position_noise_m!r}, "
            f"dropout_probability: {dropout!r}}}}}"
        )
    return f"""
object: {{shape: {{material: {material_name}}}, in_raft: {str(in_raft).lower()}, truth_model: {world},
  raft_mass_scale: {float(raft_mass_scale)!r}}}
controller: {{policy: {policy}, model: {model}, coefficients: {coefficients},
  position_stiffness: {stiffness!r}, position_damping: {damping!r},
  orientation_stiffness: {stiffness!r}, orientation_damping: {damping!r}{extra}}}
estimator: {estimator}
{_simulation(duration_s)}{sensing}
"""


def adaptive_estimator(prior_weight: float) -> str:
    """§5.5's adaptive estimator: r = 0.01 m with copper's sigma and density; weight 0: no prior."""
    return (
        f"{{enabled: true, initial_radius: 0.01, initial_conductivity: "
        f"{float(COPPER.conductivity)!r}, density: {float(COPPER.density)!r}, "
        f"use_prior: {str(prior_weight > 0.0).lower()}, prior_weight: {float(prior_weight)!r}}}"
    )


def six_dof_text(duration_s: float, world: str) -> str:
    from analysis.paper.fig7_loss_landscape import landscape_scenario

    base = landscape_scenario(duration_s, world)
    ctl = base.controller
    return f"""
object: {{truth_model: {world}}}
controller: {{policy: wrench, nominal_mass: {ctl.nominal_mass!r}, nominal_inertia: {ctl.nominal_inertia!r}}}
estimator: {{enabled: false, initial_radius: 0.02, initial_conductivity: {float(COPPER.conductivity)!r}}}
{_simulation(duration_s, ctl.period_s)}
"""


# ---------------------------------------------------------------------------------------------
# Trial functions (run in a worker; return plain JSON)
# ---------------------------------------------------------------------------------------------


def landscape_trial(scenario, points: int) -> dict:
    """Fig. 7's losses over r for each model set and data source of one 6-DOF trial."""
    from analysis.paper.fig7_loss_landscape import (
        identification_data_from_logs,
        run_logged_trial,
        sweep,
        true_parameters,
    )

    clock = time.perf_counter()
    run, logs = run_logged_trial(scenario)
    base = run.sim.stack.estimator.spec
    radii = np.geomspace(*base.radius_bounds, points)
    true_radius, conductivity = true_parameters(scenario)
    result = {"radii_m": radii.tolist(), "cases": {}}
    for data_key, state_log, start, horizon in [
        ("true_state", "true_state", 0.0, 1),
        (
            "tracker",
            "estimated_state",
            scenario.sensing.tracker_window_s,
            base.acceleration_horizon,
        ),
    ]:
        data = identification_data_from_logs(
            logs, scenario, state_log=state_log, start_time_s=start
        )
        for coefficients in MODEL_SETS:
            spec = dataclasses.replace(
                base, coefficients=coefficients, acceleration_horizon=horizon
            )
            swept = sweep(data, spec, radii, conductivity)
            best = min(swept["acceleration_minima"], key=lambda m: m["loss"])
            result["cases"][f"{data_key}/{coefficients}"] = {
                "data": data_key,
                "coefficients": coefficients,
                "acceleration_horizon": horizon,
                "acceleration_minima_m": [m["radius_m"] for m in swept["acceleration_minima"]],
                "acceleration_global_minimum_m": best["radius_m"],
                "acceleration_global_minimum_error": best["radius_m"] / true_radius - 1.0,
                "acceleration_minima_count": len(swept["acceleration_minima"]),
                "wrench_global_minimum_m": min(swept["wrench_minima"], key=lambda m: m["loss"])[
                    "radius_m"
                ],
                "acceleration_loss": [float(v) for v in swept["acceleration_loss"]],
                "wrench_loss": [float(v) for v in swept["wrench_loss"]],
            }
    result["wall_time_s"] = time.perf_counter() - clock
    return result


@dataclasses.dataclass(frozen=True)
class BasinVariant:
    """One identification setting on a trial's data (defaults: what the estimator uses)."""

    key: str
    data: str = "tracker"  # tracker | clean (the simulator's true state)
    coefficients: str = "experiment"
    angular_weight: float = DEFAULT_ANGULAR_WEIGHT
    horizon: int = DEFAULT_HORIZON
    raft_in_model: bool = True


#: The one-factor-at-a-time variants of the default trial's data.
BASIN_VARIANTS = (
    BasinVariant("default"),
    BasinVariant("angular_weight_0", angular_weight=0.0),
    BasinVariant("angular_weight_1e-2", angular_weight=1e-2),
    BasinVariant("horizon_1", horizon=1),
    BasinVariant("horizon_40", horizon=40),
    BasinVariant("model_fea", coefficients="fea"),
    BasinVariant("model_physics_fit", coefficients="physics_fit"),
    BasinVariant("no_raft_in_model", raft_in_model=False),
    BasinVariant("clean_physics_fit", data="clean", coefficients="physics_fit"),
    BasinVariant("clean_physics_fit_angular_0", "clean", "physics_fit", angular_weight=0.0),
    BasinVariant("clean_physics_fit_no_raft", "clean", "physics_fit", raft_in_model=False),
    # The fea world's "ideal" case of fig8 (noise-free data, the world's own set).
    BasinVariant("clean_fea", data="clean", coefficients="fea"),
)
#: The variants of the other trials (raft out of the world, sensing noise, other worlds).
BASIN_SHORT = ("default", "angular_weight_0", "clean_physics_fit")


def _basin_spec(base, variant: BasinVariant, raft_diagonal):
    # Q's observed angular entries (yaw in the tank) relative to the linear ones, as
    # scenario_build.identification_weights sets them from estimator.angular_acceleration_weight.
    weights = np.array(base.weights, dtype=float)
    weights[3:] = np.where(weights[3:] > 0.0, weights[0] * variant.angular_weight, 0.0)
    return dataclasses.replace(
        base,
        coefficients=variant.coefficients,
        acceleration_horizon=variant.horizon,
        weights=weights,
        added_mass_diagonal=raft_diagonal if variant.raft_in_model else np.zeros(6),
    )


def _fit_starts(data, clean, spec, starts) -> dict:
    from analysis.paper.fig7_loss_landscape import predicted_accelerations
    from analysis.paper.fig8_sysid_robustness import clusters
    from eddy_drake.estimation.batch import batch_identify
    from eddy_drake.estimation.losses import prepare_batch
    from eddy_drake.physics.wrench_model import skin_parameter

    batch = prepare_batch(data, spec)
    fits = [batch_identify(batch, spec, start) for start in starts]
    final = np.array([f.params for f in fits])
    losses = np.array([f.loss for f in fits])
    best = final[int(np.argmin(losses))]
    w = np.sqrt(spec.weights)
    reference = predicted_accelerations(best, batch, spec) * w
    difference = np.array(
        [
            np.linalg.norm(predicted_accelerations(p, batch, spec) * w - reference)
            / np.linalg.norm(reference)
            for p in final
        ]
    )
    in_region = difference <= EQUIVALENT_PREDICTION
    at_bound = (
        (final[:, 0] <= spec.radius_bounds[0] * (1 + 1e-9))
        | (final[:, 0] >= spec.radius_bounds[1] * (1 - 1e-9))
        | (final[:, 1] <= spec.conductivity_bounds[0] * (1 + 1e-9))
        | (final[:, 1] >= spec.conductivity_bounds[1] * (1 - 1e-9))
    )
    others = ~in_region & ~at_bound
    second = None
    if np.any(others):
        group = clusters(final[others])[0]
        members = final[others]
        near = (np.abs(members[:, 0] - group["radius_m"]) <= 1e-3) & (
            np.abs(members[:, 1] - group["conductivity"]) <= 2e6
        )
        second = group | {
            "skin_parameter": float(
                skin_parameter(group["radius_m"], group["conductivity"], spec.frequency_hz)
            ),
            "loss_over_best": float(np.median(losses[others][near]) / losses.min()),
        }
    clean_batch = prepare_batch(clean, spec)
    truth_error = None
    if clean_batch.count:
        predicted = predicted_accelerations(best, clean_batch, spec) * w
        observed = clean_batch.accelerations * w
        truth_error = float(np.linalg.norm(predicted - observed) / np.linalg.norm(observed))
    return {
        "windows": int(batch.count),
        "fraction_in_optimum_region": float(np.mean(in_region)),
        "fraction_at_a_bound": float(np.mean(at_bound)),
        "fraction_elsewhere": float(np.mean(others)),
        "best": {
            "radius_m": float(best[0]),
            "conductivity": float(best[1]),
            "skin_parameter": float(skin_parameter(best[0], best[1], spec.frequency_hz)),
            "loss": float(losses.min()),
            "clean_acceleration_error": truth_error,
        },
        "second_basin": second,
        "final_parameters": final.tolist(),
    }


def basin_trial(scenario, starts: list, variants: list[str]) -> dict:
    """Fig. 8's random starts on one trial's data, for each named ``BasinVariant``."""
    from analysis.paper.fig7_loss_landscape import identification_data_from_logs, run_logged_trial
    from eddy_drake.physics.objects import RAFT_MASS_MATRIX_DIAGONAL
    from eddy_drake.runs import metrics

    clock = time.perf_counter()
    run, logs = run_logged_trial(scenario)
    base = run.sim.stack.estimator.spec
    warm_up = max(scenario.sensing.tracker_window_s, scenario.estimator.start_time_s)
    sources = {
        "tracker": identification_data_from_logs(logs, scenario, start_time_s=warm_up),
        "clean": identification_data_from_logs(
            logs, scenario, state_log="true_state", start_time_s=warm_up
        ),
    }
    by_key = {v.key: v for v in BASIN_VARIANTS}
    result = {"variants": {}}
    for key in variants:
        variant = by_key[key]
        spec = _basin_spec(base, variant, RAFT_MASS_MATRIX_DIAGONAL)
        result["variants"][key] = dataclasses.asdict(variant) | _fit_starts(
            sources[variant.data], sources["clean"], spec, np.asarray(starts)
        )
    summary = metrics.tracking_summary(logs["time"], logs["true_state"], logs["desired_state"])
    result["mean_position_error_m"] = float(summary["mean_position_error"])
    result["completed"] = bool(run.completed)
    result["wall_time_s"] = time.perf_counter() - clock
    return result


def control_trial(scenario) -> dict:
    """fig9_adaptive_spheres' trial (metrics and series), without the series (not plotted here)."""
    from analysis.paper.fig9_adaptive_spheres import run_trial

    result = run_trial(scenario)
    result.pop("series", None)
    return result


# ---------------------------------------------------------------------------------------------
# Study definitions
# ---------------------------------------------------------------------------------------------


def _trial(scenario: str, text: str, function: str, labels: dict, **kwargs) -> Trial:
    return Trial(
        scenario,
        text,
        seed=0,
        function=trial_function(__name__, function),
        kwargs=kwargs,
        labels=labels,
    )


def landscape_trials(quick: bool) -> list[Trial]:
    duration = 60.0 if quick else 600.0
    points = 25 if quick else 61
    worlds = ("exact",) if quick else ("exact", "physics", "fea")
    return [
        _trial(SIX_DOF, six_dof_text(duration, w), "landscape_trial", {"world": w}, points=points)
        for w in worlds
    ]


def random_starts(count: int, seed: int = 0) -> list:
    """Uniform starts in §5.4's box (r in [0.001, 0.1] m, sigma in [2e6, 8e7] S/m)."""
    rng = np.random.default_rng(seed)
    low, high = np.array([0.001, 2e6]), np.array([0.1, 8e7])
    return (low + (high - low) * rng.uniform(size=(count, 2))).tolist()


def basin_trials(quick: bool) -> list[Trial]:
    duration = QUICK_DURATION_S if quick else DURATION_S
    starts = random_starts(4 if quick else 24)
    full = [v.key for v in BASIN_VARIANTS if v.key != "clean_fea"]
    settings = [("default", full)]
    if not quick:
        settings += [
            ("no_raft_world", [*BASIN_SHORT, "no_raft_in_model"]),
            ("noise_free_sensor", list(BASIN_SHORT)),
            ("noise_x3", list(BASIN_SHORT)),
            ("world_physics", list(BASIN_SHORT)),
            ("world_fea", [*BASIN_SHORT, "clean_fea"]),
        ]
    trials = []
    for key, variants in settings:
        trials.append(
            _trial(
                TANK,
                tank_text(duration_s=duration, **SETTINGS[key]),
                "basin_trial",
                {"setting": key},
                starts=starts,
                variants=variants,
            )
        )
    return trials


#: The settings the tank studies vary, by name: ``tank_text`` options (default: none).
SETTINGS = {
    "default": {},
    "controller_fea": {"coefficients": "fea"},
    "controller_physics_fit": {"coefficients": "physics_fit"},
    "world_physics": {"world": "physics"},
    "world_fea": {"world": "fea"},
    "world_experiment": {"world": "experiment"},
    "gains_soft": {"gains": GAINS["soft"]},
    "gains_stiff": {"gains": GAINS["stiff"]},
    "no_raft_world": {"in_raft": False},
    "noise_free_sensor": {"position_noise_m": 0.0},
    "noise_x3": {"position_noise_m": 0.0015},
}
#: The known-object study's and the low-X study's settings, default first (a quick run runs the
#: default only).
KNOWN_SETTINGS = (
    "default",
    "controller_fea",
    "controller_physics_fit",
    "world_physics",
    "world_fea",
    "gains_soft",
    "gains_stiff",
)
LOW_X_SETTINGS = (
    "default",
    "world_physics",
    "world_fea",
    "world_experiment",
    "controller_physics_fit",
)


def _cases(settings, quick: bool) -> list[tuple[str, dict]]:
    """(setting, tank_text options) of ``settings``, the first only when ``quick``."""
    return [(name, SETTINGS[name]) for name in (settings[:1] if quick else settings)]


def known_trials(quick: bool) -> list[Trial]:
    duration = QUICK_DURATION_S if quick else DURATION_S
    return [
        _trial(
            TANK,
            tank_text(duration_s=duration, model=model, **options),
            "control_trial",
            {"setting": setting, "model": model},
        )
        for setting, options in _cases(KNOWN_SETTINGS, quick)
        for model in ("continuous", "discrete")
    ]


def prior_trials(quick: bool) -> list[Trial]:
    duration = QUICK_DURATION_S if quick else DURATION_S
    grid = [("wrench", w) for w in ((0.0, 1e4) if quick else PRIOR_WEIGHTS)]
    if not quick:
        grid += [("inverse_dynamics", w) for w in (0.0, 1e3, 1e4, 1e5)]
    return [
        _trial(
            TANK,
            tank_text(duration_s=duration, policy=policy, estimator=adaptive_estimator(weight)),
            "control_trial",
            {"policy": policy, "prior_weight": weight},
        )
        for policy, weight in grid
    ]


def low_x_trials(quick: bool) -> list[Trial]:
    duration = QUICK_DURATION_S if quick else DURATION_S
    return [
        _trial(
            TANK,
            tank_text(
                duration_s=duration,
                policy="inverse_dynamics",
                material_name="titanium",
                **options,
            ),
            "control_trial",
            {"setting": setting},
        )
        for setting, options in _cases(LOW_X_SETTINGS, quick)
    ]


TRIALS = {
    "landscape": landscape_trials,
    "basin": basin_trials,
    "known": known_trials,
    "prior": prior_trials,
    "low_x": low_x_trials,
}


# ---------------------------------------------------------------------------------------------
# Summaries (what the JSON holds; ``findings_identification`` formats its numbers from them)
# ---------------------------------------------------------------------------------------------


def _control_metrics(trial: dict) -> dict:
    return {
        "mean_position_error_mm": 1e3 * trial["mean_position_error_m"],
        "mean_orientation_error_deg": float(np.degrees(trial["mean_orientation_error_rad"])),
        "saturation_fraction": trial["saturation_fraction"],
        "completed": trial["completed"],
        "failure_reason": trial["failure_reason"],
        "end_time_s": trial["end_time_s"],
        "final_parameters": trial["final_parameters"],
        "fraction_radius_at_lower_bound": trial["fraction_radius_at_lower_bound"],
        "fraction_conductivity_at_lower_bound": trial["fraction_conductivity_at_lower_bound"],
        "wall_time_s": trial.get("wall_time_s", trial.get("timing", {}).get("wall_time_s")),
    }


def summarize(study: str, trials: list[dict]) -> dict:
    if study == "landscape":
        return {
            "worlds": {t["world"]: {"radii_m": t["radii_m"], "cases": t["cases"]} for t in trials}
        }
    if study == "basin":
        return {
            "cases": {
                t["setting"]: {
                    "mean_position_error_m": t["mean_position_error_m"],
                    "completed": t["completed"],
                    "variants": t["variants"],
                }
                for t in trials
            }
        }
    if study == "known":
        cases: dict = {}
        for t in trials:
            cases.setdefault(t["setting"], {})[t["model"]] = _control_metrics(t)
        return {"cases": cases}
    if study == "prior":
        cases = {}
        for t in trials:
            cases.setdefault(t["policy"], {})[f"{t['prior_weight']:g}"] = _control_metrics(t)
        return {"cases": cases}
    if study == "low_x":
        return {"cases": {t["setting"]: _control_metrics(t) for t in trials}}
    raise ValueError(f"study: unknown {study!r} (known: {list(STUDIES)})")


#: What the paper states for each study (its numbers; no measured value of ours is typed here).
PAPER = {
    "landscape": "L_a has a single minimum, at the true radius r = 0.02 m; L_w's global minimum is "
    "at r → 0, its gradient pointing there over a wide region (Fig. 7)",
    "basin": "all 100 random starts reach the global minimum (Fig. 8a)",
    "known": "the continuous model (Cu known object, wrench) tracks better than Pham 2021's "
    "discrete model (Fig. 10)",
    "prior": "without the prior the wrench controller's r or σ reach a lower bound and all three "
    "copper trials hit a wall; the prior improves the wrench controller (§5.5)",
    "low_x": "the identification box σ ∈ [2e6, 8e7] S/m spans common metals (§5.4); no low-X "
    "object (X = σμ0ωr² < 0.03) is manipulated",
}


# ---------------------------------------------------------------------------------------------
# Figures: the paper's number (or claim), ours at the defaults, and the spread over the choices
# ---------------------------------------------------------------------------------------------


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _dot_panel(ax, rows, xlabel, paper=None, paper_label=None, log=False):
    """rows: (label, value, colour); the first is the default (filled, larger)."""
    for k, (_label, value, colour) in enumerate(rows):
        if value is None or not np.isfinite(value):
            continue
        ax.plot(value, k, "o", ms=9 if k == 0 else 6, color=colour, mec="k", mew=0.6)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([r[0] for r in rows], fontsize=8)
    ax.invert_yaxis()
    if paper is not None:
        ax.axvline(paper, color="tab:red", ls="--", lw=1.4, label=paper_label)
        ax.legend(fontsize=8, loc="best")
    if log:
        ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.grid(alpha=0.3, axis="x")


def _reference(path: Path, name: str):
    """Another script's JSON next to this figure (the 3-seed, full-length runs), or None."""
    import json

    source = path.parent / name
    return json.loads(source.read_text()) if source.is_file() else None


def plot(study: str, record: dict, path: Path) -> None:
    plt = _pyplot()
    fig9 = _reference(path, "fig9_adaptive_spheres.json")
    fig9_groups = fig9["groups"] if fig9 else {}
    if study == "landscape":
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
        for ax, data in zip(axes, ("true_state", "tracker"), strict=True):
            rows = []
            for world, entry in record["worlds"].items():
                for case in entry["cases"].values():
                    if case["data"] != data:
                        continue
                    colour = {"experiment": "tab:blue", "fea": "tab:orange"}.get(
                        case["coefficients"], "tab:green"
                    )
                    label = (
                        f"world {world}, model {case['coefficients']} "
                        f"({case['acceleration_minima_count']} min)"
                    )
                    rows.append((label, 1e3 * case["acceleration_global_minimum_m"], colour))
            _dot_panel(ax, rows, "L_a's global minimum, r (mm)", 20.0, "truth = paper, 20 mm")
            ax.set_title(f"Fig. 7 on {data.replace('_', ' ')} data", fontsize=10)
    elif study == "basin":
        rows = []
        for setting, entry in record["cases"].items():
            for key, variant in entry["variants"].items():
                rows.append(
                    (
                        f"{setting} / {key}",
                        100.0 * variant["fraction_in_optimum_region"],
                        "tab:blue" if variant["data"] == "tracker" else "tab:green",
                    )
                )
        fig, ax = plt.subplots(figsize=(8.5, 0.28 * len(rows) + 1.8))
        _dot_panel(ax, rows, "starts reaching the optimum's region (%)", 100.0, "paper: 100 %")
        fig8 = _reference(path, "fig8_sysid_robustness.json")
        if fig8:
            share = fig8["cases"]["estimator"]["panels"]["full"][
                "fraction_in_global_minimum_region"
            ]
            ax.axvline(
                100.0 * share,
                color="0.3",
                ls=":",
                lw=1.4,
                label=f"fig8: {len(fig8['settings']['starts'])} starts × "
                f"{fig8['settings']['duration_s']:.0f} s",
            )
            ax.legend(fontsize=8, loc="lower right")
        ax.set_title(
            "Fig. 8 (a) on the exact world: blue tracker data, green noise-free", fontsize=10
        )
    elif study in ("known", "low_x"):
        if study == "known":
            entries = [
                (
                    f"{setting} / {model}",
                    metrics,
                    "tab:blue" if model == "continuous" else "tab:orange",
                )
                for setting, models in record["cases"].items()
                for model, metrics in models.items()
            ]
            title = "Fig. 10 known copper sphere (blue continuous, orange Pham 2021 discrete)"
        else:
            entries = [(s, m, "tab:purple") for s, m in record["cases"].items()]
            title = "Known titanium sphere (X = 0.018), inverse dynamics"
        fig, axes = plt.subplots(1, 3, figsize=(15, 0.35 * len(entries) + 2.2), sharey=True)
        for ax, (key, scale, label) in zip(
            axes,
            [
                ("mean_position_error_mm", 1.0, "mean position error (mm)"),
                ("mean_orientation_error_deg", 1.0, "mean orientation error (deg)"),
                ("saturation_fraction", 100.0, "saturation (%)"),
            ],
            strict=True,
        ):
            rows = [(name, scale * m[key], colour) for name, m, colour in entries]
            _dot_panel(ax, rows, label)
            if study == "known" and key != "saturation_fraction":
                for group, colour in (
                    ("continuous_known/copper", "tab:blue"),
                    ("pham_discrete_known/copper", "tab:orange"),
                ):
                    if group in fig9_groups:
                        value = fig9_groups[group][key]
                        ax.axvline(
                            value,
                            color=colour,
                            ls="--",
                            lw=1.0,
                            label=f"{group.split('/')[0]}: 3 seeds × 2400 s (fig9)",
                        )
                ax.legend(fontsize=7, loc="upper right")
        fig.suptitle(title + f"; {record['settings']['duration_s']:.0f} s trials", fontsize=10)
    elif study == "prior":
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
        for ax, (key, label) in zip(
            axes,
            [
                ("mean_position_error_mm", "mean position error (mm)"),
                ("mean_orientation_error_deg", "mean orientation error (deg)"),
            ],
            strict=True,
        ):
            for policy, colour in (("wrench", "tab:orange"), ("inverse_dynamics", "tab:blue")):
                cases = record["cases"].get(policy, {})
                weights = [float(w) for w in cases]
                # weight 0 (no prior) drawn one decade left of the smallest weight
                shown = [w if w > 0 else 10.0 for w in weights]
                values = [cases[w][key] for w in cases]
                order = np.argsort(shown)
                ax.plot(
                    np.array(shown)[order],
                    np.array(values)[order],
                    "o-",
                    color=colour,
                    label=policy.replace("_", " "),
                )
                for w, x, v in zip(cases, shown, values, strict=True):
                    if not cases[w]["completed"]:
                        ax.plot(x, v, "x", color="tab:red", ms=11, mew=2)
                # fig9's 3 seeds × 2400 s at no prior and its prior weight, hollow
                weight = fig9["settings"]["prior_weight"] if fig9 else None
                for group, x in (
                    (f"{policy}_no_prior/copper", 10.0),
                    (f"{policy}_prior/copper", weight),
                ):
                    if group in fig9_groups and x:
                        value = fig9_groups[group][key]
                        ax.plot(x, value, "o", mfc="none", mec=colour, ms=11, mew=1.5)
            ax.set_xscale("log")
            ax.set_xlabel("Eq. 25 prior weight (10 = no prior)")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.suptitle(
            "§5.5 prior weight, adaptive copper, 1 seed × 1200 s (hollow: fig9, 3 seeds × 2400 s; "
            "red x: wall hit; the paper: without the prior all 3 wrench trials hit a wall)",
            fontsize=10,
        )
    else:
        raise ValueError(f"study: unknown {study!r}")
    save_figure(fig, path, dpi=100)


def _print(study: str, record: dict) -> None:
    if study == "landscape":
        for world, entry in record["worlds"].items():
            for key, case in entry["cases"].items():
                print(
                    f"  world {world:8s} {key:24s} L_a minima "
                    f"{[round(1e3 * r, 2) for r in case['acceleration_minima_m']]} mm",
                    flush=True,
                )
    elif study == "basin":
        for setting, entry in record["cases"].items():
            for key, v in entry["variants"].items():
                second = v["second_basin"]
                print(
                    f"  {setting:18s} {key:28s} in region {100 * v['fraction_in_optimum_region']:5.1f}% "
                    f"at bound {100 * v['fraction_at_a_bound']:5.1f}% best "
                    f"({v['best']['radius_m']:.4f}, {v['best']['conductivity']:.3g}) second "
                    + (
                        f"({second['count']}: {second['radius_m']:.4f}, {second['conductivity']:.3g})"
                        if second
                        else "none"
                    ),
                    flush=True,
                )
    else:
        flat = record["cases"]
        rows = (
            [(f"{s}/{m}", v) for s, ms in flat.items() for m, v in ms.items()]
            if study in ("known", "prior")
            else list(flat.items())
        )
        for name, m in rows:
            print(
                f"  {name:34s} pos {m['mean_position_error_mm']:6.2f} mm  ori "
                f"{m['mean_orientation_error_deg']:5.2f} deg  sat {100 * m['saturation_fraction']:5.1f}%"
                + ("" if m["completed"] else f"  FAILED at {m['end_time_s']:.0f} s"),
                flush=True,
            )


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, "80 s trials, 4 starts, the default setting only")
    parser.add_argument("--only", nargs="+", default=list(STUDIES), choices=STUDIES)
    parser.add_argument(
        "--replot", action="store_true", help="redraw the PNGs from OUT's JSON, run nothing"
    )
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    records = {}
    if args.replot:
        import json

        for study in args.only:
            source = out / f"reexam_{study}.json"
            if not source.is_file():
                raise SystemExit(f"--replot: {source} does not exist (run the study first)")
            records[study] = json.loads(source.read_text())
            plot(study, records[study], out / f"reexam_{study}.png")
            print(f"redrew {out / f'reexam_{study}.png'}", flush=True)
        return records
    for study in args.only:
        trials = TRIALS[study](args.quick)
        print(f"{study}: {len(trials)} trials on {args.workers} workers", flush=True)
        clock = time.perf_counter()
        results = run_trials(f"reexam_{study}", trials, args)
        record = {
            "settings": {
                "study": study,
                "duration_s": (
                    (60.0 if args.quick else 600.0)
                    if study == "landscape"
                    else (QUICK_DURATION_S if args.quick else DURATION_S)
                ),
                "seed": 0,
                "quick": bool(args.quick),
                "trials": len(trials),
                "wall_time_s": time.perf_counter() - clock,
                # the trials' own wall times (this run may have reused them from the sweep folder)
                "trial_wall_time_s_total": float(
                    sum(
                        t.get("wall_time_s") or t.get("timing", {}).get("wall_time_s") or 0.0
                        for t in results
                    )
                ),
            },
            "paper": PAPER[study],
            **summarize(study, results),
        }
        if study == "basin":
            record["settings"]["starts"] = len(trials[0].kwargs["starts"])
            record["settings"]["equivalent_prediction"] = EQUIVALENT_PREDICTION
        if study == "known":
            record["settings"]["gains"] = GAINS
        _print(study, record)
        name = f"reexam_{study}"
        plot(study, record, out / f"{name}.png")
        atomic_write_json(out / f"{name}.json", record)
        print(f"wrote {out / name}.png and .json", flush=True)
        records[study] = record
    return records


if __name__ == "__main__":
    main()
