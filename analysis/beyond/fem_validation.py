"""The FEM sphere against independent numbers (used by ``analysis.beyond.exact_validation``).

1. The FEM sphere against the exact multipole solution (``eddy_drake.physics.exact``): an r = 20 mm sphere
   of copper, aluminium and titanium (three values of X = sigma mu0 f r^2) in one rotating point
   dipole's field at rho / r = 1.5 ... 20, direct FEM solve (no fit) on the given mesh; relative
   error of the force and torque vectors (the target: 1 % at rho / r >= 2, 3 % at 1.5).
2. The FEM sphere's degree-2 response (a uniform field and its gradient) against the analytic
   polarizability (``physics_model``, the induced-dipole model) far away (rho = 20 r).
"""

from __future__ import annotations

import time

import numpy as np

from eddy_drake.physics import exact, fem, objects, physics_model

RADIUS = 0.02
STRENGTH = 40.0
MATERIALS = ("copper", "aluminum", "titanium")
RATIOS = (1.5, 2.0, 3.0, 5.0, 10.0, 20.0)
AXES = {"axial": np.array([1.0, 0.0, 0.0]), "oblique": np.array([0.3, 0.2, 1.0])}


def _relative(a, b) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def sphere_against_exact(ratios, materials, mesh=fem.DEFAULT_MESH) -> dict:
    out = {}
    for name in materials:
        sigma = objects.material(name).conductivity
        start = time.perf_counter()
        cpu = time.process_time()
        solver = fem.Solver({"kind": "sphere", "radius": RADIUS}, sigma, 15.0, mesh)
        rows = []
        for ratio in ratios:
            rho = np.array([ratio * RADIUS, 0.0, 0.0])  # sphere at the origin, source at -rho
            for label, axis in AXES.items():
                axis = axis / np.linalg.norm(axis)
                direct = solver.direct_wrench(
                    -rho[None, :], fem.phasors_from_rotating(axis, STRENGTH)
                )
                reference = exact.sphere_wrench(rho, axis, STRENGTH, RADIUS, sigma)
                rows.append(
                    {
                        "rho_over_r": ratio,
                        "axis": label,
                        "force_error": _relative(direct[:3], reference[:3]),
                        "torque_error": _relative(direct[3:], reference[3:]),
                    }
                )
        # The dipole order of the FEM response against the analytic polarizability.
        result = solver.response(2)
        rho = np.array([20.0 * RADIUS, 0.0, 0.0])
        axis = AXES["oblique"] / np.linalg.norm(AXES["oblique"])
        ours = result.wrench(
            np.zeros(3), np.eye(3), -rho[None, :], fem.phasors_from_rotating(axis, STRENGTH)
        )
        analytic = physics_model.sphere_wrench(rho, axis, STRENGTH, RADIUS, sigma)
        out[name] = {
            "conductivity": sigma,
            "X": sigma * fem.MU0 * 15.0 * RADIUS**2,
            "elements": int(solver.mesh.ne),
            "dofs": int(solver.fes.ndof),
            "seconds": round(time.perf_counter() - start, 1),
            "cpu_seconds": round(time.process_time() - cpu, 1),
            "rows": rows,
            "dipole_order_vs_polarizability": {
                "force_error": _relative(ours[:3], analytic[:3]),
                "torque_error": _relative(ours[3:], analytic[3:]),
            },
        }
        print(name, "done", out[name]["seconds"], "s", flush=True)
    return out
