"""The simulated world's wrench on a rigid object from per-source dipole commands.

Each conductive sphere of the object feels Eqs. 1-16 (or the first-principles model) at its own
centre; the spheres are electrically isolated, so their wrenches add, and each is moved to the body
origin: tau_B = sum_i tau_i + (p_i - p_B) x f_i.  Sources superpose here only because the driver
activates one at a time (the paper's §6: real wrenches from several sources do not superpose).
"""

from __future__ import annotations

import numpy as np

from eddy_drake import wrench_model
from eddy_drake.layouts import DIPOLE_COMMAND_WIDTH
from eddy_drake.objects import RigidObject

TRUTH_MODELS = ("fea", "experiment", "physics")


class ObjectWrenchModel:
    """Precomputes the per-sphere arrays of a ``RigidObject`` for fast repeated evaluation."""

    def __init__(self, rigid_object: RigidObject, source_positions, truth_model: str = "fea"):
        if truth_model not in TRUTH_MODELS:
            raise ValueError(f"truth_model: must be one of {TRUTH_MODELS} (got {truth_model!r})")
        self.truth_model = truth_model
        self.source_positions = np.asarray(source_positions, dtype=float).reshape(-1, 3)
        self.offsets = np.array([s.offset for s in rigid_object.spheres], dtype=float)
        self.radii = np.array([s.radius for s in rigid_object.spheres])
        self.conductivities = np.array([s.conductivity for s in rigid_object.spheres])
        self._table = (
            None if truth_model == "physics" else wrench_model.coefficient_set(truth_model)
        )

    def wrench(self, body_position, body_rotation, dipole_commands) -> np.ndarray:
        """[f (3), tau (3)] on the body, about its origin, in the world frame.

        Args:
            body_position: (3,) world position of the body origin.
            body_rotation: (3, 3) world_R_body.
            dipole_commands: (n * 5,) per source [m, omega_hat (3), frequency_hz] (layouts.py).
        """
        commands = np.asarray(dipole_commands, dtype=float).reshape(-1, DIPOLE_COMMAND_WIDTH)
        active = np.flatnonzero(commands[:, 0] > 0.0)
        total = np.zeros(6)
        if active.size == 0:
            return total
        lever = self.offsets @ np.asarray(body_rotation).T  # (s, 3) world offsets of the spheres
        centres = np.asarray(body_position) + lever
        for source in active:
            m, ox, oy, oz, frequency = commands[source]
            rho = centres - self.source_positions[source]  # (s, 3)
            omega_hat = np.array([ox, oy, oz])
            omega_hat /= np.sqrt(omega_hat @ omega_hat)
            if self._table is None:
                from eddy_drake import physics_model  # only the physics truth needs it

                per_sphere = physics_model.sphere_wrench(
                    rho, omega_hat, m, self.radii, self.conductivities, frequency_hz=frequency
                )
            else:
                distance = np.sqrt(np.einsum("ij,ij->i", rho, rho))
                # Inside a sphere the model has no meaning; the walls of a real source prevent it.
                distance = np.maximum(distance, 1.01 * self.radii)
                magnitudes = (m * m) * wrench_model.canonical_magnitudes_per_dipole_squared(
                    distance, self.radii, self.conductivities, frequency, self._table
                )
                per_sphere = wrench_model.wrench_from_magnitudes(
                    rho / distance[:, None], omega_hat, magnitudes
                )
            force = per_sphere[:, :3]
            total[:3] += force.sum(axis=0)
            total[3:] += per_sphere[:, 3:].sum(axis=0) + wrench_model.cross(lever, force).sum(
                axis=0
            )
        return total
