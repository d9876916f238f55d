"""Kernels compile one specialisation per use, whatever the caller's arrays: numba compiles again
for a read-only array, a strided view or a literal argument, and for the solvers that is a long
compile on a new machine's first run (``eddy_drake.common.kernel_arrays``)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from numba.core import types

from eddy_drake.common.kernel_arrays import kernel_array
from eddy_drake.physics import exact, objects
from eddy_drake.physics.world import ObjectWrenchModel


def _readonly(array):
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


def test_kernel_array_copies_only_what_a_kernel_would_compile_again_for():
    fresh = np.zeros((3, 2))
    assert kernel_array(fresh) is fresh
    frozen = _readonly(fresh)
    copied = kernel_array(frozen)
    assert copied is not frozen and copied.flags.writeable
    np.testing.assert_array_equal(copied, frozen)
    strided = np.arange(12.0).reshape(3, 4)[:, ::2]
    assert kernel_array(strided).flags.c_contiguous
    np.testing.assert_array_equal(kernel_array(strided), strided)
    assert kernel_array([1, 2], complex).dtype == np.complex128


def _any_literal_or_readonly(signature) -> bool:
    return any(
        isinstance(argument, types.Literal)
        or (isinstance(argument, types.Array) and not argument.mutable)
        for argument in signature
    )


SUPERPOSITION_PROBE = """
import numpy as np
from numba.core import types
from eddy_drake.control import superposition_kernels as kernels

rng = np.random.default_rng(0)
count = 2
size = 6 * count
p = rng.normal(size=(6, size, size))
p = np.ascontiguousarray(0.5 * (p + np.swapaxes(p, 1, 2)))
y = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
seeds = np.ascontiguousarray(rng.normal(size=(4, size)) * 0.3)
arguments = (p, y, seeds, count, 4, 2, 10, 5, 1e-10)
kernels.solve_hybrid(*arguments)  # lambda = 0: the power matrix made inside
kernels.solve_hybrid_with_power(*arguments, np.eye(size), 0.1)
start = 0.5 * kernels.project(seeds[0], count)
kernels.barrier_newton(p, y, start, count, 1e-2, 1e-8, 0.1, 20, 1e-12, np.eye(size), 0.1)
for name in ("solve_hybrid_with_power", "_lm_step", "_step", "_outward_normals", "_barrier_parts"):
    print(name, len(getattr(kernels, name).signatures), sum(
        isinstance(a, types.Literal) or (isinstance(a, types.Array) and not a.mutable)
        for s in getattr(kernels, name).signatures for a in s
    ))
"""


@pytest.mark.slow
def test_the_superposition_solver_compiles_one_specialisation_for_both_entry_points(tmp_path):
    # A fresh cache: kernels loaded from a filled one do not list what their callers compiled.
    environment = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    lines = subprocess.run(
        [sys.executable, "-c", SUPERPOSITION_PROBE],
        env=environment,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    counts = {lines[i]: (int(lines[i + 1]), int(lines[i + 2])) for i in range(0, len(lines), 3)}
    assert set(counts) == {
        "solve_hybrid_with_power",
        "_lm_step",
        "_step",
        "_outward_normals",
        "_barrier_parts",
    }
    for name, (signatures, literal_or_readonly) in counts.items():
        assert signatures == 1 and literal_or_readonly == 0, (name, signatures)


def test_the_exact_world_compiles_no_read_only_variant_for_frozen_inputs():
    model = ObjectWrenchModel(
        objects.single_sphere("copper", 0.02),
        np.array([[0.0, 0.0, -0.08]]),
        "exact",
        motion_induced=True,
    )
    commands = _readonly([20.0, 0.0, 1.0, 0.0, 15.0])
    wrench = model.wrench(_readonly([0.01, 0.0, 0.0]), _readonly(np.eye(3)), commands)
    spinning = model.wrench(
        _readonly([0.01, 0.0, 0.0]), _readonly(np.eye(3)), commands, _readonly([0.0, 0.0, 0.3])
    )
    assert np.isfinite(wrench).all() and np.isfinite(spinning).all()
    # The kernels Python calls (their signatures are the callers' argument types).
    for dispatcher in (exact._object_wrench_from_source, exact._object_wrench_spinning_from_source):
        assert dispatcher.signatures, dispatcher
        assert not any(_any_literal_or_readonly(s) for s in dispatcher.signatures), dispatcher
