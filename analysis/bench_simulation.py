"""Benchmark: simulated seconds per wall second of whole closed-loop trials (issue 4's goal).

The goal: a 2400 s square trial in the tank with the inverse-dynamics controller at >= 200x real time on
one core.  Peers in the same run: the wrench policy, the Pham-2021 discrete baseline, the adaptive
estimator on, and a 6-DOF regulation with 4 sources, so that a regression shows against its neighbours.

    python -m analysis.bench_simulation [--duration 2400] [--quick] [--out analysis/results]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from analysis.experiment import DEFAULT_OUT
from diagrams.outputs import collect_logs, summarize
from diagrams.simulation import run_simulation
from eddy_drake.config import load_scenario

CASES = [
    ("tank, inverse dynamics (goal)", "square_copper_tank", ""),
    ("tank, wrench policy", "square_copper_tank", "controller: {policy: wrench}"),
    ("tank, discrete Pham-2021 model", "square_copper_tank", "controller: {model: discrete}"),
    (
        "tank, inverse dynamics + adaptive estimator",
        "square_copper_tank",
        "estimator: {enabled: true, initial_radius: 0.01}",
    ),
    ("6-DOF regulation, 4 sources, adaptive", "regulate_6dof_4_sources", ""),
]


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2400.0)
    parser.add_argument("--quick", action="store_true", help="300 s trials")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    duration = 300.0 if args.quick else args.duration
    rows = []
    # Warm-up, untimed: imports, numba's compiled-solver cache and first-call costs would otherwise
    # land on whichever row runs first.
    run_simulation(load_scenario(CASES[0][1]), duration_s=5.0)
    for label, name, text in CASES:
        scenario = load_scenario(name, scenario_text=text or None)
        trial = duration if scenario.dof == 3 else min(duration, scenario.simulation.duration_s)
        start = time.perf_counter()
        run = run_simulation(scenario, duration_s=trial)
        wall = time.perf_counter() - start
        summary = summarize(scenario, run, collect_logs(run))
        rows.append(
            {
                "case": label,
                "simulated_s": run.end_time,
                "wall_s": wall,
                "real_time_factor": run.end_time / wall,
                "solve_ms_median": summary["solve_ms_median"],
                "mean_position_error_mm": 1e3 * summary["mean_position_error_m"],
                "completed": summary["completed"],
            }
        )
        print(
            f"{label:45s} {run.end_time:7.0f} s sim {wall:7.1f} s wall "
            f"{run.end_time / wall:7.0f}x  solve {summary['solve_ms_median'] or float('nan'):.2f} ms "
            f"err {rows[-1]['mean_position_error_mm']:.2f} mm",
            flush=True,
        )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = {"duration_s": duration, "cases": rows, "cores_used": 1}
    (out / "bench_simulation.json").write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {out / 'bench_simulation.json'}")
    goal = rows[0]["real_time_factor"]
    print(f"goal (>= 200x for the first row): {goal:.0f}x -> {'met' if goal >= 200 else 'NOT met'}")
    return result


if __name__ == "__main__":
    main()
