"""Fig. 6 (§5.2): control authority of the continuous model vs the Pham-2021 discrete model, 6-DOF.

Random initial 6-DOF poses are regulated to the workspace origin frame with the wrench policy
(Eq. 17) on (a) the continuous-in-position model (Eqs. 2-16) and (b) the discrete model of Pham et
al. 2021 (theta restricted to 0, 90 or 180 deg), each with 2 sources and with 4 sources (a
tetrahedron), all at 0.1 m from the centre.  Per trial: the settling time of §5.2 (both errors
within 1% of their initial values for good) and the normalised path lengths, position and
orientation, up to the settling time (``eddy_drake.runs.metrics``).  The figure is the paper's: notched
box plots (notch = 95% CI of the median, outliers omitted), with a two-sided Mann-Whitney U p-value
per continuous/discrete pair in the JSON.

Choices (the paper gives none of these):

* Poses: position uniform in the cube [-0.02, 0.02]^3 m (the object stays well outside the sources'
  near field, rho / r >= 4), orientation uniform on SO(3) (scipy's ``Rotation.random``: rotation
  angles up to 180 deg, median ~126 deg).  One seeded set of poses serves all four configurations.
* A pure setpoint (``trajectory: !Regulate {duration_s: 0}``): the PD law is told to go to the
  origin frame at t = 0, as in "the object was then controlled to align with the workspace frame".
  The PD gains are the 6-DOF scenarios' (Kp = 0.01 1/s^2, Kd = 0.2 1/s: critically damped,
  omega_n = 0.1 rad/s, an ideal 1% settling time of ~66 s) times the true mass matrix.
* The world (``--world``, default ``exact``): the simulated truth is the sphere's exact multipole
  solution (``truth_model: exact``, the physical world of every shipped scenario) and the controller
  keeps the shipped 6-DOF scenarios' Table-1 set, so both models are compared as they would run on
  a real sphere: with the model error the paper's own controller had.  ``--world fea`` is the
  earlier idealised study: truth and controller both on Table 1's "fea" set (no model mismatch),
  a comparison of control authority alone.  Either way the object is known: estimator off with the
  true r and sigma.  Near-perfect sensing (10 um, 0.1 mrad, no dropouts) so that the 1% band (~0.2 mm,
  ~1 deg) measures control, not noise, and the tracker's smoothing window sized for that noise:
  5 s (``TRACKER_WINDOW_S``; the runs before it used the base scenario's 20 s: fig6_1000_exact_window20.json).
* Q of Eq. 17: forces 1, torques 1000 = (1 / 0.0316 m)^2.  A pilot (one pose, 300 s) with the tank's
  default 100 left the orientation ringing at 1-3 deg (the 1% band is ~1 deg) and never settled;
  with m / I = 6250 (the sphere's radius of gyration) the position wandered by several mm; 1000
  settled the 4-source trial cleanly (0.01 mm, 0.03 deg).  The same Q for both models.
* Trial length 600 s (full), logged every 0.5 s; a trial that is not inside the band for good by the
  end, and then for at least 100 s, "never settles" and is counted, not plotted.

Usage: ``python -m analysis.paper.fig6_model_comparison [--quick] [--trials N] [--world exact|fea]
[--out DIR]``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from analysis.common.figures import save_figure
from analysis.common.results import write_json
from analysis.common.runner import (
    Trial,
    closed_loop,
    experiment_parser,
    run_trials,
    sweep_folder,
    trial_function,
)
from eddy_drake.physics.objects import MATERIALS, sphere_mass_matrix_diagonal
from eddy_drake.runs import metrics

# matplotlib and scipy.stats are imported where they are used: a sweep's workers import this
# module for ``trial`` only, and each of those imports costs ~25 MB of every worker's memory.

NAME = "fig6_model_comparison"
SOURCE_COUNTS = (2, 4)
MODELS = ("continuous", "discrete")
POSITION_HALF_WIDTH_M = 0.02
SPHERE_RADIUS_M = 0.02
FULL_TRIAL_S = 600.0
QUICK_TRIAL_S = 200.0
#: A trial counts as settled only if it then stays in the band for at least this long before the
#: end (a brief visit of the band in the last samples is not evidence of "never again"); quick
#: trials use a third of their length.
SETTLED_HOLD_S = 100.0
#: (choice) The tracker's window for this near-perfect sensor (10 um, 1e-4 rad): 5 s, the most
#: accurate of the windows tried on a recorded trial and far cheaper than the base scenario's 20 s,
#: which suits its 0.5 mm noise (analysis/sensitivity/tracker_window_study.py; numbers in analysis/notes/sweeps.md).
TRACKER_WINDOW_S = 5.0
#: Eq. 17's Q on torques relative to forces, (1 / 0.0316 m)^2 (see the module docstring).
TORQUE_WEIGHT = 1000.0
LOG_PERIOD_S = 0.5
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
PATH_KEYS = ("position_path_length", "orientation_path_length")
#: ``--world``: the truth model, and the controller's Table-1 set (None: the base scenario's).
WORLDS = {"exact": ("exact", None), "fea": ("fea", "fea")}


def sample_poses(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(positions (count, 3) uniform in the cube, rotation vectors (count, 3) uniform on SO(3))."""
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-POSITION_HALF_WIDTH_M, POSITION_HALF_WIDTH_M, size=(count, 3))
    rotation_vectors = Rotation.random(count, random_state=rng).as_rotvec()
    return positions, rotation_vectors


def scenario_text(
    count: int, model: str, position, rotation_vector, duration_s: float, world: str = "exact"
) -> str:
    """The YAML override of ``regulate_6dof_4_sources`` for one trial (see the module docstring)."""
    copper = MATERIALS["copper"]
    truth, coefficients = WORLDS[world]
    coefficients_line = f"\n  coefficients: {coefficients}" if coefficients else ""
    mass = sphere_mass_matrix_diagonal(SPHERE_RADIUS_M, copper.density)
    return f"""
name: fig6_{model}_{count}_sources
object: {{shape: !Sphere {{material: copper, radius: {SPHERE_RADIUS_M}}}, truth_model: {truth}}}
sources: {{layout: !Equidistant {{count: {count}, distance: 0.10}}}}
sensing:
  sensor: !NoisyPose {{position_noise_m: 1.0e-5, orientation_noise_rad: 1.0e-4,
    dropout_probability: 0.0}}
  tracker_window_s: {TRACKER_WINDOW_S}
controller:
  policy: wrench
  model: {model}{coefficients_line}
  nominal_mass: {mass[0]:.10g}
  nominal_inertia: {mass[3]:.10g}
  torque_weight: {TORQUE_WEIGHT}
estimator: {{enabled: false, initial_radius: {SPHERE_RADIUS_M},
  initial_conductivity: {copper.conductivity:.6g}, density: {copper.density}}}
trajectory: !Regulate
  duration_s: 0.0
  initial_position: [{position[0]:.9g}, {position[1]:.9g}, {position[2]:.9g}]
  initial_rotation_vector: [{rotation_vector[0]:.9g}, {rotation_vector[1]:.9g}, {rotation_vector[2]:.9g}]
simulation: {{duration_s: {duration_s}, log_period_s: {LOG_PERIOD_S}}}
"""


def trial_metrics(times, states, hold_s: float = SETTLED_HOLD_S) -> dict:
    """Settling time and normalised path lengths of one trial (``metrics``, §5.2).

    A settling index later than ``times[-1] - hold_s`` counts as never settled.
    """
    position_error = metrics.position_error(states[:, 0:3], np.zeros(3))
    orientation_error = metrics.orientation_error_angle(states[:, 3:7], IDENTITY)
    index = metrics.settling_index(position_error, orientation_error)
    if index is not None and times[-1] - times[index] < hold_s:
        index = None
    result = {
        "initial_position_error_m": float(position_error[0]),
        "initial_orientation_error_rad": float(orientation_error[0]),
        "final_position_error_m": float(position_error[-1]),
        "final_orientation_error_rad": float(orientation_error[-1]),
        "settled": index is not None,
        "settling_time_s": None,
        "position_path_length": None,
        "orientation_path_length": None,
    }
    if index is not None:
        result["settling_time_s"] = float(times[index])
        result["position_path_length"] = metrics.normalized_path_length(
            states[:, 0:3], index, position_error[0]
        )
        if orientation_error[0] > 0.0:  # a position-only start has no orientation scale
            result["orientation_path_length"] = metrics.normalized_angular_path_length(
                states[:, 3:7], index, orientation_error[0]
            )
    return result


def trial(scenario, hold_s: float = SETTLED_HOLD_S) -> dict:
    """One closed-loop trial (the sweep runner's trial function: runs in a worker)."""
    run, logs = closed_loop(scenario)
    result = trial_metrics(logs["time"], logs["true_state"], hold_s)
    result["timing"] = {"wall_s": run.wall_time_s}
    # No gc.collect() here: it freed nothing and a full collection of a worker's heap is a
    # noticeable part of a trial (analysis/notes/sweeps.md).
    return result


def make_trials(
    trials: int, duration: float, seed: int, hold: float, world: str = "exact"
) -> list[Trial]:
    """Every (pose, source count, model) trial: one seeded set of poses for all configurations,
    pose-major, so that a partial run (a long sweep stopped midway) has all four per pose."""
    positions, rotation_vectors = sample_poses(trials, seed)
    return [
        Trial(
            "regulate_6dof_4_sources",
            scenario_text(count, model, positions[k], rotation_vectors[k], duration, world),
            seed=0,
            function=trial_function(__name__, "trial"),
            kwargs={"hold_s": hold},
            labels={"count": count, "model": model, "pose_index": k},
        )
        for k in range(trials)
        for count in SOURCE_COUNTS
        for model in MODELS
    ]


def world_settings(trial: Trial) -> dict:
    """The truth model and the controller's Table-1 set as the trials resolve them."""
    scenario, _ = trial.resolve()
    return {
        "truth_model": scenario.object.truth_model,
        "controller_coefficients": scenario.controller.coefficients,
    }


def _values(results, count, model, key) -> np.ndarray:
    return np.array(
        [r[key] for r in results if r["count"] == count and r["model"] == model and r["settled"]],
        dtype=float,
    )


def _mann_whitney(a: np.ndarray, b: np.ndarray) -> dict:
    if a.size == 0 or b.size == 0:
        return {"U": None, "p_value": None, "n_continuous": int(a.size), "n_discrete": int(b.size)}
    from scipy.stats import mannwhitneyu

    test = mannwhitneyu(a, b, alternative="two-sided")
    return {
        "U": float(test.statistic),
        "p_value": float(test.pvalue),
        "n_continuous": int(a.size),
        "n_discrete": int(b.size),
    }


def _paired(results, count: int, key: str) -> dict:
    """Same pose, both models settled: Wilcoxon signed-rank test and the median of the differences.

    Not the paper's test (Mann-Whitney, unpaired); the poses are shared, so a paired test is the
    more powerful one and is given alongside.
    """
    by_pose = {}
    for r in results:
        if r["count"] == count and r["settled"] and r[key] is not None:
            by_pose.setdefault(r["pose_index"], {})[r["model"]] = r[key]
    pairs = np.array(
        [(v["continuous"], v["discrete"]) for v in by_pose.values() if len(v) == 2], dtype=float
    )
    if len(pairs) == 0 or np.all(pairs[:, 0] == pairs[:, 1]):
        return {
            "n_pairs": int(len(pairs)),
            "p_value": None,
            "median_difference_continuous_minus_discrete": None,
            "share_continuous_shorter": None,
        }
    from scipy.stats import wilcoxon

    difference = pairs[:, 0] - pairs[:, 1]
    return {
        "n_pairs": int(len(pairs)),
        "p_value": float(wilcoxon(pairs[:, 0], pairs[:, 1]).pvalue),
        "median_difference_continuous_minus_discrete": float(np.median(difference)),
        "share_continuous_shorter": float(np.mean(difference < 0.0)),
    }


def _stats(values: np.ndarray) -> dict:
    if values.size == 0:
        return {"n": 0, "median": None, "q1": None, "q3": None, "mean": None}
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return {
        "n": int(values.size),
        "median": float(median),
        "q1": float(q1),
        "q3": float(q3),
        "mean": float(values.mean()),
    }


def summarise(results: list[dict]) -> dict:
    summary = {}
    for count in SOURCE_COUNTS:
        block = {"per_model": {}, "mann_whitney": {}}
        for model in MODELS:
            rows = [r for r in results if r["count"] == count and r["model"] == model]
            block["per_model"][model] = {
                "trials": len(rows),
                "never_settled": int(sum(not r["settled"] for r in rows)),
                "settling_time_s": _stats(_values(results, count, model, "settling_time_s")),
                "position_path_length": _stats(
                    _values(results, count, model, "position_path_length")
                ),
                "orientation_path_length": _stats(
                    _values(results, count, model, "orientation_path_length")
                ),
            }
        block["wilcoxon_paired"] = {}
        for key in ("position_path_length", "orientation_path_length", "settling_time_s"):
            block["mann_whitney"][key] = _mann_whitney(
                _values(results, count, "continuous", key), _values(results, count, "discrete", key)
            )
            block["wilcoxon_paired"][key] = _paired(results, count, key)
        summary[f"{count}_sources"] = block
    return summary


def plot(results: list[dict], summary: dict, path: Path, trials: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(SOURCE_COUNTS), figsize=(11, 4.8), sharey=True)
    colours = {"continuous": "tab:blue", "discrete": "tab:orange"}
    for ax, count in zip(axes, SOURCE_COUNTS, strict=True):
        data, labels, box_colours, positions = [], [], [], []
        for k, key in enumerate(("position_path_length", "orientation_path_length")):
            for j, model in enumerate(MODELS):
                values = _values(results, count, model, key)
                data.append(values if values.size else np.array([np.nan]))
                labels.append(model)
                box_colours.append(colours[model])
                positions.append(3 * k + j + 1)
        boxes = ax.boxplot(
            data,
            positions=positions,
            notch=True,
            showfliers=False,
            patch_artist=True,
            widths=0.7,
            bootstrap=1000,
        )
        for patch, colour in zip(boxes["boxes"], box_colours, strict=True):
            patch.set_facecolor(colour)
            patch.set_alpha(0.6)
        block = summary[f"{count}_sources"]
        for k, key in enumerate(("position_path_length", "orientation_path_length")):
            p = block["mann_whitney"][key]["p_value"]
            text = "p = n/a" if p is None else f"p = {p:.1e}" if p < 1e-3 else f"p = {p:.3f}"
            ax.text(
                3 * k + 1.5,
                1.0,
                text,
                ha="center",
                va="bottom",
                fontsize=9,
                transform=ax.get_xaxis_transform(),
                clip_on=False,
            )
        ax.set_xticks([1.5, 4.5], ["position", "orientation"])
        never = {m: block["per_model"][m]["never_settled"] for m in MODELS}
        ax.set_title(
            f"({'ab'[SOURCE_COUNTS.index(count)]}) {count} field sources\n"
            f"never settled: continuous {never['continuous']}, discrete {never['discrete']}"
            f" (of {trials})",
            fontsize=10,
            pad=18,
        )
        ax.axhline(1.0, color="0.5", lw=0.8, ls=":")
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("normalised path length (1 = shortest path)")
    handles = [plt.Rectangle((0, 0), 1, 1, fc=colours[m], alpha=0.6) for m in MODELS]
    axes[-1].legend(
        handles,
        ["continuous model (Eqs. 2-16)", "discrete model (Pham 2021)"],
        loc="upper right",
        fontsize=9,
    )
    fig.suptitle(
        "6-DOF regulation to the origin frame, wrench policy (Eq. 17): path length to settling",
        fontsize=11,
    )
    save_figure(fig, path, dpi=130)


def replot(out: Path) -> Path:
    """Recomputes the summary and the figure from the stored per-trial results."""
    path = out / f"{NAME}.json"
    payload = json.loads(path.read_text())
    results = payload["trials"]
    payload["summary"] = summarise(results)
    png = out / f"{NAME}.png"
    plot(results, payload["summary"], png, payload["settings"]["trials_per_configuration"])
    write_json(path, payload, indent=1)
    report(payload["summary"])
    print(f"wrote {png}")
    return png


def partial(out: Path) -> Path:
    """No simulation: the summary and figure of the trials finished so far in ``OUT/sweeps/`` (a
    long run under way or stopped), over the poses whose four configurations are all done (so the
    comparison stays paired as in a full run); writes ``fig6_model_comparison_partial.{json,png}``."""
    from eddy_drake.runs.sweep import load_records

    records = load_records(sweep_folder(out, NAME))
    by_pose: dict[int, list[dict]] = {}
    for record in records:
        if record["error"] is None:
            by_pose.setdefault(record["labels"]["pose_index"], []).append(record)
    per_pose = len(SOURCE_COUNTS) * len(MODELS)
    complete = sorted(k for k, done in by_pose.items() if len(done) == per_pose)
    results = [r["labels"] | r["result"] for k in complete for r in by_pose[k]]
    if not results:
        raise SystemExit(f"{NAME} --partial: no pose of {out} has all four trials done yet")
    summary = summarise(results)
    png = out / f"{NAME}_partial.png"
    plot(results, summary, png, len(complete))
    done = [r for r in records if r["error"] is None]
    walls = [r["timing"]["wall_s"] for r in done if r["timing"].get("wall_s") is not None]
    commits: dict[str, int] = {}
    for r in done:
        commit = (r.get("code") or {}).get("commit") or "unknown"
        commits[commit] = commits.get(commit, 0) + 1
    payload = {
        "name": NAME,
        "partial": True,
        "settings": world_settings(Trial.from_dict(records[0]["trial"])),
        "complete_poses": len(complete),
        "planned_poses": len(records) // per_pose,
        "trials_done": len(done),
        "trial_wall_s": {"median": float(np.median(walls)), "mean": float(np.mean(walls))}
        if walls
        else None,
        "trials_per_commit": commits,
        "summary": summary,
        "trials": results,
    }
    write_json(out / f"{NAME}_partial.json", payload, indent=1)
    report(summary)
    print(f"{len(complete)} complete poses of {payload['planned_poses']}; wrote {png}")
    return png


def report(summary: dict) -> None:
    for count in SOURCE_COUNTS:
        block = summary[f"{count}_sources"]
        for model in MODELS:
            row = block["per_model"][model]
            print(
                f"{count} sources {model:10s}: never settled {row['never_settled']}/{row['trials']}"
                f"  median path pos {row['position_path_length']['median']}"
                f"  ori {row['orientation_path_length']['median']}"
                f"  settle {row['settling_time_s']['median']} s"
            )
        for key, test in block["mann_whitney"].items():
            paired = block["wilcoxon_paired"][key]
            print(
                f"  {key}: Mann-Whitney p = {test['p_value']}, paired Wilcoxon p = "
                f"{paired['p_value']} ({paired.get('share_continuous_shorter')} shorter)"
            )


def main(argv=None) -> Path:
    parser = experiment_parser(__file__, __doc__, "3 poses, 200 s trials")
    parser.add_size("--trials", 3, 100, "poses per configuration")
    parser.add_size("--duration", QUICK_TRIAL_S, FULL_TRIAL_S, "trial length, s")
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument(
        "--world",
        choices=sorted(WORLDS),
        default="exact",
        help="exact (default): exact-sphere truth, the controller on the shipped Table-1 set; "
        "fea: truth and controller both on Table 1's fea set (no model mismatch)",
    )
    parser.add_argument(
        "--replot",
        action="store_true",
        help="no simulation: re-summarise and re-plot the trials of an existing JSON in --out",
    )
    parser.add_argument(
        "--partial",
        action="store_true",
        help="no simulation: summarise the trials finished so far in --out (a run under way)",
    )
    args = parser.parse_args(argv)
    if args.replot:
        return replot(args.out)
    if args.partial:
        return partial(args.out)
    trials, duration = args.trials, args.duration
    hold = min(SETTLED_HOLD_S, duration / 3.0)
    jobs = make_trials(trials, duration, args.seed, hold, args.world)
    print(f"{NAME}: {len(jobs)} trials of {duration:.0f} s on {args.workers} workers", flush=True)
    table = {"by": ["count", "model"], "metrics": [*PATH_KEYS, "settling_time_s"]}
    results = run_trials(NAME, jobs, args, report=table)
    summary = summarise(results)
    args.out.mkdir(parents=True, exist_ok=True)
    png = args.out / f"{NAME}.png"
    plot(results, summary, png, trials)
    settings = {
        "trials_per_configuration": trials,
        "trial_length_s": duration,
        "log_period_s": LOG_PERIOD_S,
        "seed": args.seed,
        "position_cube_half_width_m": POSITION_HALF_WIDTH_M,
        "orientation": "uniform on SO(3) (scipy Rotation.random)",
        "trajectory": "pure setpoint at the origin frame (regulate, duration_s = 0)",
        "policy": "wrench (Eq. 17), nominal mass matrix = true sphere's",
        "pd_gains": {"Kp": 0.01, "Kd": 0.2},
        "source_distance_m": 0.10,
        "object": "copper sphere r = 0.02 m, known (estimator off)",
        "world": args.world,
        **world_settings(jobs[0]),
        "sensing": "10 um, 0.1 mrad, no dropouts, 10 Hz",
        "tracker_window_s": TRACKER_WINDOW_S,
        "settling_fraction": metrics.SETTLING_FRACTION,
        "settled_hold_s": hold,
        "torque_weight": TORQUE_WEIGHT,
    }
    payload = {
        "name": NAME,
        "settings": settings,
        "summary": summary,
        "trials": results,
    }
    write_json(args.out / f"{NAME}.json", payload, indent=1)
    report(summary)
    print(f"wrote {png}")
    return png


if __name__ == "__main__":
    main()
