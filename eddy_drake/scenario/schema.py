"""The typed scenario: one dataclass per block, read by ``pydrake.common.yaml.yaml_load_typed``.

One ``Scenario`` dataclass holds a block per concern (object, sources, the optional servicer, tank,
sensing, controller, estimator, trajectory, simulation) plus Drake's own ``SimulatorConfig`` and
``lcm_buses`` (the ``DrakeLcmParams`` per bus that ``pydrake.systems.lcm.ApplyLcmBusConfig``
takes), as in Drake's ``examples/hardware_sim/hardware_sim.py``.  The blocks carry the paper's
choices: the controller's policy (Eq. 17 or 18) and Table 1 coefficient set, the estimator's
losses and prior (Eqs. 20-25), the tank's drag (Eq. 24), the tasks of §5.2.

Where a block has alternatives, the alternatives are types (``typing.Union`` of dataclasses), chosen
in YAML with Drake's type tags, each option's fields and range checks in its own dataclass:

* ``object.shape``: ``!Sphere``, ``!Box``, ``!Cylinder``, ``!OpenBox``, ``!SquareFrame``,
  ``!Mesh`` (an STL, OBJ or STEP file), ``!Assembly`` (parts at offsets), ``!Library`` (a §5.7 object by name);
* ``sources.layout``: ``!TankCorners``, ``!Equidistant``, ``!CustomPositions``;
* ``sensing.sensor``: ``!NoisyPose``, ``!ArucoCamera`` (intrinsics, image size, distortion, marker);
* ``trajectory``: ``!Square``, ``!BlockU``, ``!Regulate``.

In every Union the first type is the default, so a file written by ``loading.dump_scenario`` or
``yaml_dump_typed`` (which omits the first type's tag) reads back the same.  Each dataclass's
``check`` tests its ranges with messages that name the field (``checks.validate`` runs them all).
Every default below is a choice where the paper is silent; the shipped YAML files repeat them with
comments.
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.lcm import DrakeLcmParams
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from eddy_drake.common.options import (
    Actuation,
    ControllerCoefficients,
    ControllerModel,
    EstimatorModel,
    EstimatorSeed,
    IdentificationMethod,
    ObjectModel,
    OrientationMode,
    Policy,
    StationKeepingAllocation,
    StationKeepingMode,
    SuperpositionModel,
    TrackerMethod,
    TruthModel,
    choices,
)
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ, DEFAULT_MAX_DIPOLE
from eddy_drake.physics.object_library import (
    IRON_INSERT_NAMES,
    LIBRARY_NAMES,
    UNCALIBRATED_SUFFIX,
    library_material,
    library_shape,
)
from eddy_drake.physics.objects import MATERIALS, material
from eddy_drake.physics.world import exact_unavailable_reason, fem_only_reason
from eddy_drake.scenario.tagged_yaml import dump_tagged


class ScenarioError(ValueError):
    """A scenario that cannot be loaded or is out of range; the message names the field."""


# The closed option fields are str (yaml_load_typed reads no Literal), checked against the sets
# of eddy_drake.common.options.
def _one_of(where: str, value, allowed) -> None:
    if value not in allowed:
        raise ScenarioError(f"{where}: must be one of {sorted(allowed)} (got {value!r})")


def _positive(where: str, value) -> None:
    if not value > 0:
        raise ScenarioError(f"{where}: must be > 0 (got {value!r})")


def _in_range(where: str, value, low, high) -> None:
    if not (low <= value <= high):
        raise ScenarioError(f"{where}: must be in [{low}, {high}] (got {value!r})")


#: Seeds: Drake's RandomGenerator takes a seed modulo 2^32 (2^32 draws what 0 draws).
SEED_RANGE = (0, 2**32 - 1)
#: Integer fields with a range the loader states when it refuses a value (``loading._normalise``).
INTEGER_RANGES = {"simulation.seed": SEED_RANGE}


def check_seed(where: str, value) -> None:
    low, high = SEED_RANGE
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ScenarioError(f"{where}: must be an integer in [{low}, {high}] (got {value!r})")


def _vector3(where: str, value) -> None:
    if len(value) != 3:
        raise ScenarioError(f"{where}: expected 3 numbers (got {value!r})")


_MATERIAL_NAMES = set(MATERIALS) | {"aluminium"}


# ---------------------------------------------------------------------------------------------
# object: the manipulated object (the simulator's truth)
#
# Each shape converts to the plain dict of ``eddy_drake.physics.shapes`` (``to_shape_spec``), whose
# ``normalize_shape`` checks the geometry; the dataclasses check the materials.


def _check_geometry(where: str, spec: dict) -> None:
    from eddy_drake.physics import shapes

    try:
        shapes.normalize_shape(spec, where)
    except ValueError as error:
        raise ScenarioError(str(error)) from None


@dataclass
class Sphere:
    """A sphere of ``radius`` m: solid, or hollow (a shell) with ``inner_radius`` > 0 m."""

    radius: float = 0.02
    material: str = "copper"
    inner_radius: float = 0.0

    def check(self, where: str) -> None:
        _in_range(f"{where}.radius", self.radius, 1e-4, 0.5)
        _one_of(f"{where}.material", self.material, _MATERIAL_NAMES)
        if not 0.0 <= self.inner_radius < self.radius:
            raise ScenarioError(
                f"{where}.inner_radius: must be in [0, radius {self.radius}) "
                f"(got {self.inner_radius!r})"
            )

    def to_shape_spec(self) -> dict:
        spec = {"kind": "sphere", "radius": float(self.radius)}
        if self.inner_radius > 0.0:
            spec["inner_radius"] = float(self.inner_radius)
        return spec


@dataclass
class Box:
    """A solid cuboid, side lengths ``size`` (m) along the body axes.

    The sphere-based truth models see it as a lattice of ``spheres_per_side``^3 isolated spheres.
    """

    size: list[float] = field(default_factory=lambda: [0.03, 0.03, 0.03])
    material: str = "copper"
    spheres_per_side: int = 2

    def check(self, where: str) -> None:
        _vector3(f"{where}.size", self.size)
        for k, length in enumerate(self.size):
            _positive(f"{where}.size[{k}]", length)
        _one_of(f"{where}.material", self.material, _MATERIAL_NAMES)
        _in_range(f"{where}.spheres_per_side", self.spheres_per_side, 1, 6)

    def to_shape_spec(self) -> dict:
        return {"kind": "box", "size": [float(s) for s in self.size]}


@dataclass
class Cylinder:
    """A solid cylinder of ``radius`` and ``length`` (m) along body ``axis`` (x, y or z)."""

    radius: float = 0.015
    length: float = 0.06
    axis: str = "z"
    material: str = "aluminum"

    def check(self, where: str) -> None:
        _one_of(f"{where}.axis", self.axis, {"x", "y", "z"})
        _check_geometry(where, self.to_shape_spec())
        _one_of(f"{where}.material", self.material, _MATERIAL_NAMES)

    def to_shape_spec(self) -> dict:
        return {
            "kind": "cylinder",
            "radius": float(self.radius),
            "length": float(self.length),
            "axis": self.axis,
        }


@dataclass
class OpenBox:
    """Five plates of ``wall_thickness`` filling the outer box ``size`` (m), open at +z."""

    size: list[float] = field(default_factory=lambda: [0.08, 0.08, 0.04])
    wall_thickness: float = 0.0015
    material: str = "aluminum"

    def check(self, where: str) -> None:
        _vector3(f"{where}.size", self.size)
        _check_geometry(where, self.to_shape_spec())
        _one_of(f"{where}.material", self.material, _MATERIAL_NAMES)

    def to_shape_spec(self) -> dict:
        return {
            "kind": "open_box",
            "size": [float(s) for s in self.size],
            "wall_thickness": float(self.wall_thickness),
        }


@dataclass
class SquareFrame:
    """Four bars ``bar_width`` x ``bar_height`` on the centre-line square of ``side`` in the body
    x-y plane: one closed conducting loop (m; ``bar_height`` None: ``bar_width``)."""

    side: float = 0.10
    bar_width: float = 0.01
    bar_height: float | None = None
    material: str = "aluminum"

    def check(self, where: str) -> None:
        _check_geometry(where, self.to_shape_spec())
        _one_of(f"{where}.material", self.material, _MATERIAL_NAMES)

    def to_shape_spec(self) -> dict:
        spec = {
            "kind": "square_frame",
            "side": float(self.side),
            "bar_width": float(self.bar_width),
        }
        if self.bar_height is not None:
            spec["bar_height"] = float(self.bar_height)
        return spec


@dataclass
class Mesh:
    """The closed solid of an STL, OBJ or STEP ``file`` (``eddy_drake.physics.mesh_files``), its
    coordinates times ``scale`` (a file in millimetres: 0.001), the body origin at its centre of
    mass.  A relative ``file`` is relative to the scenario file (to the working directory in a
    ``--scenario-text``)."""

    file: str = ""
    scale: float = 1.0
    material: str = "copper"

    def check(self, where: str) -> None:
        _positive(f"{where}.scale", self.scale)
        _one_of(f"{where}.material", self.material, _MATERIAL_NAMES)
        _check_geometry(where, self.to_shape_spec())

    def to_shape_spec(self) -> dict:
        return {"kind": "mesh", "file": self.file, "scale": float(self.scale)}


#: The shapes an ``Assembly`` part (or an insert) may be.
Solid = Sphere | Box | Cylinder | OpenBox | SquareFrame | Mesh


def _placement(where: str, offset, rpy_deg) -> None:
    _vector3(f"{where}.offset", offset)
    _vector3(f"{where}.rpy_deg", rpy_deg)


@dataclass
class Part:
    """One conductor of an ``Assembly``: ``shape`` rotated by ``rpy_deg`` (roll-pitch-yaw, deg,
    as Drake's RollPitchYaw) then centred at ``offset`` (body frame, m)."""

    shape: Solid = field(default_factory=Sphere)
    offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def check(self, where: str) -> None:
        self.shape.check(f"{where}.shape")
        _placement(where, self.offset, self.rpy_deg)

    def to_shape_spec(self) -> dict:
        return {
            "shape": self.shape.to_shape_spec(),
            "offset": [float(v) for v in self.offset],
            "rpy_deg": [float(v) for v in self.rpy_deg],
        }


def _parts_overlap(a: Part, b: Part) -> bool:
    """Whether two parts share volume (touching is not overlapping): exact for spheres and
    unrotated boxes, sampled for any other pair (``_sampled_overlap``)."""
    tolerance = 1e-9  # m: parts placed to touch exactly stay apart despite rounding
    gap = [abs(float(x) - float(y)) for x, y in zip(a.offset, b.offset, strict=True)]

    def simple(part):
        return isinstance(part.shape, Sphere) or (
            isinstance(part.shape, Box) and not any(part.rpy_deg)
        )

    if not (simple(a) and simple(b)):
        return _sampled_overlap(a, b)
    spheres = [p.shape for p in (a, b) if isinstance(p.shape, Sphere)]
    boxes = [p.shape for p in (a, b) if isinstance(p.shape, Box)]
    if len(spheres) == 2:
        return sum(g * g for g in gap) ** 0.5 < spheres[0].radius + spheres[1].radius - tolerance
    if len(spheres) == 1:  # the distance from the sphere's centre to the box
        outside = [max(g - size / 2.0, 0.0) for g, size in zip(gap, boxes[0].size, strict=True)]
        return sum(o * o for o in outside) ** 0.5 < spheres[0].radius - tolerance
    return all(
        g < (size_a + size_b) / 2.0 - tolerance
        for g, size_a, size_b in zip(gap, boxes[0].size, boxes[1].size, strict=True)
    )


#: Random points in a part's bounding cube for ``_sampled_overlap``: a shared volume of more than
#: ~1e-3 of the cube is found (a touching face, of zero volume, never is).
_OVERLAP_SAMPLES = 20000


def _sampled_overlap(a: Part, b: Part) -> bool:
    """Whether any of ``_OVERLAP_SAMPLES`` seeded points inside part ``a`` lies inside ``b``."""
    from eddy_drake.physics import shapes

    spec_a = {"kind": "union", "parts": [a.to_shape_spec()]}
    spec_b = {"kind": "union", "parts": [b.to_shape_spec()]}
    centre = np.asarray(a.offset, dtype=float)
    reach = shapes.bounding_radius(
        {"kind": "union", "parts": [{**a.to_shape_spec(), "offset": [0.0, 0.0, 0.0]}]}
    )
    points = centre + reach * np.random.default_rng(0).uniform(-1.0, 1.0, (_OVERLAP_SAMPLES, 3))
    inside_a = points[shapes.contains(spec_a, points)]
    return bool(np.any(shapes.contains(spec_b, inside_a)))


@dataclass
class Assembly:
    """Conductors rigidly joined: parts that touch conduct into each other.  Parts may not overlap
    (the sphere-based truth models add up the parts' responses and masses: a shared volume would
    count twice)."""

    parts: list[Part] = field(default_factory=list)

    def check(self, where: str) -> None:
        if not self.parts:
            raise ScenarioError(f"{where}.parts: an assembly needs at least one part")
        for k, part in enumerate(self.parts):
            part.check(f"{where}.parts[{k}]")
        for k, part in enumerate(self.parts):
            for j in range(k):
                if _parts_overlap(self.parts[j], part):
                    raise ScenarioError(
                        f"{where}.parts[{k}]: overlaps parts[{j}] (offsets {part.offset} and "
                        f"{self.parts[j].offset}); parts may touch, not share volume"
                    )

    def to_shape_spec(self) -> dict:
        """The union of the parts; when they are of several materials each part's shape carries
        its material's ``conductivity`` (the FEM meshes one region per sigma; touching regions
        conduct into each other).  One material: no per-part key, the object's conductivity."""
        parts = [part.to_shape_spec() for part in self.parts]
        if len({_material_key(part.shape.material) for part in self.parts}) > 1:
            for spec, part in zip(parts, self.parts, strict=True):
                spec["shape"]["conductivity"] = material(part.shape.material).conductivity
        return {"kind": "union", "parts": parts}


@dataclass
class Library:
    """One of the §5.7 objects of ``eddy_drake.physics.object_library`` by name (optionally with the
    suffix ``_uncalibrated``: the plain sphere lattice)."""

    name: str = "aluminum_extrusions"

    def check(self, where: str) -> None:
        library = set(LIBRARY_NAMES) | {n + UNCALIBRATED_SUFFIX for n in LIBRARY_NAMES}
        library |= set(IRON_INSERT_NAMES)
        _one_of(f"{where}.name", self.name.replace("aluminium", "aluminum"), library)

    def to_shape_spec(self) -> dict:
        """The object's real shape (``object_library.library_shape``), not the truth model's lattice."""
        return library_shape(self.name)


ObjectShape = Sphere | Box | Cylinder | OpenBox | SquareFrame | Mesh | Assembly | Library


@dataclass
class FerromagneticInsert:
    """An iron piece in the object (the paper's boxes with iron): ``shape`` (its material
    unused) placed like an ``Assembly`` part, relative permeability ``mu_r``, non-conducting."""

    shape: Solid = field(default_factory=lambda: Sphere(radius=0.005))
    offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    mu_r: float = 200.0  # unsaturated soft iron at low field (eddy_drake.physics.shapes.IRON_MU_R)
    density: float = 7870.0  # kg/m^3

    def check(self, where: str) -> None:
        self.shape.check(f"{where}.shape")
        _placement(where, self.offset, self.rpy_deg)
        _in_range(f"{where}.mu_r", self.mu_r, 1.0, 1e6)
        _positive(f"{where}.density", self.density)

    def to_shape_spec(self) -> dict:
        return {
            "shape": self.shape.to_shape_spec(),
            "offset": [float(v) for v in self.offset],
            "rpy_deg": [float(v) for v in self.rpy_deg],
            "mu_r": float(self.mu_r),
            "density": float(self.density),
        }


@dataclass
class ObjectConfig:
    """The manipulated object (the simulator's truth)."""

    shape: ObjectShape = field(default_factory=Sphere)
    in_raft: bool = True  # tank only: the raft's mass (§5.1) is added to the body
    # tank only: the raft's mass matrix over §5.1's diag(0.15, 0.15, 0.15 kg, 3.7e-4, 3.7e-4,
    # 6.7e-4 kg m^2); the world's body and the inverse-dynamics controller's and the estimator's
    # known raft both scale (the wrench policy's nominal_mass does not).
    raft_mass_scale: float = 1.0
    # exact (multipole solution of each sphere) | physics (its dipole order) | fea | experiment
    # (Table 1): what the simulated world obeys; library objects need one of the last three.
    truth_model: str = "exact"
    inserts: list[FerromagneticInsert] = field(default_factory=list)
    # exact world only: the body's spin enters each sphere's response (each azimuthal component
    # of the field about the spin axis answers at w + m Omega, ``exact``); false: the response of
    # a sphere at rest (the quasistatic model, for comparison).  FEM conductors are not
    # rotationally symmetric: their spin response is not modelled (always at rest).
    motion_induced: bool = True

    def check(self, where: str) -> None:
        self.shape.check(f"{where}.shape")
        _one_of(f"{where}.truth_model", self.truth_model, choices(TruthModel))
        _in_range(f"{where}.raft_mass_scale", self.raft_mass_scale, 0.01, 100.0)
        if self.truth_model != "exact" and _has_hollow_sphere(self.shape):
            raise ScenarioError(
                f"{where}.truth_model: a hollow !Sphere (inner_radius > 0) is simulated by "
                f"truth_model: exact only (got {self.truth_model!r})"
            )
        if isinstance(self.shape, Library):
            reason = fem_only_reason(self.shape.name, self.truth_model)
            if reason is None and self.truth_model == "exact":
                reason = exact_unavailable_reason(self.shape.name)
            if reason is not None:
                raise ScenarioError(f"{where}.truth_model: {reason}")
        for k, insert in enumerate(self.inserts):
            insert.check(f"{where}.inserts[{k}]")
        if self.inserts:
            _check_geometry(f"{where}.shape", self.to_shape_spec())
            # The world models iron only in the library's iron-insert boxes (shipped FEM
            # responses); a new object's response is not computed on the fly.
            raise ScenarioError(
                f"{where}.inserts: no truth model simulates a new iron insert yet; the library's "
                f"{sorted(IRON_INSERT_NAMES)} have theirs (truth_model: exact)"
            )
        if self.truth_model != "exact" and not _sphere_representable(self.shape):
            raise ScenarioError(
                f"{where}.truth_model: {self.truth_model!r} (a sphere-based truth model) cannot "
                f"represent a !{type(self.shape).__name__}: it simulates !Sphere, !Box, !Library "
                "and assemblies of unrotated spheres and boxes; use truth_model: exact (the "
                "object's FEM response)"
            )

    def to_shape_spec(self) -> dict:
        """The object's geometry as ``eddy_drake.physics.shapes``' dict (``kind`` + dimensions, inserts)."""
        spec = self.shape.to_shape_spec()
        if self.inserts:
            spec["inserts"] = [insert.to_shape_spec() for insert in self.inserts]
        return spec

    def conductor_material(self) -> str:
        """The conductor's material: an assembly's first part's (the others' conductivities,
        when they differ, are in ``to_shape_spec``); its conductivity is the FEM's default."""
        if isinstance(self.shape, Library):
            return library_material(self.shape.name)
        if isinstance(self.shape, Assembly):
            return _material_key(self.shape.parts[0].shape.material)
        return _material_key(self.shape.material)

    def mass_properties(self) -> dict:
        """``shapes.mass_properties`` of the object's geometry (``to_shape_spec``): mass (kg),
        ``com`` (3,) and ``inertia`` (3, 3) about it, body axes, each part of its own material's
        density and each insert of its own."""
        from eddy_drake.physics import shapes

        spec = self.to_shape_spec()
        if isinstance(self.shape, Library):
            return shapes.mass_properties(spec, material(library_material(self.shape.name)).density)
        if isinstance(self.shape, Assembly):
            pieces = [
                shapes.mass_properties(
                    {"kind": "union", "parts": [placed]}, material(part.shape.material).density
                )
                for placed, part in zip(spec["parts"], self.shape.parts, strict=True)
            ]
        else:
            conductor = {k: v for k, v in spec.items() if k != "inserts"}
            pieces = [shapes.mass_properties(conductor, material(self.shape.material).density)]
        for insert in spec.get("inserts", []):
            placed = {k: insert[k] for k in ("shape", "offset", "rpy_deg")}
            pieces.append(
                shapes.mass_properties({"kind": "union", "parts": [placed]}, insert["density"])
            )
        return combined_mass_properties(pieces)


def combined_mass_properties(pieces) -> dict:
    """Mass, centre of mass and inertia about it of rigidly joined pieces (each a
    ``shapes.mass_properties`` dict): masses add, the inertias by the parallel-axis theorem."""
    mass = sum(piece["mass"] for piece in pieces)
    com = sum(piece["mass"] * np.asarray(piece["com"]) for piece in pieces) / mass
    inertia = np.zeros((3, 3))
    for piece in pieces:
        d = np.asarray(piece["com"]) - com
        inertia += piece["inertia"] + piece["mass"] * ((d @ d) * np.eye(3) - np.outer(d, d))
    return {"mass": float(mass), "com": com, "inertia": 0.5 * (inertia + inertia.T)}


def solved_by_fem(shape) -> bool:
    """Whether the ``exact`` world solves ``shape`` by its FEM response (a connected conductor,
    ``eddy_drake.physics.fem``) rather than each sphere's multipole solution: every shape but a
    sphere and an assembly of spheres only (isolated spheres, each exact).  Library objects have
    their own rule (``physics.world.library_conductor``)."""
    if isinstance(shape, Assembly):
        return not all(isinstance(part.shape, Sphere) for part in shape.parts)
    return isinstance(shape, (Box, Cylinder, OpenBox, SquareFrame, Mesh))


def _material_key(name: str) -> str:
    return name.replace("aluminium", "aluminum")


def _has_hollow_sphere(shape) -> bool:
    if isinstance(shape, Assembly):
        return any(_has_hollow_sphere(part.shape) for part in shape.parts)
    return isinstance(shape, Sphere) and shape.inner_radius > 0.0


def _sphere_representable(shape) -> bool:
    if isinstance(shape, Assembly):
        return all(
            isinstance(part.shape, Sphere)
            or (isinstance(part.shape, Box) and not any(part.rpy_deg))
            for part in shape.parts
        )
    return isinstance(shape, (Sphere, Box, Library))


# ---------------------------------------------------------------------------------------------
# sources


@dataclass
class TankCorners:
    """Four sources at (+-half_spacing, +-half_spacing, depth): under the water tank."""

    half_spacing: float = 0.10
    depth: float = -0.08  # m below the water surface z = 0

    def check(self, where: str) -> None:
        _positive(f"{where}.half_spacing", self.half_spacing)


@dataclass
class Equidistant:
    """``count`` (2..6) sources ``distance`` m from the workspace centre, maximally separated."""

    count: int = 4
    distance: float = 0.10

    def check(self, where: str) -> None:
        _in_range(f"{where}.count", self.count, 2, 6)
        _positive(f"{where}.distance", self.distance)


@dataclass
class CustomPositions:
    """Sources at the given world positions [x, y, z] (m)."""

    positions: list[list[float]] = field(default_factory=lambda: [[0.1, 0.0, 0.0]])

    def check(self, where: str) -> None:
        if not self.positions:
            raise ScenarioError(f"{where}.positions: needs a list of [x, y, z]")
        for k, position in enumerate(self.positions):
            _vector3(f"{where}.positions[{k}]", position)


SourceLayoutConfig = TankCorners | Equidistant | CustomPositions


@dataclass
class SourcesConfig:
    layout: SourceLayoutConfig = field(default_factory=TankCorners)
    max_dipole: float = DEFAULT_MAX_DIPOLE  # A m^2, the paper's m_max
    frequency_hz: float = DEFAULT_FREQUENCY_HZ  # the paper's fixed rotation frequency
    watchdog_timeout_s: float = 0.5  # driver zeroes the dipole without a fresh valid command
    failed: list[int] = field(default_factory=list)  # faults: these sources produce no field
    controller_knows_failures: bool = True  # the controller's `active` mask excludes them
    # Each source's housing: a sphere of this radius around its dipole centre that the object must
    # not touch (0: only that no source lies inside the object).  Closer than 1.5 r (the near
    # field, the paper's §6) only the exact world is valid; the Table 1 truths refuse it.
    housing_radius: float = 0.0

    def check(self, where: str) -> None:
        self.layout.check(f"{where}.layout")
        _in_range(f"{where}.housing_radius", self.housing_radius, 0.0, 10.0)
        _in_range(f"{where}.max_dipole", self.max_dipole, 0.0, 1e4)
        _in_range(f"{where}.frequency_hz", self.frequency_hz, 0.1, 1000.0)
        _positive(f"{where}.watchdog_timeout_s", self.watchdog_timeout_s)


@dataclass
class ThrustersConfig:
    """The servicer's gas thrusters, per axis (``eddy_drake.physics.thrusters``: a pair of opposed
    thrusters through the centre of mass per force axis, a couple at +-``torque_arm`` per torque
    axis).  Defaults: a cold-gas micro-propulsion set (not the paper's)."""

    max_force: list[float] = field(default_factory=lambda: [0.02, 0.02, 0.02])  # N per axis
    max_torque: list[float] = field(default_factory=lambda: [0.005, 0.005, 0.005])  # N m
    torque_arm: float = 0.15  # m, half the spacing of a couple's two thrusters
    specific_impulse: float = 65.0  # s (cold nitrogen)
    # N s: an axis whose thrusters' impulse over the period is below it is not fired that period.
    minimum_impulse_bit: float = 1.0e-5
    period_s: float = 0.5  # s, the valves' command period (the station keeping's too)

    def check(self, where: str) -> None:
        for name in ("max_force", "max_torque"):
            values = getattr(self, name)
            _vector3(f"{where}.{name}", values)
            for k, value in enumerate(values):
                _in_range(f"{where}.{name}[{k}]", value, 0.0, 1e6)
        _in_range(f"{where}.torque_arm", self.torque_arm, 1e-4, 100.0)
        _in_range(f"{where}.specific_impulse", self.specific_impulse, 1.0, 1e5)
        _in_range(f"{where}.minimum_impulse_bit", self.minimum_impulse_bit, 0.0, 1e3)
        _in_range(f"{where}.period_s", self.period_s, 1e-3, 100.0)


@dataclass
class StationKeepingConfig:
    """The servicer's station keeping: a PD law on its pose, out through the thrusters
    (``eddy_drake.control.station_keeping``).  The gains are accelerations per unit error (they are
    multiplied by the servicer's mass and inertia), as the controller's."""

    # relative: hold the servicer's offset from the debris (the standoff at t = 0) and its
    # attitude; inertial: hold its initial pose in the world.
    mode: str = "relative"
    # (choice) critically damped at 0.1 rad/s: slower than the thrusters' period, faster than the
    # drift the sources' reaction causes.
    position_stiffness: float = 0.01  # 1/s^2
    position_damping: float = 0.2  # 1/s
    orientation_stiffness: float = 0.01  # 1/s^2
    orientation_damping: float = 0.2  # 1/s
    # The thrust's share against the field's reaction predicted from the command: none (the
    # feedback alone), cancel (T = W - R) or assist (the reaction does what it pushes the PD's way).
    allocation: str = "none"

    def check(self, where: str) -> None:
        _one_of(f"{where}.mode", self.mode, set(choices(StationKeepingMode)))
        _one_of(f"{where}.allocation", self.allocation, set(choices(StationKeepingAllocation)))
        for name in (
            "position_stiffness",
            "position_damping",
            "orientation_stiffness",
            "orientation_damping",
        ):
            _in_range(f"{where}.{name}", getattr(self, name), 0.0, 1e6)


@dataclass
class PlannerConfig:
    """Sources that move: the servicer's pose chosen online for the worst-case authority over the
    next stretch of the task (``eddy_drake.control.online_placement``), the target of the station
    keeping's ``planned`` mode."""

    period_s: float = 5.0  # s between plans
    horizon_s: float = 20.0  # s of the reference planned over
    horizon_points: int = 4  # reference samples over the horizon (the debris estimate is added)
    step_m: float = 0.01  # the largest move per plan along each world axis, m
    step_rad: float = 0.05  # the largest turn per plan about each axis, rad
    # The cage centre's distance from the debris estimate, m.
    min_standoff_m: float = 0.0
    max_standoff_m: float = 0.05
    torque: bool = False  # plan for torque directions too (a task that turns or detumbles)

    def check(self, where: str) -> None:
        _in_range(f"{where}.period_s", self.period_s, 1e-3, 1e6)
        _in_range(f"{where}.horizon_s", self.horizon_s, 0.0, 1e6)
        _in_range(f"{where}.horizon_points", self.horizon_points, 1, 100)
        _in_range(f"{where}.step_m", self.step_m, 0.0, 10.0)
        _in_range(f"{where}.step_rad", self.step_rad, 0.0, 3.0)
        _in_range(f"{where}.min_standoff_m", self.min_standoff_m, 0.0, 100.0)
        _in_range(f"{where}.max_standoff_m", self.max_standoff_m, self.min_standoff_m, 100.0)


@dataclass
class ServicerConfig:
    """The servicer that carries the sources in orbit (6-DOF only; absent: the sources are fixed in
    the world, as the tank's, which is an infinitely heavy servicer).

    A second free body (no gravity).  Its frame is the sources' frame: ``sources.layout``'s
    positions are body-frame mounting positions.  At t = 0 the servicer frame is at
    ``initial_position``, turned by ``initial_rotation_vector`` (default: the world frame, where
    every check and picture of the layout holds at the start).  The controller sees the servicer's
    pose (its navigation) and solves in its frame, so the sources may drift and turn with it.
    """

    mass: float = 12.0  # kg
    # Inertia about the centre of mass, servicer axes, kg m^2: 3 numbers (principal moments
    # Ixx, Iyy, Izz) or 6 (Ixx, Iyy, Izz, Ixy, Ixz, Iyz).  Default: a 12 kg cube of 0.3 m.
    inertia: list[float] = field(default_factory=lambda: [0.18, 0.18, 0.18])
    # The centre of mass in the servicer frame, m: the bus sits beside the sources' cage.
    center_of_mass: list[float] = field(default_factory=lambda: [0.0, 0.0, -0.25])
    initial_position: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # m, world
    # world_R_servicer at t = 0 as a rotation vector, rad.
    initial_rotation_vector: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    initial_velocity: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # m/s, world
    initial_angular_velocity: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # rad/s
    size: list[float] = field(default_factory=lambda: [0.3, 0.3, 0.3])  # m, the box drawn
    thrusters: ThrustersConfig | None = None  # None: no thrusters (the servicer drifts freely)
    station_keeping: StationKeepingConfig | None = None  # needs thrusters
    planner: PlannerConfig | None = None  # sources that move; needs station_keeping.mode planned

    def inertia_matrix(self) -> np.ndarray:
        """The (3, 3) inertia about the centre of mass, servicer axes, kg m^2."""
        values = [float(v) for v in self.inertia]
        if len(values) == 3:
            return np.diag(values)
        ixx, iyy, izz, ixy, ixz, iyz = values
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])

    def check(self, where: str, dof: int) -> None:
        if dof != 6:
            raise ScenarioError(f"{where}: a servicer is a free body in orbit: needs dof: 6")
        _in_range(f"{where}.mass", self.mass, 1e-6, 1e15)
        if len(self.inertia) not in (3, 6):
            raise ScenarioError(
                f"{where}.inertia: expected 3 principal moments or 6 numbers "
                f"(Ixx, Iyy, Izz, Ixy, Ixz, Iyz), got {self.inertia!r}"
            )
        moments = sorted(np.linalg.eigvalsh(self.inertia_matrix()))
        if not moments[0] > 0.0 or moments[0] + moments[1] < moments[2] * (1.0 - 1e-12):
            raise ScenarioError(
                f"{where}.inertia: the principal moments must be > 0 and obey the triangle "
                f"inequality (got {self.inertia!r})"
            )
        for name in (
            "center_of_mass",
            "initial_position",
            "initial_rotation_vector",
            "initial_velocity",
            "initial_angular_velocity",
            "size",
        ):
            _vector3(f"{where}.{name}", getattr(self, name))
        for k, side in enumerate(self.size):
            _positive(f"{where}.size[{k}]", side)
        if self.thrusters is not None:
            self.thrusters.check(f"{where}.thrusters")
        if self.station_keeping is not None:
            if self.thrusters is None:
                raise ScenarioError(f"{where}.station_keeping: needs {where}.thrusters")
            self.station_keeping.check(f"{where}.station_keeping")
        planned = self.station_keeping is not None and self.station_keeping.mode == "planned"
        if planned != (self.planner is not None):
            raise ScenarioError(
                f"{where}.planner: the station keeping's mode planned and a planner go together "
                f"(mode {None if self.station_keeping is None else self.station_keeping.mode!r}, "
                f"planner {'set' if self.planner is not None else 'absent'})"
            )
        if self.planner is not None:
            self.planner.check(f"{where}.planner")


@dataclass
class TankConfig:
    """The 3-DOF water tank (§5.1); its geometry is not in the paper."""

    half_width_x: float = 0.15  # m; walls at x = +-half_width_x
    half_width_y: float = 0.15
    object_clearance: float = 0.04  # m; the raft's radius: touching a wall at this distance
    drag: bool = True  # Eq. 24 with the paper's coefficients

    def check(self, where: str) -> None:
        _positive(f"{where}.half_width_x", self.half_width_x)
        _positive(f"{where}.half_width_y", self.half_width_y)
        _in_range(f"{where}.object_clearance", self.object_clearance, 0.0, 1.0)


# ---------------------------------------------------------------------------------------------
# sensing


@dataclass
class NoisyPose:
    """The true pose plus Gaussian noise, with random dropouts (and an optional dropout burst)."""

    position_noise_m: float = 0.0005
    orientation_noise_rad: float = 0.005
    dropout_probability: float = 0.02
    # Faults: a camera dropout burst, [start, start + duration) s with this dropout probability
    # (duration 0: none).
    dropout_burst_start_s: float = 0.0
    dropout_burst_duration_s: float = 0.0
    dropout_burst_probability: float = 1.0

    def check(self, where: str) -> None:
        _in_range(f"{where}.dropout_probability", self.dropout_probability, 0.0, 0.99)
        _in_range(f"{where}.position_noise_m", self.position_noise_m, 0.0, 1.0)
        _in_range(f"{where}.orientation_noise_rad", self.orientation_noise_rad, 0.0, 1.0)
        _in_range(f"{where}.dropout_burst_start_s", self.dropout_burst_start_s, 0.0, 1e7)
        _in_range(f"{where}.dropout_burst_duration_s", self.dropout_burst_duration_s, 0.0, 1e7)
        _in_range(f"{where}.dropout_burst_probability", self.dropout_burst_probability, 0.0, 1.0)

    def tracker_noise(self) -> tuple[float, float]:
        """The (position m, orientation rad) noise the tracker's smoothing assumes."""
        # A noise-free sensor still needs a positive smoothing scale.
        return max(self.position_noise_m, 1e-5), max(self.orientation_noise_rad, 1e-4)


@dataclass
class CameraIntrinsics:
    """A pinhole camera with OpenCV's lens distortion, in pixels (OpenCV's conventions: pixel
    centres at integer coordinates; the coefficients of ``cv2.calibrateCamera``)."""

    width: int = 640  # px
    height: int = 480  # px
    focal_x: float = 600.0  # px
    focal_y: float = 600.0  # px
    center_x: float | None = None  # px; None: the image centre (width - 1) / 2
    center_y: float | None = None  # px; None: (height - 1) / 2
    # OpenCV's [k1, k2, p1, p2, k3] (radial k, tangential p); all zero: an ideal lens.
    distortion: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0, 0.0])

    def check(self, where: str) -> None:
        _in_range(f"{where}.width", self.width, 16, 20000)
        _in_range(f"{where}.height", self.height, 16, 20000)
        _positive(f"{where}.focal_x", self.focal_x)
        _positive(f"{where}.focal_y", self.focal_y)
        if self.center_x is not None:
            _in_range(f"{where}.center_x", self.center_x, 0.0, self.width - 1.0)
        if self.center_y is not None:
            _in_range(f"{where}.center_y", self.center_y, 0.0, self.height - 1.0)
        if len(self.distortion) != 5:
            raise ScenarioError(
                f"{where}.distortion: expected OpenCV's 5 coefficients [k1, k2, p1, p2, k3] "
                f"(got {self.distortion!r})"
            )
        for k, value in enumerate(self.distortion):
            _in_range(f"{where}.distortion[{k}]", value, -10.0, 10.0)


@dataclass
class MarkerConfig:
    """The ArUco fiducial on the object, at the body origin, its face along body +z."""

    dictionary: str = "DICT_4X4_50"  # a cv2.aruco predefined dictionary
    id: int = 0
    size_m: float = 0.05  # side of the black square

    def check(self, where: str) -> None:
        import cv2

        names = {name for name in dir(cv2.aruco) if name.startswith("DICT_")}
        _one_of(f"{where}.dictionary", self.dictionary, names)
        count = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        _in_range(f"{where}.id", self.id, 0, count.bytesList.shape[0] - 1)
        _positive(f"{where}.size_m", self.size_m)


@dataclass
class ArucoCamera:
    """A camera above the tank looking down at an ArUco marker: rendered in simulation through
    the lens (its distortion), undistorted with the same coefficients, detected, solved by PnP."""

    height_m: float = 0.5  # above the water surface, looking straight down
    intrinsics: CameraIntrinsics = field(default_factory=CameraIntrinsics)
    marker: MarkerConfig = field(default_factory=MarkerConfig)
    image_noise_std: float = 2.0  # grey levels
    # What the tracker assumes of the camera pipeline's pose noise (it sets the spline smoothing);
    # bench_vision measures ~0.07 mm and ~0.01 deg for a rendered marker, a real lens does worse.
    assumed_position_noise_m: float = 2e-4
    assumed_orientation_noise_rad: float = 2e-3

    def check(self, where: str) -> None:
        _positive(f"{where}.height_m", self.height_m)
        self.intrinsics.check(f"{where}.intrinsics")
        self.marker.check(f"{where}.marker")
        _in_range(f"{where}.image_noise_std", self.image_noise_std, 0.0, 100.0)
        _in_range(f"{where}.assumed_position_noise_m", self.assumed_position_noise_m, 1e-6, 1.0)
        _in_range(
            f"{where}.assumed_orientation_noise_rad", self.assumed_orientation_noise_rad, 1e-6, 1.0
        )

    def tracker_noise(self) -> tuple[float, float]:
        return self.assumed_position_noise_m, self.assumed_orientation_noise_rad


SensorConfig = NoisyPose | ArucoCamera


@dataclass
class SensingConfig:
    sensor: SensorConfig = field(default_factory=NoisyPose)
    rate_hz: float = 10.0  # pose measurements (camera frames) per second; the tracker's rate
    tracker_window_s: float = (
        20.0  # smoothing-spline window: ~0.1 mm/s velocity noise at 1 mm, 10 Hz
    )
    stale_timeout_s: float = 1.0  # no valid pose for this long: NaN estimate -> zero field
    # (choice) rig cameras: a frame within this mean absolute difference (grey levels) of a frame
    # of the last frame_memory_s is a replay, no detection (sensing.frame_freshness).  Sensor noise
    # sigma alone gives 2 sigma / sqrt(pi) between frames of a still scene: this floor needs
    # sigma >= ~0.3 grey levels; one flipped bit or a replayed frame gives ~0.
    frame_change_floor: float = 0.25
    frame_memory_s: float = 10.0  # (choice) how long a rig camera's frame is remembered, s
    tracker_method: str = "spline"  # spline (FITPACK, the paper's) | quadratic | spline_per_coordinate | finite_difference
    # (choice) off: every spline fit searches its knots from none (FITPACK's iopt = 0).  On: each
    # fit continues from the last fit's knots (iopt = 1): cheaper per fit and as accurate in the
    # slow motion of the shipped scenarios, less accurate in fast motion (measured in
    # analysis/sensitivity/tracker_window_study.py; numbers in analysis/notes/sweeps.md)
    tracker_warm_start: bool = False

    def check(self, where: str) -> None:
        self.sensor.check(f"{where}.sensor")
        _in_range(f"{where}.rate_hz", self.rate_hz, 0.1, 1000.0)
        _in_range(f"{where}.tracker_window_s", self.tracker_window_s, 0.1, 600.0)
        _in_range(f"{where}.stale_timeout_s", self.stale_timeout_s, 1e-3, 1e3)
        _in_range(f"{where}.frame_change_floor", self.frame_change_floor, 0.0, 64.0)
        _in_range(f"{where}.frame_memory_s", self.frame_memory_s, 0.1, 60.0)
        _one_of(f"{where}.tracker_method", self.tracker_method, choices(TrackerMethod))


# ---------------------------------------------------------------------------------------------
# controller, estimator


@dataclass
class TimeScalingConfig:
    """§6: the reference slows while the command saturates (``trajectories.TimeScalingOptions``)."""

    enabled: bool = False  # (choice) off: the paper's fixed-speed reference
    # (choice) floor on the clock rate s_dot: the task ends within 1 / min_rate of its nominal time
    # even if the saturation never clears.
    min_rate: float = 0.1
    slow_down_s: float = 10.0  # (choice) time constant of s_dot -> min_rate while saturated
    speed_up_s: float = 30.0  # (choice) time constant of s_dot -> 1 while not (PD's ~60 s scale)

    def check(self, where: str) -> None:
        _in_range(f"{where}.min_rate", self.min_rate, 0.0, 0.999)
        _in_range(f"{where}.slow_down_s", self.slow_down_s, 1e-3, 1e6)
        _in_range(f"{where}.speed_up_s", self.speed_up_s, 1e-3, 1e6)


@dataclass
class ControllerConfig:
    policy: str = "inverse_dynamics"  # wrench (Eq. 17) | inverse_dynamics (Eq. 18)
    model: str = "continuous"  # continuous (Eqs. 2-16) | discrete (Pham et al. 2021)
    # Table 1 set (fea | experiment) or physics_fit (Eq. 1 fitted to physics; the truth is "exact"),
    # or exact: Eqs. 2-16 with the exact sphere's magnitudes (the near field; estimator off)
    coefficients: str = "experiment"
    period_s: float = 0.5  # control period; the PD's bandwidth is 0.016 Hz, 2 Hz is ample
    # PD on pose error.  inverse_dynamics: accelerations (1/s^2, 1/s); wrench: the same gains times
    # the nominal mass matrix below (N/m, N s/m), since Eq. 17 needs a wrench.
    position_stiffness: float = 0.01
    position_damping: float = 0.2
    orientation_stiffness: float = 0.01
    orientation_damping: float = 0.2
    nominal_mass: float = 0.45  # kg, wrench policy only: raft + sphere, §5.1 (a choice)
    nominal_inertia: float = 7.2e-4  # kg m^2, wrench policy only
    force_weight: float = 1.0  # Q for forces (wrench) or linear accelerations (inverse dynamics)
    torque_weight: float = 100.0  # wrench policy: (1/0.1 m)^2 makes 1e-5 N m weigh like 1e-4 N
    angular_acceleration_weight: float = 1e-3  # inverse dynamics: (0.03 m)^2
    compensate_drag: bool = False  # feed forward the known drag (tank only); the paper does not
    # track: PD on the full pose (the paper's tasks).  detumble (§6): PD on position only, and the
    # angular part of the PD law is -orientation_damping * omega (no orientation target).
    orientation_mode: str = "track"
    # The controller's model sees the object's estimated spin |omega|: Eqs. 2-16 evaluated at the
    # shifted frequency f + |omega| / (2 pi), at which a spinning sphere sees a field turning
    # against its spin (the braking axis of detumble).  false: the paper's quasistatic model.
    motion_induced: bool = False
    # §6 saturation-aware reference (default off): the same path on a clock that slows while the
    # dipole is at m_max and catches up (to the nominal speed, never ahead of it) when it is not.
    time_scaling: TimeScalingConfig = field(default_factory=TimeScalingConfig)
    # one_at_a_time: one rotating source per period (the paper); superposition (§6): every
    # source's dipole phasor at once (eddy_drake.control.superposition_inverse, the dipole-order model with
    # the estimated r, sigma), the phasor driver, and a world that superposes the fields.
    actuation: str = "one_at_a_time"
    # superposition only: the controller's model of the superposed wrench with the estimated r,
    # sigma: exact (the sphere's multipole solution, eddy_drake.physics.exact) or dipole_order (its leading
    # term).  Many phasor sets give one wrench; the dipole-order model's choice can rely on
    # cancellations the real field does not make (torque errors ~100 % at rho / r = 5).
    superposition_model: str = "exact"
    # superposition only: lambda of the coil power term, ||y - A w||^2 + |y|^2 P min(lambda / P_ref,
    # 1 / P_min) (P_ref: one source's rotating dipole at the cap; P_min: the least power that
    # reaches the target's size along it, a cap that keeps every push at least half of that;
    # eddy_drake.control.superposition_inverse).  0: none.
    power_weight: float = 0.0
    # The controller's model of the object: sphere (the paper's equivalent sphere of the estimated
    # r, sigma: Eqs. 2-16 above, or superposition_model) | response (a known shape's FEM response
    # at the estimated pose, eddy_drake.physics.response_wrench, one source at a time and
    # superposed; Eq. 19's mass is that shape's; needs estimator.enabled false) | tensor (the
    # identified anisotropic response and mass of estimator.model tensor, at the estimated pose).
    object_model: str = "sphere"
    # object_model response only: the shape the controller knows (null: the scenario's object,
    # the world's own response); a !Library name or a shape tag, which may differ from the truth.
    object_shape: ObjectShape | None = None

    def check(self, where: str) -> None:
        self.time_scaling.check(f"{where}.time_scaling")
        _one_of(f"{where}.object_model", self.object_model, choices(ObjectModel))
        if self.object_shape is not None:
            self.object_shape.check(f"{where}.object_shape")
        _one_of(f"{where}.policy", self.policy, choices(Policy))
        _one_of(f"{where}.actuation", self.actuation, choices(Actuation))
        if self.time_scaling.enabled and self.actuation == "superposition":
            # The clock reads the one-source command's dipole; a superposed command has none.
            raise ScenarioError(
                f"{where}.time_scaling: needs actuation one_at_a_time (it watches the one-source "
                f"command's dipole for saturation)"
            )
        _one_of(
            f"{where}.superposition_model", self.superposition_model, choices(SuperpositionModel)
        )
        _one_of(f"{where}.model", self.model, choices(ControllerModel))
        _one_of(f"{where}.coefficients", self.coefficients, choices(ControllerCoefficients))
        _one_of(f"{where}.orientation_mode", self.orientation_mode, choices(OrientationMode))
        _in_range(f"{where}.period_s", self.period_s, 1e-3, 10.0)
        for name in (
            "position_stiffness",
            "position_damping",
            "orientation_stiffness",
            "orientation_damping",
            "force_weight",
            "torque_weight",
            "angular_acceleration_weight",
        ):
            _in_range(f"{where}.{name}", getattr(self, name), 0.0, 1e9)
        _positive(f"{where}.nominal_mass", self.nominal_mass)
        _positive(f"{where}.nominal_inertia", self.nominal_inertia)
        _in_range(f"{where}.power_weight", self.power_weight, 0.0, 1e6)
        if self.power_weight > 0.0 and self.actuation != "superposition":
            raise ScenarioError(f"{where}.power_weight: needs actuation superposition")


@dataclass
class ExcitationConfig:
    """§6 persistent excitation: a small dither added to the reference while the estimator's
    information is poor (``eddy_drake.systems.excitation_dither``).  The dither is a circle of
    ``amplitude_m`` in x-y plus a yaw of ``angle_rad``, one turn per ``period_s``, run in whole
    turns (so the reference is continuous when it stops)."""

    enabled: bool = False  # (choice) off: the paper's reference
    # (choice) switch on below this smallest eigenvalue of the relative information
    # (estimation.information.Information: squared loss units per squared relative change of a parameter)
    threshold: float = 1.0
    recover_factor: float = 4.0  # (choice) switch off above recover_factor x threshold (hysteresis)
    amplitude_m: float = 0.003  # (choice) a few mm: ~1 % of the sources' spacing
    angle_rad: float = 0.1  # (choice) ~6 degrees of yaw dither
    period_s: float = 60.0  # (choice) one turn a minute: within the PD's 0.016 Hz bandwidth

    def check(self, where: str) -> None:
        _in_range(f"{where}.threshold", self.threshold, 0.0, 1e30)
        _in_range(f"{where}.recover_factor", self.recover_factor, 1.0, 1e6)
        _in_range(f"{where}.amplitude_m", self.amplitude_m, 0.0, 0.05)
        _in_range(f"{where}.angle_rad", self.angle_rad, 0.0, 1.0)
        _in_range(f"{where}.period_s", self.period_s, 1.0, 1e5)


@dataclass
class EstimatorConfig:
    enabled: bool = False  # False: fixed parameters (the known-object baselines)
    initial_radius: float = 0.02
    initial_conductivity: float = 5.8e7
    density: float = 8940.0  # fixed, the paper uses copper's even for aluminium
    batch_size: int = 25
    method: str = "momentum"  # momentum | gradient
    use_prior: bool = True
    # Eq. 25's weight in the scaled variables (r, sigma * 1e-9) against Eq. 20 in acceleration_scale
    # units; 1e4 is a prior "std" of 0.01 (1 cm, 1e7 S/m), firm because the tracker's errors are
    # correlated over its window (analysis/paper/fig9_adaptive_spheres.py measured 1e-5 ... 1e4).
    prior_weight: float = 1e4
    prior_radius: float = 0.0505  # Eq. 25's lambda_p: the middle of r in [0.001, 0.1] m
    prior_conductivity: float = 4.1e7  # the middle of sigma in [2e6, 8e7] S/m
    angular_acceleration_weight: float = 1e-3  # Q of Eq. 20 on angular vs linear accelerations
    # Eq. 20's residuals are divided by this (m/s^2), so the loss counts squared "noise units" and
    # the prior weight has a meaning independent of the task's scale (the paper gives no Q).
    acceleration_scale: float = 1e-4
    # Control periods per acceleration sample (1 = Eq. 20 as written).
    acceleration_horizon: int = 10
    start_time_s: float = 20.0  # no parameter step before the tracker's window has filled
    momentum: float = 0.5  # Qian 1999; 0.9 overshoots along the (r, sigma) ridge in 6-DOF
    initial_step: float = 0.002  # cap on the first trial step: 2 mm in r, 2e6 S/m in sigma
    # §6 identifiability: the density as a third adaptive parameter (default off: fixed, the
    # paper), started at ``density`` and pulled there by Eq. 25 (its prior centre), within bounds.
    estimate_density: bool = False
    # (choice) aluminium 2700 ... tungsten 19300 kg/m^3
    density_bounds: list[float] = field(default_factory=lambda: [2000.0, 20000.0])
    excitation: ExcitationConfig = field(default_factory=ExcitationConfig)
    # none: initial_* and prior_* as given | shape: the start, the prior's centre and its weight
    # from the sphere that best fits the FEM response of seed_shape over the workspace (§6,
    # eddy_drake.estimation.shape_seed); initial_*, prior_radius/conductivity and prior_weight
    # are then unused.
    seed: str = "none"
    # seed shape only: the geometry estimate (null: the scenario's object); a !Library name or a
    # shape tag, which may differ from the truth.
    seed_shape: ObjectShape | None = None
    # sphere: the paper's (r, sigma) | tensor (§6): the body-frame anisotropic response of
    # tensor_order (eddy_drake.physics.tensor_response) and the mass, by regularised recursive
    # least squares (eddy_drake.estimation.tensor_identification); with seed shape started and
    # centred on the geometry's least-squares tensor and mass.
    model: str = "sphere"
    tensor_order: int = 1  # 1: the induced dipole tensor (12 unknowns); 2: with the gradient's (72)
    # (choice) Eq. 25's weight on the relative deviation from the prior (1 / relative std^2)
    # against Eq. 20 in acceleration_scale units: 1 is a relative std of 1, a weak pull.
    tensor_prior_weight: float = 1.0
    # (choice) identify the mass (m, I_x, I_y, I_z) too (§6); off: held at the prior (the noisy
    # accelerations multiply it in Eq. 21 and bias it toward zero; docs: Control).
    tensor_estimate_mass: bool = False
    # the prior's weight on the mass when identified: 100 is a relative std of 0.1.
    tensor_mass_prior_weight: float = 100.0
    tensor_memory_s: float = 120.0  # (choice) the forgetting's memory

    def check(self, where: str) -> None:
        self.excitation.check(f"{where}.excitation")
        _one_of(f"{where}.seed", self.seed, choices(EstimatorSeed))
        _one_of(f"{where}.model", self.model, choices(EstimatorModel))
        _one_of(f"{where}.tensor_order", self.tensor_order, {1, 2})
        _in_range(f"{where}.tensor_prior_weight", self.tensor_prior_weight, 0.0, 1e12)
        _in_range(f"{where}.tensor_mass_prior_weight", self.tensor_mass_prior_weight, 0.0, 1e12)
        _in_range(f"{where}.tensor_memory_s", self.tensor_memory_s, 1e-3, 1e7)
        if self.seed_shape is not None:
            self.seed_shape.check(f"{where}.seed_shape")
        if (
            len(self.density_bounds) != 2
            or not 0.0 < self.density_bounds[0] < self.density_bounds[1]
        ):
            raise ScenarioError(
                f"{where}.density_bounds: expected [low, high] with 0 < low < high "
                f"(got {self.density_bounds!r})"
            )
        if self.estimate_density:
            _in_range(f"{where}.density", self.density, *self.density_bounds)
        _in_range(f"{where}.initial_radius", self.initial_radius, 0.001, 0.1)
        _in_range(f"{where}.initial_conductivity", self.initial_conductivity, 2e6, 8e7)
        _positive(f"{where}.density", self.density)
        _in_range(f"{where}.batch_size", self.batch_size, 2, 10000)
        _one_of(f"{where}.method", self.method, choices(IdentificationMethod))
        _in_range(f"{where}.momentum", self.momentum, 0.0, 0.999)
        _in_range(f"{where}.prior_weight", self.prior_weight, 0.0, 1e9)
        _positive(f"{where}.initial_step", self.initial_step)
        _in_range(f"{where}.prior_radius", self.prior_radius, 0.001, 0.1)
        _in_range(f"{where}.prior_conductivity", self.prior_conductivity, 2e6, 8e7)
        _in_range(
            f"{where}.angular_acceleration_weight", self.angular_acceleration_weight, 0.0, 1e9
        )
        _in_range(f"{where}.acceleration_scale", self.acceleration_scale, 1e-12, 1e3)
        _in_range(f"{where}.acceleration_horizon", self.acceleration_horizon, 1, 1000)
        _in_range(f"{where}.start_time_s", self.start_time_s, 0.0, 1e6)


# ---------------------------------------------------------------------------------------------
# trajectory: the task


class _DrawnTask:
    """What the drawn tasks (``Square``, ``BlockU``) share: a size (the field ``_SIZE_FIELD``, m),
    the whole task's ``duration_s``, and §5.8's ``time_scale`` (every segment's time multiplied by
    it) and ``skip_approach`` (the first segment, from the centre, dropped: the task starts at its
    end).  Each subclass declares the fields, so its YAML keeps their order."""

    _SIZE_FIELD = ""

    def check(self, where: str, dof: int) -> None:
        _positive(f"{where}.{self._SIZE_FIELD}", getattr(self, self._SIZE_FIELD))
        _positive(f"{where}.duration_s", self.duration_s)
        _in_range(f"{where}.time_scale", self.time_scale, 1e-3, 1e3)


@dataclass
class Square(_DrawnTask):
    """The paper's square (§5.5), counter-clockwise, centred between the sources."""

    half_size: float = 0.05  # m
    duration_s: float = 2400.0  # the whole task
    # §5.8's slower task (``_DrawnTask``); skip_approach drops centre -> first corner.
    time_scale: float = 1.0
    skip_approach: bool = False
    _SIZE_FIELD = "half_size"


@dataclass
class BlockU(_DrawnTask):
    """The block letter U of Figs. 1 and 20."""

    scale: float = 0.05  # m, the letter's half-width
    duration_s: float = 4320.0  # the whole task
    # As for the square; skip_approach drops centre -> first serif.
    time_scale: float = 1.0
    skip_approach: bool = False
    _SIZE_FIELD = "scale"


@dataclass
class Regulate:
    """6-DOF: from an initial pose (and spin) to the workspace frame, rest to rest."""

    initial_position: list[float] = field(default_factory=lambda: [0.03, -0.02, 0.02])
    initial_rotation_vector: list[float] = field(default_factory=lambda: [0.3, -0.2, 0.4])
    duration_s: float = 300.0  # the move; 0: a pure setpoint (the goal pose from t = 0)
    # World-frame angular velocity at t = 0, rad/s (a tumbling object; 0: at rest).
    initial_angular_velocity: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def check(self, where: str, dof: int) -> None:
        if dof != 6:
            raise ScenarioError(f"{where}: !Regulate is the 6-DOF task; use dof: 6")
        _in_range(f"{where}.duration_s", self.duration_s, 0.0, 1e9)
        _vector3(f"{where}.initial_position", self.initial_position)
        _vector3(f"{where}.initial_rotation_vector", self.initial_rotation_vector)
        _vector3(f"{where}.initial_angular_velocity", self.initial_angular_velocity)


TrajectoryConfig = Square | BlockU | Regulate


# ---------------------------------------------------------------------------------------------
# simulation, the scenario


@dataclass
class SimulationConfig:
    """The trial; the integrator settings are Drake's ``Scenario.simulator_config``."""

    duration_s: float = 2400.0
    seed: int = 0
    log_period_s: float = 1.0
    # The world's wrench sampled and held at this period, 1 ms after each control tick (0: evaluated
    # at every integrator step).  Error ~7 |dx| / rho per period: < 0.4 % in the tank at 0.25 s.
    wrench_update_period_s: float = 0.25

    def check(self, where: str) -> None:
        _positive(f"{where}.duration_s", self.duration_s)
        _positive(f"{where}.log_period_s", self.log_period_s)
        check_seed(f"{where}.seed", self.seed)
        _in_range(f"{where}.wrench_update_period_s", self.wrench_update_period_s, 0.0, 10.0)


def _default_simulator_config() -> SimulatorConfig:
    # The default scenario is the tank: there the held forces make the planar motion piecewise
    # quadratic, which the fixed-step RK2 integrates exactly (tests/diagrams/test_integrator_choice.py).
    # The 6-DOF scenarios' rotation is not polynomial: their YAML sets the error-controlled RK3.
    return SimulatorConfig(
        integration_scheme="runge_kutta2",
        max_step_size=0.25,
        accuracy=1e-4,
        use_error_control=False,
        target_realtime_rate=0.0,
        publish_every_time_step=False,
    )


def _check_simulator_config(config: SimulatorConfig, where: str) -> None:
    _one_of(f"{where}.integration_scheme", config.integration_scheme, set(GetIntegrationSchemes()))
    _in_range(f"{where}.accuracy", config.accuracy, 1e-12, 1.0)
    _positive(f"{where}.max_step_size", config.max_step_size)
    _in_range(f"{where}.target_realtime_rate", config.target_realtime_rate, 0.0, 1e6)


def _default_lcm_buses() -> dict[str, DrakeLcmParams]:
    # lcm_url "": LCM_DEFAULT_URL or LCM's default (the rig's network); tests pass memq://.
    return {"default": DrakeLcmParams()}


@dataclass(eq=False)
class Scenario:
    """The whole scenario.  Equality compares the resolved YAML (``loading.dump_scenario``): Drake's bound
    config structs (``SimulatorConfig``, ``DrakeLcmParams``) have no ``==`` of their own."""

    name: str = "square_copper_tank"
    dof: int = 3  # 3: planar tank (x, y, yaw); 6: microgravity
    object: ObjectConfig = field(default_factory=ObjectConfig)
    sources: SourcesConfig = field(default_factory=SourcesConfig)
    # The servicer carrying the sources (6-DOF); None: the sources are fixed in the world.
    servicer: ServicerConfig | None = None
    tank: TankConfig = field(default_factory=TankConfig)
    sensing: SensingConfig = field(default_factory=SensingConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    trajectory: TrajectoryConfig = field(default_factory=Square)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    simulator_config: SimulatorConfig = field(default_factory=_default_simulator_config)
    lcm_buses: dict[str, DrakeLcmParams] = field(default_factory=_default_lcm_buses)

    def __eq__(self, other) -> bool:
        if not isinstance(other, Scenario):
            return NotImplemented
        return dump_tagged(self) == dump_tagged(other)
