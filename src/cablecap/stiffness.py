"""Cable stiffness laws: how much a cable stretches per newton, at a pose and a force.

A capability analysis does not need them (the available wrench set depends on the force
bounds only, eq. 3), but a model read from CASPR keeps them, so that a stiffness study can
use them and a converted file loses nothing. Each law gives the cable's axial stiffness K
(N/m) at its force f (N) and length l (m), as CASPR's ``CableModel*`` classes define it:

- :class:`SeriesSpring` (``cable_linear_spring``, property ``K``, N): the cable as a
  linear spring of stiffness per unit length, ``K = k / l``.
- :class:`FlexureVSD` (``cable_vsd_flexure_linear``): a variable-stiffness device whose
  force grows with its deformation x as ``f = a x^2 + b x + c``
  (``vsd_force_deformation_relation``), so ``K_vsd = df/dx = sqrt(4 a f + b^2 - 4 a c)``,
  in series with the cable's ``K_cable`` (N/m): ``1/K = 1/K_cable + 1/K_vsd``.
- :class:`TorsionVSD` (``cable_vsd_torsion_spring``): ``n`` torsion springs of stiffness
  ``k_theta`` (N m/rad) and arm ``d`` (m) (Yeo, Yang and Lim, Mech. Mach. Theory 69,
  2013), the spring angle theta from CASPR's rational fit in ``C = f d / (2 n k_theta)``,
  ``L = 2 d sin(theta)`` and ``K_vsd = 4 n k_theta / (4 d^2 - L^2) (1 + L asin(L / 2d) /
  sqrt(4 d^2 - L^2))``, in series with the cable ``K_cable / l``:
  ``1/K = l/K_cable + 1/K_vsd``.

Read from CASPR files into :attr:`cablecap.Cable.stiffness` and kept by the TOML model;
:func:`cable_stiffness` evaluates them on a robot. An ideal cable (``stiffness=None``) is
rigid: ``inf``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ._errors import InputError
from ._stiffness import STIFFNESS_TYPES, CableStiffness, FlexureVSD, SeriesSpring, TorsionVSD
from .model import Robot
from .multibody import cable_lengths

__all__ = [
    "STIFFNESS_TYPES",
    "CableStiffness",
    "FlexureVSD",
    "SeriesSpring",
    "TorsionVSD",
    "cable_stiffness",
]


def cable_stiffness(robot: Robot, q: ArrayLike, forces: ArrayLike) -> np.ndarray:
    """Every cable's axial stiffness K (N/m) at poses ``q (..., d)`` and cable forces
    ``forces (..., m)`` (N; broadcast against the poses): by its law at its length
    (:func:`cablecap.cable_lengths`), ``inf`` for an ideal cable, NaN where the length is
    undefined. Shape ``(..., m)``."""
    lengths = cable_lengths(robot, q)
    f = np.asarray(forces, dtype=float)
    if f.shape[-1:] != (robot.n_cables,):
        raise InputError(f"forces: expected (..., {robot.n_cables}), got shape {f.shape}")
    f, lengths = np.broadcast_arrays(f, lengths)
    out = np.full(f.shape, np.inf)
    for j, cable in enumerate(robot.cables):
        if cable.stiffness is not None:
            out[..., j] = cable.stiffness.stiffness(f[..., j], lengths[..., j])
    out[np.isnan(lengths)] = np.nan
    return out
