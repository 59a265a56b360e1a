"""The links of a CASPR bodies file: joints, axes, masses and inertias (completed where the
file gives only what its joints can excite), and the joint actuators' bounds."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from xml.etree.ElementTree import Element

import numpy as np

from .._errors import InertiaWarning, ModelError
from .._values import Vec3
from .._xml import XmlFile, describe
from ..joints import JOINT_TYPES, OWN_AXIS, JointType, joint_type
from ..model import Link, Mat3
from ._vocabulary import (
    AXIS_NORM_TOLERANCE,
    INERTIA_TAGS,
    CasprInertiaWarning,
    CasprWarning,
)


def links_element(doc: XmlFile) -> Element:
    root = doc.root
    if root.tag == "bodies_system":
        return doc.child(root, "links", "<bodies_system>")
    if root.tag == "links":  # older CASPR files have <links> as their root
        return root
    raise doc.error(root, f"root element <{root.tag}> is not a CASPR bodies file's <bodies_system>")


class Torques:
    """Actuator bounds for the actuated joints, handed out in file order: ``tau_max`` is
    one number for every actuated coordinate or one per actuated coordinate (``None``: the
    caller gave none, and every actuator is unbounded, ``tau_max = inf``, as in CASPR,
    whose files give actuated joints no bounds)."""

    def __init__(self, tau_max: float | Sequence[float] | None) -> None:
        self.values = None if tau_max is None else np.atleast_1d(np.asarray(tau_max, float))
        self.used = 0

    def take(self, doc: XmlFile, joint: Element, what: str, dof: int) -> tuple[float, ...]:
        jname = joint.get("type")
        if self.values is None:
            return (math.inf,) * dof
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


def read_links(doc: XmlFile, torques: Torques) -> tuple[Link, ...]:
    links_el = links_element(doc)
    links: list[Link] = []
    for k, el in enumerate(links_el, start=1):
        if el.tag != "link_rigid":
            raise doc.error(
                el, f"{describe(el)}: unsupported link kind (cablecap reads <link_rigid>)"
            )
        links.append(_read_link(doc, el, k, links, torques))
    if not links:
        raise doc.error(links_el, "<links> holds no <link_rigid>")
    return tuple(links)


def _read_link(doc: XmlFile, el: Element, k: int, earlier: list[Link], torques: Torques) -> Link:
    what = describe(el)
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
        doc.number(inertia_el, tag, f"{what} <inertia>") for tag in INERTIA_TAGS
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
        # A non-physical inertia is first an error here, to try the completion below.
        with warnings.catch_warnings():
            warnings.simplefilter("error", InertiaWarning)
            return make(inertia)
    except ModelError as e:
        raise doc.error(el, str(e)) from None
    except InertiaWarning:
        pass
    # A planar CASPR model may give only the inertia its joints can excite (e.g.
    # KNTU_planar: Ixx = Iyy = 0, Izz = 0.1), which is not a physical 3-D inertia.
    try:
        axes = _rotation_axes(joint_type(jname, axis), parent, earlier)
    except ModelError:  # the joint itself is wrong (a zero axis): say the first error
        axes = None
    if axes is None or len(axes) > 1:
        # CASPR computes with it, and so does cablecap, with a warning naming the file
        # and line (strict loading refuses it there).
        return doc.build(el, lambda: make(inertia))
    completed = _lamina(inertia, axes)
    link = doc.build(el, lambda: make(completed))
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
    if math.isfinite(norm) and norm > 0 and abs(norm - 1.0) > AXIS_NORM_TOLERANCE:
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
