"""Atomic writes: the target is either the old content or the whole new content."""

import json
import os

import numpy as np
import pytest

from eddy_drake.common.atomic_io import (
    atomic_open,
    atomic_save_npz,
    atomic_write_json,
    atomic_write_text,
)


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "summary.json"
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError), atomic_open(target) as handle:
        handle.write("half of the new")
        raise RuntimeError("killed mid-write")
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["summary.json"]


def test_json_and_npz_round_trip_and_nan_is_refused(tmp_path):
    atomic_write_json(tmp_path / "a" / "r.json", {"x": 1.5})
    assert json.loads((tmp_path / "a" / "r.json").read_text()) == {"x": 1.5}
    with pytest.raises(ValueError):
        atomic_write_json(tmp_path / "bad.json", {"x": float("nan")})
    assert not (tmp_path / "bad.json").exists()
    atomic_save_npz(tmp_path / "log.npz", time=np.arange(3.0))
    np.testing.assert_array_equal(np.load(tmp_path / "log.npz")["time"], [0.0, 1.0, 2.0])


def test_mode_is_checked(tmp_path):
    with pytest.raises(ValueError, match="mode"), atomic_open(tmp_path / "x", "a"):
        pass


def test_a_result_file_gets_the_umask_permissions_not_mkstemps_0600(tmp_path):
    previous = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "view.html", "<html></html>")
    finally:
        os.umask(previous)
    assert (tmp_path / "view.html").stat().st_mode & 0o777 == 0o644
