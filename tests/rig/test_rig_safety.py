"""Reliability, the rig path fails safe: bad frames and commands are dropped and counted (never raised
out of the Simulator), time stamps are checked against the receiver's clock, a frozen, near-frozen or
replayed feed counts as no detection while real noisy frames stay fresh, oversized images are
refused before they are decompressed, the emulator clamps and has its own watchdog, and every way the hardware process
ends publishes zero commands (including a real subprocess killed with SIGTERM).

Only ``memq://`` (in-process) LCM is used: nothing leaves the process.
"""

import functools
import json
import os
import signal
import subprocess
import sys
import time
import tracemalloc
import zlib

import numpy as np
import pytest
from drake import lcmt_drake_signal, lcmt_image
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from eddy_drake.common import layouts
from eddy_drake.diagrams import hardware as hardware_module
from eddy_drake.diagrams.hardware_diagram import make_hardware
from eddy_drake.diagrams.hardware_run import publish_zero_commands, run_hardware
from eddy_drake.diagrams.rig_interface import (
    EDDY_CAMERA_IMAGE,
    EDDY_COIL_CURRENTS,
    EDDY_DIPOLE_COMMANDS,
    IN_PROCESS_LCM_URL,
    scenario_camera,
    scenario_marker,
)
from eddy_drake.rig import lcm_messages, omnimagnet
from eddy_drake.rig.lcm_url import check_lcm_url
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError
from eddy_drake.sensing import frame_freshness
from eddy_drake.sensing.vision import MarkerRenderer
from eddy_drake.systems.camera_interlock import CameraInterlock
from eddy_drake.systems.lcm_signal_to_vector import LcmSignalToVector

START_OFFSET = np.array([0.02, -0.015])  # off the reference: the controller asks for a field


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("square_copper_tank", scenario_text="sensing: {sensor: !ArucoCamera {}}")


def _memq():
    return DrakeLcm(IN_PROCESS_LCM_URL)


class _Rig:
    """A hardware diagram on memq:// fed frames by hand; records the dipole commands it sends."""

    def __init__(self, scenario, **options):
        self.scenario = scenario
        self.lcm = _memq()
        self.hardware = make_hardware(scenario, lcm=self.lcm, **options)
        self.received = []
        self.lcm.Subscribe(
            EDDY_DIPOLE_COMMANDS, lambda data: self.received.append(lcmt_drake_signal.decode(data))
        )
        self.simulator = Simulator(self.hardware.diagram)
        self.simulator.Initialize()
        self.period = 1.0 / scenario.sensing.rate_hz
        self.renderer = MarkerRenderer(
            scenario_camera(scenario), scenario_marker(scenario), noise_std=2.0
        )
        self.pose = scenario_build.initial_pose(scenario)
        self.pose[0:2] += START_OFFSET

    def image(self, k):
        return self.renderer.render(self.pose, np.random.default_rng(k))

    def frame(self, k, *, stamp=None, seq=None, image=None):
        image = self.image(k) if image is None else image
        stamp = k * self.period if stamp is None else stamp
        return lcm_messages.pack_grey_image(image, time_s=stamp, sequence=k if seq is None else seq)

    def send(self, message, advance_to):
        self.lcm.Publish(EDDY_CAMERA_IMAGE, message.encode())
        self.simulator.AdvanceTo(advance_to)

    def finish(self, end):
        self.simulator.AdvanceTo(end)
        self.lcm.HandleSubscriptions(0)
        return np.array(
            [[m.timestamp * 1e-6, np.max(np.reshape(m.val, (-1, 5))[:, 0])] for m in self.received]
        )

    def counts(self):
        context = self.hardware.camera.GetMyContextFromRoot(self.simulator.get_context())
        return self.hardware.camera.counts(context)

    def off_after(self, last_good_frame):
        """The latest time the interlock may still pass a field after the last good frame."""
        return last_good_frame + 2 * self.period + self.scenario.sources.watchdog_timeout_s


def _malformed_frames(good: lcmt_image) -> dict[str, lcmt_image]:
    def variant(**fields):
        message = lcmt_image.decode(good.encode())
        for name, value in fields.items():
            setattr(message, name, value)
        return message

    zlib_frame = lcmt_image.decode(good.encode())
    zlib_frame.compression_method = lcmt_image.COMPRESSION_METHOD_ZLIB
    zlib_frame.data = zlib.compress(bytes(good.data[:1000]))  # decodes, but far too short
    zlib_frame.size = len(zlib_frame.data)
    return {
        "wrong size": lcm_messages.pack_grey_image(np.zeros((10, 12), np.uint8), time_s=0.0),
        "empty bytes": variant(data=b"", size=0),
        "garbage bytes": variant(data=b"\x13" * 977, size=977),
        "bad zlib": variant(compression_method=lcmt_image.COMPRESSION_METHOD_ZLIB),
        "bad jpeg": variant(compression_method=lcmt_image.COMPRESSION_METHOD_JPEG),
        "unknown compression": variant(compression_method=77),
        "short zlib": zlib_frame,
        "negative width": variant(width=-640),
        "huge header": variant(width=1 << 20, height=1 << 20),
        "float pixels": variant(channel_type=lcmt_image.CHANNEL_TYPE_FLOAT32),
        "unknown pixel format": variant(pixel_format=99),
        "size beyond data": variant(size=len(good.data) + 100),
        "row stride of 1 GB": variant(
            compression_method=lcmt_image.COMPRESSION_METHOD_ZLIB, row_stride=1 << 30
        ),
        **_decompression_bombs(),
    }


def _zeros_zlib(chunk_size: int, count: int) -> bytes:
    """A valid zlib stream of chunk_size * count zero bytes, built without compressing them all:
    after a full flush the deflate output of each identical chunk is identical, and the adler-32
    of n zero bytes is (n mod 65521) << 16 | 1."""
    chunk = bytes(chunk_size)
    compressor = zlib.compressobj(9)
    first = compressor.compress(chunk) + compressor.flush(zlib.Z_FULL_FLUSH)
    middle = compressor.compress(chunk) + compressor.flush(zlib.Z_FULL_FLUSH)
    tail = compressor.flush(zlib.Z_FINISH)[:-4]
    checksum = ((chunk_size * count) % 65521) << 16 | 1
    return first + middle * (count - 1) + tail + checksum.to_bytes(4, "big")


def _png_chunk(kind: bytes, payload: bytes) -> bytes:
    crc = zlib.crc32(kind + payload)
    return len(payload).to_bytes(4, "big") + kind + payload + crc.to_bytes(4, "big")


@functools.cache
def _decompression_bombs() -> dict[str, lcmt_image]:
    """Frames whose lcmt_image header says 640 x 480 grey: a 0.5 MB zlib payload that inflates to
    512 MiB, a 20000 x 20000 PNG (its IDAT inflates to 400 MB), and a real 640 x 480 JPEG whose
    frame header was edited to 20000 x 20000; and the zlib payload under a header whose frame is
    512 MiB."""
    frame = np.zeros((480, 640), np.uint8)
    zlib_bomb = lcm_messages.pack_grey_image(frame, time_s=0.0, compression="zlib")
    zlib_bomb.data = _zeros_zlib(1 << 20, 512)
    zlib_bomb.size = len(zlib_bomb.data)
    side = 20000
    header = side.to_bytes(4, "big") * 2 + bytes([8, 0, 0, 0, 0])  # 8-bit grey
    png = (
        b"\x89PNG\r\n\x1a\n"
        + _png_chunk(b"IHDR", header)
        + _png_chunk(b"IDAT", _zeros_zlib(100 * (side + 1), side // 100))  # filter 0, rows of 0
        + _png_chunk(b"IEND", b"")
    )
    png_bomb = lcm_messages.pack_grey_image(frame, time_s=0.0, compression="png")
    png_bomb.data = png
    jpeg_bomb = lcm_messages.pack_grey_image(frame, time_s=0.0, compression="jpeg")
    jpeg = bytearray(jpeg_bomb.data)
    sof = jpeg.index(b"\xff\xc0")
    jpeg[sof + 5 : sof + 9] = side.to_bytes(2, "big") * 2
    jpeg_bomb.data = bytes(jpeg)
    big_header = lcmt_image.decode(zlib_bomb.encode())  # 512 MiB is one 16384 x 8192 BGRA frame
    big_header.width, big_header.height = 16384, 8192
    big_header.row_stride = 4 * big_header.width
    big_header.pixel_format = lcmt_image.PIXEL_FORMAT_BGRA
    bombs = {
        "zlib bomb": zlib_bomb,
        "zlib bomb behind a 16384 x 8192 header": big_header,
        "png bomb": png_bomb,
        "jpeg bomb": jpeg_bomb,
    }
    for message in bombs.values():
        message.size = len(message.data)
    assert len(zlib_bomb.data) < 600_000 and len(png) < 600_000
    return bombs


# --- frames --------------------------------------------------------------------------------------


def test_malformed_frames_are_dropped_and_counted_never_raised(scenario):
    """Seventeen kinds of malformed lcmt_image (decompression bombs included) between good frames: AdvanceTo never raises, each is
    counted as dropped, the good frames keep the field on, and once the good frames stop the rig is
    sent zeros within the interlock's timeout although malformed frames keep arriving."""
    rig = _Rig(scenario)
    k0 = round(1.0 / rig.period)
    bad = list(_malformed_frames(rig.frame(0)).values())
    k = k0
    for message in bad:  # alternate: good, bad, good, bad, ...
        rig.send(rig.frame(k), (k + 0.5) * rig.period)
        k += 1
        message.header.seq = k  # a new message, not the one already seen
        message.header.utime = lcm_messages.seconds_to_utime(k * rig.period)
        rig.send(message, (k + 0.5) * rig.period)
        k += 1
    last_good = (k - 2) * rig.period
    for message in bad:  # then only bad frames
        message.header.seq = k
        rig.send(message, (k + 0.5) * rig.period)
        k += 1
    strengths = rig.finish(k * rig.period + 2.0)
    counts = rig.counts()
    assert counts["dropped"] == 2 * len(bad)
    assert counts["received"] == len(bad)
    on = (strengths[:, 0] > 1.0 + 3 * rig.period + scenario.controller.period_s) & (
        strengths[:, 0] < last_good
    )
    assert on.sum() >= 2 and np.all(strengths[on, 1] > 0.0)
    off = strengths[:, 0] > rig.off_after(last_good)
    assert off.sum() >= 4 and np.all(strengths[off, 1] == 0.0)


@pytest.mark.parametrize(
    "bomb", ["zlib bomb", "zlib bomb behind a 16384 x 8192 header", "png bomb", "jpeg bomb"]
)
def test_decompression_bombs_are_refused_before_they_inflate(bomb, monkeypatch):
    """The sizes inside a payload are checked against the header (and the header against the
    camera) before decompression: zlib stops one byte past one frame, a PNG's IHDR and a JPEG's
    frame header are read before cv2.imdecode is called, so memory stays within a few frames."""
    message = lcmt_image.decode(_decompression_bombs()[bomb].encode())

    def no_decoding(*args, **kwargs):
        raise AssertionError("cv2.imdecode called on an image of the wrong size")

    monkeypatch.setattr(lcm_messages.cv2, "imdecode", no_decoding)
    tracemalloc.start()
    try:
        with pytest.raises(
            ValueError, match="(inflates past|the image inside is|camera model's frames)"
        ):
            lcm_messages.unpack_grey_image(message, expected_size=(640, 480))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4 * 640 * 480 + 2 * len(message.data)


def test_a_header_that_is_not_the_camera_size_is_refused_before_decoding():
    frame = np.zeros((480, 640), np.uint8)
    message = lcm_messages.pack_grey_image(frame, time_s=0.0, compression="zlib")
    np.testing.assert_array_equal(
        lcm_messages.unpack_grey_image(message, expected_size=(640, 480)), frame
    )
    message.data = b"not zlib at all"  # never looked at: the header is refused first
    message.size = len(message.data)
    with pytest.raises(ValueError, match="640x480, the camera model's frames are 320x240"):
        lcm_messages.unpack_grey_image(message, expected_size=(320, 240))
    jpeg = lcm_messages.pack_grey_image(frame, time_s=0.0, compression="jpeg")
    assert lcm_messages.encoded_image_size(bytes(jpeg.data), jpeg.compression_method) == (640, 480)
    png = lcm_messages.pack_grey_image(frame, time_s=0.0, compression="png")
    assert lcm_messages.encoded_image_size(bytes(png.data), png.compression_method) == (640, 480)
    with pytest.raises(ValueError, match="not a PNG"):
        lcm_messages.encoded_image_size(bytes(jpeg.data), png.compression_method)
    with pytest.raises(ValueError, match="not a JPEG"):
        lcm_messages.encoded_image_size(bytes(png.data), jpeg.compression_method)


def test_header_stamps_reject_future_and_far_past_frames(scenario):
    """Header time stamps: a frame stamped 30 s in the future (the bug guarded against: taken as the
    newest, every later frame rejected as older, and the field stayed on 31 s after the camera
    stopped) and one 100 s old are rejected; the real frames after them are used, and the field goes
    off within the timeout of the last real frame."""
    rig = _Rig(scenario, image_time_stamp="header")
    k0, k1 = round(1.0 / rig.period), round(3.0 / rig.period)
    for k in range(k0, k1):
        rig.simulator.AdvanceTo((k + 0.2) * rig.period)  # sent after its capture, polled at k + 1
        if k == k0 + 5:
            message = rig.frame(k, stamp=k * rig.period + 30.0)
        elif k == k0 + 10:
            message = rig.frame(k, stamp=k * rig.period - 100.0)
        else:
            message = rig.frame(k)
        rig.send(message, (k + 0.5) * rig.period)
    last_good = (k1 - 1) * rig.period
    strengths = rig.finish(last_good + 3.0)
    counts = rig.counts()
    assert counts["rejected"] == 2
    assert counts["received"] == k1 - k0 - 2
    late = (strengths[:, 0] > 2.0) & (strengths[:, 0] < last_good)
    assert np.all(strengths[late, 1] > 0.0)  # frames after the future one still count
    off = strengths[:, 0] > rig.off_after(last_good)
    assert off.sum() >= 4 and np.all(strengths[off, 1] == 0.0)


def _stuck_feeds(rig, k1):
    """Replays after good frames 0 .. k1 - 1: name -> function k -> the k-th replayed image."""
    old = [rig.image(k) for k in range(k1 - 10, k1)]
    flat_size = old[-1].size
    drifting = old[-1].copy()
    sampled = frame_freshness.sample_indices(*drifting.shape)

    def one_bit_toggled(k):
        image = old[-1].copy()
        image.reshape(-1)[(7919 * k) % flat_size] ^= np.uint8(1 << (k % 8))
        return image

    def drifting_by_a_bit(k):
        # The worst case for a tolerance: the top bit of a pixel the digest samples, each frame
        # one more, so the feed drifts far from the last good frame.
        drifting.reshape(-1)[sampled[(37 * k) % sampled.size]] ^= np.uint8(128)
        return drifting.copy()

    return {
        "frozen frame": lambda k: old[-1],
        "frozen frame, one bit toggled per frame": one_bit_toggled,
        "frozen frame drifting by a sampled top bit per frame": drifting_by_a_bit,
        "ring of 2 old frames": lambda k: old[-2 + k % 2],
        "ring of 10 old frames": lambda k: old[k % 10],
    }


@pytest.mark.parametrize(
    "feed",
    [
        "frozen frame",
        "frozen frame, one bit toggled per frame",
        "frozen frame drifting by a sampled top bit per frame",
        "ring of 2 old frames",
        "ring of 10 old frames",
    ],
)
def test_a_replayed_or_frozen_feed_counts_as_no_detection(scenario, feed):
    """Old pixels under new sequence numbers and times (a stuck driver, a replay attack): every
    replayed frame is counted as replayed and not passed on, and the field goes off within the
    timeout of the last new frame.  The ring of 10 plays for longer than the receiver's memory
    (sensing.frame_memory_s): a frame seen again is remembered again, so it never comes back."""
    rig = _Rig(scenario)
    k0, k1 = round(1.0 / rig.period), round(2.0 / rig.period)
    for k in range(k0, k1):
        rig.send(rig.frame(k), (k + 0.5) * rig.period)
    last_good = (k1 - 1) * rig.period
    replay = _stuck_feeds(rig, k1)[feed]
    seconds = 1.2 * scenario.sensing.frame_memory_s if feed == "ring of 10 old frames" else 3.0
    replayed = round(seconds / rig.period)
    for k in range(k1, k1 + replayed):
        rig.send(rig.frame(k, image=replay(k)), (k + 0.5) * rig.period)
    strengths = rig.finish((k1 + replayed) * rig.period)
    counts = rig.counts()
    assert counts["replayed"] == replayed and counts["received"] == k1 - k0
    assert np.any(strengths[(strengths[:, 0] > 1.5) & (strengths[:, 0] < last_good), 1] > 0.0)
    off = strengths[:, 0] > rig.off_after(last_good)
    assert off.sum() >= 4 and np.all(strengths[off, 1] == 0.0)


def test_real_frames_of_a_still_or_moving_marker_stay_fresh(scenario):
    """Frames with the emulator's sensor noise (2 grey levels): a still marker for longer than the
    receiver's memory, then a marker moving 0.2 mm per frame: every frame is received, none is
    taken for a replay, and the field stays on throughout."""
    rig = _Rig(scenario)
    k0 = round(1.0 / rig.period)
    still = round(1.2 * scenario.sensing.frame_memory_s / rig.period)
    moving = round(2.0 / rig.period)
    for k in range(k0, k0 + still + moving):
        if k >= k0 + still:
            rig.pose[0] += 2e-4
        rig.send(rig.frame(k), (k + 0.5) * rig.period)
    end = (k0 + still + moving) * rig.period
    strengths = rig.finish(end)
    counts = rig.counts()
    assert counts["received"] == still + moving and counts["replayed"] == 0
    on = (strengths[:, 0] > 1.0 + 3 * rig.period + scenario.controller.period_s) & (
        strengths[:, 0] < end - rig.period
    )
    assert on.sum() >= 20 and np.all(strengths[on, 1] > 0.0)


def test_the_interlock_ignores_future_stamps_and_zeroes_non_finite_commands():
    interlock = CameraInterlock(2, 0.5, period_s=0.1)
    context = interlock.CreateDefaultContext()
    measurement = np.zeros(layouts.MEASUREMENT_SIZE)
    measurement[layouts.MEASUREMENT_VALID] = 1.0
    measurement[layouts.MEASUREMENT_QUATERNION] = layouts.IDENTITY_QUATERNION
    measurement[layouts.MEASUREMENT_TIME] = 100.0  # far in the future of t = 1
    interlock.GetInputPort("measured_pose").FixValue(context, measurement)
    dipoles = np.tile([30.0, 0.0, 0.0, 1.0, 15.0], 2)
    interlock.GetInputPort("dipole_commands").FixValue(context, dipoles)
    interlock.GetInputPort("coil_currents").FixValue(context, np.ones(6))
    simulator = Simulator(interlock, context)
    simulator.AdvanceTo(1.0)
    port = interlock.GetOutputPort("dipole_commands")
    np.testing.assert_array_equal(port.Eval(context), 0.0)  # the future stamp was not recorded
    measurement[layouts.MEASUREMENT_TIME] = 1.0
    interlock.GetInputPort("measured_pose").FixValue(context, measurement)
    simulator.AdvanceTo(1.05)
    np.testing.assert_array_equal(port.Eval(context), dipoles)
    dipoles[3] = np.nan
    interlock.GetInputPort("dipole_commands").FixValue(context, dipoles)
    np.testing.assert_array_equal(port.Eval(context), 0.0)
    simulator.AdvanceTo(1.7)  # 0.65 s after the last valid measurement
    assert interlock.GetOutputPort("camera_fresh").Eval(context)[0] == 0.0


# --- the bus ------------------------------------------------------------------------------------


def test_the_rig_bus_takes_only_udpm_tcpq_and_memq(tmp_path, monkeypatch, capsys):
    """A file:// URL would make the bus an LCM log writer over the named file: refused with one
    line naming the field, at load and in the hardware entry point (also through LCM_DEFAULT_URL),
    and the file is left alone."""
    victim = tmp_path / "notes.txt"
    victim.write_text("the user's notes")
    url = f"file://{victim}?mode=w"
    bus = f"lcm_buses: {{default: {{lcm_url: '{url}'}}}}"
    with pytest.raises(ScenarioError, match="lcm_buses.default.lcm_url: lcm url 'file://"):
        load_scenario("square_copper_tank", scenario_text=bus)
    argv = ["square_copper_tank", "--duration", "1", "--scenario-text", bus]
    assert hardware_module.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "lcm_buses.default.lcm_url" in err, err
    monkeypatch.setenv("LCM_DEFAULT_URL", url)
    assert hardware_module.main(["square_copper_tank", "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "(LCM_DEFAULT_URL)" in err, err
    assert victim.read_text() == "the user's notes"
    for good in ["memq://", "udpm://239.255.76.67:7667?ttl=0", "tcpq://localhost:7700"]:
        assert check_lcm_url(good) == good
    for bad in ["mpudpm://239.255.76.67:7667", "tcpq://:7700", "udpm://10.0.0.1:7667", "file://x"]:
        with pytest.raises(ValueError, match="lcm url"):
            check_lcm_url(bad)


# --- the emulator's side -------------------------------------------------------------------------


def _command(values, time_s):
    message = lcmt_drake_signal()
    message.dim = len(values)
    message.val = [float(v) for v in values]
    message.coord = [f"c{k}" for k in range(len(values))]
    message.timestamp = lcm_messages.seconds_to_utime(time_s)
    return message


def test_the_emulator_clamps_drops_bad_commands_and_has_its_own_watchdog(scenario, start_emulator):
    lcm = _memq()
    emulator, simulator, context = start_emulator(scenario, lcm)
    receiver = emulator.dipole_command_receiver
    receiver_context = receiver.GetMyContextFromRoot(context)
    layout = scenario_build.source_layout(scenario)
    limits = scenario_build.omnimagnet_limits(scenario)
    axis = np.array([0.0, 0.6, 0.8])
    cap = omnimagnet.max_dipole_strength(axis, layout.orientations[1], limits)
    assert 0.0 < cap <= scenario.sources.max_dipole

    frame_period = 1.0 / scenario.sensing.rate_hz  # the receiver's poll, which counts

    def send(values):
        now = simulator.get_context().get_time()
        lcm.Publish(EDDY_DIPOLE_COMMANDS, _command(values, now).encode())
        simulator.AdvanceTo(now + 1.2 * frame_period)
        return receiver.GetOutputPort("signal").Eval(receiver_context).reshape(-1, 5)

    huge = np.zeros((4, 5))
    huge[1] = [1e6, *axis, limits.frequency_hz]
    applied = send(huge.ravel())
    np.testing.assert_allclose(applied[1], [cap, *axis, limits.frequency_hz])
    assert np.all(applied[[0, 2, 3]] == 0.0)
    # An ordinary command passes unchanged.
    ordinary = huge.copy()
    ordinary[1, 0] = 0.5 * cap
    np.testing.assert_allclose(send(ordinary.ravel()), ordinary)
    # Inf, NaN, wrong size and garbage: dropped, zero field at once.
    infinite = ordinary.copy()
    infinite[1, 0] = np.inf
    for bad in [infinite.ravel(), np.full(20, np.nan), np.ones(7), []]:
        np.testing.assert_array_equal(send(bad), 0.0)
    send(ordinary.ravel())
    lcm.Publish(EDDY_DIPOLE_COMMANDS, b"\x00garbage, not an lcmt_drake_signal")
    simulator.AdvanceTo(simulator.get_context().get_time() + 1.2 * frame_period)
    np.testing.assert_array_equal(receiver.GetOutputPort("signal").Eval(receiver_context), 0.0)
    counts = receiver.counts(receiver_context)
    assert counts == {"received": 2, "dropped": 4, "clipped": 1}  # [] is "no message"
    # The watchdog: a command, then silence from its sender.
    sent_at = simulator.get_context().get_time()
    np.testing.assert_allclose(send(ordinary.ravel()), ordinary)
    timeout = scenario.controller.period_s + scenario.sources.watchdog_timeout_s
    simulator.AdvanceTo(sent_at + 0.9 * timeout)
    np.testing.assert_allclose(
        receiver.GetOutputPort("signal").Eval(receiver_context), ordinary.ravel()
    )
    simulator.AdvanceTo(sent_at + timeout + frame_period + 1e-3)
    np.testing.assert_array_equal(receiver.GetOutputPort("signal").Eval(receiver_context), 0.0)


def test_lcm_signal_to_vector_without_a_watchdog_holds_and_names_nothing_wrong():
    receiver = LcmSignalToVector(3)
    context = receiver.CreateDefaultContext()
    receiver.GetInputPort("message").FixValue(context, _command([1.0, 2.0, 3.0], 0.0))
    np.testing.assert_array_equal(receiver.GetOutputPort("signal").Eval(context), [1, 2, 3])
    receiver.GetInputPort("message").FixValue(context, _command([1.0, np.inf, 3.0], 0.0))
    np.testing.assert_array_equal(receiver.GetOutputPort("signal").Eval(context), 0.0)


# --- every way the hardware process ends publishes zeros -----------------------------------------


def _last_strengths(messages):
    return [np.max(np.abs(m.val)) for m in messages[-2:]]


def test_a_normal_end_and_an_exception_both_publish_zeros(scenario, monkeypatch):
    lcm = _memq()
    hardware = make_hardware(scenario, lcm=lcm)
    seen = {EDDY_DIPOLE_COMMANDS: [], EDDY_COIL_CURRENTS: []}
    for channel, messages in seen.items():
        lcm.Subscribe(channel, lambda data, m=messages: m.append(lcmt_drake_signal.decode(data)))
    run = run_hardware(hardware, 1.0, realtime_rate=0.0, status_period_s=None)
    lcm.HandleSubscriptions(0)
    assert run.stopped_by_signal is None
    assert run.simulator.get_context().get_time() == pytest.approx(1.0)
    for messages in seen.values():
        assert messages[-1].timestamp == 1_000_000 and max(np.abs(messages[-1].val)) == 0.0
        messages.clear()

    # A failure inside AdvanceTo (here: the pose sensor's estimator raising).
    def broken(image):
        raise RuntimeError("injected failure in the frame pipeline")

    monkeypatch.setattr(hardware.pose_sensor.estimator, "estimate", broken)
    renderer = MarkerRenderer(scenario_camera(scenario), scenario_marker(scenario), noise_std=2.0)
    frame = renderer.render(scenario_build.initial_pose(scenario), np.random.default_rng(0))
    lcm.Publish(EDDY_CAMERA_IMAGE, lcm_messages.pack_grey_image(frame, time_s=0.0).encode())
    with pytest.raises(RuntimeError, match="injected failure"):
        run_hardware(hardware, 1.0, realtime_rate=0.0, status_period_s=None)
    lcm.HandleSubscriptions(0)
    for messages in seen.values():
        assert messages and max(np.abs(messages[-1].val)) == 0.0
    publish_zero_commands(hardware, 2.0)  # and the function itself
    lcm.HandleSubscriptions(0)
    assert seen[EDDY_DIPOLE_COMMANDS][-1].timestamp == 2_000_000


@pytest.mark.slow
def test_a_hardware_subprocess_killed_with_sigterm_publishes_zeros(tmp_path):
    """``python -m eddy_drake.diagrams.hardware --rig-emulator`` (the hardware diagram against the emulator on
    memq:// in that process) records every command message it publishes; once it sends a field,
    SIGTERM: it exits with 128 + 15, and its last dipole command and coil current are zero."""
    record = tmp_path / "commands.jsonl"
    command = [
        sys.executable,
        "-m",
        "eddy_drake.diagrams.hardware",
        "square_copper_tank",
        "--scenario-text",
        "sensing: {sensor: !ArucoCamera {}}",
        "--duration",
        "100000",
        "--rig-emulator",
        "--realtime-rate",
        "0",
        "--status-period",
        "50",
        "--record-commands",
        str(record),
    ]
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=dict(os.environ), text=True
    )
    try:
        deadline = time.monotonic() + 120.0
        field_on = False
        while time.monotonic() < deadline and process.poll() is None and not field_on:
            time.sleep(0.5)
            if record.exists():
                for line in record.read_text().splitlines():
                    entry = json.loads(line)
                    if entry["channel"] == EDDY_DIPOLE_COMMANDS and max(entry["val"]) > 0.0:
                        field_on = True
                        break
        assert field_on, process.stderr.read() if process.poll() is not None else "no field"
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 128 + signal.SIGTERM, stderr
    assert "published zero commands" in stderr
    entries = [json.loads(line) for line in record.read_text().splitlines()]
    last = {}
    for entry in entries:
        last[entry["channel"]] = entry
    assert set(last) == {EDDY_DIPOLE_COMMANDS, EDDY_COIL_CURRENTS}
    for entry in last.values():
        assert entry["val"] and max(np.abs(entry["val"])) == 0.0
    assert "frames" in stderr and "interlock" in stderr  # the status line
