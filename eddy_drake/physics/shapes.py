"""Shape specs of conductors: plain dicts (as in the scenario YAML), validated, with mass properties.

A shape is a dict with a ``kind``; lengths in metres, body frame, the body origin at (0, 0, 0):

* ``{"kind": "sphere", "radius": r}`` centred on the origin; ``"inner_radius": a`` (0 < a < r)
  makes it a hollow sphere, a shell of wall r - a (the key is absent for a solid sphere, whose
  content key is unchanged);
* ``{"kind": "box", "size": [a, b, c]}`` centred, edges along the body axes;
* ``{"kind": "cylinder", "radius": r, "length": l, "axis": "x" | "y" | "z"}`` centred (axis z default);
* ``{"kind": "open_box", "size": [a, b, c], "wall_thickness": t}``: five plates of thickness t
  filling the outer box ``size`` (centred), open at +z;
* ``{"kind": "square_frame", "side": s, "bar_width": w, "bar_height": h}``: four w x h bars on the
  centre-line square of side s in the plane z = 0, one closed conducting loop (h defaults to w);
* ``{"kind": "mesh", "file": path, "scale": s}``: the closed solid of an STL, OBJ or STEP file
  (``mesh_files``), its coordinates times s, the body origin at its centre of mass; normalised, it
  carries the file's absolute path and ``digest`` (SHA-256 of its bytes, what ``content_form`` and
  so the cache keys keep of it);
* ``{"kind": "union", "parts": [{"shape": {...}, "offset": [x, y, z], "rpy_deg": [r, p, y]}, ...]}``:
  parts placed by a roll-pitch-yaw rotation (R = Rz(y) Ry(p) Rx(r), as Drake's RollPitchYaw) then
  the offset; parts that touch or overlap conduct into each other, separated parts are isolated.

Any shape may carry ``"inserts": [{"shape": {...}, "offset": [...], "rpy_deg": [...], "mu_r": 200,
"conductivity": 0.0, "density": 7870}]``: ferromagnetic pieces (they replace conductor where they
overlap it).  The conductivity of the conductor is ``fem``'s argument; any shape (a union's part, a
primitive, a union) may carry its own ``"conductivity": sigma`` (S/m), which its pieces take instead
(``conductor_pieces``): one object of several materials, touching pieces conducting into each other.

``mass_properties`` gives the mass, centre of mass and inertia (parts and inserts must not overlap
one another for it), ``visual_primitives`` boxes, cylinders and spheres with poses for drawing.  The
library objects' real shapes are ``object_library.library_shape``.  Pure numpy; every error names
the offending field.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from eddy_drake.common import content_keys
from eddy_drake.physics import mesh_files

KINDS = ("sphere", "box", "cylinder", "open_box", "square_frame", "mesh", "union")
_AXES = {"x": 0, "y": 1, "z": 2}

#: Iron (a soft steel) for the inserts: density kg/m^3.  Its relative permeability is a choice
#: (unsaturated soft iron at low field; the docs' Choices page lists it).  An insert conducts when
#: it carries ``conductivity`` > 0 (the FEM then meshes its skin, ``fem.skin_depth``); the
#: library's inserts keep 0 (magnetisation only), and IRON_CONDUCTIVITY is the choice for soft
#: iron where an insert is to conduct.
IRON_DENSITY = 7870.0
IRON_MU_R = 200.0
IRON_CONDUCTIVITY = 1.0e7


def _positive(name: str, value) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a positive number (got {value!r})") from None
    if not np.isfinite(number) or number <= 0.0:
        raise ValueError(f"{name}: must be a positive number (got {value!r})")
    return number


def _vector(name: str, value, size: int = 3) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be {size} numbers (got {value!r})") from None
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: must be {size} finite numbers (got {value!r})")
    return array


def _allowed_keys(name: str, spec: dict, allowed: set[str]) -> None:
    extra = sorted(set(spec) - allowed)
    if extra:
        raise ValueError(f"{name}: unknown field(s) {extra}; allowed {sorted(allowed)}")


def normalize_shape(spec, name: str = "shape") -> dict:
    """A validated copy of ``spec`` with defaults filled in and floats (ValueError names the field)."""
    if not isinstance(spec, dict):
        raise ValueError(f"{name}: must be a dict with a 'kind' (got {type(spec).__name__})")
    kind = spec.get("kind")
    if kind not in KINDS:
        raise ValueError(f"{name}.kind: must be one of {list(KINDS)} (got {kind!r})")
    out: dict = {"kind": kind}
    common = {"kind", "inserts", "conductivity"}
    if kind == "sphere":
        _allowed_keys(name, spec, common | {"radius", "inner_radius"})
        out["radius"] = _positive(f"{name}.radius", spec.get("radius"))
        inner = spec.get("inner_radius", 0.0)
        if inner != 0.0:
            inner = _positive(f"{name}.inner_radius", inner)
            if inner >= out["radius"]:
                raise ValueError(
                    f"{name}.inner_radius: must be smaller than radius {out['radius']} (got {inner})"
                )
            out["inner_radius"] = inner
    elif kind == "box":
        _allowed_keys(name, spec, common | {"size"})
        size = _vector(f"{name}.size", spec.get("size"))
        for k, s in enumerate(size):
            _positive(f"{name}.size[{k}]", s)
        out["size"] = [float(s) for s in size]
    elif kind == "cylinder":
        _allowed_keys(name, spec, common | {"radius", "length", "axis"})
        out["radius"] = _positive(f"{name}.radius", spec.get("radius"))
        out["length"] = _positive(f"{name}.length", spec.get("length"))
        axis = spec.get("axis", "z")
        if axis not in _AXES:
            raise ValueError(f"{name}.axis: must be one of {list(_AXES)} (got {axis!r})")
        out["axis"] = axis
    elif kind == "open_box":
        _allowed_keys(name, spec, common | {"size", "wall_thickness"})
        size = _vector(f"{name}.size", spec.get("size"))
        for k, s in enumerate(size):
            _positive(f"{name}.size[{k}]", s)
        t = _positive(f"{name}.wall_thickness", spec.get("wall_thickness"))
        if not (2.0 * t < min(size[0], size[1]) and t < size[2]):
            raise ValueError(
                f"{name}.wall_thickness: must leave a cavity inside size {list(size)} (got {t})"
            )
        out["size"] = [float(s) for s in size]
        out["wall_thickness"] = t
    elif kind == "square_frame":
        _allowed_keys(name, spec, common | {"side", "bar_width", "bar_height"})
        side = _positive(f"{name}.side", spec.get("side"))
        width = _positive(f"{name}.bar_width", spec.get("bar_width"))
        height = _positive(f"{name}.bar_height", spec.get("bar_height", width))
        if width >= side:
            raise ValueError(
                f"{name}.bar_width: must be smaller than side {side} so the frame has a window "
                f"(got {width})"
            )
        out.update(side=side, bar_width=width, bar_height=height)
    elif kind == "mesh":
        # "digest" is what a normalised mesh carries; it is recomputed from the file's bytes.
        _allowed_keys(name, spec, common | {"file", "scale", "digest"})
        geometry = mesh_files.load(spec.get("file"), spec.get("scale", 1.0), name)
        out.update(file=geometry.path, scale=geometry.scale, digest=geometry.digest)
    else:  # union
        _allowed_keys(name, spec, common | {"parts"})
        parts = spec.get("parts")
        if not isinstance(parts, (list, tuple)) or len(parts) == 0:
            raise ValueError(f"{name}.parts: must be a non-empty list (got {parts!r})")
        out["parts"] = [_normalize_placed(f"{name}.parts[{k}]", p) for k, p in enumerate(parts)]
    if "conductivity" in spec:
        out["conductivity"] = _positive(f"{name}.conductivity", spec["conductivity"])
    inserts = spec.get("inserts", [])
    if not isinstance(inserts, (list, tuple)):
        raise ValueError(f"{name}.inserts: must be a list (got {inserts!r})")
    if inserts:
        out["inserts"] = [
            _normalize_insert(f"{name}.inserts[{k}]", p) for k, p in enumerate(inserts)
        ]
    return out


def _normalize_placed(name: str, part, extra: frozenset = frozenset()) -> dict:
    if not isinstance(part, dict):
        raise ValueError(f"{name}: must be a dict with 'shape' (got {part!r})")
    _allowed_keys(name, part, {"shape", "offset", "rpy_deg"} | set(extra))
    shape = normalize_shape(part.get("shape"), f"{name}.shape")
    return {
        "shape": shape,
        "offset": [float(v) for v in _vector(f"{name}.offset", part.get("offset", [0, 0, 0]))],
        "rpy_deg": [float(v) for v in _vector(f"{name}.rpy_deg", part.get("rpy_deg", [0, 0, 0]))],
    }


def _normalize_insert(name: str, insert) -> dict:
    out = _normalize_placed(name, insert, frozenset({"mu_r", "conductivity", "density"}))
    if "inserts" in out["shape"]:
        raise ValueError(f"{name}.shape.inserts: an insert cannot carry inserts")
    if _carries_conductivity(out["shape"]):
        raise ValueError(
            f"{name}.shape.conductivity: an insert's conductivity is the insert's own field "
            f"({name}.conductivity), not its shape's"
        )
    mu_r = insert.get("mu_r", IRON_MU_R)
    out["mu_r"] = _positive(f"{name}.mu_r", mu_r)
    sigma = insert.get("conductivity", 0.0)
    try:
        sigma = float(sigma)
    except (TypeError, ValueError):
        raise ValueError(f"{name}.conductivity: must be a number >= 0 (got {sigma!r})") from None
    if not np.isfinite(sigma) or sigma < 0.0:
        raise ValueError(f"{name}.conductivity: must be a number >= 0 (got {sigma!r})")
    out["conductivity"] = sigma
    out["density"] = _positive(f"{name}.density", insert.get("density", IRON_DENSITY))
    return out


def _carries_conductivity(shape: dict) -> bool:
    if "conductivity" in shape:
        return True
    return shape["kind"] == "union" and any(
        _carries_conductivity(p["shape"]) for p in shape["parts"]
    )


def conductor_pieces(spec, conductivity: float) -> list[tuple[float, dict, list[dict]]]:
    """The conductor as leaf shapes with their conductivity: ``[(sigma, leaf, placements), ...]``.

    ``leaf`` is a non-union shape without its ``conductivity``; ``placements`` the chain of parts
    (``offset``/``rpy_deg``, innermost first) that put it in the body frame.  A shape without its
    own ``conductivity`` takes its enclosing union's, the outermost one ``conductivity``.
    """
    shape = normalize_shape(spec)
    out: list[tuple[float, dict, list[dict]]] = []

    def walk(node: dict, sigma: float, chain: list[dict]) -> None:
        sigma = node.get("conductivity", sigma)
        if node["kind"] == "union":
            for part in node["parts"]:
                walk(part["shape"], sigma, [part, *chain])
            return
        leaf = {k: v for k, v in node.items() if k not in ("conductivity", "inserts")}
        out.append((float(sigma), leaf, chain))

    walk({k: v for k, v in shape.items() if k != "inserts"}, float(conductivity), [])
    return out


def mesh_geometry(shape: dict) -> mesh_files.MeshGeometry:
    """The body-frame geometry of a normalised ``mesh`` shape (read once per file content)."""
    return mesh_files.load(shape["file"], shape["scale"])


def content_form(spec) -> dict:
    """The normalised shape as cache keys see it: a mesh by its file's digest, not its path (the
    same bytes anywhere give the same key); every other shape as ``normalize_shape`` gives it."""

    def strip(node: dict) -> dict:
        node = {k: v for k, v in node.items() if not (node["kind"] == "mesh" and k == "file")}
        if node["kind"] == "union":
            node["parts"] = [{**p, "shape": strip(p["shape"])} for p in node["parts"]]
        if "inserts" in node:
            node["inserts"] = [{**p, "shape": strip(p["shape"])} for p in node["inserts"]]
        return node

    return strip(normalize_shape(spec))


def shape_hash(spec) -> str:
    """A stable hex digest of the shape's ``content_form`` (for cache keys), its floats rounded
    first (``content_keys``) so that a computed shape has the same digest on every machine."""
    text = json.dumps(
        content_keys.key_data(content_form(spec)), sort_keys=True, separators=(",", ":")
    )
    return hashlib.sha256(text.encode()).hexdigest()


def rpy_matrix(rpy_deg) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) of roll-pitch-yaw angles in degrees (Drake's RollPitchYaw)."""
    r, p, y = np.radians(_vector("rpy_deg", rpy_deg))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


# ---- Solid primitives with signs: every shape is a signed sum of boxes, cylinders and spheres. ----


def _axis_rotation(axis: str) -> np.ndarray:
    """A rotation taking body z to ``axis`` (for cylinders, whose own axis is z)."""
    if axis == "x":
        return np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    if axis == "y":
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    return np.eye(3)


def signed_primitives(spec, *, include_inserts: bool = False) -> list[dict]:
    """The conductor (or, with ``include_inserts``, also the inserts) as signed primitives.

    Each item: ``{"kind": "box"|"cylinder"|"sphere"|"mesh", "size"|"radius"/"length"|"geometry",
    "rotation" (3, 3)
    body_R_primitive, "position" (3,), "sign": +1 or -1, "role": "conductor"|"insert",
    "density_key"}``; the cylinder's own axis is its z.  Subtracting the negative items from the
    positive ones gives the solid (an open box is the outer box minus the cavity).
    """
    shape = normalize_shape(spec)
    items = _primitives(shape, np.eye(3), np.zeros(3), "conductor")
    if include_inserts:
        for k, insert in enumerate(shape.get("inserts", [])):
            rotation = rpy_matrix(insert["rpy_deg"])
            for item in _primitives(
                insert["shape"], rotation, np.array(insert["offset"]), "insert"
            ):
                item["insert_index"] = k
                items.append(item)
    return items


def _primitives(shape: dict, rotation: np.ndarray, position: np.ndarray, role: str) -> list[dict]:
    kind = shape["kind"]

    def item(kind_, sign=1.0, local_rotation=None, local_position=(0.0, 0.0, 0.0), **dims):
        local_rotation = np.eye(3) if local_rotation is None else local_rotation
        return {
            "kind": kind_,
            **dims,
            "rotation": rotation @ local_rotation,
            "position": position + rotation @ np.asarray(local_position, dtype=float),
            "sign": sign,
            "role": role,
        }

    if kind == "sphere":
        solid = [item("sphere", radius=shape["radius"])]
        if "inner_radius" in shape:  # a shell: the sphere minus its cavity
            solid.append(item("sphere", sign=-1.0, radius=shape["inner_radius"]))
        return solid
    if kind == "box":
        return [item("box", size=list(shape["size"]))]
    if kind == "mesh":
        # "filled": ``_filled``'s mark (never in a user's spec): the hull stands for the solid.
        return [item("mesh_hull" if shape.get("filled") else "mesh", geometry=mesh_geometry(shape))]
    if kind == "cylinder":
        return [
            item(
                "cylinder",
                local_rotation=_axis_rotation(shape["axis"]),
                radius=shape["radius"],
                length=shape["length"],
            )
        ]
    if kind == "open_box":
        a, b, c = shape["size"]
        t = shape["wall_thickness"]
        cavity = [a - 2 * t, b - 2 * t, c - t]
        return [
            item("box", size=[a, b, c]),
            item("box", sign=-1.0, local_position=[0.0, 0.0, 0.5 * t], size=cavity),
        ]
    if kind == "square_frame":
        s, w, h = shape["side"], shape["bar_width"], shape["bar_height"]
        return [
            item("box", size=[s + w, s + w, h]),
            item("box", sign=-1.0, size=[s - w, s - w, h]),
        ]
    out = []
    for part in shape["parts"]:
        part_rotation = rotation @ rpy_matrix(part["rpy_deg"])
        part_position = position + rotation @ np.array(part["offset"])
        out.extend(_primitives(part["shape"], part_rotation, part_position, role))
    return out


def _primitive_volume_and_inertia(item: dict) -> tuple[float, np.ndarray]:
    """Volume and unit-density inertia tensor about the primitive's own centre, own axes."""
    if item["kind"] == "box":
        a, b, c = item["size"]
        volume = a * b * c
        return volume, volume / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    if item["kind"] == "cylinder":
        r, length = item["radius"], item["length"]
        volume = np.pi * r * r * length
        transverse = volume * (3.0 * r * r + length * length) / 12.0
        return volume, np.diag([transverse, transverse, 0.5 * volume * r * r])
    if item["kind"] == "mesh":
        return item["geometry"].volume, item["geometry"].inertia
    r = item["radius"]
    volume = 4.0 / 3.0 * np.pi * r**3
    return volume, 0.4 * volume * r * r * np.eye(3)


def volume(spec) -> float:
    """The conductor's volume, m^3 (inserts excluded)."""
    return float(
        sum(i["sign"] * _primitive_volume_and_inertia(i)[0] for i in signed_primitives(spec))
    )


def mass_properties(spec, density: float) -> dict:
    """Mass, centre of mass and inertia about it (body axes) of the conductor of ``density`` + inserts.

    Returns ``{"mass": kg, "com": (3,), "inertia": (3, 3) about the com, "conductor_mass": kg}``.
    """
    density = _positive("density", density)
    shape = normalize_shape(spec)
    items = signed_primitives(shape, include_inserts=True)
    inserts = shape.get("inserts", [])
    mass = 0.0
    first = np.zeros(3)
    second = np.zeros((3, 3))  # inertia about the body origin
    conductor_mass = 0.0
    for item in items:
        rho = density if item["role"] == "conductor" else inserts[item["insert_index"]]["density"]
        vol, own = _primitive_volume_and_inertia(item)
        m = item["sign"] * rho * vol
        p = item["position"]
        rotation = item["rotation"]
        mass += m
        if item["role"] == "conductor":
            conductor_mass += m
        first += m * p
        second += item["sign"] * rho * rotation @ own @ rotation.T
        second += m * ((p @ p) * np.eye(3) - np.outer(p, p))
    com = first / mass
    inertia = second - mass * ((com @ com) * np.eye(3) - np.outer(com, com))
    return {
        "mass": float(mass),
        "com": com,
        "inertia": 0.5 * (inertia + inertia.T),
        "conductor_mass": float(conductor_mass),
    }


def bounding_radius(spec) -> float:
    """Radius of a sphere about the body origin that holds the whole shape (inserts included)."""
    radius = 0.0
    for item in signed_primitives(spec, include_inserts=True):
        if item["sign"] < 0:
            continue
        if item["kind"] == "box":
            extent = 0.5 * np.linalg.norm(item["size"])
        elif item["kind"] == "cylinder":
            extent = np.hypot(item["radius"], 0.5 * item["length"])
        elif item["kind"] == "mesh":
            extent = item["geometry"].bounding_radius
        else:
            extent = item["radius"]
        radius = max(radius, float(np.linalg.norm(item["position"]) + extent))
    return radius


def _filled(shape: dict) -> dict:
    """``shape`` with every loop's hole filled (a loop's flux lives in its hole): a square frame's
    and a mesh's with through-holes (its convex hull, ``MeshGeometry.contains_filled``)."""
    kind = shape["kind"]
    if kind == "square_frame":
        s, w, h = shape["side"], shape["bar_width"], shape["bar_height"]
        return {"kind": "box", "size": [s + w, s + w, h]}
    if kind == "mesh" and mesh_geometry(shape).loops > 0:
        return {**shape, "filled": True}
    if kind == "union":
        parts = [{**part, "shape": _filled(part["shape"])} for part in shape["parts"]]
        return {**shape, "parts": parts}
    return shape


def _inside_primitive(item: dict, points: np.ndarray) -> np.ndarray:
    local = (points - item["position"]) @ item["rotation"]
    if item["kind"] == "box":
        return np.all(np.abs(local) <= 0.5 * np.asarray(item["size"]), axis=1)
    if item["kind"] == "cylinder":
        radial = local[:, 0] ** 2 + local[:, 1] ** 2 <= item["radius"] ** 2
        return radial & (np.abs(local[:, 2]) <= 0.5 * item["length"])
    if item["kind"] == "mesh":
        return item["geometry"].contains(local)
    if item["kind"] == "mesh_hull":
        return item["geometry"].contains_filled(local)
    return np.einsum("ij,ij->i", local, local) <= item["radius"] ** 2


def contains(
    spec, points, *, include_inserts: bool = False, fill_loops: bool = False
) -> np.ndarray:
    """(P,) bool: which ``points`` (P, 3), body frame, lie in the conductor (or in an insert, with
    ``include_inserts``; or in a loop's hole, with ``fill_loops``: ``_filled``)."""
    shape = normalize_shape(spec)
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    conductor = _filled(shape) if fill_loops else shape
    count = np.zeros(len(points))
    for item in _primitives(conductor, np.eye(3), np.zeros(3), "conductor"):
        count += item["sign"] * _inside_primitive(item, points)
    inside = count > 0.5
    if include_inserts:
        counts: dict[int, np.ndarray] = {}
        for item in signed_primitives(shape, include_inserts=True):
            if item["role"] == "insert":
                k = item["insert_index"]
                counts[k] = counts.get(k, 0.0) + item["sign"] * _inside_primitive(item, points)
        for value in counts.values():
            inside |= value > 0.5
    return inside


def visual_primitives(spec) -> list[dict]:
    """Solid boxes, cylinders and spheres that draw the shape (no boolean subtraction needed).

    Each item: ``{"kind", "size" | "radius" (+ "length"), "rotation" (3, 3) body_R_geometry,
    "position" (3,), "role": "conductor" | "insert", "conductivity": the piece's own sigma or None
    (the object's)}``, a mesh as ``{"kind": "mesh", "geometry": mesh_files.MeshGeometry, ...}``
    (``mesh_files.obj_for_drawing`` writes it for Drake's ``Mesh``).  Cylinders lie along their own
    z (as Drake's ``Cylinder``); open boxes are drawn as five plates, frames as four bars.
    """
    shape = normalize_shape(spec)
    out = _visual(shape, np.eye(3), np.zeros(3), "conductor", shape.get("conductivity"))
    for insert in shape.get("inserts", []):
        out.extend(
            _visual(
                insert["shape"], rpy_matrix(insert["rpy_deg"]), np.array(insert["offset"]), "insert"
            )
        )
    return out


def _visual(
    shape: dict, rotation: np.ndarray, position: np.ndarray, role: str, conductivity=None
) -> list[dict]:
    conductivity = shape.get("conductivity", conductivity)  # a piece's own sigma wins

    def box(size, local=(0.0, 0.0, 0.0)):
        return {
            "kind": "box",
            "size": [float(s) for s in size],
            "rotation": rotation.copy(),
            "position": position + rotation @ np.asarray(local, dtype=float),
            "role": role,
            "conductivity": conductivity,
        }

    kind = shape["kind"]
    if kind == "open_box":
        a, b, c = shape["size"]
        t = shape["wall_thickness"]
        return [
            box([a, b, t], (0.0, 0.0, -0.5 * (c - t))),
            box([t, b, c - t], (0.5 * (a - t), 0.0, 0.5 * t)),
            box([t, b, c - t], (-0.5 * (a - t), 0.0, 0.5 * t)),
            box([a - 2 * t, t, c - t], (0.0, 0.5 * (b - t), 0.5 * t)),
            box([a - 2 * t, t, c - t], (0.0, -0.5 * (b - t), 0.5 * t)),
        ]
    if kind == "square_frame":
        s, w, h = shape["side"], shape["bar_width"], shape["bar_height"]
        return [
            box([s + w, w, h], (0.0, 0.5 * s, 0.0)),
            box([s + w, w, h], (0.0, -0.5 * s, 0.0)),
            box([w, s - w, h], (0.5 * s, 0.0, 0.0)),
            box([w, s - w, h], (-0.5 * s, 0.0, 0.0)),
        ]
    if kind == "union":
        out = []
        for part in shape["parts"]:
            out.extend(
                _visual(
                    part["shape"],
                    rotation @ rpy_matrix(part["rpy_deg"]),
                    position + rotation @ np.array(part["offset"]),
                    role,
                    conductivity,
                )
            )
        return out
    items = [item for item in _primitives(shape, rotation, position, role) if item["sign"] > 0]
    for item in items:  # a hollow sphere draws as its outer surface
        item.pop("sign")
        item["conductivity"] = conductivity
    return items
