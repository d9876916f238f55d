"""The fitted FEM response against the direct solve for sources close to every shipped shape.

For each FEM object of the world (the library's shapes, the block-U scenario's cube) and the
closed copper square frame (50 mm, 8 x 6 mm bars; not shipped, its response is computed here):
one rotating point dipole (random axis per placement, 40 A m^2) at distance d x ell from the body
origin (ell the bounding radius; the world moves a source inside 1.05 ell out to it) along each of
the 26 directions of the bounding cube (face centres: the open box's open side, the frame's hole;
edges; corners), d in ``DISTANCES``, plus the frame's source 45 mm below its corner.  Per
placement: the fitted wrench (``Response.body_wrench``, the world's degree, shipped file) and the
direct FEM solve in the dipole's actual field (``fem.Solver.direct_wrench``, no fit) on the same
mesh parameters; the relative force and torque errors, and the fit residual the world checks
against ``fem.FIT_RESIDUAL_LIMIT``.  The largest residual below which no case exceeds the 3 %
target is what the limit may be.

    python -m analysis.beyond.close_sources [NAME ...] [--quick] [--out DIR]

Writes ``close_sources.json`` (merged per object, so objects can be run one at a time) into
``--out`` (default the scratch folder ``out/close_sources/``; ``--out analysis/beyond/results``
updates the committed record).  ``--quick``: the 30 mm cube on ``fem.COARSE_MESH``, one distance.
Run niced; ngsolve required.
"""

from __future__ import annotations

import argparse
import json
import time
import zlib
from pathlib import Path

import numpy as np

from analysis.beyond.fem_responses import FREQUENCY_HZ, STRENGTH, world_objects
from analysis.common.results import compact
from analysis.common.runner import default_out
from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.physics import fem, objects, shapes

#: Source distances from the body origin, in bounding radii.
DISTANCES = (1.06, 1.25, 1.6)
TARGET = 0.03
FRAME = {"kind": "square_frame", "side": 0.05, "bar_width": 0.008, "bar_height": 0.006}
#: The frame's case of the record: a source 45 mm below its corner (body frame, m).
FRAME_CORNER_SOURCE = np.array([0.029, 0.029, -0.045])


def directions() -> np.ndarray:
    """(26, 3) unit vectors to the bounding cube's face centres, edge midpoints and corners."""
    grid = np.stack(np.meshgrid(*[(-1.0, 0.0, 1.0)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    grid = grid[np.any(grid != 0.0, axis=1)]
    return grid / np.linalg.norm(grid, axis=1, keepdims=True)


def placements(spec: dict, distances, extra=()) -> list[np.ndarray]:
    ell = shapes.bounding_radius(spec)
    out = [d * ell * u for d in distances for u in directions()]
    return out + [np.asarray(x, dtype=float) for x in extra]


def _relative(a, b) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def measure(name, shape, sigma, mesh, distances, extra=()) -> dict:
    start = time.perf_counter()
    degree = fem.world_degree(shape)
    solver = fem.Solver(shape, sigma, FREQUENCY_HZ, mesh)
    shipped = fem.is_shipped(shape, sigma) and mesh == fem.DEFAULT_MESH
    if shipped:
        result = fem.response(shape, sigma, frequency_hz=FREQUENCY_HZ, degree=degree, mesh=mesh)
    else:
        result = solver.response(degree)
    return measured_record(name, solver, result, distances, extra, start=start, shipped=shipped)


def measured_record(name, solver, result, distances, extra=(), *, start, shipped) -> dict:
    """The record of one object: the fitted ``result`` against ``solver``'s direct solves at
    every placement (``measure`` without the solver's set-up, for a caller that has one)."""
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    rows = []
    for source in placements(solver.shape, distances, extra):
        axis = rng.normal(size=3)
        phasor = fem.phasors_from_rotating(axis / np.linalg.norm(axis), STRENGTH)
        direct = solver.direct_wrench(source[None, :], phasor)
        fitted, residual = result.body_wrench(source[None, :], phasor)
        rows.append(
            {
                "source": source.tolist(),
                "distance_over_ell": float(np.linalg.norm(source) / solver.scale),
                "residual": residual,
                "force_error": _relative(fitted[:3], direct[:3]),
                "torque_error": _relative(fitted[3:], direct[3:]),
            }
        )
        print(name, rows[-1], flush=True)
    return compact(
        {
            "shape": solver.shape,
            "conductivity": solver.sigma,
            "degree": result.degree,
            "shipped_response": bool(shipped),
            "elements": int(solver.mesh.ne),
            "response_elements": result.metadata.get("elements"),
            "bounding_radius": solver.scale,
            "seconds": round(time.perf_counter() - start, 1),
            "rows": rows,
        }
    )


def merge_record(path: Path, name: str, data: dict, mesh) -> dict:
    """Writes ``data`` as object ``name`` of the record at ``path`` (re-read first), with the
    summary over every object; returns the merged objects."""
    record = json.loads(path.read_text())["objects"] if path.exists() else {}
    record[name] = data
    atomic_write_json(path, {"mesh": mesh.key(), "summary": summary(record), "objects": record})
    return record


def safe_limit(rows, target: float = TARGET) -> float | None:
    """The smallest residual of a case beyond ``target`` (every case below it is within the
    target), or None when every case is within it."""
    worst = [max(r["force_error"], r["torque_error"]) for r in rows]
    failing = [r["residual"] for r, w in zip(rows, worst, strict=True) if w > target]
    return min(failing) if failing else None


def error_per_residual(rows, floor: float = 2e-3, ceiling: float = 0.1) -> float:
    """The largest wrench error per unit fit residual over cases with residual in
    (floor, ceiling]: below the floor the error is the mesh's, not the fit's; above the ceiling
    the world refuses anyway."""
    ratios = [
        max(r["force_error"], r["torque_error"]) / r["residual"]
        for r in rows
        if floor < r["residual"] <= ceiling
    ]
    return max(ratios, default=0.0)


def residual_limit(rows, target: float = TARGET) -> float:
    """target / ``error_per_residual``, rounded down to two digits, capped at
    ``fem.FIT_RESIDUAL_LIMIT``: what ``fem.FIT_RESIDUAL_LIMITS`` holds."""
    slope = error_per_residual(rows)
    if slope <= 0.0:
        return fem.FIT_RESIDUAL_LIMIT
    limit = target / slope
    digits = 1 - int(np.floor(np.log10(limit)))
    return min(fem.FIT_RESIDUAL_LIMIT, float(np.floor(limit * 10**digits) / 10**digits))


def summary(record: dict) -> dict:
    """Per object: the limit the rule gives and the smallest residual of a case beyond 3 %; over
    all: the cases the world answers (each object's ``fem.fit_residual_limit``) and their worst
    error."""
    answered = []
    for name, data in record.items():
        limit = fem.fit_residual_limit(data["shape"], name)
        answered += [
            max(r["force_error"], r["torque_error"]) for r in data["rows"] if r["residual"] <= limit
        ]
    return {
        "residual_limits": {name: residual_limit(data["rows"]) for name, data in record.items()},
        "smallest_failing_residual": {
            name: safe_limit(data["rows"]) for name, data in record.items()
        },
        "world_residual_limits": {
            name: fem.fit_residual_limit(data["shape"], name) for name, data in record.items()
        },
        "answered_cases": len(answered),
        "answered_worst_error": max(answered, default=None),
    }


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="objects (default: all and the frame)")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    out = args.out or default_out(__file__, args.quick)
    out.mkdir(parents=True, exist_ok=True)
    cases = dict(world_objects())
    cases["copper_square_frame_50mm"] = (FRAME, objects.material("copper").conductivity)
    if args.quick:
        names, mesh, distances = ["copper_cube_30mm"], fem.COARSE_MESH, DISTANCES[:1]
    else:
        names, mesh, distances = args.names or list(cases), fem.DEFAULT_MESH, DISTANCES
    path = out / ("close_sources_quick.json" if args.quick else "close_sources.json")
    record = json.loads(path.read_text())["objects"] if path.exists() else {}
    for name in names:
        shape, sigma = cases[name]
        extra = [FRAME_CORNER_SOURCE] if name == "copper_square_frame_50mm" else []
        record = merge_record(path, name, measure(name, shape, sigma, mesh, distances, extra), mesh)
    print(json.dumps(summary(record), indent=1))
    return record


if __name__ == "__main__":
    main()
