"""The estimator's sample buffer: the data of Eqs. 20-23 as pure functions on one array, so that a
Drake Context can hold it.

Sample alignment (``record_sample``): row j of the buffer holds the state at t_j and the command
that acted during [t_j, t_{j+1}); the pair (j, j+1) uses it.  The command's own time stamp decides
which row a command belongs to, see ``record_sample``.  ``BufferBatch`` prepares a buffer's batch
for the losses in one compiled pass (the estimator's step, every period).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from eddy_drake.common.layouts import is_valid
from eddy_drake.estimation.data import IdentificationData, ModelSpec
from eddy_drake.estimation.kernels import _prepare_rows
from eddy_drake.estimation.losses import (
    PreparedBatch,
    _batch_arrays,
    _filled_batch,
    _row_settings,
)

#: Columns of one buffer row.
ROW_POSITION = slice(0, 3)


ROW_VELOCITY = slice(3, 9)


ROW_SOURCE_POSITION = slice(9, 12)


ROW_OMEGA_HAT = slice(12, 15)


ROW_DIPOLE = 15


ROW_STATE_VALID = 16


ROW_COMMAND_VALID = 17


ROW_WIDTH = 18


# Integer starts of the slices above, for the compiled kernels.
ROW_POSITION_START, ROW_VELOCITY_START, ROW_COMMAND_START = 0, 3, 9


def empty_sample_buffer(capacity: int, *, source_count: int = 0) -> np.ndarray:
    """A buffer of ``capacity`` rows, all invalid; rows are chronological, the newest last.

    ``source_count`` > 0: rows with room for every source's phasor (superposed commands)."""
    if int(capacity) < 2:
        raise ValueError(f"capacity: a buffer needs >= 2 samples for one pair (got {capacity})")
    return np.zeros((int(capacity), ROW_WIDTH + 6 * int(source_count)))


_NO_PHASORS = np.zeros(0)


def record_sample(
    buffer,
    *,
    time: float,
    previous_time: float,
    position,
    velocity,
    command_source_position,
    command_omega_hat,
    command_dipole: float,
    command_valid: bool,
    command_time: float,
    tolerance: float,
    command_phasors=None,
    out=None,
) -> np.ndarray:
    """Appends the sample at ``time`` and files the command where it acted; returns the new buffer.

    ``command_phasors`` (n, 3) complex: a superposed command (every source's phasor); the buffer
    then has ``ROW_WIDTH + 6 n`` columns (``empty_sample_buffer(capacity, source_count=n)``), the
    phasors packed as ``layouts.pack_phasors`` after the ``ROW_WIDTH`` columns, and the one-source
    fields are ignored (pass zeros).

    Row j holds the state at t_j and the command held during [t_j, t_{j+1}).  A command stamped t_c
    (when its controller computed it) and read at t_k has acted since t_c, so:

    * t_c <= t_{k-1} + tol (a sample-and-hold controller updated at the same instants, as in
      Drake's simultaneous discrete updates): it acted during [t_{k-1}, t_k), the previous row's.
    * t_c >= t_k - tol (the command is already the one computed now): it acts from t_k, the new
      row's (the next call confirms it or, if a newer one arrives, leaves it standing).
    * in between: the command changed during [t_{k-1}, t_k), so the previous row's pair is mixed
      and marked invalid; the new row waits for the next call.

    The new row's command stays invalid until known.  A state with NaN or a command with NaN or
    ``command_valid`` False is marked invalid (its pairs are skipped).

    ``out``: an array of the buffer's shape (not the buffer itself) to write the new buffer into
    (returned); None allocates it.

    Preconditions (not checked, hot path): ``buffer`` from ``empty_sample_buffer``;
    ``previous_time`` the time of the newest row (NaN if the buffer is empty).
    """
    buffer = np.asarray(buffer, dtype=float)
    new = np.empty_like(buffer) if out is None else out
    extra = _NO_PHASORS
    if command_phasors is not None:
        m = np.asarray(command_phasors, dtype=complex).reshape(-1, 3)
        extra = np.concatenate((m.real, m.imag), axis=1).reshape(-1)
        if extra.size != buffer.shape[1] - ROW_WIDTH:
            raise ValueError(
                f"command_phasors: {m.shape[0]} sources for a buffer of "
                f"{(buffer.shape[1] - ROW_WIDTH) // 6}"
            )
    _record_into(
        buffer,
        new,
        float(time),
        float(previous_time),
        np.asarray(position, dtype=float),
        np.asarray(velocity, dtype=float),
        np.asarray(command_source_position, dtype=float),
        np.asarray(command_omega_hat, dtype=float),
        float(command_dipole),
        extra,
        bool(command_valid),
        float(command_time),
        float(tolerance),
    )
    return new


@numba.njit(cache=True)
def _record_into(
    buffer,
    new,
    time,
    previous_time,
    position,
    velocity,
    source,
    axis,
    dipole,
    extra,
    command_valid,
    command_time,
    tolerance,
):
    """``record_sample`` into ``new`` (the buffer's shape); extra = the packed phasors (empty for
    one-source commands)."""
    rows = buffer.shape[0]
    for r in range(rows - 1):
        new[r, :] = buffer[r + 1, :]
    row = new[rows - 1]
    row[:] = 0.0
    state_ok = True
    for a in range(3):
        state_ok = state_ok and math.isfinite(position[a])
    for a in range(6):
        state_ok = state_ok and math.isfinite(velocity[a])
    if state_ok:
        row[ROW_POSITION_START : ROW_POSITION_START + 3] = position
        row[ROW_VELOCITY_START : ROW_VELOCITY_START + 6] = velocity
    row[ROW_STATE_VALID] = 1.0 if state_ok else 0.0
    command = np.empty(7)  # the row's source (3), axis (3), m
    command[0:3], command[3:6], command[6] = source, axis, dipole
    command_ok = command_valid and math.isfinite(command_time) and dipole >= 0.0
    for value in command:
        command_ok = command_ok and math.isfinite(value)
    for value in extra:
        command_ok = command_ok and math.isfinite(value)
    has_previous = math.isfinite(previous_time)
    target = -1
    if has_previous and command_time <= previous_time + tolerance:
        target = rows - 2  # it acted during [t_{k-1}, t_k): the previous row's
    elif command_time >= time - tolerance:
        target = rows - 1  # it acts from t_k: the new row's
    elif has_previous:
        new[rows - 2, ROW_COMMAND_VALID] = 0.0  # it changed during [t_{k-1}, t_k): a mixed pair
    if target >= 0:
        for c in range(command.shape[0]):
            new[target, ROW_COMMAND_START + c] = command[c] if command_ok else 0.0
        for c in range(extra.shape[0]):
            new[target, ROW_WIDTH + c] = extra[c] if command_ok else 0.0
        new[target, ROW_COMMAND_VALID] = 1.0 if command_ok else 0.0


class BufferBatch:
    """``prepare_batch(data_from_buffer(buffer, dt), spec)`` for a buffer of one-source commands,
    in one compiled pass into arrays allocated once (the estimator's step, every period).

    The PreparedBatch that ``prepare`` returns views those arrays: the next call overwrites it.
    """

    def __init__(self, capacity: int, spec: ModelSpec):
        self._arrays = _batch_arrays(int(capacity) - 1)
        self._finite = np.ones(int(capacity), dtype=bool)
        self._settings = _row_settings(spec)

    def prepare(self, buffer: np.ndarray, dt: float) -> PreparedBatch:
        """``buffer``: (capacity, ROW_WIDTH) from ``record_sample``; ``dt`` > 0 (not checked)."""
        count = _prepare_buffer_rows(buffer, self._finite, dt, self._settings, self._arrays)
        return _filled_batch(self._arrays, count)


@numba.njit(cache=True)
def _prepare_buffer_rows(buffer, finite, dt, settings, arrays):
    """``_prepare_rows`` of a buffer's columns (one dispatch from Python instead of seven views)."""
    p, v, c = ROW_POSITION_START, ROW_VELOCITY_START, ROW_COMMAND_START
    return _prepare_rows(
        buffer[:, p : p + 3],
        buffer[:, v : v + 6],
        buffer[:, c : c + 3],
        buffer[:, c + 3 : c + 6],
        buffer[:, ROW_DIPOLE],
        buffer[:, ROW_STATE_VALID],
        buffer[:, ROW_COMMAND_VALID],
        finite,
        dt,
        settings,
        arrays,
    )


def data_from_buffer(buffer, dt: float, phasor_sources=None) -> IdentificationData:
    """The buffer's rows as IdentificationData (invalid rows included, masked); with
    ``phasor_sources`` (n, 3) the rows' phasor columns are the commands (superposition)."""
    buffer = np.asarray(buffer, dtype=float)
    phasors = None
    if phasor_sources is not None:
        packed = buffer[:, ROW_WIDTH:].reshape(len(buffer), -1, 6)
        phasors = packed[:, :, :3] + 1j * packed[:, :, 3:]
    return IdentificationData(
        buffer[:, ROW_POSITION],
        buffer[:, ROW_VELOCITY],
        buffer[:, ROW_SOURCE_POSITION],
        buffer[:, ROW_OMEGA_HAT],
        buffer[:, ROW_DIPOLE],
        is_valid(buffer[:, ROW_STATE_VALID]),
        dt,
        is_valid(buffer[:, ROW_COMMAND_VALID]),
        phasors,
        phasor_sources,
    )
