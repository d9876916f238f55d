"""The near field (rho < 1.5 r, the paper's §6): the authority gained, and whether tracking improves.

The paper keeps the object farther than 1.5 r from every source because Eq. 1 "underpredicts the
force-torque magnitude" closer; §6 expects more control authority there.  The exact world
(``eddy_drake.physics.exact``) is valid at any rho > r, so the near field is allowed where the world is
exact (``scenario_checks``: the object must not touch a source's housing, ``sources.housing_radius``).

1. Authority against rho / r (1.1 to 3): one source below a copper sphere (r = 2 cm, 15 Hz,
   per (A m^2)^2 of dipole: every wrench scales as m^2), the largest force guaranteed in every planar direction (the smallest over 12
   directions of the largest e . f, ``eddy_drake.control.authority.one_at_a_time_exact``) and the largest
   torque guaranteed about every axis (+-x, +-y, +-z), by the exact sphere and by the paper's models
   (Table 1 "experiment" and "fea", the dipole-order model): how much each misjudges it there.
2. Tracking: the square (§5.5) four times faster (600 s) on the tank, with the default layout
   (Omnimagnets of 40 A m^2 0.08 m below the corners of a 0.2 m square: rho / r >= 4) and with the
   near layout ``square_copper_tank_near`` (rotating 5 mm NdFeB magnets of 0.5 A m^2, 0.026 m below
   the corners of the path: rho / r down to 1.3, housing radius 5.5 mm), both starting at the first
   corner (``skip_approach``), each with the controller on the paper's model ("experiment") and on
   the exact sphere's magnitudes (``controller.coefficients: exact``).

Usage: ``python -m analysis.beyond.near_field [--quick] [--out DIR]``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.common.figures import plt, save_figure
from analysis.common.results import write_json
from analysis.common.runner import closed_loop, experiment_parser, module_trial, run_trials
from eddy_drake.control import authority

NAME = "near_field"
RADIUS, COPPER, FREQUENCY_HZ = 0.02, 5.8e7, 15.0
#: Authority per unit dipole (A m^2)^2: every wrench is m^2 times it.
MAX_DIPOLE = 1.0
MODELS = ("exact", "experiment", "fea", "dipole_order")
MODEL_LABELS = {
    "exact": "exact sphere (the world)",
    "experiment": 'Table 1 "experiment" (the controller)',
    "fea": 'Table 1 "fea"',
    "dipole_order": "dipole-order model",
}
LAYOUTS = {"default": "square_copper_tank", "near": "square_copper_tank_near"}
CONTROLLERS = ("experiment", "exact")
#: (choice) four times the paper's speed, so that authority can matter.
TASK_DURATION_S = 600.0


def authority_curves(ratios) -> dict:
    forces, torques = (
        authority.planar_force_directions(),
        authority.torque_directions("6dof"),
    )
    directions = np.vstack([forces, torques])
    curves = {}
    for model in MODELS:
        values = []
        for ratio in ratios:
            source = np.array([[0.0, 0.0, -ratio * RADIUS]])  # below the sphere at the origin
            best = authority.one_at_a_time_exact(
                source,
                np.zeros(3),
                directions,
                radius=RADIUS,
                conductivity=COPPER,
                max_dipole=MAX_DIPOLE,
                frequency_hz=FREQUENCY_HZ,
                model=model,
            )
            values.append(best)
        values = np.array(values)
        curves[model] = {
            "planar_force_guaranteed_N": values[:, : len(forces)].min(axis=1).tolist(),
            "planar_force_largest_N": values[:, : len(forces)].max(axis=1).tolist(),
            "torque_guaranteed_N_m": values[:, len(forces) :].min(axis=1).tolist(),
        }
    return curves


def structure_error(ratios, samples: int = 200) -> list[float]:
    """How far Eqs. 2-16 with the exact sphere's five magnitudes (the controller's "exact" model)
    are from the exact wrench over random axes: max |w_model - w_exact| / max |w_exact|."""
    from eddy_drake.physics import exact, wrench_model

    rng = np.random.default_rng(0)
    axes = rng.normal(size=(samples, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    rho_hat = np.array([0.0, 0.0, 1.0])
    errors = []
    for ratio in ratios:
        magnitudes = exact.canonical_magnitudes_per_dipole_squared(ratio * RADIUS, RADIUS, COPPER)
        model = wrench_model.wrench_from_magnitudes(rho_hat, axes, magnitudes)
        rho = np.broadcast_to(ratio * RADIUS * rho_hat, axes.shape)
        truth = exact.sphere_wrench(rho, axes, 1.0, RADIUS, COPPER)
        scale = np.abs(truth).max(axis=0)  # per component
        errors.append(float((np.abs(model - truth).max(axis=0) / scale).max()))
    return errors


def scenario_text(controller: str, seed: int, duration_s: float) -> str:
    return (
        f"controller: {{coefficients: {controller}}}\n"
        f"trajectory: {{duration_s: {duration_s}, skip_approach: true}}\n"
        f"simulation: {{duration_s: {duration_s}, seed: {seed}}}\n"
    )


def run_trial(scenario) -> dict:
    """One tracking trial: the summary of ``eddy_drake.runs.summary`` and the path."""
    from eddy_drake.runs.summary import summarize

    run, logs = closed_loop(scenario)
    summary = summarize(scenario, run, logs)
    every = max(1, len(logs["time"]) // 400)
    summary.update(
        path_xy=logs["true_state"][::every, 0:2].tolist(),
        reference_xy=logs["desired_state"][::every, 0:2].tolist(),
    )
    return summary


def plot(ratios, curves, results, path: Path) -> None:
    fig, axes = plt.subplots(1, 4, figsize=(21, 5))
    styles = {"exact": "k-", "experiment": "C1--", "fea": "C2-.", "dipole_order": "C0:"}
    exact = curves["exact"]
    for model in MODELS:
        force = np.asarray(curves[model]["planar_force_guaranteed_N"])
        torque = np.asarray(curves[model]["torque_guaranteed_N_m"])
        axes[0].semilogy(ratios, force, styles[model], label=MODEL_LABELS[model])
        axes[1].semilogy(ratios, torque, styles[model], label=MODEL_LABELS[model])
        if model != "exact":
            colour = styles[model][:2]
            axes[2].semilogy(
                ratios,
                force / np.asarray(exact["planar_force_guaranteed_N"]),
                colour + "-",
                label=f"{model}: force",
            )
            axes[2].semilogy(
                ratios,
                torque / np.asarray(exact["torque_guaranteed_N_m"]),
                colour + ":",
                label=f"{model}: torque",
            )
    for ax, title in (
        (axes[0], "force guaranteed in every planar direction (N per (A m^2)^2)"),
        (axes[1], "torque guaranteed about every axis (N m per (A m^2)^2)"),
        (axes[2], "model / exact"),
    ):
        ax.axvline(1.5, color="0.5", ls=":", lw=1)
        ax.set_xlabel("rho / r (source below the sphere; dotted: the paper's 1.5 r)")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    axes[2].axhline(1.0, color="k", lw=0.8)
    colours = {"default": "C0", "near": "C3"}
    line = {"experiment": "--", "exact": "-"}
    reference_drawn = set()
    for r in results:
        if r["layout"] not in reference_drawn:
            ref = np.asarray(r["reference_xy"])
            axes[3].plot(1e3 * ref[:, 0], 1e3 * ref[:, 1], color="0.75", lw=3, zorder=0)
            reference_drawn.add(r["layout"])
        p = np.asarray(r["path_xy"])
        axes[3].plot(
            1e3 * p[:, 0],
            1e3 * p[:, 1],
            line[r["controller"]],
            color=colours[r["layout"]],
            lw=1.2,
            label=f"{r['layout']} layout, controller {r['controller']}: mean "
            f"{1e3 * r['mean_position_error_m']:.2f} mm",
        )
    axes[3].set_aspect("equal")
    axes[3].set_xlabel("x (mm)")
    axes[3].set_ylabel("y (mm)")
    axes[3].set_title("the square, 4x the paper's speed (grey: reference)", fontsize=10)
    axes[3].legend(fontsize=7, loc="center")
    axes[3].grid(alpha=0.3)
    fig.suptitle("The near field: authority by model, and tracking with sources close to the path")
    save_figure(fig, path, dpi=110)


def main(argv=None) -> Path:
    parser = experiment_parser(__file__, __doc__, "8 distances, the near layout only, 150 s")
    args = parser.parse_args(argv)
    ratios = np.linspace(1.1, 3.0, 8 if args.quick else 20)
    curves = authority_curves(ratios)
    duration = 150.0 if args.quick else TASK_DURATION_S
    layouts = ("near",) if args.quick else tuple(LAYOUTS)
    jobs = [(layout, controller) for layout in layouts for controller in CONTROLLERS]
    print(f"{NAME}: {len(jobs)} tracking trials of {duration:g} s", flush=True)
    trials = [
        module_trial(
            __name__,
            LAYOUTS[layout],
            scenario_text(controller, 0, duration),
            0,
            {"layout": layout, "controller": controller},
        )
        for layout, controller in jobs
    ]
    results = run_trials(NAME, trials, args)
    exact = curves["exact"]
    at = {f"{x:.3g}": k for k, x in enumerate(ratios)}
    near_index = 0
    limit_index = int(np.argmin(np.abs(ratios - 1.5)))
    gain = {
        "rho_over_r": float(ratios[near_index]),
        "reference_rho_over_r": float(ratios[limit_index]),
        "planar_force": exact["planar_force_guaranteed_N"][near_index]
        / exact["planar_force_guaranteed_N"][limit_index],
        "torque": exact["torque_guaranteed_N_m"][near_index]
        / exact["torque_guaranteed_N_m"][limit_index],
    }
    misjudged = {
        model: {
            "planar_force_over_exact": (
                np.asarray(curves[model]["planar_force_guaranteed_N"])
                / np.asarray(exact["planar_force_guaranteed_N"])
            ).tolist(),
            "torque_over_exact": (
                np.asarray(curves[model]["torque_guaranteed_N_m"])
                / np.asarray(exact["torque_guaranteed_N_m"])
            ).tolist(),
        }
        for model in MODELS
        if model != "exact"
    }
    tracking = [
        {
            key: r[key]
            for key in (
                "layout",
                "controller",
                "completed",
                "failure_reason",
                "duration_s",
                "mean_position_error_m",
                "max_position_error_m",
                "saturation_fraction",
                "wall_time_s",
            )
        }
        for r in results
    ]
    args.out.mkdir(parents=True, exist_ok=True)
    png = args.out / f"{NAME}.png"
    plot(ratios, curves, results, png)
    payload = {
        "name": NAME,
        "settings": {
            "radius_m": RADIUS,
            "conductivity_S_m": COPPER,
            "frequency_hz": FREQUENCY_HZ,
            "authority_per_dipole_squared": True,
            "geometry": "one source below the sphere; planar = the plane perpendicular to rho",
            "task_duration_s": duration,
            "layouts": {k: LAYOUTS[k] for k in layouts},
        },
        "rho_over_r": ratios.tolist(),
        "index_of": at,
        "authority": curves,
        "gain_over_1_5_r": gain,
        "models_over_exact": misjudged,
        "exact_magnitudes_structure_error": structure_error(ratios),
        "tracking": tracking,
        "trials": results,
    }
    write_json(args.out / f"{NAME}.json", payload, rounded=True)
    print(
        f"exact authority at rho/r = {gain['rho_over_r']:.2f} over {gain['reference_rho_over_r']:.2f}:"
        f" force x{gain['planar_force']:.2f}, torque x{gain['torque']:.2f}"
    )
    for model, block in misjudged.items():
        print(
            f"{model:12s}/exact at rho/r = {ratios[0]:.2f}: force "
            f"{block['planar_force_over_exact'][0]:.3g}, torque {block['torque_over_exact'][0]:.3g}"
            f"; at {ratios[-1]:.2f}: {block['planar_force_over_exact'][-1]:.3g}, "
            f"{block['torque_over_exact'][-1]:.3g}"
        )
    for row in tracking:
        print(
            f"{row['layout']:8s} controller {row['controller']:10s}: mean "
            f"{1e3 * row['mean_position_error_m']:.3f} mm, max {1e3 * row['max_position_error_m']:.3f}"
            f" mm, saturated {row['saturation_fraction']:.2f}"
        )
    print(f"wrote {png}")
    return png


if __name__ == "__main__":
    main()
