"""Grids of poses: per coordinate a range with a step or a fixed value, and the reductions
that fold some of a grid's axes away.

A :class:`Grid` says where :func:`cablecap.workspace.evaluate_grid` and
:func:`cablecap.store.run_grid` evaluate; :func:`make_grid` builds one from ranges and
fixed values and checks it against the robot; :func:`reduction` checks a ``reduce``
argument against a grid. Nothing here needs JAX or xarray: the command line checks its
``--axis``, ``--fix`` and ``--reduce`` options with these before the kernels load.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from . import registry
from ._errors import InputError
from .model import Robot

__all__ = [
    "MAX_POSES",
    "REDUCE_OPS",
    "Axis",
    "Grid",
    "Reduction",
    "axis_range",
    "kept_grid",
    "make_grid",
    "reduction",
]

#: The ops a :class:`Reduction` takes: the min or the max over the reduced axes.
REDUCE_OPS = ("min", "max")

#: Refuse grids larger than this many poses before allocating anything.
MAX_POSES = 2_000_000_000


@dataclass(frozen=True)
class Axis:
    """One grid coordinate: ``values`` in the joint's units (m or rad)."""

    name: str
    values: tuple[float, ...]
    periodic: bool = False
    step: float = 0.0

    @property
    def fixed(self) -> bool:
        return len(self.values) == 1 and self.step == 0.0


def axis_range(name: str, start: float, stop: float, step: float, periodic: bool) -> Axis:
    """Grid values from ``start`` to ``stop`` by ``step``.

    ``stop`` is included when it falls on the grid, except on a periodic axis that spans a
    whole turn (then ``stop`` is ``start`` again and is left out: [-180 deg, 180 deg) at 1 deg
    gives 360 values).
    """
    for label, v in (("start", start), ("stop", stop), ("step", step)):
        if not math.isfinite(v):
            raise InputError(f"axis {name}: {label} is not finite ({v})")
    if step <= 0:
        raise InputError(f"axis {name}: step must be positive, got {step}")
    if stop < start:
        raise InputError(f"axis {name}: stop {stop} is below start {start}")
    count = (stop - start) / step
    if count > MAX_POSES:
        raise InputError(f"axis {name}: {count:.3g} values is too many")
    n = int(math.floor(count + 1e-9))
    full_turn = periodic and abs((stop - start) - 2 * math.pi) < 1e-9 * max(1.0, abs(stop))
    if full_turn and abs(n * step - (stop - start)) < 1e-9 * step:
        n -= 1  # stop coincides with start after a whole turn
    values = start + step * np.arange(n + 1)
    return Axis(name, tuple(float(v) for v in values), periodic and full_turn, float(step))


@dataclass(frozen=True)
class Grid:
    """A regular grid over a robot's coordinates: every coordinate an :class:`Axis`."""

    axes: tuple[Axis, ...]

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape over the varying (non-fixed) axes."""
        return tuple(len(a.values) for a in self.axes if not a.fixed)

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.axes if not a.fixed)

    @property
    def size(self) -> int:
        return int(np.prod([len(a.values) for a in self.axes], dtype=np.int64))

    def points(self) -> np.ndarray:
        """All poses, shape ``(*shape, d)``, coordinates in the robot's order."""
        mesh = np.meshgrid(*[np.asarray(a.values) for a in self.axes], indexing="ij")
        q = np.stack(mesh, axis=-1)
        keep = tuple(slice(None) if not a.fixed else 0 for a in self.axes)
        return q[keep]


@dataclass(frozen=True)
class Reduction:
    """Grid axes folded away as the grid streams (:func:`evaluate_grid`'s ``reduce``).

    Attributes
    ----------
    axes : names of varying grid axes, in the grid's order.
    op : ``"min"`` or ``"max"``, applied to every variable over all of ``axes``.

    Notes
    -----
    ``"min"``: a float metric is the smallest over the reduced axes and NaN if any pose
    there could not be evaluated (a total-orientation result needs every orientation: one
    that cannot be evaluated cannot be certified); a condition holds iff it holds at every
    pose (all; False where not valid, so an invalid pose fails it); ``valid`` is all.
    ``"max"``: a float metric is the largest over the poses that could be evaluated (NaN
    only if none could); a condition holds iff it holds at some pose (any); ``valid`` is
    any. Either way a float metric is NaN exactly where ``valid`` is False.

    Min and max are exact in floating point, but XLA's last bits of a pose can depend on
    the compiled batch size and on the pose's position in a compiled chunk (measured: up to
    3 ulp of SEACM on the spatial robot). A reduced run compiles the batch size of a
    one-call evaluation of the whole grid and streams its poses in the order kept cells,
    then reduced combinations, on that run's chunk boundaries; when the reduced axes are the
    grid's last varying ones (``a, b, c`` of ``x, y, z, a, b, c``) that is the unreduced
    order, and the result equals the fold of the unreduced grid bit for bit. With a reduced
    axis before a kept one, poses take other positions and may differ by such ulps. A store
    (:func:`cablecap.store.run_grid`) equals ``evaluate_grid`` with the same reduction bit
    for bit either way.
    Grid metrics (MCS) are refused: Algorithm 1's neighbourhoods span every axis, the
    reduced ones included, which a fold over those axes does not define.
    """

    axes: tuple[str, ...]
    op: Literal["min", "max"]


def reduction(
    grid: Grid, reduce: Reduction | Mapping[str, str], metrics: Sequence[str] = ()
) -> Reduction:
    """``reduce`` checked against ``grid`` and ``metrics``: a :class:`Reduction` whose axes
    are in the grid's order.

    ``reduce`` is a :class:`Reduction` or a mapping ``{axis: op}``, every op the same
    (``{"a": "min", "b": "min"}``): a min over some axes and a max over others depends on
    their order, and is refused.
    """
    if isinstance(reduce, Reduction):
        axes, ops = list(reduce.axes), {str(reduce.op)}
    else:
        axes, ops = [str(k) for k in reduce], {str(v) for v in reduce.values()}
    if not axes:
        raise InputError("reduce: no axes given")
    if len(ops) > 1:
        raise InputError(
            f"reduce: one op for every axis, got {', '.join(sorted(ops))} "
            "(a min over some axes and a max over others depends on their order)"
        )
    (op,) = ops
    if op not in REDUCE_OPS:
        raise InputError(f"reduce: op must be one of {', '.join(REDUCE_OPS)}, got {op!r}")
    if len(set(axes)) < len(axes):
        raise InputError(f"reduce: axis given twice in {axes}")
    by_name = {a.name: a for a in grid.axes}
    for name in axes:
        if name not in by_name:
            raise InputError(f"reduce: unknown axis {name!r} (grid axes: {', '.join(by_name)})")
        if by_name[name].fixed:
            raise InputError(f"reduce: axis {name!r} is fixed; only a varying axis folds away")
    grid_metrics = [
        m for m in metrics if m in registry.METRICS and registry.METRICS[m].scope == "grid"
    ]
    if grid_metrics:
        raise InputError(
            f"reduce: grid metric(s) {grid_metrics} cannot be reduced (Algorithm 1's "
            "neighbourhoods span the reduced axes too); leave them out of the metrics"
        )
    ordered = tuple(a.name for a in grid.axes if a.name in axes)
    return Reduction(ordered, "min" if op == "min" else "max")


def kept_grid(grid: Grid, red: Reduction) -> Grid:
    """``grid`` with the reduced axes pinned at their first value: its shape and dims are
    those of the reduced result."""
    return Grid(tuple(Axis(a.name, a.values[:1]) if a.name in red.axes else a for a in grid.axes))


def make_grid(
    robot: Robot,
    ranges: Mapping[str, tuple[float, float, float]],
    fixed: Mapping[str, float] | None = None,
    *,
    periodic: Mapping[str, bool] | None = None,
) -> Grid:
    """A grid from ``ranges[name] = (start, stop, step)`` and ``fixed[name] = value``.

    Every coordinate of the robot must be given exactly once. Periodicity defaults to the
    robot's (revolute angles wrap) and can be overridden per coordinate.
    """
    fixed = dict(fixed or {})
    periodic = dict(periodic or {})
    names = set(robot.coordinates)
    for key in (*ranges, *fixed, *periodic):
        if key not in names:
            raise InputError(
                f"unknown coordinate {key!r} for robot {robot.name!r} "
                f"(coordinates: {', '.join(robot.coordinates)})"
            )
    both = set(ranges) & set(fixed)
    if both:
        raise InputError(f"coordinate(s) {sorted(both)} given both a range and a fixed value")
    missing = [c for c in robot.coordinates if c not in ranges and c not in fixed]
    if missing:
        raise InputError(f"coordinate(s) {missing} need a range or a fixed value")
    axes = []
    for name, per in zip(robot.coordinates, robot.periodic, strict=True):
        per = periodic.get(name, per)
        if name in ranges:
            start, stop, step = (float(v) for v in ranges[name])
            axes.append(axis_range(name, start, stop, step, per))
        else:
            v = float(fixed[name])
            if not math.isfinite(v):
                raise InputError(f"coordinate {name}: fixed value is not finite")
            axes.append(Axis(name, (v,), False, 0.0))
    grid = Grid(tuple(axes))
    if grid.size > MAX_POSES:
        raise InputError(f"grid of {grid.size:.3g} poses exceeds the limit of {MAX_POSES:.3g}")
    return grid
