"""Benchmark: the sweep runner's engines (local pool, Dask, Ray) on 1 and 2 workers, and the §5.2 cost.

Runs the same small set of Fig. 6 trials (6-DOF regulation, wrench policy; ``--duration`` s each)
on every engine and worker count into fresh folders, and reports per row: the engine's start-up
and shut-down time, the sweep's wall time, the throughput (trials per minute), the warm-up of a
worker (its first trial's extra time: imports, the compiled solver's cache), the dispatch overhead
per trial (((wall - start-up) x workers - the time the trials spent computing, as the workers
measured it) / trials: process start, scheduling, transfer, idle workers at the end) and the peak
resident memory of a trial (the kernel's VmHWM, reset before each trial).
``local`` with 1 worker runs in the sweep's own process (no pool).  Then it times whole §5.2 trials
(600 s) in this process on one core and projects the paper's 1000 poses x 2 models x 2 layouts on 2
workers.  On a shared machine compare rows of one run; the load average is recorded.

    python -m analysis.benchmarks.bench_sweep [--quick] [--trials 8] [--duration 120] [--out DIR]
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from analysis.common.runner import experiment_parser
from analysis.paper import fig6_model_comparison as fig6
from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.runs.sweep import load_records, make_executor, run_sweep

NAME = "bench_sweep"
ENGINES = ("local", "dask", "ray")
PAPER_TRIALS = 1000 * 2 * 2  # §5.2: 1000 poses x {continuous, discrete} x {2, 4 sources}


def _available(engine: str) -> bool:
    module = {"local": "os", "dask": "distributed", "ray": "ray"}[engine]
    try:
        __import__(module)
    except ImportError:
        return False
    return True


def engine_row(engine: str, workers: int, trials, folder: Path) -> dict:
    start = time.perf_counter()
    make_executor(engine, workers).close()
    startup = time.perf_counter() - start
    start = time.perf_counter()
    stats = run_sweep(trials, folder, executor=engine, workers=workers, progress=False)
    wall = time.perf_counter() - start
    records = load_records(folder)
    timings = [r["timing"] for r in records if r["timing"] and r["timing"]["wall_s"] is not None]
    compute = np.array([t["wall_s"] for t in timings])
    peaks = np.array([t["peak_rss_mb"] for t in timings], dtype=float)
    count = len(records)
    overhead = (max(wall - startup, 0.0) * workers - float(compute.sum())) / count
    median = float(np.median(compute))
    first = {}
    for t in sorted(timings, key=lambda t: t["started"]):
        first.setdefault((t["host"], t["pid"]), t["wall_s"])
    warm_up = float(np.mean([w - median for w in first.values()]))
    return {
        "engine": engine,
        "workers": workers,
        "trials": count,
        "failed": stats["failed"],
        "startup_and_shutdown_s": startup,
        "wall_s": wall,
        "throughput_trials_per_min": 60.0 * count / wall,
        "trial_compute_s_median": median,
        "worker_warm_up_s": warm_up,
        "overhead_per_trial_s": overhead,
        "peak_rss_mb_median": float(np.median(peaks)),
        "peak_rss_mb_max": float(peaks.max()),
    }


def paper_trial_cost(count: int, seed: int) -> dict:
    """Whole 600 s §5.2 trials in this process: wall and CPU seconds each."""
    trials = fig6.make_trials(max(1, count // 4 + (count % 4 > 0)), fig6.FULL_TRIAL_S, seed, 100.0)
    trials = trials[:count]
    walls, cpus = [], []
    for trial in trials:
        scenario = trial.resolve()[0]
        wall, cpu = time.perf_counter(), time.process_time()
        fig6.trial(scenario, **trial.kwargs)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return {
        "trials": len(trials),
        "wall_s_mean": float(np.mean(walls)),
        "cpu_s_mean": float(np.mean(cpus)),
        "configurations": [f"{t.labels['count']} sources, {t.labels['model']}" for t in trials],
    }


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, None, executor=False)
    parser.add_argument("--quick", action="store_true", help="4 trials of 30 s, 2 paper trials")
    parser.add_size("--trials", 4, 8, "trials per engine row")
    parser.add_size("--duration", 30.0, 120.0, "s per trial")
    parser.add_size("--paper-trials", 2, 4, "600 s trials timed")
    parser.add_argument("--engines", nargs="+", default=list(ENGINES), choices=ENGINES)
    args = parser.parse_args(argv)
    count, duration, paper_count = args.trials, args.duration, args.paper_trials
    load_before = os.getloadavg()
    poses = count // 4 + (count % 4 > 0)
    trials = fig6.make_trials(poses, duration, 11, min(fig6.SETTLED_HOLD_S, duration / 3))[:count]
    # Warm-up, untimed: imports and the compiled solver's cache land on no row.
    fig6.trial(trials[0].resolve()[0], **trials[0].kwargs)
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as scratch:
        for engine in args.engines:
            if not _available(engine):
                print(f"{engine}: not installed, skipped")
                continue
            for workers in (1, 2):
                row = engine_row(engine, workers, trials, Path(scratch) / f"{engine}_{workers}")
                rows.append(row)
                print(
                    f"{engine:5s} x{workers}: start+stop {row['startup_and_shutdown_s']:5.1f} s, "
                    f"wall {row['wall_s']:6.1f} s, {row['throughput_trials_per_min']:5.1f} "
                    f"trials/min, trial {row['trial_compute_s_median']:5.2f} s, warm-up "
                    f"{row['worker_warm_up_s']:4.1f} s/worker, overhead "
                    f"{row['overhead_per_trial_s']:+5.2f} s/trial, peak RSS "
                    f"{row['peak_rss_mb_max']:.0f} MB",
                    flush=True,
                )
    paper = paper_trial_cost(paper_count, 2024)
    # 2 workers on an otherwise idle 2-core machine: each core runs half the trials back to back
    # (CPU seconds stand for an idle core's wall seconds); the pool's start-up and each worker's
    # warm-up are paid once, so over 4000 trials they add well under a minute.
    projected = PAPER_TRIALS * paper["cpu_s_mean"] / 2.0
    print(
        f"§5.2 trial (600 s, in process): {paper['wall_s_mean']:.2f} s wall, "
        f"{paper['cpu_s_mean']:.2f} s CPU; {PAPER_TRIALS} trials on 2 idle workers: "
        f"{projected / 60:.0f} min projected (goal <= 60 min)"
    )
    result = {
        "trial": f"fig6 (6-DOF regulation, wrench policy), {duration:.0f} s simulated",
        "trials_per_row": count,
        "rows": rows,
        "paper_trial": paper,
        "paper_sweep_trials": PAPER_TRIALS,
        "paper_sweep_projected_min_on_2_idle_workers": projected / 60.0,
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "cpu_count": os.cpu_count(),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / f"{NAME}.json", result)
    print(f"wrote {args.out / f'{NAME}.json'}")
    return result


if __name__ == "__main__":
    main()
