"""Read robots from CASPR's XML model files (``NAME_bodies.xml`` + ``NAME_cables.xml``).

CASPR (the MATLAB cable-robot platform) describes a robot by two files: the *bodies* file
(the kinematic tree: one ``<link_rigid>`` per link with its joint, mass, centre of mass,
inertia about the centre of mass, parent and location) and the *cables* file (one or more
``<cable_set>``\\ s of cables, each with force bounds and an ordered list of attachments,
link 0 being the base). :func:`load_caspr` turns such a pair into a :class:`~cablecap.Robot`.

What is read, and how:

- every joint type of :data:`cablecap.joints.JOINT_TYPES`, ``R_AXIS`` and ``P_AXIS``
  with their ``axis="x y z"`` attribute (in the parent's joint frame; normalized, with a
  :class:`CasprWarning` when its length is off 1 by more than 1e-3, since CASPR uses it
  as given); the quaternion joints and anything else are refused; joints with
  ``actuated="true"`` (hybrid robots) get actuators with the bounds ``+-tau_max`` given
  to :func:`load_caspr` (the files hold none; without ``tau_max`` they are refused,
  naming the joint);
- the inertia must be given about the centre of mass (``<inertia ref="com">``, CASPR's
  only kind) and becomes the symmetric matrix
  ``[[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]``, in the link frame. Planar
  models sometimes give only the moment their joints can excite (``Ixx = Iyy = 0``,
  ``Izz > 0``), which is not a physical 3-D inertia; when every rotational joint from
  the base to the link turns about one axis, only that moment enters the dynamics, and
  the link gets the thin-lamina inertia with that moment (a
  :class:`CasprInertiaWarning` says so); otherwise the file is refused;
- ``cable_ideal`` cables, and the actuated cable kinds whose force bounds are all that
  a capability analysis needs (:data:`IDEAL_LIKE`: variable-stiffness and series-spring
  cables), which load as ideal cables with their ``force_min`` / ``force_max`` and one
  :class:`CasprWarning` per cable set naming the properties ignored (stiffness changes
  how a force is reached, not which forces are available); passive springs
  (``cable_passive_linear_spring``: ``K``, ``l0``) become the robot's
  :class:`~cablecap.model.Spring`\\ s, whose force ``K (l - l0)`` enters the dynamics
  with gravity; any other kind in the *selected* cable set is refused (other sets of the
  same file may hold them);
- duplicate cable names in a set, which CASPR accepts, are made unique as ``1``, ``1#2``,
  ``1#3``, ... in file order, with a :class:`CasprWarning` (cablecap's own TOML format
  refuses duplicates);
- a ``<base_rotating_pulley>`` as a cable's first attachment (``fixed_location``,
  ``cable_entry_vector``, ``pulley_radius``: a :class:`~cablecap.model.Pulley`), and a
  ``<screw_base_rotating_pulley>`` as such a pulley at its ``constant_winch_point``
  (``cable_pulley_entry_vector``), with a :class:`CasprWarning` that the outlet's travel
  along the screw drum's ``winch_vector`` is ignored (CASPR starts it from a hardware
  reading that the file does not hold; it moves a few mm per metre of cable);
- ``attachment_reference`` (``"com"`` or ``"joint"``) is kept on every attachment;
- ``q_min`` / ``q_max`` joint attributes become the link's limits; ``q_initial`` is read
  by :func:`initial_pose`; ``end_location``, display settings, operational spaces and
  extra cable properties (e.g. ``<diameter>``) are ignored;
- gravity is CASPR's implicit ``(0, 0, -9.81)`` m/s^2.

Files are parsed with :mod:`defusedxml`: a DOCTYPE is allowed (CASPR files name a DTD)
but never fetched, and any entity declaration is refused before anything is expanded, so
a hostile file can neither read local files (external entities, XXE) nor blow up memory
(entity-expansion "billion laughs"). Every problem raises :class:`~cablecap.LoadError`
naming the file, the line and the element.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element, ParseError

import defusedxml.ElementTree as _defused_et
import numpy as np
from defusedxml import DefusedXmlException

from ._errors import LoadError, ModelError
from .joints import JOINT_TYPES, OWN_AXIS, JointType, joint_type
from .model import Attachment, Cable, Link, Mat3, Pulley, Robot, Spring, Vec3

__all__ = [
    "CASPR_GRAVITY",
    "IDEAL_LIKE",
    "CasprInertiaWarning",
    "CasprWarning",
    "cable_set_ids",
    "initial_pose",
    "load_caspr",
]

#: CASPR models have gravity along -z implicitly, m/s^2.
CASPR_GRAVITY: Vec3 = (0.0, 0.0, -9.81)

_INERTIA_TAGS = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")

PathLike = str | os.PathLike[str]


#: CASPR cable kinds loaded as ideal cables with their force bounds. Each is an actuated
#: cable (its force is commanded within ``force_min..force_max``) whose extra properties
#: describe a stiffness: a series spring (``cable_linear_spring``: ``K``) or a
#: variable-stiffness device (``cable_vsd_*``). A capability analysis asks which cable
#: forces are available at a pose, and those bounds say it; how stiff the cable is while
#: it gets there does not enter eq. (1).
IDEAL_LIKE = (
    "cable_linear_spring",
    "cable_vsd_flexure_linear",
    "cable_vsd_torsion_spring",
)

#: CASPR's swivelling base pulleys (:class:`~cablecap.model.Pulley`), read as a cable's
#: first attachment.
_PULLEYS = ("base_rotating_pulley", "screw_base_rotating_pulley")

#: The properties every ideal cable reads; the rest of an IDEAL_LIKE cable's are ignored.
_IDEAL_PROPERTIES = ("force_min", "force_max")

#: CASPR's passive springs (:class:`~cablecap.model.Spring`): a force K (l - l0) set by
#: the pose, not commanded.
_PASSIVE = ("cable_passive_linear_spring",)

#: How far (relative) a joint axis's length may be off 1 before the loader says so.
_AXIS_NORM_TOLERANCE = 1e-3


class CasprWarning(UserWarning):
    """A CASPR file was read with a simplification or a repair, said in the message."""


class CasprInertiaWarning(CasprWarning):
    """A link's inertia was completed: the file gives only what its joints can excite."""


class _Refused(Exception):
    """Hostile content met by the parser: (line, why)."""

    def __init__(self, line: int, why: str) -> None:
        super().__init__(why)
        self.line = line
        self.why = why


class _LineRecordingParser(_defused_et.DefusedXMLParser):
    """defusedxml's ElementTree parser (entities and external references forbidden, a
    DOCTYPE allowed but never fetched) that also records each element's start line."""

    def __init__(self) -> None:
        super().__init__(forbid_dtd=False, forbid_entities=True, forbid_external=True)
        self.lines: dict[Element, int] = {}
        expat = self.parser
        start = expat.StartElementHandler

        def on_start(tag: str, attrs: Any) -> Element:
            el: Element = start(tag, attrs)
            self.lines[el] = expat.CurrentLineNumber
            return el

        expat.StartElementHandler = on_start

    # The handlers below replace defusedxml's (same names, so its __init__ installs ours)
    # to record the line and say why the content is refused.
    def defused_entity_decl(
        self,
        name: str,
        is_parameter_entity: bool,
        value: str | None,
        base: str | None,
        sysid: str | None,
        pubid: str | None,
        notation_name: str | None,
    ) -> None:
        kind = "parameter entity" if is_parameter_entity else "entity"
        if sysid or pubid:
            what = f"external {kind} {name!r} (SYSTEM {sysid!r})"
        else:
            what = f"internal {kind} {name!r}"
        raise _Refused(
            self.parser.CurrentLineNumber,
            f"refused {what}: model files may not declare XML entities (an external entity "
            f"can read local files, XXE; nested entities can expand to gigabytes, "
            f"'billion laughs'); nothing was expanded or read",
        )

    def defused_unparsed_entity_decl(
        self, name: str, base: str | None, sysid: str | None, pubid: str | None, notation: str
    ) -> None:
        raise _Refused(
            self.parser.CurrentLineNumber,
            f"refused unparsed entity {name!r} (SYSTEM {sysid!r}): model files may not "
            f"declare XML entities; nothing was read",
        )

    def defused_external_entity_ref_handler(
        self, context: str | None, base: str | None, sysid: str | None, pubid: str | None
    ) -> None:
        raise _Refused(
            self.parser.CurrentLineNumber,
            f"refused external reference {sysid!r}: model files may not pull in external "
            f"DTDs or entities; nothing was read",
        )


class XmlFile:
    """A parsed XML file: its root, the start line of each element, and error helpers."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            data = path.read_bytes()
        except OSError as e:
            raise LoadError(f"{path}: cannot read the file: {e.strerror or e}") from None
        parser = _LineRecordingParser()
        try:
            parser.feed(data)  # expat reads the UTF-8 byte-order mark if there is one
            root = parser.close()
        except _Refused as e:
            raise LoadError(f"{path}:{e.line}: hostile XML: {e.why}") from None
        except ParseError as e:
            line = e.position[0] if getattr(e, "position", None) else None
            where = f"{path}:{line}" if line else f"{path}"
            hint = (
                " (cablecap never reads a DTD or an external entity, and refuses entity "
                "declarations)"
                if "undefined entity" in str(e)
                else ""
            )
            raise LoadError(f"{where}: malformed XML: {e}{hint}") from None
        except DefusedXmlException as e:  # pragma: no cover - our handlers raise _Refused
            raise LoadError(f"{path}: hostile XML refused: {e}") from None
        self.root: Element = root
        self.lines = parser.lines

    def line(self, el: Element) -> int | None:
        return self.lines.get(el)

    def error(self, el: Element | None, msg: str) -> LoadError:
        line = self.line(el) if el is not None else None
        where = f"{self.path}:{line}" if line else f"{self.path}"
        return LoadError(f"{where}: {msg}")

    def child(self, el: Element, tag: str, what: str) -> Element:
        found = el.find(tag)
        if found is None:
            raise self.error(el, f"{what}: missing <{tag}>")
        return found

    def text(self, el: Element, tag: str, what: str) -> tuple[str, Element]:
        found = self.child(el, tag, what)
        text = (found.text or "").strip()
        if not text:
            raise self.error(found, f"{what}: <{tag}> is empty")
        return text, found

    def number(self, el: Element, tag: str, what: str) -> float:
        text, found = self.text(el, tag, what)
        try:
            return float(text)
        except ValueError:
            raise self.error(found, f"{what}: <{tag}> is not a number: {text!r}") from None

    def integer(self, el: Element, tag: str, what: str) -> int:
        text, found = self.text(el, tag, what)
        try:
            return int(text)
        except ValueError:
            raise self.error(found, f"{what}: <{tag}> is not an integer: {text!r}") from None

    def numbers(self, el: Element, text: str, n: int | None, what: str) -> tuple[float, ...]:
        try:
            values = tuple(float(t) for t in text.replace(",", " ").split())
        except ValueError:
            raise self.error(el, f"{what}: expected numbers, got {text!r}") from None
        if n is not None and len(values) != n:
            raise self.error(el, f"{what}: expected {n} numbers, got {len(values)}: {text!r}")
        return values

    def vec3(self, el: Element, tag: str, what: str) -> Vec3:
        text, found = self.text(el, tag, what)
        x, y, z = self.numbers(found, text, 3, f"{what} <{tag}>")
        return (x, y, z)

    def build(self, el: Element, make: Callable[[], Any]) -> Any:
        """Call ``make()``; a ModelError from the model's validation gets file and line."""
        try:
            return make()
        except ModelError as e:
            raise self.error(el, str(e)) from None


def _describe(el: Element) -> str:
    attrs = " ".join(f'{k}="{v}"' for k, v in el.attrib.items() if k in ("num", "name", "id"))
    return f"<{el.tag}{' ' + attrs if attrs else ''}>"


def _links_element(doc: XmlFile) -> Element:
    root = doc.root
    if root.tag == "bodies_system":
        return doc.child(root, "links", "<bodies_system>")
    if root.tag == "links":  # older CASPR files have <links> as their root
        return root
    raise doc.error(root, f"root element <{root.tag}> is not a CASPR bodies file's <bodies_system>")


class _Torques:
    """Actuator bounds for the actuated joints, handed out in file order: ``tau_max`` is
    one number for every actuated coordinate or one per actuated coordinate (``None``: the
    caller gave none, and an actuated joint is refused)."""

    def __init__(self, tau_max: float | Sequence[float] | None) -> None:
        self.values = None if tau_max is None else np.atleast_1d(np.asarray(tau_max, float))
        self.used = 0

    def take(self, doc: XmlFile, joint: Element, what: str, dof: int) -> tuple[float, ...]:
        jname = joint.get("type")
        if self.values is None:
            raise doc.error(
                joint,
                f'{what}: joint {jname} is actuated (actuated="true"), and CASPR files give '
                f"no bounds for joint actuators: pass tau_max=... (a number, or one per "
                f"actuated coordinate; N m or N) to load(), or --tau-max on the command line",
            )
        if self.values.size == 1:
            return (float(self.values[0]),) * dof
        part = self.values[self.used : self.used + dof]
        self.used += dof
        if part.size != dof:
            raise doc.error(joint, f"{what}: tau_max has too few values for joint {jname}")
        return tuple(float(v) for v in part)

    def check_all_used(self, doc: XmlFile) -> None:
        if self.values is not None and self.values.size > 1 and self.used != self.values.size:
            raise doc.error(
                doc.root,
                f"tau_max has {self.values.size} values for {self.used} actuated coordinates",
            )


def _read_links(doc: XmlFile, torques: _Torques) -> tuple[Link, ...]:
    links_el = _links_element(doc)
    links: list[Link] = []
    for k, el in enumerate(links_el, start=1):
        if el.tag != "link_rigid":
            raise doc.error(
                el, f"{_describe(el)}: unsupported link kind (cablecap reads <link_rigid>)"
            )
        links.append(_read_link(doc, el, k, links, torques))
    if not links:
        raise doc.error(links_el, "<links> holds no <link_rigid>")
    return tuple(links)


def _read_link(doc: XmlFile, el: Element, k: int, earlier: list[Link], torques: _Torques) -> Link:
    what = _describe(el)
    num = el.get("num")
    if num is None or num.strip() != str(k):
        raise doc.error(
            el,
            f"{what}: links must be numbered 1..n in file order; this is link {k} of the "
            f'file, so it needs num="{k}", got {num!r}',
        )
    name = el.get("name") or f"link {k}"
    joint = doc.child(el, "joint", what)
    jname = joint.get("type")
    if jname is None:
        raise doc.error(joint, f"{what}: <joint> has no type attribute")
    if jname not in JOINT_TYPES:
        raise doc.error(
            joint,
            f"{what}: joint type {jname!r} is not supported by cablecap "
            f"(supported: {', '.join(JOINT_TYPES)})",
        )
    axis = _read_axis(doc, joint, jname, what)
    dof = JOINT_TYPES[jname].dof
    tau: tuple[float, ...] | None = None
    if (joint.get("actuated") or "").strip().lower() == "true":
        tau = torques.take(doc, joint, what, dof)
    limits: dict[str, tuple[float, ...] | None] = {}
    for attr in ("q_min", "q_max"):
        text = joint.get(attr)
        limits[attr] = (
            None if text is None else doc.numbers(joint, text, dof, f"{what} <joint {attr}>")
        )
    phys = doc.child(el, "physical", what)
    mass = doc.number(phys, "mass", what)
    com = doc.vec3(phys, "com_location", what)
    inertia_el = doc.child(phys, "inertia", what)
    ref = inertia_el.get("ref")
    if ref != "com":
        raise doc.error(
            inertia_el,
            f"{what}: <inertia ref={ref!r}> is not supported: CASPR and cablecap take the "
            f'inertia about the centre of mass, ref="com"',
        )
    ixx, iyy, izz, ixy, ixz, iyz = (
        doc.number(inertia_el, tag, f"{what} <inertia>") for tag in _INERTIA_TAGS
    )
    inertia: Mat3 = ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
    parent_el = doc.child(el, "parent", what)
    parent = doc.integer(parent_el, "num", f"{what} <parent>")
    if not 0 <= parent < k:
        raise doc.error(
            parent_el,
            f"{what}: parent {parent} must be the base (0) or an earlier link (1..{k - 1})",
        )
    location = doc.vec3(parent_el, "location", f"{what} <parent>")

    def make(inertia: Mat3) -> Link:
        return Link(
            name,
            jname,
            parent=parent,
            location=location,
            mass=mass,
            com=com,
            inertia=inertia,
            q_min=limits["q_min"],
            q_max=limits["q_max"],
            axis=axis,
            tau_min=None if tau is None else tuple(-t for t in tau),
            tau_max=tau,
        )

    try:
        return make(inertia)
    except ModelError as first:
        # A planar CASPR model may give only the inertia its joints can excite (e.g.
        # KNTU_planar: Ixx = Iyy = 0, Izz = 0.1), which is not a physical 3-D inertia.
        try:
            axes = _rotation_axes(joint_type(jname, axis), parent, earlier)
        except ModelError:  # the joint itself is wrong (a zero axis): say the first error
            axes = None
        if axes is None or len(axes) > 1:
            raise doc.error(el, str(first)) from None
        completed = _lamina(inertia, axes)
        try:
            link = make(completed)
        except ModelError:
            raise doc.error(el, str(first)) from None
        about = "xyz"[next(iter(axes))] if axes else None
        warnings.warn(
            f"{doc.path}:{doc.line(el)}: {what}: inertia {[list(r) for r in inertia]} is not "
            f"a physical 3-D inertia; "
            + (
                f"the link only ever rotates about its {about} axis, so only I{about}{about} "
                f"matters: using the thin-lamina completion {[list(r) for r in completed]}"
                if about
                else "the link never rotates, so its inertia does not matter: using zero"
            )
            + ", which gives the same dynamics",
            CasprInertiaWarning,
            stacklevel=4,
        )
        return link


def _read_axis(doc: XmlFile, joint: Element, jname: str, what: str) -> Vec3 | None:
    """The ``axis`` attribute of an ``R_AXIS`` / ``P_AXIS`` joint (``None`` for the other
    types, which have no use for one; CASPR ignores it there too)."""
    if not JOINT_TYPES[jname].needs_axis:
        return None
    text = joint.get("axis")
    if text is None:
        raise doc.error(joint, f'{what}: joint {jname} needs an axis attribute, axis="x y z"')
    x, y, z = doc.numbers(joint, text, 3, f"{what} <joint axis>")
    norm = math.sqrt(x * x + y * y + z * z)
    if math.isfinite(norm) and norm > 0 and abs(norm - 1.0) > _AXIS_NORM_TOLERANCE:
        warnings.warn(
            f"{doc.path}:{doc.line(joint)}: {what}: joint axis {[x, y, z]} has length "
            f"{norm:.6g}; cablecap uses it normalized (a rotation needs a unit axis"
            + (", and the coordinate is then metres along it)" if jname == "P_AXIS" else ")"),
            CasprWarning,
            stacklevel=5,
        )
    return (x, y, z)


def _rotation_axes(jt: JointType, parent: int, earlier: list[Link]) -> set[int] | None:
    """Link-frame axes (0, 1, 2) about which a link with joint type ``jt`` and parent
    ``parent`` can rotate, when every rotational joint from the base to it turns about one
    and the same coordinate axis (then its body angular velocity stays along that axis);
    ``None`` when a joint turns about two or more axes (universal, spherical, spatial) or
    about an axis of its own (``R_AXIS``)."""
    axes: set[int] = set()
    types = [jt]
    k = parent
    while k > 0:
        types.append(earlier[k - 1].joint_type)
        k = earlier[k - 1].parent
    for t in types:
        if len(t.rotations) > 1 or OWN_AXIS in t.rotations:
            return None
        axes.update("xyz".index(a) for a in t.rotations)
    return axes


def _lamina(inertia: Mat3, axes: set[int]) -> Mat3:
    """The inertia of a thin lamina normal to the single axis in ``axes`` with the same
    moment about that axis (the other moments half of it, no products); zero if no axis.
    Only the moment about the rotation axis enters the dynamics of such a link."""
    if not axes:
        z = (0.0, 0.0, 0.0)
        return (z, z, z)
    a = next(iter(axes))
    moment = inertia[a][a]
    diag = [moment / 2.0] * 3
    diag[a] = moment
    return (
        (diag[0], 0.0, 0.0),
        (0.0, diag[1], 0.0),
        (0.0, 0.0, diag[2]),
    )


def _cable_sets(doc: XmlFile) -> list[Element]:
    root = doc.root
    if root.tag != "cables":
        raise doc.error(root, f"root element <{root.tag}> is not a CASPR cables file's <cables>")
    return root.findall("cable_set")


def _select_set(doc: XmlFile, cable_set: str | None) -> Element:
    sets = _cable_sets(doc)
    ids = [s.get("id", "") for s in sets]
    if not sets:
        raise doc.error(doc.root, "<cables> holds no <cable_set>")
    default = doc.root.get("default_cable_set")
    if cable_set is None:
        if default is None:
            if len(sets) == 1:
                return sets[0]
            raise doc.error(
                doc.root,
                f"<cables> names no default_cable_set; choose one of: {', '.join(ids)}",
            )
        cable_set, asked = default, "default cable set"
    else:
        asked = "cable set"
    found = [s for s in sets if s.get("id") == cable_set]
    if not found:
        raise doc.error(
            doc.root,
            f"{asked} {cable_set!r} not found; available cable sets: {', '.join(ids)}"
            + (f" (default {default!r})" if default else ""),
        )
    if len(found) > 1:
        raise doc.error(found[1], f"cable set id {cable_set!r} is defined more than once")
    return found[0]


def _read_cables(
    doc: XmlFile, set_el: Element, n_links: int
) -> tuple[tuple[Cable, ...], tuple[Spring, ...]]:
    """The cable set's cables and its passive springs, in file order."""
    set_id = set_el.get("id")
    cables: list[Cable] = []
    springs: list[Spring] = []
    # Per IDEAL_LIKE kind: how many cables, and the property tags ignored.
    simplified: dict[str, tuple[int, set[str]]] = {}
    for k, el in enumerate(set_el, start=1):
        what = _describe(el)
        if el.tag in _PASSIVE:
            springs.append(_read_spring(doc, el, k, n_links))
            continue
        if el.tag != "cable_ideal" and el.tag not in IDEAL_LIKE:
            raise doc.error(
                el,
                f"{what} in cable set {set_id!r}: cable kind <{el.tag}> is not supported "
                f"(cablecap reads <cable_ideal> and, as ideal cables with their force "
                f"bounds, <{'>, <'.join(IDEAL_LIKE)}>); choose another cable set "
                f"(cable_set=...)",
            )
        cable = _read_cable(doc, el, k, n_links)
        if el.tag in IDEAL_LIKE:
            props = doc.child(el, "properties", what)
            count, ignored = simplified.get(el.tag, (0, set()))
            ignored |= {p.tag for p in props if p.tag not in _IDEAL_PROPERTIES}
            simplified[el.tag] = (count + 1, ignored)
        cables.append(cable)
    if not cables:
        raise doc.error(set_el, f"cable set {set_id!r} holds no cable")
    screws = set_el.findall("*/attachments/screw_base_rotating_pulley")
    if screws:
        # A screw drum moves its outlet (and the pulley) along winch_vector by one groove
        # per turn, groove / (2 pi drum radius) per metre of cable; where the outlet starts
        # is a hardware reading in CASPR, not in the file.
        rates = sorted(
            {
                float(el.findtext("winch_groove_width", "nan"))
                / (2.0 * math.pi * float(el.findtext("winch_radius", "nan")))
                * 1e3
                for el in screws
            }
        )
        warnings.warn(
            f"{doc.path}:{doc.line(screws[0])}: cable set {set_id!r}: {len(screws)} "
            f"<screw_base_rotating_pulley> read as base rotating pulleys whose outlet stays "
            f"at constant_winch_point; its travel along winch_vector "
            f"({', '.join(f'{r:.3g}' for r in rates)} mm per metre of cable) is ignored",
            CasprWarning,
            stacklevel=3,
        )
    for tag, (count, ignored) in simplified.items():
        plural = "s" if count > 1 else ""
        warnings.warn(
            f"{doc.path}:{doc.line(set_el)}: cable set {set_id!r}: {count} <{tag}> "
            f"cable{plural} loaded as ideal cable{plural} with their force bounds; ignored: "
            f"{', '.join(sorted(ignored)) or 'nothing'} (stiffness does not change which "
            f"cable forces are available)",
            CasprWarning,
            stacklevel=3,
        )
    return _unique_names(doc, set_el, tuple(cables)), tuple(springs)


def _unique_names(doc: XmlFile, set_el: Element, cables: tuple[Cable, ...]) -> tuple[Cable, ...]:
    """The cables with duplicate names made unique as CASPR does it: the first keeps its
    name, the next ones become ``name#2``, ``name#3``, ... (skipping names already taken)."""
    taken = {c.name for c in cables}
    seen: dict[str, int] = {}
    out: list[Cable] = []
    renamed: list[str] = []
    for c in cables:
        count = seen.get(c.name, 0) + 1
        seen[c.name] = count
        if count == 1:
            out.append(c)
            continue
        k = count
        while f"{c.name}#{k}" in taken:
            k += 1
        new = f"{c.name}#{k}"
        taken.add(new)
        renamed.append(f"{c.name!r} -> {new!r}")
        out.append(replace(c, name=new))
    if renamed:
        warnings.warn(
            f"{doc.path}:{doc.line(set_el)}: cable set {set_el.get('id')!r}: duplicate "
            f"cable names made unique: {', '.join(renamed)}",
            CasprWarning,
            stacklevel=4,
        )
    return tuple(out)


def _read_spring(doc: XmlFile, el: Element, k: int, n_links: int) -> Spring:
    """A ``<cable_passive_linear_spring>``: stiffness ``<K>`` (N/m) and rest length
    ``<l0>`` (m) with its attachments (pulleys are not read for springs)."""
    what = _describe(el)
    name = el.get("name") or f"spring {k}"
    props = doc.child(el, "properties", what)
    stiffness = doc.number(props, "K", f"{what} <properties>")
    rest = doc.number(props, "l0", f"{what} <properties>")
    atts, pulley = _read_path(doc, el, what, n_links)
    if pulley is not None:
        raise doc.error(el, f"{what}: a passive spring over a pulley is not supported")
    spring: Spring = doc.build(el, lambda: Spring(name, tuple(atts), stiffness, rest))
    return spring


def _read_cable(doc: XmlFile, el: Element, k: int, n_links: int) -> Cable:
    what = _describe(el)
    name = el.get("name") or f"cable {k}"
    props = doc.child(el, "properties", what)
    f_min = doc.number(props, "force_min", f"{what} <properties>")
    f_max = doc.number(props, "force_max", f"{what} <properties>")
    atts, pulley = _read_path(doc, el, what, n_links)
    cable: Cable = doc.build(el, lambda: Cable(name, tuple(atts), f_min, f_max, pulley))
    return cable


def _read_path(
    doc: XmlFile, el: Element, what: str, n_links: int
) -> tuple[list[Attachment], Pulley | None]:
    """The ``<attachments>`` of a cable or spring element, and its pulley if it has one."""
    ref = el.get("attachment_reference")
    if ref not in ("com", "joint"):
        raise doc.error(el, f'{what}: attachment_reference must be "com" or "joint", got {ref!r}')
    atts_el = doc.child(el, "attachments", what)
    atts: list[Attachment] = []
    pulley: Pulley | None = None
    for j, a_el in enumerate(atts_el):
        if a_el.tag in _PULLEYS:
            if j > 0:
                raise doc.error(
                    a_el,
                    f"{what}: <{a_el.tag}> must be the cable's first attachment (a pulley on "
                    f"the base, where the cable enters), here it is attachment {j + 1}",
                )
            pulley = _read_pulley(doc, a_el, what)
            continue
        if a_el.tag.endswith("pulley"):
            raise doc.error(
                a_el,
                f"{what}: <{a_el.tag}> attachments are not supported (cablecap reads "
                f"<{'>, <'.join(_PULLEYS)}>); choose another cable set (cable_set=...)",
            )
        if a_el.tag != "attachment":
            raise doc.error(a_el, f"{what}: unexpected <{a_el.tag}> in <attachments>")
        link = doc.integer(a_el, "link", f"{what} <attachment>")
        if not 0 <= link <= n_links:
            raise doc.error(
                a_el,
                f"{what}: attached to link {link}, which does not exist (links are "
                f"0..{n_links}, 0 being the base)",
            )
        loc = doc.vec3(a_el, "location", f"{what} <attachment>")
        atts.append(Attachment(link, loc, "com" if ref == "com" else "joint"))
    return atts, pulley


def _read_pulley(doc: XmlFile, el: Element, what: str) -> Pulley:
    """A ``<base_rotating_pulley>`` (entry point ``fixed_location``, swivel axis
    ``cable_entry_vector``, ``pulley_radius``), or a ``<screw_base_rotating_pulley>`` read
    as one with its outlet fixed at ``constant_winch_point`` (with a warning)."""
    where = f"{what} <{el.tag}>"
    if el.tag == "base_rotating_pulley":
        location = doc.vec3(el, "fixed_location", where)
        axis = doc.vec3(el, "cable_entry_vector", where)
    else:
        location = doc.vec3(el, "constant_winch_point", where)
        axis = doc.vec3(el, "cable_pulley_entry_vector", where)
        # Read for the file's checks and the warning of _read_cables.
        doc.number(el, "winch_groove_width", where)
        doc.number(el, "winch_radius", where)
    radius = doc.number(el, "pulley_radius", where)
    pulley: Pulley = doc.build(el, lambda: Pulley(location, axis, radius))
    return pulley


def _paths(bodies_path: PathLike, cables_path: PathLike | None) -> tuple[Path, Path, str]:
    bodies = Path(bodies_path)
    stem = bodies.name
    base = stem[: -len("_bodies.xml")] if stem.lower().endswith("_bodies.xml") else None
    if cables_path is None:
        if base is None:
            raise LoadError(
                f"{bodies}: not named NAME_bodies.xml, so its cables file cannot be found; "
                f"pass cables_path"
            )
        cables = bodies.with_name(f"{base}_cables.xml")
    else:
        cables = Path(cables_path)
    return bodies, cables, base if base is not None else bodies.stem


def cable_set_ids(cables_path: PathLike) -> tuple[tuple[str, ...], str | None]:
    """The cable set ids of a CASPR cables file, in file order, and its default id."""
    doc = XmlFile(Path(cables_path))
    ids = tuple(s.get("id", "") for s in _cable_sets(doc))
    return ids, doc.root.get("default_cable_set")


def initial_pose(bodies_path: PathLike) -> np.ndarray:
    """The pose a CASPR bodies file starts in: every joint's ``q_initial``, in the order
    of the robot's coordinates (link by link).

    Returns
    -------
    q : ndarray, shape (d,)

    Raises
    ------
    LoadError : the bodies file cannot be read, a joint type is unknown, or a joint has no
        ``q_initial`` (CASPR requires one) or the wrong number of values.
    """
    doc = XmlFile(Path(bodies_path))
    values: list[float] = []
    # Only the joints are read (their types give each q_initial's length): the links'
    # validation, and its warnings, belong to load_caspr.
    for el in _links_element(doc):
        what = _describe(el)
        joint = doc.child(el, "joint", what)
        jname = joint.get("type")
        if jname not in JOINT_TYPES:
            raise doc.error(joint, f"{what}: joint type {jname!r} is not supported by cablecap")
        text = joint.get("q_initial")
        if text is None:
            raise doc.error(joint, f"{what}: <joint> has no q_initial attribute")
        values += doc.numbers(joint, text, JOINT_TYPES[jname].dof, f"{what} <joint q_initial>")
    return np.array(values, dtype=float)


def load_caspr(
    bodies_path: PathLike,
    cables_path: PathLike | None = None,
    *,
    cable_set: str | None = None,
    tau_max: float | Sequence[float] | None = None,
) -> Robot:
    """A robot from a CASPR bodies file and cables file.

    Parameters
    ----------
    bodies_path : the ``NAME_bodies.xml`` file.
    cables_path : the cables file; default: the sibling ``NAME_cables.xml``.
    cable_set : id of the ``<cable_set>`` to use; default: the file's
        ``default_cable_set`` (or its only set).
    tau_max : bounds of the joint actuators of a hybrid robot (joints with
        ``actuated="true"``), which CASPR files do not give: each actuated coordinate's
        generalised force in ``[-tau_max, tau_max]`` (N m or N), one number for all or
        one per actuated coordinate in file order. Required when a joint is actuated.

    Returns
    -------
    Robot named ``NAME``, gravity ``(0, 0, -9.81)``.

    Raises
    ------
    LoadError : a missing, malformed, hostile or unsupported file, naming the file, the
        line and the element (an unknown cable set lists the available ids).
    """
    bodies, cables_file, name = _paths(bodies_path, cables_path)
    bdoc = XmlFile(bodies)
    torques = _Torques(tau_max)
    links = _read_links(bdoc, torques)
    torques.check_all_used(bdoc)
    if cables_path is None and not cables_file.exists():
        raise LoadError(f"{bodies}: its cables file {cables_file} does not exist")
    cdoc = XmlFile(cables_file)
    set_el = _select_set(cdoc, cable_set)
    cables, springs = _read_cables(cdoc, set_el, len(links))
    try:
        return Robot(name, links, cables, gravity=CASPR_GRAVITY, springs=springs)
    except ModelError as e:
        raise LoadError(f"{bodies} + {cables_file} (cable set {set_el.get('id')!r}): {e}") from None
