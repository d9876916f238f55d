"""The wrench on a known object as Hermitian forms in the sources' dipole phasors (FEM response).

A ``fem.Response`` stores the time-averaged body-frame wrench of a field as Hermitian forms in
the field's fitted mode coefficients d (K,): w_body,k = 1/2 Re(d^T F_k conj(d)).  The sources'
field at the fit points is linear in their stacked world-frame phasors M (3n,) and real-valued
per unit moment (a static point-dipole field), so d = C M with C = P G real (K, 3n): P the
response's projector (K, 3Q), G (3Q, 3n) the field at the Q fit points of a unit dipole along
each world axis at each source, seen in the body frame (body moment R^T M, R = world_R_body).
So, for a fixed pose and fixed source positions,

    w_body,k = Re(M^H Hb_k M),   Hb_k = 1/2 C^T conj(F_k) C   (Hermitian: F_k is, C is real),

(M^T X conj(M) is a scalar, equal to its transpose conj(M)^T X^T M, and F_k^T = conj(F_k)), and
the world-frame forms are H_f = R Hb_f, H_tau = R Hb_tau component-wise.  With F_k = A_k + j B_k
(A_k symmetric, B_k antisymmetric) and T_k = A_k + B_k one real product gives both parts:
Z_k = C^T T_k C has symmetric part C^T A_k C and antisymmetric part C^T B_k C, so
Hb_k = 1/2 (sym Z_k - j antisym Z_k).  These forms are the superposition
model of ``eddy_drake.physics.superposition`` (w_k = Re(M^H H_k M), §6) for an object of any
shape, including the iron inserts' pull (the response carries their magnetisation force).

One source at a time (Eqs. 17-18).  Source i rotating right-handedly about omega_hat = u x v with
strength m has M_i = m (u - j v).  With its diagonal block H_ii,k = S_k + j A_k (S_k symmetric,
A_k antisymmetric, A_k x = a_k x x):

    Re(M^H H M) = m^2 [(u + jv)^T S (u - jv) + j (u + jv)^T A (u - jv)]
                = m^2 [u^T S u + v^T S v + 2 u^T A v]
                = m^2 [tr S_k - omega_hat^T S_k omega_hat - 2 a_k . omega_hat],

since u^T S u + v^T S v = tr S - omega_hat^T S omega_hat for the orthonormal triple and
u^T (a x v) = a . (v x u) = -a . omega_hat.  On the unit sphere this is the quadratic
g_k(omega_hat) = omega_hat^T (tr S_k I - S_k) omega_hat - 2 a_k . omega_hat (``rotating_forms``;
``ResponseWrenchModel.rotating_forms`` computes them at a pose without forming the blocks),
the known-shape counterpart of Eqs. 2-16 (``eddy_drake.control.response_inverse`` inverts it).

A source closer to the body origin than 1.05 x the bounding radius is moved out radially to that
distance, as the FEM world does (``fem.WorldObject.wrench``); the fit's residual is not checked
here (the world refuses a field it cannot fit).
"""

from __future__ import annotations

import numpy as np

from eddy_drake.physics import fem, shapes
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ

#: mu0 / (4 pi): the point dipole's field constant.
_DIPOLE_CONSTANT = 1e-7
#: Sources nearer than this many bounding radii are moved out to it (``fem.WorldObject.wrench``).
_NEAREST_SOURCE = 1.05


class ResponseWrenchModel:
    """H_k of an object with a known FEM response, at any pose, for fixed sources.

    Args:
        response: the object's ``fem.Response`` at the drive frequency.
        source_positions: (n, 3) world positions of the sources, m.
        single_precision: the fit's products in float32 (the stored forms are float32 already;
            the fields' coefficients then carry a relative error of order 1e-6): half the work
            of the products, for the controller; float64 (default) reproduces the FEM world to
            rounding.
    """

    def __init__(self, response: fem.Response, source_positions, single_precision: bool = False):
        positions = np.asarray(source_positions, dtype=float)
        if positions.ndim != 2 or positions.shape[1] != 3 or len(positions) == 0:
            raise ValueError(f"source_positions: expected shape (n, 3), got {positions.shape}")
        if not np.isfinite(positions).all():
            raise ValueError("source_positions: must be finite")
        self.response = response
        self.source_positions = positions
        self.scale = float(response.scale)
        self.frequency_hz = float(response.frequency_hz)
        self._dtype = np.float32 if single_precision else np.float64
        self._points = np.ascontiguousarray(response.fit_points, dtype=float)
        self._projector = np.ascontiguousarray(response.projector, dtype=self._dtype)
        forms = np.concatenate([response.force, response.torque])  # F_k, (6, K, K)
        modes = forms.shape[1]
        self._modes = modes
        # T_k = Re F_k + Im F_k (6K, K): C^T T_k C = C^T A_k C + C^T B_k C splits into its
        # symmetric and antisymmetric parts (module docstring): one real product, not two.
        self._forms_sum = np.ascontiguousarray(
            (forms.real + forms.imag).reshape(6 * modes, modes), self._dtype
        )
        self._fields = np.empty((3 * len(self._points), 3 * len(positions)), dtype=self._dtype)

    @property
    def source_count(self) -> int:
        return len(self.source_positions)

    def field_coefficients(self, object_position, object_rotation) -> np.ndarray:
        """C (K, 3n), real: the fitted mode coefficients d = C M of the stacked world phasors M."""
        position = np.asarray(object_position, dtype=float).reshape(3)
        rotation = np.asarray(object_rotation, dtype=float).reshape(3, 3)
        lever = self.source_positions - position
        distance = np.sqrt(np.einsum("ij,ij->i", lever, lever))
        floor = _NEAREST_SOURCE * self.scale
        if np.any(distance < floor):
            stretch = np.where(distance < floor, floor / np.maximum(distance, 1e-12 * floor), 1.0)
            lever = lever * stretch[:, None]
        body_sources = np.ascontiguousarray(lever @ rotation)  # R^T (s - p) per row
        from eddy_drake.physics import response_field_kernel  # numba, on first use

        response_field_kernel.unit_fields(self._points, body_sources, self._fields)
        body = self._projector @ self._fields  # (K, 3n), body-axis dipoles
        # C_i = (P G_body)_i R^T per source: world-axis dipoles (``response_field_kernel``), as
        # one (K n, 3) x (3, 3) product (a batched one over the K rows costs several times more).
        coefficients = body.reshape(-1, 3).astype(float) @ (_DIPOLE_CONSTANT * rotation.T)
        return coefficients.reshape(self._modes, -1)

    def _form_products(self, coefficients) -> np.ndarray:
        """Y = T C (6, K, 3n) for C = ``coefficients`` (K, 3n), float64."""
        native = coefficients.astype(self._dtype, copy=False)
        return (self._forms_sum @ native).astype(float).reshape(6, self._modes, -1)

    def _body_forms(self, coefficients) -> np.ndarray:
        """Hb (6, 3n, 3n) from Z = C^T T C: Hb = 1/2 (sym Z - j antisym Z) (module docstring)."""
        products = self._form_products(coefficients)
        z = coefficients.T @ products  # (6, 3n, 3n)
        z_transposed = np.swapaxes(z, -1, -2)
        return 0.25 * ((z + z_transposed) - 1j * (z - z_transposed))

    def wrench_matrices(self, object_position, object_rotation) -> np.ndarray:
        """Hermitian H (6, 3n, 3n): world-frame [f, tau about the body origin] = Re(M^H H_k M)."""
        rotation = np.asarray(object_rotation, dtype=float).reshape(3, 3)
        body = self._body_forms(self.field_coefficients(object_position, rotation))
        world = np.concatenate(
            [
                np.einsum("ij,jab->iab", rotation, body[:3]),
                np.einsum("ij,jab->iab", rotation, body[3:]),
            ]
        )
        return 0.5 * (world + np.conj(np.swapaxes(world, -1, -2)))  # Hermitian to the last bit

    def source_blocks(self, object_position, object_rotation) -> np.ndarray:
        """The diagonal blocks H_ii (n, 6, 3, 3) of ``wrench_matrices`` (each source on its own)."""
        rotation = np.asarray(object_rotation, dtype=float).reshape(3, 3)
        coefficients = self.field_coefficients(object_position, rotation)
        blocks = np.empty((self.source_count, 6, 3, 3), dtype=complex)
        from eddy_drake.physics import response_field_kernel

        response_field_kernel.source_blocks(
            coefficients, self._form_products(coefficients), rotation, blocks
        )
        return blocks

    def rotating_forms(self, object_position, object_rotation) -> tuple[np.ndarray, np.ndarray]:
        """``rotating_forms(self.source_blocks(...))`` (quadratic (n, 6, 3, 3), linear (n, 6, 3))
        without the blocks: the one-source controller's forms at the pose."""
        rotation = np.asarray(object_rotation, dtype=float).reshape(3, 3)
        coefficients = self.field_coefficients(object_position, rotation)
        quadratic = np.empty((self.source_count, 6, 3, 3))
        linear = np.empty((self.source_count, 6, 3))
        from eddy_drake.physics import response_field_kernel

        response_field_kernel.source_rotating_forms(
            coefficients, self._form_products(coefficients), rotation, quadratic, linear
        )
        return quadratic, linear


def rotating_forms(source_blocks) -> tuple[np.ndarray, np.ndarray]:
    """(quadratic (n, 6, 3, 3), linear (n, 6, 3)) of g_k(w) = w^T Q_k w + b_k . w, the wrench per
    m^2 of each source rotating about the unit axis w (module docstring), from H_ii (n, 6, 3, 3)."""
    blocks = np.asarray(source_blocks, dtype=complex)
    blocks = 0.5 * (blocks + np.conj(np.swapaxes(blocks, -1, -2)))
    symmetric, antisymmetric = blocks.real, blocks.imag
    trace = np.trace(symmetric, axis1=-2, axis2=-1)
    quadratic = trace[..., None, None] * np.eye(3) - symmetric
    # The axial vector a of A (A x = a x x): a = (A_21, A_02, A_10).
    axial = np.stack(
        [antisymmetric[..., 2, 1], antisymmetric[..., 0, 2], antisymmetric[..., 1, 0]], axis=-1
    )
    return np.ascontiguousarray(quadratic), np.ascontiguousarray(-2.0 * axial)


def shape_response(shape, conductivity: float, frequency_hz: float = DEFAULT_FREQUENCY_HZ):
    """The ``fem.Response`` the FEM world uses for ``shape`` (its degree, default mesh): loaded
    from the shipped files or the cache, computed with NGSolve when missing."""
    spec = shapes.normalize_shape(shape)
    return fem.WorldObject(spec, conductivity).response_at(frequency_hz)
