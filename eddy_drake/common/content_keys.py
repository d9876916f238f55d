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
import zipfile
import zlib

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


#: The fields a sealed ``.npz`` holds besides its arrays: the key it is stored under, its digest.
KEY_FIELD = "key"
DIGEST_FIELD = "digest"


def arrays_digest(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 (hex) of arrays as stored (each one's name, dtype, shape and bytes, in name order),
    without ``digest``: no float computed at load time enters it."""
    digest = hashlib.sha256()
    for name in sorted(arrays):
        if name == DIGEST_FIELD:
            continue
        array = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}\0{array.dtype.str}\0{array.shape}\0".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def seal_arrays(arrays: dict[str, np.ndarray], key: str) -> dict[str, np.ndarray]:
    """``arrays`` with the ``key`` they are stored under and their ``digest`` (``arrays_digest``)."""
    sealed = {name: value for name, value in arrays.items() if name != DIGEST_FIELD}
    sealed[KEY_FIELD] = np.array(str(key))
    sealed[DIGEST_FIELD] = np.array(arrays_digest(sealed))
    return sealed


def read_sealed_npz(path: str | os.PathLike, key: str) -> tuple[dict | None, str | None]:
    """The arrays of the sealed ``.npz`` at ``path`` (with its key and digest): ``(arrays, None)``
    when readable, its digest matching and its stored key ``key``; ``(None, reason)`` otherwise.
    Never raises for a file's content."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as error:
        return None, f"unreadable ({type(error).__name__}: truncated or not an .npz file)"
    if KEY_FIELD not in arrays or DIGEST_FIELD not in arrays:
        return None, "carries no key and digest"
    if str(arrays[DIGEST_FIELD]) != arrays_digest(arrays):
        return None, "its arrays do not match its digest (edited or corrupted)"
    if str(arrays[KEY_FIELD]) != str(key):
        return None, (
            f"holds the arrays of key {str(arrays[KEY_FIELD])[:40]!r}, not of {str(key)!r} "
            "(another file under this name)"
        )
    return arrays, None
