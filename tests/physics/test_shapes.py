"""Shape specs: validation names the field; mass properties against closed forms and the library."""

import numpy as np
import pytest

from eddy_drake.physics import object_library, objects, shapes


def test_errors_name_the_bad_field():
    with pytest.raises(ValueError, match=r"shape\.kind"):
        shapes.normalize_shape({"kind": "torus"})
    with pytest.raises(ValueError, match=r"shape\.size\[1\]"):
        shapes.normalize_shape({"kind": "box", "size": [0.1, -0.1, 0.1]})
    with pytest.raises(ValueError, match=r"shape\.parts\[1\]\.shape\.radius"):
        shapes.normalize_shape(
            {
                "kind": "union",
                "parts": [
                    {"shape": {"kind": "sphere", "radius": 0.01}},
                    {"shape": {"kind": "sphere"}},
                ],
            }
        )
    with pytest.raises(ValueError, match=r"shape\.wall_thickness"):
        shapes.normalize_shape(
            {"kind": "open_box", "size": [0.02, 0.02, 0.02], "wall_thickness": 0.011}
        )
    with pytest.raises(ValueError, match=r"shape\.inserts\[0\]\.mu_r"):
        shapes.normalize_shape(
            {
                "kind": "sphere",
                "radius": 0.02,
                "inserts": [{"shape": {"kind": "sphere", "radius": 0.005}, "mu_r": -3}],
            }
        )
    with pytest.raises(ValueError, match=r"shape: unknown field"):
        shapes.normalize_shape({"kind": "sphere", "radius": 0.02, "colour": "red"})
    with pytest.raises(ValueError, match=r"shape\.axis"):
        shapes.normalize_shape({"kind": "cylinder", "radius": 0.01, "length": 0.02, "axis": "w"})


def test_volumes_against_closed_forms():
    assert shapes.volume({"kind": "sphere", "radius": 0.02}) == pytest.approx(4 / 3 * np.pi * 8e-6)
    cylinder = {"kind": "cylinder", "radius": 0.01, "length": 0.05, "axis": "y"}
    assert shapes.volume(cylinder) == pytest.approx(np.pi * 1e-4 * 0.05)
    frame = {"kind": "square_frame", "side": 0.1, "bar_width": 0.01}
    assert shapes.volume(frame) == pytest.approx(4 * 0.1 * 0.01 * 0.01)  # centre-line length x area
    box = {"kind": "open_box", "size": [0.08, 0.06, 0.04], "wall_thickness": 0.002}
    plates = 0.08 * 0.06 * 0.002 + 2 * 0.002 * 0.06 * 0.038 + 2 * 0.076 * 0.002 * 0.038
    assert shapes.volume(box) == pytest.approx(plates)


def test_rotated_union_moves_the_inertia():
    # A cylinder along x is a cylinder along z rotated by pitch 90 deg.
    along_x = {"kind": "cylinder", "radius": 0.01, "length": 0.08, "axis": "x"}
    rotated = {
        "kind": "union",
        "parts": [
            {"shape": {"kind": "cylinder", "radius": 0.01, "length": 0.08}, "rpy_deg": [0, 90, 0]}
        ],
    }
    a = shapes.mass_properties(along_x, 1000.0)["inertia"]
    b = shapes.mass_properties(rotated, 1000.0)["inertia"]
    np.testing.assert_allclose(a, b, atol=1e-15)
    assert a[0, 0] < a[1, 1]  # the axial moment is the smaller one for a long cylinder
    # Two offset spheres: the parallel-axis theorem.
    pair = {
        "kind": "union",
        "parts": [
            {"shape": {"kind": "sphere", "radius": 0.01}, "offset": [0.03, 0.0, 0.0]},
            {"shape": {"kind": "sphere", "radius": 0.01}, "offset": [-0.03, 0.0, 0.0]},
        ],
    }
    props = shapes.mass_properties(pair, 1000.0)
    m = 1000.0 * 4 / 3 * np.pi * 1e-6
    assert props["inertia"][2, 2] == pytest.approx(2 * (0.4 * m * 1e-4 + m * 0.03**2))
    np.testing.assert_allclose(props["com"], 0.0, atol=1e-15)


@pytest.mark.parametrize(
    "name",
    ["copper_cuboid", "aluminum_cylinder", "aluminum_structure", "aluminum_extrusions"],
)
def test_library_shapes_match_the_library_mass_matrices(name):
    # object_library computes these solids' mass matrices by closed forms of its own.
    expected = object_library.library_object(name).mass_matrix_diagonal
    np.testing.assert_allclose(
        object_library.library_mass_matrix_diagonal(name), expected, rtol=1e-3
    )


def test_library_box_com_at_origin_and_iron_inserts():
    for name in ("aluminum_box", "aluminum_box_iron_12g", "aluminum_box_iron_40g"):
        spec = object_library.library_shape(name)
        props = shapes.mass_properties(spec, objects.material("aluminum").density)
        np.testing.assert_allclose(props["com"], 0.0, atol=1e-12)
    props = shapes.mass_properties(object_library.library_shape("aluminum_box_iron_40g"), 2700.0)
    assert props["mass"] - props["conductor_mass"] == pytest.approx(0.040, rel=1e-9)
    # The thin shell: object_library's plate approximation ignores edge overlaps (O(t^2)).
    lib = object_library.library_object("aluminum_box").mass_matrix_diagonal
    ours = object_library.library_mass_matrix_diagonal("aluminum_box")
    np.testing.assert_allclose(ours, lib, rtol=0.08)


def test_visual_primitives_cover_the_volume():
    # Drawn pieces do not overlap, so their volumes add up to the solid's.
    for name in object_library.library_shape_names():
        spec = object_library.library_shape(name)
        drawn = 0.0
        for item in shapes.visual_primitives(spec):
            if item["role"] != "conductor":
                continue
            if item["kind"] == "box":
                drawn += np.prod(item["size"])
            elif item["kind"] == "sphere":
                drawn += 4 / 3 * np.pi * item["radius"] ** 3
            else:
                drawn += np.pi * item["radius"] ** 2 * item["length"]
            rotation = item["rotation"]
            np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
        assert drawn == pytest.approx(shapes.volume(spec), rel=1e-9), name
    cylinder = shapes.visual_primitives(object_library.library_shape("aluminum_cylinder"))[0]
    np.testing.assert_allclose(cylinder["rotation"][:, 2], [1, 0, 0], atol=1e-12)  # along x


def test_shape_hash_is_stable_and_sensitive():
    a = shapes.shape_hash({"kind": "box", "size": [0.01, 0.02, 0.03]})
    assert a == shapes.shape_hash({"kind": "box", "size": (0.01, 0.02, 0.03)})
    assert a != shapes.shape_hash({"kind": "box", "size": [0.01, 0.02, 0.031]})


def test_contains_knows_walls_holes_and_inserts():
    frame = {"kind": "square_frame", "side": 0.1, "bar_width": 0.01}
    points = np.array([[0.05, 0.0, 0.0], [0.0, 0.0, 0.0], [0.07, 0.0, 0.0], [0.05, 0.0, 0.006]])
    np.testing.assert_array_equal(shapes.contains(frame, points), [True, False, False, False])
    np.testing.assert_array_equal(
        shapes.contains(frame, points, fill_loops=True), [True, True, False, False]
    )
    cup = {"kind": "open_box", "size": [0.08, 0.08, 0.04], "wall_thickness": 0.002}
    inside = np.array([[0.0, 0.0, -0.0195], [0.0395, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.03]])
    np.testing.assert_array_equal(shapes.contains(cup, inside), [True, True, False, False])
    iron = object_library.library_shape("aluminum_box_iron_40g")
    slab = np.array([iron["inserts"][0]["offset"]])
    assert not shapes.contains(iron, slab)[0]
    assert shapes.contains(iron, slab, include_inserts=True)[0]
