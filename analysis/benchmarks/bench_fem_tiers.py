"""Benchmark: what a faster FEM world evaluation would cost in accuracy, for the objects of many
modes (K >= 120: the extrusions, the box, the frame-like structure).

The world's evaluation (``fem_kernels.response_wrench``) streams the fit projector U^T (K x 3Q)
and the six stacked forms (6K x K) once per object-source pair; for K = 168 that is 1.7-2.0 MB,
more than a core's L2, and reading it alone sets the cost (``bench_fem_world``'s "arrays read
once" peer).  Two smaller representations are measured here against the world's own, on the
source placements of the shipped scenarios:

* **degree tiers**: the basis is hierarchical (degrees 1..L), so the fit's modes can be made
  nested (Householder QR of the sampled basis in degree order instead of its SVD: the same span,
  the same wrench).  The first K_c = (L_c + 1)^2 - 1 rows of that projector are then the
  degree-L_c fit, its residual is read off the same coefficients, and the K_c x K_c leading block
  of the forms is the degree-L_c response (for upper-triangular R the inverse's leading block is
  the leading block's inverse).  A tier answers a pair when its own fit residual is at most a
  threshold.  Rows: the tier's wrench against the world's (relative to the largest component),
  its residual, the share of pairs it would answer, and the compiled kernel's microseconds per
  pair on the tier's arrays (float32, as the world stores them) next to the full arrays', in the
  same run.
* **the harmonic far path**: the dipole's field expanded about the body origin in the basis
  itself (the Taylor coefficients of 1/|x - s| by the recurrence
  |k| |s|^2 a_k = (2|k| - 1) sum_i s_i a_{k - e_i} - (|k| - 1) sum_i a_{k - 2 e_i}, the potential
  m . (x - s) / |x - s|^3 = -m . grad_x (1 / |x - s|), each degree's part solved on that degree's
  harmonic basis), so that no projector is read, only forms in the basis's coordinates (6 N^2).
  Rows: its wrench against the world's by source distance in units of rho, the largest fit point
  radius (it drops what the fit aliases from degrees above L).

Placements (fixed seed): "tank", the object anywhere on the tank square (|x|, |y| <= 0.05 m,
z = 0, random yaw) and one of the four tank-corner sources ((+-0.10, +-0.10, -0.08) m);
"6-DOF", the object within 0.02 m of the centre in any orientation and one of the six sources
0.10 m away on the axes.  Each pair: a rotating dipole of 40 A m^2 about a random axis.

    python -m analysis.benchmarks.bench_fem_tiers [--pairs N] [--repeats N]

Prints the tables and writes analysis/benchmarks/results/bench_fem_tiers.json.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.common.rotations import quaternion_from_rotation_vector, quaternion_to_matrix
from eddy_drake.physics import fem, fem_kernels

RESULTS = Path(__file__).with_name("results") / "bench_fem_tiers.json"
OBJECTS = ("aluminum_extrusions", "aluminum_box", "aluminum_structure")
STRENGTH = 40.0
TANK_SOURCES = np.array(
    [[0.10, 0.10, -0.08], [-0.10, 0.10, -0.08], [-0.10, -0.10, -0.08], [0.10, -0.10, -0.08]]
)
SIX_DOF_SOURCES = 0.10 * np.concatenate([np.eye(3), -np.eye(3)])
#: Residual thresholds below which a tier answers a pair.
THRESHOLDS = (1e-4, 1e-3)
#: Source distances (in rho, the largest fit point radius) of the harmonic far path's rows.
FAR_DISTANCES = (2.0, 2.5, 3.0, 4.0, 5.0)
#: Seconds to wait after building arrays before timing (BLAS's idle threads spin meanwhile).
BLAS_SPIN_WAIT_S = 0.5


def _rotation(rotation_vector) -> np.ndarray:
    return quaternion_to_matrix(quaternion_from_rotation_vector(rotation_vector))


def placements(kind: str, count: int, rng) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(body position, world_R_body, source position) of ``count`` pairs of one kind."""
    out = []
    for _ in range(count):
        if kind == "tank":
            position = np.array([*rng.uniform(-0.05, 0.05, 2), 0.0])
            rotation = _rotation(np.array([0.0, 0.0, rng.uniform(0, 2 * np.pi)]))
            source = TANK_SOURCES[rng.integers(len(TANK_SOURCES))]
        else:
            offset = rng.normal(size=3)
            position = 0.02 * rng.uniform() ** (1 / 3) * offset / np.linalg.norm(offset)
            axis = rng.normal(size=3)
            rotation = _rotation(rng.uniform(0, np.pi) * axis / np.linalg.norm(axis))
            source = SIX_DOF_SOURCES[rng.integers(len(SIX_DOF_SOURCES))]
        out.append((position, rotation, source))
    return out


class NestedResponse:
    """A response in nested modes: the Householder QR of its basis sampled at the fit points (in
    degree order) in place of the SVD, and its forms turned to those modes."""

    def __init__(self, response: fem.Response):
        self.response = response
        points = response.fit_points
        count = len(points)
        basis_count = fem.basis_size(response.degree)
        samples = fem.basis_fields(points, response.degree, response.scale)
        samples = samples.transpose(0, 2, 1).reshape(-1, basis_count)  # row 3 q + c
        if response.modes.shape[1] != basis_count:
            raise ValueError("nested modes need the fit's SVD untruncated (K = N)")
        self.samples = samples
        self.modes, _ = np.linalg.qr(samples)
        turn = response.projector @ self.modes  # O = U^T Q: d_svd = O d_nested
        forms = np.concatenate([response.force, response.torque])
        self.forms = np.einsum("kl,ikm,mn->iln", turn, forms, turn)
        # Component-major (column c Q + q), as ``fem.Response.compiled_arrays``.
        self.projector_cm = np.ascontiguousarray(
            self.modes.T.reshape(basis_count, count, 3).transpose(0, 2, 1).reshape(basis_count, -1)
        )
        self.points_cm = np.ascontiguousarray(points.T)

    def field(self, body_source, phasor) -> np.ndarray:
        """(3Q,) the dipole's field at the fit points (row 3 q + c, as the modes)."""
        field, _ = fem.dipole_fields(self.response.fit_points, body_source[None], phasor[None])
        return field.reshape(-1)

    def tier(self, degree: int, values) -> tuple[np.ndarray, float]:
        """(body wrench (6,), fit residual) of the degree-``degree`` tier (float64) for the field
        ``values`` at the fit points (``field``)."""
        coefficients = self.modes[:, : fem.basis_size(degree)].T @ values
        total = np.vdot(values, values).real
        residual = np.sqrt(max(total - np.vdot(coefficients, coefficients).real, 0.0) / total)
        k = len(coefficients)
        block = self.forms[:, :k, :k]
        return 0.5 * np.real(
            np.einsum("ikl,k,l->i", block, coefficients, coefficients.conj())
        ), residual

    def kernel_arrays(self, degree: int):
        """(points, projector rows, forms block) of a tier in the world kernel's float32 layout."""
        k = fem.basis_size(degree)
        block = self.forms[:, :k, :k]
        return (
            self.points_cm,
            np.ascontiguousarray(self.projector_cm[:k], dtype=np.float32),
            np.ascontiguousarray((block.real + block.imag).reshape(6 * k, k), dtype=np.float32),
        )


def _monomial_index(degree: int) -> dict[tuple[int, int, int], int]:
    return {e: i for i, e in enumerate(e for n in range(degree + 1) for e in fem._monomials(n))}


def harmonic_coefficients(source, phasor, degree: int, scale: float) -> np.ndarray:
    """(N,) complex coefficients c of the dipole's field B = sum_l c_l b_l near the origin (the
    module docstring's recurrence), degrees 1..``degree``."""
    index = _monomial_index(degree + 1)
    taylor = np.zeros(len(index))
    r2 = float(source @ source)
    taylor[index[(0, 0, 0)]] = 1.0 / np.sqrt(r2)
    for exponents, i in index.items():
        order = sum(exponents)
        if order == 0:
            continue
        total = 0.0
        for axis in range(3):
            lower = list(exponents)
            if exponents[axis] >= 1:
                lower[axis] -= 1
                total += (2 * order - 1) * source[axis] * taylor[index[tuple(lower)]]
            if exponents[axis] >= 2:
                lower[axis] -= 1
                total -= (order - 1) * taylor[index[tuple(lower)]]
        taylor[i] = total / (order * r2)
    out = []
    for n in range(1, degree + 1):
        potential = np.zeros(len(fem._monomials(n)), dtype=complex)
        for b, exponents in enumerate(fem._monomials(n)):
            for j in range(3):
                raised = list(exponents)
                raised[j] += 1
                potential[b] -= phasor[j] * (exponents[j] + 1) * taylor[index[tuple(raised)]]
        # B = -mu0/(4 pi) grad psi and b_l(x) = (grad h_l)(x / scale): degree by degree.
        rhs = -1e-7 * scale ** (n - 1) * potential
        out.append(np.linalg.lstsq(fem.harmonic_basis(n).T, rhs, rcond=None)[0])
    return np.concatenate(out)


def _relative(a, b) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def _time_kernel(arrays, repeats: int) -> float:
    """Best of three, microseconds per ``fem_kernels.response_wrench`` call (one source)."""
    out = np.empty(6)
    sources = np.array([[0.10, 0.10, -0.08]])
    phasor = fem.phasors_from_rotating([0.0, 0.0, 1.0], STRENGTH)
    position, rotation = np.array([0.01, -0.02, 0.0]), np.eye(3)
    fem_kernels.response_wrench(position, rotation, sources, phasor, *arrays, 0.0, out)
    time.sleep(BLAS_SPIN_WAIT_S)
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(repeats):
            fem_kernels.response_wrench(position, rotation, sources, phasor, *arrays, 0.0, out)
        best = min(best, (time.perf_counter() - start) / repeats)
    return best * 1e6


def _summary(values) -> dict:
    values = np.asarray(values)
    return {"median": float(f"{np.median(values):.3g}"), "max": float(f"{values.max():.3g}")}


def study(name: str, pairs: int, repeats: int, seed: int = 0) -> dict:
    shape, conductivity = fem.library_conductor(name)
    response = fem.response(shape, conductivity, degree=fem.world_degree(shape))
    nested = NestedResponse(response)
    degree = response.degree
    rho = float(np.linalg.norm(response.fit_points, axis=1).max())
    tiers = [d for d in range(6, degree + 1, 2)]
    record = {
        "degree": degree,
        "modes": fem.basis_size(degree),
        "fit_points": len(nested.points_cm[0]),
    }
    record["rho_m"] = round(rho, 4)
    rng = np.random.default_rng(seed)
    nested_difference = []
    per_kind = {}
    for kind in ("tank", "6-DOF"):
        rows = {d: {"residual": [], "difference": []} for d in tiers}
        distances = []
        for position, rotation, source in placements(kind, pairs, rng):
            axis = rng.normal(size=3)
            phasor = fem.phasors_from_rotating(axis, STRENGTH)[0]
            body_source = (source - position) @ rotation
            body_phasor = phasor @ rotation
            distances.append(np.linalg.norm(body_source) / rho)
            values = nested.field(body_source, body_phasor)
            world = response.wrench_from_coefficients(response.fit(values.reshape(-1, 3))[0])
            for d in tiers:
                wrench, residual = nested.tier(d, values)
                rows[d]["residual"].append(residual)
                rows[d]["difference"].append(_relative(wrench, world))
            nested_difference.append(rows[degree]["difference"][-1])
        kind_record = {"source_distance_over_rho": _summary(distances)}
        kind_record["source_distance_over_rho"]["min"] = round(float(min(distances)), 3)
        for d in tiers[:-1]:
            residual = np.array(rows[d]["residual"])
            difference = np.array(rows[d]["difference"])
            tier = {"residual": _summary(residual), "difference": _summary(difference)}
            for threshold in THRESHOLDS:
                answered = residual <= threshold
                tier[f"answered_share_at_{threshold:g}"] = round(float(answered.mean()), 3)
                tier[f"largest_difference_at_{threshold:g}"] = (
                    float(f"{difference[answered].max():.3g}") if answered.any() else None
                )
            kind_record[f"degree_{d}"] = tier
        per_kind[kind] = kind_record
    record["nested_modes_largest_difference"] = float(f"{max(nested_difference):.3g}")
    record["placements"] = per_kind
    record["kernel_microseconds"] = {}
    record["kernel_array_bytes"] = {}
    for d in tiers:
        arrays = nested.kernel_arrays(d)
        record["kernel_microseconds"][f"degree_{d}"] = round(_time_kernel(arrays, repeats), 1)
        record["kernel_array_bytes"][f"degree_{d}"] = int(arrays[1].nbytes + arrays[2].nbytes)
    record["kernel_microseconds"]["world_arrays"] = round(
        _time_kernel(response.compiled_arrays(), repeats), 1
    )
    # The harmonic far path (no projector): its difference by distance, random directions.
    basis_count = fem.basis_size(degree)
    coefficient_map = response.projector @ nested.samples  # d = (U^T Phi) c for a field Phi c
    far = {}
    for ratio in FAR_DISTANCES:
        differences = []
        for _ in range(max(10, pairs // 10)):
            direction = rng.normal(size=3)
            body_source = ratio * rho * direction / np.linalg.norm(direction)
            body_phasor = fem.phasors_from_rotating(rng.normal(size=3), STRENGTH)[0]
            world, _ = response.body_wrench(body_source[None], body_phasor[None])
            c = harmonic_coefficients(body_source, body_phasor, degree, response.scale)
            wrench = response.wrench_from_coefficients(coefficient_map @ c)
            differences.append(_relative(wrench, world))
        far[f"{ratio:g}"] = _summary(differences)
    record["harmonic_far_path_difference_by_distance_over_rho"] = far
    record["harmonic_far_path_form_bytes"] = int(6 * basis_count**2 * 4)
    return record


def _print(name: str, record: dict) -> None:
    print(
        f"\n{name}: L = {record['degree']}, K = {record['modes']}, Q = {record['fit_points']}, "
        f"rho = {record['rho_m']} m; nested modes vs the world: {record['nested_modes_largest_difference']:.1e}"
    )
    micro, size = record["kernel_microseconds"], record["kernel_array_bytes"]
    print(f"  kernel on the world's arrays: {micro['world_arrays']} us")
    header = f"  {'placements':8s} {'tier':>5s} {'us':>6s} {'MB':>5s} {'residual med/max':>18s} {'difference med/max':>20s}"
    header += "".join(f" {'share, max diff @' + format(t, 'g'):>26s}" for t in THRESHOLDS)
    print(header)
    for kind, rows in record["placements"].items():
        for key, tier in rows.items():
            if not key.startswith("degree_"):
                continue
            line = (
                f"  {kind:8s} {key[7:]:>5s} {micro[key]:6.1f} {size[key] / 1e6:5.2f} "
                f"{tier['residual']['median']:8.1e}/{tier['residual']['max']:8.1e} "
                f"{tier['difference']['median']:9.1e}/{tier['difference']['max']:9.1e}"
            )
            for t in THRESHOLDS:
                largest = tier[f"largest_difference_at_{t:g}"]
                line += f" {tier[f'answered_share_at_{t:g}']:12.2f}, {largest if largest is not None else float('nan'):11.1e}"
            print(line)
        print(f"  {kind:8s} source distance / rho: {rows['source_distance_over_rho']}")
    far = record["harmonic_far_path_difference_by_distance_over_rho"]
    print(
        "  harmonic far path, difference by distance/rho: "
        + ", ".join(f"{k}: {v['max']:.1e}" for k, v in far.items())
        + f" ({record['harmonic_far_path_form_bytes'] / 1e6:.2f} MB of forms)"
    )


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=200, help="placements per kind and object")
    parser.add_argument("--repeats", type=int, default=500)
    parser.add_argument("--objects", nargs="+", default=list(OBJECTS))
    args = parser.parse_args(argv)
    result = {"objects": {}, "pairs_per_kind": args.pairs}
    for name in args.objects:
        result["objects"][name] = study(name, args.pairs, args.repeats)
        _print(name, result["objects"][name])
    result["load_average_1min"] = round(os.getloadavg()[0], 2)
    result["cpu_count"] = os.cpu_count()
    atomic_write_json(RESULTS, result)
    return result


if __name__ == "__main__":
    main()
