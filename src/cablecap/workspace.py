"""Workspaces: metrics and conditions over a grid of poses, as an ``xarray.Dataset``.

A :class:`Grid` gives, per coordinate, either a range with a step or a fixed value.
:func:`evaluate_grid` runs the batched metric kernels over it and labels the result; the
workspace conditions are the boolean variables ``sw`` (eq. 18), ``pcw`` (eq. 17) and
``wcw`` beside the signed metric behind them, and ``valid`` masks poses that could not be
evaluated (a cable of zero length). :func:`volume_fraction` and :func:`components`
summarise a condition, with periodic coordinates wrapping.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr
from scipy import ndimage

from . import registry
from ._errors import InputError
from .mcs import mcs_dataset
from .metrics import dynamic_margin, evaluate, work_estimate, wrench_feasibility
from .model import Robot

#: Metrics computed over the grid rather than pose by pose (Algorithm 1's MCS).
GRID_METRICS = registry.names("grid")

#: Conditions that take a desired set (wrenches, accelerations and speed).
SET_CONDITIONS = registry.names("desired")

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


def make_grid(
    robot: Robot,
    ranges: Mapping[str, tuple[float, float, float]],
    fixed: Mapping[str, float] | None = None,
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


def _units(robot: Robot) -> dict[str, str]:
    return dict(zip(robot.coordinates, robot.units, strict=True))


def evaluate_grid(
    robot: Robot,
    grid: Grid,
    metrics: Sequence[str] = ("seacm", "kappa", "sw", "pcw", "wcw"),
    chunk: int | None = None,
    progress: Callable[[int], None] | None = None,
    desired_wrenches: object = None,
    desired_accelerations: object = None,
    desired_speed: float = 0.0,
) -> xr.Dataset:
    """Evaluate ``metrics`` (from :data:`cablecap.metrics.METRICS`) at every grid pose.

    Returns a Dataset with dims named after the grid's varying coordinates, coordinate
    values in the joints' units, a ``valid`` mask (False where a cable has zero length),
    conditions as booleans (False where not valid) and metrics as floats (NaN where not
    valid). Attributes record the robot, its force bounds, gravity and cablecap's version.

    Two more conditions take a desired set: ``wfw`` (wrench-feasible, eq. 4: gravity plus
    every vertex of ``desired_wrenches (P, d)`` inside W_a; margin ``wfw_margin``) and ``dw``
    (dynamic: every vertex of ``desired_accelerations (P, d)`` available at every velocity
    with ||qdot|| <= ``desired_speed``, by the bound of eq. (12); margin ``dw_margin``).
    """
    from . import __version__

    problem = registry.unknown(metrics, ("pose", "grid", "desired"))
    if problem:
        raise InputError(problem)
    if "wfw" in metrics and desired_wrenches is None:
        raise InputError("metric 'wfw' needs desired_wrenches (vertices or a box)")
    pose_metrics = registry.pose_inputs(metrics)
    q = grid.points()
    raw = evaluate(robot, q, pose_metrics, chunk=chunk, progress=progress)
    valid = np.ones(grid.shape, dtype=bool)
    for v in raw.values():
        valid &= ~np.isnan(v)
    units = _units(robot)
    munits = registry.units(robot.units)
    coords: dict[str, object] = {}
    for a in grid.axes:
        attrs = {"units": units[a.name], "periodic": int(a.periodic), "step": a.step}
        coords[a.name] = (
            (a.name, np.asarray(a.values), attrs) if not a.fixed else ((), a.values[0], attrs)
        )
    data = {}
    for name, v in raw.items():
        spec = registry.METRICS[name]
        if spec.boolean:
            arr: np.ndarray = np.nan_to_num(v, nan=0.0).astype(bool)
        else:
            arr = np.where(valid, v, np.nan)
        data[name] = (grid.dims, arr, {"long_name": spec.long_name, "units": munits[spec.unit]})
    data["valid"] = (
        grid.dims,
        valid,
        {"long_name": "pose could be evaluated (no zero-length cable)", "units": "1"},
    )
    margins = {}
    if "wfw" in metrics:
        margins["wfw"] = wrench_feasibility(robot, q, desired_wrenches)
    if "dw" in metrics:
        margins["dw"] = dynamic_margin(robot, q, desired_accelerations, desired_speed)
    for name, margin in margins.items():
        valid &= ~np.isnan(margin)
        spec = registry.METRICS[name]
        desc, unit = spec.long_name, spec.unit
        data[f"{name}_margin"] = (
            grid.dims,
            margin,
            {"long_name": f"{desc}: margin", "units": munits[unit]},
        )
        data[name] = (
            grid.dims,
            np.nan_to_num(margin, nan=-1.0) >= 0.0,
            {"long_name": desc, "units": "1"},
        )
    data["valid"] = (data["valid"][0], valid, data["valid"][2])
    ds = xr.Dataset(data, coords=coords, attrs=_robot_attrs(robot, __version__))
    if "seacm" in ds:  # exact, or the upper bound where the facets are too many to enumerate
        ds["seacm"].attrs["method"] = work_estimate(robot).method
    for name in metrics:
        shape = registry.METRICS[name].neighbourhood
        if shape is not None:
            ds[name] = mcs_dataset(ds, shape)
    return ds


def _robot_attrs(robot: Robot, version: str) -> dict[str, object]:
    return {
        "robot": robot.name,
        # Not "coordinates": xarray reserves that attribute name and drops it on reading.
        "robot_coordinates": " ".join(robot.coordinates),
        "f_min": [float(x) for x in robot.f_min],
        "f_max": [float(x) for x in robot.f_max],
        "gravity": list(robot.gravity),
        "cablecap_version": version,
    }


def volume_fraction(condition: xr.DataArray) -> float:
    """Fraction of all grid poses where ``condition`` holds (poses that are not valid count
    as outside), in [0, 1]."""
    return float(np.asarray(condition, dtype=bool).mean())


def label_components(mask: np.ndarray, periodic: Sequence[bool]) -> tuple[np.ndarray, int]:
    """Connected components of a boolean grid (face neighbours), wrapping periodic axes.

    Returns labels (0 = outside, 1..n) and n. A region crossing a periodic seam (e.g.
    +-180 deg) is one region: labels touching across the seam are merged (union-find).
    """
    mask = np.asarray(mask, dtype=bool)
    labels, n = ndimage.label(mask)
    parent = list(range(n + 1))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for ax, per in enumerate(periodic):
        if not per or mask.shape[ax] < 2:
            continue
        first = np.take(labels, 0, axis=ax)
        last = np.take(labels, -1, axis=ax)
        both = (first > 0) & (last > 0)
        for a, b in zip(first[both], last[both], strict=True):
            ra, rb = find(int(a)), find(int(b))
            if ra != rb:
                parent[max(ra, rb)] = min(ra, rb)
    roots = np.array([find(i) for i in range(n + 1)])
    uniq, relabel = np.unique(roots, return_inverse=True)
    # relabel maps each old label to a dense index; root 0 (outside) stays 0.
    return relabel[labels], len(uniq) - 1


def components(condition: xr.DataArray) -> int:
    """Number of connected regions of a condition, periodic coordinates wrapping."""
    periodic = [bool(condition[d].attrs.get("periodic", 0)) for d in condition.dims]
    return label_components(condition.values, periodic)[1]
