"""Read robots from WireX's ``.wcrfx`` XML robot files.

WireX (Andreas Pott's C++ cable-robot library, WireLib/WireCenter, MIT licence) describes a
cable robot with one moving platform by a ``<models><robot motionpattern="...">`` file:
per cable a ``<chain>`` with its ``<base>`` (the winch's outlet or pulley) and its
``<platform>`` anchor, then the platform's mass properties, and optionally force limits.
:func:`load_wirex` turns such a file into a one-link :class:`~cablecap.Robot`.

What is read, and how:

- ``<robot motionpattern>`` (absent: ``3R3T``, WireX's default) becomes the platform's
  joint type (:data:`MOTION_PATTERNS`): ``1T`` -> ``P_X``, ``2T`` -> ``P_XY``, ``3T`` ->
  ``T_XYZ``, ``1R2T`` -> ``PLANAR_XY``, ``2R3T`` -> ``SPATIAL_EULER_XY``, ``3R3T`` ->
  ``SPATIAL_EULER_XYZ``. WireX's planar patterns move in the xy plane and turn about z
  (its structure matrix keeps ``u_x``, ``u_y`` and the z torque), ``2R3T`` has no torque
  about z, ``1T`` moves along x. Any other pattern is refused (WireX silently takes
  ``3R3T``). The anchors keep all three components in every pattern, as in WireX, whose
  cable direction ``u`` is normalised in 3-D before a planar pattern drops its ``u_z``.
- Orientation angles differ: WireX writes a platform orientation as ``Rz(a) Ry(b) Rx(c)``
  (``getMatrixFromXYZ``); cablecap's ``SPATIAL_EULER_XYZ`` is ``Rx(a) Ry(b) Rz(c)``. Both
  are the identity at angles 0, and positions are the same coordinates; a WireX pose
  with angles must be converted through its rotation matrix.
- every ``<chain>``, in document order, becomes a cable named after its ``id``: base
  anchor ``<base x y z>`` (world frame, m), platform anchor ``<platform x y z>`` (platform
  frame, m), the base frame's orientation ``a11 .. a33`` (column-major as WireX reads it:
  ``a21`` is row 2, column 1; absent: the identity, as in WireX) and the pulley ``radius``
  (absent: WireX's 0.1 m). The chain's platform orientation is not used (WireX uses none).
- by default cables run straight from base to platform anchor (WireX's default model,
  ``FIXED``). With ``pulleys=True`` each base is a swivelling pulley
  (:class:`~cablecap.model.Pulley`, WireX's ``doInverseKinematicsPulleyEx``): the cable
  arrives at the base point along the base frame's z axis (``a13 a23 a33``), the pulley
  swivels about that axis, its centre lies ``radius`` from the base point towards the
  platform anchor, and the cable wraps it up to the tangent point.
- ``<robot><platform mass>`` (kg), ``<centerofgravity x y z>`` (platform frame, m) and
  ``<inertiatensor>`` (kg m^2, about the centre of gravity, platform frame), whose nine
  attributes ``Ixx, Ixy, ..., Izz`` WireX writes column-major; a missing entry is 0 (the
  WireLib 0.4 writer put only the placeholder ``Ixx="14"``), a product given once is
  mirrored, one given twice and different is averaged with a :class:`WirexWarning`. A
  tensor that is then not a physical inertia (not positive semi-definite, or principal
  moments breaking the triangle inequality, e.g. ``Ixx="14"`` alone) is replaced, with a
  :class:`WirexWarning`, by ``lambda_max I``: the smallest isotropic tensor no smaller
  than the file's in any direction (so no less inertia, and no more acceleration, than
  the file implies). A centre of gravity outside the box of the platform anchors gets a
  :class:`WirexWarning` (WireLib writes ``(0, 1, 0.2)`` by default).
- force limits, N: ``<application min_cable_load max_cable_load>`` if the file has one
  with ``max_cable_load > 0`` (every cable); otherwise per cable ``minimum_load`` of the
  file's ``<cable>`` (its first, if several) and ``f_max`` of the ``<winch>`` whose
  ``name`` is the chain's ``winchtype`` (or the file's only winch) ``<cable f_max>``.
  ``f_min`` / ``f_max`` given to :func:`load_wirex` replace them; a file without a usable
  upper bound (no application limit and ``f_max`` absent or 0) is refused unless
  ``f_max`` is given. WireX itself sets force limits elsewhere, not from the file.
- gravity: ``(0, 0, -9.81)`` m/s^2, WireX's own (``CKinematics::getPotentialEnergy``;
  its frames stand on z = 0 and rise along +z). A planar pattern moves in the xy plane,
  so gravity does not act on it (a robot lying flat); pass ``gravity=`` to
  :func:`cablecap.load` to change that.
- the robot is named after the file (``IPAnema.wcrfx`` -> ``IPAnema``: WireX's own
  ``name`` attributes repeat, e.g. two files are ``IPAnema 2``).

Read but not used by the robot: the cable's ``elasticity``, ``radius``, ``weight``,
``breaking_load`` and ``damping`` (:func:`cable_properties`; stiffness and sag change how a
force is reached, not which forces are available). Ignored: winch motors, drums,
guiding limits, anchoring, ``swing_angle``, ``<controller>``, ``load_mass`` /
``load_moment`` and the chain's platform orientation.

Geometry WireX accepts but cannot use is loaded as declared with a warning: when every
anchor lies in one plane z = c while the pattern is spatial (``2DIPAnema2`` is ``3R3T``
with every z = 0), the structure matrix has rank 3 at most and no pose has wrench
closure; ``motion_pattern="1R2T"`` loads the planar robot the geometry describes.

Files are parsed with :mod:`defusedxml` as CASPR's are (:mod:`cablecap.caspr`): no entity
is declared or expanded, no external reference fetched; every problem raises
:class:`~cablecap.LoadError` naming the file, the line and the element.
"""

from __future__ import annotations

import functools
import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.etree.ElementTree import Element

import numpy as np

from ._errors import CablecapWarning, LoadError, ModelError
from ._values import Vec3
from ._xml import XmlFile
from .model import Attachment, Cable, Link, Mat3, Pulley, Robot

__all__ = [
    "MOTION_PATTERNS",
    "WIREX_GRAVITY",
    "WirexCable",
    "WirexWarning",
    "cable_properties",
    "home_pose",
    "load_wirex",
]

PathLike = str | os.PathLike[str]

#: WireX's gravity, m/s^2 (``CKinematics::getPotentialEnergy``).
WIREX_GRAVITY: Vec3 = (0.0, 0.0, -9.81)

#: WireX motion pattern -> cablecap joint type of the platform.
MOTION_PATTERNS: dict[str, str] = {
    "1T": "P_X",
    "2T": "P_XY",
    "3T": "T_XYZ",
    "1R2T": "PLANAR_XY",
    "2R3T": "SPATIAL_EULER_XY",
    "3R3T": "SPATIAL_EULER_XYZ",
}

#: Patterns whose platform moves in space (all of x, y, z).
_SPATIAL = ("3T", "2R3T", "3R3T")

#: WireX's pulley radius where ``<base>`` gives none, m (``CRobotData::getXmlNode``).
_DEFAULT_PULLEY_RADIUS = 0.1

#: ``a11 .. a33`` in WireX's (column-major) order: (attribute, row, column).
_ORIENTATION = tuple((f"a{i + 1}{j + 1}", i, j) for j in range(3) for i in range(3))

#: How flat (relative to the anchors' extent) a point set must be to count as planar.
_PLANAR_TOLERANCE = 1e-9


class WirexWarning(CablecapWarning):
    """A WireX file was read with a simplification or a repair, said in the message."""


@dataclass(frozen=True)
class WirexCable:
    """A ``<cable>`` element of a WireX file: the cable's material, not used by the robot
    model (stiffness and sag change how a force is reached, not which forces exist).

    Attributes
    ----------
    name : the cable type's name.
    elasticity : Young's modulus, N/m^2.
    radius : m.
    weight : kg/m.
    breaking_load : N.
    damping : per length.
    minimum_load : N.
    """

    name: str
    elasticity: float
    radius: float
    weight: float
    breaking_load: float
    damping: float
    minimum_load: float


def _attr(doc: XmlFile, el: Element, name: str, what: str, default: float | None = None) -> float:
    """Attribute ``name`` of ``el`` as a finite number; ``default`` where it is absent
    (``None``: required)."""
    text = el.get(name)
    if text is None:
        if default is None:
            raise doc.error(el, f"{what}: <{el.tag}> has no {name} attribute")
        return default
    try:
        value = float(text)
    except ValueError:
        raise doc.error(el, f"{what}: <{el.tag} {name}> is not a number: {text!r}") from None
    if not math.isfinite(value):
        raise doc.error(el, f"{what}: <{el.tag} {name}> is not finite: {text!r}")
    return value


def _point(doc: XmlFile, el: Element, what: str) -> Vec3:
    return (_attr(doc, el, "x", what), _attr(doc, el, "y", what), _attr(doc, el, "z", what))


def _orientation(doc: XmlFile, el: Element, what: str) -> np.ndarray:
    """The frame orientation ``a11 .. a33`` of ``el``: all nine or none (the identity)."""
    given = [name for name, _, _ in _ORIENTATION if el.get(name) is not None]
    if not given:
        return np.eye(3)
    if len(given) != 9:
        missing = [name for name, _, _ in _ORIENTATION if el.get(name) is None]
        raise doc.error(el, f"{what}: <{el.tag}> orientation lacks {', '.join(missing)}")
    rot = np.empty((3, 3))
    for name, i, j in _ORIENTATION:
        rot[i, j] = _attr(doc, el, name, what)
    return rot


def _robot_element(doc: XmlFile) -> Element:
    root = doc.root
    if root.tag != "models":
        raise doc.error(root, f"root element <{root.tag}> is not a WireX file's <models>")
    robot = root.find("robot")
    if robot is None:
        raise doc.error(root, "<models> holds no <robot>")
    return robot


def _pattern(doc: XmlFile, robot: Element, override: str | None) -> str:
    pattern = override if override is not None else robot.get("motionpattern", "3R3T")
    if pattern not in MOTION_PATTERNS:
        where = "motion_pattern" if override is not None else "<robot motionpattern>"
        raise doc.error(
            robot,
            f"{where}: unknown motion pattern {pattern!r} (known: {', '.join(MOTION_PATTERNS)})",
        )
    return pattern


@dataclass(frozen=True)
class _Chain:
    name: str
    base: Vec3
    anchor: Vec3
    axis: Vec3
    radius: float
    winch: str | None
    element: Element


def _chains(doc: XmlFile, robot: Element, pulleys: bool) -> list[_Chain]:
    geometry = doc.child(robot, "geometry", "<robot>")
    chains: list[_Chain] = []
    seen: set[str] = set()
    missing_radius: list[str] = []
    for k, el in enumerate(geometry.findall("chain"), start=1):
        name = el.get("id") or str(k)
        what = f'<chain id="{name}">'
        if name in seen:
            raise doc.error(el, f"{what}: chain id {name!r} is used twice")
        seen.add(name)
        base_el = doc.child(el, "base", what)
        platform_el = doc.child(el, "platform", what)
        rot = _orientation(doc, base_el, what)
        if pulleys and base_el.get("radius") is None:
            missing_radius.append(name)
        radius = _attr(doc, base_el, "radius", what, _DEFAULT_PULLEY_RADIUS)
        if pulleys and radius <= 0.0:
            raise doc.error(base_el, f"{what}: pulley radius must be positive, got {radius}")
        axis = rot[:, 2]
        chains.append(
            _Chain(
                name,
                _point(doc, base_el, what),
                _point(doc, platform_el, what),
                (float(axis[0]), float(axis[1]), float(axis[2])),
                radius,
                el.get("winchtype"),
                el,
            )
        )
    if not chains:
        raise doc.error(geometry, "<geometry> holds no <chain>")
    if missing_radius:
        warnings.warn(
            f"{doc.path}: <base> of chain {', '.join(missing_radius)} gives no pulley radius; "
            f"WireX's default {_DEFAULT_PULLEY_RADIUS} m is used",
            WirexWarning,
            stacklevel=4,
        )
    return chains


def _inertia(doc: XmlFile, el: Element) -> Mat3:
    """The platform's inertia tensor from ``<inertiatensor>`` (see the module docstring)."""
    what = "<platform> <inertiatensor>"
    inertia = np.zeros((3, 3))
    asymmetric: list[str] = []
    axes = "xyz"
    for i in range(3):
        for j in range(i, 3):
            names = {f"I{axes[i]}{axes[j]}", f"I{axes[j]}{axes[i]}"}
            values = [_attr(doc, el, n, what) for n in sorted(names) if el.get(n) is not None]
            if len(values) == 2 and values[0] != values[1]:
                asymmetric.append(f"{'/'.join(sorted(names))} = {values[0]:g}/{values[1]:g}")
            value = sum(values) / len(values) if values else 0.0
            inertia[i, j] = inertia[j, i] = value
    line = doc.line(el)
    if asymmetric:
        warnings.warn(
            f"{doc.path}:{line}: {what} is not symmetric ({'; '.join(asymmetric)}): the "
            f"mean of each pair is used",
            WirexWarning,
            stacklevel=4,
        )
    eig = np.linalg.eigvalsh(inertia)
    tol = 1e-9 * max(float(np.abs(inertia).max()), 1e-300)
    if eig[0] < -tol or eig[0] + eig[1] < eig[2] - tol:
        top = float(eig[2])
        given = " ".join(f'{n}="{el.get(n)}"' for n in el.attrib)
        warnings.warn(
            f"{doc.path}:{line}: {what} ({given or 'no entries'}; missing entries are 0) is "
            f"not a physical inertia (principal moments {', '.join(f'{e:g}' for e in eig)}): "
            f"replaced by {top:g} kg m^2 about every axis, the smallest isotropic tensor no "
            f"smaller than the file's in any direction",
            WirexWarning,
            stacklevel=4,
        )
        inertia = top * np.eye(3)
    rows = [(float(r[0]), float(r[1]), float(r[2])) for r in inertia]
    return (rows[0], rows[1], rows[2])


def _platform(doc: XmlFile, robot: Element, chains: list[_Chain]) -> tuple[float, Vec3, Mat3]:
    """Mass, centre of gravity and inertia of the robot's ``<platform>``."""
    el = doc.child(robot, "platform", "<robot>")
    mass = _attr(doc, el, "mass", "<robot> <platform>")
    if mass <= 0.0:
        raise doc.error(el, f"<robot> <platform>: mass must be positive, got {mass}")
    cog = _point(doc, doc.child(el, "centerofgravity", "<platform>"), "<platform>")
    inertia = _inertia(doc, doc.child(el, "inertiatensor", "<platform>"))
    anchors = np.array([c.anchor for c in chains])
    lo, hi = anchors.min(axis=0), anchors.max(axis=0)
    span = max(float((hi - lo).max()), 1e-12)
    if np.any(np.asarray(cog) < lo - 1e-9 * span) or np.any(np.asarray(cog) > hi + 1e-9 * span):
        warnings.warn(
            f"{doc.path}:{doc.line(el)}: the platform's centre of gravity "
            f"({', '.join(f'{v:g}' for v in cog)}) lies outside the box of its anchors "
            f"[{', '.join(f'{v:g}' for v in lo)}] .. [{', '.join(f'{v:g}' for v in hi)}] "
            f"(WireLib writes (0, 1, 0.2) by default): it is used as given",
            WirexWarning,
            stacklevel=3,
        )
    return mass, cog, inertia


def _winches(doc: XmlFile) -> dict[str, Element]:
    return {w.get("name", ""): w for w in doc.root.findall("winch")}


def _force_limits(
    doc: XmlFile,
    robot: Element,
    chains: list[_Chain],
    f_min: float | Sequence[float] | None,
    f_max: float | Sequence[float] | None,
) -> tuple[list[float], list[float]]:
    """Per chain ``(f_min, f_max)`` from the file, then replaced by the given ones."""
    m = len(chains)
    lo: list[float] = [0.0] * m
    hi: list[float] = [0.0] * m
    source = ""
    app = robot.find("application")
    if app is not None and _attr(doc, app, "max_cable_load", "<application>", 0.0) > 0.0:
        lo = [_attr(doc, app, "min_cable_load", "<application>", 0.0)] * m
        hi = [_attr(doc, app, "max_cable_load", "<application>")] * m
    else:
        cables = doc.root.findall("cable")
        if cables:
            lo = [_attr(doc, cables[0], "minimum_load", "<cable>", 0.0)] * m
        winches = _winches(doc)
        culprits: list[str] = []
        for k, chain in enumerate(chains):
            winch = winches.get(chain.winch or "")
            if winch is None and len(winches) == 1:
                winch = next(iter(winches.values()))
            spec = winch.find("cable") if winch is not None else None
            hi[k] = _attr(doc, spec, "f_max", "<winch> <cable>", 0.0) if spec is not None else 0.0
            if hi[k] <= 0.0:
                culprits.append(
                    f"chain {chain.name} (winch {chain.winch!r}: "
                    + ("no <winch> of that name" if winch is None else f"f_max = {hi[k]:g}")
                    + ")"
                )
        if culprits:
            source = "; ".join(culprits)
    if f_min is not None:
        lo = _expand(doc, f_min, m, "f_min")
    if f_max is not None:
        hi = _expand(doc, f_max, m, "f_max")
    elif source:
        raise LoadError(
            f"{doc.path}: no usable maximum cable force: no <application max_cable_load> and "
            f"{source}; pass f_max=... (N, one value or one per cable) to load(), or --f-max "
            f"on the command line"
        )
    return lo, hi


def _expand(doc: XmlFile, value: float | Sequence[float], m: int, what: str) -> list[float]:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size not in (1, m):
        raise LoadError(f"{doc.path}: {what} needs 1 or {m} values (one per cable), got {arr.size}")
    return [float(v) for v in np.broadcast_to(arr, (m,))]


def _warn_if_flat(doc: XmlFile, robot: Element, pattern: str, chains: list[_Chain]) -> None:
    """A spatial pattern whose anchors all lie in one plane z = c cannot span R^d."""
    if pattern not in _SPATIAL:
        return
    points = np.array([c.base for c in chains] + [c.anchor for c in chains])
    span = max(float(np.ptp(points, axis=0).max()), 1e-300)
    if float(np.ptp(points[:, 2])) <= _PLANAR_TOLERANCE * span:
        warnings.warn(
            f"{doc.path}:{doc.line(robot)}: motion pattern {pattern!r}, but every base and "
            f"platform anchor lies in the plane z = {points[0, 2]:g}: the structure matrix "
            f"has rank 3 at most, so no pose has wrench closure; load with "
            f"motion_pattern='1R2T' for the planar robot this geometry describes",
            WirexWarning,
            stacklevel=3,
        )


def _cable(chain: _Chain, f_lo: float, f_hi: float, pulleys: bool) -> Cable:
    tip = Attachment(1, chain.anchor)
    if pulleys:
        pulley = Pulley(chain.base, chain.axis, chain.radius)
        return Cable(chain.name, (tip,), f_lo, f_hi, pulley)
    return Cable(chain.name, (Attachment(0, chain.base), tip), f_lo, f_hi)


def load_wirex(
    path: PathLike,
    *,
    pulleys: bool = False,
    f_min: float | Sequence[float] | None = None,
    f_max: float | Sequence[float] | None = None,
    motion_pattern: str | None = None,
) -> Robot:
    """A robot from a WireX ``.wcrfx`` file (see the module docstring for what is read).

    Parameters
    ----------
    path : the ``.wcrfx`` file.
    pulleys : model each base as a swivelling pulley (WireX's pulley kinematics) instead
        of a fixed point (WireX's default).
    f_min, f_max : cable force bounds, N: a number for all cables or one per cable;
        default: the file's. ``f_max`` is required when the file gives no usable upper
        bound.
    motion_pattern : a WireX motion pattern (a key of :data:`MOTION_PATTERNS`) to use
        instead of the file's.

    Returns
    -------
    Robot named after the file, one link ``"platform"``, one cable per ``<chain>``,
    gravity ``(0, 0, -9.81)``.

    Raises
    ------
    LoadError : a missing, malformed, hostile or unsupported file, naming the file, the
        line and the element; a file without a usable maximum cable force and no
        ``f_max``.
    """
    p = Path(path)
    doc = XmlFile(p)
    robot_el = _robot_element(doc)
    pattern = _pattern(doc, robot_el, motion_pattern)
    chains = _chains(doc, robot_el, pulleys)
    mass, cog, inertia = _platform(doc, robot_el, chains)
    lo, hi = _force_limits(doc, robot_el, chains, f_min, f_max)
    _warn_if_flat(doc, robot_el, pattern, chains)
    platform = doc.build(
        robot_el,
        lambda: Link("platform", MOTION_PATTERNS[pattern], 0, mass=mass, com=cog, inertia=inertia),
    )
    cables = [
        doc.build(chain.element, functools.partial(_cable, chain, a, b, pulleys))
        for chain, a, b in zip(chains, lo, hi, strict=True)
    ]
    try:
        return Robot(p.stem, (platform,), tuple(cables), gravity=WIREX_GRAVITY)
    except ModelError as e:
        raise LoadError(f"{p}: {e}") from None


def cable_properties(path: PathLike) -> tuple[WirexCable, ...]:
    """The ``<cable>`` elements of a WireX file, in file order (absent attributes 0).

    Raises
    ------
    LoadError : the file cannot be read, or an attribute is not a number.
    """
    doc = XmlFile(Path(path))
    _robot_element(doc)
    out = []
    for el in doc.root.findall("cable"):
        what = f'<cable name="{el.get("name", "")}">'

        def num(name: str, el: Element = el, what: str = what) -> float:
            return _attr(doc, el, name, what, 0.0)

        out.append(
            WirexCable(
                el.get("name", ""),
                num("elasticity"),
                num("radius"),
                num("weight"),
                num("breaking_load"),
                num("damping"),
                num("minimum_load"),
            )
        )
    return tuple(out)


def home_pose(robot: Robot) -> np.ndarray:
    """The frame centre of a one-link robot: its translational coordinates at the
    centroid of the cables' base points (a pulley's entry point, else the first
    attachment), every angle 0.

    Returns
    -------
    q : ndarray, shape (d,)
    """
    if len(robot.links) != 1:
        raise ModelError(f"robot {robot.name!r}: home_pose needs a one-link robot")
    bases = np.array(
        [
            c.pulley.location if c.pulley is not None else c.attachments[0].location
            for c in robot.cables
        ]
    )
    centre = bases.mean(axis=0)
    jt = robot.links[0].joint_type
    q = np.zeros(robot.dof)
    for k, ax in enumerate(jt.translations):
        q[k] = centre["xyz".index(ax)]
    return q
