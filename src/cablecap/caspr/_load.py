"""A CASPR model read whole: the bodies and cables files found, a cable set chosen, and the
robot built and validated, with its initial pose."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._errors import LoadError, ModelError
from .._xml import XmlFile, describe
from ..joints import JOINT_TYPES
from ..model import Robot
from ._cables import cable_sets, read_cables, select_set
from ._links import Torques, links_element, read_links
from ._vocabulary import (
    CASPR_GRAVITY,
    PathLike,
)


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
    ids = tuple(s.get("id", "") for s in cable_sets(doc))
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
    for el in links_element(doc):
        what = describe(el)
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
        one per actuated coordinate in file order. Default: unbounded actuators
        (``tau_min = -inf``, ``tau_max = inf``, CASPR's meaning).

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
    torques = Torques(tau_max)
    links = read_links(bdoc, torques)
    torques.check_all_used(bdoc)
    if cables_path is None and not cables_file.exists():
        raise LoadError(f"{bodies}: its cables file {cables_file} does not exist")
    cdoc = XmlFile(cables_file)
    set_el = select_set(cdoc, cable_set)
    cables, springs = read_cables(cdoc, set_el, len(links))
    try:
        return Robot(name, links, cables, gravity=CASPR_GRAVITY, springs=springs)
    except ModelError as e:
        raise LoadError(f"{bodies} + {cables_file} (cable set {set_el.get('id')!r}): {e}") from None
