"""The suite tests the checkout it sits in: refuse to run against another tree's install.

Also the fixtures several test folders share."""

from pathlib import Path

import numpy as np
import pytest

import eddy_drake.diagrams
import eddy_drake.systems

CHECKOUT = Path(__file__).resolve().parents[1]


def pytest_configure(config):
    for package in (eddy_drake, eddy_drake.systems, eddy_drake.diagrams):
        folder = Path(package.__file__).resolve().parent
        if CHECKOUT not in folder.parents:
            raise RuntimeError(
                f"{package.__name__} is imported from {folder}, not from this checkout "
                f"({CHECKOUT}): run 'python -m pip install -e .' here first"
            )


def _object_wrench_by_hand(body, position, rotation, commands, source_positions, sphere_wrench):
    """The wrench on a rigid object of spheres, by hand: over every active source (m > 0) and every
    sphere, ``sphere_wrench(rho, omega_hat, m, radius, conductivity, frequency_hz=f)`` at the
    sphere's centre, its torque moved to the body origin (tau += lever x f).

    ``commands``: per source [m, omega_hat (3), frequency_hz] (flat or (n, 5)); ``rotation``: the
    body's world_R_body; ``source_positions``: (n, 3)."""
    total = np.zeros(6)
    for source, (m, ox, oy, oz, frequency) in enumerate(np.reshape(commands, (-1, 5))):
        if m <= 0.0:
            continue
        for sphere in body.spheres:
            lever = rotation @ np.asarray(sphere.offset)
            rho = position + lever - source_positions[source]
            w = sphere_wrench(
                rho, [ox, oy, oz], m, sphere.radius, sphere.conductivity, frequency_hz=frequency
            )
            total[:3] += w[:3]
            total[3:] += w[3:] + np.cross(lever, w[:3])
    return total


@pytest.fixture
def object_wrench_by_hand():
    """The function ``(body, position, rotation, commands, source_positions, sphere_wrench) ->
    wrench (6,)``: an object's wrench summed sphere by sphere (the reference of the world's fused
    paths)."""
    return _object_wrench_by_hand
