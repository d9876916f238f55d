"""Computes the FEM responses of the world's shipped objects into eddy_drake/physics/fem_responses/.

For each library object (``object_library.library_shape_names()``) and the block-U scenario's 30 mm copper
cube: its response to fields of basis degree ``fem.world_degree`` (the least-squares fit over the
conductor, ``eddy_drake.physics.fem``) at 15 Hz on ``fem.DEFAULT_MESH`` (the files the exact world loads),
with the wall-clock and CPU times (process CPU, all threads; the load average beside them: the
machine is shared) and mesh sizes, and on the same mesh (so only the fit differs) the validation:

* against a direct FEM solve in each source's actual rotating-dipole field (no fit), for every
  source of the tank layout (4 at (+-0.10, +-0.10, -0.08) m; body at the centre and at an offset,
  yawed pose), the four tank sources driven at once with random phasors, and the 6-DOF layout
  (6 at 0.10 m on the axes; body unrotated, and turned to random orientations): relative error of
  the force and torque, and the fit residual, against the basis degree L (basis size
  (L + 1)^2 - 1) - the lower degrees reuse the same solves;
* the energy balance in a uniform field rotating about each body axis: Joule loss (volume
  integral of |J|^2 / sigma) against tau . omega.

``--iron-sensitivity`` instead solves the iron-insert boxes directly (no response) at the tank
layout's sources for mu_r in {50, 200, 1000} and records the wrench against mu_r = 200's.

Writes ``fem_responses.json`` into ``--out`` (default the scratch folder ``out/fem_responses/``;
``--out analysis/beyond/results`` updates the committed records).  Run niced; ngsolve required.

    python -m analysis.beyond.fem_responses [NAME ...] [--quick] [--iron-sensitivity] [--out DIR]

``--quick`` computes the 30 mm cube only, on ``fem.COARSE_MESH`` at L = 6, into
``fem_responses_quick.json`` (no shipped file written).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from analysis.common.results import ROOT, compact
from analysis.common.runner import default_out
from eddy_drake.common import rotations
from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.physics import fem, object_library, objects

RESULTS = Path(__file__).with_name("results")
FREQUENCY_HZ = 15.0

#: The block-U scenario's cube (eddy_drake/scenario/scenarios/block_u_cuboid_tank.yaml).
EXTRA = {"copper_cube_30mm": ({"kind": "box", "size": [0.03, 0.03, 0.03]}, "copper")}


def world_objects() -> dict:
    out = {}
    for name in object_library.library_shape_names():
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
MU_R_VALUES = (50.0, 200.0, 1000.0)


def _relative(a, b) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def validation_cases(rotated: int = 3) -> dict:
    """Per layout: (body position, world_R_body, sources (S, 3), phasors (S, 3)) in the world."""
    rng = np.random.default_rng(0)
    cases = {"tank": [], "tank_offset": [], "tank_all_sources": [], "sixdof": []}
    yawed = rotations.quaternion_to_matrix(rotations.quaternion_from_yaw(np.radians(30.0)))
    poses = {
        "tank": (np.zeros(3), np.eye(3), TANK_SOURCES),
        "tank_offset": (np.array([0.04, -0.03, 0.0]), yawed, TANK_SOURCES),
        "sixdof": (np.zeros(3), np.eye(3), SIXDOF_SOURCES),
    }
    for layout, (position, rotation, sources) in poses.items():
        for source in sources:
            for axis in AXES:
                phasor = fem.phasors_from_rotating(axis, STRENGTH)
                cases[layout].append((position, rotation, source[None, :], phasor))
    phasors = STRENGTH * (rng.normal(size=(4, 3)) + 1j * rng.normal(size=(4, 3))) / np.sqrt(6.0)
    cases["tank_all_sources"].append((np.zeros(3), np.eye(3), TANK_SOURCES, phasors))
    cases["sixdof_rotated"] = []
    for _ in range(rotated):
        q = rng.normal(size=4)
        rotation = rotations.quaternion_to_matrix(q / np.linalg.norm(q))
        for source in SIXDOF_SOURCES[:3]:
            axis = rng.normal(size=3)
            phasor = fem.phasors_from_rotating(axis, STRENGTH)
            cases["sixdof_rotated"].append((np.zeros(3), rotation, source[None, :], phasor))
    return cases


def fit_check(solver: fem.Solver, responses: dict, cases: dict) -> dict:
    """Fitted responses (per degree) against direct solves on the same mesh, per layout."""
    out = {}
    for layout, items in cases.items():
        degrees = sorted(responses)
        errors = np.zeros((len(degrees), len(items), 3))
        for i, (position, rotation, sources, phasor) in enumerate(items):
            body_sources = (sources - position) @ rotation
            body_phasors = phasor @ rotation
            direct = solver.direct_wrench(body_sources, body_phasors)
            for j, degree in enumerate(degrees):
                w, residual = responses[degree].body_wrench(body_sources, body_phasors)
                errors[j, i] = (
                    _relative(w[:3], direct[:3]),
                    _relative(w[3:], direct[3:]),
                    residual,
                )
        out[layout] = {
            "cases": len(items),
            "degrees": degrees,
            "basis_sizes": [fem.basis_size(d) for d in degrees],
            "force_error_max": errors[:, :, 0].max(axis=1).tolist(),
            "force_error_median": np.median(errors[:, :, 0], axis=1).tolist(),
            "torque_error_max": errors[:, :, 1].max(axis=1).tolist(),
            "torque_error_median": np.median(errors[:, :, 1], axis=1).tolist(),
            "fit_residual_max": errors[:, :, 2].max(axis=1).tolist(),
            # Per case at the world's degree: (force error, torque error, fit residual).
            "world_degree_cases": errors[-1].tolist(),
        }
    return out


def energy_balance(result: fem.Response) -> dict:
    """Joule loss against tau . omega w in a uniform field rotating about each body axis."""
    omega = 2.0 * np.pi * result.frequency_hz
    ratios = []
    for axis in np.eye(3):
        d = result.uniform_field_coefficients(1e-3 * fem.phasors_from_rotating(axis, 1.0)[0])
        torque = result.wrench_from_coefficients(d)[3:]
        ratios.append(result.joule_loss(d) / (torque @ axis * omega))
    return {"loss_over_torque_power": ratios}


def _clock():
    return time.perf_counter(), time.process_time()


def _since(start) -> dict:
    wall, cpu = start
    return {
        "wall_seconds": round(time.perf_counter() - wall, 1),
        "cpu_seconds": round(time.process_time() - cpu, 1),
        "load_average_1min": round(os.getloadavg()[0], 2),
    }


def compute(name, shape, sigma, mesh, degree, *, ship: bool, more_checks=None) -> dict:
    """The response of one object (shipped when ``ship``) and its record; ``more_checks(solver,
    response)``, when given, runs further direct solves on the same factorisation."""
    say = lambda m, n=name: print(n, m, flush=True)  # noqa: E731
    start = _clock()
    solver = fem.Solver(shape, sigma, FREQUENCY_HZ, mesh, progress=say)
    setup = _since(start)
    start = _clock()
    forms = solver.basis_forms(degree)
    degrees = sorted({d for d in range(4, degree, 2)} | {degree})
    responses = {d: solver.response(d, forms=forms) for d in degrees}
    solve = _since(start)
    result = responses[degree]
    path = fem.response_path_for_shipping(shape, sigma, FREQUENCY_HZ, degree, mesh)
    record = {
        "degree": degree,
        "basis_fields": fem.basis_size(degree),
        "modes": result.metadata["modes"],
        "fit_points": result.metadata["fit_points"],
        "elements": result.metadata["elements"],
        "dofs": result.metadata["dofs"],
        "inserts": len(solver.shape.get("inserts", [])),
        "task_manager": os.environ.get("EDDY_DRAKE_FEM_THREADS", "1") != "0",
        "setup": setup,
        "solve_and_integrate": solve,
        "total_wall_seconds": round(setup["wall_seconds"] + solve["wall_seconds"], 1),
        "total_cpu_seconds": round(setup["cpu_seconds"] + solve["cpu_seconds"], 1),
    }
    if ship:
        result.metadata["key"] = path.stem
        result.metadata["name"] = name
        fem.save_response(path, result)
        record["file"] = str(path.relative_to(Path(fem.__file__).parent.parent))
        record["bytes"] = path.stat().st_size
    say(json.dumps(record))
    start = _clock()
    record["fit"] = fit_check(solver, responses, validation_cases())
    record["energy_balance"] = energy_balance(result)
    if more_checks is not None:
        more_checks(solver, result)
    record["validation"] = _since(start)
    return compact(record)


def iron_sensitivity(mesh) -> dict:
    """The iron boxes' wrench at the tank layout's sources for each mu_r (direct solves)."""
    out = {}
    cases = validation_cases()["tank"]
    for name in object_library.IRON_INSERT_NAMES:
        shape, sigma = fem.library_conductor(name)
        wrenches = {}
        for mu_r in MU_R_VALUES:
            spec = json.loads(json.dumps(shape))
            for insert in spec["inserts"]:
                insert["mu_r"] = mu_r
            solver = fem.Solver(spec, sigma, FREQUENCY_HZ, mesh)
            wrenches[mu_r] = np.array(
                [solver.direct_wrench(s - p, m) for p, _, s, m in cases]  # unrotated body
            )
            print(name, "mu_r", mu_r, "done", flush=True)
        reference = wrenches[200.0]
        out[name] = {
            str(int(mu_r)): {
                "force_change_max": max(
                    _relative(w[:3], r[:3]) for w, r in zip(wrenches[mu_r], reference, strict=True)
                ),
                "torque_change_max": max(
                    _relative(w[3:], r[3:]) for w, r in zip(wrenches[mu_r], reference, strict=True)
                ),
                # The mean force along the line from the body to the source (> 0: attracted).
                "mean_force_towards_source_N": float(
                    np.mean(
                        [
                            w[:3] @ (s[0] / np.linalg.norm(s[0]))
                            for w, (_, _, s, _) in zip(wrenches[mu_r], cases, strict=True)
                        ]
                    )
                ),
            }
            for mu_r in MU_R_VALUES
        }
    return compact(out)


def merge(path: Path, key: str, value) -> None:
    # Re-read first: several processes may be computing different objects at once.
    latest = json.loads(path.read_text()) if path.exists() else {}
    latest[key] = value
    atomic_write_json(path, latest)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="objects to compute (default: all)")
    parser.add_argument("--quick", action="store_true", help="the 30 mm cube, coarse, L = 6")
    parser.add_argument("--iron-sensitivity", action="store_true", help="mu_r study only")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="default out/fem_responses/ (scratch); --out "
        f"{RESULTS.relative_to(ROOT)} updates the committed records",
    )
    args = parser.parse_args(argv)
    if args.out is None:  # a scratch folder: the committed records only when --out names them
        args.out = default_out(__file__, args.quick)
    args.out.mkdir(parents=True, exist_ok=True)
    table = world_objects()
    if args.iron_sensitivity:
        path = args.out / "fem_responses.json"
        result = iron_sensitivity(fem.DEFAULT_MESH)
        merge(path, "iron_mu_r_sensitivity", result)
        return result
    if args.quick:
        path = args.out / "fem_responses_quick.json"
        shape, sigma = table["copper_cube_30mm"]
        record = compute("copper_cube_30mm", shape, sigma, fem.COARSE_MESH, 6, ship=False)
        merge(path, "copper_cube_30mm", record)
        return record
    path = args.out / "fem_responses.json"
    unknown = sorted(set(args.names) - set(table))
    if unknown:
        parser.error(f"names: unknown object {unknown[0]!r} (known: {sorted(table)})")
    out = {}
    for name in args.names or list(table):
        shape, sigma = table[name]
        out[name] = compute(
            name, shape, sigma, fem.DEFAULT_MESH, fem.world_degree(shape), ship=True
        )
        merge(path, name, out[name])
    return out


if __name__ == "__main__":
    main()
