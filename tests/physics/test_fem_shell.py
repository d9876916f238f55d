"""The FEM against the hollow sphere's closed form, its energy balance, and close sources.

Independent numbers: ``exact``'s shell (its own tests check it against 60-digit Bessel cross
products and the thin-shell limit), the uniform-field Joule loss from chi_1 alone
(P = 2 pi w b^3 Im chi_1 |B|^2 / mu0), and the energy balance of the FEM's own currents (their
Joule loss against the work w . tau_source of the rotating dipole, two different integrals of the
same J).  The close-source record's answered cases against the world's residual limit.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from eddy_drake.physics import exact, fem

ng = pytest.importorskip("ngsolve")

OUTER, INNER, ALUMINIUM = 0.025, 0.023, 3.5e7
CLOSE_SOURCES = Path(__file__).parents[2] / "analysis/beyond/results/close_sources.json"


@pytest.fixture(scope="module")
def shell():
    shape = {"kind": "sphere", "radius": OUTER, "inner_radius": INNER}
    return fem.Solver(shape, ALUMINIUM, 15.0, fem.COARSE_MESH)


@pytest.mark.slow  # seconds of CPU: the full suite runs it, the fast tier stays short
def test_coarse_fem_shell_meets_the_closed_form_in_dipole_and_uniform_fields(shell):
    """A 2 mm aluminium wall (t / delta ~ 0.1) on the coarse mesh.  The tolerances (1 % for the
    dipole's wrench at 3 b, 0.3 % for the uniform-field loss) are about ten times the coarse mesh's
    errors as ``analysis.beyond.fem_validation`` measures them, and a third of the world's 3 %
    target: a regression of the shell's geometry or of the FEM shows, mesh noise does not."""
    axis = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])
    rho = np.array([3.0 * OUTER, 0.0, 0.0])
    direct = shell.direct_wrench(-rho[None, :], fem.phasors_from_rotating(axis, 40.0))
    reference = exact.sphere_wrench(rho, axis, 40.0, OUTER, ALUMINIUM, inner_radius=INNER)
    for part in (slice(0, 3), slice(3, 6)):
        error = np.linalg.norm(direct[part] - reference[part]) / np.linalg.norm(reference[part])
        assert error < 0.01
    result = shell.response(2)
    field = 1e-3
    loss = result.joule_loss(result.uniform_field_coefficients([0.0, 0.0, field]))
    chi_1 = exact.response_factors(1, OUTER, ALUMINIUM, 15.0, inner_radius=INNER)[1]
    closed_form = 2.0 * np.pi * (2.0 * np.pi * 15.0) * OUTER**3 * chi_1.imag * field**2 / fem.MU0
    assert loss == pytest.approx(closed_form, rel=3e-3)


@pytest.mark.slow
def test_energy_balance_of_the_coarse_shell(shell):
    """Joule loss 1/2 int |J|^2 / sigma against w axis . tau_source (the body's torque about the
    rotating dipole): equal in the continuum (``analysis.beyond.fem_validation``'s docstring
    derives it); on a mesh they differ by the discrete current's departure from div J = 0 and
    J . n = 0.  The tolerance, 1e-3, is about ten times the coarse mesh's measured mismatch."""
    source = np.array([0.02, -0.03, 0.025])
    axis = np.array([0.2, 0.9, -0.4]) / np.linalg.norm([0.2, 0.9, -0.4])
    wrench, joule = shell.direct_wrench_and_loss(
        source[None, :], fem.phasors_from_rotating(axis, 40.0)
    )
    work = 2.0 * np.pi * 15.0 * axis @ (wrench[3:] - np.cross(source, wrench[:3]))
    assert joule > 0.0
    assert abs(joule - work) / joule < 1e-3


def test_every_answered_close_source_case_is_within_three_percent():
    """The record of ``analysis.beyond.close_sources`` (fitted against direct, same mesh, sources
    from 1.06 to 1.6 bounding radii along 26 directions of every shipped shape and the frame):
    every case whose fit residual the world accepts (``fem.fit_residual_limit`` of that object)
    is within 3 %, and the measured objects' limits are the ones the world uses."""
    record = json.loads(CLOSE_SOURCES.read_text())["objects"]
    answered = []
    for name, data in record.items():
        shape = data["shape"]
        limit = fem.fit_residual_limit(shape, name if name in fem.FIT_RESIDUAL_LIMITS else None)
        answered += [
            max(row["force_error"], row["torque_error"])
            for row in data["rows"]
            if row["residual"] <= limit
        ]
    assert len(answered) > 300
    assert max(answered) <= 0.03
    for name in fem.FIT_RESIDUAL_LIMITS:
        assert name in record


@pytest.mark.slow  # the frame's response (its world degree) and a direct solve, coarse mesh
def test_the_frame_with_a_source_below_its_corner_raises_or_is_within_three_percent(
    tmp_path, monkeypatch
):
    """The closed copper square frame (50 mm, 8 x 6 mm bars) and a source 45 mm below its corner:
    the world answers within 3 % of the direct solve on the same mesh, or raises ``FitError``."""
    monkeypatch.setenv("EDDY_DRAKE_FEM_CACHE", str(tmp_path))
    frame = {"kind": "square_frame", "side": 0.05, "bar_width": 0.008, "bar_height": 0.006}
    copper = 5.8e7
    source = np.array([[0.029, 0.029, -0.045]])
    phasor = fem.phasors_from_rotating(np.array([1.0, 0.0, 0.0]), 40.0)
    world = fem.WorldObject(frame, copper, mesh=fem.COARSE_MESH)
    direct = fem.Solver(frame, copper, 15.0, fem.COARSE_MESH).direct_wrench(source, phasor)
    try:
        answer = world.wrench(np.zeros(3), np.eye(3), source, phasor, 15.0)
    except fem.FitError as error:
        assert "0.061 m from the body origin" in str(error)  # names the source's distance
        return
    for part in (slice(0, 3), slice(3, 6)):
        error = np.linalg.norm(answer[part] - direct[part]) / np.linalg.norm(direct[part])
        assert error <= 0.03
