"""The compiled-kernel cache lives in the user's cache folder, never beside the installed source:
numba's files in site-packages outlive ``pip uninstall`` and shadow a later editable install."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import eddy_drake

PACKAGE = Path(eddy_drake.__file__).resolve().parent

PROBE = """
import sys
import numpy as np
import numba
from eddy_drake.physics import exact
print(numba.config.CACHE_DIR)
if sys.argv[1] == "compile":
    out = np.empty(4, dtype=np.complex128)
    exact._response_factors_into(0.7 + 0.7j, out)
    print(repr(complex(out[1])))
"""


def _run(tmp_path, environment_update, action="compile"):
    environment = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    environment.update(environment_update)
    return subprocess.run(
        [sys.executable, "-c", PROBE, action],
        cwd=tmp_path,
        env=environment,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split("\n")


@pytest.mark.slow
def test_the_kernel_cache_goes_to_the_users_cache_folder(tmp_path):
    cache_home = tmp_path / "xdg"
    before = set(PACKAGE.rglob("*.nbi"))
    cache_dir, chi_1 = _run(tmp_path, {"XDG_CACHE_HOME": str(cache_home)})[:2]
    assert Path(cache_dir) == cache_home / "eddy_drake" / "numba"
    written = list(Path(cache_dir).rglob("exact._response_factors_into-*.nbi"))
    assert written, "the kernel was not cached in the user's cache folder"
    assert set(PACKAGE.rglob("*.nbi")) == before  # nothing new beside the source
    # The cached kernel still computes chi_1 = -(1/2) (j_1/j_0)(j_2/j_1) = -(1/2) j_2(z) / j_0(z),
    # against scipy's spherical Bessel functions.
    from scipy.special import spherical_jn

    z = 0.7 + 0.7j
    expected = -0.5 * spherical_jn(2, z) / spherical_jn(0, z)
    np.testing.assert_allclose(complex(chi_1), expected, rtol=1e-12)


@pytest.mark.slow
def test_a_users_numba_cache_dir_wins(tmp_path):
    chosen = tmp_path / "mine"
    cache_dir = _run(tmp_path, {"NUMBA_CACHE_DIR": str(chosen)}, action="import")[0]
    assert Path(cache_dir) == chosen
