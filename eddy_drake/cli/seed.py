"""``eddy-drake seed SHAPE``: the sphere (r, sigma) that best fits a shape's response (§6's seed).

    eddy-drake seed SHAPE.yaml|SCENARIO.yaml|LIBRARY_NAME [--coefficients fea|experiment|physics_fit]

SHAPE.yaml holds one shape tag (e.g. ``!Box {size: [0.04, 0.04, 0.02]}``) and LIBRARY_NAME is a
library object (``aluminum_structure``): both are seeded over the default scenario's workspace.
SCENARIO.yaml is seeded as its estimator would be (``estimator.seed_shape``, else its object).
Prints the fitted r and sigma, the fit's relative residual (force and torque, the largest
component of each), Eq. 25's weight from the fit's information, and the equivalent-volume sphere
of the same material for comparison (``eddy_drake.estimation.shape_seed``).
"""

from __future__ import annotations

import textwrap
from pathlib import Path

from eddy_drake.cli.arguments import UserError
from eddy_drake.common.options import CoefficientSet, choices
from eddy_drake.estimation import shape_seed
from eddy_drake.physics import object_library
from eddy_drake.scenario import build
from eddy_drake.scenario.loading import load_scenario, read_text_file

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


def _scenario(argument: str, coefficients: str | None):
    texts = [] if coefficients is None else [f"controller: {{coefficients: {coefficients}}}"]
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
        return load_scenario(scenario_text=[shape, *texts])
    return load_scenario(path, scenario_text=texts)


def run(args) -> int:
    scenario = _scenario(args.shape, args.coefficients)
    est = scenario.estimator
    where = "estimator.seed_shape" if est.seed_shape is not None else "object.shape"
    spec, conductivity = build._conductor(scenario, est.seed_shape, where, "seed")
    try:
        seed = build.estimator_seed(scenario)
    except ValueError as error:  # the workspace gives nothing to fit (names why)
        raise UserError(str(error)) from None
    rows = [
        ("seed (fit)", seed.radius, seed.conductivity),
        ("equivalent volume", shape_seed.equivalent_volume_radius(spec), conductivity),
    ]
    print(f"coefficients {build.seed_coefficients(scenario)}, {seed.samples} configurations")
    print(f"{'sphere':<18} {'r (mm)':>8} {'sigma (MS/m)':>13}")
    for label, radius, sigma in rows:
        print(f"{label:<18} {1e3 * radius:8.2f} {1e-6 * sigma:13.2f}")
    force, torque = seed.residual[:3].max(), seed.residual[3:].max()
    print(f"residual (relative, largest component): force {force:.3f}, torque {torque:.3f}")
    print(f"prior weight (Eq. 25, from the fit's information): {shape_seed.prior_weight(seed):.4g}")
    return 0
