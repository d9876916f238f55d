"""Manipulated objects: materials, spheres, the mass matrix of Eq. 19, the raft (§5.1), composites.

A composite object is several spheres rigidly attached and electrically isolated from each other
(the paper's aluminium extrusions, §5.7): each sphere feels the wrench of Eq. 1-16 at its own centre
and the body's wrench is their sum moved to the body origin.  It is the simulator's stand-in for
nonspherical objects (a cuboid is a lattice of spheres); the controller still models one sphere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from eddy_drake.common.validation import as_finite_array, as_positive_array


@dataclass(frozen=True)
class Material:
    name: str
    conductivity: float  # S/m
    density: float  # kg/m^3


#: Room-temperature values.  Aluminium is the 6061 alloy typical of lab spheres and space hardware.
MATERIALS: dict[str, Material] = {
    "copper": Material("copper", 5.8e7, 8940.0),
    "aluminum": Material("aluminum", 2.5e7, 2700.0),
    "brass": Material("brass", 1.5e7, 8500.0),
    "titanium": Material("titanium", 2.38e6, 4506.0),
}


def material(name: str) -> Material:
    """Looks up a material by name; ValueError lists the known ones."""
    key = {"aluminium": "aluminum"}.get(name, name)
    try:
        return MATERIALS[key]
    except KeyError:
        raise ValueError(f"material: must be one of {sorted(MATERIALS)} (got {name!r})") from None


#: The plastic raft of the tank experiments, §5.1: diag(0.15, 0.15, 0.15 kg, 3.7e-4, 3.7e-4, 6.7e-4 kg m^2).
RAFT_MASS_MATRIX_DIAGONAL = np.array([0.15, 0.15, 0.15, 3.7e-4, 3.7e-4, 6.7e-4])


def sphere_mass_matrix_diagonal(radius, density) -> np.ndarray:
    """Diagonal of Eq. 19, (..., 6): (4/3) pi r^3 gamma (x3), (8/15) pi r^5 gamma (x3).

    Preconditions (not checked): positive radius and density (this is on the estimator's hot path).
    """
    if np.ndim(radius) == 0 and np.ndim(density) == 0:  # one sphere: plain floats, no broadcasting
        volume = math.pi * float(radius) ** 3 * float(density)
        mass, inertia = (4.0 / 3.0) * volume, (8.0 / 15.0) * volume * float(radius) ** 2
        return np.array([mass, mass, mass, inertia, inertia, inertia])
    radius = np.asarray(radius, dtype=float)[..., None]
    density = np.asarray(density, dtype=float)[..., None]
    mass = (4.0 / 3.0) * np.pi * radius**3 * density
    inertia = (8.0 / 15.0) * np.pi * radius**5 * density
    return np.concatenate(np.broadcast_arrays(mass, mass, mass, inertia, inertia, inertia), axis=-1)


def sphere_mass_matrix_diagonal_derivative(radius, density) -> np.ndarray:
    """d/dr of ``sphere_mass_matrix_diagonal``, (..., 6)."""
    if np.ndim(radius) == 0 and np.ndim(density) == 0:
        area = math.pi * float(radius) ** 2 * float(density)
        mass, inertia = 4.0 * area, (8.0 / 3.0) * area * float(radius) ** 2
        return np.array([mass, mass, mass, inertia, inertia, inertia])
    radius = np.asarray(radius, dtype=float)[..., None]
    density = np.asarray(density, dtype=float)[..., None]
    mass = 4.0 * np.pi * radius**2 * density
    inertia = (8.0 / 3.0) * np.pi * radius**4 * density
    return np.concatenate(np.broadcast_arrays(mass, mass, mass, inertia, inertia, inertia), axis=-1)


@numba.njit(cache=True)
def sphere_mass_diagonal_one(radius, density, mass_out, derivative_out):
    """One sphere's ``sphere_mass_matrix_diagonal`` and its d/dr into (6,) outputs, compiled (the
    estimator's loss kernel); a scalar fast path, tests/common/test_fast_paths.py checks that it agrees."""
    volume = math.pi * radius**3 * density
    mass, inertia = (4.0 / 3.0) * volume, (8.0 / 15.0) * volume * radius**2
    area = math.pi * radius**2 * density
    d_mass, d_inertia = 4.0 * area, (8.0 / 3.0) * area * radius**2
    for i in range(3):
        mass_out[i], mass_out[3 + i] = mass, inertia
        derivative_out[i], derivative_out[3 + i] = d_mass, d_inertia


def sphere_mass_matrix(radius: float, density: float) -> np.ndarray:
    """Eq. 19 as a 6x6 matrix, validated."""
    radius = as_positive_array("radius", radius)
    density = as_positive_array("density", density)
    return np.diag(sphere_mass_matrix_diagonal(float(radius), float(density)))


@dataclass(frozen=True)
class Sphere:
    """A conductive sphere, centred at ``offset`` in the body frame: solid, or with
    ``inner_radius`` > 0 a hollow sphere (a shell from inner_radius to radius; only the ``exact``
    truth has its response, ``exact``'s Eq. S7)."""

    radius: float
    conductivity: float
    density: float
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inner_radius: float = 0.0

    def __post_init__(self):
        as_positive_array("radius", self.radius)
        as_positive_array("conductivity", self.conductivity)
        as_positive_array("density", self.density)
        as_finite_array("offset", self.offset)
        if not 0.0 <= float(self.inner_radius) < float(self.radius):
            raise ValueError(
                f"inner_radius: must be in [0, radius {self.radius}) (got {self.inner_radius})"
            )

    @classmethod
    def of(cls, material_name: str, radius: float, offset=(0.0, 0.0, 0.0)) -> Sphere:
        m = material(material_name)
        return cls(radius, m.conductivity, m.density, tuple(offset))

    @property
    def mass(self) -> float:
        return (4.0 / 3.0) * np.pi * (self.radius**3 - self.inner_radius**3) * self.density

    def mass_matrix_diagonal(self) -> np.ndarray:
        """Eq. 19's diagonal; a shell's is the solid sphere's minus its cavity's."""
        solid = sphere_mass_matrix_diagonal(self.radius, self.density)
        if self.inner_radius == 0.0:
            return solid
        return solid - sphere_mass_matrix_diagonal(self.inner_radius, self.density)


@dataclass(frozen=True)
class RigidObject:
    """What the simulator manipulates: conductive spheres on one body, plus inert mass.

    ``spheres`` carry the eddy currents; ``mass_matrix_diagonal`` is the whole body's (about its
    origin, along the body axes), including inert parts such as the raft.  ``center_of_mass``
    (body frame) and ``products_of_inertia`` (the inertia tensor's off-diagonal entries about the
    origin, [Ixy, Ixz, Iyz]) default to zero: the sphere lattices are symmetric about their
    origin; a shape solved by FEM carries its own (``shapes.mass_properties``).
    """

    name: str
    spheres: tuple[Sphere, ...]
    mass_matrix_diagonal: np.ndarray = field(default=None)  # type: ignore[assignment]
    center_of_mass: tuple[float, float, float] = (0.0, 0.0, 0.0)
    products_of_inertia: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if not self.spheres:
            raise ValueError("spheres: an object needs at least one conductive sphere")
        diagonal = self.mass_matrix_diagonal
        if diagonal is None:
            diagonal = composite_mass_matrix_diagonal(self.spheres)
        diagonal = as_positive_array("mass_matrix_diagonal", diagonal).reshape(6)
        object.__setattr__(self, "mass_matrix_diagonal", diagonal)
        for name in ("center_of_mass", "products_of_inertia"):
            values = as_finite_array(name, getattr(self, name)).reshape(3)
            object.__setattr__(self, name, tuple(float(v) for v in values))
        offsets = np.array([s.offset for s in self.spheres], dtype=float)
        object.__setattr__(self, "_offsets", offsets)

    @property
    def offsets(self) -> np.ndarray:
        return self._offsets  # type: ignore[attr-defined]

    def with_added_mass(self, diagonal) -> RigidObject:
        """The same object with extra mass centred on the body origin (e.g. the raft) added to
        its mass matrix (the centre of mass moves toward the origin)."""
        diagonal = np.asarray(diagonal, dtype=float)
        total = self.mass_matrix_diagonal + diagonal
        com = np.asarray(self.center_of_mass) * (self.mass_matrix_diagonal[0] / total[0])
        return RigidObject(self.name, self.spheres, total, tuple(com), self.products_of_inertia)


def composite_mass_matrix_diagonal(spheres) -> np.ndarray:
    """Mass and inertia about the body origin of rigidly attached spheres (parallel-axis theorem).

    Off-diagonal products of inertia are dropped: the composites we build are symmetric about the
    origin, for which they vanish.
    """
    total = np.zeros(6)
    for sphere in spheres:
        own = sphere.mass_matrix_diagonal()
        offset = np.asarray(sphere.offset, dtype=float)
        shift = sphere.mass * (offset @ offset - offset**2)
        total += own + np.concatenate([np.zeros(3), shift])
    return total


def single_sphere(material_name: str, radius: float) -> RigidObject:
    return RigidObject(f"{material_name}_sphere", (Sphere.of(material_name, radius),))


def cuboid_of_spheres(material_name: str, size, spheres_per_side: int = 2) -> RigidObject:
    """A solid cuboid approximated as a lattice of touching, electrically isolated spheres.

    The spheres' radius is half the lattice pitch along the shortest side; the mass matrix is that of
    the full solid cuboid, so the dynamics are right even though the eddy-current model is not.
    """
    size = as_positive_array("size", size).reshape(3)
    count = int(spheres_per_side)
    if count < 1:
        raise ValueError(f"spheres_per_side: must be >= 1 (got {spheres_per_side})")
    pitch = size / count
    radius = 0.5 * float(pitch.min())
    centres = [(np.arange(count) + 0.5) * p - 0.5 * s for p, s in zip(pitch, size, strict=True)]
    grid = np.stack(np.meshgrid(*centres, indexing="ij"), axis=-1).reshape(-1, 3)
    mat = material(material_name)
    spheres = tuple(Sphere(radius, mat.conductivity, mat.density, tuple(c)) for c in grid)
    mass = mat.density * float(np.prod(size))
    inertia = (
        mass
        / 12.0
        * np.array(
            [size[1] ** 2 + size[2] ** 2, size[0] ** 2 + size[2] ** 2, size[0] ** 2 + size[1] ** 2]
        )
    )
    return RigidObject(
        f"{material_name}_cuboid", spheres, np.concatenate([np.full(3, mass), inertia])
    )
