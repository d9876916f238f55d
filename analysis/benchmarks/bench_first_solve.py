"""Benchmark: the first Eqs. 17-18 solve of a fresh process (the goal: <= 2 s).

Each row is a new Python process that imports ``eddy_drake.control.inverse``, builds a model and times its
first ``solve`` (and, separately, the import); rows in the same run share the host's load:

* the default kernel (``kernel_origin`` "ahead-of-time" when the install built
  ``eddy_drake.control._inverse_aot``, else "jit");
* numba's JIT with an empty cache (``NUMBA_CACHE_DIR`` a new directory): what a fresh install
  costs without the ahead-of-time module;
* numba's JIT again with that cache filled;
* optionally (``--demo``) the wall time of ``eddy-drake demo --duration 10`` with each of the three.

``--fresh-install`` first clones this repository's HEAD into a temporary directory, makes a venv
there (``--system-site-packages``, so that the big wheels are not installed again) and runs
``pip install -e .`` in it (timed), then measures with that venv's python: the new user's case.

    python analysis/benchmarks/bench_first_solve.py [--quick] [--demo] [--fresh-install] [--out DIR]

Writes DIR/bench_first_solve.json (default analysis/results) and prints a table.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from analysis.common.results import ROOT
from analysis.common.runner import experiment_parser
from eddy_drake.common.atomic_io import atomic_write_json

FIRST_SOLVE = """
import json, sys, time
started = time.perf_counter()
import numpy as np
from eddy_drake.control import inverse
from eddy_drake.physics.sources import equidistant_layout
model = inverse.InverseModel(equidistant_layout(4, 0.1).positions, np.ones(6))
imported = time.perf_counter()
result = inverse.solve(model, np.zeros(3), [1e-4, 0, 0, 0, 0, 1e-6], 0.02, 5.8e7)
solved = time.perf_counter()
second = inverse.solve(model, np.zeros(3), [2e-4, 0, 0, 0, 0, 1e-6], 0.02, 5.8e7)
print(json.dumps({
    "import_s": imported - started,
    "first_solve_s": solved - imported,
    "second_solve_s": time.perf_counter() - solved,
    "kernel_origin": inverse.kernel_origin,
    "numba_imported": "numba" in sys.modules,
    "relative_cost": result.cost / result.target_cost,
    "module": inverse.__file__,
}))
"""


def _environment(**variables) -> dict:
    # The measured interpreter must import the package it was installed with, not this checkout.
    environment = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    environment.update({key: value for key, value in variables.items() if value is not None})
    return environment


def first_solve(python: str, cwd: Path, environment: dict) -> dict:
    started = time.perf_counter()
    output = subprocess.run(
        [python, "-c", FIRST_SOLVE],
        env=environment,
        cwd=cwd,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    row = json.loads(output.strip().splitlines()[-1])
    row["process_s"] = time.perf_counter() - started
    return row


def demo_seconds(python: str, cwd: Path, environment: dict) -> float:
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        subprocess.run(
            [python, "-m", "eddy_drake.cli.main", "demo", "--duration", "10", "--out", out],
            env=environment,
            cwd=cwd,
            check=True,
            capture_output=True,
        )
        return time.perf_counter() - started


def fresh_install(workdir: Path) -> tuple[str, Path, float]:
    """Clone HEAD, make a venv, ``pip install -e .``; returns (python, clone, install seconds)."""
    clone = workdir / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    venv = workdir / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    python = str(venv / "bin" / "python")
    started = time.perf_counter()
    subprocess.run(
        [python, "-m", "pip", "install", "-q", "-e", "."],
        cwd=clone,
        env=_environment(),
        check=True,
    )
    return python, clone, time.perf_counter() - started


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, None, executor=False)
    parser.add_argument("--quick", action="store_true", help="one process per row (default 3)")
    parser.add_argument("--demo", action="store_true", help="also time `eddy-drake demo`")
    parser.add_argument("--fresh-install", action="store_true", help="clone + venv + pip first")
    args = parser.parse_args(argv)
    repeats = 1 if args.quick else 3
    load_before = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    with tempfile.TemporaryDirectory() as workdir:
        workdir = Path(workdir)
        install_s = None
        if args.fresh_install:
            python, cwd, install_s = fresh_install(workdir)
            print(f"fresh clone + venv + pip install -e . : {install_s:.1f} s")
        else:
            python, cwd = sys.executable, ROOT
        rows = []
        for repeat in range(repeats):
            cache = workdir / f"numba_cache_{repeat}"
            cases = [
                ("default (ahead-of-time if built)", {}),
                ("numba JIT, empty cache", {"EDDY_DRAKE_INVERSE_KERNEL": "jit"}),
                ("numba JIT, cache filled", {"EDDY_DRAKE_INVERSE_KERNEL": "jit"}),
            ]
            for label, variables in cases:
                environment = _environment(NUMBA_CACHE_DIR=str(cache), **variables)
                row = {"case": label, "repeat": repeat, **first_solve(python, cwd, environment)}
                if args.demo:
                    # the JIT's cache is filled by now, so an empty-cache demo needs its own
                    if label == "numba JIT, empty cache":
                        environment["NUMBA_CACHE_DIR"] = str(workdir / f"demo_cache_{repeat}")
                    row["demo_10s_wall_s"] = demo_seconds(python, cwd, environment)
                rows.append(row)
    summary = {}
    for label in dict.fromkeys(row["case"] for row in rows):
        mine = [row for row in rows if row["case"] == label]
        summary[label] = {
            key: sorted(row[key] for row in mine)[len(mine) // 2]
            for key in ("import_s", "first_solve_s", "process_s", "demo_10s_wall_s")
            if key in mine[0]
        }
        summary[label]["kernel_origin"] = mine[0]["kernel_origin"]
    print(f"\n{'case':36s} {'origin':>14s} {'import s':>9s} {'first solve s':>14s} {'demo s':>8s}")
    for label, row in summary.items():
        demo = f"{row['demo_10s_wall_s']:8.2f}" if "demo_10s_wall_s" in row else f"{'-':>8s}"
        print(
            f"{label:36s} {row['kernel_origin']:>14s} {row['import_s']:9.3f} "
            f"{row['first_solve_s']:14.3f} {demo}"
        )
    default = summary["default (ahead-of-time if built)"]
    report = {
        "description": "first inverse.solve of a fresh process (median of the repeats)",
        "fresh_install": args.fresh_install,
        "install_s": install_s,
        "repeats": repeats,
        # the host's 1-minute load average around the run (other processes share the cores)
        "load_average_before_after": [
            load_before,
            os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        ],
        "python": platform.python_version(),
        "summary": summary,
        "rows": rows,
        "goal_first_solve_at_most_2_s": default["first_solve_s"] + default["import_s"] <= 2.0,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "bench_first_solve.json"
    atomic_write_json(path, report)
    print(f"goal (import + first solve <= 2 s): {report['goal_first_solve_at_most_2_s']}")
    print(f"wrote {path}")
    return report


if __name__ == "__main__":
    main()
