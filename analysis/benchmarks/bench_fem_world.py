"""Benchmark: cost of one world-wrench evaluation per truth model and object (one active source),
and of a first-use FEM response.

Peers in the same run: the FEM objects of the exact world (``fem.WorldObject`` through
``ObjectWrenchModel``: sample the dipole's field at the fit points, project on the modes, evaluate
the quadratic forms) for the library objects and the shipped shape scenarios' objects (cylinder,
open box, square frame, crossed bars), the exact copper sphere, and the same library objects as
Table 1 "fea" sphere lattices.  One evaluation = one object-source pair.  Prints a table (with each
FEM object's modes K and fit points Q, which set its cost) and writes
analysis/benchmarks/results/bench_fem_world.json.

The numpy path that the compiled kernel replaced (``Response.numpy_wrench_and_residual`` after
``fem.phasors_from_rotating``) runs as a peer for the library objects.

``--first-use NAME ...`` instead computes the named objects' responses (library names or shipped
scenario names) from scratch, as a first use does, and writes the wall time, the CPU time and the
mesh size of each to analysis/benchmarks/results/bench_fem_first_use.json (minutes of CPU each).

    python -m analysis.benchmarks.bench_fem_world [--repeats N] [--first-use NAME ...]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.physics import fem, object_library, objects, shapes
from eddy_drake.physics.world import ObjectWrenchModel
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario

RESULTS = Path(__file__).with_name("results") / "bench_fem_world.json"
FIRST_USE_RESULTS = RESULTS.with_name("bench_fem_first_use.json")
#: The shipped scenarios of each shape kind: their objects are FEM peers of the library's.
SHAPE_SCENARIOS = (
    "square_cylinder_tank",
    "square_open_box_tank",
    "square_frame_tank",
    "square_crossed_bars_tank",
)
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


def _conductor(name: str):
    """(shape, conductivity) of a library object or of a shipped scenario's object."""
    conductor = fem.library_conductor(name)
    if conductor is None:
        conductor = scenario_build.world_conductor(load_scenario(name))
    return conductor


def _first_use(name: str) -> dict:
    """One response computed from scratch (a temporary cache), as the world's first use does."""
    shape, sigma = _conductor(name)
    degree = fem.world_degree(shape)
    with tempfile.TemporaryDirectory() as folder:
        previous = os.environ.get("EDDY_DRAKE_FEM_CACHE")
        os.environ["EDDY_DRAKE_FEM_CACHE"] = folder
        try:
            wall, cpu = time.perf_counter(), time.process_time()
            # The solver itself: ``fem.response`` would read the shipped file.
            result = fem.Solver(shape, sigma, 15.0, fem.DEFAULT_MESH).response(degree)
            wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        finally:
            if previous is None:
                os.environ.pop("EDDY_DRAKE_FEM_CACHE")
            else:
                os.environ["EDDY_DRAKE_FEM_CACHE"] = previous
    return {
        "wall_seconds": round(wall, 1),
        "cpu_seconds": round(cpu, 1),
        "degree": degree,
        "basis_fields": fem.basis_size(degree),
        "dofs": result.metadata.get("dofs"),
        "elements": result.metadata.get("elements"),
        "bounding_radius_m": round(shapes.bounding_radius(shape), 4),
        "threads": os.environ.get("EDDY_DRAKE_FEM_THREADS", "1") != "0",
    }


class _NumpyPath:
    """The world's FEM wrench through the numpy evaluation (the compiled kernel's peer)."""

    def __init__(self, model):
        self.model = model

    def wrench(self, position, rotation, commands):
        world = self.model._fem
        total = np.zeros(6)
        rows = commands.reshape(-1, 5)
        for source in np.flatnonzero(rows[:, 0] > 0.0):
            phasor = fem.phasors_from_rotating(rows[source, 1:4], rows[source, 0])
            total += world.response_at(rows[source, 4]).numpy_wrench_and_residual(
                position, rotation, SOURCES[source : source + 1], phasor
            )[0]
        return total


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=500)
    parser.add_argument(
        "--first-use", nargs="+", default=[], metavar="NAME", help="library or scenario names"
    )
    args = parser.parse_args(argv)
    if args.first_use:
        first_use = {}
        for name in args.first_use:
            first_use[name] = _first_use(name)
            print(f"first use {name:30s} {first_use[name]}")
        result = {
            "first_use": first_use,
            "load_average_1min": round(os.getloadavg()[0], 2),
            "cpu_count": os.cpu_count(),
        }
        atomic_write_json(FIRST_USE_RESULTS, result)
        return result
    rows = {}
    sizes = {}
    sphere = objects.single_sphere("copper", 0.02)
    rows["copper_sphere exact"] = _time(ObjectWrenchModel(sphere, SOURCES, "exact"), args.repeats)
    for name in object_library.LIBRARY_NAMES:
        body = object_library.library_object(name)
        model = ObjectWrenchModel(body, SOURCES, "exact", library_name=name)
        rows[f"{name} exact (FEM)"] = _time(model, args.repeats)
        rows[f"{name} exact (FEM, numpy path)"] = _time(_NumpyPath(model), args.repeats)
        result = model._fem.response_at(15.0)
        sizes[name] = {"modes": int(result.force.shape[1]), "fit_points": len(result.fit_points)}
        rows[f"{name} fea lattice"] = _time(ObjectWrenchModel(body, SOURCES, "fea"), args.repeats)
    for name in SHAPE_SCENARIOS:
        scenario = load_scenario(name)
        body = scenario_build.rigid_object(scenario)
        model = scenario_build.world_wrench_model(scenario, body, SOURCES)
        rows[f"{name} exact (FEM)"] = _time(model, args.repeats)
        result = model._fem.response_at(15.0)
        sizes[name] = {"modes": int(result.force.shape[1]), "fit_points": len(result.fit_points)}
    print(f"{'world model':48s} {'us / evaluation':>16s}")
    for key, seconds in rows.items():
        print(f"{key:48s} {seconds * 1e6:16.1f}")
    for name, size in sizes.items():
        print(f"{name:40s} K = {size['modes']}, Q = {size['fit_points']}")
    result = {
        "microseconds_per_evaluation": {k: round(v * 1e6, 2) for k, v in rows.items()},
        "fem_sizes": sizes,
        "load_average_1min": round(os.getloadavg()[0], 2),
        "cpu_count": os.cpu_count(),
    }
    atomic_write_json(RESULTS, result)
    return result


if __name__ == "__main__":
    main()
