"""Every library object under every model of the object, on the FEM world (§6, beyond the sphere).

The paper's §5.7 runs one model of the object, the equivalent sphere, for every object.  Here each
library object of ``fig14_nonspherical`` (the copper sphere as the baseline, the six library
objects and the two boxes with iron inserts) runs on ``fig14``'s square task in its FEM world under
each model the controller can hold:

* ``sphere``: the paper's adaptive controller (``fig14``'s start r = 0.01 m, copper's sigma);
* ``seeded``: the same from the shape-seeded start (``estimator.seed: shape``, §6);
* ``tensor``: the identified anisotropic response (``estimator.model: tensor``, the unknown
  object: its prior is the configured sphere's isotropic tensor);
* ``tensor_seeded``: the same from the shape-seeded tensor (``estimator.seed: shape``);
* ``response``: the object's own FEM response (``controller.object_model: response``, the upper
  bound of what modelling buys);

each one source at a time and superposed (``controller.actuation: superposition``), over three
simulation seeds (sensor noise and dropouts) of 2400 s, as ``fig14``.  The model blocks are those
of ``known_shape`` and ``shape_seed``; the trial function is ``known_shape.run_trial``, so a trial
that one of those scripts ran with the same scenario and seed in the same ``--out`` is reused.

The full grid is long: its trials are ordered so that the comparison the goals need comes
first (every seed of the objects the sphere model fails on and of the baseline, seed by seed, then
the compact objects), the sweep is resumable (rerun to continue), and ``--partial``
summarises whatever is finished without simulating.  Goals (the JSON's ``goals``): every object
completes without a wall hit; the frame and the thin box track within 2x the copper sphere's error
(the paper: "about double"); the iron boxes complete.

Usage: ``python -m analysis.beyond.model_grid [--quick] [--duration S] [--seeds N] [--objects ...]
[--models ...] [--actuations ...] [--partial] [--out DIR] [--workers N]``; writes
``model_grid.json`` and ``model_grid.png``.
"""

from __future__ import annotations

import numpy as np

from analysis.beyond import known_shape, shape_seed
from analysis.common.figures import save_figure
from analysis.common.results import write_json
from analysis.common.runner import experiment_parser, print_table, scenario_trials, sweep_folder
from analysis.paper import fig14_nonspherical as fig14

NAME = "model_grid"
BASELINE = "copper_sphere"
#: The objects the sphere model fails on (``fig14``'s results), run first.
HARD_OBJECTS = (
    "aluminum_structure",
    "aluminum_box",
    "aluminum_box_iron_12g",
    "aluminum_box_iron_40g",
)
#: The goal's objects: tracked within ``GOAL_RATIO`` x the copper sphere's error.
RATIO_OBJECTS = ("aluminum_structure", "aluminum_box")
GOAL_RATIO = 2.0
OBJECTS = tuple(fig14.OBJECTS)
MODELS = ("sphere", "seeded", "tensor", "tensor_seeded", "response")
ACTUATIONS = ("one_at_a_time", "superposition")
DURATION_S = 2400.0
QUICK_DURATION_S = 60.0
SEEDS = 3
LABELS = ("object", "model", "actuation", "seed")


def available_models() -> tuple[str, ...]:
    """The models this code can run (the tensor's where ``known_shape`` has them)."""
    return tuple(m for m in MODELS if not m.startswith("tensor") or m in known_shape.MODELS)


def model_overrides(model: str, actuation: str) -> dict:
    """The controller and estimator blocks of one model and actuation (module docstring)."""
    if model == "sphere":
        blocks = known_shape.model_overrides("sphere")
    elif model == "seeded":
        blocks = shape_seed.start_overrides("seeded")
    else:
        blocks = known_shape.model_overrides(model)
    blocks = {key: dict(value) for key, value in blocks.items()}
    if actuation == "superposition":
        blocks.setdefault("controller", {})["actuation"] = "superposition"
    return blocks


def trial_order(objects, models, actuations, seeds) -> list[tuple[str, str, str, int]]:
    """(object, model, actuation, seed) in the order the goals need them (module docstring)."""

    def rank(key):
        name, model, actuation, seed = key
        group = 0 if name in HARD_OBJECTS else 1 if name == BASELINE else 2
        # The goals' objects (and the baseline) over every seed first, then the compact objects.
        return (
            group == 2,
            seed,
            actuation != "one_at_a_time",
            group,
            models.index(model),
            objects.index(name),
        )

    keys = [(o, m, a, s) for o in objects for m in models for a in actuations for s in seeds]
    # The baseline is the copper sphere under the paper's model: other models of it add nothing.
    keys = [k for k in keys if k[0] != BASELINE or k[1] == "sphere"]
    return sorted(keys, key=rank)


def jobs_for(objects, models, actuations, seeds, duration_s: float) -> list[dict]:
    return [
        {
            "object": name,
            "model": model,
            "actuation": actuation,
            "seed": seed,
            "overrides": fig14.merged(
                fig14.object_overrides(name),
                model_overrides(model, actuation),
                {"simulation": {"seed": int(seed), "duration_s": float(duration_s)}},
            ),
        }
        for name, model, actuation, seed in trial_order(objects, models, actuations, seeds)
    ]


def summarise(results: list[dict]) -> dict:
    """Per (object, model, actuation): the seeds' mean error, completions and saturation, and the
    goals against the copper sphere's mean error."""
    cells: dict[str, dict] = {}
    for r in results:
        key = f"{r['object']}|{r['model']}|{r['actuation']}"
        cells.setdefault(key, []).append(r)
    summary = {}
    for key, trials in sorted(cells.items()):
        name, model, actuation = key.split("|")
        errors = [t["mean_position_error_m"] for t in trials]
        summary[key] = {
            "object": name,
            "model": model,
            "actuation": actuation,
            "seeds": sorted(int(t["seed"]) for t in trials),
            "mean_position_error_m": float(np.mean(errors)),
            "max_seed_position_error_m": float(np.max(errors)),
            "completed": int(sum(bool(t["completed"]) for t in trials)),
            "earliest_wall_hit_s": min(
                (t["end_time_s"] for t in trials if not t["completed"]), default=None
            ),
            "saturation_fraction": float(np.mean([t["saturation_fraction"] for t in trials])),
        }
    baseline = summary.get(f"{BASELINE}|sphere|one_at_a_time")
    reference = None if baseline is None else baseline["mean_position_error_m"]
    goals = []
    for cell in summary.values():
        if cell["object"] == BASELINE:
            continue
        ratio = None if reference is None else cell["mean_position_error_m"] / reference
        cell["error_over_copper_sphere"] = ratio
        goal = {
            "object": cell["object"],
            "model": cell["model"],
            "actuation": cell["actuation"],
            "no_wall_hit": cell["completed"] == len(cell["seeds"]),
        }
        if cell["object"] in RATIO_OBJECTS:
            goal["within_ratio"] = None if ratio is None else bool(ratio <= GOAL_RATIO)
            goal["ratio"] = ratio
        goals.append(goal)
    return {"cells": list(summary.values()), "copper_sphere_error_m": reference, "goals": goals}


def plot(summary: dict, path) -> None:
    """Mean error per object (log scale), one bar per model, solid one at a time, hatched
    superposed; a wall hit is drawn as a red cross on its bar, the goal as a dashed line."""
    import matplotlib.pyplot as plt

    cells = summary["cells"]
    objects = [o for o in OBJECTS if any(c["object"] == o for c in cells)]
    variants = [(m, a) for a in ACTUATIONS for m in MODELS]
    variants = [v for v in variants if any((c["model"], c["actuation"]) == v for c in cells)]
    width = 0.8 / max(len(variants), 1)
    colours = dict(
        zip(MODELS, ("tab:blue", "tab:orange", "tab:green", "tab:olive", "tab:purple"), strict=True)
    )
    figure, axes = plt.subplots(figsize=(11, 4.5))
    labelled = set()  # each variant named once, at the first object that has it
    for i, (model, actuation) in enumerate(variants):
        for j, name in enumerate(objects):
            cell = next(
                (
                    c
                    for c in cells
                    if (c["object"], c["model"], c["actuation"]) == (name, model, actuation)
                ),
                None,
            )
            if cell is None:
                continue
            x = j - 0.4 + (i + 0.5) * width
            height = 1e3 * cell["mean_position_error_m"]
            axes.bar(
                x,
                height,
                width,
                color=colours[model],
                hatch="//" if actuation == "superposition" else None,
                edgecolor="white" if actuation == "superposition" else None,
                label=None
                if (model, actuation) in labelled
                else f"{model}, {actuation.replace('_', ' ')}",
            )
            labelled.add((model, actuation))
            if cell["completed"] < len(cell["seeds"]):
                axes.plot(x, height, "x", color="red", markersize=9, mew=2)
    if summary["copper_sphere_error_m"] is not None:
        axes.axhline(
            GOAL_RATIO * 1e3 * summary["copper_sphere_error_m"],
            color="k",
            ls="--",
            lw=1,
            label=f"{GOAL_RATIO:g} x the copper sphere",
        )
    axes.set_xticks(range(len(objects)), [fig14.LABELS.get(o, o) for o in objects], rotation=20)
    axes.set_yscale("log")
    axes.set_ylabel("mean position error (mm)")
    handles, labels = axes.get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    axes.legend(unique.values(), unique.keys(), fontsize=7, ncol=2)
    axes.set_title("Models of the object on the FEM world (x: a wall hit in some seed)")
    save_figure(figure, path)


def report(summary: dict) -> None:
    rows = [
        (
            c["object"],
            c["model"],
            c["actuation"],
            len(c["seeds"]),
            1e3 * c["mean_position_error_m"],
            np.nan if c.get("error_over_copper_sphere") is None else c["error_over_copper_sphere"],
            100.0 * c["saturation_fraction"],
            f"{c['completed']}/{len(c['seeds'])}",
        )
        for c in summary["cells"]
    ]
    print_table(
        [
            ("object", "22s"),
            ("model", "9s"),
            ("actuation", "14s"),
            ("seeds", "5d"),
            ("position mm", "11.2f"),
            ("x Cu sphere", "11.2f"),
            ("saturated %", "11.0f"),
            ("completed", "9s"),
        ],
        rows,
    )


def settings(args, duration: float, models) -> dict:
    return {
        "base_scenario": fig14.BASE_SCENARIO,
        "duration_s": duration,
        "seeds": args.seeds,
        "models": {f"{m}|{a}": model_overrides(m, a) for m in models for a in args.actuations},
        "objects": {name: fig14.object_overrides(name) for name in args.objects},
        "quick": args.quick,
    }


def partial_results(out) -> list[dict]:
    """The finished trials of this script's sweep folder (no simulation)."""
    from eddy_drake.runs.sweep import SweepError, load_records

    try:
        records = load_records(sweep_folder(out, NAME))
    except SweepError as error:
        raise SystemExit(f"{NAME} --partial: {error}") from None
    return [
        r["labels"] | r["result"]
        for r in records
        if r["error"] is None and r.get("result") is not None
    ]


def main(argv=None) -> dict:
    parser = experiment_parser(
        __file__, __doc__, f"the hard objects, one seed, {QUICK_DURATION_S:.0f} s"
    )
    parser.add_argument("--objects", nargs="+", default=list(OBJECTS), choices=OBJECTS)
    parser.add_argument("--models", nargs="+", default=None, choices=MODELS)
    parser.add_argument("--actuations", nargs="+", default=list(ACTUATIONS), choices=ACTUATIONS)
    parser.add_argument("--duration", type=float, default=None, help=f"s ({DURATION_S:.0f})")
    parser.add_argument("--seeds", type=int, default=None, help=f"trials per cell ({SEEDS})")
    parser.add_argument(
        "--partial", action="store_true", help="summarise the finished trials, simulate nothing"
    )
    args = parser.parse_args(argv)
    if args.quick and args.objects == list(OBJECTS):
        args.objects = [BASELINE, *HARD_OBJECTS[:2]]
    args.seeds = args.seeds or (1 if args.quick else SEEDS)
    duration = args.duration or (QUICK_DURATION_S if args.quick else DURATION_S)
    models = [m for m in (args.models or MODELS) if m in available_models()]
    missing = [m for m in (args.models or MODELS) if m not in models]
    if args.partial:
        results = partial_results(args.out)
        if not results:
            raise SystemExit(
                f"{NAME} --partial: no finished trial in {sweep_folder(args.out, NAME)}"
            )
    else:
        jobs = jobs_for(args.objects, models, args.actuations, range(args.seeds), duration)
        print(
            f"{NAME}: {len(jobs)} trials of {duration:.0f} s on {args.workers} workers", flush=True
        )
        results = scenario_trials(
            NAME, known_shape.__name__, jobs, args, fig14.BASE_SCENARIO, LABELS
        )
    summary = summarise(results)
    report(summary)
    plot(summary, args.out / f"{NAME}.png")
    payload = {
        "description": "every library object under every model of the object (sphere, seeded "
        "sphere, identified tensor, known response), one source at a time and superposed, on "
        "the FEM world's square task",
        "settings": settings(args, duration, models),
        "models_not_in_this_code": missing,
        "partial": bool(args.partial),
        "trials_done": len(results),
        "planned_trials": len(
            trial_order(list(args.objects), list(models), list(args.actuations), range(args.seeds))
        ),
        "summary": summary,
        "trials": results,
    }
    write_json(args.out / f"{NAME}.json", payload)
    return payload


if __name__ == "__main__":
    main()
