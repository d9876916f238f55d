"""Responses on first use: the progress line, the errors (ngsolve missing, a feature too thin),
nothing left behind by an interrupted solve, and keys that do not depend on a float's last bits.

A stub stands in for the NGSolve solver (its response is a known 1-mode identity) except in the
one slow test that draws the real solver's progress.
"""

import io

import numpy as np
import pytest

from eddy_drake.common.progress import ProgressLine
from eddy_drake.physics import fem

BOX = {"kind": "box", "size": [0.03, 0.03, 0.03]}


@pytest.fixture
def cache(monkeypatch, tmp_path):
    monkeypatch.setenv("EDDY_DRAKE_FEM_CACHE", str(tmp_path))
    return tmp_path


class _StubSolver:
    calls = 0
    progress = None

    def __init__(self, shape, sigma, frequency_hz, mesh, progress=None):
        type(self).calls += 1
        type(self).progress = progress

    def response(self, degree):
        eye = np.eye(3)[None].repeat(3, axis=0)
        return fem.Response(
            eye, eye, np.eye(3), degree, 0.05, 15.0, {}, np.zeros((4, 3)), np.eye(12, 3)
        )


def _tty_line():
    stream = io.StringIO()
    return ProgressLine("job", stream=stream, enabled=True), stream


def test_the_progress_line_shows_the_stage_the_bar_and_an_eta():
    line, stream = _tty_line()
    line.stage("meshing")
    assert stream.getvalue().startswith("\rjob: meshing (0:00)")
    line.step(0, 4, "field 0/4")
    line.step(1, 4, "field 1/4")
    text = stream.getvalue()
    assert "[######------------------]  25% field 1/4" in text and "ETA " in text
    line.finish("done")
    assert stream.getvalue().endswith("\n") and "\n" not in stream.getvalue()[:-1]


def test_the_progress_line_is_quiet_off_a_terminal():
    stream = io.StringIO()  # isatty() is False
    line = ProgressLine("job", stream=stream)
    line.stage("meshing")
    line.step(1, 2, "half")
    line.finish("done")
    assert stream.getvalue() == ""


def test_a_first_use_response_is_computed_once_then_read_from_the_cache(cache, monkeypatch):
    _StubSolver.calls = 0
    monkeypatch.setattr(fem, "Solver", _StubSolver)
    first = fem.response(BOX, 5.8e7, degree=2, name="cube")
    assert isinstance(_StubSolver.progress, ProgressLine)  # the default: a bar (quiet off a tty)
    again = fem.response(BOX, 5.8e7, degree=2)
    assert _StubSolver.calls == 1
    np.testing.assert_array_equal(first.force, again.force)
    assert [p.name for p in cache.iterdir()] == [f"{fem.response_key(BOX, 5.8e7, 15.0, 2)}.npz"]
    fem.response(BOX, 5.8e7, degree=3, progress=False)
    assert _StubSolver.progress is None  # asked to be quiet


def test_an_interrupted_solve_leaves_no_entry(cache, monkeypatch):
    class Interrupted(_StubSolver):
        def response(self, degree):
            raise KeyboardInterrupt

    monkeypatch.setattr(fem, "Solver", Interrupted)
    with pytest.raises(KeyboardInterrupt):
        fem.response(BOX, 5.8e7, degree=2)
    assert list(cache.iterdir()) == []
    _StubSolver.calls = 0
    monkeypatch.setattr(fem, "Solver", _StubSolver)
    fem.response(BOX, 5.8e7, degree=2)  # the next run computes it: nothing was trusted
    assert _StubSolver.calls == 1


def test_missing_ngsolve_is_one_line_with_the_install_hint(cache, monkeypatch):
    def missing(*args, **kwargs):
        raise ImportError("No module named 'ngsolve'")

    monkeypatch.setattr(fem, "Solver", missing)
    with pytest.raises(fem.FemUnavailableError) as error:
        fem.response(BOX, 5.8e7, frequency_hz=20.0, degree=2, name="my cube")
    message = str(error.value)
    assert "\n" not in message
    assert "my cube at 20 Hz" in message and "pip install -e '.[fem]'" in message
    # The world says the same when a simulation needs the response.
    world = fem.WorldObject(BOX, 5.8e7, degree=2, name="my cube")
    with pytest.raises(fem.FemUnavailableError, match="my cube at 20 Hz"):
        world.response_at(20.0)


@pytest.mark.parametrize(
    ("shape", "field"),
    [
        (
            {"kind": "open_box", "size": [0.06, 0.06, 0.03], "wall_thickness": 5e-5},
            "shape.wall_thickness: 0.05 mm is thinner",
        ),
        (
            {
                "kind": "union",
                "parts": [
                    {"shape": BOX},
                    {
                        "shape": {"kind": "square_frame", "side": 0.06, "bar_width": 1e-4},
                        "offset": [0.0, 0.0, 0.0151],
                    },
                ],
            },
            "shape.parts[1].shape.bar_width: 0.1 mm",
        ),
    ],
)
def test_a_feature_thinner_than_the_mesh_resolves_is_named(cache, monkeypatch, shape, field):
    def no_solver(*args, **kwargs):
        raise AssertionError("refused before any mesh")

    monkeypatch.setattr(fem, "Solver", no_solver)
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        fem.response(shape, 2.5e7, degree=2)


def test_library_shapes_are_resolvable():
    from eddy_drake.physics import object_library

    for name in object_library.library_shape_names():
        fem.check_resolvable(object_library.library_shape(name))


def test_the_key_does_not_depend_on_the_last_bits_of_a_float():
    nudged = {"kind": "box", "size": [0.03 * (1.0 + 1e-13), 0.03, 0.03]}
    assert fem.response_key(BOX, 5.8e7, 15.0, 6) == fem.response_key(nudged, 5.8e7, 15.0, 6)
    assert fem.response_key(BOX, 5.8e7, 15.0, 6) != fem.response_key(BOX, 5.8e7, 16.0, 6)


@pytest.mark.slow
def test_the_real_solver_draws_mesh_factorise_and_each_field(cache):
    pytest.importorskip("ngsolve")
    line, stream = _tty_line()
    sphere = {"kind": "sphere", "radius": 0.01}
    fem.response(sphere, 5.8e7, degree=1, mesh=fem.COARSE_MESH, progress=line, cache=False)
    text = stream.getvalue()
    for stage in ("meshing", "factorising", "basis field 1/3 solved", "100% basis field 3/3"):
        assert stage in text
    assert "ETA" in text and text.endswith("\n")
