"""The iron finding with conducting iron: the paper's iron boxes with soft iron's conductivity.

The library's iron boxes (``aluminum_box_iron_12g``, ``_40g``: a 6 mm square slab of mu_r = 200 on
the floor of the thin-walled aluminium box) were computed with a non-conducting insert (the
magnetisation only).  A ``_conducting`` twin of each (``object_library.CONDUCTING_IRON_SUFFIX``)
gives the slab soft iron's ``shapes.IRON_CONDUCTIVITY``: it carries eddy currents in its skin
delta = sqrt(2 / (w mu0 mu_r sigma)) as well as its magnetisation, and the FEM meshes it with
elements of delta / ``fem.SKIN_ELEMENTS_PER_DEPTH``.

``--solve [NAME ...]``: computes and ships the conducting boxes' 15 Hz responses
(``analysis.beyond.fem_responses.compute``: the fit against direct solves at the tank and 6-DOF
layouts, the energy balance in a uniform rotating field) and, on the same factorisation, the close
sources of ``analysis.beyond.close_sources`` (26 directions x 1.06-1.6 bounding radii) and the
energy balance of one direct solve at the closest source below the floor (Joule loss against the
rotating dipole's work w a . (tau - s x f)); merged into ``fem_responses.json`` and
``close_sources.json`` of ``--out``.  ngsolve required; run niced, one object at a time.

Without ``--solve`` (the responses shipped): the closed loops that made the finding, for each
conducting box and its non-conducting twin, seeds ``SEEDS`` (the summary: their mean and range):

* ``known_shape``'s rows: the adaptive sphere model and the response model, 900 s;
* ``fig14``'s row: the paper's adaptive controller (Fig. 14 g, h), 2400 s (the conducting boxes: the
  others' row is ``fig14_nonspherical.json``'s);

and the pull (``reexam_objects.iron_pull_study``): the iron box's force minus the plain box's, per
source and dipole axis, at the start and the first corner (the twins of each conducting box).  Per trial: mean position error, wall
hit or not (and when), saturation.  And per box its shipped response: mesh, the energy balance in
a uniform rotating field, and the fit residual at the close sources against the world's limit.
Writes ``iron_conducting.json``.

    python -m analysis.beyond.iron_conducting [--solve [NAME ...]] [--quick] [--out DIR]

``--quick``: the closed loops at 60 s, no pull study.
"""

from __future__ import annotations

import time

import numpy as np

from analysis.beyond import close_sources, fem_responses, known_shape, model_grid
from analysis.common.results import compact, write_json
from analysis.common.runner import experiment_parser, print_table, scenario_trials
from analysis.paper import fig14_nonspherical as fig14
from eddy_drake.physics import fem, object_library, shapes

NAME = "iron_conducting"
#: The library's conducting boxes and their non-conducting twins (the same order).
CONDUCTING = tuple(
    name
    for name in object_library.IRON_INSERT_NAMES
    if name.endswith(object_library.CONDUCTING_IRON_SUFFIX)
)
PLAIN = tuple(name.removesuffix(object_library.CONDUCTING_IRON_SUFFIX) for name in CONDUCTING)
BOXES = PLAIN + CONDUCTING
MODELS = ("sphere", "response")
#: Seeds of every closed loop (the model grid's): a failing run's error and the time it hits the
#: wall move from seed to seed (a run-away loop), its outcome should not.
SEEDS = tuple(range(model_grid.SEEDS))
FIG14_DURATION_S = 2400.0
QUICK_DURATION_S = 60.0


def energy_balance_close(solver: fem.Solver) -> dict:
    """Joule loss against the rotating dipole's work for one direct solve with the source at
    1.06 bounding radii below the body origin (under the insert): w a . (tau - s x f)."""
    source = np.array([0.0, 0.0, -1.06 * solver.scale])
    axis = np.array([1.0, 0.0, 0.0])
    wrench, joule = solver.direct_wrench_and_loss(
        source[None, :], fem.phasors_from_rotating(axis, fem_responses.STRENGTH)
    )
    work = 2.0 * np.pi * solver.frequency_hz * axis @ (wrench[3:] - np.cross(source, wrench[:3]))
    return {"source": source.tolist(), "joule_loss_W": joule, "work_W": float(work)}


def solve(names, out) -> dict:
    """Ships each conducting box's response and records its checks (module docstring)."""
    records = {}
    for name in names:
        shape, sigma = fem.library_conductor(name)
        checks = {}

        def more_checks(solver, result, name=name, checks=checks):
            start = time.perf_counter()
            data = close_sources.measured_record(
                name, solver, result, close_sources.DISTANCES, start=start, shipped=True
            )
            close_sources.merge_record(out / "close_sources.json", name, data, fem.DEFAULT_MESH)
            checks["close_sources"] = {
                "cases": len(data["rows"]),
                "residual_limit": close_sources.residual_limit(data["rows"]),
                "smallest_failing_residual": close_sources.safe_limit(data["rows"]),
            }
            checks["energy_balance_close_source"] = energy_balance_close(solver)

        record = fem_responses.compute(
            name,
            shape,
            sigma,
            fem.DEFAULT_MESH,
            fem.world_degree(shape),
            ship=True,
            more_checks=more_checks,
        )
        insert = shapes.normalize_shape(shape)["inserts"][0]
        omega = 2.0 * np.pi * fem_responses.FREQUENCY_HZ
        record["insert_skin_depth_m"] = fem.skin_depth(
            omega, insert["mu_r"], insert["conductivity"]
        )
        record.update(compact(checks))
        fem_responses.merge(out / "fem_responses.json", name, record)
        records[name] = record
    return records


def jobs(duration_s: float) -> list[dict]:
    """known_shape's two models at ``duration_s`` and fig14's adaptive row, per box and seed
    (``SEEDS``)."""
    out = [
        {
            "object": name,
            "model": model,
            "group": "known_shape",
            "seed": seed,
            "overrides": known_shape.trial_overrides(name, model, seed, duration_s),
        }
        for seed in SEEDS
        for name in BOXES
        for model in MODELS
    ]
    fig14_duration = min(FIG14_DURATION_S, FIG14_DURATION_S * duration_s / known_shape.DURATION_S)
    out += [  # the non-conducting boxes' row is fig14_nonspherical.json's
        {
            "object": name,
            "model": "fig14_adaptive",
            "group": "fig14",
            "seed": seed,
            "overrides": fig14.trial_overrides(name, seed, fig14_duration),
        }
        for seed in SEEDS
        for name in CONDUCTING
    ]
    return out


def response_record(name: str) -> dict:
    """The shipped response of ``name``: its mesh and times, the energy balance in a uniform
    rotating field (``fem_responses.energy_balance``), and the fit residual at the close sources
    of ``close_sources`` (26 directions x ``close_sources.DISTANCES``, random axes): the share the
    world answers (``fem.fit_residual_limit``)."""
    shape, sigma = fem.library_conductor(name)
    result = fem.response(shape, sigma, degree=fem.world_degree(shape), progress=False)
    spec = shapes.normalize_shape(shape)
    rng = np.random.default_rng(0)
    residuals = []
    for source in close_sources.placements(spec, close_sources.DISTANCES):
        axis = rng.normal(size=3)
        phasor = fem.phasors_from_rotating(axis / np.linalg.norm(axis), fem_responses.STRENGTH)
        residuals.append(result.body_wrench(source[None, :], phasor)[1])
    limit = fem.fit_residual_limit(shape, name)
    insert = spec["inserts"][0]
    omega = 2.0 * np.pi * result.frequency_hz
    record = {
        key: result.metadata.get(key)
        for key in ("elements", "dofs", "setup_seconds", "solve_seconds", "key")
    }
    record |= {
        "insert_conductivity": insert["conductivity"],
        "insert_skin_depth_m": (
            fem.skin_depth(omega, insert["mu_r"], insert["conductivity"])
            if insert["conductivity"] > 0.0
            else None
        ),
        "energy_balance": fem_responses.energy_balance(result),
        "close_source_cases": len(residuals),
        "residual_limit": limit,
        "close_sources_answered_share": float(np.mean(np.array(residuals) <= limit)),
        "close_source_residual_median": float(np.median(residuals)),
    }
    return compact(record)


def run_trial(scenario) -> dict:
    """One trial: ``known_shape.run_trial``'s record (fig14's numbers and the solve times)."""
    return known_shape.run_trial(scenario)


def _runs_text(runs: list[dict]) -> str:
    """The seeds' mean position error (its range) and how many completed or hit the wall (when)."""
    errors = [1e3 * r["mean_position_error_m"] for r in runs]
    text = f"{np.mean(errors):.1f} mm"
    if len(runs) > 1:
        text += f" ({min(errors):.1f}-{max(errors):.1f})"
    walls = [r["end_time_s"] for r in runs if not r["completed"]]
    if not walls:
        return text + (", completed" if len(runs) == 1 else f", {len(runs)}/{len(runs)} completed")
    when = f"{min(walls):.0f}" + (f"-{max(walls):.0f}" if len(walls) > 1 else "")
    count = "" if len(runs) == 1 else f" {len(walls)}/{len(runs)}"
    return text + f", wall{count} at {when} s"


def summary_text(results: list[dict], pull: dict | None) -> str:
    """One sentence per box pair: the pull and the closed loops (over the seeds) without and with
    conduction."""
    by_key: dict[tuple[str, str], list[dict]] = {}
    for r in results:
        by_key.setdefault((r["object"], r["model"]), []).append(r)
    parts = []
    for plain, conducting in zip(PLAIN, CONDUCTING, strict=True):
        label = plain.split("_")[-1]
        text = [f"{label} iron"]
        if pull:
            ratio = [
                pull["boxes"][n]["start"]["iron_over_eddy_force"]["median"]
                for n in (plain, conducting)
            ]
            text.append(
                f"pull {ratio[0]:.2f}x the box's eddy force non-conducting, {ratio[1]:.2f}x conducting"
            )
        for model in MODELS + ("fig14_adaptive",):
            pair = [by_key.get((n, model)) for n in (plain, conducting)]
            if None in pair:
                continue
            cells = [_runs_text(runs) for runs in pair]
            text.append(f"{model}: {cells[0]} -> {cells[1]} conducting")
        parts.append("; ".join(text))
    seeds = sorted({r["seed"] for r in results})
    suffix = f" (mean over seeds {', '.join(map(str, seeds))})" if len(seeds) > 1 else ""
    return ". ".join(parts) + suffix


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, f"closed loops of {QUICK_DURATION_S:.0f} s")
    parser.add_argument(
        "--solve", nargs="*", default=None, choices=CONDUCTING, help="compute the responses"
    )
    args = parser.parse_args(argv)
    if args.solve is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        return solve(args.solve or list(CONDUCTING), args.out)
    duration = QUICK_DURATION_S if args.quick else known_shape.DURATION_S
    pull = None
    responses = {name: response_record(name) for name in BOXES}
    print(responses, flush=True)
    if not args.quick:
        from analysis.sensitivity.reexam_objects import iron_pull_study

        pull = iron_pull_study(BOXES)
    items = jobs(duration)
    print(f"{NAME}: {len(items)} trials on {args.workers} workers", flush=True)
    results = scenario_trials(
        NAME, __name__, items, args, known_shape.BASE_SCENARIO, ("object", "model", "group", "seed")
    )
    print_table(
        [
            ("object", "34s"),
            ("model", "15s"),
            ("seed", "4d"),
            ("position mm", "11.1f"),
            ("saturated %", "11.0f"),
            ("completed", "16s"),
        ],
        [
            (
                r["object"],
                r["model"],
                r["seed"],
                1e3 * r["mean_position_error_m"],
                100.0 * r["saturation_fraction"],
                "yes" if r["completed"] else f"wall at {r['end_time_s']:.0f} s",
            )
            for r in results
        ],
    )
    report = {
        "description": "the iron boxes with and without a conducting insert: pull and closed loops",
        "settings": {
            "base_scenario": known_shape.BASE_SCENARIO,
            "duration_s": duration,
            "fig14_duration_s": max(j["overrides"]["simulation"]["duration_s"] for j in items),
            "seeds": sorted({j["seed"] for j in items}),
            "iron_conductivity": shapes.IRON_CONDUCTIVITY,
            "iron_mu_r": shapes.IRON_MU_R,
            "quick": args.quick,
        },
        "responses": responses,
        "pull": pull,
        "trials": results,
        "summary_text": summary_text(results, pull),
    }
    write_json(args.out / f"{NAME}.json", report)
    print(report["summary_text"])
    return report


if __name__ == "__main__":
    main()
