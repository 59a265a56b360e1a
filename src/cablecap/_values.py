"""Checked scalars and 3-vectors for the model's frozen types: each returns the value as
plain floats or raises :class:`ModelError` naming the field, so a model is never half
read."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ._errors import ModelError

#: A point or a direction in a link's frame (m, or unitless).
Vec3 = tuple[float, float, float]


def vec3(value: object, what: str) -> Vec3:
    """``value`` as 3 finite floats."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{what}: expected 3 numbers, got {value!r}") from None
    if arr.shape != (3,):
        raise ModelError(f"{what}: expected 3 numbers, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ModelError(f"{what}: not finite: {arr.tolist()}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def finite(value: object, what: str) -> float:
    """``value`` as a finite float."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ModelError(f"{what}: expected a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ModelError(f"{what}: not finite: {x}")
    return x


def positive(value: object, what: str) -> float:
    """``value`` as a finite float > 0."""
    x = finite(value, what)
    if x <= 0.0:
        raise ModelError(f"{what}: must be positive, got {x}")
    return x


def check_fields(obj: object, check: Callable[[object, str], object], *names: str) -> None:
    """Replace each named field of the frozen dataclass ``obj`` by ``check(value, what)``,
    ``what`` naming the type and the field (``"Sphere radius"``)."""
    for name in names:
        value = check(getattr(obj, name), f"{type(obj).__name__} {name}")
        object.__setattr__(obj, name, value)
