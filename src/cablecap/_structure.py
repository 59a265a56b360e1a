"""Robots as data: a robot's *structure*, which a compiled program depends on, and its
*numbers*, which the program takes as a runtime array.

A kernel traced with a robot's numbers folded in as constants is a new XLA program for
every robot: a robot converted to TOML and read back, edited with
:func:`dataclasses.replace` or moved by a design step would compile again (tens of seconds
for the spatial SEACM). :func:`split` separates the two: the structure is everything that
shapes the program (joint types and axes, the tree, which link each attachment is on and
in which frame, pulleys' locations and axes, which cables and springs exist, pose-dependent
bound functions) and the numbers are the rest (attachment locations, masses, centres of
mass, inertias, joint offsets, cable force bounds, gravity, pulley radii, springs'
stiffnesses and rest lengths). Names do not enter a kernel and are in neither.

Exact zeros of a link's offset, centre of mass and inertia stay structure: they are
structural sparsity (a rod's inertia, a joint at its parent's origin) that
:mod:`cablecap._soa` folds away in the mass matrix and its derivatives, and a design or an
edit rarely changes which entries vanish. Every other number, zero or not, is a value, so
that moving an anchor off a plane or changing a zero lower force bound reuses the program.
Pulleys' locations and axes are structure because the wrapping geometry reads them as
Python floats (:func:`cablecap.multibody.frames`), and joint actuators' bounds because their
signs decide which generators the wrench set has
(:func:`cablecap.multibody.joint_actuation`) and infinite ones which rows the quotient of
:mod:`cablecap._acceleration_set` keeps.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterator
from typing import Any

import numpy as np

from .model import Attachment, Cable, Link, Pulley, Robot, Spring

#: Per model class, the fields whose numbers are runtime values (every other field is
#: structure, but for the names of :data:`_UNNAMED`, which enter neither).
_VALUES: dict[type, frozenset[str]] = {
    Robot: frozenset({"gravity"}),
    Link: frozenset({"location", "mass", "com", "inertia"}),
    Cable: frozenset({"f_min", "f_max"}),
    Attachment: frozenset({"location"}),
    Pulley: frozenset({"radius"}),
    Spring: frozenset({"stiffness", "rest_length"}),
}

#: Value fields whose exact zeros are structure (folded while tracing).
_ZEROS_FOLDED: dict[type, frozenset[str]] = {Link: frozenset({"location", "com", "inertia"})}

#: Fields no kernel reads: names, and the coordinates' labels.
_UNNAMED = frozenset({"name", "coordinates"})

#: The signature's mark for a runtime value.
_VALUE = "<value>"


@dataclasses.dataclass(frozen=True)
class Structure:
    """What a compiled program of a robot depends on.

    Attributes
    ----------
    signature : the structure as a hashable tuple (a runtime value appears as a mark);
        two robots with equal signatures share every compiled program.
    template : the robot the structure was taken from (not compared): :meth:`robot` puts
        another robot's numbers into its shape.
    size : the number of runtime values P.
    """

    signature: tuple[Any, ...]
    template: Robot = dataclasses.field(compare=False, repr=False)
    size: int = dataclasses.field(compare=False)

    def robot(self, values: Any) -> Robot:
        """The template with its runtime values taken from ``values (P,)`` (a traced array
        inside ``jit``): for kernels only, not validated and not hashable."""
        it = iter(values[i] for i in range(self.size))
        return _rebuild(self.template, it)

    @property
    def portable(self) -> bool:
        """Whether the signature means the same in another process: no function (a
        pose-dependent bound) in it, whose identity is this process's."""
        return not any(callable(x) for x in self.signature)


@functools.lru_cache(maxsize=64)
def split(robot: Robot) -> tuple[Structure, np.ndarray]:
    """A robot's structure and its numbers: ``values (P,)`` float64, in the order
    :meth:`Structure.robot` reads them."""
    signature: list[Any] = []
    values: list[float] = []
    _walk(robot, signature, values, traced=False, fold_zero=False)
    structure = Structure(tuple(signature), robot, len(values))
    return structure, np.asarray(values, dtype=np.float64)


def _is_model(obj: object) -> bool:
    return type(obj) in _VALUES


def _walk(obj: Any, sig: list[Any], values: list[float], traced: bool, fold_zero: bool) -> None:
    if _is_model(obj):
        sig.append(type(obj).__name__)
        own, zeros = _VALUES[type(obj)], _ZEROS_FOLDED.get(type(obj), frozenset())
        for f in dataclasses.fields(obj):
            if f.name not in _UNNAMED:
                _walk(getattr(obj, f.name), sig, values, f.name in own, f.name in zeros)
    elif isinstance(obj, tuple):
        sig.append(("tuple", len(obj)))
        for x in obj:
            _walk(x, sig, values, traced, fold_zero)
    elif traced and isinstance(obj, (int, float)) and not isinstance(obj, bool):
        if fold_zero and obj == 0.0:
            sig.append(0.0)
        else:
            sig.append(_VALUE)
            values.append(float(obj))
    else:
        sig.append(obj)


def _rebuild(obj: Any, it: Iterator[Any], traced: bool = False, fold_zero: bool = False) -> Any:
    """``obj`` with its runtime values replaced by the next items of ``it``, in
    :func:`_walk`'s order (the template's zeros decide which numbers are folded)."""
    if _is_model(obj):
        own, zeros = _VALUES[type(obj)], _ZEROS_FOLDED.get(type(obj), frozenset())
        copy = object.__new__(type(obj))
        copy.__dict__.update(obj.__dict__)
        for f in dataclasses.fields(obj):
            if f.name not in _UNNAMED:
                value = _rebuild(getattr(obj, f.name), it, f.name in own, f.name in zeros)
                copy.__dict__[f.name] = value
        return copy
    if isinstance(obj, tuple):
        return tuple(_rebuild(x, it, traced, fold_zero) for x in obj)
    if traced and isinstance(obj, (int, float)) and not isinstance(obj, bool):
        return 0.0 if fold_zero and obj == 0.0 else next(it)
    return obj
