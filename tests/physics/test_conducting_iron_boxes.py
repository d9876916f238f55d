"""The library's iron boxes with a conducting insert (``aluminum_box_iron_12g_conducting``,
``aluminum_box_iron_40g_conducting``), each against its non-conducting twin:

* the same geometry, mass and inertia as the non-conducting box, the insert with soft iron's
  ``shapes.IRON_CONDUCTIVITY`` and ``IRON_MU_R``; the non-conducting names keep their shipped
  responses (their keys unchanged, so older results stay reproducible);
* its shipped response balances energy: in a uniform rotating field the Joule loss (now in the
  aluminium and the iron's skin) equals the torque's power tau . omega w;
* conduction adds loss: the same field dissipates more in the conducting box than in the
  non-conducting one (the iron's eddy currents), and its torque is larger by the same power;
* the world refuses the sphere truths for it, as for the other iron boxes.
"""

import numpy as np
import pytest

from eddy_drake.physics import fem, object_library, shapes
from eddy_drake.physics.world import ObjectWrenchModel

CONDUCTING = ("aluminum_box_iron_12g_conducting", "aluminum_box_iron_40g_conducting")


def _uniform_loss_and_torque(name: str, axis: np.ndarray) -> tuple[float, float]:
    shape, sigma = fem.library_conductor(name)
    result = fem.response(shape, sigma, degree=fem.world_degree(shape), progress=False)
    d = result.uniform_field_coefficients(1e-3 * fem.phasors_from_rotating(axis, 1.0)[0])
    return result.joule_loss(d), result.wrench_from_coefficients(d)[3:] @ axis


def _plain(name: str) -> str:
    return name.removesuffix(object_library.CONDUCTING_IRON_SUFFIX)


@pytest.mark.parametrize("name", CONDUCTING)
def test_the_conducting_box_is_the_plain_box_with_a_conducting_insert(name):
    conducting = object_library.library_shape(name)
    plain = object_library.library_shape(_plain(name))
    (insert,) = conducting["inserts"]
    assert insert["conductivity"] == shapes.IRON_CONDUCTIVITY == 1.0e7
    assert insert["mu_r"] == shapes.IRON_MU_R
    assert plain["inserts"][0]["conductivity"] == 0.0
    assert {**insert, "conductivity": 0.0} == plain["inserts"][0]
    assert conducting["parts"] == plain["parts"]
    np.testing.assert_array_equal(
        object_library.library_mass_matrix_diagonal(name),
        object_library.library_mass_matrix_diagonal(_plain(name)),
    )
    # The non-conducting boxes' responses are the files their results were computed with.
    for plain_name, key in (
        ("aluminum_box_iron_12g", "8db72f19444ad129164f"),
        ("aluminum_box_iron_40g", "067ea6c43f4a0f340f6d"),
    ):
        shape, sigma = fem.library_conductor(plain_name)
        assert fem.response_key(shape, sigma, 15.0, fem.world_degree(shape)) == key
        assert (fem.SHIPPED_DIR / f"{key}.npz").is_file()
    shape, sigma = fem.library_conductor(name)
    assert fem.is_shipped(shape, sigma)


@pytest.mark.parametrize("name", CONDUCTING)
@pytest.mark.parametrize("axis", np.eye(3).tolist())
def test_the_conducting_box_balances_energy_and_dissipates_more(name, axis):
    axis = np.asarray(axis)
    omega = 2.0 * np.pi * 15.0
    loss, torque = _uniform_loss_and_torque(name, axis)
    assert loss > 0.0
    assert loss == pytest.approx(torque * omega, rel=0.02)
    plain_loss, plain_torque = _uniform_loss_and_torque(_plain(name), axis)
    assert loss > plain_loss and torque > plain_torque


@pytest.mark.parametrize("name", CONDUCTING)
def test_only_the_exact_world_takes_the_conducting_box(name):
    body = object_library.library_object(name)
    with pytest.raises(ValueError, match="truth_model"):
        ObjectWrenchModel(body, [[0.0, 0.0, -0.1]], "fea", library_name=name)
