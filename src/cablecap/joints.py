"""Joint types: how a link's frame moves relative to its parent (CASPR's meanings).

Each joint type maps its coordinates ``q_j`` to a rigid transform (R, p) of the child
frame in the parent's frame: the child origin sits at ``location + p`` and its axes are
rotated by ``R``. Rotations compose in the order CASPR names them, e.g. ``S_EULER_XYZ``
is ``Rx(a) Ry(b) Rz(c)`` (moving axes) and ``S_FIXED_XYZ`` is ``Rz(c) Ry(b) Rx(a)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from ._errors import ModelError
from ._soa import Mat, Scalar, Vec, identity, matmul

Array = jax.Array


def _rot(axis: str, t: Scalar) -> Mat:
    """Rotation by ``t`` about a coordinate axis, its structural zeros and ones as constants."""
    c, s = jnp.cos(t), jnp.sin(t)
    if axis == "x":
        return [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
    if axis == "y":
        return [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
    return [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]


_AXIS = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class JointType:
    """A joint type: its coordinates, their units and the transform they produce.

    Attributes
    ----------
    name : CASPR's name, e.g. ``"R_Y"``.
    coordinates : names of the joint's coordinates, in order.
    translations : for each translational coordinate, the parent-frame axis it moves
        along (``"x"``, ``"y"``, ``"z"``); they come first in ``q_j``.
    rotations : the axes of the rotational coordinates, applied in this order
        (moving axes), after the translations in ``q_j``.
    fixed_axes : rotations about fixed axes (``R = R_n ... R_1``) instead of moving ones.
    """

    name: str
    coordinates: tuple[str, ...]
    translations: tuple[str, ...]
    rotations: tuple[str, ...]
    fixed_axes: bool = False

    @property
    def dof(self) -> int:
        return len(self.coordinates)

    @property
    def units(self) -> tuple[str, ...]:
        return ("m",) * len(self.translations) + ("rad",) * len(self.rotations)

    @property
    def periodic(self) -> tuple[bool, ...]:
        """Revolute angles are periodic by default; translations are not."""
        return (False,) * len(self.translations) + (True,) * len(self.rotations)

    def transform(self, qj: Sequence[Scalar]) -> tuple[Mat, Vec]:
        """Rotation ``R`` (3 x 3 nested list) and translation ``p`` (3 entries) for the
        joint's coordinates ``qj`` (``dof`` entries, each an array over the batch; see
        :mod:`cablecap._soa`)."""
        nt = len(self.translations)
        p: Vec = [0.0, 0.0, 0.0]
        for k, ax in enumerate(self.translations):
            p[_AXIS[ax]] = qj[k]
        mats = [_rot(ax, qj[nt + k]) for k, ax in enumerate(self.rotations)]
        if self.fixed_axes:
            mats = mats[::-1]
        rot = identity(3)
        for m in mats:
            rot = matmul(rot, m)
        return rot, p


def _j(name: str, coords: str, trans: str, rots: str, fixed: bool = False) -> JointType:
    return JointType(name, tuple(coords.split()), tuple(trans), tuple(rots), fixed)


JOINT_TYPES: dict[str, JointType] = {
    j.name: j
    for j in (
        _j("R_X", "q", "", "x"),
        _j("R_Y", "q", "", "y"),
        _j("R_Z", "q", "", "z"),
        _j("P_X", "x", "x", ""),
        _j("P_Y", "y", "y", ""),
        _j("P_Z", "z", "z", ""),
        _j("P_XY", "x y", "xy", ""),
        _j("P_XZ", "x z", "xz", ""),
        _j("P_YZ", "y z", "yz", ""),
        _j("PLANAR_XY", "x y theta", "xy", "z"),
        _j("PLANAR_XZ", "x z theta", "xz", "y"),
        _j("PLANAR_YZ", "y z theta", "yz", "x"),
        _j("U_XY", "a b", "", "xy"),
        _j("U_XZ", "a b", "", "xz"),
        _j("U_YZ", "a b", "", "yz"),
        _j("S_EULER_XYZ", "a b c", "", "xyz"),
        _j("S_FIXED_XYZ", "a b c", "", "xyz", fixed=True),
        _j("T_XYZ", "x y z", "xyz", ""),
        _j("SPATIAL_EULER_XYZ", "x y z a b c", "xyz", "xyz"),
    )
}


def joint_type(name: str, *, where: str = "") -> JointType:
    """Look up a joint type by CASPR name; unknown names raise :class:`ModelError`."""
    try:
        return JOINT_TYPES[name]
    except KeyError:
        known = ", ".join(JOINT_TYPES)
        raise ModelError(f"{where}unknown joint type {name!r} (known: {known})") from None
