"""The closed option sets, each spelled once: the scenario schema and the numerics share them.

Each set is a ``typing.Literal``: function signatures use it as the type, and ``choices(Set)``
(``typing.get_args``) gives the allowed values, in this order, for checks and error messages.  The
scenario schema (``eddy_drake.scenario``) sits above the numerics but validates its string fields
against the same objects; its fields stay ``str`` because pydrake's ``yaml_load_typed`` does not
read ``Literal`` types.

The sets and the paper's names for them:

* ``Policy``: the controller's inverse problem, Eq. 17 (``"wrench"``) or Eq. 18
  (``"inverse_dynamics"``).
* ``ControllerModel``: the controller's wrench model, the continuous-in-position Eqs. 2-16
  (``"continuous"``) or Pham et al. 2021's three positions (``"discrete"``).
* ``Actuation``: one source at a time (the paper's control) or every source's phasor at once (§6).
* ``SuperpositionModel``: the superposed wrench's sphere model, dipole-order or exact.
* ``ObjectModel``: the controller's model of the object, the paper's equivalent sphere of the
  estimated (r, sigma) (``"sphere"``), a known shape's FEM response (``"response"``) or the
  identified anisotropic response (``"tensor"``, §6).
* ``EstimatorModel``: what the estimator identifies, the sphere's (r, sigma) (``"sphere"``, the
  paper's) or the anisotropic response and the mass (``"tensor"``).
* ``Table1Set``: Table 1's coefficient sets of Eq. 1; ``CoefficientSet`` adds Eq. 1 fitted to the
  physics model; ``ControllerCoefficients`` adds ``"exact"`` (the exact sphere's magnitudes).
* ``OneSourceModel``: the one-source wrench models of the authority and placement computations.
* ``TruthModel``: the simulated world's wrench; ``SuperposingTruthModel`` those that superpose.
* ``OrientationMode``: the PD law on the whole pose (``"track"``) or damping only the spin (§6).
* ``StationKeepingMode``: the servicer holds its pose relative to the debris, in the world, or
  follows the online placement's target (§6); ``StationKeepingAllocation``: how its thrust shares
  the work with the field's predicted reaction.
* ``TrackerMethod``: the pose tracker's smoother.
* ``IdentificationLoss``: L_a (Eq. 20) or L_w (Eq. 21); ``IdentificationMethod``: the online step
  of Eq. 23 with or without momentum.
* ``EstimatorSeed``: the estimator's start and prior as configured (``"none"``) or from the sphere
  that best fits a shape's response (``"shape"``, §6's better initialisation).
"""

from __future__ import annotations

import typing
from typing import Literal

Policy = Literal["wrench", "inverse_dynamics"]
ControllerModel = Literal["continuous", "discrete"]
Actuation = Literal["one_at_a_time", "superposition"]
SuperpositionModel = Literal["dipole_order", "exact"]
ObjectModel = Literal["sphere", "response", "tensor"]
EstimatorModel = Literal["sphere", "tensor"]
Table1Set = Literal["fea", "experiment"]
CoefficientSet = Literal[Table1Set, "physics_fit"]
ControllerCoefficients = Literal[CoefficientSet, "exact"]
OneSourceModel = Literal[SuperpositionModel, Table1Set]
TruthModel = Literal["exact", "fea", "experiment", "physics"]
SuperposingTruthModel = Literal["exact", "physics"]
OrientationMode = Literal["track", "detumble"]
StationKeepingMode = Literal["relative", "inertial", "planned"]
StationKeepingAllocation = Literal["none", "cancel", "assist"]
TrackerMethod = Literal["spline", "spline_per_coordinate", "quadratic", "finite_difference"]
IdentificationLoss = Literal["acceleration", "wrench"]
IdentificationMethod = Literal["gradient", "momentum"]
EstimatorSeed = Literal["none", "shape"]


def choices(option_set) -> tuple[str, ...]:
    """The values of an option set, in the order of its definition (nested sets flattened)."""
    return typing.get_args(option_set)
