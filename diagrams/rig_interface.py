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

from eddy_drake.rig.lcm_url import check_lcm_url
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


def scenario_lcm(scenario: Scenario):
    """A ``DrakeLcm`` on the scenario's ``lcm_buses["default"]`` (Drake's ``DrakeLcmParams``), its
    URL checked by ``eddy_drake.rig.lcm_url.check_lcm_url`` (udpm, tcpq, memq only; the scenario's
    own URLs are checked at load too); an empty URL is ``LCM_DEFAULT_URL`` (checked too), else LCM's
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
