"""The analysis runner's trial-log cache is sealed (key and digest) and checked on load: a bad
cached file is recomputed, never used; the sealed-file reader never raises on random bytes."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.common import runner
from eddy_drake.common import content_keys
from eddy_drake.scenario.loading import load_scenario

LOGS = {"time": np.arange(4.0), "true_state": np.ones((4, 13))}


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty log cache, and a stub simulation that returns ``LOGS`` and counts its calls."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    calls = []

    def simulate(scenario):
        calls.append(scenario)
        return {name: value.copy() for name, value in LOGS.items()}, {}, 0.0

    monkeypatch.setattr(runner, "_simulate_logs", simulate)
    monkeypatch.setattr(runner, "_LOGS", {})
    scenario = load_scenario("square_copper_tank")
    path = runner.log_cache_folder() / f"{runner.logs_key(scenario)}.npz"
    return scenario, path, calls


def _again(scenario):
    runner._LOGS.clear()  # as in a new process
    return runner.cached_logs(scenario)


def test_the_cached_logs_are_sealed_and_reused(cache):
    scenario, path, calls = cache
    _again(scenario)
    logs = _again(scenario)
    assert len(calls) == 1
    assert set(logs) == set(LOGS) and np.array_equal(logs["true_state"], LOGS["true_state"])
    with np.load(path) as data:
        assert str(data["key"]) == path.stem


def _edit(path):
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files}
    arrays["true_state"] = arrays["true_state"] * 1e6
    np.savez_compressed(path, **arrays)


def _swap(path):
    other = {name: value for name, value in LOGS.items()}
    np.savez_compressed(path, **content_keys.seal_arrays(other, "another_trial"))


@pytest.mark.parametrize(
    "spoil",
    [
        lambda path: path.write_bytes(path.read_bytes()[:200]),
        lambda path: path.write_bytes(b"garbage"),
        _edit,
        _swap,
    ],
    ids=["truncated", "garbage", "edited", "another trial's"],
)
def test_a_bad_cached_log_is_recomputed(cache, spoil):
    scenario, path, calls = cache
    _again(scenario)
    spoil(path)
    with pytest.warns(UserWarning, match="recomputing"):
        logs = _again(scenario)
    assert len(calls) == 2
    assert np.array_equal(logs["true_state"], LOGS["true_state"])
    assert content_keys.read_sealed_npz(path, path.stem)[1] is None  # replaced by a good one


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=2000))
def test_random_bytes_are_never_a_sealed_file(data):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "x.npz"
        path.write_bytes(data)
        arrays, problem = content_keys.read_sealed_npz(path, "x")
    assert arrays is None and problem
