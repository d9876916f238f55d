"""Machine-independent content keys: no key may depend on the last bits of a computed float.

No equation of the paper; this is plumbing for the caches.  A float computed by a library kernel
(a BLAS routine such as ``eigh`` behind a principal frame, numpy's vectorised transcendental
functions) can differ in its last bits from one machine to the next: OpenBLAS picks its kernel for
the processor it runs on (``OPENBLAS_CORETYPE`` overrides the choice).  A hash of such a float would
differ too, and a shipped or cached result would not be found.  So every content key (the FEM
responses' file names, the sweep's trial keys) is taken of its inputs with each float rounded to
``KEY_DIGITS`` significant digits.

A float that already has at most ``KEY_DIGITS`` significant digits (anything typed into a scenario,
a spec or a shape, and the sweep's rounded draws) is left exactly as it is, so the key of inputs
without computed floats is the key they had before rounding was introduced.  Rounding still has
boundaries: two floats a few units in the last place apart straddle one with a probability of about
1e-4 at 12 digits, which the tests check for every shipped input (each float nudged by a few ulps
keeps its key).
"""

from __future__ import annotations

import hashlib
import os
import re

import numpy as np

#: Significant digits a float keeps in a content key: far above any physical resolution (1e-14 m
#: on a centimetre part), far below the double's noise (about 16 digits).
KEY_DIGITS = 12

# A number with a fraction or an exponent, not part of a word or of a longer dotted token.
_FLOAT_TOKEN = re.compile(
    r"(?<![\w.])[-+]?(?:\d+\.\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?|\d+[eE][-+]?\d+)(?![\w.])"
)


def key_float(value: float, digits: int = KEY_DIGITS) -> float:
    """``value`` rounded to ``digits`` significant digits (non-finite values unchanged)."""
    value = float(value)
    if not np.isfinite(value):
        return value
    return float(f"{value:.{digits}g}")


def key_data(data, digits: int = KEY_DIGITS):
    """A copy of nested JSON-like data (dicts, lists, tuples, numpy scalars and arrays) with every
    float rounded by ``key_float``; integers, booleans and strings are kept."""
    if isinstance(data, dict):
        return {key: key_data(value, digits) for key, value in data.items()}
    if isinstance(data, (list, tuple)):
        return [key_data(value, digits) for value in data]
    if isinstance(data, np.ndarray):
        return key_data(data.tolist(), digits)
    if isinstance(data, np.generic):
        data = data.item()
    if isinstance(data, float):
        return key_float(data, digits)
    return data


def key_text(text: str, digits: int = KEY_DIGITS) -> str:
    """``text`` (YAML or JSON) with every float literal of more than ``digits`` significant digits
    replaced by its rounded value's shortest form; the other literals stay as written."""

    def rounded(match: re.Match) -> str:
        token = match.group(0)
        value = float(token)
        canonical = key_float(value, digits)
        return token if canonical == value else repr(canonical)

    return _FLOAT_TOKEN.sub(rounded, text)


def file_sha256(path: str | os.PathLike) -> str:
    """SHA-256 (hex) of a file's bytes as stored (the content digest of records and builds)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
