"""``cablecap design``: a robot's anchors, masses or force bounds optimised for a region
of poses."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Annotated

import typer

from .._design_space import check_constraints, check_objective, check_vary
from .._errors import InputError
from ._app import Bar, kernels
from ._inputs import axes_grid, numbers
from ._options import DegOpt, FixOpt, ModelArg, ModelOptions, QuietOpt, command

#: What ``cablecap design`` appends to the name of the robot it optimised.
OPTIMISED = " (optimised)"


def optimised_name(name: str) -> str:
    """The name of an optimised robot in the TOML ``cablecap design`` writes: ``"<name>
    (optimised)"``, once (a model optimised again keeps a single suffix)."""
    return name if name.endswith(OPTIMISED) else name + OPTIMISED


@command()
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
    fix: FixOpt = None,
    deg: DegOpt = False,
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
    min_clearance: Annotated[
        float | None,
        typer.Option(
            help="every pair that can interfere (cables, link shapes, obstacles) at least "
            "this far apart over the region, m (SLSQP)"
        ),
    ] = None,
    report: Annotated[
        Path | None, typer.Option(help="report folder (default: OUT without .toml + '-report')")
    ] = None,
    quiet: QuietOpt = False,
    overrides: ModelOptions = ModelOptions(),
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
    if min_clearance is not None and not math.isfinite(min_clearance):
        raise InputError(f"--min-clearance must be a finite distance (m), got {min_clearance}")
    robot = overrides.load(model)
    pairs = []
    for v in vary:
        group, sep, half = v.partition("=")
        if not sep:
            raise InputError(f"--vary {v!r}: expected GROUP=HALF_WIDTH")
        pairs.append((group.strip(), numbers(half, f"--vary {group}")[0]))
    grid = axes_grid(robot, region, fix, deg, option="--region")
    groups, _ = check_vary(robot, pairs, axes)
    check_objective(objective)
    if not math.isfinite(threshold):
        raise InputError(f"--threshold must be finite, got {threshold}")
    check_constraints(robot, [g for g, _ in groups], force_budget, min_cable_length)
    stages = numbers(temperatures, "--temperatures") if temperatures is not None else None
    folder = report if report is not None else out.with_name(out.stem + "-report")
    if folder.exists() and not folder.is_dir():
        raise InputError(f"--report {str(folder)!r} is a file, not a folder")
    t0 = time.perf_counter()
    kernels(ctx)
    from .. import design as dsn
    from .._design_report import write
    from ..interference import clearance
    from ..metrics import seacm
    from ..modelfile import load, save

    spec = dsn.design(robot, pairs, axes)
    obj = dsn.objective(spec, grid, objective, threshold=threshold)
    # The options that make the optimiser SLSQP's, as optimize() takes them.
    constraints = {
        "force_budget": force_budget,
        "min_cable_length": min_cable_length,
        "min_clearance": min_clearance,
    }
    with Bar(f"{robot.name}: design", quiet=quiet) as bar:
        result = dsn.optimize(
            obj, temperatures=stages, max_iter=iterations, progress=bar, **constraints
        )
        bar("saving and checking the optimised model", 0, 1)
        save(replace(result.robot, name=optimised_name(robot.name)), out)
        # The saved file is the product: its objective is recomputed from it by the
        # engine's own SEACM kernel, not the design's differentiable one.
        saved = load(out)
        check = dsn.reduce_objective(objective, seacm(saved, grid.points()), obj.threshold)
        room = ""
        if result.clearance_before is not None:
            # Recomputed from the saved file too, by the clearance kernel of the workspaces.
            after = float(clearance(saved, grid.points()).min())
            room = f"; least clearance {result.clearance_before:.4g} -> {after:.4g} m"
        bar("report", 0, 1)
        files = write(folder, obj, grid, result, out, deg)
    typer.echo(
        f"{robot.name}: {objective} {result.before:.6g} -> {check:.6g}{room} (recomputed from "
        f"{out}) over {grid.size} poses; {len(result.history)} evaluations, "
        f"{time.perf_counter() - t0:.1f} s; report: {len(files)} files in {folder}"
    )
