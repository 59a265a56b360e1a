"""What a cable robot *is*: links, joints, cables, force bounds and gravity.

All types are frozen dataclasses holding tuples of floats, so a :class:`Robot` is
hashable and can be a static argument of ``jax.jit``. Everything is validated on
construction; a bad value raises :class:`~cablecap.ModelError` naming the link or cable.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Literal, NamedTuple

import numpy as np

from ._errors import InertiaWarning, ModelError
from ._stiffness import STIFFNESS_TYPES, CableStiffness
from ._values import Vec3, finite, vec3
from .joints import JointType, joint_type
from .shapes import SHAPE_TYPES, HalfSpace, Shape, describe, signed_distance

Mat3 = tuple[Vec3, Vec3, Vec3]
Reference = Literal["joint", "com"]

#: How deep (m) inside an obstacle a base anchor may lie and count as on its surface.
ANCHOR_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Link:
    """A rigid link and the joint that connects it to its parent.

    Attributes
    ----------
    name : the link's name.
    joint : CASPR joint type name (see :data:`cablecap.joints.JOINT_TYPES`).
    parent : index of the parent link, 0 being the base, links numbered from 1.
    location : position of this link's joint in the parent's joint frame, m.
    mass : kg, > 0.
    com : centre of mass in this link's joint frame, m.
    inertia : 3x3 inertia about the centre of mass in the link frame, kg m^2, symmetric;
        one that is not positive semi-definite or breaks the triangle inequality gives an
        :class:`cablecap.InertiaWarning` and is used as given.
    q_min, q_max : joint limits (one per joint coordinate), or ``None``.
    axis : for ``R_AXIS`` / ``P_AXIS`` joints (required there, refused elsewhere), the
        axis the link turns about or slides along, in the parent's joint frame; any
        non-zero length, normalized where it is used (:mod:`cablecap.joints`).
    tau_min, tau_max : for an actuated joint (a hybrid robot: CASPR's
        ``actuated="true"``), the bounds of its actuator's generalised force on each joint
        coordinate (N m for angles, N for lengths); both or neither. The actuator adds
        ``S tau`` to the available wrench set, W = {-L^T f + S tau}. A coordinate's bounds
        are both finite, or ``-inf`` and ``inf``: an unbounded actuator (CASPR's meaning of
        an actuated joint without bounds), which adds the whole line ``R e_j`` to W
        (:attr:`Robot.unbounded_coordinates`; the metrics' meaning on such a robot is in
        :mod:`cablecap.metrics`). A one-sided infinite range is refused.
    shapes : collision shapes (:mod:`cablecap.shapes`, no :class:`~cablecap.HalfSpace`)
        in this link's joint frame, the frame its attachments use: what the link occupies,
        for :func:`cablecap.clearance`.
    """

    name: str
    joint: str
    parent: int = 0
    location: Vec3 = (0.0, 0.0, 0.0)
    mass: float = 1.0
    com: Vec3 = (0.0, 0.0, 0.0)
    inertia: Mat3 = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    q_min: tuple[float, ...] | None = None
    q_max: tuple[float, ...] | None = None
    axis: Vec3 | None = None
    tau_min: tuple[float, ...] | None = None
    tau_max: tuple[float, ...] | None = None
    shapes: tuple[Shape, ...] = ()

    def __post_init__(self) -> None:
        what = f"link {self.name!r}"
        shapes = tuple(self.shapes)
        for k, sh in enumerate(shapes):
            if not isinstance(sh, SHAPE_TYPES):
                raise ModelError(f"{what}: shape {k} is not a shape: {sh!r}")
            if isinstance(sh, HalfSpace):
                raise ModelError(
                    f"{what}: shape {k} is a HalfSpace, which only an obstacle can be (a link "
                    f"is bounded)"
                )
        object.__setattr__(self, "shapes", shapes)
        if self.axis is not None:
            object.__setattr__(self, "axis", vec3(self.axis, f"{what} joint axis"))
        jt = joint_type(self.joint, self.axis, where=f"{what}: ")
        object.__setattr__(self, "location", vec3(self.location, f"{what} location"))
        object.__setattr__(self, "com", vec3(self.com, f"{what} centre of mass"))
        mass = finite(self.mass, f"{what} mass")
        if mass <= 0.0:
            raise ModelError(f"{what}: mass must be positive, got {mass}")
        object.__setattr__(self, "mass", mass)
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
            raise ModelError(f"{what}: inertia must be a finite 3x3 matrix, got {self.inertia!r}")
        scale = max(float(np.abs(inertia).max()), 1e-300)
        if not np.allclose(inertia, inertia.T, atol=1e-9 * scale):
            raise ModelError(f"{what}: inertia is not symmetric: {inertia.tolist()}")
        eig = np.linalg.eigvalsh(inertia)
        tol = 1e-9 * scale
        # Principal moments of a real body satisfy I1 + I2 >= I3 (triangle inequality).
        # CASPR computes with any symmetric inertia, and so does cablecap, saying so:
        # strict loading (and a warnings filter) makes this an error.
        if eig[0] < -tol or eig[0] + eig[1] < eig[2] - tol:
            why = "a negative principal moment" if eig[0] < -tol else "I1 + I2 < I3"
            warnings.warn(
                InertiaWarning(
                    f"{what}: inertia is not that of a real body ({why}; principal moments "
                    f"{[float(f'{v:.6g}') for v in eig]}); computed as given"
                ),
                stacklevel=3,
            )
        object.__setattr__(self, "inertia", tuple(tuple(float(v) for v in r) for r in inertia))
        if (self.tau_min is None) != (self.tau_max is None):
            raise ModelError(f"{what}: an actuated joint needs both tau_min and tau_max")
        for name in ("q_min", "q_max", "tau_min", "tau_max"):
            lim = getattr(self, name)
            if lim is not None:
                arr = np.atleast_1d(np.asarray(lim, dtype=float))
                if arr.shape != (jt.dof,) or np.any(np.isnan(arr)):
                    raise ModelError(f"{what}: {name} needs {jt.dof} numbers, got {lim!r}")
                object.__setattr__(self, name, tuple(float(v) for v in arr))
        if self.q_min is not None and self.q_max is not None:
            if any(lo > hi for lo, hi in zip(self.q_min, self.q_max, strict=True)):
                raise ModelError(f"{what}: q_min {self.q_min} exceeds q_max {self.q_max}")
        if self.tau_min is not None and self.tau_max is not None:
            for k, (lo, hi) in enumerate(zip(self.tau_min, self.tau_max, strict=True)):
                # Unbounded is the whole line (-inf, inf): a half-line would add a cone, not
                # a subspace, to the wrench set, which no metric here computes.
                if np.isfinite(lo) != np.isfinite(hi) or lo == np.inf or hi == -np.inf:
                    raise ModelError(
                        f"{what}: coordinate {k}'s actuator range [{lo}, {hi}] must be finite "
                        f"or unbounded both ways (tau_min = -inf, tau_max = inf)"
                    )
                if lo > hi:
                    raise ModelError(
                        f"{what}: tau_min {self.tau_min} exceeds tau_max {self.tau_max}"
                    )

    @property
    def actuated(self) -> bool:
        """Whether the joint has an actuator of its own (bounds ``tau_min``, ``tau_max``)."""
        return self.tau_max is not None

    @property
    def joint_type(self) -> JointType:
        return joint_type(self.joint, self.axis)


@dataclass(frozen=True)
class Attachment:
    """A point a cable passes through: on link ``link`` (0 = base) at ``location``.

    ``reference`` says what ``location`` is relative to: the link's joint frame
    (``"joint"``) or its centre of mass (``"com"``, axes of the link frame). For the base
    both mean the world frame.
    """

    link: int
    location: Vec3
    reference: Reference = "joint"


def _checked_attachments(atts: Sequence[object], what: str) -> tuple[Attachment, ...]:
    """A cable's or spring's attachments, validated and normalized."""
    fixed = []
    for k, a in enumerate(atts):
        if not isinstance(a, Attachment):
            raise ModelError(f"{what}: attachment {k} is not an Attachment: {a!r}")
        if a.reference not in ("joint", "com"):
            raise ModelError(f"{what}: attachment {k} has unknown reference {a.reference!r}")
        loc = vec3(a.location, f"{what} attachment {k} location")
        if isinstance(a.link, bool) or int(a.link) != a.link:
            raise ModelError(f"{what}: attachment {k} link must be an integer, got {a.link!r}")
        fixed.append(Attachment(int(a.link), loc, a.reference))
    return tuple(fixed)


@dataclass(frozen=True)
class Pulley:
    """A pulley on the base that swivels about the cable's entry axis (a caster, CASPR's
    ``base_rotating_pulley``, its issue #4).

    The cable arrives along ``axis`` and touches the pulley at ``location``, which stays
    fixed while the pulley swivels: the pulley's plane always contains the axis and the
    cable's next attachment, its centre lies ``radius`` from ``location`` perpendicular to
    the axis, towards that attachment. The cable wraps the pulley from ``location`` to the
    point where its straight run to the next attachment is tangent.

    Attributes
    ----------
    location : the entry point, world frame, m.
    axis : the cable's direction as it arrives at ``location`` (the swivel axis); any
        non-zero length, normalized where it is used.
    radius : m, > 0.
    """

    location: Vec3
    axis: Vec3
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "location", vec3(self.location, "pulley location"))
        axis = vec3(self.axis, "pulley axis")
        if not any(axis):
            raise ModelError("pulley axis: must be non-zero, got (0, 0, 0)")
        object.__setattr__(self, "axis", axis)
        radius = finite(self.radius, "pulley radius")
        if radius <= 0.0:
            raise ModelError(f"pulley radius: must be positive, got {radius}")
        object.__setattr__(self, "radius", radius)


@dataclass(frozen=True)
class Cable:
    """A cable: an ordered path of attachments and its force bounds ``f_min <= f <= f_max``.

    A cable with more than two attachments runs across several links (multi-segment);
    its length is the sum of its segments. A cable with a ``pulley`` starts there: it
    wraps the pulley, then runs straight to its first attachment (so one attachment is
    enough); its length adds the wrapped arc and that straight run. ``diameter`` (m,
    >= 0, default 0) is the cable's thickness, for :func:`cablecap.clearance`.
    ``stiffness``: how the cable stretches (:mod:`cablecap.stiffness`: CASPR's series
    spring and variable-stiffness devices), ``None`` for an ideal (rigid) cable; no
    capability metric depends on it (the wrench set depends on the force bounds only).
    """

    name: str
    attachments: tuple[Attachment, ...]
    f_min: float = 0.0
    f_max: float = 1.0
    pulley: Pulley | None = None
    diameter: float = 0.0
    stiffness: CableStiffness | None = None

    def __post_init__(self) -> None:
        what = f"cable {self.name!r}"
        atts = tuple(self.attachments)
        if self.pulley is not None and not isinstance(self.pulley, Pulley):
            raise ModelError(f"{what}: pulley is not a Pulley: {self.pulley!r}")
        laws = tuple(STIFFNESS_TYPES.values())
        if self.stiffness is not None and not isinstance(self.stiffness, laws):
            raise ModelError(f"{what}: stiffness is not a stiffness law: {self.stiffness!r}")
        need = 1 if self.pulley is not None else 2
        if len(atts) < need:
            kind = "with a pulley " if self.pulley is not None else ""
            raise ModelError(
                f"{what}: a cable {kind}needs at least {need} attachment"
                f"{'s' if need > 1 else ''}, got {len(atts)}"
            )
        object.__setattr__(self, "attachments", _checked_attachments(atts, what))
        lo = finite(self.f_min, f"{what} f_min")
        hi = finite(self.f_max, f"{what} f_max")
        if lo < 0.0:
            raise ModelError(f"{what}: f_min must be >= 0 (cables only pull), got {lo}")
        if lo > hi:
            raise ModelError(f"{what}: f_min {lo} exceeds f_max {hi}")
        object.__setattr__(self, "f_min", lo)
        object.__setattr__(self, "f_max", hi)
        diameter = finite(self.diameter, f"{what} diameter")
        if diameter < 0.0:
            raise ModelError(f"{what}: diameter must be >= 0, got {diameter}")
        object.__setattr__(self, "diameter", diameter)


@dataclass(frozen=True)
class Spring:
    """A passive spring along a path of attachments (CASPR's
    ``cable_passive_linear_spring``): its tension is ``stiffness (l - rest_length)``, set by
    the pose, not commanded, and enters eq. (1) like gravity (``G`` gains
    ``L_s^T stiffness (l - rest_length)``). As in CASPR, the law holds on both sides of the
    rest length: a spring shorter than ``rest_length`` pushes (a coil spring in
    compression).

    Attributes
    ----------
    name : the spring's name.
    attachments : its path, as a cable's (at least two points).
    stiffness : N/m, >= 0.
    rest_length : m, >= 0.
    """

    name: str
    attachments: tuple[Attachment, ...]
    stiffness: float
    rest_length: float

    def __post_init__(self) -> None:
        what = f"spring {self.name!r}"
        atts = tuple(self.attachments)
        if len(atts) < 2:
            raise ModelError(f"{what}: needs at least 2 attachments, got {len(atts)}")
        object.__setattr__(self, "attachments", _checked_attachments(atts, what))
        k = finite(self.stiffness, f"{what} stiffness")
        l0 = finite(self.rest_length, f"{what} rest_length")
        if k < 0.0:
            raise ModelError(f"{what}: stiffness must be >= 0, got {k}")
        if l0 < 0.0:
            raise ModelError(f"{what}: rest_length must be >= 0, got {l0}")
        object.__setattr__(self, "stiffness", k)
        object.__setattr__(self, "rest_length", l0)


ForceBoundsFn = Callable[..., tuple[object, object]]


class JointActuator(NamedTuple):
    """One actuated coordinate of a hybrid robot (:attr:`Robot.joint_actuators`).

    Attributes
    ----------
    coordinate : the coordinate's index j in q.
    tau_min, tau_max : the bounds of its generalised force, N m or N; ``-inf`` and ``inf``
        for an unbounded actuator.
    """

    coordinate: int
    tau_min: float
    tau_max: float

    @property
    def bounded(self) -> bool:
        """Whether its range is finite (else it is ``(-inf, inf)``)."""
        return bool(np.isfinite(self.tau_max))


@dataclass(frozen=True)
class Robot:
    """A cable-driven robot: a kinematic tree of links driven by cables.

    Attributes
    ----------
    name : the robot's name.
    links : the links, numbered 1..n in this order (0 is the base).
    cables : the cables, in order (cable i is row i of the Jacobian L); none for a robot
        moved by its joint actuators alone (a CASPR set without cables).
    gravity : gravity vector in the world frame, m/s^2.
    force_bounds : optional function ``q (d,) -> (f_min (m,), f_max (m,))`` written with
        ``jax.numpy``, for pose-dependent bounds; overrides the cables' constants.
    coordinates : names of the generalised coordinates; derived from the joints when
        omitted (a single link keeps its joint's names, e.g. ``x y z a b c``; several links
        get a link-number suffix, e.g. ``q1 q2``).
    periodic : per coordinate, whether it wraps (default: revolute angles do).
    springs : passive springs (:class:`Spring`), whose pose-dependent forces enter the
        dynamics with gravity.
    obstacles : the environment's collision shapes (:mod:`cablecap.shapes`) in the world
        frame, for :func:`cablecap.clearance`; none may contain a base anchor.
    """

    name: str
    links: tuple[Link, ...]
    cables: tuple[Cable, ...]
    gravity: Vec3 = (0.0, 0.0, -9.81)
    force_bounds: ForceBoundsFn | None = None
    coordinates: tuple[str, ...] = ()
    periodic: tuple[bool, ...] = ()
    springs: tuple[Spring, ...] = ()
    obstacles: tuple[Shape, ...] = ()

    def __post_init__(self) -> None:
        links, cables = tuple(self.links), tuple(self.cables)
        if not links:
            raise ModelError(f"robot {self.name!r}: needs at least one link")
        for k, lk in enumerate(links, start=1):
            if not isinstance(lk, Link):
                raise ModelError(f"robot {self.name!r}: link {k} is not a Link: {lk!r}")
            if not 0 <= lk.parent < k:
                raise ModelError(
                    f"link {lk.name!r}: parent {lk.parent} must be the base (0) or an earlier "
                    f"link (1..{k - 1})"
                )
        if not cables and not any(lk.actuated for lk in links):
            raise ModelError(
                f"robot {self.name!r}: needs at least one cable or joint actuator (nothing "
                "moves it)"
            )
        for k, c in enumerate(cables, start=1):
            if not isinstance(c, Cable):
                raise ModelError(f"robot {self.name!r}: cable {k} is not a Cable: {c!r}")
        self._unique("link", [lk.name for lk in links])
        self._unique("cable", [c.name for c in cables])
        springs = tuple(self.springs)
        for k, sp in enumerate(springs, start=1):
            if not isinstance(sp, Spring):
                raise ModelError(f"robot {self.name!r}: spring {k} is not a Spring: {sp!r}")
        self._unique("spring", [sp.name for sp in springs])
        paths = [("cable", c.name, c.attachments) for c in cables]
        paths += [("spring", sp.name, sp.attachments) for sp in springs]
        for kind, name, atts in paths:
            for a in atts:
                if not 0 <= a.link <= len(links):
                    raise ModelError(
                        f"{kind} {name!r}: attached to link {a.link}, which does not exist "
                        f"(links are 0..{len(links)})"
                    )
            if all(a.link == 0 for a in atts):
                raise ModelError(f"{kind} {name!r}: every attachment is on the base")
            for a, b in zip(atts, atts[1:], strict=False):
                if a.link == b.link and np.allclose(
                    self._joint_frame(a), self._joint_frame(b), atol=1e-12
                ):
                    raise ModelError(
                        f"{kind} {name!r}: consecutive attachments coincide on link {a.link}"
                    )
        object.__setattr__(self, "links", links)
        object.__setattr__(self, "cables", cables)
        object.__setattr__(self, "springs", springs)
        object.__setattr__(self, "gravity", vec3(self.gravity, f"robot {self.name!r} gravity"))
        d = self.dof
        coords = tuple(self.coordinates) or self._default_coordinates()
        if len(coords) != d or len(set(coords)) != d:
            raise ModelError(
                f"robot {self.name!r}: coordinates {coords} must be {d} distinct names"
            )
        object.__setattr__(self, "coordinates", coords)
        per = tuple(bool(p) for p in self.periodic) or tuple(
            p for lk in links for p in lk.joint_type.periodic
        )
        if len(per) != d:
            raise ModelError(f"robot {self.name!r}: periodic needs {d} flags, got {len(per)}")
        object.__setattr__(self, "periodic", per)
        object.__setattr__(self, "obstacles", self._checked_obstacles(paths))

    def _unique(self, kind: str, names: list[str]) -> None:
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ModelError(f"robot {self.name!r}: duplicate {kind} names {sorted(dup)}")

    def _checked_obstacles(
        self, paths: list[tuple[str, str, tuple[Attachment, ...]]]
    ) -> tuple[Shape, ...]:
        """The obstacles, refused where one is not a shape or contains a base anchor."""
        obstacles = tuple(self.obstacles)
        anchors = [
            (f"{kind} {name!r}'s base anchor", a.location)
            for kind, name, atts in paths
            for a in atts
            if a.link == 0
        ]
        anchors += [
            (f"cable {c.name!r}'s pulley", c.pulley.location)
            for c in self.cables
            if c.pulley is not None
        ]
        for k, ob in enumerate(obstacles):
            if not isinstance(ob, SHAPE_TYPES):
                raise ModelError(f"robot {self.name!r}: obstacle {k} is not a shape: {ob!r}")
            for label, loc in anchors:
                # On the surface is allowed (an anchor on a wall); inside is not: no cable
                # can leave it, every pose would interfere.
                depth = float(signed_distance(ob, loc))
                if depth < -ANCHOR_TOLERANCE:
                    raise ModelError(
                        f"robot {self.name!r}: obstacle {k} ({describe(ob)}) contains {label} "
                        f"at {loc} ({-depth:.6g} m inside)"
                    )
        return obstacles

    def _joint_frame(self, a: Attachment) -> Vec3:
        if a.reference == "com" and a.link > 0:
            com = self.links[a.link - 1].com
            return (a.location[0] + com[0], a.location[1] + com[1], a.location[2] + com[2])
        return a.location

    def _default_coordinates(self) -> tuple[str, ...]:
        if len(self.links) == 1:
            return self.links[0].joint_type.coordinates
        return tuple(
            f"{c}{k}" for k, lk in enumerate(self.links, start=1) for c in lk.joint_type.coordinates
        )

    @property
    def dof(self) -> int:
        """Number of generalised coordinates d."""
        return sum(lk.joint_type.dof for lk in self.links)

    @property
    def joint_actuators(self) -> tuple[JointActuator, ...]:
        """The joint actuators of a hybrid robot: per actuated coordinate, its index in q
        and the bounds of its generalised force (:class:`JointActuator`)."""
        out: list[JointActuator] = []
        j = 0
        for lk in self.links:
            dof = lk.joint_type.dof
            if lk.tau_min is not None and lk.tau_max is not None:
                out += [JointActuator(j + k, lk.tau_min[k], lk.tau_max[k]) for k in range(dof)]
            j += dof
        return tuple(out)

    @property
    def unbounded_coordinates(self) -> tuple[int, ...]:
        """The indices j of the coordinates whose joint actuator is unbounded
        (``tau_min = -inf``, ``tau_max = inf``): the available wrench set holds the line
        ``R e_j`` (it is a zonotope plus the subspace spanned by these e_j)."""
        return tuple(a.coordinate for a in self.joint_actuators if not a.bounded)

    @property
    def n_cables(self) -> int:
        """Number of cables m."""
        return len(self.cables)

    @property
    def units(self) -> tuple[str, ...]:
        """Unit of each coordinate (``"m"`` or ``"rad"``)."""
        return tuple(u for lk in self.links for u in lk.joint_type.units)

    @property
    def f_min(self) -> np.ndarray:
        return np.array([c.f_min for c in self.cables])

    @property
    def f_max(self) -> np.ndarray:
        return np.array([c.f_max for c in self.cables])

    def attachment_points(self) -> tuple[tuple[tuple[int, Vec3], ...], ...]:
        """Per cable, its attachments as ``(link, location in the link's joint frame)``."""
        return tuple(
            tuple((a.link, self._joint_frame(a)) for a in c.attachments) for c in self.cables
        )

    def spring_points(self) -> tuple[tuple[tuple[int, Vec3], ...], ...]:
        """Per spring, its attachments as ``(link, location in the link's joint frame)``."""
        return tuple(
            tuple((a.link, self._joint_frame(a)) for a in sp.attachments) for sp in self.springs
        )

    def with_force_bounds(
        self,
        f_min: float | Sequence[float] | None = None,
        f_max: float | Sequence[float] | None = None,
    ) -> Robot:
        """A copy with new constant force bounds (a number for all cables or one per cable)."""
        lo = self._per_cable(f_min, self.f_min, "f_min")
        hi = self._per_cable(f_max, self.f_max, "f_max")
        cables = tuple(
            replace(c, f_min=float(a), f_max=float(b))
            for c, a, b in zip(self.cables, lo, hi, strict=True)
        )
        return replace(self, cables=cables, force_bounds=None)

    def with_cable_diameters(self, diameter: float | Sequence[float]) -> Robot:
        """A copy whose cables have this diameter (m, >= 0; a number for all cables or one
        per cable), for :func:`cablecap.clearance`."""
        d = self._per_cable(diameter, np.zeros(self.n_cables), "diameter")
        cables = tuple(replace(c, diameter=float(x)) for c, x in zip(self.cables, d, strict=True))
        return replace(self, cables=cables)

    def _per_cable(
        self, v: float | Sequence[float] | None, old: np.ndarray, what: str
    ) -> np.ndarray:
        """``v`` as one value per cable ``(m,)`` (a number broadcast), ``old`` for None."""
        if v is None:
            return old
        m = self.n_cables
        arr = np.asarray(v, dtype=float)
        arr = np.broadcast_to(arr, (m,)) if arr.ndim == 0 else arr
        if arr.shape != (m,):
            raise ModelError(f"robot {self.name!r}: {what} needs 1 or {m} values, got {v!r}")
        return arr

    def with_gravity(self, gravity: Sequence[float]) -> Robot:
        """A copy with another gravity vector."""
        return replace(self, gravity=vec3(gravity, "gravity"))
