"""Field-source layouts and Omnimagnet hardware limits (the paper's §5.1 and §5.6).

* ``tank_layout``: the 4-source rig under the water tank (the paper gives no geometry; the default
  (+-0.10, +-0.10, -0.08) m is our choice, listed with its reason on the docs' "Choices" page: with
  Eq. 1 it can push a copper sphere of r = 0.02 m at the centre in every planar direction).
* ``equidistant_layout``: n = 2..6 sources at one distance from the workspace centre with maximal
  separation: antipodal pair, equilateral triangle, tetrahedron, triangular bipyramid, octahedron.
* ``OmnimagnetLimits``: m_max = 40 A m^2 at 15 Hz, 8 A per coil, 10 A shared supply, 80 V amplifiers,
  alpha = 7.00 m^2 (the linear dipole-to-current map of Petruska & Abbott 2014).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from eddy_drake.common.validation import (
    MAX_DIPOLE_STRENGTH,
    as_finite_array,
    as_positive_array,
    check_magnitude,
)
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ, DEFAULT_MAX_DIPOLE


@dataclass(frozen=True)
class OmnimagnetLimits:
    """Hardware limits of one Omnimagnet and its amplifiers (the paper's §5.1).

    ``coil_resistance_ohm`` and ``coil_inductance_h`` are not in the paper; the defaults are chosen so
    that the 80 V amplifier limit caps the dipole at about 40 A m^2 at 15 Hz, which is where Pham et
    al. (2021) found the largest wrenches for this hardware.
    """

    max_dipole: float = DEFAULT_MAX_DIPOLE  # A m^2, the paper's m_max
    frequency_hz: float = DEFAULT_FREQUENCY_HZ  # the fixed rotation frequency
    max_coil_current: float = 8.0  # A, AMC16A8 amplifier
    max_supply_current: float = 10.0  # A, PS16L80 shared supply
    max_voltage: float = 80.0  # V, amplifier and supply
    dipole_per_current: float = 7.00  # alpha, m^2: m = alpha * i (Petruska & Abbott 2014)
    coil_resistance_ohm: float = 3.0
    coil_inductance_h: float = 0.14

    def __post_init__(self):
        # Every limit finite and > 0: max_dipole=nan used to be accepted and gave 1000 A m^2.
        for f in dataclasses.fields(self):
            value = float(as_positive_array(f.name, getattr(self, f.name)))
            if f.name == "max_dipole":
                check_magnitude("max_dipole", value, MAX_DIPOLE_STRENGTH)
            object.__setattr__(self, f.name, value)


@dataclass(frozen=True)
class SourceLayout:
    """Where the field sources are: positions (n, 3) m and orientations (n, 3, 3) world_R_magnet."""

    name: str
    positions: np.ndarray
    orientations: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self):
        positions = as_finite_array("positions", self.positions).reshape(-1, 3)
        if len(positions) < 1:
            raise ValueError("positions: a layout needs at least one source")
        orientations = (
            np.broadcast_to(np.eye(3), (len(positions), 3, 3)).copy()
            if self.orientations is None
            else as_finite_array("orientations", self.orientations).reshape(-1, 3, 3)
        )
        if len(orientations) != len(positions):
            raise ValueError(
                f"orientations: {len(orientations)} rotations for {len(positions)} sources"
            )
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "orientations", orientations)

    @property
    def count(self) -> int:
        return len(self.positions)


def tank_layout(half_spacing: float = 0.10, depth: float = -0.08) -> SourceLayout:
    """Four sources at (+-half_spacing, +-half_spacing, depth) below the object plane z = 0."""
    half_spacing = float(as_positive_array("half_spacing", half_spacing))
    depth = float(as_finite_array("depth", depth))
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)
    positions = np.column_stack([half_spacing * signs, np.full(4, depth)])
    return SourceLayout("tank_4", positions)


def maximal_separation_directions(count: int) -> np.ndarray:
    """Unit vectors of n = 2..6 points on the sphere with maximal separation, shape (n, 3)."""
    if count == 2:
        directions = [[1, 0, 0], [-1, 0, 0]]
    elif count == 3:
        angles = 2.0 * np.pi * np.arange(3) / 3.0
        directions = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(3)])
    elif count == 4:
        directions = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3.0)
    elif count == 5:
        angles = 2.0 * np.pi * np.arange(3) / 3.0
        equator = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(3)])
        directions = np.vstack([equator, [[0, 0, 1], [0, 0, -1]]])
    elif count == 6:
        directions = np.vstack([np.eye(3), -np.eye(3)])
    else:
        raise ValueError(f"count: equidistant layouts exist for 2..6 sources (got {count})")
    return np.asarray(directions, dtype=float)


def equidistant_layout(count: int, distance: float = 0.10, center=(0.0, 0.0, 0.0)) -> SourceLayout:
    """n sources at ``distance`` from ``center`` with maximal separation (the paper's §5.2, §5.6)."""
    distance = float(as_positive_array("distance", distance))
    center = as_finite_array("center", center).reshape(3)
    positions = center + distance * maximal_separation_directions(int(count))
    return SourceLayout(f"equidistant_{count}", positions)
