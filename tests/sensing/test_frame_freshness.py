"""Frame freshness (``eddy_drake.sensing.frame_freshness``) on hand-made frames: independent
sensor noise keeps frames apart by 2 sigma / sqrt(pi), copies and small edits are stale, the
floor is a strict bound on the mean absolute difference over the digest, and the memory forgets
after its window."""

import numpy as np
import pytest

from eddy_drake.sensing.frame_freshness import SAMPLES, FrameHistory, frame_digest, sample_indices


def _noisy(rng, level=128.0, sigma=2.0, shape=(480, 640)):
    return np.clip(np.rint(level + sigma * rng.standard_normal(shape)), 0, 255).astype(np.uint8)


def test_the_digest_is_a_fixed_scattered_sample_of_pixels():
    indices = sample_indices(480, 640)
    assert indices.size == SAMPLES == np.unique(indices).size
    assert indices.min() >= 0 and indices.max() < 480 * 640
    rows = indices // 640
    assert rows.min() < 48 and rows.max() > 432  # spread over the whole frame, not a corner
    np.testing.assert_array_equal(sample_indices(480, 640), indices)  # the same for every frame
    np.testing.assert_array_equal(sample_indices(16, 16), np.arange(256))  # small: every pixel
    frame = np.arange(16 * 16, dtype=np.uint8).reshape(16, 16)
    np.testing.assert_array_equal(frame_digest(frame), np.arange(256))


def test_independent_noise_separates_frames_by_two_sigma_over_root_pi():
    """Two frames of a still, flat scene with independent Gaussian noise (sigma = 2 grey levels):
    the digest's mean absolute difference is 2 sigma / sqrt(pi) = 2.26 (to within the sampling
    spread and the rounding to integers), far above the 0.25 floor: every frame is fresh."""
    rng = np.random.default_rng(0)
    frames = [_noisy(rng) for _ in range(30)]
    a, b = (frame_digest(f).astype(float) for f in frames[:2])
    assert np.mean(np.abs(a - b)) == pytest.approx(2 * 2.0 / np.sqrt(np.pi), rel=0.1)
    history = FrameHistory(0.25, 10.0, 0.1)
    assert all(history.admit(frame, 0.1 * k) for k, frame in enumerate(frames))


def test_copies_and_edits_within_the_floor_are_stale_and_the_floor_is_strict():
    rng = np.random.default_rng(1)
    frame = _noisy(rng)
    history = FrameHistory(0.25, 10.0, 0.1)
    assert history.admit(frame, 0.0)
    assert not history.admit(frame.copy(), 0.1)
    sampled = sample_indices(*frame.shape)
    # The floor is 0.25 grey levels over 1024 samples: a total change of 256 is within it.
    edited = frame.copy()
    edited.reshape(-1)[sampled[:3]] -= np.array([100, 100, 56], np.uint8)  # levels near 128
    assert np.abs(edited.astype(int) - frame.astype(int)).sum() == 256
    beyond = edited.copy()
    beyond.reshape(-1)[sampled[3]] ^= 1  # one grey level more, on a sampled pixel
    untouched = FrameHistory(0.25, 10.0, 0.1)
    assert untouched.admit(frame, 0.0) and untouched.admit(beyond, 0.1)
    assert not history.admit(edited, 0.2)
    # Every frame offered is remembered: the next small step is within the floor of this one,
    # however far a drifting feed gets from the first frame.
    assert not history.admit(beyond, 0.3)
    # Pixels the digest does not sample do not count at all (the price of a cheap digest).
    unsampled = np.setdiff1d(np.arange(frame.size), sampled)[:5000]
    far = frame.copy()
    far.reshape(-1)[unsampled] ^= 0xFF
    assert not history.admit(far, 0.4)


def test_the_memory_holds_every_frame_of_the_window_and_then_forgets():
    rng = np.random.default_rng(2)
    old, other = _noisy(rng), _noisy(rng)
    history = FrameHistory(0.25, 10.0, 0.5)
    assert history.capacity == 21  # 10 s at one frame per 0.5 s, and the current one
    assert history.admit(old, 0.0)
    assert history.admit(other, 0.5)
    assert not history.admit(old, 9.9)  # still remembered, and remembered again at 9.9
    assert not history.admit(old, 19.5)  # from its replay at 9.9
    assert history.admit(other, 19.6)  # last seen at 0.5: forgotten
    assert history.count == 3  # 0.0 and 0.5 forgotten; 9.9, 19.5 and 19.6 remembered


def test_a_full_ring_forgets_its_oldest_frame_first():
    rng = np.random.default_rng(3)
    frames = [_noisy(rng) for _ in range(4)]
    history = FrameHistory(0.25, 1.0, 0.5)  # 3 rows
    for k, frame in enumerate(frames[:3]):
        assert history.admit(frame, 0.1 * k)
    assert history.admit(frames[3], 0.3)  # replaces frames[0], the oldest
    assert history.admit(frames[0], 0.4)
    assert not history.admit(frames[3], 0.5)


def test_bad_arguments_are_named():
    for name, arguments in [
        ("floor", (-1.0, 10.0, 0.1)),
        ("window_s", (0.25, 0.0, 0.1)),
        ("period_s", (0.25, 10.0, np.nan)),
    ]:
        with pytest.raises(ValueError, match=name):
            FrameHistory(*arguments)
    with pytest.raises(ValueError, match="grey"):
        frame_digest(np.zeros((4, 4, 3), np.uint8))
