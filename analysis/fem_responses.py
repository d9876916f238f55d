"""Computes the FEM responses of the world's shipped objects into eddy_drake/fem_responses/.

For each library object (``shapes.library_shape_names()``) and the block-U scenario's 30 mm copper
cube: its response to external fields up to ``fem.world_degree`` (L = 4, or 6 for large objects) at 15 Hz on ``fem.DEFAULT_MESH``
(the files the exact world loads), with the wall-clock and CPU times and mesh sizes, and on the same
mesh (so only the truncation differs) the validation of the expansion:

* against a direct FEM solve in each source's actual rotating-dipole field (no expansion), for
  every source of the tank layout (4 at (+-0.10, +-0.10, -0.08) m; body at the centre and at an
  offset, yawed pose) and of the 6-DOF layout (6 at 0.10 m on the axes), two rotation axes each,
  and for the four tank sources driven at once with random phasors: relative error of the force
  and torque against the multipole order L = 1..degree;
* the energy balance in a uniform field rotating about each body axis: Joule loss (volume
  integral of |J|^2 / sigma) against tau . omega (the torque from J x B or the Maxwell stress).

Writes analysis/results/fem_responses.json.  Run niced; ngsolve required.

    python -m analysis.fem_responses [NAME ...]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from eddy_drake import fem, objects, rotations, shapes
from eddy_drake.atomic_io import atomic_write_json

RESULTS = Path(__file__).with_name("results") / "fem_responses.json"
FREQUENCY_HZ = 15.0

#: The block-U scenario's cube (diagrams/scenarios/block_u_cuboid_tank.yaml).
EXTRA = {"copper_cube_30mm": ({"kind": "box", "size": [0.03, 0.03, 0.03]}, "copper")}


def world_objects() -> dict:
    out = {}
    for name in shapes.library_shape_names():
        shape, sigma = fem.library_conductor(name)
        out[name] = (shape, sigma)
    for name, (shape, material) in EXTRA.items():
        out[name] = (shape, objects.material(material).conductivity)
    return out


TANK_SOURCES = np.array(
    [[0.10, 0.10, -0.08], [-0.10, 0.10, -0.08], [-0.10, -0.10, -0.08], [0.10, -0.10, -0.08]]
)
SIXDOF_SOURCES = 0.10 * np.vstack([np.eye(3), -np.eye(3)])
AXES = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
STRENGTH = 40.0  # A m^2; the errors are relative, the wrench scales as m^2


def _relative(a, b) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def truncation_check(solver: fem.Solver, result: fem.Response) -> dict:
    """Expansion (L = 1..degree) against direct solves on the same mesh, per layout."""
    rng = np.random.default_rng(0)
    cases = {"tank": [], "tank_offset": [], "tank_all_sources": [], "sixdof": []}
    poses = {
        "tank": (np.zeros(3), np.eye(3)),
        "tank_offset": (
            np.array([0.04, -0.03, 0.0]),
            rotations.quaternion_to_matrix(rotations.quaternion_from_yaw(np.radians(30.0))),
        ),
        "sixdof": (np.zeros(3), np.eye(3)),
    }
    for layout, sources in (
        ("tank", TANK_SOURCES),
        ("tank_offset", TANK_SOURCES),
        ("sixdof", SIXDOF_SOURCES),
    ):
        position, rotation = poses[layout]
        for source in sources:
            for axis in AXES:
                phasor = fem.phasors_from_rotating(axis, STRENGTH)
                cases[layout].append((position, rotation, source[None, :], phasor))
    phasors = STRENGTH * (rng.normal(size=(4, 3)) + 1j * rng.normal(size=(4, 3))) / np.sqrt(6.0)
    cases["tank_all_sources"].append((np.zeros(3), np.eye(3), TANK_SOURCES, phasors))
    out = {}
    for layout, items in cases.items():
        errors = np.zeros((result.degree, len(items), 2))
        for i, (position, rotation, sources, phasor) in enumerate(items):
            body_sources = (sources - position) @ rotation
            body_phasors = phasor @ rotation
            direct = solver.direct_wrench(body_sources, body_phasors)
            for degree in range(1, result.degree + 1):
                w = result.truncated(degree).wrench(
                    np.zeros(3), np.eye(3), body_sources, body_phasors
                )
                errors[degree - 1, i] = _relative(w[:3], direct[:3]), _relative(w[3:], direct[3:])
        out[layout] = {
            "cases": len(items),
            "force_error_max": [round(float(v), 5) for v in errors[:, :, 0].max(axis=1)],
            "force_error_median": [round(float(v), 5) for v in np.median(errors[:, :, 0], axis=1)],
            "torque_error_max": [round(float(v), 5) for v in errors[:, :, 1].max(axis=1)],
            "torque_error_median": [round(float(v), 5) for v in np.median(errors[:, :, 1], axis=1)],
        }
    return out


def energy_balance(result: fem.Response) -> dict:
    """Joule loss against tau . omega w in a uniform field rotating about each body axis."""
    uniform = fem.basis_fields(np.zeros((1, 3)), 1, result.scale)[0]
    omega = 2.0 * np.pi * result.frequency_hz
    ratios = []
    for axis in np.eye(3):
        phasor = fem.phasors_from_rotating(axis, 1.0)[0] * 1e-3  # a 1 mT field
        c = np.zeros(fem.basis_size(result.degree + 1), dtype=complex)
        c[:3] = np.linalg.solve(uniform.T.astype(complex), phasor)
        torque = result.wrench_from_coefficients(c)[3:]
        ratios.append(result.joule_loss(c) / (torque @ axis * omega))
    return {"loss_over_torque_power": [round(float(r), 5) for r in ratios]}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="objects to compute (default: all)")
    args = parser.parse_args(argv)
    table = world_objects()
    names = args.names or list(table)
    results = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    for name in names:
        shape, sigma = table[name]
        degree = fem.world_degree(shape)
        path = fem.response_path_for_shipping(shape, sigma, FREQUENCY_HZ, degree, fem.DEFAULT_MESH)
        start = time.perf_counter()
        cpu = time.process_time()
        solver = fem.Solver(
            shape,
            sigma,
            FREQUENCY_HZ,
            fem.DEFAULT_MESH,
            progress=lambda m, n=name: print(n, m, flush=True),
        )
        result = solver.response(degree)
        seconds = time.perf_counter() - start
        cpu_seconds = time.process_time() - cpu
        result.metadata["key"] = path.stem
        result.metadata["name"] = name
        fem.save_response(path, result)
        results[name] = {
            "file": str(path.relative_to(Path(fem.__file__).parent.parent)),
            "seconds": round(seconds, 1),
            "elements": result.metadata["elements"],
            "dofs": result.metadata["dofs"],
            "degree": result.degree,
            "stress": result.metadata["stress"],
            "bytes": path.stat().st_size,
            "cpu_seconds_main_thread": round(cpu_seconds, 1),
        }
        print(name, results[name], flush=True)
        start = time.perf_counter()
        results[name]["truncation"] = truncation_check(solver, result)
        results[name]["energy_balance"] = energy_balance(result)
        results[name]["validation_seconds"] = round(time.perf_counter() - start, 1)
        print(name, results[name], flush=True)
        # Re-read first: several processes may be computing different objects at once.
        latest = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
        latest[name] = results[name]
        atomic_write_json(RESULTS, latest)


if __name__ == "__main__":
    main()
