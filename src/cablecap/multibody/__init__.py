"""What a robot *does* at a batch of poses: M(q), G(q), Christoffel N(q), cable Jacobian L(q).

Everything comes from forward kinematics by automatic differentiation, so no robot needs
hand-derived formulas. The convention is the paper's eq. (1):

    M(q) qdd + C(q, qdot) + G(q) + w_ext = -L(q)^T f,    C_i = qdot^T N_i(q) qdot,

with ``L = d(cable lengths)/dq``: a cable pulling with tension f does work ``-f dl``.

The package's modules follow the computation: the frames and cable segments
(``_kinematics``), forward-mode partials with structural zeros (``_partials``), M, G and N
(``_mass``), lengths, L and force bounds (``_cables``), the frames' motion and the cable rows
read from it (``_motion``), Newton-Euler inverse dynamics (``_newton_euler``) and the
:class:`Dynamics` arrays (``_dynamics``).
"""

from __future__ import annotations

from ._cables import cable_jacobian, cable_jacobian_array, cable_lengths, force_bounds
from ._dynamics import ActuatorGenerator, Dynamics, dynamics, joint_actuation
from ._kinematics import DENSE_DOF, ZERO_LENGTH, frames, is_dense, point
from ._mass import christoffel, christoffel_array, mass_and_gravity, mass_and_gravity_array
from ._motion import FrameMotion, cable_rows, frame_motion
from ._newton_euler import inverse_dynamics

__all__ = [
    "ActuatorGenerator",
    "DENSE_DOF",
    "Dynamics",
    "FrameMotion",
    "ZERO_LENGTH",
    "cable_jacobian",
    "cable_jacobian_array",
    "cable_lengths",
    "cable_rows",
    "christoffel",
    "christoffel_array",
    "dynamics",
    "force_bounds",
    "frame_motion",
    "frames",
    "inverse_dynamics",
    "is_dense",
    "joint_actuation",
    "mass_and_gravity",
    "mass_and_gravity_array",
    "point",
]
