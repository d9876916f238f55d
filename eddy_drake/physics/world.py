"""The simulated world's wrench on a rigid object from per-source dipole commands.

Truth models (``object.truth_model``): ``exact`` (the default: each sphere's full multipole
eddy-current solution, ``eddy_drake.physics.exact``), ``physics`` (its dipole-order term,
``physics_model``), or a Table 1 set ``fea`` / ``experiment`` (Eqs. 1-16, the paper's fitted model).
Each conductive sphere of the object feels its model at its own centre; the spheres are
electrically isolated, so their wrenches add, and each is moved to the body origin:
tau_B = sum_i tau_i + (p_i - p_B) x f_i.  Sources superpose here only because the driver activates
one at a time (the paper's §6: real wrenches from several sources do not superpose).

``phasor_wrench`` is the world of superposition (§6): every source's dipole phasor at once
(m_i(t) = Re[M_i e^{jwt}]), the fields summed before the wrench is taken, w_k = Re(M^H H_k M) per
sphere (``exact.phasor_wrench_matrices``, or ``superposition.DipoleOrderModel`` for ``physics``)
or the FEM object's quadratic form in the field's coefficients (``fem.WorldObject.wrench``).  The
Table 1 sets (``fea``, ``experiment``) are fits of one rotating source and have no such form.

``exact`` is exact for spheres and for composites of isolated spheres.  For connected conductors
(the §5.7 library objects, the iron-insert boxes, and every other scenario shape: box, cylinder,
open box, square frame, assemblies with rotated parts) it uses the object's real shape
(``shapes``) and its finite-element response (``fem``: the wrench as a quadratic form in the
coefficients of the field's least-squares fit over the conductor, shipped precomputed or computed
on first use and cached): each active
source's rotating dipole M = m (u - j v) is fitted in the body frame; a source too close for the
fit raises ``fem.FitError`` naming the object and the distance.  The sphere
lattices of ``object_library`` stay the bodies of the other truth models and of the dynamics.
"""

from __future__ import annotations

import numpy as np

from eddy_drake.common.kernel_arrays import kernel_array
from eddy_drake.common.layouts import DIPOLE_COMMAND_WIDTH
from eddy_drake.common.options import SuperposingTruthModel, Table1Set, TruthModel, choices
from eddy_drake.physics import exact, wrench_model
from eddy_drake.physics.objects import RigidObject

TRUTH_MODELS = choices(TruthModel)
DEFAULT_TRUTH_MODEL: TruthModel = "exact"
#: The truth models in which the fields of several sources superpose (``phasor_wrench``).
SUPERPOSING_TRUTH_MODELS = choices(SuperposingTruthModel)


def exact_unavailable_reason(object_name: str) -> str | None:
    """Why ``truth_model: exact`` cannot represent the object named ``object_name``, or None.

    A library object needs its shipped FEM response (computing one takes minutes and ngsolve).
    """
    conductor = library_conductor(object_name)
    if conductor is None:
        return None
    from eddy_drake.physics import fem

    if fem.is_shipped(*conductor):
        return None
    return (
        f"'exact' has no shipped FEM response for {object_name!r} yet (compute it with "
        f"'python -m analysis.beyond.fem_responses {object_name}'); use 'fea', 'experiment' or 'physics'"
    )


def fem_only_reason(object_name: str, truth_model: str) -> str | None:
    """Why a truth model other than ``exact`` cannot represent ``object_name`` (iron inserts)."""
    from eddy_drake.physics.object_library import IRON_INSERT_NAMES

    key = str(object_name).replace("aluminium", "aluminum")
    if key in IRON_INSERT_NAMES and truth_model != "exact":
        return (
            f"the object {object_name!r} has an iron insert; only 'exact' (its FEM response) "
            f"models the magnetisation force, {truth_model!r} does not"
        )
    return None


def library_conductor(object_name: str):
    """(shape, conductivity) of the FEM conductor the ``exact`` world uses for a library object
    (not for the ``_uncalibrated`` lattices, which are isolated spheres), or None."""
    from eddy_drake.physics import fem

    return fem.library_conductor(object_name)


class ObjectWrenchModel:
    """Precomputes the per-sphere arrays of a ``RigidObject`` for fast repeated evaluation."""

    def __init__(
        self,
        rigid_object: RigidObject,
        source_positions,
        truth_model: TruthModel = DEFAULT_TRUTH_MODEL,
        *,
        conductor=None,
        library_name: str | None = None,
        motion_induced: bool = False,
        name: str | None = None,
    ):
        """``library_name``: the ``object_library`` name when ``rigid_object`` stands in for one
        (the exact world then solves its real shape by FEM; the cuboid lattice shares the name
        copper_cuboid, so the name is passed, not read); ``conductor``: optional (shape dict,
        conductivity) the exact world solves by FEM instead of the object's spheres;
        ``motion_induced``: the exact spheres respond to the body's spin (``wrench``'s
        ``angular_velocity``; ``exact`` module docstring), the other truths ignore it; ``name``:
        what a ``fem.FitError`` calls the object (default the library name)."""
        if truth_model not in TRUTH_MODELS:
            raise ValueError(f"truth_model: must be one of {TRUTH_MODELS} (got {truth_model!r})")
        if library_name is not None:
            reason = fem_only_reason(library_name, truth_model)
            if reason is not None:
                raise ValueError(f"truth_model: {reason}")
        self._fem = None
        if truth_model == "exact":
            if conductor is None and library_name is not None:
                reason = exact_unavailable_reason(library_name)
                if reason is not None:
                    raise ValueError(f"truth_model: {reason}")
                conductor = library_conductor(library_name)
            if conductor is not None:
                from eddy_drake.physics import fem

                self._fem = fem.WorldObject(*conductor, name=library_name or name)
        self.truth_model = truth_model
        self.motion_induced = bool(motion_induced) and truth_model == "exact" and self._fem is None
        # Contiguous and writeable once here: the kernels take rows of it every step.
        self.source_positions = kernel_array(source_positions).reshape(-1, 3)
        self.offsets = np.array([s.offset for s in rigid_object.spheres], dtype=float)
        self.radii = np.array([s.radius for s in rigid_object.spheres])
        self.conductivities = np.array([s.conductivity for s in rigid_object.spheres])
        #: Each sphere's cavity radius (0: solid); a hollow sphere has only the exact response.
        self.inner_radii = np.array([s.inner_radius for s in rigid_object.spheres])
        if truth_model != "exact" and np.any(self.inner_radii > 0.0):
            raise ValueError(
                f"truth_model: {truth_model!r} models solid spheres; a hollow sphere "
                "(inner_radius > 0) is simulated by truth_model 'exact'"
            )
        self._table = (
            wrench_model.coefficient_set(truth_model) if truth_model in choices(Table1Set) else None
        )
        self._exact = (
            exact.RotatingSourceEvaluator(
                self.radii, self.conductivities, inner_radii=self.inner_radii
            )
            if truth_model == "exact"
            else None
        )

    def prepare(self, frequency_hz: float) -> None:
        """Loads the FEM response at ``frequency_hz`` now (computing it on first use, with its
        progress bar) rather than at the first wrench; nothing for the analytic models."""
        if self._fem is not None:
            self._fem.response_at(frequency_hz)

    def wrench(
        self, body_position, body_rotation, dipole_commands, angular_velocity=None
    ) -> np.ndarray:
        """[f (3), tau (3)] on the body, about its origin, in the world frame.

        Args:
            body_position: (3,) world position of the body origin.
            body_rotation: (3, 3) world_R_body.
            dipole_commands: (n * 5,) per source [m, omega_hat (3), frequency_hz] (layouts.py).
            angular_velocity: (3,) the body's world-frame angular velocity, rad/s; used when
                ``motion_induced`` (every sphere spins about its own centre at it; the spheres'
                translation, omega x offset, is left out: v / (rho w) is tiny, notes).
        """
        if self._fem is not None:  # one source at a time, as the driver activates them (module doc)
            return self._fem.commands_wrench(
                body_position, body_rotation, self.source_positions, dipole_commands
            )
        spin = angular_velocity if self.motion_induced else None
        commands = np.asarray(dipole_commands, dtype=float).reshape(-1, DIPOLE_COMMAND_WIDTH)
        active = np.flatnonzero(commands[:, 0] > 0.0)
        total = np.zeros(6)
        if active.size == 0:
            return total
        # The fused path covers the exact spheres, at rest or spinning; the general loop below
        # grows the chi_l tables when a source comes closer than they resolve.
        if self._exact is not None:
            fused = self._exact_wrench(body_position, body_rotation, commands, active, spin)
            if fused is not None:
                return fused
        lever = self.offsets @ np.asarray(body_rotation).T  # (s, 3) world offsets of the spheres
        centres = np.asarray(body_position) + lever
        for source in active:
            m, ox, oy, oz, frequency = commands[source]
            rho = centres - self.source_positions[source]  # (s, 3)
            omega_hat = np.array([ox, oy, oz])
            omega_hat /= np.sqrt(omega_hat @ omega_hat)
            if self._exact is not None:
                distance = np.sqrt(np.einsum("ij,ij->i", rho, rho))
                # Inside a sphere there is no solution; the walls of a real source prevent it.
                floor = 1.01 * self.radii
                if np.any(distance < floor):
                    rho = rho * (np.maximum(distance, floor) / distance)[:, None]
                per_sphere = self._exact.wrenches(rho, omega_hat, m, frequency, spin)
            elif self._table is None:
                from eddy_drake.physics import physics_model  # only the physics truth needs it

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

    def _exact_wrench(
        self, body_position, body_rotation, commands, active, spin=None
    ) -> np.ndarray | None:
        """The exact world's fused path (``exact.RotatingSourceEvaluator.object_wrench``), or None
        when a source is so close that the series needs a longer table (the general loop below
        grows it)."""
        position = kernel_array(body_position)
        rotation = kernel_array(body_rotation)
        if spin is not None:
            spin = kernel_array(spin).reshape(3)
        commands = kernel_array(commands)
        total = np.zeros(6)
        part = np.empty(6)
        for source in active:
            row = commands[source]
            if not self._exact.object_wrench(
                position,
                rotation,
                self.offsets,
                self.source_positions[source],
                row[1:4],
                row[0],
                row[4],
                part,
                spin,
            ):
                return None
            total += part
        return total

    def phasor_wrench(
        self, body_position, body_rotation, phasors, frequency_hz, angular_velocity=None
    ) -> np.ndarray:
        """[f (3), tau (3)] on the body, about its origin, world frame, from every source at once.

        Args:
            body_position: (3,) world position of the body origin.
            body_rotation: (3, 3) world_R_body.
            phasors: (n, 3) complex dipole phasors, A m^2, world frame (zero: source off).
            frequency_hz: the common frequency, Hz.
            angular_velocity: (3,) the body's angular velocity, rad/s (used when
                ``motion_induced``, as in ``wrench``).

        Raises:
            ValueError: for a truth model whose fields do not superpose (Table 1 sets).
        """
        if self.truth_model not in SUPERPOSING_TRUTH_MODELS:
            raise ValueError(
                f"truth_model: {self.truth_model!r} is a fit of one rotating source and does not "
                f"superpose; use one of {list(SUPERPOSING_TRUTH_MODELS)}"
            )
        m = np.asarray(phasors, dtype=complex).reshape(-1, 3)
        on = np.flatnonzero(np.any(m != 0.0, axis=1))
        total = np.zeros(6)
        if on.size == 0:
            return total
        sources, m = self.source_positions[on], m[on]
        if self._fem is not None:
            return self._fem.wrench(body_position, body_rotation, sources, m, frequency_hz)
        from eddy_drake.physics import superposition

        lever = self.offsets @ np.asarray(body_rotation).T
        centres = np.asarray(body_position) + lever
        stacked = m.reshape(-1)
        for k, centre in enumerate(centres):
            rho = centre - sources
            distance = np.sqrt(np.einsum("ij,ij->i", rho, rho))
            # Inside a sphere there is no solution; the walls of a real source prevent it.
            floor = 1.01 * self.radii[k]
            placed = sources
            if np.any(distance < floor):
                placed = centre - rho * (np.maximum(distance, floor) / distance)[:, None]
            if self.truth_model == "exact":
                matrices = exact.phasor_wrench_matrices(
                    centre,
                    placed,
                    self.radii[k],
                    self.conductivities[k],
                    inner_radius=self.inner_radii[k],
                    frequency_hz=frequency_hz,
                    angular_velocity=angular_velocity if self.motion_induced else None,
                )
            else:
                matrices = superposition.DipoleOrderModel(
                    placed, self.radii[k], self.conductivities[k], frequency_hz
                ).wrench_matrices(centre)
            wrench = superposition.quadratic_wrench(matrices, stacked)
            total[:3] += wrench[:3]
            total[3:] += wrench[3:] + np.cross(lever[k], wrench[:3])
        return total
