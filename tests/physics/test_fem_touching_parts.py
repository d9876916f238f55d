"""Touching parts of an assembly conduct into each other in the FEM: a cube cut into two halves
(the upper half turned 90 degrees about z, the same solid) answers a uniform rotating field as the
whole cube does, while the same halves 1 mm apart (two isolated conductors) answer it far more
weakly, because the currents of a field turning about x must cross the cut.  Needs ngsolve."""

import numpy as np
import pytest

from eddy_drake.physics import fem

pytest.importorskip("ngsolve")
pytestmark = pytest.mark.slow

SIGMA = 5.8e7
SIDE = 0.03


def _halves(gap: float) -> dict:
    half = {"kind": "box", "size": [SIDE, SIDE, SIDE / 2.0]}
    z = SIDE / 4.0 + gap / 2.0
    return {
        "kind": "union",
        "parts": [
            {"shape": half, "offset": [0.0, 0.0, -z]},
            {"shape": half, "offset": [0.0, 0.0, z], "rpy_deg": [0.0, 0.0, 90.0]},
        ],
    }


def _tilt_torque(shape) -> float:
    """Torque about x (N m) in a 1 mT field rotating about x at 15 Hz."""
    result = fem.response(shape, SIGMA, frequency_hz=15.0, degree=1, cache=False)
    field = 1e-3 * fem.phasors_from_rotating([1.0, 0.0, 0.0], 1.0)[0]
    return float(result.wrench_from_coefficients(result.uniform_field_coefficients(field))[3])


def test_touching_halves_conduct_as_one_cube(tmp_path, monkeypatch):
    monkeypatch.setenv("EDDY_DRAKE_FEM_CACHE", str(tmp_path))
    whole = _tilt_torque({"kind": "box", "size": [SIDE] * 3})
    touching = _tilt_torque(_halves(0.0))
    apart = _tilt_torque(_halves(0.001))
    assert whole > 0.0
    assert touching == pytest.approx(whole, rel=0.02)
    # Isolated halves: the field's y component drives currents in x-z loops that must cross the
    # cut (its z component's x-y loops do not): those loops shrink to each half's own.
    assert apart < 0.8 * whole
    assert np.isfinite([whole, touching, apart]).all()
