"""CASPR's words as cablecap reads them: gravity, inertia tags, the cable kinds read as ideal
cables, pulleys and springs, and the warnings a simplified or repaired file gives."""

from __future__ import annotations

import os

from .._errors import CablecapWarning
from .._values import Vec3

#: CASPR models have gravity along -z implicitly, m/s^2.
CASPR_GRAVITY: Vec3 = (0.0, 0.0, -9.81)

INERTIA_TAGS = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")

PathLike = str | os.PathLike[str]


#: CASPR's stiff cable kinds. Each is an actuated cable (its force is commanded within
#: ``force_min..force_max``) whose extra properties describe a stiffness: a series spring
#: (``cable_linear_spring``: ``K``) or a variable-stiffness device (``cable_vsd_*``),
#: read into :attr:`~cablecap.Cable.stiffness`. A capability analysis asks which cable
#: forces are available at a pose, and those bounds say it; how stiff the cable is while
#: it gets there does not enter eq. (1).
IDEAL_LIKE = (
    "cable_linear_spring",
    "cable_vsd_flexure_linear",
    "cable_vsd_torsion_spring",
)

#: CASPR's swivelling base pulleys (:class:`~cablecap.model.Pulley`), read as a cable's
#: first attachment.
PULLEYS = ("base_rotating_pulley", "screw_base_rotating_pulley")

#: The properties every cable reads (``diameter`` optional, as in CASPR); an IDEAL_LIKE
#: cable's stiffness properties are read too (:data:`STIFFNESS_PROPERTIES`), any other is
#: ignored with a warning.
IDEAL_PROPERTIES = ("force_min", "force_max", "diameter")

#: Per IDEAL_LIKE kind, its stiffness law's properties (:mod:`cablecap.stiffness`).
STIFFNESS_PROPERTIES: dict[str, tuple[str, ...]] = {
    "cable_linear_spring": ("K",),
    "cable_vsd_flexure_linear": ("K_cable", "vsd_force_deformation_relation"),
    "cable_vsd_torsion_spring": (
        "K_cable",
        "num_torsion_springs",
        "torsion_spring_stiffness",
        "torsion_spring_length",
    ),
}

#: CASPR's passive springs (:class:`~cablecap.model.Spring`): a force K (l - l0) set by
#: the pose, not commanded.
PASSIVE = ("cable_passive_linear_spring",)

#: How far (relative) a joint axis's length may be off 1 before the loader says so.
AXIS_NORM_TOLERANCE = 1e-3


class CasprWarning(CablecapWarning):
    """A CASPR file was read with a simplification or a repair, said in the message."""


class CasprInertiaWarning(CasprWarning):
    """A link's inertia was completed: the file gives only what its joints can excite."""
