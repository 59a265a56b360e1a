"""``cablecap paper`` (the paper's two case studies) and ``cablecap convert`` (a model file
to TOML)."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Annotated

import typer

from .._errors import InputError
from ._app import Bar, kernels
from ._options import ModelOptions, QuietOpt, command


@command()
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
    kernels(ctx)
    from ..report import paper as run

    with Bar("paper", quiet=quiet) as bar:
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


@command()
def convert(
    source: Annotated[str, typer.Argument(help="model file or built-in name")],
    target: Annotated[Path, typer.Argument(help="output .toml file")],
    overrides: ModelOptions = ModelOptions(),
) -> None:
    """Convert a model to cablecap's TOML format.

    The model: a CASPR file, another TOML file or a built-in robot.
    """
    from ..modelfile import save

    robot = overrides.load(source)
    save(robot, target)
    typer.echo(f"wrote {target}", err=True)
