"""Cable stiffness: how much a cable stretches per newton at a pose and a force.

The laws are those of CASPR's stiff cable kinds (:class:`SeriesSpring`,
:class:`FlexureVSD`, :class:`TorsionVSD`; read from CASPR files into
:attr:`cablecap.Cable.stiffness` and kept by the TOML model): see their definitions in
the model's ``_stiffness`` module docstring, reproduced in the guide. An ideal cable
(``stiffness=None``) is rigid: ``inf``.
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
