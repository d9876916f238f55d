"""``eddy-drake fem``: precompute responses (several frequencies in one call), list the cache, and
refuse bad input with one line and exit 2.  A stub stands in for the NGSolve solver."""

import subprocess
import sys

import pytest

from eddy_drake.cli import main as cli
from eddy_drake.physics import fem

CYLINDER = "shape: !Cylinder {radius: 0.012, length: 0.05, axis: z, material: copper}\n"


def _run(argv, capsys):
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_a_shape_file_is_computed_at_each_frequency_then_found_in_the_cache(
    tmp_path, cache, stub, capsys
):
    shape_file = tmp_path / "cylinder.yaml"
    shape_file.write_text(CYLINDER)
    code, out, _ = _run(["fem", str(shape_file), "--frequency", "10", "20", "--quiet"], capsys)
    assert code == 0
    copper = 5.8e7
    assert stub.calls == [("cylinder", copper, 10.0), ("cylinder", copper, 20.0)]
    lines = out.strip().splitlines()
    assert len(lines) == 2 and all("computed" in line for line in lines)
    assert "at 10 Hz" in lines[0] and "at 20 Hz" in lines[1]
    assert len(list(cache.glob("*.npz"))) == 2
    code, out, _ = _run(["fem", str(shape_file), "--frequency", "10"], capsys)
    assert code == 0 and "cached" in out and len(stub.calls) == 2  # nothing recomputed


def test_a_scenario_defaults_to_its_frequency_and_a_shipped_response_is_not_recomputed(
    cache, stub, capsys
):
    code, out, _ = _run(["fem", "block_u_cuboid_tank"], capsys)
    assert code == 0 and stub.calls == []
    assert "at 15 Hz" in out and "shipped" in out and str(fem.SHIPPED_DIR) in out
    code, out, _ = _run(
        ["fem", "block_u_cuboid_tank", "--scenario-text", "sources: {frequency_hz: 12.5}"],
        capsys,
    )
    assert code == 0 and stub.calls == [("box", 5.8e7, 12.5)]


def test_a_sphere_has_nothing_to_precompute(cache, stub, capsys):
    code, _, err = _run(["fem", "square_copper_tank"], capsys)
    assert code == 0 and stub.calls == [] and "nothing to precompute" in err


def test_list_shows_the_shipped_responses_and_the_cache(tmp_path, cache, stub, capsys):
    shape_file = tmp_path / "cylinder.yaml"
    shape_file.write_text(CYLINDER)
    assert cli.main(["fem", str(shape_file), "--quiet"]) == 0
    (cache / "0123456789abcdef0123.npz").write_bytes(b"truncated")
    capsys.readouterr()
    code, out, _ = _run(["fem", "--list"], capsys)
    assert code == 0
    lines = out.strip().splitlines()
    assert lines[0].split()[:4] == ["kind", "sigma", "S/m", "f"]
    shipped = sorted(fem.SHIPPED_DIR.glob("*.npz"))
    for path in shipped:
        assert any(path.stem in line and "(shipped)" in line for line in lines)
    # The copper cuboid of the block U: a box, copper's sigma, 15 Hz, degree 6.
    cube = fem.response_key({"kind": "box", "size": [0.03, 0.03, 0.03]}, 5.8e7, 15.0, 6)
    (row,) = [line for line in lines if cube in line]
    assert row.split()[:4] == ["box", "5.8e+07", "15", "6"]
    computed = [line for line in lines if "(cache)" in line and "unusable" not in line]
    assert len(computed) == 1 and computed[0].split()[:3] == ["cylinder", "5.8e+07", "15"]
    assert any("0123456789abcdef0123" in line and "unusable" in line for line in lines)
    assert lines[-1].startswith(f"{len(shipped) + 2} responses")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["fem"], "fem: give SCENARIO.yaml or SHAPE.yaml"),
        (["fem", "--list", "square_copper_tank"], "--list: takes no SCENARIO"),
        (["fem", "block_u_cuboid_tank", "--frequency", "0"], "--frequency: must be finite"),
        (["fem", "no_such_scenario"], "scenario: no file 'no_such_scenario'"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_2(argv, message, cache, stub, capsys):
    code, _, err = _run(argv, capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and message in err


def test_a_bad_shape_file_names_the_field(tmp_path, cache, stub, capsys):
    shape_file = tmp_path / "bad.yaml"
    shape_file.write_text("shape: !Cylinder {radius: 0.012, length: 0.05, axis: w}\n")
    code, _, err = _run(["fem", str(shape_file)], capsys)
    assert code == 2 and "object.shape.axis" in err and str(shape_file) in err
    thin = tmp_path / "thin.yaml"
    thin.write_text("shape: !OpenBox {size: [0.08, 0.08, 0.04], wall_thickness: 0.0001}\n")
    code, _, err = _run(["fem", str(thin)], capsys)
    assert code == 2 and "shape.wall_thickness: 0.1 mm is thinner" in err and stub.calls == []


def test_missing_ngsolve_exits_2_with_the_install_hint(tmp_path, cache, monkeypatch, capsys):
    def missing(*args, **kwargs):
        raise ImportError("No module named 'ngsolve'")

    monkeypatch.setattr(fem, "Solver", missing)
    shape_file = tmp_path / "cylinder.yaml"
    shape_file.write_text(CYLINDER)
    code, _, err = _run(["fem", str(shape_file)], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "pip install -e '.[fem]'" in err


@pytest.mark.slow
def test_help_names_the_options():
    result = subprocess.run(
        [sys.executable, "-m", "eddy_drake.cli", "fem", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    for option in ("--frequency", "--list", "--quiet", "--scenario-text", "SHAPE.yaml"):
        assert option in result.stdout


def test_simulate_without_ngsolve_and_without_the_response_exits_2(
    tmp_path, cache, monkeypatch, capsys
):
    def missing(*args, **kwargs):
        raise ImportError("No module named 'ngsolve'")

    monkeypatch.setattr(fem, "Solver", missing)
    text = "object: {shape: !Cylinder {radius: 0.011, length: 0.03, axis: z, material: copper}}"
    argv = ["simulate", "square_copper_tank", "--scenario-text", text, "--out", str(tmp_path / "o")]
    code, _, err = _run([*argv, "--duration", "1"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "square_copper_tank at 15 Hz" in err and "pip install -e '.[fem]'" in err
