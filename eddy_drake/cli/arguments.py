"""The command line's argument checks, shared by the ``eddy-drake`` subcommands.

A bad argument or output path raises ``UserError`` naming it; ``main`` reports it as one line on
stderr and exits 2.
"""

from __future__ import annotations

import math
from pathlib import Path


class UserError(ValueError):
    """A bad command-line argument or file; the message names it."""


def _duration(value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and value > 0.0):
        raise UserError(f"--duration: must be a finite number of seconds > 0 (got {value})")
    return value


def _out_dir(out: str) -> Path:
    """``--out`` as a directory that exists (created) and is not a file."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise UserError(f"--out: {out!r} is a file, not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UserError(f"--out: cannot create {out!r} ({error.strerror})") from None
    return path


def _out_file(out: str) -> Path:
    path = Path(out)
    if path.is_dir():
        raise UserError(f"--out: {out!r} is a directory, expected FILE.png, FILE.svg or FILE.dot")
    if path.suffix not in (".png", ".svg", ".dot"):
        raise UserError(f"--out: {out!r} must end in .png, .svg or .dot")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UserError(f"--out: cannot create the folder of {out!r} ({error.strerror})") from None
    return path
