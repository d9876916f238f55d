"""Compiled kernels of ``wrench_model`` (Eqs. 2-16), kept apart so that importing the model (and
``inverse``, whose ahead-of-time solver needs no numba at run time) does not import numba."""

from __future__ import annotations

import numba

from eddy_drake.physics.sphere_dipole import F_PHI_90, F_RHO_0, F_RHO_90, TAU_RHO_0, TAU_THETA_90


@numba.njit(cache=True)
def wrench_basis_rows(rho_hat, omega_hat, out):
    """``wrench_basis`` of (N, 3) unit vectors into out (N, 6, 5), one compiled pass (the
    estimator rebuilds its batch's basis at every step)."""
    for p in range(rho_hat.shape[0]):
        r0, r1, r2 = rho_hat[p, 0], rho_hat[p, 1], rho_hat[p, 2]
        w0, w1, w2 = omega_hat[p, 0], omega_hat[p, 1], omega_hat[p, 2]
        c = r0 * w0 + r1 * w1 + r2 * w2
        out[p] = 0.0
        for a, r, w in ((0, r0, w0), (1, r1, w1), (2, r2, w2)):
            out[p, a, F_RHO_0] = c * c * r
            out[p, a, F_RHO_90] = (1.0 - c * c) * r
            out[p, 3 + a, TAU_RHO_0] = c * r
            out[p, 3 + a, TAU_THETA_90] = c * r - w
        out[p, 0, F_PHI_90] = w1 * r2 - w2 * r1
        out[p, 1, F_PHI_90] = w2 * r0 - w0 * r2
        out[p, 2, F_PHI_90] = w0 * r1 - w1 * r0
