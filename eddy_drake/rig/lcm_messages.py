"""Packing the rig's signals into Drake's LCM message types, and back (no LeafSystems here).

The hardware diagram and the rig (or its emulator) talk over three LCM channels (see
``diagrams/rig_interface.py``):

* camera frames as ``drake.lcmt_image``: 8-bit grey (or BGR/RGB/BGRA/RGBA from a colour camera,
  converted to grey on arrival), raw, zlib, PNG or JPEG;
* the driver's per-source dipole commands (5 n, ``layouts.py``: m, omega_hat, frequency) and the coil
  currents (3 n) as ``drake.lcmt_drake_signal``: ``val`` the vector, ``coord`` a name per entry,
  ``timestamp`` the sender's time in microseconds;
* with superposition (§6), every source's dipole phasor (6 n: per source Re M_x, Re M_y, Re M_z,
  Im M_x, Im M_y, Im M_z, A m^2, world frame; m_i(t) = Re[M_i e^{jwt}] at the scenario's common
  frequency) as ``drake.lcmt_drake_signal`` too; ``sanitize_dipole_phasors`` scales each source
  of a received phasor command into the rig's limits.

Only the message layout lives here; the systems in ``systems/`` are thin adapters around it.

Everything that arrives from the bus is untrusted: ``unpack_grey_image`` and ``unpack_signal``
raise only ``ValueError`` (never a zlib or OpenCV error, never a decompression larger than one
frame of the header's size, which must be the camera's), so a receiver can drop and count a bad message with one ``except``;
``sanitize_dipole_commands`` clips a received dipole command to the rig's limits.
"""

from __future__ import annotations

import zlib

import cv2
import numpy as np
from drake import lcmt_drake_signal, lcmt_header, lcmt_image

from eddy_drake.common import layouts
from eddy_drake.common.layouts import DIPOLE_COMMAND_WIDTH
from eddy_drake.physics.sources import OmnimagnetLimits, SourceLayout
from eddy_drake.rig.omnimagnet import limited_dipole_strength, sanitize_axis

IMAGE_COMPRESSIONS = {
    "none": lcmt_image.COMPRESSION_METHOD_NOT_COMPRESSED,
    "zlib": lcmt_image.COMPRESSION_METHOD_ZLIB,
    "png": lcmt_image.COMPRESSION_METHOD_PNG,
    "jpeg": lcmt_image.COMPRESSION_METHOD_JPEG,
}

# Channels per pixel and the OpenCV conversion to grey of every pixel format a camera may send.
_TO_GREY = {
    lcmt_image.PIXEL_FORMAT_GRAY: (1, None),
    lcmt_image.PIXEL_FORMAT_BGR: (3, cv2.COLOR_BGR2GRAY),
    lcmt_image.PIXEL_FORMAT_RGB: (3, cv2.COLOR_RGB2GRAY),
    lcmt_image.PIXEL_FORMAT_BGRA: (4, cv2.COLOR_BGRA2GRAY),
    lcmt_image.PIXEL_FORMAT_RGBA: (4, cv2.COLOR_RGBA2GRAY),
}

DIPOLE_COMMAND_FIELDS = ("dipole_strength", "axis_x", "axis_y", "axis_z", "frequency_hz")
COIL_NAMES = ("coil_x", "coil_y", "coil_z")
PHASOR_FIELDS = ("re_x", "re_y", "re_z", "im_x", "im_y", "im_z")


def seconds_to_utime(seconds: float) -> int:
    """LCM's integer microseconds of a time in seconds (rounded, not truncated)."""
    return int(round(1e6 * float(seconds)))


def utime_to_seconds(utime: int) -> float:
    return 1e-6 * float(utime)


def pack_grey_image(
    image: np.ndarray,
    *,
    time_s: float,
    sequence: int = 0,
    frame_name: str = "camera",
    compression: str = "none",
    jpeg_quality: int = 95,
) -> lcmt_image:
    """An ``lcmt_image`` of a (height, width) uint8 grey frame captured at ``time_s``.

    Args:
        image: the frame, (height, width) uint8.
        time_s: capture time, s (stored as ``header.utime``).
        sequence: frame counter (``header.seq``).
        frame_name: the camera's frame name (``header.frame_name``).
        compression: "none" (raw, the fastest; what the in-process emulator uses), "zlib" or
            "png" (lossless; a noisy frame barely shrinks), or "jpeg" (lossy, smallest; the
            marker's PnP position is not measurably moved on the simulated frames).  Sizes and
            times: analysis/notes/implementation_measurements.md.
        jpeg_quality: 0-100, "jpeg" only.

    Raises:
        ValueError: if ``image`` is not 2-D uint8 or ``compression`` is unknown.
    """
    frame = np.asarray(image)
    if frame.ndim != 2 or frame.dtype != np.uint8:
        raise ValueError(
            f"image: expected a (height, width) uint8 grey frame (got {frame.dtype} {frame.shape})"
        )
    if compression not in IMAGE_COMPRESSIONS:
        raise ValueError(
            f"compression: must be one of {sorted(IMAGE_COMPRESSIONS)} (got {compression!r})"
        )
    frame = np.ascontiguousarray(frame)
    message = lcmt_image()
    message.header = lcmt_header()
    message.header.seq = int(sequence)
    message.header.utime = seconds_to_utime(time_s)
    message.header.frame_name = frame_name
    message.height, message.width = frame.shape
    message.row_stride = frame.shape[1]
    message.bigendian = False
    message.pixel_format = lcmt_image.PIXEL_FORMAT_GRAY
    message.channel_type = lcmt_image.CHANNEL_TYPE_UINT8
    message.compression_method = IMAGE_COMPRESSIONS[compression]
    if compression == "none":
        data = frame.tobytes()
    elif compression == "zlib":
        data = zlib.compress(frame.tobytes(), 1)  # level 1: ~4x faster than 6, nearly as small
    elif compression == "png":
        data = cv2.imencode(".png", frame, [cv2.IMWRITE_PNG_COMPRESSION, 1])[1].tobytes()
    else:
        data = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])[1]
        data = data.tobytes()
    message.data = data
    message.size = len(data)
    return message


MAX_IMAGE_PIXELS = 1 << 26  # 67 M pixels: far above any camera here, bounds what we decompress


def is_empty_image(message: lcmt_image) -> bool:
    """True for the default message an LCM subscriber holds before the first frame arrives."""
    return message.width == 0 and message.height == 0 and message.size == 0


def unpack_grey_image(
    message: lcmt_image, *, expected_size: tuple[int, int] | None = None
) -> np.ndarray | None:
    """The (height, width) uint8 grey frame of an ``lcmt_image``; None for an empty message.

    An empty message (``is_empty_image``) is what an LCM subscriber holds before the first frame
    arrives.  Colour frames are converted to grey (OpenCV's luma weights).

    Every size is checked before anything is decompressed, so memory and time stay bounded by one
    frame of the header's size: the header against ``expected_size`` (the camera model's (width,
    height); a receiver always passes it), the row stride (at most twice a packed row), a PNG's
    own IHDR and a JPEG's own SOF segment against the header (``encoded_image_size``) before
    ``cv2.imdecode`` sees them, and zlib inflates at most one frame plus one byte (more: the
    payload is not that frame).

    Raises:
        ValueError: (only) for a negative, huge or unexpected size, a channel type other than
            uint8, an unknown pixel format or compression, a payload that does not decode, or a
            data size that does not match the header.
    """
    if is_empty_image(message):
        return None
    if not (0 < message.width and 0 < message.height):
        raise ValueError(
            f"message.width/height: must be > 0 (got {message.width}x{message.height})"
        )
    if expected_size is not None and (message.width, message.height) != tuple(expected_size):
        raise ValueError(
            f"message.width/height: {message.width}x{message.height}, the camera model's frames "
            f"are {expected_size[0]}x{expected_size[1]}"
        )
    if message.width * message.height > MAX_IMAGE_PIXELS:
        raise ValueError(
            f"message.width/height: {message.width}x{message.height} is over {MAX_IMAGE_PIXELS} px"
        )
    if not 0 <= message.size <= len(message.data):
        raise ValueError(f"message.size: {message.size} for {len(message.data)} bytes of data")
    try:
        return _unpack_grey_image(message)
    except (zlib.error, cv2.error, OverflowError, MemoryError) as error:
        raise ValueError(
            f"message.data: does not decode ({type(error).__name__}: {error})"
        ) from None


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# JPEG start-of-frame markers (SOF0-SOF15 but DHT, JPG and DAC, which share the range).
_JPEG_FRAME_MARKERS = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}
_JPEG_STANDALONE_MARKERS = frozenset(range(0xD0, 0xD9)) | {0x01}  # RSTn, SOI, TEM: no length


def encoded_image_size(data: bytes, method: int) -> tuple[int, int]:
    """(width, height) that a PNG's IHDR or a JPEG's SOF segment declares, read without decoding.

    Raises:
        ValueError: if ``data`` is not a PNG (JPEG) of 8-bit samples, or its header is cut short.
    """
    if method == lcmt_image.COMPRESSION_METHOD_PNG:
        # Signature, then IHDR first (PNG requires it): length 13, "IHDR", width, height, depth.
        if len(data) < 33 or data[:8] != _PNG_SIGNATURE or data[8:16] != b"\x00\x00\x00\rIHDR":
            raise ValueError("message.data: not a PNG (no signature and IHDR)")
        width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
        if data[24] != 8:
            raise ValueError(f"message.data: a PNG of {data[24]}-bit samples (only 8)")
        return width, height
    if data[:2] != b"\xff\xd8":
        raise ValueError("message.data: not a JPEG (no start-of-image marker)")
    position = 2
    while position + 4 <= len(data):
        if data[position] != 0xFF:
            raise ValueError("message.data: a JPEG segment does not start with a marker")
        marker = data[position + 1]
        if marker == 0xFF:  # fill byte
            position += 1
            continue
        if marker in _JPEG_STANDALONE_MARKERS:
            position += 2
            continue
        length = int.from_bytes(data[position + 2 : position + 4], "big")
        if marker in _JPEG_FRAME_MARKERS:
            if length < 8 or position + 9 > len(data):
                break
            if data[position + 4] != 8:
                raise ValueError(f"message.data: a JPEG of {data[position + 4]}-bit samples")
            height = int.from_bytes(data[position + 5 : position + 7], "big")
            width = int.from_bytes(data[position + 7 : position + 9], "big")
            return width, height
        if marker == 0xDA or length < 2:  # start of scan before any frame header
            break
        position += 2 + length
    raise ValueError("message.data: a JPEG without a frame header")


def _unpack_grey_image(message: lcmt_image) -> np.ndarray:
    if message.channel_type != lcmt_image.CHANNEL_TYPE_UINT8:
        raise ValueError(f"message.channel_type: only uint8 frames (got {message.channel_type})")
    if message.pixel_format not in _TO_GREY:
        raise ValueError(
            f"message.pixel_format: expected grey, BGR, RGB, BGRA or RGBA "
            f"(got {message.pixel_format})"
        )
    channels, to_grey = _TO_GREY[message.pixel_format]
    packed_row = message.width * channels
    if not (message.row_stride == 0 or packed_row <= message.row_stride <= 2 * packed_row):
        raise ValueError(
            f"message.row_stride: {message.row_stride} for rows of {packed_row} bytes "
            f"(0, or {packed_row} to {2 * packed_row})"
        )
    stride = message.row_stride if message.row_stride > 0 else packed_row
    data = bytes(message.data[: message.size])
    method = message.compression_method
    if method == lcmt_image.COMPRESSION_METHOD_NOT_COMPRESSED:
        raw = np.frombuffer(data, dtype=np.uint8)
    elif method == lcmt_image.COMPRESSION_METHOD_ZLIB:
        # Bounded: a corrupt or hostile payload cannot inflate past one frame of the header's size.
        limit = message.height * stride
        inflated = zlib.decompressobj().decompress(data, limit + 1)
        if len(inflated) > limit:
            raise ValueError(f"message.data: inflates past one frame ({limit} bytes)")
        raw = np.frombuffer(inflated, dtype=np.uint8)
    elif method in (lcmt_image.COMPRESSION_METHOD_PNG, lcmt_image.COMPRESSION_METHOD_JPEG):
        declared = encoded_image_size(data, method)
        if declared != (message.width, message.height):
            raise ValueError(
                f"message.data: the image inside is {declared[0]}x{declared[1]}, the header "
                f"says {message.width}x{message.height}"
            )
        decoded = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
        if decoded is None:
            raise ValueError("message.data: the PNG/JPEG payload does not decode")
        return _to_grey(decoded, channels, to_grey, message)
    else:
        raise ValueError(f"message.compression_method: unknown ({method})")
    if raw.size < stride * message.height:
        raise ValueError(
            f"message.data: {raw.size} bytes do not hold {message.height} rows of "
            f"{message.width} x {channels} (row_stride {message.row_stride})"
        )
    rows = raw[: stride * message.height].reshape(message.height, stride)
    pixels = rows[:, :packed_row].reshape(message.height, message.width, channels)
    return _to_grey(pixels, channels, to_grey, message)


def _to_grey(pixels: np.ndarray, channels: int, to_grey, message) -> np.ndarray:
    if pixels.shape[:2] != (message.height, message.width):
        raise ValueError(
            f"message.data: decoded {pixels.shape[:2]} but the header says "
            f"{(message.height, message.width)}"
        )
    if pixels.ndim == 3 and pixels.shape[2] == 1:
        pixels = pixels[:, :, 0]
    if to_grey is None or pixels.ndim == 2:
        return np.ascontiguousarray(pixels)
    if pixels.shape[2] != channels:
        raise ValueError(f"message.data: expected {channels} channels (got {pixels.shape[2]})")
    return cv2.cvtColor(np.ascontiguousarray(pixels), to_grey)


def dipole_command_coordinates(source_count: int) -> list[str]:
    """``coord`` names of the 5 n dipole-command vector: "source0_dipole_strength", ..."""
    return [f"source{k}_{name}" for k in range(source_count) for name in DIPOLE_COMMAND_FIELDS]


def coil_current_coordinates(source_count: int) -> list[str]:
    """``coord`` names of the 3 n coil-current vector: "source0_coil_x", ..."""
    return [f"source{k}_{name}" for k in range(source_count) for name in COIL_NAMES]


def dipole_command_size(source_count: int) -> int:
    return DIPOLE_COMMAND_WIDTH * int(source_count)


def dipole_phasor_coordinates(source_count: int) -> list[str]:
    """``coord`` names of the 6 n dipole-phasor vector: "source0_re_x", ..., "source0_im_z", ..."""
    return [f"source{k}_{name}" for k in range(source_count) for name in PHASOR_FIELDS]


def dipole_phasor_size(source_count: int) -> int:
    return len(PHASOR_FIELDS) * int(source_count)


def pack_signal(values, coordinates, *, time_s: float) -> lcmt_drake_signal:
    """An ``lcmt_drake_signal`` of a vector with a name per entry, stamped ``time_s``.

    Raises:
        ValueError: if ``values`` and ``coordinates`` differ in length.
    """
    vector = np.asarray(values, dtype=float).reshape(-1)
    if len(coordinates) != vector.size:
        raise ValueError(
            f"coordinates: {len(coordinates)} names for a vector of {vector.size} entries"
        )
    message = lcmt_drake_signal()
    message.dim = int(vector.size)
    message.val = vector.tolist()
    message.coord = list(coordinates)
    message.timestamp = seconds_to_utime(time_s)
    return message


def unpack_signal(message: lcmt_drake_signal, size: int) -> np.ndarray | None:
    """The vector of an ``lcmt_drake_signal``; None for an empty (never received) message.

    Raises:
        ValueError: if a non-empty message does not have ``size`` entries: the two ends disagree
            on the number of sources, a configuration error no default value would make safe.
    """
    if message.dim == 0:
        return None
    if message.dim != size or len(message.val) != size:
        raise ValueError(
            f"message.dim: expected {size} entries (got dim {message.dim}, "
            f"{len(message.val)} values)"
        )
    values = np.asarray(message.val, dtype=float)
    if not np.all(np.isfinite(values)):
        raise ValueError("message.val: NaN or Inf entries")
    return values


def sanitize_dipole_commands(
    values, layout: SourceLayout, limits: OmnimagnetLimits
) -> tuple[np.ndarray, bool]:
    """A received 5 n dipole command within the rig's limits: (commands, unchanged).

    Per source [m, omega_hat, f]: m is clipped to [0, the cap of ``omnimagnet.max_dipole_strength``
    for that axis and frequency] (the same cap the driver applies, so a command from our own
    driver passes unchanged); a non-finite entry, a zero axis, or a frequency outside
    (0, 10 limits.frequency_hz] zeroes that source.  ``unchanged`` is False if anything was clipped.
    """
    commands = np.asarray(values, dtype=float).reshape(layout.count, DIPOLE_COMMAND_WIDTH)
    safe = np.zeros_like(commands)
    for k, (strength, *axis, frequency) in enumerate(commands):
        unit, ok = sanitize_axis(axis)
        if not (ok and np.isfinite(frequency) and 0.0 < frequency <= 10.0 * limits.frequency_hz):
            continue
        capped = limited_dipole_strength(strength, unit, layout.orientations[k], limits, frequency)
        if capped > 0.0:
            safe[k] = [capped, *unit, frequency]
    unchanged = bool(np.all(np.isfinite(commands))) and np.allclose(
        safe, commands, rtol=1e-9, atol=1e-12
    )
    return safe.reshape(-1), unchanged


def sanitize_dipole_phasors(
    values, layout: SourceLayout, limits: OmnimagnetLimits
) -> tuple[np.ndarray, bool]:
    """A received 6 n phasor vector within the rig's limits: (phasors, unchanged).

    Each source is scaled into every limit over the cycle (coil current, supply, voltage, dipole
    peak; ``phasor_drive.limit_phasors``, the driver's own, so a command from our driver passes
    unchanged); any non-finite entry zeroes the whole vector (when in doubt, no field).
    ``unchanged`` is False if anything was scaled or zeroed.
    """
    from eddy_drake.rig.phasor_drive import limit_phasors

    vector = np.asarray(values, dtype=float).reshape(-1)
    if vector.size != dipole_phasor_size(layout.count) or not np.all(np.isfinite(vector)):
        return np.zeros(dipole_phasor_size(layout.count)), False
    phasors = layouts.unpack_phasors(vector)
    safe = layouts.pack_phasors(limit_phasors(phasors, layout.orientations, limits))
    return safe, bool(np.allclose(safe, vector, rtol=1e-9, atol=1e-12))
