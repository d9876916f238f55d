"""Benchmark: the superposition inverse (Eqs. 17-18 over every source's phasor) against peers.

In one process, single-threaded, on the same random states (6-DOF, n equidistant sources at 0.1 m,
the sphere within 3 cm of the centre, copper or aluminium, r in [1, 3] cm, wrench or acceleration
policy), every method solves the same scaled problem of ``eddy_drake.control.superposition_inverse``
(x in R^{6n}, cost |yhat - q(x)|^2, per source ||X_i||_2 <= 1, the dipole-order model of
``eddy_drake.physics.superposition``):

* ours: ``superposition_inverse.solve`` (numba; preparation and validation included in the time,
  best of three runs per state);
* scipy SLSQP, Drake SNOPT and Drake IPOPT, each from ``--starts`` random starts, analytic
  gradients, the bound written as the smooth equivalent of I - X_i^T X_i >= 0
  (1 - G00 >= 0, 1 - G11 >= 0, (1 - G00)(1 - G11) - G01^2 >= 0 with G = X_i^T X_i);
* the dense multistart reference: SLSQP from ``--reference-starts`` random starts.

"Within 1e-4" compares each method's cost with the lowest any method found, in units of |y|^2 (the
cost of doing nothing).  States: a third reachable (the wrench of random feasible phasors, so the
optimum is 0), the rest random wrenches of 10^U(-1.5, 1.5) times the largest one-source wrench
(mostly unreachable: every source saturates).

With ``--power-weights L1 L2 ...`` it measures instead the cost of the power term (the policy's
``power_weight`` lambda): ours on the same states without it (lambda = 0) and with each lambda, and,
per lambda, the dense multistart reference on the same objective (|yhat - q|^2 + lambda x^T W_s x).

Usage: python analysis/benchmarks/bench_superposition.py [--cases N] [--sources n] [--starts S] [--seed S]
[--power-weights L ...].  Writes analysis/benchmarks/results/bench_superposition.json (with
``--power-weights``: bench_superposition_power.json) and prints a table.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

from analysis.common.results import compact  # noqa: E402
from eddy_drake.common.atomic_io import atomic_write_json  # noqa: E402
from eddy_drake.control import superposition_inverse as si  # noqa: E402
from eddy_drake.control import superposition_kernels  # noqa: E402
from eddy_drake.physics import superposition as sp  # noqa: E402
from eddy_drake.physics.objects import sphere_mass_matrix_diagonal  # noqa: E402
from eddy_drake.physics.sources import OmnimagnetLimits, equidistant_layout  # noqa: E402
from eddy_drake.rig import phasor_drive  # noqa: E402

TOLERANCE = 1e-4
RESULTS = Path(__file__).resolve().parent / "results" / "bench_superposition.json"
POWER_RESULTS = RESULTS.with_name("bench_superposition_power.json")
LIMITS = OmnimagnetLimits()


def random_case(rng, count):
    positions = equidistant_layout(count, 0.1).positions
    direction = rng.normal(size=3)
    sphere = direction / np.linalg.norm(direction) * 0.03 * rng.uniform() ** (1 / 3)
    radius = rng.uniform(0.01, 0.03)
    conductivity, density = ((5.8e7, 8940.0), (2.5e7, 2700.0))[rng.integers(2)]
    model = sp.DipoleOrderModel(positions, radius, conductivity)
    matrices = model.wrench_matrices(sphere)
    one = []
    for _ in range(64):
        phasors = np.zeros((count, 3), complex)
        phasors[rng.integers(count)] = sp.rotating_phasor(LIMITS.max_dipole, rng.normal(size=3))
        one.append(np.abs(sp.quadratic_wrench(matrices, phasors.reshape(-1))))
    one = np.array(one)
    scales = np.r_[np.full(3, one[:, :3].max()), np.full(3, one[:, 3:].max())]
    kind = "reachable" if rng.uniform() < 1 / 3 else "random"
    if kind == "reachable":
        phasors = phasor_drive.limit_phasors(
            LIMITS.max_dipole
            * rng.uniform(0.2, 3.0)
            * (rng.normal(size=(count, 3)) + 1j * rng.normal(size=(count, 3))),
            np.stack([np.eye(3)] * count),
            LIMITS,
        )
        wrench = sp.quadratic_wrench(matrices, phasors.reshape(-1))
    else:
        wrench = rng.normal(size=6) * scales * 10 ** rng.uniform(-1.5, 1.5)
    weights = scales**-2 * 10 ** rng.uniform(-1.0, 1.0, 6)
    policy = ("wrench", "acceleration")[rng.integers(2)]
    mass = sphere_mass_matrix_diagonal(radius, density) if policy == "acceleration" else None
    desired = wrench / mass if mass is not None else wrench
    if mass is not None:
        weights = (
            weights * np.r_[np.full(3, mass[:3].mean() ** 2), np.full(3, mass[3:].mean() ** 2)]
        )
    return {
        "matrices": matrices,
        "desired": desired,
        "weights": weights,
        "mass": mass,
        "kind": kind,
        "policy": policy,
    }


def prepare(case):
    return si.prepare(
        case["matrices"],
        case["desired"],
        case["weights"],
        mass_matrix=case["mass"],
        power_weight=case.get("power_weight", 0.0),
    )


def ours(case):
    """Our scaled cost f (tracking in units of |y|^2, plus the power term with a power weight)."""
    problem = prepare(case)
    result = si.solve(problem)
    if problem.power_weight == 0.0:
        return result.cost / result.target_cost
    return problem.scaled_cost(problem.variables(result.phasors))


# ---------------------------------------------------------------------------------------------
# General-purpose solvers on the same scaled problem.
# ---------------------------------------------------------------------------------------------


def scaled_functions(problem):
    p = problem.real_matrices
    y = problem.target / problem.target_norm
    count = p.shape[1] // 6
    weight, power = problem.power_weight, problem.scaled_power

    def cost(x):
        px = np.einsum("kab,b->ka", p, x)
        residual = y - px @ x
        value, gradient = float(residual @ residual), -4.0 * residual @ px
        if weight > 0.0:
            value += weight * float(x @ power @ x)
            gradient = gradient + 2.0 * weight * (power @ x)
        return value, gradient

    def constraints(x):
        blocks = x.reshape(count, 2, 3)
        g00 = np.sum(blocks[:, 0] ** 2, axis=1)
        g11 = np.sum(blocks[:, 1] ** 2, axis=1)
        g01 = np.sum(blocks[:, 0] * blocks[:, 1], axis=1)
        return np.r_[1 - g00, 1 - g11, (1 - g00) * (1 - g11) - g01**2]

    def constraints_jacobian(x):
        blocks = x.reshape(count, 2, 3)
        jac = np.zeros((3 * count, 6 * count))
        for i in range(count):
            a, b = blocks[i]
            g00, g11, g01 = a @ a, b @ b, a @ b
            jac[i, 6 * i : 6 * i + 3] = -2 * a
            jac[count + i, 6 * i + 3 : 6 * i + 6] = -2 * b
            jac[2 * count + i, 6 * i : 6 * i + 3] = -2 * a * (1 - g11) - 2 * g01 * b
            jac[2 * count + i, 6 * i + 3 : 6 * i + 6] = -2 * b * (1 - g00) - 2 * g01 * a
        return jac

    return cost, constraints, constraints_jacobian, count


def random_starts(rng, count, starts):
    for _ in range(starts):
        x = rng.normal(size=6 * count)
        yield superposition_kernels.project(x / np.linalg.norm(x) * rng.uniform(0.5, 2.0), count)


def feasible_cost(problem, x, count):
    return problem.scaled_cost(superposition_kernels.project(np.asarray(x, dtype=float), count))


def slsqp(case, starts, seed):
    problem = prepare(case)
    cost, constraints, jacobian, count = scaled_functions(problem)
    best = math.inf
    for x0 in random_starts(np.random.default_rng(seed), count, starts):
        result = minimize(
            cost,
            x0,
            jac=True,
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": constraints, "jac": jacobian}],
            options={"maxiter": 400, "ftol": 1e-13},
        )
        best = min(best, feasible_cost(problem, result.x, count))
    return best


def drake(case, solver, starts, seed, options=None):
    from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
    from pydrake.solvers import MathematicalProgram

    problem = prepare(case)
    cost, constraints, jacobian, count = scaled_functions(problem)
    program = MathematicalProgram()
    x = program.NewContinuousVariables(6 * count, "x")

    def drake_cost(z):
        if z.dtype == object:
            value, gradient = cost(ExtractValue(z).ravel())
            return AutoDiffXd(value, gradient @ ExtractGradient(z))
        return cost(z)[0]

    def drake_constraints(z):
        if z.dtype == object:
            value = ExtractValue(z).ravel()
            derivative = jacobian(value) @ ExtractGradient(z)
            return np.array(
                [AutoDiffXd(v, row) for v, row in zip(constraints(value), derivative, strict=True)]
            )
        return constraints(z)

    program.AddCost(drake_cost, vars=x)
    program.AddConstraint(
        drake_constraints, np.zeros(3 * count), np.full(3 * count, np.inf), vars=x
    )
    best = math.inf
    for x0 in random_starts(np.random.default_rng(seed), count, starts):
        result = solver.Solve(program, x0, options)
        best = min(best, feasible_cost(problem, result.GetSolution(x), count))
    return best


def method_table(starts, reference_starts):
    from pydrake.solvers import IpoptSolver, SnoptSolver, SolverOptions

    methods = {"ours (superposition_inverse, numba)": ours}
    methods[f"scipy SLSQP, {starts} starts"] = lambda case, seed: slsqp(case, starts, seed)
    snopt, ipopt = SnoptSolver(), IpoptSolver()
    if snopt.available() and snopt.enabled():
        methods[f"Drake SNOPT, {starts} starts"] = lambda case, seed: drake(
            case, snopt, starts, seed
        )
    if ipopt.available() and ipopt.enabled():
        # IPOPT's default 3000 iterations take ~20 s per state through the Python callbacks.
        options = SolverOptions()
        options.SetOption(IpoptSolver.id(), "max_iter", 200)
        methods[f"Drake IPOPT, {starts} starts, max_iter 200"] = lambda case, seed: drake(
            case, ipopt, starts, seed, options
        )
    methods[f"dense multistart SLSQP, {reference_starts} starts (reference)"] = lambda case, seed: (
        slsqp(case, reference_starts, seed + 1)
    )
    return methods


def best_time(function, repeats=3):
    """(value, the least wall time of ``repeats`` calls, s)."""
    elapsed = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        value = function()
        elapsed = min(elapsed, time.perf_counter() - start)
    return value, elapsed


def power_benchmark(cases, weights, reference_starts, seed, output):
    """Ours with and without the power term on the same states, and the reference per weight."""
    ours(cases[0])  # compile or load the kernels outside the timing
    for weight in weights:
        ours(dict(cases[0], power_weight=weight))
    rows = {}
    for weight in (0.0, *weights):
        times, gaps = [], []
        for index, case in enumerate(cases):
            weighted = dict(case, power_weight=weight)
            value, elapsed = best_time(lambda weighted=weighted: ours(weighted))
            times.append(elapsed)
            gaps.append(value - slsqp(weighted, reference_starts, seed + index))
        gaps = np.array(gaps)
        rows[weight] = {
            "median_ms": float(1e3 * np.median(times)),
            "p90_ms": float(1e3 * np.percentile(times, 90)),
            "within_1e-4_of_reference": float(np.mean(gaps <= TOLERANCE)),
            "worst_gap_to_reference": float(gaps.max()),
            "best_gap_to_reference": float(gaps.min()),
        }
        print(f"power weight {weight:g}: done", flush=True)
    base = rows[0.0]["median_ms"]
    print(f"\n{len(cases)} states; ours against a {reference_starts}-start SLSQP on each objective")
    print(
        f"{'power weight':>12s} {'median ms':>10s} {'p90 ms':>8s} {'x lambda=0':>11s} "
        f"{'within 1e-4':>12s} {'worst gap':>10s}"
    )
    for weight, row in rows.items():
        print(
            f"{weight:12g} {row['median_ms']:10.2f} {row['p90_ms']:8.1f} "
            f"{row['median_ms'] / base:11.1f} {100 * row['within_1e-4_of_reference']:11.0f}% "
            f"{row['worst_gap_to_reference']:10.1e}"
        )
    atomic_write_json(
        output,
        compact(
            {
                "cases": len(cases),
                "seed": seed,
                "reference_starts": reference_starts,
                "tolerance": TOLERANCE,
                "python": platform.python_version(),
                "power_weights": {f"{weight:g}": row for weight, row in rows.items()},
            }
        ),
    )
    print(f"wrote {output}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=30)
    parser.add_argument("--sources", type=int, default=4)
    parser.add_argument("--starts", type=int, default=4)
    parser.add_argument("--reference-starts", type=int, default=24)
    parser.add_argument("--seed", type=int, default=12)
    parser.add_argument("--output", type=Path, default=None)
    parser.add_argument("--power-weights", type=float, nargs="+", default=None)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    cases = [random_case(rng, args.sources) for _ in range(args.cases)]
    if args.power_weights:
        output = args.output or POWER_RESULTS
        power_benchmark(cases, args.power_weights, args.reference_starts, args.seed, output)
        return
    args.output = args.output or RESULTS
    methods = method_table(args.starts, args.reference_starts)
    ours(cases[0])  # compile or load the kernels outside the timing
    costs = {name: [] for name in methods}
    times = {name: [] for name in methods}
    for index, case in enumerate(cases):
        for name, solve in methods.items():
            repeats = 3 if name.startswith("ours") else 1
            elapsed = math.inf
            for _ in range(repeats):
                start = time.perf_counter()
                value = solve(case) if name.startswith("ours") else solve(case, args.seed + index)
                elapsed = min(elapsed, time.perf_counter() - start)
            costs[name].append(value)
            times[name].append(elapsed)
        print(f"state {index + 1}/{len(cases)} ({case['kind']}, {case['policy']})", flush=True)
    matrix = np.array([costs[name] for name in methods])
    best = matrix.min(axis=0)
    reachable = np.array([case["kind"] == "reachable" for case in cases])
    summary = {}
    for row, name in enumerate(methods):
        gap = matrix[row] - best
        within = gap <= TOLERANCE
        summary[name] = {
            "median_ms": float(1e3 * np.median(times[name])),
            "p90_ms": float(1e3 * np.percentile(times[name], 90)),
            "within_1e-4_of_best": float(within.mean()),
            "within_1e-4_reachable": float(within[reachable].mean()) if reachable.any() else None,
            "within_1e-4_unreachable": float(within[~reachable].mean())
            if (~reachable).any()
            else None,
            "worst_relative_gap": float(gap.max()),
        }
    print(
        f"\n{args.sources} sources, 6-DOF, {len(cases)} states ({int(reachable.sum())} reachable)"
    )
    print(
        f"{'method':58s} {'median ms':>10s} {'p90 ms':>8s} {'within 1e-4':>12s} {'worst gap':>10s}"
    )
    for name, row in summary.items():
        print(
            f"{name:58s} {row['median_ms']:10.2f} {row['p90_ms']:8.1f} "
            f"{100 * row['within_1e-4_of_best']:11.0f}% {row['worst_relative_gap']:10.1e}"
        )
    atomic_write_json(
        args.output,
        compact(
            {
                "sources": args.sources,
                "cases": len(cases),
                "reachable_cases": int(reachable.sum()),
                "seed": args.seed,
                "tolerance": TOLERANCE,
                "python": platform.python_version(),
                "methods": summary,
                "relative_costs": {name: costs[name] for name in methods},
            }
        ),
    )
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
