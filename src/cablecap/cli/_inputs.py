"""What commands read from their arguments, checked before JAX loads: models, numbers,
metric names, grid axes, reductions and waypoints."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import registry
from .._errors import InputError, ModelError
from ..grid import Grid, make_grid
from ..model import Robot
from ..robots import BUILTIN


def numbers(text: str, what: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"{what}: expected comma-separated numbers, got {text!r}") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise InputError(f"{what}: expected finite numbers, got {text!r}")
    return values


def load_model(
    model: str,
    *,
    f_min: str | None = None,
    f_max: str | None = None,
    gravity: str | None = None,
    cable_set: str | None = None,
    tau_max: str | None = None,
    cable_diameter: str | None = None,
) -> Robot:
    """A built-in robot by name or a model file, with optional overrides."""
    lo = numbers(f_min, "--f-min") if f_min is not None else None
    hi = numbers(f_max, "--f-max") if f_max is not None else None
    lo_arg = lo[0] if lo is not None and len(lo) == 1 else lo
    hi_arg = hi[0] if hi is not None and len(hi) == 1 else hi
    if model in BUILTIN:
        if tau_max is not None:
            raise InputError(f"--tau-max: the built-in robot {model!r} has no actuated joint")
        robot = BUILTIN[model]()
        if lo is not None or hi is not None:
            robot = robot.with_force_bounds(lo_arg, hi_arg)
    elif Path(model).exists():
        from ..modelfile import load

        taus = numbers(tau_max, "--tau-max") if tau_max is not None else None
        # The bounds go to load(): a WireX file without a usable f_max needs them there.
        robot = load(
            model,
            cable_set=cable_set,
            f_min=lo_arg,
            f_max=hi_arg,
            tau_max=taus[0] if taus is not None and len(taus) == 1 else taus,
        )
    else:
        raise InputError(
            f"MODEL {model!r} is neither a built-in robot ({', '.join(BUILTIN)}) nor a file"
        )
    if gravity is not None:
        robot = robot.with_gravity(numbers(gravity, "--gravity"))
    if cable_diameter is not None:
        d = numbers(cable_diameter, "--cable-diameter")
        try:
            robot = robot.with_cable_diameters(d[0] if len(d) == 1 else d)
        except ModelError as exc:
            raise InputError(f"--cable-diameter {cable_diameter!r}: {exc}") from None
    return robot


def metric_names(text: str, scopes: tuple[registry.Scope, ...]) -> tuple[str, ...]:
    """The metrics of a ``--metrics`` option, checked against the registry's ``scopes``."""
    names = tuple(dict.fromkeys(m.strip() for m in text.split(",") if m.strip()))
    problem = registry.unknown(names, scopes) if names else "no metric given"
    if problem:
        raise InputError(f"--metrics {text!r}: {problem}")
    return names


def parse_axis(
    text: str, deg: bool, units: dict[str, str], option: str
) -> tuple[str, tuple[float, ...]]:
    name, sep, spec = text.partition("=")
    if not sep:
        raise InputError(f"{option} {text!r}: expected NAME=START:STOP:STEP")
    parts = spec.split(":")
    if len(parts) != 3:
        raise InputError(f"{option} {text!r}: expected NAME=START:STOP:STEP")
    nums = tuple(numbers(p, f"{option} {name}")[0] if p.strip() else math.nan for p in parts)
    if name in units and deg and units[name] == "rad":
        nums = tuple(math.radians(v) for v in nums)
    return name.strip(), nums


def axes_grid(
    robot: Robot,
    axis: list[str] | None,
    fix: list[str] | None,
    deg: bool,
    option: str = "--axis",
) -> Grid:
    """The grid of ``--axis NAME=START:STOP:STEP`` and ``--fix NAME=VALUE`` options; errors
    name the ranges' option as ``option`` (the design command's is ``--region``)."""
    units = dict(zip(robot.coordinates, robot.units, strict=True))
    ranges = dict(parse_axis(a, deg, units, option) for a in axis or [])
    fixed = {}
    for f in fix or []:
        name, sep, value = f.partition("=")
        if not sep:
            raise InputError(f"--fix {f!r}: expected NAME=VALUE")
        v = numbers(value, f"--fix {name}")[0]
        fixed[name.strip()] = math.radians(v) if deg and units.get(name.strip()) == "rad" else v
    return make_grid(robot, ranges, fixed)  # type: ignore[arg-type]


def desired_boxes(
    robot: Robot, wrench_box: str | None, accel_box: str | None
) -> dict[str, list[float]]:
    """The half-widths of --wrench-box and --accel-box, by evaluate_grid's keyword."""
    out: dict[str, list[float]] = {}
    for key, text, flag in (
        ("desired_wrenches", wrench_box, "--wrench-box"),
        ("desired_accelerations", accel_box, "--accel-box"),
    ):
        if text is not None:
            half = numbers(text, flag)
            if len(half) != robot.dof:
                raise InputError(f"{flag}: needs {robot.dof} half-widths, got {len(half)}")
            out[key] = half
    return out


#: ``cablecap workspace``'s default metrics.
WORKSPACE_METRICS = ("seacm", "kappa", "sw", "pcw", "wcw", "mcs")


def reductions(specs: list[str] | None) -> dict[str, str] | None:
    """``{axis: op}`` from ``--reduce AXES=OP`` options (checked by the grid's reduction)."""
    if not specs:
        return None
    out: dict[str, str] = {}
    for spec in specs:
        axes, sep, op = spec.partition("=")
        names = [a.strip() for a in axes.split(",") if a.strip()]
        if not sep or not names or not op.strip():
            raise InputError(f"--reduce {spec!r}: expected AXES=OP, e.g. a,b,c=min")
        for name in names:
            if name in out:
                raise InputError(f"--reduce {spec!r}: axis {name!r} is reduced twice")
            out[name] = op.strip()
    return out


def _path_file(path: Path) -> list[list[float]]:
    """Waypoints from a file: ``.npy`` holds a (k, d) array; any other name is text, one
    waypoint a line, values separated by commas, ``#`` starting a comment."""
    try:
        if path.suffix.lower() == ".npy":
            data = np.load(path, allow_pickle=False)
        else:
            data = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
        rows = np.asarray(data, dtype=float)
    except ValueError as exc:
        raise InputError(f"--path {str(path)!r}: not a table of numbers ({exc})") from None
    if rows.ndim != 2:
        raise InputError(f"--path {str(path)!r}: expected a (k, d) array, got shape {rows.shape}")
    if not np.all(np.isfinite(rows)):
        raise InputError(f"--path {str(path)!r}: waypoints are not finite")
    return rows.tolist()


def read_waypoints(robot: Robot, text: str | None, path: Path | None, deg: bool) -> np.ndarray:
    """The waypoints ``(k, d)`` of ``--waypoints "q;q;..."`` or ``--path FILE``, in radians
    for angles (``--deg`` converts the coordinates whose unit is rad)."""
    if text is not None and path is None:
        parts = [p for p in text.split(";") if p.strip()]
        rows = [numbers(p, f"--waypoints (waypoint {k + 1})") for k, p in enumerate(parts)]
        source = "--waypoints"
    elif path is not None and text is None:
        rows = _path_file(path)
        source = f"--path {str(path)!r}"
    else:
        raise InputError('give the path by --waypoints "q;q;..." or by --path FILE (one of them)')
    for k, row in enumerate(rows):
        if len(row) != robot.dof:
            raise InputError(
                f"{source}: waypoint {k + 1} has {len(row)} values, robot {robot.name!r} needs "
                f"{robot.dof} ({', '.join(robot.coordinates)})"
            )
    if len(rows) < 2:
        raise InputError(f"{source}: a path needs at least 2 waypoints, got {len(rows)}")
    w = np.asarray(rows, dtype=float)
    if deg:
        w = np.where(np.array([u == "rad" for u in robot.units]), np.deg2rad(w), w)
    return w
