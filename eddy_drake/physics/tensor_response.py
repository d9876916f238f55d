"""An identified anisotropic response (§6): the body-frame low-order multipole response, linear in
its unknowns.

The paper's §6 asks for "empirical models for some additional, nonspherical objects ... with
additional variables for relative orientations".  This is the smallest model of that kind that
keeps the controller's and the estimator's algebra: the object's response to the sources' field,
written in the body frame as a complex symmetric matrix acting on the field's low-order jet at the
body origin.

Field jet.  Near the body the sources' field is curl- and divergence-free, and its Taylor jet at
the body origin is (body frame) the uniform field B0 (degree 1), the symmetric traceless gradient
G_ij = d_i B_j (degree 2, five numbers g_l = <E_l, G> in an orthonormal basis E_l of symmetric
traceless matrices), the second gradient H_ijk = d_i d_j B_k (degree 3), ...  The jet of order L
is c = (B0, g) for L = 2 and c = B0 for L = 1, scaled by a length ell: c~^(n) = ell^(n-1) c^(n).

Response.  The body's currents (eddy currents and the inserts' bound currents) answer the field
linearly.  Their generalised moments q_l = int J . a_l (a_l the Poincare-gauge potential of the
l-th jet field; q = m, the magnetic moment, for the uniform field) are q = R c, and reciprocity of
the eddy-current problem (a complex symmetric operator) makes R symmetric.  The time-averaged
wrench on divergence-free currents, f_k = 1/2 Re int J . d_k conj(a) and the torque likewise, is
then (e^{+jwt} phasors)

    f_k   = 1/2 Re[(R c)^T conj(D_k c)],    tau_k = 1/2 Re[(R c)^T conj(L_k c)],

with D_k c the jet of the field d_k B (the derivative of degree n + 1 gives degree n: D_k B0 = G[k],
D_k g = <E_l, H[k]>) and L_k c the jet of the body rotated about its axis k (L_k B0 = B0 x e_k,
L_k G = -[X_k, G], X_k v = e_k x v).  For L = 1 this is the induced dipole m = A B0 (A = R, a
complex symmetric 3x3 tensor, 12 real unknowns) with f = 1/2 Re grad(m . conj B), tau = 1/2 Re(m x
conj B0); A = conj(alpha) / mu0 I is the sphere of ``superposition.DipoleOrderModel`` (alpha of
``physics_model.polarizability``, e^{-iwt}).  L = 2 adds the dipole induced by the gradient, the
quadrupole induced by the uniform field (the same block, by reciprocity) and the quadrupole induced
by the gradient: R is 8 x 8, 72 real unknowns.  For a real symmetric R (no loss) the wrench is
the gradient of U = 1/4 c^H R c in the body's position and orientation: a check independent of
D_k and L_k.

Units.  R~ = mu0 R / ell^3 scaled so that theta is of order one: the wrench is
(ell^3 / mu0) 1/2 Re[(R~ c~)^T conj(y~_k)], y~_k = ell D_k c (force, over ell) or L_k c~ (torque).

Linear in the unknowns.  theta = (Re r, Im r), r the upper triangle of R~ (``numpy.triu_indices``
order; the full matrix with ``symmetric=False``, for checking reciprocity), so

    w = G(x, M) theta    (``TensorResponseModel.basis``, the identification's basis),
    w_k = Re(M^H H_k M)  (``TensorResponseModel.wrench_matrices``, the superposition forms of
                          ``eddy_drake.physics.superposition``, body forms rotated to the world),

with M the stacked world-frame source phasors: the jet is c~ = C M, y~_k = Y_k M with C, Y_k real
(static point-dipole fields), so H_k = herm[(ell^3 / 2 mu0) Y_k^T R~ C] in the body frame.  The
wrench is about the body origin, forces and torques in the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eddy_drake.physics.sphere_dipole import MU0

#: The orders of the jet the response acts on (1: the induced dipole tensor; 2: with the gradient).
ORDERS = (1, 2)
#: The jet's size per order (3 uniform-field components, 5 of the traceless gradient).
JET_SIZES = {1: 3, 2: 8}
#: ell of the scaling (module docstring), m: a unit, not a property of the object.
LENGTH_SCALE = 0.02
#: mu0 / (4 pi): the point dipole's field constant.
_DIPOLE_CONSTANT = 1e-7

_SQRT2, _SQRT6 = np.sqrt(2.0), np.sqrt(6.0)
#: An orthonormal (Frobenius) basis E_l (5, 3, 3) of the symmetric traceless 3 x 3 matrices.
TRACELESS_BASIS = (
    np.array(
        [
            [[0, 1, 0], [1, 0, 0], [0, 0, 0]],
            [[0, 0, 0], [0, 0, 1], [0, 1, 0]],
            [[0, 0, 1], [0, 0, 0], [1, 0, 0]],
            [[1, 0, 0], [0, -1, 0], [0, 0, 0]],
            [[1, 0, 0], [0, 1, 0], [0, 0, -2]],
        ],
        dtype=float,
    )
    / np.array([_SQRT2, _SQRT2, _SQRT2, _SQRT2, _SQRT6])[:, None, None]
)

# (X_k)_ij = eps_ikj: X_k v = e_k x v.
_CROSS = np.zeros((3, 3, 3))
for _k, _i, _j in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _CROSS[_k, _j, _i] = 1.0  # (e_k x e_i) = e_j for the cyclic triple
    _CROSS[_k, _i, _j] = -1.0


def inverse_distance_derivatives(rho, highest: int = 4) -> tuple:
    """The derivatives of 1 / |x| of orders 2, 3 and 4 at x = ``rho`` (n, 3): (n, 3, 3),
    (n, 3, 3, 3), (n, 3, 3, 3, 3), each fully symmetric and traceless (``highest=3``: the fourth
    is None, not computed).  Preconditions: rho != 0."""
    x = np.asarray(rho, dtype=float).reshape(-1, 3)
    r2 = np.einsum("ni,ni->n", x, x)
    r = np.sqrt(r2)
    eye = np.eye(3)
    xx = np.einsum("ni,nj->nij", x, x)
    second = (3.0 * xx - r2[:, None, None] * eye) / r[:, None, None] ** 5
    x_delta = np.einsum("ni,jk->nijk", x, eye)
    sym_x_delta = (
        x_delta + np.transpose(x_delta, (0, 2, 1, 3)) + np.transpose(x_delta, (0, 2, 3, 1))
    )
    xxx = np.einsum("nij,nk->nijk", xx, x)
    third = (
        -(15.0 * xxx - 3.0 * r2[:, None, None, None] * sym_x_delta) / r[:, None, None, None] ** 7
    )
    if highest < 4:
        return second, third, None
    xxxx = np.einsum("nij,nkl->nijkl", xx, xx)
    xx_delta = np.einsum("nij,kl->nijkl", xx, eye)
    sym_xx_delta = sum(
        np.transpose(xx_delta, (0,) + order)
        for order in (
            (1, 2, 3, 4),
            (1, 3, 2, 4),
            (1, 3, 4, 2),
            (3, 1, 2, 4),
            (3, 1, 4, 2),
            (3, 4, 1, 2),
        )
    )
    delta_delta = (
        np.einsum("ij,kl->ijkl", eye, eye)
        + np.einsum("ik,jl->ijkl", eye, eye)
        + np.einsum("il,jk->ijkl", eye, eye)
    )
    r4 = (r2 * r2)[:, None, None, None, None]
    fourth = (
        105.0 * xxxx - 15.0 * r2[:, None, None, None, None] * sym_xx_delta + 3.0 * r4 * delta_delta
    ) / (r[:, None, None, None, None] ** 9)
    return second, third, fourth


def parameter_count(order: int, symmetric: bool = True) -> int:
    """The real unknowns of the response of ``order``: 12 or 72 (symmetric), 18 or 128 (full)."""
    size = _jet_size(order)
    return size * (size + 1) if symmetric else 2 * size * size


def _jet_size(order: int) -> int:
    if order not in JET_SIZES:
        raise ValueError(f"order: must be one of {list(ORDERS)} (got {order!r})")
    return JET_SIZES[order]


def _pairs(size: int, symmetric: bool) -> tuple[np.ndarray, np.ndarray]:
    if symmetric:
        return np.triu_indices(size)
    rows, columns = np.indices((size, size))
    return rows.reshape(-1), columns.reshape(-1)


def response_matrix(theta, order: int, symmetric: bool = True) -> np.ndarray:
    """R~ (N, N) complex of the parameter vector theta (module docstring)."""
    size = _jet_size(order)
    theta = np.asarray(theta, dtype=float).reshape(-1)
    if theta.size != parameter_count(order, symmetric):
        raise ValueError(
            f"theta: expected {parameter_count(order, symmetric)} values for order {order} "
            f"(got {theta.size})"
        )
    half = theta.size // 2
    values = theta[:half] + 1j * theta[half:]
    rows, columns = _pairs(size, symmetric)
    matrix = np.zeros((size, size), dtype=complex)
    matrix[rows, columns] = values
    if symmetric:
        matrix[columns, rows] = values
    return matrix


def parameters_of_matrix(matrix, symmetric: bool = True) -> np.ndarray:
    """theta of R~ (N, N) (its upper triangle when ``symmetric``): the inverse of ``response_matrix``."""
    matrix = np.asarray(matrix, dtype=complex)
    rows, columns = _pairs(matrix.shape[0], symmetric)
    values = matrix[rows, columns]
    return np.concatenate([values.real, values.imag])


def sphere_parameters(polarizability, order: int = 1) -> np.ndarray:
    """theta of the dipole-order sphere: R~_11 = conj(alpha) / ell^3 I (alpha of
    ``physics_model.polarizability``, e^{-iwt}, m^3), the higher blocks zero."""
    matrix = np.zeros((_jet_size(order),) * 2, dtype=complex)
    matrix[:3, :3] = np.conj(complex(polarizability)) / LENGTH_SCALE**3 * np.eye(3)
    return parameters_of_matrix(matrix)


@dataclass(frozen=True)
class Jet:
    """The scaled jets per unit world moment of every source (real): c~ = C M and the pairing
    vectors y~_k = Y_k M (k = fx, fy, fz, tx, ty, tz) of the stacked world phasors M (3n,).

    Attributes:
        coefficients: C (N, 3n).
        pairing: Y (6, N, 3n).
    """

    coefficients: np.ndarray
    pairing: np.ndarray


@dataclass(frozen=True)
class TensorResponseModel:
    """The anisotropic response of ``order`` for fixed sources (module docstring).

    Args:
        source_positions: (n, 3) world positions of the sources, m.
        order: 1 (the induced dipole tensor) or 2 (with the gradient's terms).
        symmetric: R~ symmetric (reciprocity); False fits the full matrix (a check).
    """

    source_positions: np.ndarray
    order: int = 1
    symmetric: bool = True

    def __post_init__(self):
        positions = np.asarray(self.source_positions, dtype=float)
        if positions.ndim != 2 or positions.shape[1] != 3 or len(positions) == 0:
            raise ValueError(f"source_positions: expected shape (n, 3), got {positions.shape}")
        if not np.isfinite(positions).all():
            raise ValueError("source_positions: must be finite")
        object.__setattr__(self, "source_positions", positions)
        _jet_size(self.order)

    @property
    def source_count(self) -> int:
        return len(self.source_positions)

    @property
    def parameter_count(self) -> int:
        return parameter_count(self.order, self.symmetric)

    def jet(self, object_position, object_rotation) -> Jet:
        """The body-frame jets at the body origin (``object_rotation``: world_R_body).
        Preconditions: no source at the body origin."""
        position = np.asarray(object_position, dtype=float).reshape(3)
        rotation = np.asarray(object_rotation, dtype=float).reshape(3, 3)
        # Order 1 needs the field and its gradient only: no fourth derivative.
        second, third, fourth = inverse_distance_derivatives(
            position - self.source_positions, highest=3 if self.order == 1 else 4
        )
        ell = LENGTH_SCALE
        count = self.source_count
        # Unit moment along world axis a at source s: B_j = K T2_aj, G_ij = K T3_aij, H = K T4_a...
        # Body frame: every index rotated by R^T (world axis a stays the column).
        field = _DIPOLE_CONSTANT * np.einsum("saj,jJ->Jsa", second, rotation)
        gradient = _DIPOLE_CONSTANT * np.einsum("saij,iI,jJ->IJsa", third, rotation, rotation)
        field = field.reshape(3, 3 * count)
        gradient = gradient.reshape(3, 3, 3 * count)
        rotated_field = np.einsum("kji,ic->kjc", _CROSS, field)  # X_k B0
        torque_uniform = -rotated_field  # L_k B0 = B0 x e_k = -e_k x B0
        if self.order == 1:
            coefficients = field
            force = ell * gradient  # y~_k = ell G[k]
            torque = torque_uniform
        else:
            second_gradient = _DIPOLE_CONSTANT * np.einsum(
                "saijk,iI,jJ,kK->IJKsa", fourth, rotation, rotation, rotation
            ).reshape(3, 3, 3, 3 * count)
            g = ell * np.einsum("lij,ijc->lc", TRACELESS_BASIS, gradient)
            coefficients = np.concatenate([field, g])
            h = ell**2 * np.einsum("lij,kijc->klc", TRACELESS_BASIS, second_gradient)
            force = np.concatenate([ell * gradient, h], axis=1)
            # L_k G = -(X_k G - G X_k), in the scaled coordinates.
            commutator = np.einsum("kia,ajc->kijc", _CROSS, gradient) - np.einsum(
                "iac,kaj->kijc", gradient, _CROSS
            )
            torque_gradient = -ell * np.einsum("lij,kijc->klc", TRACELESS_BASIS, commutator)
            torque = np.concatenate([torque_uniform, torque_gradient], axis=1)
        return Jet(coefficients, np.concatenate([force, torque]))

    def body_wrench_matrices(self, jet: Jet, theta) -> np.ndarray:
        """Hb (6, 3n, 3n) Hermitian, body frame: w_body,k = Re(M^H Hb_k M)."""
        matrix = response_matrix(theta, self.order, self.symmetric)
        scale = 0.5 * LENGTH_SCALE**3 / MU0
        forms = scale * np.einsum("kla,lm,mb->kab", jet.pairing, matrix, jet.coefficients)
        forms[:3] /= LENGTH_SCALE
        return 0.5 * (forms + np.conj(np.swapaxes(forms, -1, -2)))

    def wrench_matrices(self, object_position, object_rotation, theta) -> np.ndarray:
        """Hermitian H (6, 3n, 3n): the world-frame [f, tau about the body origin] = Re(M^H H_k M),
        the forms of ``superposition`` and ``response_inverse.KnownShapeInverse``."""
        rotation = np.asarray(object_rotation, dtype=float).reshape(3, 3)
        body = self.body_wrench_matrices(self.jet(object_position, rotation), theta)
        return np.concatenate(
            [
                np.einsum("ij,jab->iab", rotation, body[:3]),
                np.einsum("ij,jab->iab", rotation, body[3:]),
            ]
        )

    def source_blocks(self, object_position, object_rotation, theta) -> np.ndarray:
        """The diagonal blocks H_ii (n, 6, 3, 3) of ``wrench_matrices`` (each source on its own),
        built alone: the pairing and coefficient columns of source i only (column 3 i + a)."""
        rotation = np.asarray(object_rotation, dtype=float).reshape(3, 3)
        jet = self.jet(object_position, rotation)
        count = self.source_count
        mixed = response_matrix(theta, self.order, self.symmetric) @ jet.coefficients
        pairing = jet.pairing.reshape(6, -1, count, 3)
        scale = 0.5 * LENGTH_SCALE**3 / MU0
        body = scale * np.einsum("klsa,lsb->skab", pairing, mixed.reshape(-1, count, 3))
        body[:, :3] /= LENGTH_SCALE
        body = 0.5 * (body + np.conj(np.swapaxes(body, -1, -2)))
        return np.concatenate(
            [
                np.einsum("ij,sjab->siab", rotation, body[:, :3]),
                np.einsum("ij,sjab->siab", rotation, body[:, 3:]),
            ],
            axis=1,
        )

    def basis(self, object_position, object_rotation, phasors) -> np.ndarray:
        """G (6, P) with the world wrench w = G theta for the stacked phasors M (3n,)."""
        rotation = np.asarray(object_rotation, dtype=float).reshape(3, 3)
        return self.basis_of_jet(self.jet(object_position, rotation), rotation, phasors)

    def basis_of_jet(self, jet: Jet, rotation, phasors) -> np.ndarray:
        """``basis`` from a computed jet (the same pose's ``jet``)."""
        phasors = np.asarray(phasors, dtype=complex).reshape(-1)
        c = jet.coefficients @ phasors  # (N,)
        y = np.conj(jet.pairing @ phasors)  # (6, N): conj(y~_k)
        rows, columns = _pairs(len(c), self.symmetric)
        z = c[columns][None, :] * y[:, rows]
        if self.symmetric:
            off = rows != columns
            z[:, off] += c[rows[off]][None, :] * y[:, columns[off]]
        scale = 0.5 * LENGTH_SCALE**3 / MU0
        body = scale * np.concatenate([z.real, -z.imag], axis=1)
        body[:3] /= LENGTH_SCALE
        return np.concatenate([rotation @ body[:3], rotation @ body[3:]])

    def wrench(self, object_position, object_rotation, phasors, theta) -> np.ndarray:
        """The world wrench (6,) [f N, tau N m about the body origin] of the phasors M (3n,)."""
        return self.basis(object_position, object_rotation, phasors) @ np.asarray(theta, float)
