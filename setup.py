"""Build hook (the metadata is in pyproject.toml): the inverse solver's kernel, ahead of time.

``eddy_drake/control/inverse_kernels.py`` is compiled with numba.pycc into the extension module
``eddy_drake.control._inverse_aot`` at install, so that the first solve of a new process loads machine
code instead of waiting for numba's JIT (and does not even import numba).  The module records the
digest of the source it was built from; ``eddy_drake.control.inverse`` uses it only when that matches, and
otherwise, or when this build is skipped or fails (no C compiler, numba without pycc), compiles the
same source with numba's JIT on the first solve.  EDDY_DRAKE_NO_AOT=1 skips it.

Beside each built module this writes ``<module file>.digest.json``: the SHA-256 of the module's
bytes and the source digest, which ``inverse`` checks *before* it imports the module (a truncated or
replaced file would otherwise be mapped and crash the process with SIGBUS), falling back to the JIT
with a warning when they do not match.

Why ``numba.pycc`` stays although numba deprecates it: from the ahead-of-time module a fresh
process's first solve is immediate, while numba's JIT compiles the kernel for far longer than the
solve itself from an empty cache, and still takes noticeably long to load it from a filled one (the docs' choices page has
the measurement, ``analysis/benchmarks/bench_first_solve.py`` repeats it).  A new user's first run is exactly
the empty-cache case.  pycc is optional here: once a numba without it arrives, this build says why
it skipped and the install works through the JIT, with only the first solve slower.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile

from setuptools import setup

#: The suffix of a built module's digest record (``eddy_drake.control.inverse`` reads it).
DIGEST_SUFFIX = ".digest.json"


def _build_ext_with_digest():
    """``build_ext`` that writes each built module's digest record beside it (in the build folder,
    and in the source tree for an in-place or editable build when the copy there is this build).

    Made after the extension is: ``CC.distutils_extension`` replaces setuptools' ``build_ext`` by
    numba's (which compiles the kernel's object files), and this must extend that one."""
    from setuptools.command import build_ext as build_ext_module

    class BuildExtWithDigest(build_ext_module.build_ext):
        def run(self):
            from eddy_drake.common.content_keys import file_sha256

            super().run()
            inplace = self.inplace
            try:
                for ext in self.extensions:
                    self.inplace = 0
                    regular = self.get_ext_fullpath(ext.name)
                    self.inplace = 1
                    in_source = self.get_ext_fullpath(ext.name)
                    if not os.path.exists(regular):
                        continue  # an optional extension that failed: the JIT serves
                    digest = file_sha256(regular)
                    for path in dict.fromkeys((regular, in_source)):
                        if os.path.exists(path) and file_sha256(path) == digest:
                            self._write_record(path, digest)
            finally:
                self.inplace = inplace

        @staticmethod
        def _write_record(path: str, digest: str) -> None:
            from eddy_drake.control.inverse import kernel_source_digest

            with open(path + DIGEST_SUFFIX, "w") as handle:
                json.dump({"sha256": digest, "source_digest": kernel_source_digest()}, handle)
                handle.write("\n")

        def get_outputs(self):
            outputs = super().get_outputs()
            return outputs + [
                path + DIGEST_SUFFIX for path in outputs if path.endswith((".so", ".pyd"))
            ]

    return BuildExtWithDigest


def _inverse_kernel_extensions(scratch: str) -> list:
    """The extension to build, or none; numba's temporary files of its setup go in ``scratch``."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    # numba's compiler probe (run when a CC is made) leaves a new temporary folder with its test
    # files each time: point the process's temporary folder at the scratch folder meanwhile.
    default_tempdir = tempfile.tempdir
    tempfile.tempdir = scratch
    try:
        return _make_extensions()
    finally:
        tempfile.tempdir = default_tempdir


def _make_extensions() -> list:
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


def main() -> None:
    if os.environ.get("EDDY_DRAKE_NO_AOT"):
        setup()
        return
    # Everything the hook makes outside the build tree lives in one temporary folder, removed when
    # the build (which compiles the extension) has finished: the helpers' JIT cache of this build
    # environment's numba belongs nowhere, and numba's compiler probe leaves files behind.
    scratch = tempfile.mkdtemp(prefix="eddy_drake_build_")
    previous = os.environ.get("NUMBA_CACHE_DIR")
    os.environ["NUMBA_CACHE_DIR"] = os.path.join(scratch, "numba_cache")
    try:
        extensions = _inverse_kernel_extensions(scratch)
        setup(ext_modules=extensions, cmdclass={"build_ext": _build_ext_with_digest()})
    finally:
        if previous is None:
            os.environ.pop("NUMBA_CACHE_DIR", None)
        else:
            os.environ["NUMBA_CACHE_DIR"] = previous
        shutil.rmtree(scratch, ignore_errors=True)


main()
