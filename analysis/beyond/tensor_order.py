"""How many terms the identified anisotropic response needs (``physics.tensor_response``).

For each object the FEM world's wrenches (``fem.WorldObject``, one source at a time, the shape
seed's sampling ``estimation.shape_seed.sample_configurations`` over the square task's workspace)
are fitted by weighted linear least squares (``shape_seed.fit_tensor``) at each order of the
response, and the relative residual per wrench component is reported on the fitted configurations
and on held-out ones (another sampling seed): the model error of each order, the basis for the
default order.  Two workspaces:

* ``planar``: the tank's (positions in the plane, yaw only), the one the closed loops run in;
* ``spatial``: the same box with orientations uniform over SO(3) and +-1 cm in z, where every
  entry of the tensor is seen.

The pooled relative residual ||w_k - w^_k|| / ||w_k|| over the configurations is dominated by the
largest wrenches (the nearest sources), so the median per-configuration error of the force and the
torque vectors is reported too.

Rows per object: the equivalent sphere (``shape_seed.fit_sphere``, the controller's Eq. 1 model,
for comparison), the tensor of order 1 (12 unknowns), the same with R~ unconstrained (18: the
reciprocity check, its antisymmetric part relative to the whole), and order 2 (72).

Superposed commands (``superposed``, the planar workspace): every source's phasor at once, each a
random complex vector (Gaussian real and imaginary parts, its norm uniform in [0, 1] x the sampled
dipole), at held-out poses; the FEM world's wrench (``fem.WorldObject.wrench`` of all the phasors)
against each order's tensor (``TensorResponseModel.basis``): fitted to one source at a time (the
seed the controller starts from) and refitted to superposed commands (``shape_seed.fit_tensor_basis``,
the best that order can do for them).  Superposition drives the cross terms between sources,
which one source at a time never shows the fit.

Usage: ``python -m analysis.beyond.tensor_order [--quick] [--objects ...] [--out DIR]``; writes
``tensor_order.json``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from analysis.common.results import write_json
from analysis.common.runner import experiment_parser, print_table
from analysis.paper import fig14_nonspherical as fig14
from eddy_drake.estimation import shape_seed
from eddy_drake.physics import fem, shapes, tensor_response
from eddy_drake.scenario import build

NAME = "tensor_order"
OBJECTS = (
    "aluminum_structure",
    "aluminum_box",
    "aluminum_box_iron_12g",
    "aluminum_box_iron_40g",
    "copper_cuboid",
)
#: Configurations fitted and held out (the seed's count), and the held-out sampling's seed.
FIT_COUNT = shape_seed.SAMPLE_COUNT
HELD_OUT_COUNT = 200
HELD_OUT_SEED = 1
QUICK_COUNT = 120
#: The spatial workspace's half-height, m.
SPATIAL_HALF_HEIGHT = 0.01
MODELS = ("sphere", "order_1", "order_1_full", "order_2")
#: Superposed commands fitted and held out (poses of the planar workspace), and their seeds.
SUPERPOSED_COUNT = 200
SUPERPOSED_SEED = 2
TENSOR_ORDERS = {"order_1": 1, "order_2": 2}


def workspaces(name: str) -> dict[str, shape_seed.Workspace]:
    scenario = fig14.load(fig14.object_overrides(name))
    planar = build.seed_workspace(scenario)
    lift = np.array([0.0, 0.0, SPATIAL_HALF_HEIGHT])
    spatial = shape_seed.Workspace(
        planar.source_positions, planar.lower - lift, planar.upper + lift, planar=False
    )
    return {"planar": planar, "spatial": spatial}


def predicted(fitted, configurations, options) -> np.ndarray:
    """(N, 6) the wrenches a fitted model (sphere or tensor seed) predicts at ``configurations``."""
    if isinstance(fitted, shape_seed.ShapeSeed):
        return shape_seed.sphere_wrenches(fitted.params, configurations, options)
    basis = shape_seed.tensor_basis(configurations, fitted.order, fitted.symmetric)
    return np.einsum("pkj,j->pk", basis, fitted.theta)


def median_errors(wrenches, guess) -> dict[str, float]:
    """The median over configurations of |f - f^| / |f| and |tau - tau^| / |tau|: the typical
    configuration, which the pooled residual (dominated by the largest wrenches) does not show."""
    errors = {}
    for label, part in (("force", slice(0, 3)), ("torque", slice(3, 6))):
        size = np.linalg.norm(wrenches[:, part], axis=1)
        error = np.linalg.norm(wrenches[:, part] - guess[:, part], axis=1)
        errors[label] = float(np.median(error[size > 0] / size[size > 0]))
    return errors


def superposed_samples(world, workspace, frequency_hz, count, seed):
    """(positions (N, 3), rotations (N, 3, 3), phasors (N, n, 3), FEM wrenches (N, 6)) of random
    superposed commands at poses of ``workspace`` (module docstring) in the FEM ``world``
    (``fem.WorldObject``); poses it refuses (a source too close for its fit) are dropped."""
    poses = shape_seed.sample_configurations(workspace, count, seed)
    rng = np.random.default_rng(seed)
    sources = workspace.source_positions
    phasors = rng.standard_normal((count, len(sources), 3)) + 1j * rng.standard_normal(
        (count, len(sources), 3)
    )
    scale = shape_seed.SAMPLE_DIPOLE * rng.random((count, len(sources), 1))
    phasors *= scale / np.linalg.norm(phasors, axis=2, keepdims=True)
    wrenches = np.zeros((count, 6))
    kept = np.zeros(count, dtype=bool)
    for i in range(count):
        try:
            wrenches[i] = world.wrench(
                poses.positions[i], poses.rotations[i], sources, phasors[i], frequency_hz
            )
        except fem.FitError:
            continue
        kept[i] = True
    return poses.positions[kept], poses.rotations[kept], phasors[kept], wrenches[kept]


def superposed_basis(sources, order: int, samples) -> np.ndarray:
    """(N, 6, P) the order's wrench basis of each superposed sample (``superposed_samples``)."""
    model = tensor_response.TensorResponseModel(sources, order)
    positions, rotations, phasors, _ = samples
    return np.stack(
        [model.basis(p, r, m) for p, r, m in zip(positions, rotations, phasors, strict=True)]
    )


def superposed_errors(spec, conductivity, workspace, frequency_hz, one_source_fits, count):
    """Per order: held-out superposed errors of the one-source fit and of a superposed refit."""
    world = fem.WorldObject(shapes.normalize_shape(spec), conductivity)  # one load for both sets
    train = superposed_samples(world, workspace, frequency_hz, count, SUPERPOSED_SEED)
    test = superposed_samples(world, workspace, frequency_hz, count, SUPERPOSED_SEED + 1)
    rows = {}
    for model, order in TENSOR_ORDERS.items():
        test_basis = superposed_basis(workspace.source_positions, order, test)
        refit = shape_seed.fit_tensor_basis(
            superposed_basis(workspace.source_positions, order, train), train[3], order
        )
        rows[model] = {}
        for label, theta in (
            ("one_source_fit", one_source_fits[model]),
            ("superposed_fit", refit.theta),
        ):
            guess = np.einsum("pkj,j->pk", test_basis, theta)
            rows[model][label] = {
                "held_out_residual": shape_seed.relative_residual(test[3], guess).tolist(),
                "held_out_median_error": median_errors(test[3], guess),
            }
    return {"samples": len(train[3]), "held_out_samples": len(test[3]), "models": rows}


def fit_object(name: str, count: int, held_out: int) -> dict:
    """Every model's residuals for object ``name`` in both workspaces."""
    scenario = fig14.load(fig14.object_overrides(name))
    spec, conductivity = build.estimator_conductor(scenario)
    frequency_hz = scenario.sources.frequency_hz
    record: dict = {"object": name, "workspaces": {}}
    for label, workspace in workspaces(name).items():
        options = shape_seed.SeedOptions(build.seed_coefficients(scenario), frequency_hz, count)
        configurations, wrenches = shape_seed.fem_samples(spec, conductivity, workspace, options)
        test_options = dataclasses.replace(options, count=held_out, seed=HELD_OUT_SEED)
        test_configurations, test_wrenches = shape_seed.fem_samples(
            spec, conductivity, workspace, test_options
        )
        rows = {}
        thetas = {}
        for model in MODELS:
            if model == "sphere":
                fitted = shape_seed.fit_shape_sphere(
                    spec, conductivity, configurations, wrenches, options
                )
                residual, unknowns, rank = fitted.residual, 2, 2
            else:
                order = 2 if model == "order_2" else 1
                fitted = shape_seed.fit_tensor(
                    configurations, wrenches, order, symmetric=model != "order_1_full"
                )
                residual, rank = fitted.residual, fitted.rank
                unknowns = tensor_response.parameter_count(order, fitted.symmetric)
                thetas[model] = fitted.theta
            guess = predicted(fitted, test_configurations, options)
            held = shape_seed.relative_residual(test_wrenches, guess)
            rows[model] = {
                "unknowns": unknowns,
                "rank": rank,
                "residual": np.asarray(residual).tolist(),
                "held_out_residual": held.tolist(),
                "held_out_median_error": median_errors(test_wrenches, guess),
            }
            if model == "order_1_full":
                matrix = tensor_response.response_matrix(fitted.theta, 1, symmetric=False)
                rows[model]["antisymmetric_fraction"] = float(
                    np.linalg.norm(matrix - matrix.T) / np.linalg.norm(matrix + matrix.T)
                )
        record["workspaces"][label] = {
            "samples": configurations.count,
            "held_out_samples": test_configurations.count,
            "models": rows,
        }
        if workspace.planar:
            record["superposed"] = superposed_errors(
                spec, conductivity, workspace, frequency_hz, thetas, held_out
            )
    return record


def _one_source_median(record, model) -> dict:
    return record["workspaces"]["planar"]["models"][model]["held_out_median_error"]


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, f"{QUICK_COUNT} configurations")
    parser.add_argument("--objects", nargs="+", default=list(OBJECTS), choices=OBJECTS)
    args = parser.parse_args(argv)
    count = QUICK_COUNT if args.quick else FIT_COUNT
    held_out = QUICK_COUNT // 2 if args.quick else HELD_OUT_COUNT
    records = [fit_object(name, count, held_out) for name in args.objects]
    table = []
    for record in records:
        for label, space in record["workspaces"].items():
            for model, row in space["models"].items():
                force, torque = row["held_out_residual"][:3], row["held_out_residual"][3:]
                median = row["held_out_median_error"]
                table.append(
                    (record["object"], label, model, row["unknowns"], row["rank"])
                    + tuple(force)
                    + tuple(torque)
                    + (median["force"], median["torque"])
                )
    print_table(
        [
            ("object", "22s"),
            ("workspace", "9s"),
            ("model", "13s"),
            ("unknowns", "8d"),
            ("rank", "4d"),
        ]
        + [(f"held-out {k}", "11.3f") for k in ("fx", "fy", "fz", "tx", "ty", "tz")]
        + [("median |df|/|f|", "15.3f"), ("median |dt|/|t|", "15.3f")],
        table,
    )
    superposed_table = [
        (record["object"], model, label, errors["force"], errors["torque"])
        for record in records
        for model, fits in record["superposed"]["models"].items()
        for label, errors in (
            ("one source: held out", _one_source_median(record, model)),
            ("superposed, one-source fit", fits["one_source_fit"]["held_out_median_error"]),
            ("superposed, superposed fit", fits["superposed_fit"]["held_out_median_error"]),
        )
    ]
    print_table(
        [
            ("object", "22s"),
            ("model", "8s"),
            ("commands, fit", "28s"),
            ("median |df|/|f|", "15.3f"),
            ("median |dt|/|t|", "15.3f"),
        ],
        superposed_table,
    )
    report = {
        "description": "relative residual per wrench component of the identified anisotropic "
        "response at each order, fitted by linear least squares to the FEM world's wrenches",
        "settings": {
            "fit_count": count,
            "held_out_count": held_out,
            "held_out_seed": HELD_OUT_SEED,
            "spatial_half_height_m": SPATIAL_HALF_HEIGHT,
            "superposed_held_out_count": held_out,
            "superposed_seeds": [SUPERPOSED_SEED, SUPERPOSED_SEED + 1],
            "length_scale_m": tensor_response.LENGTH_SCALE,
            "quick": args.quick,
        },
    }
    report["objects"] = records
    write_json(args.out / f"{NAME}.json", report)
    return report


if __name__ == "__main__":
    main()
