"""Every shape tag reaches the simulated world: the exact world solves it by FEM, the body gets its
geometry's mass, centre of mass and inertia, and the sphere-based truths refuse what they cannot
represent with one line naming ``object.truth_model``.

The mass properties are checked against hand-written solid-body formulas, not the code's own sums.
"""

import numpy as np
import pytest

from eddy_drake.physics import object_library, shapes
from eddy_drake.physics.objects import MATERIALS
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError

ALUMINUM = MATERIALS["aluminum"]
BAR = [0.06, 0.015, 0.0075]
#: Two aluminium bars stacked face to face, the upper one turned 60 degrees about z.
CROSSED_BARS = (
    "object: {shape: !Assembly {parts: ["
    "{shape: !Box {size: [0.06, 0.015, 0.0075], material: aluminum}, offset: [0, 0, -0.00375]},"
    "{shape: !Box {size: [0.06, 0.015, 0.0075], material: aluminum}, offset: [0, 0, 0.00375],"
    " rpy_deg: [0, 0, 60]}]}}"
)
SHAPE_TAGS = {
    "cylinder": "object: {shape: !Cylinder {radius: 0.015, length: 0.04, axis: z}}",
    "open_box": "object: {shape: !OpenBox {size: [0.06, 0.06, 0.03], wall_thickness: 0.002}}",
    "square_frame": "object: {shape: !SquareFrame {side: 0.06, bar_width: 0.008}}",
    "union": CROSSED_BARS,
}


def _six_dof(text):
    return load_scenario("regulate_6dof_4_sources", scenario_text=text)


@pytest.mark.parametrize("kind", sorted(SHAPE_TAGS))
def test_every_shape_tag_reaches_the_fem_world(kind):
    scenario = _six_dof(SHAPE_TAGS[kind])
    shape, sigma = scenario_build.world_conductor(scenario)
    assert shape["kind"] == kind and sigma == ALUMINUM.conductivity
    body = scenario_build.rigid_object(scenario)
    # The body's one sphere is the bounding sphere: the scenario checks keep it off the sources.
    from eddy_drake.physics import shapes

    assert body.spheres[0].radius == pytest.approx(shapes.bounding_radius(shape))


@pytest.mark.parametrize("truth", ["fea", "experiment", "physics"])
@pytest.mark.parametrize("kind", sorted(SHAPE_TAGS))
def test_sphere_truths_refuse_the_shapes_they_cannot_represent(kind, truth):
    text = SHAPE_TAGS[kind][:-1] + f", truth_model: {truth}}}"
    with pytest.raises(ScenarioError) as error:
        _six_dof(text)
    message = str(error.value)
    assert "\n" not in message
    assert f"object.truth_model: {truth!r}" in message and "use truth_model: exact" in message


def test_sphere_truths_keep_their_lattices():
    # An unrotated box and a sphere: the sphere truths keep their lattice, the exact world the FEM.
    text = (
        "object: {shape: !Assembly {parts: [{shape: !Box {size: [0.02, 0.02, 0.02]}},"
        " {shape: !Sphere {radius: 0.01}, offset: [0.02, 0, 0]}]}%s}"
    )
    lattice = scenario_build.rigid_object(_six_dof(text % ", truth_model: fea"))
    assert len(lattice.spheres) == 9  # 2 x 2 x 2 spheres in the box + the sphere
    assert scenario_build.world_conductor(_six_dof(text % ", truth_model: fea")) is None
    exact = _six_dof(text % "")
    assert scenario_build.world_conductor(exact)[0]["kind"] == "union"


def test_an_assembly_of_spheres_stays_the_exact_spheres():
    text = (
        "object: {shape: !Assembly {parts: [{shape: !Sphere {radius: 0.01}, offset: [0.02, 0, 0]},"
        " {shape: !Sphere {radius: 0.01}, offset: [-0.02, 0, 0]}]}}"
    )
    scenario = _six_dof(text)
    assert scenario_build.world_conductor(scenario) is None
    assert len(scenario_build.rigid_object(scenario).spheres) == 2


def test_crossed_bars_have_the_solid_mass_properties():
    body = scenario_build.rigid_object(_six_dof(CROSSED_BARS))
    a, b, c = BAR
    mass = ALUMINUM.density * a * b * c  # one bar
    # Each bar about its own centre, own axes: m/12 diag(b^2 + c^2, a^2 + c^2, a^2 + b^2).
    own = mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    turned = np.radians(60.0)
    cos, sin = np.cos(turned), np.sin(turned)
    # The turned bar's xx, yy and xy entries: R diag R^T for a rotation about z.
    xx = own[0] * cos**2 + own[1] * sin**2
    yy = own[0] * sin**2 + own[1] * cos**2
    xy = (own[0] - own[1]) * sin * cos
    shift = mass * (c / 2.0) ** 2  # each bar's centre is c/2 above or below the origin
    expected = [2 * mass] * 3 + [
        own[0] + xx + 2 * shift,
        own[1] + yy + 2 * shift,
        2 * own[2],
    ]
    np.testing.assert_allclose(body.mass_matrix_diagonal, expected, rtol=1e-12)
    np.testing.assert_allclose(body.products_of_inertia, [xy, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(body.center_of_mass, 0.0, atol=1e-15)


def test_open_box_centre_of_mass_is_below_its_centre_and_the_raft_pulls_it_in():
    text = "object: {shape: !OpenBox {size: [0.06, 0.06, 0.03], wall_thickness: 0.002}}"
    a, c, t = 0.06, 0.03, 0.002
    outer, cavity = a * a * c, (a - 2 * t) ** 2 * (c - t)
    # The cavity (open at +z) is centred t/2 above the outer box's centre.
    com_z = -cavity * (t / 2.0) / (outer - cavity)
    body = scenario_build.rigid_object(_six_dof(text))
    np.testing.assert_allclose(body.center_of_mass, [0.0, 0.0, com_z], atol=1e-12)
    assert body.mass_matrix_diagonal[0] == pytest.approx(ALUMINUM.density * (outer - cavity))
    tank = scenario_build.rigid_object(load_scenario("square_copper_tank", scenario_text=text))
    metal = ALUMINUM.density * (outer - cavity)
    raft = 0.15  # kg, §5.1, centred on the body origin
    np.testing.assert_allclose(tank.center_of_mass[2], com_z * metal / (metal + raft), rtol=1e-12)


def test_the_equivalent_sphere_has_the_conductor_volume():
    scenario = _six_dof(SHAPE_TAGS["cylinder"])
    radius = (3.0 / 4.0 * 0.015**2 * 0.04) ** (1.0 / 3.0)  # pi r^2 l = 4/3 pi R^3
    assert object_library.equal_volume_radius(
        shapes.volume(scenario.object.to_shape_spec())
    ) == pytest.approx(radius, rel=1e-12)


@pytest.mark.parametrize(
    ("second", "overlap"),
    [
        ("{shape: !Box {size: [0.06, 0.015, 0.0075]}, rpy_deg: [0, 0, 60]}", True),
        (
            "{shape: !Box {size: [0.06, 0.015, 0.0075]}, offset: [0, 0, 0.0075], rpy_deg: [0, 0, 60]}",
            False,
        ),
        (
            "{shape: !Cylinder {radius: 0.004, length: 0.02, axis: z, material: copper}, offset: [0.02, 0, 0]}",
            True,
        ),
        (
            "{shape: !Cylinder {radius: 0.004, length: 0.02, axis: z, material: copper}, offset: [0.02, 0, 0.01375]}",
            False,
        ),
    ],
)
def test_rotated_and_curved_parts_that_share_volume_are_refused(second, overlap):
    text = f"object: {{shape: !Assembly {{parts: [{{shape: !Box {{size: {BAR}}}}}, {second}]}}}}"
    if overlap:
        with pytest.raises(ScenarioError, match=r"object\.shape\.parts\[1\]: overlaps parts\[0\]"):
            _six_dof(text)
    else:
        _six_dof(text)


def test_a_crossed_bars_station_carries_the_products_of_inertia():
    from eddy_drake.diagrams.station import MakeEddyStation

    scenario = _six_dof(CROSSED_BARS)
    body_model = scenario_build.rigid_object(scenario)
    station = MakeEddyStation(scenario)
    plant = station.GetSubsystemByName("plant")
    inertia = plant.GetBodyByName("object").default_spatial_inertia()
    rotational = inertia.CalcRotationalInertia().CopyToFullMatrix3()
    assert rotational[0, 1] == pytest.approx(body_model.products_of_inertia[0], rel=1e-12)
    assert inertia.get_mass() == pytest.approx(body_model.mass_matrix_diagonal[0])


def test_an_assembly_of_two_materials_gives_each_part_its_conductivity():
    text = (
        "object: {shape: !Assembly {parts: ["
        "{shape: !Box {size: [0.03, 0.03, 0.01], material: copper}, offset: [0, 0, -0.005]},"
        "{shape: !Cylinder {radius: 0.01, length: 0.03, axis: x, material: aluminum},"
        " offset: [0, 0, 0.01], rpy_deg: [0, 0, 45]}]}}"
    )
    scenario = _six_dof(text)
    shape, _ = scenario_build.world_conductor(scenario)
    sigmas = [part["shape"]["conductivity"] for part in shape["parts"]]
    assert sigmas == [MATERIALS["copper"].conductivity, ALUMINUM.conductivity]
    # Each part weighs its own material's density (the box below, the cylinder above the origin).
    copper = MATERIALS["copper"].density * 0.03 * 0.03 * 0.01
    aluminum = ALUMINUM.density * np.pi * 0.01**2 * 0.03
    body = scenario_build.rigid_object(scenario)
    assert body.mass_matrix_diagonal[0] == pytest.approx(copper + aluminum, rel=1e-12)
    com_z = (copper * -0.005 + aluminum * 0.01) / (copper + aluminum)
    np.testing.assert_allclose(body.center_of_mass, [0.0, 0.0, com_z], atol=1e-15)
    # One material: no per-part key (the crossed bars keep the key of their shipped response).
    single, sigma = scenario_build.world_conductor(_six_dof(CROSSED_BARS))
    assert all("conductivity" not in part["shape"] for part in single["parts"])
    from eddy_drake.physics import fem

    assert fem.is_shipped(single, sigma)
