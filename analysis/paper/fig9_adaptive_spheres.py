"""Figs. 9-11 (§5.5): adaptive control of unknown copper and aluminium spheres on the square task.

The paper's protocol: copper and aluminium spheres (r = 0.02 m) in the raft, the 2400 s square
trajectory, three trials per controller and object; the adaptive controllers estimate (r, sigma)
online (one momentum step with backtracking per control period, mini-batch of 25, Eq. 23),
initialised at r = 0.01 m with copper's conductivity and density even for aluminium:

* (i) the wrench controller (Eq. 17) without the prior, (ii) with the prior (Eq. 25),
  (iii) the inverse-dynamics controller (Eq. 18) with the prior;
* two fixed-parameter baselines on copper with the object known: the discrete Pham-2021 model and
  the continuous model (Eqs. 2-16), both with the wrench controller (Fig. 10: "Cu known object
  wrench").

A trial that hits the tank wall is a failure and stops there; its errors are computed up to then.
The paper finds: without the prior the wrench controller's parameters reach a lower bound and all
three copper trials hit a wall; with the prior the wrench controller never fails but its parameters
vary a lot; the inverse-dynamics controller with the prior is the most repeatable, with the lowest
position and orientation errors (Figs. 9-11); the copper sphere saturated ~5% of the time.

Trials differ by ``simulation.seed`` (sensor noise and dropouts).  The prior's weight is
``--prior-weight`` (see ``fig8_sysid_robustness.DEFAULT_PRIOR_WEIGHT`` for why not the scenario's).

Outputs: fig9_paths.png (top views), fig10_errors.png (tracking errors), fig11_parameters.png
(r and sigma against time, copper) and fig9_adaptive_spheres.json.

    python -m analysis.paper.fig9_adaptive_spheres [--quick] [--workers 2] [--out DIR]
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analysis.common.figures import save_figure
from analysis.common.results import write_json
from analysis.common.runner import experiment_parser, module_trial, run_trials
from analysis.paper.fig8_sysid_robustness import DEFAULT_PRIOR_WEIGHT
from eddy_drake.common.layouts import COMMAND_DIPOLE, COMMAND_VALID
from eddy_drake.physics.objects import material
from eddy_drake.runs import metrics, plots
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario

NAME = "fig9_adaptive_spheres"
SCENARIO = "square_copper_tank"
MATERIALS = ("copper", "aluminum")
#: Every SERIES_STEP-th logged sample (at the control period) goes into the JSON and the plots.
SERIES_STEP = 10
#: The paper's initialisation (§5.5): r = 0.01 m, copper's sigma and density, whatever the object.
INITIAL_RADIUS = 0.01
COPPER = material("copper")


@dataclass(frozen=True)
class Configuration:
    key: str
    label: str
    policy: str
    model: str
    adaptive: bool
    use_prior: bool
    materials: tuple[str, ...]


CONFIGURATIONS = (
    Configuration(
        "wrench_no_prior", "wrench, no prior", "wrench", "continuous", True, False, MATERIALS
    ),
    Configuration("wrench_prior", "wrench + prior", "wrench", "continuous", True, True, MATERIALS),
    Configuration(
        "inverse_dynamics_prior",
        "inverse dynamics + prior",
        "inverse_dynamics",
        "continuous",
        True,
        True,
        MATERIALS,
    ),
    Configuration(
        "pham_discrete_known",
        "Pham 2021 (discrete), known",
        "wrench",
        "discrete",
        False,
        False,
        ("copper",),
    ),
    Configuration(
        "continuous_known",
        "continuous, known (wrench)",
        "wrench",
        "continuous",
        False,
        False,
        ("copper",),
    ),
)
BY_KEY = {c.key: c for c in CONFIGURATIONS}


def scenario_text(
    config: Configuration, material_name: str, seed: int, duration_s: float, prior_weight: float
) -> str:
    """The YAML override of ``square_copper_tank`` for one trial."""
    base = load_scenario(SCENARIO)
    if config.adaptive:
        estimator = (
            f"{{enabled: true, initial_radius: {INITIAL_RADIUS!r}, "
            f"initial_conductivity: {float(COPPER.conductivity)!r}, density: {float(COPPER.density)!r}, "
            f"use_prior: {str(config.use_prior).lower()}, prior_weight: {float(prior_weight)!r}}}"
        )
    else:
        truth = material(material_name)
        estimator = (
            f"{{enabled: false, initial_radius: {float(base.object.shape.radius)!r}, "
            f"initial_conductivity: {float(truth.conductivity)!r}, density: {float(truth.density)!r}}}"
        )
    return f"""
object: {{shape: {{material: {material_name}}}}}
controller: {{policy: {config.policy}, model: {config.model}}}
estimator: {estimator}
simulation: {{seed: {int(seed)}, duration_s: {float(duration_s)!r}, log_period_s: {float(base.controller.period_s)!r}}}
"""


def make_trial(key: str, material_name: str, seed: int, duration_s: float, prior_weight: float):
    """The sweep runner's trial of one (configuration, material, seed)."""
    return module_trial(
        __name__,
        SCENARIO,
        scenario_text(BY_KEY[key], material_name, seed, duration_s, prior_weight),
        seed,
        {"configuration": key, "material": material_name, "seed": seed},
    )


def run_trial(scenario) -> dict:
    """One trial in a worker process: metrics and down-sampled series (the diagram dies here)."""
    from analysis.paper.fig7_loss_landscape import run_logged_trial

    clock = time.perf_counter()
    run, logs = run_logged_trial(scenario)
    wall = time.perf_counter() - clock
    times = logs["time"]
    true_state, desired = logs["true_state"], logs["desired_state"]
    tracking = metrics.tracking_summary(times, true_state, desired)
    command = logs["command"]
    valid = command[:, COMMAND_VALID] > 0.5
    dipoles = np.where(valid, command[:, COMMAND_DIPOLE], 0.0)
    saturation = (
        metrics.saturation_fraction(dipoles[valid], scenario.sources.max_dipole)
        if np.any(valid)
        else 0.0
    )
    parameters = logs["object_parameters"]
    spec = run.sim.stack.estimator.spec
    r_low = parameters[:, 0] <= spec.radius_bounds[0] * (1 + 1e-9)
    s_low = parameters[:, 1] <= spec.conductivity_bounds[0] * (1 + 1e-9)
    yaw = 2.0 * np.arctan2(true_state[:, 6], true_state[:, 3])
    step = slice(None, None, SERIES_STEP)
    result = {
        "completed": bool(run.completed),
        "failure_reason": run.failure_reason,
        "end_time_s": float(run.end_time),
        "timing": {"wall_time_s": wall},
        "mean_position_error_m": tracking["mean_position_error"],
        "max_position_error_m": tracking["max_position_error"],
        "mean_orientation_error_rad": tracking["mean_orientation_error"],
        "max_orientation_error_rad": tracking["max_orientation_error"],
        "saturation_fraction": float(saturation),
        "invalid_command_fraction": float(np.mean(~valid)),
        "final_parameters": [float(parameters[-1, 0]), float(parameters[-1, 1])],
        "median_parameters_after_600_s": [
            float(np.median(parameters[times >= 600.0, 0])) if np.any(times >= 600.0) else None,
            float(np.median(parameters[times >= 600.0, 1])) if np.any(times >= 600.0) else None,
        ],
        "fraction_radius_at_lower_bound": float(np.mean(r_low)),
        "fraction_conductivity_at_lower_bound": float(np.mean(s_low)),
        # Rounded to well below what the figures resolve (0.01 mm, 1e-4 rad, 1e4 S/m).
        "series": {
            "time_s": times[step].tolist(),
            "x_m": np.round(true_state[step, 0], 5).tolist(),
            "y_m": np.round(true_state[step, 1], 5).tolist(),
            "yaw_rad": np.round(yaw[step], 4).tolist(),
            "radius_m": np.round(parameters[step, 0], 6).tolist(),
            "conductivity": np.round(parameters[step, 1], -4).tolist(),
        },
        "end_position_m": [float(true_state[-1, 0]), float(true_state[-1, 1])],
    }
    del run, logs
    gc.collect()
    return result


def group_summary(trials) -> dict:
    position = np.array([t["mean_position_error_m"] for t in trials])
    orientation = np.array([t["mean_orientation_error_rad"] for t in trials])
    return {
        "trials": len(trials),
        "failures": int(sum(not t["completed"] for t in trials)),
        "mean_position_error_mm": float(1e3 * position.mean()),
        "position_error_range_mm": [float(1e3 * position.min()), float(1e3 * position.max())],
        "mean_orientation_error_deg": float(np.degrees(orientation.mean())),
        "orientation_error_range_deg": [
            float(np.degrees(orientation.min())),
            float(np.degrees(orientation.max())),
        ],
        "saturation_fraction_mean": float(np.mean([t["saturation_fraction"] for t in trials])),
        "final_radius_m": [t["final_parameters"][0] for t in trials],
        "final_conductivity": [t["final_parameters"][1] for t in trials],
        "fraction_radius_at_lower_bound": [t["fraction_radius_at_lower_bound"] for t in trials],
        "fraction_conductivity_at_lower_bound": [
            t["fraction_conductivity_at_lower_bound"] for t in trials
        ],
        "end_times_s": [t["end_time_s"] for t in trials],
    }


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _draw_tank(ax, scenario):
    from analysis.common.figures import draw_tank

    draw_tank(ax, scenario.tank, contact_label="wall contact")
    plots.draw_sources(
        ax, scenario_build.source_layout(scenario).positions, size=90, label="sources"
    )


def plot_paths(path, trials, scenario, desired):
    plt = _pyplot()
    rows = [
        k
        for k in ("inverse_dynamics_prior", "wrench_prior")
        if any(t["configuration"] == k for t in trials)
    ]
    if not rows:
        return
    fig, axes = plt.subplots(
        len(rows), len(MATERIALS), figsize=(5.2 * len(MATERIALS), 5.0 * len(rows)), squeeze=False
    )
    for i, key in enumerate(rows):
        for j, material_name in enumerate(MATERIALS):
            ax = axes[i, j]
            _draw_tank(ax, scenario)
            ax.plot(desired[:, 0], desired[:, 1], "k--", lw=1.2, label="desired")
            chosen = [
                t for t in trials if t["configuration"] == key and t["material"] == material_name
            ]
            for k, trial in enumerate(chosen):
                series = trial["series"]
                x = np.array([*series["x_m"], trial["end_position_m"][0]])
                y = np.array([*series["y_m"], trial["end_position_m"][1]])
                ax.plot(
                    x, y, color="tab:blue", lw=1.1, alpha=0.85, label="trials" if k == 0 else None
                )
                if not trial["completed"]:
                    ax.plot(x[-1], y[-1], "x", color="tab:red", ms=10, mew=2, label="wall hit")
            failures = sum(not t["completed"] for t in chosen)
            ax.set_title(
                f"{BY_KEY[key].label}, {material_name} sphere\n{len(chosen)} trials, {failures} failed",
                fontsize=10,
            )
            ax.set_aspect("equal")
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            handles, labels = ax.get_legend_handles_labels()
            unique = dict(zip(labels, handles, strict=True))
            ax.legend(unique.values(), unique.keys(), fontsize=7, loc="lower center", ncol=3)
    fig.suptitle(
        "Fig. 9: adaptive control along the square (top view, true positions)", fontsize=11
    )
    save_figure(fig, path, dpi=110)


def plot_errors(path, trials, groups):
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    for ax, (key, scale, unit) in zip(
        axes,
        [
            ("mean_position_error_m", 1e3, "position error (mm)"),
            ("mean_orientation_error_rad", np.degrees(1.0), "orientation error (deg)"),
        ],
        strict=True,
    ):
        labels = []
        for x, (config, material_name) in enumerate(groups):
            chosen = [
                t for t in trials if t["configuration"] == config and t["material"] == material_name
            ]
            values = np.array([scale * t[key] for t in chosen])
            failed = np.array([not t["completed"] for t in chosen])
            ax.vlines(x, values.min(), values.max(), color="0.4", lw=2)
            offsets = np.linspace(-0.12, 0.12, len(values)) if len(values) > 1 else np.zeros(1)
            ax.scatter(x + offsets[~failed], values[~failed], color="tab:blue", zorder=3, s=30)
            ax.scatter(
                x + offsets[failed],
                values[failed],
                facecolors="none",
                edgecolors="tab:red",
                zorder=3,
                s=60,
                lw=1.5,
            )
            short = {"copper": "Cu", "aluminum": "Al"}[material_name]
            labels.append(
                f"{short}: {BY_KEY[config].label}"
                + (f"\n({failed.sum()} failed)" if failed.any() else "")
            )
        ax.set_xticks(range(len(groups)))
        ax.set_xticklabels(labels, rotation=35, ha="right", fontsize=8)
        ax.set_ylabel(f"mean absolute {unit}")
        ax.grid(alpha=0.3, axis="y")
    axes[0].scatter([], [], color="tab:blue", label="completed trial")
    axes[0].scatter(
        [], [], facecolors="none", edgecolors="tab:red", label="wall hit (error up to the halt)"
    )
    axes[0].legend(fontsize=8, loc="upper left")
    fig.suptitle("Fig. 10: tracking error per trial (points) and range (bars)", fontsize=11)
    save_figure(fig, path, dpi=110)


def plot_parameters(path, trials, truth):
    plt = _pyplot()
    keys = [
        c.key
        for c in CONFIGURATIONS
        if c.adaptive and any(t["configuration"] == c.key for t in trials)
    ]
    if not keys:
        return
    fig, axes = plt.subplots(
        2, len(keys), figsize=(5.0 * len(keys), 6.0), squeeze=False, sharex=True
    )
    colors = ["tab:blue", "tab:green", "tab:purple", "tab:brown"]
    for j, key in enumerate(keys):
        chosen = [t for t in trials if t["configuration"] == key and t["material"] == "copper"]
        for k, trial in enumerate(chosen):
            series = trial["series"]
            for i, (name, scale) in enumerate([("radius_m", 1e3), ("conductivity", 1e-7)]):
                values = scale * np.array(series[name])
                axes[i, j].plot(
                    series["time_s"],
                    values,
                    color=colors[k % 4],
                    lw=1.0,
                    label=f"seed {trial['seed']}",
                )
                if not trial["completed"]:
                    axes[i, j].plot(
                        series["time_s"][-1], values[-1], "x", color="tab:red", ms=9, mew=2
                    )
        axes[0, j].axhline(1e3 * truth[0], color="k", ls="--", lw=1)
        axes[1, j].axhline(1e-7 * truth[1], color="k", ls="--", lw=1)
        axes[0, j].set_title(f"{BY_KEY[key].label} (copper)", fontsize=10)
        axes[0, j].set_ylabel("radius r (mm)")
        axes[1, j].set_ylabel("conductivity sigma (1e7 S/m)")
        axes[1, j].set_xlabel("time (s)")
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(
        "Fig. 11: adapted parameters, copper sphere (dashed: truth; red x: wall hit)", fontsize=11
    )
    save_figure(fig, path, dpi=110)


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, "one seed, 200 s trials")
    parser.add_size("--duration", 200.0, 2400.0, "trial length, s")
    parser.add_size("--seeds", 1, 3, "trials per group")
    parser.add_argument("--configurations", default=",".join(BY_KEY), help="comma-separated keys")
    parser.add_argument("--materials", default=",".join(MATERIALS))
    parser.add_argument("--prior-weight", type=float, default=DEFAULT_PRIOR_WEIGHT)
    args = parser.parse_args(argv)
    duration, seeds = args.duration, args.seeds
    wanted_materials = [m for m in args.materials.split(",") if m]
    for key in args.configurations.split(","):
        if key not in BY_KEY:
            raise ValueError(f"--configurations: unknown key {key!r} (known: {list(BY_KEY)})")
    groups = [
        (key, material_name)
        for key in BY_KEY
        if key in args.configurations.split(",")
        for material_name in BY_KEY[key].materials
        if material_name in wanted_materials
    ]
    tasks = [
        make_trial(key, m, seed, duration, args.prior_weight)
        for key, m in groups
        for seed in range(seeds)
    ]
    print(f"{len(tasks)} trials of {duration:.0f} s on {args.workers} workers", flush=True)
    trials = run_trials(NAME, tasks, args)
    for done, trial in enumerate(trials, 1):
        _progress(trial, done, len(trials))

    scenario = load_scenario(SCENARIO)
    reference = scenario_build.reference_trajectory(scenario)
    # The whole square, whatever the trial length, so short trials show where they were going.
    desired = reference.evaluate_many(np.linspace(0.0, reference.times[-1], 600))[:, 0:2]
    truth = (float(scenario.object.shape.radius), float(COPPER.conductivity))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plot_paths(out / "fig9_paths.png", trials, scenario, desired)
    plot_errors(out / "fig10_errors.png", trials, groups)
    plot_parameters(out / "fig11_parameters.png", trials, truth)
    summary = {
        f"{key}/{m}": group_summary(
            [t for t in trials if t["configuration"] == key and t["material"] == m]
        )
        for key, m in groups
    }
    for name, group in summary.items():
        print(
            f"{name:36s} pos {group['mean_position_error_mm']:6.2f} mm "
            f"[{group['position_error_range_mm'][0]:.2f}, {group['position_error_range_mm'][1]:.2f}]  "
            f"ori {group['mean_orientation_error_deg']:5.2f} deg  failures {group['failures']}/{group['trials']}  "
            f"saturation {100 * group['saturation_fraction_mean']:.1f}%",
            flush=True,
        )
    result = {
        "settings": {
            "scenario": SCENARIO,
            "duration_s": duration,
            "seeds": list(range(seeds)),
            "prior_weight": args.prior_weight,
            "initial_parameters": [INITIAL_RADIUS, float(COPPER.conductivity)],
            "estimator_density": float(COPPER.density),
            "configurations": {
                c.key: c.__dict__ | {"materials": list(c.materials)}
                for c in CONFIGURATIONS
                if any(c.key == g[0] for g in groups)
            },
            "series_step_s": SERIES_STEP * scenario.controller.period_s,
            "quick": bool(args.quick),
            "workers": args.workers,
        },
        "groups": summary,
        "trials": trials,
    }
    write_json(out / f"{NAME}.json", result)
    print(f"wrote {out}/fig9_paths.png, fig10_errors.png, fig11_parameters.png and {NAME}.json")
    return result


def _progress(trial, done, total):
    status = "ok" if trial["completed"] else f"FAILED at {trial['end_time_s']:.0f} s"
    print(
        f"[{done}/{total}] {trial['configuration']:24s} {trial['material']:9s} seed {trial['seed']}: "
        f"{1e3 * trial['mean_position_error_m']:.2f} mm, {status} ({trial['wall_time_s']:.0f} s)",
        flush=True,
    )


if __name__ == "__main__":
    main()
