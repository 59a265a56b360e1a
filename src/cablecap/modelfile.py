"""Robot model files: cablecap's own TOML format, and one :func:`load` for every format.

- :func:`load` reads a ``.toml`` model file, a CASPR pair given by either of its files
  (``NAME_bodies.xml`` or ``NAME_cables.xml``, see :mod:`cablecap.caspr`) or a WireX
  ``.wcrfx`` file (:mod:`cablecap.wirex`), and can override the force bounds and gravity.
- :func:`save` writes a robot as TOML; ``load(save(robot, path)) == robot`` exactly.

The TOML layout (units: m, kg, kg m^2, N, rad, m/s^2; ``examples/two_link_planar.toml``
explains every key)::

    name = "two-link planar"
    gravity = [0.0, 0.0, -9.81]
    coordinates = ["q1", "q2"]   # optional: names of the coordinates
    periodic = [true, true]      # optional: which coordinates wrap around

    [[links]]                    # one table per link, numbered 1, 2, ... in file order
    name = "link 1"
    joint = "R_Y"                # a joint type of cablecap.joints.JOINT_TYPES
    parent = 0                   # 0 = the base, else an earlier link's number
    location = [0.0, 0.0, 0.0]   # joint position in the parent's joint frame
    mass = 1.0
    com = [0.0, 0.0, 0.5]        # centre of mass in this link's joint frame
    inertia = [[0.0833, 0.0, 0.0], [0.0, 0.0833, 0.0], [0.0, 0.0, 0.0]]  # about the com
    q_min = [-3.14]              # optional joint limits, one per joint coordinate
    q_max = [3.14]
    # axis = [0.0, 1.0, 0.0]     # R_AXIS / P_AXIS only (required there): the axis the
                                 # link turns about / slides along, parent's joint frame
    # tau_min = [-5.0]           # optional, both or neither: an actuated joint (hybrid
    # tau_max = [5.0]            # robot), its actuator's force per coordinate, N m or N;
                                 # -inf and inf: an unbounded actuator
    # shapes = [                 # optional: collision shapes in this link's joint frame
    #     { type = "box", center = [0.0, 0.0, 0.0], size = [0.3, 0.2, 0.1] },
    # ]

    [[cables]]
    name = "cable 1"
    f_min = 0.0
    f_max = 250.0
    attachments = [              # the cable's path, in order; reference: "joint" (default)
        { link = 0, location = [-0.5, 0.0, 0.0] },          # or "com"
        { link = 1, location = [-0.1, 0.0, 0.3], reference = "com" },
    ]
    # diameter = 0.004           # optional (default 0): the cable's thickness, m
    # stiffness = { type = "series_spring", k = 2.0e4 }  # optional (cablecap.stiffness)
    # pulley = { location = [...], axis = [...], radius = 0.02 }  # optional: the cable
    #   enters a swivelling base pulley at location along axis, wraps it, then runs to
    #   its first attachment (cablecap.model.Pulley); one attachment is then enough

    [[springs]]                  # optional: passive springs (cablecap.model.Spring),
    name = "spring 1"            # tension stiffness (l - rest_length), N
    stiffness = 50.0             # N/m
    rest_length = 0.4            # m
    attachments = [              # as a cable's
        { link = 0, location = [0.0, 0.0, 1.0] },
        { link = 1, location = [0.0, 0.0, 0.3] },
    ]

    [[obstacles]]                # optional: the environment's shapes, world frame
    type = "half_space"          # a floor: free where the normal points
    point = [0.0, 0.0, 0.0]
    normal = [0.0, 0.0, 1.0]

A shape is a table with ``type`` and its fields (:mod:`cablecap.shapes`): ``sphere``
(``center``, ``radius``), ``capsule`` and ``cylinder`` (``a``, ``b``, ``radius``), ``box``
(``center``, ``size`` the full edge lengths, optional ``rotation`` a 3x3 matrix),
``convex_mesh`` (``vertices``, a list of points; :func:`cablecap.load_mesh` reads STL/OBJ)
and ``half_space`` (``point``, ``normal``; obstacles only).

``inertia`` may also be three numbers, the principal moments ``[Ixx, Iyy, Izz]`` (a
diagonal matrix); a one-coordinate joint's ``q_min`` / ``q_max`` may be a plain number.
Unknown keys are refused (a typo must not pass silently), and so are missing ones, and
so are duplicate link or cable names (a CASPR file's duplicate cable names are made
unique by its loader instead, as CASPR does).
"""

from __future__ import annotations

import difflib
import os
import re
import tomllib
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from ._errors import InputError, LoadError, ModelError, ModelWarning
from ._shapefile import read_shape, read_stiffness, shape_table, stiffness_table
from .caspr import load_caspr
from .model import Attachment, Cable, Link, Pulley, Robot, Spring
from .wirex import load_wirex

__all__ = ["dumps", "load", "load_toml", "save"]

PathLike = str | os.PathLike[str]

_TOP_KEYS = (
    "name",
    "gravity",
    "coordinates",
    "periodic",
    "links",
    "cables",
    "springs",
    "obstacles",
)
#: A robot moved by its joint actuators alone has no ``[[cables]]`` tables.
_TOP_REQUIRED = ("name", "gravity", "links")
_LINK_KEYS = (
    "name",
    "joint",
    "parent",
    "location",
    "mass",
    "com",
    "inertia",
    "q_min",
    "q_max",
    "axis",
    "tau_min",
    "tau_max",
    "shapes",
)
_LINK_REQUIRED = ("name", "joint", "parent", "location", "mass", "com", "inertia")
_CABLE_KEYS = ("name", "f_min", "f_max", "attachments", "pulley", "diameter", "stiffness")
_CABLE_REQUIRED = ("name", "f_min", "f_max", "attachments")
_PULLEY_KEYS = ("location", "axis", "radius")
_SPRING_KEYS = ("name", "stiffness", "rest_length", "attachments")
_ATTACHMENT_KEYS = ("link", "location", "reference")
_ATTACHMENT_REQUIRED = ("link", "location")

_HEADER = (
    "# cablecap robot model (TOML). Units: m, kg, kg m^2, N, rad, m/s^2.\n"
    "# Links are numbered 1, 2, ... in file order (0 is the base); locations are in the\n"
    "# parent's joint frame, com and attachments in the link's joint frame (attachments\n"
    '# with reference = "com": relative to the centre of mass); inertia about the com.\n'
)


# --------------------------------------------------------------------------- load


def load(
    path: PathLike,
    *,
    cable_set: str | None = None,
    f_min: float | Sequence[float] | None = None,
    f_max: float | Sequence[float] | None = None,
    gravity: Sequence[float] | None = None,
    tau_max: float | Sequence[float] | None = None,
    strict: bool = False,
) -> Robot:
    """A robot from a model file, with optional overrides.

    Parameters
    ----------
    path : a ``.toml`` model file (:func:`save`'s format), a CASPR ``NAME_bodies.xml``
        or ``NAME_cables.xml`` (the other file of the pair is found next to it), or a
        WireX ``.wcrfx`` file (:func:`cablecap.wirex.load_wirex`, point cables).
    cable_set : CASPR only: the id of the cable set (default: the file's default set).
    f_min, f_max : new force bounds, N: a number for all cables or one per cable (a WireX
        file without a usable maximum cable force needs ``f_max``).
    gravity : a new gravity vector, m/s^2.
    tau_max : joint actuator bounds of a hybrid robot, each actuated coordinate's force in
        ``[-tau_max, tau_max]`` (N m or N): a number for all or one per actuated
        coordinate. Without it a CASPR file's actuated joints (which it gives no bounds)
        are unbounded, and a TOML file's keep their bounds.
    strict : refuse a model that loads only with a :class:`cablecap.ModelWarning` (a
        non-physical inertia, say) instead of computing it as given with the warning.

    Raises
    ------
    LoadError : the file is missing, malformed, hostile or not a model file, or (with
        ``strict``) gives a model warning; the message names the file, the line when
        known, and the culprit.
    """
    with warnings.catch_warnings():
        if strict:
            warnings.simplefilter("error", ModelWarning)
        try:
            return _load(
                Path(path), cable_set, f_min=f_min, f_max=f_max, gravity=gravity, tau_max=tau_max
            )
        except ModelWarning as w:  # a file whose readers give no line (TOML)
            raise LoadError(f"{path}: {w} (strict loading refuses it)") from None


def _load(
    p: Path,
    cable_set: str | None,
    *,
    f_min: float | Sequence[float] | None,
    f_max: float | Sequence[float] | None,
    gravity: Sequence[float] | None,
    tau_max: float | Sequence[float] | None,
) -> Robot:
    lname = p.name.lower()
    if lname.endswith(".toml"):
        if cable_set is not None:
            raise LoadError(f"{p}: cable_set={cable_set!r} applies to CASPR files only")
        robot = load_toml(p)
        if tau_max is not None:
            robot = _with_tau_max(robot, tau_max, p)
    elif lname.endswith("_bodies.xml"):
        robot = load_caspr(p, cable_set=cable_set, tau_max=tau_max)
    elif lname.endswith("_cables.xml"):
        bodies = p.with_name(p.name[: -len("_cables.xml")] + "_bodies.xml")
        if not bodies.exists():
            raise LoadError(f"{p}: its bodies file {bodies} does not exist")
        robot = load_caspr(bodies, p, cable_set=cable_set, tau_max=tau_max)
    elif lname.endswith(".wcrfx"):
        for name, value in (("cable_set", cable_set), ("tau_max", tau_max)):
            if value is not None:
                raise LoadError(f"{p}: {name}={value!r} does not apply to WireX files")
        # The bounds go to the loader: a file without a usable f_max needs them there.
        return _overridden(p, load_wirex(p, f_min=f_min, f_max=f_max), None, None, gravity)
    elif lname.endswith(".xml"):
        raise LoadError(
            f"{p}: an XML model must be a CASPR pair, NAME_bodies.xml + NAME_cables.xml"
        )
    else:
        raise LoadError(
            f"{p}: unknown model file type (expected .toml, NAME_bodies.xml, NAME_cables.xml "
            f"or .wcrfx)"
        )
    return _overridden(p, robot, f_min, f_max, gravity)


def _overridden(
    p: Path,
    robot: Robot,
    f_min: float | Sequence[float] | None,
    f_max: float | Sequence[float] | None,
    gravity: Sequence[float] | None,
) -> Robot:
    """``robot`` with the overrides of :func:`load` applied."""
    try:
        if f_min is not None or f_max is not None:
            robot = robot.with_force_bounds(f_min, f_max)
        if gravity is not None:
            robot = robot.with_gravity(gravity)
    except ModelError as e:
        raise LoadError(f"{p}: override: {e}") from None
    return robot


def _with_tau_max(robot: Robot, tau_max: float | Sequence[float], p: Path) -> Robot:
    """``robot`` with its joint actuators' bounds replaced by ``+-tau_max``."""
    n = len(robot.joint_actuators)
    values = np.atleast_1d(np.asarray(tau_max, dtype=float))
    if n == 0 or values.size not in (1, n):
        raise LoadError(
            f"{p}: override: tau_max needs 1 or {n} values (one per actuated coordinate), "
            f"got {values.size}" + ("; the robot has no actuated joint" if n == 0 else "")
        )
    values = np.broadcast_to(values, (n,))
    links, k = [], 0
    try:
        for lk in robot.links:
            if lk.actuated:
                dof = lk.joint_type.dof
                part = tuple(float(v) for v in values[k : k + dof])
                k += dof
                lk = replace(lk, tau_min=tuple(-v for v in part), tau_max=part)
            links.append(lk)
        return replace(robot, links=tuple(links))
    except ModelError as e:
        raise LoadError(f"{p}: override: {e}") from None


def _toml_error_line(message: str) -> int | None:
    m = re.search(r"\(at line (\d+), column \d+\)", message)
    return int(m.group(1)) if m else None


def load_toml(path: PathLike) -> Robot:
    """A robot from a TOML model file (see the module docstring for the layout)."""
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8-sig")
    except OSError as e:
        raise LoadError(f"{p}: cannot read the file: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise LoadError(f"{p}: not UTF-8 text: {e}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        line = _toml_error_line(str(e))
        raise LoadError(f"{p}{f':{line}' if line else ''}: malformed TOML: {e}") from None
    return _Reader(p, text).robot(data)


class _Reader:
    """Turns the parsed TOML document into a Robot, naming the culprit on every error."""

    def __init__(self, path: Path, text: str) -> None:
        self.path = path
        self.lines = text.splitlines()

    def error(self, msg: str, key: str | None = None) -> LoadError:
        line = self._line_of_key(key) if key is not None else None
        return LoadError(f"{self.path}{f':{line}' if line else ''}: {msg}")

    def _line_of_key(self, key: str) -> int | None:
        """The line assigning ``key``, when exactly one line does (best effort)."""
        pat = re.compile(rf"(^|[{{,\s])(\"{re.escape(key)}\"|{re.escape(key)})\s*=")
        hits = [k for k, s in enumerate(self.lines, 1) if pat.search(s.split("#")[0])]
        return hits[0] if len(hits) == 1 else None

    def check_keys(
        self, table: object, known: Sequence[str], required: Sequence[str], what: str
    ) -> Mapping[str, Any]:
        if not isinstance(table, Mapping):
            raise self.error(f"{what}: expected a table, got {table!r}")
        for key in table:
            if key not in known:
                close = difflib.get_close_matches(key, known, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise self.error(
                    f"{what}: unknown key {key!r}{hint} (known keys: {', '.join(known)})", key
                )
        for key in required:
            if key not in table:
                raise self.error(f"{what}: missing required key {key!r}")
        return table

    # Value checks -------------------------------------------------------------------

    def string(self, v: object, what: str) -> str:
        if not isinstance(v, str):
            raise self.error(f"{what}: expected a string, got {v!r}")
        return v

    def integer(self, v: object, what: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(f"{what}: expected an integer, got {v!r}")
        return v

    def number(self, v: object, what: str) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.error(f"{what}: expected a number, got {v!r}")
        return float(v)

    def numbers(self, v: object, n: int | None, what: str) -> tuple[float, ...]:
        if not isinstance(v, list) or (n is not None and len(v) != n):
            count = f"{n} numbers" if n is not None else "a list of numbers"
            raise self.error(f"{what}: expected {count}, got {v!r}")
        return tuple(self.number(x, what) for x in v)

    def vec3(self, v: object, what: str) -> tuple[float, float, float]:
        x, y, z = self.numbers(v, 3, what)
        return (x, y, z)

    def inertia(self, v: object, what: str) -> tuple[tuple[float, ...], ...]:
        if isinstance(v, list) and len(v) == 3 and all(isinstance(r, list) for r in v):
            return tuple(self.numbers(r, 3, what) for r in v)
        if isinstance(v, list) and len(v) == 3:
            ixx, iyy, izz = self.numbers(v, 3, what)
            return ((ixx, 0.0, 0.0), (0.0, iyy, 0.0), (0.0, 0.0, izz))
        raise self.error(
            f"{what}: expected a 3x3 matrix [[..], [..], [..]] or 3 principal moments, got {v!r}"
        )

    def limits(self, v: object, what: str) -> tuple[float, ...]:
        if isinstance(v, int | float) and not isinstance(v, bool):
            return (float(v),)
        return self.numbers(v, None, what)

    def array_of_tables(self, v: object, key: str) -> list[object]:
        if not isinstance(v, list) or not v:
            raise self.error(
                f"{key!r} must be a non-empty array of tables ([[{key}]] sections), got {v!r}"
            )
        return v

    # Building -------------------------------------------------------------------------

    def robot(self, data: Mapping[str, Any]) -> Robot:
        top = self.check_keys(data, _TOP_KEYS, _TOP_REQUIRED, "top level")
        name = self.string(top["name"], "name")
        gravity = self.vec3(top["gravity"], "gravity")
        links = tuple(
            self.link(t, k)
            for k, t in enumerate(self.array_of_tables(top["links"], "links"), start=1)
        )
        cables = tuple(
            self.cable(t, k)
            for k, t in enumerate(
                self.array_of_tables(top["cables"], "cables") if "cables" in top else [],
                start=1,
            )
        )
        springs = tuple(
            self.spring(t, k)
            for k, t in enumerate(
                self.array_of_tables(top["springs"], "springs") if "springs" in top else [],
                start=1,
            )
        )
        coordinates: tuple[str, ...] = ()
        if "coordinates" in top:
            c = top["coordinates"]
            if not isinstance(c, list):
                raise self.error(f"coordinates: expected a list of strings, got {c!r}")
            coordinates = tuple(self.string(x, "coordinates") for x in c)
        periodic: tuple[bool, ...] = ()
        if "periodic" in top:
            per = top["periodic"]
            if not isinstance(per, list) or not all(isinstance(x, bool) for x in per):
                raise self.error(f"periodic: expected a list of true/false, got {per!r}")
            periodic = tuple(per)
        obstacles = tuple(
            self.shape(t, f"obstacle {k}")
            for k, t in enumerate(
                self.array_of_tables(top["obstacles"], "obstacles") if "obstacles" in top else []
            )
        )
        try:
            return Robot(
                name, links, cables, gravity, None, coordinates, periodic, springs, obstacles
            )
        except ModelError as e:
            raise self.error(str(e)) from None

    def shape(self, table: object, label: str) -> Any:
        """A shape from its table (``type`` and the type's fields)."""
        return read_shape(self, table, label)

    def spring(self, table: object, k: int) -> Spring:
        label = f"spring {k}"
        if isinstance(table, Mapping) and isinstance(table.get("name"), str):
            label = f"spring {k} ({table['name']!r})"
        t = self.check_keys(table, _SPRING_KEYS, _SPRING_KEYS, label)
        try:
            return Spring(
                self.string(t["name"], f"{label} name"),
                self.attachments(t["attachments"], label),
                self.number(t["stiffness"], f"{label} stiffness"),
                self.number(t["rest_length"], f"{label} rest_length"),
            )
        except ModelError as e:
            raise self.error(f"{label}: {e}") from None

    def attachments(self, atts: object, label: str) -> tuple[Attachment, ...]:
        if not isinstance(atts, list):
            raise self.error(f"{label} attachments: expected a list of tables, got {atts!r}")
        attachments = []
        for j, a in enumerate(atts):
            what = f"{label} attachment {j}"
            at = self.check_keys(a, _ATTACHMENT_KEYS, _ATTACHMENT_REQUIRED, what)
            ref = self.string(at.get("reference", "joint"), f"{what} reference")
            if ref not in ("joint", "com"):
                raise self.error(f'{what}: reference must be "joint" or "com", got {ref!r}')
            attachments.append(
                Attachment(
                    self.integer(at["link"], f"{what} link"),
                    self.vec3(at["location"], f"{what} location"),
                    "com" if ref == "com" else "joint",
                )
            )
        return tuple(attachments)

    def link(self, table: object, k: int) -> Link:
        label = f"link {k}"
        if isinstance(table, Mapping) and isinstance(table.get("name"), str):
            label = f"link {k} ({table['name']!r})"
        t = self.check_keys(table, _LINK_KEYS, _LINK_REQUIRED, label)
        q_lim = {
            key: self.limits(t[key], f"{label} {key}") if key in t else None
            for key in ("q_min", "q_max")
        }
        try:
            return Link(
                self.string(t["name"], f"{label} name"),
                self.string(t["joint"], f"{label} joint"),
                parent=self.integer(t["parent"], f"{label} parent"),
                location=self.vec3(t["location"], f"{label} location"),
                mass=self.number(t["mass"], f"{label} mass"),
                com=self.vec3(t["com"], f"{label} com"),
                inertia=self.inertia(t["inertia"], f"{label} inertia"),  # type: ignore[arg-type]
                q_min=q_lim["q_min"],
                q_max=q_lim["q_max"],
                axis=self.vec3(t["axis"], f"{label} axis") if "axis" in t else None,
                tau_min=self.limits(t["tau_min"], f"{label} tau_min") if "tau_min" in t else None,
                tau_max=self.limits(t["tau_max"], f"{label} tau_max") if "tau_max" in t else None,
                shapes=self.shapes(t.get("shapes", []), label),
            )
        except ModelError as e:
            raise self.error(f"{label}: {e}") from None

    def shapes(self, v: object, label: str) -> tuple[Any, ...]:
        if not isinstance(v, list):
            raise self.error(f"{label} shapes: expected a list of tables, got {v!r}")
        return tuple(self.shape(t, f"{label} shape {j}") for j, t in enumerate(v))

    def cable(self, table: object, k: int) -> Cable:
        label = f"cable {k}"
        if isinstance(table, Mapping) and isinstance(table.get("name"), str):
            label = f"cable {k} ({table['name']!r})"
        t = self.check_keys(table, _CABLE_KEYS, _CABLE_REQUIRED, label)
        attachments = self.attachments(t["attachments"], label)
        pulley = None
        if "pulley" in t:
            what = f"{label} pulley"
            pt = self.check_keys(t["pulley"], _PULLEY_KEYS, _PULLEY_KEYS, what)
            try:
                pulley = Pulley(
                    self.vec3(pt["location"], f"{what} location"),
                    self.vec3(pt["axis"], f"{what} axis"),
                    self.number(pt["radius"], f"{what} radius"),
                )
            except ModelError as e:
                raise self.error(f"{label}: {e}") from None
        law = (
            read_stiffness(self, t["stiffness"], f"{label} stiffness") if "stiffness" in t else None
        )
        try:
            return Cable(
                self.string(t["name"], f"{label} name"),
                attachments,
                self.number(t["f_min"], f"{label} f_min"),
                self.number(t["f_max"], f"{label} f_max"),
                pulley,
                self.number(t.get("diameter", 0.0), f"{label} diameter"),
                law,
            )
        except ModelError as e:
            raise self.error(f"{label}: {e}") from None


# --------------------------------------------------------------------------- save


def _lit(v: object) -> str:
    """A TOML literal for a scalar (string, bool, int, float), formatted by tomli_w."""
    return tomli_w.dumps({"v": v})[len("v = ") : -1]


def _arr(values: Sequence[object]) -> str:
    return "[" + ", ".join(_arr(x) if isinstance(x, list) else _lit(x) for x in values) + "]"


def _inline(table: Mapping[str, object]) -> str:
    parts = [
        f"{k} = {_arr(v) if isinstance(v, list | tuple) else _lit(v)}" for k, v in table.items()
    ]
    return "{ " + ", ".join(parts) + " }"


def _document(robot: Robot) -> dict[str, Any]:
    """The robot as the TOML document's data (plain lists, floats, ints, strings)."""
    doc: dict[str, Any] = {"name": robot.name, "gravity": list(robot.gravity)}
    defaults = Robot(robot.name, robot.links, robot.cables, robot.gravity)
    if robot.coordinates != defaults.coordinates:
        doc["coordinates"] = list(robot.coordinates)
    if robot.periodic != defaults.periodic:
        doc["periodic"] = list(robot.periodic)
    links = []
    for lk in robot.links:
        t: dict[str, Any] = {
            "name": lk.name,
            "joint": lk.joint,
            "parent": lk.parent,
            "location": list(lk.location),
            "mass": lk.mass,
            "com": list(lk.com),
            "inertia": [list(r) for r in lk.inertia],
        }
        if lk.q_min is not None:
            t["q_min"] = list(lk.q_min)
        if lk.q_max is not None:
            t["q_max"] = list(lk.q_max)
        if lk.axis is not None:
            t["axis"] = list(lk.axis)
        if lk.tau_min is not None and lk.tau_max is not None:
            t["tau_min"] = list(lk.tau_min)
            t["tau_max"] = list(lk.tau_max)
        if lk.shapes:
            t["shapes"] = [shape_table(sh) for sh in lk.shapes]
        links.append(t)
    doc["links"] = links
    cables = []
    for c in robot.cables:
        atts = _attachments(c.attachments)
        ct: dict[str, Any] = {"name": c.name, "f_min": c.f_min, "f_max": c.f_max}
        if c.diameter:
            ct["diameter"] = c.diameter
        if c.stiffness is not None:
            ct["stiffness"] = stiffness_table(c.stiffness)
        if c.pulley is not None:
            p = c.pulley
            ct["pulley"] = {
                "location": list(p.location),
                "axis": list(p.axis),
                "radius": p.radius,
            }
        ct["attachments"] = atts
        cables.append(ct)
    if cables:
        doc["cables"] = cables
    if robot.springs:
        doc["springs"] = [
            {
                "name": sp.name,
                "stiffness": sp.stiffness,
                "rest_length": sp.rest_length,
                "attachments": _attachments(sp.attachments),
            }
            for sp in robot.springs
        ]
    if robot.obstacles:
        doc["obstacles"] = [shape_table(ob) for ob in robot.obstacles]
    return doc


def _attachments(attachments: Sequence[Attachment]) -> list[dict[str, Any]]:
    out = []
    for a in attachments:
        at: dict[str, Any] = {"link": a.link, "location": list(a.location)}
        if a.reference != "joint":
            at["reference"] = a.reference
        out.append(at)
    return out


def dumps(robot: Robot) -> str:
    """The robot as TOML text (the layout of the module docstring)."""
    if robot.force_bounds is not None:
        raise ModelError(
            f"robot {robot.name!r}: has a force_bounds function (pose-dependent force "
            f"bounds), which a model file cannot hold; save robot.with_force_bounds(f_min, "
            f"f_max) to keep constant bounds instead"
        )
    doc = _document(robot)
    out = [_HEADER, f"name = {_lit(doc['name'])}\n", f"gravity = {_arr(doc['gravity'])}\n"]
    for key in ("coordinates", "periodic"):
        if key in doc:
            out.append(f"{key} = {_arr(doc[key])}\n")
    for t in doc["links"]:
        out.append("\n[[links]]\n")
        for key, v in t.items():
            if key == "inertia":
                rows = "".join(f"    {_arr(r)},\n" for r in v)
                out.append(f"inertia = [\n{rows}]\n")
            elif key == "shapes":
                rows = "".join(f"    {_inline(sh)},\n" for sh in v)
                out.append(f"shapes = [\n{rows}]\n")
            elif isinstance(v, list):
                out.append(f"{key} = {_arr(v)}\n")
            else:
                out.append(f"{key} = {_lit(v)}\n")
    for c in doc.get("cables", []):
        out.append("\n[[cables]]\n")
        out.append(f"name = {_lit(c['name'])}\n")
        out.append(f"f_min = {_lit(c['f_min'])}\n")
        out.append(f"f_max = {_lit(c['f_max'])}\n")
        if "diameter" in c:
            out.append(f"diameter = {_lit(c['diameter'])}\n")
        if "stiffness" in c:
            out.append(f"stiffness = {_inline(c['stiffness'])}\n")
        if "pulley" in c:
            out.append(f"pulley = {_inline(c['pulley'])}\n")
        rows = "".join(f"    {_inline(a)},\n" for a in c["attachments"])
        out.append(f"attachments = [\n{rows}]\n")
    for sp in doc.get("springs", []):
        out.append("\n[[springs]]\n")
        for key in ("name", "stiffness", "rest_length"):
            out.append(f"{key} = {_lit(sp[key])}\n")
        rows = "".join(f"    {_inline(a)},\n" for a in sp["attachments"])
        out.append(f"attachments = [\n{rows}]\n")
    for ob in doc.get("obstacles", []):
        out.append("\n[[obstacles]]\n")
        for key, v in ob.items():
            out.append(f"{key} = {_arr(v) if isinstance(v, list) else _lit(v)}\n")
    text = "".join(out)
    # The layout is hand-composed from tomli_w's literals: check it reads back as the data.
    if tomllib.loads(text) != doc:  # pragma: no cover - a bug, not a user error
        raise AssertionError(f"robot {robot.name!r}: TOML writer produced inconsistent text")
    return text


def save(robot: Robot, path: PathLike) -> Path:
    """Write ``robot`` as a TOML model file at ``path`` (``.toml``) and return the path.

    ``load(save(robot, path)) == robot`` holds exactly (floats are written with their
    shortest round-tripping repr). A robot with a ``force_bounds`` function cannot be
    saved (:class:`ModelError`).
    """
    p = Path(path)
    if not p.name.lower().endswith(".toml"):
        raise InputError(f"{p}: a cablecap model file must end in .toml")
    text = dumps(robot)
    p.write_text(text, encoding="utf-8")
    return p
