"""Exact quasi-static wrench on a conducting, nonmagnetic sphere in the field of point dipoles.

The multipole solution of the sphere's eddy-current problem, at every degree, for any source
distance rho > r (the near field of the paper's §6 included); ``physics_model`` is its degree-1
term.  Phasors use the e^{+j w t} convention: a source's dipole is m(t) = Re[M e^{j w t}], M in C^3,
and a dipole of strength m rotating right-handedly about omega_hat = u x v is M = m (u - j v).

The sphere's response (radius a, conductivity sigma, mu = mu0).  Outside it B = -mu0 grad psi.
Expand the sources' scalar potential about the sphere centre in regular solid harmonics,
psi_ext = sum_lm A_lm r^l Y_lm.  Inside, curl curl H = -j w mu0 sigma H, i.e. the vector Helmholtz
equation with k^2 = -j w mu0 sigma, k = (1 - j)/delta, delta = sqrt(2 / (mu0 sigma w)).  Matching
the interior solution B ~ curl curl (r j_l(kr) Y_lm) to the exterior at r = a (B_r and B_tangential
continuous) gives, degree by degree and independently of m,

    psi_ind = sum_lm chi_l A_lm a^(2l+1) r^-(l+1) Y_lm,   chi_l = -(l / (l+1)) j_(l+1)(ka) / j_(l-1)(ka)

with j_l the spherical Bessel functions (Wait 1951; Parkinson's geomagnetic-induction response
Q_l = (l/(l+1)) i_(l+1)(kappa a) / i_(l-1)(kappa a), kappa^2 = j w mu0 sigma, is the same number).
chi_1 = g(ka)/2 with g the Landau-Lifshitz screening function of ``physics_model`` (complex
conjugate there: it uses e^{-i w t}); chi_l -> l/(l+1) for ka -> infinity (the perfect diamagnet,
d psi / d r = 0 at r = a) and chi_l ~ j (l/(l+1)) mu0 sigma w a^2 / ((2l+1)(2l+3)) at low frequency.
Im chi_l > 0 is the Joule loss in this convention.

The reflected kernel.  With 1/|r - s| = sum_l r^l s^-(l+1) P_l(cos gamma) for r < s, a unit
"charge" at s (outside) induces the potential K(r, s) = sum_l chi_l a^(2l+1) (r s)^-(l+1) P_l(r^.s^),
symmetric in r and s.  A dipole M at s has psi = (1/4 pi) M . grad_s (1/|r - s|), so it induces
psi_ind = (1/4 pi) M . grad_s K and B_ind(r) = -(mu0/4 pi) D2(r, s) M with
D2[a, c] = d^2 K / dr_a ds_c.

The wrench.  Between closed quasi-static current distributions forces and torques are equal and
opposite, and the sphere's own field exerts no net force or torque on it; so the wrench on the
sphere (about its centre) is minus the wrench its induced field exerts on the source dipoles:
F_j = grad (m_j . B_ind)(x_j), and about the centre x_j x F_j + m_j x B_ind(x_j).  Time-averaging
(<Re a e^{jwt} Re b e^{jwt}> = Re(a* b)/2) with x_i the sources' positions relative to the centre:

    f_b   = (mu0 / 8 pi) Re sum_ij M_j^*a D3[a,b,c](x_j, x_i) M_i^c
    tau_e = (mu0 / 8 pi) Re sum_ij M_j^*f [eps_ebd x_j^b D3[f,d,c] + eps_efa D2[a,c]](x_j, x_i) M_i^c

with D3[a, b, c] = d^3 K / dr_a dr_b ds_c at r = x_j, s = x_i (the i = j terms are each source's
own reflected field).  So w_k = Re(M^H H_k M) for the stacked phasors M (3n,), H_k the Hermitian
part of these blocks (``phasor_wrench_matrices``).  The derivatives of K are taken in closed form:
K is a function of u = r.s and w = |r|^2 |s|^2, its degree-l term w^-(l+1)/2 P_l(u / sqrt w), and
the Legendre derivatives P_l', P_l'', P_l''' follow P^(n)_(l+1) = P^(n)_(l-1) + (2l+1) P^(n-1)_l
(valid at cos gamma = +-1, the one-source case).

A spinning sphere (the paper's §6: rotation raises the braking torque).  In the frame of a sphere
spinning at Omega about Omega_hat the conductor is at rest, and the term A_lm r^l Y_lm e^{j w t} of
the applied potential (Y_lm ~ e^{j m phi}, phi right-handed about Omega_hat) reads
A_lm r^l Y_lm e^{j (w + m Omega) t}: each azimuthal component is seen at its own shifted frequency
w + m Omega and answers with chi_l(w + m Omega) (chi_l(0) = 0: a field at rest in the body induces
nothing; chi_l(-w) = conj chi_l(w), the real field's -w part).  Back in the world frame the
induced term is still at w, so the response stays linear and time-invariant with the factor
chi_lm = chi_l(w + m Omega) in place of chi_l.  A field co-rotating with the body (m = -1 at
w = Omega) induces nothing; a static field (w = 0) on a spinning sphere is seen at +-m Omega, so
a sphere spinning in a static uniform field B0 feels the torque of a uniform field of strength
B0 turning at Omega the other way (Batygin & Toptygin; Landau-Lifshitz §59).  The m-dependent
kernel is evaluated with the isotropic one: with alpha_k = 2 pi k / N, N = 2L + 1 > 2l and R_k the
rotation by alpha_k about Omega_hat, P_l(r^.R_k s^) = (4 pi / (2l+1)) sum_m e^{-j m alpha_k}
Y_lm(r^) Y_lm^*(s^), so

    K_Omega(r, s) = sum_k K[chi~_k](r, R_k s),   chi~_lk = (1/N) sum_{|m|<=l} chi_l(w + m Omega) e^{j m alpha_k}

(a discrete Fourier transform over m), and a source's block is `sum_k A[chi~_k](x_j, R_k x_i) R_k`:
the source position and moment are turned, the field point is not.  With w = 0 the phasors are
the static moments themselves (no 1/2 of the time average): the matrices are doubled.

A hollow sphere (a conducting shell, inner radius a, outer b, mu0 everywhere; Youngquist et al.
2016 treat the slowly rotating hollow sphere).  In every region B = curl curl (r u_l(r) Y_lm)
(curl curl (r psi) = grad d_r(r psi) - r lap psi): in the insulators lap psi = 0 and B is a
gradient, in the conductor lap psi = -k^2 psi.  Its components are

    B_r = l (l+1) u_l / r Y_lm,   B_tangential = (1/r) (r u_l)' r grad_s Y_lm          (S1)

so continuity of B_r and of H_tangential (mu0 on both sides) at r = a and r = b is continuity of
u_l and u_l'.  The regions' radial functions are

    r < a:  u = C r^l;   a < r < b:  u = E i_l(kappa r) + F k_l(kappa r);   r > b:  u = A r^l + D r^-(l+1)  (S2)

with kappa = j k = (1 + j)/delta (kappa^2 = j w mu0 sigma) and i_l, k_l the modified spherical
Bessel functions (i_l = sqrt(pi / 2z) I_(l+1/2), k_l = sqrt(pi / 2z) K_(l+1/2)).  Outside,
B = grad[(l+1) A r^l - l D r^-(l+1)] Y_lm, so chi_l b^(2l+1) = -(l / (l+1)) D / A.  With
beta = r u'/u at r = b from inside, the outer match gives

    chi_l = -(l / (l+1)) (l - beta) / (l + 1 + beta)                                   (S3)

By z i_l' = l i_l + z i_(l+1) = z i_(l-1) - (l+1) i_l and z k_l' = l k_l - z k_(l+1) =
-z k_(l-1) - (l+1) k_l, the inner match (r u'/u = l at r = a) is E i_(l+1)(kappa a) =
F k_(l+1)(kappa a), and S3 becomes a ratio of cross products,

    chi_l = (l / (l+1)) [i_(l+1)(kb) k_(l+1)(ka) - k_(l+1)(kb) i_(l+1)(ka)]
                      / [i_(l-1)(kb) k_(l+1)(ka) - k_(l-1)(kb) i_(l+1)(ka)]            (S4)

(ka, kb short for kappa a, kappa b here).  a -> 0 (k_(l+1)(kappa a) -> infinity) leaves
(l / (l+1)) i_(l+1)(kb) / i_(l-1)(kb), the solid sphere's Q_l.  Evaluated as written S4
cancels: for a thin wall the two products of each bracket agree to ~ (2l+1) t / b, and the i_l
and k_l themselves overflow for a thick one.  Dividing the numerator by i_(l+1)(kb) k_(l+1)(ka)
and the denominator by i_(l-1)(kb) k_(l+1)(ka) leaves ratios only:

    rho_l = [k_(l+1)(kb) / k_(l+1)(ka)] [i_(l+1)(ka) / i_(l+1)(kb)],
    Q_l = i_(l+1)(kb) / i_(l-1)(kb),   S_l = k_(l+1)(kb) / k_(l-1)(kb),
    chi_l = (l / (l+1)) Q_l (1 - rho_l) / (1 - rho_l Q_l / S_l)                         (S5)

where the recurrences i_(n-1) - i_(n+1) = (2n+1)/z i_n (i_n / i_(n-1) backward, from far above
n and |z|) and k_(n+1) = k_(n-1) + (2n+1)/z k_n (k_(n+1) / k_n forward from
k_1 / k_0 = 1 + 1/z) give Q_l and S_l to rounding.  rho_l itself is near 1 for a thin wall, so
its logarithm is computed directly, by d ln i_n(z) / dz = n/z + i_(n+1)/i_n and
d ln k_n(z) / dz = n/z - k_(n+1)/k_n (the n/z cancel):

    ln rho_l = -int_(kappa a)^(kappa b) [i_(n+1)(z) / i_n(z) + k_(n+1)(z) / k_n(z)] dz,   n = l + 1  (S6)

along the ray z = kappa r, by Gauss-Legendre panels in ln r (the integrand is smooth; its
k-ratio part ~ (2n+1)/z near 0, constant in ln r); then 1 - rho_l = -expm1(ln rho_l) and
1 - rho_l Q_l / S_l = -expm1(ln rho_l + ln Q_l - ln S_l), so

    chi_l = (l / (l+1)) Q_l expm1(ln rho_l) / expm1(ln rho_l + ln Q_l - ln S_l)          (S7)

has no cancellation for any wall (thin: ln rho_l is an integral over the wall alone, to full
relative precision;
thick: rho_l -> 0, the solid sphere of radius b, the shell's cavity unseen: a perfectly
diamagnetic shell, t >> delta, is the solid sphere).  Limits, the tests' independent checks: the
thin shell (t << delta, t << b) at degree 1 is chi_1 ~ (1/2) j w tau / (1 + j w tau),
tau = mu0 sigma b t / 3, i.e. the uniform-field polarisability alpha = -4 pi b^3 chi_1 ~
-2 pi b^3 j w tau / (1 + j w tau) (the induced moment per applied H); and S4 in extended
precision.  Everything downstream (the kernel K, the wrench, the spin) takes chi_l as given, so
every public function takes ``inner_radius`` (0: the solid sphere, the same code path).

Truncation.  The degree-l term of every derivative is chi_l q^l times a polynomial of degree <= 6 in
l, q = a^2 / (|r||s|) < 1 (so the series converges for every source outside the sphere and, at a
source distance rho, like (r/rho)^(2l)).  The sum stops at the first degree past the polynomial's
peak where the term, times the geometric tail 1/(1 - q), is below ``tolerance`` times the sum so
far (``degree`` fixes the truncation instead; degree=1 is ``physics_model``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from eddy_drake.common.kernel_arrays import kernel_array
from eddy_drake.common.validation import (
    CONDUCTIVITY_RANGE,
    FREQUENCY_RANGE,
    LENGTH_RANGE,
    MAX_DIPOLE_STRENGTH,
    as_finite_array,
    as_nonnegative_array,
    as_positive_array,
    as_unit_vectors,
    as_vectors,
    check_magnitude,
    check_vector_lengths,
)
from eddy_drake.physics.constants import DEFAULT_FREQUENCY_HZ
from eddy_drake.physics.sphere_dipole import MU0, _validated_inputs, perpendicular_basis

#: Default relative truncation tolerance of the multipole series.
DEFAULT_TOLERANCE = 1e-9
#: The world's hot path takes a spin as slow when L Omega <= SLOW_SPIN w (a third-order expansion
#: in m Omega, error ~ SLOW_SPIN^4 / 24); faster spins take the exact 2L + 1 turned kernels.
SLOW_SPIN = 1e-2
#: Hard cap on the degree (rho / r = 1.001 needs ~2e4 at 1e-9; nothing physical is closer).
#: Closer sources are a ValueError naming the argument, up front where the series cannot
#: converge (``_check_reach``).
MAX_DEGREE = 50_000
_FORCE_SCALE = MU0 / (8.0 * np.pi)


# ---------------------------------------------------------------------------------------------
# The response factors chi_l.
# ---------------------------------------------------------------------------------------------


@numba.njit(cache=True)
def _response_factors_into(ka, out):
    """chi_l for l = 0 .. len(out) - 1 (chi_0 = 0) into ``out``.

    R_n = j_n(z) / j_(n-1)(z) by the backward recurrence R_n = z / (2n + 1 - z R_(n+1)) from far
    above max(l, |z|), where the ratio of the minimal solution converges (the spherical Bessel
    functions have no complex zeros, so no division by zero for complex z).
    """
    count = out.shape[0]
    top = count + 40 + int(2.0 * abs(ka))
    ratio = 0.0j
    ratios = np.empty(count + 1, dtype=np.complex128)
    for n in range(top, 0, -1):
        ratio = ka / ((2 * n + 1) - ka * ratio)
        if n <= count:
            ratios[n] = ratio
    out[0] = 0.0
    for l in range(1, count):
        out[l] = -(l / (l + 1.0)) * ratios[l] * ratios[l + 1]


#: Gauss-Legendre nodes and weights on [-1, 1] of each panel of the shell's log-ratio integral.
_PANEL_NODES, _PANEL_WEIGHTS = np.polynomial.legendre.leggauss(16)
#: Re(kappa t) above which the shell's inner surface is invisible from outside: rho_l (Eq. S4) is
#: below e^(-2 * this) and the shell is the solid sphere to rounding.
_OPAQUE_WALL = 400.0


@numba.njit(cache=True)
def _expm1_complex(w):
    """e^w - 1 without the cancellation of exp(w) - 1 at small |w| (numba has no complex expm1)."""
    if abs(w) > 0.5:
        return np.exp(w) - 1.0
    x, y = w.real, w.imag
    half = math.sin(0.5 * y)
    return complex(math.expm1(x) * math.cos(y) - 2.0 * half * half, math.exp(x) * math.sin(y))


@numba.njit(cache=True)
def _modified_ratios_into(z, ratios_i, ratios_k):
    """ratios_i[n] = i_n(z) / i_(n-1)(z) (n >= 1, backward recurrence from far above max(n, |z|),
    where the ratio of the minimal solution converges) and ratios_k[n] = k_(n+1)(z) / k_n(z)
    (n >= 0, forward: k_n is the dominant solution), modified spherical Bessel functions
    (Eqs. S5)."""
    top = ratios_i.shape[0] + 40 + int(2.0 * abs(z))
    ratio = 0.0j
    for n in range(top, 0, -1):
        ratio = z / ((2 * n + 1) + z * ratio)
        if n < ratios_i.shape[0]:
            ratios_i[n] = ratio
    ratios_i[0] = 0.0
    ratios_k[0] = 1.0 + 1.0 / z
    for n in range(1, ratios_k.shape[0]):
        ratios_k[n] = 1.0 / ratios_k[n - 1] + (2 * n + 1) / z


@numba.njit(cache=True)
def _shell_log_ratios_into(kappa_b, inner_fraction, out):
    """out[n] = ln rho_n = -int_(kappa a)^(kappa b) [i_(n+1)/i_n + k_(n+1)/k_n](z) dz (Eq. S6) for
    n = 0 .. len(out) - 1, along the ray z = kappa_b e^s, s in [ln(a/b), 0]: Gauss-Legendre
    panels at most 0.5 wide in s and 1 long in |z|, so the integrand is smooth on each.  Stops
    early (the remaining terms only lower Re ln rho) once every Re ln rho_n < -2 _OPAQUE_WALL."""
    count = out.shape[0]
    ratios_i = np.empty(count + 1, dtype=np.complex128)
    ratios_k = np.empty(count, dtype=np.complex128)
    out[:] = 0.0
    low = math.log(inner_fraction)
    high = 0.0
    size = abs(kappa_b)
    while high > low:
        width = min(0.5, 1.0 / (size * math.exp(high)))
        start = max(low, high - width)
        half = 0.5 * (high - start)
        for q in range(_PANEL_NODES.shape[0]):
            z = kappa_b * math.exp(0.5 * (high + start) + half * _PANEL_NODES[q])
            _modified_ratios_into(z, ratios_i, ratios_k)
            weight = half * _PANEL_WEIGHTS[q]
            for n in range(count):
                out[n] -= weight * z * (ratios_i[n + 1] + ratios_k[n])
        high = start
        opaque = True
        for n in range(count):
            if out[n].real > -2.0 * _OPAQUE_WALL:
                opaque = False
                break
        if opaque:
            return


@numba.njit(cache=True)
def _sphere_factors_into(ka, inner_fraction, out):
    """chi_l (l = 0 .. len(out) - 1, chi_0 = 0) into ``out`` of a sphere (inner_fraction = 0:
    ``_response_factors_into``) or of a shell with inner radius inner_fraction * b (Eq. S7).

    ka = (1 - j) b / delta as for the solid sphere; kappa b = j ka.
    """
    wall = ka.real * (1.0 - inner_fraction)  # Re(kappa t) = t / delta
    if inner_fraction <= 0.0 or wall > _OPAQUE_WALL:
        _response_factors_into(ka, out)
        return
    count = out.shape[0]
    kappa_b = 1.0j * ka
    logs = np.empty(count + 1, dtype=np.complex128)
    _shell_log_ratios_into(kappa_b, inner_fraction, logs)
    ratios_i = np.empty(count + 2, dtype=np.complex128)
    ratios_k = np.empty(count + 1, dtype=np.complex128)
    _modified_ratios_into(kappa_b, ratios_i, ratios_k)
    out[0] = 0.0
    for l in range(1, count):
        log_rho = logs[l + 1]
        solid = ratios_i[l] * ratios_i[l + 1]  # i_(l+1) / i_(l-1) at kappa b
        cross = log_rho + np.log(solid) - np.log(ratios_k[l - 1] * ratios_k[l])
        out[l] = (l / (l + 1.0)) * solid * _expm1_complex(log_rho) / _expm1_complex(cross)


def wavenumber_radius(radius, conductivity, frequency_hz):
    """ka = (1 - j) a / delta, e^{+j w t} convention."""
    delta = np.sqrt(2.0 / (MU0 * np.asarray(conductivity) * 2.0 * np.pi * np.asarray(frequency_hz)))
    return (1.0 - 1.0j) * np.asarray(radius) / delta


def inner_fractions(inner_radius, radius) -> np.ndarray:
    """a / b of shells (inner radius a, outer b; a = 0 a solid sphere), broadcast; ValueError
    naming ``inner_radius`` unless 0 <= a < b."""
    inner = as_nonnegative_array("inner_radius", inner_radius)
    outer = np.asarray(radius, dtype=float)
    if np.any(inner >= outer):
        raise ValueError(
            f"inner_radius: must be smaller than the radius (got inner_radius {inner} >= "
            f"radius {outer})"
        )
    return inner / outer


def response_factors(
    max_degree: int,
    radius,
    conductivity,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
    *,
    inner_radius=0.0,
) -> np.ndarray:
    """chi_l, l = 0 .. max_degree (chi_0 = 0), of a sphere; complex, e^{+j w t} convention.

    The induced potential of the degree-l external term A r^l Y_lm is chi_l A a^(2l+1) r^-(l+1) Y_lm.
    With ``inner_radius`` > 0 the conductor is a shell (cavity of that radius; ``radius`` is its
    outer radius, the a of that formula): Eq. S7.
    """
    max_degree = int(max_degree)
    if max_degree < 1:
        raise ValueError(f"max_degree: must be >= 1 (got {max_degree})")
    radius = float(as_positive_array("radius", radius))
    ka = complex(
        wavenumber_radius(
            radius,
            float(as_positive_array("conductivity", conductivity)),
            float(as_positive_array("frequency_hz", frequency_hz)),
        )
    )
    fraction = float(inner_fractions(inner_radius, radius))
    out = np.empty(max_degree + 1, dtype=np.complex128)
    _sphere_factors_into(ka, fraction, out)
    return out


@numba.njit(cache=True)
def _degree_cap(q_max: float, tolerance: float) -> int:
    """A priori bound on the degree the series needs: (l+1)^6 q^(l-1) / (1 - q) < tolerance / 1e3."""
    if q_max <= 0.0:
        return 2
    log_q = math.log(q_max)
    target = math.log(tolerance * 1e-3 * (1.0 - q_max))
    l = max(2, int(6.0 / -log_q) + 1)
    while l < MAX_DEGREE and 6.0 * math.log(l + 1.0) + (l - 1) * log_q > target:
        l = int(l * 1.2) + 1
    return min(l, MAX_DEGREE)


# ---------------------------------------------------------------------------------------------
# Derivatives of the reflected kernel.
# ---------------------------------------------------------------------------------------------


@numba.njit(cache=True)
def _kernel_derivatives(r, s, radius, chi, max_degree, tolerance, d2, d3):
    """D2 = d^2K/dr ds (3, 3) and D3 = d^3K/dr dr ds (3, 3, 3) at (r, s) into d2, d3.

    Returns the degree at which the series stopped, or -1 if it had not converged by
    ``max_degree`` (which must be < len(chi)).
    """
    p = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    q = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
    u = r[0] * s[0] + r[1] * s[1] + r[2] * s[2]
    w = p * q
    rs = math.sqrt(w)
    t = min(max(u / rs, -1.0), 1.0)
    ratio = radius * radius / rs
    used, s_u, s_uu, s_uuu, s_w, s_uw, s_uuw, s_ww, s_uww, s_www = _kernel_series(
        t, ratio, radius, rs, chi, max_degree, tolerance
    )
    _kernel_partials_into(
        r, s, p, q, w, rs, s_u, s_uu, s_uuu, s_w, s_uw, s_uuw, s_ww, s_uww, s_www, d2, d3
    )
    return used


@numba.njit(cache=True)
def _kernel_series(t, ratio, radius, rs, chi, max_degree, tolerance):
    """The Legendre series of ``_kernel_derivatives``: (degree used or -1, its nine sums, the
    partials of K in u = r . s and w = |r|^2 |s|^2 up to third order, before scaling)."""
    weight = radius / rs  # a^(2l+1) (rs)^-(l+1) / ratio^l at l = 0
    peak = 6.0 / max(-math.log(ratio), 1e-300)
    # Legendre P_l and derivatives at t for l - 1 and l.
    p_prev, p_cur = 1.0, t
    d1_prev, d1_cur = 0.0, 1.0
    d2_prev, d2_cur = 0.0, 0.0
    d3_prev, d3_cur = 0.0, 0.0
    s_u = 0.0j
    s_uu = 0.0j
    s_uuu = 0.0j
    s_w = 0.0j
    s_uw = 0.0j
    s_uuw = 0.0j
    s_ww = 0.0j
    s_uww = 0.0j
    s_www = 0.0j
    used = -1
    for l in range(1, max_degree + 1):
        weight *= ratio
        c = chi[l] * weight
        alpha = 0.5 * (l + 1.0)
        half_t = 0.5 * t
        q1 = -(alpha * p_cur + half_t * d1_cur)
        q1d = -((alpha + 0.5) * d1_cur + half_t * d2_cur)
        q1dd = -((alpha + 1.0) * d2_cur + half_t * d3_cur)
        q2 = -((alpha + 1.0) * q1 + half_t * q1d)
        q2d = -((alpha + 1.5) * q1d + half_t * q1dd)
        q3 = -((alpha + 2.0) * q2 + half_t * q2d)
        t_u = c * d1_cur
        t_uu = c * d2_cur
        t_uuu = c * d3_cur
        t_w = c * q1
        t_uw = c * q1d
        t_uuw = c * q1dd
        t_ww = c * q2
        t_uww = c * q2d
        t_www = c * q3
        s_u += t_u
        s_uu += t_uu
        s_uuu += t_uuu
        s_w += t_w
        s_uw += t_uw
        s_uuw += t_uuw
        s_ww += t_ww
        s_uww += t_uww
        s_www += t_www
        if l >= 2 and l > peak:
            last = (
                abs(t_u)
                + abs(t_uu)
                + abs(t_uuu)
                + abs(t_w)
                + abs(t_uw)
                + abs(t_uuw)
                + abs(t_ww)
                + abs(t_uww)
                + abs(t_www)
            )
            total = (
                abs(s_u)
                + abs(s_uu)
                + abs(s_uuu)
                + abs(s_w)
                + abs(s_uw)
                + abs(s_uuw)
                + abs(s_ww)
                + abs(s_uww)
                + abs(s_www)
            )
            if last <= tolerance * (1.0 - ratio) * total:
                used = l
                break
        # Advance the Legendre recurrences to l + 1.
        p_next = ((2 * l + 1) * t * p_cur - l * p_prev) / (l + 1.0)
        d1_next = d1_prev + (2 * l + 1) * p_cur
        d2_next = d2_prev + (2 * l + 1) * d1_cur
        d3_next = d3_prev + (2 * l + 1) * d2_cur
        p_prev, p_cur = p_cur, p_next
        d1_prev, d1_cur = d1_cur, d1_next
        d2_prev, d2_cur = d2_cur, d2_next
        d3_prev, d3_cur = d3_cur, d3_next
    if used < 0 and tolerance <= 0.0:
        used = max_degree  # a fixed truncation was asked for
    return used, s_u, s_uu, s_uuu, s_w, s_uw, s_uuw, s_ww, s_uww, s_www


@numba.njit(cache=True)
def _kernel_partials_into(
    r, s, p, q, w, rs, s_u, s_uu, s_uuu, s_w, s_uw, s_uuw, s_ww, s_uww, s_www, d2, d3
):
    """D2 and D3 of ``_kernel_derivatives`` from the series' sums, by the chain rule through
    u = r . s, p = |r|^2 and q = |s|^2."""
    # g(u, w) = K's partials; f(u, p, q) = g(u, p q).
    inv_sqrt_w = 1.0 / rs
    inv_w = 1.0 / w
    g_u = s_u * inv_sqrt_w
    g_uu = s_uu * inv_w
    g_uuu = s_uuu * inv_w * inv_sqrt_w
    g_w = s_w * inv_w
    g_uw = s_uw * inv_w * inv_sqrt_w
    g_uuw = s_uuw * inv_w * inv_w
    g_ww = s_ww * inv_w * inv_w
    g_uww = s_uww * inv_w * inv_w * inv_sqrt_w
    g_www = s_www * inv_w * inv_w * inv_w
    f_u = g_u
    f_uu = g_uu
    f_uuu = g_uuu
    f_up = q * g_uw
    f_uq = p * g_uw
    f_uup = q * g_uuw
    f_uuq = p * g_uuw
    f_upp = q * q * g_uww
    f_upq = g_uw + w * g_uww
    f_pq = g_w + w * g_ww
    f_ppq = 2.0 * q * g_ww + p * q * q * g_www
    for a in range(3):
        for cc in range(3):
            d2[a, cc] = (
                (f_u if a == cc else 0.0)
                + f_uu * s[a] * r[cc]
                + 2.0 * f_up * r[a] * r[cc]
                + 2.0 * f_uq * s[a] * s[cc]
                + 4.0 * f_pq * r[a] * s[cc]
            )
    for a in range(3):
        for b in range(3):
            for cc in range(3):
                value = (
                    (f_uuu * s[b] + 2.0 * f_uup * r[b]) * s[a] * r[cc]
                    + 2.0 * (f_uup * s[b] + 2.0 * f_upp * r[b]) * r[a] * r[cc]
                    + 2.0 * (f_uuq * s[b] + 2.0 * f_upq * r[b]) * s[a] * s[cc]
                    + 4.0 * (f_upq * s[b] + 2.0 * f_ppq * r[b]) * r[a] * s[cc]
                )
                if a == cc:
                    value += f_uu * s[b] + 2.0 * f_up * r[b]
                if b == cc:
                    value += f_uu * s[a] + 2.0 * f_up * r[a]
                if a == b:
                    value += 2.0 * f_up * r[cc] + 4.0 * f_pq * s[cc]
                d3[a, b, cc] = value


@numba.njit(cache=True)
def _pair_block(x_j, x_i, radius, chi, max_degree, tolerance, block, d2, d3):
    """The (6, 3, 3) block A of w_k = Re sum_ij M_j^H A_k(x_j, x_i) M_i, into ``block``."""
    used = _kernel_derivatives(x_j, x_i, radius, chi, max_degree, tolerance, d2, d3)
    for f in range(3):
        for cc in range(3):
            for b in range(3):
                block[b, f, cc] = _FORCE_SCALE * d3[f, b, cc]
            # eps_ebd x_b D3[f, d, c]
            t0 = x_j[1] * d3[f, 2, cc] - x_j[2] * d3[f, 1, cc]
            t1 = x_j[2] * d3[f, 0, cc] - x_j[0] * d3[f, 2, cc]
            t2 = x_j[0] * d3[f, 1, cc] - x_j[1] * d3[f, 0, cc]
            # eps_efa D2[a, c]: e = 0: (f, a) = (1, 2) +, (2, 1) -; etc.
            if f == 0:
                e0, e1, e2 = 0.0j, -d2[2, cc], d2[1, cc]
            elif f == 1:
                e0, e1, e2 = d2[2, cc], 0.0j, -d2[0, cc]
            else:
                e0, e1, e2 = -d2[1, cc], d2[0, cc], 0.0j
            block[3, f, cc] = _FORCE_SCALE * (t0 + e0)
            block[4, f, cc] = _FORCE_SCALE * (t1 + e1)
            block[5, f, cc] = _FORCE_SCALE * (t2 + e2)
    return used


@numba.njit(cache=True)
def _rotating_moment_into(x, y, z, strength, moment):
    """moment (3,) <- strength (u - j v): the phasor of a dipole rotating about the unit axis
    (x, y, z), with u, v as ``sphere_dipole.perpendicular_basis`` (helper = least aligned world
    axis, u = helper x axis, v = axis x u)."""
    ax, ay, az = abs(x), abs(y), abs(z)
    if ax <= ay and ax <= az:
        ux, uy, uz = 0.0, -z, y
    elif ay <= az:
        ux, uy, uz = z, 0.0, -x
    else:
        ux, uy, uz = -y, x, 0.0
    norm = math.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux / norm, uy / norm, uz / norm
    vx, vy, vz = y * uz - z * uy, z * ux - x * uz, x * uy - y * ux
    moment[0] = strength * (ux - 1.0j * vx)
    moment[1] = strength * (uy - 1.0j * vy)
    moment[2] = strength * (uz - 1.0j * vz)


@numba.njit(cache=True)
def _moment_form(block, k, moment):
    """Re(moment^H block[k] moment): wrench component k of a (6, 3, 3) block."""
    acc = 0.0j
    for f in range(3):
        row = 0.0j
        for cc in range(3):
            row += block[k, f, cc] * moment[cc]
        acc += moment[f].conjugate() * row
    return acc.real


@numba.njit(cache=True)
def _rotating_wrenches(
    sources, axes_u, axes_v, strengths, kas, fractions, radii, max_degrees, tolerance, out
):
    """One rotating source per row: the wrench on a sphere (a shell: fractions = a / b > 0) at
    the origin from a source at x."""
    count = sources.shape[0]
    block = np.empty((6, 3, 3), dtype=np.complex128)
    d2 = np.empty((3, 3), dtype=np.complex128)
    d3 = np.empty((3, 3, 3), dtype=np.complex128)
    cap = 0
    for n in range(count):
        cap = max(cap, max_degrees[n])
    chi = np.empty(cap + 2, dtype=np.complex128)
    moment = np.empty(3, dtype=np.complex128)
    last_ka = np.nan + 0.0j
    last_fraction = np.nan
    last_len = 0
    worst = 0
    for n in range(count):
        needed = max_degrees[n] + 2
        if kas[n] != last_ka or fractions[n] != last_fraction or needed > last_len:
            _sphere_factors_into(kas[n], fractions[n], chi[:needed])
            last_ka = kas[n]
            last_fraction = fractions[n]
            last_len = needed
        used = _pair_block(
            sources[n], sources[n], radii[n], chi, max_degrees[n], tolerance, block, d2, d3
        )
        if used < 0:
            worst = -1
        for a in range(3):
            moment[a] = axes_u[n, a] - 1.0j * axes_v[n, a]
        m2 = strengths[n] * strengths[n]
        for k in range(6):
            out[n, k] = m2 * _moment_form(block, k, moment)
    return worst


@numba.njit(cache=True)
def _all_blocks(relative, radius, chi, max_degree, tolerance, out):
    """Blocks (j, i) of every source pair into out (6, 3n, 3n); -1 if a series did not converge."""
    n = relative.shape[0]
    block = np.empty((6, 3, 3), dtype=np.complex128)
    d2 = np.empty((3, 3), dtype=np.complex128)
    d3 = np.empty((3, 3, 3), dtype=np.complex128)
    worst = 0
    for j in range(n):
        for i in range(n):
            if (
                _pair_block(
                    relative[j], relative[i], radius, chi, max_degree, tolerance, block, d2, d3
                )
                < 0
            ):
                worst = -1
            for k in range(6):
                for a in range(3):
                    for cc in range(3):
                        out[k, 3 * j + a, 3 * i + cc] = block[k, a, cc]
    return worst


@numba.njit(cache=True)
def _rotating_wrenches_table(sources, axes, strengths, chi_table, radii, tolerance, out):
    """Hot path of the world: sphere n at the origin, one rotating source at sources[n].

    ``chi_table[n]`` holds sphere n's response factors (its length bounds the degree); axes (n, 3)
    unit rotation axes.  Returns -1 if some series needs more degrees than the table holds.
    """
    count = sources.shape[0]
    block = np.empty((6, 3, 3), dtype=np.complex128)
    d2 = np.empty((3, 3), dtype=np.complex128)
    d3 = np.empty((3, 3, 3), dtype=np.complex128)
    moment = np.empty(3, dtype=np.complex128)
    max_degree = chi_table.shape[1] - 1
    worst = 0
    for n in range(count):
        x, y, z = axes[n, 0], axes[n, 1], axes[n, 2]
        _rotating_moment_into(x, y, z, 1.0, moment)
        if (
            _pair_block(
                sources[n], sources[n], radii[n], chi_table[n], max_degree, tolerance, block, d2, d3
            )
            < 0
        ):
            worst = -1
        m2 = strengths[n] * strengths[n]
        for k in range(6):
            out[n, k] = m2 * _moment_form(block, k, moment)
    return worst


@numba.njit(cache=True)
def _object_wrench_from_source(
    position, rotation, offsets, radii, source, axis, strength, chi_table, tolerance, out
):
    """The world's hot path fused: the wrench [f, tau] about the body origin (world frame) on
    spheres at ``offsets`` (s, 3, body frame) of a body at (position, rotation) from one rotating
    source at ``source`` (axis (3,), normalised here), into out (6,) (overwritten).

    The same steps as ``ObjectWrenchModel.wrench`` with ``RotatingSourceEvaluator.wrenches`` (the
    floor at 1.01 r, the Eq. 8 basis, the block of ``_pair_block``), without numpy's per-call
    overhead on 3-vectors.  Returns -1 if some series needs more degrees than the table holds.
    """
    block = np.empty((6, 3, 3), dtype=np.complex128)
    d2 = np.empty((3, 3), dtype=np.complex128)
    d3 = np.empty((3, 3, 3), dtype=np.complex128)
    moment = np.empty(3, dtype=np.complex128)
    relative = np.empty(3)
    lever = np.empty(3)
    sphere = np.empty(6)
    max_degree = chi_table.shape[1] - 1
    norm = math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
    x, y, z = axis[0] / norm, axis[1] / norm, axis[2] / norm
    _rotating_moment_into(x, y, z, 1.0, moment)
    m2 = strength * strength
    for k in range(6):
        out[k] = 0.0
    worst = 0
    for n in range(offsets.shape[0]):
        _source_seen_from_sphere(position, rotation, offsets[n], source, radii[n], lever, relative)
        if (
            _pair_block(
                relative, relative, radii[n], chi_table[n], max_degree, tolerance, block, d2, d3
            )
            < 0
        ):
            worst = -1
        for k in range(6):
            sphere[k] = m2 * _moment_form(block, k, moment)
        _add_about_body_origin(out, sphere, lever)
    return worst


@numba.njit(cache=True)
def _source_seen_from_sphere(position, rotation, offset, source, radius, lever, relative):
    """lever (3,) <- the sphere's world offset R offset; relative (3,) <- the source seen from the
    sphere's centre, -rho, with |rho| floored at 1.01 r (inside a sphere there is no solution; the
    source's walls prevent it).  Returns the floored |rho|."""
    for a in range(3):
        lever[a] = (
            rotation[a, 0] * offset[0] + rotation[a, 1] * offset[1] + rotation[a, 2] * offset[2]
        )
        relative[a] = position[a] + lever[a] - source[a]  # rho: source -> sphere
    distance = math.sqrt(
        relative[0] * relative[0] + relative[1] * relative[1] + relative[2] * relative[2]
    )
    floor = 1.01 * radius
    scale = floor / distance if distance < floor else 1.0
    for a in range(3):
        relative[a] = -(relative[a] * scale)
    return floor if distance < floor else distance


@numba.njit(cache=True)
def _add_about_body_origin(out, sphere, lever):
    """out (6,) += a sphere's wrench (about its centre) moved to the body origin: tau += lever x f."""
    for k in range(3):
        out[k] += sphere[k]
    out[3] += sphere[3] + (lever[1] * sphere[2] - lever[2] * sphere[1])
    out[4] += sphere[4] + (lever[2] * sphere[0] - lever[0] * sphere[2])
    out[5] += sphere[5] + (lever[0] * sphere[1] - lever[1] * sphere[0])


class RotatingSourceEvaluator:
    """Fast repeated evaluation for fixed spheres (the simulated world's hot path, no validation).

    Caches each sphere's response factors per frequency and grows the table when a source comes
    closer than its length resolves.
    """

    def __init__(
        self,
        radii,
        conductivities,
        *,
        tolerance: float = DEFAULT_TOLERANCE,
        degree=32,
        inner_radii=0.0,
    ):
        self.radii = np.ascontiguousarray(np.atleast_1d(np.asarray(radii, dtype=float)))
        self.conductivities = np.broadcast_to(
            np.asarray(conductivities, dtype=float), self.radii.shape
        ).copy()
        #: a / b of each sphere (0: solid; a shell's cavity otherwise).
        self.inner_fractions = np.broadcast_to(
            inner_fractions(np.broadcast_to(inner_radii, self.radii.shape), self.radii),
            self.radii.shape,
        ).copy()
        self.tolerance = float(tolerance)
        self._degree = int(degree)
        self._tables: dict[float, np.ndarray] = {}
        self._five_tables: dict[float, np.ndarray] = {}

    def _table(self, frequency_hz: float) -> np.ndarray:
        table = self._tables.get(frequency_hz)
        if table is None or table.shape[1] < self._degree + 2:
            table = np.empty((self.radii.size, self._degree + 2), dtype=np.complex128)
            for n, (a, sigma) in enumerate(zip(self.radii, self.conductivities, strict=True)):
                ka = complex(wavenumber_radius(a, sigma, frequency_hz))
                _sphere_factors_into(ka, self.inner_fractions[n], table[n])
            self._tables[frequency_hz] = table
        return table

    def _five_table(self, frequency_hz: float) -> np.ndarray:
        """(s, 5, L + 2): each sphere's ``_five_frequency_factors_into`` (a slow spin's chi_l)."""
        table = self._five_tables.get(frequency_hz)
        if table is None or table.shape[2] < self._degree + 2:
            table = np.empty((self.radii.size, 5, self._degree + 2), dtype=np.complex128)
            for n, (a, sigma) in enumerate(zip(self.radii, self.conductivities, strict=True)):
                fraction = self.inner_fractions[n]
                _five_frequency_factors_into(
                    float(a), fraction, float(sigma), frequency_hz, table[n]
                )
            self._five_tables[frequency_hz] = table
        return table

    def object_wrench(
        self,
        position,
        rotation,
        offsets,
        source,
        axis,
        dipole_strength,
        frequency_hz,
        out,
        angular_velocity=None,
    ) -> bool:
        """The fused ``_object_wrench_from_source`` into out (6,); False (out undefined) when the
        table is too short for this distance (then use ``wrenches``, which grows it).  With a
        nonzero ``angular_velocity`` (3,), rad/s: ``_object_wrench_spinning_from_source``, which
        grows the tables itself (its degree cap is known before the sum), always True."""
        if angular_velocity is not None and (
            angular_velocity[0] != 0.0 or angular_velocity[1] != 0.0 or angular_velocity[2] != 0.0
        ):
            frequency_hz = float(frequency_hz)
            spin = kernel_array(angular_velocity)
            while (
                _object_wrench_spinning_from_source(
                    position,
                    rotation,
                    offsets,
                    self.radii,
                    self.inner_fractions,
                    self.conductivities,
                    source,
                    axis,
                    float(dipole_strength),
                    frequency_hz,
                    spin,
                    self._table(frequency_hz),
                    self._five_table(frequency_hz),
                    self.tolerance,
                    out,
                )
                < 0
            ):
                if self._degree >= MAX_DEGREE:
                    _not_converged("position")
                self._degree = min(2 * self._degree, MAX_DEGREE)
            return True
        return (
            _object_wrench_from_source(
                position,
                rotation,
                offsets,
                self.radii,
                source,
                axis,
                float(dipole_strength),
                self._table(float(frequency_hz)),
                self.tolerance,
                out,
            )
            == 0
        )

    def wrenches(
        self, rho, omega_hat, dipole_strength, frequency_hz, angular_velocity=None
    ) -> np.ndarray:
        """(s, 6) wrench on each sphere from one rotating source; rho (s, 3) source -> sphere.

        ``angular_velocity`` (3,): the spheres' common spin, rad/s (a rigid body's), or None.
        Preconditions (not checked): |rho| > radius, unit omega_hat (3,), m >= 0.
        """
        rho = np.asarray(rho, dtype=float)
        if angular_velocity is not None and np.any(np.asarray(angular_velocity) != 0.0):
            return self._spinning_wrenches(
                rho, omega_hat, dipole_strength, frequency_hz, angular_velocity
            )
        sources = np.ascontiguousarray(-rho)
        axes = kernel_array(np.broadcast_to(omega_hat, rho.shape))
        strengths = np.full(rho.shape[0], float(dipole_strength))
        out = np.empty((rho.shape[0], 6))
        while True:
            table = self._table(float(frequency_hz))
            status = _rotating_wrenches_table(
                sources, axes, strengths, table, self.radii, self.tolerance, out
            )
            if status == 0:
                return out
            if self._degree >= MAX_DEGREE:
                _not_converged("rho")
            self._degree = min(2 * self._degree, MAX_DEGREE)

    def _spinning_wrenches(self, rho, omega_hat, dipole_strength, frequency_hz, angular_velocity):
        spin = kernel_array(angular_velocity).reshape(3)
        sources = np.ascontiguousarray(-rho)
        out = np.empty((rho.shape[0], 6))
        caps = np.array(
            [
                _degree_cap(float(a * a / (x @ x)), self.tolerance)
                for a, x in zip(self.radii, sources, strict=True)
            ],
            dtype=np.int64,
        )
        _spinning_self_wrenches(
            sources,
            np.ascontiguousarray(omega_hat, dtype=float),
            float(dipole_strength),
            self.radii,
            self.inner_fractions,
            self.conductivities,
            float(frequency_hz),
            spin,
            caps,
            self.tolerance,
            out,
        )
        return out


# ---------------------------------------------------------------------------------------------
# The spinning sphere: chi_l(w + m Omega) through rotated isotropic kernels (module docstring).
# ---------------------------------------------------------------------------------------------


def _shifted_factors(max_degree, radius, conductivity, frequency_hz, spin_rate, fraction=0.0):
    """(2L+1, L+1) chi_l(w + m Omega) for m = -L..L (rows) and l = 0..L (columns)."""
    count = 2 * max_degree + 1
    out = np.zeros((count, max_degree + 1), dtype=np.complex128)
    shifted = frequency_hz + np.arange(-max_degree, max_degree + 1) * spin_rate / (2.0 * np.pi)
    row = np.empty(max_degree + 1, dtype=np.complex128)
    for index, f in enumerate(shifted):
        if abs(f) <= 1e-12 * max(abs(frequency_hz), spin_rate / (2.0 * np.pi)):
            continue  # a field at rest in the body: no eddy current
        ka = complex(wavenumber_radius(radius, conductivity, abs(f)))
        _sphere_factors_into(ka, fraction, row)
        out[index] = row if f > 0.0 else np.conj(row)
    return out


def _rodrigues(axis, angles) -> np.ndarray:
    """(N, 3, 3) rotations by ``angles`` about the unit ``axis``."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    c, s = np.cos(angles)[:, None, None], np.sin(angles)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def spin_kernel_weights(
    max_degree, radius, conductivity, frequency_hz, angular_velocity, *, inner_fraction=0.0
):
    """The rotated kernels of a spinning sphere: (chi~ (N, L+1), R (N, 3, 3)).

    `sum_k K[chi~_k](r, R_k s)` is the reflected kernel with chi_l(w + m Omega) (module docstring);
    a sphere at rest (or Omega = 0) gives N = 1, chi~_0 = chi_l, R_0 = I.  ``inner_fraction``:
    a shell's a / b (0: solid).
    """
    max_degree = int(max_degree)
    omega = np.asarray(angular_velocity, dtype=float).reshape(3)
    rate = float(np.sqrt(omega @ omega))
    if rate == 0.0:
        chi = np.zeros((1, max_degree + 1), dtype=np.complex128)
        if frequency_hz > 0.0:
            ka = complex(wavenumber_radius(radius, conductivity, frequency_hz))
            _sphere_factors_into(ka, inner_fraction, chi[0])
        return chi, np.eye(3)[None]
    count = 2 * max_degree + 1
    shifted = _shifted_factors(max_degree, radius, conductivity, frequency_hz, rate, inner_fraction)
    m = np.arange(-max_degree, max_degree + 1)
    shifted[np.abs(m)[:, None] > np.arange(max_degree + 1)[None, :]] = 0.0  # |m| <= l
    alphas = 2.0 * np.pi * np.arange(count) / count
    weights = np.exp(1.0j * np.outer(alphas, m)) @ shifted / count
    return np.ascontiguousarray(weights), _rodrigues(omega / rate, alphas)


@numba.njit(cache=True)
def _turned_into(rotation, vector, out):
    """out (3,) <- rotation (3, 3) @ vector (3,)."""
    for a in range(3):
        out[a] = (
            rotation[a, 0] * vector[0] + rotation[a, 1] * vector[1] + rotation[a, 2] * vector[2]
        )


@numba.njit(cache=True)
def _spinning_blocks(field_points, sources, radius, weights, rotations, max_degree, out):
    """out[k, 3j+a, 3i+c] = sum_q A[weights_q](x_j, R_q x_i)[k, a, d] R_q[d, c] (fixed degree)."""
    block = np.empty((6, 3, 3), dtype=np.complex128)
    d2 = np.empty((3, 3), dtype=np.complex128)
    d3 = np.empty((3, 3, 3), dtype=np.complex128)
    turned = np.empty(3)
    out[:] = 0.0
    for q in range(weights.shape[0]):
        if np.max(np.abs(weights[q])) == 0.0:
            continue
        rotation = rotations[q]
        for i in range(sources.shape[0]):
            _turned_into(rotation, sources[i], turned)
            for j in range(field_points.shape[0]):
                _pair_block(
                    field_points[j], turned, radius, weights[q], max_degree, 0.0, block, d2, d3
                )
                for k in range(6):
                    for a in range(3):
                        for cc in range(3):
                            acc = 0.0j
                            for d in range(3):
                                acc += block[k, a, d] * rotation[d, cc]
                            out[k, 3 * j + a, 3 * i + cc] += acc


@numba.njit(cache=True)
def _spinning_d2(field_points, sources, radius, weights, rotations, max_degree, out):
    """out[p, i] = sum_q D2[weights_q](r_p, R_q s_i) R_q (fixed degree): B_ind's kernel."""
    d2 = np.empty((3, 3), dtype=np.complex128)
    d3 = np.empty((3, 3, 3), dtype=np.complex128)
    turned = np.empty(3)
    out[:] = 0.0
    for q in range(weights.shape[0]):
        rotation = rotations[q]
        for i in range(sources.shape[0]):
            _turned_into(rotation, sources[i], turned)
            for p in range(field_points.shape[0]):
                _kernel_derivatives(
                    field_points[p], turned, radius, weights[q], max_degree, 0.0, d2, d3
                )
                for a in range(3):
                    for cc in range(3):
                        acc = 0.0j
                        for d in range(3):
                            acc += d2[a, d] * rotation[d, cc]
                        out[p, i, a, cc] += acc


@numba.njit(cache=True)
def _spin_weights_into(
    max_degree, radius, fraction, conductivity, frequency_hz, spin, weights, rotations
):
    """``spin_kernel_weights`` compiled, for Omega > 0: chi~ (2L+1, L+1) and R (2L+1, 3, 3)."""
    count = 2 * max_degree + 1
    rate = math.sqrt(spin[0] * spin[0] + spin[1] * spin[1] + spin[2] * spin[2])
    axis = spin / rate
    phases = np.empty((count, count), dtype=np.complex128)
    for k in range(count):
        alpha = 2.0 * math.pi * k / count
        for mi in range(count):
            phases[k, mi] = complex(math.cos((mi - max_degree) * alpha), 0.0)
            phases[k, mi] += 1.0j * math.sin((mi - max_degree) * alpha)
        _rotation_into(axis, alpha, rotations[k])
    weights[:] = 0.0
    row = np.empty(max_degree + 1, dtype=np.complex128)
    floor = 1e-12 * max(abs(frequency_hz), rate / (2.0 * math.pi))
    for mi in range(count):
        m = mi - max_degree
        f = frequency_hz + m * rate / (2.0 * math.pi)
        if abs(f) <= floor:
            continue
        delta = math.sqrt(2.0 / (MU0 * conductivity * 2.0 * math.pi * abs(f)))
        _sphere_factors_into((1.0 - 1.0j) * radius / delta, fraction, row)
        for l in range(abs(m), max_degree + 1):
            chi = row[l] if f > 0.0 else row[l].conjugate()
            for k in range(count):
                weights[k, l] += chi * phases[k, mi] / count


@numba.njit(cache=True)
def _rotation_into(axis, alpha, out):
    c, s_ = math.cos(alpha), math.sin(alpha)
    x, y, z = axis[0], axis[1], axis[2]
    out[0, 0] = c + x * x * (1 - c)
    out[0, 1] = x * y * (1 - c) - z * s_
    out[0, 2] = x * z * (1 - c) + y * s_
    out[1, 0] = y * x * (1 - c) + z * s_
    out[1, 1] = c + y * y * (1 - c)
    out[1, 2] = y * z * (1 - c) - x * s_
    out[2, 0] = z * x * (1 - c) - y * s_
    out[2, 1] = z * y * (1 - c) + x * s_
    out[2, 2] = c + z * z * (1 - c)


#: The relative frequency step of the slow-spin expansion's differences in w.
_SLOW_SPIN_ETA = 1e-3


@numba.njit(cache=True)
def _five_frequency_factors_into(radius, fraction, conductivity, frequency_hz, chis):
    """chis (5, L+1) <- chi_l at w (1 + (k - 2) eta), k = 0..4: the slow-spin expansion's
    differences in w (they depend on the sphere and the frequency only, so the world caches them)."""
    for k in range(5):
        f = frequency_hz * (1.0 + (k - 2) * _SLOW_SPIN_ETA)
        delta = math.sqrt(2.0 / (MU0 * conductivity * 2.0 * math.pi * f))
        _sphere_factors_into((1.0 - 1.0j) * radius / delta, fraction, chis[k])


@numba.njit(cache=True)
def _slow_spin_weights_into(max_degree, frequency_hz, spin, chis, weights, rotations):
    """A slow spin (L Omega <= SLOW_SPIN w): chi_l(w + m Omega) to third order in m Omega, and
    m^p as (j d/d alpha)^p of the turned kernel by five-point differences (module docstring's
    identity): five turned kernels instead of 2L + 1.  Truncation ~ (L Omega / w)^4 / 24.
    ``chis`` (5, >= L+1): ``_five_frequency_factors_into``."""
    rate = math.sqrt(spin[0] * spin[0] + spin[1] * spin[1] + spin[2] * spin[2])
    axis = spin / rate
    omega = 2.0 * math.pi * frequency_hz
    eta = _SLOW_SPIN_ETA
    step = 1e-2 / max_degree  # L h small: the differences of P_l(alpha) are accurate
    d1 = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / 12.0
    d2 = np.array([-1.0, 16.0, -30.0, 16.0, -1.0]) / 12.0
    d3 = np.array([-1.0, 2.0, 0.0, -2.0, 1.0]) / 2.0
    x = rate / (omega * eta)  # Omega in units of the frequency step
    for s_ in range(5):
        _rotation_into(axis, (s_ - 2) * step, rotations[s_])
    for l in range(max_degree + 1):
        c0 = chis[2, l]
        c1 = (chis[0, l] - 8.0 * chis[1, l] + 8.0 * chis[3, l] - chis[4, l]) / 12.0
        c2 = (-chis[0, l] + 16.0 * chis[1, l] - 30.0 * chis[2, l] + 16.0 * chis[3, l]) / 12.0
        c2 -= chis[4, l] / 12.0
        c3 = (-chis[0, l] + 2.0 * chis[1, l] - 2.0 * chis[3, l] + chis[4, l]) / 2.0
        # sum_p (Omega^p / p!) chi^(p) (j d/d alpha)^p, chi^(p) = c_p / (w eta)^p
        t1 = 1.0j * x * c1 / step
        t2 = -0.5 * x * x * c2 / (step * step)
        t3 = -1.0j * x * x * x * c3 / (6.0 * step * step * step)
        for s_ in range(5):
            weights[s_, l] = t1 * d1[s_] + t2 * d2[s_] + t3 * d3[s_]
        weights[2, l] += c0


@numba.njit(cache=True)
def _spinning_sphere_wrench_into(
    x, moment, radius, fraction, conductivity, frequency_hz, spin, cap, tolerance, rest, five, out
):
    """out (6,) <- the wrench on a sphere at the origin spinning at ``spin`` from a source at x
    with phasor ``moment``; the degree is where the sphere at rest converges (same q^l), at most
    ``cap``.  rest (>= cap + 2): chi_l at w; five (5, >= cap + 1) ``_five_frequency_factors_into``
    or (5, 0) to compute it here."""
    d2 = np.empty((3, 3), dtype=np.complex128)
    d3 = np.empty((3, 3, 3), dtype=np.complex128)
    spins = np.empty((6, 3, 3), dtype=np.complex128)
    one = np.empty((1, 3))
    used = _kernel_derivatives(x, x, radius, rest, cap, tolerance, d2, d3)
    degree = cap if used < 0 else max(used, 2)
    rate = math.sqrt(spin[0] * spin[0] + spin[1] * spin[1] + spin[2] * spin[2])
    if degree * rate <= SLOW_SPIN * 2.0 * math.pi * frequency_hz:
        if five.shape[1] == 0:
            five = np.empty((5, degree + 1), dtype=np.complex128)
            _five_frequency_factors_into(radius, fraction, conductivity, frequency_hz, five)
        weights = np.empty((5, degree + 1), dtype=np.complex128)
        rotations = np.empty((5, 3, 3))
        _slow_spin_weights_into(degree, frequency_hz, spin, five, weights, rotations)
    else:
        count = 2 * degree + 1
        weights = np.empty((count, degree + 1), dtype=np.complex128)
        rotations = np.empty((count, 3, 3))
        _spin_weights_into(
            degree, radius, fraction, conductivity, frequency_hz, spin, weights, rotations
        )
    for a in range(3):
        one[0, a] = x[a]
    _spinning_blocks(one, one, radius, weights, rotations, degree, spins)
    for k in range(6):
        out[k] = _moment_form(spins, k, moment)


@numba.njit(cache=True)
def _spinning_self_wrenches(
    sources,
    axis,
    strength,
    radii,
    fractions,
    conductivities,
    frequency_hz,
    spin,
    caps,
    tolerance,
    out,
):
    """The world's general path with spin: sphere n at the origin, the source rotating about the
    unit ``axis`` at sources[n] (``_spinning_sphere_wrench_into`` per sphere)."""
    moment = np.empty(3, dtype=np.complex128)
    _rotating_moment_into(axis[0], axis[1], axis[2], strength, moment)
    none = np.empty((5, 0), dtype=np.complex128)
    for n in range(sources.shape[0]):
        rest = np.empty(caps[n] + 2, dtype=np.complex128)
        delta = math.sqrt(2.0 / (MU0 * conductivities[n] * 2.0 * math.pi * frequency_hz))
        _sphere_factors_into((1.0 - 1.0j) * radii[n] / delta, fractions[n], rest)
        _spinning_sphere_wrench_into(
            sources[n],
            moment,
            radii[n],
            fractions[n],
            conductivities[n],
            frequency_hz,
            spin,
            caps[n],
            tolerance,
            rest,
            none,
            out[n],
        )


@numba.njit(cache=True)
def _object_wrench_spinning_from_source(
    position,
    rotation,
    offsets,
    radii,
    fractions,
    conductivities,
    source,
    axis,
    strength,
    frequency_hz,
    spin,
    rest_table,
    five_table,
    tolerance,
    out,
):
    """``_object_wrench_from_source`` for a spinning body: the same lever arms and 1.01 r floor,
    each sphere by ``_spinning_sphere_wrench_into`` with the cached chi_l tables (rest_table
    (s, Lt) at w, five_table (s, 5, Lt) the slow-spin differences).  Returns -1 (out undefined)
    when a sphere's degree cap needs more than the tables hold."""
    moment = np.empty(3, dtype=np.complex128)
    relative = np.empty(3)
    lever = np.empty(3)
    sphere = np.empty(6)
    norm = math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
    _rotating_moment_into(axis[0] / norm, axis[1] / norm, axis[2] / norm, strength, moment)
    for k in range(6):
        out[k] = 0.0
    for n in range(offsets.shape[0]):
        distance = _source_seen_from_sphere(
            position, rotation, offsets[n], source, radii[n], lever, relative
        )
        cap = _degree_cap(radii[n] * radii[n] / (distance * distance), tolerance)
        if cap + 2 > rest_table.shape[1]:
            return -1
        _spinning_sphere_wrench_into(
            relative,
            moment,
            radii[n],
            fractions[n],
            conductivities[n],
            frequency_hz,
            spin,
            cap,
            tolerance,
            rest_table[n, : cap + 2],
            five_table[n],
            sphere,
        )
        _add_about_body_origin(out, sphere, lever)
    return 0


def _spinning_matrices(
    relative, radius, conductivity, frequency_hz, angular_velocity, cap, inner_fraction
):
    """Unsymmetrised (6, 3n, 3n) blocks of a spinning sphere; doubled for a static field."""
    weights, rotations = spin_kernel_weights(
        cap, radius, conductivity, frequency_hz, angular_velocity, inner_fraction=inner_fraction
    )
    n = relative.shape[0]
    out = np.empty((6, 3 * n, 3 * n), dtype=np.complex128)
    points = np.ascontiguousarray(relative)
    _spinning_blocks(points, points, radius, weights, rotations, cap, out)
    return 2.0 * out if frequency_hz == 0.0 else out


# ---------------------------------------------------------------------------------------------
# Public API.
# ---------------------------------------------------------------------------------------------


def _check_tolerance(tolerance, degree):
    if degree is not None:
        degree = int(degree)
        if not 1 <= degree <= MAX_DEGREE:
            raise ValueError(f"degree: must be in [1, {MAX_DEGREE}] (got {degree})")
        return 0.0, degree
    tolerance = float(tolerance)
    if not (0.0 < tolerance < 1.0):
        raise ValueError(f"tolerance: must be in (0, 1) (got {tolerance})")
    return tolerance, None


def _angular_velocity(angular_velocity):
    if angular_velocity is None:
        return None
    spin = as_vectors("angular_velocity", angular_velocity).reshape(3).astype(float)
    return check_magnitude("angular_velocity", spin, 2.0 * np.pi * FREQUENCY_RANGE[1])


def _checked_phasors(dipole_phasors, shape) -> np.ndarray:
    """Complex phasors reshaped to ``shape``, finite and within ``MAX_DIPOLE_STRENGTH`` (their
    squares enter the wrench), else ValueError naming ``dipole_phasors``."""
    try:
        phasors = np.asarray(dipole_phasors, dtype=complex)
    except (TypeError, ValueError):
        raise ValueError(
            f"dipole_phasors: expected complex numbers (got {dipole_phasors!r})"
        ) from None
    if not np.all(np.isfinite(phasors)):
        raise ValueError("dipole_phasors: must be finite")
    if phasors.size != math.prod(shape):
        raise ValueError(
            f"dipole_phasors: expected shape {shape} (one phasor per source), got {phasors.shape}"
        )
    phasors = phasors.reshape(shape)
    check_magnitude("dipole_phasors", np.abs(phasors), MAX_DIPOLE_STRENGTH)
    return phasors


#: Degree cap of a spinning sphere's series: its weights are (2L + 1, L + 1) complex numbers,
#: 128 MB at this cap (which the default tolerance reaches at rho / r ~ 1.02).
MAX_SPIN_DEGREE = 2000


def _not_converged(name: str):
    raise ValueError(
        f"{name}: the multipole series did not converge below degree {MAX_DEGREE}: a source is "
        "too close to the sphere's surface"
    )


def _check_reach(name: str, q_max: float, tolerance: float, degree, *, spinning=False) -> int:
    """The series' degree cap for the closest source (q_max = (r / rho)^2 there), or ValueError
    naming ``name`` up front where the series cannot converge: where even its geometric factor
    q^l at the largest degree, times the tail 1 / (1 - q), is above the tolerance (each term is
    at least that large a fraction of the sum), or a spinning sphere's cap exceeds
    ``MAX_SPIN_DEGREE``.  With a fixed ``degree`` there is nothing to converge."""
    if degree is not None:
        return degree
    if not q_max < 1.0:
        raise ValueError(f"{name}: a source on or inside the sphere (rho / r <= 1)")
    largest = MAX_SPIN_DEGREE if spinning else MAX_DEGREE
    if largest * math.log(q_max) - math.log1p(-q_max) > math.log(tolerance):
        raise ValueError(
            f"{name}: a source at rho / r = {q_max**-0.5:.10g} is too close to the sphere's "
            f"surface for the multipole series below degree {largest} at tolerance {tolerance:g}"
        )
    cap = _degree_cap(q_max, tolerance)
    if spinning and cap > MAX_SPIN_DEGREE:
        raise ValueError(
            f"{name}: a source at rho / r = {q_max**-0.5:.10g} needs degree {cap} of the spinning "
            f"sphere's series (at most {MAX_SPIN_DEGREE}: its weights grow as the square)"
        )
    return cap


def sphere_wrench(
    rho,
    omega_hat,
    dipole_strength,
    radius,
    conductivity,
    *,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
    tolerance: float = DEFAULT_TOLERANCE,
    degree: int | None = None,
    inner_radius=0.0,
) -> np.ndarray:
    """Exact time-averaged wrench on a sphere from one rotating dipole, broadcasting.

    Same arguments, frame, broadcasting and errors as ``wrench_model.sphere_wrench`` (and
    ``physics_model.sphere_wrench``, its degree-1 term).

    Args:
        rho: (..., 3) displacement from the source centre to the sphere centre, m.
        omega_hat: (..., 3) rotation axis of the dipole (normalised here); the dipole turns
            right-handedly about it.
        dipole_strength: m, A m^2 (>= 0).
        radius: sphere radius r, m.
        conductivity: sigma, S/m.
        frequency_hz: rotation frequency f, Hz.
        tolerance: relative truncation tolerance of the multipole series.
        degree: if given, sum exactly the degrees 1 .. degree instead (tolerance ignored).
        inner_radius: a shell's cavity radius, m (0: a solid sphere; else < radius, which is then
            the outer radius; Eq. S7).

    Returns:
        (..., 6) [fx, fy, fz, tau_x, tau_y, tau_z] (N, N m) at the sphere centre, in the frame of rho.

    Raises:
        ValueError: naming the argument, for non-finite, non-positive (m: negative) values, a zero
            axis, or a sphere centre not outside the source (|rho| <= r).
    """
    tolerance, degree = _check_tolerance(tolerance, degree)
    rho, omega_hat, m, radius, conductivity, frequency_hz = _validated_inputs(
        rho, omega_hat, dipole_strength, radius, conductivity, frequency_hz
    )
    inner = as_nonnegative_array("inner_radius", inner_radius)
    leading = np.broadcast_shapes(
        rho.shape[:-1], m.shape, radius.shape, conductivity.shape, frequency_hz.shape, inner.shape
    )
    rho = np.broadcast_to(rho, leading + (3,)).reshape(-1, 3)
    omega_hat = np.broadcast_to(omega_hat, leading + (3,)).reshape(-1, 3)
    m = np.broadcast_to(m, leading).ravel()
    radius = np.broadcast_to(radius, leading).ravel().astype(float)
    fractions = inner_fractions(np.broadcast_to(inner, leading).ravel(), radius)
    conductivity = np.broadcast_to(conductivity, leading).ravel()
    frequency_hz = np.broadcast_to(frequency_hz, leading).ravel()
    u, v = perpendicular_basis(omega_hat)
    kas = wavenumber_radius(radius, conductivity, frequency_hz).astype(np.complex128)
    q = np.square(radius) / np.einsum("ij,ij->i", rho, rho)
    if degree is None and q.size:
        _check_reach("rho", float(q.max()), tolerance, degree)
    if degree is None:
        distinct, where = np.unique(q, return_inverse=True)
        caps = np.array([_degree_cap(float(x), tolerance) for x in distinct], dtype=np.int64)
        max_degrees = caps[where.ravel()]
    else:
        max_degrees = np.full(q.shape, degree, dtype=np.int64)
    out = np.empty((rho.shape[0], 6))
    status = _rotating_wrenches(
        np.ascontiguousarray(-rho),  # the source relative to the sphere centre
        np.ascontiguousarray(u),
        np.ascontiguousarray(v),
        kernel_array(m),
        np.ascontiguousarray(kas),
        np.ascontiguousarray(fractions, dtype=float),
        np.ascontiguousarray(radius),
        max_degrees,
        tolerance,
        out,
    )
    if status < 0:
        _not_converged("rho")
    return out.reshape(leading + (6,))


def canonical_magnitudes_per_dipole_squared(
    distance,
    radius,
    conductivity,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
    *,
    tolerance: float = DEFAULT_TOLERANCE,
    inner_radius=0.0,
) -> np.ndarray:
    """The exact sphere's values of Eq. 1's five magnitudes for m = 1 A m^2, (..., 5).

    In ``sphere_dipole.COMPONENTS`` order: f_rho(0), tau_rho(0) (axis along rho), f_rho(90),
    f_phi(90), tau_theta(90) (axis perpendicular to rho), read off the exact wrench as Eqs. 2-16
    define them.  Eqs. 2-16 with these magnitudes are exact at theta = 0 and 90 degrees; in
    between the exact wrench has terms Eqs. 2-16 lack (analysis/notes/motion_nearfield.md).
    Preconditions (not checked): positive, finite inputs, distance > radius.  ``inner_radius``:
    a shell's cavity (as in ``sphere_wrench``).
    """
    distance = np.asarray(distance, dtype=float)
    along = np.zeros(distance.shape + (3,))
    along[..., 2] = distance
    e3 = np.array([0.0, 0.0, 1.0])
    e1 = np.array([1.0, 0.0, 0.0])
    w0, w90 = (
        sphere_wrench(
            along,
            axis,
            1.0,
            radius,
            conductivity,
            frequency_hz=frequency_hz,
            tolerance=tolerance,
            inner_radius=inner_radius,
        )
        for axis in (e3, e1)
    )
    # axis e1 _|_ rho_hat = e3: force f90 rho_hat + fphi (e1 x e3 = -e2), torque -ttheta e1
    return np.stack([w0[..., 2], w0[..., 5], w90[..., 2], -w90[..., 1], -w90[..., 3]], axis=-1)


_RADIUS = (LENGTH_RANGE[1], LENGTH_RANGE[0])  # check_magnitude's (high, low)


def _phasor_inputs(
    sphere_position, source_positions, radius, conductivity, frequency_hz, angular_velocity=None
):
    centre = check_vector_lengths("sphere_position", sphere_position, None, LENGTH_RANGE[1])
    centre = centre.reshape(3)
    sources = check_vector_lengths("source_positions", source_positions, None, LENGTH_RANGE[1])
    sources = sources.reshape(-1, 3)
    radius = float(check_magnitude("radius", as_positive_array("radius", radius), *_RADIUS))
    conductivity = as_positive_array("conductivity", conductivity)
    conductivity = float(check_magnitude("conductivity", conductivity, CONDUCTIVITY_RANGE[1]))
    if angular_velocity is None:
        frequency_hz = as_positive_array("frequency_hz", frequency_hz)
    else:  # a static field (0 Hz) acts on a spinning sphere
        frequency_hz = as_nonnegative_array("frequency_hz", frequency_hz)
    frequency_hz = float(check_magnitude("frequency_hz", frequency_hz, FREQUENCY_RANGE[1]))
    relative = sources - centre
    distance = np.sqrt(np.einsum("ij,ij->i", relative, relative))
    if np.any(distance <= radius):
        bad = int(np.flatnonzero(distance <= radius)[0])
        raise ValueError(
            f"source_positions[{bad}]: the source lies inside the sphere (distance "
            f"{distance[bad]:.4g} m <= radius {radius:.4g} m); the solution needs rho > r"
        )
    return relative, radius, conductivity, frequency_hz, distance


def phasor_wrench_matrices(
    sphere_position,
    source_positions,
    radius,
    conductivity,
    *,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
    tolerance: float = DEFAULT_TOLERANCE,
    degree: int | None = None,
    angular_velocity=None,
    inner_radius=0.0,
) -> np.ndarray:
    """The quadratic form of the wrench in the sources' dipole phasors: complex (6, 3n, 3n).

    Convention: with M (3n,) the stacked phasors [M_1; ...; M_n] of the n sources (source i's dipole
    m_i(t) = Re[M_i e^{j w t}], w = 2 pi frequency_hz; rotating about omega_hat = u x v with
    strength m: M_i = m (u - j v)), the time-averaged wrench on the sphere, about its centre, world
    frame, is

        w_k = Re(M^H H_k M) = M^H H_k M      (k = fx, fy, fz, tau_x, tau_y, tau_z),

    each H_k Hermitian, so the value is real.  Block (j, i) couples source i's field, reflected by
    the sphere, to source j; the diagonal blocks are each source on its own.

    Args:
        sphere_position: (3,) centre, m.
        source_positions: (n, 3) dipole positions, m (each outside the sphere).
        radius, conductivity: the sphere's r (m) and sigma (S/m).
        frequency_hz: the common drive frequency, Hz.
        tolerance, degree: as in ``sphere_wrench``.
        angular_velocity: (3,) the sphere's spin, rad/s, same frame (None: at rest).  Each
            azimuthal component about it answers at w + m Omega (module docstring).  With it,
            frequency_hz may be 0: then M are the static moments and w = M^H H M exactly.
        inner_radius: a shell's cavity radius, m (0: solid; as in ``sphere_wrench``).

    Raises:
        ValueError: naming the argument, for bad values or a source inside the sphere.
    """
    tolerance, degree = _check_tolerance(tolerance, degree)
    spin = _angular_velocity(angular_velocity)
    relative, radius, conductivity, frequency_hz, distance = _phasor_inputs(
        sphere_position, source_positions, radius, conductivity, frequency_hz, spin
    )
    fraction = float(inner_fractions(inner_radius, radius))
    n = relative.shape[0]
    cap = _check_reach(
        "source_positions",
        float((radius / distance.min()) ** 2),
        tolerance,
        degree,
        spinning=spin is not None,
    )
    if spin is not None:
        matrices = _spinning_matrices(
            relative, radius, conductivity, frequency_hz, spin, cap, fraction
        )
        return 0.5 * (matrices + np.conj(np.swapaxes(matrices, -1, -2)))
    chi = response_factors(cap + 1, radius, conductivity, frequency_hz, inner_radius=inner_radius)
    matrices = np.empty((6, 3 * n, 3 * n), dtype=np.complex128)
    if _all_blocks(np.ascontiguousarray(relative), radius, chi, cap, tolerance, matrices) < 0:
        _not_converged("source_positions")
    return 0.5 * (matrices + np.conj(np.swapaxes(matrices, -1, -2)))


def sphere_wrench_from_phasors(
    sphere_position,
    source_positions,
    dipole_phasors,
    radius,
    conductivity,
    *,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
    tolerance: float = DEFAULT_TOLERANCE,
    degree: int | None = None,
    angular_velocity=None,
    inner_radius=0.0,
) -> np.ndarray:
    """Exact time-averaged wrench (6,) [f, tau] on a sphere from several sources driven at once.

    ``dipole_phasors`` (n, 3) complex: m_i(t) = Re[M_i e^{j w t}] (see ``phasor_wrench_matrices``,
    whose quadratic form this evaluates: w_k = Re(M^H H_k M)).  The fields superpose; the wrench,
    quadratic in them, does not.  About the sphere centre, world frame, N and N m.
    ``angular_velocity``: the sphere's spin (rad/s; see ``phasor_wrench_matrices``);
    ``inner_radius``: a shell's cavity (m; 0: solid).
    """
    sources = as_vectors("source_positions", source_positions).reshape(-1, 3)
    phasors = _checked_phasors(dipole_phasors, sources.shape)
    matrices = phasor_wrench_matrices(
        sphere_position,
        sources,
        radius,
        conductivity,
        frequency_hz=frequency_hz,
        tolerance=tolerance,
        degree=degree,
        angular_velocity=angular_velocity,
        inner_radius=inner_radius,
    )
    stacked = phasors.reshape(-1)
    return np.einsum("i,kij,j->k", np.conj(stacked), matrices, stacked).real


def rotating_phasor(dipole_strength, omega_hat) -> np.ndarray:
    """M = m (u - j v) of a dipole of strength m rotating about omega_hat, (u, v, omega_hat) right-handed.

    The same u, v as ``physics_model.rotating_dipole_field`` (another choice is a phase shift, which
    no time average sees).
    """
    axis = as_unit_vectors("omega_hat", omega_hat)
    u, v = perpendicular_basis(axis)
    m = as_finite_array("dipole_strength", dipole_strength)[..., None]
    return m * (u - 1.0j * v)


@numba.njit(cache=True)
def _induced_fields(points, sources, phasors, radius, chi, max_degree, tolerance, out):
    d2 = np.empty((3, 3), dtype=np.complex128)
    d3 = np.empty((3, 3, 3), dtype=np.complex128)
    worst = 0
    scale = -MU0 / (4.0 * np.pi)
    for p in range(points.shape[0]):
        for a in range(3):
            out[p, a] = 0.0
        for i in range(sources.shape[0]):
            used = _kernel_derivatives(
                points[p], sources[i], radius, chi, max_degree, tolerance, d2, d3
            )
            if used < 0:
                worst = -1
            for a in range(3):
                for cc in range(3):
                    out[p, a] += scale * d2[a, cc] * phasors[i, cc]
    return worst


def induced_field(
    points,
    sphere_position,
    source_positions,
    dipole_phasors,
    radius,
    conductivity,
    *,
    frequency_hz=DEFAULT_FREQUENCY_HZ,
    tolerance: float = DEFAULT_TOLERANCE,
    degree: int | None = None,
    angular_velocity=None,
    inner_radius=0.0,
) -> np.ndarray:
    """Phasor B_ind (P, 3) of the sphere's eddy currents at field points outside it, T.

    B_ind(r) = -(mu0 / 4 pi) sum_i D2(r - c, x_i) M_i (module docstring); add the sources' own
    (point-dipole) field for the total.  Each point must lie outside the sphere.
    ``angular_velocity``: the sphere's spin (rad/s; see ``phasor_wrench_matrices``; at 0 Hz the
    field is the static one); ``inner_radius``: a shell's cavity (m; 0: solid).
    """
    tolerance, degree = _check_tolerance(tolerance, degree)
    spin = _angular_velocity(angular_velocity)
    relative, radius, conductivity, frequency_hz, distance = _phasor_inputs(
        sphere_position, source_positions, radius, conductivity, frequency_hz, spin
    )
    fraction = float(inner_fractions(inner_radius, radius))
    centre = np.asarray(sphere_position, dtype=float).reshape(3)
    field_points = as_vectors("points", points).reshape(-1, 3) - centre
    point_distance = np.sqrt(np.einsum("ij,ij->i", field_points, field_points))
    if np.any(point_distance < radius):
        raise ValueError("points: every field point must lie outside the sphere")
    phasors = _checked_phasors(dipole_phasors, relative.shape)
    q_max = float(radius**2 / (distance.min() * point_distance.min()))
    cap = _check_reach("points", q_max, tolerance, degree, spinning=spin is not None)
    if spin is not None:
        weights, rotations = spin_kernel_weights(
            cap, radius, conductivity, frequency_hz, spin, inner_fraction=fraction
        )
        d2 = np.empty((len(field_points), len(relative), 3, 3), dtype=np.complex128)
        _spinning_d2(
            np.ascontiguousarray(field_points),
            np.ascontiguousarray(relative),
            radius,
            weights,
            rotations,
            cap,
            d2,
        )
        return -MU0 / (4.0 * np.pi) * np.einsum("piac,ic->pa", d2, phasors)
    chi = response_factors(cap + 1, radius, conductivity, frequency_hz, inner_radius=inner_radius)
    out = np.empty(field_points.shape, dtype=np.complex128)
    if _induced_fields(field_points, relative, phasors, radius, chi, cap, tolerance, out) < 0:
        _not_converged("points")
    return out
