"""The cables of a CASPR cables file: its cable sets, each cable's attachments, pulleys and
bounds, passive springs, and names made unique."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from xml.etree.ElementTree import Element

from .._stiffness import CableStiffness, FlexureVSD, SeriesSpring, TorsionVSD
from .._xml import XmlFile, describe
from ..model import Attachment, Cable, Pulley, Spring
from ._vocabulary import (
    IDEAL_LIKE,
    IDEAL_PROPERTIES,
    PASSIVE,
    PULLEYS,
    STIFFNESS_PROPERTIES,
    CasprWarning,
)


def cable_sets(doc: XmlFile) -> list[Element]:
    root = doc.root
    if root.tag != "cables":
        raise doc.error(root, f"root element <{root.tag}> is not a CASPR cables file's <cables>")
    return root.findall("cable_set")


def select_set(doc: XmlFile, cable_set: str | None) -> Element:
    sets = cable_sets(doc)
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


def read_cables(
    doc: XmlFile, set_el: Element, n_links: int
) -> tuple[tuple[Cable, ...], tuple[Spring, ...]]:
    """The cable set's cables and its passive springs, in file order."""
    set_id = set_el.get("id")
    cables: list[Cable] = []
    springs: list[Spring] = []
    # Per IDEAL_LIKE kind: how many cables, and the property tags ignored.
    simplified: dict[str, tuple[int, set[str]]] = {}
    for k, el in enumerate(set_el, start=1):
        what = describe(el)
        if el.tag in PASSIVE:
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
        props = doc.child(el, "properties", what)
        read = IDEAL_PROPERTIES + STIFFNESS_PROPERTIES.get(el.tag, ())
        ignored = {p.tag for p in props if p.tag not in read}
        if ignored:
            count, before = simplified.get(el.tag, (0, set()))
            simplified[el.tag] = (count + 1, before | ignored)
        cables.append(cable)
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
            f"cable{plural} with properties cablecap does not read, ignored: "
            f"{', '.join(sorted(ignored))}",
            CasprWarning,
            stacklevel=3,
        )
    return unique_names(doc, set_el, tuple(cables)), tuple(springs)


def unique_names(doc: XmlFile, set_el: Element, cables: tuple[Cable, ...]) -> tuple[Cable, ...]:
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


def _read_common(
    doc: XmlFile, el: Element, default: str, n_links: int
) -> tuple[str, str, Element, list[Attachment], Pulley | None]:
    """What every cable-like element has: its description for messages, its name
    (``default`` when it has none), its ``<properties>`` and its path."""
    what = describe(el)
    props = doc.child(el, "properties", what)
    atts, pulley = _read_path(doc, el, what, n_links)
    return what, el.get("name") or default, props, atts, pulley


def _read_spring(doc: XmlFile, el: Element, k: int, n_links: int) -> Spring:
    """A ``<cable_passive_linear_spring>``: stiffness ``<K>`` (N/m) and rest length
    ``<l0>`` (m) with its attachments (pulleys are not read for springs)."""
    what, name, props, atts, pulley = _read_common(doc, el, f"spring {k}", n_links)
    stiffness = doc.number(props, "K", f"{what} <properties>")
    rest = doc.number(props, "l0", f"{what} <properties>")
    if pulley is not None:
        raise doc.error(el, f"{what}: a passive spring over a pulley is not supported")
    spring: Spring = doc.build(el, lambda: Spring(name, tuple(atts), stiffness, rest))
    return spring


def _read_cable(doc: XmlFile, el: Element, k: int, n_links: int) -> Cable:
    what, name, props, atts, pulley = _read_common(doc, el, f"cable {k}", n_links)
    where = f"{what} <properties>"
    f_min = doc.number(props, "force_min", where)
    f_max = doc.number(props, "force_max", where)
    diameter = doc.number(props, "diameter", where) if props.find("diameter") is not None else 0.0
    law = _read_stiffness(doc, el, props, where)
    cable: Cable = doc.build(
        el, lambda: Cable(name, tuple(atts), f_min, f_max, pulley, diameter, law)
    )
    return cable


def _read_stiffness(doc: XmlFile, el: Element, props: Element, where: str) -> CableStiffness | None:
    """The stiffness law of a stiff cable kind from its properties (CASPR's names), None
    for an ideal cable."""
    if el.tag == "cable_linear_spring":
        k = doc.number(props, "K", where)
        return doc.build(el, lambda: SeriesSpring(k))
    if el.tag not in ("cable_vsd_flexure_linear", "cable_vsd_torsion_spring"):
        return None
    k_cable = doc.number(props, "K_cable", where)
    if el.tag == "cable_vsd_flexure_linear":
        text, found = doc.text(props, "vsd_force_deformation_relation", where)
        a, b, c = doc.numbers(found, text, 3, f"{where} <vsd_force_deformation_relation>")
        return doc.build(el, lambda: FlexureVSD(k_cable, a, b, c))
    n = doc.number(props, "num_torsion_springs", where)
    k = doc.number(props, "torsion_spring_stiffness", where)
    d = doc.number(props, "torsion_spring_length", where)
    return doc.build(el, lambda: TorsionVSD(k_cable, n, k, d))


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
        if a_el.tag in PULLEYS:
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
                f"<{'>, <'.join(PULLEYS)}>); choose another cable set (cable_set=...)",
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
        # Read for the file's checks and the warning of read_cables.
        doc.number(el, "winch_groove_width", where)
        doc.number(el, "winch_radius", where)
    radius = doc.number(el, "pulley_radius", where)
    pulley: Pulley = doc.build(el, lambda: Pulley(location, axis, radius))
    return pulley
