"""The ``cablecap`` command line: the paper's case studies, workspaces, single poses, models.

Every command takes MODEL as a built-in robot name (``cablecap robots`` lists them) or a
model file (TOML, CASPR ``*_bodies.xml`` or WireX ``*.wcrfx``). Bad usage or bad input
exits with code 2 and one line on standard error, never a traceback, and is found before
JAX loads: the arguments, the model file, metric names, grids and paths are checked by the
library's JAX-free modules (:mod:`cablecap.registry`, :mod:`cablecap.grid`, the model and
its loaders) before a command calls :func:`_kernels`.

Commands that take more than a second show their progress on standard error (a bar on a
terminal, a line per stage and per tenth of it otherwise; ``--quiet`` turns it off), from
the library's ``progress`` callbacks (:mod:`cablecap._progress`); standard output holds the
result alone.

Compiled kernels are kept in JAX's persistent compilation cache (``$CABLECAP_CACHE_DIR``,
else the user's cache directory), so only the first run of a command compiles; the global
``--no-cache`` option or ``CABLECAP_NO_CACHE=1`` turn that off. Heavy modules (xarray,
dask, matplotlib) are imported by the commands that need them, not here.
"""

from __future__ import annotations

import functools
import math
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from types import TracebackType
from typing import Annotated, Any, NoReturn

import numpy as np
import typer

from . import _cache, _choices, _json, registry
from ._curve import check_waypoint_path
from ._design_space import check_constraints, check_objective, check_vary
from ._errors import CablecapError, InputError
from ._progress import counter
from ._version import __version__
from .grid import Grid, make_grid, reduction
from .model import Robot
from .robots import BUILTIN


def _without_flag_types[P](params: list[P]) -> list[P]:
    """Flags take no value, yet typer's help writes a type after them (``--deg <bool>``,
    ``--help <bool>``): an empty metavar there, which both help formatters print as is."""
    for p in params:
        if getattr(p, "is_flag", False) and getattr(p, "metavar", "") is None:
            p.metavar = ""  # type: ignore[attr-defined]
    return params


class _Command(typer.core.TyperCommand):
    """A command whose --help shows no type after its flags."""

    def get_params(self, ctx: Any) -> list[Any]:
        return _without_flag_types(super().get_params(ctx))


#: click's usage errors (a missing or unknown option, a value of the wrong type, an unknown
#: command) and the one that asks for the help, from the module defining typer.BadParameter:
#: click itself, or the copy of it a newer typer vendors (typer exports neither).
_CLICK_ERRORS = sys.modules[typer.BadParameter.__module__]
_UsageError: type[Exception] = _CLICK_ERRORS.UsageError
_NoArgsIsHelp: type[Exception] | tuple[()] = getattr(_CLICK_ERRORS, "NoArgsIsHelpError", ())


def _one_line_usage[T](call: Callable[[], T]) -> T:
    """``call()``, a click usage error turned into this module's one line and exit code 2
    (click writes the usage, a hint and a box)."""
    try:
        return call()
    except _NoArgsIsHelp:
        raise
    except _UsageError as exc:
        ctx = getattr(exc, "ctx", None)
        path = ctx.command_path if ctx is not None else "cablecap"
        _fail(f"{exc.format_message()} (see '{path} --help')")  # type: ignore[attr-defined]


class _Group(typer.core.TyperGroup):
    """The ``cablecap`` group: its --help shows no type after its flags, and a usage error
    (of the group's options, the command's name or the command's options) is one line."""

    def get_params(self, ctx: Any) -> list[Any]:
        return _without_flag_types(super().get_params(ctx))

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        return _one_line_usage(lambda: super(_Group, self).parse_args(ctx, args))

    def invoke(self, ctx: Any) -> Any:
        # Resolves the command and parses its arguments, then runs it.
        return _one_line_usage(lambda: super(_Group, self).invoke(ctx))


app = typer.Typer(
    cls=_Group,
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Motion capability of cable-driven robots (available acceleration set, SEACM, MCS).",
)


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"cablecap {__version__}")
        raise typer.Exit()


@app.callback()
def _options(
    ctx: typer.Context,
    no_cache: Annotated[
        bool,
        typer.Option(
            "--no-cache",
            envvar=_cache.NO_CACHE_ENV,
            help="do not read or keep compiled kernels on disk (cablecap's and JAX's caches)",
        ),
    ] = False,
    cache_dir: Annotated[
        Path | None,
        typer.Option(
            envvar=_cache.CACHE_DIR_ENV,
            help="compilation cache folder (default: the user's cache directory)",
        ),
    ] = None,
    version: Annotated[
        bool,
        typer.Option("--version", callback=_print_version, is_eager=True, help="print the version"),
    ] = False,
) -> None:
    if no_cache:
        ctx.call_on_close(_cache.disable_program_cache())
        return
    folder = cache_dir.expanduser() if cache_dir is not None else _cache.default_cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        # Not worth failing the command for: it just compiles, as with --no-cache.
        reason = exc.strerror or str(exc)
        typer.echo(f"cablecap: warning: no compilation cache ({folder}: {reason})", err=True)
        return
    # Turned on by the command once its input is checked (_kernels): JAX loads only then.
    ctx.meta[_CACHE_FOLDER] = folder


#: ``click.Context.meta`` key of the compilation cache folder the global options chose.
_CACHE_FOLDER = "cablecap.cache_folder"


def _kernels(ctx: typer.Context) -> None:
    """The input is checked: from here on the command computes. Turns JAX's compilation
    cache on in the folder the global options chose (which imports JAX), restored when the
    command ends, so that the app run inside a Python process (tests, notebooks) leaves
    that process's JAX options as they were."""
    folder = ctx.meta.pop(_CACHE_FOLDER, None)
    if folder is not None:
        ctx.find_root().call_on_close(_cache.scoped_compilation_cache(folder))


class _Bar:
    """A command's progress on standard error, fed by the library's ``progress(stage,
    done, total)`` callbacks (:mod:`cablecap._progress`): a rich bar on a terminal; else
    a line ``TITLE: STAGE DONE/TOTAL`` as each stage starts and at each tenth of it (each
    10 units where the total is unknown), so that logs stay short and standard output
    holds the result alone. ``quiet``: nothing."""

    def __init__(self, title: str, *, quiet: bool = False) -> None:
        self.title = title
        self.quiet = quiet
        self._live: Any = None
        self._task: Any = None
        self._stage: str | None = None
        self._shown = -1  # the last tenth (or ten units) written of the current stage

    def __enter__(self) -> _Bar:
        if not self.quiet and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._live = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=True,
            )
            self._live.start()
            self._task = self._live.add_task(self.title, total=None)
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._live is not None:
            self._live.stop()
            self._live = None

    def __call__(self, stage: str, done: int, total: int | None) -> None:
        if self.quiet:
            return
        if self._live is not None:
            self._live.update(
                self._task, description=f"{self.title}: {stage}", completed=done, total=total
            )
            return
        new = stage != self._stage
        if new:
            self._stage, self._shown = stage, -1
        if total is None:
            mark = done // 10
        else:
            mark = 10 * done // total if total > 0 else 10
        if mark > self._shown and (new or total != 1):
            self._shown = mark
            count = "" if total == 1 else f" {done}" if total is None else f" {done}/{total}"
            typer.echo(f"{self.title}: {stage}{count}", err=True)

    def note(self, message: str) -> None:
        """A line of the command's own on standard error, above a live bar."""
        if self._live is not None:
            self._live.console.print(message, markup=False, highlight=False)
        else:
            typer.echo(message, err=True)


def _fail(message: str) -> NoReturn:
    """``cablecap: error: MESSAGE`` on standard error, on one line, and exit code 2."""
    typer.echo(f"cablecap: error: {' '.join(message.split())}", err=True)
    raise typer.Exit(2)


def _guard[F: Callable[..., Any]](fn: F) -> F:
    """Turn the project's errors (and unreadable files) into exit code 2 with one line."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except CablecapError as exc:
            _fail(str(exc))
        except OSError as exc:
            _fail(f"{exc.filename or ''}: {exc.strerror or exc}".lstrip(": "))

    return wrapper  # type: ignore[return-value]


def _numbers(text: str, what: str) -> list[float]:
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
) -> Robot:
    """A built-in robot by name or a model file, with optional overrides."""
    lo = _numbers(f_min, "--f-min") if f_min is not None else None
    hi = _numbers(f_max, "--f-max") if f_max is not None else None
    lo_arg = lo[0] if lo is not None and len(lo) == 1 else lo
    hi_arg = hi[0] if hi is not None and len(hi) == 1 else hi
    if model in BUILTIN:
        if tau_max is not None:
            raise InputError(f"--tau-max: the built-in robot {model!r} has no actuated joint")
        robot = BUILTIN[model]()
        if lo is not None or hi is not None:
            robot = robot.with_force_bounds(lo_arg, hi_arg)
    elif Path(model).exists():
        from .modelfile import load

        taus = _numbers(tau_max, "--tau-max") if tau_max is not None else None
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
        robot = robot.with_gravity(_numbers(gravity, "--gravity"))
    return robot


ModelArg = Annotated[str, typer.Argument(help="built-in robot name or model file")]
FMinOpt = Annotated[
    str | None, typer.Option("--f-min", help="minimum cable force, N: one value or one per cable")
]
FMaxOpt = Annotated[
    str | None, typer.Option("--f-max", help="maximum cable force, N: one value or one per cable")
]
GravityOpt = Annotated[str | None, typer.Option(help="gravity vector gx,gy,gz in m/s^2")]
CableSetOpt = Annotated[str | None, typer.Option(help="CASPR cable set id")]
TauMaxOpt = Annotated[
    str | None,
    typer.Option(
        "--tau-max",
        help="joint actuator bounds of a hybrid robot (+-value, N m or N): one value or "
        "one per actuated coordinate",
    ),
]
QuietOpt = Annotated[bool, typer.Option("--quiet", help="no progress on standard error")]


@app.command(cls=_Command)
@_guard
def robots() -> None:
    """List the built-in robots."""
    for name, factory in BUILTIN.items():
        r = factory()
        doc = (factory.__doc__ or "").strip().splitlines()[0]
        typer.echo(f"{name:15s} d={r.dof} m={r.n_cables}  {doc}")


@app.command(cls=_Command)
@_guard
def pose(
    ctx: typer.Context,
    model: ModelArg,
    q: Annotated[str, typer.Option("--q", help="pose, comma-separated, in the robot's order")],
    deg: Annotated[bool, typer.Option("--deg", help="angles given in degrees")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
    metrics: Annotated[
        str | None,
        typer.Option(
            help="comma-separated: " + ",".join(registry.names("pose")) + " (default all)"
        ),
    ] = None,
    f_min: FMinOpt = None,
    f_max: FMaxOpt = None,
    gravity: GravityOpt = None,
    cable_set: CableSetOpt = None,
    tau_max: TauMaxOpt = None,
) -> None:
    """Every metric at one pose (or those of --metrics), with its unit.

    Also the SEACM's method: exact (facets) or bounds.
    """
    names = _metric_names(metrics, ("pose",)) if metrics is not None else registry.names("pose")
    robot = load_model(
        model, f_min=f_min, f_max=f_max, gravity=gravity, cable_set=cable_set, tau_max=tau_max
    )
    values = np.asarray(_numbers(q, "--q"))
    if values.shape != (robot.dof,):
        raise InputError(
            f"--q: robot {robot.name!r} needs {robot.dof} values "
            f"({', '.join(robot.coordinates)}), got {values.size}"
        )
    if deg:
        rad = np.array([u == "rad" for u in robot.units])
        values = np.where(rad, np.deg2rad(values), values)
    _kernels(ctx)
    from .bounds import EXACT
    from .metrics import evaluate, seacm_bounds, work_estimate

    out = evaluate(robot, values, names)
    result: dict[str, Any] = {
        "robot": robot.name,
        "q": dict(zip(robot.coordinates, values.tolist(), strict=True)),
    }
    for name, v in out.items():
        x = float(v)
        result[name] = bool(x) if registry.METRICS[name].boolean and not math.isnan(x) else x
    # Too many facets to enumerate: say so, with the certified lower bound and the gap.
    result["method"] = work_estimate(robot).method
    method_line = result["method"]
    if result["method"] != EXACT and "seacm" in result:
        result["seacm_lower"] = lower = float(seacm_bounds(robot, values).lower)
        if not math.isnan(result["seacm"]) and not math.isnan(lower):
            method_line = method_line[:-1] + f", gap {result['seacm'] - lower:.6g})"
    if as_json:
        typer.echo(_json.dumps(result, notes=_pose_notes(result)))
        return
    typer.echo(_pose_header(robot, values, deg))
    units = registry.units(robot.units)
    for name in names:
        typer.echo(_pose_line(name, result[name], units[registry.METRICS[name].unit]))
    if "seacm_lower" in result:
        typer.echo(_pose_line("seacm_lower", result["seacm_lower"], units["accel"]))
    typer.echo(f"  method: {method_line}")


def _metric_names(text: str, scopes: tuple[registry.Scope, ...]) -> tuple[str, ...]:
    """The metrics of a ``--metrics`` option, checked against the registry's ``scopes``."""
    names = tuple(dict.fromkeys(m.strip() for m in text.split(",") if m.strip()))
    problem = registry.unknown(names, scopes) if names else "no metric given"
    if problem:
        raise InputError(f"--metrics {text!r}: {problem}")
    return names


def _pose_header(robot: Robot, q: np.ndarray, deg: bool) -> str:
    """``robot NAME  q = q1=0 deg, q2=150 deg``: each coordinate with its unit, angles in
    degrees when the user gave degrees (``q`` is in radians for angles)."""
    parts = []
    for name, unit, v in zip(robot.coordinates, robot.units, q.tolist(), strict=True):
        if deg and unit == "rad":
            v, unit = math.degrees(v), "deg"
        parts.append(f"{name}={v:.6g} {unit}")
    return f"robot {robot.name}  q = " + ", ".join(parts)


def _pose_line(name: str, value: Any, unit: str) -> str:
    """One metric of ``cablecap pose``'s text: 6 significant digits and its unit
    (:func:`cablecap.registry.readable`; conditions and dimensionless values have none);
    ``--json`` keeps full precision."""
    if isinstance(value, bool):
        return f"  {name:12s} {value}"
    text = f"{value:.6g}"
    if unit != "1" and math.isfinite(value):
        text += f" {registry.readable(unit)}"
    return f"  {name:12s} {text}"


def _pose_notes(result: dict[str, Any]) -> dict[str, str]:
    """Why a metric of :func:`pose` is not a finite number (the ``<name>_note`` of --json)."""
    undefined = "undefined at this pose (degenerate: e.g. a cable of zero length)"
    notes = dict.fromkeys(result, undefined)
    if result.get("kappa") == 0.0 and result.get("speed_bound") == math.inf:
        notes["speed_bound"] = "kappa = 0: no Coriolis bound, so eq. (14) limits no speed"
    return notes


def _parse_axis(
    text: str, deg: bool, units: dict[str, str], option: str
) -> tuple[str, tuple[float, ...]]:
    name, sep, spec = text.partition("=")
    if not sep:
        raise InputError(f"{option} {text!r}: expected NAME=START:STOP:STEP")
    parts = spec.split(":")
    if len(parts) != 3:
        raise InputError(f"{option} {text!r}: expected NAME=START:STOP:STEP")
    nums = tuple(_numbers(p, f"{option} {name}")[0] if p.strip() else math.nan for p in parts)
    if name in units and deg and units[name] == "rad":
        nums = tuple(math.radians(v) for v in nums)
    return name.strip(), nums


def _grid(
    robot: Robot,
    axis: list[str] | None,
    fix: list[str] | None,
    deg: bool,
    option: str = "--axis",
) -> Grid:
    """The grid of ``--axis NAME=START:STOP:STEP`` and ``--fix NAME=VALUE`` options; errors
    name the ranges' option as ``option`` (the design command's is ``--region``)."""
    units = dict(zip(robot.coordinates, robot.units, strict=True))
    ranges = dict(_parse_axis(a, deg, units, option) for a in axis or [])
    fixed = {}
    for f in fix or []:
        name, sep, value = f.partition("=")
        if not sep:
            raise InputError(f"--fix {f!r}: expected NAME=VALUE")
        v = _numbers(value, f"--fix {name}")[0]
        fixed[name.strip()] = math.radians(v) if deg and units.get(name.strip()) == "rad" else v
    return make_grid(robot, ranges, fixed)  # type: ignore[arg-type]


def _desired_boxes(
    robot: Robot, wrench_box: str | None, accel_box: str | None
) -> dict[str, list[float]]:
    """The half-widths of --wrench-box and --accel-box, by evaluate_grid's keyword."""
    out: dict[str, list[float]] = {}
    for key, text, flag in (
        ("desired_wrenches", wrench_box, "--wrench-box"),
        ("desired_accelerations", accel_box, "--accel-box"),
    ):
        if text is not None:
            half = _numbers(text, flag)
            if len(half) != robot.dof:
                raise InputError(f"{flag}: needs {robot.dof} half-widths, got {len(half)}")
            out[key] = half
    return out


#: ``cablecap workspace``'s default metrics.
_WORKSPACE_METRICS = ("seacm", "kappa", "sw", "pcw", "wcw", "mcs")


def _reduce(specs: list[str] | None) -> dict[str, str] | None:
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


@app.command(cls=_Command)
@_guard
def workspace(
    ctx: typer.Context,
    model: ModelArg,
    out: Annotated[Path, typer.Option("--out", help="output file, .nc or .zarr")],
    axis: Annotated[
        list[str] | None, typer.Option("--axis", help="NAME=START:STOP:STEP (repeatable)")
    ] = None,
    fix: Annotated[list[str] | None, typer.Option("--fix", help="NAME=VALUE (repeatable)")] = None,
    metrics: Annotated[
        str | None,
        typer.Option(
            help="comma-separated: " + ",".join(registry.names()) + " (default "
            f"{','.join(_WORKSPACE_METRICS)}; under --reduce without the grid metrics)"
        ),
    ] = None,
    reduce: Annotated[
        list[str] | None,
        typer.Option(
            "--reduce",
            help="AXES=OP, e.g. a,b,c=min: fold those axes away as the grid streams; min: "
            "worst case (total-orientation workspace), max: best (repeatable, one OP)",
        ),
    ] = None,
    deg: Annotated[bool, typer.Option("--deg", help="angle ranges in degrees")] = False,
    chunk: Annotated[int | None, typer.Option(help="poses per compiled call")] = None,
    quiet: QuietOpt = False,
    f_min: FMinOpt = None,
    f_max: FMaxOpt = None,
    gravity: GravityOpt = None,
    cable_set: CableSetOpt = None,
    tau_max: TauMaxOpt = None,
    chunk_poses: Annotated[
        int | None, typer.Option(help=".zarr: poses per block (Zarr chunk); default automatic")
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(help=".zarr: dask.distributed scheduler ADDRESS; default local threads"),
    ] = None,
    device: Annotated[
        str | None, typer.Option(help="cpu or gpu (JAX platform); default JAX's choice")
    ] = None,
    wrench_box: Annotated[
        str | None,
        typer.Option(help="wfw: desired external wrench box, half-widths w1,...,wd (N, N m)"),
    ] = None,
    accel_box: Annotated[
        str | None, typer.Option(help="dw: desired acceleration box, half-widths a1,...,ad")
    ] = None,
    speed: Annotated[float, typer.Option(help="dw: joint speed bound ||qdot||")] = 0.0,
) -> None:
    """Evaluate metrics over a grid of poses.

    The result is an xarray Dataset, saved as NetCDF (.nc) or Zarr (.zarr).

    A .zarr output is written block by block and is resumable: the same command after an
    interruption skips the finished blocks; other settings into the same store are refused.
    With --reduce a,b,c=min the output keeps the min over those axes (every orientation of
    the box: the total-orientation workspace), with =max the max (the best orientation).
    """
    if device is not None and device not in _choices.DEVICES:
        raise InputError(f"--device must be one of {', '.join(_choices.DEVICES)}, got {device!r}")
    if chunk_poses is not None and chunk_poses < 1:
        raise InputError(f"--chunk-poses must be at least 1, got {chunk_poses}")
    suffix = out.suffix.lower()
    if suffix not in (".nc", ".zarr"):
        raise InputError(f"--out {str(out)!r}: the file name must end in .nc or .zarr")
    if suffix != ".zarr" and (scheduler is not None or chunk_poses is not None):
        raise InputError("--scheduler and --chunk-poses need a .zarr output")
    robot = load_model(
        model, f_min=f_min, f_max=f_max, gravity=gravity, cable_set=cable_set, tau_max=tau_max
    )
    reduced = _reduce(reduce)
    if metrics is not None:
        names = list(_metric_names(metrics, ("pose", "grid", "desired")))
    else:  # the grid metrics (MCS) have no reduction
        grid_scope = registry.names("grid") if reduced else ()
        names = [m for m in _WORKSPACE_METRICS if m not in grid_scope]
    grid = _grid(robot, axis, fix, deg)
    if reduced is not None:
        reduction(grid, reduced, names)
    boxes = _desired_boxes(robot, wrench_box, accel_box)
    if "wfw" in names and "desired_wrenches" not in boxes:
        raise InputError("--metrics wfw needs --wrench-box")
    t0 = time.perf_counter()
    _kernels(ctx)
    from .metrics import box
    from .store import device_scope, run_grid
    from .workspace import evaluate_grid

    sets: dict[str, Any] = {k: box(v) for k, v in boxes.items()}
    sets["desired_speed"] = speed
    with _Bar(f"{robot.name}: workspace", quiet=quiet) as bar:
        if suffix == ".zarr":
            run_grid(
                robot,
                grid,
                names,
                out,
                chunk_poses=chunk_poses,
                scheduler=scheduler,
                chunk=chunk,
                device=device,
                reduce=reduced,
                progress=lambda done, total: bar("blocks", done, total),
                **sets,
            )
        else:
            with device_scope(device):
                # evaluate_grid reports each pose once (one fused kernel for every metric).
                ds = evaluate_grid(
                    robot,
                    grid,
                    names,
                    chunk=chunk,
                    progress=counter(bar, "poses", grid.size),
                    reduce=reduced,
                    **sets,
                )
            bar("writing", 0, 1)
            ds.to_netcdf(out)
    if not quiet:
        typer.echo(f"wrote {out} ({grid.size} poses, {time.perf_counter() - t0:.1f} s)", err=True)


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


def _waypoints(robot: Robot, text: str | None, path: Path | None, deg: bool) -> np.ndarray:
    """The waypoints ``(k, d)`` of ``--waypoints "q;q;..."`` or ``--path FILE``, in radians
    for angles (``--deg`` converts the coordinates whose unit is rad)."""
    if text is not None and path is None:
        parts = [p for p in text.split(";") if p.strip()]
        rows = [_numbers(p, f"--waypoints (waypoint {k + 1})") for k, p in enumerate(parts)]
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


@app.command(cls=_Command)
@_guard
def trajectory(
    ctx: typer.Context,
    model: ModelArg,
    out: Annotated[Path, typer.Option("--out", help="output NetCDF file (.nc)")],
    waypoints: Annotated[
        str | None,
        typer.Option(help='waypoints "q;q;...", each q comma-separated in the robot\'s order'),
    ] = None,
    path: Annotated[
        Path | None,
        typer.Option(
            "--path", help="waypoints file: .npy (k, d) array, or CSV (one waypoint a line)"
        ),
    ] = None,
    deg: Annotated[bool, typer.Option("--deg", help="angles given in degrees")] = False,
    n: Annotated[int, typer.Option("--n", help="grid points along the path")] = 301,
    method: Annotated[
        str, typer.Option(help="tension method: min_norm, min_sum, closed_form, ...")
    ] = "min_norm",
    figures: Annotated[
        Path | None,
        typer.Option(help="folder for the figures (phase plane, tensions; PNG and PDF)"),
    ] = None,
    quiet: QuietOpt = False,
    f_min: FMinOpt = None,
    f_max: FMaxOpt = None,
    gravity: GravityOpt = None,
    cable_set: CableSetOpt = None,
    tau_max: TauMaxOpt = None,
) -> None:
    """The time-optimal motion along a path.

    It is saved as NetCDF with its cable forces.

    The waypoints are joined by a cubic spline (the polyline itself when collinear). The
    Dataset holds the exact profile (TOPP-RA in the available wrench set) and, beside it,
    the conservative task scaling of eq. (21) on the same path without the MCS cap.
    """
    if out.suffix.lower() != ".nc":
        raise InputError(f"--out {str(out)!r}: the file name must end in .nc")
    robot = load_model(
        model, f_min=f_min, f_max=f_max, gravity=gravity, cable_set=cable_set, tau_max=tau_max
    )
    # Checked here too, so that the message names the options as typed.
    methods = _choices.TENSION_METHODS
    if method not in methods:
        raise InputError(f"--method must be one of {', '.join(methods)}, got {method!r}")
    _choices.check_actuated_method(robot, method)
    if n < 2:
        raise InputError(f"--n must be at least 2, got {n}")
    w = _waypoints(robot, waypoints, path, deg)
    check_waypoint_path(robot, w, n)
    _kernels(ctx)
    from .motion import trajectory as motion

    with _Bar(f"{robot.name}: trajectory", quiet=quiet) as bar:
        ds = motion(robot, w, n=n, method=method, progress=bar)
        bar("writing", 0, 1)
        ds.to_netcdf(out)
        bar.note(
            f"{robot.name}: time-optimal {ds.attrs['duration_s']:.4g} s, conservative "
            f"(eq. 21) {ds.attrs['conservative_duration_s']:.4g} s; wrote {out}"
        )
        if figures is not None:
            bar("figures", 0, 1)
            for written in _trajectory_figures(ds, figures):
                bar.note(f"wrote {written}")


def _trajectory_figures(ds: Any, folder: Path) -> list[Path]:
    """The phase plane and the tensions of a :func:`cablecap.motion.trajectory`, PNG and PDF."""
    import matplotlib.pyplot as plt

    from . import plot

    robot, units = ds.attrs["robot"], ds.s.attrs["units"]
    written: list[Path] = []
    fig, ax = plt.subplots(figsize=(6.4, 4.8), layout="constrained")
    plot.phase_plane(
        ds.s.values,
        ds.sd.values,
        ds.sd_max.values,
        conservative=ds.conservative_sd.values,
        ax=ax,
        s_units=units if " " not in units else "",
        title=f"{robot}: time-optimal {ds.attrs['duration_s']:.3g} s, "
        f"conservative {ds.attrs['conservative_duration_s']:.3g} s",
    )
    written.extend(plot.save(fig, folder / "phase_plane"))
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6.4, 4.8), layout="constrained")
    plot.tension_profiles(
        ds.t.values,
        ds.forces.values,
        ds.f_min.values,
        ds.f_max.values,
        ax=ax,
        cables=[str(c) for c in ds.cable.values],
        title=f"{robot}: cable forces ({ds.attrs['tension_method']})",
    )
    written.extend(plot.save(fig, folder / "tensions"))
    plt.close(fig)
    return written


@app.command(cls=_Command)
@_guard
def paper(
    ctx: typer.Context,
    out: Annotated[Path, typer.Option("--out", help="output folder")] = Path("paper-out"),
    spatial_step: Annotated[
        float, typer.Option(help="grid step of the spatial study, m (paper: 0.01)")
    ] = 0.01,
    quiet: QuietOpt = False,
) -> None:
    """Run both case studies of the paper.

    It writes the figures, summary.json and report.md.
    """
    if not (spatial_step > 0 and math.isfinite(spatial_step)):
        raise InputError(f"--spatial-step must be positive, got {spatial_step}")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {str(out)!r} is a file, not a folder")
    t0 = time.perf_counter()
    _kernels(ctx)
    from .report import paper as run

    with _Bar("paper", quiet=quiet) as bar:
        result = run(out, spatial_step=spatial_step, progress=bar)
    s = result.summary
    typer.echo(
        f"planar: SW {100 * s['sw_fraction']:.1f} % ({s['sw_components']} region), "
        f"WCW {100 * s['wcw_fraction']:.1f} % ({s['wcw_components']} regions), "
        f"SEACM(q2) {s['seacm_q2']:.2f}, max {s['seacm_max']:.2f} at "
        f"({s['seacm_argmax_deg'][0]:g}, {s['seacm_argmax_deg'][1]:g}) deg, "
        f"MCS {s['mcs_max']:.2f} at ({s['mcs_argmax_deg'][0]:g}, {s['mcs_argmax_deg'][1]:g}) deg"
    )
    typer.echo(
        f"spatial: SW {100 * s['spatial_sw_fraction']:.1f} %, "
        f"WCW {100 * s['spatial_wcw_fraction']:.1f} %"
    )
    typer.echo(
        f"wrote {len(result.files)} files to {out}; wall time {time.perf_counter() - t0:.1f} s "
        f"(planar study {s['planar_time_s']:.1f} s)"
    )


@app.command(cls=_Command)
@_guard
def convert(
    source: Annotated[str, typer.Argument(help="model file or built-in name")],
    target: Annotated[Path, typer.Argument(help="output .toml file")],
    cable_set: CableSetOpt = None,
    tau_max: TauMaxOpt = None,
    f_min: FMinOpt = None,
    f_max: FMaxOpt = None,
    gravity: GravityOpt = None,
) -> None:
    """Convert a model to cablecap's TOML format.

    The model: a CASPR file, another TOML file or a built-in robot.
    """
    from .modelfile import save

    robot = load_model(
        source, f_min=f_min, f_max=f_max, gravity=gravity, cable_set=cable_set, tau_max=tau_max
    )
    save(robot, target)
    typer.echo(f"wrote {target}", err=True)


#: Default grids of the MCS check for the built-in robots (the paper's, the spatial one
#: at 0.02 m to keep the check quick).
_VALIDATION_GRIDS = {
    "paper-planar": (
        {"q1": (-math.pi, math.pi, math.pi / 180), "q2": (-math.pi, math.pi, math.pi / 180)},
        {},
    ),
    "paper-spatial": (
        {"x": (0.0, 1.0, 0.02), "y": (0.0, 1.0, 0.02), "z": (0.0, 1.0, 0.02)},
        {"a": 0.0, "b": 0.0, "c": 0.0},
    ),
}


@app.command("validate-mcs", cls=_Command)
@_guard
def validate_mcs_command(
    ctx: typer.Context,
    model: ModelArg,
    samples: Annotated[int, typer.Option(help="number of simulated states")] = 1000,
    axis: Annotated[
        list[str] | None, typer.Option("--axis", help="NAME=START:STOP:STEP (repeatable)")
    ] = None,
    fix: Annotated[list[str] | None, typer.Option("--fix", help="NAME=VALUE (repeatable)")] = None,
    deg: Annotated[bool, typer.Option("--deg", help="angle ranges in degrees")] = False,
    seed: Annotated[int, typer.Option(help="random seed")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
    controllability: Annotated[
        bool, typer.Option(help="also reach random nearby poses from rest (Theorem 2)")
    ] = False,
    quiet: QuietOpt = False,
    f_min: FMinOpt = None,
    f_max: FMaxOpt = None,
    gravity: GravityOpt = None,
    cable_set: CableSetOpt = None,
    tau_max: TauMaxOpt = None,
) -> None:
    """Check the MCS by braking simulations.

    Each brakes from V_max(q); the failures are counted.
    """
    robot = load_model(
        model, f_min=f_min, f_max=f_max, gravity=gravity, cable_set=cable_set, tau_max=tau_max
    )
    if samples < 1:
        raise InputError(f"--samples must be at least 1, got {samples}")
    if axis:
        grid = _grid(robot, axis, fix, deg)
    elif model in _VALIDATION_GRIDS:
        grid = make_grid(robot, *_VALIDATION_GRIDS[model])
    else:
        raise InputError(f"MODEL {model!r}: give the grid with --axis (and --fix)")
    t0 = time.perf_counter()
    _kernels(ctx)
    from dataclasses import asdict

    from .validate import positive_controllability, validate_mcs
    from .workspace import evaluate_grid

    with _Bar(f"{robot.name}: validate-mcs", quiet=quiet) as bar:
        ds = evaluate_grid(
            robot, grid, ("seacm", "kappa"), progress=counter(bar, "grid", grid.size)
        )
        out = asdict(validate_mcs(robot, ds, samples=samples, seed=seed, progress=bar))
        if controllability:
            check = positive_controllability(robot, ds, samples=samples, seed=seed, progress=bar)
            out["controllability_success_rate"] = check.success_rate
            out["controllability_worst_residual"] = check.worst_residual
    out.update(robot=robot.name, grid_poses=grid.size, wall_time_s=time.perf_counter() - t0)
    if as_json:
        typer.echo(_json.dumps(out))
    else:
        typer.echo(
            f"{robot.name}: {out['violations']} violations in {samples} braking manoeuvres "
            f"from V_max (residual {out['residual_violations']}, excursion "
            f"{out['excursion_violations']}); worst residual {out['worst_residual']:.2e}, "
            f"worst excursion {out['worst_excursion']:.4f} of the radius"
        )
        if controllability:
            typer.echo(
                f"{robot.name}: nearby poses reached from rest (Theorem 2) in "
                f"{100 * out['controllability_success_rate']:.1f} % of {samples} trials"
            )


def main() -> None:  # pragma: no cover - console entry point
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)


#: What ``cablecap design`` appends to the name of the robot it optimised.
OPTIMISED = " (optimised)"


def optimised_name(name: str) -> str:
    """The name of an optimised robot in the TOML ``cablecap design`` writes: ``"<name>
    (optimised)"``, once (a model optimised again keeps a single suffix)."""
    return name if name.endswith(OPTIMISED) else name + OPTIMISED


@app.command(cls=_Command)
@_guard
def design(
    ctx: typer.Context,
    model: ModelArg,
    out: Annotated[Path, typer.Option("--out", help="the optimised model, .toml")],
    vary: Annotated[
        list[str],
        typer.Option(
            help="GROUP=HALF_WIDTH (repeatable): platform-attachments, base-attachments (m), "
            "force-max (N), masses (kg), inertias (principal moments, kg m^2), frame-scale "
            "(relative: 0.2 scales the base points by 0.8..1.2)"
        ),
    ],
    region: Annotated[
        list[str] | None,
        typer.Option("--region", help="task region axis NAME=START:STOP:STEP (repeatable)"),
    ] = None,
    fix: Annotated[list[str] | None, typer.Option("--fix", help="NAME=VALUE (repeatable)")] = None,
    deg: Annotated[bool, typer.Option("--deg", help="angles in degrees")] = False,
    objective: Annotated[
        str, typer.Option(help="worst-seacm, mean-seacm, seacm-fraction or sw-fraction")
    ] = "worst-seacm",
    threshold: Annotated[float, typer.Option(help="seacm-fraction: the SEACM threshold")] = 0.0,
    axes: Annotated[
        str | None, typer.Option(help="attachment axes that vary (default: plane of motion)")
    ] = None,
    iterations: Annotated[int, typer.Option(help="optimiser iterations per stage")] = 40,
    temperatures: Annotated[
        str | None, typer.Option(help="surrogate temperature per stage, comma-separated")
    ] = None,
    force_budget: Annotated[
        float | None, typer.Option(help="force-max: sum of f_max at most this, N (SLSQP)")
    ] = None,
    min_cable_length: Annotated[
        float | None,
        typer.Option(help="every cable at least this long over the region, m (SLSQP)"),
    ] = None,
    report: Annotated[
        Path | None, typer.Option(help="report folder (default: OUT without .toml + '-report')")
    ] = None,
    quiet: QuietOpt = False,
    f_min: FMinOpt = None,
    f_max: FMaxOpt = None,
    gravity: GravityOpt = None,
    cable_set: CableSetOpt = None,
    tau_max: TauMaxOpt = None,
) -> None:
    """Optimise a robot's design over a region.

    Attachments, force bounds, masses, inertias or the frame's size are optimised for an
    objective over a task region (gradients by JAX, SciPy's L-BFGS-B; SLSQP with
    constraints); the optimised model and a before/after report are written.
    """
    if out.suffix.lower() != ".toml":
        raise InputError(f"--out {str(out)!r}: the model file name must end in .toml")
    if iterations < 1:
        raise InputError(f"--iterations must be at least 1, got {iterations}")
    if min_cable_length is not None and not (0 < min_cable_length < math.inf):
        raise InputError(f"--min-cable-length must be > 0 (m), got {min_cable_length}")
    robot = load_model(
        model, f_min=f_min, f_max=f_max, gravity=gravity, cable_set=cable_set, tau_max=tau_max
    )
    pairs = []
    for v in vary:
        group, sep, half = v.partition("=")
        if not sep:
            raise InputError(f"--vary {v!r}: expected GROUP=HALF_WIDTH")
        pairs.append((group.strip(), _numbers(half, f"--vary {group}")[0]))
    grid = _grid(robot, region, fix, deg, option="--region")
    groups, _ = check_vary(robot, pairs, axes)
    check_objective(objective)
    if not math.isfinite(threshold):
        raise InputError(f"--threshold must be finite, got {threshold}")
    check_constraints(robot, [g for g, _ in groups], force_budget, min_cable_length)
    stages = _numbers(temperatures, "--temperatures") if temperatures is not None else None
    folder = report if report is not None else out.with_name(out.stem + "-report")
    if folder.exists() and not folder.is_dir():
        raise InputError(f"--report {str(folder)!r} is a file, not a folder")
    t0 = time.perf_counter()
    _kernels(ctx)
    from . import design as dsn
    from ._design_report import write
    from .metrics import seacm
    from .modelfile import load, save

    spec = dsn.design(robot, pairs, axes)
    obj = dsn.objective(spec, grid, objective, threshold=threshold)
    with _Bar(f"{robot.name}: design", quiet=quiet) as bar:
        result = dsn.optimize(
            obj,
            temperatures=stages,
            max_iter=iterations,
            force_budget=force_budget,
            min_cable_length=min_cable_length,
            progress=bar,
        )
        bar("saving and checking the optimised model", 0, 1)
        save(replace(result.robot, name=optimised_name(robot.name)), out)
        # The saved file is the product: its objective is recomputed from it by the
        # engine's own SEACM kernel, not the design's differentiable one.
        check = dsn.reduce_objective(objective, seacm(load(out), grid.points()), obj.threshold)
        bar("report", 0, 1)
        files = write(folder, obj, grid, result, out, deg)
    typer.echo(
        f"{robot.name}: {objective} {result.before:.6g} -> {check:.6g} (recomputed from {out}) "
        f"over {grid.size} poses; {len(result.history)} evaluations, "
        f"{time.perf_counter() - t0:.1f} s; report: {len(files)} files in {folder}"
    )
