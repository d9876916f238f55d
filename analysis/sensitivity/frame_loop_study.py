"""Why the square frame is hard to steer (Fig. 14): its wrench against the controller's sphere model.

The adaptive controller models every object as one sphere of Table 1's "experiment" set with an
estimated radius and conductivity (§5.5).  This study asks how well *any* such sphere can describe
the object's real wrench over the tank task: at body positions on a grid over the square's
neighbourhood (z = 0), yaws 0-45 deg, each of the four sources alone and rotation axes spread over
the sphere (m = 40 A m^2, 15 Hz), it compares the world's wrench (``ObjectWrenchModel``, truth
``exact``: the frame's FEM response; ``fea``: the calibrated sphere lattice of the old world) with
the sphere model's for every (r, sigma) on a grid, and keeps the best:

* the relative misfit of the planar wrench [f_x, f_y, tau_z / 0.05 m] (0 = a sphere explains it);
* at the best (r, sigma): the angle between the model's and the world's planar force (median, share
  above 45 and 90 deg: commands the controller believes push one way and that push another), the
  yaw-torque ratio world / model, and the share of the planar force the model predicts at all;
* the same for the copper sphere on the exact world (the baseline: only Table 1's error).

    python -m analysis.sensitivity.frame_loop_study [--quick] [--out DIR]

Writes frame_loop_study.{json,png}.  numpy only (the frame's shipped response).
"""

from __future__ import annotations

import numpy as np

from analysis.common.figures import plt
from analysis.common.results import compact
from analysis.common.runner import experiment_parser
from eddy_drake.common import rotations
from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.physics import object_library, objects, wrench_model
from eddy_drake.physics.world import ObjectWrenchModel

NAME = "frame_loop_study"
SOURCES = np.array(
    [[0.10, 0.10, -0.08], [-0.10, 0.10, -0.08], [-0.10, -0.10, -0.08], [0.10, -0.10, -0.08]]
)
STRENGTH = 40.0
LEVER = 0.05  # m: tau_z / LEVER weighs like a force
CASES = {
    "copper_sphere (exact)": ("sphere", "exact"),
    "aluminum_structure (exact: FEM loop)": ("aluminum_structure", "exact"),
    "aluminum_structure (fea lattice, old world)": ("aluminum_structure", "fea"),
}


def _axes(count: int) -> np.ndarray:
    """Fibonacci points on the unit sphere."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    phi = np.pi * (1.0 + 5**0.5) * k
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


def samples(quick: bool):
    grid = np.linspace(-0.06, 0.06, 4 if quick else 7)
    yaws = np.radians([0.0, 45.0] if quick else [0.0, 22.5, 45.0])
    axes = _axes(12 if quick else 32)
    out = []
    for x in grid:
        for y in grid:
            for yaw in yaws:
                for s in range(len(SOURCES)):
                    for axis in axes:
                        out.append((np.array([x, y, 0.0]), yaw, s, axis))
    return out


def world_wrenches(name: str, truth: str, items) -> np.ndarray:
    if name == "sphere":
        body = objects.single_sphere("copper", 0.02)
        model = ObjectWrenchModel(body, SOURCES, truth)
    else:
        body = object_library.library_object(name)
        model = ObjectWrenchModel(body, SOURCES, truth, library_name=name)
    out = np.zeros((len(items), 6))
    for i, (position, yaw, source, axis) in enumerate(items):
        commands = np.zeros((len(SOURCES), 5))
        commands[:, 1:4] = [0.0, 0.0, 1.0]
        commands[:, 4] = 15.0
        commands[source] = [STRENGTH, *axis, 15.0]
        rotation = rotations.quaternion_to_matrix(rotations.quaternion_from_yaw(yaw))
        out[i] = model.wrench(position, rotation, commands.reshape(-1))
    return out


def planar(w: np.ndarray) -> np.ndarray:
    return np.stack([w[..., 0], w[..., 1], w[..., 5] / LEVER], axis=-1)


def model_wrenches(items, radius, conductivity) -> np.ndarray:
    rho = np.array([position - SOURCES[source] for position, _, source, _ in items])
    axes = np.array([axis for _, _, _, axis in items])
    return wrench_model.sphere_wrench(
        rho, axes, STRENGTH, radius, conductivity, coefficients="experiment"
    )


def _fit(target, models, weights):
    best = None
    for (r, sigma), model in models.items():
        misfit = float(np.sum(weights * (model - target) ** 2) / np.sum(weights * target**2))
        if best is None or misfit < best[0]:
            best = (misfit, r, sigma, model)
    return best


def _rms_ratio(a, b) -> float:
    return float(np.sqrt(np.mean(a**2) / max(np.mean(b**2), 1e-300)))


def best_sphere(items, truth: np.ndarray, radii, conductivities) -> dict:
    target = planar(truth)
    models = {
        (r, sigma): planar(model_wrenches(items, r, sigma))
        for r in radii
        for sigma in conductivities
    }
    # The force alone and the yaw torque alone each pick their own sphere: for a sphere-like
    # object the two agree; their disagreement is what no (r, sigma) estimate can resolve.
    _, rf, sf, by_force = _fit(target, models, np.array([1.0, 1.0, 0.0]))
    _, rt, st, by_torque = _fit(target, models, np.array([0.0, 0.0, 1.0]))
    separate = {
        "force_only_fit": {
            "radius_m": rf,
            "conductivity_S_per_m": sf,
            "yaw_torque_world_over_model_rms": _rms_ratio(target[:, 2], by_force[:, 2]),
        },
        "torque_only_fit": {
            "radius_m": rt,
            "conductivity_S_per_m": st,
            "planar_force_world_over_model_rms": _rms_ratio(target[:, :2], by_torque[:, :2]),
        },
    }
    misfit, r, sigma, model = _fit(target, models, np.ones(3))
    f_true, f_model = target[:, :2], model[:, :2]
    norm = np.linalg.norm(f_true, axis=1) * np.linalg.norm(f_model, axis=1)
    cosine = np.sum(f_true * f_model, axis=1) / np.maximum(norm, 1e-300)
    angle = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
    # Weight by the world's planar force: tiny forces' directions do not matter.
    weight = np.linalg.norm(f_true, axis=1)
    weight = weight / weight.sum()
    tau_true, tau_model = target[:, 2], model[:, 2]
    return {
        "best_radius_m": r,
        "best_conductivity_S_per_m": sigma,
        "planar_misfit": misfit,
        "force_angle_median_deg": float(np.median(angle)),
        "force_weighted_share_angle_over_45": float(np.sum(weight[angle > 45.0])),
        "force_weighted_share_angle_over_90": float(np.sum(weight[angle > 90.0])),
        "yaw_torque_world_over_model_rms": float(
            np.sqrt(np.mean(tau_true**2) / max(np.mean(tau_model**2), 1e-300))
        ),
        "planar_force_world_rms_N": float(np.sqrt(np.mean(np.sum(f_true**2, axis=1)))),
        "yaw_torque_world_rms_N_m": float(np.sqrt(np.mean((tau_true * LEVER) ** 2))),
        "yaw_torque_model_rms_N_m": float(np.sqrt(np.mean((tau_model * LEVER) ** 2))),
        **separate,
        "_angles": angle,
    }


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, "coarser grids", executor=False)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    items = samples(args.quick)
    radii = np.geomspace(0.005, 0.06, 8 if args.quick else 24)
    conductivities = np.geomspace(3e6, 8e7, 6 if args.quick else 16)
    record = {
        "samples": len(items),
        "radius_grid_m": [radii[0], radii[-1]],
        "conductivity_grid_S_per_m": [conductivities[0], conductivities[-1]],
        "cases": {},
    }
    angles = {}
    for label, (name, truth) in CASES.items():
        result = best_sphere(items, world_wrenches(name, truth, items), radii, conductivities)
        angles[label] = result.pop("_angles")
        record["cases"][label] = result
        print(label, compact(result), flush=True)
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, values in angles.items():
        ax.hist(values, bins=36, range=(0, 180), histtype="step", density=True, label=label)
    ax.set_xlabel("angle between the world's and the best sphere model's planar force (deg)")
    ax.set_ylabel("density over commands")
    ax.set_title("Can one sphere of Table 1 describe the object? (tank task)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    name = f"{NAME}_quick" if args.quick else NAME
    fig.savefig(args.out / f"{name}.png", dpi=110)
    plt.close(fig)
    record["quick"] = bool(args.quick)
    atomic_write_json(args.out / f"{name}.json", compact(record))
    return record


if __name__ == "__main__":
    main()
