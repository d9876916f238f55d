"""Conductors from mesh files: STL and OBJ triangle meshes (trimesh), STEP solids (OpenCASCADE).

The reader: trimesh.  numpy-stl reads STL only and meshio is a volume-mesh converter; neither
merges an STL's duplicated vertices or says whether the surface is closed, and both leave volume,
centre of mass and inertia to the caller.  trimesh reads STL and OBJ, merges vertices, checks that
the surface is watertight (every edge shared by exactly two faces) with a consistent winding, and
integrates the mass properties over the signed tetrahedra the faces span with the origin (the
divergence theorem: V = sum det[v0, v1, v2] / 6, and likewise the first and second moments).  STEP
files are B-rep solids: netgen's OpenCASCADE (``netgen.occ.OCCGeometry``, which ngsolve ships)
reads them, gives their exact volume, centre of mass and inertia, and netgen's surface mesher
triangulates them for drawing and for the inside test.

The body frame: the file's axes and units times ``scale`` (a file in millimetres: 0.001), the
origin moved to the solid's centre of mass (a CAD part's origin is often a corner; the FEM's
harmonic basis and its bounding radius are about the body origin, so the centre keeps them small).

Inside test: the generalised winding number, the solid angles the triangles subtend at a point
(van Oosterom and Strackee 1983: tan(Omega / 2) = a . (b x c) / (abc + (a.b)c + (b.c)a + (c.a)b))
summed over the surface and divided by 4 pi: 1 inside a closed surface, 0 outside.

The file's SHA-256 (its bytes, not its name or time) is the mesh's identity in every cache key.
Errors are ValueErrors naming the field (``<name>.file`` or ``<name>.scale``) and the file.
"""

from __future__ import annotations

import functools
import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eddy_drake.common.atomic_io import atomic_write_text
from eddy_drake.common.validation import as_positive_array

#: The extensions read, by reader.
TRIANGLE_SUFFIXES = (".stl", ".obj")
STEP_SUFFIXES = (".step", ".stp")
SUFFIXES = TRIANGLE_SUFFIXES + STEP_SUFFIXES
#: The surface triangulation of a STEP solid: element size as a share of its bounding-box diagonal.
STEP_SURFACE_H = 0.05
#: Points per chunk of the winding-number test (memory ~ chunk x triangles x 9 floats).
_CHUNK = 2048


@dataclass(frozen=True)
class MeshGeometry:
    """A closed triangulated solid in the body frame (origin at its centre of mass), m.

    ``vertices`` (V, 3) and ``faces`` (F, 3) outward-wound; ``volume`` m^3; ``inertia`` (3, 3) of
    unit density about the centre of mass; ``file_com`` the centre of mass in the file's scaled
    frame (the body origin there); ``area`` m^2; ``digest`` the file's SHA-256.
    """

    path: str
    digest: str
    scale: float
    vertices: np.ndarray
    faces: np.ndarray
    volume: float
    inertia: np.ndarray
    file_com: np.ndarray
    area: float

    @property
    def bounding_radius(self) -> float:
        return float(np.sqrt(np.max(np.einsum("ij,ij->i", self.vertices, self.vertices))))

    def contains(self, points) -> np.ndarray:
        """(P,) bool: which ``points`` (P, 3), body frame, lie inside (winding number > 1/2)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        triangles = self.vertices[self.faces]  # (F, 3, 3)
        out = np.zeros(len(points), dtype=bool)
        lower, upper = triangles.min(axis=(0, 1)), triangles.max(axis=(0, 1))
        candidates = np.flatnonzero(np.all((points >= lower) & (points <= upper), axis=1))
        for start in range(0, len(candidates), _CHUNK):
            chosen = candidates[start : start + _CHUNK]
            out[chosen] = winding_numbers(triangles, points[chosen]) > 0.5
        return out

    @functools.cached_property
    def loops(self) -> int:
        """The number of through-holes (handles) of the surface, summed over its closed pieces:
        per piece the genus g = 1 - chi / 2 from the Euler characteristic chi = V - E + F (a
        closed triangulation has E = 3F / 2), so sum g = pieces - chi / 2."""
        faces = np.asarray(self.faces)
        used = np.unique(faces)
        chi = len(used) - 3 * len(faces) // 2 + len(faces)
        return int(round(_pieces(faces, used) - chi / 2))

    def contains_filled(self, points) -> np.ndarray:
        """(P,) bool: which ``points`` lie in the solid's convex hull: the solid with its loops'
        holes filled (the flux a loop's current answers to passes through them; the hull also
        fills concave pockets, where the source-free field is fitted no less correctly)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        return self._hull.find_simplex(points) >= 0

    @functools.cached_property
    def _hull(self):
        from scipy.spatial import Delaunay

        return Delaunay(np.asarray(self.vertices, dtype=float))


def _pieces(faces: np.ndarray, used: np.ndarray) -> int:
    """The connected pieces of a triangulation (faces sharing a vertex are connected); ``used``:
    the vertices the faces name."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    size = int(faces.max()) + 1
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(size, size))
    _, labels = connected_components(graph, directed=False)
    return len(np.unique(labels[used]))


def winding_numbers(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(P,) the winding number of the closed surface ``triangles`` (F, 3, 3) about each point."""
    a, b, c = (triangles[None, :, k, :] - points[:, None, :] for k in range(3))
    la, lb, lc = (np.sqrt(np.einsum("pfi,pfi->pf", v, v)) for v in (a, b, c))
    numerator = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
    denominator = (
        la * lb * lc
        + np.einsum("pfi,pfi->pf", a, b) * lc
        + np.einsum("pfi,pfi->pf", b, c) * la
        + np.einsum("pfi,pfi->pf", c, a) * lb
    )
    return np.arctan2(numerator, denominator).sum(axis=1) / (2.0 * np.pi)


def file_digest(path) -> str:
    """The SHA-256 of the file's bytes, read once per version of the file: memoised on its path,
    size, inode and modification and change times (a rewritten file has a new one of them)."""
    path = Path(path)
    status = path.stat()
    version = (status.st_size, status.st_ino, status.st_mtime_ns, status.st_ctime_ns)
    return _digest_of_version(str(path), *version)


@functools.lru_cache(maxsize=256)
def _digest_of_version(path: str, size: int, inode: int, modified_ns: int, changed_ns: int):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def resolve(file, name: str = "shape", base=None) -> Path:
    """The absolute path of ``file`` (relative to ``base``, default the working directory),
    checked to exist with a known extension."""
    if not isinstance(file, (str, Path)) or not str(file):
        raise ValueError(f"{name}.file: must be a path to an STL, OBJ or STEP file (got {file!r})")
    path = Path(file).expanduser()
    if not path.is_absolute():
        path = Path(base if base is not None else Path.cwd()) / path
    path = path.resolve()
    if path.suffix.lower() not in SUFFIXES:
        raise ValueError(
            f"{name}.file: {str(path)!r} has the extension {path.suffix!r}; read are "
            f"{list(SUFFIXES)}"
        )
    if not path.is_file():
        raise ValueError(f"{name}.file: no such file {str(path)!r}")
    return path


def load(file, scale: float = 1.0, name: str = "shape") -> MeshGeometry:
    """The solid in ``file`` (``resolve``d) scaled by ``scale``, checked (module docstring)."""
    path = resolve(file, name)
    scale = as_positive_array(f"{name}.scale", scale)
    if scale.shape != ():
        raise ValueError(f"{name}.scale: must be one number (got {scale.tolist()!r})")
    return _load(str(path), file_digest(path), float(scale), name)


@functools.lru_cache(maxsize=32)
def _load(path: str, digest: str, scale: float, name: str) -> MeshGeometry:
    suffix = Path(path).suffix.lower()
    if suffix in STEP_SUFFIXES:
        vertices, faces, exact = _read_step(path, scale, name)
    else:
        (vertices, faces), exact = _read_triangles(path, scale, name), None
    mesh = _checked_trimesh(vertices, faces, path, name)
    with np.errstate(invalid="ignore", divide="ignore"):  # trimesh divides by a zero volume
        volume = float(mesh.volume) if exact is None else exact[0]
    if not volume > 0.0 or not np.isfinite(volume):
        raise ValueError(f"{name}.file: {path!r} encloses no volume (got {volume!r} m^3)")
    if exact is None:
        com = np.asarray(mesh.center_mass, dtype=float)
        inertia = np.asarray(mesh.moment_inertia, dtype=float) / float(mesh.density)
    else:
        _, com, inertia = exact
    vertices = np.asarray(mesh.vertices, dtype=float) - com
    return MeshGeometry(
        path=path,
        digest=digest,
        scale=scale,
        vertices=vertices,
        faces=np.asarray(mesh.faces, dtype=np.int64),
        volume=volume,
        inertia=0.5 * (inertia + inertia.T),
        file_com=com,
        area=float(mesh.area),
    )


def _trimesh():
    try:
        import trimesh
    except ImportError as error:
        raise ImportError("reading a mesh file needs trimesh (pip install -e '.[mesh]')") from error
    return trimesh


def _read_triangles(path: str, scale: float, name: str):
    trimesh = _trimesh()
    try:
        loaded = trimesh.load(path, force="mesh", process=True)
    except Exception as error:  # any reader failure is the file's fault: name it
        raise ValueError(f"{name}.file: cannot read {path!r} ({error})") from None
    if len(getattr(loaded, "faces", ())) == 0:
        raise ValueError(f"{name}.file: {path!r} holds no triangles")
    return np.asarray(loaded.vertices, dtype=float) * scale, np.asarray(loaded.faces)


def _checked_trimesh(vertices, faces, path: str, name: str):
    trimesh = _trimesh()
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    if not mesh.is_watertight:
        raise ValueError(
            f"{name}.file: {path!r} is not watertight (some edges do not join exactly two faces); "
            "close the surface (e.g. trimesh's fill_holes) or export a solid"
        )
    if not mesh.is_winding_consistent:
        raise ValueError(f"{name}.file: {path!r} has faces wound inconsistently")
    with np.errstate(invalid="ignore", divide="ignore"):
        inverted = mesh.volume < 0.0
    if inverted:
        mesh.invert()
    return mesh


def step_shape(path: str):
    """The OCC solid of a STEP file (one solid, or the fusion of several)."""
    from netgen import occ

    shape = occ.OCCGeometry(str(path)).shape
    solids = list(shape.solids)
    if not solids:
        raise ValueError(f"file: {str(path)!r} holds no solid (a STEP surface is not a conductor)")
    solid = solids[0]
    for other in solids[1:]:
        solid = solid + other
    return solid


def _read_step(path: str, scale: float, name: str):
    try:
        from netgen import meshing, occ
    except ImportError as error:
        raise ImportError(
            f"{name}.file: reading a STEP file needs netgen's OpenCASCADE (pip install -e '.[fem]')"
        ) from error
    try:
        solid = step_shape(path).Scale(occ.Pnt(0, 0, 0), scale)
    except ValueError as error:
        raise ValueError(f"{name}.{error}") from None
    except Exception as error:  # OCC's reader raises its own types
        raise ValueError(f"{name}.file: cannot read {path!r} ({error})") from None
    box = solid.bounding_box
    diagonal = float(np.linalg.norm(np.subtract(tuple(box[1]), tuple(box[0]))))
    geometry = occ.OCCGeometry(solid)
    surface = geometry.GenerateMesh(
        maxh=STEP_SURFACE_H * diagonal, perfstepsend=meshing.MeshingStep.MESHSURFACE
    )
    vertices = np.array([point.p for point in surface.Points()], dtype=float)
    faces = np.array([[v.nr - 1 for v in element.vertices] for element in surface.Elements2D()])
    inertia = solid.inertia
    exact = (
        float(solid.mass),
        np.array(tuple(solid.center), dtype=float),
        np.array([[inertia[i, j] for j in range(3)] for i in range(3)], dtype=float),
    )
    return vertices, faces, exact


def occ_solid(geometry: MeshGeometry):
    """The OCC solid of ``geometry`` in the body frame: a STEP file's own B-rep, or the planar
    faces of the triangles sewn into a closed shell."""
    from netgen import occ

    if Path(geometry.path).suffix.lower() in STEP_SUFFIXES:
        solid = step_shape(geometry.path).Scale(occ.Pnt(0, 0, 0), geometry.scale)
        return solid.Move(tuple(-geometry.file_com))
    faces = []
    for triangle in geometry.vertices[geometry.faces]:
        p = [occ.Pnt(*map(float, corner)) for corner in triangle]
        wire = occ.Wire([occ.Segment(p[0], p[1]), occ.Segment(p[1], p[2]), occ.Segment(p[2], p[0])])
        faces.append(occ.Face(wire))
    # Coplanar neighbours merged into one face: the mesher then sees a box's six faces, not its
    # twelve triangles (fewer, better-shaped elements where a file splits a plane).
    return occ.Solid(occ.Sew(faces)).UnifySameDomain()


def drawing_cache_dir() -> Path:
    """Where the OBJ files for drawing go: ``EDDY_DRAKE_MESH_CACHE`` or ~/.cache/eddy_drake/meshes."""
    return Path(
        os.environ.get("EDDY_DRAKE_MESH_CACHE", Path.home() / ".cache" / "eddy_drake" / "meshes")
    )


def obj_for_drawing(geometry: MeshGeometry, folder) -> Path:
    """An OBJ of the body-frame surface in ``folder`` (Drake's ``Mesh`` reads OBJ), named by the
    file's digest and scale; written once."""
    folder = Path(folder)
    path = folder / f"{geometry.digest[:16]}_{geometry.scale:.6g}.obj"
    if not path.exists():
        folder.mkdir(parents=True, exist_ok=True)
        lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in geometry.vertices]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in geometry.faces]
        atomic_write_text(path, "\n".join(lines) + "\n")
    return path
