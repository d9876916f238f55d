"""Actuation authority: one source at a time versus superposition (the paper's §6 expectation).

For a sphere at each point of a map and each direction e, the authority is the largest wrench
component e . w any command within the limits produces (the other components free); the numerics
are ``eddy_drake.control.authority`` (its docstring has the method):

* one at a time (the paper): one source, one rotating dipole of strength <= m_max, under the
  dipole-order model, the axis maximum on a Fibonacci grid of ``authority.AXES`` axes per source;
* superposition: every source's phasor at once within the per-source dipole cap, solved by
  ``superposition_kernels.solve_hybrid``.  (Maximising an indefinite quadratic form is itself
  nonconvex; the solver's result is a lower bound of the true authority, so the ratios below are
  conservative.)

Maps: the tank (4 sources under the plane z = 0 at ``tank_layout``, the sphere in the plane) and the
6-DOF workspace (2, 4, 6 equidistant sources at 0.1 m, the sphere in the plane z = 0 within 3 cm of
the centre).  Per point: the planar force authority in ``DIRECTIONS`` directions of the xy plane
(we map the smallest, the force guaranteed in every planar direction) and the torque authority
(tank: the smaller of +tau_z and -tau_z; 6-DOF: the smallest over +-x, +-y, +-z).  Copper,
r = 2 cm, 15 Hz.

The paper expects "better-than-linear performance increases" from superposition: we report the
ratio superposition / one-at-a-time against n.  Coherent fields from n sources give up to n times
the field and so up to n^2 times the force (a quadratic form), while one at a time cannot grow with
n at a point that one source dominates.

Usage: python -m analysis.beyond.authority [--grid N] [--quick] [--out DIR]
Writes authority.json and authority_maps.png into DIR (default analysis/results/).
"""

from __future__ import annotations

import time

import numpy as np

from analysis.common.figures import save_figure
from analysis.common.results import compact
from analysis.common.runner import experiment_parser, print_table
from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.control import authority
from eddy_drake.physics import superposition as sp
from eddy_drake.physics.sources import OmnimagnetLimits, equidistant_layout, tank_layout

LIMITS = OmnimagnetLimits()
RADIUS = 0.02
CONDUCTIVITY = 5.8e7
DIRECTIONS = authority.PLANAR_DIRECTIONS


def run_map(name, layout, extent, grid, rng):
    xs = np.linspace(-extent, extent, grid)
    force_dirs, torque_dirs = authority.wrench_directions("tank" if name == "tank" else "6dof")
    directions = np.vstack([force_dirs, torque_dirs])
    model = sp.DipoleOrderModel(layout.positions, RADIUS, CONDUCTIVITY, LIMITS.frequency_hz)
    starts = authority.seed_maker(rng)
    spheres = np.stack(np.meshgrid(xs, xs, [0.0], indexing="xy"), axis=-1)[
        :, :, 0
    ]  # [row=y, col=x]
    one = authority.one_at_a_time(
        layout.positions,
        spheres,
        directions,
        radius=RADIUS,
        conductivity=CONDUCTIVITY,
        max_dipole=LIMITS.max_dipole,
        frequency_hz=LIMITS.frequency_hz,
    )
    sup = np.zeros((grid, grid, len(directions)))
    for row in range(grid):
        for col in range(grid):
            sup[row, col] = authority.superposition_authority(
                model.wrench_matrices(spheres[row, col]),
                directions,
                starts,
                max_dipole=LIMITS.max_dipole,
            )
    nf = len(force_dirs)
    result = {
        "sources": layout.count,
        "extent_m": extent,
        "grid": grid,
        "x_m": xs.tolist(),
        "force_one_min_N": one[:, :, :nf].min(axis=2),
        "force_sup_min_N": sup[:, :, :nf].min(axis=2),
        "torque_one_min_Nm": one[:, :, nf:].min(axis=2),
        "torque_sup_min_Nm": sup[:, :, nf:].min(axis=2),
        "force_ratio_all_directions": sup[:, :, :nf] / one[:, :, :nf],
        "torque_ratio_all_directions": sup[:, :, nf:] / one[:, :, nf:],
    }
    return result


def summarise(maps):
    summary = {}
    for name, m in maps.items():
        force_ratio = m["force_sup_min_N"] / m["force_one_min_N"]
        torque_ratio = m["torque_sup_min_Nm"] / m["torque_one_min_Nm"]
        summary[name] = {
            "sources": m["sources"],
            "guaranteed_planar_force_one_median_N": float(np.median(m["force_one_min_N"])),
            "guaranteed_planar_force_sup_median_N": float(np.median(m["force_sup_min_N"])),
            "guaranteed_force_ratio_median": float(np.median(force_ratio)),
            "guaranteed_force_ratio_min": float(force_ratio.min()),
            "per_direction_force_ratio_median": float(np.median(m["force_ratio_all_directions"])),
            "guaranteed_torque_ratio_median": float(np.median(torque_ratio)),
            "per_direction_torque_ratio_median": float(np.median(m["torque_ratio_all_directions"])),
            "better_than_linear_force": bool(np.median(force_ratio) > m["sources"]),
            "better_than_linear_torque": bool(np.median(torque_ratio) > m["sources"]),
        }
    return summary


def plot(maps, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(maps)
    figure, axes = plt.subplots(2, len(names), figsize=(3.4 * len(names), 6.4), squeeze=False)
    for column, name in enumerate(names):
        m = maps[name]
        extent_cm = 100 * m["extent_m"]
        bounds = [-extent_cm, extent_cm, -extent_cm, extent_cm]
        for row, (key_one, key_sup, label) in enumerate(
            (
                ("force_one_min_N", "force_sup_min_N", "planar force"),
                ("torque_one_min_Nm", "torque_sup_min_Nm", "torque"),
            )
        ):
            ratio = np.asarray(m[key_sup]) / np.asarray(m[key_one])
            ax = axes[row, column]
            image = ax.imshow(ratio, origin="lower", extent=bounds, cmap="viridis")
            figure.colorbar(image, ax=ax, shrink=0.8)
            ax.set_title(f"{name}: {label}\nsuperposition / one at a time", fontsize=9)
            ax.set_xlabel("x, cm")
            ax.set_ylabel("y, cm")
    figure.suptitle(
        "Guaranteed authority in every direction (copper, r = 2 cm, m_max = 40 A m$^2$)",
        fontsize=10,
    )
    save_figure(figure, path, dpi=110)


def run_maps(run_map, grid: int, quick: bool) -> dict:
    """``run_map(name, layout, extent, grid, rng)`` of each layout, timed: the tank's sources over
    +-6 cm, and 2 (quick) or 2, 4, 6 equidistant sources 0.1 m away over +-3 cm; one seeded
    random stream for all, in this order."""
    rng = np.random.default_rng(7)
    settings = [("tank", tank_layout(), 0.06)]
    for count in (2,) if quick else (2, 4, 6):
        settings.append((f"6dof_{count}", equidistant_layout(count, 0.1), 0.03))
    maps = {}
    for name, layout, extent in settings:
        start = time.perf_counter()
        maps[name] = run_map(name, layout, extent, grid, rng)
        print(f"{name}: {time.perf_counter() - start:.1f} s", flush=True)
    return maps


def main(argv=None):
    parser = experiment_parser(__file__, __doc__, "a 3 x 3 grid, 2 and 4 sources", executor=False)
    parser.add_argument("--grid", type=int, default=9)
    args = parser.parse_args(argv)
    grid = 3 if args.quick else args.grid
    maps = run_maps(run_map, grid, args.quick)
    summary = summarise(maps)
    columns = [
        ("map", "10s"),
        ("n", "2d"),
        ("F one mN", "9.3f"),
        ("F sup mN", "9.3f"),
        ("F ratio", "8.2f"),
        ("T ratio", "8.2f"),
    ]
    print_table(
        columns,
        [
            (
                name,
                row["sources"],
                1e3 * row["guaranteed_planar_force_one_median_N"],
                1e3 * row["guaranteed_planar_force_sup_median_N"],
                row["guaranteed_force_ratio_median"],
                row["guaranteed_torque_ratio_median"],
            )
            for name, row in summary.items()
        ],
    )
    args.out.mkdir(parents=True, exist_ok=True)
    serialisable = {
        name: {
            key: (np.asarray(value).tolist() if isinstance(value, np.ndarray) else value)
            for key, value in m.items()
        }
        for name, m in maps.items()
    }
    atomic_write_json(
        args.out / "authority.json",
        compact(
            {
                "summary": summary,
                "maps": serialisable,
                "radius_m": RADIUS,
                "conductivity_S_per_m": CONDUCTIVITY,
                "axes_per_source": authority.AXES,
                "planar_directions": DIRECTIONS,
            }
        ),
    )
    plot(maps, args.out / "authority_maps.png")
    print(f"wrote {args.out / 'authority.json'} and authority_maps.png")
    return summary


if __name__ == "__main__":
    main()
