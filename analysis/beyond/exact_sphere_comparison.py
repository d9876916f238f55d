"""The exact sphere against the paper's models: Table 1 (both sets) and the dipole-order model.

The exact time-averaged wrench (``eddy_drake.physics.exact``: every multipole degree, converged to 1e-9) on a
conducting sphere in the field of a rotating point dipole is projected on the five canonical
magnitudes of Table 1 (f_rho(0), tau_rho(0), f_rho(90), f_phi(90), tau_theta(90)) and compared
with Eq. 1 ("fea" and "experiment" sets) and ``physics_model`` (the exact solution's degree-1
term, Landau-Lifshitz):

* ratios model / exact over X = sigma mu0 omega r^2 (omega in Hz, Eq. 1) at several rho / r;
* ratios over rho / r at the paper's copper setup (r = 20 mm, 15 Hz, X = 0.44), down to 1.05: the
  §2.1 claim that the dipole-order model under-predicts in the near field;
* the Fig. 3 analogue: the six spherical components over theta at rho / r = 1.5 and 5, where
  Eq. 3 sets f_theta = 0 and the exact solution does not;
* the check: at rho / r = 5 (copper, 20 mm, 15 Hz, 40 A m^2), Table 1's fea f_rho(0)
  relative to exact, and the dipole-order model's error per component.

Only ratios of magnitudes are plotted, so m cancels (m = 40 A m^2 in the JSON's absolute values).

Usage: ``python -m analysis.beyond.exact_sphere_comparison [--quick] [--out DIR]``; writes
``exact_sphere_comparison.png`` and ``.json``; ``main`` returns the record.
"""

from __future__ import annotations

import numpy as np

from analysis.common.figures import plt, save_figure
from analysis.common.results import compact
from analysis.common.runner import experiment_parser
from analysis.paper.model_comparison_table import SHORT
from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.physics import exact, physics_model, wrench_model
from eddy_drake.physics.objects import MATERIALS

NAME = "exact_sphere_comparison"
RADIUS = 0.02
CONDUCTIVITY = MATERIALS["copper"].conductivity
FREQUENCY_HZ = 15.0
DIPOLE = 40.0
DISTANCE_RATIOS = (1.05, 1.2, 1.5, 2.0, 3.0, 5.0, 10.0, 20.0)
TABLE_RATIOS = (1.2, 1.5, 2.0, 3.0, 5.0, 10.0, 20.0)
X_RATIOS = (1.5, 3.0, 5.0, 20.0)
MODELS = ("physics", "fea", "experiment")
SPHERICAL = ("f_rho", "f_theta", "f_phi", "tau_rho", "tau_theta", "tau_phi")


def frequency_for(x):
    """The frequency (Hz) that gives skin parameter X = sigma mu0 f r^2 to the copper sphere."""
    return np.asarray(x, dtype=float) / (CONDUCTIVITY * wrench_model.MU0 * RADIUS**2)


def exact_canonical(distance_ratio, frequency_hz) -> np.ndarray:
    """The five canonical magnitudes of the exact wrench, (..., 5) in ``COMPONENTS`` order.

    rho along +x; on the axis omega_hat = +x, in the equatorial plane omega_hat = +z, so
    i_phi = omega_hat x rho_hat = +y and i_theta = -omega_hat.
    """
    q = np.asarray(distance_ratio, dtype=float)
    f = np.asarray(frequency_hz, dtype=float)
    q, f = np.broadcast_arrays(q, f)
    rho = np.zeros(q.shape + (3,))
    rho[..., 0] = q * RADIUS
    on_axis = exact.sphere_wrench(rho, [1.0, 0, 0], DIPOLE, RADIUS, CONDUCTIVITY, frequency_hz=f)
    equator = exact.sphere_wrench(rho, [0, 0, 1.0], DIPOLE, RADIUS, CONDUCTIVITY, frequency_hz=f)
    return np.stack(
        [on_axis[..., 0], on_axis[..., 3], equator[..., 0], equator[..., 1], -equator[..., 5]],
        axis=-1,
    )


def model_canonical(model: str, distance_ratio, frequency_hz) -> np.ndarray:
    distance = np.asarray(distance_ratio, dtype=float) * RADIUS
    if model == "physics":
        return physics_model.canonical_magnitudes(
            DIPOLE, distance, RADIUS, CONDUCTIVITY, frequency_hz=frequency_hz
        )
    return wrench_model.canonical_magnitudes(
        DIPOLE, distance, RADIUS, CONDUCTIVITY, frequency_hz=frequency_hz, coefficients=model
    )


def spherical_components(wrench, theta, phi_axis=None):
    """(f_rho, f_theta, f_phi, tau_rho, tau_theta, tau_phi) for omega_hat = z, rho in the x-z plane."""
    rho_hat = np.stack([np.sin(theta), np.zeros_like(theta), np.cos(theta)], axis=-1)
    theta_hat = np.stack([np.cos(theta), np.zeros_like(theta), -np.sin(theta)], axis=-1)
    phi_hat = np.broadcast_to([0.0, 1.0, 0.0], rho_hat.shape)
    basis = (rho_hat, theta_hat, phi_hat)
    f, tau = wrench[..., :3], wrench[..., 3:]
    return np.stack(
        [np.sum(f * e, axis=-1) for e in basis] + [np.sum(tau * e, axis=-1) for e in basis],
        axis=-1,
    )


def theta_sweep(distance_ratio: float, thetas):
    """The six components over theta for every model (omega_hat = +z)."""
    rho = (
        distance_ratio
        * RADIUS
        * np.stack([np.sin(thetas), np.zeros_like(thetas), np.cos(thetas)], axis=-1)
    )
    axis = np.array([0.0, 0.0, 1.0])
    wrenches = {
        "exact": exact.sphere_wrench(rho, axis, DIPOLE, RADIUS, CONDUCTIVITY),
        "physics": physics_model.sphere_wrench(rho, axis, DIPOLE, RADIUS, CONDUCTIVITY),
    }
    for name in ("fea", "experiment"):
        wrenches[name] = wrench_model.sphere_wrench(
            rho, axis, DIPOLE, RADIUS, CONDUCTIVITY, coefficients=name
        )
    return {name: spherical_components(w, thetas) for name, w in wrenches.items()}


def markdown_table(ratios: dict, distance_ratios) -> str:
    names = wrench_model.COMPONENTS
    header = "| ρ/r | " + " | ".join(
        f"{model} {SHORT[n]}" for model in ("physics", "fea") for n in names
    )
    lines = [header + " |", "|" + "---|" * (1 + 2 * len(names))]
    for i, q in enumerate(distance_ratios):
        cells = [f"{q:g}"]
        for model in ("physics", "fea"):
            cells += [f"{ratios[model][i, k]:.2f}" for k in range(len(names))]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(path, x_values, x_ratios, distance_ratios, near_ratios, thetas, sweeps):
    names = wrench_model.COMPONENTS
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5))
    styles = {"physics": "-", "fea": "--", "experiment": ":"}
    for panel, q in zip(axes[0, :2], (1.5, 5.0), strict=True):
        for model in MODELS:
            for k, name in enumerate(names):
                panel.loglog(
                    x_values,
                    x_ratios[model][X_RATIOS.index(q)][:, k],
                    styles[model],
                    color=colours[k],
                    label=f"{SHORT[name]}" if model == "physics" else None,
                )
        panel.axhline(1.0, color="k", lw=0.8)
        panel.set_title(f"model / exact over X, ρ/r = {q:g}")
        panel.set_xlabel("X = σ μ0 ω r² (ω in Hz)")
        panel.set_ylim(0.05, 30)
        panel.grid(True, which="both", alpha=0.3)
    axes[0, 0].set_ylabel("ratio to the exact sphere")
    axes[0, 0].legend(title="— physics, -- fea, ··· experiment", fontsize=8, loc="upper right")
    panel = axes[0, 2]
    for model in MODELS:
        for k, name in enumerate(names):
            panel.semilogx(
                distance_ratios,
                near_ratios[model][:, k],
                styles[model] + "o",
                ms=3,
                color=colours[k],
                label=SHORT[name] if model == "physics" else None,
            )
    panel.axhline(1.0, color="k", lw=0.8)
    panel.set_title("model / exact over ρ/r (Cu, 20 mm, 15 Hz, X = 0.44)")
    panel.set_xlabel("ρ / r")
    panel.set_ylim(0.0, 2.3)
    panel.grid(True, which="both", alpha=0.3)
    for column, q in enumerate((1.5, 5.0)):
        sweep = sweeps[q]
        force_scale, force_unit = (1.0, "N") if q < 2 else (1e3, "mN")
        for row_panel, group, title in (
            (axes[1, 0] if column == 0 else axes[1, 1], (0, 1, 2), "forces"),
        ):
            for k in group:
                for model, line in (("exact", "-"), ("physics", "--"), ("fea", ":")):
                    row_panel.plot(
                        np.degrees(thetas),
                        sweep[model][:, k] * force_scale,
                        line,
                        color=colours[k],
                        label=f"{SPHERICAL[k]}" if model == "exact" else None,
                    )
            row_panel.set_title(f"{title} over θ, ρ/r = {q:g} (— exact, -- physics, ··· fea)")
            row_panel.set_xlabel("θ (deg)")
            row_panel.set_ylabel(force_unit)
            row_panel.grid(True, alpha=0.3)
            row_panel.legend(fontsize=8)
    panel = axes[1, 2]
    sweep = sweeps[1.5]
    for k in (3, 4, 5):
        for model, line in (("exact", "-"), ("physics", "--"), ("fea", ":")):
            panel.plot(
                np.degrees(thetas),
                sweep[model][:, k] * 1e3,
                line,
                color=colours[k],
                label=SPHERICAL[k] if model == "exact" else None,
            )
    panel.set_title("torques over θ, ρ/r = 1.5")
    panel.set_xlabel("θ (deg)")
    panel.set_ylabel("mN m")
    panel.grid(True, alpha=0.3)
    panel.legend(fontsize=8)
    fig.suptitle(
        "Exact conducting sphere (all multipoles) vs Table 1 and the dipole-order model; "
        f"copper r = {RADIUS * 1e3:g} mm, m = {DIPOLE:g} A m²"
    )
    save_figure(fig, path, dpi=110)


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, "coarser X and theta grids", executor=False)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    x_values = np.geomspace(1e-2, 1e2, 9 if args.quick else 41)
    thetas = np.radians(np.arange(0.0, 181.0, 30.0 if args.quick else 5.0))
    frequencies = frequency_for(x_values)

    x_ratios = {model: [] for model in MODELS}
    for q in X_RATIOS:
        reference = exact_canonical(q, frequencies)
        for model in MODELS:
            x_ratios[model].append(model_canonical(model, q, frequencies) / reference)
    distance_ratios = np.asarray(DISTANCE_RATIOS)
    reference = exact_canonical(distance_ratios, FREQUENCY_HZ)
    near_ratios = {
        model: model_canonical(model, distance_ratios, FREQUENCY_HZ) / reference for model in MODELS
    }
    table_ratios = np.asarray(TABLE_RATIOS)
    table_reference = exact_canonical(table_ratios, FREQUENCY_HZ)
    table = {
        model: model_canonical(model, table_ratios, FREQUENCY_HZ) / table_reference
        for model in MODELS
    }
    sweeps = {q: theta_sweep(q, thetas) for q in (1.5, 5.0)}
    # f_theta (Eq. 3 sets it to 0) relative to the largest force component, exact and physics
    f_theta_share = {
        str(q): {
            model: float(
                np.abs(sweeps[q][model][:, 1]).max() / np.abs(sweeps[q][model][:, :3]).max()
            )
            for model in ("exact", "physics")
        }
        for q in sweeps
    }
    at_five = {
        model: dict(
            zip(
                wrench_model.COMPONENTS,
                near_ratios[model][DISTANCE_RATIOS.index(5.0)].tolist(),
                strict=True,
            )
        )
        for model in MODELS
    }
    issue_check = {
        "setup": "copper, r = 20 mm, 15 Hz, m = 40 A m^2, rho / r = 5",
        "fea_f_rho_0_over_exact": at_five["fea"]["f_rho_0"],
        "physics_abs_error_range": [
            float(np.min(np.abs(np.array(list(at_five["physics"].values())) - 1.0))),
            float(np.max(np.abs(np.array(list(at_five["physics"].values())) - 1.0))),
        ],
        "ratios_at_5": at_five,
    }
    text = (
        "model / exact at the canonical positions, copper r = 20 mm, 15 Hz (X = "
        f"{float(CONDUCTIVITY * wrench_model.MU0 * FREQUENCY_HZ * RADIUS**2):.3g})\n\n"
        + markdown_table(table, TABLE_RATIOS)
        + f"\n\nAt rho/r = 5: fea f_rho(0) / exact = {issue_check['fea_f_rho_0_over_exact']:.2f}; "
        f"the dipole-order model is off by {100 * issue_check['physics_abs_error_range'][0]:.1f}-"
        f"{100 * issue_check['physics_abs_error_range'][1]:.1f} %.\n"
        f"max |f_theta| / max |f| over theta: {f_theta_share}\n"
    )
    print(text)
    plot(args.out / f"{NAME}.png", x_values, x_ratios, distance_ratios, near_ratios, thetas, sweeps)
    record = {
        "description": "model / exact-sphere ratios of Table 1's canonical magnitudes",
        "radius_m": RADIUS,
        "conductivity_S_per_m": CONDUCTIVITY,
        "dipole_A_m2": DIPOLE,
        "frequency_hz": FREQUENCY_HZ,
        "skin_parameter_definition": "X = sigma mu0 f r^2, f in Hz (Eq. 1); set through f",
        "components": list(wrench_model.COMPONENTS),
        "exact_tolerance": exact.DEFAULT_TOLERANCE,
        "issue_check": issue_check,
        "over_distance_ratio": {
            "distance_ratios": list(DISTANCE_RATIOS),
            "exact_magnitudes": reference.tolist(),
            "ratios": {model: near_ratios[model].tolist() for model in MODELS},
        },
        "over_skin_parameter": {
            "skin_parameters": x_values.tolist(),
            "distance_ratios": list(X_RATIOS),
            "ratios": {
                model: [r.tolist() for r in x_ratios[model]] for model in MODELS
            },  # [distance_ratio][X][component]
        },
        "theta_sweep": {
            "thetas_deg": np.degrees(thetas).tolist(),
            "components": list(SPHERICAL),
            "by_distance_ratio": {
                str(q): {model: v.tolist() for model, v in sweeps[q].items()} for q in sweeps
            },
        },
        "f_theta_share": f_theta_share,
        "markdown": text,
    }
    atomic_write_json(args.out / f"{NAME}.json", compact(record))
    return record


if __name__ == "__main__":
    main()
