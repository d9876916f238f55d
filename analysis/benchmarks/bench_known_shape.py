"""Benchmark: the known-shape inverse (``controller.object_model: response``) against the sphere's.

In one process, single-threaded (BLAS threads off), on the same random states of the tank (the
four tank sources, the object within 4 cm of the centre at a random yaw, the inverse-dynamics
policy of the square task, desired accelerations from reachable to far beyond), per solve:

* sphere, one at a time: ``inverse.solve_command`` (the controller's path: Eqs. 2-16 of the copper
  sphere, r = 2 cm, Table 1 "experiment");
* sphere, superposed: ``superposition_inverse`` on ``superposition.ExactSphereModel`` (forms
  included);
* response, one at a time: ``response_inverse.KnownShapeInverse.one_source``, split into the
  model (``ResponseWrenchModel.rotating_forms``: the forms at the pose) and the solve
  (``response_inverse.solve``);
* response, superposed: ``KnownShapeInverse.superposed`` (``wrench_matrices`` + the superposition
  inverse), split the same way;

for the library objects the sphere model fails on (the frame, the thin box, the 40 g iron box).
Each method runs five times per state and keeps the fastest run (scheduler noise).  The one-source
response solve is also compared with a dense search (``DENSE`` axes per source, the strength in
closed form): the share of states within 1e-4 (cost units of ||y||^2) of it or better.

Usage: ``python -m analysis.benchmarks.bench_known_shape [--quick] [--cases N] [--out DIR]``;
writes ``bench_known_shape.json`` and prints a table.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from analysis.common.results import write_json  # noqa: E402
from analysis.common.runner import experiment_parser, print_table  # noqa: E402
from eddy_drake.common import rotations  # noqa: E402
from eddy_drake.control import inverse, response_inverse, superposition_inverse  # noqa: E402
from eddy_drake.physics import fem, object_library, superposition  # noqa: E402
from eddy_drake.physics.objects import sphere_mass_matrix_diagonal  # noqa: E402
from eddy_drake.physics.sources import OmnimagnetLimits, tank_layout  # noqa: E402

NAME = "bench_known_shape"
OBJECTS = ("aluminum_structure", "aluminum_box", "aluminum_box_iron_40g")
WEIGHTS = np.array([1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3])  # Eq. 18's Q of the square task
MAX_DIPOLE = 40.0
REPEATS = 5
DENSE = 20000
TOLERANCE = 1e-4


def best_time(function, *arguments):
    """(fastest wall time in ms of ``REPEATS`` calls, the last result)."""
    best = np.inf
    for _ in range(REPEATS):
        started = time.perf_counter()
        result = function(*arguments)
        best = min(best, time.perf_counter() - started)
    return 1e3 * best, result


def random_states(rng, count):
    """(position (3,), rotation (3, 3), acceleration (6,)) per state."""
    states = []
    for _ in range(count):
        yaw = rng.uniform(-np.pi, np.pi)
        quaternion = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
        position = np.append(rng.uniform(-0.04, 0.04, 2), 0.0)
        scale = 10.0 ** rng.uniform(-6.0, -3.0)  # m/s^2: reachable to far beyond
        acceleration = scale * rng.normal(size=6) * np.r_[1.0, 1.0, 1.0, 30.0, 30.0, 30.0]
        states.append((position, rotations.quaternion_to_matrix(quaternion), acceleration))
    return states


def dense_cost(model, quadratic, linear, desired, mass, directions):
    """The least scaled one-source cost over ``directions`` (every usable source)."""
    scaled = response_inverse.scaled_forms(model, quadratic, linear, desired, mass)
    return response_inverse.dense_search_cost(*scaled[:3], directions)


def superposed_solve(matrices, position, acceleration, mass, limits):
    """The superposition inverse (Eq. 18) on the forms ``matrices``, or on ``matrices(position)``
    for a model's ``wrench_matrices`` (the forms' evaluation then timed with the solve)."""
    forms_here = matrices(position) if callable(matrices) else matrices
    problem = superposition_inverse.prepare(
        forms_here, acceleration, WEIGHTS, mass_matrix=mass, limits=limits
    )
    return superposition_inverse.solve(problem)


def forms(known, position, rotation):
    """The rotating sources' quadratics at the pose (the one-source model's work per step)."""
    return known.wrench_model.rotating_forms(position, rotation)


def bench_object(name, states, limits):
    """Per-state times (ms) of every method, and the dense-search agreement, for one object."""
    sources = tank_layout().positions
    model = inverse.InverseModel(
        sources,
        WEIGHTS,
        policy="inverse_dynamics",
        max_dipole=MAX_DIPOLE,
        coefficients="experiment",
    )
    response = fem.WorldObject(*fem.library_conductor(name), name=name).response_at(15.0)
    known = response_inverse.KnownShapeInverse(response, model, limits)
    mass = object_library.library_object(name).mass_matrix_diagonal
    sphere_mass = sphere_mass_matrix_diagonal(0.02, 8940.0)
    sphere = superposition.ExactSphereModel(sources, 0.02, 5.8e7)
    directions = inverse.fibonacci_sphere(DENSE)
    times = {key: [] for key in METHODS}
    agreement = []
    for position, rotation, acceleration in states:
        t, _ = best_time(
            inverse.solve_command, model, position, acceleration, 0.02, 5.8e7, sphere_mass
        )
        times["sphere_one_source"].append(t)

        sphere_matrices = sphere.wrench_matrices
        times["sphere_superposed"].append(
            best_time(
                superposed_solve, sphere_matrices, position, acceleration, sphere_mass, limits
            )[0]
        )
        t, (quadratic, linear) = best_time(forms, known, position, rotation)
        times["response_one_source_model"].append(t)
        t, result = best_time(response_inverse.solve, model, quadratic, linear, acceleration, mass)
        times["response_one_source_solve"].append(t)
        times["response_one_source"].append(
            best_time(known.one_source, position, rotation, acceleration, mass)[0]
        )
        t, matrices = best_time(known.wrench_model.wrench_matrices, position, rotation)
        times["response_superposed_model"].append(t)
        times["response_superposed_solve"].append(
            best_time(superposed_solve, matrices, position, acceleration, mass, limits)[0]
        )
        times["response_superposed"].append(
            best_time(known.superposed, position, rotation, acceleration, mass)[0]
        )
        reference = dense_cost(model, quadratic, linear, acceleration, mass, directions)
        agreement.append(result.cost / result.target_cost - reference)
    return times, np.array(agreement)


METHODS = (
    "sphere_one_source",
    "sphere_superposed",
    "response_one_source_model",
    "response_one_source_solve",
    "response_one_source",
    "response_superposed_model",
    "response_superposed_solve",
    "response_superposed",
)


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, "5 states per object", executor=False)
    parser.add_argument("--cases", type=int, default=None, help="states per object (30)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    count = args.cases or (5 if args.quick else 30)
    rng = np.random.default_rng(args.seed)
    states = random_states(rng, count)
    limits = OmnimagnetLimits(max_dipole=MAX_DIPOLE)
    # Warm-up (compile or load the kernels) outside the timing.
    bench_object(OBJECTS[0], states[:1], limits)
    report = {"settings": {"cases": count, "seed": args.seed, "repeats": REPEATS}, "objects": {}}
    rows = []
    for name in OBJECTS:
        times, agreement = bench_object(name, states, limits)
        entry = {
            method: {
                "median_ms": float(np.median(values)),
                "p90_ms": float(np.percentile(values, 90)),
            }
            for method, values in times.items()
        }
        entry["one_source_within_tolerance_of_dense"] = float(np.mean(agreement <= TOLERANCE))
        entry["one_source_worst_excess_over_dense"] = float(agreement.max())
        report["objects"][name] = entry
        for method in METHODS:
            rows.append((name, method, entry[method]["median_ms"], entry[method]["p90_ms"]))
        share = entry["one_source_within_tolerance_of_dense"]
        print(
            f"{name}: one-source response solve within {TOLERANCE} of the dense search: "
            f"{100 * share:.0f} % of {count} states",
            flush=True,
        )
    print_table(
        [("object", "22s"), ("method", "28s"), ("median ms", "9.3f"), ("p90 ms", "8.3f")], rows
    )
    report["machine"] = {
        "python": platform.python_version(),
        "processor": platform.processor(),
        "cpu_count": os.cpu_count(),
        "load_average_1_5_15_min": list(os.getloadavg()),  # a shared machine: times include waits
    }
    write_json(args.out / f"{NAME}.json", report)
    return report


if __name__ == "__main__":
    main()
