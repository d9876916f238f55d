"""Runs an experiment's independent trials on a few worker processes, printing progress.

PERF_NOTES: a process pool (each worker builds its own diagram) is ~1.8x faster than serial on two
cores; a thread pool with Python systems is slower. ``workers == 1`` runs in this process.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor


def run_trials(
    run_trial: Callable[[dict], dict],
    jobs: list[dict],
    workers: int,
    describe: Callable[[dict], str],
) -> list[dict]:
    """``[run_trial(job) for job in jobs]`` on ``workers`` processes, in order, with a progress line
    per finished trial (``describe(result)`` and the wall time so far)."""
    started = time.perf_counter()
    results = []
    pool = ProcessPoolExecutor(max_workers=workers) if workers > 1 else None
    iterator = pool.map(run_trial, jobs) if pool else map(run_trial, jobs)
    try:
        for k, result in enumerate(iterator, 1):
            results.append(result)
            print(
                f"  {k}/{len(jobs)} {describe(result)} ({time.perf_counter() - started:.0f} s wall)",
                flush=True,
            )
    finally:
        if pool is not None:
            pool.shutdown()
    return results
