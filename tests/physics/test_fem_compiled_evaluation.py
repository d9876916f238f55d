"""The compiled evaluation of an FEM response (``fem_kernels``) against independent numbers: the
numpy path it fuses (a separate implementation of the same formulas, in float64 throughout) on
every library object and
on hand-made responses whose mode counts exercise the kernel's blocked and remainder loops, a
hand-made form with a closed-form wrench, and the rotating dipole's phasor against its definition
(|Re M| = |Im M| = m, Re M . Im M = 0, Re M x (-Im M) along the axis).
"""

import numpy as np
import pytest

from eddy_drake.physics import fem, fem_kernels, object_library, shapes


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
        _assert_float32_close(compiled, reference, residual, expected)


def _assert_float32_close(compiled, reference, residual, expected):
    """The kernel stores U^T and the forms in float32 (relative rounding 6e-8 per entry, sums in
    float32 lanes): each wrench component within 1e-5 of the largest (room for a CPU with fewer
    lanes), and the squared residual 1 - |d|^2 / |b|^2 (what the rounding moves; the residual is
    its square root, steep near 0) within 1e-7 (the smallest limit squared is above 1e-5)."""
    scale = np.abs(reference).max()
    np.testing.assert_allclose(compiled, reference, rtol=1e-5, atol=1e-5 * scale)
    assert residual**2 == pytest.approx(expected**2, abs=1e-7)


def _hand_made(modes_kept: int, rng, forms=None):
    """A response on a box's fit points with the first ``modes_kept`` orthonormal modes of the
    degree-2 basis (8 fields) and random Hermitian forms (or ``forms`` (6, K, K))."""
    shape = {"kind": "box", "size": [0.04, 0.03, 0.02]}
    scale = shapes.bounding_radius(shape)
    points = fem.fit_points(shape, 60)
    modes = fem.fit_modes(points, 2, scale)[:, :modes_kept]
    if forms is None:
        raw = rng.normal(size=(6, modes_kept, modes_kept))
        raw = raw + 1j * rng.normal(size=(6, modes_kept, modes_kept))
        forms = 0.5 * (raw + np.conj(np.swapaxes(raw, -1, -2)))
    loss = np.eye(modes_kept, dtype=complex)
    return fem.Response(forms[:3], forms[3:], loss, 2, scale, 15.0, {}, points, modes)


@pytest.mark.parametrize("modes_kept", [1, 2, 3, 5, 6, 7, 8])
def test_any_mode_count_evaluates_as_the_numpy_path(modes_kept):
    # K = 1..8 covers the four-row blocks of the projection with every remainder and of the
    # stacked forms (6K rows: remainder 0 or 2; the shipped responses all have K divisible by 8).
    rng = np.random.default_rng(modes_kept)
    response = _hand_made(modes_kept, rng)
    position = np.array([0.003, -0.002, 0.001])
    rotation = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    sources = np.array([[0.07, 0.02, -0.05], [-0.03, 0.08, 0.04]])
    phasors = rng.normal(size=(2, 3)) + 1j * rng.normal(size=(2, 3))
    compiled, residual = response.wrench_and_residual(position, rotation, sources, phasors)
    reference, expected = response.numpy_wrench_and_residual(position, rotation, sources, phasors)
    _assert_float32_close(compiled, reference, residual, expected)


def test_a_hand_made_form_gives_its_closed_form_wrench():
    # F_x = I, F_y = j (E_12 - E_21), tau_z = diag(1, 2, 0, ...): at the identity pose
    # f_x = 1/2 |d|^2, f_y = 1/2 Re(j (d_1 conj d_2 - d_2 conj d_1)) = Im(d_2 conj d_1),
    # tau_z = 1/2 (|d_1|^2 + 2 |d_2|^2), with d the numpy fit of the dipole's field.
    k = 5
    forms = np.zeros((6, k, k), dtype=complex)
    forms[0] = np.eye(k)
    forms[1, 0, 1], forms[1, 1, 0] = 1j, -1j
    forms[5, 0, 0], forms[5, 1, 1] = 1.0, 2.0
    response = _hand_made(k, None, forms)
    sources = np.array([[0.06, -0.01, 0.03]])
    phasors = fem.phasors_from_rotating([0.3, -0.2, 1.0], 40.0)
    field, _ = fem.dipole_fields(response.fit_points, sources, phasors)
    d, _ = response.fit(field)
    wrench, _ = response.wrench_and_residual(np.zeros(3), np.eye(3), sources, phasors)
    expected = [
        0.5 * np.vdot(d, d).real,
        (d[1] * np.conj(d[0])).imag,
        0.0,
        0.0,
        0.0,
        0.5 * (abs(d[0]) ** 2 + 2.0 * abs(d[1]) ** 2),
    ]
    np.testing.assert_allclose(wrench, expected, rtol=1e-5, atol=1e-5 * abs(expected[0]))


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


def _numpy_commands_wrench(world, position, rotation, sources, commands):
    """The sum over active sources of the numpy path's wrench of each rotating dipole alone."""
    total = np.zeros(6)
    for row, source in zip(commands.reshape(-1, 5), sources, strict=True):
        if row[0] > 0.0:
            phasor = fem.phasors_from_rotating(row[1:4], row[0])
            response = world.response_at(row[4])
            total += response.numpy_wrench_and_residual(position, rotation, [source], phasor)[0]
    return total


def test_the_commands_wrench_is_the_sum_of_each_active_source_alone():
    shape, sigma = fem.library_conductor("aluminum_cylinder")
    world = fem.WorldObject(shape, sigma)
    # A second frequency served by the same response (hand-placed): the sum runs over both.
    world._responses[20.0] = world.response_at(15.0)
    rng = np.random.default_rng(11)
    sources = np.array(
        [[0.1, 0.1, -0.08], [-0.1, 0.1, -0.08], [-0.1, -0.1, -0.08], [0.1, -0.1, -0.08]]
    )
    rotation = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    position = np.array([0.01, -0.015, 0.005])
    commands = np.zeros((4, 5))
    commands[:, 1:4] = rng.normal(size=(4, 3))
    commands[:, 0] = [30.0, 0.0, 25.0, 40.0]  # source 1 inactive
    commands[:, 4] = [15.0, 15.0, 20.0, 15.0]
    got = world.commands_wrench(position, rotation, sources, commands.reshape(-1))
    expected = _numpy_commands_wrench(world, position, rotation, sources, commands)
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-5 * np.abs(expected).max())
    commands[:, 0] = 0.0
    assert not world.commands_wrench(position, rotation, sources, commands).any()


@pytest.mark.parametrize("bad", [np.nan, 0.0, -15.0, np.inf])
def test_an_active_source_at_a_bad_frequency_is_an_error_naming_it(bad):
    shape, sigma = fem.library_conductor("copper_cuboid")
    world = fem.WorldObject(shape, sigma)
    commands = np.array([[40.0, 0.0, 0.0, 1.0, 15.0], [30.0, 1.0, 0.0, 0.0, bad]])
    with pytest.raises(ValueError, match="frequency_hz"):
        world.commands_wrench(
            np.zeros(3), np.eye(3), [[0.1, 0.0, -0.1], [0.0, 0.1, -0.1]], commands
        )


@pytest.mark.parametrize("sources", [1, 3])
def test_commands_for_another_number_of_sources_are_an_error_naming_them(sources):
    # The kernel reads one position per command row, without bounds checks: a mismatch must not
    # reach it.
    shape, sigma = fem.library_conductor("copper_cuboid")
    world = fem.WorldObject(shape, sigma)
    commands = np.array([40.0, 0.0, 0.0, 1.0, 15.0] * 2)
    positions = np.tile([0.1, 0.0, -0.1], (sources, 1))
    with pytest.raises(ValueError, match="commands: 10 values for"):
        world.commands_wrench(np.zeros(3), np.eye(3), positions, commands)
