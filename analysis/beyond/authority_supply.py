"""Supply sensitivity of the authority ratio: superposition / one at a time under other
power-supply limits than the default one 10 A supply per Omnimagnet.

The paper is silent on how the supplies would be shared when several Omnimagnets run at once (its
rig drives one at a time).  The authority maps (``analysis/beyond/authority.py``) assume one 10 A supply
per Omnimagnet; here the same guaranteed planar force and torque (``eddy_drake.control.authority``: the
smallest over 12 planar force directions, and over +-tau_z in the tank or +-tau_x,y,z in 6-DOF) on
a coarser grid, for three supply limits:

* ``per_omnimagnet_10A`` (the default): each source's supply peak max_t sum_c |i_c(t)| <= 10 A;
  with the default hardware the dipole cap (40 A m^2) implies it, so every source has the cap;
* ``none`` (no supply limit): the coil (8 A), voltage and dipole caps only; again the dipole cap
  binds (``phasor_drive.dipole_cap_is_binding``), so the same as the default: the default ratio
  does not depend on the supply at all;
* ``shared_10A``: one 10 A supply for all sources, max_t sum_i sum_c |i_ic(t)| <= 10 A.  Since
  max_t of a sum <= the sum of the maxima, any split of the budget, source i getting w_i 10 A
  (sum w_i = 1), is feasible; each split gives per-source caps c_i
  (``phasor_drive.effective_dipole_cap`` with a w_i 10 A supply) and the superposition authority
  under those caps (variables rescaled, x_i = c_i z_i).  We take the best of three splits per
  direction: equal; all on the source that alone pushes hardest (exactly the one-at-a-time
  command, so superposition never loses); and w_i proportional to that source's own authority.
  A lower bound of the shared-supply authority (the true optimum couples the sources' phases
  through the instantaneous sum).  One at a time is the same under all three: one source alone
  uses the whole budget, and its rotating dipole at 40 A m^2 needs at most 9.9 A.

Copper r = 2 cm, dipole-order model, 15 Hz (as ``analysis/beyond/authority.py``).

Usage: ``python -m analysis.beyond.authority_supply [--quick] [--grid N] [--out DIR]``.
Writes ``authority_supply.json`` and ``authority_supply.png``.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np

from analysis.beyond import authority as authority_maps
from analysis.common.figures import plt, save_figure
from analysis.common.results import write_outputs
from analysis.common.runner import experiment_parser, print_table
from eddy_drake.control import authority
from eddy_drake.physics import superposition as sp
from eddy_drake.physics.sources import OmnimagnetLimits
from eddy_drake.rig import phasor_drive

NAME = "authority_supply"
LIMITS = OmnimagnetLimits()
RADIUS = 0.02
CONDUCTIVITY = 5.8e7
SUPPLIES = ("per_omnimagnet_10A", "none", "shared_10A")
SPLITS = ("equal", "strongest_source", "proportional")


def caps_for(supply: str, weights) -> np.ndarray:
    """Per-source dipole caps (n,) under ``supply`` for a budget split ``weights`` (n,)."""
    weights = np.asarray(weights, dtype=float)
    if supply == "per_omnimagnet_10A":
        return np.full(len(weights), phasor_drive.effective_dipole_cap(LIMITS))
    if supply == "none":
        unlimited = dataclasses.replace(LIMITS, max_supply_current=1e9)
        return np.full(len(weights), phasor_drive.effective_dipole_cap(unlimited))
    caps = np.zeros(len(weights))
    for i, w in enumerate(weights):
        if w > 0.0:
            limits = dataclasses.replace(LIMITS, max_supply_current=w * LIMITS.max_supply_current)
            caps[i] = phasor_drive.effective_dipole_cap(limits)
    return caps


def capped_authority(matrices, direction, caps, starts) -> float:
    """Superposition authority along ``direction`` with per-source caps (x_i = c_i z_i)."""
    scale = np.repeat(np.asarray(caps) / LIMITS.max_dipole, 3)
    scaled = matrices * scale[None, :, None] * scale[None, None, :]
    return float(
        authority.superposition_authority(
            scaled, direction[None], starts, max_dipole=LIMITS.max_dipole
        )[0]
    )


def point_authority(model, layout, sphere, directions, starts) -> dict:
    """{supply: (d,) superposition authority} and the one-at-a-time authority (d,) at a point."""
    matrices = model.wrench_matrices(sphere)
    count = layout.count
    one = authority.one_at_a_time(
        layout.positions,
        sphere,
        directions,
        radius=RADIUS,
        conductivity=CONDUCTIVITY,
        max_dipole=LIMITS.max_dipole,
    )
    # Each source's own authority (a one-source layout), for the shared supply's splits.
    own = np.array(
        [
            authority.one_at_a_time(
                layout.positions[i : i + 1],
                sphere,
                directions,
                radius=RADIUS,
                conductivity=CONDUCTIVITY,
                max_dipole=LIMITS.max_dipole,
            )
            for i in range(count)
        ]
    )  # (n, d)
    result = {}
    for supply in SUPPLIES:
        values = np.zeros(len(directions))
        for k, e in enumerate(directions):
            if supply != "shared_10A":
                values[k] = capped_authority(matrices, e, caps_for(supply, np.ones(count)), starts)
                continue
            best = -np.inf
            positive = np.clip(own[:, k], 0.0, None)
            splits = {
                "equal": np.full(count, 1.0 / count),
                "strongest_source": np.eye(count)[int(np.argmax(own[:, k]))],
                "proportional": positive / positive.sum() if positive.sum() > 0 else None,
            }
            for weights in splits.values():
                if weights is not None:
                    best = max(
                        best, capped_authority(matrices, e, caps_for(supply, weights), starts)
                    )
            values[k] = best
        result[supply] = values
    return result, one


def run_map(name, layout, extent, grid, rng) -> dict:
    xs = np.linspace(-extent, extent, grid)
    force_dirs, torque_dirs = authority.wrench_directions("tank" if name == "tank" else "6dof")
    directions = np.vstack([force_dirs, torque_dirs])
    nf = len(force_dirs)
    model = sp.DipoleOrderModel(layout.positions, RADIUS, CONDUCTIVITY, LIMITS.frequency_hz)
    starts = authority.seed_maker(rng)
    ratios = {s: {"force": [], "torque": []} for s in SUPPLIES}
    for y in xs:
        for x in xs:
            sup, one = point_authority(model, layout, np.array([x, y, 0.0]), directions, starts)
            for supply, values in sup.items():
                ratios[supply]["force"].append(values[:nf].min() / one[:nf].min())
                ratios[supply]["torque"].append(values[nf:].min() / one[nf:].min())
    return {
        supply: {
            "guaranteed_force_ratio_median": float(np.median(r["force"])),
            "guaranteed_force_ratio_min": float(np.min(r["force"])),
            "guaranteed_torque_ratio_median": float(np.median(r["torque"])),
            "guaranteed_torque_ratio_min": float(np.min(r["torque"])),
        }
        for supply, r in ratios.items()
    } | {"sources": layout.count, "grid": grid, "extent_m": extent}


def plot(summary: dict, path: Path) -> None:
    names = list(summary)
    figure, axes = plt.subplots(1, 2, figsize=(10, 4))
    x = np.arange(len(names))
    for ax, key, label in (
        (axes[0], "guaranteed_force_ratio_median", "guaranteed planar force"),
        (axes[1], "guaranteed_torque_ratio_median", "guaranteed torque"),
    ):
        for k, supply in enumerate(SUPPLIES):
            values = [summary[n][supply][key] for n in names]
            ax.bar(x + (k - 1) * 0.27, values, 0.27, label=supply.replace("_", " "))
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_xticks(x)
        ax.set_xticklabels([f"{n} (n={summary[n]['sources']})" for n in names])
        ax.set_yscale("log")
        ax.set_title(f"{label}: superposition / one at a time (median)", fontsize=10)
    axes[0].legend(fontsize=8)
    figure.suptitle("Supply limit sensitivity (copper r = 2 cm, dipole-order model)", fontsize=11)
    save_figure(figure, path, dpi=110)


#: The wrench kinds whose guaranteed ratios the table prints.
KINDS = ("force", "torque")


def main(argv=None) -> dict:
    parser = experiment_parser(
        __file__, __doc__, "a 2 x 2 grid, the tank and 2 sources", executor=False
    )
    parser.add_argument("--grid", type=int, default=5)
    args = parser.parse_args(argv)
    grid = 2 if args.quick else args.grid
    summary = authority_maps.run_maps(run_map, grid, args.quick)
    print_table(
        [("map", "8s"), ("supply", "20s"), ("force ratio", "11.3g"), ("torque ratio", "12.3g")],
        [
            (name, supply, *(block[supply][f"guaranteed_{kind}_ratio_median"] for kind in KINDS))
            for name, block in summary.items()
            for supply in SUPPLIES
        ],
    )
    record = {
        "quick": bool(args.quick),
        "radius_m": RADIUS,
        "conductivity_S_per_m": CONDUCTIVITY,
        "supplies": list(SUPPLIES),
        "shared_supply_splits": list(SPLITS),
        "maps": summary,
    }
    draw = functools.partial(plot, summary)
    return write_outputs(args.out, NAME, record, draw, rounded=True, indent=2, strict=True)


if __name__ == "__main__":
    main()
