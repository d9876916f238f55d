"""The shipped mesh scenario (an aluminium L-bracket from an STL in the repository): the file is
the one the generator writes, its response ships (no FEM run) and balances its energy, and the body
has the bracket's mass.  (Its few simulated seconds toward a held reference run with the other
shape scenarios, tests/scenario/test_shape_scenarios.py.)"""

import numpy as np
import pytest

from analysis.beyond import make_bracket_mesh as bracket
from eddy_drake.physics import fem, object_library, shapes
from eddy_drake.physics.objects import MATERIALS
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario

trimesh = pytest.importorskip("trimesh")

NAME = "mesh_bracket_tank"


@pytest.fixture(autouse=True)
def empty_cache(monkeypatch, tmp_path):
    """A user cache that must stay empty: the shipped response serves the run, none computed."""
    monkeypatch.setenv("EDDY_DRAKE_FEM_CACHE", str(tmp_path))
    monkeypatch.setenv("EDDY_DRAKE_MESH_CACHE", str(tmp_path.parent / "meshes"))
    yield
    assert list(tmp_path.iterdir()) == [], "the shipped scenario's response was computed"


def test_the_shipped_bracket_is_the_generated_one_with_its_mass_and_response():
    scenario = load_scenario(NAME, scenario_text="object: {in_raft: false}")
    shape, sigma = scenario_build.world_conductor(scenario)
    assert shape["kind"] == "mesh" and sigma == MATERIALS["aluminum"].conductivity
    assert fem.is_shipped(shape, sigma, scenario.sources.frequency_hz)
    _, faces = bracket.bracket_triangles()
    geometry = shapes.mesh_geometry(shapes.normalize_shape(shape))
    assert len(geometry.faces) == len(faces)
    # The volume by hand: two straight legs and the bend's quarter annulus (t x the centre line's
    # arc), times the width; the eight-segment bend is within 0.5 % of the round one.
    centre_line = bracket.HORIZONTAL_LEG + bracket.VERTICAL_LEG + 0.5 * np.pi * bracket.BEND_RADIUS
    volume = centre_line * bracket.THICKNESS * bracket.WIDTH
    assert geometry.volume == pytest.approx(volume, rel=5e-3)
    body = scenario_build.rigid_object(scenario)
    mass = MATERIALS["aluminum"].density * geometry.volume
    assert body.mass_matrix_diagonal[:3] == pytest.approx(np.full(3, mass), rel=1e-9)
    radius = object_library.equal_volume_radius(shapes.volume(scenario.object.to_shape_spec()))
    assert scenario.estimator.initial_radius == pytest.approx(radius, rel=1e-3)


def test_the_shipped_bracket_response_balances_its_energy():
    # A uniform field rotating about each body axis drags the bracket: the Joule loss equals the
    # field's work, tau . omega_hat w, and the loss is positive.
    scenario = load_scenario(NAME)
    shape, sigma = scenario_build.world_conductor(scenario)
    response = fem.response(shape, sigma, degree=fem.world_degree(shape))
    omega = 2 * np.pi * scenario.sources.frequency_hz
    for axis in np.eye(3):
        u, v = np.roll(axis, 1), np.roll(axis, 2)  # (u, v, axis) right-handed
        c = response.uniform_field_coefficients(1e-3 * (u - 1j * v))
        loss = response.joule_loss(c)
        torque = response.wrench_from_coefficients(c)[3:]
        assert loss > 0
        assert torque @ axis * omega == pytest.approx(loss, rel=0.02)
