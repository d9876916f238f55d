"""Source placement (§6): the default layouts against ``eddy-drake place``'s, in
worst-case authority over the task's path and in closed-loop error, on the exact world.

Tasks: the square in the tank (``square_copper_tank``: 4 sources on the plane z = -0.08 m under the
tank's 0.30 m x 0.30 m footprint; planar forces and +-tau_z along the square) and one 6-DOF
regulation (``regulate_6dof_4_sources``: 4 sources on the sphere of 0.10 m around the workspace;
forces in 26 directions and +-tau about every axis along the straight move).  The authority is the
world's (``object.truth_model: exact``), one source at a time (the controller's actuation), minimum
source separation 0.08 m (our choice).  Per task:

* placement: ``eddy_drake.control.placement.optimise`` (multistart, the default first); the worst-case
  force and torque along the path of both layouts, and every start's refined value (the spread
  says how nonconvex the problem is);
* closed loop: the shipped scenario and the same with the placed sources, ``seeds`` sensor-noise
  seeds each (the sweep runner's default trial): tracking error (mean, max, and the mean after the
  first 60 s, past the start-up transient), final error, saturation; and, for the tank, the same
  square 8 times faster (300 s, full run only), where the default layout saturates: the placement
  depends on the path's geometry, not its speed, so the placed layout is the same;
* sensitivity (full run only): the tank's placement at minimum separations 0.06 and 0.12 m and a
  footprint shrunk by 3 cm, the 6-DOF one on a shell of 0.08-0.14 m: how much the result depends
  on the mounting choices.

Usage: ``python -m analysis.beyond.placement [--quick] [--seeds K] [--out DIR]``; writes placement.json,
placement.png and the placed layouts' overrides placement_<task>.yaml into DIR.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from analysis.common.figures import plt
from analysis.common.results import compact
from analysis.common.runner import Trial, experiment_parser, run_trials
from eddy_drake.cli.place import draw_layouts
from eddy_drake.common.atomic_io import atomic_open, atomic_write_json, atomic_write_text
from eddy_drake.control import placement
from eddy_drake.scenario import placement_problem
from eddy_drake.scenario.loading import load_scenario

NAME = "placement"
TASKS = {"tank_square": "square_copper_tank", "6dof_regulate": "regulate_6dof_4_sources"}
# Closed-loop variants of a task with the same placement: (label, extra YAML, s), full run only.
FAST = {"tank_square": [("tank_square_300s", "trajectory: {duration_s: 300.0}\n", 300.0)]}
SETTLED_AFTER_S = 60.0
# Quick: a short path, few starts and iterations, shortened trials (the pipeline, not the numbers).
QUICK = {"path_count": 10, "starts": 2, "iterations": 6, "durations": {"tank_square": 200.0}}
FULL = {"path_count": 40, "starts": 12, "iterations": 60, "durations": {}}
SENSITIVITY = {
    "tank_square": [
        ("min separation 0.06 m", {"min_separation": 0.06}),
        ("min separation 0.12 m", {"min_separation": 0.12}),
        ("footprint - 3 cm", {"margin": -0.03}),
    ],
    "6dof_regulate": [("shell 0.08-0.14 m", {"radii": (0.08, 0.14)})],
}
SENSITIVITY_STARTS = 6


def place(task: str, settings: dict, seed: int = 0, **kwargs) -> dict:
    """The placement of a task: problem, result and the layouts' worst cases (N, N m)."""
    scenario = load_scenario(TASKS[task])
    problem = placement_problem.problem_from_scenario(
        scenario, path_count=settings["path_count"], **kwargs
    )
    start = time.process_time()
    result = placement.optimise(
        problem,
        total_starts=settings["starts"],
        seed=seed,
        max_iterations=settings["iterations"],
    )
    cpu = time.process_time() - start
    default_worst = problem.worst_cases(problem.default_positions)
    placed_worst = problem.worst_cases(result.positions)
    names = ["force_N", "torque_Nm"][: len(problem.groups)]
    table_default, table_placed = (
        problem.table(problem.default_positions),
        problem.table(result.positions),
    )
    return {
        "problem": problem,
        "result": result,
        "summary": {
            "mount": problem.mount.describe(),
            "model": problem.model,
            "actuation": problem.actuation,
            "path_points": len(problem.path),
            "directions": {
                "force": len(problem.force_directions),
                "torque": len(problem.torque_directions),
            },
            "default_positions_m": problem.default_positions.tolist(),
            "placed_positions_m": result.positions.tolist(),
            "default_worst": dict(zip(names, default_worst.tolist(), strict=True)),
            "placed_worst": dict(zip(names, placed_worst.tolist(), strict=True)),
            "gain_per_group": dict(
                zip(names, (placed_worst / default_worst).tolist(), strict=True)
            ),
            "score": result.score,
            "refined_scores": sorted(
                (s["refined_score"] for s in result.starts if s["refined_within_limits"]),
                reverse=True,
            ),
            "starts": result.starts,
            "optimise_cpu_s": cpu,
            "path_arc_m": np.asarray(problem.arc).tolist(),
            "default_along_path": [
                table_default[:, g].min(axis=1).tolist() for g in problem.groups
            ],
            "placed_along_path": [table_placed[:, g].min(axis=1).tolist() for g in problem.groups],
        },
    }


def trials(
    task: str, override: str, seeds, duration: float | None, label: str | None = None, extra=""
) -> list[Trial]:
    out = []
    for layout, text in (("default", extra), ("placed", override + extra)):
        if duration is not None:
            text += f"simulation: {{duration_s: {duration}}}\n"
        for seed in seeds:
            out.append(
                Trial(
                    TASKS[task],
                    text,
                    seed=seed,
                    labels={"task": label or task, "layout": layout, "seed": seed},
                )
            )
    return out


METRICS = (
    "mean_position_error_m",
    "max_position_error_m",
    "mean_orientation_error_rad",
    "saturation_fraction",
)


EXTRA = ("final_position_error_m", "mean_position_error_after_60s_m")


def closed_loop(rows: list[dict]) -> dict:
    """Per task and layout: the metrics' mean over seeds, per seed, and the final position error."""
    summary: dict = {}
    for row in rows:
        block = summary.setdefault(row["task"], {}).setdefault(
            row["layout"], {m: [] for m in (*METRICS, *EXTRA)} | {"seeds": []}
        )
        for m in METRICS:
            block[m].append(row[m])
        log = row["log"]
        times = np.asarray(log["time_s"])
        error = np.linalg.norm(
            np.asarray(log["true_state"])[:, :3] - np.asarray(log["desired_state"])[:, :3], axis=1
        )
        block["final_position_error_m"].append(float(error[-1]))
        settled = times >= SETTLED_AFTER_S
        block["mean_position_error_after_60s_m"].append(
            float(np.trapezoid(error[settled], times[settled]) / np.ptp(times[settled]))
        )
        block["seeds"].append(row["seed"])
        block["completed"] = bool(block.get("completed", True) and row["completed"])
    for task in summary.values():
        for block in task.values():
            for key in (*METRICS, *EXTRA):
                block[f"{key}_mean"] = float(np.mean(block[key]))
    return summary


def plot(placements: dict, loops: dict, path: Path) -> None:
    figure = plt.figure(figsize=(13, 7.5))
    for row, (task, item) in enumerate(placements.items()):
        problem, s = item["problem"], item["summary"]
        default = np.asarray(s["default_positions_m"])
        placed = np.asarray(s["placed_positions_m"])
        ax = draw_layouts(figure, (2, 3, 3 * row + 1), problem, default, placed)
        ax.set_title(f"{task}: sources ({s['mount']['kind']} mount)", fontsize=9)
        ax.legend(fontsize=7)
        ax = figure.add_subplot(2, 3, 3 * row + 2)
        arc = 100 * np.asarray(s["path_arc_m"])
        for g, (label, colour) in enumerate((("force, N", "C0"), ("torque, N m", "C3"))):
            if g >= len(s["default_along_path"]):
                continue
            ax.semilogy(
                arc, s["default_along_path"][g], "--", color=colour, label=f"{label} default"
            )
            ax.semilogy(arc, s["placed_along_path"][g], "-", color=colour, label=f"{label} placed")
        ax.set_xlabel("arc length, cm")
        ax.set_title(f"worst over directions along the path: x{s['score']:.3g}", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        ax = figure.add_subplot(2, 3, 3 * row + 3)
        variants = [task] + [label for label, _, _ in FAST.get(task, []) if label in loops]
        ticks, names = [], []
        for v_index, variant in enumerate(variants):
            for l_index, layout in enumerate(("default", "placed")):
                values = 1e3 * np.asarray(loops[variant][layout]["mean_position_error_m"])
                x = 2.5 * v_index + l_index
                ax.bar(x, values.mean(), color=f"C{l_index}", alpha=0.6)
                ax.plot(np.full(len(values), x), values, "o", color="k", ms=4)
                ticks.append(x)
                names.append(f"{layout}\n{variant.replace(task, '').strip('_') or 'shipped'}")
        ax.set_xticks(ticks, names, fontsize=7)
        ax.set_ylabel("mean position error, mm")
        ax.set_title(f"{task}: closed loop (exact world), per seed", fontsize=9)
    figure.tight_layout()
    with atomic_open(path, "wb") as handle:
        figure.savefig(handle, dpi=110, format="png")
    plt.close(figure)


def main(argv=None) -> dict:
    parser = experiment_parser(
        __file__, __doc__, "a short path, 2 starts, 1 seed, a 200 s tank trial"
    )
    parser.add_size("--seeds", 1, 2, "seeds per layout")
    args = parser.parse_args(argv)
    settings = QUICK if args.quick else FULL
    seeds = list(range(args.seeds))
    args.out.mkdir(parents=True, exist_ok=True)
    placements, all_trials = {}, []
    for task in TASKS:
        item = place(task, settings)
        placements[task] = item
        s = item["summary"]
        print(
            f"{task}: worst case x{s['score']:.3g} ({s['gain_per_group']}) in "
            f"{s['optimise_cpu_s']:.0f} CPU s; refined {np.round(s['refined_scores'], 3).tolist()}",
            flush=True,
        )
        text = placement_problem.override_text(
            item["result"].positions,
            f"analysis/beyond/placement.py: {TASKS[task]}, worst-case authority x{s['score']:.4g}",
        )
        atomic_write_text(args.out / f"placement_{task}.yaml", text)
        all_trials += trials(task, text, seeds, settings["durations"].get(task))
        if not args.quick:
            for label, extra, duration in FAST.get(task, []):
                all_trials += trials(task, text, seeds, duration, label=label, extra=extra)
    rows = run_trials(
        NAME,
        all_trials,
        args,
        report={"by": ["task", "layout"], "metrics": list(METRICS)},
    )
    loops = closed_loop(rows)
    sensitivity = {}
    if not args.quick:
        for task, variants in SENSITIVITY.items():
            for label, kwargs in variants:
                reduced = dict(settings, starts=SENSITIVITY_STARTS)
                s = place(task, reduced, **kwargs)["summary"]
                sensitivity.setdefault(task, {})[label] = {
                    key: s[key]
                    for key in (
                        "mount",
                        "placed_positions_m",
                        "default_worst",
                        "placed_worst",
                        "gain_per_group",
                        "score",
                        "refined_scores",
                    )
                }
                print(f"{task} / {label}: x{s['score']:.3g}", flush=True)
    print(
        f"\n{'trials':17s} {'layout':8s} {'F worst N':>10s} {'T worst Nm':>10s} {'err mm':>7s}"
        f" {'>60 s':>7s} {'max mm':>7s} {'sat':>6s}"
    )
    for variant, loop in loops.items():
        task = next(t for t in TASKS if variant.startswith(t))
        s = placements[task]["summary"]
        for layout in ("default", "placed"):
            worst, block = s[f"{layout}_worst"], loop[layout]
            print(
                f"{variant:17s} {layout:8s} {worst['force_N']:10.3g} "
                f"{worst.get('torque_Nm', 0):10.3g} {1e3 * block['mean_position_error_m_mean']:7.3f}"
                f" {1e3 * block['mean_position_error_after_60s_m_mean']:7.3f}"
                f" {1e3 * block['max_position_error_m_mean']:7.2f}"
                f" {block['saturation_fraction_mean']:6.3f}"
            )
    result = {
        "quick": bool(args.quick),
        "seeds": seeds,
        "settings": {k: v for k, v in settings.items() if k != "durations"}
        | {"durations_s": settings["durations"]},
        "min_separation_m": placement.DEFAULT_MIN_SEPARATION,
        "placements": {task: item["summary"] for task, item in placements.items()},
        "closed_loop": loops,
        "sensitivity": sensitivity,
    }
    atomic_write_json(args.out / "placement.json", compact(result))
    plot(placements, loops, args.out / "placement.png")
    print(f"wrote {args.out / 'placement.json'} and placement.png")
    return result


if __name__ == "__main__":
    main()
