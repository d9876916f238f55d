"""Closed loop on the FEM world: the equivalent-sphere controller against the known-shape one.

The objects the sphere model tracks poorly or loses (``fig14_nonspherical``): the aluminium frame
(``aluminum_structure``, one closed conducting loop), the thin-walled box (``aluminum_box``) and the
two boxes with iron inserts (``aluminum_box_iron_12g``, ``_40g``, the iron's pull toward the active
source), on the square task of §5.7 (the box's shrunk square and clearance), in the exact world
(each object's FEM response), one seed:

* ``sphere``: the paper's adaptive controller (Eq. 18 on Eqs. 2-16 of one sphere, the estimator
  from r = 0.01 m, copper's sigma and density, with the prior), as ``fig14_nonspherical``;
* ``response``: ``controller.object_model: response``, the object's own FEM response at the
  estimated pose (the world's response: the upper bound of what modelling the shape buys), Eq. 18
  with the object's mass matrix, the estimator off; one source at a time;
* ``response_superposed`` (``--superposed``): the same model with every source's phasor at once;
* ``response_without_iron`` (``--mismatch``, the iron boxes only): the controller knows a shape
  that differs from the truth, the plain box (``controller.object_shape: !Library
  {name: aluminum_box}``, its response and mass), while the world's box carries the iron;
* ``tensor`` (``--tensor``): the unknown object, ``estimator.model: tensor`` with
  ``controller.object_model: tensor``: the identified anisotropic response and mass, started
  from the isotropic tensor of the sphere model's start (r = 0.01 m, copper's sigma and density);
* ``tensor_seeded`` (``--tensor``): the same started and centred on the least-squares tensor of
  the object's geometry (``estimator.seed: shape``) and its mass;
* ``tensor_order_2``, ``tensor_seeded_order_2`` (``--tensor``): the same at order 2;
  ``tensor_seeded_superposed`` (``--tensor``): the seeded one with every source's phasor at once.

Per trial the numbers of ``fig14_nonspherical.trial_record``: mean position and orientation error
(to the end or the wall hit), the saturation fraction, completion (no wall hit), and the median
wall-clock time per controller solve.

Usage: ``python -m analysis.beyond.known_shape [--quick] [--duration S] [--objects ...]
[--superposed] [--mismatch] [--tensor | --only-tensor] [--keep] [--out DIR] [--workers N]``; writes ``known_shape.json``.
"""

from __future__ import annotations

import gc
import json

import numpy as np

from analysis.common.results import write_json
from analysis.common.runner import closed_loop, experiment_parser, print_table, scenario_trials
from analysis.paper import fig14_nonspherical as fig14
from eddy_drake.common import layouts

NAME = "known_shape"
BASE_SCENARIO = fig14.BASE_SCENARIO
OBJECTS = ("aluminum_structure", "aluminum_box", "aluminum_box_iron_12g", "aluminum_box_iron_40g")
MODELS = (
    "sphere",
    "response",
    "response_superposed",
    "response_without_iron",
    "tensor",
    "tensor_seeded",
    "tensor_order_2",
    "tensor_seeded_order_2",
    "tensor_seeded_superposed",
)
TENSOR_MODELS = MODELS[4:]
#: The objects ``response_without_iron`` applies to (the boxes with an iron insert).
IRON_BOXES = ("aluminum_box_iron_12g", "aluminum_box_iron_40g")
DURATION_S = 900.0
QUICK_DURATION_S = 60.0


def model_overrides(model: str) -> dict:
    """The controller and estimator blocks of one model (module docstring)."""
    if model == "sphere":
        return {"estimator": dict(fig14.PAPER_INITIALISATION)}
    if model in TENSOR_MODELS:
        estimator = dict(fig14.PAPER_INITIALISATION, model="tensor")
        if model.startswith("tensor_seeded"):
            estimator["seed"] = "shape"
        if model.endswith("order_2"):
            estimator["tensor_order"] = 2
        controller = {"object_model": "tensor"}
        if model.endswith("superposed"):
            controller["actuation"] = "superposition"
        return {"estimator": estimator, "controller": controller}
    controller = {"object_model": "response"}
    if model == "response_superposed":
        controller["actuation"] = "superposition"
    if model == "response_without_iron":
        controller["object_shape"] = {"_tag": "!Library", "name": "aluminum_box"}
    return {"estimator": {"enabled": False}, "controller": controller}


def trial_overrides(name: str, model: str, seed: int, duration_s: float) -> dict:
    return fig14.merged(
        fig14.object_overrides(name),
        model_overrides(model),
        {"simulation": {"seed": int(seed), "duration_s": float(duration_s)}},
    )


def run_trial(scenario) -> dict:
    """One trial (the sweep runner's trial function): ``fig14``'s record plus the solve times."""
    run, logs = closed_loop(scenario)
    record = fig14.trial_record(scenario, run, logs)
    record["timing"] = {"wall_time_s": record.pop("wall_time_s")}
    times = run.sim.stack.controller.solve_times_ms()
    record["solve_ms_median"] = float(np.median(times)) if len(times) else None
    del record["path"]  # the figures of fig14 are not redrawn here
    if scenario.estimator.model == "tensor":
        record["final_tensor"] = _final_tensor(run)
    # A superposed run has no one-source command: fig14's share of the nearest sources is NaN.
    record = {
        k: None if isinstance(v, float) and not np.isfinite(v) else v for k, v in record.items()
    }
    del run, logs
    gc.collect()
    return record


def _final_tensor(run) -> dict:
    """The tensor estimator's last estimate: the mass (m, I_z) and theta."""
    estimator = run.sim.stack.estimator
    values = estimator.GetOutputPort("tensor_parameters").Eval(
        estimator.GetMyContextFromRoot(run.context)
    )
    count = estimator.spec.theta_count
    mass = values[layouts.tensor_mass(count)]
    return {
        "mass_kg": float(mass[0]),
        "inertia_z_kg_m2": float(mass[3]),
        "prior_mass_kg": float(estimator.spec.prior_mass[0]),
        "theta": values[layouts.tensor_theta(count)].tolist(),
    }


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, f"every object, {QUICK_DURATION_S:.0f} s")
    parser.add_argument("--objects", nargs="+", default=list(OBJECTS), choices=OBJECTS)
    parser.add_argument("--duration", type=float, default=None, help=f"s ({DURATION_S:.0f})")
    parser.add_argument("--superposed", action="store_true", help="also response_superposed")
    parser.add_argument(
        "--mismatch", action="store_true", help="also response_without_iron (the iron boxes)"
    )
    parser.add_argument(
        "--tensor", action="store_true", help="also the tensor models (the unknown object)"
    )
    parser.add_argument("--only-tensor", action="store_true", help="the tensor models only")
    parser.add_argument(
        "--keep", action="store_true", help="keep the other trials of an earlier known_shape.json"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    duration = args.duration or (QUICK_DURATION_S if args.quick else DURATION_S)
    models = list(MODELS[:3] if args.superposed else MODELS[:2])
    if args.mismatch:
        models.append("response_without_iron")
    if args.tensor or args.only_tensor:
        models.extend(TENSOR_MODELS)
    if args.only_tensor:
        models = list(TENSOR_MODELS)
    jobs = [
        {
            "object": name,
            "model": model,
            "seed": args.seed,
            "overrides": trial_overrides(name, model, args.seed, duration),
        }
        for name in args.objects
        for model in models
        if model != "response_without_iron" or name in IRON_BOXES
    ]
    print(f"{NAME}: {len(jobs)} trials of {duration:.0f} s on {args.workers} workers", flush=True)
    results = scenario_trials(
        NAME, __name__, jobs, args, BASE_SCENARIO, ("object", "model", "seed")
    )
    rows = [
        (
            r["object"],
            r["model"],
            1e3 * r["mean_position_error_m"],
            np.degrees(r["mean_orientation_error_rad"]),
            100.0 * r["saturation_fraction"],
            "yes" if r["completed"] else f"wall at {r['end_time_s']:.0f} s",
            np.nan if r["solve_ms_median"] is None else r["solve_ms_median"],
        )
        for r in results
    ]
    print_table(
        [
            ("object", "22s"),
            ("model", "20s"),
            ("position mm", "11.1f"),
            ("orientation deg", "15.1f"),
            ("saturated %", "11.0f"),
            ("completed", "16s"),
            ("solve ms", "8.2f"),
        ],
        rows,
    )
    report = {
        "description": "closed loop on the FEM world, square task: the equivalent-sphere "
        "controller (adaptive) against the known-shape response controller",
        "settings": fig14.square_task_settings(
            BASE_SCENARIO,
            duration,
            args.seed,
            ("models", {model: model_overrides(model) for model in models}),
            args.objects,
            args.quick,
        ),
        "trials": results,
    }
    path = args.out / f"{NAME}.json"
    if args.keep:
        report = _with_kept_trials(path, report)
    write_json(path, report)
    return report


def _with_kept_trials(path, report: dict) -> dict:
    """``report`` plus the trials (and their settings) of an earlier ``path`` it did not rerun."""
    if not path.exists():
        return report
    earlier = json.loads(path.read_text())
    keys = {(t["object"], t["model"], t["seed"]) for t in report["trials"]}
    kept = [t for t in earlier["trials"] if (t["object"], t["model"], t["seed"]) not in keys]
    settings = dict(report["settings"])
    for block in ("models", "objects"):
        settings[block] = earlier["settings"][block] | report["settings"][block]
    return report | {"settings": settings, "trials": kept + report["trials"]}


if __name__ == "__main__":
    main()
