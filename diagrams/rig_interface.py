"""What crosses between the control stack and the rig: LCM channels, the camera and the marker.

| channel (default)        | message                     | direction      | content                          |
|--------------------------|-----------------------------|----------------|----------------------------------|
| ``EDDY_CAMERA_IMAGE``    | ``drake.lcmt_image``        | rig -> control | grey camera frames               |
| ``EDDY_DIPOLE_COMMANDS`` | ``drake.lcmt_drake_signal`` | control -> rig | 5 n: per source m, omega_hat, f  |
| ``EDDY_COIL_CURRENTS``   | ``drake.lcmt_drake_signal`` | control -> rig | 3 n: per source coil x, y, z, A  |
| ``EDDY_DIPOLE_PHASORS``  | ``drake.lcmt_drake_signal`` | control -> rig | 6 n: per source Re M, Im M (**)  |

(**) Only with ``controller.actuation: superposition`` and a rig that takes phasors (every source
at once, §6); a rig that takes one source at a time gets the phasor command as a rotating
``EDDY_DIPOLE_COMMANDS`` message when it is one (``phasor_drive.as_rotating_command``), else zero.

Message layouts: ``eddy_drake/rig/lcm_messages.py``.  ``LcmChannels.prefixed`` puts a prefix on every
name, to run several rigs, or tests, on one bus without crosstalk.

``scenario_camera`` / ``scenario_marker`` read the scenario's ``!ArucoCamera`` sensor (the camera's
height above the water surface, intrinsics and image size, the marker's dictionary, id and side;
``scenario_build.pinhole_camera`` / ``aruco_marker``) so that the rig emulator's camera, the
hardware's pose sensor and the video replay use the same model.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.schema import Scenario
from eddy_drake.sensing.vision import ArucoMarker, PinholeCamera

EDDY_CAMERA_IMAGE = "EDDY_CAMERA_IMAGE"
EDDY_DIPOLE_COMMANDS = "EDDY_DIPOLE_COMMANDS"
EDDY_COIL_CURRENTS = "EDDY_COIL_CURRENTS"
EDDY_DIPOLE_PHASORS = "EDDY_DIPOLE_PHASORS"

IN_PROCESS_LCM_URL = "memq://"
"""In-process delivery: nothing leaves the process.  The only URL the tests use."""


@dataclass(frozen=True)
class LcmChannels:
    camera_image: str = EDDY_CAMERA_IMAGE
    dipole_commands: str = EDDY_DIPOLE_COMMANDS
    coil_currents: str = EDDY_COIL_CURRENTS
    dipole_phasors: str = EDDY_DIPOLE_PHASORS

    def prefixed(self, prefix: str) -> LcmChannels:
        """The same channels with ``prefix`` in front of every name."""
        return LcmChannels(
            **{f.name: prefix + getattr(self, f.name) for f in dataclasses.fields(self)}
        )


def scenario_camera(scenario: Scenario) -> PinholeCamera:
    """The tank camera of ``sensing.sensor`` (the default ``!ArucoCamera`` for ``!NoisyPose``)."""
    return scenario_build.pinhole_camera(scenario)


def scenario_marker(scenario: Scenario) -> ArucoMarker:
    """The fiducial on the object (``sensing.sensor.marker``), at the body origin with its face
    along body +z (up on the floating raft)."""
    return scenario_build.aruco_marker(scenario)


LCM_PROVIDERS = ("udpm", "mpudpm", "memq", "file", "tcpq")


def scenario_lcm(scenario: Scenario):
    """A ``DrakeLcm`` on the scenario's ``lcm_buses["default"]`` (Drake's ``DrakeLcmParams``), its
    URL checked by ``check_lcm_url``; an empty URL is ``LCM_DEFAULT_URL`` (checked too), else LCM's
    default.  ValueError names the field."""
    import os

    from pydrake.lcm import DrakeLcm

    params = scenario.lcm_buses["default"]
    url = params.lcm_url or os.environ.get("LCM_DEFAULT_URL", "")
    if url:
        try:
            check_lcm_url(url)
        except ValueError as error:
            where = "lcm_buses.default.lcm_url" + ("" if params.lcm_url else " (LCM_DEFAULT_URL)")
            raise ValueError(f"{where}: {error}") from None
    return DrakeLcm(params)


def check_lcm_url(url: str) -> str:
    """``url`` if LCM can open it, else ValueError naming it.

    LCM itself only prints "invalid URL" and leaves a dead bus behind (a hardware process would run
    deaf and mute, and exit 0).  Checked here: a known provider; for udpm/mpudpm a multicast IPv4
    address (224.0.0.0/4) and a port in 1..65535; for file:// an existing log to read (mode=r, the default) or folder to write in.
    """
    import ipaddress
    from urllib.parse import urlsplit

    provider, separator, rest = url.partition("://")
    if not separator or provider not in LCM_PROVIDERS:
        raise ValueError(f"lcm url {url!r}: expected one of {[p + '://' for p in LCM_PROVIDERS]}")
    if provider in ("udpm", "mpudpm"):
        parts = urlsplit(url)
        try:
            address = ipaddress.IPv4Address(parts.hostname or "")
            port = parts.port
        except ValueError as error:
            raise ValueError(f"lcm url {url!r}: {error}") from None
        if not address.is_multicast:
            raise ValueError(f"lcm url {url!r}: {address} is not a multicast address")
        if port is not None and not 0 < port < 65536:
            raise ValueError(f"lcm url {url!r}: port must be in 1..65535")
    if provider == "file":
        from pathlib import Path
        from urllib.parse import parse_qs

        parts = urlsplit(url)
        path = Path(parts.path)
        reading = parse_qs(parts.query).get("mode", ["r"])[0] == "r"  # LCM's default mode
        if reading and not path.is_file():
            raise ValueError(f"lcm url {url!r}: no log file {str(path)!r} to read")
        if not reading and not path.parent.is_dir():
            raise ValueError(f"lcm url {url!r}: no folder {str(path.parent)!r} to write in")
    return url
