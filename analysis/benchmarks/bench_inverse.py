"""Benchmark: inverting the wrench model (Eqs. 17-18), our solver against general-purpose ones.

In one process, single-threaded (BLAS threads off; ``--pin`` also pins it to one CPU), on the same
random states, every method solves the same problem (one source, m in [0, m_max], axis (psi, xi) of Eq. 8, Q-weighted least squares):

* ours: ``eddy_drake.control.inverse.solve`` (grid seeding, stencil, batched Riemannian Newton, compiled;
  per-call validation included in the time; the ``InverseModel`` is built once per state outside
  the timing, as a controller builds it once);
* the Pham-2021 discrete baseline (``InverseModel(discrete=True)``): a restricted problem, timed
  for reference; its "within 1e-4" column measures what the restriction costs, not a solver
  failure;
* scipy.optimize.minimize L-BFGS-B, scipy.optimize.least_squares (trf), Drake MathematicalProgram
  with SNOPT and with IPOPT: the paper's multistart, two starts per source (axes at 60 degrees
  from rho and the opposite axis, m = m_max / 2), analytic gradients, m in [0, 1] m_max and
  free (periodic) angles;
* a dense grid (20000 axes per source, best m in closed form) plus L-BFGS-B polish of the best
  few axes: the global-optimum reference.

The first solve of a fresh process (compiling or loading the kernel) is measured by
``analysis/benchmarks/bench_first_solve.py``.

Each general-purpose method works on the same scaled problem (cost / |y|^2, m / m_max), so its
tolerances mean the same thing everywhere; building that problem is included in its time.
Times are per solve; methods under 5 ms run five times per state and keep the fastest run
(scheduler noise and caches left cold by the previous method would dominate a fraction of a
millisecond), slower ones once.  States are visited in turn, all methods on each.
"Within 1e-4 of the best" compares each method's cost with the lowest cost any method found, in
units of ||Q^1/2 y||^2 (the cost of doing nothing).

Usage: python analysis/benchmarks/bench_inverse.py [--cases N] [--quick] [--seed S]
Writes analysis/benchmarks/results/bench_inverse.json and prints a table.
"""

from __future__ import annotations

import os

# One core, no BLAS threads: the figure is per solve on one core.
for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import math  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.optimize import least_squares, minimize  # noqa: E402

from analysis.common.runner import experiment_parser  # noqa: E402
from eddy_drake.common.atomic_io import atomic_write_json  # noqa: E402
from eddy_drake.control import inverse, inverse_cases  # noqa: E402
from eddy_drake.physics.wrench_model import (  # noqa: E402
    sphere_wrench,
)

MAX_DIPOLE = 40.0
COEFFICIENTS = "experiment"
TOLERANCE = 1e-4
REPEATS = 5
FAST_METHOD_S = 5e-3
OURS = "ours (grid + stencil + Newton, compiled)"
DISCRETE = "discrete baseline (Pham 2021), compiled"
RESULTS = Path(__file__).resolve().parent / "results" / "bench_inverse.json"
# Only m is a true bound: the axis angles are periodic, and boxing them (psi in [0, pi], xi in
# [-pi, pi]) strands general-purpose solvers on the box edges (L-BFGS-B within 1e-4 of the best in
# ~45% of states with the box, ~100% without, in a trial run), so they get the free angles.
BOUNDS_LOW = np.array([0.0, -np.inf, -np.inf])
BOUNDS_HIGH = np.array([1.0, np.inf, np.inf])


# ---------------------------------------------------------------------------------------------
# Random states.
# ---------------------------------------------------------------------------------------------


def random_case(rng, layout):
    """Object, sphere, policy, weights and a target (reachable, random or two sources' sum), with
    the solvers' models of it."""
    state = inverse_cases.random_case(rng, layout, max_dipole=MAX_DIPOLE, coefficients=COEFFICIENTS)
    positions, obj, target, weights = (
        state[key] for key in ("source_positions", "object_position", "target", "weights")
    )
    radius, conductivity, mass_matrix = state["radius"], state["conductivity"], state["mass_matrix"]
    policy = state["policy"]
    models = {
        discrete: inverse.InverseModel(
            positions,
            weights,
            policy="wrench" if policy == "wrench" else "inverse_dynamics",
            discrete=discrete,
            max_dipole=MAX_DIPOLE,
            coefficients=COEFFICIENTS,
        )
        for discrete in (False, True)
    }
    return {
        "args": (positions, obj, target, weights, radius, conductivity),
        "call": (obj, target, radius, conductivity, mass_matrix),
        "models": models,
        "mass_matrix": mass_matrix,
        "policy": policy,
        "layout": layout,
        "kind": state["kind"],
    }


def prepare(case):
    return inverse.prepare(case["models"][False], *case["call"])


# ---------------------------------------------------------------------------------------------
# Methods.  Each returns the cost (original units) of the best command it found.
# ---------------------------------------------------------------------------------------------


def ours(case):
    return inverse.solve(case["models"][False], *case["call"]).cost


def discrete_baseline(case):
    return inverse.solve(case["models"][True], *case["call"]).cost


def paper_starts(problem):
    """Two starts per source: m = m_max/2, axis at 60 degrees from rho, and the opposite axis."""
    local = np.array([math.sin(math.pi / 3), 0.0, math.cos(math.pi / 3)])
    starts = []
    for position in range(len(problem.sources)):
        for sign in (1.0, -1.0):
            omega = problem.frames[position] @ (sign * local)
            psi = math.atan2(math.hypot(omega[0], omega[1]), omega[2])
            xi = math.atan2(omega[1], omega[0])
            starts.append((position, np.array([0.5, psi, xi])))
    return starts


def scaled_cost(problem, position, x):
    residual, _ = problem.scaled_residual(position, np.clip(x, BOUNDS_LOW, BOUNDS_HIGH))
    return problem.target_norm**2 * float(residual @ residual)


def objective(problem, position):
    def value_and_gradient(x):
        residual, jacobian = problem.scaled_residual(position, x)
        return float(residual @ residual), 2.0 * (jacobian.T @ residual)

    return value_and_gradient


def best_of_starts(case, polish, starts_of=paper_starts):
    """The lowest cost (original units) of ``polish(problem, position, x0)``, the scaled x a method
    reaches from each start; 0 for a zero target (nothing to do)."""
    problem = prepare(case)
    if problem.target_norm == 0.0:
        return 0.0
    best = math.inf
    for position, x0 in starts_of(problem):
        best = min(best, scaled_cost(problem, position, polish(problem, position, x0)))
    return best


def lbfgsb(case, starts_of=paper_starts):
    def polish(problem, position, x0):
        return minimize(
            objective(problem, position),
            x0,
            jac=True,
            method="L-BFGS-B",
            bounds=[(0.0, 1.0), (None, None), (None, None)],
            options={"ftol": 1e-13, "gtol": 1e-10, "maxiter": 500},
        ).x

    return best_of_starts(case, polish, starts_of)


def least_squares_trf(case):
    def polish(problem, position, x0):
        return least_squares(
            lambda x: problem.scaled_residual(position, x)[0],
            x0,
            jac=lambda x: problem.scaled_residual(position, x)[1],
            bounds=(BOUNDS_LOW, BOUNDS_HIGH),
            method="trf",
            xtol=1e-12,
            ftol=1e-12,
            gtol=1e-12,
        ).x

    return best_of_starts(case, polish)


def drake_multistart(case, solver, options=None):
    """One MathematicalProgram per source, a Python cost with analytic AutoDiff gradient."""
    from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
    from pydrake.solvers import MathematicalProgram

    programs = {}

    def polish(problem, position, x0):
        if position not in programs:
            program = MathematicalProgram()
            x = program.NewContinuousVariables(3, "x")

            def cost(z):
                if z.dtype == object:
                    value = ExtractValue(z).ravel()
                    residual, jacobian = problem.scaled_residual(position, value)
                    gradient = 2.0 * (jacobian.T @ residual)
                    return AutoDiffXd(float(residual @ residual), gradient @ ExtractGradient(z))
                residual, _ = problem.scaled_residual(position, z)
                return float(residual @ residual)

            program.AddCost(cost, vars=x)
            program.AddBoundingBoxConstraint(BOUNDS_LOW, BOUNDS_HIGH, x)
            programs[position] = (program, x)
        program, x = programs[position]
        return solver.Solve(program, x0, options).GetSolution(x)

    return best_of_starts(case, polish)


def dense_reference(case, grid=20000, keep=3):
    """Dense axis grid per source (forward model, closed-form m), then L-BFGS-B polish."""
    problem = prepare(case)
    if problem.target_norm == 0.0:
        return 0.0
    axes = inverse.fibonacci_sphere(grid)
    positions, obj, target, weights, radius, conductivity = case["args"]
    y = np.sqrt(weights) * target
    starts = []
    for position, source in enumerate(problem.sources):
        wrench = sphere_wrench(
            np.broadcast_to(obj - positions[source], axes.shape),
            axes,
            1.0,
            radius,
            conductivity,
            coefficients=COEFFICIENTS,
        )
        if case["mass_matrix"] is not None:
            wrench = wrench / case["mass_matrix"]
        g = np.sqrt(weights) * wrench
        s = np.clip((g @ y) / np.maximum(np.sum(g * g, axis=1), 1e-300), 0.0, MAX_DIPOLE**2)
        costs = np.sum((y - s[:, None] * g) ** 2, axis=1)
        chosen = inverse_cases.separated_best(costs, axes, keep)
        for index in chosen:
            omega = axes[index]
            x0 = np.array(
                [
                    math.sqrt(s[index]) / MAX_DIPOLE,
                    math.atan2(math.hypot(omega[0], omega[1]), omega[2]),
                    math.atan2(omega[1], omega[0]),
                ]
            )
            starts.append((position, x0, costs[index]))
    best = min(start[2] for start in starts)
    return min(best, lbfgsb(case, starts_of=lambda _: [start[:2] for start in starts]))


# ---------------------------------------------------------------------------------------------
# Driver.
# ---------------------------------------------------------------------------------------------


def method_table():
    from pydrake.solvers import IpoptSolver, SnoptSolver, SolverOptions

    methods = {
        OURS: ours,
        DISCRETE: discrete_baseline,
        "scipy L-BFGS-B, 2 starts/source": lbfgsb,
        "scipy least_squares trf, 2 starts/source": least_squares_trf,
    }
    snopt, ipopt = SnoptSolver(), IpoptSolver()
    if snopt.available() and snopt.enabled():
        methods["Drake SNOPT, 2 starts/source"] = lambda case: drake_multistart(case, snopt)
        # With its default step limit SNOPT's first step often lands on m = 0, where the cost is
        # flat in the angles (a stationary point of the (m, psi, xi) form); a 0.1 limit avoids it.
        limited = SolverOptions()
        limited.SetOption(SnoptSolver.id(), "Major step limit", 0.1)
        methods["Drake SNOPT step limit 0.1, 2 starts/src"] = lambda case: drake_multistart(
            case, snopt, limited
        )
    if ipopt.available() and ipopt.enabled():
        methods["Drake IPOPT, 2 starts/source"] = lambda case: drake_multistart(case, ipopt)
    methods["dense grid + polish (reference)"] = dense_reference
    return methods


def run_group(name, layouts, count, rng, methods):
    cases = [random_case(rng, layouts[index % len(layouts)]) for index in range(count)]
    times = {method: [] for method in methods}
    costs = {method: [] for method in methods}
    # Warm-up on the first states (imports, first-call allocations) also tells the fast methods.
    fast = {}
    for method, solve in methods.items():
        elapsed = []
        for case in cases[:3]:
            start = time.perf_counter()
            solve(case)
            elapsed.append(time.perf_counter() - start)
        fast[method] = float(np.median(elapsed)) < FAST_METHOD_S
    # State by state, every method on it in turn (slow drifts of the host's load hit all methods
    # alike).  Fast methods run REPEATS times and keep their fastest run: at a fraction of a
    # millisecond a scheduler hiccup, or the caches left cold by the previous method, would
    # otherwise dominate.
    first_times = {method: [] for method in methods}
    for case in cases:
        for method, solve in methods.items():
            best_time = math.inf
            for repeat in range(REPEATS if fast[method] else 1):
                start = time.perf_counter()
                cost = solve(case)
                elapsed = time.perf_counter() - start
                best_time = min(best_time, elapsed)
                if repeat == 0:
                    costs[method].append(cost)
                    first_times[method].append(elapsed)
            times[method].append(best_time)
    cost_matrix = np.array([costs[method] for method in methods])  # (methods, cases)
    best = cost_matrix.min(axis=0)
    scale = np.array([prepare(case).target_norm ** 2 for case in cases])
    scale = np.where(scale > 0.0, scale, 1.0)
    reachable = np.array([case["kind"] == "reachable" for case in cases])
    summary = {}
    for row, method in enumerate(methods):
        gap = (cost_matrix[row] - best) / scale
        within = gap <= TOLERANCE
        milliseconds = 1e3 * np.array(times[method])
        summary[method] = {
            "median_ms": float(np.median(milliseconds)),
            "p90_ms": float(np.percentile(milliseconds, 90)),
            # the first run of each state only, as every slow method is timed
            "median_ms_single_run": float(1e3 * np.median(first_times[method])),
            "within_1e-4_of_best": float(within.mean()),
            "within_1e-4_reachable": float(within[reachable].mean()) if reachable.any() else None,
            "within_1e-4_unreachable": (
                float(within[~reachable].mean()) if (~reachable).any() else None
            ),
            "worst_relative_gap": float(gap.max()),
            "timing_runs_per_state": REPEATS if fast[method] else 1,
            "median_ms_by_layout": {
                layout: float(
                    np.median(
                        [
                            milliseconds[index]
                            for index, case in enumerate(cases)
                            if case["layout"] == layout
                        ]
                    )
                )
                for layout in layouts
            },
        }
    return {
        "group": name,
        "layouts": list(layouts),
        "cases": count,
        "reachable_cases": int(reachable.sum()),
        "methods": summary,
    }


def print_group(group):
    print(f"\n{group['group']}: {group['cases']} cases ({group['reachable_cases']} reachable),")
    print(f"layouts {', '.join(group['layouts'])}, both policies; median and p90 of the best of")
    print(f"{REPEATS} runs for methods under {1e3 * FAST_METHOD_S:.0f} ms, '1 run' of the first")
    header = f"{'method':44s} {'median ms':>10s} {'p90 ms':>9s} {'1 run ms':>9s}"
    header += f" {'within 1e-4':>12s} {'reach.':>8s} {'unreach.':>9s}"
    print(header)
    for method, row in group["methods"].items():

        def percent(value):
            return "-" if value is None else f"{100 * value:.1f}%"

        print(
            f"{method:44s} {row['median_ms']:10.3f} {row['p90_ms']:9.3f} "
            f"{row['median_ms_single_run']:9.3f} {percent(row['within_1e-4_of_best']):>12s} "
            f"{percent(row['within_1e-4_reachable']):>8s} "
            f"{percent(row['within_1e-4_unreachable']):>9s}"
        )


def _numba_version():
    try:
        import numba
    except ImportError:
        return None
    return numba.__version__


def main(argv=None):
    parser = experiment_parser(__file__, __doc__, None, executor=False)
    parser.add_argument("--cases", type=int, default=200, help="random states per group")
    parser.add_argument("--quick", action="store_true", help="20 states per group")
    parser.add_argument("--seed", type=int, default=17)
    parser.add_argument("--output", type=Path, default=None, help="the JSON file (default OUT/...)")
    parser.add_argument(
        "--pin", action="store_true", help="pin the process to one CPU (noisier on a shared host)"
    )
    options = parser.parse_args(argv)
    if options.output is None:
        options.output = options.out / RESULTS.name
    count = 20 if options.quick else options.cases
    core = None
    if options.pin and hasattr(os, "sched_setaffinity"):
        core = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {core})
    import pydrake

    methods = method_table()
    load_before = os.getloadavg() if hasattr(os, "getloadavg") else None
    rng = np.random.default_rng(options.seed)
    groups = [
        run_group("6-DOF, 4 sources (tetrahedron)", ["eq4"], count, rng, methods),
        run_group(
            "mixed: tank (3-DOF weights) and 2-6 sources 6-DOF",
            ["tank", "eq2", "eq3", "eq4", "eq5", "eq6"],
            count,
            rng,
            methods,
        ),
    ]
    for group in groups:
        print_group(group)
    headline = groups[0]["methods"]
    ours_row = headline[OURS]
    snopt_row = headline.get("Drake SNOPT, 2 starts/source")
    speedup = None if snopt_row is None else snopt_row["median_ms"] / ours_row["median_ms"]
    limited_row = headline.get("Drake SNOPT step limit 0.1, 2 starts/src")
    speedup_limited = (
        None if limited_row is None else limited_row["median_ms"] / ours_row["median_ms"]
    )
    speedup_single = (
        None
        if snopt_row is None
        else snopt_row["median_ms_single_run"] / ours_row["median_ms_single_run"]
    )
    goals = {
        "median_ms_at_most_0.5": ours_row["median_ms"] <= 0.5,
        "speedup_vs_snopt_at_least_40": speedup is not None and speedup >= 40.0,
        "quality_at_least_0.99": all(
            group["methods"][method]["within_1e-4_of_best"] >= 0.99
            for group in groups
            for method in (OURS,)
        ),
    }
    print(
        f"\nours vs SNOPT multistart (ratio of medians, 4 sources 6-DOF): "
        f"{'n/a' if speedup is None else f'{speedup:.1f}x'} (default options), "
        f"{'n/a' if speedup_limited is None else f'{speedup_limited:.1f}x'} (step limit 0.1)"
    )
    if speedup_single is not None:
        print(f"the same on single runs of every method: {speedup_single:.1f}x (default options)")
    print(f"goals: {goals}")
    report = {
        "description": "Eqs. 17-18 solvers on the same random states; times per solve, one thread",
        "tolerance": TOLERANCE,
        "seed": options.seed,
        "pinned_core": core,
        # the host's 1-minute load average around the run (other processes share the cores)
        "load_average_before_after": [
            None if load_before is None else load_before[0],
            os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        ],
        "versions": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "drake": getattr(pydrake, "__version__", "unknown"),
            "numba": _numba_version(),
        },
        # "ahead-of-time" (eddy_drake.control._inverse_aot, built at install) or "jit" (numba)
        "kernel_origin": inverse.kernel_origin,
        "groups": groups,
        "speedup_vs_snopt_median": speedup,
        "speedup_vs_snopt_step_limit_median": speedup_limited,
        "speedup_vs_snopt_single_run_median": speedup_single,
        "goals": goals,
    }
    options.output.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(options.output, report)
    print(f"wrote {options.output}")


if __name__ == "__main__":
    main()
