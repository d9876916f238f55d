"""Benchmark: the exact sphere's cost per sphere-source pair, against its peers in the same run.

The goal: the exact world costs <= 20 us per sphere-source pair per evaluation, so that the
default trial stays >= 200x real time.  Rows (median of repeated calls, after an untimed warm-up that
compiles the numba kernels):

* the public ``sphere_wrench`` of ``exact``, ``physics_model`` and ``wrench_model`` (fea): one pair per
  call (argument checks included) and 1000 pairs per call;
* the world's hot path (``object_wrench.ObjectWrenchModel.wrench``, one active source) for every
  truth model: one sphere, and the 8-sphere cuboid lattice;
* the exact sphere in the near field (rho / r = 1.5 and 1.1, more multipole degrees);
* ``exact.phasor_wrench_matrices`` for 4 sources (16 pairs);
* whole default trials (the demo's scenario) with the exact and the fea truth: real-time factor.

    python -m analysis.benchmarks.bench_exact [--quick] [--out analysis/results]
"""

from __future__ import annotations

import time

import numpy as np

from analysis.common.runner import experiment_parser
from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.physics import exact, physics_model, wrench_model
from eddy_drake.physics.objects import cuboid_of_spheres, single_sphere
from eddy_drake.physics.world import TRUTH_MODELS, ObjectWrenchModel

RADIUS = 0.02
COPPER = 5.8e7
TANK_SOURCES = np.array(
    [[0.1, 0.1, -0.08], [-0.1, 0.1, -0.08], [-0.1, -0.1, -0.08], [0.1, -0.1, -0.08]]
)


def timed(function, repeats: int) -> float:
    """Median wall time of one call, s (five batches of ``repeats`` calls)."""
    function()
    samples = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(repeats):
            function()
        samples.append((time.perf_counter() - start) / repeats)
    return float(np.median(samples))


def rows_public(repeats: int) -> list[dict]:
    rng = np.random.default_rng(0)
    rho = np.array([0.03, 0.04, 0.1])
    axis = np.array([0.2, -0.5, 1.0])
    batch = rng.normal(size=(1000, 3))
    batch *= (5.0 * RADIUS / np.linalg.norm(batch, axis=1))[:, None]
    models = {
        "exact": lambda r: exact.sphere_wrench(r, axis, 40.0, RADIUS, COPPER),
        "physics": lambda r: physics_model.sphere_wrench(r, axis, 40.0, RADIUS, COPPER),
        "fea": lambda r: wrench_model.sphere_wrench(r, axis, 40.0, RADIUS, COPPER),
    }
    rows = []
    for name, call in models.items():
        one = timed(lambda call=call: call(rho), repeats)
        many = timed(lambda call=call: call(batch), max(1, repeats // 50))
        rows.append(
            {
                "case": f"sphere_wrench, {name}",
                "us_per_call_one_pair": 1e6 * one,
                "us_per_pair_batch_1000": 1e6 * many / 1000,
            }
        )
    for ratio in (1.5, 1.1):
        near = batch / (5.0 * RADIUS) * ratio * RADIUS
        many = timed(lambda near=near: exact.sphere_wrench(near, axis, 40.0, RADIUS, COPPER), 2)
        rows.append(
            {
                "case": f"sphere_wrench, exact, rho/r = {ratio}",
                "us_per_call_one_pair": None,
                "us_per_pair_batch_1000": 1e6 * many / 1000,
            }
        )
    return rows


def rows_world(repeats: int) -> list[dict]:
    rows = []
    commands = np.zeros(20)
    commands[0:5] = [40.0, 0.3, 0.4, 0.5, 15.0]
    position = np.array([0.02, -0.01, 0.0])
    rotation = np.eye(3)
    bodies = {
        "1 sphere": single_sphere("copper", RADIUS),
        "8-sphere cuboid": cuboid_of_spheres("copper", [0.04, 0.04, 0.04], 2),
    }
    for body_name, body in bodies.items():
        for truth in TRUTH_MODELS:
            model = ObjectWrenchModel(body, TANK_SOURCES, truth)
            seconds = timed(lambda model=model: model.wrench(position, rotation, commands), repeats)
            pairs = len(body.spheres)
            rows.append(
                {
                    "case": f"world wrench, {body_name}, {truth}",
                    "us_per_evaluation": 1e6 * seconds,
                    "us_per_pair": 1e6 * seconds / pairs,
                }
            )
    centre = np.zeros(3)
    sources = TANK_SOURCES + np.array([0.0, 0.0, 0.0])
    seconds = timed(
        lambda: exact.phasor_wrench_matrices(centre, sources, RADIUS, COPPER), max(1, repeats // 5)
    )
    rows.append(
        {
            "case": "phasor_wrench_matrices, 4 sources (16 pairs)",
            "us_per_evaluation": 1e6 * seconds,
            "us_per_pair": 1e6 * seconds / 16,
        }
    )
    return rows


def rows_trials(duration: float) -> list[dict]:
    from eddy_drake.diagrams.simulation import run_simulation
    from eddy_drake.runs.summary import collect_logs, summarize
    from eddy_drake.scenario.loading import load_scenario

    run_simulation(load_scenario("square_copper_tank"), duration_s=5.0)  # warm-up
    rows = []
    for truth in ("exact", "fea"):
        scenario = load_scenario(
            "square_copper_tank", scenario_text=f"object: {{truth_model: {truth}}}"
        )
        start = time.perf_counter()
        run = run_simulation(scenario, duration_s=duration)
        wall = time.perf_counter() - start
        summary = summarize(scenario, run, collect_logs(run))
        rows.append(
            {
                "case": f"default trial, truth {truth}",
                "simulated_s": run.end_time,
                "wall_s": wall,
                "real_time_factor": run.end_time / wall,
                "mean_position_error_mm": 1e3 * summary["mean_position_error_m"],
            }
        )
    return rows


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, None, executor=False)
    parser.add_argument("--quick", action="store_true", help="fewer repeats, a 300 s trial")
    parser.add_argument("--no-trials", action="store_true", help="skip the whole-trial rows")
    args = parser.parse_args(argv)
    repeats = 200 if args.quick else 2000
    public = rows_public(repeats)
    print(f"{'case':45s} {'us/call (1 pair)':>17s} {'us/pair (1000)':>15s}")
    for row in public:
        one = row["us_per_call_one_pair"]
        print(
            f"{row['case']:45s} {'' if one is None else f'{one:17.1f}':>17s} "
            f"{row['us_per_pair_batch_1000']:15.2f}"
        )
    world = rows_world(repeats)
    print(f"\n{'case':45s} {'us/evaluation':>14s} {'us/pair':>9s}")
    for row in world:
        print(f"{row['case']:45s} {row['us_per_evaluation']:14.1f} {row['us_per_pair']:9.1f}")
    trials = [] if args.no_trials else rows_trials(300.0 if args.quick else 2400.0)
    if trials:
        print(f"\n{'case':45s} {'sim s':>7s} {'wall s':>7s} {'x real time':>11s} {'err mm':>7s}")
    for row in trials:
        print(
            f"{row['case']:45s} {row['simulated_s']:7.0f} {row['wall_s']:7.1f} "
            f"{row['real_time_factor']:11.0f} {row['mean_position_error_mm']:7.2f}"
        )
    exact_world = next(r for r in world if r["case"] == "world wrench, 1 sphere, exact")
    result = {
        "goal": "exact world <= 20 us per sphere-source pair per evaluation; trial >= 200x",
        "public_api": public,
        "world": world,
        "trials": trials,
        "exact_world_us_per_pair": exact_world["us_per_pair"],
        "repeats": repeats,
        "note": "shared 2-core host: absolute numbers move between runs; compare rows of one run",
    }
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "bench_exact.json", result)
    print(f"\nwrote {args.out / 'bench_exact.json'}")
    return result


if __name__ == "__main__":
    main()
