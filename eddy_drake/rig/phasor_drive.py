"""Omnimagnet driver core for phasor commands: every source at once, every limit exact (§6).

A phasor command gives each source i a complex dipole phasor M_i in C^3 at the common frequency
f: m_i(t) = Re[M_i e^{j 2 pi f t}] (any elliptical, linear or rotating dipole; the rotating dipole
of ``omnimagnet`` is M = m (u - j v), ``superposition.rotating_phasor``).  Per source, the coil
current phasors are I = R^T M / alpha (R = world_R_magnet, alpha = dipole per current) and coil c
carries Re(I_c e^{jwt}).  The limits of ``sources.OmnimagnetLimits``, as exact peaks over the
cycle (no sampling):

* coil peak: max_t |Re(I_c e^{jwt})| = |I_c| <= 8 A, and the amplifier's voltage
  |R_coil + j w L| |I_c| <= 80 V (together: |I_c| <= ``omnimagnet.coil_amplitude_limit``);
* supply: max_t sum_c |Re(I_c e^{jwt})| = max_t max_s s . Re(I e^{jwt}) = max_s |s . I| over the
  four sign vectors s in {+-1}^3 up to sign, <= 10 A.  We give each Omnimagnet its own supply
  (docs: "Control", superposition): the paper's rig drove one magnet at a time, so it never had to say;
* dipole cap: max_t |m(t)|^2 = (|M|^2 + |M^T M|) / 2 (the largest eigenvalue of the Gram matrix of
  Re M and Im M), <= m_max^2.  For M = m (u - j v) this is m^2: the paper's m_max.

Every limit is homogeneous of degree one in |M_i|, so each source has a largest scale factor
(``source_limit_scale``), and ``limit_phasors`` scales each source down to it, keeping the shape
(the direction of the dipole ellipse and the phases) exactly; the feasible set of a source is convex
and invariant under a common phase shift.

With the default hardware the dipole cap implies the other three limits (``dipole_cap_is_binding``):
a phasor of dipole peak m has coil peaks <= m / alpha (|I_c|^2 is a Rayleigh quotient of the Gram
matrix) and supply peak <= sqrt(3) m / alpha (|s| = sqrt 3), and 40 / 7 = 5.7 A is below the coil
limit min(8 A, 80 V / |Z|) while sqrt(3) 40 / 7 = 9.9 A is below 10 A.

Coil power: coil c of source i carries i_c(t) = Re(I_c e^{jwt}), so its Joule heat averaged over a
cycle is R_c <i_c^2> = R_c |I_c|^2 / 2, and the command's power P = sum_i sum_c R_c |I_ic|^2 / 2 is
the Hermitian quadratic form P = Re(M^H W M) with W block diagonal, W_i = R_i diag(R_c) R_i^T /
(2 alpha^2) (``coil_power``, ``power_matrix``).  With equal coil resistances R_coil, W_i =
R_coil I / (2 alpha^2) (rotations keep |M|), and a rotating dipole of strength m (|M|^2 = 2 m^2)
spends R_coil m^2 / alpha^2: at the cap, ``reference_power``, the scale of the superposition
policy's power term.

``drive_phasor_outputs`` is the driver: watchdog and zero-on-invalid as in ``omnimagnet.drive_outputs``
(a non-finite entry, an invalid flag, a stale or future time stamp: all sources zero), each source
scaled into its limits, then the instantaneous currents, with the same last line of defence.
"""

from __future__ import annotations

import numpy as np

from eddy_drake.common import layouts
from eddy_drake.physics.sources import OmnimagnetLimits, SourceLayout
from eddy_drake.rig.omnimagnet import coil_amplitude_limit

# Sign vectors s in {+-1}^3 up to an overall sign (s and -s give the same |s . I|).
SUPPLY_SIGNS = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, -1.0], [1.0, -1.0, 1.0], [-1.0, 1.0, 1.0]])
# A limit scale is multiplied by this so that rounding cannot put a current a hair over a limit.
SAFETY = 1.0 - 1e-9


def _per_source(phasors) -> np.ndarray:
    return np.asarray(phasors, dtype=complex).reshape(-1, 3)


def coil_current_phasors(phasors, orientations, dipole_per_current) -> np.ndarray:
    """I = R^T M / alpha per source, (n, 3) complex A (coil axes = the magnet frame's axes)."""
    m = _per_source(phasors)
    rotations = np.asarray(orientations, dtype=float).reshape(-1, 3, 3)
    return np.einsum("nji,nj->ni", rotations, m) / dipole_per_current


def _checked_resistances(coil_resistances) -> np.ndarray:
    values = np.asarray(coil_resistances, dtype=float)
    if not np.all(np.isfinite(values)) or np.any(values < 0.0):
        raise ValueError(f"coil_resistances: expected finite values >= 0, got {values!r}")
    return values


def _coil_resistances(limits: OmnimagnetLimits, coil_resistances, count: int) -> np.ndarray:
    """Per source and coil R_c, (n, 3) ohm: ``limits.coil_resistance_ohm`` unless given (3,) or
    (n, 3)."""
    if coil_resistances is None:
        return np.full((count, 3), limits.coil_resistance_ohm)
    values = _checked_resistances(coil_resistances)
    if values.shape not in ((3,), (count, 3)):
        raise ValueError(
            f"coil_resistances: expected shape (3,) or ({count}, 3), got {values.shape}"
        )
    return np.broadcast_to(values, (count, 3)).copy()


def coil_power(
    phasors, orientations, limits: OmnimagnetLimits, *, coil_resistances=None
) -> np.ndarray:
    """Cycle-averaged Joule heat of each source's coils, sum_c R_c |I_c|^2 / 2, (n,) W.

    Args:
        phasors: (n, 3) complex dipole phasors, A m^2 (world frame).
        orientations: (n, 3, 3) world_R_magnet.
        limits: alpha and the default coil resistance (``coil_resistance_ohm``).
        coil_resistances: optional R_c, (3,) for every source or (n, 3), ohm.
    """
    currents = coil_current_phasors(phasors, orientations, limits.dipole_per_current)
    resistances = _coil_resistances(limits, coil_resistances, len(currents))
    return 0.5 * np.sum(resistances * np.abs(currents) ** 2, axis=-1)


def power_matrix(orientations, limits: OmnimagnetLimits, *, coil_resistances=None) -> np.ndarray:
    """W (3n, 3n) real symmetric, block diagonal, with sum(coil_power) = Re(M^H W M), M stacked.

    W_i = R_i diag(R_c) R_i^T / (2 alpha^2) (module docstring).
    """
    rotations = np.asarray(orientations, dtype=float).reshape(-1, 3, 3)
    count = len(rotations)
    resistances = _coil_resistances(limits, coil_resistances, count)
    blocks = np.einsum("nac,nc,nbc->nab", rotations, resistances, rotations)
    blocks /= 2.0 * limits.dipole_per_current**2
    out = np.zeros((3 * count, 3 * count))
    for i in range(count):
        out[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = blocks[i]
    return out


def reference_power(limits: OmnimagnetLimits, *, coil_resistances=None) -> float:
    """P_ref = mean(R_c) m_cap^2 / alpha^2, W: one source's rotating dipole at the cap
    (``effective_dipole_cap``), its coils' mean resistance (exact for equal coils)."""
    resistance = (
        limits.coil_resistance_ohm
        if coil_resistances is None
        else float(np.mean(_checked_resistances(coil_resistances)))
    )
    cap = effective_dipole_cap(limits)
    return float(resistance * cap**2 / limits.dipole_per_current**2)


def coil_peaks(currents) -> np.ndarray:
    """max_t |Re(I_c e^{jwt})| = |I_c|, (n, 3) A."""
    return np.abs(currents)


def supply_peaks(currents) -> np.ndarray:
    """max_t sum_c |Re(I_c e^{jwt})| = max_s |s . I| per source, (n,) A (exact)."""
    return np.max(np.abs(np.asarray(currents) @ SUPPLY_SIGNS.T), axis=-1)


def dipole_peaks(phasors) -> np.ndarray:
    """max_t |Re(M_i e^{jwt})| = sqrt((|M_i|^2 + |M_i^T M_i|) / 2) per source, (n,) A m^2."""
    m = _per_source(phasors)
    norm_squared = np.sum(np.abs(m) ** 2, axis=-1)
    return np.sqrt(0.5 * (norm_squared + np.abs(np.sum(m * m, axis=-1))))


def source_limit_scale(phasors, orientations, limits: OmnimagnetLimits) -> np.ndarray:
    """Per source, the largest factor k with k M_i within every limit, (n,) (inf for M_i = 0).

    The smallest of min(8 A, 80 V / |Z|) / max_c |I_c|, 10 A / supply peak, m_max / dipole peak.
    """
    currents = coil_current_phasors(phasors, orientations, limits.dipole_per_current)
    amplitude = float(coil_amplitude_limit(limits, limits.frequency_hz))
    with np.errstate(divide="ignore"):
        coil = amplitude / np.max(coil_peaks(currents), axis=-1)
        supply = limits.max_supply_current / supply_peaks(currents)
        dipole = limits.max_dipole / dipole_peaks(phasors)
    return np.minimum(np.minimum(coil, supply), dipole)


def within_limits(phasors, orientations, limits: OmnimagnetLimits, *, tolerance=1e-9) -> bool:
    """True when every source's phasor keeps every limit over the whole cycle."""
    return bool(np.all(source_limit_scale(phasors, orientations, limits) >= 1.0 - tolerance))


def limit_phasors(phasors, orientations, limits: OmnimagnetLimits) -> np.ndarray:
    """Each source's phasor scaled down (shape kept) until it keeps every limit, (n, 3) complex.

    A source with a non-finite entry is zeroed (fail safe); a source within its limits is unchanged.
    """
    m = _per_source(phasors).copy()
    finite = np.all(np.isfinite(m.real) & np.isfinite(m.imag), axis=-1)
    m[~finite] = 0.0
    scale = source_limit_scale(m, orientations, limits)
    factor = np.where(scale < 1.0, scale * SAFETY, 1.0)
    return m * factor[:, None]


def dipole_cap_is_binding(limits: OmnimagnetLimits) -> bool:
    """True when the dipole cap implies the coil, voltage and supply limits for every phasor.

    A phasor of dipole peak m has coil peaks <= m / alpha (|I_c|^2 is a Rayleigh quotient of the
    Gram matrix, <= its largest eigenvalue) and supply peak <= sqrt(3) m / alpha (|s| = sqrt 3).
    """
    per_current = limits.max_dipole / limits.dipole_per_current
    amplitude = float(coil_amplitude_limit(limits, limits.frequency_hz))
    return per_current <= amplitude and np.sqrt(3.0) * per_current <= limits.max_supply_current


def effective_dipole_cap(limits: OmnimagnetLimits) -> float:
    """A dipole-peak cap that implies every limit: m_max when ``dipole_cap_is_binding``, else the
    largest m with m / alpha within the coil limits and sqrt(3) m / alpha within the supply (a
    conservative inner bound of the feasible set)."""
    alpha = limits.dipole_per_current
    amplitude = float(coil_amplitude_limit(limits, limits.frequency_hz))
    return float(
        min(limits.max_dipole, alpha * amplitude, alpha * limits.max_supply_current / np.sqrt(3.0))
    )


def _enforce_instantaneous_limits(currents: np.ndarray, limits: OmnimagnetLimits) -> np.ndarray:
    """Last line of defence per source (n, 3): scales a source whose instantaneous coil current or
    supply sum is over a limit (never triggers after ``limit_phasors``; guards future changes)."""
    if not np.all(np.isfinite(currents)):
        return np.zeros_like(currents)
    with np.errstate(divide="ignore"):
        coil = limits.max_coil_current / np.max(np.abs(currents), axis=-1)
        supply = limits.max_supply_current / np.sum(np.abs(currents), axis=-1)
    scale = np.minimum(coil, supply)
    return currents * np.where(scale < 1.0, scale * SAFETY, 1.0)[:, None]


def limited_command_phasors(command, time, layout: SourceLayout, limits, watchdog_timeout_s):
    """The limited phasors (n, 3) of a ``phasor_command`` at ``time`` (zeros when not accepted)."""
    count = layout.count
    command = np.asarray(command, dtype=float).reshape(layouts.phasor_command_size(count))
    age = float(time) - command[layouts.phasor_command_time(count)]
    active = (
        bool(np.all(np.isfinite(command)))
        and layouts.is_valid(command[layouts.phasor_command_valid(count)])
        and abs(age) <= watchdog_timeout_s
    )
    if not active:
        return np.zeros((count, 3), dtype=complex)
    phasors = layouts.unpack_phasors(command[: layouts.PHASOR_WIDTH * count])
    return limit_phasors(phasors, layout.orientations, limits)


def drive_phasor_outputs(
    command,
    time: float,
    layout: SourceLayout,
    limits: OmnimagnetLimits,
    watchdog_timeout_s: float,
):
    """The phasor driver's two outputs for a ``phasor_command`` at ``time``.

    Args:
        command: (6 n + 2,) per source [Re M (3), Im M (3)], then [valid, time] (layouts.py).
        time: the present time, s.
        layout: the sources (their orientations world_R_magnet set the coil axes).
        limits: hardware limits.
        watchdog_timeout_s: a command whose time stamp differs from ``time`` by more than this is
            ignored (all zero).

    Returns:
        (dipole_phasors (6 n,): the limited phasors, packed as the command;
        coil_currents (3 n,): per source the instantaneous [i_x, i_y, i_z] in its frame).
    """
    phasors = limited_command_phasors(command, time, layout, limits, watchdog_timeout_s)
    phase = np.exp(1j * 2.0 * np.pi * limits.frequency_hz * float(time))
    currents = np.real(
        coil_current_phasors(phasors, layout.orientations, limits.dipole_per_current) * phase
    )
    currents = _enforce_instantaneous_limits(currents, limits)
    return layouts.pack_phasors(phasors), currents.reshape(-1)


def as_rotating_command(phasors, *, tolerance=1e-9):
    """(source index, m, omega_hat) when exactly one source is nonzero and its dipole rotates
    circularly (M^T M = 0), else None: how a one-source-at-a-time rig takes a phasor command."""
    m = _per_source(phasors)
    if not np.all(np.isfinite(m.real) & np.isfinite(m.imag)):
        return None
    norms = np.linalg.norm(m, axis=-1)
    active = np.flatnonzero(norms > 0.0)
    if len(active) != 1:
        return None
    index = int(active[0])
    phasor = m[index]
    if abs(np.sum(phasor * phasor)) > tolerance * norms[index] ** 2:
        return None
    # M = m (u - j v): Re M = m u, Im M = -m v, so u x v = Re M x (-Im M) / m^2.
    strength = norms[index] / np.sqrt(2.0)
    axis = np.cross(phasor.real, -phasor.imag)
    return index, float(strength), axis / np.linalg.norm(axis)
