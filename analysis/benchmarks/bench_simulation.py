"""Benchmark: simulated seconds per wall second of whole closed-loop trials (the speed goal).

The goals: a 2400 s square trial in the tank with the inverse-dynamics controller at >= 200x real
time on one core, then >= 400x and the adaptive one >= 300x.  Peers in the same run:
the wrench policy, the Pham-2021 discrete baseline, the adaptive estimator on, the Table-1 ("fea")
world instead of the exact sphere, and a 6-DOF regulation with 4 sources, so that a regression shows
against its neighbours.  Each row reports wall and CPU (process) time: on a shared machine the CPU
time is the steadier of the two; the load average is recorded.

    python -m analysis.benchmarks.bench_simulation [--duration 2400] [--quick] [--out DIR]
    python -m analysis.benchmarks.bench_simulation --baseline OTHER_TREE [--seeds 3] [--cases 0,3,5]

``--baseline``: before/after in the same run.  Every (case, seed) runs once in this tree and once
in OTHER_TREE (e.g. ``git worktree add /tmp/before <commit>``), each in its own fresh process
(``PYTHONPATH`` = that tree), the two trees alternating so that a change of the machine's load
falls on both; the table compares their CPU times and the trials' metrics (mean and max tracking
error, the summary's saturation fraction), which a pure speed-up leaves within the seeds' spread.
Writes ``bench_simulation_ab.json``.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import time
from pathlib import Path

from analysis.common.results import ROOT, write_json, write_outputs
from analysis.common.runner import experiment_parser, run_in_tree
from analysis.paper import fig6_model_comparison as fig6
from eddy_drake.diagrams.simulation import run_simulation
from eddy_drake.runs.summary import collect_logs, summarize
from eddy_drake.scenario.loading import load_scenario

CASES = [
    ("tank, inverse dynamics (goal)", "square_copper_tank", ""),
    ("tank, wrench policy", "square_copper_tank", "controller: {policy: wrench}"),
    ("tank, discrete Pham-2021 model", "square_copper_tank", "controller: {model: discrete}"),
    (
        "tank, inverse dynamics + adaptive estimator",
        "square_copper_tank",
        "estimator: {enabled: true, initial_radius: 0.01}",
    ),
    (
        "tank, inverse dynamics, Table-1 world (fea)",
        "square_copper_tank",
        "object: {truth_model: fea}",
    ),
    ("6-DOF regulation, 4 sources, adaptive", "regulate_6dof_4_sources", ""),
    # One trial of §5.2 (Fig. 6: known sphere, 4 sources, continuous model, one fixed pose): the
    # unit of the 1000-pose sweep (analysis/paper/fig6_model_comparison.py).
    (
        "6-DOF §5.2 trial (Fig. 6), 4 sources, continuous",
        "regulate_6dof_4_sources",
        fig6.scenario_text(4, "continuous", [0.02, -0.015, 0.01], [0.3, -0.2, 0.4], 600.0),
    ),
]


#: One trial in a fresh process of either tree: only APIs both trees have (run_simulation,
#: summarize), so any earlier commit can be the baseline.  Prints one JSON line.
_ONE_TRIAL = """
import json, sys, time
from eddy_drake.runs.summary import collect_logs, summarize
from eddy_drake.diagrams.simulation import run_simulation
from eddy_drake.scenario.loading import load_scenario
name, text, duration, seed = sys.argv[1], sys.argv[2] or None, float(sys.argv[3]), int(sys.argv[4])
run_simulation(load_scenario(name), duration_s=5.0)  # warm-up: imports, numba caches
scenario = load_scenario(name, scenario_text=text)
scenario.simulation.seed = seed
start, cpu_start = time.perf_counter(), time.process_time()
run = run_simulation(scenario, duration_s=duration)
wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
summary = summarize(scenario, run, collect_logs(run))
keys = ("mean_position_error_m", "max_position_error_m", "mean_orientation_error_rad",
        "saturation_fraction", "completed")
print(json.dumps({"simulated_s": run.end_time, "wall_s": wall, "cpu_s": cpu,
                  **{k: summary.get(k) for k in keys}}))
"""
METRICS = ("mean_position_error_m", "max_position_error_m", "mean_orientation_error_rad")


def _one_trial(tree: Path, name: str, text: str, duration: float, seed: int) -> dict:
    output = run_in_tree(
        tree, _ONE_TRIAL, name, text, str(duration), str(seed), what=f"trial {name}"
    )
    return json.loads(output.strip().splitlines()[-1])


def _spread(values) -> dict:
    values = [v for v in values if v is not None]
    if not values:
        return {"mean": None, "min": None, "max": None}
    return {"mean": statistics.fmean(values), "min": min(values), "max": max(values)}


def compare(baseline: Path, duration: float, seeds: int, cases: list[int], out: Path) -> dict:
    """Before (``baseline``) / after (this tree) in the same run; see the module docstring."""
    here = ROOT
    trees = {"this": here, "baseline": Path(baseline).resolve()}
    load_before = os.getloadavg()
    runs = []
    for index in cases:
        label, name, text = CASES[index]
        for seed in range(seeds):
            order = ("this", "baseline") if seed % 2 == 0 else ("baseline", "this")
            for tree in order:
                scenario = load_scenario(name)
                trial = (
                    duration if scenario.dof == 3 else min(duration, scenario.simulation.duration_s)
                )
                row = _one_trial(trees[tree], name, text, trial, seed)
                row.update(case=label, tree=tree, seed=seed, load_average=os.getloadavg()[0])
                row["cpu_real_time_factor"] = row["simulated_s"] / row["cpu_s"]
                runs.append(row)
                print(
                    f"{label:45s} {tree:8s} seed {seed}: {row['cpu_s']:6.2f} s CPU "
                    f"({row['cpu_real_time_factor']:4.0f}x CPU, {row['simulated_s'] / row['wall_s']:4.0f}x "
                    f"wall) err {1e3 * row['mean_position_error_m']:.3f} mm",
                    flush=True,
                )
    summary = []
    for index in cases:
        label = CASES[index][0]
        entry = {"case": label}
        for tree in trees:
            rows = [r for r in runs if r["case"] == label and r["tree"] == tree]
            entry[tree] = {
                "cpu_s": _spread([r["cpu_s"] for r in rows]),
                "cpu_real_time_factor": _spread([r["cpu_real_time_factor"] for r in rows]),
                **{key: _spread([r[key] for r in rows]) for key in METRICS},
            }
        entry["cpu_speed_up"] = entry["baseline"]["cpu_s"]["mean"] / entry["this"]["cpu_s"]["mean"]
        summary.append(entry)
        print(
            f"{label:45s} CPU {entry['baseline']['cpu_s']['mean']:.2f} -> "
            f"{entry['this']['cpu_s']['mean']:.2f} s ({entry['cpu_speed_up']:.2f}x); "
            f"{entry['this']['cpu_real_time_factor']['mean']:.0f}x real time (CPU)"
        )
    result = {
        "duration_s": duration,
        "seeds": seeds,
        "trees": {k: str(v) for k, v in trees.items()},
        "commits": {k: _commit(v) for k, v in trees.items()},
        "summary": summary,
        "runs": runs,
        "cores_used": 1,
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
    }
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "bench_simulation_ab.json", result, indent=2)
    print(f"wrote {out / 'bench_simulation_ab.json'} (load average {load_before[0]:.1f})")
    return result


def _commit(tree: Path) -> str | None:
    done = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=tree, capture_output=True, text=True, check=False
    )
    dirty = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=no"],
        cwd=tree,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        return None
    return done.stdout.strip() + (" (uncommitted changes)" if dirty.stdout.strip() else "")


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, None, executor=False)
    parser.add_argument("--duration", type=float, default=2400.0)
    parser.add_argument("--quick", action="store_true", help="300 s trials")
    parser.add_argument("--baseline", type=Path, default=None, help="a tree to compare against")
    parser.add_argument("--seeds", type=int, default=1, help="seeds per case (with --baseline)")
    parser.add_argument(
        "--cases", default=None, help="comma-separated case indices (with --baseline; default all)"
    )
    args = parser.parse_args(argv)
    duration = 300.0 if args.quick else args.duration
    if args.baseline is not None:
        cases = [int(c) for c in args.cases.split(",")] if args.cases else list(range(len(CASES)))
        return compare(args.baseline, duration, args.seeds, cases, Path(args.out))
    rows = []
    load_before = os.getloadavg()
    # Warm-up, untimed: imports, numba's compiled-solver cache and first-call costs would otherwise
    # land on whichever row runs first.
    run_simulation(load_scenario(CASES[0][1]), duration_s=5.0)
    for label, name, text in CASES:
        scenario = load_scenario(name, scenario_text=text or None)
        trial = duration if scenario.dof == 3 else min(duration, scenario.simulation.duration_s)
        start, cpu_start = time.perf_counter(), time.process_time()
        run = run_simulation(scenario, duration_s=trial)
        wall = time.perf_counter() - start
        cpu = time.process_time() - cpu_start
        summary = summarize(scenario, run, collect_logs(run))
        rows.append(
            {
                "case": label,
                "simulated_s": run.end_time,
                "wall_s": wall,
                "real_time_factor": run.end_time / wall,
                "cpu_s": cpu,
                "cpu_real_time_factor": run.end_time / cpu,
                "solve_ms_median": summary["solve_ms_median"],
                "mean_position_error_mm": 1e3 * summary["mean_position_error_m"],
                "completed": summary["completed"],
            }
        )
        print(
            f"{label:45s} {run.end_time:7.0f} s sim {wall:7.1f} s wall "
            f"{run.end_time / wall:7.0f}x ({run.end_time / cpu:4.0f}x CPU)  solve {summary['solve_ms_median'] or float('nan'):.2f} ms "
            f"err {rows[-1]['mean_position_error_mm']:.2f} mm",
            flush=True,
        )
    result = {
        "duration_s": duration,
        "cases": rows,
        "cores_used": 1,
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
    }
    write_outputs(args.out, "bench_simulation", result, indent=2)
    print(f"load average before {load_before[0]:.1f}")
    for label, row, target in [
        ("first goal: first row >= 200x", rows[0], 200),
        ("second goal: first row >= 400x", rows[0], 400),
        ("second goal: adaptive row >= 300x", rows[3], 300),
    ]:
        best = max(row["real_time_factor"], row["cpu_real_time_factor"])
        print(
            f"{label}: {row['real_time_factor']:.0f}x wall, {row['cpu_real_time_factor']:.0f}x CPU -> "
            f"{'met' if best >= target else 'NOT met'}"
        )
    return result


if __name__ == "__main__":
    main()
