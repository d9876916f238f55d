"""The shape-seeded tensor superposed at order 2, where order 1 misses the goals (§6).

``model_grid`` runs the seeded tensor (``estimator.seed: shape``, ``tensor_order: 1``) superposed
on every library object; there it loses the 40 g iron box to the wall in one seed and tracks the
frame at several times the copper sphere's error, while one source at a time it meets every goal.
``tensor_order``'s superposed rows measure why: for random superposed commands the order-1
tensor's wrench error on the boxes is several times its one-source error (the cross terms between
sources), and refitting order 1 to superposed commands recovers little of it, while order 2 does
(the numbers are on the Control page).  This
runs the same trials as the grid's (``model_grid.jobs_for``'s scenario, overrides and seeds) with
``estimator.tensor_order: 2`` and sets them beside the grid's order-1 cells: those of the
``model_grid.json`` in the same ``--out`` folder when there is one (a ``--quick`` grid beside a
``--quick`` run), else the committed grid's; the record names the file and says when its duration
or seeds differ from this run's.

Usage: ``python -m analysis.beyond.superposed_tensor_order [--quick] [--objects ...] [--seeds N]
[--out DIR] [--workers N]``; writes ``superposed_tensor_order.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from analysis.beyond import known_shape, model_grid
from analysis.common.results import ROOT, committed_path, result_path, write_json
from analysis.common.runner import experiment_parser, print_table, scenario_trials
from analysis.paper import fig14_nonspherical as fig14

NAME = "superposed_tensor_order"
#: The objects whose superposed seeded-tensor cell misses a goal at order 1 (``model_grid.json``).
OBJECTS = ("aluminum_structure", "aluminum_box_iron_40g")
MODEL, ACTUATION, ORDER = "tensor_seeded", "superposition", 2
LABELS = ("object", "seed")
GRID_NAME = "model_grid.json"


def jobs_for(objects, seeds, duration_s: float) -> list[dict]:
    """``model_grid``'s jobs of the superposed seeded tensor, at ``ORDER``."""
    order = {"estimator": {"tensor_order": ORDER}}
    return [
        dict(job, overrides=fig14.merged(job["overrides"], order))
        for job in model_grid.jobs_for(objects, [MODEL], [ACTUATION], seeds, duration_s)
    ]


def grid_file(out) -> Path:
    """The grid record beside this run's (``OUT/model_grid.json``), else the committed one."""
    beside = result_path(Path(out), GRID_NAME)
    return beside if beside.is_file() else committed_path(GRID_NAME)


def grid_cells(path: Path) -> tuple[dict, dict]:
    """(the grid's order-1 cells of the same model and actuation by object, the grid's
    settings), both empty when ``path`` does not exist."""
    if not path.is_file():
        return {}, {}
    record = json.loads(path.read_text())
    cells = record["summary"]["cells"]
    matching = {
        c["object"]: c
        for c in cells
        if (c["model"], c["actuation"]) == (MODEL, ACTUATION) or c["object"] == model_grid.BASELINE
    }
    return matching, record.get("settings", {})


def _shown(path: Path) -> str:
    path = path.resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, "one seed, 60 s")
    parser.add_argument("--objects", nargs="+", default=list(OBJECTS), choices=model_grid.OBJECTS)
    parser.add_argument("--seeds", type=int, default=None, help=f"({model_grid.SEEDS})")
    args = parser.parse_args(argv)
    seeds = args.seeds or (1 if args.quick else model_grid.SEEDS)
    duration = model_grid.QUICK_DURATION_S if args.quick else model_grid.DURATION_S
    jobs = jobs_for(args.objects, range(seeds), duration)
    print(f"{NAME}: {len(jobs)} trials of {duration:.0f} s on {args.workers} workers", flush=True)
    results = scenario_trials(NAME, known_shape.__name__, jobs, args, fig14.BASE_SCENARIO, LABELS)
    grid_path = grid_file(args.out)
    grid, grid_settings = grid_cells(grid_path)
    differs = [
        key
        for key, value in (("duration_s", duration), ("seeds", seeds))
        if grid_settings and grid_settings.get(key) != value
    ]
    if not grid:
        print(f"{NAME}: no grid record at {_shown(grid_path)}: the order-1 columns stay empty")
    elif differs:
        print(
            f"{NAME}: the order-1 cells come from {_shown(grid_path)}, whose "
            + ", ".join(f"{key} {grid_settings.get(key)}" for key in differs)
            + " differ from this run's"
        )
    reference = grid.get(model_grid.BASELINE, {}).get("mean_position_error_m")
    rows, objects = [], {}
    for name in args.objects:
        trials = [r for r in results if r["object"] == name]
        errors = [t["mean_position_error_m"] for t in trials]
        entry = {
            "seeds": sorted(int(t["seed"]) for t in trials),
            "mean_position_error_m": float(np.mean(errors)),
            "completed": int(sum(bool(t["completed"]) for t in trials)),
            "saturation_fraction": float(np.mean([t["saturation_fraction"] for t in trials])),
            "order_1": grid.get(name),
        }
        entry["error_over_copper_sphere"] = (
            None if reference is None else entry["mean_position_error_m"] / reference
        )
        objects[name] = entry
        order_1 = entry["order_1"] or {}
        rows.append(
            (
                name,
                1e3 * order_1.get("mean_position_error_m", np.nan),
                f"{order_1.get('completed', 0)}/{len(order_1.get('seeds', []))}",
                1e3 * entry["mean_position_error_m"],
                f"{entry['completed']}/{len(entry['seeds'])}",
            )
        )
    print_table(
        [
            ("object", "22s"),
            ("order 1 mm", "10.2f"),
            ("completed", "9s"),
            ("order 2 mm", "10.2f"),
            ("completed", "9s"),
        ],
        rows,
    )
    payload = {
        "description": "the shape-seeded tensor superposed at order 2 against the grid's order 1, "
        "on the FEM world's square task",
        "settings": {"duration_s": duration, "seeds": seeds, "order": ORDER, "quick": args.quick},
        "order_1_grid": {"file": _shown(grid_path), "settings_that_differ": differs},
        "copper_sphere_error_m": reference,
        "objects": objects,
        "trials": results,
    }
    write_json(args.out / f"{NAME}.json", payload)
    return payload


if __name__ == "__main__":
    main()
