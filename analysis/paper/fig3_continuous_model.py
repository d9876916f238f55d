"""Fig. 3-style plot: the six wrench components over theta for the paper's FEA setup (§2.2).

The continuous-in-position model (Eqs. 2-7 on Eq. 1 with either Table 1 set) and the far-field
physics model (``eddy_drake.physics.physics_model``) are evaluated through their world-frame
``sphere_wrench`` and projected on the spherical basis of Eqs. 10, 13, 14, for theta = 0..180 deg in
15 deg steps (the FEA positions of Fig. 3) with m = 200 A m^2, 10 Hz, r = 50 mm, rho = 500 mm, copper.

Usage: ``python analysis/paper/fig3_continuous_model.py [--out DIR]``; writes ``fig3_continuous_model.png``
and ``.json`` into DIR (default ``analysis/results``).  ``main(argv)`` returns the PNG path.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D

from analysis.common.figures import plt
from analysis.common.runner import experiment_parser
from eddy_drake.physics import physics_model, wrench_model
from eddy_drake.physics.objects import MATERIALS

NAME = "fig3_continuous_model"

#: The FEA setup of §2.2.
SETUP = {
    "dipole_strength_A_m2": 200.0,
    "frequency_hz": 10.0,
    "radius_m": 0.05,
    "distance_m": 0.5,
    "conductivity_S_per_m": MATERIALS["copper"].conductivity,
}
THETAS_DEG = np.arange(0.0, 181.0, 15.0)
COMPONENTS = ("f_rho", "f_theta", "f_phi", "tau_rho", "tau_theta", "tau_phi")
MODELS = ("fea", "experiment", "physics")
MODEL_LABELS = {
    "fea": "Eqs. 2-7, Table 1 FEA set",
    "experiment": "Eqs. 2-7, Table 1 experiment set",
    "physics": "far-field physics (induced dipole)",
}


def spherical_components(thetas_deg=THETAS_DEG, setup=SETUP) -> dict[str, np.ndarray]:
    """(len(thetas), 6) arrays of COMPONENTS per model.

    omega_hat = e_z and rho in the x-z plane, so that i_rho = (sin, 0, cos), i_theta = (cos, 0, -sin)
    and i_phi = e_y: Eqs. 13-14 for 0 < theta < 180 deg, extended continuously to the axis.
    """
    thetas = np.radians(np.asarray(thetas_deg, dtype=float))
    zeros = np.zeros_like(thetas)
    i_rho = np.stack([np.sin(thetas), zeros, np.cos(thetas)], axis=-1)
    i_theta = np.stack([np.cos(thetas), zeros, -np.sin(thetas)], axis=-1)
    i_phi = np.stack([zeros, zeros + 1.0, zeros], axis=-1)
    rho = setup["distance_m"] * i_rho
    omega_hat = np.array([0.0, 0.0, 1.0])
    args = (
        rho,
        omega_hat,
        setup["dipole_strength_A_m2"],
        setup["radius_m"],
        setup["conductivity_S_per_m"],
    )
    wrenches = {
        name: wrench_model.sphere_wrench(
            *args, frequency_hz=setup["frequency_hz"], coefficients=name
        )
        for name in ("fea", "experiment")
    }
    wrenches["physics"] = physics_model.sphere_wrench(*args, frequency_hz=setup["frequency_hz"])
    result = {}
    for name, wrench in wrenches.items():
        columns = [
            np.sum(wrench[:, part] * basis, axis=-1)
            for part in (slice(0, 3), slice(3, 6))
            for basis in (i_rho, i_theta, i_phi)
        ]
        result[name] = np.stack(columns, axis=-1)
    return result


def plot(thetas_deg, components: dict[str, np.ndarray], path: Path, setup=SETUP) -> None:
    colors = ("tab:blue", "tab:orange", "tab:green")
    styles = {"fea": ("-", "o"), "experiment": ("--", "s"), "physics": (":", "^")}
    figure, axes = plt.subplots(1, 2, figsize=(12, 5.2), constrained_layout=True)
    panels = (
        (
            axes[0],
            slice(0, 3),
            1e6,
            "force component (µN)",
            ("$f_\\rho$", "$f_\\theta$", "$f_\\phi$"),
        ),
        (
            axes[1],
            slice(3, 6),
            1e6,
            "torque component (µN·m)",
            ("$\\tau_\\rho$", "$\\tau_\\theta$", "$\\tau_\\phi$"),
        ),
    )
    for axis, part, scale, ylabel, labels in panels:
        for model in MODELS:
            linestyle, marker = styles[model]
            values = components[model][:, part] * scale
            for k in range(3):
                axis.plot(
                    thetas_deg,
                    values[:, k],
                    linestyle=linestyle,
                    marker=marker,
                    markersize=4,
                    color=colors[k],
                )
        axis.axhline(0.0, color="0.6", linewidth=0.8)
        axis.set_xlabel("polar angle θ from the rotation axis (deg)")
        axis.set_ylabel(ylabel)
        axis.set_xticks(np.arange(0, 181, 30))
        axis.set_xlim(0, 180)
        axis.grid(alpha=0.3)
        component_handles = [
            Line2D([], [], color=colors[k], linewidth=2, label=labels[k]) for k in range(3)
        ]
        axis.legend(handles=component_handles, loc="upper right", fontsize=10)
    model_handles = [
        Line2D(
            [],
            [],
            color="k",
            linestyle=styles[m][0],
            marker=styles[m][1],
            markersize=5,
            label=MODEL_LABELS[m],
        )
        for m in MODELS
    ]
    figure.legend(handles=model_handles, loc="outside lower center", ncol=3, fontsize=10)
    axes[0].set_title("force (Fig. 3b)")
    axes[1].set_title("torque (Fig. 3d)")
    figure.suptitle(
        f"Wrench on a copper sphere vs θ: m = {setup['dipole_strength_A_m2']:g} A·m², "
        f"{setup['frequency_hz']:g} Hz, r = {1e3 * setup['radius_m']:g} mm, "
        f"ρ = {1e3 * setup['distance_m']:g} mm"
    )
    figure.savefig(path, dpi=130)
    plt.close(figure)


def main(argv=None) -> Path:
    """Writes the PNG and JSON into ``--out`` (default analysis/results); returns the PNG path."""
    parser = experiment_parser(
        __file__, __doc__, "the same (the script takes seconds)", executor=False
    )
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    components = spherical_components(THETAS_DEG)
    png = args.out / f"{NAME}.png"
    plot(THETAS_DEG, components, png)
    record = {
        "description": "Wrench components in the spherical basis of Eqs. 10, 13, 14 (N, N m)",
        "setup": SETUP,
        "theta_deg": THETAS_DEG.tolist(),
        "components": list(COMPONENTS),
        "models": {
            model: {name: components[model][:, k].tolist() for k, name in enumerate(COMPONENTS)}
            for model in MODELS
        },
        "physics_over_empirical_at_canonical_positions": canonical_ratios(),
    }
    (args.out / f"{NAME}.json").write_text(json.dumps(record, indent=2))
    print(f"wrote {png} and {png.with_suffix('.json')}")
    return png


def canonical_ratios(setup=SETUP) -> dict[str, dict[str, float]]:
    """physics / Eq. 1 for the five Table 1 rows, per coefficient set."""
    # The same sphere, source and drive for both models.
    arguments = [
        setup[key]
        for key in ("dipole_strength_A_m2", "distance_m", "radius_m", "conductivity_S_per_m")
    ]
    physics = physics_model.canonical_magnitudes(*arguments, frequency_hz=setup["frequency_hz"])
    ratios = {}
    for name in ("fea", "experiment"):
        empirical = wrench_model.canonical_magnitudes(
            *arguments, frequency_hz=setup["frequency_hz"], coefficients=name
        )
        ratios[name] = {
            c: float(p / e)
            for c, p, e in zip(wrench_model.COMPONENTS, physics, empirical, strict=True)
        }
    return ratios


if __name__ == "__main__":
    main()
