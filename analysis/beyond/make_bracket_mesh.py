"""Writes the shipped bracket mesh: an aluminium L-bracket with a rounded bend, as an STL.

The bracket (a part one might find loose in a tank or in orbit): a horizontal leg and a vertical
leg of one plate of ``THICKNESS``, joined by a bend of inner radius ``BEND_RADIUS``, ``WIDTH``
wide.  The profile (x, z) is a strip along the plate's centre line (straight legs, the bend in
``BEND_SEGMENTS`` arcs), offset by +-t/2 along its normal; the solid is the strip extruded along y:
quads between the outer and inner edges on both caps, the outer, inner and end faces between the
caps.  Every dimension is a choice (the paper has no bracket).

    python -m analysis.beyond.make_bracket_mesh [--out eddy_drake/scenario/meshes/bracket.stl]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = ROOT / "eddy_drake" / "scenario" / "meshes" / "bracket.stl"

HORIZONTAL_LEG = 0.045  # m, the straight part of the lower leg (choice)
VERTICAL_LEG = 0.030  # m, the straight part of the upright leg (choice)
WIDTH = 0.030  # m, along y (choice)
THICKNESS = 0.004  # m (choice)
BEND_RADIUS = 0.006  # m, the centre line's radius in the bend (choice)
BEND_SEGMENTS = 8


def centre_line() -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 2) in (x, z) along the plate's centre line, and their unit normals (N, 2)."""
    angles = np.linspace(-0.5 * np.pi, 0.0, BEND_SEGMENTS + 1)  # the bend, about (0, R)
    bend = np.stack([BEND_RADIUS * np.cos(angles), BEND_RADIUS + BEND_RADIUS * np.sin(angles)], 1)
    bend_normals = -np.stack([np.cos(angles), np.sin(angles)], 1)  # towards the bend's centre
    start = np.array([[-HORIZONTAL_LEG, 0.0]])
    end = np.array([[BEND_RADIUS, BEND_RADIUS + VERTICAL_LEG]])
    points = np.concatenate([start, bend, end])
    normals = np.concatenate([[[0.0, 1.0]], bend_normals, [[-1.0, 0.0]]])
    return points, normals


def bracket_triangles() -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), faces (F, 3)) of the closed bracket, outward-wound."""
    points, normals = centre_line()
    inner = points + 0.5 * THICKNESS * normals
    outer = points - 0.5 * THICKNESS * normals
    n = len(points)
    vertices = []
    for y in (-0.5 * WIDTH, 0.5 * WIDTH):
        for profile in (outer, inner):
            vertices += [[x, y, z] for x, z in profile]
    vertices = np.array(vertices)

    def index(cap, side, k):  # cap 0: y < 0, 1: y > 0; side 0 outer, 1 inner
        return (2 * cap + side) * n + k

    faces = []
    for k in range(n - 1):
        for cap in (0, 1):  # the two caps, a quad per segment
            a, b = index(cap, 0, k), index(cap, 0, k + 1)
            c, d = index(cap, 1, k + 1), index(cap, 1, k)
            faces += [[a, b, c], [a, c, d]] if cap == 1 else [[a, c, b], [a, d, c]]
        for side in (0, 1):  # the outer and inner faces between the caps
            a, b = index(0, side, k), index(0, side, k + 1)
            c, d = index(1, side, k + 1), index(1, side, k)
            faces += [[a, b, c], [a, c, d]] if side == 1 else [[a, c, b], [a, d, c]]
    for k in (0, n - 1):  # the two end faces
        a, b, c, d = index(0, 0, k), index(0, 1, k), index(1, 1, k), index(1, 0, k)
        faces += [[a, b, c], [a, c, d]]
    return vertices, np.array(faces)


def main(argv=None) -> None:
    import trimesh

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    vertices, faces = bracket_triangles()
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    mesh.fix_normals()  # whatever winding the loops above gave, outward
    assert mesh.is_watertight and mesh.volume > 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(args.out)
    print(f"{args.out}: {len(mesh.faces)} triangles, volume {mesh.volume * 1e6:.2f} cm^3")


if __name__ == "__main__":
    main()
