"""The one table of thin features (``fem.thinnest_feature``, ``fem._element_feature``), by hand.

The thinnest feature is the geometry's: a shell's and an open box's wall thickness, a solid's
smallest extent, each named by the field that sets it (inserts included, and the parts' of an
assembly).  The mesher's element size follows the conductor's thinnest feature with a wall
counted as ``WALL_ELEMENT_THICKNESSES`` thicknesses (flat elements along it), inserts excluded.
"""

import pytest

from eddy_drake.physics import fem, shapes

WALLS = fem.WALL_ELEMENT_THICKNESSES


def _normal(spec):
    return shapes.normalize_shape(spec)


@pytest.mark.parametrize(
    ("spec", "thinnest", "field", "element"),
    [
        # A thin shell: its 1 mm wall; the elements follow six walls, less than the 40 mm diameter.
        ({"kind": "sphere", "radius": 0.02, "inner_radius": 0.019}, 0.001, "inner_radius", None),
        # A thick shell: the wall (15 mm) is the thinnest, the elements follow the diameter.
        ({"kind": "sphere", "radius": 0.02, "inner_radius": 0.005}, 0.015, "inner_radius", 0.04),
        ({"kind": "sphere", "radius": 0.02}, 0.04, "radius", 0.04),
        ({"kind": "box", "size": [0.03, 0.01, 0.02]}, 0.01, "size[1]", 0.01),
        ({"kind": "cylinder", "radius": 0.01, "length": 0.005}, 0.005, "length", 0.005),
        ({"kind": "cylinder", "radius": 0.01, "length": 0.05}, 0.02, "radius", 0.02),
        (
            {"kind": "open_box", "size": [0.04, 0.04, 0.02], "wall_thickness": 0.002},
            0.002,
            "wall_thickness",
            None,
        ),
        (
            {"kind": "square_frame", "side": 0.06, "bar_width": 0.008, "bar_height": 0.005},
            0.005,
            "bar_height",
            0.005,
        ),
    ],
)
def test_each_kind_names_its_thinnest_feature(spec, thinnest, field, element):
    size, name = fem.thinnest_feature(_normal(spec))
    assert size == pytest.approx(thinnest, rel=1e-12)
    assert name == f"shape.{field}"
    expected_element = WALLS * thinnest if element is None else element
    assert fem._element_feature(_normal(spec)) == pytest.approx(expected_element, rel=1e-12)


def test_an_assembly_names_its_parts_and_inserts_count_only_for_the_check():
    bar = {"kind": "box", "size": [0.04, 0.006, 0.01]}
    shell = {"kind": "sphere", "radius": 0.01, "inner_radius": 0.009}  # a 1 mm wall
    spec = _normal(
        {
            "kind": "union",
            "parts": [
                {"shape": bar, "offset": [0.0, 0.0, 0.0]},
                {"shape": shell, "offset": [0.03, 0.0, 0.0]},
            ],
            "inserts": [
                {
                    "shape": {"kind": "sphere", "radius": 0.0004},
                    "offset": [0.0, 0.0, 0.02],
                    "mu_r": 200.0,
                }
            ],
        }
    )
    assert fem.thinnest_feature(spec) == pytest.approx((0.0008, "shape.inserts[0].shape.radius"))
    without = {k: v for k, v in spec.items() if k != "inserts"}
    assert fem.thinnest_feature(without) == pytest.approx(
        (0.001, "shape.parts[1].shape.inner_radius")
    )
    # The elements: the bar's 6 mm width against six shell walls (6 mm): the same, either one.
    assert fem._element_feature(spec) == pytest.approx(min(0.006, WALLS * 0.001), rel=1e-12)
