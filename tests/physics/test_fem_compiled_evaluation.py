"""The compiled evaluation of an FEM response (``fem_kernels``) against independent numbers: the
numpy path it fuses (a separate implementation of the same formulas), and the rotating dipole's
phasor against its definition (|Re M| = |Im M| = m, Re M . Im M = 0, Re M x (-Im M) along the axis).
"""

import numpy as np
import pytest

from eddy_drake.physics import fem, fem_kernels, object_library


@pytest.mark.parametrize("name", object_library.library_shape_names())
def test_the_compiled_wrench_equals_the_numpy_one(name):
    shape, sigma = fem.library_conductor(name)
    response = fem.WorldObject(shape, sigma).response_at(15.0)
    rng = np.random.default_rng(7)
    for sources in (1, 3):
        position = rng.normal(size=3) * 0.01
        rotation = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        directions = rng.normal(size=(sources, 3))
        placed = 0.16 * directions / np.linalg.norm(directions, axis=1, keepdims=True)
        phasors = rng.normal(size=(sources, 3)) + 1j * rng.normal(size=(sources, 3))
        compiled, residual = response.wrench_and_residual(position, rotation, placed, phasors)
        reference, expected = response.numpy_wrench_and_residual(
            position, rotation, placed, phasors
        )
        np.testing.assert_allclose(
            compiled, reference, rtol=1e-9, atol=1e-12 * np.abs(reference).max()
        )
        # sqrt(|b|^2 - |d|^2) cancels: both agree to ~1e-16 |b|^2 / residual^2 (the limit is 0.02).
        assert residual == pytest.approx(expected, abs=1e-7)


@pytest.mark.parametrize("axis", [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.95, 0.3, -0.1], [1, 2, 3]])
def test_the_rotating_phasor_turns_about_its_axis(axis):
    phasor = np.empty(3, dtype=complex)
    fem_kernels.rotating_phasor(np.asarray(axis, dtype=float), 40.0, phasor)
    u, v = phasor.real, -phasor.imag  # m(t) = Re[M e^{jwt}] = u cos wt + v sin wt
    assert np.linalg.norm(u) == pytest.approx(40.0) and np.linalg.norm(v) == pytest.approx(40.0)
    assert u @ v == pytest.approx(0.0, abs=1e-9)
    direction = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    np.testing.assert_allclose(np.cross(u, v) / 40.0**2, direction, atol=1e-12)
    np.testing.assert_allclose(phasor, fem.phasors_from_rotating(axis, 40.0)[0], atol=1e-12)


def test_a_source_inside_the_floor_acts_from_the_floor():
    # The world moves a source nearer than 1.05 x the bounding radius out to it, radially.
    shape, sigma = fem.library_conductor("copper_cuboid")
    world = fem.WorldObject(shape, sigma, residual_limit=1.0)
    floor = 1.05 * world.scale
    direction = np.array([0.6, 0.0, -0.8])
    phasor = fem.phasors_from_rotating([0.0, 0.0, 1.0], 40.0)
    inside = world.wrench(np.zeros(3), np.eye(3), [0.5 * floor * direction], phasor, 15.0)
    at_floor = world.wrench(np.zeros(3), np.eye(3), [floor * direction], phasor, 15.0)
    np.testing.assert_allclose(inside, at_floor, rtol=1e-12)
    beyond = world.wrench(np.zeros(3), np.eye(3), [1.5 * floor * direction], phasor, 15.0)
    assert np.linalg.norm(beyond[:3]) < np.linalg.norm(at_floor[:3])  # farther: weaker
