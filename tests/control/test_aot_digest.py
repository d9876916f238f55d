"""The ahead-of-time inverse kernel is imported only after its file matches the digest setup.py
recorded beside it: a truncated, replaced or stale build falls back to the JIT with a warning (a
truncated extension, mapped by the import, would kill the process with SIGBUS)."""

from __future__ import annotations

import hashlib
import json
import shutil
import sys

import pytest

from eddy_drake.control import inverse

BUILT = inverse.aot_extension_path()
needs_build = pytest.mark.skipif(BUILT is None, reason="no ahead-of-time build in this checkout")


def _record(path, *, sha256=None, source_digest=None):
    record = {
        "sha256": sha256 or hashlib.sha256(path.read_bytes()).hexdigest(),
        "source_digest": inverse.kernel_source_digest() if source_digest is None else source_digest,
    }
    path.with_name(path.name + inverse.AOT_DIGEST_SUFFIX).write_text(json.dumps(record))


@pytest.fixture
def copy_of_build(tmp_path, monkeypatch):
    """A copy of the built module (its record written for the whole file), which the loader is
    pointed at, and no loaded module: the next kernel request checks and loads this file."""
    path = tmp_path / BUILT.name
    shutil.copyfile(BUILT, path)
    _record(path)
    monkeypatch.setattr(inverse, "aot_extension_path", lambda: path)
    monkeypatch.delitem(sys.modules, inverse.AOT_MODULE, raising=False)
    monkeypatch.setattr(inverse, "_KERNEL", None)
    monkeypatch.setattr(inverse, "kernel_origin", None)
    return path


@needs_build
def test_a_truncated_build_is_refused_before_import_and_the_jit_serves(copy_of_build, monkeypatch):
    copy_of_build.write_bytes(copy_of_build.read_bytes()[: 64 * 1024])  # record: the whole file
    assert "does not match its digest" in inverse.aot_extension_problem(copy_of_build)
    # The loader's decision is under test, not numba's compile of the fallback (the slow test in
    # test_inverse runs the compiled JIT against the default): a stand-in for the compile.
    from eddy_drake.control import inverse_kernels

    compiled = object()
    monkeypatch.setattr(inverse_kernels, "jit_solve", lambda: compiled)
    with pytest.warns(RuntimeWarning, match="does not match its digest"):
        kernel = inverse._kernel()
    assert inverse.kernel_origin == "jit" and kernel is compiled
    assert inverse.AOT_MODULE not in sys.modules  # never mapped


@needs_build
@pytest.mark.parametrize(
    ("spoil", "reason"),
    [
        (lambda path, record: record.unlink(), "no digest record"),
        (lambda path, record: record.write_bytes(b"\x00garbage"), "is unreadable"),
        (lambda path, record: record.write_text('{"sha256": 1}'), "is unreadable"),
        (lambda path, record: _record(path, source_digest=1), "another version of inverse_kernels"),
        (lambda path, record: _record(path, sha256="0" * 64), "does not match its digest"),
        (lambda path, record: path.write_bytes(b"\x7fELF" + b"\x00" * 4000), "does not match"),
    ],
    ids=["no record", "garbage record", "bad record", "stale source", "other digest", "replaced"],
)
def test_every_unverified_build_is_refused_with_a_warning(copy_of_build, spoil, reason):
    spoil(copy_of_build, copy_of_build.with_name(copy_of_build.name + inverse.AOT_DIGEST_SUFFIX))
    assert reason in inverse.aot_extension_problem(copy_of_build)
    with pytest.warns(RuntimeWarning, match=reason):
        assert inverse._verified_aot_module() is None
    assert inverse.AOT_MODULE not in sys.modules


@needs_build
def test_the_record_is_the_sha256_of_the_file_and_a_matching_copy_is_loaded(copy_of_build):
    assert inverse.aot_extension_problem(copy_of_build) is None
    module = inverse._verified_aot_module()
    assert module is not None and module.__file__ == str(copy_of_build)  # the verified file


@needs_build
def test_the_installed_build_carries_a_matching_record():
    record = BUILT.with_name(BUILT.name + inverse.AOT_DIGEST_SUFFIX)
    assert record.exists(), (
        f"{BUILT.name} has no digest record beside it: reinstall (pip install -e .)"
    )
    stored = json.loads(record.read_text())
    assert stored["sha256"] == hashlib.sha256(BUILT.read_bytes()).hexdigest()
    # A checkout whose inverse_kernels.py changed since the install holds a stale build: refused.
    stale = stored["source_digest"] != inverse.kernel_source_digest()
    expected = "it was built from another version of inverse_kernels.py" if stale else None
    assert inverse.aot_extension_problem(BUILT) == expected
