"""Joint types: how a link's frame moves relative to its parent (CASPR's meanings).

Each joint type maps its coordinates ``q_j`` to a rigid transform (R, p) of the child
frame in the parent's frame: the child origin sits at ``location + p`` and its axes are
rotated by ``R``. Rotations compose in the order CASPR names them, e.g. ``S_EULER_XYZ``
is ``Rx(a) Ry(b) Rz(c)`` (moving axes) and ``S_FIXED_XYZ`` is ``Rz(c) Ry(b) Rx(a)``.

``R_AXIS`` and ``P_AXIS`` turn about / slide along an axis ``n`` given with the link (in
the parent's joint frame, which for a rotation about ``n`` is also the child's). The axis
may have any non-zero length; it is normalized where it is used: CASPR's rotation
``I + sin(q) A + (1 - cos(q)) A^2`` (``A`` the cross-product matrix of the axis) is a
rotation only for a unit axis, and a unit axis makes a ``P_AXIS`` coordinate metres.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from ._errors import ModelError

if TYPE_CHECKING:
    from ._soa import Mat, Scalar, Vec

# JAX is imported by the functions that trace (transform and its helpers), not here: a
# model, its loaders and the command line's checks of its input need no JAX (0.3 s).

#: An axis of a joint, 3 floats.
Axis = tuple[float, float, float]

#: The name under which ``translations`` / ``rotations`` refer to the joint's own axis.
OWN_AXIS = "n"


def _rot(axis: str, t: Scalar) -> Mat:
    """Rotation by ``t`` about a coordinate axis, its structural zeros and ones as constants."""
    import jax.numpy as jnp

    c, s = jnp.cos(t), jnp.sin(t)
    if axis == "x":
        return [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
    if axis == "y":
        return [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
    return [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]


def _rodrigues(n: Axis, c: Scalar, s: Scalar) -> Mat:
    """Rotation ``c I + s [n]x + (1 - c) n n^T`` about the unit axis ``n`` (Rodrigues),
    written entry by entry so that the axis components stay trace-time constants: the
    diagonal as ``n_i^2 + (1 - n_i^2) c`` and the rest as ``n_i n_j (1 - c) -+ n_k s``,
    which fold to R_X's exact 0s and 1s when ``n`` is a coordinate axis."""
    from ._soa import add, mul

    one_minus_c = 1.0 - c
    # [n]x, the cross-product matrix: [n]x v = n x v.
    cross = ((0.0, -n[2], n[1]), (n[2], 0.0, -n[0]), (-n[1], n[0], 0.0))
    rot: Mat = []
    for i in range(3):
        row: list[Scalar] = []
        for j in range(3):
            if i == j:
                row.append(add(n[i] * n[i], mul(1.0 - n[i] * n[i], c)))
            else:
                row.append(add(mul(n[i] * n[j], one_minus_c), mul(cross[i][j], s)))
        rot.append(row)
    return rot


def unit_axis(axis: Sequence[float], *, where: str = "") -> Axis:
    """``axis`` scaled to unit length; a zero or non-finite axis raises :class:`ModelError`."""
    try:
        values = [float(v) for v in axis]
    except (TypeError, ValueError):
        values = []
    norm = math.sqrt(sum(v * v for v in values)) if values else 0.0
    if len(values) != 3 or not math.isfinite(norm) or norm == 0.0:
        raise ModelError(f"{where}joint axis must be 3 finite numbers, not all 0, got {axis!r}")
    return (values[0] / norm, values[1] / norm, values[2] / norm)


_AXIS = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class JointType:
    """A joint type: its coordinates, their units and the transform they produce.

    Attributes
    ----------
    name : CASPR's name, e.g. ``"R_Y"``.
    coordinates : names of the joint's coordinates, in order.
    translations : for each translational coordinate, the parent-frame axis it moves
        along (``"x"``, ``"y"``, ``"z"``, or ``"n"``: the joint's own ``axis``); they
        come first in ``q_j``.
    rotations : the axes of the rotational coordinates (the same names), applied in this
        order (moving axes), after the translations in ``q_j``.
    fixed_axes : rotations about fixed axes (``R = R_n ... R_1``) instead of moving ones.
    axis : the joint's own unit axis, for a type that names ``"n"``; ``None`` otherwise
        (see :meth:`with_axis`).
    """

    name: str
    coordinates: tuple[str, ...]
    translations: tuple[str, ...]
    rotations: tuple[str, ...]
    fixed_axes: bool = False
    axis: Axis | None = None

    @property
    def needs_axis(self) -> bool:
        """Whether the type moves about or along an axis given with each joint."""
        return OWN_AXIS in self.translations + self.rotations

    def with_axis(self, axis: Sequence[float] | None, *, where: str = "") -> JointType:
        """This type with its own axis set (normalized), checked against the type: a type
        that needs an axis refuses ``None``, one that does not refuses an axis."""
        if not self.needs_axis:
            if axis is not None:
                raise ModelError(f"{where}joint type {self.name!r} takes no axis, got {axis!r}")
            return self
        if axis is None:
            raise ModelError(f"{where}joint type {self.name!r} needs an axis (3 numbers)")
        return replace(self, axis=unit_axis(axis, where=where))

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
        import jax.numpy as jnp

        from ._soa import add, identity, matmul, mul

        nt = len(self.translations)
        own = self.axis
        if self.needs_axis and own is None:
            raise ModelError(f"joint type {self.name!r}: no axis given (see with_axis)")
        p: Vec = [0.0, 0.0, 0.0]
        for k, ax in enumerate(self.translations):
            if ax == OWN_AXIS and own is not None:
                p = [add(pi, mul(ni, qj[k])) for pi, ni in zip(p, own, strict=True)]
            else:
                p[_AXIS[ax]] = qj[k]
        mats = [
            _rodrigues(own, jnp.cos(t), jnp.sin(t))
            if ax == OWN_AXIS and own is not None
            else _rot(ax, t)
            for ax, t in zip(self.rotations, qj[nt:], strict=True)
        ]
        if self.fixed_axes:
            mats = mats[::-1]
        rot = identity(3)
        for m in mats:
            rot = matmul(rot, m)
        return rot, p


def _j(name: str, coords: str, trans: str, rots: str, fixed: bool = False) -> JointType:
    return JointType(name, tuple(coords.split()), tuple(trans), tuple(rots), fixed)


#: Every joint type by CASPR name (and ``SPATIAL_EULER_XY``, three translations and the
#: rotations ``Rx(a) Ry(b)``, for WireX's ``2R3T``); ``R_AXIS`` / ``P_AXIS`` without their
#: axis, which each link gives (:func:`joint_type` with ``axis``).

JOINT_TYPES: dict[str, JointType] = {
    j.name: j
    for j in (
        _j("R_X", "q", "", "x"),
        _j("R_Y", "q", "", "y"),
        _j("R_Z", "q", "", "z"),
        _j("R_AXIS", "q", "", OWN_AXIS),
        _j("P_X", "x", "x", ""),
        _j("P_Y", "y", "y", ""),
        _j("P_Z", "z", "z", ""),
        _j("P_AXIS", "d", OWN_AXIS, ""),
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
        # Not CASPR's: WireX's 2R3T pattern (a platform free to turn about x and y only,
        # e.g. one whose anchors lie on its z axis), cablecap.wirex.
        _j("SPATIAL_EULER_XY", "x y z a b", "xyz", "xy"),
    )
}


def joint_type(name: str, axis: Sequence[float] | None = None, *, where: str = "") -> JointType:
    """Look up a joint type by CASPR name, with its own ``axis`` for ``R_AXIS`` /
    ``P_AXIS`` (required there, refused elsewhere); unknown names, a missing, zero or
    unwanted axis raise :class:`ModelError`."""
    try:
        return _joint_type(name, None if axis is None else tuple(axis))
    except ModelError as e:
        raise ModelError(f"{where}{e}") from None


@functools.cache
def _joint_type(name: str, axis: tuple[float, ...] | None) -> JointType:
    # Cached: a link's joint type is looked up by every dof, units and kinematics call.
    try:
        template = JOINT_TYPES[name]
    except KeyError:
        known = ", ".join(JOINT_TYPES)
        raise ModelError(f"unknown joint type {name!r} (known: {known})") from None
    return template.with_axis(axis)
