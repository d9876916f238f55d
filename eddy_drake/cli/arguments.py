"""The command line's argument checks, shared by the ``eddy-drake`` subcommands.

A bad argument or output path raises ``UserError`` naming it; ``main`` reports it as one line on
stderr and exits 2.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from pathlib import Path

from eddy_drake.common.output_folder import OutputFolder, OutputPathError


class UserError(ValueError):
    """A bad command-line argument or file; the message names it."""


def _duration(value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and value > 0.0):
        raise UserError(f"--duration: must be a finite number of seconds > 0 (got {value})")
    return value


def _out_folder(
    out: str | os.PathLike,
    names: Iterable[str],
    *,
    inputs: Iterable[str | os.PathLike | None] = (),
    explicit: Iterable[str] = (),
    flag: str = "--out",
) -> OutputFolder:
    """``--out`` checked for the files ``names`` before the run (``OutputFolder``: a file, an
    unwritable folder, a directory or a user's file in an output's place, the run's own input in
    it are refused); the problem as a ``UserError``."""
    try:
        return OutputFolder(out, names, inputs=inputs, explicit=explicit, flag=flag)
    except OutputPathError as error:
        raise UserError(str(error)) from None


def _out_file(out: str) -> Path:
    path = Path(out)
    if path.is_dir():
        raise UserError(f"--out: {out!r} is a directory, expected FILE.png, FILE.svg or FILE.dot")
    if path.suffix not in (".png", ".svg", ".dot"):
        raise UserError(f"--out: {out!r} must end in .png, .svg or .dot")
    return path
