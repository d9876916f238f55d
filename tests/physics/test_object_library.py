"""The §5.7 object library: masses and inertias by hand, geometry, and the composite wrench.

Every expected number is computed here by a formula written out in the test (or, for the wrench, by
an independent loop over the spheres with ``wrench_model.sphere_wrench``).
"""

import functools
import math

import numpy as np
import pytest

from eddy_drake.common.rotations import quaternion_from_rotation_vector, quaternion_to_matrix
from eddy_drake.physics import object_library as lib
from eddy_drake.physics import wrench_model
from eddy_drake.physics.objects import RAFT_MASS_MATRIX_DIAGONAL, RigidObject, Sphere
from eddy_drake.physics.world import ObjectWrenchModel
from eddy_drake.scenario.build import rigid_object
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError

CU, AL = 8940.0, 2700.0
TANK_SOURCES = np.array(
    [[0.10, 0.10, -0.08], [-0.10, 0.10, -0.08], [-0.10, -0.10, -0.08], [0.10, -0.10, -0.08]]
)


def all_objects():
    return [lib.library_object(name) for name in lib.LIBRARY_NAMES]


def test_copper_cuboid_mass_and_inertia_by_hand():
    body = lib.copper_cuboid()
    m = CU * 0.04 * 0.04 * 0.02  # 0.28608 kg
    expected = [m, m, m, m / 12 * (0.04**2 + 0.02**2), m / 12 * (0.04**2 + 0.02**2)]
    expected.append(m / 12 * (0.04**2 + 0.04**2))
    np.testing.assert_allclose(body.mass_matrix_diagonal, expected, rtol=1e-12)
    assert len(body.spheres) == 4 and all(s.radius == pytest.approx(0.01) for s in body.spheres)
    np.testing.assert_allclose(sorted(set(np.abs(body.offsets[:, 0]))), [0.01], atol=1e-15)


def test_aluminum_cylinder_mass_and_inertia_by_hand():
    body = lib.aluminum_cylinder(diameter=0.03, length=0.06)
    radius, length = 0.015, 0.06
    m = AL * math.pi * radius**2 * length
    axial = 0.5 * m * radius**2
    transverse = m * (3 * radius**2 + length**2) / 12
    np.testing.assert_allclose(
        body.mass_matrix_diagonal, [m, m, m, axial, transverse, transverse], rtol=1e-12
    )
    np.testing.assert_allclose(body.offsets, [[-0.015, 0, 0], [0.015, 0, 0]], atol=1e-15)


def test_aluminum_structure_equals_four_bars_by_hand():
    # The frame tiled differently from the library: two bars along x of length L + w at y = +-L/2,
    # two along y of length L - w at x = +-L/2 (cross-section w x w).
    side, w = 0.10, 0.01
    body = lib.aluminum_structure(side=side, bar_width=w)
    long_mass = AL * (side + w) * w * w
    short_mass = AL * (side - w) * w * w
    total = 2 * long_mass + 2 * short_mass
    i_zz = 2 * (long_mass * ((side + w) ** 2 + w**2) / 12 + long_mass * (side / 2) ** 2)
    i_zz += 2 * (short_mass * ((side - w) ** 2 + w**2) / 12 + short_mass * (side / 2) ** 2)
    # about x: the x bars are offset in y, the y bars are not
    i_xx = 2 * (long_mass * (w**2 + w**2) / 12 + long_mass * (side / 2) ** 2)
    i_xx += 2 * (short_mass * ((side - w) ** 2 + w**2) / 12)
    np.testing.assert_allclose(
        body.mass_matrix_diagonal, [total, total, total, i_xx, i_xx, i_zz], rtol=1e-12
    )
    assert len(body.spheres) == 40  # 10 per side, corners shared
    np.testing.assert_allclose(np.abs(body.offsets[:, :2]).max(), side / 2)


def test_aluminum_extrusions_mass_and_inertia_by_hand():
    length, width, spacing = 0.06, 0.015, 0.03
    body = lib.aluminum_extrusions(length, width, spacing)
    bar = AL * length * width * width
    i_xx = 3 * bar * (2 * width**2) / 12 + 2 * bar * spacing**2
    i_yy = 3 * bar * (length**2 + width**2) / 12
    i_zz = i_yy + 2 * bar * spacing**2
    np.testing.assert_allclose(
        body.mass_matrix_diagonal, [3 * bar] * 3 + [i_xx, i_yy, i_zz], rtol=1e-12
    )
    # three separated bars: no sphere of one bar touches another bar's
    bars = np.round(body.offsets[:, 1] / spacing).astype(int)
    assert sorted(set(bars)) == [-1, 0, 1]
    assert spacing - width > 0


def test_aluminum_box_thin_shell_inertia_and_centre_of_mass_by_hand():
    a, b, h, t = 0.08, 0.08, 0.04, 0.0015
    body = lib.aluminum_box(size=(a, b, h), wall_thickness=t, pitch=0.01)
    bottom = AL * t * a * b
    wall = AL * t * b * h  # each of the four walls (a = b)
    mass = bottom + 4 * wall
    # Centre of mass below mid-height: only the bottom (at -h/2) is off the middle.
    z_com = -bottom * (h / 2) / mass
    # Thin-shell (t -> 0) inertia about the centre of mass.
    i_zz = bottom * (a**2 + b**2) / 12 + 4 * (wall * a**2 / 12 + wall * (a / 2) ** 2)
    i_xx = bottom * (b**2 / 12 + (-h / 2 - z_com) ** 2)
    i_xx += 2 * wall * (b**2 + h**2) / 12 + 2 * wall * z_com**2  # walls at x = +-a/2
    i_xx += 2 * (wall * h**2 / 12 + wall * ((b / 2) ** 2 + z_com**2))  # walls at y = +-b/2
    np.testing.assert_allclose(body.mass_matrix_diagonal[:3], mass, rtol=1e-12)
    np.testing.assert_allclose(body.mass_matrix_diagonal[3:], [i_xx, i_xx, i_zz], rtol=0.02)
    # The spheres sit where the box is relative to its centre of mass: bottom layer r above the
    # bottom face.
    assert body.offsets[:, 2].min() == pytest.approx(-h / 2 + 0.005 - z_com)
    assert len(body.spheres) == 64 + 3 * 28


@pytest.mark.parametrize("name", lib.LIBRARY_NAMES)
def test_spheres_never_overlap(name):
    for calibrated in (True, False):
        body = lib.library_object(name, calibrated=calibrated)
        if len(body.spheres) > 1:
            assert lib.sphere_gaps(body).min() >= -1e-12


@pytest.mark.parametrize("name", lib.LIBRARY_NAMES)
def test_centre_of_mass_is_the_origin(name):
    body = lib.library_object(name)
    volumes = np.array([s.radius**3 for s in body.spheres])
    centroid = (volumes[:, None] * body.offsets).sum(axis=0) / volumes.sum()
    if name == "aluminum_box":
        # The box's mass is its shell (tested above); its spheres are symmetric in x and y.
        np.testing.assert_allclose(centroid[:2], 0.0, atol=1e-15)
    else:
        np.testing.assert_allclose(centroid, 0.0, atol=1e-12)


def test_copper_scrap_is_a_connected_pile_in_principal_axes():
    body = lib.copper_scrap(count=10, radius_range=(0.004, 0.010), seed=3)
    radii = np.array([s.radius for s in body.spheres])
    assert radii.min() >= 0.004 and radii.max() <= 0.010
    distance = np.linalg.norm(body.offsets[:, None] - body.offsets[None], axis=-1)
    touching = np.abs(distance - (radii[:, None] + radii[None])) < 1e-9
    np.fill_diagonal(touching, False)
    reached, frontier = {0}, [0]  # breadth-first search over contacts
    while frontier:
        k = frontier.pop()
        for j in np.flatnonzero(touching[k]):
            if j not in reached:
                reached.add(int(j))
                frontier.append(int(j))
    assert reached == set(range(10))
    # The full inertia tensor, by hand: diagonal in the body frame and equal to the object's.
    masses = CU * 4 / 3 * math.pi * radii**3
    tensor = sum(
        0.4 * m * r * r * np.eye(3) + m * (p @ p * np.eye(3) - np.outer(p, p))
        for m, r, p in zip(masses, radii, body.offsets, strict=True)
    )
    assert np.abs(tensor - np.diag(np.diag(tensor))).max() < 1e-9 * np.trace(tensor)
    np.testing.assert_allclose(body.mass_matrix_diagonal[3:], np.diag(tensor), rtol=1e-9)
    np.testing.assert_allclose(body.mass_matrix_diagonal[:3], masses.sum(), rtol=1e-12)
    # seeded: the same seed gives the same pile, another seed another one
    np.testing.assert_array_equal(lib.copper_scrap(seed=3).offsets, body.offsets)
    assert not np.allclose(lib.copper_scrap(seed=4).offsets, body.offsets)


@pytest.mark.parametrize("name", ["aluminum_extrusions", "copper_scrap", "aluminum_structure"])
def test_composite_wrench_is_the_sum_of_its_spheres_moved_to_the_origin(
    name, object_wrench_by_hand
):
    body = lib.library_object(name)
    model = ObjectWrenchModel(body, TANK_SOURCES, "fea")
    position = np.array([0.03, -0.02, 0.004])
    rotation = quaternion_to_matrix(quaternion_from_rotation_vector(np.array([0.2, -0.1, 0.9])))
    commands = np.zeros(20)
    commands[0:5] = [31.0, 0.3, -0.5, 0.8, 15.0]
    commands[10:15] = [12.0, -0.9, 0.1, 0.2, 15.0]
    fea_sphere_wrench = functools.partial(wrench_model.sphere_wrench, coefficients="fea")
    expected = object_wrench_by_hand(
        body, position, rotation, commands, TANK_SOURCES, fea_sphere_wrench
    )
    np.testing.assert_allclose(
        model.wrench(position, rotation, commands), expected, rtol=1e-10, atol=1e-20
    )
    # The torque about the origin is not the sum of the spheres' own torques (lever arms count).
    own = sum(
        wrench_model.sphere_wrench(
            position + rotation @ np.asarray(s.offset) - TANK_SOURCES[0],
            [0.3, -0.5, 0.8],
            31.0,
            s.radius,
            s.conductivity,
        )[3:]
        for s in body.spheres
    )
    assert not np.allclose(expected[3:], own, rtol=1e-3)


def test_single_sphere_composite_equals_the_sphere():
    sphere = Sphere.of("copper", 0.02)
    body = RigidObject("one", (sphere,))
    m = 4 / 3 * math.pi * 0.02**3 * CU
    np.testing.assert_allclose(
        body.mass_matrix_diagonal, [m] * 3 + [0.4 * m * 0.02**2] * 3, rtol=1e-12
    )
    model = ObjectWrenchModel(body, TANK_SOURCES, "fea")
    position = np.array([0.04, 0.01, 0.0])
    rotation = quaternion_to_matrix(quaternion_from_rotation_vector(np.array([0.0, 0.0, 1.3])))
    commands = np.zeros(20)
    commands[15:20] = [40.0, 0.0, 0.6, -0.8, 15.0]
    expected = wrench_model.sphere_wrench(
        position - TANK_SOURCES[3], [0.0, 0.6, -0.8], 40.0, 0.02, 5.8e7, coefficients="fea"
    )
    np.testing.assert_allclose(model.wrench(position, rotation, commands), expected, rtol=1e-12)


def _scale_by_object_wrench(body):
    """sqrt(F_rms T_rms) at the workspace centre over 4 sources x 32 axes, via ObjectWrenchModel."""
    k = np.arange(32) + 0.5
    polar, azimuth = np.arccos(1 - 2 * k / 32), np.pi * (1 + 5**0.5) * k
    axes = np.column_stack(
        [np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)]
    )
    model = ObjectWrenchModel(body, TANK_SOURCES, "fea")
    forces, torques = [], []
    for source in range(4):
        for axis in axes:
            commands = np.zeros(20)
            commands[5 * source : 5 * source + 5] = [1.0, *axis, 15.0]
            w = model.wrench(np.zeros(3), np.eye(3), commands)
            forces.append(w[:3] @ w[:3])
            torques.append(w[3:] @ w[3:])
    return math.sqrt(math.sqrt(np.mean(forces)) * math.sqrt(np.mean(torques)))


def test_calibration_matches_the_equal_volume_sphere_and_plain_lattices_are_weaker():
    calibrated = lib.copper_cuboid()
    plain = lib.copper_cuboid(calibrated=False)
    reference = RigidObject("ref", (Sphere.of("copper", (3 * 3.2e-5 / (4 * math.pi)) ** (1 / 3)),))
    target = _scale_by_object_wrench(reference)
    assert _scale_by_object_wrench(calibrated) == pytest.approx(target, rel=1e-6)
    # Isolated r = 10 mm spheres feel far less than the solid they stand for (module doc).
    assert _scale_by_object_wrench(plain) < 0.2 * target
    assert all(s.conductivity == 5.8e7 for s in plain.spheres)
    assert all(s.conductivity > 5.8e7 for s in calibrated.spheres)
    # The thin-walled box's uncalibrated walls conduct t / pitch of aluminium's sigma.
    box = lib.library_object("aluminum_box_uncalibrated")
    assert box.spheres[0].conductivity == pytest.approx(2.5e7 * 0.0015 / 0.01)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="name"):
        lib.library_object("iron_box")
    with pytest.raises(ValueError, match="length"):
        lib.aluminum_cylinder(diameter=0.03, length=0.05)
    with pytest.raises(ValueError, match="spacing"):
        lib.aluminum_extrusions(width=0.015, spacing=0.01)
    with pytest.raises(ValueError, match="radius_range"):
        lib.copper_scrap(radius_range=(0.01, 0.004))


def test_scenario_library_shape_builds_the_object_with_the_raft():
    scenario = load_scenario(
        "square_copper_tank",
        scenario_text="object: {shape: !Library {name: aluminum_extrusions}, truth_model: fea}",
    )
    body = rigid_object(scenario)
    bars = lib.aluminum_extrusions()
    assert len(body.spheres) == 12
    np.testing.assert_allclose(
        body.mass_matrix_diagonal, bars.mass_matrix_diagonal + RAFT_MASS_MATRIX_DIAGONAL
    )
    box = rigid_object(
        load_scenario(
            "square_copper_tank",
            scenario_text="object: {shape: !Library {name: aluminium_box}, in_raft: false, "
            "truth_model: fea}",
        )
    )
    assert len(box.spheres) == 148
    with pytest.raises(ScenarioError, match=r"object\.shape\.name: must be one of"):
        load_scenario("square_copper_tank", scenario_text="object: {shape: !Library {name: rock}}")
    # the default (exact) truth solves the real shape by its shipped FEM response
    exact_scenario = load_scenario(
        "square_copper_tank", scenario_text="object: {shape: !Library {name: copper_cuboid}}"
    )
    assert exact_scenario.object.truth_model == "exact"
    world = ObjectWrenchModel(
        lib.library_object("copper_cuboid"),
        [[0.1, 0.1, -0.08]],
        "exact",
        library_name="copper_cuboid",
    )
    assert np.linalg.norm(world.wrench(np.zeros(3), np.eye(3), [40.0, 0, 0, 1, 15.0])) > 0
    # an iron insert exists only in the exact world: the other truths refuse it by name
    with pytest.raises(ScenarioError, match="object.truth_model: .*iron insert"):
        load_scenario(
            "square_copper_tank",
            scenario_text="object: {shape: !Library {name: aluminum_box_iron_40g}, "
            "truth_model: fea}",
        )
