"""What a design may vary and what it may optimise, checked without JAX.

:class:`cablecap.design.Design` and :func:`cablecap.design.objective` check their input
with these functions, and so does ``cablecap design`` before it loads the differentiable
kernels (the names are re-exported by :mod:`cablecap.design`, where they are documented).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

from ._errors import InputError
from .model import Robot

#: The parameter groups, in the order their entries appear in the vector.
GROUPS = (
    "platform-attachments",
    "base-attachments",
    "force-max",
    "masses",
    "inertias",
    "frame-scale",
)

#: The objectives of :func:`cablecap.design.objective` (all maximised).
OBJECTIVES = ("worst-seacm", "mean-seacm", "seacm-fraction", "sw-fraction")

ObjectiveName = Literal["worst-seacm", "mean-seacm", "seacm-fraction", "sw-fraction"]

AXES = "xyz"


def planar_axes(robot: Robot) -> str:
    """The plane of motion of a robot whose joints are all revolutes about one axis, else
    all three axes."""
    rotations = {lk.joint_type.rotations for lk in robot.links}
    translations = {lk.joint_type.translations for lk in robot.links}
    if translations == {()} and len(rotations) == 1:
        (axes,) = rotations
        if len(axes) == 1:
            return "".join(a for a in AXES if a != axes[0])
    return AXES


def check_vary(
    robot: Robot, vary: Sequence[tuple[str, float]], axes: str | None
) -> tuple[tuple[tuple[str, float], ...], str]:
    """``vary`` as ``(group, half_width)`` pairs and the attachment axes (default
    :func:`planar_axes`, in ``xyz`` order), or :class:`InputError` naming the group, the
    half-width or the axes."""
    pairs = tuple((str(g), float(h)) for g, h in vary)
    groups = [g for g, _ in pairs]
    for g, h in pairs:
        if g not in GROUPS:
            raise InputError(f"unknown parameter group {g!r} (known: {', '.join(GROUPS)})")
        if not (math.isfinite(h) and h > 0):
            raise InputError(f"parameter group {g!r}: half-width must be > 0, got {h}")
    if len(set(groups)) != len(groups):
        raise InputError(f"parameter groups given twice: {groups}")
    if not pairs:
        raise InputError(f"a design needs at least one parameter group ({', '.join(GROUPS)})")
    chosen = axes if axes is not None else planar_axes(robot)
    if not chosen or any(a not in AXES for a in chosen) or len(set(chosen)) != len(chosen):
        raise InputError(f"axes must be distinct letters of 'xyz', got {chosen!r}")
    if "frame-scale" in groups:
        for c in robot.cables:
            if c.pulley is not None:
                # The engine reads a pulley's location as Python floats
                # (cablecap.dynamics), so a traced, scaled one has no gradient.
                raise InputError(
                    f"'frame-scale': cable {c.name!r} has a pulley, whose location cannot be "
                    "scaled differentiably; vary 'base-attachments' instead"
                )
        if not any(a.link == 0 for c in robot.cables for a in c.attachments):
            raise InputError(f"'frame-scale': robot {robot.name!r} has no base attachment to scale")
    return pairs, "".join(a for a in AXES if a in chosen)


def check_objective(kind: str) -> None:
    """:class:`InputError` unless ``kind`` is one of :data:`OBJECTIVES`."""
    if kind not in OBJECTIVES:
        raise InputError(f"unknown objective {kind!r} (known: {', '.join(OBJECTIVES)})")


def check_constraints(
    robot: Robot,
    groups: Sequence[str],
    force_budget: float | None,
    min_cable_length: float | None,
    start_forces: Sequence[float] | None = None,
) -> None:
    """:class:`InputError` unless the constraints of :func:`cablecap.design.optimize` fit
    a design of ``robot`` varying ``groups``: a force budget needs the ``force-max`` group of
    a robot with constant force bounds and at least the start's total f_max
    (``start_forces`` (m,), N; default the robot's own); a minimum cable length is > 0."""
    if min_cable_length is not None and not (
        math.isfinite(min_cable_length) and min_cable_length > 0
    ):
        raise InputError(f"min_cable_length must be > 0 (m), got {min_cable_length}")
    if force_budget is None:
        return
    if "force-max" not in groups:
        raise InputError("force_budget needs the 'force-max' parameter group")
    if robot.force_bounds is not None:
        raise InputError(
            f"force_budget: robot {robot.name!r} has pose-dependent force bounds, whose "
            "'force-max' entries are scale factors, not newtons"
        )
    total = float(sum(start_forces if start_forces is not None else robot.f_max))
    if total > force_budget:
        raise InputError(f"force budget {force_budget} N is below the start's total {total} N")
