"""``eddy-drake place SCENARIO``: fixed source positions that maximise the worst-case authority over
the scenario's path (``eddy_drake.control.placement``), and what to look at.

    eddy-drake place SCENARIO [--scenario-text YAML] [--out DIR] [--count N] [--starts S] [--seed K]
                     [--margin M] [--depth Z] [--radii RMIN RMAX] [--min-separation S]
                     [--path-points K] [--torque auto|yes|no] [--model world|controller]
                     [--actuation one_at_a_time|superposition] [--iterations I]

Writes into DIR:

* ``placement.yaml``: the override (``sources.layout: !CustomPositions``), to merge over the
  scenario: ``eddy-drake simulate SCENARIO --scenario-text "$(cat DIR/placement.yaml)" --out ...``;
* ``scenario.yaml``: the whole scenario with the placed sources (``eddy-drake simulate
  DIR/scenario.yaml --out ...``);
* ``placement.png``: the layouts (tank: top view; 6-DOF: 3D) and the authority along the path,
  default against placed;
* ``placement.json``: the mount, the path, the model and actuation, per-start results, the worst
  cases (N, N m) and the per-point authority.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from eddy_drake.cli.arguments import UserError, _out_folder
from eddy_drake.common.atomic_io import atomic_open, atomic_write_json, atomic_write_text
from eddy_drake.control import placement
from eddy_drake.scenario import placement_problem
from eddy_drake.scenario.loading import dump_scenario, load_scenario

#: The files ``place`` writes into its ``--out``.
OUTPUT_FILES = ("placement.yaml", "scenario.yaml", "placement.json", "placement.png")


def add_parser(sub) -> None:
    place = sub.add_parser(
        "place",
        help="choose fixed source positions that maximise the worst-case authority on the path",
        description=__doc__.split("\n\n")[0],
    )
    place.add_argument("scenario", help="a YAML file, or the name of a shipped scenario")
    place.add_argument("--scenario-text", default=None, help="YAML merged over the file")
    place.add_argument("--out", default="out/place", help="output folder (default out/place)")
    place.add_argument("--count", type=int, default=None, help="sources (default: the layout's)")
    place.add_argument("--starts", type=int, default=12, help="multistart starts (default 12)")
    place.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    place.add_argument("--iterations", type=int, default=60, help="per stage and start")
    place.add_argument(
        "--margin", type=float, default=0.0, help="tank: grow (shrink if < 0) the footprint, m"
    )
    place.add_argument("--depth", type=float, default=None, help="tank: the sources' plane z, m")
    place.add_argument(
        "--radii",
        type=float,
        nargs=2,
        default=None,
        metavar=("RMIN", "RMAX"),
        help="6-DOF: a shell around the workspace centre (default: the layout's distance)",
    )
    place.add_argument(
        "--min-separation",
        type=float,
        default=placement.DEFAULT_MIN_SEPARATION,
        help=f"smallest distance between sources, m (default {placement.DEFAULT_MIN_SEPARATION})",
    )
    place.add_argument("--path-points", type=int, default=placement.DEFAULT_PATH_POINTS)
    place.add_argument("--torque", default="auto", choices=["auto", "yes", "no"])
    place.add_argument("--model", default="world", choices=list(placement.MODEL_CHOICES))
    place.add_argument("--actuation", default=None, choices=list(placement.ACTUATIONS))


def _check_args(args) -> None:
    if args.starts < 1:
        raise UserError(f"--starts: at least 1 (got {args.starts})")
    if args.iterations < 1:
        raise UserError(f"--iterations: at least 1 (got {args.iterations})")
    if not math.isfinite(args.min_separation) or args.min_separation <= 0:
        raise UserError(f"--min-separation: must be > 0 m (got {args.min_separation})")
    if args.count is not None and args.count < 1:
        raise UserError(f"--count: at least one source (got {args.count})")


def run(args) -> int:
    """The parsed ``place`` command (exit 0; a bad flag or field raises, the CLI prints it)."""
    _check_args(args)
    folder = _out_folder(args.out, OUTPUT_FILES, inputs=(args.scenario,))
    out = folder.path
    scenario = load_scenario(args.scenario, scenario_text=args.scenario_text)
    try:  # a PlacementError names the flag or the scenario field to fix
        problem = placement_problem.problem_from_scenario(
            scenario,
            count=args.count,
            margin=args.margin,
            depth=args.depth,
            radii=tuple(args.radii) if args.radii else None,
            min_separation=args.min_separation,
            path_count=args.path_points,
            torque=args.torque,
            model=args.model,
            actuation=args.actuation,
        )
        print(
            f"place: {problem.count} sources, {problem.mount.kind} mount, {len(problem.path)} path "
            f"points, model {problem.model!r} ({problem.notes['model_from']}), actuation "
            f"{problem.actuation}, torque {'on' if problem.notes['torque'] else 'off'}",
            file=sys.stderr,
        )
        result = placement.optimise(
            problem,
            total_starts=args.starts,
            seed=args.seed,
            max_iterations=args.iterations,
            progress=sys.stderr.isatty(),
        )
    except placement.PlacementError as error:
        raise UserError(str(error)) from None
    folder.clear()
    summary = write_outputs(out, scenario, problem, result, source=str(args.scenario))
    folder.written(*OUTPUT_FILES)
    print(
        f"place: worst-case authority x{result.score:.3g} of the default layout's "
        f"(force {summary['placed']['worst_force_N']:.3g} N vs "
        f"{summary['default']['worst_force_N']:.3g} N"
        + (
            f"; torque {summary['placed']['worst_torque_Nm']:.3g} N m vs "
            f"{summary['default']['worst_torque_Nm']:.3g} N m)"
            if summary["placed"]["worst_torque_Nm"] is not None
            else ")"
        ),
        file=sys.stderr,
    )
    print(
        f"wrote {out}/placement.yaml, scenario.yaml, placement.png, placement.json", file=sys.stderr
    )
    return 0


def _layout_summary(problem, positions) -> dict:
    worst = problem.worst_cases(positions)
    table = problem.table(positions)
    groups = problem.groups
    return {
        "positions_m": np.asarray(positions).tolist(),
        "worst_force_N": float(worst[0]),
        "worst_torque_Nm": float(worst[1]) if len(groups) > 1 else None,
        "score": placement.score(problem, positions),
        "force_along_path_N": table[:, groups[0]].min(axis=1).tolist(),
        "torque_along_path_Nm": table[:, groups[1]].min(axis=1).tolist()
        if len(groups) > 1
        else None,
    }


def summarise(problem, result) -> dict:
    """The JSON of a placement: settings, per-start results, default and placed layouts."""
    refined = [s["refined_score"] for s in result.starts if s["refined_within_limits"]]
    return {
        "mount": problem.mount.describe(),
        "count": problem.count,
        "model": problem.model,
        "model_from": problem.notes["model_from"],
        "actuation": problem.actuation,
        "torque": bool(problem.notes["torque"]),
        "path_m": problem.path.tolist(),
        "path_arc_m": None if problem.arc is None else np.asarray(problem.arc).tolist(),
        "force_directions": len(problem.force_directions),
        "torque_directions": len(problem.torque_directions),
        "score": result.score,
        "default_within_limits": result.default_within_limits,
        "references": result.references.tolist(),
        "starts": result.starts,
        "refined_scores_within_limits": sorted(refined, reverse=True),
        "evaluations": result.evaluations,
        "default": _layout_summary(problem, problem.default_positions),
        "placed": _layout_summary(problem, result.positions),
    }


def write_outputs(out: Path, scenario, problem, result, *, source: str = "") -> dict:
    summary = summarise(problem, result)
    header = (
        f"eddy-drake place {source}: {problem.count} sources on the {problem.mount.kind} mount,\n"
        f"model {problem.model} ({problem.notes['model_from']}), actuation {problem.actuation}:\n"
        f"worst-case authority on the path x{result.score:.4g} of the default layout's.\n"
        f'Run: eddy-drake simulate {source or "SCENARIO"} --scenario-text "$(cat placement.yaml)"'
    )
    out = Path(out)
    atomic_write_text(
        out / "placement.yaml", placement_problem.override_text(result.positions, header)
    )
    placed = placement_problem.placed_scenario(scenario, result.positions)
    atomic_write_text(out / "scenario.yaml", dump_scenario(placed))
    atomic_write_json(out / "placement.json", summary)
    plot(problem, summary, out / "placement.png")
    return summary


def draw_layouts(figure, subplot: tuple, problem, default, placed):
    """The mount, the path and the ``default`` and ``placed`` source positions ((n, 3), m) in cm,
    in the subplot ``subplot`` of ``figure``: a top view for a plane mount (the tank's), 3-D
    within the spherical mount's outer sphere otherwise.  Returns the axes."""
    from matplotlib.patches import Rectangle

    route, mount = problem.path, problem.mount
    if mount.kind == "plane":
        ax = figure.add_subplot(*subplot)
        cx, cy = mount.center
        ax.add_patch(
            Rectangle(
                (100 * (cx - mount.half_x), 100 * (cy - mount.half_y)),
                200 * mount.half_x,
                200 * mount.half_y,
                fill=False,
                ls="--",
                color="0.5",
                label=f"mount (z = {100 * mount.depth:.0f} cm)",
            )
        )
        ax.plot(100 * route[:, 0], 100 * route[:, 1], "-", color="0.3", lw=1, label="path")
        ax.plot(100 * default[:, 0], 100 * default[:, 1], "x", ms=9, mew=2, label="default")
        ax.plot(100 * placed[:, 0], 100 * placed[:, 1], "o", ms=8, label="placed")
        ax.set_aspect("equal")
        ax.set_xlabel("x, cm")
        ax.set_ylabel("y, cm")
        return ax
    ax = figure.add_subplot(*subplot, projection="3d")
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(0, np.pi, 13))
    r = 100 * mount.r_max
    ax.plot_wireframe(
        r * np.cos(u) * np.sin(v), r * np.sin(u) * np.sin(v), r * np.cos(v), color="0.85", lw=0.5
    )
    ax.plot(*(100 * route.T), "-", color="0.3", lw=1.5, label="path")
    ax.scatter(*(100 * default.T), marker="x", s=60, label="default")
    ax.scatter(*(100 * placed.T), marker="o", s=50, label="placed")
    ax.set_xlabel("x, cm")
    ax.set_ylabel("y, cm")
    ax.set_zlabel("z, cm")
    return ax


def plot(problem, summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure = plt.figure(figsize=(10, 4.2))
    default = np.asarray(summary["default"]["positions_m"])
    placed = np.asarray(summary["placed"]["positions_m"])
    route = problem.path
    ax = draw_layouts(figure, (1, 2, 1), problem, default, placed)
    if problem.mount.kind == "plane":
        ax.set_title("sources under the tank (top view)", fontsize=9)
    else:
        ax.set_title("sources around the workspace", fontsize=9)
    ax.legend(fontsize=7, loc="best")
    ax = figure.add_subplot(1, 2, 2)
    arc = 100 * np.asarray(summary["path_arc_m"] or np.arange(len(route)))
    for key, label, unit, colour in (
        ("force_along_path_N", "force", "N", "C0"),
        ("torque_along_path_Nm", "torque", "N m", "C3"),
    ):
        if summary["default"][key] is None:
            continue
        for which, style in (("default", "--"), ("placed", "-")):
            ax.semilogy(
                arc, summary[which][key], style, color=colour, label=f"{label} ({unit}), {which}"
            )
    ax.set_xlabel("arc length along the path, cm")
    ax.set_ylabel("worst over directions")
    ax.set_title(
        f"authority along the path ({summary['model']}, {summary['actuation']}): "
        f"x{summary['score']:.3g} worst case",
        fontsize=9,
    )
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path, "wb") as handle:
        figure.savefig(handle, dpi=110, format="png")
    plt.close(figure)
