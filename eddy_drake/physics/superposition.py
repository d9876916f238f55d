"""Superposition (the paper's §6): every source driven at once, the wrench as a quadratic form.

Commands.  Each source i is commanded a complex dipole phasor M_i in C^3 at the common frequency
w = 2 pi f: its dipole is m_i(t) = Re[M_i e^{jwt}], any elliptical, linear or rotating dipole.  A
dipole of strength m rotating right-handedly about omega_hat = u x v is M = m (u - j v)
(``rotating_phasor``).  The stacked command is M = (M_1, ..., M_n) in C^{3n}.

Wrench.  The fields of all sources superpose exactly (Maxwell's equations are linear), so the field
phasor at the object is linear in M and every time-averaged force and torque is a Hermitian
quadratic form in it:

    w_k = Re(M^H H_k M) = M^H H_k M,   H_k = H_k^H in C^{3n x 3n},   k = fx, fy, fz, tx, ty, tz.

The cross terms H_k[i, j] (i != j) are what one-at-a-time actuation (M_j = 0 for all j but one)
cannot use, and why Eq. 1 cannot superpose: the wrench of two sources is not the sum of their
wrenches.

Models (pluggable: anything with ``source_count`` and ``wrench_matrices(sphere_position)``):

* ``DipoleOrderModel``: the far-field first-principles model of ``physics_model`` (the sphere's
  induced dipole with the Landau-Lifshitz polarizability, force from the field gradient), written
  as H_k.  With the e^{+jwt} phasors used here the polarizability is conj(alpha) of
  ``physics_model`` (which uses e^{-iwt}); the field phasor is B = D M and its gradient
  d_k B = E_k M with D, E_k real (3, 3n) (static point-dipole fields of unit moments); the induced
  moment is conj(alpha) B / mu0; the time averages <Re a e^{jwt} Re b e^{jwt}> = Re(a . conj b)/2
  give

      f_k   = Re(M^H [conj(alpha) / (2 mu0)] E_k^T D M)
      tau_k = Re(M^H [conj(alpha) / (2 mu0)] D^T X_k^T D M),   (X_k)_ij = eps_kij,

  and H_k is the Hermitian part of each bracket.
* ``ExactSphereModel``: ``eddy_drake.physics.exact.phasor_wrench_matrices`` (the sphere's full multipole
  response), the model of the physical world.

Limits: ``eddy_drake.rig.phasor_drive`` (exact peaks over the cycle of the coil currents, the supply
and the dipole; ``limit_phasors`` scales each source into them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eddy_drake.common.options import SuperpositionModel
from eddy_drake.common.validation import (
    CONDUCTIVITY_RANGE,
    FREQUENCY_RANGE,
    LENGTH_RANGE,
    as_finite_array,
    as_positive_array,
    as_unit_vectors,
    check_magnitude,
    check_vector_lengths,
)
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ
from eddy_drake.physics.phase_reference import rotation_plane_basis
from eddy_drake.physics.physics_model import dipole_field_and_gradient, polarizability
from eddy_drake.physics.sphere_dipole import MU0

# (X_k)_ij = eps_kij: (a x b)_k = a^T X_k b.
_LEVI_CIVITA = np.zeros((3, 3, 3))
for _k, _i, _j in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _LEVI_CIVITA[_k, _i, _j] = 1.0
    _LEVI_CIVITA[_k, _j, _i] = -1.0


# ---------------------------------------------------------------------------------------------
# Phasors.
# ---------------------------------------------------------------------------------------------


def rotating_phasor(dipole_strength, omega_hat) -> np.ndarray:
    """M = m (u - j v) (..., 3): m(t) = m (u cos wt + v sin wt), right-handed about omega_hat.

    (u, v) is the driver's phase reference (``phase_reference.rotation_plane_basis``), so the phasor
    reproduces the one-source driver's dipole exactly, phase included.
    """
    omega_hat = as_unit_vectors("omega_hat", omega_hat)
    u, v = rotation_plane_basis(omega_hat)
    return as_finite_array("dipole_strength", dipole_strength)[..., None] * (u - 1j * v)


def stack(phasors) -> np.ndarray:
    """(n, 3) per-source phasors -> the stacked (3n,) command."""
    return np.asarray(phasors, dtype=complex).reshape(-1)


def quadratic_wrench(matrices, phasors) -> np.ndarray:
    """w_k = Re(M^H H_k M) (..., 6) for H (6, 3n, 3n) and stacked phasors M (..., 3n)."""
    m = np.asarray(phasors, dtype=complex)
    return np.real(np.einsum("...a,kab,...b->...k", m.conj(), np.asarray(matrices), m))


def hermitian_part(matrices) -> np.ndarray:
    """(H + H^H) / 2 over the last two axes."""
    matrices = np.asarray(matrices)
    return 0.5 * (matrices + np.conj(np.swapaxes(matrices, -1, -2)))


def real_form(matrices) -> np.ndarray:
    """The real symmetric P_k (6, 6n, 6n) with Re(M^H H_k M) = x^T P_k x, x = (Re M, Im M)."""
    h = hermitian_part(matrices)
    top = np.concatenate((h.real, -h.imag), axis=-1)
    bottom = np.concatenate((h.imag, h.real), axis=-1)
    return np.concatenate((top, bottom), axis=-2)


# ---------------------------------------------------------------------------------------------
# Models of the wrench.
# ---------------------------------------------------------------------------------------------


def _positions(name: str, value) -> np.ndarray:
    positions = as_finite_array(name, value)
    if positions.ndim == 1 and positions.shape == (3,):
        positions = positions[None]
    if positions.ndim != 2 or positions.shape[1] != 3 or len(positions) == 0:
        raise ValueError(f"{name}: expected shape (n, 3), got {positions.shape}")
    return positions


def field_matrices(source_positions, sphere_position) -> tuple[np.ndarray, np.ndarray]:
    """D (3, 3n) and E (3, 3, 3n), E[k] = d_k D: field and gradient at the sphere per unit moment.

    Column 3 i + c is the static field of a unit dipole along world axis c at source i.
    Preconditions: the sphere centre is at none of the sources.
    """
    rho = np.asarray(sphere_position, dtype=float)[None, None, :] - source_positions[:, None, :]
    moments = np.broadcast_to(np.eye(3), (len(source_positions), 3, 3))
    field, gradient = dipole_field_and_gradient(moments, rho)  # (n, c, j), (n, c, k, j)
    d = field.reshape(-1, 3).T  # (j, 3n)
    e = np.transpose(gradient, (2, 3, 0, 1)).reshape(3, 3, -1)  # (k, j, 3n)
    return d, e


@dataclass(frozen=True)
class _SphereModel:
    """The sources and the sphere of a wrench model, validated (the two models' shared part).

    Args:
        source_positions: (n, 3) source centres, m.
        radius: sphere radius, m.
        conductivity: S/m.
        frequency_hz: the common frequency, Hz.
    """

    source_positions: np.ndarray
    radius: float
    conductivity: float
    frequency_hz: float = DEFAULT_FREQUENCY_HZ

    def __post_init__(self):
        object.__setattr__(
            self, "source_positions", _positions("source_positions", self.source_positions)
        )
        ranges = {"radius": LENGTH_RANGE, "conductivity": CONDUCTIVITY_RANGE}
        ranges["frequency_hz"] = FREQUENCY_RANGE
        for name, (low, high) in ranges.items():
            value = as_positive_array(name, getattr(self, name))
            object.__setattr__(self, name, float(check_magnitude(name, value, high, low)))
        check_magnitude("source_positions", self.source_positions, LENGTH_RANGE[1])

    def _checked_position(self, sphere_position) -> np.ndarray:
        """The sphere centre (3,), finite and within ``validation.LENGTH_RANGE`` of the origin."""
        return check_vector_lengths(
            "sphere_position", sphere_position, None, LENGTH_RANGE[1]
        ).reshape(3)

    @property
    def source_count(self) -> int:
        return len(self.source_positions)


@dataclass(frozen=True)
class DipoleOrderModel(_SphereModel):
    """H_k of the far-field dipole-order model (``physics_model``): valid for rho >> radius.

    Args:
        source_positions: (n, 3) source centres, m.
        radius: sphere radius, m.
        conductivity: S/m.
        frequency_hz: the common frequency, Hz.
    """

    def __post_init__(self):
        super().__post_init__()
        alpha = complex(polarizability(self.radius, self.conductivity, self.frequency_hz))
        object.__setattr__(self, "_scale", np.conj(alpha) / (2.0 * MU0))

    def wrench_matrices(self, sphere_position) -> np.ndarray:
        """Hermitian H (6, 3n, 3n) at the sphere centre (world frame, wrench about the centre)."""
        sphere_position = self._checked_position(sphere_position)
        distance = np.linalg.norm(sphere_position - self.source_positions, axis=1)
        if (distance <= self.radius).any():
            raise ValueError(
                f"sphere_position: sources {np.flatnonzero(distance <= self.radius).tolist()} "
                f"lie inside the sphere (|rho| <= radius = {self.radius})"
            )
        d, e = field_matrices(self.source_positions, sphere_position)
        force = np.einsum("kja,jb->kab", e, d)
        torque = np.einsum("ja,kij,ib->kab", d, _LEVI_CIVITA, d)  # D^T X_k^T D
        return hermitian_part(self._scale * np.concatenate((force, torque), axis=0))


@dataclass(frozen=True)
class ExactSphereModel(_SphereModel):
    """H_k of the sphere's exact multipole response (``eddy_drake.physics.exact``), the physical world.

    Args: as ``DipoleOrderModel``.
    """

    def wrench_matrices(self, sphere_position) -> np.ndarray:
        from eddy_drake.physics import exact  # the exact world is optional for this module

        sphere_position = self._checked_position(sphere_position)
        return exact.phasor_wrench_matrices(
            sphere_position,
            self.source_positions,
            self.radius,
            self.conductivity,
            frequency_hz=self.frequency_hz,
        )


def polarizability_basis(source_positions, sphere_positions, phasors) -> np.ndarray:
    """(P, 6, 2) basis of the dipole-order wrench in the polarizability: w = basis @ (Re a, Im a).

    For the sphere at ``sphere_positions[p]`` (P, 3) and the sources' phasors ``phasors[p]``
    (P, n, 3) the wrench of ``DipoleOrderModel`` is w_k = Re(conj(a) z_k), a the polarizability of
    ``physics_model.polarizability`` (e^{-iwt}), with z_k = (E_k M)^H (D M) / (2 mu0) (force) and
    z_k = (B x conj(B))_k / (2 mu0) (torque), B = D M the field phasor: linear in (Re a, Im a),
    so identification (Section 4) can factor the parameters out of a batch of superposed commands.
    """
    sources = _positions("source_positions", source_positions)
    centres = np.asarray(sphere_positions, dtype=float).reshape(-1, 3)
    m = np.asarray(phasors, dtype=complex).reshape(len(centres), len(sources), 3)
    rho = centres[:, None, :] - sources[None, :, :]
    field_re, gradient_re = dipole_field_and_gradient(m.real, rho)
    field_im, gradient_im = dipole_field_and_gradient(m.imag, rho)
    field = (field_re + 1j * field_im).sum(axis=1)  # (P, j)
    gradient = (gradient_re + 1j * gradient_im).sum(axis=1)  # (P, k, j): d_k B_j
    force = np.einsum("pkj,pj->pk", gradient.conj(), field)
    torque = np.cross(field, field.conj())
    z = np.concatenate((force, torque), axis=1) / (2.0 * MU0)
    return np.stack((z.real, z.imag), axis=-1)


MODELS: dict[SuperpositionModel, type] = {
    "dipole_order": DipoleOrderModel,
    "exact": ExactSphereModel,
}


def make_model(
    name: SuperpositionModel,
    source_positions,
    radius,
    conductivity,
    *,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
):
    """A wrench model by name ("dipole_order" or "exact")."""
    if name not in MODELS:
        raise ValueError(f"model: expected one of {sorted(MODELS)}, got {name!r}")
    return MODELS[name](source_positions, radius, conductivity, frequency_hz)
