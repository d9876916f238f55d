"""The nonspherical objects of §5.7 (Fig. 14) as the simulator's truth: rigid clusters of spheres.

Our truth model (``eddy_drake.physics.world``) knows only spheres: each conductive sphere of a
``RigidObject`` feels Eqs. 1-16 at its own centre, and the wrenches are summed about the body origin.
Every object here is therefore an approximation, built from non-overlapping spheres, with the mass
matrix of the real solid shape about its centre of mass (the body origin) along principal axes (the
body axes).  The controller still models one sphere (r, sigma) and adapts it online, as in the paper.

Why the spheres' conductivity is calibrated (the main approximation, see ``calibration_factor``).
Eq. 1 grows very steeply with a conductor's size: at 15 Hz, 0.16 m from a source, an r = 10 mm copper
sphere feels 1 % of the force of an r = 20 mm one, an r = 5 mm aluminium sphere 1e-5 (the
first-principles model of ``physics_model`` agrees: f ~ sigma^2 r^7 at low frequency).  A lattice of
isolated small spheres standing in for a solid therefore feels 10-1000 times less than the solid,
because the solid's eddy currents close over the whole piece.  So each electrically connected piece
is a lattice of spheres (where the force acts, lever arms, the field gradient over the body) whose
conductivity is scaled by one factor per piece, chosen so that the lattice's wrench at the tank's
centre equals that of a reference sphere of the same material:

* compact solids (cuboid, cylinder, each extrusion): the sphere of equal volume;
* the thin-walled box: the sphere of the box's enclosed volume (radius R) with the conductivity
  reduced by 5 t / R, the low-frequency ratio of the eddy-current loss of a thin spherical shell of
  thickness t to that of the solid sphere (loss ~ sigma t R^4 against sigma R^5 / 5): thin walls
  conduct less than a solid of the same size, but far more than a lump of the same metal;
* the aluminium frame, which conducts all around: the sphere of equal metal volume.  The real frame's
  loop current around its window responds only to the field normal to the frame (forces and tilt
  torques, not yaw); no sphere model has that anisotropy, so our frame turns more easily than the
  paper's;
* the copper scrap: each piece is a sphere of its own size, uncalibrated, and the contacts between
  pieces are insulating (point contacts between scrap pieces have high resistance): a weak object.

``library_object(name, calibrated=False)`` gives the plain lattices (material conductivity, the box's
walls at sigma t / (2 r)) for comparison.  The calibration uses the FEA coefficient set (these objects'
truth until their FEM responses exist: ``truth_model: exact`` refuses them); with ``truth_model: physics`` the magnitudes differ by the model's own ratio (<= 2x here).

Ferromagnetic inserts (the paper's boxes with 12 g and 40 g of iron) exist only in the exact world
(``library_shape``, ``fem``: the FEM response includes the magnetisation force);
``library_object`` gives them the plain box's spheres and the mass matrix of box plus iron, and
the sphere truths refuse them.  Under ``truth_model: exact`` every calibrated object here is its
real shape by FEM; these lattices remain the other truths' models.

``library_shape(name)`` gives the real shapes (``shapes`` specs) of ``LIBRARY_NAMES`` and of the
iron-insert boxes (``IRON_INSERT_NAMES``): the exact world's objects, and the mass matrices of the
iron boxes.  All public functions are pure numpy and validate their arguments (ValueError naming the
argument).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from eddy_drake.common.validation import as_positive_array
from eddy_drake.physics import wrench_model
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ
from eddy_drake.physics.objects import (
    RigidObject,
    Sphere,
    composite_mass_matrix_diagonal,
    cuboid_of_spheres,
    material,
)
from eddy_drake.physics.shapes import (
    IRON_CONDUCTIVITY,
    IRON_DENSITY,
    IRON_MU_R,
    mass_properties,
)
from eddy_drake.physics.sphere_dipole import MU0

#: Objects of Fig. 14 that the sphere-based truth can represent (the iron inserts cannot).
LIBRARY_NAMES = (
    "copper_cuboid",
    "aluminum_cylinder",
    "copper_scrap",
    "aluminum_structure",
    "aluminum_extrusions",
    "aluminum_box",
)

#: ``library_object("copper_cuboid_uncalibrated")`` is the plain lattice (module doc).
UNCALIBRATED_SUFFIX = "_uncalibrated"

#: One sentence per object on how it is approximated (for reports and JSON).
APPROXIMATIONS = {
    "copper_cuboid": "40 x 40 x 20 mm solid copper block: 2 x 2 x 1 lattice of r = 10 mm spheres, "
    "conductivity calibrated to the equal-volume copper sphere (r = 19.7 mm); solid-cuboid "
    "inertia.",
    "aluminum_cylinder": "30 mm x 60 mm solid aluminium cylinder lying along body x: 2 r = 15 mm "
    "spheres on the axis calibrated to the equal-volume sphere (r = 21.6 mm); solid-cylinder "
    "inertia (the axial hole is ignored).",
    "copper_scrap": "seeded random flat pile of 10 copper spheres, r in [4, 10] mm, each touching "
    "another, contacts insulating, no calibration; inertia of the spheres in principal axes.",
    "aluminum_structure": "square aluminium frame, 100 mm centre-line side, 10 x 10 mm bars: 40 "
    "r = 5 mm spheres calibrated to the equal-metal-volume sphere (r = 21.2 mm); the loop current "
    "around the frame is not modelled; inertia of the solid frame.",
    "aluminum_extrusions": "three electrically isolated 60 x 15 x 15 mm aluminium bars 30 mm apart "
    "(centre to centre), each 4 r = 7.5 mm spheres calibrated to the bar's equal-volume sphere "
    "(r = 14.8 mm); inertia of the three solid bars.",
    "aluminum_box": "five-sided (open top) 80 x 80 x 40 mm aluminium box, 1.5 mm walls: 148 "
    "r = 5 mm spheres on a 10 mm grid over the walls, calibrated to the enclosed-volume sphere "
    "(R = 39.4 mm) with sigma x 5 t / R (thin shell); thin-shell inertia about its centre of "
    "mass; floats without the raft; no iron inserts.",
}

# Calibration geometry: the tank's four sources (the default tank layout, (+-0.10, +-0.10, -0.08) m) seen from a
# piece at the workspace centre, and dipole axes spread over the sphere (Fibonacci lattice).
_CALIBRATION_SOURCES = np.array(
    [[0.10, 0.10, -0.08], [-0.10, 0.10, -0.08], [-0.10, -0.10, -0.08], [0.10, -0.10, -0.08]]
)
_CALIBRATION_AXES = 32


@dataclass(frozen=True)
class _Piece:
    """One electrically connected piece: its spheres and the reference sphere it should match."""

    indices: tuple[int, ...]
    reference_radius: float | None  # None: no calibration (the spheres are the piece)
    reference_conductivity: float = 0.0


def _check_divides(name: str, length: float, pitch: float) -> int:
    count = length / pitch
    rounded = int(round(count))
    if rounded < 1 or abs(count - rounded) > 1e-6 * max(1.0, count):
        raise ValueError(f"{name}: must be a whole number of pitches {pitch} (got {length})")
    return rounded


def _grid(count: int, pitch: float) -> np.ndarray:
    """``count`` points at ``pitch`` spacing centred on 0."""
    return (np.arange(count) - 0.5 * (count - 1)) * pitch


def equal_volume_radius(volume: float) -> float:
    """Radius of the sphere of ``volume`` (m^3)."""
    return float((3.0 * float(as_positive_array("volume", volume)) / (4.0 * np.pi)) ** (1.0 / 3.0))


def _fibonacci_axes(count: int) -> np.ndarray:
    k = np.arange(count) + 0.5
    polar = np.arccos(1.0 - 2.0 * k / count)
    azimuth = np.pi * (1.0 + 5.0**0.5) * k
    return np.column_stack(
        [np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)]
    )


def wrench_scale(offsets, radii, conductivities) -> float:
    """The calibration's measure of how strongly a rigid set of spheres is actuated, N^0.5 (N m)^0.5.

    sqrt(F_rms T_rms): the RMS over the four tank sources and 32 dipole axes (m = 1 A m^2, 15 Hz,
    FEA set) of the force norm and of the torque norm about the set's centroid, with the centroid at
    the workspace centre.  Both scale alike with m^2, so the geometric mean weighs force and torque
    equally.
    """
    offsets = np.asarray(offsets, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    conductivities = np.broadcast_to(np.asarray(conductivities, dtype=float), radii.shape)
    lever = offsets - offsets.mean(axis=0)
    axes = _fibonacci_axes(_CALIBRATION_AXES)
    # (sources, axes, spheres, 3)
    rho = lever[None, None, :, :] - _CALIBRATION_SOURCES[:, None, None, :]
    rho = np.broadcast_to(rho, (len(_CALIBRATION_SOURCES), len(axes), len(radii), 3))
    omega = np.broadcast_to(axes[None, :, None, :], rho.shape)
    per_sphere = wrench_model.sphere_wrench(
        rho,
        omega,
        1.0,
        radii,
        conductivities,
        frequency_hz=DEFAULT_FREQUENCY_HZ,
        coefficients="fea",
    )
    force = per_sphere[..., :3].sum(axis=-2)
    torque = per_sphere[..., 3:].sum(axis=-2) + np.cross(lever, per_sphere[..., :3]).sum(axis=-2)
    force_rms = np.sqrt(np.mean(np.sum(force**2, axis=-1)))
    torque_rms = np.sqrt(np.mean(np.sum(torque**2, axis=-1)))
    return float(np.sqrt(force_rms * torque_rms))


@functools.lru_cache(maxsize=64)
def _calibration_factor_cached(offsets, radii, conductivity, reference_radius, reference_sigma):
    offsets = np.array(offsets)
    radii = np.array(radii)
    target = np.log(wrench_scale(np.zeros((1, 3)), [reference_radius], reference_sigma))

    def mismatch(log_factor):
        scale = wrench_scale(offsets, radii, conductivity * np.exp(log_factor))
        return np.log(scale) - target

    # Eq. 1 increases with sigma while X = sigma mu0 f r^2 < ~46 (where it peaks); stay below.
    high = np.log(40.0 / (MU0 * DEFAULT_FREQUENCY_HZ * radii.max() ** 2 * conductivity))
    low = np.log(1e-3)
    if mismatch(high) < 0.0:
        raise ValueError("reference_radius: the lattice cannot match this reference sphere")
    for _ in range(60):
        middle = 0.5 * (low + high)
        if mismatch(middle) < 0.0:
            low = middle
        else:
            high = middle
    return float(np.exp(0.5 * (low + high)))


def calibration_factor(
    offsets, radii, conductivity: float, reference_radius: float, reference_conductivity: float
) -> float:
    """The factor k with ``wrench_scale(offsets, radii, k sigma) = wrench_scale(reference sphere)``.

    Found by bisection on log k (cached): one connected piece's spheres, all of conductivity
    ``conductivity``, matched to one sphere of ``reference_radius`` and ``reference_conductivity``.
    """
    offsets = np.asarray(offsets, dtype=float).reshape(-1, 3)
    radii = as_positive_array("radii", radii).reshape(-1)
    return _calibration_factor_cached(
        tuple(map(tuple, offsets.round(12))),
        tuple(radii.round(12)),
        float(as_positive_array("conductivity", conductivity)),
        float(as_positive_array("reference_radius", reference_radius)),
        float(as_positive_array("reference_conductivity", reference_conductivity)),
    )


def _assemble(
    name, offsets, radii, conductivity, density, diagonal, pieces, calibrated
) -> RigidObject:
    offsets = np.asarray(offsets, dtype=float).reshape(-1, 3)
    radii = np.broadcast_to(np.asarray(radii, dtype=float), (len(offsets),)).copy()
    sigmas = np.full(len(offsets), float(conductivity))
    if calibrated:
        for piece in pieces:
            if piece.reference_radius is None:
                continue
            index = np.array(piece.indices)
            sigmas[index] *= calibration_factor(
                offsets[index],
                radii[index],
                float(conductivity),
                piece.reference_radius,
                piece.reference_conductivity,
            )
    spheres = tuple(
        Sphere(float(r), float(s), float(density), tuple(map(float, p)))
        for r, s, p in zip(radii, sigmas, offsets, strict=True)
    )
    label = name if calibrated else f"{name}_uncalibrated"
    return RigidObject(label, spheres, np.asarray(diagonal, dtype=float))


def cuboid_mass_matrix_diagonal(size, density) -> np.ndarray:
    """Solid cuboid about its centre: m (x3), m/12 (b^2 + c^2, a^2 + c^2, a^2 + b^2)."""
    a, b, c = as_positive_array("size", size).reshape(3)
    mass = float(density) * a * b * c
    inertia = mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    return np.concatenate([np.full(3, mass), inertia])


def copper_cuboid(
    size=(0.04, 0.04, 0.02), pitch: float = 0.02, *, calibrated: bool = True
) -> RigidObject:
    """The solid copper cuboid of Fig. 14(a) (and Figs. 1, 20); dimensions are our choice.

    A lattice of touching spheres of radius pitch / 2 (each side a whole number of pitches; for a
    cube it is ``objects.cuboid_of_spheres``'s lattice), the solid cuboid's mass matrix.
    """
    size = as_positive_array("size", size).reshape(3)
    pitch = float(as_positive_array("pitch", pitch))
    counts = [_check_divides(f"size[{k}]", s, pitch) for k, s in enumerate(size)]
    mat = material("copper")
    if counts[0] == counts[1] == counts[2]:
        offsets = cuboid_of_spheres("copper", size, counts[0]).offsets
    else:
        axes = [_grid(n, pitch) for n in counts]
        offsets = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    piece = _Piece(tuple(range(len(offsets))), equal_volume_radius(np.prod(size)), mat.conductivity)
    return _assemble(
        "copper_cuboid",
        offsets,
        0.5 * pitch,
        mat.conductivity,
        mat.density,
        cuboid_mass_matrix_diagonal(size, mat.density),
        [piece],
        calibrated,
    )


def aluminum_cylinder(
    diameter: float = 0.03, length: float = 0.06, *, calibrated: bool = True
) -> RigidObject:
    """Solid aluminium cylinder along body x (Fig. 14(b)): spheres of its diameter on the axis.

    Mass matrix of the solid cylinder: m = gamma pi R^2 L, I_xx = m R^2 / 2,
    I_yy = I_zz = m (3 R^2 + L^2) / 12.  The paper's small axial hole is ignored.
    """
    diameter = float(as_positive_array("diameter", diameter))
    length = float(as_positive_array("length", length))
    count = _check_divides("length", length, diameter)
    mat = material("aluminum")
    radius = 0.5 * diameter
    offsets = np.column_stack([_grid(count, diameter), np.zeros(count), np.zeros(count)])
    mass = mat.density * np.pi * radius**2 * length
    axial = 0.5 * mass * radius**2
    transverse = mass * (3.0 * radius**2 + length**2) / 12.0
    diagonal = np.array([mass, mass, mass, axial, transverse, transverse])
    piece = _Piece(
        tuple(range(count)), equal_volume_radius(np.pi * radius**2 * length), mat.conductivity
    )
    return _assemble(
        "aluminum_cylinder",
        offsets,
        radius,
        mat.conductivity,
        mat.density,
        diagonal,
        [piece],
        calibrated,
    )


def _principal_frame(masses, offsets, own_inertias) -> np.ndarray:
    """world_R_principal of a cluster about its centre of mass, z axis nearest the input z."""
    tensor = np.zeros((3, 3))
    for m, p, own in zip(masses, offsets, own_inertias, strict=True):
        tensor += own * np.eye(3) + m * ((p @ p) * np.eye(3) - np.outer(p, p))
    _, vectors = np.linalg.eigh(tensor)
    # Keep the pile flat: the principal axis closest to z stays the body z axis.
    z_index = int(np.argmax(np.abs(vectors[2])))
    order = [k for k in range(3) if k != z_index] + [z_index]
    rotation = vectors[:, order]
    if rotation[2, 2] < 0.0:
        rotation[:, 2] *= -1.0
    if np.linalg.det(rotation) < 0.0:
        rotation[:, 0] *= -1.0
    return rotation


def copper_scrap(
    count: int = 10,
    radius_range=(0.004, 0.010),
    seed: int = 0,
    max_elevation_rad: float = np.radians(25.0),
) -> RigidObject:
    """A seeded random flat pile of copper spheres of random sizes, each touching another (Fig. 14(c)).

    Sphere k > 0 is placed touching a randomly chosen earlier sphere, in a random direction at most
    ``max_elevation_rad`` above or below the horizontal (a pile lying in the raft), and is redrawn if
    it would overlap any sphere.  The cluster is then moved to its centre of mass and rotated to its
    principal axes (so the diagonal mass matrix is exact).  The contacts are insulating and the
    pieces are their own spheres (no calibration; module doc).
    """
    if int(count) < 1:
        raise ValueError(f"count: must be >= 1 (got {count})")
    low, high = as_positive_array("radius_range", radius_range).reshape(2)
    if not low <= high:
        raise ValueError(
            f"radius_range: expected (low, high) with low <= high (got {radius_range})"
        )
    rng = np.random.default_rng(seed)
    radii = rng.uniform(low, high, int(count))
    centres = [np.zeros(3)]
    for k in range(1, int(count)):
        for _attempt in range(1000):
            anchor = int(rng.integers(k))
            azimuth = rng.uniform(0.0, 2.0 * np.pi)
            elevation = rng.uniform(-max_elevation_rad, max_elevation_rad)
            direction = np.array(
                [
                    np.cos(elevation) * np.cos(azimuth),
                    np.cos(elevation) * np.sin(azimuth),
                    np.sin(elevation),
                ]
            )
            candidate = centres[anchor] + (radii[anchor] + radii[k]) * direction
            gaps = np.linalg.norm(np.array(centres) - candidate, axis=1) - (radii[:k] + radii[k])
            if np.all(gaps >= -1e-12):
                centres.append(candidate)
                break
        else:  # 1000 failed draws would mean a degenerate radius range
            raise ValueError("radius_range: could not place the spheres without overlap")
    centres = np.array(centres)
    mat = material("copper")
    masses = mat.density * 4.0 / 3.0 * np.pi * radii**3
    centres -= (masses[:, None] * centres).sum(axis=0) / masses.sum()
    rotation = _principal_frame(masses, centres, 0.4 * masses * radii**2)
    centres = centres @ rotation  # principal-frame coordinates: rotation^T p per row
    spheres = tuple(
        Sphere(float(r), mat.conductivity, mat.density, tuple(map(float, p)))
        for r, p in zip(radii, centres, strict=True)
    )
    return RigidObject("copper_scrap", spheres, composite_mass_matrix_diagonal(spheres))


def square_frame_mass_matrix_diagonal(side, bar_width, density) -> np.ndarray:
    """A square frame of bar_width x bar_width bars on a centre-line square of ``side``, in z = 0.

    It is the outer square plate (side + w) minus the inner one (side - w), height w: a square plate
    of side a, height h has m = gamma a^2 h, I_xx = I_yy = m (a^2 + h^2) / 12, I_zz = m a^2 / 6.
    """
    w = float(bar_width)
    diagonal = np.zeros(6)
    for a, sign in ((side + w, 1.0), (side - w, -1.0)):
        mass = density * a * a * w
        lateral = mass * (a * a + w * w) / 12.0
        diagonal += sign * np.array([mass, mass, mass, lateral, lateral, mass * a * a / 6.0])
    return diagonal


def aluminum_structure(
    side: float = 0.10, bar_width: float = 0.01, *, calibrated: bool = True
) -> RigidObject:
    """The aluminium frame of Fig. 14(d) as a square frame of spheres: large and light.

    Spheres of radius bar_width / 2 at pitch bar_width on the centre-line square (corners shared).
    One connected piece, calibrated to the equal-metal-volume sphere (module doc).
    """
    side = float(as_positive_array("side", side))
    w = float(as_positive_array("bar_width", bar_width))
    per_side = _check_divides("side", side, w)
    if per_side < 2:
        raise ValueError(f"side: must be at least 2 bar widths (got {side})")
    coordinates = _grid(per_side + 1, w)
    points = [
        (x, y)
        for x in coordinates
        for y in coordinates
        if np.isclose(abs(x), 0.5 * side) or np.isclose(abs(y), 0.5 * side)
    ]
    offsets = np.column_stack([np.array(points), np.zeros(len(points))])
    mat = material("aluminum")
    metal_volume = ((side + w) ** 2 - (side - w) ** 2) * w
    piece = _Piece(tuple(range(len(offsets))), equal_volume_radius(metal_volume), mat.conductivity)
    return _assemble(
        "aluminum_structure",
        offsets,
        0.5 * w,
        mat.conductivity,
        mat.density,
        square_frame_mass_matrix_diagonal(side, w, mat.density),
        [piece],
        calibrated,
    )


def aluminum_extrusions(
    length: float = 0.06,
    width: float = 0.015,
    spacing: float = 0.03,
    count: int = 3,
    *,
    calibrated: bool = True,
) -> RigidObject:
    """``count`` parallel, separated, electrically isolated aluminium bars along x (Fig. 14(e)).

    Bars of length x width x width at y = (k - (count - 1) / 2) spacing; each a row of spheres of
    radius width / 2, calibrated as its own piece.  Mass matrix: the solid bars, parallel axes.
    """
    length = float(as_positive_array("length", length))
    width = float(as_positive_array("width", width))
    spacing = float(as_positive_array("spacing", spacing))
    if int(count) < 1:
        raise ValueError(f"count: must be >= 1 (got {count})")
    if spacing <= width:
        raise ValueError(
            f"spacing: must exceed width {width} so the bars are separated (got {spacing})"
        )
    per_bar = _check_divides("length", length, width)
    mat = material("aluminum")
    bar_y = _grid(int(count), spacing)
    offsets = np.array([(x, y, 0.0) for y in bar_y for x in _grid(per_bar, width)])
    reference = equal_volume_radius(length * width * width)
    pieces = [
        _Piece(tuple(range(k * per_bar, (k + 1) * per_bar)), reference, mat.conductivity)
        for k in range(int(count))
    ]
    bar = cuboid_mass_matrix_diagonal((length, width, width), mat.density)
    shift = bar[0] * np.sum(bar_y**2)
    diagonal = int(count) * bar + np.array([0.0, 0.0, 0.0, shift, 0.0, shift])
    return _assemble(
        "aluminum_extrusions",
        offsets,
        0.5 * width,
        mat.conductivity,
        mat.density,
        diagonal,
        pieces,
        calibrated,
    )


def open_box_shell(size, wall_thickness, density):
    """Mass matrix diagonal and centre-of-mass height of a five-sided (open-top) thin-walled box.

    Plates as thin cuboids (edge overlaps of order t^2 ignored): the bottom a x b x t at z = -h/2,
    walls t x b x h at x = +-a/2 and a x t x h at y = +-b/2, z measured from the box's mid-height.

    Returns:
        (diagonal (6,) about the centre of mass, z of the centre of mass).
    """
    a, b, h = as_positive_array("size", size).reshape(3)
    t = float(as_positive_array("wall_thickness", wall_thickness))
    plates = [  # (dimensions, centre)
        ((a, b, t), (0.0, 0.0, -0.5 * h)),
        ((t, b, h), (0.5 * a, 0.0, 0.0)),
        ((t, b, h), (-0.5 * a, 0.0, 0.0)),
        ((a, t, h), (0.0, 0.5 * b, 0.0)),
        ((a, t, h), (0.0, -0.5 * b, 0.0)),
    ]
    masses = np.array([density * np.prod(dims) for dims, _ in plates])
    centres = np.array([c for _, c in plates])
    com = (masses[:, None] * centres).sum(axis=0) / masses.sum()
    inertia = np.zeros(3)
    for (dims, _), m, c in zip(plates, masses, centres, strict=True):
        own = cuboid_mass_matrix_diagonal(dims, density)[3:]
        d = c - com
        inertia += own + m * (d @ d - d**2)
    return np.concatenate([np.full(3, masses.sum()), inertia]), float(com[2])


def aluminum_box(
    size=(0.08, 0.08, 0.04),
    wall_thickness: float = 0.0015,
    pitch: float = 0.01,
    *,
    calibrated: bool = True,
) -> RigidObject:
    """The five-sided thin-walled aluminium box of Fig. 14(f-h), without the iron inserts.

    Spheres of radius pitch / 2 on a pitch grid filling the outer size: the bottom layer and the
    perimeter of every higher layer.  Calibrated to the sphere of the enclosed volume with the
    thin-shell conductivity sigma 5 t / R (module doc); uncalibrated, the walls' spheres have
    sigma t / pitch (the metal's share of a sphere's diameter).  Inertia: the thin shell about its
    centre of mass, which is the body origin (the spheres are shifted by the same amount).
    """
    size = as_positive_array("size", size).reshape(3)
    pitch = float(as_positive_array("pitch", pitch))
    t = float(as_positive_array("wall_thickness", wall_thickness))
    if t > pitch:
        raise ValueError(f"wall_thickness: must be <= pitch {pitch} (got {wall_thickness})")
    counts = [_check_divides(f"size[{k}]", s, pitch) for k, s in enumerate(size)]
    xs, ys, zs = (_grid(n, pitch) for n in counts)
    points = []
    for iz, z in enumerate(zs):
        for x in xs:
            for y in ys:
                on_wall = np.isclose(abs(x), xs[-1]) or np.isclose(abs(y), ys[-1])
                if iz == 0 or on_wall:
                    points.append((x, y, z))
    mat = material("aluminum")
    diagonal, com_z = open_box_shell(size, t, mat.density)
    offsets = np.array(points) - np.array([0.0, 0.0, com_z])
    enclosed_radius = equal_volume_radius(np.prod(size))
    piece = _Piece(
        tuple(range(len(offsets))),
        enclosed_radius,
        mat.conductivity * 5.0 * t / enclosed_radius,
    )
    return _assemble(
        "aluminum_box",
        offsets,
        0.5 * pitch,
        mat.conductivity * t / pitch,
        mat.density,
        diagonal,
        [piece],
        calibrated,
    )


# The library's real shapes (the exact world's, and the iron boxes' mass matrices).

#: The name suffix of an iron box whose insert conducts (soft iron's ``shapes.IRON_CONDUCTIVITY``).
CONDUCTING_IRON_SUFFIX = "_conducting"

#: Objects with an iron insert on the floor of the aluminium box (Fig. 14(g, h)): insert mass, kg.
#: The plain names keep the non-conducting insert (mu_r only) their results were computed with;
#: a ``CONDUCTING_IRON_SUFFIX`` name is the same box with soft iron's conductivity.
IRON_INSERT_NAMES = {
    "aluminum_box_iron_12g": 0.012,
    "aluminum_box_iron_40g": 0.040,
    "aluminum_box_iron_12g" + CONDUCTING_IRON_SUFFIX: 0.012,
    "aluminum_box_iron_40g" + CONDUCTING_IRON_SUFFIX: 0.040,
}


#: The scrap's spheres are shrunk by this factor so neighbours do not touch: the contacts between
#: scrap pieces are insulating (object_library's choice) and a point contact cannot be meshed.
SCRAP_GAP_FACTOR = 0.92


def _open_box_com_z(size, t) -> float:
    spec = {"kind": "open_box", "size": list(size), "wall_thickness": t}
    return float(mass_properties(spec, 1.0)["com"][2])


def _iron_box(insert_mass: float, conductivity: float) -> dict:
    """The library box with a square iron slab of ``insert_mass`` and ``conductivity`` (0: it only
    magnetises) on its floor, origin at the com."""
    size, t = [0.08, 0.08, 0.04], 0.0015
    slab_height = 0.006
    side = float(np.sqrt(insert_mass / (IRON_DENSITY * slab_height)))
    floor_top = -0.5 * size[2] + t
    box = {"kind": "open_box", "size": size, "wall_thickness": t}
    insert = {
        "shape": {"kind": "box", "size": [side, side, slab_height]},
        "offset": [0.0, 0.0, floor_top + 0.5 * slab_height],
        "mu_r": IRON_MU_R,
        "conductivity": float(conductivity),
        "density": IRON_DENSITY,
    }
    raw = {"kind": "union", "parts": [{"shape": box}], "inserts": [insert]}
    com = mass_properties(raw, material("aluminum").density)["com"]
    insert["offset"] = list(np.array(insert["offset"]) - com)
    return {"kind": "union", "parts": [{"shape": box, "offset": list(-com)}], "inserts": [insert]}


def library_material(name: str) -> str:
    """The conductor's material name of a library object."""
    key = str(name).replace("aluminium", "aluminum")
    return "copper" if key.startswith("copper") else "aluminum"


def library_shape_names() -> tuple[str, ...]:
    """Every name ``library_shape`` accepts."""
    return tuple(LIBRARY_NAMES) + tuple(IRON_INSERT_NAMES)


def library_shape(name: str) -> dict:
    """The real shape of library object ``name``, body origin at its centre of mass.

    Dimensions are object_library's (its defaults); the cylinder's small axial hole is ignored.
    """
    key = str(name).replace("aluminium", "aluminum")
    if key.endswith(UNCALIBRATED_SUFFIX):
        key = key[: -len(UNCALIBRATED_SUFFIX)]
    if key not in library_shape_names():
        raise ValueError(f"name: must be one of {list(library_shape_names())} (got {name!r})")
    if key == "copper_cuboid":
        return {"kind": "box", "size": [0.04, 0.04, 0.02]}
    if key == "aluminum_cylinder":
        return {"kind": "cylinder", "radius": 0.015, "length": 0.06, "axis": "x"}
    if key == "copper_scrap":
        scrap = copper_scrap()
        return {
            "kind": "union",
            "parts": [
                {
                    "shape": {"kind": "sphere", "radius": SCRAP_GAP_FACTOR * s.radius},
                    "offset": [float(v) for v in s.offset],
                }
                for s in scrap.spheres
            ],
        }
    if key == "aluminum_structure":
        return {"kind": "square_frame", "side": 0.10, "bar_width": 0.01}
    if key == "aluminum_extrusions":
        bar = {"kind": "box", "size": [0.06, 0.015, 0.015]}
        return {
            "kind": "union",
            "parts": [{"shape": bar, "offset": [0.0, y, 0.0]} for y in (-0.03, 0.0, 0.03)],
        }
    if key == "aluminum_box":
        size, t = [0.08, 0.08, 0.04], 0.0015
        return {
            "kind": "union",
            "parts": [
                {
                    "shape": {"kind": "open_box", "size": size, "wall_thickness": t},
                    "offset": [0.0, 0.0, -_open_box_com_z(size, t)],
                }
            ],
        }
    conducts = key.endswith(CONDUCTING_IRON_SUFFIX)
    return _iron_box(IRON_INSERT_NAMES[key], IRON_CONDUCTIVITY if conducts else 0.0)


def library_mass_matrix_diagonal(name: str) -> np.ndarray:
    """[m, m, m, Ixx, Iyy, Izz] of the library shape about its centre of mass (body axes).

    The body axes are principal for every library shape except the scrap, whose principal frame
    object_library chose (its off-diagonal terms are then those of the shrunk spheres, small).
    """
    props = mass_properties(library_shape(name), material(library_material(name)).density)
    return np.concatenate([np.full(3, props["mass"]), np.diag(props["inertia"])])


def library_object(name: str, *, calibrated: bool = True) -> RigidObject:
    """The library object ``name`` (one of ``LIBRARY_NAMES``) with its default dimensions.

    ``calibrated=False``, or the name with the suffix ``"_uncalibrated"``: the plain lattices of
    isolated spheres (module doc); the scrap is the same either way.
    """
    key = str(name).replace("aluminium", "aluminum")
    if key in IRON_INSERT_NAMES:
        # Only the exact (FEM) world models the iron; the body here carries its mass matrix.
        box = aluminum_box(calibrated=calibrated)
        return RigidObject(key, box.spheres, library_mass_matrix_diagonal(key))
    if key.endswith(UNCALIBRATED_SUFFIX):
        key, calibrated = key[: -len(UNCALIBRATED_SUFFIX)], False
    if key not in LIBRARY_NAMES:
        raise ValueError(
            f"name: must be one of {sorted(LIBRARY_NAMES)}, optionally with the suffix "
            f"{UNCALIBRATED_SUFFIX!r} (got {name!r})"
        )
    if key == "copper_scrap":
        return copper_scrap()
    builders = {
        "copper_cuboid": copper_cuboid,
        "aluminum_cylinder": aluminum_cylinder,
        "aluminum_structure": aluminum_structure,
        "aluminum_extrusions": aluminum_extrusions,
        "aluminum_box": aluminum_box,
    }
    return builders[key](calibrated=calibrated)


def sphere_gaps(rigid_object: RigidObject) -> np.ndarray:
    """Surface-to-surface gaps of every pair of spheres, m (negative: overlap), shape (pairs,)."""
    offsets = rigid_object.offsets
    radii = np.array([s.radius for s in rigid_object.spheres])
    i, j = np.triu_indices(len(radii), k=1)
    return np.linalg.norm(offsets[i] - offsets[j], axis=1) - radii[i] - radii[j]
