"""The before/after report of ``cablecap design``: the objective's history, the SEACM map of
the region before and after, the attachment layout (in the plane of motion for a planar
robot, else in 3-D), and the numbers as JSON and Markdown. An edge module (matplotlib),
imported by the CLI only."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
import numpy as np

from . import _json, registry
from . import _soa as s
from ._design_space import planar_axes
from .design import DesignResult, RegionObjective
from .model import Robot
from .multibody import frames, point
from .plot import pose_text, save, units_text
from .workspace import Grid

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: Objectives that are fractions of the region's poses (no unit); the others are SEACM.
_FRACTIONS = ("seacm-fraction", "sw-fraction")


def _seacm_unit(robot: Robot) -> str:
    """The SEACM's unit for axis labels (mathtext exponents; mixed units spelled out)."""
    return units_text(registry.readable(registry.units(robot.units)["accel"]))


def _objective_label(kind: str, robot: Robot) -> str:
    return f"{kind} [fraction of poses]" if kind in _FRACTIONS else f"{kind} [{_seacm_unit(robot)}]"


def world_points(robot: Robot, q: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Per cable, the world positions ``(k, 3)`` of its attachments at one pose ``q (d,)``;
    and per link its joint origin and the point twice as far along its centre of mass (the
    far end of a uniform rod), ``(n, 2, 3)``."""
    with jax.enable_x64(True):
        qs = [jnp.asarray([v], dtype=jnp.float64) for v in q]
        rots, origins = frames(robot, qs)

        def numbers(p: Sequence[s.Scalar]) -> list[float]:
            return [float(s.as_array(e, qs[0])[0]) for e in p]

        out = []
        for path in robot.attachment_points():
            pts = [point(rots[k], origins[k], loc) for k, loc in path]
            out.append(np.array([numbers(p) for p in pts]))
        rods = np.array(
            [
                [numbers(origins[k]), numbers(point(rots[k], origins[k], [2 * c for c in lk.com]))]
                for k, lk in enumerate(robot.links, start=1)
            ]
        )
    return out, rods


def _history(ax: Axes, result: DesignResult, name: str, label: str) -> None:
    steps = np.arange(1, len(result.history) + 1)
    hard = np.array([h.hard for h in result.history])
    soft = np.array([h.surrogate for h in result.history])
    ax.plot(steps, hard, ".-", ms=3, lw=0.8, label="exact objective")
    ax.plot(steps, soft, ".-", ms=3, lw=0.8, alpha=0.7, label="surrogate (soft-min)")
    ax.axhline(result.before, color="grey", ls=":", lw=1, label=f"start: {result.before:.4g}")
    ax.axhline(result.after, color="C2", ls="--", lw=1, label=f"kept: {result.after:.4g}")
    temps = [h.temperature for h in result.history]
    for k in range(1, len(temps)):
        if temps[k] != temps[k - 1]:
            ax.axvline(k + 0.5, color="k", lw=0.5, alpha=0.4)
    ax.set_xlabel("evaluation (vertical lines: temperature stages)")
    ax.set_ylabel(label)
    ax.set_title(f"objective history: {name}")
    ax.legend(fontsize=8)


def _map_values(grid: Grid, values: np.ndarray) -> tuple[list[str], list[np.ndarray], np.ndarray]:
    """The region's SEACM on its first two varying axes, the minimum over the others."""
    dims = list(grid.dims)
    axes = [np.asarray(a.values) for a in grid.axes if not a.fixed]
    grid_values = values.reshape(grid.shape)
    if len(dims) > 2:
        grid_values = grid_values.min(axis=tuple(range(2, len(dims))))
    return dims, axes, grid_values


def _maps(
    axes: Sequence[Axes],
    grid: Grid,
    units: dict[str, str],
    before: np.ndarray,
    after: np.ndarray,
    seacm_unit: str,
) -> Any:
    dims, coords, first = _map_values(grid, before)
    _, _, second = _map_values(grid, after)
    lo = float(np.nanmin([first.min(), second.min()]))
    hi = float(np.nanmax([first.max(), second.max()]))
    shown = [np.rad2deg(c) if units[n] == "rad" else c for n, c in zip(dims, coords, strict=False)]
    labels = [f"{n} [{'deg' if units[n] == 'rad' else units[n]}]" for n in dims]
    mesh = None
    for ax, values, title in zip(axes, (first, second), ("before", "after"), strict=True):
        if len(dims) == 1:
            ax.plot(shown[0], values)
            ax.set_xlabel(labels[0])
            ax.set_ylabel(f"SEACM [{seacm_unit}]")
        else:
            mesh = ax.pcolormesh(shown[0], shown[1], values.T, vmin=lo, vmax=hi, shading="nearest")
            if values.min() < 0 < values.max():
                ax.contour(shown[0], shown[1], values.T, levels=[0.0], colors="w", linewidths=1)
            ax.set_xlabel(labels[0])
            ax.set_ylabel(labels[1])
            ax.set_aspect("auto")
        extra = f", min over {', '.join(dims[2:])}" if len(dims) > 2 else ""
        ax.set_title(f"SEACM {title}{extra}\n(white: SEACM = 0)")
    return mesh


def _layout(ax: Any, before: Robot, after: Robot, q: np.ndarray, plane: str, deg: bool) -> None:
    """The links (rods) and cables before and after at pose ``q``: on the plane's two axes
    (``"xz"``: a planar robot, whose points off the plane are attachment offsets only) or,
    for ``"xyz"``, on a 3-D Axes."""
    picks = ["xyz".index(a) for a in plane]
    for rod in world_points(before, q)[1]:  # the links, drawn as rods
        ax.plot(*rod[:, picks].T, color="k", lw=3, alpha=0.5)
    for robot, color, label in ((before, "0.6", "before"), (after, "C3", "after")):
        paths = world_points(robot, q)[0]
        for k, pts in enumerate(paths):
            ax.plot(*pts[:, picks].T, color=color, lw=1, ls="-" if label == "after" else "--")
            ax.scatter(*pts[:, picks].T, color=color, s=12, label=label if k == 0 else None)
    ax.set_xlabel(f"{plane[0]} [m]")
    ax.set_ylabel(f"{plane[1]} [m]")
    if len(plane) == 3:
        ax.set_zlabel(f"{plane[2]} [m]")
        points = np.concatenate(world_points(before, q)[0] + world_points(after, q)[0])
        span = np.ptp(points, axis=0)
        ax.set_box_aspect(tuple(np.maximum(span, 0.3 * span.max())))
    else:
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    where = "" if len(plane) == 3 else f", {plane[0]}-{plane[1]} plane of motion"
    ax.set_title(f"attachments and cables{where}\nat {pose_text(before, q, deg)}")
    ax.legend(fontsize=8)


def figures(
    obj: RegionObjective, grid: Grid, result: DesignResult, deg: bool = False
) -> dict[str, Figure]:
    """The report's figures by file stem: ``history``, ``seacm_before_after``, ``layout``.
    ``deg``: the user gave angles in degrees (titles echo poses in degrees)."""
    from matplotlib.figure import Figure

    d = obj.design
    units = dict(zip(d.robot.coordinates, d.robot.units, strict=True))
    before = obj.seacm(d.x0)
    after = obj.seacm(result.x)
    unit = _seacm_unit(d.robot)
    out: dict[str, Figure] = {}

    fig = Figure(figsize=(7, 4), layout="constrained")
    _history(fig.subplots(), result, obj.kind, _objective_label(obj.kind, d.robot))
    out["history"] = fig

    fig = Figure(figsize=(10, 4.2), layout="constrained")
    pair = fig.subplots(1, 2, sharey=True)
    mesh = _maps(pair, grid, units, before, after, unit)
    if mesh is not None:
        fig.colorbar(mesh, ax=list(pair), label=f"SEACM [{unit}]")
    out["seacm_before_after"] = fig

    centre = obj.poses[np.argmin(np.linalg.norm(obj.poses - obj.poses.mean(axis=0), axis=1))]
    plane = planar_axes(d.robot)
    fig = Figure(figsize=(6, 5.5), layout="constrained")
    ax = fig.add_subplot(projection="3d") if len(plane) == 3 else fig.add_subplot()
    _layout(ax, d.robot, result.robot, centre, plane, deg)
    out["layout"] = fig
    return out


def write(
    folder: Path,
    obj: RegionObjective,
    grid: Grid,
    result: DesignResult,
    model_file: Path,
    deg: bool = False,
) -> list[Path]:
    """Figures (PNG and PDF, :func:`figures`), ``report.json`` and ``report.md`` in
    ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    d = obj.design
    files: list[Path] = []
    for stem, fig in figures(obj, grid, result, deg).items():
        files += save(fig, folder / stem)

    summary = {
        "robot": d.robot.name,
        "model_file": str(model_file),
        "objective": obj.kind,
        "threshold": obj.threshold,
        "region_poses": int(obj.poses.shape[0]),
        "vary": dict(d.vary),
        "axes": d.axes,
        "before": result.before,
        "after": result.after,
        "temperatures": list(result.temperatures),
        "evaluations": len(result.history),
        "message": result.message,
        "parameters": {
            label: [float(a), float(b)]
            for label, a, b in zip(d.labels, d.x0, result.x, strict=True)
        },
        "history": [[h.hard, h.surrogate, h.temperature] for h in result.history],
        "min_cable_length": result.min_cable_length,
        "shortest_cables": None
        if result.shortest_cables is None
        else dict(
            zip((c.name for c in d.robot.cables), result.shortest_cables.tolist(), strict=True)
        ),
        "min_clearance_m": result.min_clearance,
        "clearance_before_m": result.clearance_before,
        "clearance_after_m": result.clearance_after,
    }
    path = folder / "report.json"
    path.write_text(_json.dumps(summary, indent=1), encoding="utf-8")
    files.append(path)
    rows = "\n".join(
        f"| {label} | {a:.6g} | {b:.6g} | {b - a:+.4g} |"
        for label, a, b in zip(d.labels, d.x0, result.x, strict=True)
    )
    constraint = ""
    if result.min_cable_length is not None and result.shortest_cables is not None:
        constraint = (
            f"Minimum cable length {result.min_cable_length:.6g} m; shortest cable over the "
            f"region after: {result.shortest_cables.min():.6g} m.\n\n"
        )
    if result.min_clearance is not None:
        constraint += (
            f"Minimum clearance {result.min_clearance:.6g} m; least clearance of any pair over "
            f"the region: {result.clearance_before:.6g} m before, "
            f"{result.clearance_after:.6g} m after.\n\n"
        )
    text = (
        f"# Design of {d.robot.name}: {obj.kind}\n\n"
        f"Region: {obj.poses.shape[0]} poses. Optimised model: `{model_file}`.\n\n"
        f"| | before | after |\n|---|---|---|\n"
        f"| {obj.kind} (exact) | {result.before:.6g} | {result.after:.6g} |\n\n{constraint}"
        f"{len(result.history)} evaluations, temperatures "
        f"{', '.join(f'{t:.3g}' for t in result.temperatures)}; optimiser: {result.message}\n\n"
        f"![history](history.png)\n\n![SEACM before and after](seacm_before_after.png)\n\n"
        f"![layout](layout.png)\n\n"
        f"| parameter | before | after | change |\n|---|---|---|---|\n{rows}\n"
    )
    path = folder / "report.md"
    path.write_text(text, encoding="utf-8")
    files.append(path)
    return files
