"""Benchmark: cost of one world-wrench evaluation per truth model and object (one active source),
and of a first-use FEM response.

Peers in the same run: the FEM objects of the exact world (``fem.WorldObject`` through
``ObjectWrenchModel``: sample the dipole's field at the fit points, project on the modes, evaluate
the quadratic forms) for the library objects and the shipped shape scenarios' objects (cylinder,
open box, square frame, crossed bars), the exact copper sphere, and the same library objects as
Table 1 "fea" sphere lattices.  One evaluation = one object-source pair.  Each row gives the wall
time and the process's CPU time per evaluation (on a shared machine the CPU time moves less),
each timed after a pause that lets BLAS's threads, woken by the loading, go idle, and
one object's peers interleaved round by round (``_time_peers``).
Prints a table (with each FEM object's modes K, fit points Q, the compiled kernel's
multiply-adds 2 K 3Q + 12 K^2 and the bytes of its two matrices, which set its cost, and the rank
its forms F_k would need in a truncated eigen-decomposition, ``_form_ranks``) and writes
analysis/benchmarks/results/bench_fem_world.json.

Peers of the compiled path for the library objects: the world of superposition (all four
sources' phasors in one evaluation, ``ObjectWrenchModel.phasor_wrench``: the fields add before
they are projected, so the arrays are read once for four pairs; its time per pair); the numpy
path it replaced (``Response.numpy_wrench_and_residual`` after ``fem.phasors_from_rotating``: the reference the
kernel is tested against); the kernel alone (``fem_kernels.response_wrench``, without the world
model's per-call Python) on its float32 arrays and on the same arrays in float64; and the two
matrices read once and summed, the memory-traffic floor no evaluation that uses every entry can
go below.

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

import numba
import numpy as np

from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.physics import fem, fem_kernels, object_library, objects, shapes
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


POSITION = np.array([0.01, -0.02, 0.0])
#: Seconds to wait after loading a model before timing it (``_time``).
BLAS_SPIN_WAIT_S = 0.5


#: Rounds of ``_time_peers``: each peer's time is its best round.
ROUNDS = 5


def _time_peers(peers: dict, repeats: int) -> dict[str, tuple[float, float]]:
    """(wall s, CPU s) per ``model.wrench`` call of each peer: the best of ``ROUNDS`` rounds of
    ``repeats`` calls, the peers interleaved round by round (the host's speed drifts between
    rows; interleaved, the peers of one object see the same drift)."""
    commands = np.zeros(20)
    commands[4::5] = 15.0
    commands[3::5] = 1.0
    commands[0] = 40.0
    for model in peers.values():
        model.wrench(POSITION, np.eye(3), commands)  # loads the response
    # Loading ran BLAS: its idle threads spin on the other core for a while after, and would be
    # counted (CPU) and compete (wall).  The evaluation itself is single-threaded.
    time.sleep(BLAS_SPIN_WAIT_S)
    best = dict.fromkeys(peers, (np.inf, np.inf))
    for _ in range(ROUNDS):
        for key, model in peers.items():
            wall, cpu = time.perf_counter(), time.process_time()
            for _ in range(repeats):
                model.wrench(POSITION, np.eye(3), commands)
            wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
            best[key] = (min(best[key][0], wall / repeats), min(best[key][1], cpu / repeats))
        time.sleep(BLAS_SPIN_WAIT_S)  # the numpy path (last) woke BLAS's threads
    return best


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


#: Relative tolerance of the rank count: eigenvalues of F_k dropped while the sum of their |l|
#: stays within this share of the largest |l| (a wrench moves by at most |d|^2 x that sum).
RANK_TOLERANCES = (1e-2, 1e-3)


def _form_ranks(response) -> dict:
    """Per tolerance, the fewest eigenpairs of each Hermitian form F_k (force, torque) whose
    dropped |eigenvalues| sum to at most the tolerance x the largest: the rank a truncated
    eigen-decomposition w_k = sum_r l_r |u_r^H d|^2 would need (the largest over the six)."""
    ranks = {}
    for tolerance in RANK_TOLERANCES:
        needed = []
        for form in np.concatenate([response.force, response.torque]):
            magnitudes = np.sort(np.abs(np.linalg.eigvalsh(form)))  # ascending
            dropped = np.cumsum(magnitudes) <= tolerance * magnitudes[-1]
            needed.append(int(len(magnitudes) - dropped.sum()))
        ranks[f"{tolerance:g}"] = max(needed)
    return ranks


def _size(response) -> dict:
    modes, points = int(response.force.shape[1]), len(response.fit_points)
    _, projector, forms = response.compiled_arrays()
    return {
        "modes": modes,
        "fit_points": points,
        "kernel_multiply_adds": 2 * modes * 3 * points + 12 * modes * modes,
        "kernel_array_bytes": int(projector.nbytes + forms.nbytes),
        "form_rank": _form_ranks(response),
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


class _SuperposedPerPair:
    """The FEM world of superposition (``ObjectWrenchModel.phasor_wrench``): all four sources'
    phasors at once, so one evaluation serves four object-source pairs (the fields add before
    the projection); timed per call, reported per pair."""

    PAIRS = len(SOURCES)

    def __init__(self, model):
        self.model = model
        rng = np.random.default_rng(0)
        shape = (self.PAIRS, 3)
        self.phasors = 10.0 * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape))

    def wrench(self, position, rotation, commands):
        return self.model.phasor_wrench(position, rotation, self.phasors, 15.0)


class _KernelOnly:
    """``fem_kernels.response_wrench`` of the first source alone (no world-model Python around
    it), on the response's kernel arrays (float32), or with ``float64`` the same kernel on those
    arrays in float64 (what float32 storage saves)."""

    def __init__(self, model, float64: bool = False):
        arrays = model._fem.response_at(15.0).compiled_arrays()
        self.arrays = (
            tuple(np.ascontiguousarray(a, dtype=float) for a in arrays) if float64 else arrays
        )
        self.phasor = fem.phasors_from_rotating([0.0, 0.0, 1.0], 40.0)
        self.sources = np.ascontiguousarray(SOURCES[:1])
        self.out = np.empty(6)

    def wrench(self, position, rotation, commands):
        fem_kernels.response_wrench(
            position, rotation, self.sources, self.phasor, *self.arrays, 0.0, self.out
        )
        return self.out


@numba.njit(cache=True, fastmath=True)
def _sum_entries(matrix):
    total = np.float32(0.0)
    for k in range(matrix.shape[0]):
        for p in range(matrix.shape[1]):
            total += matrix[k, p]
    return total


@numba.njit(cache=True)
def _read_once(projector, forms):
    """Every entry of the kernel's two matrices read once (summed): no evaluation reads less."""
    return _sum_entries(projector) + _sum_entries(forms)


class _StreamFloor:
    """The kernel arrays read once and nothing else: the memory-traffic floor of an evaluation."""

    def __init__(self, model):
        _, self.projector, self.forms = model._fem.response_at(15.0).compiled_arrays()

    def wrench(self, position, rotation, commands):
        return _read_once(self.projector, self.forms)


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
    rows.update(
        _time_peers(
            {"copper_sphere exact": ObjectWrenchModel(sphere, SOURCES, "exact")}, args.repeats
        )
    )
    for name in object_library.LIBRARY_NAMES:
        body = object_library.library_object(name)
        model = ObjectWrenchModel(body, SOURCES, "exact", library_name=name)
        peers = {
            f"{name} exact (FEM)": model,
            f"{name} exact (FEM, superposed, per pair)": _SuperposedPerPair(model),
            f"{name} exact (FEM, kernel alone)": _KernelOnly(model),
            f"{name} exact (FEM, kernel alone, float64)": _KernelOnly(model, float64=True),
            f"{name} exact (FEM, arrays read once)": _StreamFloor(model),
            f"{name} fea lattice": ObjectWrenchModel(body, SOURCES, "fea"),
            # Last in each round: its BLAS products wake threads that spin on the other core.
            f"{name} exact (FEM, numpy path)": _NumpyPath(model),
        }
        timed = _time_peers(peers, args.repeats)
        superposed = f"{name} exact (FEM, superposed, per pair)"
        timed[superposed] = tuple(t / _SuperposedPerPair.PAIRS for t in timed[superposed])
        rows.update(timed)
        sizes[name] = _size(model._fem.response_at(15.0))
    shape_peers = {}
    for name in SHAPE_SCENARIOS:
        scenario = load_scenario(name)
        body = scenario_build.rigid_object(scenario)
        model = scenario_build.world_wrench_model(scenario, body, SOURCES)
        shape_peers[f"{name} exact (FEM)"] = model
        sizes[name] = _size(model._fem.response_at(15.0))
    rows.update(_time_peers(shape_peers, args.repeats))
    print(f"{'world model':48s} {'us wall':>10s} {'us CPU':>10s}")
    for key, (wall, cpu) in rows.items():
        print(f"{key:48s} {wall * 1e6:10.1f} {cpu * 1e6:10.1f}")
    for name, size in sizes.items():
        print(
            f"{name:40s} K = {size['modes']}, Q = {size['fit_points']}, "
            f"{size['kernel_multiply_adds']} multiply-adds, "
            f"{size['kernel_array_bytes'] / 1e6:.2f} MB of arrays, form rank {size['form_rank']}"
        )
    result = {
        "microseconds_per_evaluation": {k: round(v[0] * 1e6, 2) for k, v in rows.items()},
        "cpu_microseconds_per_evaluation": {k: round(v[1] * 1e6, 2) for k, v in rows.items()},
        "fem_sizes": sizes,
        "load_average_1min": round(os.getloadavg()[0], 2),
        "cpu_count": os.cpu_count(),
    }
    atomic_write_json(RESULTS, result)
    return result


if __name__ == "__main__":
    main()
