"""Typed tables in model files: a shape's or a cable stiffness law's TOML table (``type``
and the type's fields, see :mod:`cablecap.modelfile`) read and written."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, Protocol

from ._errors import LoadError, ModelError
from ._stiffness import STIFFNESS_TYPES, CableStiffness
from .shapes import Box, Capsule, ConvexMesh, Cylinder, HalfSpace, Shape, Sphere

#: Per shape type name: its class, its fields in order, the optional ones.
_SHAPES: dict[str, tuple[type, tuple[str, ...], tuple[str, ...]]] = {
    "sphere": (Sphere, ("center", "radius"), ()),
    "capsule": (Capsule, ("a", "b", "radius"), ()),
    "cylinder": (Cylinder, ("a", "b", "radius"), ()),
    "box": (Box, ("center", "size", "rotation"), ("rotation",)),
    "convex_mesh": (ConvexMesh, ("vertices",), ()),
    "half_space": (HalfSpace, ("point", "normal"), ()),
}
_SHAPE_NAMES = {cls: name for name, (cls, _, _) in _SHAPES.items()}


class Reader(Protocol):
    """What :func:`read_shape` needs of the model file's reader (:mod:`cablecap.modelfile`)."""

    def error(self, msg: str, key: str | None = None) -> LoadError: ...
    def check_keys(self, table: object, known: Any, required: Any, what: str) -> Any: ...
    def number(self, v: object, what: str) -> float: ...
    def vec3(self, v: object, what: str) -> tuple[float, float, float]: ...


def read_shape(reader: Reader, table: object, label: str) -> Shape:
    """The shape a table describes, or the reader's error naming ``label`` and the key."""
    if not isinstance(table, Mapping):
        raise reader.error(f"{label}: expected a table, got {table!r}")
    kind = table.get("type")
    if kind not in _SHAPES:
        raise reader.error(
            f"{label}: type must be one of {', '.join(map(repr, _SHAPES))}, got {kind!r}",
            "type",
        )
    cls, fields, optional = _SHAPES[kind]
    required = tuple(f for f in fields if f not in optional)
    t = reader.check_keys(table, ("type", *fields), ("type", *required), f"{label} ({kind})")
    args: list[object] = []
    for f in fields:
        v = t.get(f)
        if v is None:
            args.append(None)
        elif f == "radius":
            args.append(reader.number(v, f"{label} {f}"))
        elif f in ("rotation", "vertices"):
            if not isinstance(v, list) or not all(isinstance(r, list) for r in v):
                raise reader.error(f"{label} {f}: expected a list of 3-number lists, got {v!r}")
            args.append(tuple(reader.vec3(r, f"{label} {f}") for r in v))
        else:
            args.append(reader.vec3(v, f"{label} {f}"))
    try:
        shape: Shape = cls(*args)
        return shape
    except ModelError as e:
        # The shapes' messages start with the type and the field: its line, when unique.
        key = next((f for f in fields if str(e).startswith(f"{cls.__name__} {f}")), None)
        raise reader.error(f"{label}: {e}", key) from None


def shape_table(shape: object) -> dict[str, Any]:
    """A shape as its table's data (nested lists of floats)."""
    kind = _SHAPE_NAMES[type(shape)]
    _, fields, _ = _SHAPES[kind]
    t: dict[str, Any] = {"type": kind}
    for f in fields:
        v = getattr(shape, f)
        if v is not None:
            t[f] = (
                [list(r) for r in v]
                if f in ("rotation", "vertices")
                else (list(v) if isinstance(v, tuple) else v)
            )
    return t


def read_stiffness(reader: Reader, table: object, label: str) -> CableStiffness:
    """The stiffness law a table describes (``type`` a :data:`STIFFNESS_TYPES` name and
    the law's fields, numbers), or the reader's error naming ``label``."""
    kind = table.get("type") if isinstance(table, Mapping) else None
    if kind not in STIFFNESS_TYPES:
        raise reader.error(
            f"{label}: expected a table with type one of "
            f"{', '.join(map(repr, STIFFNESS_TYPES))}, got {table!r}"
        )
    cls = STIFFNESS_TYPES[kind]
    fields = tuple(f.name for f in dataclasses.fields(cls))
    t = reader.check_keys(table, ("type", *fields), ("type", *fields), label)
    try:
        law: CableStiffness = cls(*(reader.number(t[f], f"{label} {f}") for f in fields))
    except ModelError as e:
        raise reader.error(f"{label}: {e}") from None
    return law


def stiffness_table(law: CableStiffness) -> dict[str, Any]:
    """A stiffness law as its table's data."""
    names = {cls: name for name, cls in STIFFNESS_TYPES.items()}
    return {"type": names[type(law)], **dataclasses.asdict(law)}
