"""The fixtures of the ``eddy-drake fem`` tests: a user cache folder of their own, and a stub
standing in for the NGSolve solver (it records each call and returns a small valid response)."""

import numpy as np
import pytest

from eddy_drake.physics import fem


@pytest.fixture
def cache(monkeypatch, tmp_path):
    folder = tmp_path / "cache"
    monkeypatch.setenv("EDDY_DRAKE_FEM_CACHE", str(folder))
    return folder


class _StubSolver:
    calls: list = []
    shapes: list = []

    def __init__(self, shape, sigma, frequency_hz, mesh, progress=None):
        type(self).calls.append((shape["kind"], sigma, frequency_hz))
        type(self).shapes.append(shape)
        self.shape, self.sigma, self.frequency_hz = shape, sigma, frequency_hz

    def response(self, degree):
        eye = np.eye(3)[None].repeat(3, axis=0)
        metadata = {"shape": self.shape, "conductivity": self.sigma}
        return fem.Response(
            eye,
            eye,
            np.eye(3),
            degree,
            0.05,
            self.frequency_hz,
            metadata,
            np.zeros((4, 3)),
            np.eye(12, 3),
        )


@pytest.fixture
def stub(monkeypatch):
    _StubSolver.calls = []
    _StubSolver.shapes = []
    monkeypatch.setattr(fem, "Solver", _StubSolver)
    return _StubSolver
