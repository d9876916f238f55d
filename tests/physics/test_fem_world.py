"""The exact world's FEM objects from the shipped responses (numpy only, no FEM run).

Independent checks on the committed response files: energy balance (Joule loss = torque x field
rotation rate in a rotating uniform field), symmetry (a body-axis source on a symmetric body gives an
axial force), the frame's loop current (it answers only a field normal to the loop), the iron
insert's magnetic attraction, and the world's plumbing (pose, several sources, scenarios).
"""

import numpy as np
import pytest

from eddy_drake.common import rotations
from eddy_drake.physics import fem, object_library
from eddy_drake.physics.world import ObjectWrenchModel
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario

SHIPPED = list(object_library.library_shape_names())  # every library object ships its response


@pytest.fixture(autouse=True)
def no_fem_runs(monkeypatch, tmp_path):
    """Every shipped object must load from the package, never compute."""
    monkeypatch.setenv("EDDY_DRAKE_FEM_CACHE", str(tmp_path))

    def no_solver(*args, **kwargs):
        raise AssertionError("a shipped response was missing: the world tried to run the FEM")

    monkeypatch.setattr(fem, "Solver", no_solver)


def _world_response(name):
    shape, sigma = fem.library_conductor(name)
    return fem.WorldObject(shape, sigma).response_at(15.0)


def _uniform_coefficients(result, field):
    return result.uniform_field_coefficients(field)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_responses_balance_energy(name):
    assert fem.is_shipped(*fem.library_conductor(name))
    result = _world_response(name)
    omega = 2 * np.pi * 15.0
    for axis in np.eye(3):
        c = _uniform_coefficients(result, 1e-3 * fem.phasors_from_rotating(axis, 1.0)[0])
        torque = result.wrench_from_coefficients(c)[3:] @ axis
        assert torque > 0  # dragged along with the field
        assert result.joule_loss(c) == pytest.approx(torque * omega, rel=0.02)


def test_axial_source_pushes_a_cuboid_along_the_axis():
    model = ObjectWrenchModel(
        object_library.library_object("copper_cuboid"), [[0, 0, -0.08]], "exact"
    )
    w = model.wrench(np.zeros(3), np.eye(3), [40.0, 0.0, 0.0, 1.0, 15.0])
    assert w[2] > 0  # repelled from the source below
    assert w[5] > 0  # twisted with the dipole on its axis (Fig. 2)
    np.testing.assert_allclose(w[[0, 1, 3, 4]], 0.0, atol=1e-3 * np.abs(w).max())


def test_frame_loop_current_answers_only_the_normal_field():
    result = _world_response("aluminum_structure")
    tilt = result.wrench_from_coefficients(
        _uniform_coefficients(result, 1e-3 * fem.phasors_from_rotating([1, 0, 0], 1.0)[0])
    )[3]
    yaw = result.wrench_from_coefficients(
        _uniform_coefficients(result, 1e-3 * fem.phasors_from_rotating([0, 0, 1], 1.0)[0])
    )[5]
    # A field rotating about x has a component normal to the frame: the loop carries a current
    # around the window; one rotating in the frame's plane only drives eddies inside the bars.
    assert tilt > 10.0 * yaw > 0


def test_iron_insert_adds_a_magnetic_attraction():
    source = [[0.0, 0.0, -0.10]]
    command = [40.0, 1.0, 0.0, 0.0, 15.0]
    plain = ObjectWrenchModel(
        object_library.library_object("aluminum_box"), source, "exact", library_name="aluminum_box"
    )
    iron = ObjectWrenchModel(
        object_library.library_object("aluminum_box_iron_40g"),
        source,
        "exact",
        library_name="aluminum_box_iron_40g",
    )
    f_plain = plain.wrench(np.zeros(3), np.eye(3), command)[2]
    f_iron = iron.wrench(np.zeros(3), np.eye(3), command)[2]
    assert f_plain > 0  # eddy currents: repelled
    assert f_iron < f_plain  # the iron is pulled towards the source
    light = ObjectWrenchModel(
        object_library.library_object("aluminum_box_iron_12g"),
        source,
        "exact",
        library_name="aluminum_box_iron_12g",
    )
    assert f_iron < light.wrench(np.zeros(3), np.eye(3), command)[2] < f_plain
    with pytest.raises(ValueError, match="truth_model"):
        ObjectWrenchModel(
            object_library.library_object("aluminum_box_iron_40g"),
            source,
            "fea",
            library_name="aluminum_box_iron_40g",
        )


def test_world_follows_the_body_pose_and_sums_sources():
    body = object_library.library_object("aluminum_cylinder")
    sources = np.array([[0.10, 0.10, -0.08], [-0.10, 0.10, -0.08]])
    model = ObjectWrenchModel(body, sources, "exact", library_name="aluminum_cylinder")
    commands = np.array([[40.0, 0.0, 0.0, 1.0, 15.0], [30.0, 1.0, 0.0, 0.0, 15.0]])
    q = rotations.quaternion_from_yaw(0.4)
    rotation = rotations.quaternion_to_matrix(q)
    position = np.array([0.02, -0.01, 0.0])
    both = model.wrench(position, rotation, commands.reshape(-1))
    first = model.wrench(position, rotation, np.concatenate([commands[0], [0, 0, 0, 1, 15]]))
    second = model.wrench(position, rotation, np.concatenate([[0, 0, 0, 1, 15], commands[1]]))
    np.testing.assert_allclose(both, first + second, rtol=1e-12)
    # The same through the public API with phasors, source by source.
    shape, sigma = fem.library_conductor("aluminum_cylinder")
    direct = fem.object_wrench(
        shape,
        sigma,
        position,
        q,
        sources[:1],
        fem.phasors_from_rotating([0, 0, 1], 40.0),
        degree=fem.world_degree(shape),
    )
    np.testing.assert_allclose(first, direct, rtol=1e-12)


def test_world_refuses_a_source_too_close_to_fit():
    # The frame (bounding radius 78 mm) turned so that a corner points at a source 85 mm from its
    # centre: the corner is 7 mm from the point dipole; the response cannot fit that field.
    body = object_library.library_object("aluminum_structure")
    model = ObjectWrenchModel(body, [[0.085, 0.0, 0.0]], "exact", library_name="aluminum_structure")
    corner = rotations.quaternion_to_matrix(rotations.quaternion_from_yaw(np.pi / 4))
    with pytest.raises(fem.FitError, match=r"aluminum_structure.*0\.085 m"):
        model.wrench(np.zeros(3), corner, [40.0, 0.0, 0.0, 1.0, 15.0])
    # Farther away the same pose is fine, and the residual is reported.
    far = ObjectWrenchModel(body, [[0.16, 0.0, 0.0]], "exact", library_name="aluminum_structure")
    assert np.all(np.isfinite(far.wrench(np.zeros(3), corner, [40.0, 0.0, 0.0, 1.0, 15.0])))
    assert far._fem.last_residual < fem.FIT_RESIDUAL_LIMIT


def test_block_u_scenario_uses_the_solid_cube():
    scenario = load_scenario("block_u_cuboid_tank")
    assert scenario.object.truth_model == "exact"
    shape, sigma = scenario_build.world_conductor(scenario)
    assert shape == {"kind": "box", "size": [0.03, 0.03, 0.03]}
    model = ObjectWrenchModel(
        scenario_build.rigid_object(scenario),
        [[0.1, 0.1, -0.08]],
        "exact",
        conductor=(shape, sigma),
    )
    w = model.wrench(np.zeros(3), np.eye(3), [40.0, 0.0, 0.0, 1.0, 15.0])
    assert np.all(np.isfinite(w)) and np.linalg.norm(w[:3]) > 0
