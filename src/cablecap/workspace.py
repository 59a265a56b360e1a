"""Workspaces: metrics and conditions over a grid of poses, as an ``xarray.Dataset``.

A :class:`Grid` gives, per coordinate, either a range with a step or a fixed value.
:func:`evaluate_grid` runs the batched metric kernels over it and labels the result; the
workspace conditions are the boolean variables ``sw`` (eq. 18), ``pcw`` (eq. 17) and
``wcw`` beside the signed metric behind them, and ``valid`` masks poses that could not be
evaluated (a cable of zero length). :func:`volume_fraction` and :func:`components`
summarise a condition, with periodic coordinates wrapping.

Reductions. ``evaluate_grid(..., reduce={"a": "min", "b": "min", "c": "min"})`` folds the
named axes away as the grid streams: the poses are evaluated in slices of
:data:`SLICE_POSES` (kept cells in C order, every combination of the reduced axes within
each) and each slice is folded into an accumulator the size of the kept grid, so peak
memory does not grow with the number of samples on the reduced axes. Over a platform's
rotation axes, ``"min"`` gives the total-orientation workspace (a condition holds at a
position iff it holds at every orientation of the box; SEACM is the worst orientation's)
and ``"max"`` the best-orientation map. See :class:`Reduction` for NaN and conditions.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike
from scipy import ndimage

from . import registry
from ._batch import FIXED_BATCH, compiled_size, fixed_batch
from ._errors import InputError
from ._version import __version__
from .braking import braking_mcs
from .controllable_speed import mcs_dataset
from .grid import (
    MAX_POSES,
    REDUCE_OPS,
    Axis,
    Grid,
    Reduction,
    axis_range,
    kept_grid,
    make_grid,
    reduction,
)
from .interference import clearance
from .metrics import dynamic_margin, evaluate, work_estimate, wrench_feasibility
from .model import Robot

__all__ = [
    "GRID_METRICS",
    "MAX_POSES",
    "REDUCE_OPS",
    "SET_CONDITIONS",
    "SLICE_POSES",
    "Axis",
    "Grid",
    "Reduction",
    "axis_range",
    "compiled_batch",
    "components",
    "evaluate_grid",
    "kept_grid",
    "label_components",
    "make_grid",
    "reduced_cells",
    "reduction",
    "reduction_attrs",
    "volume_fraction",
]

#: Metrics computed over the grid rather than pose by pose (Algorithm 1's MCS).
GRID_METRICS = registry.names("grid")

#: Conditions that take a desired set (wrenches, accelerations and speed).
SET_CONDITIONS = registry.names("desired")

#: Poses evaluated at once while a reduced grid streams (rounded down to whole compiled
#: batches, one at least): with the kept grid, it sets the peak memory.
SLICE_POSES = 1 << 16

#: How a reduction folds an axis away: the float fold and the condition fold of each op.
#: ``np.minimum`` propagates NaN and ``np.fmax`` ignores it (see :class:`Reduction`).
_FOLDS: dict[str, tuple[np.ufunc, np.ufunc]] = {
    "min": (np.minimum, np.logical_and),
    "max": (np.fmax, np.logical_or),
}
#: Each fold's identity, by (op, condition): the accumulator's start (NaN for fmax:
#: ``fmax(NaN, x) = x``, and a cell with no valid pose stays NaN).
_IDENTITY = {
    ("min", False): np.inf,
    ("min", True): True,
    ("max", False): np.nan,
    ("max", True): False,
}
#: Directions per pose of ``braking_mcs`` unless given (26: +-e_i and near-uniform others).
BRAKING_DIRECTIONS = 26

#: Variables a reduction drops: an index into a table, whose min over poses means nothing.
_NOT_FOLDED = frozenset({"braking_mcs_direction"})
#: CF convention's ``cell_methods`` word for each op.
_CELL_METHODS = {"min": "minimum", "max": "maximum"}


def compiled_batch(grid: Grid, chunk: int | None = None) -> int:
    """Poses per compiled call of a one-call evaluation of the whole ``grid`` (the rule of
    ``cablecap._batch.batched``): the batch size that reduced runs and store blocks pin
    so that every pose sees the same XLA program as in that one call."""
    return compiled_size(grid.size, chunk)


def _units(robot: Robot) -> dict[str, str]:
    return dict(zip(robot.coordinates, robot.units, strict=True))


def evaluate_grid(
    robot: Robot,
    grid: Grid,
    metrics: Sequence[str] = ("seacm", "kappa", "sw", "pcw", "wcw"),
    *,
    chunk: int | None = None,
    progress: Callable[[int], None] | None = None,
    desired_wrenches: object = None,
    desired_accelerations: object = None,
    desired_speed: float = 0.0,
    braking_directions: int | ArrayLike = BRAKING_DIRECTIONS,
    reduce: Reduction | Mapping[str, str] | None = None,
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

    ``clearance`` is the least signed clearance over every pair that can interfere
    (:func:`cablecap.clearance`, m, ``inf`` for a robot without such pairs) and ``ifw``
    whether it is >= 0 (the interference-free workspace).

    ``braking_mcs`` is the certified braking speed (:func:`cablecap.braking_mcs`): the least,
    over ``braking_directions`` (a count K, or an array ``(K, d)``), of the speed from which
    the robot brakes to rest along a straight line within its joint limits;
    ``braking_mcs_direction`` is the index of the direction that gave it, in the table
    kept as its attribute ``directions`` (K rows of d, row-major). Under ``reduce`` only the
    speed is folded (the index of a minimum over other poses would point nowhere).

    ``reduce`` (a :class:`Reduction` or ``{axis: op}``, e.g. ``{"a": "min", "b": "min",
    "c": "min"}``) folds those axes away as the grid streams, in memory set by the kept grid
    and :data:`SLICE_POSES`: the Dataset has the kept dims only, every variable carries
    ``cell_methods`` (CF: ``"a: b: c: minimum"``) and the attributes ``reduce_op``,
    ``reduce_axes``, ``reduce_units`` and ``reduce_<axis>`` (the reduced axis's values, in
    its joint's units) record the reduction. Reducing the last varying axes, its results
    equal the min (or max) of the unreduced Dataset over them bit for bit; NaN, conditions,
    ``valid`` and other axes as :class:`Reduction` says.
    """
    problem = registry.unknown(metrics, registry.GRID_SCOPES)
    if problem:
        raise InputError(problem)
    if "wfw" in metrics and desired_wrenches is None:
        raise InputError("metric 'wfw' needs desired_wrenches (vertices or a box)")
    sets = {
        "desired_wrenches": desired_wrenches,
        "desired_accelerations": desired_accelerations,
        "desired_speed": desired_speed,
        "braking_directions": braking_directions,
    }
    attrs = _robot_attrs(robot, __version__)
    if reduce is None:
        out = _pose_variables(robot, grid.points(), metrics, chunk, progress, sets)
        dims = grid.dims
    else:
        red = reduction(grid, reduce, metrics)
        kept = kept_grid(grid, red)
        cells = range(math.prod(kept.shape))
        out = _streamed(robot, grid, red, metrics, cells, chunk, progress, sets)
        dims = kept.dims
        out = {name: (v.reshape(kept.shape), a) for name, (v, a) in out.items()}
        attrs.update(reduction_attrs(robot, grid, red))
        method = " ".join(f"{a}:" for a in red.axes) + f" {_CELL_METHODS[red.op]}"
        for _, var_attrs in out.values():
            var_attrs["cell_methods"] = method
    skip = () if reduce is None else red.axes
    data = {name: (dims, v, var_attrs) for name, (v, var_attrs) in out.items()}
    ds = xr.Dataset(data, coords=_coords(robot, grid, skip), attrs=attrs)
    if "seacm" in ds:  # exact, or the upper bound where the facets are too many to enumerate
        ds["seacm"].attrs["method"] = work_estimate(robot).method
    for name in metrics:
        shape = registry.METRICS[name].neighbourhood
        if shape is not None:
            ds[name] = mcs_dataset(ds, shape)
    return ds


type Variables = dict[str, tuple[np.ndarray, dict[str, Any]]]


def _pose_variables(
    robot: Robot,
    q: np.ndarray,
    metrics: Sequence[str],
    chunk: int | None,
    progress: Callable[[int], None] | None,
    sets: Mapping[str, Any],
) -> Variables:
    """The pose variables of :func:`evaluate_grid` at poses ``q (..., d)``: name ->
    (array ``(...,)``, attributes), ``valid`` among them, in the Dataset's order."""
    raw = evaluate(robot, q, registry.pose_inputs(metrics), chunk=chunk, progress=progress)
    valid = np.ones(q.shape[:-1], dtype=bool)
    for v in raw.values():
        valid &= ~np.isnan(v)
    munits = registry.units(robot.units)
    data: Variables = {}
    for name, v in raw.items():
        spec = registry.METRICS[name]
        if spec.boolean:
            arr: np.ndarray = np.nan_to_num(v, nan=0.0).astype(bool)
        else:
            arr = np.where(valid, v, np.nan)
        data[name] = (arr, {"long_name": spec.long_name, "units": munits[spec.unit]})
    valid_attrs = {"long_name": "pose could be evaluated (no zero-length cable)", "units": "1"}
    data["valid"] = (valid, valid_attrs)
    margins = {}
    if "wfw" in metrics:
        margins["wfw"] = wrench_feasibility(robot, q, sets["desired_wrenches"])
    if "dw" in metrics:
        margins["dw"] = dynamic_margin(
            robot, q, sets["desired_accelerations"], speed=sets["desired_speed"]
        )
    if "clearance" in metrics or "ifw" in metrics:
        # A pose where some pair cannot be judged is NaN: not valid, and not free.
        least = clearance(robot, q)
        for name in ("clearance", "ifw"):
            if name in metrics:
                spec = registry.METRICS[name]
                value = ~np.isnan(least) & (least >= 0.0) if spec.boolean else least
                data[name] = (value, {"long_name": spec.long_name, "units": munits[spec.unit]})
    if "braking_mcs" in metrics:
        got = braking_mcs(robot, q, sets["braking_directions"])
        spec = registry.METRICS["braking_mcs"]
        valid &= ~np.isnan(got.speed)  # NaN where the pose has no wrench set
        data["braking_mcs"] = (got.speed, {"long_name": spec.long_name, "units": munits[spec.unit]})
        data["braking_mcs_direction"] = (
            got.index.astype(np.int32),
            {
                "long_name": "index of the direction of braking_mcs in the attribute directions",
                "units": "1",
                "directions": got.directions.ravel().tolist(),
            },
        )
    for name, margin in margins.items():
        valid &= ~np.isnan(margin)
        spec = registry.METRICS[name]
        desc, unit = spec.long_name, spec.unit
        data[f"{name}_margin"] = (margin, {"long_name": f"{desc}: margin", "units": munits[unit]})
        data[name] = (np.nan_to_num(margin, nan=-1.0) >= 0.0, {"long_name": desc, "units": "1"})
    data["valid"] = (valid, valid_attrs)
    return data


def _streamed(
    robot: Robot,
    grid: Grid,
    red: Reduction,
    metrics: Sequence[str],
    cells: range,
    chunk: int | None,
    progress: Callable[[int], None] | None,
    sets: Mapping[str, Any],
) -> Variables:
    """:func:`_pose_variables` at the kept ``cells`` (flat C-order indices of the kept
    grid), folded over the reduced axes: arrays ``(len(cells),)``.

    Poses stream in the reduced grid's order (kept cells in C order, every combination of
    the reduced axes in C order within each: the grid's own order when the reduced axes
    are its last varying ones), in slices of :data:`SLICE_POSES` poses or one compiled
    batch, whichever is more. XLA's last bits of a pose can depend on its position in a
    compiled chunk (measured: up to 3 ulp of SEACM on the spatial robot at the chunk's last
    position), so the slices start on batch boundaries of that order counted from the whole
    grid's first pose, and a range of cells that starts elsewhere (a store block) is preceded
    by copies of its first pose: every pose takes the position of a one-call evaluation.
    """
    # XLA's rounding depends on the compiled batch size: compile at the size a one-call
    # evaluation of the whole grid uses (a caller's pin, a store block's, is the same).
    batch = FIXED_BATCH.get() or compiled_batch(grid, chunk)
    with fixed_batch(batch):
        kept = kept_grid(grid, red)
        kept_axes = [i for i, a in enumerate(grid.axes) if not a.fixed and a.name not in red.axes]
        folded_axes = [i for i, a in enumerate(grid.axes) if a.name in red.axes]
        counts = tuple(len(grid.axes[i].values) for i in folded_axes)
        n_combos = math.prod(counts)
        values = [np.asarray(a.values) for a in grid.axes]
        first, last = cells.start * n_combos, cells.stop * n_combos
        step = max(batch, SLICE_POSES // batch * batch)
        acc: dict[str, np.ndarray] = {}
        attrs: dict[str, dict[str, Any]] = {}
        for begin in range(first - first % batch, last, step):
            index = np.arange(max(begin, first), min(begin + step, last))
            cell, combo = np.divmod(index, n_combos)
            q = np.empty((index.size, len(values)))
            # Every varying axis reduced: one kept cell, nothing to unravel (numpy refuses to).
            at_cell = np.unravel_index(cell, kept.shape) if kept.shape else ()
            for col, ix in zip(kept_axes, at_cell, strict=True):
                q[:, col] = values[col][ix]
            for col, ix in zip(folded_axes, np.unravel_index(combo, counts), strict=True):
                q[:, col] = values[col][ix]
            for col, a in enumerate(grid.axes):
                if a.fixed:
                    q[:, col] = a.values[0]
            pad = index[0] - begin  # poses before the first cell's, in the first slice only
            if pad:
                q = np.concatenate([np.repeat(q[:1], pad, axis=0), q])
            part = _pose_variables(robot, q, metrics, chunk, progress, sets)
            # Contiguous runs of one cell: fold each run, then the runs into the accumulator.
            local = cell - cells.start
            starts = np.flatnonzero(np.r_[True, local[1:] != local[:-1]])
            for name, (v, var_attrs) in part.items():
                if name in _NOT_FOLDED:
                    continue
                floats, logical = _FOLDS[red.op]
                fold = logical if v.dtype == bool else floats
                if name not in acc:
                    acc[name] = np.full(len(cells), _IDENTITY[red.op, v.dtype == bool], v.dtype)
                    attrs[name] = var_attrs
                runs = fold.reduceat(v[pad:], starts)
                at = local[starts]
                acc[name][at] = fold(acc[name][at], runs)
        return {name: (acc[name], attrs[name]) for name in acc}


def reduced_cells(
    robot: Robot,
    grid: Grid,
    red: Reduction,
    metrics: Sequence[str],
    cells: range,
    *,
    chunk: int | None = None,
    desired_wrenches: object = None,
    desired_accelerations: object = None,
    desired_speed: float = 0.0,
    braking_directions: int | ArrayLike = BRAKING_DIRECTIONS,
) -> dict[str, np.ndarray]:
    """The variables of ``evaluate_grid(robot, grid, metrics, chunk=chunk, reduce=red,
    ...)`` at the kept ``cells`` only (flat C-order indices of the kept grid), as
    ``(len(cells),)`` arrays: one store block's, with the same bits as the whole-grid run
    (the desired sets as :func:`evaluate_grid` takes them)."""
    sets = {
        "desired_wrenches": desired_wrenches,
        "desired_accelerations": desired_accelerations,
        "desired_speed": desired_speed,
        "braking_directions": braking_directions,
    }
    out = _streamed(robot, grid, red, metrics, cells, chunk, None, sets)
    return {name: v for name, (v, _) in out.items()}


def reduction_attrs(robot: Robot, grid: Grid, red: Reduction) -> dict[str, object]:
    """The Dataset attributes recording ``red`` over ``grid``: ``reduce_op``,
    ``reduce_axes`` and ``reduce_units`` (space-separated) and ``reduce_<axis>`` (its values)
    per reduced axis."""
    units = _units(robot)
    out: dict[str, object] = {
        "reduce_op": red.op,
        "reduce_axes": " ".join(red.axes),
        "reduce_units": " ".join(units[a] for a in red.axes),
    }
    for a in grid.axes:
        if a.name in red.axes:
            out[f"reduce_{a.name}"] = list(a.values)
    return out


def _coords(robot: Robot, grid: Grid, skip: Sequence[str] = ()) -> dict[str, object]:
    """The Dataset coordinates of ``grid``'s axes, less the reduced ones (``skip``)."""
    units = _units(robot)
    coords: dict[str, object] = {}
    for a in grid.axes:
        if a.name in skip:
            continue
        attrs = {"units": units[a.name], "periodic": int(a.periodic), "step": a.step}
        coords[a.name] = (
            (a.name, np.asarray(a.values), attrs) if not a.fixed else ((), a.values[0], attrs)
        )
    return coords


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
