"""The 3D view draws each material of an assembly in its own colour, iron inserts in iron's.

Copper and aluminium parts take their materials' colours; two parts of one material share one;
an iron insert is drawn dark whatever it sits in; a part of a conductivity that is no named
material's gets a colour of its own.
"""

from eddy_drake.diagrams import scene_geometry
from eddy_drake.physics import shapes
from eddy_drake.scenario.loading import load_scenario

ASSEMBLY = """
object:
  shape: !Assembly
    parts:
      - shape: !Box {size: [0.03, 0.015, 0.01], material: copper}
        offset: [-0.015, 0.0, 0.0]
      - shape: !Box {size: [0.03, 0.015, 0.01], material: aluminum}
        offset: [0.015, 0.0, 0.0]
      - shape: !Cylinder {radius: 0.005, length: 0.01, axis: z, material: copper}
        offset: [0.0, 0.02, 0.0]
  truth_model: exact
"""


def _rgba(color):
    return (color.r(), color.g(), color.b(), color.a())


def test_each_material_of_an_assembly_has_its_own_colour():
    scenario = load_scenario("square_copper_tank", scenario_text=ASSEMBLY)
    prims = [p for p in scene_geometry.object_primitives(scenario) if p.name != "raft"]
    copper = _rgba(scene_geometry._MATERIAL_COLORS["copper"])
    aluminium = _rgba(scene_geometry._MATERIAL_COLORS["aluminum"])
    assert [_rgba(p.color) for p in prims] == [copper, aluminium, copper]
    assert copper != aluminium


def test_an_insert_is_iron_and_an_unnamed_conductivity_gets_its_own_colour():
    spec = {
        "kind": "union",
        "parts": [
            {"shape": {"kind": "box", "size": [0.02, 0.02, 0.01]}},
            {
                "shape": {"kind": "box", "size": [0.02, 0.02, 0.01], "conductivity": 1.0e6},
                "offset": [0.02, 0.0, 0.0],
            },
        ],
        "inserts": [
            {"shape": {"kind": "box", "size": [0.01, 0.01, 0.004]}, "offset": [0, 0, 0.007]}
        ],
    }
    items = shapes.visual_primitives(spec)
    assert [item["conductivity"] for item in items] == [None, 1.0e6, None]
    object_color = scene_geometry._MATERIAL_COLORS["aluminum"]
    colors = [_rgba(c) for c in scene_geometry._piece_colors(items, object_color)]
    assert colors[0] == _rgba(object_color)
    assert colors[2] == _rgba(scene_geometry.INSERT_COLOR)
    assert len(set(colors)) == 3  # the 1e6 S/m part is neither the object's nor iron's
