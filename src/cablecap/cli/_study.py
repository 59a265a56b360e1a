"""``cablecap robots``, ``cablecap pose`` and ``cablecap workspace``: the metrics at a pose
and over a grid."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from .. import _choices, _json, registry
from .._errors import InputError
from .._progress import counter
from ..grid import reduction
from ..model import Robot
from ..robots import BUILTIN
from ._app import Bar, kernels
from ._inputs import (
    WORKSPACE_METRICS,
    desired_boxes,
    metric_names,
    numbers,
    reductions,
)
from ._options import DegOpt, GridOptions, ModelArg, ModelOptions, QuietOpt, command


@command()
def robots() -> None:
    """List the built-in robots."""
    for name, factory in BUILTIN.items():
        r = factory()
        doc = (factory.__doc__ or "").strip().splitlines()[0]
        typer.echo(f"{name:15s} d={r.dof} m={r.n_cables}  {doc}")


@command()
def pose(
    ctx: typer.Context,
    model: ModelArg,
    q: Annotated[str, typer.Option("--q", help="pose, comma-separated, in the robot's order")],
    deg: DegOpt = False,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
    metrics: Annotated[
        str | None,
        typer.Option(
            help="comma-separated: "
            + ",".join(registry.names("pose") + registry.names("clearance"))
            + " (default all but the clearance ones)"
        ),
    ] = None,
    figure: Annotated[
        Path | None,
        typer.Option(
            help="also draw the robot at the pose (cables, shapes, obstacles, the closest "
            "pair) to this file: .png, .pdf or .svg"
        ),
    ] = None,
    overrides: ModelOptions = ModelOptions(),
) -> None:
    """Every metric at one pose (or those of --metrics), with its unit.

    Also the SEACM's method: exact (facets) or bounds.
    """
    if figure is not None and figure.suffix.lower() not in FIGURE_SUFFIXES:
        raise InputError(
            f"--figure {str(figure)!r}: the file name must end in " + ", ".join(FIGURE_SUFFIXES)
        )
    names = (
        metric_names(metrics, ("pose", "clearance"))
        if metrics is not None
        else registry.names("pose")
    )
    robot = overrides.load(model)
    values = np.asarray(numbers(q, "--q"))
    if values.shape != (robot.dof,):
        raise InputError(
            f"--q: robot {robot.name!r} needs {robot.dof} values "
            f"({', '.join(robot.coordinates)}), got {values.size}"
        )
    if deg:
        rad = np.array([u == "rad" for u in robot.units])
        values = np.where(rad, np.deg2rad(values), values)
    kernels(ctx)
    from ..bounds import EXACT
    from ..metrics import evaluate, seacm_bounds, work_estimate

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
    if figure is not None:
        _pose_figure(robot, values, deg, figure)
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
    if figure is not None:
        typer.echo(f"  figure: {figure}")


#: What ``cablecap pose --figure`` writes.
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def _pose_figure(robot: Robot, q: np.ndarray, deg: bool, path: Path) -> None:
    """:func:`cablecap.plot.robot` at pose ``q``, its title giving angles as the user did."""
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    from .. import plot

    ax = plot.robot(robot, q, deg=deg)
    fig = ax.get_figure()
    assert isinstance(fig, Figure)
    fig.savefig(path, dpi=150)
    plt.close(fig)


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


@command()
def workspace(
    ctx: typer.Context,
    model: ModelArg,
    out: Annotated[Path, typer.Option("--out", help="output file, .nc or .zarr")],
    grid_options: GridOptions = GridOptions(),
    metrics: Annotated[
        str | None,
        typer.Option(
            help="comma-separated: " + ",".join(registry.names()) + " (default "
            f"{','.join(WORKSPACE_METRICS)}; under --reduce without the grid metrics)"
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
    chunk: Annotated[int | None, typer.Option(help="poses per compiled call")] = None,
    quiet: QuietOpt = False,
    overrides: ModelOptions = ModelOptions(),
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
    directions: Annotated[
        int, typer.Option(help="braking_mcs: braking directions per pose (+-e_i among them)")
    ] = 26,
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
    robot = overrides.load(model)
    reduced = reductions(reduce)
    if metrics is not None:
        names = list(metric_names(metrics, registry.GRID_SCOPES))
    else:  # the grid metrics (MCS) have no reduction
        grid_scope = registry.names("grid") if reduced else ()
        names = [m for m in WORKSPACE_METRICS if m not in grid_scope]
    grid = grid_options.grid(robot)
    if "braking_mcs" in names and directions < 2 * robot.dof:
        raise InputError(
            f"--directions must be at least 2 d = {2 * robot.dof} (+-e_i), got {directions}"
        )
    if reduced is not None:
        reduction(grid, reduced, names)
    boxes = desired_boxes(robot, wrench_box, accel_box)
    if "wfw" in names and "desired_wrenches" not in boxes:
        raise InputError("--metrics wfw needs --wrench-box")
    t0 = time.perf_counter()
    kernels(ctx)
    from ..metrics import box
    from ..store import device_scope, run_grid
    from ..workspace import evaluate_grid

    sets: dict[str, Any] = {k: box(v) for k, v in boxes.items()}
    sets["desired_speed"] = speed
    if "braking_mcs" in names:
        sets["braking_directions"] = directions
    with Bar(f"{robot.name}: workspace", quiet=quiet) as bar:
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
