"""Scenario loading: shipped files load, overrides merge, variants are tags, bad fields are named."""

import dataclasses
import typing

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed

from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import (
    SCENARIO_DIR,
    dump_scenario,
    load_scenario,
    merge_scenario_text,
)
from eddy_drake.scenario.schema import (
    ArucoCamera,
    Assembly,
    BlockU,
    Box,
    Cylinder,
    Equidistant,
    FerromagneticInsert,
    Library,
    ObjectConfig,
    Part,
    Regulate,
    Scenario,
    ScenarioError,
    Sphere,
    Square,
    SquareFrame,
    TankCorners,
)
from eddy_drake.scenario.tagged_yaml import _union_args

SHIPPED = sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def test_the_issue_s_scenarios_are_shipped():
    for name in [
        "square_copper_tank",
        "square_aluminum_tank",
        "block_u_cuboid_tank",
        "regulate_6dof_2_sources",
        "regulate_6dof_3_sources",
        "regulate_6dof_4_sources",
        "regulate_6dof_6_sources",
    ]:
        assert name in SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_loads_and_round_trips(name):
    scenario = load_scenario(name)
    assert scenario.name == name
    assert scenario.dof in (3, 6)
    # The resolved scenario (every variant tagged) reads back to the same scenario.
    text = dump_scenario(scenario)
    again = merge_scenario_text(Scenario(), text)
    assert dump_scenario(again) == text
    # Drake's own dump (no tag on a Union's first type) reads back the same too.
    drake_text = yaml_dump_typed(scenario)
    assert dump_scenario(merge_scenario_text(Scenario(), drake_text)) == text


def test_shipped_files_use_the_variants_they_describe():
    assert isinstance(load_scenario("block_u_cuboid_tank").object.shape, Box)
    assert isinstance(load_scenario("block_u_cuboid_tank").trajectory, BlockU)
    six = load_scenario("regulate_6dof_6_sources")
    assert isinstance(six.sources.layout, Equidistant) and six.sources.layout.count == 6
    assert isinstance(six.trajectory, Regulate)
    assert isinstance(load_scenario("square_copper_tank").sources.layout, TankCorners)


def test_default_is_the_copper_square_and_matches_the_embedded_defaults():
    loaded = load_scenario()
    assert loaded.name == "square_copper_tank"
    assert loaded.object.shape == Sphere(radius=0.02, material="copper")
    assert loaded.sources.max_dipole == 40.0 and loaded.sources.frequency_hz == 15.0
    # The YAML file and the dataclass defaults describe the same scenario.
    assert loaded == Scenario()
    assert loaded != load_scenario(scenario_text="simulator_config: {accuracy: 1.0e-5}")


def _unions(schema, seen=None):
    """Every Union-typed field of the schema tree, as (path, args, default value)."""
    seen = set() if seen is None else seen
    found = []
    for f in dataclasses.fields(schema):
        hint = typing.get_type_hints(schema)[f.name]
        default = f.default_factory() if callable(f.default_factory) else f.default
        args = tuple(a for a in _union_args(hint) if a is not type(None))
        if len(args) > 1:
            found.append((f"{schema.__name__}.{f.name}", args, default))
        for arg in args + typing.get_args(hint) + (hint,):
            if dataclasses.is_dataclass(arg) and arg not in seen:
                seen.add(arg)
                found += _unions(arg, seen)
    return found


def test_every_union_s_default_is_its_first_type():
    # Drake's dump leaves the first type's tag out; reading it back relies on this.
    unions = _unions(Scenario)
    assert {path for path, _, _ in unions} >= {
        "ObjectConfig.shape",
        "SourcesConfig.layout",
        "SensingConfig.sensor",
        "Scenario.trajectory",
        "Part.shape",
    }
    for path, args, default in unions:
        # An optional union (controller.object_shape) defaults to None, dumped as null.
        assert type(default) is args[0] or default is None, path


def test_scenario_text_overrides_the_file():
    scenario = load_scenario(
        "square_copper_tank", scenario_text="controller: {policy: wrench}\nsimulation: {seed: 7}"
    )
    assert scenario.controller.policy == "wrench"
    assert scenario.simulation.seed == 7
    assert scenario.object.shape.material == "copper"  # untouched fields keep the file's values


def test_an_untagged_override_updates_the_variant_already_there():
    six = load_scenario("regulate_6dof_4_sources", scenario_text="sources: {layout: {count: 5}}")
    assert six.sources.layout == Equidistant(count=5, distance=0.10)
    camera = load_scenario(
        "square_copper_tank",
        scenario_text=[
            "sensing: {sensor: !ArucoCamera {height_m: 0.6, marker: {id: 7}}}",
            "sensing: {sensor: {intrinsics: {focal_x: 800.0}}}",
        ],
    )
    sensor = camera.sensing.sensor
    assert isinstance(sensor, ArucoCamera)
    assert (sensor.height_m, sensor.marker.id, sensor.intrinsics.focal_x) == (0.6, 7, 800.0)
    # The same tag also updates; another tag starts from that type's defaults.
    same = load_scenario("block_u_cuboid_tank", scenario_text="trajectory: !BlockU {scale: 0.04}")
    assert same.trajectory == BlockU(scale=0.04, duration_s=4320.0)
    other = load_scenario("block_u_cuboid_tank", scenario_text="trajectory: !Square {}")
    assert other.trajectory == Square()


def test_drake_s_simulator_config_and_lcm_buses_are_in_the_scenario():
    scenario = load_scenario(
        "square_copper_tank",
        scenario_text="simulator_config: {integration_scheme: radau3}\n"
        "lcm_buses: {default: {lcm_url: 'memq://'}}",
    )
    assert scenario.simulator_config.integration_scheme == "radau3"
    assert scenario.simulator_config.max_step_size == 0.25  # the file's value is kept
    assert scenario.lcm_buses["default"].lcm_url == "memq://"


def test_assembly_of_spheres_is_their_composite():
    scenario = load_scenario(
        "regulate_6dof_2_sources",
        scenario_text="object: {shape: !Assembly {parts: ["
        "{shape: !Sphere {radius: 0.01}, offset: [0.02, 0.0, 0.0]},"
        "{shape: !Sphere {radius: 0.01, material: aluminum}, offset: [-0.02, 0.0, 0.0]}]}}",
    )
    body = scenario_build.rigid_object(scenario)
    np.testing.assert_allclose(body.offsets, [[0.02, 0.0, 0.0], [-0.02, 0.0, 0.0]])
    copper, aluminum = 8940.0, 2700.0
    masses = 4.0 / 3.0 * np.pi * 0.01**3 * np.array([copper, aluminum])
    own = 0.4 * masses * 0.01**2
    # Independent parallel-axis sum: about x only the spheres' own inertia, about y and z + m d^2.
    expected = [masses.sum()] * 3 + [own.sum()] + [(own + masses * 0.02**2).sum()] * 2
    np.testing.assert_allclose(body.mass_matrix_diagonal, expected, rtol=1e-12)


def test_object_variants_convert_to_the_shape_specs_of_eddy_drake_shapes():
    from eddy_drake.physics import object_library, shapes

    assert Sphere(radius=0.02).to_shape_spec() == {"kind": "sphere", "radius": 0.02}
    assert Box(size=[0.04, 0.04, 0.02]).to_shape_spec() == {
        "kind": "box",
        "size": [0.04, 0.04, 0.02],
    }
    obj = ObjectConfig(
        shape=Assembly(
            parts=[
                Part(SquareFrame(side=0.1, bar_width=0.01, bar_height=0.005)),
                Part(
                    Cylinder(radius=0.01, length=0.05, axis="x"),
                    offset=[0.0, 0.0, 0.01],
                    rpy_deg=[0.0, 0.0, 90.0],
                ),
            ]
        ),
        inserts=[
            FerromagneticInsert(Box(size=[0.01, 0.01, 0.002]), offset=[0.03, 0.0, 0.0], mu_r=500.0)
        ],
    )
    spec = obj.to_shape_spec()
    # The spec is what eddy_drake.physics.shapes reads: its own validation accepts it unchanged.
    assert shapes.normalize_shape(spec) == shapes.normalize_shape(shapes.normalize_shape(spec))
    normal = shapes.normalize_shape(spec)
    assert normal["kind"] == "union" and len(normal["parts"]) == 2
    assert normal["parts"][0]["shape"] == {
        "kind": "square_frame",
        "side": 0.1,
        "bar_width": 0.01,
        "bar_height": 0.005,
    }
    assert normal["parts"][1]["shape"]["axis"] == "x"
    assert normal["parts"][1]["rpy_deg"] == [0.0, 0.0, 90.0]
    assert normal["inserts"][0]["mu_r"] == 500.0 and normal["inserts"][0]["conductivity"] == 0.0
    assert obj.conductor_material() == "aluminum"
    # Library objects keep their names and give their real shapes.
    for name in ("aluminum_box", "aluminium_extrusions", "copper_scrap_uncalibrated"):
        library = ObjectConfig(shape=Library(name=name))
        assert library.to_shape_spec() == object_library.library_shape(name)
    assert ObjectConfig(shape=Library("copper_cuboid")).conductor_material() == ("copper")


def test_every_object_variant_validates_its_geometry_with_the_field_path():
    cases = {
        "!Cylinder {radius: 0.01, length: 0.05, axis: w}": "object.shape.axis",
        "!OpenBox {size: [0.04, 0.04, 0.02], wall_thickness: 0.03}": "object.shape.wall_thickness",
        "!SquareFrame {side: 0.05, bar_width: 0.06}": "object.shape.bar_width",
        "!Assembly {parts: [{shape: !Sphere {radius: 0.01}, rpy_deg: [0, 0]}]}": (
            "object.shape.parts[0].rpy_deg"
        ),
    }
    for shape, field in cases.items():
        with pytest.raises(ScenarioError, match=_literal(field)):
            load_scenario("square_copper_tank", scenario_text=f"object: {{shape: {shape}}}")


@pytest.mark.parametrize(
    "text, field",
    [
        ("controller: {policy: magic}", "controller.policy: must be one of"),
        ("controller: {perod_s: 0.1}", "controller.perod_s: unknown field"),
        ("controller: {period_s: fast}", "controller.period_s: expected a number"),
        ("object: {shape: {radius: -0.02}}", "object.shape.radius"),
        ("object: {shape: !Sphere {material: wood}}", "object.shape.material: must be one of"),
        ("object: {shape: !Potato {}}", "object.shape: unknown type !Potato (allowed: !Sphere"),
        (
            "object: {shape: !Cylinder {}, truth_model: fea}",
            "object.truth_model: 'fea' (a sphere-based truth model) cannot represent a !Cylinder",
        ),
        ("object: {inserts: [{}]}", "object.inserts: no truth model simulates a new iron"),
        ("object: {inserts: [{mu_r: 0.5}]}", "object.inserts[0].mu_r"),
        (
            "object: {shape: !Library {name: aluminum_box_iron_12g}, truth_model: fea}",
            "object.truth_model: the object 'aluminum_box_iron_12g' has an iron insert",
        ),
        ("object: {shape: !Assembly {}}", "object.shape.parts: an assembly needs"),
        ("sources: {layout: !Equidistant {count: 9}}", "sources.layout.count"),
        ("sources: {layout: {count: 4}}", "sources.layout.count: unknown field"),
        ("sources: {layout: !CustomPositions {positions: [[1, 2]]}}", "positions[0]"),
        ("estimator: {initial_radius: 0.5}", "estimator.initial_radius"),
        ("dof: 4", "dof"),
        ("sensing: {kind: lidar}", "sensing.kind: unknown field"),
        ("sensing: {sensor: {kind: lidar}}", "sensing.sensor.kind: the alternatives are YAML"),
        ("sensing: {sensor: !Lidar {}}", "sensing.sensor: unknown type !Lidar"),
        ("sensing: {sensor: !ArucoCamera {marker: {id: 99}}}", "sensing.sensor.marker.id"),
        (
            "sensing: {sensor: !ArucoCamera {marker: {dictionary: DICT_9X9}}}",
            "sensing.sensor.marker.dictionary: must be one of",
        ),
        ("sensing: {sensor: !ArucoCamera {intrinsics: {width: 8}}}", "intrinsics.width"),
        ("sensing: {sensor: !ArucoCamera {intrinsics: {center_x: 900}}}", "intrinsics.center_x"),
        ("tank: {drag: maybe}", "tank.drag"),
        ("trajectory: {half_size: 0}", "trajectory.half_size"),
        ("trajectory: !Regulate {}", "trajectory: !Regulate is the 6-DOF task"),
        ("simulator_config: {integration_scheme: magic}", "simulator_config.integration_scheme"),
        ("simulator_config: {max_step_s: 0.1}", "simulator_config.max_step_s: unknown field"),
        ("lcm_buses: {default: {url: x}}", "lcm_buses.default.url: unknown field"),
        ("sensing: {sensor: !ArucoCamera}", "--scenario-text: line 1: not valid YAML"),
        ("sensing: {sensor: !ArucoCamera 5}", "a type tag needs a mapping, e.g. `!ArucoCamera {}`"),
    ],
)
def test_bad_field_is_named(text, field):
    with pytest.raises(ScenarioError, match=_literal(field)):
        load_scenario("square_copper_tank", scenario_text=text)


def _literal(text: str) -> str:
    import re

    return re.escape(text)


def test_unknown_scenario_name_lists_the_shipped_ones():
    with pytest.raises(ScenarioError, match="square_copper_tank"):
        load_scenario("no_such_scenario")


def test_the_camera_variant_sets_the_camera_model_and_marker():
    scenario = load_scenario(
        "square_copper_tank",
        scenario_text="sensing: {sensor: !ArucoCamera {height_m: 0.7, intrinsics: {width: 800, "
        "height: 600, focal_x: 700.0, focal_y: 710.0, center_x: 401.0, center_y: 298.5}, "
        "marker: {dictionary: DICT_5X5_100, id: 42, size_m: 0.04}}}",
    )
    camera = scenario_build.pinhole_camera(scenario)
    assert (camera.width, camera.height) == (800, 600)
    np.testing.assert_allclose(camera.intrinsic_matrix, [[700, 0, 401], [0, 710, 298.5], [0, 0, 1]])
    np.testing.assert_allclose(camera.world_p_camera, [0.0, 0.0, 0.7])
    marker = scenario_build.aruco_marker(scenario)
    assert (marker.dictionary, marker.marker_id, marker.side) == ("DICT_5X5_100", 42, 0.04)
    # A !NoisyPose scenario has no camera; the rig, its emulator and replay use the default one.
    default = scenario_build.pinhole_camera(load_scenario())
    assert (default.width, default.height, default.fx) == (640, 480, 600.0)
    assert scenario_build.with_camera(load_scenario()).sensing.sensor == ArucoCamera()
