"""Online pose smoothing and velocity estimation from noisy, irregular, dropped pose samples.

The paper (§5.1) fits "independent cubic splines (Dierckx, 1995) online to the measured 2D position
and orientation variables" to decrease the influence of marker noise and estimate the object
velocity that the controllers (Eqs. 17-18, 25) and the identification losses (Eqs. 20-23) need.
This module holds that estimator as pure functions on arrays; the ``PoseTracker`` system keeps the
sample window in its discrete state.

Window: a (capacity, 9) array whose rows are ``pose_measurement`` vectors (``eddy_drake.common.layouts``:
[time, valid, x, y, z, qw, qx, qy, qz]), oldest first, newest in the last row; empty rows have
valid = 0.  ``append_measurement`` adds only valid samples newer than the newest one, so dropped
frames never enter the window and timestamps may be irregular.

Coordinates fitted:

* planar mode: x, y and the yaw, unwrapped along the window (so a heading crossing +-pi is smooth);
  z = 0, the orientation is a rotation about z.
* 6-DOF mode: x, y, z and the orientation in a local chart: r_i = log(q_i q_N^-1), the world-frame
  rotation vectors relative to the newest sample q_N (valid while the rotation within the window
  stays below pi).  The fitted r(t) maps back as q = exp(r) q_N, and the world angular velocity is
  omega = J_l(r) dr/dt with J_l the left Jacobian of SO(3).

Methods (measured by analysis/benchmarks/bench_vision.py; numbers in analysis/notes/vision.md):

* ``"spline"`` (default): one FITPACK parametric smoothing spline (scipy ``splprep``, Dierckx's
  parcur) through all coordinates at once, cubic, knots shared, each coordinate divided by its
  noise standard deviation so that one smoothing factor fits all.  The smoothing factor is Dierckx's
  s = m + margin sqrt(2 m) for m = (samples x coordinates) unit-variance residuals: margin 0 is the
  expected residual s = n sigma^2; the default margin 1 is the upper end of the range Dierckx
  recommends, m +- sqrt(2 m).  With margin 0 the fit adds knots whenever the noise happens to exceed
  its mean (about half of the time), and a spline with a short last knot interval has a noisy
  endpoint slope: the endpoint velocity error was several times larger (analysis/notes/vision.md).  One
  FITPACK call for all coordinates is also what keeps an update cheap.
  Warm start (``estimate_state(..., knots=...)``, the ``PoseTracker``'s default): the fit continues
  from the previous fit's knots, as Dierckx's parcur does with iopt = 1 ("continue with the knots
  found at the last call"): the interior knots still inside the new window (at least one sample
  strictly between neighbours) are the start, parcur adds knots only if their least-squares fit
  leaves more than s, then finds the smoothing parameter p with f(p) = s as always.  The result is a
  smoothing spline of the same criterion (residual s, minimal k-th derivative jumps) on a knot set
  that drifts with the window instead of being searched from none at every fit; the knot search is
  most of a cold fit's cost.  Without a knot memory (``knots=None``) every fit is a cold start
  (iopt = 0), as before.
* ``"spline_per_coordinate"``: independent ``splrep`` per coordinate (the paper's "independent
  cubic splines"), same smoothing rule per coordinate; slower and noisier at the end (each
  coordinate's own chi-square decides its knots; analysis/notes/vision.md).
* ``"quadratic"``: degree-2 least squares over the window: the best for slow motion with a long
  window, biased for fast motion (the spline adapts its knots to the motion instead).
* ``"finite_difference"``: the two newest samples (the baseline).

Fewer samples than a method needs fall back gracefully: none -> no estimate (None); one -> that
pose and zero velocity; two or three (splines need four) -> a straight-line least-squares fit.

The estimate is evaluated at the newest sample's time (the end of the window) and extrapolated
linearly to the query time, by at most ``max_extrapolation`` seconds (beyond that the pose is held;
a smoothing fit extrapolated as a cubic diverges quickly).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy.interpolate import splprep, splrep

try:  # parcur itself (splprep's own call): splprep cannot continue from given knots (task=1)
    from scipy.interpolate import _fitpack as _scipy_fitpack
    from scipy.interpolate._fitpack_impl import dfitpack_int as _FITPACK_INT

    _NO_KNOTS = np.zeros(0)
    _NO_INTEGER_WORK = np.zeros(0, dtype=_FITPACK_INT)
except ImportError:  # another scipy: splprep, and every fit is a cold start
    _scipy_fitpack = None

from eddy_drake.common import layouts
from eddy_drake.common.layouts import FLAG_THRESHOLD
from eddy_drake.common.options import TrackerMethod, choices
from eddy_drake.common.validation import as_finite_array, as_positive_array

MODES = ("planar", "6dof")
METHODS = choices(TrackerMethod)
ROW_SIZE = layouts.MEASUREMENT_SIZE
_TWO_PI = 2.0 * math.pi
MIN_SAMPLE_SPACING = 1e-6  # s; a sample this close to the newest one is treated as a repeat


@dataclass(frozen=True)
class TrackerSettings:
    """Configuration of the pose tracker.

    Attributes:
        mode: "planar" (x, y, yaw; z = 0) or "6dof".
        method: one of ``METHODS``.
        window_duration: samples older than this (s) before the newest one are not fitted.
        capacity: rows of the window array (>= the samples in ``window_duration`` at the camera
            rate; older rows fall out first).
        position_noise_std: measurement noise of each position coordinate, m.
        angle_noise_std: measurement noise of each orientation coordinate (yaw or rotation-vector
            component), rad.
        smoothing_margin: FITPACK smoothing factor s = m + margin sqrt(2 m) (m unit-variance
            residuals); 0 gives s = n sigma^2.
        max_extrapolation: the longest extrapolation (s) from the newest sample to the query time.
        outlier_gate_m: a sample farther than this (m) from the median position of the 5 samples
            around it (itself included) is not fitted (``position_outliers``); None: all are.
        warm_start: the caller keeps a knot memory (``empty_knots``) and passes it to every
            ``estimate_state``, so each spline fit continues from the previous fit's knots
            (the module docstring); False: every fit is a cold start.
    """

    mode: str = "planar"
    method: TrackerMethod = "spline"
    window_duration: float = 3.0
    capacity: int = 128
    position_noise_std: float = 1e-3
    angle_noise_std: float = 0.01
    smoothing_margin: float = 1.0
    max_extrapolation: float = 0.2
    # 2 cm: 100x the camera pipeline's position noise, and more than any object here moves in the
    # half second the 5 samples span (the tank's tasks move at about 1 mm/s).
    outlier_gate_m: float | None = 0.02
    warm_start: bool = False

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"mode: must be one of {MODES} (got {self.mode!r})")
        if self.method not in METHODS:
            raise ValueError(f"method: must be one of {METHODS} (got {self.method!r})")
        as_positive_array("window_duration", self.window_duration)
        if int(self.capacity) < 2:
            raise ValueError(f"capacity: must be >= 2 rows (got {self.capacity})")
        object.__setattr__(self, "capacity", int(self.capacity))
        as_positive_array("position_noise_std", self.position_noise_std)
        as_positive_array("angle_noise_std", self.angle_noise_std)
        margin = float(as_finite_array("smoothing_margin", self.smoothing_margin))
        if margin < -1.0:
            raise ValueError(f"smoothing_margin: must be >= -1 (got {margin})")
        extrapolation = float(as_finite_array("max_extrapolation", self.max_extrapolation))
        if extrapolation < 0.0:
            raise ValueError(f"max_extrapolation: must be >= 0 (got {extrapolation})")
        if self.outlier_gate_m is not None:
            as_positive_array("outlier_gate_m", self.outlier_gate_m)


OUTLIER_NEIGHBOURHOOD = 5


def position_outliers(positions: np.ndarray, gate: float) -> np.ndarray:
    """Mask (n,) of samples farther than ``gate`` from the median of the 5 samples around them.

    The 5 (3 for a window of 3 or 4) consecutive samples containing sample i are centred on it
    where the window allows and shifted inwards at its ends, so the newest sample is judged by its
    4 predecessors and itself: one or two wild samples (a 1e6 m glitch, a mis-detected marker) never
    carry the median, and are dropped instead of turning the whole fit into NaN.
    """
    count = len(positions)
    if count < 3:
        return np.zeros(count, dtype=bool)
    width = min(OUTLIER_NEIGHBOURHOOD, count if count % 2 else count - 1)
    start = np.clip(np.arange(count) - width // 2, 0, count - width)
    neighbourhoods = positions[start[:, None] + np.arange(width)]
    median = np.median(neighbourhoods, axis=1)
    return np.linalg.norm(positions - median, axis=1) > gate


def empty_window(capacity: int) -> np.ndarray:
    """A window with no samples, shape (capacity, 9)."""
    return np.zeros((int(capacity), ROW_SIZE))


def empty_knots(capacity: int) -> np.ndarray:
    """A knot memory for ``estimate_state``'s warm start holding no knots (all NaN).

    Layout: the previous fit's interior knots in absolute time (s), ascending, NaN-padded; a
    window of ``capacity`` rows never needs more than ``capacity`` interior knots.
    """
    return np.full(int(capacity), np.nan)


def newest_time(window: np.ndarray) -> float:
    """Capture time of the newest valid sample, or -inf for an empty window.

    ``append_measurement`` only ever puts valid samples, in time order, into the last row, so the
    newest sample is the last row whenever the window holds any (O(1): this runs at every sample).
    """
    last = window[-1]
    if last[layouts.MEASUREMENT_VALID] <= layouts.FLAG_THRESHOLD:
        return -np.inf
    return float(last[layouts.MEASUREMENT_TIME])


@numba.njit(cache=True)
def _accepted_into(window, measurement, min_spacing, row) -> bool:
    """row (9,) <- the row ``append_measurement`` would add; False when it rejects the sample
    (invalid, not finite, not newer than the newest sample by ``min_spacing``, a zero quaternion).
    One compiled pass: this runs at every frame."""
    if not measurement[1] > FLAG_THRESHOLD:  # MEASUREMENT_VALID (NaN rejected too)
        return False
    for value in measurement:
        if not math.isfinite(value):
            return False
    last = window.shape[0] - 1
    newest = window[last, 0] if window[last, 1] > FLAG_THRESHOLD else -np.inf  # ``newest_time``
    if measurement[0] <= newest + min_spacing:
        return False
    norm = math.sqrt(
        measurement[5] * measurement[5]
        + measurement[6] * measurement[6]
        + measurement[7] * measurement[7]
        + measurement[8] * measurement[8]
    )
    if norm < 1e-6:
        return False
    for index in range(5):
        row[index] = measurement[index]
    row[1] = 1.0
    for index in range(5, 9):
        row[index] = measurement[index] / norm
    return True


@numba.njit(cache=True)
def _append_in_place(window, measurement, min_spacing) -> bool:
    row = np.empty(9)
    if not _accepted_into(window, measurement, min_spacing, row):
        return False
    for index in range(window.shape[0] - 1):
        window[index] = window[index + 1]
    window[window.shape[0] - 1] = row
    return True


def accepted_row(window: np.ndarray, measurement) -> np.ndarray | None:
    """The row ``append_measurement`` would add (valid, finite, newer than the newest sample, its
    quaternion normalised), or None when it would reject the measurement."""
    measurement = np.ascontiguousarray(measurement, dtype=float).reshape(ROW_SIZE)
    row = np.empty(ROW_SIZE)
    if not _accepted_into(window, measurement, MIN_SAMPLE_SPACING, row):
        return None
    return row


def append_in_place(window: np.ndarray, measurement) -> bool:
    """``append_measurement`` into ``window`` itself (the oldest row dropped); True if added."""
    return _append_in_place(
        window, np.ascontiguousarray(measurement, dtype=float).reshape(ROW_SIZE), MIN_SAMPLE_SPACING
    )


def append_measurement(window: np.ndarray, measurement) -> tuple[np.ndarray, bool]:
    """Adds a pose measurement if it is valid, finite and newer than the newest sample.

    Args:
        window: (capacity, 9) window (not modified).
        measurement: a 9-vector in the ``pose_measurement`` layout.

    Returns:
        (window, added): a new array with the oldest row dropped and the sample (with a normalised
        quaternion) in the last row, or the same array and False when the sample was rejected.
    """
    row = accepted_row(window, measurement)
    if row is None:
        return window, False
    updated = np.empty_like(window)
    updated[:-1] = window[1:]
    updated[-1] = row
    return updated, True


def window_samples(window: np.ndarray, window_duration: float):
    """(times (n,), positions (n, 3), quaternions (n, 4)) of the valid samples in the window.

    Only samples within ``window_duration`` of the newest one are returned.  Precondition: the
    valid rows are in time order (``append_measurement`` keeps them so).
    """
    valid = layouts.is_valid(window[:, layouts.MEASUREMENT_VALID])
    if not valid.any():
        return np.empty(0), np.empty((0, 3)), np.empty((0, 4))
    times = window[:, layouts.MEASUREMENT_TIME]
    newest = times[valid][-1]
    rows = window[valid & (times >= newest - window_duration)]
    return (
        rows[:, layouts.MEASUREMENT_TIME],
        rows[:, layouts.MEASUREMENT_POSITION],
        rows[:, layouts.MEASUREMENT_QUATERNION],
    )


def _spline_endpoint(knots: np.ndarray, coefficients: np.ndarray, degree: int = 3):
    """Value and first derivative at the right end of a clamped B-spline (FITPACK's tck).

    With k + 1 coincident end knots the spline equals its last coefficient there and its slope is
    k (c[N-1] - c[N-2]) / (t[N-1+k] - t[N-1]) (de Boor); ``coefficients`` is (N, d).
    """
    count = coefficients.shape[0]
    value = coefficients[count - 1]
    span = knots[count - 1 + degree] - knots[count - 1]
    slope = degree * (coefficients[count - 1] - coefficients[count - 2]) / span
    return value, slope


def _line_endpoint(tau: np.ndarray, values: np.ndarray):
    """Least-squares straight line through (tau, values (n, d)), evaluated at tau = 0."""
    tau_mean = tau.mean()
    centred = tau - tau_mean
    slope = centred @ (values - values.mean(axis=0)) / max(float(centred @ centred), 1e-300)
    return values.mean(axis=0) - slope * tau_mean, slope


def _quadratic_endpoint(tau: np.ndarray, values: np.ndarray):
    """Degree-2 least squares through (tau, values (n, d)) at tau = 0: (value, slope).

    Normal equations on tau scaled to [-1, 0] (condition number ~1e2 for any spacing of >= 3
    distinct times, so they lose nothing against a QR solve and are faster here).
    """
    scale = max(float(-tau[0]), 1e-9)
    scaled = tau / scale
    basis = np.column_stack([np.ones_like(scaled), scaled, scaled * scaled])
    coefficients = np.linalg.solve(basis.T @ basis, basis.T @ values)
    return coefficients[0], coefficients[1] / scale


#: A start knot within this of a sample's parameter value is taken to sit on that sample (s).
_KNOT_ON_SAMPLE = 1e-9


@numba.njit(cache=True)
def _usable_knots(tau, candidates):
    """The candidates (ascending) that can start parcur on samples ``tau`` (ascending), and the
    number of samples strictly inside each knot interval (parcur's nrdata).

    Dierckx's knot placement puts every knot on a sample and counts samples per interval with
    that assumption, so a start knot must sit on one of these samples (a knot on a sample that has
    since left the window, or was gated out, is dropped), strictly inside (tau[0], tau[-1]), with
    at least one sample strictly between it and its kept neighbours and the ends (every B-spline
    then has data inside its support: Schoenberg-Whitney).
    """
    kept = np.empty(candidates.size)
    inside = np.empty(candidates.size + 1, dtype=np.int64)
    count = 0
    previous = 0  # index of the sample under the previous kept knot (tau[0]: the first)
    last = tau.size - 1
    for knot in candidates:
        index = np.searchsorted(tau, knot)
        if index > last:
            continue
        if index > 0 and abs(tau[index - 1] - knot) < abs(tau[index] - knot):
            index -= 1
        if abs(tau[index] - knot) > _KNOT_ON_SAMPLE or index - previous < 2 or last - index < 2:
            continue
        kept[count] = tau[index]
        inside[count] = index - previous - 1
        previous = index
        count += 1
    inside[count] = last - previous - 1
    return kept[:count], inside[: count + 1]


@numba.njit(cache=True)
def _cubic_residual(tau, values):
    """Sum of squared residuals of the least-squares cubic polynomial through (tau, values (n, d))
    (each column its own cubic): FITPACK's fp0, the p = 0 end of parcur's search.  Normal
    equations on tau scaled to [-1, 0] (well conditioned for a cubic), residuals summed directly."""
    count, dimension = values.shape
    scale = max(-tau[0], 1e-300)
    gram = np.zeros((4, 4))
    right = np.zeros((4, dimension))
    for i in range(count):
        x = tau[i] / scale
        powers = (1.0, x, x * x, x * x * x)
        for a in range(4):
            for b in range(4):
                gram[a, b] += powers[a] * powers[b]
            for j in range(dimension):
                right[a, j] += powers[a] * values[i, j]
    coefficients = np.linalg.solve(gram, right)
    total = 0.0
    for i in range(count):
        x = tau[i] / scale
        for j in range(dimension):
            fitted = coefficients[0, j] + x * (
                coefficients[1, j] + x * (coefficients[2, j] + x * coefficients[3, j])
            )
            residual = values[i, j] - fitted
            total += residual * residual
    return total


def _continued_spline(tau, normalised, smoothing, interior, inside):
    """Dierckx's parcur (cubic, parameter values ``tau``) continued from the interior knots
    ``interior`` with ``inside`` samples strictly inside each knot interval (iopt = 1):
    (knots, coefficients (N, d)), or None where it cannot continue (no usable knots, the
    polynomial already fits within s, or parcur reports a failure)."""
    if _scipy_fitpack is None or interior.size == 0:
        return None
    count, dimension = normalised.shape
    points = normalised.ravel()
    weights = np.ones(count)
    nest = count + 6
    # fp0 on these data: parcur's p = 0 end of its search for p (with iopt = 1 it would read it
    # from the previous call, which was on other data).
    fp0 = _cubic_residual(tau, normalised)
    if not fp0 > smoothing:
        return None
    size = interior.size + 8
    knots = np.empty(size)
    knots[:4] = tau[0]
    knots[4 : size - 4] = interior
    knots[size - 4 :] = tau[-1]
    # parcur's memory of the last call (iopt = 1): fpint(n) = fp0, fpint(n - 1) = the previous
    # residual (fp0: nothing better is known), nrdata(n) = knots added per step (start with one),
    # nrdata(1..intervals) = the samples strictly inside each knot interval (where it splits one).
    work = np.zeros(size)
    work[size - 1] = work[size - 2] = fp0
    integer_work = np.zeros(size, dtype=_FITPACK_INT)
    integer_work[: inside.size] = inside
    integer_work[size - 1] = 1
    knots, coefficients, out = _scipy_fitpack._parcur(
        points, weights, tau, tau[0], tau[-1], 3, 1, 1, smoothing, knots, nest,
        work, integer_work, 0,
    )  # fmt: skip
    if out["ier"] > 0:
        return None
    return knots, coefficients.reshape(dimension, knots.size - 4).T


def _smoothing_spline(tau, normalised, smoothing, start=None):
    """(knots, coefficients (N, d)) of the parametric smoothing spline (see the module docstring),
    continued from the interior knots ``start`` (tau coordinates) where possible, else cold.

    The cold fit is splprep's own parcur call without splprep's argument handling (the same
    numbers; tests/sensing/test_tracking.py).  Raises ValueError where parcur rejects the data."""
    if start is not None:
        fit = _continued_spline(tau, normalised, smoothing, *_usable_knots(tau, start))
        if fit is not None:
            return fit
    if _scipy_fitpack is not None:
        count, dimension = normalised.shape
        knots, coefficients, _ = _scipy_fitpack._parcur(
            normalised.ravel(), np.ones(count), tau, tau[0], tau[-1], 3, 0, 1, smoothing,
            _NO_KNOTS, count + 6, _NO_KNOTS, _NO_INTEGER_WORK, 0,
        )  # fmt: skip
        return knots, coefficients.reshape(dimension, knots.size - 4).T
    (knots, coefficient_list, _), _ = splprep(normalised.T, u=tau, k=3, s=smoothing)
    # FITPACK pads the coefficients to the knots' length; the first len(knots) - 4 are the spline's.
    return knots, np.array(coefficient_list).T[: len(knots) - 4]


def fit_endpoint(
    tau: np.ndarray,
    values: np.ndarray,
    noise_std: np.ndarray,
    method: TrackerMethod = "spline",
    smoothing_margin: float = 1.0,
    knots: np.ndarray | None = None,
):
    """Smoothed value and time derivative at tau = 0 of samples (tau (n,) <= 0, values (n, d)).

    Preconditions (hot path, not checked): tau strictly increasing with tau[-1] = 0, values finite,
    noise_std (d,) positive, method in ``METHODS``.  n = 1 gives (values[0], 0).

    ``knots`` (method "spline" only): a warm start's memory in tau coordinates, read and written:
    on entry the previous fit's interior knots (NaN-padded, ascending; all NaN: none), on return
    this fit's (NaN where the fit was not a spline).  None: a cold start, nothing kept.

    Returns:
        (value (d,), derivative (d,)).
    """
    count, dimension = values.shape
    start = None
    if knots is not None:
        start = knots[np.isfinite(knots)]
        knots[:] = np.nan
    if count == 1:
        return values[0].copy(), np.zeros(dimension)
    if method == "finite_difference":
        return values[-1].copy(), (values[-1] - values[-2]) / (tau[-1] - tau[-2])
    if method == "quadratic":
        if count == 2:
            return _line_endpoint(tau, values)
        return _quadratic_endpoint(tau, values)
    if count < 4:  # a cubic spline needs more samples than its degree
        return _line_endpoint(tau, values)
    normalised = values / noise_std
    try:
        if method == "spline":
            residuals = count * dimension
            smoothing = residuals + smoothing_margin * math.sqrt(2.0 * residuals)
            spline_knots, coefficients = _smoothing_spline(tau, normalised, smoothing, start)
            if knots is not None:
                interior = spline_knots[4:-4]
                knots[: interior.size] = interior
        else:  # "spline_per_coordinate": one FITPACK curfit per coordinate
            smoothing = count + smoothing_margin * math.sqrt(2.0 * count)
            fits = [splrep(tau, column, k=3, s=smoothing) for column in normalised.T]
            # With s > 0 the knots differ per coordinate: evaluate each fit on its own.
            ends = [
                _spline_endpoint(knots, coefficients[: len(knots) - 4, None])
                for knots, coefficients, _ in fits
            ]
            value = np.array([end[0][0] for end in ends])
            slope = np.array([end[1][0] for end in ends])
            return value * noise_std, slope * noise_std
    except (ValueError, TypeError):  # degenerate data FITPACK refuses: fall back to a line
        return _line_endpoint(tau, values)
    value, slope = _spline_endpoint(spline_knots, coefficients)
    return value * noise_std, slope * noise_std


def _cross_matrix(vector: np.ndarray) -> np.ndarray:
    x, y, z = vector
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def left_jacobian(rotation_vector) -> np.ndarray:
    """J_l(r) of SO(3): omega_world = J_l(r) dr/dt for R = exp([r]x) R0 with R0 constant.

    J_l = I + (1 - cos a)/a^2 [r]x + (a - sin a)/a^3 [r]x^2, a = |r|; series near a = 0.
    """
    r = np.asarray(rotation_vector, dtype=float)
    angle = math.sqrt(float(r @ r))
    skew = _cross_matrix(r)
    if angle < 1e-4:
        first, second = 0.5 - angle**2 / 24.0, 1.0 / 6.0 - angle**2 / 120.0
    else:
        first = (1.0 - math.cos(angle)) / angle**2
        second = (angle - math.sin(angle)) / angle**3
    return np.eye(3) + first * skew + second * (skew @ skew)


# The hot path below inlines a few quaternion formulas of eddy_drake.common.rotations for speed (its
# general, validated functions cost more per call than the whole update may; analysis/notes/vision.md).
# tests/sensing/test_tracking.py checks these against eddy_drake.common.rotations.


def _yaws(quaternions: np.ndarray) -> np.ndarray:
    """Heading of each quaternion (n, 4), as ``rotations.yaw_from_quaternion``."""
    w, x, y, z = quaternions.T
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _unwrap(angles: np.ndarray) -> np.ndarray:
    """Removes 2 pi jumps between consecutive angles (as ``numpy.unwrap``, faster for small n)."""
    steps = np.diff(angles)
    steps -= _TWO_PI * np.floor(steps * (1.0 / _TWO_PI) + 0.5)
    unwrapped = np.empty_like(angles)
    unwrapped[0] = angles[0]
    np.cumsum(steps, out=unwrapped[1:])
    unwrapped[1:] += angles[0]
    return unwrapped


def _relative_rotation_vectors(quaternions: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """log(q_i conj(reference)) for q_i in (n, 4): world-frame rotation vectors (n, 3)."""
    w, x, y, z = reference
    # q conj(reference) = M q with M the right-multiplication matrix of conj(reference); rows of
    # quaternions times M^T (written out here).
    right_by_conjugate = np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])
    relative = quaternions @ right_by_conjugate
    relative[relative[:, 0] < 0.0] *= -1.0  # the shorter of q and -q (w >= 0)
    scalar = relative[:, 0]
    vector = relative[:, 1:]
    sine = np.sqrt(np.einsum("ij,ij->i", vector, vector))
    angle = 2.0 * np.arctan2(sine, scalar)
    # angle / sine -> 2 as sine -> 0 (w -> 1); exact to rounding for any sine > 0.
    scale = np.divide(angle, sine, out=np.full_like(sine, 2.0), where=sine > 0.0)
    return vector * scale[:, None]


def _world_angular_velocity(rotation_vector, rate) -> tuple[float, float, float]:
    """J_l(r) dr/dt = rdot + c1 r x rdot + c2 r x (r x rdot) (``left_jacobian`` without matrices)."""
    rx, ry, rz = (float(value) for value in rotation_vector)
    dx, dy, dz = (float(value) for value in rate)
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-4:
        first, second = 0.5 - angle * angle / 24.0, 1.0 / 6.0 - angle * angle / 120.0
    else:
        first = (1.0 - math.cos(angle)) / (angle * angle)
        second = (angle - math.sin(angle)) / (angle * angle * angle)
    cx, cy, cz = ry * dz - rz * dy, rz * dx - rx * dz, rx * dy - ry * dx
    ccx, ccy, ccz = ry * cz - rz * cy, rz * cx - rx * cz, rx * cy - ry * cx
    return (
        dx + first * cx + second * ccx,
        dy + first * cy + second * ccy,
        dz + first * cz + second * ccz,
    )


def _exp_times(rotation_vector, quaternion) -> tuple[float, float, float, float]:
    """exp(rotation_vector) * quaternion, normalised, with w >= 0 (plain floats)."""
    vx, vy, vz = (float(value) for value in rotation_vector)
    angle = math.sqrt(vx * vx + vy * vy + vz * vz)
    half_sinc = 0.5 if angle < 1e-12 else math.sin(0.5 * angle) / angle
    a0 = math.cos(0.5 * angle)
    a1, a2, a3 = half_sinc * vx, half_sinc * vy, half_sinc * vz
    b0, b1, b2, b3 = (float(value) for value in quaternion)
    p0 = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3
    p1 = a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2
    p2 = a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1
    p3 = a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0
    scale = math.copysign(1.0 / math.sqrt(p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3), p0)
    return p0 * scale, p1 * scale, p2 * scale, p3 * scale


@numba.njit(cache=True)
def _gated_samples(window, window_duration, gate, planar):
    """``window_samples`` then ``position_outliers`` (gate <= 0: none) in one pass, for the hot
    path: (times (n,), positions (n, 3), quaternions (n, 4), unwrapped yaws (n,), planar only).

    The same arithmetic as the numpy functions (the median of 5 is the middle of the sorted 5;
    the norm sqrt of the sum of squares in index order); tests/sensing/test_tracking.py compares them.
    """
    rows = window.shape[0]
    newest = -np.inf
    for i in range(rows):
        if window[i, 1] > FLAG_THRESHOLD:
            newest = window[i, 0]
    selected = np.empty(rows, dtype=np.int64)
    count = 0
    if newest > -np.inf:
        for i in range(rows):
            if window[i, 1] > FLAG_THRESHOLD and window[i, 0] >= newest - window_duration:
                selected[count] = i
                count += 1
    keep = np.ones(count, dtype=np.bool_)
    if gate > 0.0 and count >= 3:
        width = min(5, count if count % 2 else count - 1)
        neighbourhood = np.empty(width)
        for i in range(count):
            start = min(max(i - width // 2, 0), count - width)
            squared = 0.0
            for a in range(3):
                for j in range(width):  # insertion sort: at most 5 values
                    value = window[selected[start + j], 2 + a]
                    slot = j
                    while slot > 0 and neighbourhood[slot - 1] > value:
                        neighbourhood[slot] = neighbourhood[slot - 1]
                        slot -= 1
                    neighbourhood[slot] = value
                delta = window[selected[i], 2 + a] - neighbourhood[width // 2]
                squared += delta * delta
            keep[i] = not math.sqrt(squared) > gate
    kept = 0
    for i in range(count):
        if keep[i]:
            kept += 1
    times = np.empty(kept)
    positions = np.empty((kept, 3))
    quaternions = np.empty((kept, 4))
    k = 0
    for i in range(count):
        if keep[i]:
            row = selected[i]
            times[k] = window[row, 0]
            for a in range(3):
                positions[k, a] = window[row, 2 + a]
            for a in range(4):
                quaternions[k, a] = window[row, 5 + a]
            k += 1
    yaws = np.empty(kept if planar else 0)
    if planar and kept > 0:
        previous = 0.0
        total = 0.0
        for k in range(kept):
            w, x, y, z = quaternions[k, 0], quaternions[k, 1], quaternions[k, 2], quaternions[k, 3]
            angle = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
            if k == 0:
                yaws[0] = angle
            else:  # as _unwrap: cumulative wrapped steps, added to the first angle
                step = angle - previous
                step -= _TWO_PI * np.floor(step * (1.0 / _TWO_PI) + 0.5)
                total += step
                yaws[k] = total + yaws[0]
            previous = angle
    return times, positions, quaternions, yaws


def estimate_state(
    window: np.ndarray,
    query_time: float,
    settings: TrackerSettings,
    knots: np.ndarray | None = None,
):
    """Pose and velocity of the tracked body at ``query_time`` from the samples in ``window``.

    ``knots``: the warm start's memory (``empty_knots``; absolute times), read and overwritten with
    this fit's knots; None: a cold start.

    Returns:
        (pose7 [x, y, z, qw, qx, qy, qz] with qw >= 0, velocity6 [v world, omega world]), or None
        when the window has no valid sample.
    """
    planar = settings.mode == "planar"
    gate = settings.outlier_gate_m
    times, positions, quaternions, yaw = _gated_samples(
        np.ascontiguousarray(window, dtype=float),
        float(settings.window_duration),
        -1.0 if gate is None else float(gate),
        planar,
    )
    if len(times) == 0:
        return None
    tau = times - times[-1]
    lead = min(max(float(query_time) - float(times[-1]), 0.0), settings.max_extrapolation)
    relative = None if knots is None else knots - times[-1]
    if planar:
        values = np.column_stack([positions[:, :2], yaw - yaw[-1]])
        noise = np.array([settings.position_noise_std] * 2 + [settings.angle_noise_std])
        value, slope = fit_endpoint(
            tau, values, noise, settings.method, settings.smoothing_margin, relative
        )
        if knots is not None:
            knots[:] = relative + times[-1]
        heading = float(yaw[-1] + value[2] + lead * slope[2])
        pose = np.array(
            [
                value[0] + lead * slope[0],
                value[1] + lead * slope[1],
                0.0,
                math.cos(0.5 * heading),
                0.0,
                0.0,
                math.sin(0.5 * heading),
            ]
        )
        if pose[3] < 0.0:
            pose[3:] = -pose[3:]
        velocity = np.array([slope[0], slope[1], 0.0, 0.0, 0.0, slope[2]])
        return pose, velocity
    newest_quaternion = quaternions[-1]
    chart = _relative_rotation_vectors(quaternions, newest_quaternion)
    values = np.column_stack([positions, chart])
    noise = np.array([settings.position_noise_std] * 3 + [settings.angle_noise_std] * 3)
    value, slope = fit_endpoint(
        tau, values, noise, settings.method, settings.smoothing_margin, relative
    )
    if knots is not None:
        knots[:] = relative + times[-1]
    omega = _world_angular_velocity(value[3:], slope[3:])
    quaternion = _exp_times(value[3:], newest_quaternion)
    if lead > 0.0:
        quaternion = _exp_times((lead * omega[0], lead * omega[1], lead * omega[2]), quaternion)
    position = value[:3] + lead * slope[:3]
    pose = np.array([position[0], position[1], position[2], *quaternion])
    velocity = np.array([slope[0], slope[1], slope[2], *omega])
    return pose, velocity


def state_vector(pose7: np.ndarray, velocity6: np.ndarray) -> np.ndarray:
    """The 13-vector ``state`` layout [pose7, velocity6]."""
    state = np.empty(layouts.STATE_SIZE)
    state[layouts.POSE] = pose7
    state[layouts.VELOCITY] = velocity6
    return state
