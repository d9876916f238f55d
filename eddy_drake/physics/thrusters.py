"""The servicer's gas thrusters: what a commanded wrench delivers, its delta-V and its propellant.

The paper's §6 expects the reaction on the field sources to need "additional use of consumable gas
thrusters".  The model is per axis (a choice: it needs no thruster geometry, keeps force and torque
independent, and bounds the propellant of any real layout that fires the same per-axis impulses):

* **Force.**  Along each servicer axis a pair of opposed thrusters pushing through the centre of
  mass (one fires for +, the other for -); axis k delivers f_k with |f_k| <= ``max_force[k]``.
* **Torque.**  About each axis a couple of two thrusters at +-r (``torque_arm``) pushing in
  opposite directions, each with thrust |tau_k| / (2 r); |tau_k| <= ``max_torque[k]``.
* **Minimum impulse bit.**  The command is sampled once per control period T and held.  A thruster
  whose impulse over the period (its thrust times T) is below the bit I_min cannot be fired that
  short: that axis is not fired for the period (the command is dropped, not accumulated; the
  feedback asks again next period).  So force axis k fires only if |f_k| T >= I_min, torque axis
  k only if |tau_k| T / (2 r) >= I_min.
* **Propellant.**  Each firing thruster of thrust F burns mdot = F / (Isp g0); summed over the
  model's thrusters,

      mdot = (sum_k |f_k| + sum_k |tau_k| / r) / (Isp g0)

  (a couple is two thrusters of |tau| / (2 r) each).
* **Delta-V.**  The translational delta-V delivered, d(dV)/dt = |f| / m (|f| the Euclidean norm
  of the delivered force, m the servicer's mass; the propellant's mass loss is not fed back
  into the dynamics: the model keeps m constant, m_p / m stays small over a mission).

All forces and torques here are in the servicer's body frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Standard gravity, m/s^2 (the definition of Isp in seconds).
STANDARD_GRAVITY = 9.80665


@dataclass(frozen=True)
class ThrusterModel:
    """The per-axis thruster set (module docstring).

    Attributes:
        max_force: (3,) N, per servicer axis.
        max_torque: (3,) N m, per servicer axis.
        torque_arm: r, m: half the distance between the two thrusters of a couple.
        specific_impulse: Isp, s.
        minimum_impulse_bit: I_min, N s (0: every command fires).
    """

    max_force: tuple[float, float, float]
    max_torque: tuple[float, float, float]
    torque_arm: float
    specific_impulse: float
    minimum_impulse_bit: float = 0.0

    def __post_init__(self):
        for name in ("max_force", "max_torque"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (3,) or np.any(value < 0.0):
                raise ValueError(f"{name}: expected 3 numbers >= 0 (got {getattr(self, name)!r})")
        if not self.torque_arm > 0.0:
            raise ValueError(f"torque_arm: must be > 0 (got {self.torque_arm!r})")
        if not self.specific_impulse > 0.0:
            raise ValueError(f"specific_impulse: must be > 0 (got {self.specific_impulse!r})")
        if not self.minimum_impulse_bit >= 0.0:
            raise ValueError(
                f"minimum_impulse_bit: must be >= 0 (got {self.minimum_impulse_bit!r})"
            )

    def delivered_wrench(self, commanded_wrench, period_s: float) -> np.ndarray:
        """The body-frame [f; tau] (6,) the thrusters deliver for a command held over ``period_s``.

        Each axis clipped to its limit, then dropped if its thrusters' impulse over the period is
        below the minimum impulse bit (module docstring).

        >>> model = ThrusterModel((1.0, 1.0, 1.0), (0.2, 0.2, 0.2), 0.5, 60.0, 0.01)
        >>> model.delivered_wrench([2.0, -0.5, 0.001, 0.3, 0.0, -0.005], 0.1).tolist()
        [1.0, -0.5, 0.0, 0.2, 0.0, 0.0]
        """
        wrench = np.asarray(commanded_wrench, dtype=float).reshape(6)
        force = np.clip(wrench[:3], -np.asarray(self.max_force), np.asarray(self.max_force))
        torque = np.clip(wrench[3:], -np.asarray(self.max_torque), np.asarray(self.max_torque))
        bit = self.minimum_impulse_bit
        if bit > 0.0:
            force = np.where(np.abs(force) * period_s >= bit, force, 0.0)
            couple_thrust = np.abs(torque) / (2.0 * self.torque_arm)
            torque = np.where(couple_thrust * period_s >= bit, torque, 0.0)
        return np.concatenate([force, torque])

    def propellant_rate(self, delivered_wrench) -> float:
        """mdot, kg/s: (sum |f_k| + sum |tau_k| / r) / (Isp g0) (module docstring)."""
        wrench = np.asarray(delivered_wrench, dtype=float).reshape(6)
        thrust = np.abs(wrench[:3]).sum() + np.abs(wrench[3:]).sum() / self.torque_arm
        return float(thrust / (self.specific_impulse * STANDARD_GRAVITY))


def delta_v_rate(delivered_wrench, mass: float) -> float:
    """d(dV)/dt = |f| / m, m/s^2: the translational delta-V the delivered force gives."""
    force = np.asarray(delivered_wrench, dtype=float).reshape(6)[:3]
    return float(np.sqrt(force @ force) / mass)
