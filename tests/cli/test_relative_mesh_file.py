"""``eddy-drake fem SHAPE.yaml`` and ``eddy-drake seed SHAPE.yaml`` take a relative ``!Mesh`` file
from the SHAPE.yaml's folder, as a scenario file does, whatever the working directory."""

import pytest

from eddy_drake.cli import main as cli
from eddy_drake.cli import seed

trimesh = pytest.importorskip("trimesh")


@pytest.fixture()
def shape_folder(tmp_path, monkeypatch):
    """A folder with parts/plate.stl and the working directory elsewhere (an empty folder)."""
    folder = tmp_path / "shapes"
    (folder / "parts").mkdir(parents=True)
    trimesh.creation.box(extents=[0.03, 0.02, 0.01]).export(folder / "parts" / "plate.stl")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    return folder


def test_fem_takes_a_relative_mesh_file_from_the_shape_files_folder(
    shape_folder, cache, stub, capsys
):
    shape_file = shape_folder / "plate.yaml"
    shape_file.write_text("shape: !Mesh {file: parts/plate.stl, material: copper}\n")
    code = cli.main(["fem", str(shape_file), "--quiet"])
    _, err = capsys.readouterr()
    assert code == 0, err
    assert stub.calls == [("mesh", 5.8e7, 15.0)]
    (solved,) = stub.shapes
    assert solved["file"] == str(shape_folder / "parts" / "plate.stl")


def test_seed_takes_a_relative_mesh_file_from_the_shape_files_folder(shape_folder):
    shape_file = shape_folder / "plate.yaml"
    shape_file.write_text("!Mesh {file: parts/plate.stl, material: aluminum}\n")
    scenario = seed._scenario(str(shape_file), None)
    assert scenario.estimator.seed_shape.file == str(shape_folder / "parts" / "plate.stl")
