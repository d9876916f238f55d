"""§5.8 in simulation: slow down, and initialise well (Figs. 18-21).

The paper's remedies for its worst §5.7 results:

* The objects that saturated or failed most (the paper: the copper scrap and the aluminium
  structure) get the modified square: the approach from the centre, where the object is farthest
  from the sources, is skipped (the task starts at the first corner) and every segment's time is
  doubled (``trajectory: {skip_approach: true, time_scale: 2}``: 2 x 2040 s = 4080 s).  Same weak
  initialisation as §5.7 (r = 0.01 m, copper sigma and density), so only the trajectory changes.
* The aluminium box gets a strong initialisation: the median (r, sigma) estimated during an earlier
  trial (the §5.7 trial with seed 0, from ``fig14_nonspherical.json``), on the block U (Fig. 20,
  72 min, 0.05 m letter half-width) in the middle of the workspace.  As a control we also run the
  block U from the weak initialisation, which the paper did not, to separate the initialisation's
  effect from the trajectory's.

Errors (Fig. 21) are compared with the original §5.7 runs of the same objects and seeds, read from
``fig14_nonspherical.json`` (``--original``; by default as many seeds as it holds); ``--quick`` runs
short originals itself.  Which objects get the slower square: the paper's two (the copper scrap,
Fig. 18, and the aluminium structure, Fig. 19), the copper cuboid (the object the slower square
helped most on the earlier fea world), and the ``--count`` (default 2) §5.7 library objects other
than the box ranked worst by wall hits, then by saturation fraction; ``--objects`` replaces the
first three.

Figures: ``fig21_slower.png`` (Fig. 21: original vs new errors per trial), ``fig21_slower_paths.png``
(the new trials' paths, Figs. 18-20).  JSON: every trial's numbers, the selection and the settings.

Usage: ``python -m analysis.paper.fig21_slower [--quick] [--seeds N] [--original PATH] [--objects A B]
[--count K] [--workers W] [--out DIR]``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from analysis.common import figures
from analysis.common.results import committed_path, write_json
from analysis.common.runner import experiment_parser
from analysis.paper import fig14_nonspherical as fig14
from eddy_drake.physics import object_library

NAME = "fig21_slower"
SLOW_TRAJECTORY = {"skip_approach": True, "time_scale": 2.0}
SQUARE_DURATION_S = 2400.0
APPROACH_SHARE = 0.15  # scenario_build's square timing: 360 s of 2400 s
BLOCK_U = {"_tag": "!BlockU", "scale": 0.05, "duration_s": 4320.0}  # a trajectory variant
STRONG_OBJECT = "aluminum_box"
#: Always slowed: the paper's §5.8 objects (Figs. 18, 19) and the cuboid (see the docstring).
FIXED_OBJECTS = ("copper_scrap", "aluminum_structure", "copper_cuboid")


def slow_duration(square_duration_s: float = SQUARE_DURATION_S) -> float:
    """The modified square's length: (1 - approach share) x duration x time_scale."""
    return (1.0 - APPROACH_SHARE) * square_duration_s * SLOW_TRAJECTORY["time_scale"]


def select_objects(original: dict, count: int, fixed=()) -> list[str]:
    """``fixed`` (those the original holds), then the ``count`` other library objects (not the
    box) with the most wall hits, then the highest saturation."""
    chosen = [name for name in fixed if name in original["objects"]]
    candidates = []
    for name, summary in original["objects"].items():
        if name in ("copper_sphere", STRONG_OBJECT, *chosen):
            continue
        if summary["saturation_fraction"] is None:
            continue
        candidates.append((summary["failures"], summary["saturation_fraction"]["mean"], name))
    candidates.sort(reverse=True)
    return chosen + [name for _, _, name in candidates[:count]]


def original_seeds(original: dict) -> int:
    """How many seeds the original run holds (its settings, else its trials)."""
    seeds = original.get("settings", {}).get("seeds")
    return int(seeds) if seeds else 1 + max(t["seed"] for t in original["trials"])


def median_parameters(original: dict, name: str, seed: int = 0) -> dict:
    for trial in original["trials"]:
        if trial["object"] == name and trial["seed"] == seed:
            return trial["median_parameters"]
    raise ValueError(f"original: no trial of {name!r} with seed {seed}")


def strong_estimator(parameters: dict) -> dict:
    estimator = dict(fig14.PAPER_INITIALISATION)
    # Inside the estimator's box (validation), which is where the estimates live anyway.
    estimator["initial_radius"] = float(np.clip(parameters["radius"], 0.001, 0.1))
    estimator["initial_conductivity"] = float(np.clip(parameters["conductivity"], 2e6, 8e7))
    return estimator


def jobs_for(objects, seeds, strong_parameters, durations) -> list[dict]:
    jobs = []
    for name in objects:
        for seed in range(seeds):
            overrides = fig14.trial_overrides(name, seed, durations["slow"])
            overrides = fig14.merged(overrides, {"trajectory": SLOW_TRAJECTORY})
            jobs.append({"object": name, "seed": seed, "group": "slow", "overrides": overrides})
    block_u = dict(BLOCK_U, duration_s=durations["block_u"])
    for group, estimator in (
        ("block_u_strong", strong_estimator(strong_parameters)),
        ("block_u_weak", fig14.PAPER_INITIALISATION),
    ):
        for seed in range(seeds):
            overrides = fig14.trial_overrides(STRONG_OBJECT, seed, durations["block_u"], estimator)
            overrides.pop("trajectory", None)  # the box's shrunk square does not apply
            overrides = fig14.merged(overrides, {"trajectory": block_u})
            jobs.append(
                {"object": STRONG_OBJECT, "seed": seed, "group": group, "overrides": overrides}
            )
    return jobs


def _stats(trials, key, scale):
    values = np.array([t[key] for t in trials], dtype=float) * scale
    return {"mean": float(values.mean()), "min": float(values.min()), "max": float(values.max())}


def comparison(original_trials, new_trials) -> dict:
    def block(trials):
        if not trials:
            return None
        return {
            "trials": len(trials),
            "failures": int(sum(not t["completed"] for t in trials)),
            "position_error_mm": _stats(trials, "mean_position_error_m", 1e3),
            "orientation_error_deg": _stats(trials, "mean_orientation_error_rad", np.degrees(1)),
            "saturation_fraction": _stats(trials, "saturation_fraction", 1.0),
        }

    return {"original": block(original_trials), "new": block(new_trials)}


CASE_LABELS = {
    "slow": "slower square, no approach",
    "block_u_strong": "block U, strong init",
    "block_u_weak": "block U, weak init (control)",
}


def plot_comparison(cases: list[tuple[str, list, list]], path: Path) -> None:
    """Fig. 21: per case, the original §5.7 trials next to the new ones (points, range bars)."""
    fig, axes = figures.plt.subplots(1, 2, figsize=(12, 4.8))

    def draw(ax, key, scale):
        for i, (_, original, new) in enumerate(cases):
            for offset, trials, colour in ((-0.15, original, "0.5"), (0.15, new, "tab:blue")):
                figures.trials_range(ax, i + offset, trials, key, scale, colour, zorder=3)

    figures.error_panels(axes, [c[0] for c in cases], draw, rotation=20, fontsize=8)
    handles = [
        figures.point_handle("0.5", "original (§5.7 square)"),
        figures.point_handle("tab:blue", "new (§5.8)"),
        figures.point_handle("tab:red", "hit a wall"),
    ]
    axes[0].legend(handles=handles, fontsize=8)
    fig.suptitle("Fig. 21 (sim): tracking error, original §5.7 runs vs the §5.8 remedies")
    figures.save_figure(fig, path, dpi=110)


def plot_paths(new_results: list[dict], path: Path) -> None:
    """Figs. 18-20: the new trials' paths, one panel per (group, object)."""
    panels: dict[tuple[str, str], list[dict]] = {}
    for r in new_results:
        panels.setdefault((r["group"], r["object"]), []).append(r)
    fig, axes = figures.plt.subplots(
        1, len(panels), figsize=(4.3 * len(panels), 4.6), squeeze=False
    )
    for ax, ((group, name), trials) in zip(axes.flat, panels.items(), strict=True):
        scenario = fig14.load(fig14.object_overrides(name))
        sources = fig14._draw_tank(ax, scenario)
        ax.scatter(sources[:, 0], sources[:, 1], marker="s", s=60, c="tab:orange", edgecolors="k")
        first = trials[0]["path"]
        ax.plot(first["desired_x"], first["desired_y"], "k--", lw=1.0, label="desired")
        for k, trial in enumerate(trials):
            p = trial["path"]
            colour = ("tab:blue", "tab:cyan", "navy")[k % 3]
            ax.plot(p["x"], p["y"], color=colour, lw=1.1, label=f"seed {trial['seed']}")
            if not trial["completed"]:
                ax.plot(p["x"][-1], p["y"][-1], "rx", ms=10, mew=2)
        ax.set_title(f"{fig14.LABELS.get(name, name)}\n{CASE_LABELS[group]}", fontsize=10)
        figures.tank_axes(ax)
        ax.legend(fontsize=7, loc="center")
    figures.save_figure(fig, path, dpi=110)


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, "1 object, 1 seed, 120 s each")
    parser.add_argument(
        "--seeds", type=int, default=None, help="trials per case (default: the original's seeds)"
    )
    parser.add_argument("--original", type=Path, default=committed_path(f"{fig14.NAME}.json"))
    parser.add_argument(
        "--objects",
        nargs="+",
        default=list(FIXED_OBJECTS),
        help="objects always slowed (default: scrap, structure, cuboid)",
    )
    parser.add_argument(
        "--count", type=int, default=2, help="worst-ranked objects slowed besides --objects"
    )
    parser.add_argument("--duration", type=float, default=120.0, help="--quick: s per trial")
    args = parser.parse_args(argv)

    if args.quick:
        seeds = args.seeds or 1
        # Short originals of our own, so that the comparison is like for like in duration.
        durations = dict.fromkeys(("original", "slow", "block_u"), args.duration)
        objects = ["copper_scrap"]
        print(f"{NAME} --quick: short originals first", flush=True)
        original_jobs = [
            {
                "object": name,
                "seed": seed,
                "group": "adaptive",
                "overrides": fig14.trial_overrides(name, seed, durations["original"]),
            }
            for name in objects + [STRONG_OBJECT]
            for seed in range(seeds)
        ]
        original_trials = fig14.run_all(original_jobs, args, name=f"{NAME}_originals")
        original = {
            "objects": {
                name: fig14.object_summary([t for t in original_trials if t["object"] == name])
                for name in objects + [STRONG_OBJECT]
            },
            "trials": original_trials,
        }
        source = "quick originals (this run)"
    else:
        durations = {"original": SQUARE_DURATION_S, "slow": slow_duration(), "block_u": 4320.0}
        original = json.loads(args.original.read_text())
        seeds = args.seeds or original_seeds(original)
        objects = select_objects(original, args.count, args.objects)
        source = str(args.original)
    strong = median_parameters(original, STRONG_OBJECT, 0)
    print(f"{NAME}: slower square for {objects}; box strong init {strong}", flush=True)

    jobs = jobs_for(objects, seeds, strong, durations)
    print(f"{NAME}: {len(jobs)} trials on {args.workers} workers", flush=True)
    results = fig14.run_all(jobs, args, name=NAME)

    def originals(name):
        return [t for t in original["trials"] if t["object"] == name and t["seed"] < seeds]

    cases = []
    report_cases = {}
    for name in objects:
        new = [r for r in results if r["group"] == "slow" and r["object"] == name]
        label = f"{fig14.LABELS[name]}: {CASE_LABELS['slow']}"
        cases.append((label, originals(name), new))
        report_cases[f"slow/{name}"] = comparison(originals(name), new)
    for group in ("block_u_strong", "block_u_weak"):
        new = [r for r in results if r["group"] == group]
        label = f"{fig14.LABELS[STRONG_OBJECT]}: {CASE_LABELS[group]}"
        cases.append((label, originals(STRONG_OBJECT), new))
        report_cases[f"{group}/{STRONG_OBJECT}"] = comparison(originals(STRONG_OBJECT), new)

    args.out.mkdir(parents=True, exist_ok=True)
    plot_comparison(cases, args.out / f"{NAME}.png")
    plot_paths(results, args.out / f"{NAME}_paths.png")
    report = {
        "description": "§5.8 in simulation: slower square without the approach for the objects "
        "that saturated or failed most; strong initialisation (median of an earlier trial) for the "
        "box on the block U; errors against the original §5.7 runs (Fig. 21)",
        "settings": {
            "original_source": source,
            "selected_objects": objects,
            "seeds": seeds,
            "durations_s": durations,
            "slow_trajectory": SLOW_TRAJECTORY,
            "block_u": BLOCK_U,
            "strong_initialisation": strong_estimator(strong),
            "weak_initialisation": fig14.PAPER_INITIALISATION,
            "approximations": object_library.APPROXIMATIONS,
            "quick": args.quick,
        },
        "cases": report_cases,
        "trials": results,
    }
    write_json(args.out / f"{NAME}.json", report)
    for key, case in report_cases.items():
        parts = []
        for which in ("original", "new"):
            block = case[which]
            if block is None:
                continue
            parts.append(
                f"{which} {block['position_error_mm']['mean']:.1f} mm / "
                f"{block['orientation_error_deg']['mean']:.1f} deg, "
                f"fail {block['failures']}/{block['trials']}, "
                f"sat {100 * block['saturation_fraction']['mean']:.0f} %"
            )
        print(f"{key:>34}: " + " | ".join(parts))
    return report


if __name__ == "__main__":
    main()
