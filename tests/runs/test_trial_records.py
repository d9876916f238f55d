"""Sweep trial records are verified on every read: key and content digest (``runs.sweep``).

A bad record (truncated, garbage, another layout, another trial's file under this name, an edited
metric) is listed by ``load_records`` and ``--report`` as a bad record, never a crash, and is
recomputed on resume; random bytes never crash the reader and are always a bad record.
"""

from __future__ import annotations

import csv
import json
import shutil

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from eddy_drake.cli import main as cli
from eddy_drake.runs.sweep import (
    BAD_RECORD,
    FORMAT,
    load_records,
    parse_record,
    record_digest,
    run_sweep,
    seal_record,
    trial_path,
)
from eddy_drake.runs.sweep_spec import Trial

#: Tiny trials: 8 s of the tank task, so a sweep of several runs quickly.
TINY = "simulation: {duration_s: 8.0, log_period_s: 0.5}"
KEY = "0123456789abcdef0123"


def _trials():
    return [Trial("square_copper_tank", TINY, seed=seed, labels={"n": seed}) for seed in (0, 1)]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished two-trial sweep folder (copied by each test that spoils it)."""
    out = tmp_path_factory.mktemp("sweep") / "done"
    stats = run_sweep(_trials(), out, workers=1, progress=False)
    assert stats["done"] == 2
    return out, stats["keys"]


def _edit_metric(path, other):
    record = json.loads(path.read_text())
    name = next(k for k, v in record["result"].items() if isinstance(v, float))
    record["result"][name] = record["result"][name] * 1e6
    path.write_text(json.dumps(record))


SPOILERS = {
    "truncated": lambda path, other: path.write_bytes(path.read_bytes()[:100]),
    "garbage": lambda path, other: path.write_bytes(b"\x00\xff PK garbage"),
    "empty": lambda path, other: path.write_bytes(b""),
    "wrong schema": lambda path, other: path.write_text('{"result": {"x": 1}}'),
    "a JSON list": lambda path, other: path.write_text("[1, 2, 3]"),
    "another trial's record": lambda path, other: shutil.copyfile(other, path),
    "an edited metric": _edit_metric,
    "the earlier layout (no digest)": lambda path, other: path.write_text(
        json.dumps(
            {k: v for k, v in json.loads(path.read_text()).items() if k != "digest"}
        ).replace(f'"format": {FORMAT}', '"format": 1')
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("spoil", list(SPOILERS))
def test_a_bad_record_is_listed_reported_and_recomputed(spoil, finished, tmp_path, capsys):
    source, keys = finished
    out = tmp_path / "sweep"
    shutil.copytree(source, out)
    bad, good = trial_path(out, keys[0]), trial_path(out, keys[1])
    original = json.loads(bad.read_text())["result"]
    SPOILERS[spoil](bad, good)

    records = load_records(out)
    assert records[0]["error"].startswith(BAD_RECORD) and records[0]["result"] is None
    assert records[1]["error"] is None

    assert cli.main(["sweep", str(out), "--report"]) == 0  # never crashes
    table = capsys.readouterr().out
    assert "1 bad records" in table
    with open(out / "trials.csv") as handle:
        statuses = [row["status"] for row in csv.DictReader(handle)]
    assert statuses == [BAD_RECORD, "done"]

    stats = run_sweep(_trials(), out, workers=1, progress=False)
    assert "bad record" in capsys.readouterr().err  # reported when found
    assert stats["ran"] == 1 and stats["done"] == 2 and stats["done_before"] == 1
    again = load_records(out)
    assert [r["error"] for r in again] == [None, None]
    assert again[0]["result"] == original  # the same trial, recomputed (seeded)


def test_a_sweep_plan_that_is_not_one_is_one_line_and_exit_2(finished, tmp_path, capsys):
    source, _ = finished
    out = tmp_path / "sweep"
    shutil.copytree(source, out)
    (out / "sweep.json").write_bytes(b'{"trials": [1, 2')
    assert cli.main(["sweep", str(out), "--report"]) == 2
    err = capsys.readouterr().err.strip()
    assert "not a sweep plan" in err and "\n" not in err


def test_a_record_from_another_sweeps_folder_is_checked_before_it_is_copied(finished, tmp_path):
    source, keys = finished
    other = tmp_path / "other"
    shutil.copytree(source, other)
    _edit_metric(trial_path(other, keys[0]), None)
    stats = run_sweep(
        _trials()[:1], tmp_path / "mine", workers=1, progress=False, reuse_from=[other]
    )
    assert stats["reused"] == 0 and stats["ran"] == 1


def _sealed() -> dict:
    return seal_record(
        {
            "format": FORMAT,
            "key": KEY,
            "trial": {"scenario": "x", "seed": 0},
            "result": {"error_m": 0.125, "values": [1, 2.5]},
            "error": None,
            "timing": {"wall_s": 1.0},
        }
    )


def test_the_digest_is_the_sha256_of_the_canonical_json():
    import hashlib

    record = _sealed()
    body = {k: v for k, v in record.items() if k != "digest"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"))
    assert record["digest"] == hashlib.sha256(text.encode()).hexdigest() == record_digest(record)
    assert parse_record(json.dumps(record, indent=2).encode(), KEY) == (record, None)
    assert parse_record(json.dumps(record).encode(), "another_key")[1].startswith(
        "it is the record"
    )


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_random_bytes_are_always_a_bad_record(data):
    record, problem = parse_record(data, KEY)
    assert record is None and isinstance(problem, str) and problem


@settings(max_examples=300, deadline=None)
@given(st.recursive(st.none() | st.booleans() | st.floats() | st.text(max_size=8), lambda c: (
    st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=4)
)))  # fmt: skip
@pytest.mark.slow  # seconds of CPU: the full suite runs it, the fast tier stays short
def test_random_json_values_are_always_a_bad_record(value):
    record, problem = parse_record(json.dumps(value).encode(), KEY)
    assert record is None and problem


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_a_sealed_record_with_one_byte_changed_is_bad_or_still_the_same_record(data):
    record = _sealed()
    text = bytearray(json.dumps(record, indent=2).encode())
    where = data.draw(st.integers(0, len(text) - 1))
    text[where] = data.draw(st.integers(0, 255).filter(lambda b: b != text[where]))
    parsed, problem = parse_record(bytes(text), KEY)
    assert (parsed is None and problem) or (parsed == record and problem is None)


def test_a_sweep_json_that_is_not_a_plan_is_never_overwritten(tmp_path, capsys):
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "sweep.json").write_text('{"my": "notes"}')
    spec = tmp_path / "spec.yaml"
    spec.write_text(json.dumps({"name": "tiny", "scenario": "square_copper_tank", "seeds": 1}))
    assert cli.main(["sweep", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "not a sweep plan" in err and "\n" not in err
    assert (out / "sweep.json").read_text() == '{"my": "notes"}'
