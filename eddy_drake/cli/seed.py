"""``eddy-drake seed SHAPE``: the sphere (r, sigma) that best fits a shape's response (§6's seed).

    eddy-drake seed SHAPE.yaml|SCENARIO.yaml|LIBRARY_NAME [--coefficients fea|experiment|physics_fit]
        [--order 1|2]

SHAPE.yaml holds one shape tag (e.g. ``!Box {size: [0.04, 0.04, 0.02]}``) and LIBRARY_NAME is a
library object (``aluminum_structure``): both are seeded over the default scenario's workspace.
SCENARIO.yaml is seeded as its estimator would be (``estimator.seed_shape``, else its object).
Prints the fitted r and sigma, the fit's relative residual (force and torque, the largest
component of each), Eq. 25's weight from the fit's information, and the equivalent-volume sphere
of the same material for comparison (``eddy_drake.estimation.shape_seed``); then the anisotropic
response that best fits (``shape_seed.fit_tensor``, order ``--order``, default the scenario's
``estimator.tensor_order``): its residual per component and its induced-dipole block R~_11
(body frame, in units of ell^3 / mu0), the start of ``estimator.model: tensor``.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

from eddy_drake.cli.arguments import UserError
from eddy_drake.common.options import CoefficientSet, choices
from eddy_drake.estimation import shape_seed
from eddy_drake.physics import object_library, shapes, tensor_response
from eddy_drake.scenario import build
from eddy_drake.scenario.loading import load_scenario, mesh_folder, read_text_file

#: The subcommand's one-line help.
SEED_HELP = "the sphere parameters that best fit a shape's response (the estimator's seed)"


def add_parser(sub) -> None:
    seed = sub.add_parser("seed", help=SEED_HELP, description=__doc__.split("\n\n")[0])
    seed.add_argument("shape", help="SHAPE.yaml, SCENARIO.yaml or a library object's name")
    seed.add_argument(
        "--coefficients",
        default=None,
        choices=list(choices(CoefficientSet)),
        help="Eq. 1's set of the sphere model (default: the scenario controller's)",
    )
    seed.add_argument(
        "--order",
        type=int,
        default=None,
        choices=list(tensor_response.ORDERS),
        help="the tensor's order (default: the scenario's estimator.tensor_order)",
    )


def _scenario(argument: str, coefficients: str | None, order: int | None = None):
    texts = [] if coefficients is None else [f"controller: {{coefficients: {coefficients}}}"]
    if order is not None:
        texts.append(f"estimator: {{tensor_order: {int(order)}}}")
    name = argument.replace("aluminium", "aluminum")
    if name in object_library.library_shape_names():
        return load_scenario(
            scenario_text=[f"estimator: {{seed_shape: !Library {{name: {name}}}}}", *texts]
        )
    path = Path(argument)
    if path.suffix not in (".yaml", ".yml") or not path.is_file():
        raise UserError(
            f"{argument}: not a library object ({', '.join(object_library.library_shape_names())})"
            " nor a .yaml file"
        )
    text = read_text_file(path, "shape")
    if text.lstrip().startswith("!"):  # one shape tag: seeded over the default scenario
        shape = "estimator:\n  seed_shape:\n" + textwrap.indent(text, "    ")
        return load_scenario(scenario_text=[shape, *texts], text_folder=mesh_folder(path))
    return load_scenario(path, scenario_text=texts)


def run(args) -> int:
    scenario = _scenario(args.shape, args.coefficients, args.order)
    spec, conductivity = build.estimator_conductor(scenario)
    try:
        seed = build.estimator_seed(scenario)
    except ValueError as error:  # the workspace gives nothing to fit (names why)
        raise UserError(str(error)) from None
    rows = [
        ("seed (fit)", seed.radius, seed.conductivity),
        (
            "equivalent volume",
            object_library.equal_volume_radius(shapes.volume(spec)),
            conductivity,
        ),
    ]
    print(f"coefficients {build.seed_coefficients(scenario)}, {seed.samples} configurations")
    print(f"{'sphere':<18} {'r (mm)':>8} {'sigma (MS/m)':>13}")
    for label, radius, sigma in rows:
        print(f"{label:<18} {1e3 * radius:8.2f} {1e-6 * sigma:13.2f}")
    force, torque = seed.residual[:3].max(), seed.residual[3:].max()
    print(f"residual (relative, largest component): force {force:.3f}, torque {torque:.3f}")
    print(f"prior weight (Eq. 25, from the fit's information): {shape_seed.prior_weight(seed):.4g}")
    _print_tensor(build.tensor_seed(scenario))
    return 0


def _print_tensor(seed: shape_seed.TensorSeed) -> None:
    """The tensor seed's residual and its induced-dipole block."""
    unknowns = tensor_response.parameter_count(seed.order)
    print(f"tensor (order {seed.order}, {unknowns} unknowns, {seed.rank} determined):")
    labels = ("fx", "fy", "fz", "tx", "ty", "tz")
    print(
        "residual " + " ".join(f"{k} {v:.3f}" for k, v in zip(labels, seed.residual, strict=True))
    )
    ell = 1e3 * tensor_response.LENGTH_SCALE
    print(f"R~_11 (body frame, x ell^3 / mu0, ell = {ell:g} mm):")
    block = tensor_response.response_matrix(seed.theta, seed.order)[:3, :3]
    for row in block:
        print("  " + "  ".join(f"{format(v, '+.3f'):>15}" for v in row))
