"""The rig's constants that many modules default to (the paper's §5.1).

The Omnimagnets rotate their dipoles at one fixed frequency, the f of Eq. 1 and of Eqs. 2-16, and
their amplifiers cap the dipole strength at m_max (the bound of Eqs. 17 and 18).  The hardware
limits of ``eddy_drake.physics.sources.OmnimagnetLimits``, the models' default frequency and the
scenario schema's defaults all read these two names, so that a rig with another frequency or
another amplifier changes one line.
"""

from __future__ import annotations

#: f, Hz: the Omnimagnets' fixed rotation frequency, where Pham et al. (2021) found the largest
#: wrenches for this hardware (§5.1).
DEFAULT_FREQUENCY_HZ = 15.0

#: m_max, A m^2: the largest dipole strength the amplifiers reach at ``DEFAULT_FREQUENCY_HZ``.
DEFAULT_MAX_DIPOLE = 40.0
