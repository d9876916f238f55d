"""The FEM against independent numbers (sections 1-2 used by ``analysis.beyond.exact_validation``).

1. The FEM sphere against the exact multipole solution (``eddy_drake.physics.exact``): an r = 20 mm sphere
   of copper, aluminium and titanium (three values of X = sigma mu0 f r^2) in one rotating point
   dipole's field at rho / r = 1.5 ... 20, direct FEM solve (no fit) on the given mesh; relative
   error of the force and torque vectors (the target: 1 % at rho / r >= 2, 3 % at 1.5).
2. The FEM sphere's degree-2 response (a uniform field and its gradient) against the analytic
   polarizability (``physics_model``, the induced-dipole model) far away (rho = 20 r).
3. A hollow thin-walled aluminium sphere (b = 25 mm, walls of 1 and 2 mm, the paper's box wall; 15
   Hz, t / delta ~ 0.04-0.08) against its closed form (``exact``'s Eq. S7): direct FEM solves in one
   rotating dipole's field at rho / b = 1.5, 3, 10, and the fitted degree-2 response's Joule loss in
   a uniform field B0 against P = 2 pi w b^3 Im chi_1 B0^2 / mu0 (the induced moment
   m = -4 pi b^3 chi_1 H absorbs (w / 2) mu0 Im(-alpha) |H|^2), over the element size in the wall
   and the HCurl order.
4. The energy balance of every kind of shape the FEM handles (sphere, box, cylinder, open box,
   square frame, shell): the time-averaged Joule loss of the direct solve's currents,
   P_joule = 1/2 int |J|^2 / sigma, against the work of the rotating source, P_work = w . tau_s.
   The identity for the reduced-potential form: in the conductor E = -j w (A_r + a_ext), J = sigma E,
   so P_joule = 1/2 Re int J . conj(E) = 1/2 Re int J . conj(E_ext) + 1/2 Re int J . conj(E_r), and
   the reaction term vanishes (int J . conj(A_r) = int H_r . conj(B_r) is real, times j w): the loss
   is the source field's work 1/2 Re int J . conj(E_ext), in any gauge of E_ext since div J = 0 and
   J . n = 0.  For a dipole turning rigidly at w about the axis n at s that work is the power its
   motor delivers, w n . tau_s, tau_s = tau_origin - s x f the body's torque about s (the torque
   on the source is -tau_s).  The discrete solution meets the first identity by construction
   (Galerkin with the test function conj(A_r)); w n . tau_s is computed from J x B instead, so the
   mismatch measures the discrete current's departure from div J = 0, J . n = 0 and converges with
   the mesh.

    python -m analysis.beyond.fem_validation [--quick] [--out DIR]

writes sections 3 and 4 as ``fem_validation.json`` and ``.png`` (``--quick``: one wall, two meshes,
the shell's balance only).  ngsolve required; run niced.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from analysis.common.figures import plt, save_figure
from analysis.common.results import compact
from analysis.common.runner import experiment_parser
from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.physics import exact, fem, objects, physics_model
from eddy_drake.physics.sphere_dipole import MU0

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


# ---------------------------------------------------------------------------------------------
# 3. The hollow sphere (a thin-walled shell, as the paper's box wall) against its closed form.
# ---------------------------------------------------------------------------------------------

SHELL_RADIUS = 0.025
SHELL_WALLS = (0.001, 0.002)
SHELL_MATERIAL = "aluminum"
SHELL_RATIOS = (1.5, 3.0, 10.0)
#: (label, mesh): the element size in the wall (min(body_h ell, feature_h x 6 t), recorded) and
#: the HCurl order varied.
SHELL_MESHES = (
    ("coarse", fem.COARSE_MESH),
    ("default", fem.DEFAULT_MESH),
    ("feature_h 0.5", fem.MeshParameters(feature_h=0.5)),
    ("order 3", fem.MeshParameters(order=3)),
)


def uniform_field_loss(chi_1: complex, outer_radius: float, frequency_hz: float, field: float):
    """Joule loss (W) of a sphere or shell in a uniform field of amplitude ``field`` (T), from
    the induced moment m = -4 pi b^3 chi_1 H: P = (w / 2) mu0 |H|^2 4 pi b^3 Im chi_1."""
    omega = 2.0 * np.pi * frequency_hz
    return 2.0 * np.pi * omega * outer_radius**3 * chi_1.imag * field**2 / MU0


def shell_against_exact(walls=SHELL_WALLS, meshes=SHELL_MESHES, ratios=SHELL_RATIOS) -> dict:
    """Per wall thickness and mesh: direct FEM solves in one rotating dipole's field at rho / b
    (force and torque errors against ``exact.sphere_wrench(inner_radius=...)``) and the fitted
    degree-2 response's Joule loss in a uniform field against ``uniform_field_loss``."""
    sigma = objects.material(SHELL_MATERIAL).conductivity
    axis = AXES["oblique"] / np.linalg.norm(AXES["oblique"])
    out = {}
    for wall in walls:
        inner = SHELL_RADIUS - wall
        shape = {"kind": "sphere", "radius": SHELL_RADIUS, "inner_radius": inner}
        chi_1 = exact.response_factors(1, SHELL_RADIUS, sigma, 15.0, inner_radius=inner)[1]
        rows = []
        for label, mesh in meshes:
            start = time.perf_counter()
            solver = fem.Solver(shape, sigma, 15.0, mesh)
            errors = []
            for ratio in ratios:
                rho = np.array([ratio * SHELL_RADIUS, 0.0, 0.0])
                direct = solver.direct_wrench(
                    -rho[None, :], fem.phasors_from_rotating(axis, STRENGTH)
                )
                reference = exact.sphere_wrench(
                    rho, axis, STRENGTH, SHELL_RADIUS, sigma, inner_radius=inner
                )
                errors.append(
                    {
                        "rho_over_b": ratio,
                        "force_error": _relative(direct[:3], reference[:3]),
                        "torque_error": _relative(direct[3:], reference[3:]),
                    }
                )
            result = solver.response(2)
            loss = result.joule_loss(result.uniform_field_coefficients([0.0, 0.0, 1e-3]))
            rows.append(
                {
                    "mesh": label,
                    "order": mesh.order,
                    "wall_element_size": min(
                        mesh.body_h * solver.scale, mesh.feature_h * 6.0 * wall
                    ),
                    "elements": int(solver.mesh.ne),
                    "dofs": int(solver.fes.ndof),
                    "seconds": round(time.perf_counter() - start, 1),
                    "dipole": errors,
                    "uniform_loss_error": abs(
                        loss / uniform_field_loss(chi_1, SHELL_RADIUS, 15.0, 1e-3) - 1.0
                    ),
                }
            )
            print("shell", wall, label, rows[-1], flush=True)
        out[f"t = {1e3 * wall:g} mm"] = {
            "outer_radius": SHELL_RADIUS,
            "wall": wall,
            "wall_over_skin_depth": wall / np.sqrt(2.0 / (MU0 * sigma * 2.0 * np.pi * 15.0)),
            "chi_1": [chi_1.real, chi_1.imag],
            "rows": rows,
        }
    return out


# ---------------------------------------------------------------------------------------------
# 4. The energy balance of every shape the FEM handles.
# ---------------------------------------------------------------------------------------------

#: (name, shape, material): one of each kind, library-sized.
BALANCE_SHAPES = (
    ("sphere", {"kind": "sphere", "radius": 0.02}, "copper"),
    ("box", {"kind": "box", "size": [0.03, 0.03, 0.03]}, "copper"),
    ("cylinder", {"kind": "cylinder", "radius": 0.015, "length": 0.04, "axis": "x"}, "aluminum"),
    (
        "open_box",
        {"kind": "open_box", "size": [0.05, 0.05, 0.03], "wall_thickness": 0.002},
        "aluminum",
    ),
    (
        "square_frame",
        {"kind": "square_frame", "side": 0.05, "bar_width": 0.008, "bar_height": 0.006},
        "copper",
    ),
    ("shell", {"kind": "sphere", "radius": 0.025, "inner_radius": 0.023}, "aluminum"),
)
BALANCE_MESHES = (("coarse", fem.COARSE_MESH), ("default", fem.DEFAULT_MESH))


def power_mismatch(solver: fem.Solver, source, axis) -> float:
    """|P_joule - P_work| / P_joule for one dipole rotating about ``axis`` at ``source`` (body
    frame): P_joule = 1/2 int |J|^2 / sigma, P_work = w axis . tau_source with
    tau_source = tau_origin - source x f the body's torque about the source (module docstring)."""
    phasor = fem.phasors_from_rotating(axis, STRENGTH)
    wrench, joule = solver.direct_wrench_and_loss(np.asarray(source)[None, :], phasor)
    torque_about_source = wrench[3:] - np.cross(source, wrench[:3])
    work = 2.0 * np.pi * solver.frequency_hz * float(axis @ torque_about_source)
    return abs(joule - work) / joule


def energy_balance(shapes=BALANCE_SHAPES, meshes=BALANCE_MESHES) -> dict:
    """Per shape and mesh: the worst ``power_mismatch`` over three sources at 1.5 ell."""
    rng = np.random.default_rng(3)
    sources = []
    for _ in range(3):
        direction, axis = rng.normal(size=3), rng.normal(size=3)
        sources.append((direction / np.linalg.norm(direction), axis / np.linalg.norm(axis)))
    out = {}
    for name, shape, material in shapes:
        sigma = objects.material(material).conductivity
        rows = []
        for label, mesh in meshes:
            solver = fem.Solver(shape, sigma, 15.0, mesh)
            mismatch = [power_mismatch(solver, 1.5 * solver.scale * u, a) for u, a in sources]
            rows.append(
                {
                    "mesh": label,
                    "elements": int(solver.mesh.ne),
                    "dofs": int(solver.fes.ndof),
                    "mismatch_max": max(mismatch),
                }
            )
            print("balance", name, rows[-1], flush=True)
        out[name] = {"shape": shape, "material": material, "rows": rows}
    return out


def plot(path: Path, shell: dict, balance: dict) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    ax = axes[0]
    for k, (label, data) in enumerate(shell.items()):
        rows = data["rows"]
        worst = [max(max(e["force_error"], e["torque_error"]) for e in r["dipole"]) for r in rows]
        names = [r["mesh"] for r in rows]
        ax.semilogy(names, worst, "-o", color=f"C{k}", label=f"{label}: dipole, worst of rho/b")
        ax.semilogy(
            names,
            [max(r["uniform_loss_error"], 1e-7) for r in rows],
            "--s",
            color=f"C{k}",
            label=f"{label}: uniform-field loss",
        )
    ax.axhline(0.01, color="k", lw=0.8, ls=":")
    ax.set_ylabel("relative error, FEM vs closed form")
    ax.set_title(f"(a) aluminium shell, b = {1e3 * SHELL_RADIUS:g} mm, 15 Hz")
    ax.tick_params(axis="x", labelsize=7, rotation=15)
    ax.legend(fontsize=7)
    ax = axes[1]
    for k, (name, data) in enumerate(balance.items()):
        ax.loglog(
            [r["dofs"] for r in data["rows"]],
            [max(r["mismatch_max"], 1e-9) for r in data["rows"]],
            "-o",
            color=f"C{k}",
            label=name,
        )
    ax.set_xlabel("degrees of freedom")
    ax.set_ylabel("|P_joule - w . tau_source| / P_joule")
    ax.set_title("(b) energy balance, a rotating dipole at 1.5 ell")
    ax.legend(fontsize=7)
    save_figure(fig, path, dpi=110)


def main(argv=None) -> dict:
    args = experiment_parser(
        __file__, __doc__, "1 mm wall, coarse and default meshes", executor=False
    ).parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    # --quick: one wall on two meshes at one distance, and the shell's balance on the coarse mesh.
    shell_cases = (SHELL_WALLS[:1], SHELL_MESHES[:2], SHELL_RATIOS[1:2]) if args.quick else ()
    balance_cases = (BALANCE_SHAPES[-1:], BALANCE_MESHES[:1]) if args.quick else ()
    shell = shell_against_exact(*shell_cases)
    balance = energy_balance(*balance_cases)
    record = {"quick": bool(args.quick), "shell": shell, "energy_balance": balance}
    name = "fem_validation_quick" if args.quick else "fem_validation"
    plot(args.out / f"{name}.png", shell, balance)
    atomic_write_json(args.out / f"{name}.json", compact(record))
    return record


if __name__ == "__main__":
    main()
