"""§5.7 in simulation: adaptive control of nonspherical objects (Figs. 14, 15 and 17).

Three trials (simulation seeds: sensor noise and dropouts) per object of the adaptive
inverse-dynamics controller with the prior (Eq. 18 + Eqs. 20, 23, 25) along the square task,
initialised as the paper: r = 0.01 m, copper's conductivity 5.8e7 S/m and density 8940 kg/m^3.
The world is ``truth_model: exact``: every object's real shape (``eddy_drake.physics.shapes``) by its FEM
response (``eddy_drake.physics.fem``, shipped), including the paper's two boxes with 12 g and 40 g iron
inserts (Fig. 14(g, h)); the bodies' mass matrices are those of ``eddy_drake.physics.object_library``
(the iron boxes': ``object_library.library_mass_matrix_diagonal``).  The copper sphere (r = 0.02 m, the same adaptive controller) is the
baseline, as in the paper's comparison with Fig. 10.

The thin-walled box floats without the raft and is larger than it, so (as the paper did) its square
is shrunk, from a 0.05 m to a 0.035 m half-size, and its wall clearance is its half-diagonal.

Per trial: mean absolute position and orientation error (trapezoidal time average up to the end
or the wall hit, Fig. 15), the same after the first 600 s (the "initial learning period"), failures
(wall hits), the saturation fraction (share of control periods at m = m_max; the paper's 95 % for
the scrap and 75 % for the frame), how often each source is used and how often it is one of the
two nearest (Fig. 17), and the median and final parameter estimates (§5.8 reuses the median as a
"strong initialisation").  The static actuation authority of every object, calibrated and as plain
lattices, is in the JSON too (``object_library.wrench_scale`` per kg, relative to the sphere).

Figures: ``fig14_nonspherical.png`` (paths, Fig. 14), ``fig14_nonspherical_errors.png`` (Fig. 15),
``fig14_nonspherical_sources.png`` (Fig. 17: one aluminium-cylinder path coloured by the active
source).

Usage: ``python -m analysis.paper.fig14_nonspherical [--quick] [--seeds N] [--objects A B]
[--duration S] [--workers W] [--out DIR]``.  Full mode: 9 objects x 3 seeds x 2400 s (on 2
cores), plus one trial of each plain (uncalibrated) lattice.
"""

from __future__ import annotations

import gc
import json
from pathlib import Path

import numpy as np

from analysis.common.figures import (
    draw_tank,
    error_panels,
    plt,
    point_handle,
    save_figure,
    tank_axes,
    trials_range,
)
from analysis.common.results import write_json
from analysis.common.runner import closed_loop, experiment_parser, scenario_trials, summary_record
from eddy_drake.common import rotations
from eddy_drake.common.layouts import COMMAND_DIPOLE, COMMAND_SOURCE, COMMAND_VALID
from eddy_drake.physics import object_library
from eddy_drake.physics.objects import RAFT_MASS_MATRIX_DIAGONAL, single_sphere
from eddy_drake.runs import metrics

NAME = "fig14_nonspherical"
BASE_SCENARIO = "square_copper_tank"
LEARNING_PERIOD_S = 600.0  # "nearly as good after an initial learning period" (§5.7)
PATH_STEP_S = 5.0  # resolution of the paths stored in the JSON

#: The paper's initialisation (§5.5, §5.7): r = 0.01 m, copper's sigma and density, with the prior.
PAPER_INITIALISATION = {
    "enabled": True,
    "initial_radius": 0.01,
    "initial_conductivity": 5.8e7,
    "density": 8940.0,
    "use_prior": True,
}
BOX_HALF_SIZE = 0.035  # (choice) the shrunk square for the box: 0.7 x 0.05 m
BOX_CLEARANCE = 0.057  # (choice) the 80 mm box's half-diagonal

#: The paper's objects: its iron boxes as the library computed them first, the insert magnetised
#: but not conducting (their conducting twins: analysis.beyond.iron_conducting).
OBJECTS = (
    ("copper_sphere",)
    + object_library.LIBRARY_NAMES
    + tuple(
        name
        for name in object_library.IRON_INSERT_NAMES
        if not name.endswith(object_library.CONDUCTING_IRON_SUFFIX)
    )
)
TRUTH = "exact"  # the world of every object here: analytic sphere, FEM objects
LABELS = {
    "copper_sphere": "Cu sphere (baseline)",
    "copper_cuboid": "Cu cuboid",
    "aluminum_cylinder": "Al cylinder",
    "copper_scrap": "Cu scrap",
    "aluminum_structure": "Al structure",
    "aluminum_extrusions": "Al extrusions",
    "aluminum_box": "Al box (no iron)",
    "aluminum_box_iron_12g": "Al box + 12 g iron",
    "aluminum_box_iron_40g": "Al box + 40 g iron",
}


def object_overrides(name: str) -> dict:
    """The scenario blocks that put object ``name`` on the square task (without the estimator)."""
    # One truth for every object of the comparison (the plain lattices: their isolated spheres).
    if name == "copper_sphere":
        return {
            "object": {
                "shape": {"_tag": "!Sphere", "material": "copper", "radius": 0.02},
                "truth_model": TRUTH,
            }
        }
    base = name.removesuffix(object_library.UNCALIBRATED_SUFFIX)
    blocks = {"object": {"shape": {"_tag": "!Library", "name": name}, "truth_model": TRUTH}}
    if base.startswith("aluminum_box"):
        blocks["object"]["in_raft"] = False
        blocks["tank"] = {"object_clearance": BOX_CLEARANCE}
        blocks["trajectory"] = {"half_size": BOX_HALF_SIZE}
    return blocks


def square_task_settings(
    base: str, duration_s: float, seed: int, variants: tuple[str, dict], objects, quick: bool
) -> dict:
    """The ``settings`` block of a script's JSON that runs objects on this square task under
    several variants (``variants``: its key in the JSON and {name: overrides})."""
    key, blocks = variants
    return {
        "base_scenario": base,
        "duration_s": duration_s,
        "seed": seed,
        key: blocks,
        "objects": {name: object_overrides(name) for name in objects},
        "quick": quick,
    }


def merged(*blocks: dict) -> dict:
    """Scenario override blocks merged one level deep (later blocks win)."""
    result: dict = {}
    for block in blocks:
        for key, value in block.items():
            if isinstance(value, dict):
                result.setdefault(key, {}).update(value)
            else:
                result[key] = value
    return result


def load(overrides: dict):
    """The base scenario with ``overrides`` (JSON is YAML flow style; a ``"_tag"`` key picks a
    variant, as Drake's ``yaml_load`` reports a YAML tag)."""
    from eddy_drake.scenario.loading import load_scenario

    return load_scenario(BASE_SCENARIO, scenario_text=json.dumps(overrides))


def trial_overrides(name: str, seed: int, duration_s: float, estimator=None) -> dict:
    return merged(
        object_overrides(name),
        {"estimator": dict(estimator or PAPER_INITIALISATION)},
        {"simulation": {"seed": int(seed), "duration_s": float(duration_s)}},
    )


def nearest_two_fraction(positions, sources, used) -> float:
    """Share of samples whose active source is one of the two nearest to the object (Fig. 17)."""
    if len(used) == 0:
        return float("nan")
    distance = np.linalg.norm(positions[:, None, :2] - sources[None, :, :2], axis=-1)
    nearest = np.argsort(distance, axis=1)[:, :2]
    return float(np.mean(np.any(nearest == used[:, None], axis=1)))


def _share(mask) -> float:
    """Share of True in ``mask``; 0 for none (a trial shorter than the estimator's start)."""
    return float(np.mean(mask)) if np.size(mask) else 0.0


def trial_record(scenario, run, logs) -> dict:
    """The numbers of one trial (summary, errors, sources, parameters, a decimated path)."""
    from eddy_drake.runs.summary import summarize
    from eddy_drake.scenario import build as scenario_build

    summary = summarize(scenario, run, logs)
    t = logs["time"]
    true = logs["true_state"]
    desired = logs["desired_state"]
    command = logs["command"]
    parameters = logs["object_parameters"]
    position_error = metrics.position_error(true[:, 0:3], desired[:, 0:3])
    orientation_error = metrics.orientation_error_angle(true[:, 3:7], desired[:, 3:7])
    late = t >= LEARNING_PERIOD_S
    valid = command[:, COMMAND_VALID] > 0.5
    sources = scenario_build.source_layout(scenario).positions
    used = command[valid, COMMAND_SOURCE].astype(int)
    adapting = t >= scenario.estimator.start_time_s
    median = np.median(parameters[adapting], axis=0) if adapting.any() else parameters[-1]
    step = max(1, int(round(PATH_STEP_S / max(scenario.simulation.log_period_s, 1e-9))))
    yaw = rotations.yaw_from_quaternion(true[:, 3:7])
    return {
        **summary_record(summary),
        "mean_position_error_after_learning_m": (
            float(np.mean(position_error[late])) if late.any() else None
        ),
        "mean_orientation_error_after_learning_rad": (
            float(np.mean(orientation_error[late])) if late.any() else None
        ),
        "saturation_fraction": summary["saturation_fraction"],
        "source_use_fraction": summary["source_use_fraction"],
        "nearest_two_sources_fraction": nearest_two_fraction(true[valid, 0:3], sources, used),
        "median_parameters": {"radius": float(median[0]), "conductivity": float(median[1])},
        # The §5.4 degenerate corner: at the lower bounds the model predicts (almost) no wrench.
        "radius_at_lower_bound_fraction": _share(parameters[adapting, 0] <= 1.1e-3),
        "conductivity_at_lower_bound_fraction": _share(parameters[adapting, 1] <= 2.05e6),
        "time_of_max_position_error_s": float(t[int(np.argmax(position_error))]),
        "final_parameters": summary["final_parameters"],
        "wall_time_s": summary["wall_time_s"],
        "path": {  # decimated and rounded (sub-micrometre, 1e-4 rad): the numbers behind the plots
            "time": t[::step].round(3).tolist(),
            "x": true[::step, 0].round(7).tolist(),
            "y": true[::step, 1].round(7).tolist(),
            "yaw": yaw[::step].round(4).tolist(),
            "desired_x": desired[::step, 0].round(7).tolist(),
            "desired_y": desired[::step, 1].round(7).tolist(),
            "source": np.where(valid, command[:, COMMAND_SOURCE], -1)[::step].astype(int).tolist(),
            "dipole": np.where(valid, command[:, COMMAND_DIPOLE], 0.0)[::step].round(3).tolist(),
            "radius": parameters[::step, 0].round(7).tolist(),
            "conductivity": parameters[::step, 1].round(-2).tolist(),
        },
    }


def run_trial(scenario) -> dict:
    """One trial (the sweep runner's trial function; runs in a worker process)."""
    run, logs = closed_loop(scenario)
    record = trial_record(scenario, run, logs)
    record["timing"] = {"wall_time_s": record.pop("wall_time_s")}  # kept beside the result
    del run, logs
    gc.collect()
    return record


def run_all(jobs: list[dict], args, name: str = NAME) -> list[dict]:
    """Runs (or reuses) the jobs' trials through the sweep runner (results under ``name``)."""
    results = scenario_trials(
        name, __name__, jobs, args, BASE_SCENARIO, ("object", "seed", "group")
    )
    for r in results:
        print(
            f"  {r['group']}: {r['object']} seed {r['seed']}: "
            f"{1e3 * r['mean_position_error_m']:.1f} mm, "
            f"sat {100 * r['saturation_fraction']:.0f} %, {'ok' if r['completed'] else 'WALL'}"
        )
    return results


def authority_table() -> dict:
    """Static actuation authority at the workspace centre, relative to the copper sphere.

    ``wrench_scale`` (sqrt(F_rms T_rms), object_library) and the same per kg of the body in the
    tank (raft included where it is used): what the controller can do with each object at best.
    """
    reference = single_sphere("copper", 0.02)
    ref_mass = reference.mass_matrix_diagonal[0] + RAFT_MASS_MATRIX_DIAGONAL[0]

    def scale(body):
        return object_library.wrench_scale(
            body.offsets, [s.radius for s in body.spheres], [s.conductivity for s in body.spheres]
        )

    ref_scale = scale(reference)
    table = {}
    for name in object_library.LIBRARY_NAMES:
        raft = 0.0 if name == "aluminum_box" else RAFT_MASS_MATRIX_DIAGONAL[0]
        row = {}
        for calibrated in (True, False):
            body = object_library.library_object(name, calibrated=calibrated)
            mass = body.mass_matrix_diagonal[0] + raft
            ratio = scale(body) / ref_scale
            row["calibrated" if calibrated else "plain_lattice"] = {
                "wrench_scale_ratio": ratio,
                "per_kg_ratio": ratio * ref_mass / mass,
            }
        body = object_library.library_object(name)
        row["spheres"] = len(body.spheres)
        row["mass_kg"] = float(body.mass_matrix_diagonal[0])
        row["conductivity_of_first_sphere_S_per_m"] = float(body.spheres[0].conductivity)
        table[name] = row
    return table


def _per_object(results, group):
    grouped: dict[str, list[dict]] = {}
    for r in results:
        if r["group"] == group:
            grouped.setdefault(r["object"], []).append(r)
    return grouped


def object_summary(trials: list[dict]) -> dict:
    def stats(key, scale=1.0):
        values = np.array([t[key] for t in trials if t[key] is not None], dtype=float) * scale
        if values.size == 0:
            return None
        return {
            "mean": float(values.mean()),
            "min": float(values.min()),
            "max": float(values.max()),
        }

    return {
        "trials": len(trials),
        "failures": int(sum(not t["completed"] for t in trials)),
        "mean_position_error_mm": stats("mean_position_error_m", 1e3),
        "mean_orientation_error_deg": stats("mean_orientation_error_rad", np.degrees(1.0)),
        "after_learning_position_error_mm": stats("mean_position_error_after_learning_m", 1e3),
        "after_learning_orientation_error_deg": stats(
            "mean_orientation_error_after_learning_rad", np.degrees(1.0)
        ),
        "saturation_fraction": stats("saturation_fraction"),
        "nearest_two_sources_fraction": stats("nearest_two_sources_fraction"),
        "radius_at_lower_bound_fraction": stats("radius_at_lower_bound_fraction"),
    }


def _draw_tank(ax, scenario):
    from eddy_drake.scenario import build as scenario_build

    draw_tank(ax, scenario.tank, lw=1.5)
    positions = scenario_build.source_layout(scenario).positions
    return positions


SOURCE_COLOURS = ("tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:gray")


def plot_paths(grouped: dict, objects, path: Path) -> None:
    """Fig. 14: the trials' paths per object over the desired square."""
    columns = 4
    rows = int(np.ceil(len(objects) / columns))
    fig, axes = plt.subplots(rows, columns, figsize=(4.0 * columns, 4.1 * rows), squeeze=False)
    for ax in axes.flat[len(objects) :]:
        ax.axis("off")
    for ax, name in zip(axes.flat, objects, strict=False):
        trials = grouped.get(name, [])
        scenario = load(object_overrides(name))
        sources = _draw_tank(ax, scenario)
        ax.scatter(sources[:, 0], sources[:, 1], marker="s", s=60, c="tab:orange", edgecolors="k")
        if trials:
            p = trials[0]["path"]
            ax.plot(p["desired_x"], p["desired_y"], "k--", lw=1.0, label="desired")
        shades = ("tab:blue", "tab:cyan", "navy")
        for k, trial in enumerate(trials):
            p = trial["path"]
            ax.plot(p["x"], p["y"], color=shades[k % 3], lw=1.1, label=f"seed {trial['seed']}")
            if not trial["completed"]:
                ax.plot(p["x"][-1], p["y"][-1], "rx", ms=10, mew=2)
        failures = sum(not t["completed"] for t in trials)
        ax.set_title(f"{LABELS.get(name, name)}\n{failures}/{len(trials)} hit a wall", fontsize=10)
        tank_axes(ax)
    handles = [
        plt.Line2D([], [], color="k", ls="--", label="desired"),
        *(
            plt.Line2D([], [], color=c, label=f"trial (seed {k})")
            for k, c in enumerate(("tab:blue", "tab:cyan", "navy"))
        ),
        plt.Line2D([], [], color="r", marker="x", ls="", mew=2, label="wall hit"),
        plt.Line2D([], [], color="tab:orange", marker="s", ls="", mec="k", label="field source"),
        plt.Line2D([], [], color="tab:red", ls=":", label="wall limit of the centre"),
    ]
    fig.legend(handles=handles, loc="lower right", fontsize=10, bbox_to_anchor=(0.97, 0.12))
    fig.suptitle(
        "Fig. 14 (sim): adaptive inverse dynamics with the prior, square task, init r = 0.01 m, "
        "copper sigma and density",
        fontsize=11,
    )
    save_figure(fig, path, dpi=110)


def plot_errors(grouped: dict, objects, path: Path, extra: dict | None = None) -> None:
    """Fig. 15: mean absolute position and orientation error per trial, bars = range."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))

    def draw(ax, key, scale):
        for i, name in enumerate(objects):
            if not trials_range(ax, i, grouped.get(name, []), key, scale, bar="0.4").size:
                continue
            if extra and name in extra:
                value = extra[name][key] * scale
                ax.scatter([i + 0.2], [value], marker="D", c="tab:olive", s=30)

    error_panels(axes, [LABELS.get(n, n) for n in objects], draw, rotation=30)
    handles = [
        point_handle("tab:blue", "trial"),
        point_handle("tab:red", "trial, hit a wall"),
        plt.Line2D([], [], color="0.4", lw=2, label="range"),
    ]
    if extra:
        handles.append(
            plt.Line2D(
                [], [], marker="D", ls="", color="tab:olive", label="plain lattice (1 trial)"
            )
        )
    axes[0].legend(handles=handles, fontsize=8)
    fig.suptitle("Fig. 15 (sim): tracking error per trial (to the end or the wall hit)")
    save_figure(fig, path, dpi=110)


def plot_sources(trial: dict, name: str, path: Path) -> None:
    """Fig. 17: one trial's path coloured by the source active at each sample."""
    scenario = load(object_overrides(name))
    fig, ax = plt.subplots(figsize=(8.6, 6))
    sources = _draw_tank(ax, scenario)
    p = trial["path"]
    used = np.array(p["source"])
    x, y = np.array(p["x"]), np.array(p["y"])
    ax.plot(p["desired_x"], p["desired_y"], "k--", lw=0.8, label="desired")
    for k, position in enumerate(sources):
        colour = SOURCE_COLOURS[k % len(SOURCE_COLOURS)]
        share = 100 * trial["source_use_fraction"][k]
        ax.scatter(*position[:2], marker="s", s=140, color=colour, edgecolors="k", zorder=3)
        mask = used == k
        ax.scatter(x[mask], y[mask], s=9, color=colour, label=f"source {k} active ({share:.0f} %)")
    ax.scatter(x[used < 0], y[used < 0], s=9, color="k", label="field off")
    tank_axes(ax)
    ax.set_title(
        f"Fig. 17 (sim): {LABELS.get(name, name)}, seed {trial['seed']}: active source\n"
        f"one of the two nearest {100 * trial['nearest_two_sources_fraction']:.0f} % of the time",
        fontsize=10,
    )
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    save_figure(fig, path, dpi=110)


def plot_all(results: list[dict], objects, plain_results: dict, out: Path) -> None:
    """The three figures from the trials (``results``: the adaptive ones, or all)."""
    grouped = _per_object(results, "adaptive")
    out.mkdir(parents=True, exist_ok=True)
    plot_paths(grouped, objects, out / f"{NAME}.png")
    plot_errors(grouped, objects, out / f"{NAME}_errors.png", plain_results or None)
    cylinder = grouped.get("aluminum_cylinder") or grouped[objects[0]]
    plot_sources(cylinder[0], cylinder[0]["object"], out / f"{NAME}_sources.png")


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, "2 objects, 1 seed, 120 s")
    parser.add_argument("--seeds", type=int, default=None, help="trials per object (default 3)")
    parser.add_argument("--objects", nargs="+", default=None, choices=OBJECTS)
    parser.add_argument("--duration", type=float, default=None, help="s per trial (2400)")
    parser.add_argument("--no-plain", action="store_true", help="skip the plain-lattice trials")
    parser.add_argument("--replot", type=Path, default=None, help="redraw from this JSON only")
    args = parser.parse_args(argv)
    if args.replot is not None:
        report = json.loads(args.replot.read_text())
        plot_all(report["trials"], list(report["objects"]), report["plain_lattice"], args.out)
        return report
    quick = args.quick
    objects = args.objects or (["copper_cuboid", "aluminum_box"] if quick else list(OBJECTS))
    seeds = args.seeds or (1 if quick else 3)
    duration = args.duration or (120.0 if quick else 2400.0)
    plain = not (quick or args.no_plain)

    jobs = [
        {
            "object": name,
            "seed": seed,
            "group": "adaptive",
            "overrides": trial_overrides(name, seed, duration),
        }
        for name in objects
        for seed in range(seeds)
    ]
    if plain:
        jobs += [
            {
                "object": name,
                "seed": 0,
                "group": "plain_lattice",
                "overrides": trial_overrides(
                    name + object_library.UNCALIBRATED_SUFFIX, 0, duration
                ),
            }
            for name in objects
            if name not in ("copper_sphere", "copper_scrap")
            and name not in object_library.IRON_INSERT_NAMES
        ]
    print(f"{NAME}: {len(jobs)} trials of {duration:.0f} s on {args.workers} workers", flush=True)
    results = run_all(jobs, args)
    grouped = _per_object(results, "adaptive")
    plain_results = {r["object"]: r for r in results if r["group"] == "plain_lattice"}
    plot_all(results, objects, plain_results, args.out)

    report = {
        "description": "§5.7 in simulation: adaptive inverse dynamics with the prior on "
        "nonspherical objects along the square (Figs. 14, 15, 17)",
        "settings": {
            "base_scenario": BASE_SCENARIO,
            "duration_s": duration,
            "seeds": seeds,
            "estimator": PAPER_INITIALISATION,
            "overrides": {name: object_overrides(name) for name in objects},
            "learning_period_s": LEARNING_PERIOD_S,
            "approximations": object_library.APPROXIMATIONS,
            "world": "truth_model exact: the FEM response of each object's real shape "
            "(eddy_drake.physics.object_library.library_shape); iron inserts mu_r 200, non-conducting",
            "quick": quick,
        },
        "authority_relative_to_copper_sphere": authority_table(),
        "objects": {name: object_summary(grouped.get(name, [])) for name in objects},
        "plain_lattice": {
            name: {k: v for k, v in r.items() if k != "path"} for name, r in plain_results.items()
        },
        "trials": [r for r in results if r["group"] == "adaptive"],
    }
    write_json(args.out / f"{NAME}.json", report)
    for name in objects:
        s = report["objects"][name]
        if s["mean_position_error_mm"] is None:
            continue
        print(
            f"{LABELS[name]:>22}: position {s['mean_position_error_mm']['mean']:6.1f} mm "
            f"[{s['mean_position_error_mm']['min']:.1f}, {s['mean_position_error_mm']['max']:.1f}]"
            f", orientation {s['mean_orientation_error_deg']['mean']:5.1f} deg, failures "
            f"{s['failures']}/{s['trials']}, saturation {100 * s['saturation_fraction']['mean']:.0f} %"
        )
    return report


if __name__ == "__main__":
    main()
