"""Benchmark: cost of one world-wrench evaluation per truth model and object (one active source).

Peers in the same run: the FEM objects of the exact world (``fem.WorldObject`` through
``ObjectWrenchModel``: sample the dipole's field at the fit points, project on the modes, evaluate
the quadratic forms), the exact copper sphere, and the same library objects as Table 1 "fea"
sphere lattices.  One evaluation = one object-source pair.  Prints a table (with each FEM object's
modes K and fit points Q, which set its cost) and writes analysis/benchmarks/results/bench_fem_world.json.

    python -m analysis.benchmarks.bench_fem_world [--repeats N]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.physics import object_library, objects
from eddy_drake.physics.world import ObjectWrenchModel

RESULTS = Path(__file__).with_name("results") / "bench_fem_world.json"
SOURCES = np.array(
    [[0.10, 0.10, -0.08], [-0.10, 0.10, -0.08], [-0.10, -0.10, -0.08], [0.10, -0.10, -0.08]]
)


def _time(model, repeats: int) -> float:
    commands = np.zeros(20)
    commands[4::5] = 15.0
    commands[3::5] = 1.0
    commands[0] = 40.0
    position = np.array([0.01, -0.02, 0.0])
    model.wrench(position, np.eye(3), commands)  # loads the response
    start = time.perf_counter()
    for _ in range(repeats):
        model.wrench(position, np.eye(3), commands)
    return (time.perf_counter() - start) / repeats


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=500)
    args = parser.parse_args(argv)
    rows = {}
    sizes = {}
    sphere = objects.single_sphere("copper", 0.02)
    rows["copper_sphere exact"] = _time(ObjectWrenchModel(sphere, SOURCES, "exact"), args.repeats)
    for name in object_library.LIBRARY_NAMES:
        body = object_library.library_object(name)
        model = ObjectWrenchModel(body, SOURCES, "exact", library_name=name)
        rows[f"{name} exact (FEM)"] = _time(model, args.repeats)
        result = model._fem.response_at(15.0)
        sizes[name] = {"modes": int(result.force.shape[1]), "fit_points": len(result.fit_points)}
        rows[f"{name} fea lattice"] = _time(ObjectWrenchModel(body, SOURCES, "fea"), args.repeats)
    print(f"{'world model':40s} {'us / evaluation':>16s}")
    for key, seconds in rows.items():
        print(f"{key:40s} {seconds * 1e6:16.1f}")
    for name, size in sizes.items():
        print(f"{name:40s} K = {size['modes']}, Q = {size['fit_points']}")
    result = {
        "microseconds_per_evaluation": {k: round(v * 1e6, 2) for k, v in rows.items()},
        "fem_sizes": sizes,
        "load_average_1min": round(os.getloadavg()[0], 2),
    }
    atomic_write_json(RESULTS, result)
    return result


if __name__ == "__main__":
    main()
