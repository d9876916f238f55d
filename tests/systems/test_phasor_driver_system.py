"""PhasorOmnimagnetDriver: limits over the cycle sampled at the context times, and the watchdog."""

import math

import numpy as np

from eddy_drake.common import layouts
from eddy_drake.physics.sources import OmnimagnetLimits, SourceLayout, tank_layout
from eddy_drake.rig import omnimagnet, phasor_drive
from eddy_drake.systems.phasor_omnimagnet_driver import PhasorOmnimagnetDriver

LIMITS = OmnimagnetLimits()


def random_rotations(rng, count):
    q, _ = np.linalg.qr(rng.normal(size=(count, 3, 3)))
    return q * np.sign(np.linalg.det(q))[:, None, None]


def test_phasor_driver_system_keeps_limits_and_watchdog():
    rng = np.random.default_rng(10)
    layout = SourceLayout("rotated", tank_layout().positions, random_rotations(rng, 4))
    driver = PhasorOmnimagnetDriver(layout, watchdog_timeout_s=0.5)
    context = driver.CreateDefaultContext()
    phasors = 80.0 * (rng.normal(size=(4, 3)) + 1j * rng.normal(size=(4, 3)))
    driver.get_input_port(0).FixValue(context, np.r_[layouts.pack_phasors(phasors), 1.0, 1.0])
    amplitude = omnimagnet.coil_amplitude_limit(LIMITS, LIMITS.frequency_hz)
    for time in np.linspace(1.0, 1.0 + 1 / 15, 23):
        context.SetTime(time)
        currents = driver.GetOutputPort("coil_currents").Eval(context).reshape(4, 3)
        assert np.all(np.abs(currents) <= amplitude * (1 + 1e-12))
        assert np.all(np.abs(currents).sum(axis=1) <= LIMITS.max_supply_current * (1 + 1e-12))
        limited = layouts.unpack_phasors(driver.GetOutputPort("dipole_phasors").Eval(context))
        np.testing.assert_allclose(
            np.real(
                phasor_drive.coil_current_phasors(limited, layout.orientations, 7.0)
                * np.exp(2j * math.pi * 15.0 * time)
            ),
            currents,
            atol=1e-12,
        )
    context.SetTime(1.6)  # the command is 0.6 s old
    np.testing.assert_array_equal(driver.GetOutputPort("coil_currents").Eval(context), 0)
    np.testing.assert_array_equal(driver.GetOutputPort("dipole_phasors").Eval(context), 0)
