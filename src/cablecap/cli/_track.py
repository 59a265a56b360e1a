"""``cablecap track``: a time-optimal motion followed in closed loop on a perturbed robot."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from .._choices import CONTROLLERS
from .._curve import check_waypoint_path
from .._errors import InputError
from ._app import Bar, forces_figure, kernels
from ._options import ModelArg, ModelOptions, QuietOpt, WaypointOptions, command


def _amount(text: str, option: str, *, percent: bool, below: float | None = None) -> float:
    """A number >= 0 of ``option``; with ``percent``, ``5%`` reads 0.05."""
    raw = text.strip()
    scale = 1.0
    if percent and raw.endswith("%"):
        raw, scale = raw[:-1].strip(), 0.01
    try:
        value = float(raw) * scale
    except ValueError:
        hint = " (a fraction, or a percentage like 5%)" if percent else ""
        raise InputError(f"{option}: expected a number{hint}, got {text!r}") from None
    if not math.isfinite(value) or value < 0 or (below is not None and value >= below):
        limit = f" and below {below:g}" if below is not None else ""
        raise InputError(f"{option}: expected a finite number >= 0{limit}, got {text!r}")
    return value


@command()
def track(
    ctx: typer.Context,
    model: ModelArg,
    path: WaypointOptions = WaypointOptions(),
    n: Annotated[int, typer.Option("--n", help="grid points along the path")] = 101,
    controller: Annotated[
        str, typer.Option(help="controller: computed_torque or length_pd")
    ] = "computed_torque",
    mass_error: Annotated[str, typer.Option(help="plant's link mass error, e.g. 5%")] = "0",
    anchor_error: Annotated[str, typer.Option(help="plant's base anchor displacement, m")] = "0",
    com_error: Annotated[str, typer.Option(help="plant's centre-of-mass displacement, m")] = "0",
    length_noise: Annotated[str, typer.Option(help="cable length noise (std. dev.), m")] = "0",
    dt: Annotated[float, typer.Option("--dt", help="control and integration step, s")] = 1e-3,
    seed: Annotated[int, typer.Option(help="random seed of the plant and the noise")] = 0,
    out: Annotated[Path | None, typer.Option("--out", help="output NetCDF file (.nc)")] = None,
    figures: Annotated[
        Path | None,
        typer.Option(help="folder for the figures (tracking error, forces; PNG and PDF)"),
    ] = None,
    quiet: QuietOpt = False,
    overrides: ModelOptions = ModelOptions(),
) -> None:
    """Follow the time-optimal motion along a path in closed loop.

    The plant is the model with random errors (link masses and inertias, base anchors),
    the controller knows the model; lengths are measured with noise. Prints the largest
    tracking error and how often the forces saturated.
    """
    if out is not None and out.suffix.lower() != ".nc":
        raise InputError(f"--out {str(out)!r}: the file name must end in .nc")
    if controller not in CONTROLLERS:
        raise InputError(
            f"--controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}"
        )
    mass = _amount(mass_error, "--mass-error", percent=True, below=1.0)
    anchors = _amount(anchor_error, "--anchor-error", percent=False)
    com = _amount(com_error, "--com-error", percent=False)
    noise = _amount(length_noise, "--length-noise", percent=False)
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"--dt must be a step > 0 s, got {dt}")
    if n < 2:
        raise InputError(f"--n must be at least 2, got {n}")
    robot = overrides.load(model)
    if robot.joint_actuators:
        raise InputError(f"MODEL {model!r}: a hybrid robot (joint actuators) cannot be tracked")
    w = path.read(robot)
    check_waypoint_path(robot, w, n)
    kernels(ctx)
    from ..timeopt import time_optimal
    from ..tracking import perturbed
    from ..tracking import track as run

    with Bar(f"{robot.name}: track", quiet=quiet) as bar:
        bar("time-optimal profile", 0, 1)
        best = time_optimal(robot, w, n)
        plant = perturbed(robot, mass=mass, anchors=anchors, com=com, seed=seed)
        ds = run(
            robot,
            best,
            controller=controller,
            plant=plant,
            noise=noise,
            dt=dt,
            seed=seed,
            progress=bar,
        )
        ds.attrs.update(mass_error=mass, anchor_error_m=anchors, com_error_m=com, seed=seed)
        if out is not None:
            bar("writing", 0, 1)
            ds.to_netcdf(out)
            bar.note(f"wrote {out}")
        if figures is not None:
            bar("figures", 0, 1)
            for written in _track_figures(ds, figures):
                bar.note(f"wrote {written}")
    unit = ds.error_norm.attrs["units"]
    typer.echo(
        f"{robot.name}: {controller}, {ds.attrs['duration_s']:.4g} s; largest tracking error "
        f"{ds.attrs['max_error']:.3g} {unit}, final {ds.attrs['final_error']:.3g} {unit}; "
        f"saturated at {100 * float(ds.saturated.mean()):.1f} % of the steps"
    )


def _track_figures(ds: Any, folder: Path) -> list[Path]:
    """The tracking error and the cable forces over time, PNG and PDF."""
    import matplotlib.pyplot as plt

    from .. import plot

    title = f"{ds.attrs['robot']}: {ds.attrs['controller']}"
    written: list[Path] = []
    fig, ax = plt.subplots(figsize=(6.4, 4.8), layout="constrained")
    coordinates = [str(c) for c in ds.coordinate.values]
    unit = ds.error.attrs["units"]
    plot.tracking_error(ds.time.values, ds.error.values, coordinates, unit, ax=ax)
    ax.set_title(f"{title}: tracking error")
    written.extend(plot.save(fig, folder / "tracking_error"))
    plt.close(fig)
    title = f"{title}: commanded forces"
    written.extend(forces_figure(ds, ds.time.values, folder / "tracking_forces", title))
    return written
