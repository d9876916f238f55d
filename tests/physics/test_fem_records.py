"""FEM response files carry their key and the SHA-256 of their stored arrays, checked on load.

A bad shipped file (truncated, garbage, edited numbers, another object's file under this name) is
an error naming it; a bad cached file is recomputed with a warning, or, when it cannot be (no
ngsolve), an error naming it.  Hand-made bad files, no FEM solve (the solver is replaced by a stub).
"""

from __future__ import annotations

import hashlib
import shutil

import numpy as np
import pytest

from eddy_drake.physics import fem
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ

SHIPPED_DIR = fem.SHIPPED_DIR  # the package's folder (the tests point fem's elsewhere)
SHIPPED_FILES = sorted(SHIPPED_DIR.glob("*.npz"))


def _inputs(name: str):
    shape, sigma = fem.library_conductor(name)
    return shape, sigma, fem.world_degree(shape)


def _shipped_path(name: str):
    shape, sigma, degree = _inputs(name)
    name = fem.response_path_for_shipping(
        shape, sigma, DEFAULT_FREQUENCY_HZ, degree, fem.DEFAULT_MESH
    ).name
    return SHIPPED_DIR / name


def _arrays(path) -> dict:
    with np.load(path, allow_pickle=False) as data:
        return {name: data[name] for name in data.files}


def _scale_forms(path, factor=1e6):
    """The raft-into-the-wall case: the forms scaled, the key and digest left as they were."""
    arrays = _arrays(path)
    arrays["force"] = (arrays["force"] * factor).astype(arrays["force"].dtype)
    np.savez_compressed(path, **arrays)


def _swap(path, other):
    shutil.copyfile(other, path)


SPOILERS = {
    "truncated": lambda path, other: path.write_bytes(path.read_bytes()[:2000]),
    "garbage": lambda path, other: path.write_bytes(b"\x00\x01 not an npz file" * 50),
    "empty": lambda path, other: path.write_bytes(b""),
    "forms scaled by 1e6": lambda path, other: _scale_forms(path),
    "another object's response": _swap,
    "no key or digest": lambda path, other: np.savez_compressed(
        path, **{k: v for k, v in _arrays(path).items() if k not in ("key", "digest")}
    ),
}


@pytest.mark.parametrize("path", SHIPPED_FILES, ids=[p.stem for p in SHIPPED_FILES])
def test_every_shipped_response_carries_its_key_and_digest(path):
    arrays = _arrays(path)
    assert str(arrays["key"]) == path.stem
    # Independently of fem.arrays_digest's code: the same recipe, written out here.
    digest = hashlib.sha256()
    for name in sorted(n for n in arrays if n != "digest"):
        array = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}\0{array.dtype.str}\0{array.shape}\0".encode() + array.tobytes())
    assert str(arrays["digest"]) == digest.hexdigest()
    assert fem.load_response(path).degree >= 1


@pytest.fixture
def folders(tmp_path, monkeypatch):
    """Empty shipped and cache folders for fem.response to look in."""
    shipped, cache = tmp_path / "shipped", tmp_path / "cache"
    shipped.mkdir()
    cache.mkdir()
    monkeypatch.setattr(fem, "SHIPPED_DIR", shipped)
    monkeypatch.setenv("EDDY_DRAKE_FEM_CACHE", str(cache))
    return shipped, cache


def _spoiled_copy(folder, spoil: str):
    """The copper cuboid's shipped response copied into ``folder`` and spoiled by ``spoil``."""
    target = folder / _shipped_path("copper_cuboid").name
    shutil.copyfile(_shipped_path("copper_cuboid"), target)
    SPOILERS[spoil](target, _shipped_path("aluminum_cylinder"))
    return target


@pytest.mark.parametrize("spoil", list(SPOILERS))
def test_a_bad_shipped_response_is_an_error_that_names_the_file(spoil, folders, monkeypatch):
    target = _spoiled_copy(folders[0], spoil)
    monkeypatch.setattr(fem, "Solver", _no_solver)
    shape, sigma, degree = _inputs("copper_cuboid")
    with pytest.raises(fem.ResponseFileError, match=target.name):
        fem.response(shape, sigma, degree=degree)


def test_another_objects_response_under_this_name_is_refused_by_its_stored_key(folders):
    shipped, _ = folders
    target = shipped / _shipped_path("copper_cuboid").name
    shutil.copyfile(_shipped_path("aluminum_cylinder"), target)
    shape, sigma, degree = _inputs("copper_cuboid")
    with pytest.raises(fem.ResponseFileError, match="holds the arrays of key"):
        fem.response(shape, sigma, degree=degree)


def _no_solver(*args, **kwargs):
    raise AssertionError("a shipped response must not be recomputed")


class _StubSolver:
    """Stands in for the NGSolve solver: returns a known response (a 1-mode identity)."""

    calls = 0

    def __init__(self, shape, sigma, frequency_hz, mesh, progress=None):
        type(self).calls += 1

    def response(self, degree):
        eye = np.eye(3)[None].repeat(3, axis=0)
        return fem.Response(
            eye * 2.0, eye * 3.0, np.eye(3), degree, 0.05, 15.0, {}, np.zeros((4, 3)), np.eye(12, 3)
        )


@pytest.mark.parametrize("spoil", list(SPOILERS))
def test_a_bad_cached_response_is_recomputed_and_replaced(spoil, folders, monkeypatch):
    target = _spoiled_copy(folders[1], spoil)
    _StubSolver.calls = 0
    monkeypatch.setattr(fem, "Solver", _StubSolver)
    shape, sigma, degree = _inputs("copper_cuboid")
    with pytest.warns(RuntimeWarning, match="recomputing"):
        result = fem.response(shape, sigma, degree=degree)
    assert _StubSolver.calls == 1
    np.testing.assert_array_equal(result.force, 2.0 * np.eye(3)[None].repeat(3, axis=0))
    again = fem.load_response(target)  # the recomputed response replaced the bad file
    np.testing.assert_array_equal(again.torque, 3.0 * np.eye(3)[None].repeat(3, axis=0))


def test_a_bad_cached_response_without_ngsolve_is_an_error_naming_it(folders, monkeypatch):
    _, cache = folders
    target = cache / _shipped_path("copper_cuboid").name
    target.write_bytes(b"truncated")

    def missing_ngsolve(*args, **kwargs):
        raise ImportError("No module named 'ngsolve'")

    monkeypatch.setattr(fem, "Solver", missing_ngsolve)
    shape, sigma, degree = _inputs("copper_cuboid")
    with pytest.warns(RuntimeWarning), pytest.raises(fem.ResponseFileError, match=target.name):
        fem.response(shape, sigma, degree=degree)
