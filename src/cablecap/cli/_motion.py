"""``cablecap trajectory`` and ``cablecap validate-mcs``: motions along a path and the
simulation check of the maximum controllable speed."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from .. import _choices, _json
from .._curve import check_waypoint_path
from .._errors import InputError
from .._progress import counter
from ..grid import make_grid
from ._app import Bar, forces_figure, kernels
from ._options import GridOptions, ModelArg, ModelOptions, QuietOpt, WaypointOptions, command


@command()
def trajectory(
    ctx: typer.Context,
    model: ModelArg,
    out: Annotated[Path, typer.Option("--out", help="output NetCDF file (.nc)")],
    path: WaypointOptions = WaypointOptions(),
    n: Annotated[int, typer.Option("--n", help="grid points along the path")] = 301,
    method: Annotated[
        str, typer.Option(help="tension method: min_norm, min_sum, closed_form, ...")
    ] = "min_norm",
    figures: Annotated[
        Path | None,
        typer.Option(help="folder for the figures (phase plane, tensions; PNG and PDF)"),
    ] = None,
    allow_interference: Annotated[
        bool,
        typer.Option(
            "--allow-interference",
            help="go on where cables, links or obstacles interfere along the path",
        ),
    ] = False,
    quiet: QuietOpt = False,
    overrides: ModelOptions = ModelOptions(),
) -> None:
    """The time-optimal motion along a path.

    It is saved as NetCDF with its cable forces.

    The waypoints are joined by a cubic spline (the polyline itself when collinear). The
    Dataset holds the exact profile (TOPP-RA in the available wrench set) and, beside it,
    the conservative task scaling of eq. (21) on the same path without the MCS cap.
    """
    if out.suffix.lower() != ".nc":
        raise InputError(f"--out {str(out)!r}: the file name must end in .nc")
    robot = overrides.load(model)
    # Checked here too, so that the message names the options as typed.
    methods = _choices.TENSION_METHODS
    if method not in methods:
        raise InputError(f"--method must be one of {', '.join(methods)}, got {method!r}")
    _choices.check_actuated_method(robot, method)
    if n < 2:
        raise InputError(f"--n must be at least 2, got {n}")
    w = path.read(robot)
    check_waypoint_path(robot, w, n)
    kernels(ctx)
    from ..motion import trajectory as motion

    with Bar(f"{robot.name}: trajectory", quiet=quiet) as bar:
        ds = motion(
            robot, w, n=n, method=method, allow_interference=allow_interference, progress=bar
        )
        bar("writing", 0, 1)
        ds.to_netcdf(out)
        room = ds.attrs["min_clearance_m"]
        bar.note(
            f"{robot.name}: time-optimal {ds.attrs['duration_s']:.4g} s, conservative "
            f"(eq. 21) {ds.attrs['conservative_duration_s']:.4g} s"
            + (f"; least clearance {room:.3g} m" if math.isfinite(room) else "")
            + f"; wrote {out}"
        )
        if figures is not None:
            bar("figures", 0, 1)
            for written in _trajectory_figures(ds, figures):
                bar.note(f"wrote {written}")


def _trajectory_figures(ds: Any, folder: Path) -> list[Path]:
    """The phase plane and the tensions of a :func:`cablecap.motion.trajectory`, PNG and PDF."""
    import matplotlib.pyplot as plt

    from .. import plot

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
    title = f"{robot}: cable forces ({ds.attrs['tension_method']})"
    written.extend(forces_figure(ds, ds.t.values, folder / "tensions", title))
    return written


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


@command("validate-mcs")
def validate_mcs_command(
    ctx: typer.Context,
    model: ModelArg,
    samples: Annotated[
        int | None,
        typer.Option(
            help="number of simulated states (default 1000); with --braking, of (pose, "
            "direction) pairs (default 50)"
        ),
    ] = None,
    grid_options: GridOptions = GridOptions(),
    seed: Annotated[int, typer.Option(help="random seed")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
    controllability: Annotated[
        bool, typer.Option(help="also reach random nearby poses from rest (Theorem 2)")
    ] = False,
    braking: Annotated[
        bool,
        typer.Option(
            help="check the certified braking speeds v instead of Algorithm 1's MCS: from "
            "0.99 v the robot must stop, from 1.01 v not"
        ),
    ] = False,
    directions: Annotated[
        int | None,
        typer.Option(
            help="with --braking: directions drawn from the K of braking_directions "
            "(default: uniform on the sphere)"
        ),
    ] = None,
    quiet: QuietOpt = False,
    overrides: ModelOptions = ModelOptions(),
) -> None:
    """Check the MCS by braking simulations.

    Each brakes from V_max(q); the failures are counted.

    --braking checks the certified braking speeds v (cablecap.braking_speed) instead, at
    random grid poses with SEACM > 0 and random directions
    (cablecap.validate.validate_braking): from 0.99 v a simulation with forces from an LP
    (within bounds, on the line, nearest the certified profile) must come to rest at a
    held pose; from 1.01 v a finer certificate of the line must be below 1.01 v and the
    simulation with the most decelerating forces must fail. --controllability still adds
    its check.
    """
    robot = overrides.load(model)
    if samples is not None and samples < 1:
        raise InputError(f"--samples must be at least 1, got {samples}")
    if directions is not None:
        if not braking:
            raise InputError("--directions is an option of --braking")
        if directions < 2 * robot.dof:
            raise InputError(
                f"--directions must be at least 2 d = {2 * robot.dof} (the +-e_i), got {directions}"
            )
    if grid_options.axis:
        grid = grid_options.grid(robot)
    elif model in _VALIDATION_GRIDS:
        grid = make_grid(robot, *_VALIDATION_GRIDS[model])
    else:
        raise InputError(f"MODEL {model!r}: give the grid with --axis (and --fix)")
    count = samples if samples is not None else (50 if braking else 1000)
    t0 = time.perf_counter()
    kernels(ctx)
    from dataclasses import asdict

    from ..validate import positive_controllability, validate_braking, validate_mcs
    from ..workspace import evaluate_grid

    needs = ("seacm",) if braking else ("seacm", "kappa")
    with Bar(f"{robot.name}: validate-mcs", quiet=quiet) as bar:
        ds = evaluate_grid(robot, grid, needs, progress=counter(bar, "grid", grid.size))
        if braking:
            got: Any = validate_braking(
                robot, ds, samples=count, directions=directions, seed=seed, progress=bar
            )
        else:
            got = validate_mcs(robot, ds, samples=count, seed=seed, progress=bar)
        out = asdict(got)
        if controllability:
            check = positive_controllability(robot, ds, samples=count, seed=seed, progress=bar)
            out["controllability_success_rate"] = check.success_rate
            out["controllability_worst_residual"] = check.worst_residual
    out.update(robot=robot.name, grid_poses=grid.size, wall_time_s=time.perf_counter() - t0)
    if as_json:
        typer.echo(_json.dumps(out))
    else:
        typer.echo(_braking_summary(robot.name, out) if braking else _mcs_summary(robot.name, out))
        if controllability:
            typer.echo(
                f"{robot.name}: nearby poses reached from rest (Theorem 2) in "
                f"{100 * out['controllability_success_rate']:.1f} % of {count} trials"
            )


def _mcs_summary(name: str, out: dict[str, Any]) -> str:
    """The line of :func:`cablecap.validate.validate_mcs`'s result."""
    return (
        f"{name}: {out['violations']} violations in {out['samples']} braking manoeuvres "
        f"from V_max (residual {out['residual_violations']}, excursion "
        f"{out['excursion_violations']}); worst residual {out['worst_residual']:.2e}, "
        f"worst excursion {out['worst_excursion']:.4f} of the radius"
    )


def _braking_summary(name: str, out: dict[str, Any]) -> str:
    """The paragraph of :func:`cablecap.validate.validate_braking`'s result."""
    skipped = f" ({out['skipped']} skipped: no finite positive v)" if out["skipped"] else ""
    return (
        f"{name}: {out['violations']} violations in {out['pairs']} (pose, direction) pairs "
        f"at their certified braking speed v{skipped}. From 0.99 v, {out['below_stopped']} "
        f"came to rest held with every force within bounds, {out['below_failed']} did not "
        f"({out['below_violated']} found no forces); worst deviation from the profile "
        f"{out['worst_deviation']:.2e}, worst line error {out['worst_line_error']:.1e}. From "
        f"1.01 v, the finer certificate is below 1.01 v for {out['tight']} "
        f"({out['not_tight']} not tight, worst ratio {out['worst_ratio']:.4f}) and the "
        f"most decelerating forces failed for {out['above_failed']} "
        f"({out['above_stopped']} stopped)."
    )
