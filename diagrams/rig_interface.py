"""What crosses between the control stack and the rig: LCM channels, the camera and the marker.

| channel (default)        | message                     | direction      | content                          |
|--------------------------|-----------------------------|----------------|----------------------------------|
| ``EDDY_CAMERA_IMAGE``    | ``drake.lcmt_image``        | rig -> control | grey camera frames               |
| ``EDDY_DIPOLE_COMMANDS`` | ``drake.lcmt_drake_signal`` | control -> rig | 5 n: per source m, omega_hat, f  |
| ``EDDY_COIL_CURRENTS``   | ``drake.lcmt_drake_signal`` | control -> rig | 3 n: per source coil x, y, z, A  |

Message layouts: ``eddy_drake/lcm_messages.py``.  ``LcmChannels.prefixed`` puts a prefix on every
name, to run several rigs, or tests, on one bus without crosstalk.

``scenario_camera`` / ``scenario_marker`` read the scenario's ``!ArucoCamera`` sensor (the camera's
height above the water surface, intrinsics and image size, the marker's dictionary, id and side;
``scenario_build.pinhole_camera`` / ``aruco_marker``) so that the rig emulator's camera, the
hardware's pose sensor and the video replay use the same model.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from eddy_drake import scenario_build
from eddy_drake.config import Scenario
from eddy_drake.vision import ArucoMarker, PinholeCamera

EDDY_CAMERA_IMAGE = "EDDY_CAMERA_IMAGE"
EDDY_DIPOLE_COMMANDS = "EDDY_DIPOLE_COMMANDS"
EDDY_COIL_CURRENTS = "EDDY_COIL_CURRENTS"

IN_PROCESS_LCM_URL = "memq://"
"""In-process delivery: nothing leaves the process.  The only URL the tests use."""


@dataclass(frozen=True)
class LcmChannels:
    camera_image: str = EDDY_CAMERA_IMAGE
    dipole_commands: str = EDDY_DIPOLE_COMMANDS
    coil_currents: str = EDDY_COIL_CURRENTS

    def prefixed(self, prefix: str) -> LcmChannels:
        """The same channels with ``prefix`` in front of every name."""
        return LcmChannels(
            **{f.name: prefix + getattr(self, f.name) for f in dataclasses.fields(self)}
        )


def scenario_camera(scenario: Scenario, purpose: str = "the camera pipeline") -> PinholeCamera:
    """The tank camera of ``sensing.sensor`` (an ``!ArucoCamera``; ScenarioError otherwise)."""
    return scenario_build.pinhole_camera(scenario, purpose)


def scenario_marker(scenario: Scenario, purpose: str = "the camera pipeline") -> ArucoMarker:
    """The fiducial on the object (``sensing.sensor.marker``), at the body origin with its face
    along body +z (up on the floating raft)."""
    return scenario_build.aruco_marker(scenario, purpose)
