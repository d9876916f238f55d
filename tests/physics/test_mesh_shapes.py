"""Conductors from mesh files (``shapes`` kind "mesh", ``mesh_files``), against independent numbers.

* a box written as STL, OBJ and STEP: mass, centre of mass and inertia equal the analytic box's
  (the body origin moves to the centre of mass whatever the file's origin);
* the inside test (winding number) and the bounding radius of the box;
* the cache key follows the file's bytes, not its name; an unchanged file is hashed once;
* each bad input is one error naming the field or the file;
* the FEM: the box STL gives the box kind's wrench, and a faceted sphere the wrench of the sphere
  of equal volume (the faceting's error, not the reader's, is what remains).
"""

import numpy as np
import pytest

from eddy_drake.physics import fem, mesh_files, shapes

trimesh = pytest.importorskip("trimesh")

SIZE = [0.03, 0.02, 0.012]
FILE_ORIGIN = [0.01, 0.002, -0.003]  # the box's centre in the file: not at the file's origin
COPPER = 5.8e7
DENSITY = 8960.0


def _box_inertia(mass, size):
    a, b, c = size
    return mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def _assert_box_properties(properties, rtol):
    mass = DENSITY * np.prod(SIZE)
    assert properties["mass"] == pytest.approx(mass, rel=rtol)
    np.testing.assert_allclose(properties["com"], 0.0, atol=rtol * max(SIZE))
    inertia = _box_inertia(mass, SIZE)
    np.testing.assert_allclose(properties["inertia"], inertia, atol=rtol * inertia.max())


@pytest.fixture(scope="module")
def box_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("meshes")
    box = trimesh.creation.box(extents=SIZE)
    box.apply_translation(FILE_ORIGIN)
    paths = {suffix: folder / f"box{suffix}" for suffix in (".stl", ".obj")}
    for path in paths.values():
        box.export(path)
    return paths


@pytest.mark.parametrize("suffix", [".stl", ".obj"])
def test_box_file_mass_properties_equal_the_analytic_box(box_files, suffix):
    spec = {"kind": "mesh", "file": str(box_files[suffix])}
    properties = shapes.mass_properties(spec, DENSITY)
    _assert_box_properties(properties, rtol=1e-6)
    assert mesh_files.load(spec["file"]).file_com == pytest.approx(FILE_ORIGIN, abs=1e-9)
    assert shapes.bounding_radius(spec) == pytest.approx(0.5 * np.linalg.norm(SIZE), rel=1e-6)
    inside = shapes.contains(
        spec, [[0, 0, 0], [0.0149, 0.0099, 0.0059], [0.0151, 0, 0], [0, 0, 0.007]]
    )
    assert inside.tolist() == [True, True, False, False]


def test_scale_multiplies_the_file_coordinates(box_files):
    spec = {"kind": "mesh", "file": str(box_files[".stl"]), "scale": 2.0}
    assert shapes.volume(spec) == pytest.approx(8.0 * np.prod(SIZE), rel=1e-6)


def test_step_box_mass_properties_equal_the_analytic_box(tmp_path):
    occ = pytest.importorskip("netgen.occ")
    half = 0.5 * np.array(SIZE)
    low, high = np.array(FILE_ORIGIN) - half, np.array(FILE_ORIGIN) + half
    path = tmp_path / "box.step"
    occ.Box(occ.Pnt(*low), occ.Pnt(*high)).WriteStep(str(path))
    spec = {"kind": "mesh", "file": str(path)}
    properties = shapes.mass_properties(spec, DENSITY)
    _assert_box_properties(properties, rtol=1e-9)
    assert shapes.contains(spec, [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0061]]).tolist() == [True, False]


def test_the_key_follows_the_bytes_not_the_name(box_files, tmp_path):
    original = box_files[".stl"]
    copy = tmp_path / "renamed.stl"
    copy.write_bytes(original.read_bytes())
    key = fem._cache_key({"kind": "mesh", "file": str(original)}, COPPER, 15.0, 4, fem.DEFAULT_MESH)
    assert key == fem._cache_key(
        {"kind": "mesh", "file": str(copy)}, COPPER, 15.0, 4, fem.DEFAULT_MESH
    )
    longer = trimesh.creation.box(extents=[0.031, 0.02, 0.012])
    longer.export(copy)
    assert key != fem._cache_key(
        {"kind": "mesh", "file": str(copy)}, COPPER, 15.0, 4, fem.DEFAULT_MESH
    )


def test_an_unchanged_file_is_hashed_once_a_rewritten_one_again(tmp_path, monkeypatch):
    import hashlib

    path = tmp_path / "plate.stl"
    trimesh.creation.box(extents=SIZE).export(path)
    first = mesh_files.load(str(path))
    assert first.digest == hashlib.sha256(path.read_bytes()).hexdigest()

    class Unread:
        @staticmethod
        def sha256(data):
            raise AssertionError("the unchanged file was read and hashed again")

    with monkeypatch.context() as patched:
        patched.setattr(mesh_files, "hashlib", Unread)
        assert mesh_files.load(str(path)) is first  # the cached geometry, no read
    trimesh.creation.box(extents=[0.031, 0.02, 0.012]).export(path)  # same size in bytes
    rewritten = mesh_files.load(str(path))
    assert rewritten.digest == hashlib.sha256(path.read_bytes()).hexdigest() != first.digest


def test_bad_mesh_input_is_one_error_naming_the_field_or_file(box_files, tmp_path):
    def error(spec):
        with pytest.raises(ValueError) as info:
            shapes.normalize_shape(spec)
        return str(info.value)

    missing = tmp_path / "missing.stl"
    assert error({"kind": "mesh", "file": str(missing)}).startswith(
        f"shape.file: no such file '{missing}'"
    )
    (tmp_path / "part.ply").write_text("ply\n")
    assert "shape.file" in error({"kind": "mesh", "file": str(tmp_path / "part.ply")})
    assert ".ply" in error({"kind": "mesh", "file": str(tmp_path / "part.ply")})
    assert error({"kind": "mesh", "file": str(box_files[".stl"]), "scale": 0}).startswith(
        "shape.scale"
    )
    assert error({"kind": "mesh", "file": str(box_files[".stl"]), "scale": -1}).startswith(
        "shape.scale"
    )
    opened = trimesh.creation.box(extents=SIZE)
    opened.update_faces(np.arange(len(opened.faces)) != 0)
    opened.export(tmp_path / "open.stl")
    assert "not watertight" in error({"kind": "mesh", "file": str(tmp_path / "open.stl")})
    # A closed surface with no inside: two copies of a triangle, wound opposite ways.
    flat = tmp_path / "flat.obj"
    flat.write_text(
        "v 0 0 0\nv 0.01 0 0\nv 0 0.01 0\nv 0.003 0.003 0\nf 1 2 4\nf 2 3 4\nf 3 1 4\nf 1 3 2\n"
    )
    message = error({"kind": "mesh", "file": str(flat)})
    assert message.startswith("shape.file") and ("no volume" in message or "watertight" in message)
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(b"\x00" * 7)
    assert error({"kind": "mesh", "file": str(garbage)}).startswith("shape.file")
    assert error({"kind": "mesh"}).startswith("shape.file")


@pytest.mark.slow  # two meshes and factorisations
def test_box_stl_gives_the_box_kinds_wrench(box_files):
    pytest.importorskip("ngsolve")
    sources = np.array([[0.004, -0.045, 0.006]])
    phasors = fem.phasors_from_rotating([0.3, 0.0, 1.0], 40.0)
    mesh = fem.Solver(
        {"kind": "mesh", "file": str(box_files[".stl"])}, COPPER, 15.0, fem.COARSE_MESH
    )
    box = fem.Solver({"kind": "box", "size": SIZE}, COPPER, 15.0, fem.COARSE_MESH)
    expected = box.direct_wrench(sources, phasors)
    np.testing.assert_allclose(
        mesh.direct_wrench(sources, phasors), expected, atol=0.01 * np.abs(expected).max()
    )


@pytest.mark.slow  # two meshes and factorisations
def test_faceted_sphere_gives_the_wrench_of_the_sphere_of_equal_volume(tmp_path):
    pytest.importorskip("ngsolve")
    radius = 0.02
    faceted = trimesh.creation.icosphere(subdivisions=2, radius=radius)  # 320 triangles
    faceted.export(tmp_path / "sphere.stl")
    equal_volume_radius = (3.0 * faceted.volume / (4.0 * np.pi)) ** (1.0 / 3.0)
    sources = np.array([[-0.06, 0.0, 0.0]])
    phasors = fem.phasors_from_rotating([0.3, 0.2, 1.0], 40.0)
    spec = {"kind": "mesh", "file": str(tmp_path / "sphere.stl")}
    ours = fem.Solver(spec, COPPER, 15.0, fem.COARSE_MESH).direct_wrench(sources, phasors)
    sphere = {"kind": "sphere", "radius": equal_volume_radius}
    expected = fem.Solver(sphere, COPPER, 15.0, fem.COARSE_MESH).direct_wrench(sources, phasors)
    np.testing.assert_allclose(ours, expected, atol=0.01 * np.abs(expected).max())


@pytest.fixture(scope="module")
def ring_file(tmp_path_factory):
    """An STL ring (a loop with one through-hole): inner radius 15 mm, outer 22 mm, 6 mm tall."""
    path = tmp_path_factory.mktemp("ring") / "ring.stl"
    trimesh.creation.annulus(r_min=0.015, r_max=0.022, height=0.006, sections=48).export(path)
    return path


def test_loops_count_the_through_holes(box_files, ring_file, tmp_path):
    assert mesh_files.load(box_files[".stl"]).loops == 0
    assert mesh_files.load(ring_file).loops == 1
    ring = trimesh.creation.annulus(r_min=0.015, r_max=0.022, height=0.006, sections=48)
    stacked = trimesh.util.concatenate([ring, ring.copy().apply_translation([0.0, 0.0, 0.02])])
    stacked.export(tmp_path / "two_rings.stl")
    assert mesh_files.load(tmp_path / "two_rings.stl").loops == 2
    torus = trimesh.creation.torus(major_radius=0.02, minor_radius=0.004)
    torus.export(tmp_path / "torus.stl")
    assert mesh_files.load(tmp_path / "torus.stl").loops == 1


def test_a_rings_hole_is_filled_and_sampled_by_the_fit(ring_file):
    spec = shapes.normalize_shape({"kind": "mesh", "file": str(ring_file)})
    centre, wall, outside = [0.0, 0.0, 0.0], [0.0185, 0.0, 0.0], [0.03, 0.0, 0.0]
    assert shapes.contains(spec, [centre, wall, outside]).tolist() == [False, True, False]
    filled = shapes.contains(spec, [centre, wall, outside], fill_loops=True)
    assert filled.tolist() == [True, True, False]
    count = 400
    points = fem.fit_points(spec, count)
    in_wall = shapes.contains(spec, points)
    assert in_wall.sum() == count
    hole = points[~in_wall]
    assert len(hole) == round(fem.HOLE_SHARE * count)
    # In the hole: inside the inner radius, within the ring's height.
    assert np.all(np.hypot(hole[:, 0], hole[:, 1]) < 0.015 + 1e-12)
    assert np.all(np.abs(hole[:, 2]) <= 0.003 + 1e-12)


@pytest.mark.slow  # a mesh, a factorisation and 48 basis solves
def test_a_rings_fitted_response_holds_over_its_hole(ring_file):
    """Against direct solves, sources above the hole: the fit with the hole's points is within
    3 %; the conductor's points alone miss the loop's flux (several times worse)."""
    pytest.importorskip("ngsolve")
    spec = shapes.normalize_shape({"kind": "mesh", "file": str(ring_file)})
    solver = fem.Solver(spec, 3.5e7, 15.0, fem.COARSE_MESH)
    degree = 6
    forms = solver.basis_forms(degree)
    points = fem.fit_points(spec, fem.fit_count(degree))
    in_wall = shapes.contains(spec, points)
    with_hole = solver.response(degree, forms=forms, fit_points_=points)
    wall_only = solver.response(degree, forms=forms, fit_points_=points[in_wall])
    ell = shapes.bounding_radius(spec)
    phasors = fem.phasors_from_rotating([1.0, 0.3, 0.2], 40.0)
    for source in ([0.0, 0.0, 1.3 * ell], [0.5 * ell, 0.0, 1.2 * ell]):
        sources = np.array([source])
        direct = solver.direct_wrench(sources, phasors)
        scale = np.abs(direct).max()

        def error(response, sources=sources, direct=direct, scale=scale):
            wrench, _ = response.wrench_and_residual(np.zeros(3), np.eye(3), sources, phasors)
            return np.abs(wrench - direct).max() / scale

        assert error(with_hole) <= 0.03
        assert error(wall_only) > 3.0 * error(with_hole)
