"""Several materials in one FEM object: a conductivity per part, against independent numbers.

* two separated spheres of different sigma in one object: the FEM wrench equals the sum of the
  two exact spheres (``exact``, each moved to the body origin; the spheres are far enough apart
  that their mutual induction is below the mesh's error);
* a box split into two touching halves of (numerically) different sigma equals the whole box: the
  current crosses the interface between the two regions as it would inside one conductor;
* the per-part conductivity changes the cache key only of shapes that carry it.
"""

import numpy as np
import pytest

from eddy_drake.physics import exact, fem, shapes

COPPER = 5.8e7
ALUMINUM = 3.5e7
RADIUS = 0.008
OFFSETS = ([-0.015, 0.0, 0.0], [0.015, 0.0, 0.0])


def _two_spheres():
    return {
        "kind": "union",
        "parts": [
            {"shape": {"kind": "sphere", "radius": RADIUS}, "offset": OFFSETS[0]},
            {
                "shape": {"kind": "sphere", "radius": RADIUS, "conductivity": ALUMINUM},
                "offset": OFFSETS[1],
            },
        ],
    }


def test_part_conductivity_is_validated_and_enters_the_key_only_when_given():
    plain = {"kind": "box", "size": [0.02, 0.02, 0.02]}
    assert "conductivity" not in shapes.normalize_shape(plain)
    with pytest.raises(ValueError, match=r"shape\.parts\[1\]\.shape\.conductivity"):
        shapes.normalize_shape(
            {
                "kind": "union",
                "parts": [
                    {"shape": plain},
                    {"shape": {**plain, "conductivity": -1.0}, "offset": [0.02, 0, 0]},
                ],
            }
        )
    with pytest.raises(ValueError, match=r"inserts\[0\]\.shape\.conductivity"):
        shapes.normalize_shape(
            {
                "kind": "box",
                "size": [0.03] * 3,
                "inserts": [{"shape": {**plain, "conductivity": 1}}],
            }
        )
    key = fem._cache_key(plain, COPPER, 15.0, 4, fem.DEFAULT_MESH)
    assert key == fem._cache_key(dict(plain), COPPER, 15.0, 4, fem.DEFAULT_MESH)
    carried = {**plain, "conductivity": ALUMINUM}
    assert fem._cache_key(carried, COPPER, 15.0, 4, fem.DEFAULT_MESH) != key


def test_conductor_pieces_inherit_the_enclosing_conductivity():
    shape = {
        "kind": "union",
        "conductivity": 2.0,
        "parts": [
            {"shape": {"kind": "sphere", "radius": 0.01}},
            {
                "shape": {
                    "kind": "union",
                    "parts": [{"shape": {"kind": "sphere", "radius": 0.01, "conductivity": 3.0}}],
                },
                "offset": [0.05, 0.0, 0.0],
            },
        ],
    }
    sigmas = [sigma for sigma, _, _ in shapes.conductor_pieces(shape, 1.0)]
    assert sigmas == [2.0, 3.0]
    assert [s for s, _, _ in shapes.conductor_pieces({"kind": "sphere", "radius": 1}, 1.0)] == [1.0]


def _exact_sum(sources, phasors):
    total = np.zeros(6)
    for offset, sigma in zip(OFFSETS, (COPPER, ALUMINUM), strict=True):
        w = exact.sphere_wrench_from_phasors(np.array(offset), sources, phasors, RADIUS, sigma)
        total[:3] += w[:3]
        total[3:] += w[3:] + np.cross(offset, w[:3])
    return total


@pytest.mark.slow  # one mesh and factorisation
def test_two_spheres_of_different_sigma_equal_the_two_exact_spheres():
    pytest.importorskip("ngsolve")
    solver = fem.Solver(_two_spheres(), COPPER, 15.0, fem.COARSE_MESH)
    assert solver._sigma_values == {"body": COPPER, "body1": ALUMINUM}
    sources = np.array([[0.0, -0.05, 0.01]])
    for axis in ([0.2, 0.3, 1.0], [1.0, 0.0, 0.0]):
        phasors = fem.phasors_from_rotating(axis, 40.0)
        ours = solver.direct_wrench(sources, phasors)
        expected = _exact_sum(sources, phasors)
        np.testing.assert_allclose(ours[:3], expected[:3], atol=0.015 * np.abs(expected[:3]).max())
        np.testing.assert_allclose(ours[3:], expected[3:], atol=0.015 * np.abs(expected[3:]).max())
    # The copper sphere alone would pull harder than the mixed pair's sum says: the aluminium
    # part's own sigma is in the solve, not the object's.
    all_copper = np.zeros(3)
    for offset in OFFSETS:
        all_copper += exact.sphere_wrench_from_phasors(
            np.array(offset), sources, phasors, RADIUS, COPPER
        )[:3]
    assert np.linalg.norm(ours[:3] - expected[:3]) < 0.3 * np.linalg.norm(all_copper - expected[:3])


@pytest.mark.slow  # two meshes and factorisations
def test_a_box_split_into_touching_halves_of_two_sigmas_equals_the_whole_box():
    pytest.importorskip("ngsolve")
    size = [0.03, 0.02, 0.012]
    half = {"kind": "box", "size": [0.015, 0.02, 0.012]}
    split = {
        "kind": "union",
        "parts": [
            {"shape": half, "offset": [-0.0075, 0.0, 0.0]},
            # Another region with the same physics: only the interface between them is new.
            {"shape": {**half, "conductivity": COPPER * (1 + 1e-9)}, "offset": [0.0075, 0, 0]},
        ],
    }
    whole = fem.Solver({"kind": "box", "size": size}, COPPER, 15.0, fem.COARSE_MESH)
    pieces = fem.Solver(split, COPPER, 15.0, fem.COARSE_MESH)
    assert set(pieces._sigma_values) == {"body", "body1"}
    sources = np.array([[0.004, -0.045, 0.006]])
    phasors = fem.phasors_from_rotating([0.0, 0.0, 1.0], 40.0)
    expected = whole.direct_wrench(sources, phasors)
    ours = pieces.direct_wrench(sources, phasors)
    np.testing.assert_allclose(ours, expected, atol=0.01 * np.abs(expected).max())
    # Two isolated halves (a gap) lose the loop currents that cross the middle: a different answer.
    apart = {
        "kind": "union",
        "parts": [
            {"shape": half, "offset": [-0.0085, 0.0, 0.0]},
            {"shape": half, "offset": [0.0085, 0.0, 0.0]},
        ],
    }
    isolated = fem.Solver(apart, COPPER, 15.0, fem.COARSE_MESH).direct_wrench(sources, phasors)
    assert np.linalg.norm(isolated - expected) > 5 * np.linalg.norm(ours - expected)
