"""Omnimagnet driver core: rotating dipole, coil currents, and every hardware limit (§5.1).

Each source is an Omnimagnet (Petruska & Abbott, 2014): three orthogonal nested coils around a
ferromagnetic core whose dipole is linear in the coil currents, m = alpha R i, with alpha = 7.00 m^2
and R = world_R_magnet (the coil axes are the magnet frame's axes).  The controller commands a
dipole strength m and a rotation axis omega_hat (psi, xi of Eq. 8) at the fixed frequency f
(15 Hz); this module turns that into

* the rotating dipole m(t) = m (u cos 2 pi f t + v sin 2 pi f t), right-handed about omega_hat
  (u x v = omega_hat), and
* the coil currents i(t) = R^T m(t) / alpha,

and caps m so that no instantaneous current over a full rotation breaks a limit of
``sources.OmnimagnetLimits``:

* each coil current: coil k carries a sinusoid of amplitude (m / alpha) sqrt(a_k^2 + b_k^2) with
  a = R^T u, b = R^T v, capped at 8 A;
* each amplifier's 80 V: a sinusoidal current of amplitude I at f needs a voltage amplitude
  I |R + j 2 pi f L| (coil resistance R, inductance L), so the coil amplitude is also capped at
  80 V / |R + j 2 pi f L| (the "low-pass filtering effect of induction" of §3.1 that couples the
  largest m to the frequency);
* the shared supply's 10 A: we model the supply current as the sum of |i_k| over the coils it feeds.
  Only one source is driven at a time (as in the paper), so the sum over all coils on the supply
  and the sum over the active magnet's three coils are the same number.  Its peak over a period
  has a closed form: sum_k |x_k| = max over sign vectors s of s . x, hence
  max_t sum_k |a_k cos + b_k sin| = (m / alpha) max_s sqrt((s . a)^2 + (s . b)^2) over the four
  sign vectors s in {+-1}^3 up to an overall sign.  It is exact (no sampling of the period), so
  the cap is not optimistic between samples;
* the paper's m_max = 40 A m^2.

The phase reference (u, v) is ``physics.phase_reference.rotation_plane_basis`` (its docstring:
why it is continuous everywhere but one oblique axis).

Invalid inputs (NaN, Inf, negative or zero m, zero or non-finite axis, bad source index) give a
zero dipole and zero currents, never a current over a limit.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from eddy_drake.common import layouts
from eddy_drake.physics.phase_reference import PHASE_POLE, PHASE_REFERENCE, rotation_plane_basis
from eddy_drake.physics.sources import OmnimagnetLimits, SourceLayout
from eddy_drake.physics.wrench_model import omega_hat_from_angles

# Sign vectors s in {+-1}^3 up to an overall sign (s and -s give the same |s . x|).
_SUPPLY_SIGNS = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, -1.0], [1.0, -1.0, 1.0], [-1.0, 1.0, 1.0]])
# A cap is scaled by this so that floating-point rounding cannot put a current a hair over a limit.
_SAFETY = 1.0 - 1e-9


def rotating_dipole(dipole_strength, omega_hat, frequency_hz, time):
    """m(t) = m (u cos 2 pi f t + v sin 2 pi f t), (..., 3) A m^2 (inputs assumed valid)."""
    u, v = rotation_plane_basis(omega_hat)
    phase = 2.0 * np.pi * np.asarray(frequency_hz, dtype=float) * np.asarray(time, dtype=float)
    strength = np.asarray(dipole_strength, dtype=float)[..., None]
    return strength * (u * np.cos(phase)[..., None] + v * np.sin(phase)[..., None])


def coil_currents(dipole, world_R_magnet, dipole_per_current: float) -> np.ndarray:
    """i = R^T m / alpha: the currents (..., 3) of the magnet's x, y, z coils, A."""
    dipole = np.asarray(dipole, dtype=float)
    rotation = np.asarray(world_R_magnet, dtype=float)
    return np.einsum("...ji,...j->...i", rotation, dipole) / dipole_per_current


def coil_impedance(limits: OmnimagnetLimits, frequency_hz) -> np.ndarray:
    """|R + j 2 pi f L| of a coil, ohm."""
    reactance = 2.0 * np.pi * np.asarray(frequency_hz, dtype=float) * limits.coil_inductance_h
    return np.hypot(limits.coil_resistance_ohm, reactance)


def coil_amplitude_limit(limits: OmnimagnetLimits, frequency_hz) -> np.ndarray:
    """Largest amplitude of a coil's sinusoidal current at f: min(8 A, 80 V / |Z(f)|), A."""
    return np.minimum(
        limits.max_coil_current, limits.max_voltage / coil_impedance(limits, frequency_hz)
    )


def _magnet_frame_basis(omega_hat, world_R_magnet):
    u, v = rotation_plane_basis(omega_hat)
    rotation = np.asarray(world_R_magnet, dtype=float)
    a = np.einsum("...ji,...j->...i", rotation, u)
    b = np.einsum("...ji,...j->...i", rotation, v)
    return a, b


def coil_current_amplitudes(dipole_strength, omega_hat, world_R_magnet, dipole_per_current):
    """Peak |i_k(t)| over a rotation for each coil, (..., 3) A: (m/alpha) sqrt(a_k^2 + b_k^2)."""
    a, b = _magnet_frame_basis(omega_hat, world_R_magnet)
    strength = np.asarray(dipole_strength, dtype=float)[..., None]
    return strength / dipole_per_current * np.hypot(a, b)


def supply_current_peak(dipole_strength, omega_hat, world_R_magnet, dipole_per_current):
    """Peak over a rotation of sum_k |i_k(t)| (the supply current model), (...,) A. Exact."""
    a, b = _magnet_frame_basis(omega_hat, world_R_magnet)
    projections_a = a @ _SUPPLY_SIGNS.T  # (..., 4)
    projections_b = b @ _SUPPLY_SIGNS.T
    peak = np.max(np.hypot(projections_a, projections_b), axis=-1)
    return np.asarray(dipole_strength, dtype=float) / dipole_per_current * peak


def max_dipole_strength(omega_hat, world_R_magnet, limits: OmnimagnetLimits, frequency_hz=None):
    """Largest m (..., ) whose rotation about omega_hat at f keeps every current within limits.

    The smallest of: m_max; per coil alpha min(8 A, 80 V / |Z|) / sqrt(a_k^2 + b_k^2); and
    alpha 10 A / max_s |(s . a, s . b)| for the supply (see the module docstring).
    """
    frequency_hz = limits.frequency_hz if frequency_hz is None else frequency_hz
    alpha = limits.dipole_per_current
    unit_coils = coil_current_amplitudes(1.0, omega_hat, world_R_magnet, alpha)
    unit_supply = supply_current_peak(1.0, omega_hat, world_R_magnet, alpha)
    amplitude_limit = coil_amplitude_limit(limits, frequency_hz)
    with np.errstate(divide="ignore"):
        coil_cap = np.min(amplitude_limit[..., None] / unit_coils, axis=-1)
        supply_cap = limits.max_supply_current / unit_supply
    # The safety factor guards the current limits against rounding; m_max is a plain bound.
    return np.minimum(np.minimum(coil_cap, supply_cap) * _SAFETY, limits.max_dipole)


def sanitize_axis(omega_hat) -> tuple[np.ndarray, bool]:
    """(unit axis, True) for a finite nonzero 3-vector, else (zeros, False)."""
    axis = np.asarray(omega_hat, dtype=float).reshape(3)
    if not np.all(np.isfinite(axis)):
        return np.zeros(3), False
    norm = float(np.linalg.norm(axis))
    if not norm > 1e-9:
        return np.zeros(3), False
    return axis / norm, True


def limited_dipole_strength(
    dipole_strength, omega_hat, world_R_magnet, limits: OmnimagnetLimits, frequency_hz=None
) -> float:
    """The requested m clipped to [0, cap]; 0 for NaN, Inf or a bad axis (never over a limit)."""
    strength = float(dipole_strength)
    if not np.isfinite(strength) or strength <= 0.0:
        return 0.0
    axis, ok = sanitize_axis(omega_hat)
    if not ok:
        return 0.0
    cap = float(max_dipole_strength(axis, world_R_magnet, limits, frequency_hz))
    return min(strength, cap)


@functools.lru_cache(maxsize=32)
def _coil_amplitude_limit_of(limits: OmnimagnetLimits, frequency_hz: float) -> float:
    """``coil_amplitude_limit`` of one (frozen) limits and frequency, computed once."""
    return float(coil_amplitude_limit(limits, frequency_hz))


def _unit_basis_and_cap(axis, rotation, limits: OmnimagnetLimits, frequency_hz):
    """Scalar fast path of ``rotation_plane_basis`` + ``max_dipole_strength`` for one unit axis:
    (u, v, cap) with the same formulas in plain floats (the driver runs this at every command,
    where numpy's per-call overhead on 3-vectors was most of its cost).  ``axis`` unit (3,)."""
    w0, w1, w2 = float(axis[0]), float(axis[1]), float(axis[2])
    a0, a1, a2 = (float(c) for c in PHASE_POLE)
    b0, b1, b2 = (float(c) for c in PHASE_REFERENCE)
    along = w0 * b0 + w1 * b1 + w2 * b2
    denominator = 1.0 + (w0 * a0 + w1 * a1 + w2 * a2)
    if denominator < 1e-6:  # Gram-Schmidt fallback next to the singular axis
        u0, u1, u2 = b0 - along * w0, b1 - along * w1, b2 - along * w2
    else:
        scale = along / denominator
        u0, u1, u2 = b0 - scale * (a0 + w0), b1 - scale * (a1 + w1), b2 - scale * (a2 + w2)
    dot = u0 * w0 + u1 * w1 + u2 * w2
    u0, u1, u2 = u0 - dot * w0, u1 - dot * w1, u2 - dot * w2
    norm = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    u0, u1, u2 = u0 / norm, u1 / norm, u2 / norm
    v0, v1, v2 = w1 * u2 - w2 * u1, w2 * u0 - w0 * u2, w0 * u1 - w1 * u0
    r = rotation
    # a = R^T u, b = R^T v: the basis in the magnet's frame.
    ma = [r[0][k] * u0 + r[1][k] * u1 + r[2][k] * u2 for k in range(3)]
    mb = [r[0][k] * v0 + r[1][k] * v1 + r[2][k] * v2 for k in range(3)]
    alpha = limits.dipole_per_current
    amplitude_limit = _coil_amplitude_limit_of(limits, float(frequency_hz))
    coil_cap = math.inf
    for k in range(3):
        unit = math.hypot(ma[k], mb[k]) / alpha
        if unit > 0.0:
            coil_cap = min(coil_cap, amplitude_limit / unit)
    peak = 0.0
    for s0, s1, s2 in _SUPPLY_SIGNS.tolist():
        peak = max(
            peak,
            math.hypot(s0 * ma[0] + s1 * ma[1] + s2 * ma[2], s0 * mb[0] + s1 * mb[1] + s2 * mb[2]),
        )
    supply_cap = limits.max_supply_current / (peak / alpha) if peak > 0.0 else math.inf
    cap = min(min(coil_cap, supply_cap) * _SAFETY, float(limits.max_dipole))
    return np.array([u0, u1, u2]), np.array([v0, v1, v2]), cap


def _enforce_instantaneous_limits(currents: np.ndarray, limits: OmnimagnetLimits) -> np.ndarray:
    """Last line of defence: scales a current vector down if any instantaneous limit is exceeded.

    With m from ``limited_dipole_strength`` this never triggers (the caps bound the peaks over a
    whole rotation); it guards the "never over a limit" promise against any future change.
    """
    if not np.all(np.isfinite(currents)):
        return np.zeros_like(currents)
    coil_peak = float(np.max(np.abs(currents))) if currents.size else 0.0
    supply = float(np.sum(np.abs(currents)))
    scale = 1.0
    if coil_peak > limits.max_coil_current:
        scale = min(scale, limits.max_coil_current / coil_peak)
    if supply > limits.max_supply_current:
        scale = min(scale, limits.max_supply_current / supply)
    return currents * (scale * _SAFETY if scale < 1.0 else 1.0)


def drive_outputs(
    command,
    time: float,
    layout: SourceLayout,
    limits: OmnimagnetLimits,
    watchdog_timeout_s: float,
    *,
    with_currents: bool = True,
):
    """The driver's two outputs for a ``command`` vector at ``time``.

    Args:
        command: 6-vector [source_index, dipole_strength, psi, xi, valid, time] (layouts.py).
        time: the present time, s.
        layout: the sources (their orientations world_R_magnet).
        limits: hardware limits (frequency, currents, voltage, m_max, alpha, coil R and L).
        watchdog_timeout_s: a command whose time stamp differs from ``time`` by more than this
            (older, or from the future) is ignored.
        with_currents: False leaves the coil currents zero (for a caller that uses only the
            dipoles: the driver's cache of the limited dipoles).

    Returns:
        (dipole_commands (5 n,): per source [m, omega_hat (3), frequency_hz], only the active source
        nonzero; coil_currents (3 n,): per source the instantaneous [i_x, i_y, i_z] in its frame).
    """
    count = layout.count
    dipole_commands = np.zeros((count, layouts.DIPOLE_COMMAND_WIDTH))
    currents = np.zeros((count, 3))
    command = np.asarray(command, dtype=float).reshape(layouts.COMMAND_SIZE)
    source = command[layouts.COMMAND_SOURCE]
    age = float(time) - command[layouts.COMMAND_TIME]
    active = (
        bool(np.all(np.isfinite(command)))
        and layouts.is_valid(command[layouts.COMMAND_VALID])
        and abs(age) <= watchdog_timeout_s
        and abs(source - round(source)) < 1e-6
        and 0 <= round(source) < count
    )
    if active:
        index = int(round(source))
        axis = omega_hat_from_angles(
            float(command[layouts.COMMAND_PSI]), float(command[layouts.COMMAND_XI])
        )
        rotation = layout.orientations[index]
        requested = float(command[layouts.COMMAND_DIPOLE])
        strength = 0.0
        if requested > 0.0:  # finite: checked above; the axis is unit by construction (Eq. 8)
            u, v, cap = _unit_basis_and_cap(axis, rotation.tolist(), limits, limits.frequency_hz)
            strength = min(requested, cap)
        if strength > 0.0:
            dipole_commands[index] = [strength, *axis, limits.frequency_hz]
        if strength > 0.0 and with_currents:
            # rotating_dipole's m (u cos 2 pi f t + v sin 2 pi f t) with the u, v above.
            phase = 2.0 * math.pi * float(limits.frequency_hz) * float(time)
            dipole = strength * (u * math.cos(phase) + v * math.sin(phase))
            currents[index] = _enforce_instantaneous_limits(
                coil_currents(dipole, rotation, limits.dipole_per_current), limits
            )
    return dipole_commands.reshape(-1), currents.reshape(-1)
