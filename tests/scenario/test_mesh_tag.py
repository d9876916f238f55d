"""The ``!Mesh`` shape tag: a relative file is relative to the scenario file, bad files are one
error naming ``object.shape.file`` (or ``.scale``), and the shape spec is the physics' mesh kind."""

import pytest

from eddy_drake.physics import shapes
from eddy_drake.scenario import loading, schema
from eddy_drake.scenario.schema import ScenarioError

trimesh = pytest.importorskip("trimesh")


@pytest.fixture()
def scenario_folder(tmp_path):
    (tmp_path / "parts").mkdir()
    trimesh.creation.box(extents=[0.03, 0.02, 0.01]).export(tmp_path / "parts" / "plate.stl")
    return tmp_path


def _scenario_file(folder, shape_text: str):
    path = folder / "mesh.yaml"
    path.write_text(f"name: mesh\nobject:\n  shape: {shape_text}\n")
    return path


def test_a_relative_file_is_relative_to_the_scenario_file(scenario_folder, tmp_path, monkeypatch):
    path = _scenario_file(scenario_folder, "!Mesh {file: parts/plate.stl, material: aluminum}")
    monkeypatch.chdir(tmp_path / "parts")  # not where the scenario is
    scenario = loading.merge_scenario_text(
        schema.Scenario(), path.read_text(), str(path), path.parent
    )
    shape = scenario.object.shape
    assert isinstance(shape, schema.Mesh)
    assert shape.file == str(scenario_folder / "parts" / "plate.stl")
    spec = shapes.normalize_shape(shape.to_shape_spec())
    assert spec["kind"] == "mesh" and spec["scale"] == 1.0
    assert shapes.volume(spec) == pytest.approx(0.03 * 0.02 * 0.01, rel=1e-6)
    # The dump writes the absolute path: it reads back the same object from anywhere.
    again = loading.merge_scenario_text(schema.Scenario(), loading.dump_scenario(scenario))
    assert again.object.shape == shape


@pytest.mark.parametrize(
    ("shape_text", "field", "words"),
    [
        ("!Mesh {file: parts/missing.stl}", "object.shape.file", "no such file"),
        ("!Mesh {file: parts/plate.ply}", "object.shape.file", "extension"),
        ("!Mesh {file: parts/plate.stl, scale: 0}", "object.shape.scale", "> 0"),
        ("!Mesh {file: parts/plate.stl, material: iron}", "object.shape.material", "one of"),
        ("!Mesh {}", "object.shape.file", "path"),
    ],
)
def test_bad_mesh_input_is_one_line_naming_the_field(scenario_folder, shape_text, field, words):
    (scenario_folder / "parts" / "plate.ply").write_text("ply\n")
    path = _scenario_file(scenario_folder, shape_text)
    with pytest.raises(ScenarioError) as info:
        loading.load_scenario(path)
    message = str(info.value)
    assert "\n" not in message
    assert f"{field}:" in message and words in message, message
