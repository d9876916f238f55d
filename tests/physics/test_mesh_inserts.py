"""An iron insert given as a mesh file (``inserts: [{shape: {kind: mesh, ...}}]``).

* its thinnest feature (the mean thickness 2 V / A of the mesh) is named by its file field, so a
  too-thin mesh insert is refused in one line naming it;
* its mass is the mesh's volume times the insert's density (a box's, by hand);
* the FEM: the same iron slab as a box kind and as an STL gives the same wrench (the two meshes of
  one geometry; what remains is the discretisation's difference, not the reader's).
"""

import numpy as np
import pytest

from eddy_drake.physics import fem, shapes

trimesh = pytest.importorskip("trimesh")

SLAB = [0.02, 0.02, 0.006]
COPPER = 5.8e7
IRON_DENSITY = 7870.0


@pytest.fixture(scope="module")
def slab_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("inserts") / "slab.stl"
    trimesh.creation.box(extents=SLAB).export(path)
    return str(path)


def _with_insert(insert_shape) -> dict:
    return {
        "kind": "box",
        "size": [0.04, 0.04, 0.02],
        # On the box's top face: inserts and conductor do not overlap (``mass_properties``).
        "inserts": [{"shape": insert_shape, "offset": [0.0, 0.0, 0.013], "mu_r": 200.0}],
    }


def test_a_mesh_insert_is_named_by_its_file_field_and_refused_when_too_thin(slab_file, tmp_path):
    spec = shapes.normalize_shape(_with_insert({"kind": "mesh", "file": slab_file}))
    size, field = fem.thinnest_feature(spec)
    a, b, c = SLAB
    assert size == pytest.approx(
        2 * a * b * c / (2 * (a * b + b * c + a * c)), rel=1e-6
    )  # float32 STL
    assert field == "shape.inserts[0].shape.file"
    foil = tmp_path / "foil.stl"
    trimesh.creation.box(extents=[0.02, 0.02, 0.0001]).export(foil)
    with pytest.raises(ValueError, match=r"^shape\.inserts\[0\]\.shape\.file: 0\.099"):
        fem.check_resolvable(_with_insert({"kind": "mesh", "file": str(foil)}))


def test_a_mesh_insert_has_the_mass_of_its_volume(slab_file):
    density = 8960.0
    spec = _with_insert({"kind": "mesh", "file": slab_file})
    mass = shapes.mass_properties(spec, density)["mass"]
    expected = density * 0.04 * 0.04 * 0.02 + IRON_DENSITY * np.prod(SLAB)
    assert mass == pytest.approx(expected, rel=1e-6)


@pytest.mark.slow  # two coarse FEM solves
def test_a_mesh_insert_gives_the_wrench_of_the_same_box_insert(slab_file):
    source = np.array([[0.0, 0.03, -0.06]])
    phasor = fem.phasors_from_rotating(np.array([1.0, 0.0, 0.0]), 40.0)
    wrenches = [
        fem.Solver(_with_insert(insert), COPPER, 15.0, fem.COARSE_MESH).direct_wrench(
            source, phasor
        )
        for insert in ({"kind": "box", "size": SLAB}, {"kind": "mesh", "file": slab_file})
    ]
    box, mesh = wrenches
    for part in (slice(0, 3), slice(3, 6)):
        assert np.linalg.norm(mesh[part] - box[part]) <= 0.02 * np.linalg.norm(box[part])
