"""Frame freshness: a camera frame counts only if it is not a copy of one seen in the last seconds.

A real sensor's noise changes every frame.  Two frames of the same still scene differ pixel by
pixel by the difference of two independent noise draws: for Gaussian noise of standard deviation
sigma (grey levels) that difference has standard deviation sigma sqrt(2), so its mean absolute
value is

    E|n1 - n2| = 2 sigma / sqrt(pi)        (about 1.13 sigma)

while a replayed frame (a stuck driver resending its buffer, a ring of old frames re-sent under
new sequence numbers, a frozen frame with a bit toggled) differs from the frame it copies by
(almost) nothing.  So a frame is *fresh* only if its mean absolute difference to every frame
received in the last ``window_s`` seconds is above a noise floor (``floor``, grey levels; the
scenario's ``sensing.frame_change_floor``).

Digests with a tolerance, kept cheap:

* the digest of a frame is its grey levels at a fixed scattered sample of ``SAMPLES`` pixels (the
  same pixels for every frame of a size; all pixels of a smaller frame).  Not a block average: an
  average divides the noise by the block's side and would make two noisy frames of a still scene
  look alike, and the noise is what tells a new frame from a copy.  Over 1024 samples the mean
  absolute difference of two noisy frames has a relative spread of about 2 %, so the floor can
  sit well below 2 sigma / sqrt(pi) without a fresh frame ever falling under it;
* the digests of the frames of the window are kept in a ring (``FrameHistory``, held in
  the receiving system's Context); the nearest one is found with one ``cv2.batchDistance`` (L1,
  K = 1) over the ring;
* every frame offered is remembered, stale ones too: a replay loop shorter than the window never
  ages out of it (a loop of two frames stays stale for ever, not for 10 s), and a frozen frame
  changed a little more each time (one bit toggled per frame, cumulatively) stays within the floor
  of the frame before it, however far it drifts from the first.

What it cannot tell: a frame that differs from every recent one by more than the floor is fresh,
whatever made it (a sender that adds new noise to an old frame defeats any such check).  A camera
whose frames differ by less than the floor (noise-free, or saturated almost everywhere) looks
frozen: no detection, and the interlock keeps the field off.  That is the safe side.
"""

from __future__ import annotations

import copy

import cv2
import numpy as np

from eddy_drake.common.validation import as_nonnegative_array, as_positive_array

SAMPLES = 1024
"""Pixels per digest (all of a frame with fewer)."""

_SAMPLE_SEED = 0x5EED
_SAMPLE_INDICES: dict[tuple[int, int], np.ndarray] = {}


def sample_indices(height: int, width: int) -> np.ndarray:
    """Flat indices of the digest's pixels in a (height, width) frame: fixed, sorted, scattered."""
    key = (int(height), int(width))
    if key not in _SAMPLE_INDICES:
        pixels = key[0] * key[1]
        if pixels <= SAMPLES:
            indices = np.arange(pixels)
        else:
            generator = np.random.default_rng(_SAMPLE_SEED)
            indices = np.sort(generator.choice(pixels, size=SAMPLES, replace=False))
        _SAMPLE_INDICES[key] = indices
    return _SAMPLE_INDICES[key]


def frame_digest(grey: np.ndarray) -> np.ndarray:
    """The digest (k,) uint8 of a (height, width) uint8 grey frame: its pixels at
    ``sample_indices``."""
    frame = np.ascontiguousarray(grey, dtype=np.uint8)
    if frame.ndim != 2:
        raise ValueError(f"grey: expected a (height, width) frame (got shape {frame.shape})")
    return frame.reshape(-1)[sample_indices(*frame.shape)]


class FrameHistory:
    """The digests of the frames accepted in the last ``window_s`` seconds, and the rule.

    Held in a system's Context (abstract state, copied with it); ``admit`` is its only mutator.
    The ring holds every frame offered in the window (at most one per ``period_s``); when frames
    come faster, the oldest is forgotten first.

    Args:
        floor: the noise floor, grey levels (mean absolute difference over the digest): a frame
            within it of a recent frame is stale.  0 accepts any frame that differs at all.
        window_s: how long a digest is remembered after it was last seen, s.
        period_s: the shortest time between two frames the owner offers (its poll period); sizes
            the ring so that it holds the whole window.
    """

    def __init__(self, floor: float, window_s: float, period_s: float):
        self.floor = float(as_nonnegative_array("floor", floor))
        self.window_s = float(as_positive_array("window_s", window_s))
        period_s = float(as_positive_array("period_s", period_s))
        self.capacity = int(np.ceil(self.window_s / period_s)) + 1
        self._digests: np.ndarray | None = None  # (capacity, k), allocated on the first frame
        self._stamps = np.full(self.capacity, -np.inf)
        self.count = 0  # digests in use: rows [0, count)

    def __deepcopy__(self, memo):
        # The Context copies abstract state at every unrestricted update: copy the arrays once,
        # without deepcopy's per-object bookkeeping.
        other = copy.copy(self)
        other._digests = None if self._digests is None else self._digests.copy()
        other._stamps = self._stamps.copy()
        return other

    def admit(self, grey: np.ndarray, now: float) -> bool:
        """Remembers ``grey`` at time ``now``; True if it is fresh: its mean absolute difference
        to every frame remembered from the last ``window_s`` is above the floor."""
        digest = frame_digest(grey)
        if self._digests is None or self._digests.shape[1] != digest.size:
            self._digests = np.zeros((self.capacity, digest.size), dtype=np.uint8)
            self.count = 0
        self._forget_before(now - self.window_s)
        fresh = True
        if self.count:
            distance, _ = cv2.batchDistance(
                digest[None, :], self._digests[: self.count], cv2.CV_32S, normType=cv2.NORM_L1, K=1
            )
            fresh = float(distance[0, 0]) > self.floor * digest.size
        row = self.count if self.count < self.capacity else int(np.argmin(self._stamps))
        self._digests[row] = digest
        self._stamps[row] = now
        self.count = max(self.count, row + 1)
        return fresh

    def _forget_before(self, oldest: float) -> None:
        # Expired rows are replaced by the last row in use, so rows [0, count) stay contiguous
        # (one batchDistance over a view, no copy); descending order keeps the moved row live.
        for row in np.flatnonzero(self._stamps[: self.count] < oldest)[::-1]:
            last = self.count - 1
            self._digests[row] = self._digests[last]
            self._stamps[row] = self._stamps[last]
            self._stamps[last] = -np.inf
            self.count = last
