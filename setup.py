"""Build hook (the metadata is in pyproject.toml): the inverse solver's kernel, ahead of time.

``eddy_drake/control/inverse_kernels.py`` is compiled with numba.pycc into the extension module
``eddy_drake.control._inverse_aot`` at install, so that the first solve of a new process loads machine
code instead of waiting for numba's JIT (and does not even import numba).  The module records the
digest of the source it was built from; ``eddy_drake.control.inverse`` uses it only when that matches, and
otherwise, or when this build is skipped or fails (no C compiler, numba without pycc), compiles the
same source with numba's JIT on the first solve.  EDDY_DRAKE_NO_AOT=1 skips it.
"""

from __future__ import annotations

import os
import sys
import tempfile

from setuptools import setup


def _inverse_kernel_extensions() -> list:
    if os.environ.get("EDDY_DRAKE_NO_AOT"):
        return []
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    # The helpers' JIT cache of this build (a build environment's numba) belongs nowhere.
    os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="eddy_drake_build_")
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pycc is "pending deprecation" since numba 0.57
            from numba.pycc import CC

        from eddy_drake.control import inverse_kernels
        from eddy_drake.control.inverse import kernel_source_digest
    except Exception as error:  # noqa: BLE001 - any failure leaves the JIT, which always works
        print(
            f"eddy_drake: not building the ahead-of-time inverse kernel ({error})", file=sys.stderr
        )
        return []
    compiler = CC("_inverse_aot", source_module="eddy_drake.control.inverse_kernels")
    compiler.export("solve", inverse_kernels.SIGNATURE)(inverse_kernels.solve_python)
    namespace: dict = {}
    exec(f"def source_digest():\n    return {kernel_source_digest()}\n", namespace)
    compiler.export("source_digest", "int64()")(namespace["source_digest"])
    extension = compiler.distutils_extension()
    extension.optional = True  # a failed compile or link leaves the JIT
    return [extension]


setup(ext_modules=_inverse_kernel_extensions())
