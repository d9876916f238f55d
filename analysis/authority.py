"""Actuation authority: one source at a time versus superposition (the paper's §6 expectation).

For a sphere at each point of a map and each direction e, the authority is the largest wrench
component e . w any command within the limits produces (the other components free):

* one at a time (the paper): one source, one rotating dipole of strength <= m_max.  Under the
  dipole-order model its wrench is m^2 g_i(omega_hat), so the largest e . w is
  m_max^2 max_i max_omega e . g_i(omega), found on a Fibonacci grid of ``AXES`` axes per source;
* superposition: every source's phasor at once within every limit (``phasor_drive``; with the
  default hardware the per-source dipole cap), the largest e . w = max x^T S_e x over the bounds,
  S_e = sum_k e_k P_k: solved by ``superposition_kernels.solve_hybrid`` as the least-squares
  problem of an unreachable target along e alone.  (Maximising an indefinite quadratic form is
  itself nonconvex; the solver's result is a lower bound of the true authority, so the ratios below
  are conservative.)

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

Usage: python analysis/authority.py [--grid N] [--quick]
Writes analysis/results/authority.json and authority_maps.png.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from analysis.compact_json import compact
from eddy_drake import physics_model, superposition_kernels
from eddy_drake import superposition as sp
from eddy_drake.atomic_io import atomic_write_json
from eddy_drake.inverse import fibonacci_sphere
from eddy_drake.sources import OmnimagnetLimits, equidistant_layout, tank_layout
from eddy_drake.superposition_inverse import _real_block_form

RESULTS = Path(__file__).resolve().parent / "results"
LIMITS = OmnimagnetLimits()
RADIUS = 0.02
CONDUCTIVITY = 5.8e7
AXES = 2000
DIRECTIONS = 12
_GRID_AXES = fibonacci_sphere(AXES)


def one_at_a_time(source_positions, sphere, directions):
    """Largest e . w over one rotating source at m_max, (d,) for wrench directions e (d, 6)."""
    best = np.full(len(directions), -np.inf)
    for source in source_positions:
        unit = physics_model.sphere_wrench(sphere - source, _GRID_AXES, 1.0, RADIUS, CONDUCTIVITY)
        best = np.maximum(best, (unit @ directions.T).max(axis=0))
    return LIMITS.max_dipole**2 * best


def superposition_authority(matrices, directions, starts):
    """Largest e . w over every source's phasor within the bounds, (d,) (a lower bound)."""
    count = matrices.shape[1] // 3
    cap = LIMITS.max_dipole
    values = []
    for e in directions:
        form = np.einsum("k,kab->ab", e, matrices) * cap * cap
        real = _real_block_form(np.concatenate([form[None], np.zeros((5, *form.shape))], axis=0))
        scale = float(np.abs(np.linalg.eigvalsh(real[0])).max())
        if scale == 0.0:
            values.append(0.0)
            continue
        p = np.ascontiguousarray(real / scale)
        target = np.zeros(6)
        target[0] = 10.0 * 2 * count  # beyond x^T S x <= |S| |x|^2 <= 2 n: unreachable
        seeds = starts(p[0], count)
        x, _ = superposition_kernels.solve_hybrid(p, target, seeds, count, 8, 4, 60, 30, 1e-10)
        x = superposition_kernels.project(x, count)
        values.append(float(x @ p[0] @ x) * scale)
    return np.array(values)


def seed_maker(rng):
    def starts(s, count):
        _, vectors = np.linalg.eigh(s)
        seeds = [vectors[:, -1], vectors[:, -3]]
        leading = vectors[:, -1].reshape(count, 6)
        norms = np.linalg.norm(leading, axis=1, keepdims=True)
        seeds.append((leading / np.where(norms > 0, norms, 1)).reshape(-1))
        for i in range(count):
            _, local = np.linalg.eigh(s[6 * i : 6 * i + 6, 6 * i : 6 * i + 6])
            seed = np.zeros(6 * count)
            seed[6 * i : 6 * i + 6] = local[:, -1]
            seeds.append(seed)
        seeds.extend(rng.normal(size=(2, 6 * count)))
        return np.ascontiguousarray(np.array(seeds))

    return starts


def directions_for(setting):
    angles = 2 * np.pi * np.arange(DIRECTIONS) / DIRECTIONS
    force = np.zeros((DIRECTIONS, 6))
    force[:, 0], force[:, 1] = np.cos(angles), np.sin(angles)
    if setting == "tank":
        torque = np.zeros((2, 6))
        torque[0, 5], torque[1, 5] = 1.0, -1.0
    else:
        torque = np.zeros((6, 6))
        for axis in range(3):
            torque[2 * axis, 3 + axis] = 1.0
            torque[2 * axis + 1, 3 + axis] = -1.0
    return force, torque


def run_map(name, layout, extent, grid, rng):
    xs = np.linspace(-extent, extent, grid)
    force_dirs, torque_dirs = directions_for("tank" if name == "tank" else "6dof")
    directions = np.vstack([force_dirs, torque_dirs])
    model = sp.DipoleOrderModel(layout.positions, RADIUS, CONDUCTIVITY, LIMITS.frequency_hz)
    starts = seed_maker(rng)
    one = np.zeros((grid, grid, len(directions)))
    sup = np.zeros((grid, grid, len(directions)))
    for row, y in enumerate(xs):
        for col, x in enumerate(xs):
            sphere = np.array([x, y, 0.0])
            one[row, col] = one_at_a_time(layout.positions, sphere, directions)
            sup[row, col] = superposition_authority(
                model.wrench_matrices(sphere), directions, starts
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
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=9)
    parser.add_argument("--quick", action="store_true", help="a 3 x 3 grid, 2 and 4 sources")
    parser.add_argument("--output-dir", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    grid = 3 if args.quick else args.grid
    rng = np.random.default_rng(7)
    settings = [("tank", tank_layout(), 0.06)]
    for count in (2,) if args.quick else (2, 4, 6):
        settings.append((f"6dof_{count}", equidistant_layout(count, 0.1), 0.03))
    maps = {}
    for name, layout, extent in settings:
        start = time.perf_counter()
        maps[name] = run_map(name, layout, extent, grid, rng)
        print(f"{name}: {time.perf_counter() - start:.1f} s", flush=True)
    summary = summarise(maps)
    print(
        f"\n{'map':10s} {'n':>2s} {'F one mN':>9s} {'F sup mN':>9s} {'F ratio':>8s} {'T ratio':>8s}"
    )
    for name, row in summary.items():
        print(
            f"{name:10s} {row['sources']:2d} {1e3 * row['guaranteed_planar_force_one_median_N']:9.3f}"
            f" {1e3 * row['guaranteed_planar_force_sup_median_N']:9.3f}"
            f" {row['guaranteed_force_ratio_median']:8.2f} {row['guaranteed_torque_ratio_median']:8.2f}"
        )
    args.output_dir.mkdir(parents=True, exist_ok=True)
    serialisable = {
        name: {
            key: (np.asarray(value).tolist() if isinstance(value, np.ndarray) else value)
            for key, value in m.items()
        }
        for name, m in maps.items()
    }
    atomic_write_json(
        args.output_dir / "authority.json",
        compact(
            {
                "summary": summary,
                "maps": serialisable,
                "radius_m": RADIUS,
                "conductivity_S_per_m": CONDUCTIVITY,
                "axes_per_source": AXES,
                "planar_directions": DIRECTIONS,
            }
        ),
    )
    plot(maps, args.output_dir / "authority_maps.png")
    print(f"wrote {args.output_dir / 'authority.json'} and authority_maps.png")
    return summary


if __name__ == "__main__":
    main()
