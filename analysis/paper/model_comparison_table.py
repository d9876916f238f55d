"""Eq. 1 (both Table 1 sets) against the far-field physics model over (rho/r, X).

For each rho/r in {1.5, 3, 5, 10, 20} and skin parameter X = sigma mu0 omega r^2 (omega in Hz, as in
Eq. 1) in {0.01, 0.1, 1, 10, 100}, prints the ratio physics / Eq. 1 of the five canonical magnitudes
(Table 1 rows) for both coefficient sets as a markdown table and writes the full grid to JSON.

Both models depend on the geometry only through (rho/r)^-7 r^-4 (forces) and (rho/r)^-6 r^-3
(torques): Table 1's c4 and c5 are exactly the induced-dipole exponents, and the polarizability
depends on r and sigma only through a / delta = sqrt(pi X).  So the ratios depend on X alone; the
script checks this over the rho/r grid and prints one row per X.  The physics model is a far-field
result: its agreement at rho/r = 1.5 says nothing about the near field, where Eq. 1 itself is said
to underpredict (§2.1).

Usage: ``python -m analysis.paper.model_comparison_table [--out DIR]``; writes
``model_comparison_table.json`` (and returns the markdown text from ``main``).
"""

from __future__ import annotations

import json

import numpy as np

from analysis.common.runner import experiment_parser
from eddy_drake.physics import physics_model, wrench_model
from eddy_drake.physics.objects import MATERIALS

NAME = "model_comparison_table"
DISTANCE_RATIOS = (1.5, 3.0, 5.0, 10.0, 20.0)
SKIN_PARAMETERS = (0.01, 0.1, 1.0, 10.0, 100.0)
#: A 20 mm copper sphere; X is set through the frequency (the ratios depend on X only).
RADIUS = 0.02
CONDUCTIVITY = MATERIALS["copper"].conductivity
SHORT = {
    "f_rho_0": "f_ρ(0)",
    "tau_rho_0": "τ_ρ(0)",
    "f_rho_90": "f_ρ(90)",
    "f_phi_90": "f_φ(90)",
    "tau_theta_90": "τ_θ(90)",
}


def ratio_grid(distance_ratios=DISTANCE_RATIOS, skin_parameters=SKIN_PARAMETERS):
    """physics / Eq. 1, shape (sets=2, len(distance_ratios), len(skin_parameters), 5)."""
    q = np.asarray(distance_ratios, dtype=float)[:, None]
    x = np.asarray(skin_parameters, dtype=float)[None, :]
    frequency_hz = x / (CONDUCTIVITY * wrench_model.MU0 * RADIUS**2)
    distance = q * RADIUS
    physics = physics_model.canonical_magnitudes(
        1.0, distance, RADIUS, CONDUCTIVITY, frequency_hz=frequency_hz
    )
    ratios = []
    for name in ("fea", "experiment"):
        empirical = wrench_model.canonical_magnitudes(
            1.0, distance, RADIUS, CONDUCTIVITY, frequency_hz=frequency_hz, coefficients=name
        )
        ratios.append(physics / empirical)
    return np.stack(ratios)


def markdown_table(ratios_by_x: np.ndarray, skin_parameters=SKIN_PARAMETERS) -> str:
    """One row per X: a/delta, then physics/Eq. 1 for FEA and experiment sets."""
    names = wrench_model.COMPONENTS
    header = (
        "| X | a/δ | "
        + " | ".join(f"FEA {SHORT[n]}" for n in names)
        + " | "
        + " | ".join(f"exp. {SHORT[n]}" for n in names)
        + " |"
    )
    lines = [header, "|" + "---|" * (2 + 2 * len(names))]
    for j, x in enumerate(skin_parameters):
        cells = [f"{x:g}", f"{np.sqrt(np.pi * x):.3g}"]
        cells += [f"{ratios_by_x[0, j, k]:.2f}" for k in range(len(names))]
        cells += [f"{ratios_by_x[1, j, k]:.2f}" for k in range(len(names))]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> str:
    parser = experiment_parser(
        __file__, __doc__, "the same (the script takes seconds)", executor=False
    )
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    grid = ratio_grid()
    # Spread over rho/r at fixed X: the ratios are expected to be identical up to rounding.
    spread = float(np.max(np.abs(grid / grid[:, :1] - 1.0)))
    table = markdown_table(grid[:, 0])
    text = (
        "physics / Eq. 1 at the canonical positions (ratios > 1: the physics model predicts more)\n\n"
        + table
        + f"\n\nIdentical for rho/r in {list(DISTANCE_RATIOS)} (max relative spread {spread:.1e}).\n"
    )
    print(text)
    record = {
        "description": "physics_model / Eq. 1 ratios of the canonical magnitudes",
        "radius_m": RADIUS,
        "conductivity_S_per_m": CONDUCTIVITY,
        "skin_parameter_definition": "X = sigma mu0 f r^2, f in Hz (Eq. 1); set through f",
        "distance_ratios": list(DISTANCE_RATIOS),
        "skin_parameters": list(SKIN_PARAMETERS),
        "components": list(wrench_model.COMPONENTS),
        "max_relative_spread_over_distance_ratio": spread,
        "ratios": {
            name: grid[s].tolist()  # [distance_ratio][skin_parameter][component]
            for s, name in enumerate(("fea", "experiment"))
        },
    }
    (args.out / f"{NAME}.json").write_text(json.dumps(record, indent=2))
    return text


if __name__ == "__main__":
    main()
