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
    norm = np.linalg.norm(array, axis=-1, keepdims=True)
    if np.any(norm <= 1e-12):
        raise ValueError(f"{name}: a direction must be a nonzero vector (got {array!r})")
    return array / norm


def check_in_range(name: str, value: float, low: float, high: float) -> float:
    """A scalar within [low, high], else ValueError naming ``name`` and the range."""
    value = float(as_finite_array(name, value))
    if not (low <= value <= high):
        raise ValueError(f"{name}: must be in [{low}, {high}] (got {value})")
    return value
