"""Eqs. 17-18 on the identified anisotropic response (``controller.object_model: tensor``).

The known-shape inverse (``eddy_drake.control.response_inverse``) takes any wrench model written
as Hermitian forms H_k in the sources' phasors.  ``physics.tensor_response`` writes the identified
response so, at the estimated pose and with the estimator's theta: one source at a time, the
diagonal blocks H_ii give the quadratic g_i(w) = w^T Q_i w + b_i . w of each source rotating about
w (``response_wrench.rotating_forms``) and ``response_inverse.solve`` picks the source, axis and
strength of Eq. 17 / 18; superposed, the full H_k go to ``superposition_inverse`` (§6).  Eq. 18's
mass matrix is the estimator's mu (``tensor_identification.mass_diagonal``) plus the raft.
"""

from __future__ import annotations

from eddy_drake.control import response_inverse, superposition_inverse
from eddy_drake.control.inverse import InverseModel
from eddy_drake.physics.response_wrench import rotating_forms
from eddy_drake.physics.sources import OmnimagnetLimits
from eddy_drake.physics.tensor_response import TensorResponseModel


class TensorInverse:
    """One control step of Eq. 17/18 on the identified response of ``order``.

    Args:
        model: the sources, weights, policy, m_max and usable sources (``inverse.InverseModel``).
        order: the response's order (``tensor_response.ORDERS``).
        limits: the hardware limits of the superposed command (``superposition_inverse``).
    """

    def __init__(self, model: InverseModel, order: int, limits: OmnimagnetLimits | None = None):
        self.inverse_model = model
        self.wrench_model = TensorResponseModel(model.source_positions, order)
        self.limits = limits if limits is not None else OmnimagnetLimits()

    def one_source(self, position, rotation, theta, desired, mass_diagonal=None):
        """The one-source command (``response_inverse.ResponseResult``) at the pose
        (``rotation``: world_R_body) for the response ``theta``."""
        blocks = self.wrench_model.source_blocks(position, rotation, theta)
        quadratic, linear = rotating_forms(blocks)
        return response_inverse.solve(self.inverse_model, quadratic, linear, desired, mass_diagonal)

    def superposed(self, position, rotation, theta, desired, mass_diagonal=None, power_weight=0.0):
        """Every source's phasor at once (``superposition_inverse.SuperpositionResult``), with the
        coil power term of weight ``power_weight`` (``superposition_inverse.prepare``; 0: none)."""
        return superposition_inverse.solve_forms(
            self.wrench_model.wrench_matrices(position, rotation, theta),
            desired,
            self.inverse_model.weights,
            mass_matrix=mass_diagonal,
            limits=self.limits,
            active=self.inverse_model.active,
            power_weight=power_weight,
        )
