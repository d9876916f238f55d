"""Closed loop on the FEM world: the sphere model from the default start against the seeded start.

The objects the sphere model tracks poorly (``known_shape``): the aluminium frame
(``aluminum_structure``) and the thin-walled box (``aluminum_box``), on ``fig14_nonspherical``'s
square task in its FEM world, one seed:

* ``default``: the paper's adaptive controller from ``fig14``'s start (r = 0.01 m, copper's
  sigma, the prior's default centre and weight);
* ``seeded``: the same with ``estimator.seed: shape``: the start, Eq. 25's centre and its weight
  from the sphere that best fits the object's own FEM response over the workspace (§6,
  ``eddy_drake.estimation.shape_seed``).

Per trial the numbers of ``known_shape.run_trial`` (``fig14``'s record and the solve times).

Usage: ``python -m analysis.beyond.shape_seed [--quick] [--duration S] [--objects ...] [--out DIR]
[--workers N]``; writes ``shape_seed.json``.
"""

from __future__ import annotations

from analysis.beyond import known_shape
from analysis.common.results import write_json
from analysis.common.runner import experiment_parser, print_table, scenario_trials
from analysis.paper import fig14_nonspherical as fig14

NAME = "shape_seed"
OBJECTS = ("aluminum_structure", "aluminum_box")
STARTS = ("default", "seeded")
DURATION_S = 600.0
QUICK_DURATION_S = 60.0

#: The trial function (the sweep runner looks it up in this module).
run_trial = known_shape.run_trial


def start_overrides(start: str) -> dict:
    """The estimator block of one start (module docstring)."""
    estimator = dict(fig14.PAPER_INITIALISATION)
    if start == "seeded":
        estimator["seed"] = "shape"
    return {"estimator": estimator}


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, f"both objects, {QUICK_DURATION_S:.0f} s")
    parser.add_argument("--objects", nargs="+", default=list(OBJECTS), choices=OBJECTS)
    parser.add_argument("--duration", type=float, default=None, help=f"s ({DURATION_S:.0f})")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    duration = args.duration or (QUICK_DURATION_S if args.quick else DURATION_S)
    jobs = [
        {
            "object": name,
            "start": start,
            "seed": args.seed,
            "overrides": fig14.merged(
                fig14.object_overrides(name),
                start_overrides(start),
                {"simulation": {"seed": int(args.seed), "duration_s": float(duration)}},
            ),
        }
        for name in args.objects
        for start in STARTS
    ]
    print(f"{NAME}: {len(jobs)} trials of {duration:.0f} s on {args.workers} workers", flush=True)
    results = scenario_trials(
        NAME, __name__, jobs, args, fig14.BASE_SCENARIO, ("object", "start", "seed")
    )
    rows = [
        (
            r["object"],
            r["start"],
            1e3 * r["mean_position_error_m"],
            100.0 * r["saturation_fraction"],
            "yes" if r["completed"] else f"wall at {r['end_time_s']:.0f} s",
            1e3 * r["final_parameters"]["radius"],
            1e-6 * r["final_parameters"]["conductivity"],
        )
        for r in results
    ]
    print_table(
        [
            ("object", "22s"),
            ("start", "9s"),
            ("position mm", "11.1f"),
            ("saturated %", "11.0f"),
            ("completed", "16s"),
            ("final r mm", "10.1f"),
            ("final sigma MS/m", "16.1f"),
        ],
        rows,
    )
    report = {
        "description": "closed loop on the FEM world, square task: the sphere model's adaptive "
        "controller from the default start against the shape-seeded start",
        "settings": fig14.square_task_settings(
            fig14.BASE_SCENARIO,
            duration,
            args.seed,
            ("starts", {start: start_overrides(start) for start in STARTS}),
            args.objects,
            args.quick,
        ),
        "trials": results,
    }
    write_json(args.out / f"{NAME}.json", report)
    return report


if __name__ == "__main__":
    main()
