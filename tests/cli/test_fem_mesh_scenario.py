"""``eddy-drake fem`` on the mesh scenario (``mesh_bracket_tank``) and ``--list``'s object column.

The mesh path: the shipped 15 Hz response is found (not recomputed), another frequency goes to the
solver with the bracket's mesh shape and aluminium's sigma (a stub stands in for NGSolve), and a
mesh too thin to resolve is refused in one line naming its file field.  ``--list`` names each
response's library object or shipped scenario, and a computed one by the name it was computed
under.
"""

import numpy as np
import pytest

from eddy_drake.cli import main as cli
from eddy_drake.physics import fem, object_library
from eddy_drake.scenario.loading import load_scenario

trimesh = pytest.importorskip("trimesh")

ALUMINIUM = 2.5e7


def _run(argv, capsys):
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _bracket_key(frequency_hz: float) -> str:
    shape = load_scenario("mesh_bracket_tank").object.to_shape_spec()
    return fem.response_key(shape, ALUMINIUM, frequency_hz, fem.world_degree(shape))


def test_the_mesh_scenario_is_shipped_at_15_hz_and_computed_at_another_frequency(
    cache, stub, capsys
):
    code, out, _ = _run(["fem", "mesh_bracket_tank"], capsys)
    assert code == 0 and stub.calls == []
    assert "shipped" in out and _bracket_key(15.0) in out
    code, out, _ = _run(["fem", "mesh_bracket_tank", "--frequency", "20", "--quiet"], capsys)
    assert code == 0 and stub.calls == [("mesh", ALUMINIUM, 20.0)]
    assert "computed" in out and (cache / f"{_bracket_key(20.0)}.npz").exists()


def test_a_mesh_too_thin_to_resolve_names_its_file_field(tmp_path, cache, stub, capsys):
    plate = trimesh.creation.box(extents=[0.08, 0.08, 0.0002])  # 0.2 mm thick, 57 mm radius
    path = tmp_path / "plate.stl"
    plate.export(path)
    shape_file = tmp_path / "plate.yaml"
    shape_file.write_text(f"shape: !Mesh {{file: {path}, material: aluminum}}\n")
    code, _, err = _run(["fem", str(shape_file)], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and stub.calls == []
    # The mean thickness 2 V / A of an a x a x t plate: t / (1 + 2 t / a) = 0.199 mm.
    assert "object.shape.file: 0.199 mm is thinner than the FEM mesh resolves" in err


def test_list_names_library_objects_shipped_scenarios_and_computed_names(
    tmp_path, cache, stub, capsys
):
    shape_file = tmp_path / "cylinder.yaml"
    shape_file.write_text(
        "shape: !Cylinder {radius: 0.012, length: 0.05, axis: z, material: copper}\n"
    )
    assert cli.main(["fem", str(shape_file), "--quiet"]) == 0
    capsys.readouterr()
    code, out, _ = _run(["fem", "--list"], capsys)
    assert code == 0
    lines = out.strip().splitlines()
    assert lines[0].split()[-2:] == ["object", "path"]
    # kind, sigma, f, degree, size (2 words), key, object, path, (origin)
    rows = {line.split()[6]: line.split() for line in lines[1:-1]}
    box = object_library.library_shape("aluminum_box")
    box_key = fem.response_key(box, ALUMINIUM, 15.0, fem.world_degree(box))
    assert rows[box_key][7] == "library/aluminum_box"
    assert rows[_bracket_key(15.0)][7] == "scenario/mesh_bracket_tank"
    (computed,) = [row for row in rows.values() if row[-1] == "(cache)"]
    assert computed[7] == "cylinder"  # the SHAPE.yaml's name
    assert np.all([len(row) == 10 for row in rows.values()])  # the object one word
