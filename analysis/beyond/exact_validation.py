"""Validation of the exact world: one PNG + JSON.

1. The FEM sphere against the exact multipole solution for rho / r = 1.5 ... 20 and three
   materials (``analysis.beyond.fem_validation.sphere_against_exact``: direct FEM solves, no fit);
   targets 1 % at rho / r >= 2 and 3 % at 1.5.
2. The shipped objects' fitted responses against direct FEM at the tank's and the 6-DOF layout's
   distances, error against the basis degree L (basis size (L + 1)^2 - 1), read from
   ``analysis/beyond/results/fem_responses.json`` (``analysis.beyond.fem_responses`` computes it on each
   response's own mesh); target 3 %.
3. Table 1 (both sets) and the dipole-order model against the exact sphere over X and rho / r
   (``analysis.beyond.exact_sphere_comparison``, which writes its own PNG + JSON beside this one).

    python -m analysis.beyond.exact_validation [--quick] [--out DIR]

``--quick``: copper only at three distances on ``fem.COARSE_MESH``, the comparison's coarse grids.
ngsolve is needed for part 1.
"""

from __future__ import annotations

import json
from pathlib import Path

from analysis.beyond import exact_sphere_comparison, fem_validation
from analysis.common.figures import plt, save_figure
from analysis.common.results import committed_path, compact
from analysis.common.runner import experiment_parser
from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.physics import fem

RESPONSES = committed_path("fem_responses.json")
LAYOUTS = {
    "tank": "tank, body centred",
    "tank_offset": "tank, body offset + yawed 30 deg",
    "tank_all_sources": "tank, 4 sources at once",
    "sixdof": "6-DOF, body unrotated",
    "sixdof_rotated": "6-DOF, body turned at random",
}
TARGET = 0.03


def object_table(responses: dict) -> dict:
    """Per object and layout: the worst force / torque error at each degree and at the world's."""
    out = {}
    for name, record in responses.items():
        if "fit" not in record:
            continue
        rows = {}
        for layout, data in record["fit"].items():
            pairs = zip(data["force_error_max"], data["torque_error_max"], strict=True)
            worst = [max(f, t) for f, t in pairs]
            rows[layout] = {
                "degrees": data["degrees"],
                "basis_sizes": data["basis_sizes"],
                "worst_error": worst,
                "fit_residual_max": data["fit_residual_max"],
                "world_error": worst[-1],
                "meets_target": worst[-1] <= TARGET,
            }
        out[name] = {
            "degree": record["degree"],
            "basis_fields": record["basis_fields"],
            "total_cpu_seconds": record.get("total_cpu_seconds"),
            "layouts": rows,
        }
    return out


def markdown(table: dict) -> str:
    layouts = list(LAYOUTS)
    lines = [
        "| object | L (fields) | " + " | ".join(layouts) + " |",
        "|---|---|" + "---|" * len(layouts),
    ]
    for name, data in table.items():
        cells = [name, f"{data['degree']} ({data['basis_fields']})"]
        for layout in layouts:
            row = data["layouts"].get(layout)
            cells.append("-" if row is None else f"{100 * row['world_error']:.2g}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(path: Path, spheres: dict, table: dict, comparison: dict) -> None:
    fig, axes = plt.subplots(2, 2, figsize=(13, 9))
    ax = axes[0, 0]
    for name, data in spheres.items():
        rows = [r for r in data["rows"] if r["axis"] == "oblique"]
        for quantity, style in (("force_error", "-o"), ("torque_error", "--s")):
            ax.semilogy(
                [r["rho_over_r"] for r in rows],
                [max(r[quantity], 1e-6) for r in rows],
                style,
                label=f"{name} (X = {data['X']:.2g}) {quantity.split('_')[0]}",
            )
    for level in (0.01, 0.03):
        ax.axhline(level, color="k", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_xlabel("rho / r")
    ax.set_ylabel("relative error, direct FEM vs exact")
    ax.set_title("(a) FEM sphere vs the multipole solution")
    ax.legend(fontsize=7)
    for ax, layouts, title in (
        (axes[0, 1], ("tank_offset", "tank_all_sources"), "(b) tank layout"),
        (axes[1, 0], ("sixdof", "sixdof_rotated"), "(c) 6-DOF layout (sources at 0.10 m)"),
    ):
        for k, (name, data) in enumerate(table.items()):
            color = f"C{k % 10}"
            for layout, style in zip(layouts, ("-o", "--s"), strict=True):
                row = data["layouts"].get(layout)
                if row is None:
                    continue
                ax.semilogy(
                    row["basis_sizes"],
                    row["worst_error"],
                    style,
                    color=color,
                    label=name if layout == layouts[0] else None,
                )
        ax.axhline(TARGET, color="k", lw=0.8, ls=":")
        ax.set_xlabel("basis size (L + 1)^2 - 1")
        ax.set_ylabel("worst relative error (force or torque) vs direct FEM")
        ax.set_title(f"{title}: - {LAYOUTS[layouts[0]]}, -- {LAYOUTS[layouts[1]]}", fontsize=9)
        ax.legend(fontsize=7)
    ax = axes[1, 1]
    near = comparison["over_distance_ratio"]
    components = comparison["components"]
    for model, style in (("physics", "-"), ("fea", "--"), ("experiment", ":")):
        ratios = near["ratios"][model]
        for k, component in enumerate(components):
            ax.plot(
                near["distance_ratios"],
                [row[k] for row in ratios],
                style,
                color=f"C{k}",
                label=f"{model} {component}" if model != "experiment" else None,
            )
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("rho / r (copper, r = 20 mm, 15 Hz)")
    ax.set_ylabel("model / exact")
    ax.set_title("(d) Table 1 (-- fea, : experiment) and dipole order (-) vs exact")
    ax.legend(fontsize=6, ncol=2)
    save_figure(fig, path, dpi=110)


def main(argv=None) -> dict:
    parser = experiment_parser(
        __file__, __doc__, "copper, 3 distances, coarse mesh", executor=False
    )
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.quick:
        spheres = fem_validation.sphere_against_exact((1.5, 2.0, 5.0), ("copper",), fem.COARSE_MESH)
    else:
        spheres = fem_validation.sphere_against_exact(
            fem_validation.RATIOS, fem_validation.MATERIALS, fem.DEFAULT_MESH
        )
    responses = json.loads(RESPONSES.read_text()) if RESPONSES.exists() else {}
    table = object_table(responses)
    comparison = exact_sphere_comparison.main(
        ["--out", str(args.out)] + (["--quick"] if args.quick else [])
    )
    rows = [r for d in spheres.values() for r in d["rows"]]
    summary = {
        "sphere_max_error_rho_ge_2": max(
            max(r["force_error"], r["torque_error"]) for r in rows if r["rho_over_r"] >= 2.0
        ),
        "sphere_max_error_rho_1p5": max(
            max(r["force_error"], r["torque_error"]) for r in rows if r["rho_over_r"] < 2.0
        ),
        "objects_meeting_target": {
            layout: sorted(
                name
                for name, data in table.items()
                if data["layouts"].get(layout, {}).get("meets_target")
            )
            for layout in LAYOUTS
        },
        "issue_check": comparison["issue_check"],
    }
    text = markdown(table)
    print(json.dumps({k: v for k, v in summary.items() if k != "issue_check"}, indent=1))
    print(text)
    record = {
        "quick": bool(args.quick),
        "mesh": (fem.COARSE_MESH if args.quick else fem.DEFAULT_MESH).key(),
        "target_object_error": TARGET,
        "summary": summary,
        "spheres": spheres,
        "objects": table,
        "objects_markdown": text,
        "comparison_files": "exact_sphere_comparison.{json,png}",
    }
    name = "exact_validation_quick" if args.quick else "exact_validation"
    plot(args.out / f"{name}.png", spheres, table, comparison)
    atomic_write_json(args.out / f"{name}.json", compact(record))
    return record


if __name__ == "__main__":
    main()
