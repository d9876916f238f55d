"""Validation of the FEM objects (eddy_drake.fem) against independent numbers; PNG + JSON.

1. The FEM sphere against the exact multipole solution (``eddy_drake.exact``): an r = 20 mm sphere
   of copper, aluminium and titanium (three values of X = sigma mu0 f r^2) in one rotating point
   dipole's field at rho / r = 1.5 ... 20, direct FEM solve (no expansion) on ``fem.DEFAULT_MESH``;
   relative error of the force and torque vectors (issue 10's target: 1 % at rho / r >= 2, 3 % at 1.5).
2. The FEM sphere's dipole order (L = 1) against the analytic polarizability (``physics_model``),
   which is the induced-dipole model exactly.
3. The shipped objects' expansions against direct FEM at the tank's and the 6-DOF layout's sources,
   error against the multipole order L, and their energy balance: read from
   ``analysis/results/fem_responses.json`` (written by ``analysis.fem_responses`` on the same mesh
   as each response, so only the truncation differs).

Writes analysis/results/fem_validation.json and fem_validation.png.  Run niced; ngsolve required.

    python -m analysis.fem_validation [--quick] [--replot]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from eddy_drake import exact, fem, objects, physics_model  # noqa: E402
from eddy_drake.atomic_io import atomic_write_json  # noqa: E402

RESULTS = Path(__file__).with_name("results")
RADIUS = 0.02
STRENGTH = 40.0
MATERIALS = ("copper", "aluminum", "titanium")
RATIOS = (1.5, 2.0, 3.0, 5.0, 10.0, 20.0)
AXES = {"axial": np.array([1.0, 0.0, 0.0]), "oblique": np.array([0.3, 0.2, 1.0])}


def _relative(a, b) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def sphere_against_exact(ratios, materials) -> dict:
    out = {}
    for name in materials:
        sigma = objects.material(name).conductivity
        start = time.perf_counter()
        solver = fem.Solver({"kind": "sphere", "radius": RADIUS}, sigma, 15.0, fem.DEFAULT_MESH)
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
        result = solver.response(1)
        rho = np.array([10.0 * RADIUS, 0.0, 0.0])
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
            "rows": rows,
            "dipole_order_vs_polarizability": {
                "force_error": _relative(ours[:3], analytic[:3]),
                "torque_error": _relative(ours[3:], analytic[3:]),
            },
        }
        print(name, "done", out[name]["seconds"], "s", flush=True)
    return out


def plot(spheres: dict, objects_table: dict, path: Path) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    ax = axes[0]
    for name, data in spheres.items():
        for quantity, style in (("force_error", "-o"), ("torque_error", "--s")):
            rows = [r for r in data["rows"] if r["axis"] == "oblique"]
            ax.semilogy(
                [r["rho_over_r"] for r in rows],
                [max(r[quantity], 1e-6) for r in rows],
                style,
                label=f"{name} (X = {data['X']:.2g}) {quantity.split('_')[0]}",
            )
    ax.axhline(0.01, color="k", lw=0.8, ls=":")
    ax.axhline(0.03, color="k", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_xlabel("rho / r")
    ax.set_ylabel("relative error, FEM vs exact sphere")
    ax.set_title("FEM sphere vs the multipole solution")
    ax.legend(fontsize=7)
    for ax, layout, title in (
        (axes[1], "tank_offset", "tank layout (offset, yawed body)"),
        (axes[2], "sixdof", "6-DOF layout (sources at 0.10 m)"),
    ):
        for name, data in objects_table.items():
            if data.get("stress"):  # sources inside the stress shell: no valid direct check here
                continue
            errors = data["truncation"][layout]["force_error_max"]
            ax.semilogy(range(1, len(errors) + 1), errors, "-o", label=name)
        ax.axhline(0.03, color="k", lw=0.8, ls=":")
        ax.set_xlabel("multipole order L")
        ax.set_ylabel("max relative force error vs direct FEM")
        ax.set_title(title)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="copper only, three distances")
    parser.add_argument(
        "--replot", action="store_true", help="keep the sphere rows, refresh the objects and plot"
    )
    args = parser.parse_args(argv)
    if args.replot:
        summary = json.loads((RESULTS / "fem_validation.json").read_text())
        table_path = RESULTS / "fem_responses.json"
        summary["objects"] = json.loads(table_path.read_text())
        atomic_write_json(RESULTS / "fem_validation.json", summary)
        plot(summary["spheres"], summary["objects"], RESULTS / "fem_validation.png")
        return summary
    ratios = (1.5, 2.0, 5.0) if args.quick else RATIOS
    materials = ("copper",) if args.quick else MATERIALS
    spheres = sphere_against_exact(ratios, materials)
    table_path = RESULTS / "fem_responses.json"
    objects_table = json.loads(table_path.read_text()) if table_path.exists() else {}
    summary = {
        "spheres": spheres,
        "sphere_max_error_rho_ge_2": max(
            max(r["force_error"], r["torque_error"])
            for d in spheres.values()
            for r in d["rows"]
            if r["rho_over_r"] >= 2.0
        ),
        "sphere_max_error_rho_1p5": max(
            max(r["force_error"], r["torque_error"])
            for d in spheres.values()
            for r in d["rows"]
            if r["rho_over_r"] < 2.0
        ),
        "objects": objects_table,
        "mesh": fem.DEFAULT_MESH.key(),
        "quick": bool(args.quick),
    }
    name = "fem_validation_quick" if args.quick else "fem_validation"
    atomic_write_json(RESULTS / f"{name}.json", summary)
    plot(spheres, objects_table, RESULTS / f"{name}.png")
    print(json.dumps({k: v for k, v in summary.items() if k.startswith("sphere_max")}, indent=1))
    return summary


if __name__ == "__main__":
    main()
