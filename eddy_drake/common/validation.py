"""Argument checks shared by the configuration-facing functions of the core.

Each check raises ``ValueError`` naming the offending argument, so a user who passes a bad radius is
told "radius", not "math domain error" three calls deeper. The vectorised hot paths do not call these;
they document their preconditions instead.
"""

from __future__ import annotations

import numpy as np


def as_finite_array(name: str, value, *, dtype=float) -> np.ndarray:
    """Returns ``value`` as an ndarray, raising ValueError (naming ``name``) on NaN or Inf."""
    try:
        array = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name}: expected a number or array of numbers, got {value!r}") from error
    # One reduction first (these checks run on per-step paths): a NaN or Inf entry makes the sum
    # non-finite; a sum that overflows from finite entries falls through to the entrywise check.
    if array.dtype.kind in "fc" and np.isfinite(array.sum()):
        return array
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: must be finite (got NaN or Inf in {array!r})")
    return array


def as_positive_array(name: str, value) -> np.ndarray:
    """Finite and strictly positive, else ValueError naming ``name``."""
    array = as_finite_array(name, value)
    if np.any(array <= 0.0):
        raise ValueError(f"{name}: must be > 0 (got {array!r})")
    return array


def as_nonnegative_array(name: str, value) -> np.ndarray:
    """Finite and >= 0, else ValueError naming ``name``."""
    array = as_finite_array(name, value)
    if np.any(array < 0.0):
        raise ValueError(f"{name}: must be >= 0 (got {array!r})")
    return array


def as_vectors(name: str, value, size: int = 3) -> np.ndarray:
    """Finite array whose last axis has ``size`` entries, else ValueError naming ``name``."""
    array = as_finite_array(name, value)
    if array.ndim == 0 or array.shape[-1] != size:
        raise ValueError(f"{name}: expected shape (..., {size}), got {array.shape}")
    return array


def as_unit_vectors(name: str, value) -> np.ndarray:
    """Normalised 3-vectors; a zero vector has no direction and is rejected."""
    array = as_vectors(name, value)
    # Scaled by the largest entry first: |v|^2 of a finite vector overflows from |v| ~ 1e154 on,
    # and v / inf = 0 would turn a huge axis into a zero one (then NaN downstream).
    scale = np.max(np.abs(array), axis=-1, keepdims=True)
    scaled = np.divide(array, scale, out=np.zeros_like(array), where=scale > 0.0)
    norm = np.linalg.norm(scaled, axis=-1, keepdims=True)
    if np.any(scale * norm <= 1e-12):
        raise ValueError(f"{name}: a direction must be a nonzero vector (got {array!r})")
    return scaled / norm


# Ranges of the validated core entry points: far beyond any object or rig here, and
# narrow enough that the products and powers in the models (m^2, rho^-7, r^3, ...) stay finite in
# float64.  A finite value outside them (dipole 1e154, |rho| 1e62) used to give silent NaN or Inf;
# now it is a ValueError naming the argument.  tests/common/test_core_properties.py checks the promise.
MAX_DIPOLE_STRENGTH = 1e6  # A m^2 (the Omnimagnet's m_max is 40)
LENGTH_RANGE = (1e-6, 1e3)  # m: radii, distances, |positions|
CONDUCTIVITY_RANGE = (None, 1e14)  # S/m (copper 5.8e7; fitted library objects reach 4e10)
FREQUENCY_RANGE = (None, 1e12)  # Hz
MAX_WRENCH = 1e6  # |entries| of a desired wrench (N, N m) or acceleration (m/s^2, rad/s^2)
MAX_WEIGHT = 1e24  # diagonal entries of a weight matrix Q


def check_magnitude(name: str, value, high: float, low: float | None = None) -> np.ndarray:
    """Finite, with every |entry| <= ``high`` (and >= ``low`` if given), else ValueError."""
    array = as_finite_array(name, value)
    magnitude = np.abs(array)
    if np.any(magnitude > high):
        raise ValueError(f"{name}: |value| must be <= {high:g} (got {np.max(magnitude):g})")
    if low is not None and np.any(magnitude < low):
        raise ValueError(f"{name}: |value| must be >= {low:g} (got {np.min(magnitude):g})")
    return array


def check_vector_lengths(name: str, value, low: float | None, high: float) -> np.ndarray:
    """(..., 3) vectors whose lengths lie in [low, high] (low None: no lower bound)."""
    array = as_vectors(name, value)
    check_magnitude(name, array, high)
    lengths = np.linalg.norm(array, axis=-1)
    if np.any(lengths > high) or (low is not None and np.any(lengths < low)):
        bounds = f"[{low:g}, {high:g}]" if low is not None else f"<= {high:g}"
        raise ValueError(f"{name}: vector lengths must be in {bounds} m (got {lengths!r})")
    return array
